"""The cooling-coil subsystem of Fig. 7 in closed loop: simulate, with faults and ground truth.

A run may be split into calls: each record's ``final_state`` (:class:`CoilState`: plant, random streams,
schedule phases, clock) continues it exactly, so pieces run one after the other equal one run."""

import logging
from dataclasses import dataclass, field

import numpy as np

from ..._validate import multiple_of, positive
from ...kernels import coil as K
from ...units import DAY_S, HOUR_S
from .coil import CONFIGURATIONS
from .designs import get_design
from .faults import CoilFaults
from .inlet import InletConditions
from .psychrometrics import relative_humidity, saturation_tables
from .record import CoilRecord
from .schedule import AirFlowSchedule, SetPointSchedule

__all__ = ["CoolingCoilSubsystem", "CoilState"]

log = logging.getLogger(__name__)


_GENERATORS = ("set_point", "sensor_noise", "air_flow")  # the run's random streams, in SeedSequence.spawn order


def _bit_generator(state):
    name = state.get("bit_generator") if isinstance(state, dict) else None
    cls = getattr(np.random, name, None) if isinstance(name, str) else None
    if not (isinstance(cls, type) and issubclass(cls, np.random.BitGenerator)):
        raise ValueError(f"CoilState rng: not a numpy bit-generator state: {state!r}")
    bg = cls()
    bg.state = state
    return bg


def _plain(x):
    """A copy of nested dicts/lists/arrays as JSON-able dicts, lists, ints, floats and strings."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


@dataclass(frozen=True, eq=False)
class CoilState:
    """Everything a run needs to continue exactly where a previous one stopped.

    - ``values``: the plant and controller state (valve position, coil surface temperature, sensor
      temperature, PI integral, time of the last record and the wet/dry regime), laid out as
      ``incipient.kernels.coil.S_*``;
    - ``rng``: the state (``bit_generator.state``, plain ints and strings) of each of the run's random
      streams, ``"set_point"``, ``"sensor_noise"`` and ``"air_flow"``;
    - ``schedules``: the phase of each random-step schedule, ``"set_point"`` and ``"air_flow"``: the
      level in progress and the time its hold ends, ``{"level": ..., "until_s": ...}`` (None before the
      first hold);
    - ``origin_s``, ``steps``, ``step_s``: the record times are ``origin_s + k step_s`` for the
      ``steps`` output steps done so far, counted (not summed) so that they do not depend on the split.

    A state with only ``values`` (e.g. :meth:`CoolingCoilSubsystem.initial_state`) starts the random
    streams from the run's ``seed`` and the clock at ``values[S_T]``.  :meth:`to_dict` /
    :meth:`from_dict` convert to and from JSON-able data.
    """

    values: np.ndarray
    rng: dict | None = None
    schedules: dict | None = None
    origin_s: float | None = None
    steps: int = 0
    step_s: float | None = None

    def __post_init__(self):
        v = np.array(self.values, dtype=float)
        if v.shape != (K.N_STATE,):
            raise ValueError(f"CoilState values must have shape ({K.N_STATE},), got {v.shape}")
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "rng", _plain(self.rng))  # own copies: states never share mutable parts
        object.__setattr__(self, "schedules", _plain(self.schedules))
        if self.rng is not None:
            missing = [k for k in _GENERATORS if k not in self.rng]
            if missing:
                raise ValueError(f"CoilState rng lacks the stream(s) {missing}")
        if int(self.steps) < 0:
            raise ValueError(f"CoilState steps must be >= 0, got {self.steps!r}")

    @property
    def t_s(self):
        return float(self.values[K.S_T])

    def generators(self):
        """The random streams ``(set_point, sensor_noise, air_flow)`` as new Generators continuing this
        state, or None when it holds none."""
        if self.rng is None:
            return None
        return tuple(np.random.Generator(_bit_generator(self.rng[k])) for k in _GENERATORS)

    def clock(self, step_s):
        """(origin_s, steps) for a run with output step ``step_s``: this state's, or (time of the state, 0)
        when it holds no clock or one of another step."""
        if self.origin_s is None or self.step_s is None or float(self.step_s) != float(step_s):
            return self.t_s, 0
        return float(self.origin_s), int(self.steps)

    def to_dict(self):
        """JSON-able dict (lists, floats, ints, strings, None) that :meth:`from_dict` restores exactly."""
        return {"values": [float(v) for v in self.values], "rng": _plain(self.rng),
                "schedules": _plain(self.schedules), "origin_s": self.origin_s, "steps": int(self.steps),
                "step_s": self.step_s}

    @classmethod
    def from_dict(cls, d):
        """The state of a :meth:`to_dict` dict (e.g. after ``json.loads``); keys other than ``values`` may
        be missing (an old state: the run seeds from its ``seed``)."""
        schedules = d.get("schedules")
        if schedules is not None:
            schedules = {k: (None if ph is None else {"level": float(ph["level"]), "until_s": float(ph["until_s"])})
                         for k, ph in schedules.items()}
        origin = d.get("origin_s")
        step = d.get("step_s")
        return cls(np.asarray(d["values"], dtype=float), rng=_plain(d.get("rng")), schedules=schedules,
                   origin_s=None if origin is None else float(origin), steps=int(d.get("steps", 0)),
                   step_s=None if step is None else float(step))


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

    def initial_state(self, set_point_degc, settle_s=HOUR_S):
        """Closed-loop rest at a constant set point (the loop run for ``settle_s`` from a half-open valve),
        at time 0.  It holds the plant only: a run started from it seeds its random streams from its
        ``seed``."""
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
                 chunk_s=DAY_S, air_flow=None):
        """Simulate ``duration_s`` (a multiple of the output step) and return a :class:`CoilRecord`.

        A run continued from its ``final_state`` is the same run: ``simulate(d1, ...)`` then
        ``simulate(d2, ..., state=r1.final_state)`` with the same schedules and faults give, concatenated,
        exactly the columns of ``simulate(d1 + d2, ...)``, for any split on the output step and any number
        of pieces (the state carries the plant, the random streams, the schedules' phases and the clock;
        faults are functions of absolute time).  ``chunk_s`` does not change the result either.

        Parameters
        ----------
        set_point : SetPointSchedule or None
            Default: random steps between 12 and 30 degC held 15-60 min.
        faults : CoilFaults or None
        seed : int
            Seeds the set-point and air-flow schedules and the sensor noise (same seed, same record) when
            ``state`` holds no random streams; a state's streams win (``seed`` is then only recorded in
            the metadata).
        state : CoilState or None
            Start here (e.g. a previous record's ``final_state``, or :meth:`CoilState.from_dict`);
            default the closed-loop rest at the first set point.  Times continue from the state's clock.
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
        if state is not None and not isinstance(state, CoilState):
            raise TypeError(f"state must be a CoilState, got {type(state).__name__}")
        rngs = state.generators() if state is not None else None
        from_state = rngs is not None
        if rngs is None:
            rngs = tuple(np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))
        rng_sp, rng_noise, rng_air = rngs
        phases = dict(state.schedules or {}) if state is not None else {}
        origin, steps0 = (0.0, 0) if state is None else state.clock(dt)
        t = origin + (steps0 + np.arange(1, n + 1)) * dt  # record k holds the values at the end of output step k
        t0 = origin + steps0 * dt
        sp, phase_sp = schedule.draw(t, rng_sp, phases.get("set_point"))
        t_ai, w_ai, t_cws = self.inlet.arrays(t)
        c = self.design.coil
        if faults.fouling is not None:
            reduction, ua_factor = faults.fouling.trajectory(t)
        else:
            reduction, ua_factor = np.zeros(n), np.ones(n)
        air, phase_air = air_flow.draw(t, rng_air, phases.get("air_flow"))
        m_air_cmd = c.m_air_nom_kg_s * air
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
                "internal_step_s": self.internal_step_s, "start_s": t0, "rng_from_state": from_state}
        s[K.S_T] = t[-1]  # the counted clock (the kernel sums internal steps)
        final = CoilState(s, rng={k: g.bit_generator.state for k, g in zip(_GENERATORS, rngs)},
                          schedules={"set_point": phase_sp, "air_flow": phase_air}, origin_s=origin,
                          steps=steps0 + n, step_s=dt)
        return CoilRecord(columns, meta, final)
