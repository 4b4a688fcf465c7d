import numpy as np
import pytest

from incipient import (
    HammersteinModel, HammersteinPlant, HysteresisRelay, Ramp, SignSwitching, SlidingModeFaultEstimator,
    Step, actuator_fault, sensor_fault,
)
from incipient.blocks import low_pass

PLANT = HammersteinPlant()
MODEL = HammersteinModel.ideal(PLANT, 10.0)


def _data(est, duration=3000.0, fault=None):
    fault = actuator_fault(Ramp(1e-6)) if fault is None else fault
    r = PLANT.simulate(duration, 0.3, dt_s=est.step_s, fault=fault)
    return r, r.y, r.u[:: est.substeps].reshape(-1, 1)


ESTIMATORS = [
    SlidingModeFaultEstimator(MODEL),
    SlidingModeFaultEstimator(MODEL, mode="single-rate"),
    SlidingModeFaultEstimator(MODEL, c1=5.0, switching=HysteresisRelay(), mode="multi-rate"),
    SlidingModeFaultEstimator(MODEL, fault_channel="output", fine_step_s=2.0),
]


@pytest.mark.parametrize("est", ESTIMATORS, ids=["multi", "single", "relay", "output-channel"])
def test_whole_equals_split_equals_step_by_step(est):
    _, y, u = _data(est)
    m = est.substeps
    s0 = est.initial_state(y[0], u[0])
    whole, s_whole = est.update(y, u, s0)
    k = 97  # split at an arbitrary model sample
    a, s1 = est.update(y[: k * m], u[:k], s0)
    b, s2 = est.update(y[k * m :], u[k:], s1)
    for name in whole:
        np.testing.assert_allclose(np.concatenate([a[name], b[name]]), whole[name], rtol=0, atol=1e-12)
    state = s0
    steps = []
    for j in range(u.shape[0]):
        out, state = est.update(y[j * m : (j + 1) * m], u[j : j + 1], state)
        steps.append(out["f_hat"])
    np.testing.assert_allclose(np.concatenate(steps), whole["f_hat"], rtol=0, atol=1e-12)
    for field in ("model", "rf", "aaf", "fef", "mem"):
        np.testing.assert_allclose(getattr(state, field), getattr(s_whole, field), atol=1e-12)
    assert state.t_s == pytest.approx(s_whole.t_s)


@pytest.mark.parametrize("method", ["zoh", "tustin"])
@pytest.mark.parametrize("channel", ["u", "output"])
def test_single_rate_model_output_against_lfilter_reference(method, channel):
    """The compiled loop's model output, rebuilt outside it: the injection v(k) = G_n AaF(nu)(k-1) from the
    loop's own nu, Eq. 27 on the saturated u + v, then scipy's lfilter through G(z).  'zoh' has b[0] = 0
    (the loop reads y_d before q(u), a strictly proper shortcut); 'tustin' has b[0] != 0 (the general step)."""
    from scipy import signal

    model = HammersteinModel.ideal(PLANT, 10.0, method=method)
    assert (model.transfer.b[0] == 0.0) == (method == "zoh")
    est = SlidingModeFaultEstimator(model, mode="single-rate", fault_channel=channel, injection_gain=0.8,
                                    c1=5.0 if channel == "output" else 500.0)
    fault = actuator_fault(Step(0.05, 300.0)) if channel == "u" else sensor_fault(Step(0.05, 300.0))
    _, y, u = _data(est, duration=4000.0, fault=fault)
    s0 = est.initial_state(y[0], u[0])
    out, _ = est.update(y, u, s0)
    assert np.ptp(out["nu"]) > 0  # the injection is active
    aaf = est.aaf.discretise(est.step_s, est.discretisation)
    aaf_out, _ = signal.lfilter(aaf.b, aaf.a, out["nu"], zi=s0.aaf)
    v = est.injection_gain * np.concatenate([[0.0], aaf_out[:-1]])
    w = np.clip(u[:, 0] + (v if channel == "u" else 0.0), *model.u_range)
    q = np.log(model.scale * w + 1.0) / model.divisor
    y_d, _ = signal.lfilter(model.transfer.b, model.transfer.a, q, zi=s0.model)
    if channel == "output":
        y_d = y_d + v
    np.testing.assert_allclose(out["y_hat"], y_d, rtol=0, atol=1e-12)


def test_no_fault_no_estimate():
    est = SlidingModeFaultEstimator(MODEL)
    _, y, u = _data(est, fault=actuator_fault(Step(0.0)))
    res = est.run(y, u)
    # sign(S) has no dead zone: round-off starts a limit cycle whose offset (the curvature of q) is the
    # method's floor; measured 6.5e-4 over 3000 s, an order below the Table 1 fault at 10 000 s (0.01)
    # the limit cycle's output error, measured 0.014, stays bounded
    assert np.max(np.abs(res.f_hat)) < 1e-3
    assert np.max(np.abs(res.e)) < 0.02


def test_step_fault_estimate_converges():
    # A step actuator fault of 0.02 at t = 100 s with a faster FEF, 1/(600 s + 1)^2: once settled the
    # estimate averages 0.0238 -- the limit cycle's offset through the concave q(u) (§4.3) -- so within 25 %.
    est = SlidingModeFaultEstimator(MODEL, fef=low_pass(600.0, 2))
    r, y, u = _data(est, duration=20000.0, fault=actuator_fault(Step(0.02, 100.0)))
    res = est.run(y, u, fault=r.fault)
    tail = res.t_s > 10000.0
    assert abs(np.mean(res.f_hat[tail]) - 0.02) < 0.005


def test_table1_tracks_the_ramp_with_the_filter_lag():
    # Table 1 case: the estimate follows the ramp but lags it by the FEF (2 x 3600 s) and AaF.
    est = SlidingModeFaultEstimator(MODEL)
    r, y, u = _data(est, duration=10000.0)
    res = est.run(y, u, fault=r.fault)
    m = res.metrics()
    assert 0.0 < res.f_hat[-1] < res.fault[-1]
    assert m["rmse"] < 0.5 * res.fault[-1]


def test_sensor_fault_through_output_channel():
    # no plant dynamics in this channel, so a small c1 (S = 5 de/dt + e); measured mean 0.0484
    est = SlidingModeFaultEstimator(MODEL, c1=5.0, fault_channel="output", fef=low_pass(600.0, 2))
    r, y, u = _data(est, duration=15000.0, fault=sensor_fault(Step(0.05, 100.0)))
    res = est.run(y, u, fault=r.fault)
    assert abs(np.mean(res.f_hat[res.t_s > 10000.0]) - 0.05) < 0.005


def test_result_round_trip(tmp_path):
    est = SlidingModeFaultEstimator(MODEL)
    r, y, u = _data(est, duration=500.0)
    res = est.run(y, u, fault=r.fault)
    df = res.to_dataframe()
    assert list(df.columns) == ["t_s", "fault", "f_hat", "e", "s", "nu", "y", "y_hat"]
    back = type(res).load(res.save(tmp_path / "run.parquet"))
    np.testing.assert_array_equal(back.f_hat, res.f_hat)
    assert back.settings["c1"] == 500.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"c1": -1.0}, "c1"),
        ({"c2": -0.5}, "c2"),
        ({"c1": 0.0, "c2": 0.0}, "c1 and c2"),
        ({"fine_step_s": 3.0}, "whole multiple"),
        ({"fine_step_s": 0.0}, "fine_step_s"),
        ({"fault_channel": "m_air"}, "fault_channel"),
        ({"mode": "fast"}, "mode"),
        ({"fault_gain": 0.0}, "fault_gain"),
    ],
)
def test_bad_settings(kwargs, match):
    """Settings are validated once, when the estimator is made (not on first use)."""
    with pytest.raises(ValueError, match=match):
        SlidingModeFaultEstimator(MODEL, **kwargs)


@pytest.mark.parametrize("bad", [0.0, -0.5])
def test_bad_gain(bad):
    with pytest.raises(ValueError, match="M"):
        SignSwitching(bad)


def test_bad_relay():
    with pytest.raises(ValueError, match="switch_off"):
        HysteresisRelay(switch_on=-0.1, switch_off=0.1)


def test_non_finite_signal_is_rejected_with_index():
    est = SlidingModeFaultEstimator(MODEL)
    _, y, u = _data(est, duration=200.0)
    y = y.copy()
    y[123] = np.inf
    with pytest.raises(ValueError, match="index 123"):
        est.run(y, u)


def test_wrong_lengths():
    est = SlidingModeFaultEstimator(MODEL)
    _, y, u = _data(est, duration=200.0)
    with pytest.raises(ValueError, match="fine steps per model sample"):
        est.run(y[:-3], u)
