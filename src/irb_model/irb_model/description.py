"""Robot descriptions: the constant data of an arm (kinematics, limits, nominal dynamics), read from YAML.

One file per robot in `irb_model/config/robots/NAME.yaml` (see docs/robots.md for the schema and the provenance of every
number). A description is plain data: `irb_model.urdf` turns it into a URDF, `irb_model.arm` into a dynamics
model. Errors are `DescriptionError` with one line naming the file and the key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from irb_model.errors import InputError
from irb_model.resources import read_yaml

JOINT_NAMES = tuple(f'joint_{i}' for i in range(1, 7))
LINK_NAMES = tuple(f'link_{i}' for i in range(1, 7))
DH_KEYS = ('d1', 'a1', 'a2', 'a3', 'd4', 'd6')


class DescriptionError(InputError):
    """A robot description file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class RigidBody:
    """mass [kg], centre of mass [m] and inertia about it [kg m^2] (3x3), in one frame."""

    mass: float
    com: tuple[float, float, float]
    inertia: np.ndarray

    def problems(self) -> list[str]:
        """Physical realisability: m >= 0, inertia symmetric positive semi-definite with the triangle inequalities
        (equivalently a positive semi-definite pseudo-inertia); empty when realisable."""
        found = []
        if not (math.isfinite(self.mass) and self.mass >= 0.0):
            found.append(f'mass {self.mass!r} kg must be finite and >= 0')
        inertia = self.inertia
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)) or not np.allclose(inertia, inertia.T):
            return [*found, 'inertia must be a finite symmetric 3x3 matrix']
        moments = np.linalg.eigvalsh(inertia)
        tolerance = 1e-12 * max(1.0, float(np.max(np.abs(moments))))
        if moments[0] < -tolerance:
            found.append(f'inertia is not positive semi-definite (principal moments {moments.tolist()})')
        elif 2.0 * np.max(moments) > np.sum(moments) + tolerance:
            found.append(f'principal moments {moments.tolist()} violate the triangle inequality')
        return found


def inertia_matrix(values: Sequence[float]) -> np.ndarray:
    """[ixx, iyy, izz, ixy, ixz, iyz] -> the symmetric 3x3 matrix."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in values)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass(frozen=True)
class JointDescription:
    """One revolute joint: limits [rad, rad/s, N m] and its drive (gear, rotor [kg m^2 motor side], friction)."""

    name: str
    lower: float
    upper: float
    velocity: float
    effort: float
    gear_ratio: float = 1.0
    rotor_inertia: float = 0.0
    coulomb: float = 0.0
    viscous: float = 0.0
    stribeck_static: float = 0.0
    stribeck_velocity: float = 0.01


@dataclass(frozen=True)
class RobotDescription:
    """A six-axis ABB arm: DH lengths (standard DH, ABB's zero and signs), joints, links, transmission."""

    name: str
    title: str
    dh: Mapping[str, float]
    joints: tuple[JointDescription, ...]
    links: tuple[RigidBody, ...]
    transmission: np.ndarray              # motor angle = diag(gear_ratio) @ transmission @ q
    catalogue_mass: float = math.nan
    rated_payload: float = math.nan
    base_mass: float = 0.0
    nominal_dynamics: bool = True
    payloads: Mapping[str, RigidBody] = field(default_factory=dict)
    source: str = ''
    joint_origins: tuple[tuple[float, float, float], ...] = ()  # ROS-I's own placement, when it differs


def _number(mapping: Mapping[str, Any], key: str, where: str, default: float | None = None) -> float:
    if key not in mapping:
        if default is None:
            raise DescriptionError(f'{where}: missing {key}')
        return default
    value = mapping[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise DescriptionError(f'{where}: {key} must be a finite number, got {value!r}')
    return float(value)


def _body(entry: Mapping[str, Any], where: str) -> RigidBody:
    com = entry.get('com', [0.0, 0.0, 0.0])
    inertia = entry.get('inertia', [0.0] * 6)
    if not (isinstance(com, list) and len(com) == 3 and isinstance(inertia, list) and len(inertia) == 6):
        raise DescriptionError(f'{where}: com needs 3 values and inertia 6 (ixx, iyy, izz, ixy, ixz, iyz)')
    try:
        body = RigidBody(_number(entry, 'mass', where), tuple(float(c) for c in com), inertia_matrix(inertia))
    except (TypeError, ValueError) as error:
        raise DescriptionError(f'{where}: {error}') from None
    problems = body.problems()
    if problems:
        raise DescriptionError(f'{where}: not physically realisable: {"; ".join(problems)}')
    return body


def _joint(entry: Mapping[str, Any], where: str) -> JointDescription:
    def number(key: str, default: float | None = None) -> float:
        return _number(entry, key, where, default)

    joint = JointDescription(
        str(entry.get('name', '')), math.radians(number('lower_deg')), math.radians(number('upper_deg')),
        math.radians(number('velocity_deg')), number('effort'), number('gear_ratio', 1.0),
        number('rotor_inertia', 0.0), number('coulomb', 0.0), number('viscous', 0.0),
        number('stribeck_static', 0.0), number('stribeck_velocity', 0.01))
    if not joint.lower < joint.upper:
        raise DescriptionError(f'{where}: lower_deg must be below upper_deg')
    for key in ('velocity', 'effort', 'gear_ratio', 'stribeck_velocity'):
        if not getattr(joint, key) > 0.0:
            raise DescriptionError(f'{where}: {key} must be > 0')
    for key in ('rotor_inertia', 'coulomb', 'viscous', 'stribeck_static'):
        if getattr(joint, key) < 0.0:
            raise DescriptionError(f'{where}: {key} must be >= 0')
    return joint


def parse_description(data: Any, source: str = 'description') -> RobotDescription:
    """A RobotDescription from the YAML mapping of src/irb_model/config/robots/NAME.yaml (schema: docs/robots.md)."""
    if not isinstance(data, Mapping):
        raise DescriptionError(f'{source}: expected a mapping')
    dh = data.get('dh')
    if not isinstance(dh, Mapping):
        raise DescriptionError(f'{source}: missing dh (d1, a1, a2, a3, d4, d6)')
    lengths = {key: _number(dh, key, f'{source}: dh') for key in DH_KEYS}
    joints, links = data.get('joints'), data.get('links')
    if not (isinstance(joints, list) and len(joints) == 6 and isinstance(links, list) and len(links) == 6):
        raise DescriptionError(f'{source}: joints and links must list six entries each')
    joint_list = tuple(_joint(j, f'{source}: joints[{i}]') for i, j in enumerate(joints))
    if tuple(j.name for j in joint_list) != JOINT_NAMES:
        raise DescriptionError(f'{source}: joints must be named {", ".join(JOINT_NAMES)} in order')
    link_list = tuple(_body(link, f'{source}: links[{i}]') for i, link in enumerate(links))
    if tuple(str(link.get('name', '')) for link in links) != LINK_NAMES:
        raise DescriptionError(f'{source}: links must be named {", ".join(LINK_NAMES)} in order')
    transmission = data.get('transmission', 'identity')
    matrix = np.eye(6) if transmission == 'identity' else np.asarray(transmission, dtype=float)
    if matrix.shape != (6, 6) or not np.all(np.isfinite(matrix)) or abs(np.linalg.det(matrix)) < 1e-9:
        raise DescriptionError(f'{source}: transmission must be identity or an invertible 6x6 matrix')
    origins = data.get('joint_origins') or ()
    if origins and not (isinstance(origins, list) and len(origins) == 6
                        and all(isinstance(o, list) and len(o) == 3 for o in origins)):
        raise DescriptionError(f'{source}: joint_origins must list six [x, y, z] (m)')
    try:
        origins = tuple(tuple(float(c) for c in o) for o in origins)
    except (TypeError, ValueError):
        raise DescriptionError(f'{source}: joint_origins must be numbers') from None
    payloads = data.get('payloads') or {}
    if isinstance(payloads, list):  # a list of bodies with a `name` each
        if not all(isinstance(entry, Mapping) and entry.get('name') for entry in payloads):
            raise DescriptionError(f'{source}: every payload needs a name')
        payloads = {str(entry['name']): entry for entry in payloads}
    if not isinstance(payloads, Mapping):
        raise DescriptionError(f'{source}: payloads must list bodies with a name each')
    return RobotDescription(
        name=str(data.get('name', Path(source).stem)), title=str(data.get('title', '')), dh=lengths,
        joints=joint_list, links=link_list, transmission=matrix,
        catalogue_mass=_number(data, 'catalogue_mass', source, math.nan),
        rated_payload=_number(data, 'rated_payload', source, math.nan),
        base_mass=_number(data, 'base_mass', source, 0.0), nominal_dynamics=bool(data.get('nominal_dynamics', True)),
        payloads={str(k): _body(v, f'{source}: payloads.{k}') for k, v in payloads.items()}, source=source,
        joint_origins=origins)


def read_description(path: str | Path) -> RobotDescription:
    """Read and check a description file."""
    path = Path(path)
    return parse_description(read_yaml(path, DescriptionError, 'robot description'), str(path))
