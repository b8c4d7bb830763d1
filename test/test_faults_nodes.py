"""Fault injection on running nodes over DDS: pauses (SIGSTOP/SIGCONT), kill -9, malformed messages of every
subscribed type, command floods. Each case asserts its bound and records a row of the fault table."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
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


def _held_then_zero(efforts: np.ndarray) -> tuple[int, int, bool]:
    """Around the longest run of zero torque in one state per step: how many steps the last command before it
    held (one value repeated), how long the zeros lasted, and whether a command came back after them."""
    zero = np.concatenate(([0], (efforts == 0.0).astype(int), [0]))
    starts, ends = np.flatnonzero(np.diff(zero) == 1), np.flatnonzero(np.diff(zero) == -1)
    longest = int(np.argmax(ends - starts))
    start, end = int(starts[longest]), int(ends[longest])
    held = 0  # efforts[start - 1 - held] is the last command's value for held = 0, 1, ...
    while start - held - 1 >= 0 and efforts[start - held - 1] == efforts[start - 1] != 0.0:
        held += 1
    return held, end - start, end < efforts.size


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
    assert np.all(np.diff(stamps) == 1_000_000), 'no state lost at the subscriber'
    # By the stamps (simulated time, whatever the machine's pace): the last command applies for watchdog_timeout
    # s, W or W + 1 steps (its age k dt - k0 dt <= 0.1 s holds at k = k0 + W or not, by rounding: as in
    # test_sim_node's rejected-command case), then zero torque until commands return.
    held, zeros, resumed = _held_then_zero(efforts)
    watchdog_steps = round(WATCHDOG * RATE)
    assert held in (watchdog_steps, watchdog_steps + 1) and zeros > 0 and resumed, (held, zeros, resumed)
    record('nodes', 'SIGSTOP pd_node 0.5 s (1 kHz, real time)', 1,
           f'last command held {held} steps, then zero torque for {zeros} steps; resumed', '0 states',
           f'held {watchdog_steps} or {watchdog_steps + 1} steps (the {WATCHDOG:g} s watchdog), then zero')

    sim_pause = 0.3
    report = observer.latest_report('sim_node', wait=5.0)
    overruns_before, lag_before = int(report.get('overruns', 0)), float(report.get('lag', 0.0))
    observer.states.clear()
    observer.spin_for(0.2)
    paused_at = time.monotonic()
    sim.process.send_signal(signal.SIGSTOP)
    observer.spin_for(sim_pause)
    sim.process.send_signal(signal.SIGCONT)
    assert observer.spin_until(lambda: observer.states[-1].received > paused_at + 2.0, 10.0)
    stamps, _ = _by_stamp(observer)
    assert np.all(np.diff(stamps) == 1_000_000), 'the catch-up steps all reach a reliable subscriber (depth 1000)'
    # Caught up: the pacing offset (lower envelope of arrival - stamp) after the pause is the one before it; it
    # would be later by the pause if the steps due had been skipped. (30 ms: the envelope's jitter in a window.)
    offset = np.array([(s.received - s.stamp_ns * 1e-9, s.received) for s in observer.states])
    before, after = offset[offset[:, 1] < paused_at, 0].min(), offset[offset[:, 1] > paused_at + 1.0, 0].min()
    report = observer.latest_report('sim_node', wait=5.0)
    overran = int(report.get('overruns', 0)) > overruns_before
    lag = float(report.get('lag', 0.0)) - lag_before  # what the simulator says it is behind (the machine's share)
    assert after - before - lag < 0.03 or overran, (before, after, lag)
    record('nodes', 'SIGSTOP sim_node 0.3 s', 1, 'catches up (steps due are taken on resume)', '0 states',
           'gap-free stamps')

    # Fast DDS may hold a reliable writer back for a while after one of its readers died without a goodbye
    # (kill -9 leaves its shared-memory port behind; the states catch up afterwards), and the first states heard
    # may be older than the kill (the backlog, which may even hold a watchdog zero of a pd_node paused by the
    # machine), so where the torque turns zero is not known from here (the paused-controller case above times
    # the watchdog). What the kill must give is zero torque for good: wait for 800 zero steps after the last
    # nonzero one (reported; bounded by Fast DDS's participant lease, 20 s by default, after which a writer drops a
    # dead reader), then keep listening: no nonzero torque comes after them.
    controller.process.send_signal(signal.SIGKILL)
    controller.process.wait(timeout=10)
    killed = time.monotonic()
    observer.states.clear()

    def zero_steps_at_the_end() -> int:
        stamps, efforts = _by_stamp(observer) if observer.states else (np.array([]), np.array([]))
        nonzero = np.flatnonzero(efforts != 0.0)
        return 0 if not efforts.size or not np.any(efforts == 0.0) else efforts.size - (
            nonzero[-1] + 1 if nonzero.size else 0)

    assert observer.spin_until(lambda: zero_steps_at_the_end() >= 800, 35.0), \
        f'{zero_steps_at_the_end()} zero-torque steps at the end in 35 s after kill -9 of the controller'
    waited, heard = time.monotonic() - killed, zero_steps_at_the_end()
    observer.spin_for(0.3)
    stamps, efforts = _by_stamp(observer)
    zeros = zero_steps_at_the_end()
    assert zeros >= heard, ('zero torque for good: a nonzero torque came after the zeros', heard, zeros)
    record('nodes', 'kill -9 pd_node', 1, f'zero torque for good ({zeros} zero steps heard at the end, '
           f'{efforts.size} states in {waited + 0.3:.1f} s)', '-', 'zero after the last command, for good')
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
    pbrc = launch('pbrc_node', {'effort_limit': [50.0]})
    ident = launch('ident_node', {})
    node = observer.node
    commands = node.create_publisher(Float64MultiArray, '/effort_controller/commands', STREAM_QOS)
    states = node.create_publisher(JointState, '/joint_states', STREAM_QOS)
    references = node.create_publisher(JointTrajectory, REFERENCE_TOPIC, REFERENCE_QOS)
    # The observer itself subscribes to commands and states: wait for it plus sim_node; pbrc_node, ident_node.
    assert observer.spin_until(lambda: commands.get_subscription_count() >= 2 and states.get_subscription_count()
                               >= 3 and references.get_subscription_count() >= 1, 30.0), pbrc.output()
    # the simulator's reader may match the observer's writer after the observer saw it (discovery runs both
    # ways): a NaN command is sent until the simulator has counted one, and the count goes from there
    def rejected() -> int:
        return int(observer.latest_report('sim_node').get('commands_rejected', -1))

    deadline, handshake = time.monotonic() + 30.0, 0
    while rejected() < 1 and time.monotonic() < deadline:
        commands.publish(Float64MultiArray(data=[math.nan]))
        handshake += 1
        observer.spin_for(0.25)
    observer.spin_for(0.5)
    baseline = rejected()
    assert baseline >= 1, sim.output()
    sent = baseline
    for _ in range(3):
        for data in _bad_commands():
            commands.publish(Float64MultiArray(data=data))
            sent += 1
        for msg in _bad_states():
            states.publish(msg)
        for msg in _bad_references():
            references.publish(msg)
        observer.spin_for(0.2)
    observer.spin_until(lambda: int(observer.latest_report('sim_node').get('commands_rejected', -1)) >= sent, 20.0)
    typed_rejected = int(observer.latest_report('sim_node')['commands_rejected']) - baseline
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

    observer.spin_until(lambda: int(observer.latest_report('sim_node').get('commands_rejected', -1)) >= sent, 20.0)
    for process in (sim, pbrc, ident):
        assert process.running(), process.output()
        assert 'Traceback' not in process.output(), process.output()
    sims = observer.reports('sim_node')
    assert typed_rejected == 3 * len(_bad_commands()), 'every malformed command was counted'
    assert sims and int(sims[-1]['commands_rejected']) == sent, 'and after the garbage too'
    # The observer hears its own bad commands too (lengths != 1, the three non-finite singles of each round and the
    # handshake's NaNs); every other command is pbrc_node's: finite and within its effort_limit.
    singles = [command[0] for command in observer.commands if len(command) == 1]
    finite = [u for u in singles if math.isfinite(u)]
    assert len(finite) > 100 and all(abs(u) <= 50.0 for u in finite)
    assert len(singles) - len(finite) <= 4 * 3 + handshake, 'no non-finite command but the test\'s own'
    stamps = [s.stamp_ns for s in observer.states if len(s.name) == 6 and s.effort]
    assert len(stamps) > 1000, 'the simulator kept publishing'
    record('nodes', 'malformed messages on every subscribed topic (commands, states, references; NaN/inf, sizes, '
           '1e300, 10k elements, undecodable CDR)', 4 * len(_bad_commands()) + 3 * (len(_bad_states())
                                                         + len(_bad_references())) + 3 * len(GARBAGE),
           f'all nodes up; {sims[-1]["commands_rejected"]} commands rejected; every torque finite, <= limit',
           '-', 'abs(u) <= effort_limit')


FLOOD = """
import sys, time
import rclpy
import rclpy.duration
from std_msgs.msg import Float64MultiArray
from irb_common.effort import COMMAND_TOPIC
from irb_common.qos import CONTROL_QOS
rclpy.init()
node = rclpy.create_node('flood')
publisher = node.create_publisher(Float64MultiArray, COMMAND_TOPIC, CONTROL_QOS)
sys.stdin.readline()  # go: the simulator has discovered this publisher
message = Float64MultiArray(data=[1.0])
started = time.monotonic()
for _ in range(int(sys.argv[1])):
    publisher.publish(message)
ended = time.monotonic()
publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))  # delivered before this process ends
print(f'flood {started} {ended}', flush=True)
"""


def test_a_command_flood_does_not_stop_the_simulator(launch, observer, domain_id) -> None:
    """20000 commands as fast as another process sends them (a runaway controller): the real-time simulator stays
    up, takes them (at least the publisher's last 10: its history depth), keeps publishing and reporting, and is
    back at its real-time pace, losing no state, once the flood is over. How far it falls behind meanwhile, and
    whether a subscriber on the same two cores keeps every state, is the machine's share (the flooding process
    takes a core, its DDS traffic much of the other) and is reported, not bounded: in four runs on 2026-12-17,
    0-1 overruns (a stall beyond the 0.5 s catch-up limit, skipped and counted), longest gap 0.23-0.81 s, no
    state lost. (The flood used to run in the observer's own thread, which took no states meanwhile: the stall it
    claimed to bound was never measured.)"""
    sim = launch('sim_node', {'diagnostics_period': 0.2})
    assert observer.spin_until(lambda: len(observer.states) > 100, 30.0), sim.output()
    report = observer.latest_report('sim_node', wait=5.0)
    overruns_before, lag_before = int(report.get('overruns', 0)), float(report.get('lag', 0.0))
    flood_at = time.time()  # the wall clock of the diagnostics' stamps
    observer.states.clear()
    flood = subprocess.Popen([sys.executable, '-c', FLOOD, '20000'], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             text=True, env={**os.environ, 'ROS_DOMAIN_ID': str(domain_id)})
    try:
        assert observer.spin_until(lambda: 'flood' in observer.latest_report('sim_node').get(
            'command_publishers', ''), 30.0), observer.latest_report('sim_node')
        flood.stdin.write('go\n')
        flood.stdin.close()
        assert observer.spin_until(lambda: flood.poll() is not None, 60.0), 'the flood did not end'
    finally:
        flood.kill()
    started, ended = (float(x) for x in flood.stdout.read().split()[1:3])
    assert flood.wait() == 0
    flood_over = time.time()
    observer.spin_for(4.0)
    assert sim.running() and 'Traceback' not in sim.output()
    stamps = np.array(sorted({s.stamp_ns for s in observer.states}))
    arrivals = np.array([s.received for s in observer.states])
    report = observer.latest_report('sim_node', wait=5.0)
    assert int(report['commands_received']) >= 10 and int(report['commands_rejected']) == 0, report
    overruns, lost = int(report['overruns']) - overruns_before, int(np.sum(np.diff(stamps) // 1_000_000 - 1))
    # Back at the pace of before the flood, by its own reports (the upper envelope of sim_time - the report's
    # wall-clock stamp, as in test_sim_node's stall case: this process's own lag after the flood does not count)
    # from 2 s after the flood on: never ahead of it (30 ms: the 20 ms tick and callback latency), behind only by
    # what it reports: its lag, or a stall it skipped and counted (an overrun leaves that offset for good).
    paced = [(float(v['sim_time']) - stamp) for stamp, v in observer.stamped_reports('sim_node')]
    stamps_of = [stamp for stamp, _ in observer.stamped_reports('sim_node')]
    before = max(x for x, stamp in zip(paced, stamps_of, strict=True) if stamp < flood_at)
    after = max(x for x, stamp in zip(paced, stamps_of, strict=True) if stamp > flood_over + 2.0)
    behind, lag = before - after, float(report.get('lag', 0.0)) - lag_before
    assert behind > -0.03 and (behind - lag < 0.03 or overruns > 0), (behind, lag, overruns)
    after = [s.stamp_ns for s in observer.states if s.received > ended + 1.0]
    assert np.all(np.diff(after) == 1_000_000), 'no state lost after the flood'
    record('nodes', f'command flood: 20000 commands in {ended - started:.2f} s from another process', 20_000,
           f'up; {report["commands_received"]} taken, 0 rejected; {overruns} overruns, {lost} states lost at the '
           f'observer; {behind * 1e3:.1f} ms behind the pace of before after it; longest gap '
           f'{np.diff(arrivals).max():.3f} s', f'{lost} states', 'up; its pace and no loss after')


NODES = ('sim_node', 'pd_node', 'pbrc_node', 'reference_node', 'excitation_node', 'recorder_node', 'ident_node')


def test_every_node_refuses_unknown_parameters_and_bad_params_files(launch, tmp_path) -> None:
    """On every node: a typo from -p or from the node's params-file section, a missing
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
    # Four at a time: each process imports rclpy, numpy and Pinocchio before its parameters are checked, and 28
    # such start-ups at once on two cores finish together, late (what is tested is the refusal, not the speed).
    processes = []
    for batch in range(0, len(cases), 4):
        started = [(launch(name, parameters, extra_args=extra, name=f'{name}-{k}'), name, message)
                   for k, (name, parameters, extra, message) in enumerate(cases[batch:batch + 4], start=batch)]
        for process, _, _ in started:
            assert process.wait(timeout=120) == 2, process.output()
        processes += started
    for process, name, message in processes:
        lines = [line for line in process.output().splitlines() if not line.startswith('[INFO]')]
        assert len(lines) == 1 and lines[0].startswith(f'{name}: ') and message in lines[0], process.output()
    record('parameters', 'every node: unknown name (-p, params file), missing / malformed params file',
           len(cases), 'exit 2, one line each', '-', 'no node ran')
