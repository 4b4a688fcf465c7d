"""Trust machinery: the estimator's hold gate, local gains and the fit-time channel check, validity, the
reachable range and saturation flag, free-run refinement, training segments, the ARX yardstick and the band
calibrated on fault-free data (checked on an independent fault-free twin)."""

import warnings

import numpy as np
import pytest

from incipient import HammersteinModel, HammersteinPlant, HysteresisRelay, Ramp, SlidingModeFaultEstimator
from incipient import actuator_fault
from incipient.models.arx import LinearARX
from incipient.models.free_run import free_run_rmse, refine_free_run
from incipient.presets import coil as C
from incipient.trust import (
    FaultChannelError, ValidityRule, calibrate_band, check_fault_channel, reachable_range, saturation_report,
)
from incipient.trust.fitting import FitOptions, fit_for_estimation, run_on_record, split_segments
from incipient.trust.validity import Condition, record_validity


def _coil_data(days, seed):
    sub, rec = C.training_record(days=days, seed=seed)
    y, exog, _ = C.model_inputs(rec, sub.design)
    return {"u": exog[:, 0], "m_air": exog[:, 1], "t_ao": y}


@pytest.fixture(scope="module")
def coil_train():
    return _coil_data(5, 3)


@pytest.fixture(scope="module")
def coil_model(coil_train):
    return C.coil_frm().fit(coil_train)


def _single_rate(model, **kw):
    return C.coil_estimator(model, mode="single-rate", **kw)


# ---------------------------------------------------------------- the hold gate of the estimator kernel
def test_gate_all_true_is_bit_identical_and_false_holds_the_estimate():
    plant = HammersteinPlant()
    est = SlidingModeFaultEstimator(HammersteinModel.ideal(plant, 10.0))
    r = plant.simulate(4000.0, 0.3, dt_s=est.step_s, fault=actuator_fault(Ramp(2e-5)))
    u = r.u[:: est.substeps].reshape(-1, 1)
    s0 = est.initial_state(r.y[0], u[0])
    plain, _ = est.update(r.y, u, s0)
    gate = np.ones(u.shape[0], dtype=bool)
    gated, _ = est.update(r.y, u, s0, gate)
    for k in plain:
        assert np.array_equal(plain[k], gated[k])
    gate[150:250] = False
    held, _ = est.update(r.y, u, s0, gate)
    m = est.substeps
    stretch = held["f_hat"][150 * m: 250 * m]
    assert np.ptp(stretch) < 1e-6 * max(1e-12, np.ptp(plain["f_hat"]))
    assert np.all(held["nu"][150 * m: 250 * m] == held["nu"][150 * m - 1])
    assert np.array_equal(held["f_hat"][: 150 * m], plain["f_hat"][: 150 * m])
    assert not np.allclose(held["f_hat"][250 * m:], plain["f_hat"][250 * m:])  # it held, then moved on
    with pytest.raises(ValueError, match="gate must have one value per model sample"):
        est.update(r.y, u, s0, gate[:-1])


def _random_walk_frm(run_off_above=None):
    """An FRM of y(k) = y(k-1) on y, u in [0, 1] (two sets each; the consequent universe [-1, 2]); with
    ``run_off_above``, the rules at y's upper set output the universe's top, 2 (a model that runs off)."""
    from incipient.models import FuzzyRelationalModel
    from incipient.models.fuzzy_sets import FuzzyVariable

    v = {"u": FuzzyVariable(0.0, 1.0, (0.0, 1.0)), "y": FuzzyVariable(0.0, 1.0, (0.0, 1.0))}
    m = FuzzyRelationalModel("y", (("u", 1), ("y", 1)), v, sample_time_s=10.0)
    rng = np.random.default_rng(0)
    m.fit({"u": rng.uniform(0, 1, 400), "y": rng.uniform(0, 1, 400)})
    top = 1.0 if run_off_above else 2.0 / 3.0  # normalised consequent: -1 + 3 w_top
    theta = np.array([[2 / 3, 1 / 3], [1 - top, top], [2 / 3, 1 / 3], [1 - top, top]])  # rules (u, y): y fastest
    return m.set_confidences(theta)


def test_a_model_that_runs_off_its_output_range_holds_the_estimate_and_is_re_anchored():
    """A model whose free run leaves the output's range far behind (rules at the consequent universe's end,
    as a closed-loop fit can give) is held there, not integrated, and its output lags take the measurement;
    the same model where it stays in range runs as before.  In the monitor those samples are not valid."""
    from incipient.monitor import FaultMonitor, MonitorSpec, MonitorWarning
    from incipient.learning import OnlineLearning

    est_ok = SlidingModeFaultEstimator(_random_walk_frm(), mode="single-rate", fine_step_s=10.0)
    est_off = SlidingModeFaultEstimator(_random_walk_frm(True), mode="single-rate", fine_step_s=10.0)
    n = 500
    y = np.full(n, 0.8)
    u = np.full((n, 1), 0.5)
    s_ok = est_ok.initial_state(0.8, u[0])
    out_ok, _ = est_ok.update(y, u, s_ok)
    assert not out_ok["run_off"].any()
    s_off = est_off.initial_state(0.8, u[0])
    out, s_end = est_off.update(y, u, s_off)
    assert out["run_off"].all() and (out["y_hat"] > 1.25).all()
    assert np.all(out["f_hat"] == 0.0)  # held from the start: nothing integrated
    assert np.all(s_end.model[:, -1] == 0.8)  # re-anchored on the measurement
    # the batch results say it too (per fine step, per model sample), not only the monitor
    assert est_off.run(y, u).run_off.all() and not est_ok.run(y, u).run_off.any()
    ran = OnlineLearning(est_off, None).run(y, u)
    assert ran.run_off.shape == (n,) and ran.run_off.all()
    assert not OnlineLearning(est_ok, None).run(y, u).run_off.any()
    spec = MonitorSpec(OnlineLearning(est_off, None))
    mon = FaultMonitor(spec)
    with pytest.warns(MonitorWarning, match=r"the model's output ran off far outside the range \[0, 1\] of 'y' \(by "
                                            r"more than a quarter of it\) on some samples"):
        r, _ = mon.update({"t_s": np.arange(n) * 10.0, "y": y, "u": u[:, 0]}, mon.start())
    assert not r.valid.any()
    # where: one stretch over every sample, which estimate and monitor update print
    assert r.run_offs == [{"t_s": 0.0, "t_last_s": 10.0 * (n - 1), "samples": n}]
    from incipient.cli import _run_off_line
    from incipient.monitor.core import _stretches

    assert _run_off_line(r.run_offs, lambda t: f"{t:g} s") == (f"  the model ran off on {n} sample(s) in 1 "
                                                               f"stretch(es), f_hat held there: the first from 0 s "
                                                               f"to {10 * (n - 1)} s")
    two = _stretches(np.arange(8) * 10.0, np.array([0, 1, 1, 0, 0, 1, 1, 1], bool))
    assert two == [{"t_s": 10.0, "t_last_s": 20.0, "samples": 2}, {"t_s": 50.0, "t_last_s": 70.0, "samples": 3}]
    assert "the longest (3 samples) from 50 s" in _run_off_line(two, lambda t: f"{t:g} s")


def test_valid_samples_beyond_the_range_the_fit_saw_are_said_once_per_column():
    """The fit keeps each model column's range over its fault-free data; valid samples beyond it (by more than
    2 % of the declared range) are said, once per column and update, not refused (a fault can take the plant
    there); within the margin nothing is said."""
    from incipient.learning import OnlineLearning
    from incipient.monitor import FaultMonitor, MonitorSpec, MonitorWarning

    model = _random_walk_frm()
    model.saved_extra_ = {"trust": {"trained_ranges": {"y": [0.2, 0.6], "u": [0.3, 0.7]}}}
    mon = FaultMonitor(MonitorSpec(OnlineLearning(SlidingModeFaultEstimator(model, mode="single-rate",
                                                                            fine_step_s=10.0), None)))
    n = 300
    t = np.arange(n) * 10.0
    y = np.where(t < 1500.0, 0.5, 0.8)
    with pytest.warns(MonitorWarning) as caught:
        mon.update({"t_s": t, "y": y, "u": np.full(n, 0.5)}, mon.start())
    said = [str(w.message) for w in caught if "beyond the range the fit's fault-free data covered" in str(w.message)]
    assert len(said) == 1 and said[0].startswith("column 'y': valid samples lie beyond") and "[0.2, 0.6]" in said[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mon.update({"t_s": t, "y": np.full(n, 0.61), "u": np.full(n, 0.71)}, mon.start())  # within 2 %
    stray = np.full(n, 0.5)
    stray[[100, 200]] = 0.8  # two samples of 300 beyond (under 1 % of the valid ones): counted, not warned of
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, state = mon.update({"t_s": t, "y": stray, "u": np.full(n, 0.5)}, mon.start())
    assert state.beyond_trained == {"y": 2}


def test_the_range_the_fit_saw_is_taken_where_the_validity_conditions_hold():
    """A fan's speed while it runs (49-96 %), not the zeros while it is off: night cycles at 40 % lie beyond."""
    from incipient.trust.fitting import trained_ranges

    model = _random_walk_frm()
    seg = {"u": np.r_[np.zeros(5), np.linspace(0.49, 0.96, 10)], "y": np.linspace(0.2, 0.6, 15),
           "fan": np.r_[np.zeros(5), np.ones(10)]}
    assert trained_ranges(model, [seg])["u"] == (0.0, 0.96)
    got = trained_ranges(model, [seg], (Condition.parse("fan >= 0.5"),))
    assert got["u"] == (0.49, 0.96) and got["y"][0] > 0.2


# ---------------------------------------------------------------- local gains and the channel check
def test_local_gains_have_the_coil_physics_signs(coil_model, coil_train):
    g_air, fb = coil_model.local_gains(coil_train, "m_air")
    g_valve, _ = coil_model.local_gains(coil_train, "u")
    assert np.nanmedian(g_air) > 0  # more air through a coil of the same duty: warmer outlet
    assert np.nanmedian(g_valve) < 0  # more chilled water: colder outlet
    assert np.nanmedian(fb) < 1  # locally stable
    ones, _ = coil_model.local_gains(coil_train, "output")
    assert np.all(ones == 1.0)


def _central(m, data, column):
    """The central difference of model.predict (one step) when every lag of ``column`` moves by 1 % of its
    universe: the documented definition of the local gains, by an independent path."""
    d = 0.01 * (m.variables[column].hi - m.variables[column].lo)
    up, down = dict(data), dict(data)
    up[column], down[column] = data[column] + d, data[column] - d
    return (m.predict(up, "one-step") - m.predict(down, "one-step")) / (2 * d)


def test_local_gains_are_the_central_differences_of_the_prediction_and_coverage(coil_model, coil_train):
    """local_gains is documented as central differences of 1 % of each universe, every lag moved together;
    the kernel computes most samples exactly instead.  Against the central differences of model.predict
    on shifted columns (an independent path), everywhere; and local_terms' coverage is coverage()'s."""
    m = coil_model
    data = {k: v[:20_000] for k, v in coil_train.items()}
    terms = m.local_terms(data, "u")
    g_in, fb = _central(m, data, "u"), _central(m, data, m.output)
    fd = np.where(fb < 1.0, g_in / (1.0 - fb), np.nan)
    assert np.array_equal(np.isfinite(fd), np.isfinite(terms.gain)) and np.isfinite(fd).mean() > 0.9
    assert np.allclose(terms.feedback, fb, rtol=1e-7, atol=1e-10)
    ok = np.isfinite(fd)
    assert np.allclose(terms.gain[ok], fd[ok], rtol=1e-6, atol=1e-9 * np.abs(fd[ok]).max())
    assert np.array_equal(m.local_gains(data, "u")[0], terms.gain, equal_nan=True)
    coverage, inside = m.coverage(data)
    assert np.array_equal(terms.coverage, coverage) and np.array_equal(terms.inside, inside)


@pytest.mark.parametrize("composition, defuzzification, u_lags", [
    ("sum-product", "cog", 1), ("max-min", "height", 1), ("max-product", "cog", 1), ("sum-product", "height", 3),
])
def test_local_terms_are_central_differences_for_every_model_kind(coil_train, composition, defuzzification, u_lags):
    """Models where the derivative is not the central difference (centre of gravity, a max composition,
    three lags of the input): local_terms still gives the documented central differences of the one-step
    prediction, for the input and the output, and the free run is the one-step prediction fed its own
    outputs (both checked against model.predict, an independent path)."""
    from incipient.models import FuzzyRelationalModel
    from incipient.models.fuzzy_sets import FuzzyVariable

    base = C.coil_frm()
    m = FuzzyRelationalModel(
        output="t_ao", antecedents=tuple(("u", l) for l in range(1, u_lags + 1)) + (("m_air", 1), ("t_ao", 1), ("t_ao", 2)),
        variables={"u": FuzzyVariable(0.0, 1.0, (0.0, 0.25, 0.5, 1.0)), "m_air": base.variables["m_air"],
                   "t_ao": base.variables["t_ao"]},
        sample_time_s=base.sample_time_s, composition=composition, defuzzification=defuzzification,
    ).fit({k: v[:30_000] for k, v in coil_train.items()})
    data = {k: v[30_000:36_000] for k, v in coil_train.items()}
    terms = m.local_terms(data, "u")
    g_in, fb = _central(m, data, "u"), _central(m, data, "t_ao")
    assert np.allclose(terms.feedback, fb, rtol=1e-9, atol=1e-12)
    fd = np.where(fb < 1.0, g_in / (1.0 - fb), np.nan)
    assert np.array_equal(np.isfinite(fd), np.isfinite(terms.gain))
    ok = np.isfinite(fd)
    assert ok.mean() > 0.5 and np.allclose(terms.gain[ok], fd[ok], rtol=1e-9, atol=1e-12)
    n, L = 400, m.max_lag  # free run: each step's one-step prediction from the outputs fed back so far
    fed = {k: v[:n].copy() for k, v in data.items()}
    for k in range(L, n):
        fed["t_ao"][k] = m.predict({c: v[k - L:k + 1] for c, v in fed.items()}, "one-step")[0]
    assert np.allclose(m.predict({k: v[:n] for k, v in data.items()}, "free-run"), fed["t_ao"][L:], rtol=0, atol=1e-12)


def test_channel_check_typical_gain_ignores_rounding_noise():
    """Most of a record at night (fan off, valve shut): the gain there is rounding noise of either sign.
    The typical gain, and the authority floor made from it, are those of the samples with an effect."""
    rng = np.random.default_rng(0)
    gains = np.where(rng.random(10_000) < 0.6, 3e-14 * rng.standard_normal(10_000), 2.0)

    class Model:
        max_lag = 1

        def local_gains(self, data, channel):
            return gains, np.zeros_like(gains)

    with pytest.warns(Warning, match="little or reversed authority"):
        check = check_fault_channel(Model(), {"u": gains}, "u", injection_gain=1.0)
    assert check.typical_gain == 2.0 and check.authority_floor == pytest.approx(0.2)
    assert check.fraction_agree == pytest.approx(np.mean(gains == 2.0)) and check.fraction_reversed == 0.0


def test_a_model_that_does_not_settle_on_most_samples_is_refused_for_that_not_for_its_sign():
    """An integrating plant's model (output lags summing to one or more) has no steady-state gain on most
    samples: the error says so with the shares, instead of blaming the sign; a sign that fails where the
    gain is defined is still said as the sign."""
    n = 1000
    gains = np.full(n, np.nan)  # 70 % undefined
    gains[:50] = 2.0  # 5 % agree
    gains[50:300] = 0.0  # 25 % near zero

    class Model:
        max_lag = 1

        def local_gains(self, data, channel):
            return gains, np.zeros_like(gains)

    with pytest.raises(FaultChannelError, match=r"undefined on 70 % of the training samples.*integrating plant.*"
                                                 r"agrees on only 5 % \(reversed on 0 %, near zero on 25 %, undefined "
                                                 r"on 70 %"):
        check_fault_channel(Model(), {"u": gains}, "u", injection_gain=1.0)
    gains[:] = np.nan
    gains[:40] = 2.0
    gains[40:400] = -2.0  # reversed on 36 %: the sign
    with pytest.raises(FaultChannelError, match=r"injection's sign.*reversed on 36 %, near zero on 0 %, undefined on "
                                                 r"60 %"):
        check_fault_channel(Model(), {"u": gains}, "u", injection_gain=1.0)
    gains[:] = 0.0  # a heater off most of the time: the right sign where it acts, too seldom
    gains[:60] = 2.0
    with pytest.raises(FaultChannelError, match=r"sign of effect on only 6 % of the training samples, fewer than the "
                                                 r"10 % needed \(reversed on 0 %, near zero on 94 %.*'heater_on >= 0.5'"):
        check_fault_channel(Model(), {"u": gains}, "u", injection_gain=1.0)


def test_channel_check_passes_the_right_sign_and_refuses_the_wrong_one(coil_model, coil_train):
    ok = check_fault_channel(coil_model, coil_train, "m_air", injection_gain=2.0)
    assert ok.fraction_agree > 0.9 and ok.typical_gain > 0
    with pytest.raises(FaultChannelError, match=r"injection's sign \(-1: \[fault\] injection_sign, or the sign of "
                       r"injection_gain\) needs the model output to fall"):
        check_fault_channel(coil_model, coil_train, "m_air", injection_gain=-2.0)


def test_channel_check_warns_where_the_input_has_no_authority(coil_model, coil_train):
    # the air-flow input below its universe over a quarter of the record: clipped, no gain there
    data = dict(coil_train)
    m = data["m_air"].copy()
    m[: m.size // 4] = 0.3  # fraction of nominal flow; the universe starts at 0.55
    data["m_air"] = m
    with pytest.warns(UserWarning, match="little or reversed authority"):
        check_fault_channel(coil_model, data, "m_air", injection_gain=2.0)


# ---------------------------------------------------------------- validity
def test_validity_flags_no_authority_uncovered_and_conditions(coil_model, coil_train):
    check = check_fault_channel(coil_model, coil_train, "m_air", 2.0)
    rule = ValidityRule("m_air", 1.0, check.authority_floor, conditions=("fan >= 0.5",))
    n = coil_train["t_ao"].size
    data = dict(coil_train)
    data["fan"] = np.ones(n)
    data["fan"][:1000] = 0.0
    m = data["m_air"].copy()
    m[2000:3000] = 0.3  # far below the trained universe (0.55-1.05): clipped, no authority, not covered
    data["m_air"] = m
    v = record_validity(coil_model, rule, data)
    assert v["gate"].shape == (n,)
    assert not v["conditions"][:1000].any() and v["conditions"][1000:].all()
    assert not v["covered"][2001:3000].any()
    assert not v["gate"][2001:3000].any()
    assert v["gate"][5000:].mean() > 0.9
    with pytest.raises(ValueError, match="needs column 'fan'"):
        record_validity(coil_model, rule, coil_train)
    with pytest.raises(ValueError, match="column OP number"):
        Condition.parse("fan on")


# ---------------------------------------------------------------- reachable range and saturation
def test_reachable_range_and_saturation_flag(coil_model):
    est = _single_rate(coil_model, switching=HysteresisRelay(0.001, -0.001, 0.5, -0.5))
    lo, hi = reachable_range(est)
    # f_hat = G_n / D * FEF(0) * nu, nu in {-0.5, 0.5}
    scale = abs(est.injection_gain / est.fault_gain) * 0.5
    assert (lo, hi) == pytest.approx((-scale, scale))
    f = np.zeros(1000)
    valid = np.ones(1000, dtype=bool)
    assert not saturation_report(f, valid, (lo, hi)).saturated
    f[:20] = hi * 0.99  # 2 % of valid time at the edge
    rep = saturation_report(f, valid, (lo, hi))
    assert rep.saturated and rep.fraction_at_limit == pytest.approx(0.02)
    valid[:20] = False  # at the edge only where not valid: not flagged
    assert not saturation_report(f, valid, (lo, hi)).saturated


# ---------------------------------------------------------------- segments, refinement, ARX
def test_segments_never_bridge_and_order_does_not_matter(coil_train):
    n = coil_train["t_ao"].size
    a = {k: v[: n // 2] for k, v in coil_train.items()}
    b = {k: v[n // 2:] for k, v in coil_train.items()}
    ab = C.coil_frm().fit([a, b])
    ba = C.coil_frm().fit([b, a])
    whole = C.coil_frm().fit(coil_train)
    np.testing.assert_allclose(ab.theta_, ba.theta_, atol=1e-9)
    L = ab.max_lag
    assert ab.n_samples_ == n - 2 * L and whole.n_samples_ == n - L
    train, held = split_segments([a, b], 0.25, 50)
    assert len(train) == len(held) == 2
    assert held[0]["t_ao"].size == round(a["t_ao"].size * 0.25)
    np.testing.assert_array_equal(held[0]["t_ao"], a["t_ao"][-held[0]["t_ao"].size:])


def test_free_run_refinement_lowers_the_free_run_error_and_keeps_confidences_in_range(coil_train):
    model = C.coil_frm().fit(coil_train)
    before = free_run_rmse(model, coil_train)
    rep = refine_free_run(model, coil_train, max_evaluations=6)
    assert rep.rmse_before == pytest.approx(before)
    assert rep.rmse_after < before
    assert free_run_rmse(model, coil_train) == pytest.approx(rep.rmse_after)
    assert np.all((model.R_ >= 0) & (model.R_ <= 1))
    np.testing.assert_allclose(model.R_.sum(axis=1), 1.0)


def test_refinement_of_a_locally_unstable_model_stops_cleanly_and_keeps_the_model():
    # a tent map (slope +-2 everywhere): the free run's sensitivities double every sample; without the
    # guard the solver was handed an overflowing Jacobian and ended in scipy's "array must not contain infs"
    from incipient.models import FuzzyRelationalModel, FuzzyVariable

    rng = np.random.default_rng(3)
    n = 3000
    u = rng.uniform(0, 1, n)
    y = np.empty(n)
    y[0] = 0.3141
    for k in range(1, n):
        x = y[k - 1]
        y[k] = min(max((2 * x if x < 0.5 else 2 - 2 * x) + 1e-3 * rng.standard_normal(), 0.0), 1.0)
    model = FuzzyRelationalModel(output="y", antecedents=(("u", 1), ("y", 1)),
                                 variables={"u": FuzzyVariable(0, 1, (0.0, 1.0)), "y": FuzzyVariable(0, 1, (0.0, 0.5, 1.0))},
                                 sample_time_s=1.0).fit({"u": u, "y": y})
    R = model.R_.copy()
    rep = refine_free_run(model, {"u": u, "y": y})
    assert "diverge" in rep.message and rep.rmse_after == rep.rmse_before
    np.testing.assert_array_equal(model.R_, R)
    # the fit's report says so, and does not claim a refinement that never ran (it used to win the tie
    # with its own start and be reported as "refined for free run")
    unfitted = FuzzyRelationalModel(output="y", antecedents=(("u", 1), ("y", 1)),
                                    variables={"u": FuzzyVariable(0, 1, (0.0, 1.0)),
                                               "y": FuzzyVariable(0, 1, (0.0, 0.5, 1.0))}, sample_time_s=1.0)
    fit = fit_for_estimation(unfitted, [{"u": u, "y": y}], options=FitOptions(arx_start=False))
    assert not fit.refined_kept and "refined" not in fit.errors and fit.start == "least squares"
    assert any("not refined" in n or "diverge" in n for n in fit.notes), fit.notes


def test_refinement_refuses_other_inference():
    model = C.coil_frm()
    model.composition = "max-min"
    data = _coil_data(1, 4)
    model.fit(data)
    with pytest.raises(ValueError, match="sum-product"):
        refine_free_run(model, data)


def test_arx_yardstick_is_exact_on_a_linear_plant():
    rng = np.random.default_rng(0)
    u = rng.uniform(0, 1, 3000)
    y = np.zeros(3000)
    for k in range(2, 3000):
        y[k] = 1.2 * y[k - 1] - 0.4 * y[k - 2] + 0.5 * u[k - 1] + 0.1
    arx = LinearARX("y", (("u", 1), ("y", 1), ("y", 2))).fit({"u": u, "y": y})
    np.testing.assert_allclose(arx.coef_, [0.5, 1.2, -0.4, 0.1], atol=1e-9)
    np.testing.assert_allclose(arx.predict({"u": u, "y": y}), y[2:], atol=1e-8)
    # free run from the measured lags equals a loop over the difference equation, on data it does not fit
    y_noisy = y + rng.normal(0, 0.05, y.size)
    ref = y_noisy.copy()
    for k in range(2, ref.size):
        ref[k] = arx.coef_ @ [u[k - 1], ref[k - 1], ref[k - 2], 1.0]
    np.testing.assert_allclose(arx.predict({"u": u, "y": y_noisy}, "free-run"), ref[2:], atol=1e-8)
    # one step ahead by default, as the FRM's predict; score and free_run_rmse take it as they take an FRM
    one = {"u": u, "y": y_noisy}
    np.testing.assert_allclose(arx.predict(one), arx.predict(one, "one-step"))
    from incipient.models.free_run import free_run_rmse

    assert arx.score(one) == pytest.approx(float(np.sqrt(np.mean((ref[2:] - y_noisy[2:]) ** 2))), rel=1e-9)
    assert free_run_rmse(arx, one) == pytest.approx(arx.score(one), rel=1e-12)
    assert free_run_rmse(arx, one, mode="one-step") == pytest.approx(arx.score(one, "one-step"), rel=1e-12)


def test_arx_written_as_an_frm_reproduces_the_arx_model():
    """Multilinear interpolation of a linear function between the set peaks is exact, so an FRM whose
    rules' crisp consequents are the ARX output at their peaks predicts what the ARX model predicts, one
    step ahead and in free run, wherever nothing is clipped (uneven partitions on purpose)."""
    from incipient.models import FuzzyRelationalModel, FuzzyVariable

    rng = np.random.default_rng(1)
    u = rng.uniform(0.05, 0.95, 4000)
    y = np.zeros(u.size)
    for k in range(2, u.size):
        y[k] = 0.9 * y[k - 1] - 0.2 * y[k - 2] + 0.6 * u[k - 1] + 0.2 + rng.normal(0, 0.01)
    ants = (("u", 1), ("y", 1), ("y", 2))
    frm = FuzzyRelationalModel(output="y", antecedents=ants, sample_time_s=1.0, variables={
        "u": FuzzyVariable(0.0, 1.0, (0.0, 0.3, 1.0)), "y": FuzzyVariable(0.0, 3.5, (0.0, 0.5, 0.6, 1.0))})
    data = {"u": u, "y": y}
    frm.fit(data)
    arx = LinearARX("y", ants).fit(data)
    frm.set_confidences(arx.frm_confidences(frm), fill_unvisited=False)
    assert frm.unvisited_.any()  # rules the data never reached keep the ARX values too
    np.testing.assert_allclose(frm.predict(data, "one-step"), arx.predict(data, "one-step"), atol=1e-9)
    np.testing.assert_allclose(frm.predict(data, "free-run"), arx.predict(data, "free-run"), atol=1e-8)
    with pytest.raises(ValueError, match="antecedents"):
        LinearARX("y", (("u", 1), ("y", 1))).fit(data).frm_confidences(frm)


def test_fit_keeps_the_best_start_for_free_run():
    """On a plant whose least-squares FRM free-runs worse than the linear yardstick, the fit keeps a start
    no worse than the yardstick on the held-out data and says which one it kept."""
    from incipient.models import FuzzyRelationalModel, FuzzyVariable

    rng = np.random.default_rng(2)
    n = 6000
    u = np.clip(np.cumsum(rng.normal(0, 0.05, n)) % 2.0, 0, 1)  # slow wandering input
    y = np.zeros(n)
    for k in range(2, n):
        y[k] = 1.5 * y[k - 1] - 0.56 * y[k - 2] + 0.05 * u[k - 1] + rng.normal(0, 0.01)
    frm = FuzzyRelationalModel(output="y", antecedents=(("u", 1), ("y", 1), ("y", 2)), sample_time_s=1.0,
                               variables={"u": FuzzyVariable.uniform(0.0, 1.0, 3),
                                          "y": FuzzyVariable.uniform(-0.5, 1.5, 4)})
    rep = fit_for_estimation(frm, [{"u": u, "y": y}], options=FitOptions(refine_evaluations=5))
    e = rep.errors
    assert {"least_squares", "arx", "arx_start", "refined", "arx_start_refined", "model"} <= set(e)
    assert e["model"]["free_run"] == min(e[k]["free_run"] for k in ("least_squares", "arx_start", "refined",
                                                                      "arx_start_refined"))
    assert e["model"]["free_run"] <= 1.01 * e["arx"]["free_run"]
    assert rep.start in ("least squares", "ARX") and rep.trust_dict()["start"] == rep.start


# ---------------------------------------------------------------- the whole fit and the calibrated band
@pytest.fixture(scope="module")
def coil_fit(coil_train):
    return fit_for_estimation(C.coil_frm(), [coil_train], estimator_for=_single_rate,
                              options=FitOptions(refine_evaluations=4))


def test_fit_reports_held_out_errors_channel_and_band(coil_fit):
    rep = coil_fit.trust_dict()
    errs = rep["errors"]
    for key in ("least_squares", "arx", "model"):
        assert errs[key]["one_step"] > 0 and errs[key]["free_run"] > 0
    assert errs["model"]["free_run"] <= errs["least_squares"]["free_run"]
    assert errs["model"]["free_run"] < errs["arx"]["free_run"]  # the coil is nonlinear: the FRM must win
    assert rep["channel"]["fraction_agree"] > 0.9
    assert rep["rule"]["authority_floor"] > 0
    band = coil_fit.band
    assert band.half_width > 0 and band.coverage >= 0.95
    assert 0.3 < coil_fit.valid_fraction <= 1.0
    assert not coil_fit.saturation.saturated
    assert rep["rows"]["validation"] == round(0.25 * (rep["rows"]["train"] + rep["rows"]["validation"]))
    m = coil_fit.model
    assert set(rep["trained_ranges"]) == {m.output, *m.input_names}
    for c, (lo, hi) in rep["trained_ranges"].items():  # the data's own range, inside the declared one's margin
        v = m.variables[c]
        assert v.lo - 0.1 * (v.hi - v.lo) <= lo < hi <= v.hi + 0.1 * (v.hi - v.lo), (c, lo, hi)


def test_band_folds_are_disjoint_blocks_whose_models_never_saw_them():
    from incipient.trust.folds import fold_count, fold_splits

    segs = [{"i": np.arange(100)}, {"i": 1000 + np.arange(40)}]
    folds = fold_splits(segs, 0.25, 5, 4)
    assert [j for j, _, _ in folds] == [1, 2, 3]
    held_rows = []
    for j, train, held in folds:
        h = np.concatenate([x["i"] for x in held])
        tr = np.concatenate([x["i"] for x in train])
        assert not np.intersect1d(h, tr).size and h.size + tr.size == 140  # every row once, the block apart
        assert np.array_equal(held[0]["i"], np.arange(100 - 25 * (j + 1), 100 - 25 * j))  # counted from the end
        assert np.array_equal(held[1]["i"], 1000 + np.arange(40 - 10 * (j + 1), 40 - 10 * j))
        for piece in train:  # contiguous pieces: no lag bridges the cut-out block
            assert np.all(np.diff(piece["i"]) == 1)
        held_rows.append(h)
    # with the held-out last quarter the blocks cover each segment exactly once
    assert np.array_equal(np.sort(np.concatenate(held_rows + [np.r_[75:100], 1030 + np.arange(10)])),
                          np.r_[0:100, 1000:1040])
    assert fold_splits(segs, 0.25, 5, 1) == []
    assert len(fold_splits([{"i": np.arange(12)}], 0.25, 5, 4)) == 0  # blocks of 3 rows: too short
    # lengths that do not divide by four: the earliest block takes what rounding leaves (every row once)
    for n in (101, 102, 103, 15110):
        k = round(0.25 * n)
        (_, _, h1), (_, _, h2), (_, _, h3) = fold_splits([{"i": np.arange(n)}], 0.25, 5, 4)
        got = np.sort(np.concatenate([h1[0]["i"], h2[0]["i"], h3[0]["i"], np.arange(n - k, n)]))
        assert np.array_equal(got, np.arange(n)), n
    # blocks of 0.3: three fit in a record; the earliest takes the rest (0.4)
    assert fold_count(0.3, 4) == 3 and fold_count(0.25, 4) == 4 and fold_count(0.1, 4) == 4
    (_, _, a), (_, _, b) = fold_splits([{"i": np.arange(100)}], 0.3, 5, 4)
    assert np.array_equal(a[0]["i"], np.arange(40, 70)) and np.array_equal(b[0]["i"], np.arange(0, 40))
    # blocks of 0.1: four of them at the end, the first 60 % never held out (nothing is stretched)
    (_, _, c) = fold_splits([{"i": np.arange(100)}], 0.1, 5, 4)[-1]
    assert np.array_equal(c[0]["i"], np.arange(60, 70))


def test_a_fold_whose_model_is_refused_is_left_out_and_said(coil_train):
    from incipient.trust.folds import fold_runs

    calls = []

    def check(model, train):
        calls.append(len(train))
        if len(calls) == 2:
            raise ValueError("the fault channel is reversed")

    runs, folds, scores, notes = fold_runs(
        C.coil_frm(), [coil_train], _single_rate(C.coil_frm().fit(coil_train)),
        ValidityRule("m_air", 1.0, None), FitOptions(refine=False), "least squares", False,
        lambda est, rule, rec: (np.zeros(3), np.zeros(3), np.ones(3, bool)), score=lambda m, h: 1.0, check=check)
    assert len(calls) == 3 and sorted(set(folds)) == [1, 3] and scores == [1.0, 1.0]
    assert notes == ["band fold 2 left out: the fault channel is reversed"]


def test_a_validation_file_gives_the_band_alone(coil_fit, coil_train):
    held = _coil_data(2, 41)
    rep = fit_for_estimation(C.coil_frm(), [coil_train], estimator_for=_single_rate, validation=[held],
                             options=FitOptions(refine=False))
    assert rep.fold_free_run == [] and len(rep.band.part_quantiles) == 1


def test_the_band_pools_every_fold_and_keeps_each_parts_quantile(coil_fit, coil_train):
    band = coil_fit.band
    assert len(band.part_quantiles) == 4 and len(coil_fit.fold_free_run) == 3
    assert all(q > 0 for q in band.part_quantiles) and all(e > 0 for e in coil_fit.fold_free_run)
    assert min(band.part_quantiles) <= band.quantile <= max(band.part_quantiles)
    # the band stands on the whole record's estimates, not the last quarter's alone
    n_held = round(0.25 * len(coil_train["t_ao"]))
    assert band.n_samples > 2 * n_held * coil_fit.valid_fraction
    one = fit_for_estimation(C.coil_frm(), [coil_train], estimator_for=_single_rate,
                             options=FitOptions(refine_evaluations=4, band_folds=1))
    assert len(one.band.part_quantiles) == 1 and one.fold_free_run == []
    assert one.band.part_quantiles[0] == pytest.approx(band.part_quantiles[0])  # the same model on the same part
    assert one.band.n_samples < band.n_samples / 2
    with pytest.raises(ValueError, match="band_folds must be a whole number >= 1"):
        FitOptions(band_folds=0)


def test_the_band_is_open_where_f_hat_sits_at_its_limit(coil_fit):
    from incipient.monitor.result import trust_headline
    from incipient.trust import EstimateTrust

    est = _single_rate(coil_fit.model)
    trust = EstimateTrust.for_estimator(est, coil_fit.rule, coil_fit.band)
    lo_r, hi_r = trust.reachable
    hw = coil_fit.band.half_width
    f = np.array([0.0, 0.5 * hi_r, hi_r, lo_r])
    lo, hi = trust.bounds(f)
    assert lo[:3] == pytest.approx(f[:3] - hw) and hi[:2] == pytest.approx(f[:2] + hw)
    assert hi[2] == np.inf and lo[3] == -np.inf and hi[3] == pytest.approx(lo_r + hw)
    h = trust_headline(f[:3], np.ones(3, bool), trust.at_limit(f[:3]), lo[:3], hi[:3])
    assert h["f_hat_hi"] == np.inf and h["f_hat_lo"] == pytest.approx(hi_r - hw) and h["detected"]


def test_a_band_on_the_side_a_one_sided_fault_cannot_take_is_the_models_error_not_a_fault():
    """A share lost ([fault] direction = 'positive') whose band lies wholly below zero: no fault detected,
    and the verdict says why; either side can be a fault where the direction is 'both'."""
    from incipient.monitor.result import band_verdict, trust_headline
    from incipient.monitor.unit import fault_side

    f = np.array([0.1, -0.15])
    ok, lim = np.ones(2, bool), np.zeros(2, bool)
    lo, hi = f - 0.1, f + 0.1
    assert fault_side({"fault": {"direction": "positive"}}) == 1 and fault_side({}) == 0
    assert fault_side({"fault": {"direction": "negative"}}) == -1 and fault_side(None) == 0
    both = trust_headline(f, ok, lim, lo, hi)
    assert both["detected"] and not both["wrong_side"]
    assert band_verdict(both) == "a fault: the band excludes zero"
    pos = trust_headline(f, ok, lim, lo, hi, side=1)
    assert pos["detected"] is False and pos["wrong_side"]
    assert band_verdict(pos).startswith("no fault detected: the band lies below zero") and "model's error" in \
        band_verdict(pos)
    neg = trust_headline(f, ok, lim, lo, hi, side=-1)  # a negative fault's band below zero is a fault
    assert neg["detected"] and not neg["wrong_side"]
    up = trust_headline(-f, ok, lim, -hi, -lo, side=-1)
    assert up["wrong_side"] and "above zero" in band_verdict(up)
    inside = trust_headline(np.array([0.05]), ok[:1], lim[:1], np.array([-0.05]), np.array([0.15]), side=1)
    assert inside["detected"] is False and not inside["wrong_side"]
    assert band_verdict(inside) == "no fault detectable: the band holds zero"
    assert band_verdict(trust_headline(f, ok, lim, np.full(2, np.nan), np.full(2, np.nan), side=1)) is None


def test_an_open_band_is_drawn_to_the_edge_of_the_plot(tmp_path):
    import matplotlib.pyplot as plt

    from incipient.plotting import fill_band

    t = np.arange(10.0)
    f = np.linspace(0.0, 1.0, 10)
    lo, hi = f - 0.1, f + 0.1
    hi[-3:] = np.inf  # at the limit
    fig, ax = plt.subplots()
    fill_band(ax, t, lo, hi, (f,), alpha=0.2)
    bottom, top = ax.get_ylim()
    assert bottom == pytest.approx(-0.1 - 0.055) and top == pytest.approx(1.0 + 0.055)  # finite ends + 5 % of 1.1
    fig.savefig(tmp_path / "b.png")
    plt.close(fig)
    fig, ax = plt.subplots()  # drawn last: what is on the axes already stays inside (an alarm level at 2)
    ax.plot(t, f)
    ax.axhline(2.0)
    fill_band(ax, t, lo, hi, (f,), keep_limits=True, alpha=0.2)
    assert ax.get_ylim()[1] > 2.0
    plt.close(fig)
    fig, ax = plt.subplots()
    fill_band(ax, t, np.full(10, np.nan), np.full(10, np.nan))  # no band: nothing drawn
    assert not ax.collections
    plt.close(fig)


def test_band_covers_zero_on_an_independent_fault_free_twin(coil_fit):
    twin = _coil_data(3, 99)  # other weather and air-flow path, no fault
    est = _single_rate(coil_fit.model)
    t, f, valid, _ = run_on_record(est, coil_fit.rule, twin)
    assert valid.mean() > 0.3
    inside = np.abs(f[valid]) <= coil_fit.band.half_width
    assert inside.mean() >= 0.95


def test_calibrate_band_statistics():
    t = np.arange(0, 86400.0, 10.0)
    rng = np.random.default_rng(1)
    f = rng.normal(0, 0.01, t.size) + 0.002 * t / 86400.0
    band = calibrate_band([(t, f, np.ones(t.size, dtype=bool))], level=0.95, factor=1.0)
    assert band.quantile == pytest.approx(np.quantile(np.abs(f), 0.95))
    assert band.coverage == pytest.approx(0.95, abs=1e-3)
    assert band.drift_per_day == pytest.approx(0.002, abs=1e-3)
    lo, hi = band.bounds(np.array([0.1]))
    assert hi[0] - lo[0] == pytest.approx(2 * band.half_width)
    with pytest.raises(ValueError, match="no valid fault-free samples"):
        calibrate_band([(t, f, np.zeros(t.size, dtype=bool))])
    # parts: a fold's blocks of several segments are one part; its quantile is over them together
    ok = np.ones(t.size // 2, dtype=bool)
    halves = [(t[: t.size // 2], f[: t.size // 2], ok), (t[t.size // 2:], f[t.size // 2:], ok)]
    runs = halves + [(t, 3 * f, np.ones(t.size, dtype=bool))]
    by_run = calibrate_band(runs)
    by_part = calibrate_band(runs, parts=[0, 0, 1])
    assert len(by_run.part_quantiles) == 3 and len(by_part.part_quantiles) == 2
    assert by_part.part_quantiles[0] == pytest.approx(np.quantile(np.abs(f), 0.95))
    assert by_part.part_quantiles[1] == pytest.approx(3 * by_part.part_quantiles[0])
    assert by_part.half_width == by_run.half_width  # the pooled band does not depend on the grouping


def test_fit_warnings_name_a_loud_part_the_pooled_band_hides():
    """Four parts whose own 95 % quantiles of fault-free |f_hat| are 0.0215, 0.428, 0.0217 and 0.0454 pool to a
    band of +-0.038: the second part alone is 11 times that, which the fit says (a model going far wrong there
    had raised false alarms for weeks); with every part within twice the band, nothing is said."""
    from types import SimpleNamespace

    from incipient.io.fit import fit_warnings
    from incipient.trust import FaultBand

    def report(parts):
        band = FaultBand(0.038, 0.05, 0.0253, 0.95, 1.5, 0.0, 14 * 8640, 14 * 86400.0, 0.95, parts)
        return SimpleNamespace(errors={"model": {"free_run": 1.0}, "arx": {"free_run": 2.0}}, band=band,
                               reachable=(-0.5, 0.5), tuning=None, model=SimpleNamespace(sample_time_s=10.0),
                               fold_free_run=(1.1, 1.2, 1.0), saturation=None, surrogate=None)

    said = fit_warnings(report((0.0215, 0.428, 0.0217, 0.0454)))
    assert len(said) == 1 and "on 1 of the 4 parts of the record the fault-free f_hat alone reached 11.3 times the band" \
        in said[0], said
    assert fit_warnings(report((0.0215, 0.07, 0.0217, 0.0454))) == []
    short = report((0.02, 0.03))
    short.band = FaultBand(0.038, 0.05, 0.0253, 0.95, 1.5, 0.0, 2 * 8640, 2 * 86400.0, 0.95, (0.02, 0.03))
    assert any("calibrated on only 2 day(s)" in m for m in fit_warnings(short))
    # without --tune, configured settings that err by more than 15 % of expected_max on the surrogate are said
    quiet = report((0.0215, 0.07, 0.0217, 0.0454))
    quiet.surrogate = {"error": 0.14, "score": 0.14, "expected_max": 0.3}
    assert fit_warnings(quiet) == []
    quiet.surrogate = {"error": 0.21, "score": 0.21, "expected_max": 0.3}
    said = fit_warnings(quiet)
    assert len(said) == 1 and "an RMS error of 21 % of it" in said[0] and "fit --tune" in said[0]


def test_fit_without_a_fault_channel_still_reports_errors(coil_train):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rep = fit_for_estimation(C.coil_frm(), coil_train, options=FitOptions(refine=False))
    assert rep.band is None and rep.channel is None
    assert "arx" in rep.errors and rep.errors["model"] == rep.errors["least_squares"]


def test_monitor_with_validity_chunked_equals_whole_and_holds_where_not_valid(coil_fit, tmp_path):
    from incipient.monitor import FaultMonitor, MonitorSpec
    from incipient.monitor.store import load_unit, save_unit
    from incipient.trust import EstimateTrust

    est = _single_rate(coil_fit.model)
    spec = MonitorSpec.fe_only(est, trust=EstimateTrust.for_estimator(est, coil_fit.rule, coil_fit.band))
    data = _coil_data(2, 7)
    m = data["m_air"].copy()
    m[6000:7000] = 0.52  # the air flow just below the trained universe (0.55): no authority, not covered
    data["m_air"] = m
    n = data["t_ao"].size
    monitor = FaultMonitor(spec)
    whole, whole_state = monitor.update(data, monitor.start())
    state, parts = monitor.start(), []
    assert state.f_hat_valid is None
    for a, b in ((0, 4321), (4321, 6500), (6500, n)):
        r, state = monitor.update({k: v[a:b] for k, v in data.items()}, state)
        parts.append(r)
        if (a, b) == (4321, 6500):  # ends inside the stretch that is not valid: the headline is the last valid f_hat
            assert not r.valid[-1] and state.f_hat_valid == r.f_hat[np.flatnonzero(r.valid)[-1]]
            save_unit(tmp_path / "u.state", spec, state)
            assert load_unit(tmp_path / "u.state").state.f_hat_valid == state.f_hat_valid
    last_valid = whole.f_hat[np.flatnonzero(whole.valid)[-1]]
    assert whole_state.f_hat_valid == state.f_hat_valid == last_valid
    for col in ("f_hat", "valid", "f_hat_lo", "at_limit"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, col) for p in parts]), getattr(whole, col))
    assert not whole.valid[6001:7000].any()
    assert np.ptp(whole.f_hat[6001:7000]) < 1e-9  # held
    assert whole.valid[: int(spec.trust.settle_start_s / 10.0) - 1].sum() == 0  # settling flagged
    assert whole.valid[8000:].mean() > 0.9
    np.testing.assert_allclose(whole.f_hat_hi - whole.f_hat, coil_fit.band.half_width)


def test_refit_whole_keeps_the_held_out_measures_and_fits_the_kept_model_on_every_row(coil_train):
    one = FitOptions(refine=False, band_folds=1)
    plain = fit_for_estimation(C.coil_frm(), [coil_train], estimator_for=_single_rate, options=one)
    whole = fit_for_estimation(C.coil_frm(), [coil_train], estimator_for=_single_rate,
                               options=FitOptions(refine=False, band_folds=1, refit_whole=True))
    n = len(coil_train["t_ao"])
    assert whole.refit_whole and not plain.refit_whole and whole.trust_dict()["refit_whole"]
    assert plain.n_train_rows == n - plain.n_validation_rows and whole.n_train_rows == n
    # the held-out errors and the band were measured before the refit, on a model that had not seen them
    assert whole.errors == plain.errors
    assert whole.band.half_width == plain.band.half_width
    # the model kept is least squares on every row: the same as fitting the whole record directly
    direct = C.coil_frm().fit(coil_train)
    assert np.allclose(whole.model.R_, direct.R_) and not np.allclose(whole.model.R_, plain.model.R_)
    assert whole.estimator.model is whole.model and whole.channel.fraction_agree > 0.5
    # a separate validation record: the training record is whole already, nothing is refitted
    held = _coil_data(2, 41)
    v = fit_for_estimation(C.coil_frm(), [coil_train], estimator_for=_single_rate, validation=[held],
                           options=FitOptions(refine=False, refit_whole=True))
    assert not v.refit_whole and v.n_train_rows == n


def test_a_bridged_sample_is_not_valid_even_where_an_interpolated_status_passes_its_gate(coil_fit):
    """A row dropped for a missing cell is bridged by interpolation: a status going 1 -> 0 reads 0.5 there
    and passes 'occupied >= 0.5'; the made-up sample must not count as valid (f_hat is held over it)."""
    import dataclasses

    from incipient.monitor import FaultMonitor, MonitorSpec, MonitorWarning
    from incipient.trust import EstimateTrust

    est = _single_rate(coil_fit.model)
    rule = dataclasses.replace(coil_fit.rule, conditions=("occupied >= 0.5",))
    spec = MonitorSpec.fe_only(est, trust=EstimateTrust.for_estimator(est, rule, coil_fit.band))
    data = _coil_data(2, 7)
    n = data["t_ao"].size
    occ = np.ones(n)
    k = 12000
    occ[k:] = 0.0  # the unit goes unoccupied at row k ...
    data["occupied"] = occ
    data["u"] = data["u"].copy()
    data["u"][k] = np.nan  # ... where a cell is missing: the row is dropped and bridged
    data["t_s"] = 10.0 * np.arange(1, n + 1)
    with pytest.warns(MonitorWarning, match="1 row"):
        r, _ = FaultMonitor(spec).update(data, FaultMonitor(spec).start())
    assert r.filled[k] and r.filled.sum() == 1
    assert r.valid[k - 50:k].all()  # occupied and settled just before
    assert not r.valid[k]  # bridged: not valid (its interpolated status, 0.5, passes the gate)
    assert not r.valid[k + 1:].any()


def test_a_column_near_its_low_end_only_while_the_plant_is_off_is_not_taken_for_other_units(coil_fit):
    """The 'values move only near the low end: another unit?' check is judged where the gating conditions
    hold: a fan off for a day logs a flow at zero, which says nothing of its units; squeezed while running,
    it is said."""
    import dataclasses
    import warnings

    from incipient.monitor import FaultMonitor, MonitorSpec, MonitorWarning
    from incipient.trust import EstimateTrust

    est = _single_rate(coil_fit.model)
    rule = dataclasses.replace(coil_fit.rule, conditions=("occupied >= 0.5",))
    spec = MonitorSpec.fe_only(est, trust=EstimateTrust.for_estimator(est, rule, coil_fit.band))
    data = _coil_data(1, 7)
    n = data["t_ao"].size
    var = coil_fit.model.variables["m_air"]
    low = var.lo + 0.005 * (var.hi - var.lo) * np.random.default_rng(0).random(n)  # near the low end, moving
    data["t_s"] = 10.0 * np.arange(1, n + 1)
    off = {**data, "m_air": low, "occupied": np.zeros(n)}  # a day with the fan off
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        FaultMonitor(spec).update(off, FaultMonitor(spec).start())
    assert not [w for w in caught if "its values move" in str(w.message)]
    on = {**off, "occupied": np.ones(n)}  # the same values with the fan running: another unit?
    with pytest.warns(MonitorWarning, match=r"column 'm_air': its values move, but only within 2 % of its range"):
        FaultMonitor(spec).update(on, FaultMonitor(spec).start())


def test_refit_whole_keeps_the_model_before_it_when_the_refits_channel_is_refused(coil_train, monkeypatch):
    import incipient.trust.fitting as F

    real, calls = F.check_fault_channel, []

    def refuse_second(*args, **kw):
        calls.append(1)
        if len(calls) == 2:  # the refitted model's check (band_folds=1: no fold checks between)
            raise ValueError("the fault channel is reversed")
        return real(*args, **kw)

    monkeypatch.setattr(F, "check_fault_channel", refuse_second)
    opt = FitOptions(refine=True, refine_evaluations=3, band_folds=1, refit_whole=True)
    rep = F.fit_for_estimation(C.coil_frm(), [coil_train], estimator_for=_single_rate, options=opt)
    assert len(calls) == 2 and not rep.refit_whole
    assert rep.n_train_rows == len(coil_train["t_ao"]) - rep.n_validation_rows
    assert any("refit on the whole record failed or its model was refused (the fault channel is reversed)" in n
               for n in rep.notes)
    monkeypatch.setattr(F, "check_fault_channel", real)
    plain = F.fit_for_estimation(C.coil_frm(), [coil_train], estimator_for=_single_rate,
                                 options=FitOptions(refine=True, refine_evaluations=3, band_folds=1))
    assert np.array_equal(rep.model.R_, plain.model.R_)  # the model fitted without the held-out part, kept


def test_a_yardstick_whose_free_run_ran_away_is_said_to_have_diverged():
    from incipient.io.fit import _diverged

    assert "diverged" in _diverged(3.504e5, 60.0) and "diverged" in _diverged(float("nan"), 60.0)
    assert _diverged(0.5, 60.0) == "" and _diverged(60.0, 60.0) == "" and _diverged(1e9, 0.0) == ""


def _integrating_tank(n=20_000, seed=3):
    """A hot-water store heated by u (held for 40 samples) that loses heat only to its draws, which are rare:
    between draws it integrates, and a model fitted on it does not settle there (output lag sum >= 1)."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.random(n // 40), 40)
    d = np.repeat(rng.random(n // 25) * (rng.random(n // 25) < 0.3), 25)
    T = np.empty(n)
    T[0] = 45.0
    for k in range(1, n):
        T[k] = min(max(T[k - 1] + 0.08 * u[k - 1] - 0.12 * d[k - 1] * (T[k - 1] - 12.0) / 30.0, 20.0), 70.0)
    T = T + 0.02 * rng.standard_normal(n)
    from incipient.io import ModelConfig

    raw = {"sample_time_s": 60.0, "output": "T",
           "antecedents": [{"column": "u", "lag": 1}, {"column": "d", "lag": 1}, {"column": "T", "lag": 1}],
           "columns": {"u": {"range": [0.0, 1.0], "sets": 2}, "d": {"range": [0.0, 1.0], "sets": 2},
                       "T": {"range": [20.0, 70.0], "sets": 5}}}
    data = {"u": u, "d": d, "T": T}
    return ModelConfig.from_dict(raw).model().fit(data), data


def test_an_integrating_plants_samples_without_a_steady_state_gain_are_judged_by_the_inputs_one_step_effect():
    """[validity] integrating: where the model does not settle (no steady-state gain) the heater's authority is
    the sign of its one-step effect, in the fit's channel check and in the per-sample validity; off, those
    samples have none (and a rule stored before the setting reads as off)."""
    from incipient.trust.channel import TrustWarning, channel_gain
    from incipient.trust.validity import sample_validity

    model, data = _integrating_tank()
    terms = model.local_terms(data, "u")
    open_loop = terms.feedback >= 1.0
    assert 0.05 < open_loop.mean() < 0.5 and np.isnan(terms.gain[open_loop]).all()
    assert (terms.direct[open_loop] > 0).mean() > 0.99  # heating raises the temperature at once
    g = channel_gain(terms, integrating=True)
    assert np.isposinf(g[open_loop & (terms.direct > 0)]).all()
    np.testing.assert_array_equal(g[~open_loop], terms.gain[~open_loop])
    assert channel_gain(terms) is terms.gain
    with pytest.warns(TrustWarning):
        off = check_fault_channel(model, data, "u", 0.5, kind="gain")
    with pytest.warns(TrustWarning, match=r"unstable 0 %"):  # the heater off: near zero
        on = check_fault_channel(model, data, "u", 0.5, kind="gain", integrating=True)
    assert off.fraction_unstable == pytest.approx(open_loop.mean()) and on.fraction_unstable == 0.0
    assert on.fraction_agree == pytest.approx(off.fraction_agree + off.fraction_unstable, abs=0.01)
    assert on.typical_gain == off.typical_gain and np.isfinite(on.median_gain)
    rule = ValidityRule("u", 1.0, off.authority_floor, 0.0, fault_kind="gain")
    assert ValidityRule.from_dict({k: v for k, v in rule.to_dict().items() if k != "integrating"}) == rule
    with_it = ValidityRule("u", 1.0, on.authority_floor, 0.0, fault_kind="gain", integrating=True)
    a_off = sample_validity(model, rule, data, model.max_lag)["authority"]
    a_on = sample_validity(model, with_it, data, model.max_lag)["authority"]
    assert not a_off[open_loop].any() and a_on[open_loop].mean() > 0.95
    np.testing.assert_array_equal(a_on[~open_loop], a_off[~open_loop])


def test_a_column_far_outside_its_range_where_the_plant_is_stopped_is_said_so_not_blamed_on_units():
    """Fan-off rows (which a [validity] condition leaves out) far outside the declared range: the refusal says
    where they lie and what to do, instead of asking about units; without the condition it asks about units."""
    from incipient.io import ModelConfig
    from incipient.io.config import check_training_data

    rng = np.random.default_rng(0)
    n = 2000
    fan = (np.arange(n) % 100 < 60).astype(float)
    u = rng.random(n)
    y = np.where(fan > 0.5, 20.0 + 10.0 * u, 60.0)  # a stopped fan: the sensor reads the plant room
    raw = {"sample_time_s": 60.0, "output": "y",
           "antecedents": [{"column": "u", "lag": 1}, {"column": "y", "lag": 1}],
           "columns": {"u": {"range": [0.0, 1.0], "sets": 2}, "y": {"range": [20.0, 30.0], "sets": 3},
                       "fan": {"range": [0.0, 1.0], "sets": 2}},
           "validity": {"conditions": ["fan >= 0.5"]}}
    data = {"u": u, "y": y, "fan": fan}
    cfg = ModelConfig.from_dict(raw)
    with pytest.raises(ValueError, match=r"column 'y': 800 of 2,000 values \(40.0 %\) lie far outside .*800 of them "
                                         r"lie where the \[validity\] conditions \(fan >= 0.5\) fail.*widen the range"):
        check_training_data(cfg, cfg.model(), data)
    bare = ModelConfig.from_dict({k: v for k, v in raw.items() if k != "validity"})
    with pytest.raises(ValueError, match=r"column 'y': 800 of 2,000 .*are the units those of the configuration"):
        check_training_data(bare, bare.model(), data)


def test_held_out_parts_that_are_only_the_end_of_each_days_stretch_are_warned_about():
    """Daily stretches (a unit that stops every night): the last quarter of each is an evening; the fit says
    so, and not when a --validate file was given (no held-out parts of segments) or the parts are long."""
    from types import SimpleNamespace

    from incipient.io.fit import fit_warnings

    def report(hours):
        e = {"free_run": 1.0}
        return SimpleNamespace(errors={"model": e, "arx": {"free_run": 2.0}}, band=None, reachable=None,
                               surrogate=None, tuning=None, model=SimpleNamespace(sample_time_s=60.0),
                               fold_free_run=[], saturation=None, held_out_hours=hours)

    (w,) = fit_warnings(report([3.5] * 20))
    assert w.startswith("the held-out data are the last 20 parts of as many segments, 3.5 h each (median)")
    assert "--validate FILE with whole days" in w
    assert fit_warnings(report([])) == [] and fit_warnings(report([3.5, 3.5])) == []
    assert fit_warnings(report([24.0] * 5)) == []


def test_the_fits_advice_for_a_simpler_structure_fits_the_model(coil_fit):
    """Fewer output lags is advised only to a model that has more than one."""
    from types import SimpleNamespace

    from incipient.io.fit import _simpler

    assert "fewer output lags than its 2" in _simpler(coil_fit.model)  # t_ao at lags 1 and 2
    one = SimpleNamespace(output="p", antecedents=(("n", 1), ("q", 1), ("p", 1)))
    assert "output lags" not in _simpler(one) and "fewer sets or input lags" in _simpler(one)


def test_the_fits_channel_line_says_what_its_gain_is(coil_fit):
    """The fault channel's gain is said in the output's and the channel's terms: per unit of the channel for an
    offset, the output's move for a 1 % share lost for a gain fault."""
    from incipient.faults import FaultTerms
    from incipient.io.fit import report_lines

    span = coil_fit.model.variables[coil_fit.model.output].hi - coil_fit.model.variables[coil_fit.model.output].lo
    g = abs(coil_fit.channel.median_gain)
    offset = [x for x in report_lines(coil_fit, span) if "fault channel" in x][0]
    assert f"steady-state change of 't_ao' per unit of {coil_fit.channel.channel!r}" in offset
    gain = [x for x in report_lines(coil_fit, span, FaultTerms("gain")) if "fault channel" in x][0]
    assert f"lost moves 't_ao' by {0.01 * g:.3g}" in gain
