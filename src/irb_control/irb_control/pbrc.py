"""Spong's passivity-based robust controller for joint 6 (thesis eq. 4.3-4.6 with the robust term of eq. 2.80).

Eq. 4.3 is eq. 2.71, u = Y(q, q', a, v) theta_hat - K' r, written for eq. 3.11. Multiplying eq. 3.11 by
J = 1/ku gives J q'' + (k1/ku) sign(q') + (k2/ku) q' + (k3/ku) g sin q + (k4/ku) g cos q = u, which is linear in the
physical parameters theta = (1/ku, k1/ku, k2/ku, k3/ku, k4/ku) [kg m^2, N m, N m s, kg m, kg m] with regressor

    Y(q, q', a, v) = [a, sign(v), v, g sin q, g cos q],

so eq. 4.3 is u = Y theta_hat - K r / ku_hat: the thesis's K is an acceleration gain, K' = K/ku_hat in N m s/rad.
v = q_d' - lambda1 q~ (4.4), a = q_d'' - lambda2 q~' (4.5), r = q' - v = q~' + lambda1 q~ (4.6), q~ = q - q_d.
Eq. 2.67 has a = v' = q_d'' - lambda1 q~' (lambda2 = lambda1); eq. 4.5 allows lambda2 != lambda1 (thesis
defaults lambda1 = 2, lambda2 = 1), and we implement eq. 4.5; with lambda2 = lambda1 it is eq. 2.67 and the
passivity argument of §2.10 holds exactly.

Robust term (eq. 2.77, 2.80): theta_hat = theta_0 + delta_theta with delta_theta = -rho Y^T r / |Y^T r| when
|Y^T r| > epsilon, else -(rho/epsilon) Y^T r, where rho bounds |theta - theta_0| in the physical units above.
'eNFC' (thesis §4.2) is friction_compensation = False: k1 = k2 = 0 in theta_0.

Sampling: a torque computed from the state at t_k is held over [t_k, t_k + T). Evaluated at the midpoint of that
interval instead (q + q' T/2, the reference at t_k + T/2: `lookahead` = T/2), the hold's average lag of T/2 is
compensated; in simulation this lowers the steady tracking error at 0.1 rad/s from 3e-4 to 3e-6 rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from irb_model.control import clamp
from irb_model.params import Joint6Params


@dataclass(frozen=True)
class PbrcGains:
    """lambda1, lambda2 [1/s], K [1/s] (eq. 4.3-4.6), rho [physical units of theta], epsilon [N m rad/s]."""

    lambda1: float = 2.0
    lambda2: float = 1.0
    K: float = 2.0
    rho: float = 0.0
    epsilon: float = 0.01
    friction_compensation: bool = True

    def __post_init__(self) -> None:
        for name in ('lambda1', 'lambda2', 'K', 'epsilon'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be finite and > 0, got {value!r}')
        if not (math.isfinite(self.rho) and self.rho >= 0):
            raise ValueError(f'rho must be finite and >= 0, got {self.rho!r}')


def physical_parameters(theta: Joint6Params, friction_compensation: bool = True) -> tuple[float, ...]:
    """theta_0 = (1/ku, k1/ku, k2/ku, k3/ku, k4/ku): inertia, Coulomb, viscous, and the two gravity moments."""
    j = 1.0 / theta.ku
    friction = (theta.k1 * j, theta.k2 * j) if friction_compensation else (0.0, 0.0)
    return (j, *friction, theta.k3 * j, theta.k4 * j)


@dataclass(frozen=True)
class PbrcOutput:
    """The torque and the signals that explain it (for diagnostics and plots)."""

    torque: float
    unclamped: float
    position_error: float
    r: float
    robust_norm: float  # |delta_theta|


class PassivityBasedController:
    """u = Y(q, q', a, v) (theta_0 + delta_theta) - (K / ku_hat) r, clamped to +-effort_limit."""

    def __init__(self, theta: Joint6Params, gains: PbrcGains, effort_limit: float) -> None:
        theta.require_physical()
        if not (math.isfinite(effort_limit) and effort_limit > 0):
            raise ValueError(f'effort_limit must be finite and > 0, got {effort_limit!r}')
        self.theta, self.gains, self.effort_limit = theta, gains, effort_limit
        self.theta0 = physical_parameters(theta, gains.friction_compensation)
        self.k_torque = gains.K / theta.ku

    def torque(self, q: float, qd: float, q_d: float, qd_d: float, qdd_d: float,
               lookahead: float = 0.0) -> PbrcOutput:
        """u for the measured q, q' and the reference q_d, q_d', q_d'' sampled at t + lookahead [s]."""
        g = self.gains
        q = q + qd * lookahead
        q_err, qd_err = q - q_d, qd - qd_d
        v = qd_d - g.lambda1 * q_err  # eq. 4.4
        a = qdd_d - g.lambda2 * qd_err  # eq. 4.5
        r = qd - v  # eq. 4.6
        sign_v = 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)
        gravity = self.theta.g
        y = (a, sign_v, v, gravity * math.sin(q), gravity * math.cos(q))
        theta_hat = self.theta0
        robust_norm = 0.0
        if g.rho > 0:
            ytr = [yi * r for yi in y]
            norm = math.sqrt(sum(x * x for x in ytr))
            scale = g.rho / norm if norm > g.epsilon else g.rho / g.epsilon  # eq. 2.80
            delta = [-scale * x for x in ytr]
            robust_norm = math.sqrt(sum(x * x for x in delta))
            theta_hat = tuple(t + d for t, d in zip(self.theta0, delta, strict=True))
        u = sum(yi * ti for yi, ti in zip(y, theta_hat, strict=True)) - self.k_torque * r  # eq. 4.3 / 2.71
        if not math.isfinite(u):
            u = 0.0
        return PbrcOutput(clamp(u, self.effort_limit), u, q_err, r, robust_norm)
