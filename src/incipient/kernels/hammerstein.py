"""Static nonlinearity of the Hammerstein benchmark (paper Eq. 27)."""

import math

from numba import njit

__all__ = ["log_static_gain", "log_static_gain_array"]


@njit(cache=True, error_model="numpy", inline="always")
def log_static_gain(u, scale, divisor):
    """Eq. 27: q(u) = ln(scale * u + 1) / divisor (paper: scale 30, divisor 3.433).

    ``u`` must satisfy ``scale * u + 1 > 0``; callers saturate u to the actuator range first.
    """
    return math.log(scale * u + 1.0) / divisor


@njit(cache=True, error_model="numpy")
def log_static_gain_array(u, scale, divisor, out):
    """Eq. 27 over an array (the plant's input path uses the same scalar kernel as the estimator)."""
    for i in range(u.shape[0]):
        out[i] = log_static_gain(u[i], scale, divisor)
