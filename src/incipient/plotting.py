"""Figures from result objects (reads results, nothing else)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["plot_estimate", "plot_study", "plot_fit"]


def plot_estimate(result, path, title="Fault estimate", time_unit="s"):
    """Plot true fault and estimate of an EstimationResult-like object (``t_s``, ``fault``, ``f_hat``)."""
    scale = {"s": 1.0, "h": 3600.0, "day": 86400.0}[time_unit]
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


def plot_study(study, path):
    """Plot every run of a StudyResult: actual fault(s) and the estimates, one line per case (or, for a
    study with ``plot == 'fit'``, the measured and model outputs: :func:`plot_fit`)."""
    if study.plot == "fit":
        return plot_fit(study, path)
    fig, ax = plt.subplots(figsize=(8, 5))
    truths = {}
    for i, (label, r) in enumerate(study.runs.items()):
        ax.plot(r.t_s, r.f_hat, color=f"C{i % 10}", lw=1.0, label=f"{label} estimate")
        truths.setdefault(round(float(r.fault[-1]), 12), r)
    for j, r in enumerate(truths.values()):
        ax.plot(r.t_s, r.fault, "k--", lw=1.2, label="actual fault" if j == 0 else None)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("fault size")
    ax.set_title(f"{study.id}: {study.settings.get('title', '')}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2 if len(study.runs) > 6 else 1, loc="upper left")
    return _save(fig, path)


def plot_fit(study, path, hours=48.0):
    """Measured output and free-run model output (series columns ``t_s``, ``y``, ``y_free_run``) over the
    first ``hours`` of the record, with the error below."""
    d = study.series
    d = d[d["t_s"] - d["t_s"].iloc[0] <= hours * 3600.0]
    t = (d["t_s"] - d["t_s"].iloc[0]) / 3600.0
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


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
