"""Self-tuning of the estimator (``fit --tune``): the surrogate plant, hand settings winning, the reach
sized from expected_max, the stored choice used by later estimates, and a tuned estimate beating the
untuned one on a plant the settings were not chosen for."""

import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from incipient.cli import main
from incipient.io.fit import fit_files
from incipient.plants import validation as V
from incipient.trust.saturation import reachable_range
from incipient.trust.tuning import TuneSpec, _surrogate, apply_fault

PLANT = "pumped-tank"


def test_apply_fault_offset_and_gain():
    x = np.array([0.0, 0.5, 1.0])
    f = np.array([0.1, 0.1, 0.2])
    assert np.array_equal(apply_fault(x, f, -1.0), x - f)  # x + D f (Eq. 11)
    assert np.allclose(apply_fault(x, f, -1.0, "gain"), x * (1 - f))  # x (1 + D f)
    with pytest.raises(ValueError, match="kind"):
        apply_fault(x, f, 1.0, "scale")


def test_tune_spec_checks():
    with pytest.raises(ValueError, match="expected_max"):
        TuneSpec(0.0)
    with pytest.raises(ValueError, match="unknown"):
        TuneSpec(1.0, fixed=frozenset({"fef"}))


def _config(tmp_path, extra_fault="", estimator=""):
    """The plant's example configuration with lines added to [fault] / an [estimator] table."""
    txt = Path(V.example_config(PLANT)).read_text()
    txt = txt.replace("[fault]\n", "[fault]\n" + extra_fault)
    if estimator:
        txt += "\n[estimator]\n" + estimator
    p = tmp_path / "plant.toml"
    p.write_text(txt)
    return p


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    d = tmp_path_factory.mktemp("tune")
    paths = {}
    for name, days, seed, fault in (("train", 6.0, 11, False), ("test", 12.0, 12, True)):
        df = V.simulate(PLANT, days, seed=seed, fault=fault).measured()
        if name == "test":
            truth = V.simulate(PLANT, days, seed=seed, fault=True).truth()
            for c in truth.columns:
                if c != "t_s":
                    df[c] = truth[c].to_numpy()
        paths[name] = d / f"{name}.parquet"
        df.to_parquet(paths[name], index=False)
    return paths


@pytest.fixture(scope="module")
def tuned(records, tmp_path_factory):
    cfg_path = _config(tmp_path_factory.mktemp("cfg"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fit_files(cfg_path, [records["train"]], options={"tune": True})


def test_surrogate_at_zero_fault_is_the_record(tuned, records):
    import pandas as pd

    cfg, report = tuned
    model = report.model
    df = pd.read_parquet(records["train"])
    rec = {c: df[c].to_numpy(float) for c in (*model.input_names, model.output)}
    sur = _surrogate(model, report.estimator, rec, np.zeros(len(df)))
    assert np.array_equal(sur[model.output], rec[model.output])
    up = _surrogate(model, report.estimator, rec, np.full(len(df), 0.05))
    # pump wear (D = -1) lowers the effective speed: the surrogate level falls below the record's
    assert np.mean(up[model.output][model.max_lag:] - rec[model.output][model.max_lag:]) < 0


def test_tune_sizes_reach_and_stores_choice(tuned):
    cfg, report = tuned
    t = report.tuning
    assert t is not None and len(t.trials) > 10
    lo, hi = reachable_range(report.estimator)
    assert min(-lo, hi) >= 1.5 * t.expected_max - 1e-9  # f_hat can reach 1.5 x expected_max both ways
    assert t.score <= t.start_score
    # the configuration returned (what the model file keeps) holds the choice
    assert cfg.raw["fault"]["injection_gain"] == t.chosen["injection_gain"]
    assert cfg.raw["estimator"]["fef_tau_s"] == t.chosen["fef_tau_s"]
    est = cfg.estimator(report.model)
    assert reachable_range(est) == (lo, hi)
    assert report.trust_dict()["tuning"]["chosen"] == t.chosen
    # the reasons say where a choice sits at the edge of what was tried, and what the relay's numbers are
    for line in t.reasons:
        if "(the largest tried" in line:
            assert "a larger one, set by hand in [estimator], may do better" in line
        if "(the smallest tried" in line:
            assert "a smaller one, set by hand in [estimator], may do better" in line
    assert "relay" in t.chosen  # this configuration's relay is tuned: its line says what the numbers are
    assert any(line.startswith("relay switch on/off") and "hysteresis on the sliding surface S" in line
               for line in t.reasons)


def test_hand_settings_win(records, tmp_path):
    cfg_path = _config(tmp_path, "injection_gain = 0.25\n", "fef_tau_s = 5400.0\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cfg, report = fit_files(cfg_path, [records["train"]], options={"tune": True})
    t = report.tuning
    assert "injection_gain" not in t.chosen and "fef_tau_s" not in t.chosen
    assert all("fef_tau_s" not in s and "injection_gain" not in s for s, _ in t.trials)
    assert cfg.raw["fault"]["injection_gain"] == 0.25 and cfg.raw["estimator"]["fef_tau_s"] == 5400.0
    assert report.estimator.injection_gain == 0.25


def _rmse(out_csv):
    import pandas as pd

    df = pd.read_csv(out_csv, comment="#")
    sel = df["valid"].astype(bool) & (df["t_s"] >= df["t_s"].iloc[0] + 2 * 86400.0)
    return float(np.sqrt(np.mean((df["f_hat"][sel] - df["fault"][sel]) ** 2)))


def test_cli_tune_beats_the_default_settings(records, tmp_path):
    """End to end: a model fitted with --tune estimates a growing fault better than the same model with
    the default estimator settings; the choice is printed, stored and used by `estimate`."""
    runner = CliRunner()
    cfg = _config(tmp_path)
    out = {}
    for name, flags in (("tuned", ["--tune"]), ("default", [])):
        model = tmp_path / f"{name}.npz"
        r = runner.invoke(main, ["fit", "--data", str(records["train"]), "--config", str(cfg), "--out", str(model),
                                 *flags])
        assert r.exit_code == 0, r.output
        if flags:
            assert "tuned on a surrogate plant" in r.output and "injection_gain" in r.output
        else:  # the configured settings are scored on the same surrogate, and warned of when they err much
            m = re.search(r"the configured settings on a surrogate plant \(ramps to \+-0.1 on the held-out "
                          r"records\): error ([0-9.]+) % of expected_max", r.output)
            assert m, r.output
            warned = "with the configured estimator settings, f_hat sizes fault ramps" in r.output
            assert warned == (float(m.group(1)) > 15.0), r.output
        est = tmp_path / f"{name}.csv"
        r = runner.invoke(main, ["estimate", "--model", str(model), "--data", str(records["test"]), "--out", str(est)])
        assert r.exit_code == 0, r.output
        out[name] = _rmse(est)
    assert out["tuned"] < 0.7 * out["default"], out


def test_cli_tune_needs_expected_max(records, tmp_path):
    txt = Path(V.example_config(PLANT)).read_text()
    cfg = tmp_path / "no-max.toml"
    cfg.write_text(re.sub(r"expected_max = [^\n]*\n", "", txt))
    r = CliRunner().invoke(main, ["fit", "--data", str(records["train"]), "--config", str(cfg), "--out",
                                  str(tmp_path / "m.npz"), "--tune"])
    assert r.exit_code != 0
    assert "expected_max" in r.output and not (tmp_path / "m.npz").exists()


def test_gain_fault_candidates_keep_the_multiplier_positive():
    """For a gain channel the injection gains searched keep 1 + v >= 0.1 (|G_n| x relay level <= 0.9), and a
    configured start the estimator would refuse is no candidate (tuning goes on without it)."""
    import dataclasses

    from incipient import HammersteinPlant, HysteresisRelay, SlidingModeFaultEstimator
    from incipient.experiments.identification import excitation_record
    from incipient.io import load_config
    from incipient.trust.tuning import _candidates

    cfg = load_config(Path(__file__).resolve().parents[1] / "examples" / "hammerstein_model.toml")
    model = cfg.model().fit(excitation_record(HammersteinPlant(), 5_000, seed=1))
    est = SlidingModeFaultEstimator(model, switching=HysteresisRelay(), mode="single-rate", fault_kind="gain",
                                    fault_channel="u", injection_gain=0.5)
    rec = {"u": np.full(50, 0.3), "y": np.zeros(50)}
    for em in (0.1, 0.3, 2.0):
        gains = _candidates(est, TuneSpec(em), [rec], model, 0.0)["injection_gain"]
        assert gains and all(abs(g) * 0.5 <= 0.9 + 1e-12 for g in gains), (em, gains)
    with pytest.raises(ValueError, match="gain"):
        dataclasses.replace(est, injection_gain=3.0)


def test_fit_files_names_an_unknown_option(records):
    with pytest.raises(ValueError, match=r"fit options: unknown \['band_fold'\]; known are tune and .*'band_folds'"):
        fit_files(V.example_config(PLANT), [records["train"]], options={"band_fold": 2})
