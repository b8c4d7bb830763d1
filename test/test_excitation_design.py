"""The whole-arm excitation design (irb_ident.arm.design), its trajectory file and irb-excite --robot.

Every tolerance comes from the maths: a function f with |f''| <= M sampled every dt can exceed the largest of its
samples between them by at most M dt^2 / 8 (a parabola through the peak), so a check at 1 kHz bounds a 4 kHz
grid by that much; sums of the Fourier series' harmonics are exact to rounding (1e-12 here).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from irb_bags import read_arm_run
from irb_ident.arm.design import (
    DesignLimits,
    ExcitationProblem,
    check,
    design_excitation,
    figures,
    single_sine_excitation,
    single_threaded_blas,
)
from irb_ident.arm.trajectory_file import ExcitationTrajectory, TrajectoryError, load_trajectory
from irb_ident.cli.excite import main as excite_main
from irb_ident.excitation import FourierSeries
from irb_model.regressor import BaseParameters, StandardModel, random_states
from irb_model.robots import load_robot

PERIOD = 10.0
CHECK_RATE = 1000.0  # Hz, the design's own check
FINE_RATE = 4000.0  # Hz, this test's grid: every check point and three more between each pair


@pytest.fixture(scope='module')
def arm():
    return load_robot('irb140')


@pytest.fixture(scope='module')
def base(arm):
    return BaseParameters.of(StandardModel(arm))


@pytest.fixture(scope='module')
def limits(arm):
    return DesignLimits.of_arm(arm)


@pytest.fixture(scope='module')
def design(arm, limits, base):
    return design_excitation(arm, PERIOD, 5, limits, seed=0, check_rate=CHECK_RATE, base=base)


@pytest.fixture(scope='module')
def sine(arm, limits):
    return single_sine_excitation(arm, PERIOD, limits, check_rate=CHECK_RATE)


def _excess(values: np.ndarray, dt: float) -> np.ndarray:
    """M dt_check^2 / 8 per column, M the largest |second derivative| of the fine samples (second differences)."""
    second = np.abs(np.diff(values, 2, axis=0)) / dt**2
    return second.max(axis=0) * (1.0 / CHECK_RATE) ** 2 / 8


def test_limits_are_the_descriptions_numbers(arm, limits):
    """The defaults, computed here from the description's limits: 0.1 rad off each end, 80 % of the speeds, half the
    acceleration effort_i / M_ii(0) gives a joint alone at the zero pose, 80 % of the efforts, floor 0.1 m, base
    cylinder 0.3 m, RMS speed 20 % of the (reduced) speed limit."""
    own = arm.limits
    assert np.allclose(limits.lower, own['lower'] + 0.1, atol=1e-15)
    assert np.allclose(limits.upper, own['upper'] - 0.1, atol=1e-15)
    assert np.allclose(limits.motion.velocity, 0.8 * own['velocity'], rtol=1e-15)
    inertia = np.diag(arm.mass_matrix(np.zeros(6)))
    assert np.allclose(limits.motion.acceleration, 0.5 * own['effort'] / inertia, rtol=1e-15)
    assert np.allclose(limits.effort, 0.8 * own['effort'], rtol=1e-15)
    assert (limits.floor, limits.base_radius, limits.frame) == (0.1, 0.3, 'flange')
    assert np.allclose(limits.rms_speed, 0.2 * 0.8 * own['velocity'], rtol=1e-15)


def test_design_keeps_every_limit_on_a_fine_grid(arm, limits, design):
    series = design.series
    dt = 1.0 / FINE_RATE
    t = np.arange(0.0, series.period, dt)
    q, qd, qdd = series.sample(t)
    w = series.base_omega * np.arange(1, series.harmonics + 1)
    angle = t[:, None, None] * w[None, None, :]
    # the next two derivatives, in closed form: q''' and q''''
    jerk = (-(series.a * w**2)[None] * np.cos(angle) - (series.b * w**2)[None] * np.sin(angle)).sum(axis=2)
    snap = ((series.a * w**3)[None] * np.sin(angle) - (series.b * w**3)[None] * np.cos(angle)).sum(axis=2)
    step = (1.0 / CHECK_RATE) ** 2 / 8
    m = limits.motion
    assert np.all(q >= limits.lower - np.abs(qdd).max(axis=0) * step)
    assert np.all(q <= limits.upper + np.abs(qdd).max(axis=0) * step)
    assert np.all(np.abs(qd) <= m.velocity + np.abs(jerk).max(axis=0) * step)
    assert np.all(np.abs(qdd) <= m.acceleration + np.abs(snap).max(axis=0) * step)
    # torque: the smooth part (rigid body, armature, viscous) bends at most as its second differences say; the
    # Coulomb + Stribeck part jumps at a reversal, where a check point may miss the Stribeck excess
    tau = np.array([arm.inverse_dynamics(*state) for state in zip(q, qd, qdd, strict=True)])
    friction = np.array([arm.friction(v) for v in qd])
    drives = arm.drives
    viscous = drives.viscous * qd
    stribeck = np.maximum(drives.stribeck_static, drives.coulomb) - drives.coulomb
    slack = _excess(tau - friction + viscous, dt) + stribeck
    assert np.all(np.abs(tau) <= limits.effort + slack), np.max(np.abs(tau) / limits.effort, axis=0)
    xyz = np.array([arm.forward_kinematics(state, 'flange')[:3, 3] for state in q])
    radius = np.hypot(xyz[:, 0], xyz[:, 1])
    assert np.all(xyz[:, 2] >= limits.floor - _excess(xyz[:, 2:], dt)[0])
    assert np.all(radius >= limits.base_radius - _excess(radius[:, None], dt)[0])
    # mean(q'^2) of harmonics up to H is exact on any grid of more than 2H points per period
    assert np.all(np.sqrt(np.mean(qd**2, axis=0)) >= limits.rms_speed * (1 - 1e-12))
    assert design.check.ok and design.scale <= 1.0


def test_design_starts_and_ends_at_rest_and_is_periodic(design):
    series = design.series
    period = series.period
    for t in (0.0, period, 3 * period):
        q, qd, qdd = (x[0] for x in series.sample(t))
        assert np.all(np.abs(qd) < 1e-12) and np.all(np.abs(qdd) < 1e-12)
        assert np.allclose(q, series.sample(0.0)[0][0], atol=1e-12)
    t = np.random.default_rng(1).uniform(0.0, period, 50)
    for now, later in zip(series.sample(t), series.sample(t + 2 * period), strict=True):
        assert np.allclose(now, later, atol=1e-11)
    assert design.series.harmonics == 5 and math.isclose(period, PERIOD)


def test_condition_number_beats_one_sine_per_joint(arm, limits, design, sine, base):
    """Measured (seed 0): the design 9.99 (scaled; 152 unscaled); one sine per joint at 0.1 Hz within the same limits
    2.3e16 (1.6e18), numerically singular, for all joints move in phase; joint j at harmonic j instead 1107
    (1.5e4)."""
    mine = design.figures
    assert mine.cond_scaled <= 100.0, mine
    for baseline in (sine, single_sine_excitation(arm, PERIOD, limits, check_rate=CHECK_RATE, distinct=True)):
        assert check(arm, baseline, limits.without_rms(), CHECK_RATE).ok and math.isclose(baseline.period, PERIOD)
        theirs = figures(base, baseline)
        assert mine.cond_scaled * 10 <= theirs.cond_scaled, (mine, theirs)
        assert mine.cond * 10 <= theirs.cond, (mine, theirs)
        assert mine.logdet_scaled > theirs.logdet_scaled


def _ols_errors(base: BaseParameters, series: FourierSeries, effort: np.ndarray, seed: int) -> tuple[float, float]:
    """OLS on the base regressor of one period at 200 Hz with white torque noise of 1 % of each effort limit:
    (median relative error of the base parameters whose nominal value is not zero, relative torque error of the
    estimate over 500 random states of the working space, a design-neutral weighting of all of them)."""
    t = np.arange(0.0, series.period, 1.0 / 200.0)
    w = base.columns(base.standard.regressor(*series.sample(t)))
    theta = base.values(base.standard.values())
    noise = np.random.default_rng(seed).standard_normal((len(t), len(effort))) * 0.01 * effort
    with single_threaded_blas():  # a 12000 x 58 solve: OpenBLAS's threads cost more than they save here
        estimate = np.linalg.lstsq(w, w @ theta + noise.ravel(), rcond=None)[0]
    nonzero = np.abs(theta) > 1e-9
    relative = np.median(np.abs(estimate - theta)[nonzero] / np.abs(theta[nonzero]))
    reference = base.columns(base.standard.regressor(*random_states(base.standard.arm, 500, seed=7)))
    torque = np.linalg.norm(reference @ (estimate - theta)) / np.linalg.norm(reference @ theta)
    return float(relative), float(torque)


def test_ols_parameter_errors_smaller_than_one_sines(arm, design, sine, base):
    """Measured (seeds 1, 2): the design's median relative error 2.8 %, 3.4 % and torque error over the working
    space 1.3 %, 1.0 %; the sine's 420x, 240x and 1.4e4, 9.1e3 (the noise amplified along its near-null space)."""
    effort = np.asarray(arm.limits['effort'])
    for seed in (1, 2):
        mine, theirs = _ols_errors(base, design.series, effort, seed), _ols_errors(base, sine, effort, seed)
        assert mine[0] * 10 < theirs[0] and mine[1] * 10 < theirs[1], (mine, theirs)


def test_design_is_deterministic_with_a_seed(arm, limits, base):
    runs = [design_excitation(arm, 4.0, 2, limits.without_rms(), samples=40, starts=1, seed=5, max_iterations=8,
                              check_rate=200.0, base=base).series for _ in range(2)]
    assert np.array_equal(runs[0].x, runs[1].x)


def test_gradient_matches_finite_differences(arm, limits, base):
    problem = ExcitationProblem(arm, limits, 2 * math.pi / 4.0, 2, 24, base)
    problem._stribeck[:] = 0.0  # the Stribeck excess in the torque limit has no gradient by design
    x = problem.series(np.random.default_rng(3).normal(0.0, 0.3, problem.size)).x
    gradient, jacobian = problem.derivatives(x)
    h = 1e-6
    for i in np.random.default_rng(4).choice(problem.size, 6, replace=False):
        step = np.zeros(problem.size)
        step[i] = h
        up, down = problem.value(x + step), problem.value(x - step)
        assert math.isclose((up['objective'] - down['objective']) / (2 * h), gradient[i], rel_tol=1e-5, abs_tol=1e-7)
        assert np.allclose((up['constraints'] - down['constraints']) / (2 * h), jacobian[:, i], rtol=1e-5, atol=1e-6)


def test_trajectory_file_round_trips(arm, design, tmp_path):
    trajectory = ExcitationTrajectory.of_design('irb140', arm, design, periods=4)
    path = trajectory.save(tmp_path / 'traj.yaml')
    loaded = load_trajectory(path, arm)
    for name in ('offsets', 'a', 'b'):
        assert np.array_equal(getattr(loaded.series, name), getattr(design.series, name))
    assert loaded.series.base_omega == design.series.base_omega
    assert (loaded.robot, loaded.joints, loaded.periods) == ('irb140', arm.joint_names, 4)
    assert np.array_equal(loaded.limits.lower, design.limits.lower)
    assert np.array_equal(loaded.limits.rms_speed, design.limits.rms_speed)
    assert loaded.figures == design.figures.as_dict()
    t = np.arange(0.0, 2.5, 1 / 333.0)  # any rate
    for mine, theirs in zip(loaded.sample(t), design.series.sample(t), strict=True):
        assert np.array_equal(mine, theirs)
    assert np.allclose(loaded.start, design.series.sample(0.0)[0][0], atol=0)
    assert len(loaded.times(500.0)) == 4 * 10 * 500 + 1


def _edited(path, tmp_path, change) -> str:
    data = yaml.safe_load(path.read_text())
    change(data)
    target = tmp_path / 'edited.yaml'
    target.write_text(yaml.safe_dump(data))
    return target


def test_trajectory_file_errors_name_the_problem(arm, design, tmp_path):
    path = ExcitationTrajectory.of_design('irb140', arm, design, periods=1).save(tmp_path / 'traj.yaml')
    cases = [
        (lambda d: d.pop('a'), "missing key 'a'"),
        (lambda d: d['a'][2].__setitem__(0, d['a'][2][0] + 0.1), 'not at rest'),
        (lambda d: d.__setitem__('b', [row[:2] for row in d['b']]), 'b must have shape (6, 5)'),
        (lambda d: d.__setitem__('period', 11.0), 'must be 1 / frequency'),
        (lambda d: d['limits'].__setitem__('velocity', [9.0] * 6), 'limits.velocity of joint_1 (9) is beyond'),
        (lambda d: d.__setitem__('joints', ['a', 'b', 'c', 'd', 'e', 'f']), "are not the arm's"),
        (lambda d: (d.__setitem__('a', (3 * np.array(d['a'])).tolist()),
                    d.__setitem__('b', (3 * np.array(d['b'])).tolist())), 'outside its limits'),
    ]
    for change, message in cases:
        with pytest.raises(TrajectoryError, match=message.replace('(', r'\(').replace(')', r'\)')):
            load_trajectory(_edited(path, tmp_path, change), arm)
    (tmp_path / 'bad.yaml').write_text('a: [1, 2\n')
    with pytest.raises(TrajectoryError, match='not valid YAML at line'):
        load_trajectory(tmp_path / 'bad.yaml')


def test_irb_excite_runs_the_trajectory_on_the_simulated_arm(arm, design, tmp_path, capsys):
    path = ExcitationTrajectory.of_design('irb140', arm, design, periods=3).save(tmp_path / 'traj.yaml')
    bag = tmp_path / 'bag'
    assert excite_main(['--trajectory', str(path), '--bag', str(bag), '--periods', '1', '--rate', '500',
                        '--torque-noise', '0.01', '--seed', '2']) == 0
    assert capsys.readouterr().out.strip() == str(bag)
    run = read_arm_run(bag)
    assert run.joints == arm.joint_names and len(run) == 10 * 500 + 1 and run.rate == pytest.approx(500.0)
    reference = design.series.sample(run.t)[0]
    # PD + gravity at 5 Hz tracks within about v / (2 pi 5 Hz) of the speeds, here 0.1 rad at most
    assert np.max(np.abs(run.q - reference)) < 0.1
    assert np.all(np.abs(run.effort) <= np.asarray(arm.limits['effort']))
    assert np.array_equal(run.effort[0], np.zeros(6))  # the JointState convention: no torque before the first step
    assert (bag / 'excitation.yaml').read_text() == path.read_text()


def test_irb_excite_design_writes_a_loadable_file_with_a_progress_line(arm, tmp_path, capsys):
    out = tmp_path / 'small.yaml'
    assert excite_main(['--robot', 'irb140', '--design', '--harmonics', '2', '--period', '4', '--samples', '40',
                        '--starts', '1', '--max-iterations', '5', '--rms-fraction', '0', '--rate', '200',
                        '--out', str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == str(out)
    assert 'design: start 1/1 iteration   1: cond' in captured.err and 'one sine per joint' in captured.err
    assert load_trajectory(out, arm, rate=200.0).series.harmonics == 2


def test_irb_excite_arm_errors_are_one_line(tmp_path, capsys):
    assert excite_main(['--trajectory', str(tmp_path / 'missing.yaml'), '--bag', str(tmp_path / 'bag')]) == 2
    assert capsys.readouterr().err.strip().count('\n') == 0
    with pytest.raises(SystemExit):
        excite_main(['--robot', 'irb140'])
