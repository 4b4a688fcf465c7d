"""Fitting a model from data files and a configuration: what ``incipient fit`` runs.

Each data file gives one or more training segments (split where its ``t_s`` column jumps by more than a
sample), checked for sanity (:func:`~.config.check_training_data`), then
:func:`incipient.trust.fitting.fit_for_estimation` holds out the last part of each segment (or uses the
``validate`` files), fits, refines for free run, fits the ARX yardstick and, when the configuration has a
[fault] table, checks the fault channel and calibrates the band on the held-out fault-free data.
"""

import numpy as np

from .config import check_training_data, load_config
from .tables import read_table

__all__ = ["fit_files", "fit_warnings", "save_fit", "tuned_config", "report_lines"]


def _segments(cfg, model, paths, extra, spans=None):
    """Training segments of the data files: a trend log's stretches between long gaps (its reader names
    the file), or a plain table split where its ``t_s`` jumps.  ``spans`` (a list) gets (path, times in s,
    the model's columns as rows x columns) of each file whose rows carry clock times (a trend log's; a plain
    table's from :data:`ABSOLUTE_FROM_S` on)."""
    names = (model.output, *model.input_names)
    segs = []
    for path in paths:
        if cfg.reads_trend_log:
            log = cfg.trend_log(path, model, extra, fitting=True)
            segs += log.segments()
            t = log.t_s[log.complete]
            y = np.column_stack([np.asarray(log.values[c])[log.complete] for c in names])
        else:
            df = cfg.without_missing_values(read_table(path))
            try:
                segs += cfg.segments(df, model, extra)
            except ValueError as err:
                raise ValueError(f"{path}: {err}") from None
            t = np.asarray(df["t_s"], dtype=float) if "t_s" in df.columns and len(df) else np.empty(0)
            if t.size and not np.nanmin(t) >= ABSOLUTE_FROM_S:  # times from a record's start (a simulation's)
                t = np.empty(0)
            y = (np.column_stack([np.asarray(df[c], dtype=float) for c in names])
                 if t.size and all(c in df.columns for c in names) else np.empty((0, len(names))))
        if spans is not None and t.size and y.shape[0] == t.size:
            spans.append((path, t, y))
    if not segs:
        raise ValueError(f"no complete samples to train on in {', '.join(str(p) for p in paths)}")
    return segs


#: a plain table's ``t_s`` from this on (1973) is read as a clock (seconds since 1970), smaller ones as
#: seconds from a record's start, which two records may share without overlapping
ABSOLUTE_FROM_S = 1e8


#: two files whose common sample times carry the same values of every model column on more than this share
#: of them (and on more than one sample) hold the same readings twice
SAME_ROWS_FRACTION = 0.5


def _check_overlaps(spans, trend_log, time_zone=None):
    """An error when two data files (training or held-out) hold the same readings: at the sample times they
    share, the same values of every model column (output and inputs) on most of them (the same export given
    twice, or two exports that overlap; two units held at one set point may share the output, not all).  Their
    rows would be trained on twice, or held out in one file and trained on in the other.  Files of two units,
    or two simulations, over the same hours hold other readings and pass; so do files that share only their
    boundary sample (daily exports with both midnights); times in ``time_zone`` (a trend log's) and UTC."""
    from ..units import time_text

    for i, (pa, ta, ya) in enumerate(spans):
        for pb, tb, yb in spans[i + 1:]:
            common, ia, ib = np.intersect1d(ta, tb, assume_unique=False, return_indices=True)
            if common.size < 2:
                continue
            same = np.all(ya[ia] == yb[ib], axis=1)
            if np.count_nonzero(same) > 1 and same.mean() > SAME_ROWS_FRACTION:
                t0, t1 = float(common[same][0]), float(common[same][-1])
                when = (f"{time_text(t0, time_zone)} to {time_text(t1, time_zone)}" if trend_log else
                        f"t_s = {t0:g} to {t1:g} s")
                raise ValueError(f"the data files {str(pa)!r} and {str(pb)!r} hold the same readings at "
                                 f"{int(same.sum()):,} sample times ({when}): those rows would be used twice (or held "
                                 "out in one file and trained on in the other); give each period once")


def _tune_spec(cfg):
    """The :class:`~incipient.trust.tuning.TuneSpec` of ``cfg``'s [fault] table; settings present in the
    configuration are fixed (hand settings win)."""
    from ..trust.tuning import TuneSpec

    if not cfg.has_fault:
        raise ValueError("--tune needs a [fault] table: the fault channel whose estimator is to be tuned")
    fault = cfg.raw["fault"]
    if fault.get("expected_max") is None:
        raise ValueError("--tune needs [fault] expected_max: the largest fault you expect, in the fault's units "
                         "(the injection gain is sized so that f_hat can reach it)")
    est = cfg.raw.get("estimator", {})
    given = {"injection_gain": "injection_gain" in fault, "fef_tau_s": "fef_tau_s" in est,
             "aaf_tau_s": "aaf_tau_s" in est, "c1": "c1" in est or "c2" in est,
             "relay": "relay" in est or est.get("switching", "relay") != "relay"}
    return TuneSpec(float(fault["expected_max"]), fault.get("time_scale_s"),
                    frozenset(k for k, v in given.items() if v))


def tuned_config(cfg, tuning):
    """A copy of ``cfg`` with the settings ``tuning`` chose written into its [fault] and [estimator]
    tables (what the model file keeps, so every later estimate runs with them)."""
    import copy

    from .config import ModelConfig

    raw = copy.deepcopy(cfg.raw)
    for table, values in tuning.config_tables().items():
        raw.setdefault(table, {}).update(values)
    return ModelConfig.from_dict(raw, "the tuned configuration")


def fit_files(config_path, data_paths, validate_paths=(), options=None, progress=None, points=None):
    """(ModelConfig, FitReport) for the data files ``data_paths`` (and held-out ``validate_paths``).

    ``options``: keyword arguments of :class:`~incipient.trust.fitting.FitOptions`, and ``tune=True`` to
    choose the estimator's settings (:mod:`incipient.trust.tuning`); the returned configuration then holds
    the chosen settings."""
    from ..trust.fitting import FitOptions, fit_for_estimation

    cfg = load_config(config_path, points)  # points: a unit's mapping file for trend logs
    model = cfg.model()
    v = cfg.validity
    conditions = cfg.validity_conditions()
    extra = tuple(dict.fromkeys(c.column for c in conditions))
    opts = dict(options or {})
    tune = _tune_spec(cfg) if opts.pop("tune", False) else None
    if tune is None and "settings_check" not in opts and cfg.has_fault and \
            cfg.raw["fault"].get("expected_max") is not None:  # score the configured settings for it
        opts["settings_check"] = _tune_spec(cfg)
    from dataclasses import fields

    unknown = sorted(set(opts) - {f.name for f in fields(FitOptions)})
    if unknown:
        raise ValueError(f"fit options: unknown {unknown}; known are tune and "
                         f"{sorted(f.name for f in fields(FitOptions) if f.name != 'tune')}")
    opt = FitOptions(min_coverage=v["min_coverage"], weak_fraction=v["weak_fraction"], integrating=v["integrating"],
                     settle_start_multiple=v["settle_start_multiple"],
                     settle_restart_multiple=v["settle_restart_multiple"], conditions=conditions, tune=tune, **opts)
    spans = []
    segs = _segments(cfg, model, data_paths, extra, spans)
    whole = {c: np.concatenate([s[c] for s in segs]) for c in segs[0]}
    check_training_data(cfg, model, whole)
    validation = _segments(cfg, model, validate_paths, extra, spans) if validate_paths else None
    from .trendlog import reading_settings

    _check_overlaps(spans, cfg.reads_trend_log,
                    str(reading_settings(cfg.raw)["time_zone"]) if cfg.reads_trend_log else None)
    estimator_for = cfg.estimator if cfg.has_fault else None
    report = fit_for_estimation(model, segs, estimator_for, validation, opt, progress)
    if report.tuning is not None:
        cfg = tuned_config(cfg, report.tuning)
    import warnings

    from ..trust import TrustWarning

    for message in fit_warnings(report):
        warnings.warn(message, TrustWarning, stacklevel=2)
    return cfg, report


def save_fit(path, cfg, report):
    """Write the fitted model of ``report`` with its configuration ``cfg`` and trust record (the channel
    check, the validity rule's floor, the band) to ``path`` (.npz), as ``incipient fit --out`` does: the
    file ``spec_from_model_file``, ``incipient estimate`` and ``incipient monitor start`` read.  Returns the
    path."""
    trust = {**report.trust_dict(), "warnings": fit_warnings(report)}  # the report shows what the fit warned of
    return report.model.save(path, extra={"config": cfg.raw, "trust": trust})


#: the fit warns when the band was calibrated on fewer days of valid estimates (a week of operation)
MIN_BAND_DAYS = 7.0
#: ... when the held-out free-run errors of the band's folds differ by more than this factor
FOLD_SPREAD = 5.0
#: ... and when one part's own quantile of fault-free |f_hat| exceeds the band's half-width this many times
LOUD_PART = 2.0
#: ... when, without --tune, the configured settings' surrogate error exceeds this share of expected_max
SURROGATE_ERROR = 0.15
#: a held-out part shorter than this (median over three or more segments) is one time of day only, h
HELD_OUT_MIN_H = 12.0


def fit_warnings(report):
    """What in a :class:`~incipient.trust.fitting.FitReport` makes its model or band fragile, one sentence
    each (``fit_files`` issues them as :class:`~incipient.trust.TrustWarning`): a fuzzy model no better than
    the ARX yardstick in free run; a band at least half of the range f̂ can reach; configured (untuned)
    settings that err by more than :data:`SURROGATE_ERROR` of ``expected_max`` on the surrogate, or tuned ones by
    more than half of it; a band from less than :data:`MIN_BAND_DAYS` of
    valid estimates; folds whose free-run errors differ more than :data:`FOLD_SPREAD`-fold; a part of the
    record whose own fault-free f̂ is :data:`LOUD_PART` times the band or more (the pooled band hides it);
    held-out parts of three or more segments shorter than :data:`HELD_OUT_MIN_H` (median: one time of day);
    f̂ at its limit on the held-out data."""
    from ..units import DAY_S

    out = []
    e = report.errors
    if e["model"]["free_run"] >= e["arx"]["free_run"]:
        out.append(f"the fuzzy model free-runs no better than a linear ARX model of the same lags on the held-out "
                   f"data ({e['model']['free_run']:.4g} against {e['arx']['free_run']:.4g}): its partitions buy "
                   "nothing here; consider fewer sets, other lags or more output sets")
    band = report.band
    if band is not None and report.reachable is not None and \
            band.half_width >= 0.5 * (report.reachable[1] - report.reachable[0]) / 2:
        out.append(f"the band (+-{band.half_width:.4g}) is at least half of the range f_hat can reach "
                   f"{report.reachable}: few faults can leave it; raise injection_gain or improve the model")
    sur = report.surrogate
    if sur is not None and sur["error"] > SURROGATE_ERROR:
        out.append(f"with the configured estimator settings, f_hat sizes fault ramps to expected_max "
                   f"({sur['expected_max']:g}) on a surrogate plant (the model with synthetic faults) with an RMS "
                   f"error of {100 * sur['error']:.0f} % of it; on real data the error is larger (the surrogate "
                   "shares the model's response to the fault): fit --tune chooses the injection gain, filters and "
                   "surface for expected_max (settings you give are kept)")
    if report.tuning is not None and report.tuning.error > 0.5:
        out.append(f"even the tuned estimator errs by {100 * report.tuning.error:.0f} % of expected_max "
                   f"({report.tuning.expected_max:g}) on the surrogate plant: this model cannot size faults of that "
                   "size; improve the model (partitions, lags, data) before trusting its estimates")
    # the days' worth of valid estimates (a record valid a third of the time gives a third of its days)
    band_days = 0.0 if band is None else band.n_samples * report.model.sample_time_s / DAY_S
    if band is not None and band_days < MIN_BAND_DAYS:
        out.append(f"the band was calibrated on only {band_days:.3g} day(s)' worth of valid fault-free estimates, "
                   "less than a week of operation (weekdays and a weekend): it is fragile, and on days unlike those "
                   "(weather, loads, schedules) fault-free estimates can leave it, i.e. false alarms; give a longer "
                   "record (or --validate FILE with a week or more)")
    runs = [e["model"]["free_run"], *report.fold_free_run]
    if len(runs) > 1 and min(runs) > 0 and max(runs) > FOLD_SPREAD * min(runs):
        out.append(f"the held-out free-run error differs {max(runs) / min(runs):.1f}-fold between the parts of the "
                   f"record, each predicted by a model fitted without it ({', '.join(f'{r:.3g}' for r in runs)}; the "
                   "first is the model kept): the model depends on which weeks it was fitted on or tested on; the "
                   f"band pools them all, but a longer record or {_simpler(report.model)} would make it steadier")
    if band is not None and band.half_width > 0 and len(band.part_quantiles) > 1:
        loud = [k for k, q in enumerate(band.part_quantiles) if q >= LOUD_PART * band.half_width]
        if loud:
            qs = ", ".join(f"{q:.3g}" for q in band.part_quantiles)
            out.append(f"on {len(loud)} of the {len(band.part_quantiles)} parts of the record the fault-free f_hat "
                       f"alone reached {max(band.part_quantiles[k] for k in loud) / band.half_width:.1f} times the "
                       f"band (+-{band.half_width:.4g}; {100 * band.level:.0f} % quantiles of |f_hat| per part: {qs}, "
                       "the held-out part of the model kept first): the pooled band hides a stretch where the model "
                       "goes far wrong, and estimates in such a stretch will leave the band with no fault (look at "
                       f"that part's data; {_simpler(report.model)}, or a longer record)")
    hours = list(getattr(report, "held_out_hours", None) or [])
    if len(hours) >= 3 and float(np.median(hours)) < HELD_OUT_MIN_H:
        out.append(f"the held-out data are the last {len(hours)} parts of as many segments, {np.median(hours):.3g} h "
                   "each (median): the end of each stretch between gaps only (the evenings of a unit that runs by "
                   "day), so the band, the held-out errors and --tune see only that time of day; give --validate "
                   "FILE with whole days of fault-free data")
    if report.saturation is not None and report.saturation.saturated:
        out.append(f"on the held-out fault-free data f_hat sat at the edge of its reachable range {report.reachable} "
                   f"for {100 * report.saturation.fraction_at_limit:.1f} % of the valid time: raise injection_gain or "
                   "the relay levels")
    return out


def _diverged(rmse, output_span):
    """A note for a free-run error larger than the output's whole range: the model's simulation ran away."""
    if output_span > 0 and not rmse <= output_span:
        return " (diverged: its free run leaves the output's range; a one-step error says little of it)"
    return ""


def _gain_meaning(output, check, kind):
    """What the fault channel's median gain of :class:`~incipient.trust.channel.ChannelCheck` ``check`` is,
    in words, in the output's and the channel's own units (:func:`~incipient.trust.channel.channel_sensitivity`)."""
    g = abs(check.median_gain)
    if check.channel == "output":
        return (f"the median of {output!r} itself: a 1 % share lost moves it by {0.01 * g:.3g}" if kind == "gain"
                else "an offset on the output moves it one for one")
    if kind == "gain":
        return (f"the median steady-state d {output}/d {check.channel} x {check.channel}: a 1 % share of "
                f"{check.channel!r} lost moves {output!r} by {0.01 * g:.3g}")
    return f"the median steady-state change of {output!r} per unit of {check.channel!r}"


def _simpler(model):
    """A simpler structure to try, in words, for ``model``: fewer output lags where it has more than one,
    else fewer sets or input lags."""
    output = getattr(model, "output", None)
    lags = sum(1 for v, _ in getattr(model, "antecedents", ()) if v == output)
    if lags > 1:
        return f"a simpler structure (fewer output lags than its {lags}, or fewer sets)"
    return "a simpler structure (fewer sets or input lags)"


def report_lines(report, output_span, terms=None):
    """The fit's headline, line by line, for a terminal; ``terms`` (:class:`~incipient.faults.FaultTerms`)
    adds the reachable range and the band in the user's terms (a gain fault in percent)."""
    def user(value):
        return f" ({terms.format(value)})" if terms is not None and terms.named else ""

    e = report.errors
    pct = (lambda x: f" ({100 * x / output_span:.2f} % of the output's range)") if output_span > 0 else (lambda x: "")
    where = "held-out data" if report.n_validation_rows else "the training data (nothing held out)"
    lines = [f"  on {where} ({report.n_validation_rows:,} rows): free-run RMSE {e['model']['free_run']:.4g}"
             f"{pct(e['model']['free_run'])}, one-step {e['model']['one_step']:.4g}",
             f"    least squares alone: free-run {e['least_squares']['free_run']:.4g}; linear ARX of the same lags: "
             f"free-run {e['arx']['free_run']:.4g}{_diverged(e['arx']['free_run'], output_span)}"]
    tried = [(k, label) for k, label in (("refined", "least squares refined"), ("arx_start", "ARX start"),
                                         ("arx_start_refined", "ARX start refined")) if k in e]
    if tried:
        lines.append("    other starts: " + "; ".join(f"{label} {e[k]['free_run']:.4g}" for k, label in tried))
    kept = f"{report.start} start" + (", refined for free run" if report.refined_kept else "")
    n = f" ({report.refinement.n_parameters} confidences refined)" if report.refined_kept else ""
    lines.append(f"    kept: the {kept}{n}, the lowest held-out free-run error"
                 + ("; then refitted the same way on the whole record (the errors above and the band are of "
                    "models that did not see their data)" if report.refit_whole else ""))
    if report.channel is not None:
        c = report.channel
        lines.append(f"  fault channel {c.channel!r}: gain {c.median_gain:.3g} "
                     f"({_gain_meaning(report.model.output, c, 'offset' if terms is None else terms.kind)}), right "
                     f"sign on {100 * c.fraction_agree:.0f} % of the training samples, weak on "
                     f"{100 * c.fraction_weak:.0f} %")
    if report.tuning is not None:
        t = report.tuning
        lines.append(f"  tuned on a surrogate plant (ramps to +-{t.expected_max:g} on the held-out records): error "
                     f"{100 * t.error:.1f} % of expected_max (score with the saturation penalty {100 * t.score:.1f} %; "
                     f"configured settings {100 * t.start_score:.1f} %)")
        lines += [f"    {r}" for r in t.reasons]
    elif report.surrogate is not None:
        sur = report.surrogate
        lines.append(f"  the configured settings on a surrogate plant (ramps to +-{sur['expected_max']:g} on the "
                     f"held-out records): error {100 * sur['error']:.1f} % of expected_max (fit --tune searches "
                     "for better ones)")
    if report.reachable is not None:
        lines.append(f"  f_hat can reach [{report.reachable[0]:.4g}, {report.reachable[1]:.4g}]"
                     f"{user(report.reachable[1])}")
    if report.estimator is not None and report.rule is not None:
        from ..trust.validity import settling_times

        start, restart = settling_times(report.estimator, report.rule)
        lines.append(f"  settling (not valid meanwhile): {start / 3600.0:.1f} h after a start, {restart / 3600.0:.1f} h "
                     "after a gap too long to bridge")
    if report.band is not None:
        b = report.band
        lines.append(f"  band on held-out fault-free data: +-{b.half_width:.4g}{user(b.half_width)} "
                     f"(RMS {b.rms:.3g}, drift "
                     f"{b.drift_per_day:+.3g}/day; valid {100 * report.valid_fraction:.0f} % of the time); smallest "
                     f"detectable fault {b.smallest_detectable:.4g}")
        if len(b.part_quantiles) > 1:
            lines.append(f"    from {len(b.part_quantiles)} held-out parts, each estimated with a model fitted "
                         f"without it: {100 * b.level:g} % of |f_hat| within "
                         + ", ".join(f"{q:.3g}" for q in b.part_quantiles)
                         + (f"; their free-run RMSE {e['model']['free_run']:.3g}, "
                            + ", ".join(f"{r:.3g}" for r in report.fold_free_run) if report.fold_free_run else ""))
    if report.bias_map is not None:
        m = report.bias_map
        lines.append(f"  bias map kept: f_hat is reported less a map of the model's error on the slow operating point "
                     f"(inputs {', '.join(m.columns)} low-passed over {m.tau_s / 3600:.3g} h); on parts of the record "
                     f"it was not fitted on it lowered the spurious f_hat by {100 * m.gain:.0f} %, and the band is "
                     "calibrated on f_hat so corrected")
    lines += [f"  note: {n}" for n in report.notes]
    return lines
