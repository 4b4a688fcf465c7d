"""What one monitor update produced: per-sample estimates, what the MI stages did, what the gap rule did."""

from dataclasses import dataclass, field

import numpy as np

from ..results import TimeSeriesResult

__all__ = ["MonitorResult", "ESTIMATE_COLUMNS", "trust_headline", "band_verdict"]

#: the per-sample columns, in file order (``fault`` only when the data carried the truth)
ESTIMATE_COLUMNS = ("t_s", "f_hat", "stage", "residual", "y", "y_hat", "filled", "valid", "f_hat_lo", "f_hat_hi",
                    "at_limit", "fault")
#: columns that files written before the validity flag lack (read back as all valid, no band, not at limit)
_LATER_COLUMNS = ("valid", "f_hat_lo", "f_hat_hi", "at_limit")
#: the estimator's own f̂ before the bias map's correction: a column only where the fit kept a map (written
#: after ``f_hat``; the correction applied is ``f_hat_model - f_hat``)
MAP_COLUMN = "f_hat_model"


@dataclass(frozen=True, eq=False)
class MonitorResult(TimeSeriesResult):
    """Estimates of one update, one row per sample (bridged samples included, flagged ``filled``); a member
    of the result family (:class:`~incipient.results.TimeSeriesResult`).

    Attributes
    ----------
    t_s, f_hat, stage, residual, y, y_hat, filled : arrays
        Time (s), fault estimate (held through MI stages; less the bias map's correction where the fit kept
        one, :mod:`incipient.trust.bias_map`), stage ('MI'/'FE'), output error y - ŷ, measured and
        reconstructed model output, whether the sample was bridged by interpolation.
    valid : array of bool
        Whether the sample is valid for fault estimation (the fault input has authority, the training
        covered the operating point, the configured conditions hold and the estimator has settled); f̂ is
        held where the first three fail.  Without a validity rule, True except where the model ran off.  With
        on-line learning, False until the first MI stage ends (nothing is estimated before it).
    f_hat_lo, f_hat_hi : arrays
        The band around f̂ calibrated on fault-free data (NaN without one).
    at_limit : array of bool
        The estimator's f̂ (before a bias map) within 5 % of the edge of the range it can reach (the
        estimator's limit, not the fault's size).
    fault : array or None
        The true fault, when the data carried it (NaN on bridged samples); ``None`` otherwise.
    f_hat_model : array or None
        Where the fit kept a bias map: the estimator's own f̂ before the map's correction (the correction
        applied is ``f_hat_model - f_hat``; equal to ``f_hat`` once an MI update has been accepted, where the
        map no longer applies); ``None`` without a map.
    updates : list of dict
        One entry per MI stage completed in this update.
    events : list of dict
        Restarts after long gaps.
    run_offs : list of dict
        Each stretch of samples where the model's output ran off (``t_s`` of its first sample, ``t_last_s``
        of its last, ``samples``): the estimate was held there and the model re-anchored.
    alarms : list of dict
        Alarms raised and cleared in this update (:func:`~incipient.monitor.alarms.scan_alarms`).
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
    valid: np.ndarray | None = None
    f_hat_lo: np.ndarray | None = None
    f_hat_hi: np.ndarray | None = None
    at_limit: np.ndarray | None = None
    f_hat_model: np.ndarray | None = None
    updates: list = field(default_factory=list)
    events: list = field(default_factory=list)
    run_offs: list = field(default_factory=list)
    alarms: list = field(default_factory=list)
    dropped: dict = field(default_factory=dict)
    spec: dict = field(default_factory=dict)

    def __post_init__(self):
        n = len(self.t_s)
        for name, fill, dtype in (("valid", True, bool), ("f_hat_lo", np.nan, float), ("f_hat_hi", np.nan, float),
                                  ("at_limit", False, bool)):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(n, fill, dtype=dtype))

    @classmethod
    def empty(cls, with_truth, spec):
        z = np.zeros(0)
        return cls(z, z, np.zeros(0, dtype="<U2"), z, z, z, np.zeros(0, dtype=bool), fault=z if with_truth else None,
                   spec=spec)

    @classmethod
    def from_parts(cls, parts, with_truth, updates, events, spec, dropped, trust=None, run_offs=()):
        """From (t, rows [y, exog...], truth, filled, learning output) segments; ``trust``
        (:class:`~incipient.trust.EstimateTrust` or None) gives the band and the reachable range."""
        def cat(get):
            return np.concatenate([get(p) for p in parts])

        f_hat = cat(lambda p: p[4]["f_hat"])
        lo = hi = limit = own = None
        if trust is not None:  # the estimator's own f_hat (before a bias map) says where it is at its limit
            plain = None
            if trust.bias_map is not None:
                own = cat(lambda p: p[4]["f_hat_model"])
                plain = cat(lambda p: p[4]["without_map"])
            lo, hi = trust.bounds(f_hat, own, plain)
            limit = trust.at_limit(f_hat if own is None else own)
        return cls(
            t_s=cat(lambda p: p[0]), f_hat=f_hat, stage=cat(lambda p: p[4]["stage"]),
            residual=cat(lambda p: p[4]["e"]), y=cat(lambda p: p[1][:, 0]), y_hat=cat(lambda p: p[4]["y_hat"]),
            filled=cat(lambda p: p[3]), valid=cat(lambda p: p[4]["valid"]), f_hat_lo=lo, f_hat_hi=hi,
            at_limit=limit, fault=cat(lambda p: p[2]) if with_truth else None, f_hat_model=own,
            updates=updates, events=events, spec=spec, dropped=dropped, run_offs=list(run_offs))

    def __len__(self):
        return len(self.t_s)

    @property
    def has_truth(self):
        return self.fault is not None

    COLUMNS = tuple(c for c in ESTIMATE_COLUMNS[:-1] if c not in _LATER_COLUMNS)  # required in a file

    def columns(self):
        """name -> array, in :data:`ESTIMATE_COLUMNS` order (``fault`` only with the truth), with
        :data:`MAP_COLUMN` after ``f_hat`` where there is a bias map."""
        out = {}
        for c in ESTIMATE_COLUMNS:
            if c != "fault" or self.has_truth:
                out[c] = getattr(self, c)
            if c == "f_hat" and self.f_hat_model is not None:
                out[MAP_COLUMN] = self.f_hat_model
        return out

    def _columns(self):
        return self.columns()

    def _metadata(self):
        return {"spec": self.spec, "updates": self.updates, "events": self.events, "alarms": self.alarms,
                "dropped": self.dropped, "run_offs": self.run_offs}

    @classmethod
    def _from_table(cls, df, meta):
        return cls(**{c: df[c].to_numpy() for c in ESTIMATE_COLUMNS[:-1] if c in df.columns},
                   fault=df["fault"].to_numpy(dtype=float) if "fault" in df.columns else None,
                   f_hat_model=df[MAP_COLUMN].to_numpy(dtype=float) if MAP_COLUMN in df.columns else None,
                   updates=list(meta.get("updates", [])), events=list(meta.get("events", [])),
                   alarms=list(meta.get("alarms", [])), run_offs=list(meta.get("run_offs", [])),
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
        missing = [c for c in cls.COLUMNS if c not in df.columns]
        if missing:
            raise ValueError(f"{path}: not an estimates file, lacks column(s) {missing}")
        return cls._from_table(df, meta)


def trust_headline(f_hat, valid, at_limit, f_hat_lo, f_hat_hi, max_fraction=None, side=0):
    """What the estimates say and how far to trust them: the last valid f̂ and its band, whether the band
    excludes zero (a fault is detected), the valid-time fraction and whether f̂ sat at its reachable
    range's edge for more than ``max_fraction`` of the valid time (default
    :data:`~incipient.trust.saturation.SATURATION_MAX_FRACTION`).  ``side``: the sign the fault can take
    (+1, -1; 0 either: a ``[fault] direction``); a band wholly on the other side is no fault detected but
    the model's error (``wrong_side``).  A dict (None where not known); :func:`band_verdict` says it."""
    if max_fraction is None:
        from ..trust.saturation import SATURATION_MAX_FRACTION as max_fraction
    valid = np.asarray(valid, dtype=bool)
    n_valid = int(valid.sum())
    out = {"valid_fraction": float(valid.mean()) if valid.size else None, "f_hat": None, "f_hat_lo": None,
           "f_hat_hi": None, "detected": None, "wrong_side": False, "side": int(side), "at_limit_fraction": None,
           "saturated": False}
    if not n_valid:
        return out
    k = int(np.flatnonzero(valid)[-1])
    out["f_hat"] = float(f_hat[k])
    if not np.isnan(f_hat_lo[k]):  # NaN: no band; +-inf: open on the side where f_hat is at its limit
        out["f_hat_lo"], out["f_hat_hi"] = float(f_hat_lo[k]), float(f_hat_hi[k])
        excluded = 1 if f_hat_lo[k] > 0.0 else -1 if f_hat_hi[k] < 0.0 else 0
        out["wrong_side"] = bool(side and excluded == -side)
        out["detected"] = bool(excluded and not out["wrong_side"])
    frac = float(np.asarray(at_limit, dtype=bool)[valid].mean())
    out["at_limit_fraction"] = frac
    out["saturated"] = frac > max_fraction
    return out


def band_verdict(headline):
    """What the band of a :func:`trust_headline` says, in words (None without a band)."""
    h = headline
    if h["f_hat_lo"] is None:
        return None
    if h["wrong_side"]:
        where, sign = ("below", "positive") if h["side"] > 0 else ("above", "negative")
        return (f"no fault detected: the band lies {where} zero, which a fault of this kind ({sign} only, [fault] "
                "direction) cannot: the model's error there, not a fault")
    return "a fault: the band excludes zero" if h["detected"] else "no fault detectable: the band holds zero"
