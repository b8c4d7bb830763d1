"""The controller's motor-torque log merged into a joint log (ROS-free): the real-robot identification workflow.

An ABB controller streams joint positions over EGM but no torque; a RAPID background task logs the motor torque
test signals (irb_driver/config/rapid/TorqueLog.mod; irb-fake-egm writes the same file) as CSV rows
`time, joint, torque`
on the controller's clock. The joint log (a bag recorded from egm_driver_node's /joint_states) runs on the PC's
clock. The two clocks differ by an unknown offset, found here by cross-correlation:

- the torque the robot's model predicts along the joint log, tau_m(t) = ID(q, q', q'') with q' and q'' from
  the positions by a zero-phase filter (Butterworth forwards and backwards) and central differences: the
  driver's own velocity estimate lags (a 20 Hz low-pass lags 8 ms, two samples at 250 Hz), and a lag in tau_m
  would become an error of the offset (the filter's edges left out, where the derivatives are wrong); and the
  logged torque, both resampled on the torque log's own uniform grid;
- at every lag, the correlation coefficient of the two over their overlap, averaged over the judged joints
  (lagged_correlation); the lag maximising r sqrt(overlap) (below), refined to a fraction of a sample by a
  parabola through the peak and its neighbours; the same for the logged torque through the positions' low-pass
  (the model's band), and the one that correlates better gives the lag and the coefficient judged: a servo's
  jerks after late answers, ripple and noise above the band had lowered a matching log's full-band coefficient
  to 0.24.

The model need not be right (it is what identification will correct): a nominal model's torque has the shape of
the true one (gravity and inertia move with the path), which is all the correlation needs; a load the model does
not know shifts the peak, though (an unknown 5 kg load on the IRB 140: 30 ms on the test's multi-sine). The merged
bag holds
/joint_states of the overlap of the two logs, efforts interpolated from the torque log at the joint log's stamps.

What is refused (BagError, one line), because a wrong log would reach a model and a controller:
- a gap: a step of the torque log longer than `max_gap` (MAX_GAP, 50 ms). Linear interpolation across a gap g
  errs by up to (pi f g)^2 / 2 of a component at f: 0.3 % at the 0.5 Hz of a designed excitation's top harmonic,
  5 % at 2 Hz at 50 ms; across the 4 s hole of a stalled log it invented torques 63 N m off. Split the log;
- a (time, joint) given twice (both lines named) and times going back (a restarted log in the same file);
- an alignment whose correlation is below `min_correlation` (0.5). The correlation is a true coefficient: at
  every lag the Pearson correlation of the two signals over their overlap at that lag (sums over the overlap from
  cumulative sums, the cross term by FFT), averaged over the judged joints, in [-1, 1]; only lags where the logs
  overlap by at least `min_overlap` (MIN_OVERLAP, 4 s: a few cycles of the slowest harmonics, so that an
  unrelated log cannot correlate by chance over a short edge) compete, and the lag is the one of the largest
  r sqrt(overlap) (the correlation's significance: a periodic excitation correlates as well one period off, over
  a shorter overlap). A log longer, shorter or partly overlapping the joint log aligns; the overlap is reported;
- a gain outside GAIN_BAND (1/MAX_SCALE .. MAX_SCALE, 0.25 .. 4; irb_model.torque_scale, whose band the check of an
  arm model against the controller's uses too): per joint, the least-squares gain g = <m, l> / <m, m> of
  the logged torque l on the model's torque m over the overlap (the filter's edges left out). Model errors move
  g by what the model misses: the real TX40 against its URDF without friction gives 2.05, 1.08, 1.33 on joints
  1-3; an IRB 140 with links 30 % heavier and a 5 kg load (83 % of its rated payload) unknown to the model gives
  1.22, 1.62, 2.41, 1.46, 0.84, 2.59 (the wrist carries the load). A unit or side error is a factor 10 or more
  (N cm or percent: 0.01, mN m: 0.001, the motor side: the gear ratio, 30-150). The band keeps 1.5x above the
  largest model error measured and 2.5x below the smallest unit factor. `accept_gain` merges such a log anyway
  (the gains are reported).
A joint is judged (correlation, gain) only where the model's torque RMS along the log is at least MODEL_SHARE
(2 %, irb_model.torque_scale) of its effort limit: a URDF without friction predicts next to nothing on a wrist
(TX40: 0.4, 0.2, 0 %), where neither a shape nor a scale can be compared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from irb_bags.csv_import import CsvError, csv_rows
from irb_bags.errors import BagError
from irb_bags.offline import write_arm_bag
from irb_bags.read import read_arm_run
from irb_model.torque_scale import MAX_SCALE, MODEL_SHARE, scales
from irb_model.zero_phase import EDGE_CYCLES, central_differences


@dataclass(frozen=True)
class TorqueLog:
    """Times [s] (M, uniform-ish, the controller's clock) and torques [N m] (M x n) of `joints`."""

    t: np.ndarray
    torque: np.ndarray
    joints: tuple[str, ...]


MAX_GAP = 0.05  # s: the longest step of the torque log interpolated over (module docstring)
FRACTION_STEPS = 20  # the offset is refined on a grid of 1/20 of the torque log's step (_fraction)


def read_torque_log(path: str | Path, joints: tuple[str, ...], max_gap: float = MAX_GAP) -> TorqueLog:
    """The long CSV `time, joint, torque` of `joints`. CsvError (one line) for a missing file or column, a bad
    cell, a joint missing at some time, fewer than 2 times, a row repeating a (time, joint) already given (both
    lines named), times going back (a restarted log) and a step longer than `max_gap` [s] (a gap: interpolating
    across it would invent the torque)."""
    path = Path(path)
    rows = csv_rows(path)
    header = [cell.strip().lower() for cell in rows[0]] if rows else []
    if header[:3] != ['time', 'joint', 'torque']:
        raise CsvError(f'{path}: expected the columns time, joint, torque, got {", ".join(header) or "nothing"}')
    values: dict[float, dict[str, float]] = {}
    seen: dict[tuple[float, str], int] = {}  # (time, joint) -> its line
    first_line: dict[float, int] = {}
    last = -math.inf
    for k, row in enumerate(rows[1:], start=1):
        if not any(cell.strip() for cell in row):
            continue
        try:
            t, joint, torque = float(row[0]), row[1].strip(), float(row[2])
        except (ValueError, IndexError):
            raise CsvError(f'{path}: line {k + 1} is not time, joint, torque: {",".join(row)}') from None
        if not (np.isfinite(t) and np.isfinite(torque)):
            raise CsvError(f'{path}: line {k + 1} has a non-finite value')
        if t < last:
            raise CsvError(f'{path}: line {k + 1} goes back in time ({t:g} s after {last:g} s): a restarted log? '
                           'Give one run\'s log')
        if (t, joint) in seen:
            raise CsvError(f'{path}: lines {seen[t, joint]} and {k + 1} both give the torque of {joint} at {t:g} s '
                           '(a duplicated time row: remove one)')
        seen[t, joint] = k + 1
        first_line.setdefault(t, k + 1)
        last = t
        values.setdefault(t, {})[joint] = torque
    times = list(values)
    incomplete = next((t for t in times if any(j not in values[t] for j in joints)), None)
    if incomplete is not None:
        missing = [j for j in joints if j not in values[incomplete]]
        raise CsvError(f'{path}: no torque of {", ".join(missing)} at time {incomplete:g} s')
    if len(times) < 2:
        raise CsvError(f'{path}: {len(times)} time(s), a log needs at least 2')
    steps = np.diff(times)
    worst = int(np.argmax(steps))
    if steps[worst] > max_gap:
        raise CsvError(f'{path}: a gap of {steps[worst]:.4g} s after {times[worst]:g} s (line '
                       f'{first_line[times[worst + 1]]}; the log\'s step is {float(np.median(steps)):.4g} s): '
                       f'merge-torque interpolates over at most {max_gap:g} s; split the log at the gap')
    return TorqueLog(np.array(times), np.array([[values[t][j] for j in joints] for t in times]), joints)


MIN_OVERLAP = 4.0  # s: the shortest common stretch of the two logs an alignment may rest on (module docstring)
GAIN_BAND = (1.0 / MAX_SCALE, MAX_SCALE)  # accepted range of a joint's gain, logged / model torque (docstring)


@dataclass(frozen=True)
class Alignment:
    """t_joint = t_torque + offset [s]; at that offset: the correlation (mean over the judged joints of the
    correlation coefficient over the overlap, in [-1, 1]), the overlap [s], each joint's gain (logged torque /
    model torque by least squares over the overlap) and which joints are judged (MODEL_SHARE)."""

    offset: float
    correlation: float
    overlap: float
    gains: np.ndarray
    judged: np.ndarray


def _normalised(x: np.ndarray) -> np.ndarray:
    spread = x.std(axis=0)
    return (x - x.mean(axis=0)) / np.where(spread > 0, spread, 1.0)


def lagged_correlation(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every lag L = -(len(b) - 1) .. len(a) - 1 (a[k + L] ~ b[k]): the Pearson correlation coefficient of
    a and b over their overlap at that lag, per column and then averaged over the columns (a column constant
    over the overlap counts 0), and the overlap's length in samples. The overlap's sums come from cumulative sums,
    the cross term from an FFT correlation (scipy.signal.correlate)."""
    from scipy.signal import correlate

    na, nb = len(a), len(b)
    lags = np.arange(-(nb - 1), na)
    k0, k1 = np.maximum(0, -lags), np.minimum(nb, na - lags)  # b[k0:k1] overlaps a[k0 + L:k1 + L]
    m = (k1 - k0).astype(float)
    total = np.zeros(len(lags))
    for j in range(a.shape[1]):
        x, y = _normalised(a[:, j:j + 1])[:, 0], _normalised(b[:, j:j + 1])[:, 0]
        sx, sxx = np.concatenate([[0.0], np.cumsum(x)]), np.concatenate([[0.0], np.cumsum(x * x)])
        sy, syy = np.concatenate([[0.0], np.cumsum(y)]), np.concatenate([[0.0], np.cumsum(y * y)])
        a_sum, a_squares = sx[k1 + lags] - sx[k0 + lags], sxx[k1 + lags] - sxx[k0 + lags]
        b_sum, b_squares = sy[k1] - sy[k0], syy[k1] - syy[k0]
        cross = correlate(x, y, mode='full', method='fft')
        covariance = cross - a_sum * b_sum / m
        variance = (a_squares - a_sum**2 / m) * (b_squares - b_sum**2 / m)
        spread = variance > (1e-9 * m) ** 2
        total += np.where(spread, np.clip(covariance / np.sqrt(np.where(spread, variance, 1.0)), -1.0, 1.0), 0.0)
    return total / a.shape[1], (k1 - k0)


def align(t: np.ndarray, q: np.ndarray, arm: Any, log: TorqueLog, cutoff: float = 10.0,
          min_overlap: float = MIN_OVERLAP) -> Alignment:
    """The clock offset between the joint log (t, q) and the torque log, by the module docstring's method, among
    the offsets where the logs overlap by at least `min_overlap` [s]. The model's torque is used without the
    zero-phase filter's edges (EDGE_CYCLES periods of its cut-off at each end, where the derivatives are wrong:
    with them in, the correlation peaked 4 samples off when both logs ended together)."""
    from scipy.signal import butter, sosfiltfilt

    step = float(np.median(np.diff(log.t)))
    band = min(cutoff, 0.4 / step)
    grid = np.arange(t[0], t[-1], step)
    edge = int(math.ceil(EDGE_CYCLES / band / step))
    if len(grid) - 2 * edge < 16 or len(log.t) < 16:
        raise BagError('the logs are too short to align (fewer than 16 samples of the torque log\'s step)')
    longest = min((len(grid) - 2 * edge - 1) * step, log.t[-1] - log.t[0])
    if longest < min_overlap:
        raise BagError(f'the logs can overlap by {longest:.3g} s at most; the alignment needs {min_overlap:g} s of '
                       'common motion')
    positions = np.column_stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])])
    smooth = sosfiltfilt(butter(2, band, fs=1.0 / step, output='sos'), positions, axis=0)
    velocity, acceleration = central_differences(smooth, step)
    kept = slice(edge, len(grid) - edge)
    grid = grid[kept]
    predicted = np.array([arm.inverse_dynamics(a, b, c) for a, b, c in zip(positions[kept], velocity[kept],
                                                                                acceleration[kept], strict=True)])
    logged = np.column_stack([np.interp(np.arange(log.t[0], log.t[-1], step), log.t, log.torque[:, j])
                              for j in range(log.torque.shape[1])])
    judged = np.sqrt(np.mean(predicted**2, axis=0)) >= MODEL_SHARE * np.asarray(arm.limits['effort'], float)
    if not judged.any():
        raise BagError(f'the model predicts less than {MODEL_SHARE:.0%} of every joint\'s effort limit along the '
                       'joint log: no motion to align the torque log by (or a model without dynamics)')
    # the full-band log, and the log in the model's band (through the positions' zero-phase low-pass): a servo's
    # jerks after late answers, ripple and noise above the band lower the full-band coefficient of a log that
    # matches (0.24 measured, against 0.99 in the band); the one that correlates better gives the lag
    in_band = sosfiltfilt(butter(2, band, fs=1.0 / step, output='sos'), logged, axis=0)
    candidates = [_peak(*lagged_correlation(predicted[:, judged], series[:, judged]), min_overlap, step)
                  for series in (logged, in_band)]
    best = int(np.argmax([candidate[0] for candidate in candidates]))
    r, lag, _, overlap = candidates[best]
    # predicted starts at grid[0] on the PC's clock, logged at log.t[0] on the controller's: predicted[k + lag] ~
    # logged[k] means grid[0] + (k + lag) step = log.t[0] + k step + offset
    lag -= len(logged) - 1  # predicted[k + lag] ~ logged[k]
    refine = _fraction(predicted[:, judged], (logged, in_band)[best][:, judged], lag)
    offset = float(grid[0] + (lag + refine) * step - log.t[0])
    inside = (grid >= log.t[0] + offset) & (grid <= log.t[-1] + offset)
    measured = np.column_stack([np.interp(grid[inside] - offset, log.t, log.torque[:, j])
                                for j in range(log.torque.shape[1])])
    return Alignment(offset, r, overlap, scales(predicted[inside], measured), judged)


def _fraction(predicted: np.ndarray, logged: np.ndarray, lag: int, resolution: int = FRACTION_STEPS) -> float:
    """The fraction f in [-1, 1] of a sample that best refines the integer `lag` (predicted[k + lag + f] ~
    logged[k]): the mean correlation over the joints of predicted[k + lag] with logged at k - f (linear
    interpolation) on a grid of `resolution` steps a sample, refined by a parabola through the best and its
    neighbours. A parabola through the integer lags' correlations was biased by a tenth of a sample when the true
    offset lay between two samples (a torque logged at the cycle's middle) and the signals had sharp content."""
    k = np.arange(max(0, -lag) + 1, min(len(logged), len(predicted) - lag) - 1)
    if len(k) < 16:
        return 0.0
    fractions = np.linspace(-1.0, 1.0, 2 * resolution + 1)
    index = np.arange(len(logged), dtype=float)
    a = _normalised(predicted[k + lag])
    scores = np.array([np.mean(np.sum(a * _normalised(np.column_stack([np.interp(k - f, index, column)
                                                                       for column in logged.T])), axis=0))
                       for f in fractions])
    best = int(np.argmax(scores))
    if 0 < best < len(scores) - 1:
        left, middle, right = scores[best - 1:best + 2]
        curvature = left - 2 * middle + right
        if curvature < 0:
            return float(fractions[best] + 0.5 * (left - right) / curvature * (fractions[1] - fractions[0]))
    return float(fractions[best])


def _peak(correlation: np.ndarray, overlap: np.ndarray, min_overlap: float, step: float) -> tuple[float, int, float,
                                                                                           float]:
    """(r, index, refinement, overlap [s]) of the best lag. It is chosen by r sqrt(overlap), the correlation's
    significance (r sqrt(m) is about N(0, 1) for unrelated signals): at equal r the longer overlap wins, so a
    periodic excitation's logs, which correlate as well one period off over a shorter overlap, align at the full
    one; refined by a parabola through the peak and its neighbours."""
    score = np.where(overlap >= max(16, int(round(min_overlap / step))), correlation * np.sqrt(overlap), -np.inf)
    peak = int(np.argmax(score))
    refine = 0.0
    if 0 < peak < len(score) - 1 and np.all(np.isfinite(score[peak - 1:peak + 2])):
        left, middle, right = score[peak - 1], score[peak], score[peak + 1]
        curvature = left - 2 * middle + right
        refine = 0.5 * (left - right) / curvature if curvature < 0 else 0.0
    return float(correlation[peak]), peak, refine, float(overlap[peak] * step)


@dataclass(frozen=True)
class MergeReport:
    out: Path
    offset: float
    correlation: float
    samples: int
    dropped: int  # joint samples outside the torque log
    overlap: float = 0.0  # s: the joint log's span with efforts
    gains: tuple[float, ...] = ()  # per joint: logged / model torque (least squares over the overlap); NaN: not
    # judged (the model predicts less than MODEL_SHARE of the joint's effort limit)

    def summary(self) -> str:
        """One line for the command's output."""
        gains = ', '.join('-' if math.isnan(g) else f'{g:.3g}' for g in self.gains)
        return (f'wrote {self.out}: {self.samples} samples with efforts over {self.overlap:.3f} s (the torque log '
                f'is {self.offset:+.4f} s behind the joint log\'s clock, correlation {self.correlation:.3f}, '
                f'gains logged/model {gains}); {self.dropped} joint samples outside the torque log')


def merge_torque(bag: str | Path, torque_csv: str | Path, out: str | Path, arm: Any,
                 min_correlation: float = 0.5, max_gap: float = MAX_GAP, min_overlap: float = MIN_OVERLAP,
                 gain_band: tuple[float, float] = GAIN_BAND, accept_gain: bool = False) -> MergeReport:
    """Write `out`: the bag's /joint_states with efforts from the torque log, aligned (module docstring). BagError
    (one line) when the log has a gap or a duplicated row (read_torque_log), when the alignment is doubtful (mean
    correlation below `min_correlation`: the wrong log, or no motion) and when a joint's gain is outside
    `gain_band` (a wrong unit or side), unless `accept_gain`."""
    run = read_arm_run(bag, require_effort=False)
    if run.qd is None:
        raise BagError(f'{bag}: /joint_states has no velocities (irb-identify needs them)')
    log = read_torque_log(torque_csv, run.joints, max_gap)
    found = align(run.t, run.q, arm, log, min_overlap=min_overlap)
    if found.correlation < min_correlation:
        raise BagError(f'{torque_csv} does not match {bag}: best correlation {found.correlation:.2f} over '
                       f'{found.overlap:.3g} s (below {min_correlation:g}); is it the log of this run?')
    low, high = gain_band
    outside = [f'{joint} {gain:.3g}' for joint, gain, judged in zip(run.joints, found.gains, found.judged,
                                                                     strict=True) if judged and not low <= gain <= high]
    if outside and not accept_gain:
        raise BagError(f'{torque_csv}: the logged torque is not the model\'s torque in N m on the joint side: '
                       f'gain logged/model {", ".join(outside)} (outside {low:.3g} .. {high:.3g}, what model errors '
                       'explain); check the log\'s unit and side, or accept the gains')
    shifted = log.t + found.offset
    inside = (run.t >= shifted[0]) & (run.t <= shifted[-1])
    if np.count_nonzero(inside) < 2:
        raise BagError(f'{bag} and {torque_csv} do not overlap in time')
    effort = np.column_stack([np.interp(run.t[inside], shifted, log.torque[:, j]) for j in range(len(run.joints))])
    write_arm_bag(out, run.t[inside], run.q[inside], run.qd[inside], effort, run.joints)
    kept = run.t[inside]
    return MergeReport(Path(out), found.offset, found.correlation, int(np.count_nonzero(inside)),
                       int(np.count_nonzero(~inside)), float(kept[-1] - kept[0]),
                       tuple(float(g) if judged else math.nan for g, judged in zip(found.gains, found.judged,
                                                                                   strict=True)))
