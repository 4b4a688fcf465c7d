"""Point roles and a unit's mapping file: which point of an export is which column of the model.

A configuration may give a column a ``role``, a Brick class (``Supply_Air_Temperature_Sensor``), so that
one configuration serves many units whose exports name their points differently; each unit's mapping
file then says which of its points plays each role (or fills a model column directly):

.. code-block:: toml

    # ahu1-points.toml: role (or model column) = the export's point name
    Supply_Air_Temperature_Sensor = "AHU-1:SA-T"
    Cooling_Valve_Command = "AHU-1:CLG-VLV"

or the same as CSV with a header ``role,point``.  Point names are matched after trimming white space and
without regard to case.
"""

import difflib
from pathlib import Path

__all__ = ["BRICK_ROLES", "check_role", "load_points", "as_mapping", "resolve_points", "mapping_columns", "match_name",
           "PointError"]

#: the Brick classes (https://brickschema.org) a column's role may name: the points of air-handling units,
#: their coils, fans, dampers and plants that fault estimation uses
BRICK_ROLES = frozenset("""
Supply_Air_Temperature_Sensor Discharge_Air_Temperature_Sensor Return_Air_Temperature_Sensor
Mixed_Air_Temperature_Sensor Outside_Air_Temperature_Sensor Exhaust_Air_Temperature_Sensor
Zone_Air_Temperature_Sensor Supply_Air_Temperature_Setpoint Discharge_Air_Temperature_Setpoint
Zone_Air_Temperature_Setpoint Supply_Air_Humidity_Sensor Return_Air_Humidity_Sensor Mixed_Air_Humidity_Sensor
Outside_Air_Humidity_Sensor Zone_Air_Humidity_Sensor
Cooling_Valve_Command Heating_Valve_Command Chilled_Water_Valve_Command Hot_Water_Valve_Command Valve_Command
Valve_Position_Sensor Cooling_Command Heating_Command Damper_Position_Command Outside_Air_Damper_Command
Return_Air_Damper_Command Exhaust_Air_Damper_Command Mixed_Air_Damper_Command Damper_Position_Sensor
Supply_Fan_Status Return_Fan_Status Exhaust_Fan_Status Fan_Status Run_Status On_Off_Status Occupancy_Status
Occupancy_Command Supply_Fan_Speed_Command Return_Fan_Speed_Command Fan_Speed_Command Speed_Status
Supply_Air_Flow_Sensor Supply_Air_Flow_Setpoint Return_Air_Flow_Sensor Outside_Air_Flow_Sensor
Discharge_Air_Flow_Sensor Discharge_Air_Flow_Setpoint Supply_Air_Static_Pressure_Sensor
Supply_Air_Static_Pressure_Setpoint Filter_Differential_Pressure_Sensor
Chilled_Water_Supply_Temperature_Sensor Chilled_Water_Return_Temperature_Sensor
Hot_Water_Supply_Temperature_Sensor Hot_Water_Return_Temperature_Sensor Chilled_Water_Flow_Sensor
Hot_Water_Flow_Sensor Chilled_Water_Differential_Pressure_Sensor Power_Sensor Electric_Power_Sensor
Energy_Sensor
""".split())


class PointError(ValueError):
    """A mapping file or an export whose points do not fit the configuration; the message names them."""


def check_role(role):
    """``role`` if it is one of :data:`BRICK_ROLES`, else a :class:`ValueError` naming it (and the closest)."""
    if role in BRICK_ROLES:
        return role
    close = difflib.get_close_matches(role, sorted(BRICK_ROLES), n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else " (a Brick class such as 'Supply_Air_Temperature_Sensor')"
    raise ValueError(f"unknown role {role!r}{hint}")


def match_name(name):
    """A point name as it is matched: white space trimmed (and runs of it made one blank), case folded."""
    return " ".join(str(name).split()).casefold()


def load_points(path):
    """The mapping file ``path`` (``.toml``, or ``.csv`` with columns role/column and point) as a dict
    role-or-column -> point name.  A key given twice is an error naming it."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such points file: {path}")
    if path.suffix.lower() == ".toml":
        import tomllib

        try:
            raw = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as err:  # a key given twice among them
            raise PointError(f"{path}: not valid TOML ({err})") from None
        raw = raw.get("points", raw) if set(raw) <= {"points"} else raw
        bad = [k for k, v in raw.items() if not isinstance(v, str)]
        if bad:
            raise PointError(f"{path}: each entry is role-or-column = \"point name\"; {bad[0]!r} is not a string")
        return {k.strip(): v for k, v in raw.items()}
    if path.suffix.lower() == ".csv":
        import csv

        with path.open(newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
        if not rows or len(rows[0]) < 2 or rows[0][1].strip().casefold() != "point":
            raise PointError(f"{path}: a points CSV has a header 'role,point' (or 'column,point'), got "
                             f"{rows[0] if rows else 'nothing'}")
        out = {}
        for i, row in enumerate(rows[1:], start=2):
            if len(row) < 2 or not row[0].strip() or not row[1].strip():
                raise PointError(f"{path}: line {i} needs a role (or column) and a point name, got {row}")
            key = row[0].strip()
            if key in out:
                raise PointError(f"{path}: {key!r} is mapped twice (to {out[key]!r} and, on line {i}, {row[1]!r})")
            out[key] = row[1]
        return out
    raise PointError(f"a points file must end in .toml or .csv, got {path.name!r}")


def as_mapping(points):
    """A points mapping from a mapping file's path (:func:`load_points`), a dict (as it is), or None ({})."""
    if points is None:
        return {}
    if isinstance(points, dict):
        return dict(points)
    return load_points(points)


def mapping_columns(raw):
    """The columns a unit's mapping may name, for the configuration ``raw`` (a dict): its [columns] tables,
    and the columns its [validity] conditions gate on (those need no table of their own)."""
    from ..trust.validity import Condition

    named = {}
    validity = raw.get("validity")
    conditions = validity.get("conditions") if isinstance(validity, dict) else None  # else the schema says
    for text in conditions if isinstance(conditions, (list, tuple)) else ():
        try:
            named[Condition.parse(text).column] = {}
        except ValueError:  # the configuration's own check names a malformed condition
            continue
    return {**named, **(raw.get("columns") or {})}


def resolve_points(columns, mapping, source="the points mapping"):
    """Check ``mapping`` (role-or-column -> point) against the configuration's ``columns`` ([columns] tables
    as dicts): every key a column or the role of one, no column mapped twice.  Returns column -> point for
    the columns the mapping names.  A key that is a known role no column has is ignored (a site's file may
    list more points than one model uses)."""
    roles = {c.get("role"): name for name, c in columns.items() if c.get("role")}
    out, by = {}, {}
    for key, point in mapping.items():
        if key in columns:
            name = key
        elif key in roles:
            name = roles[key]
        elif key in BRICK_ROLES:
            continue
        else:
            try:
                check_role(key)
            except ValueError as err:
                raise PointError(f"{source}: {key!r} is neither a column of the configuration nor a role: {err}") \
                    from None
        if name in out:
            raise PointError(f"{source}: column {name!r} is mapped twice ({by[name]!r} -> {out[name]!r} and "
                             f"{key!r} -> {point!r})")
        out[name], by[name] = point, key
    return out
