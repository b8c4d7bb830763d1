"""The Monte-Carlo robustness study (irb_control.robustness) and the grid engine (irb_control.engine): model errors
that keep every link a rigid body, payloads scaled as stated, and the same numbers from local processes and from a
Dask cluster started here (ROS-free)."""

from __future__ import annotations

import csv
import subprocess

import numpy as np
import pytest

from irb_common.processes import find_executable
from irb_control.robustness import (
    RobustnessSpec,
    format_summary,
    perturbed,
    run_study,
    scaled_load,
    summary_rows,
    with_payload_factor,
)
from irb_model.errors import InputError
from irb_model.regressor import StandardModel
from irb_model.robots import load_robot

SPEC = RobustnessSpec('irb140', ('pick_and_place',), samples=2, payloads=(1.0,), model_error=0.2, seed=3)


def test_a_model_error_scales_each_link_as_one_body_and_each_drive_parameter_alone() -> None:
    """Each link's ten inertial parameters change by one factor (m, m c, I about the joint all scale: the same
    body, heavier or lighter), drive parameters by their own; the factors' logs have the stated spread."""
    arm = load_robot('irb140')
    standard = StandardModel(arm)
    nominal = standard.values()
    same, change = perturbed(arm, 0.0, np.random.default_rng(1))
    assert np.array_equal(StandardModel(same).values(), nominal) and change == 0.0
    logs = []
    for seed in range(40):
        model, change = perturbed(arm, 0.2, np.random.default_rng(seed))
        values = StandardModel(model).values()
        for link in range(arm.n):
            block, base = standard.link_block(values, link), standard.link_block(nominal, link)
            ratio = block[base != 0.0] / base[base != 0.0]
            assert np.allclose(ratio, ratio[0], rtol=1e-9), 'one factor per link'
            logs.append(np.log(ratio[0]))
        assert change == pytest.approx(max(abs(np.exp(x) - 1.0) for x in logs[-arm.n:]), rel=1e-9)
    # 240 draws of N(0, 0.2^2): the sample deviation within 15 % of 0.2 (its standard error is 0.2 / sqrt(480))
    assert np.std(logs) == pytest.approx(0.2, rel=0.15) and abs(np.mean(logs)) < 3 * 0.2 / np.sqrt(len(logs))


def test_payload_factors_scale_the_part_or_the_grinder() -> None:
    from irb_control.arm_scenarios import build_cycle

    arm = load_robot('irb140')
    pick = build_cycle('irb140', 'pick_and_place', arm, 1)
    heavier = with_payload_factor(pick, 1.5)
    assert heavier.payload.mass == pytest.approx(1.5 * pick.payload.mass)
    assert heavier.payload.com == pick.payload.com
    assert np.allclose(heavier.payload.inertia, 1.5 * np.array(pick.payload.inertia))
    assert [load for _, load in heavier.events] == [heavier.payload, None]
    assert with_payload_factor(pick, 0.0).events == () and scaled_load(pick.payload, 0.0) is None
    with pytest.raises(InputError, match='payload factors'):
        RobustnessSpec(payloads=(-1.0,))
    with pytest.raises(InputError, match='model_error'):
        RobustnessSpec(model_error=2.0)


@pytest.fixture(scope='module')
def local_results():
    return run_study(SPEC, jobs=2)


def test_the_study_is_reproducible_and_its_table_says_what_ran(local_results) -> None:
    assert len(local_results) == 2 and [r.sample for r in local_results] == [0, 1]
    assert run_study(SPEC, jobs=1) == local_results, 'the same seeds, the same numbers (also one process)'
    assert local_results[0].model_change != local_results[1].model_change, 'two different model errors'
    (kind, factor, runs, median, p95, largest, path_max, within, lost, torque), = summary_rows(SPEC, local_results)
    rms = [r.rms_path_error for r in local_results]
    assert (kind, factor, runs) == ('pick_and_place', 1.0, 2) and largest == max(rms)
    assert median == pytest.approx(np.mean(rms)) and min(rms) <= p95 <= largest
    assert path_max >= largest > 0.0 and 0.0 < torque <= 1.0 + 1e-12
    assert within == np.mean(np.array(rms) <= 1e-4) and lost == sum(r.lost_at is not None for r in local_results)
    assert '2 model errors' in format_summary(SPEC, local_results)


@pytest.mark.integration  # worker processes and irb-experiments as a child process
def test_a_dask_cluster_gives_the_local_numbers(local_results, tmp_path) -> None:
    """A local Dask cluster of two worker processes started here: run_study and `irb-experiments --arm
    --monte-carlo --scheduler` on it give what the local processes gave, to the bit."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert run_study(SPEC, scheduler=address) == local_results
        command = [find_executable('irb-experiments'), '--arm', '--monte-carlo', '2', '--robots', 'irb140',
                   '--cycles', 'pick_and_place', '--controllers', 'pbrc-identified', '--payloads', '1',
                   '--model-error', '0.2', '--seed', '3', '--scheduler', address, '--out', str(tmp_path),
                   '--no-plots']
        done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f'on the Dask cluster at {address}' in done.stdout
    with open(tmp_path / 'robustness.csv') as handle:
        rows = list(csv.DictReader(handle))
    assert [float(row['rms_path_error_m']) for row in rows] == pytest.approx(
        [r.rms_path_error for r in local_results], rel=1e-8)  # the CSV's 9 digits
    assert (tmp_path / 'robustness.txt').read_text().startswith('Monte-Carlo robustness')
