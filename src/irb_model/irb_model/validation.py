"""What every model and every load must pass before it reaches a simulator or a controller (ROS-free).

A model (irb_model.robots.load_robot, hence pbrc_node model_file and robot, sim_node robot, reference_node robot,
irb-identify --robot, ident_node robot):
- `urdf_problems`: the URDF's own numbers, read from its XML. urdfdom drops an `<inertial>` it cannot parse and
  loads that link massless, printing only "Could not parse inertial element", so Pinocchio alone cannot see a
  NaN mass. Every inertial finite, mass >= 0, its inertia realisable (irb_model.description.RigidBody.problems:
  symmetric positive semi-definite with the triangle inequalities of the principal moments); joint limits and
  `<dynamics>` finite, damping and friction >= 0; `<irb_drive>` finite, gear ratio non-zero, rotor inertia and
  Stribeck breakaway >= 0, Stribeck velocity > 0; `<transmission>` mechanicalReduction finite and non-zero.
- `body_problems`: every moving body Pinocchio built (a link plus what fixed joints attach to it) has a positive
  mass and a positive semi-definite pseudo-inertia [[Sigma, h], [h^T, m]] within rounding: the inertial
  parameters of a physically realisable body (Wensing, Kim and Slotine, "Linear matrix inequalities for
  physically consistent inertial parameter identification", IEEE RA-L 3(1), 2018; irb_model.regressor).
- `mass_problem`: the moving links' total mass within a factor MASS_FACTOR of the robot description's (its
  links add up to the catalogue mass less the base, nominal A2 of docs/robots.md); an identified model's links
  are the same bodies, so a total off by more than that is a unit error or an unphysical fit.

A load (ABB's load data at the flange; `load_problems`): finite, mass >= 0 and at most LOAD_MASS_MARGIN x the
description's rated payload, centre of mass no further from the flange than the arm is long beyond joint 2
(`arm_length`), inertia realisable and, for a body within that reach R of the flange, principal moments about its
centre of mass at most m R^2 (each point lies within R of an axis through the flange, and the parallel-axis
theorem only adds to the moment about the centre of mass).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from typing import TYPE_CHECKING

import numpy as np

from irb_model.description import RigidBody, RobotDescription, inertia_matrix

if TYPE_CHECKING:
    from irb_model.arm import ArmModel, LoadData

MASS_FACTOR = 2.0  # the moving links' total mass may be 1/2 to 2 times the description's
LOAD_MASS_MARGIN = 1.5  # load data up to 1.5 x the rated payload (nominal A5: the effort limits are twice the
# worst static torque with the rated payload, so the arm still holds such a load)
PSEUDO_INERTIA_ROUNDING = 1e-9  # smallest eigenvalue >= -this x the largest (irb_model.regressor.realisability)
INERTIA_KEYS = ('ixx', 'iyy', 'izz', 'ixy', 'ixz', 'iyz')
_DRIVE_RULES = {'gear_ratio': 'non-zero', 'rotor_inertia': '>= 0', 'stribeck_static': '>= 0',
                'stribeck_velocity': '> 0', 'offset': 'finite'}
_HOLDS = {'non-zero': lambda v: v != 0.0, '>= 0': lambda v: v >= 0.0, '> 0': lambda v: v > 0.0,
          'finite': lambda v: True}


def _numbers(element: ElementTree.Element | None, keys: tuple[str, ...], where: str,
             problems: list[str], default: str | None = None) -> list[float] | None:
    """The attributes `keys` of `element` as finite floats (None and a problem when one is not)."""
    values = []
    for key in keys:
        text = default if element is None else element.get(key, default)
        if text is None:
            problems.append(f'{where} has no {key}')
            return None
        try:
            value = float(text)
        except ValueError:
            problems.append(f'{where} {key} {text!r} is not a number')
            return None
        if not math.isfinite(value):
            problems.append(f'{where} {key} {text} must be finite')
            return None
        values.append(value)
    return values


def _vector(element: ElementTree.Element | None, key: str, where: str, problems: list[str]) -> None:
    """A 'x y z' attribute (origin xyz, rpy) must be three finite numbers."""
    text = '0 0 0' if element is None else element.get(key, '0 0 0')
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        problems.append(f'{where} {key} {text!r} must be three finite numbers')


def _inertial_problems(link: ElementTree.Element, problems: list[str]) -> None:
    name = link.get('name')
    for inertial in link.findall('inertial'):
        where = str(name)
        origin = inertial.find('origin')
        _vector(origin, 'xyz', f'{where} inertial origin', problems)
        _vector(origin, 'rpy', f'{where} inertial origin', problems)
        mass = _numbers(inertial.find('mass'), ('value',), f'{where} mass', problems)
        inertia = _numbers(inertial.find('inertia'), INERTIA_KEYS, f'{where} inertia', problems)
        if mass is None or inertia is None:
            continue
        body = RigidBody(mass[0], (0.0, 0.0, 0.0), inertia_matrix(inertia))
        problems.extend(f'{where}: {problem}' for problem in body.problems())


def _joint_problems(joint: ElementTree.Element, problems: list[str]) -> None:
    where = str(joint.get('name'))
    origin = joint.find('origin')
    _vector(origin, 'xyz', f'{where} origin', problems)
    _vector(origin, 'rpy', f'{where} origin', problems)
    limit = joint.find('limit')
    if limit is not None:
        present = tuple(k for k in ('lower', 'upper', 'effort', 'velocity') if limit.get(k) is not None)
        _numbers(limit, present, f'{where} limit', problems)
    dynamics = joint.find('dynamics')
    if dynamics is not None:
        present = tuple(k for k in ('damping', 'friction') if dynamics.get(k) is not None)
        values = _numbers(dynamics, present, f'{where} dynamics', problems)
        for key, value in zip(present, values or (), strict=False):
            if value < 0.0:
                problems.append(f'{where} {key} {value:g} must be >= 0')


def urdf_problems(root: ElementTree.Element) -> list[str]:
    """What makes the URDF's numbers unphysical (the module docstring), each naming the link or joint and the
    value; empty when none."""
    problems: list[str] = []
    for link in root.findall('link'):
        _inertial_problems(link, problems)
    for joint in root.findall('joint'):
        _joint_problems(joint, problems)
    for drive in root.iter('irb_drive'):
        where = f'{drive.get("joint")} irb_drive'
        for key, rule in _DRIVE_RULES.items():
            if drive.get(key) is None:
                continue
            value = _numbers(drive, (key,), where, problems)
            if value is not None and not _HOLDS[rule](value[0]):
                problems.append(f'{where} {key} {value[0]:g} must be {rule}')
    for transmission in root.iter('transmission'):
        for reduction in transmission.iter('mechanicalReduction'):
            where = f'transmission {transmission.get("name")} mechanicalReduction'
            value = _numbers(reduction, ('value',), where, problems, default=(reduction.text or '').strip())
            if value is not None and value[0] == 0.0:
                problems.append(f'{where} must be non-zero')
    return problems


def body_problems(arm: ArmModel) -> list[str]:
    """Every moving body of `arm`: positive mass, pseudo-inertia positive semi-definite within rounding."""
    from irb_model.regressor import pseudo_inertia

    problems = []
    for joint, link in enumerate(arm.link_names, start=1):
        inertia = arm.model.inertias[joint]
        if not inertia.mass > 0.0:
            problems.append(f'{link} (moved by {arm.joint_names[joint - 1]}): mass {inertia.mass:g} kg, a '
                            'moving link needs a positive mass')
            continue
        values = np.linalg.eigvalsh(pseudo_inertia(inertia.toDynamicParameters()))
        if values[0] < -PSEUDO_INERTIA_ROUNDING * values[-1]:
            problems.append(f'{link}: pseudo-inertia not positive semi-definite (smallest eigenvalue '
                            f'{values[0]:.3g}): not a rigid body')
    drives = arm.drives
    for name, value in zip(arm.joint_names, drives.gear_ratio, strict=True):
        if not (math.isfinite(value) and value != 0.0):
            problems.append(f'{name} gear_ratio {value:g} must be finite and non-zero')
    if not np.all(np.isfinite(drives.coupling)) or abs(np.linalg.det(drives.coupling)) < 1e-9:
        problems.append('irb_coupling must be a finite invertible matrix')
    return problems


def moving_mass(arm: ArmModel) -> float:
    """The total mass of the moving links [kg] (the base carries none of the arm's dynamics)."""
    return float(sum(arm.model.inertias[j].mass for j in range(1, arm.n + 1)))


def mass_problem(arm: ArmModel, description: RobotDescription) -> str | None:
    """None when the moving links' total is within MASS_FACTOR of the description's links' total."""
    expected = sum(body.mass for body in description.links)
    total = moving_mass(arm)
    if expected > 0.0 and expected / MASS_FACTOR <= total <= expected * MASS_FACTOR:
        return None
    return (f'total moving mass {total:.4g} kg is not within a factor {MASS_FACTOR:g} of the {expected:.4g} kg of '
            f'{description.name}\'s links (catalogue {description.catalogue_mass:g} kg with the base)')


def arm_length(arm: ArmModel, frame: str = 'flange') -> float:
    """How far the flange can be from joint 2 at most [m]: the sum of the offsets from joint 2 on (a2 + a3 + d4 +
    d6 for the ABB arms: 0.805 m for the IRB 140, about its catalogue reach of 0.81 m)."""
    model = arm.model
    length = sum(float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(3, model.njoints))
    if model.existFrame(frame):
        placement = model.frames[model.getFrameId(frame)]
        if placement.parentJoint == model.njoints - 1:
            length += float(np.linalg.norm(placement.placement.translation))
    return length


def load_problems(load: LoadData, arm: ArmModel, rated_payload: float) -> list[str]:
    """What makes `load` (load data at the flange) more than `arm` can carry or no body at all (the module
    docstring); `rated_payload` [kg] NaN (no description) bounds the mass by the arm's own moving mass."""
    values = [load.mass, *load.com, *load.inertia]
    if not all(isinstance(v, int | float) for v in values):
        return ['load data must be numbers']
    problems = []
    reach = arm_length(arm)
    if math.isfinite(rated_payload):
        limit, basis = rated_payload * LOAD_MASS_MARGIN, f'{LOAD_MASS_MARGIN:g} x the rated {rated_payload:g} kg'
    else:
        limit, basis = moving_mass(arm), f'the arm\'s own moving mass (no rated payload known for {arm.name})'
    if not (math.isfinite(load.mass) and 0.0 <= load.mass <= limit):
        problems.append(f'payload.mass {load.mass:g} kg must be within [0, {limit:g}] kg ({basis})')
    distance = math.sqrt(sum(c * c for c in load.com)) if all(math.isfinite(c) for c in load.com) else math.nan
    if not distance <= reach:
        problems.append(f'payload.com {list(load.com)} m: the centre of mass {distance:.4g} m from the flange is '
                        f'beyond the arm\'s length of {reach:.4g} m')
    body = RigidBody(load.mass if math.isfinite(load.mass) else 0.0, (0.0, 0.0, 0.0), inertia_matrix(load.inertia))
    problems.extend(f'payload.inertia {list(load.inertia)}: {problem}' for problem in body.problems()
                    if not problem.startswith('mass'))
    if not problems and load.mass > 0.0:
        largest = float(np.max(np.linalg.eigvalsh(body.inertia)))
        if largest > load.mass * reach * reach * (1.0 + 1e-12):
            problems.append(f'payload.inertia: principal moment {largest:.4g} kg m^2 above m R^2 = '
                            f'{load.mass * reach * reach:.4g} kg m^2 (a {load.mass:g} kg body within the arm\'s '
                            f'length R = {reach:.4g} m of the flange)')
    return problems


def one_line(problems: list[str]) -> str:
    """The first problem, and how many more there are: the one line a refusal gives."""
    more = f' (and {len(problems) - 1} more)' if len(problems) > 1 else ''
    return problems[0] + more
