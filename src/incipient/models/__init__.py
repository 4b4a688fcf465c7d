"""Discrete models that plug into the sliding-mode estimator's model slot."""

from .hammerstein import HammersteinModel

__all__ = ["HammersteinModel"]
