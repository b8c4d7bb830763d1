"""Estimators of the whole arm's base parameters from y = W_b theta_b (irb_ident.arm.processing), ROS-free.

- `ols`: least squares on the column-scaled W_b (thesis eq. 3.18 for n joints).
- `wls`: weighted least squares, each joint's rows divided by that joint's residual standard deviation from an
  OLS pass (joints with large torques no longer drown the small ones; Gautier's IDIM-WLS).
- `consistent`: the standard parameters theta(phi) of a physically realisable arm, every link's pseudo-inertia
  positive definite by construction (log-Cholesky, Rucker and Wensing 2022: Pinocchio's LogCholeskyParameters),
  rotor inertia, viscous and Coulomb friction positive (exp), solved by scipy.optimize.least_squares on the WLS
  criterion; a weak prior (the model's own values) settles the standard parameters the data cannot see.
Each gives the base estimate, its covariance sigma_j^2 (W^T W)^-1 (widened by the residual's colour:
irb_ident.signals.variance_inflation, as for joint 6), standard deviations and relative standard deviations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.optimize

from irb_ident.arm.processing import Regression
from irb_ident.signals import variance_inflation
from irb_model.errors import InputError
from irb_model.regressor import BaseParameters, StandardModel, realisability, realisable_block

ESTIMATORS = ('ols', 'wls', 'consistent', 'iv')  # iv: irb_ident.arm.iv (needs the experiment's loop)
POORLY_IDENTIFIED = 0.2  # relative standard deviation above which a base parameter is reported poorly identified
PRIOR_WEIGHT = 1e-3  # the prior's pull, relative to the data, on a standard parameter's deviation from its prior
INFLATION_LAGS = 10
FTOL = 1e-6  # consistent fit: stop when an iteration improves the cost by less than this share


@dataclass(frozen=True)
class Estimate:
    """theta_b with its covariance; `standard` is the realisable standard set behind it (consistent only)."""

    estimator: str
    theta: np.ndarray
    covariance: np.ndarray
    joint_sigma: np.ndarray          # residual standard deviation per joint [N m] (the WLS weights)
    standard: np.ndarray | None = None
    iterations: int = 0

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))

    @property
    def relative_std(self) -> np.ndarray:
        with np.errstate(divide='ignore', invalid='ignore'):
            return np.where(self.theta != 0.0, self.std / np.abs(self.theta), math.inf)


def _scaled(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norms = np.linalg.norm(w, axis=0)
    scale = np.where(norms > 0.0, norms, 1.0)
    return w / scale, scale


def condition(w: np.ndarray, scaled: bool = True) -> float:
    """cond(W_b), of the unit-norm columns when `scaled` (independent of the parameters' units)."""
    matrix = _scaled(w)[0] if scaled else w
    values = np.linalg.svd(matrix, compute_uv=False)
    return float(values[0] / values[-1]) if values[-1] > 0 else math.inf


def _joint_sigma(regression: Regression, residual: np.ndarray) -> np.ndarray:
    n = int(regression.joint.max()) + 1
    sigma = np.array([np.sqrt(np.mean(residual[regression.joint == j] ** 2)) if np.any(regression.joint == j)
                      else 1.0 for j in range(n)])
    return np.where(sigma > 0.0, sigma, 1.0)


def _weighted(regression: Regression, sigma: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    if sigma is None:
        return regression.w, regression.y
    weights = 1.0 / sigma[regression.joint]
    return regression.w * weights[:, None], regression.y * weights


def _least_squares(w: np.ndarray, y: np.ndarray) -> np.ndarray:
    scaled, scale = _scaled(w)
    return np.linalg.lstsq(scaled, y, rcond=None)[0] / scale


def _covariance(regression: Regression, theta: np.ndarray, sigma: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(covariance of theta, per-joint residual sigma): sigma^2 (W^T W)^-1 with the weights used, times the
    variance inflation of the coloured residual."""
    residual = regression.y - regression.w @ theta
    joint_sigma = _joint_sigma(regression, residual)
    w, y = _weighted(regression, sigma)
    weighted_residual = y - w @ theta
    dof = max(len(y) - len(theta), 1)
    variance = float(weighted_residual @ weighted_residual) / dof
    inflation = variance_inflation(weighted_residual, INFLATION_LAGS * (int(regression.joint.max()) + 1))
    scaled, scale = _scaled(w)
    inverse = np.linalg.pinv(scaled.T @ scaled)
    return variance * inflation * inverse / np.outer(scale, scale), joint_sigma


def ols(regression: Regression) -> Estimate:
    theta = _least_squares(regression.w, regression.y)
    covariance, joint_sigma = _covariance(regression, theta, None)
    return Estimate('ols', theta, covariance, joint_sigma)


def wls(regression: Regression) -> Estimate:
    first = ols(regression)
    w, y = _weighted(regression, first.joint_sigma)
    theta = _least_squares(w, y)
    covariance, joint_sigma = _covariance(regression, theta, first.joint_sigma)
    return Estimate('wls', theta, covariance, joint_sigma)


# -- physically consistent ---------------------------------------------------------------------------------------
def _log_cholesky(block: np.ndarray) -> np.ndarray:
    """The log-Cholesky parameters (alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3) of a positive definite
    pseudo-inertia (Pinocchio's order; its LogCholeskyParameters is the inverse map)."""
    inertia = pin.Inertia.FromDynamicParameters(np.asarray(block, dtype=float))
    matrix = inertia.toPseudoInertia().toMatrix()
    exchange = np.eye(4)[::-1]
    upper = exchange @ np.linalg.cholesky(exchange @ matrix @ exchange) @ exchange  # J = U U^T
    alpha = math.log(upper[3, 3])
    u = upper / upper[3, 3]
    return np.array([alpha, math.log(u[0, 0]), math.log(u[1, 1]), math.log(u[2, 2]), u[0, 1], u[1, 2], u[0, 2],
                     u[0, 3], u[1, 3], u[2, 3]])


class _Consistent:
    """theta(phi) and its Jacobian for the standard layout of `standard`."""

    def __init__(self, standard: StandardModel) -> None:
        self.standard = standard
        self.n = standard.n
        self.k = len(standard.drive_parameters)
        self.positive = np.array([name in ('Ia', 'fv', 'fc', 'fs') for name in standard.drive_parameters])

    def phi_of(self, theta: np.ndarray, mass_floor: float) -> np.ndarray:
        links = [_log_cholesky(realisable_block(self.standard.link_block(theta, j), mass_floor))
                 for j in range(self.n)]
        end = 10 * self.n + self.n * self.k
        drives = np.asarray(theta[10 * self.n:end], dtype=float).reshape(self.n, self.k).copy()
        floor = 1e-6 * max(1.0, float(np.max(np.abs(drives)))) if drives.size else 1e-6
        drives[:, self.positive] = np.log(np.maximum(drives[:, self.positive], floor))
        # coupling paths of StandardModel(coupling='free') stay free (a path's share may take either sign)
        return np.concatenate(links + [drives.ravel(), np.asarray(theta[end:], dtype=float)])

    def theta_and_jacobian(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = len(phi)
        theta, jacobian = np.empty(p), np.zeros((p, p))
        for j in range(self.n):
            block = slice(10 * j, 10 * j + 10)
            parameters = pin.LogCholeskyParameters(phi[block])
            theta[block] = parameters.toDynamicParameters()
            jacobian[block, block] = parameters.calculateJacobian()
        start, end = 10 * self.n, 10 * self.n + self.n * self.k
        drives = phi[start:end].reshape(self.n, self.k)
        values = drives.copy()
        values[:, self.positive] = np.exp(drives[:, self.positive])
        derivative = np.ones_like(drives)
        derivative[:, self.positive] = values[:, self.positive]
        theta[start:end] = values.ravel()
        theta[end:] = phi[end:]
        jacobian[start:, start:] = np.diag(np.concatenate([derivative.ravel(), np.ones(p - end)]))
        return theta, jacobian


def base_map(base: BaseParameters) -> np.ndarray:
    """K with theta_b = K theta."""
    k = np.zeros((base.count, base.standard.p))
    k[np.arange(base.count), base.independent] = 1.0
    k[:, base.dependent] = base.beta
    return k


def consistent(regression: Regression, prior: np.ndarray | None = None, max_evaluations: int = 300) -> Estimate:
    """The realisable standard parameters closest to the data (WLS criterion), from `prior` (default the
    model's own standard values) as the starting point and weak prior. `max_evaluations` 300: from the WLS start
    the predictions settle within 100 (TX40: the held-out table the same to 0.1 % at 100, 300 and 2000); what
    follows moves the standard parameters along directions the data cannot see."""
    base = regression.base
    standard = base.standard
    first = wls(regression)
    w, y = _weighted(regression, first.joint_sigma)
    q_factor, r_factor = np.linalg.qr(w)
    target = q_factor.T @ y
    k_map = base_map(base)
    data_matrix = r_factor @ k_map
    prior = standard.values() if prior is None else np.asarray(prior, dtype=float)
    masses = [prior[10 * j] for j in range(standard.n)]
    floor = 1e-3 * max(max(masses), 1e-3)
    model = _Consistent(standard)
    # start from the WLS estimate realised with the prior's dependent parameters, made realisable
    phi0 = model.phi_of(standard_realisation(base, first.theta, prior), floor)
    prior_theta = model.theta_and_jacobian(model.phi_of(prior, floor))[0]
    # the prior acts on the dependent standard parameters only (the data fixes the base combinations given
    # them): a deviation of 100 % of one (or of 1 % of the largest prior where it is ~0) costs PRIOR_WEIGHT of
    # one weighted residual unit per row of data
    dependent = base.dependent
    size = np.maximum(np.abs(prior_theta[dependent]), 1e-2 * np.max(np.abs(prior_theta)))
    prior_weight = PRIOR_WEIGHT * math.sqrt(len(y)) / size

    def residual(phi: np.ndarray) -> np.ndarray:
        theta = model.theta_and_jacobian(phi)[0]
        return np.concatenate([data_matrix @ theta - target,
                               prior_weight * (theta[dependent] - prior_theta[dependent])])

    def jacobian(phi: np.ndarray) -> np.ndarray:
        jac = model.theta_and_jacobian(phi)[1]
        return np.vstack([data_matrix @ jac, prior_weight[:, None] * jac[dependent]])

    # exp-parametrised drive values stay within 1e-9 .. 1e6 (no overflow); log-Cholesky parameters are free
    lower, upper = np.full(len(phi0), -np.inf), np.full(len(phi0), np.inf)
    positive = np.concatenate([np.zeros(10 * standard.n, bool), np.tile(model.positive, standard.n),
                               np.zeros(standard.p - 10 * standard.n - standard.n * model.k, bool)])
    lower[positive], upper[positive] = math.log(1e-9), math.log(1e6)
    logs = np.zeros(len(phi0), bool)  # alpha, d1, d2, d3 of every link: exponents too
    for j in range(standard.n):
        logs[10 * j:10 * j + 4] = True
    lower[logs], upper[logs] = -30.0, 30.0
    phi0 = np.clip(phi0, lower + 1e-9, upper - 1e-9)
    solution = scipy.optimize.least_squares(residual, phi0, jac=jacobian, method='trf', x_scale='jac',
                                            bounds=(lower, upper), max_nfev=max_evaluations, ftol=FTOL)
    theta_standard = model.theta_and_jacobian(solution.x)[0]
    theta_base = k_map @ theta_standard
    covariance, joint_sigma = _covariance(regression, theta_base, first.joint_sigma)
    return Estimate('consistent', theta_base, covariance, joint_sigma, standard=theta_standard,
                    iterations=int(solution.nfev))


def estimate(regression: Regression, estimator: str, prior: np.ndarray | None = None) -> Estimate:
    if estimator == 'ols':
        return ols(regression)
    if estimator == 'wls':
        return wls(regression)
    if estimator == 'consistent':
        return consistent(regression, prior)
    raise InputError(f'unknown estimator {estimator!r}; known here: ols, wls, consistent (iv: irb_ident.arm.iv)')


def standard_realisation(base: BaseParameters, theta_base: np.ndarray, prior: np.ndarray) -> np.ndarray:
    """A standard parameter vector with base values theta_b: the dependent parameters at their prior values
    (the realisation an OLS estimate suggests; check it with irb_model.regressor.realisability)."""
    theta = np.array(prior, dtype=float)
    theta[base.independent] = theta_base - base.beta @ theta[base.dependent]
    return theta


def realisation_problems(base: BaseParameters, estimate_: Estimate, prior: np.ndarray) -> list[str]:
    """What is physically impossible in the estimate (its standard set, or the prior-based realisation)."""
    theta = estimate_.standard if estimate_.standard is not None else standard_realisation(
        base, estimate_.theta, prior)
    return realisability(base.standard, theta)
