"""The gripper's friction hold (irb_model.grasp), the motion limiter (irb_model.limits) and the references they
act on (irb_model.trajectories), ROS-free."""

from __future__ import annotations

import math

import numpy as np
import pytest

from irb_control.closed_loop import run_closed_loop
from irb_control.pbrc import PassivityBasedController, PbrcGains
from irb_model import (
    GraspedPayloadPlant,
    GraspOptions,
    Joint6Plant,
    Joint6SimConfig,
    apply_payload,
    axial_load,
    build_joint6_simulator,
    load_joint6_params,
    payload_by_name,
)
from irb_model.grasp import HELD, LOST, SLIPPING
from irb_model.limits import MotionLimitSet, time_scaling
from irb_model.trajectories import PointToPoint, SineReference, TimeScaled

TABLE_3_2 = load_joint6_params()
BROOM = payload_by_name('broom')
G = TABLE_3_2.g


def test_axial_load_is_newton_along_the_handle() -> None:
    # Hanging at rest: the grasp carries the weight; horizontal at rest: nothing along the handle.
    assert axial_load(BROOM, 0.0, 0.0, 0.0, G) == pytest.approx(BROOM.mass * G)
    assert axial_load(BROOM, math.pi / 2, 0.0, 0.0, G) == pytest.approx(0.0, abs=1e-12)
    # Spinning at q' about the axis at q = pi/2: the centripetal force m x_c q'^2 of the parts.
    expected = sum(p.mass * p.x for p in BROOM.parts) * 2.0**2
    assert axial_load(BROOM, math.pi / 2, 2.0, 0.0, G) == pytest.approx(expected)
    # The stick held at its centre has x_c = 0: no centripetal load at any speed.
    stick = payload_by_name('stick_centre')
    assert axial_load(stick, 0.0, 5.0, 3.0, G) == pytest.approx(stick.mass * G)


def test_a_payload_held_within_capacity_moves_exactly_as_a_rigid_one() -> None:
    rigid = build_joint6_simulator(Joint6SimConfig(params=TABLE_3_2, payload='broom'))
    grasped = build_joint6_simulator(Joint6SimConfig(params=TABLE_3_2, payload='broom',
                                                     grasp=GraspOptions(static_force=1e3, kinetic_force=1e3)))
    assert isinstance(grasped.plant, GraspedPayloadPlant) and not isinstance(rigid.plant, GraspedPayloadPlant)
    for k in range(5000):
        torque = 30.0 * math.sin(2e-3 * k)
        rigid.step(torque)
        grasped.step(torque)
    assert grasped.plant.phase == HELD and grasped.plant.slip == 0.0
    assert grasped.position == rigid.position and grasped.velocity == rigid.velocity


def test_a_grasp_weaker_than_the_weight_slides_as_the_slip_law_says_and_loses_the_payload() -> None:
    # Broom hanging still (q = q' = 0, y_c = 0 so q'' does not matter): m s'' = m g - F_k - c s', s(0) = s'(0) = 0.
    # Closed form: s = v (t - tau (1 - exp(-t/tau))) with v = (m g - F_k)/c, tau = m/c.
    options = GraspOptions(static_force=9.0, kinetic_force=8.0, slip_damping=10.0)
    plant = GraspedPayloadPlant(TABLE_3_2, BROOM, options)
    m = BROOM.mass
    v, tau = (m * G - options.kinetic_force) / options.slip_damping, m / options.slip_damping
    dt, t = 1e-3, 0.0
    while plant.phase != LOST and t < 10.0:
        plant.advance(dt, 0.0, 0.0, 0.0)
        t += dt
        if t < 0.15:
            assert plant.phase == SLIPPING
            # semi-implicit Euler: relative error of order dt/tau = 2 % at the start, falling as t grows
            expected = v * (t - tau * (1.0 - math.exp(-t / tau)))
            assert plant.slip == pytest.approx(expected, rel=2.0 * dt / tau + 2.0 * dt / t)
    # Lost when s reaches the handle's top (0.30 m above the grasp): s(t) = 0.30 solved for t.
    outward = BROOM.slip_travel[1]
    t_lost = (outward / v + tau)  # s = v (t - tau) once exp(-t/tau) has vanished (t >> tau)
    assert plant.phase == LOST
    assert t == pytest.approx(t_lost, abs=0.01)
    # Lost: the joint carries the empty gripper.
    assert plant.params == TABLE_3_2
    empty = Joint6Plant(TABLE_3_2)
    assert plant.acceleration(0.4, 0.3, 5.0) == empty.acceleration(0.4, 0.3, 5.0)


def test_sliding_changes_theta_as_the_shifted_payload() -> None:
    plant = GraspedPayloadPlant(TABLE_3_2, BROOM, GraspOptions(static_force=9.0, kinetic_force=8.0, slip_damping=10.0))
    for _ in range(100):
        plant.advance(1e-3, 0.0, 0.0, 0.0)
    assert plant.slip > 0.0
    assert plant.params == apply_payload(TABLE_3_2, BROOM.shifted(plant.slip))
    assert plant.params.inertia > apply_payload(TABLE_3_2, BROOM).inertia  # the brush moved outwards


def test_the_thesis_broom_held_at_0_5_lost_at_0_8_after_tens_of_seconds_and_held_when_limited() -> None:
    """Thesis §4.2: held at omega = 0.5, lost at 0.8 after 44 s. PBRC with the loaded model (exact), thesis gains."""
    loaded = apply_payload(TABLE_3_2, BROOM)

    def track(omega: float, duration: float) -> float | None:
        sim = build_joint6_simulator(Joint6SimConfig(params=TABLE_3_2, payload='broom', grasp=GraspOptions()))
        controller = PassivityBasedController(loaded, PbrcGains(), effort_limit=150.0)
        return run_closed_loop(sim, controller, SineReference(math.pi / 2, omega), duration).lost_at

    assert track(0.5, 120.0) is None
    lost_at = track(0.8, 120.0)
    assert lost_at is not None and 10.0 < lost_at < 100.0  # "after tens of seconds, not at once"
    # The limiter slows the 0.8 rad/s sine down to what the grasp allows; then it is held.
    reference = SineReference(math.pi / 2, 0.8)
    scaling = time_scaling(reference.sample, np.linspace(0.0, 2 * math.pi / 0.8, 4001),
                           MotionLimitSet(model=TABLE_3_2, payload=BROOM, grasp=GraspOptions()))
    assert scaling.factor > 1.0 and 'grasp' in scaling.binding
    sim = build_joint6_simulator(Joint6SimConfig(params=TABLE_3_2, payload='broom', grasp=GraspOptions()))
    controller = PassivityBasedController(loaded, PbrcGains(), effort_limit=150.0)
    assert run_closed_loop(sim, controller, TimeScaled(reference, scaling.factor), 120.0).lost_at is None


def test_time_scaling_meets_each_limit_exactly() -> None:
    a, omega = math.pi / 2, 2.3
    sine = SineReference(a, omega)
    times = np.linspace(0.0, 2 * math.pi / omega, 20001)
    # Velocity bound: a w / c = v_max; acceleration bound: a w^2 / c^2 = a_max.
    assert time_scaling(sine.sample, times, MotionLimitSet(velocity=2.0)).factor == pytest.approx(a * omega / 2.0)
    assert time_scaling(sine.sample, times, MotionLimitSet(acceleration=4.0)).factor == pytest.approx(
        math.sqrt(a * omega**2 / 4.0))
    assert time_scaling(sine.sample, times, MotionLimitSet(velocity=10.0)).factor == 1.0
    # Grasp bound (broom, y_c = 0): the peak load is at q = 0 where q' = a w / c:
    # m g + m x_c (a w / c)^2 = utilisation F_s  ->  c = a w sqrt(m x_c / (utilisation F_s - m g)).
    grasp, utilisation = GraspOptions(), 0.97
    scaling = time_scaling(sine.sample, times, MotionLimitSet(payload=BROOM, grasp=grasp, utilisation=utilisation))
    expected = a * omega * math.sqrt(BROOM.moment_x / (utilisation * grasp.static_force - BROOM.mass * G))
    assert scaling.factor == pytest.approx(expected, rel=1e-9)
    # Effort bound: a fast small sine (J a w^2 = 136 N m) slowed until the peak torque of eq. 3.11 is the limit.
    fast = SineReference(0.2, 20.0)
    times = np.linspace(0.0, 20.0 * math.pi / 20.0, 20001)  # covers the slowed period too (c < 10)
    limits = MotionLimitSet(effort_limit=50.0, model=TABLE_3_2, utilisation=1.0)
    scaling = time_scaling(fast.sample, times, limits)
    q, qd, qdd = TimeScaled(fast, scaling.factor).sample(times)
    plant = Joint6Plant(TABLE_3_2)
    torque = np.array([(b + plant.friction(v) + plant.gravity(x)) / TABLE_3_2.ku
                       for x, v, b in zip(q, qd, qdd, strict=True)])
    assert scaling.factor > 1.0 and 'effort' in scaling.binding
    assert np.max(np.abs(torque)) == pytest.approx(50.0, rel=1e-6)


def test_infeasible_limits_are_errors_not_silent_clamps() -> None:
    sine = SineReference(math.pi / 2, 0.5)
    times = np.linspace(0.0, 13.0, 1001)
    with pytest.raises(ValueError, match='even at rest'):
        time_scaling(sine.sample, times, MotionLimitSet(payload=BROOM, grasp=GraspOptions(static_force=9.0,
                                                                                           kinetic_force=8.0)))
    with pytest.raises(ValueError, match='gravity alone'):
        time_scaling(sine.sample, times, MotionLimitSet(effort_limit=10.0, model=TABLE_3_2))
    with pytest.raises(ValueError, match='NaN'):
        time_scaling(lambda t: (t * np.nan, t, t), times, MotionLimitSet())
    with pytest.raises(ValueError):
        MotionLimitSet(velocity=-1.0)
    with pytest.raises(ValueError):
        GraspOptions(static_force=5.0, kinetic_force=6.0)


@pytest.mark.parametrize('reference', [PointToPoint((0.0, 1.0, -0.5), move_time=2.0, dwell=0.5),
                                       TimeScaled(SineReference(1.0, 2.0), 1.7),
                                       TimeScaled(PointToPoint((0.0, 1.0), move_time=1.0), 2.0)],
                         ids=['point-to-point', 'scaled-sine', 'scaled-point-to-point'])
def test_references_are_consistent_with_their_derivatives(reference) -> None:
    t = np.linspace(0.0, 12.0, 120001)
    q, qd, qdd = reference.sample(t)
    dt = t[1] - t[0]
    # Central differences: error O(dt^2 q''') -- here below 1e-5 rad/s and 1e-4 rad/s^2 for these paths.
    assert np.max(np.abs(np.gradient(q, dt)[1:-1] - qd[1:-1])) < 1e-5
    assert np.max(np.abs(np.gradient(qd, dt)[1:-1] - qdd[1:-1])) < 1e-3
    single = np.array([reference(x) for x in t[::997]])
    assert np.allclose(single, np.stack([q[::997], qd[::997], qdd[::997]], axis=1), rtol=0, atol=1e-12)


def test_point_to_point_stops_at_each_waypoint_with_the_minimum_jerk_peak_speed() -> None:
    move = PointToPoint((0.0, 1.0, -0.5), move_time=2.0, dwell=0.5)
    t = np.array([0.0, 0.5, 2.5, 3.0, 5.0, 5.5, 7.5])  # dwell starts and ends
    q, qd, qdd = move.sample(t)
    assert np.allclose(q, [0.0, 0.0, 1.0, 1.0, -0.5, -0.5, 0.0], atol=1e-12)
    assert np.allclose(qd, 0.0, atol=1e-12) and np.allclose(qdd, 0.0, atol=1e-12)
    _, qd_mid, _ = move.sample(np.array([1.5]))  # middle of the first move: 1.875 |dq| / T
    assert qd_mid[0] == pytest.approx(1.875 * 1.0 / 2.0)
