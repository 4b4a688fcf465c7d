"""What a fault monitor is: the fitted model, the estimator settings and the learning policy (immutable)."""

from dataclasses import dataclass, field, replace

from .._validate import non_negative
from ..learning import OnlineLearning, Schedule
from .alarms import AlarmSpec

__all__ = ["MonitorSpec", "DEFAULT_MAX_GAP_S"]

#: gaps in the data up to this long are bridged by linear interpolation; longer ones restart the estimator
DEFAULT_MAX_GAP_S = 60.0


@dataclass(frozen=True, eq=False)
class MonitorSpec:
    """The immutable half of a fault monitor (the other half, :class:`~incipient.monitor.MonitorState`,
    changes with every update).

    Parameters
    ----------
    learning : OnlineLearning
        The estimator (a :class:`~incipient.observers.SlidingModeFaultEstimator`, single-rate, whose model is
        a fitted :class:`~incipient.models.FuzzyRelationalModel`) and the learning policy: its ``schedule``
        (``None``: fault estimation only, the model never changes) and MI guards.
    time_column : str
        Column of the data holding the sample time in seconds (optional in a table: without it rows are
        taken as consecutive samples following the last one seen).
    truth_column : str or None
        Column holding the true fault, when the data have one (simulations); metrics appear only then.
    max_gap_s : float
        Gap rule.  A gap (missing samples, or rows dropped for a missing value) of at most ``max_gap_s``
        seconds is bridged by linear interpolation of the model's columns; the bridged rows are estimated
        and flagged ``filled``.  A longer gap restarts the estimator at the first sample after it, from
        rest with f̂ held at its last value (:meth:`SlidingModeFaultEstimator.initial_state` with
        ``f_hat0``); an MI stage in progress starts again after the gap.  Default 60 s.
    config : dict or None
        The model's configuration (as written by ``incipient fit``), kept for provenance and labels.
    trust : EstimateTrust or None
        The validity rule, band and reachable range (:class:`~incipient.trust.EstimateTrust`, from the fit).
        With it every sample is checked (authority of the fault input, coverage by the training, the
        configured conditions, settling), f̂ is held where a sample is not valid, and the estimates carry
        ``valid``, ``f_hat_lo``/``f_hat_hi`` and ``at_limit``; ``None``: every sample integrates (the
        paper's estimator) and is reported valid.
    alarm : AlarmSpec or None
        The alarm rule (:class:`~incipient.monitor.alarms.AlarmSpec`: threshold on the band's bound nearest
        zero, confirmation and clear times, hysteresis); ``None``: no alarms.
    """

    learning: OnlineLearning
    time_column: str = "t_s"
    truth_column: str | None = None
    max_gap_s: float = DEFAULT_MAX_GAP_S
    config: dict | None = field(default=None, repr=False)
    trust: object = None
    alarm: object = None

    def __post_init__(self):
        if not isinstance(self.learning, OnlineLearning):
            raise TypeError(f"learning must be an OnlineLearning, got {type(self.learning).__name__}")
        if not hasattr(self.model, "R_"):
            raise ValueError("the monitor needs a fitted model (call fit() first)")
        non_negative("max_gap_s", self.max_gap_s)
        if self.alarm is not None and not isinstance(self.alarm, AlarmSpec):
            raise TypeError(f"alarm must be an AlarmSpec or None, got {type(self.alarm).__name__}")

    @classmethod
    def fe_only(cls, estimator, **kw):
        """Fault estimation alone with ``estimator`` (no on-line learning)."""
        return cls(OnlineLearning(estimator, schedule=None), **kw)

    @classmethod
    def with_schedule(cls, estimator, schedule, **kw):
        """OLFES with ``schedule`` (a :class:`~incipient.learning.Schedule`, or None for FE only); the
        remaining keywords that are OnlineLearning guards go to it, the others to the spec."""
        guards = {k: kw.pop(k) for k in list(kw) if k in OnlineLearning.__dataclass_fields__}
        return cls(OnlineLearning(estimator, schedule=schedule, **guards), **kw)

    @property
    def estimator(self):
        return self.learning.estimator

    @property
    def model(self):
        return self.learning.estimator.model

    @property
    def schedule(self):
        return self.learning.schedule

    @property
    def sample_time_s(self):
        return float(self.model.sample_time_s)

    @property
    def output(self):
        return self.model.output

    @property
    def inputs(self):
        return tuple(self.model.input_names)

    @property
    def extra_columns(self):
        """Data columns read besides the model's: those the validity conditions test."""
        return () if self.trust is None else tuple(c for c in self.trust.rule.columns
                                                   if c not in (self.output, *self.inputs))

    def replace(self, **changes):
        return replace(self, **changes)

    def describe(self):
        """Plain-data summary (for ``monitor show`` and results)."""
        s = self.schedule
        return {"output": self.output, "inputs": list(self.inputs), "sample_time_s": self.sample_time_s,
                "schedule": None if s is None else s.to_dict(), "time_column": self.time_column,
                "truth_column": self.truth_column, "max_gap_s": self.max_gap_s,
                "fault_channel": self.estimator.fault_channel, "n_rules": self.model.n_rules,
                "trust": None if self.trust is None else self.trust.to_dict(),
                "alarm": None if self.alarm is None else self.alarm.to_dict()}


def schedule_from_text(text):
    """'once-only', 'weekly', 'two-week' (Table 5), 'MI_DAYS,FE_DAYS', or 'none'/'' for FE only."""
    from ..learning import TABLE5_SCHEDULES
    from ..units import DAY_S

    if text is None or str(text).strip().lower() in ("", "none", "fe", "off"):
        return None
    if text in TABLE5_SCHEDULES:
        return TABLE5_SCHEDULES[text]
    try:
        mi, fe = (float(v) for v in str(text).split(","))
    except ValueError:
        raise ValueError(f"schedule must be once-only, weekly, two-week, none or 'MI_DAYS,FE_DAYS', got {text!r}") \
            from None
    return Schedule(mi * DAY_S, fe * DAY_S, str(text))
