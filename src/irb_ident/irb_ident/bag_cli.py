"""irb-bag: look into run bags and rebuild those cut short by a crash (no ROS graph needed)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

from irb_ident.bags import BagError, bag_info, format_bag_info, recover_bag

DESCRIPTION = """\
Run bags are rosbag2 directories (metadata.yaml version 9, MCAP storage), as recorder_node and irb-excite
write them. Installed with colcon, run it as: ros2 run irb_ident irb-bag COMMAND ...

commands:
  info DIR                  topics with their types, message counts and rates; duration, start and end
                            (log time, s), storage, version, size and chunks; for topics with a header
                            (JointState, JointTrajectory) the gaps in the stamps (a step > 1.5 median steps:
                            lost messages, with an estimate of how many) and the runs (a new run where the
                            stamps go back: a restarted simulator). It checks the whole bag first: every
                            chunk's CRC, every message decoded, the index and metadata.yaml against the data.
  recover DIR [--out DIR2]  rebuild a readable bag (MCAP summary, metadata.yaml) from the .mcap data a
                            crashed recording or a damaged file left in DIR: every decodable message of an
                            intact chunk (its CRC holds) is kept, a chunk cut short or damaged is dropped.
                            Writes DIR2 (default DIR-recovered next to DIR) and reads it back with an
                            independent reader before it reports success; DIR itself is only read. Prints
                            what it kept and dropped (per topic, and why), then the info of the new bag.

Errors (missing, empty, corrupt bags, nothing left to recover) print one line on stderr and exit with code 2;
they suggest recover only when it has intact data to work with."""


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line, like every other error of irb-bag."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f'{self.prog}: {message} (see --help)\n')


def _parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog='irb-bag', description=DESCRIPTION,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest='command', required=True, metavar='COMMAND', parser_class=_OneLineParser)
    info = commands.add_parser('info', help='what a bag holds')
    info.add_argument('bag', metavar='DIR', help='bag directory')
    recover = commands.add_parser('recover', help='rebuild a bag cut short by a crash')
    recover.add_argument('bag', metavar='DIR', help='bag directory left by the crashed recording')
    recover.add_argument('--out', metavar='DIR2', default=None,
                         help='where to write the recovered bag (must not exist; default DIR-recovered)')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == 'info':
            sys.stdout.write(format_bag_info(bag_info(args.bag)))
        else:
            recovery = recover_bag(args.bag, args.out)
            sys.stdout.write(f'recovered {args.bag} into {recovery.path}\n{recovery.summary()}'
                             + format_bag_info(bag_info(recovery.path)))
    except BagError as error:
        sys.stderr.write(f'irb-bag: {error}\n')
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main())
