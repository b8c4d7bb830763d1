"""Write data/tx40/tx40.urdf: the vendored Stäubli TX40 URDF plus the suite's drive elements (the transmission).

Input: data/tx40/tx40_mdh_modified.urdf (kinematics, limits, inertials, copied unchanged from FIGAROH's TX40
example) and data/tx40/TX40_config.yaml (its `reduction_ratio`). Output: the same text with, before `</robot>`,
an `<irb_drive joint=... gear_ratio=...>` per joint and the `<irb_coupling>` of the wrist, so that
`irb_model.robots.load_robot('data/tx40/tx40.urdf')` knows motor angle = diag(gear_ratio) @ coupling @ q:

    gear ratios N = reduction_ratio = (32, 32, 45, -48, 45, 32)
    coupling C = identity with C[5, 4] = 1 (0-based): qm6 = 32 (q5 + q6), i.e. q6 = qm6/32 - qm5/45

The coupling is FIGAROH's (examples/staubli_tx40/utils/staubli_tx40_tools.py: the position reduction matrix
diag(N) with [5, 4] = N6, the torque matrix its transpose with [4, 5] = N6); the YAML only says
`has_coupled_wrist`. Nothing else of the YAML is copied: its friction and actuator-inertia values are an earlier
identification in FIGAROH's own parametrisation, not drive data (rotor inertia stays 0, friction that of the
URDF, 0). Run: .venv/bin/python tools/tx40_description.py [--check]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
FOLDER = ROOT / 'data' / 'tx40'
SOURCE_URDF = FOLDER / 'tx40_mdh_modified.urdf'
CONFIG = FOLDER / 'TX40_config.yaml'
OUTPUT = FOLDER / 'tx40.urdf'
JOINTS = tuple(f'joint_{k}' for k in range(1, 7))
WRIST = (5, 4)  # (row, column), 0-based: motor 6 turns with joint 5 as well as joint 6


def reduction_ratios(config_text: str) -> list[float]:
    """The six gear ratios of TX40_config.yaml (identification: robot_params: - reduction_ratio)."""
    ratios = [float(v) for v in yaml.safe_load(config_text)['identification']['robot_params'][0]['reduction_ratio']]
    if len(ratios) != len(JOINTS):
        raise ValueError(f'reduction_ratio has {len(ratios)} values, the TX40 {len(JOINTS)} joints')
    return ratios


def coupling() -> np.ndarray:
    """C of motor angle = diag(N) @ C @ q."""
    matrix = np.eye(len(JOINTS))
    matrix[WRIST] = 1.0
    return matrix


def _number(value: float) -> str:
    return f'{value:g}'


def drive_elements(ratios: list[float]) -> str:
    """The comment, the `<irb_drive>` of each joint and the `<irb_coupling>`, indented for the robot element."""
    rows = ';'.join(' '.join(_number(v) for v in row) for row in coupling())
    lines = ['  <!-- Drives (the suite\'s irb_drive / irb_coupling, read by irb_model.arm.load_urdf), written by',
             '       tools/tx40_description.py: motor angle qm = diag(gear_ratio) @ C @ q, joint torque',
             '       tau = (diag(gear_ratio) @ C)^T tau_motor. Gear ratios: reduction_ratio of TX40_config.yaml.',
             '       C: identity but C[6,5] = 1 (one-based), so qm6 = 32 (q5 + q6), q6 = qm6/32 - qm5/45 and',
             '       tau5 = 45 taum5 + 32 taum6: the coupled wrist of FIGAROH\'s TX40 example',
             '       (examples/staubli_tx40/utils/staubli_tx40_tools.py, Apache-2.0). Rotor inertia and friction',
             '       are left unknown (0): identification finds them. -->']
    lines += [f'  <irb_drive joint="{joint}" gear_ratio="{_number(ratio)}"/>' for joint, ratio in zip(JOINTS, ratios,
                                                                                                        strict=True)]
    lines.append(f'  <irb_coupling joints="{" ".join(JOINTS)}" matrix="{rows}"/>')
    return '\n'.join(lines) + '\n'


def tx40_urdf(urdf_text: str, config_text: str) -> str:
    """The vendored URDF text with the drive elements inserted before its closing `</robot>`."""
    end = urdf_text.rstrip().rfind('</robot>')
    if end < 0 or urdf_text.count('</robot>') != 1:
        raise ValueError('the TX40 URDF must end with one </robot>')
    if '<irb_drive' in urdf_text or '<irb_coupling' in urdf_text:
        raise ValueError('the TX40 URDF has drive elements already')
    return urdf_text[:end] + drive_elements(reduction_ratios(config_text)) + urdf_text[end:]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', type=Path, default=OUTPUT, help=f'where to write it (default {OUTPUT})')
    parser.add_argument('--check', action='store_true', help='only check that --out is what this writes (else exit 1)')
    args = parser.parse_args(argv)
    text = tx40_urdf(SOURCE_URDF.read_text(encoding='utf-8'), CONFIG.read_text(encoding='utf-8'))
    if args.check:
        same = args.out.is_file() and args.out.read_text(encoding='utf-8') == text
        print(f'{args.out}: {"up to date" if same else "differs from what tools/tx40_description.py writes"}')
        return 0 if same else 1
    args.out.write_text(text, encoding='utf-8')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
