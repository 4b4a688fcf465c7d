"""Reading a building-automation trend log onto the model's sample grid.

What a configuration with a ``[reading]`` table (or a column with a ``role``, ``unit``, ``cov`` or
``resample`` key) reads instead of a plain numeric table; the rules, each in one place:

- **points**: each column the model needs is the export's point named by the mapping (for the column or
  its role), else the point named like the column, else like its role; names are matched after trimming
  white space and without regard to case (:mod:`.points`);
- **time**: :mod:`.clock` (formats, zones, the repeated autumn hour); rows need not be sorted, except across the autumn change (read in the order of the rows);
- **cells**: :mod:`.cells` (error text and stale or fault flags missing and counted, status words 1/0,
  units in cells);
- **duplicates**: a point read twice at one time with the same value, or with an error cell beside its
  reading, keeps one row, the reading (counted); with two different values it is an error naming the point
  and the time, or with ``duplicates = "last"`` the file's later row with a reading wins;
- **units**: converted from the file's ``unit`` to the ``model_unit`` by pint, once, here (:mod:`.quantities`);
  the file's unit is the column's ``unit``, or the one its cells carry (``55.2 °F``), its header carries
  (``SA-T (°F)``, ``SA-T [%]``: the point is then matched by the name before the bracket too) or a units
  row under the header gives (a first row whose time cell is not a time and whose other cells are units
  or empty; it is not a reading); two of them that disagree are an error naming the column;
- **grid**: readings binned onto ``sample_time_s`` from 1970-01-01 UTC (so that files of one unit share
  a grid), each sample labelled by its start: the ``mean`` of a sample's readings, or the ``last`` for a
  command or status (a ``cov`` column, or a ``*_Command``/``*_Status`` role); a ``cov`` column then holds
  its last reading over samples without one, up to ``cov_hold_s`` (a reading that is missing stops the hold);
- **gaps**: a sample lacking any needed value is missing; a run of missing samples lasting at most
  ``max_gap_s`` (``k`` samples: ``k * sample_time_s <= max_gap_s``) is bridged by linear interpolation
  between its neighbours, a longer run splits the record (never bridged), and samples before the first
  or after the last complete one are left out;
- **ranges**: values (after conversion) far outside their column's range in more than
  :data:`~.config.MAX_FAR_FRACTION` of the samples are an error when fitting and a warning naming the
  column when estimating; in more than :data:`MAX_FAR_FRACTION_ESTIMATING` of them an error then too (a
  unit's export in other units, or a plant far from anything the model was fitted on: clipped estimates
  would be written as if they meant something).
"""

import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .cells import CellCounts, mark_missing, parse_cells
from .points import PointError, mapping_columns, match_name, resolve_points

__all__ = ["TrendLog", "TrendLogWarning", "read_trend_log", "uses_trend_log", "reading_settings", "UNIT_READING_KEYS",
           "TRENDLOG_COLUMN_KEYS"]

#: keys of [columns.NAME] that only a trend log reads
TRENDLOG_COLUMN_KEYS = ("role", "unit", "model_unit", "density_kg_m3", "resample", "cov")


class TrendLogWarning(UserWarning):
    """Something in a trend log handled by its stated rule: missing cells, bridged or long gaps, far values."""


def uses_trend_log(raw, points=None):
    """Whether a configuration (raw dict) reads its data files as trend logs: it has a [reading] table or a
    column with a trend-log key (:data:`TRENDLOG_COLUMN_KEYS`), or a points mapping is given."""
    return bool(points) or raw.get("reading") is not None or \
        any(k in c for c in raw.get("columns", {}).values() for k in TRENDLOG_COLUMN_KEYS)


#: the [reading] keys a unit may set over its model's: how the unit's exports write their time stamps and
#: their text (``monitor start --time-zone/--time-format/--encoding/--delimiter/--decimal``, a fleet manifest's
#: ``reading`` table)
#: when estimating, more than this share of a column's samples far outside its range refuses the file
MAX_FAR_FRACTION_ESTIMATING = 0.5

UNIT_READING_KEYS = ("time_column", "time_zone", "time_format", "encoding", "delimiter", "decimal")


def reading_settings(raw):
    """The [reading] table of a configuration with every default filled in (a plain dict)."""
    from .schema import Reading

    return Reading(**(raw.get("reading") or {})).model_dump()


@dataclass(frozen=True)
class TrendLog:
    """A trend log on the sample grid: every sample from the first to the last reading.

    ``t_s``: sample times, s since 1970-01-01 UTC, shape (n,); ``values``: column -> floats in the model's
    units, NaN where missing, shape (n,) each; ``required``: the columns a complete sample needs;
    ``points``: column -> the export's point; ``cells``: column -> :class:`~.cells.CellCounts`;
    ``duplicates``: identical repeated readings dropped; ``cov_last``: per change-of-value column its last
    reading ``[t_s, value]`` (None after a missing one), the seed of the next file's hold."""

    t_s: np.ndarray
    values: dict
    required: tuple
    sample_time_s: float
    max_gap_s: float
    points: dict = field(default_factory=dict)
    cells: dict = field(default_factory=dict)
    duplicates: int = 0
    source: str = "trend log"
    cov_last: dict = field(default_factory=dict)

    @property
    def complete(self):
        """Samples with every required value, shape (n,) bool."""
        ok = np.ones(len(self.t_s), dtype=bool)
        for c in self.required:
            ok &= np.isfinite(self.values[c])
        return ok

    def gaps(self):
        """Runs of incomplete samples between complete ones: arrays (first sample, length, bridged)."""
        ok = self.complete
        idx = np.flatnonzero(ok)
        if idx.size < 2:
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0, bool)
        lengths = np.diff(idx) - 1
        at = lengths > 0
        first, lengths = idx[:-1][at] + 1, lengths[at]
        return first, lengths, lengths * self.sample_time_s <= self.max_gap_s * (1 + 1e-9)

    def segments(self, columns=None, with_time=False):
        """Contiguous stretches of complete samples, short gaps bridged by linear interpolation: a list of
        dicts column -> floats (and ``t_s`` ``with_time``); a long gap starts a new segment."""
        columns = tuple(self.required if columns is None else columns)
        ok = self.complete
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return []
        first, lengths, bridged = self.gaps()
        cuts = first[~bridged]
        bounds = [idx[0], *cuts.tolist(), idx[-1] + 1]
        out = []
        for a, b in zip(bounds[:-1], bounds[1:]):
            keep = idx[(idx >= a) & (idx < b)]
            a, b = keep[0], keep[-1] + 1
            grid = np.arange(a, b)
            seg = {"t_s": self.t_s[a:b]} if with_time else {}
            for c in columns:
                seg[c] = np.interp(grid, keep, self.values[c][keep])
            out.append(seg)
        return out

    def table(self, optional=()):
        """The complete samples as columns (``t_s`` and the required columns, and ``optional`` ones, NaN
        where missing): what a monitor update reads.  Incomplete samples are left out; the monitor then
        bridges the short gaps this leaves by its own gap rule (the log's ``max_gap_s``)."""
        ok = self.complete
        out = {"t_s": self.t_s[ok]}
        for c in (*self.required, *(c for c in optional if c in self.values and c not in self.required)):
            out[c] = self.values[c][ok]
        return out

    def summary(self):
        """Plain data: samples, complete samples, per-column missing cells and empty samples, gaps, and the
        incomplete samples before the first complete one and after the last (``edge_samples``)."""
        first, lengths, bridged = self.gaps()
        return {"source": self.source, "samples": int(len(self.t_s)), "complete": int(self.complete.sum()),
                "sample_time_s": self.sample_time_s, "points": dict(self.points),
                "missing_cells": {c: n.total for c, n in self.cells.items() if n.total},
                "empty_samples": {c: int(np.count_nonzero(~np.isfinite(v))) for c, v in self.values.items()
                                  if c in self.required and not np.isfinite(v).all()},
                "bridged_gaps": int(bridged.sum()), "bridged_samples": int(lengths[bridged].sum()),
                "long_gaps": int((~bridged).sum()), "long_gap_samples": int(lengths[~bridged].sum()),
                "edge_samples": self._edge_samples(), "duplicates_dropped": self.duplicates}

    def _edge_samples(self):
        """Incomplete samples before the first complete one and after the last (a change-of-value point not
        yet logged at the start of a file, say): left out, like a long gap's."""
        idx = np.flatnonzero(self.complete)
        return int(len(self.t_s)) if idx.size == 0 else int(idx[0] + len(self.t_s) - 1 - idx[-1])

    def to_dataframe(self):
        """The grid as a DataFrame: ``t_s``, the columns and ``complete``."""
        import pandas as pd

        return pd.DataFrame({"t_s": self.t_s, **self.values, "complete": self.complete})


def _read_frame(path, reading):
    import codecs

    import pandas as pd

    from .tables import _csv_skip
    from ..results import _suffix

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such data file: {path}")
    if _suffix(path) == ".parquet":
        return pd.read_parquet(path)
    enc, sep = reading["encoding"], reading["delimiter"]  # the schema checked the encoding
    enc = "utf-8-sig" if codecs.lookup(enc).name == "utf-8" else enc  # a byte-order mark is not the first name
    try:
        df = pd.read_csv(path, skiprows=_csv_skip(path), dtype=str, keep_default_na=False, skipinitialspace=False,
                         encoding=enc, sep=sep)
    except UnicodeDecodeError:
        data = path.read_bytes()  # the first byte that does not decode, counted in the file (pandas' is per chunk)
        try:
            data.decode(enc)
            raise
        except UnicodeDecodeError as err:
            at = err.start
        byte = data[at:at + 1]
        guess = byte.decode("cp1252", errors="replace")
        raise ValueError(f"{path.name}: not {reading['encoding']} text (byte 0x{byte.hex()} at byte {at:,} of the file, "
                         f"{guess!r} in Windows-1252); give its encoding, e.g. \"cp1252\" for a Windows export: "
                         "[reading] encoding, or --encoding") from None
    if df.shape[1] == 1:  # one column: the cells are probably separated by something else
        head = str(df.columns[0])
        other = next((c for c in ",;\t|" if c != sep and c in head), None)
        if other is not None:
            shown = "\\t" if other == "\t" else other
            raise ValueError(f"{path.name}: the header reads as one column {head[:60]!r}: cells separated by "
                             f"{shown!r}? set [reading] delimiter = \"{shown}\" (or --delimiter)")
    return df


#: a header that ends in a unit in brackets: ``SA-T (°F)``, ``Valve [%]``
_HEADER_UNIT = re.compile(r"^(?P<name>.*?\S)\s*[(\[](?P<unit>[^()\[\]]+)[)\]]\s*$")


def _bas_unit(text):
    """``text`` as a unit a trend log's header or units row gives (pint's spelling), or None when it is not
    one: an unknown unit, a bare number or a kind a building-automation point does not have."""
    from .quantities import UnitError, canonical_unit, check_unit

    t = " ".join(str(text).split())
    if not t or re.fullmatch(r"[-+0-9.eE]+", t):
        return None
    try:
        u = check_unit(t, "header")
    except UnitError:
        return None
    dims = dict(u.dimensionality)
    kinds = ({}, {"[temperature]": 1}, {"[length]": 3, "[time]": -1}, {"[mass]": 1, "[time]": -1},
             {"[mass]": 1, "[length]": -1, "[time]": -2}, {"[mass]": 1, "[length]": 2, "[time]": -3, "[current]": -1},
             {"[mass]": 1, "[length]": 2, "[time]": -3}, {"[mass]": 1, "[length]": 2, "[time]": -2}, {"[length]": 1})
    return canonical_unit(t) if dims in kinds else None


def _header(df, source):
    """(normalised name -> the file's column name, the file's column name -> the unit its header carries).

    A header ending in a unit in brackets (``SA-T (°F)``) is also matched by the name before it, unless
    another column has that name.  Two columns equal after normalising are an error."""
    out, units, short = {}, {}, {}
    for c in df.columns:
        k = match_name(c)
        if k in out:
            raise PointError(f"{source}: the columns {out[k]!r} and {c!r} have the same name once trimmed "
                             "(names are matched without regard to case)")
        out[k] = c
        m = _HEADER_UNIT.match(str(c))
        unit = None if m is None else _bas_unit(m["unit"])
        if unit is not None:
            units[c] = unit
            short.setdefault(match_name(m["name"]), []).append(c)
    for k, cols in short.items():
        if k not in out and len(cols) == 1:
            out[k] = cols[0]
    return out, units


#: what a units row writes over a point without a unit (a status, a count): no unit, not a reading
_NO_UNIT_CELLS = frozenset(["on/off", "off/on", "no-units", "no units", "nounits", "none", "binary", "bool",
                            "boolean", "state", "states", "-", "--", "n/a", "na", "count"])


def _units_row(df, time_col, source):
    """(file column -> unit, file column -> a cell that is no unit incipient reads) of a first row under the
    header that gives units, or None when the first row is a reading: its time cell is empty or not a time,
    and its other cells are units, no-unit labels (``ON/OFF``, ``no-units``) or empty, at least one a unit,
    with no more unknown cells than units (a reading would not be mostly units)."""
    if len(df) < 2:
        return None
    first = df.iloc[0]
    t = str(first[time_col]).strip()
    if t and re.search(r"\d{1,4}[-/:]\d", t):  # it reads like a time stamp
        return None
    units, other = {}, []
    for c in df.columns:
        if c == time_col:
            continue
        cell = str(first[c]).strip()
        if not cell or " ".join(cell.split()).casefold() in _NO_UNIT_CELLS:
            continue
        u = _bas_unit(cell)
        if u is None:
            other.append((c, cell))
        else:
            units[c] = u
    if not units:
        return None
    if other and len(units) < len(other):
        return None
    return units, dict(other)  # the unknown ones matter only for a column the model reads (read_trend_log)


_TIME_LIKE = re.compile(r"\d{1,4}[-/:.]\d")


def _trailing_lines(df, time_col, row0, source):
    """``df`` without the lines an export writes after its readings (a 'Total records' summary, lines of
    bare separators): lines at the end whose cells are all empty but for a time cell that is no time.  Such a
    line, or a repeat of the header, in the middle of the file (a second export block) is an error naming
    it.  Dropped lines are said in a :class:`TrendLogWarning`."""
    if df.empty or df[time_col].dtype.kind in "fiuM":
        return df
    import pandas as pd

    text = df[time_col].astype(str).str.strip()
    time_text = text.to_numpy(dtype=object)
    numeric = pd.to_numeric(text.str.replace(",", ".", regex=False), errors="coerce").notna().to_numpy()
    cand = np.flatnonzero(~text.str.contains(_TIME_LIKE).to_numpy() & ~numeric)  # one column: cheap
    if not cand.size:
        return df
    cells = df.iloc[cand].astype(str).apply(lambda col: col.str.strip())  # only the lines without a time
    others = cells.drop(columns=[time_col])
    header = np.array([str(c).strip() for c in df.columns], dtype=object)
    n = len(df)
    no_reading = np.zeros(n, dtype=bool)
    repeated = np.zeros(n, dtype=bool)
    no_reading[cand] = (others == "").all(axis=1).to_numpy() if others.shape[1] else True
    repeated[cand] = (cells.to_numpy(dtype=object) == header).all(axis=1)
    junk = no_reading | repeated
    if not junk.any():
        return df
    tail = n
    while tail > 0 and junk[tail - 1]:
        tail -= 1
    inner = np.flatnonzero(junk[:tail])
    if inner.size:
        i = int(inner[0])
        what = "repeats the header" if repeated[i] else f"holds no reading and no time ({time_text[i]!r})"
        raise ValueError(f"{source}: row {row0 + i} {what}, with readings after it: a second export block in one "
                         "file? cut the file there (or split it in two)")
    first = next((t for t in time_text[tail:] if t), "")
    warnings.warn(f"{source}: {n - tail} line(s) after the last reading hold no reading and were left out"
                  + (f" (the first: {first!r})" if first else " (empty)"), TrendLogWarning, stacklevel=4)
    return df.iloc[:tail]


def _point_for(name, col, resolved, available, source, required, declared=None):
    """The export's point (its normalised name) for column ``name``, or None for an absent optional one."""
    if name in resolved:
        want = resolved[name]
        if match_name(want) not in available:
            raise PointError(f"{source}: the point {want!r} mapped to column {name!r} is not in the file "
                             f"(points: {_point_list(available)})")
        return match_name(want)
    for candidate in (name, col.get("role")):
        if candidate and match_name(candidate) in available:
            return match_name(candidate)
    if not required:
        return None
    role = f" (role {col['role']!r})" if col.get("role") else ""
    hint = ""
    if declared is not None and name not in declared:  # named elsewhere ([validity] conditions), misspelt?
        import difflib

        close = difflib.get_close_matches(name, list(declared), n=1)
        hint = (f"; no [columns.{name}] entry declares it either (a column named in [validity] conditions?"
                + (f" did you mean {close[0]!r}?)" if close else ")"))
    raise PointError(f"{source}: no point for column {name!r}{role}: the mapping names none and the file has no "
                     f"point of that name (points: {_point_list(available)})"
                     f"{hint}")


def _point_list(available, most=20):
    """The file's points for a message, each once (a point is found under its name and, with a unit in its
    header, under the name without it too)."""
    points = list(dict.fromkeys(available.values()))
    return ", ".join(repr(p) for p in points[:most]) + (f", ... ({len(points)} in all)" if len(points) > most else "")


def _dedupe(t_ns, v, rows, name, point, rule, zone, cells=None):
    """Sort one point's readings by time; of the rows at one time keep one: a reading over a missing cell
    (an export's error cell where another export of that time has the value), identical readings once;
    different readings by ``rule``: an error quoting the ``cells`` as the file has them (when given) beside
    the values in the model's unit, or with 'last' the file's later row."""
    order = np.argsort(t_ns, kind="stable")
    t_ns, v, rows = t_ns[order], v[order], rows[order]
    same = np.flatnonzero(t_ns[1:] == t_ns[:-1])
    if same.size == 0:
        return t_ns, v, rows, 0
    starts = np.flatnonzero(np.r_[True, t_ns[1:] != t_ns[:-1]])
    ends = np.r_[starts[1:], len(t_ns)]
    idx = np.arange(len(t_ns))
    finite = np.isfinite(v)
    lo, hi = np.fmin.reduceat(v, starts), np.fmax.reduceat(v, starts)
    conflict_group = np.isfinite(lo) & (lo != hi)  # an all-missing group's min and max are NaN: no conflict
    if conflict_group.any() and rule == "error":
        import pandas as pd

        g = int(np.argmax(conflict_group))
        read = idx[starts[g]:ends[g]][finite[starts[g]:ends[g]]]  # the group's rows with a reading
        i, i2 = int(read[0]), int(read[v[read] != v[read[0]]][0])  # its first reading, and one that differs
        when = pd.Timestamp(int(t_ns[i]), tz="UTC").tz_convert(zone)
        written = ""
        if cells is not None:
            c = np.asarray(cells, dtype=object)[order]
            written = f" in the model's unit; {str(c[i]).strip()!r} and {str(c[i2]).strip()!r} in the file"
        try:  # in the hour the clocks go back, the order of the rows tells its two passes apart
            when.tz_localize(None).tz_localize(zone, ambiguous="raise")
            advice = "set [reading] duplicates = \"last\" to keep the later row"
            if str(zone).upper() in ("UTC", "ETC/UTC", "GMT", "ETC/GMT", "Z"):
                advice = (f"the stamps are read as {zone}: if they are a building's local clock times, the hour "
                          "its clocks go back comes twice, so set [reading] time_zone (monitor start "
                          "--time-zone) to its zone; if they are UTC, " + advice)
        except Exception:  # noqa: BLE001 - pandas' AmbiguousTimeError (its module varies with the version)
            advice = ("this is the hour the clocks go back, which comes twice: its stamps are told apart by the "
                      "order of the rows, so the file's rows must be in the order they were logged, oldest first "
                      "(not sorted by the wall-clock stamp, nor newest first); duplicates = \"last\" would lose "
                      "one pass")
        raise ValueError(f"point {point!r} (column {name!r}) has two different readings at {when} (rows {rows[i]} "
                         f"and {rows[i2]}: {v[i]:g} and {v[i2]:g}{written}); {advice}")
    # of equal times, the file's last row with a reading stays (sorting was stable), else its last row
    last_read = np.maximum.reduceat(np.where(finite, idx, -1), starts)
    keep = np.where(last_read >= 0, last_read, ends - 1)
    return t_ns[keep], v[keep], rows[keep], int(len(t_ns) - len(keep))


def _long_unit_column(df, header, reading, source):
    """A long export's unit per row (``[reading] unit_column``, or a column named 'unit' or 'units'), or None."""
    if reading.get("unit_column"):
        key = match_name(reading["unit_column"])
        if key not in header:
            raise ValueError(f"{source}: no unit column {reading['unit_column']!r} (set [reading] unit_column; "
                             f"columns: {list(df.columns)})")
    else:
        key = next((k for k in (match_name("unit"), match_name("units")) if k in header), None)
        if key is None:
            return None
    return df[header[key]].to_numpy()


def _point_unit(units, rows, name, point, source):
    """The one unit a long export's unit column gives the readings of ``point`` (None if its cells are empty)."""
    # each cell as a header's unit is read (F -> degF; 'On/Off', 'no-units' or an unknown word: no unit)
    text = np.array(["" if u is None or (isinstance(u, float) and np.isnan(u)) else (_bas_unit(u) or "")
                     for u in units], dtype=object)
    given = np.flatnonzero(text != "")
    if not given.size:
        return None
    first = text[given[0]]
    other = given[text[given] != first]
    if other.size:
        raise ValueError(f"{source}: column {name!r} (point {point!r}): the unit column says {first} at row "
                         f"{rows[given[0]]} but {text[other[0]]} at row {rows[other[0]]}")
    return first


def _unit_of(name, col, counts, source, file_unit=None, file_where="the header says"):
    """The unit of column ``name``'s readings: [columns] ``unit``, the cells' unit or the file's ``file_unit``
    (its header or units row, or a long export's unit column: ``file_where``); an error when two disagree, or
    when the file carries a unit and there is no ``model_unit`` to convert it to."""
    from .quantities import check_unit

    given = [(f"[columns.{name}] unit is", col.get("unit")), ("the cells say", counts.unit),
             (file_where, file_unit)]
    given = [(where, u) for where, u in given if u is not None]
    carried = next((u for where, u in given if not where.startswith("[")), None)
    if carried is not None and col.get("model_unit") is None:
        raise ValueError(f"{source}: column {name!r}: the file carries a unit ({carried}) but [columns.{name}] has "
                         "no model_unit to convert it to")
    for (wa, ua), (wb, ub) in zip(given, given[1:]):
        if check_unit(ua, f"column {name!r}") != check_unit(ub, f"column {name!r}"):
            shown = repr(ua) if wa.startswith("[") else ua
            raise ValueError(f"{source}: column {name!r}: {wb} {ub} but {wa} {shown}")
    return given[0][1] if given else None


def _resample_rule(col):
    if col.get("resample"):
        return col["resample"]
    role = col.get("role") or ""
    return "last" if col.get("cov") or role.endswith(("_Command", "_Status")) else "mean"


def _on_grid(bins, v, lo, n, rule, hold, seed=None):
    """Per-sample values on the grid ``lo ... lo + n - 1`` (bin numbers); with ``hold`` (samples, or None)
    a sample without a reading takes the last one, up to ``hold`` samples; ``seed`` (bin, value): the last
    reading before the grid (an earlier file's), held into it by the same rule."""
    import pandas as pd

    grouped = pd.Series(v).groupby(bins)
    per_bin = grouped.mean() if rule == "mean" else grouped.last()
    out = np.full(n, np.nan)
    out[per_bin.index.to_numpy() - lo] = per_bin.to_numpy()
    if hold is None:
        return out
    read = np.zeros(n, dtype=bool)
    read[np.unique(bins) - lo] = True
    marked = np.where(read & np.isnan(out), np.inf, out)  # a reading that is missing: nothing to hold
    held = pd.Series(marked).ffill(limit=int(hold)).to_numpy(copy=True) if hold > 0 else marked
    if seed is not None and seed[0] < lo:
        first = int(np.argmax(read)) if read.any() else n
        upto = min(first, int(seed[0]) + int(hold) - lo + 1)
        if upto > 0:
            held[:upto] = seed[1]
    held[np.isinf(held)] = np.nan
    return held


def read_trend_log(path, raw, required, optional=(), points=None, fitting=False, cov_seed=None):
    """Read the trend log ``path`` for the configuration ``raw`` (a dict, as in the TOML): the columns
    ``required`` (a sample lacking one is missing) and ``optional`` ones if the file has them.

    ``points``: a mapping role-or-column -> point name (a unit's mapping file, :func:`~.points.load_points`),
    over the configuration's [reading] points.  ``fitting``: values far outside their range are an error
    (else a warning).  ``cov_seed``: per change-of-value column the last reading ``[t_s, value]`` of the
    file before (:attr:`TrendLog.cov_last`), held into this one, so daily files read as one file would.
    Returns a :class:`TrendLog`; warns (:class:`TrendLogWarning`) with per-column counts."""
    source = Path(path).name
    reading = reading_settings(raw)
    dt = float(raw["sample_time_s"])
    columns = raw.get("columns", {})
    mapping = {**reading["points"], **(points or {})}
    resolved = resolve_points(mapping_columns(raw), mapping)
    df = _read_frame(path, reading)
    header, header_units = _header(df, source)
    time_key = match_name(reading["time_column"])
    if time_key not in header:
        raise ValueError(f"{source}: no time column {reading['time_column']!r} (the model's [reading] time_column; for "
                         "one unit whose exports head it otherwise: `monitor start --time-column NAME`, or in a fleet "
                         f"manifest `reading = {{ time_column = \"NAME\" }}`; columns: "
                         f"{', '.join(repr(c) for c in df.columns[:20])})")
    time_col = header[time_key]
    row0 = 0  # rows are named counting from the first line under the header
    unknown_units = {}
    if reading["format"] != "long":
        units_row = _units_row(df, time_col, source)
        if units_row is not None:
            units_row, unknown_units = units_row
            df, row0 = df.iloc[1:].reset_index(drop=True), 1
            for c, u in units_row.items():
                if header_units.get(c, u) != u:
                    raise ValueError(f"{source}: column {c!r}: the header says {header_units[c]} but the units row "
                                     f"says {u}")
                header_units[c] = u
    df = _trailing_lines(df, time_col, row0, source)
    zone = reading["time_zone"]
    from .clock import stamps_ns

    if reading["format"] == "long":
        for key in ("point_column", "value_column"):
            if match_name(reading[key]) not in header:
                points = {match_name(str(p)) for p in (resolved or {}).values()} | {match_name(c) for c in required}
                wide = (" - the file looks wide, one column per point (its header names the model's points): the "
                        "model's [reading] format is 'long'; export this site's logs in that shape, or fit a model "
                        "with format = 'wide' for them" if points & set(header) else "")
                raise ValueError(f"{source}: a long trend log needs the {key.split('_')[0]} column "
                                 f"{reading[key]!r} (set [reading] {key}; columns: {list(df.columns)}){wide}")
        names = df[header[match_name(reading["point_column"])]].map(match_name).to_numpy()
        available = {}
        for p in df[header[match_name(reading["point_column"])]].drop_duplicates():
            available.setdefault(match_name(p), p)
        t_all = stamps_ns(df[time_col].to_numpy(), time_col, zone, reading["time_format"], groups=names,
                          decimal=reading["decimal"])
        value_col = df[header[match_name(reading["value_column"])]].to_numpy()
        unit_col = _long_unit_column(df, header, reading, source)
    else:
        names, unit_col = None, None
        available = {k: c for k, c in header.items() if k != time_key}
        t_all = stamps_ns(df[time_col].to_numpy(), time_col, zone, reading["time_format"], first_row=row0,
                          decimal=reading["decimal"])
    dt_ns = int(round(dt * 1e9))
    wanted = list(dict.fromkeys([*required, *optional]))
    series, cells, found, dropped, logged = {}, {}, {}, 0, {}
    for name in wanted:
        col = columns.get(name, {})
        try:
            key = _point_for(name, col, resolved, available, source, name in required, columns)
        except PointError as err:
            if names is None or not col.get("cov"):
                raise
            if name not in (cov_seed or {}):
                raise PointError(f"{err} (a change-of-value point with no row in this file: a unit holds the last "
                                 "reading of its previous file into such a file, but this one has read none of this "
                                 "point before)") from None
            # a long export writes a change-of-value point only when it changes: a file of a day it did not (a
            # valve shut all Sunday) has no row of it, and its last reading, from the file before, holds on (up
            # to cov_hold_s, as within a file; a last reading that was missing holds nothing: unknown here too)
            found[name] = (resolved or {}).get(name, name)
            series[name], cells[name], logged[name] = (np.zeros(0, dtype=np.int64), np.zeros(0)), CellCounts(), \
                np.zeros(0, dtype=np.int64)
            continue
        if key is None:
            continue
        found[name] = available[key]
        if available[key] in unknown_units:
            raise ValueError(f"{source}: column {name!r} (point {available[key]!r}): the units row under the header "
                             f"says {unknown_units[available[key]]!r}, which is not a unit incipient reads: pint "
                             "spellings (degF, percent, cfm, inH2O, psi), or a label of no unit (ON/OFF, no-units); "
                             "correct or empty that cell, or give the unit in [columns.NAME] unit")
        if names is None:
            rows = np.arange(len(df))
            raw_values = df[header[key]].to_numpy()
        else:
            rows = np.flatnonzero(names == key)
            raw_values = value_col[rows]
        if col.get("cov"):  # a change-of-value point: an empty cell is no reading (the last one holds)
            read = np.array([not (c is None or (isinstance(c, float) and np.isnan(c)) or not str(c).strip())
                             for c in raw_values], dtype=bool)
            rows, raw_values = rows[read], raw_values[read]
        try:
            v, counts = parse_cells(raw_values, name, rows=rows + row0, states=col.get("states"),
                                    decimal=reading["decimal"])
        except ValueError as err:  # name the file and the point as the other messages do
            raise ValueError(f"{source}: {err} (point {available[key]!r})") from None
        v = mark_missing(v, col.get("missing_values"), counts)  # a sensor's error numbers, as the file has them
        if unit_col is None:
            unit = _unit_of(name, col, counts, source, header_units.get(available[key]))
        else:
            unit = _unit_of(name, col, counts, source, _point_unit(unit_col[rows], rows + row0, name, available[key],
                                                                   source), "the unit column says")
        if unit is not None and col.get("model_unit") is not None:
            from .quantities import convert

            v = convert(v, unit, col["model_unit"], name, col.get("density_kg_m3"))
        converted = unit is not None and col.get("model_unit") is not None
        logged[name] = np.unique(t_all[rows][_written(raw_values)])  # cells with something in them
        try:
            t, v, rows, n_dup = _dedupe(t_all[rows], v, rows + row0, name, available[key], reading["duplicates"],
                                        zone, raw_values if converted else None)
        except ValueError as err:
            raise ValueError(f"{source}: {err}") from None
        dropped += n_dup
        series[name], cells[name] = (t, v), counts
    _check_interval(logged, required, columns, found, dt, source)
    bins_of = {name: np.floor_divide(t, dt_ns) for name, (t, _) in series.items()}
    req = [bins_of[c] for c in required if bins_of[c].size]
    if not req:
        raise ValueError(f"{source}: no readings of the columns {list(required)}")
    lo = min(int(b[0]) for b in req)
    n = max(int(b[-1]) for b in req) - lo + 1
    hold_samples = int(np.floor(reading["cov_hold_s"] / dt + 1e-9))
    values, cov_last = {}, {}
    for name, (t, v) in series.items():
        col = columns.get(name, {})
        b = bins_of[name]
        inside = (b >= lo) & (b < lo + n)
        seed = None
        if col.get("cov"):
            last = (cov_seed or {}).get(name)
            if last is not None:
                seed = (int(np.floor_divide(int(round(float(last[0]) * 1e9)), dt_ns)), float(last[1]))
            cov_last[name] = ([float(t[-1]) / 1e9, float(v[-1])] if np.isfinite(v[-1]) else None) if t.size else \
                (None if last is None else [float(last[0]), float(last[1])])
        values[name] = _on_grid(b[inside], v[inside], lo, n, _resample_rule(col),
                                hold_samples if col.get("cov") else None, seed)
    log = TrendLog(t_s=(lo + np.arange(n)) * dt_ns / 1e9, values=values, required=tuple(required), sample_time_s=dt,
                   max_gap_s=float(reading["max_gap_s"]), points=found, cells=cells, duplicates=dropped,
                   source=source, cov_last=cov_last)
    _report(log, columns, fitting)
    return log


#: a point logged more than this many sample times apart (median) would be mostly interpolation
MAX_INTERVAL_SAMPLES = 1.5


def _written(cells):
    """Per cell, whether the export wrote something there (a value, an error text): a wide export's empty
    cells are times the point was not logged."""
    import pandas as pd

    a = np.asarray(cells)
    if a.dtype.kind in "fiub":
        return np.isfinite(a.astype(float))
    return pd.Series(a, dtype=object).fillna("").astype(str).str.strip().ne("").to_numpy()


def _check_interval(logged, required, columns, found, dt, source):
    """An error when a needed point (not a change-of-value one) is logged more sparsely than the model
    samples: its median spacing (of the times it was logged, ``logged`` per column, ns) above
    :data:`MAX_INTERVAL_SAMPLES` sample times would make most samples interpolated (gaps up to ``max_gap_s``
    are bridged) or missing, not read."""
    for name in required:
        if name not in logged or columns.get(name, {}).get("cov"):
            continue
        t = logged[name]
        if t.size < 3:
            continue
        step = float(np.median(np.diff(t))) / 1e9
        if step > MAX_INTERVAL_SAMPLES * dt:
            k = step / dt
            raise ValueError(f"{source}: point {found[name]!r} (column {name!r}) is logged every {step:g} s (the "
                             f"median spacing of its {t.size:,} readings) but the model samples every {dt:g} s: "
                             f"about {k - 1:.0f} of every {k:.0f} samples would be interpolated or missing, not read. "
                             f"Fit a model with sample_time_s = {step:g} for this log; if the point is logged on "
                             f"change of value, set [columns.{name}] cov = true")


def _report(log, columns, fitting):
    """Warnings with per-column counts; the far-outside-range rule (an error when ``fitting``)."""
    from .config import FAR_OUTSIDE, MAX_FAR_FRACTION

    for name, c in log.cells.items():
        if c.total:
            what = ", ".join(f"{k} x{n}" for k, n in c.examples.items())
            warnings.warn(f"{log.source}: column {name!r} (point {log.points[name]!r}): {c.total} cell(s) missing "
                          f"({what})", TrendLogWarning, stacklevel=3)
    if log.duplicates:
        warnings.warn(f"{log.source}: {log.duplicates:,} repeated reading(s) (a point at one time with the same "
                      "value again, or with a missing cell beside its reading) counted once", TrendLogWarning,
                      stacklevel=3)
    s = log.summary()
    if s["bridged_gaps"] or s["long_gaps"] or s["edge_samples"]:
        edge = (f"; {s['edge_samples']} incomplete sample(s) at the start or end of the file left out"
                if s["edge_samples"] else "")
        warnings.warn(f"{log.source}: {s['bridged_samples']} missing sample(s) in {s['bridged_gaps']} short gap(s) "
                      f"(<= {log.max_gap_s:g} s) interpolated; {s['long_gap_samples']} in {s['long_gaps']} long "
                      f"gap(s) left out, the record split there{edge} (samples missing per column: "
                      f"{s['empty_samples']})", TrendLogWarning, stacklevel=3)
    ok = log.complete
    for name in log.required:
        rng = columns.get(name, {}).get("range")
        if rng is None:
            continue
        v = log.values[name][ok]
        lo, hi = rng
        span = hi - lo
        far = int(np.count_nonzero((v < lo - FAR_OUTSIDE * span) | (v > hi + FAR_OUTSIDE * span)))
        if v.size and far > MAX_FAR_FRACTION * v.size:
            col = columns[name]
            unit = f" after converting {col['unit']} to {col['model_unit']}" if col.get("unit") else ""
            msg = (f"{log.source}: column {name!r} (point {log.points[name]!r}): {far:,} of {v.size:,} samples "
                   f"({100 * far / v.size:.1f} %) lie far outside its range [{lo:g}, {hi:g}]{unit} (they span "
                   f"{np.min(v):g} to {np.max(v):g}); is the unit in [columns.{name}] right?")
            if fitting:
                raise ValueError(msg)
            if far > MAX_FAR_FRACTION_ESTIMATING * v.size:
                raise ValueError(msg + f" More than {100 * MAX_FAR_FRACTION_ESTIMATING:g} % of the column is: the "
                                 "file is refused, since clipped values would give estimates that mean nothing "
                                 "(fix the unit, or fit the model on data that cover these values)")
            warnings.warn(msg + " They are clipped.", TrendLogWarning, stacklevel=3)
