"""A second nonlinear benchmark: two cascaded tanks with Torricelli outflow (a classic identification plant).

The pump inflow is q = q_max u for a control signal u in [0, 1]; the measured output is the lower tank's
level h2 (m).  Steady state h1 = (q/k1)^2, h2 = (q/k2)^2, so the static gain grows with u (dh2/du = 2 u
(q_max/k2)^2) and so do the time constants (2 A sqrt(h)/k), both unlike the Hammerstein plant whose gain
falls with u.
"""

from dataclasses import dataclass

import numpy as np

from .._validate import finite_array, positive
from ..kernels.tanks import two_tank_run
from .hammerstein import PlantResponse

__all__ = ["TwoTankPlant"]


@dataclass(frozen=True)
class TwoTankPlant:
    """Tank cross-sections ``area_m2`` (1 m^2 each), outflow coefficients ``k`` (m^2.5/s), pump capacity
    ``q_max_m3_s``.  Defaults: full pump gives 1 m in both tanks, linearised time constants 2 A sqrt(h)/k
    = 400 s per tank at full level, 200 s at a quarter level (illustrative values, chosen so that a 10 s
    sample resolves the dynamics)."""

    area_m2: tuple = (1.0, 1.0)
    k: tuple = (0.005, 0.005)
    q_max_m3_s: float = 0.005
    rk4_step_s: float = 1.0

    def __post_init__(self):
        for i, a in enumerate(self.area_m2):
            positive(f"area_m2[{i}]", a)
        for i, k in enumerate(self.k):
            positive(f"k[{i}]", k)
        positive("q_max_m3_s", self.q_max_m3_s)
        positive("rk4_step_s", self.rk4_step_s)

    def steady_levels(self, u0):
        q = self.q_max_m3_s * float(np.clip(u0, 0.0, 1.0))
        return (q / self.k[0]) ** 2, (q / self.k[1]) ** 2

    def simulate(self, duration_s, u, dt_s=10.0):
        """Simulate from steady state at u(0) with ``u`` held over each ``dt_s`` (scalar or one value per
        step).  Returns a PlantResponse with y = h2 (m) and no fault."""
        positive("duration_s", duration_s)
        positive("dt_s", dt_s)
        n = int(round(duration_s / dt_s))
        u = finite_array("u", np.atleast_1d(np.asarray(u, dtype=float)))
        if u.size not in (1, n):
            raise ValueError(f"u must be a scalar or have one value per step ({n}), got {u.size}")
        u = np.broadcast_to(u, (n,)).copy()
        bad = (u < 0.0) | (u > 1.0)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"u must lie in [0, 1]; row {i} is {float(u[i])!r}")
        substeps = max(int(np.ceil(dt_s / self.rk4_step_s)), 1)
        h1, h2 = self.steady_levels(u[0])
        out1, out2 = np.empty(n), np.empty(n)
        # y(k) is the level at the start of step k (before u(k) acts), as for the other plants
        two_tank_run(u * self.q_max_m3_s, float(dt_s), substeps, h1, h2, *self.k, *self.area_m2, out1, out2)
        y = np.concatenate([[h2], out2[:-1]])
        return PlantResponse(np.arange(n) * dt_s, u, u, y, np.zeros(n),
                             settings={"plant": "two-tank", "area_m2": self.area_m2, "k": self.k,
                                       "q_max_m3_s": self.q_max_m3_s})
