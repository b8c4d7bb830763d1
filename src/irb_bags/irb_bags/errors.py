"""The one error of the bag modules (a bad bag, a bag that cannot be written) and its one-line rendering."""

from __future__ import annotations

from irb_model.errors import InputError


class BagError(InputError):
    """A bag cannot be read or written; str() is one line for the user."""


def one_line(error: BaseException) -> str:
    """`error` as one line of at most 200 characters (its type's name when it says nothing)."""
    return ' '.join(str(error).split())[:200] or type(error).__name__
