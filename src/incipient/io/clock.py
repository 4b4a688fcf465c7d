"""Time stamps of a trend log as nanoseconds since 1970-01-01 UTC.

Numbers are seconds since 1970 UTC (as in incipient's own tables); with ``time_format = "unix-ms"``
milliseconds since 1970 UTC, with ``time_format = "excel"`` a spreadsheet's serial days (days since
1899-12-30, the fraction the time of day) in local wall-clock time.  Numbers that read as seconds would put
the log thousands of years ahead (milliseconds) or pack days of readings into a few seconds (serial days)
are an error that says which format they look like.  Text is parsed in the usual export
formats: ISO 8601 (``2017-09-20 13:05:00``, ``2017-09-20T13:05:00-04:00``), US ``9/20/2017 13:05`` with or
without seconds or an AM/PM, ``20-Sep-17 1:05 PM``, and day first ``20/09/2017 13:05`` or
``20.09.2017 13:05``; or the ``time_format`` given.  Slashed dates are month first unless a day above 12
says otherwise, or unless reading them day first makes the record span less than half the time (the
month-first reading of a day-first log of early-month days jumps a month at every midnight); a log that
cannot tell (every stamp on one date, days up to 12, or readings whose spans are within twice each
other) is read month first with a ``TrendLogWarning`` naming a row and both dates: set ``time_format``
for a day-first site (or to the month-first form, which silences it).  A stamp with an
offset (or ending in the zone's abbreviation, ``EDT``/``EST``) is exact.  A stamp without one is local
wall-clock time in ``time_zone``:

- the autumn hour that a daylight-saving change repeats is resolved by the order of the rows (for each
  point on its own): a stamp in that hour is the first (daylight-saving) occurrence until the wall clock
  steps back or the same stamp comes again; from there on it is the second (standard-time) occurrence;
- a stamp in the spring hour that does not exist is an error naming its row (the hour itself is simply
  absent from a log, and in UTC nothing is missing).
"""

import re

import numpy as np

__all__ = ["stamps_ns", "TimeStampError", "NUMERIC_FORMATS"]

_FORMATS = ("ISO8601", "%m/%d/%Y %H:%M:%S", "%m/%d/%Y %H:%M", "%m/%d/%Y %I:%M:%S %p", "%m/%d/%Y %I:%M %p",
            "%m/%d/%y %H:%M:%S", "%m/%d/%y %H:%M", "%m/%d/%y %I:%M:%S %p", "%m/%d/%y %I:%M %p",
            "%d-%b-%y %I:%M:%S %p", "%d-%b-%y %I:%M %p", "%d-%b-%y %H:%M:%S", "%d-%b-%y %H:%M",
            "%Y/%m/%d %H:%M:%S", "%Y/%m/%d %H:%M",
            "%d/%m/%Y %H:%M:%S", "%d/%m/%Y %H:%M", "%d/%m/%y %H:%M:%S", "%d/%m/%y %H:%M",
            "%d.%m.%Y %H:%M:%S", "%d.%m.%Y %H:%M")
#: the day-first reading of each month-first format that can be mistaken for it
_DAY_FIRST = {f: f.replace("%m/%d", "%d/%m") for f in _FORMATS if f.startswith("%m/%d") and "%p" not in f}
_OFFSET = re.compile(r"(?:Z|[+-]\d\d:?\d\d)$")
_ABBREVIATION = re.compile(r"\s+([A-Z]{2,5})$")


class TimeStampError(ValueError):
    """A time stamp that cannot be read or placed; the message names the column and the row."""


def _abbreviations(zone, years):
    """The zone's abbreviations (``EST``, ``EDT``) in ``years`` -> their offset as text (``-05:00``)."""
    from datetime import datetime
    from zoneinfo import ZoneInfo

    z = ZoneInfo(zone)
    out = {"UTC": "+00:00", "GMT": "+00:00", "Z": "+00:00"}
    for year in years:
        for month in range(1, 13):
            d = datetime(year, month, 15, 12, tzinfo=z)
            minutes = int(d.utcoffset().total_seconds() // 60)
            out[d.tzname()] = f"{'+' if minutes >= 0 else '-'}{abs(minutes) // 60:02d}:{abs(minutes) % 60:02d}"
    return out


def _parse(text, name, first_row, time_format):
    """Parse the stamps ``text`` (strings, no blanks) with the first format that reads every one."""
    import pandas as pd

    formats = (time_format,) if time_format else _FORMATS
    best, best_n = None, -1
    for fmt in formats:
        got = pd.to_datetime(text, format=fmt, errors="coerce", utc=True)
        n = int(got.notna().sum())
        if n == len(text):
            if not time_format and fmt in _DAY_FIRST:
                other = pd.to_datetime(text, format=_DAY_FIRST[fmt], errors="coerce", utc=True)
                if other.notna().all() and 2 * _span(other) < _span(got):
                    return other
                if other.notna().all() and 2 * _span(got) >= _span(other) and not (other == got).all():
                    _warn_ambiguous(text, got, other, name, first_row, fmt)
            return got
        if n > best_n:
            best, best_n = got, n
    i = int(np.argmax(best.isna()))
    tried = f"the format {time_format!r}" if time_format else "ISO 8601 and the usual m/d/Y H:M[:S] [AM/PM] forms"
    raise TimeStampError(f"column {name!r}: cannot read the time stamp {text.iloc[i]!r} at row {first_row + i} "
                         f"(tried {tried}; set [reading] time_format)")


def _warn_ambiguous(text, got, other, name, first_row, fmt):
    """Both readings of slashed dates are valid and neither spans less than half the other's time."""
    import warnings

    from .trendlog import TrendLogWarning

    i = int(np.argmax((other != got).to_numpy()))
    warnings.warn(f"column {name!r}: the dates cannot tell day from month (row {first_row + i}: "
                  f"{text.iloc[i]!r}); read month first as {got[i]:%Y-%m-%d}, not {other[i]:%Y-%m-%d}. Set "
                  f"[reading] time_format = {_DAY_FIRST[fmt]!r} if the site writes the day first, or {fmt!r} "
                  f"to confirm month first", TrendLogWarning, stacklevel=4)


def _span(stamps):
    return float((stamps.max() - stamps.min()).total_seconds())


def _second_occurrence(local_ns, ambiguous, groups):
    """For the ambiguous rows (an autumn hour that the clock repeats): True where a row is the second,
    standard-time occurrence, by the order of the rows within each group."""
    second = np.zeros(len(local_ns), dtype=bool)
    state = {}  # group -> (last wall clock seen in the hour, stamps seen, stepped back)
    for i in np.flatnonzero(ambiguous):
        g = None if groups is None else groups[i]
        last, seen, back = state.get(g, (None, set(), False))
        w = int(local_ns[i])
        back = back or (last is not None and w < last) or w in seen
        second[i] = back
        seen.add(w)
        state[g] = (w, seen, back)
    return second


def stamps_ns(values, name, time_zone="UTC", time_format=None, groups=None, first_row=0, decimal="."):
    """The time column ``values`` as int64 nanoseconds since 1970 UTC (see the module docstring).

    ``groups`` (one label per row, e.g. the point of a long export) orders the repeated autumn hour within
    each group.  An empty or unreadable stamp is an error naming the column ``name`` and its row (counted
    from ``first_row``)."""
    import pandas as pd

    a = np.asarray(values)
    if a.dtype.kind in "fiu":
        t = a.astype(float)
        if not np.all(np.isfinite(t)):
            raise TimeStampError(f"column {name!r} has a missing time at row {first_row + int(np.argmax(~np.isfinite(t)))}")
        return _numeric_ns(t, name, time_zone, time_format, groups, first_row)
    if a.dtype.kind == "M" or isinstance(getattr(values, "dtype", None), pd.DatetimeTZDtype):
        stamps = pd.DatetimeIndex(values)
        if stamps.isna().any():
            raise TimeStampError(f"column {name!r} has a missing time at row {first_row + int(np.argmax(stamps.isna()))}")
        if stamps.tz is not None:
            return _ns(stamps.tz_convert("UTC"))
        return _localize(stamps, name, time_zone, groups, first_row)
    text = pd.Series(a, dtype=object).map(lambda v: "" if v is None or (isinstance(v, float) and np.isnan(v))
                                          else " ".join(str(v).split()))
    empty = (text == "").to_numpy()
    if empty.any():
        raise TimeStampError(f"column {name!r} has an empty time stamp at row {first_row + int(np.argmax(empty))}")
    numbers = text.str.replace(",", ".", regex=False) if decimal == "," else text
    seconds = pd.to_numeric(numbers, errors="coerce").to_numpy(dtype=float)
    if np.isfinite(seconds).all():  # numbers written as text (a CSV): seconds since 1970 UTC (or time_format's)
        return _numeric_ns(seconds, name, time_zone, time_format, groups, first_row)
    if time_format in NUMERIC_FORMATS:
        i = int(np.argmax(~np.isfinite(seconds)))
        raise TimeStampError(f"column {name!r}: {text.iloc[i]!r} at row {first_row + i} is not a number, but "
                             f"[reading] time_format = {time_format!r} reads numbers")
    abbr = text.str.extract(_ABBREVIATION, expand=False)
    if abbr.notna().any() and not abbr.isin(["AM", "PM"]).all():
        years = sorted({int(y) for y in text.str.extract(r"((?:19|20)\d\d)", expand=False).dropna().unique()}) or \
            [2000]
        known = _abbreviations(time_zone, years)
        tagged = abbr.notna() & ~abbr.isin(["AM", "PM"])
        unknown = tagged & ~abbr.isin(list(known))
        if unknown.any():
            i = int(np.argmax(unknown.to_numpy()))
            raise TimeStampError(f"column {name!r}: the zone {abbr.iloc[i]!r} at row {first_row + i} is not one of "
                                 f"{time_zone}'s ({', '.join(sorted(set(known) - {'Z'}))}); set [reading] time_zone")
        text = text.where(~tagged, text.str.replace(_ABBREVIATION, "", regex=True))
        parsed = _parse(text, name, first_row, time_format)
        offsets = abbr.map(known)
        shift = pd.to_timedelta(offsets.where(tagged, "+00:00").map(_offset_minutes), unit="min")
        aware = tagged.to_numpy()
    else:
        aware = text.str.contains(_OFFSET).to_numpy()
        parsed = _parse(text, name, first_row, time_format)
        shift = None
    ns = _ns(pd.DatetimeIndex(parsed))  # utc=True: zone-free stamps as if they were UTC
    if shift is not None:
        ns[aware] -= np.asarray(shift.dt.total_seconds().to_numpy() * 1e9, dtype=np.int64)[aware]
    if (~aware).any():
        local = pd.DatetimeIndex(ns[~aware].astype("datetime64[ns]"))
        sub_groups = None if groups is None else np.asarray(groups)[~aware]
        ns[~aware] = _localize(local, name, time_zone, sub_groups, first_row, rows=np.flatnonzero(~aware))
    return ns


#: the time formats of numeric stamps (besides the default, seconds since 1970 UTC)
NUMERIC_FORMATS = ("unix-ms", "excel")
_EXCEL_EPOCH = "1899-12-30"


def _numeric_ns(t, name, time_zone, time_format, groups, first_row):
    """Numeric stamps ``t`` as UTC nanoseconds: seconds since 1970 UTC, or ``time_format``'s numbers."""
    import pandas as pd

    if t.size == 0:
        return np.empty(0, dtype=np.int64)
    lo, hi = float(np.min(t)), float(np.max(t))
    if time_format == "unix-ms":
        if lo < 1e11:  # before 1973 in milliseconds: seconds, more likely
            raise TimeStampError(f"column {name!r} holds numbers from {lo:.12g}, which as milliseconds since 1970 "
                                 "fall in 1970-1973; seconds since 1970? remove [reading] time_format = \"unix-ms\"")
        return np.rint(t * 1e6).astype(np.int64)
    if time_format == "excel":
        if lo < 1.0 or hi > 2e6:
            raise TimeStampError(f"column {name!r} holds numbers from {lo:.12g} to {hi:.12g}, which are no "
                                 "spreadsheet serial days (1 is 31 December 1899, 2e6 the year 7375); remove "
                                 "[reading] time_format = \"excel\" if they are seconds since 1970")
        # to the whole second: a spreadsheet's General format keeps 5 decimals of a day (0.86 s), and a
        # stamp at hh:mm:59.7 must not fall into the minute before
        local = pd.DatetimeIndex(pd.Timestamp(_EXCEL_EPOCH) + pd.to_timedelta(np.rint(t * 86_400.0), unit="s"))
        return _localize(local, name, time_zone, groups, first_row)
    # numbers are seconds since 1970 UTC (a strftime time_format is for text stamps), if they can be
    if hi > 1e11:  # seconds past the year 5138
        raise TimeStampError(f"column {name!r} holds numbers up to {hi:.0f}, which as seconds since 1970 lie "
                             f"thousands of years ahead; milliseconds since 1970? set [reading] time_format = "
                             f"\"unix-ms\" (or --time-format unix-ms)")
    steps = np.diff(np.unique(t))
    if 1e4 <= lo and hi <= 1e6 and steps.size and float(np.median(steps)) < 1.0:
        raise TimeStampError(f"column {name!r} holds numbers from {lo:.12g} to {hi:.12g}, a median {np.median(steps):.3g} "
                             f"apart: as seconds since 1970 {len(t):,} rows would fall within {hi - lo:.3g} s of "
                             f"1 January 1970; a spreadsheet's serial days (days since 1899-12-30)? set [reading] "
                             f"time_format = \"excel\" (or --time-format excel)")
    return np.rint(t * 1e9).astype(np.int64)


def _ns(stamps):
    """int64 nanoseconds of a DatetimeIndex, whatever its resolution."""
    return np.asarray(stamps.as_unit("ns").asi8, dtype=np.int64).copy()


def _offset_minutes(text):
    sign = -1 if text[0] == "-" else 1
    h, m = text[1:].split(":")
    return sign * (int(h) * 60 + int(m))


def _localize(local, name, time_zone, groups, first_row, rows=None):
    """Zone-free wall-clock stamps ``local`` (a DatetimeIndex) in ``time_zone`` as UTC nanoseconds."""
    local = local.as_unit("ns")
    wall = local.asi8
    probe = local.tz_localize(time_zone, ambiguous="NaT", nonexistent="NaT")
    missing = np.asarray(probe.isna())
    if not missing.any():
        return _ns(probe.tz_convert("UTC"))
    early = local.tz_localize(time_zone, ambiguous=np.ones(len(local), bool), nonexistent="NaT")
    gone = np.asarray(early.isna())
    if gone.any():
        i = int(np.argmax(gone))
        row = first_row + int(i if rows is None else rows[i])
        raise TimeStampError(f"column {name!r}: {local[i]} at row {row} does not exist in {time_zone} (the clock "
                             "skips that hour at the spring daylight-saving change)")
    second = _second_occurrence(wall, missing, groups)
    return _ns(local.tz_localize(time_zone, ambiguous=~second).tz_convert("UTC"))
