"""Reference trajectories q_d(t) with their derivatives, shared by excitation, reference generation and control.

Every reference is called at one time, `ref(t) -> (q_d, q_d', q_d'')`, or sampled at many, `ref.sample(times)`
(numpy arrays); `TimeScaled` slows any of them down by a factor (irb_model.limits picks the factor).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from irb_model.errors import InputError

Samples = tuple[np.ndarray, np.ndarray, np.ndarray]


class Reference(Protocol):
    def __call__(self, t: float) -> tuple[float, float, float]:
        """(q_d [rad], q_d' [rad/s], q_d'' [rad/s^2]) at time t [s]."""
        ...

    def sample(self, times: np.ndarray) -> Samples:
        """The same at an array of times."""
        ...


@dataclass(frozen=True)
class SineReference:
    """q_d = offset + a sin(omega t): the thesis's reference (eq. 3.20, 4.1)."""

    amplitude: float
    omega: float
    offset: float = 0.0

    def __call__(self, t: float) -> tuple[float, float, float]:
        s, c = math.sin(self.omega * t), math.cos(self.omega * t)
        return (self.offset + self.amplitude * s, self.amplitude * self.omega * c,
                -self.amplitude * self.omega**2 * s)

    def sample(self, times: np.ndarray) -> Samples:
        angle = self.omega * np.asarray(times, dtype=float)
        s, c = np.sin(angle), np.cos(angle)
        return (self.offset + self.amplitude * s, self.amplitude * self.omega * c,
                -self.amplitude * self.omega**2 * s)


@dataclass(frozen=True)
class HoldReference:
    """A constant set-point."""

    position: float

    def __call__(self, t: float) -> tuple[float, float, float]:
        return (self.position, 0.0, 0.0)

    def sample(self, times: np.ndarray) -> Samples:
        times = np.asarray(times, dtype=float)
        return np.full_like(times, self.position), np.zeros_like(times), np.zeros_like(times)


@dataclass(frozen=True)
class PointToPoint:
    """Minimum-jerk moves through `waypoints` [rad] in a cycle (back to the first), `move_time` [s] per move and
    `dwell` [s] at each waypoint: q = q0 + (q1 - q0)(10 s^3 - 15 s^4 + 6 s^5), s = t/move_time (Flash and Hogan
    1985); velocity and acceleration are zero at every waypoint, peak velocity 1.875 |dq|/move_time.

    A waypoint is a number (one joint: floats out) or a tuple of n joint positions (all joints move together
    and arrive together: arrays of n out, samples (N, n))."""

    waypoints: tuple
    move_time: float
    dwell: float = 0.0

    def __post_init__(self) -> None:
        try:
            points = np.asarray(self.waypoints, dtype=float)
        except ValueError:  # waypoints of different lengths
            points = np.empty(0)
        if points.ndim not in (1, 2) or len(points) < 2 or not np.all(np.isfinite(points)):
            raise InputError('point-to-point needs at least two finite waypoints (numbers, or equal-length tuples)')
        if not (math.isfinite(self.move_time) and self.move_time > 0.0):
            raise InputError(f'move_time must be finite and > 0 s, got {self.move_time!r}')
        if not (math.isfinite(self.dwell) and self.dwell >= 0.0):
            raise InputError(f'dwell must be finite and >= 0 s, got {self.dwell!r}')

    def sample(self, times: np.ndarray) -> Samples:
        times = np.asarray(times, dtype=float)
        points = np.asarray(self.waypoints, dtype=float)
        segment_time = self.dwell + self.move_time
        count = len(points)
        cycle = np.mod(times, count * segment_time)
        index = np.minimum((cycle // segment_time).astype(int), count - 1)
        start = points[index]
        step = points[(index + 1) % count] - start
        s = np.clip((cycle - index * segment_time - self.dwell) / self.move_time, 0.0, 1.0)
        if points.ndim == 2:
            s = s[..., None]  # one profile for every joint of a waypoint
        shape = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
        rate = 30.0 * s * s * (1.0 - s) ** 2 / self.move_time
        curvature = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / self.move_time**2
        return start + step * shape, step * rate, step * curvature

    def __call__(self, t: float) -> tuple:
        q, qd, qdd = self.sample(np.array([t]))
        if q.ndim == 2:
            return q[0], qd[0], qdd[0]
        return float(q[0]), float(qd[0]), float(qdd[0])


@dataclass(frozen=True)
class TimeScaled:
    """`reference` slowed down by `factor` >= 1: q(t/c), q'(t/c)/c, q''(t/c)/c^2 (irb_model.limits)."""

    reference: Reference
    factor: float

    def __call__(self, t: float) -> tuple[float, float, float]:
        c = self.factor
        q, qd, qdd = self.reference(t / c)
        return q, qd / c, qdd / (c * c)

    def sample(self, times: np.ndarray) -> Samples:
        c = self.factor
        q, qd, qdd = self.reference.sample(np.asarray(times, dtype=float) / c)
        return q, qd / c, qdd / (c * c)


class SampledReference:
    """Joint positions on a time grid (times (N,), positions (N,) or (N, n)) interpolated by a C2 cubic spline
    with zero velocity at both ends (scipy's CubicSpline, 'clamped'); before the first and after the last time
    the end poses are held. What irb_model.cartesian's plans are, and any recorded path can be."""

    def __init__(self, times: np.ndarray, positions: np.ndarray) -> None:
        from scipy.interpolate import CubicSpline

        times, positions = np.asarray(times, dtype=float), np.asarray(positions, dtype=float)
        if times.ndim != 1 or len(times) < 2 or len(positions) != len(times):
            raise InputError('a sampled reference needs at least two times and one position row per time')
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions)) and np.all(np.diff(times) > 0)):
            raise InputError('a sampled reference needs finite positions at finite, increasing times')
        self.times, self.positions = times, positions
        self._spline = CubicSpline(times, positions, bc_type='clamped')
        self._rate, self._curvature = self._spline.derivative(1), self._spline.derivative(2)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def sample(self, times: np.ndarray) -> Samples:
        t = np.clip(np.asarray(times, dtype=float), self.times[0], self.times[-1])
        inside = ((np.asarray(times) >= self.times[0]) & (np.asarray(times) <= self.times[-1]))
        if self.positions.ndim == 2:
            inside = inside[..., None]
        return self._spline(t), np.where(inside, self._rate(t), 0.0), np.where(inside, self._curvature(t), 0.0)

    def __call__(self, t: float) -> tuple:
        q, qd, qdd = self.sample(np.array([t]))
        if q.ndim == 2:
            return q[0], qd[0], qdd[0]
        return float(q[0]), float(qd[0]), float(qdd[0])
