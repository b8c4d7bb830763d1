"""Logs as they come (ROS-free): stamps that jitter, gaps and repeated stamps, onto uniform segments.

A logger's stamps are not uniform: a PC that logs at 1 kHz writes steps of 2-9 ms now and then, and a log pauses
for longer. Identification differentiates and filters on a uniform grid, so:

1. the nominal step is the median of the positive steps;
2. a step longer than `max_gap` nominal steps (MAX_GAP_STEPS, 20) splits the record into segments, which are
   never bridged: an interpolation across a long hole invents motion and torque (the torque merge measured
   63 N m across a 4 s hole); a segment shorter than `min_samples` nominal steps is left out (said in the report);
3. a repeated stamp (step 0: a row written twice) keeps its last row;
4. within a segment the columns go onto the uniform grid t0 + k step: a torque linearly (its error, at most
   h^2 tau'' / 8 inside a step h, lasts the step, far above the cut-off identification low-passes at, and a line
   does not overshoot a step of the torque: Coulomb friction jumps where a joint reverses); the columns flagged
   smooth (positions, velocities: identification differentiates them) by a least-squares quadratic through the
   LOCAL_POINTS nearest samples at each grid time, which bends with the signal across a long step. Measured on
   the IRB 140's excitation logged at 1 kHz with 5 % of the steps 2-9 ms long, held-out error at a 20 Hz metric
   band against a uniform log of as many samples: 1.15-1.37x; positions linearly 1.06-1.69x; an interpolating
   cubic spline 1.5-2.2x (it carries the noise of densely spaced samples across a long step).

A record, or a segment between gaps, whose steps are all within UNIFORM_TOLERANCE (1 %) of the nominal one is
used as it is: no sample is changed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from irb_model.errors import InputError

MAX_GAP_STEPS = 20.0  # a step longer than this many nominal steps splits the record (is never bridged)
UNIFORM_TOLERANCE = 0.01  # steps within this fraction of the nominal one: the record is uniform as it is
MIN_SEGMENT_SAMPLES = 100  # a segment shorter than this many nominal steps is left out
LOCAL_POINTS = 7  # samples in each local quadratic fit of a smooth column (_local_quadratic)


@dataclass(frozen=True)
class Timing:
    """What the stamps of a record looked like: nominal step [s], samples, steps off the nominal one by more than
    UNIFORM_TOLERANCE (`irregular`), the longest step [s], repeated stamps, and the gaps that split the record
    (start and end time [s] of each) and the segments left out as too short (their count and samples)."""

    step: float
    samples: int
    irregular: int
    longest: float
    repeated: int
    gaps: tuple[tuple[float, float], ...]
    short_segments: int = 0
    short_samples: int = 0

    @property
    def uniform(self) -> bool:
        return self.irregular == 0 and self.repeated == 0 and not self.gaps

    def summary(self) -> str:
        """One line for a report."""
        if self.uniform:
            return f'stamps uniform ({self.samples} samples every {self.step * 1e3:.6g} ms)'
        parts = [f'{self.irregular} of {self.samples - 1} steps off the nominal {self.step * 1e3:.6g} ms by more than '
                 f'{100 * UNIFORM_TOLERANCE:g} % (longest {self.longest * 1e3:.4g} ms)']
        if self.repeated:
            parts.append(f'{self.repeated} repeated stamps (the last row kept)')
        if self.gaps:
            parts.append(f'{len(self.gaps)} gap{"s" if len(self.gaps) > 1 else ""} longer than {MAX_GAP_STEPS:g} '
                         'steps split the record (first at '
                         f'{self.gaps[0][0]:.6g} s, {(self.gaps[0][1] - self.gaps[0][0]) * 1e3:.4g} ms)')
        if self.short_segments:
            parts.append(f'{self.short_segments} segment{"s" if self.short_segments > 1 else ""} shorter than '
                         f'{MIN_SEGMENT_SAMPLES} samples left out '
                         f'({self.short_samples} samples)')
        return 'resampled onto a uniform grid: ' + '; '.join(parts)


@dataclass(frozen=True)
class Segment:
    """Uniform samples t0 + k step [s] and the record's columns on them."""

    t: np.ndarray
    columns: tuple[np.ndarray, ...]


def _deduplicated(t: np.ndarray, columns: Sequence[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray], int]:
    """Rows in time order with each repeated stamp's last row kept; times going back are refused."""
    steps = np.diff(t)
    if np.any(steps < 0):
        k = int(np.flatnonzero(steps < 0)[0])
        raise InputError(f'stamps go back at sample {k + 1} ({t[k + 1]:.9g} s after {t[k]:.9g} s): a log of two runs '
                         'in one, or a clock step; split it first')
    keep = np.append(steps > 0, True)  # the last of a run of equal stamps
    return t[keep], [np.asarray(c)[keep] for c in columns], int(np.count_nonzero(~keep))


def timing(t: np.ndarray, max_gap: float = MAX_GAP_STEPS) -> Timing:
    """The record's timing (module docstring) without resampling."""
    t = np.asarray(t, dtype=float)
    steps = np.diff(t)
    _deduplicated(t, [])  # refuses stamps that go back
    positive = steps[steps > 0]
    if positive.size == 0:
        raise InputError('fewer than two distinct stamps: nothing to resample')
    step = float(np.median(positive))
    irregular = int(np.count_nonzero(np.abs(positive - step) > UNIFORM_TOLERANCE * step))
    long = np.flatnonzero(steps > max_gap * step)
    return Timing(step, len(t), irregular, float(positive.max()), int(np.count_nonzero(steps == 0)),
                  tuple((float(t[k]), float(t[k + 1])) for k in long))


def _linear(t: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """`values` (N, ...) at stamps t, linearly interpolated at `grid`."""
    flat = values.reshape(len(t), -1)
    return np.column_stack([np.interp(grid, t, column) for column in flat.T]).reshape((len(grid), *values.shape[1:]))


def _local_quadratic(t: np.ndarray, values: np.ndarray, grid: np.ndarray, points: int = LOCAL_POINTS) -> np.ndarray:
    """`values` (N, ...) at stamps t, at `grid`: at each grid time the least-squares quadratic through the
    `points` nearest samples (a Savitzky-Golay fit on the samples as they were stamped). Across a long step it
    bends with the signal, where a straight line errs by h^2 q'' / 8, and it does not carry the noise of dense
    samples across the step as an interpolating spline does."""
    flat = values.reshape(len(t), -1)
    count = min(points, len(t))
    first = np.clip(np.searchsorted(t, grid) - count // 2, 0, len(t) - count)
    window = first[:, None] + np.arange(count)
    scale = float(np.median(np.diff(t))) or 1.0
    offsets = (t[window] - grid[:, None]) / scale
    design = np.stack([np.ones_like(offsets), offsets, offsets**2], axis=2)  # (G, count, 3)
    weights = np.linalg.pinv(design)[:, 0, :]  # the fit's value at the grid time, as weights on the samples
    return np.einsum('gk,gkc->gc', weights, flat[window]).reshape((len(grid), *values.shape[1:]))


def resample(t: np.ndarray, columns: Sequence[np.ndarray], max_gap: float = MAX_GAP_STEPS,
             min_samples: int = MIN_SEGMENT_SAMPLES,
             smooth: Sequence[bool] = ()) -> tuple[Timing, list[Segment]]:
    """The record (stamps t [s], columns of len(t) rows each) as uniform segments, and its timing. A uniform
    record (Timing.uniform) comes back as one segment with its own samples, unchanged. Columns flagged in `smooth`
    (a position, a velocity) are fitted by local quadratics, the others (a torque) interpolated linearly (module
    docstring, step 4)."""

    t = np.asarray(t, dtype=float)
    columns = [np.asarray(c, dtype=float) for c in columns]
    if any(len(c) != len(t) for c in columns):
        raise InputError('every column needs one row per stamp')
    samples = len(t)
    t, columns, repeated = _deduplicated(t, columns)  # refuses stamps that go back
    found = dataclasses.replace(timing(t, max_gap), samples=samples, repeated=repeated)
    if found.irregular == 0 and not found.gaps:  # uniform (but for repeated rows, dropped): the samples as they are
        return found, [Segment(t, tuple(columns))]
    step = found.step
    cuts = np.flatnonzero(np.diff(t) > max_gap * step) + 1
    segments, short, short_samples = [], 0, 0
    for start, stop in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [len(t)]]), strict=True):
        span = t[stop - 1] - t[start]
        count = int(np.floor(span / step + 1e-9)) + 1
        if count < max(min_samples, 4) or stop - start < 4:
            short, short_samples = short + 1, short_samples + count
            continue
        piece = t[start:stop]
        if np.all(np.abs(np.diff(piece) - step) <= UNIFORM_TOLERANCE * step):  # a uniform segment: as it is
            segments.append(Segment(piece, tuple(c[start:stop] for c in columns)))
            continue
        grid = t[start] + step * np.arange(count)
        flags = (list(smooth) + [False] * len(columns))[:len(columns)]
        segments.append(Segment(grid, tuple((_local_quadratic if flag else _linear)(piece, c[start:stop], grid)
                                            for c, flag in zip(columns, flags, strict=True))))
    found = dataclasses.replace(found, short_segments=short, short_samples=short_samples)
    if not segments:
        raise InputError(f'no segment of at least {min_samples} samples between the gaps: {found.summary()}')
    return found, segments
