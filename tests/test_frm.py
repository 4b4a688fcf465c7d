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
