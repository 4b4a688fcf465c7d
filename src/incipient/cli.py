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
@click.option("--duration", "duration_s", type=float, default=10_000.0, show_default=True,
              help="Simulated time, s.")
def demo(out_dir, duration_s):
    """Table 1 case: Hammerstein plant, incipient actuator fault, sliding-mode estimate."""
    from .experiments.hammerstein import HammersteinCase, run_hammerstein_case
    from .plotting import plot_estimate

    t0 = time.perf_counter()
    result = run_hammerstein_case(HammersteinCase(), duration_s)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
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
def simulate(design, fault_name, days, seed, out_path, plot_path):
    """Simulate the cooling-coil subsystem in closed loop (10 s records, set point moving 12-30 degC)."""
    from .plants.coil import CoolingCoilSubsystem
    from .plants.coil.faults import preset

    if not str(out_path).lower().endswith((".parquet", ".csv")):
        raise click.BadParameter(f"must end in .parquet or .csv, got {out_path!r}", param_hint="--out")
    try:
        sub = CoolingCoilSubsystem(design)
        faults = preset(fault_name)
    except ValueError as err:
        raise click.UsageError(str(err)) from None
    if not days > 0:
        raise click.BadParameter(f"must be positive, got {days!r}", param_hint="--days")
    duration = round(days * 86_400.0 / sub.output_step_s) * sub.output_step_s
    t0 = time.perf_counter()
    with tqdm(total=duration / 86_400.0, unit="day", desc=f"simulate {sub.design.name}", leave=False) as bar:
        try:
            record = sub.simulate(duration, faults=faults, seed=seed, progress=lambda s: bar.update(s / 86_400.0))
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


STUDY_IDS = ["fig9", "fig10", "fig11", "fig12", "fig13", "table4", "frm-hammerstein", "frm-two-tank"]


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
    if result.id == "frm-two-tank":
        return {"free_run_rmse_percent_of_range": round(m["identification"]["free_run_rmse_percent_of_range"], 3)}
    if result.id == "frm-hammerstein":
        return {"free_run_rmse_percent_of_range": round(m["identification"]["free_run_rmse_percent_of_range"], 3),
                "rmse_ideal": round(m["ideal_model"]["rmse"], 7), "rmse_frm": round(m["frm"]["rmse"], 7),
                "final_f_hat": m["final_f_hat"]}
    return {k: round(v["rmse"], 7) for k, v in m["cases"].items()}
