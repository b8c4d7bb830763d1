"""Middleware floor for the lockstep benchmark: the same message types and QoS, no simulation, no control.

`pingpong.py pong` answers every JointState with a Float64MultiArray; `pingpong.py ping N` sends a JointState,
waits for the answer, N times, and prints `round trips per second: X`. `pingpong.py both N` runs both nodes in
one process on one executor (still through the middleware: rclpy has no intra-process shortcut).
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from irb_common.qos import CONTROL_QOS, STREAM_QOS


def main() -> int:
    role = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node(f'pingpong_{role}')
    executor = EventsExecutor()
    executor.add_node(node)
    if role in ('pong', 'both'):
        pong = node if role == 'pong' else rclpy.create_node('pingpong_pong')
        if pong is not node:
            executor.add_node(pong)
        answer_pub = pong.create_publisher(Float64MultiArray, '/effort_controller/commands', CONTROL_QOS)
        answer = Float64MultiArray(data=[0.0])
        pong.create_subscription(JointState, '/joint_states', lambda m: answer_pub.publish(answer), CONTROL_QOS)
    if role == 'pong':
        try:
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.05)
        except KeyboardInterrupt:
            pass
        return 0
    total = int(sys.argv[2])
    publisher = node.create_publisher(JointState, '/joint_states', STREAM_QOS)
    state = JointState(name=[f'joint_{i}' for i in range(1, 7)], position=[0.0] * 6, velocity=[0.0] * 6,
                       effort=[0.0] * 6)
    answers = [0]

    def on_answer(_: Float64MultiArray) -> None:
        answers[0] += 1
        publisher.publish(state)

    node.create_subscription(Float64MultiArray, '/effort_controller/commands', on_answer, CONTROL_QOS)
    while answers[0] == 0:  # handshake: repeat until the first answer arrives
        publisher.publish(state)
        deadline = time.monotonic() + 0.1
        while answers[0] == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
    time.sleep(0.2)
    executor.spin_once(timeout_sec=0.01)
    start_count, start = answers[0], time.perf_counter()
    while answers[0] - start_count < total:
        executor.spin_once(timeout_sec=0.5)
    elapsed = time.perf_counter() - start
    print(f'round trips per second: {(answers[0] - start_count) / elapsed:.1f}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
