"""Reading data tables: CSV or Parquet, with or without incipient's metadata line."""

from pathlib import Path

import pandas as pd

__all__ = ["read_table"]


def read_table(path):
    """DataFrame from ``.csv`` (a first line starting with '#' is metadata and skipped) or ``.parquet``."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such data file: {path}")
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        return pd.read_parquet(path)
    if suffix == ".csv":
        with path.open() as fh:
            skip = 1 if fh.readline().startswith("#") else 0
        return pd.read_csv(path, skiprows=skip)
    raise ValueError(f"data file must end in .csv or .parquet, got {path.name!r}")
