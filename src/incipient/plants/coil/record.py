"""A simulated cooling-coil record: columns with units in their names, metadata, and file I/O."""

import json
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import pandas as pd

__all__ = ["CoilRecord", "read_record"]

_META_KEY = b"incipient"
_CSV_PREFIX = "# incipient: "


def _version():
    try:
        return version("incipient")
    except PackageNotFoundError:  # running from a source tree without installing
        return "unknown"


@dataclass(frozen=True)
class CoilRecord:
    """Columns (name -> array, units in the name: ``t_ao_degc``, ``m_air_kg_s``, ``u_v`` ...), metadata
    (design, faults, seed, ...) and the simulator state at the end (a ``CoilState``: a run continued from
    it equals one run; ``final_state.to_dict()`` is JSON-able, to save it)."""

    columns: dict
    metadata: dict
    final_state: object = field(default=None, repr=False)

    def __getitem__(self, name):
        return self.columns[name]

    def __len__(self):
        return len(self.columns["t_s"])

    def to_dataframe(self):
        return pd.DataFrame(self.columns)

    def save(self, path):
        """Write ``.parquet`` (metadata in the file's schema) or ``.csv`` (metadata on a first comment
        line); the same record always gives the same bytes."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = json.dumps({**self.metadata, "version": _version()}, sort_keys=True, default=str)
        df = self.to_dataframe()
        suffix = path.suffix.lower()
        if suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pandas(df, preserve_index=False)
            table = table.replace_schema_metadata({**(table.schema.metadata or {}), _META_KEY: meta.encode()})
            pq.write_table(table, path)
        elif suffix == ".csv":
            with path.open("w", newline="") as fh:
                fh.write(_CSV_PREFIX + meta + "\n")
                df.to_csv(fh, index=False, float_format="%.10g")
        else:
            raise ValueError(f"output file must end in .parquet or .csv, got {path.name!r}")
        return path


def read_record(path):
    """Read a record written by :meth:`CoilRecord.save`: (DataFrame, metadata dict)."""
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        raw = (table.schema.metadata or {}).get(_META_KEY)
        return table.to_pandas(), (json.loads(raw) if raw else {})
    with path.open() as fh:
        first = fh.readline()
    meta = json.loads(first[len(_CSV_PREFIX):]) if first.startswith(_CSV_PREFIX) else {}
    df = pd.read_csv(path, skiprows=1 if meta else 0)
    if "coil_wet" in df:
        df["coil_wet"] = df["coil_wet"].astype(bool)
    return df, meta
