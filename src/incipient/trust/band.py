"""A band calibrated on fault-free data: how large f_hat reads when there is no fault.

``incipient fit`` runs the estimator on held-out fault-free data (true f = 0), where every f_hat is
spurious: model error and noise passed through the observer.  Its statistics over the valid samples give
the band f_hat +- half_width that an estimate carries: half_width = ``factor`` x the ``level`` quantile of
|f_hat|.  The default factor 1.5 is a margin for what a calibration of a few days cannot show: its samples
are strongly autocorrelated (a few FEF time constants of independent information), and the season, load
and weather of later data differ from it.  The half-width is also the smallest fault the estimator can
tell from no fault.
"""

from dataclasses import asdict, dataclass

import numpy as np

from .._validate import in_range, positive
from ..units import DAY_S

__all__ = ["FaultBand", "calibrate_band"]


@dataclass(frozen=True)
class FaultBand:
    """Spurious-f_hat statistics on fault-free data and the band they give (fault units).

    ``rms``: RMS of f_hat; ``quantile``: the ``level`` quantile of |f_hat|; ``half_width`` = factor x
    quantile; ``drift_per_day``: slope of a straight line through f_hat; ``n_samples`` valid samples of
    ``duration_s`` of data; ``coverage``: share of those samples with 0 inside the band;
    ``part_quantiles``: the ``level`` quantile of |f_hat| on each part of the fault-free data alone (their
    spread is how much the stretch of data matters)."""

    half_width: float
    rms: float
    quantile: float
    level: float
    factor: float
    drift_per_day: float
    n_samples: int
    duration_s: float
    coverage: float
    part_quantiles: tuple = ()

    @property
    def smallest_detectable(self):
        """The smallest |fault| whose estimate leaves the band around zero."""
        return self.half_width

    def bounds(self, f_hat):
        """(f_hat_lo, f_hat_hi) per sample."""
        f = np.asarray(f_hat, dtype=float)
        return f - self.half_width, f + self.half_width

    def to_dict(self):
        return asdict(self)

    @classmethod
    def from_dict(cls, d):
        return cls(**d)


def calibrate_band(runs, level=0.95, factor=1.5, parts=None):
    """The :class:`FaultBand` of f_hat estimated on fault-free data.

    ``runs``: a list of (t_s, f_hat, valid) arrays, one per fault-free record (each estimated from its own
    start); the statistics pool their valid samples, and the drift is the slope within records (each
    record's mean removed) per day.  ``parts``: per run, the part of the data it belongs to (e.g. the
    fold: a fold's blocks of several segments are one part); ``part_quantiles`` are per part, in order of
    first appearance (default: each run its own part)."""
    in_range("level", level, 0.0, 1.0)
    positive("factor", factor)
    fs, ts, n_valid, duration = [], [], 0, 0.0
    by_part = {}
    for i, (t, f, v) in enumerate(runs):
        v = np.asarray(v, dtype=bool)
        fv, tv = np.asarray(f, dtype=float)[v], np.asarray(t, dtype=float)[v]
        if fv.size:
            by_part.setdefault(i if parts is None else parts[i], []).append(fv)
            fs.append(fv)
            ts.append((tv - tv.mean()) / DAY_S)
            duration += float(np.ptp(tv))
            n_valid += fv.size
    if n_valid < 2:
        raise ValueError("no valid fault-free samples to calibrate the band on (the validation data are too short "
                         "for the estimator to settle, or the fault input has no authority there)")
    f_all = np.concatenate(fs)
    q = float(np.quantile(np.abs(f_all), level))
    half = factor * q
    tc = np.concatenate(ts)
    fc = np.concatenate([f - f.mean() for f in fs])
    drift = float(np.sum(tc * fc) / np.sum(tc * tc)) if np.sum(tc * tc) > 0 else 0.0
    part_q = tuple(float(np.quantile(np.abs(np.concatenate(p)), level)) for p in by_part.values())
    return FaultBand(half, float(np.sqrt(np.mean(f_all ** 2))), q, float(level), float(factor), drift, int(n_valid),
                     duration, float(np.mean(np.abs(f_all) <= half)), part_q)
