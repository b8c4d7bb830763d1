"""Safety of the identification path (ROS-free): a torque log in the wrong unit, of another length, with gaps or
duplicated rows is refused by merge-torque before it can reach a model; an arm model far from the one a controller
holds is refused; a joint that moves only by its noise is named and nothing is identified."""

from __future__ import annotations

import math
import re
from pathlib import Path

import fault_table
import numpy as np
import pytest

from irb_bags import BagError, write_arm_bag
from irb_bags.csv_import import CsvError, motor_csv
from irb_bags.torque_merge import GAIN_BAND, MAX_GAP, MIN_OVERLAP, merge_torque, read_torque_log
from irb_ident.arm.processing import ProcessingOptions
from irb_model.robots import load_robot

STEP = 0.004  # s: the EGM cycle, the step of both logs
CLOCKS = 123.456  # s: the joint log's clock minus the controller's
TX40 = 'data/tx40'


def _motion(arm, s: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, qd, qdd at motion times s [s]: per joint three sines of incommensurate frequencies in 0.1-0.7 Hz
    (`seed` draws them), 0.1-0.2 rad each, about the middle of the working range: no period within minutes, so
    the alignment has one answer."""
    rng = np.random.default_rng(seed)
    middle = np.clip((arm.limits['lower'] + arm.limits['upper']) / 2, -1.0, 1.0)
    omega = 2 * np.pi * rng.uniform(0.1, 0.7, (arm.n, 3))
    amplitude, phase = rng.uniform(0.1, 0.2, (arm.n, 3)), rng.uniform(0, 2 * np.pi, (arm.n, 3))
    angle = omega[None] * s[:, None, None] + phase[None]
    return (middle + np.sum(amplitude * np.sin(angle), axis=2), np.sum(amplitude * omega * np.cos(angle), axis=2),
            -np.sum(amplitude * omega**2 * np.sin(angle), axis=2))


def _torque(arm, s: np.ndarray, seed: int = 1) -> np.ndarray:
    return np.array([arm.inverse_dynamics(*state) for state in zip(*_motion(arm, s, seed), strict=True)])


def _joint_bag(folder: Path, arm, start: float, stop: float) -> Path:
    """The joint log of motion times [start, stop) on the PC's clock (motion time + CLOCKS), no efforts."""
    s = np.arange(start, stop, STEP)
    q, qd, _ = _motion(arm, s, 1)
    return write_arm_bag(folder / 'joints', s + CLOCKS, q, qd, np.zeros_like(q), arm.joint_names)


def _write_log(path: Path, s: np.ndarray, torque: np.ndarray, joints) -> Path:
    path.write_text('time,joint,torque\n' + ''.join(f'{t:.4f},{j},{torque[k, i]:.5f}\n' for k, t in enumerate(s)
                                                   for i, j in enumerate(joints)))
    return path


def _log(path: Path, arm, start: float, stop: float, seed: int = 1, scale=1.0) -> Path:
    """The controller's torque log of motion times [start, stop) on its own clock (= motion time): the torque of
    the motion of `seed` (1: the joint log's), times `scale`."""
    s = np.arange(start, stop, STEP)
    return _write_log(path, s, scale * _torque(arm, s, seed), arm.joint_names)


@pytest.mark.faults
def test_merge_torque_correlation_is_a_coefficient_over_the_overlap(tmp_path, irb140) -> None:
    """The joint log spans motion times 10-30 s. The right torque log inside a longer one (0-60 s), cut to 5 s
    (15-20 s) and overlapping half of it (20-45 s) are each aligned to a tenth of the step with a correlation
    coefficient in (0.999, 1] (the log is the model's own torque: only the rounding and the band-limited
    derivatives, 3e-4 of the acceleration inside the filter's edges, differ) and the overlap reported (the joint
    log's span with efforts, to one step); two periods of a periodic excitation align at the full overlap, not one
    period off; the torque of an unrelated 120 s motion is refused with a coefficient within [-1, 1]."""
    bag = _joint_bag(tmp_path, irb140, 10.0, 30.0)
    cases = {'longer': (0.0, 60.0, 20.0), 'cut to 5 s': (15.0, 20.0, 5.0), 'partial': (20.0, 45.0, 10.0)}
    for name, (start, stop, overlap) in cases.items():
        log = _log(tmp_path / f'{name}.csv', irb140, start, stop)
        report = merge_torque(bag, log, tmp_path / f'merged {name}', irb140)
        assert abs(report.offset - CLOCKS) < 0.1 * STEP, (name, report)
        assert 0.999 < report.correlation <= 1.0, (name, report)
        # the last sample is at stop - STEP; a sample at either end may fall on either side of the refined offset
        assert abs(report.overlap - (overlap - STEP)) <= STEP + 1e-9, (name, report)
    # a periodic excitation (the designed one, 10 s period): one period off, the logs overlap by half and correlate
    # as well; the full overlap must win (it did not when the lag maximised r alone)
    t, q, qd, _, tau = _designed_run(irb140, 1.0 / STEP, 21.0)
    periodic = write_arm_bag(tmp_path / 'periodic', t + CLOCKS, q, qd, np.zeros_like(q), irb140.joint_names)
    report = merge_torque(periodic, _write_log(tmp_path / 'periodic.csv', t, tau, irb140.joint_names),
                          tmp_path / 'merged periodic', irb140)
    assert abs(report.offset - CLOCKS) < 0.1 * STEP and abs(report.overlap - 21.0) <= 2 * STEP, report
    unrelated = _log(tmp_path / 'unrelated.csv', irb140, 0.0, 120.0, seed=7)
    with pytest.raises(BagError, match='does not match') as refused:
        merge_torque(bag, unrelated, tmp_path / 'merged unrelated', irb140)
    value = float(str(refused.value).split('best correlation ')[1].split()[0])
    assert -1.0 <= value < 0.5, str(refused.value)
    assert not (tmp_path / 'merged unrelated').exists()
    fault_table.record('merge-torque', 'torque logs of another length: inside a 60 s log, cut to 5 s, half '
                       'overlapping, two periods of a periodic excitation, an unrelated 120 s log', 5, 'four aligned '
                       '(offset < 0.4 ms, correlation in (0.999, 1], overlap reported), the unrelated one refused '
                       '(one line)', '0',
                       f'correlation in [-1, 1]; overlap >= {MIN_OVERLAP:g} s')


@pytest.mark.faults
def test_a_log_with_servo_jerks_matches_in_the_model_band(tmp_path, irb140) -> None:
    """A servo left with stale answers corrects with a jerk: torque steps far above the model's band. Here every
    50th cycle carries +-15x the log's RMS for one sample, which pulls the full-band coefficient below the 0.5
    threshold (r at most 1 / sqrt(1 + 15^2 / 50) = 0.43: the spikes' variance over the signal's); in the band of the
    positions' 10 Hz low-pass the spikes (random signs: white) keep 2 x 10 Hz / 250 Hz of their power, r about
    1 / sqrt(1 + 0.08 x 15^2 / 50) = 0.86: the log is merged (r above the 0.5 threshold). The peak of a slow
    motion's correlation is flat (1 - r is 1e-4 one step off at 0.7 Hz), so the spikes move it by a few ms: the
    offset is asserted within a quarter of the torque lag that identification estimates itself afterwards
    (ProcessingOptions.max_lag_s, 20 ms), which takes up the rest."""
    bag = _joint_bag(tmp_path, irb140, 10.0, 30.0)
    s = np.arange(0.0, 40.0, STEP)
    torque = _torque(irb140, s, 1)
    rms = np.sqrt(np.mean(torque**2, axis=0))
    jerks = np.zeros_like(torque)
    signs = np.random.default_rng(5).choice([-1.0, 1.0], (len(s[::50]), irb140.n))  # white: no line in the band
    jerks[::50] = 15.0 * rms * signs
    full_band = np.mean([np.corrcoef(torque[:, j], torque[:, j] + jerks[:, j])[0, 1] for j in range(irb140.n)])
    assert full_band < 0.5, full_band  # what the merge refused before it judged the band too
    log = _write_log(tmp_path / 'jerky.csv', s, torque + jerks, irb140.joint_names)
    report = merge_torque(bag, log, tmp_path / 'merged', irb140)
    assert abs(report.offset - CLOCKS) < ProcessingOptions().max_lag_s / 4 and report.correlation > 0.5, report
    fault_table.record('merge-torque', 'a torque log with servo jerks (a one-sample spike every 50 cycles, full-band '
                       'r < 0.5)', 1, f'merged: correlation {report.correlation:.3f} in the model band, offset '
                       f'within {abs(report.offset - CLOCKS) * 1e3:.2f} ms', '0',
                       'offset < 5 ms (a quarter of the lag identification searches), r > 0.5')


@pytest.mark.faults
def test_merge_torque_refuses_gaps_and_duplicated_rows(tmp_path, irb140) -> None:
    """A 4 s hole in the torque log is refused, naming its length, where it is and the line after it; a longer
    step than MAX_GAP is refused, one just below it is not; a time row given twice (the second 160 N m off) is
    refused naming both lines; times going back (a restarted log) are refused."""
    joints = irb140.joint_names
    bag = _joint_bag(tmp_path, irb140, 0.0, 20.0)
    s = np.arange(0.0, 20.0, STEP)
    torque = _torque(irb140, s)
    k = np.arange(len(s))
    hole = (k < 2000) | (k >= 3000)  # samples of 8.000-11.996 s missing
    with pytest.raises(BagError, match=r'a gap of 4\.004 s after 7\.996 s \(line 12002;'):
        merge_torque(bag, _write_log(tmp_path / 'hole.csv', s[hole], torque[hole], joints), tmp_path / 'm1', irb140)
    assert not (tmp_path / 'm1').exists()
    for step, refused in ((MAX_GAP - STEP, False), (MAX_GAP + STEP, True)):
        keep = np.ones(len(s), bool)
        keep[1000:1000 + round(step / STEP) - 1] = False  # one step of `step` after sample 999
        path = _write_log(tmp_path / f'gap {step:g}.csv', s[keep], torque[keep], joints)
        if refused:
            with pytest.raises(CsvError, match='a gap of'):
                read_torque_log(path, joints)
        else:
            assert len(read_torque_log(path, joints).t) == np.count_nonzero(keep)
    text = _write_log(tmp_path / 'clean.csv', s, torque, joints).read_text().splitlines()
    # line 2 + 6 k + i (text[1 + 6 k + i]) holds sample k of joint i; the first 501 samples, then sample 500 of
    # joint_2 again, 160 N m off (line 3008)
    head = text[:1 + 6 * 501]
    duplicated = tmp_path / 'duplicated.csv'
    duplicated.write_text('\n'.join(head + [f'{s[500]:.4f},joint_2,{torque[500, 1] + 160.0:.5f}']) + '\n')
    with pytest.raises(CsvError, match=r'lines 3003 and 3008 both give the torque of joint_2 at 2 s \(a duplicated '
                       'time row'):
        read_torque_log(duplicated, joints)
    backwards = tmp_path / 'backwards.csv'
    backwards.write_text('\n'.join(head + text[1:7]) + '\n')
    with pytest.raises(CsvError, match=r'line 3008 goes back in time \(0 s after 2 s\)'):
        read_torque_log(backwards, joints)
    fault_table.record('merge-torque', 'torque log with a 4 s gap, a step of MAX_GAP + 1 step, a duplicated time '
                       'row (160 N m off), times going back', 4, 'refused, one line naming the gap / both lines',
                       '0 (nothing written)', f'steps <= {MAX_GAP:g} s interpolated, longer refused')


@pytest.mark.faults
def test_merge_torque_refuses_a_log_in_the_wrong_unit(tmp_path, irb140, capsys) -> None:
    """The log scaled by 0.01 (N cm, or percent) correlates perfectly but its fitted gains are 0.01: refused,
    naming every joint; one joint x 100 names that joint only; with accept_gain the scaled log is merged and its
    gains reported. A model 30 % off in every link's mass and with a 5 kg payload it does not know (the plausible
    errors of a catalogue model) still gives gains inside GAIN_BAND."""
    joints = irb140.joint_names
    bag = _joint_bag(tmp_path, irb140, 0.0, 20.0)
    scaled = _log(tmp_path / 'scaled.csv', irb140, 0.0, 20.0, scale=0.01)
    with pytest.raises(BagError, match='not the model\'s torque in N m') as refused:
        merge_torque(bag, scaled, tmp_path / 'scaled', irb140)
    assert all(f'{joint} 0.01' in str(refused.value) for joint in joints), str(refused.value)
    assert '\n' not in str(refused.value) and not (tmp_path / 'scaled').exists()
    right = merge_torque(bag, _log(tmp_path / 'right.csv', irb140, 0.0, 20.0), tmp_path / 'right', irb140)
    # the model's own torque: the band-limited derivatives inside the filter's edges are 3e-4 of the acceleration off
    assert np.allclose(right.gains, 1.0, atol=1e-3), right
    one = _log(tmp_path / 'one.csv', irb140, 0.0, 20.0, scale=np.array([1, 100, 1, 1, 1, 1.0]))
    with pytest.raises(BagError, match=r'gain logged/model joint_2 100 \(outside'):
        merge_torque(bag, one, tmp_path / 'one', irb140)
    accepted = merge_torque(bag, scaled, tmp_path / 'accepted', irb140, accept_gain=True)
    assert np.allclose(accepted.gains, 0.01, rtol=1e-2) and (tmp_path / 'accepted').exists()
    # the command: exit 2 with the one line, or merged with --accept-gain and the gains in its summary
    from irb_bags.cli import main as bag_main
    command = ['merge-torque', str(bag), str(scaled), '--robot', 'irb140', '--out']
    assert bag_main([*command, str(tmp_path / 'cli')]) == 2 and not (tmp_path / 'cli').exists()
    assert bag_main([*command, str(tmp_path / 'cli'), '--accept-gain']) == 0
    assert 'gains logged/model 0.01' in capsys.readouterr().out
    # the truth: links 30 % heavier (inertias with them) and a 5 kg load; merged with the nominal model
    from irb_model.arm import LoadData
    from irb_model.regressor import StandardModel
    standard = StandardModel(irb140)
    theta = standard.values()
    for link in range(irb140.n):
        theta[10 * link:10 * link + 10] *= 1.3
    truth = standard.arm_with(theta).with_payload(LoadData(5.0, (0.0, 0.0, 0.1), (0.01, 0.01, 0.01, 0, 0, 0)))
    s = np.arange(0.0, 20.0, STEP)
    other = _write_log(tmp_path / 'heavier.csv', s, _torque(truth, s), joints)
    plausible = merge_torque(bag, other, tmp_path / 'heavier', irb140)
    assert all(GAIN_BAND[0] <= g <= GAIN_BAND[1] for g in plausible.gains), plausible
    assert max(plausible.gains) > 1.1, 'the heavier arm shows in the gains'
    # the real TX40 record (its URDF has no friction and no rotor inertia: the wrist's model torque is < 0.5 % of
    # its effort limit, so joints 4-6 are not judged) as a joint log and a torque log at the EGM step: merged,
    # joints 1-3 within the band; scaled by 0.01 refused
    tx40 = load_robot(f'{TX40}/tx40.urdf')
    record = motor_csv(f'{TX40}/pos_read_data.csv', f'{TX40}/curr_data.csv', f'{TX40}/tx40.urdf', 5000.0,
                       np.array([0.0, -np.pi / 2, np.pi / 2, 0.0, 0.0, 0.0]))
    every = round(STEP * 5000.0)
    t, q, tau = record.t[::every], record.q[::every], record.effort[::every]
    tx_bag = write_arm_bag(tmp_path / 'tx40', t + CLOCKS, q, np.gradient(q, STEP, axis=0), np.zeros_like(q),
                           tx40.joint_names)
    real = merge_torque(tx_bag, _write_log(tmp_path / 'tx40.csv', t, tau, tx40.joint_names), tmp_path / 'tx40m', tx40)
    assert all(GAIN_BAND[0] <= g <= GAIN_BAND[1] for g in real.gains[:3]), real
    assert all(math.isnan(g) for g in real.gains[3:]), real
    with pytest.raises(BagError, match='joint_1 0.0'):
        merge_torque(tx_bag, _write_log(tmp_path / 'tx40 scaled.csv', t, 0.01 * tau, tx40.joint_names),
                     tmp_path / 'tx40s', tx40)
    fault_table.record('merge-torque', 'torque log x 0.01 (observed: correlation 1.000, pushed, joint 2 fell 1.63 '
                       'rad); one joint x 100', 2, 'refused, one line naming the joints and gains; accept_gain '
                       'merges it', '0', f'gains in {GAIN_BAND[0]:.3g} .. {GAIN_BAND[1]:.3g}')


@pytest.mark.faults
def test_a_joint_moving_only_by_its_noise_is_refused(tmp_path, irb140, capsys) -> None:
    """The shipped IRB 140 excitation with joint 3 held at rest and 1 mrad of white position noise on it
    (observed: cond 32, here 53, accepted, the file written, its joint-3 torque 72 % wrong): ArmSignals refuses
    it naming joint_3 (its position spread is its noise: ratio ~1, against MIN_MOTION_TO_NOISE), irb-identify
    --out exits 2 with one line and writes nothing. The same record with joint 3 moving and the same noise on
    every joint, and the real TX40 record, pass."""
    from irb_ident.arm.processing import MIN_MOTION_TO_NOISE, ArmSignals, SignalError, motion_to_noise
    from irb_ident.arm.trajectory_file import load_trajectory
    from irb_ident.cli.identify import main as identify_main
    from irb_model.resources import config_path

    trajectory = load_trajectory(config_path('irb_ident', 'excitations/irb140.yaml'), irb140)  # cond 10
    s = np.arange(0.0, 20.0, 1.0 / 500.0)  # two periods at 500 Hz
    q, qd, qdd = (np.array(x) for x in trajectory.sample(s))
    noise = np.random.default_rng(3).normal(0.0, 1e-3, q.shape)
    moving = q + noise  # every joint excited, 1 mrad noise on each
    q[:, 2], qd[:, 2], qdd[:, 2] = q[0, 2], 0.0, 0.0
    still = q.copy()
    still[:, 2] += noise[:, 2]  # joint 3 at rest, its 1 mrad noise
    tau = np.array([irb140.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
    ratios = motion_to_noise(still)
    assert ratios[2] < 1.5 and np.all(np.delete(ratios, 2) > 10 * MIN_MOTION_TO_NOISE), ratios
    with pytest.raises(SignalError, match=r'^joint_3 \(spread [\d.]+ mrad, noise [\d.]+ mrad\) moves only by its '
                       'noise') as refused:
        ArmSignals.from_record(s, still, tau, irb140.joint_names)
    # both figures are the 1 mrad noise, within 3 % (10000 samples: the standard deviation's spread is 0.7 %)
    figures = [float(x) for x in re.findall(r'([\d.]+) mrad', str(refused.value))]
    assert np.allclose(figures, 1.0, rtol=0.03), str(refused.value)
    ArmSignals.from_record(s, moving, tau, irb140.joint_names)  # every joint moving: accepted
    bag = write_arm_bag(tmp_path / 'still', s, still, None, tau, irb140.joint_names)
    out = tmp_path / 'identified.urdf'
    capsys.readouterr()
    assert identify_main([str(bag), '--model', 'arm', '--robot', 'irb140', '--out', str(out)]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if not line.startswith('  ')]
    assert len(errors) == 1 and re.search(r'joint_3 \(.*\) moves only by its noise', errors[0]), errors
    assert not out.exists()
    record = motor_csv(f'{TX40}/pos_read_data.csv', f'{TX40}/curr_data.csv', f'{TX40}/tx40.urdf', 5000.0,
                       np.array([0.0, -np.pi / 2, np.pi / 2, 0.0, 0.0, 0.0]))
    tx40 = load_robot(f'{TX40}/tx40.urdf')
    ArmSignals.from_record(record.t, record.q, record.effort, tx40.joint_names)
    assert np.all(motion_to_noise(record.q) > 100 * MIN_MOTION_TO_NOISE), motion_to_noise(record.q)
    fault_table.record('identification', 'irb-identify --model arm --out, joint 3 at rest with 1 mrad noise (cond '
                       '32 observed)', 1, 'exit 2, one line naming joint_3, nothing written', '-',
                       f'position spread >= {MIN_MOTION_TO_NOISE:g}x noise per joint')


def _designed_run(arm, rate: float, duration: float) -> tuple[np.ndarray, ...]:
    """t, q, qd, qdd of the shipped IRB 140 excitation (irb-excite --design, cond 10) and its exact torque."""
    from irb_ident.arm.trajectory_file import load_trajectory
    from irb_model.resources import config_path

    trajectory = load_trajectory(config_path('irb_ident', 'excitations/irb140.yaml'), arm)
    t = np.arange(0.0, duration, 1.0 / rate)
    q, qd, qdd = (np.array(x) for x in trajectory.sample(t))
    return t, q, qd, qdd, np.array([arm.inverse_dynamics(*state) for state in zip(q, qd, qdd, strict=True)])


@pytest.mark.faults
def test_an_arm_model_is_judged_against_the_one_a_controller_holds(irb140) -> None:
    """Check 4 of the acceptance policy for the arm (acceptance.assess with grouped evidence, the rows' joints):
    the model identified from the designed excitation's exact torque scales the controller's (the same arm's) by
    1 within 1e-3 and is accepted; the one from the torque scaled by 0.01 (observed: pushed, pbrc_node dropped
    joint 2 by 1.63 rad) scales it by 0.01 on every joint and is refused naming them; the real TX40 identified
    against its frictionless URDF (joints 1-3 judged, the wrist not: the URDF predicts < 2 % of its effort limit
    there) is accepted; another robot's model is no previous model of this arm."""
    from irb_ident.acceptance import MAX_SCALE, assess
    from irb_ident.arm.identify import change_evidence, identify_arm
    from irb_ident.arm.processing import ArmSignals, ProcessingOptions

    arm = irb140.with_drives(stribeck_static=irb140.drives.coulomb.copy())  # the identified model has no Stribeck
    t, q, _, _, tau = _designed_run(arm, 250.0, 20.0)
    verdicts = {}
    for name, scale in (('right', 1.0), ('x 0.01', 0.01)):
        result = identify_arm(arm, ArmSignals.from_record(t, q, scale * tau, arm.joint_names), estimator='wls')
        evidence, before = change_evidence(result, result.estimate.theta, arm)
        verdicts[name] = assess(evidence, before)
    assert verdicts['right'].accepted and verdicts['right'].figures['scale'] < 1.001, verdicts['right']
    refused = verdicts['x 0.01']
    assert not refused.accepted and abs(refused.figures['scale'] - 100.0) < 0.1, refused
    (reason,) = [r for r in refused.reasons if r.startswith('implausible against the previous model')]
    named = dict(re.findall(r'(joint_\d) x ([\d.e+-]+)', reason))  # noise-free: 0.01 to 1e-3 of it
    assert set(named) == set(arm.joint_names) and all(abs(float(v) - 0.01) <= 1e-5 for v in named.values()), reason
    assert f'outside 1/{MAX_SCALE:g} .. {MAX_SCALE:g}' in reason
    tx40 = load_robot(f'{TX40}/tx40.urdf')
    record = motor_csv(f'{TX40}/pos_read_data.csv', f'{TX40}/curr_data.csv', f'{TX40}/tx40.urdf', 5000.0,
                       np.array([0.0, -np.pi / 2, np.pi / 2, 0.0, 0.0, 0.0]))
    real = identify_arm(tx40, ArmSignals.from_record(record.t, record.q, record.effort, tx40.joint_names,
                                                     (0, 26250)), estimator='wls',
                        options=ProcessingOptions(cutoff_hz=100.0, rate_hz=500.0))
    evidence, before = change_evidence(real, real.estimate.theta, tx40)
    verdict = assess(evidence, before)
    assert verdict.accepted and 1.0 < verdict.figures['scale'] < MAX_SCALE, verdict  # measured 1.75 (joint 1)
    with pytest.raises(ValueError, match='not a model of'):
        change_evidence(real, real.estimate.theta, irb140)
    fault_table.record('identification', 'arm model from a torque log x 0.01 judged against the controller\'s '
                       'model', 1, 'refused: every joint named (x 0.01), scale 100', '-',
                       f'each judged joint\'s torque scale within 1/{MAX_SCALE:g} .. {MAX_SCALE:g}')


def test_the_arm_plausibility_check_judges_each_joint_by_its_scale() -> None:
    """Grouped evidence, two joints with rows of their own (y = Phi theta exactly): an estimate whose joint-2
    prediction is 5x the previous model's is refused naming joint_b only (5 > MAX_SCALE); 3x is accepted with
    the figure 3; when the previous model's joint-2 prediction is below its floor that joint is not judged, and a
    previous model below the floor everywhere refuses (nothing to judge against); max_scale must be >= 1."""
    from irb_ident.acceptance import AcceptancePolicy, Evidence, assess

    rng = np.random.default_rng(2)
    groups = np.tile([0, 1], 1000)  # interleaved, as the regression's rows are (both halves see both joints)
    phi = np.zeros((2000, 2))
    phi[groups == 0, 0], phi[groups == 1, 1] = rng.standard_normal(1000), rng.standard_normal(1000)
    previous = np.array([2.0, 1.0])

    def verdict(factor: float, floor=(0.0, 0.0)):
        theta = np.array([2.0, factor])
        evidence = Evidence(('a', 'b'), theta, phi, phi @ theta, groups=groups, group_names=('joint_a', 'joint_b'),
                            group_floor=np.array(floor))
        return assess(evidence, previous)

    refused = verdict(5.0)
    assert not refused.accepted and refused.figures['scale'] == pytest.approx(5.0)
    (reason,) = refused.reasons
    assert 'joint_b x 5' in reason and 'joint_a' not in reason, reason
    accepted = verdict(3.0)
    assert accepted.accepted and accepted.figures['scale'] == pytest.approx(3.0)
    # joint_b's previous prediction has RMS 1.0 (unit-variance rows, prev 1): a floor of 1.5 leaves it unjudged
    assert verdict(5.0, (0.0, 1.5)).accepted
    nothing = verdict(5.0, (10.0, 10.0))
    assert not nothing.accepted and 'nothing to judge' in nothing.reasons[0]
    with pytest.raises(ValueError, match='max_scale must be >= 1'):
        AcceptancePolicy(max_scale=0.5)
