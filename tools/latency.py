"""Closed-loop latency of pbrc_node at 1 kHz in real time: state message -> command message, over DDS.

This process plays the robot for a pbrc_node started beside it (tools/bench.py starts one): it publishes a hold
reference once, then /joint_states from a 1 kHz timer. The latency of cycle k is the time from publishing state
k to the first command that arrives after it; a cycle is lost when no command arrives before state k+1 is due
(so a late answer counts as lost, never as a long latency attributed to the wrong state). Prints p50 / p99 /
max [ms] and the lost cycles with their share.

Without --robot, pbrc_node controls joint 6 (its default): the reference holds joint_6 at 0.2 rad, states are
the six joints at 0 and every command must carry 1 value. With --robot NAME (pbrc_node started with
robot:=NAME, e.g. --params-file irb_control/config/pbrc_node_irb140.yaml), the reference holds every joint of that
arm at its resting pose (0 rad, clipped into the description's position limits), states are that pose at rest and every
command must carry one value per joint (6 for the IRB robots). The hold lasts the whole run (pbrc_node zeroes
its output once a reference ended more than reference_timeout ago). Answers that are all zeros (pbrc_node's
fault answer: no reference, stale state, ...) are counted and reported; commands of the wrong size fail the run.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from irb_common.effort import COMMAND_TOPIC
from irb_common.qos import CONTROL_QOS, REFERENCE_QOS, STREAM_QOS
from irb_model import JOINT_NAMES

DEFAULT_REFERENCE_TOPIC = '/reference_node/reference'  # pbrc_node's reference_topic default (both configs)
MATCH_TIMEOUT = 30.0  # s to wait for pbrc_node's endpoints


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('seconds', nargs='?', type=float, default=None, help='run length [s] (same as --duration)')
    parser.add_argument('--duration', type=float, default=None, help='run length [s] (default 60)')
    parser.add_argument('--robot', default='', metavar='NAME',
                        help="the robot pbrc_node was started with (robot:=NAME); default none = joint 6")
    parser.add_argument('--reference-topic', default=DEFAULT_REFERENCE_TOPIC, metavar='TOPIC',
                        help=f"pbrc_node's reference_topic (default {DEFAULT_REFERENCE_TOPIC})")
    args = parser.parse_args(argv)
    if args.seconds is not None and args.duration is not None and args.seconds != args.duration:
        parser.error('give the duration once (positional or --duration)')
    args.duration = next((d for d in (args.seconds, args.duration) if d is not None), 60.0)
    if args.duration <= 0:
        parser.error('the duration must be positive')
    return args


def hold_pose(robot: str) -> tuple[list[str], list[str], list[float], list[float]]:
    """(state joint names, controlled joints, state positions, reference positions) of the case."""
    if not robot:
        return list(JOINT_NAMES), ['joint_6'], [0.0] * len(JOINT_NAMES), [0.2]
    from irb_model.robots import load_robot  # Pinocchio: the arm's case only, at start-up

    arm = load_robot(robot)
    pose = np.clip(0.0, arm.limits['lower'], arm.limits['upper']).tolist()
    return list(arm.joint_names), list(arm.joint_names), pose, pose


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    state_names, controlled, state_positions, reference_positions = hold_pose(args.robot)
    width = len(controlled)
    rclpy.init()
    node = rclpy.create_node('latency_probe')
    executor = EventsExecutor()
    executor.add_node(node)
    states = node.create_publisher(JointState, '/joint_states', STREAM_QOS)
    reference = node.create_publisher(JointTrajectory, args.reference_topic, REFERENCE_QOS)
    sent: list[float] = []
    latencies: list[float] = []
    answered_cycle = [-1]  # the last cycle that got its answer
    commands = {'total': 0, 'wrong_size': 0, 'zero': 0}

    def on_command(message: Float64MultiArray) -> None:
        k = len(sent) - 1
        if k >= 0 and answered_cycle[0] < k:
            latencies.append(time.perf_counter() - sent[k])
            answered_cycle[0] = k
        if k >= 0:  # the checks after latency: they must not delay the timestamp
            commands['total'] += 1
            data = message.data
            if len(data) != width:
                commands['wrong_size'] += 1
            elif not any(data):
                commands['zero'] += 1

    node.create_subscription(Float64MultiArray, COMMAND_TOPIC, on_command, CONTROL_QOS)

    def matched() -> bool:
        return (states.get_subscription_count() > 0 and reference.get_subscription_count() > 0
                and node.count_publishers(COMMAND_TOPIC) > 0)

    deadline = time.monotonic() + MATCH_TIMEOUT
    while not matched() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    if not matched():
        print(f'latency probe: no pbrc_node matched in {MATCH_TIMEOUT:g} s (subscribers of /joint_states '
              f'{states.get_subscription_count()}, of {args.reference_topic} {reference.get_subscription_count()}; '
              f'publishers of {COMMAND_TOPIC} {node.count_publishers(COMMAND_TOPIC)})', file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
        return 1
    hold_for = int(args.duration) + 600  # s: the hold outlasts the run (and the probe's pauses)
    reference.publish(JointTrajectory(joint_names=controlled, points=[JointTrajectoryPoint(
        positions=reference_positions, velocities=[0.0] * width, accelerations=[0.0] * width,
        time_from_start=Duration(sec=hold_for))]))
    executor.spin_once(timeout_sec=0.5)
    n = len(state_names)
    msg = JointState(name=state_names, position=state_positions, velocity=[0.0] * n, effort=[0.0] * n)
    lost = [0]
    steps = round(args.duration * 1000)
    start = time.perf_counter()

    def tick() -> None:
        k = len(sent)
        if k >= steps:
            return
        if k > 0 and answered_cycle[0] < k - 1:
            lost[0] += 1
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        sent.append(time.perf_counter())
        states.publish(msg)

    node.create_timer(0.001, tick)
    while len(sent) < steps:
        executor.spin_once(timeout_sec=0.01)
    end = time.perf_counter() + 0.01
    while time.perf_counter() < end:
        executor.spin_once(timeout_sec=0.001)
    elapsed = time.perf_counter() - start
    node.destroy_node()
    rclpy.try_shutdown()
    case = f'{args.robot}, {width} joints' if args.robot else 'joint_6'
    print(f'case: pbrc_node {case}; reference on {args.reference_topic}')
    print(f'states sent: {len(sent)} in {elapsed:.1f} s; answered {len(latencies)}; commands {commands["total"]} '
          f'({width} values expected; wrong size {commands["wrong_size"]}; all zero {commands["zero"]})')
    if not latencies:
        print('latency probe: no command answered a state', file=sys.stderr)
        return 1
    lat = np.array(latencies) * 1e3
    print(f'latency p50 {np.percentile(lat, 50):.3f} ms  p99 {np.percentile(lat, 99):.3f} ms  '
          f'max {lat.max():.3f} ms  lost cycles {lost[0]} of {len(sent)} ({100.0 * lost[0] / len(sent):.2f} %)')
    if commands['wrong_size']:
        print(f'latency probe: {commands["wrong_size"]} commands without {width} values', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
