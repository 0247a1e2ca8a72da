"""The argument checks of rad-wrappers' Python side, in one place.

Every public constructor and function checks its arguments with these before doing any work,
so a bad value fails at once with a :class:`~rad_wrappers.error.InvalidArgumentError` (a
``ValueError``) that names the argument and says what it takes. The Rust core owns the numeric
checks of the arrays it is given (shapes, NaN, bounds, sizes); these cover the Python values
around them: counts, fractions, radii, choices.

``bool`` is never accepted where a number is asked for (``True`` is an ``int`` to Python, but
``k=True`` is a mistake).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any

import numpy as np

from rad_wrappers.error import InvalidArgumentError, UnknownChoiceError

__all__ = ["check_int", "check_real", "check_fraction", "check_radius", "check_choice", "MAX_INDEX"]

#: The largest count any argument may take: the Rust core indexes with 64-bit integers, and a
#: larger value is always a mistake (it could never be allocated or iterated).
MAX_INDEX = 2**63 - 1


def check_int(value: Any, arg: str, minimum: int = 1, maximum: int | None = None, meaning: str | None = None) -> int:
    """``value`` as an ``int`` in ``[minimum, maximum]`` (``maximum`` defaults to :data:`MAX_INDEX`).

    Accepts Python and numpy integers; rejects bools, floats (even integral ones: ``2.0`` steps is
    a typo for something) and out-of-range values with a message naming ``arg``.
    """
    high = MAX_INDEX if maximum is None else maximum
    what = f" ({meaning})" if meaning else ""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidArgumentError(f"`{arg}` must be an int in [{minimum}, {high}]{what}, got {value!r}", arg)
    v = int(value)
    if v < minimum or v > high:
        raise InvalidArgumentError(f"`{arg}` must be an int in [{minimum}, {high}]{what}, got {v}", arg)
    return v


def check_real(
    value: Any,
    arg: str,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
    meaning: str | None = None,
) -> float:
    """``value`` as a finite ``float`` in the interval from ``low`` to ``high``.

    The ends are closed unless ``low_open`` / ``high_open``; NaN and ±inf are always rejected.
    """
    left, right = "(" if low_open else "[", ")" if high_open else "]"
    what = f" ({meaning})" if meaning else ""
    msg = f"`{arg}` must be a finite number in {left}{low}, {high}{right}{what}, got {value!r}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidArgumentError(msg, arg)
    v = float(value)
    if not math.isfinite(v) or v < low or v > high or (low_open and v == low) or (high_open and v == high):
        raise InvalidArgumentError(msg, arg)
    return v


def check_fraction(value: Any, arg: str, meaning: str | None = None) -> float:
    """``value`` as a ``float`` in ``[0, 1]``."""
    return check_real(value, arg, 0.0, 1.0, meaning=meaning)


def check_radius(value: Any, arg: str, size: int | None = None) -> np.ndarray:
    """A scalar or per-feature radius (eps, a step size) as a float64 array, finite and ``>= 0``.

    With ``size``, a per-feature array must have exactly ``size`` entries (a scalar always fits).
    """
    if isinstance(value, bool):
        raise InvalidArgumentError(f"`{arg}` must be a number or an array of numbers, got {value!r}", arg)
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InvalidArgumentError(f"`{arg}` must be a number or an array of numbers, got {value!r}", arg) from None
    if arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InvalidArgumentError(f"`{arg}` must be finite and >= 0 (one value or one per feature), got {value!r}", arg)
    if size is not None and arr.ndim > 0 and arr.size != size:
        raise InvalidArgumentError(f"`{arg}` has {arr.size} entries; give one value or one per feature ({size})", arg)
    return arr


def check_choice(value: Any, arg: str, choices: Iterable[str]) -> str:
    """``value`` if it is one of ``choices``, else an :class:`UnknownChoiceError` listing them."""
    options = tuple(choices)
    if not isinstance(value, str) or value not in options:
        raise UnknownChoiceError(f"unknown {arg} {value!r}: choose one of {', '.join(map(repr, options))}", arg)
    return value
