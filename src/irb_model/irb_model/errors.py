"""The suite's one base class for bad input (rosbags' and pink's pattern: one base, many small subclasses).

Every error a user can cause (an argument, a parameter, a file, a message, a log, a model) is an `InputError`
with a one-line message: the commands print that line and exit 2, the nodes refuse the input and keep their
state. Anything else (a `ValueError` from a bug, an `IndexError`, ...) is not caught by those handlers and keeps
its traceback. `InputError` is a `ValueError`, so callers that catch `ValueError` keep working.
"""

from __future__ import annotations

__all__ = ['InputError']


class InputError(ValueError):
    """Bad input from a user, a file or a message: one line saying what was refused and why."""
