"""The PI controller on the outlet-air temperature (equations: ``incipient.kernels.coil.pi_step``)."""

from dataclasses import dataclass

from ..._validate import positive

__all__ = ["PIController"]


@dataclass(frozen=True)
class PIController:
    """PI on T_ao (reverse acting: a warm outlet opens the valve): u = kp (e + integral(e)/ti), u in [0, 1]
    of the 0-10 V signal, conditional-integration anti-windup.  ``kp_per_k`` per kelvin.

    Defaults tuned on D1: the usual starting point for an AHU coil loop (0.1 /K, 120 s) overshoots set-point
    steps by 45-57 % with a 63 % time of 30 s; 0.02 /K and 90 s give 63 % times of 70-100 s on mid-range
    steps (210 s near closed, 26 -> 28 degC, where the valve barely moves) with at most 2 % overshoot, the
    paper's ~100 s.
    """

    kp_per_k: float = 0.02
    ti_s: float = 90.0

    def __post_init__(self):
        positive("kp_per_k", self.kp_per_k)
        positive("ti_s", self.ti_s)
