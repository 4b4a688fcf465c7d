"""incipient: estimate the size of incipient faults in nonlinear plants.

Fuzzy relational models identified by global recursive least squares inside a sliding-mode fault
estimator, after Zhou, Liu & Dexter, "Estimation of an incipient fault using an adaptive neurofuzzy
sliding-mode observer".
"""

__version__ = "0.1.0"

from .faults import Fault, Intermittent, Ramp, RampHold, Step, actuator_fault, component_fault, sensor_fault
from .models import HammersteinModel
from .observers import HysteresisRelay, LinearSMO, SignSwitching, SlidingModeFaultEstimator
from .plants import HammersteinPlant
from .results import EstimationResult

__all__ = [
    "EstimationResult",
    "Fault",
    "HammersteinModel",
    "HammersteinPlant",
    "HysteresisRelay",
    "Intermittent",
    "LinearSMO",
    "Ramp",
    "RampHold",
    "SignSwitching",
    "SlidingModeFaultEstimator",
    "Step",
    "actuator_fault",
    "component_fault",
    "sensor_fault",
    "__version__",
]
