"""irb_trigger: call a std_srvs/Trigger service and print its answer (the `ros2 service call` we lack)."""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.experimental import EventsExecutor
from std_srvs.srv import Trigger


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='irb_trigger', description='Call a std_srvs/Trigger service, e.g. '
                                     '/ident_node/estimate or /recorder_node/start, and print its message. Exit '
                                     'code 0 if it answered success, 1 if it answered failure, 2 on timeout.')
    parser.add_argument('service', help='service name, e.g. /ident_node/estimate')
    parser.add_argument('--timeout', type=float, default=60.0, help='seconds to wait for the answer (default 60)')
    args = parser.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node('irb_trigger')
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        client = node.create_client(Trigger, args.service)
        deadline = time.monotonic() + args.timeout
        while not client.service_is_ready() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        if not client.service_is_ready():
            print(f'irb_trigger: {args.service} is not available', file=sys.stderr)
            return 2
        future = client.call_async(Trigger.Request())
        while not future.done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if not future.done():
            print(f'irb_trigger: no answer from {args.service} within {args.timeout:g} s', file=sys.stderr)
            return 2
        response = future.result()
        print(response.message)
        return 0 if response.success else 1
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
