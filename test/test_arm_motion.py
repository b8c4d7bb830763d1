"""Tool motions and process loads of the whole arm: inverse kinematics, straight
Cartesian lines, the force a grasp must hold, the limiter with that force, the tool force in the plant and the
payload attached at a pick."""

from __future__ import annotations

import math

import numpy as np
import pytest

from irb_model.arm import LoadData
from irb_model.arm_plant import ArmPlant
from irb_model.cartesian import (
    Dwell,
    InverseKinematicsError,
    JointMove,
    LinearMove,
    inverse_kinematics,
    minimum_jerk,
    plan_motion,
)
from irb_model.grasp import GraspOptions, flange_load_force
from irb_model.limits import MotionLimitSet, time_scaling
from irb_model.regressor import random_states
from irb_model.trajectories import TimeScaled

BENT = np.array([0.1, 0.4, 0.2, 0.3, math.pi / 2 - 0.6, -0.2])  # a pose away from singularities
PART = LoadData(5.0, (0.1, 0.02, -0.03), (0.01, 0.012, 0.009, 0.0, 0.0, 0.0))


def test_inverse_kinematics_finds_the_pose_and_refuses_the_unreachable(irb140) -> None:
    """From a start 0.05 rad off, DLS reaches the pose of a known q to its tolerance (position 1e-9 m, rotation
    1e-9 rad) and returns that q (the nearest branch); a point 2 m away (reach 0.81 m) is refused."""
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = BENT + rng.uniform(-0.3, 0.3, 6)
        target = irb140.forward_kinematics(q)
        found = inverse_kinematics(irb140, target, q + rng.uniform(-0.05, 0.05, 6))
        pose = irb140.forward_kinematics(found)
        assert np.linalg.norm(pose[:3, 3] - target[:3, 3]) < 1e-9
        assert np.abs(pose[:3, :3] - target[:3, :3]).max() < 1e-9
        assert np.abs(found - q).max() < 1e-6
    far = irb140.forward_kinematics(BENT)
    far[:3, 3] = [2.0, 0.0, 0.5]
    with pytest.raises(InverseKinematicsError, match='did not converge'):
        inverse_kinematics(irb140, far, BENT)


def test_a_linear_move_is_a_straight_line_with_the_minimum_jerk_speed(irb140) -> None:
    """The tool's origin stays on the line and its orientation fixed to the spline's interpolation error (clamped
    cubic: |e| <= 5/384 h^4 max|x''''|, max|x''''| = 360 d / T^4 for min jerk: 7.5e-12 m at d = 0.1 m, T = 1 s,
    h = 2 ms; 1e-9 allows for the joint-space nonlinearity) and its speed is d s'(t/T)/T (spline derivative error
    <= h^3 max|x''''| / 24 = 1.2e-8 m/s; 1e-6 allowed)."""
    d, duration = np.array([0.0, 0.06, -0.08]), 1.0
    plan = plan_motion(irb140, BENT, [LinearMove(tuple(d), duration, 'line'), Dwell(0.2, 'rest')])
    start = irb140.forward_kinematics(BENT)
    times = np.linspace(0.0, duration, 333)
    q, qd, _ = plan.reference.sample(times)
    tau = times / duration
    for k in range(len(times)):
        pose = irb140.forward_kinematics(q[k])
        expected = start[:3, 3] + minimum_jerk(tau[k]) * d
        assert np.linalg.norm(pose[:3, 3] - expected) < 1e-9
        assert np.abs(pose[:3, :3] - start[:3, :3]).max() < 1e-9
        speed = 30 * tau[k] ** 2 * (1 - tau[k]) ** 2 / duration * d
        assert np.abs((irb140.jacobian(q[k]) @ qd[k])[:3] - speed).max() < 1e-6
    assert plan.segment('rest').start == pytest.approx(duration) and plan.duration == pytest.approx(1.2)
    after = plan.reference(5.0)
    assert np.allclose(after[0], q[-1], atol=1e-12) and not np.any(after[1]) and not np.any(after[2])


def test_a_joint_move_ends_at_its_target_at_rest(irb140) -> None:
    """At the end of a min-jerk move the spline is at the target with zero speed (clamped) and an acceleration
    within Hall and Meyer's bound for a clamped cubic spline, |e''| <= 3/8 h^2 max|q| (max|q| = 360 |dq|
    / T^4)."""
    step, duration, target = 0.002, 1.5, BENT + 0.4
    plan = plan_motion(irb140, BENT, [JointMove(tuple(target), duration)], step=step)
    q, qd, qdd = plan.reference(duration)
    assert np.allclose(q, target, atol=1e-12) and np.abs(qd).max() < 1e-12
    assert np.abs(qdd).max() <= 3 / 8 * step**2 * 360 * 0.4 / duration**4
    with pytest.raises(ValueError, match='6 finite joint positions'):
        plan_motion(irb140, BENT, [JointMove((0.0,) * 5, 1.0)])


def test_the_force_on_a_payload_is_its_weight_at_rest_and_centripetal_in_a_turn(irb140) -> None:
    """F = m (a_c - g): at rest (0, 0, m 9.81); joint 1 turning at a constant w alone: the centre of mass circles
    the vertical axis at radius R, so F is m w^2 R towards the axis, plus the weight."""
    q = BENT.copy()
    zero = np.zeros(6)
    assert np.allclose(flange_load_force(irb140, PART, q, zero, zero)[0], [0, 0, PART.mass * 9.81], atol=1e-9)
    omega = 1.7
    qd = np.array([omega, 0, 0, 0, 0, 0])
    force = flange_load_force(irb140, PART, q, qd, zero)[0]
    pose = irb140.forward_kinematics(q, 'flange')
    centre = pose[:3, :3] @ np.array(PART.com) + pose[:3, 3]
    radial = np.array([centre[0], centre[1], 0.0])
    expected = -PART.mass * omega**2 * radial + [0, 0, PART.mass * 9.81]
    assert np.allclose(force, expected, rtol=0, atol=1e-9)


def test_the_limiter_keeps_the_grasp_force_within_its_capacity(irb140) -> None:
    """A fast transfer needs more than the grasp holds; the limiter's slow-down brings the peak |F| on the scaled
    path to utilisation x capacity (|F(u)| is continuous in u: the bound is reached, to the samples); a
    capacity below the weight is refused."""
    plan = plan_motion(irb140, BENT, [JointMove(tuple(BENT + [1.2, 0.3, -0.3, 0.5, 0.4, 1.0]), 0.6)])
    times = np.linspace(0.0, plan.duration, 400)
    weight = PART.mass * 9.81
    capacity = 1.5 * weight
    fast = flange_load_force(irb140, PART, *plan.reference.sample(times))
    assert np.linalg.norm(fast, axis=1).max() > capacity  # the plan as it is would drop the part
    limits = MotionLimitSet(model=irb140, payload=PART, grasp=GraspOptions(capacity, capacity), utilisation=0.9)
    scaling = time_scaling(plan.reference.sample, times, limits)
    assert scaling.factor > 1.0 and 'grasp' in scaling.binding
    slowed = TimeScaled(plan.reference, scaling.factor).sample(times * scaling.factor)
    peak = np.linalg.norm(flange_load_force(irb140, PART, *slowed), axis=1).max()
    assert peak == pytest.approx(0.9 * capacity, rel=1e-6)
    with pytest.raises(ValueError, match='even at rest'):
        time_scaling(plan.reference.sample, times, MotionLimitSet(
            model=irb140, payload=PART, grasp=GraspOptions(0.8 * weight, 0.8 * weight)))


def test_a_tool_force_does_the_work_of_its_joint_torques(irb140) -> None:
    """tau_ext = J_v^T F: the power tau_ext . q' equals F . v_tool for any state (virtual work, to rounding)."""
    plant = ArmPlant(irb140)
    q, qd, _ = random_states(irb140, 8, seed=5)
    rng = np.random.default_rng(6)
    for k in range(len(q)):
        plant.tool_force = rng.uniform(-100, 100, 3)
        tool_velocity = (irb140.jacobian(q[k]) @ qd[k])[:3]
        assert plant.external_torque(q[k]) @ qd[k] == pytest.approx(plant.tool_force @ tool_velocity, rel=1e-12,
                                                                      abs=1e-9)
    # and the plant feels it: its acceleration changes by M^-1 tau_ext
    zero = np.zeros(6)
    plant.tool_force = np.array([0.0, 0.0, 50.0])
    pushed = plant.acceleration(BENT, zero, irb140.gravity(BENT))
    expected = np.linalg.solve(irb140.mass_matrix(BENT), plant.external_torque(BENT))
    assert np.allclose(pushed, expected, atol=1e-9)


def test_attaching_a_payload_changes_the_plant_to_the_loaded_arm(irb140) -> None:
    """After attach(load) the plant holds still under the loaded arm's g(q), not the empty one's; release undoes
    it."""
    plant = ArmPlant(irb140)
    loaded = irb140.with_payload(PART)
    zero = np.zeros(6)
    plant.attach(PART)
    assert np.abs(plant.acceleration(BENT, zero, loaded.gravity(BENT))).max() < 1e-9
    assert np.abs(plant.acceleration(BENT, zero, irb140.gravity(BENT))).max() > 0.1
    plant.attach(None)
    assert np.abs(plant.acceleration(BENT, zero, irb140.gravity(BENT))).max() < 1e-9


def test_reference_node_lines_are_straight_and_the_grasp_limits_them(irb140) -> None:
    """reference_node's 'lines' (robot): from the first waypoint the tool moves along each displacement in turn
    (on the line to the interpolation error, test above) and rests after; with a payload and arm.grasp_force the
    limiter slows the plan for the grasp, and refuses a grip weaker than the payload's weight."""
    from irb_control.reference_node import SPECS, limit_reference, make_reference

    p = {spec.name: spec.default for spec in SPECS}
    p.update({'robot': 'irb140', 'trajectory': 'lines', 'arm.waypoints': BENT.tolist(), 'move_time': 0.5,
              'dwell': 0.2, 'arm.lines': [0.0, 0.0, -0.1, 0.1, 0.0, 0.0], 'duration': 2.0})
    reference = make_reference(p, irb140)
    start = irb140.forward_kinematics(BENT)[:3, 3]
    corner = start + [0.0, 0.0, -0.1]
    for t, expected in ((0.5, corner), (0.7, corner), (1.2, corner + [0.1, 0, 0]), (2.0, corner + [0.1, 0, 0])):
        assert np.linalg.norm(irb140.forward_kinematics(reference(t)[0])[:3, 3] - expected) < 1e-9
    q, _, _ = reference.sample(np.linspace(0.7, 1.2, 50))
    positions = np.array([irb140.forward_kinematics(x)[:3, 3] for x in q])
    assert np.abs(positions[:, 1:] - corner[1:]).max() < 1e-9  # the second line runs along x only
    p.update({'payload.mass': 5.0, 'payload.com': [0.1, 0.0, 0.0], 'arm.grasp_force': 60.0, 'move_time': 0.2})
    _, scaling = limit_reference(make_reference(p, irb140), p, irb140)
    assert scaling.factor > 1.0 and 'grasp' in scaling.binding
    p['arm.grasp_force'] = 40.0  # below 5 kg x 9.81 m/s^2
    with pytest.raises(ValueError, match='even at rest'):
        limit_reference(make_reference(p, irb140), p, irb140)
