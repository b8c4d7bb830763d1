"""The excitation trajectory file: a designed Fourier series as YAML, loaded back, sampled at any rate, validated.

Format (docs/excitation.md), one YAML mapping:

    format: irb_excitation_trajectory   # and version: 1
    robot: irb140                       # a name load_robot knows, or a URDF path
    joints: [joint_1, ..., joint_6]
    frequency: 0.1                      # base frequency f [Hz]; wf = 2 pi f; period = 1 / f [s]
    period: 10.0
    harmonics: 5
    periods: 5                          # periods a run repeats unless told otherwise
    offsets: [...]                      # q0_j [rad]
    a: [[...], ...]                     # n rows of H coefficients [rad/s]
    b: [[...], ...]                     #   q_j = q0_j + sum_l a_jl/(l wf) sin(l wf t) - b_jl/(l wf) cos(l wf t)
    start: [...]                        # q(0) [rad]: the pose the run starts (and every period ends) at rest
    limits: {lower, upper, velocity, acceleration, effort, rms_speed: [...] per joint, floor, base_radius [m],
             frame}
    figures: {cond, cond_scaled, logdet, logdet_scaled, samples}   # of the base regressor over one period
    design: {seed, starts, samples, iterations, seconds, scale, check_rate}

Loading checks the structure (one line naming the file and the key), that the series is at rest at t = 0, and
with an arm that its joints match, that `limits` lie within the arm's own limits and that the trajectory keeps
them on a fine grid (irb_ident.arm.design.check).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from irb_common.outputs import FILE, whole_output
from irb_ident.arm.design import Design, DesignLimits, check
from irb_ident.excitation import FourierSeries, MotionLimits
from irb_model.arm import ArmModel
from irb_model.errors import InputError
from irb_model.resources import read_yaml

FORMAT = 'irb_excitation_trajectory'
VERSION = 1
REST_TOLERANCE = 1e-9  # rad/s and rad/s^2: q'(0), q''(0) of a stored trajectory (printed to 17 digits: ~1e-15)


class TrajectoryError(InputError):
    """A trajectory file that cannot be used; the message names the file and the key, or the violated limit."""


@dataclass(frozen=True)
class ExcitationTrajectory:
    """A periodic excitation of `joints` of `robot`, the limits it was designed for and how well it excites."""

    robot: str
    joints: tuple[str, ...]
    series: FourierSeries
    limits: DesignLimits
    periods: int = 1
    figures: dict[str, Any] = field(default_factory=dict)
    design: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def of_design(cls, robot: str, arm: ArmModel, design: Design, periods: int,
                  check_rate: float = 1000.0) -> ExcitationTrajectory:
        info = {'seed': design.seed, 'starts': design.starts, 'iterations': design.iterations,
                'seconds': round(design.seconds, 3), 'scale': design.scale, 'check_rate': check_rate}
        return cls(robot, arm.joint_names, design.series, design.limits, periods, design.figures.as_dict(), info)

    @property
    def period(self) -> float:
        return self.series.period

    @property
    def duration(self) -> float:
        """periods x period [s]."""
        return self.periods * self.period

    @property
    def start(self) -> np.ndarray:
        """q(0) [rad], where a run starts at rest."""
        return self.series.sample(0.0)[0][0]

    def sample(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q', q'') at times t [s], each (N, n): the series is periodic, so any t is valid."""
        return self.series.sample(t)

    def times(self, rate: float, periods: int | None = None) -> np.ndarray:
        """Sample times at `rate` [Hz] over `periods` (default self.periods) periods, both ends included."""
        steps = round((self.periods if periods is None else periods) * self.period * rate)
        return np.arange(steps + 1) / rate

    def as_dict(self) -> dict[str, Any]:
        s, lim = self.series, self.limits
        return {
            'format': FORMAT, 'version': VERSION, 'robot': self.robot, 'joints': list(self.joints),
            'frequency': s.base_omega / (2 * math.pi), 'period': s.period, 'harmonics': s.harmonics,
            'periods': self.periods, 'offsets': s.offsets.tolist(), 'a': s.a.tolist(), 'b': s.b.tolist(),
            'start': self.start.tolist(),
            'limits': {'lower': lim.lower.tolist(), 'upper': lim.upper.tolist(),
                       'velocity': np.asarray(lim.motion.velocity).tolist(),
                       'acceleration': np.asarray(lim.motion.acceleration).tolist(),
                       'effort': lim.effort.tolist(), 'floor': float(lim.floor),
                       'base_radius': float(lim.base_radius), 'frame': lim.frame,
                       'rms_speed': lim.rms_speed.tolist()},
            'figures': {key: _plain(value) for key, value in self.figures.items()},
            'design': {key: _plain(value) for key, value in self.design.items()}}

    def save(self, path: str | Path) -> Path:
        """Write the trajectory file, whole or not at all (irb_common.outputs: OutputError, one line)."""
        path = Path(path)
        header = (f'# Excitation trajectory of {self.robot} (irb-excite --design; format: docs/excitation.md)\n'
                  f'# cond {self.figures.get("cond_scaled", math.nan):.4g} (base regressor, unit-norm columns), '
                  f'{self.figures.get("cond", math.nan):.4g} unscaled\n')
        with whole_output(path, FILE) as temporary:
            temporary.write_text(header + yaml.safe_dump(self.as_dict(), sort_keys=False, default_flow_style=None,
                                                         width=115))
        return path


def _plain(value: Any) -> Any:
    """numpy scalars as the Python numbers YAML's safe dumper writes."""
    return value.item() if isinstance(value, np.generic) else value


def _value(data: dict, key: str, source: str, kind: type = float, shape: tuple[int, ...] | None = None) -> Any:
    if key not in data:
        raise TrajectoryError(f'{source}: missing key {key!r}')
    value = data[key]
    if kind is str:
        if not isinstance(value, str):
            raise TrajectoryError(f'{source}: {key} must be a string, got {value!r}')
        return value
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TrajectoryError(f'{source}: {key} must be numbers, got {value!r}') from None
    if shape is not None and array.shape != shape:
        raise TrajectoryError(f'{source}: {key} must have shape {shape}, got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise TrajectoryError(f'{source}: {key} must be finite')
    if kind is int:
        if array.shape != () or array != round(float(array)):
            raise TrajectoryError(f'{source}: {key} must be an integer, got {value!r}')
        return int(array)
    return float(array) if shape is None else array


def parse_trajectory(data: Any, source: str = 'trajectory') -> ExcitationTrajectory:
    """The trajectory of a mapping as `as_dict` writes it (TrajectoryError naming `source` and the key)."""
    if not isinstance(data, dict) or data.get('format') != FORMAT:
        raise TrajectoryError(f'{source}: not an excitation trajectory (format: {FORMAT} missing)')
    if data.get('version') != VERSION:
        raise TrajectoryError(f'{source}: version {data.get("version")!r} not supported (this reads {VERSION})')
    joints = data.get('joints')
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints) \
            or len(set(joints)) != len(joints):
        raise TrajectoryError(f'{source}: joints must be a list of distinct names')
    n = len(joints)
    harmonics = _value(data, 'harmonics', source, int)
    if harmonics < 1:
        raise TrajectoryError(f'{source}: harmonics must be >= 1, got {harmonics}')
    frequency, period = _value(data, 'frequency', source), _value(data, 'period', source)
    if not (frequency > 0 and math.isclose(period * frequency, 1.0, rel_tol=1e-9)):
        raise TrajectoryError(f'{source}: period {period!r} s must be 1 / frequency ({frequency!r} Hz), both > 0')
    periods = _value(data, 'periods', source, int)
    if periods < 1:
        raise TrajectoryError(f'{source}: periods must be >= 1, got {periods}')
    series = FourierSeries(2 * math.pi * frequency, _value(data, 'offsets', source, shape=(n,)),
                           _value(data, 'a', source, shape=(n, harmonics)),
                           _value(data, 'b', source, shape=(n, harmonics)))
    residual = np.abs(series.rest_residual()).max()
    if residual > REST_TOLERANCE:
        raise TrajectoryError(f'{source}: not at rest at t = 0 (q\' or q\'\' {residual:.3g}): a, b must satisfy '
                              'sum_l a_l = 0 and sum_l l b_l = 0 per joint')
    limits = data.get('limits')
    if not isinstance(limits, dict):
        raise TrajectoryError(f'{source}: missing mapping limits')
    where = f'{source}: limits'
    lower, upper = _value(limits, 'lower', where, shape=(n,)), _value(limits, 'upper', where, shape=(n,))
    if np.any(upper <= lower):
        raise TrajectoryError(f'{where}: upper must exceed lower for every joint')
    try:
        motion = MotionLimits((upper - lower) / 2, _value(limits, 'velocity', where, shape=(n,)),
                              _value(limits, 'acceleration', where, shape=(n,)))
    except ValueError as error:
        raise TrajectoryError(f'{where}: {error}') from None
    try:
        design_limits = DesignLimits((upper + lower) / 2, motion, _value(limits, 'effort', where, shape=(n,)),
                                     _value(limits, 'floor', where), _value(limits, 'base_radius', where),
                                     _value(limits, 'frame', where, str), _value(limits, 'rms_speed', where,
                                                                                 shape=(n,)))
    except ValueError as error:
        if isinstance(error, TrajectoryError):
            raise
        raise TrajectoryError(f'{where}: {error}') from None
    robot = _value(data, 'robot', source, str)
    return ExcitationTrajectory(robot, tuple(joints), series, design_limits, periods, dict(data.get('figures') or {}),
                                dict(data.get('design') or {}))


def validate(trajectory: ExcitationTrajectory, arm: ArmModel, rate: float = 1000.0, source: str = 'trajectory') -> None:
    """TrajectoryError unless `trajectory` fits `arm`: the same joints, its limits within the arm's own, and
    every limit kept at `rate` [Hz] over a period (check)."""
    if tuple(arm.joint_names) != trajectory.joints:
        raise TrajectoryError(f'{source}: joints {", ".join(trajectory.joints)} are not the arm\'s '
                              f'({", ".join(arm.joint_names)})')
    lim = trajectory.limits
    own = arm.limits
    for key, mine, theirs, wider in (('lower', lim.lower, own['lower'], lim.lower < own['lower']),
                                     ('upper', lim.upper, own['upper'], lim.upper > own['upper']),
                                     ('velocity', lim.motion.velocity, own['velocity'],
                                      lim.motion.velocity > own['velocity']),
                                     ('effort', lim.effort, own['effort'], lim.effort > own['effort'])):
        if np.any(wider):
            j = int(np.argmax(wider))
            raise TrajectoryError(f'{source}: limits.{key} of {arm.joint_names[j]} ({mine[j]:.6g}) is beyond the '
                                  f'arm\'s ({theirs[j]:.6g})')
    result = check(arm, trajectory.series, lim, rate)
    if not result.ok:
        raise TrajectoryError(f'{source}: outside its limits: {"; ".join(result.violations)}')


def load_trajectory(path: str | Path, arm: ArmModel | None = None, rate: float = 1000.0) -> ExcitationTrajectory:
    """The trajectory in `path`; with `arm`, also validated against it (validate)."""
    path = Path(path)
    data = read_yaml(path, TrajectoryError, 'trajectory file')
    trajectory = parse_trajectory(data, str(path))
    if arm is not None:
        validate(trajectory, arm, rate, str(path))
    return trajectory
