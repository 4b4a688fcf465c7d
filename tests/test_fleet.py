"""A fleet of units on dask: the manifest, a local cluster end to end on a small simulated fleet (daily files,
exact against one in-process update, idempotent re-runs), a bad unit failing alone, a worker killed
mid-run, the command line."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from incipient.fleet import FleetManifest, ManifestError, read_summary, simulate_fleet, update_fleet
from incipient.fleet.plan import plan_batches
from incipient.fleet.tasks import UnitTask
from incipient.monitor import FaultMonitor, MonitorWarning
from incipient.monitor.store import load_unit, read_history
from incipient.monitor.unit import spec_from_model_file

ENV = {**os.environ, "MPLBACKEND": "Agg"}
DATA_COLUMNS = ["t_s", "t_ao_degc", "u_v", "m_air_desired_kg_s"]


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """Six units of D1/D2 (per-design models), three days each, one data file a day."""
    return simulate_fleet(tmp_path_factory.mktemp("sim"), 6, 3, seed=3, daily=True, designs=["D1", "D2"],
                          train_days=7)


@pytest.fixture(scope="module")
def client(sim):
    """A LocalCluster of two single-threaded worker processes, as `fleet update` starts one; the kernels are
    compiled (or loaded) here first, so the workers find them in numba's cache."""
    from distributed import Client, LocalCluster

    import dask

    from incipient.fleet.cluster import LOCAL_OPTIONS, LOCAL_WORKER_CONFIG
    from incipient.fleet.tasks import model_key, warm_worker

    model = sim.models["D1"]
    warm_worker(model_key(model.read_bytes()), str(model))
    with dask.config.set(LOCAL_WORKER_CONFIG):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, **LOCAL_OPTIONS)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _manifest(sim, days):
    """The simulated fleet's manifest, limited to the first ``days`` daily files."""
    path = sim.out_dir / f"fleet-{days}.toml"
    path.write_text((sim.out_dir / "fleet.toml").read_text().replace("/day-*.parquet", f"/day-000[1-{days}].parquet"))
    return path


def _reference(sim, unit_id):
    """One in-process monitor update over the unit's whole record."""
    files = sorted((sim.out_dir / "data" / unit_id).glob("day-*.parquet"))
    df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    entry = FleetManifest.load(sim.manifest).unit(unit_id)
    monitor = FaultMonitor(spec_from_model_file(entry.model))
    with warnings.catch_warnings():  # what the data make the monitor say (a fleet keeps it in the outcome)
        warnings.simplefilter("ignore", MonitorWarning)
        result, state = monitor.update({c: df[c].to_numpy() for c in df.columns}, monitor.start())
    return result, state, len(df)


def _no_temporaries(root):
    return [p for p in Path(root).rglob("*") if ".tmp-" in p.name]


# ------------------------------------------------------------------------------------------------ manifest
def test_simulated_fleet_keeps_the_truth_apart(sim):
    truth = sim.truth_table()
    assert list(truth["unit"]) == [f"ahu-{i:04d}" for i in range(1, 7)]
    assert set(truth["design"]) == {"D1", "D2"} and set(truth["fault"]) <= {"none", "fouling", "actuator-drift"}
    assert truth["seed"].nunique() == 6
    assert set(sim.models) == {"D1", "D2"}
    for uid in truth["unit"]:
        days = sorted((sim.out_dir / "data" / uid).glob("day-*.parquet"))
        assert [p.name for p in days] == ["day-0001.parquet", "day-0002.parquet", "day-0003.parquet"]
        assert list(pd.read_parquet(days[0]).columns) == DATA_COLUMNS  # measured columns only
        t = pd.read_parquet(sim.out_dir / "truth" / f"{uid}.parquet")
        assert len(t) == 3 * 8640 and "fault_air_flow_reduction_kg_s" in t
    info = json.loads((sim.out_dir / "simulation.json").read_text())
    assert info["seed"] == 3 and info["models"] == "per-design" and info["train"]["days"] == 7.0
    from incipient.models import FuzzyRelationalModel

    for path in sim.models.values():  # fitted as `incipient fit` fits, without --tune: held-out days and a band
        trust = FuzzyRelationalModel.load(path).saved_extra_["trust"]
        assert abs(trust["rows"]["validation"] - 0.25 * 7 * 8640) <= 1 and trust["tuning"] is None  # 7 days trained
        assert trust["band"]["half_width"] > 0 and trust["rule"]["channel"] == "m_air_desired_kg_s"


def test_manifest_toml_csv_and_round_trip(sim, tmp_path):
    m = FleetManifest.load(sim.manifest)
    assert m.ids == [f"ahu-{i:04d}" for i in range(1, 7)] and len(m.models()) == 2
    files, missing = m.units[0].files()
    assert len(files) == 3 and not missing
    again = FleetManifest.load(m.to_toml(sim.out_dir / "copy.toml"))
    assert again.units == m.units
    rows = ["id,data,model,online,fef_tau_s,time_zone"]
    for u in m:
        rows.append(f"{u.id},{u.data[0]},{u.model},weekly,43200,America/Denver")
    (tmp_path / "fleet.csv").write_text("\n".join(rows) + "\n")
    c = FleetManifest.load(tmp_path / "fleet.csv")
    assert c.ids == m.ids and c.units[0].online == "weekly" and c.units[0].overrides == {"fef_tau_s": 43200.0}
    assert c.units[0].reading == (("time_zone", "America/Denver"),)
    assert FleetManifest.load(c.to_toml(tmp_path / "c.toml")).units == c.units
    defaults = FleetManifest.from_dict(
        {"defaults": {"model": m.units[0].model, "estimator": {"c1": 4.0}, "reading": {"time_zone": "Europe/Paris"}},
         "units": [{"id": "a", "data": "x.parquet", "estimator": {"c2": 2.0},
                    "reading": {"time_format": "%d/%m/%Y %H:%M"}}]}, base=tmp_path)
    assert defaults.units[0].overrides == {"c1": 4.0, "c2": 2.0}
    assert dict(defaults.units[0].reading) == {"time_zone": "Europe/Paris", "time_format": "%d/%m/%Y %H:%M"}


@pytest.mark.parametrize("change, message", [
    ({"colour": "red"}, "unknown key(s) ['colour']"),
    ({"units": [{"id": "a", "data": "x.parquet", "roles": {}}]}, "unit 'a': unknown key(s) ['roles']"),
    ({"units": [{"id": "a", "data": "x.parquet", "estimator": {"gain": 1.0}}]}, "estimator: unknown key(s) ['gain']"),
    ({"units": [{"id": "a", "data": "x.parquet", "alarm": {"threshold_h": 1.0}}]},
     "unit 'a' alarm: unknown key(s) ['threshold_h']"),
    ({"units": [{"id": "a", "data": "x.parquet", "alarm": {"threshold": "high"}}]},
     "unit 'a': alarm.threshold must be a finite number, got 'high'"),
    ({"units": [{"id": "a", "data": "x.parquet", "alarm": {"persistence_h": -1}}]},
     "unit 'a': alarm.persistence_h must be >= 0, got -1"),
    ({"units": [{"id": "a", "data": "x.parquet", "alarm": {"threshold": 0.0}}]}, "alarm.threshold must be > 0"),
    ({"units": [{"id": "a", "data": "x.parquet", "reading": {"max_gap_s": 600}}]},
     "unit 'a' reading: unknown key(s) ['max_gap_s']"),
    ({"defaults": {"alarm": {"threshold": 0.02}},
      "units": [{"id": "a", "data": "x.parquet", "alarm": {"clear": 0.03}}]},
     "unit 'a': alarm.clear (0.03) must be below alarm.threshold (0.02)"),
    ({"units": [{"id": "a", "data": "x.parquet", "alarm": 0.02}]}, "alarm must be a table"),
    ({"units": [{"id": "a", "data": "x.parquet", "points": "maps/none.toml"}]},
     "unit 'a': points file"),
    ({"units": [{"id": "a", "data": "x.parquet"}, {"id": "a", "data": "y.parquet"}]}, "'a' appears more than once"),
    ({"units": [{"id": "../a", "data": "x.parquet"}]}, "id must be"),
    ({"units": [{"id": "a", "data": "x.parquet", "model": "nope.npz"}]}, "nope.npz' does not exist"),
    ({"units": [{"id": "a", "data": "x.parquet", "online": "fortnightly"}]}, "online: schedule must be"),
    ({"units": [{"id": "a", "data": []}]}, "data must be"),
    ({"units": []}, "no units"),
    ({"version": 2}, "version 2"),
])
def test_manifest_mistakes_are_named(sim, change, message):
    raw = {"units": [{"id": "a", "data": "x.parquet"}], **change}
    raw["defaults"] = {"model": str(sim.models["D1"]), **raw.get("defaults", {})}
    with pytest.raises(ManifestError, match=None) as err:
        FleetManifest.from_dict(raw, base=sim.out_dir, where="fleet.toml")
    assert message in str(err.value)


def test_csv_manifest_mistakes_are_named(sim, tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text(f"id,data,model,colour\na,x.parquet,{sim.models['D1']},red\n")
    with pytest.raises(ManifestError, match=r"unknown column\(s\) \['colour'\]"):
        FleetManifest.load(p)
    with pytest.raises(ManifestError, match="no such manifest file"):
        FleetManifest.load(tmp_path / "none.toml")


def test_manifest_points_and_alarm_settings(sim, tmp_path):
    """points (a path relative to the manifest, like model) and alarm (the --alarm-* options' names and units,
    a unit's table merged over the defaults'), in TOML and CSV, and back through to_toml."""
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "a.toml").write_text('u_v = "AHU-A:VLV"\n')
    (tmp_path / "maps" / "b.csv").write_text("column,point\nu_v,AHU-B:VLV\n")
    model = str(sim.models["D1"])
    m = FleetManifest.from_dict(
        {"defaults": {"model": model, "alarm": {"threshold": 0.05, "persistence_h": 6}},
         "units": [{"id": "a", "data": "a.parquet", "points": "maps/a.toml", "alarm": {"persistence_h": 24}},
                   {"id": "b", "data": "b.parquet"}]}, base=tmp_path)
    a, b = m.units
    assert a.points == str(tmp_path / "maps" / "a.toml") and b.points is None
    assert dict(a.alarm) == {"threshold": 0.05, "persistence_h": 24.0} and dict(b.alarm) == {"threshold": 0.05,
                                                                                             "persistence_h": 6.0}
    assert a.alarm_settings == {"threshold": 0.05, "persistence_s": 24 * 3600.0}  # as monitor start maps them
    assert m.points_files() == [a.points]
    assert FleetManifest.load(m.to_toml(tmp_path / "copy.toml")).units == m.units
    (tmp_path / "fleet.csv").write_text(
        "id,data,model,points,alarm_threshold,alarm_clear,alarm_persistence_h,alarm_clear_h\n"
        f"a,a.parquet,{model},maps/b.csv,0.04,0.01,2,3\n"
        f"b,b.parquet,{model},,,,,\n")
    c = FleetManifest.load(tmp_path / "fleet.csv")
    assert c.units[0].points == str(tmp_path / "maps" / "b.csv") and c.units[1].points is None
    assert c.units[0].alarm_settings == {"threshold": 0.04, "clear": 0.01, "persistence_s": 7200.0,
                                         "clear_s": 10800.0}
    assert c.units[1].alarm == ()
    bad = tmp_path / "bad.csv"
    bad.write_text(f"id,data,model,alarm_threshold\na,a.parquet,{model},high\n")
    with pytest.raises(ManifestError, match=r"unit 'a'\): alarm_threshold must be a number, got 'high'"):
        FleetManifest.load(bad)
    bad.write_text(f"id,data,model,points\na,a.parquet,{model},maps/missing.csv\n")
    with pytest.raises(ManifestError, match=r"unit 'a'\): points file .*maps/missing.csv' does not exist"):
        FleetManifest.load(bad)
    (tmp_path / "maps" / "broken.toml").write_text("u_v = 3\n")
    with pytest.raises(ManifestError, match=r"unit 'a': points: .*broken.toml.*'u_v' is not a string"):
        FleetManifest.from_dict({"units": [{"id": "a", "data": "a.parquet", "model": model,
                                            "points": "maps/broken.toml"}]}, base=tmp_path)


def test_a_fleet_sampled_every_minute_keeps_every_sixth_row_and_its_model_runs_at_that_rate(tmp_path):
    from incipient.models import FuzzyRelationalModel

    from incipient.fleet.simulate import _faults
    from incipient.plants.coil import CoolingCoilSubsystem

    minute = simulate_fleet(tmp_path / "s60", 2, 1, seed=5, models="shared", train_days=2, sample_time_s=60)
    for sc in minute.units:  # the unit simulated again at the simulator's 10 s, from its recorded scenario
        uid = sc["unit"]
        rec = CoolingCoilSubsystem(sc["design"]).simulate(86_400.0, faults=_faults(sc), seed=sc["seed"])
        b = pd.read_parquet(minute.out_dir / "data" / f"{uid}.parquet")
        assert len(b) == 1440 and b["t_s"].iloc[0] == 60.0 and np.all(np.diff(b["t_s"]) == 60.0)
        for c in DATA_COLUMNS:  # instantaneous samples: every sixth 10-s row
            assert np.array_equal(b[c].to_numpy(), np.asarray(rec[c])[5::6]), c
        t = pd.read_parquet(minute.out_dir / "truth" / f"{uid}.parquet")
        assert np.array_equal(t["t_s"], b["t_s"])
    model = FuzzyRelationalModel.load(minute.models["shared"])
    assert model.sample_time_s == 60.0 and model.saved_extra_["config"]["sample_time_s"] == 60.0
    assert json.loads((minute.out_dir / "simulation.json").read_text())["sample_time_s"] == 60.0
    entry = FleetManifest.load(minute.manifest).unit("ahu-0001")
    df = pd.read_parquet(entry.data[0])
    monitor = FaultMonitor(spec_from_model_file(entry.model))
    result, _ = monitor.update({c: df[c].to_numpy() for c in df.columns}, monitor.start())
    assert len(result.f_hat) == 1440 and result.valid.any() and np.all(np.isfinite(result.f_hat))
    with pytest.raises(ValueError, match=r"sample_time_s must be a whole multiple of the simulator's 10 s step, got 15"):
        simulate_fleet(tmp_path / "bad", 1, 1, sample_time_s=15)
    assert not (tmp_path / "bad").exists()


def test_batches_hold_about_a_second_of_work():
    small = [UnitTask(f"s{i}", "", (), rows=8640) for i in range(100)]  # a unit-day each
    big = [UnitTask(f"b{i}", "", (), rows=3_153_600) for i in range(3)]  # a unit-year each
    batches = plan_batches(small + big, n_workers=2)
    assert sorted(t.id for b in batches for t in b) == sorted(t.id for t in small + big)
    assert all(len(b) == 1 for b in batches[:3]) and {b[0].id for b in batches[:3]} == {"b0", "b1", "b2"}
    assert all(len(b) >= 10 for b in batches[3:-1])  # ~1 s of unit-days: about 18 per task
    assert [len(b) for b in plan_batches(small[:5], 2, units_per_task=2)] == [2, 2, 1]


def test_a_text_export_costs_more_than_a_parquet_file_of_the_same_rows(tmp_path):
    from incipient.fleet.plan import CSV_BYTES_PER_ROW, PARQUET_BYTES_PER_ROW, UNIT_COST_S, estimate_cost_s

    day_rows = 1440
    csv, pq = tmp_path / "day.csv", tmp_path / "day.parquet"
    csv.write_bytes(b"x" * int(day_rows * CSV_BYTES_PER_ROW))
    pq.write_bytes(b"x" * int(day_rows * PARQUET_BYTES_PER_ROW))
    c_csv, c_pq = estimate_cost_s([csv]) - UNIT_COST_S, estimate_cost_s([pq]) - UNIT_COST_S
    assert c_pq == pytest.approx(day_rows * 0.6e-6, rel=0.01) and c_csv > 20 * c_pq
    assert estimate_cost_s([csv, tmp_path / "missing.csv"]) == estimate_cost_s([csv])  # unseen counts 0
    # batching follows the estimated seconds where a task has them
    tasks = [UnitTask(f"t{i}", "", (), rows=1440, cost_s=0.5) for i in range(8)]
    assert [len(b) for b in plan_batches(tasks, n_workers=2)] == [2, 2, 2, 2]


# ------------------------------------------------------------------------------------------------ local cluster
def test_fleet_end_to_end_daily_exact_and_idempotent(sim, client, tmp_path):
    out = tmp_path / "fleet"
    r1 = update_fleet(_manifest(sim, 1), out, client=client)
    assert r1.counts() == {"updated": 6, "up-to-date": 0, "failed": 0}
    assert all(o.created and o.files_applied == 1 and o.rows_added == 8640 for o in r1.outcomes)
    r2 = update_fleet(sim.manifest, out, client=client)  # all three days: the first is skipped, seen before
    assert r2.counts()["updated"] == 6
    assert all(o.files_applied == 2 and o.files_skipped == 1 and o.rows_added == 2 * 8640 and not o.created
               for o in r2.outcomes)
    for o in r2.outcomes:  # two runs of daily files equal one in-process update, bit for bit
        ref, ref_state, n = _reference(sim, o.unit)
        assert o.samples == n and o.f_hat == ref_state.f_hat_valid  # the last valid sample's, as monitor show
        unit = load_unit(out / "units" / f"{o.unit}.state")
        hist = read_history(out / "units" / f"{o.unit}.state", unit.parts)
        assert unit.parts == 3 and len(hist) == n
        np.testing.assert_array_equal(hist["f_hat"].to_numpy(), ref.f_hat)
    df = read_summary(out).to_dataframe()
    assert list(df["rank"]) == [1, 2, 3, 4, 5, 6] and df["f_hat"].is_monotonic_decreasing
    # the models carry a band (fitted as `incipient fit` does), so every unit has the default alarm rule; none is
    # raised: in three days no fault has grown past 0.3/year x 1.5 days = 0.0012 of design flow, far inside the band
    # (the bands come from 1.75 held-out days, the short record `--train-days` warns of: a false alarm is possible)
    assert df["alarm"].notna().all() and not df["alarm"].astype(bool).any()
    assert all(load_unit(out / "units" / f"{o.unit}.state").state.alarm.active == 0 for o in r2.outcomes)
    for o in r2.outcomes:
        spec = load_unit(out / "units" / f"{o.unit}.state").spec
        assert spec.trust.band is not None and spec.alarm.basis == "band x 1"
        assert spec.alarm.threshold == spec.trust.band.half_width
    assert r2.run["n_workers"] == 2 and r2.run["workers"][0]["kernels_compiled"] == 0
    assert not (out / "runs").exists() and not _no_temporaries(out)
    seq = {o.unit: load_unit(out / "units" / f"{o.unit}.state").state.seq for o in r2.outcomes}
    # again, with a schedule the units were not created with: nothing new, nothing changed, the setting named
    r3 = update_fleet(_weekly(sim), out, client=client)
    assert r3.counts() == {"updated": 0, "up-to-date": 6, "failed": 0}
    assert all(o.files_skipped == 3 and o.rows_added == 0 for o in r3.outcomes)
    assert all("online 'weekly'" in o.warnings[0] for o in r3.outcomes)
    assert seq == {o.unit: load_unit(out / "units" / f"{o.unit}.state").state.seq for o in r3.outcomes}


def _weekly(sim):
    from dataclasses import replace

    m = FleetManifest.load(sim.manifest)
    return FleetManifest(tuple(replace(u, online="weekly") for u in m), m.path)


def test_a_bad_unit_fails_alone(sim, client, tmp_path):
    m = FleetManifest.load(sim.manifest)
    good = m.units[0]
    bad_dir = tmp_path / "bad"
    bad_dir.mkdir()
    day = pd.read_parquet(sim.out_dir / "data" / good.id / "day-0001.parquet")
    day.drop(columns=["u_v"]).to_parquet(bad_dir / "no_u.parquet")
    day.iloc[::-1].to_parquet(bad_dir / "backwards.parquet")
    day.drop(columns=["t_s"]).to_parquet(bad_dir / "no_time.parquet")
    from dataclasses import replace

    bad = [replace(good, id="no-column", data=(str(bad_dir / "no_u.parquet"),)),
           replace(good, id="missing-file", data=(str(bad_dir / "nothing-*.parquet"),)),
           replace(good, id="backwards", data=(str(bad_dir / "backwards.parquet"),)),
           replace(good, id="no-time", data=(str(bad_dir / "no_time.parquet"),)),
           # a good file and a bad one: neither is applied (the bad one's time is not known), and it says so
           replace(good, id="one-bad-of-two", data=(str(sim.out_dir / "data" / good.id / "day-0001.parquet"),
                                                    str(bad_dir / "no_time.parquet")))]
    manifest = FleetManifest(tuple(m.units[:3]) + tuple(bad), "mixed.toml")
    out = tmp_path / "fleet"
    # through the cluster's address (as `--scheduler`), all in one task: each unit still fails alone
    r = update_fleet(manifest, out, scheduler=client.scheduler.address, units_per_task=8)
    assert r.run["cluster"] == "remote" and r.run["n_workers"] == 2
    assert r.counts() == {"updated": 3, "up-to-date": 0, "failed": 5}
    errors = {o.unit: (o.error_type, o.error) for o in r.failed}
    assert errors["no-column"][0] == "ValueError" and "lacks column(s) ['u_v']" in errors["no-column"][1]
    assert errors["missing-file"][0] == "MissingDataError" and "nothing-*.parquet" in errors["missing-file"][1]
    assert errors["backwards"][0] == "DataOrderError"
    assert errors["no-time"][0] == "DataFileError" and "no time column 't_s'" in errors["no-time"][1]
    assert "(none" not in errors["no-time"][1]
    kind, text = errors["one-bad-of-two"]
    assert kind == "DataFileError" and "no_time.parquet has no time column" in text
    assert "none of the unit's 2 files was applied this run" in text
    for uid in errors:  # created, then refused: the unit is there, unchanged; a unit without data is not made
        if uid == "missing-file":
            assert not (out / "units" / f"{uid}.state").exists()
            continue
        assert load_unit(out / "units" / f"{uid}.state").state.n_samples == 0
    df = read_summary(out).to_dataframe()
    assert set(df.loc[df["status"] == "failed", "unit"]) == set(errors)
    assert df.loc[df["unit"] == "no-column", "error"].iloc[0].startswith("no_u.parquet lacks column(s)")
    # a unit that has seen nothing takes the corrected manifest's settings (nothing to keep), with its data
    fixed = replace(bad[0], data=good.data, estimator=(("c1", 4.0),))
    r = update_fleet(FleetManifest((fixed,), "fixed.toml"), out, client=client)
    assert r.counts() == {"updated": 1, "up-to-date": 0, "failed": 0}, [o.error for o in r.outcomes]
    unit = load_unit(out / "units" / "no-column.state")
    assert unit.spec.estimator.c1 == 4.0 and unit.state.n_samples > 0


def test_a_points_mapping_and_alarm_settings_reach_the_units(sim, client, tmp_path):
    """A unit whose export names its points differently works with its mapping file (the numbers of the unit
    with the plain data, bit for bit) and fails alone without it; a mapping naming no column or role fails
    its unit, naming the manifest's file; the manifest's alarm settings are the unit's alarm rule; a later
    manifest that asks for another threshold is warned of and not applied."""
    from incipient.fleet.commands import show_command

    uid = "ahu-0001"
    renamed = {"t_ao_degc": "AHU 1 : Supply Temp", "u_v": "AHU 1 : CLG VLV", "m_air_desired_kg_s": "AHU 1 : SA FLOW"}
    (tmp_path / "export").mkdir()
    for f in sorted((sim.out_dir / "data" / uid).glob("day-*.parquet")):
        pd.read_parquet(f).rename(columns=renamed).to_parquet(tmp_path / "export" / f.name)
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "ahu-1.toml").write_text("".join(f'{k} = "{v.lower()}"\n' for k, v in renamed.items()))
    (tmp_path / "maps" / "wrong.csv").write_text("column,point\nSupply_Air_Temp,AHU 1 : Supply Temp\n")
    model = FleetManifest.load(sim.manifest).unit(uid).model
    plain = f"{sim.out_dir / 'data' / uid}/day-*.parquet"
    manifest = tmp_path / "fleet.toml"

    def write(threshold):
        manifest.write_text(f"""
[defaults]
model = "{model}"
alarm = {{ persistence_h = 6 }}
[[units]]
id = "plain"
data = "{plain}"
alarm = {{ threshold = {threshold}, clear = 0.01 }}
[[units]]
id = "mapped"
data = "export/day-*.parquet"
points = "maps/ahu-1.toml"
[[units]]
id = "unmapped"
data = "export/day-*.parquet"
[[units]]
id = "wrong-map"
data = "export/day-*.parquet"
points = "maps/wrong.csv"
""")
        return manifest

    out = tmp_path / "fleet"
    r = update_fleet(write(0.02), out, client=client)
    got = {o.unit: o for o in r.outcomes}
    assert got["plain"].status == got["mapped"].status == "updated" and got["mapped"].rows_added == 3 * 8640
    assert got["mapped"].f_hat == got["plain"].f_hat
    hist = {u: read_history(out / "units" / f"{u}.state", 3)["f_hat"].to_numpy() for u in ("plain", "mapped")}
    np.testing.assert_array_equal(hist["mapped"], hist["plain"])
    assert got["unmapped"].status == "failed" and "lacks column(s) ['t_ao_degc', 'u_v'" in got["unmapped"].error
    assert got["wrong-map"].status == "failed" and got["wrong-map"].error_type == "PointError"
    error = got["wrong-map"].error
    assert str(tmp_path / "maps" / "wrong.csv") in error and "'Supply_Air_Temp'" in error and "incipient-fleet" not in error
    df = read_summary(out).to_dataframe()
    assert df.loc[df["unit"] == "unmapped", "error"].iloc[0].startswith("day-0001.parquet lacks column(s)")
    mapped = load_unit(out / "units" / "mapped.state").spec
    assert mapped.config["reading"]["points"] == {k: v.lower() for k, v in renamed.items()}
    lines = []
    show_command(out, unit="plain", as_json=True, echo=lines.append)
    rule = json.loads(lines[0])["state"]["alarm"]["rule"]
    assert rule == {"threshold": 0.02, "clear": 0.01, "persistence_s": 6 * 3600.0, "clear_s": 6 * 3600.0,
                    "basis": "given", "side": 0}
    assert load_unit(out / "units" / "mapped.state").spec.alarm.persistence_s == 6 * 3600.0  # the defaults' table
    lines = []
    show_command(out, unit="plain", echo=lines.append)
    assert any("raised beyond +-0.02 for 6 valid h (threshold: given)" in ln for ln in lines), lines
    # settings are those a unit was created with
    r = update_fleet(write(0.03), out, client=client)
    got = {o.unit: o for o in r.outcomes}
    assert got["plain"].status == "up-to-date" and any("alarm.threshold 0.03" in w for w in got["plain"].warnings)
    assert load_unit(out / "units" / "plain.state").spec.alarm.threshold == 0.02
    assert not got["mapped"].warnings  # the same mapping: nothing to warn of


@pytest.fixture(scope="module")
def long_fleet(tmp_path_factory, sim):
    """Four units with the same 50-day record (a test-only size: an update takes long enough to be killed
    in the middle), a shared model."""
    from incipient.plants.coil import CoolingCoilSubsystem

    d = tmp_path_factory.mktemp("long")
    rec = CoolingCoilSubsystem("D1").simulate(50 * 86_400.0, seed=8)
    pd.DataFrame({c: rec[c] for c in DATA_COLUMNS}).to_parquet(d / "long.parquet")
    lines = ["[defaults]", f'model = "{sim.models["D1"]}"', ""]
    for i in range(4):
        lines += ["[[units]]", f'id = "long-{i}"', 'data = "long.parquet"', ""]
    (d / "fleet.toml").write_text("\n".join(lines))
    return d


def _journals(out):
    found = []
    for p in out.glob("runs/*/*.json"):
        try:
            found.append(json.loads(p.read_text()))
        except FileNotFoundError:  # the run has just finished
            pass
    return found


def test_a_killed_worker_loses_nothing(long_fleet, client, tmp_path):
    out = tmp_path / "fleet"
    got = {}
    runner = threading.Thread(target=lambda: got.setdefault("r", update_fleet(long_fleet / "fleet.toml", out,
                                                                             client=client, units_per_task=2)))
    pids = set(client.run(os.getpid).values())
    runner.start()
    victim, deadline = None, time.monotonic() + 60
    while victim is None and time.monotonic() < deadline:  # a worker that has finished one unit of its task
        journals = _journals(out)  # and is in the next
        done = {j["pid"] for j in journals if j["outcome"] is not None}
        busy = [j["pid"] for j in journals if j["outcome"] is None and j["pid"] in done]
        victim = busy[0] if busy else None
        time.sleep(0.005)
    assert victim in pids, "no worker was caught in the middle of a task"
    os.kill(victim, signal.SIGKILL)
    runner.join(120)
    r = got["r"]
    assert r.counts() == {"updated": 4, "up-to-date": 0, "failed": 0}
    attempts = sorted(o.attempts for o in r.outcomes)
    assert attempts == [1, 1, 1, 2]  # the killed unit ran twice; its task's finished unit was not updated again
    n = len(pd.read_parquet(long_fleet / "long.parquet", columns=["t_s"]))
    f_hats = set()
    for o in r.outcomes:  # every unit ends exactly once, every state whole
        unit = load_unit(out / "units" / f"{o.unit}.state")
        assert o.rows_added == n and unit.state.n_samples == n and unit.parts == 1
        assert len(read_history(out / "units" / f"{o.unit}.state", unit.parts)) == n
        f_hats.add(unit.state.f_hat)
    assert len(f_hats) == 1 and f_hats == {r.outcomes[0].f_hat}
    assert not _no_temporaries(out)


# ------------------------------------------------------------------------------------------------ command line
def _cli(*args):
    return subprocess.run([sys.executable, "-m", "incipient", *map(str, args)], capture_output=True, text=True,
                          env=ENV)


def test_fleet_command_line(tmp_path):
    sim_dir, out = tmp_path / "sim", tmp_path / "fleet"
    r = _cli("fleet", "simulate", "--units", 3, "--days", 1, "--out", sim_dir, "--models", "shared", "--seed", 4,
             "--train-days", 7)
    assert r.returncode == 0, r.stderr
    assert (sim_dir / "fleet.toml").exists() and (sim_dir / "models" / "coil.npz").exists()
    r = _cli("fleet", "update", sim_dir / "fleet.toml", "--out", out, "--workers", 1)
    assert r.returncode == 0, r.stderr
    assert "3 units: 3 updated, 0 up to date, 0 failed" in r.stdout
    r = _cli("fleet", "show", out)
    assert r.returncode == 0 and "ahu-0001" in r.stdout
    row = next(line for line in r.stdout.splitlines() if "ahu-0001" in line)
    assert " alarm " in r.stdout and " no " in row  # the alarm column: the unit has a rule (a band), not raised
    r = _cli("fleet", "show", out, "--unit", "ahu-0002", "--json")
    assert r.returncode == 0 and json.loads(r.stdout)["state"]["samples"] == 8640
    r = _cli("fleet", "show", out, "--unit", "ahu-9")
    assert r.returncode == 1 and "no unit 'ahu-9'" in r.stderr
    (sim_dir / "bad.toml").write_text((sim_dir / "fleet.toml").read_text().replace("[[units]]", "[[units]]\ncolor = 1", 1))
    r = _cli("fleet", "update", sim_dir / "bad.toml", "--out", out)
    assert r.returncode == 1 and "unknown key(s) ['color']" in r.stderr


def test_the_local_workers_start_without_dasks_malloc_trim_threshold(monkeypatch):
    """The embedded cluster's workers keep glibc's adaptive mmap threshold (dask would set
    MALLOC_TRIM_THRESHOLD_ for them, which made a unit's update 10-28 % slower), even where this process
    has the variable (set by an earlier cluster or the shell), which is put back afterwards; dask's other
    settings for the workers stay."""
    import os

    from incipient.fleet.cluster import fleet_client

    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    with fleet_client(workers=1) as (c, info):
        env = c.run(lambda: (os.environ.get("MALLOC_TRIM_THRESHOLD_"), os.environ.get("OMP_NUM_THREADS")))
        inside = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    assert info["kind"] == "local"
    assert list(env.values()) == [(None, "1")]
    assert inside is None and os.environ.get("MALLOC_TRIM_THRESHOLD_") == "65536"


def test_imports_stay_lazy():
    code = ("import sys, incipient.monitor, incipient.monitor.unit, incipient.fleet; "
            "print(any(m.split('.')[0] in ('dask', 'distributed') for m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV)
    assert r.stdout.strip() == "False", r.stderr


def test_a_unit_that_reads_trend_logs_is_updated_from_its_daily_exports(client, tmp_path, monkeypatch):
    """Vendor exports (local text time stamps, degF, %, cfm): the fleet finds each file's span by the model's
    [reading] rules and its point mapping, and two daily exports give the unit the numbers of one
    `monitor update` over the same files; a second run skips them."""
    examples = Path(__file__).resolve().parents[1] / "examples" / "trendlog"
    train, test = tmp_path / "train.csv", tmp_path / "test.csv"
    for args in (("--days", 5, "--fault", "none", "--out", train),
                 ("--days", 4, "--fault", "valve-leak", "--seed", 3, "--start", "2017-07-06 00:00", "--out", test)):
        assert _cli("simulate", "--format", "trend-log", *args).returncode == 0
    model = tmp_path / "m.npz"
    r = _cli("fit", "--data", train, "--config", examples / "coil_trendlog.toml", "--points",
             examples / "ahu1_points.toml", "--out", model)
    assert r.returncode == 0, r.stderr
    rows = pd.read_csv(test, dtype=str, keep_default_na=False)
    cut = len(rows) // 2
    rows.iloc[:cut].to_csv(tmp_path / "day1.csv", index=False)
    rows.iloc[cut:].to_csv(tmp_path / "day2.csv", index=False)
    manifest = tmp_path / "fleet.toml"
    manifest.write_text(f'[[units]]\nid = "ahu1"\nmodel = "{model}"\ndata = ["day1.csv", "day2.csv"]\n')
    out = tmp_path / "fleet"
    res = update_fleet(manifest, out, client=client)
    assert res.counts() == {"updated": 1, "up-to-date": 0, "failed": 0}, [o.error for o in res.outcomes]
    unit = tmp_path / "ahu1.state"
    assert _cli("monitor", "start", "--model", model, "--out", unit).returncode == 0
    for day in ("day1.csv", "day2.csv"):
        assert _cli("monitor", "update", unit, "--data", tmp_path / day).returncode == 0
    ref = read_history(unit, load_unit(unit).parts)
    got = read_history(out / "units" / "ahu1.state", load_unit(out / "units" / "ahu1.state").parts)
    assert len(got) == len(ref) > 4000 and got["t_s"].iloc[0] > 1.4e9  # UTC seconds of 2017
    np.testing.assert_array_equal(got["f_hat"].to_numpy(), ref["f_hat"].to_numpy())
    again = update_fleet(manifest, out, client=client)
    assert again.counts()["up-to-date"] == 1 and again.outcomes[0].files_skipped == 2
    # each export's span is read once and kept beside the history, under its size and modification time
    from incipient.fleet import tasks as T

    state = out / "units" / "ahu1.state"
    cache = json.loads((out / "units" / "ahu1.history" / T.RANGES_NAME).read_text())
    assert sorted(cache["files"]) == sorted(str((tmp_path / d).resolve()) for d in ("day1.csv", "day2.csv"))
    read = []
    real = T._time_range
    monkeypatch.setattr(T, "_time_range", lambda f, spec: read.append(Path(f).name) or real(f, spec))
    files = [tmp_path / "day1.csv", tmp_path / "day2.csv"]
    spans = T._time_ranges(files, load_unit(state).spec, state)
    assert read == [] and spans[0][1] < spans[1][0] and spans[0][0] == got["t_s"].iloc[0]
    os.utime(tmp_path / "day2.csv", ns=(1, 1))  # touched: read again
    assert T._time_ranges(files, load_unit(state).spec, state) == spans and read == ["day2.csv"]
    # the same exports from a site an hour west: reading.time_zone in the manifest; an hour later in UTC
    manifest.write_text(f'[[units]]\nid = "west"\nmodel = "{model}"\ndata = ["day1.csv", "day2.csv"]\n'
                        'reading = { time_zone = "America/Chicago" }\n')
    res = update_fleet(manifest, out, client=client)
    assert res.counts()["updated"] == 1, [o.error for o in res.outcomes]
    west = read_history(out / "units" / "west.state", load_unit(out / "units" / "west.state").parts)
    np.testing.assert_array_equal(west["t_s"].to_numpy(), got["t_s"].to_numpy() + 3600.0)
    np.testing.assert_array_equal(west["f_hat"].to_numpy(), ref["f_hat"].to_numpy())
    # the summary keeps the unit's zone, and the fleet page gives its last sample in it, as its own page does
    from incipient.report import build_fleet_report
    from incipient.units import format_time

    assert res.outcomes[0].time_zone == "America/Chicago"
    assert read_summary(out).unit("west").time_zone == "America/Chicago"
    page = build_fleet_report(out)
    row = next(r for r in page.rows if r["unit"] == "west")
    assert page.when(row["last_t_s"], row["time_zone"]) == format_time(west["t_s"].iloc[-1], True, "America/Chicago")
    assert page.when(row["last_t_s"], row["time_zone"]).endswith(("CST", "CDT"))
    manifest.write_text(f'[[units]]\nid = "west"\nmodel = "{model}"\ndata = "day1.csv"\n'
                        'reading = { time_zone = "America/Chicgo" }\n')
    with pytest.raises(ManifestError, match=r"unit 'west'.*reading.time_zone"):
        FleetManifest.load(manifest)
    # an export cut off in its last line: its incomplete last sample is left out, and the next run knows the
    # file as seen (its span is that of its complete samples), not as an overlap for ever
    text = (tmp_path / "day2.csv").read_text().rstrip("\n")
    (tmp_path / "day2cut.csv").write_text(text[: text.rfind("\n") + 1 + len(text[text.rfind("\n") + 1:]) // 2])
    manifest.write_text(f'[[units]]\nid = "cut"\nmodel = "{model}"\ndata = ["day1.csv", "day2cut.csv"]\n')
    assert update_fleet(manifest, out, client=client).counts()["updated"] == 1
    again = update_fleet(manifest, out, client=client)
    assert again.counts() == {"updated": 0, "up-to-date": 1, "failed": 0}, [o.error for o in again.outcomes]
    # a file that overlaps what the unit has seen is refused, its times said in the unit's zone
    rows.iloc[cut + 100:].to_csv(tmp_path / "late.csv", index=False)
    manifest.write_text(f'[[units]]\nid = "cut"\nmodel = "{model}"\ndata = ["day1.csv", "day2cut.csv", '
                        '"late.csv"]\n')
    (failed,) = update_fleet(manifest, out, client=client).failed
    assert "late.csv holds samples from 2017-07-" in failed.error and "but the unit has seen samples up to" in \
        failed.error and "EDT" in failed.error


def test_the_fleet_page_counts_ranks_links_and_renders(sim, client, tmp_path):
    """`incipient fleet report`: one self-contained page from the last run's summary; a failed unit's error in
    its row; every unit's own report linked with --unit-pages; the page renders in headless chromium without
    a console message."""
    from test_report import _chromium, _screenshot

    from incipient.report import build_fleet_report

    manifest = sim.out_dir / "fleet-page.toml"  # beside the fleet's own: its paths are relative to it
    manifest.write_text(_manifest(sim, 1).read_text() + '\n[[units]]\nid = "gone"\ndata = "no-such.parquet"\n'
                        f'model = "{sim.models["D1"]}"\n')
    out = tmp_path / "fleet"
    res = update_fleet(manifest, out, client=client)
    assert res.counts() == {"updated": 6, "up-to-date": 0, "failed": 1}
    assert not (out / "units" / "gone.state").exists()  # its data are not there: the unit is not created
    page = tmp_path / "page.html"
    r = _cli("fleet", "report", out, "--out", page, "--unit-pages")
    assert r.returncode == 0, r.stderr
    assert "7 units, 0 active alarm(s)" in r.stdout and "1 failed; 6 unit pages" in r.stdout
    html = page.read_text()
    rep = build_fleet_report(out)
    assert [row["unit"] for row in rep.rows] == [o.unit for o in res.ranked() if o.unit != "gone"] + ["gone"]
    assert rep.rows[-1]["f_hat"] is None and ">–<" in html  # never updated: no estimate, listed last
    assert rep.counts == {"units": 7, "alarms": 0, "no_rule": 0, "soon": 0, "failed": 1}
    for o in res.outcomes:
        assert f">{o.unit}<" in html
        if o.status == "updated":
            assert f'href="page-units/{o.unit}.html"' in html and (tmp_path / "page-units" / f"{o.unit}.html").exists()
    assert "MissingDataError" in html and "no-such.parquet" in html
    assert "<script" not in html and "http://" not in html and "https://" not in html
    exe = _chromium()
    log = _screenshot(exe, page, tmp_path / "page.png", tmp_path / "profile")
    assert [line for line in log.splitlines() if ":CONSOLE" in line or "Uncaught" in line] == []
    r = _cli("fleet", "report", tmp_path / "nothing-here", "--out", tmp_path / "x.html")
    assert r.returncode == 1 and "no fleet directory" in r.stderr and not (tmp_path / "x.html").exists()


def test_a_unit_that_raised_and_cleared_alarms_says_so_in_the_summary_and_on_the_page(tmp_path):
    """The summary keeps how many alarms a unit has raised so far: a healthy-looking 'no' after two false
    alarms is not one that never raised any (fleet update's note, fleet show's table, the fleet page)."""
    from incipient.fleet.commands import format_summary
    from incipient.fleet.summary import SUMMARY_FILE, FleetResult
    from incipient.fleet.tasks import UnitOutcome
    from incipient.report import build_fleet_report
    from incipient.report.fleet import render_fleet_html

    rows = (UnitOutcome("ahu-3", "updated", f_hat=0.09, samples=100, alarm=False, alarms_raised=2),
            UnitOutcome("ahu-2", "updated", f_hat=0.15, samples=100, alarm=True, alarms_raised=1),
            UnitOutcome("ahu-1", "updated", f_hat=0.05, samples=100, alarm=False))
    (tmp_path / "fleet").mkdir()
    FleetResult(rows, {}).save(tmp_path / "fleet" / SUMMARY_FILE)
    back = read_summary(tmp_path / "fleet")
    assert [o.alarms_raised for o in back.ranked()] == [1, 2, 0]
    lines = format_summary(back, tmp_path / "fleet")
    assert any("ahu-3" in line and "2 alarm(s) raised so far" in line for line in lines)
    assert not any("ahu-1" in line and "raised so far" in line for line in lines)
    html = render_fleet_html(build_fleet_report(tmp_path / "fleet"))
    assert html.count("(raised 2× before, cleared)") == 1 and "(raised 1×" not in html  # active: no note


def test_a_unit_left_unarmed_is_told_apart_from_one_without_an_alarm_rule(tmp_path, monkeypatch):
    """A unit with a band but no alarm (its default threshold out of f_hat's reach) is not one that has no
    alarm rule because nothing could arm one: the summary keeps which, fleet show's note and the page say it."""
    from types import SimpleNamespace

    from incipient.fleet import tasks
    from incipient.fleet.commands import format_summary
    from incipient.fleet.summary import SUMMARY_FILE, FleetResult
    from incipient.fleet.tasks import UnitOutcome
    from incipient.report import build_fleet_report
    from incipient.report.fleet import render_fleet_html

    def unit(band):
        return SimpleNamespace(spec=SimpleNamespace(alarm=None, trust=SimpleNamespace(band=band)))

    monkeypatch.setattr(tasks, "_load", lambda path: unit(object()))
    assert tasks._standing(tmp_path / "u.state") == (None, True, 0, None, None)
    monkeypatch.setattr(tasks, "_load", lambda path: unit(None))
    assert tasks._standing(tmp_path / "u.state") == (None, False, 0, None, None)
    rows = (UnitOutcome("ahu-1", "updated", f_hat=0.09, samples=100, unarmed=True),
            UnitOutcome("ahu-2", "updated", f_hat=0.05, samples=100))
    (tmp_path / "fleet").mkdir()
    FleetResult(rows, {}).save(tmp_path / "fleet" / SUMMARY_FILE)
    back = read_summary(tmp_path / "fleet")
    assert [o.unarmed for o in back.ranked()] == [True, False]
    lines = format_summary(back, tmp_path / "fleet")
    from incipient.monitor.alarms import unarmed_text

    assert any("ahu-1" in line and f"alarm {unarmed_text()}" in line for line in lines)
    assert not any("ahu-2" in line and "armed" in line for line in lines)
    html = render_fleet_html(build_fleet_report(tmp_path / "fleet"))
    assert html.count(unarmed_text("f̂")) == 1  # the unarmed unit's reason, as monitor show and the report give it
    assert html.count("none configured") == 1
