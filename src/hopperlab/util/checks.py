"""One rule for the type of every value a user gives: a number is any real number, numpy's
scalars included, and never a bool or a string; a flag is a bool (numpy's too) and nothing
else. Ranges are each caller's own; these checks only say what kind of value is allowed, and
``short`` shows a value in a message."""

from __future__ import annotations

import numbers
import reprlib

import numpy as np


def is_number(value) -> bool:
    """A real number (int, float, numpy integer or floating scalar), not a bool."""
    kind = type(value)
    if kind is float or kind is int:  # the common case, without the abstract-class check
        return True
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def flag(owner: str, name: str, value) -> bool:
    """``value`` as a bool, or ValueError: "yes", 1 or None are not flags."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{owner}.{name} = {value!r} must be True or False")
    return bool(value)


def numbers_array(value) -> np.ndarray | None:
    """``value`` as a float array if it holds only real numbers (no bools, no strings), else
    None (the caller says what was wrong and what is allowed)."""
    if isinstance(value, np.ndarray):
        return value.astype(float) if value.dtype.kind in "iuf" else None
    try:  # a list may mix bools into numbers, which numpy would turn into 1.0
        arr = np.asarray(value, dtype=object)
    except (TypeError, ValueError):
        return None
    if not all(is_number(v) for v in arr.ravel()):
        return None
    try:
        return arr.astype(float)
    except (TypeError, ValueError):
        return None


def short(value) -> str:
    """A value for a message: its repr, cut short."""
    r = reprlib.Repr()
    r.maxstring, r.maxother, r.maxlist, r.maxtuple = 60, 60, 6, 6
    return r.repr(value)
