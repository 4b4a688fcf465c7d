"""Result objects: time series with their settings, exportable to pandas, CSV and Parquet; error metrics.

Every result of the package (estimator runs, OLFES runs, monitor updates, studies, plant and coil records)
is a :class:`TimeSeriesResult`: ``to_dataframe()``, ``save(path)``, ``load(path)`` and ``metrics()`` behave
the same everywhere, and every file carries its metadata the same way:

- Parquet: one JSON document in the file's schema metadata under the key ``incipient``;
- CSV: one first line ``# incipient: {json}``, then the columns (:func:`incipient.io.read_table` and
  :func:`read_result_table` skip it).

The metadata always holds ``kind`` (the result's class) and ``version`` (the package's); the rest is the
result's own (settings, what an OLFES stage did, a coil record's design and faults, ...).
"""

import json
import os
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

__all__ = ["TimeSeriesResult", "SimulatedRecord", "EstimationResult", "FaultTrace", "error_metrics", "rmse", "mean_offset",
           "write_result_table", "read_result_table", "META_KEY", "CSV_PREFIX", "TABLE_SUFFIXES"]

#: key of the metadata in a Parquet file's schema
META_KEY = "incipient"
#: start of the metadata line of a CSV file
CSV_PREFIX = "# incipient: "
TABLE_SUFFIXES = (".csv", ".parquet")


# ---------------------------------------------------------------------------------------------- metrics
def _rms(x):
    return float(np.sqrt(np.mean(x**2)))


def rmse(a, b):
    """Root mean square of ``a - b`` (arrays of equal shape): sqrt(mean((a - b)^2))."""
    return _rms(np.asarray(a) - np.asarray(b))


def error_metrics(t_s, fault, f_hat, start_s=0.0):
    """Final error, mean absolute error and RMSE of ``f_hat`` against ``fault`` for t >= ``start_s``.

    ``final_error`` is f(t_end) - f_hat(t_end); the means are over the window [start_s, t_end].
    """
    t_s = np.asarray(t_s)
    sel = t_s >= start_s
    if not sel.any():
        raise ValueError(f"start_s={start_s!r} leaves no samples (record ends at {t_s[-1]!r} s)")
    err = np.asarray(fault)[sel] - np.asarray(f_hat)[sel]
    return {
        "final_error": float(err[-1]),
        "mean_abs_error": float(np.mean(np.abs(err))),
        "rmse": _rms(err),
        "window_start_s": float(start_s),
        "window_end_s": float(t_s[-1]),
    }


def mean_offset(t_s, fault, f_hat, start_s):
    """Mean of f_hat - f over t >= ``start_s`` (the "offset" of Fig. 14)."""
    sel = np.asarray(t_s) >= start_s
    return float(np.mean(np.asarray(f_hat)[sel] - np.asarray(fault)[sel]))


# ---------------------------------------------------------------------------------------------- files
@lru_cache(maxsize=1)
def _version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("incipient")
    except PackageNotFoundError:  # running from a source tree without installing
        return "unknown"


def _plain(x):
    """JSON fallback: numpy scalars and arrays as numbers and lists, anything else as its string."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _suffix(path, what="data file"):
    suffix = Path(path).suffix.lower()
    if suffix not in TABLE_SUFFIXES:
        raise ValueError(f"{what} must end in .csv or .parquet, got {Path(path).name!r}")
    return suffix


@contextmanager
def _atomic_path(path):
    """Yield a temporary path beside ``path``; on success it is flushed to disk and renamed over ``path``,
    on any error (or interruption) it is removed and ``path`` is left as it was (also
    :func:`incipient.io.tables.atomic_path`)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_result_table(columns, metadata, path, float_format=None):
    """Write ``columns`` (name -> 1-D array) and ``metadata`` (a JSON-able dict; ``version`` is added) to
    ``.parquet`` (metadata in the schema under :data:`META_KEY`) or ``.csv`` (metadata on a first line
    starting with :data:`CSV_PREFIX`; floats written with ``float_format``, default exact), atomically.
    The same columns and metadata always give the same bytes.  Returns the path."""
    import pandas as pd

    path = Path(path)
    suffix = _suffix(path, "output file")
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = json.dumps({**metadata, "version": _version()}, sort_keys=True, default=_plain)
    df = pd.DataFrame(columns)
    with _atomic_path(path) as tmp:
        if suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pandas(df, preserve_index=False)
            table = table.replace_schema_metadata({**(table.schema.metadata or {}), META_KEY.encode(): meta.encode()})
            pq.write_table(table, tmp)
        else:
            with tmp.open("w", newline="") as fh:
                fh.write(CSV_PREFIX + meta + "\n")
                df.to_csv(fh, index=False, float_format=float_format)
    return path


def _csv_precision():
    """Exact float parsing: pandas 3 parses round-trip by default (and deprecates the option)."""
    import pandas as pd

    return {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def read_result_table(path):
    """Read a table written by :func:`write_result_table` (or any CSV/Parquet table): ``(DataFrame,
    metadata dict)``, the metadata empty when the file has none."""
    import pandas as pd

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such data file: {path}")
    if _suffix(path) == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        raw = (table.schema.metadata or {}).get(META_KEY.encode())
        return table.to_pandas(), (json.loads(raw) if raw else {})
    with path.open() as fh:
        first = fh.readline()
    meta = json.loads(first[len(CSV_PREFIX):]) if first.startswith(CSV_PREFIX) else {}
    df = pd.read_csv(path, skiprows=1 if first.startswith("#") else 0, **_csv_precision())
    return df, meta


# ---------------------------------------------------------------------------------------------- the family
class TimeSeriesResult:
    """What every result object shares: per-sample columns and a metadata dict, from which ``to_dataframe``,
    ``save``, ``load`` and ``metrics`` follow uniformly.

    A result class declares ``COLUMNS`` (the per-sample attribute names, in file order), or overrides
    :meth:`_columns`; ``TRUTH`` / ``ESTIMATE`` name the attributes holding the true fault and its estimate
    (``ESTIMATE = None``: a record without an estimate, whose :meth:`metrics` is ``None``).  Its
    :meth:`_metadata` (default: ``settings``, if it has them) goes into the file, and :meth:`_from_table`
    (default: ``cls(**columns, settings=...)``) rebuilds it from a file.
    """

    COLUMNS = ()
    TRUTH = "fault"
    ESTIMATE = "f_hat"
    #: how CSV files write floats (None: exactly, every digit a round trip needs)
    CSV_FLOAT_FORMAT = None

    # -- what a result class provides
    def _columns(self):
        """name -> 1-D array, in file order."""
        return {c: getattr(self, c) for c in self.COLUMNS}

    def _metadata(self):
        """The JSON-able metadata written beside the columns."""
        settings = getattr(self, "settings", None)
        return {} if settings is None else {"settings": settings}

    @classmethod
    def _from_table(cls, df, meta):
        """The result from the columns and metadata of a file."""
        kw = {c: df[c].to_numpy() for c in cls.COLUMNS}
        if "settings" in getattr(cls, "__dataclass_fields__", {}):
            kw["settings"] = meta.get("settings", {})
        return cls(**kw)

    # -- the shared interface
    def to_dataframe(self):
        """The per-sample columns as a DataFrame."""
        import pandas as pd

        return pd.DataFrame(self._columns())

    def save(self, path):
        """Write the columns to ``.csv`` or ``.parquet`` (by suffix) with the metadata in the file (module
        docstring); returns the path."""
        return write_result_table(self._columns(), {"kind": type(self).__name__, **self._metadata()}, path,
                                  self.CSV_FLOAT_FORMAT)

    @classmethod
    def load(cls, path):
        """Read a result written by :meth:`save`."""
        df, meta = read_result_table(path)
        missing = [c for c in cls.COLUMNS if c not in df.columns]
        if missing:
            raise ValueError(f"{path}: not a {cls.__name__} file, lacks column(s) {missing}")
        return cls._from_table(df, meta)

    def metrics(self, start_s=None):
        """:func:`error_metrics` of the estimate against the truth over the samples where the truth is known
        (from ``start_s``; default the first of them), or ``None`` when the truth is unknown (or the result
        holds no estimate)."""
        if self.ESTIMATE is None or self.TRUTH is None:
            return None
        truth = getattr(self, self.TRUTH, None)
        if truth is None:
            return None
        truth = np.asarray(truth, dtype=float)
        known = np.isfinite(truth)
        if not known.any():
            return None
        t = np.asarray(self.t_s)[known]
        return error_metrics(t, truth[known], np.asarray(getattr(self, self.ESTIMATE))[known],
                             t[0] if start_s is None else start_s)

    def rmse(self, start_s=None):
        """RMSE of the estimate against the truth from ``start_s`` (``metrics()['rmse']``); an error naming
        why where the truth is unknown."""
        m = self.metrics(start_s)
        if m is None:
            raise ValueError(f"the true fault is unknown in this {type(self).__name__}; the RMSE needs ground truth")
        return m["rmse"]


class SimulatedRecord(TimeSeriesResult):
    """A simulated record: a ``columns`` dict (name -> 1-D array, ``t_s`` first) with the true faults in
    ``fault_*`` columns and no estimate; ``record["name"]`` and ``len(record)`` read it.  Floats go to CSV
    with ten significant digits."""

    ESTIMATE = None
    CSV_FLOAT_FORMAT = "%.10g"

    def __getitem__(self, name):
        return self.columns[name]

    def __len__(self):
        return len(self.columns["t_s"])

    def _columns(self):
        return self.columns


@dataclass(frozen=True)
class FaultTrace(TimeSeriesResult):
    """A fault estimate against its truth: ``t_s`` (or days, as the owner says), ``fault``, ``f_hat`` —
    what the plots read (e.g. a decimated view of a long run)."""

    t_s: np.ndarray
    fault: np.ndarray
    f_hat: np.ndarray

    COLUMNS = ("t_s", "fault", "f_hat")


@dataclass(frozen=True)
class EstimationResult(TimeSeriesResult):
    """Output of a fault estimator run, one row per fine step.

    Attributes
    ----------
    t_s : time, s
    fault : true fault (NaN where unknown, e.g. on measured data)
    f_hat : fault estimate
    e : output error y - yhat
    s : sliding surface
    nu : switching term
    y, y_hat : measured and reconstructed model output
    settings : the estimator settings that produced it
    run_off : per fine step, whether the model's own output had run off far outside the output's range at
        that model sample (the estimator held f̂ and re-anchored the model there); all False when not known
        (read back from a file: not written by :meth:`save`)
    """

    t_s: np.ndarray
    fault: np.ndarray
    f_hat: np.ndarray
    e: np.ndarray
    s: np.ndarray
    nu: np.ndarray
    y: np.ndarray
    y_hat: np.ndarray
    settings: dict = field(default_factory=dict)
    run_off: np.ndarray | None = field(default=None, repr=False, compare=False)

    COLUMNS = ("t_s", "fault", "f_hat", "e", "s", "nu", "y", "y_hat")

    def __post_init__(self):
        if self.run_off is None:
            object.__setattr__(self, "run_off", np.zeros(len(self.t_s), dtype=bool))
