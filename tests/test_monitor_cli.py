"""`incipient monitor` from the command line: daily updates in separate processes equal one update;
an interrupted update changes nothing; two updates of one unit at once never interleave."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from incipient.io import load_config
from incipient.monitor import FaultMonitor
from incipient.monitor.store import load_unit, read_history
from incipient.monitor.unit import spec_from_model_file

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
DAY = 86_400.0
DAY_ROWS = 8640
ENV = {**os.environ, "MPLBACKEND": "Agg"}


def _cli(*args, check=True):
    r = subprocess.run([sys.executable, "-m", "incipient", *map(str, args)], capture_output=True, text=True, env=ENV)
    if check:
        assert r.returncode == 0, r.stdout + r.stderr
    return r


def _fit_coil(tmp):
    from incipient.plants.coil import AirFlowSchedule, CoolingCoilSubsystem

    cfg = load_config(EXAMPLES / "coil_model.toml")
    df = CoolingCoilSubsystem("D1").simulate(14 * DAY, air_flow=AirFlowSchedule(0.6, 1.05), seed=11).to_dataframe()
    model = cfg.model().fit({c: df[c].to_numpy() for c in ("t_ao_degc", "u_v", "m_air_desired_kg_s")})
    return model.save(tmp / "coil.npz", extra={"config": cfg.raw})


def _fit_hammerstein(tmp):
    from incipient import HammersteinPlant
    from incipient.experiments.identification import excitation_record

    cfg = load_config(EXAMPLES / "hammerstein_model.toml")
    model = cfg.model().fit(excitation_record(HammersteinPlant(), 50_000, seed=1))
    return model.save(tmp / "hamm.npz", extra={"config": cfg.raw})


@pytest.fixture(scope="module")
def units(tmp_path_factory):
    """Two fitted models and 60 days of data for each, with the truth (coil: fouling; Hammerstein: a drifting
    actuator offset)."""
    from incipient import HammersteinPlant, Ramp, actuator_fault
    from incipient.plants.coil import CoilFaults, CoolingCoilSubsystem, FoulingFault

    tmp = tmp_path_factory.mktemp("units")
    coil_df = CoolingCoilSubsystem("D1").simulate(
        60 * DAY, faults=CoilFaults(fouling=FoulingFault(Ramp(0.12 / (365 * DAY)))), seed=5).to_dataframe()
    coil_df = coil_df[["t_s", "u_v", "m_air_desired_kg_s", "t_ao_degc", "fault_air_flow_reduction_kg_s"]]
    r = HammersteinPlant().simulate(60 * DAY, 0.3, dt_s=10.0, fault=actuator_fault(Ramp(0.02 / (30 * DAY))))
    hamm_df = pd.DataFrame({"t_s": r.t_s + 10.0, "u": r.u, "y": r.y, "fault": r.fault})
    coil, hamm = _fit_coil(tmp), _fit_hammerstein(tmp)
    return {"coil-fe": (coil, coil_df, None), "coil-two-week": (coil, coil_df, "two-week"),
            "hammerstein-fe": (hamm, hamm_df, None), "hammerstein-two-week": (hamm, hamm_df, "two-week")}


def _daily_files(df, d):
    d.mkdir()
    paths = []
    for k in range(len(df) // DAY_ROWS):
        p = d / f"day{k:02d}.parquet"
        df.iloc[k * DAY_ROWS : (k + 1) * DAY_ROWS].to_parquet(p)
        paths.append(p)
    return paths


def _in_process(model_path, df, online):
    from incipient.monitor import schedule_from_text

    mon = FaultMonitor(spec_from_model_file(model_path, schedule_from_text(online)))
    result, _ = mon.update(df, mon.start())
    return result


def _random_chunks(df, seed):
    rng, i, out = np.random.default_rng(seed), 0, []
    while i < len(df):
        j = min(len(df), i + int(rng.integers(1, 3 * DAY_ROWS)))
        out.append(df.iloc[i:j])
        i = j
    return out


#: days of the daily-process test: a process start costs about 1.5-3 s, and 4 units run a process a day each
DAYS = 30


def test_thirty_daily_updates_in_separate_processes_equal_one_update(units, tmp_path):
    """A 30-day record in one update, in random chunks, and in 30 daily `incipient monitor update`
    processes (state saved and loaded between them) gives bit-identical f_hat, stage and residual: FE only and
    OLFES two-week (MI stages at days 0 and 15), for the coil and for the Hammerstein plant with an identified
    FRM.  The units' daily processes run two at a time."""
    units = {name: (model, df.iloc[: DAYS * DAY_ROWS], online) for name, (model, df, online) in units.items()}
    files, states = {}, {}
    for name, (model, df, online) in units.items():
        files[name] = _daily_files(df, tmp_path / name)
        states[name] = tmp_path / f"{name}.state"
        _cli("monitor", "start", "--model", model, "--out", states[name], *(["--online", online] if online else []))
    names = list(units)
    said = {n: "" for n in names}
    for k in range(DAYS):
        for pair in (names[:2], names[2:]):
            procs = [subprocess.Popen([sys.executable, "-m", "incipient", "monitor", "update", str(states[n]),
                                       "--data", str(files[n][k])], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      env=ENV) for n in pair]
            for n, p in zip(pair, procs):
                out, err = p.communicate()
                assert p.returncode == 0, (out + err).decode()
                said[n] += out.decode()
    from incipient.monitor import schedule_from_text

    for seed, (name, (model, df, online)) in enumerate(units.items()):
        whole = _in_process(model, df, online)
        mon = FaultMonitor(spec_from_model_file(model, schedule_from_text(online)))
        state, parts = mon.start(), []
        for chunk in _random_chunks(df, seed):
            r, state = mon.update(chunk, state)
            parts.append(r)
        for col in ("f_hat", "stage", "residual"):
            assert np.array_equal(np.concatenate([getattr(p, col) for p in parts]), getattr(whole, col)), (name, col)
        unit = load_unit(states[name])
        hist = read_history(states[name], unit.parts)
        assert unit.parts == DAYS and len(hist) == len(df) == DAYS * DAY_ROWS
        for col in ("f_hat", "stage", "residual"):
            assert np.array_equal(hist[col].to_numpy(), getattr(whole, col)), (name, col)
        assert np.array_equal(hist["t_s"].to_numpy(), df["t_s"].to_numpy())
        s = json.loads(_cli("monitor", "show", states[name], "--json").stdout)
        assert s["samples"] == DAYS * DAY_ROWS and s["f_hat"] == whole.f_hat[-1]
        assert s["metrics"]["rmse"] == pytest.approx(whole.metrics()["rmse"], rel=1e-12)
        if online:
            assert s["mi_stages_done"] == 2 and set(hist["stage"]) == {"MI", "FE"}
            # each day an MI stage ended says what became of its update; show says whether one was kept
            assert said[name].count("  on-line learning: 1 MI stage(s): ") == 2, said[name]
            shown = _cli("monitor", "show", states[name]).stdout
            assert ("the model in use was learned on line" if s["model_learned"] else
                    "no update kept: the fitted model is in use") in shown
        else:
            assert "on-line learning" not in said[name]
        _cli("monitor", "plot", states[name], "--out", tmp_path / f"{name}.png")
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000


def test_killed_update_leaves_the_unit_as_it_was(units, tmp_path):
    model, df, _ = units["coil-fe"]
    big = pd.concat([df.assign(t_s=df["t_s"] + k * 60 * DAY) for k in range(3)], ignore_index=True)  # 180 days
    big.iloc[:DAY_ROWS].to_parquet(tmp_path / "first.parquet")
    big.iloc[DAY_ROWS:].to_parquet(tmp_path / "rest.parquet")
    ref = tmp_path / "ref.state"
    _cli("monitor", "start", "--model", model, "--out", ref, "--online", "two-week")
    _cli("monitor", "update", ref, "--data", tmp_path / "first.parquet")
    _cli("monitor", "update", ref, "--data", tmp_path / "rest.parquet", "--out", tmp_path / "ref.csv")
    unit = tmp_path / "u.state"
    _cli("monitor", "start", "--model", model, "--out", unit, "--online", "two-week")
    _cli("monitor", "update", unit, "--data", tmp_path / "first.parquet")
    before = unit.read_bytes()
    hist = tmp_path / "u.history"
    for delay in (0.0, 0.05, 0.3):
        # kill once the update is writing (its temporary history part exists), after ``delay`` more seconds
        p = subprocess.Popen([sys.executable, "-m", "incipient", "monitor", "update", str(unit), "--data",
                              str(tmp_path / "rest.parquet"), "--out", str(tmp_path / "u.csv")], env=ENV,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 120
        while p.poll() is None and not list(hist.glob(".part-000002.parquet.tmp-*")) and time.monotonic() < deadline:
            time.sleep(0.002)
        time.sleep(delay)
        p.send_signal(signal.SIGKILL)
        code = p.wait()
        assert code == -signal.SIGKILL, f"the update ended ({code}) before it could be killed mid-write"
        assert unit.read_bytes() == before, f"killed {delay} s into writing, the state changed"
        assert load_unit(unit).parts == 1 and not (tmp_path / "u.csv").exists()
    _cli("monitor", "update", unit, "--data", tmp_path / "rest.parquet", "--out", tmp_path / "u.csv")
    a, b = read_history(unit, 2), read_history(ref, 2)
    pd.testing.assert_frame_equal(a, b)
    assert (tmp_path / "u.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    assert not list(tmp_path.glob(".*tmp-*")) and not list((tmp_path / "u.history").glob(".*tmp-*"))


def test_two_updates_of_one_unit_at_once_never_interleave(units, tmp_path):
    model, df, _ = units["coil-fe"]
    df.iloc[: 3 * DAY_ROWS].to_parquet(tmp_path / "d.parquet")
    unit = tmp_path / "u.state"
    _cli("monitor", "start", "--model", model, "--out", unit)
    procs = [subprocess.Popen([sys.executable, "-m", "incipient", "monitor", "update", str(unit), "--data",
                               str(tmp_path / "d.parquet")], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    errors = [p.communicate()[1] for p in procs]
    results = [(p.returncode, err) for p, err in zip(procs, errors)]
    codes = sorted(c for c, _ in results)
    assert codes == [0, 1], results
    loser = next(err for c, err in results if c == 1)
    assert "already seen samples" in loser or "being updated by another process" in loser
    u = load_unit(unit)
    hist = read_history(unit, u.parts)
    assert u.parts == 1 and len(hist) == 3 * DAY_ROWS and u.state.n_samples == 3 * DAY_ROWS
    assert np.array_equal(hist["t_s"].to_numpy(), df["t_s"].to_numpy()[: 3 * DAY_ROWS])


def test_monitor_cli_errors(units, tmp_path):
    model, df, _ = units["coil-fe"]
    unit = tmp_path / "u.state"
    _cli("monitor", "start", "--model", model, "--out", unit)
    r = _cli("monitor", "start", "--model", model, "--out", unit, check=False)
    assert r.returncode == 1 and "exists" in r.stderr
    r = _cli("monitor", "start", "--model", model, "--out", tmp_path / "u.txt", check=False)
    assert r.returncode == 2 and "must end in .state" in r.stderr
    r = _cli("monitor", "update", tmp_path / "nope.state", "--data", tmp_path / "x.parquet", check=False)
    assert r.returncode == 1 and "no such unit state file" in r.stderr
    df.iloc[:100].drop(columns=["u_v"]).to_parquet(tmp_path / "bad.parquet")
    r = _cli("monitor", "update", unit, "--data", tmp_path / "bad.parquet", check=False)
    assert r.returncode == 1 and "lacks column(s) ['u_v']" in r.stderr
    assert load_unit(unit).parts == 0
    r = _cli("monitor", "start", "--model", model, "--out", tmp_path / "v.state", "--online", "fortnightly",
             check=False)
    assert r.returncode == 2 and "schedule must be" in r.stderr
    # a skipped day: taken (a restart after the gap), and said with its length; the skipped day is refused
    df.iloc[:DAY_ROWS].to_parquet(tmp_path / "d0.parquet")
    df.iloc[2 * DAY_ROWS : 3 * DAY_ROWS].to_parquet(tmp_path / "d2.parquet")
    df.iloc[DAY_ROWS : 2 * DAY_ROWS].to_parquet(tmp_path / "d1.parquet")
    _cli("monitor", "update", unit, "--data", tmp_path / "d0.parquet")
    r = _cli("monitor", "update", unit, "--data", tmp_path / "d2.parquet")
    assert "1 restart(s) after gaps" in r.stdout and "the longest gap: 24 h without data" in r.stdout, r.stdout
    assert "a file skipped?" in r.stdout and "(day 2.00)" in r.stdout and "1970" not in r.stdout  # the record's days
    r = _cli("monitor", "update", unit, "--data", tmp_path / "d1.parquet", check=False)
    assert r.returncode == 1 and "every row lies at or before that" in r.stderr, r.stderr


def test_a_model_fitted_without_a_fault_channel_gets_one_at_monitor_start(tmp_path):
    """The fault channel may come at monitor start: refused without --fault-column (naming it), and with it
    the same estimator as a [fault] table would give, validity without the fit's authority floor, no band,
    and a warning that says so."""
    from incipient import HammersteinPlant
    from incipient.experiments.identification import excitation_record

    cfg = load_config(EXAMPLES / "hammerstein_model.toml")
    fault = cfg.raw["fault"]
    model = cfg.model().fit(excitation_record(HammersteinPlant(), 20_000, seed=1))
    bare = {k: v for k, v in cfg.raw.items() if k != "fault"}
    path = model.save(tmp_path / "bare.npz", extra={"config": bare})
    r = _cli("monitor", "start", "--model", path, "--out", tmp_path / "a.state", check=False)
    assert r.returncode != 0 and "--fault-column" in r.stderr + r.stdout and not (tmp_path / "a.state").exists()
    r = _cli("monitor", "start", "--model", path, "--out", tmp_path / "a.state", "--injection-gain", "2", check=False)
    assert r.returncode != 0 and "--fault-column" in r.stderr + r.stdout
    args = ["--fault-column", fault["column"], "--fault-gain", fault.get("gain", 1.0),
            "--injection-gain", fault.get("injection_gain", 1.0)]
    r = _cli("monitor", "start", "--model", path, "--out", tmp_path / "a.state", *args)
    assert "named at monitor start" in r.stdout + r.stderr
    unit = load_unit(tmp_path / "a.state")
    with_fault = model.save(tmp_path / "full.npz", extra={"config": cfg.raw})
    reference = spec_from_model_file(with_fault)
    assert unit.spec.estimator.to_dict() == reference.estimator.to_dict()
    assert unit.spec.trust is not None and unit.spec.trust.band is None
    assert unit.spec.trust.rule.authority_floor is None
    # the direction comes at start too: stored with the unit, its alarm one-sided; a bad one is refused by name
    r = _cli("monitor", "start", "--model", path, "--out", tmp_path / "b.state", *args, "--fault-direction",
             "positive", "--alarm-threshold", "0.1")
    assert "(a positive fault only)" in r.stdout
    b = load_unit(tmp_path / "b.state")
    assert b.spec.alarm.side == 1 and b.spec.config["fault"]["direction"] == "positive"
    r = _cli("monitor", "start", "--model", path, "--out", tmp_path / "c.state", *args, "--fault-direction", "up",
             check=False)
    assert r.returncode != 0 and "--fault-direction" in r.stderr and not (tmp_path / "c.state").exists()
    r = _cli("monitor", "start", "--model", path, "--out", tmp_path / "c.state", "--fault-direction", "positive",
             check=False)
    assert r.returncode != 0 and "--fault-column" in r.stderr + r.stdout
