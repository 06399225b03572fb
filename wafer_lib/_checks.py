"""Parameter checks shared by every module: each raises a ValueError naming the parameter.

Error messages quote the value received and state what was expected, for example
``ValueError: Ts must be a finite number > 0, got -0.0004``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__: list[str] = []


def positive(name: str, value: float) -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise ValueError."""
    v = _finite_scalar(name, value, "> 0")
    if not v > 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def nonnegative(name: str, value: float) -> float:
    """Return ``value`` as a float if it is finite and >= 0, else raise ValueError."""
    v = _finite_scalar(name, value, ">= 0")
    if not v >= 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


def finite(name: str, value: float) -> float:
    """Return ``value`` as a float if it is finite, else raise ValueError."""
    return _finite_scalar(name, value, "(any finite value)")


def in_range(name: str, value: float, low: float, high: float, *, closed: bool = False) -> float:
    """Return ``value`` if ``low < value < high`` (``<=`` when ``closed``), else raise."""
    v = _finite_scalar(name, value, f"in ({low}, {high})")
    ok = (low <= v <= high) if closed else (low < v < high)
    if not ok:
        brackets = f"[{low}, {high}]" if closed else f"({low}, {high})"
        raise ValueError(f"{name} must lie in {brackets}, got {value!r}")
    return v


def positive_int(name: str, value: int) -> int:
    """Return ``value`` if it is an integer >= 1 (bools rejected), else raise ValueError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def finite_array(name: str, value: ArrayLike, *, ndim: int = 1) -> NDArray[np.float64]:
    """Return ``value`` as a float64 array of ``ndim`` dimensions with only finite entries."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of numbers, got {value!r}") from exc
    if arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr.ravel()))
        raise ValueError(
            f"{name} must contain only finite values, got {float(arr.ravel()[bad[0]])!r} "
            f"at flat index {bad[0]} ({bad.size} non-finite entries)"
        )
    return arr


def same_length(**arrays: NDArray) -> int:
    """Return the common length of the named 1-D arrays, or raise naming the mismatch."""
    lengths = {k: len(v) for k, v in arrays.items()}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{k} has {n}" for k, n in lengths.items())
        raise ValueError(f"signals must have the same length: {desc}")
    return next(iter(lengths.values())) if lengths else 0


def one_of(name: str, value: str, allowed: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``allowed``, else raise ValueError listing them."""
    allowed = tuple(allowed)
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return value


def _finite_scalar(name: str, value: float, expected: str) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a finite number {expected}, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a finite number {expected}, got {value!r}") from exc
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number {expected}, got {value!r}")
    return v
