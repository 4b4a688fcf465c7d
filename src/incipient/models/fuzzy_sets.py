"""Fuzzy reference sets: triangular partitions of a variable normalised to [0, 1] (paper §2.1.1)."""

from dataclasses import dataclass

import numpy as np

from .._validate import finite_array
from ..kernels.frm import memberships_into, normalise_into

__all__ = ["FuzzyVariable", "triangular_memberships"]


def triangular_memberships(xn, breakpoints):
    """Memberships (N, n_sets) of normalised values ``xn`` in the triangular partition with peaks at
    ``breakpoints``; adjacent sets overlap so each row sums to one (the kernels use the same rule)."""
    xn = np.ascontiguousarray(np.asarray(xn, dtype=float).ravel())
    bp = np.ascontiguousarray(breakpoints, dtype=float)
    mu = np.empty((xn.size, bp.size))
    memberships_into(xn, bp, mu)
    return mu


@dataclass(frozen=True)
class FuzzyVariable:
    """A physical variable with its universe [lo, hi] (physical units) and a triangular partition.

    ``breakpoints`` are the set peaks on the normalised universe (strictly increasing, first 0, last 1);
    use :meth:`uniform` for equally spaced sets.  ``out_of_range``: 'clip' (default: a value outside
    [lo, hi] is taken at the nearest edge and counted) or 'error'.
    """

    lo: float
    hi: float
    breakpoints: tuple = (0.0, 0.25, 0.5, 0.75, 1.0)
    out_of_range: str = "clip"

    def __post_init__(self):
        lo, hi = finite_array("universe", [self.lo, self.hi])
        if not hi > lo:
            raise ValueError(f"universe must have hi > lo, got lo={self.lo!r}, hi={self.hi!r}")
        bp = finite_array("breakpoints", self.breakpoints)
        if bp.size < 2 or bp[0] != 0.0 or bp[-1] != 1.0 or np.any(np.diff(bp) <= 0):
            raise ValueError(f"breakpoints must increase strictly from 0 to 1, got {tuple(bp)}")
        if self.out_of_range not in ("clip", "error"):
            raise ValueError(f"out_of_range must be 'clip' or 'error', got {self.out_of_range!r}")
        object.__setattr__(self, "breakpoints", tuple(float(b) for b in bp))

    @classmethod
    def uniform(cls, lo, hi, n_sets=5, **kw):
        if int(n_sets) != n_sets or n_sets < 2:
            raise ValueError(f"n_sets must be an integer >= 2, got {n_sets!r}")
        return cls(lo, hi, tuple(np.linspace(0.0, 1.0, int(n_sets))), **kw)

    @property
    def n_sets(self):
        return len(self.breakpoints)

    def normalise(self, x, name="value", out=None):
        """(x - lo)/(hi - lo) clipped to [0, 1]; returns (xn, n_outside).  Raises under 'error'.  ``out``: a
        1-D array (or strided column) to write into."""
        flat = np.ascontiguousarray(np.asarray(x, dtype=float).ravel())
        out = np.empty(flat.size) if out is None else out
        n_out = int(normalise_into(flat, float(self.lo), float(self.hi), out))
        if n_out and self.out_of_range == "error":
            i = int(np.argmax((flat < self.lo) | (flat > self.hi)))
            raise ValueError(f"{name} has {n_out} value(s) outside [{self.lo}, {self.hi}], first {float(flat[i])!r} "
                             f"at row {i}")
        return out, n_out
