"""The EGM session on the sensor side (ROS-free): what the driver answers to each EgmRobot, safe by construction.

Rules, in the order they apply to every answer (each tested in test/test_egm.py):

1. Nothing is sent unless the controller says motors on, RAPID running and EGM (MCI) running (`RobotFrame.ready`).
2. The first answer of a session (after every start, or after the robot was not ready) is the current feedback
   with zero speed: activating the driver never moves the robot.
3. A user reference (positions [rad] and speeds [rad/s] per joint) is accepted only if finite, within the
   working range and within the speed limits; otherwise it is rejected with the reason and the previous one kept.
4. A reference older than `reference_timeout` is stale: the driver holds the position it had when the reference
   went stale, at zero speed (the robot would otherwise keep moving at the last speed in speed mode).
5. What goes out moves at most `velocity` x dt from what went out before (no position jumps whatever the user
   sends) and its speed changes by at most `speed_step` per answer.

The session also counts lost messages from seqno gaps (a seqno going back, or jumping by more than 1000, is a
reset of the controller's counter: counted apart), estimates the joint speeds from the feedback by a filtered
difference (first-order low-pass at `velocity_cutoff` Hz on (q_k - q_{k-1}) / dt, dt from the controller's
time stamps), and knows when the controller has gone silent (no EgmRobot for `silence_cycles` nominal cycles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from irb_driver.egm import RobotFrame

NOMINAL_CYCLE = 0.004  # s, EGM's fastest cycle
SEQNO_RESET = 1000  # a jump larger than this (or backwards) is a reset, not loss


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

    def __post_init__(self) -> None:
        if not (len(self.lower) == len(self.upper) == len(self.velocity)) or np.any(self.lower >= self.upper):
            raise ValueError('lower < upper and one velocity limit per joint')
        if not np.all(self.velocity > 0) or not self.speed_step > 0 or not self.reference_timeout > 0:
            raise ValueError('velocity limits, speed_step and reference_timeout must be > 0')
        if not (self.velocity_cutoff > 0 and self.silence_cycles >= 1):
            raise ValueError('velocity_cutoff must be > 0 Hz and silence_cycles >= 1')


@dataclass
class SessionStats:
    received: int = 0
    answered: int = 0
    lost: int = 0  # seqno gaps
    resets: int = 0  # seqno counter resets
    rejected_references: int = 0
    last_rejection: str = ''
    not_ready: int = 0  # messages left unanswered because the robot was not ready


class EgmSession:
    """One controller's session: feed it every EgmRobot (`answer`) and the user's references (`set_reference`)."""

    def __init__(self, limits: SessionLimits) -> None:
        self.limits = limits
        self.n = len(limits.lower)
        self.stats = SessionStats()
        self.frame: RobotFrame | None = None
        self.positions = np.zeros(self.n)  # feedback [rad]
        self.velocities = np.zeros(self.n)  # filtered estimate [rad/s]
        self.active = False  # answering: the robot is ready and the first answer went out
        self.sent_positions = np.zeros(self.n)
        self.sent_speeds = np.zeros(self.n)
        self.reference: tuple[np.ndarray, np.ndarray, float] | None = None  # positions, speeds, received at [s]
        self.hold: np.ndarray | None = None  # the position held while the reference is stale
        self.last_received = -math.inf  # s (the caller's clock)
        self._previous_time = 0.0
        self._dt = NOMINAL_CYCLE

    # -- inputs ----------------------------------------------------------------------------------------------
    def set_reference(self, positions: np.ndarray, speeds: np.ndarray | None, now: float) -> str:
        """Take a reference (rule 3); '' when accepted, else why it was rejected."""
        positions = np.asarray(positions, dtype=float)
        speeds = np.zeros(self.n) if speeds is None or len(speeds) == 0 else np.asarray(speeds, dtype=float)
        reason = ''
        if positions.shape != (self.n,) or speeds.shape != (self.n,):
            reason = f'a reference needs {self.n} positions and {self.n} (or no) speeds'
        elif not (np.all(np.isfinite(positions)) and np.all(np.isfinite(speeds))):
            reason = 'a reference with NaN/inf'
        else:
            outside = np.flatnonzero((positions < self.limits.lower) | (positions > self.limits.upper))
            fast = np.flatnonzero(np.abs(speeds) > self.limits.velocity)
            if outside.size:
                reason = f'joint {outside[0] + 1} at {positions[outside[0]]:.4g} rad outside the working range'
            elif fast.size:
                reason = (f'joint {fast[0] + 1} speed {speeds[fast[0]]:.4g} rad/s above its limit '
                          f'{self.limits.velocity[fast[0]]:.4g}')
        if reason:
            self.stats.rejected_references += 1
            self.stats.last_rejection = reason
            return reason
        self.reference, self.hold = (positions, speeds, now), None
        return ''

    def answer(self, frame: RobotFrame, now: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The (positions, speeds) to send for `frame` received at `now` [s], or None: send nothing (rule 1)."""
        if len(frame.positions) != self.n:
            raise ValueError(f'the controller sent {len(frame.positions)} joints, the session has {self.n}')
        self._track(frame, now)
        if not frame.ready:
            self.active, self.reference, self.hold = False, None, None
            self.stats.not_ready += 1
            return None
        if not self.active:  # rule 2: the first answer is where the robot is, at rest
            self.active = True
            self.sent_positions, self.sent_speeds = self.positions.copy(), np.zeros(self.n)
            self.reference, self.hold = None, None
            self.stats.answered += 1
            return self.sent_positions.copy(), self.sent_speeds.copy()
        target, speed = self._target(now)
        dt = self._dt
        step = self.limits.velocity * dt  # rule 5: no jump
        positions = self.sent_positions + np.clip(target - self.sent_positions, -step, step)
        speeds = self.sent_speeds + np.clip(speed - self.sent_speeds, -self.limits.speed_step, self.limits.speed_step)
        self.sent_positions, self.sent_speeds = positions, speeds
        self.stats.answered += 1
        return positions.copy(), speeds.copy()

    def hold_position(self) -> None:
        """Drop the reference and hold where the last answer was (zero speed from now on, rule 5's ramp)."""
        if self.hold is None:
            self.hold = self.sent_positions.copy() if self.active else self.positions.copy()
        self.reference = None

    def silent(self, now: float) -> bool:
        """No EgmRobot for silence_cycles nominal cycles (or never)."""
        return now - self.last_received > self.limits.silence_cycles * NOMINAL_CYCLE

    @property
    def stale(self) -> bool:
        return self.hold is not None

    # -- internals -------------------------------------------------------------------------------------------
    def _target(self, now: float) -> tuple[np.ndarray, np.ndarray]:
        """Rule 4: the fresh reference, or the hold position at zero speed."""
        if self.reference is not None and now - self.reference[2] <= self.limits.reference_timeout:
            return self.reference[0], self.reference[1]
        if self.hold is None:  # no reference yet: where the robot is; a stale one: where the last answer was
            self.hold = self.positions.copy() if self.reference is None else self.sent_positions.copy()
            self.reference = None
        return self.hold, np.zeros(self.n)

    def _track(self, frame: RobotFrame, now: float) -> None:
        stats = self.stats
        previous = self.frame
        if previous is not None:
            gap = (frame.seqno - previous.seqno) & 0xFFFFFFFF
            if gap == 0 or gap > SEQNO_RESET:
                stats.resets += 1
            elif gap > 1:
                stats.lost += gap - 1
        stamp = frame.controller_time
        dt = stamp - self._previous_time if previous is not None else 0.0
        positions = np.asarray(frame.positions, dtype=float)
        if previous is not None and 0.0 < dt < 0.1:
            raw = (positions - self.positions) / dt
            alpha = 1.0 - math.exp(-2.0 * math.pi * self.limits.velocity_cutoff * dt)
            self.velocities = self.velocities + alpha * (raw - self.velocities)
            self._dt = dt
        else:  # first message, a reset clock or a long gap: no difference to take
            self.velocities = np.zeros(self.n)
            self._dt = NOMINAL_CYCLE
        self.positions, self._previous_time, self.frame = positions, stamp, frame
        self.last_received = now
        stats.received += 1
