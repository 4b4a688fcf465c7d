"""Figures from result objects (reads results, nothing else)."""

from pathlib import Path

import matplotlib
import numpy as np

from .units import DAY_S, HOUR_S, time_axis

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

#: seconds per unit of the time axis
_TIME_UNITS = {"s": 1.0, "h": HOUR_S, "day": DAY_S}

__all__ = ["plot_estimate", "plot_monitor", "plot_study", "plot_fit", "plot_coil_record"]


def fill_band(ax, t, lo, hi, others=(), keep_limits=False, **kw):
    """Shade the band [lo, hi] over ``t`` (nothing where it is NaN: no band).  An infinite end (the band
    open where f̂ sits at its limit) is drawn to the edge of the plot: the finite values of the band and of
    ``others`` (the curves drawn beside it) set the y-limits, and the open side runs past them;
    ``keep_limits``: the y-limits the axes already have (from what was drawn before) are kept inside too,
    for a band drawn last."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if not (np.isfinite(lo).any() or np.isfinite(hi).any()):
        return
    inf_lo, inf_hi = np.isneginf(lo), np.isposinf(hi)
    if inf_lo.any() or inf_hi.any():
        drawn = [np.asarray(ax.get_ylim(), dtype=float)] if keep_limits and ax.has_data() else []
        finite = np.concatenate([a[np.isfinite(a)] for a in (lo, hi, *(np.asarray(o, dtype=float) for o in others),
                                                             *drawn)])
        pad = 0.05 * max(float(np.ptp(finite)), 1e-12)
        bottom, top = float(finite.min()) - pad, float(finite.max()) + pad
        ax.fill_between(t, np.where(inf_lo, bottom - pad, lo), np.where(inf_hi, top + pad, hi), **kw)
        ax.set_ylim(bottom, top)
        ax.set_autoscaley_on(False)
    else:
        ax.fill_between(t, lo, hi, **kw)


def plot_estimate(result, path, title="Fault estimate", time_unit="s"):
    """Plot true fault and estimate of an EstimationResult-like object (``t_s``, ``fault``, ``f_hat``)."""
    scale = _TIME_UNITS[time_unit]
    fig, (ax, ax_e) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, height_ratios=[3, 1])
    t = result.t_s / scale
    ax.plot(t, result.fault, "k-", lw=1.5, label="actual fault f")
    ax.plot(t, result.f_hat, "C0-", lw=1.0, label="estimate f̂")
    ax.set_ylabel("fault size")
    ax.set_title(title)
    ax.legend(loc="upper left")
    ax.grid(alpha=0.3)
    ax_e.plot(t, result.fault - result.f_hat, "C3-", lw=0.8)
    ax_e.set_ylabel("f − f̂")
    ax_e.set_xlabel(f"time [{time_unit}]")
    ax_e.grid(alpha=0.3)
    return _save(fig, path)


def plot_monitor(t_s, f_hat, stage, residual, path, fault=None, title="Fault estimate", time_unit=None,
                 label="fault size", band=None, valid=None, scale=1.0, time_zone=None):
    """A monitored unit's estimates: f̂ (and the true fault when known, with the error f - f̂) with the MI
    stages shaded, and the output residual y - ŷ below.  Arrays of equal length; ``fault`` may be None or
    NaN where unknown.  ``band``: (f_hat_lo, f_hat_hi), drawn as a shaded band around f̂; ``valid``: where
    False, f̂ is drawn faded (held: not valid for estimation).  ``time_unit`` defaults to days for records
    over three days, else hours.  ``label`` names the fault axis and ``scale`` multiplies f̂, the fault and
    the band for it (100 for a gain fault in %, :class:`~incipient.faults.FaultTerms`).  Dated times count
    from the first sample's midnight: in ``time_zone`` where given (a trend log's unit), else UTC's."""
    f_hat = np.asarray(f_hat, dtype=float) * scale
    fault = None if fault is None else np.asarray(fault, dtype=float) * scale
    if band is not None:
        band = tuple(np.asarray(b, dtype=float) * scale for b in band)
    t_s = np.asarray(t_s, dtype=float)
    if time_unit is None:
        time_unit = "day" if t_s[-1] - t_s[0] > 3 * DAY_S else "h"
    scale = _TIME_UNITS[time_unit]
    has_truth = fault is not None and np.isfinite(np.asarray(fault, dtype=float)).any()
    rows = 3 if has_truth else 2
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.2 * rows + 1.4), sharex=True,
                             height_ratios=[3, 1, 1][:rows])
    ax = axes[0]
    origin, since = time_axis(t_s[0], time_zone)  # dated data: from the first sample's (local) midnight
    t = (t_s - origin) / scale
    mi = np.asarray(stage) == "MI"
    if mi.any():
        edges = np.flatnonzero(np.diff(np.r_[0, mi.astype(int), 0]))
        for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
            ax.axvspan(t[a], t[min(b, len(t) - 1)], color="0.85", lw=0, label="MI (model learning)" if k == 0 else None)
    if has_truth:
        ax.plot(t, fault, "k-", lw=1.5, label="actual fault f")
    f_hat = np.asarray(f_hat, dtype=float)
    if band is not None and np.isfinite(band[0]).any() | np.isfinite(band[1]).any():
        fill_band(ax, t, band[0], band[1], (f_hat, fault if has_truth else ()), color="C0", alpha=0.2, lw=0,
                  label="band (fault-free calibration)")
        ax.axhline(0.0, color="0.4", lw=0.6)
    if valid is not None and not np.all(valid):
        ax.plot(t, f_hat, "-", color="C0", alpha=0.3, lw=0.8, label="f̂ held (not valid)")
        ax.plot(t, np.where(valid, f_hat, np.nan), "C0-", lw=1.0, label="estimate f̂ (valid)")
    else:
        ax.plot(t, f_hat, "C0-", lw=1.0, label="estimate f̂")
    ax.set_ylabel(label)
    ax.set_title(title)
    ax.legend(loc="upper left")
    ax.grid(alpha=0.3)
    if has_truth:
        axes[1].plot(t, np.asarray(fault) - np.asarray(f_hat), "C3-", lw=0.8)
        axes[1].set_ylabel("f − f̂")
        axes[1].grid(alpha=0.3)
    axes[-1].plot(t, residual, "C2-", lw=0.5)
    axes[-1].set_ylabel("residual y − ŷ")
    axes[-1].set_xlabel(f"time [{time_unit}]{since}")
    axes[-1].grid(alpha=0.3)
    return _save(fig, path)


def plot_study(study, path):
    """Plot every run of a StudyResult: actual fault(s) and the estimates, one line per case (or, for a
    study with ``plot == 'fit'``, the measured and model outputs: :func:`plot_fit`).  Long coil studies
    (``plot == 'estimates-days'``, time in days) are drawn as daily means, one panel per model when the
    run labels start with 'A:' / 'B:'."""
    if study.plot == "fit":
        return plot_fit(study, path)
    days = study.plot == "estimates-days"
    groups = {}
    for label, r in study.runs.items():
        key = label.split(":", 1)[0] if days and ":" in label else ""
        groups.setdefault(key, {})[label] = r
    fig, axes = plt.subplots(len(groups), 1, figsize=(8, 4.5 * len(groups)), sharex=True, squeeze=False)
    for ax, (key, runs) in zip(axes[:, 0], groups.items()):
        truths = {}
        for i, (label, r) in enumerate(runs.items()):
            t, f_hat = _daily(r.t_s, r.f_hat) if days else (r.t_s, r.f_hat)
            ax.plot(t, f_hat, color=f"C{i % 10}", lw=1.0, label=f"{label} estimate" + (" (daily mean)" if days else ""))
            truths.setdefault(round(float(r.fault[-1]), 12), _daily(r.t_s, r.fault) if days else (r.t_s, r.fault))
        for j, (tt, ff) in enumerate(truths.values()):
            ax.plot(tt, ff, "k--", lw=1.2, label="actual fault" if j == 0 else None)
        ax.set_ylabel("fault size")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2 if len(runs) > 6 else 1, loc="upper left")
        if key:
            ax.set_title(f"Model {key}", fontsize=10)
    axes[-1, 0].set_xlabel("time [day]" if days else "time [s]")
    fig.suptitle(f"{study.id}: {study.settings.get('title', '')}")
    return _save(fig, path)


def _daily(t_day, x):
    """Daily means of a series sampled in days."""
    import numpy as np

    day = np.floor(np.asarray(t_day)).astype(int)
    counts = np.bincount(day)
    keep = counts > 0
    return np.flatnonzero(keep) + 0.5, np.bincount(day, weights=np.asarray(x, dtype=float))[keep] / counts[keep]


def plot_fit(study, path, hours=48.0):
    """Measured output and free-run model output (series columns ``t_s``, ``y``, ``y_free_run``) over the
    first ``hours`` of the record, with the error below."""
    d = study.series
    d = d[d["t_s"] - d["t_s"].iloc[0] <= hours * HOUR_S]
    t = (d["t_s"] - d["t_s"].iloc[0]) / HOUR_S
    fig, (ax, ax_e) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, height_ratios=[3, 1])
    ax.plot(t, d["y"], "k-", lw=1.2, label="plant (held-out data)")
    ax.plot(t, d["y_free_run"], "C1-", lw=1.0, label="FRM, free run")
    fit = study.metrics["identification"]
    ax.set_title(f"{study.id}: free-run RMSE {fit['free_run_rmse_percent_of_range']:.2f} % of range")
    ax.set_ylabel("output")
    ax.legend(loc="upper left")
    ax.grid(alpha=0.3)
    ax_e.plot(t, d["y"] - d["y_free_run"], "C3-", lw=0.8)
    ax_e.set_ylabel("error")
    ax_e.set_xlabel("time [h]")
    ax_e.grid(alpha=0.3)
    return _save(fig, path)


def plot_coil_record(df, path, title="Cooling-coil subsystem"):
    """A simulated coil record (DataFrame with the simulator's columns): up to three days as time series
    (set point, measured and true T_ao, control signal, duty); longer records as daily statistics (air
    flow and fouling, valve position, duty, tracking error)."""
    days = (df["t_s"].iloc[-1] - df["t_s"].iloc[0]) / DAY_S
    if days <= 3.0:
        t = (df["t_s"] - df["t_s"].iloc[0]) / HOUR_S
        fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(9, 8), sharex=True, height_ratios=[3, 1.5, 1.5])
        a1.plot(t, df["t_aod_degc"], "k--", lw=1.0, label="set point T_aoD")
        a1.plot(t, df["t_ao_degc"], "C0-", lw=1.0, label="measured T_ao")
        a1.plot(t, df["t_ao_true_degc"], "C1-", lw=0.7, alpha=0.7, label="true T_ao")
        a1.set_ylabel("°C")
        a1.legend(loc="upper right", fontsize=8)
        a2.plot(t, df["u_v"], "C2-", lw=0.8, label="control signal [V]")
        a2.plot(t, 10 * df["valve_position"], "C4-", lw=0.8, label="valve position ×10")
        a2.set_ylabel("V")
        a2.legend(loc="upper right", fontsize=8)
        a3.plot(t, df["q_coil_w"] / 1e3, "C3-", lw=0.8)
        a3.set_ylabel("duty [kW]")
        a3.set_xlabel("time [h]")
        axes = (a1, a2, a3)
    else:
        g = df.groupby(((df["t_s"] - df["t_s"].iloc[0]) // DAY_S).astype(int))
        d = g.agg(m_air=("m_air_kg_s", "mean"), desired=("m_air_desired_kg_s", "mean"),
                  fault=("fault_air_flow_reduction", "mean"), valve=("valve_position", "mean"),
                  q95=("q_coil_w", lambda q: q.quantile(0.95)), q=("q_coil_w", "mean"))
        err = (df["t_ao_degc"] - df["t_aod_degc"]).abs().groupby(g.ngroup()).mean()
        fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        a1.plot(d.index, d["desired"], "k--", lw=1.0, label="desired air flow (fault-free)")
        a1.plot(d.index, d["m_air"], "C0-", lw=1.2, label="air flow")
        a1.set_ylabel("kg/s")
        ax_f = a1.twinx()
        ax_f.plot(d.index, 100 * d["fault"], "C3:", lw=1.0)
        ax_f.set_ylabel("air-flow reduction [%]", color="C3")
        a1.legend(loc="lower left", fontsize=8)
        a2.plot(d.index, d["q"] / 1e3, "C1-", lw=0.8, label="daily mean duty")
        a2.plot(d.index, d["q95"] / 1e3, "C3-", lw=0.8, label="daily 95th-percentile duty")
        a2.set_ylabel("kW")
        a2.legend(loc="lower left", fontsize=8)
        a3.plot(d.index, d["valve"], "C4-", lw=0.8, label="mean valve position")
        a3.plot(err.index, err, "C2-", lw=0.8, label="mean |T_ao − T_aoD| [K]")
        a3.set_xlabel("day")
        a3.legend(loc="upper left", fontsize=8)
        axes = (a1, a2, a3)
    axes[0].set_title(title)
    for a in axes:
        a.grid(alpha=0.3)
    return _save(fig, path)


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_validation(result, path):
    """The validation study (:class:`~incipient.studies.validation.ValidationResult`): one panel per plant
    with the true fault, f̂ of fault estimation alone with its band, f̂ with OLFES, f̂ on the fault-free twin,
    and the time when the estimate was not valid shaded; a plant whose fit failed shows its status."""
    rows = result.rows
    fig, axes = plt.subplots(len(rows), 1, figsize=(9, 2.6 * len(rows) + 0.6), squeeze=False)
    for ax, row in zip(axes[:, 0], rows):
        name = row["plant"]
        s = result.series.get(name)
        if s is None:
            ax.text(0.5, 0.5, f"{name}: {row['status']}", ha="center", va="center", wrap=True, fontsize=8,
                    transform=ax.transAxes)
            ax.set_axis_off()
            continue
        t = s["t_s"].to_numpy() / DAY_S
        invalid = ~s["valid"].to_numpy(dtype=bool)
        ax.fill_between(t, 0, 1, where=invalid, transform=ax.get_xaxis_transform(), color="0.9", lw=0,
                        label="not valid (f̂ held)")
        fill_band(ax, t, s["f_hat_lo"], s["f_hat_hi"], (s["fault"], s["f_hat"], s["f_hat_olfes"], s["f_hat_twin"]),
                  color="C0", alpha=0.2, lw=0, label="band")
        ax.axhline(0.0, color="0.4", lw=0.6)
        ax.plot(t, s["fault"], "k-", lw=1.5, label="actual fault")
        ax.plot(t, s["f_hat"], "C0-", lw=0.9, label=f"FE f̂ (RMSE {row['fe_rmse_pct']:.0f} %)")
        ax.plot(t, s["f_hat_olfes"], "C1-", lw=0.7, alpha=0.8, label=f"OLFES f̂ ({row['olfes_rmse_pct']:.0f} %)")
        ax.plot(t, s["f_hat_twin"], "C2-", lw=0.7, alpha=0.8,
                label=f"FE f̂ on the fault-free twin (coverage {100 * row['twin_coverage']:.0f} %)")
        ax.set_title(f"{name}: {row['fault']} ({row.get('truth_column', '')})\n{row['verdict']}", fontsize=9)
        ax.set_ylabel("fault size")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper left", ncol=2)
    axes[-1, 0].set_xlabel("time [day]")
    return _save(fig, path)
