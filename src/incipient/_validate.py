"""Boundary validation helpers: every error names the parameter and the bad value."""

import math

import numpy as np

__all__ = ["positive", "non_negative", "finite_array", "multiple_of", "in_range"]


def positive(name, value):
    """Return ``float(value)`` or raise ``ValueError`` unless it is finite and > 0."""
    v = _as_float(name, value)
    if not v > 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def non_negative(name, value):
    """Return ``float(value)`` or raise ``ValueError`` unless it is finite and >= 0."""
    v = _as_float(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def in_range(name, value, lo, hi):
    """Return ``float(value)`` or raise ``ValueError`` unless lo <= value <= hi."""
    v = _as_float(name, value)
    if not lo <= v <= hi:
        raise ValueError(f"{name} must lie in [{lo}, {hi}], got {value!r}")
    return v


def _as_float(name, value):
    if isinstance(value, bool):
        raise TypeError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def finite_array(name, values, ndim=1):
    """Return a C-contiguous float64 copy-free view of ``values``; raise if not finite or wrong rank.

    The error names the first offending index so the bad row can be found.
    """
    arr = np.ascontiguousarray(values, dtype=np.float64)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    if arr.size and np.isfinite(arr.sum()):  # a finite sum means every element is finite (fast path)
        return arr
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = idx[0] if len(idx) == 1 else idx
        raise ValueError(f"{name} must be finite; non-finite value {arr[idx]!r} at index {where}")
    return arr


def multiple_of(name, value, base, base_name):
    """Return the integer ratio value/base or raise if ``value`` is not a whole multiple of ``base``."""
    ratio = value / base
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"{name}={value!r} must be a whole multiple of {base_name}={base!r} (ratio {ratio:.6g})"
        )
    return n
