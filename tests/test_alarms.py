"""Alarms on the fault estimate: persistence, hysteresis, both signs, pieces equal the whole, and the events
a unit keeps (saved with its state, shown by `monitor show`)."""

import json
import math

import numpy as np
import pandas as pd
import pytest
from test_monitor_cli import EXAMPLES, _cli

from incipient.monitor.alarms import AlarmSpec, AlarmState, alarm_spec, scan_alarms
from incipient.trust import FaultBand

DT = 10.0
HOUR = 3600.0
DAY = 86_400.0


def _series(hours, f_of_t, half_width=0.01):
    """t, f_hat and a band of +-half_width (NaN half-width: no band), one sample per 10 s."""
    t = np.arange(int(hours * HOUR / DT)) * DT
    f = f_of_t(t)
    return t, f, f - half_width, f + half_width


def _scan(spec, t, f, lo, hi, valid=None, state=None):
    valid = np.ones(len(t), dtype=bool) if valid is None else valid
    return scan_alarms(spec, DT, t, f, lo, hi, valid, state or AlarmState())


RULE = AlarmSpec(threshold=0.05, clear=0.025, persistence_s=12 * HOUR, clear_s=12 * HOUR)


def test_a_spike_shorter_than_the_persistence_raises_nothing_a_longer_one_raises_once():
    def plateau(length_h):
        return lambda t: np.where((t >= 10 * HOUR) & (t < (10 + length_h) * HOUR), 0.2, 0.0)

    events, state = _scan(RULE, *_series(60, plateau(11.9)))
    assert events == [] and state.active == 0
    events, state = _scan(RULE, *_series(60, plateau(14.0)))
    assert [e["kind"] for e in events] == ["raised", "cleared"]
    raised, cleared = events
    # raised on the 12 h-th sample of the run (4320 samples from 10 h on); cleared 12 h after the drop
    assert raised["since_t_s"] == 10 * HOUR and raised["t_s"] == 10 * HOUR + 12 * HOUR - DT
    assert raised["sign"] == 1 and raised["level"] == 0.05 and raised["bound"] == pytest.approx(0.19)
    assert cleared["since_t_s"] == 24 * HOUR and cleared["t_s"] == 24 * HOUR + 12 * HOUR - DT
    assert state.active == 0


def test_only_valid_samples_count_and_invalid_ones_do_not_break_the_run():
    t, f, lo, hi = _series(60, lambda t: np.where((t >= 10 * HOUR) & (t < 30 * HOUR), 0.2, 0.0))
    # 20 h above the threshold, but valid only every other hour: 10 valid hours, not enough
    half = (t // HOUR) % 2 == 0
    assert _scan(RULE, t, f, lo, hi, half)[0] == []
    # invalid samples in the run read zero (f_hat held elsewhere, say): they neither count nor reset it
    f2 = np.where(half, f, 0.0)
    events, _ = _scan(RULE, t, f2, f2 - 0.01, f2 + 0.01, half | (t >= 30 * HOUR))
    assert events == []  # still only 10 valid hours
    longer = (t >= 10 * HOUR) & (t < 40 * HOUR)
    f3 = np.where(longer, np.where(half, 0.2, 0.0), 0.0)
    valid = half | ~longer
    events, _ = _scan(RULE, t, f3, f3 - 0.01, f3 + 0.01, valid)
    assert [e["kind"] for e in events][:1] == ["raised"]
    k = np.flatnonzero(valid & (f3 > 0))[4319]  # the 12 h-th valid sample above zero
    assert events[0]["t_s"] == t[k] and events[0]["since_t_s"] == 10 * HOUR


def test_hysteresis_no_chatter_about_the_threshold():
    """An estimate that rises to the threshold and then wanders about it (+-0.02 around 0.06 on the lower
    bound, so it crosses 0.05 every few hours) raises once and never clears; with the clear level at the
    threshold and no clear time (no hysteresis) the same data chatter."""
    rng = np.random.default_rng(3)
    t = np.arange(int(20 * DAY / DT)) * DT
    wander = 0.02 * np.sin(2 * np.pi * t / (5 * HOUR)) + 0.003 * rng.standard_normal(t.size)
    f = np.where(t < 2 * DAY, 0.07 * t / (2 * DAY), 0.07) + np.where(t < 2 * DAY, 0.0, wander)
    lo, hi = f - 0.01, f + 0.01
    events, state = _scan(AlarmSpec(0.05, 0.025, 2 * HOUR, 2 * HOUR), t, f, lo, hi)
    assert [e["kind"] for e in events] == ["raised"] and state.active == 1
    chatter, _ = _scan(AlarmSpec(0.05, 0.0499, 600.0, 0.0), t, f, lo, hi)
    assert sum(e["kind"] == "raised" for e in chatter) > 10


def test_negative_faults_alarm_on_the_upper_bound_and_without_a_band_on_f_hat():
    t, f, lo, hi = _series(48, lambda t: -0.2 * np.minimum(t / (24 * HOUR), 1.0))
    events, state = _scan(RULE, t, f, lo, hi)
    assert [(e["kind"], e["sign"]) for e in events] == [("raised", -1)] and state.active == -1
    e = events[0]
    assert e["level"] == -0.05 and e["bound"] == pytest.approx(hi[t == e["t_s"]][0])
    first = t[np.argmax(hi < -0.05)]
    assert e["since_t_s"] == first and e["t_s"] == first + 12 * HOUR - DT
    # the upper bound, not f_hat: f_hat is beyond -0.05 a band's width (0.01) earlier
    assert t[np.argmax(f < -0.05)] < first
    nan = np.full(t.size, np.nan)
    events, _ = _scan(RULE, t, f, nan, nan)
    assert events[0]["since_t_s"] == t[np.argmax(f < -0.05)] and events[0]["bound"] < -0.05
    # a positive fault that turns negative: cleared first, then raised with the other sign
    t, f, lo, hi = _series(120, lambda t: np.where(t < 48 * HOUR, 0.2, -0.2))
    events, _ = _scan(RULE, t, f, lo, hi)
    assert [(e["kind"], e["sign"]) for e in events] == [("raised", 1), ("cleared", 1), ("raised", -1)]


def test_a_one_sided_fault_alarms_on_its_side_only():
    """A fault that can only be positive ([fault] direction = 'positive': a share lost): a negative excursion
    of f_hat raises nothing, the positive one after it does; a negative-only rule the other way round."""
    from dataclasses import replace

    t, f, lo, hi = _series(120, lambda t: np.where(t < 48 * HOUR, -0.2, 0.2))
    both, _ = _scan(RULE, t, f, lo, hi)
    assert [(e["kind"], e["sign"]) for e in both] == [("raised", -1), ("cleared", -1), ("raised", 1)]
    positive, state = _scan(replace(RULE, side=1), t, f, lo, hi)
    assert [(e["kind"], e["sign"]) for e in positive] == [("raised", 1)] and state.active == 1
    first = t[np.argmax(lo > 0.05)]  # no negative alarm to clear first: raised 12 h after the bound crossed
    assert positive[0]["since_t_s"] == first and positive[0]["t_s"] == first + 12 * HOUR - DT < both[2]["t_s"]
    negative, _ = _scan(replace(RULE, side=-1), t, f, lo, hi)
    assert [(e["kind"], e["sign"]) for e in negative] == [("raised", -1), ("cleared", -1)]
    with pytest.raises(ValueError, match="alarm side must be"):
        replace(RULE, side=2)
    assert AlarmSpec.from_dict({k: v for k, v in RULE.to_dict().items() if k != "side"}).side == 0  # older files


def test_pieces_give_the_events_and_state_of_one_scan():
    rng = np.random.default_rng(7)
    t = np.arange(int(30 * DAY / DT)) * DT
    f = 0.08 * np.sin(2 * np.pi * t / (6 * DAY)) + 0.002 * rng.standard_normal(t.size)
    lo, hi = f - 0.01, f + 0.01
    valid = rng.random(t.size) > 0.3
    rule = AlarmSpec(0.04, 0.01, 6 * HOUR, 3 * HOUR)
    whole, end = _scan(rule, t, f, lo, hi, valid)
    assert sum(e["kind"] == "raised" for e in whole) >= 4 and {e["sign"] for e in whole} == {1, -1}
    for seed in range(3):
        cuts = np.sort(np.random.default_rng(seed).choice(t.size, 40, replace=False))
        state, events = AlarmState(), []
        for a, b in zip([0, *cuts], [*cuts, t.size]):
            ev, state = _scan(rule, t[a:b], f[a:b], lo[a:b], hi[a:b], valid[a:b], state)
            events += ev
            state = AlarmState.from_dict(json.loads(json.dumps(state.to_dict())))  # as the state file keeps it
        assert events == whole
        assert state == end or state.to_dict() == end.to_dict()


def test_the_default_threshold_comes_from_the_band_and_bad_settings_are_refused():
    band = FaultBand(half_width=0.04, rms=0.01, quantile=0.0267, level=0.95, factor=1.5, drift_per_day=0.0,
                     n_samples=1000, duration_s=DAY, coverage=1.0)
    a = alarm_spec(band)
    assert (a.threshold, a.clear, a.persistence_s, a.clear_s, a.basis) == (0.04, 0.02, 12 * HOUR, 12 * HOUR,
                                                                           "band x 1")
    assert alarm_spec(None) is None and alarm_spec(None, threshold=0.1).clear == 0.05
    assert a.f_hat_level(band.half_width) == pytest.approx(0.08)
    # f_hat reaches 0.07 short of its limit: the default would need 0.08, so no alarm is armed (one nearer the
    # band is raised by the model's own error); a given threshold is the user's, however near
    from incipient.monitor.alarms import default_out_of_reach

    assert alarm_spec(band, reach=0.07) is None and default_out_of_reach(band, 0.07)
    assert alarm_spec(band, clear=0.02, reach=0.07) is None and alarm_spec(band, reach=0.03) is None
    assert alarm_spec(band, reach=0.2).threshold == 0.04 and not default_out_of_reach(band, 0.2)  # reachable
    assert alarm_spec(band, reach=0.08).threshold == 0.04  # exactly at the reach: armed
    assert alarm_spec(band, threshold=0.006, reach=0.07).threshold == 0.006  # a given threshold is the user's
    assert not default_out_of_reach(None, 0.07) and not default_out_of_reach(band, None)
    with pytest.raises(ValueError, match="threshold"):
        AlarmSpec(-1.0, 0.0)
    with pytest.raises(ValueError, match="clear level"):
        AlarmSpec(0.1, 0.1)
    with pytest.raises(ValueError, match="persistence_s"):
        AlarmSpec(0.1, 0.05, persistence_s=-1.0)
    assert not math.isnan(AlarmState.from_dict({"pending_since_t_s": 5.0}).pending_since_t_s)


# ---------------------------------------------------------------- a unit: events saved with the state
@pytest.fixture(scope="module")
def hammerstein_unit(tmp_path_factory):
    """An identified FRM of the Hammerstein plant and 8 days of a drifting actuator offset (0.04 per 6 days;
    f_hat crosses 0.02 on day 4), one file a day."""
    from incipient import HammersteinPlant, Ramp, actuator_fault
    from incipient.experiments.identification import excitation_record
    from incipient.io import load_config

    tmp = tmp_path_factory.mktemp("alarm-unit")
    cfg = load_config(EXAMPLES / "hammerstein_model.toml")
    model = cfg.model().fit(excitation_record(HammersteinPlant(), 50_000, seed=1))
    model_path = model.save(tmp / "hamm.npz", extra={"config": cfg.raw})
    r = HammersteinPlant().simulate(8 * DAY, 0.3, dt_s=10.0, fault=actuator_fault(Ramp(0.04 / (6 * DAY))))
    df = pd.DataFrame({"t_s": r.t_s + 10.0, "u": r.u, "y": r.y, "fault": r.fault})
    files = []
    for k in range(8):
        p = tmp / f"day{k:02d}.parquet"
        df.iloc[k * 8640 : (k + 1) * 8640].to_parquet(p)
        files.append(p)
    return tmp, model_path, df, files


def test_a_units_alarm_events_are_saved_with_its_state_and_shown(hammerstein_unit, tmp_path):
    from incipient.monitor import FaultMonitor
    from incipient.monitor.store import load_unit, read_events, write_events
    from incipient.monitor.unit import spec_from_model_file

    _, model_path, df, files = hammerstein_unit
    unit = tmp_path / "u.state"
    r = _cli("monitor", "start", "--model", model_path, "--out", unit, "--alarm-threshold", "0.02",
             "--alarm-persistence-h", "6")
    assert "beyond +-0.02 for 6 valid h" in r.stdout
    assert "raised when f̂ itself (the unit has no band) stays beyond" in r.stdout  # what it compares, said right
    for f in files:
        _cli("monitor", "update", unit, "--data", f)
    spec = spec_from_model_file(model_path, None, alarm={"threshold": 0.02, "persistence_s": 6 * HOUR})
    mon = FaultMonitor(spec)
    whole, end = mon.update(df, mon.start())
    assert [e["kind"] for e in whole.alarms] == ["raised"]
    stored = load_unit(unit)
    assert stored.spec.alarm == spec.alarm and stored.state.alarm == end.alarm and end.alarm.active == 1
    events = read_events(unit, stored.parts)
    assert len(events) == 1 and events["part"].iloc[0] == 1 + int(whole.alarms[0]["t_s"] // DAY)
    for c in ("t_s", "kind", "sign", "bound", "level", "since_t_s"):
        assert events[c].iloc[0] == whole.alarms[0][c], c
    s = json.loads(_cli("monitor", "show", unit, "--json").stdout)
    assert s["alarm"]["active"] == 1 and s["alarm"]["raised_at_t_s"] == whole.alarms[0]["t_s"]
    assert s["alarm"]["events"] == [whole.alarms[0]]
    text = _cli("monitor", "show", unit).stdout
    assert "ACTIVE (positive fault)" in text and "raised" in text
    # what the fleet summary says of the unit: active, and the raises so far (cleared ones would count too)
    from incipient.fleet.tasks import _standing

    active, _, raised, _, sentence = _standing(unit)
    assert active is True and raised == 1 and sentence is not None
    # the forecast toward the alarm's level, from the history's last 28 days: that of the whole run's estimates
    from incipient.monitor.forecast import unit_forecast

    fc = unit_forecast(spec, whole.t_s, whole.f_hat, whole.valid)
    assert s["forecast"] == json.loads(json.dumps(fc.to_dict())) and fc.sentence() in text
    # rows a killed update left (a part above the state's count) are not the unit's, and the next update drops them
    write_events(unit, stored.parts, [{**whole.alarms[0], "kind": "cleared"}], stored.parts + 1)
    assert len(read_events(unit, stored.parts)) == 1 and len(read_events(unit)) == 2
    write_events(unit, stored.parts, [], stored.parts + 1)
    assert len(read_events(unit)) == 1


def test_a_unit_without_a_band_or_threshold_has_no_alarm(hammerstein_unit, tmp_path):
    _, model_path, _, files = hammerstein_unit
    unit = tmp_path / "u.state"
    r = _cli("monitor", "start", "--model", model_path, "--out", unit)
    assert "alarm: none" in r.stdout
    _cli("monitor", "update", unit, "--data", files[0])
    s = json.loads(_cli("monitor", "show", unit, "--json").stdout)
    assert s["alarm"] is None
    r = _cli("monitor", "start", "--model", model_path, "--out", tmp_path / "v.state", "--alarm-threshold", "0.02",
             "--alarm-clear", "0.03", check=False)
    assert r.returncode == 1 and "clear level" in r.stderr and not (tmp_path / "v.state").exists()


def test_monitor_show_says_what_an_alarm_not_yet_active_needs(capsys):
    """Outside the band is not yet an alarm: the line says at what f_hat the rule raises it."""
    from incipient.cli import _echo_alarm

    rule = {"threshold": 0.13, "clear": 0.065, "persistence_s": 12 * HOUR, "clear_s": 12 * HOUR, "basis": "band x 1"}
    _echo_alarm({"active": 0, "pending_s": 0, "rule": rule, "events": []}, None, 0.13)
    out = capsys.readouterr().out
    assert "alarm             not active (raised once f_hat stays beyond +-0.26)" in out
    assert "rule            raised when the band's bound nearest zero stays beyond" in out
    _echo_alarm({"active": 1, "raised_at_t_s": DAY, "pending_s": 0, "rule": rule, "events": []}, None, 0.13)
    out = capsys.readouterr().out
    assert "ACTIVE (positive fault) since day 1.00" in out and "raised once" not in out
    _echo_alarm(None, None, 0.13)  # a band, but the default alarm out of reach: none armed, and why
    assert ("alarm             none armed (the default threshold needs f_hat beyond what it can reach short of its "
            "limit: give --alarm-threshold at monitor start)\n") in capsys.readouterr().out
    _echo_alarm(None)
    assert "alarm             none configured\n" in capsys.readouterr().out
    from incipient.cli import _no_alarm_text

    assert _no_alarm_text(None) == "none (the model has no band: give --alarm-threshold)"
    assert _no_alarm_text(object()).endswith("short of its limit: give --alarm-threshold to watch anyway)")
    _echo_alarm({"active": 0, "pending_s": 0, "rule": rule, "events": []})  # no band: the rule's line alone
    out = capsys.readouterr().out
    assert "alarm             not active\n" in out and "raised when f̂ itself (the unit has no band)" in out


def test_a_forecast_past_its_limit_while_the_alarm_waits_says_why():
    """The default forecast's limit is the alarm's level: the daily mean can pass it before the band's bound has
    stayed past the threshold for the persistence time; 'already reached' next to 'no alarm' then says why."""
    from incipient.monitor.alarms import AlarmSpec, pending_text
    from incipient.monitor.forecast import Forecast

    rule = AlarmSpec(0.04, 0.02, 12 * 3600.0, 12 * 3600.0, "band x 1").to_dict()
    beyond = Forecast("beyond", 0.08, last_mean=0.085)
    text = pending_text({"rule": rule, "active": 0}, beyond)
    assert text.startswith("the alarm is not raised yet: it needs the band's bound past +-0.04 for 12 valid h")
    assert pending_text({"rule": rule, "active": 0}, beyond.to_dict(), "f_hat").endswith("f_hat has not stayed "
                                                                                        "there that long")
    assert pending_text({"rule": rule, "active": 1}, beyond) is None  # raised: nothing to explain
    assert pending_text({"rule": rule, "active": 0}, Forecast("no trend", 0.08)) is None
    assert pending_text(None, beyond) is None  # no rule: a limit given by hand
