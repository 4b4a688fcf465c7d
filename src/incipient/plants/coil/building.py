"""The cooling-coil subsystem in building operation: a scenario composed over
:class:`~incipient.plants.coil.subsystem.CoolingCoilSubsystem` (which it does not change), logged as a
building-automation system logs it.

What the scenario adds around the simulator (all in ``docs/validation-plants.md``):

- **occupancy schedule**: the supply fan runs on weekdays from 06:00 to 19:00 (two hours of pre-cooling
  before the 08:00-18:00 occupancy); out of hours the log shows the fan off, zero commanded air flow and
  the valve shut;
- **air-flow reset**: a VAV fan whose flow follows the zone load (people, solar gain, outdoor
  temperature, a 30-min lag and a random part) between 45 and 100 % of nominal;
- **economiser**: differential dry-bulb with a 21 degC high limit: while the outdoor air is cooler than
  the return air, the dampers mix outdoor air to reach the set point less a 0.5 K split-range dead band,
  so in cool hours the cooling valve stays shut; otherwise minimum outdoor air (20 %);
- **supply-air set point**: 12.8 degC (55 degF) when the damped outdoor temperature is above 14 degC,
  reset linearly to 15.6 degC at 8 degC and below (an outdoor-air reset in the style of ASHRAE
  Guideline 36, shifted to a temperate climate: in summer it holds 12.8 degC most of the time);
- **seasonal inlet conditions**: the mixed air from :class:`~incipient.plants.validation.Weather`
  outdoor air (dew point a few kelvin below the daily mean) and 23.5 degC / 50 % return air;
- **1-minute trend log**: the simulator runs at 10 s (2 s inside); the log samples every sixth row (a
  trend log samples, it does not average), adds sensor noise and rounds temperatures to 0.1 K.

With the fan off the simulator still runs, at its minimum flow (30 %) with the set point at 30 degC and
return air at the inlet, so that the valve is shut and the coil drifts to the air temperature as a
stopped unit does; the log then records the fan off, zero flow and the valve command of 0.
"""

from dataclasses import dataclass

import numpy as np

from ..._validate import in_range, non_negative, positive
from ...faults import Ramp
from ...units import DAY_S, HOUR_S, MINUTE_S
from ..validation import (Occupancy, PlantRecord, Weather, ar1, first_order_lag, grid, random_streams,
                          sensor_reading)
from .faults import ActuatorFault, CoilFaults, FoulingFault
from .inlet import InletConditions
from .psychrometrics import humidity_ratio, relative_humidity
from .schedule import AirFlowSchedule, SetPointSchedule
from .subsystem import CoolingCoilSubsystem

__all__ = ["BuildingOperation", "simulate_coil_building", "COIL_BUILDING_MEASURED", "BUILDING_FAULTS",
           "building_faults"]

COIL_BUILDING_MEASURED = ("t_s", "t_ao_degc", "t_aod_degc", "u_v", "m_air_desired_kg_s", "fan_on", "t_ai_degc",
                          "rh_ai_pct", "t_oa_degc", "t_cws_degc", "oa_fraction")

#: named faults of the scenario (see :func:`building_faults`)
BUILDING_FAULTS = ("none", "fouling", "valve-leak", "valve-stuck")


def building_faults(name, onset_day=5.0, rate_per_day=None, stuck_at=0.3):
    """The :class:`CoilFaults` of a named scenario fault, growing from ``onset_day``:

    - ``"fouling"``: air-side fouling, the air flow reduced by ``rate_per_day`` (default 0.005: 12 %
      after 28 days, 28 % after 60; a filter or coil face loading 150 x faster than the paper's 12 %/year,
      compressed so that a 1-2 month run holds it) with a 10 % heat-transfer loss at 12 %;
    - ``"valve-leak"``: the valve passes more than commanded, an offset of ``rate_per_day`` of travel
      (default 0.003: 0.07 after 28 days, 0.17 after 60) - a worn seat or a slipping linkage;
    - ``"valve-stuck"``: stuck at ``stuck_at`` from ``onset_day``;
    - ``"none"``.
    """
    start = non_negative("onset_day", onset_day) * DAY_S
    if name == "none":
        return CoilFaults()
    if name == "fouling":
        rate = 0.005 if rate_per_day is None else rate_per_day
        return CoilFaults(fouling=FoulingFault(Ramp(rate / DAY_S, start), ua_loss_at_reference=0.10))
    if name == "valve-leak":
        rate = 0.003 if rate_per_day is None else rate_per_day
        return CoilFaults(actuator=ActuatorFault(offset=Ramp(rate / DAY_S, start)))
    if name == "valve-stuck":
        return CoilFaults(actuator=ActuatorFault(stuck_at=stuck_at, start_s=start))
    raise ValueError(f"unknown building fault {name!r}; known: {', '.join(BUILDING_FAULTS)}")


@dataclass(frozen=True)
class BuildingOperation:
    """The building's side of the scenario: schedule, economiser, reset, return air and the trend log.

    ``fan_hours``: weekday fan operation; ``set_point_degc`` / ``reset_degc`` / ``reset_oa_degc``: the
    supply-air set point and its outdoor reset (12.8 degC above 14 degC outdoors, 15.6 degC at 8 degC);
    ``min_oa``: minimum outdoor-air fraction; ``high_limit_degc``: economiser high limit;
    ``dead_band_k``: economiser target below the set point; ``t_ra_degc`` / ``rh_ra_pct``: return air;
    ``t_cws_degc``: chilled-water supply while the plant runs (pulled down with a 20-min lag after the
    start; it warms toward ``t_cws_off_degc`` with a 2-hour lag when the fan is off); noise: supply-air sensor 0.05 K, mixed-air 0.2 K (stratified),
    outdoor 0.2 K, water 0.1 K, humidity 2 %RH; ``resolution_k``: 0.1 K, humidity at 0.5 %RH.
    """

    fan_hours: tuple = (6.0, 19.0)
    set_point_degc: float = 12.8
    reset_degc: float = 15.6
    reset_oa_degc: tuple = (8.0, 14.0)
    min_oa: float = 0.2
    high_limit_degc: float = 21.0
    dead_band_k: float = 0.5
    t_ra_degc: float = 23.5
    rh_ra_pct: float = 50.0
    t_cws_degc: float = 6.7
    t_cws_off_degc: float = 14.0
    flow_range: tuple = (0.45, 1.0)
    supply_noise_k: float = 0.05
    mixed_noise_k: float = 0.2
    other_noise_k: float = 0.2
    rh_noise_pct: float = 2.0
    resolution_k: float = 0.1
    dew_point_depression_k: float = 4.0

    def __post_init__(self):
        in_range("set_point_degc", self.set_point_degc, 12.0, 30.0)
        in_range("reset_degc", self.reset_degc, self.set_point_degc, 30.0)
        in_range("min_oa", self.min_oa, 0.0, 1.0)
        lo, hi = self.flow_range
        in_range("flow_range[0]", lo, 0.3, 1.2)
        in_range("flow_range[1]", hi, lo, 1.2)
        non_negative("dead_band_k", self.dead_band_k)
        for name in ("supply_noise_k", "mixed_noise_k", "other_noise_k", "rh_noise_pct", "resolution_k"):
            non_negative(name, getattr(self, name))
        positive("t_ra_degc", self.t_ra_degc)


def _operation(t, op, weather, occupancy, start_day_of_year, rng):
    """Boundary conditions on the 10 s grid ``t``: dict of fan_on, set point (log and simulator), air-flow
    fraction, mixed air (T, RH), outdoor air, OA fraction, chilled water."""
    dt = t[1] - t[0]
    t_oa, ghi, _ = weather.draw(t, start_day_of_year, rng["weather"])
    people = occupancy.draw(t, rng["occupancy"])
    fan = occupancy.scheduled(t, lead_h=occupancy.start_h - op.fan_hours[0], lag_h=op.fan_hours[1] - occupancy.end_h)
    t_oa_damped = first_order_lag(t_oa, np.exp(-dt / (3 * HOUR_S)), t_oa[0])
    lo, hi = op.reset_oa_degc
    frac = np.clip((t_oa_damped - lo) / (hi - lo), 0.0, 1.0)
    sp_log = op.reset_degc + (op.set_point_degc - op.reset_degc) * frac
    sp_sim = np.where(fan, sp_log, 30.0)
    # zone load (fraction of design) -> VAV flow, through the zones' 30-min response and a random part
    load = 0.35 * people + 0.35 * np.clip(ghi / 800.0, 0.0, 1.0) + 0.3 * np.clip((t_oa - 12.0) / 18.0, 0.0, 1.0)
    wobble = 0.04 * np.interp(t, t[::90], ar1(t[::90].size, np.exp(-90 * dt / (20 * MINUTE_S)), 1.0, rng["operation"]))
    flo, fhi = op.flow_range
    flow = np.clip(flo + (fhi - flo) * first_order_lag(load, np.exp(-dt / (30 * MINUTE_S)), load[0]) + wobble, flo, fhi)
    flow_sim = np.where(fan, flow, 0.3)
    # outdoor humidity: dew point a few kelvin under the damped outdoor temperature, never above it
    t_dp = np.minimum(t_oa_damped - op.dew_point_depression_k, t_oa - 0.5)
    w_oa = humidity_ratio(np.clip(t_oa, -10.0, 60.0), np.clip(100.0 * _rh_of_dew(t_oa, t_dp), 1.0, 100.0))
    w_ra = float(humidity_ratio(op.t_ra_degc, op.rh_ra_pct))
    # differential dry-bulb economiser with high limit, mixing to the set point less the dead band
    econ = (t_oa < op.t_ra_degc - 1.0) & (t_oa < op.high_limit_degc)
    target = sp_log - op.dead_band_k
    with np.errstate(divide="ignore", invalid="ignore"):
        x_mix = np.where(econ, np.clip((op.t_ra_degc - target) / (op.t_ra_degc - t_oa), op.min_oa, 1.0), op.min_oa)
    x_oa = np.where(fan, x_mix, 0.0)
    t_mix = x_oa * t_oa + (1.0 - x_oa) * op.t_ra_degc
    w_mix = x_oa * w_oa + (1.0 - x_oa) * w_ra
    rh_mix = np.clip(relative_humidity(t_mix, w_mix), 1.0, 100.0)
    # the chilled-water plant pulls the loop down within ~20 min of the start and lets it warm slowly
    a_cws = np.where(fan, np.exp(-dt / (20 * MINUTE_S)), np.exp(-dt / (2 * HOUR_S)))
    goal = np.where(fan, op.t_cws_degc, op.t_cws_off_degc)
    t_cws = first_order_lag(goal, a_cws, op.t_cws_degc)
    t_cws = np.minimum(t_cws, t_mix - 1.0)
    return {"fan": fan, "sp_log": sp_log, "sp_sim": sp_sim, "flow": np.where(fan, flow, 0.0), "flow_sim": flow_sim,
            "t_oa": t_oa, "t_mix": t_mix, "rh_mix": rh_mix, "w_mix": w_mix, "x_oa": x_oa, "t_cws": t_cws}


def _rh_of_dew(t, t_dp):
    """Relative humidity (fraction) of air at ``t`` with dew point ``t_dp`` (Magnus formula, Alduchov &
    Eskridge 1996 coefficients)."""
    b, c = 17.625, 243.04
    return np.exp(b * t_dp / (c + t_dp) - b * t / (c + t))


class _Series:
    """A boundary condition given on the simulator's grid, as the callable of time InletConditions takes
    (linear interpolation; the simulator asks for it at the grid's times and at t = 0)."""

    def __init__(self, t, v):
        self.t, self.v = t, v

    def __call__(self, t_s):
        return np.interp(t_s, self.t, self.v)

    def __repr__(self):
        return f"<series of {self.v.size} values>"


def simulate_coil_building(days, fault="fouling", seed=0, fault_free_twin=False, design="D1",
                           operation=BuildingOperation(), weather=Weather(), occupancy=Occupancy(),
                           start_day_of_year=182, onset_day=5.0, rate_per_day=None):
    """Simulate the coil in building operation for ``days`` and return the 1-minute trend log.

    Parameters
    ----------
    fault : str or CoilFaults
        A name of :data:`BUILDING_FAULTS` (grown from ``onset_day`` at ``rate_per_day``, see
        :func:`building_faults`) or explicit :class:`CoilFaults`.
    fault_free_twin : bool
        The same run (seed, weather, occupancy, noise) without the fault.
    start_day_of_year : int
        Day of year of t = 0 (default 182, 1 July: cooling season with cool nights and mornings).

    Returns
    -------
    PlantRecord
        One row a minute, ``t_s`` = 60, 120, ... s (the simulator's rows at the end of each 10 s step,
        every sixth).  Measured: ``t_ao_degc`` (supply air after the coil, noise, 0.1 K), ``t_aod_degc``
        (the BAS set point), ``u_v`` (valve command 0-10 V, 0 with the fan off), ``m_air_desired_kg_s``
        (commanded air flow, 0 with the fan off), ``fan_on`` (1/0), ``t_ai_degc`` (mixed air),
        ``rh_ai_pct``, ``t_oa_degc``, ``t_cws_degc``, ``oa_fraction`` (damper command).  Truth:
        ``fault_air_flow_reduction`` (fraction), ``fault_air_flow_reduction_kg_s`` (the flow lost from
        the logged command, 0 with the fan off), ``fault_actuator_offset`` (fraction of travel),
        ``fault_valve_offset_v`` (the same in volts of ``u_v``), ``fault_valve_stuck`` (1 while stuck).
        States: ``t_ao_true_degc``, ``valve_position``, ``m_air_kg_s``, ``m_water_kg_s``, ``q_coil_w``,
        ``coil_wet``, ``t_aod_sim_degc`` (the simulator's set point: 30 with the fan off).
    """
    sim_step = 10.0
    n_sim, _ = grid(days, sim_step)
    n, _ = grid(days, MINUTE_S)
    if isinstance(fault, CoilFaults):
        faults = fault
    else:
        faults = building_faults("none" if fault is None else fault, onset_day, rate_per_day)
    if fault_free_twin:
        faults = CoilFaults()
    rng = random_streams(seed)
    t = sim_step * np.arange(1, n_sim + 1)  # the simulator's record times
    grid_t = np.r_[0.0, t]
    b = _operation(grid_t, operation, weather, occupancy, start_day_of_year, rng)
    inlet = InletConditions(t_ai_degc=_Series(grid_t, np.where(b["fan"], b["t_mix"], operation.t_ra_degc)),
                            rh_ai_pct=_Series(grid_t, np.where(b["fan"], b["rh_mix"], operation.rh_ra_pct)),
                            t_cws_degc=_Series(grid_t, b["t_cws"]))
    sub = CoolingCoilSubsystem(design, inlet=inlet, output_step_s=sim_step, internal_step_s=2.0)
    rec = sub.simulate(days * DAY_S, SetPointSchedule(values=tuple(b["sp_sim"][1:])), faults, seed=int(seed),
                       air_flow=AirFlowSchedule(values=tuple(b["flow_sim"][1:])))
    pick = np.arange(5, n_sim, 6)  # t = 60, 120, ...
    c = {k: np.asarray(v)[pick] for k, v in rec.columns.items()}
    bb = {k: v[1:][pick] for k, v in b.items()}
    fan = bb["fan"]
    noise = rng["noise"].standard_normal((5, n))
    op = operation
    m_nom = sub.design.coil.m_air_nom_kg_s
    m_cmd_log = m_nom * bb["flow"]
    u_log = np.where(fan, c["u_v"], 0.0)
    stuck = np.zeros(n)
    if faults.actuator is not None and faults.actuator.stuck_at is not None:
        stuck = (c["t_s"] >= faults.actuator.start_s).astype(float)
    columns = {
        "t_s": c["t_s"],
        "t_ao_degc": sensor_reading(c["t_ao_degc"], op.supply_noise_k * noise[0], op.resolution_k),
        "t_aod_degc": np.round(bb["sp_log"], 1),
        "u_v": u_log,
        "m_air_desired_kg_s": m_cmd_log,
        "fan_on": fan.astype(float),
        "t_ai_degc": sensor_reading(c["t_ai_degc"], op.mixed_noise_k * noise[1], op.resolution_k),
        "rh_ai_pct": sensor_reading(relative_humidity(c["t_ai_degc"], c["w_ai_kg_kg"]),
                                    op.rh_noise_pct * noise[2], 0.5),
        "t_oa_degc": sensor_reading(bb["t_oa"], op.other_noise_k * noise[3], op.resolution_k),
        "t_cws_degc": sensor_reading(c["t_cws_degc"], 0.5 * op.other_noise_k * noise[4], op.resolution_k),
        "oa_fraction": bb["x_oa"],
        "t_ao_true_degc": c["t_ao_true_degc"],
        "valve_position": c["valve_position"],
        "m_air_kg_s": c["m_air_kg_s"],
        "m_water_kg_s": c["m_water_kg_s"],
        "q_coil_w": c["q_coil_w"],
        "coil_wet": c["coil_wet"].astype(float),
        "t_aod_sim_degc": c["t_aod_degc"],
        "fault_air_flow_reduction": c["fault_air_flow_reduction"],
        "fault_air_flow_reduction_kg_s": m_cmd_log * c["fault_air_flow_reduction"],
        "fault_actuator_offset": c["fault_actuator_offset"],
        "fault_valve_offset_v": 10.0 * c["fault_actuator_offset"],
        "fault_valve_stuck": stuck,
    }
    meta = {"plant": "coil-building", "sample_time_s": MINUTE_S, "simulator_step_s": sim_step, "seed": int(seed),
            "design": sub.design.name, "start_day_of_year": start_day_of_year, "faults": faults.describe(),
            "fault_free_twin": bool(fault_free_twin), "operation": repr(operation), "weather": repr(weather),
            "occupancy": repr(occupancy)}
    return PlantRecord(columns, COIL_BUILDING_MEASURED, meta)
