"""Sliding surface and discontinuous switching terms of the sliding-mode estimator."""

from numba import njit

__all__ = ["sliding_surface", "switching_term", "SIGN", "RELAY"]

SIGN = 0
RELAY = 1


@njit(cache=True)
def sliding_surface(e, de, c1, c2):
    """Eq. 29 (§4.1): S = c1 * de/dt + c2 * e (Eq. 13 writes the same surface with c1, c2 swapped)."""
    return c1 * de + c2 * e


@njit(cache=True)
def switching_term(s, kind, gain, on, off, high, low, previous):
    """Discontinuous term nu of the observer (Eq. 10, Eq. 14 for a scalar output).

    ``kind == SIGN``: nu = gain * sign(S) (§4.1), with sign(0) = 0.
    ``kind == RELAY``: hysteresis relay of §4.3: switches to ``high`` when S > ``on``, to ``low`` when
    S < ``off``, and otherwise keeps ``previous``.
    """
    if kind == SIGN:
        if s > 0.0:
            return gain
        if s < 0.0:
            return -gain
        return 0.0
    if s > on:
        return high
    if s < off:
        return low
    return previous
