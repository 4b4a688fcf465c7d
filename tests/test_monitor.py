"""The fault monitor: state as a value, exact resumption, truth optional, the gap rule, the state file."""

import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from incipient.io import load_config
from incipient.learning import OnlineLearning, Schedule
from incipient.monitor import DataOrderError, FaultMonitor, MonitorSpec, MonitorWarning
from incipient.monitor.store import StateFileError, load_unit, save_unit

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
DAY = 86_400.0
DAY_ROWS = 8640


def _coil_model():
    from incipient.plants.coil import AirFlowSchedule, CoolingCoilSubsystem

    cfg = load_config(EXAMPLES / "coil_model.toml")
    rec = CoolingCoilSubsystem("D1").simulate(14 * DAY, air_flow=AirFlowSchedule(0.6, 1.05), seed=11)
    df = rec.to_dataframe()
    model = cfg.model()
    model.fit({c: df[c].to_numpy() for c in (model.output, *model.input_names)})
    model.saved_extra_ = {"config": cfg.raw}
    return cfg, model


@pytest.fixture(scope="module")
def coil():
    """A coil FRM fitted from its config and 12 days of D1 with fouling compressed to grow fast."""
    from incipient.faults import Ramp
    from incipient.plants.coil import CoilFaults, CoolingCoilSubsystem, FoulingFault

    cfg, model = _coil_model()
    rec = CoolingCoilSubsystem("D1").simulate(12 * DAY, faults=CoilFaults(fouling=FoulingFault(Ramp(0.1 / (30 * DAY)))),
                                             seed=5)
    df = rec.to_dataframe()[["t_s", "u_v", "m_air_desired_kg_s", "t_ao_degc", "fault_air_flow_reduction_kg_s"]]
    return cfg, model, df


# the one-fold MI check keeps updates on this short record (the default two-fold check rejects them all), so
# the learned model is part of the state saved and resumed
ONE_FOLD = {"mi_accept": "free-run"}


def _spec(cfg, model, schedule):
    return MonitorSpec(OnlineLearning(cfg.estimator(model), schedule=schedule, **ONE_FOLD),
                       truth_column=cfg.truth_column)


def _random_chunks(n, rng, most=20_000):
    i = 0
    while i < n:
        j = min(n, i + int(rng.integers(1, most)))
        yield i, j
        i = j


@pytest.mark.parametrize("schedule", [None, Schedule(DAY, 3 * DAY, "1,3")], ids=["FE", "OLFES"])
def test_chunked_with_save_and_load_equals_one_update(coil, schedule, tmp_path):
    cfg, model, df = coil
    spec = _spec(cfg, model, schedule)
    mon = FaultMonitor(spec)
    whole, final = mon.update(df, mon.start())
    R_before = model.R_.copy()
    parts, state = [], mon.start()
    for a, b in _random_chunks(len(df), np.random.default_rng(3)):
        r, state = mon.update(df.iloc[a:b], state)
        save_unit(tmp_path / "u.state", spec, state)
        unit = load_unit(tmp_path / "u.state")
        mon, state = FaultMonitor(unit.spec), unit.state
        parts.append(r)
    for col in ("f_hat", "stage", "residual", "y_hat"):
        assert np.array_equal(np.concatenate([getattr(p, col) for p in parts]), getattr(whole, col)), col
    assert np.array_equal(model.R_, R_before), "the model given to the monitor must not change"
    if schedule is not None:
        assert final.learning.mi_done == 3 and final.learning.model is not model
        assert not np.array_equal(final.learning.model.R_, model.R_)  # it learned
        # the same numbers as the OLFES run over the record
        y, exog = cfg.arrays(df, model)
        ref = OnlineLearning(cfg.estimator(model), schedule=schedule, **ONE_FOLD).run(y, exog)
        assert np.array_equal(ref.f_hat, whole.f_hat)
    m = whole.metrics()
    assert m is not None and m["rmse"] < 0.05 * 4.0  # kg/s; the fault reaches 0.4 kg/s (10 % of 4 kg/s)


def test_update_changes_nothing_passed_in(coil):
    cfg, model, df = coil
    mon = FaultMonitor(_spec(cfg, model, Schedule(DAY, 2 * DAY)))
    _, s1 = mon.update(df.iloc[:DAY_ROWS // 2], mon.start())
    snapshot = {k: v.copy() for k, v in vars(s1.estimator).items() if isinstance(v, np.ndarray)}
    copy_df = df.copy()
    mon.update(df.iloc[DAY_ROWS // 2 : 3 * DAY_ROWS], s1)
    for k, v in snapshot.items():
        assert np.array_equal(getattr(s1.estimator, k), v), k
    assert s1.learning.pos == DAY_ROWS // 2 and s1.learning.stage == "MI"
    pd.testing.assert_frame_equal(df, copy_df)


def test_a_declared_missing_value_in_a_plain_table_is_a_dropped_row(coil):
    """A column's missing_values (a sensor's error number) in a plain table: the rows holding it are dropped and
    said, as rows with an empty cell are, not estimated on as a temperature of -273.15."""
    cfg, model, df = coil
    spec = _spec(cfg, model, None)
    spec = spec.replace(config={**(spec.config or {}), "columns": {"t_ao_degc": {"missing_values": [-273.15]}}})
    chunk = df.iloc[:500].copy()
    chunk.loc[chunk.index[[10, 11, 12]], "t_ao_degc"] = -273.15
    mon = FaultMonitor(spec)
    with pytest.warns(MonitorWarning, match=r"3 row\(s\) with a missing or non-finite value dropped \(per column "
                                            r"\{'t_ao_degc': 3\}; first at row 10\)"):
        r, _ = mon.update(chunk, mon.start())
    assert r.filled[10:13].all() and not np.isin(-273.15, r.y)


def test_truth_is_optional(coil, tmp_path):
    cfg, model, df = coil
    mon = FaultMonitor(_spec(cfg, model, None))
    no_truth = df.drop(columns=["fault_air_flow_reduction_kg_s"]).iloc[:DAY_ROWS]
    with pytest.warns(MonitorWarning, match="truth column 'fault_air_flow_reduction_kg_s' is not in the data"):
        r, _ = mon.update(no_truth, mon.start())
    assert r.fault is None and r.metrics() is None and "fault" not in r.to_dataframe()
    # a file read in batches says it once, not once per batch
    import warnings

    from incipient.monitor.unit import BATCH_ROWS, estimate_file

    rows = min(len(df), 2 * BATCH_ROWS + 10)
    assert rows > BATCH_ROWS
    path = tmp_path / "no_truth.parquet"
    df.drop(columns=["fault_air_flow_reduction_kg_s"]).iloc[:rows].to_parquet(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parts, _ = estimate_file(mon.spec, path)
    assert len(parts) >= 2 and all(p.fault is None for p in parts)
    assert sum("is not in the data" in str(w.message) for w in caught) == 1
    with_truth, _ = mon.update(df.iloc[:DAY_ROWS], mon.start())
    assert np.array_equal(with_truth.f_hat, r.f_hat) and with_truth.metrics()["rmse"] >= 0
    # a spec without a truth column never warns
    plain = FaultMonitor(MonitorSpec.fe_only(cfg.estimator(model)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plain.update(no_truth, plain.start())


def test_overlapping_or_earlier_data_are_refused(coil):
    cfg, model, df = coil
    mon = FaultMonitor(_spec(cfg, model, None))
    _, s = mon.update(df.iloc[:100], mon.start())
    # a record's own seconds (a simulation's, before 2001 as dates) are said as seconds and days, as `show` does
    with pytest.raises(DataOrderError, match=r"already seen samples up to 1000 s \(day 0.01\): "
                                             r"overlapping .* its first 50 row\(s\) lie at or before that"):
        mon.update(df.iloc[50:200], s)
    with pytest.raises(DataOrderError, match=r"every row lies at or before that"):
        mon.update(df.iloc[:100], s)
    # a file that starts with the last sample seen, unchanged (daily exports with both midnights): skipped
    r_again, s_again = mon.update(df.iloc[99:200], s)
    r_next, s_next = mon.update(df.iloc[100:200], s)
    assert len(r_again.f_hat) == 100 and np.array_equal(r_again.t_s, r_next.t_s)
    assert np.array_equal(r_again.f_hat, r_next.f_hat) and s_again.n_samples == s_next.n_samples == 200
    changed = df.iloc[99:200].copy()  # the same time with another reading is an overlap, refused
    changed.loc[changed.index[0], "t_ao_degc"] += 0.1
    with pytest.raises(DataOrderError, match=r"its first 1 row\(s\) lie at or before that"):
        mon.update(changed, s)
    shuffled = df.iloc[100:200].sample(frac=1.0, random_state=1)
    with pytest.raises(DataOrderError, match="must increase"):
        mon.update(shuffled, s)
    bad = df.iloc[100:200].copy()
    bad.loc[bad.index[5], "t_s"] = np.nan
    with pytest.raises(ValueError, match="non-finite time at row 5"):
        mon.update(bad, s)
    off = df.iloc[100:200].copy()
    off["t_s"] += 3.0
    with pytest.raises(ValueError, match=r"row 0 at 1013 s \(day 0.01\) is not on the 10 s sample grid of the "
                                         r"unit: 13 s after the previous sample \(1000 s \(day 0.01\)\), 3 s off"):
        mon.update(off, s)


def test_gap_rule_bridges_short_gaps_and_restarts_after_long_ones(coil):
    cfg, model, df = coil
    mon = FaultMonitor(_spec(cfg, model, None))
    head = df.iloc[: 2 * DAY_ROWS]
    _, s = mon.update(head, mon.start())
    # a 40 s hole (3 missing samples) inside the next chunk and a NaN row: bridged
    nxt = df.iloc[2 * DAY_ROWS : 2 * DAY_ROWS + 1000].drop(df.index[2 * DAY_ROWS + 100 : 2 * DAY_ROWS + 103]).copy()
    nxt.loc[nxt.index[500], "u_v"] = np.nan
    with pytest.warns(MonitorWarning, match=r"1 row\(s\) with a missing .* \{'u_v': 1\}"):
        r, s2 = mon.update(nxt, s)
    assert r.filled.sum() == 4 and len(r) == 1000 and s2.n_filled == 4 and s2.n_dropped == 1
    assert np.array_equal(r.t_s, df["t_s"].to_numpy()[2 * DAY_ROWS : 2 * DAY_ROWS + 1000])
    # a six-hour gap: restart with f_hat held
    later = df.iloc[2 * DAY_ROWS + 1000 + 2160 : 3 * DAY_ROWS]
    r3, s3 = mon.update(later, s2)
    assert s3.n_restarts == 1 and r3.events[0]["kind"] == "restart"
    assert r3.events[0]["gap_s"] == pytest.approx(2160 * 10.0)
    assert r3.f_hat[0] == pytest.approx(s2.f_hat, abs=1e-9 + 1e-6 * abs(s2.f_hat))


def test_times_in_milliseconds_are_refused_not_estimated_as_a_restart_per_row(coil):
    """Every row a long gap (times in ms: 10,000 'seconds' apart): each would restart the estimator and f_hat
    would stay 0 with no word; the update is refused, naming the spacing and the sample time."""
    cfg, model, df = coil
    mon = FaultMonitor(_spec(cfg, model, None))
    day = df.iloc[:DAY_ROWS].assign(t_s=df["t_s"].iloc[:DAY_ROWS] * 1000.0)
    with pytest.raises(ValueError, match=r"8639 of 8639 rows lie further .* median spacing is 10000 s against the "
                                         r"model's sample time of 10 s.*milliseconds"):
        mon.update(day, mon.start())
    _, s = mon.update(df.iloc[:5], mon.start())  # a few rows after a long gap are a restart, not refused
    r, s2 = mon.update(df.iloc[5 + 4000:5 + 4003], s)
    assert s2.n_restarts == 1 and len(r) == 3
    # rows at the unit's spacing, most of them dropped for a missing value: gaps, not a wrong time unit
    sparse = df.iloc[DAY_ROWS:2 * DAY_ROWS].copy()
    sparse.loc[sparse.index[np.arange(len(sparse)) % 60 != 0], "t_ao_degc"] = np.nan
    with pytest.warns(MonitorWarning, match=r"row\(s\) with a missing or non-finite value dropped"):
        r, s3 = mon.update(sparse, s2)
    assert s3.n_restarts > s2.n_restarts and len(r) == len(sparse) // 60


def test_restart_with_f_hat_held_starts_at_the_held_value(coil):
    cfg, model, df = coil
    est = cfg.estimator(model)
    y, exog = cfg.arrays(df.iloc[:10], model)
    st = est.initial_state(y[0], exog[0], f_hat0=0.3)
    out, _ = est.update(y[:1], exog[:1], st)
    assert out["f_hat"][0] == pytest.approx(0.3, rel=1e-9)


def test_state_file_checks_format_version_and_shapes(coil, tmp_path):
    cfg, model, df = coil
    spec = _spec(cfg, model, Schedule(DAY, 2 * DAY))
    mon = FaultMonitor(spec)
    _, s = mon.update(df.iloc[:300], mon.start())
    p = save_unit(tmp_path / "u.state", spec, s)
    unit = load_unit(p)
    assert unit.state.learning.pos == 300 and unit.state.t_next_s == s.t_next_s
    with np.load(p, allow_pickle=False) as f:
        entries = {k: f[k] for k in f.files}
    fmt = json.loads(str(entries["format"]))
    assert fmt["format"] == "incipient-monitor-state" and fmt["version"] == 1

    def write(name, drop=(), **changes):
        np.savez(tmp_path / name, **{k: v for k, v in {**entries, **changes}.items() if k not in drop})
        return tmp_path / name

    with pytest.raises(StateFileError, match="version 99"):
        load_unit(write("v.npz", format=np.array(json.dumps({**fmt, "version": 99}))))
    # a state written before the last valid f_hat was kept: its last f_hat stands in (None before any valid)
    meta = json.loads(str(entries["state"]))
    assert unit.state.f_hat_valid is None and meta["f_hat_valid"] is None  # the first MI stage: nothing valid yet
    old = {k: v for k, v in meta.items() if k != "f_hat_valid"}
    assert load_unit(write("old.npz", state=np.array(json.dumps({**old, "n_valid": 7})))).state.f_hat_valid == \
        meta["f_hat"]
    none = {**old, "n_valid": 0}
    assert load_unit(write("old0.npz", state=np.array(json.dumps(none)))).state.f_hat_valid is None
    with pytest.raises(StateFileError, match="'est_fef' has shape"):
        load_unit(write("s.npz", est_fef=np.zeros(5)))
    with pytest.raises(StateFileError, match="missing \\['buf_y'\\]"):
        load_unit(write("m.npz", drop=("buf_y",)))
    raw = entries["model"].copy()  # the embedded model read from memory: damaged, it names the state file
    raw[len(raw) // 2:] = 0
    for name, model_bytes in (("cut.npz", raw), ("text.npz", np.frombuffer(b"t_s,y\n0,1\n", dtype=np.uint8))):
        with pytest.raises(StateFileError, match=f"{name}: the embedded model cannot be read"):
            load_unit(write(name, model=model_bytes))
    (tmp_path / "junk.state").write_bytes(b"not a zip file at all")
    with pytest.raises(StateFileError, match="not a monitor state file"):
        load_unit(tmp_path / "junk.state")
    with pytest.raises(FileNotFoundError, match="monitor start"):
        load_unit(tmp_path / "none.state")
    model.save(tmp_path / "model.npz")  # a model given where a unit's state belongs: said so, not "damaged"
    with pytest.raises(StateFileError, match=r"a model written by `incipient fit`, not a unit's state; make a unit of "
                                             r"it with `incipient monitor start --model"):
        load_unit(tmp_path / "model.npz")
    from incipient.monitor.unit import update_unit

    with pytest.raises(StateFileError, match="not a unit's state"):  # and no lock file is left beside the model
        update_unit(tmp_path / "model.npz", tmp_path / "data.csv")
    assert sorted(p.name for p in tmp_path.glob("model*")) == ["model.npz"]


def test_hammerstein_frm_monitor_is_exact_in_chunks():
    from incipient import HammersteinPlant, Ramp, actuator_fault
    from incipient.experiments.identification import excitation_record

    cfg = load_config(EXAMPLES / "hammerstein_model.toml")
    p = HammersteinPlant()
    train = excitation_record(p, 50_000, seed=1)
    model = cfg.model().fit(train)
    r = p.simulate(200_000.0, 0.3, dt_s=10.0, fault=actuator_fault(Ramp(0.2e-6)))
    df = pd.DataFrame({"t_s": r.t_s, "u": r.u, "y": r.y})
    for schedule in (None, Schedule(DAY / 4, DAY / 2)):
        mon = FaultMonitor(MonitorSpec(OnlineLearning(cfg.estimator(model), schedule=schedule)))
        whole, _ = mon.update(df, mon.start())
        state, parts = mon.start(), []
        for a, b in _random_chunks(len(df), np.random.default_rng(7), 3000):
            res, state = mon.update(df.iloc[a:b], state)
            parts.append(res)
        assert np.array_equal(np.concatenate([x.f_hat for x in parts]), whole.f_hat)
        assert np.array_equal(np.concatenate([x.stage for x in parts]), whole.stage)
        assert np.array_equal(np.concatenate([x.residual for x in parts]), whole.residual)
        assert 0.5 * r.fault[-1] < whole.f_hat[-1] < 1.5 * r.fault[-1]


def test_values_far_outside_the_range_warn_and_out_of_range_error_refuses(coil):
    cfg, model, df = coil
    mon = FaultMonitor(_spec(cfg, model, None))
    chunk = df.iloc[:2000]
    assert chunk["u_v"].max() > 1.0  # the valve moves over several volts here
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mon.update(chunk, mon.start())  # the record as logged: nothing said
    squeezed = chunk.assign(u_v=chunk["u_v"] / 1000.0)  # the valve in kV, say: within 2 % of its range
    with pytest.warns(MonitorWarning, match=r"column 'u_v': its values move, but only within 2 % of its range "
                                            r"\[0, 10\] above its low end: a point logged in another unit"):
        mon.update(squeezed, mon.start())
    kelvin = df.iloc[:500].assign(t_ao_degc=df["t_ao_degc"].iloc[:500] + 273.15)
    first = f"{df['t_s'].iloc[0]:.10g}"
    with pytest.warns(MonitorWarning, match=rf"column 't_ao_degc': 500 value\(s\) far outside its range .*first at "
                                            rf"row 0 \({first} s \(day 0.00\)"):
        mon.update(kelvin, mon.start())
    import copy

    strict = copy.deepcopy(model)
    from incipient.models.fuzzy_sets import FuzzyVariable

    v = strict.variables["u_v"]
    strict.variables["u_v"] = FuzzyVariable(v.lo, v.hi, v.breakpoints, "error")
    mon2 = FaultMonitor(_spec(cfg, strict, None))
    bad = df.iloc[:500].copy()
    bad.loc[bad.index[7], "u_v"] = 10.5
    with pytest.raises(ValueError, match=r"column 'u_v' has 10.5 at row 7 \(80 s \(day 0.00\)\), "
                                         r"outside its range \[0, 10\]"):
        mon2.update(bad, mon2.start())


def test_datetime_time_columns_are_seconds_not_raw_counts(coil, tmp_path):
    """A Parquet timestamp column is read as seconds (it once read as microseconds: 8,639 restarts a day)."""
    from incipient.io.tables import read_columns

    cfg, model, df = coil
    day = df.iloc[:DAY_ROWS].copy()
    day["t_s"] = pd.Timestamp("2026-07-01", tz="UTC") + pd.to_timedelta(day["t_s"], unit="s")
    day.to_parquet(tmp_path / "d.parquet")
    cols = next(read_columns(tmp_path / "d.parquet", ["t_ao_degc", "u_v", "m_air_desired_kg_s"], ["t_s"]))
    mon = FaultMonitor(MonitorSpec.fe_only(cfg.estimator(model)))
    r, s = mon.update(cols, mon.start())
    assert s.n_restarts == 0 and s.n_filled == 0 and len(r) == DAY_ROWS
    assert r.t_s[0] == pd.Timestamp("2026-07-01 00:00:10", tz="UTC").timestamp()
    r2, _ = mon.update(df.iloc[:DAY_ROWS].drop(columns=["t_s"]), mon.start())
    assert np.array_equal(r2.f_hat, r.f_hat)
    with pytest.raises(ValueError, match="column 't_s' must hold times in seconds or datetimes"):
        mon.update({**{c: df[c].to_numpy()[:10] for c in ("t_ao_degc", "u_v", "m_air_desired_kg_s")},
                    "t_s": np.array(["2026-07-01 00:00"] * 10, dtype=object)}, mon.start())
