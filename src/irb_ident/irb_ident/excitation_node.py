"""excitation_node: streams an excitation reference and, optionally, closes the baseline PD loop over DDS."""

from __future__ import annotations

import math
import sys

import numpy as np
from builtin_interfaces.msg import Duration as DurationMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from irb_common import topics
from irb_common.effort import COMMAND_TOPIC, send_final_zero
from irb_common.parameters import ParamSpec, declare_parameters
from irb_common.qos import CONTROL_QOS, REFERENCE_QOS, STREAM_QOS
from irb_common.runner import StoppableNode, run_node
from irb_common.trajectory import trajectory_message
from irb_ident.excitation import EXCITATIONS, make_excitation
from irb_model import JOINT_NAMES, Joint6Plant, load_joint6_params
from irb_model.control import PdController
from irb_model.errors import InputError

SUMMARY = """\
Answers every /joint_states message while running: publishes the excitation reference at the state's stamp
(t counted from ~/start) on /excitation/reference (trajectory_msgs/JointTrajectory, one point with positions,
velocities, accelerations for `joint`) and, with close_loop, the baseline PD (+ gravity) torque on
/effort_controller/commands, so the simulator's lockstep mode works with it as the only controller. Before
~/start (or after ~/stop or `duration`) it holds reference.offset; with close_loop it keeps answering.
Excitations: 'sine' a sin(omega t) (thesis Table 3.8); 'multisine' and 'fourier' are persistently exciting and
held to the sine's envelope (|q| <= a, |q dot| <= a omega, |q ddot| <= a omega^2). On shutdown it sends zero.

With `trajectory` (a file of irb-excite --robot NAME --design) it excites the whole arm instead: the reference
of every joint of the file (validated against `robot`, default the file's) and, with close_loop, the arm's PD +
gravity (arm.bandwidth, arm.damping; feedforward adds the model's inverse dynamics beyond gravity) for all of
them, in the file's joint order; it holds the file's start pose before and after, and runs `duration` s, or
`periods` (0: the file's) periods when duration is 0. Start sim_node at that pose (initial_positions = the
file's `start`)."""

SPECS = [
    ParamSpec('joint', 'joint_6', 'excited joint', choices=JOINT_NAMES),
    ParamSpec('excitation', 'sine', 'reference type', choices=EXCITATIONS),
    ParamSpec('amplitude', math.pi / 2, 'a', 'rad', 1e-4, 2 * math.pi),
    ParamSpec('omega', math.pi, 'omega of the sine (sets the envelope of the others)', 'rad/s', 1e-3, 100.0),
    ParamSpec('base_omega', 2 * math.pi / 5, 'fundamental of multisine / fourier', 'rad/s', 1e-3, 100.0),
    ParamSpec('harmonics', 5, 'harmonics of multisine / fourier', '', 1, 50),
    ParamSpec('offset', 0.0, 'centre of the motion (held when not running)', 'rad', -2 * math.pi, 2 * math.pi),
    ParamSpec('duration', 0.0, 'stop the excitation after this long, 0 = until ~/stop', 's', 0.0, 1e6),
    ParamSpec('autostart', False, 'start with the first state instead of waiting for ~/start'),
    ParamSpec('publish_mode', 'per_state', "'per_state': one reference point per state; 'trajectory': the whole "
              'run as one JointTrajectory at the start (needs duration > 0; a controller in another process then '
              'never waits for the reference)', choices=('per_state', 'trajectory')),
    ParamSpec('point_period', 0.01, "spacing of the points in 'trajectory' mode", 's', 1e-4, 1.0),
    ParamSpec('close_loop', True, 'publish the PD torque on /effort_controller/commands'),
    ParamSpec('kp', 400.0, 'PD proportional gain', 'N m/rad', 0.0, 1e5),
    ParamSpec('kd', 40.0, 'PD derivative gain', 'N m s/rad', 0.0, 1e4),
    ParamSpec('gravity_compensation', True, 'add the gravity torque of model_file to the PD'),
    ParamSpec('model_file', '', "joint-6 parameters for gravity compensation; '' = thesis Table 3.2"),
    ParamSpec('effort_limit', 150.0, 'output clamp', 'N m', 1e-3, 1e4),
    ParamSpec('trajectory', '', "whole arm: an excitation trajectory file (irb-excite --design); '' = one joint"),
    ParamSpec('robot', '', "whole arm: robot name or URDF path; '' = the trajectory file's"),
    ParamSpec('periods', 0, "whole arm: periods to run when duration is 0 (0 = the file's)", '', 0, 100000),
    ParamSpec('arm.bandwidth', 5.0, 'whole arm: closed-loop bandwidth of each joint', 'Hz', 0.01, 100.0),
    ParamSpec('arm.damping', 1.0, 'whole arm: damping ratio of each joint loop', '', 0.01, 10.0),
    ParamSpec('feedforward', False, "whole arm: add the model's inverse dynamics beyond gravity at the reference"),
]


class ArmExcitation:
    """The whole-arm mode: a trajectory file's reference for its joints and the arm's PD + gravity (ROS-free)."""

    def __init__(self, path: str, robot: str, bandwidth: float, damping: float, feedforward: bool) -> None:
        from irb_ident.arm.trajectory_file import load_trajectory
        from irb_model.robots import load_robot
        self.arm = load_robot(robot or load_trajectory(path).robot)
        self.trajectory = load_trajectory(path, self.arm)
        self.joints = self.trajectory.joints
        self.law = PdController.from_bandwidth(self.arm, bandwidth, damping)
        self.feedforward = feedforward
        rest = np.zeros(len(self.joints))
        self.hold = (self.trajectory.start, rest, rest)

    def reference(self, t: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, q_d', q_d'') at t [s] of the run; the start pose when t is None."""
        return self.hold if t is None else tuple(x[0] for x in self.trajectory.sample(t))

    def torque(self, q: np.ndarray, qd: np.ndarray, reference: tuple[np.ndarray, np.ndarray, np.ndarray]) -> list:
        u = self.law.torque(q, qd, reference[0], reference[1])
        if self.feedforward:
            extra = self.arm.inverse_dynamics(*reference) - self.arm.gravity(reference[0])
            u = np.clip(u + extra, -self.law.effort_limit, self.law.effort_limit)
        return u.tolist()


class ExcitationNode(StoppableNode):
    def __init__(self) -> None:
        super().__init__('excitation_node')
        p = declare_parameters(self, SPECS)
        self.arm = ArmExcitation(p['trajectory'], p['robot'], p['arm.bandwidth'], p['arm.damping'],
                                 p['feedforward']) if p['trajectory'] else None
        if self.arm is not None:
            self._init_arm(p)
            return
        self.joint = p['joint']
        self.excitation = make_excitation(p['excitation'], p['amplitude'], p['omega'], p['base_omega'],
                                          p['harmonics'], offset=p['offset'])
        self.offset, self.duration = p['offset'], p['duration']
        self.whole_trajectory = p['publish_mode'] == 'trajectory'
        self.point_period = p['point_period']
        if self.whole_trajectory and self.duration <= 0:
            raise InputError("publish_mode 'trajectory' needs duration > 0")
        gravity = Joint6Plant(load_joint6_params(p['model_file'] or None)) if p['gravity_compensation'] else None
        self.law = PdController(p['kp'], p['kd'], p['effort_limit'], gravity) if p['close_loop'] else None
        self.start_requested = p['autostart']
        self.start_stamp: int | None = None  # ns of the state at which the excitation began
        self.reference_pub = self.create_publisher(JointTrajectory, topics.EXCITATION_REFERENCE, REFERENCE_QOS)
        # A command publisher only when this node is the controller: the simulator refuses two.
        self.command_pub = self.create_publisher(Float64MultiArray, COMMAND_TOPIC, STREAM_QOS) if self.law else None
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_state, CONTROL_QOS)
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.trajectory = JointTrajectory(joint_names=[self.joint])
        self.point = JointTrajectoryPoint(time_from_start=DurationMsg())
        self.command = Float64MultiArray()
        peaks = self.excitation.peaks()
        self.get_logger().info(f'{p["excitation"]} excitation on {self.joint}: peaks |q| {peaks[0]:.3f} rad, '
                               f'|q dot| {peaks[1]:.3f} rad/s, |q ddot| {peaks[2]:.3f} rad/s^2; '
                               f'{"closing the PD loop" if self.law else "reference only"}')

    def _init_arm(self, p: dict) -> None:
        arm = self.arm
        period = arm.trajectory.period
        self.duration = p['duration'] or (p['periods'] or arm.trajectory.periods) * period
        if p['publish_mode'] != 'per_state':
            raise InputError("publish_mode 'trajectory' is for one joint; the whole arm publishes per state")
        self.whole_trajectory = False
        self.law = arm.law if p['close_loop'] else None
        self.start_requested = p['autostart']
        self.start_stamp = None
        self.offset = 'the start pose'
        self.reference_pub = self.create_publisher(JointTrajectory, topics.EXCITATION_REFERENCE, REFERENCE_QOS)
        self.command_pub = self.create_publisher(Float64MultiArray, COMMAND_TOPIC, STREAM_QOS) if self.law else None
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_arm_state, CONTROL_QOS)
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.trajectory = JointTrajectory(joint_names=list(arm.joints))
        self.point = JointTrajectoryPoint(time_from_start=DurationMsg())
        self.command = Float64MultiArray()
        self.get_logger().info(f'{p["trajectory"]} on {arm.arm.name}: {self.duration:g} s ({self.duration / period:g} '
                               f'periods of {period:g} s), start pose {np.round(arm.trajectory.start, 4).tolist()}; '
                               f'{"closing the PD + gravity loop" if self.law else "reference only"}')

    def _on_arm_state(self, msg: JointState) -> None:
        arm = self.arm
        try:
            index = [msg.name.index(joint) for joint in arm.joints]
            q = np.array([msg.position[i] for i in index])
            qd = np.array([msg.velocity[i] for i in index])
        except (ValueError, IndexError):
            self.get_logger().warn(f'/joint_states lacks one of {", ".join(arm.joints)}', throttle_duration_sec=5.0)
            return
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            self.get_logger().warn('non-finite state; no command', throttle_duration_sec=1.0)
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self.start_requested and self.start_stamp is None:
            self.start_stamp = stamp
        t = None
        if self.start_stamp is not None:
            t = (stamp - self.start_stamp) * 1e-9
            if t > self.duration:
                self.start_requested, self.start_stamp, t = False, None, None
                self.get_logger().info(f'excitation finished after {self.duration:g} s')
        reference = arm.reference(t)
        self.point.positions, self.point.velocities, self.point.accelerations = (x.tolist() for x in reference)
        self.trajectory.header.stamp = msg.header.stamp
        self.trajectory.points = [self.point]
        self.reference_pub.publish(self.trajectory)
        if self.command_pub is not None:
            self.command.data = arm.torque(q, qd, reference)
            self.command_pub.publish(self.command)

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.start_requested, self.start_stamp = True, None
        response.success, response.message = True, 'excitation starts with the next state'
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.start_requested, self.start_stamp = False, None
        held = self.offset if isinstance(self.offset, str) else f'{self.offset:g} rad'
        response.success, response.message = True, f'excitation stopped; holding {held}'
        return response

    def _on_state(self, msg: JointState) -> None:
        if self.joint not in msg.name:
            return
        i = msg.name.index(self.joint)
        if i >= min(len(msg.position), len(msg.velocity)):
            return
        q, qd = msg.position[i], msg.velocity[i]
        if not (math.isfinite(q) and math.isfinite(qd)):
            self.get_logger().warn('non-finite state; no command', throttle_duration_sec=1.0)
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self.start_requested and self.start_stamp is None:
            self.start_stamp = stamp
            if self.whole_trajectory:
                self._publish_whole(msg)
        reference = (self.offset, 0.0, 0.0)
        if self.start_stamp is not None:
            t = (stamp - self.start_stamp) * 1e-9
            if self.duration > 0 and t > self.duration:
                self.start_requested, self.start_stamp = False, None
                self.get_logger().info(f'excitation finished after {self.duration:g} s')
            else:
                reference = self.excitation(t)
        if not self.whole_trajectory:
            self.point.positions, self.point.velocities, self.point.accelerations = ([x] for x in reference)
            self.trajectory.header.stamp = msg.header.stamp
            self.trajectory.points = [self.point]
            self.reference_pub.publish(self.trajectory)
        if self.command_pub is not None:
            self.command.data = [self.law.torque(q, qd, reference[0], reference[1])]
            self.command_pub.publish(self.command)

    def _publish_whole(self, state: JointState) -> None:
        """The run as one trajectory starting at this state's stamp, points every point_period s."""
        times = np.arange(0.0, self.duration + 0.5 * self.point_period, self.point_period)
        self.reference_pub.publish(trajectory_message(self.joint, state.header.stamp, times,
                                                      *self.excitation.sample(times)))
        self.get_logger().info(f'published the whole reference: {len(times)} points over {self.duration:g} s')

    def close(self) -> None:
        if self.command_pub is not None:
            send_final_zero(self.command_pub, len(self.arm.joints) if self.arm is not None else 1)


def main(argv: list[str] | None = None) -> int:
    return run_node(ExcitationNode, 'irb_ident', 'excitation_node', SUMMARY, SPECS, argv)


if __name__ == '__main__':
    sys.exit(main())
