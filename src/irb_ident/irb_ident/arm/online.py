"""Online whole-arm identification (ROS-free): sliding-window base-parameter least squares over a stream.

Samples (q, tau and a logged velocity where there is one, at a uniform rate) arrive one by one. The processing
is the offline one (irb_ident.arm.processing: zero-phase low-pass, band-limited derivatives, the torque lag,
parallel decimation, resting rows out), applied chunk by chunk: every `chunk_s` of new samples, the chunk with
`margin` samples of context on each side (the filters' edges and the lag search, so its interior rows are those
a batch run over the whole record gives) is processed and its rows kept. The cut-off and the torque lag are
decided once, on the first `warmup_s` (the spectrum rule and the lag search, as offline) and then held, so that
every chunk's rows come from the same processing. The estimate is the least squares of the rows inside the last
`window_s` (a sliding window: older chunks are forgotten whole), with its standard deviations, and as an
irb_ident.arm.identify.ArmIdentification, which the acceptance policy judges as it judges an offline one.

A stamp gap (a sample more than 1 % off the nominal step, a lost message) restarts the chunking after it: the
rows before the gap stay in the window, nothing is filtered across it.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from irb_ident.arm.estimators import estimate
from irb_ident.arm.identify import ArmIdentification, _identified
from irb_ident.arm.processing import ArmSignals, ProcessingOptions, Regression, SignalError, regression
from irb_model.arm import ArmModel
from irb_model.errors import InputError
from irb_model.regressor import BaseParameters, StandardModel
from irb_model.zero_phase import EDGE_CYCLES

STEP_TOLERANCE = 0.01  # a step further than this share from the nominal one is a gap: chunking restarts after it


@dataclass(frozen=True)
class OnlineOptions:
    """window_s: the estimate's window [s]; chunk_s: how often rows are added [s]; warmup_s: the samples the
    cut-off and lag are decided on [s]; estimator: 'ols' or 'wls' (the consistent fit is too slow to repeat every
    chunk); processing: the offline options (a cut-off or a lag given there is used as it is)."""

    window_s: float = 20.0
    chunk_s: float = 1.0
    warmup_s: float = 5.0
    estimator: str = 'wls'
    processing: ProcessingOptions = dataclasses.field(default_factory=ProcessingOptions)

    def __post_init__(self) -> None:
        for name in ('window_s', 'chunk_s', 'warmup_s'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f'{name} must be a finite number > 0 s, got {value!r}')
        if self.estimator not in ('ols', 'wls'):
            raise InputError(f"the online estimator is 'ols' or 'wls', got {self.estimator!r}")
        if self.chunk_s > self.window_s:
            raise InputError(f'chunk_s {self.chunk_s:g} s must not exceed window_s {self.window_s:g} s')


class OnlineArmIdentifier:
    """The module docstring's sliding-window identifier for `arm` (the model whose base parameters are fitted)."""

    def __init__(self, arm: ArmModel, rate: float, options: OnlineOptions | None = None,
                 coupling: str = 'free') -> None:
        if not (math.isfinite(rate) and rate > 0):
            raise InputError(f'rate must be > 0 Hz, got {rate!r}')
        self.arm, self.rate = arm, float(rate)
        self.options = options or OnlineOptions()
        self.base = BaseParameters.of(StandardModel(arm, coupling=coupling))
        self.n = arm.n
        self.processing: ProcessingOptions | None = None  # decided on the warm-up (cut-off and lag held)
        self.margin = 0
        self.factor = 0  # the parallel decimation's factor (decided with the cut-off)
        self._q: list[np.ndarray] = []
        self._tau: list[np.ndarray] = []
        self._qd: list[np.ndarray | None] = []
        self._first = 0  # global index of self._q[0]
        self._done = 0  # global index up to which rows were taken
        self._count = 0  # samples received
        self.chunks: deque[Regression] = deque()
        self.gaps = 0
        self._last_stamp: float | None = None

    @property
    def samples(self) -> int:
        return self._count

    @property
    def chunk(self) -> int:
        """Samples a chunk: chunk_s, rounded up to whole decimation steps (every chunk's rows on one grid)."""
        factor = self.factor or 1
        return factor * max(1, int(math.ceil(self.options.chunk_s * self.rate / factor)))

    def add(self, q: np.ndarray, tau: np.ndarray, qd: np.ndarray | None = None, stamp: float | None = None) -> bool:
        """One sample (stamp [s] optional: a gap restarts the chunking); True when new rows were taken."""
        q, tau = np.asarray(q, float), np.asarray(tau, float)
        if q.shape != (self.n,) or tau.shape != (self.n,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(tau))):
            raise InputError(f'a sample needs {self.n} finite positions and torques')
        if stamp is not None:
            if self._last_stamp is not None and abs((stamp - self._last_stamp) * self.rate - 1.0) > STEP_TOLERANCE:
                self._restart(max(0, int(round((stamp - self._last_stamp) * self.rate)) - 1))
            self._last_stamp = stamp
        self._q.append(q)
        self._tau.append(tau)
        self._qd.append(None if qd is None or not np.all(np.isfinite(qd)) else np.asarray(qd, float))
        self._count += 1
        return self._process()

    def _restart(self, missing: int) -> None:
        """A gap of `missing` samples: the buffered samples not yet taken are dropped; chunking starts afresh after
        it, the sample count (the rows' time) going on past the gap."""
        self.gaps += 1
        end = self._first + len(self._q) + missing
        self._q, self._tau, self._qd = [], [], []
        self._first = self._done = end

    def _signals(self, start: int, stop: int) -> ArmSignals:
        a, b = start - self._first, stop - self._first
        qd = self._qd[a:b]
        logged = None if any(v is None for v in qd) else np.array(qd)
        return ArmSignals(np.array(self._q[a:b]), np.array(self._tau[a:b]), self.rate, tuple(self.arm.joint_names),
                          logged)

    def _decide(self) -> bool:
        """The cut-off, lag and velocity route from the warm-up samples (False while there are too few)."""
        warmup = int(round(self.options.warmup_s * self.rate))
        if len(self._q) < warmup:
            return False
        decided = regression(self._signals(self._first, self._first + len(self._q)), self.base,
                             self.options.processing)
        self.processing = dataclasses.replace(self.options.processing, cutoff_hz=decided.cutoff, lag_s=decided.lag,
                                              velocity=decided.velocity)
        self.factor = int(round(self.rate / decided.rate))
        self.margin = self.factor * int(math.ceil((EDGE_CYCLES * self.rate * (1.0 / decided.cutoff
                                                                               + 1.0 / decided.band)
                                                   + abs(decided.lag) * self.rate + 2) / self.factor))
        return True

    def _process(self) -> bool:
        if self.processing is None and not self._decide():
            return False
        self._done = max(self._done, self._first + self.margin)  # the first rows need a margin of context
        end = self._first + len(self._q)
        taken = False
        while self._done + self.chunk + self.margin <= end:
            start, stop = self._done, self._done + self.chunk
            context = start - self.margin
            self._done = stop
            try:
                rows = regression(self._signals(context, stop + self.margin), self.base, self.processing)
            except SignalError:
                continue  # a chunk the processing cannot use (a joint at rest throughout): no rows from it
            index = context + np.round(rows.t * self.rate).astype(int)
            inside = (index >= start) & (index < stop)
            self.chunks.append(dataclasses.replace(rows.select(inside), t=index[inside] / self.rate))
            taken = True
        self._forget()
        keep_from = max(self._first, self._done - self.margin)  # the context the next chunk needs
        drop = keep_from - self._first
        if drop > 0:
            del self._q[:drop], self._tau[:drop], self._qd[:drop]
            self._first = keep_from
        return taken

    def _forget(self) -> None:
        latest = self._done / self.rate
        while self.chunks and (len(self.chunks[0].t) == 0 or self.chunks[0].t.max() < latest - self.options.window_s):
            self.chunks.popleft()

    def window(self) -> Regression:
        """The rows of the window (InputError while there are none)."""
        parts = [c for c in self.chunks if len(c.y)]
        if not parts:
            raise InputError(f'no rows yet ({self._count} samples; the first come after {self.options.warmup_s:g} s '
                             f'of warm-up and one chunk with its margins)')
        return Regression.joined(parts)

    def identification(self) -> ArmIdentification:
        """The window's estimate as an identification (its training metrics on the window's rows; no held-out
        part): what the acceptance policy judges (irb_ident.pipeline.assess_outcome)."""
        rows = self.window()
        result = estimate(rows, self.options.estimator, self.base.standard.values())
        return _identified(self.arm, self.base, result, rows, None, len(rows.y) // max(self.n, 1),
                           self.processing or self.options.processing)
