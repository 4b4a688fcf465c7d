"""Discrete models that plug into the sliding-mode estimator's model slot."""

from .fuzzy_relational import FuzzyRelationalModel
from .fuzzy_sets import FuzzyVariable
from .hammerstein import HammersteinModel

__all__ = ["FuzzyRelationalModel", "FuzzyVariable", "HammersteinModel"]
