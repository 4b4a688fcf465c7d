"""The main job of ``incipient demo``, as library functions returning a :class:`DemoResult`.

- :func:`coil_demo`: two years (by default) of air-side fouling on cooling coil D1 (air flow -12 % of design
  per year), estimated by the FRSMO with on-line learning (OLFES) from the off-line coil model
  (:mod:`incipient.presets.coil`).
- :func:`hammerstein_demo`: the paper's Table 1 case on the Hammerstein benchmark.

``result.save(out_dir)`` writes ``demo.csv`` (the series) and ``demo.json`` (the figures); ``result.plot(path)``
draws actual vs estimated fault.
"""

import json
from dataclasses import dataclass, field
from pathlib import Path

from ..paper import FOULING_REDUCTION_PER_YEAR, SEC41_DURATION_S, TABLE1_FAULT_RATE_PER_S
from ..results import TABLE_SUFFIXES, FaultTrace, TimeSeriesResult
from ..units import DAY_S, YEAR_S

__all__ = ["DemoResult", "coil_demo", "hammerstein_demo", "demo_fouling_rate", "DEMO_STAGES"]

#: the coil demo's stages, in order: what ``on_stage(name)`` is called with before each
DEMO_STAGES = ("train", "simulate", "estimate")


@dataclass(frozen=True)
class DemoResult(TimeSeriesResult):
    """What a demo produced: ``series`` (name -> array, written to ``demo.csv``), ``summary`` (the figures,
    written to ``demo.json``), ``trace`` (what the picture shows: t_s in seconds, fault, f_hat), the picture's
    ``title`` and ``time_unit``, and ``run`` the full-resolution result (an OlfesResult or EstimationResult;
    not written).  ``metrics()`` is the run's :func:`~incipient.results.error_metrics` (None without a
    truth)."""

    series: dict
    summary: dict
    trace: FaultTrace = field(default=None, repr=False, compare=False)
    title: str = "Fault estimate"
    time_unit: str = "s"
    run: object = field(default=None, repr=False, compare=False)

    def _columns(self):
        return self.series

    def _metadata(self):
        return {"summary": self.summary, "title": self.title, "time_unit": self.time_unit}

    @classmethod
    def _from_table(cls, df, meta):
        series = {c: df[c].to_numpy() for c in df.columns}
        t_s = series["t_day"] * DAY_S if "t_day" in series else series["t_s"]
        return cls(series, meta.get("summary", {}), FaultTrace(t_s, series["fault"], series["f_hat"]),
                   meta.get("title", "Fault estimate"), meta.get("time_unit", "s"))

    def metrics(self, start_s=None):
        return (self.run if self.run is not None else self.trace).metrics(start_s)

    def save(self, path):
        """Into a directory: ``demo.csv`` and ``demo.json``, returns their paths; to a ``.csv`` / ``.parquet``
        file: the series with the summary in the file's metadata."""
        path = Path(path)
        if path.suffix.lower() in TABLE_SUFFIXES:
            return super().save(path)
        path.mkdir(parents=True, exist_ok=True)
        csv = super().save(path / "demo.csv")
        js = path / "demo.json"
        js.write_text(json.dumps(self.summary, indent=2, default=str))
        return csv, js

    def plot(self, path):
        """Actual vs estimated fault (:func:`incipient.plotting.plot_estimate`); returns the path."""
        from ..plotting import plot_estimate

        return plot_estimate(self.trace, path, title=self.title, time_unit=self.time_unit)


def demo_fouling_rate(days):
    """The demo's fouling rate per year: the paper's 12 %, or for a run shorter than 60 days a year's
    fouling compressed into it."""
    return FOULING_REDUCTION_PER_YEAR if days >= 60 else FOULING_REDUCTION_PER_YEAR * (YEAR_S / DAY_S) / days


def coil_demo(days=730.0, schedule=None, design="D1", on_stage=None, progress=None):
    """Train the coil model, simulate ``days`` of fouling on ``design`` and estimate it with OLFES on
    ``schedule`` (a :class:`~incipient.learning.Schedule`; default Table 5's two-week).

    ``on_stage(name)`` is called before each of :data:`DEMO_STAGES`; ``progress(name, seconds_done)``
    during the simulation and the estimation.  Returns a :class:`DemoResult` with the hourly series
    (``t_day``, ``fault``, ``f_hat``, ``stage``) and the figures (RMSE, offset, final fault and estimate,
    MI stages)."""
    from ..learning import TABLE5_SCHEDULES, OnlineLearning
    from ..presets.coil import coil_estimator, fouling_record, model_inputs, train_coil_model
    from .coil import SERIES_EVERY

    sched = TABLE5_SCHEDULES["two-week"] if schedule is None else schedule
    label = sched.name or "custom schedule"
    stage = on_stage or (lambda name: None)
    tick = progress or (lambda name, seconds: None)
    stage("train")
    model = train_coil_model(design)
    stage("simulate")
    sub, rec = fouling_record(design, days, demo_fouling_rate(days), progress=lambda s: tick("simulate", s))
    y, exog, truth = model_inputs(rec, sub.design)
    stage("estimate")
    r = OnlineLearning(coil_estimator(model), sched).run(y, exog, truth, progress=lambda s: tick("estimate", s))
    every = SERIES_EVERY
    series = {"t_day": r.t_s[::every] / DAY_S, "fault": r.fault[::every], "f_hat": r.f_hat[::every],
              "stage": r.stage[::every]}
    summary = {"rmse": r.rmse(), "offset": r.offset(), "final_fault": float(r.fault[-1]),
               "final_f_hat": float(r.f_hat[-1]), "days": days, "schedule": label, "mi_stages": len(r.updates)}
    trace = FaultTrace(r.t_s[::every], r.fault[::every], r.f_hat[::every])
    title = f"Cooling coil {design}: air-flow reduction (fouling), OLFES {label}"
    return DemoResult(series, summary, trace, title, "day", run=r)


def hammerstein_demo(duration_s=SEC41_DURATION_S):
    """Table 1 case: Hammerstein plant, incipient actuator fault, sliding-mode estimate over ``duration_s``.
    Returns a :class:`DemoResult` with the estimator's series and its error metrics."""
    from .hammerstein import HammersteinCase, run_hammerstein_case

    result = run_hammerstein_case(HammersteinCase(), duration_s)
    m = result.metrics()
    summary = {**m, "duration_s": duration_s, "final_fault": float(result.fault[-1]),
               "final_f_hat": float(result.f_hat[-1]), "settings": result.settings}
    rate = f"{TABLE1_FAULT_RATE_PER_S:g}".replace("e-0", "e-")
    return DemoResult(result._columns(), summary, result, f"Table 1: incipient actuator fault (rate {rate} /s)", "s",
                      run=result)
