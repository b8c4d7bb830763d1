"""Checks on effort commands (std_msgs/Float64MultiArray, ros2_control effort forward-controller convention)."""

from __future__ import annotations

import math
from collections.abc import Sequence


class CommandRejectedError(ValueError):
    """A command that must not reach the plant; the message says why."""


def parse_effort_command(data: Sequence[float], joints: Sequence[str]) -> list[float]:
    """The efforts [N m] in `joints` order, or CommandRejectedError for a wrong size or a non-finite element."""
    if len(data) != len(joints):
        raise CommandRejectedError(f'expected {len(joints)} efforts for {list(joints)}, got {len(data)}')
    values = [float(x) for x in data]
    for joint, value in zip(joints, values, strict=True):
        if not math.isfinite(value):
            raise CommandRejectedError(f'effort for {joint} is {value!r}')
    return values
