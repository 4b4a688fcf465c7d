"""The figures of the reports.  A unit's (reads a :class:`~incipient.report.UnitReport`, nothing else): the
fault estimate with its band, the alarm threshold and clear level, the alarm's active spans, the forecast's
trend to its limit, and below it the valid share of each day.  A fleet's (reads a
:class:`~incipient.report.fleet.FleetReport`): the units' last fault estimates, largest first."""

import io

import numpy as np

from .units import DAY_S

__all__ = ["plot_unit_report", "plot_fleet_report", "MAX_POINTS", "MAX_FLEET_BARS"]

#: samples drawn at most per curve (a longer history is drawn every k-th sample; f̂ is smooth over hours)
MAX_POINTS = 6000
#: units drawn at most in the fleet's figure (the largest f̂ first)
MAX_FLEET_BARS = 40


def plot_unit_report(report, path=None, dpi=110):
    """Draw ``report``'s figure; write it to ``path`` (PNG) when given, and return the PNG's bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import fill_band

    fig, (ax, ax_v) = plt.subplots(2, 1, figsize=(10, 6.2), sharex=True, height_ratios=[3, 1],
                                   layout="constrained")
    origin, label = report.time_origin_s, report.time_label
    every = max(len(report.t_s) // MAX_POINTS, 1)
    t = (report.t_s[::every] - origin) / DAY_S
    f_hat = report.f_hat[::every]
    valid = report.valid[::every]
    lo, hi = report.f_hat_lo[::every], report.f_hat_hi[::every]
    ax.plot(t, f_hat, "-", color="C0", alpha=0.3, lw=0.8, label="f̂ held (not valid)" if not valid.all() else None)
    ax.plot(t, np.where(valid, f_hat, np.nan), "C0-", lw=1.1, label="fault estimate f̂ (valid)")
    if report.fault is not None and np.isfinite(report.fault).any():
        ax.plot(t, report.fault[::every], "k-", lw=1.2, label="actual fault (simulation)")
    ax.axhline(0.0, color="0.4", lw=0.6)
    _alarm_levels(ax, report)
    _alarm_spans(ax, report, origin)
    _forecast_line(ax, report, origin)
    # last, so that an open band (f̂ at its limit) keeps the alarm levels and the forecast inside the plot
    fill_band(ax, t, lo, hi, (f_hat, report.fault[::every] if report.fault is not None else ()), keep_limits=True,
              color="C0", alpha=0.18, lw=0, label="band (fault-free calibration)")
    name = "fault estimate" if report.fault_label == "fault" else report.fault_label
    if report.terms is not None and report.terms.kind == "gain":  # a share lost: in percent, as the user states it
        from matplotlib.ticker import PercentFormatter

        ax.yaxis.set_major_formatter(PercentFormatter(xmax=1.0))
        ax.set_ylabel(f"{name} [%]")
    else:
        ax.set_ylabel(f"{name} [{report.fault_unit}]" if report.fault_unit else name)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8, ncols=2)
    days, frac = report.daily_valid
    ax_v.bar(days - origin / DAY_S + 0.5, 100 * frac, width=0.9, color="C2", alpha=0.7)
    ax_v.set_ylim(0, 100)
    ax_v.set_ylabel("valid [% of day]")
    ax_v.set_xlabel(label)
    ax_v.grid(alpha=0.3)
    return _png(fig, path, dpi)


def _alarm_levels(ax, report):
    alarm = report.alarm
    if alarm is None:
        return
    rule = alarm["rule"]
    last = report.headline.get("f_hat")  # the side of the last valid estimate, and of every event so far
    signs = {int(e["sign"]) for e in report.events} | {-1 if last is not None and last < 0 else 1}
    for k, s in enumerate(sorted(signs)):
        ax.axhline(s * rule["threshold"], color="C3", lw=1.0, ls="-",
                   label="alarm threshold (for the band's bound)" if k == 0 else None)
        ax.axhline(s * rule["clear"], color="C3", lw=0.8, ls=":", label="alarm clear level" if k == 0 else None)


def _alarm_spans(ax, report, origin):
    """Shade where an alarm was active: from each 'raised' event to the next 'cleared' (or the end)."""
    end = report.t_s[-1]
    start, first = None, True
    for e in report.events:
        if e["kind"] == "raised":
            start = e["t_s"]
        elif e["kind"] == "cleared" and start is not None:
            ax.axvspan((start - origin) / DAY_S, (e["t_s"] - origin) / DAY_S, color="C3", alpha=0.1, lw=0,
                       label="alarm active" if first else None)
            start, first = None, False
    if start is not None:
        ax.axvspan((start - origin) / DAY_S, (end - origin) / DAY_S, color="C3", alpha=0.1, lw=0,
                   label="alarm active" if first else None)


def _forecast_line(ax, report, origin):
    fc = report.forecast
    if fc is None or not np.isfinite(fc.slope_per_day):
        return
    now = (fc.as_of_t_s - origin) / DAY_S
    ahead = fc.days_hi if fc.has_number else 0.0
    x = np.array([max(now - fc.window_days, (report.t_s[0] - origin) / DAY_S), now + ahead])
    ax.plot(x, fc.current + fc.slope_per_day * (x - now), "--", color="C1", lw=1.2, label="trend of daily means")
    ax.axhline(fc.limit, color="C1", lw=0.8, ls="-.", label=f"limit {fc.limit:.3g}")
    if fc.has_number:
        ax.errorbar([now + fc.days], [fc.limit], xerr=[[fc.days - fc.days_lo], [fc.days_hi - fc.days]], fmt="o",
                    color="C1", capsize=4, label=f"expected crossing ({100 * fc.level:g} %)")


def plot_fleet_report(report, path=None, dpi=110):
    """The fleet page's figure: one bar per unit with an estimate (the largest |f̂| first, at most
    :data:`MAX_FLEET_BARS`), red for an active alarm, blue for none, grey without an alarm rule.  Writes
    ``path`` (PNG) when given; returns the PNG's bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in report.rows if r["f_hat"] is not None]
    rows = sorted(rows, key=lambda r: -abs(r["f_hat"]))[:MAX_FLEET_BARS]
    fig, ax = plt.subplots(figsize=(10, max(2.0, 0.8 + 0.28 * len(rows))), layout="constrained")
    colours = ["#c62828" if r["alarm"] is True else ("#9e9e9e" if r["alarm"] is None else "#1565c0") for r in rows]
    y = np.arange(len(rows))
    ax.barh(y, [r["f_hat"] for r in rows], color=colours, height=0.7)
    ax.set_yticks(y, [r["unit"] for r in rows], fontsize=8)
    ax.invert_yaxis()
    ax.axvline(0.0, color="black", lw=0.8)
    ax.set_xlabel("last fault estimate f̂ (each unit's fault units)")
    ax.grid(axis="x", alpha=0.3)
    if not rows:
        ax.text(0.5, 0.5, "no unit has an estimate yet", ha="center", va="center", transform=ax.transAxes)
    return _png(fig, path, dpi)


def _png(fig, path, dpi):
    """The figure's PNG bytes (the figure closed), also written to ``path`` (atomically) when given."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    png = buf.getvalue()
    if path is not None:
        from .results import _atomic_path

        with _atomic_path(path) as tmp:
            tmp.write_bytes(png)
    return png
