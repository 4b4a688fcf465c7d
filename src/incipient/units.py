"""Time constants used across the package (seconds), so that "a day" is written once, and a time in
seconds since 1970 UTC as a person reads it."""

import math

__all__ = ["MINUTE_S", "HOUR_S", "DAY_S", "WEEK_S", "YEAR_S", "EPOCH_FROM_S", "time_origin", "utc_text", "format_time",
           "local_days", "local_day_index"]

MINUTE_S = 60.0
HOUR_S = 3_600.0
DAY_S = 86_400.0
WEEK_S = 7 * DAY_S
#: a year of 365 days (the fault rates "per year" of the coil studies)
YEAR_S = 365.0 * DAY_S
#: times from this many seconds on are dates (seconds since 1970 UTC, from September 2001); smaller ones are
#: a record's own seconds from its start (a simulation's)
EPOCH_FROM_S = 1e9


def time_origin(t0_s):
    """A figure's time zero for a record whose first sample is at ``t0_s``: the midnight (UTC) before it for
    dated data (:data:`EPOCH_FROM_S`), else 0."""
    return float(math.floor(t0_s / DAY_S) * DAY_S) if t0_s >= EPOCH_FROM_S else 0.0


def time_axis(t0_s, time_zone=None):
    """(origin, label suffix) of a figure's time axis for a record whose first sample is at ``t0_s``: the
    midnight before it, the unit's local midnight where ``time_zone`` names a zone, with ' since
    2025-10-27 00:00 CDT' (UTC's midnight and ' ... 00:00 UTC' without a zone); (0, '') for undated data."""
    import datetime as dt

    origin = time_origin(t0_s)
    if not origin:
        return 0.0, ""
    if time_zone in (None, "UTC"):
        return origin, f" since {dt.datetime.fromtimestamp(origin, dt.timezone.utc):%Y-%m-%d} 00:00 UTC"
    origin = float(local_days([float(t0_s)], time_zone)[0][0])
    return origin, f" since {format_time(origin, True, time_zone)}"


def format_time(t_s, dated, time_zone=None):
    """``t_s`` as a person reads it: a date and time when ``dated`` (seconds since 1970), in ``time_zone``
    with its abbreviation ('2024-11-25 12:00 CST') or else UTC; 'day D.DD' of the record otherwise; '–' for
    no time."""
    if t_s is None or not math.isfinite(t_s):
        return "–"
    if dated and time_zone not in (None, "UTC"):
        import datetime as dt
        from zoneinfo import ZoneInfo

        return dt.datetime.fromtimestamp(float(t_s), ZoneInfo(time_zone)).strftime("%Y-%m-%d %H:%M %Z")
    if dated:
        import time

        return time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(t_s))
    return f"day {t_s / DAY_S:.2f}"


def local_days(t_s, time_zone):
    """Per time (s since 1970, UTC): the start of its local day in ``time_zone`` and that day's length, s."""
    import numpy as np
    import pandas as pd

    naive = pd.to_datetime(np.asarray(t_s, dtype=float), unit="s", utc=True).tz_convert(time_zone) \
        .tz_localize(None).normalize()  # the local date's midnight, as a wall-clock time
    first = np.ones(naive.size, dtype=bool)  # a midnight that occurs twice: the first; one that does not: later

    def utc_s(wall):
        at = wall.tz_localize(time_zone, ambiguous=first, nonexistent="shift_forward").tz_convert("UTC")
        return at.tz_localize(None).to_numpy().astype("datetime64[s]").astype(np.int64).astype(float)

    s = utc_s(naive)
    e = utc_s(naive + pd.Timedelta(days=1))
    return s, e - s


def local_day_index(t_s, time_zone):
    """The local days in ``time_zone`` that the times ``t_s`` (s since 1970, UTC) fall on: (each day's start,
    its length in s, the day of each time as an index into them), found per quarter hour (every zone's
    offset is a whole number of quarter hours)."""
    import numpy as np

    quarter, at = np.unique(np.floor(np.asarray(t_s, dtype=float) / 900.0), return_inverse=True)
    start, length = local_days(quarter * 900.0, time_zone)
    days, first, day_of_quarter = np.unique(start, return_index=True, return_inverse=True)
    return days, length[first], day_of_quarter[at]


def time_text(t_s, time_zone=None):
    """:func:`utc_text`, led by the local time where ``time_zone`` names a zone other than UTC (a trend-log
    unit's): '2025-11-20 00:00:00 CST (2025-11-20 06:00:00 UTC, 1763618400 s)'; without a zone, a time
    before :data:`EPOCH_FROM_S` is a record's own seconds, with its day: '5356800 s (day 62.00)'."""
    if time_zone in (None, "UTC"):
        if math.isfinite(t_s) and abs(t_s) < EPOCH_FROM_S and time_zone is None:
            return f"{t_s:.10g} s (day {t_s / DAY_S:.2f})"
        return utc_text(t_s)
    import datetime as _dt
    from zoneinfo import ZoneInfo

    try:
        local = _dt.datetime.fromtimestamp(float(t_s), ZoneInfo(time_zone)).strftime("%Y-%m-%d %H:%M:%S %Z")
    except (OverflowError, OSError, ValueError):
        return utc_text(t_s)
    return f"{local} ({utc_text(t_s).replace(' UTC (', ' UTC, ')}"


def utc_text(t_s):
    """'2017-08-03 04:00:00 UTC (1501732800 s)' for ``t_s`` seconds since 1970-01-01 UTC (messages name
    times this way: the date for a person, the number as it is in the data)."""
    import datetime as _dt

    try:
        stamp = _dt.datetime.fromtimestamp(float(t_s), _dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    except (OverflowError, OSError, ValueError):
        return f"{t_s:.10g} s"
    return f"{stamp} ({t_s:.10g} s)"
