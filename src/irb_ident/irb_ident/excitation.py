"""Excitation references: the thesis's single sine and persistently exciting sums of sines, within limits.

All are sums of sinusoids q_d(t) = offset + sum_k A_k sin(w_k t + phi_k), so position, velocity and
acceleration have closed forms and scale together: fitting to position / velocity / acceleration limits is one
scale factor. `FourierSeries` is the periodic finite Fourier series of Swevers et al. (1997) for n joints;
`fourier_excitation` is its one-joint case with the coefficients chosen to minimise the condition number of the
joint-6 regressor (eq. 3.11). The whole arm's design is irb_ident.arm.design.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from irb_model.errors import InputError
from irb_model.params import STANDARD_GRAVITY


@dataclass(frozen=True)
class MotionLimits:
    """Bounds on |q_d - offset| [rad], |q_d'| [rad/s] and |q_d''| [rad/s^2]: floats for one joint, or one value
    per joint (arrays of n) for an arm."""

    position: float | np.ndarray
    velocity: float | np.ndarray
    acceleration: float | np.ndarray

    def __post_init__(self) -> None:
        for name in ('position', 'velocity', 'acceleration'):
            value = getattr(self, name)
            if np.ndim(value):
                value = np.array(value, dtype=float)
                value.flags.writeable = False
                object.__setattr__(self, name, value)
            if not (np.all(np.isfinite(value)) and np.all(np.asarray(value) > 0)):
                raise InputError(f'{name} limit must be finite and > 0, got {value!r}')

    @classmethod
    def of_sine(cls, amplitude: float, omega: float) -> MotionLimits:
        """The envelope of a sin(w t): the limits a single-sine experiment uses (a, a w, a w^2)."""
        return cls(amplitude, amplitude * omega, amplitude * omega**2)


@dataclass(frozen=True)
class SumOfSines:
    """q_d(t) = offset + sum_k amplitudes[k] sin(omegas[k] t + phases[k]); omegas in rad/s."""

    amplitudes: tuple[float, ...]
    omegas: tuple[float, ...]
    phases: tuple[float, ...]
    offset: float = 0.0

    def sample(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, q_d', q_d'') at times t [s], vectorised."""
        t = np.asarray(t, dtype=float)
        a = np.asarray(self.amplitudes)[:, None]
        w = np.asarray(self.omegas)[:, None]
        angle = w * t.reshape(1, -1) + np.asarray(self.phases)[:, None]
        s, c = np.sin(angle), np.cos(angle)
        q = self.offset + (a * s).sum(axis=0)
        qd = (a * w * c).sum(axis=0)
        qdd = -(a * w * w * s).sum(axis=0)
        shape = t.shape
        return q.reshape(shape), qd.reshape(shape), qdd.reshape(shape)

    def __call__(self, t: float) -> tuple[float, float, float]:
        q, qd, qdd = self.sample(t)
        return float(q), float(qd), float(qdd)

    @property
    def period(self) -> float:
        """Common period [s] when the omegas are integer multiples of the smallest."""
        return 2 * math.pi / min(self.omegas)

    def peaks(self) -> tuple[float, float, float]:
        """max |q_d - offset|, |q_d'|, |q_d''| over one period (sampled densely)."""
        t = np.linspace(0.0, self.period, 20_000, endpoint=False)
        q, qd, qdd = self.sample(t)
        return float(np.max(np.abs(q - self.offset))), float(np.max(np.abs(qd))), float(np.max(np.abs(qdd)))

    def scaled(self, factor: float) -> SumOfSines:
        return SumOfSines(tuple(a * factor for a in self.amplitudes), self.omegas, self.phases, self.offset)

    def fit_to(self, limits: MotionLimits) -> SumOfSines:
        """The largest scaled copy that stays within `limits` (touching the tightest one)."""
        peak_q, peak_qd, peak_qdd = self.peaks()
        factor = min(limits.position / peak_q, limits.velocity / peak_qd, limits.acceleration / peak_qdd)
        return self.scaled(factor)


@dataclass(frozen=True)
class FourierSeries:
    """n joints' finite Fourier series with base frequency wf = `base_omega` [rad/s] and H harmonics (Swevers 1997):

        q_j(t) = offsets_j + sum_l a_jl / (l wf) sin(l wf t) - b_jl / (l wf) cos(l wf t),   l = 1..H
        q_j'(t) = sum_l a_jl cos(l wf t) + b_jl sin(l wf t)
        q_j''(t) = sum_l -a_jl l wf sin(l wf t) + b_jl l wf cos(l wf t)

    a, b: (n, H) [rad/s]; offsets (n,) [rad]. Periodic with 2 pi / wf. Each joint's trajectory is linear in its
    coefficients x_j = (offset_j, a_j1..a_jH, b_j1..b_jH): `basis(t)` gives the three maps, and `x` / `of_x`
    convert to and from the stacked vector (n (2H + 1)). At rest at t = 0 (and every period) when
    sum_l a_jl = 0 and sum_l l b_jl = 0 for every joint."""

    base_omega: float
    offsets: np.ndarray
    a: np.ndarray
    b: np.ndarray

    def __post_init__(self) -> None:
        offsets, a, b = (np.array(v, dtype=float, ndmin=1) for v in (self.offsets, self.a, self.b))
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        if a.shape != b.shape or offsets.shape != (a.shape[0],) or a.shape[1] < 1:
            raise InputError(f'a, b must be (n, H) and offsets (n,), got {a.shape}, {b.shape}, {offsets.shape}')
        if not (math.isfinite(self.base_omega) and self.base_omega > 0):
            raise InputError(f'base_omega must be finite and > 0 rad/s, got {self.base_omega!r}')
        if not all(np.all(np.isfinite(v)) for v in (offsets, a, b)):
            raise InputError('Fourier coefficients and offsets must be finite')
        for name, value in (('offsets', offsets), ('a', a), ('b', b)):
            value.flags.writeable = False
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        return self.a.shape[0]

    @property
    def harmonics(self) -> int:
        return self.a.shape[1]

    @property
    def period(self) -> float:
        return 2 * math.pi / self.base_omega

    def basis(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Bq, Bqd, Bqdd), each (N, 2H + 1): q_j(t_k) = Bq[k] @ x_j, and so on."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = self.base_omega * np.arange(1, self.harmonics + 1)
        angle = t[:, None] * w[None, :]
        s, c = np.sin(angle), np.cos(angle)
        one, zero = np.ones((len(t), 1)), np.zeros((len(t), 1))
        return (np.hstack([one, s / w, -c / w]), np.hstack([zero, c, s]), np.hstack([zero, -s * w, c * w]))

    @property
    def x(self) -> np.ndarray:
        """The stacked coefficient vector: per joint (offset, a_1..a_H, b_1..b_H)."""
        return np.hstack([self.offsets[:, None], self.a, self.b]).ravel()

    @classmethod
    def of_x(cls, base_omega: float, x: np.ndarray, n: int) -> FourierSeries:
        rows = np.asarray(x, dtype=float).reshape(n, -1)
        h = (rows.shape[1] - 1) // 2
        return cls(base_omega, rows[:, 0], rows[:, 1:1 + h], rows[:, 1 + h:])

    def sample(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q', q''), each (N, n), at times t [s]."""
        rows = self.x.reshape(self.n, -1)
        return tuple(basis @ rows.T for basis in self.basis(t))

    def scaled(self, factor: float) -> FourierSeries:
        """The same offsets with every harmonic scaled by `factor` (the motion about the offsets scales alike)."""
        return FourierSeries(self.base_omega, self.offsets, self.a * factor, self.b * factor)

    def rest_residual(self) -> np.ndarray:
        """(n, 2): q'(0) = sum_l a_jl [rad/s] and q''(0) = wf sum_l l b_jl [rad/s^2]; zero when at rest at t = 0."""
        order = np.arange(1, self.harmonics + 1)
        return np.column_stack([self.a.sum(axis=1), self.base_omega * (self.b @ order)])

    def to_sum_of_sines(self, joint: int = 0) -> SumOfSines:
        """One joint as a SumOfSines (a sin x - b cos x = hypot(a, b) sin(x + atan2(-b, a)))."""
        omegas = self.base_omega * np.arange(1, self.harmonics + 1)
        a, b = self.a[joint], self.b[joint]
        return SumOfSines(tuple(np.hypot(a, b) / omegas), tuple(omegas), tuple(np.arctan2(-b, a)),
                          float(self.offsets[joint]))


def single_sine(amplitude: float, omega: float, offset: float = 0.0) -> SumOfSines:
    """The thesis's a sin(w t) (Table 3.8, eq. 3.20)."""
    return SumOfSines((amplitude,), (omega,), (0.0,), offset)


def multisine(base_omega: float, harmonics: int, limits: MotionLimits, offset: float = 0.0) -> SumOfSines:
    """Equal-amplitude harmonics 1..harmonics of base_omega with Schroeder phases (low crest factor)."""
    if harmonics < 1:
        raise InputError('a multisine needs at least one harmonic')
    k = np.arange(1, harmonics + 1)
    phases = -np.pi * k * (k - 1) / harmonics
    return SumOfSines((1.0,) * harmonics, tuple(base_omega * k), tuple(phases), offset).fit_to(limits)


def regressor_condition(excitation: SumOfSines, samples: int = 4000, g: float = STANDARD_GRAVITY) -> float:
    """cond of the column-normalised joint-6 regressor [sign q', q', g sin q, g cos q, q''] over one period.

    q'' stands in for the input column ku u; a design that makes this well conditioned can separate the five
    parameters of eq. 3.11 from measurements.
    """
    t = np.linspace(0.0, excitation.period, samples, endpoint=False)
    q, qd, qdd = excitation.sample(t)
    columns = np.column_stack([np.sign(qd), qd, g * np.sin(q), g * np.cos(q), qdd])
    norms = np.linalg.norm(columns, axis=0)
    if np.any(norms == 0):
        return math.inf
    return float(np.linalg.cond(columns / norms))


def fourier_excitation(base_omega: float, harmonics: int, limits: MotionLimits, offset: float = 0.0,
                       trials: int = 200, seed: int = 0) -> SumOfSines:
    """Finite Fourier series (Swevers 1997) q_d = offset + sum_l a_l/(l wf) sin(l wf t) - b_l/(l wf) cos(l wf t).

    Random search (seeded, `trials` candidates) over the coefficients a_l, b_l for the lowest
    `regressor_condition`; each candidate is scaled to `limits` first, so the comparison is fair.
    """
    if harmonics < 1:
        raise InputError('a Fourier excitation needs at least one harmonic')
    rng = np.random.default_rng(seed)
    best: tuple[float, SumOfSines] | None = None
    for _ in range(trials):
        a, b = rng.standard_normal(harmonics), rng.standard_normal(harmonics)
        candidate = FourierSeries(base_omega, [offset], a, b).to_sum_of_sines().fit_to(limits)
        condition = regressor_condition(candidate)
        if best is None or condition < best[0]:
            best = (condition, candidate)
    assert best is not None
    return best[1]


EXCITATIONS = ('sine', 'multisine', 'fourier')


def make_excitation(kind: str, amplitude: float, omega: float, base_omega: float = 2 * math.pi / 5,
                    harmonics: int = 5, max_velocity: float | None = None, max_acceleration: float | None = None,
                    design_seed: int = 0, offset: float = 0.0) -> SumOfSines:
    """The excitation named `kind`: the sine a sin(omega t), or a multisine / Fourier series held to the sine's
    envelope (|q| <= a, |q'| <= a omega, |q''| <= a omega^2) unless velocity / acceleration limits are given."""
    limits = MotionLimits(amplitude, max_velocity or amplitude * omega, max_acceleration or amplitude * omega**2)
    if kind == 'sine':
        if amplitude * omega > limits.velocity * (1 + 1e-12) or amplitude * omega**2 > limits.acceleration * (
                1 + 1e-12):
            raise InputError(f'a sine of amplitude {amplitude:g} rad at {omega:g} rad/s exceeds the velocity or '
                             'acceleration limit; lower the amplitude or omega')
        return single_sine(amplitude, omega, offset)
    if kind == 'multisine':
        return multisine(base_omega, harmonics, limits, offset)
    if kind == 'fourier':
        return fourier_excitation(base_omega, harmonics, limits, offset, seed=design_seed)
    raise InputError(f'unknown excitation {kind!r}; choose one of {", ".join(EXCITATIONS)}')
