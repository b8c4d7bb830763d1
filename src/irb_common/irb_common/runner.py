"""The one way our nodes start and stop: --help, rclpy init, an events-executor loop, clean shutdown."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from irb_common.parameters import ParamSpec, check_params_files, format_help, help_choices, unknown_parameters
from irb_model.errors import InputError


class StoppableNode(Node):
    """A node that may finish by itself (`finished`) and gets `close()` once before it is destroyed."""

    finished: bool = False

    def close(self) -> None:
        """Last work before the node goes (send a safe command, write logs); must not raise."""


def run_node(factory: Callable[[], StoppableNode], package: str, executable: str, summary: str,
             specs: Sequence[ParamSpec] | Callable[[dict[str, str]], Sequence[ParamSpec]],
             argv: Sequence[str] | None = None, extra_help: str = '') -> int:
    """Run a node until Ctrl-C, SIGTERM, rclpy shutdown or `node.finished`; return the exit code.

    `--help` prints the parameter table; other arguments before `--ros-args` are refused (exit 2). `specs` may be
    a function of the NAME:=VALUE arguments given with --help (`--help robot:=irb140`, or `-p robot:=irb140`
    after --ros-args): the parameters that apply with those values (an InputError: one line, exit 2).
    """
    args = list(sys.argv if argv is None else argv)
    ros_start = args.index('--ros-args') if '--ros-args' in args else len(args)
    if any(a in ('-h', '--help') for a in args[1:ros_start]):
        try:
            table = specs(help_choices(args[1:])) if callable(specs) else specs
        except InputError as error:
            sys.stderr.write(f'{executable}: {error}\n')
            return 2
        sys.stdout.write(format_help(package, executable, summary, table, extra_help))
        return 0
    unknown = list(args[1:ros_start])
    if unknown:
        sys.stderr.write(f'{executable}: unknown arguments {" ".join(unknown)} (see --help)\n')
        return 2
    return spin_nodes([factory], executable, args)


def spin_nodes(factories: Sequence[Callable[[], StoppableNode]], executable: str, args: Sequence[str]) -> int:
    """Create the nodes in one context and spin them on one executor until a stop (any node `finished`).

    The EventsExecutor is driven by spin_once: its spin() does not return on shutdown in this rclpy, and
    spin_until_future_complete leaks (shared notes). SIGINT/SIGTERM only set a flag, so `close()` still runs
    with a valid context (a controller's final zero command must reach the wire). Start-up errors (a missing
    or malformed params file, unknown or out-of-range parameters) print one line and return 2.
    """
    stop_requested: list[int] = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop_requested.append(signum))
    try:
        check_params_files(args)
        rclpy.init(args=list(args), signal_handler_options=SignalHandlerOptions.NO)
    except (InputError, RCLError) as error:
        message = str(error).split(', at /')[0]  # rcl appends source locations
        sys.stderr.write(f'{executable}: {message}\n')
        return 2
    nodes: list[StoppableNode] = []
    try:
        try:
            for factory in factories:
                nodes.append(factory())
            unknown = unknown_parameters(nodes)
            if unknown:
                raise InputError('; '.join(unknown))
        except InputError as error:  # bad parameters: one line, exit code 2; the nodes never ran: no close()
            sys.stderr.write(f'{executable}: {error}\n')
            for node in nodes:
                node.destroy_node()
            nodes.clear()
            return 2
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        while rclpy.ok() and not stop_requested and not any(node.finished for node in nodes):
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in reversed(nodes):
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
