"""Monitoring a unit from files: start a unit from a fitted model, update it with a new data file, show it.

These are what ``incipient monitor start|update|show`` run; they read and write through
:mod:`incipient.monitor.store` (atomic, locked) and read data files column by column, batch by batch, so
memory follows the batch, not the record.
"""

import os
import warnings
from pathlib import Path

import numpy as np

from ..io.trendlog import UNIT_READING_KEYS
from ..units import DAY_S
from .core import FaultMonitor, MonitorWarning
from .spec import DEFAULT_MAX_GAP_S, MonitorSpec
from .store import Unit, events_path, history_dir, history_parts, load_unit, read_events, read_history, save_unit, \
    unit_lock, write_events

__all__ = ["spec_from_model_file", "start_unit", "update_unit", "estimate_file", "unit_summary", "alarm_status",
           "ESTIMATOR_OVERRIDES", "BATCH_ROWS"]

#: rows read and estimated at a time (a long record is processed in batches of this many rows)
BATCH_ROWS = 65_536
#: estimator settings ``monitor start`` may change without re-fitting: config section and key
ESTIMATOR_OVERRIDES = {"c1": ("estimator", "c1"), "c2": ("estimator", "c2"),
                       "aaf_tau_s": ("estimator", "aaf_tau_s"), "fef_tau_s": ("estimator", "fef_tau_s"),
                       "injection_gain": ("fault", "injection_gain"), "fault_column": ("fault", "column"),
                       "fault_gain": ("fault", "gain"), "fault_kind": ("fault", "kind"),
                       "fault_direction": ("fault", "direction")}


def spec_from_model_file(model_path, schedule=None, overrides=None, max_gap_s=DEFAULT_MAX_GAP_S, alarm=None,
                         points=None, warn_alarm=True, reading=None, **guards):
    """A :class:`MonitorSpec` from a model written by ``incipient fit`` (its configuration is stored in it),
    with ``schedule`` (None: FE only), estimator ``overrides`` (keys of :data:`ESTIMATOR_OVERRIDES`) and
    ``alarm`` settings (keywords of :func:`~incipient.monitor.alarms.alarm_spec`: threshold, clear,
    persistence_s, clear_s, factor; None values take the defaults, which derive the threshold from the band)
    and ``points``: this unit's mapping file for its trend logs (:mod:`incipient.io.points`), which replaces
    the one kept with the model (one model, many units whose exports name their points differently).
    ``warn_alarm``: warn when the alarm can never be raised with these settings (False where no alarm is
    watched, as in ``incipient estimate``).  ``reading``: this unit's [reading] keys over the model's
    (:data:`~incipient.io.trendlog.UNIT_READING_KEYS`: how its exports write their time stamps and text)."""
    from ..io import ModelConfig
    from ..models import FuzzyRelationalModel

    model = _load_model(model_path)
    if "config" not in model.saved_extra_:
        raise ValueError(f"{model_path} has no configuration: write it with `incipient fit`")
    raw = _deep_copy(model.saved_extra_["config"])
    fitted_with_fault = raw.get("fault") is not None
    given = {k for k, v in (overrides or {}).items() if v is not None}
    if not fitted_with_fault and given & {"injection_gain", "fault_gain", "fault_kind", "fault_direction"} and \
            "fault_column" not in given:
        raise ValueError(f"{model_path} was fitted without a [fault] table: name the fault channel with "
                         "--fault-column (an input column or 'output')")
    fitted = ModelConfig.from_dict(_deep_copy(raw)).estimator(model).to_dict() if fitted_with_fault else None
    for key, value in (overrides or {}).items():
        if value is None:
            continue
        if key not in ESTIMATOR_OVERRIDES:
            raise ValueError(f"unknown estimator setting {key!r}; known: {sorted(ESTIMATOR_OVERRIDES)}")
        section, name = ESTIMATOR_OVERRIDES[key]
        raw.setdefault(section, {})[name] = value
    given_reading = {k: v for k, v in (reading or {}).items() if v is not None}
    if given_reading:
        from ..io.trendlog import uses_trend_log as _reads_logs

        unknown = sorted(set(given_reading) - set(UNIT_READING_KEYS))
        if unknown:
            raise ValueError(f"unknown [reading] setting(s) {unknown} for a unit; known: {list(UNIT_READING_KEYS)}")
        if not _reads_logs(raw, points):
            raise ValueError(f"{model_path} reads plain tables (t_s in seconds since 1970 UTC), not trend logs: a "
                             f"trend log's reading setting ({', '.join(sorted(given_reading))}) has nothing to apply "
                             "to; fit with a [reading] table for a unit that reads trend logs")
        raw["reading"] = {**(raw.get("reading") or {}), **given_reading}
    if points is not None:
        from ..io.points import load_points, mapping_columns, resolve_points

        mapping = load_points(points)
        resolve_points(mapping_columns(raw), mapping, source=str(points))
        raw["reading"] = {**(raw.get("reading") or {}), "points": mapping}
    from ..io.trendlog import reading_settings, uses_trend_log

    if uses_trend_log(raw):  # a trend log's gaps follow its [reading] max_gap_s (what every update applies)
        max_gap_s = float(reading_settings(raw)["max_gap_s"])
    cfg = ModelConfig.from_dict(raw)
    assert isinstance(model, FuzzyRelationalModel)
    from ..trust import EstimateTrust

    if not cfg.has_fault:
        raise ValueError(f"{model_path} was fitted without a [fault] table, so it has no fault channel: name it "
                         "with --fault-column (and --fault-gain, --injection-gain), or fit again with [fault]")
    est = cfg.estimator(model)
    checked = fitted_with_fault and est.fault_channel == fitted["fault_channel"] and \
        est.fault_kind == fitted["fault_kind"]
    if checked and np.sign(est.injection_gain) != np.sign(fitted["injection_gain"]):
        raise ValueError(f"injection_gain {est.injection_gain:g} has the opposite sign of the one the model was fitted "
                         f"and checked with ({fitted['injection_gain']:g}): the fit measured the fault channel "
                         f"{est.fault_channel!r} with that sign, and the estimator's loop needs it (with the other, "
                         "no sample is valid); give a gain of the fitted sign")
    trust = EstimateTrust.from_fit(model.saved_extra_.get("trust"), est) if checked else None
    if trust is not None and trust.band is not None and est.to_dict() != fitted:
        # the band is the spurious f_hat of the fitted settings: other filters or surface give another one
        trust = EstimateTrust.for_estimator(est, trust.rule, None)
    if not checked:
        # the channel came now: validity without the fit-time authority floor, no band
        from ..trust import ValidityRule

        v = cfg.validity
        rule = ValidityRule(est.fault_channel, float(np.sign(est.injection_gain)), None, v["min_coverage"],
                            v["settle_start_multiple"], v["settle_restart_multiple"], cfg.validity_conditions(),
                            est.fault_kind, integrating=v["integrating"])
        trust = EstimateTrust.for_estimator(est, rule, None)
        warnings.warn(f"the fault channel {est.fault_channel!r} ({est.fault_kind}) was named at monitor start, not "
                      + ("at fit" if not fitted_with_fault else
                         f"the one fitted ({fitted['fault_channel']!r}, {fitted['fault_kind']})")
                      + ": its sign was not checked on the training data and the estimates carry no band (fit with "
                      "a [fault] table for this channel, or with --tune, to get both)", UserWarning, stacklevel=2)
    if checked and trust is not None and trust.band is None and (model.saved_extra_.get("trust") or {}).get("band"):
        also = " and no bias map (it was fitted with the band)" if (model.saved_extra_.get("trust") or {}).get(
            "bias_map") else ""
        warnings.warn("the band stored with the model was calibrated for other estimator settings: estimates "
                      f"carry no band{also} (fit again with these settings to calibrate one)", UserWarning,
                      stacklevel=2)
    from .alarms import alarm_spec

    from ..trust.saturation import reachable_range

    lo, hi = reachable_range(est)
    band = None if trust is None else trust.band
    given = {k: v for k, v in (alarm or {}).items() if v is not None}
    side = fault_side(raw)
    alarm_rule = alarm_spec(band, **given, reach=alarm_reach(est), side=side)
    if alarm_rule is None and warn_alarm and band is not None:  # the default needs f_hat beyond its reach
        default = alarm_spec(band, **{k: v for k, v in given.items() if k != "clear"}, side=side)
        warnings.warn(f"no alarm is armed: the default threshold, {default.threshold:.4g} from the band "
                      f"(+-{band.half_width:.4g}), would need f_hat beyond {default.f_hat_level(band.half_width):.4g}, "
                      f"but f_hat cannot reach beyond +-{alarm_reach(est):.4g} short of its limit (its range is "
                      f"[{lo:.4g}, {hi:.4g}]): the band is too wide for this estimator to tell a fault it can size "
                      "from the model's own error with the default margin. Give --alarm-threshold to watch anyway "
                      "(an alarm nearer the band is raised by the model's error too, where the season or the load "
                      "differs from the training record's), or fit with a larger [fault] expected_max (--tune "
                      "then sizes the injection for it and calibrates the band with it)", UserWarning, stacklevel=2)
    if alarm_rule is not None and warn_alarm:
        level = alarm_rule.f_hat_level(None if band is None else band.half_width)
        reach = alarm_reach(est)
        if level > reach:  # the edge the status line and the report use: beyond it f_hat is the limit, not the fault
            warnings.warn(f"this alarm can never be raised: it needs f_hat beyond {alarm_rule.signed(level)} (the threshold plus "
                          f"the band), but f_hat cannot reach beyond +-{reach:.4g} short of its limit (its range is "
                          f"[{lo:.4g}, {hi:.4g}] with these settings); give a lower --alarm-threshold or a larger "
                          "--injection-gain", UserWarning, stacklevel=2)
    return MonitorSpec.with_schedule(est, schedule, truth_column=cfg.truth_column, max_gap_s=max_gap_s, config=raw,
                                     trust=trust, alarm=alarm_rule, **guards)


def _band_in_use(spec, learned):
    """The band the unit's estimates carry now (a dict, or None): the fit's, or, once a learned model is in
    use, the one the fit calibrated without the bias map (``EstimateTrust.bounds``)."""
    trust = spec.trust
    if trust is None or trust.band is None:
        return None
    return {"half_width": float(trust.band_in_use(learned).half_width),
            "bias_map": bool(trust.bias_map is not None and not learned)}


def fault_side(config):
    """The sign a fault can take by the model's configuration (its ``[fault] direction``): +1, -1, 0 either."""
    from .alarms import SIDES

    return SIDES[((config or {}).get("fault") or {}).get("direction") or "both"]


def unit_time_zone(spec):
    """The time zone a unit's trend logs are stamped in (their [reading] time_zone), None for a unit that
    reads plain tables (its times are seconds, not stamps)."""
    from ..io.trendlog import reading_settings, uses_trend_log

    cfg = spec.config or {}
    return str(reading_settings(cfg)["time_zone"]) if uses_trend_log(cfg) else None


def unit_clock(spec):
    """How a unit's times are written for a person, as a function of t (s): for a unit that reads trend logs
    (its times are seconds since 1970 UTC) the date and time in its logs' time zone (:func:`unit_time_zone`,
    with the zone's abbreviation), else the seconds and the day counted from 0 (a simulated record's), or the
    UTC date of seconds since 1970 (:func:`~incipient.units.time_text`)."""
    from ..units import format_time, time_text

    zone = unit_time_zone(spec)
    if zone is not None:
        return lambda t: format_time(t, True, zone)
    return lambda t: time_text(float(t))  # a record's own seconds and day, or a date for seconds since 1970


def alarm_reach(estimator):
    """The largest |f_hat| short of the estimator's limit (outside the at-limit zone of
    :func:`~incipient.trust.saturation.at_limit`): what a default alarm threshold may ask of f_hat."""
    from ..trust.saturation import reach_short_of_limit, reachable_range

    return reach_short_of_limit(reachable_range(estimator))


def _load_model(path):
    from ..models import FuzzyRelationalModel

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such model file: {path}")
    try:
        return FuzzyRelationalModel.load(path)
    except Exception as err:
        raise ValueError(f"{path}: not a model written by `incipient fit` ({type(err).__name__}: {err})") from None


def _deep_copy(d):
    import json

    return json.loads(json.dumps(d))


def start_unit(spec, path, force=False):
    """Create the unit ``path`` (a new state with no samples seen) for ``spec``; refuses to overwrite an
    existing unit unless ``force`` (which also clears its history)."""
    path = Path(path)
    if path.suffix != ".state":
        raise ValueError(f"a unit state file must end in .state, got {path.name!r}")
    if not path.parent.exists():
        raise FileNotFoundError(f"directory {path.parent} does not exist")
    with unit_lock(path):
        if path.exists() and not force:
            raise FileExistsError(f"{path} exists: a unit is already monitored there (use --force to start anew)")
        hist = history_dir(path)
        if hist.exists():
            for p in (*hist.glob("part-*.parquet"), events_path(path)):
                p.unlink(missing_ok=True)
        save_unit(path, spec, FaultMonitor(spec).start(), parts=0)
    return path


def _estimate_batches(monitor, state, data_path, progress=None, points=None):
    """Yield (MonitorResult, state) per batch of the data file.

    A trend log (the model's configuration has a [reading] table, or ``points`` maps its points) is read
    whole onto the sample grid (:mod:`incipient.io.trendlog`) and estimated in one update, its gaps
    bridged or restarted by the [reading] ``max_gap_s`` rule; a plain table is read batch by batch."""
    from ..io.tables import read_columns
    from ..io.trendlog import uses_trend_log

    spec = monitor.spec
    wanted = [spec.output, *spec.inputs, *spec.extra_columns]
    optional = [spec.time_column] + ([spec.truth_column] if spec.truth_column else [])
    if uses_trend_log(spec.config or {}, points):
        from ..io.points import as_mapping
        from ..io.trendlog import read_trend_log

        log = read_trend_log(data_path, spec.config, wanted, optional[1:], points=as_mapping(points),
                             cov_seed=state.cov_last)
        table = log.table(optional[1:])
        result, state = FaultMonitor(spec.replace(max_gap_s=log.max_gap_s)).update(table, state)
        state = state.replace(cov_last=log.cov_last or None)  # the change-of-value holds go on in the next file
        if progress is not None:
            progress(len(table["t_s"]))
        yield result, state
        return
    for batch in read_columns(data_path, wanted, optional, batch_rows=BATCH_ROWS):
        result, state = monitor.update(batch, state)
        if spec.truth_column is not None and spec.truth_column not in batch:
            # said once for the file (the first batch's warning), not once per batch
            monitor = FaultMonitor(spec.replace(truth_column=None))
            spec = monitor.spec
        if progress is not None:
            progress(len(next(iter(batch.values()))))
        yield result, state


class _Writers:
    """Incremental Parquet/CSV writers to temporary files, renamed into place by :meth:`commit`."""

    def __init__(self):
        self.items = {}  # final path -> (temporary path, writer)

    def add(self, final, table):
        """Append ``table`` to the file ``final`` (opened, under a temporary name, on first use)."""
        import pyarrow as pa
        import pyarrow.csv as pcsv
        import pyarrow.parquet as pq

        final = Path(final)
        if final not in self.items:
            if final.suffix.lower() not in (".parquet", ".csv"):
                raise ValueError(f"output file must end in .csv or .parquet, got {final.name!r}")
            tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
            # known before the writer creates the file: an interruption inside its constructor leaves nothing
            self.items[final] = (tmp, None)
            if final.suffix.lower() == ".parquet":
                # statistics of the time column only (its min/max give a part's time span unread; those of every
                # estimate column cost about 15 % of the history's write); the float columns byte-stream-split
                # and LZ4-compressed: a third smaller than plain snappy pages, written about as fast (-17 % to +10 % in
                # three measurements), read 10-33 % faster
                # (snappy alone hardly shrinks float noise)
                names = table.schema.names
                w = pq.ParquetWriter(tmp, table.schema, compression="lz4",
                                     use_dictionary=[c for c in ("stage",) if c in names],
                                     use_byte_stream_split=[f.name for f in table.schema if pa.types.is_floating(f.type)],
                                     write_statistics=[c for c in ("t_s",) if c in names])
            else:
                w = pcsv.CSVWriter(tmp, table.schema, write_options=pcsv.WriteOptions(quoting_style="needed"))
            self.items[final] = (tmp, w)
        self.items[final][1].write_table(table)

    def commit(self):
        for final, (tmp, w) in self.items.items():
            w.close()
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, final)
        self.items = {}

    def abort(self):
        for tmp, w in self.items.values():
            try:
                if w is not None:  # None: interrupted while it was being opened
                    w.close()
            finally:
                tmp.unlink(missing_ok=True)
        self.items = {}


def _remove_stale_temporaries(*finals):
    """Temporary files an interrupted (killed) writer left beside ``finals``: removed if their process is gone."""
    for final in finals:
        final = Path(final)
        for tmp in final.parent.glob(f".{final.name}.tmp-*"):
            try:
                pid = int(tmp.name.rsplit("-", 1)[1])
                os.kill(pid, 0)
            except (ValueError, ProcessLookupError):
                tmp.unlink(missing_ok=True)
            except PermissionError:
                pass


#: columns of an estimates file (``--out``); the history keeps every column of :class:`MonitorResult`
OUT_COLUMNS = ("t_s", "f_hat", "f_hat_model", "stage", "residual", "y", "filled", "valid", "f_hat_lo", "f_hat_hi", "at_limit", "fault")


def _arrow(result, history):
    """The result as an Arrow table: history rows carry every column and always ``fault`` (NaN when
    unknown); an estimates file carries :data:`OUT_COLUMNS` (``fault`` only with the truth, ``f_hat_model``
    only with a bias map)."""
    import pyarrow as pa

    cols = result.columns()
    if history:
        if "fault" not in cols:
            cols["fault"] = np.full(len(result), np.nan)
    else:
        cols = {k: v for k, v in cols.items() if k in OUT_COLUMNS}
    # the stage as a two-word dictionary: converting '<U2' strings one by one costs more than the estimate
    cols["stage"] = pa.DictionaryArray.from_arrays(pa.array((result.stage == "MI").astype(np.int8)),
                                                   pa.array(["FE", "MI"]))
    return pa.table(cols)


def update_unit(path, data_path, out_path=None, wait_s=60.0, progress=None):
    """Update the unit ``path`` with the rows of ``data_path``: append them to its history, write their
    estimates to ``out_path`` (optional, .csv or .parquet), save the new state.  All or nothing: an error or
    an interruption leaves the unit as it was.  Returns a summary dict (see :func:`unit_summary`) with the
    update's own figures under ``'update'``."""
    path = Path(path)
    if out_path is not None and Path(out_path).suffix.lower() not in (".csv", ".parquet"):
        raise ValueError(f"--out must end in .csv or .parquet, got {Path(out_path).name!r}")
    if not path.exists():
        raise FileNotFoundError(f"no such unit state file: {path} (create one with `incipient monitor start`)")
    if path.suffix != ".state":  # every unit's file does (start_unit); say what this one is, without a lock file
        load_unit(path)
        raise ValueError(f"a unit state file must end in .state, got {path.name!r}")
    with unit_lock(path, wait_s):
        unit = load_unit(path)
        monitor = FaultMonitor(unit.spec)
        state = unit.state
        part = unit.parts + 1
        hist = history_dir(path)
        hist.mkdir(exist_ok=True)
        _remove_stale_temporaries(path, *hist.glob("part-*.parquet"), hist / f"part-{part:06d}.parquet",
                                  *([out_path] if out_path is not None else []))
        writers = _Writers()
        n_rows, mi, restarts, alarms, dropped, mi_updates, run_offs = 0, 0, [], [], {}, [], []
        n_valid = n_at_limit = 0
        try:
            for result, state in _estimate_batches(monitor, state, data_path, progress):
                if len(result) == 0:
                    continue
                n_rows += len(result)
                n_valid += int(result.valid.sum())
                n_at_limit += int((result.valid & result.at_limit).sum())
                mi += len(result.updates)
                mi_updates += result.updates
                run_offs += result.run_offs
                restarts += result.events
                alarms += result.alarms
                for k, v in result.dropped.items():
                    dropped[k] = dropped.get(k, 0) + v
                writers.add(hist / f"part-{part:06d}.parquet", _arrow(result, True))
                if out_path is not None:
                    writers.add(out_path, _arrow(result, False))
            if n_rows == 0 and state is not unit.state:
                # rows, but every one without a value of a model column (a sensor dead all day, a held point's
                # last reading missing): nothing to estimate, and nothing to refuse; the rows are counted as
                # dropped (a plain table's) or were gaps (a trend log's incomplete samples), the change-of-value
                # holds go on, and the unit goes on after the gap (refused, the file would stop it for good).
                # A file without rows at all leaves the state as it was (the same value): that is an error
                warnings.warn(f"{Path(data_path).name}: every sample lacks a value of a model column: nothing "
                              "estimated (a gap; the estimator restarts after it)", MonitorWarning, stacklevel=2)
                part = unit.parts
                save_unit(path, unit.spec, state, parts=part)
            else:
                if n_rows == 0:
                    raise ValueError(f"{data_path} has no rows to estimate")
                writers.commit()
                write_events(path, unit.parts, alarms, part)
                save_unit(path, unit.spec, state, parts=part)
        except BaseException:
            writers.abort()
            raise
    summary = unit_summary(Unit(unit.spec, state, part), path, metrics=False)
    summary["update"] = {"rows": n_rows, "mi_stages": mi, "mi_updates": mi_updates, "run_offs": run_offs,
                         "restarts": restarts,
                         "alarms": alarms,
                         "dropped": dropped, "part": part, "valid_rows": n_valid,
                         "at_limit_fraction": n_at_limit / n_valid if n_valid else 0.0}
    return summary


def estimate_file(spec, data_path, out_path=None, progress=None, points=None):
    """One monitor update over a whole data file from a fresh state (``incipient estimate``): returns the
    concatenated :class:`MonitorResult` columns as a dict and the final state; writes ``out_path``.
    ``points``: a unit's mapping file (or dict) for a trend log, over the one kept with the model."""
    monitor = FaultMonitor(spec)
    writers = _Writers()
    keep = []
    state = monitor.start()
    try:
        for result, state in _estimate_batches(monitor, state, data_path, progress, points):
            if len(result):
                keep.append(result)
                if out_path is not None:
                    writers.add(out_path, _arrow(result, False))
        if not keep:
            raise ValueError(f"{data_path} has no rows to estimate")
        writers.commit()
    except BaseException:
        writers.abort()
        raise
    return keep, state


def unit_summary(unit, path, metrics=True):
    """What ``monitor show`` prints: the spec, the state's figures and, with ``metrics``, the alarm events
    and error metrics if the history has a truth (this reads the whole history)."""
    from ..results import error_metrics

    spec, state = unit.spec, unit.state
    out = {"unit": str(path), **state.summary(spec.sample_time_s), "spec": spec.describe()}
    out["days_seen"] = out["time_seen_s"] / DAY_S
    out["history_parts"] = unit.parts
    out["alarm"] = None if spec.alarm is None else alarm_status(spec.alarm, state.alarm, spec.sample_time_s)
    from ..learning.olfes import model_learned

    # a model an MI update learned is in use: the bias map no longer applies, the band is the one without it
    out["model_learned"] = bool(model_learned(state.learning.model, spec.model))
    out["band_in_use"] = _band_in_use(spec, out["model_learned"])
    if not metrics:
        return out
    if out["alarm"] is not None:
        events = read_events(path, unit.parts).drop(columns="part").to_dict("records")
        out["alarm"]["events"] = [{k: v.item() if hasattr(v, "item") else v for k, v in e.items()} for e in events]
    fc = standing_forecast(path, unit)
    out["forecast"] = None if fc is None else fc.to_dict()
    hist = read_history(path, unit.parts, columns=["t_s", "f_hat", "fault"]) if unit.parts else None
    out["history_rows"] = 0 if hist is None else len(hist)
    if hist is not None and len(hist) and np.isfinite(hist["fault"].to_numpy()).any():
        known = np.isfinite(hist["fault"].to_numpy())
        h = hist[known]
        out["metrics"] = error_metrics(h["t_s"].to_numpy(), h["fault"].to_numpy(), h["f_hat"].to_numpy(),
                                       float(h["t_s"].iloc[0]))
    return out




def standing_forecast(path, unit, limit=None, window_days=None):
    """The unit's forecast now (:func:`~incipient.monitor.forecast.unit_forecast`: toward ``limit``, by
    default the alarm's level), from the last ``window_days`` of its history, read column by column and
    only as far back as that (the parts' time statistics skip older row groups).  ``None`` without a limit
    or an alarm, or without history."""
    import pyarrow.parquet as pq

    from .forecast import DEFAULT_WINDOW_DAYS, unit_forecast

    window_days = DEFAULT_WINDOW_DAYS if window_days is None else float(window_days)
    spec = unit.spec
    last = unit.state.summary(spec.sample_time_s).get("last_t_s")
    files = history_parts(path, unit.parts)
    if (limit is None and spec.alarm is None) or not files or last is None:
        return None
    since = float(last) - window_days * DAY_S
    parts = [pq.read_table(f, columns=["t_s", "f_hat", "valid"], filters=[("t_s", ">=", since)]) for f in files]
    t = np.concatenate([p.column("t_s").to_numpy() for p in parts])
    if not t.size:
        return None
    f_hat = np.concatenate([p.column("f_hat").to_numpy() for p in parts])
    valid = np.concatenate([p.column("valid").to_numpy(zero_copy_only=False) for p in parts])
    return unit_forecast(spec, t, f_hat, valid, limit, window_days)


def alarm_status(alarm, alarm_state, sample_time_s):
    """Plain data on a unit's alarm: the rule (:class:`~incipient.monitor.alarms.AlarmSpec`) and where its
    :class:`~incipient.monitor.alarms.AlarmState` stands (active sign, since when; valid time confirmed
    toward raising or clearing)."""
    st = alarm_state.to_dict()
    return {"rule": alarm.to_dict(), "active": st["active"], "raised_at_t_s": st["raised_at_t_s"],
            "pending_sign": st["pending_sign"], "pending_s": st["pending_n"] * sample_time_s,
            "pending_since_t_s": st["pending_since_t_s"], "clearing_s": st["clearing_n"] * sample_time_s,
            "clearing_since_t_s": st["clearing_since_t_s"]}
