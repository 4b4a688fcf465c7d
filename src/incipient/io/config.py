"""Model configuration files (TOML) for ``incipient fit`` / ``incipient estimate``: any plant whose inputs
and output are columns of a data file.

A configuration declares the output column, the antecedents (column, lag), each column's range and
partition, the fault channel and the estimator settings.  The README has a worked example; the keys:

``sample_time_s``      sample time of the data, s (rows must be equally spaced at it)
``output``             output column
``[[antecedents]]``    ``column`` and ``lag`` (>= 1); the output's own lags are antecedents too
``[columns.NAME]``     ``range = [lo, hi]`` in the column's units and either ``sets = n`` (uniform) or
                       ``breakpoints = [...]`` (normalised, 0 ... 1); optional ``out_of_range``
                       ('clip' or 'error')
``[fault]``            ``column`` the fault enters (an input column, or "output" for a sensor fault),
                       ``gain`` D (x = x_0 + D f; -1 for a reduction), ``injection_gain`` G_n in the
                       column's units per unit of switching output (its sign must make a positive
                       injection raise the model output)
``[estimator]``        ``c1``, ``c2`` (S = c1 de/dt + c2 e, Eq. 29), ``switching`` 'relay' (``relay = [on,
                       off, high, low]``) or 'sign' (``gain``), ``aaf_tau_s``, ``fef_tau_s``; every key
                       optional, the defaults being §4.3's surface and relay and Table 1's gain M, AaF and
                       FEF (:mod:`incipient.paper`)
``[training]``         optional: ``forgetting``, ``initial_covariance``
``[truth]``            optional: ``column`` holding the true fault, for the error figures
``[reading]``          optional: the data files are building-automation trend logs (datetimes and a time
                       zone, wide or long, gaps, duplicates, change-of-value points); with it, or with a
                       column's ``role``, ``unit`` / ``model_unit``, ``cov`` or ``resample``, every data
                       file is read by :mod:`incipient.io.trendlog` (docs/trend-logs.md)
"""

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import paper as P
from ..blocks.filters import low_pass
from ..models.fuzzy_relational import FuzzyRelationalModel
from ..models.fuzzy_sets import FuzzyVariable
from ..observers.sliding_mode import HysteresisRelay, SignSwitching, SlidingModeFaultEstimator
from .schema import validate_config
from .tables import numeric_column

__all__ = ["ModelConfig", "load_config", "check_training_data", "FitWarning", "far_outside"]

#: the ``[estimator]`` defaults: §4.3's surface and relay, Table 1's gain M and filters (:mod:`incipient.paper`)
_ESTIMATOR_DEFAULTS = {"c1": P.SEC43_C1, "c2": P.SEC43_C2, "switching": "relay", "relay": list(P.SEC43_RELAY),
                       "gain": P.TABLE1_SWITCHING_GAIN, "aaf_tau_s": P.TABLE1_AAF_TAU_S,
                       "fef_tau_s": P.TABLE1_FEF_TAU_S}


def _need(table, key, where):
    if key not in table:
        raise ValueError(f"{where}: missing key {key!r}")
    return table[key]


@dataclass(frozen=True)
class ModelConfig:
    """A parsed configuration (see the module docstring); ``raw`` is the TOML as a dict."""

    raw: dict = field(repr=False)

    @classmethod
    def from_dict(cls, raw, source="config"):
        """Validate ``raw`` against the schema (:mod:`incipient.io.schema`: unknown keys, types, ranges)
        and then build the model and estimator once to check that they fit together."""
        validate_config(raw, source)
        cfg = cls(raw)
        cfg.model()  # validates structure and ranges
        if cfg.has_fault:
            cfg.estimator(cfg.model())
        cfg.validity_conditions()
        return cfg

    @property
    def has_fault(self):
        """Whether the configuration names a fault channel ([fault] table)."""
        return self.raw.get("fault") is not None

    @property
    def validity(self):
        """The [validity] table with its defaults."""
        from .schema import Validity

        return Validity(**self.raw.get("validity", {})).model_dump()

    def validity_conditions(self):
        """The gating conditions of [validity], parsed."""
        from ..trust.validity import Condition

        return tuple(Condition.parse(c) for c in self.validity["conditions"])

    @property
    def reads_trend_log(self):
        """Whether data files are read as trend logs (:func:`~incipient.io.trendlog.uses_trend_log`)."""
        from .trendlog import uses_trend_log

        return uses_trend_log(self.raw)

    def trend_log(self, path, model, extra_columns=(), fitting=False, points=None):
        """The trend log ``path`` read for ``model``'s columns and ``extra_columns`` (a
        :class:`~incipient.io.trendlog.TrendLog`; its :meth:`segments` are training segments)."""
        from .points import as_mapping
        from .trendlog import read_trend_log

        needed = [self.output, *model.input_names, *[c for c in extra_columns if c not in model.variables]]
        return read_trend_log(path, self.raw, needed, points=as_mapping(points), fitting=fitting)

    @property
    def output(self):
        return _need(self.raw, "output", "config")

    @property
    def sample_time_s(self):
        return float(_need(self.raw, "sample_time_s", "config"))

    @property
    def input_columns(self):
        return sorted({a["column"] for a in self.raw["antecedents"]} - {self.output})

    @property
    def truth_column(self):
        return self.raw.get("truth", {}).get("column")

    def _variable(self, name):
        cols = self.raw.get("columns", {})
        if name not in cols:
            raise ValueError(f"config: column {name!r} is used but has no [columns.{name}] table")
        c = cols[name]
        lo, hi = _need(c, "range", f"[columns.{name}]")
        oor = c.get("out_of_range", "clip")
        if "breakpoints" in c:
            return FuzzyVariable(float(lo), float(hi), tuple(c["breakpoints"]), oor)
        return FuzzyVariable.uniform(float(lo), float(hi), int(_need(c, "sets", f"[columns.{name}]")), out_of_range=oor)

    def model(self):
        """An unfitted FuzzyRelationalModel with the configured structure."""
        ants = _need(self.raw, "antecedents", "config")
        if not ants:
            raise ValueError("config: antecedents must not be empty")
        antecedents = tuple((_need(a, "column", "[[antecedents]]"), int(_need(a, "lag", "[[antecedents]]")))
                            for a in ants)
        names = {c for c, _ in antecedents} | {self.output}
        training = dict(self.raw.get("training", {}))
        n_out = int(training.pop("output_sets", 2))
        variables = {n: self._variable(n) for n in sorted(names)}
        y = variables[self.output]
        span = y.hi - y.lo
        out_sets = None if n_out == 2 else FuzzyVariable.uniform(y.lo - span, y.hi + span, n_out)
        return FuzzyRelationalModel(output=self.output, antecedents=antecedents, variables=variables,
                                    sample_time_s=self.sample_time_s, output_sets=out_sets, **training)

    def estimator(self, model):
        """The FRSMO around ``model`` (single-rate at the sample time), as configured."""
        if not self.has_fault:
            raise ValueError("config: no [fault] table, so no fault channel to estimate: add [fault] with the column "
                             "the fault enters (and its gain and injection_gain), then fit again")
        fault = self.raw["fault"]
        e = {**_ESTIMATOR_DEFAULTS, **self.raw.get("estimator", {})}
        if e["switching"] == "relay":
            switching = HysteresisRelay(*(float(v) for v in e["relay"]))
        elif e["switching"] == "sign":
            switching = SignSwitching(float(e["gain"]))
        else:
            raise ValueError(f"[estimator] switching must be 'relay' or 'sign', got {e['switching']!r}")
        return SlidingModeFaultEstimator(
            model, c1=float(e["c1"]), c2=float(e["c2"]), switching=switching, mode="single-rate",
            fault_channel=_need(fault, "column", "[fault]"), fault_gain=float(fault.get("gain", 1.0)),
            injection_gain=float(fault.get("injection_gain", fault.get("injection_sign", 1.0))), aaf=low_pass(float(e["aaf_tau_s"]), P.AAF_ORDER),
            fef=low_pass(float(e["fef_tau_s"]), P.FEF_ORDER), fault_kind=fault.get("kind", "offset"))

    def arrays(self, df, model):
        """(y, exog in the model's input order) of one contiguous record, with clear errors for missing
        columns, gaps in time and non-finite values (:meth:`segments` for data with gaps)."""
        segs = self.segments(df, model)
        if len(segs) > 1:
            n = len(segs[0][self.output])
            raise ValueError(f"rows must be {self.sample_time_s:g} s apart (sample_time_s); the time column jumps "
                             f"between rows {n - 1} and {n}")
        seg = segs[0]
        return seg[self.output], np.column_stack([seg[c] for c in model.input_names])

    def missing_values(self):
        """{column: the numbers its point writes for no reading} of the [columns] that declare some."""
        return {c: list(v["missing_values"]) for c, v in (self.raw.get("columns") or {}).items()
                if v.get("missing_values")}

    def without_missing_values(self, df):
        """A plain table without the rows where a column holds one of its declared ``missing_values`` (a
        sensor's error number): the rows are dropped, and the jump in ``t_s`` splits the record there as a
        gap does (warned, with the count); without a ``t_s`` column to split on, an error naming the row."""
        import warnings

        from .cells import mark_missing

        bad = np.zeros(len(df), dtype=bool)
        for c, values in self.missing_values().items():
            if c in df.columns:
                v = numeric_column(df[c], c)
                bad |= np.isnan(mark_missing(v, values)) & np.isfinite(v)
        if not bad.any():
            return df
        if "t_s" not in df.columns:
            raise ValueError(f"row {int(np.argmax(bad))} holds a declared missing value (missing_values), and without "
                             "a 't_s' column the rows around it cannot be kept apart: add the time column, or leave "
                             "those rows out")
        warnings.warn(f"{int(bad.sum()):,} row(s) hold a column's declared missing value (missing_values): left out, "
                      "the record split there", FitWarning, stacklevel=2)
        return df.loc[~bad].reset_index(drop=True)

    def segments(self, df, model, extra_columns=()):
        """Training segments from a DataFrame: dicts of the model's columns (and ``extra_columns``), split
        where the time column ``t_s`` jumps by more than one sample (lags never cross a gap).  Times that do
        not increase, or steps off the sample grid, are errors naming the rows."""
        needed = [self.output, *model.input_names, *[c for c in extra_columns if c not in model.variables]]
        if len(df) == 0:
            raise ValueError(f"the data have no rows (columns {list(df.columns)})")
        missing = [c for c in needed if c not in df.columns]
        if missing:
            raise ValueError(f"data file lacks column(s) {missing} (has {list(df.columns)})")
        values = {}
        for c in needed:
            v = numeric_column(df[c], c)
            if not np.all(np.isfinite(v)):
                i = int(np.argmax(~np.isfinite(v)))
                raise ValueError(f"column {c!r} has a missing or non-finite value at row {i}")
            values[c] = v
        cuts = [0, len(df)]
        if "t_s" in df.columns and len(df) > 1:
            t = numeric_column(df["t_s"], "t_s")
            if not np.all(np.isfinite(t)):
                raise ValueError(f"column 't_s' has a missing or non-finite time at row {int(np.argmax(~np.isfinite(t)))}")
            steps = np.diff(t) / self.sample_time_s
            k = np.rint(steps)
            backwards = steps <= 0
            off = np.abs(steps - k) > 1e-6 * np.maximum(1.0, k)
            if (backwards | off).any():  # the first bad row, whichever way it is bad
                i = int(np.argmax(backwards | off))
                if backwards[i]:
                    raise ValueError(f"column 't_s' must increase: row {i + 1} does not come after row {i}")
                raise ValueError(f"rows must be {self.sample_time_s:g} s apart (sample_time_s) or whole multiples "
                                 f"of it (a gap); rows {i} and {i + 1} are {t[i + 1] - t[i]:g} s apart")
            cuts = [0, *(np.flatnonzero(k > 1) + 1).tolist(), len(df)]
        return [{c: v[a:b] for c, v in values.items()} for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


class FitWarning(UserWarning):
    """Training data the model can be fitted on, but whose fault estimates will be weak (stated why)."""


#: a value this far outside its column's declared range (as a fraction of the range's span) counts as "far"
FAR_OUTSIDE = 0.1
#: more than this fraction of far-outside values in a training column is an error (wrong units, usually)
MAX_FAR_FRACTION = 0.01


def far_outside(variable, values):
    """Mask of ``values`` more than :data:`FAR_OUTSIDE` of the span outside the variable's range."""
    span = variable.hi - variable.lo
    return (values < variable.lo - FAR_OUTSIDE * span) | (values > variable.hi + FAR_OUTSIDE * span)


def check_training_data(cfg, model, data):
    """Refuse training data a model cannot be identified from, before fitting: a constant column, or a column
    with more than :data:`MAX_FAR_FRACTION` of its values far outside its declared range (wrong units:
    Kelvin for degC, percent for a fraction).  Warns (:class:`FitWarning`) when the fault column barely
    moves: the model then cannot know what a fault there does."""
    import warnings

    fault_col = cfg.raw.get("fault", {}).get("column")
    conditions = cfg.validity_conditions()
    gated = None  # where the [validity] conditions hold, when the data carry their columns
    if conditions and all(c.column in data for c in conditions):
        from ..trust.validity import conditions_hold

        gated = conditions_hold(conditions, data, len(np.asarray(data[model.output])))
    for name in (model.output, *model.input_names):
        v = np.asarray(data[name], dtype=float)
        var = model.variables[name]
        if np.ptp(v) == 0.0 and name != fault_col:  # a still fault column is warned about below
            raise ValueError(f"column {name!r} is constant in the training data (every value {v[0]:g}): a model "
                             "cannot be identified from it")
        outside = far_outside(var, v)
        far = int(np.count_nonzero(outside))
        if far > MAX_FAR_FRACTION * v.size:
            hint = ("are the units those of the configuration (e.g. degC, not K or degF; a fraction, not "
                    "percent)?")
            if gated is not None and np.count_nonzero(outside & ~gated) > 0.5 * far:
                # mostly rows the conditions leave out (a fan off): not the units, but the model sees them too
                hint = (f"{np.count_nonzero(outside & ~gated):,} of them lie where the [validity] conditions "
                        f"({', '.join(str(c) for c in conditions)}) fail, a stopped plant's values: the model is "
                        "fitted on every row, so widen the range to cover them or leave those rows out of the "
                        "training files")
            raise ValueError(
                f"column {name!r}: {far:,} of {v.size:,} values ({100 * far / v.size:.1f} %) lie far outside its "
                f"declared range [{var.lo:g}, {var.hi:g}] (the data span {np.min(v):g} to {np.max(v):g}); {hint}")
        judged = outside if gated is None else outside & gated  # a stopped plant's values are not errors
        if judged.any():  # too few to refuse, but fitted on as if at the range's edge: a sensor's error number?
            far = int(np.count_nonzero(judged))
            worst = float(v[judged][np.argmax(np.abs(v[judged] - 0.5 * (var.lo + var.hi)))])
            warnings.warn(f"column {name!r}: {far:,} of {v.size:,} values lie far outside its declared range "
                          f"[{var.lo:g}, {var.hi:g}] (as far as {worst:g}); the model is fitted on them clipped to "
                          "the range. A sensor's error value (-273.15, 999)? Declare it in [columns."
                          f"{name}] missing_values = [...] (read as missing, the record split there)",
                          FitWarning, stacklevel=2)
    if fault_col in model.variables and fault_col != model.output:
        var = model.variables[fault_col]
        spread = float(np.ptp(data[fault_col])) / (var.hi - var.lo)
        if spread < 0.05:
            warnings.warn(f"the fault column {fault_col!r} spans only {100 * spread:.1f} % of its range in the "
                          "training data, so the model cannot know how a fault there changes the output; fault "
                          "estimates from it will be meaningless. Train on data where that input moves.",
                          FitWarning, stacklevel=2)


def load_config(path, points=None):
    """Parse a TOML configuration file into a validated ModelConfig.

    ``points``: a unit's mapping file (role or column -> the export's point name, :mod:`incipient.io.points`),
    checked against the configuration and kept in its ``[reading] points`` (so a model fitted with it keeps
    it); the data are then read as trend logs."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: not valid TOML ({err})") from None
    if points is not None:
        from .points import load_points, mapping_columns, resolve_points

        mapping = load_points(points)
        resolve_points(mapping_columns(raw), mapping, source=str(points))
        reading = dict(raw.get("reading") or {})
        reading["points"] = {**reading.get("points", {}), **mapping}
        raw = {**raw, "reading": reading}
    return ModelConfig.from_dict(raw, source=str(path))
