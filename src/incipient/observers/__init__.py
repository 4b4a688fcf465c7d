"""Fault estimators: the sliding-mode estimator of Fig. 4 and the linear SMO of Eq. 6-8, 14."""

from .linear_smo import LinearSMO, LinearSMOResult
from .sliding_mode import (
    EstimatorState,
    HysteresisRelay,
    SignSwitching,
    SlidingModeFaultEstimator,
)

__all__ = [
    "EstimatorState",
    "HysteresisRelay",
    "LinearSMO",
    "LinearSMOResult",
    "SignSwitching",
    "SlidingModeFaultEstimator",
]
