"""The time until f̂ reaches a limit: a trend of daily means with a prediction interval, checked against
ramps whose crossing time is known exactly."""

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from incipient.monitor.forecast import Forecast, daily_means, forecast_crossing

DT = 60.0
DAY = 86_400.0


def _record(days, rate_per_day, seed, sigma=0.01, tau_s=4 * 3600.0, start=0.0):
    """f_hat = start + rate t + AR(1) noise of correlation time ``tau_s`` (the FEF's smoothing), one
    sample a minute, and validity (the fan off 8 h a night: not valid)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(days * DAY / DT)) * DT
    phi = math.exp(-DT / tau_s)
    noise = lfilter([sigma * math.sqrt(1 - phi * phi)], [1, -phi], rng.standard_normal(t.size))
    f = start + rate_per_day * t / DAY + noise
    valid = (t % DAY) >= 8 * 3600.0
    return t, f, valid


def test_the_interval_holds_the_known_crossing_time():
    """A ramp of 0.002 per day seen for 60 days reaches 0.15 on day 75, 15 days after the last sample: over
    40 noise seeds the 95 % interval holds that day at least 36 times (the interval is for a daily mean;
    an honest one holds it about 95 % of the time), and the point forecasts centre on it."""
    rate, limit = 0.002, 0.15
    true_days = limit / rate - 60.0
    held, points = 0, []
    for seed in range(40):
        t, f, valid = _record(60, rate, seed)
        fc = forecast_crossing(t, f, valid, limit, DT)
        assert fc.status == "crossing" and fc.n_days == 28
        held += fc.days_lo <= true_days <= fc.days_hi
        points.append(fc.days)
        assert fc.days_lo < fc.days < fc.days_hi
    assert held >= 36, held
    assert np.median(points) == pytest.approx(true_days, abs=1.5)
    assert "limit 0.15 expected in" in fc.sentence() and "(95 %:" in fc.sentence()


def test_one_day_is_one_day():
    assert "expected in 0.8 days (" in Forecast("crossing", 0.15, days=0.8, days_lo=0.5, days_hi=1.2).sentence()
    assert "expected in 1 day (" in Forecast("crossing", 0.15, days=1.2, days_lo=0.4, days_hi=4.0).sentence()
    assert "expected in 3 days (" in Forecast("crossing", 0.15, days=3.0, days_lo=1.0, days_hi=9.0).sentence()


def test_a_negative_fault_forecasts_to_a_negative_limit():
    t, f, valid = _record(60, -0.002, 1)
    fc = forecast_crossing(t, f, valid, -0.15, DT)
    assert fc.status == "crossing" and fc.days_lo <= 15.0 <= fc.days_hi
    assert forecast_crossing(t, f, valid, 0.15, DT).status == "away"


def test_invalid_samples_do_not_enter_the_trend():
    t, f, valid = _record(60, 0.002, 2)
    clean = forecast_crossing(t, f, valid, 0.15, DT)
    spoiled = np.where(valid, f, 5.0)  # what a held or meaningless f_hat might read where not valid
    assert forecast_crossing(t, spoiled, valid, 0.15, DT) == clean
    assert forecast_crossing(t, spoiled, np.ones(t.size, dtype=bool), 0.15, DT) != clean


def test_no_trend_falling_beyond_and_too_few_days_are_stated_not_numbers():
    flats = [forecast_crossing(*_record(60, 0.0, seed, start=0.05), 0.15, DT) for seed in range(20)]
    # a flat record's slope is significant by chance at most about 5 % of the time
    assert sum(fc.status == "no trend" for fc in flats) >= 17
    flat = next(fc for fc in flats if fc.status == "no trend")
    assert math.isnan(flat.days) and "no trend" in flat.sentence()
    t, f, valid = _record(60, -0.001, 4, start=0.1)
    away = forecast_crossing(t, f, valid, 0.15, DT)
    assert away.status == "away" and "not approaching" in away.sentence()
    t, f, valid = _record(60, 0.002, 5, start=0.1)
    beyond = forecast_crossing(t, f, valid, 0.15, DT)
    assert beyond.status == "beyond" and beyond.last_mean > 0.15 and "already reached" in beyond.sentence()
    t, f, valid = _record(3, 0.01, 6)
    few = forecast_crossing(t, f, valid, 0.15, DT)
    assert few.status == "too few days" and few.n_days == 3 and not few.has_number
    assert forecast_crossing(t[:0], f[:0], valid[:0], 0.15, DT).status == "too few days"
    assert few.sentence() == "limit 0.15: too few days of valid data for a trend (3 with at least 25 % of their " \
        "samples valid, need 5)"
    # valid every day, but only while (say) a heater runs: the sentence says why no day counts
    t, f, valid = _record(30, 0.002, 7)
    rare = np.mod(t, DAY) < 0.07 * DAY
    short = forecast_crossing(t, f, rare, 0.15, DT)
    assert short.status == "too few days" and short.n_days == 0 and short.days_with_valid == 28
    assert short.best_day_fraction == pytest.approx(0.07, abs=0.005)
    assert short.sentence().endswith("28 days have valid samples, but at most 7.0 % of a day's: the estimate is "
                                     "valid too rarely here for a daily trend")
    with pytest.raises(ValueError, match="limit"):
        forecast_crossing(t, f, valid, 0.0, DT)
    d = away.to_dict()
    assert d["days"] is None and d["sentence"] == away.sentence() and isinstance(Forecast(**{
        k: v for k, v in d.items() if k != "sentence" and v is not None}), Forecast)


def test_daily_means_count_valid_samples_and_skip_thin_days():
    t = np.arange(3 * 1440) * DT
    f = np.floor(t / DAY)  # day k reads k
    valid = np.ones(t.size, dtype=bool)
    valid[1440 : 1440 + 1200] = False  # day 1: 240 valid minutes, under a quarter of the day
    x, y = daily_means(t, f, valid, DT)
    assert x.tolist() == [0.5, 2.5] and y.tolist() == [0.0, 2.0]


def test_a_limit_reached_by_the_trend_line_alone_says_so():
    from incipient.monitor.forecast import Forecast

    line = Forecast("beyond", 0.265, last_mean=0.253, current=0.3)
    assert line.sentence() == ("limit 0.265 already reached by the trend line (0.3 now); the last daily mean of f̂, "
                               "0.253, is not yet past it")
    both = Forecast("beyond", 0.265, last_mean=0.27, current=0.3)
    assert both.sentence() == "limit 0.265 already reached: the last daily mean of f̂ is 0.27, the trend line 0.3"
    neg = Forecast("beyond", -0.1, last_mean=-0.09, current=-0.12)  # a negative fault: past is below
    assert "by the trend line (-0.12 now)" in neg.sentence()


def test_daily_means_over_a_units_local_days():
    """A unit in Los Angeles valid 09:00-18:00 local (17:00-02:00 UTC): over its local days each mean is one
    occupied day; over UTC days each mixes the end of one day with the start of the next."""
    import pandas as pd

    from incipient.monitor.forecast import daily_means

    start = pd.Timestamp("2024-10-28", tz="America/Los_Angeles").timestamp()  # ten days, DST ends 3 Nov
    t = np.arange(start, start + 10 * 86400 + 3600, 600.0)
    local = pd.to_datetime(t, unit="s", utc=True).tz_convert("America/Los_Angeles")
    valid = np.asarray((local.hour >= 9) & (local.hour < 18))
    day = np.asarray((local.normalize() - local.normalize()[0]).days, dtype=float)
    f = 0.01 * day  # one value per local day
    x, y = daily_means(t, f, valid, 600.0, 0.2, time_zone="America/Los_Angeles")
    np.testing.assert_allclose(y, 0.01 * np.arange(10), atol=1e-12)
    assert np.all(np.diff(x) > 0.95) and np.all(np.diff(x) < 1.05)
    xu, yu = daily_means(t, f, valid, 600.0, 0.05)  # UTC days: means between the days' values
    assert not np.allclose(yu[1:-1] % 0.01, 0.0, atol=1e-9)
