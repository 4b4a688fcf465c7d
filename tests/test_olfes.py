import copy

import numpy as np
import pytest

from incipient.learning import TABLE5_SCHEDULES, OnlineLearning, Schedule
from incipient.presets import coil as C
from incipient.units import DAY_S as DAY


@pytest.fixture(scope="module")
def coil_case():
    """The off-line coil model and a 30-day record whose fouling grows a year's 12 % (smoke size)."""
    model = C.train_coil_model()
    sub, rec = C.fouling_record("D1", 30, 0.12 * 365 / 30)
    return model, C.model_inputs(rec, sub.design)


def test_schedule_stages():
    st = TABLE5_SCHEDULES["weekly"].stages(20 * DAY, 10.0)
    d = 8640
    assert st == [("MI", 0, d), ("FE", d, 8 * d), ("MI", 8 * d, 9 * d), ("FE", 9 * d, 16 * d),
                  ("MI", 16 * d, 17 * d), ("FE", 17 * d, 20 * d)]
    assert TABLE5_SCHEDULES["once-only"].stages(5 * DAY, 10.0) == [("MI", 0, d), ("FE", d, 5 * d)]
    with pytest.raises(ValueError, match="fe_s"):
        Schedule(DAY, -1.0)


def test_coil_model_is_eq25_and_fits(coil_case):
    model, _ = coil_case
    assert [a for a in model.antecedents] == [("u", 1), ("m_air", 1), ("t_ao", 1), ("t_ao", 2)]
    assert model.variables["t_ao"].n_sets == 5 and model.n_output_sets == 2
    assert np.all((model.R_ >= 0) & (model.R_ <= 1))


def test_smoke_olfes_tracks_fouling_and_guards_against_the_trap(coil_case):
    """Measured (30 days, MI 1 day / FE 3 days): guarded RMSE 0.0104, final 0.109 for 0.120; the unguarded
    scheme (later MI stages re-fit every rule) absorbs the fault: RMSE 0.026, final 0.075.  (On this
    compressed fault the first MI day already sees 0.004 of fault; over two years OLFES beats the
    off-line model, REPRODUCTION.md.)"""
    model, (y, exog, truth) = coil_case
    sched = Schedule(DAY, 3 * DAY, "smoke")
    guarded = OnlineLearning(C.coil_estimator(copy.deepcopy(model)), sched).run(y, exog, truth)
    unguarded = OnlineLearning(C.coil_estimator(copy.deepcopy(model)), sched, later_stages="all").run(y, exog, truth)
    assert guarded.rmse() < 0.012
    assert abs(guarded.f_hat[-1] - truth[-1]) < 0.015
    assert unguarded.rmse() > 1.5 * guarded.rmse()
    assert len(guarded.updates) == 8 and guarded.updates[0]["first"]
    assert set(np.unique(guarded.stage)) == {"MI", "FE"}
    # f_hat is held through every MI stage
    mi = guarded.stage == "MI"
    starts = np.flatnonzero(np.diff(mi.astype(int)) == 1) + 1
    for s in starts:
        end = s + int(np.argmax(~mi[s:])) if (~mi[s:]).any() else len(mi)
        assert np.all(guarded.f_hat[s:end] == guarded.f_hat[s - 1])


def test_offline_run_equals_estimator_run(coil_case):
    model, (y, exog, truth) = coil_case
    n = 30_000
    ol = OnlineLearning(C.coil_estimator(model), TABLE5_SCHEDULES["weekly"], learn=False).run(y[:n], exog[:n], truth[:n])
    direct = C.coil_estimator(model).run(y[:n], exog[:n], fault=truth[:n])
    fe = ol.stage == "FE"
    np.testing.assert_allclose(ol.f_hat[fe], direct.f_hat[fe], rtol=0, atol=1e-12)


def test_actuator_fault_through_u(coil_case):
    from incipient.faults import Ramp
    from incipient.plants.coil import ActuatorFault, CoilFaults, CoolingCoilSubsystem

    model, _ = coil_case
    sub = CoolingCoilSubsystem("D1")
    rec = sub.simulate(20 * DAY, faults=CoilFaults(actuator=ActuatorFault(offset=Ramp(0.1 / (20 * DAY)))), seed=5)
    y, exog, _ = C.model_inputs(rec, sub.design)
    truth = rec["fault_actuator_offset"]
    r = C.actuator_estimator(model).run(y, exog, fault=truth)
    assert np.sqrt(np.mean((r.f_hat - truth) ** 2)) < 0.01  # measured 0.0031 (a year at 0.1 / year: 0.0018)
    assert abs(r.f_hat[-1] - truth[-1]) < 0.015


def test_bad_olfes_settings(coil_case):
    model, _ = coil_case
    with pytest.raises(ValueError, match="later_stages"):
        OnlineLearning(C.coil_estimator(model), later_stages="some")
    with pytest.raises(ValueError, match="single-rate"):
        OnlineLearning(C.coil_estimator(model, mode="multi-rate", fine_step_s=1.0)).run(np.zeros(100) + 20,
                                                                                           np.ones((100, 2)) * 0.5)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured: on the fouling record of seed 5, Model A's OLFES RMSE is "
                   "0.0120 / 0.0122 / 0.0120 (once-only / weekly / two-week) against 0.0062 off-line; on other seeds "
                   "it is better or equal (seed 2: 0.0063 against 0.0063).  On-line learning can make Model A worse: "
                   "the guards do not yet ensure it does no harm (REPRODUCTION.md, Table 6)")
def test_table6_full_olfes_beats_offline():
    from incipient.experiments.coil import table6

    t6 = table6(smoke=False)
    m = t6.metrics
    for key in ("once_only", "weekly", "two_week"):
        assert m[f"rmse_{key}"] < m[f"rmse_offline_{key}"]
    assert m["runs"]["A:unguarded:weekly"]["rmse"] > 2 * m["rmse_weekly"]
