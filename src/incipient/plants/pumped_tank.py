"""A pumped storage tank: a variable-speed centrifugal pump fills it from a sump, consumers draw from it
through a valve; fault: impeller wear, a fraction of the pump's flow lost, growing from an onset day.

Mass balance of the water (constant density; volumes in m^3, flows in m^3/s, Euler at ``substep_s``)::

    A dh/dt = q_pump - q_out - q_spill
    q_out   = d(t) C_v sqrt(h)                              (Torricelli through the consumers' valve)
    q_pump  = (1 - w(t)) sqrt(max(s^2 H_0 - (z_s + h), 0) / (k_p + k_s))

The pump flow is the intersection of the pump curve under the affinity laws, H = s^2 H_0 - k_p q^2 at
speed ratio s, with the system curve H = z_s + h + k_s q^2 (static lift to the tank bottom, the level
itself, pipe friction); wear scales the delivered flow by (1 - w) (worn impeller and wear-ring leakage,
modelled as the fraction of flow lost at the operating point).  Above the tank's height the excess
leaves by the overflow, q_spill.

Operation: the pump speed follows the operator's daily programme (higher by day, when the demand is),
with random trims held 1-4 h, or (``control="level"``) a PI level controller on the level sensor every
minute; the consumers' valve d(t) follows a residential double-peaked day (07:00 and 19:00) with a
random daily scale and 10-minute fluctuations.
"""

import math
from dataclasses import asdict, dataclass

import numpy as np

from .._validate import in_range, non_negative, positive
from ..units import DAY_S, HOUR_S, MINUTE_S
from .validation import GrowingFault, PlantRecord, ar1, choose_fault, grid, held_trims, random_streams

__all__ = ["PumpedTank", "PumpWearFault", "simulate_pumped_tank", "pump_flow", "PUMPED_TANK_MEASURED",
           "GRAVITY_M_S2"]

GRAVITY_M_S2 = 9.81
PUMPED_TANK_MEASURED = ("t_s", "pump_speed", "demand_valve", "level_m")


def pump_flow(speed, level_m, shutoff_head_m, static_lift_m, k_total_s2_m5):
    """Flow (m^3/s) of a healthy pump at ``speed`` (ratio to nominal) into the tank at ``level_m``: the
    intersection of s^2 H_0 - k_p q^2 with z_s + h + k_s q^2 (``k_total`` = k_p + k_s), 0 when the pump
    cannot lift to the level."""
    head = speed * speed * shutoff_head_m - static_lift_m - level_m
    return math.sqrt(head / k_total_s2_m5) if head > 0.0 else 0.0


@dataclass(frozen=True)
class PumpWearFault(GrowingFault):
    """Impeller wear: the fraction of the pump's flow lost, ``rate_per_day`` x (days since ``onset_day``).
    Default 0.004/day from day 3: 10 % after 28 days, 23 % after 60."""

    onset_day: float = 3.0
    rate_per_day: float = 0.004

    def __post_init__(self):
        super().__post_init__()
        non_negative("rate_per_day", self.rate_per_day)

    def wear(self, t_s):
        return self.share_below_one(self.value(t_s), "pump wear", "the flow")


@dataclass(frozen=True)
class PumpedTank:
    """Parameters (a small water-supply break tank; values chosen for a 20-min time constant).

    - tank: ``area_m2`` 3.0 (about 2 m across), ``height_m`` 4.0;
    - consumers' valve: ``c_v_m2_5_s`` = C_d A_o sqrt(2 g) = 0.0071 m^2.5/s, 10 l/s fully open at 2 m;
    - pump: shut-off head ``shutoff_head_m`` 20 m at nominal speed, static lift ``static_lift_m`` 1 m,
      ``k_total_s2_m5`` 1.18e5 s^2/m^5 (pump slope plus pipe friction): 12 l/s at full speed into 2 m;
    - operator programme: speed 0.53 at night, 0.62 from 06:00 to 22:00, trims uniform +/-0.04;
    - level PI (``control="level"``): 0.5 per m, 20 min, set point 2.0 m;
    - sensors: level noise 5 mm at 1 mm resolution; the speed and valve signals are the controller's.

    Linearised time constant 2 A h / q_out ~ 2 x 3 x 2 / 0.008 s ~ 25 min at mid level.
    """

    area_m2: float = 3.0
    height_m: float = 4.0
    c_v_m2_5_s: float = 0.0071
    shutoff_head_m: float = 20.0
    static_lift_m: float = 1.0
    k_total_s2_m5: float = 1.18e5
    night_speed: float = 0.53
    day_speed: float = 0.62
    trim: float = 0.04
    demand_base: float = 0.45
    demand_peak: float = 0.45
    level_set_m: float = 2.0
    kp_per_m: float = 0.5
    ti_s: float = 1200.0
    level_noise_m: float = 0.005
    resolution_m: float = 0.001
    substep_s: float = 10.0

    def __post_init__(self):
        for name in ("area_m2", "height_m", "c_v_m2_5_s", "shutoff_head_m", "k_total_s2_m5", "kp_per_m", "ti_s",
                     "substep_s"):
            positive(name, getattr(self, name))
        non_negative("static_lift_m", self.static_lift_m)
        in_range("night_speed", self.night_speed, 0.0, 1.0)
        in_range("day_speed", self.day_speed, 0.0, 1.0)
        in_range("demand_base", self.demand_base, 0.0, 1.0)
        in_range("demand_peak", self.demand_peak, 0.0, 1.0 - self.demand_base)
        in_range("level_set_m", self.level_set_m, 0.0, self.height_m)


def _demand(t, tank, rng):
    """Consumers' valve opening in [0, 1]: base + peak x (morning and evening Gaussians) x daily scale, plus
    an AR(1) fluctuation (10-min correlation) drawn per minute."""
    h = (t % DAY_S) / HOUR_S
    n_days = int(t[-1] // DAY_S) + 2
    scale = 0.7 + 0.6 * rng.random(n_days)
    profile = np.exp(-0.5 * ((h - 7.5) / 1.2) ** 2) + 0.8 * np.exp(-0.5 * ((h - 19.0) / 1.8) ** 2)
    fluct = ar1(t.size, math.exp(-MINUTE_S / 600.0), 0.05, rng)
    return np.clip(tank.demand_base * (0.8 + 0.2 * scale[(t // DAY_S).astype(int)]) +
                   tank.demand_peak * scale[(t // DAY_S).astype(int)] * profile + fluct, 0.05, 1.0)


def _programme(t, tank, rng):
    """The operator's open-loop pump speed: night or day speed plus a trim held 1-4 h (uniform draws)."""
    h = (t % DAY_S) / HOUR_S
    base = np.where((h >= 6.0) & (h < 22.0), tank.day_speed, tank.night_speed)
    return np.clip(base + held_trims(t, tank.trim, rng), 0.0, 1.0)


def simulate_pumped_tank(days, fault=True, seed=0, fault_free_twin=False, tank=PumpedTank(), control="open-loop",
                         initial_level_m=2.0):
    """Simulate the pumped tank for ``days`` at a 60 s sample time.

    Parameters
    ----------
    fault : True, None or PumpWearFault
    control : "open-loop" or "level"
        The operator's speed programme, or a PI level controller at ``tank.level_set_m``.

    Returns
    -------
    PlantRecord
        Measured: ``t_s``, ``pump_speed`` (0-1), ``demand_valve`` (0-1), ``level_m`` (sensor).  Truth:
        ``fault_pump_wear`` (fraction of flow lost), ``fault_pump_flow_loss_m3_s`` (the additive
        equivalent, w q_healthy, minute mean), ``fault_pump_speed_equivalent`` (the speed reduction that
        would lose the same flow at the same level: an actuator-equivalent fault in the speed's units).
        States: ``level_true_m``, minute means of ``q_pump_m3_s``, ``q_out_m3_s``, ``q_spill_m3_s``.
        Row k holds the level at t_k and the speed and valve held over [t_k, t_k + 60 s).
    """
    if not isinstance(tank, PumpedTank):
        raise TypeError(f"tank must be a PumpedTank, got {type(tank).__name__}")
    if control not in ("open-loop", "level"):
        raise ValueError(f"control must be 'open-loop' or 'level', got {control!r}")
    flt = choose_fault(fault, fault_free_twin, PumpWearFault)
    in_range("initial_level_m", initial_level_m, 0.0, tank.height_m)
    dt = MINUTE_S
    n, t = grid(days, dt)
    rng = random_streams(seed)
    demand = _demand(t, tank, rng["occupancy"])
    programme = _programme(t, tank, rng["operation"])
    noise = tank.level_noise_m * rng["noise"].standard_normal(n)
    wear = flt.wear(t) if flt is not None else np.zeros(n)
    subs = int(round(dt / tank.substep_s))
    hs = dt / subs
    h0, z, kt, a, cv, hmax = tank.shutoff_head_m, tank.static_lift_m, tank.k_total_s2_m5, tank.area_m2, tank.c_v_m2_5_s, tank.height_m
    cols = {k: np.empty(n) for k in ("s", "h", "meas", "qp", "qo", "qs", "loss", "seq")}
    level = float(initial_level_m)
    integral = (programme[0] / tank.kp_per_m) * tank.ti_s  # bumpless start at the programme's speed
    for k in range(n):
        y = level + noise[k]
        if tank.resolution_m > 0:
            y = round(y / tank.resolution_m) * tank.resolution_m
        if control == "level":
            e = tank.level_set_m - y
            u_try = tank.kp_per_m * (e + (integral + e * dt) / tank.ti_s)
            if 0.0 <= u_try <= 1.0 or (u_try > 1.0 and e < 0.0) or (u_try < 0.0 and e > 0.0):
                integral += e * dt
            s = min(max(tank.kp_per_m * (e + integral / tank.ti_s), 0.0), 1.0)
        else:
            s = programme[k]
        cols["s"][k], cols["h"][k], cols["meas"][k] = s, level, y
        w, d = wear[k], demand[k]
        qp_sum = qo_sum = qs_sum = loss_sum = 0.0
        for _ in range(subs):
            q_healthy = pump_flow(s, level, h0, z, kt)
            q_pump = (1.0 - w) * q_healthy
            q_out = d * cv * math.sqrt(max(level, 0.0))
            q_spill = 0.0
            level_next = level + hs * (q_pump - q_out) / a
            if level_next > hmax:  # the overflow takes what the tank cannot hold
                q_spill = (level_next - hmax) * a / hs
                level_next = hmax
            level = max(level_next, 0.0)
            qp_sum += q_pump
            qo_sum += q_out
            qs_sum += q_spill
            loss_sum += w * q_healthy
        cols["qp"][k], cols["qo"][k], cols["qs"][k], cols["loss"][k] = (qp_sum / subs, qo_sum / subs, qs_sum / subs,
                                                                       loss_sum / subs)
        # the speed s_eq < s a healthy pump would need for the worn pump's flow at this level:
        # s_eq^2 H_0 = z + h + k q^2 with q = (1 - w) q_healthy(s, h)
        h_k = cols["h"][k]
        q_w = (1.0 - w) * pump_flow(s, h_k, h0, z, kt)
        cols["seq"][k] = s - math.sqrt((z + h_k + kt * q_w * q_w) / h0) if q_w > 0.0 and w > 0.0 else 0.0
    columns = {
        "t_s": t,
        "pump_speed": cols["s"],
        "demand_valve": demand,
        "level_m": cols["meas"],
        "level_true_m": cols["h"],
        "q_pump_m3_s": cols["qp"],
        "q_out_m3_s": cols["qo"],
        "q_spill_m3_s": cols["qs"],
        "fault_pump_wear": wear,
        "fault_pump_flow_loss_m3_s": cols["loss"],
        "fault_pump_speed_equivalent": cols["seq"],
    }
    meta = {"plant": "pumped-tank", "sample_time_s": dt, "seed": int(seed), "control": control,
            "fault": None if flt is None else asdict(flt), "fault_free_twin": bool(fault_free_twin),
            "tank": repr(tank), "final_state": {"level_m": level}}
    return PlantRecord(columns, PUMPED_TANK_MEASURED, meta)
