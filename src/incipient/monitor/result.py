"""What one monitor update produced: per-sample estimates, what the MI stages did, what the gap rule did."""

from dataclasses import dataclass, field

import numpy as np

from ..results import TimeSeriesResult

__all__ = ["MonitorResult", "ESTIMATE_COLUMNS"]

#: the per-sample columns, in file order (``fault`` only when the data carried the truth)
ESTIMATE_COLUMNS = ("t_s", "f_hat", "stage", "residual", "y", "y_hat", "filled", "fault")


@dataclass(frozen=True, eq=False)
class MonitorResult(TimeSeriesResult):
    """Estimates of one update, one row per sample (bridged samples included, flagged ``filled``); a member
    of the result family (:class:`~incipient.results.TimeSeriesResult`).

    Attributes
    ----------
    t_s, f_hat, stage, residual, y, y_hat, filled : arrays
        Time (s), fault estimate (held through MI stages), stage ('MI'/'FE'), output error y - ŷ, measured
        and reconstructed model output, whether the sample was bridged by interpolation.
    fault : array or None
        The true fault, when the data carried it (NaN on bridged samples); ``None`` otherwise.
    updates : list of dict
        One entry per MI stage completed in this update.
    events : list of dict
        Restarts after long gaps.
    dropped : dict
        Rows dropped for a missing value, per column.
    spec : dict
        The monitor's description.
    """

    t_s: np.ndarray
    f_hat: np.ndarray
    stage: np.ndarray
    residual: np.ndarray
    y: np.ndarray
    y_hat: np.ndarray
    filled: np.ndarray
    fault: np.ndarray | None = None
    updates: list = field(default_factory=list)
    events: list = field(default_factory=list)
    dropped: dict = field(default_factory=dict)
    spec: dict = field(default_factory=dict)

    @classmethod
    def empty(cls, with_truth, spec):
        z = np.zeros(0)
        return cls(z, z, np.zeros(0, dtype="<U2"), z, z, z, np.zeros(0, dtype=bool), z if with_truth else None,
                   spec=spec)

    @classmethod
    def from_parts(cls, parts, with_truth, updates, events, spec, dropped):
        """From (t, rows [y, exog...], truth, filled, learning output) segments."""
        def cat(get):
            return np.concatenate([get(p) for p in parts])

        return cls(
            t_s=cat(lambda p: p[0]), f_hat=cat(lambda p: p[4]["f_hat"]), stage=cat(lambda p: p[4]["stage"]),
            residual=cat(lambda p: p[4]["e"]), y=cat(lambda p: p[1][:, 0]), y_hat=cat(lambda p: p[4]["y_hat"]),
            filled=cat(lambda p: p[3]),
            fault=cat(lambda p: p[2]) if with_truth else None, updates=updates, events=events, spec=spec,
            dropped=dropped)

    def __len__(self):
        return len(self.t_s)

    @property
    def has_truth(self):
        return self.fault is not None

    COLUMNS = ESTIMATE_COLUMNS[:-1]  # required in a file; ``fault`` is optional

    def columns(self):
        """name -> array, in :data:`ESTIMATE_COLUMNS` order (``fault`` only with the truth)."""
        return {c: getattr(self, c) for c in ESTIMATE_COLUMNS if c != "fault" or self.has_truth}

    def _columns(self):
        return self.columns()

    def _metadata(self):
        return {"spec": self.spec, "updates": self.updates, "events": self.events, "dropped": self.dropped}

    @classmethod
    def _from_table(cls, df, meta):
        return cls(**{c: df[c].to_numpy() for c in ESTIMATE_COLUMNS[:-1]},
                   fault=df["fault"].to_numpy(dtype=float) if "fault" in df.columns else None,
                   updates=list(meta.get("updates", [])), events=list(meta.get("events", [])),
                   dropped=dict(meta.get("dropped", {})), spec=dict(meta.get("spec", {})))

    def metrics(self, start_s=None):
        """Error metrics against the truth (:func:`~incipient.results.error_metrics` over the samples with
        a known truth), or ``None`` when the data carried no truth."""
        return super().metrics(start_s)

    def save(self, path):
        """Write the estimates (``.csv`` or ``.parquet``, by suffix) atomically, with the update's
        description in the file (:mod:`incipient.results`); returns the path."""
        return super().save(path)

    @classmethod
    def load(cls, path):
        """Read estimates written by :meth:`save` or by ``incipient estimate`` / ``monitor update`` (the
        per-sample columns; the description when the file carries it)."""
        from ..results import read_result_table

        df, meta = read_result_table(path)
        missing = [c for c in ESTIMATE_COLUMNS[:-1] if c not in df.columns]
        if missing:
            raise ValueError(f"{path}: not an estimates file, lacks column(s) {missing}")
        return cls._from_table(df, meta)
