"""irb_sim.pacing in process: the real-time schedule and the lockstep handshake, on an injected wall clock.

Times are chosen half a step off the step grid (e.g. 0.0105 s at 1 kHz) wherever a count is floored, and the
handshake times are binary fractions (a period of 0.125 s, a settle time of 0.25 s), so that the rules' numbers,
not the rounding of a float on a boundary, are what the asserts compare.
"""

from __future__ import annotations

import math

import pytest

from irb_sim.pacing import (
    HANDSHAKE_WARNING,
    MAX_CATCHUP_TIME,
    SETTLE_LIMIT,
    Answer,
    Lockstep,
    Phase,
    RealTimeSchedule,
    Tick,
)

RATE = 1000.0  # Hz
DT = 1.0 / RATE


def run(schedule: RealTimeSchedule, times: list[float], steps: int = 0) -> list[int]:
    """Call `due` at each wall time and take the steps it says; the counts per call."""
    taken = []
    for now in times:
        due = schedule.due(now, steps)
        steps += due
        taken.append(due)
    return taken


def started(now: float = 0.0) -> RealTimeSchedule:
    schedule = RealTimeSchedule(RATE)
    schedule.restart(now, 0)
    return schedule


def test_real_time_takes_one_step_per_period_and_none_ahead() -> None:
    schedule = started()
    # Ticks every 1 ms (at the middle of each step period): one step each, never ahead of wall time.
    assert run(schedule, [(k + 0.5) * DT for k in range(100)]) == [0] + [1] * 99
    # A late tick takes the steps that fell due meanwhile: floor((now - t0) rate) in all.
    assert run(schedule, [0.1055], steps=99) == [6]
    assert schedule.overruns == 0


def test_a_pause_within_the_catch_up_limit_is_caught_up_as_a_burst() -> None:
    schedule = started()
    assert run(schedule, [0.0105]) == [10]
    # A 0.3 s pause at 1 kHz: 300 steps due, all taken at once; nothing is skipped, no overrun.
    assert run(schedule, [0.0105 + 0.3], steps=10) == [300]
    assert schedule.overruns == 0
    assert schedule.lag(0.0105 + 0.3, 310) == pytest.approx(0.5 * DT)  # the half step not due yet


def test_a_longer_pause_is_skipped_and_counted_as_one_overrun() -> None:
    schedule = started()
    assert run(schedule, [0.0105]) == [10]
    # 0.7 s: 700 steps due > MAX_CATCHUP_TIME rate = 500: skipped; one step now, the schedule restarts here.
    assert MAX_CATCHUP_TIME * RATE == 500
    assert run(schedule, [0.7105], steps=10) == [1]
    assert schedule.overruns == 1
    assert schedule.origin == (0.7105, 10)
    # From the restart on: floor((now - 0.7105) rate) steps are due in all, the one taken at the restart included.
    assert run(schedule, [0.7105 + 0.0205], steps=11) == [19]
    assert run(schedule, [0.7105 + 0.5205], steps=30) == [500]  # exactly the limit: caught up, no overrun
    assert schedule.overruns == 1


def test_the_catch_up_limit_is_at_least_one_step() -> None:
    schedule = RealTimeSchedule(1.0)  # 1 Hz: MAX_CATCHUP_TIME rate = 0.5 steps, the limit stays 1 step
    assert schedule.limit == 1.0
    schedule.restart(0.0, 0)
    assert run(schedule, [1.5]) == [1] and schedule.overruns == 0
    assert run(schedule, [4.5], steps=1) == [1] and schedule.overruns == 1  # 3 steps due > 1


def test_lag_is_the_steps_due_and_not_taken() -> None:
    schedule = RealTimeSchedule(RATE)
    assert schedule.lag(5.0, 0) == 0.0  # not started: start-up is not lateness
    schedule.restart(1.0, 0)
    assert schedule.lag(1.0125, 10) == pytest.approx(2.5 * DT)
    assert schedule.lag(1.0125, 20) == 0.0  # ahead is never reported as negative lag


def lockstep(now: float = 0.0) -> Lockstep:
    return Lockstep(RATE, handshake_period=0.125, settle=0.25, stall_timeout=1.0, now=now)


def test_handshake_republishes_the_initial_state_every_period_until_a_valid_command() -> None:
    pacer = lockstep()
    hellos = [now for now in (0.0, 0.0625, 0.12, 0.125, 0.2, 0.25, 0.4) if pacer.tick(now, 0).hello]
    assert hellos == [0.0, 0.125, 0.25, 0.4]  # the first tick, then each tick at least a period after the last
    assert pacer.command(0.4, valid=False) == Answer.NOTHING  # a rejected command answers nothing yet
    assert pacer.phase == Phase.HANDSHAKE and pacer.tick(0.5, 0).steps == 0
    assert not pacer.tick(HANDSHAKE_WARNING, 0).waiting
    assert pacer.tick(HANDSHAKE_WARNING + 0.01, 0).waiting  # no controller for 10 s: the node warns


def test_handshake_ends_after_the_settle_time_of_quiet_with_one_step() -> None:
    pacer = lockstep()
    assert pacer.command(1.0, valid=True) == Answer.NOTHING
    assert pacer.phase == Phase.SETTLING
    assert pacer.tick(1.24, 0) == Tick()  # 0.24 s of quiet: still settling
    assert pacer.command(1.125, valid=True) == Answer.NOTHING  # a duplicate answer: quiet from 1.125 s on
    assert pacer.tick(1.3, 0) == Tick()
    assert pacer.command(1.32, valid=False) == Answer.NOTHING  # a rejected one does not extend the settling
    tick = pacer.tick(1.375, 0)  # 0.25 s after the last valid command
    assert tick == Tick(steps=1) and pacer.phase == Phase.RUNNING
    assert pacer.run_start == (1.375, 0)


def test_settling_ends_at_the_limit_even_if_answers_keep_coming() -> None:
    pacer = lockstep()
    pacer.command(1.0, valid=True)
    limit = 1.0 + SETTLE_LIMIT * 0.25
    for k in range(1, 30):  # a valid command every 0.125 s would keep it settling forever
        now = 1.0 + 0.125 * k
        if now >= limit:
            break
        pacer.command(now, valid=True)
        assert pacer.tick(now, 0).steps == 0
    assert pacer.settle_deadline == limit
    assert pacer.tick(limit, 0).steps == 1 and pacer.phase == Phase.RUNNING


def test_running_every_solicited_command_is_one_step() -> None:
    pacer = lockstep()
    pacer.command(1.0, valid=True)
    pacer.tick(1.25, 0)
    assert pacer.command(1.3, valid=True) == Answer.STEP
    assert pacer.command(1.4, valid=False) == Answer.STEP  # a rejected command still answers the state
    assert pacer.tick(1.5, 3).steps == 0  # the timer never steps in lockstep proper
    assert pacer.lag(1.5, 3) == 0.0


def running(awaiting_since: float) -> Lockstep:
    pacer = lockstep()
    pacer.command(1.0, valid=True)
    pacer.tick(1.25, 0)
    pacer.published(awaiting_since)
    return pacer


def test_a_stall_begins_after_exactly_the_timeout_and_steps_on_in_real_time() -> None:
    pacer = running(awaiting_since=5.0)
    assert pacer.tick(6.0, 100) == Tick()  # exactly the timeout: not yet (more than it)
    assert pacer.phase == Phase.RUNNING
    assert pacer.tick(6.0, 100, active=False).steps == 0 and pacer.phase == Phase.RUNNING  # finished: no stall
    tick = pacer.tick(6.001, 100)
    assert tick.stalled and tick.steps == 0 and pacer.phase == Phase.STALLED and pacer.stalls == 1
    # Stalled: the real-time schedule from the stall on (the node applies the watchdog's zero torque).
    assert pacer.tick(6.001 + 0.0205, 100).steps == 20
    assert pacer.lag(6.001 + 0.0255, 120) == pytest.approx(5.5 * DT)
    assert pacer.tick(6.001 + 0.7205, 120).steps == 1 and pacer.schedule.overruns == 1  # 0.7 s behind: skipped


def test_after_a_stall_a_valid_command_settles_before_lockstep_resumes() -> None:
    pacer = running(awaiting_since=5.0)
    pacer.tick(6.5, 10)
    assert pacer.phase == Phase.STALLED
    assert pacer.command(7.0, valid=False) == Answer.NOTHING and pacer.phase == Phase.STALLED
    assert pacer.command(7.0, valid=True) == Answer.RESUMED and pacer.phase == Phase.SETTLING
    assert pacer.lag(7.125, 10) == 0.0  # no longer stepping in real time
    assert pacer.tick(7.25, 10).steps == 1 and pacer.phase == Phase.RUNNING
    assert pacer.run_start == (1.25, 0)  # the run began after the start-up handshake, not at the resume
    pacer.published(7.25)
    assert not pacer.tick(8.25, 11).stalled and pacer.tick(8.26, 11).stalled and pacer.stalls == 2


def test_the_schedule_of_a_lockstep_is_unused_until_a_stall() -> None:
    pacer = lockstep()
    assert pacer.schedule.origin is None and pacer.lag(100.0, 0) == 0.0
    assert pacer.awaiting_since == math.inf  # nothing published yet: no stall can be timed
