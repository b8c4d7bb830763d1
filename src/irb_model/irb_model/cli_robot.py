"""irb-robot: the robot descriptions the suite knows (list, show, urdf); no ROS graph needed."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import NoReturn

import numpy as np

from irb_model.arm_plant import joint6_parameters
from irb_model.errors import InputError
from irb_model.robots import list_robots, load_robot, robot_description
from irb_model.urdf import description_urdf

DESCRIPTION = """\
commands:
  list               the robot names (files src/irb_model/config/robots/NAME.yaml)
  show NAME          kinematics, limits, nominal dynamics, drives and payloads of NAME as tables
  urdf NAME [--out]  the URDF of NAME (ROS-Industrial frames base_link, link_1..link_6, flange, tool0; inertials,
                     limits, simple visual geometry, drive data); stdout, or --out FILE

The dynamics of every description are NOMINAL (no inertial data of these robots is public): see
docs/robots.md for where each number comes from. Installed with colcon: ros2 run irb_model irb-robot ...
Errors print one line on stderr and exit with code 2."""


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f'irb-robot: {message}\n')


def parser() -> argparse.ArgumentParser:
    p = _OneLineParser(prog='irb-robot', description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = p.add_subparsers(dest='command', required=True)
    commands.add_parser('list', help='robot names')
    show = commands.add_parser('show', help='tables of one robot')
    show.add_argument('name')
    urdf = commands.add_parser('urdf', help='write the URDF of one robot')
    urdf.add_argument('name')
    urdf.add_argument('--out', type=Path, help='file to write (default stdout)')
    return p


def show(name: str) -> str:
    """The tables of `irb-robot show`."""
    description = robot_description(name)
    arm = load_robot(name)
    dh = description.dh
    lines = [f'{description.name}: {description.title}',
             f'dynamics: {"NOMINAL (not ABB data; docs/robots.md)" if description.nominal_dynamics else "given"}; '
             f'catalogue mass {description.catalogue_mass:g} kg (links {sum(b.mass for b in description.links):.1f}'
             f' + base {description.base_mass:.1f})',
             'DH (m): ' + ', '.join(f'{k} {v:g}' for k, v in dh.items()), '',
             f'{"joint":<9}{"range (deg)":>18}{"speed":>9}{"effort":>9}{"gear":>7}{"rotor":>10}{"armature":>10}'
             f'{"Fc":>7}{"Fv":>7}{"Fs":>7}{"vs":>7}',
             f'{"":<9}{"":>18}{"deg/s":>9}{"N m":>9}{"":>7}{"kg m2":>10}{"kg m2":>10}{"N m":>7}{"N m s":>7}'
             f'{"N m":>7}{"rad/s":>7}']
    armature = np.diag(arm.drives.armature)
    for joint, a in zip(description.joints, armature, strict=True):
        lines.append(f'{joint.name:<9}{f"{math.degrees(joint.lower):.0f} .. {math.degrees(joint.upper):.0f}":>18}'
                     f'{math.degrees(joint.velocity):>9.0f}{joint.effort:>9.4g}{joint.gear_ratio:>7.4g}'
                     f'{joint.rotor_inertia:>10.3g}{a:>10.3g}{joint.coulomb:>7.3g}{joint.viscous:>7.3g}'
                     f'{joint.stribeck_static:>7.3g}{joint.stribeck_velocity:>7.3g}')
    lines += ['', f'{"link":<9}{"mass kg":>9}{"com (m, link frame)":>28}{"Ixx":>9}{"Iyy":>9}{"Izz":>9}'
                  f'{"Ixy":>9}{"Ixz":>9}{"Iyz":>9}']
    for index, body in enumerate(description.links, start=1):
        i = body.inertia
        com = ', '.join(f'{c:.3f}' for c in body.com)
        lines.append(f'{f"link_{index}":<9}{body.mass:>9.3f}{f"({com})":>28}'
                     + ''.join(f'{v:>9.4f}' for v in (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])))
    coupled = not np.array_equal(description.transmission, np.eye(6))
    lines += ['', f'transmission: {"coupled (see the file)" if coupled else "identity (no wrist coupling)"}']
    if description.payloads:
        lines += ['', 'payloads (flange frame): ' + '; '.join(
            f'{key} {body.mass:g} kg at ({", ".join(f"{c:g}" for c in body.com)})'
            for key, body in description.payloads.items())]
    if name == 'irb140':
        theta = joint6_parameters(arm.with_drives(stribeck_static=np.zeros(6)))
        lines += ['', 'joint 6 with q1..q5 = 0 as thesis eq. 3.11 (empty flange): '
                  + ', '.join(f'{n} = {getattr(theta, n):.5g}' for n in ('k1', 'k2', 'k3', 'k4', 'ku'))]
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.command == 'list':
            print('\n'.join(list_robots()))
        elif args.command == 'show':
            print(show(args.name))
        else:
            text = description_urdf(robot_description(args.name))
            if args.out:
                args.out.write_text(text)
                print(f'wrote {args.out}', file=sys.stderr)
            else:
                sys.stdout.write(text)
    except (InputError, OSError) as error:
        print(f'irb-robot: {error}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
