"""The valve actuator (equations: ``incipient.kernels.coil.actuator_step``)."""

from dataclasses import dataclass

from ..._validate import in_range, positive

__all__ = ["Actuator"]


@dataclass(frozen=True)
class Actuator:
    """Constant-speed valve actuator driven by 0-10 V: full travel in ``stroke_time_s`` (60-150 s; ASHRAE
    825-RP 125 s, Modelica 120 s), ``dead_band`` as a fraction of travel."""

    stroke_time_s: float = 120.0
    dead_band: float = 0.005

    def __post_init__(self):
        positive("stroke_time_s", self.stroke_time_s)
        in_range("dead_band", self.dead_band, 0.0, 0.2)
