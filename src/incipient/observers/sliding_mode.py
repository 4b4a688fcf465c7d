"""The sliding-mode fault estimator of Fig. 4 around a pluggable discrete model (paper §2.2, §4.1).

Signal flow per fine step: the model's discrete output y_d is held and passed through the reconstruction
filter RF to give yhat; e = y - yhat; S = c1 de/dt + c2 e (Eq. 29); nu = M sign(S) or a hysteresis relay
(§4.3); nu goes through the anti-aliasing filter AaF (Eq. 16) and is sampled into the model's fault channel
at each model instant; the fault estimate is fhat = FEF(nu) G_n / D (Eq. 12, 15).

Loop timing (an open choice of ours; the paper does not fix it): ``mode='multi-rate'`` (default) runs
surface, switching and filters at ``fine_step_s`` (default 1 s) and the model at its own sample time;
``mode='single-rate'`` runs everything at the model sample time and, by default, without a reconstruction
filter.  The defaults of the settings are Table 1's (:mod:`incipient.paper`).
"""

import copy
from dataclasses import asdict, dataclass, field
from typing import NamedTuple

import numpy as np

from .._validate import finite_array, multiple_of, non_negative, positive
from ..blocks.filters import ContinuousTF, DiscreteFilter, first_order_lag, low_pass, remember_discretisation
from ..kernels import estimator as K
from ..paper import (AAF_ORDER, FEF_ORDER, FINE_STEP_S, RF_TAU_S, SEC43_RELAY, TABLE1_AAF_TAU_S, TABLE1_C1,
                     TABLE1_C2, TABLE1_FEF_TAU_S, TABLE1_SWITCHING_GAIN)
from ..results import EstimationResult

__all__ = ["SignSwitching", "HysteresisRelay", "EstimatorState", "SlidingModeFaultEstimator", "FAULT_KINDS"]


@dataclass(frozen=True)
class SignSwitching:
    """nu = gain * sign(S) (§4.1, 'M'); gain > 0, default Table 1's M = 0.5."""

    gain: float = TABLE1_SWITCHING_GAIN

    def __post_init__(self):
        positive("M (switching gain)", self.gain)

    def encode(self):
        """(on, off, high, low, hold) for :func:`~incipient.kernels.switching.switching_term`."""
        return (0.0, 0.0, self.gain, -self.gain, 0.0)

    @property
    def levels(self):
        """(low, high): the values nu takes."""
        return (-self.gain, self.gain)


@dataclass(frozen=True)
class HysteresisRelay:
    """Hysteresis relay of §4.3: on at S > ``switch_on``, off at S < ``switch_off``, outputs ``high``/``low``.

    Paper settings: switch on/off at +/-0.001, outputs +/-0.5.
    """

    switch_on: float = SEC43_RELAY[0]
    switch_off: float = SEC43_RELAY[1]
    high: float = SEC43_RELAY[2]
    low: float = SEC43_RELAY[3]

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

    @property
    def levels(self):
        """(low, high): the values nu takes."""
        return (self.low, self.high)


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


_UNSET = object()

#: how a fault enters its channel: 'offset' x = x_0 + D f, 'gain' x = x_0 (1 + D f) (f a fraction)
FAULT_KINDS = ("offset", "gain")


class _Setup(NamedTuple):
    dt: float
    m: int
    channel: int
    rf: DiscreteFilter
    aaf: DiscreteFilter
    fef: DiscreteFilter
    params: np.ndarray
    n_inputs: int


def _default_aaf():
    return low_pass(TABLE1_AAF_TAU_S, AAF_ORDER)


def _default_fef():
    return low_pass(TABLE1_FEF_TAU_S, FEF_ORDER)


def _default_rf():
    return first_order_lag(RF_TAU_S)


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
        Reconstruction filter on the held model output (unspecified in the paper, an open choice documented
        in :mod:`incipient.paper`; default a zero-order hold followed by 1/(10 s + 1)).  ``None`` means the hold alone.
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
    fault_kind : {'offset', 'gain'}
        'offset' (default): x = x0 + D f and the injection v = G_n AaF(nu) is added to the channel;
        'gain': x = x0 (1 + D f), f a fraction (a share of the air flow lost, a valve's capacity fallen),
        and the injection multiplies the channel by (1 + v), G_n dimensionless; f_hat = FEF(nu) G_n / D
        either way.  A gain channel refuses settings whose reachable injection reaches -1 (the
        multiplier 1 + v would not stay positive).
    discretisation : {'zoh', 'tustin'}
        How the continuous filters are discretised.
    """

    model: object
    c1: float = TABLE1_C1
    c2: float = TABLE1_C2
    switching: SignSwitching | HysteresisRelay = field(default_factory=SignSwitching)
    aaf: ContinuousTF = field(default_factory=_default_aaf)
    fef: ContinuousTF = field(default_factory=_default_fef)
    rf: ContinuousTF | None = field(default_factory=_default_rf)
    fine_step_s: float = FINE_STEP_S
    mode: str = "multi-rate"
    fault_channel: str = "u"
    fault_gain: float = 1.0
    injection_gain: float = 1.0
    discretisation: str = "zoh"
    fault_kind: str = "offset"

    # ------------------------------------------------------------------ validation and set-up
    def __post_init__(self):
        # Validated once: the settings are immutable, so the filters are discretised and the parameter
        # vector built here, not on every update (a streaming caller may update one sample at a time).
        object.__setattr__(self, "_setup", self._build_setup())
        object.__setattr__(self, "_kernel_cache", [_UNSET, None])

    def _build_setup(self):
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
        if self.fault_kind not in FAULT_KINDS:
            raise ValueError(f"fault_kind must be 'offset' or 'gain', got {self.fault_kind!r}")
        for name in ("aaf", "fef"):
            if not isinstance(getattr(self, name), ContinuousTF):
                raise TypeError(f"{name} must be a ContinuousTF (e.g. low_pass(tau_s)), got {getattr(self, name)!r}")
        if self.rf is not None and not isinstance(self.rf, ContinuousTF):
            raise TypeError(f"rf must be a ContinuousTF or None, got {self.rf!r}")
        T = positive("model sample time", self.model.sample_time_s)
        if self.mode == "single-rate":
            dt, m = T, 1
        else:
            dt = positive("fine_step_s", self.fine_step_s)
            m = multiple_of("model sample time", T, dt, "fine_step_s")
        channel = self.model.channel_index(self.fault_channel)
        rf, aaf, fef = self._filters(dt)
        if self.fault_kind == "gain":
            self._check_gain_multiplier(aaf.dc_gain)
        return _Setup(dt, m, channel, rf, aaf, fef, self._params(dt), len(self.model.input_names))

    def _check_gain_multiplier(self, aaf_dc_gain):
        """A gain channel's multiplier 1 + v, v = G_n AaF(nu) between G_n times the switching levels, must
        stay positive (else the injection would flip the sign of the channel it scales)."""
        v = [self.injection_gain * aaf_dc_gain * level for level in self.switching.levels]
        if 1.0 + min(v) <= 0.0:
            raise ValueError(
                f"injection_gain={self.injection_gain!r} with switching levels {self.switching.levels} lets the gain "
                f"channel's injection reach {min(v):.3g} (a multiplier 1 + v of {1.0 + min(v):.3g}): for "
                f"fault_kind='gain' |injection_gain| times the switching level must stay below 1")

    def _validated(self):
        s = self._setup
        return s.dt, s.m, s.channel

    @property
    def substeps(self):
        """Fine steps per model sample (1 in single-rate mode)."""
        return self._setup.m

    @property
    def step_s(self):
        """The estimator's fine step in seconds."""
        return self._setup.dt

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
        p[K.P_GAIN_KIND] = 1.0 if self.fault_kind == "gain" else 0.0
        return p

    def _kernel(self):
        """The model's compiled loop and arguments, rebuilt only when the model's confidences were replaced
        (a fitted FRM swaps its ``R_`` array whenever it learns; other models never change)."""
        key = getattr(self.model, "R_", None)
        cache = self._kernel_cache
        if cache[0] is not key:
            cache[1] = self.model.estimator_kernel()
            cache[0] = key
        return cache[1]

    def with_model(self, model):
        """The same settings around ``model`` (same structure and sample time as this one's model, e.g. the
        same FRM after on-line learning); the discretised filters are shared, not rebuilt."""
        if tuple(model.input_names) != tuple(self.model.input_names) or \
                float(model.sample_time_s) != float(self.model.sample_time_s):
            raise ValueError("with_model needs a model with the same inputs and sample time")
        new = copy.copy(self)
        object.__setattr__(new, "model", model)
        object.__setattr__(new, "_kernel_cache", [_UNSET, None])
        return new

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
            "fault_kind": self.fault_kind,
        }
        return d

    def to_dict(self):
        """Every setting as plain data (filters as their continuous coefficients): :meth:`from_dict` with the
        same model rebuilds an identical estimator."""
        def tf(t):
            return None if t is None else {"num": list(t.num), "den": list(t.den), "label": t.label}

        s = self._setup
        discrete = [{"num": list(f.source.num), "den": list(f.source.den), "dt": float(f.dt), "method": f.method,
                     "b": f.b.tolist(), "a": f.a.tolist(), "zi": f.unit_steady_state().tolist()}
                    for f in (s.rf, s.aaf, s.fef) if f.source is not None]
        return {"c1": float(self.c1), "c2": float(self.c2), "discrete": discrete,
                "switching": {"type": type(self.switching).__name__, **asdict(self.switching)},
                "aaf": tf(self.aaf), "fef": tf(self.fef), "rf": tf(self.rf), "fine_step_s": float(self.fine_step_s),
                "mode": self.mode, "fault_channel": self.fault_channel, "fault_gain": float(self.fault_gain),
                "injection_gain": float(self.injection_gain), "discretisation": self.discretisation,
                "fault_kind": self.fault_kind}

    @classmethod
    def from_dict(cls, model, d):
        """Inverse of :meth:`to_dict`; unknown or missing keys are an error naming them.  The stored
        discrete filter coefficients are reused (the filters are not discretised again).  Settings written
        before the fault kind existed load as ``fault_kind='offset'``."""
        d = {"fault_kind": "offset", **d}
        for f in d.pop("discrete", ()):
            remember_discretisation(ContinuousTF(tuple(f["num"]), tuple(f["den"])), f["dt"], f["method"], f["b"],
                                    f["a"], f.get("zi"))
        expected = {"c1", "c2", "switching", "aaf", "fef", "rf", "fine_step_s", "mode", "fault_channel",
                    "fault_gain", "injection_gain", "discretisation", "fault_kind"}
        if set(d) != expected:
            raise ValueError(f"estimator settings: unknown keys {sorted(set(d) - expected)}, missing keys "
                             f"{sorted(expected - set(d))}")
        sw = dict(d.pop("switching"))
        kind = sw.pop("type", None)
        if kind not in ("SignSwitching", "HysteresisRelay"):
            raise ValueError(f"estimator settings: switching type must be SignSwitching or HysteresisRelay, got {kind!r}")
        switching = (SignSwitching if kind == "SignSwitching" else HysteresisRelay)(**sw)

        def tf(t):
            return None if t is None else ContinuousTF(tuple(t["num"]), tuple(t["den"]), t.get("label", ""))

        return cls(model, switching=switching, aaf=tf(d.pop("aaf")), fef=tf(d.pop("fef")), rf=tf(d.pop("rf")), **d)

    # ------------------------------------------------------------------ state and stepping
    def exog_rows(self, exog, name="exog"):
        """``exog`` as a float array (N, n_inputs), one row per model sample and one column per input of the
        model (a 1-D array for a model of one input), or a mapping of columns by the inputs' names (a dict, a
        DataFrame), taken in the model's order; an error naming the shape (a transposed array too), a missing
        input, or the row and column of a non-finite value."""
        names = tuple(self.model.input_names)
        if hasattr(exog, "keys"):  # a mapping of columns (a dict, a DataFrame): the array takes them in order
            missing = [c for c in names if c not in exog]
            if missing:
                raise ValueError(f"{name}: a mapping of columns lacks the model's input(s) {missing} (has "
                                 f"{list(exog.keys())}); give an array (N, {len(names)}) in the order {names}, or "
                                 "the columns by those names")
            exog = np.column_stack([np.asarray(exog[c], dtype=float) for c in names])
        a = np.asarray(exog, dtype=float)
        if a.ndim == 1 and len(names) == 1:
            a = a.reshape(-1, 1)
        if a.ndim != 2 or a.shape[1] != len(names):
            hint = (" (transposed? rows are samples, columns the inputs)"
                    if a.ndim == 2 and a.shape[0] == len(names) else "")
            raise ValueError(f"{name} must have shape (N, {len(names)}), one column per input {names}, got shape "
                             f"{a.shape}{hint}")
        if not np.isfinite(a).all():
            i, j = (int(k) for k in np.argwhere(~np.isfinite(a))[0])
            raise ValueError(f"{name} must be finite; non-finite value {float(a[i, j])!r} at row {i}, column {names[j]!r}")
        return a

    def initial_state(self, y0, exog0, t0_s=0.0, f_hat0=0.0):
        """State at rest: model in steady state at ``exog0`` and RF at ``y0``.

        With ``f_hat0`` = 0 (default) there is no injection.  Otherwise the estimator starts as if it had
        been estimating a constant fault ``f_hat0`` for a long time: the switching term's mean nu0 =
        f_hat0 D / (G_n FEF(0)) fills the AaF and FEF, the injection G_n AaF(0) nu0 enters the model's fault
        channel (added, or as a factor 1 + v on a gain channel), and the first fault estimate is ``f_hat0``
        (a restart after a gap with f̂ held)."""
        s = self._setup
        exog0 = finite_array("exog0", np.atleast_1d(np.asarray(exog0, dtype=float))).copy()
        if exog0.shape != (s.n_inputs,):
            raise ValueError(f"exog0 must hold one value per input {tuple(self.model.input_names)}, got shape "
                             f"{exog0.shape}")
        y0 = finite_array("y0", [y0])[0]
        f0 = finite_array("f_hat0", [f_hat0])[0]
        nu0 = 0.0
        mem = np.zeros(K.N_MEM)
        if f0 != 0.0:
            nu0 = f0 / (s.params[K.P_FHAT_SCALE] * s.fef.dc_gain)
            v = s.params[K.P_INJECTION_GAIN] * s.aaf.dc_gain * nu0
            if s.channel >= 0:
                exog0[s.channel] = K.inject(exog0[s.channel], v, s.params[K.P_GAIN_KIND])
            mem[K.M_AAF_OUT] = s.aaf.dc_gain * nu0
            mem[K.M_NU_PREV] = nu0
        return EstimatorState(
            model=np.asarray(self.model.initial_state(exog0), dtype=float).copy(),
            rf=s.rf.initial_state(y0), aaf=s.aaf.initial_state(nu0), fef=s.fef.initial_state(nu0), mem=mem,
            t_s=float(t0_s),
        )

    def update(self, y, exog, state, gate=None):
        """Advance over a chunk: ``y`` at the fine step (K*m,), ``exog`` at model instants (K, n_inputs).

        ``gate`` (K,) of bool, optional: per model sample, whether the estimate may integrate.  Where it
        is False the sample is not valid for estimation (no authority of the fault input, outside the
        trained region, a gating condition): the model, RF and output error run on, but the switching
        term, AaF and FEF are held, so neither the injection nor f_hat moves.  ``None``: every sample.

        Returns ``(outputs, new_state)`` where ``outputs`` is a dict of arrays (y_hat, e, s, nu, f_hat), one
        value per fine step, and ``run_off``, one per model sample: where the model's output ran off far outside
        its range (an FRM's loop then holds the estimate there and re-anchors the model on the measurement).  ``state`` is not modified.  Calling ``update`` on consecutive chunks gives
        the same numbers as one call on the whole record (bit for bit: it is the same compiled loop).
        """
        s = self._setup
        exog = self.exog_rows(exog)
        y = np.asarray(y, dtype=float)
        if y.ndim != 1:
            raise ValueError(f"y must be 1-D, got shape {y.shape}")
        if y.shape[0] != exog.shape[0] * s.m:
            raise ValueError(
                f"y must have {s.m} fine steps per model sample: expected {exog.shape[0] * s.m} values, got {y.shape[0]}"
            )
        if not np.isfinite(y).all():
            finite_array("y", y)
        if not isinstance(state, EstimatorState):
            raise TypeError(f"state must be an EstimatorState, got {type(state).__name__}")
        if gate is not None:
            gate = np.ascontiguousarray(gate, dtype=np.bool_)
            if gate.shape != (exog.shape[0],):
                raise ValueError(f"gate must have one value per model sample ({exog.shape[0]}), got shape {gate.shape}")
        new = state.copy()
        kernel, model_arrays, model_scalars = self._kernel()
        n = y.shape[0]
        y_hat, e, sv, nu, f_hat = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        off = np.zeros(exog.shape[0], dtype=np.bool_)
        kernel(
            y, exog, s.m, s.params, new.mem, gate, *model_arrays, new.model, *model_scalars, s.channel,
            s.rf.b, s.rf.a, new.rf, s.aaf.b, s.aaf.a, new.aaf, s.fef.b, s.fef.a, new.fef,
            y_hat, e, sv, nu, f_hat, off,
        )
        out = {"y_hat": y_hat, "e": e, "s": sv, "nu": nu, "f_hat": f_hat, "run_off": off}
        return out, EstimatorState(new.model, new.rf, new.aaf, new.fef, new.mem, state.t_s + n * s.dt)

    def run(self, y, exog, fault=None, t0_s=0.0, state=None):
        """Batch run from rest (or from ``state``): returns an :class:`~incipient.results.EstimationResult`.

        ``fault`` is the true fault at the fine step if known (ground truth for metrics).
        """
        dt, m, _ = self._validated()
        exog = self.exog_rows(exog)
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
            y_hat=out["y_hat"], settings=self.settings(), run_off=np.repeat(out["run_off"], m),
        )
