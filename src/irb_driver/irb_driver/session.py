"""The EGM session on the sensor side (ROS-free): what the driver answers to each EgmRobot, safe by construction.

The session is an irb_common.hardware.Hardware with command modes (POSITION, VELOCITY): the robot takes joint
positions with a speed reference, never torque. Which datagrams reach it at all (one controller's source, complete
messages, feedback within the robot's range) is irb_driver.link's job. Rules, in the order they apply to every
answer (each tested in test/test_egm.py and test/test_egm_safety.py); 3 and 4 are the CommandGuard every robot
interface shares (the simulator's too):

1. Nothing is sent unless the controller says motors on, RAPID running and EGM (MCI) running (`RobotFrame.ready`).
   A not-ready spell of at most `silence_cycles` cycles (by the controller's clock) with EGM still running is a
   glitch: unanswered, the answers' ramp going on in time, so nothing steps when it ends. EGM (MCI) not running,
   a longer spell, or a second one within `new_session_gap` of the last, ends the session.
2. The first answer of a session is the current feedback at zero speed: activating the driver never moves the
   robot. A new session begins after every start and whenever the controller restarts: its seqno counter resets,
   its clock goes back or jumps ahead by more than `new_session_gap`, no message came for `new_session_gap`, EGM
   (MCI) stopped, the feedback jumped faster than twice the speed limit, the reference is more than
   `max_position_deviation` from the feedback (the robot not following), or a new source took over (the link).
   A new session forgets the reference: the old session's positions are never sent to the new one. After a
   session, a new one begins only on two messages in a row that agree (consecutive seqnos, the feedback within
   what twice the speed limit covers between them): a stale, replayed or forged message is never answered with its
   feedback alone. A second message in a row behind the newest that continues the first is a restarted stream
   (seqno and clock from zero), not a delayed message.
3. A user reference (positions [rad] and speeds [rad/s] per joint) is accepted only if finite, within the
   working range and within the speed limits; otherwise it is rejected with the reason and the previous one kept.
   A position with a speed is a point moving at that speed from the time it was given (extrapolated, within the
   range). An effort command is refused: EGM cannot execute torque.
4. A reference older than `reference_timeout` is stale, as after `hold_position()` (shutdown, for good): the speed
   reference ramps to zero by `speed_step` per answer and the position reference stops where that ramp ends.
5. What goes out is one consistent motion: the speed reference changes by at most `speed_step` per answer, stays
   2 speed_step below the speed limit (at least half the limit: a servo that gets each reference one cycle late
   runs faster than the reference by about one ramp step, a dt = speed_step, at the end of a ramp; 1.5 steps
   measured with irb-fake-egm), and the position reference is its integral
   (p_k = p_{k-1} + v_k dt). Toward a reference point the speed is the point's speed plus the approach
   sign(e) min(a (sqrt(dt^2 / 4 + 2 |e| / a) - dt / 2), |e| / dt) (e the distance left, a = speed_step / dt: the
   speed from which one answer's travel and the ramp down stop at the point). After more than LATE_WINDOW - 1
   messages lost in a row one more goes unanswered and the answers take up from the robot's own position and
   speed (two feedbacks a cycle apart): it went on meanwhile under the last answer. A step in the reference is
   travelled near the speed limit with the ramp's acceleration, and a servo that tracks position with speed
   feed-forward (EGM's \\PosCorrGain) is never asked for more than the limit: the position reference does not run
   ahead of the speed reference.

The session also counts lost messages from seqno gaps (a seqno jumping ahead by more than 1000, or back by more than
`LATE_WINDOW`, is a reset of the controller's counter: counted apart). A message whose seqno is at most LATE_WINDOW
behind the newest one, or sent at most LATE_WINDOW + 1 cycles before it by the controller's clock (reordered
across a seqno reset), is late (reordered or duplicated on the network): counted, its gap no longer counted as lost,
and otherwise ignored (no answer, no feedback update: the newer feedback is already in use; a controller restarting
its counter within its first LATE_WINDOW messages loses that many answers), estimates the joint speeds from the
feedback by a filtered difference (first-order low-pass at `velocity_cutoff` Hz on (q_k - q_{k-1}) / dt, dt from the
controller's time stamps), and knows when the controller has gone silent (no EgmRobot for `silence_cycles` nominal
cycles).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from irb_common.hardware import CommandGuard, CommandMode, CommandRejectedError, JointLimits
from irb_driver.egm import RobotFrame
from irb_model.errors import InputError

NOMINAL_CYCLE = 0.004  # s, EGM's fastest cycle
SEQNO_RESET = 1000  # a jump larger than this is a reset, not loss
LATE_WINDOW = 3  # a seqno up to this far behind the newest is a late message (reordered, duplicated), not a reset
SERVO_SHARE = 0.8  # the ramp's acceleration at most this share of what the controller's servo follows
CYCLES_KEPT = 16  # controller cycles the planning looks back on (their median and their largest)


def _clock(frame: RobotFrame) -> float:
    """The controller's time of `frame` [s]: its feedback clock (microseconds) where sent, else the header's
    milliseconds (too coarse for a speed from two messages 4 ms apart)."""
    return frame.feedback_time or frame.controller_time


@dataclass(frozen=True)
class SessionLimits:
    """lower, upper [rad], velocity [rad/s] (arrays of n); speed_step [rad/s] per answer; timeouts [s];
    new_session_gap [s]: a pause (or a jump of the controller's clock) longer than this begins a new session."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    speed_step: float = 0.05
    reference_timeout: float = 0.1
    velocity_cutoff: float = 20.0
    silence_cycles: int = 3
    new_session_gap: float = 0.1
    servo_acceleration: float = 20.0  # rad/s^2, the largest acceleration the controller's servo follows
    max_position_deviation: float = 0.35  # rad, the reference this far from the feedback: the robot is not following

    @property
    def joint_limits(self) -> JointLimits:
        return JointLimits(self.lower, self.upper, self.velocity)

    def __post_init__(self) -> None:
        self.joint_limits  # noqa: B018 - its checks
        if not self.speed_step > 0 or not self.reference_timeout > 0:
            raise InputError('speed_step and reference_timeout must be > 0')
        if not (self.velocity_cutoff > 0 and self.silence_cycles >= 1):
            raise InputError('velocity_cutoff must be > 0 Hz and silence_cycles >= 1')
        if not self.new_session_gap >= self.silence_cycles * NOMINAL_CYCLE:
            raise InputError('new_session_gap must be at least silence_cycles cycles')
        if not self.max_position_deviation > 0:
            raise InputError('max_position_deviation must be > 0 rad')
        if not self.speed_step <= SERVO_SHARE * self.servo_acceleration * NOMINAL_CYCLE:
            raise InputError(f'speed_step {self.speed_step:g} rad/s per {NOMINAL_CYCLE * 1e3:g} ms cycle '
                             f'({self.speed_step / NOMINAL_CYCLE:.4g} rad/s^2) is more than {SERVO_SHARE:g} of the '
                             f'servo_acceleration {self.servo_acceleration:g} rad/s^2 the controller follows: at '
                             f'most {SERVO_SHARE * self.servo_acceleration * NOMINAL_CYCLE:.4g}')


@dataclass
class SessionStats:
    received: int = 0
    answered: int = 0
    lost: int = 0  # seqno gaps
    resets: int = 0  # seqno counter resets
    late: int = 0  # messages behind the newest (reordered or duplicated), ignored
    not_ready: int = 0  # messages left unanswered because the robot was not ready
    sessions: int = 0  # sessions begun (first answers)
    bursts: int = 0  # gaps of more than one lost message in a row, after which the answers took up anew
    unconfirmed: int = 0  # first messages of a restarted session left unanswered until their successor agreed
    ended: int = 0  # sessions ended (a restart, EGM stopped, a long not-ready spell, a new source)
    last_end: str = ''  # why the last one ended


class EgmSession:
    """One controller's session: feed it every EgmRobot (`answer`) and the user's references (`set_reference`)."""

    command_modes = (CommandMode.POSITION, CommandMode.VELOCITY)

    def __init__(self, settings: SessionLimits, joints: tuple[str, ...] | None = None) -> None:
        self.settings = settings
        self.limits = settings.joint_limits
        self.n = len(settings.lower)
        self.joints = joints or tuple(f'joint_{k + 1}' for k in range(self.n))
        self.guard = CommandGuard(self, settings.reference_timeout)
        self.stats = SessionStats()
        self.frame: RobotFrame | None = None
        self.positions = np.zeros(self.n)  # feedback [rad]
        self.velocities = np.zeros(self.n)  # filtered estimate [rad/s]
        self.active = False  # answering: the robot is ready and the first answer went out
        self.sent_positions = np.zeros(self.n)
        self.sent_speeds = np.zeros(self.n)
        self.last_received = -math.inf  # s (the caller's clock)
        self._missing: dict[int, None] = {}  # seqnos counted lost that may still arrive late (insertion order)
        self._previous_time = 0.0
        self._dt = NOMINAL_CYCLE  # the last controller cycle [s]
        self._cycles: deque[float] = deque(maxlen=CYCLES_KEPT)  # the recent ones
        self._usual = self._longest = NOMINAL_CYCLE  # their median and largest [s] (_note_cycle)
        self._note_cycle(None)
        self._not_ready_since: float | None = None  # controller time [s] of the spell's first message
        self._last_glitch = -math.inf  # controller time [s] the last not-ready spell ended
        self._resync = False  # after a burst of lost messages: take up from the robot's state at the next one
        self._far_late: int | None = None  # seqno of a message just taken as delayed far behind the newest
        self._candidate: RobotFrame | None = None  # a restarted session's first message, awaiting its successor
        self._lower, self._upper = np.asarray(settings.lower, float), np.asarray(settings.upper, float)
        # the speed reference's cap: a servo that gets each reference one cycle late runs about speed_step faster
        # than the reference at the end of a ramp (its lag a dt / gain, a = speed_step / dt, times its gain)
        velocity = np.asarray(settings.velocity, float)
        self._velocity = np.maximum(velocity - 2.0 * settings.speed_step, 0.5 * velocity)

    # -- inputs ----------------------------------------------------------------------------------------------
    def set_reference(self, positions: np.ndarray, speeds: np.ndarray | None, now: float) -> str:
        """Take a reference (rule 3); '' when accepted, else why it was rejected."""
        try:
            self.guard.submit({CommandMode.POSITION: positions, CommandMode.VELOCITY: speeds}, now)
        except CommandRejectedError as rejection:
            return str(rejection)
        return ''

    def answer(self, frame: RobotFrame, now: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The (positions, speeds) to send for `frame` received at `now` [s], or None: send nothing (rule 1)."""
        if len(frame.positions) != self.n:
            raise InputError(f'the controller sent {len(frame.positions)} joints, the session has {self.n}')
        if not self._track(frame, now):
            return None  # late: the newer message was answered already
        if not frame.ready:
            self.stats.not_ready += 1
            if frame.mci != 'running':
                self.end('EGM (MCI) not running')
                return None
            if self._not_ready_since is None:
                self._not_ready_since = frame.controller_time
                if frame.controller_time - self._last_glitch < self.settings.new_session_gap:
                    self.end(f'motors {frame.motors}, RAPID {frame.rapid} again within '
                             f'{self.settings.new_session_gap:g} s')
                    return None
            if frame.controller_time - self._not_ready_since >= self.settings.silence_cycles * NOMINAL_CYCLE:
                self.end(f'motors {frame.motors}, RAPID {frame.rapid} for {self.settings.silence_cycles} cycles')
            elif self.active:  # a glitch: the ramp goes on in time, unanswered (rule 1)
                self._advance(now)
            return None
        if self._not_ready_since is not None:
            self._not_ready_since, self._last_glitch = None, frame.controller_time
        if self._resync and self.active:
            return None  # the first message after a burst of lost ones: its successor gives the robot's speed
        if not self.active:  # rule 2: the first answer is where the robot is, at rest
            if self.stats.sessions and not self._continues(self._candidate, frame):
                # after a session, a new one begins only on two messages in a row that agree (a stale or forged
                # message, or the first of a restarted stream, is never answered with its feedback alone)
                self._candidate = frame
                self.stats.unconfirmed += 1
                return None
            self._candidate = None
            self.active = True
            self.sent_positions, self.sent_speeds = self.positions.copy(), np.zeros(self.n)
            self.guard.reset()
            self.stats.answered += 1
            self.stats.sessions += 1
            return self.sent_positions.copy(), self.sent_speeds.copy()
        self._advance(now)
        self.stats.answered += 1
        return self.sent_positions.copy(), self.sent_speeds.copy()

    def _continues(self, first: RobotFrame | None, frame: RobotFrame) -> bool:
        """`frame` follows `first` directly: the next seqno, later by at most new_session_gap, the feedback within
        what twice the speed limit covers meanwhile."""
        if first is None or (frame.seqno - first.seqno) & 0xFFFFFFFF != 1:
            return False
        dt = _clock(frame) - _clock(first)
        moved = np.abs(np.asarray(frame.positions) - np.asarray(first.positions))
        return 0.0 < dt <= self.settings.new_session_gap and bool(
            np.all(moved <= 2.0 * self.limits.velocity * dt + 1e-3))

    def end(self, reason: str) -> None:
        """End the session (rule 2): the next ready message begins a new one at the feedback, at zero speed, and
        the reference is forgotten."""
        if self.active:
            self.stats.ended += 1
            self.stats.last_end = reason
        self.active = False
        self._not_ready_since, self._last_glitch, self._resync = None, -math.inf, False
        self.guard.reset()

    def hold_position(self) -> None:
        """Ramp the speed to zero and hold where the ramp ends, for good (rule 4): the final command."""
        self.guard.stop()

    def silent(self, now: float) -> bool:
        """No EgmRobot for silence_cycles nominal cycles (or never)."""
        return now - self.last_received > self.settings.silence_cycles * NOMINAL_CYCLE

    @property
    def stale(self) -> bool:
        """Holding: no fresh reference (none yet, a stale one, or stopped)."""
        return self.guard.holding

    # -- internals -------------------------------------------------------------------------------------------
    def _advance(self, now: float) -> None:
        """One answer's step of rules 3-5: the speed toward the reference point (or to zero when holding), braking
        for the ends of the working range, changed by at most speed_step and within the cap; the position its
        integral. The braking plans with the longest of the recent controller cycles (a jittering cycle must not
        carry the reference past a point or a range end); the integral takes the last cycle, at most twice the
        usual one (after a burst of lost messages the reference does not leap ahead of the robot)."""
        command = self.guard.command(now, self.sent_positions)
        usual = self._usual
        dt = min(self._dt, 2.0 * usual)  # integration
        plan = min(max(self._longest, dt), 2.0 * usual)  # braking
        step = self.settings.speed_step
        rate = step / plan  # the ramp's acceleration [rad/s^2]
        positions, speeds = self.sent_positions, self.sent_speeds

        def stop_speed(distance: np.ndarray) -> np.ndarray:
            """The largest speed from which one cycle's travel and the ramp down stop within `distance` [rad]:
            v plan + v^2 / (2 rate) - v plan / 2 <= distance."""
            return rate * (np.sqrt(0.25 * plan * plan + 2.0 * np.maximum(distance, 0.0) / rate) - 0.5 * plan)

        if command.fresh:
            extrapolated = command.position + command.velocity * max(0.0, now - command.stamp)
            target = np.minimum(np.maximum(extrapolated, self._lower), self._upper)
            point_speed = np.where(target == extrapolated, command.velocity, 0.0)  # a point at a range end: stop
            error = target - positions
            distance = np.abs(error)
            wanted = point_speed + np.sign(error) * np.minimum(stop_speed(distance), distance / plan)
        else:
            wanted = np.zeros(self.n)
        # the ends of the working range: the reference can always stop before them (np.clip's wrapper costs 10 us
        # a call here)
        wanted = np.minimum(np.maximum(wanted, -stop_speed(positions - self._lower)),
                            stop_speed(self._upper - positions))
        speeds = speeds + np.minimum(np.maximum(wanted - speeds, -step), step)
        speeds = np.minimum(np.maximum(speeds, -self._velocity), self._velocity)
        self.sent_positions = np.minimum(np.maximum(positions + speeds * dt, self._lower), self._upper)
        self.sent_speeds = speeds

    def _note_cycle(self, dt: float | None) -> None:
        """Add a controller cycle [s] to the recent ones (None: forget them, a new stream), once per message: their
        median and their largest are what the planning and the late and burst tests use."""
        if dt is None:
            self._cycles.clear()
            dt = NOMINAL_CYCLE
        self._cycles.append(dt)
        ordered = sorted(self._cycles)
        self._usual, self._longest = ordered[len(ordered) // 2], ordered[-1]

    def _track(self, frame: RobotFrame, now: float) -> bool:
        """Take the frame's feedback (False: a late frame, ignored); end the session where the controller
        restarted (rule 2)."""
        stats = self.stats
        previous = self.frame
        restart = ''
        if previous is not None:
            gap = (frame.seqno - previous.seqno) & 0xFFFFFFFF
            behind = (previous.seqno - frame.seqno) & 0xFFFFFFFF
            older = _clock(previous) - _clock(frame)  # s; > 0 only for a message sent earlier
            usual = self._usual
            delayed = older > 0.0 and behind <= SEQNO_RESET and abs(older - behind * usual) <= 2.0 * usual + 1e-3
            if delayed and self._far_late is not None and (frame.seqno - self._far_late) & 0xFFFFFFFF == 1:
                # a second message in a row behind the newest, continuing the first: not a delayed message but a
                # new stream (the controller restarted its seqno and its clock)
                restart, delayed, behind, older = 'the controller restarted its seqno and clock', False, 0, 0.0
                gap = 1
                previous = None
                self._missing.clear()
            elif behind > LATE_WINDOW and delayed:
                self._far_late = frame.seqno
            if previous is not None and (behind <= LATE_WINDOW or 0.0 < older <= (LATE_WINDOW + 1) * self._dt
                                         or delayed):
                # late (or a duplicate: behind = 0); the time test catches one from before a seqno reset, the
                # last one a message delayed longer (its seqno and its time behind by as many cycles)
                stats.late += 1
                if behind > 0 and frame.seqno in self._missing:
                    del self._missing[frame.seqno]
                    stats.lost -= 1  # it had been counted lost when its successor came first
                return False
            if gap > SEQNO_RESET:
                stats.resets += 1
                self._missing.clear()
                restart = 'the seqno counter reset'
            elif gap > 1:
                stats.lost += gap - 1
                for back in range(1, min(gap, LATE_WINDOW + 1)):  # the missing ones that may still come late
                    self._missing[(frame.seqno - back) & 0xFFFFFFFF] = None
                while len(self._missing) > LATE_WINDOW:  # only the last few can still arrive late
                    self._missing.pop(next(iter(self._missing)))
        stamp = _clock(frame)
        dt = stamp - self._previous_time if previous is not None else 0.0
        positions = np.asarray(frame.positions, dtype=float)
        gap_limit = self.settings.new_session_gap
        if previous is not None and not restart:
            if dt < 0.0:
                restart = f'the controller clock went back {-dt:.3f} s'
            elif dt > gap_limit:
                restart = f'the controller clock jumped {dt:.3f} s'
            elif now - self.last_received > gap_limit:
                restart = f'no message for {now - self.last_received:.3f} s'
            elif np.any(np.abs(positions - self.positions) > 2.0 * self.limits.velocity * max(dt, NOMINAL_CYCLE)
                        + 1e-3):
                k = int(np.argmax(np.abs(positions - self.positions) - self.limits.velocity * max(dt, NOMINAL_CYCLE)))
                restart = (f'the feedback of {self.joints[k]} jumped {positions[k] - self.positions[k]:+.4g} rad in '
                           f'{dt * 1e3:.1f} ms (faster than twice its speed limit)')
        if not restart and self.active and np.any(
                np.abs(self.sent_positions - positions) > self.settings.max_position_deviation):
            k = int(np.argmax(np.abs(self.sent_positions - positions)))
            restart = (f'the robot is not following: the reference of {self.joints[k]} is '
                       f'{self.sent_positions[k] - positions[k]:+.4g} rad from its feedback')
        if restart:
            self.end(restart)
        if previous is not None and not restart and dt > 0.0:
            raw = (positions - self.positions) / dt
            if self.active and dt > (LATE_WINDOW + 0.5) * self._usual:
                # a burst of lost messages (more than LATE_WINDOW - 1 in a row, which reordering cannot explain):
                # the robot went on meanwhile under the last answer; this message is not answered, and the next
                # takes up from the robot's own position and speed (two feedbacks a cycle apart), not from where
                # the answers stopped
                self._resync, self.stats.bursts = True, self.stats.bursts + 1
            elif self._resync:
                self._resync = False
                self.sent_speeds = np.minimum(np.maximum(raw, -self._velocity), self._velocity)
                # as in steady following, the answer (this integral plus one cycle) is where the robot is now
                self.sent_positions = positions - self.sent_speeds * dt
            alpha = 1.0 - math.exp(-2.0 * math.pi * self.settings.velocity_cutoff * dt)
            self.velocities = self.velocities + alpha * (raw - self.velocities)
            self._dt = dt
            self._note_cycle(dt)
        else:  # first message, a new session or repeated time: no difference to take
            self.velocities = np.zeros(self.n)
            self._dt = NOMINAL_CYCLE
            if restart or previous is None:
                self._note_cycle(None)
        self.positions, self._previous_time, self.frame = positions, stamp, frame
        self._far_late = None
        self.last_received = now
        stats.received += 1
        return True
