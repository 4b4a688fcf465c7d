"""incipient: estimate the size of incipient faults in nonlinear plants.

Fuzzy relational models identified by global recursive least squares inside a sliding-mode fault
estimator, after Zhou, Liu & Dexter, "Estimation of an incipient fault using an adaptive neurofuzzy
sliding-mode observer".

The names below are imported on first use, so ``import incipient`` (and every command) loads only what
it needs.
"""

__version__ = "0.1.0"

_LAZY = {
    "Fault": ".faults", "Intermittent": ".faults", "Ramp": ".faults", "RampHold": ".faults", "Step": ".faults",
    "actuator_fault": ".faults", "component_fault": ".faults", "sensor_fault": ".faults",
    "HammersteinModel": ".models", "HysteresisRelay": ".observers", "LinearSMO": ".observers",
    "SignSwitching": ".observers", "SlidingModeFaultEstimator": ".observers", "HammersteinPlant": ".plants",
    "EstimationResult": ".results",
}

__all__ = sorted(_LAZY) + ["__version__"]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'incipient' has no attribute {name!r}")


def __dir__():
    return __all__
