"""Ready-made model structures, estimator settings and training recipes for the package's plants.

- :mod:`incipient.presets.coil`: the cooling coil of §3.2 / §4.3 — the FRM of Eq. 25, its inputs from a
  coil record, the fault-free training record and the off-line model, the FRSMO with the §4.3 settings,
  the fouling test record.

Import the submodule (``from incipient.presets import coil``); the paper's studies built on it are in
:mod:`incipient.experiments`.
"""

__all__ = ["coil"]
