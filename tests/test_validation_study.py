"""The validation study through the CLI (`incipient validate --smoke`): files written, one row per plant,
finite numbers (a pipeline check with tiny records; the study's numbers are in VALIDATION.md)."""

import json

import numpy as np
import pytest
import pandas as pd
from click.testing import CliRunner

from incipient.cli import main
from incipient.plants.validation import plant_names

NUMBERS = ("final_fault", "fit_ls_free_run", "fit_arx_free_run", "band_half_width", "valid_fraction", "fe_rmse_pct",
           "olfes_rmse_pct", "twin_coverage", "fe_at_limit", "twin_at_limit", "twin_days_inside",
           "fe_last_week_detected")


def test_validate_smoke_writes_one_row_per_plant(tmp_path):
    out = tmp_path / "val"
    res = CliRunner().invoke(main, ["validate", "--smoke", "--out", str(out)])
    assert res.exit_code == 0, res.output
    for name in ("validation.csv", "validation.json", "validation.png", "validation-series.csv"):
        assert (out / name).stat().st_size > 0, name
    table = pd.read_csv(out / "validation.csv")
    assert list(table["plant"]) == list(plant_names())
    assert (table["status"] == "ok").all(), table[["plant", "status"]]
    for col in NUMBERS:
        assert np.isfinite(table[col].to_numpy(dtype=float)).all(), col
    assert table["verdict"].str.match(r"^(met|not met: )").all()
    doc = json.loads((out / "validation.json").read_text())
    assert doc["settings"]["days"] == 8.0 and len(doc["rows"]) == len(plant_names())
    for name in plant_names():
        assert name in res.output


def test_validate_refuses_an_unknown_plant(tmp_path):
    res = CliRunner().invoke(main, ["validate", "--smoke", "--plant", "no-such-plant", "--out", str(tmp_path)])
    assert res.exit_code == 2
    assert "no-such-plant" in res.output


def test_error_split_separates_the_model_error_from_the_faults_response():
    from incipient.studies.validation import error_split

    t = np.arange(2000.0)
    fault = np.where(t > 500, (t - 500) / 1500, 0.0)  # a ramp to 1
    rng = np.random.default_rng(3)
    spurious = 0.1 * np.sin(t / 50) + 0.02 * rng.standard_normal(t.size)  # the model error, in both runs
    valid = np.ones(t.size, bool)
    valid[::7] = False
    twin = {"t_s": t, "f_hat": spurious, "valid": valid}
    fe = {"t_s": t, "fault": fault, "f_hat": 0.8 * fault + spurious, "valid": valid}
    got = error_split(fe, twin, valid, 1.0)
    assert got["slope"] == pytest.approx(0.8, abs=0.02)
    sel = valid
    assert got["twin_rms_pct"] == pytest.approx(100 * np.sqrt(np.mean(spurious[sel] ** 2)))
    assert got["response_pct"] == pytest.approx(100 * np.sqrt(np.mean((0.2 * fault[sel]) ** 2)))
    # a twin on other times is no twin: nothing is split
    assert np.isnan(error_split(fe, {**twin, "t_s": t + 1}, valid, 1.0)["slope"])
