"""The §4.1 parameter studies on the Hammerstein benchmark (Fig. 9-13, Tables 1-4).

Every study runs the plant of Eq. 26-27 with an incipient actuator fault (a ramp, rate in fault units per
second: our reading of the paper's rate, an open choice) and the sliding-mode estimator of Fig. 4 with the
ideal discrete model of Eq. 28 in its model slot; the base case is Table 1 (values in :mod:`incipient.paper`).
The paper does not list the four sliding surfaces of Fig. 9 or the four gains of Fig. 10: ours are chosen so
that Table 1's setting is the second surface (S2) and the third gain (M3), the labels the paper calls best,
and the others bracket it (see REPRODUCTION.md).
"""

from dataclasses import dataclass, field, replace

import pandas as pd

from .. import paper as P
from ..blocks.filters import low_pass
from ..faults import Ramp, actuator_fault
from ..models.hammerstein import HammersteinModel
from ..observers.sliding_mode import SignSwitching, SlidingModeFaultEstimator
from ..plants.hammerstein import HammersteinPlant
from ..results import error_metrics, rmse
from .study import StudyResult, headline

__all__ = ["HammersteinCase", "run_hammerstein_case", "HAMMERSTEIN_STUDIES", "SURFACES", "GAINS"]

DURATION_S = P.SEC41_DURATION_S  # §4.1: "the simulation time is 10,000 s"
SMOKE_DURATION_S = 2_000.0
#: Fig. 9's four surfaces (ours; Table 1's is S2) and Fig. 10's four gains (ours; Table 1's is M3)
SURFACES = {"S1": (50.0, 1.0), "S2": P.TABLE1_SURFACE, "S3": (2000.0, 1.0), "S4": (5.0, 1.0)}
GAINS = {"M1": 0.1, "M2": 0.2, "M3": P.TABLE1_SWITCHING_GAIN, "M4": 1.0}
AAF_TAUS = P.TABLE2_AAF_TAUS_S  # Table 2
FEF_TAUS = P.TABLE3_FEF_TAUS_S  # Table 3
RATES = P.FIG13_RATES_PER_S  # Fig. 13
SENSITIVITY_THRESHOLD = 0.10
#: Table 1 in words (study settings)
TABLE1_TEXT = (f"u_a={P.TABLE1_CONTROL_SIGNAL:g}, S={P.TABLE1_C1:g}de/dt+e, M={P.TABLE1_SWITCHING_GAIN:g}, "
               f"AaF 1/({P.TABLE1_AAF_TAU_S:g}s+1), FEF 1/({P.TABLE1_FEF_TAU_S:g}s+1)^2, "
               f"rate {P.TABLE1_FAULT_RATE_PER_S:g} /s".replace("e-0", "e-"))


@dataclass(frozen=True)
class HammersteinCase:
    """One run: Table 1 unless overridden.  ``c1``, ``c2``, ``gain``, ``tau_aaf_s``, ``tau_fef_s`` as in
    Table 1; ``u_a`` the constant control signal; ``rate_per_s`` the actuator-fault ramp rate."""

    c1: float = P.TABLE1_C1
    c2: float = P.TABLE1_C2
    gain: float = P.TABLE1_SWITCHING_GAIN
    tau_aaf_s: float = P.TABLE1_AAF_TAU_S
    tau_fef_s: float = P.TABLE1_FEF_TAU_S
    u_a: float = P.TABLE1_CONTROL_SIGNAL
    rate_per_s: float = P.TABLE1_FAULT_RATE_PER_S
    mode: str = "multi-rate"
    extra: dict = field(default_factory=dict)

    def estimator(self, model):
        return SlidingModeFaultEstimator(
            model, c1=self.c1, c2=self.c2, switching=SignSwitching(self.gain),
            aaf=low_pass(self.tau_aaf_s, P.AAF_ORDER), fef=low_pass(self.tau_fef_s, P.FEF_ORDER), mode=self.mode,
            **self.extra,
        )


def run_hammerstein_case(case=None, duration_s=DURATION_S, plant=None):
    """Simulate the plant with the case's fault (default: Table 1) and run the estimator; returns an
    EstimationResult."""
    case = HammersteinCase() if case is None else case
    plant = HammersteinPlant() if plant is None else plant
    model = HammersteinModel.ideal(plant, 10.0)
    est = case.estimator(model)
    dt, m = est.step_s, est.substeps
    response = plant.simulate(duration_s, case.u_a, dt_s=dt, fault=actuator_fault(Ramp(case.rate_per_s)))
    return est.run(response.y, response.u[::m], fault=response.fault)


def ripple(result, window_s=600.0):
    """RMS of f_hat about its moving average over ``window_s``, in the second half of the run."""
    dt = result.t_s[1] - result.t_s[0]
    s = pd.Series(result.f_hat).rolling(max(int(window_s / dt), 1), center=True, min_periods=1).mean()
    half = result.t_s >= result.t_s[-1] / 2
    return rmse(result.f_hat[half], s.to_numpy()[half])


def _case_metrics(result, rate):
    m = error_metrics(result.t_s, result.fault, result.f_hat)
    f_end = float(result.fault[-1])
    m["relative_rmse"] = m["rmse"] / f_end
    m["relative_final_error"] = m["final_error"] / f_end
    m["ripple_rms"] = ripple(result)
    m["fault_rate_per_s"] = rate
    return m


def _compare(study_id, cases, duration_s, title):
    runs = {label: run_hammerstein_case(c, duration_s) for label, c in cases.items()}
    frames = []
    for label, r in runs.items():
        frames.append(pd.DataFrame({"case": label, "t_s": r.t_s, "fault": r.fault, "f_hat": r.f_hat, "e": r.e}))
    metrics = {label: _case_metrics(r, cases[label].rate_per_s) for label, r in runs.items()}
    best = min(metrics, key=lambda k: metrics[k]["rmse"])
    settings = {
        "title": title, "duration_s": duration_s, "base": f"Table 1 ({TABLE1_TEXT})",
        "cases": {k: _case_settings(c) for k, c in cases.items()}, "metric_window": "whole run",
    }
    return StudyResult(study_id, settings, {"cases": metrics, "lowest_rmse": best}, pd.concat(frames), runs)


def _case_settings(c):
    return {"c1": c.c1, "c2": c.c2, "M": c.gain, "tau_aaf_s": c.tau_aaf_s, "tau_fef_s": c.tau_fef_s,
            "u_a": c.u_a, "rate_per_s": c.rate_per_s, "mode": c.mode}


def _cases(levels, overrides):
    """Table 1 varied one factor at a time: {label: Table 1 with ``overrides(level)`` applied}."""
    base = HammersteinCase()
    return {label: replace(base, **overrides(level)) for label, level in levels.items()}


def _surface(cs):
    return {"c1": cs[0], "c2": cs[1]}


def _gain(g):
    return {"gain": g}


def _aaf(t):
    return {"tau_aaf_s": t}


def _fef(t):
    return {"tau_fef_s": t}


def fig9(duration_s=DURATION_S):
    return _compare("fig9", _cases(SURFACES, _surface), duration_s,
                    "Effect of the sliding surface S = c1 de/dt + c2 e")


def fig10(duration_s=DURATION_S):
    return _compare("fig10", _cases(GAINS, _gain), duration_s, "Effect of the switching gain M")


def fig11(duration_s=DURATION_S):
    return _compare("fig11", _cases(AAF_TAUS, _aaf), duration_s, "Effect of the anti-aliasing filter (Table 2)")


def fig12(duration_s=DURATION_S):
    return _compare("fig12", _cases(FEF_TAUS, _fef), duration_s,
                    "Effect of the fault estimation filter (Table 3)")


def fig13(duration_s=DURATION_S):
    cases = _cases(RATES, lambda r: {"rate_per_s": r})
    result = _compare("fig13", cases, duration_s, "Fault estimates for two fault rates")
    per_rate = {k: {key: result.metrics["cases"][k][key] for key in ("final_error", "mean_abs_error", "rmse")}
                for k in cases}
    metrics = {**per_rate, "paper_delta_f": dict(P.FIG13_DELTA_F), "details": result.metrics["cases"]}
    return replace(result, metrics=metrics)


def table4(duration_s=DURATION_S):
    """Sensitivity: for each factor, the spread (max - min) of the relative RMSE (RMSE / final fault size)
    over the factor's levels, the others at Table 1.  'sensitive' when the spread exceeds
    SENSITIVITY_THRESHOLD (10 % of the fault size)."""
    factors = {
        "parameter_settings": {**_cases(SURFACES, _surface), **_cases(GAINS, _gain)},
        "fault_rate": _cases({f"{r:g}": r for r in (0.2e-6, 0.5e-6, 1e-6, 2e-6)}, lambda r: {"rate_per_s": r}),
        "control_signal": _cases({f"u={u:g}": u for u in (0.1, 0.3, 0.5, 0.7)}, lambda u: {"u_a": u}),
        "aaf": _cases(AAF_TAUS, _aaf),
        "fef": _cases(FEF_TAUS, _fef),
    }
    paper = P.TABLE4_SENSITIVE
    metrics, frames, runs = {}, [], {}
    for name, cases in factors.items():
        rel = {}
        for label, c in cases.items():
            r = run_hammerstein_case(c, duration_s)
            runs[f"{name}:{label}"] = r
            rel[label] = float(rmse(r.fault, r.f_hat) / r.fault[-1])
            frames.append(pd.DataFrame({"factor": name, "level": label, "t_s": r.t_s, "fault": r.fault,
                                        "f_hat": r.f_hat}))
        spread = max(rel.values()) - min(rel.values())
        metrics[name] = {"relative_rmse": rel, "spread": spread,
                         "sensitive": bool(spread > SENSITIVITY_THRESHOLD), "paper_sensitive": paper[name]}
    settings = {"title": "Sensitivity of the SMO with the ideal discrete model", "duration_s": duration_s,
                "measure": "spread of RMSE/f_end over each factor's levels",
                "threshold": SENSITIVITY_THRESHOLD, "levels": {k: list(v) for k, v in factors.items()}}
    return StudyResult("table4", settings, metrics, pd.concat(frames), runs)


HAMMERSTEIN_STUDIES = {"fig9": fig9, "fig10": fig10, "fig11": fig11, "fig12": fig12, "fig13": fig13,
                       "table4": table4}


# ---------------------------------------------------------------------------------------------- headlines
@headline("fig9", "fig10", "fig11", "fig12")
def _cases_headline(m):
    return {k: round(v["rmse"], 7) for k, v in m["cases"].items()}


@headline("fig13")
def _fig13_headline(m):
    return {k: m[k] for k in ("f1", "f2")}


@headline("table4")
def _table4_headline(m):
    return {k: {"spread": round(v["spread"], 4), "sensitive": v["sensitive"]} for k, v in m.items()}
