"""When sim_node steps, ROS-free: the real-time schedule and the lockstep handshake, given the wall time `now`.

Real time (`RealTimeSchedule`): step k after the origin (t0, k0) is due at wall time t0 + (k - k0) / rate, so
the steps due at `now` are floor((now - t0) rate - (k - k0)) (a late callback does not make the rate drift). A
pause of up to MAX_CATCHUP_TIME is caught up as a burst; after a longer one the schedule restarts at `now` with
one step (an overrun, counted): the steps a pause skipped are never taken. `lag` = the steps due and not taken / rate.

Lockstep (`Lockstep`): a step is taken when the command answering the last published state arrives.
  handshake  the initial state is re-published every handshake_period until a valid command arrives;
  settling   valid commands are collected until none has come for handshake_settle (duplicate answers to the
             repeated state), at most 10 handshake_settle after the first; then one step and
  running    every solicited command (valid or rejected) answers the last state: one step;
  stalled    no command within stall_timeout of the last publication: steps on in real time (the schedule
             above, restarted at the stall; the watchdog zeroes the torque) until a valid command comes back,
             which settles again as at start-up (so no backlog of answers stays in flight).
The node passes only solicited commands (an unsolicited one, a controller's watchdog zero, answers nothing).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

MAX_CATCHUP_TIME = 0.5  # s: pauses up to this long are caught up (a burst of steps); longer ones skip ahead (overrun)
HANDSHAKE_WARNING = 10.0  # s of wall time in the lockstep handshake before a warning that no controller answers
SETTLE_LIMIT = 10.0  # the settling ends at the latest this many handshake_settle after its first command


class RealTimeSchedule:
    """Steps due at wall times: one every 1/rate s after the origin, pauses caught up to a limit."""

    def __init__(self, rate: float, max_catchup: float = MAX_CATCHUP_TIME) -> None:
        self.rate = rate
        self.limit = max(1.0, max_catchup * rate)  # steps: a longer backlog is an overrun
        self.origin: tuple[float, int] | None = None  # (wall time, steps taken) the schedule counts from
        self.overruns = 0

    def restart(self, now: float, steps: int) -> None:
        """Count the due steps from here: `steps` taken at wall time `now`."""
        self.origin = (now, steps)

    def behind(self, now: float, steps: int) -> float:
        """Steps due by `now` and not yet taken: (now - t0) rate - (steps - k0)."""
        origin_wall, origin_steps = self.origin
        return (now - origin_wall) * self.rate - (steps - origin_steps)

    def due(self, now: float, steps: int) -> int:
        """How many steps to take at `now`, `steps` taken so far; a backlog beyond the limit restarts the
        schedule here with one step (an overrun)."""
        due = math.floor(self.behind(now, steps))
        if due > self.limit:
            self.overruns += 1
            self.restart(now, steps)
            due = 1
        return max(0, due)

    def lag(self, now: float, steps: int) -> float:
        """How far the steps taken are behind wall time [s]: 0 before the schedule starts, never negative."""
        if self.origin is None:
            return 0.0
        return max(0.0, self.behind(now, steps) / self.rate)


class Phase(enum.StrEnum):
    HANDSHAKE = 'handshake'
    SETTLING = 'settling'
    RUNNING = 'running'
    STALLED = 'stalled'


class Answer(enum.Enum):
    """What a solicited command means for the simulator."""

    NOTHING = 'nothing'  # collected (handshake, settling) or ignored (an invalid one before the run)
    RESUMED = 'resumed'  # the first valid command after a stall: settling, then lockstep resumes
    STEP = 'step'  # the answer to the last published state: take one step


@dataclass(frozen=True)
class Tick:
    """What to do at one timer tick of lockstep."""

    hello: bool = False  # re-publish the initial state (handshake)
    steps: int = 0  # steps to take now
    stalled: bool = False  # the run has stalled at this tick
    waiting: bool = False  # the handshake has waited more than HANDSHAKE_WARNING


class Lockstep:
    """The lockstep state machine (module docstring), driven by the wall time passed to each call."""

    def __init__(self, rate: float, handshake_period: float, settle: float, stall_timeout: float, now: float,
                 max_catchup: float = MAX_CATCHUP_TIME) -> None:
        self.handshake_period, self.settle, self.stall_timeout = handshake_period, settle, stall_timeout
        self.schedule = RealTimeSchedule(rate, max_catchup)  # paces the stalled phase
        self.phase = Phase.HANDSHAKE
        self.started = now
        self.next_hello = 0.0  # the first tick says hello
        self.settle_deadline = self.settle_limit = math.inf
        self.awaiting_since = math.inf  # wall time of the last published state
        self.run_start: tuple[float, int] | None = None  # (wall time, steps) when the run began
        self.stalls = 0

    def published(self, now: float) -> None:
        """A state went out at `now`: its answer is awaited from then on."""
        self.awaiting_since = now

    def command(self, now: float, valid: bool) -> Answer:
        """A solicited command arrived at `now` (`valid`: the guard accepted it)."""
        if self.phase in (Phase.HANDSHAKE, Phase.STALLED):
            if not valid:
                return Answer.NOTHING
            resumed = self.phase == Phase.STALLED
            self.phase = Phase.SETTLING
            self.settle_deadline = now + self.settle
            self.settle_limit = now + SETTLE_LIMIT * self.settle
            return Answer.RESUMED if resumed else Answer.NOTHING
        if self.phase == Phase.SETTLING:
            if valid:
                self.settle_deadline = min(now + self.settle, self.settle_limit)
            return Answer.NOTHING
        return Answer.STEP

    def tick(self, now: float, steps: int, active: bool = True) -> Tick:
        """The timer at `now`, `steps` taken so far; `active` False once the run finished or failed (no stall)."""
        if self.phase == Phase.HANDSHAKE:
            hello = now >= self.next_hello
            if hello:
                self.next_hello = now + self.handshake_period
            return Tick(hello=hello, waiting=now - self.started > HANDSHAKE_WARNING)
        if self.phase == Phase.SETTLING:
            if now < self.settle_deadline:
                return Tick()
            self.phase = Phase.RUNNING
            if self.run_start is None:
                self.run_start = (now, steps)
            return Tick(steps=1)
        if self.phase == Phase.RUNNING:
            if now - self.awaiting_since > self.stall_timeout and active:
                self.phase = Phase.STALLED
                self.stalls += 1
                self.schedule.restart(now, steps)
                return Tick(stalled=True)
            return Tick()
        return Tick(steps=self.schedule.due(now, steps))

    def lag(self, now: float, steps: int) -> float:
        """Seconds behind wall time while stalled (stepping in real time); 0 in lockstep proper."""
        return self.schedule.lag(now, steps) if self.phase == Phase.STALLED else 0.0
