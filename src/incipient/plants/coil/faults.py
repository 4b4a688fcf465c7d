"""Faults of the cooling-coil subsystem, each with its ground-truth trajectory.

- :class:`FoulingFault`: air-side fouling as a reduction of the air mass flow (fraction of design flow,
  default a ramp of 12 % per year: the paper's -12 % after one year, -24 % after two), optionally with a
  heat-transfer loss through a fouling resistance growing with it (1/hA' = 1/hA + R_f, EnergyPlus
  FaultModel:Fouling:Coil).
- :class:`ActuatorFault`: offset (a shape, fraction of travel: an incipient drift), gain error, slowed
  travel, stuck at a position, reversed action.
- :class:`SensorFault`: bias, drift, noise on the outlet-air temperature reading.
"""

from dataclasses import dataclass

import numpy as np

from ..._validate import in_range, non_negative, positive
from ...faults import FaultShape, Ramp
from ...paper import FOULING_REDUCTION_PER_YEAR
from ...units import DAY_S, YEAR_S

__all__ = ["FoulingFault", "ActuatorFault", "SensorFault", "CoilFaults", "SECONDS_PER_YEAR", "preset", "FAULT_PRESETS",
           "ACTUATOR_DRIFT_PER_YEAR"]

#: a year of 365 days, s (the fault rates "per year"; :data:`incipient.units.YEAR_S`)
SECONDS_PER_YEAR = YEAR_S
#: the actuator-drift scenario: the offset grows by 0.1 of travel (1 V on the 0-10 V signal) per year
ACTUATOR_DRIFT_PER_YEAR = 0.1


def _shape(name, shape):
    if shape is not None and not isinstance(shape, FaultShape):
        raise TypeError(f"{name} must be a FaultShape (Ramp, Step, ...), got {type(shape).__name__}")
    return shape


@dataclass(frozen=True)
class FoulingFault:
    """Air-flow reduction f(t) (fraction of design air flow) and optional heat-transfer loss.

    ``ua_loss_at_reference``: fractional loss of the nominal air-side conductance when f reaches
    ``reference_reduction`` (Pak et al. 2003 measured 4-12 % heat-transfer loss with fouling); the fouling
    resistance grows in proportion to f.
    """

    reduction: FaultShape = Ramp(FOULING_REDUCTION_PER_YEAR / SECONDS_PER_YEAR)
    ua_loss_at_reference: float = 0.0
    reference_reduction: float = FOULING_REDUCTION_PER_YEAR

    def __post_init__(self):
        _shape("reduction", self.reduction)
        in_range("ua_loss_at_reference", self.ua_loss_at_reference, 0.0, 0.9)
        in_range("reference_reduction", self.reference_reduction, 1e-6, 0.99)

    def trajectory(self, t_s):
        """(flow reduction, air-side conductance factor) at times ``t_s``; a reduction of 100 % or more
        is an error naming the time it is reached."""
        f = np.asarray(self.reduction.value(t_s), dtype=float)
        bad = f >= 1.0
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"fouling reduction reaches {f[i]:.3g} (>= 100 % of design air flow) at "
                             f"t = {t_s[i]:g} s; shorten the run or lower the rate")
        if np.any(f < 0):
            i = int(np.argmax(f < 0))
            raise ValueError(f"fouling reduction must be >= 0, got {f[i]:.3g} at t = {t_s[i]:g} s")
        # R_f hA_nom = loss_ref/(1 - loss_ref) at the reference, proportional to f
        rf_ha = self.ua_loss_at_reference / (1.0 - self.ua_loss_at_reference) * f / self.reference_reduction
        return f, 1.0 / (1.0 + rf_ha)


@dataclass(frozen=True)
class ActuatorFault:
    """Position target = clip(gain u + offset(t), 0, 1) (reversed: 1 - that), travel ``stroke_factor``
    times slower, or stuck at ``stuck_at`` from ``start_s``.  ``offset`` is a shape in fractions of
    travel (0.1 = 1 V on the 0-10 V signal).  The ground truth reported is the offset."""

    offset: FaultShape | None = None
    gain: float = 1.0
    stroke_factor: float = 1.0
    stuck_at: float | None = None
    reversed: bool = False
    start_s: float = 0.0

    def __post_init__(self):
        _shape("offset", self.offset)
        positive("gain", self.gain)
        in_range("stroke_factor", self.stroke_factor, 1.0, 100.0)
        if self.stuck_at is not None:
            in_range("stuck_at", self.stuck_at, 0.0, 1.0)
        non_negative("start_s", self.start_s)

    def arrays(self, t_s):
        on = t_s >= self.start_s
        offset = self.offset.value(t_s) if self.offset is not None else np.zeros(t_s.size)
        gain = np.where(on, self.gain, 1.0)
        stroke = np.where(on, self.stroke_factor, 1.0)
        stuck = np.where(on, np.nan if self.stuck_at is None else self.stuck_at, np.nan)
        rev = on & bool(self.reversed)
        return offset, gain, stroke, stuck, rev


@dataclass(frozen=True)
class SensorFault:
    """Outlet-air sensor reading + bias + drift (t - start) + noise (std, K; one draw per record from the
    run's sensor-noise stream, which a continued run carries on)."""

    bias_k: float = 0.0
    drift_k_per_day: float = 0.0
    noise_std_k: float = 0.0
    start_s: float = 0.0

    def __post_init__(self):
        non_negative("noise_std_k", self.noise_std_k)
        non_negative("start_s", self.start_s)

    def offset(self, t_s, rng):
        on = t_s >= self.start_s
        drift = self.drift_k_per_day * np.maximum(t_s - self.start_s, 0.0) / DAY_S
        noise = rng.normal(0.0, self.noise_std_k, t_s.size) if self.noise_std_k > 0 else 0.0
        return np.where(on, self.bias_k + drift, 0.0) + noise


@dataclass(frozen=True)
class CoilFaults:
    """The faults of one run (any may be None)."""

    fouling: FoulingFault | None = None
    actuator: ActuatorFault | None = None
    sensor: SensorFault | None = None

    def describe(self):
        return {k: (repr(v) if v is not None else None) for k, v in
                (("fouling", self.fouling), ("actuator", self.actuator), ("sensor", self.sensor))}


def preset(name):
    """Named fault scenarios for the command line: 'none', 'fouling' (air flow -12 %/year), 'fouling-ua'
    (the same with a 10 % air-side heat-transfer loss at -12 %), 'actuator-drift' (offset growing by 0.1
    of travel, i.e. 1 V, per year), 'actuator-stuck' (stuck at 30 % from day 1), 'actuator-slowed' (travel 3x
    slower from day 1), 'sensor-bias' (+1 K from day 1), 'sensor-drift' (+0.5 K per 30 days)."""
    day = DAY_S
    presets = {
        "none": CoilFaults(),
        "fouling": CoilFaults(fouling=FoulingFault()),
        "fouling-ua": CoilFaults(fouling=FoulingFault(ua_loss_at_reference=0.10)),
        "actuator-drift": CoilFaults(actuator=ActuatorFault(offset=Ramp(ACTUATOR_DRIFT_PER_YEAR / SECONDS_PER_YEAR))),
        "actuator-stuck": CoilFaults(actuator=ActuatorFault(stuck_at=0.3, start_s=day)),
        "actuator-slowed": CoilFaults(actuator=ActuatorFault(stroke_factor=3.0, start_s=day)),
        "sensor-bias": CoilFaults(sensor=SensorFault(bias_k=1.0, start_s=day)),
        "sensor-drift": CoilFaults(sensor=SensorFault(drift_k_per_day=0.5 / 30.0)),
    }
    if name not in presets:
        raise ValueError(f"unknown fault {name!r}; known: {', '.join(presets)}")
    return presets[name]


FAULT_PRESETS = ("none", "fouling", "fouling-ua", "actuator-drift", "actuator-stuck", "actuator-slowed",
                 "sensor-bias", "sensor-drift")
