"""When will the fault estimate reach a limit?  A straight-line trend of f̂'s daily means and its prediction
interval.

The samples of f̂ are strongly autocorrelated (the fault estimation filter smooths over hours), so a line
fitted to them would claim far more certainty than the data hold.  The regression unit is therefore the
day: the mean of f̂ over each day's valid samples (a day counts when at least ``min_day_fraction`` of it is
valid), over the last ``window_days`` days.  Ordinary least squares gives the line f = a + b t; the time
the limit is reached is where the line meets it, and its interval is the set of times at which the limit
lies inside the ``level`` prediction interval of a daily mean (inverse prediction, Fieller's method, with
Student's t on n - 2 degrees of freedom from :mod:`scipy.stats`).  When the slope is not significant at
that level the interval is unbounded, and the forecast says "no trend" rather than a number.
"""

import math
from dataclasses import asdict, dataclass

import numpy as np

from .._validate import in_range, positive
from ..units import DAY_S

__all__ = ["Forecast", "forecast_crossing", "unit_forecast", "daily_means", "DEFAULT_WINDOW_DAYS", "DEFAULT_LEVEL"]

#: days of history the trend is fitted over
DEFAULT_WINDOW_DAYS = 28.0
#: the prediction interval's probability
DEFAULT_LEVEL = 0.95
#: a day enters the regression when at least this share of its samples is valid
DEFAULT_MIN_DAY_FRACTION = 0.25
#: fewest daily means a trend is fitted to
MIN_DAYS = 5
#: a unit's default limit (its alarm's level) lies on the side of the mean f̂ over this many last days
SIDE_DAYS = 7.0

#: what a forecast can say: the limit will be reached (a number), or why there is no number
STATUSES = ("crossing", "beyond", "no trend", "away", "too few days", "out of reach")


@dataclass(frozen=True)
class Forecast:
    """The forecast of f̂ reaching ``limit`` (fault units), made at ``as_of_t_s`` (the last sample).

    ``status``: 'crossing' (``days`` with the interval ``days_lo``..``days_hi``, from ``as_of_t_s``),
    'beyond' (the last daily mean, or the trend line now, is past the limit already), 'no trend' (the slope is not significant at ``level``), 'away' (a significant trend
    away from the limit), 'too few days' (fewer than the days needed) or 'out of reach' (the limit lies
    beyond the range f̂ can reach, ``reach``: no trend can get there).  ``slope_per_day`` and its
    standard error, ``p_value`` (two-sided, slope = 0), ``n_days`` used, ``last_mean`` (the last daily mean)
    and ``current`` (the line at ``as_of_t_s``) describe the fit (NaN where there was none)."""

    status: str
    limit: float
    days: float = math.nan
    days_lo: float = math.nan
    days_hi: float = math.nan
    slope_per_day: float = math.nan
    slope_stderr: float = math.nan
    p_value: float = math.nan
    n_days: int = 0
    window_days: float = DEFAULT_WINDOW_DAYS
    level: float = DEFAULT_LEVEL
    as_of_t_s: float = math.nan
    last_mean: float = math.nan
    current: float = math.nan
    reach: tuple | None = None
    days_with_valid: int = 0
    best_day_fraction: float = math.nan
    min_day_fraction: float = DEFAULT_MIN_DAY_FRACTION

    @property
    def has_number(self):
        return self.status == "crossing"

    def sentence(self, fmt=".3g"):
        """One line for a person: "limit 0.15 expected in 140 days (95 %: 110-190)", or why not."""
        lim = f"limit {self.limit:{fmt}}"
        pct = f"{100 * self.level:g} %"
        if self.status == "crossing":
            d = ".1f" if self.days_hi - self.days_lo < 3 else ".0f"  # a narrow interval keeps a decimal
            days = format(self.days, d)
            return (f"{lim} expected in {days} day{'' if days == '1' else 's'} "
                    f"({pct}: {self.days_lo:{d}}–{self.days_hi:{d}})")
        if self.status == "beyond":
            side = 1.0 if self.limit > 0 else -1.0
            past_mean = side * (self.last_mean - self.limit) >= 0
            past_line = not math.isnan(self.current) and side * (self.current - self.limit) >= 0
            if past_mean or not past_line:
                line = "" if math.isnan(self.current) else f", the trend line {self.current:{fmt}}"
                return f"{lim} already reached: the last daily mean of f̂ is {self.last_mean:{fmt}}{line}"
            return (f"{lim} already reached by the trend line ({self.current:{fmt}} now); the last daily mean of "
                    f"f̂, {self.last_mean:{fmt}}, is not yet past it")
        if self.status == "no trend":
            return (f"{lim}: no trend — the slope over {self.n_days} daily means of f̂ ({self.slope_per_day:+{fmt}} "
                    f"per day) is not significant at {pct}")
        if self.status == "out of reach":
            lo, hi = self.reach
            return (f"{lim}: out of reach — f̂ cannot leave [{lo:{fmt}}, {hi:{fmt}}] with these estimator settings "
                    "(raise the injection gain, or lower the alarm threshold)")
        if self.status == "away":
            return f"{lim}: not approaching — f̂ moves away from it ({self.slope_per_day:+{fmt}} per day)"
        text = (f"{lim}: too few days of valid data for a trend ({self.n_days} with at least "
                f"{100 * self.min_day_fraction:g} % of their samples valid, need {MIN_DAYS})")
        if self.days_with_valid > self.n_days and math.isfinite(self.best_day_fraction) \
                and self.best_day_fraction < self.min_day_fraction:
            # every day has valid samples, but none enough: a unit valid only while, say, its heater runs
            text += (f"; {self.days_with_valid} days have valid samples, but at most "
                     f"{100 * self.best_day_fraction:.1f} % of a day's: the estimate is valid too rarely here for a "
                     "daily trend")
        return text

    def to_dict(self):
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()} | {"sentence": self.sentence()}


def daily_means(t_s, f_hat, valid, sample_time_s, min_day_fraction=DEFAULT_MIN_DAY_FRACTION, time_zone=None):
    """(day midpoints in days, daily means of f̂ over its valid samples) for the days with at least
    ``min_day_fraction`` of a day's samples valid.  Days are counted from t = 0 (``t_s // 86400``), or, with
    a ``time_zone``, are that zone's local days (a unit's occupied day is then one day; a day of 23 or 25
    hours at a clock change counts its own samples)."""
    mid, means, share = _daily(t_s, f_hat, valid, sample_time_s, time_zone)
    keep = share >= min_day_fraction
    return mid[keep], means[keep]


def _daily(t_s, f_hat, valid, sample_time_s, time_zone=None):
    """(day midpoints, daily means of f̂ over the valid samples, each day's valid share of its samples)
    over the days with a valid sample (:func:`daily_means`)."""
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(valid, dtype=bool) & np.isfinite(np.asarray(f_hat, dtype=float))
    if not v.any():
        return np.zeros(0), np.zeros(0), np.zeros(0)
    if time_zone is None:
        day = np.floor(t[v] / DAY_S).astype(np.int64)
        days, idx, counts = np.unique(day, return_inverse=True, return_counts=True)
        mid, seconds = days + 0.5, np.full(days.size, DAY_S)
    else:
        from ..units import local_day_index

        start, seconds, idx = local_day_index(t[v], time_zone)
        counts = np.bincount(idx, minlength=start.size)
        mid = (start + 0.5 * seconds) / DAY_S
    sums = np.bincount(idx, weights=np.asarray(f_hat, dtype=float)[v], minlength=mid.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        return mid, sums / counts, counts / (seconds / sample_time_s)


def forecast_crossing(t_s, f_hat, valid, limit, sample_time_s, window_days=DEFAULT_WINDOW_DAYS,
                      level=DEFAULT_LEVEL, min_day_fraction=DEFAULT_MIN_DAY_FRACTION, time_zone=None):
    """The :class:`Forecast` of f̂ reaching ``limit`` (its sign says from which side: a negative limit for a
    negative fault) from the samples ``t_s`` (s), ``f_hat``, ``valid`` (arrays of one length, time order),
    fitting the last ``window_days`` of them (module docstring); daily means over ``time_zone``'s local days
    where given (:func:`daily_means`)."""
    from scipy import stats

    positive("window_days", window_days)
    in_range("level", level, 0.0, 1.0)
    if not math.isfinite(limit) or limit == 0:
        raise ValueError(f"limit must be a finite, non-zero fault size, got {limit!r}")
    t = np.asarray(t_s, dtype=float)
    base = {"limit": float(limit), "window_days": float(window_days), "level": float(level)}
    if t.size == 0:
        return Forecast("too few days", **base)
    as_of = float(t[-1])
    keep = t > as_of - window_days * DAY_S
    mid, means, share = _daily(t[keep], np.asarray(f_hat)[keep], np.asarray(valid)[keep], sample_time_s, time_zone)
    enough = share >= min_day_fraction
    x, y = mid[enough], means[enough]
    base.update(as_of_t_s=as_of, n_days=int(x.size), last_mean=float(y[-1]) if y.size else math.nan,
                days_with_valid=int(mid.size), best_day_fraction=float(share.max()) if share.size else math.nan,
                min_day_fraction=float(min_day_fraction))
    if x.size < MIN_DAYS:
        return Forecast("too few days", **base)
    side = math.copysign(1.0, limit)
    fit = stats.linregress(x, y)
    now = as_of / DAY_S
    b = float(fit.slope)
    base.update(slope_per_day=b, slope_stderr=float(fit.stderr), p_value=float(fit.pvalue),
                current=float(fit.intercept + b * now))
    n = x.size
    q = float(stats.t.ppf(0.5 + level / 2, n - 2))
    resid = y - (fit.intercept + b * x)
    s2 = float(resid @ resid) / (n - 2)
    sxx = float(((x - x.mean()) ** 2).sum())
    # inverse prediction: times u (from the mean day) where (d - b u)^2 = q^2 s^2 (1 + 1/n + u^2 / sxx)
    d = limit - float(y.mean())
    A = b * b - q * q * s2 / sxx
    significant = A > 0  # otherwise the slope's interval holds zero: no significant trend
    if side * (y[-1] - limit) >= 0 or (significant and side * (base["current"] - limit) >= 0):
        return Forecast("beyond", **base)
    if not significant:
        return Forecast("no trend", **base)
    if side * b <= 0:
        return Forecast("away", **base)
    C = d * d - q * q * s2 * (1 + 1 / n)
    disc = (d * b) ** 2 - A * C
    root = math.sqrt(max(disc, 0.0))
    u_lo, u_hi = sorted(((d * b - root) / A, (d * b + root) / A))
    mean_day = float(x.mean())
    crossing = mean_day + d / b
    return Forecast("crossing", days=crossing - now, days_lo=max(mean_day + u_lo - now, 0.0),
                    days_hi=mean_day + u_hi - now, **base)


def unit_forecast(spec, t_s, f_hat, valid, limit=None, window_days=DEFAULT_WINDOW_DAYS, level=DEFAULT_LEVEL):
    """The :class:`Forecast` for a unit (``spec`` a :class:`~incipient.monitor.MonitorSpec`) over its
    history arrays toward ``limit``.  Without a limit: the f̂ at which the unit's alarm is raised (its
    threshold plus the band's half-width), on the alarm's side where the fault can take one sign only, else
    on the side of the mean of the last :data:`SIDE_DAYS` days' valid samples (negative when it is below zero); ``None`` when there is neither a limit nor an alarm; 'out of
    reach' when the limit lies beyond the range f̂ can reach with the unit's estimator.  Samples where f̂
    sits at the edge of that range stay in the trend: there the fault is at least that large (a model that
    has run off in free run, which can pin f̂ at an edge for weeks, makes its samples not valid)."""
    from ..trust.saturation import reachable_range

    reach = reachable_range(spec.estimator)
    f_hat = np.asarray(f_hat, dtype=float)
    valid = np.asarray(valid, dtype=bool)
    if limit is None:
        if spec.alarm is None:
            return None
        band = None if spec.trust is None else spec.trust.band
        t = np.asarray(t_s, dtype=float)
        recent = valid & (t > t[-1] - min(SIDE_DAYS, window_days) * DAY_S) if t.size else np.zeros(0, bool)
        side = -1.0 if recent.any() and float(np.mean(f_hat[recent])) < 0 else 1.0
        if spec.alarm.side:  # a fault that can only take one sign ([fault] direction)
            side = float(spec.alarm.side)
        limit = side * spec.alarm.f_hat_level(None if band is None else band.half_width)
    if not reach[0] <= limit <= reach[1]:
        return Forecast("out of reach", float(limit), window_days=window_days, level=level,
                        as_of_t_s=float(t_s[-1]) if len(t_s) else math.nan, reach=reach)
    from .unit import unit_time_zone  # the unit's own days (a trend log's zone)

    return forecast_crossing(t_s, f_hat, valid, limit, spec.sample_time_s, window_days, level,
                             time_zone=unit_time_zone(spec))
