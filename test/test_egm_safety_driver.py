"""egm_driver_node against what a plant network sends (UDP on 127.0.0.1, ROS over DDS; one driver process for the
whole sequence): a second sender on the EGM port, the controller's clock stepped back, the controller restarted
at another pose from another port, a flood of unusable datagrams, trajectories that step, start 100 s ahead or
are too large, and an out-of-range command during a trajectory. The robot (irb-fake-egm's arm) never moves
because of any of them; what the driver publishes never goes back in time."""

from __future__ import annotations

import re
import socket
import subprocess
import time

import fault_table
import numpy as np
import pytest
from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from irb_common.observer import Observer
from irb_common.qos import CONTROL_QOS, REFERENCE_QOS
from irb_common.trajectory import trajectory_message
from irb_driver.egm import DEGREE, encode_robot

START = [0.0, 0.2, -0.1, 0.0, 0.6, 0.0]
RESTART = [0.0, 0.5, -0.1, 0.0, 0.6, 0.0]  # the pose the controller comes back at
JOINTS = [f'joint_{i}' for i in range(1, 7)]
V_MAX = 3.4906585  # rad/s, the IRB 140's joint_1 limit (description)


def _summary(fake: subprocess.Popen) -> dict[str, float | list[float]]:
    out, _ = fake.communicate(timeout=60)
    assert fake.returncode == 0, out
    cycles, answers = map(int, re.search(r'(\d+) cycles, (\d+) answers', out).groups())
    moved = float(re.search(r'arm moved max ([\d.]+) rad', out).group(1))
    top = [float(x) for x in re.search(r'top speed ([\d. ]+) rad/s', out).group(1).split()]
    unusable = int(re.search(r'(\d+) unusable sent', out).group(1))
    trip = re.search(r'round trip p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms; (\d+) of', out)
    return {'cycles': cycles, 'answers': answers, 'moved': moved, 'top': top, 'unusable': unusable,
            'p50': float(trip.group(1)), 'p99': float(trip.group(2)), 'late': int(trip.group(4)), 'out': out}


def _udp_drops(port: int) -> int:
    """Datagrams the kernel dropped at the socket bound to `port` (its receive buffer full): /proc/net/udp."""
    with open('/proc/net/udp') as table:
        for line in table.readlines()[1:]:
            fields = line.split()
            if int(fields[1].split(':')[1], 16) == port:
                return int(fields[-1])
    raise AssertionError(f'no UDP socket on port {port}')


def _report(observer: Observer, wait: float = 5.0) -> dict[str, str]:
    """The driver's next report (with `wait`: the reports queued while the test was not spinning taken first)."""
    if wait:
        observer.spin_for(0.3)
    return observer.latest_report('egm_driver_node', wait=wait)


@pytest.mark.faults
def test_nothing_but_the_controller_moves_the_robot(launch, observer, udp_port, fake_egm) -> None:
    port = udp_port
    driver = launch('egm_driver_node', {'port': port, 'robot': 'irb140', 'diagnostics_period': 0.2,
                                        'max_trajectory_points': 2000})
    assert driver.wait_for_output('EGM driver for irb140', timeout=60), driver.output()

    # 1. the controller (its clock stepped 0.5 s back at 1.5 s) and, beside it, a second sender on the same host
    fake = fake_egm(port, START, 3.0, '--clock-step-at', '1.5', '--clock-step', '-0.5')
    assert observer.spin_until(lambda: len(observer.states) > 50, 30.0), driver.output()
    intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    intruder.bind(('127.0.0.1', 0))
    intruder.setblocking(False)
    away = np.array(START) + [0.0, 0.5, 0.0, 0.0, 0.0, 0.0]
    newest = 10_000
    sent = 0
    for data in (encode_robot(newest, 100.0, START, motors='off'), encode_robot(newest + 1, 100.004, away),
                 encode_robot(newest + 2, 100.008, np.full(6, 1e6 * DEGREE))):
        intruder.sendto(data, ('127.0.0.1', port))
        sent += 1
    for k in range(125):  # 0.5 s of a seqno far ahead of the controller's
        intruder.sendto(encode_robot(newest + 3 + k, 100.012 + 0.004 * k, away), ('127.0.0.1', port))
        sent += 1
        observer.spin_for(0.004)
    summary = _summary(fake)
    with pytest.raises(BlockingIOError):
        intruder.recv(65536)  # never answered
    intruder.close()
    states = list(observer.states)
    positions = np.array([s.position for s in states])
    stamps = np.array([s.stamp_ns for s in states])
    assert np.abs(positions - START).max() < 1e-9, 'only the controller\'s feedback is published'
    assert np.all(np.diff(stamps) > 0), 'stamps never go back (the controller clock stepped 0.5 s back)'
    assert summary['moved'] < 1e-9, summary
    # every one of the controller's messages the driver received was answered unless a rule of the session names
    # it (late, not ready, after a burst, the unconfirmed first of the session the clock step began), whatever
    # the second sender sent; every answer sent reached the controller, and what the controller sent reached the
    # driver, but for what localhost UDP dropped at the driver's socket (counted by the kernel) and the last cycle
    report = _report(observer)
    unanswered = sum(int(report[key]) for key in ('late', 'not_ready', 'bursts', 'unconfirmed'))
    assert int(report['received']) - int(report['answered']) == unanswered, report
    assert summary['answers'] >= int(report['answered']) - 1, (summary, report)
    assert int(report['received']) >= summary['cycles'] - _udp_drops(port) - 1, (summary, report)
    assert int(report['foreign']) == sent and report['last_foreign'].startswith('127.0.0.1:'), report
    assert 'clock went back' in report['last_session_end'], report
    fault_table.record('egm', 'egm_driver_node: a second local sender (motors off, ready 0.5 rad away, 1e6 deg, '
                       '125 with its seqno ahead) beside irb-fake-egm, whose clock steps 0.5 s back', sent,
                       f'0 answers to it, foreign {report["foreign"]}; controller answered {summary["answers"]} of '
                       f'{summary["cycles"]}; stamps increasing', '0', 'arm moved < 1e-9 rad')

    # 2. the controller restarted 0.2 s later at another pose, from another port, flooding 1250 unusable
    # datagrams a second beside its messages
    time.sleep(0.2)
    before = _report(observer)
    observer.states.clear()
    fake = fake_egm(port, RESTART, 15.0, '--garbage-rate', '1250')
    assert observer.spin_until(lambda: len(observer.states) > 250, 30.0), driver.output()
    assert np.abs(np.array(observer.states[-1].position) - RESTART).max() < 1e-9

    # 3. references: every bad one refused whole, nothing moves; then a good one starting 1 s ahead, during which
    # an out-of-range command comes
    publisher = observer.node.create_publisher(JointTrajectory, '/reference_node/reference', REFERENCE_QOS)
    commands = observer.node.create_publisher(JointState, '/robot_joint_command', CONTROL_QOS)
    assert observer.spin_until(lambda: publisher.get_subscription_count() > 0
                               and commands.get_subscription_count() > 0, 30.0)
    now_ns = observer.node.get_clock().now().nanoseconds
    q0 = np.array(RESTART)

    def trajectory(times, q, stamp_ns: int = 0) -> JointTrajectory:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        q = np.asarray(q, dtype=float)
        return trajectory_message(JOINTS, Time(sec=sec, nanosec=nanosec), np.asarray(times), q, np.zeros_like(q),
                                  np.zeros_like(q))

    bad = {'would move 250 rad/s': trajectory([0.0, 0.004], [q0, q0 + [1.0, 0, 0, 0, 0, 0]]),
           'beyond trajectory_horizon': trajectory([0.0, 1.0], [q0 + [0.2, 0, 0, 0, 0, 0]] * 2,
                                                   now_ns + 100_000_000_000),
           'not read': trajectory(np.arange(5000) * 0.004, np.tile(q0, (5000, 1)))}
    for reason, message in bad.items():
        rejected = int(_report(observer)['rejected_references'])
        publisher.publish(message)
        assert observer.spin_until(lambda rejected=rejected: int(observer.latest_report('egm_driver_node')[
                                   'rejected_references'])
                                   > rejected, 10.0), reason
        assert reason in _report(observer, wait=0)['last_rejection'], (reason, _report(observer, wait=0))
    observer.spin_for(0.3)
    assert np.abs(np.array(observer.states[-1].position) - q0).max() < 1e-9, 'nothing moved'

    start_ns = observer.node.get_clock().now().nanoseconds + 1_000_000_000
    goal = q0 + [0.3, 0.0, 0.0, 0.0, 0.0, 0.0]
    times = np.linspace(0.0, 1.5, 376)
    ramp = q0 + np.outer(0.5 - 0.5 * np.cos(np.pi * times / 1.5), goal - q0)
    publisher.publish(trajectory(times, ramp, start_ns))
    deadline = start_ns + 500_000_000
    while observer.node.get_clock().now().nanoseconds < deadline:  # half-way through, a bad command
        observer.spin_for(0.02)
    rejected = int(_report(observer, wait=0)['rejected_references'])
    for _ in range(5):
        commands.publish(JointState(name=JOINTS, position=(q0 + [5.0, 0, 0, 0, 0, 0]).tolist()))
        observer.spin_for(0.02)
    assert observer.spin_until(lambda: np.abs(np.array(observer.states[-1].position) - goal).max() < 1e-3, 10.0), \
        'the trajectory went on after the rejected command'
    assert int(_report(observer)['rejected_references']) >= rejected + 1
    early = [s for s in observer.states if s.stamp_ns < start_ns - 50_000_000]
    assert early and max(abs(s.position[0] - q0[0]) for s in early) < 1e-9, 'held until its start'

    # 4. a 0.5 rad step by /robot_joint_command: travelled within the speed limit
    step = goal - [0.5, 0.0, 0.0, 0.0, 0.0, 0.0]
    deadline = time.monotonic() + 10.0
    while np.abs(np.array(observer.states[-1].position) - step).max() > 1e-3 and time.monotonic() < deadline:
        commands.publish(JointState(name=JOINTS, position=step.tolist()))
        observer.spin_for(0.02)
    assert np.abs(np.array(observer.states[-1].position) - step).max() <= 1e-3, 'the step was travelled'
    summary = _summary(fake)  # the fake has ended: the driver's counts are final once it has read everything
    drops = _udp_drops(port)
    report = _report(observer)
    assert summary['top'][0] <= V_MAX, summary['top']
    assert int(report['unusable']) + drops >= summary['unusable'] and int(report['foreign']) == int(
        before['foreign']), (report, summary['unusable'], drops)
    assert int(report['sessions']) == int(before['sessions']) + 1, report
    lines = [line for line in driver.output().splitlines() if 'unusable datagrams' in line]
    assert len(lines) <= 15.0 / 0.2 + 2, len(lines)  # at most one line a diagnostics period, never one a datagram
    assert summary['answers'] >= summary['cycles'] - 2 - drops, summary
    fault_table.record('egm', 'egm_driver_node: controller restarted 0.2 s later at joint_2 +0.3 rad from a new '
                       'port, flooding 1250 unusable datagrams/s; trajectories: a 250 rad/s step, 100 s ahead, '
                       '5000 points (limit 2000); an out-of-range command mid-trajectory; a 0.5 rad step',
                       summary['unusable'] + 4,
                       f'new session at the new pose; unusable {report["unusable"]} (+{drops} kernel drops) of '
                       f'{summary["unusable"]}, logged in {len(lines)} lines; round trip p50 {summary["p50"]:.2f} '
                       f'ms, p99 {summary["p99"]:.2f} ms ({summary["late"]} of {summary["answers"]} later than a '
                       f'cycle); 3 trajectories refused, the good one followed through the bad command; '
                       f'top speed {summary["top"][0]:.3f} rad/s', '0',
                       'no motion from any of them; speed <= 3.49 rad/s')
    assert driver.stop() == 0, driver.output()
