"""The validation study through the CLI (`incipient validate --smoke`): files written, one row per plant,
finite numbers (a pipeline check with tiny records; the study's numbers are in VALIDATION.md)."""

import json
import math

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


def test_alarm_outcomes_count_twin_alarms_and_time_the_faults_first():
    from types import SimpleNamespace

    from incipient.studies.validation import alarm_outcomes

    dt = 600.0
    t = np.arange(0, 30 * 86400.0, dt)
    fault = np.clip((t / 86400.0 - 5) * 0.01, 0, None)  # 0.01 a day from day 5
    hw = 0.05
    # the twin's lower bound beyond the smallest threshold (0.0125) about 5 h a day: never 12 valid h in a row
    twin_f = 0.08 * np.sin(2 * np.pi * t / 86400.0)
    fe = {"t_s": t, "f_hat": fault, "f_hat_lo": fault - hw, "f_hat_hi": fault + hw,
          "valid": np.ones(t.size, bool), "fault": fault}
    twin = {"t_s": t, "f_hat": twin_f, "f_hat_lo": twin_f - hw, "f_hat_hi": twin_f + hw,
            "valid": np.ones(t.size, bool)}
    got = alarm_outcomes(SimpleNamespace(half_width=hw), 10.0, dt, fe, twin, float(fault[-1]))
    for k, level in ((0.25, 1.25 * hw), (1.0, 2 * hw)):  # f_hat must pass threshold + half-width for 12 h
        assert got[f"alarm_x{k:g}_twin_raised"] == 0 and got[f"alarm_x{k:g}_fe_wrong_side"] == 0
        crossing = 5 + level / 0.01
        assert got[f"alarm_x{k:g}_fe_day"] == pytest.approx(crossing + 0.5, abs=2 * dt / 86400)
        assert got[f"alarm_x{k:g}_fe_truth_pct"] == pytest.approx(100 * (level + 0.005) / fault[-1], rel=0.05)
    assert (twin["f_hat_lo"] > 0.25 * hw).mean() > 0.2  # 5 h a day: persistence keeps it quiet
    # a twin beyond the band a whole day raises a false alarm
    twin["f_hat_lo"] = np.full(t.size, 0.2)
    assert alarm_outcomes(SimpleNamespace(half_width=hw), 10.0, dt, fe, twin, 0.25)["alarm_x1_twin_raised"] == 1
    # f_hat reaches no further than 0.08: the default threshold (0.05, needing 0.1) arms no alarm; 0.25 does
    low = alarm_outcomes(SimpleNamespace(half_width=hw), 0.08, dt, fe, twin, float(fault[-1]))
    assert not low["alarm_x1_armed"] and math.isnan(low["alarm_x1_threshold"]) and math.isnan(low["alarm_x1_fe_day"])
    assert low["alarm_x1_twin_raised"] == 0 and low["alarm_x0.25_armed"] and low["alarm_x0.25_threshold"] == 0.25 * hw
