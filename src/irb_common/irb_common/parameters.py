"""Node parameters declared from one table: descriptions, units, ranges, choices, and the --help text."""

from __future__ import annotations

import difflib
import math
import os
from array import array
from collections.abc import Callable, Collection, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from irb_model.errors import InputError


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
        """None when `value` is acceptable, else the reason. An array may come as a list, a tuple or (a run-time
        change through rclpy) an array.array: each is checked item by item."""
        sequence = isinstance(value, list | tuple | array)
        values = list(value) if sequence else [value]
        if self.length is not None and sequence and len(values) != self.length:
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


def _float_override(node: Node, spec: ParamSpec) -> None:
    """Let an integer literal stand for a float parameter (`-p rate:=500` means 500.0), as YAML users expect."""
    overrides = node._parameter_overrides  # rclpy keeps the -p / --params-file values here until declared
    override = overrides.get(spec.name)
    if override is None or isinstance(spec.default, bool):
        return
    if isinstance(spec.default, float) and override.type_ == Parameter.Type.INTEGER:
        overrides[spec.name] = Parameter(spec.name, Parameter.Type.DOUBLE, float(override.value))
    elif (isinstance(spec.default, list | tuple) and spec.default and isinstance(spec.default[0], float)
          and override.type_ == Parameter.Type.INTEGER_ARRAY):
        overrides[spec.name] = Parameter(spec.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in override.value])


def unknown_parameters(nodes: Iterable[Node]) -> list[str]:
    """One line per start-up override that no node declares (a typo would otherwise be ignored silently),
    with the closest declared name. In a process of several nodes (irb_compose) a name counts as known when any
    of them declares it: rclpy hands a global `-p name:=value` to every node."""
    nodes = list(nodes)
    declared = sorted({name for node in nodes for name in node._parameters})
    problems = []
    for node in nodes:
        for name in node._parameter_overrides:
            if name in declared:
                continue
            close = difflib.get_close_matches(name, declared, n=1, cutoff=0.6)
            hint = f' (did you mean {close[0]}?)' if close else ' (--help lists the parameters)'
            problem = f'unknown parameter {name}{hint}'
            if problem not in problems:
                problems.append(problem)
    return problems


def refuse_parameters(node: Node, names: Iterable[str], reason: str) -> None:
    """InputError in one line when a start-up override (-p or a params file) sets one of `names`, parameters the
    node does not declare in this configuration (e.g. those of its other back-end); `reason` ends the line:
    "NAME applies REASON"."""
    refuse_given(node._parameter_overrides, names, reason)


def refuse_given(given: Collection[str], names: Iterable[str], reason: str) -> None:
    """refuse_parameters for the parameters `given` at start-up (a node's overrides, or a plain collection in a
    test): InputError "NAME applies REASON" naming those of `names`, in their order, that are given."""
    refused = [name for name in names if name in given]
    if refused:
        raise InputError(f'{", ".join(refused)} {"apply" if len(refused) > 1 else "applies"} {reason}')


def help_choices(args: Sequence[str]) -> dict[str, str]:
    """The NAME:=VALUE arguments of a --help call (bare, or after -p): `node --help robot:=irb140` asks for the
    parameters that apply with that value."""
    choices = {}
    for i, arg in enumerate(args):
        bare = ':=' in arg and not arg.startswith('-') and (i == 0 or args[i - 1] not in ('-r', '--remap'))
        if bare:
            name, value = arg.split(':=', 1)
            choices[name] = value
    return choices


def check_params_files(args: Sequence[str]) -> None:
    """InputError in one line when a --params-file is missing, not a regular file (a FIFO is never opened),
    unreadable or not a YAML mapping (rcl would raise a multi-line RCLError)."""
    for i, arg in enumerate(args):
        if arg != '--params-file':
            continue
        if i + 1 >= len(args):
            raise InputError('--params-file needs a file name')
        path = Path(args[i + 1])
        if path.exists() and not path.is_file():  # stat() only: opening a FIFO would block the start-up
            raise InputError(f'params file {path}: not a regular file (refused unopened)')
        try:
            data = yaml.safe_load(path.read_text())
        except OSError as error:
            raise InputError(f'params file {path}: {error.strerror}') from None
        except yaml.YAMLError as error:
            mark = getattr(error, 'problem_mark', None)
            where = f' at line {mark.line + 1}' if mark is not None else ''
            raise InputError(f'params file {path}: not valid YAML{where} ({getattr(error, "problem", error)})'
                             ) from None
        if not isinstance(data, dict) or not all(isinstance(v, dict) and 'ros__parameters' in v
                                                 for v in data.values()):
            raise InputError(f'params file {path}: expected sections `NODE: {{ros__parameters: {{...}}}}`')


def check_writable_file(path: str, name: str) -> None:
    """InputError in one line unless `path` ('' = off) can be created: its directory exists and is writable."""
    if not path:
        return
    target = Path(path).expanduser()
    folder = target.parent
    if target.is_dir():
        raise InputError(f'{name} = {path!r} is a directory, not a file')
    if not folder.is_dir():
        raise InputError(f'{name} = {path!r}: directory {str(folder)!r} does not exist')
    if not os.access(folder, os.W_OK) or (target.exists() and not os.access(target, os.W_OK)):
        raise InputError(f'{name} = {path!r} is not writable')


def refuse_sim_time(node: Node, reason: str) -> None:
    """For a node that is itself the clock (it publishes /clock): use_sim_time true would freeze its own timers.
    Refused at start-up (InputError) and at run time (the set_parameters answer gives `reason`)."""
    if node.get_parameter('use_sim_time').value:
        raise InputError(f'use_sim_time cannot be true: {reason}')

    def validate(changes: list[Parameter]) -> SetParametersResult:
        if any(change.name == 'use_sim_time' and change.value for change in changes):
            return SetParametersResult(successful=False, reason=f'use_sim_time cannot be true: {reason}')
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)  # runs before rclpy's TimeSource callback (added earlier)


def refusal(error: BaseException) -> str:
    """One line for a parameter change a callback failed on: the exception's type and its first line."""
    first = (str(error).strip().splitlines() or [''])[0]
    return f'{type(error).__name__}: {first}' if first else type(error).__name__


def declare_parameters(node: Node, specs: Sequence[ParamSpec],
                       on_change: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Declare every spec on `node`, check the start-up values, and return them by name.

    Raises InputError naming the parameter when a start-up value is out of range. Later changes are validated
    against the same specs; accepted ones are passed to `on_change` (name -> new value), which refuses a change
    by raising: a ValueError's message is the reason; any other exception (a library's RuntimeError, a bug) also
    refuses it, with its type and first line as the reason and an ERROR in the log. A change never ends the node.
    """
    by_name = {spec.name: spec for spec in specs}
    values: dict[str, Any] = {}
    for spec in specs:
        _float_override(node, spec)
        try:
            value = node.declare_parameter(spec.name, spec.default, _descriptor(spec)).value
        except Exception as error:  # rclpy raises several exception types for an out-of-range override
            raise InputError(f'parameter {spec.name}: {error}') from None
        problem = spec.check(value)
        if problem:
            raise InputError(problem)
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
            except Exception as error:  # noqa: BLE001 - the rule: any failure refuses the change, never ends the node
                reason = refusal(error)
                node.get_logger().error(f'parameter change refused: {reason}')
                return SetParametersResult(successful=False, reason=reason)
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
