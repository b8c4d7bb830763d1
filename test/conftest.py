"""Shared fixtures and the two lanes. A ROS_DOMAIN_ID of its own for each test, an rclpy context on it, node
processes always stopped, an observer node, irb_compose runs; `run_process` and `fake_egm` for a test that starts a
child process. A test that uses any of PROCESS_FIXTURES (directly or through another fixture) is marked
`integration`; `make check` runs the rest, the unit lane, and fails a unit test that starts a process from the
project's code anyway (docs/tests.md#lanes)."""

from __future__ import annotations

import dataclasses
import fcntl
import os
import shlex
import socket
import subprocess
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.context import Context

from irb_common.observer import Observer
from irb_common.processes import NodeProcess, find_executable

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
def observer(ros_context: Context) -> Iterator[Observer]:
    """An Observer node (irb_common.observer) on the test's context: /joint_states, commands, /diagnostics."""
    obs = Observer(ros_context)
    yield obs
    obs.close()


@pytest.fixture(scope='module')
def irb140():
    """The IRB 140 description as load_robot gives it (irb_model/config/robots/irb140.yaml)."""
    from irb_model.robots import load_robot

    return load_robot('irb140')


@pytest.fixture(scope='module')
def irb140_without_stribeck():
    """The IRB 140 with Stribeck friction switched off (static = Coulomb): what an identified arm model has unless
    --stribeck."""
    from irb_model.robots import load_robot

    arm = load_robot('irb140')
    return arm.with_drives(stribeck_static=arm.drives.coulomb.copy())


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


@pytest.fixture
def compose(launch, tmp_path) -> Callable[..., NodeProcess]:
    """compose({node: parameters, ...}, name) starts irb_compose with those nodes in one process, in that order,
    their parameters from one params file, tmp_path/NAME.yaml."""
    def start(parameters: dict[str, dict], name: str = 'compose') -> NodeProcess:
        params = tmp_path / f'{name}.yaml'
        params.write_text(yaml.safe_dump({node: {'ros__parameters': values} for node, values in parameters.items()}))
        return launch('irb_compose', None, name=name,
                      extra_args=[*parameters, '--ros-args', '--params-file', str(params)])

    return start


@pytest.fixture(scope='session')
def run_process() -> Callable[..., subprocess.CompletedProcess]:
    """subprocess.run, for a test (or a fixture of any scope) that runs a child process: a CLI, colcon, a
    `python -c` import check. Using it puts the test in the integration lane."""
    return subprocess.run


@pytest.fixture
def udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (the EGM driver's `port`)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


@pytest.fixture
def fake_egm() -> Iterator[Callable[..., subprocess.Popen]]:
    """fake_egm(port, start, duration, *options) starts irb-fake-egm, the robot controller's stand-in, sending to
    127.0.0.1:port from joint positions `start` [rad] for `duration` s, its output piped (stdout, text); a fake
    still running at the end of the test is killed."""
    started: list[subprocess.Popen] = []

    def run(port: int, start: Sequence[float], duration: float, *options: str) -> subprocess.Popen:
        process = subprocess.Popen([find_executable('irb-fake-egm'), '--port', str(port), '--duration', str(duration),
                                    '--start', *map(str, start), *options], stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True)
        started.append(process)
        return process

    yield run
    for process in started:
        if process.poll() is None:
            process.kill()
        process.wait()
        process.stdout.close()


DDS_FIXTURES = {'domain_id', 'ros_context', 'launch'}
PROCESS_FIXTURES = DDS_FIXTURES | {'run_process', 'fake_egm'}


def pytest_configure(config) -> None:
    config.addinivalue_line('markers', 'faults: fault-injection cases (make faults); each records a table row')
    config.addinivalue_line('markers', 'integration: starts nodes, a ROS context over DDS or a child process (set '
                            'from the fixtures a test uses); `make check` runs the others, the unit lane')
    subprocess.Popen._execute_child = _noting_our_starts(subprocess.Popen._execute_child)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items) -> None:
    """Mark every test that uses a DDS or process fixture `integration`: the unit lane is `-m "not integration"`."""
    for item in items:
        if PROCESS_FIXTURES & set(getattr(item, 'fixturenames', ())):
            item.add_marker('integration')
            # With pytest-xdist's --dist loadgroup (make test) the integration tests run one after another in one
            # worker, as they do without xdist; the unit tests share the other core.
            item.add_marker(pytest.mark.xdist_group('integration'))


# The unit lane's guard: a process started from the project's code (test/, src/, tools/; not a library's own,
# such as ctypes running ldconfig) while a unit test runs fails that test if it otherwise passed.
_REPOSITORY = Path(__file__).resolve().parents[1]
_UNIT_TEST: list[str | None] = [None]  # node id of the unit test being set up or run, else None
_STARTS: dict[str, list[str]] = {}  # node id -> the command lines it started


def _started_by_the_project() -> bool:
    """Whether the code that asked subprocess for the process (the first frame outside it) is the project's."""
    frame = sys._getframe(2)
    while frame is not None and frame.f_code.co_filename == subprocess.__file__:
        frame = frame.f_back
    path = Path(frame.f_code.co_filename) if frame is not None else Path('/')
    return path.is_relative_to(_REPOSITORY) and not path.is_relative_to(_REPOSITORY / '.venv')


def _noting_our_starts(execute_child: Callable) -> Callable:
    """Popen._execute_child (every way subprocess starts a process), noting the command for the unit test running."""
    def noted(self, args, *rest, **options):
        if _UNIT_TEST[0] is not None and _started_by_the_project():
            command = args if isinstance(args, str | bytes | os.PathLike) else shlex.join(map(str, args))
            _STARTS.setdefault(_UNIT_TEST[0], []).append(str(command))
        return execute_child(self, args, *rest, **options)

    return noted


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item) -> None:
    _UNIT_TEST[0] = None if item.get_closest_marker('integration') else item.nodeid


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    if call.when == 'call':
        _UNIT_TEST[0] = None
        started = _STARTS.pop(item.nodeid, [])
        if started and report.passed:
            report.outcome = 'failed'
            report.longrepr = (f'{item.nodeid} is a unit test (no process fixture) but started a child process: '
                               f'{"; ".join(started)[:500]}. Run it with the run_process fixture (conftest.py), '
                               'which puts the test in the integration lane.')
    return report


def pytest_sessionfinish(session) -> None:
    """In a pytest-xdist worker: hand the fault rows recorded here to the controller (pytest_testnodedown)."""
    import fault_table

    workeroutput = getattr(session.config, 'workeroutput', None)
    if workeroutput is not None:
        workeroutput['fault_rows'] = [dataclasses.astuple(row) for row in fault_table.ROWS]


def pytest_testnodedown(node, error) -> None:
    """In the pytest-xdist controller: the fault rows of a worker that finished join the table."""
    import fault_table

    fault_table.ROWS.extend(fault_table.FaultRow(*row) for row in getattr(node, 'workeroutput', {}).get(
        'fault_rows', []))


def pytest_terminal_summary(terminalreporter) -> None:
    """Print the fault-injection table when fault cases ran, and keep it in out/faults/table.md."""
    import fault_table

    if not fault_table.ROWS:
        return
    terminalreporter.write_sep('=', f'fault injection: {len(fault_table.ROWS)} cases')
    terminalreporter.write(fault_table.markdown())
    # make test runs the unit lane, then the integration lane: with IRB_FAULTS_APPEND=1 the second session's rows
    # join the first's, so out/faults/table.md holds every case of the make run.
    fault_table.save(append=os.environ.get('IRB_FAULTS_APPEND') == '1')
