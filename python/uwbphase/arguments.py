"""Checks of the arguments the public functions take: each names the argument and raises
InputError (a UwbPhaseError and a ValueError), never a bare TypeError or ValueError."""

from __future__ import annotations

import operator
from typing import Any

import numpy as np

from .errors import InputError


def as_int(name: str, value: Any) -> int:
    """An integer (Python or numpy; a float only if it is integral, e.g. 4.0)."""
    try:
        return operator.index(value)
    except TypeError:
        pass
    if isinstance(value, float | np.floating) and float(value).is_integer():
        return int(value)
    raise InputError(f"{name}: expected an integer, got {value!r}")


def as_float(name: str, value: Any) -> float:
    """A real number (NaN and infinities pass: the callee decides whether they mean something)."""
    if isinstance(value, str | bytes) or value is None:
        raise InputError(f"{name}: expected a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None


def as_float_array(name: str, value: Any) -> np.ndarray:
    """``np.asarray(value, dtype=float64)``, with a non-numeric value an InputError."""
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of numbers, got {value!r:.60}") from None


__all__ = ["as_float", "as_float_array", "as_int"]
