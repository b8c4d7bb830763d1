"""Online whole-arm identification (irb_ident.arm.online, ROS-free): a stream of samples into the sliding-window
identifier against the batch least squares of the same window; the window's forgetting and a gap in the stamps."""

from __future__ import annotations

import numpy as np
import pytest
from test_real_logs import NOISE, arm, motion  # noqa: F401  (the module fixtures: the IRB 140 and its excitation)

from irb_ident.arm.estimators import estimate
from irb_ident.arm.online import OnlineArmIdentifier, OnlineOptions
from irb_ident.arm.processing import ArmSignals, regression
from irb_model.errors import InputError
from irb_sim.logs import realistic_log

RATE = 1000.0


@pytest.fixture(scope='module')
def streamed(arm, motion):  # noqa: F811
    """30 s of the designed excitation streamed sample by sample into a 20 s window."""
    log = realistic_log(arm, motion, 30.0, NOISE, seed=1)
    online = OnlineArmIdentifier(arm, RATE, OnlineOptions(window_s=20.0))
    for k in range(len(log.t)):
        online.add(log.q[k], log.tau[k], log.qd[k], log.t[k])
    return log, online


def test_the_window_estimate_is_the_batch_estimate_of_the_same_window(streamed) -> None:
    """The window's estimate against WLS on the batch processing of the same samples (the cut-off and lag the
    warm-up decided, the samples of the window with the same context): the torque it predicts on the batch rows
    within 1 % of the batch estimate's, and every parameter the batch identifies to 5 % (relative standard
    deviation) within 1 % of its value. Only the rows by the chunks' seams differ (a resting drive's widened mask
    sees its own chunk's context): the estimates agree to rounding of that."""
    log, online = streamed
    window = online.window()
    first, last = int(round(window.t.min() * RATE)), int(round(window.t.max() * RATE)) + 1
    assert (last - first) / RATE <= online.options.window_s + online.chunk / RATE
    margin = online.margin
    signals = ArmSignals(log.q[first - margin:last + margin], log.tau[first - margin:last + margin], RATE,
                         online.arm.joint_names, log.qd[first - margin:last + margin])
    rows = regression(signals, online.base, online.processing)
    index = first - margin + np.round(rows.t * RATE).astype(int)
    rows = rows.select((index >= first) & (index < last))
    batch = estimate(rows, 'wls', online.base.standard.values())
    live = online.identification().estimate
    predicted = rows.w @ batch.theta
    assert np.linalg.norm(rows.w @ (live.theta - batch.theta)) <= 0.01 * np.linalg.norm(predicted)
    known = batch.relative_std < 0.05
    assert known.sum() >= 20
    assert np.all(np.abs(live.theta[known] - batch.theta[known]) <= 0.01 * np.abs(batch.theta[known]))
    assert abs(len(window.y) - len(rows.y)) <= 0.01 * len(rows.y)


def test_older_chunks_are_forgotten_and_a_gap_restarts_the_chunking(arm, streamed) -> None:  # noqa: F811
    """The window holds the chunks with rows in the last window_s (a chunk is forgotten whole: at most one chunk
    more); a stamp gap of 0.5 s is counted and chunking goes on after
    it, nothing filtered across it; before the warm-up and the first chunk there is no estimate (one line)."""
    log, online = streamed
    window = online.window()
    assert window.t.max() - window.t.min() <= online.options.window_s + online.options.chunk_s
    assert window.t.min() > 30.0 - online.options.window_s - 2.0
    fresh = OnlineArmIdentifier(arm, RATE, OnlineOptions(window_s=20.0, warmup_s=3.0))
    with pytest.raises(InputError, match='no rows yet'):
        fresh.window()
    for k in range(len(log.t)):
        if 10.0 <= log.t[k] < 10.5:
            continue  # a paused stream
        fresh.add(log.q[k], log.tau[k], log.qd[k], log.t[k])
    assert fresh.gaps == 1
    t = fresh.window().t
    assert np.any((t > 10.5) & (t < 12.0)), 'rows soon after the gap'
    assert not np.any((t >= 10.0) & (t < 10.5)), 'no rows inside it'
    first_after = t[t >= 10.0].min()  # the first row after the gap: one margin of context past its end
    assert first_after == pytest.approx(10.5 + fresh.margin / RATE, abs=fresh.factor / RATE), 'times go on past it'
    with pytest.raises(InputError, match='finite'):
        fresh.add(np.full(6, np.nan), log.tau[0])
