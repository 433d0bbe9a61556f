"""Argument checks shared by the public API (the private fast paths skip them)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import InputError


def short_repr(x: object, limit: int = 80) -> str:
    """``repr(x)`` cut to ``limit`` characters: an error message must stay one readable line."""
    text = repr(x)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def as_float_array(x: object, name: str) -> np.ndarray:
    """``x`` as a float64 array; complex, text, dates, ``None``, ragged input or integers beyond
    float64 raise :class:`InputError` (numpy would truncate a complex value with only a warning,
    and parse ``"1.5"`` or a date as a number)."""
    if x is None:
        raise InputError(f"{name} must be numbers, got None")
    try:
        arr = np.asarray(x)
        if np.iscomplexobj(arr):
            raise InputError(f"{name} must be real, got a complex value: {short_repr(x)}")
        if arr.dtype.kind in "USMm":
            raise InputError(f"{name} must be numbers, got {arr.dtype} values: {short_repr(x)}")
        return arr.astype(float, copy=False)
    except (TypeError, ValueError, OverflowError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{name} must be numbers, got {short_repr(x)} ({exc})") from None


def as_vector_batch(x: object, n: int, name: str, unit: str = "") -> np.ndarray:
    """Return ``x`` as a float array of shape ``(..., n)``, finite, or raise :class:`InputError`."""
    arr = as_float_array(x, name)
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise InputError(f"{name} must have shape ({n},) or (batch, {n}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise InputError(f"{name} contains a non-finite value at index {bad}: {arr[tuple(bad)]}")
    return arr


def real_float(x: object, name: str) -> float:
    """``x`` as a Python float: a real number (bools, text, complex and arrays are refused)."""
    if isinstance(x, bool | np.bool_ | str | bytes | complex | np.complexfloating) or x is None:
        raise InputError(f"{name} must be a real number, got {short_repr(x)}")
    try:
        arr = np.asarray(x)
        if arr.ndim != 0 or arr.dtype.kind in "USMm":
            raise TypeError
        return float(arr)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be a real number, got {short_repr(x)}") from None


def positive_float(x: object, name: str, unit: str = "") -> float:
    """A finite scalar > 0."""
    val = real_float(x, name)
    if not np.isfinite(val) or val <= 0:
        raise InputError(
            f"{name} must be a finite number > 0{(' ' + unit) if unit else ''}, got {x!r}"
        )
    return val


def nonnegative_float(x: object, name: str, unit: str = "") -> float:
    """A finite scalar >= 0."""
    val = real_float(x, name)
    if not np.isfinite(val) or val < 0:
        raise InputError(
            f"{name} must be a finite number >= 0{(' ' + unit) if unit else ''}, got {x!r}"
        )
    return val


def check_sign(
    arr: np.ndarray, label: str, shown: str, *, unit: str = "", positive: bool = False
) -> None:
    """Raise :class:`InputError` unless every value of ``arr`` is finite and >= 0 (> 0 with
    ``positive``): ``"{label} must be finite [unit], got {shown}"`` and the like."""
    tail = f" [{unit}]" if unit else ""
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{label} must be finite{tail}, got {shown}")
    if positive and np.any(arr <= 0):
        raise InputError(f"{label} must be > 0{tail}, got {shown}")
    if np.any(arr < 0):
        raise InputError(f"{label} must be >= 0{tail}, got {shown}")


#: The largest count :func:`positive_int` takes (2**53: every integer below is a float too).
MAX_COUNT = 2**53


def positive_int(x: object, name: str) -> int:
    """An integer in [1, 2**53] (an integral float such as 2.0 is accepted; bools are not)."""
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        raise InputError(f"{name} must be an integer >= 1, got {short_repr(x)}")
    if isinstance(x, int | np.integer):
        if x > MAX_COUNT:
            raise InputError(f"{name} = {x} is beyond {MAX_COUNT} (2**53), the largest count taken")
    elif not np.isfinite(x) or x > MAX_COUNT:
        raise InputError(f"{name} must be an integer >= 1 (at most 2**53), got {x!r}")
    if int(x) != x or x < 1:
        raise InputError(f"{name} must be an integer >= 1, got {x!r}")
    return int(x)


def choice(value: str, valid: Sequence[str], what: str) -> str:
    """``value`` if it is one of ``valid``, else an error listing the valid names."""
    if not isinstance(value, str) or value not in valid:
        raise InputError(f"unknown {what} {value!r}; valid: {', '.join(valid)}")
    return value
