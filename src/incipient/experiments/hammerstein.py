"""The §4.1 parameter studies on the Hammerstein benchmark (Fig. 9-13, Tables 1-4).

Every study runs the plant of Eq. 26-27 with an incipient actuator fault (a ramp, rate in fault units per
second, NOTES.md reading) and the sliding-mode estimator of Fig. 4 with the ideal discrete model of Eq. 28
in its model slot; the base case is Table 1.  The paper does not list the four sliding surfaces of Fig. 9
or the four gains of Fig. 10: ours are chosen so that Table 1's setting is the second surface (S2) and the
third gain (M3), the labels the paper calls best, and the others bracket it (see REPRODUCTION.md).
"""

from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from ..blocks.filters import low_pass
from ..faults import Ramp, actuator_fault
from ..models.hammerstein import HammersteinModel
from ..observers.sliding_mode import SignSwitching, SlidingModeFaultEstimator
from ..plants.hammerstein import HammersteinPlant
from ..results import error_metrics
from .study import StudyResult

__all__ = ["HammersteinCase", "run_hammerstein_case", "HAMMERSTEIN_STUDIES", "SURFACES", "GAINS"]

DURATION_S = 10_000.0  # §4.1: "the simulation time is 10,000 s"
SMOKE_DURATION_S = 2_000.0
SURFACES = {"S1": (50.0, 1.0), "S2": (500.0, 1.0), "S3": (2000.0, 1.0), "S4": (5.0, 1.0)}
GAINS = {"M1": 0.1, "M2": 0.2, "M3": 0.5, "M4": 1.0}
AAF_TAUS = {"AaF1": 400.0, "AaF2": 300.0, "AaF3": 200.0, "AaF4": 100.0}  # Table 2
FEF_TAUS = {"FEF1": 1200.0, "FEF2": 2400.0, "FEF3": 3600.0, "FEF4": 6000.0}  # Table 3
RATES = {"f1": 1e-6, "f2": 0.2e-6}  # Fig. 13
SENSITIVITY_THRESHOLD = 0.10


@dataclass(frozen=True)
class HammersteinCase:
    """One run: Table 1 unless overridden.  ``c1``, ``c2``, ``gain``, ``tau_aaf_s``, ``tau_fef_s`` as in
    Table 1; ``u_a`` the constant control signal; ``rate_per_s`` the actuator-fault ramp rate."""

    c1: float = 500.0
    c2: float = 1.0
    gain: float = 0.5
    tau_aaf_s: float = 200.0
    tau_fef_s: float = 3600.0
    u_a: float = 0.3
    rate_per_s: float = 1e-6
    mode: str = "multi-rate"
    extra: dict = field(default_factory=dict)

    def estimator(self, model):
        return SlidingModeFaultEstimator(
            model, c1=self.c1, c2=self.c2, switching=SignSwitching(self.gain),
            aaf=low_pass(self.tau_aaf_s, 1), fef=low_pass(self.tau_fef_s, 2), mode=self.mode, **self.extra,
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
    return float(np.sqrt(np.mean((result.f_hat - s.to_numpy())[half] ** 2)))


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
        "title": title, "duration_s": duration_s, "base": "Table 1 (u_a=0.3, S=500de/dt+e, M=0.5, "
        "AaF 1/(200s+1), FEF 1/(3600s+1)^2, rate 1e-6 /s)",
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
    paper = {"f1": 5.8589e-4, "f2": 5.8872e-5}
    metrics = {**per_rate, "paper_delta_f": paper, "details": result.metrics["cases"]}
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
    paper = {"parameter_settings": False, "fault_rate": False, "control_signal": True, "aaf": True, "fef": True}
    metrics, frames, runs = {}, [], {}
    for name, cases in factors.items():
        rel = {}
        for label, c in cases.items():
            r = run_hammerstein_case(c, duration_s)
            runs[f"{name}:{label}"] = r
            rel[label] = float(np.sqrt(np.mean((r.fault - r.f_hat) ** 2)) / r.fault[-1])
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
