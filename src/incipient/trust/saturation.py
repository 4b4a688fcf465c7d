"""The range the fault estimate can reach, and whether it sits at its edge.

f_hat = FEF(nu) G_n / D (Eq. 12, 15) with nu the switching term, bounded by the relay's levels (or +-M for
sign switching); the FEF is a low-pass of unit gain without overshoot, so f_hat stays inside
G_n / D * FEF(0) * [low, high].  An estimate at that edge is the estimator's limit, not the fault's size.
The same holds for a gain channel (f a fraction, x = x_0 (1 + D f)): f_hat is scaled alike, and the
estimator refuses settings whose injection would drive the channel's multiplier 1 + v to zero or below.
"""

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["reachable_range", "SaturationReport", "saturation_report", "at_limit", "limit_sides", "AT_LIMIT_MARGIN",
           "reach_short_of_limit", "SATURATION_MAX_FRACTION"]

#: f_hat within this share of the reachable range's width of an end is at the estimator's limit
AT_LIMIT_MARGIN = 0.05
#: f_hat at its limit for more than this share of the valid time is flagged (never silent)
SATURATION_MAX_FRACTION = 0.01


def reachable_range(estimator):
    """(lo, hi): the interval f_hat cannot leave (fault units)."""
    levels = estimator.switching.levels
    scale = estimator.injection_gain / estimator.fault_gain * estimator.fef.dc_gain
    ends = sorted(scale * np.asarray(levels, dtype=float))
    return float(ends[0]), float(ends[1])


@dataclass(frozen=True)
class SaturationReport:
    """Share of valid samples with f_hat within ``margin`` (of the range's width) of an end of the reachable
    range; ``saturated`` when that share exceeds ``max_fraction``."""

    lo: float
    hi: float
    fraction_at_limit: float
    saturated: bool
    margin: float
    max_fraction: float

    def to_dict(self):
        return asdict(self)


def reach_short_of_limit(rng, margin=AT_LIMIT_MARGIN):
    """The largest |f_hat| outside the at-limit zone of the range ``rng`` = (lo, hi) (:func:`at_limit`), on
    the side that reaches further: what f_hat can say of a fault's size before it is the estimator's limit."""
    lo, hi = float(rng[0]), float(rng[1])
    m = margin * (hi - lo)
    return max(hi - m, -(lo + m))


def limit_sides(f_hat, rng, margin=AT_LIMIT_MARGIN):
    """(at the lower edge, at the upper edge): where ``f_hat`` is within ``margin`` of the range's width
    of each end of the reachable range ``rng``."""
    lo, hi = rng
    w = margin * (hi - lo)
    f = np.asarray(f_hat, dtype=float)
    return f <= lo + w, f >= hi - w


def at_limit(f_hat, rng, margin=AT_LIMIT_MARGIN):
    """Where ``f_hat`` sits at either edge of its reachable range (:func:`limit_sides`)."""
    low, high = limit_sides(f_hat, rng, margin)
    return low | high


def saturation_report(f_hat, valid, rng, margin=AT_LIMIT_MARGIN, max_fraction=SATURATION_MAX_FRACTION):
    """:class:`SaturationReport` of ``f_hat`` over its ``valid`` samples against the range ``rng``."""
    near = at_limit(f_hat, rng, margin)
    valid = np.asarray(valid, dtype=bool)
    n = int(valid.sum())
    frac = float((near & valid).sum() / n) if n else 0.0
    return SaturationReport(rng[0], rng[1], frac, frac > max_fraction, margin, max_fraction)
