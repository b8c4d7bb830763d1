"""The EGM session on the sensor side (ROS-free): what the driver answers to each EgmRobot, safe by construction.

The session is an irb_common.hardware.Hardware with command modes (POSITION, VELOCITY): the robot takes joint
positions with a speed reference, never torque. Rules, in the order they apply to every answer (each tested in
test/test_egm.py); 3 and 4 are the CommandGuard every robot interface shares (the simulator's too):

1. Nothing is sent unless the controller says motors on, RAPID running and EGM (MCI) running (`RobotFrame.ready`).
2. The first answer of a session (after every start, or after the robot was not ready) is the current feedback
   with zero speed: activating the driver never moves the robot.
3. A user reference (positions [rad] and speeds [rad/s] per joint) is accepted only if finite, within the
   working range and within the speed limits; otherwise it is rejected with the reason and the previous one kept.
   An effort command is refused: EGM cannot execute torque.
4. A reference older than `reference_timeout` is stale: the driver holds the position it had when the reference
   went stale, at zero speed (the robot would otherwise keep moving at the last speed in speed mode). After
   `hold_position()` (shutdown) it holds for good.
5. What goes out moves at most `velocity` x dt from what went out before (no position jumps whatever the user
   sends) and its speed changes by at most `speed_step` per answer.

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
from dataclasses import dataclass

import numpy as np

from irb_common.hardware import CommandGuard, CommandMode, CommandRejectedError, JointLimits
from irb_driver.egm import RobotFrame

NOMINAL_CYCLE = 0.004  # s, EGM's fastest cycle
SEQNO_RESET = 1000  # a jump larger than this is a reset, not loss
LATE_WINDOW = 3  # a seqno up to this far behind the newest is a late message (reordered, duplicated), not a reset


@dataclass(frozen=True)
class SessionLimits:
    """lower, upper [rad], velocity [rad/s] (arrays of n); speed_step [rad/s] per answer; timeouts [s]."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    speed_step: float = 0.05
    reference_timeout: float = 0.1
    velocity_cutoff: float = 20.0
    silence_cycles: int = 3

    @property
    def joint_limits(self) -> JointLimits:
        return JointLimits(self.lower, self.upper, self.velocity)

    def __post_init__(self) -> None:
        self.joint_limits  # noqa: B018 - its checks
        if not self.speed_step > 0 or not self.reference_timeout > 0:
            raise ValueError('speed_step and reference_timeout must be > 0')
        if not (self.velocity_cutoff > 0 and self.silence_cycles >= 1):
            raise ValueError('velocity_cutoff must be > 0 Hz and silence_cycles >= 1')


@dataclass
class SessionStats:
    received: int = 0
    answered: int = 0
    lost: int = 0  # seqno gaps
    resets: int = 0  # seqno counter resets
    late: int = 0  # messages behind the newest (reordered or duplicated), ignored
    not_ready: int = 0  # messages left unanswered because the robot was not ready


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
        self._dt = NOMINAL_CYCLE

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
            raise ValueError(f'the controller sent {len(frame.positions)} joints, the session has {self.n}')
        if not self._track(frame, now):
            return None  # late: the newer message was answered already
        if not frame.ready:
            self.active = False
            self.guard.reset()
            self.stats.not_ready += 1
            return None
        if not self.active:  # rule 2: the first answer is where the robot is, at rest
            self.active = True
            self.sent_positions, self.sent_speeds = self.positions.copy(), np.zeros(self.n)
            self.guard.reset()
            self.stats.answered += 1
            return self.sent_positions.copy(), self.sent_speeds.copy()
        command = self.guard.command(now, self.sent_positions)  # rules 3-4
        step = self.settings.velocity * self._dt  # rule 5: no jump (np.clip's wrapper costs 10 us a call here)
        positions = self.sent_positions + np.minimum(np.maximum(command.position - self.sent_positions, -step), step)
        speed_step = self.settings.speed_step
        speeds = self.sent_speeds + np.minimum(np.maximum(command.velocity - self.sent_speeds, -speed_step),
                                               speed_step)
        self.sent_positions, self.sent_speeds = positions, speeds
        self.stats.answered += 1
        return positions.copy(), speeds.copy()

    def hold_position(self) -> None:
        """Hold where the last answer was, for good (zero speed from now on, rule 5's ramp): the final command."""
        self.guard.stop()

    def silent(self, now: float) -> bool:
        """No EgmRobot for silence_cycles nominal cycles (or never)."""
        return now - self.last_received > self.settings.silence_cycles * NOMINAL_CYCLE

    @property
    def stale(self) -> bool:
        """Holding: no fresh reference (none yet, a stale one, or stopped)."""
        return self.guard.holding

    # -- internals -------------------------------------------------------------------------------------------
    def _track(self, frame: RobotFrame, now: float) -> bool:
        """Take the frame's feedback (False: a late frame, ignored)."""
        stats = self.stats
        previous = self.frame
        if previous is not None:
            gap = (frame.seqno - previous.seqno) & 0xFFFFFFFF
            behind = (previous.seqno - frame.seqno) & 0xFFFFFFFF
            older = previous.controller_time - frame.controller_time  # s; > 0 only for a message sent earlier
            if behind <= LATE_WINDOW or 0.0 < older <= (LATE_WINDOW + 1) * self._dt:
                # late (or a duplicate: behind = 0); the time test catches one from before a seqno reset
                stats.late += 1
                if behind > 0 and frame.seqno in self._missing:
                    del self._missing[frame.seqno]
                    stats.lost -= 1  # it had been counted lost when its successor came first
                return False
            if gap > SEQNO_RESET:
                stats.resets += 1
                self._missing.clear()
            elif gap > 1:
                stats.lost += gap - 1
                for back in range(1, min(gap, LATE_WINDOW + 1)):  # the missing ones that may still come late
                    self._missing[(frame.seqno - back) & 0xFFFFFFFF] = None
                while len(self._missing) > LATE_WINDOW:  # only the last few can still arrive late
                    self._missing.pop(next(iter(self._missing)))
        stamp = frame.controller_time
        dt = stamp - self._previous_time if previous is not None else 0.0
        positions = np.asarray(frame.positions, dtype=float)
        if previous is not None and 0.0 < dt < 0.1:
            raw = (positions - self.positions) / dt
            alpha = 1.0 - math.exp(-2.0 * math.pi * self.settings.velocity_cutoff * dt)
            self.velocities = self.velocities + alpha * (raw - self.velocities)
            self._dt = dt
        else:  # first message, a reset clock or a long gap: no difference to take
            self.velocities = np.zeros(self.n)
            self._dt = NOMINAL_CYCLE
        self.positions, self._previous_time, self.frame = positions, stamp, frame
        self.last_received = now
        stats.received += 1
        return True
