"""Identification maths (ROS-free): thesis replication, the persistent-excitation lesson, filters, checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from irb_ident.excitation import MotionLimits, fourier_excitation, multisine, regressor_condition, single_sine
from irb_ident.signals import SUGGESTED_FACTOR, lowpass, motion_cutoff, power_spectrum
from irb_ident.simulated_run import run_excitation
from irb_ident.thesis.identify import JointSignals, identify
from irb_model import CableTubeOptions, Joint6Params, Joint6Plant, Joint6SimConfig, MeasurementOptions
from irb_model.control import PdController
from irb_model.params import PARAMETER_NAMES, load_joint6_params
from irb_model.payload import PAYLOADS, apply_payload

TABLE_3_2 = load_joint6_params()
THESIS_SINE = single_sine(math.pi / 2, math.pi)  # thesis §3.2 / Table 3.8 experiment 2


def excite(theta: Joint6Params, excitation, duration: float = 20.0, **config) -> JointSignals:
    controller = PdController(400.0, 40.0, 150.0, Joint6Plant(theta))
    record = run_excitation(Joint6SimConfig(params=theta, **config), excitation.sample, duration, controller)
    return JointSignals.from_record(record.t, record.q, record.qd, record.u)


def relative_errors(estimate: Joint6Params, truth: Joint6Params) -> np.ndarray:
    return np.array([abs(getattr(estimate, n) / getattr(truth, n) - 1) for n in PARAMETER_NAMES])


@pytest.mark.parametrize('truth', [
    TABLE_3_2,
    apply_payload(TABLE_3_2, PAYLOADS['broom']),  # heavier, slower joint
    Joint6Params(k1=0.5, k2=0.4, k3=-1.2, k4=0.9, ku=2.0),  # gravity lever on the other side, light joint
], ids=['table-3.2', 'broom', 'other'])
def test_noise_free_replication_within_the_thesis_bound(truth: Joint6Params) -> None:
    # Thesis §3.2: noise-free simulation, a = pi/2, w = pi; its theta1 deviated by less than 0.25 %.
    result = identify(excite(truth, THESIS_SINE, seed=1))
    for estimate in (result.theta1, result.theta2):
        errors = relative_errors(estimate, truth)
        assert np.max(errors) < 0.25e-2, errors
        # Far below it, by the error sources: sign(q') is sampled, so each velocity reversal misplaces up to dt of
        # Coulomb "area" in a half period of 1 s (dt / 1 s = 0.1 %), and the filter discretisation is O(dt^2).
        assert np.max(errors) < 0.1e-2, errors
    # The sign constraints are inactive on a physical plant: the bounded estimate is the plain one.
    assert result.theta_bounded.as_tuple() == pytest.approx(result.theta1.as_tuple(), rel=1e-9)
    # A single sine is never a strong experiment: the only warning allowed is the conditioning one.
    assert all('poorly exciting' in w for w in result.warnings), result.warnings


def test_remaining_error_is_second_order_in_the_sampling_step() -> None:
    # Without Coulomb friction (no sign discontinuity) the estimate's error comes from discretising the
    # continuous filter on sampled signals: O(dt^2), so halving dt divides it by about four.
    truth = TABLE_3_2.replace(k1=0.0)
    errors = []
    for dt in (2e-3, 1e-3):
        result = identify(excite(truth, THESIS_SINE, seed=1, dt=dt), with_theta2=False, verification=False)
        errors.append(max(abs(getattr(result.theta1, n) / getattr(truth, n) - 1) for n in PARAMETER_NAMES[1:]))
    assert 3.0 < errors[0] / errors[1] < 5.0, errors


def test_single_sine_is_far_less_exciting_than_a_fourier_series_of_the_same_envelope() -> None:
    # Thesis experiment 3 (a = pi/4, w = pi) against a Fourier series held to the same |q|, |q'|, |q''| bounds,
    # both 20 s with the cable tube and sensor noise, three seeds each (medians).
    limits = MotionLimits.of_sine(math.pi / 4, math.pi)
    sine = single_sine(math.pi / 4, math.pi)
    fourier = fourier_excitation(2 * math.pi / 5, 5, limits)
    # The closed-form derivatives are the derivatives (central differences agree to O(h^2)), and the limits hold
    # on a grid finer than the one the scaling used.
    t = np.linspace(0.0, fourier.period, 200_001)
    q, qd, qdd = fourier.sample(t)
    h = t[1] - t[0]
    assert np.max(np.abs(np.gradient(q, h)[1:-1] - qd[1:-1])) < 1e-6
    assert np.max(np.abs(np.gradient(qd, h)[1:-1] - qdd[1:-1])) < 1e-5
    assert np.max(np.abs(q)) <= limits.position * 1.0001 and np.max(np.abs(qd)) <= limits.velocity * 1.0001
    assert np.max(np.abs(qdd)) <= limits.acceleration * 1.0001
    realistic = dict(cable=CableTubeOptions(), measurement=MeasurementOptions(1e-4, 1e-2, 1e-5, 0.0, 0.5))

    def study(excitation) -> tuple[float, float, list]:
        results = [identify(excite(TABLE_3_2, excitation, seed=seed, **realistic), verification=False)
                   for seed in range(3)]
        conditions = [result.condition for result in results]
        # k1 and k4 are swamped by the cable tube's bias for any excitation; judge k2, k3, ku.
        errors = [np.max(relative_errors(result.theta1, TABLE_3_2)[[1, 2, 4]]) for result in results]
        return float(np.median(conditions)), float(np.median(errors)), results

    sine_condition, sine_error, sine_results = study(sine)
    fourier_condition, fourier_error, _ = study(fourier)
    assert sine_condition > 10 * fourier_condition, (sine_condition, fourier_condition)
    assert sine_error > 5 * fourier_error, (sine_error, fourier_error)
    assert fourier_error < 0.1
    # The design criterion agrees with what the experiments show, and the tool says so (the sine's seed-0 run).
    assert regressor_condition(sine) > 10 * regressor_condition(fourier)
    verdict = sine_results[0]
    assert any('exciting' in w for w in verdict.warnings), verdict.warnings


def test_multisine_respects_limits_and_beats_the_sine_design_criterion() -> None:
    limits = MotionLimits(1.0, 2.0, 5.0)
    excitation = multisine(0.5, 6, limits)
    peaks = excitation.peaks()
    assert max(p / lim for p, lim in zip(peaks, (1.0, 2.0, 5.0), strict=True)) == pytest.approx(1.0, rel=1e-6)
    assert regressor_condition(excitation) < regressor_condition(single_sine(1.0, 2.0))


def test_poor_excitation_and_impossible_signs_are_reported() -> None:
    # Holding still: only sensor and torque noise move the joint; q' ~ 0, sin q ~ q, cos q ~ 1, so the
    # columns are nearly dependent and least squares fits noise.
    result = identify(excite(TABLE_3_2, single_sine(0.0, 1.0), seed=2,
                             measurement=MeasurementOptions(1e-5, 1e-3, 0.0, 0.0, 0.1)), verification=False)
    assert not result.persistently_exciting
    assert any('not persistently exciting' in w for w in result.warnings)
    assert result.theta1.physical_problems() and any(w.startswith('theta1: ') for w in result.warnings)
    bounded = result.theta_bounded
    assert bounded.k1 >= 0 and bounded.k2 >= 0 and bounded.ku > 0


def test_signal_checks_and_segment() -> None:
    t = np.arange(100) * 1e-3
    ok = JointSignals.from_record(t, np.zeros(100), np.zeros(100), np.arange(100.0), segment=(10, 60))
    assert len(ok.t) == 49 and ok.u[0] == 11.0  # torque acting after sample 10 is the effort stored at 11
    with pytest.raises(ValueError, match='NaN'):
        JointSignals.from_record(t, np.r_[np.nan, np.zeros(99)], np.zeros(100), np.zeros(100))
    with pytest.raises(ValueError, match='evenly spaced'):
        JointSignals.from_record(np.r_[t[:50], t[50:] + 0.1], np.zeros(100), np.zeros(100), np.zeros(100))
    with pytest.raises(ValueError, match='at least 3'):
        JointSignals.from_record(t, np.zeros(100), np.zeros(100), np.zeros(100), segment=(0, 2))


def test_spectrum_cutoff_and_zero_phase_filter() -> None:
    dt = 1e-3
    t = np.arange(20000) * dt
    x = np.sin(2 * np.pi * 0.5 * t)
    freqs, power = power_spectrum(x, dt)
    assert freqs[np.argmax(power)] == pytest.approx(0.5, abs=1 / (len(t) * dt))
    assert motion_cutoff(np.cos(2 * np.pi * 0.5 * t), dt, SUGGESTED_FACTOR) == pytest.approx(5.0, abs=0.1)
    noisy = x + 0.1 * np.random.default_rng(0).standard_normal(len(t))
    smooth = lowpass(noisy, 5.0, 1 / dt)
    # Zero phase: the filtered clean sine keeps its phase (a causal 4th-order Butterworth at 5 Hz would lag it
    # by about 0.26 rad; one sample of lag is 2 pi 0.5 Hz 1 ms = 3.1e-3 rad).
    middle = slice(2000, -2000)
    s, c = np.sin(2 * np.pi * 0.5 * t[middle]), np.cos(2 * np.pi * 0.5 * t[middle])
    clean = lowpass(x, 5.0, 1 / dt)[middle]
    assert abs(math.atan2(clean @ c, clean @ s)) < 1e-4
    # White noise of std 0.1 over 500 Hz of bandwidth keeps about 5/500 of its power below a 5 Hz cutoff.
    assert np.std((smooth - x)[middle]) < 2 * 0.1 * math.sqrt(5.0 / 500.0)


def test_online_rls_equals_batch_least_squares() -> None:
    from irb_ident.thesis.rls import OnlineJoint6Identifier

    signals = excite(TABLE_3_2, fourier_excitation(2 * math.pi / 5, 5, MotionLimits.of_sine(1.0, 2.0)), seed=4,
                     duration=10.0, measurement=MeasurementOptions(1e-4, 1e-2, 0.0, 0.0, 0.5))
    batch = identify(signals, with_theta2=False, bounded=False, verification=False)
    online = OnlineJoint6Identifier(signals.dt)
    for q, qd, u in zip(signals.q.tolist(), signals.qd.tolist(), signals.u.tolist(), strict=True):
        online.update(q, qd, u)
    # With forgetting 1 RLS minimises the same loss plus theta^T P0^-1 theta; P0 = 1e6 I makes that prior
    # negligible next to Phi^T Phi (entries ~1e3-1e5 here): the estimates agree to about 1e-6 relative.
    assert online.estimate.as_tuple() == pytest.approx(batch.theta1.as_tuple(), rel=1e-5, abs=1e-7)
    assert online.covariance_trace < 1e-2
