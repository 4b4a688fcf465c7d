"""On-line learning fault estimation scheme, OLFES (paper §2.3, Figs. 5-6, Table 5).

The scheme alternates two stages on the incoming record:

- **MI** (model identification): GRLS (Eq. 4) updates the fuzzy relational model from the stage's data,
  with the fault input held at the last fault estimate (ṁ_a = ṁ_aD - f̂).  The reported f̂ is held.
- **FE** (fault estimation): the model is frozen and the FRSMO (Eq. 10) estimates the fault.

The sliding-mode estimator runs through both stages (its filters stay continuous; in an MI stage it
works with the model as it was at the start of the stage), so the switch back to FE is bumpless.

The trap (issue 5): MI re-fits the model with the fault input held at f̂, so an error f - f̂ present
during MI can be absorbed into the model and then confirmed by the next FE stage.  The MI stage here is
therefore a regularised update, with three documented guards:

1. ``mi_covariance``: P is reset to ``mi_covariance * I`` at the start of every MI stage, so the GRLS
   update is a ridge step toward the current model (small = trust the model; a plain re-fit is a large
   value such as 1e6, the model's own default).
2. ``mi_min_excitation``: a rule is only changed if the stage's data fire it with at least this summed
   strength; rules the stage barely touches keep their confidences (no drift from a few samples).
3. ``mi_max_change``: the largest change of any confidence in one MI stage; beyond it the whole update
   is scaled down (a trust region), so one stage cannot rewrite the model to explain a fault error.

and two that address the trap itself:

4. ``mi_fault_projection`` (stages after the first): before learning, the part of the stage's output error that an error of the
   held fault would explain is removed from the data: with s(n) = d y_model / d(fault input) (central
   difference of the one-step prediction) and r(n) the one-step residual, delta = sum(s r) / sum(s^2) and
   the model learns from y - s delta.  MI then corrects what the fault cannot explain and leaves the fault
   to FE.  (A modelling error that happens to look like s(n) times a constant is not corrected: from data
   with a constant fault input the two cannot be told apart.)
5. ``mi_tie_fault_antecedent``: the update is made the same for rules that differ only in the fault
   antecedent's set (an excitation-weighted mean along that axis), so MI, whose data hold the fault input
   nearly constant, cannot bend the model's sensitivity to the fault that the off-line data taught it.
6. ``later_stages``: which rules the MI stages after the first may change.  The first stage runs when
   monitoring starts, when an incipient fault is still about zero: it may correct every rule its data
   excite (this is what removes a design mismatch, Model B).  Later stages run with a fault present that
   is known only through f̂; measured here (REPRODUCTION.md), letting them re-fit well-identified rules
   absorbs part of f - f̂ each time and f̂ drifts toward zero.  ``'novel-rules'`` (default) lets them
   change only rules whose accumulated excitation (off-line training and earlier stages) is below
   ``mi_novel_excitation`` — operating regions the model has not yet learned — and ``'all'`` lets them
   change every excited rule (the paper's scheme, guards 1-5 only).
"""

import logging
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .._validate import finite_array, in_range, positive

__all__ = ["Schedule", "TABLE5_SCHEDULES", "OnlineLearning", "OlfesResult"]

log = logging.getLogger(__name__)
DAY_S = 86_400.0


@dataclass(frozen=True)
class Schedule:
    """MI for ``mi_s`` then FE for ``fe_s``, repeated; ``fe_s = None`` means one MI stage at the start and
    FE for the rest of the record ("once-only")."""

    mi_s: float = DAY_S
    fe_s: float | None = 7 * DAY_S
    name: str = ""

    def __post_init__(self):
        positive("mi_s", self.mi_s)
        if self.fe_s is not None:
            positive("fe_s", self.fe_s)

    def stages(self, duration_s, step_s):
        """[(kind, first_index, end_index)] over a record of ``duration_s`` sampled every ``step_s``."""
        n = int(round(duration_s / step_s))
        mi = max(int(round(self.mi_s / step_s)), 1)
        out, k = [], 0
        while k < n:
            out.append(("MI", k, min(k + mi, n)))
            k += mi
            if k >= n:
                break
            fe = n - k if self.fe_s is None else max(int(round(self.fe_s / step_s)), 1)
            out.append(("FE", k, min(k + fe, n)))
            k += fe
        return out


#: Table 5 of the paper.
TABLE5_SCHEDULES = {
    "once-only": Schedule(DAY_S, None, "once-only"),
    "weekly": Schedule(DAY_S, 7 * DAY_S, "weekly"),
    "two-week": Schedule(DAY_S, 14 * DAY_S, "two-week"),
}


@dataclass(frozen=True)
class OlfesResult:
    """One OLFES run: per model sample the time, true fault, f̂, stage ('MI'/'FE') and output error; per
    MI stage what the update did (``updates``)."""

    t_s: np.ndarray
    fault: np.ndarray
    f_hat: np.ndarray
    stage: np.ndarray
    e: np.ndarray
    updates: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)

    def to_dataframe(self):
        return pd.DataFrame({"t_s": self.t_s, "fault": self.fault, "f_hat": self.f_hat, "stage": self.stage,
                             "e": self.e})

    def rmse(self, start_s=0.0):
        sel = self.t_s >= start_s
        return float(np.sqrt(np.mean((self.f_hat[sel] - self.fault[sel]) ** 2)))

    def offset(self, start_s=DAY_S):
        """Mean of f̂ - f from ``start_s`` on (after the first MI day by default)."""
        sel = self.t_s >= start_s
        return float(np.mean(self.f_hat[sel] - self.fault[sel]))


@dataclass
class OnlineLearning:
    """OLFES around a :class:`~incipient.observers.SlidingModeFaultEstimator` whose model is a fitted
    :class:`~incipient.models.FuzzyRelationalModel` (updated in place by the MI stages; pass a copy to keep
    the original).  The fault enters the estimator's ``fault_channel`` as x = x_0 + D f (D its
    ``fault_gain``: -1 for the air-flow reduction ṁ_a = ṁ_aD - f, +1 for an actuator offset), so MI trains
    on that column plus D f̂.  Guards: see the module docstring."""

    estimator: object
    schedule: Schedule = field(default_factory=lambda: TABLE5_SCHEDULES["weekly"])
    mi_covariance: float = 10.0
    mi_min_excitation: float = 20.0
    mi_max_change: float = 0.05
    mi_fault_projection: bool = True
    mi_tie_fault_antecedent: bool = True
    later_stages: str = "novel-rules"
    mi_novel_excitation: float = 100.0
    learn: bool = True

    def __post_init__(self):
        positive("mi_covariance", self.mi_covariance)
        in_range("mi_min_excitation", self.mi_min_excitation, 0.0, 1e12)
        in_range("mi_max_change", self.mi_max_change, 0.0, 1.0)
        if self.later_stages not in ("novel-rules", "all"):
            raise ValueError(f"later_stages must be 'novel-rules' or 'all', got {self.later_stages!r}")
        in_range("mi_novel_excitation", self.mi_novel_excitation, 0.0, 1e12)
        if not isinstance(self.schedule, Schedule):
            raise TypeError(f"schedule must be a Schedule, got {type(self.schedule).__name__}")

    def run(self, y, exog, fault=None, progress=None):
        """Run over a record at the model sample time (single-rate estimator): ``y`` (N,), ``exog`` (N,
        n_inputs) in the model's input order, ``fault`` the truth if known.  Returns an OlfesResult."""
        est = self.estimator
        model = est.model
        if est.substeps != 1:
            raise ValueError("OLFES runs the estimator single-rate at the model sample time (mode='single-rate')")
        y = finite_array("y", y)
        exog = finite_array("exog", np.asarray(exog, dtype=float).reshape(len(y), -1), ndim=2)
        n = y.shape[0]
        f_true = np.full(n, np.nan) if fault is None else finite_array("fault", fault)
        dt = model.sample_time_s
        channel = model.channel_index(est.fault_channel)
        names = model.input_names
        state = est.initial_state(y[0], exog[0])
        f_hat = np.empty(n)
        e = np.empty(n)
        stage = np.empty(n, dtype="<U2")
        updates = []
        held = 0.0
        for kind, a, b in self.schedule.stages(n * dt, dt):
            out, state = est.update(y[a:b], exog[a:b], state)
            e[a:b] = out["e"]
            stage[a:b] = kind
            if kind == "FE":
                f_hat[a:b] = out["f_hat"]
                held = float(out["f_hat"][-1])
            else:
                f_hat[a:b] = held
                if self.learn:
                    updates.append(self._identify(model, names, channel, est.fault_gain, y, exog, a, b, held,
                                                  first=not updates))
            if progress is not None:
                progress((b - a) * dt)
        settings = {"schedule": {"name": self.schedule.name, "mi_s": self.schedule.mi_s, "fe_s": self.schedule.fe_s},
                    "learn": self.learn, "mi_covariance": self.mi_covariance,
                    "mi_min_excitation": self.mi_min_excitation, "mi_max_change": self.mi_max_change,
                    "mi_fault_projection": self.mi_fault_projection,
                    "mi_tie_fault_antecedent": self.mi_tie_fault_antecedent, "later_stages": self.later_stages,
                    "mi_novel_excitation": self.mi_novel_excitation,
                    "estimator": est.settings()}
        return OlfesResult(np.arange(n) * dt, f_true, f_hat, stage, e, updates, settings)

    def _identify(self, model, names, channel, fault_gain, y, exog, a, b, held, first):
        """One MI stage: regularised GRLS on rows [a - max_lag, b) with the fault input held at f̂."""
        lo = max(a - model.max_lag, 0)
        data = {name: exog[lo:b, i].copy() for i, name in enumerate(names)}
        data[model.output] = y[lo:b]
        if channel >= 0:
            data[names[channel]] = data[names[channel]] + fault_gain * held
        before = model.R_.copy()  # the confidences in use (constrained, filled)
        known = model.excitation_.copy()  # accumulated before this stage
        delta_fault = 0.0
        if self.mi_fault_projection and channel >= 0 and not first:
            data, delta_fault = _project_out_fault(model, data, names[channel])
        excitation = model.stage_excitation(data)
        model.P_ = self.mi_covariance * np.eye(model.n_rules)
        model.theta_ = before.copy()
        model.partial_fit(data)
        delta = model.theta_ - before
        if self.mi_tie_fault_antecedent and channel >= 0:
            delta, excitation = _tie(model, delta, excitation, names[channel])
        delta[excitation < self.mi_min_excitation] = 0.0
        if not first and self.later_stages == "novel-rules":
            delta[known >= self.mi_novel_excitation] = 0.0
        largest = float(np.max(np.abs(delta))) if delta.size else 0.0
        scale = 1.0 if largest <= self.mi_max_change or largest == 0.0 else self.mi_max_change / largest
        model.set_confidences(before + scale * delta)
        info = {"start_s": a * model.sample_time_s, "first": first, "f_hat_held": held,
                "fault_input_error": delta_fault,
                "rules_updated":
                int(np.sum(np.any(delta != 0.0, axis=1))), "largest_change": largest, "scale": scale}
        log.info("MI stage at %.0f s: %s", info["start_s"], info)
        return info


def _project_out_fault(model, data, column, rel_eps=0.01):
    """Remove from the output the part a constant error of the fault input would explain (guard 4); the
    sensitivity is a central difference over 1 % of the fault input's universe."""
    v = model.variables[column]
    eps = rel_eps * (v.hi - v.lo)
    L = model.max_lag
    y_hat = model.predict(data, "one-step")
    up = dict(data, **{column: data[column] + eps})
    down = dict(data, **{column: data[column] - eps})
    sens = (model.predict(up, "one-step") - model.predict(down, "one-step")) / (2.0 * eps)
    resid = data[model.output][L:] - y_hat
    ss = float(sens @ sens)
    if ss <= 1e-12 * sens.size:
        return data, 0.0
    delta = float(sens @ resid) / ss
    y = data[model.output].copy()
    y[L:] -= sens * delta
    return dict(data, **{model.output: y}), delta


def _tie(model, delta, excitation, column):
    """Excitation-weighted mean of ``delta`` over the fault antecedent's sets, broadcast back (guard 5)."""
    sizes = [model.variables[v].n_sets for v, _ in model.antecedents]
    axes = tuple(i for i, (v, _) in enumerate(model.antecedents) if v == column)
    d = delta.reshape(*sizes, delta.shape[1])
    e = excitation.reshape(sizes)
    total = e.sum(axis=axes, keepdims=True)
    mean = (d * e[..., None]).sum(axis=axes, keepdims=True) / np.where(total > 0, total, 1.0)[..., None]
    tied = np.broadcast_to(mean, d.shape).reshape(delta.shape).copy()
    return tied, np.broadcast_to(total, e.shape).reshape(-1).copy()
