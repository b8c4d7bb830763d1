"""The robots the suite knows, by name, and loading any arm: `list_robots()`, `load_robot(name_or_urdf_path)`.

Names are the files `src/irb_model/config/robots/NAME.yaml` (irb140, irb1600_6_12, irb1600_10_145, irb4600_60_205,
irb4600_40_255); a path to a `.urdf` file loads that arm instead. Both give an `irb_model.arm.ArmModel`.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from pathlib import Path

from irb_model.arm import STANDARD_GRAVITY_VECTOR, ArmModel, LoadData, load_urdf
from irb_model.description import RobotDescription, read_description
from irb_model.errors import InputError
from irb_model.resources import MAX_MODEL_BYTES, config_folders, read_regular_file
from irb_model.urdf import description_urdf
from irb_model.validation import load_problems, mass_problem, one_line

ROBOTS_FOLDER = 'robots'


def _robot_folders() -> list[Path]:
    """Where description files live: irb_model's src/irb_model/config/robots (resources.config_folders)."""
    return config_folders('irb_model', ROBOTS_FOLDER)


def list_robots() -> list[str]:
    """Names of the robot descriptions available, sorted."""
    return sorted({path.stem for folder in _robot_folders() for path in folder.glob('*.yaml')})


def robot_description(name: str) -> RobotDescription:
    """The description `name` (InputError listing the known names when there is none)."""
    for folder in _robot_folders():
        path = folder / f'{name}.yaml'
        if path.is_file():
            return read_description(path)
    raise InputError(f'unknown robot {name!r}; known: {", ".join(list_robots()) or "none"} (or a .urdf path)')


def description_payloads(description: RobotDescription) -> dict[str, LoadData]:
    """The description's payloads as load data at the flange (irb-robot show NAME lists them)."""
    return {key: LoadData(body.mass, body.com, (body.inertia[0, 0], body.inertia[1, 1], body.inertia[2, 2],
                                                body.inertia[0, 1], body.inertia[0, 2], body.inertia[1, 2]))
            for key, body in description.payloads.items()}


def payload_data(robot: str | Path, name: str) -> LoadData:
    """The load data of the payload `name` of robot `robot`'s description (InputError naming the known ones)."""
    text = str(robot)
    payloads = {} if text.endswith('.urdf') or os.sep in text else description_payloads(robot_description(text))
    if name not in payloads:
        raise InputError(f'{Path(text).stem}: no payload {name!r}; known: {", ".join(payloads) or "none"}')
    return payloads[name]


def load_robot(name_or_urdf_path: str | Path, payload: LoadData | str | None = None,
               gravity: Sequence[float] = STANDARD_GRAVITY_VECTOR,
               description: RobotDescription | None = None) -> ArmModel:
    """The arm model of a named robot or a URDF file, carrying `payload` (a LoadData, or a payload name of the
    description), under `gravity` [m/s^2] in base_link.

    Every load is validated (InputError in one line naming the file, the link or joint and the value): a URDF
    is read only when it is a regular file of at most MAX_MODEL_BYTES (irb_model.resources.read_regular_file),
    its numbers and bodies must be physical (irb_model.validation), and its moving mass plausible against
    `description` (default: the description its `<robot name>` names, when it names one)."""
    text = str(name_or_urdf_path)
    if text.endswith('.urdf') or os.sep in text:
        path = Path(text)
        arm = load_urdf(read_regular_file(path, InputError, '', MAX_MODEL_BYTES), path.stem, gravity)
        description = description or known_description(arm)
        problem = mass_problem(arm, description) if description is not None else None
        if problem:
            raise InputError(f'{path}: {problem}')
    else:
        description = robot_description(text)
        arm = load_urdf(description_urdf(description), description.name, gravity)
    return arm.with_payload(payload_data(text, payload) if isinstance(payload, str) else payload)


def known_description(arm: ArmModel) -> RobotDescription | None:
    """The description the URDF's `<robot name>` names (a description's URDF and what irb-identify --out writes
    from it keep the name), None for another robot."""
    name = ElementTree.fromstring(arm.urdf()).get('name', '')
    return robot_description(name) if name in list_robots() else None


def check_load(load: LoadData, arm: ArmModel, description: RobotDescription | None = None) -> None:
    """InputError in one line unless `load` is load data `arm` can carry (irb_model.validation.load_problems,
    with the rated payload of `description`, default the arm's own)."""
    description = description or known_description(arm)
    problems = load_problems(load, arm, description.rated_payload if description is not None else math.nan)
    if problems:
        raise InputError(one_line(problems))
