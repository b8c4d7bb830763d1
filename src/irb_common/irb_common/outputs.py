"""Whole-or-nothing output files and directories for the offline tools (ROS-free: no rclpy, no numpy).

A tool's output is built under a temporary name beside its target and renamed onto the target only when it
is complete (rename(2) within one directory is atomic), so a reader, a retry or a crash never sees a part:

- `whole_output(path, kind)` yields the temporary path; on a clean exit everything under it is fsync'ed (a
  full disk or a quota that the write-back meets shows here, not later) and renamed onto `path`; on any
  exception the temporary output is removed and the exception goes on (an OSError of the output's own
  writing, or of a full disk, as an OutputError naming `path`). A body that writes nothing leaves
  nothing (e.g. an estimate the acceptance policy refused).
- `check_output(path, kind)` is the same test of the target without writing: tools call it for every output
  before their work, so a bad --out or --report costs nothing and no output is written when another is bad.

Files (`FILE`) may replace an existing regular file (os.replace: the old one stays whole until the new one
is); directories (`DIRECTORY`, a bag or a report) are never written over a non-empty directory (a bag is never
overwritten) and replace only an empty one when `replace_empty`. A directory is built inside a hidden
temporary parent `.NAME.partial-XXXXXX` under its own leaf name (a rosbag2 bag names its .mcap file after its
directory) and moved out of it. Errors are `OutputError`: one line naming the path.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

from irb_model.errors import InputError

FILE = 'file'
DIRECTORY = 'directory'
PARTIAL = '.partial'  # the temporary names: .NAME.partial-XXXXXX


class OutputError(OSError):
    """An output cannot be written; str() is one line naming the path."""

    def __str__(self) -> str:
        return self.args[0] if self.args else 'output error'


_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)  # a full device, a quota, the file-size limit


def _reason(error: OSError) -> str:
    """An OSError in words, its path left out (the caller names the path)."""
    if error.errno in _FULL:
        what = {errno.ENOSPC: 'no space left on the device', errno.EDQUOT: 'disk quota exceeded',
                errno.EFBIG: 'file too large (the file-size limit)'}[error.errno]
        return f'{what}, [Errno {error.errno}]'
    return error.strerror or str(error)


def check_output(path: str | Path, kind: str = FILE, replace_empty: bool = False) -> Path:
    """`path` as an output that can be written, else OutputError saying why: its parent must be a directory this
    process may write in (missing parents are created by whole_output, so the nearest existing one must be);
    an existing FILE target must be a regular file (it is replaced); a DIRECTORY target must not exist (or be
    an empty directory, with `replace_empty`)."""
    if kind not in (FILE, DIRECTORY):
        raise InputError(f'kind must be {FILE!r} or {DIRECTORY!r}, got {kind!r}')
    target = Path(path)
    parent = target.parent
    if not target.name or target.name in ('.', '..'):
        raise OutputError(f'{target}: not a {kind} name')
    existing = next(p for p in (parent, *parent.parents) if p.exists() or p == Path(p.anchor or '.'))
    if not existing.is_dir():
        raise OutputError(f'{target}: {existing} is not a directory')
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f'{target}: cannot write in {existing} (permission denied)')
    if kind == FILE:
        if target.is_dir():
            raise OutputError(f'{target} is a directory, a file is to be written there')
        if target.exists() and not target.is_file():
            raise OutputError(f'{target} exists and is not a regular file')
        return target
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise OutputError(f'{target} exists and is not a directory; choose another output directory')
    if target.exists() and (not replace_empty or any(target.iterdir())):
        raise OutputError(f'{target} exists already; choose another output directory (it is never written over)')
    return target


def _fsync(path: Path) -> None:
    """fsync one file or directory."""
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def _fsync_tree(path: Path) -> None:
    """fsync every file under `path` (or `path` itself), then its directories: the data is on the device."""
    if not path.is_dir():
        _fsync(path)
        return
    entries = [p for p in path.rglob('*') if not p.is_symlink()]
    for entry in [p for p in entries if p.is_file()] + [p for p in entries if p.is_dir()] + [path]:
        _fsync(entry)


def _remove(path: Path) -> None:
    with suppress(FileNotFoundError):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink()


@contextmanager
def whole_output(path: str | Path, kind: str = FILE, replace_empty: bool = False) -> Iterator[Path]:
    """Yield a temporary path (not yet existing) to write the output `path` at; rename it onto `path` when the
    body ends cleanly (nothing happens if the body wrote nothing), remove it when the body raises
    (module docstring). OutputError, one line, when the target cannot be written (check_output) or the
    finished output cannot be put on the device (fsync, rename: e.g. the disk is full)."""
    target = check_output(path, kind, replace_empty)
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        if kind == FILE:
            descriptor, name = tempfile.mkstemp(prefix=f'.{target.name}{PARTIAL}-', dir=parent)
            os.close(descriptor)
            os.unlink(name)  # the writer creates it (with the umask's permissions, as it would the target)
            holder, temporary = None, Path(name)
        else:
            holder = Path(tempfile.mkdtemp(prefix=f'.{target.name}{PARTIAL}-', dir=parent))
            temporary = holder / target.name
    except OSError as error:
        raise OutputError(f'{target}: cannot create a temporary output in {parent}: {_reason(error)}') from None
    try:
        try:
            yield temporary
        except OutputError as error:  # a nested output's: named by this target
            raise OutputError(str(error).replace(str(temporary), str(target))) from None
        except OSError as error:  # the body's write failed: named by the target, when it is the output's
            if error.errno in _FULL or str(temporary) in str(error.filename or ''):
                raise OutputError(f'{target}: cannot be written: {_reason(error)}; nothing was written') from None
            raise
        if temporary.exists():
            try:
                _fsync_tree(temporary)
                check_output(target, kind, replace_empty)  # nothing appeared there meanwhile
                os.replace(temporary, target)
                with suppress(OSError):
                    _fsync(parent)  # the rename itself on the device
            except OutputError:
                raise
            except OSError as error:
                raise OutputError(f'{target}: cannot be written: {_reason(error)}; nothing was written') from None
    finally:
        _remove(temporary)
        if holder is not None:
            _remove(holder)
