"""The estimate-acceptance policy (irb_ident.acceptance), on regressions whose answers follow from the maths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from irb_ident.acceptance import AcceptancePolicy, Evidence, assess, prediction_difference, relative_changes
from irb_ident.thesis.identify import JointSignals, identify, judge

NAMES = ('a', 'b', 'c')


def _evidence(theta_first: np.ndarray, theta_second: np.ndarray, n: int = 4000, seed: int = 1) -> Evidence:
    """Noise-free y = Phi theta, with theta switching halfway: least squares on each half is exact."""
    phi = np.random.default_rng(seed).standard_normal((n, 3))
    y = np.concatenate([phi[: n // 2] @ theta_first, phi[n // 2:] @ theta_second])
    return Evidence(NAMES, theta_first, phi, y)


def test_a_well_conditioned_constant_system_is_accepted() -> None:
    theta = np.array([1.0, -2.0, 0.5])
    verdict = assess(_evidence(theta, theta))
    assert verdict.accepted and verdict.reasons == ()
    assert verdict.figures['cond'] < 1.2  # Gaussian columns, n >> p: nearly orthogonal
    assert verdict.figures['split_half'] == pytest.approx(0.0, abs=1e-12)


def test_split_half_figure_is_the_halves_prediction_difference() -> None:
    first, second = np.array([1.0, -2.0, 0.5]), np.array([1.0, -2.0, 1.5])
    evidence = _evidence(first, second)
    expected = np.linalg.norm(evidence.phi @ (first - second)) / np.linalg.norm(evidence.y)
    verdict = assess(evidence)
    assert verdict.figures['split_half'] == pytest.approx(expected, rel=1e-9)
    assert expected > 0.1 and not verdict.accepted and 'two halves' in verdict.reasons[0]
    assert assess(evidence, policy=AcceptancePolicy(max_split_half=1.01 * expected)).accepted


def test_a_record_without_excitation_is_refused() -> None:
    phi = np.column_stack([np.ones(1000), np.zeros(1000), np.linspace(0, 1, 1000)])  # a column never excited
    verdict = assess(Evidence(NAMES, np.ones(3), phi, phi @ np.ones(3)))
    assert not verdict.accepted and verdict.figures['cond'] == math.inf
    assert verdict.reasons[0].startswith('not persistently exciting: regressor condition inf')


def test_unphysical_and_non_finite_estimates_are_refused() -> None:
    theta = np.array([1.0, -2.0, 0.5])
    evidence = _evidence(theta, theta)
    unphysical = Evidence(NAMES, theta, evidence.phi, evidence.y, ('ku = -1 <= 0',))
    assert assess(unphysical).reasons == ('unphysical: ku = -1 <= 0',)
    nan = Evidence(NAMES, np.array([1.0, np.nan, 0.5]), evidence.phi, evidence.y)
    assert 'the estimate is not finite' in assess(nan).reasons


def test_change_against_the_previous_model_is_relative_with_a_significance_floor() -> None:
    theta = np.array([1.0, -2.0, 0.5])
    evidence = _evidence(theta, theta)
    # s_i = 0.01 ||y|| / ||Phi_i||: a previous value of 0 is judged against s_i, not against 0.
    floor = 0.01 * np.linalg.norm(evidence.y) / np.linalg.norm(evidence.phi, axis=0)
    previous = np.array([1.0 / 1.4, -2.0, 0.0])
    changes = relative_changes(evidence.phi, evidence.y, theta, previous)
    assert floor[0] < 1.0 / 1.4 and floor[2] > 0  # a is judged against its previous value, c against s_c
    assert changes == pytest.approx([(1.0 - 1.0 / 1.4) / (1.0 / 1.4), 0.0, 0.5 / floor[2]])
    verdict = assess(evidence, previous)
    assert not verdict.accepted and 'c 0 -> 0.5' in verdict.reasons[0] and 'a 0.7' not in verdict.reasons[0]
    assert assess(evidence, np.array([1.0 / 1.4, -2.0, 0.5])).accepted  # 29 % < 50 %
    with pytest.raises(ValueError, match='previous model'):
        assess(evidence, [1.0, 2.0])


def test_prediction_difference_of_a_silent_record_is_infinite() -> None:
    phi = np.ones((10, 2))
    assert prediction_difference(phi, np.zeros(10), np.array([1.0, 0.0]), np.zeros(2)) == math.inf


@pytest.mark.parametrize('value', [0.0, -1.0, math.nan, math.inf])
def test_policy_thresholds_must_be_positive_and_finite(value: float) -> None:
    with pytest.raises(ValueError, match='max_condition'):
        AcceptancePolicy(max_condition=value)


def test_joint6_resting_record_is_refused() -> None:
    """The joint-6 identification hands the policy its SVF regression (eq. 3.12-3.18)."""
    from irb_model.params import load_joint6_params

    t = np.arange(5000) * 1e-3
    rng = np.random.default_rng(3)
    resting = JointSignals.from_record(t, 1e-4 * rng.standard_normal(5000), 1e-2 * rng.standard_normal(5000),
                                       np.full(5000, 0.05))
    _, _, verdict = judge(identify(resting, verification=False), 'theta2', load_joint6_params())
    assert not verdict.accepted and any(r.startswith('not persistently exciting') for r in verdict.reasons)
