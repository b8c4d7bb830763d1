"""From a whole-arm record to the base-parameter regression y = W_b theta_b (ROS-free), as real logs need it.

The thesis filtered one joint's signals with a state-variable filter (eq. 3.12-3.17); for the arm the field's
practice (Gautier's IDIM-LS; notes: identification-anchors.md) is, in order:

1. zero-phase Butterworth low-pass of q at `cutoff` (irb_ident.signals.lowpass; default: the cut-off rule of
   irb_ident.signals.motion_cutoff, CUTOFF_FACTOR = 20x the bandwidth of q, the frequency below which 99 % of the
   position's power lies, at most 0.4x the rate), then qd and qdd by fourth-order central differences of the
   filtered q (band-limited differentiation: no phase lag, noise above the cut-off removed);
2. W(q, qd, qdd) on every sample, reduced to the base columns (irb_model.regressor);
3. the time lag between torque and position (logs often stamp them a few ms apart): the integer shift d that
   minimises the least-squares residual of tau[k + d] on W[k], refined by a parabola through its neighbours, then
   tau resampled by d (linear interpolation) so both describe the same instants;
4. parallel decimation: tau low-passed at the cut-off as q was, then the same zero-phase low-pass applied to
   every column of W_b and to tau, both downsampled by the same factor (so the fit compares like with like: the
   terms linear in the motion pass the same filters on both sides, whatever the motion's spectrum, a servo's
   jerks included), and the filters' edge samples dropped (EDGE_CYCLES periods of each cut-off);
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

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.ndimage
import scipy.signal

from irb_bags.resample import resample
from irb_ident.signals import CUTOFF_FACTOR, lowpass, motion_cutoff
from irb_model.errors import InputError
from irb_model.regressor import BaseParameters
from irb_model.zero_phase import EDGE_CYCLES, central_differences

MIN_MOTION_TO_NOISE = 10.0  # a joint whose position spread is below this many times its sample noise is not
# excited (ArmSignals.from_record; motion_to_noise)
VELOCITY_SOURCES = ('auto', 'logged', 'differentiated')  # where qd comes from (logged_velocity)
LOGGED_AGREEMENT = 0.2  # a logged velocity further than this (relative RMS, in band) from the differentiated one
# is not the position's velocity (a unit, a sign, another joint's): refused
METRIC_BAND_HZ = 20.0  # held-out errors are reported at this bandwidth by default (ProcessingOptions.metric_band_hz):
# above an excitation's harmonics and a controller's loop, where a rigid model is used, and the same for every
# cut-off, estimator and tool (FIGAROH's figures are at 100 Hz: pass that to compare with them)
STUCK_SHARE = 0.9  # a torque channel equal to its previous sample this often is dead or stuck (dead_channels)


class SignalError(InputError):
    """Signals that cannot be identified from (one line, says which and why)."""


@dataclass(frozen=True)
class ArmSignals:
    """A whole-arm record: uniform samples at `rate` [Hz], q [rad] and joint torques tau [N m] as (N, n); `qd` the
    logged velocity [rad/s] where the log has one; `breaks` the samples where a new uniform segment begins (a gap
    of the log split it there: nothing is filtered or differentiated across one); `dead` the joints whose torque
    channel is dead or stuck (their rows are left out); `notes` what was done to the log (for the report)."""

    q: np.ndarray
    tau: np.ndarray
    rate: float
    joint_names: tuple[str, ...]
    qd: np.ndarray | None = None
    breaks: tuple[int, ...] = ()
    dead: tuple[int, ...] = ()
    notes: tuple[str, ...] = ()

    @classmethod
    def from_record(cls, t: np.ndarray, q: np.ndarray, tau: np.ndarray, joint_names: tuple[str, ...],
                    segment: tuple[int | None, int | None] = (None, None),
                    qd: np.ndarray | None = None) -> ArmSignals:
        """Check a record (one sample per row, stamps t [s]) and keep `segment` (start, stop indices); stamps that
        are not uniform are resampled (irb_bags.resample: gaps split the record into segments), a dead or stuck
        torque channel is found (dead_channels)."""
        t, q, tau = (np.asarray(x, dtype=float) for x in (t, q, tau))
        n = len(joint_names)
        if q.ndim != 2 or q.shape[1] != n or tau.shape != q.shape or t.shape != (len(q),):
            raise SignalError(f'q and tau must be (N, {n}) and t (N,), got {q.shape}, {tau.shape}, {t.shape}')
        if qd is not None:
            qd = np.asarray(qd, dtype=float)
            if qd.shape != q.shape or not np.all(np.isfinite(qd)):
                qd = None  # no usable logged velocity (ROS messages may carry none): differentiated instead
        t, q, tau = t[slice(*segment)], q[slice(*segment)], tau[slice(*segment)]
        qd = None if qd is None else qd[slice(*segment)]
        if len(t) < 100:
            raise SignalError(f'{len(t)} samples: identification needs at least 100')
        for name, array in (('t', t), ('q', q), ('tau', tau)):
            bad = np.flatnonzero(~np.all(np.isfinite(array.reshape(len(t), -1)), axis=1))
            if bad.size:
                raise SignalError(f'{name} is not finite at sample {bad[0]} ({bad.size} samples)')
        try:
            timing, segments = resample(t, [q, tau] if qd is None else [q, tau, qd], smooth=(True, False, True))
        except InputError as error:
            raise SignalError(str(error)) from None
        notes = [] if timing.uniform else [timing.summary() + ' (q and qd by local quadratic fits, tau linearly)']
        step = timing.step
        q, tau = (np.concatenate([piece.columns[i] for piece in segments]) for i in (0, 1))
        if qd is not None:
            qd = np.concatenate([piece.columns[2] for piece in segments])
        breaks = tuple(int(b) for b in np.cumsum([len(piece.t) for piece in segments])[:-1])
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
        dead = dead_channels(tau)
        if len(dead) == n:
            raise SignalError('every torque channel is dead or stuck (constant torque): nothing to identify from')
        if dead:
            notes.append(f'torque of {", ".join(joint_names[j] for j in dead)} dead or stuck (constant for more than '
                         f'{100 * STUCK_SHARE:.0f} % of the samples): its rows left out')
        return cls(q, tau, 1.0 / step, tuple(joint_names), qd, breaks, dead, tuple(notes))

    def __len__(self) -> int:
        return len(self.q)

    def part(self, start: int, stop: int) -> ArmSignals:
        """Samples start..stop-1, with the breaks inside them."""
        return ArmSignals(self.q[start:stop], self.tau[start:stop], self.rate, self.joint_names,
                          None if self.qd is None else self.qd[start:stop],
                          tuple(b - start for b in self.breaks if start < b < stop), self.dead, self.notes)

    def without(self, start: int, stop: int) -> ArmSignals:
        """The record with samples start..stop-1 taken out and a break where they were (nothing is filtered or
        differentiated across it): the training part of a time fold."""
        removed = stop - start
        breaks = {b if b < start else b - removed for b in self.breaks if not start < b < stop}
        if 0 < start < len(self) - removed:
            breaks.add(start)
        keep = np.r_[0:start, stop:len(self)]
        return ArmSignals(self.q[keep], self.tau[keep], self.rate, self.joint_names,
                          None if self.qd is None else self.qd[keep], tuple(sorted(breaks)), self.dead, self.notes)

    def pieces(self) -> list[tuple[int, ArmSignals]]:
        """(first sample, uniform segment) for each segment between the breaks."""
        edges = [0, *self.breaks, len(self)]
        return [(a, self.part(a, b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]

    def averaged(self, period_samples: int) -> ArmSignals:
        """The mean over the whole periods of a periodic excitation (period in samples)."""
        periods = len(self) // period_samples
        if self.breaks:
            raise SignalError('averaging over periods needs one uninterrupted record; the log has gaps')
        if period_samples < 10 or periods < 2:
            raise SignalError(f'averaging needs at least 2 periods of >= 10 samples, got {periods} of {period_samples}')
        shape = (periods, period_samples, -1)
        used = periods * period_samples
        qd = None if self.qd is None else self.qd[:used].reshape(shape).mean(axis=0)
        return ArmSignals(self.q[:used].reshape(shape).mean(axis=0), self.tau[:used].reshape(shape).mean(axis=0),
                          self.rate, self.joint_names, qd, (), self.dead, self.notes)


@dataclass(frozen=True)
class ProcessingOptions:
    """cutoff_hz: low-pass of q before differentiation (None: 20x the bandwidth of q, at most 0.4 x rate: step 1);
    rate_hz: rate after parallel decimation (None: the lower of the record's and 5 x the cut-off... see
    `decimation`); rest_speed: drives slower than this [rad/s, joint side] drop their rows; lag_s: the torque's
    delay behind q (None: estimated within +-max_lag_s; 0: none); period_s: average over periods of this length
    first (None: no averaging); metric_band_hz: the bandwidth held-out errors are reported at (METRIC_BAND_HZ,
    irb_ident.arm.identify.validation_options), whatever the cut-off."""

    cutoff_hz: float | None = None  # (velocity: 'auto', 'logged' or 'differentiated', see logged_velocity)
    rate_hz: float | None = None
    rest_speed: float = 0.02
    lag_s: float | None = None
    max_lag_s: float = 0.02
    period_s: float | None = None
    order: int = 4
    parallel_ratio: float = 0.5
    drop_resting: bool = True
    velocity: str = 'auto'
    metric_band_hz: float = METRIC_BAND_HZ

    def __post_init__(self) -> None:
        if self.velocity not in VELOCITY_SOURCES:
            raise SignalError(f'velocity must be one of {", ".join(VELOCITY_SOURCES)}, got {self.velocity!r}')
        if not (math.isfinite(self.metric_band_hz) and self.metric_band_hz > 0):
            raise SignalError(f'metric_band_hz must be a finite number > 0 Hz, got {self.metric_band_hz!r}')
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
    velocity: str = 'differentiated'  # where qd came from: 'logged' or 'differentiated'
    band: float = math.nan  # Hz: the parallel filter's cut-off, the band y and W are compared in

    def rows_of(self, joint: int) -> np.ndarray:
        return np.flatnonzero(self.joint == joint)

    def select(self, mask: np.ndarray) -> Regression:
        return Regression(self.w[mask], self.y[mask], self.joint[mask], self.t[mask], self.rate, self.cutoff,
                          self.lag, self.dropped_resting, self.base,
                          None if self.resting is None else self.resting[mask], self.velocity, self.band)

    @staticmethod
    def joined(parts: list[Regression]) -> Regression:
        """The rows of several segments' regressions (same cut-off, lag and rate) as one."""
        first = parts[0]
        resting = None if any(p.resting is None for p in parts) else np.concatenate([p.resting for p in parts])
        return Regression(np.concatenate([p.w for p in parts]), np.concatenate([p.y for p in parts]),
                          np.concatenate([p.joint for p in parts]), np.concatenate([p.t for p in parts]), first.rate,
                          first.cutoff, first.lag, sum(p.dropped_resting for p in parts), first.base, resting,
                          first.velocity, first.band)


def dead_channels(tau: np.ndarray) -> tuple[int, ...]:
    """The joints whose torque is dead or stuck: the same value (zero, or stuck at another) in more than
    STUCK_SHARE of consecutive samples. A live channel changes from sample to sample by its noise at least; a
    logger's quantisation repeats values now and then, far less often."""
    tau = np.asarray(tau, dtype=float)
    unchanged = np.mean(np.diff(tau, axis=0) == 0.0, axis=0)
    return tuple(int(j) for j in np.flatnonzero(unchanged > STUCK_SHARE))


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
    """(q, qd, qdd) band-limited: zero-phase low-pass of q, then fourth-order central differences
    (irb_model.zero_phase.central_differences)."""
    smooth = lowpass(q, cutoff, rate, order)
    return smooth, *central_differences(smooth, 1.0 / rate)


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


def logged_velocity(logged: np.ndarray, q: np.ndarray, differentiated: np.ndarray, rate: float, cutoff: float,
                    options: ProcessingOptions) -> tuple[np.ndarray | None, str]:
    """The logged velocity as the regression's qd, or (None, why not). It is low-passed at the cut-off like q and
    delayed or advanced to the position's time (the integer shift within +-max_lag_s that best matches the
    differentiated velocity, refined by a parabola: a drive's velocity estimate often lags). Refused when it
    disagrees with the differentiated position by more than LOGGED_AGREEMENT (relative RMS) on a joint: a unit, a
    sign or another joint's column. With options.velocity 'auto' it is used only where it is the quieter route:
    white noise sigma_q on q differentiated up to the cut-off f_c puts sigma_q 2 pi f_c / sqrt(3) (in the
    share of the band kept) into qd, white noise sigma_v on a logged qd puts sigma_v there; sigma_q and sigma_v
    from second differences (sample_noise)."""
    smooth = lowpass(logged, cutoff, rate, options.order)
    reach = int(math.ceil(options.max_lag_s * rate))
    edge = int(math.ceil(EDGE_CYCLES * rate / cutoff)) + reach
    inner = slice(edge, len(q) - edge)
    if inner.stop - inner.start < 10:
        return None, 'the record is too short to compare the logged velocity with the position'
    target = differentiated[inner]
    errors = [float(np.sum((smooth[edge + d:len(q) - edge + d] - target) ** 2)) for d in range(-reach, reach + 1)]
    best = int(np.argmin(errors))
    fraction = 0.0
    if 0 < best < len(errors) - 1:
        left, middle, right = errors[best - 1:best + 2]
        if left - 2 * middle + right > 0:
            fraction = 0.5 * (left - right) / (left - 2 * middle + right)
    aligned = shift(smooth, best - reach + fraction) if (best - reach + fraction) != 0.0 else smooth
    scale = np.sqrt(np.mean(target**2, axis=0))
    disagreement = np.sqrt(np.mean((aligned[inner] - target) ** 2, axis=0)) / np.where(scale > 0, scale, 1.0)
    if np.any(disagreement > LOGGED_AGREEMENT):
        j = int(np.argmax(disagreement))
        return None, (f'the logged velocity of joint {j + 1} is {100 * disagreement[j]:.0f} % (RMS) away from the '
                      'differentiated position: not its velocity (unit, sign or column?); differentiated instead')
    if options.velocity == 'auto':
        position_noise = sample_noise(q) * 2.0 * math.pi * cutoff / math.sqrt(3.0)
        if np.any(sample_noise(logged) > position_noise):
            return None, 'the differentiated position is the quieter velocity'
    return aligned, ''


def regression(signals: ArmSignals, base: BaseParameters, options: ProcessingOptions | None = None) -> Regression:
    """Steps 1-6 of the module docstring, on each uniform segment of `signals` (the cut-off and lag chosen on the
    longest, a segment too short for the filters' edges left out); the rows of dead torque channels left out."""
    options = options or ProcessingOptions()
    standard = base.standard
    if tuple(standard.arm.joint_names) != signals.joint_names:
        raise SignalError(f'the record has joints {", ".join(signals.joint_names)}, the model '
                          f'{", ".join(standard.arm.joint_names)}')
    if options.period_s is not None:
        signals = signals.averaged(int(round(options.period_s * signals.rate)))
    if signals.breaks:
        pieces = signals.pieces()
        longest = max(range(len(pieces)), key=lambda i: len(pieces[i][1]))
        decided = _segment_regression(pieces[longest][1], base, options)
        fixed = dataclasses.replace(options, cutoff_hz=decided.cutoff, lag_s=decided.lag)
        parts = []
        for i, (start, piece) in enumerate(pieces):
            try:
                part = decided if i == longest else _segment_regression(piece, base, fixed)
            except SignalError:
                continue  # shorter than the filters' edges: no row
            parts.append(dataclasses.replace(part, t=part.t + start / signals.rate))
        result = Regression.joined(parts)
    else:
        result = _segment_regression(signals, base, options)
    if signals.dead:
        result = result.select(~np.isin(result.joint, signals.dead))
    return result


def _segment_regression(signals: ArmSignals, base: BaseParameters, options: ProcessingOptions) -> Regression:
    """Steps 1-5 on one uniform segment."""
    standard = base.standard
    rate, n = signals.rate, len(signals.joint_names)
    positions, stale = refresh_stale(signals.q)
    cutoff = options.cutoff_hz or motion_cutoff(positions, 1.0 / rate, CUTOFF_FACTOR, window=True)
    if cutoff >= 0.5 * rate:
        raise SignalError(f'cutoff {cutoff:g} Hz must be below half the sampling rate ({rate / 2:g} Hz)')
    q, qd, qdd = derivatives(positions, rate, cutoff, options.order)
    velocity = 'differentiated'
    if signals.qd is not None and options.velocity != 'differentiated':
        logged, why_not = logged_velocity(signals.qd, positions, qd, rate, cutoff, options)
        if logged is not None:
            qd, qdd, velocity = logged, central_differences(logged, 1.0 / rate)[0], 'logged'
        elif options.velocity == 'logged':
            raise SignalError(why_not)
    elif options.velocity == 'logged':
        raise SignalError('velocity logged: the record has no logged velocity')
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
    # tau through the same filters as W's q (the cut-off, then the parallel filter): the terms linear in the
    # motion (inertia, viscous friction) then match exactly whatever the motion's spectrum; with the parallel
    # filter alone a servo's jerks left 8-19 % of held-out error to the true model itself (parallel at the cut-off)
    w_filtered = lowpass(w.reshape(len(q), -1), parallel, rate, options.order).reshape(w.shape)
    tau_filtered = lowpass(lowpass(tau, cutoff, rate, options.order), parallel, rate, options.order)
    edge = int(math.ceil(EDGE_CYCLES * rate * (1.0 / cutoff + 1.0 / parallel) + abs(lag) * rate))
    keep = np.arange(edge, len(q) - edge, factor)
    if len(keep) < 10:
        raise SignalError(f'{len(q)} samples leave {len(keep)} after the filters\' edges: record longer')
    resting = ~usable[keep].ravel()
    moving = ~resting if options.drop_resting else np.ones(len(keep) * n, bool)
    times = np.repeat(keep / rate, n)
    joints = np.tile(np.arange(n), len(keep))
    result = Regression(w_filtered[keep].reshape(len(keep) * n, -1), tau_filtered[keep].ravel(), joints, times,
                        out_rate, cutoff, lag, int(np.count_nonzero(~moving)), base, resting, velocity, parallel)
    return result.select(moving)
