"""Spong's passivity-based robust controller for n joints (thesis eq. 2.65-2.71, 2.80), joint 6 (eq. 4.3-4.6) its
one-joint case.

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

n joints (eq. 2.65-2.71): with q~ = q - q_d, v = q_d' - Lambda1 q~, a = q_d'' - Lambda2 q~', r = q' - v (per-joint
diagonal Lambda1, Lambda2),

    u = Y(q, q', a, v) theta_hat - K' r,   Y theta = M(q) a + C(q, q') v + g(q) + A a + f(v),

C the Christoffel Coriolis matrix (Pinocchio's; dM/dt - 2C skew-symmetric), A the rotor inertia through the
transmission and f the drives' friction at the speed v (`friction_compensation` False drops it). Y is built from
Pinocchio's joint-torque regressor W(q, q', q'') (rnea = W theta) by polarisation: C(q, x) y is symmetric in x, y,
so M a + C(q, q') v + g = W(q, 0, a) theta + [W(q, q' + v, 0) - W(q, q' - v, 0)] theta / 4, and the drive
columns of irb_model.regressor take a and v. theta is the arm's standard parameter vector; K' = K diag(M(0)),
the thesis's acceleration gain K turned into N m s/rad per joint as K/ku is for joint 6.

Sampling: a torque computed from the state at t_k is held over [t_k, t_k + T). Evaluated at the midpoint of that
interval instead (q + q' T/2, the reference at t_k + T/2: `lookahead` = T/2), the hold's average lag of T/2 is
compensated; in simulation this lowers the steady tracking error at 0.1 rad/s from 3e-4 to 3e-6 rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from irb_model.control import clamp
from irb_model.errors import InputError
from irb_model.params import Joint6Params

if TYPE_CHECKING:  # Pinocchio is imported by the arm's path only: the joint-6 node starts without it
    from irb_model.arm import ArmModel


PROJECTION_PERIOD = 0.01  # s: the adaptive estimate is projected onto the consistent set this often


def _positive(name: str, value: Any) -> None:
    values = np.atleast_1d(np.asarray(value, dtype=float))
    if not (np.all(np.isfinite(values)) and np.all(values > 0)):
        raise InputError(f'{name} must be finite and > 0, got {value!r}')


@dataclass(frozen=True)
class PbrcGains:
    """lambda1, lambda2 [1/s], K [1/s] (eq. 4.3-4.6; a number, or one per joint), rho [physical units of theta],
    epsilon [N m rad/s]; adaptation gamma [1/(N m rad)] of the Slotine-Li update (0: none, the module docstring)."""

    lambda1: Any = 2.0
    lambda2: Any = 1.0
    K: Any = 2.0
    rho: float = 0.0
    epsilon: float = 0.01
    friction_compensation: bool = True
    adaptation: float = 0.0

    def __post_init__(self) -> None:
        for name in ('lambda1', 'lambda2', 'K', 'epsilon'):
            _positive(name, getattr(self, name))
        for name in ('rho', 'adaptation'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f'{name} must be finite and >= 0, got {value!r}')


class PbrcModel(Protocol):
    """What the law needs of a model: n joints, theta_0, Y(q, q', a, v), the inertia that turns the acceleration gain
    K into a torque gain, and Y's linear algebra in the model's representation (floats for one joint, the
    suite's convention: irb_model.integrator; numpy arrays for n)."""

    n: int
    theta0: Any
    inertia: Any

    def regressor(self, q: Any, qd: Any, a: Any, v: Any) -> Any: ...
    def product(self, y: Any, theta: Any) -> Any: ...          # Y theta (n torques)
    def transposed(self, y: Any, r: Any) -> Any: ...           # Y^T r (p values)
    def shifted(self, theta: Any, direction: Any, step: float) -> Any: ...  # theta + step direction
    def norm(self, values: Any) -> float: ...
    def project(self, theta: np.ndarray) -> Any: ...           # the nearest physically consistent theta
    scale: np.ndarray                                            # typical size of each parameter (p,)


def physical_parameters(theta: Joint6Params, friction_compensation: bool = True) -> tuple[float, ...]:
    """theta_0 = (1/ku, k1/ku, k2/ku, k3/ku, k4/ku): inertia, Coulomb, viscous, and the two gravity moments."""
    j = 1.0 / theta.ku
    friction = (theta.k1 * j, theta.k2 * j) if friction_compensation else (0.0, 0.0)
    return (j, *friction, theta.k3 * j, theta.k4 * j)


class Joint6Model:
    """Eq. 3.11 for the law, in floats: Y = (a, sign(v), v, g sin q, g cos q) (module docstring), theta_0 physical."""

    n = 1

    def __init__(self, theta: Joint6Params, friction_compensation: bool = True) -> None:
        theta.require_physical()
        self.theta = theta
        self.theta0 = physical_parameters(theta, friction_compensation)
        self.inertia = 1.0 / theta.ku
        self.scale = np.maximum(np.abs(self.theta0), 1e-3 * max(abs(t) for t in self.theta0))

    def project(self, theta: np.ndarray) -> tuple[float, ...]:
        """Inertia at least 1 % of its start, friction at least 0; the gravity moments as they are."""
        inertia = max(float(theta[0]), 0.01 * self.theta0[0])
        return (inertia, max(float(theta[1]), 0.0), max(float(theta[2]), 0.0), float(theta[3]), float(theta[4]))

    def regressor(self, q: float, qd: float, a: float, v: float) -> tuple[float, ...]:
        g = self.theta.g
        sign_v = 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)
        return (a, sign_v, v, g * math.sin(q), g * math.cos(q))

    @staticmethod
    def product(y: tuple[float, ...], theta: tuple[float, ...]) -> float:
        return sum(yi * ti for yi, ti in zip(y, theta, strict=True))

    @staticmethod
    def transposed(y: tuple[float, ...], r: float) -> tuple[float, ...]:
        return tuple(yi * r for yi in y)

    @staticmethod
    def shifted(theta: tuple[float, ...], direction: tuple[float, ...], step: float) -> tuple[float, ...]:
        return tuple(t + step * d for t, d in zip(theta, direction, strict=True))

    @staticmethod
    def norm(values: tuple[float, ...]) -> float:
        return math.sqrt(sum(x * x for x in values))


class ArmPbrcModel:
    """A whole arm for the law: Y by polarisation (module docstring), theta_0 = the arm's standard parameters
    (the controller's model: nominal, identified or with load data), friction dropped when not compensated;
    the Stribeck excess is in Y where the model has one (a description's nominal drives; fits have none)."""

    def __init__(self, arm: ArmModel, friction_compensation: bool = True) -> None:
        import pinocchio

        from irb_model.regressor import StandardModel, projected

        self._torque_regressor, self._projected, self._rnea = (pinocchio.computeJointTorqueRegressor, projected,
                                                               pinocchio.rnea)
        self.arm = arm
        self.friction_compensation = friction_compensation
        drives = arm.drives
        self.standard = StandardModel(arm, stribeck=bool(np.any(drives.stribeck_static > drives.coulomb)))
        self.n = arm.n
        theta = self.standard.values()
        if not friction_compensation:
            block = theta[10 * self.n:].reshape(self.n, -1)
            for index, name in enumerate(self.standard.drive_parameters):
                if name != 'Ia':  # every friction term (and the offset) out
                    block[:, index] = 0.0
        self.theta0 = theta
        self.inertia = np.diag(arm.mass_matrix(np.zeros(arm.n))).copy()
        self._zero = np.zeros(arm.n)
        self.scale = np.maximum(np.abs(theta), 1e-3 * np.max(np.abs(theta)))
        self._mass_floor = 1e-3 * max(float(theta[10 * j]) for j in range(self.n))

    def project(self, theta: np.ndarray) -> np.ndarray:
        """Every link realisable, rotor inertia and friction >= 0 (irb_model.regressor.projected)."""
        return self._projected(self.standard, theta, self._mass_floor)

    def regressor(self, q: np.ndarray, qd: np.ndarray, a: np.ndarray, v: np.ndarray) -> np.ndarray:
        model, data, zero = self.arm.model, self.arm.data, self._zero
        # M a + g (rigid body), then + C(q, q') v by polarisation: 1/4 [W(q' + v) - W(q' - v)] at zero acceleration
        regressor = self._torque_regressor
        rigid = regressor(model, data, q, zero, a).copy()
        rigid += 0.25 * regressor(model, data, q, qd + v, zero)
        rigid -= 0.25 * regressor(model, data, q, qd - v, zero)
        return np.concatenate([rigid, self.standard.drive_columns(v, a)[0]], axis=1)  # + A a + f(v)

    def model_torque(self, q: np.ndarray, qd: np.ndarray, a: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Y(q, q', a, v) theta_0 without forming Y: the same polarisation on Pinocchio's rnea (three calls of a
        few microseconds instead of three 6 x 60 regressors), rnea(q, 0, a) = M a + g (with a diagonal armature),
        [rnea(q, q' + v, 0) - rnea(q, q' - v, 0)] / 4 = C(q, q') v, plus A a (coupled) and f(v)."""
        model, data, zero = self.arm.model, self.arm.data, self._zero
        tau = self._rnea(model, data, q, zero, a).copy()
        tau += 0.25 * self._rnea(model, data, q, qd + v, zero)
        tau -= 0.25 * self._rnea(model, data, q, qd - v, zero)
        if not self.arm.has_diagonal_armature:
            tau += self.arm.drives.armature @ a
        if self.friction_compensation:
            tau += self.arm.drives.friction(v)
        return tau

    @staticmethod
    def product(y: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return y @ theta

    @staticmethod
    def transposed(y: np.ndarray, r: np.ndarray) -> np.ndarray:
        return y.T @ r

    @staticmethod
    def shifted(theta: np.ndarray, direction: np.ndarray, step: float) -> np.ndarray:
        return theta + step * direction

    @staticmethod
    def norm(values: np.ndarray) -> float:
        return float(np.linalg.norm(values))


@dataclass(frozen=True)
class PbrcOutput:
    """The torque and the signals that explain it (for diagnostics and plots); floats for one joint."""

    torque: Any
    unclamped: Any
    position_error: Any
    r: Any
    robust_norm: float  # |delta_theta|


def _finite(*values: Any) -> bool:
    """All finite: a float each, or arrays (their sum is finite only if every element is, barring overflow of
    values near 1e308, which are refused too)."""
    if not isinstance(values[0], np.ndarray):
        return all(math.isfinite(x) for x in values)
    return math.isfinite(float(np.concatenate(values).sum()))


class PassivityBasedController:
    """u = Y(q, q', a, v) (theta_0 + delta_theta) - K' r, clamped to +-effort_limit, for any PbrcModel (a
    Joint6Params gives the thesis's joint-6 law). One joint works in floats, n joints in numpy arrays: the same
    statements serve both (as irb_model.integrator.rk4_step does)."""

    def __init__(self, model: PbrcModel | Joint6Params, gains: PbrcGains, effort_limit: Any) -> None:
        if isinstance(model, Joint6Params):
            model = Joint6Model(model, gains.friction_compensation)
        _positive('effort_limit', effort_limit)
        self.model, self.gains = model, gains
        self.n = model.n
        self.scalar = self.n == 1 and isinstance(model, Joint6Model)

        def per_joint(value: Any) -> Any:
            if self.scalar:
                return float(np.atleast_1d(np.asarray(value, dtype=float))[0])
            return np.broadcast_to(np.asarray(value, dtype=float), (self.n,)).copy()

        self.lambda1, self.lambda2, k, self.effort_limit = (per_joint(x) for x in (gains.lambda1, gains.lambda2,
                                                                                     gains.K, effort_limit))
        self.theta0 = model.theta0
        self.theta_hat = model.theta0  # the adaptive estimate (theta_0 while adaptation is 0)
        self._unprojected = 0.0  # s of adaptation since the last projection
        self.k_torque = k * model.inertia
        self.theta = getattr(model, 'theta', None)
        # Y theta_0 without forming Y (n joints): decided once here, not on every call of the 1 kHz loop
        self._direct = gains.rho == 0 and gains.adaptation == 0 and hasattr(model, 'model_torque')

    def with_model(self, model: PbrcModel) -> PassivityBasedController:
        """The same law and gains (K' unchanged) on another model of the same arm, e.g. the load data changed at a
        pick: the adaptive estimate keeps what it has learnt, theta_hat + (theta_0' - theta_0)."""
        other = PassivityBasedController(model, self.gains, self.effort_limit)
        other.k_torque = self.k_torque
        other.theta_hat = model.theta0 + (np.asarray(self.theta_hat) - np.asarray(self.theta0))
        return other

    def torque(self, q: Any, qd: Any, q_d: Any, qd_d: Any, qdd_d: Any, lookahead: float = 0.0,
               dt: float = 0.0) -> PbrcOutput:
        """u for the measured q, q' and the reference q_d, q_d', q_d'' sampled at t + lookahead [s]; floats for
        the one-joint model, arrays of n otherwise. With gains.adaptation > 0 and the control period dt [s], the
        estimate then moves by the Slotine-Li law, theta_hat' = -gamma diag(s^2) Y^T r (s: each parameter's typical
        size), projected onto the physically consistent parameters every PROJECTION_PERIOD (in between, what ten
        steps of the update move it may leave that set; the torque Y theta_hat is linear in theta_hat and needs
        no realisability, the projection keeps the estimate from drifting into impossible values)."""
        if not self.scalar:
            q, qd, q_d, qd_d, qdd_d = (np.asarray(x, dtype=float) for x in (q, qd, q_d, qd_d, qdd_d))
        if not _finite(q, qd, q_d, qd_d, qdd_d):  # a non-finite input never becomes a torque
            zero = 0.0 if self.scalar else np.zeros(self.n)
            unknown = math.nan if self.scalar else np.full(self.n, math.nan)
            return PbrcOutput(zero, zero, unknown, unknown, 0.0)
        g, model = self.gains, self.model
        q = q + qd * lookahead
        q_err, qd_err = q - q_d, qd - qd_d
        v = qd_d - self.lambda1 * q_err  # eq. 2.66 / 4.4
        a = qdd_d - self.lambda2 * qd_err  # eq. 2.67 / 4.5
        r = qd - v  # eq. 2.68 / 4.6
        if self._direct:
            u = np.asarray(model.model_torque(q, qd, a, v)) - self.k_torque * r
            if not math.isfinite(float(u.sum())):
                u = np.where(np.isfinite(u), u, 0.0)
            return PbrcOutput(np.minimum(np.maximum(u, -self.effort_limit), self.effort_limit), u, q_err, r, 0.0)
        y = model.regressor(q, qd, a, v)
        theta_hat = self.theta_hat
        robust_norm = 0.0
        if g.rho > 0:
            ytr = model.transposed(y, r)
            norm = model.norm(ytr)
            scale = g.rho / norm if norm > g.epsilon else g.rho / g.epsilon  # eq. 2.80
            robust_norm = scale * norm
            theta_hat = model.shifted(self.theta_hat, ytr, -scale)
        u = model.product(y, theta_hat) - self.k_torque * r  # eq. 2.71 / 4.3
        if g.adaptation > 0 and dt > 0:
            step = -g.adaptation * dt * model.scale**2 * np.asarray(model.transposed(y, r), dtype=float)
            self.theta_hat = np.asarray(self.theta_hat, dtype=float) + step
            self._unprojected += dt
            if self._unprojected >= PROJECTION_PERIOD:  # 0.2 ms a projection: every 10 ms, not every step
                self.theta_hat, self._unprojected = model.project(self.theta_hat), 0.0
        if self.scalar:
            u = u if math.isfinite(u) else 0.0
            return PbrcOutput(clamp(u, self.effort_limit), u, q_err, r, robust_norm)
        u = np.where(np.isfinite(u), u, 0.0)
        return PbrcOutput(np.clip(u, -self.effort_limit, self.effort_limit), u, q_err, r, robust_norm)
