"""pbrc_node: the passivity-based robust controller (thesis eq. 4.3-4.6, 2.80) for one joint over ROS 2."""

from __future__ import annotations

import math
import sys
import time
from array import array
from typing import TYPE_CHECKING, Any

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from irb_common.diagnostics import ERROR, OK, WARN, diagnostics_publisher, publish_status
from irb_common.effort import COMMAND_TOPIC, send_final_zero, unsolicited_zero
from irb_common.parameters import ParamSpec, declare_parameters
from irb_common.qos import CONTROL_QOS, REFERENCE_QOS, STREAM_QOS
from irb_common.runner import StoppableNode, run_node
from irb_common.trajectory import ReceivedTrajectory
from irb_control.pbrc import ArmPbrcModel, PassivityBasedController, PbrcGains
from irb_model import JOINT_NAMES, PARAMETER_NAMES, Joint6Params, load_joint6_params
from irb_model.errors import InputError

if TYPE_CHECKING:
    from irb_model.arm import ArmModel
    from irb_model.description import RobotDescription

SUMMARY = """\
Passivity-based robust controller for one joint (joint_6): u = Y(q, q', a, v)(theta_0 + delta_theta) - K r/ku
(thesis eq. 4.3-4.6 with the robust term of eq. 2.80; see irb_control/pbrc.py for how Y maps onto eq. 4.3).
A torque is computed on every /joint_states message and published on /effort_controller/commands, so it works
in the simulator's lockstep mode and at 1 kHz in real time.

Reference: trajectory_msgs/JointTrajectory on `reference_topic` (a new message replaces the old one, as in
ros2_control's trajectory controller). Point i applies from header.stamp + time_from_start_i (stamp 0 = the
latest state's time) until the next point; between points the reference is extended from the last point with
its velocity and acceleration (q_i + q_i' dt + q_i'' dt^2/2). excitation_node publishes one such point per state.
The reference is sampled at the state's stamp + lookahead (half a control period compensates the hold's lag).

Safety: no fresh state for state_timeout s (wall clock), or a reference that ended more than reference_timeout
s ago (or never came) -> zero torque and an ERROR diagnostic; |q'| above velocity_limit -> zero torque and
ERROR; NaN/inf or wrong-size states and references are rejected (throttled warning; a rejected state is
answered with zero torque); the output is clamped to +-effort_limit; an explicit zero command is sent at
shutdown (the ros2_control forward controller holds the last command forever).

With `robot` (a robot name of irb-robot list, or a URDF), it controls every joint of that arm with the n-joint law
(irb_control/pbrc.py: Y theta = M a + C v + g + A a + f(v)): gains arm.lambda1, arm.lambda2, arm.K per joint,
rho/epsilon/friction_compensation as above, the controller's model = model_file (a URDF with identified dynamics,
as irb-identify --out and ident_node model_out write it; changeable at run time, so ident_node's apply_to push
takes effect) or the robot's description, carrying the load data payload.* (ABB's: mass, centre of mass and
inertia at the flange; changeable at run time, e.g. at a pick). Commands are the joints in the model's order;
per-joint effort and velocity limits are the description's (arm.effort_scale scales the efforts). The reference
must name every joint of the arm."""

WATCHDOG_PERIOD = 0.02  # s: the state watchdog's tick

GAIN_SPECS = [
    ParamSpec('lambda1', 2.0, 'lambda1 of eq. 4.4 / 4.6', '1/s', 1e-3, 1e3, read_only=False),
    ParamSpec('lambda2', 1.0, 'lambda2 of eq. 4.5', '1/s', 1e-3, 1e3, read_only=False),
    ParamSpec('K', 2.0, 'K of eq. 4.3 (acceleration gain; torque gain K/ku)', '1/s', 1e-3, 1e4, read_only=False),
    ParamSpec('rho', 0.0, 'bound on |theta - theta_0| in physical units (eq. 2.79); 0 = no robust term', '',
              0.0, 1e4, read_only=False),
    ParamSpec('epsilon', 0.01, 'boundary layer of eq. 2.80', 'N m rad/s', 1e-9, 1e3, read_only=False),
    ParamSpec('friction_compensation', True, "k1, k2 in theta_0; false = the thesis's 'eNFC' case",
              read_only=False),
]
ARM_SPECS = [
    ParamSpec('robot', '', "'' = joint 6 with the eq. 3.11 model; a robot name or .urdf path = the whole arm"),
    ParamSpec('arm.lambda1', [10.0] * 6, 'robot: lambda1 per joint (eq. 2.66)', '1/s', 1e-3, 1e3, length=6,
              read_only=False),
    ParamSpec('arm.lambda2', [10.0] * 6, 'robot: lambda2 per joint (eq. 2.67)', '1/s', 1e-3, 1e3, length=6,
              read_only=False),
    ParamSpec('arm.K', [20.0] * 6, 'robot: K per joint (acceleration gain; torque gain K M_ii(0))', '1/s', 1e-3,
              1e4, length=6, read_only=False),
    ParamSpec('arm.adaptation', 0.0, 'robot: gamma of the Slotine-Li update of theta_hat (irb_control/pbrc.py; '
              'projected onto physically consistent parameters); 0 = theta_hat stays the model', '1/(N m rad)', 0.0,
              1e3, read_only=False),
    ParamSpec('arm.effort_scale', 1.0, 'robot: output clamp as a share of the description\'s effort limits', '',
              1e-3, 1.0, read_only=False),
    ParamSpec('payload.mass', 0.0, 'robot: load data at the flange: mass (at most 1.5 x the description\'s rated '
              'payload: irb_model.validation)', 'kg', 0.0, 1e3, read_only=False),
    ParamSpec('payload.com', [0.0, 0.0, 0.0], 'robot: load data: centre of mass in the flange frame (within the '
              'arm\'s length beyond joint 2 of the flange)', 'm', -5.0, 5.0, length=3, read_only=False),
    ParamSpec('payload.inertia', [0.0] * 6, 'robot: load data: ixx iyy izz ixy ixz iyz about the centre of mass '
              '(realisable, principal moments <= mass x that length^2)', 'kg m^2', -1e3, 1e3, length=6,
              read_only=False),
]
SPECS = [
    *ARM_SPECS,
    ParamSpec('joint', 'joint_6', 'controlled joint', choices=JOINT_NAMES),
    ParamSpec('reference_topic', '/reference_node/reference', 'JointTrajectory reference topic (reference_node '
              "publishes here; excitation_node on /excitation/reference)"),
    ParamSpec('model_file', '', "theta_hat as irb-identify --out writes it; '' = thesis Table 3.2; sets the "
              "defaults of k1..ku. With robot: a URDF with the identified dynamics ('' = the description's)",
              read_only=False),
    *GAIN_SPECS,
    ParamSpec('effort_limit', 150.0, 'output clamp', 'N m', 1e-3, 1e4, read_only=False),
    ParamSpec('velocity_limit', 6.0, 'zero torque and ERROR above this joint speed', 'rad/s', 1e-3, 100.0,
              read_only=False),
    ParamSpec('lookahead', 0.5e-3, 'reference and position evaluated this far ahead (half the period)', 's',
              0.0, 0.1, read_only=False),
    ParamSpec('state_timeout', 0.1, 'zero torque when no state came for this long', 's', 1e-3, 10.0,
              read_only=False),
    ParamSpec('reference_timeout', 0.1, 'zero torque when the reference ended this long ago', 's', 1e-3, 10.0,
              read_only=False),
    ParamSpec('diagnostics_period', 1.0, 'period of /diagnostics', 's', 0.05, 60.0),
]


def model_specs(theta: Joint6Params) -> list[ParamSpec]:
    ranges = {'k1': (0.0, 1e3), 'k2': (0.0, 1e3), 'k3': (-1e3, 1e3), 'k4': (-1e3, 1e3), 'ku': (1e-6, 1e3)}
    return [ParamSpec(n, getattr(theta, n), f'theta_hat {n} (eq. 3.11); ident_node apply_to sets them',
                      low=ranges[n][0], high=ranges[n][1], read_only=False) for n in PARAMETER_NAMES]


class PbrcNode(StoppableNode):
    def __init__(self) -> None:
        super().__init__('pbrc_node')
        first = declare_parameters(self, [s for s in SPECS if s.name in ('model_file', 'robot')],
                                   on_change=self._on_parameter_change)
        self.robot = first['robot']
        theta = load_joint6_params(None if self.robot else (first['model_file'] or None))
        self.p = {**first, **declare_parameters(self, [s for s in SPECS if s.name not in ('model_file', 'robot')]
                                                + model_specs(theta), on_change=self._on_parameter_change)}
        self.arm: ArmModel | None = None
        self.description: RobotDescription | None = None
        self.model_arm: ArmModel | None = None  # the controller's model without load data (model_file's)
        if self.robot:
            from irb_model.robots import known_description, load_robot  # Pinocchio: the arm's path only
            try:
                self.arm = load_robot(self.robot)
            except (ValueError, OSError) as error:
                raise InputError(f'robot {self.robot}: {error}') from None
            self.description = known_description(self.arm)  # rated payload, mass of the links
            self.joints = tuple(self.arm.joint_names)
        else:
            self.joints = (self.p['joint'],)
        self.joint = self.joints[0] if not self.robot else ''
        self._build_controller(self.p)
        self.command = Float64MultiArray()
        self.publisher = self.create_publisher(Float64MultiArray, COMMAND_TOPIC, STREAM_QOS)
        self.create_subscription(JointState, '/joint_states', self._on_state, CONTROL_QOS)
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
        if self.robot:
            self.get_logger().info(f'PBRC on {self.robot} joints {", ".join(self.joints)}: lambda1 '
                                   f'{self.p["arm.lambda1"]}, K {self.p["arm.K"]}, rho={self.p["rho"]:g}; model '
                                   f'{self.p["model_file"] or "the description"}; reference on '
                                   f'{self.p["reference_topic"]}')
        else:
            self.get_logger().info(f'PBRC on {self.joint}: lambda1={self.p["lambda1"]:g} '
                                   f'lambda2={self.p["lambda2"]:g} K={self.p["K"]:g} rho={self.p["rho"]:g}; '
                                   f'reference on {self.p["reference_topic"]}')

    def _controller_arm(self, p: dict[str, Any], reload: bool) -> tuple[ArmModel, ArmModel]:
        """The controller's model without and with the load data: model_file (identified URDF; read again only
        when `reload`, else the one held) or the robot's description. Both are validated (irb_model.validation):
        a regular file of bounded size, physical, the mass of this robot's links, and load data it can carry;
        InputError (the change is refused) otherwise."""
        from irb_model.arm import LoadData
        from irb_model.robots import check_load, load_robot

        assert self.arm is not None
        ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in p['payload.inertia'])
        load = LoadData(float(p['payload.mass']), tuple(float(c) for c in p['payload.com']),
                        (ixx, iyy, izz, ixy, ixz, iyz))
        check_load(load, self.arm, self.description)  # before any file is read
        arm = self.model_arm if self.model_arm is not None and not reload else self.arm
        if p['model_file'] and (reload or self.model_arm is None):
            arm = load_robot(p['model_file'], description=self.description)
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
        if self.robot:
            gains = PbrcGains(p['arm.lambda1'], p['arm.lambda2'], p['arm.K'], p['rho'], p['epsilon'],
                              p['friction_compensation'], p['arm.adaptation'])
            model_arm, loaded = self._controller_arm(p, reload)
            model = ArmPbrcModel(loaded, p['friction_compensation'])
            effort_limits = self.arm.limits['effort'] * p['arm.effort_scale']
            previous = getattr(self, 'controller', None)
            if load_only and previous is not None:  # new load data: what the adaptation learnt is kept
                controller = previous.with_model(model)
            else:
                controller = PassivityBasedController(model, gains, effort_limits)
            self.controller, self.effort_limits, self.model_arm = controller, effort_limits, model_arm
            self.velocity_limits = self.arm.limits['velocity']
            return
        gains = PbrcGains(p['lambda1'], p['lambda2'], p['K'], p['rho'], p['epsilon'], p['friction_compensation'])
        theta = Joint6Params(*(float(p[n]) for n in PARAMETER_NAMES))
        self.controller = PassivityBasedController(theta, gains, p['effort_limit'])

    def _on_parameter_change(self, changes: dict[str, Any]) -> None:
        if not changes:  # a change of the other declaration's parameters
            return
        if 'model_file' in changes and not self.robot:
            raise InputError('model_file is read at start-up for joint 6 (set k1..ku at run time)')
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
            if abs(qd) > p['velocity_limit']:
                return self._fail(f'|q dot| = {abs(qd):.4g} rad/s above velocity_limit {p["velocity_limit"]:g}')
        elif float((np.abs(qd) - self.velocity_limits).max()) > 0.0:
            worst = int(np.argmax(np.abs(qd) - self.velocity_limits))
            return self._fail(f'|q dot| of {self.joints[worst]} = {abs(qd[worst]):.4g} rad/s above its velocity '
                              f'limit {self.velocity_limits[worst]:g} (the description\'s)')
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
            values.update({n: str(self.p[n]) for n in ('arm.lambda1', 'arm.K', 'rho', 'model_file',
                                                       'payload.mass', 'arm.adaptation')})
            theta0, theta_hat = self.controller.theta0, np.asarray(self.controller.theta_hat)
            change = np.linalg.norm(theta_hat - theta0) / np.linalg.norm(theta0)
            values['adapted_change'] = f'{change:.3e}'  # |theta_hat - theta_0| / |theta_0|
        else:
            values.update({n: self.p[n] for n in ('lambda1', 'lambda2', 'K', 'rho', *PARAMETER_NAMES)})
        level = ERROR if self.fault else (WARN if self.rejected else OK)
        name = self.robot or 'irb140_joint6'
        publish_status(self, self.diag_pub, f'pbrc_node: {self.robot or self.joint}', name, level,
                       self.fault or 'tracking', values)

    def close(self) -> None:
        send_final_zero(self.publisher, len(self.joints))


def main(argv: list[str] | None = None) -> int:
    specs = [*SPECS, *model_specs(load_joint6_params())]
    return run_node(PbrcNode, 'irb_control', 'pbrc_node', SUMMARY, specs, argv)


if __name__ == '__main__':
    sys.exit(main())
