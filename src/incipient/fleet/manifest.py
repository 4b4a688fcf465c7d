"""A fleet manifest: which units there are, where their data and their model are, and their settings.

TOML (``fleet.toml``)::

    version = 1                         # optional; this incipient reads version 1
    [defaults]                          # optional: every unit key but id and data
    model = "models/coil.npz"           # paths are relative to the manifest's folder
    online = "none"                     # OLFES schedule: none, once-only, weekly, two-week or "MI_DAYS,FE_DAYS"
    max_gap_s = 60.0                    # the gap rule of the monitor
    estimator = { fef_tau_s = 14400.0 } # estimator overrides (keys of incipient.monitor.unit.ESTIMATOR_OVERRIDES)
    alarm = { persistence_h = 24 }      # alarm settings (ALARM_KEYS: as `monitor start --alarm-*`)

    [[units]]
    id = "ahu-0001"                     # letters, digits, '.', '_' and '-'; unique
    data = "data/ahu-0001/*.parquet"    # a path or a glob, or a list of them
    model = "models/d3.npz"             # any key of [defaults] may be set per unit
    estimator = { injection_gain = 1.5 }
    points = "maps/ahu-0001.toml"       # the unit's mapping file for its trend logs (as `monitor start --points`)
    alarm = { threshold = 0.02 }        # merged over the defaults' alarm table
    reading = { time_zone = "America/Chicago" }  # READING_KEYS over the model's [reading] (as `monitor start
                                        # --time-zone/--time-format/--encoding/--delimiter/--decimal`), merged over the
                                        # defaults' reading table

CSV (``fleet.csv``): one row per unit, the columns ``id``, ``data`` (paths or globs separated by ``;``),
``model``, and optionally ``online``, ``max_gap_s``, one column per estimator override (``c1``, ``c2``,
``aaf_tau_s``, ``fef_tau_s``, ``injection_gain``), ``points``, one column per alarm setting
(``alarm_threshold``, ``alarm_clear``, ``alarm_persistence_h``, ``alarm_clear_h``) and ``time_zone``,
``time_format``, ``encoding``, ``delimiter``, ``decimal``; an empty cell leaves the setting at its default.

Unknown keys (or columns) are an error that names them, so the schema can grow without a misspelt key
ever being silently ignored.  The settings (model, schedule, gap rule, overrides, points mapping, alarm,
reading) are
those a unit is *created* with, on its first update; a unit keeps them afterwards.
"""

import csv
import glob
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..io.trendlog import UNIT_READING_KEYS
from ..units import HOUR_S
from .errors import ManifestError

__all__ = ["FleetManifest", "UnitEntry", "MANIFEST_VERSION", "UNIT_KEYS", "ALARM_KEYS", "READING_KEYS",
           "alarm_keywords", "load_manifest"]

MANIFEST_VERSION = 1
#: keys of a ``[[units]]`` table (``[defaults]`` takes all but ``id`` and ``data``)
UNIT_KEYS = ("id", "data", "model", "online", "max_gap_s", "estimator", "points", "alarm", "reading")
_DEFAULT_KEYS = ("model", "online", "max_gap_s", "estimator", "points", "alarm", "reading")
#: keys of a ``reading`` table: how the unit's exports write their time stamps, over the model's [reading]
READING_KEYS = UNIT_READING_KEYS
#: keys of an ``alarm`` table, named and in the units of ``incipient monitor start``'s ``--alarm-*`` options:
#: threshold and clear level in fault units (those of f_hat), persistence and clear times in valid hours
ALARM_KEYS = ("threshold", "clear", "persistence_h", "clear_h")
#: each alarm key's field of :class:`~incipient.monitor.alarms.AlarmSpec` and the factor to its units
ALARM_FIELDS = {"threshold": ("threshold", 1.0), "clear": ("clear", 1.0), "persistence_h": ("persistence_s", HOUR_S),
                "clear_h": ("clear_s", HOUR_S)}
#: the hours of an alarm table are at most this (as ``--alarm-persistence-h``)
_MAX_ALARM_H = 1e6
#: tables of a unit merged key by key over those of [defaults]
_MERGED = ("estimator", "alarm", "reading")
_TOP_KEYS = ("version", "defaults", "units")
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")
_GLOB = re.compile(r"[*?\[]")


def _estimator_keys():
    """The numeric estimator overrides (the fault channel's name, kind and direction are set at fit or monitor
    start)."""
    from ..monitor.unit import ESTIMATOR_OVERRIDES

    return tuple(sorted(k for k in ESTIMATOR_OVERRIDES if k not in ("fault_column", "fault_kind", "fault_direction")))


@dataclass(frozen=True)
class UnitEntry:
    """One unit of a manifest, paths resolved (absolute).

    Attributes
    ----------
    id : str
    data : tuple of str
        Paths or glob patterns of the unit's data files.
    model : str
        The model file (written by ``incipient fit``) the unit is created with.
    online : str or None
        The OLFES schedule text (None: fault estimation only).
    max_gap_s : float
    estimator : tuple of (key, value)
        Estimator overrides, sorted by key.
    points : str or None
        The unit's mapping file for its trend logs (role or model column -> the export's point name), or
        None: the model's.
    alarm : tuple of (key, value)
        Alarm settings (:data:`ALARM_KEYS`), sorted by key; those not given take the monitor's defaults.
    reading : tuple of (key, value)
        :data:`READING_KEYS` over the model's [reading] table, sorted by key.
    """

    id: str
    data: tuple
    model: str
    online: str | None = None
    max_gap_s: float = 60.0
    estimator: tuple = ()
    points: str | None = None
    alarm: tuple = ()
    reading: tuple = ()

    @property
    def overrides(self):
        return dict(self.estimator)

    @property
    def alarm_settings(self):
        """The alarm settings as keywords of :func:`~incipient.monitor.alarms.alarm_spec` (hours in seconds)."""
        return alarm_keywords(self.alarm)

    def files(self):
        """The data files, as (paths found, patterns or paths that name nothing); globs are expanded and
        sorted, duplicates removed."""
        found, missing = [], []
        for pattern in self.data:
            if _GLOB.search(pattern):
                hits = sorted(glob.glob(pattern))
                if not hits:
                    missing.append(pattern)
                found += hits
            elif Path(pattern).is_file():
                found.append(pattern)
            else:
                missing.append(pattern)
        return list(dict.fromkeys(found)), missing

    def settings(self):
        """What the unit is created with (plain data, for comparison with an existing unit)."""
        return {"model": self.model, "online": self.online, "max_gap_s": self.max_gap_s,
                "estimator": dict(self.estimator), "points": self.points, "alarm": dict(self.alarm),
                "reading": dict(self.reading)}


@dataclass(frozen=True)
class FleetManifest:
    """The units of a fleet (:class:`UnitEntry`, in manifest order) and where the manifest came from."""

    units: tuple
    path: str | None = field(default=None, compare=False)

    def __post_init__(self):
        seen = set()
        for u in self.units:
            if not isinstance(u, UnitEntry):
                raise TypeError(f"units must be UnitEntry, got {type(u).__name__}")
            if u.id in seen:
                raise ManifestError(f"{self._where()}: unit id {u.id!r} appears more than once")
            seen.add(u.id)

    def _where(self):
        return self.path or "manifest"

    def __len__(self):
        return len(self.units)

    def __iter__(self):
        return iter(self.units)

    @property
    def ids(self):
        return [u.id for u in self.units]

    def unit(self, unit_id):
        from .errors import UnknownUnitError

        for u in self.units:
            if u.id == unit_id:
                return u
        raise UnknownUnitError(f"{self._where()} has no unit {unit_id!r}")

    def models(self):
        """The distinct model files, in order of first use."""
        return list(dict.fromkeys(u.model for u in self.units))

    def points_files(self):
        """The distinct mapping files, in order of first use."""
        return list(dict.fromkeys(u.points for u in self.units if u.points is not None))

    # ------------------------------------------------------------------ reading
    @classmethod
    def load(cls, path):
        """Read a ``.toml`` or ``.csv`` manifest (see the module docstring); relative paths are taken from
        the manifest's folder.  Every mistake is a :class:`ManifestError` naming the file, unit and key."""
        path = Path(path)
        if not path.is_file():
            raise ManifestError(f"no such manifest file: {path}")
        suffix = path.suffix.lower()
        if suffix == ".toml":
            try:
                raw = tomllib.loads(path.read_text())
            except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
                raise ManifestError(f"{path}: not valid TOML ({err})") from None
            return cls.from_dict(raw, base=path.parent, where=str(path))
        if suffix == ".csv":
            return cls.from_csv(path)
        raise ManifestError(f"a manifest must be .toml or .csv, got {path.name!r}")

    @classmethod
    def from_dict(cls, raw, base=".", where="manifest"):
        """From the TOML structure (a dict), paths relative to ``base``."""
        if not isinstance(raw, dict):
            raise ManifestError(f"{where}: a manifest is a table, got {type(raw).__name__}")
        _unknown(raw, _TOP_KEYS, where)
        version = raw.get("version", MANIFEST_VERSION)
        if version != MANIFEST_VERSION:
            raise ManifestError(f"{where}: manifest version {version!r}; this incipient reads version "
                                f"{MANIFEST_VERSION}")
        defaults = raw.get("defaults", {})
        if not isinstance(defaults, dict):
            raise ManifestError(f"{where}: [defaults] must be a table")
        _unknown(defaults, _DEFAULT_KEYS, f"{where} [defaults]")
        units = raw.get("units")
        if not isinstance(units, list) or not units:
            raise ManifestError(f"{where}: no units (add [[units]] tables with id and data)")
        entries = []
        for i, u in enumerate(units):
            if not isinstance(u, dict):
                raise ManifestError(f"{where}: units[{i}] must be a table")
            label = f"{where} unit {u.get('id', f'#{i + 1}')!r}"
            _unknown(u, UNIT_KEYS, label)
            merged = {**defaults, **u}
            for table in _MERGED:
                if isinstance(defaults.get(table), dict) and isinstance(u.get(table), dict):
                    merged[table] = {**defaults[table], **u[table]}
            entries.append(_entry(merged, Path(base), label))
        return cls(tuple(entries), where)

    @classmethod
    def from_csv(cls, path):
        path = Path(path)
        where = str(path)
        est_keys = _estimator_keys()
        alarm_columns = {f"alarm_{k}": k for k in ALARM_KEYS}
        known = ("id", "data", "model", "online", "max_gap_s", *est_keys, "points", *alarm_columns, *READING_KEYS)
        try:
            with path.open(newline="") as fh:
                reader = csv.DictReader(fh)
                header = [h.strip() for h in (reader.fieldnames or [])]
                rows = list(reader)
        except (OSError, UnicodeDecodeError, csv.Error) as err:
            raise ManifestError(f"{where}: cannot read the CSV manifest ({err})") from None
        if not header:
            raise ManifestError(f"{where}: empty CSV manifest (a header line is needed: id,data,model,...)")
        unknown = [h for h in header if h not in known]
        if unknown:
            raise ManifestError(f"{where}: unknown column(s) {unknown}; known: {list(known)}")
        for need in ("id", "data", "model"):
            if need not in header:
                raise ManifestError(f"{where}: the column {need!r} is required")
        if not rows:
            raise ManifestError(f"{where}: no units (one row per unit after the header)")
        entries = []
        for i, row in enumerate(rows):
            if None in row:
                raise ManifestError(f"{where} row {i + 2}: more cells than columns")
            row = {k.strip(): (v or "").strip() for k, v in row.items()}
            label = f"{where} row {i + 2} (unit {row.get('id')!r})"
            u = {"id": row["id"], "data": [p.strip() for p in row["data"].split(";") if p.strip()],
                 "model": row["model"]}
            if row.get("online"):
                u["online"] = row["online"]
            if row.get("max_gap_s"):
                u["max_gap_s"] = _number(row["max_gap_s"], "max_gap_s", label)
            est = {k: _number(row[k], k, label) for k in est_keys if row.get(k)}
            if est:
                u["estimator"] = est
            if row.get("points"):
                u["points"] = row["points"]
            alarm = {key: _number(row[col], col, label) for col, key in alarm_columns.items() if row.get(col)}
            if alarm:
                u["alarm"] = alarm
            reading = {k: row[k] for k in READING_KEYS if row.get(k)}
            if reading:
                u["reading"] = reading
            entries.append(_entry(u, path.parent, label))
        return cls(tuple(entries), where)

    # ------------------------------------------------------------------ writing
    def to_toml(self, path):
        """Write the manifest as TOML, atomically (paths under the file's folder relative to it, others
        absolute).  Reading it back gives an equal manifest."""
        from ..io.tables import atomic_path

        path = Path(path)
        base = path.parent.resolve()

        def rel(p):
            p = Path(p)
            try:
                return p.resolve().relative_to(base).as_posix()
            except ValueError:
                return str(p)

        lines = [f"version = {MANIFEST_VERSION}", ""]
        models = self.models()
        shared = models[0] if len(models) == 1 else None
        if shared is not None:
            lines += ["[defaults]", f"model = {_q(rel(shared))}", ""]
        for u in self.units:
            lines.append("[[units]]")
            lines.append(f"id = {_q(u.id)}")
            data = [rel(d) for d in u.data]
            lines.append(f"data = {_q(data[0])}" if len(data) == 1 else "data = [" + ", ".join(map(_q, data)) + "]")
            if shared is None:
                lines.append(f"model = {_q(rel(u.model))}")
            if u.online is not None:
                lines.append(f"online = {_q(u.online)}")
            if u.max_gap_s != 60.0:
                lines.append(f"max_gap_s = {u.max_gap_s!r}")
            if u.estimator:
                lines.append("estimator = { " + ", ".join(f"{k} = {v!r}" for k, v in u.estimator) + " }")
            if u.points is not None:
                lines.append(f"points = {_q(rel(u.points))}")
            if u.alarm:
                lines.append("alarm = { " + ", ".join(f"{k} = {v!r}" for k, v in u.alarm) + " }")
            if u.reading:
                lines.append("reading = { " + ", ".join(f"{k} = {_q(v)}" for k, v in u.reading) + " }")
            lines.append("")
        with atomic_path(path) as tmp:
            tmp.write_text("\n".join(lines))
        return path


def load_manifest(path):
    """:meth:`FleetManifest.load`."""
    return FleetManifest.load(path)


def alarm_keywords(alarm):
    """Alarm settings (a dict or (key, value) pairs of :data:`ALARM_KEYS`, in the ``--alarm-*`` options' units)
    as the keywords :func:`incipient.monitor.unit.spec_from_model_file` takes (``threshold``, ``clear``,
    ``persistence_s``, ``clear_s``); settings not given are left out (the monitor's defaults)."""
    out = {}
    for k, v in dict(alarm).items():
        name, scale = ALARM_FIELDS[k]
        out[name] = v * scale
    return out


def _q(s):
    return json.dumps(str(s))  # a JSON string is a TOML basic string


def _unknown(table, known, where):
    extra = [k for k in table if k not in known]
    if extra:
        raise ManifestError(f"{where}: unknown key(s) {extra}; known: {list(known)}")


def _number(text, key, where):
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise ManifestError(f"{where}: {key} must be a number, got {text!r}") from None
    return v


def _entry(u, base, where):
    from ..monitor import schedule_from_text

    uid = u.get("id")
    if not isinstance(uid, str) or not _ID.match(uid):
        raise ManifestError(f"{where}: id must be a string of letters, digits, '.', '_' or '-' (at most 128, not "
                            f"starting with '.', '_' or '-'), got {uid!r}")
    data = u.get("data")
    if isinstance(data, str):
        data = [data]
    if not isinstance(data, list) or not data or not all(isinstance(d, str) and d.strip() for d in data):
        raise ManifestError(f"{where}: data must be a path or glob, or a non-empty list of them, got {data!r}")
    data = tuple(str(base / d) if not Path(d).is_absolute() else d for d in data)
    model = u.get("model")
    if not isinstance(model, str) or not model:
        raise ManifestError(f"{where}: no model (set model in the unit or in [defaults])")
    model_path = Path(model) if Path(model).is_absolute() else base / model
    if not model_path.is_file():
        raise ManifestError(f"{where}: model file {str(model_path)!r} does not exist (write it with `incipient fit`)")
    online = u.get("online")
    if online is not None:
        if not isinstance(online, str):
            raise ManifestError(f"{where}: online must be a string, got {online!r}")
        try:
            schedule_from_text(online)
        except ValueError as err:
            raise ManifestError(f"{where}: online: {err}") from None
        if online.strip().lower() in ("", "none", "fe", "off"):
            online = None
    gap = u.get("max_gap_s", 60.0)
    if isinstance(gap, bool) or not isinstance(gap, (int, float)) or not math.isfinite(gap) or gap < 0:
        raise ManifestError(f"{where}: max_gap_s must be a number >= 0, got {gap!r}")
    est = u.get("estimator", {})
    if not isinstance(est, dict):
        raise ManifestError(f"{where}: estimator must be a table of overrides, got {est!r}")
    keys = _estimator_keys()
    _unknown(est, keys, f"{where} estimator")
    for k, v in est.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ManifestError(f"{where}: estimator.{k} must be a finite number, got {v!r}")
    return UnitEntry(uid, data, str(model_path), online, float(gap),
                     tuple(sorted((k, float(v)) for k, v in est.items())), _points(u.get("points"), base, where),
                     _alarm(u.get("alarm", {}), where), _reading(u.get("reading", {}), where))


def _reading(reading, where):
    """The reading table, checked (known keys; a zone and format the [reading] schema accepts); returned as
    sorted (key, str) pairs."""
    if not isinstance(reading, dict):
        raise ManifestError(f"{where}: reading must be a table of {list(READING_KEYS)}, got {reading!r}")
    _unknown(reading, READING_KEYS, f"{where} reading")
    from pydantic import ValidationError

    from ..io.schema import Reading

    try:
        Reading(**reading)
    except ValidationError as err:
        first = err.errors()[0]
        raise ManifestError(f"{where}: reading.{first['loc'][0]}: {first['msg']}") from None
    return tuple(sorted((k, str(v)) for k, v in reading.items()))


def _points(points, base, where):
    """The mapping file's path (resolved like the model's), checked to be a mapping file that can be read."""
    if points is None:
        return None
    if not isinstance(points, str) or not points.strip():
        raise ManifestError(f"{where}: points must be the path of a mapping file (.toml or .csv), got {points!r}")
    path = Path(points) if Path(points).is_absolute() else base / points
    if not path.is_file():
        raise ManifestError(f"{where}: points file {str(path)!r} does not exist")
    from ..io.points import load_points

    try:
        load_points(path)  # its form only: the model's columns are checked when the unit is created
    except (ValueError, OSError, UnicodeDecodeError) as err:
        raise ManifestError(f"{where}: points: {err}") from None
    return str(path)


def _alarm(alarm, where):
    """The alarm table, checked: known keys, numbers >= 0 (the threshold > 0), the clear level below the
    threshold; returned as sorted (key, float) pairs."""
    if not isinstance(alarm, dict):
        raise ManifestError(f"{where}: alarm must be a table of {list(ALARM_KEYS)}, got {alarm!r}")
    _unknown(alarm, ALARM_KEYS, f"{where} alarm")
    for k, v in alarm.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ManifestError(f"{where}: alarm.{k} must be a finite number, got {v!r}")
        if k == "threshold" and not v > 0:
            raise ManifestError(f"{where}: alarm.threshold must be > 0 (fault units), got {v!r}")
        if v < 0:
            raise ManifestError(f"{where}: alarm.{k} must be >= 0, got {v!r}")
        if k.endswith("_h") and v > _MAX_ALARM_H:
            raise ManifestError(f"{where}: alarm.{k} must be at most {_MAX_ALARM_H:g} hours, got {v!r}")
    if "threshold" in alarm and "clear" in alarm and not alarm["clear"] < alarm["threshold"]:
        raise ManifestError(f"{where}: alarm.clear ({alarm['clear']!r}) must be below alarm.threshold "
                            f"({alarm['threshold']!r}): the hysteresis")
    return tuple(sorted((k, float(v)) for k, v in alarm.items()))
