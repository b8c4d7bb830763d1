"""pbrc_node for the whole arm (robot:=irb140) over DDS: the six-joint law in lockstep with sim_node (one
composed process, as the suite deploys its fast path), a latched six-joint reference, run-time load data and
model_file, and the six-joint safety answers."""

from __future__ import annotations

import math
import re
import time

import numpy as np
from builtin_interfaces.msg import Duration
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from irb_common.qos import REFERENCE_QOS
from irb_control.reference_node import REFERENCE_TOPIC
from irb_model import JOINT_NAMES
from irb_model.arm import LoadData
from irb_model.robots import load_robot
from irb_model.trajectories import PointToPoint

START = np.array([0.0, 0.3, -0.3, 0.0, 0.5, 0.0])
FREQUENCIES = 2 * math.pi * np.array([0.2, 0.25, 0.3, 0.22, 0.27, 0.24])


def _reference(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """0.1 rad sines from rest-free START (q_d(0) = START, q_d'(0) = 0.1 w): six joints, different rates."""
    angle = FREQUENCIES * t[:, None]
    return (START + 0.1 * np.sin(angle), 0.1 * FREQUENCIES * np.cos(angle), -0.1 * FREQUENCIES**2 * np.sin(angle))


def _trajectory(duration: float, step: float = 0.01) -> JointTrajectory:
    t = np.arange(0.0, duration + step / 2, step)
    q, qd, qdd = _reference(t)
    msg = JointTrajectory(joint_names=list(JOINT_NAMES))
    for k, instant in enumerate(t):
        nanoseconds = round(instant * 1e9)
        msg.points.append(JointTrajectoryPoint(positions=q[k].tolist(), velocities=qd[k].tolist(),
                                               accelerations=qdd[k].tolist(),
                                               time_from_start=Duration(sec=nanoseconds // 1_000_000_000,
                                                                        nanosec=nanoseconds % 1_000_000_000)))
    return msg


def test_six_joint_pbrc_tracks_in_lockstep(compose, observer, tmp_path) -> None:
    """The composed sim_node (robot irb140, lockstep, 4 s) + pbrc_node (robot irb140, default gains 10/10/20):
    max |q~| after the first second below 1e-3 rad on every joint. The ROS-free run of the same law measured
    2.5e-4 (test_pbrc_arm.py); the reference here is 10 ms points extended with their q' and q'' in between
    (an error of |q_d'''| dt^3 / 6 <= 0.1 w^3 (0.01 s)^3 / 6 = 6e-8 rad), so what remains is the law's."""
    publisher = observer.node.create_publisher(JointTrajectory, REFERENCE_TOPIC, REFERENCE_QOS)
    publisher.publish(_trajectory(5.0))  # latched: the controller gets it when it subscribes
    log = tmp_path / 'run.npz'
    run = compose({'sim_node': {'robot': 'irb140', 'mode': 'lockstep', 'duration': 4.0, 'seed': 3,
                                'trajectory_log': str(log), 'initial_positions': START.tolist()},
                   'pbrc_node': {'robot': 'irb140'}})
    deadline = 120.0
    while run.process.poll() is None and deadline > 0:
        observer.spin_for(0.2)
        deadline -= 0.2
    assert run.wait(timeout=10) == 0, run.output()
    assert 'lockstep stalls 0' in run.output() and 'PBRC on irb140 joints joint_1' in run.output()
    with np.load(log) as data:
        t, q = data['t'], data['q']
    late = t >= 1.0
    error = np.abs(q[late] - _reference(t[late])[0]).max(axis=0)
    assert np.all(error < 1e-3), error


def test_arm_safety_load_data_and_model_file(launch, observer, tmp_path) -> None:
    """Real-time pbrc_node (robot irb140) fed by the test, holding START: at rest there it answers exactly g(q);
    a five-joint state and a NaN state are answered with six zeros; a state faster than joint 6's limit gives
    zeros and an ERROR naming it; load data and an identified model_file are taken at run time, a model_file of
    another arm is refused."""
    controller = launch('pbrc_node', {'robot': 'irb140', 'state_timeout': 5.0})
    publisher = observer.node.create_publisher(JointTrajectory, REFERENCE_TOPIC, REFERENCE_QOS)
    hold = JointTrajectory(joint_names=list(JOINT_NAMES), points=[JointTrajectoryPoint(
        positions=START.tolist(), velocities=[0.0] * 6, accelerations=[0.0] * 6,
        time_from_start=Duration(sec=600))])  # hold START for 10 minutes: at rest there, u = g(q) exactly
    publisher.publish(hold)
    states = observer.node.create_publisher(JointState, '/joint_states', 10)
    commands = observer.commands
    assert observer.spin_until(lambda: states.get_subscription_count() > 0
                               and observer.node.count_publishers('/effort_controller/commands') > 0, 60.0), \
        controller.output()
    observer.spin_for(0.5)  # the endpoints matched both ways

    def answer(names, position, velocity) -> list[float]:
        commands.clear()
        msg = JointState(name=names, position=position, velocity=velocity)
        msg.header.stamp.sec = 1
        for _ in range(100):  # again every 0.1 s until answered (the same state: the same answer)
            states.publish(msg)
            if observer.spin_until(lambda: len(commands) > 0, 0.1):
                break
        assert commands, controller.output()
        return list(commands[-1])

    arm = load_robot('irb140')
    good = answer(list(JOINT_NAMES), START.tolist(), [0.0] * 6)
    assert np.allclose(good, arm.gravity(START), rtol=1e-9, atol=1e-9), 'at rest on the reference: u = g(q)'
    assert answer(list(JOINT_NAMES[:5]), START[:5].tolist(), [0.0] * 5) == [0.0] * 6
    assert answer(list(JOINT_NAMES), [math.nan] + START[1:].tolist(), [0.0] * 6) == [0.0] * 6
    assert answer(list(JOINT_NAMES), START.tolist(), [0.0] * 5 + [50.0]) == [0.0] * 6
    assert observer.spin_until(lambda: 'joint_6' in controller.output() and 'velocity limit' in
                               controller.output(), 5.0), controller.output()

    def set_parameters(values: dict) -> list:
        request = SetParameters.Request(parameters=[Parameter(name=k, value=v) for k, v in values.items()])
        response = observer.call(SetParameters, '/pbrc_node/set_parameters', request)
        assert response is not None, '/pbrc_node/set_parameters did not answer'
        return response.results

    def double(x: float) -> ParameterValue:
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=x)

    def text(x: str) -> ParameterValue:
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=x)

    assert all(r.successful for r in set_parameters({'payload.mass': double(5.0)}))
    loaded = answer(list(JOINT_NAMES), START.tolist(), [0.0] * 6)
    # 5 kg at the flange (load data): the controller now holds the loaded arm's gravity
    assert np.allclose(loaded, arm.with_payload(LoadData(5.0)).gravity(START), rtol=1e-9, atol=1e-9)
    identified = tmp_path / 'identified.urdf'
    identified.write_text(arm.urdf())
    assert all(r.successful for r in set_parameters({'model_file': text(str(identified))}))
    other = tmp_path / 'tx40.urdf'
    other.write_text(load_robot('data/tx40/tx40.urdf').urdf())
    results = set_parameters({'model_file': text(str(other))})
    assert not results[0].successful
    assert controller.stop() == 0 and 'Traceback' not in controller.output()


def test_reference_node_drives_the_arm_through_waypoints(launch, compose, tmp_path) -> None:
    """reference_node robot:=irb140 (minimum-jerk moves through two six-joint waypoints) + pbrc_node + sim_node,
    composed, lockstep: while the reference dwells at the second waypoint the arm is there within 1e-3 rad on
    every joint. Moves of 0.2 s are slowed by the limiter, which names the binding joint."""
    first, second = START.tolist(), [0.5, 0.5, -0.1, 0.6, 0.2, 1.0]
    log = tmp_path / 'run.npz'
    run = compose({'sim_node': {'robot': 'irb140', 'mode': 'lockstep', 'duration': 3.0, 'trajectory_log': str(log),
                                'initial_positions': first},
                   'reference_node': {'robot': 'irb140', 'trajectory': 'point_to_point',
                                      'arm.waypoints': first + second, 'move_time': 2.0, 'dwell': 0.5,
                                      'duration': 6.0},
                   'pbrc_node': {'robot': 'irb140'}})
    assert run.wait(timeout=120) == 0, run.output()
    assert 'within all limits' in run.output(), run.output()
    with np.load(log) as data:
        t, q = data['t'], data['q']
    dwelling = (t >= 2.6) & (t <= 2.95)  # the reference sits at the second waypoint from 2.5 s to 3.0 s
    assert np.all(np.abs(q[dwelling] - second).max(axis=0) < 1e-3), np.abs(q[dwelling] - second).max(axis=0)
    fast = launch('reference_node', {'robot': 'irb140', 'trajectory': 'point_to_point',
                                     'arm.waypoints': first + second, 'move_time': 0.2, 'duration': 2.0})
    deadline = 30.0
    while 'time_scale=' not in fast.output() and deadline > 0:
        time.sleep(0.2)
        deadline -= 0.2
    assert 'slowed down by' in fast.output() and 'of joint_' in fast.output(), fast.output()
    assert fast.stop() == 0


CYCLE_WAYPOINTS = ([0.0, 0.3, -0.3, 0.0, 0.5, 0.0], [0.6, 0.6, 0.0, 0.5, 0.9, 0.8])
CYCLE_TIME = 2.5  # s: two 1 s moves and two 0.25 s dwells


def _cycle_launch(compose, tmp_path, name: str, duration: float, pbrc: dict):
    """sim_node + reference_node (the two waypoints, cycled) + pbrc_node, composed, lockstep, started: (the
    process, its trajectory log path)."""
    log = tmp_path / f'{name}.npz'
    first, second = CYCLE_WAYPOINTS
    return compose({'sim_node': {'robot': 'irb140', 'mode': 'lockstep', 'duration': duration,
                                 'trajectory_log': str(log), 'initial_positions': first},
                    'reference_node': {'robot': 'irb140', 'trajectory': 'point_to_point',
                                       'arm.waypoints': first + second, 'move_time': 1.0, 'dwell': 0.25,
                                       'duration': duration + 2.0},
                    'pbrc_node': {'robot': 'irb140', **pbrc}}, name), log


def _cycle_result(run, log) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """Wait for the run: (t, q, q_d of the reference, the process output)."""
    assert run.wait(timeout=180) == 0, run.output()
    assert 'within all limits' in run.output(), run.output()  # the limiter left the cycle as it is
    with np.load(log) as data:
        t, q = data['t'], data['q']
    return t, q, PointToPoint(tuple(map(tuple, CYCLE_WAYPOINTS)), 1.0, 0.25).sample(t)[0], run.output()


def test_adaptation_lowers_the_error_cycle_after_cycle(compose, tmp_path) -> None:
    """pbrc_node adaptation = 1 with every standard parameter 20 % low (a model_file written from the
    description): over four 2.5 s cycles of the same motion the largest joint error of each cycle falls below the
    one before, and the last cycle's is below the non-adaptive controller's (same model, same run)."""
    from irb_control.arm_scenarios import scaled
    from irb_model.urdf import with_dynamics

    arm = load_robot('irb140')
    low = tmp_path / 'low.urdf'
    low.write_text(with_dynamics(arm.urdf(), scaled(arm, 0.8)))
    per_cycle = {}
    for gamma in (1.0, 0.0):
        t, q, q_d, _ = _cycle_result(*_cycle_launch(compose, tmp_path, f'adapt{gamma:g}', 4 * CYCLE_TIME,
                                                    {'model_file': str(low), 'adaptation': gamma}))
        error = np.abs(q - q_d).max(axis=1)
        per_cycle[gamma] = [float(error[(t >= k * CYCLE_TIME) & (t < (k + 1) * CYCLE_TIME)].max()) for k in range(4)]
    adaptive, fixed = per_cycle[1.0], per_cycle[0.0]
    assert all(b < a for a, b in zip(adaptive, adaptive[1:], strict=False)), adaptive
    assert adaptive[-1] < fixed[-1], (adaptive, fixed)


def test_a_payload_attached_in_motion_stays_within_the_lyapunov_bound(compose, observer, tmp_path) -> None:
    """While the arm moves, the simulated arm picks up its 6 kg rated payload (sim_node payload:=rated at run
    time) and then pbrc_node gets the load data (payload.*): between the two the law lacks the payload's torque
    d = ID_loaded - ID_empty, so by arm_scenarios.lyapunov_bound (lambda2 = lambda1 = 10, K' = 20 M_ii(0)) every
    joint's error stays within sqrt(n_max/n_min) max|K'^(-1/2) d| / (sqrt(K'_i) lambda1), d and M over the
    reference; and once both know the load the arm tracks within 1e-3 rad again."""
    from irb_control.arm_scenarios import lyapunov_bound
    from irb_control.pbrc import ArmPbrcModel
    from irb_model.robots import payload_data

    duration = 4 * CYCLE_TIME
    run, log = _cycle_launch(compose, tmp_path, 'pick', duration, {})
    load = payload_data('irb140', 'rated')
    # The clients are matched before the arm moves: the lockstep run goes as fast as the CPU allows, so only
    # the requests' round trips, not discovery, fall between 0.6 s and the changes.
    clients = {node: observer.node.create_client(SetParameters, f'/{node}/set_parameters')
               for node in ('sim_node', 'pbrc_node')}
    assert all(client.wait_for_service(timeout_sec=30.0) for client in clients.values()), run.output()

    def doubles(values) -> ParameterValue:
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=list(values))

    changes = {'sim_node': {'payload': ParameterValue(type=ParameterType.PARAMETER_STRING, string_value='rated')},
               'pbrc_node': {'payload.mass': ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                            double_value=load.mass),
                             'payload.com': doubles(load.com), 'payload.inertia': doubles(load.inertia)}}
    assert observer.spin_until(lambda: observer.states and observer.states[-1].stamp_ns > 0.6e9, 60.0), run.output()
    futures = [clients[node].call_async(SetParameters.Request(parameters=[Parameter(name=k, value=v)
                                                                          for k, v in values.items()]))
               for node, values in changes.items()]
    assert observer.spin_until(lambda: all(f.done() for f in futures), 10.0)
    for future in futures:
        assert all(r.successful for r in future.result().results), [r.reason for r in future.result().results]
    t, q, q_d, output = _cycle_result(run, log)
    attached = [float(x) for x in re.findall(r'payload now rated at t = ([\d.]+) s', output)]
    known = [float(x) for x in re.findall(rf'with {load.mass:g} kg load data at t = ([\d.]+) s', output)]
    assert attached and known, output
    both = max(attached[0], known[0])
    assert both < duration - CYCLE_TIME, output  # a whole cycle after both know the payload (the run's last)
    arm = load_robot('irb140')
    loaded = arm.with_payload(load)
    empty_law, loaded_law = ArmPbrcModel(arm), ArmPbrcModel(loaded)
    states = list(zip(*(x[::10] for x in PointToPoint(tuple(map(tuple, CYCLE_WAYPOINTS)), 1.0, 0.25).sample(t)),
                      strict=True))
    disturbances = np.array([loaded_law.model_torque(a, b, c, b) - empty_law.model_torque(a, b, c, b)
                             for a, b, c in states])
    masses = np.array([m for a, _, _ in states for m in (arm.mass_matrix(a), loaded.mass_matrix(a))])
    bound = lyapunov_bound(20.0 * empty_law.inertia, 10.0, disturbances, masses)
    error = np.abs(q - q_d)
    assert np.all(error.max(axis=0) <= bound), (error.max(axis=0), bound)
    settled = t > duration - CYCLE_TIME  # the last cycle: both know the payload (asserted above)
    assert error[settled].max() < 1e-3, error[settled].max(axis=0)
