"""The whole-arm cycles, ROS-free: the IRB 140's pick and place and grinding under the
passivity-based law and the baselines, against bounds derived from the gains and the model error."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from irb_control.arm_scenarios import (
    CYCLES,
    NOISE,
    build_cycle,
    controller_factory,
    lyapunov_bound,
    run_cycle,
)
from irb_control.pbrc import ArmPbrcModel
from irb_model.simulator import MeasurementOptions

QUIET = MeasurementOptions()  # no noise: the bounds below are about the model error alone


@pytest.fixture(scope='module')
def pick(irb140):
    return build_cycle('irb140', 'pick_and_place', irb140)


@pytest.fixture(scope='module')
def runs(irb140, pick):
    """Each (controller, noise) run once for the module."""
    cache = {}

    def run(name: str, measurement: MeasurementOptions = QUIET):
        key = (name, measurement)
        if key not in cache:
            cache[key] = run_cycle(pick, controller_factory(name, pick, irb140, irb140), irb140,
                                   measurement=measurement)
        return cache[key]
    return run


def test_pick_and_place_meets_the_targets_with_the_true_model(runs, pick) -> None:
    """With the simulator's noise: tool path RMS during motion <= 0.1 mm (the issue's target), the payload held
    through the cycle, the torques within the limits, and PD + gravity with the same feedback at least 10x worse."""
    pbrc, pd = runs('pbrc-true', NOISE), runs('pd-equal', NOISE)
    assert pbrc.rms_path_error <= 1e-4
    assert pbrc.lost_at is None and pbrc.torque_ratio < 1.0
    assert pd.rms_path_error >= 10 * pbrc.rms_path_error
    grip, release = pick.events[0][0], pick.events[1][0]
    assert pick.payload.mass == 5.0 and 0 < grip < release < pick.duration


def _model_error_bound(result, cycle, true_arm, model_arm) -> np.ndarray:
    """arm_scenarios.lyapunov_bound with d = Y (theta - theta_hat) and M taken on the reference (the errors are
    1e-4 rad), the load carried at each time in both the plant and the model."""
    omega = 2 * math.pi * CYCLES[cycle.robot].bandwidth
    k_torque = omega * ArmPbrcModel(model_arm).inertia  # K' = K diag(M(0)) of the controller's model, K = omega
    grip, release = cycle.events[0][0], cycle.events[1][0]
    times = result.run.t[::5]
    disturbances, masses = [], []
    for t, (q, qd, qdd) in zip(times, zip(*cycle.reference.sample(times), strict=True), strict=True):
        load = cycle.payload if grip <= t < release else None
        plant, model = ArmPbrcModel(true_arm.with_payload(load)), ArmPbrcModel(model_arm.with_payload(load))
        disturbances.append(plant.model_torque(q, qd, qdd, qd) - model.model_torque(q, qd, qdd, qd))
        masses.append(plant.arm.mass_matrix(q))
    return lyapunov_bound(k_torque, omega, np.array(disturbances), np.array(masses))


@pytest.mark.parametrize('name, factor', [('pbrc-20%', 0.8), ('pbrc+20%', 1.2)])
def test_the_error_under_model_error_stays_within_the_lyapunov_bound(runs, pick, irb140, name, factor) -> None:
    """Every standard parameter 20 % off: each joint's error over the whole cycle (pick and release included)
    within the bound of arm_scenarios.lyapunov_bound; the bound is no decoration: the error reaches at least a
    tenth of it on the joint with the largest error."""
    result = runs(name)
    model = controller_factory(name, pick, irb140, irb140).model
    bound = _model_error_bound(result, pick, irb140, model)
    error = np.abs(result.run.error).max(axis=0)
    assert np.all(error <= bound), (error, bound)
    worst = int(np.argmax(error))
    assert error[worst] >= 0.1 * bound[worst]


def test_the_robust_term_shrinks_the_error_under_model_error(runs) -> None:
    """rho = 0.25 |theta_hat| bounds |theta - theta_hat| for the -20 % and +20 % models (0.2 |theta| <= 0.25
    |theta_hat| for theta_hat = 0.8 theta; 1/6 |theta_hat| for 1.2 theta): the robust term lowers the path error
    RMS of each."""
    for name in ('pbrc-20%', 'pbrc+20%'):
        assert runs(f'{name}-robust').rms_path_error < runs(name).rms_path_error


def test_computed_torque_with_the_true_model_tracks_to_the_sampling_error(runs, irb140, pick) -> None:
    """u = ID(q, q', q_d'' - kd q~' - kp q~) with the exact model and no noise leaves q~'' + kd q~' + kp q~ = the
    zero-order hold's error alone: well below the PBRC's error with a 20 % model error. Without Coulomb friction:
    with it, computed torque (friction fed forward at q_d') sticks where a joint stops, its feedback below the
    breakaway torque (joint 4 of this cycle: 2e-4 rad), which PBRC's friction at v = q_d' - lambda q~ avoids."""
    zero = np.zeros(6)
    smooth = irb140.with_drives(coulomb=zero, stribeck_static=zero)
    factory = controller_factory('computed-torque', pick, smooth, smooth)
    result = run_cycle(pick, factory, smooth, measurement=QUIET)
    assert result.max_joint_error < 0.05 * runs('pbrc-20%').max_joint_error
    stuck = run_cycle(pick, controller_factory('computed-torque', pick, irb140, irb140), irb140, measurement=QUIET)
    assert stuck.max_joint_error > 5 * runs('pbrc-true').max_joint_error


def test_a_grasp_too_weak_for_the_part_loses_it_at_the_pick(irb140, pick) -> None:
    """A grasp holding less than the part's weight (5 kg: 49 N) drops it at the first step after the grip closes;
    the arm then carries nothing and the cycle goes on."""
    weak = replace(pick, hold_force=0.9 * pick.payload.mass * 9.81)
    result = run_cycle(weak, controller_factory('pbrc-true', weak, irb140, irb140), irb140, measurement=QUIET)
    grip = pick.events[0][0]
    assert result.lost_at is not None and grip < result.lost_at <= grip + 2e-3


def test_grinding_deflects_the_tool_by_the_process_force_over_the_stiffness(irb140) -> None:
    """Quasi-statically, K' lambda q~ = J^T F (the law's static balance with an exact model), so the tool moves by
    dx = J (lambda K')^-1 J^T F. Over the grind the error stays within that compliance times the largest force
    (normal F_n plus a burr of up to F_n, tangential mu F_n plus the burr: a safe peak) plus the motion error
    without force (the approach's), and exceeds half the compliance times the steady force (the force acts)."""
    cycle = build_cycle('irb140', 'grinding', irb140, seed=3)
    result = run_cycle(cycle, controller_factory('pbrc-true', cycle, irb140, irb140), irb140, measurement=QUIET)
    settings = CYCLES['irb140']
    omega = 2 * math.pi * settings.bandwidth
    stiffness = omega * omega * ArmPbrcModel(irb140).inertia  # lambda K'
    start, end = cycle.process.start, cycle.process.end
    grinding = (result.run.t > start + 0.1) & (result.run.t < end - 0.1)
    normal, mu = settings.normal_force, 0.5
    steady = np.array([0.0, -mu * normal, normal])
    peak = np.array([0.0, -(mu + 1) * normal, 2 * normal])
    largest, smallest = 0.0, math.inf
    for q in result.run.q_d[grinding][::50]:
        jacobian = irb140.jacobian(q)[:3]
        compliance = jacobian @ np.diag(1.0 / stiffness) @ jacobian.T
        largest = max(largest, float(np.linalg.norm(compliance @ peak)))
        smallest = min(smallest, float(np.linalg.norm(compliance @ steady)))
    approach = result.run.t < cycle.time('approach', end=True)
    floor = float(np.max(result.path_error[approach]))
    assert np.max(result.path_error[grinding]) <= largest + floor
    assert np.median(result.path_error[grinding]) >= 0.5 * smallest


def test_irb_experiments_arm_writes_the_table_and_refuses_unknown_names(tmp_path, irb140, run_process) -> None:
    """irb-experiments --arm with a given model: table.txt with the row and the verdict line, results.csv with
    one row per controller; an unknown robot or controller is one line, exit code non-zero."""
    import csv

    from irb_common.processes import find_executable

    model = tmp_path / 'irb140.urdf'
    model.write_text(irb140.urdf())
    command = [find_executable('irb-experiments'), '--arm', '--robots', 'irb140', '--cycles', 'pick_and_place',
               '--identified-arm', f'irb140={model}', '--out', str(tmp_path / 'out'), '--no-plots', '--jobs', '1']
    done = run_process([*command, '--controllers', 'pbrc-identified,pd-equal'], capture_output=True, text=True,
                       timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    table = (tmp_path / 'out' / 'table.txt').read_text()
    assert 'irb140   pick_and_place  pbrc-identified' in table and 'target >= 10x: met' in table
    with open(tmp_path / 'out' / 'results.csv') as handle:
        rows = list(csv.DictReader(handle))
    assert [r['controller'] for r in rows] == ['pbrc-identified', 'pd-equal']
    assert float(rows[0]['rms_path_error_m']) <= 1e-4 and rows[0]['payload_lost_at_s'] == ''
    for bad, message in (('--controllers', 'pbrc-magic'), ('--robots', 'irb999')):
        refused = run_process([*command, bad, message], capture_output=True, text=True, timeout=120)
        assert refused.returncode != 0 and 'unknown' in refused.stderr + refused.stdout, refused.stderr
