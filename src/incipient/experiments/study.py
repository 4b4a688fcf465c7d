"""The result object every reproduction returns, how it is written to disk, and its headline."""

import json
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from ..results import TABLE_SUFFIXES, TimeSeriesResult, read_result_table

__all__ = ["StudyResult", "StudyMetrics", "HEADLINES", "headline"]

#: study id -> function(metrics) -> the few numbers ``incipient reproduce`` prints (registered by each study
#: module with :func:`headline`)
HEADLINES = {}


def headline(*study_ids):
    """Register the decorated ``function(metrics) -> dict`` as the headline of the studies ``study_ids``."""
    def register(fn):
        for sid in study_ids:
            HEADLINES[sid] = fn
        return fn

    return register


class StudyMetrics(dict):
    """A study's metrics: a dict (``result.metrics["rmse_weekly"]``) that is also callable like every
    result's ``metrics()`` (returning the same dict)."""

    def __call__(self, start_s=None):
        if start_s is not None:
            raise ValueError("a study's metrics are computed by the study; start_s does not apply")
        return self


@dataclass(frozen=True)
class StudyResult(TimeSeriesResult):
    """One figure or table: its runs (label -> result with ``t_s``, ``fault``, ``f_hat``), settings and
    metrics.  ``series`` is the tidy time-series table written to ``<id>.csv``.

    ``metrics`` is a :class:`StudyMetrics` dict (``metrics()`` returns it too); :meth:`headline` gives the
    numbers ``incipient reproduce`` prints.  ``save(dir)`` writes ``<id>.csv`` (the series, with id,
    settings and metrics on its metadata line) and ``<id>.json`` (id, settings, metrics); ``save(file)`` with
    a ``.csv`` / ``.parquet`` suffix writes that one file; :meth:`load` reads either (the runs are not
    stored)."""

    id: str
    settings: dict
    metrics: dict = field()  # field(): the name would otherwise take TimeSeriesResult.metrics as its default
    series: pd.DataFrame
    runs: dict = field(default_factory=dict, repr=False)
    plot: str = "estimates"  # 'estimates' (fault and f_hat per run) or 'fit' (measured vs model output)

    def __post_init__(self):
        if not isinstance(self.metrics, StudyMetrics):
            object.__setattr__(self, "metrics", StudyMetrics(self.metrics))

    def _columns(self):
        return {c: self.series[c].to_numpy() for c in self.series.columns}

    def _metadata(self):
        return {"id": self.id, "settings": self.settings, "metrics": dict(self.metrics), "plot": self.plot}

    @classmethod
    def _from_table(cls, df, meta):
        return cls(meta.get("id", ""), meta.get("settings", {}), meta.get("metrics", {}), df,
                   plot=meta.get("plot", "estimates"))

    def to_dataframe(self):
        return self.series

    def to_json(self):
        return {"id": self.id, "settings": self.settings, "metrics": dict(self.metrics)}

    def headline(self):
        """The study's few headline numbers (what ``incipient reproduce`` prints)."""
        fn = HEADLINES.get(self.id)
        if fn is None:
            raise KeyError(f"no headline registered for study {self.id!r}")
        return fn(self.metrics)

    def save(self, path):
        """Into a directory: ``<id>.csv`` and ``<id>.json``, returns their paths; to a ``.csv`` / ``.parquet``
        file: the series with the metadata in the file, returns the path."""
        path = Path(path)
        if path.suffix.lower() in TABLE_SUFFIXES:
            return super().save(path)
        path.mkdir(parents=True, exist_ok=True)
        csv = super().save(path / f"{self.id}.csv")
        js = path / f"{self.id}.json"
        js.write_text(json.dumps(self.to_json(), indent=2, default=float))
        return csv, js

    @classmethod
    def load(cls, path):
        """Read a study written by :meth:`save` (``<id>.csv`` / ``.parquet``, or the directory and id as
        ``DIR/<id>``)."""
        path = Path(path)
        if path.suffix.lower() not in TABLE_SUFFIXES:
            path = path.with_name(path.name + ".csv")
        df, meta = read_result_table(path)
        return cls._from_table(df, meta)
