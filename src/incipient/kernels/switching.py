"""Sliding surface and discontinuous switching term of the sliding-mode estimator."""

from numba import njit

__all__ = ["sliding_surface", "switching_term"]


@njit(cache=True, error_model="numpy", inline="always")
def sliding_surface(e, de, c1, c2):
    """Eq. 29 (§4.1): S = c1 * de/dt + c2 * e (Eq. 13 writes the same surface with c1, c2 swapped)."""
    return c1 * de + c2 * e


@njit(cache=True, error_model="numpy", inline="always")
def switching_term(s, on, off, high, low, hold, previous):
    """Discontinuous term nu of the observer (Eq. 10; Eq. 14 for a scalar output).

    nu = ``high`` if S > ``on``, ``low`` if S < ``off``, otherwise ``hold * previous``.

    - M sign(S) (§4.1): on = off = 0, high = M, low = -M, hold = 0 (so sign(0) = 0);
    - hysteresis relay (§4.3): on/off the switch levels, high/low its outputs, hold = 1 (keeps its state
      between the levels).

    One branch-free formula serves both, so the compiled loop has no data-dependent branch here.
    """
    mid = hold * previous
    return high if s > on else (low if s < off else mid)
