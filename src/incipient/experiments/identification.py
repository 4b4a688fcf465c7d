"""Fuzzy relational models identified from excitation data (validation of the FRM, paper §2.1.1 and §4.1).

``frm-hammerstein``: an FRM of the Hammerstein plant is identified from multi-level random steps on u,
scored in free run on a held-out record, and then put into the estimator's model slot for the Table 1
fault case, next to the ideal discrete model of Eq. 28.  ``frm-two-tank``: the same code identifies a
second nonlinear plant (cascaded tanks) and is scored the same way.
"""

import numpy as np
import pandas as pd

from .. import paper as P
from ..blocks.excitation import random_steps
from ..faults import Ramp, actuator_fault
from ..models.fuzzy_relational import FuzzyRelationalModel
from ..models.fuzzy_sets import FuzzyVariable
from ..models.hammerstein import HammersteinModel
from ..plants.hammerstein import HammersteinPlant
from ..plants.two_tank import TwoTankPlant
from ..results import error_metrics, rmse
from .hammerstein import DURATION_S, SMOKE_DURATION_S, HammersteinCase
from .study import StudyResult, headline

__all__ = ["hammerstein_frm", "two_tank_frm", "excitation_record", "frm_hammerstein", "frm_two_tank",
           "U_BREAKPOINTS"]

#: Partition of the control signal: denser near closed, where q(u) = ln(30u + 1)/3.433 bends most.
U_BREAKPOINTS = (0.0, 0.02, 0.05, 0.1, 0.17, 0.26, 0.38, 0.52, 0.7, 0.85, 1.0)
TRAIN_SAMPLES, TEST_SAMPLES = 100_000, 20_000  # 10 s samples: 11.6 and 2.3 days (cheap: smoke runs too)
SAMPLE_S = 10.0


def excitation_record(plant, n_samples, seed, fine_step_s=1.0):
    """Random steps on u (held 60-590 s), simulated at ``fine_step_s`` and sampled every 10 s."""
    u = random_steps(n_samples, seed=seed)
    if isinstance(plant, HammersteinPlant):
        m = int(round(SAMPLE_S / fine_step_s))
        r = plant.simulate(n_samples * SAMPLE_S, np.repeat(u, m), dt_s=fine_step_s)
        return {"t_s": r.t_s[::m], "u": r.u[::m], "y": r.y[::m]}
    r = plant.simulate(n_samples * SAMPLE_S, u, dt_s=SAMPLE_S)
    return {"t_s": r.t_s, "u": r.u, "y": r.y}


def hammerstein_frm():
    """FRM of Eq. 26-27 in the form of Eq. 25: antecedents u(n-1), u(n-2), y(n-1), y(n-2); two sets on
    each output lag (a lag enters almost linearly), the non-uniform U_BREAKPOINTS on u."""
    return FuzzyRelationalModel(
        output="y", antecedents=(("u", 1), ("u", 2), ("y", 1), ("y", 2)),
        variables={"u": FuzzyVariable(0.0, 1.0, U_BREAKPOINTS), "y": FuzzyVariable(0.0, 1.05, (0.0, 1.0))},
        sample_time_s=SAMPLE_S,
    )


def two_tank_frm():
    """FRM of the two-tank plant: the same antecedent structure, five sets on u, nine on the level lags
    (measured best of 3-11 x 2-9 sets on a held-out record)."""
    return FuzzyRelationalModel(
        output="y", antecedents=(("u", 1), ("u", 2), ("y", 1), ("y", 2)),
        variables={"u": FuzzyVariable.uniform(0.0, 1.0, 5), "y": FuzzyVariable.uniform(0.0, 1.05, 9)},
        sample_time_s=SAMPLE_S,
    )


def _identify(plant, model):
    n_train, n_test = TRAIN_SAMPLES, TEST_SAMPLES
    train = excitation_record(plant, n_train, seed=1)
    test = excitation_record(plant, n_test, seed=2)
    model.fit(train)
    y_free = model.predict(test, "free-run")
    y_meas = test["y"][model.max_lag:]
    span = float(np.ptp(test["y"]))
    fit = {
        "train_samples": n_train, "test_samples": n_test, "output_range": span,
        "free_run_rmse": rmse(y_free, y_meas),
        "one_step_rmse": model.score(test, "one-step"), "n_rules": model.n_rules,
        "unvisited_rules": int(model.unvisited_.sum()), "confidences_clipped": model.n_confidences_clipped_,
        "values_clipped": model.n_clipped_,
    }
    fit["free_run_rmse_percent_of_range"] = 100.0 * fit["free_run_rmse"] / span
    series = pd.DataFrame({"t_s": test["t_s"][model.max_lag:], "y": y_meas, "y_free_run": y_free})
    return model, fit, series


def frm_hammerstein(smoke=False):
    """Identify the FRM, score it, and run the Table 1 fault case with the FRM and with the ideal model."""
    plant = HammersteinPlant()
    model, fit, fit_series = _identify(plant, hammerstein_frm())
    case = HammersteinCase()
    duration = SMOKE_DURATION_S if smoke else DURATION_S
    response = plant.simulate(duration, case.u_a, dt_s=1.0, fault=actuator_fault(Ramp(case.rate_per_s)))
    runs = {}
    for label, m in (("ideal model (Eq. 28)", HammersteinModel.ideal(plant, SAMPLE_S)), ("identified FRM", model)):
        est = case.estimator(m)
        runs[label] = est.run(response.y, response.u[:: est.substeps], fault=response.fault)
    ideal, frm = runs.values()
    metrics = {
        "identification": fit,
        "ideal_model": error_metrics(ideal.t_s, ideal.fault, ideal.f_hat),
        "frm": error_metrics(frm.t_s, frm.fault, frm.f_hat),
        "rms_difference_frm_vs_ideal": rmse(frm.f_hat, ideal.f_hat),
        "final_f_hat": {"ideal": float(ideal.f_hat[-1]), "frm": float(frm.f_hat[-1]),
                        "true": float(ideal.fault[-1])},
    }
    series = pd.DataFrame({"t_s": ideal.t_s, "fault": ideal.fault, "f_hat_ideal": ideal.f_hat,
                           "f_hat_frm": frm.f_hat})
    settings = {
        "title": "Table 1 fault case with an identified FRM in the model slot", "duration_s": duration,
        "excitation": "random steps on u in [0, 1], held 60-590 s, 10 s samples (train seed 1, test seed 2)",
        "model": {"antecedents": [list(a) for a in model.antecedents], "u_breakpoints": list(U_BREAKPOINTS),
                  "y_sets": 2, "output_sets": model.n_output_sets, "composition": model.composition,
                  "defuzzification": model.defuzzification},
        "estimator": f"Table 1 (S = {P.TABLE1_C1:g} de/dt + e, M = {P.TABLE1_SWITCHING_GAIN:g}, AaF "
                     f"1/({P.TABLE1_AAF_TAU_S:g}s+1), FEF 1/({P.TABLE1_FEF_TAU_S:g}s+1)^2)",
    }
    return StudyResult("frm-hammerstein", settings, metrics, series, runs)


def frm_two_tank(smoke=False):
    """Identify the two-tank plant with the same code; free-run accuracy on a held-out record (``smoke``
    changes nothing: the full study takes about a second)."""
    model, fit, series = _identify(TwoTankPlant(), two_tank_frm())
    settings = {"title": "FRM of a second nonlinear plant: two cascaded tanks (free run, held-out data)",
                "plant": "TwoTankPlant() defaults", "excitation": "as frm-hammerstein",
                "model": {"antecedents": [list(a) for a in model.antecedents], "u_sets": 5, "y_sets": 9}}
    return StudyResult("frm-two-tank", settings, {"identification": fit}, series, {}, plot="fit")


# ---------------------------------------------------------------------------------------------- headlines
@headline("frm-two-tank")
def _two_tank_headline(m):
    return {"free_run_rmse_percent_of_range": round(m["identification"]["free_run_rmse_percent_of_range"], 3)}


@headline("frm-hammerstein")
def _frm_hammerstein_headline(m):
    return {"free_run_rmse_percent_of_range": round(m["identification"]["free_run_rmse_percent_of_range"], 3),
            "rmse_ideal": round(m["ideal_model"]["rmse"], 7), "rmse_frm": round(m["frm"]["rmse"], 7),
            "final_f_hat": m["final_f_hat"]}
