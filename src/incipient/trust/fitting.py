"""A fit for what the observer does, checked on held-out data.

:func:`fit_for_estimation` is what ``incipient fit`` runs:

1. each training segment is split: its last ``validation_fraction`` is held out (or a separate validation
   record is given);
2. batch least squares (Eq. 4) on the training parts (lags never cross a segment's ends);
3. a linear ARX model of the same lags fitted beside it as a yardstick;
4. free-run refinement (:func:`~incipient.models.free_run.refine_free_run`) from the least-squares
   confidences; where neither free-runs better than the yardstick on the held-out data, the ARX model
   written as confidences (an FRM that is the ARX model inside its ranges) is a second start, refined
   too; the candidate with the lowest held-out free-run error is kept, so the model free-runs no worse than
   the yardstick wherever the ARX start is exact;
5. with a fault channel: its sign and size (:func:`~.channel.check_fault_channel`), the validity rule;
   with a :class:`~.tuning.TuneSpec`, the estimator's settings chosen on a surrogate plant
   (:func:`~.tuning.tune_estimator`); the reachable range of f_hat, and the estimator run on the held-out
   (fault-free) data: the band (:func:`~.band.calibrate_band`), the valid-time fraction and the saturation
   report.  The band also pools the earlier blocks of the record, each estimated with a model refitted
   without it (``band_folds``, :mod:`.folds`).
"""

import copy
import warnings
from dataclasses import dataclass, field

import numpy as np

from .._validate import in_range
from ..models.arx import LinearARX
from ..models.free_run import free_run_rmse, refine_free_run
from .band import calibrate_band
from .channel import check_fault_channel
from .folds import _length, _take, fold_runs, refit_like
from .saturation import reachable_range, saturation_report
from .tuning import surrogate_error, tune_estimator
from .bias_map import judge_bias_map
from .validity import (ValidityRule, conditions_hold, record_validity, settled_after_run_off, settling_times,
                       time_constants_s)

__all__ = ["FitOptions", "FitReport", "fit_for_estimation", "split_segments", "run_on_record", "FIT_PHASES",
           "trained_ranges"]


@dataclass(frozen=True)
class FitOptions:
    """Choices of :func:`fit_for_estimation` (defaults stated; ``incipient fit`` exposes them).

    validation_fraction : the last share of each training segment held out (0.25)
    min_validation_rows : segments shorter than this many held-out rows are used whole for training (50)
    refine : free-run refinement of the confidences after least squares (True)
    arx_start : where no least-squares candidate free-runs better than the linear ARX yardstick on the
        held-out data, also start from the yardstick written as confidences
        (:meth:`~incipient.models.arx.LinearARX.frm_confidences`), refined too; the candidate with the
        lowest held-out free-run error is kept (True)
    refine_evaluations : trust-region evaluations of the refinement (20)
    band_level, band_factor : the band's quantile of |f_hat| on fault-free data and its margin (0.95, 1.5)
    band_folds : the band's runs on this many blocks of the training record (of the held-out share each,
        counted back from the end), each estimated with a model fitted without it (:mod:`.folds`); 1 is the
        held-out part alone, and a separate validation record is used alone (4)
    weak_fraction : authority floor as a share of the typical fault-channel gain (0.1)
    integrating : the plant integrates (a tank, a store): where the model does not settle, the fault
        channel's authority is the sign of its one-step effect (False; :func:`~.channel.channel_gain`)
    min_coverage : share of firing on trained rules for a sample to count as covered (0.5)
    settle_start_multiple, settle_restart_multiple : settling, see :class:`~.validity.ValidityRule` (1, 3)
    conditions : gating conditions ('column OP number') for validity (none)
    refit_whole : once the structure, start and settings are chosen and the band calibrated (each on data its
        model did not see), fit the kept model again, the same way, on the whole record, held-out part
        included; the held-out errors and the band then estimate how that model does on data it has not
        seen (as in cross-validation).  Not with a separate validation record (the training record is
        whole already).  A refit whose fault channel is refused keeps the model fitted without the held-out
        part, with a note.  Measured on the validation plants it was no better overall (four rows better, three
        worse, one band's coverage on its twin below 95 %: VALIDATION.md), so it is offered, not the default
        (False)
    tune : a :class:`~.tuning.TuneSpec` to choose the estimator's settings on held-out data (None: as
        configured)
    bias_map : fit a map of the spurious f_hat on the slow operating point to the band's fault-free runs and
        keep it where it lowers the spurious f_hat of parts of the record it was not fitted on
        (:mod:`.bias_map`); the band is then calibrated on the corrected f_hat.  Needs the band's folds
        (``band_folds`` > 1, no separate validation record) (True)
    settings_check : without ``tune``, a :class:`~.tuning.TuneSpec` whose ``expected_max`` the configured
        settings are scored for on the same surrogate plant (:func:`~.tuning.surrogate_error`; the report's
        ``surrogate``) (None: not scored)
    """

    validation_fraction: float = 0.25
    min_validation_rows: int = 50
    refine: bool = True
    arx_start: bool = True
    refine_evaluations: int = 20
    band_level: float = 0.95
    band_factor: float = 1.5
    band_folds: int = 4
    weak_fraction: float = 0.1
    integrating: bool = False
    min_coverage: float = 0.5
    settle_start_multiple: float = 1.0
    settle_restart_multiple: float = 3.0
    conditions: tuple = ()
    refit_whole: bool = False
    tune: object = None
    bias_map: bool = True
    settings_check: object = None

    def __post_init__(self):
        in_range("validation_fraction", self.validation_fraction, 0.0, 0.9)
        if not isinstance(self.band_folds, (int, np.integer)) or isinstance(self.band_folds, bool) \
                or self.band_folds < 1:
            raise ValueError(f"band_folds must be a whole number >= 1, got {self.band_folds!r}")


@dataclass(frozen=True, eq=False)
class FitReport:
    """What the fit did and measured; :meth:`trust_dict` is what the model file keeps."""

    model: object
    errors: dict
    refinement: object = None
    refined_kept: bool = False
    start: str = "least squares"
    channel: object = None
    rule: object = None
    band: object = None
    reachable: tuple | None = None
    valid_fraction: float | None = None
    saturation: object = None
    tuning: object = None
    estimator: object = None
    n_train_rows: int = 0
    n_validation_rows: int = 0
    n_segments: int = 0
    fold_free_run: list = field(default_factory=list)
    refit_whole: bool = False
    notes: list = field(default_factory=list)
    trained_ranges: dict = field(default_factory=dict)
    bias_map: object = None
    band_without_map: object = None
    held_out_hours: list = field(default_factory=list)  # each segment's held-out last part, h (none: --validate)
    surrogate: dict | None = None

    def trust_dict(self):
        return {
            "errors": self.errors,
            "refinement": None if self.refinement is None else {**self.refinement.to_dict(),
                                                                 "kept": self.refined_kept},
            "start": self.start,
            "channel": None if self.channel is None else self.channel.to_dict(),
            "rule": None if self.rule is None else self.rule.to_dict(),
            "band": None if self.band is None else self.band.to_dict(),
            "reachable": None if self.reachable is None else list(self.reachable),
            "valid_fraction": self.valid_fraction,
            "saturation": None if self.saturation is None else self.saturation.to_dict(),
            "tuning": None if self.tuning is None else self.tuning.to_dict(),
            "rows": {"train": self.n_train_rows, "validation": self.n_validation_rows, "segments": self.n_segments},
            "fold_free_run": list(self.fold_free_run),
            "refit_whole": self.refit_whole,
            "trained_ranges": {k: list(v) for k, v in self.trained_ranges.items()},
            "bias_map": None if self.bias_map is None else self.bias_map.to_dict(),
            "band_without_map": None if self.band_without_map is None else self.band_without_map.to_dict(),
            "surrogate": self.surrogate,
        }


def trained_ranges(model, segments, conditions=()):
    """{column: (min, max)} of the model's output and inputs over the fault-free record ``segments`` (the
    training and held-out rows), on the rows where every validity condition holds (a fan's speed while it
    runs, not the zeros while it is off): the operating range the data showed the model where it
    estimates, which the monitor compares its valid samples with (values beyond it are said, not refused)."""
    keep = [conditions_hold(conditions, s, _length(s)) for s in segments]
    out = {}
    for c in (model.output, *model.input_names):
        v = np.concatenate([np.asarray(s[c], dtype=float)[k] for s, k in zip(segments, keep)])
        v = v[np.isfinite(v)]
        if v.size:
            out[c] = (float(v.min()), float(v.max()))
    return out


def split_segments(segments, fraction, min_rows):
    """(training parts, held-out parts): the last ``fraction`` of each segment is held out when that is at
    least ``min_rows`` rows; shorter segments go whole to training."""
    train, held = [], []
    for seg in segments:
        n = _length(seg)
        k = int(round(n * fraction))
        if fraction > 0 and k >= min_rows and n - k >= min_rows:
            train.append(_take(seg, 0, n - k))
            held.append(_take(seg, n - k, n))
        else:
            train.append(seg)
    return train, held


def _errors(model, data, masks):
    return {"one_step": free_run_rmse(model, data, masks, "one-step"), "free_run": free_run_rmse(model, data, masks)}


def _arx_errors(arx, data, output, masks):
    out = {}
    for mode, key in (("one-step", "one_step"), ("free-run", "free_run")):
        e = np.concatenate([(arx.predict(s, mode) - np.asarray(s[output], float)[arx.max_lag:])[m]
                            for s, m in zip(data, masks)])
        out[key] = float(np.sqrt(np.mean(e * e))) if e.size else float("nan")
    return out


def condition_masks(segments, conditions, max_lag):
    """Per segment (rows max_lag..), where every condition holds (all True without conditions)."""
    return [conditions_hold(conditions, s, _length(s), max_lag) for s in segments]


def run_on_record(estimator, rule, record, t0_s=0.0):
    """Fault estimation alone over one record from rest, held where not valid (single-rate estimator).
    Returns (t_s, f_hat, valid, gate)."""
    model = estimator.model
    y = np.asarray(record[model.output], dtype=float)
    exog = np.column_stack([np.asarray(record[v], dtype=float) for v in model.input_names])
    parts = record_validity(model, rule, record)
    state = estimator.initial_state(y[0], exog[0], t0_s)
    out, _ = estimator.update(y, exog, state, parts["gate"])
    t = t0_s + np.arange(y.size) * model.sample_time_s
    settle, restart = settling_times(estimator, rule)
    off = out["run_off"]  # the monitor's rule: where the model ran off, held, then settling as after a restart
    valid = parts["gate"] & (t >= t0_s + settle) & ~off
    if off.any():
        valid &= t >= settled_after_run_off(t, off, restart)
    return t, out["f_hat"], valid, parts["gate"]


#: the phases of :func:`fit_for_estimation`, in order (for a progress bar)
FIT_PHASES = ("least squares", "ARX yardstick", "free-run refinement", "fault channel", "tuning", "band")


def fit_for_estimation(model, segments, estimator_for=None, validation=None, options=None, progress=None):
    """Fit ``model`` (an unfitted FuzzyRelationalModel) on ``segments`` and check it; returns a
    :class:`FitReport`.  ``estimator_for(model)`` builds the estimator (None: no fault channel yet, so no
    channel check or band); ``validation``: held-out records instead of the segments' last parts;
    ``progress(phase)`` is called as each of :data:`FIT_PHASES` starts."""
    opt = options or FitOptions()
    step = progress or (lambda phase: None)
    segments = list(segments) if isinstance(segments, (list, tuple)) else [segments]
    if validation is None:
        train, held = split_segments(segments, opt.validation_fraction, opt.min_validation_rows)
    else:
        train, held = segments, list(validation) if isinstance(validation, (list, tuple)) else [validation]
    notes = []
    if not held:
        notes.append("no held-out data (segments too short): errors are on the training data, no band")
    step(FIT_PHASES[0])
    template = copy.deepcopy(model)  # unfitted: the band's folds refit it
    model.fit(train)
    L = model.max_lag
    check_on = held or train
    check_masks = condition_masks(check_on, opt.conditions, L)
    train_masks = condition_masks(train, opt.conditions, L)
    errors = {"least_squares": _errors(model, check_on, check_masks)}
    step(FIT_PHASES[1])
    arx = LinearARX(model.output, model.antecedents).fit(train)
    errors["arx"] = _arx_errors(arx, check_on, model.output, check_masks)
    step(FIT_PHASES[2])
    # candidates: (name, model, refinement report, error key); the lowest held-out free-run error wins
    candidates = [("least squares", model, None, "least_squares")]
    reducible = model.composition == "sum-product" and model.defuzzification == "height"

    def refine(name, start_model, key, fill):
        refined = copy.deepcopy(start_model)
        rep = refine_free_run(refined, train, max_evaluations=opt.refine_evaluations,
                              masks=train_masks if opt.conditions else None, fill_unvisited=fill)
        if rep.n_evaluations == 0 and rep.rmse_after == rep.rmse_before:  # the refinement stopped at once:
            notes.append(f"the {name} start: {rep.message}")  # no refined candidate (it would tie its start)
            return
        rkey = "refined" if key == "least_squares" else f"{key}_refined"
        errors[rkey] = _errors(refined, check_on, check_masks)
        candidates.append((name, refined, rep, rkey))

    if opt.refine and reducible:
        refine("least squares", model, "least_squares", True)
    elif opt.refine:
        notes.append("free-run refinement and the ARX start skipped: they need sum-product composition and height "
                     "defuzzification")
    # the paper's least-squares FRM first; the ARX start only where no least-squares candidate free-runs
    # better than the linear yardstick (a lower free-run error alone does not make a better fault estimator:
    # the fault channel's local gains matter too, and the nonlinear fit keeps them where it is good)
    best_ls = min(errors[c[3]]["free_run"] for c in candidates)
    if reducible and opt.arx_start and not best_ls < errors["arx"]["free_run"]:
        from_arx = copy.deepcopy(model).set_confidences(arx.frm_confidences(model), fill_unvisited=False)
        errors["arx_start"] = _errors(from_arx, check_on, check_masks)
        candidates.append(("ARX", from_arx, None, "arx_start"))
        if opt.refine:
            refine("ARX", from_arx, "arx_start", False)
    start_name, model, refinement, key = min(candidates, key=lambda c: (errors[c[3]]["free_run"], len(c[3])))
    kept = refinement is not None
    if refinement is None:  # the least-squares refinement's report, for the record, when it was not kept
        refinement = next((c[2] for c in candidates if c[3] == "refined"), None)
    errors["model"] = errors[key]
    report = dict(model=model, errors=errors, refinement=refinement, refined_kept=kept, start=start_name,
                  n_train_rows=sum(_length(s) for s in train), n_validation_rows=sum(_length(s) for s in held),
                  n_segments=len(segments), notes=notes,
                  held_out_hours=([] if validation is not None else
                                  [_length(s) * model.sample_time_s / 3600.0 for s in held]),
                  trained_ranges=trained_ranges(model, [*segments, *(validation or [])], opt.conditions))
    refit = opt.refit_whole and validation is None and bool(held)
    all_masks = (lambda: condition_masks(segments, opt.conditions, L)) if opt.conditions else (lambda: None)

    def whole():  # the kept model fitted again the same way on the whole record (refit_whole)
        return refit_like(template, segments, start_name, kept, opt.refine_evaluations, all_masks())

    if estimator_for is None:
        if refit:
            report.update(model=whole(), refit_whole=True, n_train_rows=sum(_length(s) for s in segments))
        return FitReport(**report)
    step(FIT_PHASES[3])
    estimator = estimator_for(model)

    def channel_of(m, data, masks):
        return check_fault_channel(m, data, estimator.fault_channel, estimator.injection_gain,
                                   weak_fraction=opt.weak_fraction, masks=masks, kind=estimator.fault_kind,
                                   integrating=opt.integrating)

    def rule_of(channel):
        return ValidityRule(estimator.fault_channel, float(np.sign(estimator.injection_gain)),
                            channel.authority_floor if estimator.fault_channel != "output" else None,
                            opt.min_coverage, opt.settle_start_multiple, opt.settle_restart_multiple, opt.conditions,
                            estimator.fault_kind, integrating=opt.integrating)

    with warnings.catch_warnings(record=True) as train_warnings:  # said of the model kept, below
        warnings.simplefilter("always")
        channel = channel_of(model, train, train_masks)
    if not refit:
        _reissue(train_warnings)
    rule = rule_of(channel)
    try:
        step(FIT_PHASES[4])
        if opt.tune is not None:
            if estimator.substeps != 1:
                raise ValueError("--tune needs a single-rate estimator")
            estimator, tuning = tune_estimator(estimator, rule, held, opt.tune)
            report["tuning"] = tuning
        elif opt.settings_check is not None and held and estimator.substeps == 1:
            report["surrogate"] = surrogate_error(estimator, rule, held, opt.settings_check)
        rng = reachable_range(estimator)
        report.update(channel=channel, rule=rule, reachable=rng, estimator=estimator)
        step(FIT_PHASES[5])
        if held and estimator.substeps == 1:
            runs = [run_on_record(estimator, rule, h)[:3] for h in held]
            f = np.concatenate([r[1] for r in runs])
            valid = np.concatenate([r[2] for r in runs])
            report["valid_fraction"] = float(valid.mean())
            band_runs = [r[:3] for r in runs]
            band_records = list(held)
            band_parts = [0] * len(band_runs)  # the held-out part (its segments' blocks) is part 0
            if opt.band_folds > 1 and validation is None:
                def check(m, tr):  # a fold's model with the channel reversed is another estimator: left out
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")  # the kept model's check has warned already
                        channel_of(m, tr, condition_masks(tr, opt.conditions, L))

                more, folds, scores, fold_notes = fold_runs(
                    template, segments, estimator, rule, opt, start_name, kept, run_on_record,
                    (lambda tr: condition_masks(tr, opt.conditions, L)) if opt.conditions else None,
                    lambda m, h: free_run_rmse(m, h, condition_masks(h, opt.conditions, L)), check)
                band_runs += [r[:3] for r in more]
                band_records += [r[3] for r in more]
                band_parts += folds
                notes += fold_notes
                report["fold_free_run"] = scores
                if opt.bias_map:  # its features are the inputs only, so a fault on the output is not one
                    plain_runs = band_runs
                    bmap, band_runs, said = judge_bias_map(model, time_constants_s(estimator.fef), band_runs,
                                                           band_records, band_parts, opt.band_level)
                    report["bias_map"] = bmap
                    notes.append(said)
                    if bmap is not None:  # the band an estimate carries once a learned model is in use
                        try:
                            report["band_without_map"] = calibrate_band(plain_runs, opt.band_level,
                                                                        opt.band_factor, band_parts)
                        except ValueError as err:
                            report["bias_map"], band_runs = None, plain_runs
                            notes.append(f"bias map: dropped, no band without it to fall back on ({err})")
            elif opt.bias_map:
                notes.append("bias map: not tried (it is judged on the band's folds: --band-folds > 1 and no "
                             "--validate files)")
            try:
                report["band"] = calibrate_band(band_runs, opt.band_level, opt.band_factor, band_parts)
            except ValueError as err:
                notes.append(f"no band: {err}")
                if report.get("bias_map") is not None:
                    report["bias_map"] = report["band_without_map"] = None
                    notes.append("bias map: dropped with the band (it was fitted with it)")
            report["saturation"] = saturation_report(f, valid, rng)
    except BaseException:  # the fit fails: the kept model's check said what it found
        if refit:
            _reissue(train_warnings)
        raise
    if refit:
        try:
            full = whole()
            full_channel = channel_of(full, segments, all_masks())
        except ValueError as err:  # the refit failed, or its channel was refused: the model before it is kept
            _reissue(train_warnings)
            notes.append("the refit on the whole record failed or its model was refused "
                         f"({' '.join(str(err).split())}): the model fitted without the held-out part is kept")
        else:
            report.update(model=full, channel=full_channel, rule=rule_of(full_channel),
                          estimator=report["estimator"].with_model(full), refit_whole=True,
                          n_train_rows=sum(_length(s) for s in segments))
    return FitReport(**report)


def _reissue(caught):
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
