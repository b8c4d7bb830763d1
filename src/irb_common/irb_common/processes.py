"""Start nodes as separate processes on their own ROS_DOMAIN_ID (tests, demo, benchmarks); no launch here.

`launch` is not on these package registries, so this is the small part of it we need: a node per process,
its output in a log file, SIGINT to stop it, and its exit code.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def ros_argument(value: Any) -> str:
    """A value as `-p name:=VALUE` expects it (YAML syntax)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, list | tuple):
        return '[' + ','.join(ros_argument(v) for v in value) + ']'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return "'" + value + "'" if value == '' or value[0] in '[{' else value
    return str(value)


def find_executable(name: str) -> str:
    """A console script of ours: next to the running interpreter (the venv) or on PATH."""
    beside = Path(sys.executable).parent / name
    if beside.is_file():
        return str(beside)
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError(f'executable {name!r} not found next to {sys.executable} or on PATH')
    return found


def run_commands(commands: Sequence[Sequence[str]], timeout: float = 600.0) -> None:
    """Run the command lines one after the other (the suite's own tools, found by find_executable); RuntimeError
    with the failing command and its output when one fails."""
    for command in commands:
        result = subprocess.run(list(command), capture_output=True, text=True, timeout=timeout)
        if result.returncode != 0:
            raise RuntimeError(f'{" ".join(command)} failed:\n{result.stdout}{result.stderr}')


class NodeProcess:
    """One node in its own process group, its stdout+stderr in `log_path`."""

    def __init__(self, executable: str, parameters: Mapping[str, Any] | None = None, domain_id: int = 0,
                 extra_args: Sequence[str] = (), log_path: Path | None = None,
                 env: Mapping[str, str] | None = None) -> None:
        self.command = [find_executable(executable), *extra_args]
        if parameters:
            self.command.append('--ros-args')
            for name, value in parameters.items():
                self.command += ['-p', f'{name}:={ros_argument(value)}']
        self.log_path = log_path or Path(tempfile.mkstemp(prefix=f'{executable}-', suffix='.log')[1])
        full_env = dict(os.environ if env is None else env)
        full_env['ROS_DOMAIN_ID'] = str(domain_id)
        full_env.setdefault('PYTHONUNBUFFERED', '1')
        self._log = open(self.log_path, 'w')  # noqa: SIM115 - closed in stop()
        self.process = subprocess.Popen(self.command, stdout=self._log, stderr=subprocess.STDOUT, env=full_env,
                                        stdin=subprocess.DEVNULL, start_new_session=True)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def running(self) -> bool:
        return self.process.poll() is None

    def wait_for_output(self, text: str, timeout: float = 20.0) -> bool:
        """Wait until `text` appears in the log or the process ends."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if not self.running():
                return text in self.output()
            time.sleep(0.05)
        return False

    def wait(self, timeout: float) -> int:
        return self.process.wait(timeout=timeout)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        """Send `sig`, wait for the exit code; SIGKILL the group after `timeout` (then the code is -9)."""
        if self.running():
            self.process.send_signal(sig)
            try:
                self.process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        self._log.close()
        return self.process.returncode

    def __enter__(self) -> NodeProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
