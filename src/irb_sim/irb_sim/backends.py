"""What sim_node simulates, as data: each back-end declares its own parameters and builds its SimulatedRobot.

`robot` chooses: '' = `Joint6Backend`, joint 6 of the IRB 140 as thesis eq. 3.11 with the true-plant effects (the
thesis pipeline; joints 1-5 held); a robot name or a .urdf path = `ArmBackend`, the whole arm of the description.
`common_specs` are the parameters of both (timing, commands, sensors, output). A parameter of the other back-end
given at start-up is refused in one line (it would do nothing). ROS-free: `resolve` runs on rclpy's declaration
in the node and on a plain mapping in tests (`declare_from`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from irb_common.parameters import ParamSpec, refuse_given
from irb_model import (
    JOINT_NAMES,
    PAYLOADS,
    CableTubeOptions,
    GraspOptions,
    Joint6Params,
    Joint6SimConfig,
    MeasurementOptions,
    build_joint6_simulator,
    load_joint6_params,
)
from irb_model.errors import InputError
from irb_sim.robots import ArmRobot, Joint6Robot, SimulatedRobot

TWO_PI = 2.0 * math.pi
LOG_BLOCKS = ('q', 'qd', 'q_measured', 'qd_measured', 'effort')  # trajectory_log: t, then n columns each

ROBOT_SPEC = ParamSpec('robot', '', "what to simulate: '' = joint 6 of the IRB 140 as thesis eq. 3.11 (the "
                       'thesis pipeline); a robot name (irb-robot list: irb140, irb1600_6_12, ...) or a .urdf path '
                       '= the whole arm')

Declare = Callable[[Sequence[ParamSpec]], dict[str, Any]]


class Backend(ABC):
    """One kind of simulated robot: its parameters, how it is built and changed at run time, its log."""

    label: str  # diagnostics name after 'sim_node: '
    hardware_id: str
    robot_name: str  # in the log lines
    joints_default: tuple[str, ...]  # `joints` when not given
    joints_choices: tuple[str, ...]
    joints_help: str

    def startup_specs(self) -> list[ParamSpec]:
        """Parameters declared before the others because their values set the others' defaults."""
        return []

    @abstractmethod
    def specs(self, startup: Mapping[str, Any]) -> list[ParamSpec]:
        """This back-end's own parameters, `startup` the values of `startup_specs`."""

    def names(self) -> set[str]:
        return {spec.name for spec in self.startup_specs() + self.specs({})}

    @abstractmethod
    def check(self, p: Mapping[str, Any]) -> None:
        """InputError for a combination of values this back-end cannot simulate (each value is in range)."""

    @abstractmethod
    def build(self, p: Mapping[str, Any]) -> SimulatedRobot:
        """The robot, from every parameter's value."""

    @abstractmethod
    def apply(self, robot: SimulatedRobot, changes: Mapping[str, Any]) -> None:
        """Apply run-time changes of this back-end's parameters; InputError before any change if one is refused."""

    @abstractmethod
    def save_log(self, path: Path, rows: Sequence[tuple[float, ...]], **meta: Any) -> None:
        """Write the rows of `robot.log_row()` as the trajectory_log .npz."""


def common_specs(backend: Backend) -> list[ParamSpec]:
    """The parameters of every back-end (`joints` with the back-end's default and choices)."""
    return [
        ParamSpec('mode', 'realtime', 'timing mode', choices=('realtime', 'lockstep')),
        ParamSpec('rate', 1000.0, 'simulation and publishing rate (step = 1/rate)', 'Hz', 1.0, 10000.0),
        ParamSpec('joints', list(backend.joints_default), 'order of the elements of a command (ros2_control '
                  f'`joints`){backend.joints_help}', choices=backend.joints_choices),
        ParamSpec('duration', 0.0, 'stop after this much simulated time, 0 = run until stopped', 's', 0.0, 1e6),
        ParamSpec('watchdog_timeout', 0.1, 'zero torque once the last valid command is older than this', 's',
                  1e-3, 60.0, read_only=False),
        ParamSpec('noise.position_std', 0.0, 'white noise on measured q', 'rad', 0.0, 0.1),
        ParamSpec('noise.velocity_std', 0.0, 'white noise on measured q dot', 'rad/s', 0.0, 10.0),
        ParamSpec('noise.position_resolution', 0.0, 'encoder quantum of measured q, 0 = none', 'rad', 0.0, 0.1),
        ParamSpec('noise.velocity_resolution', 0.0, 'quantum of measured q dot, 0 = none', 'rad/s', 0.0, 1.0),
        ParamSpec('noise.torque_std', 0.0, 'white noise added to the applied torque', 'N m', 0.0, 100.0),
        ParamSpec('seed', -1, "random seed for the noise (and joint 6's cable tube); -1 = fresh every run", '', -1,
                  2**31 - 1),
        ParamSpec('publish_clock', True, 'publish simulated time on /clock every step'),
        ParamSpec('diagnostics_period', 1.0, 'period of /diagnostics', 's', 0.05, 60.0),
        ParamSpec('handshake_period', 0.1, 'lockstep: re-publish period of the initial state', 's', 0.01, 10.0),
        ParamSpec('handshake_settle', 0.2, 'lockstep: quiet time that ends the start-up handshake', 's',
                  0.01, 10.0),
        ParamSpec('lockstep_stall_timeout', 1.0, 'lockstep: wall time without an answer before stepping on in '
                  'real time', 's', 0.01, 60.0),
        ParamSpec('trajectory_log', '', 'write t, true and measured q, q dot, effort (and for joint 6 grasp slip, '
                  "payload_lost) to this .npz at exit; '' = off"),
    ]


def measurement(p: Mapping[str, Any]) -> MeasurementOptions:
    """The sensor and actuator noise of parameters noise.*."""
    return MeasurementOptions(p['noise.position_std'], p['noise.velocity_std'], p['noise.position_resolution'],
                              p['noise.velocity_resolution'], p['noise.torque_std'])


def seed(p: Mapping[str, Any]) -> int | None:
    return None if p['seed'] < 0 else p['seed']


def log_columns(rows: Sequence[tuple[float, ...]], n: int, extra: int = 0) -> tuple[np.ndarray, dict[str, Any]]:
    """The trajectory_log arrays of rows (t, then n values of each of LOG_BLOCKS, then `extra` values): t and the
    blocks (N x n; N for n = 1, the joint-6 case), and the extra columns' data (N x extra)."""
    data = np.array(rows, dtype=float).reshape(-1, 1 + 5 * n + extra)
    blocks = {key: data[:, 1 + n * k:1 + n * (k + 1)] for k, key in enumerate(LOG_BLOCKS)}
    if n == 1:
        blocks = {key: value[:, 0] for key, value in blocks.items()}
    return data[:, 1 + 5 * n:], {'t': data[:, 0], **blocks}


class Joint6Backend(Backend):
    """Joint 6 of the IRB 140, thesis eq. 3.11 (k1..ku, g; defaults from model_file), with the true-plant effects
    (payload of thesis Table 4.1 in a friction grasp, Stribeck friction, cable tube); joints 1-5 published at
    hold_positions (eq. 3.11 is derived at q1..q5 = 0; other holds only change what is published)."""

    label = 'IRB 140 joint 6'
    hardware_id = 'irb140_joint6_sim'
    robot_name = 'irb140 joint 6 (eq. 3.11)'
    joints_default = joints_choices = ('joint_6',)
    joints_help = ''

    def startup_specs(self) -> list[ParamSpec]:
        return [ParamSpec('model_file', '', 'YAML with k1..ku (flat, or as irb-identify --out writes); '
                          "'' = thesis Table 3.2; sets the defaults of k1..ku")]

    def specs(self, startup: Mapping[str, Any]) -> list[ParamSpec]:
        try:
            theta = load_joint6_params(startup.get('model_file') or None)
        except (InputError, OSError):
            if startup:  # a model_file that cannot be read refuses the start
                raise
            theta = Joint6Params(0.0, 0.0, 0.0, 0.0, 1.0)  # the names only (--help without the shipped file)
        return [
            ParamSpec('k1', theta.k1, 'Coulomb friction, eq. 3.11', 'rad/s^2', 0.0, 1e3),
            ParamSpec('k2', theta.k2, 'viscous friction, eq. 3.11', '1/s', 0.0, 1e3),
            ParamSpec('k3', theta.k3, 'gravity, sin term, eq. 3.11', '1/m', -1e3, 1e3),
            ParamSpec('k4', theta.k4, 'gravity, cos term, eq. 3.11', '1/m', -1e3, 1e3),
            ParamSpec('ku', theta.ku, 'input gain 1/J, eq. 3.11', 'rad/(N m s^2)', 1e-6, 1e3),
            ParamSpec('g', theta.g, 'gravitational acceleration', 'm/s^2', 0.0, 100.0),
            ParamSpec('payload', 'empty', "payload of thesis Table 4.1 (docs/model.md); 'empty' = none",
                      choices=tuple(PAYLOADS)),
            ParamSpec('grasp.enabled', True, 'the payload is held by friction and can slip and be lost '
                      '(irb_model.grasp); false = rigidly attached'),
            ParamSpec('grasp.static_force', 10.6, 'axial force the grasp holds without slipping', 'N', 0.0, 1e4),
            ParamSpec('grasp.kinetic_force', 9.9, 'sliding friction of the grasp (<= static_force)', 'N', 0.0, 1e4),
            ParamSpec('grasp.slip_damping', 20.0, 'damping of the sliding payload', 'N s/m', 0.0, 1e6),
            ParamSpec('stribeck.static_level', 0.0, 'breakaway friction (units of k1; >= k1), 0 = Stribeck off',
                      'rad/s^2', 0.0, 1e3),
            ParamSpec('stribeck.velocity', 0.05, 'Stribeck velocity', 'rad/s', 1e-4, 10.0),
            ParamSpec('cable.enabled', False, 'cable-tube disturbance of thesis 3.3 (different every run)'),
            ParamSpec('cable.amplitude_position', 1.0, 'position-dependent part', 'N m', 0.0, 100.0),
            ParamSpec('cable.amplitude_drag', 0.5, 'motion-dependent drag', 'N m', 0.0, 100.0),
            ParamSpec('cable.amplitude_random', 0.5, 'random sliding part (while moving)', 'N m', 0.0, 100.0),
            ParamSpec('cable.drag_velocity', 0.1, 'velocity scale of the drag', 'rad/s', 1e-4, 10.0),
            ParamSpec('cable.correlation_time', 0.5, 'correlation time of the sliding', 's', 1e-3, 100.0),
            ParamSpec('hold_positions', [0.0] * 5, 'positions of joint_1..joint_5 (held, not simulated)', 'rad',
                      -TWO_PI, TWO_PI, length=5),
            ParamSpec('initial_position', 0.0, 'joint_6 position at t = 0', 'rad', -TWO_PI, TWO_PI),
            ParamSpec('initial_velocity', 0.0, 'joint_6 velocity at t = 0', 'rad/s', -10.0, 10.0),
            ParamSpec('effort_limit', 150.0, 'applied torque saturates at +-effort_limit', 'N m', 1e-3, 1e4,
                      read_only=False),
        ]

    def check(self, p: Mapping[str, Any]) -> None:
        if sorted(p['joints']) != sorted(self.joints_choices):
            raise InputError(f'joints must list the simulated joints {list(self.joints_choices)} once each, '
                             f'got {p["joints"]}')

    def config(self, p: Mapping[str, Any]) -> Joint6SimConfig:
        """The joint-6 run the parameters describe (irb_model.Joint6SimConfig)."""
        stribeck = p['stribeck.static_level']
        return Joint6SimConfig(
            params=Joint6Params(p['k1'], p['k2'], p['k3'], p['k4'], p['ku'], p['g']),
            dt=1.0 / p['rate'], effort_limit=p['effort_limit'], payload=p['payload'],
            grasp=GraspOptions(p['grasp.static_force'], p['grasp.kinetic_force'], p['grasp.slip_damping'])
            if p['grasp.enabled'] else None,
            stribeck_static_level=stribeck if stribeck > 0.0 else None, stribeck_velocity=p['stribeck.velocity'],
            cable=CableTubeOptions(p['cable.amplitude_position'], p['cable.amplitude_drag'],
                                   p['cable.amplitude_random'], p['cable.drag_velocity'],
                                   p['cable.correlation_time']) if p['cable.enabled'] else None,
            measurement=measurement(p), seed=seed(p),
            initial_position=p['initial_position'], initial_velocity=p['initial_velocity'])

    def build(self, p: Mapping[str, Any]) -> Joint6Robot:
        return Joint6Robot(build_joint6_simulator(self.config(p)), p['hold_positions'])

    def apply(self, robot: SimulatedRobot, changes: Mapping[str, Any]) -> None:
        if 'effort_limit' in changes:
            robot.sim.effort_limit = float(changes['effort_limit'])

    def save_log(self, path: Path, rows: Sequence[tuple[float, ...]], **meta: Any) -> None:
        extra, columns = log_columns(rows, 1, extra=2)
        np.savez(path, **columns, slip=extra[:, 0], payload_lost=extra[:, 1] > 0.5, **meta)


class ArmBackend(Backend):
    """The whole arm of a description (irb_model.robots.load_robot): its dynamics, effort limits, working ranges
    (end stops) and payloads; the joints not in `joints` are held at initial_positions (irb_sim.robots)."""

    joints_default = joints_choices = JOINT_NAMES
    joints_help = '; joints not listed are held (holding controller)'

    def __init__(self, robot: str) -> None:
        self.robot = self.robot_name = self.label = self.hardware_id = robot

    def specs(self, startup: Mapping[str, Any]) -> list[ParamSpec]:
        return [
            ParamSpec('initial_positions', [0.0] * 6, 'joint_1..joint_6 at t = 0 (held joints stay there)', 'rad',
                      -4 * math.pi, 4 * math.pi, length=6),
            ParamSpec('payload', 'empty', "one of the robot description's payloads (irb-robot show NAME), attached "
                      "at the next step when changed (as at a pick); 'empty' = none",
                      read_only=False),
            ParamSpec('tf_rate', 50.0, 'link poses on /tf this often (simulated time; tf2_msgs needed), 0 = off',
                      'Hz', 0.0, 1000.0),
        ]

    def check(self, p: Mapping[str, Any]) -> None:
        """Nothing before the description is read: `build` checks joints and initial_positions against it."""

    def build(self, p: Mapping[str, Any]) -> ArmRobot:
        try:
            return ArmRobot(self.robot, p['joints'], 1.0 / p['rate'], _payload(p['payload']),
                            p['initial_positions'], measurement(p), seed(p))
        except (ValueError, OSError) as error:
            raise InputError(f'robot {self.robot}: {error}') from None

    def apply(self, robot: SimulatedRobot, changes: Mapping[str, Any]) -> None:
        if 'payload' in changes:
            robot.attach(_payload(str(changes['payload'])))  # InputError for an unknown payload

    def save_log(self, path: Path, rows: Sequence[tuple[float, ...]], **meta: Any) -> None:
        _, columns = log_columns(rows, len(JOINT_NAMES))
        np.savez(path, **columns, joint_names=np.array(JOINT_NAMES), **meta, robot=self.robot)


def _payload(name: str) -> str:
    return '' if name == 'empty' else name


def backend_for(robot: str) -> Backend:
    """The back-end parameter `robot` selects."""
    return ArmBackend(robot) if robot else Joint6Backend()


def refuse_foreign(backend: Backend, given: Iterable[str]) -> None:
    """InputError in one line when a parameter of the other back-end is given (it would do nothing)."""
    other = Joint6Backend() if isinstance(backend, ArmBackend) else ArmBackend('irb140')
    foreign = sorted(other.names() - backend.names())
    if isinstance(backend, ArmBackend):
        refuse_given(set(given), foreign, f'to the joint-6 simulator only (robot:={backend.robot} simulates the '
                     'whole arm)')
    else:
        refuse_given(set(given), foreign, 'to the whole-arm simulator only (set robot, e.g. robot:=irb140; without '
                     'it joint 6 of eq. 3.11 is simulated)')


def resolve(declare: Declare, given: Collection[str]) -> tuple[Backend, dict[str, Any]]:
    """The back-end and every parameter's value: `declare` declares specs and returns their values, `given` names
    the parameters set at start-up. InputError for a parameter of the other back-end, a value out of its range
    (from `declare`) or a combination the back-end cannot simulate."""
    values = declare([ROBOT_SPEC])
    backend = backend_for(values['robot'])
    refuse_foreign(backend, given)
    startup = declare(backend.startup_specs())
    values |= startup | declare(common_specs(backend) + backend.specs(startup))
    backend.check(values)
    return backend, values


def declare_from(given: Mapping[str, Any]) -> Declare:
    """A `declare` for `resolve` without ROS: the value given (an int standing for a float) or the default, each
    checked against its spec as the node checks it."""
    def declare(specs: Sequence[ParamSpec]) -> dict[str, Any]:
        values = {}
        for spec in specs:
            value = given.get(spec.name, spec.default)
            if isinstance(spec.default, float) and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            problem = spec.check(value)
            if problem:
                raise InputError(problem)
            values[spec.name] = value
        return values
    return declare


def help_specs(robot: str = '') -> list[ParamSpec]:
    """The parameters `sim_node --help` lists: the common ones and those of the back-end `robot` selects."""
    backend = backend_for(robot)
    return [ROBOT_SPEC, *common_specs(backend), *backend.startup_specs(), *backend.specs({})]
