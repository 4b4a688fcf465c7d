"""The outlet-air temperature sensor (first-order lag; faults in :mod:`.faults`)."""

from dataclasses import dataclass

from ..._validate import positive

__all__ = ["TemperatureSensor"]


@dataclass(frozen=True)
class TemperatureSensor:
    """Outlet-air temperature sensor: first-order lag ``tau_s`` (10-30 s; 825-RP example 30 s)."""

    tau_s: float = 30.0

    def __post_init__(self):
        positive("tau_s", self.tau_s)
