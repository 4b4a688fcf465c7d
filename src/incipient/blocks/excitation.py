"""Excitation signals for identification experiments."""

import numpy as np

from .._validate import positive

__all__ = ["random_steps"]


def random_steps(n_samples, hold_samples=(6, 60), levels=(0.0, 1.0), seed=0):
    """Multi-level random steps: a level drawn uniformly from ``levels`` held for a whole number of samples
    drawn uniformly from ``hold_samples`` (inclusive-exclusive), repeated to ``n_samples`` values.

    The default holds 6-59 samples, i.e. 60-590 s at a 10 s sample: long against the Hammerstein plant's
    2 x 120 s lags, so the record visits steady states as well as transients.
    """
    n = int(n_samples)
    positive("n_samples", n)
    lo_h, hi_h = (int(h) for h in hold_samples)
    if not 1 <= lo_h < hi_h:
        raise ValueError(f"hold_samples must be (lo, hi) with 1 <= lo < hi, got {hold_samples!r}")
    lo, hi = (float(v) for v in levels)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"levels must be (lo, hi) with lo < hi, got {levels!r}")
    rng = np.random.default_rng(seed)
    holds = rng.integers(lo_h, hi_h, size=n // lo_h + 1)
    values = rng.uniform(lo, hi, size=holds.size)
    return np.repeat(values, holds)[:n]
