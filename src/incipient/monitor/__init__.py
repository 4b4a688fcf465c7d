"""Fault monitoring of a unit day after day: a spec (immutable), a state (a value), one update path."""

from .core import DataOrderError, FaultMonitor, MonitorWarning
from .result import MonitorResult
from .spec import DEFAULT_MAX_GAP_S, MonitorSpec, schedule_from_text
from .state import MonitorState

__all__ = ["FaultMonitor", "MonitorSpec", "MonitorState", "MonitorResult", "DataOrderError", "MonitorWarning",
           "DEFAULT_MAX_GAP_S", "schedule_from_text"]
