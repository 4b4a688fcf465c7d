"""Cascaded two-tank plant (Torricelli outflow), integrated by classical fourth-order Runge-Kutta."""

import numpy as np
from numba import njit

__all__ = ["two_tank_run"]


@njit(cache=True, error_model="numpy", inline="always")
def _rhs(h1, h2, q_in, k1, k2, area1, area2):
    out1 = k1 * np.sqrt(max(h1, 0.0))
    out2 = k2 * np.sqrt(max(h2, 0.0))
    return (q_in - out1) / area1, (out1 - out2) / area2


@njit(cache=True, error_model="numpy")
def two_tank_run(q_in, dt, substeps, h1, h2, k1, k2, area1, area2, out_h1, out_h2):
    """Levels after each of the held inflows ``q_in`` (m^3/s) over ``dt`` (s), ``substeps`` RK4 steps each:
    A1 dh1/dt = q - k1 sqrt(h1), A2 dh2/dt = k1 sqrt(h1) - k2 sqrt(h2).  Returns the final (h1, h2)."""
    h = dt / substeps
    for n in range(q_in.shape[0]):
        q = q_in[n]
        for _ in range(substeps):
            a1, a2 = _rhs(h1, h2, q, k1, k2, area1, area2)
            b1, b2 = _rhs(h1 + 0.5 * h * a1, h2 + 0.5 * h * a2, q, k1, k2, area1, area2)
            c1, c2 = _rhs(h1 + 0.5 * h * b1, h2 + 0.5 * h * b2, q, k1, k2, area1, area2)
            d1, d2 = _rhs(h1 + h * c1, h2 + h * c2, q, k1, k2, area1, area2)
            h1 += h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            h2 += h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        out_h1[n] = h1
        out_h2[n] = h2
    return h1, h2
