"""The sliding-mode fault estimator loop of Fig. 4 (paper §2.2), compiled.

One fine step (the plant/switching rate) is :func:`observer_fine_step`; one model sample is a model step
followed by ``m`` fine steps.  The loop :func:`run_hammerstein_estimator` is the same code whether it is
called on a whole record (batch) or on one model sample at a time (streaming): the state arrays are
carried between calls.

Layout of the float parameter vector ``params`` and the memory vector ``mem`` is given by the ``P_*`` and
``M_*`` indices below; :mod:`incipient.observers.sliding_mode` builds both.
"""

from numba import njit

from .hammerstein import log_static_gain
from .lti import df2t_step, df2t_step_if
from .switching import sliding_surface, switching_term

__all__ = [
    "observer_fine_step", "observer_period", "load_settings", "load_memory", "store_memory",
    "inject", "run_hammerstein_estimator", "N_PARAMS", "N_MEM",
]

# params; P_GAIN_KIND is 0.0 for an offset fault channel (x + v) and 1.0 for a gain channel (x (1 + v))
P_C1, P_C2, P_INV_DT, P_ON, P_OFF, P_HIGH, P_LOW, P_HOLD, P_FHAT_SCALE, P_INJECTION_GAIN, P_GAIN_KIND = range(11)
N_PARAMS = 11
# mem
M_E_PREV, M_STARTED, M_NU_PREV, M_AAF_OUT = range(4)
N_MEM = 4

OUTPUT_CHANNEL = -1


@njit(cache=True, error_model="numpy", inline="always")
def observer_fine_step(
    y, yhat_d, e_prev, started, nu_prev, act, c1, c2, inv_dt, relay, fhat_scale,
    rf_b, rf_a, rf_z, aaf_b, aaf_a, aaf_z, fef_b, fef_a, fef_z,
):
    """One fine step of Fig. 4: RF, output error, sliding surface (Eq. 29), switching (Eq. 14), AaF
    (Eq. 16) and FEF (Eq. 15).

    Parameters
    ----------
    y : float
        Measured plant output at this fine step.
    yhat_d : float
        Discrete model output held (zero-order hold) over the model sample.
    e_prev, started, nu_prev : float, bool, float
        Previous output error, whether a previous step exists, previous switching term.
    act : float
        1.0 where the estimate may integrate at this step, 0.0 where it is held (a sample not valid for
        estimation): the RF, output error and sliding surface advance as usual, but the switching term
        keeps its last value and the AaF and FEF do not advance, so neither the injection nor the fault
        estimate moves (f_hat is the FEF's output for the held switching term).  A number, not a bool,
        so that the hold is arithmetic (x_new act + x_old (1 - act), exact for act 0 or 1), not a
        branch: see :func:`~incipient.kernels.lti.df2t_step_if`.
    c1, c2, inv_dt, relay, fhat_scale : float, float, float, tuple, float
        Surface coefficients, 1/dt, the switching settings (on, off, high, low, hold) of
        :func:`switching_term` and G_n / D.
    rf_*, aaf_*, fef_* : ndarray
        Coefficients and states (updated in place) of the reconstruction, anti-aliasing and fault
        estimation filters.

    Returns
    -------
    tuple of float
        (yhat, e, S, nu, fhat, aaf_out): reconstructed model output, output error e = y - yhat, sliding
        surface, switching term, fault estimate fhat = FEF(nu) G_n / D (Eq. 12, 15) and AaF output (not
        to be used where ``act`` is 0: the injection then keeps the last active step's).
    """
    yhat = df2t_step(rf_b, rf_a, rf_z, yhat_d)
    e = y - yhat
    de = (e - e_prev) * inv_dt if started else 0.0
    s = sliding_surface(e, de, c1, c2)
    on, off, high, low, hold = relay
    nu = switching_term(s, on, off, high, low, hold, nu_prev) * act + nu_prev * (1.0 - act)
    aaf_out = df2t_step_if(aaf_b, aaf_a, aaf_z, nu, act)
    fhat = df2t_step_if(fef_b, fef_a, fef_z, nu, act) * fhat_scale
    return yhat, e, s, nu, fhat, aaf_out


@njit(cache=True, error_model="numpy", inline="always")
def observer_period(
    y, i0, m, yhat_d, e_prev, started, nu_prev, aaf_out, act, c1, c2, inv_dt, relay, fhat_scale,
    rf_b, rf_a, rf_z, aaf_b, aaf_a, aaf_z, fef_b, fef_a, fef_z,
    out_yhat, out_e, out_s, out_nu, out_fhat,
):
    """The ``m`` fine steps of one model sample (:func:`observer_fine_step` each, ``act`` 1.0 or held),
    writing outputs from index ``i0``; shared by every model's estimator loop.  Returns (e_prev, started,
    nu_prev, aaf_out), the AaF output unchanged from ``aaf_out`` over a held sample."""
    for j in range(m):
        i = i0 + j
        yh, e, s, nu, fh, a_out = observer_fine_step(
            y[i], yhat_d, e_prev, started, nu_prev, act, c1, c2, inv_dt, relay, fhat_scale,
            rf_b, rf_a, rf_z, aaf_b, aaf_a, aaf_z, fef_b, fef_a, fef_z,
        )
        aaf_out = a_out * act + aaf_out * (1.0 - act)
        e_prev, started, nu_prev = e, True, nu
        out_yhat[i] = yh
        out_e[i] = e
        out_s[i] = s
        out_nu[i] = nu
        out_fhat[i] = fh
    return e_prev, started, nu_prev, aaf_out


# The hold is a number of the period, ``act`` (1.0 or 0.0), entering the switching term, the AaF output and
# the AaF/FEF state updates arithmetically (df2t_step_if), and the relay's five settings travel as one
# tuple, which keeps the period within the 30 arguments numba's inliner accepts.  A gate of None makes
# ``act`` the constant 1.0 (the plain loop).  Measured on a half-year FRM coil unit (1.58 M samples): a
# separate held period in a branch of its own, or a bool flag with branches inside the period, ran the
# gated loop about 2x slower than the loop without a gate (numba's reference-count operations on the
# filter arrays stayed in the loop); the arithmetic hold runs it at the plain loop's speed, the same
# numbers.  (An earlier flag that took the settings as an array measured 4.3 M samples/s against 32 M on
# the single-rate loop.)
@njit(cache=True, error_model="numpy", inline="always")
def load_settings(params):
    """The estimator settings from ``params`` (``P_*`` layout), in the order every estimator loop uses:
    (c1, c2, 1/dt, relay = (on, off, high, low, hold), G_n / D, G_n, gain kind)."""
    return (params[P_C1], params[P_C2], params[P_INV_DT],
            (params[P_ON], params[P_OFF], params[P_HIGH], params[P_LOW], params[P_HOLD]),
            params[P_FHAT_SCALE], params[P_INJECTION_GAIN], params[P_GAIN_KIND])


@njit(cache=True, error_model="numpy", inline="always")
def inject(x, v, kind):
    """The fault channel's value with the injection ``v`` (Eq. 10) entered where the fault enters the plant:
    x + v (1 + kind (x - 1)), i.e. x + v for an offset channel (``kind`` 0: exactly, since 1 + 0 (x - 1)
    is 1) and x + v x = x (1 + v) for a gain channel (``kind`` 1, the fault a fraction of x).  Written
    so that v meets one product and one sum: the factor depends on x alone, which in the input channel
    is data, off the chain that carries one sample's injection into the next sample's error."""
    return x + v * (1.0 + kind * (x - 1.0))


@njit(cache=True, error_model="numpy", inline="always")
def load_memory(mem):
    """The loop state carried between calls (``M_*`` layout): (e_prev, started, nu_prev, aaf_out)."""
    return mem[M_E_PREV], mem[M_STARTED] > 0.0, mem[M_NU_PREV], mem[M_AAF_OUT]


@njit(cache=True, error_model="numpy", inline="always")
def store_memory(mem, e_prev, started, nu_prev, aaf_out):
    """Write the loop state back into ``mem`` for the next call (inverse of :func:`load_memory`)."""
    mem[M_E_PREV] = e_prev
    mem[M_STARTED] = 1.0 if started else 0.0
    mem[M_NU_PREV] = nu_prev
    mem[M_AAF_OUT] = aaf_out


# Why the model loops are written out per model rather than as one skeleton taking the model step as a
# first-class function (measured on the single-rate benchmark loop): numba does not inline a function passed
# as an argument, and unpacking the model's arrays from a tuple inside it costs reference-count operations
# on every sample, 18 M samples/s against 40 M for the written-out loop; inlining the whole skeleton
# (``inline="always"`` on both) still left them, 21 M.  A per-sample helper wrapping observer_period
# would exceed the 30 arguments numba's inliner accepts.  Shared are the fine-step period
# (:func:`observer_period`) and the settings and memory helpers above.


@njit(cache=True, error_model="numpy")
def run_hammerstein_estimator(
    y, exog, m, params, mem, gate,
    model_b, model_a, model_z, q_scale, q_divisor, u_lo, u_hi, channel,
    rf_b, rf_a, rf_z, aaf_b, aaf_a, aaf_z, fef_b, fef_a, fef_z,
    out_yhat, out_e, out_s, out_nu, out_fhat, out_off,
):
    """Estimator loop around a Hammerstein model q(u) -> b(z)/a(z) (Eq. 27-28) in the model slot.

    The injection v = G_n * AaF(nu), sampled at each model instant, enters the model's fault channel:
    the control input (``channel == 0``: u + v, saturated to [u_lo, u_hi]) or the output
    (``channel == -1``: y_d + v, a sensor-fault channel); for a gain channel (``params[P_GAIN_KIND]`` 1)
    u (1 + v) or y_d (1 + v) instead (:func:`inject`).

    Parameters
    ----------
    y : ndarray, shape (K * m,)
        Measured output at the fine step.
    exog : ndarray, shape (K, 1)
        Model input u at the model sample instants.
    m : int
        Fine steps per model sample (1 for the single-rate loop).
    params, mem : ndarray
        Settings (``P_*`` layout) and memory (``M_*`` layout, updated in place).
    gate : ndarray of bool, shape (K,), or None
        Per model sample, whether the estimate may integrate (False: held, see
        :func:`observer_fine_step`); None means every sample, and numba then compiles the loop with the
        flag a constant (the same speed as a loop without it).
    out_* : ndarray, shape (K * m,)
        Written with yhat, e, S, nu, fhat per fine step.
    out_off : ndarray of bool, shape (K,)
        Where the model ran off its output's range (:func:`~incipient.kernels.frm.run_frm_estimator`): a
        Hammerstein model's output is a stable filter of a bounded input and never does, so it stays False.
    """
    c1, c2, inv_dt, relay, fhat_scale, g_n, kind = load_settings(params)
    e_prev, started, nu_prev, aaf_out = load_memory(mem)
    # A strictly proper G(z) (b[0] = 0, as the zero-order-hold Eq. 28 is) has y_d(k) = z[0] before the
    # update, whatever this sample's input: read it first.  The number is the one df2t_step returns
    # (0 * q + z[0]), but Eq. 27's log no longer sits between one sample's injection and the next
    # sample's output error in the loop-carried chain (single-rate loop measured 34 -> 41 M samples/s).
    proper = model_z.shape[0] > 0 and model_b[0] == 0.0
    for k in range(exog.shape[0]):
        v = g_n * aaf_out
        w = exog[k, 0]
        if channel == 0:
            w = inject(w, v, kind)
        q = log_static_gain(min(max(w, u_lo), u_hi), q_scale, q_divisor)
        if proper:
            yhat_d = model_z[0]
            df2t_step(model_b, model_a, model_z, q)
        else:
            yhat_d = df2t_step(model_b, model_a, model_z, q)
        if channel == OUTPUT_CHANNEL:
            yhat_d = inject(yhat_d, v, kind)
        act = 1.0
        if gate is not None:  # None: compiled with act the constant 1.0 (the plain loop)
            act = 1.0 if gate[k] else 0.0
        e_prev, started, nu_prev, aaf_out = observer_period(
            y, k * m, m, yhat_d, e_prev, started, nu_prev, aaf_out, act, c1, c2, inv_dt, relay, fhat_scale,
            rf_b, rf_a, rf_z, aaf_b, aaf_a, aaf_z, fef_b, fef_a, fef_z, out_yhat, out_e, out_s, out_nu, out_fhat,
        )
    store_memory(mem, e_prev, started, nu_prev, aaf_out)
