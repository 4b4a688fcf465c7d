"""The cells of a trend log's column as numbers: error text and bad quality flags become missing values
(counted), status words become 1/0, a number may carry its unit (``55.2 °F``).

- missing: an empty cell and ``#VALUE!``, ``#N/A``, ``#DIV/0!``, ``#REF!``, ``#NUM!``, ``N/A``, ``NA``,
  ``NaN``, ``null``, ``None``, ``--``, ``-``, ``?``, ``***``, ``error``, and the words building-automation
  exports write for a point they could not read: ``Offline``, ``Off-line``, ``Unavailable``, ``No Data``,
  ``NoData``, ``Comm Fail``, ``Comm Failure``, ``Comm Loss``, ``Unreliable``, ``Bad``, ``Invalid`` (in any
  case); a column's own words for that are given in its ``states`` with the value ``nan``, and a word its
  ``states`` maps to a number (``Bad = 0`` on a filter's status) is that number;
- quality flags in braces: ``{ok}``, ``{overridden}``, ``{alarm}``, ``{unackedAlarm}`` keep the value;
  ``{stale}``, ``{fault}``, ``{down}``, ``{disabled}``, ``{null}``, ``{unknown}`` make it missing;
- words: ``On``/``Off``, ``True``/``False``, ``Yes``/``No``, ``Open``/``Closed``, ``Occupied``/
  ``Unoccupied``, ``Active``/``Inactive``, ``Enabled``/``Disabled``, ``Run``/``Stop``,
  ``Running``/``Stopped`` are 1/0, and a column's own words (``states``: ``Auto``, ``Hand``, ``Standby``)
  their given values;
- a number followed by a unit (``55.2 °F``, ``55.2 degF``, ``40 %``, ``1,250 cfm``): the number, and the
  unit returned for the caller to convert (every cell of a column must carry the same one).

Anything else (``high``, ``12..5``) is an error naming the column, the row and the cell.
"""

from dataclasses import dataclass, field

import numpy as np

__all__ = ["CellCounts", "parse_cells", "MISSING_TEXT", "STATE_WORDS"]

MISSING_TEXT = frozenset(["", "#value!", "#n/a", "#div/0!", "#ref!", "#num!", "#name?", "n/a", "na", "nan", "null",
                          "none", "--", "-", "?", "***", "error", "err", "offline", "off-line", "unavailable",
                          "no data", "nodata", "comm fail", "comm failure", "comm loss", "unreliable", "bad",
                          "invalid"])
_INFINITE = frozenset(["inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"])
_GOOD_FLAGS = frozenset(["ok", "overridden", "alarm", "unackedalarm"])
_BAD_FLAGS = frozenset(["stale", "fault", "down", "disabled", "null", "unknown", "nan"])
STATE_WORDS = {"on": 1.0, "off": 0.0, "true": 1.0, "false": 0.0, "yes": 1.0, "no": 0.0, "open": 1.0, "closed": 0.0,
               "occupied": 1.0, "unoccupied": 0.0, "active": 1.0, "inactive": 0.0, "enabled": 1.0, "disabled": 0.0,
               "run": 1.0, "stop": 0.0, "running": 1.0, "stopped": 0.0}
# thousands groups start with 1-9 ('1,250'): '0,125' is a decimal comma, refused, not the number 125
_NUMBER = r"^(?P<num>[+-]?(?:[1-9]\d{0,2}(?:,\d{3})+|\d+)(?:\.\d*)?(?:[eE][+-]?\d+)?|[+-]?\.\d+(?:[eE][+-]?\d+)?)" \
          r"\s*(?P<unit>[^\d\s,.;:].*)?$"  # a unit starts with a letter or sign (°, %, µ), never a digit or ','"


@dataclass
class CellCounts:
    """What became of one column's cells: ``missing`` (error text or empty), ``flagged`` (a stale/fault
    quality flag), ``examples`` (the error texts seen, with their counts) and the ``unit`` the cells carry."""

    missing: int = 0
    flagged: int = 0
    examples: dict = field(default_factory=dict)
    unit: str | None = None

    @property
    def total(self):
        return self.missing + self.flagged


def mark_missing(values, missing_values, counts=None):
    """``values`` (floats) with those equal to one of ``missing_values`` (a point's error numbers, such as
    -273.15 or 999) set to NaN; each counted in ``counts`` (a :class:`CellCounts`, when given) as a missing
    cell under its number."""
    v = np.asarray(values, dtype=float)
    if not missing_values or v.size == 0:
        return v
    v = v.copy()
    for x in missing_values:
        hit = np.isclose(v, float(x), rtol=1e-12, atol=1e-12)
        k = int(np.count_nonzero(hit))
        if k:
            v[hit] = np.nan
            if counts is not None:
                counts.missing += k
                counts.examples[f"{float(x):g}"] = counts.examples.get(f"{float(x):g}", 0) + k
    return v


def parse_cells(values, name, first_row=0, rows=None, states=None, decimal="."):
    """(float array, :class:`CellCounts`) of the cells ``values`` of column ``name``; NaN where missing.

    ``rows``: the file row of each cell (for the error message), default ``first_row + index``.  ``states``:
    the column's own status words -> value (any case), over :data:`STATE_WORDS`.  ``decimal``: ``","`` for
    an export that writes decimal commas (``73,9``; a dot there groups thousands: ``1.250,5``)."""
    import pandas as pd

    from .quantities import canonical_unit

    a = np.asarray(values)
    counts = CellCounts()
    if a.dtype.kind in "fiub":
        v = a.astype(float)
        counts.missing = int(np.count_nonzero(~np.isfinite(v)))
        if counts.missing:
            counts.examples["nan"] = counts.missing
        return np.where(np.isfinite(v), v, np.nan), counts
    text = pd.Series(a, dtype=object).map(lambda c: "" if c is None or (isinstance(c, float) and np.isnan(c))
                                          else " ".join(str(c).split()))
    if decimal == ",":
        text = _decimal_comma(text, name, first_row, rows)
    out = pd.to_numeric(text, errors="coerce").to_numpy(dtype=float, copy=True)  # the common case: numbers
    out[np.isinf(out)] = np.nan  # 'inf' is no reading: it goes the way of the other error texts below
    todo = np.isnan(out)
    if not todo.any():
        return out, counts
    rest = text[todo]
    flag = rest.str.extract(r"\{(\w+)\}", expand=False).str.casefold()
    rest = rest.str.replace(r"\s*\{\w+\}\s*", " ", regex=True).str.strip()
    unknown_flag = flag.notna() & ~flag.isin(_GOOD_FLAGS | _BAD_FLAGS)
    if unknown_flag.any():
        _refuse(name, text, todo, unknown_flag, first_row, rows, "an unknown quality flag")
    bad_flag = flag.isin(_BAD_FLAGS).to_numpy()
    folded = rest.str.casefold()
    own = {" ".join(str(k).split()).casefold(): float(v) for k, v in (states or {}).items()}
    vocabulary = {**STATE_WORDS, **own}
    # states = {X = nan}: a word of the point's own for no reading; a word it maps to a number ('Bad' = 0 on a
    # filter status) is a reading, whatever the built-in list says
    no_reading = (MISSING_TEXT | _INFINITE | {k for k, v in own.items() if np.isnan(v)}) - \
        {k for k, v in own.items() if not np.isnan(v)}
    missing = folded.isin(no_reading).to_numpy() & ~bad_flag
    words = folded.map(vocabulary).to_numpy(dtype=float)
    parts = rest.str.extract(_NUMBER)
    number = pd.to_numeric(parts["num"].str.replace(",", "", regex=False), errors="coerce").to_numpy(dtype=float)
    value = np.where(np.isfinite(words), words, number)
    value[missing | bad_flag] = np.nan
    unreadable = ~(missing | bad_flag) & ~np.isfinite(value)
    if unreadable.any():
        comma = rest[unreadable].str.fullmatch(r"[+-]?\d+,\d+(?:\s*\S+)?").any()
        hint = (" (a decimal comma? set [reading] decimal = \",\")" if comma else
                f" (a status word of this point? give its value in [columns.{name}] states, or nan for a word "
                f"that means no reading)")
        _refuse(name, text, todo, pd.Series(unreadable, index=rest.index), first_row, rows, "a cell that is not a "
                "number, a known status word or error text" + hint)
    units = parts["unit"].where(np.isfinite(number) & ~bad_flag & ~missing).dropna().map(canonical_unit).dropna()
    if len(units):
        distinct = list(dict.fromkeys(units))
        if len(distinct) > 1:
            i = units.index[units != distinct[0]][0]
            row = _row(i, first_row, rows)
            raise ValueError(f"column {name!r} mixes units in its cells: {distinct[0]!r} and, at row {row}, "
                             f"{text.iloc[i]!r}")
        counts.unit = distinct[0]
    out[todo] = value
    counts.flagged = int(bad_flag.sum())
    counts.missing = int(missing.sum())
    for t in rest[missing]:
        key = t or "(empty)"
        counts.examples[key] = counts.examples.get(key, 0) + 1
    for t in flag[bad_flag]:
        key = "{" + t + "}"
        counts.examples[key] = counts.examples.get(key, 0) + 1
    return out, counts


def _row(i, first_row, rows):
    return first_row + int(i) if rows is None else int(rows[int(i)])


# with decimal commas a dot groups thousands ('1.250,5', '12.000'); a group is 1-3 digits, then groups of 3
_GROUPED = r"^([+-]?)([1-9]\d{0,2}(?:\.\d{3})+)(?![\d.])"


def _decimal_comma(text, name, first_row, rows):
    """Cells of a decimal-comma export as numbers with a decimal point: thousands dots dropped ('1.250,5' ->
    '1250.5', '12.000' -> '12000'); a dot that does not group thousands ('1.25') is refused, naming its row (it
    would otherwise be read as a decimal point, a thousand times off)."""
    import pandas as pd

    text = text.str.replace(_GROUPED, lambda m: m.group(1) + m.group(2).replace(".", ""), regex=True)
    stray = text.str.contains(r"^[+-]?\d*\.\d", regex=True).to_numpy(dtype=bool)
    if stray.any():
        _refuse(name, text, None, pd.Series(stray), first_row, rows,
                "a decimal point in a decimal-comma export ([reading] decimal = \",\": a dot there groups thousands, "
                "as in '1.250,5')")
    return text.str.replace(r"^([+-]?\d*),(\d)", r"\1.\2", regex=True)


def _refuse(name, text, todo, mask, first_row, rows, what):
    i = int(mask[mask].index[0])
    raise ValueError(f"column {name!r} has {what} at row {_row(i, first_row, rows)}: {text.iloc[i]!r}")
