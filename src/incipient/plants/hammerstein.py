"""The Hammerstein benchmark plant of §4.1: y(s) = L{q(u(t))} G(s) (Eq. 26-27)."""

from dataclasses import dataclass, field

import numpy as np

from .._validate import finite_array, in_range, multiple_of, positive
from ..blocks.filters import ContinuousTF
from ..faults import Fault
from ..kernels.hammerstein import log_static_gain_array
from ..results import TimeSeriesResult

__all__ = ["HammersteinPlant", "PlantResponse"]


@dataclass(frozen=True)
class PlantResponse(TimeSeriesResult):
    """A simulated plant record at the simulation step (a result: ``to_dataframe``, ``save``, ``load``; it
    holds the true fault but no estimate, so ``metrics()`` is None).

    Attributes
    ----------
    t_s : ndarray (N,)  time, s
    u : ndarray (N,)    control signal as commanded (fault-free)
    u_plant : ndarray (N,)  control signal the plant received (with any actuator fault)
    y : ndarray (N,)    measured output (with any sensor fault)
    fault : ndarray (N,)  true fault size (ground truth)
    """

    t_s: np.ndarray
    u: np.ndarray
    u_plant: np.ndarray
    y: np.ndarray
    fault: np.ndarray
    settings: dict = field(default_factory=dict)

    COLUMNS = ("t_s", "u", "u_plant", "y", "fault")
    ESTIMATE = None


@dataclass(frozen=True)
class HammersteinPlant:
    """Continuous Hammerstein plant: static q(u) = ln(scale u + 1)/divisor (Eq. 27) into
    G(s) = 1/(1 + tau s)^2 (Eq. 26), tau = 120 s.

    The linear part is simulated exactly for an input held over each ``substep`` (zero-order hold at a
    fine step, :meth:`simulate`), which is the exact continuous-time response to a piecewise-constant
    control signal.  The control signal saturates to ``u_range`` (the actuator's travel).
    """

    tau_s: float = 120.0
    scale: float = 30.0
    divisor: float = 3.433
    u_range: tuple = (0.0, 1.0)

    def __post_init__(self):
        positive("tau_s", self.tau_s)
        positive("scale", self.scale)
        positive("divisor", self.divisor)
        lo, hi = self.u_range
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi and self.scale * lo + 1.0 > 0.0):
            raise ValueError(f"u_range must be (lo, hi) with lo < hi and scale*lo + 1 > 0, got {self.u_range!r}")

    @property
    def linear_part(self):
        """G(s) of Eq. 26."""
        return ContinuousTF((1.0,), (self.tau_s**2, 2.0 * self.tau_s, 1.0), label=f"1/(1+{self.tau_s:g}s)^2")

    def static_gain(self, u):
        """Eq. 27: q(u) on the saturated control signal."""
        u = np.clip(np.asarray(u, dtype=float), *self.u_range)
        flat = np.ascontiguousarray(u.ravel())
        out = np.empty_like(flat)
        log_static_gain_array(flat, float(self.scale), float(self.divisor), out)
        return out.reshape(u.shape)

    def steady_output(self, u0):
        """Steady-state output for a constant control signal (G(0) = 1)."""
        return float(self.static_gain(u0))

    def simulate(self, duration_s, u, dt_s=1.0, fault=None, substeps=1):
        """Simulate from steady state at u(0).

        Parameters
        ----------
        duration_s : float
            Length of the record, s (a whole multiple of ``dt_s``).
        u : float or callable or ndarray
            Commanded control signal: a constant, a function of time (s), or one value per step.
        dt_s : float
            Output step, s (default 1 s: the estimator's fine step).
        fault : Fault or None
            Actuator or sensor fault with its ground truth.
        substeps : int
            Integration substeps per output step (input held within a step).
        """
        dt = positive("dt_s", dt_s)
        n = multiple_of("duration_s", positive("duration_s", duration_s), dt, "dt_s")
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        t = np.arange(n) * dt
        if callable(u):
            u_cmd = finite_array("u", np.broadcast_to(np.asarray(u(t), dtype=float), t.shape))
        elif np.ndim(u) == 0:
            u_cmd = np.full(n, in_range("u", u, *self.u_range))
        else:
            u_cmd = finite_array("u", u)
            if u_cmd.shape != t.shape:
                raise ValueError(f"u must have one value per step ({n}), got {u_cmd.shape[0]}")
        if fault is not None and not isinstance(fault, Fault):
            raise TypeError(f"fault must be a Fault, got {type(fault).__name__}")
        if fault is not None and fault.location == "component":
            raise ValueError(f"the Hammerstein plant has no component input {fault.input_name!r}")
        f_true = fault.value(t) if fault is not None else np.zeros(n)
        u_plant = fault.apply_to_input("u", t, u_cmd) if fault is not None else u_cmd
        w = self.static_gain(u_plant)
        sub = int(substeps)
        filt = self.linear_part.discretise(dt / sub, "zoh")
        y_true, _ = filt.filter(np.repeat(w, sub), filt.initial_state(w[0]))
        y_true = y_true[::sub]
        # The filter output at step k reflects inputs up to k-1; the first sample is the steady state.
        y_meas = fault.apply_to_output(t, y_true) if fault is not None else y_true
        return PlantResponse(
            t_s=t, u=u_cmd, u_plant=u_plant, y=y_meas, fault=f_true,
            settings={"plant": "hammerstein", "tau_s": self.tau_s, "dt_s": dt, "substeps": sub},
        )
