"""Figures from result objects (reads results, nothing else)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["plot_estimate", "plot_study"]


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
    """Plot every run of a StudyResult: actual fault(s) and the estimates, one line per case."""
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


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
