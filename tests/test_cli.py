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
