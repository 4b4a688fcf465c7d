"""The fleet page: one self-contained HTML page on the units of a fleet directory (``incipient fleet report``).

It is built from the last run's summary (``FLEET_DIR/summary.parquet``, :mod:`incipient.fleet.summary`):
how many units there are, how many have an active alarm, a forecast crossing or a failed update; a figure of
the units' fault estimates (largest first, an active alarm in red); and one row per unit in rank order (status,
f̂, alarm, forecast, days seen, the last sample, the error of a failed unit).  With ``unit_pages`` every
unit's own report (:mod:`.unit`) is written beside the page and linked from its row.
"""

import time
from dataclasses import dataclass, field
from pathlib import Path

from .unit import EPOCH_FROM_S, _num, _version, format_time, write_html, write_unit_report

__all__ = ["FleetReport", "build_fleet_report", "render_fleet_html", "write_fleet_report", "SOON_DAYS"]

#: a forecast crossing within this many days is counted as "soon" on the page
SOON_DAYS = 30.0


@dataclass(frozen=True)
class FleetReport:
    """What the fleet page shows.

    Attributes
    ----------
    fleet_dir : str
    rows : list of dict
        One per unit, in rank order: the summary's columns (``unit``, ``status``, ``f_hat``, ``alarm``,
        ``forecast_days``, ``forecast``, ``days_seen``, ``last_t_s``, ``error``...) and ``page``, the link to
        the unit's own report (None without one).
    run : dict
        The last run's figures (run id, workers, timings).
    generated_at : str
    """

    fleet_dir: str
    rows: list
    run: dict = field(default_factory=dict)
    generated_at: str = field(default_factory=lambda: time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))

    @property
    def counts(self):
        """Units, active alarms, units without an alarm rule, forecasts crossing within :data:`SOON_DAYS`,
        failed updates."""
        return {"units": len(self.rows), "alarms": sum(1 for r in self.rows if r["alarm"] is True),
                "no_rule": sum(1 for r in self.rows if r["alarm"] is None and r["status"] != "failed"),
                "soon": sum(1 for r in self.rows if r["forecast_days"] is not None and r["forecast_days"] <= SOON_DAYS),
                "failed": sum(1 for r in self.rows if r["status"] == "failed")}

    @staticmethod
    def when(t_s, time_zone=None):
        """A time as a person reads it: a date for seconds since 1970 (in the unit's ``time_zone`` where its
        trend logs name one, else UTC), else the day of the record (each unit's own: a fleet may mix them)."""
        return format_time(t_s, t_s is not None and t_s >= EPOCH_FROM_S, time_zone)

    def to_dict(self):
        return {"fleet_dir": self.fleet_dir, "generated_at": self.generated_at, "counts": self.counts,
                "rows": self.rows, "run": self.run}


def build_fleet_report(fleet_dir, pages=None):
    """The :class:`FleetReport` of ``fleet_dir`` from its summary; ``pages`` maps a unit id to the link of its
    own report (optional)."""
    from ..fleet import read_summary
    from ..monitor.alarms import unarmed_text

    result = read_summary(fleet_dir)
    rows = []
    for o in result.ranked():
        d = o.to_dict()
        row = {k: d.get(k) for k in ("unit", "status", "f_hat", "stage", "alarm", "unarmed", "alarms_raised", "forecast_days",
                                     "forecast",
                                     "days_seen", "last_t_s", "time_zone", "samples", "error", "error_type")}
        row["unarmed_text"] = unarmed_text("f̂") if row["unarmed"] else None  # why a unit with a band watches none
        if not row["samples"]:  # a unit that has never been updated has no estimate, whatever the row holds
            row.update(f_hat=None, last_t_s=None)
        rows.append(row | {"warnings": list(d.get("warnings") or ()), "page": (pages or {}).get(o.unit)})
    rows.sort(key=lambda r: r["f_hat"] is None)  # stable: the summary's rank, units without an estimate last
    return FleetReport(str(fleet_dir), rows, dict(result.run or {}))


def render_fleet_html(report):
    """The page as one self-contained HTML string (the figure a base64 PNG, the CSS inline, no scripts)."""
    import base64

    from jinja2 import Environment, PackageLoader, StrictUndefined

    from ..plotting_report import plot_fleet_report

    env = Environment(loader=PackageLoader("incipient.report", "templates"), autoescape=True,
                      undefined=StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters.update(num=_num, when=report.when)
    figure = base64.b64encode(plot_fleet_report(report)).decode("ascii") if report.rows else None
    return env.get_template("fleet.html.j2").render(r=report, c=report.counts, figure=figure, version=_version(),
                                                    soon_days=SOON_DAYS)


def write_fleet_report(fleet_dir, out_path, unit_pages=False):
    """Write the fleet page of ``fleet_dir`` to ``out_path`` (.html); with ``unit_pages`` also every unit's
    report, to ``<out_path's stem>-units/<id>.html``, linked from the page.  Returns ``(path, FleetReport)``.
    The page is written last, whole, under a temporary name (nothing half-written)."""
    fleet_dir, out = Path(fleet_dir), Path(out_path)
    if out.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"the fleet page must end in .html, got {out.name!r}")
    if not out.parent.exists():
        raise FileNotFoundError(f"directory {out.parent} does not exist")
    pages = {}
    if unit_pages:
        from ..fleet import read_summary

        folder = out.with_name(f"{out.stem}-units")
        folder.mkdir(exist_ok=True)
        for o in read_summary(fleet_dir).ranked():
            state = fleet_dir / "units" / f"{o.unit}.state"
            if state.exists() and o.samples:
                write_unit_report(state, folder / f"{o.unit}.html")
                pages[o.unit] = f"{folder.name}/{o.unit}.html"
    report = build_fleet_report(fleet_dir, pages)
    return write_html(render_fleet_html(report), out), report
