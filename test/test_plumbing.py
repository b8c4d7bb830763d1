"""Unit tests of the ROS-free checks the nodes rely on: parameter specs, -p formatting (commands: test_hardware)."""

from __future__ import annotations

import math

from irb_common.parameters import ParamSpec, format_help
from irb_common.processes import ros_argument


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
