"""``update_fleet``: every unit of a manifest updated from its data files as ``dask.distributed`` tasks.

The fleet directory::

    FLEET_DIR/units/<id>.state         each unit as `incipient monitor` keeps it (created on its first update
    FLEET_DIR/units/<id>.history/      from the manifest's model), history parts beside it
    FLEET_DIR/summary.parquet          the last run's summary, ranked by f̂ (incipient.fleet.summary)
    FLEET_DIR/runs/<run id>/           the run's journals while it runs (removed when it has finished)

The client reads the manifest, finds the data files, reads each unit's points mapping file (its bytes go
with the unit's task), sends each distinct model to every worker once (a worker plugin,
:mod:`incipient.fleet.plugin`: restarted workers get it too), prepares the workers (kernels loaded from
numba's cache), cuts the units into tasks (:mod:`incipient.fleet.plan`), submits them and collects the
outcomes.  A task that fails as a whole (its worker died more often than the scheduler allows) is
resubmitted unit by unit, so that only the unit that kills its worker fails.  A worker that dies mid-task costs nothing but time: the scheduler runs the task
again elsewhere, and the units it had finished are not updated twice (:mod:`incipient.fleet.tasks`).
"""

import shutil
import time
import uuid
from pathlib import Path

from .manifest import FleetManifest
from .plan import TARGET_TASK_S, estimate_cost_s, estimate_rows, plan_batches
from .summary import SUMMARY_FILE, FleetResult
from .tasks import UnitOutcome, UnitTask, model_key, update_units, warm_worker, worker_memory_mb

__all__ = ["update_fleet", "unit_state_path", "UNITS_DIR", "RUNS_DIR"]

UNITS_DIR = "units"
RUNS_DIR = "runs"
#: times a task is run again after it raised (a worker dying is counted by the scheduler apart)
TASK_RETRIES = 1


def unit_state_path(fleet_dir, unit_id):
    return Path(fleet_dir) / UNITS_DIR / f"{unit_id}.state"


def update_fleet(manifest, fleet_dir, scheduler=None, workers=None, client=None, progress=None,
                 target_task_s=TARGET_TASK_S, units_per_task=None, wait_s=60.0):
    """Update every unit of ``manifest`` (a :class:`FleetManifest` or its path) in ``fleet_dir``.

    Parameters
    ----------
    scheduler : str or None
        Address of an existing dask scheduler; None starts a LocalCluster in this process.
    workers : int or None
        LocalCluster: worker processes (default: the cores).  Existing cluster: wait for that many.
    client : distributed.Client or None
        Use this client (and its cluster) instead; it is left open.
    progress : callable(n_units_done) or None
        Called as units finish (with the number just finished).
    target_task_s, units_per_task : batching (:func:`incipient.fleet.plan.plan_batches`).
    wait_s : float
        How long a unit's update waits for its lock.

    Returns a :class:`FleetResult`, also written to ``fleet_dir/summary.parquet``.
    """
    from .cluster import fleet_client

    t_start = time.perf_counter()
    if not isinstance(manifest, FleetManifest):
        manifest = FleetManifest.load(manifest)
    if not len(manifest):
        from .errors import ManifestError

        raise ManifestError(f"{manifest.path or 'the manifest'} has no units")
    fleet_dir = Path(fleet_dir)
    if fleet_dir.exists() and not fleet_dir.is_dir():
        raise NotADirectoryError(f"{fleet_dir} is not a directory")
    (fleet_dir / UNITS_DIR).mkdir(parents=True, exist_ok=True)
    run_id = time.strftime("%Y%m%dT%H%M%S") + "-" + uuid.uuid4().hex[:8]
    run_dir = (fleet_dir / RUNS_DIR / run_id).resolve()
    run_dir.mkdir(parents=True)

    models, keys = {}, {}
    for m in manifest.models():
        raw = Path(m).read_bytes()
        keys[m] = model_key(raw)
        models[keys[m]] = raw
    points = {p: Path(p).read_bytes() for p in manifest.points_files()}  # read once; they travel with the tasks
    tasks = []
    for u in manifest:
        files, missing = u.files()
        tasks.append(UnitTask(u.id, str(unit_state_path(fleet_dir, u.id).resolve()),
                              tuple(str(Path(f).resolve()) for f in files), tuple(missing), keys[u.model],
                              str(Path(u.model).resolve()), u.online, u.max_gap_s, u.estimator,
                              estimate_rows(files), points_path=u.points, points_bytes=points.get(u.points),
                              alarm=u.alarm, reading=u.reading, cost_s=estimate_cost_s(files)))
    t_planned = time.perf_counter()

    outcomes = {}
    try:
        with fleet_client(scheduler, workers, client) as (c, info):
            t_ready = time.perf_counter()
            from .plugin import ModelsPlugin

            plugin = f"incipient-fleet-models-{run_id}"
            c.register_plugin(ModelsPlugin(models), name=plugin)  # every worker gets each model once
            first = tasks[0]
            existing = next((t.state_path for t in tasks[:20] if Path(t.state_path).exists()), None)
            try:
                warm = list(c.run(warm_worker, first.model_key, first.model_path, existing).values())
            except Exception as err:  # a model that cannot be read: every new unit will say so
                warm = [{"error": f"{type(err).__name__}: {err}"}]
            t_warm = time.perf_counter()
            n_workers = max(len(c.scheduler_info()["workers"]), 1)
            batches = plan_batches(tasks, n_workers, target_task_s, units_per_task)
            outcomes, stats = _run(c, batches, str(run_dir), wait_s, progress, run_id)
            t_done = time.perf_counter()
            try:
                peaks = c.run(worker_memory_mb)
            except Exception:
                peaks = {}
            try:
                c.unregister_worker_plugin(plugin)
            except Exception:
                pass
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)
        try:
            (fleet_dir / RUNS_DIR).rmdir()
        except OSError:
            pass
    ordered = tuple(outcomes[t.id] for t in tasks)
    compute = sum(o.seconds for o in ordered)
    run_s = t_done - t_warm
    run = {"run_id": run_id, "manifest": manifest.path, "fleet_dir": str(fleet_dir), "cluster": info["kind"],
           "scheduler": info["address"], "n_workers": n_workers, "units": len(tasks),
           "rows_estimated": sum(t.rows for t in tasks), "tasks": len(batches), **stats,
           "timing": {"plan_s": t_planned - t_start, "cluster_start_s": t_ready - t_planned,
                      "warm_s": t_warm - t_ready, "run_s": run_s, "total_s": time.perf_counter() - t_start,
                      "compute_s": compute,
                      "overhead_fraction": max(0.0, 1.0 - compute / (n_workers * run_s)) if run_s > 0 else 0.0},
           "workers": warm, "worker_peak_mb": max(peaks.values()) if peaks else None,
           "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    result = FleetResult(ordered, run)
    result.save(fleet_dir / SUMMARY_FILE)
    return result


def _run(client, batches, run_dir, wait_s, progress, run_id):
    """Submit the batches, collect outcomes; a batch that fails whole is resubmitted unit by unit."""
    from distributed import as_completed

    counter = iter(range(10**9))

    def submit(batch):
        fut = client.submit(update_units, batch, run_dir, wait_s,
                            key=f"fleet-update-{run_id}-{next(counter):06d}", pure=False, retries=TASK_RETRIES)
        pending[fut.key] = batch
        return fut

    pending = {}
    futures = as_completed([submit(b) for b in batches])
    outcomes, resubmitted = {}, 0
    for fut in futures:
        batch = pending.pop(fut.key)
        try:
            got = [UnitOutcome.from_dict(d) for d in fut.result()]
        except Exception as err:  # the task failed whole: its worker died too often, or worse
            if len(batch) > 1:
                for t in batch:
                    futures.add(submit([t]))
                    resubmitted += 1
                fut.release()
                continue
            got = [UnitOutcome.failure(batch[0].id, err)]
        fut.release()
        for o in got:
            outcomes[o.unit] = o
        if progress is not None:
            progress(len(got))
    return outcomes, {"resubmitted_units": resubmitted}
