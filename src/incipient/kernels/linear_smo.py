"""Linear sliding-mode observer (paper §2.1.2, Eq. 6-8 and 14; Edwards & Spurgeon)."""

import numpy as np
from numba import njit

from .lti import df2t_step

__all__ = ["unit_vector_injection", "run_linear_smo"]


@njit(cache=True, error_model="numpy")
def unit_vector_injection(e_y, P, gain):
    """Eq. 14: nu = -gain * P e_y / ||P e_y|| for e_y != 0, else 0 (gain = rho ||D||)."""
    pe = P @ e_y
    norm = np.sqrt(np.sum(pe * pe))
    if norm == 0.0:
        return np.zeros_like(pe)
    return -gain * pe / norm


@njit(cache=True, error_model="numpy")
def run_linear_smo(
    plant_ad, plant_bd, C, obs_ad, obs_bd, P, gain, lpf_b, lpf_a, lpf_z,
    x, x_hat, w_plant, u, f_in, f_out, out_y, out_e, out_nu_eq,
):
    """Plant (Eq. 6) and observer (Eq. 8) advanced together over N steps, inputs held over each step.

    Plant: x' = A x + B u + D f_i, y = C x + f_o (discretised: ``plant_ad``, ``plant_bd`` for [u; f_i]).
    Observer: xhat' = A xhat + B u - G_l e_y + G_n nu with e_y = yhat - y (Eq. 7), discretised as
    ``obs_ad``, ``obs_bd`` for [u; e_y; nu].  nu from Eq. 14; its low-passed value nu_eq (one filter per
    component, states ``lpf_z`` rows) is written to ``out_nu_eq``.

    Shapes: x, x_hat (n,); u (N, m); f_in (N, q); f_out (N, p); out_y, out_e, out_nu_eq (N, p).
    ``w_plant`` is scratch of length m + q.
    """
    m = u.shape[1]
    p = C.shape[0]
    w_obs = np.empty(m + 2 * p)
    for k in range(u.shape[0]):
        y = C @ x + f_out[k]
        e_y = C @ x_hat - y
        nu = unit_vector_injection(e_y, P, gain)
        for i in range(m):
            w_plant[i] = u[k, i]
            w_obs[i] = u[k, i]
        for i in range(f_in.shape[1]):
            w_plant[m + i] = f_in[k, i]
        for i in range(p):
            w_obs[m + i] = e_y[i]
            w_obs[m + p + i] = nu[i]
            out_nu_eq[k, i] = df2t_step(lpf_b, lpf_a, lpf_z[i], nu[i])
            out_y[k, i] = y[i]
            out_e[k, i] = e_y[i]
        x[:] = plant_ad @ x + plant_bd @ w_plant
        x_hat[:] = obs_ad @ x_hat + obs_bd @ w_obs
