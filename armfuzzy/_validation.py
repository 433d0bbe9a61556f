"""Argument checks shared by the public API (the private fast paths skip them)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import InputError


def as_vector_batch(x: object, n: int, name: str, unit: str = "") -> np.ndarray:
    """Return ``x`` as a float array of shape ``(..., n)``, finite, or raise :class:`InputError`."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise InputError(f"{name} must have shape ({n},) or (batch, {n}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise InputError(f"{name} contains a non-finite value at index {bad}: {arr[tuple(bad)]}")
    return arr


def positive_float(x: object, name: str, unit: str = "") -> float:
    """A finite scalar > 0."""
    try:
        val = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a number, got {x!r}") from exc
    if not np.isfinite(val) or val <= 0:
        raise InputError(
            f"{name} must be a finite number > 0{(' ' + unit) if unit else ''}, got {x!r}"
        )
    return val


def choice(value: str, valid: Sequence[str], what: str) -> str:
    """``value`` if it is one of ``valid``, else an error listing the valid names."""
    if value not in valid:
        raise InputError(f"unknown {what} {value!r}; valid: {', '.join(valid)}")
    return value
