"""A linear ARX model with the FRM's lags: the yardstick a fuzzy model has to beat.

y(k) = sum_l a_l y(k - l) + sum_(v, l) b_vl u_v(k - l) + c over the same (variable, lag) antecedents as the
fuzzy relational model, fitted by ordinary least squares over the training segments (lags inside each
segment).  If the nonlinear model does not free-run better than this on held-out data, its extra
structure buys nothing, and ``incipient fit`` says so.
"""

from dataclasses import dataclass

import numpy as np

__all__ = ["LinearARX"]


@dataclass(eq=False)
class LinearARX:
    """Linear ARX over ``antecedents`` ((variable, lag) pairs; the output's own lags are the AR part)."""

    output: str
    antecedents: tuple

    def _columns(self, data):
        names = {v for v, _ in self.antecedents} | {self.output}
        missing = [v for v in names if v not in data]
        if missing:
            raise ValueError(f"data has no column(s) {missing}")
        return {v: np.asarray(data[v], dtype=float) for v in names}

    @property
    def max_lag(self):
        return max(l for _, l in self.antecedents)

    def _design(self, cols):
        L = self.max_lag
        n = len(cols[self.output])
        X = np.column_stack([cols[v][L - l: n - l] for v, l in self.antecedents] + [np.ones(n - L)])
        return X, cols[self.output][L:]

    def fit(self, data):
        """Ordinary least squares over one record or a list of segments; returns self (``coef_``)."""
        segs = list(data) if isinstance(data, (list, tuple)) else [data]
        parts = [self._design(self._columns(s)) for s in segs]
        X = np.vstack([p[0] for p in parts])
        y = np.concatenate([p[1] for p in parts])
        self.coef_, *_ = np.linalg.lstsq(X, y, rcond=None)
        return self

    def frm_confidences(self, model):
        """Fuzzy-relational confidences (n_rules, n_output_sets) that make ``model`` (same antecedents) the
        linear ARX model inside its ranges.

        With triangular partitions (memberships summing to one), sum-product composition and height
        defuzzification the FRM's output is the multilinear interpolation, over the grid of set peaks, of
        the rules' crisp consequents; a linear function is interpolated exactly by its values at the
        peaks.  Each rule's crisp consequent is therefore this model's output at the rule's peak (clipped
        to the consequent universe), written as memberships in the output sets.  A starting point for the
        free-run refinement that is as good as the yardstick in free run wherever no value is clipped."""
        from .fuzzy_sets import triangular_memberships

        if tuple(model.antecedents) != tuple(self.antecedents) or model.output != self.output:
            raise ValueError("the FRM's antecedents and output must be the ARX model's")
        peaks = []
        for v, _ in self.antecedents:
            var = model.variables[v]
            peaks.append(var.lo + np.asarray(var.breakpoints, dtype=float) * (var.hi - var.lo))
        grid = np.meshgrid(*peaks, indexing="ij")  # rule index: last antecedent fastest (ravel order)
        value = np.full(grid[0].shape, self.coef_[-1]) if grid else np.array(self.coef_[-1])
        for c, g in zip(self.coef_[:-1], grid):
            value = value + c * g
        yv = model.consequent
        gn = np.clip((value.ravel() - yv.lo) / (yv.hi - yv.lo), 0.0, 1.0)
        return triangular_memberships(gn, yv.breakpoints)

    def predict(self, data, mode="one-step"):
        """Predicted output for rows max_lag.. ('one-step' with measured lags, the default as for
        :meth:`FuzzyRelationalModel.predict`, or 'free-run')."""
        cols = self._columns(data)
        L = self.max_lag
        if mode == "one-step":
            X, _ = self._design(cols)
            return X @ self.coef_
        if mode != "free-run":
            raise ValueError(f"mode must be 'one-step' or 'free-run', got {mode!r}")
        from scipy.signal import lfilter, lfiltic

        y_meas = cols[self.output]
        n = len(y_meas)
        # y(k) - sum_l a_l y(k - l) = x(k), with x the exogenous part and the constant: an all-pole filter
        a = np.zeros(L + 1)
        a[0] = 1.0
        x = np.full(n - L, self.coef_[-1])
        for c, (v, l) in zip(self.coef_, self.antecedents):
            if v == self.output:
                a[l] -= c
            else:
                x += c * cols[v][L - l: n - l]
        zi = lfiltic([1.0], a, y_meas[L - 1::-1][:L])  # the measured lags start the run
        return lfilter([1.0], a, x, zi=zi)[0]

    def score(self, data, mode="free-run"):
        """Root-mean-square prediction error in output units over rows max_lag.. (as
        :meth:`FuzzyRelationalModel.score`: free run by default)."""
        y = self._columns(data)[self.output][self.max_lag:]
        return float(np.sqrt(np.mean((self.predict(data, mode) - y) ** 2)))
