"""From a whole-arm record to the base-parameter regression y = W_b theta_b (ROS-free), as real logs need it.

The thesis filtered one joint's signals with a state-variable filter (eq. 3.12-3.17); for the arm the field's
practice (Gautier's IDIM-LS; notes: identification-anchors.md) is, in order:

1. zero-phase Butterworth low-pass of q at `cutoff` (irb_ident.signals.lowpass; default: the cut-off rule of
   irb_ident.signals.motion_cutoff, CUTOFF_FACTOR = 20x the bandwidth of q, the frequency below which 99 % of the
   position's power lies, at most 0.4x the rate), then qd and qdd by central differences of the filtered q
   (band-limited differentiation: no phase lag, noise above the cut-off removed);
2. W(q, qd, qdd) on every sample, reduced to the base columns (irb_model.regressor);
3. the time lag between torque and position (logs often stamp them a few ms apart): the integer shift d that
   minimises the least-squares residual of tau[k + d] on W[k], refined by a parabola through its neighbours, then
   tau resampled by d (linear interpolation) so both describe the same instants;
4. parallel decimation: the same zero-phase low-pass applied to every column of W_b and to tau, then both
   downsampled by the same factor (so the fit compares like with like), and the filters' edge samples dropped
   (EDGE_CYCLES periods of each cut-off);
5. rows of joints whose drives rest or reverse (|motor speed| < `rest_speed`, widened by one period of the
   parallel filter, which spreads what happens there) are dropped: sign(qd) is the sign of noise there, a drive
   sticks while it reverses, and a Coulomb column filled with either biases every estimate;
0. stale rows of q (a real log repeats a row now and then: the encoders were not read again) interpolated;
6. optionally, averaging over the excitation's periods before step 1 (a periodic excitation, noise / sqrt(K)).

Before all of it, ArmSignals.from_record refuses a record in which a joint is not excited: it did not move, or
its position spread is below MIN_MOTION_TO_NOISE times its sample noise (motion_to_noise): the condition number
does not see that, noise differentiated into qd and qdd fills the joint's columns (cond 53 for the IRB 140's
designed excitation with joint 3 at rest under 1 mrad of noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.ndimage
import scipy.signal

from irb_ident.signals import CUTOFF_FACTOR, lowpass, motion_cutoff
from irb_model.errors import InputError
from irb_model.regressor import BaseParameters
from irb_model.zero_phase import EDGE_CYCLES

MIN_MOTION_TO_NOISE = 10.0  # a joint whose position spread is below this many times its sample noise is not
# excited (ArmSignals.from_record; motion_to_noise)


class SignalError(InputError):
    """Signals that cannot be identified from (one line, says which and why)."""


@dataclass(frozen=True)
class ArmSignals:
    """A whole-arm record: uniform samples at `rate` [Hz], q [rad] and joint torques tau [N m] as (N, n)."""

    q: np.ndarray
    tau: np.ndarray
    rate: float
    joint_names: tuple[str, ...]

    @classmethod
    def from_record(cls, t: np.ndarray, q: np.ndarray, tau: np.ndarray, joint_names: tuple[str, ...],
                    segment: tuple[int | None, int | None] = (None, None)) -> ArmSignals:
        """Check a record (one sample per row, uniform stamps t [s]) and keep `segment` (start, stop indices)."""
        t, q, tau = (np.asarray(x, dtype=float) for x in (t, q, tau))
        n = len(joint_names)
        if q.ndim != 2 or q.shape[1] != n or tau.shape != q.shape or t.shape != (len(q),):
            raise SignalError(f'q and tau must be (N, {n}) and t (N,), got {q.shape}, {tau.shape}, {t.shape}')
        t, q, tau = t[slice(*segment)], q[slice(*segment)], tau[slice(*segment)]
        if len(t) < 100:
            raise SignalError(f'{len(t)} samples: identification needs at least 100')
        for name, array in (('t', t), ('q', q), ('tau', tau)):
            bad = np.flatnonzero(~np.all(np.isfinite(array.reshape(len(t), -1)), axis=1))
            if bad.size:
                raise SignalError(f'{name} is not finite at sample {bad[0]} ({bad.size} samples)')
        steps = np.diff(t)
        step = float(np.median(steps))
        if not step > 0 or np.any(np.abs(steps - step) > 0.5 * step):
            worst = int(np.argmax(np.abs(steps - step)))
            raise SignalError(f'samples are not uniform in time: step {steps[worst]:.6g} s at sample {worst} '
                              f'against the median {step:.6g} s (gaps or repeated stamps; resample first)')
        resting = [name for name, column in zip(joint_names, q.T, strict=True) if np.ptp(column) < 1e-6]
        if resting:
            raise SignalError(f'{", ".join(resting)} did not move (range < 1e-6 rad): nothing to identify '
                              'their dynamics from (excite every joint)')
        ratio = motion_to_noise(q)
        if np.any(ratio < MIN_MOTION_TO_NOISE):
            spread, noise = np.std(q, axis=0), sample_noise(q)
            quiet = [f'{name} (spread {1e3 * spread[j]:.3g} mrad, noise {1e3 * noise[j]:.3g} mrad)'
                     for j, name in enumerate(joint_names) if ratio[j] < MIN_MOTION_TO_NOISE]
            verb = 'moves' if len(quiet) == 1 else 'move'
            raise SignalError(f'{", ".join(quiet)} {verb} only by its noise: position spread below '
                              f'{MIN_MOTION_TO_NOISE:g}x the sample noise, not excited, nothing to identify its '
                              'dynamics from (excite every joint)')
        return cls(q, tau, 1.0 / step, tuple(joint_names))

    def __len__(self) -> int:
        return len(self.q)

    def averaged(self, period_samples: int) -> ArmSignals:
        """The mean over the whole periods of a periodic excitation (period in samples)."""
        periods = len(self) // period_samples
        if period_samples < 10 or periods < 2:
            raise SignalError(f'averaging needs at least 2 periods of >= 10 samples, got {periods} of {period_samples}')
        shape = (periods, period_samples, -1)
        used = periods * period_samples
        return ArmSignals(self.q[:used].reshape(shape).mean(axis=0), self.tau[:used].reshape(shape).mean(axis=0),
                          self.rate, self.joint_names)


@dataclass(frozen=True)
class ProcessingOptions:
    """cutoff_hz: low-pass of q before differentiation (None: 20x the bandwidth of q, at most 0.4 x rate: step 1);
    rate_hz: rate after parallel decimation (None: the lower of the record's and 5 x the cut-off... see
    `decimation`); rest_speed: drives slower than this [rad/s, joint side] drop their rows; lag_s: the torque's
    delay behind q (None: estimated within +-max_lag_s; 0: none); period_s: average over periods of this length
    first (None: no averaging)."""

    cutoff_hz: float | None = None
    rate_hz: float | None = None
    rest_speed: float = 0.02
    lag_s: float | None = None
    max_lag_s: float = 0.02
    period_s: float | None = None
    order: int = 4
    parallel_ratio: float = 0.5
    drop_resting: bool = True

    def __post_init__(self) -> None:
        for name in ('cutoff_hz', 'rate_hz', 'period_s'):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise SignalError(f'{name} must be a finite number > 0, got {value!r}')
        if self.lag_s is not None and not math.isfinite(self.lag_s):
            raise SignalError(f'lag_s must be finite, got {self.lag_s!r}')
        if not (math.isfinite(self.rest_speed) and self.rest_speed >= 0):
            raise SignalError(f'rest_speed must be >= 0 rad/s, got {self.rest_speed!r}')
        if not (math.isfinite(self.max_lag_s) and self.max_lag_s >= 0):
            raise SignalError(f'max_lag_s must be >= 0 s, got {self.max_lag_s!r}')


@dataclass(frozen=True)
class Regression:
    """y = W_b theta_b over the kept rows: rows of sample k are its joints' equations (joint[r] says which);
    t [s] per row, at `rate` [Hz]; `cutoff` [Hz] and `lag` [s] as used."""

    w: np.ndarray
    y: np.ndarray
    joint: np.ndarray
    t: np.ndarray
    rate: float
    cutoff: float
    lag: float
    dropped_resting: int
    base: BaseParameters
    resting: np.ndarray | None = None  # per row: a drive rests or reverses there (rows kept with drop_resting off)

    def rows_of(self, joint: int) -> np.ndarray:
        return np.flatnonzero(self.joint == joint)

    def select(self, mask: np.ndarray) -> Regression:
        return Regression(self.w[mask], self.y[mask], self.joint[mask], self.t[mask], self.rate, self.cutoff,
                          self.lag, self.dropped_resting, self.base,
                          None if self.resting is None else self.resting[mask])


def refresh_stale(q: np.ndarray) -> tuple[np.ndarray, int]:
    """q with stale rows (identical in every joint to the row before: the encoders were not read again, a few
    percent of a real log) replaced by linear interpolation between the fresh rows around them; and their
    number. A resting arm repeats its rows too, and interpolating between equal rows leaves them as they are."""
    stale = np.zeros(len(q), bool)
    stale[1:] = np.all(q[1:] == q[:-1], axis=1)
    if not stale.any():
        return q, 0
    index = np.arange(len(q))
    fresh = ~stale
    repaired = np.column_stack([np.interp(index, index[fresh], column[fresh]) for column in q.T])
    moving = int(np.count_nonzero(np.any(repaired[stale] != q[stale], axis=1)))
    return repaired, moving


def sample_noise(q: np.ndarray) -> np.ndarray:
    """Per column, the standard deviation of white noise on q, from the second differences of q with stale rows
    refreshed (refresh_stale): for white noise sigma, d2 = q[k+1] - 2 q[k] + q[k-1] has variance 6 sigma^2, while
    smooth motion adds only qdd / rate^2 (1e-6 rad at 1 kHz and 1 rad/s^2)."""
    fresh = refresh_stale(np.asarray(q, dtype=float))[0]
    second = np.diff(fresh, n=2, axis=0)
    return np.sqrt(np.mean(second**2, axis=0) / 6.0)


def motion_to_noise(q: np.ndarray) -> np.ndarray:
    """Per column, the position's standard deviation over its sample noise (sample_noise): about 1 for a joint
    that moves only by its noise; excited joints have far more (the TX40 record 3.9e4 to 1.7e5, the IRB 140's
    designed excitation under 1 mrad of noise 680 to 1320). MIN_MOTION_TO_NOISE (10) is where the motion's
    variance is 100x the noise's."""
    noise = sample_noise(q)
    spread = np.std(np.asarray(q, dtype=float), axis=0)
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(noise > 0, spread / np.where(noise > 0, noise, 1.0), np.inf)


def derivatives(q: np.ndarray, rate: float, cutoff: float, order: int = 4) -> tuple[np.ndarray, ...]:
    """(q, qd, qdd) band-limited: zero-phase low-pass of q, then central differences."""
    smooth = lowpass(q, cutoff, rate, order)
    qd = np.gradient(smooth, 1.0 / rate, axis=0)
    return smooth, qd, np.gradient(qd, 1.0 / rate, axis=0)


def estimate_lag(w: np.ndarray, tau: np.ndarray, rate: float, max_lag_s: float, usable: np.ndarray | None = None,
                 stride: int = 1, edge: int = 0) -> float:
    """The delay d [s] of tau behind W (tau[k] belongs to W[k - d]) within +-max_lag_s: the integer shift with the
    least residual of the least-squares fit of tau[k + d] on W[k], refined to a fraction of a sample by a parabola
    through its neighbours. w is (N, n, b), tau (N, n); `usable` (N, n) marks the equations to fit (default all),
    every `stride`-th sample enters, `edge` samples at each end stay out."""
    samples, n = tau.shape
    reach = int(math.ceil(max_lag_s * rate))
    if reach == 0:
        return 0.0
    rows = np.arange(reach + edge, samples - reach - edge, stride)
    if len(rows) < 10:
        raise SignalError(f'{samples} samples are too few to search a lag of +-{max_lag_s} s')
    chosen = np.ones((len(rows), n), bool) if usable is None else usable[rows]
    matrix = w[rows][chosen]
    scale = np.linalg.norm(matrix, axis=0)
    q_factor, _ = np.linalg.qr(matrix / np.where(scale > 0, scale, 1.0))
    shifts = np.arange(-reach, reach + 1)
    residual = np.empty(len(shifts))
    for i, shift in enumerate(shifts):
        y = tau[rows + shift][chosen]
        residual[i] = y @ y - np.sum((q_factor.T @ y) ** 2)
    best = int(np.argmin(residual))
    fraction = 0.0
    if 0 < best < len(shifts) - 1:
        left, middle, right = residual[best - 1:best + 2]
        curvature = left - 2 * middle + right
        if curvature > 0:
            fraction = 0.5 * (left - right) / curvature
    return float((shifts[best] + fraction) / rate)


def shift(x: np.ndarray, samples: float) -> np.ndarray:
    """x advanced by `samples` (x[k + s], linear interpolation between samples, edges held)."""
    index = np.arange(len(x), dtype=float)
    return np.column_stack([np.interp(index + samples, index, column) for column in x.T])


def decimation(rate: float, cutoff: float, wanted: float | None) -> int:
    """The downsampling factor: to `wanted` Hz if given, else to about 5 x the cut-off (the filtered signals
    hold nothing above it); at least 1."""
    target = wanted if wanted is not None else 5.0 * cutoff
    return max(1, int(round(rate / target)) if wanted is not None else int(rate // target))


def regression(signals: ArmSignals, base: BaseParameters, options: ProcessingOptions | None = None) -> Regression:
    """Steps 1-6 of the module docstring."""
    options = options or ProcessingOptions()
    standard = base.standard
    if tuple(standard.arm.joint_names) != signals.joint_names:
        raise SignalError(f'the record has joints {", ".join(signals.joint_names)}, the model '
                          f'{", ".join(standard.arm.joint_names)}')
    if options.period_s is not None:
        signals = signals.averaged(int(round(options.period_s * signals.rate)))
    rate, n = signals.rate, len(signals.joint_names)
    positions, stale = refresh_stale(signals.q)
    cutoff = options.cutoff_hz or motion_cutoff(positions, 1.0 / rate, CUTOFF_FACTOR, window=True)
    if cutoff >= 0.5 * rate:
        raise SignalError(f'cutoff {cutoff:g} Hz must be below half the sampling rate ({rate / 2:g} Hz)')
    q, qd, qdd = derivatives(positions, rate, cutoff, options.order)
    w = base.columns(standard.regressor(q, qd, qdd)).reshape(len(q), n, -1)
    tau = signals.tau
    factor = decimation(rate, cutoff, options.rate_hz)
    out_rate = rate / factor
    parallel = min(options.parallel_ratio * cutoff, 0.4 * out_rate)
    # a drive at rest (or reversing, where it sticks) makes its joints' rows unusable for one period of the
    # parallel filter around it: the filter spreads the unmodelled torque over that span
    speed = qd @ standard.arm.drives.coupling.T  # motor speeds, joint-equivalent [rad/s]
    driven = np.abs(standard.arm.drives.coupling) > 0  # driven[i, j]: motor i moves joint j
    slow = np.column_stack([np.min(np.abs(speed[:, driven[:, j]]), axis=1) < options.rest_speed for j in range(n)])
    spread = int(math.ceil(rate / parallel))
    usable = ~scipy.ndimage.binary_dilation(slow, structure=np.ones((2 * spread + 1, 1), bool))
    if options.lag_s is None:
        lag = estimate_lag(w, lowpass(tau, cutoff, rate, options.order), rate, options.max_lag_s, usable,
                           stride=max(1, int(rate // 500)), edge=int(math.ceil(EDGE_CYCLES * rate / cutoff)))
    else:
        lag = options.lag_s
    if lag != 0.0:
        tau = shift(tau, lag * rate)
    w_filtered = lowpass(w.reshape(len(q), -1), parallel, rate, options.order).reshape(w.shape)
    tau_filtered = lowpass(tau, parallel, rate, options.order)
    edge = int(math.ceil(EDGE_CYCLES * rate * (1.0 / cutoff + 1.0 / parallel) + abs(lag) * rate))
    keep = np.arange(edge, len(q) - edge, factor)
    if len(keep) < 10:
        raise SignalError(f'{len(q)} samples leave {len(keep)} after the filters\' edges: record longer')
    resting = ~usable[keep].ravel()
    moving = ~resting if options.drop_resting else np.ones(len(keep) * n, bool)
    times = np.repeat(keep / rate, n)
    joints = np.tile(np.arange(n), len(keep))
    result = Regression(w_filtered[keep].reshape(len(keep) * n, -1), tau_filtered[keep].ravel(), joints, times,
                        out_rate, cutoff, lag, int(np.count_nonzero(~moving)), base, resting)
    return result.select(moving)
