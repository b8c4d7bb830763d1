"""Locate the workspace's installed YAML files without needing the ament index."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import yaml


def config_path(package: str, file_name: str) -> Path:
    """Return the path of `config/<file_name>` owned by `package`.

    Looked up, in order: every prefix on AMENT_PREFIX_PATH (a colcon install), the Python prefix (a pip install
    puts data_files there), then the source tree's top-level config/ (editable installs and checkouts).
    """
    candidates = [Path(p) / 'share' / package / 'config' / file_name
                  for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    candidates.append(Path(sys.prefix) / 'share' / package / 'config' / file_name)
    candidates.append(Path(__file__).resolve().parents[3] / 'config' / file_name)
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    searched = '\n  '.join(str(c) for c in candidates)
    raise FileNotFoundError(f'config file {file_name!r} of package {package!r} not found; searched:\n  {searched}')


def read_yaml(path: str | Path, error: type[Exception] = ValueError, what: str = '') -> Any:
    """The YAML document in `path`, or `error` with one line: `what` and the file, and the line of a syntax error
    (one reader for the description, parameter and trajectory files)."""
    path = Path(path)
    label = f'{what} {path}' if what else str(path)
    try:
        text = path.read_text()
    except OSError as failure:
        raise error(f'cannot read {label}: {failure.strerror}') from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as failure:
        mark = getattr(failure, 'problem_mark', None)
        line = f' at line {mark.line + 1}' if mark is not None else ''
        problem = getattr(failure, 'problem', None)
        raise error(f'{label}: not valid YAML{line}' + (f' ({problem})' if problem else '')) from None
