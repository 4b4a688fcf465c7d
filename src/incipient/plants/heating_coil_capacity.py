"""An air-handling unit's hot-water heating coil whose valve loses a share of its flow capacity (a clogging
strainer, scale in the valve seat, a failing pressure-independent cartridge), under a load that swings
daily.

The fault is a gain, not an offset: the water flow is m_w = (1 - f) u m_w,max for the valve command u
(a pressure-independent valve, linear in its command), so the command a healthy valve would need for the
same flow is u (1 - f).  Its additive equivalent, the command lost f u, moves with the load: a constant
capacity loss shows as a daily wave in command units.

Energy balance of the coil (air side lumped; temperatures in degC, flows in kg/s)::

    Q     = eps(NTU, C_r) C_min (T_ws - T_ma),     C_a = m_a c_a,  C_w = m_w c_w,  NTU = UA / C_min
    tau dT_sa/dt = T_ma + Q / C_a - T_sa             (the coil's and sensor's thermal lag)

stepped exactly over each minute (the inputs are held over it, and Q does not depend on T_sa).
with the counterflow effectiveness eps = (1 - exp(-NTU (1 - C_r))) / (1 - C_r exp(-NTU (1 - C_r)))
(NTU / (1 + NTU) at C_r = 1).  The mixed air T_ma blends outdoor air (:class:`~.validation.Weather`) with
return air at 21 degC at the minimum outdoor-air fraction; the supply water comes from a boiler at a fixed
temperature.

Operation (drawn up front from the run's streams): the fan runs all day, the air flow follows the
occupancy (night 0.5 kg/s, occupied up to 1.2 kg/s with the day's attendance); the valve command is the
building-management system's feed-forward schedule, the heat the supply set point needs over the coil's
design capacity, plus a trim held 1 to 4 hours (an operator's or a supervisory reset), so it swings
daily between about 0.15 and 0.9 of travel.  The supply set point is 20 degC occupied, 16 degC otherwise.
"""

import math
from dataclasses import asdict, dataclass

import numpy as np

from .._validate import in_range, non_negative, positive
from ..units import MINUTE_S
from .validation import (GrowingFault, Occupancy, PlantRecord, Weather, choose_fault, grid, held_trims,
                         random_streams, sensor_reading)

__all__ = ["HeatingCoil", "CapacityLossFault", "simulate_heating_coil_capacity", "coil_effectiveness",
           "HEATING_COIL_MEASURED", "C_AIR_J_KG_K", "C_WATER_J_KG_K"]

#: specific heat of air and of water, J/(kg K)
C_AIR_J_KG_K = 1006.0
C_WATER_J_KG_K = 4186.0

HEATING_COIL_MEASURED = ("t_s", "valve_command", "m_air_kg_s", "t_mixed_degc", "t_supply_degc")


def coil_effectiveness(ntu, c_ratio):
    """Counterflow heat-exchanger effectiveness for ``ntu`` and C_min / C_max = ``c_ratio`` (in [0, 1])."""
    if ntu <= 0.0:
        return 0.0
    if abs(1.0 - c_ratio) < 1e-9:
        return ntu / (1.0 + ntu)
    x = math.exp(-ntu * (1.0 - c_ratio))
    return (1.0 - x) / (1.0 - c_ratio * x)


@dataclass(frozen=True)
class CapacityLossFault(GrowingFault):
    """The share of the valve's flow capacity lost, ``rate_per_day`` x (days since ``onset_day``), held at
    ``hold_at`` once it gets there (None: it keeps growing).  Default 0.005/day from day 5: 11.5 % after
    28 days, 18.5 % after 42.  A step of size s at day d: ``CapacityLossFault(d, 1e3, s)``."""

    onset_day: float = 5.0
    rate_per_day: float = 0.005
    hold_at: float | None = None

    def __post_init__(self):
        super().__post_init__()
        non_negative("rate_per_day", self.rate_per_day)
        if self.hold_at is not None:
            in_range("hold_at", self.hold_at, 0.0, 1.0)

    def loss(self, t_s):
        """The share of flow capacity lost at ``t_s`` (checked below 1)."""
        f = self.value(t_s)
        if self.hold_at is not None:
            f = np.minimum(f, self.hold_at)
        return self.share_below_one(f, "the capacity loss", "the flow capacity")


@dataclass(frozen=True)
class HeatingCoil:
    """Parameters of a heating coil in a 1.2 kg/s (3600 m^3/h) air-handling unit.

    - coil: ``ua_w_k`` 1500 W/K; water at ``t_water_degc`` 60 degC, ``m_water_max_kg_s`` 0.15 kg/s
      through the fully open valve (about 15 kW into 10 degC air at full air flow);
    - air: night ``m_air_min_kg_s`` 0.5, occupied up to ``m_air_max_kg_s`` 1.2 with the attendance;
      mixed air at the outdoor-air fraction ``oa_fraction`` 0.4 with return air at 21 degC;
    - thermal lag of coil fins and sensor ``tau_s`` 90 s;
    - feed-forward command: the set point's heat over ``design_w_per_k`` x (T_ws - T_ma), plus a trim
      uniform +-``trim`` held 1-4 h;
    - supply sensor: noise 0.05 K at 0.1 K resolution; the mixed-air sensor 0.1 K at 0.1 K.
    """

    ua_w_k: float = 1500.0
    t_water_degc: float = 60.0
    m_water_max_kg_s: float = 0.12
    m_air_min_kg_s: float = 0.5
    m_air_max_kg_s: float = 1.2
    oa_fraction: float = 0.6
    t_return_degc: float = 21.0
    tau_s: float = 90.0
    t_set_occupied_degc: float = 22.0
    t_set_unoccupied_degc: float = 18.0
    design_w_per_k: float = 430.0
    trim: float = 0.12
    supply_noise_k: float = 0.05
    mixed_noise_k: float = 0.1
    resolution_k: float = 0.1

    def __post_init__(self):
        for name in ("ua_w_k", "m_water_max_kg_s", "m_air_min_kg_s", "tau_s", "design_w_per_k"):
            positive(name, getattr(self, name))
        in_range("m_air_max_kg_s", self.m_air_max_kg_s, self.m_air_min_kg_s, 10.0)
        in_range("oa_fraction", self.oa_fraction, 0.0, 1.0)
        in_range("trim", self.trim, 0.0, 0.5)
        for name in ("supply_noise_k", "mixed_noise_k", "resolution_k"):
            non_negative(name, getattr(self, name))


def simulate_heating_coil_capacity(days, fault=True, seed=0, fault_free_twin=False, coil=HeatingCoil(),
                                   weather=Weather(), occupancy=Occupancy(start_h=7.0, end_h=19.0),
                                   start_day_of_year=15):
    """Simulate the heating coil for ``days`` at a 60 s sample time (winter by default: mid January).

    Parameters
    ----------
    fault : True, None or CapacityLossFault
    seed : int
        Seeds weather, occupancy, the command's trims and sensor noise.
    fault_free_twin : bool
        Run without the fault (same seed: the same weather, air flow, commands and noise).

    Returns
    -------
    PlantRecord
        Measured: ``t_s``, ``valve_command`` (0-1), ``m_air_kg_s``, ``t_mixed_degc``, ``t_supply_degc``
        (sensors).  Truth: ``fault_capacity_loss`` (the share of flow capacity lost, f) and
        ``fault_command_equivalent`` (its additive equivalent f u in command units, the offset fault that
        would lose the same flow).  States: ``t_supply_true_degc``, minute means of ``q_coil_w`` and
        ``m_water_kg_s``.  Row k holds the supply temperature at t_k and the command, air flow and mixed
        air held over [t_k, t_k + 60 s).
    """
    if not isinstance(coil, HeatingCoil):
        raise TypeError(f"coil must be a HeatingCoil, got {type(coil).__name__}")
    flt = choose_fault(fault, fault_free_twin, CapacityLossFault)
    dt = MINUTE_S
    n, t = grid(days, dt)
    rng = random_streams(seed)
    t_oa, _, _ = weather.draw(t, start_day_of_year, rng["weather"])
    occ = occupancy.draw(t, rng["occupancy"])
    trims = held_trims(t, coil.trim, rng["operation"])
    noise = rng["noise"].standard_normal((2, n))
    loss = flt.loss(t) if flt is not None else np.zeros(n)
    m_air = np.where(occ > 0.0, coil.m_air_min_kg_s + (coil.m_air_max_kg_s - coil.m_air_min_kg_s) * occ,
                     coil.m_air_min_kg_s)
    t_ma = coil.oa_fraction * t_oa + (1.0 - coil.oa_fraction) * coil.t_return_degc
    t_set = np.where(occupancy.scheduled(t, lead_h=1.0), coil.t_set_occupied_degc, coil.t_set_unoccupied_degc)
    need = m_air * C_AIR_J_KG_K * np.maximum(t_set - t_ma, 0.0) / (coil.design_w_per_k * (coil.t_water_degc - t_ma))
    command = np.clip(need + trims, 0.0, 1.0)
    a = math.exp(-dt / coil.tau_s)
    t_sa = float(t_ma[0])
    true_sa, q_mean, m_w_mean = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        true_sa[k] = t_sa
        m_w = (1.0 - loss[k]) * command[k] * coil.m_water_max_kg_s
        c_a, c_w = m_air[k] * C_AIR_J_KG_K, m_w * C_WATER_J_KG_K
        c_min, c_max = min(c_a, c_w), max(c_a, c_w)
        q = coil_effectiveness(coil.ua_w_k / c_min, c_min / c_max) * c_min * (coil.t_water_degc - t_ma[k]) \
            if c_min > 0.0 else 0.0
        t_sa = a * t_sa + (1.0 - a) * (t_ma[k] + q / c_a)
        q_mean[k], m_w_mean[k] = q, m_w
    columns = {
        "t_s": t,
        "valve_command": command,
        "m_air_kg_s": m_air,
        "t_mixed_degc": sensor_reading(t_ma, coil.mixed_noise_k * noise[1], coil.resolution_k),
        "t_supply_degc": sensor_reading(true_sa, coil.supply_noise_k * noise[0], coil.resolution_k),
        "t_supply_true_degc": true_sa,
        "q_coil_w": q_mean,
        "m_water_kg_s": m_w_mean,
        "fault_capacity_loss": loss,
        "fault_command_equivalent": loss * command,
    }
    meta = {"plant": "heating-coil-capacity", "sample_time_s": dt, "seed": int(seed),
            "fault": None if flt is None else asdict(flt), "fault_free_twin": bool(fault_free_twin),
            "coil": repr(coil), "start_day_of_year": start_day_of_year, "final_state": {"t_supply_degc": t_sa}}
    return PlantRecord(columns, HEATING_COIL_MEASURED, meta)
