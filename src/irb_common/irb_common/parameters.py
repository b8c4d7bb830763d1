"""Node parameters declared from one table: descriptions, units, ranges, choices, and the --help text."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter. `low`/`high` bound numbers (enforced by rclpy for scalars, by a validator for
    arrays); `choices` restricts strings; `length` fixes an array's size; `read_only` ones are set at start-up
    (with -p name:=value or --params-file)."""

    name: str
    default: Any
    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    length: int | None = None
    read_only: bool = True

    def range_text(self) -> str:
        if self.choices:
            return ' | '.join(self.choices)
        if self.low is not None or self.high is not None:
            low = '-inf' if self.low is None else f'{self.low:g}'
            high = 'inf' if self.high is None else f'{self.high:g}'
            return f'[{low}, {high}]'
        return ''

    def check(self, value: Any) -> str | None:
        """None when `value` is acceptable, else the reason."""
        values = list(value) if isinstance(value, list | tuple) else [value]
        if self.length is not None and isinstance(value, list | tuple) and len(values) != self.length:
            return f'{self.name} needs {self.length} values, got {len(values)}'
        for item in values:
            if isinstance(item, float) and not math.isfinite(item):
                return f'{self.name} must be finite, got {item!r}'
            numeric = isinstance(item, int | float) and not isinstance(item, bool)
            if numeric and ((self.low is not None and item < self.low) or (self.high is not None and item > self.high)):
                return f'{self.name} = {item!r} is outside {self.range_text()}'
            if self.choices and item not in self.choices:
                return f'{self.name} = {item!r} is not one of {self.range_text()}'
        return None


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    unit = f' [{spec.unit}]' if spec.unit else ''
    descriptor = ParameterDescriptor(description=spec.description + unit, read_only=spec.read_only)
    constraints = spec.range_text()
    if constraints:
        descriptor.additional_constraints = constraints
    scalar = not isinstance(spec.default, list | tuple)
    if scalar and isinstance(spec.default, float) and (spec.low is not None and spec.high is not None):
        descriptor.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                              to_value=float(spec.high), step=0.0)]
    elif scalar and isinstance(spec.default, int) and not isinstance(spec.default, bool) and (
            spec.low is not None and spec.high is not None):
        descriptor.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    return descriptor


def declare_parameters(node: Node, specs: Sequence[ParamSpec],
                       on_change: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Declare every spec on `node`, check the start-up values, and return them by name.

    Raises ValueError naming the parameter when a start-up value is out of range. Later changes are validated
    against the same specs; accepted ones are passed to `on_change` (name -> new value).
    """
    by_name = {spec.name: spec for spec in specs}
    values: dict[str, Any] = {}
    for spec in specs:
        try:
            value = node.declare_parameter(spec.name, spec.default, _descriptor(spec)).value
        except Exception as error:  # rclpy raises several exception types for an out-of-range override
            raise ValueError(f'parameter {spec.name}: {error}') from None
        problem = spec.check(value)
        if problem:
            raise ValueError(problem)
        values[spec.name] = list(value) if isinstance(value, list | tuple) else value

    def validate(changes: list[Parameter]) -> SetParametersResult:
        for change in changes:
            spec = by_name.get(change.name)
            if spec is None:
                continue
            problem = spec.check(change.value)
            if problem:
                return SetParametersResult(successful=False, reason=problem)
        if on_change is not None:
            try:
                on_change({c.name: c.value for c in changes if c.name in by_name})
            except ValueError as error:  # the node found the combination inconsistent
                return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)
    return values


def format_help(package: str, executable: str, summary: str, specs: Sequence[ParamSpec], extra: str = '') -> str:
    """The --help text: usage, what the node does, and the parameter table."""
    lines = [f'usage: ros2 run {package} {executable} [--ros-args -p NAME:=VALUE ... --params-file FILE]',
             f'       {executable} [--help] [--ros-args ...]', '', summary.strip(), '', 'parameters:']
    width = max(len(s.name) for s in specs) + 2
    for spec in specs:
        unit = f' [{spec.unit}]' if spec.unit else ''
        flags = '' if spec.read_only else ' (changeable at run time)'
        lines.append(f'  {spec.name:<{width}}{spec.description}{unit}{flags}')
        details = f'default {spec.default!r}'
        if spec.range_text():
            details += f'; range {spec.range_text()}'
        lines.append(f'  {"":<{width}}{details}')
    if extra:
        lines += ['', extra.strip()]
    return '\n'.join(lines) + '\n'
