"""Header stamps of periodic streams: gaps (lost messages) and runs (a restarted publisher), at once or one by one.

Streams whose messages begin with a std_msgs/Header (JointState, JointTrajectory) are periodic: a step between
header stamps longer than GAP_FACTOR (1.5) median steps is a gap (`stamp_gaps`; `GapTracker` one stamp at a
time, as recorder_node judges them), with max(1, round(step / median) - 1) messages missing, and a stamp that goes
backwards begins a new run (a restarted simulator: `stamp_runs`, `RunSpan`). Repeated stamps (sim_node's
lockstep hand-shake re-publishes t = 0) are neither.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from irb_bags.cdr import NS

GAP_FACTOR = 1.5  # a step between header stamps longer than this many median steps is a gap
MIN_STEPS = 8     # positive steps it takes to know a stream's period (no gap is judged before)


class Gap(NamedTuple):
    """A gap in a stream's header stamps: the stamps [ns] either side of it and the messages missing in it."""

    start_ns: int
    end_ns: int
    missing: int

    @property
    def duration(self) -> float:
        """The step across the gap [s]."""
        return (self.end_ns - self.start_ns) / NS


def _median_step(steps: Any) -> float:
    return float(np.median(steps))


def _is_gap(step: Any, median_step: float) -> Any:
    """The gap rule, for one step [ns] or an array of them."""
    return step > GAP_FACTOR * median_step


def _make_gap(start_ns: int, end_ns: int, median_step: float) -> Gap:
    """A gap between two stamps: the whole median steps in it, less the one that arrived, are missing."""
    return Gap(int(start_ns), int(end_ns), max(1, round((end_ns - start_ns) / median_step) - 1))


def stamp_gaps(stamps_ns: Any) -> list[Gap]:
    """The gaps in a periodic stream's header stamps [ns], in order: steps longer than GAP_FACTOR times the
    median step. Repeated stamps (zero steps) and stamps that go backwards (a new run) are not gaps; with fewer
    than MIN_STEPS positive steps the period is unknown and nothing is a gap."""
    stamps = np.asarray(stamps_ns, np.int64)
    steps = np.diff(stamps)
    positive = steps[steps > 0]
    if len(positive) < MIN_STEPS:
        return []
    median = _median_step(positive)
    return [_make_gap(stamps[k], stamps[k + 1], median) for k in np.flatnonzero(_is_gap(steps, median))]


def stamp_runs(stamps_ns: Any) -> list[tuple[int, int]]:
    """Index ranges [start, stop) of the runs in a stream's stamps: a run ends where the stamps go backwards
    (a restarted publisher; sim_node starts every run at t = 0)."""
    stamps = np.asarray(stamps_ns, np.int64)
    bounds = [0, *(np.flatnonzero(np.diff(stamps) < 0) + 1).tolist(), len(stamps)]
    return list(zip(bounds[:-1], bounds[1:], strict=True)) if len(stamps) else []


def distinct(stamps: np.ndarray) -> np.ndarray:
    """Mask of the stamps that differ from the one before (drops the lockstep hand-shake's repeats)."""
    return np.concatenate([[True], np.diff(stamps) != 0]) if len(stamps) else np.zeros(0, bool)


class GapTracker:
    """`stamp_gaps` one stamp at a time, cheap enough for a recorder at 1 kHz (a few operations a stamp).

    The median step is taken from the first MIN_STEPS positive steps (the gaps among them are judged then) and
    refreshed from every block of `window` positive steps after that. Repeated stamps are ignored; a stamp that
    goes backwards counts as a restart (a new run), not a gap. For a periodic stream the gaps are those of
    `stamp_gaps` over the same stamps.
    """

    def __init__(self, window: int = 256) -> None:
        self.window = window
        self.gaps = 0
        self.missing = 0  # messages missing in all gaps
        self.largest: Gap | None = None
        self.restarts = 0
        self._last: int | None = None
        self._median = 0.0
        self._block: list[int] = []
        self._pending: list[tuple[int, int]] = []  # steps seen before the period is known

    def add(self, stamp_ns: int) -> list[Gap]:
        """Take the next stamp [ns]; return the gaps it reveals (almost always none)."""
        last, self._last = self._last, stamp_ns
        if last is None or stamp_ns == last:
            return []
        if stamp_ns < last:
            self.restarts += 1
            return []
        step = stamp_ns - last
        block = self._block
        block.append(step)
        if self._median:
            if len(block) >= self.window:
                self._median = _median_step(block)
                block.clear()
            return self._count([(last, stamp_ns)]) if _is_gap(step, self._median) else []
        self._pending.append((last, stamp_ns))
        if len(block) < MIN_STEPS:
            return []
        self._median = _median_step(block)
        pending, self._pending = self._pending, []
        return self._count([(a, b) for a, b in pending if _is_gap(b - a, self._median)])

    def _count(self, spans: list[tuple[int, int]]) -> list[Gap]:
        gaps = [_make_gap(start, end, self._median) for start, end in spans]
        for gap in gaps:
            self.gaps += 1
            self.missing += gap.missing
            if self.largest is None or gap.duration > self.largest.duration:
                self.largest = gap
        return gaps


@dataclass(frozen=True)
class RunSpan:
    """One run of a stamped stream: samples start..stop-1 (counted with repeated stamps dropped, as
    read_joint_run counts them) and their first and last stamps [s]."""

    start: int
    stop: int
    t_start: float
    t_end: float

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    def describe(self, index: int) -> str:
        return (f'run {index}: samples {self.start}-{self.stop - 1}, t {self.t_start:.3f}-{self.t_end:.3f} s '
                f'({self.duration:.3f} s)')


def run_spans(stamps: np.ndarray) -> list[RunSpan]:
    """The runs of distinct stamps [ns] (repeats already dropped)."""
    return [RunSpan(start, stop, stamps[start] / NS, stamps[stop - 1] / NS) for start, stop in stamp_runs(stamps)]


def describe_runs(runs: Sequence[RunSpan], most: int = 4) -> str:
    """The first `most` runs in words, and how many more."""
    listed = '; '.join(run.describe(k) for k, run in enumerate(runs[:most]))
    return listed + (f'; and {len(runs) - most} more' if len(runs) > most else '')


def describe_gaps(gaps: Sequence[Gap]) -> str:
    """How many gaps, the messages missing in them and the largest, in words."""
    largest = max(gaps, key=lambda gap: gap.duration)
    return (f'{len(gaps)} gap{"s" * (len(gaps) != 1)} in the header stamps, about {sum(g.missing for g in gaps)} '
            f'messages missing, the largest {largest.duration:.3f} s at t = {largest.start_ns / NS:.3f} s')
