import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from incipient import HammersteinPlant, Ramp, SlidingModeFaultEstimator, actuator_fault
from incipient.models import FuzzyRelationalModel, FuzzyVariable
from incipient.models.fuzzy_sets import triangular_memberships

U_BREAKS = (0.0, 0.02, 0.05, 0.1, 0.17, 0.26, 0.38, 0.52, 0.7, 0.85, 1.0)  # denser near closed


def _hammerstein_data(n_model, seed, plant=HammersteinPlant()):
    """Multi-level random steps on u, held for whole 10 s samples (60-600 s), sampled at 10 s."""
    rng = np.random.default_rng(seed)
    levels = []
    while len(levels) < n_model:
        levels += [rng.uniform(0.0, 1.0)] * int(rng.integers(6, 60))
    u = np.repeat(np.array(levels[:n_model]), 10)
    r = plant.simulate(n_model * 10.0, u, dt_s=1.0)
    return {"u": r.u[::10], "y": r.y[::10]}


def _model(**kw):
    return FuzzyRelationalModel(
        output="y", antecedents=(("u", 1), ("u", 2), ("y", 1), ("y", 2)),
        variables={"u": FuzzyVariable(0.0, 1.0, U_BREAKS), "y": FuzzyVariable(0.0, 1.05, (0.0, 1.0))},
        sample_time_s=10.0, **kw,
    )


@settings(max_examples=50, deadline=None)
@given(x=st.lists(st.floats(-0.5, 1.5), min_size=1, max_size=20),
       cuts=st.lists(st.floats(0.01, 0.99), min_size=0, max_size=5, unique=True))
def test_memberships_sum_to_one(x, cuts):
    bp = np.concatenate([[0.0], np.sort(cuts), [1.0]])
    if np.any(np.diff(bp) <= 1e-6):
        return
    mu = triangular_memberships(np.array(x), bp)
    np.testing.assert_allclose(mu.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(mu >= -1e-12) and np.all(mu <= 1 + 1e-12)


def test_out_of_range_policy():
    v = FuzzyVariable(12.0, 30.0, out_of_range="error")
    with pytest.raises(ValueError, match="row 2"):
        v.normalise(np.array([15.0, 20.0, 31.0]), name="t_ao")
    xn, n_out = FuzzyVariable(12.0, 30.0).normalise(np.array([11.0, 21.0, 40.0]))
    np.testing.assert_allclose(xn, [0.0, 0.5, 1.0])
    assert n_out == 2


def test_values_clipped_to_the_ranges_are_counted_per_column():
    """The fit counts the regressor values clipped per column (each lag counting), which `fit` prints: the
    total alone does not say which column's range is too narrow."""
    d = _hammerstein_data(2000, 5)
    y = d["y"].copy()
    y[[100, 200, 300]] = 1.2  # above the output's range [0, 1.05]: at lag 1, lag 2 and as the target
    m = _model().fit({"u": d["u"], "y": y})
    assert m.clipped_columns_ == {"y": 9} and m.n_clipped_ == 9  # 3 values x (target, y(n-1), y(n-2))
    high = d["u"] + 0.5  # u beyond its range [0, 1] now, read at lags 1 and 2 (rows from max_lag = 2 on)
    m.partial_fit({"u": high, "y": d["y"]})
    assert m.clipped_columns_ == {"y": 9, "u": int((high[1:-1] > 1.0).sum() + (high[:-2] > 1.0).sum())}
    assert sum(m.clipped_columns_.values()) == m.n_clipped_


def test_free_run_accuracy_on_held_out_data():
    train, test = _hammerstein_data(100_000, 1), _hammerstein_data(20_000, 2)
    m = _model().fit(train)
    span = np.ptp(test["y"])
    # measured: 0.50 % of the output range in free run
    assert m.score(test, "free-run") / span < 0.01
    assert m.n_confidences_clipped_ == 0
    R = m.R_
    assert np.all((R >= 0) & (R <= 1))
    np.testing.assert_allclose(R.sum(axis=1), 1.0, atol=1e-12)


def test_batch_and_recursive_agree():
    data = _hammerstein_data(3000, 3)
    batch = _model(initial_covariance=1e3).fit(data)
    rec = _model(initial_covariance=1e3, forgetting=1.0, trace_max=1e12).partial_fit(data)
    # GRLS with P(0) = delta I and lambda = 1 minimises the same ridge criterion as the batch solve
    np.testing.assert_allclose(rec.theta_, batch.theta_, atol=1e-6)


def test_partial_fit_in_chunks_equals_one_call():
    data = _hammerstein_data(2000, 4)
    one = _model(forgetting=0.999).partial_fit(data)
    two = _model(forgetting=0.999)
    # chunks overlap by max_lag rows so every regressor row is used once
    two.partial_fit({k: v[:1000] for k, v in data.items()})
    two.partial_fit({k: v[998:] for k, v in data.items()})
    np.testing.assert_allclose(two.theta_, one.theta_, atol=1e-9)
    # the chunk boundary moves where the deferred corrections are folded into P, which changes only the
    # order of the floating-point sums: agreement to 1e-12 of P's scale (P starts at 1e6 I)
    np.testing.assert_allclose(two.P_, one.P_, rtol=1e-9, atol=1e-12 * np.abs(one.P_).max())


def test_grls_run_is_the_eq4_recursion():
    """The fast GRLS (deferred rank-one corrections, BLAS folds) equals the step-by-step Eq. 4 form."""
    from incipient.kernels import frm as K

    data = _hammerstein_data(1500, 9)
    fast = _model(forgetting=0.995, trace_max=5e6).partial_fit(data)
    ref = _model(forgetting=0.995, trace_max=5e6)
    X, T, _, _ = ref._regressors(data)
    _, strides, bp, bp_off = ref._grid()
    P = ref.initial_covariance * np.eye(ref.n_rules)
    theta = np.full((ref.n_rules, ref.n_output_sets), 1.0 / ref.n_output_sets)
    idx, w, scratch = np.empty(1 << X.shape[1], np.int64), np.empty(1 << X.shape[1]), np.empty(ref.n_rules)
    errors = np.empty(X.shape[0])
    for k in range(X.shape[0]):
        K.fire(X[k], bp, bp_off, strides, idx, w)
        errors[k] = K.grls_update(P, theta, idx, w, T[k], 0.995, 5e6, scratch)
    np.testing.assert_allclose(fast.theta_, theta, atol=1e-8)
    # entries of P come down from 1e6 by cancellation; both orders of summation round at ~1e-12 of that
    np.testing.assert_allclose(fast.P_, P, rtol=1e-8, atol=1e-10 * np.abs(P).max())
    np.testing.assert_allclose(fast.last_errors_, errors, atol=1e-8)


def test_partial_fit_after_fit_continues_the_batch_solution():
    """fit keeps P = (G + I/delta)^-1: batch on A then GRLS (lambda = 1) on B is batch on A and B."""
    data = _hammerstein_data(4000, 12)
    cut, L = 2500, 2
    part_a = {k: v[:cut] for k, v in data.items()}
    part_b = {k: v[cut - L :] for k, v in data.items()}  # max_lag rows of history: every row used once
    both = _model().fit(data)
    seq = _model().fit(part_a)
    restart = _model().fit(part_a)
    seq.partial_fit(part_b)
    # P entries reach delta = 1e6 (unexcited rules); measured 1.8e-9 on theta, 1.4e-10 of P's scale
    np.testing.assert_allclose(seq.theta_, both.theta_, rtol=0, atol=1e-8)
    np.testing.assert_allclose(seq.P_, both.P_, rtol=0, atol=1e-9 * np.abs(both.P_).max())
    assert seq.n_samples_ == both.n_samples_
    np.testing.assert_allclose(seq.excitation_, both.excitation_, rtol=1e-12)
    # the covariance is what makes it work: restarting P at delta I forgets how much A weighed
    restart.P_ = None
    restart.partial_fit(part_b)
    assert np.abs(restart.theta_ - both.theta_).max() > 1e-3


def test_fit_covariance_is_the_inverse_regularised_normal_matrix():
    data = _hammerstein_data(1500, 13)
    m = _model(initial_covariance=1e3).fit(data)
    idx, w = m.firing_strengths(data)
    phi = np.zeros((idx.shape[0], m.n_rules))
    np.put_along_axis(phi, idx, w, axis=1)
    A = phi.T @ phi + np.eye(m.n_rules) / 1e3
    np.testing.assert_allclose(m.P_, np.linalg.inv(A), rtol=0, atol=1e-9 * 1e3)
    np.testing.assert_array_equal(m.P_, m.P_.T)


def test_covariance_after_fit_survives_save_load(tmp_path):
    data = _hammerstein_data(3000, 14)
    more = _hammerstein_data(1000, 15)
    m = _model(forgetting=0.999).fit(data)
    back = FuzzyRelationalModel.load(m.save(tmp_path / "m.npz"))
    np.testing.assert_array_equal(back.P_, m.P_)
    assert back.trace_max is None and back.trace_bound == m.trace_bound
    m.partial_fit(more)
    back.partial_fit(more)
    np.testing.assert_array_equal(back.theta_, m.theta_)
    np.testing.assert_array_equal(back.P_, m.P_)


def test_default_trace_bound_is_the_trace_of_p0():
    m = _model()
    assert m.trace_max is None
    assert m.trace_bound == m.n_rules * m.initial_covariance == 484e6
    assert _model(initial_covariance=10.0).trace_bound == 4840.0
    assert _model(trace_max=5e6).trace_bound == 5e6
    with pytest.raises(ValueError, match="trace_max"):
        _model(trace_max=0.0).fit(_hammerstein_data(200, 6))


def _constant_data(n, u0=0.3):
    return {"u": np.full(n, u0), "y": np.full(n, HammersteinPlant().steady_output(u0))}


def test_forgetting_never_winds_up_at_the_default_bound():
    """lambda < 1 on data that excite a few rules: at every step trace(P) <= n_rules * delta (checked on the
    step-by-step Eq. 4 form), and after a batch fit too; without the bound the same data wind P up."""
    from incipient.kernels import frm as K

    small = FuzzyRelationalModel(output="y", antecedents=(("u", 1), ("y", 1)),
                                 variables={"u": FuzzyVariable(0.0, 1.0), "y": FuzzyVariable(0.0, 1.05)},
                                 forgetting=0.98, initial_covariance=10.0)
    X, T, _, _ = small._regressors(_constant_data(3000))
    _, strides, bp, bp_off = small._grid()
    P = small.initial_covariance * np.eye(small.n_rules)
    theta = np.full((small.n_rules, small.n_output_sets), 0.5)
    idx, w, scratch = np.empty(4, np.int64), np.empty(4), np.empty(small.n_rules)
    bound = small.trace_bound
    traces = np.empty(X.shape[0])
    scaled = 0
    for k in range(X.shape[0]):
        K.fire(X[k], bp, bp_off, strides, idx, w)
        before = np.trace(P)
        K.grls_update(P, theta, idx, w, T[k], 0.98, bound, scratch)
        traces[k] = np.trace(P)
        scaled += traces[k] > before
    assert traces.max() <= bound * (1 + 1e-12)
    assert scaled > 0  # forgetting did act (the trace rose on some steps)
    assert np.all(np.isfinite(theta)) and np.max(np.abs(theta)) < 10.0

    big = _model(forgetting=0.99).fit(_hammerstein_data(5000, 16))
    unbounded = _model(forgetting=0.99, trace_max=1e300).fit(_hammerstein_data(5000, 16))
    const = _constant_data(2000)
    for a in range(0, 2000, 100):
        chunk = {k: v[max(a - 2, 0) : a + 100] for k, v in const.items()}
        big.partial_fit(chunk)
        unbounded.partial_fit(chunk)
        assert np.trace(big.P_) <= big.trace_bound * (1 + 1e-9)
    assert np.all(np.isfinite(big.P_)) and np.all(np.isfinite(big.theta_))
    # what the bound prevents: measured trace 1.3e17 after 2000 steps (and nan from round-off by 2600)
    assert np.trace(unbounded.P_) > 1e6 * big.trace_bound


def test_forgetting_tracks_a_plant_change_at_the_defaults():
    """After a batch fit on one plant, GRLS on data of a changed plant (q(u) 20 % lower): with lambda < 1
    and the default bound the model follows the new plant faster than with lambda = 1.  (With the former
    fixed bound 1e6, below trace(P) after the fit, P was never divided by lambda: 0.1215 for both.)"""
    new_plant = HammersteinPlant(divisor=3.433 * 1.25)
    old = _model().fit(_hammerstein_data(20000, 1))
    after = _hammerstein_data(8000, 2, new_plant)
    test = _hammerstein_data(5000, 3, new_plant)
    scores = {}
    for lam in (1.0, 0.999):
        m = copy.deepcopy(old)
        m.forgetting = lam
        m.partial_fit(after)
        assert np.trace(m.P_) <= m.trace_bound * (1 + 1e-9)
        scores[lam] = m.score(test, "free-run")
    # measured: free-run RMSE 0.122 with lambda = 1, 0.065 with lambda = 0.999 (0.164 before any update)
    assert scores[0.999] < 0.7 * scores[1.0]


def test_save_load_round_trip(tmp_path):
    data = _hammerstein_data(3000, 5)
    m = _model().fit(data)
    back = FuzzyRelationalModel.load(m.save(tmp_path / "m.npz"))
    np.testing.assert_array_equal(back.R_, m.R_)
    np.testing.assert_array_equal(back.predict(data, "free-run"), m.predict(data, "free-run"))


def test_grls_does_not_wind_up_on_non_exciting_data():
    # 10^6 steps of constant data with lambda = 0.98: plain RLS would scale P by 0.98^-10^6 in the
    # unexcited directions; the bounded-trace scheme keeps trace(P) at most max(trace P(0), trace_max)
    m = FuzzyRelationalModel(output="y", antecedents=(("u", 1), ("y", 1)),
                             variables={"u": FuzzyVariable(0.0, 1.0), "y": FuzzyVariable(0.0, 1.05)},
                             forgetting=0.98, initial_covariance=10.0, trace_max=1e3)
    n = 1_000_000
    data = {"u": np.full(n, 0.3), "y": np.full(n, HammersteinPlant().steady_output(0.3))}
    m.partial_fit(data)
    assert np.all(np.isfinite(m.P_)) and np.all(np.isfinite(m.theta_))
    assert np.trace(m.P_) <= 1e3 * (1 + 1e-9)
    assert np.max(np.abs(m.theta_)) < 10.0
    assert m.unvisited_.sum() >= 0.8 * m.n_rules  # reported: constant data excite few rules


def test_frsmo_estimates_actuator_fault_with_identified_model():
    plant = HammersteinPlant()
    m = _model().fit(_hammerstein_data(100_000, 1))
    est = SlidingModeFaultEstimator(m)
    r = plant.simulate(10_000.0, 0.3, dt_s=1.0, fault=actuator_fault(Ramp(1e-6)))
    res = est.run(r.y, r.u[::10], fault=r.fault)
    assert 0.0 < res.f_hat[-1] < 2 * res.fault[-1]
    assert res.metrics()["rmse"] < 0.6 * res.fault[-1]
    assert res.rmse() == res.metrics()["rmse"]  # as OlfesResult.rmse()
    # the inputs by name, as a model takes them, give the same run; a mapping without one names it
    by_name = est.run(r.y, {"u": r.u[::10]}, fault=r.fault)
    assert np.array_equal(by_name.f_hat, res.f_hat)
    with pytest.raises(ValueError, match=r"exog: a mapping of columns lacks the model's input\(s\) \['u'\]"):
        est.run(r.y, {"v": r.u[::10]})


@pytest.mark.parametrize("kw, match", [({"forgetting": 0.0}, "forgetting"), ({"forgetting": 1.5}, "forgetting"),
                                       ({"composition": "min-max"}, "composition")])
def test_bad_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        _model(**kw).fit(_hammerstein_data(200, 6))


def test_bad_data():
    good = _hammerstein_data(200, 7)
    with pytest.raises(ValueError, match="equal lengths"):
        _model().fit({"u": good["u"], "y": good["y"][:-1]})
    bad = dict(good, y=good["y"].copy())
    bad["y"][50] = np.nan
    with pytest.raises(ValueError, match="index 50"):
        _model().fit(bad)
    with pytest.raises(ValueError, match="too few samples"):
        _model().fit({k: v[:5] for k, v in good.items()})
    with pytest.raises(ValueError, match="no column 'u'"):
        _model().fit({"y": good["y"]})


def _tiny(composition, defuzz):
    """One antecedent u(n-1) with sets at 0, 0.5, 1; three output sets at 0, 0.5, 1 on y in [0, 1]."""
    return FuzzyRelationalModel(output="y", antecedents=(("u", 1),),
                                variables={"u": FuzzyVariable(0.0, 1.0, (0.0, 0.5, 1.0)), "y": FuzzyVariable(0.0, 1.0)},
                                output_sets=FuzzyVariable(0.0, 1.0, (0.0, 0.5, 1.0)),
                                composition=composition, defuzzification=defuzz)


@pytest.mark.parametrize("composition", ["sum-product", "max-min", "max-product"])
@pytest.mark.parametrize("defuzz", ["height", "cog"])
def test_compositions_and_defuzzification_by_hand(composition, defuzz):
    rng = np.random.default_rng(0)
    m = _tiny(composition, defuzz).fit({"u": rng.uniform(0, 1, 400), "y": rng.uniform(0, 1, 400)})
    R = np.array([[0.7, 0.3, 0.0], [0.1, 0.6, 0.3], [0.0, 0.2, 0.8]])
    m.R_ = R
    u = 0.3  # fires set 0 with 0.4 and set 1 with 0.6
    w = np.array([0.4, 0.6])
    Y = {"sum-product": w @ R[:2],
         "max-min": np.max(np.minimum(w[:, None], R[:2]), axis=0),
         "max-product": np.max(w[:, None] * R[:2], axis=0)}[composition]
    c, a = np.array([0.0, 0.5, 1.0]), np.array([0.25, 0.5, 0.25])  # half triangles at the ends
    expected = Y @ c / Y.sum() if defuzz == "height" else (Y * a) @ c / (Y * a).sum()
    got = m.predict({"u": np.array([u, u]), "y": np.array([0.0, 0.0])}, "one-step")
    np.testing.assert_allclose(got, [expected], atol=1e-12)


def test_firing_strengths_per_sample():
    m = _model().fit(_hammerstein_data(3000, 3))
    data = _hammerstein_data(50, 8)
    idx, w = m.firing_strengths(data)
    assert idx.shape == w.shape == (48, 16)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(w >= 0) and np.all((idx >= 0) & (idx < m.n_rules))
    # row k fires the rule of its own sets: u(n-1) in segment s -> rules s and s+1 along the first axis
    sizes = [m.variables[v].n_sets for v, _ in m.antecedents]
    seg_u = np.searchsorted(U_BREAKS, data["u"][1], side="left") - 1
    first_axis = np.unravel_index(idx[0], sizes)[0]
    assert set(first_axis) == {max(seg_u, 0), max(seg_u, 0) + 1}


def test_unvisited_rules_are_filled_and_flagged():
    """Data with u only below 0.4: rules for large u are never excited; they are filled from neighbours,
    reported in ``unvisited_``, and predictions there are finite and flagged by unvisited_fraction."""
    rng = np.random.default_rng(1)
    levels = np.repeat(rng.uniform(0.0, 0.4, 400), 25)
    r = HammersteinPlant().simulate(levels.size * 1.0, levels, dt_s=1.0)
    m = _model().fit({"u": r.u[::10], "y": r.y[::10]})
    assert 0 < m.unvisited_.sum() < m.n_rules
    high = _hammerstein_data(300, 11)
    high["u"] = np.clip(high["u"] + 0.5, 0, 1)
    frac = m.unvisited_fraction(high)
    assert np.all(np.isfinite(m.predict(high, "one-step")))
    assert frac.max() > 0.5 and np.all((frac >= 0) & (frac <= 1 + 1e-12))
    assert np.all((m.R_ >= 0) & (m.R_ <= 1))
    np.testing.assert_allclose(m.R_.sum(axis=1), 1.0, atol=1e-12)


def test_data_that_excite_nothing_in_range_are_an_error():
    m = FuzzyRelationalModel(output="y", antecedents=(("u", 1),),
                             variables={"u": FuzzyVariable(0.0, 1.0, out_of_range="error"), "y": FuzzyVariable(0.0, 1.0)})
    with pytest.raises(ValueError, match="outside"):
        m.fit({"u": np.full(100, 2.0), "y": np.full(100, 0.5)})


def test_rule_weights_give_the_composition_and_defuzzification_output():
    import incipient.kernels.frm as K

    rng = np.random.default_rng(3)
    for defuzz in (K.HEIGHT, K.CENTRE_OF_GRAVITY):
        R = rng.random((16, 3))
        R[5] = 0.0  # a rule of no output: 0.5 when every fired rule is such
        centres, areas = np.array([0.0, 0.5, 1.0]), np.array([0.25, 0.5, 0.25])
        rw = K.rule_weights(R, centres, areas, defuzz)
        out = np.empty(3)
        for _ in range(200):
            idx = rng.choice(16, 4, replace=False).astype(np.int64)
            w = rng.random(4)
            w /= w.sum()
            ref = K.compose_defuzzify(idx, w, R, centres, areas, K.SUM_PRODUCT, defuzz, out)
            num, den = float(np.dot(w, rw[idx, 0])), float(np.dot(w, rw[idx, 1]))
            assert abs(num / den - ref) <= 1e-14
        idx = np.array([5, 5, 5, 5], dtype=np.int64)
        assert K.compose_defuzzify(idx, np.full(4, 0.25), R, centres, areas, K.SUM_PRODUCT, defuzz, out) == 0.5
