"""Fixtures: a ROS_DOMAIN_ID of its own for each test, an rclpy context on it, node processes always stopped."""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context

from irb_common.processes import NodeProcess

# Tests take ids 1-89 (the demo uses 95, the benchmarks 97). Each id is claimed with an exclusive lock file, so
# two pytest runs on one machine never share a domain.
TEST_DOMAIN_IDS = range(1, 90)
_LOCK_DIR = Path(os.environ.get('TMPDIR', '/tmp'))


_DOMAINS_TAKEN = [0]  # how many ids this pytest process has taken: consecutive tests never share one, so a
# participant a failed test left behind (e.g. with transient-local samples) cannot reach the next test


@pytest.fixture
def domain_id() -> Iterator[int]:
    _DOMAINS_TAKEN[0] += 1
    start = (os.getpid() + 7 * _DOMAINS_TAKEN[0]) % len(TEST_DOMAIN_IDS)
    for offset in range(len(TEST_DOMAIN_IDS)):
        candidate = TEST_DOMAIN_IDS[(start + offset) % len(TEST_DOMAIN_IDS)]
        handle = open(_LOCK_DIR / f'irb-ros-domain-{candidate}.lock', 'w')  # noqa: SIM115 - held for the test
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        try:
            yield candidate
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise RuntimeError('every test ROS domain id is in use')


@pytest.fixture
def ros_context(domain_id: int) -> Iterator[Context]:
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture
def launch(domain_id: int, tmp_path) -> Iterator:
    """launch(executable, parameters) starts a node process on the test's domain; all are stopped afterwards."""
    started: list[NodeProcess] = []

    def start(executable: str, parameters: dict | None = None, name: str | None = None,
              extra_args: tuple[str, ...] | list[str] = ()) -> NodeProcess:
        log = tmp_path / f'{name or executable}-{len(started)}.log'
        process = NodeProcess(executable, parameters, domain_id=domain_id, log_path=log, extra_args=extra_args)
        started.append(process)
        return process

    yield start
    for process in started:
        process.stop()


DDS_FIXTURES = {'domain_id', 'ros_context', 'launch'}


def pytest_configure(config) -> None:
    config.addinivalue_line('markers', 'faults: fault-injection cases (make faults); each records a table row')
    config.addinivalue_line('markers', 'integration: starts nodes or a ROS context over DDS (set from the fixtures '
                            'a test uses); `make check` runs the others, the unit lane')


def pytest_collection_modifyitems(items) -> None:
    """Mark every test that uses a DDS fixture `integration`: the unit lane is `-m "not integration"`."""
    for item in items:
        if DDS_FIXTURES & set(getattr(item, 'fixturenames', ())):
            item.add_marker('integration')


def pytest_terminal_summary(terminalreporter) -> None:
    """Print the fault-injection table when fault cases ran, and keep it in out/faults/table.md."""
    import fault_table

    if not fault_table.ROWS:
        return
    text = fault_table.markdown()
    fault_table.TABLE_PATH.parent.mkdir(parents=True, exist_ok=True)
    fault_table.TABLE_PATH.write_text(text)
    terminalreporter.write_sep('=', f'fault injection: {len(fault_table.ROWS)} cases')
    terminalreporter.write(text)
