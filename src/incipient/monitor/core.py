"""The fault monitor: ``result, state = monitor.update(table, state)``, the one code path of every
estimate (a whole record is one update; a day at a time gives the same numbers)."""

import warnings
from dataclasses import replace

import numpy as np

from ..io.cells import mark_missing
from ..io.tables import time_seconds
from ..trust.validity import settled_after_run_off
from ..units import time_text
from .alarms import scan_alarms
from .result import MonitorResult
from .spec import MonitorSpec
from .state import MonitorState

__all__ = ["FaultMonitor", "DataOrderError", "MonitorWarning"]

#: times within this fraction of a sample of the grid count as on it
_GRID_TOL = 1e-6


class DataOrderError(ValueError):
    """The data overlap or precede what the unit has already seen, or their times go backwards."""


#: a column that moves but stays within this fraction of its range above the low end, over at least
#: SQUEEZED_MIN_ROWS rows, is said (a valve logged 0-1 read by a model of 0-100 %: silently 1 % open)
SQUEEZED_FRACTION = 0.02
SQUEEZED_MIN_ROWS = 100
#: valid samples further than this share of a column's declared range beyond the fault-free data's range are said
TRAINED_MARGIN = 0.02
#: ... in a warning when they are at least this share of the valid samples of the rows estimated (fewer are
#: counted, for `monitor show` and the report, but not warned of: a stray minute a day is no season)
BEYOND_WARN_SHARE = 0.01
#: an update of at least this many rows, most of them further apart than the gap rule bridges, is refused
SPACING_MIN_ROWS = 10


class MonitorWarning(UserWarning):
    """Something in the data the monitor handled by its stated rule (dropped rows, a missing truth column)."""


class FaultMonitor:
    """A fault monitor for one unit, from its :class:`MonitorSpec`.

    >>> monitor = FaultMonitor(spec)
    >>> state = monitor.start()
    >>> result, state = monitor.update(day1, state)     # day1: a DataFrame or dict of columns
    >>> result, state = monitor.update(day2, state)

    The state is a value (nothing passed in is changed); saving and loading it between updates
    (:mod:`incipient.monitor.store`) gives the same numbers as one update over the whole record.
    """

    def __init__(self, spec):
        if not isinstance(spec, MonitorSpec):
            raise TypeError(f"spec must be a MonitorSpec, got {type(spec).__name__}")
        self.spec = spec
        self._describe = spec.describe()
        trust = (getattr(spec.model, "saved_extra_", None) or {}).get("trust") or {}
        self._trained = {c: tuple(r) for c, r in (trust.get("trained_ranges") or {}).items()}
        from ..io.trendlog import reading_settings, uses_trend_log

        cfg = spec.config or {}
        log = uses_trend_log(cfg)
        self._zone = str(reading_settings(cfg)["time_zone"]) if log else None  # a trend log's unit
        self._log_time = str(reading_settings(cfg)["time_column"]) if log else None
        # a plain table's declared error numbers (a trend log's reader has set them missing already)
        self._missing_values = {} if log else {c: v["missing_values"] for c, v in (cfg.get("columns") or {}).items()
                                               if v.get("missing_values")}

    def _when(self, t_s):
        """A time for a message: the unit's local time first where its trend logs name a zone, then UTC."""
        return time_text(t_s, self._zone)

    def start(self):
        """The state of a unit that has seen nothing yet."""
        return MonitorState(estimator=None, learning=self.spec.learning.initial_state())

    # ------------------------------------------------------------------ input
    def _columns(self, table):
        spec = self.spec
        names = (spec.output, *spec.inputs, *spec.extra_columns)
        cols = list(table.keys()) if hasattr(table, "keys") else []
        missing = [c for c in names if c not in cols]
        if missing:
            raise ValueError(f"data lack column(s) {missing} that the model needs (have {cols})")
        n = len(table[spec.output])
        data = np.empty((n, len(names)))
        for j, c in enumerate(names):
            try:
                data[:, j] = np.asarray(table[c], dtype=float)
            except (TypeError, ValueError) as err:
                raise ValueError(f"column {c!r} is not numeric ({err})") from None
            if c in self._missing_values:  # a sensor's error number: a missing value (the row is dropped, said)
                data[:, j] = mark_missing(data[:, j], self._missing_values[c])
        t = None
        if spec.time_column in cols:
            t = time_seconds(table[spec.time_column], spec.time_column)
        elif self._log_time is not None and self._log_time in cols:  # a trend log's file passed in as read
            raise ValueError(f"the data hold the trend log's time column {self._log_time!r}, but the monitor takes "
                             f"its times from column {spec.time_column!r} (seconds or datetimes since 1970 UTC); "
                             "without it the rows would be taken as consecutive samples and the dates lost. Read "
                             "the file as the unit does (incipient.monitor.unit.update_unit, or "
                             "incipient.io.trendlog.read_trend_log(...).table()), or give the times as "
                             f"{spec.time_column!r}")
        self._check_ranges(names[:1 + len(spec.inputs)], data, t, self._running(names, data))
        truth = None
        if spec.truth_column is not None:
            if spec.truth_column in cols:
                truth = np.asarray(table[spec.truth_column], dtype=float)
            else:
                warnings.warn(f"the truth column {spec.truth_column!r} is not in the data: no error metrics",
                              MonitorWarning, stacklevel=3)
        return names, data, t, truth

    def _running(self, names, data):
        """Rows of ``data`` (columns ``names``) where the validity rule's gating conditions hold (a fan on),
        or None without conditions."""
        trust = self.spec.trust
        if trust is None or not trust.rule.conditions:
            return None
        from ..trust.validity import conditions_hold

        return conditions_hold(trust.rule.conditions, {c: data[:, j] for j, c in enumerate(names)}, len(data))

    def _check_ranges(self, names, data, t=None, running=None):
        """Values outside a column's declared range: an error naming the first row (and its time ``t``) when
        the configuration says ``out_of_range = "error"``; a warning with the count when they lie far outside
        (wrong units?).  (Within the range's margin the model clips them, as it did in training.)  A column
        whose values move only near its range's low end is warned of too (a point logged in other units),
        judged on the ``running`` rows (where the gating conditions hold) when given: a stopped fan's flow
        sits at zero, which says nothing of its units."""

        def at(i):
            return f"row {i}" if t is None or not np.isfinite(t[i]) else f"row {i} ({self._when(t[i])})"

        from ..io.config import FAR_OUTSIDE, far_outside

        for j, c in enumerate(names):
            var = self.spec.model.variables[c]
            v = data[:, j]
            if v.size == 0:
                continue
            lo, hi = float(v.min()), float(v.max())  # most blocks lie inside: two reductions, no masks
            span = var.hi - var.lo
            if running is None:
                on, on_lo, on_hi = v.size, lo, hi
            else:
                on = int(running.sum())
                on_lo, on_hi = (float(v[running].min()), float(v[running].max())) if on else (lo, hi)
            if on >= SQUEEZED_MIN_ROWS and var.lo <= on_lo < on_hi <= var.lo + SQUEEZED_FRACTION * span:
                # one message per column (a record read in blocks says it once): no counts or values in it
                warnings.warn(f"column {c!r}: its values move, but only within {100 * SQUEEZED_FRACTION:g} % of its "
                              f"range [{var.lo:g}, {var.hi:g}] above its low end: a point logged in another unit "
                              "(0-1 where the model expects %, say)? If not, ignore this", MonitorWarning,
                              stacklevel=4)
            if var.lo <= lo and hi <= var.hi:
                continue
            margin = FAR_OUTSIDE * (var.hi - var.lo)
            if var.out_of_range != "error" and var.lo - margin <= lo and hi <= var.hi + margin:
                continue
            if var.out_of_range == "error":
                bad = (v < var.lo) | (v > var.hi)
                if bad.any():
                    i = int(np.argmax(bad))
                    raise ValueError(f"column {c!r} has {v[i]:g} at {at(i)}, outside its range [{var.lo:g}, "
                                     f"{var.hi:g}] (out_of_range = 'error')")
            far = far_outside(var, v)
            if far.any():
                k = int(far.sum())
                warnings.warn(f"column {c!r}: {k} value(s) far outside its range [{var.lo:g}, {var.hi:g}] (first "
                              f"at {at(int(np.argmax(far)))}: {v[far][0]:g} in the model's unit); they are "
                              "clipped - wrong units?",
                              MonitorWarning, stacklevel=4)

    def _times(self, t, n, state):
        dt = self.spec.sample_time_s
        col = self.spec.time_column
        if t is None:
            t0 = 0.0 if state.t_next_s is None else state.t_next_s
            return t0 + np.arange(n) * dt
        bad = ~np.isfinite(t)
        if bad.any():
            raise ValueError(f"column {col!r} has a missing or non-finite time at row {int(np.argmax(bad))}")
        d = np.diff(t)
        if (d <= 0).any():
            i = int(np.argmax(d <= 0))
            raise DataOrderError(f"column {col!r} must increase: row {i + 1} ({t[i + 1]:g} s) does not come after "
                                 f"row {i} ({t[i]:g} s)")
        if state.t_next_s is not None and t[0] < state.t_next_s - _GRID_TOL * dt:
            seen = state.t_next_s - dt
            k = int(np.searchsorted(t, state.t_next_s - _GRID_TOL * dt))
            tail = (f"; its first {k} row(s) lie at or before that, the rest after: drop those rows (a first row "
                    f"that repeats the last sample seen with the same values is skipped by itself)" if k < len(t) else
                    "; every row lies at or before that (this file, or a later one, was given already?)")
            raise DataOrderError(
                f"the data start at {self._when(t[0])}, but this unit has already seen samples up to "
                f"{self._when(seen)}: "
                f"overlapping or earlier data are refused (nothing was changed){tail}")
        return t

    # ------------------------------------------------------------------ update
    def update(self, table, state):
        """Estimate over the new rows of ``table`` (columns: the model's output and inputs, optionally the
        time column and the truth column).  Returns ``(MonitorResult, new_state)``."""
        if not isinstance(state, MonitorState):
            raise TypeError(f"state must be a MonitorState, got {type(state).__name__}")
        spec = self.spec
        dt = spec.sample_time_s
        names, data, t, truth = self._columns(table)
        n = data.shape[0]
        if n == 0:
            return MonitorResult.empty(truth is not None, self._describe), state
        if self._repeats_last(data, t, state):  # a daily export that starts with the previous one's last reading
            data, t, n = data[1:], t[1:], n - 1
            truth = None if truth is None else truth[1:]
            if n == 0:
                return MonitorResult.empty(truth is not None, self._describe), state
        t = self._times(t, n, state)
        self._check_spacing(t, dt)  # on the rows as given: rows dropped for a missing value are gaps, not this
        ok = np.isfinite(data).all(axis=1)
        dropped = {}
        if not ok.all():
            for j, c in enumerate(names):
                k = int((~np.isfinite(data[:, j])).sum())
                if k:
                    dropped[c] = k
            first = int(np.argmax(~ok))
            warnings.warn(f"{int((~ok).sum())} row(s) with a missing or non-finite value dropped (per column "
                          f"{dropped}; first at row {first}); they are handled as gaps", MonitorWarning, stacklevel=2)
            data, t = data[ok], t[ok]
            truth = None if truth is None else truth[ok]
            if data.shape[0] == 0:
                return MonitorResult.empty(truth is not None, self._describe), \
                    state.replace(n_dropped=state.n_dropped + n)
        steps = self._grid_steps(t, state, dt)
        return self._run(data, t, truth, steps, state, n - data.shape[0], dropped)

    def _check_spacing(self, t, dt):
        """Refuse rows most of which lie further apart than the gap rule bridges: every such row would restart
        the estimator, and nothing would be estimated (times in milliseconds, or a log far coarser than the
        model's sample time)."""
        max_fill = int(np.floor(self.spec.max_gap_s / dt + 1e-9))
        if len(t) < SPACING_MIN_ROWS:
            return
        far = np.diff(t) > (1 + max_fill + 0.5) * dt
        if far.mean() > 0.5:
            gap = float(np.median(np.diff(t)))
            raise ValueError(f"{int(far.sum())} of {len(t) - 1} rows lie further from the row before than the gap "
                             f"rule bridges ({self.spec.max_gap_s:g} s): their median spacing is {gap:g} s against the "
                             f"model's sample time of {dt:g} s; each would restart the estimator and nothing would be "
                             f"estimated. Are the times in seconds (column {self.spec.time_column!r}; milliseconds "
                             "give spacings a thousand times the sample), and is the data sampled as the model is?")

    def _repeats_last(self, data, t, state):
        """Whether the first row is the last sample already seen, again: at its time, with the same output and
        inputs (skipped, not refused: exports that include both midnights repeat it).  A different value there
        is refused as any overlap is."""
        if t is None or state.t_next_s is None or state.last_row is None:
            return False
        dt = self.spec.sample_time_s
        k = state.last_row.shape[0]
        return bool(abs(t[0] - (state.t_next_s - dt)) <= _GRID_TOL * dt and np.array_equal(data[0, :k], state.last_row))

    def _grid_steps(self, t, state, dt):
        """Samples from the previous row (or the last one seen) to each row; 0 for the very first row."""
        prev = np.empty_like(t)
        prev[1:] = t[:-1]
        if state.t_next_s is None:
            prev[0] = t[0]
        else:
            prev[0] = state.t_next_s - dt
        k = (t - prev) / dt
        steps = np.rint(k)
        off = np.abs(k - steps) > 1e-6 * np.maximum(1.0, steps)
        if off.any():
            i = int(np.argmax(off))
            gap = t[i] - prev[i]
            raise ValueError(f"row {i} at {self._when(t[i])} is not on the {dt:g} s sample grid of the unit: "
                             f"{gap:.6g} s after the previous sample ({self._when(prev[i])}), "
                             f"{abs(k[i] - steps[i]) * dt:.3g} s off the nearest whole number of samples")
        if state.t_next_s is None:
            steps[0] = 1
        return steps.astype(np.int64)

    def _run(self, data, t, truth, steps, state, n_dropped, dropped):
        spec = self.spec
        dt = spec.sample_time_s
        learning = spec.learning
        trust = spec.trust
        n_in = len(spec.inputs)
        max_fill = int(np.floor(spec.max_gap_s / dt + 1e-9))
        est_state, lstate = state.estimator, state.learning
        last_row, f_valid = state.last_row, state.f_hat_valid
        f_last = state.f_hat if state.f_hat_model is None else state.f_hat_model  # the estimator's own
        bmap = None if trust is None else trust.bias_map
        bias_z, bias_held, f_out = state.bias_z, state.bias_held, state.f_hat
        f_valid_model = state.f_hat_valid_model
        settled_from = state.settled_from_s
        n_valid = 0
        # split the rows into segments at the long gaps; bridge the short ones
        breaks = np.flatnonzero((steps > 1 + max_fill) | (steps < 1))
        if state.estimator is None:
            breaks = breaks[breaks != 0]
        bounds = [0, *breaks.tolist(), len(t)]
        parts, updates, events, run_offs = [], [], [], []
        n_filled = n_restarts = n_off = 0
        beyond = {}
        for a, b in zip(bounds[:-1], bounds[1:]):
            if a == b:
                continue
            restart = est_state is None or steps[a] > 1 + max_fill
            seg, seg_t, seg_truth, filled = self._bridge(data[a:b], t[a:b], None if truth is None else truth[a:b],
                                                        steps[a:b], None if restart else last_row, dt)
            n_filled += int(filled.sum())
            if restart:
                f0 = 0.0
                if trust is not None:
                    settled_from = float(seg_t[0]) + (trust.settle_start_s if est_state is None else
                                                      trust.settle_restart_s)
                if est_state is not None:
                    # f_hat_held: the f_hat reported before the gap; with a bias map the estimator restarts from
                    # its own (f_hat_held_model), and the map's filters start again
                    event = {"kind": "restart", "t_s": float(seg_t[0]), "gap_s": float((steps[a] - 1) * dt),
                             "f_hat_held": float(f_out)}
                    if bmap is not None:
                        event["f_hat_held_model"] = float(f_last)
                    events.append(event)
                    n_restarts += 1
                    lstate = _restart_learning(lstate)
                    f0 = f_last
                bias_z = None  # the map's filters start again at the first row, as the estimator does
                est = learning.estimator if lstate.model is learning.estimator.model else \
                    learning.estimator.with_model(lstate.model)
                est_state = est.initial_state(seg[0, 0], seg[0, 1:1 + n_in], seg_t[0], f_hat0=f0)
            exog = np.ascontiguousarray(seg[:, 1:1 + n_in])
            first_mi = lstate.in_first_mi  # nothing estimated yet: f_hat held at 0
            out, gate, est_state, lstate, ups = self._learn(seg, exog, filled, est_state, lstate)
            off = out.pop("run_off")
            run_offs += _stretches(seg_t, off)
            learned = out.pop("learned")
            if trust is None:
                out["valid"] = ~off
            else:
                out["valid"] = gate & (seg_t >= settled_from) & ~off
                if off.any():  # after the model was re-anchored the estimator settles as after a restart
                    since = settled_after_run_off(seg_t, off, trust.settle_restart_s)
                    out["valid"] &= seg_t >= since
                    settled_from = max(settled_from, float(since[-1]))
            if first_mi:  # the first MI stage's rows (up to its first FE row) hold a 0 that is no estimate
                fe_rows = np.flatnonzero(out["stage"] == "FE")
                out["valid"][:len(seg) if fe_rows.size == 0 else int(fe_rows[0])] = False
            if bmap is not None:  # the reported f_hat: the estimator's less the map's correction
                held = gate & ~off & (out["stage"] == "FE")  # held where the estimator holds f_hat
                b, bias_z, bias_held = bmap.correction(exog, dt, held, bias_z, bias_held)
                # the map is the fitted model's error: once an MI update is accepted it no longer applies
                out["f_hat_model"] = out["f_hat"]
                out["f_hat"] = np.where(learned, out["f_hat"], out["f_hat"] - b)
                out["without_map"] = learned
            n_off += int(off.sum())
            n_valid += int(out["valid"].sum())
            for c, k in self._beyond_training(seg, out["valid"]).items():
                beyond[c] = beyond.get(c, 0) + k
            where = np.flatnonzero(out["valid"])
            if where.size:
                f_valid = float(out["f_hat"][where[-1]])
                f_valid_model = float(out.get("f_hat_model", out["f_hat"])[where[-1]])
            updates += ups
            parts.append((seg_t, seg, seg_truth, filled, out))
            last_row = seg[-1].copy()
            f_last = float(out.get("f_hat_model", out["f_hat"])[-1])
            f_out = float(out["f_hat"][-1])
        if n_off:
            var = spec.model.variables[spec.output] if hasattr(spec.model, "variables") else None
            rng = "" if var is None else f" [{var.lo:g}, {var.hi:g}]"
            # no count or time in the text: a record read in blocks says it once (the history's valid flags tell)
            warnings.warn(f"the model's output ran off far outside the range{rng} of {spec.output!r} (by more than a "
                          "quarter of it) on some samples: the estimate was held there (not valid) and the model's "
                          "output lags re-anchored on the measurement; a model that does this free-runs poorly on "
                          "these data (the fit's held-out free-run error, and its warnings, say how poorly)",
                          MonitorWarning, stacklevel=3)
        if lstate is not None and lstate.in_first_mi and n_restarts:
            # the first MI stage starts again after every long gap: where no stretch between gaps is as long as
            # the stage, it never ends, and nothing is ever estimated
            mi_h = spec.schedule.mi_s / 3600.0
            warnings.warn(f"on-line learning has not finished its first MI stage ({mi_h:g} h of data without a gap "
                          f"longer than {spec.max_gap_s:g} s): it started again after each of the {n_restarts} "
                          "long gap(s) in these rows, so nothing has been estimated yet (f_hat is held at 0, not "
                          "valid). For data that stop every night, use an MI stage shorter than the daily stretch "
                          "(--online MI_DAYS,FE_DAYS) or fault estimation alone", MonitorWarning, stacklevel=3)
        loud = {c: k for c, k in beyond.items() if k >= BEYOND_WARN_SHARE * n_valid}
        for c in sorted(loud):  # one message per column (a record read in blocks says it once): no counts
            lo, hi = self._trained[c]
            warnings.warn(f"column {c!r}: valid samples lie beyond the range the fit's fault-free data covered "
                          f"([{lo:.4g}, {hi:.4g}], by more than {100 * TRAINED_MARGIN:g} % of the column's range, on "
                          f"{100 * BEYOND_WARN_SHARE:g} % or more of the valid samples of these rows): the "
                          "model extrapolates there, and its estimates may not hold (a season or an operation the "
                          "training record did not show, or the fault itself moving the plant)", MonitorWarning,
                          stacklevel=3)
        result = MonitorResult.from_parts(parts, truth is not None, updates, events, self._describe, dropped, trust,
                                          run_offs)
        alarm = state.alarm
        if spec.alarm is not None:
            raised, alarm = scan_alarms(spec.alarm, dt, result.t_s, result.f_hat, result.f_hat_lo, result.f_hat_hi,
                                        result.valid, state.alarm)
            result = replace(result, alarms=raised)
        new = MonitorState(est_state, lstate, float(result.t_s[-1] + dt), last_row, f_out,
                           state.n_samples + len(result.t_s), state.n_filled + n_filled,
                           state.n_restarts + n_restarts, state.n_dropped + n_dropped, state.seq + 1,
                           settled_from, state.n_valid + n_valid, alarm, f_hat_valid=f_valid, bias_z=bias_z,
                           bias_held=bias_held, f_hat_model=None if bmap is None else f_last,
                           f_hat_valid_model=None if bmap is None else f_valid_model,
                           beyond_trained={c: state.beyond_trained.get(c, 0) + beyond.get(c, 0)
                                           for c in sorted({*state.beyond_trained, *beyond})})
        return result, new

    def _learn(self, seg, exog, filled, est_state, lstate):
        """The learning policy's update over one segment's rows (bridged included), gated by the validity of
        the model in use: the gate depends on the model (its local gains, its rules' coverage), so where an
        MI stage ends inside the rows, and its update may change the model, the rows after it are gated with
        the model it leaves (as an update starting there would be).  Returns (out, gate, est_state, lstate,
        updates); ``gate`` None without a validity rule."""
        spec, trust, learning = self.spec, self.spec.trust, self.spec.learning
        n_in = len(spec.inputs)
        n = len(seg)
        outs, gates, updates = [], [], []
        i = 0
        while i < n:
            j = n
            change = None if trust is None else learning.rows_to_model_change(lstate)
            if change is not None:
                j = min(n, i + max(1, change))
            gate = None
            if trust is not None:
                rows = seg[i:j]
                extra = {c: rows[:, 1 + n_in + k] for k, c in enumerate(spec.extra_columns)}
                extra.update({c: rows[:, k] for k, c in enumerate((spec.output, *spec.inputs))
                              if c in trust.rule.columns})
                gate = trust.gate(lstate.model, rows[:, 0], exog[i:j], lstate.tail_y, lstate.tail_exog, extra)
                # a bridged row is made up (a status interpolated halfway passes '>= 0.5'): f_hat is held there
                gate &= ~filled[i:j]
                gates.append(gate)
            out, est_state, lstate, ups = learning.update(seg[i:j, 0], exog[i:j], est_state, lstate, gate=gate)
            outs.append(out)
            updates += ups
            i = j
        out = outs[0] if len(outs) == 1 else {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}
        return dict(out), (None if trust is None else np.concatenate(gates)), est_state, lstate, updates

    def _beyond_training(self, seg, valid):
        """{column: valid samples} of the model's columns (of ``seg``: output, inputs, ...) with valid samples
        beyond the fault-free data's range by more than :data:`TRAINED_MARGIN` of the column's declared range."""
        out = {}
        if not self._trained or not valid.any():
            return out
        spec = self.spec
        for j, c in enumerate((spec.output, *spec.inputs)):
            if c not in self._trained:
                continue
            var = spec.model.variables[c]
            m = TRAINED_MARGIN * (var.hi - var.lo)
            lo, hi = self._trained[c]
            v = seg[valid, j]
            if v.min() < lo - m or v.max() > hi + m:
                out[c] = int(((v < lo - m) | (v > hi + m)).sum())
        return out

    @staticmethod
    def _bridge(seg, t, truth, steps, left, dt):
        """Insert linearly interpolated rows into the short gaps of a segment (and, with ``left`` the last
        row seen before it, into the gap before its first row).  Returns rows, times, truth (NaN on bridged
        rows) and the ``filled`` flags."""
        gaps = steps - 1
        if left is None:
            gaps = gaps.copy()
            gaps[0] = 0
        n = len(t)
        if not gaps.any():
            return seg, t, truth, np.zeros(n, dtype=bool)
        pos = np.arange(n) + np.cumsum(gaps)  # where each original row lands
        total = int(pos[-1]) + 1
        rows = np.empty((total, seg.shape[1]))
        times = np.empty(total)
        tr = np.full(total, np.nan)
        filled = np.ones(total, dtype=bool)
        rows[pos], times[pos], filled[pos] = seg, t, False
        if truth is not None:
            tr[pos] = truth
        for i in np.flatnonzero(gaps):
            g = int(gaps[i]) + 1
            prev = left if i == 0 else seg[i - 1]
            frac = np.arange(1, g)[:, None] / g
            k = pos[i]
            rows[k - g + 1 : k] = prev + frac * (seg[i] - prev)
            times[k - g + 1 : k] = t[i] - dt * np.arange(g - 1, 0, -1)
        return rows, times, None if truth is None else tr, filled


def _stretches(t, mask):
    """The runs of True in ``mask`` as dicts: ``t_s`` and ``t_last_s`` (of ``t``) of each, its ``samples``."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    cut = np.flatnonzero(np.diff(idx) > 1)
    first = idx[np.r_[0, cut + 1]]
    last = idx[np.r_[cut, idx.size - 1]]
    return [{"t_s": float(t[a]), "t_last_s": float(t[b]), "samples": int(b - a + 1)} for a, b in zip(first, last)]


def _restart_learning(ls):
    """After a long gap: the lag history is gone, and an MI stage in progress starts again (the FE stage's
    recent f̂, from which the next MI stage's held value is taken, is kept)."""
    return replace(ls, pos=0 if ls.stage == "MI" else ls.pos, tail_y=ls.tail_y[:0], tail_exog=ls.tail_exog[:0],
                   buf_y=(), buf_exog=())
