"""Reproductions of the paper's figures and tables, each a function returning a StudyResult, and the demo.

``STUDIES`` maps a study id to a callable ``run(smoke: bool) -> StudyResult``; ``result.headline()`` gives
the few numbers ``incipient reproduce`` prints (each study module registers its own).
:mod:`incipient.experiments.demo` is the main job of ``incipient demo``.
"""

from . import coil as _c
from . import hammerstein as _h
from . import identification as _i
from .hammerstein import HAMMERSTEIN_STUDIES, run_hammerstein_case
from .study import HEADLINES, StudyResult


def _timed(fn):
    return lambda smoke=False: fn(_h.SMOKE_DURATION_S if smoke else _h.DURATION_S)


STUDIES = {**{k: _timed(f) for k, f in HAMMERSTEIN_STUDIES.items()},
           "frm-hammerstein": _i.frm_hammerstein, "frm-two-tank": _i.frm_two_tank,
           "fig14": _c.fig14, "fig15": _c.fig15, "table6": _c.table6, "coil-actuator": _c.coil_actuator}

__all__ = ["HAMMERSTEIN_STUDIES", "HEADLINES", "STUDIES", "StudyResult", "run_hammerstein_case"]
