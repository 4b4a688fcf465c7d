"""Discrete Hammerstein model: the paper's 'ideal discrete model' of the benchmark (Eq. 28)."""

from dataclasses import dataclass

import numpy as np

from .._validate import positive
from ..blocks.filters import DiscreteFilter
from ..kernels.estimator import run_hammerstein_estimator
from ..kernels.hammerstein import log_static_gain
from .slot import fault_channel_index

__all__ = ["HammersteinModel"]


@dataclass(frozen=True, eq=False)
class HammersteinModel:
    """y(z) = q(u) G(z): static q(u) = ln(scale u + 1)/divisor, then a discrete transfer function.

    Use :meth:`ideal` for the zero-order-hold model of a :class:`~incipient.plants.HammersteinPlant`
    (Eq. 28).  ``u_range`` is the actuator travel to which the model input (control signal plus the
    observer's injection) saturates, exactly as the plant's actuator does.
    """

    transfer: DiscreteFilter
    scale: float = 30.0
    divisor: float = 3.433
    u_range: tuple = (0.0, 1.0)
    input_names: tuple = ("u",)

    @classmethod
    def ideal(cls, plant, sample_time_s=10.0, method="zoh"):
        """Eq. 28: the exact discretisation of the plant's G(s) at ``sample_time_s``."""
        positive("sample_time_s", sample_time_s)
        return cls(
            transfer=plant.linear_part.discretise(sample_time_s, method),
            scale=plant.scale, divisor=plant.divisor, u_range=tuple(plant.u_range),
        )

    @property
    def sample_time_s(self):
        return self.transfer.dt

    def coefficients(self):
        """(numerator, denominator) of G(z) in descending powers of z, leading zeros of b dropped."""
        return np.trim_zeros(self.transfer.b, "f"), self.transfer.a

    def initial_state(self, exog0):
        """Model state in steady state at the input ``exog0`` (shape (1,)), through the same Eq. 27 kernel
        the estimator loop uses."""
        u0 = min(max(float(exog0[0]), self.u_range[0]), self.u_range[1])
        return self.transfer.initial_state(log_static_gain(u0, float(self.scale), float(self.divisor)))

    def channel_index(self, name):
        """Index of the fault channel ``name`` ('u' or 'output')."""
        return fault_channel_index(self.input_names, name)

    def estimator_kernel(self):
        """The compiled estimator loop for this model family and its model-specific arguments."""
        lo, hi = self.u_range
        return run_hammerstein_estimator, (self.transfer.b, self.transfer.a), (
            float(self.scale), float(self.divisor), float(lo), float(hi),
        )
