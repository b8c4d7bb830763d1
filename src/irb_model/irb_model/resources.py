"""Locate the workspace's installed YAML files without needing the ament index."""

from __future__ import annotations

import os
import sys
from pathlib import Path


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
