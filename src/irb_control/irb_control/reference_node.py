"""reference_node: smooth joint references for pbrc_node, slowed down to what the joint and the grasp allow."""

from __future__ import annotations

import math
import sys
from typing import TYPE_CHECKING

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from irb_common import topics
from irb_common.diagnostics import OK, WARN, diagnostics_publisher, publish_status
from irb_common.parameters import ParamSpec, declare_parameters
from irb_common.qos import CONTROL_QOS, REFERENCE_QOS
from irb_common.runner import StoppableNode, run_node
from irb_common.trajectory import trajectory_message
from irb_model import JOINT_NAMES, PAYLOADS, GraspOptions, load_joint6_params, payload_by_name
from irb_model.errors import InputError
from irb_model.limits import MotionLimitSet, TimeScaling, time_scaling
from irb_model.trajectories import HoldReference, PointToPoint, Reference, SineReference, TimeScaled

if TYPE_CHECKING:  # Pinocchio is imported by the arm's path only
    from irb_model.arm import ArmModel

REFERENCE_TOPIC = topics.REFERENCE

SUMMARY = f"""\
Publishes one reference trajectory (trajectory_msgs/JointTrajectory: positions, velocities and
accelerations of `joint`, a point every point_period s over `duration` s) on
{REFERENCE_TOPIC}, latched (transient local), timed from the stamp of the first
/joint_states message after start-up or ~/start (std_srvs/Trigger). pbrc_node follows it (its default
reference_topic).

Long references go out in windows of at most `horizon` s (so a 1 h reference never blocks this node or
pbrc_node for seconds): window k holds the grid points from k horizon/2 - horizon/4 to k horizon/2 + horizon
(relative to the start; each window is stamped at its first point, the points' times relative to it, so they
stay on the grid start + j point_period) and is published when a state reaches k horizon/2. A new trajectory
replaces the old one in pbrc_node, whose sampling is then identical to that of one long message.

Trajectories: 'sine' offset + amplitude sin(omega t) (thesis eq. 4.1, Table 4.2: amplitude pi/2, omega 0.1, 0.5,
1.5, 2.3 rad/s); 'point_to_point' minimum-jerk moves through `waypoints` (move_time s each, dwell s at each
waypoint, cyclic); 'hold' stays at offset.

Limiter (limits.enabled): the trajectory is slowed down uniformly in time (q(t/c), c >= 1: the path is kept,
a sine's omega becomes omega/c) until its velocity, acceleration, the torque eq. 3.11 needs (model_file plus
`payload`) and the axial load on the grasp holding `payload` (grasp.static_force, irb_model.grasp) stay within
limits.utilisation of their limits. A path no slowing down makes feasible (the payload's weight alone above
the grasp's allowance) is refused at start-up with the reason (exit code 2). The scaling, the binding limit
and the effective omega are logged and reported in /diagnostics.

With `robot` (a robot name or URDF, as pbrc_node's), the reference is for every joint of that arm:
'point_to_point' minimum-jerk moves through arm.waypoints (n values per waypoint, joint_1..joint_n, all joints
arriving together), 'lines': straight Cartesian moves of the tool (arm.lines, orientation held, minimum jerk along
each line, inverse kinematics by damped least squares: irb_model.cartesian) from the first waypoint, or 'hold' at
the first waypoint, slowed by the limiter for n joints: each joint's speed limit
(the description's), arm.acceleration, and the torque the arm's inverse dynamics needs with the load data
payload.mass / payload.com against limits.utilisation x the description's effort limits, and with
arm.grasp_force the force on the payload (|m (a_c - g)|, its weight and inertia) against limits.utilisation x
that grip; the binding joint is named."""

SPECS = [
    ParamSpec('robot', '', "'' = one joint (`joint`); a robot name or .urdf path = every joint of that arm"),
    ParamSpec('arm.waypoints', [0.0] * 6, "robot: waypoints of 'point_to_point', n values each (joint_1..joint_n)",
              'rad', -4 * math.pi, 4 * math.pi),
    ParamSpec('arm.lines', [0.0, 0.0, 0.1, 0.0, 0.0, -0.1], "robot: 'lines': straight tool moves from the first "
              'waypoint, 3 values each (the displacement of tool0 in base_link, orientation held), move_time s '
              'each, dwell s after each', 'm', -5.0, 5.0),
    ParamSpec('arm.acceleration', [10.0] * 6, 'robot: acceleration limit per joint', 'rad/s^2', 1e-3, 1e4,
              length=6),
    ParamSpec('payload.mass', 0.0, 'robot: load data at the flange for the torque limit: mass (at most 1.5 x the '
              'description\'s rated payload: irb_model.validation)', 'kg', 0.0, 1e3),
    ParamSpec('arm.grasp_force', 0.0, 'robot: the force the gripper holds the payload with (friction grip); the '
              'limiter keeps |m (a_c - g)| within limits.utilisation of it (irb_model.grasp); 0 = no grasp limit',
              'N', 0.0, 1e6),
    ParamSpec('payload.com', [0.0, 0.0, 0.0], 'robot: load data: centre of mass in the flange frame (within the '
              'arm\'s length beyond joint 2 of the flange)', 'm', -5.0, 5.0, length=3),
    ParamSpec('joint', 'joint_6', 'joint the reference is for', choices=JOINT_NAMES),
    ParamSpec('trajectory', 'sine', "reference type ('lines' with robot only)",
              choices=('sine', 'point_to_point', 'hold', 'lines')),
    ParamSpec('amplitude', math.pi / 2, "a of 'sine'", 'rad', 0.0, 2 * math.pi),
    ParamSpec('omega', 0.1, "omega of 'sine' (thesis Table 4.2: 0.1, 0.5, 1.5, 2.3)", 'rad/s', 1e-4, 100.0),
    ParamSpec('offset', 0.0, "centre of 'sine', position of 'hold'", 'rad', -2 * math.pi, 2 * math.pi),
    ParamSpec('waypoints', [0.0, 1.0], "positions of 'point_to_point' (at least two)", 'rad',
              -2 * math.pi, 2 * math.pi),
    ParamSpec('move_time', 2.0, "duration of each 'point_to_point' move before limiting", 's', 1e-2, 1e4),
    ParamSpec('dwell', 0.5, "rest at each waypoint of 'point_to_point'", 's', 0.0, 1e4),
    ParamSpec('duration', 60.0, 'length of the published trajectory', 's', 1e-2, 1e5),
    ParamSpec('point_period', 0.01, 'spacing of the trajectory points', 's', 1e-4, 1.0),
    ParamSpec('horizon', 60.0, 'longest stretch one message covers; longer references go out in windows', 's',
              1.0, 1e5),
    ParamSpec('autostart', True, 'start at the first state; false = wait for ~/start'),
    ParamSpec('limits.enabled', True, 'slow the trajectory down to the limits below'),
    ParamSpec('limits.velocity', 5.0, 'joint speed limit', 'rad/s', 1e-3, 100.0),
    ParamSpec('limits.acceleration', 20.0, 'joint acceleration limit', 'rad/s^2', 1e-3, 1e4),
    ParamSpec('limits.effort', 150.0, 'joint torque limit (eq. 3.11 with model_file and payload)', 'N m',
              1e-3, 1e4),
    ParamSpec('limits.utilisation', 0.97, 'fraction of the effort and grasp capacities the plan may use', '',
              0.01, 1.0),
    ParamSpec('payload', 'empty', 'what the gripper holds (thesis Table 4.1)', choices=tuple(PAYLOADS)),
    ParamSpec('grasp.static_force', 10.6, 'axial force the grasp holds without slipping', 'N', 1e-3, 1e4),
    ParamSpec('model_file', '', "joint-6 parameters for the effort limit; '' = thesis Table 3.2"),
]


def arm_waypoints(p: dict, arm: ArmModel) -> tuple[tuple[float, ...], ...]:
    """arm.waypoints as n-joint tuples (InputError when its length is not a multiple of n)."""
    values = list(p['arm.waypoints'])
    if not values or len(values) % arm.n:
        raise InputError(f'arm.waypoints needs {arm.n} values per waypoint ({", ".join(arm.joint_names)}), got '
                         f'{len(values)}')
    return tuple(tuple(values[i:i + arm.n]) for i in range(0, len(values), arm.n))


def tool_lines(p: dict, arm: ArmModel, start: tuple[float, ...]) -> Reference:
    """'lines': straight tool moves from the joint pose `start` (irb_model.cartesian: IK on a 2 ms grid, one C2
    spline), each move_time s and followed by dwell s; the last pose is held after them."""
    from irb_model.cartesian import Dwell, LinearMove, plan_motion

    values = list(p['arm.lines'])
    if not values or len(values) % 3:
        raise InputError(f'arm.lines needs 3 values (x, y, z in m) per line, got {len(values)}')
    segments = []
    for i in range(0, len(values), 3):
        segments.append(LinearMove(tuple(values[i:i + 3]), p['move_time'], f'line {i // 3 + 1}'))
        if p['dwell'] > 0:
            segments.append(Dwell(p['dwell']))
    return plan_motion(arm, start, segments).reference


def make_reference(p: dict, arm: ArmModel | None = None) -> Reference:
    """The unlimited reference the parameters describe (for every joint of `arm` when given)."""
    if arm is not None:
        waypoints = arm_waypoints(p, arm)
        if p['trajectory'] == 'sine':
            raise InputError("trajectory 'sine' is for one joint; with robot use point_to_point, lines or hold")
        if p['trajectory'] == 'lines':
            return tool_lines(p, arm, waypoints[0])
        if p['trajectory'] == 'point_to_point' and len(waypoints) >= 2:
            return PointToPoint(waypoints, p['move_time'], p['dwell'])
        return PointToPoint((waypoints[0], waypoints[0]), p['move_time'])  # hold: a move that does not move
    if p['trajectory'] == 'sine':
        return SineReference(p['amplitude'], p['omega'], p['offset'])
    if p['trajectory'] == 'point_to_point':
        return PointToPoint(tuple(p['waypoints']), p['move_time'], p['dwell'])
    return HoldReference(p['offset'])


def limit_reference(reference: Reference, p: dict, arm: ArmModel | None = None) -> tuple[Reference, TimeScaling]:
    """The reference slowed to the limits in `p` (the node's parameters), and the scaling used."""
    if not p['limits.enabled']:
        return reference, TimeScaling(1.0, '')
    if arm is not None:
        from irb_model.arm import LoadData

        load = LoadData(p['payload.mass'], tuple(p['payload.com'])) if p['payload.mass'] > 0 else None
        grasp = GraspOptions(p['arm.grasp_force'], 0.0, 0.0) if p['arm.grasp_force'] > 0 and load else None
        limits = MotionLimitSet(arm.limits['velocity'], np.asarray(p['arm.acceleration'][:arm.n]),
                                arm.limits['effort'], arm, load, grasp, p['limits.utilisation'])
        times = np.arange(0.0, p['duration'] + 0.5 * p['point_period'], max(p['point_period'], 0.01))
        scaling = time_scaling(reference.sample, times, limits)
        return (TimeScaled(reference, scaling.factor) if scaling.factor > 1.0 else reference), scaling
    limits = MotionLimitSet(p['limits.velocity'], p['limits.acceleration'], p['limits.effort'],
                            load_joint6_params(p['model_file'] or None), payload_by_name(p['payload']),
                            GraspOptions(p['grasp.static_force'], 0.0, 0.0), p['limits.utilisation'])
    times = np.arange(0.0, p['duration'] + 0.5 * p['point_period'], p['point_period'])
    scaling = time_scaling(reference.sample, times, limits)
    return (TimeScaled(reference, scaling.factor) if scaling.factor > 1.0 else reference), scaling


class ReferenceNode(StoppableNode):
    def __init__(self) -> None:
        super().__init__('reference_node')
        p = declare_parameters(self, SPECS)
        arm = None
        if p['robot']:
            from irb_model.arm import LoadData
            from irb_model.robots import check_load, load_robot  # Pinocchio: the arm's path only
            try:
                arm = load_robot(p['robot'])
            except (ValueError, OSError) as error:
                raise InputError(f'robot {p["robot"]}: {error}') from None
            check_load(LoadData(p['payload.mass'], tuple(p['payload.com'])), arm)  # InputError: exit 2
        self.joints = tuple(arm.joint_names) if arm is not None else (p['joint'],)
        self.joint = ', '.join(self.joints)
        self.duration, self.point_period = p['duration'], p['point_period']
        self.horizon = p['horizon']
        self.start_stamp = None  # header stamp (builtin_interfaces/Time) of the first state, when started
        self.next_window = 0  # index k of the window published next
        self.reference, self.scaling = limit_reference(make_reference(p, arm), p, arm)
        self.describe = p['trajectory'] + (f' a={p["amplitude"]:g} rad omega={p["omega"]:g} rad/s'
                                           if p['trajectory'] == 'sine' else '')
        self.effective_omega = self.scaling.omega(p['omega']) if p['trajectory'] == 'sine' else math.nan
        self.start_requested = p['autostart']
        self.started = False
        self.publisher = self.create_publisher(JointTrajectory, REFERENCE_TOPIC, REFERENCE_QOS)
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_state, CONTROL_QOS)
        self.create_service(Trigger, '~/start', self._on_start)
        self.diag_pub = diagnostics_publisher(self)
        self.create_timer(1.0, self._publish_diagnostics)
        slowed = (f'slowed down by {self.scaling.factor:.4f} to stay within the {self.scaling.binding}'
                  + (f' (omega {self.effective_omega:.4f} rad/s)' if math.isfinite(self.effective_omega) else '')
                  if self.scaling.factor > 1.0 else 'within all limits')
        self.get_logger().info(f'{self.describe} on {self.joint}: {slowed}; time_scale={self.scaling.factor:.6f}')

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.start_requested, self.started = True, False
        response.success, response.message = True, 'the reference starts at the next state'
        return response

    def _on_state(self, msg: JointState) -> None:
        if self.start_requested and not self.started:
            self.started, self.start_stamp, self.next_window = True, msg.header.stamp, 0
        if not self.started or self.next_window < 0:
            return
        elapsed = (msg.header.stamp.sec - self.start_stamp.sec) + 1e-9 * (msg.header.stamp.nanosec
                                                                          - self.start_stamp.nanosec)
        if elapsed + 1e-9 >= self.next_window * self.horizon / 2:
            self._publish_window(self.next_window)

    def _publish_window(self, k: int) -> None:
        """Window k of the reference (all of it when duration <= horizon), on the grid j point_period."""
        steps = round(self.duration / self.point_period)
        first = max(0, math.floor((k * self.horizon / 2 - self.horizon / 4) / self.point_period))
        last = min(steps, math.ceil((k * self.horizon / 2 + self.horizon) / self.point_period))
        times = np.arange(first, last + 1) * self.point_period
        # Stamped at its first point (stamp 0 means "now" to pbrc_node), times relative to it: the absolute
        # point times stay on the grid start + j point_period.
        offset_ns = round(first * self.point_period * 1e9)
        start_ns = self.start_stamp.sec * 1_000_000_000 + self.start_stamp.nanosec + offset_ns
        stamp = TimeMsg(sec=start_ns // 1_000_000_000, nanosec=start_ns % 1_000_000_000) if offset_ns else (
            self.start_stamp)
        self.publisher.publish(trajectory_message(self.joints, stamp, (np.arange(first, last + 1) - first)
                                                  * self.point_period, *self.reference.sample(times)))
        self.next_window = -1 if last >= steps else k + 1
        start = self.start_stamp.sec + 1e-9 * self.start_stamp.nanosec
        self.get_logger().info(f'published {len(times)} points over {times[0]:g}..{times[-1]:g} s of '
                               f'{self.duration:g} s from t = {start:.3f} s')

    def _publish_diagnostics(self) -> None:
        values = {'trajectory': self.describe, 'time_scale': f'{self.scaling.factor:.6f}',
                  'binding_limit': self.scaling.binding or 'none', 'published': str(self.started).lower()}
        if math.isfinite(self.effective_omega):
            values['effective_omega'] = f'{self.effective_omega:.6f}'
        level = WARN if self.scaling.factor > 1.0 else OK
        publish_status(self, self.diag_pub, f'reference_node: {self.joint}', 'reference', level,
                       f'slowed by the {self.scaling.binding}' if level == WARN else 'within limits', values)


def main(argv: list[str] | None = None) -> int:
    return run_node(ReferenceNode, 'irb_control', 'reference_node', SUMMARY, SPECS, argv)


if __name__ == '__main__':
    sys.exit(main())
