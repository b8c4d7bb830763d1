"""Least-squares identification of the joint-6 model on state-variable-filtered signals (thesis ch. 3).

The regression is eq. 3.12-3.18: with F = lambda^2/(p^2 + 2 lambda p + lambda^2),
    y = p^2 F q = phi^T theta,  phi = [-F sign(q'), -F q', -F g sin q, -F g cos q, F u],
    theta = (k1, k2, k3, k4, ku).
Eq. 3.16 prints xi_5 = +F g cos q; eq. 3.11 has -k4 g cos q, so the column must be -F g cos q for theta to be
k4 (with the printed sign the estimate would be -k4). We implement the sign eq. 3.11 requires.

Sample convention: a JointState record's effort at t_k is the torque applied over [t_(k-1), t_k) (see
irb_ident.simulated_run); the regression pairs each state with the torque acting after it, u(t_k) = effort[k+1].

theta2 (thesis §3.2: "an estimated model is created, using phi and u ... an alternative estimate") is read here
as the instrumental-variable estimate of Söderström and Stoica (IDIM-IV): the model with theta1 is simulated
on the measured torque from the measured initial state, the regressor rebuilt from the simulated, noise-free
q and q' serves as instruments Z, and theta2 = (Z^T Phi)^-1 Z^T Y. In open loop, sensor noise in Phi is
uncorrelated with Z and theta2 removes the noise bias of least squares; in closed loop the measured torque
carries the feedback of that noise into the simulation, so the correction is only partial (closed-loop
simulated instruments, as in IDIM-IV proper, are future work).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
import scipy.signal

from irb_ident.acceptance import CONDITION_BAD, AcceptancePolicy, Evidence, Verdict, assess, normalised_condition
from irb_ident.signals import SUGGESTED_FACTOR, lowpass, motion_cutoff, residual_whiteness, variance_inflation
from irb_model.errors import InputError
from irb_model.integrator import integrate
from irb_model.joint6 import Joint6Plant
from irb_model.params import PARAMETER_NAMES, STANDARD_GRAVITY, Joint6Params

DEFAULT_LAMBDA = 20.0  # rad/s: the SVF pole, well above the motion (~1 rad/s) and below sensor noise
# Thresholds on cond of the column-normalised regressor, from what the tests measure on the simulated joint:
# Fourier / multisine designs give 3-16, the thesis's a = pi/2 sine about 22, its a = pi/4 sine about 80 (with
# k2, k3, ku then 50-75 % off under noise and the cable tube), holding still thousands.
# CONDITION_BAD (200) is the acceptance policy's limit (irb_ident.acceptance).
CONDITION_POOR = 20.0
RELATIVE_STD_LIMIT = 0.10
SPLIT_HALF_LIMIT = 0.05  # relative disagreement of the two halves' estimates that earns a warning


@dataclass(frozen=True)
class JointSignals:
    """One joint's samples: t [s], q [rad], q' [rad/s], u [N m] = torque acting over [t_k, t_k+1)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t)))

    @classmethod
    def from_record(cls, t: np.ndarray, q: np.ndarray, qd: np.ndarray, effort: np.ndarray,
                    segment: tuple[int | None, int | None] = (None, None)) -> JointSignals:
        """From a recording (JointState convention), after cutting samples N_start:N_stop (thesis §3.3.2)."""
        start, stop = segment
        t, q, qd, effort = (np.asarray(x, dtype=float)[start:stop] for x in (t, q, qd, effort))
        if len(t) < 3:
            raise InputError(f'segment {start}:{stop} leaves {len(t)} samples; at least 3 are needed')
        if len(q) != len(t) or len(qd) != len(t) or len(effort) != len(t):
            raise InputError('t, q, qd and effort must have the same length')
        for name, x in (('t', t), ('q', q), ('qd', qd), ('u', effort)):
            if not np.all(np.isfinite(x)):
                raise InputError(f'{name} contains NaN or inf samples')
        steps = np.diff(t)
        if np.any(steps <= 0):
            raise InputError('time stamps are not strictly increasing')
        if np.max(np.abs(steps - np.median(steps))) > 0.01 * np.median(steps):
            raise InputError('samples are not evenly spaced (a gap in the recording?); pick a segment without it')
        return cls(t[:-1], q[:-1], qd[:-1], effort[1:])


def svf_coefficients(lam: float, dt: float, second_derivative: bool, hold: str) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of F = lambda^2/(p^2 + 2 lambda p + lambda^2) (or p^2 F) discretised exactly for a first-order
    ('foh', smooth signals) or zero-order ('zoh', piecewise-constant torque) hold of the input."""
    numerator = [lam**2, 0.0, 0.0] if second_derivative else [lam**2]
    b, a, _ = scipy.signal.cont2discrete((numerator, [1.0, 2 * lam, lam**2]), dt, method=hold)
    return np.ravel(b), np.asarray(a)


def _svf(x: np.ndarray, lam: float, dt: float, second_derivative: bool, hold: str) -> np.ndarray:
    """F x (or p^2 F x) of eq. 3.12-3.17 on a whole record."""
    return scipy.signal.lfilter(*svf_coefficients(lam, dt, second_derivative, hold), x)


def regression(signals: JointSignals, lam: float = DEFAULT_LAMBDA, g: float = STANDARD_GRAVITY,
               q: np.ndarray | None = None, qd: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(Y, Phi) of eq. 3.12-3.18 (eq. 3.16 with the sign of eq. 3.11); `q`, `qd` override the regressor's
    position and velocity (the instruments of theta2) while Y always comes from the measured position."""
    dt = signals.dt
    q = signals.q if q is None else q
    qd = signals.qd if qd is None else qd
    y = _svf(signals.q, lam, dt, second_derivative=True, hold='foh')
    phi = np.column_stack([
        -_svf(np.sign(qd), lam, dt, False, 'foh'),
        -_svf(qd, lam, dt, False, 'foh'),
        -_svf(g * np.sin(q), lam, dt, False, 'foh'),
        -_svf(g * np.cos(q), lam, dt, False, 'foh'),
        _svf(signals.u, lam, dt, False, 'zoh'),
    ])
    return y, phi


def simulate(theta: Joint6Params, signals: JointSignals) -> tuple[np.ndarray, np.ndarray]:
    """q, q' of the eq. 3.11 model with theta, driven by the measured torque from the measured initial state."""
    with np.errstate(over='ignore', invalid='ignore'):
        try:
            q, qd = integrate(Joint6Plant(theta), float(signals.q[0]), float(signals.qd[0]), signals.u[:-1],
                              signals.dt)
        except (OverflowError, ValueError):
            return np.full_like(signals.q, np.nan), np.full_like(signals.q, np.nan)
    return q, qd


@dataclass
class Verification:
    """The verification simulation (thesis figures 3.9-3.12): errors of the simulated model vs measurement."""

    q_sim: np.ndarray
    qd_sim: np.ndarray
    qdd_sim: np.ndarray
    q_error: np.ndarray
    qd_error: np.ndarray
    qdd_error: np.ndarray
    fit_percent: float


def verify(theta: Joint6Params, signals: JointSignals, qdd_measured: np.ndarray) -> Verification:
    q_sim, qd_sim = simulate(theta, signals)
    plant = Joint6Plant(theta)
    with np.errstate(over='ignore', invalid='ignore'):
        qdd_sim = np.array([plant.acceleration(a, b, c) if math.isfinite(a + b) else math.nan
                            for a, b, c in zip(q_sim.tolist(), qd_sim.tolist(), signals.u.tolist(), strict=True)])
        q_error = signals.q - q_sim
        spread = np.linalg.norm(signals.q - signals.q.mean())
        fit = 100.0 * (1.0 - np.linalg.norm(q_error) / spread) if spread > 0 else math.nan
    return Verification(q_sim, qd_sim, qdd_sim, q_error, signals.qd - qd_sim, qdd_measured - qdd_sim,
                        float(fit) if np.isfinite(fit) else math.nan)


def filtered_derivative(x: np.ndarray, dt: float, cutoff: float) -> np.ndarray:
    """d/dt of the zero-phase low-passed signal (irb_ident.signals.lowpass; central differences)."""
    return np.gradient(lowpass(x, cutoff, 1.0 / dt), dt)


@dataclass
class Identification:
    """All that `identify` found; `theta1` (LS, eq. 3.18), `theta2` (IV), `theta_bounded` (sign-constrained)."""

    theta1: Joint6Params
    theta2: Joint6Params | None
    theta_bounded: Joint6Params | None
    sigma2: float
    sigma2_theta2: float | None
    condition: float
    condition_raw: float
    std: dict[str, float]
    n_samples: int
    lam: float
    cutoff_hz: float
    whiteness: float
    fit_percent: float
    fit_percent_theta2: float | None
    warnings: list[str] = field(default_factory=list)
    signals: JointSignals | None = None
    verification: Verification | None = None
    verification_theta2: Verification | None = None
    regressand: np.ndarray | None = None   # y of eq. 3.18 after the filter transient
    regressor: np.ndarray | None = None    # Phi of eq. 3.18, same rows

    @property
    def persistently_exciting(self) -> bool:
        return self.condition < CONDITION_BAD

    def evidence(self, estimate: Joint6Params) -> Evidence:
        """The regression and `estimate` in the form the acceptance policy judges (irb_ident.acceptance)."""
        if self.regressor is None or self.regressand is None:
            raise InputError('this identification kept no regression to judge an estimate by')
        return Evidence(PARAMETER_NAMES, np.array(estimate.as_tuple()), self.regressor, self.regressand,
                        tuple(estimate.physical_problems()))

    def as_json(self) -> dict:
        def theta(p: Joint6Params | None) -> dict[str, float] | None:
            return None if p is None else {name: getattr(p, name) for name in PARAMETER_NAMES}

        return {
            'theta1': theta(self.theta1), 'theta2': theta(self.theta2), 'theta_bounded': theta(self.theta_bounded),
            'sigma2': self.sigma2, 'sigma2_theta2': self.sigma2_theta2, 'cond': self.condition,
            'cond_raw': self.condition_raw, 'std': self.std, 'n_samples': self.n_samples, 'lambda': self.lam,
            'cutoff_hz': self.cutoff_hz, 'residual_whiteness': self.whiteness, 'fit_percent': self.fit_percent,
            'fit_percent_theta2': self.fit_percent_theta2, 'persistently_exciting': self.persistently_exciting,
            'warnings': self.warnings,
        }


def chosen_estimate(result: Identification, which: str) -> tuple[Joint6Params, str]:
    """The estimate to write or apply ('theta2', 'theta1', 'bounded'); an unphysical choice falls back to the
    sign-constrained one (which the acceptance policy then judges like any other)."""
    candidates = {'theta1': result.theta1, 'theta2': result.theta2, 'bounded': result.theta_bounded}
    label = which if candidates[which] is not None else 'theta1'
    estimate = candidates[label] or result.theta1
    if estimate.physical_problems() and result.theta_bounded is not None:
        return result.theta_bounded, f'{label} is unphysical ({"; ".join(estimate.physical_problems())}): bounded'
    return estimate, label


def judge(result: Identification, which: str, previous: Joint6Params | None = None,
          policy: AcceptancePolicy | None = None) -> tuple[Joint6Params, str, Verdict]:
    """The chosen estimate, its label, and the acceptance policy's verdict on it (irb_ident.acceptance)."""
    estimate, label = chosen_estimate(result, which)
    verdict = assess(result.evidence(estimate), None if previous is None else previous.as_tuple(), policy)
    return estimate, label, verdict


def _theta(vector: np.ndarray, g: float) -> Joint6Params:
    return Joint6Params(*(float(v) for v in vector), g=g)


def identify(signals: JointSignals, lam: float = DEFAULT_LAMBDA, g: float = STANDARD_GRAVITY,
             transient: float | None = None, with_theta2: bool = True, bounded: bool = True,
             lowpass_hz: float | None = None, verification: bool = True,
             progress: Callable[[str], None] | None = None) -> Identification:
    """Identify theta of eq. 3.11 from one joint's signals.

    `transient` [s] of filter start-up is dropped from the regression (default 20/lambda, where the start-up
    term (1 + lambda t) exp(-lambda t) has fallen below 1e-7: the SVF starts at rest
    while q does not). `lowpass_hz` pre-filters q, q' and u with a zero-phase Butterworth (thesis §2.8).
    """
    if not (math.isfinite(lam) and lam > 0):
        raise InputError(f'lambda must be finite and > 0, got {lam!r}')
    say = progress or (lambda message: None)
    dt = signals.dt
    if lowpass_hz is not None:
        if not 0 < lowpass_hz < 0.5 / dt:
            raise InputError(f'low-pass cutoff must be in (0, {0.5 / dt:g}) Hz, got {lowpass_hz!r}')
        signals = JointSignals(signals.t, *(lowpass(x, lowpass_hz, 1.0 / dt)
                                            for x in (signals.q, signals.qd, signals.u)))
    skip = round((20.0 / lam if transient is None else transient) / dt)
    d = len(PARAMETER_NAMES)
    if len(signals.t) - skip <= 2 * d:
        minimum = skip + 2 * d + 1
        raise InputError(f'the record is too short: {len(signals.t)} samples ({len(signals.t) * dt:.3g} s at '
                         f'{1 / dt:.6g} Hz) leave {max(len(signals.t) - skip, 0)} after the {skip}-sample '
                         f'({skip * dt:.3g} s) start-up of the state-variable filter (20 / lambda, lambda '
                         f'{lam:g} rad/s); the {d} parameters need at least {minimum} samples '
                         f'({minimum * dt:.3g} s), and a persistently exciting record far more')
    say('building the state-variable-filtered regression (eq. 3.12-3.17)')
    y, phi = regression(signals, lam, g)
    y, phi = y[skip:], phi[skip:]
    n = len(y)
    say(f'least squares on {n} samples (eq. 3.18)')
    vector, *_ = np.linalg.lstsq(phi, y, rcond=None)
    residual = y - phi @ vector
    sigma2 = float(residual @ residual / (n - d))  # eq. 3.19
    condition = normalised_condition(phi)
    condition_raw = float(np.linalg.cond(phi))
    gram = phi.T @ phi
    inflation = variance_inflation(residual, lags=min(n // 4, round(5.0 / (lam * dt))))
    try:
        covariance = inflation * sigma2 * np.linalg.inv(gram)
        std = {name: float(math.sqrt(max(covariance[i, i], 0.0))) for i, name in enumerate(PARAMETER_NAMES)}
    except np.linalg.LinAlgError:
        std = {name: math.inf for name in PARAMETER_NAMES}
    theta1 = _theta(vector, g)
    warnings: list[str] = []
    if condition > CONDITION_BAD:
        warnings.append(f'regressor condition number {condition:.3g} > {CONDITION_BAD:g}: the experiment is not '
                        'persistently exciting for the five parameters (a single sine rarely is); use a '
                        'multisine or Fourier excitation')
    elif condition > CONDITION_POOR:
        warnings.append(f'regressor condition number {condition:.3g} > {CONDITION_POOR:g}: poorly exciting, '
                        'estimates are sensitive to noise and disturbances')
    for name in PARAMETER_NAMES:
        value = getattr(theta1, name)
        if std[name] > RELATIVE_STD_LIMIT * abs(value):
            warnings.append(f'{name} = {value:.4g} +- {std[name]:.2g}: relative standard deviation above '
                            f'{RELATIVE_STD_LIMIT:.0%}')
    warnings += [f'theta1: {problem}' for problem in theta1.physical_problems()]
    half = n // 2
    halves = [np.linalg.lstsq(phi[part], y[part], rcond=None)[0] for part in (slice(0, half), slice(half, n))]
    scale = np.maximum(np.abs(vector), 1e-12)
    disagreement = np.abs(halves[0] - halves[1]) / scale
    for i, name in enumerate(PARAMETER_NAMES):
        if disagreement[i] > SPLIT_HALF_LIMIT:
            warnings.append(f'{name}: the two halves of the record give {halves[0][i]:.4g} and {halves[1][i]:.4g} '
                            f'({disagreement[i]:.0%} apart): an unmodelled or varying effect (e.g. the cable tube)')

    theta_bounded = None
    if bounded:
        lower = np.array([0.0, 0.0, -np.inf, -np.inf, 1e-9])
        result = scipy.optimize.lsq_linear(phi, y, bounds=(lower, np.full(d, np.inf)))
        theta_bounded = _theta(result.x, g)

    theta2 = sigma2_theta2 = None
    if with_theta2:
        say('theta2: instruments from the model simulated with theta1 on the measured torque')
        basis = theta1 if not theta1.physical_problems() else (theta_bounded or theta1)
        q_sim, qd_sim = simulate(basis, signals)
        if np.all(np.isfinite(q_sim)):
            _, instruments = regression(signals, lam, g, q=q_sim, qd=qd_sim)
            instruments = instruments[skip:]
            try:
                vector2 = np.linalg.solve(instruments.T @ phi, instruments.T @ y)
                residual2 = y - phi @ vector2
                sigma2_theta2 = float(residual2 @ residual2 / (n - d))
                theta2 = _theta(vector2, g)
                warnings += [f'theta2: {problem}' for problem in theta2.physical_problems()]
            except np.linalg.LinAlgError:
                warnings.append('theta2: the instrument matrix is singular; no IV estimate')
        else:
            warnings.append('theta2: the simulated model diverged on the measured torque; no IV estimate')

    cutoff = motion_cutoff(signals.qd, dt, SUGGESTED_FACTOR)
    outcome = Identification(theta1, theta2, theta_bounded, sigma2, sigma2_theta2, condition, condition_raw, std,
                             n, lam, cutoff, residual_whiteness(residual), math.nan, None, warnings, signals,
                             regressand=y, regressor=phi)
    if verification:
        say('verification simulations (thesis figures 3.9-3.12)')
        qdd_measured = filtered_derivative(signals.qd, dt, cutoff)
        outcome.verification = verify(theta1, signals, qdd_measured)
        outcome.fit_percent = outcome.verification.fit_percent
        if theta2 is not None:
            outcome.verification_theta2 = verify(theta2, signals, qdd_measured)
            outcome.fit_percent_theta2 = outcome.verification_theta2.fit_percent
    return outcome
