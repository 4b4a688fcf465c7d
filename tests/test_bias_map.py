"""The bias map: a correction of f_hat fitted on fault-free data, judged on parts it did not see, carried
exactly by the monitor's state."""

import math

import numpy as np
import pytest

from incipient.trust.bias_map import MIN_GAIN, BiasMap, judge_bias_map, map_features

DAY = 86_400.0


class _Var:
    def __init__(self, lo, hi):
        self.lo, self.hi = lo, hi


class _Model:
    """What the map needs of a model: input names, their ranges, the sample time."""
    input_names = ("a", "b")
    variables = {"a": _Var(0.0, 1.0), "b": _Var(-10.0, 10.0)}
    sample_time_s = 60.0


def test_features_continue_exactly_from_their_state_and_the_correction_is_held_where_the_gate_is_shut():
    rng = np.random.default_rng(0)
    exog = np.column_stack([rng.uniform(0, 1, 500), rng.uniform(-10, 10, 500)])
    m = BiasMap(("a", "b"), (0.0, -10.0), (1.0, 10.0), 1800.0, (0.1, 0.5, -0.2, 0.3, 0.05))
    whole, z_end = map_features(exog, m.lo, m.hi, m.pole(60.0))
    first, z = map_features(exog[:123], m.lo, m.hi, m.pole(60.0))
    second, z2 = map_features(exog[123:], m.lo, m.hi, m.pole(60.0), z)
    np.testing.assert_array_equal(np.vstack([first, second]), whole)
    np.testing.assert_array_equal(z2, z_end)
    assert whole[0, 1] == pytest.approx(exog[0, 0]) and whole[0, 3] == pytest.approx(0.5 + exog[0, 1] / 20)
    gate = rng.uniform(size=500) > 0.3
    gate[:5] = False
    b, _, last = m.correction(exog, 60.0, gate, held=0.7)
    free = whole @ np.asarray(m.coef)
    assert np.all(b[:5] == 0.7)  # before the first open gate: the value carried in
    np.testing.assert_allclose(b[gate], free[gate], rtol=0, atol=1e-14)
    shut = np.flatnonzero(~gate[5:]) + 5
    np.testing.assert_array_equal(b[shut], b[shut - 1])  # held from the sample before
    b1, z, h = m.correction(exog[:200], 60.0, gate[:200], held=0.7)
    b2, _, h2 = m.correction(exog[200:], 60.0, gate[200:], z, h)
    np.testing.assert_array_equal(np.concatenate([b1, b2]), b)
    assert h2 == last == b[-1]
    assert BiasMap.from_dict(m.to_dict()) == m


def _records(seed, n_parts=4, n=3000, signal=1.0):
    """Fault-free runs whose f_hat is ``signal`` x a function of the slow input 'a', plus noise."""
    rng = np.random.default_rng(seed)
    runs, records, parts = [], [], []
    for p in range(n_parts):
        a = np.clip(0.5 + 0.4 * np.sin(np.arange(n) * 2 * math.pi / (n / 2.3) + p) + 0.02 * rng.standard_normal(n), 0, 1)
        b = rng.uniform(-10, 10, n)
        z, _ = map_features(np.column_stack([a, b]), (0, -10), (1, 10), math.exp(-60.0 / 3600.0))
        f = signal * (0.3 * z[:, 1] - 0.4 * z[:, 2]) + 0.01 * rng.standard_normal(n)
        runs.append((np.arange(n) * 60.0, f, np.ones(n, bool)))
        records.append({"a": a, "b": b})
        parts.append(p)
    return runs, records, parts


def test_a_map_that_explains_the_spurious_f_hat_is_kept_and_the_runs_corrected_out_of_part():
    runs, records, parts = _records(1)
    bmap, corrected, note = judge_bias_map(_Model(), 3600.0, runs, records, parts)
    assert bmap is not None and note.startswith("bias map: kept")
    assert bmap.gain > 0.5 and len(bmap.part_quantiles) == 4
    for (_, f, _), (_, g, _) in zip(runs, corrected):
        assert np.quantile(np.abs(g), 0.95) < 0.5 * np.quantile(np.abs(f), 0.95)


def test_a_map_of_noise_is_not_kept_and_the_runs_are_left_as_they_were():
    runs, records, parts = _records(2, signal=0.0)
    bmap, corrected, note = judge_bias_map(_Model(), 3600.0, runs, records, parts)
    assert bmap is None and note.startswith("bias map: not kept")
    assert f"does not lower it by {100 * MIN_GAIN:g} % or more" in note
    assert corrected is runs


def test_a_map_that_helps_the_loud_part_but_hurts_a_quiet_one_is_not_kept():
    runs, records, parts = _records(3, signal=0.0)
    for k in (2, 3):  # two loud parts whose f_hat follows 'a' alike; the other two are noise
        t, f, v = runs[k]
        runs[k] = (t, f + 2.0 * (records[k]["a"] - 0.5), v)
    bmap, _, note = judge_bias_map(_Model(), 3600.0, runs, records, parts)
    assert bmap is None and "raises one part's" in note and "% lower" in note


def test_one_part_alone_is_not_judged():
    runs, records, parts = _records(4, n_parts=1)
    bmap, corrected, note = judge_bias_map(_Model(), 3600.0, runs, records, parts)
    assert bmap is None and corrected is runs and "not tried" in note


@pytest.fixture(scope="module")
def coil_spec():
    """A coil unit's spec with a validity rule, a band and a bias map (coefficients made up: the monitor's
    arithmetic, not the fit, is under test here)."""
    from incipient.io import load_config
    from incipient.monitor import MonitorSpec
    from incipient.plants.coil import AirFlowSchedule, CoolingCoilSubsystem
    from incipient.trust import EstimateTrust, FaultBand, ValidityRule
    from pathlib import Path

    cfg = load_config(Path(__file__).resolve().parents[1] / "examples" / "coil_model.toml")
    df = CoolingCoilSubsystem("D1").simulate(6 * DAY, air_flow=AirFlowSchedule(0.6, 1.05), seed=11).to_dataframe()
    model = cfg.model()
    model.fit({c: df[c].to_numpy() for c in (model.output, *model.input_names)})
    model.saved_extra_ = {"config": cfg.raw}
    est = cfg.estimator(model)
    rule = ValidityRule(est.fault_channel, float(np.sign(est.injection_gain)), None, 0.2)
    band = FaultBand(0.05, 0.02, 0.033, 0.95, 1.5, 0.0, 1000, 3 * DAY, 0.96)
    names = model.input_names
    bmap = BiasMap(tuple(names), tuple(model.variables[c].lo for c in names),
                   tuple(model.variables[c].hi for c in names), 3600.0,
                   (0.02,) + tuple(0.05 * (-1) ** k for k in range(2 * len(names))))
    with_map = MonitorSpec.fe_only(est, truth_column=None, trust=EstimateTrust.for_estimator(est, rule, band, bmap))
    without = MonitorSpec.fe_only(est, truth_column=None, trust=EstimateTrust.for_estimator(est, rule, band))
    return with_map, without, df[["t_s", *names, model.output]], bmap


def test_the_monitor_reports_f_hat_less_the_map_and_resumes_it_exactly(coil_spec, tmp_path):
    from incipient.monitor import FaultMonitor
    from incipient.monitor.store import load_unit, save_unit

    spec, plain, df, bmap = coil_spec
    mon = FaultMonitor(spec)
    whole, final = mon.update(df, mon.start())
    ref, _ = FaultMonitor(plain).update(df, FaultMonitor(plain).start())
    np.testing.assert_array_equal(whole.valid, ref.valid)  # the map changes what is said, not what is valid
    np.testing.assert_array_equal(whole.at_limit, ref.at_limit)  # judged on the estimator's own f_hat
    b = bmap.correction(df[list(spec.inputs)].to_numpy(), spec.sample_time_s)[0]
    v = whole.valid
    assert v.mean() > 0.3
    np.testing.assert_allclose(ref.f_hat[v] - whole.f_hat[v], b[v], rtol=0, atol=1e-12)
    np.testing.assert_allclose(whole.f_hat_hi - whole.f_hat, 0.05)
    # the audit column: the estimator's own f_hat, the correction applied being f_hat_model - f_hat
    np.testing.assert_array_equal(whole.f_hat_model, ref.f_hat)
    assert ref.f_hat_model is None and "f_hat_model" not in ref.columns()
    assert list(whole.columns())[:3] == ["t_s", "f_hat", "f_hat_model"]
    parts, state = [], mon.start()
    for a, z in ((0, 1000), (1000, 1001), (1001, 5000), (5000, len(df))):
        r, state = mon.update(df.iloc[a:z], state)
        save_unit(tmp_path / "u.state", spec, state)
        unit = load_unit(tmp_path / "u.state")
        mon, state = FaultMonitor(unit.spec), unit.state
        assert unit.spec.trust.bias_map == bmap
        parts.append(r)
    for col in ("f_hat", "f_hat_lo", "valid", "at_limit", "f_hat_model"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, col) for p in parts]), getattr(whole, col), col)
    assert state.f_hat == final.f_hat == whole.f_hat[-1] and state.f_hat_model == ref.f_hat[-1]
    np.testing.assert_array_equal(state.bias_z, final.bias_z)


def test_the_unit_counts_where_the_model_extrapolated_and_keeps_the_count(coil_spec, tmp_path):
    """Valid samples beyond the range the fit's fault-free data covered are counted per column, carried by
    the state (saved and loaded) and summed over updates."""
    from dataclasses import replace

    from incipient.monitor import FaultMonitor, MonitorWarning
    from incipient.monitor.store import load_unit, save_unit

    spec, _, df, _ = coil_spec
    y = spec.output
    model = spec.model
    lo, hi = float(df[y].min()), float(df[y].max())
    narrow = lo + 0.8 * (hi - lo)  # the fit 'saw' the output only up to 80 % of what these data reach
    model = replace_trained(model, {y: [lo, narrow]})
    spec = spec.replace(learning=replace(spec.learning, estimator=spec.learning.estimator.with_model(model)))
    mon = FaultMonitor(spec)
    with pytest.warns(MonitorWarning, match="beyond the range the fit's fault-free data covered"):
        whole, final = mon.update(df, mon.start())
    var = model.variables[y]
    expect = int((whole.valid & (whole.y > narrow + 0.02 * (var.hi - var.lo))).sum())
    assert expect > 0 and final.beyond_trained == {y: expect}
    with pytest.warns(MonitorWarning):
        _, s1 = mon.update(df.iloc[:3000], mon.start())
        save_unit(tmp_path / "u.state", spec, s1)
        s1 = load_unit(tmp_path / "u.state").state
        _, s2 = mon.update(df.iloc[3000:], s1)
    assert s2.beyond_trained == final.beyond_trained
    assert s2.summary(spec.sample_time_s)["beyond_trained"] == {y: expect}


def replace_trained(model, ranges):
    import copy

    m = copy.deepcopy(model)
    m.saved_extra_ = {**(m.saved_extra_ or {}), "trust": {"trained_ranges": ranges}}
    return m


def test_a_trend_logs_time_column_given_to_the_monitor_as_read_is_refused(coil_spec):
    """A trend log's rows passed to FaultMonitor.update as read from the file (their time column 'time',
    not 't_s') would be taken as consecutive samples, the dates lost: refused, naming both columns."""
    import pandas as pd

    from incipient.monitor import FaultMonitor

    spec, _, df, _ = coil_spec
    spec = spec.replace(config={"reading": {"time_column": "time", "time_zone": "America/New_York"}})
    rows = df.iloc[:100].drop(columns="t_s").assign(time=pd.date_range("2024-01-01", periods=100, freq="10s"))
    mon = FaultMonitor(spec)
    with pytest.raises(ValueError, match="the trend log's time column 'time'.*column 't_s'"):
        mon.update(rows, mon.start())


def test_zone_aware_datetimes_are_seconds_since_1970_utc():
    import pandas as pd

    from incipient.io.tables import time_seconds

    local = pd.Series(pd.date_range("2023-11-05 00:00", periods=4, freq="h", tz="America/New_York"))
    expect = local.dt.tz_convert("UTC").dt.tz_localize(None).astype("datetime64[ns]").astype("int64") / 1e9
    np.testing.assert_array_equal(time_seconds(local, "t_s"), expect.to_numpy())
    assert np.diff(time_seconds(local, "t_s")).tolist() == [3600.0] * 3  # across the clocks going back
    np.testing.assert_array_equal(time_seconds(pd.DatetimeIndex(local), "t_s"), expect.to_numpy())
    # pyarrow-backed columns, zone-aware or not, read the same
    np.testing.assert_array_equal(time_seconds(local.astype("timestamp[us, tz=UTC][pyarrow]"), "t_s"),
                                  expect.to_numpy())
    naive = local.dt.tz_convert("UTC").dt.tz_localize(None)
    np.testing.assert_array_equal(time_seconds(naive.astype("timestamp[us][pyarrow]"), "t_s"), expect.to_numpy())
    # a missing time is named as one, with its row (it had read as -9.2e9 s: an order error)
    for col in (local.copy(), naive.copy()):
        col.iloc[2] = pd.NaT
        with pytest.raises(ValueError, match=r"column 't_s' has 1 missing time\(s\), the first at row 2"):
            time_seconds(col, "t_s")


def test_the_map_stands_and_falls_with_the_band(coil_spec):
    """A fit's trust record with a map gives the monitor the map with the band; settings whose reachable range
    differs drop the band, and the map with it."""
    from incipient.trust import EstimateTrust

    spec, _, _, bmap = coil_spec
    est = spec.estimator
    d = spec.trust.to_dict()
    assert d["bias_map"] == bmap.to_dict()
    kept = EstimateTrust.from_fit(d, est)
    assert kept.band is not None and kept.bias_map == bmap
    moved = EstimateTrust.from_fit({**d, "reachable": [-9.0, 9.0]}, est)
    assert moved.band is None and moved.bias_map is None
    old = EstimateTrust.from_fit({k: v for k, v in d.items() if k != "bias_map"}, est)  # a model from before
    assert old.band is not None and old.bias_map is None


def test_the_fit_says_what_it_decided_of_the_map():
    """The fit judges a map on the band's folds and says so in its notes (kept or not, with the numbers);
    without folds it is not tried."""
    from incipient.presets import coil as C
    from incipient.trust.fitting import FitOptions, fit_for_estimation

    sub, rec = C.training_record(days=3, seed=3)
    y, exog, _ = C.model_inputs(rec, sub.design)
    data = {"u": exog[:, 0], "m_air": exog[:, 1], "t_ao": y}

    def est(model):
        return C.coil_estimator(model, mode="single-rate")

    rep = fit_for_estimation(C.coil_frm(), [data], estimator_for=est, options=FitOptions(refine=False))
    notes = [n for n in rep.notes if n.startswith("bias map:")]
    assert len(notes) == 1 and "out-of-part 95 % quantile of |f_hat|" in notes[0]
    assert (rep.bias_map is not None) == notes[0].startswith("bias map: kept")
    assert rep.trust_dict()["bias_map"] == (None if rep.bias_map is None else rep.bias_map.to_dict())
    one = fit_for_estimation(C.coil_frm(), [data], estimator_for=est, options=FitOptions(refine=False, band_folds=1))
    assert one.bias_map is None and [n for n in one.notes if n.startswith("bias map")] == \
        ["bias map: not tried (it is judged on the band's folds: --band-folds > 1 and no --validate files)"]
    off = fit_for_estimation(C.coil_frm(), [data], estimator_for=est, options=FitOptions(refine=False, bias_map=False))
    assert off.bias_map is None and not any(n.startswith("bias map") for n in off.notes)
    assert off.band == rep.band or rep.bias_map is not None  # without a kept map the band is the same


def _in_blocks(mon, data, cuts, tmp_path):
    """Updates of ``mon`` over the rows of ``data`` between ``cuts``, the unit saved and loaded between them:
    (results, final state)."""
    from incipient.monitor import FaultMonitor
    from incipient.monitor.store import load_unit, save_unit

    state, parts, m = mon.start(), [], mon
    for a, z in zip(cuts[:-1], cuts[1:]):
        r, state = m.update(data.iloc[a:z], state)
        save_unit(tmp_path / "u.state", m.spec, state)
        u = load_unit(tmp_path / "u.state")
        m, state = FaultMonitor(u.spec), u.state
        parts.append(r)
    return parts, state


def test_with_a_gap_and_on_line_learning_the_map_resumes_exactly_and_stops_once_a_model_is_learned(coil_spec,
                                                                                                  tmp_path):
    """A day cut out (the estimator restarts, the map's filters start again) and OLFES with every MI update
    accepted: updates in blocks, saved and loaded between them, give the numbers of one update; before the
    first accepted update (the schedule starts with MI: the first) f_hat is the estimator's own."""
    from incipient.monitor import FaultMonitor, MonitorSpec, schedule_from_text

    spec, plain, df, _ = coil_spec
    t = df["t_s"].to_numpy()
    data = df[(t < 2 * DAY) | (t > 3 * DAY)].reset_index(drop=True)
    sched = schedule_from_text("0.5,1")
    on = MonitorSpec.with_schedule(spec.estimator, sched, truth_column=None, trust=spec.trust, mi_accept="always")
    off = MonitorSpec.with_schedule(spec.estimator, sched, truth_column=None, trust=plain.trust, mi_accept="always")
    mon = FaultMonitor(on)
    whole, final = mon.update(data, mon.start())
    ref, _ = FaultMonitor(off).update(data, FaultMonitor(off).start())
    assert len(whole.events) == 1 and whole.updates and all(u["accepted"] for u in whole.updates)
    first_fe_after_mi = np.flatnonzero((whole.stage[:-1] == "MI") & (whole.stage[1:] == "FE"))[0] + 1
    np.testing.assert_array_equal(whole.f_hat[first_fe_after_mi:], ref.f_hat[first_fe_after_mi:])
    gap_row = int(np.searchsorted(data["t_s"].to_numpy(), 3 * DAY))
    cuts = [0, 777, gap_row, gap_row + 1, gap_row + 5000, len(data) - 3000, len(data)]
    parts, state = _in_blocks(mon, data, cuts, tmp_path)
    for col in ("f_hat", "f_hat_lo", "valid", "at_limit", "stage", "f_hat_model"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, col) for p in parts]), getattr(whole, col), col)
    # once a model is learned the map no longer applies: the audit column is the reported f_hat itself
    np.testing.assert_array_equal(whole.f_hat_model[first_fe_after_mi:], whole.f_hat[first_fe_after_mi:])
    np.testing.assert_array_equal(whole.f_hat_model, ref.f_hat)  # the map changes what is said, not the estimator


def test_with_a_gap_and_every_mi_update_refused_the_map_applies_throughout_and_resumes_exactly(coil_spec, tmp_path):
    """OLFES whose MI updates are all refused keeps the fitted model: the map's correction is live in every
    FE stage; updates cut at the gap and at (and just after) every stage end, saved and loaded between them,
    give the numbers of one update, the map's filter state included."""
    from incipient.monitor import FaultMonitor, MonitorSpec, schedule_from_text

    spec, _, df, _ = coil_spec
    t = df["t_s"].to_numpy()
    data = df[(t < 2 * DAY) | (t > 3 * DAY)].reset_index(drop=True)
    on = MonitorSpec.with_schedule(spec.estimator, schedule_from_text("0.5,1"), truth_column=None, trust=spec.trust,
                                   mi_accept="two-fold", mi_accept_margin=0.99)
    mon = FaultMonitor(on)
    whole, final = mon.update(data, mon.start())
    assert whole.updates and not any(u["accepted"] for u in whole.updates)
    gap = int(np.searchsorted(data["t_s"].to_numpy(), 3 * DAY))
    (event,) = whole.events  # the restart says the f_hat reported before the gap, and the estimator's own
    assert event["f_hat_held"] == whole.f_hat[gap - 1] and event["f_hat_held_model"] == whole.f_hat_model[gap - 1]
    assert event["f_hat_held"] != event["f_hat_held_model"]
    fe = whole.stage == "FE"
    assert np.mean(whole.f_hat_model[fe] != whole.f_hat[fe]) > 0.9  # the map corrects the FE stages
    ends = np.flatnonzero(whole.stage[:-1] != whole.stage[1:]) + 1
    gap_row = int(np.searchsorted(data["t_s"].to_numpy(), 3 * DAY))
    cuts = sorted({0, 777, gap_row, gap_row + 1, *ends.tolist(), *(ends + 1).tolist(), len(data)})
    parts, state = _in_blocks(mon, data, cuts, tmp_path)
    for col in ("f_hat", "f_hat_lo", "f_hat_hi", "valid", "at_limit", "stage", "f_hat_model"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, col) for p in parts]), getattr(whole, col), col)
    assert state.f_hat == final.f_hat and state.f_hat_model == final.f_hat_model
    assert state.bias_held == final.bias_held
    np.testing.assert_array_equal(state.bias_z, final.bias_z)


def test_once_a_model_is_learned_monitor_show_gives_the_band_without_the_map(coil_spec, tmp_path):
    """After an accepted MI update the estimates carry the band calibrated without the map: monitor show and
    the unit's summary say that band, and that the map is not applied."""
    from dataclasses import replace

    from click.testing import CliRunner

    from incipient.cli import main
    from incipient.monitor import FaultMonitor, MonitorSpec, schedule_from_text
    from incipient.monitor.store import load_unit, save_unit
    from incipient.monitor.unit import unit_summary
    from incipient.trust import FaultBand

    spec, _, df, _ = coil_spec
    wide = FaultBand(0.5, 0.2, 0.33, 0.95, 1.5, 0.0, 1000, 3 * DAY, 0.96)
    on = MonitorSpec.with_schedule(spec.estimator, schedule_from_text("0.5,1"), truth_column=None,
                                   trust=replace(spec.trust, band_without_map=wide), mi_accept="always")
    for rows, learned, half in ((3000, False, 0.05), (len(df), True, 0.5)):  # in the first MI stage; after it
        mon = FaultMonitor(on)
        r, state = mon.update(df.iloc[:rows], mon.start())
        assert r.f_hat_hi[-1] - r.f_hat[-1] == pytest.approx(half)
        save_unit(tmp_path / "u.state", on, state)
        s = unit_summary(load_unit(tmp_path / "u.state"), tmp_path / "u.state", metrics=False)
        assert s["model_learned"] is learned and s["band_in_use"] == {"half_width": half, "bias_map": not learned}
        out = CliRunner().invoke(main, ["monitor", "show", str(tmp_path / "u.state")]).output
        assert f"band              +-{half:.4g} (calibrated on fault-free data)" in out
        assert ("bias map          not applied: the model in use is one an MI update learned" in out) is learned
        assert ("f_hat is the estimator's less the model's error" in out) is not learned


def test_a_state_whose_map_filter_does_not_fit_the_map_is_refused(coil_spec, tmp_path):
    import json

    from incipient.monitor import FaultMonitor
    from incipient.monitor.store import StateFileError, load_unit, save_unit

    spec, _, df, _ = coil_spec
    mon = FaultMonitor(spec)
    _, state = mon.update(df.iloc[:500], mon.start())
    save_unit(tmp_path / "u.state", spec, state.replace(bias_z=np.zeros(5)))
    with pytest.raises(StateFileError, match="the bias map's filter state has 5 value"):
        load_unit(tmp_path / "u.state")
    assert json.loads(str(np.load(tmp_path / "u.state")["state"]))["bias"]["z"] == [0.0] * 5


def test_monitor_show_says_the_map_and_where_the_model_extrapolated(coil_spec, tmp_path):
    from click.testing import CliRunner

    from incipient.cli import main
    from incipient.monitor import FaultMonitor
    from incipient.monitor.store import save_unit

    spec, _, df, _ = coil_spec
    mon = FaultMonitor(spec)
    _, state = mon.update(df.iloc[:5000], mon.start())
    state = state.replace(beyond_trained={spec.output: 120})
    save_unit(tmp_path / "u.state", spec, state)
    r = CliRunner().invoke(main, ["monitor", "show", str(tmp_path / "u.state")])
    assert r.exit_code == 0, r.output
    assert "bias map          f_hat is the estimator's less the model's error mapped at fit" in r.output
    from incipient.report.unit import _pct

    assert "extrapolated      valid samples beyond the range the fit's fault-free data covered" in r.output
    assert f"{spec.output} 120 ({_pct(120 / state.n_valid)} of the valid)" in r.output


def test_where_the_map_does_not_apply_the_band_is_the_one_calibrated_without_it(coil_spec):
    from dataclasses import replace

    from incipient.trust import EstimateTrust, FaultBand

    spec, _, _, bmap = coil_spec
    wide = FaultBand(0.08, 0.03, 0.053, 0.95, 1.5, 0.0, 1000, 3 * DAY, 0.96)
    trust = EstimateTrust.for_estimator(spec.estimator, spec.trust.rule, spec.trust.band, bmap, wide)
    f = np.zeros(4)
    lo, hi = trust.bounds(f, f, np.array([False, True, False, True]))
    np.testing.assert_allclose(hi, [0.05, 0.08, 0.05, 0.08])
    np.testing.assert_allclose(lo, -hi)
    again = EstimateTrust.from_dict(trust.to_dict(), spec.estimator)
    assert again.band_without_map == wide and again.bias_map == bmap
    assert EstimateTrust.for_estimator(spec.estimator, spec.trust.rule, spec.trust.band, None, wide).band_without_map \
        is None  # no map, no second band
    assert replace(trust, band_without_map=None).bounds(f, f, np.ones(4, bool))[1].tolist() == [0.05] * 4


def test_the_history_and_the_estimates_file_keep_the_estimators_own_f_hat_beside_the_reported_one(coil_spec,
                                                                                                   tmp_path):
    """With a map, a unit's history and ``--out`` file carry ``f_hat_model`` (the audit of the correction);
    without one they do not."""
    import pandas as pd

    from incipient.monitor import FaultMonitor
    from incipient.monitor.store import read_history
    from incipient.monitor.unit import start_unit, update_unit

    spec, plain, df, _ = coil_spec
    data = tmp_path / "d.parquet"
    df.iloc[:6000].to_parquet(data)
    whole, _ = FaultMonitor(spec).update(df.iloc[:6000], FaultMonitor(spec).start())
    for s, name in ((spec, "map"), (plain, "plain")):
        unit = start_unit(s, tmp_path / f"{name}.state")
        update_unit(unit, data, out_path=tmp_path / f"{name}-out.parquet")
        hist = read_history(unit, 1)
        out = pd.read_parquet(tmp_path / f"{name}-out.parquet")
        if s is spec:
            np.testing.assert_array_equal(hist["f_hat_model"].to_numpy(), whole.f_hat_model)
            np.testing.assert_array_equal(out["f_hat_model"].to_numpy(), whole.f_hat_model)
            assert list(out.columns)[:3] == ["t_s", "f_hat", "f_hat_model"]
            assert (hist["f_hat_model"] != hist["f_hat"]).any()
        else:
            assert "f_hat_model" not in hist.columns and "f_hat_model" not in out.columns


def test_monitor_show_says_f_hat_outside_the_band_on_the_side_the_fault_cannot_take_is_no_fault(coil_spec,
                                                                                              tmp_path):
    """A share lost ([fault] direction = 'positive') read at -0.2 with a band of +-0.05: the model's error."""
    from click.testing import CliRunner

    from incipient.cli import main
    from incipient.monitor import FaultMonitor
    from incipient.monitor.store import save_unit

    spec, _, df, _ = coil_spec
    mon = FaultMonitor(spec)
    _, state = mon.update(df.iloc[:5000], mon.start())
    for direction, verdict in (("positive", "outside the band on the side a fault of this kind cannot take "
                                            "(positive only): the model's error there, not a fault"),
                               ("negative", "a fault: outside the band"), ("both", "a fault: outside the band")):
        raw = spec.model.saved_extra_["config"]
        one = spec.replace(config={**raw, "fault": {**raw["fault"], "direction": direction}})
        save_unit(tmp_path / "u.state", one, state.replace(f_hat_valid=-0.2, f_hat_valid_model=-0.2))
        r = CliRunner().invoke(main, ["monitor", "show", str(tmp_path / "u.state")])
        assert r.exit_code == 0, r.output
        assert f"band              +-0.05 (calibrated on fault-free data): {verdict}\n" in r.output, direction


def test_the_first_mi_stage_holds_no_estimate_and_one_that_never_ends_is_said(coil_spec):
    """Before the first MI stage of on-line learning ends nothing is estimated: its rows are not valid. Data
    that stop every night, in stretches shorter than the stage, restart it after every gap: it never ends, and
    the monitor says so (it had reported f_hat 0 as valid, 'no fault detectable', for a drifting sensor)."""
    from incipient.monitor import FaultMonitor, MonitorSpec, MonitorWarning, schedule_from_text

    _, plain, df, _ = coil_spec
    on = MonitorSpec.with_schedule(plain.estimator, schedule_from_text("0.5,1"), truth_column=None,
                                   trust=plain.trust, max_gap_s=600.0)
    mon = FaultMonitor(on)
    whole, state = mon.update(df, mon.start())
    first_fe = int(np.flatnonzero(whole.stage == "FE")[0])
    assert not whole.valid[:first_fe].any() and whole.valid[first_fe:].mean() > 0.2
    assert state.learning.mi_done >= 1
    t = df["t_s"].to_numpy()
    nights = df[(t % DAY) < 8 * 3600.0].reset_index(drop=True)  # 8 h a day: the 12-h MI stage never ends
    with pytest.warns(MonitorWarning, match=r"has not finished its first MI stage \(12 h of data without a gap "
                                            r"longer than 600 s\): it started again after each of the 6 long gap"):
        short, state = FaultMonitor(on).update(nights, FaultMonitor(on).start())
    assert (short.stage == "MI").all() and not short.valid.any() and state.learning.mi_done == 0
    assert (short.f_hat == 0.0).all()
