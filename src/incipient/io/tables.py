"""Reading and writing data tables: CSV or Parquet, with or without incipient's metadata line; every write
is atomic (a temporary file beside the target, flushed, then renamed over it)."""

from pathlib import Path

from ..results import TABLE_SUFFIXES, _atomic_path as atomic_path, _csv_precision, _suffix

__all__ = ["read_table", "read_columns", "count_rows", "write_table", "atomic_path", "time_seconds", "numeric_column",
           "TABLE_SUFFIXES"]


def numeric_column(values, name, first_row=0):
    """A column as floats; a cell that is not a number (``#VALUE!``, ``--``, text) is an error naming the
    column, the row (counted from 0 after the header; ``first_row`` is the row of ``values[0]``) and the
    cell.  Empty cells and ``nan`` are NaN, for the caller to treat as missing."""
    import numpy as np
    import pandas as pd

    a = np.asarray(values)
    if a.dtype.kind in "fiub":
        return a.astype(float)
    num = pd.to_numeric(pd.Series(a), errors="coerce").to_numpy(dtype=float)
    bad = np.isnan(num) & pd.notna(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"column {name!r} has a value that is not a number at row {first_row + i}: {a[i]!r}")
    return num


def _numbers_with_text(values):
    """True for a text column with at least one number in it (``#VALUE!`` among readings); False for a
    numeric column and for one with no number at all (datetimes as text: left to :func:`time_seconds`)."""
    import numpy as np
    import pandas as pd

    a = np.asarray(values)
    return a.dtype.kind == "O" and bool(np.isfinite(pd.to_numeric(pd.Series(a), errors="coerce")).any())


def time_seconds(values, name):
    """A time column as float seconds: numbers as they are, datetimes as seconds since 1970-01-01 UTC (a
    zone-aware column in UTC, a zone-free one taken as UTC); anything else is an error naming the column."""
    import numpy as np

    dtype = getattr(values, "dtype", None)
    # a zone-aware pandas column (or index), numpy- or pyarrow-backed
    tz = getattr(dtype, "tz", None) or getattr(getattr(dtype, "pyarrow_dtype", None), "tz", None)
    if tz is not None:
        import pandas as pd

        values = pd.to_datetime(pd.Series(values)).dt.tz_convert("UTC").dt.tz_localize(None).to_numpy()
    elif getattr(getattr(dtype, "pyarrow_dtype", None), "unit", None) is not None:  # a zone-free pyarrow timestamp
        import pandas as pd

        values = pd.to_datetime(pd.Series(values)).to_numpy()
    a = np.asarray(values)
    if np.issubdtype(a.dtype, np.datetime64):
        missing = np.isnat(a)
        if missing.any():  # NaT would read as -9.2e9 s, an order error far from its cause
            raise ValueError(f"column {name!r} has {int(missing.sum())} missing time(s), the first at row "
                             f"{int(np.argmax(missing))}: every row needs its time")
        return a.astype("datetime64[ns]").astype(np.int64) / 1e9
    try:
        return a.astype(float)
    except (TypeError, ValueError):
        first = next((v for v in a if not isinstance(v, (int, float))), a[0] if a.size else None)
        raise ValueError(f"column {name!r} must hold times in seconds or datetimes, got e.g. {first!r} (text "
                         "timestamps are not parsed yet: convert them to seconds or to a datetime column)") from None


def _csv_skip(path):
    with Path(path).open("rb") as fh:  # bytes: any encoding's '#' (an export's encoding is the reader's business)
        return 1 if fh.readline().lstrip(b"\xef\xbb\xbf").startswith(b"#") else 0


def read_table(path):
    """DataFrame from ``.csv`` (a first line starting with '#' is metadata and skipped) or ``.parquet``."""
    import pandas as pd

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such data file: {path}")
    suffix = _suffix(path)
    if suffix == ".parquet":
        return pd.read_parquet(path)
    return pd.read_csv(path, skiprows=_csv_skip(path), **_csv_precision())


def read_columns(path, wanted, optional=(), batch_rows=None):
    """The columns ``wanted`` (all required) and ``optional`` (if present) of a table, and only those.

    Returns an iterator of dicts name -> float array: one dict for the whole file, or with ``batch_rows``
    successive blocks of at most that many rows (a Parquet file is read batch by batch, so memory follows
    the batch, not the file).  A missing required column is an error naming it, and so is a cell of text in
    a required column of numbers (naming its row: :func:`numeric_column`)."""
    from contextlib import closing

    first = 0
    with closing(_read_blocks(path, wanted, optional, batch_rows)) as blocks:  # its file closed on an error too
        for block in blocks:
            for c in wanted:
                if _numbers_with_text(block[c]):
                    block[c] = numeric_column(block[c], c, first)
            first += len(block[wanted[0]]) if wanted else 0
            yield block


def _read_blocks(path, wanted, optional, batch_rows):
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such data file: {path}")
    suffix = _suffix(path)
    if suffix == ".parquet":
        import pyarrow.parquet as pq

        pf = pq.ParquetFile(path)
        have = pf.schema_arrow.names
        missing = [c for c in wanted if c not in have]
        if missing:
            raise ValueError(f"{path.name} lacks column(s) {missing} (has {have})")
        cols = list(dict.fromkeys([*wanted, *(c for c in optional if c in have)]))
        if batch_rows is None:
            t = pf.read(columns=cols)
            yield {c: t.column(c).to_numpy() for c in cols}
            return
        for batch in pf.iter_batches(batch_size=int(batch_rows), columns=cols):
            yield {c: batch.column(c).to_numpy(zero_copy_only=False) for c in cols}
        return
    import pandas as pd

    skip = _csv_skip(path)
    have = list(pd.read_csv(path, skiprows=skip, nrows=0).columns)
    missing = [c for c in wanted if c not in have]
    if missing:
        raise ValueError(f"{path.name} lacks column(s) {missing} (has {have})")
    cols = list(dict.fromkeys([*wanted, *(c for c in optional if c in have)]))
    if batch_rows is None:
        df = pd.read_csv(path, skiprows=skip, usecols=cols, **_csv_precision())
        yield {c: df[c].to_numpy() for c in cols}
        return
    with pd.read_csv(path, skiprows=skip, usecols=cols, **_csv_precision(), chunksize=int(batch_rows)) as reader:
        for df in reader:
            yield {c: df[c].to_numpy() for c in cols}


def count_rows(path):
    """The number of data rows of a ``.parquet`` (from its metadata) or ``.csv`` file (its lines, less the
    header and a metadata line): the total of a progress bar."""
    path = Path(path)
    if _suffix(path) == ".parquet":
        import pyarrow.parquet as pq

        return pq.ParquetFile(path).metadata.num_rows
    lines, last = 0, b"\n"
    with path.open("rb") as fh:
        while chunk := fh.read(1 << 20):
            lines += chunk.count(b"\n")
            last = chunk[-1:]
    lines += last != b"\n"  # a last line without its newline
    return max(lines - 1 - _csv_skip(path), 0)


def write_table(columns, path):
    """Write ``columns`` (name -> array) to ``.csv`` or ``.parquet`` (by suffix) atomically."""
    import pyarrow as pa

    path = Path(path)
    suffix = _suffix(path, "output file")
    table = pa.table({k: v for k, v in columns.items()})
    with atomic_path(path) as tmp:
        if suffix == ".parquet":
            import pyarrow.parquet as pq

            pq.write_table(table, tmp)
        else:
            import pyarrow.csv as pcsv

            pcsv.write_csv(table, tmp, write_options=pcsv.WriteOptions(quoting_style="needed"))
    return path
