"""irb_trigger: call a std_srvs/Trigger service and print its answer (the `ros2 service call` we lack)."""

from __future__ import annotations

import argparse
import sys

import rclpy
from rclpy.experimental import EventsExecutor
from std_srvs.srv import Trigger

from irb_common.services import call_service, executor_spin, wait_for_service


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='irb_trigger', description='Call a std_srvs/Trigger service, e.g. '
                                     '/ident_node/estimate or /recorder_node/start, and print its message. Exit '
                                     'code 0 if it answered success, 1 if it answered failure, 2 on timeout.')
    parser.add_argument('service', help='service name, e.g. /ident_node/estimate')
    parser.add_argument('--timeout', type=float, default=60.0, help='seconds to wait for the answer (default 60)')
    parser.add_argument('--resend', type=float, default=None, metavar='S',
                        help='send the request again every S seconds while unanswered (for services where a second '
                        'call does what the first did, e.g. start and stop: a response lost to ROS 2 discovery is '
                        'then not waited for until the timeout); default: send once')
    args = parser.parse_args(argv)
    if not args.timeout > 0 or (args.resend is not None and not args.resend > 0):
        parser.error('--timeout and --resend must be > 0 s')
    rclpy.init()
    node = rclpy.create_node('irb_trigger')
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        client = node.create_client(Trigger, args.service)
        spin = executor_spin(executor)
        if not wait_for_service(client, spin, args.timeout):
            print(f'irb_trigger: {args.service} is not available', file=sys.stderr)
            return 2
        response = call_service(client, Trigger.Request(), spin, args.timeout, args.resend)
        if response is None:
            print(f'irb_trigger: no answer from {args.service} within {args.timeout:g} s', file=sys.stderr)
            return 2
        print(response.message)
        return 0 if response.success else 1
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
