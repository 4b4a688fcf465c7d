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


PAPER_MI = {"mi_accept": "always", "mi_hold_s": 0.0}  # every MI update kept, the last FE sample held


def test_smoke_olfes_tracks_fouling_and_guards_against_the_trap(coil_case):
    """The paper's MI (every update kept, last FE sample held), measured (30 days, MI 1 day / FE 3 days):
    guarded RMSE 0.0104, final 0.109 for 0.120; the unguarded scheme (later MI stages re-fit every rule)
    absorbs the fault: RMSE 0.026, final 0.075.  (On this compressed fault the first MI day already sees
    0.004 of fault.)"""
    model, (y, exog, truth) = coil_case
    sched = Schedule(DAY, 3 * DAY, "smoke")
    guarded = OnlineLearning(C.coil_estimator(copy.deepcopy(model)), sched, **PAPER_MI).run(y, exog, truth)
    unguarded = OnlineLearning(C.coil_estimator(copy.deepcopy(model)), sched, later_stages="all",
                               **PAPER_MI).run(y, exog, truth)
    assert guarded.rmse() < 0.012
    assert abs(guarded.f_hat[-1] - truth[-1]) < 0.015
    assert unguarded.rmse() > 1.5 * guarded.rmse()
    assert len(guarded.updates) == 8 and guarded.updates[0]["first"]
    assert all(u["accepted"] for u in guarded.updates + unguarded.updates)
    assert set(np.unique(guarded.stage)) == {"MI", "FE"}
    # f_hat is held through every MI stage
    mi = guarded.stage == "MI"
    starts = np.flatnonzero(np.diff(mi.astype(int)) == 1) + 1
    for s in starts:
        end = s + int(np.argmax(~mi[s:])) if (~mi[s:]).any() else len(mi)
        assert np.all(guarded.f_hat[s:end] == guarded.f_hat[s - 1])


def test_forward_check_judges_every_update_and_does_better_than_the_paper_scheme(coil_case):
    """Measured (the record above, the one-fold check on the last quarter of each MI day, the median
    f̂ of the FE stage's last day held): RMSE 0.0070 (0.0104 with the paper's MI); the first stage is kept
    (held-out free-run RMSE 0.0648 -> 0.0606 K), the other seven change it by less than the 1 % margin and
    are rejected.  On this record that is still worse than the same schedule without learning (0.0056) and
    than fault estimation alone (0.0045)."""
    model, (y, exog, truth) = coil_case
    r = OnlineLearning(C.coil_estimator(copy.deepcopy(model)), Schedule(DAY, 3 * DAY, "smoke"),
                       mi_accept="free-run").run(y, exog, truth)
    assert r.rmse() < 0.009
    assert len(r.updates) == 8 and r.updates[0]["accepted"]
    for u in r.updates:
        assert u["accept"] == "free-run" and u["holdout_samples"] == 2160
        assert u["accepted"] == (u["free_run_rmse_new"] < 0.99 * u["free_run_rmse_old"])
    assert not all(u["accepted"] for u in r.updates)


def test_default_two_fold_check_keeps_only_updates_both_halves_agree_on(coil_case):
    """The default check (``'two-fold'``) keeps an update only if the one learned from the first 3/4 of the
    MI day lowers the free-run error on the last quarter and the one learned from the last 3/4 lowers it
    on the first quarter.  Measured on the record above: the first stage, which the one-fold check keeps
    (last quarter 0.0648 -> 0.0606 K), makes the first quarter worse (0.0567 -> 0.0639 K) and is rejected,
    as are the other seven; RMSE 0.0056, the same as the schedule without learning, against 0.0070 with the
    one-fold check."""
    model, (y, exog, truth) = coil_case
    r = OnlineLearning(C.coil_estimator(copy.deepcopy(model)), Schedule(DAY, 3 * DAY, "smoke")).run(y, exog, truth)
    assert len(r.updates) == 8
    for u in r.updates:
        assert u["accept"] == "two-fold"
        forward = u["free_run_rmse_new"] < 0.99 * u["free_run_rmse_old"]
        if "free_run_rmse_new_first" in u:  # judged on the first quarter only after passing on the last
            assert forward
            assert u["accepted"] == (u["free_run_rmse_new_first"] < 0.99 * u["free_run_rmse_old_first"])
        else:
            assert not forward and not u["accepted"]
    first = r.updates[0]  # the case the two-fold check exists for: the last quarter alone would keep it
    assert first["free_run_rmse_new"] < 0.99 * first["free_run_rmse_old"] and not first["accepted"]
    assert first["free_run_rmse_new_first"] > first["free_run_rmse_old_first"]
    assert not any(u["accepted"] for u in r.updates)
    assert r.rmse() < 0.0065
    from incipient.learning.olfes import updates_text

    text = updates_text(r.updates)  # what estimate and monitor update print: nothing learned, and why
    assert text.startswith("8 MI stage(s): 0 update(s) kept, 8 rejected, the model left as it was (the first: ")
    assert (f"does not lower the free-run error on its first part: free-run RMSE "
            f"{first['free_run_rmse_old_first']:.4g} -> {first['free_run_rmse_new_first']:.4g})") in text
    assert updates_text([]) is None
    assert updates_text([{"accepted": True, "accept": "two-fold"}]) == (
        "1 MI stage(s): 1 update(s) kept (each lowered the free-run error on the stage's held-out part)")
    assert "unchecked" in updates_text([{"accepted": True}])


def test_two_fold_check_rejects_a_bias_that_the_last_quarter_confirms(coil_case):
    """The output reads 1.5 K high from the MI day's 6th hour on (a sensor fault starting within the
    day).  Learned from the first 18 h, the update takes up part of the bias, and the last 6 h, biased as
    well, confirm it: the one-fold check keeps it.  Learned from the last 18 h and judged on the clean
    first 6 h it is worse (measured: last quarter 1.46 -> 1.00 K, first quarter 0.073 -> 1.45 K), so the
    two-fold check rejects it and the model stays the one given."""
    model, (y, exog, truth) = coil_case
    n, day = 2 * 8640, 8640
    y = y[:n].copy()
    y[day // 4 : day] += 1.5
    R0 = model.R_.copy()
    sched = Schedule(DAY, DAY, "1,1")
    one = OnlineLearning(C.coil_estimator(model), sched, mi_accept="free-run").run(y, exog[:n], truth[:n])
    assert one.updates[0]["accepted"] and not np.array_equal(one.model.R_, R0)
    two = OnlineLearning(C.coil_estimator(model), sched).run(y, exog[:n], truth[:n])
    (u,) = two.updates
    assert u["free_run_rmse_new"] < 0.99 * u["free_run_rmse_old"]  # the last quarter alone would keep it
    assert u["accepted"] is False and "first part" in u["reason"]
    assert u["free_run_rmse_new_first"] > u["free_run_rmse_old_first"]
    assert two.model is model and np.array_equal(model.R_, R0)


def test_mi_update_that_would_worsen_the_model_is_rejected(coil_case):
    """An MI day whose learning part is corrupted (the output read 1.5 K high for its first 18 h, a sensor
    fault) would teach the model a bias: the candidate free-runs worse on the clean held-out last 6 h, so
    the update is rejected, the model is the one given, and the rejection is in ``updates``.  The paper's
    MI (every update kept) learns it."""
    model, (y, exog, truth) = coil_case
    n, day = 2 * 8640, 8640
    y = y[:n].copy()
    y[: day - day // 4] += 1.5
    R0 = model.R_.copy()
    sched = Schedule(DAY, DAY, "1,1")
    checked = OnlineLearning(C.coil_estimator(model), sched).run(y, exog[:n], truth[:n])
    (u,) = checked.updates
    assert u["accepted"] is False and "free-run" in u["reason"]
    assert u["free_run_rmse_new"] > u["free_run_rmse_old"]
    assert checked.model is model and np.array_equal(model.R_, R0)
    paper = OnlineLearning(C.coil_estimator(model), sched, **PAPER_MI).run(y, exog[:n], truth[:n])
    assert paper.updates[0]["accepted"] and not np.array_equal(paper.model.R_, R0)
    assert np.array_equal(model.R_, R0)  # nothing given to the scheme is changed


def test_held_value_is_the_median_of_the_last_fe_day_not_a_spike(coil_case):
    """A 2 K output transient over the last 2 h of an FE stage swings f̂ from about +0.013 to -0.011 at the
    stage's end (measured); the value held through the next MI day is the median of the FE stage's last day
    (0.0075, against 0.0078 without the transient), not that last sample, which the paper's scheme holds."""
    model, (y, exog, truth) = coil_case
    n, day = 4 * 8640, 8640
    end = 3 * day  # MI [0, 1 d), FE [1 d, 3 d), MI [3 d, 4 d)
    spiked = y[:n].copy()
    spiked[end - 720 : end] += 2.0
    sched = Schedule(DAY, 2 * DAY, "1,2")
    runs = {name: OnlineLearning(C.coil_estimator(model), sched, learn=False, **kw).run(yy, exog[:n], truth[:n])
            for name, yy, kw in (("clean", y[:n], {}), ("spiked", spiked, {}), ("paper", spiked, PAPER_MI))}
    s, c, p = runs["spiked"], runs["clean"], runs["paper"]
    assert s.stage[end - 1] == "FE" and s.stage[end] == "MI"
    assert abs(s.f_hat[end - 1] - c.f_hat[end - 1]) > 0.015  # the transient reaches the stage's last sample
    assert np.all(s.f_hat[end:] == np.median(s.f_hat[end - day : end]))  # held: the median of the last day
    assert abs(s.f_hat[end] - c.f_hat[end]) < 0.001
    assert np.all(p.f_hat[end:] == p.f_hat[end - 1])  # the paper's scheme carries the transient through MI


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
    with pytest.raises(ValueError, match="mi_accept"):
        OnlineLearning(C.coil_estimator(model), mi_accept="never")
    with pytest.raises(ValueError, match="mi_holdout_fraction"):
        OnlineLearning(C.coil_estimator(model), mi_holdout_fraction=1.0)
    with pytest.raises(ValueError, match="mi_hold_s"):
        OnlineLearning(C.coil_estimator(model), mi_hold_s=-1.0)
    with pytest.raises(ValueError, match=r"the schedule's mi_s \(5 s\) is shorter than one sample of the model \(10 s\)"):
        OnlineLearning(C.coil_estimator(model), Schedule(5.0, 7 * DAY))
    est = C.coil_estimator(model)
    y, exog = np.full(100, 20.0), np.full((100, 2), 0.5)
    with pytest.raises(ValueError, match=r"exog must have shape \(N, 2\).*got shape \(2, 100\) \(transposed\?"):
        OnlineLearning(est, None).run(y, exog.T)  # reshaped, it had interleaved the columns silently
    with pytest.raises(ValueError, match=r"exog must have shape \(N, 2\).*got shape \(2, 100\) \(transposed\?"):
        est.run(y, exog.T)
    bad = exog.copy()
    bad[40, 1] = np.nan
    with pytest.raises(ValueError, match=r"exog must be finite; non-finite value nan at row 40, column '[^']+'"):
        est.run(y, bad)
    with pytest.raises(ValueError, match=r"exog0 must hold one value per input"):
        est.initial_state(20.0, exog[0, :1])  # one value had been copied into both inputs' slots
    with pytest.raises(ValueError, match=r"exog must have one row per value of y \(100\), got 99"):
        OnlineLearning(est, None).run(y, exog[:99])
    with pytest.raises(ValueError, match="single-rate"):
        OnlineLearning(C.coil_estimator(model, mode="multi-rate", fine_step_s=1.0)).run(np.zeros(100) + 20,
                                                                                           np.ones((100, 2)) * 0.5)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured with the two-fold MI check (defaults): Model A's OLFES RMSE is "
                   "0.0062 / 0.0063 / 0.0062 (once-only / weekly / two-week), the off-line model's to the last digit on "
                   "every schedule (every MI update of Model A rejected): it does not beat it.  The one-fold check made "
                   "weekly 2.5 % lower; the paper's MI (every update kept) gave 0.0120 / 0.0122 / 0.0120 "
                   "(REPRODUCTION.md, Table 6)")
def test_table6_full_olfes_beats_offline():
    from incipient.experiments.coil import table6

    t6 = table6(smoke=False)
    m = t6.metrics
    for key in ("once_only", "weekly", "two_week"):
        assert m[f"rmse_{key}"] < m[f"rmse_offline_{key}"]
    assert m["runs"]["A:unguarded:weekly"]["rmse"] > 2 * m["rmse_weekly"]


@pytest.mark.slow
def test_table6_full_olfes_does_no_harm():
    """Measured (defaults): Model A OLFES 0.0062 / 0.0063 / 0.0062 against off-line 0.0062 / 0.0063 / 0.0062;
    Model B 0.0460 / 0.0456 / 0.0456 against 0.0520 / 0.0516 / 0.0516; unguarded weekly, Model A 0.061."""
    from incipient.experiments.coil import table6

    runs = table6(smoke=False).metrics["runs"]
    for sched in TABLE5_SCHEDULES:
        assert runs[f"A:olfes:{sched}"]["rmse"] <= 1.01 * runs[f"A:offline:{sched}"]["rmse"]
        assert runs[f"B:olfes:{sched}"]["rmse"] < 0.92 * runs[f"B:offline:{sched}"]["rmse"]
    assert runs["A:unguarded:weekly"]["rmse"] > 5 * runs["A:olfes:weekly"]["rmse"]


def test_state_file_without_the_new_entries_resumes_with_the_policy_it_was_started_with(coil_case, tmp_path):
    """A monitor state file written before ``fe_recent`` and the MI check existed (no such entry, no such
    policy keys, ``held`` the last FE sample) loads with the paper's MI and resumes bit for bit; a file of
    this version keeps ``fe_recent`` and its shape is checked."""
    import json

    from incipient.monitor import MonitorSpec
    from incipient.monitor.state import MonitorState
    from incipient.monitor.store import StateFileError, load_unit, save_unit

    model, (y, exog, truth) = coil_case
    n, k = 4 * 8640, 8640 + 5000  # k: inside the first FE stage
    ol = OnlineLearning(C.coil_estimator(model), Schedule(DAY, 2 * DAY), **PAPER_MI)
    es0 = ol.estimator.initial_state(y[0], exog[0], 0.0)
    whole, *_ = ol.update(y[:n], exog[:n], es0, ol.initial_state())
    first, es, ls, _ = ol.update(y[:k], exog[:k], es0, ol.initial_state())
    state = MonitorState(es, ls, k * 10.0, np.r_[y[k - 1], exog[k - 1]], float(first["f_hat"][-1]), k)
    p = save_unit(tmp_path / "new.state", MonitorSpec(ol), state)
    with np.load(p, allow_pickle=False) as f:
        entries = {name: f[name] for name in f.files}
    assert np.array_equal(load_unit(p).state.learning.fe_recent, ls.fe_recent) and ls.fe_recent.shape == (1,)
    spec_d, meta = json.loads(str(entries["spec"])), json.loads(str(entries["state"]))
    for key in ("mi_accept", "mi_holdout_fraction", "mi_accept_margin", "mi_hold_s"):
        del spec_d["learning"][key]
    meta["held"] = float(first["f_hat"][-1])  # what the earlier version kept in FE
    old = {**{name: v for name, v in entries.items() if name != "fe_recent"},
           "spec": np.array(json.dumps(spec_d)), "state": np.array(json.dumps(meta))}
    np.savez(tmp_path / "old.npz", **old)
    unit = load_unit(tmp_path / "old.npz")
    lo = unit.spec.learning
    assert lo.mi_accept == "always" and lo.mi_hold_s == 0.0
    rest, *_ = lo.update(y[k:n], exog[k:n], unit.state.estimator, unit.state.learning)
    assert np.array_equal(np.r_[first["f_hat"], rest["f_hat"]], whole["f_hat"])
    np.savez(tmp_path / "bad.npz", **{**entries, "fe_recent": np.zeros(3)})
    with pytest.raises(StateFileError, match="'fe_recent' has shape"):
        load_unit(tmp_path / "bad.npz")


def test_an_mi_stage_learns_the_output_without_a_held_sensor_fault(coil_case):
    """A fault on the output (a sensor offset b, estimated exactly): the MI stage's data are the output
    without it, so the update leaves the model's prediction where it was; before, the stage learned the
    offset into the model (0.049 K of a 0.8 K offset in the first stage, the trust region's share)."""
    model, (y, exog, _) = coil_case
    est = C.coil_estimator(copy.deepcopy(model), fault_channel="output", fault_gain=1.0, injection_gain=1.0)
    learning = OnlineLearning(est, Schedule(DAY, DAY, "test"), mi_accept="always")
    n, b = 8640, 0.8
    clean = {name: exog[:n, i] for i, name in enumerate(model.input_names)} | {model.output: y[:n]}
    before = model.predict(clean, "one-step")
    for first in (True, False):
        updated, info = learning._identify(model, y[:n] + b, exog[:n], b, first=first, start_s=0.0)
        assert info["accepted"] and (info["rules_updated"] > 0 or not first)  # later: only novel rules change
        assert abs(float(np.mean(updated.predict(clean, "one-step") - before))) < 0.005, first
