"""The 3-port mixing valve of Fig. 7 (equations: ``incipient.kernels.coil.valve_coil_fraction``)."""

from dataclasses import dataclass

from ..._validate import in_range

__all__ = ["MixingValve"]


@dataclass(frozen=True)
class MixingValve:
    """3-port mixing valve: equal-percentage coil port, linear bypass (flows sum to about the pump's).

    rangeability R (35-50 typical of HVAC control valves), ``leakage`` (fraction of full flow at x = 0, about 1e-4),
    a straight segment below ``x_linear`` (5 % of travel by default) joining the leakage to the
    equal-percentage curve, and the valve ``authority`` N (its share of the coil circuit's pressure drop
    at full flow, about 0.5).
    """

    rangeability: float = 40.0
    leakage: float = 1e-4
    x_linear: float = 0.05
    authority: float = 0.5

    def __post_init__(self):
        if not self.rangeability > 1.0:
            raise ValueError(f"rangeability must be > 1, got {self.rangeability!r}")
        in_range("leakage", self.leakage, 0.0, 0.1)
        in_range("x_linear", self.x_linear, 1e-3, 0.5)
        in_range("authority", self.authority, 0.01, 1.0)
