"""Payload identification (irb_ident.arm.payload, ROS-free): the part an arm carries, from at most 10 s of its
designed excitation with the part and the arm's model without it; logs from irb_sim.logs (the arm with the part
along the motion, torque noise 0.05 N m, position noise 2e-5 rad)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from irb_bags import write_arm_bag
from irb_ident.arm.payload import identify_payload
from irb_ident.arm.processing import ArmSignals, SignalError
from irb_ident.arm.trajectory_file import load_trajectory
from irb_ident.cli.identify import main as identify_main
from irb_model.arm import LoadData
from irb_model.resources import config_path
from irb_model.robots import load_robot
from irb_model.urdf import with_dynamics
from irb_sim.logs import LogOptions, realistic_log

SECONDS = 10.0  # the budget of motion
NOISE = LogOptions(position_noise=2e-5, torque_noise=0.05)


def _box(mass: float, sides: tuple[float, float, float]) -> tuple[float, ...]:
    """The inertia about its centre of a homogeneous box (ixx iyy izz ixy ixz iyz) [kg m^2]."""
    a, b, c = sides
    return (mass * (b * b + c * c) / 12, mass * (a * a + c * c) / 12, mass * (a * a + b * b) / 12, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(('robot', 'excitation', 'load'), [
    ('irb140', 'irb140', LoadData(5.0, (0.0, 0.0, 0.05), _box(5.0, (0.1, 0.1, 0.1)))),
    ('irb140', 'irb140', LoadData(3.0, (0.06, -0.03, 0.09), _box(3.0, (0.2, 0.1, 0.05)))),
    ('irb4600_60_205', 'irb4600_60_205', LoadData(50.0, (0.0, 0.0, 0.15), _box(50.0, (0.3, 0.3, 0.3)))),
], ids=['irb140-5kg', 'irb140-off-centre', 'irb4600-50kg'])
def test_the_payload_is_found_within_2_percent_and_5_mm(robot: str, excitation: str, load: LoadData) -> None:
    """The issue's targets: mass within 2 %, centre of mass within 5 mm on every axis; the standard deviations
    the fit gives cover the error within 4 sigma (they are what a user judges an estimate by)."""
    empty = load_robot(robot)
    empty = empty.with_drives(stribeck_static=empty.drives.coulomb.copy())
    motion = load_trajectory(config_path('irb_ident', f'excitations/{excitation}.yaml'), empty).sample
    log = realistic_log(empty.with_payload(load), motion, SECONDS, NOISE, seed=2)
    signals = ArmSignals.from_record(log.t, log.q, log.tau, empty.joint_names)
    found = identify_payload(empty, signals)
    assert abs(found.mass - load.mass) <= 0.02 * load.mass, found.summary()
    error = np.abs(np.array(found.com) - load.com)
    assert np.all(error <= 5e-3), found.summary()
    assert abs(found.mass - load.mass) <= 4 * found.mass_std + 1e-9 and np.all(error <= 4 * np.array(found.com_std)
                                                                              + 1e-9), found.summary()
    assert found.load_data().frame == 'flange' and 'payload at flange: mass' in found.summary()


def test_the_payload_is_found_with_an_identified_arm_model(irb140_without_stribeck) -> None:
    """What a user has is not the true arm but an identified one: the IRB 140 identified (physically consistent)
    from 20 s of its designed excitation without the part (the same noises), then the 5 kg part from 10 s with
    it: mass within 2 %, centre of mass within 5 mm, as with the true arm. The identified model's own error
    enters the residual; its rigid-body part is what the payload's columns share."""
    from irb_ident.arm.identify import identify_arm, split

    arm = irb140_without_stribeck
    motion = load_trajectory(config_path('irb_ident', 'excitations/irb140.yaml'), arm).sample
    empty_log = realistic_log(arm, motion, 20.0, NOISE, seed=5)
    train, held_out = split(ArmSignals.from_record(empty_log.t, empty_log.q, empty_log.tau, arm.joint_names), 0.3)
    identified = identify_arm(arm, train, held_out, 'consistent').identified_arm()
    load = LoadData(5.0, (0.0, 0.0, 0.05), _box(5.0, (0.1, 0.1, 0.1)))
    log = realistic_log(arm.with_payload(load), motion, SECONDS, NOISE, seed=2)
    found = identify_payload(identified, ArmSignals.from_record(log.t, log.q, log.tau, arm.joint_names))
    assert abs(found.mass - load.mass) <= 0.02 * load.mass, found.summary()
    assert np.all(np.abs(np.array(found.com) - load.com) <= 5e-3), found.summary()


def test_no_part_and_a_motion_that_cannot_tell_are_refused(irb140_without_stribeck) -> None:
    """Without a part the mass comes out within its noise of zero: refused in one line (not above 5 standard
    deviations), as is a motion of joint 1 alone, which leaves the mass undetermined (rank, or the same test)."""
    arm = irb140_without_stribeck
    motion = load_trajectory(config_path('irb_ident', 'excitations/irb140.yaml'), arm).sample
    log = realistic_log(arm, motion, SECONDS, NOISE, seed=3)
    with pytest.raises(SignalError, match='not above 5 standard deviations') as refused:
        identify_payload(arm, ArmSignals.from_record(log.t, log.q, log.tau, arm.joint_names))
    assert '\n' not in str(refused.value)

    def joint_1_only(t: np.ndarray):
        q, qd, qdd = motion(t)
        q[:, 1:], qd[:, 1:], qdd[:, 1:] = q[0, 1:], 0.0, 0.0
        return q, qd, qdd

    carried = arm.with_payload(LoadData(5.0, (0.0, 0.0, 0.05), _box(5.0, (0.1, 0.1, 0.1))))
    log = realistic_log(carried, joint_1_only, SECONDS, NOISE, seed=3)
    with pytest.raises(SignalError, match='does not determine the payload|not above 5 standard deviations'):
        identify_payload(arm, ArmSignals(log.q, log.tau, 1000.0, arm.joint_names))


def test_the_command_prints_the_load_data_and_writes_pbrc_nodes_parameters(tmp_path, irb140_without_stribeck,
                                                                           capsys) -> None:
    """irb-identify BAG --model payload --robot URDF --json --out load.yaml: the estimate as JSON and a params file
    pbrc_node reads (payload.mass, payload.com, payload.inertia); without --robot, exit 2 with one line."""
    arm = irb140_without_stribeck
    load = LoadData(5.0, (0.0, 0.0, 0.05), _box(5.0, (0.1, 0.1, 0.1)))
    motion = load_trajectory(config_path('irb_ident', 'excitations/irb140.yaml'), arm).sample
    log = realistic_log(arm.with_payload(load), motion, SECONDS, NOISE, seed=2)
    bag = write_arm_bag(tmp_path / 'run', log.t, log.q, log.qd, log.tau, arm.joint_names)
    urdf = tmp_path / 'arm.urdf'
    urdf.write_text(with_dynamics(arm.urdf(), arm))
    out = tmp_path / 'load.yaml'
    assert identify_main([str(bag), '--model', 'payload', '--robot', str(urdf), '--json', '--out', str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert abs(report['mass'] - 5.0) <= 0.1 and report['frame'] == 'flange' and report['out'] == str(out)
    written = yaml.safe_load(out.read_text())['pbrc_node']['ros__parameters']
    assert written['payload.mass'] == pytest.approx(report['mass']) and len(written['payload.inertia']) == 6
    assert identify_main([str(bag), '--model', 'payload']) == 2
    assert capsys.readouterr().err.strip().count('\n') == 0
