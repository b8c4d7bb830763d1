"""irb-bag: look into run bags, rebuild those cut short by a crash, import CSV logs, merge a controller's torque
log (no ROS graph needed)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

from irb_bags.check import bag_info, format_bag_info
from irb_bags.csv_import import JointSamples, joint_csv, motor_csv, parse_offsets
from irb_bags.errors import BagError
from irb_bags.recover import recover_bag
from irb_common.outputs import DIRECTORY, OutputError, check_output

DESCRIPTION = """\
Run bags are rosbag2 directories (metadata.yaml version 9, MCAP storage), as recorder_node, irb-excite and
irb-bag import write them. Installed with colcon, run it as: ros2 run irb_bags irb-bag COMMAND ...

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
  import FILE.csv --out BAG [--joints J1,J2,...]
                            a joint log into a new bag (/joint_states, every joint): a header row, then
                            time [s], q_<joint> [rad] of every joint, optionally qd_<joint> [rad/s] of
                            every joint, tau_<joint> [N m] (joint-side torque) of every joint. --joints
                            picks and orders the joints (default: the q_ columns in order).
  import --positions POS.csv --torques TAU.csv --motor-side --robot NAME|URDF --rate HZ
         [--offsets V1,...,Vn] --out BAG
                            motor-side logs (header: the robot's joint names, any case; no time column;
                            motor angles [rad], motor torques [N m]; sample k at t = k / HZ) converted with
                            the robot's transmission T = diag(gear_ratio) coupling: q = T^-1 qm + offsets,
                            tau = T^T taum. Offsets [rad] may be multiples of pi (0,-pi/2,pi/2,0,0,0; write
                            --offsets=-pi/2,... when the first is negative). Velocities are left empty.

  merge-torque BAG TORQUE.csv --robot NAME|URDF --out BAG2
                            the real-robot workflow (docs/egm_driver.md): a joint log recorded from
                            egm_driver_node (no efforts) and the controller's motor-torque log (CSV time,
                            joint, torque: irb_driver/config/rapid/TorqueLog.mod, irb-fake-egm --torque-log) aligned in
                            time by cross-correlating the logged torque with the robot model's torque along
                            the joint log, written as one run bag for irb-identify --model arm. Refused: a
                            log with gaps over 50 ms, duplicated or backward rows, one that does not correlate
                            (a true coefficient over the overlap, at least 4 s), or whose gain against the
                            model is outside 0.25..4 on a judged joint (a wrong unit; --accept-gain merges it).

Output. import, merge-torque and recover check their output directory before any work (it must not exist; its
parent must be a writable directory), write the bag under a temporary name beside it (.NAME.partial-XXXXXX)
and rename it when it is complete: a failure (a full disk, a bad input found late) leaves no output and no
folder that blocks a retry.

Errors (missing, empty, corrupt bags, nothing left to recover, an output that cannot be written; for import a
bad CSV file, named with the data row and column of a bad cell) print one line on stderr and exit with code 2;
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
    imports = commands.add_parser('import', help='a CSV joint log into a bag')
    imports.add_argument('csv', metavar='FILE.csv', nargs='?', default=None, help='a log in the standard form')
    imports.add_argument('--out', metavar='BAG', required=True, help='the bag directory to write (must not exist)')
    imports.add_argument('--joints', metavar='J1,J2,...', default=None,
                         help='standard form: the joints to import, in this order (default: every q_ column)')
    imports.add_argument('--positions', metavar='POS.csv', default=None, help='motor-side form: motor angles [rad]')
    imports.add_argument('--torques', metavar='TAU.csv', default=None, help='motor-side form: motor torques [N m]')
    imports.add_argument('--motor-side', action='store_true', help='convert motor angles and torques to the joints')
    imports.add_argument('--robot', metavar='NAME|URDF', default=None,
                         help='motor-side form: the robot whose transmission and joint names apply')
    imports.add_argument('--rate', metavar='HZ', type=float, default=None, help='motor-side form: sampling rate')
    imports.add_argument('--offsets', metavar='V1,...', default=None,
                         help='motor-side form: added to the joint angles [rad] after the conversion')
    imports.set_defaults(import_parser=imports)
    merge = commands.add_parser('merge-torque', help='the controller\'s torque log into a joint log')
    merge.add_argument('bag', metavar='BAG', help='the joint log (recorder_node of egm_driver_node\'s /joint_states)')
    merge.add_argument('torque', metavar='TORQUE.csv', help='the torque log: time, joint, torque')
    merge.add_argument('--robot', metavar='NAME|URDF', required=True, help='the robot model for the alignment')
    merge.add_argument('--out', metavar='BAG2', required=True, help='the merged bag to write (must not exist)')
    merge.add_argument('--accept-gain', action='store_true',
                       help='merge even where a joint\'s logged torque is not about the model\'s (gain logged/model '
                       'outside 0.25..4: a wrong unit or side, refused by default); the gains are printed')
    return parser


def _progress(line: str) -> None:
    sys.stdout.write(line + '\n')
    sys.stdout.flush()


def _import_samples(args: argparse.Namespace) -> JointSamples:
    """The samples `irb-bag import` asks for; usage errors (exit 2) for options of the other form."""
    command = args.import_parser
    motor = [name for name in ('positions', 'torques', 'robot', 'rate', 'offsets') if getattr(args, name) is not None]
    if not args.motor_side:
        if motor:
            command.error(f'--{motor[0]} belongs to the motor-side form: add --motor-side (without FILE.csv)')
        if args.csv is None:
            command.error('give FILE.csv, or --positions and --torques with --motor-side')
        joints = None if args.joints is None else [name.strip() for name in args.joints.split(',')]
        _progress(f'irb-bag import: reading {args.csv}')
        return joint_csv(args.csv, joints)
    if args.csv is not None or args.joints is not None:
        command.error('--motor-side reads --positions and --torques (no FILE.csv, no --joints: the robot names '
                      'the joints)')
    lacking = [f'--{name}' for name in ('positions', 'torques', 'robot', 'rate') if getattr(args, name) is None]
    if lacking:
        command.error(f'--motor-side needs {", ".join(lacking)}')
    offsets = None if args.offsets is None else parse_offsets(args.offsets)
    _progress(f'irb-bag import: reading {args.positions} and {args.torques} (motor side, {args.robot})')
    return motor_csv(args.positions, args.torques, args.robot, args.rate, offsets)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command != 'info' and args.out is not None:
            check_output(args.out, DIRECTORY)  # before any work
        if args.command == 'info':
            sys.stdout.write(format_bag_info(bag_info(args.bag)))
        elif args.command == 'merge-torque':
            from irb_bags.torque_merge import merge_torque
            from irb_model.robots import load_robot
            try:
                arm = load_robot(args.robot)
            except ValueError as error:
                raise BagError(str(error)) from None
            report = merge_torque(args.bag, args.torque, args.out, arm, accept_gain=args.accept_gain)
            sys.stdout.write(report.summary() + '\n')
        elif args.command == 'import':
            samples = _import_samples(args)
            samples.write(args.out)
            sys.stdout.write(samples.summary(args.out) + '\n')
        else:
            recovery = recover_bag(args.bag, args.out)
            sys.stdout.write(f'recovered {args.bag} into {recovery.path}\n{recovery.summary()}'
                             + format_bag_info(bag_info(recovery.path)))
    except (BagError, OutputError) as error:
        sys.stderr.write(f'irb-bag: {error}\n')
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main())
