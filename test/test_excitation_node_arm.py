"""excitation_node with a trajectory file drives the simulated arm over DDS (lockstep, composed with sim_node) exactly
as irb-excite --trajectory does offline."""

from __future__ import annotations

import numpy as np

from irb_bags import read_arm_run
from irb_ident.arm.design import DesignLimits, design_excitation
from irb_ident.arm.trajectory_file import ExcitationTrajectory
from irb_ident.cli.excite import main as excite_main
from irb_model.robots import load_robot


def test_excitation_node_runs_a_trajectory_file_like_irb_excite(compose, tmp_path) -> None:
    arm = load_robot('irb140')
    design = design_excitation(arm, 4.0, 3, DesignLimits.of_arm(arm), samples=40, starts=1, max_iterations=20)
    path = ExcitationTrajectory.of_design('irb140', arm, design, periods=1).save(tmp_path / 'traj.yaml')
    log = tmp_path / 'run.npz'
    start = design.series.sample(0.0)[0][0].tolist()
    run = compose({'sim_node': {'robot': 'irb140', 'mode': 'lockstep', 'duration': 4.0, 'initial_positions': start,
                                'trajectory_log': str(log)},
                   'excitation_node': {'trajectory': str(path), 'autostart': True}})
    assert run.wait(timeout=120) == 0, run.output()
    assert 'lockstep stalls 0' in run.output() and 'periods of 4 s' in run.output()
    bag = tmp_path / 'offline'
    assert excite_main(['--trajectory', str(path), '--bag', str(bag), '--periods', '1']) == 0
    offline = read_arm_run(bag)
    with np.load(log) as data:
        q, effort = data['q_measured'], data['effort']
    assert q.shape == offline.q.shape == (4001, 6)
    # The same loop, but not bit for bit: the node evaluates the reference per state at t = stamp 1e-9, irb-excite
    # for the whole run at once, and last-bit differences flip sign(q dot) of the drives resting at the start for a
    # step (measured: 1.3e-5 rad at most after, 0.2 % RMS of the torque), against a tracking error of 1e-2 rad.
    assert np.max(np.abs(q - offline.q)) < 1e-4
    rms = np.sqrt(np.mean((effort - offline.effort) ** 2, axis=0) / np.mean(offline.effort**2, axis=0))
    assert np.all(rms < 0.01), rms
    assert np.max(np.abs(q - design.series.sample(offline.t)[0])) < 0.1
