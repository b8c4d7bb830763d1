"""sim_node simulating the whole arm (robot:=irb140) over DDS: real-time rate, six joints, end stops, lockstep
determinism with pd_node's six-joint PD + gravity, command checks, a commanded subset with the rest held."""

from __future__ import annotations

import math
import time

import numpy as np
import pinocchio as pin
import pytest

from irb_common.observer import real_time_drift
from irb_model import JOINT_NAMES
from irb_model.arm_plant import END_STOP_FREQUENCY
from irb_model.robots import load_robot

IRB140 = load_robot('irb140')


def test_real_time_arm_without_commands_falls_onto_its_end_stops(launch, observer, tmp_path) -> None:
    log = tmp_path / 'run.npz'
    sim = launch('sim_node', {'robot': 'irb140', 'diagnostics_period': 0.2, 'initial_positions': [0.0] * 6,
                              'trajectory_log': str(log)})
    assert observer.spin_until(lambda: len(observer.states) > 10, 30.0), sim.output()
    before = observer.latest_report('sim_node', wait=5.0)
    overruns_before, lag_before = int(before.get('overruns', 0)), float(before.get('lag', 0.0))
    observer.states.clear()
    observer.spin_for(4.0)  # and on until 4 s of simulated time (the fall onto the stop): a loaded machine is slower
    assert observer.spin_until(lambda: observer.states[-1].stamp_ns - observer.states[0].stamp_ns >= 3.99e9, 60.0)
    states = observer.states
    assert all(s.name == list(JOINT_NAMES) and len(s.position) == len(s.effort) == 6 for s in states)
    drift, span = real_time_drift(states)
    # The 5 %: never ahead; behind only by what the simulator says (its lag and overruns: the machine
    # gave it less than it needs, test_sim_node.py's rate case).
    assert drift > -0.05 * span, f'{1 - drift / span:.3f} x real time: ahead'
    after = observer.latest_report('sim_node', wait=5.0)
    overran = int(after.get('overruns', 0)) > overruns_before
    unexplained = drift - (float(after.get('lag', 0.0)) - lag_before)  # behind by more than its reported lag
    assert unexplained < 0.05 * span or overran, \
        f'{1 - drift / span:.3f} x real time, lag {after.get("lag")} s, no overrun reported'
    assert np.mean(np.diff(np.array([s.stamp_ns for s in states])) == 1_000_000) > 0.99
    # Unpowered (the watchdog's zero torque) the arm falls: joint 3 swings onto its +50 deg stop. A critically
    # damped stop at f_s gives way by at most v/w_s (impact at speed v) + tau_gravity/k (the static load).
    # The fall is judged from the simulator's own record from t = 0 (the states reach the observer only after
    # discovery, and this window starts after a wall-clock wait: on a slow start both can begin after the fall).
    # The diagnostics say so: ERROR while beyond the range (a few ms at the impact, maybe before this observer was
    # matched), and every report from then on names the joints that hit a stop
    assert observer.spin_until(lambda: 'joint_3' in observer.latest_diagnostic_values().get('end_stops_hit', ''),
                               30.0), observer.latest_diagnostic_values()
    assert sim.stop() == 0, sim.output()
    with np.load(log) as data:
        fall = data['t'] <= 4.0
        q, velocity = data['q'][fall], np.max(np.abs(data['qd'][fall]), axis=0)
    omega = 2 * math.pi * END_STOP_FREQUENCY
    stiffness = omega**2 * np.diag(IRB140.mass_matrix(np.zeros(6)))
    gravity = np.max(np.abs([IRB140.gravity(x) for x in q[::100]]), axis=0)
    bound = velocity / omega + gravity / stiffness
    upper, lower = IRB140.limits['upper'], IRB140.limits['lower']
    assert np.all(q.max(axis=0) <= upper + bound + 1e-9) and np.all(q.min(axis=0) >= lower - bound - 1e-9)
    assert q[:, 2].max() == pytest.approx(upper[2], abs=bound[2] + 1e-9), 'joint 3 reaches its stop'
    assert 'end stop: joint_3 beyond the working range' in sim.output()


def _lockstep_run(compose, tmp_path, name: str) -> dict[str, np.ndarray]:
    log = tmp_path / f'{name}.npz'
    run = compose({'sim_node': {'robot': 'irb140', 'mode': 'lockstep', 'duration': 2.0, 'seed': 11,
                                'trajectory_log': str(log), 'noise.position_std': 1e-5, 'noise.velocity_std': 1e-4,
                                'noise.torque_std': 0.05},
                   'pd_node': {'robot': 'irb140', 'gravity_compensation': True,
                               'arm.positions': [0.3, 0.2, -0.2, 0.5, 0.4, 1.0]}}, name)
    assert run.wait(timeout=120) == 0, run.output()
    assert 'lockstep stalls 0' in run.output()
    with np.load(log) as data:
        return {key: data[key] for key in ('t', 'q', 'qd', 'q_measured', 'effort')}


def test_lockstep_arm_runs_are_bit_identical_and_the_pd_reaches_its_set_points(compose, tmp_path) -> None:
    first, second = (_lockstep_run(compose, tmp_path, name) for name in ('a', 'b'))
    for key in first:
        assert np.array_equal(first[key], second[key]), key
    assert first['q'].shape == (2001, 6)
    target = np.array([0.3, 0.2, -0.2, 0.5, 0.4, 1.0])
    # A 5 Hz loop settles in about 4 / (2 pi 5) s; what is left is friction against the PD's stiffness:
    # |e_i| <= Fs_i / kp_i (the breakaway friction it must overcome), plus the torque noise's share.
    arm = IRB140
    kp = (2 * math.pi * 5.0) ** 2 * np.diag(arm.mass_matrix(np.zeros(6)))
    breakaway = np.maximum(arm.drives.stribeck_static, arm.drives.coulomb)
    assert np.all(np.abs(first['q'][-1] - target) <= breakaway / kp + 3 * 0.05 / kp + 1e-4)


def test_arm_commands_are_checked_and_a_subset_is_commanded_with_the_rest_held(launch, observer) -> None:
    hold = [0.2, 0.1, -0.3, 0.4, 0.5, 0.0]
    sim = launch('sim_node', {'robot': 'irb140', 'joints': ['joint_6'], 'initial_positions': hold,
                              'diagnostics_period': 0.2})
    assert observer.spin_until(lambda: len(observer.states) > 10, 30.0), sim.output()
    for _ in range(20):
        observer.publish([0.5, 0.5])  # two values for one commanded joint: rejected
        observer.spin_for(0.01)
    def driven() -> list:
        return [s for s in observer.states if abs(s.effort[5] - 1.0) <= 1e-12]

    published, deadline = 0, time.monotonic() + 30.0
    while (published < 100 or len(driven()) <= 100) and time.monotonic() < deadline:
        observer.publish([1.0])  # 1 N m, well above joint 6's breakaway friction (0.23 N m): it turns
        published += 1
        observer.spin_for(0.01)
    # The counts come with the next diagnostics (every 0.2 s): wait for them rather than read the last one.
    def counted(key: str) -> int:
        return int(observer.latest_report('sim_node').get(key, -1))

    assert observer.spin_until(lambda: counted('commands_rejected') >= 20 and counted('commands_received') > 50,
                               5.0), observer.latest_report('sim_node')
    turning = driven()
    assert len(turning) > 100, 'joint 6 applies the commanded 1 N m'
    # Joints 1-5 stay at their hold positions (a 50 Hz holding servo with gravity compensation); joint 6 turns.
    assert all(np.allclose(s.position[:5], hold[:5], atol=2e-3) for s in turning)
    assert turning[-1].velocity[5] > 0.0


def test_robot_description_and_tf_show_the_moving_arm(launch, observer) -> None:
    """/robot_description (latched) loads back as the same arm; /tf composed from base_link gives link_6 where
    the model's forward kinematics puts it for the /joint_states of the same stamp; /tf_static has tool0."""
    pytest.importorskip('tf2_msgs', reason='tf2_msgs is generated by make setup only where cmake and g++ exist')
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from tf2_msgs.msg import TFMessage

    from irb_model.arm import load_urdf

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    descriptions, tf, tf_static = [], [], []
    node = observer.node
    node.create_subscription(String, '/robot_description', lambda m: descriptions.append(m.data), latched)
    node.create_subscription(TFMessage, '/tf', tf.append, 100)
    node.create_subscription(TFMessage, '/tf_static', tf_static.append, latched)
    start = [0.3, 0.2, -0.4, 0.5, 0.6, 0.7]
    sim = launch('sim_node', {'robot': 'irb140', 'tf_rate': 100.0, 'initial_positions': start})
    assert observer.spin_until(lambda: descriptions and tf_static and len(tf) > 20 and observer.states, 30.0), (
        sim.output())
    arm = load_urdf(descriptions[0], 'irb140')
    q = np.array([0.1, 0.2, -0.3, 0.4, 0.5, 0.6])
    assert np.array_equal(arm.inverse_dynamics(q, q, q), IRB140.inverse_dynamics(q, q, q))
    assert {(t.header.frame_id, t.child_frame_id) for t in tf_static[0].transforms} == {
        ('link_6', 'flange'), ('flange', 'tool0')}
    states = {s.stamp_ns: s for s in observer.states}
    message = next(m for m in reversed(tf) if (m.transforms[0].header.stamp.sec * 10**9
                                                + m.transforms[0].header.stamp.nanosec) in states)
    stamp = message.transforms[0].header.stamp.sec * 10**9 + message.transforms[0].header.stamp.nanosec
    pose, frame = np.eye(4), 'base_link'
    by_parent = {t.header.frame_id: t for t in message.transforms}
    while frame in by_parent:
        t = by_parent[frame]
        r = t.transform.rotation
        step = np.eye(4)
        step[:3, :3] = pin.Quaternion(r.w, r.x, r.y, r.z).toRotationMatrix()
        step[:3, 3] = [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]
        pose, frame = pose @ step, t.child_frame_id
    assert frame == 'link_6'
    expected = IRB140.forward_kinematics(states[stamp].position, 'link_6')
    assert np.allclose(pose, expected, atol=1e-9)
