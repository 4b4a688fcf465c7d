"""Command-line interface: ``incipient demo``, ``incipient reproduce ...``."""

import json
import logging
import time
from pathlib import Path

import click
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
