"""Cooling-coil subsystem kernels: valve, actuator, coil heat transfer (dry and wet), sensor, PI loop.

Units: SI, temperatures in degC, enthalpies in J/kg dry air, humidity ratios in kg/kg dry air, flows in
kg/s, conductances in W/K.  Moist-air properties come from tables built with psychrolib (see
``incipient.plants.coil.psychrometrics``), passed in as ``grid``, ``h_tab`` (saturated enthalpy on a
uniform temperature grid) and ``t_of_h`` (saturation temperature on a uniform enthalpy grid).
"""

import numpy as np
from numba import njit

__all__ = [
    "effectiveness", "coil_steady_state", "valve_coil_fraction", "actuator_step", "pi_step",
    "coil_subsystem_run", "COUNTER_FLOW", "CROSS_FLOW_UNMIXED", "CP_WATER", "CP_DRY_AIR", "CP_VAPOUR",
    "H_FG0", "N_STATE", "N_PARAM",
]

CP_WATER = 4186.0  # J/(kg K), liquid water near 10 degC
CP_DRY_AIR = 1006.0  # J/(kg K) (ASHRAE Fundamentals 2017 ch. 1, as psychrolib)
CP_VAPOUR = 1860.0  # J/(kg K)
H_FG0 = 2_501_000.0  # J/kg, latent heat at 0 degC
COUNTER_FLOW, CROSS_FLOW_UNMIXED = 0, 1

# grid = (t_min, t_step, h_min, h_step) of the uniform tables; see plants.coil.psychrometrics.SaturationTables
T_MIN, T_STEP, H_MIN, H_STEP = 0, 1, 2, 3


@njit(cache=True, error_model="numpy", inline="always")
def _interp_uniform(x, x0, dx, table):
    f = (x - x0) / dx
    n = table.shape[0]
    if f <= 0.0:
        return table[0] + (table[1] - table[0]) * f
    if f >= n - 1:
        return table[n - 1] + (table[n - 1] - table[n - 2]) * (f - (n - 1))
    i = int(f)
    a = f - i
    return table[i] + (table[i + 1] - table[i]) * a


@njit(cache=True, error_model="numpy", inline="always")
def h_sat(t, grid, h_tab):
    """Saturated-air enthalpy at t (table lookup)."""
    return _interp_uniform(t, grid[T_MIN], grid[T_STEP], h_tab)


@njit(cache=True, error_model="numpy", inline="always")
def w_sat(t, grid, w_tab):
    """Saturated humidity ratio at t (table lookup)."""
    return _interp_uniform(t, grid[T_MIN], grid[T_STEP], w_tab)


@njit(cache=True, error_model="numpy", inline="always")
def t_sat(h, grid, t_of_h):
    """Temperature of saturated air with enthalpy h (inverse table)."""
    return _interp_uniform(h, grid[H_MIN], grid[H_STEP], t_of_h)


@njit(cache=True, error_model="numpy", inline="always")
def moist_enthalpy(t, w):
    """Moist-air enthalpy h = cp_a t + w (h_fg0 + cp_v t) (ASHRAE Fundamentals 2017 ch. 1 Eq. 32)."""
    return CP_DRY_AIR * t + w * (H_FG0 + CP_VAPOUR * t)


@njit(cache=True, error_model="numpy", inline="always")
def effectiveness(ntu, cr, configuration):
    """Heat-exchanger effectiveness: counter-flow, or cross-flow with both streams unmixed (the
    Incropera & DeWitt correlation eps = 1 - exp(NTU^0.22 / Cr (exp(-Cr NTU^0.78) - 1)))."""
    if ntu <= 0.0:
        return 0.0
    if configuration == COUNTER_FLOW:
        if cr > 1.0 - 1e-9:
            return ntu / (1.0 + ntu)
        x = np.exp(-ntu * (1.0 - cr))
        return (1.0 - x) / (1.0 - cr * x)
    if cr < 1e-9:
        return 1.0 - np.exp(-ntu)
    return 1.0 - np.exp(ntu**0.22 / cr * (np.exp(-cr * ntu**0.78) - 1.0))


@njit(cache=True, error_model="numpy", inline="always")
def conductance(ha_nom, ratio, exponent, ratio_lin):
    """Flow-dependent conductance hA = hA_nom r^n, continued linearly to zero below r = ratio_lin (the
    regularisation near zero flow)."""
    if ratio >= ratio_lin:
        return ha_nom * ratio**exponent
    return ha_nom * ratio_lin ** (exponent - 1.0) * max(ratio, 0.0)


@njit(cache=True, error_model="numpy")
def coil_steady_state(m_a, m_w, t_ai, w_ai, t_wi, ua_a, ua_w, configuration, grid, h_tab, t_of_h):
    """Steady state of the coil: duty and outlet states, dry or wet, whichever gives the larger duty.

    Dry: eps-NTU on UA = 1/(1/UA_a + 1/UA_w) with capacities m_a cp_ma and m_w cp_w,
    Q = eps C_min (t_ai - t_wi).  Wet (Braun 1988; Mitchell & Braun 2012): enthalpy potential
    h_ai - h_sat(t_wi), c_sat = (h_sat(t_wo) - h_sat(t_wi)) / (t_wo - t_wi) iterated on t_wo,
    UA* = 1 / (cp_ma / UA_a + c_sat / UA_w), capacities m_a and m_w cp_w / c_sat.  The effective surface
    state follows from the air side: h_s = h_ai - (h_ai - h_ao) / (1 - exp(-NTU_a)), NTU_a = UA_a/(m_a cp_ma).

    Returns (q_w, t_ao, w_ao, t_wo, t_surface, wet) with q_w > 0 for cooling.
    """
    cp_ma = CP_DRY_AIR + CP_VAPOUR * w_ai
    h_ai = moist_enthalpy(t_ai, w_ai)
    ntu_a = ua_a / (m_a * cp_ma)
    decay = np.exp(-ntu_a)
    # dry regime
    c_a = m_a * cp_ma
    c_w = m_w * CP_WATER
    ua = 1.0 / (1.0 / ua_a + 1.0 / ua_w)
    c_min = min(c_a, c_w)
    c_max = max(c_a, c_w)
    q_dry = effectiveness(ua / c_min, c_min / c_max, configuration) * c_min * (t_ai - t_wi) if c_min > 0 else 0.0
    # wet regime
    h_wi = h_sat(t_wi, grid, h_tab)
    q_wet = 0.0
    if h_ai > h_wi and c_min > 0:
        t_wo = t_wi + q_dry / c_w
        for _ in range(6):
            dt = t_wo - t_wi
            if dt > 1e-3:
                c_sat = (h_sat(t_wo, grid, h_tab) - h_wi) / dt
            else:
                c_sat = (h_sat(t_wi + 1e-3, grid, h_tab) - h_wi) / 1e-3
            ua_star = 1.0 / (cp_ma / ua_a + c_sat / ua_w)
            ca_s = m_a
            cw_s = c_w / c_sat
            cmin_s = min(ca_s, cw_s)
            cmax_s = max(ca_s, cw_s)
            q_new = effectiveness(ua_star / cmin_s, cmin_s / cmax_s, configuration) * cmin_s * (h_ai - h_wi)
            t_new = t_wi + q_new / c_w
            converged = abs(t_new - t_wo) < 1e-6
            t_wo = t_new
            q_wet = q_new
            if converged:
                break
    if q_wet > q_dry:
        h_ao = h_ai - q_wet / m_a
        h_s = h_ai - (h_ai - h_ao) / (1.0 - decay)
        t_s = t_sat(h_s, grid, t_of_h)
        t_ao = t_s + (t_ai - t_s) * decay
        w_ao = (h_ao - CP_DRY_AIR * t_ao) / (H_FG0 + CP_VAPOUR * t_ao)
        return q_wet, t_ao, w_ao, t_wi + q_wet / c_w, t_s, True
    t_ao = t_ai - q_dry / c_a
    t_s = t_ai - (t_ai - t_ao) / (1.0 - decay)
    return q_dry, t_ao, w_ai, t_wi + q_dry / c_w, t_s, False


@njit(cache=True, error_model="numpy", inline="always")
def valve_coil_fraction(x, rangeability, leakage, x_linear, authority):
    """Coil-port flow of a 3-port mixing valve at position x (fraction of its full-open flow).

    Intrinsic characteristic: equal percentage f = R^(x - 1) above ``x_linear``, a straight line from
    ``leakage`` at x = 0 up to it below.  Installed in a circuit where the valve takes ``authority`` N of
    the pressure drop at full flow: phi = f / sqrt(N + (1 - N) f^2).
    """
    x = min(max(x, 0.0), 1.0)
    if x >= x_linear:
        f = rangeability ** (x - 1.0)
    else:
        f = leakage + (rangeability ** (x_linear - 1.0) - leakage) * x / x_linear
    return f / np.sqrt(authority + (1.0 - authority) * f * f)


@njit(cache=True, error_model="numpy", inline="always")
def actuator_step(x, target, dt, stroke_s, dead_band):
    """Constant-speed actuator: moves toward ``target`` at 1/stroke_s per second unless within half the
    ``dead_band`` of it (fractions of full travel)."""
    err = target - x
    if abs(err) <= 0.5 * dead_band:
        return x
    step = dt / stroke_s
    if err > 0:
        return min(x + step, target)
    return max(x - step, target)


@njit(cache=True, error_model="numpy", inline="always")
def pi_step(integral, error, dt, kp, ti, u_min, u_max):
    """PI controller u = kp (e + I / ti) with conditional integration (anti-windup: the integral is frozen
    while the output is saturated and the error would drive it further out).  Returns (u, integral)."""
    u_try = kp * (error + (integral + error * dt) / ti)
    if (u_try > u_max and error > 0) or (u_try < u_min and error < 0):
        u = kp * (error + integral / ti)
    else:
        integral += error * dt
        u = u_try
    return min(max(u, u_min), u_max), integral


# state vector layout
S_X, S_TS, S_TSENS, S_INT, S_T, S_WET = 0, 1, 2, 3, 4, 5
N_STATE = 6
# parameter vector layout
(P_DT, P_STROKE, P_DEAD_BAND, P_R, P_LEAK, P_XLIN, P_AUTH, P_MW_NOM, P_MA_NOM, P_HA_A, P_HA_W, P_NA, P_NW,
 P_RLIN, P_TAU_COIL, P_TAU_SENS, P_KP, P_TI, P_CONFIG) = range(19)
N_PARAM = 19


@njit(cache=True, error_model="numpy")
def coil_subsystem_run(state, params, substeps, set_point, t_ai, w_ai, t_cws, m_air, ua_air_factor,
                       act_gain, act_offset, act_stroke_factor, act_stuck, act_reversed, sensor_offset,
                       grid, h_tab, t_of_h,
                       out_t_ao_meas, out_t_ao, out_w_ao, out_u, out_x, out_m_w, out_q, out_t_surface, out_wet):
    """Closed loop of Fig. 7 over N output steps of ``substeps`` internal steps each (step ``params[P_DT]``).

    Per output step k the boundary inputs are held: set point, inlet air (t_ai, w_ai), chilled water
    t_cws, air mass flow (with any fouling), air-side conductance factor (fouling resistance), actuator
    fault (gain, offset in fraction of travel, stroke-time factor, stuck position or NaN, reversed flag)
    and the sensor's additive offset (bias + drift + noise).  Per internal step: PI on the measured
    outlet temperature -> control signal u in [0, 1] (x 10 V) -> actuator position -> valve coil flow ->
    coil steady state -> first-order coil surface lag (the lumped metal/water capacitance) -> outlet air
    -> first-order sensor lag.  Outputs are the values at the end of each output step.  ``state``
    (N_STATE,) is updated in place.
    """
    dt = params[P_DT]
    a_coil = 1.0 - np.exp(-dt / params[P_TAU_COIL])
    a_sens = 1.0 - np.exp(-dt / params[P_TAU_SENS])
    x, t_s, t_sens, integral, t_now = state[S_X], state[S_TS], state[S_TSENS], state[S_INT], state[S_T]
    config = int(params[P_CONFIG])
    cp_v = CP_VAPOUR
    u = 0.0
    q = 0.0
    t_ao = t_s
    w_ao = 0.0
    m_w = 0.0
    wet = False
    t_target = t_s
    for k in range(set_point.shape[0]):
        ma = m_air[k]
        cp_ma = CP_DRY_AIR + cp_v * w_ai[k]
        ua_a = conductance(params[P_HA_A], ma / params[P_MA_NOM], params[P_NA], params[P_RLIN]) * ua_air_factor[k]
        decay = np.exp(-ua_a / (ma * cp_ma))
        h_ai = moist_enthalpy(t_ai[k], w_ai[k])
        stroke = params[P_STROKE] * act_stroke_factor[k]
        x_last = -1.0  # boundary inputs changed: recompute the coil's steady state
        for _ in range(substeps):
            t_meas = t_sens + sensor_offset[k]
            u, integral = pi_step(integral, t_meas - set_point[k], dt, params[P_KP], params[P_TI], 0.0, 1.0)
            if np.isnan(act_stuck[k]):
                target = min(max(act_gain[k] * u + act_offset[k], 0.0), 1.0)
                if act_reversed[k]:
                    target = 1.0 - target
                x = actuator_step(x, target, dt, stroke, params[P_DEAD_BAND])
            else:
                x = act_stuck[k]
            if x != x_last:
                m_w = params[P_MW_NOM] * valve_coil_fraction(x, params[P_R], params[P_LEAK], params[P_XLIN],
                                                             params[P_AUTH])
                ua_w = conductance(params[P_HA_W], m_w / params[P_MW_NOM], params[P_NW], params[P_RLIN])
                _, _, _, _, t_target, wet = coil_steady_state(
                    ma, m_w, t_ai[k], w_ai[k], t_cws[k], ua_a, ua_w, config, grid, h_tab, t_of_h)
                x_last = x
            t_s += (t_target - t_s) * a_coil
            t_ao = t_s + (t_ai[k] - t_s) * decay
            if wet:
                h_s = h_sat(t_s, grid, h_tab)
                h_ao = h_s + (h_ai - h_s) * decay
                w_ao = min((h_ao - CP_DRY_AIR * t_ao) / (H_FG0 + cp_v * t_ao), w_ai[k])
            else:
                h_ao = moist_enthalpy(t_ao, w_ai[k])
                w_ao = w_ai[k]
            q = ma * (h_ai - h_ao)
            t_sens += (t_ao - t_sens) * a_sens
            t_now += dt
        out_t_ao_meas[k] = t_sens + sensor_offset[k]
        out_t_ao[k] = t_ao
        out_w_ao[k] = w_ao
        out_u[k] = u
        out_x[k] = x
        out_m_w[k] = m_w
        out_q[k] = q
        out_t_surface[k] = t_s
        out_wet[k] = wet
    state[S_X], state[S_TS], state[S_TSENS], state[S_INT], state[S_T] = x, t_s, t_sens, integral, t_now
    state[S_WET] = 1.0 if wet else 0.0
