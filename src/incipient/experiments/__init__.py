"""Reproductions of the paper's figures and tables, each a function returning a StudyResult.

``STUDIES`` maps a study id to a callable ``run(smoke: bool) -> StudyResult``.
"""

from . import coil as _c
from . import hammerstein as _h
from . import identification as _i
from .hammerstein import HAMMERSTEIN_STUDIES, run_hammerstein_case
from .study import StudyResult


def _timed(fn):
    return lambda smoke=False: fn(_h.SMOKE_DURATION_S if smoke else _h.DURATION_S)


STUDIES = {**{k: _timed(f) for k, f in HAMMERSTEIN_STUDIES.items()},
           "frm-hammerstein": _i.frm_hammerstein, "frm-two-tank": _i.frm_two_tank,
           "fig14": _c.fig14, "fig15": _c.fig15, "table6": _c.table6, "coil-actuator": _c.coil_actuator}

__all__ = ["HAMMERSTEIN_STUDIES", "STUDIES", "StudyResult", "run_hammerstein_case"]
