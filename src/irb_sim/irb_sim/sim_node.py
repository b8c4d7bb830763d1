"""sim_node: the simulated IRB 140 (joint 6 dynamic, joints 1-5 held) over ROS 2.

Publishes sensor_msgs/JointState on /joint_states (joint_1..joint_6; position, velocity, effort = applied torque),
rosgraph_msgs/Clock on /clock and diagnostic_msgs/DiagnosticArray on /diagnostics; takes
std_msgs/Float64MultiArray torques on /effort_controller/commands in the order of parameter `joints`.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from irb_common.diagnostics import ERROR, OK, WARN, diagnostics_publisher, publish_status
from irb_common.effort import COMMAND_TOPIC, is_unsolicited
from irb_common.parameters import ParamSpec, check_writable_file, declare_parameters, refuse_sim_time
from irb_common.qos import STREAM_QOS
from irb_common.runner import StoppableNode, run_node
from irb_model import (
    JOINT_NAMES,
    PAYLOADS,
    CableTubeOptions,
    GraspedPayloadPlant,
    GraspOptions,
    Joint6Params,
    Joint6SimConfig,
    MeasurementOptions,
    PlantDivergedError,
    build_joint6_simulator,
    load_joint6_params,
)
from irb_model.grasp import HELD, LOST
from irb_sim.commands import CommandRejectedError, parse_effort_command
from irb_sim.robots import ArmRobot, Joint6Robot, SimulatedRobot

STATE_TOPIC = '/joint_states'
SIMULATED_JOINTS = ('joint_6',)
COMMAND_PUBLISHERS_PERIOD = 0.05  # s of wall time between checks of who publishes commands
MAX_CATCHUP_TIME = 0.5  # s: pauses up to this long are caught up (a burst of steps); longer ones skip ahead (overrun)

SUMMARY = """\
Simulated ABB IRB 140: joint 6 follows thesis eq. 3.11 plus the optional true-plant effects (Stribeck friction,
cable-tube torque, sensor noise and quantization, torque noise, payloads of thesis Table 4.1); joints 1-5 are
held at `hold_positions` (eq. 3.11 is derived at q1..q5 = 0; other holds only change what is published).

Timing (parameter mode):
  realtime  one step every 1/rate s of wall time; the latest valid command is held between steps.
  lockstep  a step is taken only when the command answering the last published state arrives: deterministic,
            and as fast as the controller answers. Start-up rule: the initial state (t = 0) is re-published
            every handshake_period s until a valid command arrives; then valid commands are collected until
            none has arrived for handshake_settle s (duplicate answers to the repeated state; at most
            10 handshake_settle), and the run starts with the last of them. Stall rule: if no command answers
            a state within lockstep_stall_timeout s of wall time, the simulator steps on in real time (the
            last command until the watchdog zeroes it) and, when commands return, settles as at start-up
            before lockstep resumes (so no backlog of answers stays in flight).

Commands: a command with the wrong number of elements or a NaN/inf element is rejected (throttled warning,
counted in diagnostics) and the previous valid command stays in force; the watchdog applies zero torque once
the last valid command is older than watchdog_timeout s of simulated time. Efforts saturate at +-effort_limit.
Two controllers: while more than one node publishes on the command topic (checked every 0.05 s in the ROS
graph), every command is refused and the torque is zero (ERROR diagnostic naming the publishers); when one
publisher is left, its commands apply again."""


ROBOT_SPEC = ParamSpec('robot', '', "what to simulate: '' = joint 6 of the IRB 140 as thesis eq. 3.11 (the "
                       'thesis pipeline); a robot name (irb-robot list: irb140, irb1600_6_12, ...) or a .urdf path '
                       '= the whole arm')


def parameter_specs(theta: Joint6Params, arm: bool = False) -> list[ParamSpec]:
    """The node's parameters; model defaults come from the parameter file (thesis Table 3.2 unless changed).
    With `arm` (a robot is simulated) `joints` defaults to all six."""
    two_pi = 2.0 * math.pi
    return [ROBOT_SPEC,
        ParamSpec('mode', 'realtime', 'timing mode', choices=('realtime', 'lockstep')),
        ParamSpec('rate', 1000.0, 'simulation and publishing rate (step = 1/rate)', 'Hz', 1.0, 10000.0),
        ParamSpec('joints', list(JOINT_NAMES) if arm else ['joint_6'], 'order of the elements of a command '
                  '(ros2_control `joints`); with a robot, joints not listed are held (holding controller)',
                  choices=JOINT_NAMES if arm else SIMULATED_JOINTS),
        ParamSpec('duration', 0.0, 'stop after this much simulated time, 0 = run until stopped', 's', 0.0, 1e6),
        ParamSpec('effort_limit', 150.0, 'applied torque saturates at +-effort_limit', 'N m', 1e-3, 1e4,
                  read_only=False),
        ParamSpec('watchdog_timeout', 0.1, 'zero torque once the last valid command is older than this', 's',
                  1e-3, 60.0, read_only=False),
        ParamSpec('hold_positions', [0.0] * 5, 'positions of joint_1..joint_5 (held, not simulated)', 'rad',
                  -two_pi, two_pi, length=5),
        ParamSpec('initial_position', 0.0, 'joint_6 position at t = 0', 'rad', -two_pi, two_pi),
        ParamSpec('initial_velocity', 0.0, 'joint_6 velocity at t = 0', 'rad/s', -10.0, 10.0),
        ParamSpec('initial_positions', [0.0] * 6, 'robot: joint_1..joint_6 at t = 0 (held joints stay there)', 'rad',
                  -4 * math.pi, 4 * math.pi, length=6),
        ParamSpec('model_file', '', 'YAML with k1..ku (flat, or as irb-identify --out writes); '
                  "'' = thesis Table 3.2; sets the defaults of k1..ku"),
        ParamSpec('k1', theta.k1, 'Coulomb friction, eq. 3.11', 'rad/s^2', 0.0, 1e3),
        ParamSpec('k2', theta.k2, 'viscous friction, eq. 3.11', '1/s', 0.0, 1e3),
        ParamSpec('k3', theta.k3, 'gravity, sin term, eq. 3.11', '1/m', -1e3, 1e3),
        ParamSpec('k4', theta.k4, 'gravity, cos term, eq. 3.11', '1/m', -1e3, 1e3),
        ParamSpec('ku', theta.ku, 'input gain 1/J, eq. 3.11', 'rad/(N m s^2)', 1e-6, 1e3),
        ParamSpec('g', theta.g, 'gravitational acceleration', 'm/s^2', 0.0, 100.0),
        ParamSpec('payload', 'empty', 'payload: thesis Table 4.1 for joint 6 (docs/model.md), or one of the '
                  "robot description's payloads (irb-robot show NAME); 'empty' = none",
                  choices=() if arm else tuple(PAYLOADS)),
        ParamSpec('grasp.enabled', True, 'the payload is held by friction and can slip and be lost (irb_model.grasp); '
                  'false = rigidly attached'),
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
        ParamSpec('noise.position_std', 0.0, 'white noise on measured q', 'rad', 0.0, 0.1),
        ParamSpec('noise.velocity_std', 0.0, 'white noise on measured q dot', 'rad/s', 0.0, 10.0),
        ParamSpec('noise.position_resolution', 0.0, 'encoder quantum of measured q, 0 = none', 'rad', 0.0, 0.1),
        ParamSpec('noise.velocity_resolution', 0.0, 'quantum of measured q dot, 0 = none', 'rad/s', 0.0, 1.0),
        ParamSpec('noise.torque_std', 0.0, 'white noise added to the applied torque', 'N m', 0.0, 100.0),
        ParamSpec('seed', -1, 'random seed for noise and cable tube; -1 = fresh every run', '', -1, 2**31 - 1),
        ParamSpec('publish_clock', True, 'publish simulated time on /clock every step'),
        ParamSpec('diagnostics_period', 1.0, 'period of /diagnostics', 's', 0.05, 60.0),
        ParamSpec('handshake_period', 0.1, 'lockstep: re-publish period of the initial state', 's', 0.01, 10.0),
        ParamSpec('handshake_settle', 0.2, 'lockstep: quiet time that ends the start-up handshake', 's',
                  0.01, 10.0),
        ParamSpec('lockstep_stall_timeout', 1.0, 'lockstep: wall time without an answer before stepping on in '
                  'real time', 's', 0.01, 60.0),
        ParamSpec('trajectory_log', '', 'write t, true and measured q, q dot, effort, grasp slip, payload_lost '
                  "to this .npz at exit; '' = off"),
    ]


def _help_specs() -> list[ParamSpec]:
    try:
        return parameter_specs(load_joint6_params())
    except (ValueError, FileNotFoundError):
        return parameter_specs(Joint6Params(0.0, 0.0, 0.0, 0.0, 1.0))


class SimNode(StoppableNode):
    """Thin ROS adapter around irb_model.PlantSimulator."""

    def __init__(self) -> None:
        super().__init__('sim_node')
        refuse_sim_time(self, 'sim_node is the clock (it publishes /clock every step) and cannot wait for it')
        model_spec = next(s for s in _help_specs() if s.name == 'model_file')
        first = declare_parameters(self, [ROBOT_SPEC, model_spec])
        theta = load_joint6_params(first['model_file'] or None)
        self.arm_mode = bool(first['robot'])
        specs = [s for s in parameter_specs(theta, self.arm_mode) if s.name not in ('model_file', 'robot')]
        p = declare_parameters(self, specs, on_change=self._on_parameter_change)
        self.mode: str = p['mode']
        self.rate: float = p['rate']
        self.joints: list[str] = p['joints']
        if not self.arm_mode and sorted(self.joints) != sorted(SIMULATED_JOINTS):
            raise ValueError(f'joints must list the simulated joints {list(SIMULATED_JOINTS)} once each, '
                             f'got {self.joints}')
        self.duration: float = p['duration']
        self.watchdog_timeout: float = p['watchdog_timeout']
        self.handshake_period: float = p['handshake_period']
        self.handshake_settle: float = p['handshake_settle']
        self.stall_timeout: float = p['lockstep_stall_timeout']
        check_writable_file(p['trajectory_log'], 'trajectory_log')  # checked now, not after the whole run
        self.log_path = Path(p['trajectory_log']) if p['trajectory_log'] else None
        stribeck = p['stribeck.static_level']
        config = Joint6SimConfig(
            params=Joint6Params(p['k1'], p['k2'], p['k3'], p['k4'], p['ku'], p['g']),
            dt=1.0 / self.rate, effort_limit=p['effort_limit'], payload=p['payload'],
            grasp=GraspOptions(p['grasp.static_force'], p['grasp.kinetic_force'], p['grasp.slip_damping'])
            if p['grasp.enabled'] else None,
            stribeck_static_level=stribeck if stribeck > 0.0 else None, stribeck_velocity=p['stribeck.velocity'],
            cable=CableTubeOptions(p['cable.amplitude_position'], p['cable.amplitude_drag'],
                                   p['cable.amplitude_random'], p['cable.drag_velocity'],
                                   p['cable.correlation_time']) if p['cable.enabled'] else None,
            measurement=MeasurementOptions(p['noise.position_std'], p['noise.velocity_std'],
                                           p['noise.position_resolution'], p['noise.velocity_resolution'],
                                           p['noise.torque_std']),
            seed=None if p['seed'] < 0 else p['seed'],
            initial_position=p['initial_position'], initial_velocity=p['initial_velocity'])
        measurement = config.measurement
        self.robot: SimulatedRobot
        if self.arm_mode:
            try:
                self.robot = ArmRobot(first['robot'], self.joints, 1.0 / self.rate,
                                      '' if p['payload'] == 'empty' else p['payload'], p['initial_positions'],
                                      measurement, config.seed)
            except (ValueError, OSError) as error:
                raise ValueError(f'robot {first["robot"]}: {error}') from None
        else:
            self.robot = Joint6Robot(build_joint6_simulator(config), p['hold_positions'])
        self.sim = self.robot.sim
        self.grasp = self.sim.plant if isinstance(self.sim.plant, GraspedPayloadPlant) else None
        self.grasp_reported = HELD
        self.payload = p['payload']
        self.robot_name = first['robot'] or 'irb140 joint 6 (eq. 3.11)'
        self.reported_problems: list[str] = []
        self.dt_ns = 1e9 / self.rate

        # The published message is built once; each step only fills in numbers.
        self.state_msg = JointState()
        self.state_msg.name = list(JOINT_NAMES)
        self.clock_msg = Clock(clock=self.state_msg.header.stamp)
        self.state_pub = self.create_publisher(JointState, STATE_TOPIC, STREAM_QOS)
        self.clock_pub = self.create_publisher(Clock, '/clock', STREAM_QOS) if p['publish_clock'] else None
        self.diag_pub = diagnostics_publisher(self)
        # A deep queue: every command is seen (and counted when rejected) even after the process pauses.
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command, STREAM_QOS)

        self.command: list[float] | None = None  # last valid command [N m], in `joints` order
        self.command_time = -math.inf  # simulated time it arrived [s]
        self.commands_received = 0
        self.commands_rejected = 0
        self.last_reject_reason = ''
        self.watchdog_steps = 0
        self.overruns = 0
        self.stalls = 0
        self.error = ''
        self.command_publishers: list[str] = []
        self.conflict_steps = 0
        self.log: list[tuple[float, ...]] = []
        self.wall_start = time.monotonic()
        self._diag_window = (0, 0, 0, 0)  # steps, rejects, watchdog steps, saturated steps at the last report

        self.run_start: tuple[float, int] | None = None  # (wall time, steps) when stepping began
        if self.mode == 'realtime':
            self.phase = 'running'
            self.pace_origin: tuple[float, int] | None = None  # set by the first tick: start-up is not lateness
            self.create_timer(1.0 / self.rate, self._on_realtime_tick)
        else:
            self.phase = 'handshake'
            self.awaiting_since = math.inf
            self.next_hello = 0.0
            self.create_timer(min(0.02, self.handshake_period), self._on_lockstep_tick)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        self.create_timer(COMMAND_PUBLISHERS_PERIOD, self._check_command_publishers)
        self._publish_state()
        self._log_step()
        self.get_logger().info(
            f'simulating {self.robot_name} ({self.payload} payload) at {self.rate:g} Hz in {self.mode} mode; '
            f'commands on {COMMAND_TOPIC} for {self.joints}')

    # -- parameters ---------------------------------------------------------------------------------------------
    def _on_parameter_change(self, changes: dict[str, Any]) -> None:
        if 'effort_limit' in changes:
            if self.arm_mode:
                raise ValueError("effort_limit applies to the joint-6 model; a robot's limits are its description's")
            self.sim.effort_limit = float(changes['effort_limit'])
        if 'watchdog_timeout' in changes:
            self.watchdog_timeout = float(changes['watchdog_timeout'])

    # -- commands -----------------------------------------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            efforts = parse_effort_command(msg.data, self.joints)
        except CommandRejectedError as rejection:
            self.commands_rejected += 1
            self.last_reject_reason = str(rejection)
            self.get_logger().warn(f'rejected command: {rejection}; keeping the previous valid command',
                                   throttle_duration_sec=1.0)
            valid = False
        else:
            self.command = efforts
            self.command_time = self.sim.time
            self.commands_received += 1
            valid = True
        if self.mode != 'lockstep' or self.error or self.finished or is_unsolicited(msg):
            return  # an unsolicited command (a controller's watchdog zero) answers no state
        now = time.monotonic()
        if self.phase in ('handshake', 'stalled'):
            if valid:
                if self.phase == 'stalled':
                    self.get_logger().info('commands are back: settling, then lockstep resumes')
                self.phase = 'settling'
                self.settle_deadline = now + self.handshake_settle
                self.settle_limit = now + 10.0 * self.handshake_settle
        elif self.phase == 'settling':
            if valid:
                self.settle_deadline = min(now + self.handshake_settle, self.settle_limit)
        else:  # running: any command answers the last published state
            self._step_and_publish()

    def _check_command_publishers(self) -> None:
        """Two controllers on one joint fight each other: refuse all commands while more than one publishes."""
        names = sorted(f'{info.node_namespace.rstrip("/")}/{info.node_name}'
                       if not info.node_name.startswith('_NODE_NAME_UNKNOWN') else 'a node not discovered yet'
                       for info in self.get_publishers_info_by_topic(COMMAND_TOPIC))
        if (len(names) > 1) != (len(self.command_publishers) > 1):
            if len(names) > 1:
                self.get_logger().error(f'{len(names)} publishers on {COMMAND_TOPIC} ({", ".join(names)}): every '
                                        'command is refused and the torque is zero until one is left')
            else:
                self.get_logger().warn(f'one publisher on {COMMAND_TOPIC} again ({", ".join(names) or "none"}): '
                                       'its commands apply')
        self.command_publishers = names

    def _torque(self) -> list[float] | None:
        """The last valid command while it is fresh, else None = zero torque (the watchdog, or two controllers)."""
        if len(self.command_publishers) > 1:
            self.conflict_steps += 1
            return None
        if self.command is not None and self.sim.time - self.command_time <= self.watchdog_timeout:
            return self.command
        self.watchdog_steps += 1
        return None

    # -- stepping -----------------------------------------------------------------------------------------------
    def _step_and_publish(self) -> None:
        if self.finished or self.error:
            return
        try:
            self.robot.step(self._torque())
        except PlantDivergedError as error:
            self.error = str(error)
            self.get_logger().error(f'{error}; the simulation stops (safe state), diagnostics report ERROR')
            return
        problems = self.robot.problems()
        if problems != self.reported_problems:
            for problem in problems:
                self.get_logger().error(f'{problem} at t = {self.sim.time:.3f} s')
            self.reported_problems = problems
        if self.grasp is not None and self.grasp.phase != self.grasp_reported:
            self._report_grasp()
        self._publish_state()
        self._log_step()
        if self.duration > 0.0 and self.sim.steps * self.sim.dt >= self.duration - 0.5 * self.sim.dt:
            self.finished = True

    def _report_grasp(self) -> None:
        grasp, self.grasp_reported = self.grasp, self.grasp.phase
        message = (f'{self.payload} {grasp.phase} at t = {self.sim.time:.3f} s (axial load {grasp.load:.2f} N, '
                   f'static capacity {grasp.grasp.static_force:g} N, slip {grasp.slip * 1e3:.1f} mm)')
        if grasp.phase == LOST:
            self.get_logger().error(f'payload lost: {message}; the joint carries the empty gripper from now on')
        else:
            self.get_logger().info(message, throttle_duration_sec=1.0)

    def _publish_state(self) -> None:
        """Publish the current step's measurement (re-publishing a step repeats the same noisy sample)."""
        stamp_ns = round(self.sim.steps * self.dt_ns)
        msg = self.state_msg
        stamp = msg.header.stamp  # one Time object, shared with the Clock message
        stamp.sec, stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.position, msg.velocity, msg.effort = self.robot.published()
        self.state_pub.publish(msg)
        if self.clock_pub is not None:
            self.clock_pub.publish(self.clock_msg)
        self.awaiting_since = time.monotonic()

    def _log_step(self) -> None:
        if self.log_path is not None:
            if self.arm_mode:
                self.log.append(self.robot.log_row())
                return
            slip = self.grasp.slip if self.grasp is not None else 0.0
            lost = 1.0 if self.grasp is not None and self.grasp.phase == LOST else 0.0
            self.log.append((*self.robot.log_row(), slip, lost))

    def _step_due(self, now: float) -> None:
        """Real-time pacing: take every step that wall time says is due since the pacing origin."""
        origin_wall, origin_steps = self.pace_origin
        due = math.floor((now - origin_wall) * self.rate) - (self.sim.steps - origin_steps)
        if due > max(1.0, MAX_CATCHUP_TIME * self.rate):
            self.overruns += 1
            self.pace_origin = (now, self.sim.steps)
            due = 1
        for _ in range(max(0, due)):
            self._step_and_publish()

    def _on_realtime_tick(self) -> None:
        now = time.monotonic()
        if self.pace_origin is None:
            self.pace_origin = self.run_start = (now, self.sim.steps)
        self._step_due(now)

    def _on_lockstep_tick(self) -> None:
        now = time.monotonic()
        if self.phase == 'handshake':
            if now >= self.next_hello:
                self._publish_state()
                self.next_hello = now + self.handshake_period
        elif self.phase == 'settling':
            if now >= self.settle_deadline:
                self.phase = 'running'
                if self.run_start is None:
                    self.run_start = (now, self.sim.steps)
                self._step_and_publish()
        elif self.phase == 'running':
            if now - self.awaiting_since > self.stall_timeout and not (self.finished or self.error):
                self.phase = 'stalled'
                self.stalls += 1
                self.pace_origin = (now, self.sim.steps)
                self.get_logger().warn(f'no command answered the state at t = {self.sim.time:.4f} s within '
                                       f'{self.stall_timeout} s; stepping on in real time')
        else:  # stalled
            self._step_due(now)

    # -- diagnostics and exit -----------------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        steps, rejects, watchdog, saturated = (self.sim.steps, self.commands_rejected, self.watchdog_steps,
                                               self.sim.saturated_steps)
        last = self._diag_window
        self._diag_window = (steps, rejects, watchdog, saturated)
        wall = time.monotonic() - self.wall_start
        problems = []
        if self.error:
            problems.append(self.error)
        if self.phase in ('handshake', 'settling', 'stalled'):
            problems.append(f'lockstep {self.phase}')
        if watchdog > last[2]:
            problems.append('watchdog: zero torque (no fresh valid command)')
        if rejects > last[1]:
            problems.append(f'rejected commands: {self.last_reject_reason}')
        if saturated > last[3]:
            problems.append('effort saturated')
        grasp = self.grasp
        if grasp is not None and grasp.phase != HELD:
            problems.append(f'payload {grasp.phase}' + (f' at t = {grasp.lost_after_steps * self.sim.dt:.3f} s'
                                                        if grasp.phase == LOST else ''))
        lost = grasp is not None and grasp.phase == LOST
        problems += self.robot.problems()
        conflict = len(self.command_publishers) > 1
        if conflict:
            problems.append(f'{len(self.command_publishers)} command publishers '
                            f'({", ".join(self.command_publishers)}): all refused, zero torque')
        level = ERROR if self.error or lost or conflict or self.robot.problems() else (WARN if problems else OK)
        values = {
            'mode': self.mode, 'phase': self.phase, 'payload': self.payload, 'sim_time': f'{self.sim.time:.6f}',
            'steps': str(steps), 'real_time_factor': f'{self.sim.time / wall:.3f}' if wall > 0 else '0',
            'commands_received': str(self.commands_received), 'commands_rejected': str(rejects),
            'watchdog_steps': str(watchdog), 'saturated_steps': str(saturated), 'overruns': str(self.overruns),
            'lockstep_stalls': str(self.stalls), 'command_publishers': ', '.join(self.command_publishers),
            'conflict_steps': str(self.conflict_steps), 'robot': self.robot_name,
            **{key: ', '.join(f'{v:.9g}' for v in np.atleast_1d(value)) for key, value in (
                ('position', self.sim.position), ('velocity', self.sim.velocity),
                ('effort', self.sim.applied_effort))},
            'grasp': grasp.phase if grasp is not None else 'rigid',
            'grasp_slip': f'{grasp.slip:.6f}' if grasp is not None else '0',
            'grasp_load': f'{grasp.load:.3f}' if grasp is not None else '0'}
        hardware = self.robot_name if self.arm_mode else 'irb140_joint6_sim'
        publish_status(self, self.diag_pub, f'sim_node: {self.robot_name if self.arm_mode else "IRB 140 joint 6"}',
                       hardware, level,
                       '; '.join(problems) if problems else 'running', values)

    def close(self) -> None:
        """Write the trajectory log; report the run."""
        if self.log_path is not None:
            try:
                if self.arm_mode:  # t, then (N x 6) q, q dot, measured q, measured q dot, applied effort
                    data = np.array(self.log, dtype=float).reshape(-1, 31)
                    columns = {key: data[:, 1 + 6 * k:7 + 6 * k] for k, key in enumerate(
                        ('q', 'qd', 'q_measured', 'qd_measured', 'effort'))}
                    np.savez(self.log_path, t=data[:, 0], **columns, joint_names=np.array(JOINT_NAMES),
                             rate=self.rate, mode=self.mode, payload=self.payload, robot=self.robot_name)
                else:
                    data = np.array(self.log, dtype=float).reshape(-1, 8)
                    np.savez(self.log_path, t=data[:, 0], q=data[:, 1], qd=data[:, 2], q_measured=data[:, 3],
                             qd_measured=data[:, 4], effort=data[:, 5], slip=data[:, 6],
                             payload_lost=data[:, 7] > 0.5, rate=self.rate, mode=self.mode, payload=self.payload)
            except OSError as error:  # e.g. the disk filled up during the run: say so, never a traceback
                self.get_logger().error(f'trajectory_log {self.log_path} not written: {error.strerror or error}')
        now = time.monotonic()
        started, first_step = self.run_start or (now, self.sim.steps)
        run_wall = now - started
        factor = (self.sim.steps - first_step) * self.sim.dt / run_wall if run_wall > 0 else 0.0
        self.get_logger().info(
            f'stopped at t = {self.sim.time:.3f} s after {self.sim.steps} steps; stepping took {run_wall:.3f} s '
            f'wall ({factor:.2f}x real time; start-up {started - self.wall_start:.2f} s); commands '
            f'{self.commands_received} valid, {self.commands_rejected} rejected; watchdog steps '
            f'{self.watchdog_steps}; lockstep stalls {self.stalls}')


def main(argv: list[str] | None = None) -> int:
    return run_node(SimNode, 'irb_sim', 'sim_node', SUMMARY, _help_specs(), argv)


if __name__ == '__main__':
    sys.exit(main())
