"""irb_bags.resample: logs with jittered stamps, gaps and repeated rows onto uniform segments (ROS-free)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from irb_bags.resample import MAX_GAP_STEPS, MIN_SEGMENT_SAMPLES, resample, timing
from irb_model.errors import InputError

OMEGA = 2 * math.pi * 2.0  # rad/s: a 2 Hz test motion of amplitude 1


def _jittered_stamps(rng: np.random.Generator, seconds: float, share: float = 0.05) -> np.ndarray:
    """1 kHz stamps with `share` of the steps 2-9 ms long (the jitter of a PC logger)."""
    steps = np.full(int(seconds * 1000), 1e-3)
    late = rng.random(len(steps)) < share
    steps[late] = rng.uniform(2e-3, 9e-3, np.count_nonzero(late))
    return np.concatenate([[0.0], np.cumsum(steps)])


def test_a_uniform_record_comes_back_unchanged() -> None:
    t = 10.0 + np.arange(2000) * 1e-3
    q = np.sin(OMEGA * t)[:, None] * [1.0, 2.0]
    found, segments = resample(t, [q])
    assert found.uniform and len(segments) == 1
    assert np.array_equal(segments[0].t, t) and np.array_equal(segments[0].columns[0], q)
    assert found.summary() == 'stamps uniform (2000 samples every 1 ms)'


def test_jittered_stamps_are_resampled_within_the_linear_bound() -> None:
    """Linear interpolation errs by at most h^2 / 8 max|f''| inside a step h: 4e-3 rad for sin(2 pi 2 t) with the
    9 ms steps, and exactly nothing at the samples themselves."""
    rng = np.random.default_rng(3)
    t = _jittered_stamps(rng, 10.0)
    q = np.column_stack([np.sin(OMEGA * t), np.cos(OMEGA * t)])
    found, segments = resample(t, [q])
    assert not found.uniform and found.step == pytest.approx(1e-3) and found.gaps == ()
    assert 400 < found.irregular < 600 and found.longest <= 9e-3  # 5 % of 10000 steps
    (segment,) = segments
    grid = segment.t
    assert np.allclose(np.diff(grid), 1e-3, rtol=0, atol=1e-12) and grid[0] == t[0] and grid[-1] <= t[-1]
    truth = np.column_stack([np.sin(OMEGA * grid), np.cos(OMEGA * grid)])
    steps = np.diff(t)
    inside = np.clip(np.searchsorted(t, grid) - 1, 0, len(steps) - 1)
    bound = steps[inside] ** 2 / 8 * OMEGA**2 + 1e-12  # per grid point, from the step it falls in
    assert np.all(np.abs(segment.columns[0] - truth).max(axis=1) <= bound)
    on_samples = np.isin(np.round(grid, 9), np.round(t, 9))
    assert np.allclose(segment.columns[0][on_samples], truth[on_samples], rtol=0, atol=1e-9)
    assert 'resampled onto a uniform grid: ' in found.summary()


def test_smooth_columns_are_fitted_by_local_quadratics() -> None:
    """A column flagged smooth goes through the least-squares quadratic of the 7 nearest samples: a quadratic
    comes back exactly (to rounding) at every grid time across the 9 ms steps, where a line errs by h^2 / 8 f'';
    on the 2 Hz sine its error is bounded by the cubic Taylor term over the window, f''' W^3 / 6 times the sum of
    the fit's weights' magnitudes (at most 2 here), W the widest span of 7 consecutive samples."""
    rng = np.random.default_rng(4)
    t = _jittered_stamps(rng, 5.0)
    quadratic = (0.3 + 2.0 * t - 1.5 * t**2)[:, None]
    sine = np.sin(OMEGA * t)[:, None]
    _, (segment,) = resample(t, [quadratic, sine, sine], smooth=(True, True, False))
    grid = segment.t
    assert np.allclose(segment.columns[0][:, 0], 0.3 + 2.0 * grid - 1.5 * grid**2, rtol=0, atol=1e-9)
    fitted, linear = (np.abs(column[:, 0] - np.sin(OMEGA * grid)).max() for column in segment.columns[1:])
    widest = float(np.max(t[6:] - t[:-6]))
    assert fitted < 2 * OMEGA**3 * widest**3 / 6 and linear > 5 * fitted, (fitted, linear, widest)


def test_a_record_without_a_piece_has_a_break_where_it_was() -> None:
    """ArmSignals.without (a time fold's training part): the samples before and after, a break at the seam and
    the breaks after it moved back by the piece's length."""
    from irb_ident.arm.processing import ArmSignals

    q = np.arange(1000.0)[:, None] * [1.0, 1.0]
    signals = ArmSignals(q, q, 1000.0, ('joint_1', 'joint_2'), None, (800,))
    rest = signals.without(200, 400)
    assert len(rest) == 800 and rest.breaks == (200, 600)
    assert rest.q[199, 0] == 199.0 and rest.q[200, 0] == 400.0
    assert signals.without(0, 300).breaks == (500,) and signals.without(700, 1000).breaks == ()


def test_a_gap_splits_the_record_and_is_never_bridged() -> None:
    step = 1e-3
    t = np.concatenate([np.arange(500) * step, 0.5 + MAX_GAP_STEPS * step * 1.5 + np.arange(700) * step])
    q = np.sin(OMEGA * t)
    found, segments = resample(t, [q])
    assert len(found.gaps) == 1 and [len(s.t) for s in segments] == [500, 700]
    hole = (found.gaps[0][0], found.gaps[0][1])
    assert not any(np.any((s.t > hole[0] + 1e-9) & (s.t < hole[1] - 1e-9)) for s in segments), "nothing in the gap"
    assert np.allclose(segments[1].columns[0], np.sin(OMEGA * segments[1].t), rtol=0, atol=1e-12)
    assert '1 gap longer than 20 steps split the record' in found.summary()


def test_repeated_stamps_keep_the_last_row_and_stamps_going_back_are_refused() -> None:
    t = np.arange(300) * 1e-3
    t = np.insert(t, 100, t[100])  # row 100 written twice, the second with another value
    q = np.sin(OMEGA * t)
    q[101] += 1.0
    found, segments = resample(t, [q])
    assert found.repeated == 1 and found.samples == 301 and len(segments[0].t) == 300
    assert segments[0].columns[0][100] == q[101], 'the last of the repeated rows'
    assert 'repeated' not in timing(np.arange(300) * 1e-3).summary()
    back = np.arange(300) * 1e-3
    back[200:] -= 0.05
    with pytest.raises(InputError, match='stamps go back at sample 200') as refused:
        resample(back, [np.zeros(300)])
    assert '\n' not in str(refused.value)


def test_a_segment_too_short_is_left_out_and_said() -> None:
    step = 1e-3
    short = MIN_SEGMENT_SAMPLES // 2
    t = np.concatenate([np.arange(short) * step, 1.0 + np.arange(1000) * step])
    found, segments = resample(t, [np.sin(OMEGA * t)])
    assert len(segments) == 1 and len(segments[0].t) == 1000 and found.short_segments == 1
    assert f'1 segment shorter than {MIN_SEGMENT_SAMPLES} samples left out ({short} samples)' in found.summary()
    with pytest.raises(InputError, match='no segment of at least'):
        resample(np.concatenate([np.arange(10) * step, 1.0 + np.arange(10) * step]), [np.zeros(20)])
