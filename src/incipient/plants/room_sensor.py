"""A warm-air heated zone whose room-temperature sensor drifts: measured = sensor(true) + drift(t).

The zone is the envelope of :mod:`.heating_zone` (same two capacities and conductances) heated and
ventilated by an air-handling unit; there is no feedback from the room sensor (the sensor under test is a
monitoring sensor, the unit runs an outdoor-reset schedule), so the drift enters the measured output
only.  Energy balance of the air node (Euler, ``substep_s``)::

    C_air dT_air/dt = m_sup c_p (T_sup - T_air) + Q_int + f_sol_air Q_sol + H_dir (T_oa - T_air) + H_am (T_m - T_air)

and the mass node as in :func:`~incipient.plants.heating_zone.envelope_rates`.  The unit's supply
temperature set point is the designer's reset, T_sup* = T_target + (H_design (T_target - T_oa,damped) -
Q_gain,expected) / (m_sup c_p) within [16, 40] degC, with H_design 10 % below the zone's true loss
(a design estimate, not the truth) and T_target 21 degC in operating hours (06:00-19:00 weekdays, 0.30 kg/s)
and 17 degC otherwise (0.10 kg/s); the supply follows its set point through a 5-minute lag with a
+/-0.3 K control ripple.

The sensor: a wall-mounted element with a 5-minute lag (housing), noise 0.05 K, 0.1 K resolution, plus the
fault's drift growing linearly from the onset day.
"""

import math
from dataclasses import asdict, dataclass

import numpy as np

from .._validate import non_negative, positive
from ..units import MINUTE_S
from .heating_zone import Envelope, envelope_rates
from .validation import (GrowingFault, Occupancy, PlantRecord, Weather, choose_fault, first_order_lag, grid,
                         random_streams, sensor_reading)

__all__ = ["SensorDriftFault", "WarmAirZone", "simulate_room_sensor", "ROOM_SENSOR_MEASURED", "C_AIR_J_KG_K"]

#: specific heat of dry air, J/(kg K)
C_AIR_J_KG_K = 1005.0
ROOM_SENSOR_MEASURED = ("t_s", "t_supply_degc", "m_supply_kg_s", "t_out_degc", "t_room_degc")


@dataclass(frozen=True)
class SensorDriftFault(GrowingFault):
    """Drift of the room sensor, ``rate_per_day`` (K/day) x (days since ``onset_day``), K.  Default
    0.025 K/day from day 5: 0.58 K after 28 days, 1.38 K after 60 (an ageing thermistor or a sensor
    creeping toward a warm wall)."""

    onset_day: float = 5.0
    rate_per_day: float = 0.025


@dataclass(frozen=True)
class WarmAirZone:
    """Parameters: the :class:`~incipient.plants.heating_zone.Envelope`, the unit's flows and reset, the
    internal gains (1 kW of people and equipment at full attendance, 150 W standby) and the sensors.
    Supply flow 0.30 kg/s carries 5 kW at a 16.6 K rise, the design loss at -10 degC."""

    envelope: Envelope = Envelope()
    m_supply_on_kg_s: float = 0.30
    m_supply_off_kg_s: float = 0.10
    target_on_degc: float = 21.0
    target_off_degc: float = 17.0
    operating_hours: tuple = (6.0, 19.0)
    design_loss_ratio: float = 0.9
    expected_gain_w: float = 500.0
    supply_lag_s: float = 300.0
    supply_ripple_k: float = 0.3
    oa_filter_s: float = 3.0 * 3600.0
    q_people_w: float = 1000.0
    q_base_w: float = 150.0
    sensor_lag_s: float = 300.0
    room_noise_k: float = 0.05
    other_noise_k: float = 0.1
    flow_noise: float = 0.02
    resolution_k: float = 0.1
    substep_s: float = 10.0

    def __post_init__(self):
        for name in ("m_supply_on_kg_s", "m_supply_off_kg_s", "design_loss_ratio", "supply_lag_s", "oa_filter_s",
                     "sensor_lag_s", "substep_s"):
            positive(name, getattr(self, name))
        for name in ("supply_ripple_k", "q_people_w", "q_base_w", "room_noise_k", "other_noise_k", "flow_noise",
                     "resolution_k", "expected_gain_w"):
            non_negative(name, getattr(self, name))


def _lag(x, dt, tau, x0):
    """First-order lag of the minute-held ``x`` at the start of each minute (exact for a held input)."""
    return first_order_lag(x, math.exp(-dt / tau), x0, before=True)


def simulate_room_sensor(days, fault=True, seed=0, fault_free_twin=False, zone=WarmAirZone(), weather=Weather(),
                         occupancy=Occupancy(), start_day_of_year=305):
    """Simulate the warm-air zone and its drifting room sensor for ``days`` at a 60 s sample time.

    Returns
    -------
    PlantRecord
        Measured: ``t_s``, ``t_supply_degc``, ``m_supply_kg_s``, ``t_out_degc``, ``t_room_degc`` (the
        drifting sensor).  Truth: ``fault_sensor_drift_k``.  States: ``t_room_true_degc`` (air node),
        ``t_sensor_true_degc`` (the element before drift and noise), ``t_mass_degc``, ``t_supply_true_degc``,
        ``m_supply_true_kg_s``, ``t_out_true_degc`` and the minute means of ``q_supply_w``, ``q_internal_w``,
        ``q_solar_w`` and ``q_loss_w``.  Row k holds the state at t_k and the supply held over
        [t_k, t_k + 60 s).
    """
    if not isinstance(zone, WarmAirZone):
        raise TypeError(f"zone must be a WarmAirZone, got {type(zone).__name__}")
    flt = choose_fault(fault, fault_free_twin, SensorDriftFault)
    dt = MINUTE_S
    n, t = grid(days, dt)
    rng = random_streams(seed)
    t_oa, ghi, _ = weather.draw(t, start_day_of_year, rng["weather"])
    people = occupancy.draw(t, rng["occupancy"])
    ripple = zone.supply_ripple_k * (2.0 * rng["operation"].random(n) - 1.0)
    noise = rng["noise"].standard_normal((4, n))
    env = zone.envelope
    on = occupancy.scheduled(t, lead_h=occupancy.start_h - zone.operating_hours[0],
                             lag_h=zone.operating_hours[1] - occupancy.end_h)
    m_sup = np.where(on, zone.m_supply_on_kg_s, zone.m_supply_off_kg_s)
    target = np.where(on, zone.target_on_degc, zone.target_off_degc)
    t_oa_damped = _lag(t_oa, dt, zone.oa_filter_s, t_oa[0])
    gain = np.where(on, zone.expected_gain_w, 0.0)
    set_sup = np.clip(target + (zone.design_loss_ratio * env.h_total_w_k * (target - t_oa_damped) - gain)
                      / (m_sup * C_AIR_J_KG_K), 16.0, 40.0)
    t_sup = _lag(set_sup, dt, zone.supply_lag_s, set_sup[0]) + ripple
    q_int = zone.q_base_w + zone.q_people_w * people
    q_sol = env.solar_aperture_m2 * ghi
    drift = flt.value(t) if flt is not None else np.zeros(n)

    t_air = target[0]
    t_mass = t_oa[0] + (t_air - t_oa[0]) * env.h_air_mass_w_k / (env.h_air_mass_w_k + env.h_mass_out_w_k)
    subs = int(round(dt / zone.substep_s))
    hs = dt / subs
    cols = {k: np.empty(n) for k in ("air", "mass", "qs", "ql")}
    for k in range(n):
        cols["air"][k], cols["mass"][k] = t_air, t_mass
        mc, ts, to, qi, qsol = m_sup[k] * C_AIR_J_KG_K, t_sup[k], t_oa[k], q_int[k], q_sol[k]
        qs_sum = ql_sum = 0.0
        for _ in range(subs):
            q_supply = mc * (ts - t_air)
            d_air, d_mass, q_loss = envelope_rates(env, t_air, t_mass, to, q_supply + qi, qsol)
            t_air += hs * d_air
            t_mass += hs * d_mass
            qs_sum += q_supply
            ql_sum += q_loss
        cols["qs"][k], cols["ql"][k] = qs_sum / subs, ql_sum / subs
    t_element = _lag(cols["air"], dt, zone.sensor_lag_s, cols["air"][0])
    columns = {
        "t_s": t,
        "t_supply_degc": sensor_reading(t_sup, zone.other_noise_k * noise[0], zone.resolution_k),
        "m_supply_kg_s": m_sup * (1.0 + zone.flow_noise * noise[1]),
        "t_out_degc": sensor_reading(t_oa, zone.other_noise_k * noise[2], zone.resolution_k),
        "t_room_degc": sensor_reading(t_element + drift, zone.room_noise_k * noise[3], zone.resolution_k),
        "t_room_true_degc": cols["air"],
        "t_sensor_true_degc": t_element,
        "t_mass_degc": cols["mass"],
        "t_supply_true_degc": t_sup,
        "m_supply_true_kg_s": m_sup,
        "t_out_true_degc": t_oa,
        "q_supply_w": cols["qs"],
        "q_internal_w": q_int,
        "q_solar_w": q_sol,
        "q_loss_w": cols["ql"],
        "fault_sensor_drift_k": drift,
    }
    meta = {"plant": "room-sensor", "sample_time_s": dt, "seed": int(seed), "start_day_of_year": start_day_of_year,
            "fault": None if flt is None else asdict(flt), "fault_free_twin": bool(fault_free_twin),
            "zone": repr(zone), "weather": repr(weather), "occupancy": repr(occupancy),
            "final_state": {"t_room_degc": t_air, "t_mass_degc": t_mass}}
    return PlantRecord(columns, ROOM_SENSOR_MEASURED, meta)
