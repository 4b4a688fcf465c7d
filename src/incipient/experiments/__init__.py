"""Reproductions of the paper's figures and tables, each a function returning a StudyResult."""

from .hammerstein import HAMMERSTEIN_STUDIES, run_hammerstein_case
from .study import StudyResult

__all__ = ["HAMMERSTEIN_STUDIES", "StudyResult", "run_hammerstein_case"]
