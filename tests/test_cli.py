import json

from click.testing import CliRunner

from incipient.cli import main


def test_demo_writes_picture_and_numbers(tmp_path):
    res = CliRunner().invoke(main, ["demo", "--out", str(tmp_path), "--duration", "2000"])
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
