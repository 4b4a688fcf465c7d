"""Alarms on a unit's fault estimate: raised when the band's bound nearest zero stays beyond a threshold for
a confirmation time, cleared with hysteresis.

The rule, per valid sample (samples that are not valid neither count nor reset anything):

- a positive fault: the band's lower bound ``f_hat_lo`` (or f̂ where there is no band) above ``threshold``;
  a negative fault (a valve stuck closed gives f̂ < 0): the upper bound ``f_hat_hi`` below ``-threshold``;
- **raised** when that holds for ``persistence_s`` of valid time in a row (one sign throughout);
- **cleared** when the same bound is back within ``clear`` of zero (``f_hat_lo < clear``, or
  ``f_hat_hi > -clear``) for ``clear_s`` of valid time in a row.  ``clear < threshold`` is the hysteresis:
  an estimate that wanders about the threshold does not chatter.

Time is counted in samples (each valid sample is one sample time), so an update split anywhere gives the
same events as one update: :class:`AlarmState` carries the counts across.  :func:`scan_alarms` is the one
code path (a compiled loop over the samples, :mod:`.alarm_kernel`, imported when first used).
"""

import math
from dataclasses import asdict, dataclass

import numpy as np

from .._validate import non_negative
from ..units import HOUR_S

__all__ = ["AlarmSpec", "AlarmState", "alarm_spec", "default_out_of_reach", "scan_alarms", "EVENT_COLUMNS", "DEFAULT_THRESHOLD_FACTOR",
           "DEFAULT_CLEAR_RATIO", "DEFAULT_PERSISTENCE_S", "SIDES"]

#: without a threshold given, the threshold is this many band half-widths: the bound nearest zero must sit
#: a whole band clear of zero, i.e. f̂ beyond twice the half-width (the smallest detectable fault)
DEFAULT_THRESHOLD_FACTOR = 1.0
#: without a clear level given, the alarm clears below this fraction of the threshold
DEFAULT_CLEAR_RATIO = 0.5
#: valid time the condition must hold to raise (and, by default, to clear) an alarm
DEFAULT_PERSISTENCE_S = 12 * HOUR_S
#: columns of the events table (``UNIT.history/events.parquet``); ``part`` is added by the store
EVENT_COLUMNS = ("t_s", "kind", "sign", "bound", "level", "since_t_s")

_KINDS = ("raised", "cleared")
#: a ``[fault] direction`` as the alarm's side
SIDES = {"both": 0, "positive": 1, "negative": -1}


def unarmed_text(f_hat="f_hat", arm=None):
    """Why a unit with a band watches no alarm (:func:`default_out_of_reach`), in words; ``f_hat`` how the
    page writes f̂, ``arm`` how this user arms one."""
    return (f"none armed (the default threshold needs {f_hat} beyond what it can reach short of its limit"
            + (f"{arm})" if arm else ")"))


def pending_text(alarm, forecast, f_hat="f̂"):
    """Why a forecast says its limit is reached while the unit's alarm is not active, in words, or None: the
    limit is the alarm's level (f̂ beyond the threshold plus the band's half-width), which the daily mean can
    pass before the band's bound has stayed past the threshold for the rule's persistence time.  ``alarm``: a
    unit summary's alarm (its ``rule`` and ``active``), ``forecast`` a :class:`~.forecast.Forecast` or its
    ``to_dict()``."""
    status = None if forecast is None else (forecast.get("status") if isinstance(forecast, dict) else forecast.status)
    if not alarm or alarm.get("active") or status != "beyond":
        return None
    rule = AlarmSpec.from_dict(alarm["rule"])
    return (f"the alarm is not raised yet: it needs the band's bound past {rule.signed(rule.threshold)} for "
            f"{rule.persistence_s / 3600:g} valid h without a break, and {f_hat} has not stayed there that long")


def compared_text(has_band):
    """What an alarm rule compares with its threshold, in words: the band's bound nearest zero, or f̂
    itself where the unit has no band (:func:`scan_alarms`)."""
    return "the band's bound nearest zero" if has_band else "f̂ itself (the unit has no band)"


@dataclass(frozen=True)
class AlarmSpec:
    """An alarm rule in fault units (those of f̂).

    Parameters
    ----------
    threshold : float
        Raise level, > 0: the bound nearest zero beyond ``+threshold`` (or ``-threshold``).
    clear : float
        Clear level, 0 <= clear < threshold: the bound back within ``clear`` of zero.
    persistence_s, clear_s : float
        Valid time (s) the raise or the clear condition must hold without a break.
    basis : str
        How the threshold was chosen (for the report): ``"given"`` or ``"band x FACTOR"``.
    side : int
        The sign of fault an alarm is raised for: +1 or -1 (a fault that can only grow one way, ``[fault]
        direction``), 0 (default) either.
    """

    threshold: float
    clear: float
    persistence_s: float = DEFAULT_PERSISTENCE_S
    clear_s: float = DEFAULT_PERSISTENCE_S
    basis: str = "given"
    side: int = 0

    def __post_init__(self):
        if not (math.isfinite(self.threshold) and self.threshold > 0):
            raise ValueError(f"alarm threshold must be a positive number (fault units), got {self.threshold!r}")
        if not (math.isfinite(self.clear) and 0.0 <= self.clear < self.threshold):
            raise ValueError(f"alarm clear level must lie in [0, threshold {self.threshold:g}) (the hysteresis), "
                             f"got {self.clear!r}")
        non_negative("alarm persistence_s", self.persistence_s)
        non_negative("alarm clear_s", self.clear_s)
        if self.side not in (-1, 0, 1):
            raise ValueError(f"alarm side must be +1, -1 or 0 (either), got {self.side!r}")

    def samples(self, sample_time_s):
        """(samples to raise, samples to clear): at least one each."""
        def count(s):
            return max(1, int(math.ceil(s / sample_time_s - 1e-9)))

        return count(self.persistence_s), count(self.clear_s)

    def f_hat_level(self, band_half_width=None):
        """The f̂ at which the bound reaches the threshold (threshold + the band's half-width)."""
        return self.threshold + (band_half_width or 0.0)

    def signed(self, value, plus_minus="+-"):
        """``value`` as a level on the rule's side: ``+v`` or ``-v`` for a one-sided rule, ``+-v`` (or
        ``plus_minus`` v) for either side."""
        mark = {1: "+", -1: "-", 0: plus_minus}[self.side]
        return f"{mark}{value:.4g}"

    @property
    def side_words(self):
        """The rule's side in words: 'a positive fault only', 'a negative fault only', or '' for either."""
        return {1: "a positive fault only", -1: "a negative fault only", 0: ""}[self.side]

    @property
    def side_text(self):
        """:attr:`side_words` for a line of text: ' (a positive fault only)', or '' for either."""
        return f" ({self.side_words})" if self.side else ""

    def to_dict(self):
        return asdict(self)

    @classmethod
    def from_dict(cls, d):
        return None if d is None else cls(**d)


def default_out_of_reach(band, reach, factor=DEFAULT_THRESHOLD_FACTOR):
    """Whether the default alarm (threshold ``factor`` x the band's half-width) would need f̂ beyond ``reach``,
    the largest |f̂| short of the estimator's limit: then no default alarm is armed (:func:`alarm_spec`)."""
    return band is not None and reach is not None and factor * band.half_width + band.half_width > reach


def alarm_spec(band=None, threshold=None, clear=None, persistence_s=DEFAULT_PERSISTENCE_S, clear_s=None,
               factor=DEFAULT_THRESHOLD_FACTOR, reach=None, side=0):
    """The :class:`AlarmSpec` a unit is started with, or ``None`` (no alarm) when neither a ``threshold``
    nor a ``band`` (:class:`~incipient.trust.FaultBand`) to derive one from is given.

    Defaults: threshold = ``factor`` x the band's half-width; clear = half the threshold; clear time = the
    persistence time.  ``reach``: the largest |f̂| short of the estimator's limit (where f̂ stops meaning the
    fault's size); a default threshold that would need f̂ beyond it (threshold + half-width > reach) arms
    no alarm (None; :func:`default_out_of_reach` says so): an alarm closer to the band than the default
    margin is raised by the model's own error where the season or the load differs from the training
    record's (a healthy twin of the README's leaking valve raised one 3 days after the leak did).  A given
    ``threshold`` is the user's, however near the band.  ``side``: +1 or -1 to raise alarms for faults of that
    sign only (:data:`SIDES` of a ``[fault] direction``), 0 for either."""
    if threshold is None:
        if band is None:
            return None
        non_negative("alarm threshold factor", factor)
        threshold, basis = factor * band.half_width, f"band x {factor:g}"
        if default_out_of_reach(band, reach, factor):
            return None
    else:
        basis = "given"
    clear = DEFAULT_CLEAR_RATIO * threshold if clear is None else clear
    return AlarmSpec(float(threshold), float(clear), float(persistence_s),
                     float(persistence_s if clear_s is None else clear_s), basis, int(side))


@dataclass(frozen=True)
class AlarmState:
    """What an alarm carries from one update to the next.

    ``active``: +1 (a positive fault alarmed), -1 (negative), 0 (none); ``pending_sign`` and
    ``pending_n``: the sign and valid samples in a row beyond the threshold while none is active, since
    ``pending_since_t_s``; ``clearing_n``: valid samples in a row within the clear level while one is active,
    since ``clearing_since_t_s``; ``raised_at_t_s``: when the active alarm was raised (NaN: none)."""

    active: int = 0
    pending_sign: int = 0
    pending_n: int = 0
    pending_since_t_s: float = math.nan
    clearing_n: int = 0
    clearing_since_t_s: float = math.nan
    raised_at_t_s: float = math.nan

    def to_dict(self):
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d):
        if not d:
            return cls()
        return cls(**{k: (math.nan if v is None else v) for k, v in d.items()})


def scan_alarms(spec, sample_time_s, t_s, f_hat, f_hat_lo, f_hat_hi, valid, state):
    """Apply the alarm rule ``spec`` (:class:`AlarmSpec`) to new samples after ``state``
    (:class:`AlarmState`).

    Arrays of shape (N,): times (s), f̂, the band (NaN where there is none: f̂ is used), validity.
    Returns ``(events, new_state)``; ``events`` a list of dicts with :data:`EVENT_COLUMNS`: ``kind``
    'raised'/'cleared', ``sign`` +1/-1, ``bound`` the bound's value at the event, ``level`` the threshold
    (raised) or the clear level (cleared), signed like the fault, ``since_t_s`` the first sample of the run
    that confirmed it.  Nothing passed in is changed."""
    from .alarm_kernel import alarm_scan

    t_s, f, lo, hi = (np.ascontiguousarray(a, dtype=float) for a in (t_s, f_hat, f_hat_lo, f_hat_hi))
    need_raise, need_clear = spec.samples(sample_time_s)
    counts = np.array([state.active, state.pending_sign, state.pending_n, state.clearing_n], dtype=np.int64)
    times = np.array([state.pending_since_t_s, state.clearing_since_t_s, state.raised_at_t_s])
    # each event ends a run of at least min(need) valid samples, the first one perhaps carried in
    room = t_s.shape[0] // min(need_raise, need_clear) + 2
    ev_index, ev_kind, ev_sign = (np.empty(room, dtype=np.int64) for _ in range(3))
    ev_since = np.empty(room)
    n_ev = alarm_scan(t_s, f, lo, hi, np.ascontiguousarray(valid, dtype=np.bool_), float(spec.threshold),
                      float(spec.clear), need_raise, need_clear, int(spec.side), counts, times, ev_index, ev_kind,
                      ev_sign, ev_since)
    events = []
    for k in range(n_ev):
        i, kind, sign = int(ev_index[k]), int(ev_kind[k]), int(ev_sign[k])
        level = spec.threshold if kind == 0 else spec.clear
        bound = lo[i] if sign > 0 else hi[i]
        events.append({"t_s": float(t_s[i]), "kind": _KINDS[kind], "sign": sign,
                       "bound": float(bound if math.isfinite(bound) else f[i]), "level": float(sign * level),
                       "since_t_s": float(ev_since[k])})
    active, pending_sign, pending_n, clearing_n = (int(c) for c in counts)
    new = AlarmState(active, pending_sign, pending_n, float(times[0]) if pending_n else math.nan, clearing_n,
                     float(times[1]) if clearing_n else math.nan, float(times[2]) if active else math.nan)
    return events, new

