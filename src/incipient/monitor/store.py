"""A monitored unit on disk: its state file, its history, atomic writes and a lock.

``UNIT.state`` is a NumPy ``.npz`` archive read with ``allow_pickle=False`` (format in
``docs/monitor-state.md``): the spec (estimator settings, learning policy, gap rule, the fitted model) and the
state (estimator arrays, schedule phase, held f̂, learned confidences, counters).  ``UNIT.history/`` beside it
holds one Parquet part per update (``part-000001.parquet`` ...); the state records how many parts belong
to it, so a part left by an interrupted update is ignored and overwritten.  Every file is written to a
temporary name, flushed and renamed; the state is renamed last, so an update either happens whole or
not at all.  ``UNIT.state.lock`` serialises updates of one unit across processes.  ``UNIT.history/events.parquet`` holds
the alarm events (raised, cleared), each with the part of the update that produced it; rows of parts above
the state's count (left by an interrupted update) are ignored and dropped by the next update.
"""

import copy
import errno
import functools
import io
import json
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.tables import atomic_path
from ..learning import LearningState, OnlineLearning, Schedule
from ..observers.sliding_mode import EstimatorState, SlidingModeFaultEstimator
from .alarms import EVENT_COLUMNS, AlarmSpec, AlarmState
from .spec import MonitorSpec
from .state import MonitorState

__all__ = ["FORMAT", "VERSION", "StateFileError", "UnitBusyError", "save_unit", "load_unit", "unit_lock",
           "history_dir", "history_parts", "read_history", "Unit", "events_path", "read_events", "write_events"]

FORMAT = "incipient-monitor-state"
VERSION = 1

_POLICY_KEYS = ("mi_covariance", "mi_min_excitation", "mi_max_change", "mi_fault_projection",
                "mi_tie_fault_antecedent", "later_stages", "mi_novel_excitation", "mi_accept",
                "mi_holdout_fraction", "mi_accept_margin", "mi_hold_s", "learn")
#: What a state file written before these policy keys existed ran with (the paper's MI: every update kept,
#: the last FE sample held): such a unit goes on with the policy it was started with.
_POLICY_BEFORE = {"mi_accept": "always", "mi_holdout_fraction": 0.25, "mi_accept_margin": 0.0, "mi_hold_s": 0.0}


class StateFileError(ValueError):
    """A state file that is not one, is of another version, or whose contents do not fit together."""


class UnitBusyError(RuntimeError):
    """Another process is updating this unit."""


@dataclass(frozen=True, eq=False)
class Unit:
    """A unit as stored: its spec, its state and how many history parts belong to it."""

    spec: MonitorSpec
    state: MonitorState
    parts: int = 0


def history_dir(path):
    path = Path(path)
    return path.with_name(path.name.removesuffix(".state") + ".history")


def _model_bytes(model):
    """The fitted model as ``.npz`` bytes, without its GRLS covariance: the monitor never uses it (every MI
    stage starts from ``mi_covariance * I``), and for the coil it would be 2.2 MB of every state file."""
    lean = copy.copy(model)
    lean.P_ = None
    buf = io.BytesIO()
    lean.write_to(buf, extra=getattr(model, "saved_extra_", None))
    return np.frombuffer(buf.getvalue(), dtype=np.uint8)


def _model_from_bytes(raw, where):
    from ..models import FuzzyRelationalModel

    try:
        return FuzzyRelationalModel.read_from(io.BytesIO(raw.tobytes()), "model")
    except Exception as err:  # a damaged embedded model: say where
        raise StateFileError(f"{where}: the embedded model cannot be read ({err})") from None


def _spec_dict(spec):
    ol = spec.learning
    return {"estimator": spec.estimator.to_dict(),
            "learning": {"schedule": None if ol.schedule is None else ol.schedule.to_dict(),
                         **{k: getattr(ol, k) for k in _POLICY_KEYS}},
            "time_column": spec.time_column, "truth_column": spec.truth_column, "max_gap_s": spec.max_gap_s,
            "config": spec.config, "trust": None if spec.trust is None else spec.trust.to_dict(),
            "alarm": None if spec.alarm is None else spec.alarm.to_dict()}


def _spec_from(d, model):
    est = SlidingModeFaultEstimator.from_dict(model, d["estimator"])
    pol = {**_POLICY_BEFORE, **d["learning"]}
    s = pol.pop("schedule")
    schedule = None if s is None else Schedule(s["mi_s"], s["fe_s"], s.get("name", ""))
    trust = None
    if d.get("trust") is not None:  # absent in files written before the validity rule
        from ..trust import EstimateTrust

        trust = EstimateTrust.from_dict(d["trust"], est)
    return MonitorSpec(OnlineLearning(est, schedule=schedule, **pol), time_column=d["time_column"],
                       truth_column=d["truth_column"], max_gap_s=d["max_gap_s"], config=d.get("config"), trust=trust,
                       alarm=AlarmSpec.from_dict(d.get("alarm")))  # absent in files written before alarms


@functools.lru_cache(maxsize=1)
def _package_version():
    """The installed incipient's version, written into every state file (read once per process)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("incipient")
    except PackageNotFoundError:
        return "unknown"


def save_unit(path, spec, state, parts=None):
    """Write spec and state to ``path`` atomically (see the module docstring for the layout).

    ``parts``: how many history parts (``incipient monitor update``'s, :func:`history_parts`) belong to
    the unit.  None (the default) is 0 for a new file, and refuses to overwrite a unit that has parts:
    saved with 0, they would be cut off (the report and the forecast would no longer see them) and the next
    update would overwrite them.  Pass the count the state ends at (``load_unit(path).parts`` when the state
    is that file's, not yet updated further), or save to another file."""
    if parts is None:
        held, readable = _stored_parts(path)
        if held and not readable:
            raise ValueError(f"{path} cannot be read as a unit file, and its history directory "
                             f"{history_dir(path)} holds {held} history part(s): saving without parts= would orphan "
                             "them; move them away first, or save to a new file")
        if held:
            raise ValueError(f"{path} holds a unit with {held} history part(s) written by `incipient monitor update`; "
                             "saving without parts= would cut them off: pass parts=load_unit(path).parts to keep "
                             "them (only for a state those parts end at; rows estimated outside the unit's update "
                             "are not in its history), or save to a new file")
        parts = 0
    ls = state.learning
    learned = ls.model is not spec.model
    es = state.estimator
    buf_y, buf_exog = ls.buffered()
    n_in = len(spec.inputs)
    meta = {"t_next_s": state.t_next_s, "f_hat": state.f_hat, "n_samples": state.n_samples,
            "n_filled": state.n_filled, "n_restarts": state.n_restarts, "n_dropped": state.n_dropped,
            "seq": state.seq, "parts": int(parts), "started": es is not None,
            "estimator_t_s": None if es is None else es.t_s, "stage": ls.stage, "pos": ls.pos,
            "mi_done": ls.mi_done, "held": ls.held, "learned": learned, "settled_from_s": state.settled_from_s,
            "n_valid": state.n_valid, "alarm": state.alarm.to_dict(), "cov_last": state.cov_last,
            "f_hat_valid": state.f_hat_valid,
            "bias": {"z": None if state.bias_z is None else [float(v) for v in state.bias_z],
                     "held": float(state.bias_held), "f_hat_model": state.f_hat_model,
                     "f_hat_valid_model": state.f_hat_valid_model},
            "beyond_trained": {c: int(k) for c, k in state.beyond_trained.items()},
            "learned_counts": [ls.model.n_clipped_, ls.model.n_samples_] if learned else None,
            "saved_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    z = np.zeros(0)
    arrays = {
        "est_model": z if es is None else es.model, "est_rf": z if es is None else es.rf,
        "est_aaf": z if es is None else es.aaf, "est_fef": z if es is None else es.fef,
        "est_mem": z if es is None else es.mem,
        "last_row": z if state.last_row is None else state.last_row,
        "tail_y": ls.tail_y, "tail_exog": ls.tail_exog if ls.tail_exog is not None else np.zeros((0, n_in)),
        "buf_y": buf_y, "buf_exog": buf_exog if buf_exog is not None else np.zeros((0, n_in)),
        "learned_theta": ls.model.theta_ if learned else z, "learned_R": ls.model.R_ if learned else z,
        "learned_excitation": ls.model.excitation_ if learned else z,
        "fe_recent": ls.fe_recent,
    }
    pkg = _package_version()
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, format=np.array(json.dumps({"format": FORMAT, "version": VERSION, "incipient": pkg})),
                     spec=np.array(json.dumps(_spec_dict(spec))), model=_model_bytes(spec.model),
                     state=np.array(json.dumps(meta)), **arrays)
            fh.flush()
    return path


def _stored_parts(path):
    """(parts, readable): the history parts recorded in the unit file ``path`` (0 when there is none); when
    the file cannot be read, the part files found in its history directory (saving over it must not orphan
    them either)."""
    import zipfile

    path = Path(path)
    if not path.is_file():
        return 0, True
    try:
        with np.load(path, allow_pickle=False) as f:
            return int(json.loads(str(f["state"]))["parts"]), True
    except (OSError, EOFError, ValueError, KeyError, TypeError, zipfile.BadZipFile):
        hist = history_dir(path)
        return (len(list(hist.glob("part-*.parquet"))) if hist.is_dir() else 0), False


def _check_shape(name, a, shape, where):
    if a.shape != shape:
        raise StateFileError(f"{where}: entry {name!r} has shape {a.shape}, expected {shape}")


def load_unit(path):
    """Read a unit written by :func:`save_unit`: a :class:`Unit`.  Errors name the file and what is wrong."""
    path = Path(path)
    where = str(path)
    if not path.exists():
        raise FileNotFoundError(f"no such unit state file: {path} (create one with `incipient monitor start`)")
    try:
        f = np.load(path, allow_pickle=False)
    except Exception:
        raise StateFileError(f"{where}: not a monitor state file (not a readable .npz archive)") from None
    with f:
        names = set(f.files)
        if "format" not in names:
            raise StateFileError(f"{where}: not a monitor state file (no 'format' entry)")
        try:
            fmt = json.loads(str(f["format"]))
        except ValueError as err:
            raise StateFileError(f"{where}: damaged monitor state file ({err})") from None
        from ..models.fuzzy_relational import MODEL_FORMAT

        if isinstance(fmt, dict) and fmt.get("format") == MODEL_FORMAT["format"]:
            raise StateFileError(f"{where}: a model written by `incipient fit`, not a unit's state; make a unit "
                                 f"of it with `incipient monitor start --model {path} --out UNIT.state`")
        try:
            spec_d = json.loads(str(f["spec"]))
            meta = json.loads(str(f["state"]))
        except (KeyError, ValueError) as err:
            raise StateFileError(f"{where}: damaged monitor state file ({err})") from None
        if fmt.get("format") != FORMAT:
            raise StateFileError(f"{where}: format {fmt.get('format')!r} is not {FORMAT!r}")
        if fmt.get("version") != VERSION:
            raise StateFileError(f"{where}: state format version {fmt.get('version')!r}; this incipient reads "
                                 f"version {VERSION}")
        needed = {"model", "est_model", "est_rf", "est_aaf", "est_fef", "est_mem", "last_row", "tail_y",
                  "tail_exog", "buf_y", "buf_exog", "learned_theta", "learned_R", "learned_excitation"}
        if needed - names:
            raise StateFileError(f"{where}: damaged monitor state file, missing {sorted(needed - names)}")
        model = _model_from_bytes(f["model"], where)
        try:
            spec = _spec_from(spec_d, model)
        except (KeyError, TypeError, ValueError) as err:
            raise StateFileError(f"{where}: the stored monitor settings are invalid ({err})") from None
        a = {k: f[k].copy() for k in needed - {"model"}}
        fe_recent = f["fe_recent"].copy() if "fe_recent" in names else None  # absent in older files
    n_in = len(spec.inputs)
    L = model.max_lag
    setup = spec.estimator._setup
    if meta["started"]:
        _check_shape("est_model", a["est_model"], (L, n_in + 1), where)
        _check_shape("est_rf", a["est_rf"], (setup.rf.order,), where)
        _check_shape("est_aaf", a["est_aaf"], (setup.aaf.order,), where)
        _check_shape("est_fef", a["est_fef"], (setup.fef.order,), where)
        _check_shape("est_mem", a["est_mem"], (4,), where)
        _check_shape("last_row", a["last_row"], (n_in + 1 + len(spec.extra_columns),), where)
        est = EstimatorState(a["est_model"], a["est_rf"], a["est_aaf"], a["est_fef"], a["est_mem"],
                             float(meta["estimator_t_s"]))
    else:
        est = None
    if a["tail_y"].shape[0] > L or a["tail_exog"].shape != (a["tail_y"].shape[0], n_in):
        raise StateFileError(f"{where}: entries 'tail_y'/'tail_exog' have shapes {a['tail_y'].shape}/"
                             f"{a['tail_exog'].shape}, expected (<= {L},) and (same, {n_in})")
    if a["buf_exog"].shape != (a["buf_y"].shape[0], n_in):
        raise StateFileError(f"{where}: entries 'buf_y'/'buf_exog' have shapes {a['buf_y'].shape}/"
                             f"{a['buf_exog'].shape}, expected (k,) and (k, {n_in})")
    learned_model = model
    if meta["learned"]:
        shape = (model.n_rules, model.n_output_sets)
        _check_shape("learned_R", a["learned_R"], shape, where)
        _check_shape("learned_theta", a["learned_theta"], shape, where)
        _check_shape("learned_excitation", a["learned_excitation"], (model.n_rules,), where)
        learned_model = _with_learned(model, a, meta["learned_counts"])
    if meta["stage"] not in ("MI", "FE"):
        raise StateFileError(f"{where}: stage {meta['stage']!r} is not 'MI' or 'FE'")
    buf = ((a["buf_y"],), (a["buf_exog"],)) if a["buf_y"].shape[0] else ((), ())
    K = spec.learning.hold_samples()
    if fe_recent is None:  # an older file: its policy held the last FE sample, which is ``held`` in FE
        fe_recent = np.array([float(meta["held"])]) if K and meta["stage"] == "FE" and int(meta["pos"]) else \
            np.zeros(0)
    if fe_recent.ndim != 1 or fe_recent.shape[0] > K or (meta["stage"] != "FE" and fe_recent.shape[0]):
        raise StateFileError(f"{where}: entry 'fe_recent' has shape {fe_recent.shape}, expected (k,) with "
                             f"k <= {K} (and k = 0 outside an FE stage)")
    ls = LearningState(learned_model, meta["stage"], int(meta["pos"]), int(meta["mi_done"]), float(meta["held"]),
                       a["tail_y"], a["tail_exog"], *buf, fe_recent)
    state = MonitorState(est, ls, meta["t_next_s"], a["last_row"] if meta["started"] else None, float(meta["f_hat"]),
                         int(meta["n_samples"]), int(meta["n_filled"]), int(meta["n_restarts"]),
                         int(meta["n_dropped"]), int(meta["seq"]), meta.get("settled_from_s"),
                         int(meta.get("n_valid", 0)), AlarmState.from_dict(meta.get("alarm")), meta.get("cov_last"),
                         _f_hat_valid(meta), *_bias_state(meta, spec, where),
                         {str(c): int(k) for c, k in (meta.get("beyond_trained") or {}).items()})
    return Unit(spec, state, int(meta.get("parts", 0)))


def _bias_state(meta, spec, where):
    """(bias_z, bias_held, f_hat_model, f_hat_valid_model) of a state (absent in files written before the
    bias map: none)."""
    b = meta.get("bias") or {}
    z = b.get("z")
    bmap = None if spec.trust is None else spec.trust.bias_map
    if z is not None and (bmap is None or len(z) != len(bmap.columns)):
        raise StateFileError(f"{where}: the bias map's filter state has {len(z)} value(s), but the unit's "
                             f"{'map has ' + str(len(bmap.columns)) + ' input(s)' if bmap else 'spec has no map'}")
    fm, fv = b.get("f_hat_model"), b.get("f_hat_valid_model")
    return (None if z is None else np.asarray(z, dtype=float), float(b.get("held", 0.0)),
            None if fm is None else float(fm), None if fv is None else float(fv))


def _f_hat_valid(meta):
    """The state's last valid f_hat; a state written before it was kept has only the last f_hat, which is
    then the best there is (it has moved on from the last valid one by at most the filters' settling)."""
    if "f_hat_valid" not in meta:
        return float(meta["f_hat"]) if int(meta.get("n_valid", 0)) > 0 else None
    return None if meta["f_hat_valid"] is None else float(meta["f_hat_valid"])


def _with_learned(model, a, counts):
    m = copy.deepcopy(model)
    m.theta_ = a["learned_theta"]
    m.R_ = np.ascontiguousarray(a["learned_R"])
    m.excitation_ = a["learned_excitation"]
    m.n_clipped_, m.n_samples_ = (int(c) for c in counts)
    m.unvisited_ = m.excitation_ < m.min_excitation
    m.n_confidences_clipped_ = int(np.sum((m.theta_ < 0.0) | (m.theta_ > 1.0)))
    m.P_ = None  # each MI stage starts from mi_covariance * I (guard 1): the covariance is not carried
    return m


@contextmanager
def unit_lock(path, wait_s=0.0):
    """Hold the unit's lock (``UNIT.state.lock``) for the block; waits up to ``wait_s`` for another process,
    then raises :class:`UnitBusyError`."""
    import fcntl

    lock = Path(str(path) + ".lock")
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    deadline = time.monotonic() + max(float(wait_s), 0.0)
    try:
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError as err:
                if err.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                if time.monotonic() >= deadline:
                    raise UnitBusyError(f"{path} is being updated by another process (lock {lock.name}); "
                                        "try again when it has finished") from None
                time.sleep(0.05)
        yield
    finally:
        os.close(fd)


def history_parts(path, parts):
    """The history part files that belong to the unit (the first ``parts``), oldest first."""
    d = history_dir(path)
    return [d / f"part-{k:06d}.parquet" for k in range(1, parts + 1) if (d / f"part-{k:06d}.parquet").exists()]


def read_history(path, parts, columns=None, optional=()):
    """The unit's history as a DataFrame (empty when it has none): ``columns`` (None: all), and those of
    ``optional`` that every part holds (a history written before a column existed lacks it)."""
    import pandas as pd
    import pyarrow.parquet as pq

    files = history_parts(path, parts)
    if not files:
        return pd.DataFrame()
    if optional and columns is not None:
        held = set.intersection(*(set(pq.read_schema(f).names) for f in files))
        columns = [*columns, *(c for c in optional if c in held and c not in columns)]
    return pd.concat([pq.read_table(f, columns=columns).to_pandas() for f in files], ignore_index=True)




def events_path(path):
    """The unit's alarm events table, ``UNIT.history/events.parquet``."""
    return history_dir(path) / "events.parquet"


def read_events(path, parts=None):
    """The unit's alarm events (:data:`~incipient.monitor.alarms.EVENT_COLUMNS` and ``part``) as a DataFrame,
    oldest first: those of the first ``parts`` updates (None: every row in the file)."""
    import pandas as pd

    p = events_path(path)
    if not p.exists():
        return pd.DataFrame({c: pd.Series(dtype=t) for c, t in _EVENT_TYPES.items()})
    df = pd.read_parquet(p)
    if parts is not None:
        df = df[df["part"] <= parts].reset_index(drop=True)
    return df


_EVENT_TYPES = {"part": "int64", "t_s": "float64", "kind": "string", "sign": "int8", "bound": "float64",
                "level": "float64", "since_t_s": "float64"}


def write_events(path, parts, new_events, part):
    """Keep the events of the first ``parts`` updates, append ``new_events`` (dicts with
    :data:`~incipient.monitor.alarms.EVENT_COLUMNS`) as update ``part``'s, and rewrite the table atomically
    when that changes it.  Call before the state is saved (the state's part count makes the rows count)."""
    import pandas as pd

    old = read_events(path, None)
    keep = old[old["part"] <= parts]
    if not new_events and len(keep) == len(old):
        return
    new = pd.DataFrame([{**{c: e[c] for c in EVENT_COLUMNS}, "part": part} for e in new_events],
                       columns=list(_EVENT_TYPES))
    df = pd.concat([keep, new], ignore_index=True) if len(keep) else new
    df = df[list(_EVENT_TYPES)].astype(_EVENT_TYPES)
    target = events_path(path)
    target.parent.mkdir(exist_ok=True)
    with atomic_path(target) as tmp:
        df.to_parquet(tmp, index=False)
