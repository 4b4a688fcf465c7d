"""The result object every reproduction returns, and how it is written to disk."""

import json
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

__all__ = ["StudyResult"]


@dataclass(frozen=True)
class StudyResult:
    """One figure or table: its runs (label -> result with ``t_s``, ``fault``, ``f_hat``), settings and
    metrics.  ``series`` is the tidy time-series table written to ``<id>.csv``."""

    id: str
    settings: dict
    metrics: dict
    series: pd.DataFrame
    runs: dict = field(default_factory=dict, repr=False)
    plot: str = "estimates"  # 'estimates' (fault and f_hat per run) or 'fit' (measured vs model output)

    def to_dataframe(self):
        return self.series

    def to_json(self):
        return {"id": self.id, "settings": self.settings, "metrics": self.metrics}

    def save(self, out_dir):
        """Write ``<id>.csv`` and ``<id>.json`` into ``out_dir``; returns their paths."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        csv = out / f"{self.id}.csv"
        js = out / f"{self.id}.json"
        self.series.to_csv(csv, index=False)
        js.write_text(json.dumps(self.to_json(), indent=2, default=float))
        return csv, js
