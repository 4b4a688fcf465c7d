"""Set-point schedules for the outlet-air temperature T_aoD (the paper's disturbance: 12-30 degC)."""

from dataclasses import dataclass

import numpy as np

from ..._validate import finite_array, positive

__all__ = ["SetPointSchedule", "SET_POINT_RANGE_DEGC"]

SET_POINT_RANGE_DEGC = (12.0, 30.0)  # §4.2: "T_aoD changes between 12 and 30 degC"


@dataclass(frozen=True)
class SetPointSchedule:
    """Random steps of T_aoD, uniform in [lo_degc, hi_degc], each held for a time drawn uniformly from
    ``hold_s`` (default 15-60 min), or the explicit ``values`` (one per output step).  Every value must lie
    in the allowed range SET_POINT_RANGE_DEGC."""

    lo_degc: float = 12.0
    hi_degc: float = 30.0
    hold_s: tuple = (900.0, 3600.0)
    values: tuple | None = None

    def __post_init__(self):
        lo, hi = SET_POINT_RANGE_DEGC
        for name in ("lo_degc", "hi_degc"):
            v = getattr(self, name)
            if not (np.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"{name} = {v!r} is outside the allowed set-point range [{lo}, {hi}] degC")
        if not self.lo_degc <= self.hi_degc:
            raise ValueError(f"lo_degc must not exceed hi_degc, got {self.lo_degc!r} > {self.hi_degc!r}")
        h0, h1 = self.hold_s
        positive("hold_s[0]", h0)
        if not h1 >= h0:
            raise ValueError(f"hold_s must be (min, max) with max >= min, got {self.hold_s!r}")
        if self.values is not None:
            v = finite_array("set point values", self.values)
            bad = (v < lo) | (v > hi)
            if bad.any():
                i = int(np.argmax(bad))
                raise ValueError(f"set point {float(v[i])!r} degC at row {i} is outside the allowed range [{lo}, {hi}]")

    @classmethod
    def constant(cls, value_degc):
        return cls(lo_degc=value_degc, hi_degc=value_degc)

    def sample(self, t_s, rng):
        """Set point at each time ``t_s`` (s, increasing, from 0); random steps draw from ``rng``."""
        n = t_s.size
        if self.values is not None:
            v = np.asarray(self.values, dtype=float)
            if v.size != n:
                raise ValueError(f"set point values must have one value per output step ({n}), got {v.size}")
            return v.copy()
        if self.lo_degc == self.hi_degc:
            return np.full(n, float(self.lo_degc))
        span = float(t_s[-1] - t_s[0]) if n > 1 else 0.0
        n_steps = int(span / self.hold_s[0]) + 2
        holds = rng.uniform(self.hold_s[0], self.hold_s[1], n_steps)
        levels = rng.uniform(self.lo_degc, self.hi_degc, n_steps)
        edges = t_s[0] + np.concatenate([[0.0], np.cumsum(holds)])
        return levels[np.searchsorted(edges, t_s, side="right") - 1]
