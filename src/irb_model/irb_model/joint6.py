"""Joint 6 of the IRB 140: the identification model of thesis eq. 3.11 and the richer effects of the "true plant".

With no effect switched on, `Joint6Plant` is exactly eq. 3.11. Each effect is off by default and documented:
Stribeck friction (thesis §4.3: the Coulomb + viscous model was too simple) and the non-repeatable cable-tube
disturbance of thesis §3.3. Measurement noise, quantization and torque noise live in `irb_model.simulator`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from irb_model.errors import InputError
from irb_model.params import Joint6Params


def sign(x: float) -> float:
    """sign() of eq. 3.2, with sign(0) = 0."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@dataclass(frozen=True)
class StribeckFriction:
    """Friction acceleration sign(q')(k1 + (ks - k1) exp(-(q'/vs)^2)) + k2 q' (Stribeck curve).

    `static_level` ks [rad/s^2] is the breakaway level in the units of k1 (torque x ku) and must be >= k1;
    `stribeck_velocity` vs [rad/s] sets how fast friction falls from ks to the Coulomb level k1. There is no
    true stiction (sign(0) = 0): at rest under a small torque the velocity chatters at about ks dt.
    """

    static_level: float
    stribeck_velocity: float = 0.05

    def __post_init__(self) -> None:
        if not (math.isfinite(self.static_level) and self.static_level >= 0.0):
            raise InputError(f'Stribeck static level must be finite and >= 0, got {self.static_level!r}')
        if not (math.isfinite(self.stribeck_velocity) and self.stribeck_velocity > 0.0):
            raise InputError(f'Stribeck velocity must be finite and > 0, got {self.stribeck_velocity!r}')


@dataclass(frozen=True)
class CableTubeOptions:
    """The cable tube of thesis §3.3: a torque [N m] that depends on position and motion, different every run.

    tau_c = s (A_pos sin(q + phi) - A_drag tanh(q'/v0)) + A_rand w(t) tanh(|q'|/v0), where per run the tube's
    placement phi ~ U(0, 2 pi) and its stiffness factor s ~ max(0, 1 + 0.2 N(0, 1)) are drawn, and w(t) is a
    unit-variance Ornstein-Uhlenbeck process with correlation time `correlation_time` (the tube sliding
    alongside the arm). It is zero-mean over a run only by accident: it biases least squares, as on the robot.
    """

    amplitude_position: float = 1.0
    amplitude_drag: float = 0.5
    amplitude_random: float = 0.5
    drag_velocity: float = 0.1
    correlation_time: float = 0.5

    def __post_init__(self) -> None:
        for name in ('amplitude_position', 'amplitude_drag', 'amplitude_random'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f'cable-tube {name} must be finite and >= 0 N m, got {value!r}')
        for name in ('drag_velocity', 'correlation_time'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f'cable-tube {name} must be finite and > 0, got {value!r}')


class CableTubeDisturbance:
    """One run's realisation of `CableTubeOptions`, drawn from `rng`."""

    def __init__(self, options: CableTubeOptions, rng: np.random.Generator) -> None:
        self.options = options
        self.phase = float(rng.uniform(0.0, 2.0 * math.pi))
        self.stiffness = max(0.0, 1.0 + 0.2 * float(rng.standard_normal()))
        self._rng = rng
        self._walk = float(rng.standard_normal())
        self._noise: list[float] = []

    def advance(self, dt: float) -> None:
        """Exact OU update over dt: w <- w e^(-dt/T) + sqrt(1 - e^(-2 dt/T)) n."""
        if not self._noise:
            self._noise = self._rng.standard_normal(4096).tolist()
        decay = math.exp(-dt / self.options.correlation_time)
        self._walk = self._walk * decay + math.sqrt(1.0 - decay * decay) * self._noise.pop()

    def torque(self, q: float, qd: float) -> float:
        o = self.options
        motion = math.tanh(abs(qd) / o.drag_velocity)
        return (self.stiffness * (o.amplitude_position * math.sin(q + self.phase)
                                  - o.amplitude_drag * math.tanh(qd / o.drag_velocity))
                + o.amplitude_random * self._walk * motion)


class Joint6Plant:
    """q6'' of eq. 3.11, optionally with Stribeck friction and the cable-tube torque (the "true plant").

    Implements `irb_model.integrator.Plant` with float states (one joint).
    """

    joint_names: tuple[str, ...] = ('joint_6',)

    def __init__(self, params: Joint6Params, stribeck: StribeckFriction | None = None,
                 cable: CableTubeDisturbance | None = None) -> None:
        if stribeck is not None and stribeck.static_level < params.k1:
            raise InputError(f'Stribeck static level {stribeck.static_level:g} must be >= k1 = {params.k1:g}')
        self.params = params
        self.stribeck = stribeck
        self.cable = cable
        self._k1, self._k2, self._ku = params.k1, params.k2, params.ku
        self._k3g, self._k4g = params.k3 * params.g, params.k4 * params.g

    def friction(self, qd: float) -> float:
        """Friction acceleration: k1 sign(q') + k2 q' (eq. 3.2 / 3.11), with the Stribeck rise when enabled."""
        level = self._k1
        if self.stribeck is not None:
            ratio = qd / self.stribeck.stribeck_velocity
            level += (self.stribeck.static_level - self._k1) * math.exp(-ratio * ratio)
        return level * sign(qd) + self._k2 * qd

    def gravity(self, q: float) -> float:
        """Gravity acceleration k3 g sin q + k4 g cos q (eq. 3.3 divided by J)."""
        return self._k3g * math.sin(q) + self._k4g * math.cos(q)

    def gravity_torque(self, q: float) -> float:
        """The torque that holds the joint against gravity, (k3 g sin q + k4 g cos q) / ku [N m]."""
        return self.gravity(q) / self.params.ku

    def acceleration(self, q: float, qd: float, tau: float) -> float:
        """Eq. 3.11 (+ enabled effects); tau is the joint torque [N m]."""
        if self.cable is not None:
            tau = tau + self.cable.torque(q, qd)
        return -self.friction(qd) - self.gravity(q) + self._ku * tau

    def advance(self, dt: float, q: float = 0.0, qd: float = 0.0, tau: float = 0.0) -> None:
        """The cable tube's random process; the state does not matter here."""
        if self.cable is not None:
            self.cable.advance(dt)
