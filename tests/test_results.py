"""The result family: one to_dataframe / save / load / metrics, one file format, truth optional."""

import json

import numpy as np
import pandas as pd
import pytest

from incipient.experiments.study import StudyResult
from incipient.io import read_table
from incipient.learning import OlfesResult
from incipient.monitor import MonitorResult
from incipient.observers import LinearSMOResult
from incipient.plants import PlantResponse
from incipient.plants.coil import CoilRecord, read_record
from incipient.results import (CSV_PREFIX, EstimationResult, FaultTrace, TimeSeriesResult, error_metrics,
                               mean_offset, read_result_table, rmse)

N = 50
T = np.arange(N) * 10.0
F = np.linspace(0.0, 0.1, N)
F_HAT = F + 0.01 * np.sin(np.arange(N))


def _estimation(fault=F):
    z = np.zeros(N)
    return EstimationResult(T, fault, F_HAT, z + 0.1, z, z, z + 20.0, z + 19.9, settings={"c1": 5.0})


def _olfes(fault=F):
    stage = np.array(["MI"] * 10 + ["FE"] * (N - 10))
    return OlfesResult(T, fault, F_HAT, stage, np.zeros(N), [{"first": True, "scale": 1.0}], {"learn": True})


def _monitor(fault=F):
    z = np.zeros(N)
    return MonitorResult(T, F_HAT, np.array(["FE"] * N), z, z, z, np.zeros(N, dtype=bool), fault,
                         updates=[{"first": True}], events=[], dropped={"y": 0}, spec={"output": "y"})


def _smo():
    return LinearSMOResult(T, np.c_[F], np.c_[F_HAT], np.c_[np.zeros(N), np.ones(N)], {"rho": 2.0})


def test_metric_helpers():
    assert rmse([1.0, 3.0], [1.0, 1.0]) == pytest.approx(np.sqrt(2.0))
    m = error_metrics(T, F, F_HAT)
    assert m["rmse"] == rmse(F, F_HAT) == rmse(F_HAT, F)
    assert mean_offset(T, F, F_HAT, 100.0) == pytest.approx(np.mean((F_HAT - F)[T >= 100.0]))


@pytest.mark.parametrize("make", [_estimation, _olfes, _monitor, lambda: FaultTrace(T, F, F_HAT)],
                         ids=["estimation", "olfes", "monitor", "trace"])
@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_round_trip_and_metrics(make, suffix, tmp_path):
    r = make()
    assert isinstance(r, TimeSeriesResult)
    path = r.save(tmp_path / f"r{suffix}")
    back = type(r).load(path)
    pd.testing.assert_frame_equal(back.to_dataframe(), r.to_dataframe(), check_dtype=False)
    assert back.metrics() == r.metrics() == error_metrics(T, F, F_HAT, 0.0)
    df, meta = read_result_table(path)
    assert meta["kind"] == type(r).__name__ and "version" in meta
    assert list(read_table(path).columns) == list(r.to_dataframe().columns)
    if suffix == ".csv":
        assert path.read_text().startswith(CSV_PREFIX)


def test_metadata_travels_with_the_file(tmp_path):
    back = EstimationResult.load(_estimation().save(tmp_path / "e.csv"))
    assert back.settings == {"c1": 5.0}
    o = OlfesResult.load(_olfes().save(tmp_path / "o.parquet"))
    assert o.updates == [{"first": True, "scale": 1.0}] and o.settings == {"learn": True}
    assert list(o.stage[:2]) == ["MI", "MI"] and o.offset(100.0) == _olfes().offset(100.0)
    m = MonitorResult.load(_monitor().save(tmp_path / "m.csv"))
    assert m.spec == {"output": "y"} and m.dropped == {"y": 0} and m.updates == [{"first": True}]


def test_truth_is_optional_everywhere(tmp_path):
    unknown = np.full(N, np.nan)
    assert _estimation(unknown).metrics() is None
    assert _olfes(unknown).metrics() is None
    with pytest.raises(ValueError, match="ground truth"):
        _olfes(unknown).rmse()
    r = _monitor(None)
    assert r.metrics() is None and "fault" not in r.columns()
    assert MonitorResult.load(r.save(tmp_path / "m.parquet")).fault is None
    part = F.copy()
    part[:5] = np.nan  # truth known from the sixth sample on
    assert _estimation(part).metrics() == error_metrics(T[5:], F[5:], F_HAT[5:], T[5])
    assert PlantResponse(T, F, F, F, F).metrics() is None  # a record with a truth but no estimate


def test_linear_smo_result(tmp_path):
    r = _smo()
    assert list(r.to_dataframe().columns) == ["t_s", "fault_0", "f_hat_0", "e_y_0", "e_y_1"]
    back = LinearSMOResult.load(r.save(tmp_path / "s.parquet"))
    np.testing.assert_array_equal(back.e_y, r.e_y)
    assert back.settings == {"rho": 2.0} and back.metrics() == error_metrics(T, F, F_HAT)


def test_plant_and_coil_records(tmp_path):
    p = PlantResponse(T, F, F, F_HAT, F, settings={"plant": "x"})
    back = PlantResponse.load(p.save(tmp_path / "p.csv"))
    np.testing.assert_array_equal(back.y, p.y)
    assert back.settings == {"plant": "x"}
    rec = CoilRecord({"t_s": T, "t_ao_degc": F_HAT, "coil_wet": F > 0.05}, {"design": "D1", "seed": 3})
    assert rec.metrics() is None
    for suffix in (".csv", ".parquet"):
        path = rec.save(tmp_path / f"c{suffix}")
        df, meta = read_record(path)
        assert meta["design"] == "D1" and meta["seed"] == 3 and df["coil_wet"].dtype == bool
        back = CoilRecord.load(path)
        assert back.metadata == {"design": "D1", "seed": 3}
        np.testing.assert_allclose(back["t_ao_degc"], F_HAT, rtol=1e-9)


def test_study_result_family(tmp_path):
    series = pd.DataFrame({"case": ["a"] * N, "t_s": T, "fault": F, "f_hat": F_HAT})
    s = StudyResult("fig13", {"title": "t"}, {"f1": {"rmse": 0.1}, "f2": {"rmse": 0.2}}, series)
    assert s.metrics["f1"] == s.metrics()["f1"] and s.headline() == {"f1": {"rmse": 0.1}, "f2": {"rmse": 0.2}}
    csv, js = s.save(tmp_path)
    assert csv.name == "fig13.csv" and json.loads(js.read_text())["metrics"] == dict(s.metrics)
    back = StudyResult.load(csv)
    assert back.id == "fig13" and back.settings == {"title": "t"} and back.headline() == s.headline()
    pd.testing.assert_frame_equal(back.to_dataframe(), series)
