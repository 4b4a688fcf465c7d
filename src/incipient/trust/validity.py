"""Validity per sample: may the estimate integrate here, and does it mean something?

A sample is valid for fault estimation when

1. **authority**: the model's local steady-state gain from the fault channel to the output
   (:meth:`FuzzyRelationalModel.local_gains`; for a gain channel the sensitivity to the factor 1 + v,
   :func:`~.channel.channel_sensitivity`) has the injection's sign and at least ``authority_floor`` in
   size (with the valve shut or the fan off the fault input moves nothing, and the relay would integrate
   model bias into f_hat);
2. **coverage**: at least ``min_coverage`` of the sample's firing strength falls on rules the training
   excited, and no antecedent lies outside its universe (the model is not extrapolating);
3. **conditions**: the configured gating conditions hold (e.g. ``supply_fan_status >= 0.5``);
4. **settled**: the estimator is past its settling time after a start or a restart.

Where 1-3 fail the estimator holds f_hat (its kernel's ``gate``): the output error is not integrated.
Settling does not hold the estimator (it must integrate to settle); those samples are only flagged.
"""

import operator
import re
from dataclasses import asdict, dataclass

import numpy as np

from .._validate import in_range, non_negative
from .channel import channel_gain, channel_sensitivity

__all__ = ["Condition", "conditions_hold", "settled_after_run_off", "ValidityRule", "sample_validity", "validity_with_history",
           "record_validity", "settling_times", "time_constants_s"]

_OPS = {">=": operator.ge, "<=": operator.le, ">": operator.gt, "<": operator.lt, "==": operator.eq,
        "!=": operator.ne}
_PATTERN = re.compile(r"^\s*(.+?)\s*(>=|<=|==|!=|>|<)\s*([-+0-9.eE]+)\s*$")


@dataclass(frozen=True)
class Condition:
    """A gating condition ``column op value`` (op one of >=, <=, >, <, ==, !=)."""

    column: str
    op: str
    value: float

    @classmethod
    def parse(cls, text):
        """From text such as ``"supply_fan_status >= 0.5"``."""
        m = _PATTERN.match(str(text))
        if not m:
            raise ValueError(f"a validity condition must read 'column OP number' with OP one of {sorted(_OPS)}, "
                             f"got {text!r}")
        return cls(m.group(1), m.group(2), float(m.group(3)))

    def holds(self, values):
        return _OPS[self.op](np.asarray(values, dtype=float), self.value)

    def __str__(self):
        return f"{self.column} {self.op} {self.value:g}"


def conditions_hold(conditions, data, n, skip=0):
    """Rows ``skip`` .. ``n`` of ``data`` (a mapping of columns of ``n`` rows) where every one of
    ``conditions`` holds (all True without conditions)."""
    m = np.ones(n - skip, dtype=bool)
    for c in conditions:
        m &= c.holds(np.asarray(data[c.column], dtype=float)[skip:])
    return m


def settled_after_run_off(t_s, run_off, settle_s):
    """Per sample, the time from which the estimator has settled again after the model last ran off (it is
    re-anchored there and settles as after a restart, ``settle_s``); -inf before any run-off."""
    return np.maximum.accumulate(np.where(run_off, t_s, -np.inf)) + settle_s


@dataclass(frozen=True)
class ValidityRule:
    """The validity rule of a fitted model (stored with it by ``incipient fit``).

    Parameters
    ----------
    channel : str
        The fault channel (an input name or 'output').
    expected_sign : float
        Sign of the injection gain: a gain of the other sign has no (or reversed) authority.
    authority_floor : float or None
        |gain| below which the fault input has no authority (default at fit: a tenth of the typical gain
        over the training data); None: not checked.
    min_coverage : float
        Share of a sample's firing strength that must fall on rules the training excited (default 0.5).
    settle_start_multiple, settle_restart_multiple : float
        Settling time, in multiples of the estimator's filter time constants (:func:`settling_times`),
        after the start of monitoring (default 1: RF + AaF + FEF) and after a restart with f_hat held
        (default 3: RF + AaF; the FEF starts at the held value).
    conditions : tuple of Condition
        Gating conditions on data columns, all of which must hold.
    fault_kind : {'offset', 'gain'}
        The fault channel's kind; authority is judged on :func:`~.channel.channel_sensitivity` of it
        (default 'offset'; a rule stored before the kind existed loads as offset).
    integrating : bool
        The plant integrates (a tank, a store): where the model does not settle, authority is the sign of
        the input's one-step effect (:func:`~.channel.channel_gain`; default False, and for rules stored
        before it).
    """

    channel: str
    expected_sign: float = 1.0
    authority_floor: float | None = None
    min_coverage: float = 0.5
    settle_start_multiple: float = 1.0
    settle_restart_multiple: float = 3.0
    conditions: tuple = ()
    fault_kind: str = "offset"
    integrating: bool = False

    def __post_init__(self):
        in_range("min_coverage", self.min_coverage, 0.0, 1.0)
        non_negative("settle_start_multiple", self.settle_start_multiple)
        non_negative("settle_restart_multiple", self.settle_restart_multiple)
        if self.fault_kind not in ("offset", "gain"):
            raise ValueError(f"fault_kind must be 'offset' or 'gain', got {self.fault_kind!r}")
        if self.authority_floor is not None:
            non_negative("authority_floor", self.authority_floor)
        object.__setattr__(self, "conditions", tuple(c if isinstance(c, Condition) else Condition.parse(c)
                                                     for c in self.conditions))

    @property
    def columns(self):
        """Data columns the conditions read."""
        return tuple(dict.fromkeys(c.column for c in self.conditions))

    def to_dict(self):
        d = asdict(self)
        d["conditions"] = [str(c) for c in self.conditions]
        return d

    @classmethod
    def from_dict(cls, d):
        return cls(**{**d, "conditions": tuple(d.get("conditions", ()))})


def time_constants_s(tf):
    """Sum of the time constants (1 / |Re p| over the poles) of a continuous filter, in seconds."""
    if tf is None:
        return 0.0
    poles = np.roots(np.asarray(tf.den, dtype=float))
    return float(sum(1.0 / abs(p.real) for p in poles if p.real != 0.0))


def settling_times(estimator, rule):
    """(after a start, after a restart with f_hat held) settling times in seconds of ``estimator``."""
    rf, aaf, fef = (time_constants_s(getattr(estimator, k)) for k in ("rf", "aaf", "fef"))
    return rule.settle_start_multiple * (rf + aaf + fef), rule.settle_restart_multiple * (rf + aaf)


def sample_validity(model, rule, data, n_prefix, extra=None):
    """Per sample of ``data`` after its first ``n_prefix`` rows, the gate of the estimator (authority,
    coverage and conditions all hold) and its parts.

    ``data``: mapping of the model's columns, the first ``n_prefix`` rows being the lag history (at least
    ``model.max_lag``; the caller repeats the first row when there is no history).  ``extra``: mapping of
    the conditions' columns over the same rows after the prefix.  Returns a dict of bool arrays
    ``gate``, ``authority``, ``covered``, ``conditions`` of length N - n_prefix.
    """
    L = model.max_lag
    if n_prefix < L:
        raise ValueError(f"sample_validity needs at least max_lag={L} rows of history, got {n_prefix}")
    cut = {k: np.asarray(v)[n_prefix - L:] for k, v in data.items()}
    terms = model.local_terms(cut, rule.channel)  # gains and coverage in one pass
    gain = channel_sensitivity(model, cut, rule.channel, rule.fault_kind, gain=channel_gain(terms, rule.integrating))
    with np.errstate(invalid="ignore"):  # +-inf: an integrating plant's unbounded gain (rule.integrating)
        authority = ~np.isnan(gain) & (np.sign(gain) == np.sign(rule.expected_sign))
        if rule.authority_floor is not None:
            authority &= np.abs(gain) >= rule.authority_floor
    covered = terms.inside & (terms.coverage >= rule.min_coverage)
    cond = np.ones(gain.size, dtype=bool)
    for c in rule.conditions:
        if extra is None or c.column not in extra:
            raise ValueError(f"the validity condition '{c}' needs column {c.column!r}, which the data lack")
        values = np.asarray(extra[c.column], dtype=float)
        if values.shape != gain.shape:
            raise ValueError(f"column {c.column!r} has {values.size} rows, expected {gain.size}")
        cond &= c.holds(values)
    return {"gate": authority & covered & cond, "authority": authority, "covered": covered, "conditions": cond}


def validity_with_history(model, rule, y, exog, prefix_y=(), prefix_exog=(), extra=None):
    """:func:`sample_validity` over rows ``y`` (N,), ``exog`` (N, n_inputs, the model's input order) after
    the lag history ``prefix_y``/``prefix_exog`` (the rows before them; where fewer than max_lag are given,
    e.g. at a start, the first row is repeated); ``extra`` the conditions' columns over the rows."""
    L = model.max_lag
    y = np.asarray(y, dtype=float)
    exog = np.asarray(exog, dtype=float).reshape(len(y), -1)
    prefix_y = np.asarray(prefix_y, dtype=float)
    prefix_exog = np.asarray(prefix_exog, dtype=float).reshape(len(prefix_y), exog.shape[1])
    k = min(L, len(prefix_y))
    py = np.concatenate([np.repeat(y[:1], L - k), prefix_y[len(prefix_y) - k:]])
    pe = np.concatenate([np.repeat(exog[:1], L - k, axis=0), prefix_exog[len(prefix_y) - k:]])
    data = {model.output: np.concatenate([py, y])}
    for c, name in enumerate(model.input_names):
        data[name] = np.concatenate([pe[:, c], exog[:, c]])
    return sample_validity(model, rule, data, L, extra)


def record_validity(model, rule, record):
    """:func:`validity_with_history` over a whole record from its start, with the conditions' columns read
    from ``record``."""
    y = record[model.output]
    exog = np.column_stack([np.asarray(record[v], dtype=float) for v in model.input_names])
    return validity_with_history(model, rule, y, exog, extra={c: record[c] for c in rule.columns if c in record})
