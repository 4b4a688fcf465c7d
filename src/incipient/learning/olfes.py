"""On-line learning fault estimation scheme, OLFES (paper §2.3, Figs. 5-6, Table 5).

The scheme alternates two stages on the incoming record:

- **MI** (model identification): GRLS (Eq. 4) updates the fuzzy relational model from the stage's data,
  with the fault input held at the fault estimate of the FE stage before it (ṁ_a = ṁ_aD - f̂; the
  median of its last day, guard 8), entered as the estimator enters it (x + D f̂, or x (1 + D f̂) for a
  gain fault); for a fault on the output the model learns the output without it (y - D f̂, or
  y / (1 + D f̂)).  The update is kept only if it passes a free-run check (guard 7).
  The reported f̂ is held.
- **FE** (fault estimation): the model is frozen and the FRSMO (Eq. 10) estimates the fault.

The sliding-mode estimator runs through both stages (its filters stay continuous; in an MI stage it
works with the model as it was at the start of the stage), so the switch back to FE is bumpless.

The trap: MI re-fits the model with the fault input held at f̂, so an error f - f̂ present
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
   the model learns from y - s delta (for a fault on the output s is 1, or the predicted output for a
   gain fault).  MI then corrects what the fault cannot explain and leaves the fault to FE.  (A modelling error that happens to look like s(n) times a constant is not corrected: from data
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

and two that make sure an MI stage does no harm:

7. ``mi_accept``: with ``'free-run'`` the stage learns from its first part only and the update
   is kept only if it lowers the model's free-run RMSE (``model.score(data, 'free-run')``) on the held-out
   last ``mi_holdout_fraction`` (default 0.25) of the stage's data, fault input held at f̂ as in MI,
   each free run starting from the measured lag history before the held-out part; a candidate must be
   lower by more than ``mi_accept_margin`` (relative, default 0.01: an update that changes the held-out
   error by less changes rules the held-out part cannot check, and is not kept).  Otherwise the old model is kept and the
   rejection is recorded in the stage's update info (``accepted``, both RMSEs) and logged.  A stage too
   short to split (fewer than ``max_lag + 10`` held-out rows, or a learning part the model cannot fit
   from) is rejected likewise.  ``'two-fold'`` (default) asks the same of the mirror image as well: the
   update learned from the stage's last part (all but its first ``mi_holdout_fraction``) must lower the
   free-run RMSE on that first part by the same margin (``free_run_rmse_old_first``/``_new_first`` in the
   update info).  The update kept is still the one learned from the first part.  A few held-out hours of
   one day are little evidence: an update that helps one part of a day by chance rarely helps the other,
   whereas a correction the model needs (a design mismatch) helps both.  ``'always'`` keeps every update,
   learned from the whole stage (the paper).
8. ``mi_hold_s``: the f̂ reported through an MI stage (and used as the fault input of its data) is the
   median of f̂ over the last ``mi_hold_s`` (default one day, or the whole FE stage if shorter) of the
   previous FE stage, not its last sample, so a transient at the end of an FE stage is not carried
   through the MI stage and learned from.  ``mi_hold_s = 0`` holds the last sample (the paper).
"""

import copy
import logging
from dataclasses import dataclass, field

import numpy as np

from .._validate import finite_array, in_range, positive
from ..results import TimeSeriesResult, mean_offset
from ..faults import enter_fault, remove_fault
from ..units import DAY_S

__all__ = ["Schedule", "TABLE5_SCHEDULES", "OnlineLearning", "LearningState", "OlfesResult"]

log = logging.getLogger(__name__)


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

    def lengths(self, step_s):
        """(MI samples, FE samples or None for 'the rest') at the sample time ``step_s``."""
        mi = max(int(round(self.mi_s / step_s)), 1)
        fe = None if self.fe_s is None else max(int(round(self.fe_s / step_s)), 1)
        return mi, fe

    def stages(self, duration_s, step_s):
        """[(kind, first_index, end_index)] over a record of ``duration_s`` sampled every ``step_s``."""
        n = int(round(duration_s / step_s))
        mi, fe_len = self.lengths(step_s)
        out, k = [], 0
        while k < n:
            out.append(("MI", k, min(k + mi, n)))
            k += mi
            if k >= n:
                break
            fe = n - k if fe_len is None else fe_len
            out.append(("FE", k, min(k + fe, n)))
            k += fe
        return out

    def to_dict(self):
        return {"mi_s": float(self.mi_s), "fe_s": None if self.fe_s is None else float(self.fe_s), "name": self.name}


#: Table 5 of the paper.
TABLE5_SCHEDULES = {
    "once-only": Schedule(DAY_S, None, "once-only"),
    "weekly": Schedule(DAY_S, 7 * DAY_S, "weekly"),
    "two-week": Schedule(DAY_S, 14 * DAY_S, "two-week"),
}


@dataclass(frozen=True, eq=False)
class LearningState:
    """Where the scheme is between two calls of :meth:`OnlineLearning.update` (a value: never mutated).

    Attributes
    ----------
    model : the model in use (after the MI stages so far; an MI stage makes a new one, it never changes
        this one)
    stage : 'MI' or 'FE'; pos : samples already spent in it; mi_done : MI stages completed
    held : the f̂ reported while an MI stage runs (the median of f̂ over the last ``mi_hold_s`` of the
        previous FE stage; 0 before the first FE stage)
    tail_y, tail_exog : the last ``max_lag`` samples seen (the lag prefix of the next MI stage)
    buf_y, buf_exog : tuples of arrays, the data of the MI stage in progress after its lag prefix
    fe_recent : the last f̂ of the FE stage in progress (at most :meth:`OnlineLearning.hold_samples`; kept
        only when an MI stage follows it), from which ``held`` is taken when the stage ends
    """

    model: object
    stage: str = "MI"
    pos: int = 0
    mi_done: int = 0
    held: float = 0.0
    tail_y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tail_exog: np.ndarray | None = None
    buf_y: tuple = ()
    buf_exog: tuple = ()
    fe_recent: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def in_first_mi(self):
        """Whether the first MI stage has not ended yet: nothing has been estimated (f̂ is a held 0)."""
        return self.stage == "MI" and self.mi_done == 0

    def buffered(self):
        """(y, exog) of the MI stage in progress, lag prefix included."""
        return (np.concatenate(self.buf_y) if self.buf_y else np.zeros(0),
                np.concatenate(self.buf_exog) if self.buf_exog else None)


@dataclass(frozen=True)
class OlfesResult(TimeSeriesResult):
    """One OLFES run: per model sample the time, true fault (NaN where unknown), f̂, stage ('MI'/'FE') and
    output error; per MI stage what the update did (``updates``); ``model`` the model after the run (not
    written by :meth:`save`: save the model itself); ``run_off`` per model sample, where the model's own
    output ran off far outside the output's range and the estimator held f̂ and re-anchored it (all False
    when not known, e.g. read back from a file: not written by :meth:`save`).

    Each entry of ``updates`` is a dict: ``start_s`` (the stage's first sample), ``first`` (the first MI
    stage), ``f_hat_held`` (the f̂ the fault input was held at), ``accepted`` (whether the model changed);
    with a check (``mi_accept`` 'free-run' or 'two-fold') ``accept``, ``holdout_samples``,
    ``free_run_rmse_old``/``free_run_rmse_new`` (the held-out last part, before and after) and, for
    'two-fold', ``free_run_rmse_old_first``/``free_run_rmse_new_first`` (the mirror update on the first
    part); ``reason`` where it was rejected; from the learning itself (guards 1-6) ``fault_input_error``,
    ``rules_updated``, ``largest_change`` and ``scale``.  :func:`updates_text` says it in words."""

    t_s: np.ndarray
    fault: np.ndarray
    f_hat: np.ndarray
    stage: np.ndarray
    e: np.ndarray
    updates: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    model: object = field(default=None, repr=False, compare=False)
    run_off: np.ndarray | None = field(default=None, repr=False, compare=False)

    COLUMNS = ("t_s", "fault", "f_hat", "stage", "e")

    def __post_init__(self):
        if self.run_off is None:
            object.__setattr__(self, "run_off", np.zeros(len(self.t_s), dtype=bool))

    def _metadata(self):
        return {"settings": self.settings, "updates": self.updates}

    @classmethod
    def _from_table(cls, df, meta):
        return cls(df["t_s"].to_numpy(), df["fault"].to_numpy(dtype=float), df["f_hat"].to_numpy(),
                   df["stage"].to_numpy().astype(str), df["e"].to_numpy(), list(meta.get("updates", [])),
                   meta.get("settings", {}))

    def offset(self, start_s=None):
        """Mean of f̂ - f from ``start_s`` on (default: after the first MI day of the run)."""
        return mean_offset(self.t_s, self.fault, self.f_hat, self.t_s[0] + DAY_S if start_s is None else start_s)


@dataclass(frozen=True)
class OnlineLearning:
    """OLFES around a :class:`~incipient.observers.SlidingModeFaultEstimator` whose model is a fitted
    :class:`~incipient.models.FuzzyRelationalModel`.  The fault enters the estimator's ``fault_channel`` as
    x = x_0 + D f (D its ``fault_gain``: -1 for the air-flow reduction ṁ_a = ṁ_aD - f, +1 for an actuator
    offset), so MI trains on that column plus D f̂.  Guards: see the module docstring.

    ``schedule=None`` is fault estimation alone (no MI stage); ``learn=False`` runs the schedule (f̂ held
    through the MI stages) without changing the model, the off-line baseline of Table 6.  Nothing given to
    the scheme is changed: the model it learns is a new object in the :class:`LearningState`.
    """

    estimator: object
    schedule: Schedule | None = field(default_factory=lambda: TABLE5_SCHEDULES["weekly"])
    mi_covariance: float = 10.0
    mi_min_excitation: float = 20.0
    mi_max_change: float = 0.05
    mi_fault_projection: bool = True
    mi_tie_fault_antecedent: bool = True
    later_stages: str = "novel-rules"
    mi_novel_excitation: float = 100.0
    mi_accept: str = "two-fold"
    mi_holdout_fraction: float = 0.25
    mi_accept_margin: float = 0.01
    mi_hold_s: float = DAY_S
    learn: bool = True

    def __post_init__(self):
        positive("mi_covariance", self.mi_covariance)
        in_range("mi_min_excitation", self.mi_min_excitation, 0.0, 1e12)
        in_range("mi_max_change", self.mi_max_change, 0.0, 1.0)
        if self.later_stages not in ("novel-rules", "all"):
            raise ValueError(f"later_stages must be 'novel-rules' or 'all', got {self.later_stages!r}")
        in_range("mi_novel_excitation", self.mi_novel_excitation, 0.0, 1e12)
        if self.mi_accept not in ("two-fold", "free-run", "always"):
            raise ValueError(f"mi_accept must be 'two-fold', 'free-run' or 'always', got {self.mi_accept!r}")
        in_range("mi_holdout_fraction", self.mi_holdout_fraction, 0.01, 0.9)
        in_range("mi_accept_margin", self.mi_accept_margin, 0.0, 0.99)
        in_range("mi_hold_s", self.mi_hold_s, 0.0, 1e12)
        if self.schedule is not None and not isinstance(self.schedule, Schedule):
            raise TypeError(f"schedule must be a Schedule or None, got {type(self.schedule).__name__}")
        if self.estimator.substeps != 1:
            raise ValueError("OLFES runs the estimator single-rate at the model sample time (mode='single-rate')")
        if self.schedule is not None:
            dt = float(self.estimator.model.sample_time_s)
            for key in ("mi_s", "fe_s"):
                v = getattr(self.schedule, key)
                if v is not None and v < dt:
                    raise ValueError(f"the schedule's {key} ({v:g} s) is shorter than one sample of the model "
                                     f"({dt:g} s): a stage holds whole samples")

    # ------------------------------------------------------------------ state
    def initial_state(self):
        """At the start of monitoring: the first stage (MI, or FE when there is no schedule), nothing
        learned yet, f̂ held at 0."""
        n_in = len(self.estimator.model.input_names)
        return LearningState(model=self.estimator.model, stage="FE" if self.schedule is None else "MI",
                             tail_exog=np.zeros((0, n_in)))

    def _stage_length(self, kind):
        if self.schedule is None:
            return None
        mi, fe = self.schedule.lengths(self.estimator.model.sample_time_s)
        return mi if kind == "MI" else fe

    def rows_to_model_change(self, state):
        """Rows from ``state`` to the end of the next MI stage, after which an update may change the model
        (None: the model never changes any more, no schedule or a once-only schedule past its MI stage)."""
        mi, fe = self._stage_length("MI"), self._stage_length("FE")
        if mi is None or not self.learn:
            return None
        if state.stage == "MI":
            return mi - state.pos
        return None if fe is None else fe - state.pos + mi

    def hold_samples(self):
        """How many of the last f̂ of an FE stage the held value is the median of (at least 1), or 0 when no
        MI stage follows an FE stage (no schedule, or once-only) and nothing needs to be kept."""
        if self.schedule is None or self.schedule.fe_s is None:
            return 0
        return max(int(round(self.mi_hold_s / self.estimator.model.sample_time_s)), 1)

    def settings(self):
        """Plain-data description of the policy (schedule and guards) and the estimator settings."""
        return {"schedule": None if self.schedule is None else self.schedule.to_dict(),
                "learn": self.learn, "mi_covariance": self.mi_covariance,
                "mi_min_excitation": self.mi_min_excitation, "mi_max_change": self.mi_max_change,
                "mi_fault_projection": self.mi_fault_projection,
                "mi_tie_fault_antecedent": self.mi_tie_fault_antecedent, "later_stages": self.later_stages,
                "mi_novel_excitation": self.mi_novel_excitation, "mi_accept": self.mi_accept,
                "mi_holdout_fraction": self.mi_holdout_fraction, "mi_accept_margin": self.mi_accept_margin,
                "mi_hold_s": self.mi_hold_s, "estimator": self.estimator.settings()}

    # ------------------------------------------------------------------ stepping
    def update(self, y, exog, est_state, state, gate=None):
        """Advance the scheme over consecutive samples ``y`` (N,), ``exog`` (N, n_inputs); ``gate`` (N,) of
        bool, optional: where False the estimator holds f̂ (:meth:`SlidingModeFaultEstimator.update`).

        Returns ``(out, est_state, state, updates)``: ``out`` holds per sample ``f_hat`` (held during MI),
        ``stage``, ``e`` (output error), ``y_hat``, ``run_off`` and ``learned`` (the model in use is one an
        accepted MI update learned, not the estimator's own); ``updates`` lists what each MI stage completed here
        did.  Nothing passed in is changed.  Consecutive calls give exactly the numbers of one call over the
        whole record (stages are counted in samples; an MI stage learns when its last sample arrives).
        """
        exog = self.estimator.exog_rows(exog)
        n = len(y)
        if exog.shape[0] != n:
            raise ValueError(f"exog must have one row per value of y ({n}), got {exog.shape[0]}")
        f_hat, e, y_hat = np.empty(n), np.empty(n), np.empty(n)
        run_off = np.zeros(n, dtype=bool)
        learned = np.zeros(n, dtype=bool)  # whether the model in use is a learned one (an MI update accepted)
        stage = np.empty(n, dtype="<U2")
        updates = []
        model = state.model
        est = self.estimator if model is self.estimator.model else self.estimator.with_model(model)
        kind, pos, mi_done, held = state.stage, state.pos, state.mi_done, state.held
        tail_y, tail_exog = state.tail_y, state.tail_exog
        buf_y, buf_exog = state.buf_y, state.buf_exog
        recent, K = state.fe_recent, self.hold_samples()
        L = getattr(model, "max_lag", 0)
        i = 0
        while i < n:
            length = self._stage_length(kind)
            j = n if length is None else min(n, i + length - pos)
            out, est_state = est.update(y[i:j], exog[i:j], est_state, None if gate is None else gate[i:j])
            e[i:j] = out["e"]
            y_hat[i:j] = out["y_hat"]
            run_off[i:j] = out["run_off"]
            learned[i:j] = model_learned(model, self.estimator.model)
            stage[i:j] = kind
            if kind == "FE":
                f_hat[i:j] = out["f_hat"]
                if K:
                    recent = np.concatenate([recent, out["f_hat"][max(0, j - i - K):]])[-K:]
            else:
                f_hat[i:j] = held
                if self.learn:
                    buf_y, buf_exog = buf_y + (y[i:j],), buf_exog + (exog[i:j],)
            pos += j - i
            if L:
                k = max(i, j - L)  # only the piece's last L samples can stay in the tail
                tail_y = np.concatenate([tail_y, y[k:j]])[-L:]
                tail_exog = np.concatenate([tail_exog, exog[k:j]])[-L:]
            i = j
            if length is not None and pos == length:
                if kind == "MI":
                    if self.learn:
                        model, info = self._identify(model, np.concatenate(buf_y), np.concatenate(buf_exog),
                                                     held, first=mi_done == 0,
                                                     start_s=est_state.t_s - length * model.sample_time_s)
                        updates.append(info)
                        if info["accepted"]:
                            est = self.estimator.with_model(model)
                    mi_done += 1
                    kind, buf_y, buf_exog = "FE", (), ()
                else:
                    kind = "MI"
                    if recent.size:  # the stage's last K f̂ (empty only after a restart with no sample since)
                        held = float(np.median(recent))
                    recent = recent[:0]
                    buf_y, buf_exog = ((tail_y,), (tail_exog,)) if self.learn else ((), ())
                pos = 0
        new = LearningState(model, kind, pos, mi_done, held, tail_y, tail_exog, buf_y, buf_exog, recent)
        return ({"f_hat": f_hat, "stage": stage, "e": e, "y_hat": y_hat, "run_off": run_off, "learned": learned},
                est_state, new, updates)

    def run(self, y, exog, fault=None, progress=None, t0_s=0.0, chunk_s=DAY_S):
        """Run over a whole record at the model sample time from the start of monitoring: ``y`` (N,),
        ``exog`` (N, n_inputs) in the model's input order, ``fault`` the truth if known.  It is
        :meth:`update` over the record (in chunks of ``chunk_s`` for ``progress(seconds_done)``, which
        does not change a number).  Returns an :class:`OlfesResult`."""
        est = self.estimator
        model = est.model
        y = finite_array("y", y)
        exog = est.exog_rows(exog)
        if exog.shape[0] != y.shape[0]:
            raise ValueError(f"exog must have one row per value of y ({y.shape[0]}), got {exog.shape[0]}")
        n = y.shape[0]
        f_true = np.full(n, np.nan) if fault is None else finite_array("fault", fault)
        dt = model.sample_time_s
        est_state = est.initial_state(y[0], exog[0], t0_s)
        state = self.initial_state()
        parts, updates = [], []
        step = max(int(round(chunk_s / dt)), 1)
        for a in range(0, n, step):
            b = min(a + step, n)
            out, est_state, state, ups = self.update(y[a:b], exog[a:b], est_state, state)
            parts.append(out)
            updates += ups
            if progress is not None:
                progress((b - a) * dt)
        cat = {k: np.concatenate([p[k] for p in parts]) for k in ("f_hat", "stage", "e", "run_off")}
        return OlfesResult(t0_s + np.arange(n) * dt, f_true, cat["f_hat"], cat["stage"], cat["e"], updates,
                           self.settings(), model=state.model, run_off=cat["run_off"])

    def _identify(self, model, y, exog, held, first, start_s):
        """One MI stage: regularised GRLS on the stage's rows (with their lag prefix) with the fault input
        held at f̂, kept only if it passes the free-run check (guard 7).  Returns the model to use from now
        on (a new one if the update is kept, else ``model`` itself) and what the update did; ``model`` is
        not changed."""
        est = self.estimator
        names = model.input_names
        channel = model.channel_index(est.fault_channel)
        data = {name: exog[:, i].copy() for i, name in enumerate(names)}
        data[model.output] = y
        kind = getattr(est, "fault_kind", "offset")
        change = est.fault_gain * held
        if channel >= 0:  # the input as the plant had it: the fault entered (x + D f, or x (1 + D f))
            data[names[channel]] = enter_fault(data[names[channel]], change, kind)
        else:  # a fault on the output: the output without it, which the model is to predict
            data[model.output] = remove_fault(y, change, kind)
        info = {"start_s": float(start_s), "first": first, "f_hat_held": held}
        if self.mi_accept == "always":
            candidate, learned = self._learn(model, data, channel, first)
            info.update(learned, accepted=True)
            log.info("MI stage at %.0f s: %s", info["start_s"], info)
            return candidate, info
        L = model.max_lag
        n = len(y)
        n_hold = int(round(self.mi_holdout_fraction * (n - L)))
        split = n - n_hold
        learn_part = {k: v[:split] for k, v in data.items()}
        held_out = {k: v[split - L:] for k, v in data.items()}  # its first L rows: measured lag history
        info.update(accept=self.mi_accept, holdout_samples=n_hold)
        try:
            if n_hold < L + 10:
                raise ValueError(f"{n_hold} held-out samples")
            candidate, learned = self._learn(model, learn_part, channel, first)
        except ValueError as err:  # too short to learn from or to check
            info.update(accepted=False, reason=f"stage too short to check ({err})")
            log.warning("MI stage at %.0f s rejected: %s", info["start_s"], info["reason"])
            return model, info
        old = model.score(held_out, "free-run")
        new = candidate.score(held_out, "free-run")
        accepted = bool(new < (1.0 - self.mi_accept_margin) * old)
        info.update(learned, accepted=accepted, free_run_rmse_old=old, free_run_rmse_new=new)
        if not accepted:
            info["reason"] = "the update does not lower the free-run error on the held-out data"
        elif self.mi_accept == "two-fold":  # the mirror image: learned from the last part, judged on the first
            first_part = {k: v[:n_hold + L] for k, v in data.items()}
            try:
                mirror, _ = self._learn(model, {k: v[n_hold:] for k, v in data.items()}, channel, first)
            except ValueError as err:  # nothing to learn from the last part: no evidence for the update
                accepted = False
                info.update(accepted=False, reason=f"the stage's last part cannot be learned from ({err})")
            else:
                old, new = model.score(first_part, "free-run"), mirror.score(first_part, "free-run")
                accepted = bool(new < (1.0 - self.mi_accept_margin) * old)
                info.update(accepted=accepted, free_run_rmse_old_first=old, free_run_rmse_new_first=new)
                if not accepted:
                    info["reason"] = ("the update learned from the stage's last part does not lower the free-run "
                                      "error on its first part")
        if accepted:
            log.info("MI stage at %.0f s kept: %s", info["start_s"], info)
            return candidate, info
        log.info("MI stage at %.0f s rejected (%s; free-run RMSE %.4g -> %.4g): %s", info["start_s"], info["reason"],
                 old, new, info)
        return model, info

    def _learn(self, model, data, channel, first):
        """The guarded GRLS update (guards 1-6) of a copy of ``model`` from ``data``: (new model, info)."""
        names = model.input_names
        model = copy.deepcopy(model)
        before = model.R_.copy()  # the confidences in use (constrained, filled)
        known = model.excitation_.copy()  # accumulated before this stage
        delta_fault = 0.0
        if self.mi_fault_projection and not first:
            kind = getattr(self.estimator, "fault_kind", "offset")
            data, delta_fault = _project_out_fault(model, data, names[channel] if channel >= 0 else None, kind)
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
        return model, {"fault_input_error": delta_fault,
                       "rules_updated": int(np.sum(np.any(delta != 0.0, axis=1))), "largest_change": largest,
                       "scale": scale}


def _project_out_fault(model, data, column, kind="offset", rel_eps=0.01):
    """Remove from the output the part a constant error of the fault would explain (guard 4).  The
    sensitivity to an error of the fault input ``column`` is a central difference over 1 % of its universe
    (an offset) or of its value (a gain, x (1 + d)); to an error of a fault on the output (``column`` None)
    it is 1 (an offset) or the predicted output (a gain)."""
    L = model.max_lag
    y_hat = model.predict(data, "one-step")
    if column is None:
        sens = np.ones_like(y_hat) if kind == "offset" else y_hat.copy()
    else:
        if kind == "offset":
            v = model.variables[column]
            eps = rel_eps * (v.hi - v.lo)
            up = dict(data, **{column: data[column] + eps})
            down = dict(data, **{column: data[column] - eps})
        else:
            eps = rel_eps
            up = dict(data, **{column: data[column] * (1.0 + eps)})
            down = dict(data, **{column: data[column] * (1.0 - eps)})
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


def model_learned(model, fitted):
    """Whether ``model`` is one an MI update learned, not ``fitted`` (by its confidences, not by identity:
    a unit saved and loaded holds an equal copy)."""
    if model is fitted:
        return False
    a, b = getattr(model, "R_", None), getattr(fitted, "R_", None)
    return a is None or b is None or a.shape != b.shape or not np.array_equal(a, b)


def updates_text(updates):
    """What the MI stages of ``updates`` (their info dicts, :meth:`OnlineLearning.update`) did, in words: how
    many updates were kept and rejected, and the free-run errors of a rejected one (the first), or None
    without MI stages.  A stage whose update was rejected learned nothing: the model in use is unchanged."""
    if not updates:
        return None
    kept = [u for u in updates if u.get("accepted", True)]
    rejected = [u for u in updates if not u.get("accepted", True)]
    text = f"{len(updates)} MI stage(s): "
    if not rejected:
        if any("accept" not in u for u in kept):  # mi_accept 'always': kept unchecked
            return text + f"{len(kept)} update(s) kept (unchecked: mi_accept 'always')"
        return text + f"{len(kept)} update(s) kept (each lowered the free-run error on the stage's held-out part)"
    r = rejected[0]
    why = str(r.get("reason") or "rejected")
    part = "_first" if "free_run_rmse_new_first" in r else ""  # the two-fold check's mirror judged it
    if f"free_run_rmse_old{part}" in r and f"free_run_rmse_new{part}" in r:
        why += f": free-run RMSE {r[f'free_run_rmse_old{part}']:.4g} -> {r[f'free_run_rmse_new{part}']:.4g}"
    return (text + f"{len(kept)} update(s) kept, {len(rejected)} rejected, the model left as it was "
            f"({'the first: ' if len(rejected) > 1 else ''}{why})")
