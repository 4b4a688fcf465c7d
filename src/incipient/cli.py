"""Command-line interface: ``incipient demo``, ``incipient reproduce ...``."""

import json
import logging
import time
from pathlib import Path

import click
import numpy as np
from tqdm import tqdm

__all__ = ["main"]


@click.group()
@click.version_option(package_name="incipient")
@click.option("-v", "--verbose", is_flag=True, help="Log progress details.")
def main(verbose):
    """Estimate the size of incipient faults with sliding-mode observers."""
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(message)s")


@main.command()
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="out", show_default=True,
              help="Directory for demo.png, demo.csv and demo.json.")
@click.option("--plant", type=click.Choice(["coil", "hammerstein"]), default="coil", show_default=True,
              help="coil: the cooling-coil fouling story; hammerstein: the paper's Table 1 benchmark case.")
@click.option("--days", type=float, default=730.0, show_default=True, help="coil: simulated days of fouling.")
@click.option("--schedule", default="two-week", show_default=True,
              help="coil: OLFES schedule (once-only, weekly, two-week, or MI_DAYS,FE_DAYS).")
@click.option("--duration", "duration_s", type=float, default=10_000.0, show_default=True,
              help="hammerstein: simulated time, s.")
def demo(out_dir, plant, days, schedule, duration_s):
    """The main job.  Default: two years of air-side fouling on cooling coil D1 (air flow -12 %/year),
    estimated by the FRSMO with on-line learning (OLFES); picture of actual vs estimated fouling."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if plant == "hammerstein":
        return _demo_hammerstein(out, duration_s)
    import pandas as pd

    from .experiments import coil as C
    from .learning import OnlineLearning
    from .plotting import plot_estimate
    from .results import FaultTrace

    t0 = time.perf_counter()
    sched = _schedule(schedule)
    click.echo(f"1/3 training the coil model (Eq. 25) on {C.TRAIN_DAYS} fault-free days of D1 ...")
    model = C.train_coil_model()
    click.echo(f"2/3 simulating {days:g} days of D1 with air-side fouling (-12 % of design air flow per year) ...")
    rate = 0.12 if days >= 60 else 0.12 * 365.0 / days  # short demos compress a year's fouling
    with tqdm(total=days, unit="day", desc="simulate D1", leave=False) as bar:
        sub, rec = C.fouling_record("D1", days, rate, progress=lambda s: bar.update(s / 86_400.0))
    y, exog, truth = C.model_inputs(rec, sub.design)
    click.echo(f"3/3 estimating it with OLFES ({sched.name or schedule}: MI {sched.mi_s / 86_400:g} day, FE "
               f"{'the rest' if sched.fe_s is None else f'{sched.fe_s / 86_400:g} days'}) ...")
    with tqdm(total=days, unit="day", desc="OLFES", leave=False) as bar:
        r = OnlineLearning(C.coil_estimator(model), sched).run(y, exog, truth, progress=lambda s: bar.update(s / 86_400.0))
    every = C.SERIES_EVERY
    table = pd.DataFrame({"t_day": r.t_s[::every] / 86_400.0, "fault": r.fault[::every], "f_hat": r.f_hat[::every],
                          "stage": r.stage[::every]})
    table.to_csv(out / "demo.csv", index=False)

    hourly = FaultTrace(r.t_s[::every], r.fault[::every], r.f_hat[::every])
    png = plot_estimate(hourly, out / "demo.png", time_unit="day",
                        title=f"Cooling coil D1: air-flow reduction (fouling), OLFES {sched.name or schedule}")
    m = {"rmse": r.rmse(), "offset": r.offset(), "final_fault": float(r.fault[-1]), "final_f_hat": float(r.f_hat[-1]),
         "days": days, "schedule": sched.name or schedule, "mi_stages": len(r.updates)}
    (out / "demo.json").write_text(json.dumps(m, indent=2))
    click.echo(f"done in {time.perf_counter() - t0:.1f} s")
    click.echo(f"  true air-flow reduction at the end  {m['final_fault']:.4f} of design flow")
    click.echo(f"  estimated                            {m['final_f_hat']:.4f}")
    click.echo(f"  RMSE over the run                    {m['rmse']:.4f}")
    click.echo(f"  mean offset (f_hat - f)              {m['offset']:+.4f}")
    click.echo(f"  picture: {png}")


def _demo_hammerstein(out, duration_s):
    """Table 1 case: Hammerstein plant, incipient actuator fault, sliding-mode estimate."""
    from .experiments.hammerstein import HammersteinCase, run_hammerstein_case
    from .plotting import plot_estimate

    t0 = time.perf_counter()
    result = run_hammerstein_case(HammersteinCase(), duration_s)
    result.save(out / "demo.csv")
    png = plot_estimate(result, out / "demo.png", title="Table 1: incipient actuator fault (rate 1e-6 /s)")
    m = result.metrics()
    click.echo(f"Hammerstein benchmark, Table 1 settings, {duration_s:g} s simulated in "
               f"{time.perf_counter() - t0:.2f} s")
    click.echo(f"  true fault at end   {result.fault[-1]:.6f}")
    click.echo(f"  estimate at end     {result.f_hat[-1]:.6f}")
    click.echo(f"  final error         {m['final_error']:.3e}")
    click.echo(f"  mean absolute error {m['mean_abs_error']:.3e}")
    click.echo(f"  RMSE                {m['rmse']:.3e}")
    click.echo(f"  picture: {png}")


@main.command()
@click.option("--design", default="D1", show_default=True, help="Coil subsystem design, D1..D9.")
@click.option("--fault", "fault_name", default="fouling", show_default=True,
              help="Fault scenario: none, fouling, fouling-ua, actuator-drift, actuator-stuck, actuator-slowed, "
                   "sensor-bias, sensor-drift.")
@click.option("--days", type=float, default=730.0, show_default=True, help="Simulated days.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seeds the set-point schedule and noise.")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default="coil.parquet", show_default=True,
              help="Output file, .parquet or .csv.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Also write a PNG (time series up to 3 days, daily statistics beyond).")
@click.option("--air-flow", "air_flow", default="1", show_default=True,
              help="Desired air flow, fraction of nominal: a constant, or LO,HI for random 1-6 h steps (a VAV "
                   "fan; use e.g. 0.6,1.05 for training data that excite the air-flow direction).")
def simulate(design, fault_name, days, seed, out_path, plot_path, air_flow):
    """Simulate the cooling-coil subsystem in closed loop (10 s records, set point moving 12-30 degC)."""
    from .plants.coil import AirFlowSchedule, CoolingCoilSubsystem
    from .plants.coil.faults import preset

    if not str(out_path).lower().endswith((".parquet", ".csv")):
        raise click.BadParameter(f"must end in .parquet or .csv, got {out_path!r}", param_hint="--out")
    try:
        sub = CoolingCoilSubsystem(design)
        faults = preset(fault_name)
        parts = [float(v) for v in air_flow.split(",")]
        if len(parts) not in (1, 2):
            raise ValueError(f"--air-flow must be a number or LO,HI, got {air_flow!r}")
        flow = AirFlowSchedule(parts[0], parts[-1])
    except ValueError as err:
        raise click.UsageError(str(err)) from None
    if not days > 0:
        raise click.BadParameter(f"must be positive, got {days!r}", param_hint="--days")
    duration = round(days * 86_400.0 / sub.output_step_s) * sub.output_step_s
    t0 = time.perf_counter()
    with tqdm(total=duration / 86_400.0, unit="day", desc=f"simulate {sub.design.name}", leave=False) as bar:
        try:
            record = sub.simulate(duration, faults=faults, seed=seed, air_flow=flow,
                                  progress=lambda s: bar.update(s / 86_400.0))
        except ValueError as err:
            raise click.UsageError(str(err)) from None
    path = record.save(out_path)
    df = record.to_dataframe()
    click.echo(f"{sub.design.name}, fault {fault_name}, {days:g} days in {time.perf_counter() - t0:.1f} s -> {path}"
               f" ({len(df):,} rows)")
    click.echo(f"  T_ao tracking error (RMS) {np.sqrt(np.mean((df.t_ao_degc - df.t_aod_degc) ** 2)):.3f} K;"
               f" air flow {df.m_air_kg_s.iloc[0]:.3f} -> {df.m_air_kg_s.iloc[-1]:.3f} kg/s;"
               f" mean duty {df.q_coil_w.mean() / 1e3:.1f} kW")
    if plot_path:
        from .plotting import plot_coil_record

        plot_coil_record(df, plot_path, title=f"{sub.design.name}, fault: {fault_name}, {days:g} days, seed {seed}")
        click.echo(f"  picture: {plot_path}")


@main.command()
@click.option("--data", "data_path", type=click.Path(exists=True, dir_okay=False), required=True,
              help="Training data, .csv or .parquet, one row per sample.")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False), required=True,
              help="Model configuration (TOML; see the README).")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default="model.npz", show_default=True)
def fit(data_path, config_path, out_path):
    """Identify a fuzzy relational model from a data file (batch least squares) and save it."""
    from .io import load_config, read_table

    try:
        cfg = load_config(config_path)
        df = read_table(data_path)
        model = cfg.model()
        y, exog = cfg.arrays(df, model)
        data = {name: exog[:, i] for i, name in enumerate(model.input_names)}
        data[model.output] = y
        model.fit(data)
    except ValueError as err:
        raise click.UsageError(str(err)) from None
    model.save(out_path, extra={"config": cfg.raw})
    fault_col = cfg.raw.get("fault", {}).get("column")
    if fault_col in model.variables and fault_col != model.output:
        v = model.variables[fault_col]
        spread = float(np.ptp(data[fault_col])) / (v.hi - v.lo)
        if spread < 0.05:
            click.echo(f"WARNING: the fault column {fault_col!r} spans only {100 * spread:.1f} % of its range in the "
                       "training data, so the model cannot know how a fault there changes the output; fault "
                       "estimates from it will be meaningless. Train on data where that input moves.", err=True)
    span = float(np.ptp(y))
    free = model.score(data, "free-run")
    click.echo(f"fitted {model.n_rules} rules on {len(y):,} rows of {data_path} -> {out_path}")
    click.echo(f"  free-run RMSE on the training data {free:.4g} ({100 * free / span:.2f} % of the output range);"
               f" unvisited rules {int(model.unvisited_.sum())}; values clipped to ranges {model.n_clipped_}")


def _schedule(text):
    from .learning import TABLE5_SCHEDULES, Schedule

    if text in TABLE5_SCHEDULES:
        return TABLE5_SCHEDULES[text]
    try:
        mi, fe = (float(v) for v in text.split(","))
    except ValueError:
        raise click.BadParameter(f"use once-only, weekly, two-week or 'MI_DAYS,FE_DAYS', got {text!r}",
                                 param_hint="--online") from None
    return Schedule(mi * 86_400.0, fe * 86_400.0, text)


@main.command()
@click.option("--model", "model_path", type=click.Path(exists=True, dir_okay=False), required=True,
              help="A model written by `incipient fit`.")
@click.option("--data", "data_path", type=click.Path(exists=True, dir_okay=False), required=True,
              help="Data to monitor, .csv or .parquet, with the columns the model was fitted on.")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default="estimates.csv", show_default=True)
@click.option("--online", "online", default=None,
              help="On-line learning (OLFES) schedule: once-only, weekly, two-week, or MI_DAYS,FE_DAYS.")
def estimate(model_path, data_path, out_path, online):
    """Estimate the fault size per sample with the FRSMO (optionally with on-line learning); CSV + PNG."""
    import pandas as pd

    from .io import ModelConfig, read_table
    from .learning import OnlineLearning
    from .models import FuzzyRelationalModel
    from .plotting import plot_estimate
    from .results import FaultTrace, error_metrics

    model = FuzzyRelationalModel.load(model_path)
    if "config" not in model.saved_extra_:
        raise click.UsageError(f"{model_path} has no configuration: write it with `incipient fit`")
    cfg = ModelConfig.from_dict(model.saved_extra_["config"])
    try:
        df = read_table(data_path)
        y, exog = cfg.arrays(df, model)
        truth = df[cfg.truth_column].to_numpy(dtype=float) if cfg.truth_column in df else np.full(len(y), np.nan)
        est = cfg.estimator(model)
        t_s = df["t_s"].to_numpy(dtype=float) if "t_s" in df else np.arange(len(y)) * cfg.sample_time_s
        t0 = time.perf_counter()
        if online:
            with tqdm(total=len(y) * cfg.sample_time_s / 86_400.0, unit="day", desc="OLFES", leave=False) as bar:
                r = OnlineLearning(est, _schedule(online)).run(y, exog, truth,
                                                                 progress=lambda s: bar.update(s / 86_400.0))
            f_hat, e, stage = r.f_hat, r.e, r.stage
        else:
            r = est.run(y, exog, fault=truth)
            f_hat, e, stage = r.f_hat, r.e, np.full(len(y), "FE")
    except ValueError as err:
        raise click.UsageError(str(err)) from None
    out = pd.DataFrame({"t_s": t_s, "f_hat": f_hat, "residual": e, "stage": stage, "y": y})
    if np.isfinite(truth).all():
        out["fault"] = truth
    out.to_csv(out_path, index=False)
    png = str(Path(out_path).with_suffix(".png"))

    res = FaultTrace(t_s, truth, f_hat)
    unit = "day" if t_s[-1] - t_s[0] > 3 * 86_400.0 else "s"
    plot_estimate(res, png, title=f"{Path(data_path).name}: fault estimate" + (f" (OLFES {online})" if online else ""),
                  time_unit=unit)
    click.echo(f"{len(y):,} samples in {time.perf_counter() - t0:.1f} s -> {out_path}, {png}")
    click.echo(f"  final estimate f_hat = {f_hat[-1]:.4g}")
    if np.isfinite(truth).all():
        m = error_metrics(t_s, truth, f_hat)
        click.echo(f"  true fault at end {truth[-1]:.4g}; RMSE {m['rmse']:.4g}; mean absolute error {m['mean_abs_error']:.4g}")


STUDY_IDS = ["fig9", "fig10", "fig11", "fig12", "fig13", "table4", "frm-hammerstein", "frm-two-tank", "fig14",
             "fig15", "table6", "coil-actuator"]


@main.command()
@click.argument("study", type=click.Choice(STUDY_IDS + ["all"]))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="out", show_default=True)
@click.option("--smoke", is_flag=True, help="Short runs (a smoke test of the pipeline, not the paper's numbers).")
def reproduce(study, out_dir, smoke):
    """Regenerate a figure or table of the paper: DIR/<id>.png, .csv and .json."""
    from .experiments import STUDIES
    from .plotting import plot_study

    ids = STUDY_IDS if study == "all" else [study]
    for sid in tqdm(ids, desc="reproduce", unit="study", disable=len(ids) == 1):
        t0 = time.perf_counter()
        result = STUDIES[sid](smoke)
        result.save(out_dir)
        plot_study(result, Path(out_dir) / f"{sid}.png")
        click.echo(f"{sid}: {time.perf_counter() - t0:.2f} s -> {Path(out_dir) / sid}.{{png,csv,json}}")
        click.echo(json.dumps(_headline(result), default=float))


def _headline(result):
    m = result.metrics
    if result.id == "table4":
        return {k: {"spread": round(v["spread"], 4), "sensitive": v["sensitive"]} for k, v in m.items()}
    if result.id == "fig13":
        return {k: m[k] for k in ("f1", "f2")}
    if result.id == "fig14":
        return {k: round(m[k], 4) for k in ("offset_model_a", "offset_model_b", "rmse_model_a", "rmse_model_b")}
    if result.id in ("table6", "fig15"):
        return {k: round(m[k], 4) for k in ("rmse_once_only", "rmse_weekly", "rmse_two_week", "rmse_offline_once_only",
                                            "rmse_offline_weekly", "rmse_offline_two_week")}
    if result.id == "coil-actuator":
        return {"rmse_offline": round(m["offline"]["rmse"], 4), "rmse_olfes_two_week": round(m["olfes_two_week"]["rmse"], 4)}
    if result.id == "frm-two-tank":
        return {"free_run_rmse_percent_of_range": round(m["identification"]["free_run_rmse_percent_of_range"], 3)}
    if result.id == "frm-hammerstein":
        return {"free_run_rmse_percent_of_range": round(m["identification"]["free_run_rmse_percent_of_range"], 3),
                "rmse_ideal": round(m["ideal_model"]["rmse"], 7), "rmse_frm": round(m["frm"]["rmse"], 7),
                "final_f_hat": m["final_f_hat"]}
    return {k: round(v["rmse"], 7) for k, v in m["cases"].items()}
