"""Models and load data on their way into a simulator or a controller (ROS-free): one validation on every model
load (irb_model.validation through irb_model.robots.load_robot), model files read only when they are regular
files of a bounded size, load data within what the robot can carry, and the parameter plumbing's rules."""

from __future__ import annotations

import contextlib
import math
import os
import threading
import xml.etree.ElementTree as ElementTree
from array import array
from pathlib import Path

import fault_table
import numpy as np
import pytest

from irb_common.parameters import ParamSpec, check_params_files
from irb_model.arm import LoadData
from irb_model.params import load_joint6_params
from irb_model.resources import MAX_MODEL_BYTES
from irb_model.robots import description_payloads, list_robots, load_robot, robot_description
from irb_model.validation import LOAD_MASS_MARGIN, MASS_FACTOR, arm_length, load_problems

TX40 = Path(__file__).resolve().parent.parent / 'data' / 'tx40'
IRB140 = load_robot('irb140')
LINK_2_MASS = robot_description('irb140').links[1].mass


def edited_urdf(tmp_path: Path, name: str, edit) -> Path:
    """irb140's URDF with `edit(root)` applied, written to tmp_path/name."""
    root = ElementTree.fromstring(IRB140.urdf())
    edit(root)
    path = tmp_path / name
    path.write_text(ElementTree.tostring(root, encoding='unicode'))
    return path


def inertial_set(link: str, element: str, **values: str):
    def edit(root: ElementTree.Element) -> None:
        target = root.find(f"link[@name='{link}']/inertial/{element}")
        for key, value in values.items():
            target.set(key, value)
    return edit


def scaled_links(factor: float):
    """Every link's mass and inertia times `factor`: the same shapes, realisable, heavier or lighter."""
    def edit(root: ElementTree.Element) -> None:
        for inertial in root.iter('inertial'):
            mass = inertial.find('mass')
            mass.set('value', repr(float(mass.get('value')) * factor))
            inertia = inertial.find('inertia')
            for key, value in inertia.attrib.items():
                inertia.set(key, repr(float(value) * factor))
    return edit


def _drive(joint: str, **values: str):
    def edit(root: ElementTree.Element) -> None:
        for key, value in values.items():
            root.find(f"irb_drive[@joint='{joint}']").set(key, value)
    return edit


def _without_inertial(link: str):
    def edit(root: ElementTree.Element) -> None:
        element = root.find(f"link[@name='{link}']")
        element.remove(element.find('inertial'))
    return edit


UNPHYSICAL = {  # what the probe sent pbrc_node, and more of the same kind; (edit, what the one line must name)
    'negative mass': (inertial_set('link_2', 'mass', value=repr(-LINK_2_MASS)), ('link_2', f'{-LINK_2_MASS:g}')),
    'NaN mass': (inertial_set('link_2', 'mass', value='nan'), ('link_2', 'nan')),
    'mass not a number': (inertial_set('link_2', 'mass', value='heavy'), ('link_2', 'heavy')),
    '1e9 kg': (inertial_set('link_4', 'mass', value='1e9'), ('total moving mass', '1e+09')),
    'negative inertia': (inertial_set('link_3', 'inertia', ixx='-0.5'), ('link_3', 'positive semi-definite')),
    'triangle inequality': (inertial_set('link_3', 'inertia', ixx='1.0'), ('link_3', 'triangle')),
    'inf inertia': (inertial_set('link_3', 'inertia', iyy='inf'), ('link_3', 'inf')),
    'NaN centre of mass': (inertial_set('link_5', 'origin', xyz='0 nan 0'), ('link_5', 'nan')),
    'gear ratio 0': (_drive('joint_2', gear_ratio='0'), ('joint_2', 'gear_ratio')),
    'negative rotor inertia': (_drive('joint_1', rotor_inertia='-1e-4'), ('joint_1', 'rotor_inertia')),
    'NaN Stribeck velocity': (_drive('joint_6', stribeck_velocity='nan'), ('joint_6', 'stribeck_velocity')),
    'moving link without inertial': (_without_inertial('link_6'), ('link_6', 'mass 0 kg')),
    'links 3x too heavy': (scaled_links(MASS_FACTOR * 1.5), ('total moving mass', 'irb140')),
    'links 3x too light': (scaled_links(1.0 / (MASS_FACTOR * 1.5)), ('total moving mass', 'irb140')),
}


@pytest.mark.faults
def test_every_model_load_refuses_an_unphysical_urdf_in_one_line(tmp_path) -> None:
    """load_robot (which pbrc_node model_file and robot, sim_node robot, reference_node robot, irb-identify
    --robot and ident_node robot call) refuses each unphysical URDF with one line naming the link or joint and
    the value; urdfdom alone would load the NaN mass as a massless link."""
    for case, (edit, named) in UNPHYSICAL.items():
        path = edited_urdf(tmp_path, f'{case.replace(" ", "_")}.urdf', edit)
        with pytest.raises(ValueError) as refused:
            load_robot(path)
        message = str(refused.value)
        assert '\n' not in message and all(n in message for n in named), (case, message)
    fault_table.record('models', 'unphysical URDF loaded (load_robot: negative/NaN/1e9 kg mass, inertia, gear 0, '
                       'total mass)', len(UNPHYSICAL), 'refused, one line naming the link and value', '-',
                       f'total moving mass within x{MASS_FACTOR:g} of the description')


def test_irb_identify_refuses_an_unphysical_robot_in_one_line(tmp_path, capsys) -> None:
    """irb-identify --robot with the negative-mass URDF: exit 2 and one line naming link_2 and its mass (it had
    said only "Matrix is not positive definite"); the robot is judged before the bag is read."""
    from irb_ident.cli.identify import main

    edit, named = UNPHYSICAL['negative mass']
    robot = edited_urdf(tmp_path, 'negative.urdf', edit)
    assert main([str(tmp_path / 'no_bag'), '--model', 'arm', '--robot', str(robot)]) == 2
    error = capsys.readouterr().err.strip()
    assert '\n' not in error and all(n in error for n in named), error


def test_the_suites_models_pass_the_validation(tmp_path) -> None:
    """Every robot description, the TX40 URDFs (no description: no mass comparison) and an identified-looking
    model (every link 20 % off, as the adaptation test uses) load; a description's own URDF has exactly the
    description's moving mass."""
    for name in list_robots():
        arm = load_robot(name)
        total = sum(arm.model.inertias[j].mass for j in range(1, arm.n + 1))
        assert math.isclose(total, sum(body.mass for body in robot_description(name).links), rel_tol=1e-12)
    for urdf in ('tx40.urdf', 'tx40_mdh_modified.urdf'):
        assert load_robot(TX40 / urdf).n == 6
    assert load_robot(edited_urdf(tmp_path, 'light.urdf', scaled_links(0.8))).n == 6
    assert load_robot(edited_urdf(tmp_path, 'heavy.urdf', scaled_links(1.2))).n == 6


def unblock_fifo(path: Path) -> None:
    """Open the FIFO's write end once, so a reader blocked in open() returns (the test's clean-up)."""
    with contextlib.suppress(OSError):  # no reader waiting: nothing to unblock
        os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))


def _refusal_within(call, seconds: float) -> str:
    """The one-line ValueError message `call()` raises, asserting it comes within `seconds` (a blocked open of a
    FIFO never returns: a thread waits for it, the test does not)."""
    outcome: list[BaseException | None] = []

    def run() -> None:
        try:
            call()
        except BaseException as error:  # noqa: BLE001 - handed to the test thread
            outcome.append(error)
        else:
            outcome.append(None)

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(seconds)
    assert outcome, f'still blocked after {seconds} s'
    assert isinstance(outcome[0], ValueError), outcome[0]
    message = str(outcome[0])
    assert '\n' not in message, message
    return message


@pytest.mark.faults
def test_model_files_are_read_only_when_regular_and_small(tmp_path) -> None:
    """A FIFO, a directory and a device are refused before they are opened (a FIFO's open would block until a
    writer came), for a URDF (load_robot), a YAML model file (load_joint6_params: the joint-6 model_file) and a
    node's --params-file (check_params_files, before rclpy reads it);
    a regular file above MAX_MODEL_BYTES is refused unread. 5 s is a bound for a refusal that reads nothing:
    before, the FIFO's open never returned."""
    fifo = tmp_path / 'model.urdf'
    os.mkfifo(fifo)
    yaml_fifo = tmp_path / 'theta.yaml'
    os.mkfifo(yaml_fifo)
    folder = tmp_path / 'folder.urdf'
    folder.mkdir()
    big = tmp_path / 'big.urdf'
    with big.open('wb') as handle:
        handle.truncate(MAX_MODEL_BYTES + 1)  # sparse: nothing written, nothing to read
    cases = {'FIFO urdf': (lambda: load_robot(fifo), 'not a regular file'),
             'FIFO params file': (lambda: check_params_files(['node', '--params-file', str(yaml_fifo)]),
                                  'not a regular file'),
             'FIFO yaml': (lambda: load_joint6_params(yaml_fifo), 'not a regular file'),
             'directory': (lambda: load_robot(folder), 'not a regular file'),
             'device': (lambda: load_robot('/dev/zero'), 'not a regular file'),
             'oversize': (lambda: load_robot(big), f'{MAX_MODEL_BYTES} bytes')}
    try:
        for case, (call, said) in cases.items():
            assert said in _refusal_within(call, 5.0), case
    finally:
        unblock_fifo(fifo)
        unblock_fifo(yaml_fifo)
    fault_table.record('models', 'model file is a FIFO, directory, device or above the size limit (load_robot, '
                       'load_joint6_params, --params-file)', len(cases), 'refused unopened/unread, one line', '-',
                       f'regular files <= {MAX_MODEL_BYTES} bytes')


RATED = robot_description('irb140').rated_payload


@pytest.mark.faults
def test_load_data_must_be_a_body_the_robot_can_carry() -> None:
    """load_problems: the probe's load data (negative and NaN inertia, 1000 kg, com [5, 5, 5] m) and more are
    refused naming the field; every payload of every description passes. Bounds: mass <= rated x
    LOAD_MASS_MARGIN, |com| <= the arm's length beyond joint 2 (0.805 m for the IRB 140: a2 + a3 + d4 + d6),
    principal moments about the centre of mass <= m R^2 (a body within R of the flange)."""
    reach = arm_length(IRB140)
    assert math.isclose(reach, 0.36 + 0.0 + 0.38 + 0.065, rel_tol=1e-12)
    limit = RATED * LOAD_MASS_MARGIN
    bad = {
        'negative inertia': (LoadData(5.0, (0.1, 0.0, 0.0), (-0.01, 0.01, 0.01, 0.0, 0.0, 0.0)), 'inertia'),
        'NaN inertia': (LoadData(5.0, (0.1, 0.0, 0.0), (math.nan, 0.01, 0.01, 0.0, 0.0, 0.0)), 'inertia'),
        'triangle inequality': (LoadData(5.0, (0.1, 0.0, 0.0), (0.05, 0.01, 0.01, 0.0, 0.0, 0.0)), 'triangle'),
        '1000 kg': (LoadData(1000.0), 'mass'),
        'just above the margin': (LoadData(limit * (1 + 1e-9)), 'mass'),
        'negative mass': (LoadData(-1.0), 'mass'),
        'NaN mass': (LoadData(math.nan), 'mass'),
        'com [5, 5, 5] m': (LoadData(5.0, (5.0, 5.0, 5.0)), 'centre of mass'),
        'com just out of reach': (LoadData(5.0, (0.0, 0.0, reach * (1 + 1e-9))), 'centre of mass'),
        'NaN com': (LoadData(5.0, (0.0, math.nan, 0.0)), 'centre of mass'),
        'inertia of a body larger than the reach': (
            LoadData(1.0, (0.0, 0.0, 0.0), (1.1 * reach**2, 1.1 * reach**2, 1.1 * reach**2, 0.0, 0.0, 0.0)),
            'inertia'),
    }
    for case, (load, field) in bad.items():
        problems = load_problems(load, IRB140, RATED)
        assert problems and field in problems[0] and '\n' not in problems[0], (case, problems)
    good = [LoadData(limit), LoadData(5.0, (0.0, 0.0, reach)), LoadData(0.0),
            LoadData(1.0, (0.0, 0.0, 0.0), (reach**2, reach**2, reach**2, 0.0, 0.0, 0.0))]
    for name in list_robots():
        description = robot_description(name)
        arm = load_robot(name)
        good_here = description_payloads(description).values()
        assert all(load_problems(load, arm, description.rated_payload) == [] for load in good_here), name
    assert all(load_problems(load, IRB140, RATED) == [] for load in good)
    fault_table.record('loads', 'load data: negative/NaN inertia, 1000 kg on an IRB 140, com [5, 5, 5] m, ...',
                       len(bad), 'refused naming the field', '-',
                       f'm <= {LOAD_MASS_MARGIN:g} x rated, |com| <= arm length, I_c <= m R^2')


def test_the_load_mass_margin_still_lets_every_robot_hold_its_load() -> None:
    """LOAD_MASS_MARGIN's reason (docs/arm.md): with LOAD_MASS_MARGIN x each description's rated payload (its
    centre of mass, its inertia scaled alike) the static torque g(q) stays below the effort limit on every joint
    over 2000 poses spread over the working range (the limits are twice the worst static torque with the rated
    payload, nominal A5)."""
    from irb_model.regressor import random_states

    for name in list_robots():
        arm = load_robot(name)
        rated = description_payloads(robot_description(name))['rated']
        heavy = LoadData(rated.mass * LOAD_MASS_MARGIN, rated.com,
                         tuple(LOAD_MASS_MARGIN * i for i in rated.inertia))
        assert load_problems(heavy, arm, robot_description(name).rated_payload) == []
        loaded = arm.with_payload(heavy)
        poses = random_states(arm, 2000, seed=1)[0]
        worst = np.max(np.abs([loaded.gravity(q) for q in poses]), axis=0)
        assert np.all(worst < arm.limits['effort']), (name, worst / arm.limits['effort'])


def test_array_parameters_are_checked_as_they_arrive_at_run_time() -> None:
    """rclpy hands a run-time double-array change over as array('d'): its NaN, range and length are checked as
    a list's are (they were not: a NaN inertia reached the controller)."""
    spec = ParamSpec('payload.inertia', [0.0] * 6, 'load data', 'kg m^2', -1e3, 1e3, length=6)
    assert 'finite' in spec.check(array('d', [math.nan] + [0.0] * 5))
    assert 'outside' in spec.check(array('d', [2e3] + [0.0] * 5))
    assert 'needs 6 values' in spec.check(array('d', [0.0] * 5))
    assert spec.check(array('d', [0.1] * 6)) is None
