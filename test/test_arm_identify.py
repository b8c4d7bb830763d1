"""Whole-arm identification: the regressor, base parameters, processing, estimators and validation on
the simulated IRB 140 and on the real TX40 record, and the irb-identify --model arm command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.signal

from irb_bags import write_arm_bag
from irb_bags.csv_import import motor_csv
from irb_ident.arm.estimators import consistent, ols, realisation_problems, wls
from irb_ident.arm.identify import identify_arm, joint_metrics, split
from irb_ident.arm.iv import ClosedLoop, instrumental
from irb_ident.arm.processing import ArmSignals, ProcessingOptions, SignalError, regression
from irb_ident.cli.identify import main as identify_main
from irb_ident.simulated_run import track
from irb_model.arm_plant import ArmPlant
from irb_model.control import PdController
from irb_model.regressor import BaseParameters, StandardModel, random_states, realisability
from irb_model.resources import config_path
from irb_model.robots import load_robot
from irb_model.simulator import MeasurementOptions, PlantSimulator
from irb_model.urdf import with_dynamics

RATE = 1000.0
DURATION = 24.0
TX40 = 'data/tx40'
# FIGAROH's held-out relative RMSE on the TX40 record, fit [0, 26250), validate [26250, 37500), at 500 Hz
# (../shared/data/README.md): the number to beat on every joint.
FIGAROH_HELD_OUT = (0.101, 0.116, 0.202, 0.128, 0.417, 0.209)


def _reference(arm, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A multi-sine per joint (three incommensurate frequencies each, 0.1-0.9 Hz) around the middle of the working
    range, 0.25-0.45 of its half-width: every joint moves, and no two joints move alike. (q, qd, qdd)."""
    rng = np.random.default_rng(4)
    middle = np.clip((arm.limits['lower'] + arm.limits['upper']) / 2, -1.0, 1.0)
    half = np.minimum((arm.limits['upper'] - arm.limits['lower']) / 2, 2.0)
    frequencies = rng.uniform(0.1, 0.9, (arm.n, 3))
    amplitudes = rng.uniform(0.25, 0.45, (arm.n, 3)) * half[:, None] / 3
    phases = rng.uniform(0, 2 * np.pi, (arm.n, 3))
    angle = 2 * np.pi * frequencies[None] * t[:, None, None] + phases[None]
    omega = 2 * np.pi * frequencies
    return (middle + np.sum(amplitudes * np.sin(angle), axis=2), np.sum(amplitudes * omega * np.cos(angle), axis=2),
            -np.sum(amplitudes * omega**2 * np.sin(angle), axis=2))


def _loop(arm) -> ClosedLoop:
    """PD + gravity (5 Hz bandwidth) tracking _reference at 1 kHz for DURATION s."""
    t = np.arange(int(DURATION * RATE)) / RATE
    return ClosedLoop(PdController.from_bandwidth(arm, 5.0), t, _reference(arm, t))


def _simulate(arm, measurement: MeasurementOptions | None = None, seed: int = 1) -> tuple[np.ndarray, ...]:
    """The arm under _loop (irb_ident.simulated_run.track, as irb-excite runs it): t, measured q, applied torque
    (the torque held over the step before each sample, as a drive reports it)."""
    loop = _loop(arm)
    sim = PlantSimulator(ArmPlant(arm), 1.0 / RATE, arm.limits['effort'], measurement, seed, loop.reference[0][0],
                         loop.reference[1][0])
    record = track(sim, loop.t, loop.reference, loop.controller)
    assert sim.saturated_steps == 0, 'the run stays inside the effort limits'
    return loop.t, record.q, record.u


@pytest.fixture(scope='module')
def irb140(irb140_without_stribeck):
    """The IRB 140 without Stribeck friction (the identified model has none unless --stribeck)."""
    return irb140_without_stribeck


@pytest.fixture(scope='module')
def clean_run(irb140):
    return _simulate(irb140)


@pytest.fixture(scope='module')
def clean_ols(irb140, clean_run):
    """identify_arm on the noise-free run, OLS, default processing: its training regression is the one
    irb_ident.arm.processing.regression builds from the record with the default options."""
    t, q, tau = clean_run
    return identify_arm(irb140, ArmSignals.from_record(t, q, tau, irb140.joint_names), estimator='ols')


@pytest.fixture(scope='module')
def tx40_signals():
    samples = motor_csv(f'{TX40}/pos_read_data.csv', f'{TX40}/curr_data.csv', f'{TX40}/tx40.urdf', 5000.0,
                        np.array([0.0, -np.pi / 2, np.pi / 2, 0.0, 0.0, 0.0]))
    arm = load_robot(f'{TX40}/tx40.urdf')
    make = lambda a, b: ArmSignals.from_record(samples.t, samples.q, samples.effort, arm.joint_names, (a, b))  # noqa: E731
    return arm, make(0, 26250), make(26250, 37500)


def test_standard_regressor_is_the_inverse_dynamics() -> None:
    """W(q, qd, qdd) theta = ArmModel.inverse_dynamics for the IRB 140 and for the TX40 with its coupled wrist (a
    motor's friction and rotor inertia loading both joints it drives), on random states."""
    for name in ('irb140', f'{TX40}/tx40.urdf'):
        arm = load_robot(name)
        arm = arm.with_drives(offset=np.linspace(-0.5, 0.5, arm.n), coulomb=arm.drives.coulomb + 1.0,
                              viscous=arm.drives.viscous + 0.3, rotor_inertia=arm.drives.rotor_inertia + 1e-4)
        for stribeck in (True, False):
            if not stribeck:  # the model without the Stribeck column describes an arm without the effect
                arm = arm.with_drives(stribeck_static=arm.drives.coulomb.copy())
            standard = StandardModel(arm, stribeck=stribeck)
            q, qd, qdd = random_states(arm, 30, seed=2)
            expected = np.concatenate([arm.inverse_dynamics(*state) for state in zip(q, qd, qdd, strict=True)])
            computed = standard.regressor(q, qd, qdd) @ standard.values()
            assert np.max(np.abs(computed - expected)) <= 1e-10 * np.max(np.abs(expected)), (name, stribeck)
            assert realisability(standard, standard.values()) == []
        # the model rebuilt from its own standard parameters has the same dynamics
        again = StandardModel(arm).arm_with(StandardModel(arm).values())
        assert np.allclose(again.inverse_dynamics(q[0], qd[0], qdd[0]), arm.inverse_dynamics(q[0], qd[0], qdd[0]),
                           rtol=1e-12, atol=1e-12)


def test_base_parameters_count_and_combinations() -> None:
    """36 rigid-body base parameters (test_arm, Khalil and Bennis) + the rotor inertias of joints 3-6 (joint 1's
    adds to link 1's inertia about its axis, joint 2's to link 2's) + viscous, Coulomb, offset per joint = 58 of
    84; with Stribeck 6 more. W_b theta_b = W theta exactly."""
    arm = load_robot('irb140')
    standard = StandardModel(arm)
    base = BaseParameters.of(standard)
    assert (standard.p, base.count) == (84, 58)
    assert BaseParameters.of(StandardModel(arm, stribeck=True)).count == 64
    q, qd, qdd = random_states(arm, 40, seed=7)
    w = standard.regressor(q, qd, qdd)
    theta = standard.values()
    assert np.allclose(base.columns(w) @ base.values(theta), w @ theta, rtol=0, atol=1e-10 * np.abs(w @ theta).max())
    words = dict(zip(base.names, base.expressions(), strict=True))
    assert 'joint_1.Ia' in words['link_1.Izz'] and 'joint_2.Ia' in words['link_2.Iyy']
    a2 = 0.36  # the IRB 140's upper arm: link 3's mass reaches joint 2 at a2, its inertia at a2^2
    assert f'+ {a2:.4g} link_3.m' in words['link_2.mz'] and f'+ {a2 ** 2:.4g} link_3.m' in words['link_2.Iyy']
    assert set(base.unidentifiable()) >= {'link_1.m', 'link_1.mx', 'link_1.my', 'link_1.mz'}
    # the TX40's coupled wrist with its path (motor 6 into joint 5) free: 3 more columns (Ia, fv, fc), 61 base
    # parameters like FIGAROH's; its tied values reproduce the model's torques, so 'tied' is a special case
    tx40 = load_robot(f'{TX40}/tx40.urdf')
    free = StandardModel(tx40, coupling='free')
    assert free.names[-3:] == ('joint_5.Ia_from_joint_6', 'joint_5.fv_from_joint_6', 'joint_5.fc_from_joint_6')
    assert (free.p, BaseParameters.of(free).count, BaseParameters.of(StandardModel(tx40)).count) == (87, 61, 58)
    q, qd, qdd = random_states(tx40, 20, seed=3)
    expected = np.concatenate([tx40.inverse_dynamics(*state) for state in zip(q, qd, qdd, strict=True)])
    computed = free.regressor(q, qd, qdd) @ free.values()
    assert np.allclose(computed, expected, rtol=0, atol=1e-10 * np.abs(expected).max())


def test_noise_free_simulation_recovers_the_base_parameters(irb140, clean_ols) -> None:
    """The simulated IRB 140 (RK4 at 1 kHz, PD + gravity, no noise): the base parameters within 0.1 % in the norm
    (||theta_b - theta_b,true|| <= 1e-3 ||theta_b,true||); the lag found is the half sample by which the torque
    reported at a sample (held over the step before it: zero-order hold) trails the state, within 0.1 sample."""
    result = clean_ols
    truth = result.base.values(StandardModel(irb140).values())
    assert np.linalg.norm(result.estimate.theta - truth) <= 1e-3 * np.linalg.norm(truth)
    # and one by one: every base parameter that carries at least 1 % of the torques (|theta_i| >= s_i, the
    # acceptance policy's significance value 0.01 ||y|| / ||W_i||) within 0.1 % of its true value
    significance = 0.01 * np.linalg.norm(result.train.y) / np.linalg.norm(result.train.w, axis=0)
    carried = np.abs(truth) >= significance
    assert carried.sum() >= 15, 'the inertias, masses and friction that move the arm'
    relative = np.abs(result.estimate.theta - truth)[carried] / np.abs(truth)[carried]
    assert relative.max() <= 1e-3, dict(zip(np.array(result.base.names)[carried], relative.round(5), strict=True))
    assert abs(result.train.lag - 0.5 / RATE) <= 0.1 / RATE


def test_a_torque_lag_is_found_and_removed(irb140, clean_run) -> None:
    """The torque logged 4 ms late (4 samples): the estimate finds it within one sample, and removing it gives
    the same parameters as the aligned record (within the 0.1 % rule)."""
    t, q, tau = clean_run
    late = np.vstack([np.repeat(tau[:1], 4, axis=0), tau[:-4]])
    signals = ArmSignals.from_record(t, q, late, irb140.joint_names)
    result = identify_arm(irb140, signals, estimator='ols')
    assert abs(result.train.lag - 0.004) <= 1.0 / RATE  # (4.5 samples: 4 late, half a sample by the hold)
    truth = result.base.values(StandardModel(irb140).values())
    assert np.linalg.norm(result.estimate.theta - truth) <= 1e-3 * np.linalg.norm(truth)
    ignored = identify_arm(irb140, signals, estimator='ols', options=ProcessingOptions(lag_s=0.0))
    assert ignored.train_metrics.rmse[1] > 10 * result.train_metrics.rmse[1], 'the lag costs accuracy when ignored'


def _filtered_noise_std(sigma: float, cutoffs: tuple[float, ...], rate: float, order: int = 4) -> float:
    """The standard deviation of white noise sigma after the zero-phase Butterworth low-passes at `cutoffs` in
    cascade (the processing's filters of the torque): sigma sqrt(sum h_k^2), h the cascade's impulse response."""
    impulse = np.zeros(20001)
    impulse[10000] = 1.0
    for cutoff in cutoffs:
        impulse = scipy.signal.sosfiltfilt(scipy.signal.butter(order, cutoff, fs=rate, output='sos'), impulse)
    return sigma * float(np.sqrt(np.sum(impulse**2)))


def test_held_out_error_at_the_noise_floor(irb140) -> None:
    """Sensor noise (1e-5 rad, encoder 1e-6 rad) and 0.5 N m white torque noise: the held-out torque RMSE of every
    joint, on the rows where its drives move (a reversing drive sticks, which the Coulomb model cannot say), at the
    default 20 Hz metric band, within 1.2x of the noise floor and not below 0.9x of it (no fit can predict noise),
    and WLS no worse than 1.05x OLS. The floor is the true model's own held-out error on the same rows: the
    torque noise that survives the metric's filters (the q cut-off's low-pass at 2 x 20 Hz, then the parallel
    filter at 20 Hz: sigma sqrt(sum h^2) of the cascade's impulse response; the truth is not below 0.9x of it)
    plus what the position noise differentiated up to 40 Hz puts into the prediction."""
    sigma = 0.5
    # 2e-6 rad position noise, 1e-6 rad steps (a 20-bit motor encoder behind a 120:1 gear resolves 5e-8 rad).
    # Velocity noise 1e-4 rad/s: the PD's kd turns it into white command torque up to the q cut-off, which
    # band-limited q cannot predict (at 1e-3 rad/s joint 2 measured 1.22x).
    t, q, tau = _simulate(irb140, MeasurementOptions(2e-6, 1e-4, 1e-6, 1e-5, sigma), seed=3)
    train, held_out = split(ArmSignals.from_record(t, q, tau, irb140.joint_names), 0.3)
    first = identify_arm(irb140, train, held_out, estimator='ols')
    band = first.validation.band
    assert band == pytest.approx(ProcessingOptions().metric_band_hz)
    torque_floor = _filtered_noise_std(sigma, (2 * band, band), RATE)
    standard = StandardModel(irb140)
    moving = first.validation.select(~first.validation.resting)
    truth = joint_metrics(moving, first.base.values(standard.values()), irb140.joint_names)
    floor = np.array(truth.rmse)
    assert np.all(floor >= 0.9 * torque_floor), (floor, torque_floor)
    for estimator, result in (('ols', first), ('wls', first.with_estimator('wls'))):
        rmse = np.array(result.validation_moving_metrics.rmse)
        assert np.all(rmse <= 1.2 * floor) and np.all(rmse >= 0.9 * floor), (estimator, rmse, floor)
    assert np.all(np.array(first.with_estimator('wls').validation_moving_metrics.rmse)
                  <= 1.05 * np.array(first.validation_moving_metrics.rmse))


def test_real_tx40_beats_the_other_toolbox_held_out(tx40_signals) -> None:
    """The real Stäubli TX40 record (motor side, coupled wrist), FIGAROH's split and processing settings, metrics
    at its 100 Hz band on every held-out row: the relative RMSE below FIGAROH's on every joint, for WLS and for the
    physically consistent estimate (the wrist's coupling path with its own friction and inertia, as FIGAROH's
    three wrist columns); the consistent one is realisable while WLS, realised with the URDF's other parameters,
    is not."""
    arm, train, held_out = tx40_signals
    # FIGAROH's own processing choices for this record (its TX40_config.yaml): q low-passed at 100 Hz, 500 Hz
    options = ProcessingOptions(cutoff_hz=100.0, rate_hz=500.0, rest_speed=0.0, metric_band_hz=100.0)
    first = identify_arm(arm, train, held_out, estimator='wls', options=options)
    for estimator, result in (('wls', first), ('consistent', first.with_estimator('consistent'))):
        assert math.isclose(result.validation_metrics.band_hz, 100.0)
        relative = np.array(result.validation_metrics.rel_rmse)
        assert np.all(relative < FIGAROH_HELD_OUT), (estimator, relative.round(3))
        problems = realisation_problems(result.base, result.estimate, result.base.standard.values())
        assert (problems == []) == (estimator == 'consistent'), problems


def test_real_tx40_with_the_defaults_beats_the_other_toolbox_at_its_band(tx40_signals) -> None:
    """The defaults only (no dataset-specific flag: the cut-off and whether resting rows are dropped chosen on
    time folds of the training part), held-out error at FIGAROH's 100 Hz metric band on its split: below its
    figures on every joint for OLS, WLS and the physically consistent estimate; the report says what was chosen
    and why, the candidates' fold errors in the JSON."""
    arm, train, held_out = tx40_signals
    first = identify_arm(arm, train, held_out, 'wls', options=ProcessingOptions(metric_band_hz=100.0), choose=True)
    assert first.validation.band == pytest.approx(100.0)
    assert first.warnings[0].startswith('processing chosen by held-out error over 3 time folds'), first.warnings
    choice = first.as_json()['processing_choice']
    scores = {(c['cutoff_hz'], c['rest_speed']): c['rel_rmse'] for c in choice['candidates']}
    assert len(scores) == 6 and scores[(choice['cutoff_hz'], choice['rest_speed'])] == min(scores.values())
    for estimator in ('ols', 'wls', 'consistent'):
        result = first if estimator == 'wls' else first.with_estimator(estimator)
        relative = np.array(result.validation_metrics.rel_rmse)
        assert np.all(relative < FIGAROH_HELD_OUT), (estimator, relative.round(3))


def test_consistent_estimate_fits_like_wls_when_the_data_allow(clean_ols) -> None:
    """On noise-free data the realisable optimum is (nearly) the truth: the consistent estimate predicts the
    torques as well as WLS (within 1 %) and is realisable; OLS and WLS, two projections of the same y, predict
    within twice the OLS residual of each other (on the regression of the noise-free run, default processing)."""
    base, data = clean_ols.base, clean_ols.train
    a, b, c = ols(data), wls(data), consistent(data)
    scale = np.linalg.norm(data.y)
    assert np.linalg.norm(data.w @ (a.theta - b.theta)) <= 2 * np.linalg.norm(data.y - data.w @ a.theta)
    assert np.linalg.norm(data.y - data.w @ c.theta) <= 1.01 * np.linalg.norm(data.y - data.w @ b.theta) + 1e-6 * scale
    assert realisability(base.standard, c.standard) == []


def test_instrumental_variables_remove_the_closed_loop_bias(irb140) -> None:
    """1e-4 rad position and 1e-2 rad/s velocity noise fed back by the PD, q low-passed at 60 Hz (so noise reaches
    qdd): OLS is biased (errors in the variables, correlated with the torque through the loop), IV with the
    simulated twin's regressor as instruments is not: its parameter error below half of OLS's."""
    t, q, tau = _simulate(irb140, MeasurementOptions(1e-4, 1e-2, 0.0, 0.0, 0.5), seed=5)
    base = BaseParameters.of(StandardModel(irb140))
    signals = ArmSignals.from_record(t, q, tau, irb140.joint_names)
    options = ProcessingOptions(cutoff_hz=60.0)
    data = regression(signals, base, options)
    truth = base.values(StandardModel(irb140).values())
    iv = instrumental(data, signals, _loop(irb140), options)
    least_squares = ols(data)
    error = {e.estimator: np.linalg.norm(e.theta - truth) / np.linalg.norm(truth) for e in (iv, least_squares)}
    assert error['iv'] < 0.5 * error['ols'], error
    assert np.all(np.isfinite(iv.std)) and iv.std.shape == truth.shape


def test_averaging_over_periods_divides_the_noise_by_sqrt_k() -> None:
    """K = 8 periods of a periodic record with white torque noise sigma: the average keeps the periodic signal
    exactly and leaves noise of sigma / sqrt(8) (its sample standard deviation within 5 %: 2000 values, relative
    spread 1 / sqrt(2 x 2000) = 1.6 %, so 5 % is three spreads)."""
    rate, period, periods, sigma = 1000.0, 1.0, 8, 0.4
    t = np.arange(int(periods * period * rate)) / rate
    q = np.column_stack([np.sin(2 * np.pi * t / period), 0.5 * np.cos(4 * np.pi * t / period)])
    clean = np.column_stack([3.0 * np.cos(2 * np.pi * t / period), np.sin(4 * np.pi * t / period)])
    noisy = clean + np.random.default_rng(0).normal(0.0, sigma, clean.shape)
    averaged = ArmSignals.from_record(t, q, noisy, ('joint_1', 'joint_2')).averaged(int(period * rate))
    assert averaged.q.shape == (1000, 2) and np.allclose(averaged.q, q[:1000], atol=1e-12)
    remaining = np.std(averaged.tau - clean[:1000])
    assert abs(remaining - sigma / math.sqrt(periods)) <= 0.05 * sigma / math.sqrt(periods)
    with pytest.raises(SignalError, match='at least 2 periods'):
        ArmSignals.from_record(t[:1500], q[:1500], noisy[:1500], ('joint_1', 'joint_2')).averaged(1000)


def test_bad_records_give_one_line_errors(irb140, clean_run) -> None:
    t, q, tau = clean_run
    resting = q.copy()
    resting[:, 2] = resting[0, 2]
    with pytest.raises(SignalError, match='joint_3 did not move'):
        ArmSignals.from_record(t, resting, tau, irb140.joint_names)
    broken = q.copy()
    broken[500, 4] = math.nan
    with pytest.raises(SignalError, match='q is not finite at sample 500'):
        ArmSignals.from_record(t, broken, tau, irb140.joint_names)
    with pytest.raises(SignalError, match='at least 100'):
        ArmSignals.from_record(t[:50], q[:50], tau[:50], irb140.joint_names)
    back = t.copy()
    back[1000:] -= 0.5
    with pytest.raises(SignalError, match='stamps go back at sample 1000'):
        ArmSignals.from_record(back, q, tau, irb140.joint_names)
    # a 0.5 s hole is not refused but never bridged: two segments, their samples as they were
    jumpy = t.copy()
    jumpy[1000:] += 0.5
    split = ArmSignals.from_record(jumpy, q, tau, irb140.joint_names)
    assert split.breaks == (1000,) and np.allclose(split.q, q, rtol=0, atol=1e-12), split.breaks
    assert '1 gap longer than 20 steps split the record' in split.notes[0], split.notes


def test_the_command_end_to_end(tmp_path, irb140, clean_run, capsys) -> None:
    """irb-identify BAG --model arm --json: the documented fields; --out writes a URDF that load_robot reads
    back and whose dynamics predict the torques as the estimate does; a bag missing a joint and a truncated bag
    exit 2 with one line."""
    t, q, tau = clean_run
    stride = 2  # 500 Hz is plenty for the command's plumbing and halves the bag
    bag = write_arm_bag(tmp_path / 'run', t[::stride], q[::stride], None, tau[::stride], irb140.joint_names)
    urdf = tmp_path / 'robot.urdf'
    urdf.write_text(with_dynamics(irb140.urdf(), irb140))  # the fixture's arm: no Stribeck
    out = tmp_path / 'identified.urdf'
    code = identify_main([str(bag), '--model', 'arm', '--robot', str(urdf), '--holdout', '0.25',
                          '--estimator', 'consistent', '--json', '--out', str(out)])
    report = json.loads(capsys.readouterr().out)
    assert code == 0, report
    for key in ('n_samples', 'n_base', 'cond', 'base_parameters', 'train', 'validation', 'lag_s', 'warnings'):
        assert key in report
    assert report['n_base'] == 58 and len(report['base_parameters']) == 58
    assert set(report['base_parameters'][0]) >= {'name', 'value', 'std'}
    for part in ('train', 'validation'):
        assert report[part]['joints'] == list(irb140.joint_names) and len(report[part]['rel_rmse']) == 6
        assert report[part]['rate_hz'] > 0
    assert max(report['validation_moving']['rel_rmse']) < 0.01, 'noise-free: the held-out torques are predicted'
    identified = load_robot(str(out))
    states = random_states(irb140, 5, seed=9)
    for state in zip(*states, strict=True):
        assert np.allclose(identified.inverse_dynamics(*state), irb140.inverse_dynamics(*state),
                           rtol=0.02, atol=0.02 * np.abs(irb140.inverse_dynamics(*state)).max())
    five = write_arm_bag(tmp_path / 'five', t[::stride], q[::stride, :5], None, tau[::stride, :5],
                         irb140.joint_names[:5])
    assert identify_main([str(five), '--model', 'arm', '--robot', 'irb140']) == 2
    assert 'joint_6' in capsys.readouterr().err
    mcap = next(bag.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    assert identify_main([str(bag), '--model', 'arm', '--robot', 'irb140']) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if not line.startswith('  ')]
    assert len(errors) == 1 and errors[0].startswith('irb-identify:'), errors  # progress lines are indented


def test_designed_excitation_run_and_iv_from_the_command_line(tmp_path, capsys) -> None:
    """The user's route: the shipped IRB 140 excitation (irb_ident's excitations/irb140.yaml, irb-excite --design)
    run on the simulated arm by irb-excite into a bag, identified by irb-identify --estimator iv (its loop from the
    bag's excitation.yaml): the held-out torque of the moving rows within 1.2x WLS's on every joint (IV trades a
    little variance for no bias), the instruments' loop refused without the trajectory file."""
    from irb_ident.cli.excite import main as excite_main

    bag = tmp_path / 'run'
    assert excite_main(['--trajectory', str(config_path('irb_ident', 'excitations/irb140.yaml')), '--bag', str(bag),
                        '--periods', '2',
                        '--torque-noise', '0.3', '--position-noise', '1e-5', '--seed', '2']) == 0
    capsys.readouterr()
    reports = {}
    for estimator in ('wls', 'iv'):
        assert identify_main([str(bag), '--model', 'arm', '--robot', 'irb140', '--holdout', '0.3', '--estimator',
                              estimator, '--json']) == 0
        reports[estimator] = json.loads(capsys.readouterr().out)
    assert reports['iv']['estimator'] == 'iv' and reports['iv']['n_base'] == 58
    assert reports['iv']['cond'] < 50, 'the designed excitation keeps the base regressor well conditioned'
    wls_error, iv_error = (np.array(reports[e]['validation_moving']['rmse']) for e in ('wls', 'iv'))
    assert np.all(iv_error <= 1.2 * wls_error), (iv_error, wls_error)
    (bag / 'excitation.yaml').unlink()
    assert identify_main([str(bag), '--model', 'arm', '--robot', 'irb140', '--estimator', 'iv']) == 2
    assert 'excitation.yaml' in capsys.readouterr().err
