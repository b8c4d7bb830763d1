"""Locate the workspace's installed YAML files without needing the ament index."""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path
from typing import Any

import yaml

from irb_model.errors import InputError

SOURCE_TREE = Path(__file__).resolve().parents[2]  # src/ of a checkout (editable installs)


def config_folders(package: str, folder: str = '') -> list[Path]:
    """The existing `config/<folder>` directories of `package`, in lookup order: every prefix on
    AMENT_PREFIX_PATH (a colcon install: share/PACKAGE/config), the Python prefix (a pip install puts data_files
    there), then the package's own `src/PACKAGE/config` of a checkout. The one resolver of installed files."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p] + [sys.prefix]
    candidates = [Path(prefix) / 'share' / package / 'config' / folder for prefix in prefixes]
    candidates.append(SOURCE_TREE / package / 'config' / folder)
    return [candidate for candidate in candidates if candidate.is_dir()]


def config_path(package: str, file_name: str) -> Path:
    """The path of `config/<file_name>` owned by `package`, the first found in config_folders' order
    (FileNotFoundError naming the places searched)."""
    for folder in config_folders(package):
        if (folder / file_name).is_file():
            return folder / file_name
    searched = '\n  '.join(str(folder) for folder in config_folders(package)) or '(no config folder of the package)'
    raise FileNotFoundError(f'config file {file_name!r} of package {package!r} not found; searched:\n  {searched}')


MAX_MODEL_BYTES = 32 * 1024  # a URDF above this is refused unread (a six-joint arm's is 7-9 kB; load_robot)
MAX_YAML_BYTES = 16 * 1024 * 1024  # description, parameter and trajectory files (read_yaml)
_KINDS = ((stat.S_ISDIR, 'a directory'), (stat.S_ISFIFO, 'a FIFO'), (stat.S_ISCHR, 'a character device'),
          (stat.S_ISBLK, 'a block device'), (stat.S_ISSOCK, 'a socket'))


def read_regular_file(path: str | Path, error: type[Exception] = InputError, what: str = '',
                      limit: int = MAX_MODEL_BYTES) -> str:
    """The UTF-8 text of `path`, or `error` with one line: the file is refused unless it is a regular file of at
    most `limit` bytes. Judged by stat() before it is opened (opening a FIFO blocks until a writer comes; a
    device never ends), opened non-blocking and checked again (a FIFO swapped in meanwhile does not block either),
    and read no further than the limit: a node's executor calling this is never held up by the file."""
    path = Path(path)
    label = f'{what} {path}' if what else str(path)
    data = b''
    try:
        info = os.stat(path)
        if stat.S_ISREG(info.st_mode) and info.st_size <= limit:
            descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
            with os.fdopen(descriptor, 'rb') as handle:
                info = os.fstat(handle.fileno())
                data = handle.read(limit + 1) if stat.S_ISREG(info.st_mode) else b''
    except OSError as failure:
        raise error(f'cannot read {label}: {failure.strerror}') from None
    if not stat.S_ISREG(info.st_mode):
        kind = next((name for test, name in _KINDS if test(info.st_mode)), 'not a file')
        raise error(f'{label} is not a regular file ({kind}): refused unopened')
    if info.st_size > limit or len(data) > limit:
        raise error(f'{label} has {max(info.st_size, len(data))} bytes, above the {limit} bytes allowed: refused '
                    'unread')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as failure:
        raise error(f'{label}: not UTF-8 text (byte {failure.start})') from None


def read_yaml(path: str | Path, error: type[Exception] = InputError, what: str = '') -> Any:
    """The YAML document in `path`, or `error` with one line: `what` and the file, and the line of a syntax error
    (one reader for the description, parameter and trajectory files; only regular files of at most MAX_YAML_BYTES:
    read_regular_file)."""
    path = Path(path)
    label = f'{what} {path}' if what else str(path)
    text = read_regular_file(path, error, what, MAX_YAML_BYTES)
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as failure:
        mark = getattr(failure, 'problem_mark', None)
        line = f' at line {mark.line + 1}' if mark is not None else ''
        problem = getattr(failure, 'problem', None)
        raise error(f'{label}: not valid YAML{line}' + (f' ({problem})' if problem else '')) from None
