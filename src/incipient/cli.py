"""Command-line interface: ``incipient demo``, ``incipient reproduce ...``."""

import json
import logging
import math
import time
from pathlib import Path

import click
import numpy as np
from tqdm import tqdm

from .paper import SEC41_DURATION_S


__all__ = ["main"]

#: a positive, finite number of days or seconds (``--days 0``, ``-1`` or ``inf`` are usage errors)
_POSITIVE = click.FloatRange(min=0.0, min_open=True, max=1e9)


class DataError(click.ClickException):
    """A problem with a file or its contents (data, configuration, model, unit state): one ``Error:`` line
    naming the file, key, column or row, exit code 1.  Problems with the command line itself (an option's
    value) are usage errors, exit code 2."""

    exit_code = 1


def _schedule_option(text, hint="--online"):
    from .monitor import schedule_from_text

    try:
        return schedule_from_text(text)
    except ValueError as err:
        raise click.BadParameter(str(err), param_hint=hint) from None


def _check_out_dir(path, hint="--out"):
    """An output's directory must exist before any work starts."""
    if path is not None and not Path(path).parent.exists():
        raise click.BadParameter(f"directory {Path(path).parent} does not exist", param_hint=hint)


def _check_table_out(path, hint="--out"):
    """An estimates file: .csv or .parquet (its suffix decides), in a directory that exists."""
    if path is not None and Path(path).suffix.lower() not in (".csv", ".parquet"):
        raise click.BadParameter(f"must end in .csv or .parquet, got {Path(path).name!r}", param_hint=hint)
    _check_out_dir(path, hint)


class _Main(click.Group):
    """The one error boundary: an error no command turned into a usage message prints one ``Error:`` line
    (its type and message) and exits 1; ``--debug`` shows the traceback instead."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except (click.ClickException, click.exceptions.Exit, click.Abort):
            raise
        except BrokenPipeError:  # the reader went away (`incipient monitor show X | head`): not an error
            import os
            import sys

            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
            ctx.exit(0)
        except Exception as err:  # noqa: BLE001 - the boundary: every other failure is reported, not dumped
            if (ctx.obj or {}).get("debug"):
                raise
            message = " ".join(str(err).split()) or "(no message)"
            click.echo(f"Error: {type(err).__name__}: {message} (run with --debug for the traceback)", err=True)
            ctx.exit(1)


@click.group(cls=_Main)
@click.version_option(package_name="incipient")
@click.option("-v", "--verbose", is_flag=True, help="Log progress details.")
@click.option("--debug", is_flag=True, help="Show the full traceback of an unexpected error.")
@click.pass_context
def main(ctx, verbose, debug):
    """Estimate the size of incipient (slowly growing) faults — a coil fouling, a valve actuator drifting —
    from a plant's measured inputs and output.

    How: a fuzzy relational model of the healthy plant is identified from fault-free data (`fit`).  The
    FRSMO (fuzzy relational sliding-mode observer) runs that model beside the plant and pushes its output
    error to zero with a switching injection on the input the fault enters; the injection, low-pass
    filtered, is the fault estimate f_hat (`estimate`; `monitor` for a unit watched day after day, `fleet`
    for many).  OLFES (on-line learning fault estimation scheme, --online) alternates model identification
    stages, which update the model as the operating point drifts, with fault estimation stages; without it
    the model stays as fitted.  `demo` runs the main story, `reproduce` the paper's figures and tables.
    """
    ctx.ensure_object(dict)["debug"] = debug
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(message)s")


def _export_reading_options(whose):
    """The options that read ``whose`` files over the model's [reading] table (io.trendlog.UNIT_READING_KEYS):
    time column, time zone, stamp format, encoding, delimiter, decimal."""
    def add(cmd):
        for opt in reversed((
            click.option("--time-column", default=None,
                         help=f"The name of {whose} time column over the model's [reading] time_column: one model "
                              "for exports that head it differently.  Default: the model's."),
            click.option("--time-zone", default=None,
                         help=f"The time zone of {whose} stamps (IANA, e.g. America/Chicago) over the model's "
                              "[reading] time_zone: one model for units in several zones.  Default: the model's."),
            click.option("--time-format", default=None,
                         help=f"The format of {whose} stamps: strftime (e.g. '%d/%m/%Y %H:%M' for day first), or "
                              "'excel' (serial days) or 'unix-ms' for numbers, over the model's [reading] "
                              "time_format.  Default: the model's."),
            click.option("--encoding", default=None,
                         help=f"The text encoding of {whose} CSV files (e.g. cp1252) over the model's [reading] "
                              "encoding.  Default: the model's (utf-8 unless it says otherwise)."),
            click.option("--delimiter", default=None,
                         help=f"The character between {whose} cells (e.g. ';') over the model's [reading] "
                              "delimiter.  Default: the model's (a comma unless it says otherwise)."),
            click.option("--decimal", type=click.Choice([".", ","]), default=None,
                         help=f"The decimal mark of {whose} numbers over the model's [reading] decimal.  Default: "
                              "the model's (a point unless it says otherwise)."))):
            cmd = opt(cmd)
        return cmd
    return add


@main.command()
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="out", show_default=True,
              help="Directory for demo.png, demo.csv and demo.json.")
@click.option("--plant", type=click.Choice(["coil", "hammerstein"]), default="coil", show_default=True,
              help="coil: the cooling-coil fouling story; hammerstein: the paper's Table 1 benchmark case.")
@click.option("--days", type=_POSITIVE, default=730.0, show_default=True, help="coil: simulated days of fouling.")
@click.option("--schedule", default="two-week", show_default=True,
              help="coil: OLFES schedule (once-only, weekly, two-week, or MI_DAYS,FE_DAYS).")
@click.option("--duration", "duration_s", type=_POSITIVE, default=SEC41_DURATION_S, show_default=True,
              help="hammerstein: simulated time, s.")
def demo(out_dir, plant, days, schedule, duration_s):
    """The main job.  Default: two years of air-side fouling on cooling coil D1 (air flow -12 %/year),
    estimated by the FRSMO with on-line learning (OLFES); picture of actual vs estimated fouling."""
    from .units import DAY_S

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if plant == "hammerstein":
        return _demo_hammerstein(out, duration_s)
    from .experiments.demo import coil_demo
    from .paper import FOULING_REDUCTION_PER_YEAR
    from .presets.coil import TRAIN_DAYS

    t0 = time.perf_counter()
    sched = _schedule_option(schedule, "--schedule")
    if sched is None:
        raise click.BadParameter("the demo learns on line: give once-only, weekly, two-week or MI_DAYS,FE_DAYS",
                                 param_hint="--schedule")
    name = sched.name or schedule
    fe = "the rest" if sched.fe_s is None else f"{sched.fe_s / DAY_S:g} days"
    messages = {
        "train": f"1/3 training the coil model (Eq. 25) on {TRAIN_DAYS} fault-free days of D1 ...",
        "simulate": f"2/3 simulating {days:g} days of D1 with air-side fouling "
                    f"(-{100 * FOULING_REDUCTION_PER_YEAR:g} % of design air flow per year) ...",
        "estimate": f"3/3 estimating it with OLFES ({name}: MI {sched.mi_s / DAY_S:g} day, FE {fe}) ...",
    }
    descriptions = {"simulate": "simulate D1", "estimate": "OLFES"}
    bars = {}

    def on_stage(stage):
        for bar in bars.values():
            bar.close()
        bars.clear()
        click.echo(messages[stage])
        if stage in descriptions:
            bars[stage] = tqdm(total=days, unit="day", desc=descriptions[stage], leave=False)

    try:
        result = coil_demo(days, sched, "D1", on_stage, lambda stage, s: bars[stage].update(s / DAY_S))
    finally:
        for bar in bars.values():
            bar.close()
    result.save(out)
    png = result.plot(out / "demo.png")
    m = result.summary
    click.echo(f"done in {time.perf_counter() - t0:.1f} s")
    click.echo(f"  true air-flow reduction at the end  {m['final_fault']:.4f} of design flow")
    click.echo(f"  estimated                            {m['final_f_hat']:.4f}")
    click.echo(f"  RMSE over the run                    {m['rmse']:.4f}")
    click.echo(f"  mean offset (f_hat - f)              {m['offset']:+.4f}")
    click.echo(f"  picture: {png}")


def _demo_hammerstein(out, duration_s):
    """Table 1 case: Hammerstein plant, incipient actuator fault, sliding-mode estimate."""
    from .experiments.demo import hammerstein_demo

    t0 = time.perf_counter()
    result = hammerstein_demo(duration_s)
    result.save(out)
    png = result.plot(out / "demo.png")
    m = result.summary
    click.echo(f"Hammerstein benchmark, Table 1 settings, {duration_s:g} s simulated in "
               f"{time.perf_counter() - t0:.2f} s")
    click.echo(f"  true fault at end   {m['final_fault']:.6f}")
    click.echo(f"  estimate at end     {m['final_f_hat']:.6f}")
    click.echo(f"  final error         {m['final_error']:.3e}")
    click.echo(f"  mean absolute error {m['mean_abs_error']:.3e}")
    click.echo(f"  RMSE                {m['rmse']:.3e}")
    click.echo(f"  picture: {png}")


@main.command()
@click.option("--design", default="D1", show_default=True, help="Coil subsystem design, D1..D9.")
@click.option("--fault", "fault_name", default="fouling", show_default=True,
              help="Fault scenario: none, fouling, fouling-ua, actuator-drift, actuator-stuck, actuator-slowed, "
                   "sensor-bias, sensor-drift; with --format trend-log: none, fouling, valve-leak, valve-stuck.")
@click.option("--days", type=_POSITIVE, default=730.0, show_default=True, help="Simulated days.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seeds the set-point schedule and noise.")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default="coil.parquet", show_default=True,
              help="Output file, .parquet or .csv.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Also write a PNG (time series up to 3 days, daily statistics beyond).  Default: no picture.")
@click.option("--air-flow", "air_flow", default="1", show_default=True,
              help="Desired air flow, fraction of nominal: a constant, or LO,HI for random 1-6 h steps (a VAV "
                   "fan; use e.g. 0.6,1.05 for training data that excite the air-flow direction).")
@click.option("--no-truth", "no_truth", is_flag=True,
              help="Write only what a trend log holds (time, T_ao, its set point, valve command, commanded air flow, "
                   "inlet conditions): no true fault, no true outlet state.")
@click.option("--daily", is_flag=True,
              help="Write one file per simulated day, OUT's name with -dayNNN added (day001, day002, ...).")
@click.option("--format", "out_format", type=click.Choice(["table", "trend-log"]), default="table", show_default=True,
              help="table: incipient's own columns; trend-log: the coil in building operation (schedule, economiser, "
                   "1-min log; faults none, fouling, valve-leak, valve-stuck) as a vendor's CSV export: local times "
                   "in America/New_York from 3 July 2017, degF, percent, cfm, On/Off, error cells and gaps "
                   "(docs/trend-logs.md).")
@click.option("--start", "start", default=None,
              help="With --format trend-log: the local wall-clock time of the first row, e.g. '2017-07-24 00:00' "
                   "(the season follows it; faults grow from day 5 of the record).  Default: 2017-07-03 00:00.")
def simulate(design, fault_name, days, seed, out_path, plot_path, air_flow, no_truth, daily, out_format, start):
    """Simulate the cooling-coil subsystem in closed loop (10 s records, set point moving 12-30 degC)."""
    from .plants.coil import AirFlowSchedule, CoolingCoilSubsystem
    from .plants.coil.faults import preset
    from .results import rmse
    from .units import DAY_S

    if out_format == "trend-log":
        return _simulate_trend_log(design, fault_name, days, seed, out_path, plot_path, daily, start)
    if start is not None:
        raise click.BadParameter("only with --format trend-log", param_hint="--start")
    if not str(out_path).lower().endswith((".parquet", ".csv")):
        raise click.BadParameter(f"must end in .parquet or .csv, got {out_path!r}", param_hint="--out")
    if plot_path is not None and not str(plot_path).lower().endswith(".png"):
        raise click.BadParameter(f"must end in .png, got {plot_path!r}", param_hint="--plot")
    if not daily:
        _check_out_dir(out_path)
    _check_out_dir(plot_path, "--plot")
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
    duration = round(days * DAY_S / sub.output_step_s) * sub.output_step_s
    t0 = time.perf_counter()
    with tqdm(total=duration / DAY_S, unit="day", desc=f"simulate {sub.design.name}", leave=False) as bar:
        try:
            record = sub.simulate(duration, faults=faults, seed=seed, air_flow=flow,
                                  progress=lambda s: bar.update(s / DAY_S))
        except ValueError as err:
            raise DataError(str(err)) from None
    df = record.to_dataframe()
    written = record.measured() if no_truth else record
    if daily:
        out = Path(out_path)
        out.parent.mkdir(parents=True, exist_ok=True)
        paths = [day.save(out.with_name(f"{out.stem}-day{k:03d}{out.suffix}"))
                 for k, day in enumerate(written.days(DAY_S), start=1)]
        path = f"{paths[0]} ... {paths[-1].name} ({len(paths)} files)"
    else:
        path = written.save(out_path)
    click.echo(f"{sub.design.name}, fault {fault_name}, {days:g} days in {time.perf_counter() - t0:.1f} s -> {path}"
               f" ({len(df):,} rows{', no truth' if no_truth else ''})")
    click.echo(f"  T_ao tracking error (RMS) {rmse(df['t_ao_degc'].to_numpy(), df['t_aod_degc'].to_numpy()):.3f} K;"
               f" air flow {df.m_air_kg_s.iloc[0]:.3f} -> {df.m_air_kg_s.iloc[-1]:.3f} kg/s;"
               f" mean duty {df.q_coil_w.mean() / 1e3:.1f} kW")
    if plot_path:
        from .plotting import plot_coil_record

        plot_coil_record(df, plot_path, title=f"{sub.design.name}, fault: {fault_name}, {days:g} days, seed {seed}")
        click.echo(f"  picture: {plot_path}")


def _local_start(text):
    """``--start`` as 'YYYY-MM-DD HH:MM' (checked here, so that a typo is named, not a pandas trace)."""
    import pandas as pd

    try:
        when = pd.Timestamp(text)
    except (ValueError, TypeError):
        raise click.BadParameter(f"not a date and time: {text!r} (e.g. '2017-07-24 00:00')", param_hint="--start") \
            from None
    if when.tzinfo is not None:
        raise click.BadParameter(f"give the local wall-clock time without a zone, got {text!r}", param_hint="--start")
    return when.strftime("%Y-%m-%d %H:%M")


def _simulate_trend_log(design, fault_name, days, seed, out_path, plot_path, daily, start=None):
    """``simulate --format trend-log``: the building scenario written as a vendor's trend-log CSV."""
    from .plants.coil.trendlog import simulate_trend_log

    if not str(out_path).lower().endswith(".csv"):
        raise click.BadParameter(f"a trend log is a .csv file, got {out_path!r}", param_hint="--out")
    for given, name in ((plot_path, "--plot"), (daily or None, "--daily")):
        if given is not None:
            raise click.BadParameter("not with --format trend-log", param_hint=name)
    _check_out_dir(out_path)
    t0 = time.perf_counter()
    try:
        when = {} if start is None else {"start": _local_start(start)}
        info = simulate_trend_log(out_path, days, fault=fault_name, seed=seed, design=design, **when)
    except ValueError as err:
        raise click.UsageError(str(err)) from None
    click.echo(f"{design}, building operation, fault {fault_name}, {days:g} days in {time.perf_counter() - t0:.1f} s "
               f"-> {out_path} ({info['rows']:,} rows, {len(info['left_out_t_s'])} left out in gaps; local time "
               f"{info['time_zone']} from {info['start']})")


@main.command()
@click.option("--data", "data_paths", type=click.Path(exists=True, dir_okay=False), required=True, multiple=True,
              help="Training data, .csv or .parquet, one row per sample; repeat for several files.  Each file, and "
                   "each stretch of a file between gaps in its t_s column, is a training segment (lags never cross "
                   "a gap).")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False), required=True,
              help="Model configuration (TOML; see the README).")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default="model.npz", show_default=True,
              help="The fitted model (with its configuration and fit report), written under exactly this name.")
@click.option("--validate", "validate_paths", type=click.Path(exists=True, dir_okay=False), multiple=True,
              help="Fault-free data held out for validation and the band (repeatable).  Default: the last "
                   "--validation-fraction of each training segment.")
@click.option("--validation-fraction", type=click.FloatRange(0.0, 0.9), default=0.25, show_default=True,
              help="Share of each training segment held out when no --validate file is given (0: none).")
@click.option("--refine/--no-refine", default=True, show_default=True,
              help="Refine the least-squares confidences for free run (kept only if the held-out free-run error "
                   "falls).")
@click.option("--band-folds", type=click.IntRange(min=1), default=4, show_default=True,
              help="Calibrate the band on this many blocks of the training record (each the held-out share, counted "
                   "back from the end), each estimated with a model fitted without it; 1: the held-out part alone.  "
                   "Not used with --validate (the band comes from those files).")
@click.option("--refit-whole", is_flag=True, default=False, show_default=True,
              help="Once the model's start and the estimator's settings are chosen and the band calibrated (each "
                   "on data its model did not see), fit the kept model again on the whole record, held-out part "
                   "included; the held-out errors and the band then estimate how it does on unseen data.  Not "
                   "used with --validate.  Off by default: on the validation plants it helped on some and hurt on "
                   "others (VALIDATION.md).")
@click.option("--bias-map/--no-bias-map", default=True, show_default=True,
              help="Fit a map of the spurious f_hat on the slow operating point to the band's fault-free runs, kept "
                   "only where it lowers the spurious f_hat of parts of the record it was not fitted on; the "
                   "monitor then reports f_hat less the map's correction, and the band is calibrated on that "
                   "(docs/trust.md).  Needs --band-folds > 1 and no --validate.")
@click.option("--tune", is_flag=True, default=False, show_default=True,
              help="Choose the injection gain, FEF, AaF, sliding surface and relay on a surrogate plant (the "
                   "fitted model with synthetic faults up to [fault] expected_max, on the held-out data); "
                   "settings given in the configuration are kept.  The choice is printed and stored.")
@click.option("--points", "points_path", type=click.Path(exists=True, dir_okay=False), default=None,
              help="The unit's mapping file (.toml or .csv): role or model column -> the trend log's point name; "
                   "kept with the model (docs/trend-logs.md).  Default: none (the points are named like the "
                   "columns or their roles).")
def fit(data_paths, config_path, out_path, validate_paths, validation_fraction, refine, band_folds, refit_whole,
        bias_map, tune, points_path):
    """Identify a fuzzy relational model from data files and check it on held-out data.

    Batch least squares (Eq. 4), a linear ARX yardstick, free-run refinement (from the least-squares
    confidences, and from the ARX model written as an FRM where least squares does not beat it; the best on
    held-out data is kept) and, with a [fault] table, the fault channel's sign check, the estimator's
    settings chosen on a surrogate plant (--tune) and a band calibrated on held-out fault-free data.
    Nothing is written unless the fit succeeds."""
    import warnings

    from .io.fit import fit_files, report_lines, save_fit
    from .trust.fitting import FIT_PHASES

    out = Path(out_path)
    _check_out_dir(out)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with tqdm(total=len(FIT_PHASES), desc="fit", unit="phase", leave=False, disable=None) as bar:
                def progress(phase):
                    bar.set_description(f"fit: {phase}")
                    if phase != FIT_PHASES[0]:
                        bar.update(1)

                cfg, report = fit_files(config_path, data_paths, validate_paths,
                                        {"validation_fraction": validation_fraction, "refine": refine,
                                         "band_folds": band_folds, "refit_whole": refit_whole, "tune": tune,
                                         "bias_map": bias_map},
                                        progress, points=points_path)
        except ValueError as err:  # FaultChannelError among them
            _echo_warnings(caught)
            raise DataError(str(err)) from None
        source = click.get_current_context().get_parameter_source("band_folds")
        if validate_paths and source is click.core.ParameterSource.COMMANDLINE:
            click.echo("note: with --validate the band comes from those files alone (--band-folds is not used)",
                       err=True)
        if validate_paths and refit_whole:
            click.echo("note: with --validate the training files are fitted whole already (--refit-whole is not "
                       "used)", err=True)
    model = report.model
    save_fit(out, cfg, report)
    _echo_warnings(caught)
    span = float(model.variables[model.output].hi - model.variables[model.output].lo)
    click.echo(f"fitted {model.n_rules} rules on {report.n_train_rows:,} rows ({report.n_segments} segment(s)) in "
               f"{time.perf_counter() - t0:.1f} s -> {out}")
    from .faults import FaultTerms

    for line in report_lines(report, span, FaultTerms.from_config(cfg.raw.get("fault"))):
        click.echo(line)
    by_column = getattr(model, "clipped_columns_", None) or {}
    where = "" if not by_column else " (" + ", ".join(f"{c} {k:,}" for c, k in sorted(by_column.items())) + \
        "; each lag of a column counts)"
    click.echo(f"  unvisited rules {int(model.unvisited_.sum())}; values clipped to ranges {model.n_clipped_:,}{where}")


def _echo_warnings(caught):
    """Each distinct warning once (a long record read in batches repeats them), with how often it came."""
    counts = {}
    for w in caught:
        counts[str(w.message)] = counts.get(str(w.message), 0) + 1
    for message, n in counts.items():
        click.echo(f"WARNING: {message}" + (f" ({n} times)" if n > 1 else ""), err=True)


@main.command()
@click.option("--model", "model_path", type=click.Path(exists=True, dir_okay=False), required=True,
              help="A model written by `incipient fit`.")
@click.option("--data", "data_path", type=click.Path(exists=True, dir_okay=False), required=True,
              help="Data to estimate on, .csv or .parquet, with the columns the model was fitted on (a true-fault "
                   "column is optional).")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default="estimates.csv", show_default=True,
              help="Estimates per sample (.csv or .parquet): t_s, f_hat [, f_hat_model: the estimator's own "
                   "f_hat where the fit kept a bias map], stage, residual (y - y_hat), y, filled, valid, f_hat_lo, "
                   "f_hat_hi, at_limit [, fault]; a PNG beside it.")
@click.option("--online", "online", default=None,
              help="On-line learning (OLFES) schedule: once-only, weekly, two-week, or MI_DAYS,FE_DAYS. "
                   "Default: none (fault estimation only, the model is not changed).")
@click.option("--points", "points_path", type=click.Path(exists=True, dir_okay=False), default=None,
              help="This unit's mapping file (.toml or .csv) for a trend log.  Default: the one kept with the "
                   "model, if any.")
@_export_reading_options("the export's")
def estimate(model_path, data_path, out_path, online, points_path, time_column, time_zone, time_format, encoding,
             delimiter, decimal):
    """Estimate the fault size per sample with the FRSMO (optionally with on-line learning), from rest; for a
    unit watched day after day use `incipient monitor`."""
    import warnings

    from .io.tables import count_rows
    from .monitor.unit import estimate_file, spec_from_model_file, unit_time_zone
    from .plotting import plot_monitor
    from .results import error_metrics

    out_path = Path(out_path)
    _check_table_out(out_path)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            spec = spec_from_model_file(model_path, _schedule_option(online), warn_alarm=False, points=points_path,
                                        reading={"time_column": time_column, "time_zone": time_zone,
                                                 "time_format": time_format,
                                                 "encoding": encoding, "delimiter": delimiter, "decimal": decimal})
            # a bar on stderr, only when it is a terminal (none in logs or pipes)
            with tqdm(total=count_rows(data_path), unit="row", desc="estimate", leave=False, unit_scale=True,
                      disable=None) as bar:
                parts, _ = estimate_file(spec, data_path, out_path, progress=bar.update, points=points_path)
        except ValueError as err:
            raise DataError(str(err)) from None
    _echo_warnings(caught)
    t = np.concatenate([p.t_s for p in parts])
    f_hat = np.concatenate([p.f_hat for p in parts])
    truth = np.concatenate([p.fault for p in parts]) if parts[0].has_truth else np.full(len(t), np.nan)
    png = out_path.with_suffix(".png")
    every = max(len(t) // 20_000, 1)
    full = {k: np.concatenate([getattr(p, k) for p in parts]) for k in ("valid", "at_limit", "f_hat_lo", "f_hat_hi")}
    cat = {k: np.concatenate([getattr(p, k) for p in parts])[::every] for k in ("stage", "residual")}
    plot_monitor(t[::every], f_hat[::every], cat["stage"], cat["residual"], png, fault=truth[::every],
                 title=f"{Path(data_path).name}: fault estimate" + (f" (OLFES {online})" if online else ""),
                 band=(full["f_hat_lo"][::every], full["f_hat_hi"][::every]), valid=full["valid"][::every],
                 label=_fault_terms(spec).axis_label(), scale=_fault_terms(spec).scale,
                 time_zone=unit_time_zone(spec))
    click.echo(f"{len(t):,} samples in {time.perf_counter() - t0:.1f} s -> {out_path}, {png}")
    run_offs = [r for p in parts for r in p.run_offs]
    if run_offs:
        from .monitor.unit import unit_clock

        click.echo(_run_off_line(run_offs, unit_clock(spec)))
    if online:
        from .learning.olfes import updates_text

        click.echo("  on-line learning: " + (updates_text([u for p in parts for u in p.updates]) or
                                           "no MI stage ended in these data (nothing learned)"))
    for line in _trust_lines(f_hat, full, spec):
        click.echo(line)
    known = np.isfinite(truth)
    if known.any():
        m = error_metrics(t[known], truth[known], f_hat[known], float(t[known][0]))
        line = (f"  true fault at end {truth[known][-1]:.4g}; RMSE {m['rmse']:.4g} over every sample (held ones "
                f"included); mean absolute error {m['mean_abs_error']:.4g}")
        sel = known & full["valid"]
        if sel.any() and not sel.all():
            v = error_metrics(t[sel], truth[sel], f_hat[sel], float(t[sel][0]))
            line += f"; RMSE {v['rmse']:.4g} over the valid samples"
        click.echo(line)


def _run_off_line(run_offs, when):
    """Where the model ran off (:attr:`~incipient.monitor.MonitorResult.run_offs`), for a terminal: how often,
    the first and the longest stretch, ``when`` writing a time."""
    n = sum(r["samples"] for r in run_offs)
    first = run_offs[0]
    longest = max(run_offs, key=lambda r: r["samples"])
    text = (f"  the model ran off on {n:,} sample(s) in {len(run_offs)} stretch(es), f_hat held there: the first "
            f"from {when(first['t_s'])} to {when(first['t_last_s'])}")
    if longest is not first:
        text += f", the longest ({longest['samples']:,} samples) from {when(longest['t_s'])}"
    return text


def _bound(value):
    """A band's end for a terminal: infinite where f_hat sits at its limit (the band is open there)."""
    if math.isinf(value):
        return f"{'+' if value > 0 else '-'}inf (f_hat at its limit: open)"
    return f"{value:.4g}"


def _trust_lines(f_hat, cols, spec):
    """The estimate's headline with its validity, band and saturation (see ``trust_headline``)."""
    from .monitor.result import band_verdict, trust_headline
    from .monitor.unit import fault_side

    h = trust_headline(f_hat, cols["valid"], cols["at_limit"], cols["f_hat_lo"], cols["f_hat_hi"],
                       side=fault_side(spec.config))
    if h["f_hat"] is None:
        return [f"  final estimate f_hat = {f_hat[-1]:.4g}; WARNING: no sample was valid for fault estimation "
                "(no authority of the fault input, outside the trained region, or still settling)"]
    lines = [f"  final estimate f_hat = {h['f_hat']:.4g} (last valid sample)"]
    if h["f_hat_lo"] is not None:
        verdict = band_verdict(h)
        lines[0] += f", band [{_bound(h['f_hat_lo'])}, {_bound(h['f_hat_hi'])}]: {verdict}"
    if _fault_terms(spec).named:
        lines.insert(0, f"  {_fault_terms(spec).format(h['f_hat'])} (last valid estimate)")
    lines.append(f"  valid {100 * h['valid_fraction']:.0f} % of the time")
    if h["saturated"] and spec.trust is not None:
        lo, hi = spec.trust.reachable
        lines.append(f"  WARNING: {_own(spec)} sat at the edge of its reachable range [{lo:.4g}, {hi:.4g}] for "
                     f"{100 * h['at_limit_fraction']:.1f} % of the valid time: the estimator's limit, not the fault's "
                     "size (raise injection_gain)")
    return lines


def _own(spec):
    """How a line names the f_hat that reaches the estimator's limit: f_hat itself, or with a bias map the
    estimator's own before the map's correction (the f_hat reported can sit well inside the range then)."""
    if spec.trust is not None and spec.trust.bias_map is not None:
        return "the estimator's own f_hat (before the bias map's correction)"
    return "f_hat"


def _fault_terms(spec):
    """How the unit's configuration names its fault (label and unit; a gain fault in %)."""
    from .faults import FaultTerms

    return FaultTerms.from_config((spec.config or {}).get("fault"))


@main.group()
def monitor():
    """Watch a unit day after day: its whole state in one file, updated with each new data file.

    \b
    incipient monitor start  --model M.npz --out UNIT.state [--online SCHEDULE]
    incipient monitor update UNIT.state --data NEW.parquet [--out NEW_EST.csv]
    incipient monitor show   UNIT.state [--json]
    incipient monitor plot   UNIT.state --out UNIT.png
    """


@monitor.command("start")
@click.option("--model", "model_path", type=click.Path(dir_okay=False), required=True,
              help="A model written by `incipient fit` (its configuration gives the estimator settings).")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), required=True,
              help="The unit's state file to create, ending in .state (its history goes to UNIT.history/).")
@click.option("--online", default=None,
              help="On-line learning (OLFES) schedule: once-only, weekly, two-week or MI_DAYS,FE_DAYS. "
                   "Default: none (fault estimation only).")
@click.option("--c1", type=float, default=None,
              help="Override the sliding surface's c1 (S = c1 de/dt + c2 e).  Default: the model's [estimator] c1.")
@click.option("--c2", type=float, default=None, help="Override c2.  Default: the model's [estimator] c2.")
@click.option("--aaf-tau-s", type=float, default=None,
              help="Override the anti-aliasing filter's time constant, s.  Default: the model's [estimator] "
                   "aaf_tau_s.")
@click.option("--fef-tau-s", type=float, default=None,
              help="Override the fault estimation filter's time constant, s (slower for faults that grow over "
                   "days).  Default: the model's [estimator] fef_tau_s.")
@click.option("--injection-gain", type=float, default=None,
              help="Override G_n, the injection gain.  Default: the model's [fault] injection_gain.")
@click.option("--points", "points_path", type=click.Path(exists=True, dir_okay=False), default=None,
              help="This unit's mapping file (.toml or .csv) for its trend logs: role or model column -> the export's "
                   "point name; replaces the one kept with the model (docs/trend-logs.md).  Default: the model's.")
@click.option("--fault-column", default=None,
              help="The fault channel (an input column or 'output'), for a model fitted without a [fault] table.  "
                   "Default: the model's [fault] column.")
@click.option("--fault-gain", type=float, default=None,
              help="D of x = x_0 + D f (or x_0 (1 + D f)).  Default: the model's [fault] gain (1).")
@click.option("--fault-kind", type=click.Choice(["offset", "gain"]), default=None,
              help="How the fault enters its channel.  Default: the model's [fault] kind (offset).")
@click.option("--fault-direction", type=click.Choice(["both", "positive", "negative"]), default=None,
              help="The sign the fault can take ('positive' for a share lost or a leak): alarms on that side only, "
                   "the forecast's limit on it, and f_hat outside the band on the other side said as the model's "
                   "error.  Default: the model's [fault] direction (both).")
@click.option("--max-gap-s", type=float, default=60.0, show_default=True,
              help="Gaps up to this long are bridged by interpolation; longer ones restart the estimator with "
                   "f_hat held.  A model that reads trend logs uses its [reading] max_gap_s instead.")
@click.option("--alarm-threshold", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="Raise an alarm when the band's bound nearest zero stays beyond +-this (fault units).  Default: "
                   "the band's half-width (no alarm when the model has no band).")
@click.option("--alarm-clear", type=click.FloatRange(min=0.0), default=None,
              help="Clear it when that bound is back within this of zero (hysteresis).  Default: half the threshold.")
@click.option("--alarm-persistence-h", type=click.FloatRange(min=0.0, max=1e6), default=12.0, show_default=True,
              help="Valid hours the threshold must be exceeded without a break to raise the alarm.")
@click.option("--alarm-clear-h", type=click.FloatRange(min=0.0, max=1e6), default=None,
              help="Valid hours within the clear level to clear it.  Default: the persistence time.")
@_export_reading_options("this unit's exports'")
@click.option("--force", is_flag=True, help="Overwrite an existing unit (its history is cleared).")
def monitor_start(model_path, out_path, online, c1, c2, aaf_tau_s, fef_tau_s, injection_gain, points_path,
                  fault_column, fault_gain, fault_kind, fault_direction, max_gap_s, alarm_threshold, alarm_clear, alarm_persistence_h,
                  alarm_clear_h, time_column, time_zone, time_format, encoding, delimiter, decimal, force):
    """Create a unit to monitor from a fitted model (with its alarm rule: docs/report.md).

    A model fitted without a [fault] table gets its fault channel here (--fault-column, --fault-gain,
    --fault-kind, --fault-direction, --injection-gain); it then has no fit-time channel check and no band."""
    import warnings

    if not str(out_path).endswith(".state"):
        raise click.BadParameter(f"a unit state file must end in .state, got {Path(out_path).name!r}",
                                 param_hint="--out")

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec, path = _start(model_path, out_path, online, force, max_gap_s, points_path,
                            {"c1": c1, "c2": c2, "aaf_tau_s": aaf_tau_s, "fef_tau_s": fef_tau_s,
                             "injection_gain": injection_gain, "fault_column": fault_column, "fault_gain": fault_gain,
                             "fault_kind": fault_kind, "fault_direction": fault_direction},
                            {"threshold": alarm_threshold, "clear": alarm_clear,
                             "persistence_s": alarm_persistence_h * 3600.0,
                             "clear_s": None if alarm_clear_h is None else alarm_clear_h * 3600.0},
                            {"time_column": time_column, "time_zone": time_zone, "time_format": time_format,
                             "encoding": encoding,
                             "delimiter": delimiter, "decimal": decimal})
    _echo_warnings(caught)
    sched = spec.schedule
    click.echo(f"started {path}: {spec.output} from {', '.join(spec.inputs)}, fault on "
               f"{spec.estimator.fault_channel!r}; "
               + ("fault estimation only" if sched is None else f"OLFES {sched.name or online}"))
    band = None if spec.trust is None else spec.trust.band
    click.echo("  alarm: " + (_no_alarm_text(band) if spec.alarm is None else
                              _alarm_rule_text(spec.alarm, band is not None)))
    if spec.alarm is not None and band is not None:
        from .monitor.unit import alarm_reach

        need = spec.alarm.f_hat_level(band.half_width)
        terms = _fault_terms(spec)
        user = f" ({terms.format(need)})" if terms.named else ""
        if need > alarm_reach(spec.estimator):
            click.echo(f"  so f_hat would have to stay beyond {spec.alarm.signed(need)}{user}, which it cannot reach short of its "
                       f"limit ({alarm_reach(spec.estimator):.4g}): this alarm cannot be raised; give a lower "
                       "--alarm-threshold")
        else:
            click.echo(f"  so f_hat must stay beyond {spec.alarm.signed(need)}{user} (the threshold plus the band's half-width, "
                       f"{band.half_width:.4g}) to raise it; a smaller fault can show outside the band without an "
                       "alarm (--alarm-threshold sets the level)")


def _start(model_path, out_path, online, force, max_gap_s, points, overrides, alarm, reading):
    from .monitor.unit import spec_from_model_file, start_unit

    try:
        spec = spec_from_model_file(model_path, _schedule_option(online), overrides, max_gap_s=max_gap_s,
                                    alarm=alarm, points=points, reading=reading)
        path = start_unit(spec, out_path, force=force)
    except (ValueError, OSError) as err:
        raise DataError(str(err)) from None
    return spec, path


def _no_alarm_text(band):
    """Why a unit watches no alarm: it has no band, or its default would need f_hat beyond its reach."""
    if band is None:
        return "none (the model has no band: give --alarm-threshold)"
    from .monitor.alarms import unarmed_text

    return unarmed_text(arm=": give --alarm-threshold to watch anyway")


def _alarm_rule_text(a, has_band):
    """One line on an AlarmSpec: what it compares (``has_band``: the unit has a band), its side, levels and
    times."""
    from .monitor.alarms import compared_text

    return (f"raised when {compared_text(has_band)} stays beyond {a.signed(a.threshold)}{a.side_text} for "
            f"{a.persistence_s / 3600:g} valid h, cleared within +-{a.clear:.4g} for "
            f"{a.clear_s / 3600:g} valid h (threshold: {a.basis})")


@monitor.command("update")
@click.argument("state_path", type=click.Path(dir_okay=False))
@click.option("--data", "data_path", type=click.Path(dir_okay=False), required=True,
              help="New data, .csv or .parquet: rows after the last the unit has seen.")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default=None,
              help="Also write the new rows' estimates here (.csv or .parquet).  Default: none (they go to the "
                   "unit's history only).")
@click.option("--wait", "wait_s", type=float, default=60.0, show_default=True,
              help="Seconds to wait for another update of the same unit to finish.")
def monitor_update(state_path, data_path, out_path, wait_s):
    """Estimate the new rows, append them to the unit's history and save its state (all or nothing)."""
    import warnings

    from .monitor.unit import update_unit

    _check_table_out(out_path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            # a bar on stderr, only when it is a terminal (none in a cron job's log)
            with tqdm(unit="row", desc="update", leave=False, unit_scale=True, disable=None) as bar:
                s = update_unit(state_path, data_path, out_path, wait_s=wait_s, progress=bar.update)
        except (ValueError, OSError, RuntimeError) as err:
            raise DataError(str(err)) from None
    _echo_warnings(caught)
    u = s["update"]
    click.echo(f"{state_path}: +{u['rows']:,} samples ({s['days_seen']:.2f} days seen), f_hat {s['f_hat']:.4g}, "
               f"stage {s['stage']}" + (f", {len(u['restarts'])} restart(s) after gaps" if u["restarts"] else ""))
    if u["mi_stages"]:
        from .learning.olfes import updates_text

        click.echo("  on-line learning: " + updates_text(u["mi_updates"]))
    from .trust.saturation import SATURATION_MAX_FRACTION

    saturated = u["at_limit_fraction"] > SATURATION_MAX_FRACTION
    if not (saturated or u["run_offs"] or u["restarts"]):
        return
    from .monitor.store import load_unit
    from .monitor.unit import unit_clock

    spec = load_unit(state_path).spec  # the unit's settings, read once for the lines below
    when = unit_clock(spec)
    if saturated:
        from .trust.saturation import reachable_range

        lo, hi = reachable_range(spec.estimator)
        click.echo(f"  WARNING: {_own(spec)} sat at the edge of its reachable range [{lo:.4g}, {hi:.4g}] for "
                   f"{100 * u['at_limit_fraction']:.1f} % of this update's valid time: the estimator's limit, not "
                   "the fault's size (a model far off in free run, or a fault beyond expected_max)")
    if u["run_offs"]:
        click.echo(_run_off_line(u["run_offs"], when))
    if u["restarts"]:
        from .monitor.unit import unit_time_zone
        from .units import time_text

        longest = max(u["restarts"], key=lambda e: e["gap_s"])
        # to the second, in the unit's zone (a record's own seconds as seconds and days: time_text)
        at = time_text(longest["t_s"], unit_time_zone(spec))
        click.echo(f"  the longest gap: {longest['gap_s'] / 3600:.3g} h without data, before "
                   f"{at}; the estimator restarted after it, f_hat held"
                   + (" (a day or more: a file skipped? data of that time can no longer be added, the unit "
                      "refuses data earlier than what it has seen)" if longest["gap_s"] >= 86400.0 else ""))


@monitor.command("show")
@click.argument("state_path", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def monitor_show(state_path, as_json):
    """Print the unit's current f_hat, stage, samples and time seen, and metrics if it has a truth history."""
    from .monitor.store import load_unit
    from .monitor.unit import unit_summary

    try:
        unit = load_unit(state_path)
        s = unit_summary(unit, state_path)
    except (ValueError, OSError) as err:
        raise DataError(str(err)) from None
    if as_json:
        click.echo(json.dumps(s, indent=2, default=float))
        return
    click.echo(f"unit {state_path}")
    f_hat = s["f_hat"] if s["f_hat_last_valid"] is None else s["f_hat_last_valid"]
    now = f"{s['f_hat']:.6g}"
    held = " (no valid sample yet)" if s["f_hat_last_valid"] is None else (
        " (last valid sample" + ("" if now == f"{f_hat:.6g}" else f"; at the last sample {now}") + ")")
    click.echo(f"  f_hat             {f_hat:.6g}{held}")
    from .trust.saturation import at_limit, reachable_range

    reach = reachable_range(unit.spec.estimator)
    own = s["f_hat_last_valid_model"]
    if s["f_hat_last_valid"] is not None and bool(at_limit(own, reach)):  # the estimator's own
        mapped = "" if own == s["f_hat_last_valid"] else f" ({own:.6g})"
        click.echo(f"  WARNING: {_own(unit.spec)}{mapped} is at the edge of its reachable range [{reach[0]:.4g}, "
                   f"{reach[1]:.4g}]: the estimator's limit, not the fault's size")
    if _fault_terms(unit.spec).named:
        click.echo("  fault             " + ("no valid estimate yet" if s["f_hat_last_valid"] is None else
                                          _fault_terms(unit.spec).format(f_hat)))
    learned = "" if not s["mi_stages_done"] else ("; the model in use was learned on line" if s["model_learned"] else
                                                  "; no update kept: the fitted model is in use")
    click.echo(f"  stage             {s['stage']} ({s['stage_samples_done']} samples in; {s['mi_stages_done']} MI "
               f"stages done{learned})")
    click.echo(f"  samples seen      {s['samples']:,} ({s['days_seen']:.2f} days)")
    from .monitor.unit import unit_clock

    when = unit_clock(unit.spec)
    click.echo(f"  last sample at    {'-' if s['last_t_s'] is None else when(s['last_t_s'])}")
    click.echo(f"  gaps              {s['filled_samples']} samples bridged, {s['restarts']} restarts; "
               f"{s['dropped_rows']} rows dropped")
    trust = s["spec"].get("trust")
    if s["valid_fraction"] is not None:
        click.echo(f"  valid             {100 * s['valid_fraction']:.0f} % of the samples")
    if s.get("beyond_trained") and s["valid_samples"]:
        from .report.unit import _pct

        click.echo("  extrapolated      valid samples beyond the range the fit's fault-free data covered (the model "
                   "extrapolates there): " + ", ".join(f"{c} {k:,} ({_pct(k / s['valid_samples'])} of the valid)"
                                                       for c, k in s["beyond_trained"].items()))
    band_now = s.get("band_in_use")  # the band the estimates carry now (without the map once a model is learned)
    if band_now:
        h = band_now["half_width"]
        from .monitor.unit import fault_side

        side = fault_side(unit.spec.config)  # the [fault] direction's sign
        verdict = "a fault: outside the band" if abs(f_hat) > h else "inside the band: no fault detectable"
        if abs(f_hat) > h and side and f_hat * side < 0:
            kind = "positive" if side > 0 else "negative"
            verdict = (f"outside the band on the side a fault of this kind cannot take ({kind} only): the model's "
                       "error there, not a fault")
        click.echo(f"  band              +-{h:.4g} (calibrated on fault-free data): {verdict}")
        if trust.get("bias_map") and not band_now["bias_map"]:
            click.echo("  bias map          not applied: the model in use is one an MI update learned (f_hat is "
                       "the estimator's own; the band is the one the fit calibrated without the map)")
        if band_now["bias_map"]:
            click.echo(f"  bias map          f_hat is the estimator's less the model's error mapped at fit (it "
                       f"lowered the spurious f_hat by {100 * trust['bias_map']['gain']:.0f} % on unseen data)")
    band_hw = band_now["half_width"] if band_now else None
    _echo_alarm(s.get("alarm"), when, band_hw)
    if s.get("forecast") is not None:
        click.echo(f"  forecast          {s['forecast']['sentence']} (trend of the daily means of the last "
                   f"{s['forecast']['window_days']:g} days)")
        from .monitor.alarms import pending_text

        pending = pending_text(s.get("alarm"), s["forecast"], "f_hat")
        if pending:
            click.echo(f"                    {pending}")
    if "metrics" in s:
        m = s["metrics"]
        click.echo(f"  against the truth RMSE {m['rmse']:.4g}, mean absolute error {m['mean_abs_error']:.4g}, "
                   f"final error {m['final_error']:.4g}")


def _echo_alarm(alarm, when=None, band_half_width=None):
    when = when or (lambda t: f"day {float(t) / 86_400.0:.2f}")
    if alarm is None:
        from .monitor.alarms import unarmed_text

        click.echo("  alarm             " + ("none configured" if band_half_width is None else
                                           unarmed_text(arm=": give --alarm-threshold at monitor start")))
        return
    if alarm["active"]:
        since = alarm["raised_at_t_s"]
        now = f"ACTIVE ({'positive' if alarm['active'] > 0 else 'negative'} fault) since {when(since)}"
    elif alarm["pending_s"]:
        now = f"not active; beyond the threshold for {alarm['pending_s'] / 3600:.1f} valid h (confirming)"
    else:
        now = "not active"
    from .monitor.alarms import AlarmSpec

    rule = AlarmSpec.from_dict(alarm["rule"])
    if not alarm["active"] and band_half_width is not None:  # outside the band is not yet an alarm: say the level
        now += f" (raised once f_hat stays beyond {rule.signed(rule.f_hat_level(band_half_width))})"
    click.echo(f"  alarm             {now}")
    click.echo(f"    rule            {_alarm_rule_text(rule, band_half_width is not None)}")
    events = alarm.get("events", [])
    for e in events[-5:]:
        click.echo(f"    {e['kind']:<8} {when(e['t_s'])}  bound {e['bound']:.4g} (level {e['level']:.4g})")
    if len(events) > 5:
        click.echo(f"    ... {len(events) - 5} earlier event(s) (--json lists all)")


@monitor.command("plot")
@click.argument("state_path", type=click.Path(dir_okay=False))
@click.option("--out", "out_path", type=click.Path(dir_okay=False), required=True, help="PNG to write.")
def monitor_plot(state_path, out_path):
    """Picture of the unit's history: f_hat (and the truth if known) and the stages."""
    from .monitor.store import load_unit, read_history
    from .plotting import plot_monitor

    if not str(out_path).lower().endswith(".png"):
        raise click.BadParameter(f"must end in .png, got {out_path!r}", param_hint="--out")
    _check_out_dir(out_path)
    try:
        unit = load_unit(state_path)
    except (ValueError, OSError) as err:
        raise DataError(str(err)) from None
    h = read_history(state_path, unit.parts, columns=["t_s", "f_hat", "stage", "residual", "fault"],
                     optional=("valid", "f_hat_lo", "f_hat_hi"))
    if not len(h):
        raise click.UsageError(f"{state_path} has no history yet: run `incipient monitor update` first")
    every = max(len(h) // 20_000, 1)
    h = h.iloc[::every]
    from .monitor.unit import unit_time_zone

    terms = _fault_terms(unit.spec)  # as estimate's picture: the band, held samples faded, the fault as stated
    band = None
    if "f_hat_lo" in h and "f_hat_hi" in h and np.isfinite(h["f_hat_lo"].to_numpy(dtype=float)).any():
        band = (h["f_hat_lo"].to_numpy(dtype=float), h["f_hat_hi"].to_numpy(dtype=float))
    plot_monitor(h["t_s"].to_numpy(), h["f_hat"].to_numpy(), h["stage"].to_numpy(), h["residual"].to_numpy(),
                 out_path, fault=h["fault"].to_numpy(), title=f"{Path(state_path).stem}: fault estimate",
                 band=band, valid=h["valid"].to_numpy(dtype=bool) if "valid" in h else None,
                 label=terms.axis_label(), scale=terms.scale,
                 time_zone=unit_time_zone(unit.spec))
    click.echo(f"picture: {out_path}")


@main.command()
@click.argument("state_path", type=click.Path(dir_okay=False))
@click.option("--out", "out_path", type=click.Path(dir_okay=False), required=True,
              help="The HTML page to write (self-contained: opens without a network).")
@click.option("--limit", type=float, default=None,
              help="The fault size the forecast is for (e.g. a cleaning limit, in the fault's units; negative for a "
                   "negative fault).  Default: the f_hat at which the unit's alarm is raised.")
@click.option("--window-days", type=_POSITIVE, default=28.0, show_default=True,
              help="Days of history the forecast's trend is fitted over.")
def report(state_path, out_path, limit, window_days):
    """One HTML page on a monitored unit: the fault estimate with its band and alarm threshold over time, the
    alarm events, the forecast, data coverage, model quality and the settings (docs/report.md)."""
    from .report import write_unit_report

    if not str(out_path).lower().endswith((".html", ".htm")):
        raise click.BadParameter(f"must end in .html, got {Path(out_path).name!r}", param_hint="--out")
    _check_out_dir(out_path)
    if limit is not None and (limit == 0 or not np.isfinite(limit)):
        raise click.BadParameter(f"must be a finite, non-zero fault size, got {limit!r}", param_hint="--limit")
    try:
        path, rep = write_unit_report(state_path, out_path, limit=limit, window_days=window_days)
    except (ValueError, OSError) as err:
        raise DataError(str(err)) from None
    alarm = rep.alarm
    click.echo(f"report: {path}")
    click.echo("  alarm: " + ("not configured" if alarm is None else
                              "ACTIVE" if alarm["active"] else "none active") + f" ({len(rep.events)} event(s))")
    click.echo("  forecast: " + ("no limit given" if rep.forecast is None else rep.forecast.sentence()))


@main.group()
def fleet():
    """Many units at once: each unit's monitor update a dask task (a LocalCluster in this process by default,
    an existing cluster with --scheduler); a summary ranked by f_hat.  Manifest format: docs/fleet.md.

    \b
    incipient fleet update   MANIFEST --out FLEET_DIR [--scheduler ADDRESS] [--workers N]
    incipient fleet show     FLEET_DIR [--unit ID] [--top N] [--json]
    incipient fleet simulate --units N --days D --out DIR [--daily] [--models per-design|shared]
    """


@fleet.command("update")
@click.argument("manifest_path", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), required=True,
              help="The fleet directory: units/<id>.state and history, summary.parquet (created if needed).")
@click.option("--scheduler", default=None,
              help="Address of an existing dask scheduler (tcp://HOST:8786). Default: a LocalCluster in this process.")
@click.option("--workers", type=int, default=None,
              help="LocalCluster: worker processes (default: one per core). With --scheduler: wait for that many.")
@click.option("--wait", "wait_s", type=float, default=60.0, show_default=True,
              help="Seconds a unit's update waits for another update of the same unit.")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
@click.pass_context
def fleet_update(ctx, manifest_path, out_dir, scheduler, workers, wait_s, no_progress):
    """Update every unit of MANIFEST from its data files (new rows only) and write the summary; exit 1 if a
    unit failed (each fails alone, its error in the summary)."""
    from .fleet.commands import update_command

    try:
        _, code = update_command(manifest_path, out_dir, scheduler=scheduler, workers=workers, echo=click.echo,
                                 progress=not no_progress, wait_s=wait_s)
    except (ValueError, OSError, RuntimeError) as err:
        raise DataError(str(err)) from None
    ctx.exit(code)


@fleet.command("show")
@click.argument("fleet_dir", type=click.Path(file_okay=False))
@click.option("--unit", "unit_id", default=None,
              help="Show this unit: its summary row and its state.  Default: the units ranked by f_hat.")
@click.option("--top", type=int, default=20, show_default=True, help="Units listed, by rank.")
@click.option("--all", "show_all", is_flag=True, help="List every unit.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def fleet_show(fleet_dir, unit_id, top, show_all, as_json):
    """Print the last run's summary (units ranked by f_hat), or one unit."""
    from .fleet.commands import show_command

    try:
        show_command(fleet_dir, unit=unit_id, top=None if show_all else top, as_json=as_json, echo=click.echo)
    except (ValueError, OSError) as err:
        raise DataError(str(err)) from None


@fleet.command("report")
@click.argument("fleet_dir", type=click.Path(file_okay=False))
@click.option("--out", "out_path", type=click.Path(dir_okay=False), required=True, help="The page to write (.html).")
@click.option("--unit-pages", is_flag=True,
              help="Also write every unit's own report beside the page (OUT-units/ID.html), linked from its row.")
def fleet_report(fleet_dir, out_path, unit_pages):
    """One HTML page on the fleet's last run: alarms, forecasts and failures counted, the units' estimates
    drawn, one row per unit by rank (docs/fleet.md)."""
    from .report import write_fleet_report
    from .report.fleet import SOON_DAYS

    if not str(out_path).lower().endswith((".html", ".htm")):
        raise click.BadParameter(f"must end in .html, got {Path(out_path).name!r}", param_hint="--out")
    _check_out_dir(out_path)
    try:
        path, rep = write_fleet_report(fleet_dir, out_path, unit_pages=unit_pages)
    except (ValueError, OSError) as err:
        raise DataError(str(err)) from None
    c = rep.counts
    click.echo(f"{path}: {c['units']} units, {c['alarms']} active alarm(s), {c['soon']} forecast within {SOON_DAYS:g} days, "
               f"{c['failed']} failed" + (f"; {sum(1 for r in rep.rows if r['page'])} unit pages" if unit_pages else ""))


@fleet.command("simulate")
@click.option("--units", "n_units", type=int, required=True, help="Units in the fleet.")
@click.option("--days", type=float, required=True, help="Simulated days per unit.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), required=True, help="Directory to write.")
@click.option("--seed", type=int, default=0, show_default=True, help="The fleet's seed (each unit's is recorded).")
@click.option("--daily", is_flag=True, help="One data file a day per unit.")
@click.option("--models", type=click.Choice(["per-design", "shared"]), default="per-design", show_default=True,
              help="A model per design, or the README's D1 model for every unit.")
@click.option("--designs", default=None, help="Designs to draw from, e.g. D1,D3 (default D1-D9).")
@click.option("--train-days", type=float, default=None,
              help="Days of fault-free data the models are fitted on (default 28; a fit takes about a minute then). "
                   "A shorter record fits faster but calibrates a narrower band: expect false alarms.")
@click.option("--sample-time", "sample_time_s", type=float, default=None,
              help="Seconds between samples, a whole multiple of 10 (default 10, the paper's; 60 is a building "
                   "trend log's minute).  The models are fitted at the same rate.")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
def fleet_simulate(n_units, days, out_dir, seed, daily, models, designs, train_days, sample_time_s, no_progress):
    """Simulate a fleet of coil units with random faults: data files, truth apart, a manifest and models."""
    from .fleet.commands import simulate_command

    try:
        simulate_command(n_units, days, out_dir, seed=seed, daily=daily, models=models,
                         designs=None if designs is None else [d.strip() for d in designs.split(",") if d.strip()],
                         train_days=train_days, sample_time_s=sample_time_s, echo=click.echo,
                         progress=not no_progress)
    except (ValueError, OSError) as err:
        raise DataError(str(err)) from None


@main.command("config")
@click.option("--schema", "show_schema", is_flag=True, help="Print every table and key of a model configuration.")
@click.option("--roles", "show_roles", is_flag=True,
              help="Print the point roles (Brick classes) a [columns] entry's role = ... may name.")
@click.argument("config_path", required=False, type=click.Path(dir_okay=False))
def config_command(show_schema, show_roles, config_path):
    """Check a model configuration file (TOML), or with --schema print the schema it must follow (--roles: the
    point roles a column may name)."""
    if show_roles:
        from .io.points import BRICK_ROLES

        for role in sorted(BRICK_ROLES):
            click.echo(role)
        return
    from .io.schema import schema_reference

    if show_schema or config_path is None:
        click.echo(schema_reference())
        return
    from .io import load_config

    try:
        cfg = load_config(config_path)
    except (ValueError, OSError) as err:
        raise DataError(str(err)) from None
    click.echo(f"{config_path}: valid; output {cfg.output!r} from {', '.join(cfg.input_columns)}; "
               f"{cfg.model().n_rules} rules")


STUDY_IDS = ["fig9", "fig10", "fig11", "fig12", "fig13", "table4", "frm-hammerstein", "frm-two-tank", "fig14",
             "fig15", "table6", "coil-actuator"]


@main.command()
@click.argument("study", type=click.Choice(STUDY_IDS + ["all"]))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="out", show_default=True,
              help="Directory for <id>.png, <id>.csv and <id>.json (created if needed).")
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
        click.echo(json.dumps(result.headline(), default=float))



@main.command()
@click.option("--plant", "plants", multiple=True,
              help="A validation plant (repeatable; see docs/validation-plants.md).  Default: all of them.")
@click.option("--days", type=_POSITIVE, default=None,
              help="Days of the faulty test record and of its fault-free twin.  Default: 56 (8 with --smoke).")
@click.option("--train-days", type=_POSITIVE, default=None,
              help="Days of the fault-free training record (another seed).  Default: 28 (3 with --smoke).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="out/validation", show_default=True,
              help="Directory for validation.csv, .json, .png and validation-series.csv (created if needed).")
@click.option("--smoke", is_flag=True, help="Tiny records (a check of the pipeline for CI, not numbers to report).")
@click.option("--tune/--no-tune", default=True, show_default=True,
              help="Fit as 'fit --tune' does (the estimator's settings chosen from each configuration's "
                   "expected_max), or with the configurations' settings as written.")
@click.option("--refit-whole", is_flag=True, default=False, show_default=True,
              help="Fit as 'fit --refit-whole' does (the kept model refitted on the whole training record).")
@click.option("--bias-map/--no-bias-map", default=True, show_default=True,
              help="Fit as 'fit --bias-map' does (the fit may keep a map of the spurious f_hat), or without it.")
def validate(plants, days, train_days, out_dir, smoke, tune, refit_whole, bias_map):
    """The validation study: each validation plant fitted with its example configuration on a fault-free
    record, then estimated (FE alone and OLFES two-week) on a faulty record and on its fault-free twin; RMSE
    against the truth, valid time, band, band coverage on the twin, saturation, against the project's validation
    targets (VALIDATION.md).  The estimator's settings are chosen as by 'fit --tune' unless --no-tune."""
    from .plants.validation import plant_names
    from .plotting import plot_validation
    from .studies.validation import SMOKE, ValidationSettings, run_validation

    unknown = [p for p in plants if p not in plant_names()]
    if unknown:
        raise click.BadParameter(f"unknown plant(s) {', '.join(unknown)}; known: {', '.join(plant_names())}",
                                 param_hint="--plant")
    base = {**ValidationSettings().to_dict(), **(SMOKE if smoke else {})}
    base.update({k: v for k, v in (("days", days), ("train_days", train_days)) if v is not None})
    settings = ValidationSettings(**{**base, "plants": tuple(plants) or None, "tune": tune, "refit_whole": refit_whole,
                                     "bias_map": bias_map})
    result = run_validation(settings, progress=lambda name: click.echo(f"{name} ...", err=True))
    paths = result.save(out_dir)
    png = plot_validation(result, Path(out_dir) / "validation.png")
    for line in result.table_lines():
        click.echo(line)
    click.echo(f"-> {paths['csv']}, {paths['json']}, {png}")
