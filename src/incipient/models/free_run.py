"""Refining an identified FRM for free run: what the sliding-mode observer does with its model.

Least squares (the batch fit and GRLS, Eq. 4) fit the fuzzy relational model one step ahead: each
prediction sees the measured output lags.  The observer of Fig. 4 runs the model in free run (its output
lags are its own predictions, Eq. 25's T'_ao), where small one-step errors can compound into a large bias.
:func:`refine_free_run` starts from the least-squares confidences and minimises the free-run (simulation)
error over the training segments by trust-region least squares (``scipy.optimize.least_squares``, 'trf'
with bounds; its LSMR subproblem solver, as the Jacobian is tall), with the exact Jacobian from forward sensitivities (:func:`incipient.kernels.frm.
frm_free_run_jacobian`).  The parameters are the rules' crisp consequents g_r = sum_j R_rj c_j, bounded to
the consequent universe, which keeps every confidence in [0, 1]: R is rebuilt from g as its memberships
in the output sets.  Only rules the training data excited are changed; a small ridge toward the
least-squares solution keeps rules the free run barely sees where least squares put them.
"""

from dataclasses import dataclass

import numpy as np

from .._validate import positive
from ..kernels import frm as K
from .fuzzy_sets import triangular_memberships

__all__ = ["refine_free_run", "FreeRunRefinement", "free_run_rmse"]


@dataclass(frozen=True)
class FreeRunRefinement:
    """What :func:`refine_free_run` did: free-run RMSE over the segments before and after (output units),
    parameters changed, iterations (function evaluations) and scipy's termination message."""

    rmse_before: float
    rmse_after: float
    n_parameters: int
    n_evaluations: int
    message: str

    def to_dict(self):
        return {"rmse_before": self.rmse_before, "rmse_after": self.rmse_after, "n_parameters": self.n_parameters,
                "n_evaluations": self.n_evaluations, "message": self.message}


#: a free-run sensitivity beyond this many output spans per unit of a (normalised) consequent means the
#: model's own-output feedback is locally unstable along the record: the linearisation is meaningless there
_SENSITIVITY_LIMIT = 1e6


class _Diverged(Exception):
    pass


def _segments(data):
    return list(data) if isinstance(data, (list, tuple)) else [data]


def free_run_rmse(model, data, masks=None, mode="free-run"):
    """Free-run (or 'one-step') RMSE of ``model`` (a :class:`~.fuzzy_relational.FuzzyRelationalModel` or a
    :class:`~.arx.LinearARX`: anything with ``predict(data, mode)``, ``output`` and ``max_lag``) over one
    record or a list of segments (each run from its own measured lags), pooled over the predicted samples,
    or over those ``masks`` (per segment, rows max_lag..; None for all of a segment's) select."""
    sq, n = 0.0, 0
    for i, seg in enumerate(_segments(data)):
        e = model.predict(seg, mode)  # checks the columns, naming a missing one
        y = np.asarray(seg[model.output], dtype=float)[model.max_lag:]
        e = e - y
        if masks is not None and masks[i] is not None:
            e = e[np.asarray(masks[i], dtype=bool)]
        sq += float(np.sum(e * e))
        n += e.size
    return float(np.sqrt(sq / n)) if n else float("nan")


def _prepared(model, seg, stride, mask=None):
    cols = {v: model._series(seg, v) for v in (*model.input_names, model.output)}
    L = model.max_lag
    n = len(cols[model.output])
    if n <= L + 1:
        raise ValueError(f"a training segment of {n} rows is too short for max_lag={L}")
    exog = np.ascontiguousarray(np.column_stack([cols[v] for v in model.input_names])[L:]) if model.input_names \
        else np.zeros((n - L, 0))
    rows = np.arange(n - L, dtype=np.int64) if mask is None else np.flatnonzero(np.asarray(mask, dtype=bool))
    return exog, model._history(cols, L), cols[model.output][L:], np.ascontiguousarray(rows[::stride])


def refine_free_run(model, data, max_evaluations=30, max_rows=10_000, ridge=1e-3, masks=None, fill_unvisited=True):
    """Refine a fitted FRM's confidences to minimise its free-run error on ``data``; returns the report.

    Parameters
    ----------
    model : FuzzyRelationalModel
        Fitted, with sum-product composition and height defuzzification (the reduction to crisp
        consequents needs both); changed in place (``set_confidences``) only if the free-run error falls.
    data : mapping or list of mappings
        The training record or segments (each free-runs from its own measured lags).
    max_evaluations : int
        Function evaluations of the trust-region solver (each one free run with sensitivities).
    max_rows : int
        Residuals used per evaluation, spread evenly over the samples (the run itself uses every sample).
    ridge : float
        Weight of the pull toward the least-squares consequents, per parameter, relative to the
        root-sum-square residual scale: small, it only decides rules the free run cannot see.
    masks : list of bool arrays or None
        Per segment (rows max_lag..), the samples whose free-run error counts (e.g. where the validity
        conditions hold: the fan on); the run itself goes through every sample.  Default all.
    fill_unvisited : bool
        Refill the unvisited rules from their refined neighbours (True, as after least squares), or keep
        the values they start with (False: a start that already defines them, such as the ARX start).
    """
    from scipy.optimize import least_squares

    model._require_fitted()
    if model.composition != "sum-product" or model.defuzzification != "height":
        raise ValueError("free-run refinement needs composition='sum-product' and defuzzification='height', got "
                         f"{model.composition!r} and {model.defuzzification!r}")
    positive("max_evaluations", max_evaluations)
    positive("max_rows", max_rows)
    segs = _segments(data)
    masks = [None] * len(segs) if masks is None else list(masks)
    total = sum(len(model._series(s, model.output)) - model.max_lag if m is None else int(np.sum(m))
                for s, m in zip(segs, masks))
    if total == 0:
        raise ValueError("no sample to refine on (the masks select none)")
    stride = max(1, int(np.ceil(total / max_rows)))
    prepared = [_prepared(model, s, stride, m) for s, m in zip(segs, masks)]
    centres, _ = model._output_sets()
    g0 = model.R_ @ centres
    free = np.flatnonzero(~model.unvisited_)
    param_of_rule = np.full(model.n_rules, -1, dtype=np.int64)
    param_of_rule[free] = np.arange(free.size)
    args = model._kernel_args()
    ante, grid = args[:4], args[4:7]
    y_lo, y_hi = args[-2], args[-1]
    n_res = sum(p[3].size for p in prepared)
    weight = ridge * np.sqrt(n_res / max(free.size, 1)) * (y_hi - y_lo)
    cache = {}

    def evaluate(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            g = g0.copy()
            g[free] = x
            res, jac = [], []
            for exog, hist, y, rows in prepared:
                out = np.empty(exog.shape[0])
                J = np.empty((rows.size, free.size))
                K.frm_free_run_jacobian(exog, hist.copy(), *ante, *grid, g, y_lo, y_hi, param_of_rule, rows, out, J)
                if not np.all(np.abs(J) <= _SENSITIVITY_LIMIT * (y_hi - y_lo)):  # NaN fails too
                    raise _Diverged
                res.append(out[rows] - y[rows])
                jac.append(J)
            res.append(weight * (x - g0[free]))
            jac.append(weight * np.eye(free.size))
            cache[key] = (np.concatenate(res), np.vstack(jac))
        return cache[key]

    before = free_run_rmse(model, segs, masks)
    try:
        sol = least_squares(lambda x: evaluate(x)[0], g0[free], jac=lambda x: evaluate(x)[1], bounds=(0.0, 1.0),
                            method="trf", tr_solver="lsmr", max_nfev=int(max_evaluations), x_scale="jac")
    except _Diverged:
        return FreeRunRefinement(before, before, int(free.size), 0,
                                 "not refined: the free run's sensitivities to the consequents diverge (the "
                                 "model's own-output feedback is locally unstable along the record)")
    g = g0.copy()
    g[free] = sol.x
    theta_before = model.theta_.copy()
    model.set_confidences(triangular_memberships(g, model.consequent.breakpoints), fill_unvisited)
    after = free_run_rmse(model, segs, masks)
    if not after < before:
        model.set_confidences(theta_before, fill_unvisited)
        after = before
    return FreeRunRefinement(before, after, int(free.size), int(sol.nfev), str(sol.message))
