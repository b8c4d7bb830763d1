"""Whole-arm excitation design (ROS-free): a periodic Fourier series per joint, optimised for the base regressor.

The trajectory is irb_ident.excitation.FourierSeries (Swevers et al. 1997): per joint an offset q0_j and H
harmonics of wf with coefficients a_jl, b_jl. It starts and ends at rest through its coefficients, q'(0) =
sum_l a_jl = 0 and q''(0) = wf sum_l l b_jl = 0, eliminated exactly (a_jH and b_jH follow from the others), not
through a window: a pure Fourier series stays periodic, so K periods run back to back with continuous q, q',
q'', every period starts and ends at rest, and periods can be averaged (a smooth window would hold for the whole
run only, and spread each harmonic over neighbouring frequencies).

Objective: log cond of the base regressor W_b (irb_model.regressor, Stribeck off) over one period with its
columns scaled to unit norm (the equilibration that minimises cond within a factor sqrt(p) of the best diagonal
scaling, van der Sluis 1969; without it cond mostly measures the units). Its gradient is analytic in W (d sigma =
u^T dW_s v, the column norms moving with W) and W's derivatives in q, q', q'' come from the regressor itself:
exact differences in q' (W is quadratic in q') and q'' (linear), central differences in q (h = 1e-6); the
Coulomb columns sign(q') have zero derivative almost everywhere.

Constraints (DesignLimits) on the grid of the optimisation: working range less a margin, speeds, accelerations
(both sides, linear in the coefficients), |tau| of the nominal model within a fraction of the effort limits, the
flange above a floor plane and outside a cylinder about the base z axis, each joint's RMS speed above a floor.
Each window of WINDOW grid points is one smooth constraint (the Kreisselmeier-Steinhauser soft minimum of its
margins), which keeps SLSQP's linearisation good at a quarter of the constraints. SLSQP (scipy) from a few
seeded random starts; each result is checked at the control rate (check) against the limits themselves, and
scaled down about its offsets (bisection) in the rare case the fine grid finds a peak the coarse grid missed.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import scipy.linalg
import scipy.optimize

from irb_ident.excitation import FourierSeries, MotionLimits
from irb_model.arm import ArmModel
from irb_model.errors import InputError
from irb_model.regressor import BaseParameters, StandardModel

Progress = Callable[[str], None]
# SLSQP starts from the identity as its Hessian: its first steps are the objective's gradient, whose size (a few
# per rad/s of a coefficient) would leap far outside the limits; scaled, the first steps stay near the start.
OBJECTIVE_SCALE = 0.01
SLACK = 0.01  # margin an iterate may lack on the coarse grid and still be kept as a candidate (the fine check decides)


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """OpenBLAS (numpy's and scipy's copies) on one thread inside the block, as threadpoolctl would do it.

    The design factorises 600 x 58 matrices thousands of times: there OpenBLAS's threading can cost many times
    the work on a busy machine (docs/benchmarks.md), and one thread also makes the result independent of the
    machine's core count."""
    restore = []
    maps = Path('/proc/self/maps')
    paths = sorted({line.split()[-1] for line in maps.read_text().splitlines()
                    if 'openblas' in line and line.split()[-1].startswith('/')}) if maps.exists() else []
    for path in paths:
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for suffix in ('64_', ''):
            setter = getattr(library, f'scipy_openblas_set_num_threads{suffix}', None)
            getter = getattr(library, f'scipy_openblas_get_num_threads{suffix}', None)
            if setter is not None and getter is not None:
                restore.append((setter, int(getter())))
                setter(1)
                break
    try:
        yield
    finally:
        for setter, threads in restore:
            setter(threads)


def stderr_progress(line: str) -> None:
    """A progress line that rewrites itself on stderr."""
    print(f'\r{line}', end='', file=sys.stderr, flush=True)


@dataclass(frozen=True)
class DesignLimits:
    """What a design must respect: |q - centre| <= motion.position (the working range less a margin), |q'| <=
    motion.velocity, |q''| <= motion.acceleration, |tau| <= effort (nominal inverse dynamics), the origin of
    `frame` at z >= floor [m] and at least base_radius [m] from the base z axis (both in base_link), and each
    joint's RMS speed over a period >= rms_speed [rad/s] (default 0: no floor).

    The RMS floor is there because the condition number is blind to the level of excitation (scaling a column
    leaves the scaled cond alone): without it an optimum may leave a joint creeping (measured: joint 1 of the
    IRB 140 at 3 % of its speed limit), which costs signal-to-noise ratio and, on a real arm, rows: the
    samples where a drive is slower than a threshold (sign(q') is noise there, Stribeck acts) are dropped."""

    centre: np.ndarray
    motion: MotionLimits
    effort: np.ndarray
    floor: float
    base_radius: float
    frame: str = 'flange'
    rms_speed: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.centre)
        rms = np.zeros(n) if self.rms_speed is None else np.broadcast_to(np.asarray(self.rms_speed, float), (n,))
        if np.any(rms < 0) or np.any(rms >= self.motion.velocity):
            raise InputError(f'rms_speed must be >= 0 and below the velocity limits, got {rms}')
        object.__setattr__(self, 'rms_speed', np.array(rms))

    @classmethod
    def of_arm(cls, arm: ArmModel, position_margin: float = 0.1, velocity_fraction: float = 0.8,
               acceleration_fraction: float = 0.5, effort_fraction: float = 0.8, floor: float = 0.1,
               base_radius: float = 0.3, frame: str = 'flange', rms_fraction: float = 0.2,
               acceleration: np.ndarray | None = None) -> DesignLimits:
        """Limits from the arm's description: the working range less `position_margin` [rad] at each end (+-pi
        where unlimited), velocity_fraction of the speed limits, effort_fraction of the effort limits and, unless
        `acceleration` [rad/s^2] is given, acceleration_fraction of effort_i / M_ii(0) (the acceleration joint i's
        effort limit gives it alone at the zero pose; the description has no acceleration limits); an RMS speed
        of at least rms_fraction of the (reduced) speed limit."""
        lower = np.where(np.isfinite(arm.limits['lower']), arm.limits['lower'], -math.pi) + position_margin
        upper = np.where(np.isfinite(arm.limits['upper']), arm.limits['upper'], math.pi) - position_margin
        if np.any(upper <= lower):
            raise InputError(f'position_margin {position_margin} rad leaves no working range')
        effort = np.asarray(arm.limits['effort'], dtype=float)
        if acceleration is None:
            acceleration = acceleration_fraction * effort / np.diag(arm.mass_matrix(np.zeros(arm.n)))
        motion = MotionLimits((upper - lower) / 2, velocity_fraction * np.asarray(arm.limits['velocity'], float),
                              np.broadcast_to(np.asarray(acceleration, dtype=float), (arm.n,)))
        return cls((upper + lower) / 2, motion, effort_fraction * effort, floor, base_radius, frame,
                   rms_fraction * motion.velocity)

    @property
    def lower(self) -> np.ndarray:
        return self.centre - self.motion.position

    @property
    def upper(self) -> np.ndarray:
        return self.centre + self.motion.position

    def tightened(self, factor: float, distance: float) -> DesignLimits:
        """Every joint limit times `factor` (the range about its centre), the RMS floor divided by it, floor and
        base radius `distance` [m] further."""
        m = self.motion
        return DesignLimits(self.centre, MotionLimits(m.position * factor, m.velocity * factor,
                                                      m.acceleration * factor),
                            self.effort * factor, self.floor + distance, self.base_radius + distance, self.frame,
                            self.rms_speed / factor)

    def without_rms(self) -> DesignLimits:
        return replace(self, rms_speed=None)


KINDS = ('position', 'velocity', 'acceleration', 'torque', 'floor', 'base', 'rms_speed')


@dataclass(frozen=True)
class Check:
    """The worst margin of each kind of constraint on a grid (a fraction of the limit for the joint kinds, metres
    for floor and base, RMS speed above its floor as a fraction of the speed limit; >= 0 when satisfied) and the
    worst violation of each kind in words."""

    margins: dict[str, float]
    violations: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.violations


def _margins(limits: DesignLimits, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, tau: np.ndarray,
             xyz: np.ndarray) -> dict[str, np.ndarray]:
    """Per sample (and joint) margins, the form the checks and the optimiser share."""
    m = limits.motion
    radius = np.hypot(xyz[:, 0], xyz[:, 1])
    return {'position': 1.0 - np.abs(q - limits.centre) / m.position, 'velocity': 1.0 - np.abs(qd) / m.velocity,
            'acceleration': 1.0 - np.abs(qdd) / m.acceleration, 'torque': 1.0 - np.abs(tau) / limits.effort,
            'floor': xyz[:, 2] - limits.floor, 'base': radius - limits.base_radius,
            'rms_speed': (np.sqrt(np.mean(qd**2, axis=0)) - limits.rms_speed) / m.velocity}


def check(arm: ArmModel, series: FourierSeries, limits: DesignLimits, rate: float = 1000.0) -> Check:
    """Every constraint at `rate` [Hz] over one period; torque from arm.inverse_dynamics (friction with Stribeck)."""
    t = np.arange(0.0, series.period, 1.0 / rate)
    q, qd, qdd = series.sample(t)
    tau = np.array([arm.inverse_dynamics(*state) for state in zip(q, qd, qdd, strict=True)])
    xyz = np.array([arm.forward_kinematics(state, limits.frame)[:3, 3] for state in q])
    margins = _margins(limits, q, qd, qdd, tau, xyz)
    m = limits.motion
    joint_kinds = {'position': (q, 'rad', None), 'velocity': (qd, 'rad/s', m.velocity),
                   'acceleration': (qdd, 'rad/s^2', m.acceleration), 'torque': (tau, 'N m', limits.effort)}
    violations = []
    for kind, (values, unit, bound) in joint_kinds.items():
        if margins[kind].min() < 0.0:
            k, j = np.unravel_index(np.argmin(margins[kind]), margins[kind].shape)
            allowed = f'[{limits.lower[j]:.4g}, {limits.upper[j]:.4g}]' if bound is None else f'+-{bound[j]:.4g}'
            violations.append(f'{arm.joint_names[j]} {kind} {values[k, j]:.4g} {unit} outside {allowed} '
                              f'at t = {t[k]:.3f} s')
    flange = {'floor': lambda k: f'at z = {xyz[k, 2]:.3f} m, below the floor {limits.floor:g} m',
              'base': lambda k: f'{np.hypot(*xyz[k, :2]):.3f} m from the base axis, inside {limits.base_radius:g} m'}
    for kind, where in flange.items():
        if margins[kind].min() < 0.0:
            k = int(np.argmin(margins[kind]))
            violations.append(f'{limits.frame} {where(k)}, at t = {t[k]:.3f} s')
    if margins['rms_speed'].min() < 0.0:
        j = int(np.argmin(margins['rms_speed']))
        violations.append(f'{arm.joint_names[j]} RMS speed {np.sqrt(np.mean(qd[:, j]**2)):.4g} rad/s below '
                          f'{limits.rms_speed[j]:.4g} rad/s')
    return Check({kind: float(margin.min()) for kind, margin in margins.items()}, tuple(violations))


@dataclass(frozen=True)
class Figures:
    """How well a trajectory excites the base parameters, over `samples` samples of one period: cond of W_b and of
    W_b with unit-norm columns, and log det(W^T W / samples) of both (the scaled one <= 0, 0 for orthogonal
    columns)."""

    cond: float
    cond_scaled: float
    logdet: float
    logdet_scaled: float
    samples: int

    def as_dict(self) -> dict[str, float | int]:
        return {'cond': self.cond, 'cond_scaled': self.cond_scaled, 'logdet': self.logdet,
                'logdet_scaled': self.logdet_scaled, 'samples': self.samples}


def figures(base: BaseParameters, series: FourierSeries, rate: float = 200.0) -> Figures:
    """The Figures of `series` sampled at `rate` [Hz] over one period."""
    t = np.arange(0.0, series.period, 1.0 / rate)
    w = base.columns(base.standard.regressor(*series.sample(t)))
    norms = np.linalg.norm(w, axis=0)
    with single_threaded_blas():
        raw = np.linalg.svd(w, compute_uv=False)
        scaled = np.linalg.svd(w / np.where(norms > 0, norms, 1.0), compute_uv=False)
    with np.errstate(divide='ignore'):
        logdet = float(np.sum(np.log(raw**2 / len(t))))
        return Figures(float(raw[0] / raw[-1]), float(scaled[0] / scaled[-1]), logdet,
                       float(np.sum(np.log(scaled**2))), len(t))


class ExcitationProblem:
    """The optimisation on a coarse grid of `samples` points over one period: objective, constraints, gradients.

    The variable x stacks per joint (offset, a_1..a_H, b_1..b_H), as FourierSeries.x."""

    STEP = 1e-6  # rad, the central difference of the regressor in q
    SHARPNESS = 100.0  # rho of the soft minimum that folds a window of per-sample constraints into one
    WINDOW = 4  # samples per window

    def __init__(self, arm: ArmModel, limits: DesignLimits, base_omega: float, harmonics: int, samples: int = 100,
                 base: BaseParameters | None = None) -> None:
        self.arm, self.limits = arm, limits
        self.base = base or BaseParameters.of(StandardModel(arm))
        self.standard = self.base.standard
        self.theta = self.standard.values()
        self.n, self.harmonics = arm.n, harmonics
        self.template = FourierSeries(base_omega, np.zeros(arm.n), np.zeros((arm.n, harmonics)),
                                      np.zeros((arm.n, harmonics)))
        self.t = np.arange(samples) * self.template.period / samples
        self.bases = self.template.basis(self.t)
        count = -(-samples // self.WINDOW)
        self.windows = (np.arange(count)[:, None] * self.WINDOW + np.arange(self.WINDOW)) % samples  # periodic
        self.windows2 = np.hstack([self.windows, self.windows + samples])  # both sides of a two-sided limit
        # sign(w) columns (Coulomb, Stribeck; of a coupling path too): derivative in q' zero away from w = 0
        self.coulomb = np.array([i for i, name in enumerate(self.standard.names)
                                 if name.split('.')[-1].split('_')[0] in ('fc', 'fs')], dtype=int)
        drives = arm.drives
        self._stribeck = np.maximum(drives.stribeck_static, drives.coulomb) - drives.coulomb
        self._cache: tuple[bytes, dict] | None = None

    @property
    def size(self) -> int:
        return self.n * (2 * self.harmonics + 1)

    def series(self, x: np.ndarray) -> FourierSeries:
        return FourierSeries.of_x(self.template.base_omega, x, self.n)

    def at_rest(self) -> tuple[np.ndarray, np.ndarray]:
        """(T, S): x = T z for z holding per joint (offset, a_1..a_(H-1), b_1..b_(H-1)) is every coefficient
        vector at rest at t = 0 (a_H = -sum a_l, b_H = -sum l b_l / H eliminated), and z = S x picks z back."""
        h, width = self.harmonics, 2 * self.harmonics + 1
        joint = np.zeros((width, width - 2))
        joint[0, 0] = 1.0
        for block, row, weights in ((0, 1, np.ones(h - 1)), (1, 1 + h, np.arange(1, h) / h)):
            cols = slice(1 + block * (h - 1), 1 + (block + 1) * (h - 1))
            joint[row:row + h - 1, cols] = np.eye(h - 1)
            joint[row + h - 1, cols] = -weights
        keep = np.delete(np.arange(width), [h, 2 * h])
        select = np.eye(width)[keep]
        return np.kron(np.eye(self.n), joint), np.kron(np.eye(self.n), select)

    def _regressor_derivatives(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, ...]:
        """W (N, n, p) and its derivatives in q_j, q'_j, q''_j (each N, n_j, n, p)."""
        samples, n, h = len(q), self.n, self.STEP
        eye = np.eye(n)
        states = [np.repeat(x[:, None, :], 1 + 5 * n, axis=1) for x in (q, qd, qdd)]
        states[0][:, 1:1 + n] += h * eye
        states[0][:, 1 + n:1 + 2 * n] -= h * eye
        states[1][:, 1 + 2 * n:1 + 3 * n] += eye
        states[1][:, 1 + 3 * n:1 + 4 * n] -= eye
        states[2][:, 1 + 4 * n:] += eye
        w = self.standard.regressor(*(x.reshape(-1, n) for x in states)).reshape(samples, 1 + 5 * n, n, -1)
        dq = (w[:, 1:1 + n] - w[:, 1 + n:1 + 2 * n]) / (2 * h)
        dqd = (w[:, 1 + 2 * n:1 + 3 * n] - w[:, 1 + 3 * n:1 + 4 * n]) / 2.0  # exact: quadratic in q'
        dqd[..., self.coulomb] = 0.0
        dqdd = w[:, 1 + 4 * n:] - w[:, :1]
        return w[:, 0], dq, dqd, dqdd

    def _stribeck_torque(self, qd: np.ndarray) -> np.ndarray:
        """The nominal Stribeck excess the regressor (Stribeck off) leaves out, for the torque constraint."""
        drives = self.arm.drives
        speed = qd @ drives.coupling.T
        excess = np.sign(speed) * self._stribeck * np.exp(-(speed / drives.stribeck_velocity) ** 2)
        return excess @ drives.coupling

    def _state(self, x: np.ndarray) -> dict:
        """The coarse grid at x: states, regressor, torque, flange positions, per-sample margins, objective."""
        rows = np.asarray(x, dtype=float).reshape(self.n, -1)
        q, qd, qdd = (basis @ rows.T for basis in self.bases)
        w = self.standard.regressor(q, qd, qdd).reshape(len(q), self.n, -1)
        wb = w[..., self.base.independent].reshape(len(q) * self.n, -1)
        norms = np.linalg.norm(wb, axis=0)
        norms = np.where(norms > 0, norms, 1.0)
        r = scipy.linalg.qr(wb / norms, mode='r', check_finite=False)[0]
        _, sigma, vt = scipy.linalg.svd(r, check_finite=False)
        tau = w @ self.theta + self._stribeck_torque(qd)
        xyz = np.array([self.arm.forward_kinematics(state, self.limits.frame)[:3, 3] for state in q])
        margins = _margins(self.limits, q, qd, qdd, tau, xyz)
        m = self.limits.motion
        ratios = {'position': (q - self.limits.centre) / m.position, 'velocity': qd / m.velocity,
                  'acceleration': qdd / m.acceleration, 'torque': tau / self.limits.effort}
        # |ratio| <= 1 as 1 - ratio >= 0 and 1 + ratio >= 0 (stacked: 2N rows, linear in x for the joint
        # kinds, so SLSQP's linearisation is exact); floor in metres; the base as (r^2 - R^2) / R^2 >= 0
        smooth = {kind: np.concatenate([1.0 - ratio, 1.0 + ratio]) for kind, ratio in ratios.items()}
        smooth['floor'] = xyz[:, 2] - self.limits.floor
        smooth['base'] = (xyz[:, 0]**2 + xyz[:, 1]**2) / self.limits.base_radius**2 - 1.0
        rms = np.sqrt(np.mean(qd**2, axis=0))  # (rms - floor) / v >= 0: a norm, whose gradient keeps its size
        speed = (rms - self.limits.rms_speed) / m.velocity
        constraints = np.concatenate([self._soft_min(g)[0] for g in smooth.values()] + [speed])
        return {'x': rows, 'q': q, 'qd': qd, 'qdd': qdd, 'wb': wb, 'norms': norms, 'sigma': sigma, 'vt': vt,
                'ratios': ratios, 'xyz': xyz, 'smooth': smooth, 'rms': rms, 'cond': float(sigma[0] / sigma[-1]),
                'objective': float(np.log(sigma[0] / sigma[-1])), 'constraints': constraints,
                'worst': min(float(v.min()) for v in margins.values()), 'margins': margins}

    def _soft_min(self, values: np.ndarray, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """Per window of WINDOW consecutive samples (and per joint), the Kreisselmeier-Steinhauser soft minimum
        -ln(sum_k exp(-rho g_k)) / rho of the margins g (N, ...) (<= their minimum, within ln(WINDOW) / rho of
        it) and, given d g / dx (N, ..., size), its gradient, the softmax-weighted rows. One smooth constraint per
        window: a window (a quarter of the top harmonic's period at the default grid) holds one peak at most, so
        the linearisation SLSQP makes stays good, with WINDOW times fewer constraints to carry."""
        g = values[self.windows if len(values) == len(self.t) else self.windows2]  # (G, WINDOW or 2 WINDOW, ...)
        low = g.min(axis=1, keepdims=True)
        weights = np.exp(-self.SHARPNESS * (g - low))
        total = weights.sum(axis=1, keepdims=True)
        value = (low - np.log(total) / self.SHARPNESS)[:, 0].reshape(-1)
        if rows is None:
            return value, None
        share = weights / total
        windows = self.windows if len(values) == len(self.t) else self.windows2
        return value, np.einsum('gw...,gw...m->g...m', share, rows[windows]).reshape(len(value), -1)

    def value(self, x: np.ndarray) -> dict:
        """The coarse-grid state at x (cached): 'objective' (log cond, scaled), 'cond', 'constraints' (soft minima
        per kind and joint, >= 0 to hold), 'worst' (the smallest per-sample margin)."""
        key = np.asarray(x, dtype=float).tobytes()
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, self._state(x))
        return self._cache[1]

    def derivatives(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(gradient of the objective, Jacobian of the constraints) at x."""
        point = self.value(x)
        if 'gradient' in point:
            return point['gradient'], point['jacobian']
        q, qd, qdd = point['q'], point['qd'], point['qdd']
        _, dq, dqd, dqdd = self._regressor_derivatives(q, qd, qdd)
        samples, n, idx = len(q), self.n, self.base.independent
        wb, norms, sigma, vt = point['wb'], point['norms'], point['sigma'], point['vt']
        gradient_w = np.zeros_like(wb)
        for s, v, sign in ((sigma[0], vt[0], 1.0), (sigma[-1], vt[-1], -1.0)):
            u = (wb / norms) @ v / s  # d sigma = u^T d(W D^-1) v, D = diag(column norms), which move with W
            gradient_w += sign * (np.outer(u, v / norms) - s * wb * (v / norms) ** 2) / s
        gradient_w = gradient_w.reshape(samples, n, -1)
        sensitivity = [np.einsum('kri,kjri->kj', gradient_w, d[..., idx]) for d in (dq, dqd, dqdd)]
        gradient = sum(np.einsum('kj,km->jm', s, b) for s, b in zip(sensitivity, self.bases, strict=True)).ravel()
        eye = np.eye(n)
        # d (per-sample quantity) / dx: (N, n, size) for the joint kinds, (N, size) for the flange
        blocks = [(eye[None, :, :, None] * b[:, None, None, :]).reshape(samples, n, -1) for b in self.bases]
        dtau = [d @ self.theta for d in (dq, dqd, dqdd)]  # (N, n_j, n_r)
        blocks.append(sum(np.einsum('kjr,km->krjm', d, b) for d, b in zip(dtau, self.bases, strict=True))
                      .reshape(samples, n, -1))
        m = self.limits.motion
        rows = []
        for block, bound in zip(blocks, (m.position, m.velocity, m.acceleration, self.limits.effort), strict=True):
            scaled = block / np.asarray(bound)[None, :, None]
            rows.append(np.concatenate([-scaled, scaled]))
        xyz = point['xyz']
        jac = np.array([self.arm.jacobian(state, self.limits.frame)[:3] for state in q])  # (N, 3, n)
        chain = (jac[:, :, :, None] * self.bases[0][:, None, None, :]).reshape(samples, 3, -1)
        rows.append(chain[:, 2])
        rows.append(2.0 * (xyz[:, 0, None] * chain[:, 0] + xyz[:, 1, None] * chain[:, 1]) / self.limits.base_radius**2)
        rms = np.where(point['rms'] > 0, point['rms'], 1.0)
        speed = np.einsum('kj,kjm->jm', qd, blocks[1]) / samples / (rms * m.velocity)[:, None]
        jacobian = np.vstack([self._soft_min(g, d)[1] for g, d in zip(point['smooth'].values(), rows, strict=True)]
                             + [speed])
        point['gradient'], point['jacobian'] = gradient, jacobian
        return gradient, jacobian


@dataclass(frozen=True)
class Design:
    """An optimised excitation, its figures and fine-grid check, and how it was found."""

    series: FourierSeries
    limits: DesignLimits
    figures: Figures
    check: Check
    seed: int
    starts: int
    iterations: int
    seconds: float
    scale: float  # the factor the fine-grid check left on the coefficients (1: none needed)


def _home(limits: DesignLimits, home: np.ndarray | None) -> np.ndarray:
    """Where the motion is centred at first: the zero pose (ABB's calibration pose), clipped into the range."""
    start = np.zeros(len(limits.centre)) if home is None else np.asarray(home, dtype=float)
    return np.clip(start, limits.lower, limits.upper)


def _random_start(problem: ExcitationProblem, home: np.ndarray, rng: np.random.Generator,
                  fill: float = 0.5) -> np.ndarray:
    """Random coefficients at rest at t = 0, each joint scaled to `fill` of its tightest limit about `home`."""
    n, h = problem.n, problem.harmonics
    a, b = rng.standard_normal((n, h)), rng.standard_normal((n, h))
    order = np.arange(1, h + 1)
    a -= a.mean(axis=1, keepdims=True)
    b -= np.outer(b @ order, order) / (order @ order)
    q, qd, qdd = FourierSeries(problem.template.base_omega, np.zeros(n), a, b).sample(problem.t)
    limits = problem.limits
    room = np.minimum(home - limits.lower, limits.upper - home)
    swing = np.max(np.abs(q - q.mean(axis=0)), axis=0)
    most = np.min([room / swing, limits.motion.velocity / np.max(np.abs(qd), axis=0),
                   limits.motion.acceleration / np.max(np.abs(qdd), axis=0)], axis=0)
    # `fill` of the joint limits, or more up to 0.9 of them where the RMS speed floor needs it
    factor = np.minimum(np.maximum(fill, 1.1 * limits.rms_speed / np.sqrt(np.mean(qd**2, axis=0)) / most), 0.9) * most
    a, b = a * factor[:, None], b * factor[:, None]
    offsets = home - (FourierSeries(problem.template.base_omega, np.zeros(n), a, b).sample(problem.t)[0]).mean(axis=0)
    series = FourierSeries(problem.template.base_omega, offsets, a, b)
    for _ in range(20):  # within the limits on the grid (torque, floor and base too): shrink about the offsets
        margins = problem.value(series.x)['margins']
        if min(float(margin.min()) for kind, margin in margins.items() if kind != 'rms_speed') >= 0.0:
            break
        series = series.scaled(0.7)
    return series.x


def fit_to_check(arm: ArmModel, series: FourierSeries, limits: DesignLimits, rate: float,
                 steps: int = 8) -> tuple[FourierSeries, float, Check]:
    """`series` if it passes `check`, else the largest scaled copy about its offsets that does (bisection over
    `steps`; the offsets, at rest, must pass: the mean of a motion inside the working range is inside it)."""
    result = check(arm, series, limits, rate)
    if result.ok:
        return series, 1.0, result
    low, high, best = 0.0, 1.0, None
    for _ in range(steps):
        middle = (low + high) / 2
        trial = check(arm, series.scaled(middle), limits, rate)
        if trial.ok:
            low, best = middle, trial
        else:
            high = middle
    if best is None:
        raise InputError(f'no scaled copy of the design passes the limits: {"; ".join(result.violations)}')
    return series.scaled(low), low, best


def design_excitation(arm: ArmModel, period: float = 10.0, harmonics: int = 5, limits: DesignLimits | None = None,
                      samples: int = 100, starts: int = 3, seed: int = 0, max_iterations: int = 100,
                      check_rate: float = 1000.0, tightening: float = 0.97, home: np.ndarray | None = None,
                      base: BaseParameters | None = None, progress: Progress | None = None) -> Design:
    """The optimised excitation of `arm`: SLSQP from `starts` seeded random starts on a grid of `samples` points
    per period against `limits` tightened by `tightening` and 2 cm (room for peaks between the grid points: at
    the defaults 1.2 % for the top harmonic alone, more for the torque's products), each result
    checked at `check_rate` [Hz] against `limits` themselves (fit_to_check); the best scaled condition number on
    the fine grid wins. `progress` gets one line per iteration (start, iteration, cond, worst constraint)."""
    if not (period > 0 and harmonics >= 2 and samples >= 2 * harmonics + 1 and starts >= 1):
        raise InputError('period must be > 0 s, harmonics >= 2 (at rest at both ends), samples >= 2 harmonics + 1 '
                         'and starts >= 1')
    with single_threaded_blas():
        return _design(arm, period, harmonics, limits or DesignLimits.of_arm(arm), samples, starts, seed,
                       max_iterations, check_rate, tightening, home, base, progress)


def _design(arm: ArmModel, period: float, harmonics: int, limits: DesignLimits, samples: int, starts: int, seed: int,
            max_iterations: int, check_rate: float, tightening: float, home: np.ndarray | None,
            base: BaseParameters | None, progress: Progress | None) -> Design:
    begin = time.perf_counter()
    problem = ExcitationProblem(arm, limits.tightened(tightening, 0.02), 2 * math.pi / period, harmonics, samples, base)
    rng = np.random.default_rng(seed)
    centre = _home(limits, home)
    expand, select = problem.at_rest()
    # Box bounds the constraints imply (Parseval: mean(q'^2) = sum_l (a_l^2 + b_l^2) / 2 <= v^2, and likewise
    # for q''), so they lose nothing and keep the line search from wild steps.
    motion = problem.limits.motion
    box = math.sqrt(2) * np.minimum(motion.velocity[:, None], motion.acceleration[:, None] / (
        problem.template.base_omega * np.arange(1, harmonics)))
    bounds = [bound for j in range(arm.n) for bound in
              [(problem.limits.lower[j], problem.limits.upper[j])] + [(-c, c) for c in box[j]] * 2]
    best: tuple[float, FourierSeries, float, Check] | None = None
    iterations = 0
    for start in range(starts):
        z0 = select @ _random_start(problem, centre, rng)
        count, kept = [0], [math.inf, z0]  # iterations; the lowest cond on the grid with margins >= -SLACK

        def report(z: np.ndarray, start: int = start, count: list[int] = count, kept: list = kept) -> None:
            count[0] += 1
            point = problem.value(expand @ z)
            if point['worst'] >= -SLACK and point['cond'] < kept[0]:
                kept[:] = [point['cond'], np.array(z)]
            if progress is not None:
                progress(f'design: start {start + 1}/{starts} iteration {count[0]:3d}: cond {point["cond"]:9.2f} '
                         f'(scaled, coarse grid), worst constraint margin {point["worst"]:+.4f}')

        result = scipy.optimize.minimize(
            lambda z: OBJECTIVE_SCALE * problem.value(expand @ z)['objective'], z0,
            jac=lambda z: OBJECTIVE_SCALE * problem.derivatives(expand @ z)[0] @ expand, method='SLSQP',
            bounds=bounds, callback=report, options={'maxiter': max_iterations, 'ftol': 1e-4 * OBJECTIVE_SCALE},
            constraints=[{'type': 'ineq', 'fun': lambda z: problem.value(expand @ z)['constraints'],
                          'jac': lambda z: problem.derivatives(expand @ z)[1] @ expand}])
        iterations += count[0]
        # SLSQP's iterates approach the boundary from either side and need not improve monotonically: both its
        # last iterate and the best one within SLACK go to the fine-grid check (scaled down where needed)
        for z in (result.x, kept[1]):
            try:
                series, scale, fine = fit_to_check(arm, problem.series(expand @ z), limits, check_rate)
            except ValueError as error:
                if progress is not None:
                    progress(f'design: start {start + 1}/{starts}: no scaled copy within the limits '
                             f'({result.message}; {error})\n')
                continue
            score = figures(problem.base, series).cond_scaled
            if best is None or score < best[0]:
                best = (score, series, scale, fine)
    if progress is not None:
        progress('\n')
    if best is None:
        raise InputError(f'no start of {starts} found a trajectory within the limits; loosen them or add starts')
    _, series, scale, fine = best
    return Design(series, limits, figures(problem.base, series), fine, seed, starts, iterations,
                  time.perf_counter() - begin, scale)


def single_sine_excitation(arm: ArmModel, period: float, limits: DesignLimits, home: np.ndarray | None = None,
                           check_rate: float = 1000.0, distinct: bool = False) -> FourierSeries:
    """One sine per joint, q_j = c_j - A_j cos(l_j wf t) (at rest in velocity at t = 0), centred at `home` (default
    the zero pose), all at the design's base frequency (l_j = 1) or with `distinct` joint j at harmonic j, each A_j
    as large as its range, speed and acceleration limits allow, then all scaled down together until the torque,
    floor and base constraints hold too (fit_to_check; the RMS speed floor, a design aid, is not applied): the
    baselines a design must beat at the same duration and limits."""
    omega = 2 * math.pi / period
    centre = _home(limits, home)
    room = np.minimum(centre - limits.lower, limits.upper - centre)
    order = np.arange(1, arm.n + 1) if distinct else np.ones(arm.n, dtype=int)
    amplitude = np.min([room, limits.motion.velocity / (omega * order),
                        limits.motion.acceleration / (omega * order)**2], axis=0)
    b = np.zeros((arm.n, int(order.max())))
    b[np.arange(arm.n), order - 1] = amplitude * omega * order
    series = FourierSeries(omega, centre, np.zeros_like(b), b)
    return fit_to_check(arm, series, limits.without_rms(), check_rate)[0]
