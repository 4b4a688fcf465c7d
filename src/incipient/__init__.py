"""incipient: estimate the size of incipient faults in nonlinear plants.

Fuzzy relational models identified by global recursive least squares inside a sliding-mode fault
estimator, after Zhou, Liu & Dexter, "Estimation of an incipient fault using an adaptive neurofuzzy
sliding-mode observer".

The names below are imported on first use, so ``import incipient`` (and every command) loads only what
it needs.
"""

__version__ = "0.1.0"

from ._lazy import lazy_names

_LAZY = {
    "Fault": ".faults", "Intermittent": ".faults", "Ramp": ".faults", "RampHold": ".faults", "Step": ".faults",
    "actuator_fault": ".faults", "component_fault": ".faults", "sensor_fault": ".faults",
    "HammersteinModel": ".models", "HysteresisRelay": ".observers", "LinearSMO": ".observers",
    "SignSwitching": ".observers", "SlidingModeFaultEstimator": ".observers", "HammersteinPlant": ".plants",
    "EstimationResult": ".results",
}

__all__ = sorted(_LAZY) + ["__version__"]

__getattr__, __dir__ = lazy_names(__name__, _LAZY)
