"""The sliding-mode fault estimator of Fig. 4 around a pluggable discrete model (paper §2.2, §4.1).

Signal flow per fine step: the model's discrete output y_d is held and passed through the reconstruction
filter RF to give yhat; e = y - yhat; S = c1 de/dt + c2 e (Eq. 29); nu = M sign(S) or a hysteresis relay
(§4.3); nu goes through the anti-aliasing filter AaF (Eq. 16) and is sampled into the model's fault channel
at each model instant; the fault estimate is fhat = FEF(nu) G_n / D (Eq. 12, 15).

Loop timing (NOTES.md, open choice): ``mode='multi-rate'`` (default) runs surface, switching and filters at
``fine_step_s`` (default 1 s) and the model at its own sample time; ``mode='single-rate'`` runs everything at
the model sample time and, by default, without a reconstruction filter.
"""

from dataclasses import asdict, dataclass, field

import numpy as np

from .._validate import finite_array, multiple_of, non_negative, positive
from ..blocks.filters import ContinuousTF, DiscreteFilter, first_order_lag, low_pass
from ..kernels import estimator as K
from ..results import EstimationResult

__all__ = ["SignSwitching", "HysteresisRelay", "EstimatorState", "SlidingModeFaultEstimator"]


@dataclass(frozen=True)
class SignSwitching:
    """nu = gain * sign(S) (§4.1, 'M'); gain > 0."""

    gain: float = 0.5

    def __post_init__(self):
        positive("M (switching gain)", self.gain)

    def encode(self):
        """(on, off, high, low, hold) for :func:`~incipient.kernels.switching.switching_term`."""
        return (0.0, 0.0, self.gain, -self.gain, 0.0)


@dataclass(frozen=True)
class HysteresisRelay:
    """Hysteresis relay of §4.3: on at S > ``switch_on``, off at S < ``switch_off``, outputs ``high``/``low``.

    Paper settings: switch on/off at +/-0.001, outputs +/-0.5.
    """

    switch_on: float = 0.001
    switch_off: float = -0.001
    high: float = 0.5
    low: float = -0.5

    def __post_init__(self):
        for name in ("switch_on", "switch_off", "high", "low"):
            finite_array(name, [getattr(self, name)])
        if not self.switch_off <= self.switch_on:
            raise ValueError(f"switch_off={self.switch_off!r} must be <= switch_on={self.switch_on!r}")
        if not self.low < self.high:
            raise ValueError(f"relay low={self.low!r} must be < high={self.high!r}")

    def encode(self):
        """(on, off, high, low, hold) for :func:`~incipient.kernels.switching.switching_term`."""
        return (self.switch_on, self.switch_off, self.high, self.low, 1.0)


@dataclass(frozen=True, eq=False)
class EstimatorState:
    """Everything the estimator carries between calls (a value: copy it to checkpoint).

    ``mem`` holds [previous e, started flag, previous nu, last AaF output]; ``t_s`` is the time of the next
    fine step.
    """

    model: np.ndarray
    rf: np.ndarray
    aaf: np.ndarray
    fef: np.ndarray
    mem: np.ndarray
    t_s: float = 0.0

    def copy(self):
        return EstimatorState(
            self.model.copy(), self.rf.copy(), self.aaf.copy(), self.fef.copy(), self.mem.copy(), self.t_s
        )


def _default_aaf():
    return low_pass(200.0, 1)


def _default_fef():
    return low_pass(3600.0, 2)


def _default_rf():
    return first_order_lag(10.0)


@dataclass(frozen=True, eq=False)
class SlidingModeFaultEstimator:
    """Sliding-mode fault estimator of Fig. 4 with a discrete model in its model slot.

    Parameters
    ----------
    model : model object
        A discrete model (e.g. :class:`~incipient.models.HammersteinModel`, or the fuzzy relational model).
    c1, c2 : float
        Sliding-surface coefficients of S = c1 de/dt + c2 e (Eq. 29), >= 0, not both zero.
        Defaults: Table 1, S = 500 de/dt + e.
    switching : SignSwitching or HysteresisRelay
        Discontinuous term; default M = 0.5 (Table 1).
    aaf, fef : ContinuousTF
        Anti-aliasing filter (Eq. 16; default 1/(200 s + 1), Table 1) and fault estimation filter
        (Eq. 15; default 1/(3600 s + 1)^2, Table 1).
    rf : ContinuousTF or None
        Reconstruction filter on the held model output (NOTES.md: unspecified in the paper; default a
        zero-order hold followed by 1/(10 s + 1)).  ``None`` means the hold alone.
    fine_step_s : float
        Step of the plant measurement, surface and switching in multi-rate mode (default 1 s).
    mode : {'multi-rate', 'single-rate'}
        Single-rate runs everything at the model sample time (``fine_step_s`` ignored).
    fault_channel : str
        Model input the injection enters ('u' for an actuator fault) or 'output' (sensor fault).
    fault_gain : float
        D of Eq. 11-15: how the fault enters that channel (x = x0 + D f); f_hat = FEF(nu) G_n / D.
    injection_gain : float
        G_n of Eq. 10 (default 1); its sign must make a positive injection raise the model output.
    discretisation : {'zoh', 'tustin'}
        How the continuous filters are discretised.
    """

    model: object
    c1: float = 500.0
    c2: float = 1.0
    switching: SignSwitching | HysteresisRelay = field(default_factory=SignSwitching)
    aaf: ContinuousTF = field(default_factory=_default_aaf)
    fef: ContinuousTF = field(default_factory=_default_fef)
    rf: ContinuousTF | None = field(default_factory=_default_rf)
    fine_step_s: float = 1.0
    mode: str = "multi-rate"
    fault_channel: str = "u"
    fault_gain: float = 1.0
    injection_gain: float = 1.0
    discretisation: str = "zoh"

    # ------------------------------------------------------------------ validation and set-up
    def _validated(self):
        c1 = non_negative("c1", self.c1)
        c2 = non_negative("c2", self.c2)
        if c1 == 0.0 and c2 == 0.0:
            raise ValueError("c1 and c2 must not both be zero")
        if self.mode not in ("multi-rate", "single-rate"):
            raise ValueError(f"mode must be 'multi-rate' or 'single-rate', got {self.mode!r}")
        if not isinstance(self.switching, (SignSwitching, HysteresisRelay)):
            raise TypeError(f"switching must be SignSwitching or HysteresisRelay, got {self.switching!r}")
        for name in ("fault_gain", "injection_gain"):
            value = finite_array(name, [getattr(self, name)])[0]
            if value == 0.0:
                raise ValueError(f"{name} must be non-zero, got {value!r}")
        T = positive("model sample time", self.model.sample_time_s)
        if self.mode == "single-rate":
            dt, m = T, 1
        else:
            dt = positive("fine_step_s", self.fine_step_s)
            m = multiple_of("model sample time", T, dt, "fine_step_s")
        channel = self.model.channel_index(self.fault_channel)
        return dt, m, channel

    @property
    def substeps(self):
        """Fine steps per model sample (1 in single-rate mode)."""
        return self._validated()[1]

    @property
    def step_s(self):
        """The estimator's fine step in seconds."""
        return self._validated()[0]

    def _filters(self, dt):
        rf_tf = self.rf if self.mode == "multi-rate" else None
        rf = rf_tf.discretise(dt, self.discretisation) if rf_tf is not None else DiscreteFilter([1.0], [1.0], dt)
        return rf, self.aaf.discretise(dt, self.discretisation), self.fef.discretise(dt, self.discretisation)

    def _params(self, dt):
        p = np.zeros(K.N_PARAMS)
        p[[K.P_C1, K.P_C2, K.P_INV_DT]] = (self.c1, self.c2, 1.0 / dt)
        p[[K.P_ON, K.P_OFF, K.P_HIGH, K.P_LOW, K.P_HOLD]] = self.switching.encode()
        p[K.P_FHAT_SCALE] = self.injection_gain / self.fault_gain
        p[K.P_INJECTION_GAIN] = self.injection_gain
        return p

    def settings(self):
        """Plain-data description of the settings (for results and JSON files)."""
        dt, m, _ = self._validated()
        d = {
            "c1": self.c1, "c2": self.c2, "switching": {"type": type(self.switching).__name__,
                                                        **asdict(self.switching)},
            "aaf": self.aaf.label, "fef": self.fef.label,
            "rf": (self.rf.label if self.rf is not None and self.mode == "multi-rate" else "hold"),
            "mode": self.mode, "fine_step_s": dt, "model_sample_time_s": self.model.sample_time_s,
            "substeps": m, "fault_channel": self.fault_channel, "fault_gain": self.fault_gain,
            "injection_gain": self.injection_gain, "discretisation": self.discretisation,
        }
        return d

    # ------------------------------------------------------------------ state and stepping
    def initial_state(self, y0, exog0, t0_s=0.0):
        """State at rest: model in steady state at ``exog0`` and RF at ``y0``; no injection."""
        dt, _, _ = self._validated()
        rf, aaf, fef = self._filters(dt)
        exog0 = finite_array("exog0", np.atleast_1d(exog0))
        y0 = finite_array("y0", [y0])[0]
        mem = np.zeros(K.N_MEM)
        return EstimatorState(
            model=np.asarray(self.model.initial_state(exog0), dtype=float).copy(),
            rf=rf.initial_state(y0), aaf=aaf.initial_state(0.0), fef=fef.initial_state(0.0), mem=mem,
            t_s=float(t0_s),
        )

    def update(self, y, exog, state):
        """Advance over a chunk: ``y`` at the fine step (K*m,), ``exog`` at model instants (K, n_inputs).

        Returns ``(outputs, new_state)`` where ``outputs`` is a dict of arrays (y_hat, e, s, nu, f_hat), one
        value per fine step.  ``state`` is not modified.  Calling ``update`` on consecutive chunks gives
        the same numbers as one call on the whole record.
        """
        dt, m, channel = self._validated()
        exog = finite_array("exog", np.asarray(exog, dtype=float).reshape(len(exog), -1), ndim=2)
        y = finite_array("y", y)
        n_inputs = len(self.model.input_names)
        if exog.shape[1] != n_inputs:
            raise ValueError(f"exog must have {n_inputs} column(s) {self.model.input_names}, got {exog.shape[1]}")
        if y.shape[0] != exog.shape[0] * m:
            raise ValueError(
                f"y must have {m} fine steps per model sample: expected {exog.shape[0] * m} values, got {y.shape[0]}"
            )
        if not isinstance(state, EstimatorState):
            raise TypeError(f"state must be an EstimatorState, got {type(state).__name__}")
        new = state.copy()
        rf, aaf, fef = self._filters(dt)
        kernel, model_arrays, model_scalars = self.model.estimator_kernel()
        out = {name: np.empty(y.shape[0]) for name in ("y_hat", "e", "s", "nu", "f_hat")}
        kernel(
            y, exog, m, self._params(dt), new.mem, *model_arrays, new.model, *model_scalars, channel,
            rf.b, rf.a, new.rf, aaf.b, aaf.a, new.aaf, fef.b, fef.a, new.fef,
            out["y_hat"], out["e"], out["s"], out["nu"], out["f_hat"],
        )
        return out, EstimatorState(new.model, new.rf, new.aaf, new.fef, new.mem, state.t_s + y.shape[0] * dt)

    def run(self, y, exog, fault=None, t0_s=0.0, state=None):
        """Batch run from rest (or from ``state``): returns an :class:`~incipient.results.EstimationResult`.

        ``fault`` is the true fault at the fine step if known (ground truth for metrics).
        """
        dt, m, _ = self._validated()
        exog = np.asarray(exog, dtype=float).reshape(len(exog), -1)
        y = finite_array("y", y)
        if state is None:
            state = self.initial_state(y[0], exog[0], t0_s)
        out, _ = self.update(y, exog, state)
        t = state.t_s + np.arange(y.shape[0]) * dt
        f_true = np.full(y.shape[0], np.nan) if fault is None else finite_array("fault", fault)
        if f_true.shape != y.shape:
            raise ValueError(f"fault must have one value per fine step ({y.shape[0]}), got {f_true.shape[0]}")
        return EstimationResult(
            t_s=t, fault=f_true, f_hat=out["f_hat"], e=out["e"], s=out["s"], nu=out["nu"], y=y,
            y_hat=out["y_hat"], settings=self.settings(),
        )
