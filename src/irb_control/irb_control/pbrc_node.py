"""pbrc_node: the passivity-based robust controller (thesis eq. 2.65-2.71, 2.80; eq. 4.3-4.6 for joint 6) over
ROS 2, for the thesis's joint 6 (n = 1) or every joint of a robot's arm (n = its joints)."""

from __future__ import annotations

import math
import os
import sys
import time
from array import array
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from irb_common import topics
from irb_common.diagnostics import ERROR, OK, WARN, diagnostics_publisher, publish_status
from irb_common.effort import send_final_zero, unsolicited_zero
from irb_common.parameters import ParamSpec, declare_parameters, refuse_parameters
from irb_common.qos import CONTROL_QOS, REFERENCE_QOS, STREAM_QOS
from irb_common.runner import StoppableNode, run_node
from irb_common.trajectory import ReceivedTrajectory
from irb_control.pbrc import ArmPbrcModel, PassivityBasedController, PbrcGains
from irb_model import JOINT_NAMES, PARAMETER_NAMES, Joint6Params, load_joint6_params
from irb_model.errors import InputError
from irb_model.resources import MAX_MODEL_BYTES, MAX_YAML_BYTES, read_regular_file

if TYPE_CHECKING:
    from rclpy.node import Node

    from irb_model.arm import ArmModel
    from irb_model.description import RobotDescription

SUMMARY = """\
Passivity-based robust controller (irb_control/pbrc.py): u = Y(q, q', a, v)(theta_0 + delta_theta) - K' r with
v = q_d' - lambda1 q~, a = q_d'' - lambda2 q~', r = q' - v per joint (thesis eq. 2.65-2.71 with the robust term
of eq. 2.80). Two models, one law and one set of parameters sized by the controlled joints:
  robot ''   the thesis's joint 6 (n = 1, eq. 4.3-4.6 on eq. 3.11): theta_hat = k1..ku (Table 3.2, or
             model_file: the k1..ku YAML irb-identify --out writes; ident_node apply_to sets k1..ku), torque gain
             K' = K/ku, `joint` the controlled joint.
  robot NAME every joint of that arm (a name of irb-robot list, or a URDF; n = its joints, commands in the model's
             order): Y theta = M a + C v + g + A a + f(v), theta_hat = model_file (a URDF with identified dynamics,
             as irb-identify --out and ident_node model_out write it; '' = the description's; changeable at run
             time, so ident_node's apply_to push takes effect) with the load data payload.* (ABB's: mass, centre
             of mass and inertia at the flange; changeable at run time, e.g. at a pick), torque gain K M_ii(0),
             optionally adapted (adaptation). The reference must name every joint of the arm.
lambda1, lambda2, K, effort_limit and velocity_limit have one value per controlled joint (1 for joint 6);
`pbrc_node --help robot:=NAME` lists the parameters of an arm. A parameter of the other model is refused.

A torque is computed on every /joint_states message and published on /effort_controller/commands, so it works
in the simulator's lockstep mode and at 1 kHz in real time.

Reference: trajectory_msgs/JointTrajectory on `reference_topic` (a new message replaces the old one, as in
ros2_control's trajectory controller). Point i applies from header.stamp + time_from_start_i (stamp 0 = the
latest state's time) until the next point; between points the reference is extended from the last point with
its velocity and acceleration (q_i + q_i' dt + q_i'' dt^2/2). excitation_node publishes one such point per state.
The reference is sampled at the state's stamp + lookahead (half a control period compensates the hold's lag).

Safety: no fresh state for state_timeout s (wall clock), or a reference that ended more than reference_timeout
s ago (or never came) -> zero torque and an ERROR diagnostic; |q'| of a joint above its velocity_limit -> zero
torque and ERROR; NaN/inf or wrong-size states and references are rejected (throttled warning; a rejected state
is answered with zero torque); the output is clamped to +-effort_limit per joint (with a robot at most the
description's limits, and velocity_limit too); an explicit zero command is sent at shutdown (the ros2_control
forward controller holds the last command forever)."""

WATCHDOG_PERIOD = 0.02  # s: the state watchdog's tick

# Defaults per model: the thesis's gains (chapter 4) and limits for joint 6; for an arm the gains measured in
# test_pbrc_arm.py, its limits the description's.
JOINT6_GAINS = {'lambda1': 2.0, 'lambda2': 1.0, 'K': 2.0}  # 1/s
ARM_GAINS = {'lambda1': 10.0, 'lambda2': 10.0, 'K': 20.0}  # 1/s
JOINT6_LIMITS = {'effort_limit': 150.0, 'velocity_limit': 6.0}  # N m, rad/s
PER_JOINT = ('lambda1', 'lambda2', 'K', 'effort_limit', 'velocity_limit')

FIRST_SPECS = [  # declared first: they decide the model, hence the other parameters and their defaults
    ParamSpec('robot', '', "'' = joint 6 with the eq. 3.11 model; a robot name or .urdf path = the whole arm"),
    ParamSpec('model_file', '', "the controller's model, recognised by what the file holds: for joint 6 a YAML "
              "with k1..ku (irb-identify --out; '' = thesis Table 3.2; read at start-up only: the defaults of "
              "k1..ku), for an arm a URDF with identified dynamics ('' = the description's)", read_only=False),
]
COMMON_SPECS = [
    ParamSpec('reference_topic', topics.REFERENCE, 'JointTrajectory reference topic (reference_node publishes '
              f'here; excitation_node on {topics.EXCITATION_REFERENCE})'),
    ParamSpec('rho', 0.0, 'bound on |theta - theta_0| in physical units (eq. 2.79); 0 = no robust term', '',
              0.0, 1e4, read_only=False),
    ParamSpec('epsilon', 0.01, 'boundary layer of eq. 2.80', 'N m rad/s', 1e-9, 1e3, read_only=False),
    ParamSpec('friction_compensation', True, "friction in theta_0 (joint 6: k1, k2); false = the thesis's 'eNFC' "
              'case', read_only=False),
    ParamSpec('lookahead', 0.5e-3, 'reference and position evaluated this far ahead (half the period)', 's',
              0.0, 0.1, read_only=False),
    ParamSpec('state_timeout', 0.1, 'zero torque when no state came for this long', 's', 1e-3, 10.0,
              read_only=False),
    ParamSpec('reference_timeout', 0.1, 'zero torque when the reference ended this long ago', 's', 1e-3, 10.0,
              read_only=False),
    ParamSpec('diagnostics_period', 1.0, 'period of /diagnostics', 's', 0.05, 60.0),
]
ARM_ONLY_SPECS = [
    ParamSpec('adaptation', 0.0, 'gamma of the Slotine-Li update of theta_hat (irb_control/pbrc.py; projected onto '
              'physically consistent parameters); 0 = theta_hat stays the model', '1/(N m rad)', 0.0, 1e3,
              read_only=False),
    ParamSpec('payload.mass', 0.0, "load data at the flange: mass (at most 1.5 x the description's rated payload: "
              'irb_model.validation)', 'kg', 0.0, 1e3, read_only=False),
    ParamSpec('payload.com', [0.0, 0.0, 0.0], "load data: centre of mass in the flange frame (within the arm's "
              'length beyond joint 2 of the flange)', 'm', -5.0, 5.0, length=3, read_only=False),
    ParamSpec('payload.inertia', [0.0] * 6, 'load data: ixx iyy izz ixy ixz iyz about the centre of mass '
              '(realisable, principal moments <= mass x that length^2)', 'kg m^2', -1e3, 1e3, length=6,
              read_only=False),
]
JOINT6_ONLY = ('joint', *PARAMETER_NAMES)
ARM_ONLY = tuple(spec.name for spec in ARM_ONLY_SPECS)


def per_joint_specs(gains: dict[str, float], efforts: Sequence[float], speeds: Sequence[float],
                    bounded: bool = False) -> list[ParamSpec]:
    """lambda1, lambda2, K, effort_limit and velocity_limit, one value per controlled joint (as many as `efforts`):
    the defaults `gains` for every joint and the limits given; `bounded` (a robot's limits): their ranges end at
    the largest limit (each joint's own bound is check_per_joint's)."""
    n = len(efforts)
    effort_high, speed_high = (float(max(efforts)), float(max(speeds))) if bounded else (1e4, 100.0)
    return [ParamSpec('lambda1', [gains['lambda1']] * n, 'lambda1 of eq. 2.66 / 4.4, one per joint', '1/s', 1e-3,
                      1e3, read_only=False),
            ParamSpec('lambda2', [gains['lambda2']] * n, 'lambda2 of eq. 2.67 / 4.5, one per joint', '1/s', 1e-3,
                      1e3, read_only=False),
            ParamSpec('K', [gains['K']] * n, 'K of eq. 2.71 / 4.3, one per joint (acceleration gain; torque gain K/ku '
                      'for joint 6, K M_ii(0) for an arm)', '1/s', 1e-3, 1e4, read_only=False),
            ParamSpec('effort_limit', [float(x) for x in efforts], "output clamp, one per joint (with a robot at most "
                      "the description's)", 'N m', 1e-3, effort_high, read_only=False),
            ParamSpec('velocity_limit', [float(x) for x in speeds], 'zero torque and ERROR above this speed, one per '
                      "joint (with a robot at most the description's)", 'rad/s', 1e-3, speed_high, read_only=False)]


def model_specs(theta: Joint6Params) -> list[ParamSpec]:
    ranges = {'k1': (0.0, 1e3), 'k2': (0.0, 1e3), 'k3': (-1e3, 1e3), 'k4': (-1e3, 1e3), 'ku': (1e-6, 1e3)}
    return [ParamSpec(n, getattr(theta, n), f'theta_hat {n} (eq. 3.11); ident_node apply_to sets them',
                      low=ranges[n][0], high=ranges[n][1], read_only=False) for n in PARAMETER_NAMES]


def joint6_specs(theta: Joint6Params) -> list[ParamSpec]:
    """The parameters of the joint-6 controller after FIRST_SPECS and COMMON_SPECS: one joint, k1..ku."""
    return [ParamSpec('joint', 'joint_6', 'controlled joint', choices=JOINT_NAMES),
            *per_joint_specs(JOINT6_GAINS, [JOINT6_LIMITS['effort_limit']], [JOINT6_LIMITS['velocity_limit']]),
            *model_specs(theta)]


def arm_specs(arm: ArmModel) -> list[ParamSpec]:
    """The parameters of an arm's controller after FIRST_SPECS and COMMON_SPECS: its joints' gains and limits
    (the description's), adaptation and the load data."""
    return [*per_joint_specs(ARM_GAINS, arm.limits['effort'], arm.limits['velocity'], bounded=True),
            *ARM_ONLY_SPECS]


def holds_urdf(text: str) -> bool:
    """A URDF is XML: its first non-blank character is '<', which no YAML mapping of k1..ku starts with."""
    return text.lstrip().startswith('<')


def joint6_model(model_file: str) -> Joint6Params:
    """theta_hat of joint 6: thesis Table 3.2 ('') or model_file's k1..ku; a URDF there is refused (InputError)."""
    if not model_file:
        return load_joint6_params()
    if holds_urdf(read_regular_file(model_file, InputError, 'model_file', MAX_YAML_BYTES)):
        raise InputError(f"model_file {model_file} holds a URDF (an arm's model): joint 6 (robot '') takes a YAML "
                         'with k1..ku (irb-identify --out); robot:=NAME controls the arm of that model')
    return load_joint6_params(model_file)


def check_arm_model_file(model_file: str, robot: str) -> str:
    """The path load_robot reads for model_file (a path, not a robot name); InputError unless the file holds a
    URDF (a regular file of at most MAX_MODEL_BYTES)."""
    if not holds_urdf(read_regular_file(model_file, InputError, 'model_file', MAX_MODEL_BYTES)):
        raise InputError(f'model_file {model_file} holds no URDF: robot {robot} takes a URDF with the arm\'s '
                         "identified dynamics (irb-identify --out); a YAML of k1..ku is joint 6's (robot '')")
    return model_file if model_file.endswith('.urdf') or os.sep in model_file else os.path.join(os.curdir, model_file)


def check_per_joint(p: dict[str, Any], joints: Sequence[str], upper: dict[str, Sequence[float]] | None = None
                    ) -> None:
    """InputError in one line unless each of PER_JOINT has one value per joint and, where `upper` gives bounds
    (a robot: the description's effort and velocity limits), none is above its joint's."""
    n = len(joints)
    for name in PER_JOINT:
        if len(p[name]) != n:
            raise InputError(f'{name} needs {n} value{"s" if n > 1 else ""}, one per joint ({", ".join(joints)}), '
                             f'got {len(p[name])}')
    for name, bounds in (upper or {}).items():
        for joint, value, bound in zip(joints, p[name], bounds, strict=True):
            if value > bound:
                raise InputError(f"{name} of {joint} = {value:g} is above the description's {float(bound):g}")


def load_arm(robot: str) -> ArmModel:
    """The robot's arm (a name of irb-robot list or a URDF); InputError in one line naming `robot`."""
    from irb_model.robots import load_robot  # Pinocchio: the arm's path only

    try:
        return load_robot(robot)
    except (ValueError, OSError) as error:
        raise InputError(f'robot {robot}: {error}') from None


def refuse_other_model(node: Node, robot: str) -> None:
    """InputError in one line when a start-up override sets a parameter of the model `robot` does not choose."""
    if robot:
        refuse_parameters(node, JOINT6_ONLY, f'to the joint-6 controller only (robot {robot} controls the whole '
                                             'arm: its model is model_file or the description)')
    else:
        refuse_parameters(node, ARM_ONLY, "to a robot's arm only (robot:=NAME, e.g. robot:=irb140); without robot "
                                          "pbrc_node controls the thesis's joint 6")


def help_specs(choices: dict[str, str]) -> list[ParamSpec]:
    """--help's table: the parameters of joint 6, or with robot:=NAME those of that arm."""
    robot = choices.get('robot', '')
    specific = arm_specs(load_arm(robot)) if robot else joint6_specs(joint6_model(choices.get('model_file', '')))
    return [*FIRST_SPECS, *COMMON_SPECS, *specific]


def gains_text(values: Sequence[float]) -> str:
    return ' '.join(f'{float(x):g}' for x in values)


class PbrcNode(StoppableNode):
    def __init__(self) -> None:
        super().__init__('pbrc_node')
        first = declare_parameters(self, FIRST_SPECS, on_change=self._on_parameter_change)
        self.robot = first['robot']
        self.arm: ArmModel | None = None
        self.description: RobotDescription | None = None
        self.model_arm: ArmModel | None = None  # the controller's model without load data (model_file's)
        if self.robot:
            from irb_model.robots import known_description

            self.arm = load_arm(self.robot)
            self.description = known_description(self.arm)  # rated payload, mass of the links
        refuse_other_model(self, self.robot)
        specific = arm_specs(self.arm) if self.arm is not None else joint6_specs(joint6_model(first['model_file']))
        self.p = {**first, **declare_parameters(self, [*COMMON_SPECS, *specific],
                                                on_change=self._on_parameter_change)}
        self.joints = tuple(self.arm.joint_names) if self.arm is not None else (self.p['joint'],)
        self.joint = '' if self.robot else self.joints[0]
        self._build_controller(self.p)
        self.command = Float64MultiArray()
        self.publisher = self.create_publisher(Float64MultiArray, topics.COMMAND, STREAM_QOS)
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_state, CONTROL_QOS)
        self.create_subscription(JointTrajectory, self.p['reference_topic'], self._on_reference, REFERENCE_QOS)
        self.diag_pub = diagnostics_publisher(self)
        self.create_timer(WATCHDOG_PERIOD, self._watchdog)
        self.create_timer(self.p['diagnostics_period'], self._publish_diagnostics)
        self.reference: ReceivedTrajectory | None = None
        self.order: list[int] | None = None
        self._columns, self._columns_of = np.zeros(0, dtype=int), None  # order as an index array, and its list
        self.last_state_wall = -math.inf
        self.last_watchdog = time.monotonic()
        self.last_state_ns = 0
        self.fault = 'waiting for the first state'
        self.rejected = 0
        self.errors: list[float] = []
        p = self.p
        model = p['model_file'] or ('the description' if self.robot else 'thesis Table 3.2')
        self.get_logger().info(f'PBRC on {self.robot + " joints " if self.robot else ""}{", ".join(self.joints)}: '
                               f'lambda1 {gains_text(p["lambda1"])}, lambda2 {gains_text(p["lambda2"])}, K '
                               f'{gains_text(p["K"])}, rho={p["rho"]:g}; model {model}; reference on '
                               f'{p["reference_topic"]}')

    def _controller_arm(self, p: dict[str, Any], reload: bool) -> tuple[ArmModel, ArmModel]:
        """The controller's model without and with the load data: model_file (identified URDF; read again only
        when `reload`, else the one held) or the robot's description. Both are validated (irb_model.validation):
        a regular file of bounded size holding a URDF, physical, the mass of this robot's links, and load data it
        can carry; InputError (the change is refused) otherwise."""
        from irb_model.arm import LoadData
        from irb_model.robots import check_load, load_robot

        assert self.arm is not None
        ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in p['payload.inertia'])
        load = LoadData(float(p['payload.mass']), tuple(float(c) for c in p['payload.com']),
                        (ixx, iyy, izz, ixy, ixz, iyz))
        check_load(load, self.arm, self.description)  # before any file is read
        arm = self.model_arm if self.model_arm is not None and not reload else self.arm
        if p['model_file'] and (reload or self.model_arm is None):
            arm = load_robot(check_arm_model_file(p['model_file'], self.robot), description=self.description)
            same = (tuple(arm.joint_names) == self.joints and len(arm.model.jointPlacements) == len(
                self.arm.model.jointPlacements) and all(
                np.allclose(a.homogeneous, b.homogeneous, atol=1e-9)
                for a, b in zip(arm.model.jointPlacements, self.arm.model.jointPlacements, strict=True)))
            if not same:
                raise InputError(f'model_file {p["model_file"]} is not a model of {self.robot} (other joints or '
                                 'kinematics)')
        return arm, arm.with_payload(load if load.mass > 0 else None)

    def _build_controller(self, p: dict[str, Any], load_only: bool = False, reload: bool = True) -> None:
        """The controller of the parameters `p`, built whole before it replaces the old one (a failure leaves the
        running controller, its model and limits as they were); the model file is read only when `reload`."""
        if self.arm is not None:
            check_per_joint(p, self.joints, {'effort_limit': self.arm.limits['effort'],
                                             'velocity_limit': self.arm.limits['velocity']})
            gains = PbrcGains(p['lambda1'], p['lambda2'], p['K'], p['rho'], p['epsilon'],
                              p['friction_compensation'], p['adaptation'])
            model_arm, loaded = self._controller_arm(p, reload)
            model = ArmPbrcModel(loaded, p['friction_compensation'])
            previous = getattr(self, 'controller', None)
            if load_only and previous is not None:  # new load data: what the adaptation learnt is kept
                controller = previous.with_model(model)
            else:
                controller = PassivityBasedController(model, gains, np.array(p['effort_limit'], dtype=float))
            self.controller, self.model_arm = controller, model_arm
        else:
            check_per_joint(p, self.joints)
            gains = PbrcGains(p['lambda1'], p['lambda2'], p['K'], p['rho'], p['epsilon'],
                              p['friction_compensation'])
            theta = Joint6Params(*(float(p[n]) for n in PARAMETER_NAMES))
            self.controller = PassivityBasedController(theta, gains, p['effort_limit'])
        self.velocity_limits = np.array(p['velocity_limit'], dtype=float)
        self.velocity_limit = float(self.velocity_limits[0])  # the one joint's, as a float for its 1 kHz loop

    def _on_parameter_change(self, changes: dict[str, Any]) -> None:
        if not changes:  # a change of the other declaration's parameters
            return
        if 'model_file' in changes and not self.robot:
            raise InputError('model_file is read at start-up for joint 6 (set k1..ku at run time)')
        changes = {name: list(value) if isinstance(value, array | tuple) else value
                   for name, value in changes.items()}
        candidate = {**self.p, **changes}
        load_only = bool(self.robot) and all(name.startswith('payload.') for name in changes)
        # raises for an inconsistent set: rclpy refuses it; the model file is read again only when it is named
        self._build_controller(candidate, load_only, reload='model_file' in changes)
        self.p = candidate
        if 'model_file' in changes or any(name.startswith('payload.') for name in changes):
            self.get_logger().info(f'controller model now {candidate["model_file"] or "the description"} with '
                                   f'{candidate["payload.mass"]:g} kg load data at t = '
                                   f'{max(self.last_state_ns, 0) * 1e-9:.3f} s')

    # -- inputs -------------------------------------------------------------------------------------------------
    def _reject(self, what: str) -> None:
        self.rejected += 1
        self.get_logger().warn(f'rejected {what}', throttle_duration_sec=1.0)

    def _on_reference(self, msg: JointTrajectory) -> None:
        try:
            self.reference = ReceivedTrajectory.of(msg, self.joints, self.last_state_ns)
        except ValueError as rejection:
            self._reject(str(rejection))

    def _state_columns(self, msg: JointState) -> list[int] | None:
        names = msg.name
        order = self.order
        if order is None or len(names) <= max(order) or any(names[i] != j for i, j in zip(order, self.joints,
                                                                                          strict=True)):
            order = [names.index(j) for j in self.joints] if all(j in names for j in self.joints) else None
            self.order = order
        return order

    def _on_state(self, msg: JointState) -> None:
        order = self._state_columns(msg)
        if order is None or max(order) >= len(msg.position) or max(order) >= len(msg.velocity):
            self._reject(f'state without position/velocity of {", ".join(self.joints)}')
            return self._send_zero()
        if self.controller.scalar:  # one joint in floats (the thesis's 1 kHz loop: no numpy per state)
            q, qd = msg.position[order[0]], msg.velocity[order[0]]
            finite = math.isfinite(q) and math.isfinite(qd)
        else:  # the message's arrays as numpy without a copy, then the controlled joints
            columns = self._columns if self._columns_of is order else np.array(order)
            self._columns, self._columns_of = columns, order
            q = np.frombuffer(msg.position, dtype=float)[columns] if isinstance(msg.position, array) else np.array(
                msg.position, dtype=float)[columns]
            qd = np.frombuffer(msg.velocity, dtype=float)[columns] if isinstance(msg.velocity, array) else np.array(
                msg.velocity, dtype=float)[columns]
            finite = math.isfinite(float(q.sum() + qd.sum()))
        if not finite:
            self._reject('state with NaN/inf')
            return self._send_zero()
        self.last_state_wall = time.monotonic()
        previous_ns = self.last_state_ns
        self.last_state_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        p = self.p
        period = (self.last_state_ns - previous_ns) * 1e-9  # the adaptation's step: the states' own period
        period = period if 0.0 < period < p['state_timeout'] else 0.0
        if self.controller.scalar:
            if abs(qd) > self.velocity_limit:
                return self._fail(f'|q dot| = {abs(qd):.4g} rad/s above velocity_limit {self.velocity_limit:g}')
        elif float((np.abs(qd) - self.velocity_limits).max()) > 0.0:
            worst = int(np.argmax(np.abs(qd) - self.velocity_limits))
            return self._fail(f'|q dot| of {self.joints[worst]} = {abs(qd[worst]):.4g} rad/s above its velocity '
                              f'limit {self.velocity_limits[worst]:g} (velocity_limit)')
        reference = self.reference
        if reference is None:
            # not ready: the zero is no answer, so a lockstep simulator stays in its handshake (does not step the
            # arm under zero torque) until the reference has arrived
            return self._fail('no reference yet', solicited=False)
        if self.last_state_ns > reference.end_ns + p['reference_timeout'] * 1e9:
            return self._fail('reference is stale (ended more than reference_timeout ago)')
        lookahead = p['lookahead']
        q_d, qd_d, qdd_d = reference.sample(self.last_state_ns + round(lookahead * 1e9))
        output = self.controller.torque(q, qd, q_d, qd_d, qdd_d, lookahead, period)
        self.fault = ''
        error = q - reference.sample(self.last_state_ns)[0]
        if self.controller.scalar:
            self.errors.append(error)
            self._send([output.torque])
        else:
            self.errors.append(float(np.abs(error).max()))
            self._send(output.torque.tolist())

    def _fail(self, reason: str, solicited: bool = True) -> None:
        if reason != self.fault:
            self.get_logger().error(f'{reason}: zero torque')
        self.fault = reason
        if solicited:
            self._send_zero()
        else:  # not an answer to a state: marked, so a lockstep simulator does not take it as one
            self.publisher.publish(unsolicited_zero(len(self.joints)))

    def _send_zero(self) -> None:
        self._send([0.0] * len(self.joints))

    def _send(self, torques: list[float]) -> None:
        self.command.data = torques
        self.publisher.publish(self.command)

    def _watchdog(self) -> None:
        """Zero torque once no state came for state_timeout. A tick that comes late (this process was paused)
        cannot tell stale states from its own pause: it restarts the clock and lets queued states arrive."""
        now = time.monotonic()
        late, self.last_watchdog = now - self.last_watchdog > 2.5 * WATCHDOG_PERIOD, now
        if late:
            if self.last_state_wall > -math.inf:
                self.last_state_wall = now
            return
        stale = now - self.last_state_wall > self.p['state_timeout']
        if stale and self.last_state_wall > -math.inf and self.fault != 'state is stale':
            self._fail('state is stale', solicited=False)

    def _publish_diagnostics(self) -> None:
        errors, self.errors = self.errors, []
        values = {'fault': self.fault or 'none', 'rejected_inputs': self.rejected, 'samples': len(errors),
                  'max_abs_error': f'{max(map(abs, errors)):.3e}' if errors else 'nan',
                  'rms_error': f'{math.sqrt(sum(e * e for e in errors) / len(errors)):.3e}' if errors else 'nan'}
        if self.robot:
            values.update({n: str(self.p[n]) for n in ('lambda1', 'K', 'rho', 'model_file', 'payload.mass',
                                                       'adaptation')})
            theta0, theta_hat = self.controller.theta0, np.asarray(self.controller.theta_hat)
            change = np.linalg.norm(theta_hat - theta0) / np.linalg.norm(theta0)
            values['adapted_change'] = f'{change:.3e}'  # |theta_hat - theta_0| / |theta_0|
        else:
            values.update({n: gains_text(self.p[n]) for n in ('lambda1', 'lambda2', 'K')})
            values.update({n: self.p[n] for n in ('rho', *PARAMETER_NAMES)})
        level = ERROR if self.fault else (WARN if self.rejected else OK)
        name = self.robot or 'irb140_joint6'
        publish_status(self, self.diag_pub, f'pbrc_node: {self.robot or self.joint}', name, level,
                       self.fault or 'tracking', values)

    def close(self) -> None:
        send_final_zero(self.publisher, len(self.joints))


def main(argv: list[str] | None = None) -> int:
    return run_node(PbrcNode, 'irb_control', 'pbrc_node', SUMMARY, help_specs, argv)


if __name__ == '__main__':
    sys.exit(main())
