"""The fault channel checked at fit time: does the identified model see the fault input, and which way?

The sliding-mode observer (Eq. 10) drives the model output toward the measured output through the
injection on the fault channel; that works only where a positive injection raises the model output, i.e.
where the model's local steady-state gain from the channel to the output has the sign of the injection
gain G_n.  Least squares on closed-loop data can identify that sensitivity with the wrong sign, or none
(the controller moves the input to cancel the output's changes).  :func:`check_fault_channel` measures the
gain at every sample of the training data (:meth:`FuzzyRelationalModel.local_gains`).

For a gain channel (``kind='gain'``: the fault scales the channel, x = x_0 (1 + D f), and the injection
multiplies it by 1 + v) the quantity is the sensitivity of the output to that factor,
:func:`channel_sensitivity`: d y / d u times u for an input, y for the output.  It is d y / d f divided
by the constant D, so its sign is the injection's to check and its size the authority; a gain channel on
an input that sits at zero has none.

An integrating plant (a tank, a store with small losses) has no steady-state gain: its model's output lags
sum to one or more, and the gain above is undefined there.  With ``integrating=True`` (``[validity]
integrating``, default off) such a sample's gain is taken as unbounded, with the sign of the input's
one-step effect (the sum over its lags of d y(k) / d u(k - l)): a sustained step of the input then drives
the output without end in that direction, and that sign is what the injection needs
(:func:`channel_gain`).  Off, those samples have no authority, which is right for a plant that settles and
a model that failed to identify it.
"""

import warnings
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["ChannelCheck", "FaultChannelError", "TrustWarning", "check_fault_channel", "channel_sensitivity",
           "channel_gain"]


class FaultChannelError(ValueError):
    """The model's sensitivity to the fault input has the wrong sign (or none) over most of the data."""


class TrustWarning(UserWarning):
    """Something that limits what an estimate means (weak authority, saturation, a model no better than a
    linear one); the estimate is still produced."""


#: a gain below this fraction of the largest over the record is rounding noise, not an effect
_ROUNDOFF = 1e-9


@dataclass(frozen=True)
class ChannelCheck:
    """Local steady-state gain of the model output to the fault channel over the visited samples.

    ``typical_gain``: median |gain| (output units per channel unit) over the samples where the model gives
    the input any effect (|gain| above :data:`_ROUNDOFF` of the largest: with the fan off and the valve
    shut, or an input clipped, the gain is zero or rounding noise, and where such samples are the majority
    the median of all would be that noise, a floor of nothing); the fractions are of the samples:
    ``agree`` (sign of the injection gain and at least ``weak_fraction`` of typical), ``weak`` (below it),
    ``reversed`` (the other sign, not weak), ``unstable`` (locally non-stable model, gain undefined)."""

    channel: str
    expected_sign: float
    median_gain: float
    typical_gain: float
    fraction_agree: float
    fraction_weak: float
    fraction_reversed: float
    fraction_unstable: float
    weak_fraction: float
    n_samples: int

    def to_dict(self):
        return asdict(self)

    @classmethod
    def from_dict(cls, d):
        return cls(**d)

    @property
    def authority_floor(self):
        """The |gain| below which a sample has no authority: ``weak_fraction`` of the typical gain."""
        return self.weak_fraction * self.typical_gain


def channel_gain(terms, integrating=False):
    """Per sample, the steady-state gain of :class:`~incipient.models.fuzzy_relational.LocalTerms` ``terms``;
    with ``integrating``, where it is undefined (the output lags sum to one or more) +-inf with the sign of
    the input's one-step effect (0 where that effect is rounding noise: no authority)."""
    gain = terms.gain
    if not integrating or terms.direct is None:
        return gain
    direct = np.asarray(terms.direct, dtype=float)
    big = np.max(np.abs(direct[np.isfinite(direct)]), initial=0.0)
    acts = np.abs(direct) > _ROUNDOFF * big
    open_loop = ~np.isfinite(gain) & np.isfinite(direct) & (np.asarray(terms.feedback) >= 1.0)
    return np.where(open_loop, np.where(acts, np.sign(direct) * np.inf, 0.0), gain)


def channel_sensitivity(model, data, channel, kind="offset", gain=None, integrating=False):
    """Per sample of ``data`` (rows max_lag..), the model output's steady-state sensitivity to a unit
    injection on ``channel``: for ``kind='offset'`` d y / d x (:meth:`FuzzyRelationalModel.local_gains`);
    for ``kind='gain'`` (x (1 + v)) d y / d u * u on an input (u at its nearest lag in the model, the value
    the injection scales) and the output y itself on 'output' (y (1 + v)).  Multiplied by D it is
    d y / d f.  ``gain``: the model's local gains over ``data`` when already computed (e.g. by
    :func:`channel_gain` of :meth:`FuzzyRelationalModel.local_terms`); ``integrating``: see
    :func:`channel_gain` (+-inf where the model does not settle)."""
    if gain is None:
        gain = channel_gain(model.local_terms(data, channel), integrating) if integrating else \
            model.local_gains(data, channel)[0]
    if kind == "offset":
        return gain
    if kind != "gain":
        raise ValueError(f"fault kind must be 'offset' or 'gain', got {kind!r}")
    L = model.max_lag
    if channel == "output":
        return np.asarray(data[model.output], dtype=float)[L:]
    # u at the channel's nearest lag in the model (lag 1 in the usual structure): the steady-state gain
    # times the value the injection scales
    lag = min(l for v, l in model.antecedents if v == channel)
    u = np.asarray(data[channel], dtype=float)
    u = u[L - lag:u.size - lag]
    # an input at zero has no authority whatever the gain (0, weak: not an undefined or unbounded gain)
    with np.errstate(invalid="ignore"):
        return np.where(u == 0.0, 0.0, gain * u)


def check_fault_channel(model, data, channel, injection_gain, weak_fraction=0.1, min_agree=0.1,
                        warn_fraction=0.1, masks=None, kind="offset", integrating=False):
    """Measure the fault channel's sign and size over ``data`` (a record or list of segments).

    Raises :class:`FaultChannelError` when, among the samples where the input has an effect (not weak),
    the gain's sign disagrees with ``injection_gain`` more often than it agrees, or when it agrees on less
    than ``min_agree`` (10 %) of all samples (no authority anywhere); warns (:class:`TrustWarning`) with the
    fractions when more than ``warn_fraction`` (10 %) of the samples are weak or reversed.  ``masks``: per
    segment, the samples (rows max_lag..) to judge, e.g. where the validity conditions hold (default all).
    ``kind``: the fault channel's kind, 'offset' or 'gain' (:func:`channel_sensitivity`); ``integrating``:
    an integrating plant, whose samples without a steady-state gain are judged by the sign of the input's
    one-step effect (:func:`channel_gain`).  Returns a :class:`ChannelCheck`."""
    segs = list(data) if isinstance(data, (list, tuple)) else [data]
    gains = [channel_sensitivity(model, s, channel, kind, integrating=integrating) for s in segs]
    if masks is not None:
        gains = [g[np.asarray(m, dtype=bool)] for g, m in zip(gains, masks)]
    gains = np.concatenate(gains)
    if gains.size == 0:
        raise FaultChannelError(f"no training sample to judge the fault channel {channel!r} on (the validity "
                                "conditions hold nowhere in the training data)")
    sign = float(np.sign(injection_gain))
    defined = ~np.isnan(gains)  # +-inf: an integrating plant's unbounded gain (integrating=True)
    n = gains.size
    if not defined.any():
        raise FaultChannelError(f"the model's gain to the fault channel {channel!r} is undefined everywhere "
                                "(the identified model does not settle locally: for an integrating plant, a tank "
                                "or a store, set [validity] integrating = true)")
    g = gains[defined]
    size = np.abs(g)
    finite = np.isfinite(g)
    bounded = size[finite]
    moving = bounded[bounded > _ROUNDOFF * bounded.max()] if bounded.size else bounded
    typical = float(np.median(moving)) if moving.size else 0.0
    # without a typical gain every bounded one is noise; an unbounded one (integrating) is never weak
    weak = size < weak_fraction * typical if typical > 0 else finite
    agree = (np.sign(g) == sign) & ~weak
    rev = (np.sign(g) == -sign) & ~weak
    median = float(np.median(g[finite])) if finite.any() else float(np.sign(np.median(g)) * np.inf)
    check = ChannelCheck(str(channel), sign, median, typical, float(agree.sum() / n),
                         float(weak.sum() / n), float(rev.sum() / n), float((~defined).sum() / n),
                         float(weak_fraction), int(n))
    if check.fraction_reversed >= check.fraction_agree or check.fraction_agree < min_agree:
        shares = (f"reversed on {100 * check.fraction_reversed:.0f} %, near zero on "
                  f"{100 * check.fraction_weak:.0f} %, undefined on {100 * check.fraction_unstable:.0f} %")
        sign_fails = 0.0 < check.fraction_reversed >= check.fraction_agree  # more reversed than agreeing
        if not sign_fails and check.fraction_unstable >= check.fraction_weak:
            # too few samples agree, mostly for want of a steady-state gain at all: the sign is not what failed
            raise FaultChannelError(
                f"the fault channel {channel!r}: the model's steady-state gain from that input to the output is "
                f"undefined on {100 * check.fraction_unstable:.0f} % of the training samples, where the model's "
                "output lags sum to one or more (the model does not settle: an integrating plant, such as a tank "
                "or a store with small losses, or a model that did not identify the losses); its sign agrees on "
                f"only {100 * check.fraction_agree:.0f} % ({shares}; median gain {check.median_gain:.3g} per unit). "
                "The validity rule judges the fault input's authority by that gain. For a plant that integrates "
                "(its output drifts without end under a sustained input), set [validity] integrating = true: "
                "such samples are then judged by the sign of the input's one-step effect. Where the plant does "
                "settle, a longer or more varied fault-free record lets the fit identify its losses. [validity] "
                "conditions that hold where the input acts (e.g. a heater on) judge only those samples "
                "(docs/trust.md, point 5)")
        if not sign_fails:  # the sign holds where the input acts, but too few samples do
            raise FaultChannelError(
                f"the fault channel {channel!r}: the input has the injection's sign of effect on only "
                f"{100 * check.fraction_agree:.0f} % of the training samples, fewer than the "
                f"{100 * min_agree:.0f} % needed ({shares}; median gain {check.median_gain:.3g} per unit): the "
                "input is at zero or without effect on most of them (a heater or a pump that is off most of the "
                "time, a valve shut). A [validity] condition that holds where it acts (e.g. 'heater_on >= 0.5') "
                "judges only those samples (docs/trust.md, point 5)")
        raise FaultChannelError(
            f"the fault channel {channel!r}: the injection's sign ({sign:+.0f}: [fault] injection_sign, or the sign "
            f"of injection_gain) needs the model output to {'rise' if sign > 0 else 'fall'} as that input rises, but "
            f"the identified gain has that sign on only {100 * check.fraction_agree:.0f} % of the "
            f"training samples (median gain {check.median_gain:.3g} per unit; {shares}). Check that sign, "
            "or the data: neither closed-loop data whose controller cancels the fault input's "
            "effect nor data in which that input does not move identify it. In closed loop an actuator's offset "
            "shows in the command: a model of the command (output = the command, the fault on the output with "
            "gain -1) may see it (docs/trust.md, 'Closed loop')")
    bad = check.fraction_weak + check.fraction_reversed + check.fraction_unstable
    if bad > warn_fraction:
        warnings.warn(f"the fault channel {channel!r} has little or reversed authority on {100 * bad:.0f} % of the "
                      f"training samples (near zero {100 * check.fraction_weak:.0f} %, reversed "
                      f"{100 * check.fraction_reversed:.0f} %, unstable {100 * check.fraction_unstable:.0f} %): "
                      "estimates there are flagged not valid", TrustWarning, stacklevel=2)
    return check
