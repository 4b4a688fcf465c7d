"""`incipient report`: one self-contained HTML page from a real unit (fitted, started and updated through the
command line), with its alarm events, forecast, coverage, model quality and settings; rendered in a real
headless browser, which must load it without console errors and show the figure."""

import base64
import json
import os
import re
import shutil
import subprocess
import time

import numpy as np
import pandas as pd
import pytest
from test_monitor_cli import EXAMPLES, _cli

DAY = 86_400.0


@pytest.fixture(scope="module")
def unit(tmp_path_factory):
    """A Hammerstein unit: an FRM fitted by `incipient fit` (held-out check and band, no refinement, to be
    quick) and 14 days of an actuator offset drifting 0.03 per 10 days, applied in two updates."""
    from incipient import HammersteinPlant, Ramp, actuator_fault
    from incipient.experiments.identification import excitation_record

    tmp = tmp_path_factory.mktemp("report-unit")
    plant = HammersteinPlant()
    rec = excitation_record(plant, 40_000, seed=1)
    pd.DataFrame({k: np.asarray(v) for k, v in rec.items()}).to_parquet(tmp / "train.parquet")
    _cli("fit", "--data", tmp / "train.parquet", "--config", EXAMPLES / "hammerstein_model.toml", "--out",
         tmp / "hamm.npz", "--no-refine")
    r = plant.simulate(14 * DAY, 0.3, dt_s=10.0, fault=actuator_fault(Ramp(0.03 / (10 * DAY))))
    df = pd.DataFrame({"t_s": r.t_s + 10.0, "u": r.u, "y": r.y, "fault": r.fault})
    half = len(df) // 2
    df.iloc[:half].to_parquet(tmp / "week1.parquet")
    df.iloc[half:].to_parquet(tmp / "week2.parquet")
    state = tmp / "ahu.state"
    _cli("monitor", "start", "--model", tmp / "hamm.npz", "--out", state)
    for f in ("week1", "week2"):
        _cli("monitor", "update", state, "--data", tmp / f"{f}.parquet")
    return tmp, state


def _img_src(html):
    return re.search(r'<img[^>]*src="([^"]+)"', html).group(1)


def test_the_report_from_a_real_unit_shows_its_events_forecast_and_checks(unit, tmp_path):
    from incipient.monitor.store import load_unit

    _, state = unit
    out = tmp_path / "report.html"
    r = _cli("report", state, "--out", out, "--limit", "0.05")
    assert f"report: {out}" in r.stdout
    html = out.read_text()
    show = json.loads(_cli("monitor", "show", state, "--json").stdout)
    events = show["alarm"]["events"]
    assert [e["kind"] for e in events] == ["raised"] and show["alarm"]["active"] == 1
    # the alarm card, and one table row per event at its time
    assert "ACTIVE: positive fault" in html
    rows = re.findall(r"<tr><td>(raised|cleared)</td><td>day ([0-9.]+)</td>", html)
    assert rows == [(e["kind"], f"{e['t_s'] / DAY:.2f}") for e in events]
    # the forecast: f_hat rises about 0.003 a day to 0.04 on day 14, so the limit 0.05 lies days ahead
    m = re.search(r"limit 0.05 expected in ([\d.]+) days \(95 %: ([\d.]+)–([\d.]+)\)", html)
    assert m, re.findall(r"limit 0.05[^<]*", html)
    days, lo, hi = (float(g) for g in m.groups())
    assert lo <= days <= hi and 0 < days < 30
    assert m.group(0) in r.stdout
    # coverage, model quality (the fit's stored errors and band) and the settings
    u = load_unit(state)
    assert f"{u.state.n_samples:,}" in html
    trust = u.spec.model.saved_extra_["trust"]
    assert f"{trust['errors']['arx']['free_run']:.4g}" in html and "linear ARX yardstick" in html
    assert f"±{trust['band']['half_width']:.4g}" in html
    parts = trust["band"]["part_quantiles"]
    assert len(parts) == 4 and "pooled over 4 parts of the training record" in html
    assert ", ".join(f"{x:.3g}" for x in parts) in html
    # what the fit warned of (a band from 4.6 days of valid estimates) is kept with the model and shown
    from markupsafe import escape

    assert any("calibrated on only" in w for w in trust["warnings"]), trust["warnings"]
    assert "what the fit warned of" in html and all(str(escape(w)) in html for w in trust["warnings"])
    assert f"threshold ±{u.spec.alarm.threshold:.4g} (band x 1)" in html
    assert "1/(3600s+1)^2" in html and "none (fault estimation only)" in html
    # without --limit: the alarm's level, reached already
    r = _cli("report", state, "--out", tmp_path / "default.html")
    assert "already reached" in r.stdout


def test_a_negative_fault_alarms_and_forecasts_on_its_side(unit, tmp_path):
    """The same model on an offset drifting the other way (-0.03 per 10 days): the alarm is raised with the
    sign -1 on the band's upper bound, and the forecast runs to a negative limit."""
    from incipient import HammersteinPlant, Ramp, actuator_fault
    from incipient.monitor.unit import start_unit, update_unit, spec_from_model_file
    from incipient.report import build_unit_report

    tmp, _ = unit
    r = HammersteinPlant().simulate(12 * DAY, 0.5, dt_s=10.0, fault=actuator_fault(Ramp(-0.03 / (10 * DAY))))
    pd.DataFrame({"t_s": r.t_s + 10.0, "u": r.u, "y": r.y, "fault": r.fault}).to_parquet(tmp_path / "d.parquet")
    state = start_unit(spec_from_model_file(tmp / "hamm.npz"), tmp_path / "neg.state")
    update_unit(state, tmp_path / "d.parquet")
    rep = build_unit_report(state, limit=-0.05)
    assert [(e["kind"], e["sign"]) for e in rep.events] == [("raised", -1)]
    e = rep.events[0]
    assert e["bound"] < e["level"] == -rep.alarm["rule"]["threshold"]
    assert rep.forecast.status == "crossing" and rep.forecast.slope_per_day < 0 and rep.forecast.days > 0
    html = rep.save(tmp_path / "neg.html").read_text()
    assert "ACTIVE: negative fault" in html and "limit -0.05 expected in" in html


def test_the_report_is_self_contained(unit, tmp_path):
    _, state = unit
    out = tmp_path / "report.html"
    _cli("report", state, "--out", out)
    html = out.read_text()
    assert not re.search(r'(src|href)\s*=\s*"(https?:)?//', html, flags=re.I)
    assert "<link" not in html and "<script" not in html and "@import" not in html and "url(" not in html
    src = _img_src(html)
    assert src.startswith("data:image/png;base64,")
    png = base64.b64decode(src.split(",", 1)[1])
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert not list(tmp_path.glob(".*tmp-*"))


def test_report_errors_write_nothing(unit, tmp_path):
    tmp, state = unit
    r = _cli("report", state, "--out", tmp_path / "r.txt", check=False)
    assert r.returncode == 2 and "must end in .html" in r.stderr
    r = _cli("report", state, "--out", tmp_path / "r.html", "--limit", "0", check=False)
    assert r.returncode == 2 and "--limit" in r.stderr
    r = _cli("report", state, "--out", tmp_path / "nowhere" / "r.html", check=False)
    assert r.returncode == 2 and "does not exist" in r.stderr
    empty = tmp_path / "empty.state"
    _cli("monitor", "start", "--model", tmp / "hamm.npz", "--out", empty)
    r = _cli("report", empty, "--out", tmp_path / "r.html", check=False)
    assert r.returncode == 1 and "no history yet" in r.stderr
    r = _cli("report", tmp_path / "nope.state", "--out", tmp_path / "r.html", check=False)
    assert r.returncode == 1 and "no such unit state file" in r.stderr
    assert not (tmp_path / "r.html").exists() and not list(tmp_path.glob(".*tmp-*"))


# ---------------------------------------------------------------- in a real browser
def _chromium():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed: .ci/run installs it (apt-get install chromium); the browser "
                        "test must run in CI")
        pytest.skip("chromium is not installed (apt-get install chromium); in CI this is a failure")
    return exe


def _screenshot(exe, page, png, profile):
    """Render ``page`` at 1200 x 2000 into ``png``; returns chromium's log (stderr)."""
    r = subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
                        f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", f"--screenshot={png}",
                        "--window-size=1200,2000", page.as_uri()], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and png.exists(), r.stderr[-2000:]
    return r.stderr


def test_the_report_renders_in_a_headless_browser(unit, tmp_path):
    """The page loads without a console message, and the figure's area holds a picture: against the same
    page with a blank image in its place, the pixels that differ fill most of the figure's box, and a good
    share of them are not white."""
    import io

    from matplotlib.image import imread, imsave

    exe = _chromium()
    _, state = unit
    page = tmp_path / "report.html"
    _cli("report", state, "--out", page)
    html = page.read_text()
    white = io.BytesIO()
    imsave(white, np.ones((1, 1, 3)), format="png")
    blank = tmp_path / "blank.html"
    blank.write_text(html.replace(_img_src(html), "data:image/png;base64," + base64.b64encode(white.getvalue()).decode()))
    t0 = time.perf_counter()
    log = _screenshot(exe, page, tmp_path / "page.png", tmp_path / "profile-a")
    seconds = time.perf_counter() - t0
    _screenshot(exe, blank, tmp_path / "blank.png", tmp_path / "profile-b")
    console = [line for line in log.splitlines() if ":CONSOLE" in line or "Uncaught" in line]
    assert console == [], console
    shot, ref = imread(tmp_path / "page.png")[..., :3], imread(tmp_path / "blank.png")[..., :3]
    assert shot.shape == ref.shape == (2000, 1200, 3)
    differ = np.abs(shot - ref).max(axis=2) > 0.02
    rows, cols = np.flatnonzero(differ.any(axis=1)), np.flatnonzero(differ.any(axis=0))
    assert rows.size and cols.size, "the figure changed nothing on the page"
    box = shot[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
    height, width = box.shape[:2]
    # the figure is drawn 1100 x 682 CSS pixels (the page at scale 1): its box must be about that
    assert width >= 0.9 * 1100 and height >= 0.9 * 682, (width, height)
    assert rows[0] < 600, "the figure should sit near the top of the page"
    not_white = (box < 0.94).any(axis=2).mean()
    assert not_white > 0.10, not_white
    blank_box = ref[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
    assert (blank_box < 0.94).any(axis=2).mean() < 0.02
    print(f"chromium rendered the report in {seconds:.2f} s")


def test_a_named_gain_fault_is_shown_in_the_users_terms(unit):
    """A gain fault named in the configuration ([fault] kind = "gain", label) reads in percent under its
    name on the page, beside f_hat as a fraction."""
    import dataclasses

    from incipient.faults import FaultTerms
    from incipient.report.unit import build_unit_report, render_html

    _, state = unit
    report = build_unit_report(state)
    assert report.in_user_terms(report.headline["f_hat"]) is None  # the example names nothing
    named = dataclasses.replace(report, terms=FaultTerms("gain", "valve capacity loss"), fault_unit="fraction")
    f = named.headline["f_hat"]
    html = render_html(named)
    assert f"valve capacity loss {100 * f:.1f} %" in html and "fraction" in html


def test_the_fleet_summary_carries_the_alarm_and_the_forecast(unit, tmp_path):
    """A fleet unit's outcome carries its alarm (active or not; null without a rule) and the forecast toward
    the alarm's level, the same as the unit's report computes from its whole history; the summary table
    has them."""
    from incipient import HammersteinPlant, Ramp, actuator_fault
    from incipient.fleet.summary import FleetResult
    from incipient.fleet.tasks import UnitOutcome, _standing
    from incipient.monitor.unit import spec_from_model_file, start_unit, update_unit
    from incipient.report import build_unit_report

    tmp, state = unit
    active, unarmed, raised, days, sentence = _standing(state)
    rep = build_unit_report(state)
    assert unarmed is False  # a rule
    assert active == bool(rep.alarm["active"]) and sentence == rep.forecast.sentence()
    assert raised == sum(e["kind"] == "raised" for e in rep.events)
    assert (days is None) == (rep.forecast.status != "crossing")
    r = HammersteinPlant().simulate(12 * DAY, 0.5, dt_s=10.0, fault=actuator_fault(Ramp(-0.03 / (10 * DAY))))
    pd.DataFrame({"t_s": r.t_s + 10.0, "u": r.u, "y": r.y, "fault": r.fault}).to_parquet(tmp_path / "d.parquet")
    neg = start_unit(spec_from_model_file(tmp / "hamm.npz"), tmp_path / "neg.state")
    update_unit(neg, tmp_path / "d.parquet")
    active, unarmed, raised, days, sentence = _standing(neg)
    assert active is True and raised >= 1 and sentence.startswith("limit -")
    rows = [UnitOutcome("neg", "updated", f_hat=-0.03, alarm=active, forecast_days=days, forecast=sentence),
            UnitOutcome("quiet", "updated", f_hat=0.0)]
    df = FleetResult(rows, {}).to_dataframe()
    assert df.set_index("unit").loc["neg", "alarm"] == True  # noqa: E712 (a pandas boolean)
    assert df.set_index("unit")["alarm"].isna().loc["quiet"] and df.set_index("unit").loc["neg", "forecast"] == sentence


def test_the_band_is_dropped_when_the_estimator_or_its_channel_changes(unit):
    """The band is the spurious f_hat of the fitted estimator: a unit started with other filters, another
    fault kind or channel carries none (with a warning), and its alarm then needs a threshold; the fitted
    settings restated keep it."""
    import warnings

    from incipient.monitor.unit import spec_from_model_file

    tmp, _ = unit
    model = tmp / "hamm.npz"
    assert spec_from_model_file(model).trust.band is not None
    fitted_fef = spec_from_model_file(model).estimator.to_dict()["fef"]
    assert spec_from_model_file(model, overrides={"c1": spec_from_model_file(model).estimator.c1}).trust.band \
        is not None
    for change in ({"fef_tau_s": 7200.0}, {"fault_kind": "gain", "injection_gain": 0.1}):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            spec = spec_from_model_file(model, overrides=change)
        assert spec.trust.band is None and spec.alarm is None, change
        said = "calibrated for other estimator settings" if "fef_tau_s" in change else \
            "not the one fitted ('u', offset)"  # another kind: an unchecked channel, said as such
        assert any(said in str(w.message) for w in caught), [str(w.message) for w in caught]
    assert fitted_fef["den"] != [7200.0 ** 2, 2 * 7200.0, 1.0]  # the fitted FEF was another one


def test_a_time_zone_for_a_unit_of_plain_tables_is_refused(unit):
    """A unit's --time-zone / manifest reading table over a model that reads plain tables (t_s seconds): an
    error saying so, not a silent switch to the trend-log reader and its gap rule."""
    from incipient.monitor.unit import spec_from_model_file

    tmp, _ = unit
    with pytest.raises(ValueError, match=r"reads plain tables .* \(time_zone\) has nothing to apply to"):
        spec_from_model_file(tmp / "hamm.npz", reading={"time_zone": "America/Chicago"})
    assert spec_from_model_file(tmp / "hamm.npz", reading={"time_zone": None}).config.get("reading") is None


def test_an_alarm_out_of_reach_is_said_at_start_and_in_the_forecast(unit):
    """A threshold f_hat cannot reach with the estimator's settings: monitor start warns that the alarm can
    never be raised, and the forecast says 'out of reach' instead of giving days."""
    import warnings

    from incipient.monitor.forecast import unit_forecast
    from incipient.monitor.unit import spec_from_model_file
    from incipient.trust.saturation import reachable_range

    tmp, _ = unit
    reach = reachable_range(spec_from_model_file(tmp / "hamm.npz").estimator)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec = spec_from_model_file(tmp / "hamm.npz", alarm={"threshold": 2 * reach[1]})
    assert any("can never be raised" in str(w.message) for w in caught)
    with warnings.catch_warnings(record=True) as caught:  # where no alarm is watched (estimate): no such word
        warnings.simplefilter("always")
        spec_from_model_file(tmp / "hamm.npz", alarm={"threshold": 2 * reach[1]}, warn_alarm=False)
    assert not any("can never be raised" in str(w.message) for w in caught)
    t = np.arange(20 * 8640) * 10.0
    fc = unit_forecast(spec, t, 1e-3 * t / DAY, np.ones(t.size, bool))
    assert fc.status == "out of reach" and "out of reach" in fc.sentence() and not fc.has_number


def test_an_alarm_only_the_limit_could_raise_is_said_at_start(unit):
    """An alarm level inside f_hat's range but within its at-limit zone: f_hat there is the estimator's limit,
    not a fault's size, so monitor start says the alarm can never be raised (the edge the report uses)."""
    import warnings

    from incipient.monitor.unit import alarm_reach, spec_from_model_file
    from incipient.trust.saturation import reachable_range

    tmp, _ = unit
    spec = spec_from_model_file(tmp / "hamm.npz")
    lo, hi = reachable_range(spec.estimator)
    reach = alarm_reach(spec.estimator)
    hw = spec.trust.band.half_width if spec.trust is not None and spec.trust.band is not None else 0.0
    edge = max(hi, -lo)
    assert reach < edge
    for level, said in (((reach + edge) / 2, True), (0.9 * reach, False)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            spec_from_model_file(tmp / "hamm.npz", alarm={"threshold": level - hw})
        assert any("can never be raised" in str(w.message) for w in caught) is said, level


def test_saving_a_units_state_without_its_history_parts_is_refused(unit, tmp_path):
    """A unit updated by `monitor update` has history parts; save_unit without parts= would cut them off
    (the report would say the unit has no history, the next update would overwrite part 1)."""
    import shutil

    from incipient.monitor.store import history_dir, load_unit, save_unit

    _, state = unit
    copy = tmp_path / "copy.state"
    shutil.copy(state, copy)
    shutil.copytree(history_dir(state), history_dir(copy))
    u = load_unit(copy)
    assert u.parts >= 1
    before = copy.read_bytes()
    with pytest.raises(ValueError, match=rf"copy.state holds a unit with {u.parts} history part\(s\).*parts="):
        save_unit(copy, u.spec, u.state)
    assert copy.read_bytes() == before  # nothing written
    save_unit(copy, u.spec, u.state, parts=u.parts)
    assert load_unit(copy).parts == u.parts
    save_unit(tmp_path / "new.state", u.spec, u.state)  # a new file: no parts to cut off
    assert load_unit(tmp_path / "new.state").parts == 0
    copy.write_bytes(b"not a unit file")  # unreadable: its history directory's parts still count
    with pytest.raises(ValueError, match=rf"cannot be read as a unit file.*holds {u.parts} history part"):
        save_unit(copy, u.spec, u.state)
    assert copy.read_bytes() == b"not a unit file"
    copy.write_bytes(b"")  # an empty file (np.load: EOFError) too
    with pytest.raises(ValueError, match=r"cannot be read as a unit file"):
        save_unit(copy, u.spec, u.state)


def test_a_trend_log_units_report_counts_its_own_local_days_and_shows_local_times():
    """A unit whose logs are stamped in America/Chicago: 8 local days around the end of daylight saving
    time (3 Nov 2024, a 25-hour day), valid all the time: 8 days, each fully valid; times in CDT/CST."""
    import pandas as pd

    from incipient.report.unit import UnitReport

    start = pd.Timestamp("2024-10-30 00:00", tz="America/Chicago").timestamp()
    end = pd.Timestamp("2024-11-07 00:00", tz="America/Chicago").timestamp()
    t = np.arange(start, end, 300.0)
    z = np.zeros(t.size)
    args = dict(unit="u", path="u.state", t_s=t, f_hat=z, f_hat_lo=z, f_hat_hi=z, valid=np.ones(t.size, bool),
                fault=None, summary={"spec": {"sample_time_s": 300.0}}, headline={}, forecast=None, quality=None,
                settings=[])
    local = UnitReport(**args, time_zone="America/Chicago")
    days, frac = local.daily_valid
    assert days.size == 8 and np.allclose(frac, 1.0)  # the 25-hour day is one day, whole
    assert local.when(start) == "2024-10-30 00:00 CDT" and local.when(end - 300) == "2024-11-06 23:55 CST"
    assert local.time_origin_s == start and local.time_label == "days since 2024-10-30 (America/Chicago)"
    utc = UnitReport(**args)  # the same times counted in UTC days: 9 of them, the first and last in part
    days, frac = utc.daily_valid
    assert days.size == 9 and frac[0] < 1 and frac[-1] < 1
    assert utc.when(start) == "2024-10-30 05:00 UTC"


def test_the_report_says_the_smallest_fault_it_can_tell_and_what_the_alarm_needs(unit, tmp_path):
    from incipient.report import build_unit_report

    _, state = unit
    rep = build_unit_report(state)
    hw = rep.summary["spec"]["trust"]["band"]["half_width"]
    z = rep.sizes
    assert z["smallest"] == hw and z["alarm"] == pytest.approx(rep.alarm["rule"]["threshold"] + hw)
    html = rep.save(tmp_path / "r.html").read_text()
    assert f"smallest fault told from none: ±{hw:.4g}" in html and f"the alarm needs f̂ beyond ±{z['alarm']:.4g}" in html


def test_the_report_names_a_refitted_model_and_an_alarm_out_of_reach():
    from types import SimpleNamespace

    from incipient.report.unit import UnitReport, _quality

    spec = SimpleNamespace(trust=SimpleNamespace(band=object()), model=SimpleNamespace(n_rules=12), output="y")
    err = {"one_step": 0.1, "free_run": 0.2}
    trust = {"errors": {"model": err, "least_squares": err, "arx": err}, "rows": {"train": 100, "validation": 25,
                                                                                  "segments": 1}}
    assert not _quality(trust, spec)["refit_whole"]  # a model file from before the option
    assert _quality(trust, spec)["errors"][0]["label"].startswith("the model in use")
    q = _quality({**trust, "refit_whole": True}, spec)
    assert q["refit_whole"] and q["errors"][0]["label"].startswith("the model fitted without the held-out part")
    t = np.arange(3.0)
    z = np.zeros(3)

    def report(threshold):
        summary = {"spec": {"sample_time_s": 1.0, "trust": {"band": {"half_width": 0.1}, "reachable": [-0.3, 0.3]}},
                   "alarm": {"rule": {"threshold": threshold, "clear": threshold / 2, "persistence_s": 43200.0,
                                      "clear_s": 43200.0, "basis": "given"}}}
        return UnitReport("u", "u.state", t, z, z, z, np.ones(3, bool), None, summary, {}, None, None, [])

    assert report(0.1).sizes["alarm_reachable"]  # 0.2 < 0.27, short of the at-limit zone
    assert not report(0.2).sizes["alarm_reachable"]  # 0.3: only at the limit


def test_monitor_overrides_that_undo_the_fit_time_channel_check_are_said(unit):
    """An injection gain of the other sign than the fitted one is refused (the fit checked the channel with it;
    with the other no sample is valid); another fault channel than the fitted one is warned about as one named
    at start: not checked, no band."""
    import warnings

    from incipient.monitor.unit import spec_from_model_file

    tmp, _ = unit
    base = spec_from_model_file(tmp / "hamm.npz")
    g = base.estimator.injection_gain
    with pytest.raises(ValueError, match=r"injection_gain .* has the opposite sign of the one the model was fitted"):
        spec_from_model_file(tmp / "hamm.npz", overrides={"injection_gain": -g})
    with pytest.warns(UserWarning, match="band stored with the model was calibrated for other estimator settings"):
        assert spec_from_model_file(tmp / "hamm.npz", overrides={"injection_gain": 2 * g}).estimator.injection_gain == 2 * g
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec = spec_from_model_file(tmp / "hamm.npz", overrides={"fault_column": "output"})
    said = [str(w.message) for w in caught if "was named at monitor start" in str(w.message)]
    assert said and "not the one fitted ('u', offset)" in said[0], [str(w.message) for w in caught]
    assert spec.trust is not None and spec.trust.band is None and spec.trust.rule.channel == "output"


def test_a_forecasts_default_limit_takes_its_side_from_the_last_week(unit):
    """Three weeks with f_hat at the estimator's lower limit, valid (the window's mean is negative), then ten
    days rising from 0 to 60 % of the alarm's level: the default limit is the positive alarm level, the side
    of the last week, not of the window's mean.  Where such weeks come from a model run off in free run they
    are not valid (test_trust), and then the trend is the rise alone."""
    from incipient.monitor.forecast import unit_forecast
    from incipient.monitor.unit import spec_from_model_file
    from incipient.trust.saturation import reachable_range

    tmp, _ = unit
    spec = spec_from_model_file(tmp / "hamm.npz")
    lo, hi = reachable_range(spec.estimator)
    dt = spec.sample_time_s
    t = np.arange(int(31 * DAY / dt)) * dt
    rise = t >= 21 * DAY
    level = spec.alarm.f_hat_level(spec.trust.band.half_width)
    assert 0 < level < hi and lo < -level
    rate = 0.06 * level
    f = np.where(rise, rate * (t - 21 * DAY) / DAY, lo)
    fc = unit_forecast(spec, t, f, np.ones(t.size, bool))
    assert fc.limit == pytest.approx(level) and fc.n_days == 28, fc
    fc = unit_forecast(spec, t, f, rise)  # the pinned weeks not valid: the rise alone
    assert fc.limit == pytest.approx(level) and fc.n_days == 10, fc
    assert fc.status == "crossing" and fc.slope_per_day == pytest.approx(rate, rel=0.05), fc

def test_monitor_update_and_show_say_when_f_hat_sits_at_its_limit(unit, tmp_path):
    """With an injection gain so small that f_hat's reach is a tenth of the fault, the estimate sits at its
    limit: each update says for what share of its valid time, and monitor show says the f_hat it gives is
    the estimator's limit (before, both printed the number alone)."""
    from incipient.monitor.unit import spec_from_model_file
    from incipient.trust.saturation import reachable_range

    tmp, _ = unit
    base = spec_from_model_file(tmp / "hamm.npz").estimator
    g = base.injection_gain * 0.004 / reachable_range(base)[1]
    state = tmp_path / "small.state"
    _cli("monitor", "start", "--model", tmp / "hamm.npz", "--out", state, "--injection-gain", g)
    out = ""
    for f in ("week1", "week2"):
        out += _cli("monitor", "update", state, "--data", tmp / f"{f}.parquet").stdout
    m = re.findall(r"WARNING: f_hat sat at the edge of its reachable range \[.*\] for ([\d.]+) % of this update's "
                   r"valid time", out)
    assert len(m) == 2 and float(m[1]) > 50, out
    shown = _cli("monitor", "show", state).stdout
    assert "WARNING: f_hat is at the edge of its reachable range" in shown, shown
    plain = _cli("monitor", "show", unit[1]).stdout
    assert "at the edge" not in plain
    # with a bias map the limit is the estimator's own f_hat's, which the lines name (the f_hat reported, less
    # the map's correction, can sit well inside the range)
    from types import SimpleNamespace

    from incipient.cli import _own

    assert _own(SimpleNamespace(trust=SimpleNamespace(bias_map=object()))).startswith("the estimator's own f_hat")
    assert _own(SimpleNamespace(trust=SimpleNamespace(bias_map=None))) == "f_hat" == _own(SimpleNamespace(trust=None))


def test_a_figures_time_axis_counts_from_the_units_local_midnight():
    """monitor plot and estimate's picture count dated times from the first sample's local midnight where the
    unit names a zone (a first sample at 00:00 CDT is 0.0 days, not 0.21 days since 00:00 UTC)."""
    import datetime as dt

    from incipient.units import time_axis

    t0 = dt.datetime(2025, 10, 27, 5, 0, tzinfo=dt.timezone.utc).timestamp()  # 00:00 CDT
    origin, since = time_axis(t0, "America/Chicago")
    assert origin == t0 and since == " since 2025-10-27 00:00 CDT"
    origin, since = time_axis(t0)
    assert (t0 - origin) / 3600 == 5.0 and since == " since 2025-10-27 00:00 UTC"
    assert time_axis(3600.0, "America/Chicago") == (0.0, "")  # a simulated record's seconds: no date


def test_a_share_short_of_all_is_never_written_as_all():
    """48.81 of 49 valid days is 99.6 %, not 100 %; a share above none is not 0 %."""
    from incipient.report.unit import _pct

    assert [_pct(v) for v in (1.0, 48.81 / 49, 0.99996, 0.0, 0.0004, 0.954, None)] == \
        ["100 %", "99.6 %", ">99.9 %", "0 %", "<0.1 %", "95 %", "–"]


def test_messages_give_a_trend_log_units_local_time_first():
    from incipient.units import time_text

    assert time_text(1763618400, "America/Chicago") == "2025-11-20 00:00:00 CST (2025-11-20 06:00:00 UTC, 1763618400 s)"
    assert time_text(1763618400) == "2025-11-20 06:00:00 UTC (1763618400 s)"
    assert time_text(5356800.0) == "5356800 s (day 62.00)"  # a record's own seconds, as `monitor show` says them


def test_a_fault_of_one_direction_alarms_and_forecasts_on_that_side(unit, tmp_path):
    """[fault] direction = 'negative' (or 'positive'): the unit's alarm rule is one-sided and the default
    forecast limit lies on that side whatever the recent estimates' sign; a direction that is none of the
    three is refused by the configuration's check."""
    import copy

    from incipient.io.schema import ConfigError, validate_config
    from incipient.models import FuzzyRelationalModel
    from incipient.monitor.forecast import unit_forecast
    from incipient.monitor.unit import spec_from_model_file

    tmp, _ = unit
    model = FuzzyRelationalModel.load(tmp / "hamm.npz")
    assert spec_from_model_file(tmp / "hamm.npz").alarm.side == 0
    extra = copy.deepcopy(model.saved_extra_)
    extra["config"]["fault"]["direction"] = "negative"
    model.save(tmp_path / "neg.npz", extra=extra)
    spec = spec_from_model_file(tmp_path / "neg.npz")
    assert spec.alarm.side == -1
    dt = spec.sample_time_s
    t = np.arange(int(10 * DAY / dt)) * dt
    fc = unit_forecast(spec, t, 0.001 * t / DAY, np.ones(t.size, bool))  # rising positive: still the negative side
    assert fc.limit == pytest.approx(-spec.alarm.f_hat_level(spec.trust.band.half_width))
    from incipient.cli import _alarm_rule_text

    text = _alarm_rule_text(spec.alarm, True)  # the rule as monitor start and show say it: its one side, no "+-"
    assert f"beyond -{spec.alarm.threshold:.4g} (a negative fault only)" in text
    assert spec.alarm.side_text == " (a negative fault only)" and spec_from_model_file(tmp / "hamm.npz").alarm.side_text == ""
    assert "+-" not in text.split("cleared")[0]
    assert spec_from_model_file(tmp / "hamm.npz").alarm.signed(0.25) == "+-0.25"
    bad = copy.deepcopy(extra["config"])
    bad["fault"]["direction"] = "up"
    with pytest.raises(ConfigError, match="direction"):
        validate_config(bad, "c.toml")


def test_a_file_whose_every_sample_lacks_a_value_is_a_gap_not_a_stop(unit, tmp_path):
    """A daily file whose every row lacks a value of a model column (a sensor dead all day) has nothing to
    estimate, but refusing it would stop the unit for good (a fleet tries it every run): it is counted as
    dropped rows, said, and the unit goes on after it, restarting after the gap.  A file without rows is
    still an error."""
    import warnings

    from incipient.monitor import MonitorWarning
    from incipient.monitor.store import load_unit
    from incipient.monitor.unit import spec_from_model_file, start_unit, update_unit

    tmp, _ = unit
    week1, week2 = pd.read_parquet(tmp / "week1.parquet"), pd.read_parquet(tmp / "week2.parquet")
    day = week2.iloc[:8640]
    dead = day.assign(u=np.nan)  # the input unread all day
    dead.to_parquet(tmp_path / "dead.parquet")
    week2.iloc[8640:].to_parquet(tmp_path / "after.parquet")
    state = start_unit(spec_from_model_file(tmp / "hamm.npz"), tmp_path / "u.state")
    update_unit(state, tmp / "week1.parquet")
    before = load_unit(state)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = update_unit(state, tmp_path / "dead.parquet")
    assert any(isinstance(w.message, MonitorWarning) and "every sample lacks a value of a model column: nothing "
               "estimated" in str(w.message) for w in caught)
    after = load_unit(state)
    assert s["update"]["rows"] == 0 and after.parts == before.parts == 1
    assert after.state.n_dropped == before.state.n_dropped + len(dead)
    assert after.state.n_samples == before.state.n_samples == len(week1)
    s = update_unit(state, tmp_path / "after.parquet")  # the day after: estimated, restarted after the gap
    assert s["update"]["rows"] == len(week2) - 8640 and len(s["update"]["restarts"]) == 1
    week2.iloc[:0].to_parquet(tmp_path / "empty.parquet")
    with pytest.raises(ValueError, match="has no rows to estimate"):
        update_unit(state, tmp_path / "empty.parquet")
