"""What sim_node simulates, behind one small interface: the joint-6 thesis plant, or a whole arm.

`SimulatedRobot` is the driver-side view the node needs (ROS-free): an irb_common.hardware.Hardware that executes
effort commands for its `joints` (the EGM driver is the other implementation), steps with the efforts (None when
the guard's watchdog says the controller is gone: zero torque), and reports the six joints of /joint_states. The
joint-6 case wraps today's PlantSimulator of eq. 3.11 unchanged (joints 1-5 published at their hold positions);
the arm case wraps PlantSimulator over irb_model.arm_plant.ArmPlant.

Holding controller of the arm (joints not in `joints`): tau = g(q) + M_ii(0) (w^2 (q_hold - q) - 2 w qd) per
held joint, w = 2 pi 50 Hz: a critically damped 50 Hz position servo with gravity compensation (stiff, as a
robot's own drives hold an axis; stable with RK4 at 1 kHz, w dt = 0.31), holding the joint at its initial
position. Softer holds let the held axes give way: joint 4 is coaxial with joint 6 at q5 = 0 and feels its
reaction (at 5 Hz, 8 mrad with the broom; the eq. 3.11 identification of joint 6 is then off by percent).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from irb_common.hardware import CommandMode, JointLimits
from irb_model import JOINT_NAMES
from irb_model.arm import ArmModel
from irb_model.arm_plant import ArmPlant
from irb_model.errors import InputError
from irb_model.grasp import LOST, GraspedPayloadPlant
from irb_model.robots import load_robot, payload_data
from irb_model.simulator import MeasurementOptions, PlantSimulator

HOLD_FREQUENCY = 50.0  # Hz, the holding controller of joints that take no command


class SimulatedRobot(Protocol):
    sim: PlantSimulator
    joints: tuple[str, ...]          # the commanded joints, in command order
    command_modes: tuple[CommandMode, ...]  # (EFFORT,): torque saturates in the plant at its effort limits
    limits: JointLimits              # of the commanded joints

    def step(self, efforts: Sequence[float] | None) -> None: ...
    def published(self) -> tuple[list[float], list[float], list[float]]: ...
    def log_row(self) -> tuple[float, ...]: ...
    def problems(self) -> list[str]: ...
    @property
    def stops_hit(self) -> tuple[str, ...]: ...  # the joints that have been on an end stop since the start


class Joint6Robot:
    """Joint 6 of thesis eq. 3.11 (the PlantSimulator of irb_model.build_joint6_simulator), joints 1-5 held."""

    def __init__(self, sim: PlantSimulator, hold_positions: Sequence[float]) -> None:
        self.sim = sim
        self.joints = ('joint_6',)
        self.command_modes = (CommandMode.EFFORT,)
        self.limits = JointLimits.unbounded(1)  # eq. 3.11 has no end stops; the torque saturates in `sim`
        self.hold_positions = [float(x) for x in hold_positions]
        self.zeros = [0.0] * len(self.hold_positions)
        self.measured = sim.measure()
        self.grasp = sim.plant if isinstance(sim.plant, GraspedPayloadPlant) else None

    def step(self, efforts: Sequence[float] | None) -> None:
        self.sim.step(0.0 if efforts is None else efforts[0])
        self.measured = self.sim.measure()

    def published(self) -> tuple[list[float], list[float], list[float]]:
        q, qd = self.measured
        return self.hold_positions + [q], self.zeros + [qd], self.zeros + [self.sim.applied_effort]

    def log_row(self) -> tuple[float, ...]:
        """t, q, q dot, measured q, q dot, applied effort (the arm's row for n = 1), then grasp slip, lost."""
        slip = self.grasp.slip if self.grasp is not None else 0.0
        lost = 1.0 if self.grasp is not None and self.grasp.phase == LOST else 0.0
        return (self.sim.time, self.sim.position, self.sim.velocity, *self.measured, self.sim.applied_effort, slip,
                lost)

    def problems(self) -> list[str]:
        return []

    @property
    def stops_hit(self) -> tuple[str, ...]:
        return ()  # eq. 3.11 has no end stops


class ArmRobot:
    """A whole arm (irb_model.robots.load_robot) with end stops; `joints` commanded, the others held."""

    def __init__(self, robot: str | ArmModel, joints: Sequence[str], dt: float, payload: str = '',
                 initial_positions: Sequence[float] = (0.0,) * 6, measurement: MeasurementOptions | None = None,
                 seed: int | None = None) -> None:
        arm = robot if isinstance(robot, ArmModel) else load_robot(robot)
        self.robot = robot
        if arm.joint_names != JOINT_NAMES:
            raise InputError(f'{robot}: sim_node needs the joints {", ".join(JOINT_NAMES)}, got {arm.joint_names}')
        unknown = [j for j in joints if j not in JOINT_NAMES]
        if unknown or len(set(joints)) != len(joints) or not joints:
            raise InputError(f'joints must list distinct joints of {", ".join(JOINT_NAMES)}, got {list(joints)}')
        initial = np.asarray(initial_positions, dtype=float)
        outside = [name for name, a, low, high in zip(JOINT_NAMES, initial, arm.limits['lower'],
                                                      arm.limits['upper'], strict=True) if not low <= a <= high]
        if outside:
            raise InputError(f'initial_positions outside the working range of {", ".join(outside)}')
        self.arm = arm
        self.plant = ArmPlant(arm)
        self.attach(payload)
        self.sim = PlantSimulator(self.plant, dt, arm.limits['effort'], measurement, seed, initial, 0.0)
        self.joints = tuple(joints)
        self.commanded = np.array([JOINT_NAMES.index(j) for j in joints])
        self.command_modes = (CommandMode.EFFORT,)
        self.limits = JointLimits(arm.limits['lower'], arm.limits['upper'], arm.limits['velocity']).select(
            self.commanded)
        self.held = np.array([i for i in range(6) if JOINT_NAMES[i] not in joints], dtype=int)
        self.all_in_order = self.commanded.tolist() == list(range(6))
        self.hold_target = initial.copy()
        omega = 2.0 * math.pi * HOLD_FREQUENCY
        inertia = np.diag(arm.mass_matrix(np.zeros(6)))
        self.hold_kp, self.hold_kd = omega**2 * inertia, 2.0 * omega * inertia
        self.measured = self.sim.measure()
        self.sim.warm_up()  # the compiled step loaded before the node's first state
        self._stops_hit: set[str] = set()

    def attach(self, payload: str) -> None:
        """Carry the description's payload `payload` at the flange from the next step on ('' = none)."""
        if payload and isinstance(self.robot, ArmModel):
            raise InputError('payload names come from a robot description; this arm was given as a model')
        self.plant.attach(payload_data(self.robot, payload) if payload else None)

    def torque(self, efforts: Sequence[float] | None) -> np.ndarray:
        """The six joint torques: the commands (zero when None) and the holding controller's."""
        if self.all_in_order and efforts is not None:  # every joint commanded, in joint order (sim_node's arm)
            return np.array(efforts, dtype=float)
        tau = np.zeros(6)
        if efforts is not None:
            tau[self.commanded] = efforts
        if self.held.size:
            q, qd = self.sim.position, self.sim.velocity
            h = self.held
            tau[h] = (self.plant.arm.gravity(q)[h] + self.hold_kp[h] * (self.hold_target[h] - q[h])
                      - self.hold_kd[h] * qd[h])
        return tau

    def step(self, efforts: Sequence[float] | None) -> None:
        self.measured = self.sim.step_measured(self.torque(efforts))

    def published(self) -> tuple[list[float], list[float], list[float]]:
        q, qd = self.measured
        return q.tolist(), qd.tolist(), np.asarray(self.sim.applied_effort).tolist()

    def log_row(self) -> tuple[float, ...]:
        return (self.sim.time, *self.sim.position, *self.sim.velocity, *self.measured[0], *self.measured[1],
                *np.asarray(self.sim.applied_effort))

    def problems(self) -> list[str]:
        stops = self.plant.at_stops(self.sim.position)
        if stops:
            self._stops_hit.update(stops)
        return [f'end stop: {", ".join(stops)} beyond the working range'] if stops else []

    @property
    def stops_hit(self) -> tuple[str, ...]:
        """The joints that have been beyond their working range (on an end stop) since the start, in joint order
        (problems() says it only while they are: an impact lasts a few ms)."""
        return tuple(j for j in JOINT_NAMES if j in self._stops_hit)
