"""Self-tuning of the fault estimator on a surrogate plant: what ``incipient fit --tune`` runs.

The identified model stands in for the plant.  On each held-out (fault-free) record the surrogate output
with a synthetic fault f(t) is

    y_f = y + (ŷ_free(x with the fault) - ŷ_free(x)),

the measured output plus the model's free-run response to the fault, so the surrogate keeps the real
record's model error (its validation residuals) exactly: at f = 0 it *is* the record.  The estimator is run
on three scenarios per record, f = 0 and a ramp to ``+expected_max`` and to ``-expected_max`` that grows
from zero at the record's start and reaches its end value at the record's end (or after
``time_scale_s``, when that is shorter).  When the held-out record is shorter than the fault's time scale
the surrogate fault grows faster than the real one is expected to, which favours quicker filters: a
conservative choice, stated in the report.

Settings searched (each one fixed when the configuration gives it by hand: hand settings win):

- the injection gain G_n, so that f_hat can reach 1.5, 3 or 6 times ``expected_max`` on either side
  (its sign stays the configured one, which the fault-channel check has confirmed; a configured G_n that
  cannot reach 1.5 x ``expected_max`` is not kept); for a gain fault only those that keep the multiplier
  1 + v at 0.1 or more, or the largest that does;
- the FEF time constant (Eq. 15) over 15 min .. 16 h, at most a tenth of the shortest held-out record and
  of ``time_scale_s``, at least five samples;
- the AaF time constant (Eq. 16): 5, 20 or 80 samples;
- the sliding surface's derivative weight c1 of Eq. 29 (c2 = 1): 0, half a sample or two samples;
- the relay's hysteresis (§4.3, on S in output units): the configured width, or the width scaled to
  a quarter or one RMS of the record's one-step residual.

The objective is the RMS of f_hat - f over the three scenarios' valid samples after the slowest candidate
has settled (the same samples for every candidate), divided by ``expected_max``, plus a penalty of 10 per
unit share of those samples over 1 % where f_hat sits at the edge of its reachable range.  The search is
coordinate descent from the configured settings (two sweeps); every candidate and its score are kept in
the :class:`TuneReport`.
"""

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .._validate import positive
from ..blocks.filters import low_pass
from ..units import HOUR_S
from .saturation import at_limit, reachable_range
from .validity import record_validity, settling_times

__all__ = ["TuneSpec", "TuneReport", "tune_estimator", "surrogate_error", "apply_fault", "TUNABLE"]

#: the settings --tune may choose, named as in the configuration ([fault] injection_gain, [estimator] ...)
TUNABLE = ("injection_gain", "fef_tau_s", "aaf_tau_s", "c1", "relay")

_REACH_MULTIPLES = (1.5, 3.0, 6.0)
_FEF_HOURS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
_AAF_SAMPLES = (5.0, 20.0, 80.0)
_C1_SAMPLES = (0.0, 0.5, 2.0)
_RELAY_RMS = (0.25, 1.0)
_SATURATION_PENALTY = 10.0
#: a gain channel's injection keeps 1 + v >= 1 - this (|G_n| x level <= this)
_GAIN_MULTIPLIER_MARGIN = 0.9


@dataclass(frozen=True)
class TuneSpec:
    """What the user expects of the fault (``[fault] expected_max``, ``time_scale_s``) and which settings
    were given by hand (names of :data:`TUNABLE`; those are not searched)."""

    expected_max: float
    time_scale_s: float | None = None
    fixed: frozenset = frozenset()
    sweeps: int = 2

    def __post_init__(self):
        positive("expected_max", self.expected_max)
        if self.time_scale_s is not None:
            positive("time_scale_s", self.time_scale_s)
        unknown = set(self.fixed) - set(TUNABLE)
        if unknown:
            raise ValueError(f"fixed: unknown setting(s) {sorted(unknown)}; tunable are {list(TUNABLE)}")


@dataclass(frozen=True)
class TuneReport:
    """The settings chosen, their score and every candidate tried.

    ``chosen``: {setting: value} in configuration terms, the settings searched (those given by hand are
    not); ``score``: the objective (RMS error of f_hat as a share of expected_max, plus the saturation
    penalty); ``scenario_rmse``: per scenario ('zero', 'up', 'down') the RMS error in fault units, and under
    'error' the RMS error alone as a share of expected_max (:attr:`error`); ``trials``: list of (settings
    dict, score); ``reasons``: one line per setting saying why."""

    chosen: dict
    score: float
    start_score: float
    scenario_rmse: dict
    trials: list = field(repr=False)
    reasons: list
    expected_max: float
    time_scale_s: float | None
    eval_from_s: float

    @property
    def error(self):
        """The chosen settings' RMS error on the surrogate as a share of expected_max (no penalty)."""
        return float(self.scenario_rmse.get("error", self.score))

    def config_tables(self):
        """The chosen settings as the configuration's tables: {'fault': {...}, 'estimator': {...}}."""
        est = {k: v for k, v in self.chosen.items() if k != "injection_gain"}
        if "c1" in est:
            est["c2"] = 1.0
        out = {"estimator": est}
        if "injection_gain" in self.chosen:
            out["fault"] = {"injection_gain": self.chosen["injection_gain"]}
        return out

    def to_dict(self):
        return {"chosen": self.chosen, "score": self.score, "error": self.error, "start_score": self.start_score,
                "scenario_rmse": self.scenario_rmse, "reasons": self.reasons, "expected_max": self.expected_max,
                "time_scale_s": self.time_scale_s, "eval_from_s": self.eval_from_s, "n_trials": len(self.trials)}


def apply_fault(values, fault, gain, kind="offset"):
    """The channel's values with the fault ``fault`` entering as configured: x + D f ('offset') or
    x (1 + D f) ('gain'), D = ``gain`` (Eq. 11)."""
    from ..faults import enter_fault

    return enter_fault(np.asarray(values, dtype=float), gain * np.asarray(fault, dtype=float), kind)


def _surrogate(model, estimator, record, fault):
    """``record`` with its output replaced by the surrogate output under ``fault`` (one value per row)."""
    kind = getattr(estimator, "fault_kind", "offset")
    D = estimator.fault_gain
    y = np.asarray(record[model.output], dtype=float)
    if estimator.fault_channel == "output":
        return {**record, model.output: apply_fault(y, fault, D, kind)}
    faulty = {**record, estimator.fault_channel: apply_fault(record[estimator.fault_channel], fault, D, kind)}
    L = model.max_lag
    y_f = y.copy()
    y_f[L:] += model.predict(faulty, "free-run") - model.predict(record, "free-run")
    return {**record, model.output: y_f}


def _ramp(n, sample_time_s, end_value, time_scale_s):
    t = np.arange(n) * sample_time_s
    span = t[-1] if n > 1 else sample_time_s
    if time_scale_s is not None:
        span = min(span, time_scale_s)
    return end_value * np.clip(t / max(span, sample_time_s), 0.0, 1.0)


@dataclass(frozen=True)
class _Case:
    name: str
    y: np.ndarray
    exog: np.ndarray
    gate: np.ndarray
    truth: np.ndarray
    t: np.ndarray


def _cases(model, estimator, rule, records, spec):
    cases = []
    T = model.sample_time_s
    for rec in records:
        n = len(np.asarray(rec[model.output]))
        t = np.arange(n) * T
        for name, end in (("zero", 0.0), ("up", spec.expected_max), ("down", -spec.expected_max)):
            f = _ramp(n, T, end, spec.time_scale_s)
            r = rec if end == 0.0 else _surrogate(model, estimator, rec, f)
            exog = np.column_stack([np.asarray(r[v], dtype=float) for v in model.input_names])
            gate = record_validity(model, rule, r)["gate"]
            cases.append(_Case(name, np.asarray(r[model.output], dtype=float), exog, gate, f, t))
    return cases


def _one_step_rms(model, records):
    e = np.concatenate([model.predict(r, "one-step") - np.asarray(r[model.output], float)[model.max_lag:]
                        for r in records])
    return float(np.sqrt(np.mean(e * e))) if e.size else 0.0


def _build(base, settings):
    """``base`` with ``settings`` (configuration names) applied."""
    changes = {}
    if "injection_gain" in settings:
        changes["injection_gain"] = float(settings["injection_gain"])
    if "fef_tau_s" in settings:
        changes["fef"] = low_pass(float(settings["fef_tau_s"]), len(base.fef.den) - 1)
    if "aaf_tau_s" in settings:
        changes["aaf"] = low_pass(float(settings["aaf_tau_s"]), len(base.aaf.den) - 1)
    if "c1" in settings:
        changes["c1"], changes["c2"] = float(settings["c1"]), 1.0
    if "relay" in settings and hasattr(base.switching, "high"):
        changes["switching"] = dataclasses.replace(base.switching, switch_on=float(settings["relay"][0]),
                                                   switch_off=float(settings["relay"][1]))
    return dataclasses.replace(base, **changes)


def _tau(tf):
    """tau of a low-pass 1/(tau s + 1)^n (den's s^1 coefficient is n tau)."""
    den = np.asarray(tf.den, dtype=float)
    return float(den[-2] / (den.size - 1))


def _current(estimator):
    """The estimator's settings in configuration terms."""
    out = {"injection_gain": float(estimator.injection_gain), "fef_tau_s": _tau(estimator.fef),
           "aaf_tau_s": _tau(estimator.aaf),
           "c1": float(estimator.c1 / estimator.c2) if estimator.c2 else float(estimator.c1)}
    sw = estimator.switching
    if hasattr(sw, "high"):
        out["relay"] = [float(sw.switch_on), float(sw.switch_off), float(sw.high), float(sw.low)]
    return out


def _score(estimator, rule, cases, expected_max, eval_from_s):
    rng = reachable_range(estimator)
    sq, at_edge, n_all = {}, 0, 0
    for c in cases:
        state = estimator.initial_state(c.y[0], c.exog[0], 0.0)
        out, _ = estimator.update(c.y, c.exog, state, c.gate)
        keep = c.gate & (c.t >= eval_from_s)
        err = out["f_hat"][keep] - c.truth[keep]
        s, n = sq.get(c.name, (0.0, 0))
        sq[c.name] = (s + float(err @ err), n + err.size)
        at_edge += int(at_limit(out["f_hat"][keep], rng).sum())
        n_all += err.size
    if n_all == 0:
        return np.inf, {}
    rmse = {k: float(np.sqrt(s / n)) if n else float("nan") for k, (s, n) in sq.items()}
    error = float(np.sqrt(sum(s for s, _ in sq.values()) / n_all)) / expected_max
    rmse["error"] = error  # the RMS error alone, as a share of expected_max
    return error + _SATURATION_PENALTY * max(0.0, at_edge / n_all - 0.01), rmse


def _candidates(estimator, spec, records, model, residual_rms):
    """{setting: [values]} for the settings not fixed."""
    T = model.sample_time_s
    shortest = min(len(np.asarray(r[model.output])) for r in records) * T
    out = {}
    unit = dataclasses.replace(estimator, injection_gain=float(np.sign(estimator.injection_gain)))
    lo, hi = reachable_range(unit)
    per_unit = min(abs(lo), abs(hi))
    gains = [float(np.sign(estimator.injection_gain) * m * spec.expected_max / per_unit) for m in _REACH_MULTIPLES]
    if getattr(estimator, "fault_kind", "offset") == "gain":
        # the multiplier 1 + v must stay positive: |G_n| times the largest switching level below 1
        sw = estimator.switching
        level = max(abs(sw.low), abs(sw.high)) if hasattr(sw, "high") else abs(sw.gain)
        top = _GAIN_MULTIPLIER_MARGIN / level
        gains = [g for g in gains if abs(g) <= top] or [float(np.sign(estimator.injection_gain) * top)]
    out["injection_gain"] = gains
    cap = shortest / 10.0
    if spec.time_scale_s is not None:
        cap = min(cap, spec.time_scale_s / 10.0)
    fef = [h * HOUR_S for h in _FEF_HOURS if 5 * T <= h * HOUR_S <= cap]
    out["fef_tau_s"] = fef or [max(5 * T, min(_FEF_HOURS) * HOUR_S)]
    out["aaf_tau_s"] = [k * T for k in _AAF_SAMPLES]
    out["c1"] = [k * T for k in _C1_SAMPLES]
    sw = estimator.switching
    if hasattr(sw, "high") and residual_rms > 0:
        relays = [[float(sw.switch_on), float(sw.switch_off)]]
        for k in _RELAY_RMS:
            half = 0.5 * k * residual_rms
            relays.append([half, -half])
        out["relay"] = [r + [float(sw.high), float(sw.low)] for r in relays]
    return {k: v for k, v in out.items() if k not in spec.fixed and v}


def _reasons(chosen, start, candidates, spec, estimator_reach, eval_from_s, shortest_s, error):
    lines = []
    lo, hi = estimator_reach
    if "injection_gain" in candidates:
        lines.append(f"injection_gain {chosen['injection_gain']:.4g}: f_hat can reach [{lo:.4g}, {hi:.4g}], "
                     f"{min(abs(lo), abs(hi)) / spec.expected_max:.1f} x expected_max {spec.expected_max:g}")
    if "fef_tau_s" in candidates:
        vals = candidates["fef_tau_s"]
        lines.append(f"fef_tau_s {chosen['fef_tau_s']:.0f} s ({chosen['fef_tau_s'] / HOUR_S:.2g} h) of "
                     f"{len(vals)} tried up to {max(vals) / HOUR_S:.2g} h (a tenth of the shortest held-out "
                     f"record, {shortest_s / HOUR_S:.1f} h" + (", and of time_scale_s)" if spec.time_scale_s else ")"))
    for key in ("aaf_tau_s", "c1"):
        if key in candidates:
            vals = candidates[key]
            edge = (" (the configured value: none of those tried scored better)" if chosen[key] not in vals else
                    " (the largest tried: a larger one, set by hand in [estimator], may do better)"
                    if chosen[key] == max(vals) and len(vals) > 1 else
                    " (the smallest tried: a smaller one, set by hand in [estimator], may do better)"
                    if chosen[key] == min(vals) and len(vals) > 1 else "")
            lines.append(f"{key} {chosen[key]:.4g} of {[round(v, 4) for v in vals]}{edge}")
    if "relay" in candidates:
        lines.append(f"relay switch on/off {chosen['relay'][0]:.3g}/{chosen['relay'][1]:.3g} (the hysteresis on the "
                     f"sliding surface S, in output units; levels {chosen['relay'][2]:.3g}/{chosen['relay'][3]:.3g} "
                     "kept)")
    for key in TUNABLE:
        if key in spec.fixed:
            lines.append(f"{key} {start.get(key)} given by hand: kept")
    if min(abs(lo), abs(hi)) < spec.expected_max:
        lines.append(f"warning: f_hat cannot reach expected_max {spec.expected_max:g} (its range is [{lo:.4g}, "
                     f"{hi:.4g}]): raise the hand-set injection_gain or the relay levels")
    lines.append(f"the surrogate error is {100 * error:.0f} % of expected_max"
                 + (": faults much smaller than expected_max cannot be sized with this model" if error > 0.5 else ""))
    lines.append(f"scored on the valid samples after {eval_from_s / HOUR_S:.1f} h of each held-out record "
                 "(the slowest candidate's settling)")
    if spec.time_scale_s is None or spec.time_scale_s > shortest_s:
        lines.append("the surrogate fault grows over the held-out record, faster than expected of the real fault "
                     "when that record is shorter than its time scale: the choice leans to quicker filters")
    return lines


def _round(value):
    """A setting to 6 significant digits (what is printed and stored)."""
    if isinstance(value, list):
        return [_round(v) for v in value]
    return float(f"{value:.6g}")


def surrogate_error(estimator, rule, records, spec):
    """The configured settings' score on the surrogate plant, without a search (what plain ``incipient fit``
    reports when ``[fault] expected_max`` is given): {'error': the RMS error of f_hat as a share of
    ``expected_max`` over the three scenarios' valid samples once the estimator has settled, 'score': with
    the saturation penalty, 'expected_max'}; None when the held-out records are too short to settle in."""
    model = estimator.model
    if not records:
        return None
    eval_from_s = settling_times(estimator, rule)[0]
    shortest_s = min(len(np.asarray(r[model.output])) for r in records) * model.sample_time_s
    if eval_from_s >= 0.8 * shortest_s:
        return None
    score, rmse = _score(estimator, rule, _cases(model, estimator, rule, records, spec), spec.expected_max,
                         eval_from_s)
    if not np.isfinite(score):
        return None
    return {"error": float(rmse["error"]), "score": float(score), "expected_max": float(spec.expected_max)}


def tune_estimator(estimator, rule, records, spec, progress=None):
    """(tuned estimator, :class:`TuneReport`): coordinate descent over the settings of ``estimator``
    (single-rate) on surrogate runs over the held-out fault-free ``records`` (see the module docstring).

    ``rule`` is the validity rule the estimate will run under; ``progress(i, n)`` is called after each
    candidate."""
    if estimator.substeps != 1:
        raise ValueError("tuning needs a single-rate estimator")
    if not records:
        raise ValueError("tuning needs held-out fault-free data: give --validate files or a validation fraction > 0")
    model = estimator.model
    cands = _candidates(estimator, spec, records, model, _one_step_rms(model, records))
    start = _current(estimator)
    # the same scoring window for every candidate: after the slowest one has settled
    slowest = _build(estimator, {k: max(v) if k in ("fef_tau_s", "aaf_tau_s") else v[0]
                                 for k, v in cands.items() if k in ("fef_tau_s", "aaf_tau_s")})
    eval_from_s = settling_times(slowest, rule)[0]
    shortest_s = min(len(np.asarray(r[model.output])) for r in records) * model.sample_time_s
    if eval_from_s >= 0.8 * shortest_s:
        raise ValueError(f"the held-out records ({shortest_s / HOUR_S:.1f} h at the shortest) are too short to "
                         f"tune on: the estimator needs {eval_from_s / HOUR_S:.1f} h to settle; hold out more")
    cases = _cases(model, estimator, rule, records, spec)
    trials = []
    cache = {}

    def evaluate(settings):
        key = repr(sorted(settings.items()))
        if key not in cache:
            try:
                candidate = _build(estimator, settings)
            except ValueError:  # settings the estimator refuses (e.g. a configured start) are no candidate
                candidate = None
            score, rmse = (np.inf, {"error": np.inf}) if candidate is None else \
                _score(candidate, rule, cases, spec.expected_max, eval_from_s)
            cache[key] = (score, rmse)
            trials.append((dict(settings), score))
            if progress is not None:
                progress(len(trials), None)
        return cache[key]

    current = {k: start[k] for k in cands}
    # start from the middle of each range where the configured value is not a candidate
    for k, v in cands.items():
        if current[k] not in v:
            current[k] = v[len(v) // 2]
    start_score, _ = evaluate({k: start[k] for k in cands})
    best, _ = evaluate(current)
    # the configured settings stay unless a candidate beats them, but only if they let f_hat reach
    # 1.5 x expected_max: an estimator that cannot reach the fault it is meant to size is not a candidate
    configured = {k: start[k] for k in cands}
    if "injection_gain" in cands and abs(start["injection_gain"]) < abs(min(cands["injection_gain"], key=abs)):
        configured["injection_gain"] = min(cands["injection_gain"], key=abs)
    configured_score, _ = evaluate(configured)
    if configured_score < best:
        current, best = configured, configured_score
    for _ in range(spec.sweeps):
        moved = False
        for k, values in cands.items():
            for v in values:
                trial = {**current, k: v}
                s, _ = evaluate(trial)
                if s < best - 1e-12:
                    best, current, moved = s, trial, True
        if not moved:
            break
    chosen = {k: _round(v) for k, v in current.items()}
    tuned = _build(estimator, chosen)
    best, rmse = evaluate(chosen)
    reasons = _reasons(chosen, start, cands, spec, reachable_range(tuned), eval_from_s, shortest_s, rmse['error'])
    report = TuneReport(chosen=chosen, score=float(best), start_score=float(start_score), scenario_rmse=rmse,
                        trials=trials, reasons=reasons, expected_max=spec.expected_max,
                        time_scale_s=spec.time_scale_s, eval_from_s=float(eval_from_s))
    return tuned, report
