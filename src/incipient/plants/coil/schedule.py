"""Schedules of the loop's commanded inputs: the outlet-air set point T_aoD (the paper's disturbance,
12-30 degC) and the commanded air flow of a variable-air-volume fan (fraction of the coil's nominal).

A random schedule is a stream of holds drawn one after the other; its phase (the level in progress and
when its hold ends) and the generator's state are all it needs to continue, so a run split into calls
gives the same values as one call (see :meth:`SetPointSchedule.draw`)."""

from dataclasses import dataclass

import numpy as np

from ..._validate import finite_array, positive
from ...units import HOUR_S, MINUTE_S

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


def _random_steps(lo, hi, hold_s, t_s, rng, phase):
    """Levels at the increasing times ``t_s`` of a random-step process continuing ``phase``.

    The process is a sequence of holds, each a (duration, level) pair drawn from ``rng`` in that order
    (duration uniform in ``hold_s``, level uniform in [lo, hi]); hold i+1 starts when hold i ends, the end
    times being summed one hold after the other.  A hold is drawn only once a time reaches the end of the
    previous one, and ``rng`` is left just after the last hold drawn, so the levels and the generator do
    not depend on how the times are split into calls.  ``phase`` is None (the first hold starts at
    ``t_s[0]``) or ``{"level": ..., "until_s": ...}`` of the hold in progress.  Returns (levels, phase).
    """
    t_last = float(t_s[-1])
    if phase is None:
        end, level = float(t_s[0]), np.nan  # a hold ending at the first time: the first is drawn at once
    else:
        end, level = float(phase["until_s"]), float(phase["level"])
    h0, h1 = float(hold_s[0]), float(hold_s[1])
    mean = 0.5 * (h0 + h1)
    ends, levels = [np.array([end])], [np.array([level])]
    before = m = None
    while end <= t_last:
        # draw holds in blocks (no more than can be needed to pass t_last); the unused tail of the last
        # block is given back below
        span = t_last - end
        m = int(min(span / h0, 1.1 * span / mean + 16.0)) + 1
        before = rng.bit_generator.state
        u = rng.random(2 * m)
        e = np.cumsum(np.r_[end, h0 + (h1 - h0) * u[0::2]])[1:]  # sequential sums, as one by one
        ends.append(e)
        levels.append(lo + (hi - lo) * u[1::2])
        end = float(e[-1])
    ends, levels = np.concatenate(ends), np.concatenate(levels)
    idx = np.searchsorted(ends, t_s, side="right")  # hold i covers [ends[i-1], ends[i])
    j = int(idx[-1])
    unused = ends.size - 1 - j  # drawn beyond the hold in progress at t_last: all in the last block
    if unused:
        rng.bit_generator.state = before
        rng.random(2 * (m - unused))
    return levels[idx], {"level": float(levels[j]), "until_s": float(ends[j])}


def _draw(what, lo, hi, hold_s, values, t_s, rng, phase):
    n = t_s.size
    if values is not None:
        v = np.asarray(values, dtype=float)
        if v.size != n:
            raise ValueError(f"{what} values must have one value per output step ({n}), got {v.size}")
        return v.copy(), phase
    if lo == hi:
        return np.full(n, float(lo)), phase
    if n == 0:
        return np.empty(0), phase
    return _random_steps(float(lo), float(hi), hold_s, np.asarray(t_s, dtype=float), rng, phase)


@dataclass(frozen=True)
class SetPointSchedule:
    """Random steps of T_aoD, uniform in [lo_degc, hi_degc], each held for a time drawn uniformly from
    ``hold_s`` (default 15-60 min), or the explicit ``values`` (one per output step).  Every value must lie
    in the allowed range SET_POINT_RANGE_DEGC."""

    lo_degc: float = 12.0
    hi_degc: float = 30.0
    hold_s: tuple = (15 * MINUTE_S, HOUR_S)
    values: tuple | None = None

    def __post_init__(self):
        _check("set point", "degC", SET_POINT_RANGE_DEGC, "lo_degc", self.lo_degc, "hi_degc", self.hi_degc,
               self.hold_s, self.values)

    @classmethod
    def constant(cls, value_degc):
        return cls(lo_degc=value_degc, hi_degc=value_degc)

    def sample(self, t_s, rng):
        """Set point at each time ``t_s`` (s, increasing); random steps draw from ``rng``, the first hold
        starting at ``t_s[0]``."""
        return self.draw(t_s, rng)[0]

    def draw(self, t_s, rng, phase=None):
        """(set point at each time ``t_s``, phase at the last): continues the hold in progress ``phase``
        (``{"level": ..., "until_s": ...}`` from a previous call, None to start a hold at ``t_s[0]``)
        and leaves ``rng`` just after the last hold drawn, so that consecutive calls on consecutive
        times give exactly the values of one call on all of them.  Explicit or constant schedules draw
        nothing and return ``phase`` unchanged."""
        return _draw("set point", self.lo_degc, self.hi_degc, self.hold_s, self.values, t_s, rng, phase)


@dataclass(frozen=True)
class AirFlowSchedule:
    """Commanded air flow, fraction of the coil's nominal: constant ``lo`` = ``hi`` = 1 by default; random
    steps between ``lo`` and ``hi`` held ``hold_s`` (1-6 h by default) excite the air-flow direction for
    identification (a VAV fan moves it with the load); or explicit ``values``."""

    lo: float = 1.0
    hi: float = 1.0
    hold_s: tuple = (HOUR_S, 6 * HOUR_S)
    values: tuple | None = None

    def __post_init__(self):
        _check("air flow", "x nominal", AIR_FLOW_RANGE, "lo", self.lo, "hi", self.hi, self.hold_s, self.values)

    def sample(self, t_s, rng):
        """Air flow at each time ``t_s``; see :meth:`SetPointSchedule.sample`."""
        return self.draw(t_s, rng)[0]

    def draw(self, t_s, rng, phase=None):
        """(air flow at each time ``t_s``, phase at the last); see :meth:`SetPointSchedule.draw`."""
        return _draw("air flow", self.lo, self.hi, self.hold_s, self.values, t_s, rng, phase)
