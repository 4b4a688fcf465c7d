"""Nine cooling-coil subsystem designs D1-D9 (ours; the paper's Oxford designs are not public).

D1 is the reference: an AHU coil sized from public data (Mitchell & Braun's SM-2-1 example, ASHRAE
825-RP, BOPTEST): 4 kg/s of air (about 3.4 m^3/s, between the SM-2-1 coil's 2.6 kg/s and the 825-RP
coil's 8 kg/s), 3 kg/s of chilled water at 6 degC (BOPTEST's 6 degC, 4.3 kg/s for a 101 kW office
AHU), equal air- and water-side conductances (the SM-2-1 split) of 35 kW/K, i.e. UA = 17.5 kW/K
(825-RP: about 17 kW/K).  At 32 degC / 40 % inlet air it delivers about 120 kW wet at full flow and
reaches 11.3 degC, so the paper's 12-30 degC set points are in reach.  Actuator stroke 120 s (Modelica
default), sensor lag 30 s (825-RP), valve R = 40, N = 0.5.

The others vary one or two things each, as a design family does: coil size (UA), flows, side split,
valve authority and rangeability, actuator and sensor speed.  D3 is the paper's "different design" for
Model B: a smaller, shallower coil (UA 60 %) with more air, a low-authority valve and a slower actuator,
so a model trained on D1 mis-predicts it everywhere (see tests).
"""

from dataclasses import dataclass, field, replace

from .actuator import Actuator
from .coil import Coil
from .controller import PIController
from .sensor import TemperatureSensor
from .valve import MixingValve

__all__ = ["CoilDesign", "DESIGNS", "get_design"]


@dataclass(frozen=True)
class CoilDesign:
    name: str
    coil: Coil
    valve: MixingValve = field(default_factory=MixingValve)
    actuator: Actuator = field(default_factory=Actuator)
    sensor: TemperatureSensor = field(default_factory=TemperatureSensor)
    controller: PIController = field(default_factory=PIController)
    rationale: str = ""


_D1_COIL = Coil(m_air_nom_kg_s=4.0, m_water_nom_kg_s=3.0, ha_air_nom_w_k=35_000.0, ha_water_nom_w_k=35_000.0)
_D1 = CoilDesign("D1", _D1_COIL, rationale="reference AHU coil (module docstring)")


def _variant(name, rationale, coil=None, **parts):
    return replace(_D1, name=name, coil=replace(_D1_COIL, **(coil or {})), rationale=rationale, **parts)


DESIGNS = {
    "D1": _D1,
    "D2": _variant("D2", "larger coil (6 rows): both conductances x 1.3",
                   coil={"ha_air_nom_w_k": 45_500.0, "ha_water_nom_w_k": 45_500.0}),
    "D3": _variant("D3", "smaller, shallower coil (UA 60 %) with 10 % more air, low-authority valve (0.25, "
                         "R 30), slower actuator (150 s): the Model B plant",
                   coil={"m_air_nom_kg_s": 4.4, "ha_air_nom_w_k": 21_000.0, "ha_water_nom_w_k": 21_000.0,
                         "time_constant_s": 20.0},
                   valve=MixingValve(rangeability=30.0, authority=0.25), actuator=Actuator(stroke_time_s=150.0)),
    "D4": _variant("D4", "air-side-limited split: air hA half the water hA (ratio 0.5, the low end)",
                   coil={"ha_air_nom_w_k": 23_300.0, "ha_water_nom_w_k": 46_700.0}),
    "D5": _variant("D5", "higher water flow (4.3 kg/s, BOPTEST) through the same coil",
                   coil={"m_water_nom_kg_s": 4.3}),
    "D6": _variant("D6", "high-authority valve (0.8) with R 50", valve=MixingValve(rangeability=50.0, authority=0.8)),
    "D7": _variant("D7", "fast actuator (60 s stroke) and fast sensor (10 s)", actuator=Actuator(stroke_time_s=60.0),
                   sensor=TemperatureSensor(tau_s=10.0)),
    "D8": _variant("D8", "heavier coil: metal/water time constant 40 s, counter-flow circuiting",
                   coil={"time_constant_s": 40.0, "configuration": "counter-flow"}),
    "D9": _variant("D9", "smaller unit: 3 kg/s air, 2.3 kg/s water, conductances x 0.75",
                   coil={"m_air_nom_kg_s": 3.0, "m_water_nom_kg_s": 2.3, "ha_air_nom_w_k": 26_250.0,
                         "ha_water_nom_w_k": 26_250.0}),
}


def get_design(name):
    """Design by name ('D1'..'D9'); an unknown name is an error listing the known ones."""
    if isinstance(name, CoilDesign):
        return name
    try:
        return DESIGNS[str(name).upper()]
    except KeyError:
        raise ValueError(f"unknown design {name!r}; known designs: {', '.join(DESIGNS)}") from None
