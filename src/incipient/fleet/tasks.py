"""The work a fleet worker does: module-level functions (picklable by reference) that update units from
their data files through :func:`incipient.monitor.unit.update_unit`, one unit at a time, each alone.

Exactly once, under retries.  A task may run more than once: the worker running it dies and the scheduler
gives it to another, or it is resubmitted.  Three things make that safe:

- every data file is applied all or nothing (the monitor's update), under the unit's lock;
- before applying a file its time range is compared with the last sample the unit has seen: a file the
  unit has seen whole is skipped, a file that straddles it is an error (:class:`DataOverlapError`), so a
  file an earlier attempt applied is never applied again;
- each unit keeps a journal for the run (``RUN_DIR/<id>.json``, written atomically): the unit's figures
  before the run's first attempt, then its outcome.  A later attempt finds the outcome and returns it, or
  finds the figures and counts what the run added from them, so a unit is reported once, with what the
  run did to it, whichever attempt finished it.
"""

import json
import os
import socket
import time
import warnings
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

__all__ = ["UnitTask", "UnitOutcome", "update_units", "update_one", "warm_worker", "worker_memory_mb",
           "data_time_range", "install_models", "remove_models", "model_key", "FleetWarning", "STATUSES"]

#: a unit's status after a run: new rows estimated / nothing new in its data / an error (in ``error``)
STATUSES = ("updated", "up-to-date", "failed")
#: a time within this fraction of a sample of another counts as equal
_TOL = 1e-6


class FleetWarning(UserWarning):
    """Something about a unit the fleet handled by its stated rule (a manifest setting an existing unit
    does not take)."""


@dataclass(frozen=True)
class UnitTask:
    """What a worker needs to update one unit: its id, state file, data files (resolved on the client),
    the patterns that named nothing, and the settings to create it with (model by key; the points mapping
    file's bytes, read on the client, with its path there for messages; alarm settings as in the manifest,
    :data:`~incipient.fleet.manifest.ALARM_KEYS`)."""

    id: str
    state_path: str
    files: tuple
    missing: tuple = ()
    model_key: str = ""
    model_path: str = ""
    online: str | None = None
    max_gap_s: float = 60.0
    estimator: tuple = ()
    rows: int = 0  # rows in its files (an estimate, for batching)
    cost_s: float | None = None  # its update's estimated seconds (fleet.plan.estimate_cost_s), for batching
    points_path: str | None = None
    points_bytes: bytes | None = None
    alarm: tuple = ()
    reading: tuple = ()


@dataclass(frozen=True)
class UnitOutcome:
    """What a run did to one unit, and where the unit stands (one row of the fleet summary)."""

    unit: str
    status: str
    f_hat: float | None = None
    stage: str | None = None
    samples: int = 0
    days_seen: float = 0.0
    last_t_s: float | None = None
    time_zone: str | None = None
    rows_added: int = 0
    files_applied: int = 0
    files_skipped: int = 0
    mi_stages_added: int = 0
    restarts_added: int = 0
    created: bool = False
    attempts: int = 1
    seconds: float = 0.0
    worker: str = ""
    warnings: tuple = ()
    error: str | None = None
    error_type: str | None = None
    alarm: bool | None = None
    unarmed: bool = False
    alarms_raised: int = 0
    forecast_days: float | None = None
    forecast: str | None = None

    def to_dict(self):
        d = asdict(self)
        d["warnings"] = list(self.warnings)
        return d

    @classmethod
    def from_dict(cls, d):
        d = dict(d)
        d["warnings"] = tuple(d.get("warnings") or ())
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})

    @classmethod
    def failure(cls, unit, err, **kw):
        return cls(unit, "failed", error=f"{err}", error_type=type(err).__name__, **kw)


# ---------------------------------------------------------------------------------------------- per worker
#: model key -> model file bytes (installed by the run's worker plugin), model key -> model file on this
#: worker, mapping file key -> mapping file on this worker, (key, settings) -> MonitorSpec.  A worker builds
#: each spec once.
_MODELS = {}
_MODEL_FILES = {}
_POINTS_FILES = {}
_SPECS = {}
_MODEL_DIR = []


def model_key(raw):
    """The key of a model: the start of the SHA-256 of its file's bytes."""
    import hashlib

    return hashlib.sha256(raw).hexdigest()[:16]


def install_models(models):
    """Keep ``models`` (key -> model file bytes) in this process for the tasks that name them."""
    _MODELS.update(models)


def remove_models(models):
    for k in models:
        _MODELS.pop(k, None)


def _model_bytes(task):
    """The task's model: installed on this worker, or else read from its file (checked against the key)."""
    raw = _MODELS.get(task.model_key)
    if raw is None:
        raw = Path(task.model_path).read_bytes()
        if model_key(raw) != task.model_key:
            raise ValueError(f"the model file {task.model_path} changed while the fleet was running")
        _MODELS[task.model_key] = raw
    return raw


def _work_dir():
    """This process's folder for the model and mapping files it writes (removed when it exits)."""
    if not _MODEL_DIR:
        import atexit
        import shutil
        import tempfile

        _MODEL_DIR.append(tempfile.mkdtemp(prefix="incipient-fleet-models-"))
        atexit.register(shutil.rmtree, _MODEL_DIR[0], True)
    return Path(_MODEL_DIR[0])


def _model_file(key, raw):
    if key not in _MODEL_FILES:
        p = _work_dir() / f"{key}.npz"
        p.write_bytes(raw)
        _MODEL_FILES[key] = p
    return _MODEL_FILES[key]


def _points_file(task):
    """The task's mapping file written from its bytes on this worker (under its own name, in a folder of its
    hash), or None; ``spec_from_model_file`` reads a mapping from a path."""
    if task.points_bytes is None:
        return None
    key = model_key(task.points_bytes)
    if key not in _POINTS_FILES:
        d = _work_dir() / f"points-{key}"
        d.mkdir(exist_ok=True)
        p = d / Path(task.points_path or "points.toml").name
        p.write_bytes(task.points_bytes)
        _POINTS_FILES[key] = p
    return _POINTS_FILES[key]


def _spec(task):
    from ..io.points import PointError
    from ..monitor import schedule_from_text
    from ..monitor.unit import spec_from_model_file
    from .manifest import alarm_keywords

    points_key = None if task.points_bytes is None else model_key(task.points_bytes)
    key = (task.model_key, task.online, task.max_gap_s, task.estimator, points_key, task.alarm, task.reading)
    if key not in _SPECS:
        path = _model_file(task.model_key, _model_bytes(task))
        points = _points_file(task)
        try:
            _SPECS[key] = spec_from_model_file(path, schedule_from_text(task.online), dict(task.estimator),
                                               max_gap_s=task.max_gap_s, alarm=alarm_keywords(task.alarm),
                                               points=points, reading=dict(task.reading))
        except PointError as err:  # name the mapping file as the manifest does, not this worker's copy
            raise PointError(str(err).replace(str(points), str(task.points_path))) from None
    return _SPECS[key]


def _worker_name():
    return f"{socket.gethostname()}:{os.getpid()}"


def worker_memory_mb():
    """Peak resident memory of this process so far, MB: the high-water mark of its address space (Linux
    ``VmHWM``; ``ru_maxrss`` elsewhere, which on Linux also counts the parent's memory at the fork that
    started a spawned worker)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _kernel_cache_counts():
    """(loaded from numba's cache, compiled) signatures over incipient's kernels in this process."""
    import importlib
    import pkgutil

    from .. import kernels

    hits = misses = 0
    for info in pkgutil.iter_modules(kernels.__path__):
        mod = importlib.import_module(f"{kernels.__name__}.{info.name}")
        for v in vars(mod).values():
            st = getattr(v, "stats", None)
            if st is not None and hasattr(st, "cache_hits"):
                hits += sum(st.cache_hits.values())
                misses += sum(st.cache_misses.values())
    return hits, misses


def warm_worker(model_key=None, model_path=None, state_path=None):
    """Prepare a worker: import what a task needs, then run one whole unit update (a unit of a few synthetic
    rows, in a temporary folder) so that the compiled kernels are loaded (from numba's cache:
    ``kernels_compiled`` counts those that had to be compiled instead) and every first-use cost is paid.
    The unit's settings come from ``state_path`` (an existing unit: no filter design, so scipy.signal is
    not imported) or else from the model.  Returns the worker's start-up figures."""
    import tempfile

    t0 = time.perf_counter()
    try:
        import psutil

        age = time.time() - psutil.Process().create_time()
    except Exception:  # pragma: no cover - psutil comes with distributed
        age = float("nan")
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..monitor import FaultMonitor
    from ..monitor.store import load_unit, save_unit
    from ..monitor.unit import update_unit

    t1 = time.perf_counter()
    if state_path is not None and Path(state_path).exists():
        spec = load_unit(state_path).spec
    else:  # the warm unit's own settings (the default alarm among them): its warnings are nobody's
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            spec = _spec(UnitTask("warm", "", (), model_key=model_key, model_path=model_path))
    model = spec.model
    n = 60
    table = {c: np.full(n, 0.5 * (model.variables[c].lo + model.variables[c].hi)) for c in (spec.output, *spec.inputs)}
    table[spec.time_column] = spec.sample_time_s * np.arange(1, n + 1)
    with tempfile.TemporaryDirectory(prefix="incipient-fleet-warm-") as d:
        unit = Path(d) / "warm.state"
        save_unit(unit, spec, FaultMonitor(spec).start())
        pq.write_table(pa.table(table), Path(d) / "warm.parquet")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            update_unit(unit, Path(d) / "warm.parquet")
    t2 = time.perf_counter()
    hits, misses = _kernel_cache_counts()
    return {"worker": _worker_name(), "pid": os.getpid(), "process_age_s": age, "import_s": t1 - t0,
            "first_update_s": t2 - t1, "warm_s": t2 - t0, "kernels_loaded": hits, "kernels_compiled": misses,
            "peak_mb": worker_memory_mb()}


# ---------------------------------------------------------------------------------------------- data files
def data_time_range(path, column="t_s"):
    """(first, last) time of a data file, from the Parquet statistics when they are there (no data read),
    else from the time column alone.  Errors name the file."""
    from .errors import DataFileError, MissingDataError

    path = Path(path)
    if not path.is_file():
        raise MissingDataError(f"no such data file: {path}")
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        import pyarrow.parquet as pq

        try:
            pf = pq.ParquetFile(path)
        except Exception as err:
            raise DataFileError(f"{path}: not a readable Parquet file ({err})") from None
        names = pf.schema_arrow.names
        if column not in names:
            raise DataFileError(f"{path.name} has no time column {column!r} (a fleet unit's data need it to tell "
                                f"new rows from rows already seen; has {names})")
        md = pf.metadata
        if md.num_rows == 0:
            raise DataFileError(f"{path} has no rows")
        j = names.index(column)
        first = md.row_group(0).column(j).statistics
        last = md.row_group(md.num_row_groups - 1).column(j).statistics
        if (first is not None and last is not None and first.has_min_max and last.has_min_max
                and first.physical_type == "DOUBLE"):
            lo, hi = float(first.min), float(last.max)
            if np.isfinite(lo) and np.isfinite(hi):
                return lo, hi
        t = pf.read(columns=[column]).column(column).to_numpy()
    elif suffix == ".csv":
        from ..io.tables import read_columns

        try:
            t = next(read_columns(path, [column]))[column]
        except ValueError as err:
            raise DataFileError(f"{path.name} has no usable time column {column!r} ({err})") from None
    else:
        raise DataFileError(f"a data file must be .parquet or .csv, got {path.name!r}")
    from ..io.tables import time_seconds

    t = time_seconds(t, column)  # datetimes as seconds, as the monitor reads them
    if t.size == 0:
        raise DataFileError(f"{path} has no rows")
    ok = np.isfinite(t)
    if not ok.any():
        raise DataFileError(f"{path}: the time column {column!r} has no finite value")
    return float(t[ok][0]), float(t[ok][-1])


def _time_range(path, spec):
    """(first, last) sample time of one of a unit's files: :func:`data_time_range` of a plain table, or for a
    unit that reads trend logs the first and last complete sample of the file on the model's grid, read by
    the model's [reading] rules and point mapping (the file is read twice then: here and in the update)."""
    from ..io.trendlog import uses_trend_log

    if not uses_trend_log(spec.config or {}):
        return data_time_range(path, spec.time_column)
    import warnings

    from ..io.trendlog import read_trend_log
    from .errors import DataFileError, MissingDataError

    if not Path(path).is_file():
        raise MissingDataError(f"no such data file: {path}")
    from ..io.points import PointError

    wanted = [spec.output, *spec.inputs, *spec.extra_columns]
    optional = [spec.truth_column] if spec.truth_column else []
    cov = [c for c in wanted if ((spec.config or {}).get("columns") or {}).get(c, {}).get("cov")]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the update reads the file again and warns then
            try:
                log = read_trend_log(path, spec.config, wanted, optional)
            except PointError:
                if not cov:
                    raise
                log = None
            if cov and (log is None or not log.complete.any()):
                # a change-of-value point with no reading in this file (it did not change that day) is held from
                # the file before, which is not read here: the range is the other columns' (the update says
                # whether there is a reading to hold)
                log = read_trend_log(path, spec.config, [c for c in wanted if c not in cov], optional)
    except (ValueError, OSError) as err:  # the reader's messages mostly name the file already
        name = Path(path).name
        raise DataFileError(str(err) if str(err).startswith(name) else f"{name}: {err}") from None
    # the complete samples, which are what an update applies (an incomplete one at either end, such as a
    # truncated last line, is left out there: counted here, it would make the file look unseen for ever)
    t = log.t_s[log.complete]
    if not t.size:
        raise DataFileError(f"{path} has no complete samples (every sample lacks a value of a model column)")
    return float(t[0]), float(t[-1])


# ---------------------------------------------------------------------------------------------- journal
#: a unit's trend-log files' sample-time ranges, kept beside its history (``UNIT.history/file-ranges.json``)
RANGES_NAME = "file-ranges.json"
#: how those ranges are taken (part of the cache's key: ranges kept by an earlier rule are read again)
RANGES_RULE = "complete samples"


def _time_ranges(files, spec, state_path):
    """:func:`_time_range` of each of ``files``, in order.  A trend log has to be read whole for its range;
    for a unit that reads them, the ranges are kept in ``UNIT.history/file-ranges.json`` under the file's
    size, modification and change times and inode (and the unit's configuration and the package's
    version, whose reading rules made them), so a daily run over a growing list of files reads each old
    file once, not once a day.  A file whose stat changed is read again, entries of files no longer listed
    are dropped, and the cache is only ever a shortcut: a missing, unreadable or malformed one is rebuilt.
    """
    from ..io.trendlog import uses_trend_log
    from ..monitor.store import _package_version, history_dir

    if not uses_trend_log(spec.config or {}):
        return [_time_range(f, spec) for f in files]  # Parquet statistics, or the time column alone
    path = history_dir(state_path) / RANGES_NAME
    config = model_key(json.dumps([_package_version(), RANGES_RULE, spec.config], sort_keys=True,
                                  default=str).encode())
    try:
        cache = _read_json(path) or {}
        known = dict(cache["files"]) if isinstance(cache, dict) and cache.get("config") == config else {}
    except (OSError, ValueError, KeyError, TypeError):
        known = {}
    out, kept = [], {}
    for f in files:
        key = str(Path(f).resolve())
        try:
            st = os.stat(f)
            stamp = [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino]
        except OSError:
            stamp = None
        hit = known.get(key)
        try:
            if stamp is not None and hit is not None and list(hit[:4]) == stamp:
                out.append((float(hit[4]), float(hit[5])))
                kept[key] = hit
                continue
        except (TypeError, ValueError, IndexError):
            pass  # a malformed entry: read the file
        r = _time_range(f, spec)  # raises for a missing or bad file, naming it
        out.append(r)
        if stamp is not None:
            kept[key] = [*stamp, r[0], r[1]]
    if kept != known:
        try:
            path.parent.mkdir(exist_ok=True)
            _write_json(path, {"config": config, "files": kept})
        except OSError:
            pass  # a shortcut only
    return out


def _read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        return None


def _write_json(path, obj):
    """Write a journal entry under a temporary name and rename it into place: a reader sees the old entry or
    the new one, never a part (the journal only has to outlive a worker, not the machine: no fsync)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(json.dumps(obj, default=float))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _load(state_path):
    """The unit (None when it does not exist yet)."""
    from ..monitor.store import load_unit

    return load_unit(state_path) if Path(state_path).exists() else None


def _figures(unit, state_path):
    """The figures an outcome is counted from (None without a unit)."""
    from ..monitor.unit import unit_summary, unit_time_zone

    if unit is None:
        return None
    return {**_pick(unit_summary(unit, state_path, metrics=False)), "time_zone": unit_time_zone(unit.spec)}


def _pick(s):
    # the headline f_hat as `monitor show` and the report give it: the last valid sample's (None before one)
    return {"f_hat": s["f_hat_last_valid"], "stage": s["stage"], "samples": s["samples"], "days_seen": s["days_seen"],
            "last_t_s": s["last_t_s"], "parts": s["history_parts"], "mi_stages_done": s["mi_stages_done"],
            "restarts": s["restarts"]}


def _standing(state_path):
    """(alarm active or None without an alarm rule, unarmed, alarms raised so far, forecast days or None,
    forecast sentence or None) of the unit now; ``unarmed``: no rule although the unit has a band (its default
    threshold was out of reach, :func:`~incipient.monitor.alarms.default_out_of_reach`); the forecast toward the alarm's level
    (:func:`~incipient.monitor.unit.standing_forecast`, from the history's last window, read column by
    column); the raises counted in the unit's events table (cleared ones included: a healthy unit that
    raised and cleared an alarm is not one that never did)."""
    from ..monitor.store import read_events
    from ..monitor.unit import standing_forecast

    unit = _load(state_path)
    if unit is None:
        return None, False, 0, None, None
    if unit.spec.alarm is None:
        return None, unit.spec.trust is not None and unit.spec.trust.band is not None, 0, None, None
    active = bool(unit.state.alarm.active) if getattr(unit.state, "alarm", None) is not None else False
    events = read_events(state_path, unit.parts)
    raised = int((events["kind"] == "raised").sum()) if len(events) else 0
    fc = standing_forecast(state_path, unit)
    if fc is None:
        return active, False, raised, None, None
    return active, False, raised, (float(fc.days) if fc.status == "crossing" else None), fc.sentence()


# ---------------------------------------------------------------------------------------------- the update
def update_units(tasks, run_dir, wait_s=60.0):
    """Update each unit of ``tasks`` (a list of :class:`UnitTask`) in turn; each fails alone.  Returns a
    list of :class:`UnitOutcome` dicts, in order."""
    return [update_one(t, run_dir, wait_s).to_dict() for t in tasks]


def update_one(task, run_dir, wait_s=60.0):
    """Update one unit from its data files, exactly once per run (module docstring)."""
    t0 = time.perf_counter()
    Path(run_dir).mkdir(parents=True, exist_ok=True)
    journal_path = Path(run_dir) / f"{task.id}.json"
    journal = _read_json(journal_path)
    if journal is not None and journal.get("outcome") is not None:
        return UnitOutcome.from_dict(journal["outcome"])  # finished by an earlier attempt
    attempt = 1 if journal is None else int(journal.get("attempt", 1)) + 1
    worker = _worker_name()
    entry = {"attempt": attempt, "worker": worker, "pid": os.getpid(), "before": None, "outcome": None}
    caught = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            unit = _load(task.state_path)
            before = journal["before"] if journal is not None else _figures(unit, task.state_path)
            entry["before"] = before
            _write_json(journal_path, entry)
            outcome = _update(task, unit, before, wait_s)
    except Exception as err:  # the unit fails alone; report where it stands
        try:
            now = _figures(_load(task.state_path), task.state_path)
        except Exception:
            now = None
        before = entry["before"]
        outcome = UnitOutcome.failure(task.id, err, **_counted(before, now),
                                      created=before is None and now is not None)
    outcome = replace(outcome, attempts=attempt, seconds=time.perf_counter() - t0, worker=worker,
                      warnings=tuple(dict.fromkeys(str(w.message) for w in caught)))
    try:
        _write_json(journal_path, {**entry, "outcome": outcome.to_dict()})
    except OSError:
        pass  # the outcome still goes back to the client; a retry would count it again from `before`
    return outcome


def _counted(before, now):
    """Outcome fields from the figures before the run and now."""
    if now is None:
        return {}
    b = before or {"samples": 0, "parts": 0, "mi_stages_done": 0, "restarts": 0}
    return {"f_hat": now["f_hat"], "stage": now["stage"], "samples": now["samples"], "days_seen": now["days_seen"],
            "last_t_s": now["last_t_s"], "time_zone": now.get("time_zone"), "rows_added": now["samples"] - b["samples"],
            "mi_stages_added": now["mi_stages_done"] - b["mi_stages_done"],
            "restarts_added": now["restarts"] - b["restarts"]}


def _settings_notes(spec, task):
    """Warn of manifest settings an existing unit does not take (settings are fixed at its creation)."""
    from ..monitor import schedule_from_text
    from ..monitor.unit import ESTIMATOR_OVERRIDES
    from .manifest import ALARM_FIELDS

    notes = []
    want = schedule_from_text(task.online)
    have = spec.schedule
    if (want is None) != (have is None) or (want is not None and (want.mi_s, want.fe_s) != (have.mi_s, have.fe_s)):
        notes.append(f"online {task.online!r}")
    cfg = spec.config or {}
    from ..io.trendlog import uses_trend_log

    # a unit reading trend logs takes its gap rule from the model's [reading] table, never from the manifest
    if float(spec.max_gap_s) != float(task.max_gap_s) and not uses_trend_log(cfg):
        notes.append(f"max_gap_s {task.max_gap_s!r}")
    for k, v in task.estimator:
        section, name = ESTIMATOR_OVERRIDES[k]
        if cfg.get(section, {}).get(name) != v:
            notes.append(f"estimator.{k} {v!r}")
    if task.points_bytes is not None:
        from ..io.points import load_points

        if load_points(_points_file(task)) != (cfg.get("reading") or {}).get("points"):
            notes.append(f"points {task.points_path!r}")
    for k, v in task.reading:
        if (cfg.get("reading") or {}).get(k) != v:
            notes.append(f"reading.{k} {v!r}")
    for k, v in task.alarm:
        name, scale = ALARM_FIELDS[k]
        if spec.alarm is None or getattr(spec.alarm, name) != v * scale:
            notes.append(f"alarm.{k} {v!r}")
    if notes:
        warnings.warn(f"unit {task.id} keeps the settings it was created with; the manifest's "
                      f"{', '.join(notes)} not applied (start the unit anew to change them)", FleetWarning,
                      stacklevel=2)


def _update(task, unit, before, wait_s):
    from ..monitor import DataOrderError, FaultMonitor
    from ..monitor.store import Unit
    from ..monitor.unit import start_unit, update_unit
    from .errors import DataFileError, DataOverlapError, MissingDataError

    state_path = Path(task.state_path)
    if task.missing:  # before the unit is created: a unit whose files are not there yet is not made
        raise MissingDataError(f"no data file for {', '.join(map(repr, task.missing))}")
    if unit is None:
        spec = _spec(task)
        try:
            start_unit(spec, state_path)
            unit = Unit(spec, FaultMonitor(spec).start(), 0)  # what start_unit saved
        except FileExistsError:  # another attempt created it meanwhile
            unit = _load(state_path)
    elif unit.parts == 0 and unit.state.n_samples == 0:
        # created, but its first update failed (a wrong time format, say): it has seen nothing, so it takes the
        # manifest's settings as they are now (a corrected manifest applies; nothing is lost)
        spec = _spec(task)
        start_unit(spec, state_path, force=True)
        unit = Unit(spec, FaultMonitor(spec).start(), 0)
    else:
        _settings_notes(unit.spec, task)
    dt = unit.spec.sample_time_s
    try:
        ranges = sorted(zip(_time_ranges(task.files, unit.spec, state_path), task.files))
    except (DataFileError, MissingDataError) as err:
        if len(task.files) == 1:
            raise
        # the files go in time order, and a bad one's time is not known: none is applied (one applied past it
        # would leave the bad file's samples behind the unit's last one, to be refused as seen for ever)
        raise type(err)(f"{err} (none of the unit's {len(task.files)} files was applied this run: fix that file "
                        "or take it out of the manifest, and the next run applies them)") from None
    now = _figures(unit, state_path)
    applied = skipped = 0

    def seen(t1):
        return now["last_t_s"] is not None and t1 <= now["last_t_s"] + _TOL * dt

    for (t_first, t_last), f in ranges:
        if seen(t_last):
            skipped += 1
            continue
        if now["last_t_s"] is not None and t_first < now["last_t_s"] + dt * (1 - _TOL):
            from ..monitor.unit import unit_clock

            when = unit_clock(unit.spec)
            raise DataOverlapError(f"{f} holds samples from {when(t_first)} to {when(t_last)}, but the unit has "
                                   f"seen samples up to {when(now['last_t_s'])}: a file must be seen whole or be "
                                   "new (nothing of it was applied)")
        try:
            now = {**now, **_pick(update_unit(state_path, f, wait_s=wait_s))}  # the zone stays the unit's
        except DataOrderError:
            now = _figures(_load(state_path), state_path)
            if seen(t_last):  # applied meanwhile by another attempt of this task
                skipped += 1
                continue
            raise
        applied += 1
    status = "updated" if now["samples"] != (before or {"samples": 0})["samples"] else "up-to-date"
    alarm, unarmed, raised, days, sentence = _standing(state_path)
    return UnitOutcome(task.id, status, files_applied=applied, files_skipped=skipped, created=before is None,
                       alarm=alarm, unarmed=unarmed, alarms_raised=raised, forecast_days=days, forecast=sentence,
                       **_counted(before, now))
