"""What counts as a number in a value read from TOML, JSON, the command line or a caller.

Python's bool is an int (True == 1), so a TOML or JSON `true` passes isinstance(v, int)
and would be taken as 1; every predicate here refuses bools. numpy's scalars count as
numbers (numpy's bool_ does not). Messages are the callers': each says what it expected."""
from __future__ import annotations

import math
from typing import TypeGuard

import numpy as np

_NUMBER = (int, float, np.integer, np.floating)
_WHOLE = (int, np.integer)


def is_number(v: object) -> TypeGuard[float]:
    """An int or a float (numpy's too), not a bool; inf and nan included."""
    return isinstance(v, _NUMBER) and not isinstance(v, bool)


def is_finite(v: object) -> TypeGuard[float]:
    """A number (is_number), neither infinite nor nan. An int too large for a float
    raises OverflowError, as math.isfinite does."""
    return isinstance(v, _NUMBER) and not isinstance(v, bool) and math.isfinite(v)


def is_whole(v: object) -> TypeGuard[int]:
    """An int (numpy's too), not a bool: 3.0 is not whole here, nor is `true`."""
    return isinstance(v, _WHOLE) and not isinstance(v, bool)


def whole_in(v: object, lo: float, hi: float) -> TypeGuard[int]:
    """A whole number (is_whole) in [lo, hi]."""
    return isinstance(v, _WHOLE) and not isinstance(v, bool) and bool(lo <= v <= hi)
