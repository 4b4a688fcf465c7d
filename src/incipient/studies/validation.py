"""The validation study: every validation plant through the user's own path.

For each plant of :func:`incipient.plants.validation.plant_names`:

1. a fault-free training record (``train_seed``: other weather, occupancy and noise than the test) is
   written to a file and fitted with the plant's example configuration (:func:`incipient.io.fit.fit_files`,
   as ``incipient fit --data TRAIN --config examples/validation/<plant>.toml`` does: the last 25 % held out,
   free-run refinement, the ARX yardstick, the fault-channel check, the band);
2. the faulty test record (``test_seed``) and its fault-free twin (same seed, no fault) are written to files
   and estimated from rest (:func:`incipient.monitor.unit.estimate_file`, as ``incipient estimate`` does),
   with fault estimation alone (FE) and with OLFES (``schedule``, two-week by default);
3. the estimates are scored against the truth column of the configuration.

Nothing is tuned against the truth: the estimator's settings are chosen by ``fit --tune``
(:mod:`incipient.trust.tuning`, on a surrogate of the fitted model over the held-out fault-free part of the
training record) from the example configuration's ``expected_max``; ``tune=False`` runs the configurations
as written.  Metrics (all over the valid samples from ``skip_days`` on):

- ``*_rmse_pct``: RMSE of f_hat against the true fault, as a percentage of |final true fault| (the truth
  at the last sample where it is not zero: the coil's fouling truth is in kg/s of air flow lost, zero
  while the fan is off, so the record's very last sample may read zero);
- ``valid_fraction``: share of the faulty run's samples that are valid (all samples, settling included);
- ``band_half_width``: the band calibrated by the fit on its held-out fault-free part;
- ``twin_coverage``: on the twin, the share of valid samples with 0 inside [f_hat_lo, f_hat_hi];
- ``*_at_limit``: share of valid samples within 5 % of the edge of f_hat's reachable range, measured here
  from the estimator's settings, and whether the estimates' own ``at_limit`` flag says the same
  (``silent_saturation``: at the limit for more than 1 % of the valid time without the flag);
- ``twin_days_inside``: share of the twin's days (with valid samples) whose mean f_hat lies inside the band;
- ``last_week_detected``: share of the faulty run's valid samples of the last 7 days with the band
  excluding zero on the fault's side (f_hat_lo > 0 for a positive fault);
- ``bias_map_gain``: the share by which the bias map the fit kept lowered the spurious f_hat of parts of the
  training record it was not fitted on (NaN: no map kept; ``bias_map_note`` says why);
- the fit's held-out free-run RMSE of least squares, of the refined model, of the ARX start (refined) when
  it was tried, of the model kept (and which start it came from) and of the ARX yardstick; the settings
  ``--tune`` chose and its surrogate score.

A fit that fails (the fault-channel check refusing the model, say) is a result: the row carries the status
and no estimates.
"""

import json
import math
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..units import DAY_S

__all__ = ["ValidationSettings", "ValidationResult", "run_validation", "TARGETS", "FAULTS", "SMOKE", "error_split",
           "alarm_outcomes", "ALARM_FACTORS"]

#: the validation targets (RMSE as % of the final fault, coverage on twins, saturated share of valid time)
TARGETS = {"rmse_pct": 15.0, "twin_coverage": 0.95, "max_at_limit": 0.01, "twin_days_inside": 1.0,
           "last_week_detected": 0.95}

#: plant -> (fault, kind); building plants are judged on the building-scenario targets as well
FAULTS = {"heating-zone": ("valve offset", "actuator"), "heating-zone-command": ("valve offset", "actuator"),
          "pumped-tank": ("pump wear", "component"),
          "room-sensor": ("sensor drift", "sensor"), "coil-building": ("air-side fouling", "component"),
          "coil-building-leak": ("valve leak (offset)", "actuator"),
          "coil-building-leak-command": ("valve leak (offset)", "actuator"),
          "heating-coil-capacity": ("valve capacity loss (gain)", "actuator")}
BUILDING = ("coil-building", "coil-building-leak", "coil-building-leak-command")


@dataclass(frozen=True)
class ValidationSettings:
    """What the study runs: ``days`` of test record (and of its twin), ``train_days`` of fault-free
    training record, the seeds, the OLFES schedule, the days skipped before scoring, the plants (None:
    all), the samples kept per plotted series (every ``plot_every``-th), whether the fit chooses the
    estimator's settings (``tune``, as ``fit --tune``; default True), whether the kept model is refitted on
    the whole training record (``refit_whole``, as ``fit --refit-whole``; default False) and whether the fit
    may keep a bias map (``bias_map``, as ``fit --bias-map``; default True)."""

    days: float = 56.0
    train_days: float = 28.0
    train_seed: int = 101
    test_seed: int = 202
    schedule: str = "two-week"
    skip_days: float = 2.0
    plants: tuple | None = None
    plot_every: int = 10
    tune: bool = True
    refit_whole: bool = False
    bias_map: bool = True

    def to_dict(self):
        return asdict(self)


#: tiny sizes for CI (``incipient validate --smoke``): a pipeline check, not numbers to report
SMOKE = {"days": 8.0, "train_days": 3.0, "skip_days": 1.0}


@dataclass(frozen=True, eq=False)
class ValidationResult:
    """One row per plant (:meth:`to_dataframe`), the settings, and per plant the (thinned) estimate series
    for the picture: DataFrames with ``t_s``, ``fault``, ``f_hat``, ``f_hat_lo``, ``f_hat_hi``, ``valid``,
    ``f_hat_olfes``, ``f_hat_twin``."""

    settings: dict
    rows: list
    series: dict = field(default_factory=dict, repr=False)

    def to_dataframe(self):
        import pandas as pd

        return pd.DataFrame([{k: v for k, v in r.items() if k != "warnings"} for r in self.rows])

    def save(self, out_dir):
        """Write ``validation.csv`` (the table), ``validation.json`` (settings, targets, rows with the fit's
        warnings) and ``validation-series.csv`` (the thinned series) in ``out_dir``; returns their paths."""
        import pandas as pd

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {"csv": out / "validation.csv", "json": out / "validation.json",
                 "series": out / "validation-series.csv"}
        self.to_dataframe().to_csv(paths["csv"], index=False, float_format="%.6g")
        doc = {"settings": self.settings, "targets": TARGETS, "rows": [_jsonable(r) for r in self.rows]}
        paths["json"].write_text(json.dumps(doc, indent=2, allow_nan=True) + "\n")
        if self.series:
            pd.concat([s.assign(plant=name) for name, s in self.series.items()], ignore_index=True).to_csv(
                paths["series"], index=False, float_format="%.6g")
        return paths

    def table_lines(self):
        """The headline table, one line per plant, for a terminal."""
        head = (f"{'plant':<20} {'status':<6} {'final f':>9} {'FE RMSE%':>9} {'OLFES%':>8} {'valid':>6} "
                f"{'band +-':>9} {'twin cov':>8} {'at lim':>7} {'verdict'}")
        lines = [head]
        for r in self.rows:
            if r["status"] != "ok":
                lines.append(f"{r['plant']:<20} {'FAILED':<6} {r['status']}")
                continue
            lines.append(f"{r['plant']:<20} {'ok':<6} {r['final_fault']:>9.4g} {r['fe_rmse_pct']:>9.1f} "
                         f"{r['olfes_rmse_pct']:>8.1f} {100 * r['valid_fraction']:>5.0f}% {r['band_half_width']:>9.4g} "
                         f"{100 * r['twin_coverage']:>7.1f}% {100 * r['fe_at_limit']:>6.1f}% {r['verdict']}")
        return lines


def _jsonable(row):
    def conv(v):
        if isinstance(v, (np.floating, float)):
            return float(v)
        if isinstance(v, (np.integer,)):
            return int(v)
        if isinstance(v, np.bool_):
            return bool(v)
        if isinstance(v, dict):
            return {k: conv(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [conv(x) for x in v]
        return v

    return conv(row)


# ---------------------------------------------------------------------------------------------- the run
def _write(record, path, with_truth):
    df = record.measured()
    if with_truth:
        truth = record.truth()
        for c in truth.columns:
            if c != "t_s":
                df[c] = truth[c].to_numpy()
    df.to_parquet(path, index=False)
    return path


def _estimate(model_path, data_path, schedule):
    from ..monitor import schedule_from_text
    from ..monitor.unit import estimate_file, spec_from_model_file

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec = spec_from_model_file(model_path, schedule_from_text(schedule))
        parts, _ = estimate_file(spec, data_path, None)
    cols = {k: np.concatenate([getattr(p, k) for p in parts])
            for k in ("t_s", "f_hat", "valid", "f_hat_lo", "f_hat_hi", "at_limit")}
    cols["fault"] = (np.concatenate([p.fault for p in parts]) if parts[0].has_truth
                     else np.full(len(cols["t_s"]), np.nan))
    cols["mi_rejected"] = sum(1 for p in parts for u in p.updates if not u.get("accepted", True))
    cols["mi_stages"] = sum(len(p.updates) for p in parts)
    return spec, cols, sorted({str(w.message) for w in caught})


def _rmse_pct(cols, sel, final):
    if not sel.any() or final == 0:
        return math.nan, math.nan
    err = cols["f_hat"][sel] - cols["fault"][sel]
    rmse = float(np.sqrt(np.mean(err * err)))
    return rmse, 100.0 * rmse / abs(final)


def error_split(fe, twin, sel, final):
    """Where the FE error comes from, over the samples ``sel`` of the faulty run ``fe`` that are valid in its
    fault-free twin ``twin`` too (the same seed, so the same times and, but for the fault, the same record):

    - ``slope``: the least-squares slope of f_hat on the true fault (1: the fault shows in full);
    - ``twin_rms_pct``: the RMS of the twin's f_hat, the model's error read as a fault, % of ``final``;
    - ``response_pct``: the RMS of (f_hat - twin's f_hat - fault), the error of the fault's own response once
      the model error is taken out, % of ``final``.

    NaN where no sample qualifies or the twin's times differ."""
    nan = {"slope": math.nan, "twin_rms_pct": math.nan, "response_pct": math.nan}
    if final == 0 or len(twin["t_s"]) != len(fe["t_s"]) or not np.array_equal(twin["t_s"], fe["t_s"]):
        return nan
    both = sel & twin["valid"] & np.isfinite(fe["fault"])
    if both.sum() < 3:
        return nan
    f, fh, tw = fe["fault"][both], fe["f_hat"][both], twin["f_hat"][both]
    slope = float(np.polyfit(f, fh, 1)[0]) if np.ptp(f) > 0 else math.nan
    scale = 100.0 / abs(final)
    return {"slope": slope, "twin_rms_pct": scale * float(np.sqrt(np.mean(tw * tw))),
            "response_pct": scale * float(np.sqrt(np.mean((fh - tw - f) ** 2)))}


#: alarm thresholds compared by the study, as multiples of the band's half-width (1: the default rule)
ALARM_FACTORS = (0.25, 0.5, 1.0)


def alarm_outcomes(band, reach, sample_time_s, fe, twin, final, factors=ALARM_FACTORS):
    """What the alarm rule would have done, per threshold factor (x the ``band``'s half-width; 12 valid hours
    to raise): on the fault-free ``twin`` how many alarms were raised, on the faulty run ``fe`` the day of the
    first raise on the fault's side and the true fault then as a share of ``final`` (NaN: never raised), and
    the raises on the other side.  A threshold that f_hat could not reach short of ``reach`` arms no alarm,
    as at ``monitor start`` (threshold NaN, ``_armed`` False).  Empty without a band."""
    from ..monitor.alarms import AlarmState, alarm_spec, scan_alarms

    if band is None:
        return {}
    out = {}
    dt = sample_time_s
    for k in factors:
        rule = alarm_spec(band, factor=k, reach=reach)
        key = f"alarm_x{k:g}"
        out[f"{key}_armed"] = rule is not None
        if rule is None:  # out of reach: no alarm armed
            out[f"{key}_threshold"] = out[f"{key}_fe_day"] = out[f"{key}_fe_truth_pct"] = math.nan
            out[f"{key}_fe_wrong_side"] = out[f"{key}_twin_raised"] = 0
            continue
        ev_twin, _ = scan_alarms(rule, dt, twin["t_s"], twin["f_hat"], twin["f_hat_lo"], twin["f_hat_hi"],
                                 twin["valid"], AlarmState())
        ev_fe, _ = scan_alarms(rule, dt, fe["t_s"], fe["f_hat"], fe["f_hat_lo"], fe["f_hat_hi"], fe["valid"],
                               AlarmState())
        side = 1 if final >= 0 else -1
        raised = [e for e in ev_fe if e["kind"] == "raised" and e["sign"] == side]
        out[f"{key}_threshold"] = rule.threshold
        out[f"{key}_fe_wrong_side"] = sum(e["kind"] == "raised" and e["sign"] != side for e in ev_fe)
        out[f"{key}_twin_raised"] = sum(e["kind"] == "raised" for e in ev_twin)
        if raised:
            i = int(np.searchsorted(fe["t_s"], raised[0]["t_s"]))
            out[f"{key}_fe_day"] = float((raised[0]["t_s"] - fe["t_s"][0]) / DAY_S)
            out[f"{key}_fe_truth_pct"] = 100.0 * float(fe["fault"][i]) / final if final else math.nan
        else:
            out[f"{key}_fe_day"] = out[f"{key}_fe_truth_pct"] = math.nan
    return out


def _at_limit_share(f_hat, sel, rng, margin=0.05):
    lo, hi = rng
    w = margin * (hi - lo)
    near = (f_hat <= lo + w) | (f_hat >= hi - w)
    return float(near[sel].mean()) if sel.any() else math.nan


def _daily_inside(t, f_hat, sel, half_width):
    """Share of days (with valid samples) whose mean f_hat lies within +-half_width."""
    day = (t // DAY_S).astype(int)
    inside = [abs(float(f_hat[sel & (day == d)].mean())) <= half_width
              for d in np.unique(day[sel])]
    return float(np.mean(inside)) if inside else math.nan


def _thin(cols, every):
    import pandas as pd

    return pd.DataFrame({k: np.asarray(cols[k])[::every] for k in ("t_s", "fault", "f_hat", "f_hat_lo", "f_hat_hi",
                                                                      "valid")})


def _plant(name, s, work):
    from ..io.fit import fit_files, save_fit
    from ..plants import validation as V
    from ..trust.saturation import reachable_range

    fault, kind = FAULTS.get(name, ("default fault", "component"))
    row = {"plant": name, "fault": fault, "kind": kind, "status": "ok"}
    config = V.example_config(name)
    d = work / name
    d.mkdir(parents=True, exist_ok=True)
    train = _write(V.simulate(name, s.train_days, seed=s.train_seed, fault=False), d / "train.parquet", False)
    test = _write(V.simulate(name, s.days, seed=s.test_seed, fault=True), d / "test.parquet", True)
    twin = _write(V.simulate(name, s.days, seed=s.test_seed, fault=False), d / "twin.parquet", True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            cfg, report = fit_files(config, [train], options={"tune": s.tune, "refit_whole": s.refit_whole,
                                                             "bias_map": s.bias_map})
        except ValueError as err:  # the fault-channel check among them
            row["status"] = f"fit refused: {type(err).__name__}: {' '.join(str(err).split())}"
            row["warnings"] = sorted({str(w.message) for w in caught})
            row["verdict"] = "not met: the fit refused the model, no estimate"
            return row, None
    row["warnings"] = sorted({str(w.message) for w in caught})
    model_path = d / "model.npz"
    save_fit(model_path, cfg, report)
    e = report.errors
    row.update(truth_column=cfg.truth_column, fit_ls_free_run=e["least_squares"]["free_run"],
               fit_refined_free_run=e.get("refined", {}).get("free_run", math.nan),
               fit_arx_free_run=e["arx"]["free_run"], fit_model_one_step=e["model"]["one_step"],
               fit_model_free_run=e["model"]["free_run"], fit_start=report.start,
               fit_arx_start_free_run=e.get("arx_start_refined", e.get("arx_start", {})).get("free_run", math.nan),
               tuned=None if report.tuning is None else report.tuning.chosen,
               tune_score=math.nan if report.tuning is None else report.tuning.score,
               tune_error=math.nan if report.tuning is None else report.tuning.error,
               refined_kept=bool(report.refined_kept), beats_arx=bool(e["model"]["free_run"] < e["arx"]["free_run"]),
               channel_agree=math.nan if report.channel is None else float(report.channel.fraction_agree),
               channel_weak=math.nan if report.channel is None else float(report.channel.fraction_weak),
               band_half_width=math.nan if report.band is None else float(report.band.half_width),
               band_fit_coverage=math.nan if report.band is None else float(report.band.coverage),
               fit_valid_fraction=math.nan if report.valid_fraction is None else float(report.valid_fraction),
               bias_map_gain=math.nan if report.bias_map is None else float(report.bias_map.gain),
               bias_map_note=next((n for n in report.notes if n.startswith("bias map")), ""))
    runs, notes = {}, []
    for label, path, sched in (("fe", test, None), ("twin", twin, None), ("olfes", test, s.schedule),
                               ("olfes_twin", twin, s.schedule)):
        spec, cols, msgs = _estimate(model_path, path, sched)
        runs[label] = cols
        notes += [f"{label}: {m}" for m in msgs]
    row["warnings"] += sorted(set(notes))
    rng = reachable_range(spec.estimator)
    row.update(reachable_lo=rng[0], reachable_hi=rng[1])
    fe = runs["fe"]
    present = np.flatnonzero(np.isfinite(fe["fault"]) & (fe["fault"] != 0))
    final = float(fe["fault"][present[-1]]) if present.size else 0.0
    sign = 1.0 if final >= 0 else -1.0
    row["final_fault"] = final
    hw = row["band_half_width"]
    for label, cols in runs.items():
        t = cols["t_s"]
        sel = cols["valid"] & (t >= t[0] + s.skip_days * DAY_S)
        k = np.flatnonzero(cols["valid"])
        row[f"{label}_final_f_hat"] = float(cols["f_hat"][k[-1]]) if k.size else math.nan
        row[f"{label}_at_limit"] = _at_limit_share(cols["f_hat"], sel, rng)
        row[f"{label}_at_limit_flagged"] = float(cols["at_limit"][sel].mean()) if sel.any() else math.nan
        if label in ("fe", "olfes"):
            row[f"{label}_rmse"], row[f"{label}_rmse_pct"] = _rmse_pct(cols, sel & np.isfinite(cols["fault"]), final)
            week = sel & (t >= t[-1] - 7 * DAY_S)
            side = cols["f_hat_lo"] > 0 if sign > 0 else cols["f_hat_hi"] < 0
            row[f"{label}_last_week_detected"] = float(side[week].mean()) if week.any() else math.nan
        else:
            inside = (cols["f_hat_lo"] <= 0) & (cols["f_hat_hi"] >= 0)
            key = "twin" if label == "twin" else "olfes_twin"
            row[f"{key}_coverage"] = float(inside[sel].mean()) if sel.any() and np.isfinite(hw) else math.nan
            row[f"{key}_days_inside"] = _daily_inside(t, cols["f_hat"], sel, hw) if np.isfinite(hw) else math.nan
        if label.startswith("olfes"):
            row[f"{label}_mi_stages"] = cols["mi_stages"]
            row[f"{label}_mi_rejected"] = cols["mi_rejected"]
    row["valid_fraction"] = float(fe["valid"].mean())
    sel = fe["valid"] & (fe["t_s"] >= fe["t_s"][0] + s.skip_days * DAY_S)
    row.update({f"fe_{k}": v for k, v in error_split(fe, runs["twin"], sel, final).items()})
    from ..monitor.unit import alarm_reach

    row.update(alarm_outcomes(None if spec.trust is None else spec.trust.band, alarm_reach(spec.estimator),
                              spec.sample_time_s, fe, runs["twin"], final))
    row["olfes_over_fe"] = row["olfes_rmse"] / row["fe_rmse"] if row["fe_rmse"] > 0 else math.nan
    row.update(_verdicts(name, kind, row))
    series = _thin(fe, s.plot_every)
    series["f_hat_olfes"] = runs["olfes"]["f_hat"][::s.plot_every]
    series["f_hat_twin"] = runs["twin"]["f_hat"][::s.plot_every]
    return row, series


def _verdicts(name, kind, r):
    """met / not met per target, and one verdict string."""
    out = {"rmse_met": bool(r["fe_rmse_pct"] <= TARGETS["rmse_pct"]),
           "coverage_met": bool(r["twin_coverage"] >= TARGETS["twin_coverage"]),
           "saturated": bool(r["fe_at_limit"] > TARGETS["max_at_limit"] or r["twin_at_limit"] > TARGETS["max_at_limit"]),
           "olfes_no_harm": bool(r["olfes_rmse"] <= 1.05 * r["fe_rmse"])}
    flagged = (r["fe_at_limit_flagged"] > TARGETS["max_at_limit"] or r["twin_at_limit_flagged"] > TARGETS["max_at_limit"])
    out["silent_saturation"] = bool(out["saturated"] and not flagged)
    missed = []
    if kind != "sensor" and not out["rmse_met"]:
        missed.append("RMSE")
    if not out["coverage_met"]:
        missed.append("coverage")
    if out["saturated"]:
        missed.append("saturated" + (" SILENTLY" if out["silent_saturation"] else " (flagged)"))
    if name in BUILDING:
        out["days_inside_met"] = bool(r["twin_days_inside"] >= TARGETS["twin_days_inside"])
        out["leaves_band_met"] = bool(r["fe_last_week_detected"] >= TARGETS["last_week_detected"])
        if not out["days_inside_met"]:
            missed.append("fault-free days outside band")
        if not out["leaves_band_met"]:
            missed.append("fault does not leave band")
    out["verdict"] = "met" if not missed else "not met: " + ", ".join(missed)
    return out


def run_validation(settings=None, work_dir=None, progress=None):
    """Run the study; returns a :class:`ValidationResult`.  ``work_dir`` keeps the data files and models
    (default: a temporary directory, removed); ``progress(plant)`` is called as each plant starts."""
    import tempfile

    from ..plants.validation import plant_names

    s = settings or ValidationSettings()
    names = tuple(s.plants) if s.plants else plant_names()
    unknown = [n for n in names if n not in plant_names()]
    if unknown:
        raise ValueError(f"unknown validation plant(s) {unknown}; known: {', '.join(plant_names())}")
    rows, series = [], {}
    with tempfile.TemporaryDirectory(prefix="incipient-validate-") as tmp:
        work = Path(work_dir) if work_dir is not None else Path(tmp)
        for name in names:
            if progress is not None:
                progress(name)
            row, ser = _plant(name, s, work)
            rows.append(row)
            if ser is not None:
                series[name] = ser
    return ValidationResult({**s.to_dict(), "plants": list(names)}, rows, series)
