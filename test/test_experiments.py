"""irb-experiments: the case definitions (ROS-free) and cases run over DDS as separate processes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from irb_control.cli_experiments import baseline_verdict, run_case
from irb_control.experiments import TRANSIENT, Case, CaseResult, thesis_cases, tracking_statistics
from irb_control.pbrc import physical_parameters
from irb_model import GraspOptions, apply_payload, load_joint6_params, payload_by_name
from irb_model.limits import MotionLimitSet, time_scaling
from irb_model.trajectories import SineReference

TABLE_3_2 = load_joint6_params()
IDENTIFIED = TABLE_3_2.replace(k1=0.09, k3=2.8)  # any arm estimate


def test_parameter_sets_follow_their_definitions() -> None:
    broom = payload_by_name('broom')
    truth = apply_payload(TABLE_3_2, broom)
    assert Case('b', 0.1, parameters='true').theta_hat(TABLE_3_2, IDENTIFIED) == truth
    assert Case('b', 0.1).theta_hat(TABLE_3_2, IDENTIFIED) == apply_payload(IDENTIFIED, broom)
    assert Case('b', 0.1, parameters='thesis').theta_hat(TABLE_3_2, IDENTIFIED) == IDENTIFIED
    # +-20 %: every physical coefficient of eq. 4.3 (J, k_i/ku) scaled by 1.2 / 0.8.
    for label, scale in (('+20%', 1.2), ('-20%', 0.8)):
        wrong = physical_parameters(Case('b', 0.1, parameters=label).theta_hat(TABLE_3_2, IDENTIFIED))
        assert np.allclose(wrong, np.array(physical_parameters(truth)) * scale, rtol=1e-12)


def test_robust_rho_bounds_the_deliberate_error() -> None:
    # eq. 2.79 needs |theta - theta_hat| <= rho in physical units; the +-20 % sets are off by 0.2 |theta*|.
    truth = np.array(physical_parameters(apply_payload(TABLE_3_2, payload_by_name('broom'))))
    for label in ('+20%', '-20%'):
        case = Case('b', 0.5, parameters=label, robust=True)
        theta_hat = case.theta_hat(TABLE_3_2, IDENTIFIED)
        error = np.linalg.norm(np.array(physical_parameters(theta_hat)) - truth)
        assert error == pytest.approx(0.2 * np.linalg.norm(truth)) and case.robust_rho(theta_hat) >= error * (1 - 1e-12)
    assert Case('b', 0.5, parameters='+20%').robust_rho(theta_hat) == 0.0


def test_baseline_gains_are_the_pbrc_feedback_linearised() -> None:
    # Eq. 4.3 around the reference: -(K/ku)(q~' + lambda1 q~) - (1/ku) lambda2 q~' -> kp = K lambda1/ku,
    # kd = (K + lambda2)/ku.
    kp, kd = Case('e', 0.1, controller='pd').pd_gains(TABLE_3_2)
    assert kp == pytest.approx(2.0 * 2.0 / TABLE_3_2.ku) and kd == pytest.approx((2.0 + 1.0) / TABLE_3_2.ku)
    kp5, _ = Case('el5k5', 0.1, controller='pd').pd_gains(TABLE_3_2)
    assert kp5 == pytest.approx(25.0 / TABLE_3_2.ku)
    assert not Case('eNFC', 0.1).gains().friction_compensation


def test_cases_cover_a_period_after_the_transient_and_the_thesis_set() -> None:
    assert Case('e', 0.1).duration == pytest.approx(TRANSIENT + 2 * math.pi / 0.1)
    assert Case('e', 2.3).duration == pytest.approx(TRANSIENT + 20.0)
    names = [c.name for c in thesis_cases()]
    assert len(names) == len(set(names)) == 44
    with pytest.raises(ValueError):
        Case('x', 0.1)


def test_statistics_skip_the_transient() -> None:
    t = np.arange(0, 30000) * 1e-3
    q = (math.pi / 2) * np.sin(0.5 * t) + np.where(t > TRANSIENT, 1e-3 * np.sin(7 * t), 0.5)
    max_error, rms = tracking_statistics(t, q, 0.5)
    assert max_error == pytest.approx(1e-3, rel=1e-4) and rms == pytest.approx(1e-3 / math.sqrt(2), rel=1e-2)
    with pytest.raises(ValueError):
        tracking_statistics(t[:100], q[:100], 0.5)


def test_verdict_names_each_case_above_the_baseline() -> None:
    def result(controller: str, error: float) -> CaseResult:
        return CaseResult(Case('e', 0.5, controller=controller), 0.5, error, error, None, 1.0)

    assert baseline_verdict([result('pbrc', 1e-4), result('pd', 1e-2)]) == (True, [])
    ok, failures = baseline_verdict([result('pbrc', 2e-2), result('pd', 1e-2)])
    assert not ok and failures[0].startswith('e-w0.5-pbrc-identified')


def test_broom_at_0_8_is_lost_without_the_limiter_and_held_with_it_over_dds(domain_id, tmp_path) -> None:
    """Thesis §4.2 over DDS (sim_node + reference_node + pbrc_node): unlimited, the broom goes after tens of
    seconds; limited, reference_node slows the sine to exactly the offline limiter's omega and it is held."""
    unlimited = run_case(Case('b', 0.8, duration=90.0), apply_payload(TABLE_3_2, payload_by_name('broom')),
                         tmp_path, domain_id)
    assert unlimited.lost_at is not None and 10.0 < unlimited.lost_at < 90.0
    limited = run_case(Case('b', 0.8, limited=True, duration=40.0),
                       apply_payload(TABLE_3_2, payload_by_name('broom')), tmp_path, domain_id)
    assert limited.lost_at is None
    reference = SineReference(math.pi / 2, 0.8)
    expected = time_scaling(reference.sample, np.arange(0.0, 40.005, 0.01),
                            MotionLimitSet(5.0, 20.0, 150.0, TABLE_3_2, payload_by_name('broom'),
                                           GraspOptions(10.6, 0.0, 0.0), 0.97))
    assert limited.effective_omega == pytest.approx(0.8 / expected.factor, rel=1e-5)
    # Held and slowed, it tracks like the loaded model's PBRC at that omega: the thesis robot's 2e-3 rad at worst.
    assert limited.max_error < 2e-3
