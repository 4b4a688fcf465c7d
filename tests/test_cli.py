import json

import numpy as np
import pytest
from click.testing import CliRunner

from incipient.cli import main


def test_demo_coil_smoke(tmp_path):
    res = CliRunner().invoke(main, ["demo", "--out", str(tmp_path), "--days", "20", "--schedule", "1,5"])
    assert res.exit_code == 0, res.output
    m = json.loads((tmp_path / "demo.json").read_text())
    assert m["final_fault"] > 0.1 and m["rmse"] < 0.03
    assert (tmp_path / "demo.png").stat().st_size > 10_000


def test_demo_writes_picture_and_numbers(tmp_path):
    res = CliRunner().invoke(main, ["demo", "--plant", "hammerstein", "--out", str(tmp_path), "--duration", "2000"])
    assert res.exit_code == 0, res.output
    assert "RMSE" in res.output
    assert (tmp_path / "demo.png").stat().st_size > 10_000
    assert (tmp_path / "demo.csv").exists()


def test_reproduce_fig13_smoke(tmp_path):
    res = CliRunner().invoke(main, ["reproduce", "fig13", "--out", str(tmp_path), "--smoke"])
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "fig13.json").read_text())
    assert data["id"] == "fig13"
    for rate in ("f1", "f2"):
        assert set(data["metrics"][rate]) == {"final_error", "mean_abs_error", "rmse"}
    assert (tmp_path / "fig13.png").exists() and (tmp_path / "fig13.csv").exists()


def test_reproduce_all_smoke(tmp_path):
    res = CliRunner().invoke(main, ["reproduce", "all", "--out", str(tmp_path), "--smoke"])
    assert res.exit_code == 0, res.output
    for sid in ("fig9", "fig10", "fig11", "fig12", "fig13", "table4"):
        assert json.loads((tmp_path / f"{sid}.json").read_text())["id"] == sid
    t4 = json.loads((tmp_path / "table4.json").read_text())["metrics"]
    assert set(t4) == {"parameter_settings", "fault_rate", "control_signal", "aaf", "fef"}


def test_simulate_writes_file_with_metadata(tmp_path):
    from incipient.plants.coil import read_record

    out = tmp_path / "coil.parquet"
    res = CliRunner().invoke(main, ["simulate", "--design", "D3", "--fault", "fouling", "--days", "1",
                                    "--seed", "3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    df, meta = read_record(out)
    assert len(df) == 8640 and meta["design"] == "D3" and meta["seed"] == 3
    assert df["fault_air_flow_reduction"].iloc[-1] > 0


def test_simulate_bad_arguments():
    res = CliRunner().invoke(main, ["simulate", "--design", "D12", "--days", "1", "--out", "x.csv"])
    assert res.exit_code == 2 and "unknown design 'D12'" in res.output
    res = CliRunner().invoke(main, ["simulate", "--fault", "mould", "--days", "1", "--out", "x.csv"])
    assert res.exit_code == 2 and "unknown fault 'mould'" in res.output
    res = CliRunner().invoke(main, ["simulate", "--days", "1", "--out", "x.txt"])
    assert res.exit_code == 2 and ".parquet or .csv" in res.output


EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples"


def test_fit_estimate_round_trip_coil(tmp_path):
    from incipient.faults import Ramp
    from incipient.plants.coil import AirFlowSchedule, CoilFaults, CoolingCoilSubsystem, FoulingFault

    sub = CoolingCoilSubsystem("D1")
    sub.simulate(14 * 86400.0, air_flow=AirFlowSchedule(0.6, 1.05), seed=11).save(tmp_path / "train.parquet")
    faults = CoilFaults(fouling=FoulingFault(Ramp(0.1 / (10 * 86400.0))))
    sub.simulate(10 * 86400.0, faults=faults, seed=5).save(tmp_path / "test.csv")
    runner = CliRunner()
    res = runner.invoke(main, ["fit", "--data", str(tmp_path / "train.parquet"), "--config",
                               str(EXAMPLES / "coil_model.toml"), "--out", str(tmp_path / "m.npz")])
    assert res.exit_code == 0, res.output
    # 14 days in four blocks of 3.5, each estimated with a model fitted on the other three: the band stands on
    # about 14 days of fault-free estimates, not on the last 3.5 alone
    assert "from 4 held-out parts, each estimated with a model fitted without it" in res.output, res.output
    assert "the band was calibrated on only" not in res.output, res.output
    res = runner.invoke(main, ["estimate", "--model", str(tmp_path / "m.npz"), "--data", str(tmp_path / "test.csv"),
                               "--out", str(tmp_path / "est.csv")])
    assert res.exit_code == 0, res.output
    import pandas as pd

    est = pd.read_csv(tmp_path / "est.csv")
    assert {"t_s", "f_hat", "residual", "fault"} <= set(est.columns) and len(est) == 86_400
    # kg/s: the fault reaches 0.4 kg/s (10 % of 4 kg/s); the estimate follows it
    assert abs(est["f_hat"].iloc[-1] - est["fault"].iloc[-1]) < 0.1
    assert (tmp_path / "est.png").stat().st_size > 10_000
    res = runner.invoke(main, ["estimate", "--model", str(tmp_path / "m.npz"), "--data", str(tmp_path / "test.csv"),
                               "--out", str(tmp_path / "est2.csv"), "--online", "1,3"])
    assert res.exit_code == 0, res.output
    assert set(pd.read_csv(tmp_path / "est2.csv")["stage"]) == {"MI", "FE"}


def test_fit_estimate_round_trip_hammerstein(tmp_path):
    import pandas as pd

    from incipient import HammersteinPlant, Ramp, actuator_fault
    from incipient.experiments.identification import excitation_record

    p = HammersteinPlant()
    pd.DataFrame(excitation_record(p, 50_000, seed=1)).to_csv(tmp_path / "train.csv", index=False)
    r = p.simulate(100_000.0, 0.3, dt_s=10.0, fault=actuator_fault(Ramp(0.2e-6)))
    pd.DataFrame({"t_s": r.t_s, "u": r.u, "y": r.y, "fault": r.fault}).to_csv(tmp_path / "test.csv", index=False)
    runner = CliRunner()
    res = runner.invoke(main, ["fit", "--data", str(tmp_path / "train.csv"), "--config",
                               str(EXAMPLES / "hammerstein_model.toml"), "--out", str(tmp_path / "h.npz"),
                               "--band-folds", "1"])
    assert res.exit_code == 0, res.output
    # 50 000 s with the last quarter alone for the band: under a week of estimates, and the fit says so
    assert "WARNING: the band was calibrated on only" in res.output and "from 4 held-out parts" not in res.output
    res = runner.invoke(main, ["estimate", "--model", str(tmp_path / "h.npz"), "--data", str(tmp_path / "test.csv"),
                               "--out", str(tmp_path / "h.csv")])
    assert res.exit_code == 0, res.output
    est = pd.read_csv(tmp_path / "h.csv")
    # measured on 200 000 s: final 0.032 for 0.040, RMSE 0.0053
    assert 0.5 * est["fault"].iloc[-1] < est["f_hat"].iloc[-1] < 1.5 * est["fault"].iloc[-1]


def test_fit_warns_when_the_fault_input_never_moves(tmp_path):
    from incipient.plants.coil import CoolingCoilSubsystem

    CoolingCoilSubsystem("D1").simulate(2 * 86400.0, seed=1).save(tmp_path / "flat.parquet")  # constant air flow
    res = CliRunner().invoke(main, ["fit", "--data", str(tmp_path / "flat.parquet"), "--config",
                                    str(EXAMPLES / "coil_model.toml"), "--out", str(tmp_path / "m.npz")])
    # the warning, and then the fit-time channel check refuses the model: it cannot know the fault's effect
    assert "WARNING: the fault column 'm_air_desired_kg_s' spans only 0.0 %" in res.output
    assert res.exit_code == 1 and "Error: the fault channel 'm_air_desired_kg_s'" in res.output, res.output
    assert not (tmp_path / "m.npz").exists()


def test_fit_reports_bad_config_and_data(tmp_path):
    import pandas as pd

    cfg = (EXAMPLES / "hammerstein_model.toml").read_text()
    pd.DataFrame({"t_s": [0.0, 10.0, 25.0, 35.0] * 5, "u": [0.1] * 20, "y": [0.2] * 20}).to_csv(tmp_path / "gap.csv",
                                                                                              index=False)
    (tmp_path / "c.toml").write_text(cfg)
    res = CliRunner().invoke(main, ["fit", "--data", str(tmp_path / "gap.csv"), "--config", str(tmp_path / "c.toml")])
    assert res.exit_code == 1 and "rows 1 and 2 are 15 s apart" in res.output
    (tmp_path / "bad.toml").write_text(cfg.replace("[columns.y]", "[columns.z]"))
    res = CliRunner().invoke(main, ["fit", "--data", str(tmp_path / "gap.csv"), "--config", str(tmp_path / "bad.toml")])
    assert res.exit_code == 1 and "column 'y' is used but has no [columns.y] table" in res.output
    pd.DataFrame({"t_s": np.arange(20) * 10.0, "u": [0.1] * 20}).to_csv(tmp_path / "noy.csv", index=False)
    res = CliRunner().invoke(main, ["fit", "--data", str(tmp_path / "noy.csv"), "--config", str(tmp_path / "c.toml")])
    assert res.exit_code == 1 and "lacks column(s) ['y']" in res.output


@pytest.mark.parametrize("change, message", [
    (("fault", "injection_gian", 2.0), "unknown key 'injection_gian' in [fault]; did you mean 'injection_gain'?"),
    (("estimator", "c_1", 2.0), "unknown key 'c_1' in [estimator]; did you mean 'c1'?"),
    ((None, "estimater", {"c1": 3.0}), "unknown key 'estimater' at the top level of the file; did you mean 'estimator'?"),
    (("training", "forgeting", 0.99), "unknown key 'forgeting' in [training]; did you mean 'forgetting'?"),
    (("fault", "gain", True), "fault.gain: Input should be a valid number, got True"),
    (("estimator", "relay", 0.5), "estimator.relay: Input should be a valid list, got 0.5"),
    ((None, "sample_time_s", 0.0), "sample_time_s: Input should be greater than 0"),
    ((None, "sample_time_s", -10.0), "sample_time_s: Input should be greater than 0"),
])
def test_config_mistakes_are_named_not_coerced(tmp_path, change, message):
    """Typos, booleans for numbers and bad ranges are errors naming the key (never silently ignored or
    coerced: `gain = true` once flipped the sign of f_hat)."""
    import tomllib

    from incipient.io import ModelConfig

    raw = tomllib.loads((EXAMPLES / "coil_model.toml").read_text())
    table, key, value = change
    (raw if table is None else raw.setdefault(table, {}))[key] = value
    with pytest.raises(ValueError) as err:
        ModelConfig.from_dict(raw, "c.toml")
    assert message in str(err.value)


@pytest.mark.parametrize("where, key, value, message", [
    ("antecedents", "lag", 1.7, "antecedents.0.lag: Input should be a valid integer, got 1.7"),
    ("columns", "sets", 4.5, "columns.t_ao_degc.sets: Input should be a valid integer, got 4.5"),
    ("columns", "range", "0-10", "columns.t_ao_degc.range: Input should be a valid list, got '0-10'"),
    ("columns", "colour", "red", "unknown key 'colour' in [columns.t_ao_degc]; valid keys: range, sets, breakpoints, out_of_range"),
])
def test_config_mistakes_in_nested_tables(where, key, value, message):
    import tomllib

    from incipient.io import ModelConfig

    raw = tomllib.loads((EXAMPLES / "coil_model.toml").read_text())
    (raw["antecedents"][0] if where == "antecedents" else raw["columns"]["t_ao_degc"])[key] = value
    with pytest.raises(ValueError) as err:
        ModelConfig.from_dict(raw, "c.toml")
    assert message in str(err.value)


def test_config_command_checks_a_file_and_prints_the_schema(tmp_path):
    res = CliRunner().invoke(main, ["config", str(EXAMPLES / "coil_model.toml")])
    assert res.exit_code == 0 and "valid; output 't_ao_degc'" in res.output and "525 rules" in res.output
    res = CliRunner().invoke(main, ["config", "--schema"])
    assert res.exit_code == 0 and "[fault]" in res.output and "injection_gain" in res.output
    res = CliRunner().invoke(main, ["config", "--roles"])  # the roles a column may name, one a line
    from incipient.io.points import BRICK_ROLES

    assert res.exit_code == 0 and res.output.split() == sorted(BRICK_ROLES)
    assert "Supply_Air_Temperature_Sensor" in res.output.split()


def test_model_files_carry_a_marker_and_anything_else_is_named(tmp_path):
    """A corrupt, truncated, empty or foreign --model file is 'not an incipient model file' (no raw
    BadZipFile / KeyError traceback); a model saved under a name without .npz keeps that name."""
    from incipient.models import FuzzyRelationalModel
    from incipient.presets.coil import train_coil_model

    model = train_coil_model(days=3)
    assert model.save(tmp_path / "mymodel") == tmp_path / "mymodel" and (tmp_path / "mymodel").exists()
    assert FuzzyRelationalModel.load(tmp_path / "mymodel").n_rules == model.n_rules
    raw = (tmp_path / "mymodel").read_bytes()
    np.savez(tmp_path / "foreign.npz", a=np.zeros(3))
    cases = {"empty.npz": b"", "junk.npz": b"PK\x03\x04 not a zip", "half.npz": raw[: len(raw) // 2],
             "foreign.npz": (tmp_path / "foreign.npz").read_bytes()}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ValueError, match="not an incipient model file"):
            FuzzyRelationalModel.load(tmp_path / name)
        res = CliRunner().invoke(main, ["monitor", "start", "--model", str(tmp_path / name), "--out",
                                        str(tmp_path / f"{name}.state")])
        assert res.exit_code == 1 and "not an incipient model file" in res.output, (name, res.output)
        assert not (tmp_path / f"{name}.state").exists()


def test_unexpected_errors_print_one_line_and_debug_shows_the_traceback(tmp_path, monkeypatch):
    import incipient.monitor.unit as U

    def boom(*a, **k):
        raise KeyError("something internal")

    monkeypatch.setattr(U, "unit_summary", boom)
    (tmp_path / "u.state").write_bytes(b"")
    monkeypatch.setattr("incipient.monitor.store.load_unit", lambda p: None)
    res = CliRunner().invoke(main, ["monitor", "show", str(tmp_path / "u.state")])
    assert res.exit_code == 1
    assert res.output.strip().splitlines()[-1].startswith("Error: KeyError: 'something internal'")
    assert "Traceback" not in res.output
    res = CliRunner().invoke(main, ["--debug", "monitor", "show", str(tmp_path / "u.state")])
    assert res.exit_code == 1 and isinstance(res.exception, KeyError)


@pytest.mark.parametrize("mutate, message", [
    (lambda df: df.assign(t_ao_degc=df["t_ao_degc"] + 273.15), "column 't_ao_degc': "),
    (lambda df: df.assign(u_v=df["u_v"] * 10.0), "column 'u_v': "),
    (lambda df: df.assign(t_ao_degc=18.0), "column 't_ao_degc' is constant in the training data"),
])
def test_fit_refuses_training_data_in_wrong_units_or_constant(tmp_path, mutate, message):
    """Kelvin for degC or percent for 0-10 V gave f_hat = -0.9999 with exit 0; a constant output once failed
    after writing the model.  Now: an error naming the column, and no model written."""
    from incipient.plants.coil import AirFlowSchedule, CoolingCoilSubsystem

    df = CoolingCoilSubsystem("D1").simulate(86_400.0, air_flow=AirFlowSchedule(0.6, 1.05), seed=3).to_dataframe()
    mutate(df).to_parquet(tmp_path / "train.parquet")
    res = CliRunner().invoke(main, ["fit", "--data", str(tmp_path / "train.parquet"), "--config",
                                    str(EXAMPLES / "coil_model.toml"), "--out", str(tmp_path / "m.npz")])
    assert res.exit_code == 1 and message in res.output, res.output
    assert not (tmp_path / "m.npz").exists()
    res = CliRunner().invoke(main, ["fit", "--data", str(tmp_path / "train.parquet"), "--config",
                                    str(EXAMPLES / "coil_model.toml"), "--out", str(tmp_path / "nodir" / "m.npz")])
    assert res.exit_code == 2 and "does not exist" in res.output


@pytest.mark.parametrize("args, hint", [
    (["demo", "--days", "0"], "--days"), (["demo", "--days", "-1"], "--days"),
    (["demo", "--plant", "hammerstein", "--duration", "0"], "--duration"),
    (["simulate", "--days", "inf"], "--days"), (["simulate", "--days", "1", "--plot", "p.txt"], "--plot"),
    (["simulate", "--days", "1", "--out", "no/such/dir/x.parquet"], "--out"),
])
def test_bad_numbers_and_outputs_are_usage_errors_before_any_work(tmp_path, args, hint, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2 and hint in res.output and "Traceback" not in res.output, res.output


@pytest.mark.parametrize("edit, message", [
    (lambda df: df.iloc[:0], "the data have no rows"),
    (lambda df: df.astype({"u": object}).assign(u=lambda d: d["u"].where(d.index != 3, "#VALUE!")),
     "column 'u' has a value that is not a number at row 3: '#VALUE!'"),
    (lambda df: df.assign(t_s=df["t_s"].where(df.index != 4, np.nan)), "column 't_s' has a missing or non-finite time at row 4"),
    (lambda df: df.sample(frac=1.0, random_state=0), "column 't_s' must increase"),
    (lambda df: df.assign(t_s=df["t_s"] + np.where(df.index > 100, 5.0, 0.0)), "rows must be 10 s apart"),
])
def test_fit_names_the_bad_cell(tmp_path, edit, message):
    import pandas as pd

    n = 300
    u = np.random.default_rng(0).uniform(0, 1, n)
    df = pd.DataFrame({"t_s": np.arange(n) * 10.0, "u": u, "y": np.convolve(u, [0.5, 0.5])[:n]})
    edit(df).to_csv(tmp_path / "d.csv", index=False)
    res = CliRunner().invoke(main, ["fit", "--data", str(tmp_path / "d.csv"), "--config",
                                    str(EXAMPLES / "hammerstein_model.toml"), "--out", str(tmp_path / "m.npz")])
    assert res.exit_code == 1 and message in res.output, res.output
    assert not (tmp_path / "m.npz").exists()


def _commands(group, prefix=()):
    """Every command of the tree, groups included (their own options count too), with its path."""
    import click

    yield prefix, group
    for name, cmd in group.commands.items():
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, (*prefix, name))
        else:
            yield (*prefix, name), cmd


def test_every_option_has_help_text_that_states_its_default():
    """Every option of every command has help; one that takes a value and is not required shows its default
    (``show_default``) or names it in the text ('Default: ...'); a flag is off unless given."""
    import click

    options = [(" ".join(path) or "incipient", p) for path, cmd in _commands(main) for p in cmd.params
               if isinstance(p, click.Option)]
    assert len(options) > 40 and any(name == "incipient" for name, _ in options)
    missing = [f"{name} {p.opts[0]}" for name, p in options if not p.help]
    assert not missing, missing
    silent = [f"{name} {p.opts[0]}" for name, p in options
              if not (p.is_flag or p.required or (p.show_default and p.default is not None)
                      or "default" in p.help.lower())]
    assert not silent, silent
    assert all(cmd.help for _, cmd in _commands(main))
    res = CliRunner().invoke(main, ["estimate", "--help"])
    shown = " ".join(res.output.split())  # as a reader reads it, whatever the terminal's wrapping
    assert "[default: estimates.csv]" in shown and "Default: none (fault estimation only" in shown
    res = CliRunner().invoke(main, ["--help"])
    text = " ".join(res.output.split())
    assert res.exit_code == 0 and "incipient (slowly growing) faults" in text
    assert "FRSMO (fuzzy relational sliding-mode observer)" in text and "fault estimate f_hat" in text
    assert "OLFES (on-line learning fault estimation scheme" in text


def test_estimate_outputs_checked_before_work_and_written_by_suffix(tmp_path):
    import pandas as pd

    from incipient import HammersteinPlant
    from incipient.experiments.identification import excitation_record

    p = HammersteinPlant()
    pd.DataFrame(excitation_record(p, 5_000, seed=1)).to_csv(tmp_path / "train.csv", index=False)
    runner = CliRunner()
    res = runner.invoke(main, ["fit", "--data", str(tmp_path / "train.csv"), "--config",
                               str(EXAMPLES / "hammerstein_model.toml"), "--out", str(tmp_path / "h.npz"),
                               "--band-folds", "1"])
    assert res.exit_code == 0, res.output
    # 50 000 s with the last quarter alone for the band: under a week of estimates, and the fit says so
    assert "WARNING: the band was calibrated on only" in res.output and "from 4 held-out parts" not in res.output
    base = ["estimate", "--model", str(tmp_path / "h.npz"), "--data", str(tmp_path / "train.csv")]
    res = runner.invoke(main, base + ["--out", str(tmp_path / "e.png")])
    assert res.exit_code == 2 and "must end in .csv or .parquet" in res.output and not (tmp_path / "e.png").exists()
    res = runner.invoke(main, base + ["--out", str(tmp_path / "no" / "e.csv")])
    assert res.exit_code == 2 and "does not exist" in res.output
    res = runner.invoke(main, base + ["--out", str(tmp_path / "e.parquet")])
    assert res.exit_code == 0, res.output
    assert pd.read_parquet(tmp_path / "e.parquet").columns[:4].tolist() == ["t_s", "f_hat", "stage", "residual"]
    (tmp_path / "header.csv").write_text("t_s,u,y\n")
    res = runner.invoke(main, ["estimate", "--model", str(tmp_path / "h.npz"), "--data", str(tmp_path / "header.csv"),
                               "--out", str(tmp_path / "h.csv")])
    assert res.exit_code == 1 and "has no rows to estimate" in res.output and not (tmp_path / "h.csv").exists()


def test_a_reader_that_goes_away_is_not_an_error():
    """`incipient ... | head -1`: the closed pipe ends the command quietly, exit code 0, no `Error:` line."""
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-m", "incipient", "config", "--schema"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before the command has written anything (it is still starting)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 0 and "Error" not in err.decode() and "BrokenPipe" not in err.decode(), err.decode()
