"""The sliding-mode fault estimator loop of Fig. 4 (paper §2.2), compiled.

One fine step (the plant/switching rate) is :func:`observer_fine_step`; one model sample is a model step
followed by ``m`` fine steps.  The loop :func:`run_hammerstein_estimator` is the same code whether it is
called on a whole record (batch) or on one model sample at a time (streaming): the state arrays are
carried between calls.

Layout of the float parameter vector ``params`` and the memory vector ``mem`` is given by the ``P_*`` and
``M_*`` indices below; :mod:`incipient.observers.sliding_mode` builds both.
"""

import numpy as np
from numba import njit

from .hammerstein import log_static_gain
from .lti import df2t_step
from .switching import sliding_surface, switching_term

__all__ = ["observer_fine_step", "run_hammerstein_estimator", "N_PARAMS", "N_MEM"]

# params
P_C1, P_C2, P_DT, P_KIND, P_GAIN, P_ON, P_OFF, P_HIGH, P_LOW, P_FAULT_GAIN, P_INJECTION_GAIN = range(11)
N_PARAMS = 11
# mem
M_E_PREV, M_STARTED, M_NU_PREV, M_AAF_OUT = range(4)
N_MEM = 4

OUTPUT_CHANNEL = -1


@njit(cache=True)
def observer_fine_step(y, yhat_d, params, mem, rf_b, rf_a, rf_z, aaf_b, aaf_a, aaf_z, fef_b, fef_a, fef_z):
    """One fine step of Fig. 4: RF, output error, sliding surface (Eq. 29), switching (Eq. 14), AaF
    (Eq. 16) and FEF (Eq. 15).

    Parameters
    ----------
    y : float
        Measured plant output at this fine step.
    yhat_d : float
        Discrete model output held (zero-order hold) over the model sample.
    params, mem : ndarray
        Settings and memory vectors (``mem`` updated in place).
    rf_*, aaf_*, fef_* : ndarray
        Coefficients and states (updated in place) of the reconstruction, anti-aliasing and fault
        estimation filters.

    Returns
    -------
    tuple of float
        (yhat, e, S, nu, fhat): reconstructed model output, output error e = y - yhat, sliding surface,
        switching term and fault estimate fhat = FEF(nu) * G_n / D  (Eq. 12, 15).
    """
    yhat = df2t_step(rf_b, rf_a, rf_z, yhat_d)
    e = y - yhat
    de = (e - mem[M_E_PREV]) / params[P_DT] if mem[M_STARTED] > 0.0 else 0.0
    s = sliding_surface(e, de, params[P_C1], params[P_C2])
    nu = switching_term(
        s, int(params[P_KIND]), params[P_GAIN], params[P_ON], params[P_OFF], params[P_HIGH],
        params[P_LOW], mem[M_NU_PREV],
    )
    mem[M_AAF_OUT] = df2t_step(aaf_b, aaf_a, aaf_z, nu)
    fhat = df2t_step(fef_b, fef_a, fef_z, nu) * params[P_INJECTION_GAIN] / params[P_FAULT_GAIN]
    mem[M_E_PREV] = e
    mem[M_STARTED] = 1.0
    mem[M_NU_PREV] = nu
    return yhat, e, s, nu, fhat


@njit(cache=True)
def run_hammerstein_estimator(
    y, exog, m, params, mem,
    model_b, model_a, model_z, q_scale, q_divisor, u_lo, u_hi, channel,
    rf_b, rf_a, rf_z, aaf_b, aaf_a, aaf_z, fef_b, fef_a, fef_z,
    out_yhat, out_e, out_s, out_nu, out_fhat,
):
    """Estimator loop around a Hammerstein model q(u) -> b(z)/a(z) (Eq. 27-28) in the model slot.

    The injection v = G_n * AaF(nu), sampled at each model instant, enters the model's fault channel:
    the control input (``channel == 0``: u + v, saturated to [u_lo, u_hi]) or the output
    (``channel == -1``: y_d + v, a sensor-fault channel).

    Parameters
    ----------
    y : ndarray, shape (K * m,)
        Measured output at the fine step.
    exog : ndarray, shape (K, 1)
        Model input u at the model sample instants.
    m : int
        Fine steps per model sample (1 for the single-rate loop).
    out_* : ndarray, shape (K * m,)
        Written with yhat, e, S, nu, fhat per fine step.
    """
    for k in range(exog.shape[0]):
        v = params[P_INJECTION_GAIN] * mem[M_AAF_OUT]
        w = exog[k, 0]
        if channel == 0:
            w += v
        w = min(max(w, u_lo), u_hi)
        yhat_d = df2t_step(model_b, model_a, model_z, log_static_gain(w, q_scale, q_divisor))
        if channel == OUTPUT_CHANNEL:
            yhat_d += v
        for j in range(m):
            i = k * m + j
            yh, e, s, nu, fh = observer_fine_step(
                y[i], yhat_d, params, mem, rf_b, rf_a, rf_z, aaf_b, aaf_a, aaf_z, fef_b, fef_a, fef_z
            )
            out_yhat[i] = yh
            out_e[i] = e
            out_s[i] = s
            out_nu[i] = nu
            out_fhat[i] = fh
