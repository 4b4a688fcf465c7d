"""A hot-water heating zone: room air and building mass, a radiator fed through an equal-percentage valve,
a PI thermostat, weather-compensated supply water; fault: a valve offset growing from an onset day.

Energy balances (Euler, ``substep_s``; every flow in W, temperatures in degC)::

    C_air  dT_air/dt  = Q_rad + Q_int + f_sol_air Q_sol + H_dir (T_oa - T_air) + H_am (T_m - T_air)
    C_m    dT_m/dt    = H_am (T_air - T_m) + H_mo (T_oa - T_m) + (1 - f_sol_air) Q_sol
    C_rad  dT_rad/dt  = m_w c_w (T_sup - T_rad) - Q_rad,     Q_rad = K_rad |T_rad - T_air|^n sign(.)

(a 5R-1C-like ISO 13790 network reduced to two capacities, and a one-node radiator with the EN 442
emission law).  The valve: opening x = clip(u + offset(t), 0, 1), equal-percentage characteristic
phi(x) = (R^x - 1)/(R - 1) in a circuit of authority a, m_w = m_w,nom / sqrt(a / phi^2 + 1 - a).

The thermostat samples the room sensor every minute (noise, 0.1 K resolution) and holds its command
(u in [0, 1], conditional-integration anti-windup) for the minute; the set point is 21 degC on weekdays
06:00-19:00 (two hours of pre-heat before the
office opens) and 17 degC otherwise (night and weekend set-back).
"""

import math
from dataclasses import asdict, dataclass

import numpy as np

from .._validate import in_range, non_negative, positive
from ..units import MINUTE_S
from .validation import (GrowingFault, Occupancy, PlantRecord, Weather, choose_fault, first_order_lag, grid,
                         random_streams, sensor_reading)

__all__ = ["Envelope", "HeatingZone", "ValveOffsetFault", "simulate_heating_zone", "heating_curve",
           "equal_percentage_flow", "HEATING_ZONE_MEASURED", "C_WATER_J_KG_K", "envelope_rates"]

#: specific heat of water, J/(kg K) (at 50 degC)
C_WATER_J_KG_K = 4181.0

HEATING_ZONE_MEASURED = ("t_s", "valve_command", "t_out_degc", "t_supply_degc", "t_room_degc", "t_set_degc")


@dataclass(frozen=True)
class Envelope:
    """Thermal envelope of a 100 m^2 office zone (3 m high, medium-weight construction).

    - ``c_air_j_k``: room air and furniture, 5 x the air's 360 kg x 1005 J/(kg K) (a common multiplier);
    - ``c_mass_j_k``: ISO 13790 "medium" class, 165 kJ/(m^2 K) x 100 m^2;
    - ``h_direct_w_k``: windows 20 m^2 x 1.5 W/(m^2 K) + ventilation/infiltration 150 m^3/h (0.5 ach)
      x 1.2 kg/m^3 x 1005 J/(kg K) / 3600 = 30 + 50 W/K;
    - ``h_air_mass_w_k``: internal surfaces to mass, ISO 13790's 9.1 W/(m^2 K) x 2.5 A_f in series with
      3.45 W/(m^2 K) x 4.5 A_f of surface films;
    - ``h_mass_out_w_k``: opaque walls and roof, ~88 W/K, so that H_am and H_mo in series give 80 W/K;
    - ``solar_aperture_m2``: window area x g-value x shading x orientation on global horizontal (20 x 0.6 x
      0.5 x 0.4 ~ 2.4 m^2); ``solar_to_air``: the fraction of solar gain landing on the air node.

    Design heat loss 161 W/K: 5.0 kW at -10/21 degC, 50 W/m^2, a typical post-1995 office.
    """

    c_air_j_k: float = 1.81e6
    c_mass_j_k: float = 16.5e6
    h_direct_w_k: float = 80.0
    h_air_mass_w_k: float = 923.0
    h_mass_out_w_k: float = 87.6
    solar_aperture_m2: float = 2.4
    solar_to_air: float = 0.3

    def __post_init__(self):
        for name in ("c_air_j_k", "c_mass_j_k", "h_direct_w_k", "h_air_mass_w_k", "h_mass_out_w_k"):
            positive(name, getattr(self, name))
        non_negative("solar_aperture_m2", self.solar_aperture_m2)
        in_range("solar_to_air", self.solar_to_air, 0.0, 1.0)

    @property
    def h_total_w_k(self):
        """Steady-state heat loss coefficient, W/K: H_dir + (1/H_am + 1/H_mo)^-1."""
        return self.h_direct_w_k + 1.0 / (1.0 / self.h_air_mass_w_k + 1.0 / self.h_mass_out_w_k)


def envelope_rates(env, t_air, t_mass, t_oa, q_air_w, q_sol_w):
    """(dT_air/dt, dT_m/dt, heat lost to outdoors W) of the two-capacity envelope (module docstring);
    ``q_air_w`` is every heat flow into the air node other than the envelope's (radiator, internal gains,
    supply air).  Scalars (floats)."""
    q_am = env.h_air_mass_w_k * (t_mass - t_air)
    q_loss = env.h_direct_w_k * (t_air - t_oa) + env.h_mass_out_w_k * (t_mass - t_oa)
    d_air = (q_air_w + env.solar_to_air * q_sol_w - env.h_direct_w_k * (t_air - t_oa) + q_am) / env.c_air_j_k
    d_mass = (-q_am - env.h_mass_out_w_k * (t_mass - t_oa) + (1.0 - env.solar_to_air) * q_sol_w) / env.c_mass_j_k
    return d_air, d_mass, q_loss


def equal_percentage_flow(x, rangeability, authority):
    """Flow fraction m_w/m_w,nom through an equal-percentage valve at opening ``x`` in [0, 1] in a circuit
    of valve ``authority`` a (valve pressure drop over the circuit's, valve open):
    phi = (R^x - 1)/(R - 1) (the equal-percentage curve shifted to shut at 0), m = 1/sqrt(a/phi^2 + 1 - a)."""
    phi = (rangeability ** x - 1.0) / (rangeability - 1.0)
    if phi <= 0.0:
        return 0.0
    return 1.0 / math.sqrt(authority / (phi * phi) + 1.0 - authority)


def heating_curve(t_oa_degc, t_supply_design_degc=70.0, t_oa_design_degc=-12.0, exponent=1.3, shift_k=8.0,
                  t_min_degc=25.0, t_max_degc=80.0):
    """Weather-compensated supply water temperature (degC) of the boiler: the supply that makes a radiator
    of emission exponent n deliver the heat loss at outdoor T_oa with the room at 20 degC, raised by a
    parallel ``shift_k`` (the margin a commissioning engineer leaves for the morning recovery from set-back),
    T_sup = 20 + shift + (T_sup,design - 20) ((20 - T_oa)/(20 - T_oa,design))^(1/n), within
    [``t_min_degc``, ``t_max_degc``]."""
    x = np.clip((20.0 - np.asarray(t_oa_degc, dtype=float)) / (20.0 - t_oa_design_degc), 0.0, None)
    return np.clip(20.0 + shift_k + (t_supply_design_degc - 20.0) * x ** (1.0 / exponent), t_min_degc, t_max_degc)


@dataclass(frozen=True)
class ValveOffsetFault(GrowingFault):
    """Valve offset: the opening is the command plus ``rate_per_day`` x (days since ``onset_day``), a
    fraction of travel (a slipping linkage or a drifting positioner).  Default 0.005/day from day 5:
    0.115 after 28 days, 0.275 after 60."""

    onset_day: float = 5.0
    rate_per_day: float = 0.005


@dataclass(frozen=True)
class HeatingZone:
    """Parameters of the zone, its radiator circuit, boiler curve, thermostat and sensors.

    Radiator: 5.0 kW at 70 degC supply, 0.06 kg/s (a 20 K drop) and a 20 degC room, the design loss at
    -10 degC: the one-node radiator's water leaves at its node temperature, 50 degC, so
    K_rad = 5000 / 30^1.3 = 59.6 W/K^1.3; 50 l of water and 100 kg of steel: C_rad = 50 x 4181 + 100 x
    450 J/K.  Valve: rangeability 50, authority 0.5
    (a usual design).  Thermostat PI: 0.5 /K (a 2 K proportional band) and 40 min integral time, stable
    with the 30-min air node.  Sensor noise 0.05 K on the room sensor, 0.2 K on the supply-water and
    outdoor sensors, 0.1 K resolution for all.
    """

    envelope: Envelope = Envelope()
    k_rad_w_k_n: float = 59.6
    n_rad: float = 1.3
    c_rad_j_k: float = 2.54e5
    m_water_nom_kg_s: float = 0.06
    rangeability: float = 50.0
    authority: float = 0.5
    supply_design_degc: float = 70.0
    oa_filter_s: float = 3.0 * 3600.0
    kp_per_k: float = 0.5
    ti_s: float = 2400.0
    occupied_set_degc: float = 21.0
    setback_degc: float = 17.0
    heating_hours: tuple = (6.0, 19.0)
    q_people_w: float = 1000.0
    q_base_w: float = 150.0
    room_noise_k: float = 0.05
    other_noise_k: float = 0.2
    resolution_k: float = 0.1
    substep_s: float = 10.0

    def __post_init__(self):
        for name in ("k_rad_w_k_n", "c_rad_j_k", "m_water_nom_kg_s", "oa_filter_s", "kp_per_k", "ti_s", "substep_s"):
            positive(name, getattr(self, name))
        in_range("n_rad", self.n_rad, 1.0, 2.0)
        in_range("rangeability", self.rangeability, 1.5, 1000.0)
        in_range("authority", self.authority, 0.05, 1.0)
        for name in ("q_people_w", "q_base_w", "room_noise_k", "other_noise_k", "resolution_k"):
            non_negative(name, getattr(self, name))


def simulate_heating_zone(days, fault=True, seed=0, fault_free_twin=False, zone=HeatingZone(),
                          weather=Weather(), occupancy=Occupancy(), start_day_of_year=305):
    """Simulate the heating zone for ``days`` at a 60 s sample time.

    Parameters
    ----------
    days : float
        Run length (a whole number of minutes).
    fault : True, None or ValveOffsetFault
        True: the default :class:`ValveOffsetFault`; None: no fault.
    seed : int
        Seeds weather, occupancy and sensor noise (:func:`~incipient.plants.validation.random_streams`).
    fault_free_twin : bool
        Run without the fault (same seed: the same weather, occupancy and noise).
    start_day_of_year : int
        Day of year of t = 0 (default 305, 1 November: the heating season).

    Returns
    -------
    PlantRecord
        Measured: ``t_s``, ``valve_command`` (0-1), ``t_out_degc``, ``t_supply_degc``, ``t_room_degc`` (the
        thermostat's sensor), ``t_set_degc``.  Truth: ``fault_valve_offset`` (fraction of travel).  States:
        ``valve_position``, ``m_water_kg_s``, ``t_room_true_degc``, ``t_mass_degc``, ``t_radiator_degc``,
        ``t_supply_true_degc``, ``t_out_true_degc``, and the minute means of ``q_water_w`` (heat from the
        supply water), ``q_radiator_w``, ``q_internal_w``, ``q_solar_w``, ``q_loss_w`` (to outdoors).
        Row k holds the state at t_k and the command held over [t_k, t_k + 60 s).
    """
    if not isinstance(zone, HeatingZone):
        raise TypeError(f"zone must be a HeatingZone, got {type(zone).__name__}")
    flt = choose_fault(fault, fault_free_twin, ValveOffsetFault)
    dt = MINUTE_S
    n, t = grid(days, dt)
    rng = random_streams(seed)
    t_oa, ghi, _ = weather.draw(t, start_day_of_year, rng["weather"])
    people = occupancy.draw(t, rng["occupancy"])
    noise = rng["noise"].standard_normal((3, n))
    env = zone.envelope
    q_int = zone.q_base_w + zone.q_people_w * people
    q_sol = env.solar_aperture_m2 * ghi
    h = Occupancy.hour(t)
    heating = Occupancy.weekday(t) & (h >= zone.heating_hours[0]) & (h < zone.heating_hours[1])
    t_set = np.where(heating, zone.occupied_set_degc, zone.setback_degc)
    # the boiler follows its curve of the outdoor temperature damped by a first-order filter (the usual
    # "building time constant" of a weather compensator), exact for the minute-held outdoor value
    t_oa_damped = first_order_lag(t_oa, math.exp(-dt / zone.oa_filter_s), t_oa[0])
    t_sup = heating_curve(t_oa_damped, zone.supply_design_degc, exponent=zone.n_rad)
    offset = flt.value(t) if flt is not None else np.zeros(n)

    # start in equilibrium with the first minute's conditions, the valve closed and the room at set-back
    # + 1 K (a day of warm-up is the user's to discard)
    t_air = zone.setback_degc + 1.0
    t_mass = t_oa[0] + (t_air - t_oa[0]) * env.h_air_mass_w_k / (env.h_air_mass_w_k + env.h_mass_out_w_k)
    t_rad = t_air
    integral = 0.0
    subs = int(round(dt / zone.substep_s))
    hs = dt / subs
    kp, ti = zone.kp_per_k, zone.ti_s
    n_rad, k_rad, c_rad = zone.n_rad, zone.k_rad_w_k_n, zone.c_rad_j_k
    cols = {k: np.empty(n) for k in ("u", "x", "mw", "air", "mass", "rad", "room", "qw", "qr", "ql")}
    room_meas = np.empty(n)
    for k in range(n):
        y = t_air + zone.room_noise_k * noise[0, k]
        if zone.resolution_k > 0:
            y = round(y / zone.resolution_k) * zone.resolution_k
        room_meas[k] = y
        # PI thermostat (direct acting: cold room opens the valve), conditional integration
        e = t_set[k] - y
        u_try = kp * (e + (integral + e * dt) / ti)
        if 0.0 <= u_try <= 1.0 or (u_try > 1.0 and e < 0.0) or (u_try < 0.0 and e > 0.0):
            integral += e * dt
        u = min(max(kp * (e + integral / ti), 0.0), 1.0)
        x = min(max(u + offset[k], 0.0), 1.0)
        m_w = zone.m_water_nom_kg_s * equal_percentage_flow(x, zone.rangeability, zone.authority)
        cols["u"][k], cols["x"][k], cols["mw"][k] = u, x, m_w
        cols["air"][k], cols["mass"][k], cols["rad"][k] = t_air, t_mass, t_rad
        qw = qr = ql = 0.0
        ts, to, qi, qs = t_sup[k], t_oa[k], q_int[k], q_sol[k]
        for _ in range(subs):
            d = t_rad - t_air
            q_rad = k_rad * abs(d) ** n_rad * (1.0 if d >= 0 else -1.0)  # EN 442 emission
            q_water = m_w * C_WATER_J_KG_K * (ts - t_rad)
            d_air, d_mass, q_loss = envelope_rates(env, t_air, t_mass, to, q_rad + qi, qs)
            t_rad += hs * (q_water - q_rad) / c_rad
            t_air += hs * d_air
            t_mass += hs * d_mass
            qw += q_water
            qr += q_rad
            ql += q_loss
        cols["qw"][k], cols["qr"][k], cols["ql"][k] = qw / subs, qr / subs, ql / subs
    final = {"t_room_degc": t_air, "t_mass_degc": t_mass, "t_radiator_degc": t_rad}
    columns = {
        "t_s": t,
        "valve_command": cols["u"],
        "t_out_degc": sensor_reading(t_oa, zone.other_noise_k * noise[1], zone.resolution_k),
        "t_supply_degc": sensor_reading(t_sup, zone.other_noise_k * noise[2], zone.resolution_k),
        "t_room_degc": room_meas,
        "t_set_degc": t_set,
        "valve_position": cols["x"],
        "m_water_kg_s": cols["mw"],
        "t_room_true_degc": cols["air"],
        "t_mass_degc": cols["mass"],
        "t_radiator_degc": cols["rad"],
        "t_supply_true_degc": t_sup,
        "t_out_true_degc": t_oa,
        "q_water_w": cols["qw"],
        "q_radiator_w": cols["qr"],
        "q_internal_w": q_int,
        "q_solar_w": q_sol,
        "q_loss_w": cols["ql"],
        "fault_valve_offset": offset,
    }
    meta = {"plant": "heating-zone", "sample_time_s": dt, "seed": int(seed), "start_day_of_year": start_day_of_year,
            "fault": None if flt is None else asdict(flt), "fault_free_twin": bool(fault_free_twin),
            "zone": repr(zone), "weather": repr(weather), "occupancy": repr(occupancy), "final_state": final}
    return PlantRecord(columns, HEATING_ZONE_MEASURED, meta)
