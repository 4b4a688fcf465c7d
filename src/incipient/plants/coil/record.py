"""A simulated cooling-coil record: columns with units in their names, metadata, and file I/O (the result
family's format, :mod:`incipient.results`)."""

from dataclasses import dataclass, field

from ...results import SimulatedRecord, read_result_table

__all__ = ["CoilRecord", "read_record", "MEASURED_COLUMNS"]

#: what a building-automation trend log of the subsystem holds: time, the sensor's outlet-air temperature,
#: its set point, the valve command, the fan's commanded air flow and the inlet conditions (no true fault,
#: no true outlet state, no actual air flow, no duty)
MEASURED_COLUMNS = ("t_s", "t_ao_degc", "t_aod_degc", "u_v", "m_air_desired_kg_s", "t_ai_degc", "w_ai_kg_kg",
                    "t_cws_degc")


@dataclass(frozen=True)
class CoilRecord(SimulatedRecord):
    """Columns (name -> array, units in the name: ``t_ao_degc``, ``m_air_kg_s``, ``u_v`` ...), metadata
    (design, faults, seed, ...) and the simulator state at the end (a ``CoilState``: a run continued from
    it equals one run; ``final_state.to_dict()`` is JSON-able, to save it).

    A record holds the faults' ground truth (``fault_*`` columns) but no estimate: :meth:`metrics` is
    ``None``."""

    columns: dict
    metadata: dict
    final_state: object = field(default=None, repr=False)

    def measured(self):
        """The record as a trend log would hold it: :data:`MEASURED_COLUMNS` only, the fault description
        withheld from the metadata (what real monitoring data look like)."""
        meta = {**self.metadata, "faults": "withheld", "truth": "withheld"}
        return CoilRecord({c: self.columns[c] for c in MEASURED_COLUMNS}, meta, self.final_state)

    def days(self, day_s=86_400.0):
        """The record cut into consecutive pieces of ``day_s`` seconds (the last may be shorter)."""
        import numpy as np

        t = np.asarray(self.columns["t_s"])
        k = np.floor((t - t[0]) / day_s).astype(int)
        edges = np.flatnonzero(np.diff(k)) + 1
        for a, b in zip([0, *edges], [*edges, len(t)]):
            yield CoilRecord({c: v[a:b] for c, v in self.columns.items()}, dict(self.metadata))

    def _metadata(self):
        return dict(self.metadata)

    @classmethod
    def _from_table(cls, df, meta):
        meta = {k: v for k, v in meta.items() if k not in ("kind", "version")}
        return cls({c: df[c].to_numpy() for c in df.columns}, meta)

    def save(self, path):
        """Write ``.parquet`` (metadata in the file's schema) or ``.csv`` (metadata on a first comment
        line, values to 10 significant digits); the same record always gives the same bytes."""
        return super().save(path)

    @classmethod
    def load(cls, path):
        """Read a record written by :meth:`save` (``final_state`` is not stored: None)."""
        df, meta = read_record(path)
        return cls._from_table(df, meta)


def read_record(path):
    """Read a record written by :meth:`CoilRecord.save`: (DataFrame, metadata dict)."""
    df, meta = read_result_table(path)
    if "coil_wet" in df:
        df["coil_wet"] = df["coil_wet"].astype(bool)
    return df, meta
