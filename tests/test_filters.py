import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from incipient.blocks import first_order_lag, lead_lag, low_pass


def test_low_pass_zoh_matches_analytic_pole():
    # ZOH of 1/(tau s + 1) at dt: pole exp(-dt/tau), zero-free numerator 1 - exp(-dt/tau) (textbook)
    f = low_pass(200.0, 1).discretise(1.0)
    p = np.exp(-1.0 / 200.0)
    np.testing.assert_allclose(f.a, [1.0, -p], rtol=1e-12)
    np.testing.assert_allclose(f.b, [0.0, 1.0 - p], rtol=1e-12, atol=1e-15)
    assert f.dc_gain == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("method", ["zoh", "tustin"])
@pytest.mark.parametrize("tf", [low_pass(3600.0, 2), low_pass(50.0, 3), first_order_lag(10.0, 2.0),
                                lead_lag(30.0, 120.0, 1.5)])
def test_filter_matches_scipy_lfilter(tf, method):
    f = tf.discretise(1.0, method)
    u = np.random.default_rng(0).normal(size=500)
    zi = f.initial_state(0.3)
    y, zf = f.filter(u, zi)
    y_ref, zf_ref = signal.lfilter(f.b, f.a, u, zi=zi)
    np.testing.assert_allclose(y, y_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(zf, zf_ref, rtol=1e-12, atol=1e-14)


def test_tustin_differs_from_zoh_and_keeps_dc_gain():
    z = low_pass(20.0, 2).discretise(5.0, "zoh")
    t = low_pass(20.0, 2).discretise(5.0, "tustin")
    assert not np.allclose(z.b, t.b)
    assert t.dc_gain == pytest.approx(1.0, rel=1e-12)


def test_initial_state_is_steady_state():
    f = low_pass(100.0, 2).discretise(1.0)
    y, _ = f.filter(np.full(50, 2.5), f.initial_state(2.5))
    np.testing.assert_allclose(y, 2.5, rtol=1e-10)


@settings(max_examples=30, deadline=None)
@given(split=st.integers(min_value=0, max_value=200), order=st.integers(min_value=1, max_value=3))
def test_whole_equals_split_equals_step_by_step(split, order):
    f = low_pass(37.0, order).discretise(1.0)
    u = np.sin(np.arange(200) * 0.1) + 0.01 * np.arange(200)
    z0 = f.initial_state(0.7)
    y_whole, z_whole = f.filter(u, z0)
    y1, z1 = f.filter(u[:split], z0)
    y2, z2 = f.filter(u[split:], z1)
    np.testing.assert_allclose(np.concatenate([y1, y2]), y_whole, rtol=0, atol=1e-12)
    np.testing.assert_allclose(z2, z_whole, rtol=0, atol=1e-12)
    z = z0
    ys = []
    for uk in u:
        yk, z = f.step(uk, z)
        ys.append(yk)
    np.testing.assert_allclose(ys, y_whole, rtol=0, atol=1e-12)


def test_state_is_not_mutated():
    f = low_pass(10.0, 2).discretise(1.0)
    z0 = f.initial_state(1.0)
    before = z0.copy()
    f.filter(np.zeros(10), z0)
    f.step(3.0, z0)
    np.testing.assert_array_equal(z0, before)


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), float("inf")])
def test_bad_time_constant(bad):
    with pytest.raises(ValueError, match="tau_s"):
        low_pass(bad, 1)


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_bad_sample_time(bad):
    with pytest.raises(ValueError, match="dt"):
        low_pass(10.0).discretise(bad)


def test_bad_order_and_method():
    with pytest.raises(ValueError, match="order"):
        low_pass(10.0, 0)
    with pytest.raises(ValueError, match="method"):
        low_pass(10.0).discretise(1.0, "euler")


def test_non_finite_input_names_index():
    f = low_pass(10.0).discretise(1.0)
    u = np.zeros(10)
    u[7] = np.nan
    with pytest.raises(ValueError, match="index 7"):
        f.filter(u)
