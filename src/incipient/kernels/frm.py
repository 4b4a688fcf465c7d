"""Fuzzy relational model kernels (paper §2.1.1, Eq. 3-5) and global recursive least squares (Eq. 4).

Conventions.  Each antecedent i has a triangular partition on [0, 1] given by its breakpoints
``bp[bp_off[i]:bp_off[i+1]]`` (strictly increasing, first 0, last 1); a value fires the two sets of the
segment it falls in, so exactly ``2**n_ante`` rules fire per sample ("corners").  Rule index is the
mixed-radix number sum_i set_i * strides[i].  R has one row per rule and one column per output set, and the
output sets have centres ``centres`` and areas ``areas`` on the normalised output.
"""

import numpy as np
from numba import njit, prange

from .estimator import inject, load_memory, load_settings, observer_period, store_memory

__all__ = [
    "fire", "fire_rows", "compose_defuzzify", "rule_weights", "normalise_into", "memberships_into", "grls_update", "accumulate_normal_equations", "accumulate_excitation",
    "unvisited_weight", "grls_run", "frm_simulate",
    "run_frm_estimator", "frm_local_terms", "frm_free_run_jacobian", "SUM_PRODUCT", "MAX_MIN", "MAX_PRODUCT", "HEIGHT", "CENTRE_OF_GRAVITY",
]

SUM_PRODUCT, MAX_MIN, MAX_PRODUCT = 0, 1, 2
HEIGHT, CENTRE_OF_GRAVITY = 0, 1


@njit(cache=True, error_model="numpy", inline="always")
def _segment(x, bp, lo, hi):
    """Segment s of x in bp[lo:hi] and the membership of its left set (triangular, sums to one)."""
    s = lo
    while s < hi - 2 and x > bp[s + 1]:
        s += 1
    width = bp[s + 1] - bp[s]
    mu_left = (bp[s + 1] - x) / width
    return s - lo, mu_left


@njit(cache=True, error_model="numpy", inline="always")
def fire(xn, bp, bp_off, strides, idx, w):
    """Eq. 3 antecedent part: firing strengths of the 2**n rules that a normalised sample ``xn`` fires.

    Parameters
    ----------
    xn : ndarray (n,)  normalised antecedent values, already in [0, 1]
    idx : ndarray int64 (2**n,)  written with rule indices
    w : ndarray (2**n,)  written with firing strengths (product of memberships; they sum to one)
    """
    n = xn.shape[0]
    idx[0] = 0
    w[0] = 1.0
    half = 1
    for i in range(n):  # corner c has bit i set when it takes the upper set of antecedent i
        s, mu = _segment(xn[i], bp, bp_off[i], bp_off[i + 1])
        lo_off = s * strides[i]
        hi_off = lo_off + strides[i]
        for c in range(half):
            idx[c + half] = idx[c] + hi_off
            w[c + half] = w[c] * (1.0 - mu)
            idx[c] += lo_off
            w[c] *= mu
        half *= 2


@njit(cache=True, error_model="numpy")
def compose_defuzzify(idx, w, R, centres, areas, composition, defuzz, fuzzy_out):
    """Eq. 3/5 composition Y = R o X and defuzzification (height or centre of gravity).

    ``composition``: SUM_PRODUCT (Y_j = sum_r w_r R_rj), MAX_MIN (max_r min(w_r, R_rj)) or MAX_PRODUCT
    (max_r w_r R_rj).  ``defuzz``: HEIGHT (sum_j Y_j c_j / sum_j Y_j) or CENTRE_OF_GRAVITY (the centroid of
    the scaled output sets, sum_j Y_j a_j c_j / sum_j Y_j a_j).  ``fuzzy_out`` (J,) is written with the
    fuzzy output.  Returns the normalised crisp output.

    One loop nest with the (loop-invariant) composition test inside it.  An ordinary (not inlined) call:
    the per-sample loops reach it only for the max compositions, and inlined into them its body slowed
    their sum-product path too (see the note above :func:`_push`).
    """
    num = 0.0
    den = 0.0
    for j in range(R.shape[1]):
        y = 0.0
        for c in range(idx.shape[0]):
            r = R[idx[c], j]
            if composition == SUM_PRODUCT:
                y += w[c] * r
            elif composition == MAX_MIN:
                y = max(y, min(w[c], r))
            else:
                y = max(y, w[c] * r)
        fuzzy_out[j] = y
        a = 1.0 if defuzz == HEIGHT else areas[j]
        num += y * a * centres[j]
        den += y * a
    return num / den if den > 0.0 else 0.5


@njit(cache=True, error_model="numpy")
def rule_weights(R, centres, areas, defuzz):
    """Each rule's numerator and denominator weight for the sum-product composition (Eq. 3/5): column 0
    a_r = sum_j R_rj A_j c_j, column 1 b_r = sum_j R_rj A_j (A_j = 1 for height, the set's area for centre of
    gravity), so that the crisp output of a sample is sum_c w_c a_r(c) / sum_c w_c b_r(c), the value
    :func:`compose_defuzzify` gives, from the 2**n fired rules alone (once per R, not per sample)."""
    out = np.zeros((R.shape[0], 2))
    for r in range(R.shape[0]):
        for j in range(R.shape[1]):
            wt = R[r, j] * (1.0 if defuzz == HEIGHT else areas[j])
            out[r, 0] += wt * centres[j]
            out[r, 1] += wt
    return out


@njit(cache=True, error_model="numpy", inline="always")
def _weighted_output(idx, w, rw):
    """The normalised crisp sum-product output sum_c w_c a_r(c) / sum_c w_c b_r(c) (:func:`rule_weights`)."""
    num = 0.0
    den = 0.0
    for c in range(idx.shape[0]):
        r = idx[c]
        num += w[c] * rw[r, 0]
        den += w[c] * rw[r, 1]
    return num / den if den > 0.0 else 0.5


@njit(cache=True, error_model="numpy")
def grls_update(P, theta, idx, w, target, lam, trace_max, p_phi):
    """Eq. 4, one GRLS update on a sparse regressor (only the fired rules ``idx`` with strengths ``w``).

    theta(t) = theta(t-1) + L(t) [y(t) - phi^T theta(t-1)],  L = P phi / (lam + phi^T P phi),
    P(t) = (P - P phi phi^T P / (lam + phi^T P phi)) / lam.

    The reference form, O(n_rules**2) per update; :func:`grls_run` computes the same recursion with the
    rank-one corrections deferred.  One P serves every output-set column of ``theta`` (the same
    regressor).  Wind-up protection (bounded trace): the division by ``lam`` is skipped whenever it would
    take trace(P) above ``trace_max``.  ``p_phi`` is scratch of length n_rules.  Returns the a-priori error
    of the first column.
    """
    n = P.shape[0]
    _sparse_times(P, idx, w, p_phi)
    denom, err0 = _gain_and_theta(p_phi, theta, idx, w, target, lam)
    trace = 0.0
    for i in range(n):
        trace += P[i, i] - p_phi[i] * p_phi[i] / denom
    scale = 1.0 / lam if trace / lam <= trace_max else 1.0
    inv = 1.0 / denom
    for i in range(n):
        a = p_phi[i] * inv
        for k in range(n):
            P[i, k] = (P[i, k] - a * p_phi[k]) * scale
    return err0


@njit(cache=True, error_model="numpy", inline="always")
def _sparse_times(P, idx, w, out):
    """out = P phi for the sparse phi (rules ``idx``, strengths ``w``), P symmetric: read by rows."""
    for i in range(P.shape[0]):
        out[i] = 0.0
    for c in range(idx.shape[0]):
        row = idx[c]
        wc = w[c]
        for i in range(P.shape[0]):
            out[i] += wc * P[row, i]


@njit(cache=True, error_model="numpy", inline="always")
def _gain_and_theta(p_phi, theta, idx, w, target, lam):
    """Shared part of Eq. 4: the theta update.  Returns the denominator lam + phi^T P phi and the a-priori
    error of column 0."""
    denom = lam
    for c in range(idx.shape[0]):
        denom += w[c] * p_phi[idx[c]]
    err0 = 0.0
    for j in range(theta.shape[1]):
        pred = 0.0
        for c in range(idx.shape[0]):
            pred += w[c] * theta[idx[c], j]
        err = target[j] - pred
        if j == 0:
            err0 = err
        g = err / denom
        for i in range(theta.shape[0]):
            theta[i, j] += p_phi[i] * g
    return denom, err0


@njit(cache=True, error_model="numpy")
def grls_run(X, T, bp, bp_off, strides, P, theta, lam, trace_max, errors, rank):
    """GRLS (Eq. 4) over rows of normalised antecedents ``X`` (N, n) and output-set targets ``T`` (N, J).

    Exactly the recursion of :func:`grls_update`, organised for speed: P is held as c (Q - U^T U), where
    the rows of U (at most ``rank``) are the deferred rank-one corrections p / sqrt(c d) and c the
    accumulated 1/lam factors.  P phi then costs O(2**n n_rules + rank n_rules) instead of a full
    O(n_rules**2) rewrite of P each step, and every ``rank`` steps the corrections are folded into Q by one
    matrix product (BLAS).  On return ``P`` holds the updated covariance.  The bounded-trace wind-up rule
    uses the trace, tracked exactly (trace(P) - |P phi|**2 / d per step, recomputed at each fold).
    """
    n = X.shape[1]
    nr = P.shape[0]
    idx = np.empty(1 << n, dtype=np.int64)
    w = np.empty(1 << n)
    p = np.empty(nr)
    U = np.zeros((rank, nr))
    coef = np.empty(rank)
    m = 0
    c = 1.0
    trace = 0.0
    for i in range(nr):
        trace += P[i, i]
    for k in range(X.shape[0]):
        fire(X[k], bp, bp_off, strides, idx, w)
        _sparse_times(P, idx, w, p)
        for r in range(m):
            acc = 0.0
            for cc in range(idx.shape[0]):
                acc += w[cc] * U[r, idx[cc]]
            coef[r] = acc
        for r in range(m):
            a = coef[r]
            for i in range(nr):
                p[i] -= a * U[r, i]
        for i in range(nr):
            p[i] *= c
        denom, errors[k] = _gain_and_theta(p, theta, idx, w, T[k], lam)
        pp = 0.0
        for i in range(nr):
            pp += p[i] * p[i]
        trace -= pp / denom
        scale = 1.0 / lam if trace / lam <= trace_max else 1.0
        inv = 1.0 / np.sqrt(c * denom)
        for i in range(nr):
            U[m, i] = p[i] * inv
        m += 1
        c *= scale
        trace *= scale
        if m == rank or k == X.shape[0] - 1:
            _fold(P, U, m, c)
            m = 0
            c = 1.0
            trace = 0.0
            for i in range(nr):
                trace += P[i, i]


@njit(cache=True, error_model="numpy")
def _fold(P, U, m, c):
    """P <- c (P - U[:m]^T U[:m]) (one BLAS product), then zero the used rows of U."""
    Um = U[:m]
    P -= np.dot(Um.T, Um)
    P *= c
    U[:m] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _accumulate_rows(X, T, k0, k1, bp, bp_off, strides, G, B, excitation):
    n = X.shape[1]
    idx = np.empty(1 << n, dtype=np.int64)
    w = np.empty(1 << n)
    J = T.shape[1]
    for k in range(k0, k1):
        fire(X[k], bp, bp_off, strides, idx, w)
        for a in range(idx.shape[0]):
            ra = idx[a]
            wa = w[a]
            excitation[ra] += wa
            for j in range(J):
                B[ra, j] += wa * T[k, j]
            G[ra, ra] += wa * wa
            for b in range(a + 1, idx.shape[0]):  # each off-diagonal pair once; mirrored at the end
                G[ra, idx[b]] += wa * w[b]


@njit(cache=True, error_model="numpy", parallel=True)
def accumulate_normal_equations(X, T, bp, bp_off, strides, G, B, excitation, n_blocks):
    """Batch least squares: add phi phi^T into G, phi t^T into B and phi into ``excitation`` for each row,
    touching only the 2**n x 2**n block of fired rules (each unordered pair once, then symmetrised).

    The rows are split into ``n_blocks`` blocks (numba's thread count, say), run in parallel, each
    accumulating into its own G, B and excitation, summed at the end: the result depends on ``n_blocks``
    only at round-off."""
    nt = max(min(n_blocks, X.shape[0] // 10_000), 1)
    nr = G.shape[0]
    Gs = np.zeros((nt, nr, nr))
    Bs = np.zeros((nt, nr, B.shape[1]))
    Es = np.zeros((nt, nr))
    size = (X.shape[0] + nt - 1) // nt
    for t in prange(nt):
        _accumulate_rows(X, T, t * size, min((t + 1) * size, X.shape[0]), bp, bp_off, strides, Gs[t], Bs[t],
                         Es[t])
    for t in range(nt):
        for i in range(nr):
            excitation[i] += Es[t, i]
            for j in range(B.shape[1]):
                B[i, j] += Bs[t, i, j]
            G[i, i] += Gs[t, i, i]
            for k in range(i + 1, nr):
                g = Gs[t, i, k] + Gs[t, k, i]
                G[i, k] += g
                G[k, i] += g


@njit(cache=True, error_model="numpy")
def normalise_into(x, lo, hi, out):
    """out = clip((x - lo) / (hi - lo), 0, 1) (out may be a strided column); returns how many were outside."""
    outside = 0
    for k in range(x.shape[0]):
        v = (x[k] - lo) / (hi - lo)
        if v < 0.0 or v > 1.0:
            outside += 1
        out[k] = min(max(v, 0.0), 1.0)
    return outside


@njit(cache=True, error_model="numpy")
def memberships_into(xn, bp, out):
    """Triangular memberships (N, n_sets) of normalised values ``xn`` (clipped to [0, 1]) in the partition
    with peaks ``bp``: the two sets of each value's segment, summing to one (the rule ``fire`` uses)."""
    for k in range(xn.shape[0]):
        for j in range(out.shape[1]):
            out[k, j] = 0.0
        s, mu = _segment(min(max(xn[k], 0.0), 1.0), bp, 0, bp.shape[0])
        out[k, s] = mu
        out[k, s + 1] += 1.0 - mu


@njit(cache=True, error_model="numpy", inline="always")
def _normalise(x, lo, hi):
    v = (x - lo) / (hi - lo)
    return min(max(v, 0.0), 1.0)


@njit(cache=True, error_model="numpy", inline="always")
def antecedent_values(hist, ante_var, ante_lag, ante_lo, ante_hi, xn):
    """Eq. 3's antecedent vector from the lag history ``hist`` (row l-1 = values at k-l; last column the
    output): antecedent i reads ``hist[ante_lag[i] - 1, ante_var[i]]``, normalised (clipped) to [0, 1]."""
    for i in range(ante_var.shape[0]):
        xn[i] = _normalise(hist[ante_lag[i] - 1, ante_var[i]], ante_lo[i], ante_hi[i])


# One model prediction (Eq. 3-5) in a per-sample loop is written out as these lines:
#
#     antecedent_values(hist, ante_var, ante_lag, ante_lo, ante_hi, xn)
#     fire(xn, bp, bp_off, strides, idx, w)
#     if composition == SUM_PRODUCT:
#         yn = _weighted_output(idx, w, rw)     # the fired rules' weights (rule_weights)
#     else:
#         yn = compose_defuzzify(idx, w, R, centres, areas, composition, defuzz, fuzzy_out)
#     y = y_lo + yn * (y_hi - y_lo)
#
# and not as one inlined helper holding them.  Measured on the 1-minute coil FRM (one-step run of a year,
# best of 20 interleaved runs): 63-70 ns per sample written out, 110-145 ns through any helper that nests
# inlined calls (a helper around fire and the weights, or one holding the composition branch), 127 ns for
# the earlier single prediction helper, 150-160 ns as a called (not inlined) function.  compose_defuzzify,
# the max compositions' path, is an ordinary call: inlined, its body cost the sum-product path too.


@njit(cache=True, error_model="numpy", inline="always")
def _push(hist, exog_row, y):
    for l in range(hist.shape[0] - 1, 0, -1):
        for v in range(hist.shape[1]):
            hist[l, v] = hist[l - 1, v]
    for v in range(exog_row.shape[0]):
        hist[0, v] = exog_row[v]
    hist[0, hist.shape[1] - 1] = y


@njit(cache=True, error_model="numpy")
def frm_simulate(exog, y_meas, feedback, hist, ante_var, ante_lag, ante_lo, ante_hi, bp, bp_off, strides, R,
                 centres, areas, rw, composition, defuzz, y_lo, y_hi, out):
    """Run the FRM over ``exog`` (N, n_exog).  ``feedback``: free-run (own outputs fed back, Eq. 25's
    T'_ao) if True, else one-step-ahead with the measured ``y_meas`` in the output history."""
    n = ante_var.shape[0]
    xn = np.empty(n)
    idx = np.empty(1 << n, dtype=np.int64)
    w = np.empty(1 << n)
    fuzzy_out = np.empty(R.shape[1])
    for k in range(exog.shape[0]):
        antecedent_values(hist, ante_var, ante_lag, ante_lo, ante_hi, xn)
        fire(xn, bp, bp_off, strides, idx, w)
        if composition == SUM_PRODUCT:
            yn = _weighted_output(idx, w, rw)
        else:
            yn = compose_defuzzify(idx, w, R, centres, areas, composition, defuzz, fuzzy_out)
        y = y_lo + yn * (y_hi - y_lo)
        out[k] = y
        _push(hist, exog[k], y if feedback else y_meas[k])


@njit(cache=True, error_model="numpy")
def run_frm_estimator(
    y, exog, m, params, mem, gate,
    ante_var, ante_lag, ante_lo, ante_hi, bp, bp_off, strides, R, centres, areas, rw, composition, defuzz,
    hist, y_lo, y_hi, ok_lo, ok_hi, channel,
    rf_b, rf_a, rf_z, aaf_b, aaf_a, aaf_z, fef_b, fef_a, fef_z,
    out_yhat, out_e, out_s, out_nu, out_fhat, out_off,
):
    """FRSMO (Eq. 10): the estimator loop of Fig. 4 with the fuzzy relational model in the model slot.

    The injection v = G_n AaF(nu), sampled at each model instant, is added to exogenous input ``channel``
    (or, for ``channel == -1``, to the model output) before it enters the model's history; for a gain
    channel (``params[P_GAIN_KIND]`` 1) it multiplies it by (1 + v) instead (:func:`~.estimator.inject`).  Shapes (and
    ``gate``, the per-sample validity that holds the estimate) as in
    :func:`incipient.kernels.estimator.run_hammerstein_estimator`; ``hist`` is the model state.

    A model output outside [``ok_lo``, ``ok_hi``] (far outside the output's declared range: the model has
    run off in free run, e.g. into rules whose outputs sit at the consequent universe's ends) holds the
    estimate at that sample, as a False ``gate`` does, and re-anchors the model: every output lag of its
    history takes the measured output of the sample.  ``out_off[k]`` (K,) says where that happened.
    """
    c1, c2, inv_dt, relay, fhat_scale, g_n, kind = load_settings(params)
    e_prev, started, nu_prev, aaf_out = load_memory(mem)
    n = ante_var.shape[0]
    xn = np.empty(n)
    idx = np.empty(1 << n, dtype=np.int64)
    w = np.empty(1 << n)
    fuzzy_out = np.empty(R.shape[1])
    row = np.empty(exog.shape[1])
    for k in range(exog.shape[0]):
        v = g_n * aaf_out
        antecedent_values(hist, ante_var, ante_lag, ante_lo, ante_hi, xn)
        fire(xn, bp, bp_off, strides, idx, w)
        if composition == SUM_PRODUCT:
            yn = _weighted_output(idx, w, rw)
        else:
            yn = compose_defuzzify(idx, w, R, centres, areas, composition, defuzz, fuzzy_out)
        yhat_d = y_lo + yn * (y_hi - y_lo)
        for c in range(exog.shape[1]):
            row[c] = exog[k, c]
        if channel >= 0:
            row[channel] = inject(row[channel], v, kind)
        _push(hist, row, yhat_d)
        off = yhat_d < ok_lo or yhat_d > ok_hi
        out_off[k] = off
        if off:  # run off: re-anchor the output lags on the measurement, hold the estimate
            for l in range(hist.shape[0]):
                hist[l, hist.shape[1] - 1] = y[k * m]
        if channel < 0:
            yhat_d = inject(yhat_d, v, kind)
        act = 0.0 if off else 1.0
        if gate is not None and not gate[k]:
            act = 0.0
        e_prev, started, nu_prev, aaf_out = observer_period(
            y, k * m, m, yhat_d, e_prev, started, nu_prev, aaf_out, act, c1, c2, inv_dt, relay, fhat_scale,
            rf_b, rf_a, rf_z, aaf_b, aaf_a, aaf_z, fef_b, fef_a, fef_z, out_yhat, out_e, out_s, out_nu, out_fhat,
        )
    store_memory(mem, e_prev, started, nu_prev, aaf_out)


@njit(cache=True, error_model="numpy")
def fire_rows(X, bp, bp_off, strides, idx, w):
    """Per-row firing: rule indices ``idx`` (N, 2**n) and strengths ``w`` (N, 2**n) of each row of ``X``."""
    for k in range(X.shape[0]):
        fire(X[k], bp, bp_off, strides, idx[k], w[k])


@njit(cache=True, error_model="numpy")
def accumulate_excitation(X, bp, bp_off, strides, excitation):
    """Add each row's firing strengths into ``excitation`` (n_rules,)."""
    n = X.shape[1]
    idx = np.empty(1 << n, dtype=np.int64)
    w = np.empty(1 << n)
    for k in range(X.shape[0]):
        fire(X[k], bp, bp_off, strides, idx, w)
        for c in range(idx.shape[0]):
            excitation[idx[c]] += w[c]


@njit(cache=True, error_model="numpy")
def unvisited_weight(X, bp, bp_off, strides, unvisited, out):
    """Per row, the summed firing strength that falls on rules flagged ``unvisited``."""
    n = X.shape[1]
    idx = np.empty(1 << n, dtype=np.int64)
    w = np.empty(1 << n)
    for k in range(X.shape[0]):
        fire(X[k], bp, bp_off, strides, idx, w)
        acc = 0.0
        for c in range(idx.shape[0]):
            if unvisited[idx[c]]:
                acc += w[c]
        out[k] = acc


@njit(cache=True, error_model="numpy")
def _predict_shifted(hist, work, column, shift, ante_var, ante_lag, ante_lo, ante_hi, bp, bp_off, strides, R,
                     centres, areas, rw, composition, defuzz, y_lo, y_hi, xn, idx, w, fuzzy_out):
    """The one-step prediction from ``hist`` with every lag of ``column`` moved by ``shift``."""
    for l in range(hist.shape[0]):
        for v in range(hist.shape[1]):
            work[l, v] = hist[l, v]
        work[l, column] += shift
    antecedent_values(work, ante_var, ante_lag, ante_lo, ante_hi, xn)
    fire(xn, bp, bp_off, strides, idx, w)
    if composition == SUM_PRODUCT:
        yn = _weighted_output(idx, w, rw)
    else:
        yn = compose_defuzzify(idx, w, R, centres, areas, composition, defuzz, fuzzy_out)
    return y_lo + yn * (y_hi - y_lo)


@njit(cache=True, error_model="numpy")
def frm_local_terms(exog, y_meas, hist, channel, d_in, d_out, unvisited, ante_var, ante_lag, ante_lo, ante_hi, bp,
                    bp_off, strides, R, centres, areas, rw, composition, defuzz, y_lo, y_hi, out_input, out_feedback,
                    out_unvisited, out_inside):
    """What the validity of a sample needs from the one-step FRM prediction (Eq. 3-5), along a record
    (history of measured outputs and inputs, as :func:`frm_simulate` one step ahead), in one pass:

    - ``out_input[k]``: the central difference, over the lags of input ``channel``, of y(k) when every
      lag of the input moves by +-``d_in`` (a sustained step): sum over its lags of d y(k) / d u(k - l);
    - ``out_feedback[k]``: the same over the output's lags (steps +-``d_out``): sum of d y(k) / d y(k - l);
      the local steady-state gain is out_input / (1 - out_feedback) where out_feedback < 1;
    - ``out_unvisited[k]``: the firing strength on rules flagged ``unvisited`` (as :func:`unvisited_weight`);
    - ``out_inside[k]``: whether every antecedent lies inside its universe.

    The central differences are computed from the firing of the sample itself, without shifted predictions,
    wherever the derivative equals them: with the sum-product composition and height defuzzification whose
    rows of R sum to one, for a variable with at most two lags, where no window (value +- step) of an
    antecedent of that variable reaches a breakpoint or an edge of its universe (judged per variable: the
    input's difference can come from the derivative where the output's needs the shifted predictions, and
    the other way).  There the output is y = N = sum_c w_c a_r(c) (a_r = sum_j R_rj c_j, :func:`rule_weights`;
    the denominator sum_c w_c b_r(c) is 1), multilinear in the memberships.  The left membership mu_i of
    antecedent i enters corner c as mu_i or 1 - mu_i (bit i of c), so d N / d mu_i = sum over the corner
    pairs (c, c + 2**i) of (w_c + w_c') (a_r(c) - a_r(c')), w_c + w_c' being the product of the other
    antecedents' memberships, and d mu_i / d x_i = -1 / (segment width) / (hi - lo).  Along a step that moves
    all of a variable's lags, y is a polynomial whose degree is the number of those lags; for one or two
    lags its central difference is exactly the derivative (up to rounding).  Everywhere else (near a kink,
    three or more lags, centre of gravity, a max composition) the two shifted predictions per variable are
    computed.
    """
    n = ante_var.shape[0]
    nc = 1 << n
    idx = np.empty(nc, dtype=np.int64)
    w = np.empty(nc)
    a = np.empty(nc)
    xn = np.empty(n)
    slope = np.empty(n)
    fuzzy_out = np.empty(R.shape[1])
    work = np.empty_like(hist)
    out_col = hist.shape[1] - 1
    span = y_hi - y_lo
    ar = rw[:, 0]  # each rule's numerator and denominator weights (rule_weights)
    br = rw[:, 1]
    unit_den = True  # rows of R summing to one with height defuzzification: the denominator is 1
    lost_w = np.zeros(R.shape[0])  # 1.0 on an unvisited rule (a product, not a branch, per corner)
    for r in range(R.shape[0]):
        if abs(br[r] - 1.0) > 1e-12:
            unit_den = False
        if unvisited[r]:
            lost_w[r] = 1.0
    lags_in = 0
    lags_fb = 0
    for i in range(n):
        if ante_var[i] == channel:
            lags_in += 1
        elif ante_var[i] == out_col:
            lags_fb += 1
    exact_ok = composition == SUM_PRODUCT and unit_den
    exact_in = exact_ok and lags_in <= 2
    exact_fb = exact_ok and lags_fb <= 2
    for k in range(exog.shape[0]):
        inside = True
        smooth_in = exact_in  # the input's and the output's steps each clear of kinks: the derivative
        smooth_fb = exact_fb
        for i in range(n):
            v = ante_var[i]
            raw = hist[ante_lag[i] - 1, v]
            scale = ante_hi[i] - ante_lo[i]
            x = (raw - ante_lo[i]) / scale
            xn[i] = min(max(x, 0.0), 1.0)
            if raw < ante_lo[i] or raw > ante_hi[i]:
                inside = False
            if v == channel or v == out_col:  # the moved variables: their slopes and whether a step is smooth
                s = bp_off[i] + _segment(xn[i], bp, bp_off[i], bp_off[i + 1])[0]  # the segment fire() uses
                slope[i] = -1.0 / ((bp[s + 1] - bp[s]) * scale)  # d mu_i / d value
                h = (d_in if v == channel else d_out) / scale
                if x - h <= bp[s] or x + h >= bp[s + 1]:  # the step reaches a kink (or the clip at an edge)
                    if v == channel:
                        smooth_in = False
                    else:
                        smooth_fb = False
        fire(xn, bp, bp_off, strides, idx, w)
        lost = 0.0
        for c in range(nc):
            r = idx[c]
            a[c] = ar[r]
            lost += w[c] * lost_w[r]
        g_in = 0.0
        g_fb = 0.0
        if smooth_in or smooth_fb:
            for i in range(n):
                v = ante_var[i]
                if not ((v == channel and smooth_in) or (v == out_col and smooth_fb)):
                    continue
                bit = 1 << i
                dn = 0.0
                for c0 in range(0, nc, 2 * bit):  # the corner pairs (c, c + bit), c without bit i
                    for c in range(c0, c0 + bit):
                        dn += (w[c] + w[c + bit]) * (a[c] - a[c + bit])
                d = span * dn * slope[i]
                if v == channel:
                    g_in += d
                else:
                    g_fb += d
        if not smooth_in and channel >= 0:  # the shifted predictions overwrite xn, idx, w: after the above
            up = _predict_shifted(hist, work, channel, d_in, ante_var, ante_lag, ante_lo, ante_hi, bp, bp_off,
                                  strides, R, centres, areas, rw, composition, defuzz, y_lo, y_hi, xn, idx, w,
                                  fuzzy_out)
            down = _predict_shifted(hist, work, channel, -d_in, ante_var, ante_lag, ante_lo, ante_hi, bp,
                                    bp_off, strides, R, centres, areas, rw, composition, defuzz, y_lo, y_hi, xn,
                                    idx, w, fuzzy_out)
            g_in = (up - down) / (2.0 * d_in)
        if not smooth_fb:
            up = _predict_shifted(hist, work, out_col, d_out, ante_var, ante_lag, ante_lo, ante_hi, bp, bp_off,
                                  strides, R, centres, areas, rw, composition, defuzz, y_lo, y_hi, xn, idx, w, fuzzy_out)
            down = _predict_shifted(hist, work, out_col, -d_out, ante_var, ante_lag, ante_lo, ante_hi, bp, bp_off,
                                    strides, R, centres, areas, rw, composition, defuzz, y_lo, y_hi, xn, idx, w,
                                    fuzzy_out)
            g_fb = (up - down) / (2.0 * d_out)
        out_input[k] = g_in
        out_feedback[k] = g_fb
        out_unvisited[k] = lost
        out_inside[k] = inside
        _push(hist, exog[k], y_meas[k])


@njit(cache=True, error_model="numpy", inline="always")
def _height_output(xn, bp, bp_off, strides, idx, w, g):
    """Normalised sum-product/height output sum_c w_c g[rule c] (rows of R summing to one)."""
    fire(xn, bp, bp_off, strides, idx, w)
    acc = 0.0
    for c in range(idx.shape[0]):
        acc += w[c] * g[idx[c]]
    return acc


@njit(cache=True, error_model="numpy")
def frm_free_run_jacobian(exog, hist, ante_var, ante_lag, ante_lo, ante_hi, bp, bp_off, strides, g, y_lo, y_hi,
                          param_of_rule, rows, out_y, out_jac):
    """Free run (simulation) of the sum-product/height FRM and its Jacobian in the rule consequents.

    With rows of R summing to one and firing strengths summing to one, Eq. 3-5 reduce to y(k) = y_lo +
    (y_hi - y_lo) sum_c w_c(x(k)) g_r(c), g_r = sum_j R_rj c_j the rule's crisp consequent (normalised).
    The output lags in x(k) are the model's own past outputs, so d y(k) / d g = (y_hi - y_lo) w(x(k)) +
    sum over output antecedents of d y(k) / d y(k - l) * d y(k - l) / d g: forward sensitivities carried
    along the run (d y / d y(k - l) by central differences of the piecewise-linear memberships, zero where
    the antecedent is clipped).  ``param_of_rule`` maps a rule to its column of ``out_jac`` (-1: held
    fixed); ``rows`` (increasing sample indices) selects the samples whose sensitivities are written.
    ``out_y`` (N,) is the free-run output; ``hist`` the measured lag history before sample 0 (changed).
    """
    n = ante_var.shape[0]
    n_lag = hist.shape[0]
    p = out_jac.shape[1]
    xn = np.empty(n)
    idx = np.empty(1 << n, dtype=np.int64)
    w = np.empty(1 << n)
    sens = np.zeros((n_lag, p))  # sens[l] = d y(k - 1 - l) / d g
    dy = np.empty(p)
    span = y_hi - y_lo
    out_col = hist.shape[1] - 1
    h = 1e-5
    r = 0
    for k in range(exog.shape[0]):
        for i in range(n):
            xn[i] = _normalise(hist[ante_lag[i] - 1, ante_var[i]], ante_lo[i], ante_hi[i])
        yn = _height_output(xn, bp, bp_off, strides, idx, w, g)
        for q in range(p):
            dy[q] = 0.0
        for c in range(idx.shape[0]):
            q = param_of_rule[idx[c]]
            if q >= 0:
                dy[q] += span * w[c]
        for i in range(n):
            if ante_var[i] != out_col:
                continue
            x = xn[i]
            raw = (hist[ante_lag[i] - 1, out_col] - ante_lo[i]) / (ante_hi[i] - ante_lo[i])
            if raw <= 0.0 or raw >= 1.0:
                continue
            xp = min(x + h, 1.0)
            xm = max(x - h, 0.0)
            xn[i] = xp
            yp = _height_output(xn, bp, bp_off, strides, idx, w, g)
            xn[i] = xm
            ym = _height_output(xn, bp, bp_off, strides, idx, w, g)
            xn[i] = x
            slope = span * (yp - ym) / (xp - xm) / (ante_hi[i] - ante_lo[i])
            for q in range(p):
                dy[q] += slope * sens[ante_lag[i] - 1, q]
        for l in range(n_lag - 1, 0, -1):
            for q in range(p):
                sens[l, q] = sens[l - 1, q]
        for q in range(p):
            sens[0, q] = dy[q]
        y = y_lo + yn * span
        out_y[k] = y
        if r < rows.shape[0] and rows[r] == k:
            for q in range(p):
                out_jac[r, q] = dy[q]
            r += 1
        _push(hist, exog[k], y)
