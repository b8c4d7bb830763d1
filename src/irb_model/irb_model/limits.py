"""The motion limiter: slow a reference down (uniform time scaling) until it respects the joint's velocity,
acceleration and effort limits and what the grasp can hold (irb_model.grasp).

Time scaling by c >= 1 keeps the path and stretches time: q_c(t) = q_d(t / c), so q_c' = q_d'/c and
q_c'' = q_d''/c^2 (a sine a sin(w t) becomes a sin((w/c) t)). With u = 1/c^2 in (0, 1]:

- velocity:      |q_d'| sqrt(u) <= v_max;   acceleration: |q_d''| u <= a_max;
- grasp (eq. of irb_model.grasp): |m g cos q + (m x_c q_d'^2 + m y_c q_d'') u| <= utilisation * static_force,
  one interval of u per sample, intersected;
- effort (eq. 3.11 solved for u): |(q_d'' u + k1 sign(q_d') + k2 q_d' sqrt(u) + k3 g sin q + k4 g cos q)/ku|
  <= utilisation * effort_limit, by bisection on u (the required torque grows with u for these paths).

For an arm (`model` an irb_model.arm.ArmModel; the reference's samples (N, n)) velocity, acceleration and effort
limits are per joint (numbers or arrays of n) and the torque is the arm's inverse dynamics (with the load data
`payload`, an irb_model.arm.LoadData) at q, q_d' sqrt(u), q_d'' u: the binding joint is named. The grasp then
holds the payload's whole force, |m (a_c u - g)| <= utilisation * static_force (irb_model.grasp.flange_load_force).

The limits are checked on samples of the reference (dense enough to resolve it); a path that no slowing down
makes feasible (the payload's weight alone above the grasp's allowance, gravity above the effort allowance)
is an error, not a silent clamp.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from irb_model.errors import InputError
from irb_model.grasp import GraspOptions, flange_load_force
from irb_model.params import STANDARD_GRAVITY, Joint6Params
from irb_model.payload import Payload, apply_payload
from irb_model.trajectories import Samples

Sampler = Callable[[np.ndarray], Samples]


@dataclass(frozen=True)
class MotionLimitSet:
    """What the commanded motion must respect. velocity [rad/s], acceleration [rad/s^2]: inf = no limit.

    effort_limit [N m] with `model` (theta of the joint, empty gripper) and `payload`: the torque eq. 3.11
    needs (an arm: its ArmModel and LoadData). grasp with `payload`: the force the grasp can hold. utilisation:
    the fraction of the effort and grasp capacities the planned motion may use (the rest is margin for tracking
    error and model error).
    """

    velocity: Any = math.inf
    acceleration: Any = math.inf
    effort_limit: Any = math.inf
    model: Any = None  # Joint6Params (eq. 3.11) or an ArmModel
    payload: Payload | Any = None  # Payload (joint 6) or irb_model.arm.LoadData (an arm)
    grasp: GraspOptions | None = None
    utilisation: float = 0.97

    def __post_init__(self) -> None:
        for name in ('velocity', 'acceleration', 'effort_limit'):
            value = np.asarray(getattr(self, name), dtype=float)
            if not np.all(value > 0.0):
                raise InputError(f'{name} limit must be > 0, got {getattr(self, name)!r}')
        if not 0.0 < self.utilisation <= 1.0:
            raise InputError(f'utilisation must be in (0, 1], got {self.utilisation!r}')
        if np.any(np.isfinite(self.effort_limit)) and self.model is None:
            raise InputError('an effort limit needs the joint model')

    @property
    def for_arm(self) -> bool:
        return self.model is not None and not isinstance(self.model, Joint6Params)


@dataclass(frozen=True)
class TimeScaling:
    """The result: factor c >= 1 (1 = unchanged) and the constraint that set it ('' when none had to)."""

    factor: float
    binding: str

    def omega(self, omega: float) -> float:
        """The angular frequency a sine gets under this scaling [rad/s]."""
        return omega / self.factor


def _grasp_interval(limits: MotionLimitSet, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, g: float
                    ) -> tuple[float, float, str]:
    """[u_low, u_high] with |A + B u| <= F at every sample, and what is held. Joint 6: the axial load, A = m g cos q,
    B = m (x_c q'^2 + y_c q''); an arm: the force on the payload, A = -m g_vec, B = m a_c (irb_model.grasp:
    a_c is linear in q'' and quadratic in q', so it scales with u)."""
    allowance = limits.utilisation * limits.grasp.static_force
    if limits.for_arm:
        payload = limits.payload
        what = f'{payload.mass:g} kg payload'
        b = flange_load_force(limits.model, payload, q, qd, qdd)
        a = np.broadcast_to(-payload.mass * np.asarray(limits.model.model.gravity.linear), b.shape)
        b = b - a
    else:
        payload = limits.payload
        what = payload.name
        a = (payload.mass * g * np.cos(q))[:, None]
        b = (payload.moment_x * qd * qd + payload.moment_y * qdd)[:, None]
    worst = float(np.max(np.linalg.norm(a, axis=1)))
    if worst > allowance:
        raise InputError(f'the grasp cannot hold the {what} even at rest: its weight needs {worst:.2f} N '
                         f'of the {allowance:.2f} N allowed ({limits.utilisation:g} x static_force '
                         f'{limits.grasp.static_force:g} N); grip harder or hold it elsewhere')
    # |A + B u|^2 <= F^2: bb u^2 + 2 ab u + aa - F^2 <= 0, an interval of u for every moving sample
    aa, ab, bb = (np.sum(x * y, axis=1) for x, y in ((a, a), (a, b), (b, b)))
    low, high = 0.0, math.inf
    moving = bb > 1e-24
    if np.any(moving):
        discriminant = ab[moving] ** 2 - bb[moving] * (aa[moving] - allowance**2)
        if np.any(discriminant < 0.0):
            raise InputError(f'no time scaling keeps the grasp load of the {what} within {allowance:.2f} N')
        root = np.sqrt(discriminant)
        low = max(low, float(np.max((-ab[moving] - root) / bb[moving])))
        high = min(high, float(np.min((-ab[moving] + root) / bb[moving])))
    if low > high:
        raise InputError(f'no time scaling keeps the grasp load of the {what} within {allowance:.2f} N')
    return low, high, what


def _torque_peak(model: Joint6Params, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, u: float) -> float:
    """max |tau| eq. 3.11 needs for the path at scaling u = 1/c^2 [N m]."""
    speed = qd * math.sqrt(u)
    acceleration = (qdd * u + model.k1 * np.sign(speed) + model.k2 * speed
                    + model.g * (model.k3 * np.sin(q) + model.k4 * np.cos(q)))
    return float(np.max(np.abs(acceleration))) / model.ku


def _arm_effort_ratio(arm: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, u: float,
                      limit: np.ndarray) -> tuple[float, int]:
    """(max over samples and joints of |tau_j| / limit_j, the joint) for the arm's inverse dynamics at scaling u."""
    speed, acceleration = qd * math.sqrt(u), qdd * u
    torque = np.array([arm.inverse_dynamics(*state) for state in zip(q, speed, acceleration, strict=True)])
    ratio = np.max(np.abs(torque), axis=0) / limit
    return float(np.max(ratio)), int(np.argmax(ratio))


def time_scaling(sample: Sampler, times: np.ndarray, limits: MotionLimitSet) -> TimeScaling:
    """The smallest slow-down c >= 1 under which the reference `sample`(times) meets every limit: one joint
    (samples (N,), eq. 3.11) or n (samples (N, n), the arm's inverse dynamics), the same checks per joint."""
    q, qd, qdd = sample(np.asarray(times, dtype=float))
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
        raise InputError('the reference has NaN/inf samples')
    arm = limits.model if limits.for_arm else None
    n = 1 if arm is None else q.shape[1]

    def of(joint: int) -> str:  # which joint binds, for an arm
        return '' if arm is None else f' of {arm.joint_names[joint]}'

    candidates: list[tuple[float, str]] = [(1.0, '')]  # (u, binding constraint)
    for kind, unit, values, bound, power in (('velocity', 'rad/s', qd, limits.velocity, 2),
                                             ('acceleration', 'rad/s^2', qdd, limits.acceleration, 1)):
        peaks = np.max(np.abs(np.reshape(values, (len(values), n))), axis=0)
        ratio = peaks / np.broadcast_to(np.asarray(bound, dtype=float), (n,))
        joint = int(np.argmax(ratio))
        if ratio[joint] > 1.0:
            limit = float(np.broadcast_to(np.asarray(bound, dtype=float), (n,))[joint])
            candidates.append((ratio[joint] ** -power, f'{kind} limit {limit:g} {unit}{of(joint)}'))
    model = limits.model
    if limits.grasp is not None and (getattr(limits.payload, 'parts', None) or (limits.for_arm and limits.payload)):
        g = model.g if isinstance(model, Joint6Params) else STANDARD_GRAVITY
        low, high, what = _grasp_interval(limits, q, qd, qdd, g)
        if high < 1.0:
            candidates.append((high, f'grasp ({limits.utilisation:g} x {limits.grasp.static_force:g} N holding '
                                     f'the {what})'))
        if low > 0.0:
            raise InputError('the grasp needs this path faster than it is, which the limiter does not do')
    effort = np.broadcast_to(np.asarray(limits.effort_limit, dtype=float), (n,))
    if np.any(np.isfinite(effort)):
        allowance = limits.utilisation * effort
        if arm is None:
            loaded = apply_payload(model, limits.payload) if limits.payload is not None else model

            def effort_ratio(u: float) -> tuple[float, int]:
                return _torque_peak(loaded, q, qd, qdd, u) / float(allowance[0]), 0
        else:
            loaded = arm.with_payload(limits.payload) if limits.payload is not None else arm

            def effort_ratio(u: float) -> tuple[float, int]:
                return _arm_effort_ratio(loaded, q, qd, qdd, u, allowance)
        at_rest, joint = effort_ratio(0.0)
        if at_rest > 1.0:
            where = '' if arm is None else f' at {arm.joint_names[joint]}'
            raise InputError(f'holding this path against gravity alone needs more than {allowance[joint]:.1f} N m'
                             f'{where} ({limits.utilisation:g} x effort_limit)')
        if effort_ratio(1.0)[0] > 1.0:
            low, high = 0.0, 1.0
            for _ in range(60):
                middle = 0.5 * (low + high)
                low, high = (middle, high) if effort_ratio(middle)[0] <= 1.0 else (low, middle)
            joint = effort_ratio(high)[1]
            candidates.append((low, f'effort limit{of(joint)} ({limits.utilisation:g} x {effort[joint]:g} N m)'))
    u, binding = min(candidates, key=lambda c: c[0])
    return TimeScaling(1.0 / math.sqrt(u), binding)
