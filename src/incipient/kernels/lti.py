"""Discrete single-input single-output linear filter in direct form II transposed.

The state vector ``z`` has the same meaning as the ``zi``/``zf`` of :func:`scipy.signal.lfilter`, so a
filter's state can be checked against scipy directly.
"""

from numba import njit

__all__ = ["df2t_step", "df2t_step_if", "df2t_run"]


@njit(cache=True, error_model="numpy", inline="always")
def df2t_step(b, a, z, u):
    """Advance a discrete transfer function b(z)/a(z) by one sample (direct form II transposed).

    Implements y(k) = sum_i b_i u(k-i) - sum_{i>=1} a_i y(k-i) with ``a[0] == 1``.

    Parameters
    ----------
    b, a : ndarray, shape (n+1,)
        Numerator and normalised denominator coefficients (``a[0] == 1``), equal length.
    z : ndarray, shape (n,)
        Filter state, updated in place.
    u : float
        Input sample.

    Returns
    -------
    float
        Output sample y(k).
    """
    n = z.shape[0]
    if n == 0:
        return b[0] * u
    y = b[0] * u + z[0]
    for i in range(n - 1):
        z[i] = b[i + 1] * u + z[i + 1] - a[i + 1] * y
    z[n - 1] = b[n] * u - a[n] * y
    return y


@njit(cache=True, error_model="numpy", inline="always")
def df2t_step_if(b, a, z, u, act):
    """:func:`df2t_step` when ``act`` is 1.0; when it is 0.0 the output the filter would give for ``u``
    now (b_0 u + z_0, the same arithmetic) with its state left as it is (a held filter).

    Branch-free: each state element becomes new * act + old * (1 - act), which is new or old exactly for
    finite states (up to the sign of a zero).  A branch here, inlined into a compiled loop that also
    branches on the same flag, left numba's reference-count operations on the filter arrays in the loop
    (they are pruned only in simple control flow) and ran the gated estimator loop 2x slower."""
    n = z.shape[0]
    if n == 0:
        return b[0] * u
    y = b[0] * u + z[0]
    keep = 1.0 - act
    for i in range(n - 1):
        z[i] = (b[i + 1] * u + z[i + 1] - a[i + 1] * y) * act + z[i] * keep
    z[n - 1] = (b[n] * u - a[n] * y) * act + z[n - 1] * keep
    return y


@njit(cache=True, error_model="numpy")
def df2t_run(b, a, z, u, y):
    """Filter a whole array with :func:`df2t_step`; ``z`` is updated in place, ``y`` written.

    Parameters
    ----------
    b, a : ndarray, shape (n+1,)
    z : ndarray, shape (n,)
    u, y : ndarray, shape (N,)
    """
    for k in range(u.shape[0]):
        y[k] = df2t_step(b, a, z, u[k])
