"""irb_compose: run several of our nodes in one process on one executor (like a ROS 2 component container).

The nodes still talk over their topics through the middleware, but a round trip inside one process costs a
fraction of one between processes (see make bench), which is what a fast lockstep simulation needs.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Sequence

from irb_common.runner import StoppableNode, spin_nodes
from irb_model.errors import InputError

KNOWN_NODES = {
    'sim_node': 'irb_sim.sim_node:SimNode',
    'pd_node': 'irb_control.pd_node:PdNode',
    'pbrc_node': 'irb_control.pbrc_node:PbrcNode',
    'reference_node': 'irb_control.reference_node:ReferenceNode',
    'excitation_node': 'irb_ident.excitation_node:ExcitationNode',
    'recorder_node': 'irb_bags.recorder_node:RecorderNode',
    'ident_node': 'irb_ident.ident_node:IdentNode',
}

USAGE = f"""\
usage: ros2 run irb_common irb_compose NODE [NODE ...] [--ros-args --params-file FILE ...]
       irb_compose [--help]

Runs the named nodes in one process, one executor. NODE is one of {', '.join(KNOWN_NODES)} or a
`package.module:Class` path. Give per-node parameters in a --params-file with one `node_name: ros__parameters:`
section each (a plain `-p name:=value` applies to every node that declares `name`). The process ends on
Ctrl-C / SIGTERM or when any node finishes (sim_node with `duration`); each node's shutdown work still runs.
"""


def _factory(name: str) -> Callable[[], StoppableNode]:
    path = KNOWN_NODES.get(name, name)
    module_name, _, class_name = path.partition(':')
    if not class_name:
        raise InputError(f'unknown node {name!r}: use one of {", ".join(KNOWN_NODES)} or package.module:Class')
    try:
        return getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as error:
        raise InputError(f'cannot load node {path!r}: {error}') from None


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv if argv is None else argv)
    ros_start = args.index('--ros-args') if '--ros-args' in args else len(args)
    names = args[1:ros_start]
    if not names or any(a in ('-h', '--help') for a in names):
        (sys.stdout if names else sys.stderr).write(USAGE)
        return 0 if names else 2
    try:
        factories = [_factory(name) for name in names]
    except InputError as error:
        sys.stderr.write(f'irb_compose: {error}\n')
        return 2
    return spin_nodes(factories, 'irb_compose', [args[0], *args[ros_start:]])


if __name__ == '__main__':
    sys.exit(main())
