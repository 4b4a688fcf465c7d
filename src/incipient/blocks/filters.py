"""Continuous transfer functions discretised into streaming filters.

These are the paper's three filters (§2.2, Fig. 4): the anti-aliasing filter AaF (Eq. 16), the fault
estimation filter FEF (Eq. 15) and the reconstruction filter RF.  A :class:`ContinuousTF` is discretised
with :func:`scipy.signal.cont2discrete` (zero-order hold by default, Tustin as an option) into a
:class:`DiscreteFilter`, whose state is passed in and handed back like scipy's ``zi``/``zf``.  Per-sample
and whole-array filtering both run the compiled kernel :func:`incipient.kernels.lti.df2t_step`.
"""

from dataclasses import dataclass

import numpy as np

from .._validate import finite_array, positive
from ..kernels.lti import df2t_run, df2t_step

__all__ = ["ContinuousTF", "DiscreteFilter", "low_pass", "first_order_lag", "lead_lag", "remember_discretisation"]

_METHODS = {"zoh": "zoh", "tustin": "bilinear", "bilinear": "bilinear"}

#: (num, den, dt, method) -> discrete (b, a): each transfer function is discretised once per process, and a
#: saved monitor re-seeds this memo with the coefficients it stored (:func:`remember_discretisation`)
_DISCRETISED = {}


#: (b, a) -> the state of unit steady state (scipy.signal.lfilter_zi), computed once per filter
_STEADY = {}


def remember_discretisation(tf, dt, method, b, a, zi=None):
    """Seed the discretisation memo with coefficients computed earlier by :meth:`ContinuousTF.discretise`
    (e.g. read back from a saved monitor), so that loading a monitor does not load scipy.signal."""
    if method not in _METHODS:
        raise ValueError(f"method must be one of {sorted(_METHODS)}, got {method!r}")
    b = np.asarray(b, dtype=float).ravel()
    a = np.asarray(a, dtype=float).ravel()
    if not (np.isfinite(b).all() and np.isfinite(a).all()) or a.size == 0 or a[0] == 0.0:
        raise ValueError(f"stored discrete filter coefficients are invalid: b={b}, a={a}")
    _DISCRETISED.setdefault((tf.num, tf.den, float(dt), _METHODS[method]), (b, a))
    if zi is not None:
        f = DiscreteFilter(b, a, dt)  # normalised as the filter stores them
        _STEADY.setdefault((f.b.tobytes(), f.a.tobytes()), np.asarray(zi, dtype=float).ravel().copy())


@dataclass(frozen=True)
class ContinuousTF:
    """A continuous-time transfer function num(s)/den(s), coefficients in descending powers of s.

    Time constants are in seconds.
    """

    num: tuple
    den: tuple
    label: str = ""

    def __post_init__(self):
        num = np.atleast_1d(np.asarray(self.num, dtype=float))
        den = np.atleast_1d(np.asarray(self.den, dtype=float))
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise ValueError(f"transfer function coefficients must be finite, got num={num}, den={den}")
        if den.size == 0 or den[0] == 0.0:
            raise ValueError(f"den must have a non-zero leading coefficient, got {den}")
        if np.trim_zeros(num, "f").size > den.size:
            raise ValueError(f"transfer function must be proper, got num={num}, den={den}")
        object.__setattr__(self, "num", tuple(num.tolist()))
        object.__setattr__(self, "den", tuple(den.tolist()))

    @property
    def dc_gain(self):
        """Steady-state gain num(0)/den(0)."""
        return self.num[-1] / self.den[-1]

    def discretise(self, dt, method="zoh"):
        """Discretise at sample time ``dt`` (s) with ``method`` 'zoh' (default) or 'tustin'."""
        dt = positive("dt", dt)
        if method not in _METHODS:
            raise ValueError(f"method must be one of {sorted(_METHODS)}, got {method!r}")
        key = (self.num, self.den, dt, _METHODS[method])
        if key not in _DISCRETISED:
            from scipy import signal  # imported on first need: scipy.signal costs about a second to load

            numd, dend, _ = signal.cont2discrete((self.num, self.den), dt, method=_METHODS[method])
            _DISCRETISED[key] = (np.ravel(numd), np.ravel(dend))
        b, a = _DISCRETISED[key]
        return DiscreteFilter(b=b.copy(), a=a.copy(), dt=dt, method=method, source=self)


def low_pass(tau_s, order=1):
    """Low-pass filter 1/(tau s + 1)^order (AaF Eq. 16, FEF Eq. 15)."""
    tau = positive("tau_s", tau_s)
    if isinstance(order, bool) or int(order) != order or order < 1:
        raise ValueError(f"order must be a positive integer, got {order!r}")
    den = np.poly1d([tau, 1.0]) ** int(order)
    return ContinuousTF((1.0,), tuple(den.coeffs), label=f"1/({tau:g}s+1)^{int(order)}")


def first_order_lag(tau_s, gain=1.0):
    """First-order lag gain/(tau s + 1); the default reconstruction filter RF."""
    tau = positive("tau_s", tau_s)
    return ContinuousTF((float(gain),), (tau, 1.0), label=f"{gain:g}/({tau:g}s+1)")


def lead_lag(tau_lead_s, tau_lag_s, gain=1.0):
    """Lead-lag compensator gain (tau_lead s + 1)/(tau_lag s + 1)."""
    lead = positive("tau_lead_s", tau_lead_s)
    lag = positive("tau_lag_s", tau_lag_s)
    return ContinuousTF((gain * lead, float(gain)), (lag, 1.0), label=f"{gain:g}({lead:g}s+1)/({lag:g}s+1)")


@dataclass(frozen=True, eq=False)
class DiscreteFilter:
    """A discrete filter b(z)/a(z) at sample time ``dt`` with explicit state.

    ``b`` and ``a`` are stored with equal length and ``a[0] == 1``; the state has ``len(a) - 1`` entries,
    with the meaning of :func:`scipy.signal.lfilter`'s ``zi``.
    """

    b: np.ndarray
    a: np.ndarray
    dt: float
    method: str = "zoh"
    source: ContinuousTF | None = None

    def __post_init__(self):
        b = np.atleast_1d(np.asarray(self.b, dtype=float))
        a = np.atleast_1d(np.asarray(self.a, dtype=float))
        if a[0] == 0.0:
            raise ValueError(f"a[0] must be non-zero, got {a}")
        n = max(a.size, b.size)
        b = np.concatenate([b, np.zeros(n - b.size)]) / a[0]
        a = np.concatenate([a, np.zeros(n - a.size)]) / a[0]
        object.__setattr__(self, "b", np.ascontiguousarray(b))
        object.__setattr__(self, "a", np.ascontiguousarray(a))

    @property
    def order(self):
        """Number of state variables."""
        return self.a.size - 1

    @property
    def dc_gain(self):
        """Steady-state gain b(1)/a(1)."""
        return float(self.b.sum() / self.a.sum())

    def initial_state(self, u0=0.0):
        """State in which a constant input ``u0`` gives the steady-state output ``dc_gain * u0``."""
        if self.order == 0:
            return np.zeros(0)
        return self.unit_steady_state() * float(u0)

    def unit_steady_state(self):
        """The state of steady state for a unit input (:func:`scipy.signal.lfilter_zi`), computed once."""
        key = (self.b.tobytes(), self.a.tobytes())
        if key not in _STEADY:
            from scipy import signal

            _STEADY[key] = np.asarray(signal.lfilter_zi(self.b, self.a), dtype=float)
        return _STEADY[key].copy()

    def step(self, u, state):
        """One sample: returns ``(y, new_state)``; ``state`` is not modified."""
        z = np.array(state, dtype=float, copy=True)
        y = df2t_step(self.b, self.a, z, float(u))
        return y, z

    def filter(self, u, state=None):
        """Filter a 1-D array: returns ``(y, final_state)``; ``state`` defaults to zeros."""
        u = finite_array("u", u)
        z = np.zeros(self.order) if state is None else np.array(state, dtype=float, copy=True)
        if z.shape != (self.order,):
            raise ValueError(f"state must have shape ({self.order},), got {z.shape}")
        y = np.empty_like(u)
        df2t_run(self.b, self.a, z, u, y)
        return y, z
