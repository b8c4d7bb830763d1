"""egm_driver_node: an ABB robot controller over Externally Guided Motion (EGM, joint session) as ROS 2 topics."""

from __future__ import annotations

import contextlib
import os
import socket
import sys
import threading
import time
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from irb_common import topics
from irb_common.diagnostics import ERROR, OK, WARN, diagnostics_publisher, publish_status
from irb_common.effort import COMMAND_TOPIC
from irb_common.hardware import CommandMode, CommandRejectedError
from irb_common.parameters import ParamSpec, declare_parameters
from irb_common.qos import CONTROL_QOS, REFERENCE_QOS, STREAM_QOS
from irb_common.runner import StoppableNode, run_node
from irb_common.trajectory import ReceivedTrajectory, TrajectoryChecks
from irb_driver.egm import encode_sensor
from irb_driver.link import ControllerClock, EgmLink, check_address, enable_receive_timestamps, receive
from irb_driver.session import NOMINAL_CYCLE, EgmSession, SessionLimits
from irb_model.errors import InputError

# CDR bytes of one JointTrajectoryPoint of n joints with positions, velocities and accelerations (three sequences
# of n doubles with their lengths, an empty effort, the duration) less the padding: a lower bound used to refuse an
# oversized message before it is deserialized
_POINT_BYTES = 4 + 4 + 4 + 4 + 8

SUMMARY = """\
Talks EGM (ABB's UDP protocol, proto/egm.proto) with a robot controller running a joint EGM session
(src/irb_driver/config/rapid/: EGMSetupUC, EGMActJoint, EGMRunJoint), or with irb-fake-egm. It listens on UDP
bind_address:port and talks to one controller only, controller_address (and controller_port; 0: whichever port it
sends from, one source per session): every EgmRobot it sends is answered at once with one EgmSensor (joint position
and speed references) and published as /joint_states (positions in rad from the feedback; velocities estimated by a
filtered difference, first-order low-pass at velocity_cutoff Hz; effort empty: EGM reports no torque), stamped with
the controller's own time mapped onto the PC's clock (uniform 4 ms steps however the messages arrive, never going
back; `lag` says how late). Datagrams from any other source, incomplete ones and feedback outside the working range
by more than feedback_margin are never answered or published: counted in /diagnostics (out-of-range feedback is an
ERROR).

References: trajectory_msgs/JointTrajectory on `reference_topic` (a whole trajectory sampled in time, or streamed
points, read as pbrc_node reads them: sampled at every EGM cycle; refused whole when a point is outside the range or
speed limits, when the speed implied between two points exceeds a limit, when it starts more than
trajectory_horizon ahead or has more than max_trajectory_points points; a first point in the future is reached from
the current reference at constant speed), or sensor_msgs/JointState on /robot_joint_command (position, optional
velocity: the topic-based ros2_control convention; a rejected command leaves the previous reference, a trajectory
too, in force). Effort commands on /effort_controller/commands are refused with an ERROR: EGM executes positions
and speeds, never torques.

Safety (irb_driver/session.py, irb_driver/link.py; the reference checks, the stale hold and the final hold are
irb_common.hardware.CommandGuard, which sim_node runs its effort commands through too): nothing is sent until the
controller reports motors on, RAPID running and EGM running; the first answer of every session is the current
feedback at zero speed, and a controller restart (seqno reset, clock jump, a pause of new_session_gap, EGM
restarted, a new source) begins a new session with the reference forgotten; references outside the robot's working
range, above its speed limits or non-finite are rejected (the previous one kept); a reference older than
reference_timeout ramps the speed to zero and holds; the speed reference changes by at most speed_step per cycle
and never exceeds the limit, and the position reference is its integral (a step is travelled at the limit, the
controller's servo never asked for more); a controller silent for silence_cycles cycles is reported (ERROR); at
shutdown the robot is held at zero speed for a few cycles before the driver stops answering (the controller then
ends the session after its \\CommTimeout).

Diagnostics: session state (waiting, not ready, following, holding, silent), sessions begun and the reason the last
ended, cycle time p50/p99 and the answer time (kernel receive time -> EgmSensor sent, so time queued in the socket
counts), lost messages (seqno gaps), late ones (reordered, ignored), seqno resets, rejected references, foreign,
unusable and out-of-range datagrams with the last of each."""

SPECS = [
    ParamSpec('port', 6511, 'UDP port the controller sends EgmRobot to (RAPID: the UdpUc device\'s remote port)', '',
              1, 65535),
    ParamSpec('bind_address', '127.0.0.1', 'local address to listen on: this PC\'s address on the robot\'s network '
              '(0.0.0.0: every interface); the default hears only this machine (irb-fake-egm)'),
    ParamSpec('controller_address', '127.0.0.1', 'IPv4 address of the robot controller (ABB\'s service port: '
              '192.168.125.1); datagrams from any other address are never answered'),
    ParamSpec('controller_port', 0, 'UDP port the controller sends from (0: any; a session then belongs to the first '
              'port heard until it is silent for new_session_gap)', '', 0, 65535),
    ParamSpec('robot', 'irb140', 'robot description for the working range and speed limits (irb-robot list)'),
    ParamSpec('reference_topic', '/reference_node/reference', 'JointTrajectory references'),
    ParamSpec('reference_timeout', 0.1, 'a reference older than this (or a trajectory ended this long ago) ramps the '
              'speed to zero and holds', 's', 1e-3, 10.0),
    ParamSpec('speed_step', 0.05, 'largest change of the speed reference per EGM cycle', 'rad/s', 1e-4, 10.0),
    ParamSpec('velocity_cutoff', 20.0, 'low-pass cutoff of the velocity estimate', 'Hz', 0.1, 125.0),
    ParamSpec('silence_cycles', 3, 'the controller is silent after this many 4 ms cycles without a message (and a '
              'not-ready spell this long ends the session)', '', 1, 1000),
    ParamSpec('new_session_gap', 0.1, 'a pause, or a jump of the controller\'s clock, longer than this begins a new '
              'session (at the feedback, zero speed, the reference forgotten)', 's', 0.012, 10.0),
    ParamSpec('servo_acceleration', 20.0, 'the largest acceleration the controller\'s servo follows (irb-fake-egm '
              '--max-speed-deviation; RAPID EGMActJoint \\MaxSpeedDeviation); speed_step per 4 ms may be at most 0.8 '
              'of it', 'rad/s^2', 0.1, 1000.0),
    ParamSpec('max_position_deviation', 0.35, 'the reference this far from the feedback on a joint (the robot not '
              'following) begins a new session at the feedback', 'rad', 0.01, 3.0),
    ParamSpec('feedback_margin', 0.1, 'feedback outside the working range by more than this is refused (ERROR)',
              'rad', 0.0, 1.0),
    ParamSpec('trajectory_horizon', 10.0, 'a trajectory starting later than this from now is refused', 's', 0.0,
              3600.0),
    ParamSpec('max_trajectory_points', 2000, 'a trajectory with more points is refused before it is read (reading '
              'one holds the answer thread back; see docs/egm_driver.md)', '', 1, 1000000),
    ParamSpec('hold_cycles', 5, 'answers sent at shutdown at zero speed, after the speed reference has ramped to '
              'zero, before the driver stops answering', '', 0, 1000),
    ParamSpec('realtime_priority', 0, 'SCHED_FIFO priority of the EGM thread, the executor\'s thread one below '
              '(0: the default scheduler; needs CAP_SYS_NICE or an rtprio limit, else a warning and the default)', '',
              0, 99),
    ParamSpec('diagnostics_period', 1.0, 'period of /diagnostics', 's', 0.05, 60.0),
]


class EgmDriverNode(StoppableNode):
    def __init__(self) -> None:
        super().__init__('egm_driver_node')
        p = declare_parameters(self, SPECS)
        from irb_model.robots import load_robot  # Pinocchio: the limits come from the description

        bind_address = '0.0.0.0' if p['bind_address'] == '0.0.0.0' else check_address('bind_address',
                                                                                       p['bind_address'])
        controller = check_address('controller_address', p['controller_address'])
        if bind_address.startswith('127.') and not controller.startswith('127.'):
            raise InputError(f'bind_address {bind_address} cannot hear controller_address {controller}: set '
                             'bind_address to this PC\'s address on the robot\'s network (or 0.0.0.0)')
        try:
            arm = load_robot(p['robot'])
        except (ValueError, OSError) as error:
            raise InputError(f'robot {p["robot"]}: {error}') from None
        self.joints = tuple(arm.joint_names)
        limits = SessionLimits(arm.limits['lower'], arm.limits['upper'], arm.limits['velocity'], p['speed_step'],
                               p['reference_timeout'], p['velocity_cutoff'], p['silence_cycles'],
                               p['new_session_gap'], p['servo_acceleration'], p['max_position_deviation'])
        self.session = EgmSession(limits, self.joints)
        self.link = EgmLink(self.session, controller, p['controller_port'], p['feedback_margin'])
        self.checks = TrajectoryChecks(self.session.limits, p['trajectory_horizon'], p['max_trajectory_points'])
        self.max_trajectory_bytes = 1024 + 64 * len(self.joints) + p['max_trajectory_points'] * (
            _POINT_BYTES + 24 * len(self.joints))
        self.p = p
        self.lock = threading.Lock()
        self.trajectory: ReceivedTrajectory | None = None
        self.sessions_ended = 0  # the session's count when the trajectory was last checked against it
        self.effort_refused = 0
        self.trajectories_rejected = 0  # malformed or unsafe JointTrajectory messages (the guard counts samples)
        self.last_trajectory_rejection = ''
        self.answer_times: list[float] = []  # s, datagram arrival (kernel) -> EgmSensor sent (this period)
        self.all_answer_times: list[float] = []  # the same over the whole run, summarised at shutdown
        self.cycle_times: list[float] = []
        self.lags: list[float] = []  # s, arrival later than the controller's clock says (this period)
        self.clock = ControllerClock()
        self.reported = {'foreign': 0, 'unusable': 0, 'out_of_range': 0}  # counts already logged
        self.silent_reported = False
        self.stopping = threading.Event()
        self.hold_left = p['hold_cycles']
        self.state_pub = self.create_publisher(JointState, topics.JOINT_STATES, STREAM_QOS)
        self.state = JointState(name=list(self.joints))
        # raw: an oversized trajectory is refused by its size before rclpy spends time (and the GIL) reading it
        self.create_subscription(JointTrajectory, p['reference_topic'], self._on_trajectory, REFERENCE_QOS, raw=True)
        self.create_subscription(JointState, topics.ROBOT_COMMAND, self._on_joint_command, CONTROL_QOS)
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_effort, CONTROL_QOS)
        self.diag_pub = diagnostics_publisher(self)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((bind_address, p['port']))
        except OSError as error:
            self.sock.close()
            raise InputError(f'{bind_address}:{p["port"]}: {error.strerror}') from None
        self.kernel_stamps = enable_receive_timestamps(self.sock)
        # The EGM thread also watches for silence: it wakes every nominal cycle without a message (a timer in the
        # executor would take the GIL 250 times a second from the thread that answers).
        self.sock.settimeout(NOMINAL_CYCLE)
        # The EGM thread answers while the executor's thread runs callbacks: both need the GIL, which Python hands
        # over every 5 ms by default, longer than a whole EGM cycle. 0.2 ms keeps the answer's wait for it short.
        sys.setswitchinterval(2e-4)
        if p['realtime_priority'] > 1:
            # The executor's thread holds the GIL while it runs callbacks; preempted by another process meanwhile
            # it would hold the real-time EGM thread back with it (priority inversion: answers a cycle late, the
            # controller's servo then jerks). It runs one level below the EGM thread; this thread only.
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(p['realtime_priority'] - 1))
        self.thread = threading.Thread(target=self._serve, name='egm', daemon=True)
        self.thread.start()
        port = p['controller_port'] or 'any port'
        self.get_logger().info(f'EGM driver for {arm.name} on UDP {bind_address}:{p["port"]}, controller '
                               f'{controller} ({port}); references on {p["reference_topic"]} and '
                               '/robot_joint_command')

    # -- the EGM loop (its own thread: an answer must not wait for the executor) ------------------------------
    def _serve(self) -> None:
        priority = self.p['realtime_priority']
        if priority > 0:
            try:  # this thread only (Linux: pid 0 is the calling thread)
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            except (PermissionError, OSError) as error:
                self.get_logger().warn(f'realtime_priority {priority} not granted ({error.strerror or error}); '
                                       'the EGM thread runs under the default scheduler')
        previous = None
        while not self.stopping.is_set() or self.hold_left > 0:
            self._watch_silence()  # every pass: a stream of unusable datagrams is silence too
            try:
                data, source, arrival_ns = receive(self.sock)
            except TimeoutError:
                if self.stopping.is_set() and self.session.silent(time.monotonic()):
                    break  # stopping, and the controller has gone quiet: nobody left to hold
                continue
            except OSError:
                break
            received = time.monotonic()
            with self.lock:  # counted, never logged here (a log call per datagram delays every answer)
                frame = self.link.accept(data, source, received)
                if frame is None:
                    continue
                if self.stopping.is_set():  # shutdown: hold (the speed ramping to zero), then stop answering
                    self.session.hold_position()
                else:  # sampled at the controller's cycle, not at the arrival: the jitter of the network, the
                    # sender and this thread stays out of the reference (it made the servo chatter at 125 Hz)
                    self._sample_trajectory(received, self.clock.peek(_controller_ns(frame), arrival_ns))
                answer = self.session.answer(frame, received)
                velocities = self.session.velocities.copy()
                late = self.session.frame is not frame
            if late:  # reordered or duplicated on the way: its successor is answered and published already
                continue
            if answer is not None:
                self.sock.sendto(encode_sensor(frame.seqno, frame.controller_time, *answer), source)
                elapsed = (time.time_ns() - arrival_ns) * 1e-9 if self.kernel_stamps else time.monotonic() - received
                self.answer_times.append(elapsed)
                self.all_answer_times.append(elapsed)
                if self.stopping.is_set() and not np.any(answer[1]):
                    self.hold_left -= 1  # only answers sent at zero speed count (the ramp's length is the cycles')
            if previous is not None:
                self.cycle_times.append(received - previous)
            previous = received
            self.state.header.stamp = self._stamp(frame, arrival_ns)
            self.state.position = list(frame.positions)
            self.state.velocity = velocities.tolist()
            self.state_pub.publish(self.state)

    def _stamp(self, frame, arrival_ns: int) -> Time:  # noqa: ANN001 - an irb_driver.egm.RobotFrame
        """The feedback's time on the PC's clock (link.ControllerClock: the controller's own time stamp, its
        feedback clock in us, else the header's ms, plus the lower envelope of the clocks' offset; never back).
        Stamps then step by the controller's 4 ms however the messages arrive (identification needs uniform
        samples); `lag` in /diagnostics is how much later than that each message came."""
        stamp, lag = self.clock.stamp(_controller_ns(frame), arrival_ns)
        self.lags.append(lag)
        sec, nanosec = divmod(stamp, 1_000_000_000)
        return Time(sec=sec, nanosec=nanosec)

    def _sample_trajectory(self, now: float, at_ns: int) -> None:
        """At each cycle, the trajectory's sample at `at_ns` (the message's time on the PC's clock) becomes the
        session's reference (until it has ended). A new session forgets it: it was meant for the robot as it was
        before the restart."""
        trajectory = self.trajectory
        if trajectory is None:
            return
        ended = self.session.stats.ended
        if ended != self.sessions_ended:
            self.sessions_ended, self.trajectory = ended, None
            return
        now_ns = at_ns
        if now_ns > trajectory.end_ns + self.p['reference_timeout'] * 1e9:
            self.trajectory = None  # ended: the session's reference goes stale and holds
            return
        if now_ns < trajectory.times_ns[0]:
            return  # not begun: the previous reference (or the hold) stays
        q, qd, _ = trajectory.sample(now_ns)
        reason = self.session.set_reference(np.atleast_1d(q), np.atleast_1d(qd), now)
        if reason:
            self.trajectory = None
            self.last_trajectory_rejection = reason
            self.get_logger().error(f'rejected the trajectory: {reason}; holding')

    # -- ROS inputs -------------------------------------------------------------------------------------------
    def _on_trajectory(self, data: bytes) -> None:
        if len(data) > self.max_trajectory_bytes:
            self._refuse_trajectory(f'{len(data)} bytes, more than max_trajectory_points '
                                    f'{self.p["max_trajectory_points"]} points can take; not read')
            return
        try:
            msg = deserialize_message(data, JointTrajectory)
            with self.lock:
                start = self.session.sent_positions.copy() if self.session.active else self.session.positions.copy()
                ended = self.session.stats.ended
            trajectory = ReceivedTrajectory.of(msg, self.joints, self.get_clock().now().nanoseconds, self.checks,
                                               start)
        except ValueError as rejection:
            self._refuse_trajectory(str(rejection))
            return
        with self.lock:
            self.trajectory, self.sessions_ended = trajectory, ended

    def _refuse_trajectory(self, reason: str) -> None:
        self.trajectories_rejected += 1
        self.last_trajectory_rejection = reason
        self.get_logger().error(f'refused a trajectory: {reason}', throttle_duration_sec=1.0)

    def _on_joint_command(self, msg: JointState) -> None:
        names = list(msg.name)
        if names and any(j not in names for j in self.joints):
            reason = f'command without {", ".join(j for j in self.joints if j not in names)}'
        else:
            order = [names.index(j) for j in self.joints] if names else list(range(len(self.joints)))
            positions = [msg.position[i] for i in order] if len(msg.position) > max(order) else []
            speeds = [msg.velocity[i] for i in order] if len(msg.velocity) > max(order) else None
            with self.lock:
                reason = self.session.set_reference(np.array(positions), speeds, time.monotonic())
                if not reason:  # an accepted command replaces the trajectory; a rejected one changes nothing
                    self.trajectory = None
        if reason:
            self.get_logger().warn(f'rejected /robot_joint_command: {reason}', throttle_duration_sec=1.0)

    def _on_effort(self, msg: Float64MultiArray) -> None:
        """The session's declared command modes refuse it (never reaches the robot); say so with an ERROR."""
        try:
            self.session.guard.require_mode(CommandMode.EFFORT)
        except CommandRejectedError as rejection:
            self.effort_refused += 1
            self.get_logger().error(f'refused an effort command: {rejection}: EGM never executes torque (use '
                                    '/robot_joint_command or a JointTrajectory)', throttle_duration_sec=1.0)

    # -- monitoring -------------------------------------------------------------------------------------------
    def _watch_silence(self) -> None:
        session = self.session
        silent = session.stats.received > 0 and session.silent(time.monotonic())
        if silent and not self.silent_reported:
            self.silent_reported = True
            self.get_logger().error(f'the controller is silent: no EgmRobot for more than '
                                    f'{self.p["silence_cycles"]} cycles')
        elif self.silent_reported and not silent:
            self.silent_reported = False
            self.get_logger().info('the controller is sending again')

    def _report_ignored(self) -> bool:
        """One log line per diagnostics period for each kind of datagram ignored since the last (from the executor,
        never the EGM thread); True when feedback out of range came in."""
        link = self.link.stats
        out_of_range = False
        for kind, last, log in (('foreign', link.last_foreign, self.get_logger().warn),
                                ('unusable', link.last_unusable, self.get_logger().warn),
                                ('out_of_range', link.last_out_of_range, self.get_logger().error)):
            count = getattr(link, kind)
            new, self.reported[kind] = count - self.reported[kind], count
            if new:
                out_of_range |= kind == 'out_of_range'
                what = {'foreign': 'datagrams from another source (last from', 'unusable': 'unusable datagrams (last:',
                        'out_of_range': 'feedback messages outside the working range, not answered (last:'}[kind]
                log(f'ignored {new} {what} {last})')
        return out_of_range

    def _publish_diagnostics(self) -> None:
        session, stats, link = self.session, self.session.stats, self.link.stats
        answers, self.answer_times = self.answer_times, []
        cycles, self.cycle_times = self.cycle_times, []
        lags, self.lags = self.lags, []
        out_of_range = self._report_ignored()
        if not stats.received:
            state = 'waiting for the controller'
        elif self.silent_reported:
            state = 'silent'
        elif not session.active:
            frame = session.frame
            state = f'not ready (motors {frame.motors}, RAPID {frame.rapid}, EGM {frame.mci})'
        else:
            state = 'holding' if session.stale else 'following'
        guard = session.guard.stats
        rejected = guard.rejected + self.trajectories_rejected
        values: dict[str, Any] = {
            'session': state, 'received': stats.received, 'answered': stats.answered, 'lost': stats.lost,
            'seqno_resets': stats.resets, 'late': stats.late, 'not_ready': stats.not_ready, 'bursts': stats.bursts,
            'unconfirmed': stats.unconfirmed,
            'sessions': stats.sessions, 'last_session_end': stats.last_end or 'none',
            'foreign': link.foreign, 'last_foreign': link.last_foreign or 'none',
            'unusable': link.unusable, 'last_unusable': link.last_unusable or 'none',
            'out_of_range': link.out_of_range, 'last_out_of_range': link.last_out_of_range or 'none',
            'rejected_references': rejected,
            'last_rejection': self.last_trajectory_rejection or guard.last_rejection or 'none',
            'effort_commands_refused': self.effort_refused,
            'answer_time_from': 'kernel receive time' if self.kernel_stamps else 'read time'}
        for name, samples in (('cycle', cycles), ('answer', answers), ('lag', lags)):
            if samples:
                values[f'{name}_p50_ms'] = f'{np.percentile(samples, 50) * 1e3:.3f}'
                values[f'{name}_p99_ms'] = f'{np.percentile(samples, 99) * 1e3:.3f}'
        level = ERROR if self.silent_reported or self.effort_refused or out_of_range else (
            WARN if stats.lost or rejected or link.foreign or link.unusable or not session.active else OK)
        publish_status(self, self.diag_pub, 'egm_driver_node', self.p['robot'], level, state, values)

    def close(self) -> None:
        """Hold at zero speed for hold_cycles answers (or 0.5 s), then stop answering and close the socket."""
        self.stopping.set()
        self.thread.join(timeout=max(0.5, self.p['hold_cycles'] * NOMINAL_CYCLE * 4))
        self.sock.close()
        times = np.array(self.all_answer_times) * 1e3
        if times.size:
            stats, link = self.session.stats, self.link.stats
            self.get_logger().info(
                f'answer time (datagram received -> EgmSensor sent) p50 {np.percentile(times, 50):.3f} ms, p99 '
                f'{np.percentile(times, 99):.3f} ms, max {times.max():.3f} ms over {times.size} answers; '
                f'{np.count_nonzero(times > 1.0)} above 1 ms; lost {stats.lost}, seqno resets {stats.resets}; '
                f'ignored {link.foreign} foreign, {link.unusable} unusable, {link.out_of_range} out of range')


def _controller_ns(frame) -> int:  # noqa: ANN001 - an irb_driver.egm.RobotFrame
    """The message's time on the controller's clock [ns]: its feedback clock (us) where sent, else the header's ms."""
    return round((frame.feedback_time or frame.controller_time) * 1e9)


def main(argv: list[str] | None = None) -> int:
    return run_node(EgmDriverNode, 'irb_driver', 'egm_driver_node', SUMMARY, SPECS, argv)


if __name__ == '__main__':
    sys.exit(main())

