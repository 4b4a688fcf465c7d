"""The cooling-coil subsystem of Fig. 7 in closed loop: simulate, with faults and ground truth."""

import logging
from dataclasses import dataclass, field

import numpy as np

from ..._validate import multiple_of, positive
from ...kernels import coil as K
from .coil import CONFIGURATIONS
from .designs import get_design
from .faults import CoilFaults
from .inlet import InletConditions
from .psychrometrics import relative_humidity, saturation_tables
from .record import CoilRecord
from .schedule import AirFlowSchedule, SetPointSchedule

__all__ = ["CoolingCoilSubsystem", "CoilState"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CoilState:
    """Dynamic state: valve position, coil surface temperature, sensor temperature, PI integral, time and
    the wet/dry regime (``values`` laid out as ``incipient.kernels.coil.S_*``)."""

    values: np.ndarray

    @property
    def t_s(self):
        return float(self.values[K.S_T])


@dataclass(frozen=True)
class CoolingCoilSubsystem:
    """Valve + actuator + coil + sensor + PI controller of one design (default D1).

    ``output_step_s`` is the recorded sample time (10 s: the paper's FRM sample time);
    ``internal_step_s`` the integration step inside it (2 s: a fifth of the fastest lag of D1-D9, the
    10 s sensor of D7; lags are integrated exactly for a held input).
    """

    design: object = "D1"
    inlet: InletConditions = field(default_factory=InletConditions)
    output_step_s: float = 10.0
    internal_step_s: float = 2.0

    def __post_init__(self):
        object.__setattr__(self, "design", get_design(self.design))
        if not isinstance(self.inlet, InletConditions):
            raise TypeError(f"inlet must be InletConditions, got {type(self.inlet).__name__}")
        positive("output_step_s", self.output_step_s)
        multiple_of("output_step_s", self.output_step_s, positive("internal_step_s", self.internal_step_s),
                    "internal_step_s")

    @property
    def substeps(self):
        return int(round(self.output_step_s / self.internal_step_s))

    def params(self):
        d = self.design
        c = d.coil
        p = np.empty(K.N_PARAM)
        p[K.P_DT] = self.internal_step_s
        p[K.P_STROKE] = d.actuator.stroke_time_s
        p[K.P_DEAD_BAND] = d.actuator.dead_band
        p[K.P_R] = d.valve.rangeability
        p[K.P_LEAK] = d.valve.leakage
        p[K.P_XLIN] = d.valve.x_linear
        p[K.P_AUTH] = d.valve.authority
        p[K.P_MW_NOM] = c.m_water_nom_kg_s
        p[K.P_MA_NOM] = c.m_air_nom_kg_s
        p[K.P_HA_A] = c.ha_air_nom_w_k
        p[K.P_HA_W] = c.ha_water_nom_w_k
        p[K.P_NA] = c.n_air
        p[K.P_NW] = c.n_water
        p[K.P_RLIN] = c.regularisation_ratio
        p[K.P_TAU_COIL] = c.time_constant_s
        p[K.P_TAU_SENS] = d.sensor.tau_s
        p[K.P_KP] = d.controller.kp_per_k
        p[K.P_TI] = d.controller.ti_s
        p[K.P_CONFIG] = CONFIGURATIONS[c.configuration]
        return p

    def steady_state(self, valve_position, m_air_kg_s=None, t_s=0.0):
        """Open-loop steady state at a fixed valve position: dict of duty (W), outlet air and water states.
        ``m_air_kg_s`` defaults to the design air flow."""
        c = self.design.coil
        ma = c.m_air_nom_kg_s if m_air_kg_s is None else positive("m_air_kg_s", m_air_kg_s)
        t_ai, w_ai, t_cws = (float(a[0]) for a in self.inlet.arrays(np.array([float(t_s)])))
        v = self.design.valve
        m_w = c.m_water_nom_kg_s * K.valve_coil_fraction(float(valve_position), v.rangeability, v.leakage,
                                                         v.x_linear, v.authority)
        out = c.steady_state(ma, m_w, t_ai, w_ai, t_cws, self.inlet.pressure_pa)
        return {**out, "m_water_kg_s": m_w, "m_air_kg_s": ma, "t_ai_degc": t_ai, "w_ai": w_ai, "t_cws_degc": t_cws}

    def initial_state(self, set_point_degc, settle_s=3600.0):
        """Closed-loop rest at a constant set point (the loop run for ``settle_s`` from a half-open valve)."""
        n = int(round(settle_s / self.output_step_s))
        state = np.zeros(K.N_STATE)
        state[K.S_X] = 0.5
        ss = self.steady_state(0.5)
        state[K.S_TS] = ss["t_surface_degc"]
        state[K.S_TSENS] = ss["t_ao_degc"]
        state[K.S_INT] = 0.5 * self.design.controller.ti_s / self.design.controller.kp_per_k
        schedule = SetPointSchedule.constant(set_point_degc)
        rec = self.simulate(settle_s, schedule, CoilFaults(), seed=0, state=CoilState(state))
        values = rec.final_state.values.copy()
        values[K.S_T] = 0.0
        return CoilState(values)

    def simulate(self, duration_s, set_point=None, faults=None, seed=0, state=None, progress=None,
                 chunk_s=86_400.0, air_flow=None):
        """Simulate ``duration_s`` (a multiple of the output step) and return a :class:`CoilRecord`.

        Parameters
        ----------
        set_point : SetPointSchedule or None
            Default: random steps between 12 and 30 degC held 15-60 min.
        faults : CoilFaults or None
        seed : int
            Seeds the set-point and air-flow schedules and the sensor noise (same seed, same record).
        state : CoilState or None
            Start here (e.g. a previous record's ``final_state``); default the closed-loop rest at the
            first set point.  Times continue from the state's clock.
        progress : callable(n_seconds_done) or None
            Called after each chunk of ``chunk_s`` simulated seconds.
        air_flow : AirFlowSchedule or None
            Commanded (fault-free) air flow as a fraction of nominal; default constant nominal.  Fouling
            reduces the actual flow below it: m_air = m_nom a(t) (1 - f(t)).
        """
        dt = self.output_step_s
        n = multiple_of("duration_s", positive("duration_s", duration_s), dt, "output_step_s")
        schedule = SetPointSchedule() if set_point is None else set_point
        if not isinstance(schedule, SetPointSchedule):
            raise TypeError(f"set_point must be a SetPointSchedule, got {type(schedule).__name__}")
        faults = CoilFaults() if faults is None else faults
        if not isinstance(faults, CoilFaults):
            raise TypeError(f"faults must be CoilFaults, got {type(faults).__name__}")
        air_flow = AirFlowSchedule() if air_flow is None else air_flow
        if not isinstance(air_flow, AirFlowSchedule):
            raise TypeError(f"air_flow must be an AirFlowSchedule, got {type(air_flow).__name__}")
        rng_sp, rng_noise, rng_air = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))
        t0 = 0.0 if state is None else state.t_s
        t = t0 + np.arange(1, n + 1) * dt  # record k holds the values at the end of output step k
        sp = schedule.sample(t - t0, rng_sp)
        t_ai, w_ai, t_cws = self.inlet.arrays(t)
        c = self.design.coil
        if faults.fouling is not None:
            reduction, ua_factor = faults.fouling.trajectory(t)
        else:
            reduction, ua_factor = np.zeros(n), np.ones(n)
        m_air_cmd = c.m_air_nom_kg_s * air_flow.sample(t - t0, rng_air)
        m_air = m_air_cmd * (1.0 - reduction)
        if faults.actuator is not None:
            act_offset, act_gain, act_stroke, act_stuck, act_rev = faults.actuator.arrays(t)
        else:
            act_offset, act_gain, act_stroke = np.zeros(n), np.ones(n), np.ones(n)
            act_stuck, act_rev = np.full(n, np.nan), np.zeros(n, dtype=bool)
        sens = faults.sensor.offset(t, rng_noise) if faults.sensor is not None else np.zeros(n)
        sens = np.broadcast_to(sens, (n,)).astype(float)
        if state is None:
            state = self.initial_state(float(sp[0]))
            state = CoilState(np.r_[state.values[: K.S_T], t0, state.values[K.S_WET]])
        s = state.values.copy()
        outs = {k: np.empty(n) for k in ("t_ao_meas", "t_ao", "w_ao", "u", "x", "m_w", "q", "t_surface")}
        wet = np.empty(n, dtype=np.bool_)
        tabs = saturation_tables(self.inlet.pressure_pa).arrays()
        params = self.params()
        step = max(int(chunk_s / dt), 1)
        for a in range(0, n, step):
            b = min(a + step, n)
            K.coil_subsystem_run(
                s, params, self.substeps, sp[a:b], t_ai[a:b], w_ai[a:b], t_cws[a:b], m_air[a:b], ua_factor[a:b],
                act_gain[a:b], act_offset[a:b], act_stroke[a:b], act_stuck[a:b], act_rev[a:b], sens[a:b], *tabs,
                *(outs[k][a:b] for k in ("t_ao_meas", "t_ao", "w_ao", "u", "x", "m_w", "q", "t_surface")),
                wet[a:b])
            if progress is not None:
                progress((b - a) * dt)
        log.info("simulated %s for %.0f s", self.design.name, duration_s)
        columns = {
            "t_s": t,
            "t_ao_degc": outs["t_ao_meas"],
            "t_aod_degc": sp,
            "u_v": 10.0 * outs["u"],
            "valve_position": outs["x"],
            "m_air_kg_s": m_air,
            "m_air_desired_kg_s": m_air_cmd,
            "m_water_kg_s": outs["m_w"],
            "q_coil_w": outs["q"],
            "t_ao_true_degc": outs["t_ao"],
            "rh_ao_pct": relative_humidity(outs["t_ao"], outs["w_ao"], self.inlet.pressure_pa),
            "w_ao_kg_kg": outs["w_ao"],
            "t_surface_degc": outs["t_surface"],
            "coil_wet": wet,
            "t_ai_degc": t_ai,
            "w_ai_kg_kg": w_ai,
            "t_cws_degc": t_cws,
            "fault_air_flow_reduction": reduction,
            "fault_air_flow_reduction_kg_s": m_air_cmd - m_air,
            "fault_actuator_offset": act_offset,
            "fault_sensor_offset_k": sens,
        }
        meta = {"design": self.design.name, "faults": faults.describe(), "seed": int(seed),
                "set_point": repr(schedule), "air_flow": repr(air_flow), "inlet": repr(self.inlet), "output_step_s": dt,
                "internal_step_s": self.internal_step_s, "start_s": t0}
        return CoilRecord(columns, meta, CoilState(s))
