"""The arm plant's compiled step (irb_model.arm_kernels, ArmPlant.rk4) against the numpy path it replaces
(irb_model.integrator.rk4_step of ArmPlant.acceleration), ROS-free."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from irb_model.arm import LoadData
from irb_model.arm_kernels import plant_constants, stage_torque
from irb_model.arm_plant import ArmPlant
from irb_model.integrator import rk4_step
from irb_model.robots import load_robot
from irb_model.simulator import MeasurementOptions, PlantSimulator

START = np.array([0.1, 0.2, -0.1, 0.3, 0.4, 0.5])
TARGET = np.array([2.0, 0.5, -0.5, 3.5, 1.0, 0.0])  # joint 4 (IRB 140) or 2 (IRB 4600) pushed onto its end stop


def _closed_loop(arm, compiled: bool, start: np.ndarray) -> np.ndarray:
    """2 s at 1 kHz under a stiff PD with sensor and 0.5 N m torque noise, a 3 kg part attached at 1 s: (q, qd)."""
    plant = ArmPlant(arm)
    sim = PlantSimulator(plant, 1e-3, arm.limits['effort'], MeasurementOptions(1e-5, 1e-3, 1e-6, 1e-5, 0.5), 1,
                         start, np.full(6, 0.3))
    if not compiled:
        sim._compiled = None
    rows = []
    for k in range(2000):
        if k == 1000:
            plant.attach(LoadData(3.0, (0.0, 0.0, 0.05), (0.01, 0.01, 0.01, 0.0, 0.0, 0.0)))
        q, qd = sim.measure()
        sim.step(200.0 * (TARGET - q) - 20.0 * qd + 5.0 * np.sin(0.01 * k))
        rows.append(np.concatenate([sim.position, sim.velocity]))
    return np.array(rows)


@pytest.mark.parametrize('robot', ['irb140', 'irb1600_10_145', 'irb4600_60_205'])
def test_the_compiled_step_follows_the_numpy_trajectory_to_rounding(robot: str) -> None:
    """Over 2 s with noise, an end stop and a payload attached in motion, the compiled step's trajectory stays
    within what rounding itself makes of this trajectory: 4x the distance between the numpy path and the numpy
    path started 1 ulp away (a last-bit difference anywhere grows as one at the start does; numba's exp is the C
    library's, numpy's may differ in the last bit), or 1e-12 where that is smaller. Measured: 7e-18, 6e-17, 4e-10
    against 1.8e-15, 1.2e-12, 6.3e-10. A rerun of the compiled path is bit-identical (lockstep reruns stay so)."""
    arm = load_robot(robot)
    numpy_path = _closed_loop(arm, False, START)
    compiled = _closed_loop(arm, True, START)
    rounding = np.abs(numpy_path - _closed_loop(arm, False, np.nextafter(START, np.inf))).max()
    assert np.abs(compiled - numpy_path).max() <= max(1e-12, 4.0 * rounding), rounding
    assert np.array_equal(compiled, _closed_loop(arm, True, START))
    plant = ArmPlant(arm)
    assert plant.at_stops(numpy_path[-1, :6]), 'the run reaches an end stop'


def test_one_stage_is_the_numpy_torque_and_a_tool_force_takes_the_numpy_path() -> None:
    """stage_torque = tau + tau_stop - f(qd) of the numpy path to rounding, for drives without and with a coupled
    wrist (motor 6 also turning joint 5, with Stribeck friction and an offset); with a tool force ArmPlant.rk4
    declines (the Jacobian enters every stage) and PlantSimulator integrates `acceleration`."""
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
    q, qd, tau = START, np.full(6, 0.3), np.ones(6)
    assert np.allclose(plant.rk4(q, qd, tau, 1e-3), rk4_step(plant.acceleration, q, qd, tau, 1e-3), rtol=1e-14,
                       atol=1e-14)
    plant.tool_force = np.array([0.0, 0.0, -100.0])
    assert plant.rk4(q, qd, tau, 1e-3) is None
