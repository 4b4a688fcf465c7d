"""A fleet manifest: which units there are, where their data and their model are, and their settings.

TOML (``fleet.toml``)::

    version = 1                         # optional; this incipient reads version 1
    [defaults]                          # optional: every unit key but id and data
    model = "models/coil.npz"           # paths are relative to the manifest's folder
    online = "none"                     # OLFES schedule: none, once-only, weekly, two-week or "MI_DAYS,FE_DAYS"
    max_gap_s = 60.0                    # the gap rule of the monitor
    estimator = { fef_tau_s = 14400.0 } # estimator overrides (keys of incipient.monitor.unit.ESTIMATOR_OVERRIDES)

    [[units]]
    id = "ahu-0001"                     # letters, digits, '.', '_' and '-'; unique
    data = "data/ahu-0001/*.parquet"    # a path or a glob, or a list of them
    model = "models/d3.npz"             # any key of [defaults] may be set per unit
    estimator = { injection_gain = 1.5 }

CSV (``fleet.csv``): one row per unit, the columns ``id``, ``data`` (paths or globs separated by ``;``),
``model``, and optionally ``online``, ``max_gap_s`` and one column per estimator override (``c1``, ``c2``,
``aaf_tau_s``, ``fef_tau_s``, ``injection_gain``); an empty cell leaves the setting at its default.

Unknown keys (or columns) are an error that names them, so the schema can grow (role mapping, alarm
thresholds) without a misspelt key ever being silently ignored.  The settings (model, schedule, gap rule,
overrides) are those a unit is *created* with, on its first update; a unit keeps them afterwards.
"""

import csv
import glob
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .errors import ManifestError

__all__ = ["FleetManifest", "UnitEntry", "MANIFEST_VERSION", "UNIT_KEYS", "load_manifest"]

MANIFEST_VERSION = 1
#: keys of a ``[[units]]`` table (``[defaults]`` takes all but ``id`` and ``data``)
UNIT_KEYS = ("id", "data", "model", "online", "max_gap_s", "estimator")
_DEFAULT_KEYS = ("model", "online", "max_gap_s", "estimator")
_TOP_KEYS = ("version", "defaults", "units")
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")
_GLOB = re.compile(r"[*?\[]")


def _estimator_keys():
    """The numeric estimator overrides (the fault channel's name and kind are set at fit or monitor start)."""
    from ..monitor.unit import ESTIMATOR_OVERRIDES

    return tuple(sorted(k for k in ESTIMATOR_OVERRIDES if k not in ("fault_column", "fault_kind")))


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
    """

    id: str
    data: tuple
    model: str
    online: str | None = None
    max_gap_s: float = 60.0
    estimator: tuple = ()

    @property
    def overrides(self):
        return dict(self.estimator)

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
                "estimator": dict(self.estimator)}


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
            if isinstance(defaults.get("estimator"), dict) and isinstance(u.get("estimator"), dict):
                merged["estimator"] = {**defaults["estimator"], **u["estimator"]}
            entries.append(_entry(merged, Path(base), label))
        return cls(tuple(entries), where)

    @classmethod
    def from_csv(cls, path):
        path = Path(path)
        where = str(path)
        est_keys = _estimator_keys()
        known = ("id", "data", "model", "online", "max_gap_s", *est_keys)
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
            lines.append("")
        with atomic_path(path) as tmp:
            tmp.write_text("\n".join(lines))
        return path


def load_manifest(path):
    """:meth:`FleetManifest.load`."""
    return FleetManifest.load(path)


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
                     tuple(sorted((k, float(v)) for k, v in est.items())))
