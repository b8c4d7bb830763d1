"""The arm plant's compiled step (irb_model.arm_kernels: aba, rk4_arm, sim_step; ArmPlant.rk4,
PlantSimulator.step_measured) against Pinocchio's aba and the numpy path it replaces (irb_model.integrator.rk4_step
of ArmPlant.acceleration, the oracle), ROS-free."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from irb_model.arm import ArmModel, LoadData
from irb_model.arm_kernels import aba, plant_constants, stage_torque, tree_arrays
from irb_model.arm_plant import ArmPlant
from irb_model.errors import InputError
from irb_model.integrator import rk4_step
from irb_model.robots import load_robot
from irb_model.simulator import MeasurementOptions, PlantSimulator

START = np.array([0.1, 0.2, -0.1, 0.3, 0.4, 0.5])
TARGET = np.array([2.0, 0.5, -0.5, 3.5, 1.0, 0.0])  # joint 4 (IRB 140) or 2 (IRB 4600) pushed onto its end stop


def _events(plant: ArmPlant, k: int) -> None:
    """A 3 kg part attached at 1 s, a tool force from 1.5 s."""
    if k == 1000:
        plant.attach(LoadData(3.0, (0.0, 0.0, 0.05), (0.01, 0.01, 0.01, 0.0, 0.0, 0.0)))
    if k == 1500:
        plant.tool_force = np.array([30.0, -20.0, -100.0])


def _closed_loop(arm, compiled: bool, fused: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """2 s at 1 kHz under a stiff PD with sensor and 0.5 N m torque noise and quantization (_events too): (q, qd,
    measured q, measured qd) per step and the commands; `fused`: PlantSimulator.step_measured."""
    plant = ArmPlant(arm)
    sim = PlantSimulator(plant, 1e-3, arm.limits['effort'], MeasurementOptions(1e-5, 1e-3, 1e-6, 1e-5, 0.5), 1,
                         START, np.full(6, 0.3))
    if not compiled:
        sim._compiled = None
    rows, commands = [], []
    q, qd = sim.measure()
    for k in range(2000):
        _events(plant, k)
        commands.append(200.0 * (TARGET - q) - 20.0 * qd + 5.0 * np.sin(0.01 * k))
        if fused:
            q, qd = sim.step_measured(commands[-1])
        else:
            sim.step(commands[-1])
            q, qd = sim.measure()
        rows.append(np.concatenate([sim.position, sim.velocity, q, qd]))
    return np.array(rows), np.array(commands)


def _replayed(arm, compiled: bool, commands: np.ndarray, jitter: bool = False) -> np.ndarray:
    """The plant alone under recorded `commands` (_events too): (q, qd) per step. `jitter`: the numpy path with
    every state component moved 1 ulp up or down (at random) after every step, what rounding noise makes of this
    trajectory."""
    plant = ArmPlant(arm)
    sim = PlantSimulator(plant, 1e-3, arm.limits['effort'], None, 1, START, np.full(6, 0.3))
    if not compiled:
        sim._compiled = None
    rng = np.random.default_rng(0)
    rows = []
    for k, command in enumerate(commands):
        _events(plant, k)
        sim.step(command)
        if jitter:
            sim.position = np.nextafter(sim.position, np.where(rng.random(6) < 0.5, -np.inf, np.inf))
            sim.velocity = np.nextafter(sim.velocity, np.where(rng.random(6) < 0.5, -np.inf, np.inf))
        rows.append(np.concatenate([sim.position, sim.velocity]))
    return np.array(rows)


@pytest.mark.parametrize('robot', ['irb140', 'irb1600_10_145', 'irb4600_60_205'])
def test_the_compiled_step_follows_the_numpy_trajectory_to_rounding(robot: str) -> None:
    """The plant under the torques of a closed-loop run (an end stop, a payload attached in motion, a tool force)
    stays closer to the numpy path than rounding noise itself moves it (1 ulp of the state at every step: the
    two differ in the order of their sums, which changes the state by less than that), and for the IRB 140
    within 1e-12 (measured 2e-14, 7e-14, 7e-8 against 5e-12, 2e-11, 1e-2: without feedback the IRB 4600's run
    amplifies any rounding). In closed loop, where a rounding difference can flip a quantization step of the
    measurement, the step and its measurement as one call (step_measured) are the compiled step then measure()
    to the bit, and a rerun is bit-identical (lockstep reruns stay so)."""
    arm = load_robot(robot)
    closed, commands = _closed_loop(arm, True)
    assert ArmPlant(arm).at_stops(closed[-1, :6]), 'the run reaches an end stop'
    numpy_path = _replayed(arm, False, commands)
    deviation = np.abs(_replayed(arm, True, commands) - numpy_path).max()
    assert deviation <= np.abs(_replayed(arm, False, commands, jitter=True) - numpy_path).max()
    if robot == 'irb140':
        assert deviation <= 1e-12
    fused, fused_commands = _closed_loop(arm, True, fused=True)
    assert np.array_equal(fused, closed) and np.array_equal(fused_commands, commands)
    assert np.array_equal(fused, _closed_loop(arm, True, fused=True)[0])


def test_one_stage_is_the_numpy_torque() -> None:
    """stage_torque = tau + tau_stop - f(qd) of the numpy path to rounding, for drives without and with a coupled
    wrist (motor 6 also turning joint 5, with Stribeck friction and an offset)."""
    arm = load_robot('irb140')
    rng = np.random.default_rng(4)
    coupling = np.eye(6)
    coupling[5, 4] = 0.7
    coupled = dataclasses.replace(arm.drives, coupling=coupling, stribeck_static=1.5 * arm.drives.coulomb,
                                  offset=np.linspace(-0.2, 0.3, 6))
    plant = ArmPlant(arm)
    for drives in (arm.drives, coupled):
        constants = plant_constants(plant.lower, plant.upper, plant.stiffness, plant.damping, drives)
        for _ in range(20):
            q = rng.uniform(plant.lower - 0.1, plant.upper + 0.1)
            qd, tau = rng.uniform(-2, 2, 6), rng.uniform(-50, 50, 6)
            expected = tau + plant.stop_torque(q, qd) - drives.friction(qd)
            flags = 1 | (2 if drives._coupled else 0)
            assert np.allclose(stage_torque(q, qd, tau, constants, np.ascontiguousarray(drives.coupling), flags),
                               expected, rtol=1e-14, atol=1e-12)


@pytest.mark.parametrize('robot', ['irb140', 'irb1600_6_12', 'irb4600_40_255'])
def test_the_compiled_rigid_body_is_pinocchios(robot: str) -> None:
    """arm_kernels.aba against pin.aba at random states, torques and tool forces (pin.aba of tau + J_v^T F, J_v
    Pinocchio's frame Jacobian), upright and on a wall (gravity along x, the tree's gravity vector): equal to
    1e-13 of the largest acceleration, about 450 ulps (the same algorithm in base axes: it sums moments about the
    base's origin, up to the reach times each force, where Pinocchio's joint frames sum them near each joint;
    measured up to 1.8e-14)."""
    rng = np.random.default_rng(7)
    upright = load_robot(robot)
    for arm in (upright, upright.with_gravity([9.81, 0.0, 0.0])):
        plant = ArmPlant(arm)
        tree, tool = tree_arrays(arm.model, plant.tool_frame)
        for _ in range(50):
            q, qd, tau = rng.uniform(-3, 3, 6), rng.uniform(-3, 3, 6), rng.uniform(-200, 200, 6)
            force = rng.uniform(-500, 500, 3)
            plant.tool_force = force
            for with_force in (False, True):
                expected = pin.aba(arm.model, arm.data, q, qd, tau + plant.external_torque(q) if with_force else tau)
                got = aba(q, qd, tau, tree, tool, force, with_force)
                assert np.abs(got - expected).max() <= 1e-13 * np.abs(expected).max()


def test_a_tool_force_is_compiled_and_a_coupled_armature_takes_the_numpy_path() -> None:
    """With a tool force the compiled step is the numpy path's to rounding; a coupled transmission (a
    non-diagonal armature, which the articulated-body algorithm cannot take) makes ArmPlant.rk4 decline, and
    PlantSimulator integrates `acceleration` (numpy and Pinocchio) then."""
    arm = load_robot('irb140')
    plant = ArmPlant(arm)
    q, qd, tau = START, np.full(6, 0.3), np.ones(6)
    plant.tool_force = np.array([0.0, 0.0, -100.0])
    expected = rk4_step(plant.acceleration, q, qd, tau, 1e-3)
    assert np.allclose(plant.rk4(q, qd, tau, 1e-3), expected, rtol=1e-14, atol=1e-14)
    coupling = np.eye(6)
    coupling[5, 4] = 0.7
    coupled = ArmModel(arm.model.copy(), dataclasses.replace(arm.drives, coupling=coupling), arm._urdf, 'coupled')
    assert not coupled.has_diagonal_armature
    plant = ArmPlant(coupled)
    assert plant.rk4(q, qd, tau, 1e-3) is None
    sim = PlantSimulator(plant, 1e-3, coupled.limits['effort'], None, 1, q, qd)
    measured = sim.step_measured(tau)
    assert np.array_equal(measured[0], rk4_step(plant.acceleration, q, qd, tau, 1e-3)[0])


def test_an_arm_without_a_tool_frame_steps_and_refuses_a_tool_force() -> None:
    """A model with no tool0 frame (a user's URDF may have none): the compiled step runs (the tool row says no
    frame) and equals the numpy path's to rounding; a tool force on it is refused with one line."""
    arm = load_robot('irb140')
    model = pin.Model()
    model.addFrame(pin.Frame('base_link', 0, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    for j in range(1, arm.model.njoints):
        model.addJoint(arm.model.parents[j], arm.model.joints[j], arm.model.jointPlacements[j], arm.model.names[j])
        model.appendBodyToJoint(j, arm.model.inertias[j], pin.SE3.Identity())
        model.addFrame(pin.Frame(f'link_{j}', j, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    model.lowerPositionLimit, model.upperPositionLimit = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    model.velocityLimit, model.effortLimit = arm.model.velocityLimit, arm.model.effortLimit
    bare = ArmModel(model, arm.drives, '', 'no tool frame')
    plant = ArmPlant(bare)
    q, qd, tau = START, np.full(6, 0.3), np.ones(6)
    assert np.allclose(plant.rk4(q, qd, tau, 1e-3), rk4_step(plant.acceleration, q, qd, tau, 1e-3), rtol=1e-13,
                       atol=1e-14)
    with pytest.raises(InputError, match='no tool frame'):
        plant.tool_force = np.array([0.0, 0.0, -10.0])
    plant.tool_force = np.zeros(3)  # no force: nothing to refuse
