"""egm_driver_node against irb-fake-egm over UDP, with the ROS side over DDS: joint states at
the EGM rate in rad, no jump at activation, a reference followed, an out-of-range one refused, a stale one held
without drift, torque refused, a silent controller detected, 10 % packet loss counted, delayed and reordered
messages neither lost nor published, a seqno reset and unknown fields survived, the torque log written, and a clean
stop at shutdown (zero speed, held, the controller's session timing out at rest)."""

from __future__ import annotations

import csv
import os
import re
import signal
import subprocess
import time

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from irb_common.observer import Observer
from irb_common.processes import find_executable
from irb_common.qos import CONTROL_QOS

START = [0.0, 0.2, -0.1, 0.0, 0.6, 0.0]


def test_the_driver_against_the_fake_controller(launch, observer, tmp_path, udp_port, fake_egm) -> None:
    port = udp_port
    driver = launch('egm_driver_node', {'port': port, 'robot': 'irb140', 'diagnostics_period': 0.2,
                                        'realtime_priority': 10})
    assert driver.wait_for_output('EGM driver for irb140', timeout=30), driver.output()
    # realtime_priority: the EGM thread runs under SCHED_FIFO at 10, the executor's thread (which holds the GIL the
    # EGM thread needs) at 9, the middleware's threads under the default scheduler; where that is not allowed, a
    # warning
    tids = [int(tid) for tid in os.listdir(f'/proc/{driver.process.pid}/task')]
    policies = {(os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority) for tid in tids}
    assert ({(os.SCHED_FIFO, 10), (os.SCHED_FIFO, 9), (os.SCHED_OTHER, 0)} <= policies
            or 'not granted' in driver.output()), policies
    torque_log = tmp_path / 'torque.csv'
    fake = fake_egm(port, START, 6.0, '--torque-log', str(torque_log))
    assert observer.spin_until(lambda: len(observer.states) > 50, 20.0), driver.output()
    # 250 Hz in rad, and no jump: without a reference the arm stays at START
    observer.states.clear()
    observer.spin_for(1.0)
    states = list(observer.states)
    stamps = np.array([s.stamp_ns for s in states]) * 1e-9
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert 200 < rate < 300, rate
    assert np.abs(np.array([s.position for s in states]) - START).max() < 1e-9
    # a streamed reference on /robot_joint_command: joint_1 to +0.1 rad
    commands = observer.node.create_publisher(JointState, '/robot_joint_command', CONTROL_QOS)
    efforts = observer.node.create_publisher(Float64MultiArray, '/effort_controller/commands', CONTROL_QOS)
    target = np.array(START) + [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]
    def error() -> float:
        return float(np.abs(np.array(observer.states[-1].position) - target).max())

    deadline = time.monotonic() + 10.0  # 0.1 rad under the fake's servo: about 1 s (the fake's time is its cycles)
    while time.monotonic() < deadline and error() >= 1e-3:
        commands.publish(JointState(name=[f'joint_{i}' for i in range(1, 7)], position=target.tolist()))
        observer.spin_for(0.02)
    for _ in range(25):  # streamed on for 0.5 s at the target
        commands.publish(JointState(name=[f'joint_{i}' for i in range(1, 7)], position=target.tolist()))
        observer.spin_for(0.02)
    assert error() < 1e-3, observer.states[-1].position
    # a reference outside the working range (joint_1 at 4 rad: its range is +-pi) is refused and the arm stays;
    # a stream that stops (stale after reference_timeout, 0.1 s) holds: no drift
    outside = target + [4.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    for _ in range(10):
        commands.publish(JointState(name=[f'joint_{i}' for i in range(1, 7)], position=outside.tolist()))
        observer.spin_for(0.02)
    assert observer.spin_until(lambda: 'outside the working range' in driver.output(), 5.0), driver.output()
    observer.states.clear()
    observer.spin_for(1.0)
    held = np.array([s.position for s in observer.states])
    assert np.abs(held - target).max() < 1e-3 and np.ptp(held, axis=0).max() < 1e-6, np.ptp(held, axis=0)
    efforts.publish(Float64MultiArray(data=[1.0] * 6))
    assert observer.spin_until(lambda: 'refused an effort command' in driver.output(), 5.0), driver.output()
    # the fake stops after 6 s: the driver reports the silence
    assert fake.wait(timeout=30) == 0, fake.stdout.read()
    assert observer.spin_until(lambda: 'the controller is silent' in driver.output(), 5.0), driver.output()
    with open(torque_log) as handle:
        rows = list(csv.DictReader(handle))
    assert rows[0].keys() == {'time', 'joint', 'torque'} and len(rows) == 6 * (round(6.0 / 0.004) + 1)
    # faults: 10 % loss counted, 5 % delayed and 5 % reordered, a seqno reset at 3 s, unknown fields, motors off
    # for the last second: the driver goes on answering until the motors go off and not after, publishes no late
    # message (its stamps only go forward) and counts as lost exactly what the fake dropped (the reset hides at
    # most the gap it lands in; localhost UDP may lose one more under load)
    observer.spin_for(0.5)
    before = _diagnostic(observer)
    observer.states.clear()
    faulty = fake_egm(port, START, 6.0, '--drop', '0.1', '--delay', '0.05', '--reorder', '0.05', '--seqno-reset-at',
                      '3.0', '--unknown-fields', '--motors-off-at', '5.0', '--seed', '3')
    assert observer.spin_until(lambda: faulty.poll() is not None, 30.0)  # taking the states meanwhile
    assert faulty.wait() == 0, faulty.stdout.read()
    report = faulty.stdout.read()
    dropped, delayed, reordered = (int(re.search(rf'(\d+) {word}', report).group(1))
                                   for word in ('dropped', 'delayed', 'reordered'))
    after = _settled_diagnostic(observer)
    # 1501 messages: about 150 dropped, 68 delayed and 61 reordered (p = 0.1, then 0.05 of the rest each)
    assert dropped > 100 and delayed > 30 and reordered > 30, report
    assert dropped - 2 <= after['lost'] - before['lost'] <= dropped + 2, (dropped, before, after)
    assert 0 < after['late'] - before['late'] <= reordered, (reordered, before, after)
    assert after['seqno_resets'] - before['seqno_resets'] >= 2  # the new run's seqno 1, then the reset at 3 s
    # 1250 messages with the motors on, 251 with them off: each answered, or counted not ready, unless it was
    # dropped, came late, followed a burst of lost ones (left unanswered: the next gives the robot's speed) or
    # began a restarted session (answered from its second message on; the
    # split of the drops between the two phases is the fake's; localhost UDP may lose one or two more under load)
    missing = dropped + sum(after[key] - before[key] for key in ('late', 'bursts', 'unconfirmed')) + 2
    assert 1250 - missing <= after['answered'] - before['answered'] <= 1250, (dropped, before, after)
    assert 251 - missing <= after['not_ready'] - before['not_ready'] <= 251, (dropped, before, after)
    assert after['answered'] + after['not_ready'] - before['answered'] - before['not_ready'] >= 1501 - missing
    stamps = np.array([s.stamp_ns for s in observer.states])
    assert stamps.size >= 900 and np.all(np.diff(stamps) > 0), 'no late message published'
    # a clean stop: stopped while following a moving reference (joint_1 at 0.2 rad/s), the driver's last answers
    # ramp the speed reference to zero (0.2 rad/s in at least 4 steps of speed_step 0.05), then hold_cycles = 5 at
    # zero speed where the arm is; the controller then times out (1 s) with the arm at rest there
    last = fake_egm(port, START, 8.0)
    assert observer.spin_until(lambda: _diagnostic(observer)['received'] > after['received'] + 100, 10.0)
    begin, position = time.monotonic(), np.array(observer.states[-1].position)
    while time.monotonic() - begin < 1.0:
        position[0] = observer.states[-1].position[0] + 0.2 * 0.02
        commands.publish(JointState(name=[f'joint_{i}' for i in range(1, 7)], position=position.tolist(),
                                    velocity=[0.2, 0.0, 0.0, 0.0, 0.0, 0.0]))
        observer.spin_for(0.02)
    assert driver.stop() == 0, driver.output()
    assert last.wait(timeout=30) == 0
    report = last.stdout.read()
    assert 'session stopped' in report, report
    speed, offset, arm_speed = (float(x) for x in re.search(
        r'speed max ([\d.]+) rad/s, \|reference - position\| max ([\d.]+) rad; arm speed at the end max ([\d.]+)',
        report).groups())
    assert speed == 0.0 and arm_speed == 0.0 and offset < 1e-3, report


def _settled_diagnostic(observer: Observer, timeout: float = 10.0) -> dict[str, int]:
    """The driver's counters once the controller has gone quiet: two reports in a row with the same count of
    messages received (the driver has taken everything that arrived)."""
    def received() -> list[int]:
        return [int({kv.key: kv.value for kv in s.values}['received']) for s in observer.diagnostics
                if s.name == 'egm_driver_node']

    heard = len(received())
    assert observer.spin_until(lambda: len(received()) >= heard + 2 and received()[-1] == received()[-2], timeout)
    return _diagnostic(observer)


def _diagnostic(observer: Observer) -> dict[str, int]:
    """The driver's latest counters from /diagnostics."""
    status = [s for s in observer.diagnostics if s.name == 'egm_driver_node'][-1]
    values = {kv.key: kv.value for kv in status.values}
    return {key: int(values[key]) for key in ('lost', 'late', 'seqno_resets', 'answered', 'received', 'not_ready',
                                               'bursts', 'unconfirmed')}


def test_the_real_robot_workflow_end_to_end(launch, tmp_path, udp_port, fake_egm) -> None:
    """docs/egm_driver.md's workflow against the fake controller: excitation_node streams the IRB 140's designed
    excitation (two 10 s periods) to egm_driver_node, recorder_node records /joint_states (no efforts: EGM has
    none), irb-fake-egm writes the controller's torque log; `irb-bag merge-torque` aligns and merges them and
    `irb-identify --model arm` on the merged bag explains the held-out last 30 % of the torque, at the 20 Hz metric
    band, within 1.5x of the floor the log leaves on every joint (the issue's bound for a log identified from its
    differentiated positions): the true model's own held-out error through the same processing (the 250 Hz
    sampling and the torque log's interpolation onto the joint stamps lose a few % of a servo's jerks at 10-20 Hz:
    1-7 % for the truth quietly). On a loaded machine late answers make the controller's servo jerk, which is the
    arm's real motion and torque: the floor at 20 Hz then rises with the load (10.6 % on joint 1 in a CI run, the fit
    0.91x of it), so it is no measure of the workflow. What shows the log faithful is the floor below the jerks: the
    designed excitation lies at 0.1-0.5 Hz, and at a 5 Hz band the truth must explain the torque to 3 % on every
    joint (measured 0.1-1.3 %, quiet and with both cores loaded: the torque noise and friction's sign changes); a log
    in another unit or of another joint is off by tens of %, a torque log 5 cycles off by 2 pi 0.5 Hz 20 ms = 6 %
    of the top harmonic. Measured 0.83-1.03x of the floor on a quiet machine and up to 1.19x (the wrist) with both
    cores loaded besides: the jerks the fit cannot tell from the processing's own limits at 250 Hz bias it a
    little. (Before the torque passed the position's filters too, the same runs gave 12-26 % at the cut-off's
    band.)"""
    import json

    from irb_ident.arm.trajectory_file import load_trajectory
    from irb_model.resources import config_path

    design = config_path('irb_ident', 'excitations/irb140.yaml')
    start = load_trajectory(design).start.tolist()
    port = udp_port
    # the EGM loop of both sides under SCHED_FIFO where granted, as on a real robot (docs/egm_driver.md): four
    # Python nodes share two cores here, and a controller that keeps its cycle is what the workflow assumes
    # speed_step 0.25 rad/s a cycle (62 rad/s^2) and the servo's 200 rad/s^2, as in test_egm.py's ROS-free chain:
    # the excitation's accelerations reach 13 rad/s^2, above what the default speed_step (0.05: 12.5 rad/s^2, less
    # when the cycles jitter) lets the reference follow, and a reference that lags its point overshoots it
    driver = launch('egm_driver_node', {'port': port, 'robot': 'irb140', 'reference_topic': '/excitation/reference',
                                        'speed_step': 0.25, 'servo_acceleration': 200.0, 'realtime_priority': 10})
    assert driver.wait_for_output('EGM driver for irb140', timeout=30), driver.output()
    recorder = launch('recorder_node', {'root': str(tmp_path / 'bags'), 'autostart': True,
                                        'topics': ['/joint_states']})
    assert recorder.wait_for_output('recording', timeout=30), recorder.output()
    torque_log = tmp_path / 'torque.csv'
    # The fake runs until the excitation has finished (SIGINT then, as a user stops it): both periods are recorded
    # however long excitation_node takes to start.
    fake = fake_egm(port, start, 300, '--torque-log', str(torque_log), '--torque-noise', '0.05',
                    '--pos-corr-gain', '50', '--max-speed-deviation', '200', '--realtime-priority', '20')
    time.sleep(0.5)  # the session starts at rest on the file's start pose; the excitation follows
    excitation = launch('excitation_node', {'trajectory': str(design), 'close_loop': False, 'autostart': True,
                                            'periods': 2})
    assert excitation.wait_for_output('excitation finished after 20 s', timeout=120), excitation.output()
    time.sleep(0.5)  # the recorder's last states, the fake's last cycles of torque
    fake.send_signal(signal.SIGINT)
    assert fake.wait(timeout=60) == 0, fake.stdout.read()
    assert recorder.stop() == 0 and excitation.stop() == 0, recorder.output()
    bags = sorted((tmp_path / 'bags').iterdir())
    merged = tmp_path / 'merged'
    merge = subprocess.run([find_executable('irb-bag'), 'merge-torque', str(bags[-1]), str(torque_log), '--robot',
                            'irb140', '--out', str(merged)], capture_output=True, text=True, timeout=300)
    assert merge.returncode == 0 and 'correlation' in merge.stdout, merge.stdout + merge.stderr
    identify = subprocess.run([find_executable('irb-identify'), '--model', 'arm', '--robot', 'irb140', str(merged),
                               '--holdout', '0.3', '--json'], capture_output=True, text=True, timeout=300)
    assert identify.returncode == 0, identify.stdout + identify.stderr
    report = json.loads(identify.stdout)
    held_out = np.array(report['validation']['rmse'])
    from irb_ident.arm.identify import joint_metrics
    from irb_ident.arm.processing import ProcessingOptions
    from irb_ident.pipeline import ArmSpec, identify_bag
    from irb_model.regressor import StandardModel
    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    same = identify_bag(merged, ArmSpec(arm, holdout=0.3), judge=False).result  # irb-identify's run, in process
    assert np.allclose(same.validation_metrics.rmse, held_out, rtol=1e-9)
    floor = joint_metrics(same.validation, same.base.values(StandardModel(arm).values()), arm.joint_names)
    # the truth below the jerks (no fit is judged here: the spectrum rule's cut-off, no folds)
    below = identify_bag(merged, ArmSpec(arm, holdout=0.3, options=ProcessingOptions(metric_band_hz=5.0),
                                         choose=False), judge=False).result
    faithful = joint_metrics(below.validation, below.base.values(StandardModel(arm).values()), arm.joint_names)
    detail = (held_out, floor.rmse, faithful.rel_rmse, report.get('warnings'), merge.stdout, fake.stdout.read(),
              driver.output()[-3000:])
    assert faithful.band_hz == 5.0 and max(faithful.rel_rmse) < 0.03, detail
    assert np.all(held_out <= 1.5 * np.array(floor.rmse)), detail
