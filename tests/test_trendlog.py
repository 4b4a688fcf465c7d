"""Reading building-automation trend logs: datetimes and zones (the daylight-saving changes), error cells,
resampling, gaps, long form, change-of-value points, units (pint), point roles and mapping files, and the
coil's example export read back and used by `incipient fit` / `incipient estimate`."""

import re
import warnings

import numpy as np
import pandas as pd
import pytest

from incipient.io.clock import TimeStampError
from incipient.io.config import ModelConfig, load_config
from incipient.io.points import PointError, load_points
from incipient.io.schema import ConfigError
from incipient.io.trendlog import read_trend_log

ZONE = "America/New_York"
CFM_M3_S = 0.3048**3 / 60.0  # one cubic foot per minute (the foot is 0.3048 m exactly)


def _raw(**reading):
    """A small configuration: y from u and its own lag, 1-min samples, a [reading] table."""
    return {"sample_time_s": 60.0, "output": "y",
            "antecedents": [{"column": "u", "lag": 1}, {"column": "y", "lag": 1}],
            "columns": {"u": {"range": [0.0, 1.0], "sets": 2}, "y": {"range": [10.0, 30.0], "sets": 2}},
            "reading": {"time_column": "Time", "time_zone": ZONE, **reading}}


def _csv(tmp_path, columns, name="log.csv"):
    path = tmp_path / name
    pd.DataFrame(columns).to_csv(path, index=False)
    return path


def _minutes(start, n, fmt="%m/%d/%Y %H:%M"):
    """n local wall-clock stamps a minute apart (naive, as an export writes them)."""
    return list(pd.date_range(start, periods=n, freq="60s").strftime(fmt))


def _read(path, raw, required=("y", "u"), **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = read_trend_log(path, raw, list(required), **kw)
    return log, [str(w.message) for w in caught]


def _utc(text):
    return pd.Timestamp(text, tz="UTC").timestamp()


# ---------------------------------------------------------------- time stamps
@pytest.mark.parametrize("stamps", [
    ["9/20/2017 13:05", "9/20/2017 13:06"],
    ["9/20/2017 13:05:00", "9/20/2017 13:06:00"],
    ["9/20/2017 1:05 PM", "9/20/2017 1:06 PM"],
    ["2017-09-20 13:05:00", "2017-09-20T13:06"],
    ["2017-09-20T17:05:00Z", "2017-09-20T13:06:00-04:00"],  # offsets: exact, whatever the zone
    ["20-Sep-17 1:05 PM EDT", "20-Sep-17 1:06 PM EDT"],     # the zone's abbreviation
    ["20/09/2017 13:05", "20/09/2017 13:06"],               # day first: a day above 12 says so
    ["20.09.2017 13:05:00", "20.09.2017 13:06:00"],
])
def test_datetimes_in_the_usual_export_formats_are_local_time_in_the_zone(tmp_path, stamps):
    path = _csv(tmp_path, {"Time": stamps, "y": [20.0, 21.0], "u": [0.5, 0.6]})
    log, _ = _read(path, _raw())
    # 13:05 EDT is 17:05 UTC (EDT = UTC-4 in September)
    assert log.t_s.tolist() == [_utc("2017-09-20 17:05"), _utc("2017-09-20 17:06")]
    assert log.values["y"].tolist() == [20.0, 21.0]


def test_day_first_dates_of_early_month_days_are_read_day_first_from_the_span(tmp_path):
    # 1-3 September hourly, day first: every stamp also reads month first (Jan 9 ... Mar 9), a record
    # spanning two months instead of three days
    hours = pd.date_range("2017-09-01", periods=72, freq="h")
    n = len(hours)
    raw = _raw()
    del raw["reading"]["time_zone"]
    for fmt in ("%d/%m/%Y %H:%M", "%m/%d/%Y %H:%M"):
        path = _csv(tmp_path, {"Time": list(hours.strftime(fmt)), "y": np.full(n, 20.0), "u": np.full(n, 0.5)})
        raw["sample_time_s"] = 3600.0
        log, _ = _read(path, raw)
        assert log.t_s[0] == _utc("2017-09-01 00:00") and log.t_s[-1] == _utc("2017-09-03 23:00"), fmt
    # one date with days up to 12 cannot tell: month first, as documented, with a warning naming the row and
    # both dates (time_format decides, and silences it)
    path = _csv(tmp_path, {"Time": ["05/09/2017 13:05"], "y": [20.0], "u": [0.5]})
    raw["sample_time_s"] = 60.0
    log, caught = _read(path, raw)
    assert log.t_s.tolist() == [_utc("2017-05-09 13:05")]
    assert any(re.search(r"row 0: '05/09/2017 13:05'.*2017-05-09, not 2017-09-05", m) for m in caught), caught
    for fmt, day in (("%d/%m/%Y %H:%M", "2017-09-05 13:05"), ("%m/%d/%Y %H:%M", "2017-05-09 13:05")):
        raw["reading"]["time_format"] = fmt
        log, caught = _read(path, raw)
        assert log.t_s.tolist() == [_utc(day)] and not any("day from month" in m for m in caught)


def test_zone_free_stamps_default_to_utc_and_numbers_are_seconds(tmp_path):
    raw = _raw()
    del raw["reading"]["time_zone"]
    log, _ = _read(_csv(tmp_path, {"Time": ["9/20/2017 13:05"], "y": [20.0], "u": [0.5]}), raw)
    assert log.t_s.tolist() == [_utc("2017-09-20 13:05")]
    raw["reading"]["time_column"] = "t_s"
    log, _ = _read(_csv(tmp_path, {"t_s": [600.0, 660.0], "y": [20.0, 21.0], "u": [0.5, 0.6]}, "n.csv"), raw)
    assert log.t_s.tolist() == [600.0, 660.0]


def test_a_parquet_log_with_a_datetime_column_and_a_missing_time_column(tmp_path):
    local = pd.date_range("2017-09-20 13:05", periods=3, freq="60s")  # zone-free: local time in the zone
    path = tmp_path / "log.parquet"
    pd.DataFrame({"Time": local, "y": [20.0, np.nan, 22.0], "u": [0.1, 0.2, 0.3]}).to_parquet(path)
    log, messages = _read(path, _raw())
    assert log.t_s.tolist() == [_utc("2017-09-20 17:05") + 60.0 * k for k in range(3)]
    assert log.cells["y"].total == 1 and any("column 'y' (point 'y'): 1 cell(s) missing" in m for m in messages)
    with pytest.raises(ValueError, match=r"no time column .Stamp. \(the model.s \[reading\] time_column; .*--time-column"):
        _read(path, _raw(time_column="Stamp"))


def _autumn_rows():
    """00:00 to 02:59 local on 5 Nov 2017 as a logger writes it: 01:00-01:59 twice (EDT, then EST)."""
    stamps = _minutes("2017-11-05 00:00", 120) + _minutes("2017-11-05 01:00", 60) + _minutes("2017-11-05 02:00", 60)
    return stamps, np.arange(len(stamps), dtype=float)


def test_the_repeated_autumn_hour_is_read_in_the_order_of_the_rows(tmp_path):
    stamps, order = _autumn_rows()
    path = _csv(tmp_path, {"Time": stamps, "y": 10.0 + order / 24.0, "u": order / 240.0})
    _, messages = _read(path, _raw())
    assert any("cannot tell day from month" in m for m in messages)  # 11/05: 5 Nov or 11 May
    log, messages = _read(path, _raw(time_format="%m/%d/%Y %H:%M"))
    # 4 hours of real time, 00:00 EDT = 04:00 UTC to 02:59 EST = 07:59 UTC, one sample a minute, none lost
    assert len(log.t_s) == 240 and log.t_s[0] == _utc("2017-11-05 04:00") and log.t_s[-1] == _utc("2017-11-05 07:59")
    assert np.all(np.diff(log.t_s) == 60.0) and log.complete.all() and log.duplicates == 0
    assert np.array_equal(log.values["u"], order / 240.0)  # the rows in their lived order
    assert not messages


def test_the_repeated_autumn_hour_in_a_long_export_sorted_by_point(tmp_path):
    stamps, order = _autumn_rows()
    long = pd.DataFrame({"Time": stamps * 2, "point": ["Y"] * 240 + ["U"] * 240,
                         "value": np.r_[10.0 + order / 24.0, order / 240.0]})
    path = tmp_path / "long.csv"
    long.to_csv(path, index=False)
    raw = _raw(format="long", points={"y": "Y", "u": "U"})
    log, _ = _read(path, raw)
    assert len(log.t_s) == 240 and np.all(np.diff(log.t_s) == 60.0)
    assert np.array_equal(log.values["u"], order / 240.0)


def test_a_wide_file_given_to_a_long_format_model_says_it_looks_wide(tmp_path):
    raw = _raw(format="long", points={"y": "Y", "u": "U"})
    wide = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 3), "Y": [20.0] * 3, "U": [0.5] * 3}, "wide.csv")
    with pytest.raises(ValueError, match=r"needs the point column 'point'.*the file looks wide, one column per "
                                         r"point \(its header names the model's points\)"):
        _read(wide, raw)
    other = _csv(tmp_path, {"Time": ["a"], "name": ["Y"], "val": [1.0]}, "other.csv")
    with pytest.raises(ValueError, match=r"needs the point column 'point'") as err:
        _read(other, raw)
    assert "looks wide" not in str(err.value)


def test_the_spring_change_loses_no_sample_and_a_stamp_in_the_skipped_hour_is_an_error(tmp_path):
    stamps = ["3/12/2017 1:58", "3/12/2017 1:59", "3/12/2017 3:00", "3/12/2017 3:01"]  # 02:00-02:59 do not exist
    log, _ = _read(_csv(tmp_path, {"Time": stamps, "y": [20.0] * 4, "u": [0.5] * 4}), _raw())
    assert log.t_s.tolist() == [_utc("2017-03-12 06:58") + 60.0 * k for k in range(4)] and log.complete.all()
    bad = _csv(tmp_path, {"Time": ["3/12/2017 1:59", "3/12/2017 2:30"], "y": [20.0] * 2, "u": [0.5] * 2}, "b.csv")
    with pytest.raises(TimeStampError, match=r"column 'Time': 2017-03-12 02:30:00 at row 1 does not exist"):
        _read(bad, _raw())


def test_an_unreadable_time_stamp_names_its_row(tmp_path):
    path = _csv(tmp_path, {"Time": ["9/20/2017 13:05", "9/20/2017 13:06", "yesterday"], "y": [20.0] * 3,
                           "u": [0.5] * 3})
    with pytest.raises(TimeStampError, match=r"column 'Time': cannot read the time stamp 'yesterday' at row 2"):
        _read(path, _raw())


# ---------------------------------------------------------------- cells
def test_error_cells_become_missing_and_are_counted_per_column(tmp_path):
    y = ["20.0", "#VALUE!", "--", "21.0", "NaN", "22.0", "{null}", "23.0 {stale}", "24.0 {ok}", "25.0"]
    u = ["0.5", "0.5", "", "0.5", "0.5", "#N/A", "0.5", "0.5", "0.5", "0.5"]
    log, messages = _read(_csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 10), "y": y, "u": u}), _raw())
    assert log.cells["y"].total == 5 and log.cells["y"].flagged == 2  # #VALUE!, --, NaN; {null} and {stale}
    assert log.cells["u"].total == 2
    assert np.isnan(log.values["y"][[1, 2, 4, 6, 7]]).all() and log.values["y"][8] == 24.0
    text = " | ".join(messages)
    assert "column 'y' (point 'y'): 5 cell(s) missing" in text and "#VALUE! x1" in text and "{stale} x1" in text
    assert "column 'u' (point 'u'): 2 cell(s) missing" in text


def test_a_cell_that_cannot_be_read_is_an_error_naming_column_and_row(tmp_path):
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 5), "y": [20.0] * 5,
                           "u": ["0.1", "0.2", "0.3", "high", "0.5"]})
    with pytest.raises(ValueError, match=r"^log.csv: column 'u' has a cell that is not a number.* at row 3: 'high' "
                                         r"\(point 'u'\)$"):
        _read(path, _raw())


def test_units_and_status_words_in_the_cells(tmp_path):
    raw = _raw()
    raw["columns"]["y"]["model_unit"] = "degC"
    raw["columns"]["fan"] = {"role": "Supply_Fan_Status"}
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 3), "y": ["55.2 °F", "57.0 degF", "212 °F"],
                           "u": ["40 %", "50 %", "60 %"], "fan": ["On", "Off", "Occupied"]})
    raw["columns"]["u"]["model_unit"] = "fraction"
    log, _ = _read(path, raw, ("y", "u", "fan"))
    np.testing.assert_allclose(log.values["y"], (np.array([55.2, 57.0, 212.0]) - 32.0) / 1.8, rtol=0, atol=1e-9)
    np.testing.assert_allclose(log.values["u"], [0.4, 0.5, 0.6], rtol=0, atol=1e-12)
    assert log.values["fan"].tolist() == [1.0, 0.0, 1.0]
    raw["columns"]["y"]["unit"] = "degC"  # the file declared in degC, the cells say degF: a contradiction
    with pytest.raises(ValueError, match=r"column 'y': the cells say degF but \[columns.y\] unit is 'degC'"):
        _read(path, raw, ("y", "u", "fan"))


def test_a_points_own_status_words_are_read_with_their_configured_values(tmp_path):
    """A multi-state point ('Auto', 'Hand', 'Off'): without a mapping its first unknown word is an error naming
    the row and pointing to [columns.NAME] states; with one, the words read as given (any case), over the
    built-in words ('Off' 0 unless the point says otherwise)."""
    raw = _raw()
    raw["columns"]["mode"] = {"role": "Supply_Fan_Status"}
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 4), "y": [20.0] * 4, "u": [0.5] * 4,
                           "mode": ["Off", "Auto", "HAND", "auto"]})
    with pytest.raises(ValueError, match=r"column 'mode' has a cell that is not a number.*\[columns.mode\] states, "
                                         r"or nan for a word that means no reading\) at row 1: 'Auto'"):
        _read(path, raw, ("y", "u", "mode"))
    raw["columns"]["mode"]["states"] = {"Auto": 1.0, "Hand": 2.0}
    log, _ = _read(path, raw, ("y", "u", "mode"))
    assert log.values["mode"].tolist() == [0.0, 1.0, 2.0, 1.0]
    raw["columns"]["mode"]["states"] = {"Auto": 1.0, "Hand": 2.0, "off": -1.0}
    assert _read(path, raw, ("y", "u", "mode"))[0].values["mode"].tolist() == [-1.0, 1.0, 2.0, 1.0]


def test_offline_cells_are_missing_and_a_points_own_no_reading_word_is_given_as_nan(tmp_path):
    """'Offline' (and the like) is no reading; a word of the system's own that means none is a state of
    value nan: missing and counted, not an error and never a number."""
    raw = _raw()
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 5), "y": [20.0] * 5,
                           "u": ["0.1", "Offline", "Not Polled", "COMM FAIL", "0.5"]})
    with pytest.raises(ValueError, match=r"column 'u' has a cell .* or nan for a word that means no reading\) at "
                                         r"row 2: 'Not Polled'"):
        _read(path, raw)
    raw["columns"]["u"]["states"] = {"Not Polled": float("nan")}
    log, messages = _read(path, raw)
    assert np.isnan(log.values["u"][1:4]).all() and log.values["u"][[0, 4]].tolist() == [0.1, 0.5]
    assert log.cells["u"].missing == 3
    text = " | ".join(messages)
    assert "column 'u' (point 'u'): 3 cell(s) missing" in text and "Offline x1" in text and "Not Polled x1" in text
    # a word the point maps to a number is that number, though the built-in list reads it as no reading
    from incipient.io.cells import parse_cells

    v, counts = parse_cells(np.array(["Good", "Bad", "Offline"], dtype=object), "filter", states={"Good": 1, "Bad": 0})
    assert v[:2].tolist() == [1.0, 0.0] and np.isnan(v[2]) and counts.missing == 1


def test_units_in_the_header_are_read_and_the_point_is_matched_by_its_name(tmp_path):
    raw = _raw()
    raw["columns"]["y"]["model_unit"] = "degC"
    raw["columns"]["u"]["model_unit"] = "fraction"
    raw["columns"]["z"] = {"range": [0.0, 1.0], "sets": 2}
    f = [50.0, 55.0, 60.0]
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 3), "y (°F)": f, "U [%]": [10.0, 20.0, 30.0],
                           "z (North)": [0.1, 0.2, 0.3]})
    log, _ = _read(path, raw, ("y", "u"))
    np.testing.assert_allclose(log.values["y"], (np.array(f) - 32.0) / 1.8, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.values["u"], [0.1, 0.2, 0.3], rtol=0, atol=1e-12)
    assert log.points == {"y": "y (°F)", "u": "U [%]"}
    with pytest.raises(PointError, match="no point for column 'z'") as err:  # '(North)' is no unit: not split off
        _read(path, raw, ("y", "u", "z"))
    # the file's points listed once each (they are found under 'y (°F)' and under 'y' alike)
    assert "(points: 'y (°F)', 'U [%]', 'z (North)')" in str(err.value)
    raw["columns"]["y"]["unit"] = "degC"
    with pytest.raises(ValueError, match=r"column 'y': the header says degF but \[columns.y\] unit is 'degC'"):
        _read(path, raw, ("y", "u"))
    del raw["columns"]["y"]["unit"], raw["columns"]["y"]["model_unit"]
    with pytest.raises(ValueError, match=r"column 'y': the file carries a unit \(degF\) but \[columns.y\] has no "
                                         "model_unit"):
        _read(path, raw, ("y", "u"))


def test_a_units_row_under_the_header_gives_the_units_and_is_not_a_reading(tmp_path):
    raw = _raw()
    raw["columns"]["y"]["model_unit"] = "degC"
    raw["columns"]["u"]["model_unit"] = "fraction"
    stamps = _minutes("2017-09-20 13:00", 3)
    path = _csv(tmp_path, {"Time": ["", *stamps], "y": ["°F", "50", "55", "60"], "u": ["%", "10", "#VALUE!", "30"],
                           "note": ["", "", "", ""]})
    log, msgs = _read(path, raw, ("y", "u"))
    assert log.t_s[0] == _utc("2017-09-20 17:00")  # the first reading, 13:00 EDT
    np.testing.assert_allclose(log.values["y"], (np.array([50.0, 55.0, 60.0]) - 32.0) / 1.8, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.values["u"], [0.1, np.nan, 0.3], rtol=0, atol=1e-12)  # the error cell missing
    bad = _csv(tmp_path, {"Time": ["", *stamps], "y": ["°F", "50", "55", "oops"], "u": ["%", "10", "20", "30"]},
               "bad.csv")
    with pytest.raises(ValueError, match=r"column 'y' has a cell that is not a number.* at row 3: 'oops'"):  # rows counted from the units row
        _read(bad, raw, ("y", "u"))
    # a first row of readings is not a units row, though its cells could be read as numbers
    plain = _csv(tmp_path, {"Time": stamps, "y": ["15", "20", "25"], "u": ["0.1", "0.2", "0.3"]}, "plain.csv")
    del raw["columns"]["y"]["model_unit"], raw["columns"]["u"]["model_unit"]
    log, _ = _read(plain, raw, ("y", "u"))
    assert log.values["y"].tolist() == [15.0, 20.0, 25.0]


# ---------------------------------------------------------------- units
def test_unit_conversion_degf_percent_and_cfm_with_a_density(tmp_path):
    raw = _raw()
    raw["columns"]["y"].update(unit="degF", model_unit="degC")
    raw["columns"]["u"].update(unit="percent", model_unit="fraction")
    raw["columns"]["m"] = {"unit": "cfm", "model_unit": "kg/s", "density_kg_m3": 1.2, "range": [0.0, 4.0], "sets": 2}
    f = np.array([50.0, 55.0, 60.0])
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 3), "y": f, "u": [0.0, 55.5, 100.0],
                           "m": [2000.0, 4000.0, 6000.0]})
    ModelConfig.from_dict(raw)  # a valid configuration
    log, _ = _read(path, raw, ("y", "u", "m"))
    np.testing.assert_allclose(log.values["y"], (f - 32.0) / 1.8, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.values["u"], [0.0, 0.555, 1.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.values["m"], np.array([2000.0, 4000.0, 6000.0]) * CFM_M3_S * 1.2, rtol=1e-12)


def test_a_volume_flow_read_as_a_mass_flow_needs_a_density():
    raw = _raw()
    raw["columns"]["u"].update(unit="cfm", model_unit="kg/s", range=[0.0, 4.0])
    with pytest.raises(ConfigError, match=r"columns.u: cfm \(a volume flow\) -> kg/s \(a mass flow\) needs the "
                                          r"fluid's density: add density_kg_m3"):
        ModelConfig.from_dict(raw)
    raw["columns"]["u"].update(unit="degF", model_unit="V")
    with pytest.raises(ConfigError, match=r"columns.u: cannot convert degF to V"):
        ModelConfig.from_dict(raw)
    raw["columns"]["u"] = {"unit": "percent", "range": [0.0, 1.0], "sets": 2}
    with pytest.raises(ConfigError, match=r"columns.u: unit 'percent' \(the data file's\) needs model_unit"):
        ModelConfig.from_dict(raw)


def test_far_outside_the_range_after_conversion_is_an_error_when_fitting_and_a_warning_when_estimating(tmp_path):
    raw = _raw()
    raw["columns"]["y"].update(unit="degC", model_unit="degC")  # but the file holds degF
    y = np.linspace(55.0, 60.0, 20)
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 20), "y": y, "u": [0.5] * 20})
    with pytest.raises(ValueError, match=r"column 'y' \(point 'y'\): 20 of 20 samples \(100.0 %\) lie far outside "
                                         r"its range \[10, 30\] after converting degC to degC"):
        _read(path, raw, fitting=True)
    # estimating: the whole column in another unit is refused too (clipped, it would be estimated as garbage)
    with pytest.raises(ValueError, match=r"20 of 20 samples .* More than 50 % of the column is: the file is refused"):
        _read(path, raw, fitting=False)
    # a few samples far outside (a spike, a season beyond the training range): a warning, and clipped by the model
    y[:3] = 20.0 + np.arange(3)
    y[3:] = 20.0
    y[-4:] = 55.0
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 20), "y": y, "u": [0.5] * 20})
    log, messages = _read(path, raw, fitting=False)
    assert any("column 'y'" in m and "4 of 20 samples" in m and "clipped" in m for m in messages)
    assert log.values["y"][-1] == 55.0  # nothing changed by the reader: the model clips, as it says


# ---------------------------------------------------------------- grid, gaps, duplicates, COV
def test_resampling_mean_for_measurements_last_for_commands(tmp_path):
    stamps = list(pd.date_range("2017-09-20 13:00", periods=12, freq="10s").strftime("%Y-%m-%d %H:%M:%S"))
    y = 20.0 + np.arange(12.0)
    u = np.arange(12.0) / 12.0
    raw = _raw()
    raw["columns"]["u"]["role"] = "Cooling_Valve_Command"  # a *_Command role: 'last' by default
    raw["columns"]["v"] = {"resample": "last"}
    log, _ = _read(_csv(tmp_path, {"Time": stamps, "y": y, "u": u, "v": y}), raw, ("y", "u", "v"))
    assert log.t_s.tolist() == [_utc("2017-09-20 17:00"), _utc("2017-09-20 17:01")]  # labelled by the start
    assert log.values["y"].tolist() == [y[:6].mean(), y[6:].mean()]
    assert log.values["u"].tolist() == [u[5], u[11]] and log.values["v"].tolist() == [y[5], y[11]]


def test_a_long_gap_splits_the_record_and_a_short_one_is_interpolated_and_counted(tmp_path):
    t = np.arange(40)
    keep = ~np.isin(t, [10, 11]) & ~((t >= 20) & (t < 30))  # 2 missing minutes (120 s), then 10 (600 s)
    y = 10.0 + 0.5 * t
    path = _csv(tmp_path, {"Time": np.array(_minutes("2017-09-20 13:00", 40))[keep], "y": y[keep],
                           "u": (t / 40.0)[keep]})
    log, messages = _read(path, _raw(max_gap_s=300.0))
    s = log.summary()
    assert (s["bridged_gaps"], s["bridged_samples"], s["long_gaps"], s["long_gap_samples"]) == (1, 2, 1, 10)
    segs = log.segments(with_time=True)
    assert [len(g["t_s"]) for g in segs] == [20, 10]  # the 10 missing minutes are in neither segment
    assert segs[1]["t_s"][0] - segs[0]["t_s"][-1] == 11 * 60.0
    np.testing.assert_allclose(segs[0]["y"], y[:20], rtol=0, atol=1e-12)  # linear data: interpolation is exact
    assert any("2 missing sample(s) in 1 short gap(s) (<= 300 s) interpolated; 10 in 1 long gap(s) left out" in m
               for m in messages)
    table = log.table()  # for a monitor: the complete samples only (it bridges the short gap by the same rule)
    assert len(table["t_s"]) == 28 and np.isfinite(table["y"]).all()
    log, _ = _read(path, _raw(max_gap_s=60.0))  # now the 2-minute gap is long too
    assert len(log.segments()) == 3
    assert s["edge_samples"] == 0
    # the output unknown over the first 3 and last 2 minutes: counted and said, not dropped in silence
    y_edges = y.copy()
    y_edges[:3], y_edges[-2:] = np.nan, np.nan
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 40), "y": y_edges, "u": t / 40.0}, "edges.csv")
    log, messages = _read(path, _raw(max_gap_s=300.0))
    assert log.summary()["edge_samples"] == 5 and len(log.table()["t_s"]) == 35
    assert any("5 incomplete sample(s) at the start or end of the file left out" in m for m in messages), messages


def test_long_form_reads_as_the_wide_form(tmp_path):
    stamps = _minutes("2017-09-20 13:00", 6)
    y, u = 20.0 + np.arange(6.0), np.linspace(0.0, 1.0, 6)
    wide, _ = _read(_csv(tmp_path, {"Time": stamps, "y": y, "u": u}), _raw())
    rows = pd.DataFrame({"ts": stamps * 2, "name": ["AHU:SAT"] * 6 + ["AHU:VLV"] * 6, "val": np.r_[y, u]})
    path = tmp_path / "long.csv"
    rows.sample(frac=1.0, random_state=1).to_csv(path, index=False)  # shuffled rows: sorted by the reader
    raw = _raw(format="long", time_column="ts", point_column="name", value_column="val",
               points={"y": "AHU:SAT", "u": "AHU:VLV"})
    long, _ = _read(path, raw)
    assert np.array_equal(long.t_s, wide.t_s)
    assert all(np.array_equal(long.values[c], wide.values[c]) for c in ("y", "u"))


def test_a_column_no_entry_declares_is_named_with_the_closest_declared_one(tmp_path):
    """A [validity] condition's misspelt column ('fan_onn'): the missing point's error says that no [columns]
    entry declares it and names the closest one that does."""
    raw = _raw()
    raw["columns"]["fan_on"] = {"role": "Supply_Fan_Status"}
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 3), "y": [20.0] * 3, "u": [0.5] * 3,
                           "Supply_Fan_Status": ["On"] * 3})
    assert _read(path, raw, ("y", "u", "fan_on"))[0].values["fan_on"].tolist() == [1.0] * 3
    with pytest.raises(PointError, match=r"no point for column 'fan_onn'.*no \[columns.fan_onn\] entry declares it "
                                         r"either \(a column named in \[validity\] conditions\? did you mean "
                                         r"'fan_on'\?\)"):
        _read(path, raw, ("y", "u", "fan_onn"))


def test_a_long_exports_unit_column_gives_each_points_unit(tmp_path):
    """A long export whose rows name their unit (a 'Units' column, found by its name, or [reading]
    unit_column) is converted as a wide export's header units are; a point whose rows disagree, or a unit
    with no model_unit to convert it to, is an error naming the column and the rows."""
    stamps = _minutes("2017-09-20 13:00", 3)
    f = np.array([50.0, 55.0, 60.0])
    rows = pd.DataFrame({"ts": stamps * 2, "name": ["AHU:SAT"] * 3 + ["AHU:VLV"] * 3, "val": np.r_[f, 10.0, 20.0, 30.0],
                         "Units": ["°F"] * 3 + ["%"] * 3})
    rows.to_csv(tmp_path / "long.csv", index=False)
    raw = _raw(format="long", time_column="ts", point_column="name", value_column="val",
               points={"y": "AHU:SAT", "u": "AHU:VLV"})
    raw["columns"]["y"]["model_unit"] = "degC"
    raw["columns"]["u"]["model_unit"] = "fraction"
    log, _ = _read(tmp_path / "long.csv", raw)
    np.testing.assert_allclose(log.values["y"], (f - 32.0) / 1.8, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.values["u"], [0.1, 0.2, 0.3], rtol=0, atol=1e-12)
    # units as BAS exports spell them ('F' for degF) and a status point whose unit cell is no unit ('On/Off')
    bas = rows.copy()
    bas["Units"] = ["F"] * 3 + ["%"] * 3
    bas = pd.concat([bas, pd.DataFrame({"ts": stamps, "name": ["AHU:FAN"] * 3, "val": ["On", "Off", "On"],
                                        "Units": ["On/Off"] * 3})], ignore_index=True)
    bas.to_csv(tmp_path / "bas.csv", index=False)
    raw_fan = {**raw, "columns": {**raw["columns"], "fan": {"role": "Supply_Fan_Status"}},
               "reading": {**raw["reading"], "points": {**raw["reading"]["points"], "fan": "AHU:FAN"}}}
    log3, _ = _read(tmp_path / "bas.csv", raw_fan, ("y", "u", "fan"))
    assert all(np.array_equal(log3.values[c], log.values[c]) for c in ("y", "u"))
    assert log3.values["fan"].tolist() == [1.0, 0.0, 1.0]
    rows.rename(columns={"Units": "EngUnit"}).to_csv(tmp_path / "named.csv", index=False)
    log2, _ = _read(tmp_path / "named.csv", {**raw, "reading": {**raw["reading"], "unit_column": "EngUnit"}})
    assert all(np.array_equal(log2.values[c], log.values[c]) for c in ("y", "u"))
    with pytest.raises(ValueError, match=r"no unit column 'Unit' \(set \[reading\] unit_column"):
        _read(tmp_path / "named.csv", {**raw, "reading": {**raw["reading"], "unit_column": "Unit"}})
    from incipient.io.schema import ConfigError, validate_config

    with pytest.raises(ConfigError, match="unit_column .* needs format = 'long'"):  # not ignored on a wide one
        validate_config({**raw, "reading": {**raw["reading"], "format": "wide", "unit_column": "EngUnit"}}, "c.toml")
    mixed = rows.copy()
    mixed.loc[2, "Units"] = "°C"
    mixed.to_csv(tmp_path / "mixed.csv", index=False)
    with pytest.raises(ValueError, match=r"column 'y' \(point 'AHU:SAT'\): the unit column says degF at row 0 but "
                                         r"degC at row 2"):
        _read(tmp_path / "mixed.csv", raw)
    del raw["columns"]["y"]["model_unit"]
    with pytest.raises(ValueError, match=r"column 'y': the file carries a unit \(degF\) but \[columns.y\] has no "
                                         "model_unit"):
        _read(tmp_path / "long.csv", raw)


def test_identical_duplicates_are_dropped_and_conflicting_ones_refused_or_the_last_kept(tmp_path):
    stamps = _minutes("2017-09-20 13:00", 3)
    path = _csv(tmp_path, {"Time": stamps + stamps[1:2], "y": [20.0, 21.0, 22.0, 21.0], "u": [0.1, 0.2, 0.3, 0.2]})
    log, messages = _read(path, _raw())
    assert log.values["y"].tolist() == [20.0, 21.0, 22.0] and log.duplicates == 2  # one repeat in each column
    assert "log.csv: 2 repeated reading(s) (a point at one time with the same value again, or with a missing cell " \
        "beside its reading) counted once" in messages
    path = _csv(tmp_path, {"Time": stamps + stamps[1:2], "y": [20.0, 21.0, 22.0, 25.0], "u": [0.1, 0.2, 0.3, 0.2]},
                "c.csv")
    with pytest.raises(ValueError, match=r"c.csv: point 'y' \(column 'y'\) has two different readings at "
                                         r"2017-09-20 13:01:00-04:00 \(rows 1 and 3: 21 and 25\)"):
        _read(path, _raw())
    # read as UTC, a building's repeated autumn hour looks like this too: the zone is named as a cause first
    with pytest.raises(ValueError, match=r"the stamps are read as UTC: if they are a building's local clock "
                                         r"times.*set \[reading\] time_zone.*if they are UTC, set \[reading\] "
                                         r"duplicates"):
        _read(path, _raw(time_zone="UTC"))
    log, _ = _read(path, _raw(duplicates="last"))
    assert log.values["y"].tolist() == [20.0, 25.0, 22.0]
    raw = _raw()  # a converted column: the readings as the file has them, beside the model's values
    raw["columns"]["y"]["model_unit"] = "degC"
    path = _csv(tmp_path, {"Time": stamps + stamps[1:2], "y (°F)": [68.0, 69.8, 71.6, 77.0], "u": [0.1, 0.2, 0.3, 0.2]},
                "f.csv")
    with pytest.raises(ValueError, match=r"\(rows 1 and 3: 21 and 25 in the model's unit; '69.8' and '77.0' in the "
                                         r"file\)"):
        _read(path, raw)


def test_an_error_cell_beside_a_reading_of_the_same_time_loses_to_the_reading(tmp_path):
    """A day exported twice, once with '#VALUE!' where the other export has the reading: the reading stays
    (it is no conflict: one of the two is no reading), whichever comes first; two error cells stay missing."""
    stamps = _minutes("2017-09-20 13:00", 3)
    path = _csv(tmp_path, {"Time": stamps + stamps[:2], "y": ["20", "#VALUE!", "22", "20", "21"],
                           "u": ["0.1", "0.2", "0.3", "#VALUE!", "0.2"]}, "twice.csv")
    log, messages = _read(path, _raw())
    assert log.values["y"].tolist() == [20.0, 21.0, 22.0] and log.values["u"].tolist() == [0.1, 0.2, 0.3]
    assert log.duplicates == 4 and any("repeated reading(s)" in m for m in messages)


def test_a_cov_point_holds_its_last_reading_up_to_the_hold_limit(tmp_path):
    raw = _raw(cov_hold_s=300.0)
    raw["columns"]["fan"] = {"role": "Supply_Fan_Status", "cov": True}
    fan = [""] * 20
    fan[0], fan[3], fan[14] = "On", "Off", "On {stale}"
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 20), "y": [20.0] * 20, "u": [0.5] * 20, "fan": fan})
    log, _ = _read(path, raw, ("y", "u", "fan"))
    v = log.values["fan"]
    assert v[:3].tolist() == [1.0] * 3 and v[3:9].tolist() == [0.0] * 6  # Off held 5 samples (300 s)
    assert np.isnan(v[9:]).all()  # beyond the hold; and the stale reading at 14 holds nothing
    assert log.cells["fan"].total == 1  # blanks of a COV column are no readings, not missing cells


def test_a_long_file_without_a_row_of_a_cov_point_holds_its_last_reading_from_the_file_before(tmp_path):
    """A long export writes a change-of-value point only when it changes: the file of a day it did not has no
    row of it at all.  A unit holds the previous file's last reading into it (up to the hold limit); with no
    reading to hold, the point's absence is still an error, and so is a fixed-interval point's."""
    raw = _raw(format="long", points={"y": "Y", "u": "U"}, cov_hold_s=300.0)
    raw["columns"]["u"]["cov"] = True
    stamps = _minutes("2017-09-20 13:00", 10)
    path = tmp_path / "day2.csv"
    pd.DataFrame({"Time": stamps, "point": ["Y"] * 10, "value": [20.0] * 10}).to_csv(path, index=False)
    seed = {"u": [_utc("2017-09-20 16:58"), 0.25]}  # 12:58 EDT, two minutes before the file starts
    log, _ = _read(path, raw, cov_seed=seed)
    assert log.values["u"][:4].tolist() == [0.25] * 4 and np.isnan(log.values["u"][4:]).all()  # 300 s hold
    assert log.cov_last["u"] == seed["u"]  # still the last reading, for the file after
    # the last reading was a missing one (an error cell): the point is known, its value not; so it is here
    log, _ = _read(path, raw, cov_seed={"u": None})
    assert np.isnan(log.values["u"]).all() and log.cov_last["u"] is None
    with pytest.raises(PointError, match=r"the point 'U' mapped to column 'u' is not in the file .*a change-of-value "
                                         r"point with no row in this file: .* has read none of this point before"):
        _read(path, raw)  # never read (a first file, or a misspelt mapping): an error
    # a fleet takes a file's time range before the update, without the unit's holds: the other columns' then
    from types import SimpleNamespace

    from incipient.fleet.tasks import _time_range

    spec = SimpleNamespace(config=raw, output="y", inputs=("u",), extra_columns=(), truth_column=None)
    assert _time_range(path, spec) == (_utc("2017-09-20 17:00"), _utc("2017-09-20 17:09"))
    raw["columns"]["u"]["cov"] = False
    with pytest.raises(PointError, match=r"the point 'U' mapped to column 'u' is not in the file"):
        _read(path, raw, cov_seed=seed)


# ---------------------------------------------------------------- roles and mapping files
def _role_raw():
    raw = _raw()
    raw["columns"]["y"]["role"] = "Supply_Air_Temperature_Sensor"
    raw["columns"]["u"]["role"] = "Cooling_Valve_Command"
    return raw


def _vendor_csv(tmp_path):
    return _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 3), "  AHU-1:SA-T ": [20.0, 21.0, 22.0],
                           "AHU-1:CLG-VLV": [0.1, 0.2, 0.3], "AHU-1:OA-T": [25.0] * 3})


@pytest.mark.parametrize("suffix, text", [
    (".toml", 'Supply_Air_Temperature_Sensor = "ahu-1:sa-t"\nCooling_Valve_Command = "AHU-1:CLG-VLV"\n'
              'Outside_Air_Temperature_Sensor = "AHU-1:OA-T"\n'),
    (".csv", "role,point\nSupply_Air_Temperature_Sensor,AHU-1:SA-T\nu,AHU-1:CLG-VLV\n"),
])
def test_roles_and_a_mapping_file_name_the_exports_points_trimmed_and_without_case(tmp_path, suffix, text):
    mapping = tmp_path / f"points{suffix}"
    mapping.write_text(text)
    log, _ = _read(_vendor_csv(tmp_path), _role_raw(), points=load_points(mapping))
    assert log.values["y"].tolist() == [20.0, 21.0, 22.0] and log.values["u"].tolist() == [0.1, 0.2, 0.3]
    assert log.points == {"y": "  AHU-1:SA-T ", "u": "AHU-1:CLG-VLV"}


def test_an_export_with_brick_names_needs_no_mapping(tmp_path):
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 2), "Supply_Air_Temperature_Sensor ": [20.0, 21.0],
                           "cooling_valve_command": [0.1, 0.2]})
    log, _ = _read(path, _role_raw())
    assert log.values["y"].tolist() == [20.0, 21.0] and log.values["u"].tolist() == [0.1, 0.2]


@pytest.mark.parametrize("text, message", [
    ('Supply_Air_Temp_Sensor = "AHU-1:SA-T"\n',
     r"'Supply_Air_Temp_Sensor' is neither a column of the configuration nor a role: unknown role "
     r"'Supply_Air_Temp_Sensor'; did you mean 'Supply_Air_Temperature_Sensor'\?"),
    ('Supply_Air_Temperature_Sensor = "AHU-1:SA-T"\ny = "AHU-1:OA-T"\n',
     r"column 'y' is mapped twice \('Supply_Air_Temperature_Sensor' -> 'AHU-1:SA-T' and 'y' -> 'AHU-1:OA-T'\)"),
    ('Supply_Air_Temperature_Sensor = "AHU-1:SAT"\n',
     r"the point 'AHU-1:SAT' mapped to column 'y' is not in the file"),
])
def test_mapping_mistakes_are_errors_naming_them(tmp_path, text, message):
    mapping = tmp_path / "points.toml"
    mapping.write_text(text)
    with pytest.raises(PointError, match=message):
        _read(_vendor_csv(tmp_path), _role_raw(), points=load_points(mapping))


def test_a_role_twice_in_a_mapping_or_a_configuration_and_a_missing_point_are_errors(tmp_path):
    mapping = tmp_path / "points.csv"
    mapping.write_text("role,point\nCooling_Valve_Command,A\nCooling_Valve_Command,B\n")
    with pytest.raises(PointError, match=r"'Cooling_Valve_Command' is mapped twice \(to 'A' and, on line 3, 'B'\)"):
        load_points(mapping)
    raw = _role_raw()
    raw["columns"]["u"]["role"] = "Supply_Air_Temperature_Sensor"
    with pytest.raises(ConfigError, match=r"role 'Supply_Air_Temperature_Sensor' is given to several columns: u, y"):
        ModelConfig.from_dict(raw)
    with pytest.raises(PointError, match=r"no point for column 'u' \(role 'Cooling_Valve_Command'\)"):
        _read(_csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 2), "y": [20.0, 21.0]}, "n.csv"), _role_raw())


def test_load_config_keeps_the_mapping_in_the_reading_table(tmp_path):
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "trendlog"
    cfg = load_config(example / "coil_trendlog.toml", points=example / "ahu1_points.toml")
    assert cfg.reads_trend_log and cfg.raw["reading"]["points"]["Supply_Air_Temperature_Sensor"] == "AHU-1:SA-T"
    assert load_points(example / "ahu1_points.csv") == {k: v for k, v in load_points(example / "ahu1_points.toml")
                                                        .items() if k != "Outside_Air_Temperature_Sensor"}


# ---------------------------------------------------------------- the coil's example export
@pytest.fixture(scope="module")
def autumn_export(tmp_path_factory):
    """Three days of the coil in building operation from 3 Nov 2017 (the clocks go back on the 5th),
    written as a vendor's trend log."""
    from incipient.plants.coil.building import simulate_coil_building
    from incipient.plants.coil.trendlog import write_trend_log

    record = simulate_coil_building(3.0, fault="none", seed=2, start_day_of_year=307)
    path = tmp_path_factory.mktemp("autumn") / "ahu1.csv"
    info = write_trend_log(record, path, start="2017-11-03 00:00", time_zone=ZONE)
    return record.to_dataframe(), path, info


def test_the_example_export_reads_back_to_the_simulated_record(autumn_export):
    from pathlib import Path

    df, path, info = autumn_export
    example = Path(__file__).resolve().parents[1] / "examples" / "trendlog"
    cfg = load_config(example / "coil_trendlog.toml", points=example / "ahu1_points.toml")
    model = cfg.model()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = cfg.trend_log(path, model, ["fan_on"], fitting=True)
    text = " | ".join(str(w.message) for w in caught)
    assert "column 't_ao_degc' (point 'AHU-1:SA-T '): 4 cell(s) missing (#VALUE! x4)" in text
    # the UTC grid is the simulator's: local midnight EDT + t_s, through the repeated hour
    t_sim = pd.Timestamp("2017-11-03 00:00", tz=ZONE).timestamp() + df["t_s"].to_numpy()
    assert np.array_equal(log.t_s, t_sim)
    ok = log.complete
    # within the export's rounding: 0.05 degF, 0.05 % of a 10 V stroke, 0.5 cfm at 1.2 kg/m3
    for column, sim, scale, tol in (("t_ao_degc", "t_ao_degc", 1.0, 0.05 / 1.8), ("t_ai_degc", "t_ai_degc", 1.0,
                                    0.05 / 1.8), ("valve_frac", "u_v", 10.0, 0.005),
                                    ("m_air_desired_kg_s", "m_air_desired_kg_s", 1.0, 0.5 * CFM_M3_S * 1.2),
                                    ("fan_on", "fan_on", 1.0, 0.0)):
        err = np.abs(scale * log.values[column][ok] - df[sim].to_numpy()[ok])
        assert err.max() <= tol + 1e-9, (column, err.max())
    # the two outages are segment breaks, never bridged; the 2-minute one is bridged
    segs = log.segments(with_time=True)
    assert len(segs) == 3
    inside = np.concatenate([s["t_s"] for s in segs])
    left_out = pd.Timestamp("2017-11-03 00:00", tz=ZONE).timestamp() + info["left_out_t_s"]
    s = log.summary()
    assert s["long_gaps"] == 2 and s["long_gap_samples"] == 10 + 120
    assert np.isin(left_out, inside).sum() == 2  # only the 2-minute gap's samples are in a segment


def test_simulate_format_trend_log_refuses_a_parquet_file(tmp_path):
    from click.testing import CliRunner

    from incipient.cli import main

    res = CliRunner().invoke(main, ["simulate", "--format", "trend-log", "--days", "1", "--out",
                                    str(tmp_path / "x.parquet")])
    assert res.exit_code == 2 and "a trend log is a .csv file" in res.output


def test_simulate_trend_log_start_sets_the_first_local_time(tmp_path):
    import pandas as pd
    from click.testing import CliRunner

    from incipient.cli import main

    runner = CliRunner()
    out = tmp_path / "later.csv"
    res = runner.invoke(main, ["simulate", "--format", "trend-log", "--days", "0.1", "--start", "2017-08-14 00:00",
                               "--out", str(out)])
    assert res.exit_code == 0, res.output
    first = pd.read_csv(out, nrows=1).iloc[0, 0]
    assert pd.Timestamp(first) == pd.Timestamp("2017-08-14 00:01")  # the export's first 1-min row
    for bad, why in (("14/08/2017 25:00", "not a date"), ("2017-08-14 00:00+02:00", "without a zone")):
        res = runner.invoke(main, ["simulate", "--format", "trend-log", "--days", "0.1", "--start", bad,
                                   "--out", str(tmp_path / "bad.csv")])
        assert res.exit_code == 2 and "--start" in res.output and why in res.output
    res = runner.invoke(main, ["simulate", "--days", "0.1", "--start", "2017-08-14", "--out", str(tmp_path / "t.csv")])
    assert res.exit_code == 2 and "only with --format trend-log" in res.output


def test_fit_and_estimate_on_the_example_trend_log_through_the_cli(tmp_path):
    from pathlib import Path

    from click.testing import CliRunner

    from incipient.cli import main

    example = Path(__file__).resolve().parents[1] / "examples" / "trendlog"
    runner = CliRunner()
    train, test = tmp_path / "train.csv", tmp_path / "test.csv"
    for path, seed, fault in ((train, 0, "none"), (test, 1, "valve-leak")):
        res = runner.invoke(main, ["simulate", "--format", "trend-log", "--days", "3", "--seed", str(seed),
                                   "--fault", fault, "--out", str(path)])
        assert res.exit_code == 0, res.output
    model = tmp_path / "ahu1.npz"
    res = runner.invoke(main, ["fit", "--data", str(train), "--config", str(example / "coil_trendlog.toml"),
                               "--points", str(example / "ahu1_points.toml"), "--out", str(model), "--no-refine"])
    assert res.exit_code == 0 and model.exists(), res.output
    assert "(3 segment(s))" in res.output  # the two outages split the record
    assert "WARNING: train.csv: column 'valve_frac' (point 'AHU-1:CLG-VLV '): 4 cell(s) missing" in res.output
    # two training files that share hours would use them twice: refused, naming both files and the hours
    trows = pd.read_csv(train, dtype=str, keep_default_na=False)
    trows.iloc[: int(0.6 * len(trows))].to_csv(tmp_path / "a.csv", index=False)
    trows.iloc[int(0.4 * len(trows)):].to_csv(tmp_path / "b.csv", index=False)
    res = runner.invoke(main, ["fit", "--data", str(tmp_path / "a.csv"), "--data", str(tmp_path / "b.csv"),
                               "--config", str(example / "coil_trendlog.toml"), "--points",
                               str(example / "ahu1_points.toml"), "--out", str(tmp_path / "twice.npz"), "--no-refine"])
    assert res.exit_code != 0 and not (tmp_path / "twice.npz").exists()
    assert re.search(r"the data files '.*a\.csv' and '.*b\.csv' hold the same readings at [\d,]+ sample times "
                     r"\(2017-07-04 06:00:00 EDT \(2017-07-04 10:00:00 UTC, .* to 2017-07-04 20:02:00 EDT "
                     r"\(2017-07-05 00:02:00 UTC, .*\): those rows would be used twice",
                     res.output), res.output
    # another record of the same hours (another unit, another seed) holds other readings: a valid held-out part
    res = runner.invoke(main, ["fit", "--data", str(train), "--validate", str(test), "--config",
                               str(example / "coil_trendlog.toml"), "--points", str(example / "ahu1_points.toml"),
                               "--out", str(tmp_path / "other.npz"), "--no-refine"])
    assert res.exit_code == 0 and (tmp_path / "other.npz").exists(), res.output
    out = tmp_path / "est.csv"
    res = runner.invoke(main, ["estimate", "--model", str(model), "--data", str(test), "--out", str(out),
                               "--points", str(example / "ahu1_points.csv")])
    assert res.exit_code == 0 and out.exists(), res.output
    est = pd.read_csv(out)
    start = pd.Timestamp("2017-07-03 00:01", tz=ZONE).timestamp()  # the first row, local EDT
    assert est["t_s"].iloc[0] == start and np.all(np.mod(est["t_s"] - start, 60.0) == 0)
    assert np.isfinite(est["f_hat"]).all()
    # the outages are not bridged: no estimate inside them (the 2-minute one is, flagged filled)
    steps = np.diff(est["t_s"].to_numpy()) / 60.0
    assert sorted(steps[steps > 1]) == [11.0, 121.0] and est["filled"].sum() >= 2
    # the same export with spreadsheet serial days: named without the option, the same estimates with it
    rows_x = pd.read_csv(test, dtype=str, keep_default_na=False)
    stamp = rows_x.columns[0]
    serial = (pd.to_datetime(rows_x[stamp]) - pd.Timestamp("1899-12-30")) / pd.Timedelta(days=1)
    rows_x[stamp] = [f"{d:.5f}" for d in serial]
    rows_x.to_csv(tmp_path / "serial.csv", index=False)
    res = runner.invoke(main, ["estimate", "--model", str(model), "--data", str(tmp_path / "serial.csv"), "--out",
                               str(tmp_path / "serial-est.csv")])
    assert res.exit_code != 0 and 'time_format = "excel" (or --time-format excel)' in res.output, res.output
    res = runner.invoke(main, ["estimate", "--model", str(model), "--data", str(tmp_path / "serial.csv"), "--out",
                               str(tmp_path / "serial-est.csv"), "--time-format", "excel"])
    assert res.exit_code == 0, res.output
    assert pd.read_csv(tmp_path / "serial-est.csv")[["t_s", "f_hat"]].equals(est[["t_s", "f_hat"]])
    # the mapping kept with the model serves without --points
    res = runner.invoke(main, ["estimate", "--model", str(model), "--data", str(test), "--out",
                               str(tmp_path / "est2.csv")])
    assert res.exit_code == 0, res.output
    assert pd.read_csv(tmp_path / "est2.csv")["f_hat"].equals(est["f_hat"])
    # a unit started from the model reads its daily exports by the kept mapping; two files give the numbers
    # of one (the fan's COV status restated at the top of the second file, as a daily export does)
    rows = pd.read_csv(test, dtype=str, keep_default_na=False)
    cut = len(rows) // 2
    first, second = rows.iloc[:cut].copy(), rows.iloc[cut:].copy()
    fan = "AHU-1:SF-S "
    second.iloc[0, second.columns.get_loc(fan)] = [v for v in rows[fan].iloc[:cut + 1] if v][-1]
    first.to_csv(tmp_path / "day1.csv", index=False)
    second.to_csv(tmp_path / "day2.csv", index=False)
    unit = tmp_path / "ahu1.state"
    res = runner.invoke(main, ["monitor", "start", "--model", str(model), "--out", str(unit)])
    assert res.exit_code == 0, res.output
    for k in (1, 2):
        res = runner.invoke(main, ["monitor", "update", str(unit), "--data", str(tmp_path / f"day{k}.csv"),
                                   "--out", str(tmp_path / f"part{k}.csv")])
        assert res.exit_code == 0, res.output
    parts = pd.concat([pd.read_csv(tmp_path / f"part{k}.csv") for k in (1, 2)], ignore_index=True)
    assert parts["t_s"].equals(est["t_s"]) and parts["f_hat"].equals(est["f_hat"])
    from incipient.io.trendlog import reading_settings
    from incipient.monitor.store import load_unit

    kept = load_unit(unit).spec  # the gap rule it states (monitor show, the report) is the one it applies
    assert kept.max_gap_s == reading_settings(kept.config)["max_gap_s"] != 60.0
    res = runner.invoke(main, ["monitor", "show", str(unit)])  # a trend-log unit's times: its logs' local time
    zone = reading_settings(kept.config)["time_zone"]
    assert zone != "UTC"
    last = pd.Timestamp(float(parts["t_s"].iloc[-1]), unit="s", tz="UTC").tz_convert(zone).strftime("%Y-%m-%d %H:%M %Z")
    assert res.exit_code == 0 and f"last sample at    {last}" in res.output, res.output
    # and without the restated status: the unit carries the fan's last reading (and its hold) from the first
    # file into the second, as one file would hold it
    raw_second = rows.iloc[cut:].copy()
    assert raw_second[fan].iloc[0] == ""  # not restated: the hold must come from day 1
    raw_second.to_csv(tmp_path / "day2-raw.csv", index=False)
    unit = tmp_path / "ahu1-raw.state"
    res = runner.invoke(main, ["monitor", "start", "--model", str(model), "--out", str(unit)])
    assert res.exit_code == 0, res.output
    for k, f in ((1, "day1.csv"), (2, "day2-raw.csv")):
        res = runner.invoke(main, ["monitor", "update", str(unit), "--data", str(tmp_path / f), "--out",
                                   str(tmp_path / f"raw{k}.csv")])
        assert res.exit_code == 0, res.output
    raw = pd.concat([pd.read_csv(tmp_path / f"raw{k}.csv") for k in (1, 2)], ignore_index=True)
    assert raw["t_s"].equals(est["t_s"]) and raw["f_hat"].equals(est["f_hat"])


def test_one_model_serves_a_unit_whose_export_names_its_points_differently(tmp_path):
    """monitor start --points: a second unit's export (other point names) read by its own mapping file gives
    the numbers the first unit gets from the original export; a mapping naming a point the file lacks is an
    error naming it."""
    from pathlib import Path

    from click.testing import CliRunner

    from incipient.cli import main

    example = Path(__file__).resolve().parents[1] / "examples" / "trendlog"
    runner = CliRunner()
    train, test = tmp_path / "train.csv", tmp_path / "test.csv"
    for path, seed, days in ((train, 0, "3"), (test, 1, "1")):
        res = runner.invoke(main, ["simulate", "--format", "trend-log", "--days", days, "--seed", str(seed),
                                   "--fault", "none", "--out", str(path)])
        assert res.exit_code == 0, res.output
    model = tmp_path / "m.npz"
    res = runner.invoke(main, ["fit", "--data", str(train), "--config", str(example / "coil_trendlog.toml"),
                               "--points", str(example / "ahu1_points.toml"), "--out", str(model), "--no-refine"])
    assert res.exit_code == 0, res.output
    # unit 2 exports the same points as AHU-2:... with other spellings
    renamed = tmp_path / "ahu2.csv"
    renamed.write_text(test.read_text().replace("AHU-1:", "ahu2/").replace("ahu2/SA-T ", "ahu2/SAT"))
    mapping = tmp_path / "ahu2_points.toml"
    lines = [ln.replace("AHU-1:", "ahu2/").replace('"ahu2/SA-T"', '"ahu2/SAT"')
             for ln in (example / "ahu1_points.toml").read_text().splitlines()]
    mapping.write_text("\n".join(lines) + "\n")
    one, two = tmp_path / "u1.state", tmp_path / "u2.state"
    for unit, data, extra in ((one, test, []), (two, renamed, ["--points", str(mapping)])):
        res = runner.invoke(main, ["monitor", "start", "--model", str(model), "--out", str(unit), *extra])
        assert res.exit_code == 0, res.output
        res = runner.invoke(main, ["monitor", "update", str(unit), "--data", str(data), "--out",
                                   str(unit.with_suffix(".csv"))])
        assert res.exit_code == 0, res.output
    a, b = (pd.read_csv(u.with_suffix(".csv"), comment="#") for u in (one, two))
    assert len(a) > 1000 and a["f_hat"].equals(b["f_hat"])
    # unit 1's file read by unit 2's mapping: the points it names are not there
    bad = tmp_path / "u3.state"
    res = runner.invoke(main, ["monitor", "start", "--model", str(model), "--out", str(bad), "--points", str(mapping)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(main, ["monitor", "update", str(bad), "--data", str(test)])
    assert res.exit_code != 0 and "ahu2/" in res.output
    # unit 4 is a site an hour west (the same wall-clock export, America/Chicago): --time-zone over the
    # model's; every sample an hour later in UTC, the same estimates
    west = tmp_path / "u4.state"
    res = runner.invoke(main, ["monitor", "start", "--model", str(model), "--out", str(west), "--time-zone",
                               "America/Chicago"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(main, ["monitor", "update", str(west), "--data", str(test), "--out", str(tmp_path / "u4.csv")])
    assert res.exit_code == 0, res.output
    c = pd.read_csv(tmp_path / "u4.csv", comment="#")
    assert np.array_equal(c["t_s"].to_numpy(), a["t_s"].to_numpy() + 3600.0) and c["f_hat"].equals(a["f_hat"])
    res = runner.invoke(main, ["monitor", "start", "--model", str(model), "--out", str(tmp_path / "u5.state"),
                               "--time-zone", "America/Chicgo"])
    assert res.exit_code != 0 and "America/Chicgo" in res.output and not (tmp_path / "u5.state").exists()
    # unit 6's exports head their time column 'time': --time-column over the model's; the same estimates
    lines = test.read_text().splitlines(keepends=True)
    time_head = pd.read_csv(test, nrows=0).columns[0]
    assert lines[0].startswith(time_head)
    headed = tmp_path / "ahu6.csv"
    headed.write_text("time" + lines[0][len(time_head):] + "".join(lines[1:]))
    six = tmp_path / "u6.state"
    res = runner.invoke(main, ["monitor", "start", "--model", str(model), "--out", str(six)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(main, ["monitor", "update", str(six), "--data", str(headed)])
    assert res.exit_code != 0 and "--time-column NAME" in res.output
    six.unlink()
    res = runner.invoke(main, ["monitor", "start", "--model", str(model), "--out", str(six), "--time-column", "time"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(main, ["monitor", "update", str(six), "--data", str(headed), "--out", str(tmp_path / "u6.csv")])
    assert res.exit_code == 0, res.output
    assert pd.read_csv(tmp_path / "u6.csv", comment="#")["f_hat"].equals(a["f_hat"])


def test_a_decimal_comma_is_refused_and_inf_is_no_reading():
    from incipient.io.cells import parse_cells

    with pytest.raises(ValueError, match=r"column 'T'.*decimal comma.*row 0: '1,5'"):
        parse_cells(["1,5", "2,5"], "T")
    values, counts = parse_cells(["inf", "1", "-Infinity", "2.5"], "T")
    assert np.isnan(values[[0, 2]]).all() and list(values[[1, 3]]) == [1.0, 2.5] and counts.missing == 2
    assert parse_cells(["1,234.5", "7"], "T")[0][0] == 1234.5  # a thousands separator is still one


# ---------------------------------------------------------------- logs the model cannot sample
def test_a_log_sparser_than_the_model_samples_is_refused_not_interpolated(tmp_path):
    n = 60
    stamps = list(pd.date_range("2017-09-20 13:00", periods=n, freq="300s").strftime("%m/%d/%Y %H:%M"))
    path = _csv(tmp_path, {"Time": stamps, "y": 20.0 + np.arange(n) * 0.01, "u": np.linspace(0, 1, n)})
    with pytest.raises(ValueError, match=r"log.csv: point 'y' \(column 'y'\) is logged every 300 s \(the median "
                                         r"spacing of its 60 readings\) but the model samples every 60 s: about 4 of "
                                         r"every 5 samples would be interpolated .*sample_time_s = 300"):
        _read(path, _raw())
    raw = _raw()
    raw["sample_time_s"] = 300.0  # a model at the log's interval reads it
    log, _ = _read(path, raw)
    assert len(log.table()["t_s"]) == n
    raw = _raw()  # a change-of-value point may be sparse: it is held, not interpolated
    raw["columns"]["u"]["cov"] = True
    dense = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", n), "y": 20.0 + np.arange(n) * 0.01,
                            "u": [0.5 if k % 5 == 0 else "" for k in range(n)]}, "cov.csv")
    log, _ = _read(dense, raw)
    assert len(log.table()["t_s"]) == n


@pytest.mark.parametrize("fmt, cell", [("excel", lambda ts: f"{(ts - pd.Timestamp('1899-12-30')) / pd.Timedelta(days=1):.8f}"),
                                       ("unix-ms", None)])
def test_spreadsheet_serial_days_and_milliseconds_are_named_and_read_with_their_format(tmp_path, fmt, cell):
    local = pd.date_range("2017-09-20 13:00", periods=5, freq="60s")
    if fmt == "excel":
        stamps = [cell(ts) for ts in local]  # a spreadsheet's serial days, local wall-clock time
        hint = r"holds numbers from 42998.5416667 to 42998.5444444, a median 0.000694 apart: as seconds since " \
               r"1970 5 rows would fall within 0.00278 s of 1 January 1970; .*time_format = \"excel\""
    else:
        stamps = [str(int(ts.tz_localize(ZONE).timestamp() * 1000)) for ts in local]
        hint = r"holds numbers up to 1505927040000, which as seconds since 1970 lie thousands of years ahead; .*" \
               r"time_format = \"unix-ms\""
    path = _csv(tmp_path, {"Time": stamps, "y": [20.0] * 5, "u": [0.5] * 5})
    with pytest.raises(TimeStampError, match=hint):
        _read(path, _raw())
    log, _ = _read(path, _raw(time_format=fmt))
    expected = [ts.tz_localize(ZONE).timestamp() for ts in local]
    np.testing.assert_allclose(log.t_s, expected, rtol=0, atol=1e-3)  # 13:00 EDT is 17:00 UTC
    assert log.t_s[0] == _utc("2017-09-20 17:00")
    with pytest.raises(TimeStampError, match=rf"'9/20/2017 13:00' at row 0 is not a number, but \[reading\] "
                                             rf"time_format = '{fmt}' reads numbers"):
        _read(_csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 3, "%-m/%d/%Y %H:%M"), "y": [20.0] * 3,
                              "u": [0.5] * 3}, "text.csv"), _raw(time_format=fmt))


def test_a_windows_export_with_semicolons_and_decimal_commas_reads_with_its_reading_keys(tmp_path):
    stamps = _minutes("2017-09-20 13:00", 4)
    path = tmp_path / "win.csv"
    text = "Time;y (°F);u\n" + "".join(f"{s};{68 + k},5;0,{k + 1}\n" for k, s in enumerate(stamps))
    path.write_bytes(text.encode("cp1252"))
    raw = _raw()
    raw["columns"]["y"].update(model_unit="degC")
    with pytest.raises(ValueError, match=r"win.csv: not utf-8 text \(byte 0xb0 at byte 8 of the file, '°' in "
                                         r"Windows-1252\); "
                                         r"give its encoding, e.g. \"cp1252\""):
        _read(path, raw)
    raw["reading"]["encoding"] = "cp1252"
    with pytest.raises(ValueError, match=r"the header reads as one column 'Time;y \(°F\);u': cells separated by ';'\? "
                                         r"set \[reading\] delimiter = \";\""):
        _read(path, raw)
    raw["reading"]["delimiter"] = ";"
    with pytest.raises(ValueError, match=r"a decimal comma\? set \[reading\] decimal = \",\""):
        _read(path, raw)
    raw["reading"]["decimal"] = ","
    log, _ = _read(path, raw)
    np.testing.assert_allclose(log.values["y"], (68.5 + np.arange(4) - 32.0) * 5.0 / 9.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.values["u"], [0.1, 0.2, 0.3, 0.4], rtol=0, atol=1e-15)


def test_a_comma_before_three_digits_after_a_zero_is_no_thousands_separator():
    from incipient.io.cells import parse_cells

    assert parse_cells(np.array(["1,250", "12,500.5"]), "x")[0].tolist() == [1250.0, 12500.5]
    with pytest.raises(ValueError, match=r"a decimal comma\?.*'0,125'"):
        parse_cells(np.array(["0,125"]), "x")
    assert parse_cells(np.array(["0,125", "-1,5"]), "x", decimal=",")[0].tolist() == [0.125, -1.5]


def test_with_decimal_commas_a_dot_groups_thousands_and_any_other_dot_is_refused():
    """'1.250,5' in a decimal-comma export is 1250.5 and '12.000' twelve thousand (read as a decimal point,
    that would be 12, silently a thousand times off); '1.25' there is refused, naming its row."""
    from incipient.io.cells import parse_cells

    got = parse_cells(np.array(["1.250,5", "12.000", "-1.234.567,25", "0,5", "2.000 m³/h"]), "q", decimal=",")[0]
    assert got.tolist() == [1250.5, 12000.0, -1234567.25, 0.5, 2000.0]
    with pytest.raises(ValueError, match=r"column 'q' has a decimal point in a decimal-comma export.*row 1: '1.25'"):
        parse_cells(np.array(["1,5", "1.25"]), "q", decimal=",")
    with pytest.raises(ValueError, match=r"row 0: '12.5000'"):
        parse_cells(np.array(["12.5000"]), "q", decimal=",")


def test_units_rows_and_cells_as_exports_write_them(tmp_path):
    raw = _raw()
    raw["columns"]["y"]["model_unit"] = "degC"
    stamps = _minutes("2017-09-20 13:00", 3)
    # F in a cell or a units row is degrees Fahrenheit (never the farad); ON/OFF over a status is no unit
    for k, (y_cells, row) in enumerate(((["50 F", "55 F", "60 F"], None), (["50 ° F", "55 ° F", "60 ° F"], None),
                                        (["50", "55", "60"], ["F", "ON/OFF", "psig"]))):
        cols = {"Time": stamps, "y": y_cells, "u": ["0.1", "0.2", "0.3"], "fan": ["On", "On", "Off"],
                "p": ["1", "2", "3"]}
        if row is not None:
            cols = {"Time": ["", *stamps], "y": [row[0], *y_cells], "u": ["", "0.1", "0.2", "0.3"],
                    "fan": [row[1], "On", "On", "Off"], "p": [row[2], "1", "2", "3"]}
        log, _ = _read(_csv(tmp_path, cols, f"f{k}.csv"), raw)
        np.testing.assert_allclose(log.values["y"], (np.array([50.0, 55.0, 60.0]) - 32.0) / 1.8, rtol=0, atol=1e-12)
    # a unit incipient does not read over a column the model does not use: no matter; over one it uses: named
    cols = {"Time": ["", *stamps], "y": ["°F", "50", "55", "60"], "u": ["", "0.1", "0.2", "0.3"],
            "q": ["Hz", "1", "2", "3"]}
    log, _ = _read(_csv(tmp_path, cols, "unused.csv"), raw)
    np.testing.assert_allclose(log.values["y"], (np.array([50.0, 55.0, 60.0]) - 32.0) / 1.8, rtol=0, atol=1e-12)
    cols = {"Time": ["", *stamps], "y": ["°F", "50", "55", "60"], "u": ["kPaX", "0.1", "0.2", "0.3"],
            "q": ["percent", "1", "2", "3"]}
    with pytest.raises(ValueError, match=r"unknown.csv: column 'u' \(point 'u'\): the units row under the header "
                                         r"says 'kPaX', which is not a unit incipient reads"):
        _read(_csv(tmp_path, cols, "unknown.csv"), raw)


def test_lines_after_the_readings_are_left_out_and_a_second_block_is_named(tmp_path):
    stamps = _minutes("2017-09-20 13:00", 4)
    body = "Time,y,u\n" + "".join(f"{s},{20 + k},0.{k + 1}\n" for k, s in enumerate(stamps))
    path = tmp_path / "summary.csv"
    path.write_text(body + "Total records: 4,,\n,,\n")
    log, messages = _read(path, _raw())
    assert len(log.t_s) == 4 and log.values["y"].tolist() == [20.0, 21.0, 22.0, 23.0]
    assert any("2 line(s) after the last reading hold no reading and were left out (the first: 'Total records: 4')"
               in m for m in messages), messages
    second = tmp_path / "two-blocks.csv"
    second.write_text(body + "Report: AHU-1,,\nTime,y,u\n" + "".join(f"{s},30,0.5\n" for s in _minutes("2017-09-20 14:00", 2)))
    with pytest.raises(ValueError, match=r"two-blocks.csv: row 4 holds no reading and no time \('Report: AHU-1'\), "
                                         r"with readings after it: a second export block"):
        _read(second, _raw())


def test_the_repeated_autumn_hour_sorted_by_its_stamps_is_named_as_such(tmp_path):
    stamps, order = _autumn_rows()
    by_stamp = np.argsort(np.array([pd.Timestamp(s) for s in stamps], dtype="datetime64[ns]"), kind="stable")
    path = _csv(tmp_path, {"Time": np.array(stamps)[by_stamp], "y": (10.0 + order / 24.0)[by_stamp],
                           "u": (order / 240.0)[by_stamp]})
    with pytest.raises(ValueError, match=r"this is the hour the clocks go back, which comes twice: .* in the order "
                                         r"they were logged, oldest first"):
        _read(path, _raw(time_format="%m/%d/%Y %H:%M"))


def test_numeric_stamps_edge_cases(tmp_path):
    # an empty row in a log of epoch seconds is a missing sample, not export debris
    t = 1505913000 + 60 * np.arange(8)
    y = ["20", "21", "22", "", "24", "25", "26", "27"]
    u = ["0.1", "0.2", "0.3", "", "0.5", "0.6", "0.7", "0.8"]
    raw = _raw()
    raw["reading"]["time_column"] = "t"
    log, _ = _read(_csv(tmp_path, {"t": t, "y": y, "u": u}), raw)
    assert len(log.table()["t_s"]) == 7 and log.summary()["bridged_samples"] == 1
    # a header and no rows: said as such
    (tmp_path / "empty.csv").write_text("t,y,u\n")
    with pytest.raises(ValueError, match=r"empty.csv: no readings of the columns"):
        _read(tmp_path / "empty.csv", raw)
    # serial days with a spreadsheet's five decimals (0.86 s) keep each reading in its own minute
    local = pd.date_range("2017-09-20 13:00", periods=8, freq="60s")
    serial = [f"{(ts - pd.Timestamp('1899-12-30')) / pd.Timedelta(days=1):.5f}" for ts in local]
    path = _csv(tmp_path, {"t": serial, "y": np.arange(8.0) + 20.0, "u": [0.5] * 8}, "excel5.csv")
    log, _ = _read(path, _raw(time_column="t", time_format="excel"))
    assert log.values["y"].tolist() == list(np.arange(8.0) + 20.0) and log.complete.all()
    with pytest.raises(TimeStampError, match=r"which as milliseconds since 1970 fall in 1970-1973; seconds since "
                                             r"1970\? remove \[reading\] time_format = \"unix-ms\""):
        _read(_csv(tmp_path, {"t": t, "y": [20.0] * 8, "u": [0.5] * 8}, "s.csv"), _raw(time_column="t",
                                                                                     time_format="unix-ms"))
    with pytest.raises(TimeStampError, match=r"which are no spreadsheet serial days"):
        _read(_csv(tmp_path, {"t": t, "y": [20.0] * 8, "u": [0.5] * 8}, "s2.csv"), _raw(time_column="t",
                                                                                      time_format="excel"))


def test_reading_keys_are_checked_when_the_configuration_is_read():
    with pytest.raises(ConfigError, match=r"unknown text encoding 'cp1525'"):
        ModelConfig.from_dict(_raw(encoding="cp1525"))
    with pytest.raises(ConfigError, match=r"delimiter ',' cannot separate cells \(it is the decimal mark"):
        ModelConfig.from_dict(_raw(decimal=","))
    from incipient.io.trendlog import reading_settings

    assert reading_settings(ModelConfig.from_dict(_raw(delimiter="\\t")).raw)["delimiter"] == "\t"  # '\t' typed


def test_a_wide_export_that_writes_a_point_every_fifth_row_is_sparse(tmp_path):
    n = 40
    y = [f"{20 + k * 0.1:.1f}" if k % 5 == 0 else "" for k in range(n)]
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", n), "y": y, "u": np.linspace(0, 1, n)})
    with pytest.raises(ValueError, match=r"point 'y' \(column 'y'\) is logged every 300 s"):
        _read(path, _raw())


def test_a_points_file_may_map_a_column_that_only_a_validity_condition_names():
    from incipient.io.points import PointError, mapping_columns, resolve_points

    raw = {"columns": {"t_ao": {"role": "Supply_Air_Temperature_Sensor"}},
           "validity": {"conditions": ["occupied >= 0.5"]}}
    got = resolve_points(mapping_columns(raw), {"occupied": "FCU-3 OCC", "Supply_Air_Temperature_Sensor": "SA-T"})
    assert got == {"occupied": "FCU-3 OCC", "t_ao": "SA-T"}
    with pytest.raises(PointError, match="'occupid' is neither a column of the configuration nor a role"):
        resolve_points(mapping_columns(raw), {"occupid": "FCU-3 OCC"})


def test_a_sensors_error_number_declared_as_missing_is_no_reading(tmp_path):
    """A sensor that writes -273.15 (or 999) when it fails: declared in [columns] missing_values, those
    cells are missing (counted, named), as an error text is; undeclared they are values."""
    raw = _raw()
    y = [20.0, -273.15, 21.0, 999.0, 22.0]
    path = _csv(tmp_path, {"Time": _minutes("2017-09-20 13:00", 5), "y": y, "u": [0.5] * 5})
    log, _ = _read(path, raw)
    assert log.values["y"][1] == -273.15  # a value, as the file has it
    raw["columns"]["y"]["missing_values"] = [-273.15, 999]
    log, said = _read(path, raw)
    assert np.isnan(log.values["y"][[1, 3]]).all() and log.values["y"][[0, 2, 4]].tolist() == [20.0, 21.0, 22.0]
    assert log.cells["y"].missing == 2 and log.cells["y"].examples == {"-273.15": 1, "999": 1}
    assert any("column 'y'" in w and "2 cell(s) missing (-273.15 x1, 999 x1)" in w for w in said)


def test_missing_values_in_plain_tables_drop_their_rows_when_fitting_and_estimating(tmp_path):
    """For a plain numeric table the declared error numbers are missing values too: the fit leaves their rows
    out (the record split there, warned); the monitor drops them (tests/test_monitor.py)."""
    from incipient.io.config import FitWarning, ModelConfig

    raw = {k: v for k, v in _raw().items() if k != "reading"}
    raw["columns"]["y"]["missing_values"] = [-273.15]
    cfg = ModelConfig.from_dict(raw)
    df = pd.DataFrame({"t_s": 60.0 * np.arange(6), "y": [20.0, -273.15, 21.0, 22.0, 21.0, 20.0], "u": [0.5] * 6})
    with pytest.warns(FitWarning, match=r"1 row\(s\) hold a column's declared missing value"):
        kept = cfg.without_missing_values(df)
    assert kept["t_s"].tolist() == [0.0, 120.0, 180.0, 240.0, 300.0]
    with pytest.raises(ValueError, match=r"row 1 holds a declared missing value .* without a 't_s' column"):
        cfg.without_missing_values(df.drop(columns=["t_s"]))
