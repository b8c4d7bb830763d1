"""Unit tests of the ROS-free checks the nodes rely on: command validation, parameter specs, -p formatting."""

from __future__ import annotations

import math

import pytest

from irb_common.parameters import ParamSpec, format_help
from irb_common.processes import ros_argument
from irb_sim.commands import CommandRejectedError, parse_effort_command


def test_effort_commands() -> None:
    assert parse_effort_command([1.5], ['joint_6']) == [1.5]
    for data, message in (([], 'expected 1'), ([1.0, 2.0], 'got 2'), ([math.nan], 'nan'), ([math.inf], 'inf')):
        with pytest.raises(CommandRejectedError, match=message):
            parse_effort_command(data, ['joint_6'])


def test_param_spec_checks() -> None:
    rate = ParamSpec('rate', 1000.0, 'rate', 'Hz', 1.0, 10000.0)
    assert rate.check(1.0) is None and rate.check(10000.0) is None
    assert 'outside' in rate.check(0.5) and 'finite' in rate.check(math.nan)
    mode = ParamSpec('mode', 'a', 'mode', choices=('a', 'b'))
    assert mode.check('b') is None and 'not one of' in mode.check('c')
    hold = ParamSpec('hold', [0.0] * 5, 'hold', 'rad', -1.0, 1.0, length=5)
    assert hold.check([0.5] * 5) is None
    assert 'needs 5' in hold.check([0.0] * 4) and 'outside' in hold.check([0.0] * 4 + [2.0])
    text = format_help('irb_sim', 'sim_node', 'Summary.', [rate, mode, hold])
    assert 'ros2 run irb_sim sim_node' in text and '[1, 10000]' in text and 'a | b' in text


def test_ros_argument_formatting() -> None:
    assert ros_argument(True) == 'true'
    assert ros_argument(0.1) == '0.1'
    assert ros_argument(['joint_6']) == '[joint_6]'
    assert ros_argument([0.0, 1.5]) == '[0.0,1.5]'
    assert ros_argument('') == "''"
