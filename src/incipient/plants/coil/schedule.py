"""Schedules of the loop's commanded inputs: the outlet-air set point T_aoD (the paper's disturbance,
12-30 degC) and the commanded air flow of a variable-air-volume fan (fraction of the coil's nominal)."""

from dataclasses import dataclass

import numpy as np

from ..._validate import finite_array, positive

__all__ = ["SetPointSchedule", "AirFlowSchedule", "SET_POINT_RANGE_DEGC", "AIR_FLOW_RANGE"]

SET_POINT_RANGE_DEGC = (12.0, 30.0)  # §4.2: "T_aoD changes between 12 and 30 degC"
AIR_FLOW_RANGE = (0.3, 1.2)  # fraction of nominal: VAV turndown to 30 %, 20 % above nominal at most


def _check(what, unit, allowed, lo_name, lo, hi_name, hi, hold_s, values):
    a, b = allowed
    for name, v in ((lo_name, lo), (hi_name, hi)):
        if not (np.isfinite(v) and a <= v <= b):
            raise ValueError(f"{name} = {v!r} is outside the allowed {what} range [{a}, {b}] {unit}")
    if not lo <= hi:
        raise ValueError(f"{lo_name} must not exceed {hi_name}, got {lo!r} > {hi!r}")
    h0, h1 = hold_s
    positive("hold_s[0]", h0)
    if not h1 >= h0:
        raise ValueError(f"hold_s must be (min, max) with max >= min, got {hold_s!r}")
    if values is not None:
        v = finite_array(f"{what} values", values)
        bad = (v < a) | (v > b)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"{what} {float(v[i])!r} {unit} at row {i} is outside the allowed range [{a}, {b}]")


def _sample(what, lo, hi, hold_s, values, t_s, rng):
    n = t_s.size
    if values is not None:
        v = np.asarray(values, dtype=float)
        if v.size != n:
            raise ValueError(f"{what} values must have one value per output step ({n}), got {v.size}")
        return v.copy()
    if lo == hi:
        return np.full(n, float(lo))
    span = float(t_s[-1] - t_s[0]) if n > 1 else 0.0
    n_steps = int(span / hold_s[0]) + 2
    holds = rng.uniform(hold_s[0], hold_s[1], n_steps)
    levels = rng.uniform(lo, hi, n_steps)
    edges = t_s[0] + np.concatenate([[0.0], np.cumsum(holds)])
    return levels[np.searchsorted(edges, t_s, side="right") - 1]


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
        _check("set point", "degC", SET_POINT_RANGE_DEGC, "lo_degc", self.lo_degc, "hi_degc", self.hi_degc,
               self.hold_s, self.values)

    @classmethod
    def constant(cls, value_degc):
        return cls(lo_degc=value_degc, hi_degc=value_degc)

    def sample(self, t_s, rng):
        """Set point at each time ``t_s`` (s, increasing, from 0); random steps draw from ``rng``."""
        return _sample("set point", self.lo_degc, self.hi_degc, self.hold_s, self.values, t_s, rng)


@dataclass(frozen=True)
class AirFlowSchedule:
    """Commanded air flow, fraction of the coil's nominal: constant ``lo`` = ``hi`` = 1 by default; random
    steps between ``lo`` and ``hi`` held ``hold_s`` (1-6 h by default) excite the air-flow direction for
    identification (a VAV fan moves it with the load); or explicit ``values``."""

    lo: float = 1.0
    hi: float = 1.0
    hold_s: tuple = (3600.0, 6 * 3600.0)
    values: tuple | None = None

    def __post_init__(self):
        _check("air flow", "x nominal", AIR_FLOW_RANGE, "lo", self.lo, "hi", self.hi, self.hold_s, self.values)

    def sample(self, t_s, rng):
        return _sample("air flow", self.lo, self.hi, self.hold_s, self.values, t_s, rng)
