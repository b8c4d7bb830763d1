"""irb-bag import: joint logs in CSV files into run bags (/joint_states of every joint, joint side). ROS-free.

Two forms (docs/bags.md):

- standard: one file with a header row: `time` [s], then `q_<joint>` [rad] for every joint, optionally
  `qd_<joint>` [rad/s] for every joint, and `tau_<joint>` [N m] (joint-side torque) for every joint
  (`joint_csv`). Column names are matched case-insensitively; the joint names come from `joints` (default the
  order of the q_ columns, spelled as in the header).
- motor side, as the Stäubli TX40 logs of data/tx40 are: two files (positions, torques) with a header naming
  the robot's joints (`Joint_1` matches `joint_1`), no time column, motor angles [rad] and motor torques [N m],
  sampled at a known rate (`motor_csv`). With the robot's transmission T = diag(gear_ratio) @ coupling (motor
  angle = T q, irb_model.arm.Drives): q = T^-1 qm + offsets and tau = T^T taum (the power balance
  taum . qmd = tau . qd).

Every error is a `CsvError` (a BagError): one line naming the file and, for a bad cell, the data row (1-based,
the first row after the header) and column. Parsing uses the csv module and numpy.

Time. The bag's header stamps are builtin_interfaces/Time (int32 sec, uint32 nanosec): a time must lie in
[0, 2^31) s (`MAX_STAMP_NS`). The `time` column's text is read exactly into whole nanoseconds (decimal, sub-ns
digits rounded half to even), not through float64, whose steps near 2^31 s are 0.24 us: every time that fits
is stamped exactly. A log sampled slower than MIN_RATE (10 Hz: a median step > 0.1 s) or with times that do
not fit is refused, with the likely cause when the times look like ms, us or ns (a median step of 1 at 1 kHz
is a log in ms); the motor-side --rate likewise must be MIN_RATE..MAX_RATE Hz (the upper end: samples 1 ns
apart, the stamps' resolution).
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from irb_bags.cdr import MAX_STAMP_NS
from irb_bags.errors import BagError
from irb_bags.offline import write_arm_bag
from irb_bags.resample import timing
from irb_model.errors import InputError

_NS = 1_000_000_000
MIN_RATE = 10.0  # Hz: the slowest joint log imported (a robot's drives log at 250 Hz - 5 kHz; slower is a unit slip)
MAX_RATE = 1e9  # Hz: motor-side samples 1 ns apart, the header stamps' resolution
_UNITS = (('ms', 1e3), ('us', 1e6), ('ns', 1e9))
TIME = 'time'
PREFIXES = ('qd_', 'tau_', 'q_')  # longest first: 'qd_x' is not 'q_' + 'd_x'
_PI_VALUE = re.compile(r'^([+-]?)(?:(\d+(?:\.\d*)?|\.\d+)\s*\*\s*)?pi(?:\s*/\s*(\d+(?:\.\d*)?|\.\d+))?$')


class CsvError(BagError):
    """A CSV file cannot be imported; str() is one line naming the file (and the data row of a bad cell)."""


@dataclass(frozen=True)
class Table:
    """A CSV file's header (stripped cells) and its data rows as floats (rows x columns), all finite."""

    path: Path
    header: tuple[str, ...]
    data: np.ndarray
    cells: tuple[list[str], ...] = ()  # the data rows' text

    def column(self, name: str) -> int:
        """Index of the column called `name`, case-insensitively (CsvError if none)."""
        keys = [cell.lower() for cell in self.header]
        if name.lower() not in keys:
            raise CsvError(f'{self.path}: no column {name} (columns: {", ".join(self.header)})')
        return keys.index(name.lower())


def _cell_error(path: Path, row: int, header: Sequence[str], column: int, what: str) -> CsvError:
    return CsvError(f'{path}: data row {row + 1} (line {row + 2}), column {header[column]}: {what}')


def csv_rows(path: Path) -> list[list[str]]:
    """The rows of a CSV file (CsvError, one line, when it is missing or unreadable)."""
    try:
        with path.open(newline='', encoding='utf-8-sig') as stream:
            return list(csv.reader(stream))
    except FileNotFoundError:
        raise CsvError(f'{path}: no such file') from None
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise CsvError(f'{path}: cannot be read as CSV ({" ".join(str(error).split())})') from None


def read_table(path: str | Path) -> Table:
    """A CSV file with a header row and numeric data rows; CsvError (file, data row, column) for a missing or
    empty file, a repeated or empty column name, a row with another number of cells than the header, an empty
    row, a cell that is not a number or not finite, and fewer than 2 data rows."""
    path = Path(path)
    rows = csv_rows(path)
    while rows and not any(cell.strip() for cell in rows[-1]):
        rows.pop()  # trailing empty lines
    if not rows:
        raise CsvError(f'{path}: empty, expected a header row and data rows')
    header, body = tuple(cell.strip() for cell in rows[0]), rows[1:]
    if not all(header):
        raise CsvError(f'{path}: the header row has an empty column name (header: {",".join(header)})')
    seen = [cell.lower() for cell in header]
    repeated = next((cell for k, cell in enumerate(header) if seen.index(cell.lower()) != k), None)
    if repeated is not None:
        raise CsvError(f'{path}: column {repeated} appears twice in the header')
    for k, row in enumerate(body):
        if len(row) != len(header):
            cells = f'has {len(row)} cells, the header {len(header)}' if any(c.strip() for c in row) else 'is empty'
            raise CsvError(f'{path}: data row {k + 1} (line {k + 2}) {cells}')
    if len(body) < 2:
        raise CsvError(f'{path}: {len(body)} data row(s), a run needs at least 2')
    try:
        data = np.array(body, dtype=np.float64)
    except ValueError:
        data = None
    if data is None:  # find the first cell that is not a number
        for k, row in enumerate(body):
            for column, cell in enumerate(row):
                try:
                    float(cell)
                except ValueError:
                    raise _cell_error(path, k, header, column, f'{cell.strip()!r} is not a number') from None
    bad = np.argwhere(~np.isfinite(data))
    if len(bad):
        k, column = (int(i) for i in bad[0])
        raise _cell_error(path, k, header, column, f'{body[k][column].strip()} is not a finite number')
    return Table(path, header, data, tuple(body))


@dataclass(frozen=True)
class JointSamples:
    """Joint-side samples ready for a bag: t [s] (N), q [rad], qd [rad/s] or None, effort [N m] (N x n) of the
    joints `joint_names`; `origin` says where they came from, in words."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None
    effort: np.ndarray
    joint_names: tuple[str, ...]
    origin: str
    stamps_ns: np.ndarray | None = None  # exact stamps (int64 ns) when known; else round(t * 1e9)

    @property
    def rate(self) -> float:
        """The sampling rate [Hz] from the median step."""
        return float(1.0 / np.median(np.diff(self.t)))

    def write(self, out: str | Path) -> Path:
        """The bag (write_arm_bag: /joint_states, qd None as an empty velocity field)."""
        return write_arm_bag(out, self.t, self.q, self.qd, self.effort, self.joint_names, self.stamps_ns)

    def summary(self, out: str | Path) -> str:
        """One line: samples, joints, duration, rate, velocities, origin and the output."""
        names = self.joint_names
        listed = ', '.join(names) if len(names) <= 3 else f'{names[0]} .. {names[-1]}'
        found = timing(self.t)
        stamps = found.summary() if found.uniform else found.summary().replace(
            'resampled onto a uniform grid: ', 'stamps kept as logged (irb-identify resamples them): ')
        return (f'imported {len(self.t)} samples of {len(names)} joints ({listed}), {self.t[-1] - self.t[0]:.4f} s '
                f'at {self.rate:.6g} Hz, {"with" if self.qd is not None else "no"} velocities, {self.origin}: {out}; '
                f'{stamps}')


def exact_ns(text: str) -> int:
    """A decimal number of seconds as whole nanoseconds, exactly (sub-ns digits rounded half to even)."""
    try:
        return int(Decimal(text.strip()).scaleb(9).to_integral_value(ROUND_HALF_EVEN))
    except (InvalidOperation, ValueError, OverflowError):
        raise InputError(f'{text.strip()!r} is not a finite number') from None


def unit_hint(t: np.ndarray) -> str:
    """The likely cause of times too large or too sparse for seconds: '; the time column looks like ms
    (median step 1, ...)', when read as seconds the log is slower than MIN_RATE and dividing by 1e3, 1e6 or 1e9
    gives one that fits at >= MIN_RATE; else '' (a log in seconds at a plausible rate is not in ms)."""
    step = float(np.median(np.diff(t)))
    if not step > 1.0 / MIN_RATE:
        return ''
    for unit, factor in _UNITS:
        if t[-1] / factor * _NS <= MAX_STAMP_NS and factor / step >= MIN_RATE:
            return (f'; the time column looks like {unit}: median step {step:g}, last {float(t[-1]):.6g} '
                    f'(seconds are expected: divide by {factor:g})')
    return ''


def _time_column(table: Table) -> tuple[np.ndarray, np.ndarray]:
    """The `time` column [s] and its exact stamps [ns] (module docstring): >= 0, each a header stamp (< 2^31 s),
    rising by 1 ns at least, median step <= 1 / MIN_RATE; else CsvError with the row (and the likely unit)."""
    column = table.column(TIME)
    t = table.data[:, column]
    if t[0] < 0.0:
        raise _cell_error(table.path, 0, table.header, column, f'time {float(t[0])!r} s is negative (bag stamps '
                          'are >= 0)')
    exact = [exact_ns(row[column]) for row in table.cells]
    late = next((k for k, stamp in enumerate(exact) if stamp > MAX_STAMP_NS), None)
    if late is not None:
        raise _cell_error(table.path, late, table.header, column, f'time {table.cells[late][column].strip()} s does '
                          f'not fit a header stamp (builtin_interfaces/Time: int32 sec, below 2^31 = {2**31} s)'
                          + unit_hint(t))
    stamps = np.array(exact, dtype=np.int64)
    back = np.flatnonzero(np.diff(stamps) <= 0)
    if len(back):
        k = int(back[0]) + 1
        raise _cell_error(table.path, k, table.header, column, f'time {float(t[k])!r} s is not after the previous '
                          f'row\'s {float(t[k - 1])!r} s (the time must rise, by 1 ns at least)')
    step = float(np.median(np.diff(stamps))) / _NS
    if step > 1.0 / MIN_RATE:
        raise CsvError(f'{table.path}: column {table.header[column]}: median step {step:g} s, a joint log sampled '
                       f'below {MIN_RATE:g} Hz' + (unit_hint(t) or ' (seconds are expected)'))
    return t, stamps


def joint_csv(path: str | Path, joints: Sequence[str] | None = None) -> JointSamples:
    """The standard form: `time`, `q_<joint>` of every joint, `qd_<joint>` of every joint or none, `tau_<joint>`
    of every joint. `joints` picks and orders them (default: every q_ column, in order); columns of other
    joints are then ignored. CsvError for a missing or unknown column and every bad cell (read_table)."""
    table = read_table(path)
    kinds: dict[str, dict[str, int]] = {prefix: {} for prefix in PREFIXES}
    spelled: list[str] = []
    for column, name in enumerate(table.header):
        if name.lower() == TIME:
            continue
        prefix = next((p for p in PREFIXES if name.lower().startswith(p) and len(name) > len(p)), None)
        if prefix is None:
            raise CsvError(f'{table.path}: column {name} is none of {TIME}, q_<joint>, qd_<joint>, tau_<joint>')
        kinds[prefix][name[len(prefix):].lower()] = column
        if prefix == 'q_':
            spelled.append(name[len(prefix):])
    names = tuple(joints) if joints is not None else tuple(spelled)
    if not names:
        raise CsvError(f'{table.path}: no q_<joint> column (columns: {", ".join(table.header)})')
    if len({name.lower() for name in names}) != len(names):
        raise CsvError(f'{table.path}: the joints {", ".join(names)} name one twice')
    keys = [name.lower() for name in names]
    t, stamps = _time_column(table)
    columns = {}
    for prefix in ('q_', 'qd_', 'tau_'):
        present = [name for name, key in zip(names, keys, strict=True) if key in kinds[prefix]]
        if prefix == 'qd_' and not present:
            continue
        missing = [name for name, key in zip(names, keys, strict=True) if key not in kinds[prefix]]
        if missing:
            raise CsvError(f'{table.path}: no column {", ".join(prefix + name for name in missing)}'
                           + (' (qd_ columns are optional, but for every joint or none)' if prefix == 'qd_' else ''))
        columns[prefix] = table.data[:, [kinds[prefix][key] for key in keys]]
    return JointSamples(t, columns['q_'], columns.get('qd_'), columns['tau_'], names, f'from {table.path}', stamps)


def parse_offsets(text: str) -> np.ndarray:
    """Comma-separated angles [rad]: numbers or multiples of pi ('pi/2', '-pi/2', '2*pi', '-0.5*pi')."""
    values = []
    for token in (part.strip() for part in text.split(',')):
        match = _PI_VALUE.match(token.lower())
        try:
            value = float(token) if match is None else (
                (-1.0 if match[1] == '-' else 1.0) * float(match[2] or 1.0) * math.pi / float(match[3] or 1.0))
        except (ValueError, ZeroDivisionError):
            raise CsvError(f'offsets {text!r}: {token!r} is not an angle (a number or a multiple of pi)') from None
        if not math.isfinite(value):
            raise CsvError(f'offsets {text!r}: {token!r} is not finite')
        values.append(value)
    return np.array(values)


def motor_to_joint(qm: np.ndarray, taum: np.ndarray, transmission: np.ndarray,
                   offsets: Sequence[float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles and torques (N x n) from motor angles and motor torques (N x n) through the transmission T
    (motor angle = T q): q = T^-1 qm + offsets [rad], tau = T^T taum (power balance). CsvError when T is not
    invertible (finite, condition number below 1 / machine epsilon)."""
    transmission = np.asarray(transmission, dtype=np.float64)
    if not np.all(np.isfinite(transmission)) or np.linalg.cond(transmission) * np.finfo(float).eps >= 1.0:
        raise CsvError('the transmission diag(gear_ratio) coupling is not invertible: the motor angles do not '
                       'give the joint angles')
    q = np.linalg.solve(transmission, np.asarray(qm, dtype=np.float64).T).T
    if offsets is not None:
        q = q + np.asarray(offsets, dtype=np.float64)
    return q, np.asarray(taum, dtype=np.float64) @ transmission


def _joint_table_columns(table: Table, joint_names: Sequence[str], robot: str) -> list[int]:
    """The column of each robot joint in a motor-side table (header: the joints, any order and case)."""
    keys = [cell.lower() for cell in table.header]
    unknown = [cell for cell in table.header if cell.lower() not in {name.lower() for name in joint_names}]
    if unknown:
        raise CsvError(f'{table.path}: column {unknown[0]} is not a joint of {robot} (joints: '
                       f'{", ".join(joint_names)}; a motor-side file has no time column)')
    missing = [name for name in joint_names if name.lower() not in keys]
    if missing:
        raise CsvError(f'{table.path}: no column for {", ".join(missing)} (columns: {", ".join(table.header)})')
    return [keys.index(name.lower()) for name in joint_names]


def motor_csv(positions: str | Path, torques: str | Path, robot: str, rate: float,
              offsets: Sequence[float] | None = None) -> JointSamples:
    """The motor-side form: motor angles [rad] and motor torques [N m] of `robot`'s joints (irb_model
    load_robot: a name or a URDF path) in two files of the same number of rows, sample k at t = k / rate [s];
    converted with motor_to_joint through the robot's transmission, then `offsets` [rad] added to q."""
    from irb_model.robots import load_robot  # Pinocchio: only the motor-side form needs it

    if not (math.isfinite(rate) and rate > 0.0):
        raise CsvError(f'rate {rate!r} Hz: must be a finite number > 0')
    if not MIN_RATE <= rate <= MAX_RATE:
        raise CsvError(f'rate {rate:g} Hz: must be {MIN_RATE:g} .. {MAX_RATE:g} Hz (samples per second; '
                       + (f'a period of {rate:g} s is {1 / rate:g} Hz)' if rate < MIN_RATE else
                          'faster, samples would be less than the stamps\' 1 ns apart)'))
    try:
        arm = load_robot(robot)
    except ValueError as error:
        raise CsvError(f'robot {robot}: {error}') from None
    names = arm.joint_names
    if offsets is not None and len(offsets) != len(names):
        raise CsvError(f'offsets: {len(offsets)} values for the {len(names)} joints of {robot}')
    tables = [read_table(path) for path in (positions, torques)]
    rows = [len(table.data) for table in tables]
    if rows[0] != rows[1]:
        short, long = sorted(tables, key=lambda table: len(table.data))
        raise CsvError(f'{long.path}: data row {len(short.data) + 1} has no partner: {long.path} has '
                       f'{len(long.data)} data rows, {short.path} {len(short.data)} (the rows of the two files '
                       'are the same samples)')
    qm, taum = (table.data[:, _joint_table_columns(table, names, robot)] for table in tables)
    transmission = arm.drives.gear_ratio[:, None] * arm.drives.coupling
    try:
        q, tau = motor_to_joint(qm, taum, transmission, offsets)
    except CsvError as error:
        zero = [name for name, ratio in zip(names, arm.drives.gear_ratio, strict=True) if ratio == 0.0]
        raise CsvError(f'robot {robot}: {error}' + (f' (gear ratio 0 for {", ".join(zero)})' if zero else '')) from None
    coupled = not np.array_equal(arm.drives.coupling, np.eye(len(names)))
    origin = (f'from the motor side of {tables[0].path} and {tables[1].path} through {arm.name}\'s transmission '
              f'(gear ratios {", ".join(f"{g:g}" for g in arm.drives.gear_ratio)}'
              + (', coupled)' if coupled else ')')
              + ('' if offsets is None else f', offsets {", ".join(f"{v:.6g}" for v in offsets)} rad'))
    return JointSamples(np.arange(rows[0]) / rate, q, None, tau, names, origin,
                        np.round(np.arange(rows[0]) * (_NS / rate)).astype(np.int64))
