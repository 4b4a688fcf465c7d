"""When an estimate means something: the fault channel checked at fit time, validity per sample, the
reachable range of the estimate, a band calibrated on fault-free data, and the fit that produces them.

- :mod:`.channel`: the model's sensitivity to the fault input over the visited region (sign and size).
- :mod:`.validity`: per sample, whether the fault input has authority, the training covered the operating
  point, the configured gating conditions hold and the estimator has settled.
- :mod:`.saturation`: the range f_hat can reach and whether it sits at its edge.
- :mod:`.band`: spurious-f_hat statistics on held-out fault-free data and the band they give.
- :mod:`.fitting`: the fit that holds out validation data and produces all of the above.
- :mod:`.policy`: what a monitor carries of it (rule, band, reachable range, settling times).
"""

from .band import FaultBand, calibrate_band
from .channel import ChannelCheck, FaultChannelError, TrustWarning, check_fault_channel
from .policy import EstimateTrust
from .saturation import SaturationReport, reachable_range, saturation_report
from .validity import Condition, ValidityRule, sample_validity, settling_times

__all__ = [
    "FaultBand", "calibrate_band", "ChannelCheck", "FaultChannelError", "TrustWarning", "check_fault_channel",
    "SaturationReport", "reachable_range", "saturation_report", "Condition", "ValidityRule", "sample_validity",
    "settling_times", "EstimateTrust",
]
