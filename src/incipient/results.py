"""Result objects: time series with their settings, exportable to pandas, CSV, Parquet and JSON."""

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["EstimationResult", "FaultTrace", "error_metrics"]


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
        "rmse": float(np.sqrt(np.mean(err**2))),
        "window_start_s": float(start_s),
        "window_end_s": float(t_s[-1]),
    }


@dataclass(frozen=True)
class FaultTrace:
    """A fault estimate against its truth: ``t_s`` (or days, as the owner says), ``fault``, ``f_hat`` —
    what the plots read (e.g. a decimated view of a long run)."""

    t_s: np.ndarray
    fault: np.ndarray
    f_hat: np.ndarray


@dataclass(frozen=True)
class EstimationResult:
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

    _COLUMNS = ("t_s", "fault", "f_hat", "e", "s", "nu", "y", "y_hat")

    def to_dataframe(self):
        return pd.DataFrame({name: getattr(self, name) for name in self._COLUMNS})

    def metrics(self, start_s=0.0):
        """:func:`error_metrics` of this run (needs a known true fault)."""
        if not np.all(np.isfinite(self.fault)):
            raise ValueError("the true fault is unknown in this result; metrics need ground truth")
        return error_metrics(self.t_s, self.fault, self.f_hat, start_s)

    def save(self, path):
        """Write the time series (``.csv`` or ``.parquet``) and the settings beside it (``.json``)."""
        path = Path(path)
        df = self.to_dataframe()
        if path.suffix == ".csv":
            df.to_csv(path, index=False)
        elif path.suffix == ".parquet":
            df.to_parquet(path, index=False)
        else:
            raise ValueError(f"path must end in .csv or .parquet, got {str(path)!r}")
        path.with_suffix(".json").write_text(json.dumps({"settings": self.settings}, indent=2, default=str))
        return path

    @classmethod
    def load(cls, path):
        """Read a result written by :meth:`save`."""
        path = Path(path)
        df = pd.read_csv(path) if path.suffix == ".csv" else pd.read_parquet(path)
        meta = path.with_suffix(".json")
        settings = json.loads(meta.read_text())["settings"] if meta.exists() else {}
        return cls(**{c: df[c].to_numpy() for c in cls._COLUMNS}, settings=settings)
