"""Closed-loop latency of pbrc_node at 1 kHz in real time: state message -> command message, over DDS.

This process plays the robot: it publishes a hold reference once, then /joint_states from a 1 kHz timer. The
latency of cycle k is the time from publishing state k to the first command that arrives after it; a cycle is
lost when no command arrives before state k+1 is due (so a late answer counts as lost, never as a long
latency attributed to the wrong state). Prints p50 / p99 / max [ms] and lost cycles.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from irb_common.qos import CONTROL_QOS, REFERENCE_QOS, STREAM_QOS
from irb_model import JOINT_NAMES


def main() -> int:
    duration = float(sys.argv[1]) if len(sys.argv) > 1 else 60.0
    rclpy.init()
    node = rclpy.create_node('latency_probe')
    executor = EventsExecutor()
    executor.add_node(node)
    states = node.create_publisher(JointState, '/joint_states', STREAM_QOS)
    reference = node.create_publisher(JointTrajectory, '/pbrc_node/reference', REFERENCE_QOS)
    sent: list[float] = []
    latencies: list[float] = []
    answered_cycle = [-1]  # the last cycle that got its answer

    def on_command(_: Float64MultiArray) -> None:
        k = len(sent) - 1
        if k >= 0 and answered_cycle[0] < k:
            latencies.append(time.perf_counter() - sent[k])
            answered_cycle[0] = k

    node.create_subscription(Float64MultiArray, '/effort_controller/commands', on_command, CONTROL_QOS)
    deadline = time.monotonic() + 30
    while (states.get_subscription_count() == 0 or reference.get_subscription_count() == 0
           or node.count_publishers('/effort_controller/commands') == 0) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    reference.publish(JointTrajectory(joint_names=['joint_6'], points=[JointTrajectoryPoint(
        positions=[0.2], velocities=[0.0], accelerations=[0.0])]))
    executor.spin_once(timeout_sec=0.5)
    msg = JointState(name=list(JOINT_NAMES), position=[0.0] * 6, velocity=[0.0] * 6, effort=[0.0] * 6)
    lost = [0]
    steps = round(duration * 1000)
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
    lat = np.array(latencies) * 1e3
    print(f'states sent: {len(sent)} in {elapsed:.1f} s; answered {len(latencies)}; lost cycles {lost[0]}')
    print(f'latency p50 {np.percentile(lat, 50):.3f} ms  p99 {np.percentile(lat, 99):.3f} ms  '
          f'max {lat.max():.3f} ms')
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
