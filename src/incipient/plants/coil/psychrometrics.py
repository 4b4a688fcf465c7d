"""Moist-air properties from psychrolib (ASHRAE Handbook Fundamentals 2017 ch. 1), tabulated for the
compiled coil kernels.

The kernels need saturated-air enthalpy h_sat(T), humidity ratio W_sat(T) and the inverse T_sat(h) many
million times per simulated year; psychrolib evaluates them from the ASHRAE formulas.  We tabulate them
once on a fine uniform grid (0.01 K; linear interpolation error below 1e-5 relative, checked in the
tests against psychrolib directly) and pass the arrays to the kernels.
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import psychrolib

from ..._validate import finite_array, positive

__all__ = ["SaturationTables", "saturation_tables", "humidity_ratio", "relative_humidity",
           "STANDARD_PRESSURE_PA"]

psychrolib.SetUnitSystem(psychrolib.SI)
STANDARD_PRESSURE_PA = 101_325.0


@dataclass(frozen=True)
class SaturationTables:
    """Uniform tables: ``grid`` = (t_min, t_step, h_min, h_step); ``h_sat``, ``w_sat`` on the temperature
    grid; ``t_of_h`` (saturation temperature) on the enthalpy grid."""

    pressure_pa: float
    grid: np.ndarray
    h_sat: np.ndarray
    w_sat: np.ndarray
    t_of_h: np.ndarray

    def arrays(self):
        """(grid, h_sat, t_of_h): what the coil kernels take."""
        return self.grid, self.h_sat, self.t_of_h


@lru_cache(maxsize=8)
def saturation_tables(pressure_pa=STANDARD_PRESSURE_PA, t_min=-10.0, t_max=60.0, step=0.01):
    """Tables of saturated moist air at ``pressure_pa`` for t_min..t_max degC (psychrolib)."""
    positive("pressure_pa", pressure_pa)
    t = np.linspace(t_min, t_max, int(round((t_max - t_min) / step)) + 1)
    h = np.asarray(psychrolib.GetSatAirEnthalpy(t, pressure_pa), dtype=float)
    w = np.asarray(psychrolib.GetSatHumRatio(t, pressure_pa), dtype=float)
    h_grid = np.linspace(h[0], h[-1], t.size)
    t_of_h = np.interp(h_grid, h, t)
    grid = np.array([t[0], t[1] - t[0], h_grid[0], h_grid[1] - h_grid[0]])
    return SaturationTables(float(pressure_pa), grid, h, w, t_of_h)


def humidity_ratio(t_db_degc, rh_pct, pressure_pa=STANDARD_PRESSURE_PA, name="rh_pct"):
    """Humidity ratio (kg/kg dry air) from dry-bulb temperature and relative humidity in percent."""
    rh = finite_array(name, np.atleast_1d(rh_pct))
    bad = (rh < 0.0) | (rh > 100.0)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{name} must lie in [0, 100] %, got {float(rh[i])!r} (row {i})")
    t = finite_array("t_db_degc", np.atleast_1d(t_db_degc))
    out = np.asarray(psychrolib.GetHumRatioFromRelHum(t, rh / 100.0, pressure_pa), dtype=float)
    return out if np.ndim(rh_pct) or np.ndim(t_db_degc) else float(out[0])


def relative_humidity(t_db_degc, w, pressure_pa=STANDARD_PRESSURE_PA):
    """Relative humidity in percent (clipped at 100) from dry-bulb temperature and humidity ratio."""
    w = np.maximum(np.asarray(w, dtype=float), 1e-9)
    rh = np.asarray(psychrolib.GetRelHumFromHumRatio(np.asarray(t_db_degc, dtype=float), w, pressure_pa))
    return np.minimum(100.0 * rh, 100.0)
