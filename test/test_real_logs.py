"""Identification on logs as users have them (ROS-free): jittered stamps, gaps, a logged velocity with its own noise
and lag, a dead torque channel, a torque in the wrong unit. The logs come from irb_sim.logs (the IRB 140 along its
designed excitation, the torque of its model plus noise); every processing rule of irb_ident.arm.processing for
real logs is judged against the same log on a uniform grid or against what the generator injected."""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from irb_bags.cli import main as bag_main
from irb_ident.arm.identify import identify_arm, joint_metrics, split
from irb_ident.arm.processing import METRIC_BAND_HZ, ArmSignals, ProcessingOptions, regression
from irb_ident.arm.trajectory_file import load_trajectory
from irb_ident.cli.identify import main as identify_main
from irb_model.regressor import BaseParameters, StandardModel
from irb_model.resources import config_path
from irb_model.urdf import with_dynamics
from irb_sim.logs import LogOptions, realistic_log

DURATION = 20.0  # s: two periods of the designed excitation
NOISE = LogOptions(position_noise=2e-5, velocity_noise=2e-3, torque_noise=0.05)


@pytest.fixture(scope='module')
def arm(irb140_without_stribeck):
    return irb140_without_stribeck


@pytest.fixture(scope='module')
def motion(arm):
    return load_trajectory(config_path('irb_ident', 'excitations/irb140.yaml'), arm).sample


def _identify(arm, log, options: ProcessingOptions | None = None):
    signals = ArmSignals.from_record(log.t, log.q, log.tau, arm.joint_names, qd=log.qd)
    train, held_out = split(signals, 0.3)
    return signals, identify_arm(arm, train, held_out, 'ols', options=options)


@pytest.fixture(scope='module')
def uniform(arm, motion):
    return _identify(arm, realistic_log(arm, motion, DURATION, NOISE, seed=1))


def test_a_jittered_log_identifies_without_preprocessing(arm, motion) -> None:
    """1 kHz with 5 % of the steps 2-9 ms long: resampled with no preprocessing by the user and said in the
    warnings (the positions and the logged velocity by local quadratics, the torque linearly). The fit is at the
    floor that log leaves (within 1.1x of the true model's own held-out error, measured 1.00-1.01x). Against the
    same motion logged uniformly with as many samples (814 Hz: a jittered log holds 19 % fewer rows), the held-out
    error of the moving rows at the 20 Hz metric band is within 1.5x on every joint; measured 1.14-1.37x, and so
    is the true model's (the resampled grid weighs the samples around a long step unequally: torque noise alone
    1.11-1.24x, position noise alone 1.15-1.52x; positions interpolated linearly 1.06-1.69x, by a spline 1.5-2.2x).
    The 1.1x aimed at needs the regression at the logged stamps instead of a resampled grid: not built."""
    jittery = dataclasses.replace(NOISE, jitter_share=0.05)
    log = realistic_log(arm, motion, DURATION, jittery, seed=1)
    signals, jittered = _identify(arm, log)
    assert signals.rate == pytest.approx(1000.0) and not signals.breaks
    assert any('resampled onto a uniform grid' in w for w in jittered.warnings), jittered.warnings
    rate = (len(log.t) - 1) / (log.t[-1] - log.t[0])
    _, uniform = _identify(arm, realistic_log(arm, motion, DURATION, dataclasses.replace(NOISE, rate=rate), seed=1))
    ratio = np.array(jittered.validation_moving_metrics.rmse) / np.array(uniform.validation_moving_metrics.rmse)
    assert np.all(ratio <= 1.5), ratio
    moving = jittered.validation.select(~jittered.validation.resting)
    truth = joint_metrics(moving, jittered.base.values(StandardModel(arm).values()), arm.joint_names)
    assert np.all(np.array(jittered.validation_moving_metrics.rmse) <= 1.1 * np.array(truth.rmse))


def test_a_gap_splits_the_log_and_both_segments_are_used(arm, motion, uniform) -> None:
    """A 0.5 s pause of the logger at 6 s: two segments, none bridged; the rows of both enter the fit (the
    training rows are those of the uniform log but for the filters' edges at the gap, and the missing 0.5 s); the
    held-out torque of the moving drives explained to 5 % on every joint, as from a uniform log."""
    gapped = dataclasses.replace(NOISE, gaps=((6.0, 0.5),))
    signals, result = _identify(arm, realistic_log(arm, motion, DURATION, gapped, seed=1))
    assert len(signals.breaks) == 1 and any('1 gap longer' in w for w in result.warnings), result.warnings
    t = result.train.t
    assert np.any(t < 6.0) and np.any(t > 6.0), 'rows from both sides of the gap'
    assert len(result.train.y) < len(uniform[1].train.y)
    assert max(result.validation_moving_metrics.rel_rmse) < 0.05, result.validation_moving_metrics


def test_a_logged_velocity_is_used_when_it_is_the_quieter_route_and_its_lag_is_removed(arm, motion) -> None:
    """Position noise 2e-4 rad differentiated up to the ~10 Hz cut-off puts about 2e-4 x 2 pi x 10 / sqrt(3) =
    7e-3 rad/s into qd; the logged velocity has 2e-3: 'auto' takes the logged one (2 ms late: the lag found within
    a fifth of a sample, and removed), and the held-out error is lower than with the differentiated route."""
    noisy = LogOptions(position_noise=2e-4, velocity_noise=2e-3, velocity_lag=0.002, torque_noise=0.05)
    log = realistic_log(arm, motion, DURATION, noisy, seed=2)
    _, logged = _identify(arm, log)
    _, differentiated = _identify(arm, log, ProcessingOptions(velocity='differentiated'))
    assert logged.train.velocity == 'logged' and differentiated.train.velocity == 'differentiated'
    assert np.all(np.array(logged.validation_metrics.rmse) < np.array(differentiated.validation_metrics.rmse))


def test_at_the_20_hz_metric_band_the_fit_is_at_the_floor_the_log_leaves(arm, motion) -> None:
    """The log with its noises (2e-5 rad, 2e-3 rad/s, 0.05 N m), at the default 20 Hz metric band: the held-out
    error of the moving rows within 1.1x of the floor with the logged velocity, within 1.5x with the differentiated
    one. The floor is the true model's own held-out error through the same processing: the noises the generator
    injected, as the metric's filters leave them (at 20 Hz the position or velocity noise differentiated into the
    prediction dominates on joints 1-3; the torque noise alone would be a tenth of it there)."""
    log = realistic_log(arm, motion, DURATION, NOISE, seed=1)
    truth = BaseParameters.of(StandardModel(arm)).values(StandardModel(arm).values())
    for velocity, bound in (('logged', 1.1), ('differentiated', 1.5)):
        _, result = _identify(arm, log, ProcessingOptions(velocity=velocity))
        assert result.train.velocity == velocity and result.validation.band == pytest.approx(METRIC_BAND_HZ)
        moving = result.validation.select(~result.validation.resting)
        floor = np.array(joint_metrics(moving, truth, arm.joint_names).rmse)
        ratio = np.array(result.validation_moving_metrics.rmse) / floor
        assert np.all(ratio <= bound), (velocity, ratio)


def test_a_logged_velocity_in_the_wrong_unit_is_not_used(arm, motion) -> None:
    """A velocity logged in deg/s (57x) disagrees with the differentiated position on every joint: 'auto' falls
    back to differentiating q, 'logged' refuses with one line naming the joint."""
    log = realistic_log(arm, motion, DURATION, NOISE, seed=3)
    wrong = type(log)(log.t, log.q, np.degrees(log.qd), log.tau)
    _, result = _identify(arm, wrong)
    assert result.train.velocity == 'differentiated'
    signals = ArmSignals.from_record(wrong.t, wrong.q, wrong.tau, arm.joint_names, qd=wrong.qd)
    base = BaseParameters.of(StandardModel(arm))
    with pytest.raises(ValueError, match=r'logged velocity of joint \d is \d+ % \(RMS\) away') as refused:
        regression(signals, base, ProcessingOptions(velocity='logged'))
    assert '\n' not in str(refused.value)


def test_a_dead_torque_channel_leaves_its_joint_out(arm, motion) -> None:
    """joint_4's torque reads 0 (a dead channel): detected, said, its rows left out of the fit (its metrics
    NaN), the other joints identified as from the full log."""
    dead = dataclasses.replace(NOISE, dead_joint=3)
    signals, result = _identify(arm, realistic_log(arm, motion, DURATION, dead, seed=1))
    assert signals.dead == (3,) and any('torque of joint_4 dead or stuck' in w for w in result.warnings)
    assert not np.any(result.train.joint == 3) and math.isnan(result.validation_metrics.rmse[3])
    others = [j for j in range(6) if j != 3]
    assert max(result.validation_metrics.rel_rmse[j] for j in others) < 0.05


def test_a_torque_in_the_wrong_unit_is_said_in_the_report(arm, motion) -> None:
    """joint_2's torque logged in N cm (x 100): the report names joint_2 and its gain against the nominal model."""
    scaled = dataclasses.replace(NOISE, torque_scale={1: 100.0})
    _, result = _identify(arm, realistic_log(arm, motion, DURATION, scaled, seed=1))
    warning = next(w for w in result.warnings if 'nominal model' in w)
    gain = float(re.search(r'joint_2 ([\d.]+)x', warning).group(1))
    assert gain == pytest.approx(100.0, rel=0.01) and 'joint_1' not in warning, warning


def test_a_jittered_csv_log_goes_through_import_and_identify_as_written(tmp_path, arm, motion, capsys) -> None:
    """The user's route with no resampling code of their own: the CSV log (time, q_J, qd_J, tau_J) through
    `irb-bag import` (which keeps the stamps and says they jitter) and `irb-identify --model arm`, which resamples
    and identifies."""
    log = realistic_log(arm, motion, DURATION, dataclasses.replace(NOISE, jitter_share=0.05), seed=4)
    names = arm.joint_names
    header = ['time'] + [f'{kind}_{j}' for j in names for kind in ('q', 'qd', 'tau')]
    rows = np.column_stack([log.t] + [column for k in range(6) for column in (log.q[:, k], log.qd[:, k],
                                                                                log.tau[:, k])])
    csv_file = tmp_path / 'log.csv'
    np.savetxt(csv_file, rows, delimiter=',', header=','.join(header), comments='', fmt='%.9g')
    assert bag_main(['import', str(csv_file), '--out', str(tmp_path / 'bag')]) == 0
    imported = capsys.readouterr().out.splitlines()[-1]
    assert 'stamps kept as logged (irb-identify resamples them)' in imported, imported
    urdf = tmp_path / 'arm.urdf'
    urdf.write_text(with_dynamics(arm.urdf(), arm))
    assert identify_main([str(tmp_path / 'bag'), '--model', 'arm', '--robot', str(urdf), '--holdout', '0.3',
                          '--estimator', 'ols', '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    assert any('resampled onto a uniform grid' in w for w in report['warnings']), report['warnings']
    assert report['velocity'] in ('logged', 'differentiated')
    assert max(report['validation_moving']['rel_rmse']) < 0.05, report['validation_moving']
