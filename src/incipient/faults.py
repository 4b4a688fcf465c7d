"""Fault shapes and fault locations, with the true fault trajectory as ground truth.

A fault is a *shape* (how its size evolves in time) placed at a *location* (paper §2.2, Eq. 9):

- actuator: u = u0 + f;
- component: a named model input x_i = x_i0 + sign * f (e.g. an air-flow reduction, sign = -1);
- sensor: y_measured = y + f.

Each location takes the fault as an offset (above, the default) or as a gain (``kind="gain"``, f a
fraction): u = u0 (1 + f), x_i = x_i0 (1 + sign * f), y_measured = y (1 + f), a share lost or gained.

Shapes are small frozen dataclasses whose :meth:`value` maps time (s) to fault size; ``a + b`` sums them.
:class:`FaultTerms` names an estimated fault in the user's terms ("valve capacity loss 9.1 %").
"""

from dataclasses import dataclass

import numpy as np

from ._validate import finite_array, non_negative, positive

__all__ = [
    "FaultShape",
    "Ramp",
    "Step",
    "RampHold",
    "Intermittent",
    "SumOfShapes",
    "Fault",
    "enter_fault",
    "remove_fault",
    "actuator_fault",
    "component_fault",
    "sensor_fault",
    "FaultTerms",
]


class FaultShape:
    """Base class: a fault size as a function of time in seconds."""

    def value(self, t_s):
        """Fault size at times ``t_s`` (array, seconds)."""
        raise NotImplementedError

    def __add__(self, other):
        if not isinstance(other, FaultShape):
            return NotImplemented
        return SumOfShapes((self, other))


@dataclass(frozen=True)
class Ramp(FaultShape):
    """Incipient fault growing at ``rate_per_s`` (fault units per second) from ``start_s``."""

    rate_per_s: float
    start_s: float = 0.0

    def __post_init__(self):
        non_negative("start_s", self.start_s)
        finite_array("rate_per_s", [self.rate_per_s])

    def value(self, t_s):
        t = np.asarray(t_s, dtype=float)
        return self.rate_per_s * np.maximum(t - self.start_s, 0.0)


@dataclass(frozen=True)
class Step(FaultShape):
    """Abrupt fault of ``size`` from ``start_s`` on."""

    size: float
    start_s: float = 0.0

    def __post_init__(self):
        non_negative("start_s", self.start_s)
        finite_array("size", [self.size])

    def value(self, t_s):
        t = np.asarray(t_s, dtype=float)
        return np.where(t >= self.start_s, float(self.size), 0.0)


@dataclass(frozen=True)
class RampHold(FaultShape):
    """Ramp at ``rate_per_s`` from ``start_s`` that stops growing at ``hold_s`` and then holds."""

    rate_per_s: float
    start_s: float
    hold_s: float

    def __post_init__(self):
        non_negative("start_s", self.start_s)
        finite_array("rate_per_s", [self.rate_per_s])
        if not self.hold_s >= self.start_s:
            raise ValueError(f"hold_s must be >= start_s={self.start_s!r}, got {self.hold_s!r}")

    def value(self, t_s):
        t = np.clip(np.asarray(t_s, dtype=float), self.start_s, self.hold_s)
        return self.rate_per_s * (t - self.start_s)


@dataclass(frozen=True)
class Intermittent(FaultShape):
    """Fault of ``size`` present for ``duty`` of each ``period_s`` from ``start_s`` on."""

    size: float
    period_s: float
    duty: float = 0.5
    start_s: float = 0.0

    def __post_init__(self):
        positive("period_s", self.period_s)
        non_negative("start_s", self.start_s)
        finite_array("size", [self.size])
        if not 0.0 < self.duty < 1.0:
            raise ValueError(f"duty must lie in (0, 1), got {self.duty!r}")

    def value(self, t_s):
        t = np.asarray(t_s, dtype=float)
        phase = np.mod(t - self.start_s, self.period_s) / self.period_s
        on = (t >= self.start_s) & (phase < self.duty)
        return np.where(on, float(self.size), 0.0)


@dataclass(frozen=True)
class SumOfShapes(FaultShape):
    """Sum of several shapes (e.g. a step offset plus a slow drift)."""

    parts: tuple

    def value(self, t_s):
        t = np.asarray(t_s, dtype=float)
        total = np.zeros_like(t)
        for part in self.parts:
            total = total + part.value(t)
        return total


_LOCATIONS = ("actuator", "component", "sensor")


@dataclass(frozen=True)
class Fault:
    """A fault shape at a location; ``input_name`` names the model input for component faults.

    ``sign`` maps fault size to the input change: x_i = x_i0 + sign * f, or, with ``kind="gain"``,
    x_i = x_i0 (1 + sign * f).
    """

    location: str
    shape: FaultShape
    input_name: str | None = None
    sign: float = 1.0
    kind: str = "offset"

    def __post_init__(self):
        if self.location not in _LOCATIONS:
            raise ValueError(f"location must be one of {_LOCATIONS}, got {self.location!r}")
        if self.location == "component" and not self.input_name:
            raise ValueError("input_name is required for a component fault")
        if not isinstance(self.shape, FaultShape):
            raise TypeError(f"shape must be a FaultShape, got {type(self.shape).__name__}")
        if self.sign not in (1.0, -1.0):
            raise ValueError(f"sign must be +1 or -1, got {self.sign!r}")
        if self.kind not in ("offset", "gain"):
            raise ValueError(f"kind must be 'offset' or 'gain', got {self.kind!r}")

    def value(self, t_s):
        """True fault size at ``t_s`` (the ground truth)."""
        return self.shape.value(t_s)

    def _apply(self, x, change):
        return enter_fault(x, change, self.kind)

    def apply_to_input(self, name, t_s, x):
        """Input ``name`` as the plant sees it: x + sign * f (or x (1 + sign * f) for a gain fault) where
        this fault acts on it, else x."""
        hits = (self.location == "actuator" and name == "u") or (
            self.location == "component" and name == self.input_name
        )
        x = np.asarray(x, dtype=float)
        return self._apply(x, self.sign * self.value(t_s)) if hits else x

    def apply_to_output(self, t_s, y):
        """Measured output: y + f (or y (1 + f) for a gain fault) for a sensor fault, else y."""
        y = np.asarray(y, dtype=float)
        return self._apply(y, self.value(t_s)) if self.location == "sensor" else y


def enter_fault(x, change, kind="offset"):
    """The channel's values ``x`` with the fault's effect ``change`` (D f, Eq. 11) entered as an offset,
    x + change, or as a gain, x (1 + change)."""
    if kind == "gain":
        return x * (1.0 + change)
    if kind != "offset":
        raise ValueError(f"fault kind must be 'offset' or 'gain', got {kind!r}")
    return x + change


def remove_fault(x, change, kind="offset"):
    """The inverse of :func:`enter_fault`: the channel's values without the fault's effect ``change``,
    x - change, or x / (1 + change) for a gain."""
    if kind == "gain":
        return x / (1.0 + change)
    if kind != "offset":
        raise ValueError(f"fault kind must be 'offset' or 'gain', got {kind!r}")
    return x - change


def actuator_fault(shape, kind="offset"):
    """Actuator fault u = u0 + f (paper §2.2), or u = u0 (1 + f) with ``kind="gain"``."""
    return Fault("actuator", shape, kind=kind)


def component_fault(input_name, shape, sign=1.0, kind="offset"):
    """Component fault on model input ``input_name``: x = x0 + sign * f, or x0 (1 + sign * f) (gain)."""
    return Fault("component", shape, input_name=input_name, sign=sign, kind=kind)


def sensor_fault(shape, kind="offset"):
    """Sensor fault y_measured = y + f, or y (1 + f) with ``kind="gain"``."""
    return Fault("sensor", shape, kind=kind)


@dataclass(frozen=True)
class FaultTerms:
    """How an estimated fault is named in outputs: its ``kind`` ('offset' or 'gain'), ``label`` and
    ``unit``.  A gain fault is a fraction and is shown in percent whatever ``unit`` says."""

    kind: str = "offset"
    label: str = "fault"
    unit: str | None = None

    def __post_init__(self):
        if self.kind not in ("offset", "gain"):
            raise ValueError(f"kind must be 'offset' or 'gain', got {self.kind!r}")

    @classmethod
    def from_config(cls, fault):
        """From a configuration's ``[fault]`` table (a dict, or None: an unnamed offset fault)."""
        fault = fault or {}
        return cls(fault.get("kind") or "offset", fault.get("label") or "fault", fault.get("unit"))

    @property
    def named(self):
        """Whether the configuration names the fault (a label, or a gain fault shown in %)."""
        return self.label != "fault" or self.kind == "gain" or self.unit is not None

    @property
    def scale(self):
        """Factor from f to the shown number (100 for a gain fault, shown in %)."""
        return 100.0 if self.kind == "gain" else 1.0

    @property
    def shown_unit(self):
        """The unit of the shown number ('%' for a gain fault; '' when an offset fault has none)."""
        return "%" if self.kind == "gain" else (self.unit or "")

    def format(self, value):
        """``value`` (f) in the user's terms, e.g. 'valve capacity loss 9.1 %' or 'fault 0.1234 kg/s'."""
        v = float(value) * self.scale
        number = f"{v:.1f}" if self.kind == "gain" else f"{v:.4g}"
        return f"{self.label} {number} {self.shown_unit}".rstrip()

    def axis_label(self):
        """A plot axis label, e.g. 'valve capacity loss [%]'."""
        return f"{self.label} [{self.shown_unit}]" if self.shown_unit else self.label
