"""What a monitor needs to say whether its estimates mean something: the validity rule, the band and the
reachable range of f_hat, kept with a fitted model and carried by the monitor's spec."""

from dataclasses import dataclass

import numpy as np

from .band import FaultBand
from .bias_map import BiasMap
from .saturation import at_limit, limit_sides, reachable_range
from .validity import ValidityRule, settling_times, validity_with_history

__all__ = ["EstimateTrust"]


@dataclass(frozen=True)
class EstimateTrust:
    """The validity rule, the band calibrated on fault-free data (None when it was not, or was for other
    estimator settings) and f_hat's reachable range; settling times in seconds (after a start, after a
    restart with f_hat held); the bias map the band was calibrated with (:mod:`.bias_map`; None: f_hat
    as the estimator gives it).  The map stands and falls with the band: both are the fitted settings'."""

    rule: ValidityRule
    band: FaultBand | None
    reachable: tuple
    settle_start_s: float
    settle_restart_s: float
    bias_map: BiasMap | None = None
    band_without_map: FaultBand | None = None

    @classmethod
    def for_estimator(cls, estimator, rule, band=None, bias_map=None, band_without_map=None):
        start, restart = settling_times(estimator, rule)
        keep = band is not None and bias_map is not None
        return cls(rule, band, reachable_range(estimator), start, restart, bias_map if keep else None,
                   (band_without_map or band) if keep else None)

    @classmethod
    def from_fit(cls, trust, estimator):
        """From the ``trust`` entry a fit stored (:meth:`FitReport.trust_dict`), for ``estimator``: the band
        is kept only if the estimator's reachable range is the one it was calibrated with (the same
        injection scaling); returns None when the fit stored no validity rule."""
        if not trust or trust.get("rule") is None:
            return None
        rule = ValidityRule.from_dict(trust["rule"])
        other_channel = rule.channel != estimator.fault_channel or rule.fault_kind != estimator.fault_kind or \
            np.sign(rule.expected_sign) != np.sign(estimator.injection_gain)
        if other_channel:
            rule = ValidityRule(estimator.fault_channel, float(np.sign(estimator.injection_gain)), None,
                                rule.min_coverage, rule.settle_start_multiple, rule.settle_restart_multiple,
                                rule.conditions, estimator.fault_kind, integrating=rule.integrating)
        # a band belongs to the fault channel and the reachable range it was calibrated with
        band = FaultBand.from_dict(trust["band"]) if trust.get("band") and not other_channel else None
        stored = trust.get("reachable")
        if band is not None and (stored is None or not np.allclose(stored, reachable_range(estimator))):
            band = None
        return cls.for_estimator(estimator, rule, band, _bias_map(trust), _band_without_map(trust))

    def to_dict(self):
        return {"rule": self.rule.to_dict(), "band": None if self.band is None else self.band.to_dict(),
                "reachable": list(self.reachable),
                "bias_map": None if self.bias_map is None else self.bias_map.to_dict(),
                "band_without_map": None if self.band_without_map is None else self.band_without_map.to_dict()}

    @classmethod
    def from_dict(cls, d, estimator):
        rule = ValidityRule.from_dict(d["rule"])
        band = None if d.get("band") is None else FaultBand.from_dict(d["band"])
        return cls.for_estimator(estimator, rule, band, _bias_map(d), _band_without_map(d))

    def gate(self, model, y, exog, prefix_y, prefix_exog, extra):
        """The estimator's gate over rows ``y`` (N,), ``exog`` (N, n_inputs) after the lag history
        ``prefix_y``/``prefix_exog`` (the last rows before them; the first row is repeated where fewer than
        max_lag are given); ``extra`` the conditions' columns over the rows."""
        return validity_with_history(model, self.rule, y, exog, prefix_y, prefix_exog, extra)["gate"]

    def at_limit(self, f_hat):
        return at_limit(f_hat, self.reachable)

    def band_in_use(self, learned=False):
        """The band estimates carry: the fit's, or where ``learned`` (a model an MI update learned is in use,
        and the bias map no longer applies) the one calibrated without the map, where there is one."""
        return self.band_without_map if learned and self.band_without_map is not None else self.band

    def bounds(self, f_hat, f_hat_model=None, without_map=None):
        """(f_hat_lo, f_hat_hi): f_hat -+ the band's half-width, NaN without a band.  Where the estimator's
        own f_hat (``f_hat_model``, before the bias map; default ``f_hat``) sits at an edge of its reachable
        range (:meth:`at_limit`) the band is open on that side (+-inf): the estimate is the estimator's limit
        there, so the fault is at least f_hat_lo (at the upper edge) and nothing bounds it above.  Where
        ``without_map`` (samples where the bias map is not applied: a learned model in use) the half-width
        is the band calibrated without the map."""
        if self.band is None:
            nan = np.full(len(f_hat), np.nan)
            return nan, nan
        f = np.asarray(f_hat, dtype=float)
        half = self.band.half_width
        if without_map is not None and np.any(without_map):
            half = np.where(without_map, self.band_in_use(learned=True).half_width, half)
        lo, hi = f - half, f + half
        low, high = limit_sides(f_hat if f_hat_model is None else f_hat_model, self.reachable)
        lo[low] = -np.inf
        hi[high] = np.inf
        return lo, hi


def _bias_map(d):
    m = (d or {}).get("bias_map")  # absent in models and units written before the map
    return None if m is None else BiasMap.from_dict(m)


def _band_without_map(d):
    b = (d or {}).get("band_without_map")
    return None if b is None else FaultBand.from_dict(b)
