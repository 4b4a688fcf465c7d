"""Boundary conditions of the coil: inlet air and chilled-water supply (constant by default, schedulable)."""

from dataclasses import dataclass

import numpy as np

from ..._validate import finite_array, in_range
from .psychrometrics import STANDARD_PRESSURE_PA, humidity_ratio

__all__ = ["InletConditions"]


@dataclass(frozen=True)
class InletConditions:
    """Inlet air dry-bulb ``t_ai_degc`` and relative humidity ``rh_ai_pct``, chilled-water supply
    ``t_cws_degc``: each a number, or a callable of time (s) returning an array.  Defaults: 32 degC / 40 %
    (hot, humid air so that the paper's set points up to 30 degC need the valve nearly closed) and 6 degC
    water (BOPTEST)."""

    t_ai_degc: object = 32.0
    rh_ai_pct: object = 40.0
    t_cws_degc: object = 6.0
    pressure_pa: float = STANDARD_PRESSURE_PA

    def __post_init__(self):
        in_range("pressure_pa", self.pressure_pa, 50_000.0, 120_000.0)
        t0 = np.zeros(1)
        self.arrays(t0)

    def _series(self, name, t_s):
        v = getattr(self, name)
        x = v(t_s) if callable(v) else v
        return np.broadcast_to(finite_array(name, np.atleast_1d(np.asarray(x, dtype=float))), t_s.shape).copy()

    def arrays(self, t_s):
        """(t_ai, w_ai, t_cws) at ``t_s``; T_cws must stay below T_ai and RH in [0, 100] %."""
        t_ai = self._series("t_ai_degc", t_s)
        rh = self._series("rh_ai_pct", t_s)
        t_cws = self._series("t_cws_degc", t_s)
        bad = t_cws >= t_ai
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"t_cws_degc = {float(t_cws[i])!r} must be below t_ai_degc = {float(t_ai[i])!r} (row {i}): "
                             "chilled water warmer than the air cannot cool it")
        bad = (t_ai < -10.0) | (t_ai > 60.0)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"t_ai_degc = {float(t_ai[i])!r} at row {i} is outside the tabulated range [-10, 60] degC")
        w = np.atleast_1d(humidity_ratio(t_ai, rh, self.pressure_pa, name="rh_ai_pct"))
        return t_ai, w, t_cws
