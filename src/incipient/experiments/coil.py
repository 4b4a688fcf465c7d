"""The cooling-coil studies (paper §3.2, §4.2-4.3): the coil FRM (Eq. 25), Model A / Model B (Fig. 14),
OLFES (Fig. 15, Tables 5-6) and the actuator fault.

Choices (NOTES.md open points), each a parameter below:

- The FRM (Eq. 25) has four antecedents, U(n-1), ṁ_a(n-1), T_ao(n-1), T_ao(n-2); the paper's "five
  inputs" count the desired air flow ṁ_aD and the fault f_ṁa separately, which enter as one antecedent,
  ṁ_a = ṁ_aD - f_ṁa.  The air flow is expressed as a fraction of the coil's nominal flow, so f̂ is the
  flow reduction in the units of Fig. 14-15 (fraction of design air flow).
- Training data: 28 days of D1 without fault under the set-point disturbance (12-30 degC, 15-60 min
  steps) *and* a varying air flow (VAV fan, 0.6-1.05 of nominal in 1-6 h steps): with a constant air
  flow the air-flow antecedent is never excited and the model cannot know what a flow reduction does.
  The air-flow universe is 0.55-1.05 with three sets: with the nominal flow on the universe's edge (0.5-1.0,
  training to 1.0) the fault estimate's RMSE over a year was 0.043 instead of 0.016 (measured).
- FE: single-rate at the 10 s sample time (trend-log data have nothing finer), S = 5 de/dt + e, relay
  on/off at +/-0.001 with outputs +/-0.5 (§4.3), AaF 1/(1800 s + 1) and FEF 1/(4 h s + 1)^2 (below).
  The relay's +/-0.5 is read on the model's normalised air-flow input (the paper normalises every input
  to [0, 1]), i.e. G_n = 0.5 of nominal flow per unit: +/-0.25 of design flow, enough for the 24 % fault.
  With G_n = 1 (+/-0.5 of design flow) the limit cycle is larger and the estimate of a zero fault is
  biased by -0.016 instead of -0.001 (measured, 10 days of D1).
- AaF: §4.3 gives no filters for the coil; Table 1's 1/(200 s + 1) lets the relay's limit cycle through
  the concave T_ao(ṁ_a) bias the estimate: constant faults of 0.1 / 0.2 were estimated at 0.082 / 0.171.
  A slower AaF, 1/(1800 s + 1), gives 0.096 / 0.191 (600 s: 0.092 / 0.185; 3600 s: 0.097 / 0.192) and its
  lag is nothing beside a fault that grows over months.
- FEF: for the same reason 1/(4 h s + 1)^2 instead of Table 1's 1/(3600 s + 1)^2: over a year of D1 the
  RMSE fell from 0.0045 to 0.0031 (12 h: 0.0029) while its lag (8 h) costs 1e-4 at 12 % per year.
- "Offset" (Fig. 14) is the mean of f̂ - f after the first day; RMSE (Table 6) is over the whole record,
  both in fractions of design air flow.
"""

from functools import lru_cache

import numpy as np

from ..blocks.filters import low_pass
from ..faults import Ramp
from ..models.fuzzy_relational import FuzzyRelationalModel
from ..models.fuzzy_sets import FuzzyVariable
from ..observers.sliding_mode import HysteresisRelay, SlidingModeFaultEstimator
from ..plants.coil import AirFlowSchedule, CoilFaults, CoolingCoilSubsystem, FoulingFault
from ..plants.coil.faults import SECONDS_PER_YEAR
from ..results import FaultTrace

__all__ = ["coil_frm", "training_record", "model_inputs", "coil_estimator", "train_coil_model",
           "fouling_record", "fig14", "fig15", "table6", "coil_actuator", "olfes_runs", "U_BREAKPOINTS",
           "AIR_FLOW_UNIVERSE", "T_AO_UNIVERSE_DEGC", "DAY_S"]

DAY_S = 86_400.0
#: valve signal partition, denser near closed where T_ao moves most (fraction of the 0-10 V signal)
U_BREAKPOINTS = (0.0, 0.05, 0.12, 0.25, 0.45, 0.7, 1.0)
AIR_FLOW_UNIVERSE = (0.55, 1.05)  # fraction of nominal air flow, three sets (1.0 must not sit on the edge)
TRAIN_AIR_FLOW = (0.6, 1.05)
T_AO_UNIVERSE_DEGC = (12.0, 30.0)  # §3.2: five equally spaced sets
INJECTION_GAIN = 0.5
AAF_TAU_S = 1800.0
FEF_TAU_S = 4 * 3600.0
TRAIN_DAYS = 28
TRAIN_SEED = 11


def coil_frm():
    """Eq. 25: T_ao(n) = R o U(n-1) o ṁ_a(n-1) o T_ao(n-1) o T_ao(n-2) (7 x 3 x 5 x 5 = 525 rules, two
    output sets)."""
    return FuzzyRelationalModel(
        output="t_ao", antecedents=(("u", 1), ("m_air", 1), ("t_ao", 1), ("t_ao", 2)),
        variables={"u": FuzzyVariable(0.0, 1.0, U_BREAKPOINTS),
                   "m_air": FuzzyVariable.uniform(*AIR_FLOW_UNIVERSE, 3),
                   "t_ao": FuzzyVariable.uniform(*T_AO_UNIVERSE_DEGC, 5)},
        sample_time_s=10.0,
    )


def model_inputs(record, design):
    """(y, exog, truth) for the FRM/estimator from a coil record: y = measured T_ao, exog = [u (0-1),
    desired air flow as a fraction of nominal], truth = the flow reduction as a fraction of nominal."""
    df = record.to_dataframe() if hasattr(record, "to_dataframe") else record
    m_nom = design.coil.m_air_nom_kg_s
    desired = df["m_air_desired_kg_s"].to_numpy() / m_nom
    exog = np.column_stack([df["u_v"].to_numpy() / 10.0, desired])
    truth = desired - df["m_air_kg_s"].to_numpy() / m_nom
    return df["t_ao_degc"].to_numpy(), exog, truth


def training_record(design="D1", days=TRAIN_DAYS, seed=TRAIN_SEED):
    """Fault-free record for off-line training: set-point and air-flow excitation (module docstring)."""
    sub = CoolingCoilSubsystem(design)
    return sub, sub.simulate(days * DAY_S, air_flow=AirFlowSchedule(*TRAIN_AIR_FLOW), seed=seed)


def train_coil_model(design="D1", days=TRAIN_DAYS, seed=TRAIN_SEED):
    """The off-line model: :func:`coil_frm` fitted (batch least squares) on :func:`training_record`."""
    sub, rec = training_record(design, days, seed)
    y, exog, _ = model_inputs(rec, sub.design)
    return coil_frm().fit({"u": exog[:, 0], "m_air": exog[:, 1], "t_ao": y})


def coil_estimator(model, fault_channel="m_air", fault_gain=-1.0, **kw):
    """FRSMO with the §4.3 settings; the fault reduces the ``fault_channel`` input (D = -1)."""
    settings = dict(c1=5.0, c2=1.0, switching=HysteresisRelay(0.001, -0.001, 0.5, -0.5), mode="single-rate",
                    fault_channel=fault_channel, fault_gain=fault_gain, aaf=low_pass(AAF_TAU_S, 1),
                    fef=low_pass(FEF_TAU_S, 2), injection_gain=INJECTION_GAIN)
    settings.update(kw)
    return SlidingModeFaultEstimator(model, **settings)


def fouling_record(design, days, reduction_per_year=0.12, seed=5, progress=None):
    """The fouling test record: constant nominal air flow, flow reduction ramping at ``reduction_per_year``.
    ``progress(seconds_done)`` is passed to the simulator."""
    sub = CoolingCoilSubsystem(design)
    faults = CoilFaults(fouling=FoulingFault(Ramp(reduction_per_year / SECONDS_PER_YEAR)))
    return sub, sub.simulate(days * DAY_S, faults=faults, seed=seed, progress=progress)


# ---------------------------------------------------------------------------------------------- studies
FIG14_DAYS, FIG15_DAYS, SMOKE_DAYS = 365, 730, 30
ACTUATOR_INJECTION_GAIN = -0.25  # +/-0.5 relay -> +/-0.125 of travel (1.25 V); a positive injection cools
ACTUATOR_DRIFT_PER_YEAR = 0.1  # of travel (1 V on the 0-10 V signal)
SERIES_EVERY = 360  # CSV and plots keep one sample per hour
PAPER = {"offset_model_a": 0.03, "offset_model_b": 0.11, "rmse_once_only": 0.0018, "rmse_weekly": 0.0013,
         "rmse_two_week": 0.0010}


def _days(smoke, full):
    return SMOKE_DAYS if smoke else full


def _rate(smoke, full_days, per_year):
    """Fault growth per year: the paper's, or in a smoke run the full run's total growth compressed into
    SMOKE_DAYS."""
    return per_year * full_days / SMOKE_DAYS if smoke else per_year


def _fouling_case(design, smoke, full_days):
    """(y, exog, truth) of the fouling test record for a study (a smoke run compresses it, see _rate)."""
    sub, rec = fouling_record(design, _days(smoke, full_days), _rate(smoke, full_days, 0.12))
    return model_inputs(rec, sub.design)


def _trace(t_s, fault, f_hat):
    return FaultTrace(t_s[::SERIES_EVERY] / DAY_S, fault[::SERIES_EVERY], f_hat[::SERIES_EVERY])


def _metrics(t_s, fault, f_hat):
    d = f_hat - fault
    late = t_s >= DAY_S
    return {"offset": float(d[late].mean()), "rmse": float(np.sqrt(np.mean(d**2))),
            "mean_abs_error": float(np.mean(np.abs(d))), "final_f_hat": float(f_hat[-1]),
            "final_fault": float(fault[-1])}


def _series(runs):
    import pandas as pd

    return pd.concat([pd.DataFrame({"case": k, "t_day": r.t_s, "fault": r.fault, "f_hat": r.f_hat})
                      for k, r in runs.items()], ignore_index=True)


def fig14(smoke=False):
    """Model A (trained on D1, run on D1) and Model B (trained on D1, run on D3): off-line FRM in the
    FRSMO over a year of fouling (air flow -12 %); average offsets of f̂ beside the paper's 0.03 / 0.11."""
    from .study import StudyResult

    days = _days(smoke, FIG14_DAYS)
    rate = _rate(smoke, FIG14_DAYS, 0.12)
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
    rate = _rate(smoke, FIG15_DAYS, 0.12)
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
    from .study import StudyResult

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
    from .study import StudyResult

    days = _days(smoke, FIG14_DAYS)
    rate = _rate(smoke, FIG14_DAYS, ACTUATOR_DRIFT_PER_YEAR)
    base = train_coil_model()
    sub = CoolingCoilSubsystem("D1")
    rec = sub.simulate(days * DAY_S, faults=CoilFaults(actuator=ActuatorFault(offset=Ramp(rate / SECONDS_PER_YEAR))),
                       seed=5)
    y, exog, _ = model_inputs(rec, sub.design)
    truth = rec["fault_actuator_offset"]
    t = np.arange(y.size) * base.sample_time_s
    kw = dict(fault_channel="u", fault_gain=1.0, injection_gain=ACTUATOR_INJECTION_GAIN)
    offline = coil_estimator(base, **kw).run(y, exog, fault=truth)
    ol = OnlineLearning(coil_estimator(copy.deepcopy(base), **kw), TABLE5_SCHEDULES["two-week"]).run(y, exog, truth)
    runs = {"off-line model": _trace(t, truth, offline.f_hat), "OLFES two-week": _trace(t, truth, ol.f_hat)}
    metrics = {"rmse": _metrics(t, truth, offline.f_hat)["rmse"], "offline": _metrics(t, truth, offline.f_hat),
               "olfes_two_week": _metrics(t, truth, ol.f_hat)}
    settings = {"title": "Valve-actuator offset drift, estimated through U", "days": days,
                "fault": f"actuator offset ramp {rate:g} of travel per year", "injection_gain": ACTUATOR_INJECTION_GAIN}
    return StudyResult("coil-actuator", settings, metrics, _series(runs), runs, plot="estimates-days")
