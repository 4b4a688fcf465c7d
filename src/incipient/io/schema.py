"""The model configuration's schema (pydantic v2): every key, its type, its range and its default.

Validation is strict: an unknown key is an error that names it, its table and the closest valid key; a
boolean is not a number and a fractional number is not an integer; ranges are checked (``sample_time_s >
0``, integer ``lag >= 1``, ``sets >= 2``, ``lo < hi`` ...).  :func:`validate_config` turns the raw TOML dict
into a :class:`ConfigSchema` or raises :class:`ConfigError` with one line per problem;
:func:`schema_reference` renders the schema as text (``incipient config --schema``).
"""

import difflib
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .. import paper as P

__all__ = ["ConfigError", "ConfigSchema", "validate_config", "schema_reference"]


class ConfigError(ValueError):
    """A configuration that does not follow the schema; the message names every problem."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class Antecedent(_Strict):
    """One antecedent of the rule base: a column at a lag."""

    column: str = Field(min_length=1, description="data column (an input, or the output for its own lags)")
    lag: int = Field(ge=1, description="lag in samples, >= 1")


class Column(_Strict):
    """Range and fuzzy partition of one column, and how a trend log holds it ([columns.NAME])."""

    range: list[float] | None = Field(default=None, min_length=2, max_length=2,
                                      description="[lo, hi] in the model's units, lo < hi (required for a column "
                                                  "the model uses)")
    sets: int | None = Field(default=None, ge=2, description="number of uniform triangular sets (or breakpoints)")
    breakpoints: list[float] | None = Field(default=None, min_length=2,
                                            description="normalised set peaks from 0 to 1, increasing")
    out_of_range: Literal["clip", "error"] = Field(default="clip",
                                                   description="values outside the range: clip (counted) or error")
    role: str | None = Field(default=None, min_length=1,
                             description="the point's Brick class, e.g. 'Supply_Air_Temperature_Sensor': a mapping "
                                         "file (--points) names the export's point for it")
    unit: str | None = Field(default=None, min_length=1,
                             description="the unit in the data file (pint spelling: degF, degC, K, percent, "
                                         "fraction, V, cfm, m3/s, kg/s ...); default: model_unit")
    model_unit: str | None = Field(default=None, min_length=1,
                                   description="the unit the model uses (and range is in); needed with unit")
    density_kg_m3: float | None = Field(default=None, gt=0.0,
                                        description="density for a volume flow read as a mass flow (cfm -> kg/s), "
                                                    "e.g. 1.2 for air")
    resample: Literal["mean", "last"] | None = Field(default=None,
                                                     description="onto the sample grid: 'mean' of the readings in "
                                                                 "a sample (measurements) or the 'last' (commands, "
                                                                 "statuses); default 'last' for a cov column or a "
                                                                 "*_Command / *_Status role, else 'mean'")
    cov: bool = Field(default=False, description="logged on change of value: the last reading holds until the "
                                                 "next (up to [reading] cov_hold_s)")
    states: dict[str, float] = Field(default={}, description="the point's own status words and their values, e.g. "
                                                             "{Auto = 1, Hand = 2, Standby = 0.5} (any case; they "
                                                             "win over the built-in On/Off words)")
    missing_values: list[float] = Field(default=[], description="numbers the point writes for no reading (a "
                                                                "sensor's error value, e.g. [-273.15, 999], as the "
                                                                "file writes them, before any unit conversion): "
                                                                "read as missing cells, not as values")

    @field_validator("range")
    @classmethod
    def _ordered(cls, v):
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"range must be [lo, hi] with lo < hi, got {v}")
        return v

    @field_validator("breakpoints")
    @classmethod
    def _peaks(cls, v):
        if v is not None and (v[0] != 0.0 or v[-1] != 1.0 or any(b <= a for a, b in zip(v, v[1:]))):
            raise ValueError(f"breakpoints are the sets' peaks as shares of the column's range: they must increase "
                             f"from 0 (the range's low end) to 1 (its high end), got {v}; a peak at value x is "
                             f"(x - lo) / (hi - lo)")
        return v

    @field_validator("role")
    @classmethod
    def _known_role(cls, v):
        from .points import check_role

        return None if v is None else check_role(v)

    @model_validator(mode="after")
    def _one_partition(self):
        if self.range is not None and (self.sets is None) == (self.breakpoints is None):
            raise ValueError("give exactly one of 'sets' or 'breakpoints'")
        if self.range is None and (self.sets is not None or self.breakpoints is not None):
            raise ValueError("a partition ('sets' or 'breakpoints') needs a 'range'")
        if self.unit is not None and self.model_unit is None:
            raise ValueError(f"unit {self.unit!r} (the data file's) needs model_unit (the model's) to convert to")
        if self.unit is not None:
            from .quantities import convert

            convert([1.0], self.unit, self.model_unit, None, self.density_kg_m3)  # convertible at all?
        elif self.model_unit is not None:
            from .quantities import check_unit

            check_unit(self.model_unit, "model_unit")
        return self


class Reading(_Strict):
    """How a trend log is read ([reading]): its time stamps, shape, gaps and duplicates."""

    time_column: str = Field(default="t_s", min_length=1,
                             description="the time column: numbers are seconds since 1970 UTC, text is parsed as "
                                         "date and time (ISO 8601, '9/20/2017 13:05[:00] [PM]', with or without an "
                                         "offset or the zone's abbreviation)")
    time_zone: str = Field(default="UTC", min_length=1,
                           description="IANA zone of stamps without an offset (local wall-clock time there), e.g. "
                                       "'America/New_York'")
    time_format: str | None = Field(default=None, min_length=1,
                                    description="strftime format of the stamps, when the usual ones do not fit; "
                                                "for numeric stamps 'unix-ms' (milliseconds since 1970 UTC) or "
                                                "'excel' (a spreadsheet's serial days, local wall-clock time)")
    format: Literal["wide", "long"] = Field(default="wide", description="'wide': a column per point; 'long': rows "
                                                                        "of time, point name and value")
    point_column: str = Field(default="point", min_length=1, description="long format: the point-name column")
    value_column: str = Field(default="value", min_length=1, description="long format: the value column")
    unit_column: str | None = Field(default=None, min_length=1,
                                    description="long format: the column naming each reading's unit (found by "
                                                "itself when a column is called 'unit' or 'units'); a point's rows "
                                                "must all carry the same unit")
    max_gap_s: float = Field(default=300.0, ge=0.0,
                             description="missing samples up to this long are interpolated (counted); a longer gap "
                                         "splits the record, never bridged, s")
    cov_hold_s: float = Field(default=21600.0, ge=0.0,
                              description="a cov column holds its last reading at most this long, s")
    encoding: str = Field(default="utf-8", min_length=1,
                          description="the text encoding of a CSV export, e.g. 'cp1252' for a Windows export "
                                      "(a UTF-8 byte-order mark is always fine)")
    delimiter: str = Field(default=",", min_length=1, max_length=1,
                           description="the character between a CSV export's cells, e.g. ';' (a tab as '\\t')")
    decimal: Literal[".", ","] = Field(default=".", description="the decimal mark of a CSV export's numbers: ',' "
                                                                 "for '73,9' (a dot then groups thousands, "
                                                                 "'1.250,5'; any other dot is refused)")
    duplicates: Literal["error", "last"] = Field(default="error",
                                                 description="two different readings of a point at one time: an "
                                                             "error naming it, or the last row with a reading "
                                                             "wins (identical repeats, and an error cell beside a "
                                                             "reading, are always one reading)")
    points: dict[str, str] = Field(default={}, description="the export's point name per role or model column "
                                                           "(normally from --points FILE; kept with the model)")

    @field_validator("time_zone")
    @classmethod
    def _zone(cls, v):
        from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

        try:
            ZoneInfo(v)
        except (ZoneInfoNotFoundError, ValueError):
            raise ValueError(f"unknown time zone {v!r} (an IANA name, e.g. 'America/New_York', 'Europe/Berlin', "
                             "'UTC')") from None
        return v

    @field_validator("encoding")
    @classmethod
    def _encoding(cls, v):
        import codecs

        try:
            codecs.lookup(v)
        except LookupError:
            raise ValueError(f"unknown text encoding {v!r} (e.g. 'utf-8', 'cp1252', 'latin-1')") from None
        return v

    @field_validator("delimiter", mode="before")
    @classmethod
    def _tab(cls, v):
        return "\t" if v == "\\t" else v

    @model_validator(mode="after")
    def _delimiter_is_no_decimal(self):
        if self.delimiter in (self.decimal, '"') or self.delimiter.isalnum():
            raise ValueError(f"delimiter {self.delimiter!r} cannot separate cells (it is the decimal mark, a quote, "
                             "a letter or a digit)")
        return self

    @model_validator(mode="after")
    def _unit_column_is_long(self):
        if self.unit_column is not None and self.format != "long":
            raise ValueError("unit_column names a long export's unit column: it needs format = 'long' (a wide "
                             "export gives units in its header or a units row)")
        return self


class Fault(_Strict):
    """Where the fault enters and how the injection is scaled (Eq. 10-15)."""

    column: str = Field(min_length=1, description="the input column the fault enters, or 'output' (a sensor fault)")
    gain: float = Field(default=1.0, description="D of x = x_0 + D f (-1 for a reduction); non-zero")
    injection_gain: float = Field(default=1.0, description="G_n, column units per unit of switching output; "
                                                           "a positive injection must raise the model output")
    injection_sign: Literal[-1, 1] | None = Field(default=None, description="the sign of G_n alone, for fit --tune "
                                                                         "to choose its size (default +1; "
                                                                         "ignored when injection_gain is given)")
    kind: Literal["offset", "gain"] = Field(default="offset", description="'offset': x = x_0 + D f; 'gain': "
                                                                          "x = x_0 (1 + D f), f a fraction")
    label: str | None = Field(default=None, min_length=1, description="the fault's name in outputs, e.g. "
                                                                      "'air-flow loss' (default: 'fault')")
    unit: str | None = Field(default=None, min_length=1, description="the fault's unit in outputs, e.g. 'kg/s' "
                                                                     "(a gain fault is shown in %)")
    expected_max: float | None = Field(default=None, gt=0.0, description="the largest fault expected, in f's "
                                                                          "units (fit --tune sizes the estimator "
                                                                          "for it)")
    time_scale_s: float | None = Field(default=None, gt=0.0, description="how fast the fault grows: the time to "
                                                                         "reach expected_max, s (fit --tune; "
                                                                         "default: the held-out record's length)")
    direction: Literal["both", "positive", "negative"] = Field(
        default="both", description="the sign a fault of this kind can take: 'positive' for a share lost or a leak "
                                    "(f >= 0), 'negative', or 'both'; alarms are then raised on that side only, and "
                                    "the default forecast limit lies on it")

    @field_validator("gain", "injection_gain")
    @classmethod
    def _non_zero(cls, v):
        if v == 0.0:
            raise ValueError("must be non-zero")
        return v


class Estimator(_Strict):
    """The sliding-mode estimator (defaults: §4.3's surface and relay, Table 1's gain and filters)."""

    c1: float = Field(default=P.SEC43_C1, ge=0.0, description="S = c1 de/dt + c2 e (Eq. 29)")
    c2: float = Field(default=P.SEC43_C2, ge=0.0, description="see c1; not both zero")
    switching: Literal["relay", "sign"] = Field(default="relay", description="hysteresis relay (§4.3) or M sign(S)")
    relay: list[float] = Field(default=list(P.SEC43_RELAY), min_length=4, max_length=4,
                               description="[switch on, switch off, high, low]: off <= on, low < high")
    gain: float = Field(default=P.TABLE1_SWITCHING_GAIN, gt=0.0, description="M of 'sign' switching")
    aaf_tau_s: float = Field(default=P.TABLE1_AAF_TAU_S, gt=0.0, description="anti-aliasing filter 1/(tau s+1), s")
    fef_tau_s: float = Field(default=P.TABLE1_FEF_TAU_S, gt=0.0,
                             description="fault estimation filter 1/(tau s+1)^2, s")

    @model_validator(mode="after")
    def _consistent(self):
        if self.c1 == 0.0 and self.c2 == 0.0:
            raise ValueError("c1 and c2 must not both be zero")
        on, off, high, low = self.relay
        if not off <= on:
            raise ValueError(f"relay switch off ({off}) must be <= switch on ({on})")
        if not low < high:
            raise ValueError(f"relay low ({low}) must be < high ({high})")
        return self


class Training(_Strict):
    """Identification settings of the fuzzy relational model."""

    forgetting: float = Field(default=1.0, gt=0.0, le=1.0, description="GRLS forgetting factor lambda (Eq. 4)")
    initial_covariance: float = Field(default=1e6, gt=0.0, description="P(0) = initial_covariance I; batch ridge "
                                                                      "1/initial_covariance")
    trace_max: float | None = Field(default=None, gt=0.0, description="GRLS wind-up bound on trace(P); default "
                                                                      "the trace of P(0)")
    output_sets: int = Field(default=2, ge=2, description="number of uniform output (consequent) sets on the output "
                                                          "range widened by one span each side; more sets let a "
                                                          "model with several output lags keep its confidences "
                                                          "inside [0, 1]")


class Validity(_Strict):
    """When a sample counts as valid for fault estimation (f_hat is held where it does not)."""

    conditions: list[str] = Field(default=[], description="gating conditions 'column OP number' (OP one of >=, <=, "
                                                          ">, <, ==, !=), all of which must hold, e.g. "
                                                          "'fan_on >= 0.5'")
    min_coverage: float = Field(default=0.5, ge=0.0, le=1.0, description="share of a sample's firing strength on "
                                                                         "rules the training excited")
    weak_fraction: float = Field(default=0.1, ge=0.0, lt=1.0, description="no authority below this share of the "
                                                                          "typical fault-channel gain")
    integrating: bool = Field(default=False, description="the plant integrates (a tank, a store with small "
                                                         "losses): where the model does not settle, the fault "
                                                         "input's authority is the sign of its one-step effect")
    settle_start_multiple: float = Field(default=1.0, ge=0.0, description="settling after a start, in multiples "
                                                                          "of RF + AaF + FEF time constants")
    settle_restart_multiple: float = Field(default=3.0, ge=0.0, description="settling after a restart with f_hat "
                                                                            "held, in multiples of RF + AaF")


class Truth(_Strict):
    """Where the data keep the true fault (simulations), for the error figures."""

    column: str = Field(min_length=1, description="column holding the true fault")


class ConfigSchema(_Strict):
    """A model configuration file (TOML)."""

    sample_time_s: float = Field(gt=0.0, description="rows are this far apart, s")
    output: str = Field(min_length=1, description="the column the model predicts")
    antecedents: list[Antecedent] = Field(min_length=1, description="[[antecedents]] tables: column and lag")
    columns: dict[str, Column] = Field(description="[columns.NAME]: every column used, its range and partition")
    fault: Fault | None = Field(default=None, description="[fault]: the fault channel (needed to estimate; a model "
                                                          "can be fitted without it)")
    estimator: Estimator = Field(default_factory=Estimator, description="[estimator]: optional")
    training: Training = Field(default_factory=Training, description="[training]: optional")
    truth: Truth | None = Field(default=None, description="[truth]: optional")
    validity: Validity = Field(default_factory=Validity, description="[validity]: optional")
    reading: Reading | None = Field(default=None, description="[reading]: optional; a trend log (datetimes, units, "
                                                              "roles, gaps) instead of a plain numeric table")

    @model_validator(mode="after")
    def _columns_declared(self):
        used = [a.column for a in self.antecedents] + [self.output]
        missing = sorted({c for c in used if c not in self.columns})
        if missing:
            raise ValueError("; ".join(f"column {c!r} is used but has no [columns.{c}] table" for c in missing))
        no_range = sorted({c for c in used if self.columns[c].range is None})
        if no_range:
            raise ValueError("; ".join(f"[columns.{c}]: missing key 'range' (the model uses {c!r})" for c in no_range))
        roles = {}
        for name, col in self.columns.items():
            if col.role is not None:
                roles.setdefault(col.role, []).append(name)
        twice = {r: c for r, c in roles.items() if len(c) > 1}
        if twice:
            raise ValueError("; ".join(f"role {r!r} is given to several columns: {', '.join(c)}" for r, c in twice.items()))
        if self.fault is not None and self.fault.column != "output" and \
                self.fault.column not in {a.column for a in self.antecedents}:
            raise ValueError(f"[fault] column {self.fault.column!r} is not an antecedent column (or 'output')")
        return self


def _fields_at(loc):
    """The valid keys of the table at ``loc`` (a pydantic error location), or None if unknown."""
    model, skip = ConfigSchema, False
    for part in loc[:-1]:
        if skip or isinstance(part, int):
            skip = False
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        ann = field.annotation
        candidates = [a for a in (ann, *getattr(ann, "__args__", ())) if isinstance(a, type) and issubclass(a, BaseModel)]
        if not candidates:
            return None
        model = candidates[0]
        skip = getattr(ann, "__origin__", None) is dict  # the next part is a key of the mapping (a column name)
    return list(model.model_fields)


def _where(loc):
    tables = [str(p) for p in loc[:-1] if not isinstance(p, int)]
    if not tables:
        return "the top level of the file"
    if tables[0] == "columns" and len(tables) > 1:
        return f"[columns.{tables[1]}]"
    if tables[0] == "antecedents":
        return "[[antecedents]]"
    return f"[{'.'.join(tables)}]"


def _describe(err):
    loc = err["loc"]
    key = loc[-1] if loc else ""
    if err["type"] == "extra_forbidden":
        valid = _fields_at(loc) or []
        close = difflib.get_close_matches(str(key), valid, n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else f"; valid keys: {', '.join(valid)}" if valid else ""
        where = _where(loc)
        return f"unknown key {key!r} {'at' if where.startswith('the top') else 'in'} {where}{hint}"
    if err["type"] == "missing":
        where = _where(loc)
        return f"missing key {key!r} {'at' if where.startswith('the top') else 'in'} {where}"
    name = ".".join(str(p) for p in loc)
    got = err.get("input")
    msg = err["msg"].removeprefix("Value error, ")
    if not name:
        return msg
    if err["type"] in ("float_type", "int_type", "bool_type", "string_type", "list_type", "dict_type",
                       "model_type", "literal_error", "int_from_float"):
        return f"{name}: {msg}, got {got!r}"
    return f"{name}: {msg}" if not loc or err["type"] == "value_error" else f"{name}: {msg} (got {got!r})"


def validate_config(raw, source="config"):
    """The validated :class:`ConfigSchema` of a raw configuration dict; :class:`ConfigError` otherwise."""
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: a configuration is a table of keys, got {type(raw).__name__}")
    try:
        return ConfigSchema.model_validate(raw)
    except ValidationError as err:
        lines = [_describe(e) for e in err.errors()]
        raise ConfigError(f"{source}: " + ("; ".join(lines))) from None


def schema_reference():
    """The schema as text: every table, key, type, default and meaning."""
    out = ["Model configuration (TOML).  Tables and keys; * marks a required key.", ""]
    for title, model in (("top level", ConfigSchema), ("[[antecedents]]", Antecedent), ("[columns.NAME]", Column),
                         ("[fault]", Fault), ("[estimator]", Estimator), ("[training]", Training),
                         ("[truth]", Truth), ("[validity]", Validity), ("[reading]", Reading)):
        out.append(title)
        for name, f in model.model_fields.items():
            if model is ConfigSchema and name in ("antecedents", "columns", "fault", "estimator", "training", "truth",
                                                     "validity", "reading"):
                continue
            req = "*" if f.is_required() else " "
            ann = getattr(f.annotation, "__name__", None) or str(f.annotation).replace("typing.", "")
            default = "" if f.is_required() else f" (default {f.get_default(call_default_factory=True)!r})"
            out.append(f"  {req} {name}: {ann}{default} — {f.description or ''}")
        out.append("")
    return "\n".join(out)
