"""The command guard every robot interface shares (irb_common.hardware), ROS-free: declared command modes, the
checks, the watchdog's safe command and the final command, for the simulator (effort) and the EGM session
(position with a speed reference)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from irb_common.hardware import CommandGuard, CommandMode, CommandRejectedError, Hardware, JointLimits
from irb_driver.session import EgmSession, SessionLimits
from irb_model import Joint6SimConfig, build_joint6_simulator, load_joint6_params
from irb_model.robots import load_robot
from irb_sim.robots import ArmRobot, Joint6Robot

EFFORT, POSITION, VELOCITY = CommandMode.EFFORT, CommandMode.POSITION, CommandMode.VELOCITY
TIMEOUT = 0.1


@dataclass
class _Interface:
    command_modes: tuple[CommandMode, ...]
    joints: tuple[str, ...] = ('joint_5', 'joint_6')
    limits: JointLimits = field(default_factory=lambda: JointLimits(np.array([-1.0, -2.0]), np.array([1.0, 2.0]),
                                                                    np.array([0.5, 3.0])))


def test_effort_commands_checked_and_zeroed_by_the_watchdog() -> None:
    guard = CommandGuard(_Interface((EFFORT,)), TIMEOUT)
    assert not guard.command(0.0).fresh and np.array_equal(guard.command(0.0).effort, [0.0, 0.0])
    guard.submit({EFFORT: [1.5, -2.0]}, 0.0)
    for data, message in (([], 'expected 2 effort values'), ([1.0], 'got 1'), ([math.nan, 0.0], 'joint_5 is nan'),
                          ([0.0, math.inf], 'joint_6 is inf')):
        with pytest.raises(CommandRejectedError, match=message):
            guard.submit({EFFORT: data}, 0.05)
    assert guard.stats.rejected == 4 and guard.stats.last_rejection.endswith('is inf')
    command = guard.command(TIMEOUT)  # the previous command in force up to timeout after it arrived
    assert command.fresh and np.array_equal(command.effort, [1.5, -2.0]) and command.position is None
    stale = guard.command(TIMEOUT + 1e-9)
    assert not stale.fresh and not np.any(stale.effort) and guard.holding
    assert not guard.command(0.0).fresh, 'a stale command does not come back'
    assert guard.stats.safe_cycles == 4
    with pytest.raises(CommandRejectedError, match='position commands cannot be executed here: this hardware '
                                                   'executes effort$'):
        guard.submit({POSITION: [0.0, 0.0], EFFORT: [0.0, 0.0]}, 0.2)
    guard.submit({EFFORT: [3.0, 4.0]}, 0.2)
    assert guard.command(0.25).fresh
    guard.stop()  # the final command: zero for good, whatever arrives after
    guard.submit({EFFORT: [3.0, 4.0]}, 0.3)
    assert not guard.command(0.3).fresh and not np.any(guard.command(0.3).effort)


def test_position_commands_refuse_effort_check_limits_and_hold_where_they_went_stale() -> None:
    guard = CommandGuard(_Interface((POSITION, VELOCITY)), TIMEOUT)
    with pytest.raises(CommandRejectedError, match='effort commands cannot be executed here: this hardware '
                                                   'executes position and velocity'):
        guard.submit({EFFORT: [1.0, 1.0]}, 0.0)
    with pytest.raises(CommandRejectedError, match='expected 2 position values'):
        guard.submit({VELOCITY: [0.1, 0.1]}, 0.0)  # position is required, the speed reference is not
    for positions, speeds, message in (([1.01, 0.0], None, r'joint_5 at 1.01 rad outside the working range \[-1, 1\]'),
                                       ([0.0, -2.5], None, 'joint_6 at -2.5 rad'),
                                       ([0.0, 0.0], [0.0, -3.01], 'joint_6 speed -3.01 rad/s above its limit 3'),
                                       ([0.0, 0.0], [0.6, 0.0], 'joint_5 speed 0.6'),
                                       ([0.0, 0.0], [0.0], 'expected 2 velocity values')):
        with pytest.raises(CommandRejectedError, match=message):
            guard.submit({POSITION: positions, VELOCITY: speeds}, 0.0)
    guard.submit({POSITION: [1.0, -2.0]}, 0.0)  # on the limits: accepted; no speed given: zero
    command = guard.command(0.05, positions=[9.0, 9.0])
    assert command.fresh and np.array_equal(command.position, [1.0, -2.0]) and np.array_equal(command.velocity, [0, 0])
    assert command.effort is None
    with pytest.raises(ValueError, match='needs the joint positions'):
        guard.command(0.2)
    held = guard.command(0.2, positions=[0.3, 0.4])
    assert not held.fresh and np.array_equal(held.position, [0.3, 0.4]) and not np.any(held.velocity)
    assert np.array_equal(guard.command(0.3, positions=[0.5, 0.6]).position, [0.3, 0.4]), 'latched where it went stale'
    guard.submit({POSITION: [0.1, 0.2], VELOCITY: [0.5, -3.0]}, 0.3)
    assert np.array_equal(guard.command(0.35, positions=[0.5, 0.6]).velocity, [0.5, -3.0])
    guard.reset()  # a session restart: no command, no hold
    assert np.array_equal(guard.command(0.35, positions=[0.7, 0.8]).position, [0.7, 0.8])


def test_after_stop_only_the_safe_command_whatever_arrives() -> None:
    """Rule 4 on position hardware: stop() holds where the joints were at that moment for good; a command
    submitted after it is checked and counted but never takes effect; require_mode checks a mode alone."""
    guard = CommandGuard(_Interface((POSITION, VELOCITY)), TIMEOUT)
    guard.submit({POSITION: [0.1, 0.2], VELOCITY: [0.3, 0.4]}, 0.0)
    guard.stop()
    assert guard.holding
    held = guard.command(0.01, positions=[0.5, 0.6])
    assert not held.fresh and np.array_equal(held.position, [0.5, 0.6]) and not np.any(held.velocity)
    guard.submit({POSITION: [0.0, 0.0]}, 0.02)
    assert guard.stats.accepted == 2 and guard.holding
    assert np.array_equal(guard.command(0.02, positions=[0.9, 0.9]).position, [0.5, 0.6])
    with pytest.raises(CommandRejectedError):
        guard.submit({POSITION: [math.nan, 0.0]}, 0.03)
    guard.require_mode(POSITION)
    with pytest.raises(CommandRejectedError, match='effort commands cannot be executed here'):
        guard.require_mode(EFFORT)
    assert guard.stats.rejected == 1, 'require_mode counts nothing'


def test_bad_guards_and_limits_are_refused() -> None:
    with pytest.raises(ValueError, match='lower < upper'):
        JointLimits(np.array([1.0]), np.array([1.0]), np.array([1.0]))
    with pytest.raises(ValueError, match='one lower'):
        JointLimits(np.array([0.0, 0.0]), np.array([1.0]), np.array([1.0]))
    with pytest.raises(ValueError, match='timeout'):
        CommandGuard(_Interface((EFFORT,)), 0.0)
    with pytest.raises(ValueError, match='at least one'):
        CommandGuard(_Interface(()), TIMEOUT)
    with pytest.raises(ValueError, match='2 joint limits for 1 joints'):
        CommandGuard(_Interface((EFFORT,), joints=('joint_6',)), TIMEOUT)


def test_the_simulator_and_the_egm_session_are_the_two_implementations() -> None:
    """Both declare their modes and the limits of the joints they command (the arm's from its description);
    the guard refuses each what the other executes."""
    arm = load_robot('irb140')
    robot = ArmRobot(arm, ('joint_2', 'joint_6'), 1e-3)
    session = EgmSession(SessionLimits(arm.limits['lower'], arm.limits['upper'], arm.limits['velocity']),
                         arm.joint_names)
    joint6 = Joint6Robot(build_joint6_simulator(Joint6SimConfig(params=load_joint6_params())), [0.0] * 5)
    for hardware in (robot, session, joint6):
        assert isinstance(hardware, Hardware)
    assert robot.command_modes == joint6.command_modes == (EFFORT,)
    assert session.command_modes == (POSITION, VELOCITY)
    assert np.array_equal(robot.limits.upper, arm.limits['upper'][[1, 5]])
    assert np.array_equal(robot.limits.velocity, arm.limits['velocity'][[1, 5]])
    with pytest.raises(CommandRejectedError, match='executes effort'):
        CommandGuard(robot, TIMEOUT).submit({POSITION: [0.0, 0.0]}, 0.0)
    with pytest.raises(CommandRejectedError, match='executes position and velocity'):
        session.guard.submit({EFFORT: [0.0] * 6}, 0.0)
