"""The robots the suite knows, by name, and loading any arm: `list_robots()`, `load_robot(name_or_urdf_path)`.

Names are the files `config/robots/NAME.yaml` (irb140, irb1600_6_12, irb1600_10_145, irb4600_60_205,
irb4600_40_255); a path to a `.urdf` file loads that arm instead. Both give an `irb_model.arm.ArmModel`.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

from irb_model.arm import STANDARD_GRAVITY_VECTOR, ArmModel, LoadData, load_urdf
from irb_model.description import RobotDescription, read_description
from irb_model.urdf import description_urdf

ROBOTS_FOLDER = 'robots'


def _robot_folders() -> list[Path]:
    """Where description files live: installed share/irb_model/config/robots, then the source tree's config/."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p] + [sys.prefix]
    folders = [Path(p) / 'share' / 'irb_model' / 'config' / ROBOTS_FOLDER for p in prefixes]
    folders.append(Path(__file__).resolve().parents[3] / 'config' / ROBOTS_FOLDER)
    return [folder for folder in folders if folder.is_dir()]


def list_robots() -> list[str]:
    """Names of the robot descriptions available, sorted."""
    return sorted({path.stem for folder in _robot_folders() for path in folder.glob('*.yaml')})


def robot_description(name: str) -> RobotDescription:
    """The description `name` (ValueError listing the known names when there is none)."""
    for folder in _robot_folders():
        path = folder / f'{name}.yaml'
        if path.is_file():
            return read_description(path)
    raise ValueError(f'unknown robot {name!r}; known: {", ".join(list_robots()) or "none"} (or a .urdf path)')


def description_payloads(description: RobotDescription) -> dict[str, LoadData]:
    """The description's payloads as load data at the flange (irb-robot show NAME lists them)."""
    return {key: LoadData(body.mass, body.com, (body.inertia[0, 0], body.inertia[1, 1], body.inertia[2, 2],
                                                body.inertia[0, 1], body.inertia[0, 2], body.inertia[1, 2]))
            for key, body in description.payloads.items()}


def payload_data(robot: str | Path, name: str) -> LoadData:
    """The load data of the payload `name` of robot `robot`'s description (ValueError naming the known ones)."""
    text = str(robot)
    payloads = {} if text.endswith('.urdf') or os.sep in text else description_payloads(robot_description(text))
    if name not in payloads:
        raise ValueError(f'{Path(text).stem}: no payload {name!r}; known: {", ".join(payloads) or "none"}')
    return payloads[name]


def load_robot(name_or_urdf_path: str | Path, payload: LoadData | str | None = None,
               gravity: Sequence[float] = STANDARD_GRAVITY_VECTOR) -> ArmModel:
    """The arm model of a named robot or a URDF file, carrying `payload` (a LoadData, or a payload name of the
    description), under `gravity` [m/s^2] in base_link."""
    text = str(name_or_urdf_path)
    if text.endswith('.urdf') or os.sep in text:
        path = Path(text)
        try:
            urdf = path.read_text()
        except OSError as error:
            raise ValueError(f'{path}: {error.strerror}') from None
        arm = load_urdf(urdf, path.stem, gravity)
    else:
        description = robot_description(text)
        arm = load_urdf(description_urdf(description), description.name, gravity)
    return arm.with_payload(payload_data(text, payload) if isinstance(payload, str) else payload)
