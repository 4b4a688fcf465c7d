"""What ``incipient fleet update|show|simulate`` do, as plain functions (the click commands in
:mod:`incipient.cli` only parse options and call these).  Each prints through ``echo`` and raises a named
error (:mod:`incipient.fleet.errors`, ValueError or OSError) for bad input."""

import json
import math
from pathlib import Path

__all__ = ["update_command", "show_command", "simulate_command", "format_summary"]


def _bar(total, desc, unit, enabled):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=False, disable=not enabled)


def update_command(manifest_path, out_dir, scheduler=None, workers=None, echo=print, progress=True,
                   target_task_s=None, units_per_task=None, wait_s=60.0):
    """``incipient fleet update``: returns ``(FleetResult, exit code)``: 0 when no unit failed, 1 otherwise
    (the summary is written either way)."""
    from .manifest import FleetManifest
    from .plan import TARGET_TASK_S
    from .update import update_fleet

    manifest = FleetManifest.load(manifest_path)
    where = "a LocalCluster" if scheduler is None else f"the cluster at {scheduler}"
    echo(f"{len(manifest)} units from {manifest_path}; running on {where} ...")
    with _bar(len(manifest), "fleet update", "unit", progress) as bar:
        result = update_fleet(manifest, out_dir, scheduler=scheduler, workers=workers, progress=bar.update,
                              target_task_s=TARGET_TASK_S if target_task_s is None else target_task_s,
                              units_per_task=units_per_task, wait_s=wait_s)
    for line in format_summary(result, Path(out_dir), top=5):
        echo(line)
    return result, (1 if result.failed else 0)


def format_summary(result, fleet_dir, top=20):
    """Lines of text: the run, the units ranked by f̂ (``top`` of them; None for all), the failed units."""
    from ..monitor.alarms import unarmed_text

    c = result.counts()
    run = result.run
    t = run.get("timing", {})
    lines = [f"fleet {fleet_dir}: {len(result)} units: {c['updated']} updated, {c['up-to-date']} up to date, "
             f"{c['failed']} failed"]
    if t:
        lines.append(f"  run {run.get('run_id')} on {run.get('n_workers')} worker(s) ({run.get('cluster')}, "
                     f"{run.get('scheduler')}): {t.get('total_s', 0):.1f} s, of which units {t.get('run_s', 0):.1f} s "
                     f"in {run.get('tasks')} task(s); worker peak {run.get('worker_peak_mb') or float('nan'):.0f} MB")
    ranked = result.ranked()
    shown = ranked if top is None else ranked[:top]
    w = max([16, *(len(o.unit) for o in shown)])  # the unit column as wide as the longest id shown
    if shown:
        lines.append(f"  {'rank':>4}  {'unit':<{w}} {'status':<10} {'f_hat':>10}  {'stage':<5} {'alarm':<6} "
                     f"{'days':>8}  note")
    for i, o in enumerate(shown):
        rank = f"{i + 1:>4}" if o.f_hat is not None and math.isfinite(o.f_hat) else f"{'-':>4}"
        f_hat = "-" if o.f_hat is None else f"{o.f_hat:.4g}"
        alarm = "-" if o.alarm is None else ("ACTIVE" if o.alarm else "no")  # '-': no alarm rule
        note = (o.error_type or "") if o.status == "failed" else (
            f"+{o.rows_added:,} rows" + (f", {o.files_skipped} file(s) seen before" if o.files_skipped else "")
            + (f", {len(o.warnings)} warning(s)" if o.warnings else "")
            + (f", {o.alarms_raised} alarm(s) raised so far" if o.alarms_raised else "")
            + (f", alarm {unarmed_text()}" if o.unarmed else ""))
        lines.append(f"  {rank}  {o.unit:<{w}} {o.status:<10} {f_hat:>10}  {o.stage or '-':<5} {alarm:<6} "
                     f"{o.days_seen:>8.2f}  {note}")
    if top is not None and len(ranked) > top:
        lines.append(f"  ... {len(ranked) - top} more (incipient fleet show {fleet_dir} --top N)")
    warned = [o for o in ranked if o.status != "failed" and o.warnings]
    if warned:
        names = ", ".join(o.unit for o in warned[:5]) + (f" and {len(warned) - 5} more" if len(warned) > 5 else "")
        lines.append(f"  {len(warned)} unit(s) with warnings ({names}): incipient fleet show {fleet_dir} --unit ID "
                     "lists them")
    for o in result.failed:
        lines.append(f"  FAILED {o.unit}: {o.error_type}: {o.error}")
    return lines


def show_command(fleet_dir, unit=None, top=20, as_json=False, echo=print):
    """``incipient fleet show``: the summary of the last run, or one unit (its summary row and its state)."""
    from .summary import read_summary

    result = read_summary(fleet_dir)
    if unit is None:
        if as_json:
            rows = [o.to_dict() for o in result.ranked()]
            echo(json.dumps({"run": result.run, "units": rows}, indent=2, default=_plain))
        else:
            for line in format_summary(result, Path(fleet_dir), top=top):
                echo(line)
        return result
    from ..monitor.store import load_unit
    from ..monitor.unit import unit_clock, unit_summary
    from .update import unit_state_path

    outcome = result.unit(unit)  # UnknownUnitError names it
    path = unit_state_path(fleet_dir, unit)
    stored = load_unit(path) if path.exists() else None
    state = None if stored is None else unit_summary(stored, path)
    when = None if stored is None else unit_clock(stored.spec)
    if as_json:
        echo(json.dumps({"summary": outcome.to_dict(), "state": state}, indent=2, default=_plain))
        return outcome
    rank = next((i + 1 for i, o in enumerate(result.ranked()) if o.unit == unit), None)
    echo(f"unit {unit} (rank {rank} of {len(result)} by f_hat) in {fleet_dir}")
    echo(f"  last run         {outcome.status}" + (f": {outcome.error_type}: {outcome.error}" if outcome.error else
                                                  f", +{outcome.rows_added:,} rows from {outcome.files_applied} file(s)"))
    for w in outcome.warnings:
        echo(f"  warning          {w}")
    if state is None:
        echo("  no state yet (the unit is created by its first successful update)")
        return outcome
    if state["f_hat_last_valid"] is None:
        echo(f"  f_hat            {state['f_hat']:.6g} (no valid sample yet)")
    else:
        echo(f"  f_hat            {state['f_hat_last_valid']:.6g} (last valid sample)")
    echo(f"  stage            {state['stage']} ({state['mi_stages_done']} MI stages done)")
    last = "-" if state["last_t_s"] is None else when(state["last_t_s"])
    echo(f"  samples seen     {state['samples']:,} ({state['days_seen']:.2f} days), last at {last}")
    echo(f"  gaps             {state['filled_samples']} samples bridged, {state['restarts']} restarts, "
         f"{state['dropped_rows']} rows dropped")
    alarm = state.get("alarm")
    if alarm is None:
        from ..monitor.alarms import unarmed_text

        echo("  alarm            " + ("none (the model has no band and the manifest no alarm threshold)"
                                      if not state.get("band_in_use") else
                                      unarmed_text(arm="; the manifest's alarm threshold arms one")))
    else:
        from ..monitor.alarms import AlarmSpec

        rule = AlarmSpec.from_dict(alarm["rule"])
        now = "not active" if not alarm["active"] else \
            f"ACTIVE ({'positive' if alarm['active'] > 0 else 'negative'} fault) since {when(alarm['raised_at_t_s'])}"
        echo(f"  alarm            {now}; raised beyond {rule.signed(rule.threshold)}{rule.side_text} for "
             f"{rule.persistence_s / 3600:g} valid h (threshold: {rule.basis})")
    echo(f"  state            {path} ({state['history_parts']} history part(s))")
    return outcome


def simulate_command(units, days, out_dir, seed=0, daily=False, models="per-design", designs=None, train_days=None,
                     sample_time_s=None, echo=print, progress=True):
    """``incipient fleet simulate``: a :class:`~incipient.fleet.simulate.SimulatedFleet`."""
    from ..plants.coil import DESIGNS
    from .simulate import simulate_fleet

    n_models = 1 if models == "shared" else min(int(units), len(set(designs or DESIGNS)))
    every = "" if sample_time_s is None else f", a sample every {sample_time_s:g} s"
    echo(f"simulating {units} units x {days:g} days ({models} model{'s' if models == 'per-design' else ''}{every}) "
         f"-> {out_dir} ...")
    if n_models >= 1:
        echo(f"  fitting {n_models} model(s) as `incipient fit` does (held-out days, band): about a minute each")
    with _bar(units, "simulate", "unit", progress) as bar:
        def fitting(design):
            bar.set_description(f"fitting the {design} model")

        def simulated(n):
            bar.set_description("simulate")
            bar.update(n)

        sim = simulate_fleet(out_dir, units, days, seed=seed, daily=daily, models=models, designs=designs,
                             progress=simulated, fitting=fitting,
                             **({} if train_days is None else {"train_days": train_days}),
                             **({} if sample_time_s is None else {"sample_time_s": sample_time_s}))
    kinds = {}
    for u in sim.units:
        kinds[u["fault"]] = kinds.get(u["fault"], 0) + 1
    echo(f"{len(sim.units)} units in {sim.seconds:.1f} s: " + ", ".join(f"{v} {k}" for k, v in sorted(kinds.items())))
    echo(f"  manifest {sim.manifest}; models {', '.join(str(p) for p in sim.models.values())}")
    echo(f"  truth {sim.truth} (and {Path(out_dir) / 'truth'}/<id>.parquet), kept apart from the data")
    return sim


def _plain(v):
    if hasattr(v, "item"):
        return v.item()
    return str(v)
