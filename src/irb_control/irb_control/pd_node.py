"""pd_node: baseline PD (+ gravity) joint controller, answering every /joint_states message with a command.

u = kp (q_d - q) + kd (q_d' - q') [+ (k3 g sin q + k4 g cos q) / ku when gravity_compensation is on],
clamped to +-effort_limit, published as std_msgs/Float64MultiArray on /effort_controller/commands.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from irb_common import topics
from irb_common.effort import COMMAND_TOPIC, send_final_zero
from irb_common.parameters import ParamSpec, declare_parameters
from irb_common.qos import CONTROL_QOS, STREAM_QOS
from irb_common.runner import StoppableNode, run_node
from irb_model import JOINT_NAMES, PARAMETER_NAMES, Joint6Params, Joint6Plant, load_joint6_params
from irb_model.control import PdController
from irb_model.errors import InputError
from irb_model.robots import load_robot
from irb_model.trajectories import HoldReference, SineReference

SUMMARY = """\
Baseline PD controller for one joint (joint_6 by default), with optional gravity compensation from the joint-6
model (thesis eq. 3.11). The reference is built in: 'hold' keeps reference.position; 'sine' tracks
reference.offset + reference.amplitude sin(reference.omega t) (thesis eq. 3.20), t being the stamp of the
JointState it answers (simulated time with sim_node). A command is computed on every JointState message, so the
node works in the simulator's lockstep mode. States with a NaN/inf or without the joint are skipped (throttled
warning); the output is clamped to +-effort_limit; a zero command is sent at shutdown.

With `robot` (a robot name or URDF, as sim_node's), it controls all six joints of that arm instead: per joint
u = kp_i (arm.positions_i - q_i) - kd_i q'_i + g_i(q), kp_i = M_ii(0) w^2, kd_i = 2 arm.damping w M_ii(0),
w = 2 pi arm.bandwidth (each joint a second-order loop of that bandwidth at the zero pose), gravity g(q) of the
arm's model, clamped to the description's effort limits; commands in joint_1..joint_6 order."""

def parameter_specs(theta: Joint6Params) -> list[ParamSpec]:
    """The node's parameters; k1..ku default to model_file (thesis Table 3.2 unless given)."""
    return [*SPECS, *(ParamSpec(name, getattr(theta, name), f'model parameter {name} (eq. 3.11) for gravity '
                                'compensation; ident_node apply_to sets them', low=low, high=high, read_only=False)
                      for name, low, high in (('k1', 0.0, 1e3), ('k2', 0.0, 1e3), ('k3', -1e3, 1e3),
                                              ('k4', -1e3, 1e3), ('ku', 1e-6, 1e3)))]


SPECS = [
    ParamSpec('robot', '', "'' = joint 6 with the eq. 3.11 model; a robot name or .urdf path = the whole arm"),
    ParamSpec('arm.bandwidth', 5.0, 'robot: closed-loop bandwidth of each joint', 'Hz', 0.01, 100.0),
    ParamSpec('arm.damping', 1.0, 'robot: damping ratio of each joint loop', '', 0.01, 10.0),
    ParamSpec('arm.positions', [0.0] * 6, 'robot: set-points of joint_1..joint_6', 'rad', -4 * math.pi, 4 * math.pi,
              length=6),
    ParamSpec('joint', 'joint_6', 'joint to control', choices=JOINT_NAMES),
    ParamSpec('kp', 100.0, 'proportional gain', 'N m/rad', 0.0, 1e5, read_only=False),
    ParamSpec('kd', 20.0, 'derivative gain', 'N m s/rad', 0.0, 1e4, read_only=False),
    ParamSpec('gravity_compensation', False, 'add (k3 g sin q + k4 g cos q)/ku from model_file'),
    ParamSpec('model_file', '', "joint-6 parameters for gravity compensation; '' = thesis Table 3.2"),
    ParamSpec('effort_limit', 150.0, 'output clamp', 'N m', 1e-3, 1e4, read_only=False),
    ParamSpec('reference.type', 'hold', 'built-in reference', choices=('hold', 'sine')),
    ParamSpec('reference.position', 0.0, "set-point of 'hold'", 'rad', -2 * math.pi, 2 * math.pi),
    ParamSpec('reference.amplitude', math.pi / 2, "amplitude a of 'sine'", 'rad', 0.0, 2 * math.pi),
    ParamSpec('reference.omega', math.pi, "angular frequency of 'sine'", 'rad/s', 0.0, 100.0),
    ParamSpec('reference.offset', 0.0, "offset of 'sine'", 'rad', -2 * math.pi, 2 * math.pi),
]


class PdNode(StoppableNode):
    def __init__(self) -> None:
        super().__init__('pd_node')
        model_file = declare_parameters(self, [s for s in SPECS if s.name == 'model_file'])['model_file']
        p = declare_parameters(self, [s for s in parameter_specs(load_joint6_params(model_file or None))
                                      if s.name != 'model_file'], on_change=self._on_parameter_change)
        self.joint: str = p['joint']
        self.arm_law: PdController | None = None
        if p['robot']:
            try:
                arm = load_robot(p['robot'])
            except (ValueError, OSError) as error:
                raise InputError(f'robot {p["robot"]}: {error}') from None
            self.arm_law = PdController.from_bandwidth(arm, p['arm.bandwidth'], p['arm.damping'],
                                                       p['gravity_compensation'])
            self.arm_target = np.asarray(p['arm.positions'], dtype=float)
            self.arm_joints = arm.joint_names
        self.theta = Joint6Params(p['k1'], p['k2'], p['k3'], p['k4'], p['ku'])
        gravity = Joint6Plant(self.theta) if p['gravity_compensation'] else None
        self.law = PdController(p['kp'], p['kd'], p['effort_limit'], gravity)
        if p['reference.type'] == 'sine':
            self.reference = SineReference(p['reference.amplitude'], p['reference.omega'], p['reference.offset'])
        else:
            self.reference = HoldReference(p['reference.position'])
        self.index: int | None = None
        self.command = Float64MultiArray()
        labels = ','.join(self.arm_joints) if self.arm_law else self.joint
        size = len(self.arm_joints) if self.arm_law else 1
        self.command.layout.dim = [MultiArrayDimension(label=labels, size=size, stride=size)]
        self.publisher = self.create_publisher(Float64MultiArray, COMMAND_TOPIC, STREAM_QOS)
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_state, CONTROL_QOS)
        if self.arm_law is not None:
            self.get_logger().info(f'PD on {p["robot"]} joints {", ".join(self.arm_joints)}: bandwidth '
                                   f'{p["arm.bandwidth"]:g} Hz, gravity={"on" if p["gravity_compensation"] else "off"}')
        else:
            self.get_logger().info(f'PD on {self.joint}: kp={self.law.kp:g} kd={self.law.kd:g} '
                                   f'gravity={"on" if gravity else "off"} reference={p["reference.type"]}')

    def _on_parameter_change(self, changes: dict[str, Any]) -> None:
        law = self.law
        self.theta = self.theta.replace(**{n: float(v) for n, v in changes.items() if n in PARAMETER_NAMES})
        gravity = Joint6Plant(self.theta) if law.gravity is not None else None
        self.law = PdController(changes.get('kp', law.kp), changes.get('kd', law.kd),
                                changes.get('effort_limit', law.effort_limit), gravity)

    def _on_arm_state(self, msg: JointState) -> None:
        """All joints of the arm, matched by name (sim_node publishes them in joint_1..joint_6 order)."""
        names = list(msg.name)
        if names[:len(self.arm_joints)] != list(self.arm_joints):
            try:
                order = [names.index(j) for j in self.arm_joints]
            except ValueError:
                self.get_logger().warn(f'JointState without {", ".join(self.arm_joints)}; no command',
                                       throttle_duration_sec=1.0)
                return
        else:
            order = list(range(len(self.arm_joints)))
        try:
            q = np.array([msg.position[i] for i in order])
            qd = np.array([msg.velocity[i] for i in order])
        except IndexError:
            self.get_logger().warn('JointState without position/velocity; no command', throttle_duration_sec=1.0)
            return
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            self.get_logger().warn('non-finite state; no command', throttle_duration_sec=1.0)
            return
        self.command.data = self.arm_law.torque(q, qd, self.arm_target, np.zeros(len(q))).tolist()
        self.publisher.publish(self.command)

    def _on_state(self, msg: JointState) -> None:
        if self.arm_law is not None:
            return self._on_arm_state(msg)
        if self.index is None or self.index >= len(msg.name) or msg.name[self.index] != self.joint:
            self.index = msg.name.index(self.joint) if self.joint in msg.name else None
            if self.index is None:
                self.get_logger().warn(f'JointState without {self.joint}; no command', throttle_duration_sec=1.0)
                return
        i = self.index
        if i >= len(msg.position) or i >= len(msg.velocity):
            self.get_logger().warn('JointState without position/velocity; no command', throttle_duration_sec=1.0)
            return
        q, qd = msg.position[i], msg.velocity[i]
        if not (math.isfinite(q) and math.isfinite(qd)):
            self.get_logger().warn(f'non-finite state q={q} qd={qd}; no command', throttle_duration_sec=1.0)
            return
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        q_d, qd_d, _ = self.reference(t)
        self.command.data = [self.law.torque(q, qd, q_d, qd_d)]
        self.publisher.publish(self.command)

    def close(self) -> None:
        """The effort forward controller holds the last command forever: leave it at zero."""
        send_final_zero(self.publisher, len(self.arm_joints) if self.arm_law else 1)


def main(argv: list[str] | None = None) -> int:
    return run_node(PdNode, 'irb_control', 'pd_node', SUMMARY, parameter_specs(load_joint6_params()), argv)


if __name__ == '__main__':
    sys.exit(main())
