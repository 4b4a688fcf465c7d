"""The model's error as a map of the slow operating point: a correction of f_hat fitted on fault-free data.

On fault-free data every f_hat is spurious: the model's error read through the observer as a fault.  Where
that error follows the operating point (a gain the model has slightly wrong at high load, a bias in cool
weather) it is not noise, and the same operating point gives the same spurious f_hat on later data.  The
bias map predicts it from the model's inputs as the estimator sees them, slowly:

    x_i(n)  = (u_i(n) - lo_i) / (hi_i - lo_i)                 (each input on its declared range)
    z_i(n)  = a z_i(n-1) + (1 - a) x_i(n),  a = exp(-T / tau)  (tau: the FEF's mean delay, order x fef_tau_s)
    b(n)    = c_0 + sum_i (c_i z~_i(n) + d_i z~_i(n)^2)        (least squares on fault-free f_hat)

with z~_i the z_i clipped to the range they had in the samples the map was fitted on (the squares do not
extrapolate), and the monitor reports f_hat - b.  After an on-line learning (MI) update is accepted the
model is no longer the one whose error the map describes: from then on f_hat is reported as the
estimator gives it, with the band calibrated without the map.  The output is not a feature: a sensor
fault moves it, and the map would take the fault for model error.  The filters start at a record's first sample (as the estimator starts
from rest there) and run through samples that are not valid; where the estimator holds f_hat (its gate is
closed) the correction is held too.

``incipient fit`` fits the map on the band's out-of-sample runs (every quarter of the training record,
each estimated with a model that did not see it) and keeps it only where it lowers the spurious f_hat of
quarters it was not fitted on (:func:`judge_bias_map`); the band is then calibrated on f_hat corrected by
maps that did not see the quarter either.  Closed loop: the inputs include controller commands, which
move with a fault; the map, fitted where there is none, then also responds to the fault's effect on them.
"""

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["BiasMap", "map_features", "fit_bias_map", "judge_bias_map", "MIN_GAIN", "MAX_PART_LOSS", "MIN_SAMPLES",
           "SAMPLES_PER_COEFFICIENT"]

#: the map is kept only if it lowers the pooled out-of-part band quantile of |f_hat| by at least this share
MIN_GAIN = 0.05
#: and it makes no single part's quantile larger by more than this share
MAX_PART_LOSS = 0.05
#: valid samples a part needs to count in the judgement
MIN_SAMPLES = 100


@dataclass(frozen=True)
class BiasMap:
    """A fitted bias map (module docstring).  ``columns``: the model inputs, in order; ``lo``, ``hi``:
    their declared ranges; ``tau_s``: the features' filter time constant (the FEF's mean delay);
    ``coef``: c_0, then (c_i, d_i) per input; ``gain``: the share by which it lowered the out-of-part
    quantile of |f_hat| at fit; ``part_quantiles``: per part, (before, after); ``z_lo``, ``z_hi``: each
    low-passed input's range over the samples it was fitted on, to which it is clipped (empty: no clip)."""

    columns: tuple
    lo: tuple
    hi: tuple
    tau_s: float
    coef: tuple
    gain: float = 0.0
    part_quantiles: tuple = ()
    z_lo: tuple = ()
    z_hi: tuple = ()

    def pole(self, sample_time_s):
        """a = exp(-T / tau), the filters' discrete pole (computed once per update, not per sample)."""
        return math.exp(-float(sample_time_s) / self.tau_s)

    def correction(self, exog, sample_time_s, gate=None, z0=None, held=None):
        """(b per row, filter state after the last row, b at the last open gate): the map's prediction over
        ``exog``, held where ``gate`` is False (from ``held``, the value carried from earlier rows, before
        the first open gate; 0 when None).  Compiled (:mod:`.bias_kernel`); a row's value does not depend on
        how many rows came with it (exact resumption)."""
        from .bias_kernel import bias_apply

        exog = np.asarray(exog, dtype=float)
        zs, z = _lowpass(exog, self.lo, self.hi, self.pole(sample_time_s), z0)
        n = exog.shape[0]
        gate = np.ones(n, dtype=np.bool_) if gate is None else np.ascontiguousarray(gate, dtype=np.bool_)
        start = 0.0 if held is None else float(held)
        if n == 0:
            return np.zeros(0), z, start
        clip = bool(self.z_lo)
        k = exog.shape[1]
        lo = np.asarray(self.z_lo if clip else np.zeros(k), dtype=float)
        hi = np.asarray(self.z_hi if clip else np.zeros(k), dtype=float)
        b, last = bias_apply(zs, lo, hi, clip, np.asarray(self.coef, dtype=float), gate, start)
        return b, z, float(last)

    def to_dict(self):
        return {"columns": list(self.columns), "lo": list(self.lo), "hi": list(self.hi), "tau_s": self.tau_s,
                "coef": list(self.coef), "gain": self.gain, "part_quantiles": [list(p) for p in self.part_quantiles],
                "z_lo": list(self.z_lo), "z_hi": list(self.z_hi)}

    @classmethod
    def from_dict(cls, d):
        return cls(tuple(d["columns"]), tuple(d["lo"]), tuple(d["hi"]), float(d["tau_s"]), tuple(d["coef"]),
                   float(d.get("gain", 0.0)), tuple(tuple(p) for p in d.get("part_quantiles", ())),
                   tuple(d.get("z_lo", ())), tuple(d.get("z_hi", ())))


def _lowpass(exog, lo, hi, a, z0):
    """(z (N, k), the filter state after the last row): the inputs normalised on [lo, hi] and low-passed
    with pole ``a`` from ``z0`` (None: the first row's value), by the compiled filter."""
    from .bias_kernel import lowpass_inputs

    exog = np.ascontiguousarray(exog, dtype=float)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    span = hi - lo
    if exog.shape[0] == 0:
        return np.zeros((0, exog.shape[1])), None if z0 is None else np.asarray(z0, dtype=float).copy()
    z = ((exog[0] - lo) / span).copy() if z0 is None else np.array(z0, dtype=float)
    zs = lowpass_inputs(exog, lo, span, float(a), z)
    return zs, z


def map_features(exog, lo, hi, a, z0=None):
    """The least-squares regressors of :class:`BiasMap` (constant, then z_i and z_i^2 per input) over
    ``exog`` (N, n), inputs normalised on [lo, hi] and low-passed with pole ``a`` from state ``z0`` (None:
    the first row), not clipped.  Returns (features, last filter state)."""
    exog = np.asarray(exog, dtype=float)
    n, k = exog.shape
    z, last = _lowpass(exog, lo, hi, a, z0)
    if n == 0:
        return np.zeros((0, 1 + 2 * k)), last
    feats = np.empty((n, 1 + 2 * k))
    feats[:, 0] = 1.0
    feats[:, 1::2] = z
    feats[:, 2::2] = z * z
    return feats, last


#: least-squares samples per coefficient the map needs
SAMPLES_PER_COEFFICIENT = 10


def fit_bias_map(runs, features):
    """Least squares of f_hat on the features over the valid samples of ``runs`` ((t_s, f_hat, valid) per
    record, with ``features`` (N, 1 + 2 n) per record, unclipped); (coefficients, z_lo, z_hi: each z_i's
    range over those samples), or None with fewer than :data:`SAMPLES_PER_COEFFICIENT` samples per
    coefficient."""
    X = np.concatenate([f[np.asarray(r[2], bool)] for r, f in zip(runs, features)])
    y = np.concatenate([np.asarray(r[1], float)[np.asarray(r[2], bool)] for r in runs])
    if y.size < X.shape[1] * SAMPLES_PER_COEFFICIENT:
        return None
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    z = X[:, 1::2]
    return tuple(float(c) for c in coef), tuple(float(v) for v in z.min(axis=0)), tuple(float(v) for v in z.max(axis=0))


def _map(model, tau_s, fitted, gain=0.0, part_quantiles=()):
    """The :class:`BiasMap` of ``model``'s inputs with ``fitted`` = (coef, z_lo, z_hi) of :func:`fit_bias_map`."""
    names = tuple(model.input_names)
    coef, z_lo, z_hi = fitted
    return BiasMap(names, tuple(float(model.variables[c].lo) for c in names),
                   tuple(float(model.variables[c].hi) for c in names), float(tau_s), coef, float(gain),
                   part_quantiles, z_lo, z_hi)


def judge_bias_map(model, tau_s, runs, records, parts, level=0.95):
    """Fit and judge a bias map on the band's runs.  ``runs``: (t_s, f_hat, valid) per record of ``records``;
    ``parts``: each run's part (fold).  For each part a map fitted on the other parts corrects it; the map
    is kept when the pooled ``level`` quantile of the corrected |f_hat| is at least :data:`MIN_GAIN` below
    the uncorrected one and no part's own quantile rises by more than :data:`MAX_PART_LOSS`.

    Returns (BiasMap or None, corrected runs (the out-of-part corrections; the runs unchanged when no map
    is kept), a note saying what was decided)."""
    exogs = [np.column_stack([np.asarray(r[c], dtype=float) for c in model.input_names]) for r in records]
    dt = model.sample_time_s
    lo = [model.variables[c].lo for c in model.input_names]
    hi = [model.variables[c].hi for c in model.input_names]
    feats = [map_features(x, lo, hi, math.exp(-dt / tau_s))[0] for x in exogs]  # the regressors, unclipped
    labels = sorted(set(parts), key=list(parts).index)
    usable = [p for p in labels
              if sum(int(np.asarray(r[2], bool).sum()) for r, q in zip(runs, parts) if q == p) >= MIN_SAMPLES]
    if len(usable) < 2:
        return None, runs, "bias map: not tried (fewer than two parts of the record with valid fault-free samples)"
    corrected = list(runs)
    before, after = [], []
    for p in usable:
        mine = [i for i, q in enumerate(parts) if q == p]
        rest = [i for i, q in enumerate(parts) if q != p and q in usable]
        fitted = fit_bias_map([runs[i] for i in rest], [feats[i] for i in rest])
        if fitted is None:
            return None, runs, "bias map: not tried (too few valid samples to fit it without each part)"
        other = _map(model, tau_s, fitted)  # corrects the part as the monitor would (the same kernel)
        for i in mine:
            t, f, v = runs[i][:3]
            corrected[i] = (t, np.asarray(f, float) - other.correction(exogs[i], dt)[0], v)
        fb = np.concatenate([np.asarray(runs[i][1], float)[np.asarray(runs[i][2], bool)] for i in mine])
        fa = np.concatenate([np.asarray(corrected[i][1], float)[np.asarray(corrected[i][2], bool)] for i in mine])
        before.append(fb)
        after.append(fa)
    q_before = float(np.quantile(np.abs(np.concatenate(before)), level))
    q_after = float(np.quantile(np.abs(np.concatenate(after)), level))
    per_part = tuple((float(np.quantile(np.abs(b), level)), float(np.quantile(np.abs(a), level)))
                     for b, a in zip(before, after))
    gain = 1.0 - q_after / q_before if q_before > 0 else 0.0
    worst = max(a / b - 1.0 if b > 0 else 0.0 for b, a in per_part)
    said = (f"out-of-part {100 * level:g} % quantile of |f_hat| {q_before:.4g} -> {q_after:.4g} "
            f"({100 * abs(gain):.1f} % {'lower' if gain >= 0 else 'higher'}); per part " +
            ", ".join(f"{b:.3g} -> {a:.3g}" for b, a in per_part))
    if gain < MIN_GAIN or worst > MAX_PART_LOSS:
        why = (f"does not lower it by {100 * MIN_GAIN:g} % or more" if gain < MIN_GAIN else
               f"raises one part's by {100 * worst:.0f} % (more than {100 * MAX_PART_LOSS:g} %)")
        return None, runs, f"bias map: not kept, it {why} ({said})"
    fitted = fit_bias_map([runs[i] for i, q in enumerate(parts) if q in usable],
                          [feats[i] for i, q in enumerate(parts) if q in usable])
    bmap = _map(model, tau_s, fitted, gain, per_part)
    out = [corrected[i] if parts[i] in usable else runs[i] for i in range(len(runs))]
    return bmap, out, f"bias map: kept ({said})"
