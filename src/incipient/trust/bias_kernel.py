"""The bias map's compiled loops (:mod:`.bias_map` validates their input): the inputs' low-pass filters, and
the map's correction held where the estimator's gate is shut.  In their own module so that what never runs
a map does not load numba for it."""

import numpy as np
from numba import njit

__all__ = ["lowpass_inputs", "bias_apply"]


@njit(cache=True)
def lowpass_inputs(exog, lo, span, a, z):
    """z_i(n) = a z_i(n-1) + (1 - a) x_i(n), x_i = (u_i - lo_i) / span_i, over the rows of ``exog`` (N, k)
    from the state ``z`` (k,), updated in place to the last row's; returns the z (N, k)."""
    n, k = exog.shape
    out = np.empty((n, k))
    b = 1.0 - a
    for i in range(n):
        for j in range(k):
            z[j] = b * ((exog[i, j] - lo[j]) / span[j]) + a * z[j]
            out[i, j] = z[j]
    return out


@njit(cache=True)
def bias_apply(zs, z_lo, z_hi, clip, coef, gate, held):
    """b(n) = c_0 + sum_i (c_i z~_i + d_i z~_i^2), z~ the z clipped to [z_lo, z_hi] where ``clip``; held at
    its last value where ``gate`` is False (``held``: the value before the first open gate).  Returns (b,
    the value held at the end)."""
    n, k = zs.shape
    out = np.empty(n)
    for i in range(n):
        if gate[i]:
            acc = coef[0]
            for j in range(k):
                v = zs[i, j]
                if clip:
                    v = min(max(v, z_lo[j]), z_hi[j])
                acc += coef[1 + 2 * j] * v
                acc += coef[2 + 2 * j] * (v * v)
            held = acc
        out[i] = held
    return out, held
