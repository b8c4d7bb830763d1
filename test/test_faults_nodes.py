"""Fault injection on running nodes over DDS: pauses (SIGSTOP/SIGCONT), kill -9, malformed messages of every
subscribed type, command floods. Each case asserts its bound and records a row of the fault table."""

from __future__ import annotations

import math
import signal
import time

import numpy as np
import pytest
from fault_table import record
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from irb_common.observer import Observer
from irb_common.qos import REFERENCE_QOS, STREAM_QOS
from irb_control.reference_node import REFERENCE_TOPIC
from irb_model import JOINT_NAMES

pytestmark = pytest.mark.faults
RATE = 1000.0
WATCHDOG = 0.1  # s, sim_node's watchdog_timeout in these runs


@pytest.fixture
def observer(ros_context):
    obs = Observer(ros_context)
    yield obs
    obs.close()


def _longest_zero_run(efforts: list[float]) -> int:
    best = run = 0
    for effort in efforts:
        run = run + 1 if effort == 0.0 else 0
        best = max(best, run)
    return best


def _by_stamp(observer: Observer) -> tuple[np.ndarray, np.ndarray]:
    states = {s.stamp_ns: s.effort[5] for s in observer.states}
    stamps = np.array(sorted(states))
    return stamps, np.array([states[k] for k in stamps])


def test_pausing_and_killing_the_controller_and_the_simulator(launch, observer) -> None:
    """pd_node holds 1 rad on the real-time sim_node. A paused controller gets zero torque from the simulator's
    watchdog after watchdog_timeout; a paused simulator catches up (pauses up to 0.5 s) without losing a state
    at a reliable subscriber; a killed controller leaves zero torque for good."""
    sim = launch('sim_node', {'watchdog_timeout': WATCHDOG, 'diagnostics_period': 0.2})
    controller = launch('pd_node', {'reference.position': 1.0, 'gravity_compensation': True})
    assert observer.spin_until(lambda: sum(s.effort[5] != 0.0 for s in observer.states) > 300, 30.0), sim.output()

    pause = 0.5  # s of wall time = 500 simulated steps (real time)
    observer.states.clear()
    observer.spin_for(0.2)
    controller.process.send_signal(signal.SIGSTOP)
    observer.spin_for(pause)
    controller.process.send_signal(signal.SIGCONT)
    assert observer.spin_until(lambda: observer.states[-1].effort[5] != 0.0, 10.0)
    observer.spin_for(0.2)
    stamps, efforts = _by_stamp(observer)
    # The last command applies for watchdog_timeout s, then zero until commands return: at least
    # (pause - watchdog) x rate zero steps, less one 20 ms scheduling slack at each end.
    assert _longest_zero_run(list(efforts)) >= (pause - WATCHDOG - 0.04) * RATE
    assert np.all(np.diff(stamps) == 1_000_000), 'no state lost at the subscriber'
    record('nodes', 'SIGSTOP pd_node 0.5 s (1 kHz, real time)', 1,
           f'zero torque after the {WATCHDOG:g} s watchdog for {_longest_zero_run(list(efforts))} steps; resumed',
           '0 states', f'>= {(pause - WATCHDOG - 0.04) * RATE:.0f} zero steps')

    sim_pause = 0.3
    observer.states.clear()
    observer.spin_for(0.2)
    sim.process.send_signal(signal.SIGSTOP)
    observer.spin_for(sim_pause)
    sim.process.send_signal(signal.SIGCONT)
    observer.spin_for(1.0)
    stamps, _ = _by_stamp(observer)
    assert np.all(np.diff(stamps) == 1_000_000), 'the catch-up steps all reach a reliable subscriber (depth 1000)'
    assert stamps[-1] - stamps[0] >= 1.3e9, 'the simulator caught up with the pause'
    record('nodes', 'SIGSTOP sim_node 0.3 s', 1, 'catches up (steps due are taken on resume)', '0 states',
           'gap-free stamps')

    # Fast DDS may hold a reliable writer back for a while after one of its readers died without a goodbye
    # (kill -9 leaves its shared-memory port behind; the states catch up afterwards), and the first states heard
    # may be older than the kill (the backlog), so where the torque turns zero is not known from here (the
    # paused-controller case above times the watchdog). What the kill must give is zero torque from the first zero
    # on, for good: wait for 800 steps after the first zero (reported; bounded by Fast DDS's participant lease, 20 s
    # by default, after which a writer drops a dead reader), then check every one.
    controller.process.send_signal(signal.SIGKILL)
    controller.process.wait(timeout=10)
    killed = time.monotonic()
    observer.states.clear()

    def steps_since_first_zero() -> int:
        zeros = [s.stamp_ns for s in observer.states if s.effort[5] == 0.0]
        first = min(zeros, default=None)
        return 0 if first is None else len({s.stamp_ns for s in observer.states if s.stamp_ns >= first})

    assert observer.spin_until(lambda: steps_since_first_zero() >= 800, 35.0), \
        f'{steps_since_first_zero()} steps from the first zero torque in 35 s after kill -9 of the controller'
    waited = time.monotonic() - killed
    _, efforts = _by_stamp(observer)
    zero = np.flatnonzero(efforts == 0.0)
    assert np.all(efforts[zero[0]:] == 0.0), 'zero torque for good once the dead controller\'s command is stale'
    record('nodes', 'kill -9 pd_node', 1, f'zero torque for good ({efforts.size - zero[0]} zero steps heard, '
           f'{efforts.size} states in {waited:.1f} s)', '-', 'zero from the first zero on')
    assert sim.stop() == 0 and 'Traceback' not in sim.output()


def _bad_commands() -> list[list[float]]:
    return [[], [math.nan], [math.inf], [-math.inf], [1.0, 2.0], [1e308, 1e308], [0.0] * 10_000]


def _bad_states() -> list[JointState]:
    def state(names, position, velocity, effort) -> JointState:
        return JointState(name=names, position=position, velocity=velocity, effort=effort)

    six = list(JOINT_NAMES)
    return [state([], [], [], []), state(six[:5], [0.0] * 5, [0.0] * 5, [0.0] * 5),
            state(six, [0.0] * 6, [0.0] * 3, [0.0] * 6), state(six, [0.0] * 5 + [math.nan], [0.0] * 6, [0.0] * 6),
            state(six, [0.0] * 6, [0.0] * 5 + [math.inf], [0.0] * 6), state(six, [0.0] * 6, [0.0] * 5 + [1e300], [])]


def _bad_references() -> list[JointTrajectory]:
    def point(q, qd=(), qdd=(), t=0.0) -> JointTrajectoryPoint:
        p = JointTrajectoryPoint(positions=list(q), velocities=list(qd), accelerations=list(qdd))
        p.time_from_start.sec, p.time_from_start.nanosec = int(t), round((t % 1) * 1e9)
        return p

    return [JointTrajectory(joint_names=['joint_6'], points=[]),
            JointTrajectory(joint_names=['joint_1'], points=[point([0.0])]),
            JointTrajectory(joint_names=['joint_6'], points=[point([0.0, 1.0])]),
            JointTrajectory(joint_names=['joint_6'], points=[point([math.nan])]),
            JointTrajectory(joint_names=['joint_6'], points=[point([0.0], [math.inf])]),
            JointTrajectory(joint_names=['joint_6'], points=[point([0.0], t=1.0), point([0.1], t=0.5)])]


GARBAGE = [b'', b'\x00', b'\x00\x01\x00\x00' + b'\xff' * 16, bytes(range(256)) * 4]


def test_malformed_messages_of_every_subscribed_type(launch, observer) -> None:
    """Every topic a node subscribes gets wrong sizes, NaN/inf, absurd values and undecodable CDR bytes: each
    node stays up, counts or answers safely, and no non-finite or unbounded torque is ever sent."""
    sim = launch('sim_node', {'diagnostics_period': 0.2})
    pbrc = launch('pbrc_node', {'effort_limit': 50.0})
    ident = launch('ident_node', {})
    node = observer.node
    commands = node.create_publisher(Float64MultiArray, '/effort_controller/commands', STREAM_QOS)
    states = node.create_publisher(JointState, '/joint_states', STREAM_QOS)
    references = node.create_publisher(JointTrajectory, REFERENCE_TOPIC, REFERENCE_QOS)
    # The observer itself subscribes to commands and states: wait for it plus sim_node; pbrc_node, ident_node.
    assert observer.spin_until(lambda: commands.get_subscription_count() >= 2 and states.get_subscription_count()
                               >= 3 and references.get_subscription_count() >= 1, 30.0), pbrc.output()
    def sim_reports() -> list[dict]:
        return [{kv.key: kv.value for kv in d.values} for d in observer.diagnostics if d.name.startswith('sim_node')]

    sent = 0
    for _ in range(3):
        for data in _bad_commands():
            commands.publish(Float64MultiArray(data=data))
            sent += 1
        for msg in _bad_states():
            states.publish(msg)
        for msg in _bad_references():
            references.publish(msg)
        observer.spin_for(0.2)
    observer.spin_until(lambda: sim_reports() and int(sim_reports()[-1]['commands_rejected']) >= sent, 20.0)
    typed_rejected = int(sim_reports()[-1]['commands_rejected'])
    # Undecodable CDR on each subscribed topic, from publishers of their own (a reader may stop acknowledging a
    # writer that sent it garbage): dropped by the middleware, the nodes unharmed.
    garbage = [node.create_publisher(t, topic, qos) for t, topic, qos in (
        (Float64MultiArray, '/effort_controller/commands', STREAM_QOS), (JointState, '/joint_states', STREAM_QOS),
        (JointTrajectory, REFERENCE_TOPIC, REFERENCE_QOS))]
    observer.spin_until(lambda: [g.get_subscription_count() for g in garbage] >= [2, 3, 1], 10.0)
    for raw in GARBAGE:
        for publisher in garbage:
            publisher.publish(raw)
    observer.spin_for(0.5)
    for publisher in garbage:
        node.destroy_publisher(publisher)
    for data in _bad_commands():  # and the simulator still judges commands afterwards
        commands.publish(Float64MultiArray(data=data))
        sent += 1

    observer.spin_until(lambda: sim_reports() and int(sim_reports()[-1]['commands_rejected']) >= sent, 20.0)
    for process in (sim, pbrc, ident):
        assert process.running(), process.output()
        assert 'Traceback' not in process.output(), process.output()
    sims = sim_reports()
    assert typed_rejected == 3 * len(_bad_commands()), 'every malformed command was counted'
    assert sims and int(sims[-1]['commands_rejected']) == sent, 'and after the garbage too'
    # The observer hears its own bad commands too (lengths != 1 and the three non-finite singles of each round);
    # every other command is pbrc_node's: finite and within its effort_limit.
    singles = [command[0] for command in observer.commands if len(command) == 1]
    finite = [u for u in singles if math.isfinite(u)]
    assert len(finite) > 100 and all(abs(u) <= 50.0 for u in finite)
    assert len(singles) - len(finite) <= 4 * 3, 'no non-finite command but the test\'s own'
    stamps = [s.stamp_ns for s in observer.states if len(s.name) == 6 and s.effort]
    assert len(stamps) > 1000, 'the simulator kept publishing'
    record('nodes', 'malformed messages on every subscribed topic (commands, states, references; NaN/inf, sizes, '
           '1e300, 10k elements, undecodable CDR)', 4 * len(_bad_commands()) + 3 * (len(_bad_states())
                                                         + len(_bad_references())) + 3 * len(GARBAGE),
           f'all nodes up; {sims[-1]["commands_rejected"]} commands rejected; every torque finite, <= limit',
           '-', 'abs(u) <= effort_limit')


def test_a_command_flood_does_not_stop_the_simulator(launch, observer) -> None:
    """20000 commands as fast as one publisher sends them: the real-time simulator never stalls (no gap of 0.5 s,
    its catch-up limit, between two states), loses no state, and is back at its real-time rate once the flood is
    over. Its rate during the flood is reported, not bounded: the flooding publisher and the 1 kHz stepping share
    two cores, and how much of them the publisher takes is the machine's (2026-12-17: 0.69 s simulated in a 3.1 s
    flood on CI, the whole rate on the machines of earlier runs)."""
    sim = launch('sim_node', {'diagnostics_period': 0.2})
    assert observer.spin_until(lambda: len(observer.states) > 100, 30.0), sim.output()
    publisher = observer.command_publisher()
    observer.states.clear()
    started = time.monotonic()
    message = Float64MultiArray(data=[1.0])
    for k in range(20_000):
        publisher.publish(message)
        if k % 500 == 0:
            observer.spin_for(0.0)
    ended = time.monotonic()
    observer.spin_for(1.5)
    stamps = np.array(sorted({s.stamp_ns for s in observer.states}))
    arrivals = np.array([s.received for s in observer.states])
    after = np.array([(s.received, s.stamp_ns) for s in observer.states if s.received > ended + 0.5])
    assert sim.running() and 'Traceback' not in sim.output()
    assert np.all(np.diff(stamps) == 1_000_000), 'no state lost during the flood'
    assert np.diff(arrivals).max() < 0.5, f'the simulator stalled for {np.diff(arrivals).max():.2f} s'
    # Over the last second, the stamps advance at least at real time (faster while it catches up). What the
    # observer sees is that rate blurred by delivery: the first and last arrivals of the window may each be late by
    # up to the largest arrival gap in it, so the measured rate is at least 1 - 2 gap / window.
    window = after[-1, 0] - after[0, 0]
    recovered = (after[-1, 1] - after[0, 1]) * 1e-9 / window
    jitter = np.diff(after[:, 0]).max()
    assert recovered >= 1.0 - 2.0 * jitter / window, (recovered, jitter, window)
    flood = ended - started
    simulated, wall = (stamps[-1] - stamps[0]) * 1e-9, arrivals.max() - started
    record('nodes', f'command flood: 20000 commands in {flood:.2f} s', 20_000,
           f'simulated {simulated:.2f} s in {wall:.2f} s from the flood on, {recovered:.2f}x real time after; no state '
           f'lost; longest gap {np.diff(arrivals).max():.3f} s', '0 states', 'no stall >= 0.5 s; real time after')


NODES = ('sim_node', 'pd_node', 'pbrc_node', 'reference_node', 'excitation_node', 'recorder_node', 'ident_node')


def test_every_node_refuses_unknown_parameters_and_bad_params_files(launch, tmp_path) -> None:
    """Issue 8 cases 6 and 7 on every node: a typo from -p or from the node's params-file section, a missing
    and a malformed params file: one line on stderr, exit code 2, nothing started."""
    malformed = tmp_path / 'malformed.yaml'
    malformed.write_text('node: {ros__parameters: [\n')
    cases = []
    for name in NODES:
        typo = tmp_path / f'{name}.yaml'
        typo.write_text(f'{name}:\n  ros__parameters:\n    no_such_parameter: 1\n')
        cases += [(name, {'diagnostics_perod': 1.0}, (), 'unknown parameter diagnostics_perod'),
                  (name, None, ('--ros-args', '--params-file', str(typo)), 'unknown parameter no_such_parameter'),
                  (name, None, ('--ros-args', '--params-file', str(tmp_path / 'missing.yaml')), 'No such file'),
                  (name, None, ('--ros-args', '--params-file', str(malformed)), 'not valid YAML')]
    processes = [(launch(name, parameters, extra_args=extra, name=f'{name}-{k}'), name, message)
                 for k, (name, parameters, extra, message) in enumerate(cases)]
    for process, name, message in processes:
        assert process.wait(timeout=60) == 2, process.output()
        lines = [line for line in process.output().splitlines() if not line.startswith('[INFO]')]
        assert len(lines) == 1 and lines[0].startswith(f'{name}: ') and message in lines[0], process.output()
    record('parameters', 'every node: unknown name (-p, params file), missing / malformed params file',
           len(cases), 'exit 2, one line each', '-', 'no node ran')
