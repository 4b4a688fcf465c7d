"""Signal blocks: continuous transfer functions and their streaming discrete filters."""

from .filters import ContinuousTF, DiscreteFilter, first_order_lag, lead_lag, low_pass

__all__ = ["ContinuousTF", "DiscreteFilter", "first_order_lag", "lead_lag", "low_pass"]
