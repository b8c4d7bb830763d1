"""Parameters theta = (k1, k2, k3, k4, ku) of the joint-6 model, thesis eq. 3.6-3.11."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import yaml

from irb_model.errors import InputError
from irb_model.resources import config_path, read_yaml

PARAMETER_NAMES: tuple[str, ...] = ('k1', 'k2', 'k3', 'k4', 'ku')
STANDARD_GRAVITY = 9.81  # m/s^2, the value the thesis uses in eq. 3.11
DEFAULT_PARAMS_FILE = 'irb140_joint6_table3_2.yaml'


@dataclass(frozen=True)
class Joint6Params:
    """theta of eq. 3.11: q'' = -k1 sign(q') - k2 q' - k3 g sin q - k4 g cos q + ku u.

    k1 = a/J [rad/s^2] (Coulomb), k2 = b/J [1/s] (viscous), k3 = m lmx/J and k4 = m lmy/J [1/m] (gravity),
    ku = 1/J [rad/(N m s^2)] with J = m (lmx^2 + lmy^2) + I6z the inertia about the axis (eq. 3.6-3.10).
    """

    k1: float
    k2: float
    k3: float
    k4: float
    ku: float
    g: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        for name in (*PARAMETER_NAMES, 'g'):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise InputError(f'joint-6 parameter {name} must be a finite number, got {value!r}')

    @property
    def inertia(self) -> float:
        """J = 1/ku [kg m^2] (eq. 3.10)."""
        return 1.0 / self.ku

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        """theta in the order (k1, k2, k3, k4, ku) of the regression (eq. 3.18)."""
        return (self.k1, self.k2, self.k3, self.k4, self.ku)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def replace(self, **changes: float) -> Joint6Params:
        return replace(self, **changes)

    def physical_problems(self) -> list[str]:
        """Sign conditions a real joint satisfies (k1 >= 0, k2 >= 0, ku > 0); empty when all hold."""
        problems = []
        if self.k1 < 0:
            problems.append(f'k1 = {self.k1:g} < 0: Coulomb friction cannot push the joint along')
        if self.k2 < 0:
            problems.append(f'k2 = {self.k2:g} < 0: viscous friction cannot feed energy in')
        if self.ku <= 0:
            problems.append(f'ku = {self.ku:g} <= 0: ku = 1/J and an inertia is positive')
        return problems

    def require_physical(self) -> Joint6Params:
        """Raise InputError when a sign condition fails; used where a plant must be physical."""
        problems = self.physical_problems()
        if problems:
            raise InputError('unphysical joint-6 parameters: ' + '; '.join(problems))
        return self

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], source: str = 'mapping') -> Joint6Params:
        """Build from a flat mapping with keys k1..ku (and optional g), or from a file that nests one.

        Accepted nestings: a ROS parameter file (`node: ros__parameters: {...}`) and any single-key wrapper.
        """
        flat = _find_parameter_mapping(mapping)
        if flat is None:
            raise InputError(f'{source}: no mapping with keys {", ".join(PARAMETER_NAMES)} found')
        values: dict[str, float] = {}
        for name in (*PARAMETER_NAMES, 'g'):
            if name not in flat:
                if name == 'g':
                    continue
                raise InputError(f'{source}: missing parameter {name}')
            raw = flat[name]
            if isinstance(raw, bool) or not isinstance(raw, int | float):
                raise InputError(f'{source}: parameter {name} must be a number, got {raw!r}')
            values[name] = float(raw)
        try:
            return cls(**values)
        except ValueError as error:
            raise InputError(f'{source}: {error}') from None


def _find_parameter_mapping(node: Any) -> Mapping[str, Any] | None:
    if not isinstance(node, Mapping):
        return None
    if all(name in node for name in PARAMETER_NAMES):
        return node
    for value in node.values():
        found = _find_parameter_mapping(value)
        if found is not None:
            return found
    return None


def load_joint6_params(path: str | Path | None = None) -> Joint6Params:
    """Load theta from a YAML file; without a path, the thesis Table 3.2 file shipped in config/."""
    file_path = Path(path) if path else config_path('irb_model', DEFAULT_PARAMS_FILE)
    data = read_yaml(file_path, InputError, 'joint-6 parameter file')
    return Joint6Params.from_mapping(data or {}, source=str(file_path))


def save_joint6_params(params: Joint6Params, path: str | Path, comment: str = '') -> None:
    """Write theta as the flat YAML mapping `load_joint6_params` reads."""
    header = ''.join(f'# {line}\n' for line in comment.splitlines())
    Path(path).write_text(header + yaml.safe_dump(params.as_dict(), sort_keys=False))
