"""Gain faults (a share lost): the injection scales the fault channel, u (1 + v) or y_hat (1 + v).

Checked: the offset kind is today's estimator bit for bit; a gain fault under a swinging load is tracked
with a small daily spread where the offset estimate waves; a gain channel on an input sitting at zero has
no authority; chunked runs and a saved and resumed monitor equal one run; configuration errors.
"""

import copy
import tomllib
import warnings

import numpy as np
import pandas as pd
import pytest

from incipient import HammersteinModel, HammersteinPlant, SlidingModeFaultEstimator
from incipient.blocks.filters import low_pass
from incipient.faults import FaultTerms, Step, actuator_fault
from incipient.io import ModelConfig
from incipient.io.schema import ConfigError
from incipient.kernels.estimator import inject
from incipient.monitor import FaultMonitor, MonitorSpec
from incipient.monitor.store import load_unit, save_unit
from incipient.plants import validation as V
from incipient.plants.heating_coil_capacity import CapacityLossFault, simulate_heating_coil_capacity
from incipient.trust import EstimateTrust, FaultChannelError, ValidityRule, check_fault_channel
from incipient.trust.channel import channel_sensitivity
from incipient.trust.fitting import FitOptions, fit_for_estimation, run_on_record
from incipient.trust.validity import sample_validity
from incipient.units import DAY_S, HOUR_S

T_S = 10.0


def _daily_spread(t, f, valid, t0):
    """Per day from ``t0``: max - min of the hourly means of ``f`` over its valid samples."""
    out = []
    for d in range(int(np.ceil(t0 / DAY_S)), int(t[-1] // DAY_S)):
        means = [f[s].mean() for h in range(24)
                 if (s := valid & (t >= d * DAY_S + h * HOUR_S) & (t < d * DAY_S + (h + 1) * HOUR_S)).sum() >= 10]
        if len(means) >= 6:
            out.append(max(means) - min(means))
    return np.asarray(out)


def _hammerstein_run(kind, fault_kind, days=5.0, size=-0.1, **kw):
    """A Hammerstein plant whose control signal swings daily (0.15-0.75), a constant actuator fault of
    ``fault_kind`` from 0.5 days, estimated with an estimator of ``kind`` (ideal model)."""
    plant = HammersteinPlant()
    r = plant.simulate(days * DAY_S, lambda t: 0.45 + 0.3 * np.sin(2 * np.pi * t / DAY_S), dt_s=T_S,
                       fault=actuator_fault(Step(size, 0.5 * DAY_S), kind=fault_kind))
    settings = dict(mode="single-rate", c1=5.0, c2=1.0, aaf=low_pass(2000.0, 1), injection_gain=0.3)
    settings.update(kw)
    est = SlidingModeFaultEstimator(HammersteinModel.ideal(plant, T_S), fault_kind=kind, **settings)
    return r, est, est.run(r.y, r.u.reshape(-1, 1), fault=r.fault)


# ------------------------------------------------------------------------------ the offset kind unchanged
def test_inject_offset_is_the_sum_bit_for_bit_and_gain_the_product():
    rng = np.random.default_rng(0)
    x, v = rng.normal(0, 10, 2000), rng.normal(0, 0.3, 2000)
    assert all(inject(a, b, 0.0) == a + b for a, b in zip(x, v))  # x + v (1 + 0 (x - 1)) is x + v exactly
    np.testing.assert_allclose([inject(a, b, 1.0) for a, b in zip(x, v)], x * (1.0 + v), rtol=1e-14)


def test_offset_kind_is_the_default_estimator_exactly():
    plant = HammersteinPlant()
    r = plant.simulate(DAY_S, 0.4, dt_s=1.0, fault=actuator_fault(Step(0.05, 3600.0)))
    model = HammersteinModel.ideal(plant, T_S)
    for mode in ("single-rate", "multi-rate"):
        default = SlidingModeFaultEstimator(model, mode=mode)
        offset = SlidingModeFaultEstimator(model, mode=mode, fault_kind="offset")
        m = default.substeps
        n = (len(r.y) // m) * m
        y, u = (r.y[:n], r.u[:n:m].reshape(-1, 1)) if m > 1 else (r.y[::10], r.u[::10].reshape(-1, 1))
        a = default.run(y, u)
        b = offset.run(y, u)
        assert np.array_equal(a.f_hat, b.f_hat) and np.array_equal(a.y_hat, b.y_hat)
        assert np.abs(a.f_hat).max() > 0.0
    # an estimator dict written before the kind existed loads as an offset channel
    d = default.to_dict()
    d.pop("fault_kind")
    assert SlidingModeFaultEstimator.from_dict(model, d).fault_kind == "offset"
    assert SlidingModeFaultEstimator.from_dict(model, offset.to_dict()).to_dict() == offset.to_dict()


# ---------------------------------------------------------------------------- tracking under a swinging load
def test_hammerstein_gain_fault_is_flat_where_the_offset_estimate_waves():
    r, _, gain = _hammerstein_run("gain", "gain")
    _, _, offset = _hammerstein_run("offset", "gain", injection_gain=0.2)
    t = gain.t_s
    sel = t >= 2 * DAY_S
    f_gain = gain.f_hat[sel].mean()
    # the plant passes u (1 - 0.1): the estimate is the fraction, to within 10 % (measured -0.095)
    assert -0.11 < f_gain < -0.09
    spread_gain = _daily_spread(t, gain.f_hat, np.ones(t.size, bool), 2 * DAY_S)
    spread_offset = _daily_spread(t, offset.f_hat, np.ones(t.size, bool), 2 * DAY_S)
    # measured: the gain estimate's daily spread ~1e-5 against the offset estimate's ~0.04 (its additive
    # equivalent -0.1 u swings with u from -0.015 to -0.075)
    assert spread_gain.max() < 0.01 * abs(f_gain)
    assert spread_offset.mean() > 0.3 * abs(offset.f_hat[sel].mean())


@pytest.fixture(scope="module")
def heating_coil():
    """The heating-coil example configuration fitted (no refinement) on 14 fault-free days."""
    raw = tomllib.loads(V.example_config("heating-coil-capacity").read_text())
    cfg = ModelConfig.from_dict(raw)
    model = cfg.model()
    train = V.simulate("heating-coil-capacity", 14, seed=11, fault=False)
    report = fit_for_estimation(model, cfg.segments(train.measured(), model), cfg.estimator,
                                options=FitOptions(refine=False, weak_fraction=cfg.validity["weak_fraction"]))
    return cfg, report


def test_heating_coil_capacity_loss_tracked_with_a_small_daily_spread(heating_coil):
    cfg, report = heating_coil
    est = cfg.estimator(report.model)
    assert est.fault_kind == "gain" and report.rule.fault_kind == "gain"
    rec = simulate_heating_coil_capacity(12, seed=5, fault=CapacityLossFault(1.0, 1e3, 0.10))
    t, f, valid, _ = run_on_record(est, report.rule, rec.columns)
    settled = valid & (t >= 4 * DAY_S)
    # measured (14 training days, no refinement, seed 5): mean 0.085, daily spread 11 % of the fault
    assert 0.07 < f[settled].mean() < 0.115
    spread = _daily_spread(t, f, valid, 4 * DAY_S)
    assert spread.mean() < 0.2 * 0.10
    # the same data through an offset channel in command units: its estimate waves with the load
    raw = copy.deepcopy(cfg.raw)
    raw["fault"] = {"column": "valve_command", "gain": -1.0, "injection_gain": 0.1}
    off_cfg = ModelConfig.from_dict(raw)
    off = off_cfg.estimator(report.model)
    off_rule = ValidityRule("valve_command", 1.0, None)
    t, f_off, valid_off, _ = run_on_record(off, off_rule, rec.columns)
    spread_off = _daily_spread(t, f_off, valid_off, 4 * DAY_S)
    level = f_off[valid_off & (t >= 4 * DAY_S)].mean()
    assert level > 0 and spread_off.mean() > 0.4 * level  # measured 0.62 of its level
    assert spread.mean() / 0.10 < 0.5 * spread_off.mean() / level


# ------------------------------------------------------------------------------------------- authority
def test_gain_channel_on_an_input_at_zero_has_no_authority(heating_coil):
    cfg, report = heating_coil
    model = report.model
    rec = simulate_heating_coil_capacity(2, seed=3, fault=False)
    data = {c: np.asarray(rec[c], dtype=float).copy() for c in model.variables}
    data["valve_command"][1000:2000] = 0.0  # the valve shut
    offset_gain = channel_sensitivity(model, data, "valve_command", "offset")
    gain = channel_sensitivity(model, data, "valve_command", "gain")
    L = model.max_lag
    shut = np.zeros(len(data["valve_command"]) - L, dtype=bool)
    shut[1000 - L + 1:2000 - L] = True  # rows whose lag-1 command is 0
    assert np.all(gain[shut] == 0.0) and (offset_gain[shut] > 0.0).mean() > 0.9
    rule = report.rule
    assert rule.fault_kind == "gain" and rule.authority_floor > 0
    parts = sample_validity(model, rule, data, L)
    assert not parts["authority"][shut].any() and not parts["gate"][shut].any()
    assert parts["authority"][~shut].mean() > 0.8
    # where the input never leaves zero the fit-time check refuses the channel
    still = {**data, "valve_command": np.zeros_like(data["valve_command"])}
    with pytest.raises(FaultChannelError, match=r"'valve_command': the input has the injection's sign of effect on "
                                                 r"only 0 %.*at zero or without effect"):
        check_fault_channel(model, still, "valve_command", 0.5, kind="gain")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an offset at a shut valve still has its effect: no refusal
        check_fault_channel(model, still, "valve_command", 0.5, kind="offset")


def test_output_gain_sensitivity_is_the_output():
    cfg = ModelConfig.from_dict(tomllib.loads(V.example_config("heating-coil-capacity").read_text()))
    model = cfg.model().fit(V.simulate("heating-coil-capacity", 2, seed=1, fault=False).measured())
    data = V.simulate("heating-coil-capacity", 1, seed=2, fault=False).measured()
    s = channel_sensitivity(model, data, "output", "gain")
    assert np.array_equal(s, data["t_supply_degc"].to_numpy()[model.max_lag:])


# ------------------------------------------------------------------------------------- state and resume
def test_gain_channel_chunked_equals_whole_and_monitor_resumes_bit_identically(heating_coil, tmp_path):
    cfg, report = heating_coil
    est = cfg.estimator(report.model)
    rec = simulate_heating_coil_capacity(3, seed=6, fault=CapacityLossFault(0.5, 0.1))
    df = rec.measured()
    y, exog = cfg.arrays(df, report.model)
    whole, _ = est.update(y, exog, est.initial_state(y[0], exog[0]))
    state, parts = est.initial_state(y[0], exog[0]), []
    for a, b in ((0, 700), (700, 701), (701, 2900), (2900, len(y))):
        out, state = est.update(y[a:b], exog[a:b], state)
        parts.append(out["f_hat"])
    assert np.array_equal(np.concatenate(parts), whole["f_hat"])
    assert np.abs(whole["f_hat"]).max() > 0.0
    # a monitor with the fit's trust, saved and loaded between chunks
    trust = EstimateTrust.from_fit(report.trust_dict(), est)
    assert trust.rule.fault_kind == "gain"
    spec = MonitorSpec.fe_only(est, config=cfg.raw, trust=trust)
    mon = FaultMonitor(spec)
    one, _ = mon.update(df, mon.start())
    state, pieces = mon.start(), []
    for a, b in ((0, 1500), (1500, 3000), (3000, len(df))):
        r, state = mon.update(df.iloc[a:b], state)
        save_unit(tmp_path / "u.state", spec, state)
        unit = load_unit(tmp_path / "u.state")
        assert unit.spec.estimator.fault_kind == "gain" and unit.spec.trust.rule.fault_kind == "gain"
        mon, state = FaultMonitor(unit.spec), unit.state
        pieces.append(r)
    for col in ("f_hat", "valid", "residual"):
        assert np.array_equal(np.concatenate([getattr(p, col) for p in pieces]), getattr(one, col)), col


@pytest.mark.parametrize("channel", ["u", "output"])
def test_hammerstein_gain_channel_multi_rate_in_pieces_equals_one_run(channel):
    plant = HammersteinPlant()
    est = SlidingModeFaultEstimator(HammersteinModel.ideal(plant, T_S), fault_kind="gain", fault_channel=channel,
                                    injection_gain=0.3)
    r = plant.simulate(0.5 * DAY_S, lambda t: 0.4 + 0.2 * np.sin(2 * np.pi * t / 7200.0), dt_s=1.0,
                       fault=actuator_fault(Step(-0.1, 3600.0), kind="gain"))
    y, u = r.y, r.u[::10].reshape(-1, 1)
    whole, _ = est.update(y, u, est.initial_state(y[0], u[0]))
    state, parts = est.initial_state(y[0], u[0]), []
    for a, b in ((0, 1), (1, 1234), (1234, len(u))):
        out, state = est.update(y[a * 10:b * 10], u[a:b], state)
        parts.append(out["f_hat"])
    assert np.array_equal(np.concatenate(parts), whole["f_hat"]) and np.abs(whole["f_hat"]).max() > 0.0


def test_restart_with_f_hat_held_on_a_gain_channel_starts_at_it():
    plant = HammersteinPlant()
    est = SlidingModeFaultEstimator(HammersteinModel.ideal(plant, T_S), mode="single-rate", fault_kind="gain",
                                    injection_gain=0.3)
    state = est.initial_state(plant.steady_output(0.5 * 0.9), [0.5], f_hat0=-0.1)
    u = np.full((50, 1), 0.5)
    out, _ = est.update(np.full(50, plant.steady_output(0.45)), u, state)
    assert out["f_hat"][0] == pytest.approx(-0.1, rel=1e-4)
    # the model started at u (1 + v) = 0.45, the plant's: no output error to begin with
    assert abs(out["e"][0]) < 1e-9


# --------------------------------------------------------------------------------- configuration errors
def _raw(**fault):
    raw = tomllib.loads(V.example_config("heating-coil-capacity").read_text())
    raw["fault"] = {**raw["fault"], **fault}
    return raw


def test_config_errors_of_a_gain_fault():
    ModelConfig.from_dict(_raw())
    # relay +-0.5 times G_n 2.5 lets the injection reach -1.25: 1 + v would be negative
    with pytest.raises(ValueError, match="injection_gain=2.5.*fault_kind='gain'"):
        ModelConfig.from_dict(_raw(injection_gain=2.5))
    with pytest.raises(ValueError, match="injection_gain"):
        ModelConfig.from_dict(_raw(injection_gain=-2.0))
    with pytest.raises(ConfigError, match="kind"):
        ModelConfig.from_dict(_raw(kind="scale"))
    with pytest.raises(ValueError, match="fault_kind must be 'offset' or 'gain'"):
        SlidingModeFaultEstimator(HammersteinModel.ideal(HammersteinPlant(), T_S), fault_kind="ratio")
    with pytest.raises(ValueError, match="fault_kind"):
        ValidityRule("u", fault_kind="ratio")
    assert ValidityRule.from_dict({k: v for k, v in ValidityRule("u").to_dict().items()
                                   if k != "fault_kind"}).fault_kind == "offset"


# ------------------------------------------------------------------------------------- the user's terms
def test_fault_terms_show_a_gain_fault_in_percent():
    terms = FaultTerms.from_config({"kind": "gain", "label": "air-flow loss"})
    assert terms.format(0.0912) == "air-flow loss 9.1 %" and terms.axis_label() == "air-flow loss [%]"
    assert terms.named and terms.scale == 100.0
    off = FaultTerms.from_config({"column": "m_air", "unit": "kg/s"})
    assert off.format(0.123456) == "fault 0.1235 kg/s" and off.axis_label() == "fault [kg/s]"
    assert not FaultTerms.from_config(None).named


def test_registry_lists_the_heating_coil_with_a_gain_fault_and_a_twin():
    assert "heating-coil-capacity" in V.plant_names()
    raw = tomllib.loads(V.example_config("heating-coil-capacity").read_text())
    assert raw["fault"]["kind"] == "gain"
    rec = V.simulate("heating-coil-capacity", 7, seed=4)
    twin = V.simulate("heating-coil-capacity", 7, seed=4, fault=False)
    before = rec["t_s"] < 5 * DAY_S
    for c in rec.measured_names:
        assert np.array_equal(rec[c][before], twin[c][before]), c
    after = rec["t_s"] > 6 * DAY_S
    assert np.all(twin["fault_capacity_loss"] == 0.0)
    # the lost capacity: less water through the same command, a cooler supply
    assert np.all(rec["m_water_kg_s"][after] <= twin["m_water_kg_s"][after])
    assert np.mean(rec["t_supply_true_degc"][after]) < np.mean(twin["t_supply_true_degc"][after])
    np.testing.assert_allclose(rec["fault_command_equivalent"], rec["fault_capacity_loss"] * rec["valve_command"])
    df = pd.DataFrame(rec.measured())
    assert set(df.columns) == set(rec.measured_names)


def test_estimate_and_monitor_show_name_the_fault_in_percent(heating_coil, tmp_path):
    from click.testing import CliRunner

    from incipient.cli import main

    cfg, report = heating_coil
    model_path = tmp_path / "hcc.npz"
    report.model.save(model_path, extra={"config": cfg.raw, "trust": report.trust_dict()})
    rec = simulate_heating_coil_capacity(6, seed=5, fault=CapacityLossFault(1.0, 1e3, 0.10))
    rec.measured().to_parquet(tmp_path / "test.parquet")
    runner = CliRunner()
    res = runner.invoke(main, ["estimate", "--model", str(model_path), "--data", str(tmp_path / "test.parquet"),
                               "--out", str(tmp_path / "est.csv")])
    assert res.exit_code == 0, res.output
    est = pd.read_csv(tmp_path / "est.csv", comment="#")
    k = np.flatnonzero(est["valid"].to_numpy())[-1]
    # the headline is the last valid f_hat in percent under the configured label
    assert f"valve capacity loss {100 * est['f_hat'].iloc[k]:.1f} % (last valid estimate)" in res.output
    assert (tmp_path / "est.png").stat().st_size > 0
    res = runner.invoke(main, ["monitor", "start", "--model", str(model_path), "--out", str(tmp_path / "u.state")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(main, ["monitor", "update", str(tmp_path / "u.state"), "--data", str(tmp_path / "test.parquet")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(main, ["monitor", "show", str(tmp_path / "u.state")])
    assert res.exit_code == 0, res.output
    line = next(x for x in res.output.splitlines() if x.strip().startswith("fault "))
    assert "valve capacity loss" in line and line.rstrip().endswith("%")
