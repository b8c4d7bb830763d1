"""Where the experiment grids run: local processes by default, or an existing Dask distributed cluster.

Both are a concurrent.futures Executor (ProcessPoolExecutor; distributed.Client.get_executor), so a grid submits
its tasks one way and gathers them in its own order: the results, seeded per task, are the same wherever the
tasks ran. Dask distributed rather than Ray: pure Python on the registries (no 70 MB wheel with its own object
store and raylet processes on a 2-core machine), its scheduler started with one command (`dask scheduler`,
`dask worker ADDRESS` on each machine with this workspace installed), and its executor is the standard library's
interface, which the local path already uses.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor

from irb_model.errors import InputError

CONNECT_TIMEOUT = 30.0  # s: a scheduler address that does not answer within this is refused


@contextlib.contextmanager
def grid_executor(jobs: int, scheduler: str | None = None) -> Iterator[Executor]:
    """`jobs` local processes, or the Dask cluster whose scheduler listens at `scheduler` (tcp://HOST:PORT; its
    workers need this workspace installed and import it as this process does)."""
    if not scheduler:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            yield pool
        return
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - a pinned dependency of the workspace
        raise InputError('--scheduler needs the distributed package (make setup installs it)') from None
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as error:
        raise InputError(f'no Dask scheduler at {scheduler}: {error}') from None
    try:
        yield client.get_executor(pure=False)
    finally:
        client.close()


def workers(scheduler: str | None, jobs: int) -> str:
    """A line saying where the grid runs."""
    return f'on the Dask cluster at {scheduler}' if scheduler else f'{jobs} local processes at a time'
