"""The cooling-coil studies (paper §4.2-4.3): Model A / Model B (Fig. 14), OLFES (Fig. 15, Tables 5-6) and
the actuator fault, built on the coil preset (:mod:`incipient.presets.coil`: the FRM of Eq. 25, its
training, the §4.3 estimator settings and the fouling record, each choice documented there).

"Offset" (Fig. 14) is the mean of f̂ - f after the first day; RMSE (Table 6) is over the whole record, both
in fractions of design air flow.  A smoke run (``smoke=True``) compresses the full run's fault growth into
SMOKE_DAYS.
"""

from functools import lru_cache

import numpy as np

from ..faults import Ramp
from ..paper import FIG14_DAYS, FIG14_OFFSETS, FIG15_DAYS, FOULING_REDUCTION_PER_YEAR, TABLE6_RMSE
from ..plants.coil import CoilFaults, CoolingCoilSubsystem
from ..plants.coil.faults import ACTUATOR_DRIFT_PER_YEAR
from ..presets.coil import (ACTUATOR_INJECTION_GAIN, FOULING_SEED, TRAIN_AIR_FLOW, TRAIN_DAYS, actuator_estimator,
                            coil_estimator, fouling_record, model_inputs, train_coil_model)
from ..results import FaultTrace, error_metrics, mean_offset
from ..units import DAY_S, YEAR_S
from .study import StudyResult, headline

__all__ = ["fig14", "fig15", "table6", "coil_actuator", "olfes_runs", "FIG14_DAYS", "FIG15_DAYS", "SMOKE_DAYS",
           "SERIES_EVERY"]

# ---------------------------------------------------------------------------------------------- studies
SMOKE_DAYS = 30
SERIES_EVERY = 360  # CSV and plots keep one sample per hour
PAPER = {**FIG14_OFFSETS, **TABLE6_RMSE}


def _days(smoke, full):
    return SMOKE_DAYS if smoke else full


def _rate(smoke, full_days, per_year):
    """Fault growth per year: the paper's, or in a smoke run the full run's total growth compressed into
    SMOKE_DAYS."""
    return per_year * full_days / SMOKE_DAYS if smoke else per_year


def _fouling_case(design, smoke, full_days):
    """(y, exog, truth) of the fouling test record for a study (a smoke run compresses it, see _rate)."""
    sub, rec = fouling_record(design, _days(smoke, full_days), _rate(smoke, full_days, FOULING_REDUCTION_PER_YEAR))
    return model_inputs(rec, sub.design)


def _trace(t_s, fault, f_hat):
    return FaultTrace(t_s[::SERIES_EVERY] / DAY_S, fault[::SERIES_EVERY], f_hat[::SERIES_EVERY])


def _metrics(t_s, fault, f_hat):
    """Offset after the first day and the error metrics over the whole run (module docstring)."""
    m = error_metrics(t_s, fault, f_hat)
    return {"offset": mean_offset(t_s, fault, f_hat, DAY_S), "rmse": m["rmse"],
            "mean_abs_error": m["mean_abs_error"], "final_f_hat": float(f_hat[-1]), "final_fault": float(fault[-1])}


def _series(runs):
    import pandas as pd

    return pd.concat([pd.DataFrame({"case": k, "t_day": r.t_s, "fault": r.fault, "f_hat": r.f_hat})
                      for k, r in runs.items()], ignore_index=True)


def fig14(smoke=False):
    """Model A (trained on D1, run on D1) and Model B (trained on D1, run on D3): off-line FRM in the
    FRSMO over a year of fouling (air flow -12 %); average offsets of f̂ beside the paper's 0.03 / 0.11."""
    days = _days(smoke, FIG14_DAYS)
    rate = _rate(smoke, FIG14_DAYS, FOULING_REDUCTION_PER_YEAR)
    model = train_coil_model()
    runs, metrics = {}, {}
    for label, design in (("Model A (D1 on D1)", "D1"), ("Model B (D1 on D3)", "D3")):
        y, exog, truth = _fouling_case(design, smoke, FIG14_DAYS)
        r = coil_estimator(model).run(y, exog, fault=truth)
        t = np.arange(y.size) * model.sample_time_s
        metrics[label] = _metrics(t, truth, r.f_hat)
        runs[label] = _trace(t, truth, r.f_hat)
    a, b = metrics.values()
    out = {"offset_model_a": a["offset"], "offset_model_b": b["offset"], "rmse_model_a": a["rmse"],
           "rmse_model_b": b["rmse"], "paper": {k: PAPER[k] for k in ("offset_model_a", "offset_model_b")},
           "details": metrics}
    settings = {"title": "Fig. 14: flow reduction, Model A vs Model B", "days": days,
                "fouling": f"air flow reduction ramp {rate:g} of design per year", "offset": "mean(f_hat - f), t >= 1 day",
                "training": f"{TRAIN_DAYS} days of D1, no fault, set point 12-30 degC, air flow {TRAIN_AIR_FLOW}",
                "estimator": coil_estimator(model).settings()}
    return StudyResult("fig14", settings, out, _series(runs), runs, plot="estimates-days")


@lru_cache(maxsize=2)
def olfes_runs(smoke=False):
    """The OLFES experiment of Table 6 / Fig. 15: Model A on D1 (and Model B on D3) over two years of
    fouling (-24 %), each Table 5 schedule with on-line learning and the same schedule with the off-line
    model and no learning (f̂ held through the MI days likewise), and the unguarded scheme (later MI stages
    may re-fit every rule).  Cached per process (fig15 and table6 share it)."""
    import copy
    import time

    from ..learning import TABLE5_SCHEDULES, OnlineLearning

    days = _days(smoke, FIG15_DAYS)
    rate = _rate(smoke, FIG15_DAYS, FOULING_REDUCTION_PER_YEAR)
    base = train_coil_model()
    results, timings = {}, {}
    for model_label, design in (("A", "D1"), ("B", "D3")):
        y, exog, truth = _fouling_case(design, smoke, FIG15_DAYS)
        variants = [(kind, s, {"learn": kind == "olfes"}) for s in TABLE5_SCHEDULES for kind in ("olfes", "offline")]
        if model_label == "A" or not smoke:
            variants += [("unguarded", "weekly", {"later_stages": "all"})]
        for kind, sched, kw in variants:
            ol = OnlineLearning(coil_estimator(copy.deepcopy(base)), TABLE5_SCHEDULES[sched], **kw)
            t0 = time.perf_counter()
            r = ol.run(y, exog, truth)
            key = f"{model_label}:{kind}:{sched}"
            timings[key] = time.perf_counter() - t0
            results[key] = r
    return days, rate, results, timings


def table6(smoke=False):
    """Table 6: RMSE of f̂ over two years (24 % flow reduction) for the three schedules of Table 5."""
    days, rate, results, timings = olfes_runs(smoke)
    m = {k: {"rmse": r.rmse(), "offset": r.offset(), "final_f_hat": float(r.f_hat[-1]),
             "mi_stages": len(r.updates), "seconds": timings[k]} for k, r in results.items()}
    out = {"rmse_once_only": m["A:olfes:once-only"]["rmse"], "rmse_weekly": m["A:olfes:weekly"]["rmse"],
           "rmse_two_week": m["A:olfes:two-week"]["rmse"],
           **{f"rmse_offline_{s.replace('-', '_')}": m[f"A:offline:{s}"]["rmse"] for s in ("once-only", "weekly", "two-week")},
           "rmse_offline_model_a": m["A:offline:weekly"]["rmse"], "rmse_offline_model_b": m["B:offline:weekly"]["rmse"],
           "paper": {k: PAPER[k] for k in ("rmse_once_only", "rmse_weekly", "rmse_two_week")}, "runs": m,
           "olfes_seconds_three_schedules_model_a": sum(timings[f"A:olfes:{s}"] for s in ("once-only", "weekly", "two-week"))}
    runs = {k: _trace(r.t_s, r.fault, r.f_hat) for k, r in results.items()}
    settings = {"title": "Table 6 / Fig. 15: OLFES schedules (Table 5)", "days": days,
                "fouling": f"air flow reduction ramp {rate:g} of design per year",
                "schedules": {"once-only": "MI first day, FE the rest", "weekly": "MI 1 day, FE 7 days",
                              "two-week": "MI 1 day, FE 14 days"},
                "olfes": next(iter(results.values())).settings if results else {}}
    return StudyResult("table6", settings, out, _series(runs), runs, plot="estimates-days")


def fig15(smoke=False):
    """Fig. 15: f̂ of the three OLFES schedules with Model A over two years (the Table 6 runs)."""
    from dataclasses import replace

    t6 = table6(smoke)
    keep = {k: v for k, v in t6.runs.items() if k.startswith("A:")}
    return replace(t6, id="fig15", runs=keep, series=_series(keep),
                   settings={**t6.settings, "title": "Fig. 15: OLFES fault estimates, Model A"})


def coil_actuator(smoke=False):
    """The actuator fault: the valve actuator's offset drifts by 0.1 of travel (1 V) per year; FRSMO with
    the fault entering through the U antecedent, off-line Model A and OLFES (two-week)."""
    import copy

    from ..learning import TABLE5_SCHEDULES, OnlineLearning
    from ..plants.coil import ActuatorFault

    days = _days(smoke, FIG14_DAYS)
    rate = _rate(smoke, FIG14_DAYS, ACTUATOR_DRIFT_PER_YEAR)
    base = train_coil_model()
    sub = CoolingCoilSubsystem("D1")
    rec = sub.simulate(days * DAY_S, faults=CoilFaults(actuator=ActuatorFault(offset=Ramp(rate / YEAR_S))),
                       seed=FOULING_SEED)
    y, exog, _ = model_inputs(rec, sub.design)
    truth = rec["fault_actuator_offset"]
    t = np.arange(y.size) * base.sample_time_s
    offline = actuator_estimator(base).run(y, exog, fault=truth)
    ol = OnlineLearning(actuator_estimator(copy.deepcopy(base)), TABLE5_SCHEDULES["two-week"]).run(y, exog, truth)
    runs = {"off-line model": _trace(t, truth, offline.f_hat), "OLFES two-week": _trace(t, truth, ol.f_hat)}
    metrics = {"rmse": _metrics(t, truth, offline.f_hat)["rmse"], "offline": _metrics(t, truth, offline.f_hat),
               "olfes_two_week": _metrics(t, truth, ol.f_hat)}
    settings = {"title": "Valve-actuator offset drift, estimated through U", "days": days,
                "fault": f"actuator offset ramp {rate:g} of travel per year", "injection_gain": ACTUATOR_INJECTION_GAIN}
    return StudyResult("coil-actuator", settings, metrics, _series(runs), runs, plot="estimates-days")


# ---------------------------------------------------------------------------------------------- headlines
@headline("fig14")
def _fig14_headline(m):
    return {k: round(m[k], 4) for k in ("offset_model_a", "offset_model_b", "rmse_model_a", "rmse_model_b")}


@headline("table6", "fig15")
def _table6_headline(m):
    return {k: round(m[k], 4) for k in ("rmse_once_only", "rmse_weekly", "rmse_two_week", "rmse_offline_once_only",
                                        "rmse_offline_weekly", "rmse_offline_two_week")}


@headline("coil-actuator")
def _actuator_headline(m):
    return {"rmse_offline": round(m["offline"]["rmse"], 4), "rmse_olfes_two_week": round(m["olfes_two_week"]["rmse"], 4)}
