"""The fuzzy relational model (FRM, paper §2.1.1, Eq. 3-5) identified by batch least squares or by global
recursive least squares (GRLS, Eq. 4), scikit-learn style.

Data are mappings ``name -> 1-D array`` (a dict or a pandas DataFrame) sampled at ``sample_time_s``.  The
output's own lags are antecedents too (e.g. Eq. 25: T_ao(n) = R o U(n-1) o m_a(n-1) o T_ao(n-1) o
T_ao(n-2)).  Identification regresses the fuzzified output (its memberships in the output sets) on the
firing strengths of the rules (sum-product inference, which is linear in R); R is the projection of the
least-squares estimate onto the confidence constraints (each entry in [0, 1], each rule row summing to
one).  Rules the data never excited (excitation below ``min_excitation``) are filled from their excited
neighbours on the rule grid and reported in ``unvisited_``.

Batch and recursive identification are one estimator.  With P(0) = delta I and lambda = 1, GRLS (Eq. 4)
minimises the ridge criterion |Phi theta - T|^2 + |theta - theta_0|^2 / delta that the batch fit solves,
(G + I / delta) theta = B + theta_0 / delta with G = Phi^T Phi, B = Phi^T T.  The batch fit therefore
keeps the covariance of its estimate, P = (G + I / delta)^-1 (the P that GRLS would have reached on the
same rows), and :meth:`~FuzzyRelationalModel.partial_fit` after :meth:`~FuzzyRelationalModel.fit`
continues from it: batch on A followed by GRLS on B equals batch on A and B together.
"""

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np

from .._validate import finite_array, positive
from ..kernels import frm as K
from .fuzzy_sets import FuzzyVariable, triangular_memberships
from .slot import fault_channel_index

__all__ = ["FuzzyRelationalModel", "LocalTerms"]


class LocalTerms(NamedTuple):
    """Per sample of a record (rows max_lag..), the model's local view of its operating point
    (:meth:`FuzzyRelationalModel.local_terms`)."""

    gain: np.ndarray  #: steady-state gain d y / d channel (NaN where the local dynamics are not stable)
    feedback: np.ndarray  #: summed sensitivity to the output's own lags
    coverage: np.ndarray  #: share of the firing strength on rules the training excited
    inside: np.ndarray  #: every antecedent inside its universe (bool)
    direct: np.ndarray | None = None  #: summed sensitivity to the channel's own lags (the one-step effect)

#: the marker and version of a saved model file (``format`` entry of the ``.npz``)
MODEL_FORMAT = {"format": "incipient-frm", "version": 1}

#: GRLS folds its deferred rank-one corrections into P every this many updates (speed only: the
#: recursion is the same; 64 measured fastest for 625 rules on the reference machine).
GRLS_FOLD_RANK = 64

_COMPOSITIONS = {"sum-product": K.SUM_PRODUCT, "max-min": K.MAX_MIN, "max-product": K.MAX_PRODUCT}
_DEFUZZ = {"height": K.HEIGHT, "cog": K.CENTRE_OF_GRAVITY}


#: the estimator treats a model output further than this share of the output's declared range outside it as a
#: model that has run off in free run (the consequent universe reaches one span beyond each end; on the
#: validation plants' records a fitted model's output went at most 0.11 of the range outside it)
RUN_OFF_MARGIN = 0.25


@dataclass(eq=False)
class FuzzyRelationalModel:
    """MISO fuzzy relational model.

    Parameters
    ----------
    output : str
        Name of the output variable.
    antecedents : tuple of (str, int)
        (variable, lag >= 1) pairs, e.g. (("u", 1), ("m_air", 1), ("t_ao", 1), ("t_ao", 2)).
    variables : dict
        name -> :class:`FuzzyVariable` for every variable named in ``antecedents`` and the output.  The
        output's partition gives the output sets (default two, at the universe's ends).
    sample_time_s : float
        Sample time of the data (10 s for the coil, §3.2).
    composition : {'sum-product', 'max-min', 'max-product'}
        Fuzzy compositional inference for prediction (identification is always sum-product, Eq. 4).
    defuzzification : {'height', 'cog'}
    forgetting : float
        GRLS forgetting factor lambda in (0, 1] (Eq. 4).
    initial_covariance : float
        delta of P(0) = delta * I for :meth:`partial_fit` from scratch; batch fits use the matching ridge
        1 / delta towards the prior, so batch and recursive agree, and leave P = (G + I / delta)^-1 in
        ``P_`` for a later :meth:`partial_fit` to continue from.
    trace_max : float or None
        Wind-up bound of the forgetting (bounded trace): an update skips Eq. 4's division by lambda
        whenever that would take trace(P) above ``trace_max``.  ``None`` (default) means the trace of P(0),
        ``n_rules * initial_covariance``: forgetting may give back uncertainty up to the prior's total but
        never more, so rules the data do not excite cannot wind up.  The bound is shared by all rules:
        while unexcited rules hold most of it (their covariance sits near delta), forgetting acts only as
        far as the excited rules' information lowers the trace (see :attr:`trace_bound`).
    min_excitation : float
        Summed firing strength below which a rule counts as unvisited.
    output_sets : FuzzyVariable or None
        Universe and partition of the output's fuzzy sets (the consequents; §3.2 uses two).  Default: two
        sets at the ends of the output universe widened by one span on each side, [lo - span, hi + span]:
        a model that is linear in its output lags (as a second-order plant is) needs rule confidences that
        extrapolate past the data's range, and with the default they stay inside [0, 1].
    min_samples : int
        Fewer regressor rows than this is an error.
    """

    output: str
    antecedents: tuple
    variables: dict
    sample_time_s: float = 10.0
    composition: str = "sum-product"
    defuzzification: str = "height"
    forgetting: float = 1.0
    initial_covariance: float = 1e6
    trace_max: float | None = None
    min_excitation: float = 1e-3
    min_samples: int = 10
    output_sets: FuzzyVariable | None = None
    input_names: tuple = field(init=False, repr=False)

    def __post_init__(self):
        self.antecedents = tuple((str(v), int(l)) for v, l in self.antecedents)
        names = [v for v, _ in self.antecedents]
        self.input_names = tuple(dict.fromkeys(v for v in names if v != self.output))
        self._check()  # at construction: a bad structure or setting is named where it was given

    # ------------------------------------------------------------------ structure
    def _check(self):
        if not self.antecedents:
            raise ValueError("antecedents must name at least one (variable, lag) pair")
        for var, lag in self.antecedents:
            if lag < 1:
                raise ValueError(f"antecedent lag must be >= 1, got {lag} for {var!r}")
            if var not in self.variables:
                raise ValueError(f"antecedent variable {var!r} has no entry in variables")
        if self.output not in self.variables:
            raise ValueError(f"output {self.output!r} has no entry in variables")
        for name, v in self.variables.items():
            if not isinstance(v, FuzzyVariable):
                raise TypeError(f"variables[{name!r}] must be a FuzzyVariable, got {type(v).__name__}")
        if self.composition not in _COMPOSITIONS:
            raise ValueError(f"composition must be one of {sorted(_COMPOSITIONS)}, got {self.composition!r}")
        if self.defuzzification not in _DEFUZZ:
            raise ValueError(f"defuzzification must be one of {sorted(_DEFUZZ)}, got {self.defuzzification!r}")
        lam = float(self.forgetting)
        if not 0.0 < lam <= 1.0:
            raise ValueError(f"forgetting must lie in (0, 1], got {self.forgetting!r}")
        positive("initial_covariance", self.initial_covariance)
        if self.trace_max is not None:
            positive("trace_max", self.trace_max)
        positive("sample_time_s", self.sample_time_s)
        return lam

    @property
    def max_lag(self):
        return max(l for _, l in self.antecedents)

    @property
    def n_rules(self):
        return int(np.prod([self.variables[v].n_sets for v, _ in self.antecedents]))

    @property
    def trace_bound(self):
        """The bound on trace(P) in force: ``trace_max``, or n_rules * initial_covariance (the trace of
        P(0)) when ``trace_max`` is None."""
        if self.trace_max is None:
            return float(self.n_rules) * float(self.initial_covariance)
        return float(self.trace_max)

    @property
    def consequent(self):
        """The output's fuzzy sets (``output_sets`` or the widened two-set default)."""
        if self.output_sets is not None:
            return self.output_sets
        v = self.variables[self.output]
        span = v.hi - v.lo
        return FuzzyVariable(v.lo - span, v.hi + span, (0.0, 1.0))

    @property
    def n_output_sets(self):
        return self.consequent.n_sets

    def _grid(self):
        sizes = np.array([self.variables[v].n_sets for v, _ in self.antecedents], dtype=np.int64)
        strides = np.ones(len(sizes), dtype=np.int64)
        for i in range(len(sizes) - 2, -1, -1):
            strides[i] = strides[i + 1] * sizes[i + 1]
        bp = np.concatenate([self.variables[v].breakpoints for v, _ in self.antecedents])
        bp_off = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        return sizes, strides, np.ascontiguousarray(bp, dtype=float), bp_off

    def _output_sets(self):
        c = np.array(self.consequent.breakpoints)
        # areas of triangles with peaks at c (half triangles at the ends)
        left = np.diff(c, prepend=c[0])
        right = np.diff(c, append=c[-1])
        return np.ascontiguousarray(c), np.ascontiguousarray(0.5 * (left + right))

    # ------------------------------------------------------------------ data
    def _series(self, data, name):
        if not hasattr(data, "keys"):
            raise TypeError(f"data must be a mapping of columns by name (a DataFrame or a dict of arrays), got "
                            f"{type(data).__name__}")
        if name not in data:
            raise ValueError(f"data has no column {name!r} (columns: {list(data.keys())})")
        return finite_array(f"column {name!r}", np.asarray(data[name], dtype=float))

    def _regressors(self, data, min_rows=None):
        """Normalised antecedent rows X (N', n), output-set targets T (N', J), raw y, and the values clipped
        to their ranges per column ({column: count}, each lag of a column counting; columns without any left
        out)."""
        cols = {v: self._series(data, v) for v in {*dict(self.antecedents), self.output}}
        lengths = {k: len(v) for k, v in cols.items()}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"columns must have equal lengths, got {lengths}")
        n = next(iter(lengths.values()))
        L = self.max_lag
        if n - L < (self.min_samples if min_rows is None else min_rows):
            raise ValueError(f"too few samples: {n} rows give {n - L} regressor rows, need >= {self.min_samples}")
        X = np.empty((n - L, len(self.antecedents)))
        clipped = {}
        for i, (v, lag) in enumerate(self.antecedents):
            _, c = self.variables[v].normalise(cols[v][L - lag : n - lag], name=f"column {v!r}", out=X[:, i])
            clipped[v] = clipped.get(v, 0) + c
        yn = np.empty(n - L)
        _, c = self.variables[self.output].normalise(cols[self.output][L:], name=f"column {self.output!r}", out=yn)
        clipped[self.output] = clipped.get(self.output, 0) + c
        self.consequent.normalise(cols[self.output][L:], name=f"column {self.output!r}", out=yn)
        T = triangular_memberships(yn, self.consequent.breakpoints)
        return X, T, cols, {k: v for k, v in clipped.items() if v}

    def _segment_regressors(self, data):
        """X, T and the values clipped per column of one record or of a list of records (segments stacked)."""
        if not isinstance(data, (list, tuple)):
            X, T, _, clipped = self._regressors(data)
            return X, T, clipped
        if not data:
            raise ValueError("no training segments given")
        parts = [self._regressors(d) for d in data]
        return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                _add_counts(*(p[3] for p in parts)))

    # ------------------------------------------------------------------ identification
    def _prior(self):
        return np.full((self.n_rules, self.n_output_sets), 1.0 / self.n_output_sets)

    def fit(self, data):
        """Batch least squares (accumulated 2**n x 2**n blocks, solved once by Cholesky); returns self.

        Solves (G + I / delta) theta = B + theta_0 / delta (the ridge criterion GRLS minimises with
        lambda = 1, Eq. 4) and keeps P = (G + I / delta)^-1 in ``P_``, the covariance from which
        :meth:`partial_fit` continues.  ``data`` is one record, or a list of records (training segments,
        e.g. the pieces of a log between gaps): each segment's lags are taken inside it, never across."""
        self._check()
        X, T, clipped = self._segment_regressors(data)
        sizes, strides, bp, bp_off = self._grid()
        nr = self.n_rules
        G = np.zeros((nr, nr))
        B = np.zeros((nr, self.n_output_sets))
        exc = np.zeros(nr)
        K.accumulate_normal_equations(X, T, bp, bp_off, strides, G, B, exc, numba.get_num_threads())
        ridge = 1.0 / self.initial_covariance
        rhs = B + ridge * self._prior()
        G[np.diag_indices(nr)] += ridge
        theta, P = _solve_regularised(G, rhs)
        self._set_learned(theta, exc, sum(clipped.values()), X.shape[0], P=P)
        self.clipped_columns_ = clipped
        return self

    def partial_fit(self, data):
        """GRLS (Eq. 4) over ``data``, continuing from the current estimate and covariance (those of a batch
        :meth:`fit`, or of earlier calls), or from the prior theta_0 and P(0) = delta I; returns self."""
        lam = self._check()
        X, T, _, clipped = self._regressors(data)
        _, strides, bp, bp_off = self._grid()
        if not hasattr(self, "theta_"):
            self.theta_ = self._prior()
            self.P_ = None
            self.excitation_ = np.zeros(self.n_rules)
            self.n_clipped_ = 0
            self.n_samples_ = 0
        if self.P_ is None:  # no covariance kept (set to None by the caller, or a model saved without one)
            self.P_ = self.initial_covariance * np.eye(self.n_rules)
        self.P_ = np.ascontiguousarray(self.P_, dtype=float)
        self.theta_ = np.ascontiguousarray(self.theta_, dtype=float)
        errors = np.empty(X.shape[0])
        K.grls_run(X, T, bp, bp_off, strides, self.P_, self.theta_, lam, self.trace_bound, errors,
                   GRLS_FOLD_RANK)
        exc = np.zeros(self.n_rules)
        K.accumulate_excitation(X, bp, bp_off, strides, exc)
        self._set_learned(self.theta_, self.excitation_ + exc, self.n_clipped_ + sum(clipped.values()),
                          self.n_samples_ + X.shape[0], P=self.P_)
        self.clipped_columns_ = _add_counts(getattr(self, "clipped_columns_", {}), clipped)
        self.last_errors_ = errors
        return self

    def _set_learned(self, theta, excitation, clipped, n_samples, P, fill_unvisited=True):
        sizes, *_ = self._grid()
        if not np.any(excitation >= self.min_excitation):
            raise ValueError("the data excite no rule of the model (check ranges and partitions)")
        self.theta_ = theta
        self.P_ = P
        self.excitation_ = excitation
        self.n_clipped_ = int(clipped)
        self.n_samples_ = int(n_samples)
        self.unvisited_ = excitation < self.min_excitation
        self.n_confidences_clipped_ = int(np.sum((theta < 0.0) | (theta > 1.0)))
        R = np.clip(theta, 0.0, 1.0)
        if fill_unvisited:
            R = _fill_from_neighbours(R, self.unvisited_, sizes)
        sums = R.sum(axis=1, keepdims=True)
        R = np.where(sums > 0, R / np.where(sums > 0, sums, 1.0), 1.0 / R.shape[1])
        self.R_ = np.ascontiguousarray(R)

    # ------------------------------------------------------------------ prediction
    def _kernel_args(self):
        _, strides, bp, bp_off = self._grid()
        names = self.input_names
        ante_var = np.array([names.index(v) if v != self.output else len(names) for v, _ in self.antecedents],
                            dtype=np.int64)
        ante_lag = np.array([l for _, l in self.antecedents], dtype=np.int64)
        lo = np.array([self.variables[v].lo for v, _ in self.antecedents], dtype=float)
        hi = np.array([self.variables[v].hi for v, _ in self.antecedents], dtype=float)
        centres, areas = self._output_sets()
        yv = self.consequent
        defuzz = _DEFUZZ[self.defuzzification]
        rw = K.rule_weights(self.R_, centres, areas, defuzz)  # the rules' sum-product weights, once per R
        return (ante_var, ante_lag, lo, hi, bp, bp_off, strides, self.R_, centres, areas, rw,
                _COMPOSITIONS[self.composition], defuzz, float(yv.lo), float(yv.hi))

    def _history(self, cols, n0):
        """History rows for the first prediction at index n0 (rows: lag 1..max_lag)."""
        names = self.input_names
        hist = np.empty((self.max_lag, len(names) + 1))
        for l in range(1, self.max_lag + 1):
            for c, v in enumerate(names):
                hist[l - 1, c] = cols[v][n0 - l]
            hist[l - 1, -1] = cols[self.output][n0 - l]
        return hist

    def predict(self, data, mode="one-step"):
        """Predicted output for rows max_lag.. of ``data``: 'one-step' (measured output lags) or
        'free-run' (simulation feeding back its own outputs).  Returns an array of length N - max_lag."""
        self._require_fitted()
        if mode not in ("one-step", "free-run"):
            raise ValueError(f"mode must be 'one-step' or 'free-run', got {mode!r}")
        cols = {v: self._series(data, v) for v in (*self.input_names, self.output)}
        n = len(cols[self.output])
        L = self.max_lag
        if n <= L:
            raise ValueError(f"too few samples: need more than max_lag={L}, got {n}")
        exog = np.ascontiguousarray(np.column_stack([cols[v] for v in self.input_names])[L:]) if self.input_names \
            else np.zeros((n - L, 0))
        out = np.empty(n - L)
        K.frm_simulate(exog, cols[self.output][L:], mode == "free-run", self._history(cols, L), *self._kernel_args(),
                       out)
        return out

    def score(self, data, mode="free-run"):
        """Root-mean-square prediction error in output units (lower is better)."""
        y = self._series(data, self.output)[self.max_lag :]
        return float(np.sqrt(np.mean((self.predict(data, mode) - y) ** 2)))

    def stage_excitation(self, data):
        """Summed firing strength of each rule over ``data`` (n_rules,), without learning anything."""
        X, _, _, _ = self._regressors(data)
        _, strides, bp, bp_off = self._grid()
        exc = np.zeros(self.n_rules)
        K.accumulate_excitation(X, bp, bp_off, strides, exc)
        return exc

    def local_gains(self, data, channel, rel_step=0.01):
        """Local sensitivity of the model's output to input ``channel`` along ``data`` (rows max_lag..).

        Returns ``(gain, feedback)``, arrays of length N - max_lag: ``gain`` the steady-state gain
        d y / d channel that a sustained change of the input would have at each sample's operating point,
        (sum of d y(k)/d u(k-l) over the input's lags) / (1 - sum of d y(k)/d y(k-l) over the output's lags),
        of the one-step prediction (Eq. 3-5); ``feedback`` the summed output-lag sensitivity (>= 1 where the
        local dynamics are not stable; ``gain`` is then NaN).  ``channel == 'output'`` (a sensor fault) has
        gain 1 everywhere.  An input outside its universe is clipped by the model and has gain 0 there.

        The derivatives are central differences with steps of ``rel_step`` of each variable's universe
        (default 0.01), every lag of the variable moved together; with the sum-product composition (the
        default) they are computed exactly wherever no step reaches a breakpoint or an edge of a universe,
        which is most samples (:func:`~incipient.kernels.frm.frm_local_terms`)."""
        terms = self.local_terms(data, channel, rel_step)
        return terms.gain, terms.feedback

    def local_terms(self, data, channel, rel_step=0.01):
        """:meth:`local_gains` and :meth:`coverage` at once (one pass of one kernel): a :class:`LocalTerms` of
        arrays over rows max_lag.. of ``data``."""
        self._require_fitted()
        positive("rel_step", rel_step)
        cols = {v: self._series(data, v) for v in (*self.input_names, self.output)}
        n = len(cols[self.output])
        L = self.max_lag
        if n <= L:
            raise ValueError(f"too few samples: need more than max_lag={L}, got {n}")
        index = self.channel_index(channel)
        exog = np.ascontiguousarray(np.column_stack([cols[v] for v in self.input_names])[L:])
        g_in, fb = np.empty(n - L), np.empty(n - L)
        lost, inside = np.empty(n - L), np.empty(n - L, dtype=np.bool_)
        yv = self.variables[self.output]
        uv = self.variables[self.input_names[index]] if index >= 0 else yv
        K.frm_local_terms(exog, cols[self.output][L:], self._history(cols, L), index, rel_step * (uv.hi - uv.lo),
                          rel_step * (yv.hi - yv.lo), self.unvisited_, *self._kernel_args(), g_in, fb, lost, inside)
        coverage = 1.0 - lost
        if index < 0:
            return LocalTerms(np.ones(n - L), np.zeros(n - L), coverage, inside, np.ones(n - L))
        with np.errstate(divide="ignore", invalid="ignore"):
            gain = np.where(fb < 1.0, g_in / (1.0 - fb), np.nan)
        return LocalTerms(gain, fb, coverage, inside, g_in)

    def set_confidences(self, theta, fill_unvisited=True):
        """Replace the estimated confidences (n_rules, n_output_sets) and rebuild R_ from them (clipped to
        [0, 1], rows normalised, and unvisited rules filled from their neighbours unless
        ``fill_unvisited=False``: then theta's rows are kept for them too); the covariance and counts are
        kept."""
        self._require_fitted()
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.n_rules, self.n_output_sets):
            raise ValueError(f"theta must have shape {(self.n_rules, self.n_output_sets)}, got {theta.shape}")
        finite_array("theta", theta.ravel())
        self._set_learned(theta.copy(), self.excitation_, self.n_clipped_, self.n_samples_, self.P_,
                          fill_unvisited=fill_unvisited)
        return self

    def firing_strengths(self, data):
        """Per-sample firing (Eq. 3's X): rule indices (N', 2**n) and strengths (N', 2**n), N' = N - max_lag.

        Only the 2**n rules around a sample fire; their strengths are products of memberships and sum to
        one.  A rule's index is its mixed-radix number over the antecedents, last antecedent fastest
        (``np.ravel_multi_index`` order)."""
        X, _, _, _ = self._regressors(data)
        _, strides, bp, bp_off = self._grid()
        nc = 1 << X.shape[1]
        idx, w = np.empty((X.shape[0], nc), dtype=np.int64), np.empty((X.shape[0], nc))
        K.fire_rows(X, bp, bp_off, strides, idx, w)
        return idx, w

    def unvisited_fraction(self, data):
        """Per-sample share of firing strength on unvisited rules (flag predictions with it > 0.5)."""
        self._require_fitted()
        X, _, _, _ = self._regressors(data)
        _, strides, bp, bp_off = self._grid()
        out = np.empty(X.shape[0])
        K.unvisited_weight(X, bp, bp_off, strides, self.unvisited_, out)
        return out

    def coverage(self, data):
        """Per sample (rows max_lag..), how well the training covered its operating point: the share of its
        firing strength on rules the training excited (1 - :meth:`unvisited_fraction`), and whether every
        antecedent lies inside its universe (False where the model clips a value).  Any length > max_lag."""
        self._require_fitted()
        X, _, cols, _ = self._regressors(data, min_rows=1)
        _, strides, bp, bp_off = self._grid()
        unvisited = np.empty(X.shape[0])
        K.unvisited_weight(X, bp, bp_off, strides, self.unvisited_, unvisited)
        L = self.max_lag
        n = X.shape[0] + L
        inside = np.ones(X.shape[0], dtype=bool)
        for v, lag in self.antecedents:
            var = self.variables[v]
            x = cols[v][L - lag: n - lag]
            inside &= (x >= var.lo) & (x <= var.hi)
        return 1.0 - unvisited, inside

    def _require_fitted(self):
        if not hasattr(self, "R_"):
            raise RuntimeError("the model is not fitted: call fit() or partial_fit() first")

    # ------------------------------------------------------------------ estimator slot
    def initial_state(self, exog0):
        """History at rest: every lag holds ``exog0`` and the steady-state output (found by free-run)."""
        self._require_fitted()
        exog0 = np.asarray(exog0, dtype=float).reshape(-1)
        yv = self.variables[self.output]
        hist = np.empty((self.max_lag, len(self.input_names) + 1))
        hist[:, :-1] = exog0
        hist[:, -1] = 0.5 * (yv.lo + yv.hi)
        out = np.empty(500)
        K.frm_simulate(np.tile(exog0, (500, 1)), out, True, hist, *self._kernel_args(), out)
        return hist

    def channel_index(self, name):
        """Index of the fault channel ``name`` (an input name or 'output')."""
        return fault_channel_index(self.input_names, name, self.output)

    def estimator_kernel(self):
        """The compiled estimator loop and its model arguments; the model's output is plausible within
        :data:`RUN_OFF_MARGIN` of the output's declared range beyond its ends (beyond, the loop holds the estimate and
        re-anchors the model's output lags on the measurement)."""
        args = self._kernel_args()
        v = self.variables[self.output]
        margin = RUN_OFF_MARGIN * (v.hi - v.lo)
        return K.run_frm_estimator, args[:-2], (*args[-2:], float(v.lo - margin), float(v.hi + margin))

    # ------------------------------------------------------------------ persistence
    def save(self, path, extra=None):
        """Write structure and learned arrays to ``.npz`` (exact round trip).  ``extra``: a JSON-able dict
        stored beside them (e.g. the estimator configuration), read back as ``saved_extra_``."""
        self._require_fitted()
        from ..results import _atomic_path

        path = Path(path)
        with _atomic_path(path) as tmp, open(tmp, "wb") as fh:  # the name as given (no '.npz' appended)
            self.write_to(fh, extra)
        return path

    def write_to(self, fh, extra=None):
        """:meth:`save` into the open binary file ``fh`` (a file or ``io.BytesIO``)."""
        self._require_fitted()
        meta = {
            "output": self.output, "antecedents": [list(a) for a in self.antecedents],
            "variables": {k: [v.lo, v.hi, list(v.breakpoints), v.out_of_range] for k, v in self.variables.items()},
            "sample_time_s": self.sample_time_s, "composition": self.composition,
            "defuzzification": self.defuzzification, "forgetting": self.forgetting,
            "initial_covariance": self.initial_covariance, "trace_max": self.trace_max,
            "min_excitation": self.min_excitation, "min_samples": self.min_samples,
            "output_sets": None if self.output_sets is None else
            [self.output_sets.lo, self.output_sets.hi, list(self.output_sets.breakpoints), self.output_sets.out_of_range],
        }
        arrays = {"theta": self.theta_, "excitation": self.excitation_, "R": self.R_}
        if self.P_ is not None:
            arrays["P"] = self.P_
        np.savez(fh, format=np.array(json.dumps(MODEL_FORMAT)), meta=np.array(json.dumps(meta)),
                 n=np.array([self.n_clipped_, self.n_samples_]), extra=np.array(json.dumps(extra or {})), **arrays)

    @classmethod
    def load(cls, path):
        """Read a model written by :meth:`save`; anything else is a ``ValueError`` saying it is not an
        incipient model file (and why)."""
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no such model file: {path}")
        try:
            with open(path, "rb") as fh:  # our handle: closed whatever np.load makes of the bytes
                return cls.read_from(fh, path)
        except OSError as err:
            raise ValueError(f"{path}: not an incipient model file ({type(err).__name__}: {err})") from None

    @classmethod
    def read_from(cls, fh, where):
        """:meth:`load` from the open binary file ``fh`` (a file or ``io.BytesIO``); errors name ``where``."""
        import zipfile

        try:
            return cls._load_from(fh, where)
        except (OSError, EOFError, KeyError, TypeError, ValueError, zipfile.BadZipFile) as err:
            if isinstance(err, ValueError) and str(err).startswith(f"{where}:"):
                raise
            raise ValueError(f"{where}: not an incipient model file ({type(err).__name__}: {err})") from None

    @classmethod
    def _load_from(cls, fh, path):
        import zipfile

        start = fh.tell()
        if fh.read(4) != b"PK\x03\x04":  # an .npz is a zip archive; np.load would call a text file pickled data
            raise ValueError(f"{path}: not an incipient model file (not an .npz archive: a data file? give the "
                             "model that `incipient fit --out` wrote)")
        fh.seek(start)
        try:
            f = np.load(fh, allow_pickle=False)
        except zipfile.BadZipFile as err:
            raise ValueError(f"{path}: not an incipient model file (not an .npz archive: {err})") from None
        if not hasattr(f, "files"):
            raise ValueError(f"{path}: not an incipient model file (a single array, not an archive)")
        with f:
            if "format" in f.files:
                fmt = json.loads(str(f["format"]))
                if fmt.get("format") != MODEL_FORMAT["format"]:
                    raise ValueError(f"{path}: not an incipient model file (format {fmt.get('format')!r})")
                if fmt.get("version", 0) > MODEL_FORMAT["version"]:
                    raise ValueError(f"{path}: model format version {fmt.get('version')}; this incipient reads "
                                     f"up to {MODEL_FORMAT['version']}")
            missing = [k for k in ("meta", "theta", "excitation", "R", "n") if k not in f.files]
            if missing:
                raise ValueError(f"{path}: not an incipient model file (no {', '.join(missing)})")
            meta = json.loads(str(f["meta"]))
            variables = {k: FuzzyVariable(lo, hi, tuple(bp), oor) for k, (lo, hi, bp, oor) in meta.pop("variables").items()}
            os_ = meta.pop("output_sets")
            output_sets = None if os_ is None else FuzzyVariable(os_[0], os_[1], tuple(os_[2]), os_[3])
            model = cls(variables=variables, output_sets=output_sets, **meta)
            model.theta_ = f["theta"].copy()
            model.excitation_ = f["excitation"].copy()
            model.R_ = f["R"].copy()
            model.P_ = f["P"].copy() if "P" in f else None
            model.n_clipped_, model.n_samples_ = (int(x) for x in f["n"])
            model.unvisited_ = model.excitation_ < model.min_excitation
            model.saved_extra_ = json.loads(str(f["extra"])) if "extra" in f else {}
        shape = (model.n_rules, model.n_output_sets)
        for name, a, want in (("theta", model.theta_, shape), ("R", model.R_, shape),
                              ("excitation", model.excitation_, (model.n_rules,))):
            if a.shape != want:
                raise ValueError(f"{path}: entry {name!r} has shape {a.shape}, the model's structure needs {want}")
        model.n_confidences_clipped_ = int(np.sum((model.theta_ < 0.0) | (model.theta_ > 1.0)))
        return model


def _solve_regularised(A, rhs):
    """theta = A^-1 rhs and P = A^-1 for the symmetric positive definite A = G + I / delta: one Cholesky
    factorisation serves both (LAPACK potrf, potrs, potri).  Falls back to LU if round-off leaves A
    numerically indefinite (a very large delta)."""
    import scipy.linalg as sla  # on first need: a monitor update, which only predicts, never loads it

    try:
        c, lower = sla.cho_factor(A, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        P = np.linalg.inv(A)
        return np.linalg.solve(A, rhs), np.ascontiguousarray(0.5 * (P + P.T))
    theta = np.ascontiguousarray(sla.cho_solve((c, lower), rhs, check_finite=False))
    inv, info = sla.lapack.dpotri(c, lower=1, overwrite_c=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"dpotri failed (info={info})")
    P = np.tril(inv)
    P += np.tril(inv, -1).T
    return theta, P


def _fill_from_neighbours(R, unvisited, sizes):
    """Give each unvisited rule the mean of its visited (or already filled) grid neighbours, sweeping
    outwards until every rule has a value."""
    R = R.copy()
    known = ~unvisited
    shape = tuple(int(s) for s in sizes)
    Rg = R.reshape(*shape, R.shape[1])
    kg = known.reshape(shape)
    while not kg.all():
        acc = np.zeros_like(Rg)
        cnt = np.zeros(shape)
        for ax in range(len(shape)):
            for shift in (1, -1):
                rolled_k = np.roll(kg, shift, axis=ax)
                rolled_r = np.roll(Rg, shift, axis=ax)
                edge = [slice(None)] * len(shape)
                edge[ax] = 0 if shift == 1 else -1
                rolled_k = rolled_k.copy()
                rolled_k[tuple(edge)] = False  # no wrap-around
                acc += np.where(rolled_k[..., None], rolled_r, 0.0)
                cnt += rolled_k
        new = (~kg) & (cnt > 0)
        Rg[new] = acc[new] / cnt[new][:, None]
        kg = kg | new
    return Rg.reshape(R.shape)


def _add_counts(*counts):
    """The sum of {key: count} dicts."""
    out = {}
    for c in counts:
        for k, v in c.items():
            out[k] = out.get(k, 0) + v
    return out
