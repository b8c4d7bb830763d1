"""Reference trajectories q_d(t) with their derivatives, shared by excitation and control."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class SineReference:
    """q_d = offset + a sin(omega t): the thesis's reference (eq. 3.20, 4.1)."""

    amplitude: float
    omega: float
    offset: float = 0.0

    def __call__(self, t: float) -> tuple[float, float, float]:
        """(q_d [rad], q_d' [rad/s], q_d'' [rad/s^2]) at time t [s]."""
        s, c = math.sin(self.omega * t), math.cos(self.omega * t)
        return (self.offset + self.amplitude * s, self.amplitude * self.omega * c,
                -self.amplitude * self.omega**2 * s)


@dataclass(frozen=True)
class HoldReference:
    """A constant set-point."""

    position: float

    def __call__(self, t: float) -> tuple[float, float, float]:
        return (self.position, 0.0, 0.0)
