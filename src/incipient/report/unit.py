"""A unit's report for the people who look after the plant: what the estimate says, whether an alarm is up,
when a limit is expected, how much of the time the estimate could be trusted, how good the model is, and
the settings that produced it.  :func:`build_unit_report` gathers it from the unit's files into a
:class:`UnitReport`; :func:`render_html` turns that into one self-contained HTML page (figure inline as a
PNG, CSS inline, nothing fetched); :func:`write_unit_report` does both and writes the page atomically.
"""

import base64
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..monitor.forecast import DEFAULT_LEVEL, DEFAULT_WINDOW_DAYS
from ..units import DAY_S, EPOCH_FROM_S, format_time, local_day_index, local_days, time_origin

__all__ = ["UnitReport", "build_unit_report", "render_html", "write_unit_report", "EPOCH_FROM_S"]

#: times at or after this many seconds are read as seconds since 1970-01-01 UTC (data whose time column
#: held datetimes) and shown as dates; smaller ones as days from t = 0 (simulations)
#: history columns the report reads, with what a part written before a column existed reads as
_COLUMNS = {"t_s": None, "f_hat": None, "valid": True, "f_hat_lo": np.nan, "f_hat_hi": np.nan, "at_limit": False,
            "fault": np.nan}


@dataclass(frozen=True, eq=False)
class UnitReport:
    """Everything a unit's report shows.

    Attributes
    ----------
    unit : str
        The unit's name (its state file's stem); ``path`` the state file.
    t_s, f_hat, f_hat_lo, f_hat_hi, valid, fault : arrays
        The history (``fault`` None unless the data carried the truth).
    summary : dict
        :func:`~incipient.monitor.unit.unit_summary` of the unit (counts, spec, alarm with its events).
    headline : dict
        :func:`~incipient.monitor.result.trust_headline` over the history.
    forecast : Forecast or None
        The time until f̂ reaches the limit (None: no limit given and no alarm to take one from).
    quality : dict or None
        The fit's report stored with the model (errors, band, channel check), None for a model without.
    settings : list of (str, str)
        The settings that produced the estimates, as label and value.
    fault_unit : str
        The fault's unit from the model's configuration ("" when it does not say; "fraction" for a gain
        fault, whose headline is also given in percent).
    terms : FaultTerms or None
        How the configuration names the fault (:class:`~incipient.faults.FaultTerms`: kind, label, unit).
    """

    unit: str
    path: str
    t_s: np.ndarray
    f_hat: np.ndarray
    f_hat_lo: np.ndarray
    f_hat_hi: np.ndarray
    valid: np.ndarray
    fault: np.ndarray | None
    summary: dict
    headline: dict
    forecast: object
    quality: dict | None
    settings: list
    fault_unit: str = ""
    terms: object = None
    time_zone: str | None = None
    generated_at: str = field(default_factory=lambda: time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))

    @property
    def fault_label(self):
        """The fault's name ("fault" when the configuration does not name it)."""
        return "fault" if self.terms is None else self.terms.label

    def in_user_terms(self, value):
        """``value`` as the user states the fault ('valve capacity loss 9.8 %'), or None when the
        configuration does not name it."""
        if self.terms is None or not self.terms.named or value is None:
            return None
        return self.terms.format(value)

    @property
    def alarm(self):
        return self.summary.get("alarm")

    @property
    def alarm_compares(self):
        """What the alarm compares with its threshold, in words (:func:`~incipient.monitor.alarms.compared_text`)."""
        from ..monitor.alarms import compared_text

        return compared_text(bool(((self.summary.get("spec") or {}).get("trust") or {}).get("band")))

    @property
    def sizes(self):
        """What the unit can see: ``smallest`` (the band's half-width, the smallest fault told from none) and
        ``alarm`` (the |f̂| the alarm rule needs: its threshold plus the half-width; None without a rule),
        each with its text in the user's terms (``*_text``, None where the configuration does not name the
        fault), and ``alarm_reachable`` (False when f̂ cannot reach that level short of its limit).  None
        without a band."""
        band = self.summary.get("band_in_use")  # without the map's band once a learned model is in use
        if band is None and "band_in_use" not in self.summary:  # a summary from before it was given
            band = ((self.summary.get("spec") or {}).get("trust") or {}).get("band")
        if not band:
            return None
        from ..monitor.alarms import AlarmSpec
        from ..trust.saturation import reach_short_of_limit

        hw = float(band["half_width"])
        rule = (self.alarm or {}).get("rule")
        level = None if not rule else AlarmSpec.from_dict(rule).f_hat_level(hw)
        rng = (self.summary.get("spec") or {}).get("trust", {}).get("reachable")
        reachable = level is None or rng is None or level <= reach_short_of_limit(rng)
        return {"smallest": hw, "smallest_text": self.in_user_terms(hw), "alarm": level,
                "alarm_text": None if level is None else self.in_user_terms(level), "alarm_reachable": reachable}

    @property
    def forecast_pending(self):
        """Why the forecast's limit is reached but the alarm not raised, in words, or None
        (:func:`~incipient.monitor.alarms.pending_text`)."""
        from ..monitor.alarms import pending_text

        return pending_text(self.alarm, self.forecast)

    @property
    def events(self):
        return [] if self.alarm is None else list(self.alarm.get("events", []))

    @property
    def sample_time_s(self):
        return float(self.summary["spec"]["sample_time_s"])

    @property
    def epoch_times(self):
        return bool(self.t_s.size and self.t_s[0] >= EPOCH_FROM_S)

    @property
    def local(self):
        """Whether times are shown in the unit's own time zone (dated data of a unit that names one)."""
        return self.epoch_times and self.time_zone not in (None, "UTC")

    @property
    def time_origin_s(self):
        """The figure's time zero: t = 0, or the first day's midnight for dated data (the unit's local
        midnight where it names a time zone, else UTC's)."""
        if not self.t_s.size:
            return 0.0
        if self.local:
            return float(local_days(self.t_s[:1], self.time_zone)[0][0])
        return time_origin(self.t_s[0])

    @property
    def time_label(self):
        if self.local:
            return f"days since {format_time(self.time_origin_s, True, self.time_zone)[:10]} ({self.time_zone})"
        if self.epoch_times:
            return f"days since {time.strftime('%Y-%m-%d', time.gmtime(self.time_origin_s))} (UTC)"
        return "time [day]"

    def when(self, t_s):
        """A time as a person reads it: a date and time for dated data (local with its zone's abbreviation
        where the unit names a time zone, else UTC), else 'day D.DD'."""
        return format_time(t_s, self.epoch_times, self.time_zone if self.local else None)

    @property
    def daily_valid(self):
        """(day start times in days, valid share of each day's expected samples) for the days with data:
        the unit's local days where it names a time zone (a day of 23 or 25 hours at a clock change), else
        UTC days."""
        if self.local:
            days, seconds, idx = local_day_index(self.t_s, self.time_zone)
        else:
            days, idx = np.unique(np.floor(self.t_s / DAY_S) * DAY_S, return_inverse=True)
            seconds = np.full(days.size, DAY_S)
        frac = np.bincount(idx, weights=self.valid.astype(float)) * self.sample_time_s / seconds
        return days / DAY_S, np.minimum(frac, 1.0)

    @property
    def coverage(self):
        """Data coverage: first and last sample, samples and the time they span, bridged, restarts,
        dropped rows, valid fraction, days with data."""
        s, dt = self.summary, self.sample_time_s
        span = float(self.t_s[-1] - self.t_s[0] + dt)
        days, frac = self.daily_valid
        return {"first_t_s": float(self.t_s[0]), "last_t_s": float(self.t_s[-1]), "samples": int(s["samples"]),
                "days_seen": float(s["days_seen"]), "span_days": span / DAY_S,
                "covered_fraction": len(self.t_s) * dt / span, "filled_samples": int(s["filled_samples"]),
                "restarts": int(s["restarts"]), "dropped_rows": int(s["dropped_rows"]),
                "valid_fraction": float(self.valid.mean()), "days_with_data": int(days.size),
                "days_mostly_valid": int((frac >= 0.5).sum()),
                "beyond_trained": {c: (int(k), k / max(1, int(s.get("valid_samples") or 0)))
                                   for c, k in (s.get("beyond_trained") or {}).items()}}

    def to_dataframe(self):
        """The history the report shows, one row per sample."""
        import pandas as pd

        cols = {"t_s": self.t_s, "f_hat": self.f_hat, "f_hat_lo": self.f_hat_lo, "f_hat_hi": self.f_hat_hi,
                "valid": self.valid}
        if self.fault is not None:
            cols["fault"] = self.fault
        return pd.DataFrame(cols)

    def to_dict(self):
        """The report's figures as plain data (no per-sample arrays)."""
        return {"unit": self.unit, "generated_at": self.generated_at, "headline": self.headline,
                "alarm": self.alarm, "forecast": None if self.forecast is None else self.forecast.to_dict(),
                "coverage": self.coverage, "quality": self.quality, "settings": dict(self.settings),
                "metrics": self.summary.get("metrics")}

    def save(self, path):
        """Write the HTML page to ``path`` atomically (:func:`write_html`); returns the path."""
        return write_html(render_html(self), path)


def build_unit_report(state_path, limit=None, window_days=DEFAULT_WINDOW_DAYS, level=DEFAULT_LEVEL):
    """A :class:`UnitReport` of the unit ``state_path`` (its state, history and events).  ``limit``: the
    fault size the forecast is for (default: the alarm's level, see
    :func:`~incipient.monitor.forecast.unit_forecast`)."""
    from ..monitor.forecast import unit_forecast
    from ..monitor.result import band_verdict, trust_headline
    from ..monitor.store import load_unit
    from ..monitor.unit import fault_side, unit_summary, unit_time_zone

    path = Path(state_path)
    unit = load_unit(path)
    h = _history(path, unit.parts)
    if h is None:
        raise ValueError(f"{path} has no history yet: run `incipient monitor update` first")
    spec = unit.spec
    summary = unit_summary(unit, path)
    fault = h["fault"] if np.isfinite(h["fault"]).any() else None
    headline = trust_headline(h["f_hat"], h["valid"], h["at_limit"], h["f_hat_lo"], h["f_hat_hi"],
                              side=fault_side(spec.config))
    headline["verdict"] = band_verdict(headline)
    forecast = unit_forecast(spec, h["t_s"], h["f_hat"], h["valid"], limit, window_days, level)
    extra = getattr(spec.model, "saved_extra_", None) or {}
    config = spec.config or {}
    from ..faults import FaultTerms

    terms = FaultTerms.from_config(config.get("fault"))
    unit_text = "fraction" if terms.kind == "gain" else str(terms.unit or "")
    return UnitReport(path.name.removesuffix(".state"), str(path), h["t_s"], h["f_hat"], h["f_hat_lo"],
                      h["f_hat_hi"], h["valid"], fault, summary, headline, forecast, _quality(extra.get("trust"), spec),
                      _settings(spec, forecast, summary.get("model_learned", False)), unit_text, terms,
                      unit_time_zone(spec))


def _history(path, parts):
    """The history columns of :data:`_COLUMNS` as arrays (defaults for columns older parts lack), or None."""
    import pyarrow.parquet as pq

    from ..monitor.store import history_parts

    files = history_parts(path, parts)
    if not files:
        return None
    pieces = []
    for f in files:
        names = set(pq.read_schema(f).names)
        table = pq.read_table(f, columns=[c for c in _COLUMNS if c in names])
        n = table.num_rows
        pieces.append({c: table.column(c).to_numpy() if c in names else np.full(n, d) for c, d in _COLUMNS.items()})
    out = {c: np.concatenate([p[c] for p in pieces]) for c in _COLUMNS}
    for c in ("t_s", "f_hat", "f_hat_lo", "f_hat_hi", "fault"):
        out[c] = out[c].astype(float)
    for c in ("valid", "at_limit"):
        out[c] = out[c].astype(bool)
    return out if out["t_s"].size else None


def _quality(trust, spec):
    """The fit's checks stored with the model, as plain rows (None when the model has none)."""
    if not trust:
        return None
    errors = trust.get("errors") or {}
    rows = []
    start = trust.get("start") or "least squares"
    kept = (trust.get("refinement") or {}).get("kept")
    refit = bool(trust.get("refit_whole", False))  # a model file from before the option reads False
    in_use = (f"the model in use ({start} start{', refined' if kept else ''})" if not refit else
              f"the model fitted without the held-out part ({start} start{', refined' if kept else ''}; the one in use "
              "was then refitted on every row)")
    for key, label in (("model", in_use), ("least_squares", "least squares alone"),
                       ("refined", "least squares, refined for free run"), ("arx_start", "ARX start"),
                       ("arx_start_refined", "ARX start, refined for free run"), ("arx", "linear ARX yardstick")):
        if key in errors:
            rows.append({"label": label, "one_step": errors[key]["one_step"], "free_run": errors[key]["free_run"]})
    tuning = trust.get("tuning")
    return {"errors": rows, "band": trust.get("band"), "channel": trust.get("channel"), "tuning": tuning,
            "valid_fraction": trust.get("valid_fraction"), "rows": trust.get("rows"),
            "reachable": trust.get("reachable"), "refined_kept": (trust.get("refinement") or {}).get("kept"),
            "band_in_use": spec.trust is not None and spec.trust.band is not None, "n_rules": spec.model.n_rules,
            "output": spec.output, "refit_whole": refit, "warnings": list(trust.get("warnings") or [])}


def _settings(spec, forecast, learned=False):
    """The settings behind the estimates and the report, as (label, value) text (``learned``: the model in use
    is one an MI update learned, where the bias map no longer applies)."""
    from ..monitor.alarms import compared_text, unarmed_text

    est = spec.estimator.to_dict()
    sw = est["switching"]
    switching = ", ".join(f"{k} {v:g}" for k, v in sw.items() if isinstance(v, (int, float)))
    sched = spec.schedule
    rows = [("model", f"{spec.output} from {', '.join(spec.inputs)}; {spec.model.n_rules} rules, sample time "
                      f"{spec.sample_time_s:g} s"),
            ("fault", f"on {est['fault_channel']!r} ({est.get('fault_kind', 'offset')}), D = {est['fault_gain']:g}, "
                      f"injection gain G_n = {est['injection_gain']:g}"),
            ("sliding surface", f"S = {est['c1']:g} de/dt + {est['c2']:g} e"),
            ("switching", f"{sw.get('type', '')} ({switching})"),
            ("filters", f"anti-aliasing {est['aaf']['label']}, fault estimation {est['fef']['label']}, "
                        f"reconstruction {est['rf']['label']}"),
            ("on-line learning", "none (fault estimation only)" if sched is None else
             f"OLFES {sched.name or ''} (MI {sched.mi_s / DAY_S:g} d, FE {sched.fe_s / DAY_S:g} d)"),
            ("gap rule", f"gaps up to {_gap_rule_s(spec):g} s bridged, longer ones restart the estimator")]
    if spec.trust is not None:
        cond = ", ".join(spec.trust.rule.to_dict().get("conditions") or []) or "none"
        rows.append(("validity", f"authority, coverage (min {spec.trust.rule.min_coverage:g}), settling; "
                                 f"conditions: {cond}"))
        m = spec.trust.bias_map
        if m is not None and learned:
            rows.append(("bias map", "not applied: the model in use is one an MI update learned (f̂ is the "
                                     "estimator's own, with the band the fit calibrated without the map)"))
        elif m is not None:
            rows.append(("bias map", f"f̂ less the model's error mapped on {', '.join(m.columns)} (low-passed over "
                                     f"{m.tau_s / 3600:.3g} h), fitted on fault-free data at fit: it lowered the "
                                     f"spurious f̂ of data it was not fitted on by {100 * m.gain:.0f} %"))
    a = spec.alarm
    no_alarm = "none (no band and no threshold given)" if spec.trust is None or spec.trust.band is None else \
        unarmed_text("f̂")
    rows.append(("alarm", no_alarm if a is None else
                 f"threshold {a.signed(a.threshold, '±')} ({a.basis}"
                 + (f"; {a.side_words}" if a.side_words else "")
                 + f") on {compared_text(spec.trust is not None and spec.trust.band is not None)} for "
                 f"{a.persistence_s / 3600:g} valid h; cleared within ±{a.clear:.4g} for {a.clear_s / 3600:g} valid h"))
    if forecast is not None:
        rows.append(("forecast", f"limit {forecast.limit:.4g}; straight line through the daily means of the valid "
                                 f"f̂ over the last {forecast.window_days:g} days; {100 * forecast.level:g} % "
                                 "prediction interval"))
    return [(k, str(v)) for k, v in rows]




def _gap_rule_s(spec):
    """The gap rule a unit's updates apply: its trend logs' [reading] max_gap_s, else the spec's (a unit
    started before the spec kept the reading's own)."""
    from ..io.trendlog import reading_settings, uses_trend_log

    cfg = spec.config or {}
    return float(reading_settings(cfg)["max_gap_s"]) if uses_trend_log(cfg) else float(spec.max_gap_s)


def _num(value, fmt=".4g"):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return format(value, fmt)


def _bound(value):
    """A band's end: open (infinite) where f̂ sits at its limit."""
    if isinstance(value, float) and math.isinf(value):
        return ("+" if value > 0 else "−") + "∞ (f̂ at its limit)"
    return _num(value)


def _pct(value):
    """A share as a whole percent, except that a share short of all (or above none) is never rounded to
    100 % (or 0 %): 99.6 % of the samples is not all of them."""
    if value is None:
        return "–"
    p = 100 * value
    text = f"{p:.0f}"
    if text == "100" and p < 100:
        text = f"{p:.1f}" if p < 99.95 else ">99.9"
    elif text == "0" and p > 0:
        text = f"{p:.1f}" if p >= 0.05 else "<0.1"
    return f"{text} %"


def render_html(report):
    """The report as one self-contained HTML page (str): the figure a base64 PNG, the CSS inline."""
    from jinja2 import Environment, PackageLoader, StrictUndefined

    from ..plotting_report import plot_unit_report

    env = Environment(loader=PackageLoader("incipient.report", "templates"), autoescape=True,
                      undefined=StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters.update(num=_num, bound=_bound, pct=_pct, when=report.when)
    figure = base64.b64encode(plot_unit_report(report)).decode("ascii")
    return env.get_template("unit.html.j2").render(r=report, figure=figure, coverage=report.coverage,
                                                   version=_version())


def _version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("incipient")
    except PackageNotFoundError:
        return "unknown"


def write_html(html, path):
    """Write ``html`` to ``path`` under a temporary name, flushed and renamed (all or nothing)."""
    from ..io.tables import atomic_path

    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return path


def write_unit_report(state_path, out_path, limit=None, window_days=DEFAULT_WINDOW_DAYS, level=DEFAULT_LEVEL):
    """Build the report of unit ``state_path`` and write it to ``out_path`` (.html); returns
    ``(path, UnitReport)``.  Nothing is written unless the report is complete."""
    out = Path(out_path)
    if out.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"the report must end in .html, got {out.name!r}")
    if not out.parent.exists():
        raise FileNotFoundError(f"directory {out.parent} does not exist")
    report = build_unit_report(state_path, limit, window_days, level)
    return report.save(out), report
