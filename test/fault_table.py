"""The fault-injection table: each fault case records what it tried, what happened and what data it lost.

Tests marked `faults` call `record(...)` once per case after asserting its bound; at the end of the session
`conftest.pytest_terminal_summary` prints the table and writes it to `out/faults/table.md`, so the figures in
`docs/faults.md` come from a real run (`make faults`, also part of `make test`).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

TABLE_PATH = Path(__file__).resolve().parent.parent / 'out' / 'faults' / 'table.md'
ROWS_PATH = TABLE_PATH.with_name('rows.json')  # the rows of table.md, for a later session to append to


@dataclass(frozen=True)
class FaultRow:
    group: str      # 'bags', 'parameters', 'nodes', 'estimates', ...
    case: str       # what was done, e.g. 'SIGSTOP recorder_node 2 s at 1 kHz'
    tried: int      # how many instances (offsets, seeds, messages)
    outcome: str    # what the suite observed, e.g. 'exit 2, one line'
    lost: str       # data lost, with units ('0 messages', '<= 0.25 s')
    bound: str      # the bound asserted ('0', '<= flush_period')


ROWS: list[FaultRow] = []


def record(group: str, case: str, tried: int, outcome: str, lost: str = '-', bound: str = '-') -> None:
    """Add one row; call it after the case's assertions passed (a failed case shows as a test failure)."""
    ROWS.append(FaultRow(group, case, tried, outcome, lost, bound))


def markdown() -> str:
    lines = ['| group | case | tried | outcome | data lost | bound |', '|---|---|---|---|---|---|']
    lines += [f'| {r.group} | {r.case} | {r.tried} | {r.outcome} | {r.lost} | {r.bound} |'
              for r in sorted(ROWS, key=lambda r: r.group)]
    return '\n'.join(lines) + '\n'


def save(append: bool = False) -> None:
    """Write ROWS (after those already saved, when `append`) to ROWS_PATH and the table to TABLE_PATH."""
    if append and ROWS_PATH.is_file():
        ROWS[:0] = [FaultRow(*row) for row in json.loads(ROWS_PATH.read_text())]
    TABLE_PATH.parent.mkdir(parents=True, exist_ok=True)
    ROWS_PATH.write_text(json.dumps([dataclasses.astuple(row) for row in ROWS]))
    TABLE_PATH.write_text(markdown())
