"""The finned-tube cooling coil: eps-NTU, dry or wet (equations: ``incipient.kernels.coil``)."""

from dataclasses import dataclass

from ..._validate import in_range, non_negative, positive
from ...kernels import coil as K
from .psychrometrics import STANDARD_PRESSURE_PA, saturation_tables

__all__ = ["Coil", "CONFIGURATIONS"]

CONFIGURATIONS = {"counter-flow": 0, "cross-flow": 1}


@dataclass(frozen=True)
class Coil:
    """Finned-tube cooling coil: nominal flows and side conductances (W/K) with flow exponents
    hA_air ~ (m_a/m_a,nom)^0.8, hA_water ~ (m_w/m_w,nom)^0.85 (Modelica Buildings HADryCoil; EnergyPlus),
    linear below ``regularisation_ratio`` of nominal flow; ``time_constant_s`` of the lumped metal/water
    capacitance (C / (2 UA); 10-40 s for a 4-row AHU coil); heat-exchanger ``configuration``."""

    m_air_nom_kg_s: float
    m_water_nom_kg_s: float
    ha_air_nom_w_k: float
    ha_water_nom_w_k: float
    n_air: float = 0.8
    n_water: float = 0.85
    regularisation_ratio: float = 0.05
    time_constant_s: float = 30.0
    configuration: str = "cross-flow"

    def __post_init__(self):
        for name in ("m_air_nom_kg_s", "m_water_nom_kg_s", "ha_air_nom_w_k", "ha_water_nom_w_k",
                     "time_constant_s"):
            positive(name, getattr(self, name))
        in_range("n_air", self.n_air, 0.0, 1.5)
        in_range("n_water", self.n_water, 0.0, 1.5)
        in_range("regularisation_ratio", self.regularisation_ratio, 1e-4, 0.5)
        if self.configuration not in CONFIGURATIONS:
            raise ValueError(f"configuration must be one of {list(CONFIGURATIONS)}, got {self.configuration!r}")

    def steady_state(self, m_air_kg_s, m_water_kg_s, t_ai_degc, w_ai, t_wi_degc, pressure_pa=STANDARD_PRESSURE_PA,
                     ua_air_factor=1.0):
        """Steady duty and outlet states (dry or wet, the larger duty) for the given flows and inlets.

        Returns a dict: ``q_w`` (W, > 0 cooling), ``t_ao_degc``, ``w_ao``, ``t_wo_degc``, ``t_surface_degc``,
        ``wet``.  ``ua_air_factor`` scales the air-side conductance (fouling resistance)."""
        positive("m_air_kg_s", m_air_kg_s)
        non_negative("m_water_kg_s", m_water_kg_s)
        if not t_wi_degc < t_ai_degc:
            raise ValueError(f"t_wi_degc = {t_wi_degc!r} must be below t_ai_degc = {t_ai_degc!r}")
        in_range("w_ai", w_ai, 0.0, 0.05)
        ua_a = ua_air_factor * K.conductance(self.ha_air_nom_w_k, m_air_kg_s / self.m_air_nom_kg_s, self.n_air,
                                             self.regularisation_ratio)
        ua_w = K.conductance(self.ha_water_nom_w_k, m_water_kg_s / self.m_water_nom_kg_s, self.n_water,
                             self.regularisation_ratio)
        if m_water_kg_s == 0.0:
            return {"q_w": 0.0, "t_ao_degc": float(t_ai_degc), "w_ao": float(w_ai), "t_wo_degc": float(t_wi_degc),
                    "t_surface_degc": float(t_ai_degc), "wet": False}
        q, t_ao, w_ao, t_wo, t_surf, wet = K.coil_steady_state(
            float(m_air_kg_s), float(m_water_kg_s), float(t_ai_degc), float(w_ai), float(t_wi_degc), ua_a, ua_w,
            CONFIGURATIONS[self.configuration], *saturation_tables(pressure_pa).arrays())
        return {"q_w": q, "t_ao_degc": t_ao, "w_ao": w_ao, "t_wo_degc": t_wo, "t_surface_degc": t_surf,
                "wet": bool(wet)}
