"""The fleet summary: one row per unit, ranked by f̂ — what a run did to each unit and where it stands.

``FLEET_DIR/summary.parquet`` (written atomically at the end of every ``incipient fleet update``) holds the
columns of :data:`SUMMARY_COLUMNS`, and the run's figures (workers, timings, counts) as JSON in the file's
metadata.  ``alarm`` is whether the unit's alarm is active (null for a unit without an alarm rule: a model
with no band and no ``--alarm-threshold``); ``alarms_raised`` how many alarms the unit has raised so far,
cleared ones included; ``forecast_days`` the days until f̂ is expected to reach the
alarm's level (null unless a crossing is forecast) and ``forecast`` the forecast's sentence
(:mod:`incipient.monitor.forecast`).
"""

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .errors import NoSummaryError, UnknownUnitError
from .tasks import STATUSES, UnitOutcome

__all__ = ["FleetResult", "SUMMARY_COLUMNS", "SUMMARY_FILE", "read_summary"]

SUMMARY_FILE = "summary.parquet"
#: the summary's columns, in file order
SUMMARY_COLUMNS = ("rank", "unit", "status", "f_hat", "stage", "alarm", "unarmed", "alarms_raised", "forecast_days", "forecast", "samples",
                   "days_seen",
                   "last_t_s", "time_zone", "rows_added", "files_applied", "files_skipped", "mi_stages_added",
                   "restarts_added",
                   "created", "attempts", "seconds", "worker", "warnings", "error_type", "error")
_META_KEY = b"incipient.fleet"
_FORMAT = "incipient-fleet-summary"


@dataclass(frozen=True, eq=False)
class FleetResult:
    """The outcome of a fleet run: a :class:`~incipient.fleet.tasks.UnitOutcome` per unit (manifest order)
    and the run's figures (``run``: run id, cluster, workers' start-up and peak memory, timings)."""

    outcomes: tuple
    run: dict = field(default_factory=dict)

    def __len__(self):
        return len(self.outcomes)

    def counts(self):
        """Units per status (every status present, 0 when none)."""
        out = {s: 0 for s in STATUSES}
        for o in self.outcomes:
            out[o.status] = out.get(o.status, 0) + 1
        return out

    @property
    def failed(self):
        return [o for o in self.outcomes if o.status == "failed"]

    def unit(self, unit_id):
        for o in self.outcomes:
            if o.unit == unit_id:
                return o
        raise UnknownUnitError(f"the fleet has no unit {unit_id!r}")

    def ranked(self):
        """Outcomes by rank: largest f̂ first; units without an estimate last, by id."""
        known = sorted((o for o in self.outcomes if _finite(o.f_hat)), key=lambda o: (-o.f_hat, o.unit))
        rest = sorted((o for o in self.outcomes if not _finite(o.f_hat)), key=lambda o: o.unit)
        return known + rest

    def to_dataframe(self):
        """The summary table (:data:`SUMMARY_COLUMNS`), ranked."""
        import numpy as np
        import pandas as pd

        rows = []
        for i, o in enumerate(self.ranked()):
            d = o.to_dict()
            d["rank"] = i + 1 if _finite(o.f_hat) else None
            d["warnings"] = "\n".join(o.warnings)
            rows.append(d)
        df = pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS))
        types = {"rank": "Int64", "alarm": "boolean", "forecast_days": "float64", "f_hat": "float64",
                 "last_t_s": "float64", "days_seen": "float64", "seconds": "float64", "created": "bool",
                 "unarmed": "bool"}
        for c in ("samples", "rows_added", "files_applied", "files_skipped", "mi_stages_added", "restarts_added",
                  "attempts", "alarms_raised"):
            types[c] = "int64"
        for c in ("unit", "status", "stage", "time_zone", "worker", "warnings", "error_type", "error"):
            types[c] = "string"
        df = df.astype(types)
        df.index = np.arange(len(df))
        return df

    def save(self, path):
        """Write the summary to ``path`` (Parquet) atomically, the run's figures in its metadata."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        from ..io.tables import atomic_path

        path = Path(path)
        table = pa.Table.from_pandas(self.to_dataframe(), preserve_index=False)
        meta = json.dumps({"format": _FORMAT, "version": 1, "run": self.run}, default=_plain)
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), _META_KEY: meta.encode()})
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp)
        return path

    @classmethod
    def load(cls, path):
        """Read a summary written by :meth:`save`."""
        import pyarrow.parquet as pq

        path = Path(path)
        if not path.exists():
            raise NoSummaryError(f"no fleet summary at {path} (run `incipient fleet update` first)")
        try:
            table = pq.read_table(path)
        except Exception as err:
            raise NoSummaryError(f"{path}: not a readable fleet summary ({err})") from None
        meta = json.loads((table.schema.metadata or {}).get(_META_KEY, b"{}"))
        if meta.get("format") != _FORMAT:
            raise NoSummaryError(f"{path}: not a fleet summary (written by `incipient fleet update`)")
        df = table.to_pandas()
        outcomes = []
        for row in df.to_dict("records"):
            d = {k: _none(v) for k, v in row.items()}
            d["warnings"] = tuple(w for w in (d.get("warnings") or "").split("\n") if w)
            outcomes.append(UnitOutcome.from_dict(d))
        return cls(tuple(outcomes), meta.get("run", {}))


def read_summary(fleet_dir):
    """The summary of the last run in ``fleet_dir``: a :class:`FleetResult` (outcomes ranked)."""
    fleet_dir = Path(fleet_dir)
    if not fleet_dir.is_dir():
        raise NoSummaryError(f"no fleet directory {fleet_dir}")
    return FleetResult.load(fleet_dir / SUMMARY_FILE)


def _finite(v):
    return v is not None and isinstance(v, (int, float)) and math.isfinite(v)


def _none(v):
    import pandas as pd

    try:
        if v is None or pd.isna(v):
            return None
    except (TypeError, ValueError):
        return v
    if hasattr(v, "item"):
        return v.item()
    return v


def _plain(v):
    if hasattr(v, "item"):
        return v.item()
    return str(v)
