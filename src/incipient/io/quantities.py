"""Physical units at the edge: a trend log's units converted to the model's with pint, once, as it is read.

The registry is pint's own, with the building-automation spellings it lacks (``cfm``, ``gpm``,
``fraction``, ``m3/s``) and the ways exports write a unit in a cell (``°F``, ``deg F``, ``%``).  A volume
flow becomes a mass flow only with a stated density (``density_kg_m3``): pint cannot know the air's.
"""

import functools

__all__ = ["unit_registry", "canonical_unit", "check_unit", "convert", "UnitError"]

#: how exports write units, to pint's spelling (matched after trimming, case-sensitive first, then folded)
_ALIASES = {"°F": "degF", "ºF": "degF", "deg F": "degF", "DEG F": "degF", "degF": "degF", "°C": "degC",
            "ºC": "degC", "deg C": "degC", "DEG C": "degC", "degC": "degC", "%": "percent", "% RH": "percent",
            "%RH": "percent", "pct": "percent", "m3/s": "m3/s", "m³/s": "m3/s", "m3/h": "m3/h", "m³/h": "m3/h",
            "CFM": "cfm", "GPM": "gpm", "in. W.C.": "inH2O", "in WC": "inH2O", "inWC": "inH2O", "\"WC": "inH2O",
            # a building-automation point's F and C are degrees (never the farad or the coulomb); gauge pressures
            # convert as pressure differences
            "F": "degF", "C": "degC", "° F": "degF", "° C": "degC", "deg. F": "degF", "deg. C": "degC",
            "psig": "psi", "PSIG": "psi"}

_DEFINITIONS = ("cfm = foot ** 3 / minute", "gpm = gallon / minute", "fraction = [] = frac",
                "m3 = meter ** 3", "inWC = inch_H2O")


class UnitError(ValueError):
    """A unit pint does not know, or a conversion between units of different kinds."""


@functools.cache
def unit_registry():
    """pint's registry with the building-automation units added (built once, on first use)."""
    import pint

    try:  # pint's parsed definitions kept in the user's cache folder: 0.05 s a process instead of 0.35-0.7 s
        ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True, cache_folder=":auto:")
    except Exception:  # pragma: no cover - no writable cache folder, or a damaged cache: parse them again
        ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    for line in _DEFINITIONS:
        ureg.define(line)
    return ureg


def canonical_unit(text):
    """A unit as an export writes it (``°F``, ``%``, ``CFM``) in pint's spelling, or None for no unit."""
    if text is None:
        return None
    t = " ".join(str(text).split())
    if not t:
        return None
    return _ALIASES.get(t) or _ALIASES.get(t.upper()) or t


def check_unit(text, where):
    """The pint unit of ``text``; :class:`UnitError` naming ``where`` (e.g. ``[columns.x] unit``) if unknown."""
    import pint

    try:
        return unit_registry().parse_units(canonical_unit(text))
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError, AttributeError, ValueError,
            TypeError, AssertionError):
        raise UnitError(f"{where}: unknown unit {text!r} (pint spellings, e.g. degF, degC, K, percent, fraction, "
                        "V, cfm, m3/s, kg/s, Pa, inH2O)") from None


def convert(values, unit, model_unit, name, density_kg_m3=None):
    """``values`` (floats, any shape) in ``unit`` as floats in ``model_unit``.

    Temperatures convert as absolute temperatures (55 degF -> 12.78 degC).  A volume flow to a mass flow
    (cfm -> kg/s) needs ``density_kg_m3``; without it, or between other kinds of quantity (degF -> V), a
    :class:`UnitError` names the column ``name`` (if given) and both units."""
    import numpy as np
    import pint

    ureg = unit_registry()
    where = f"[columns.{name}]: " if name else ""
    src = check_unit(unit, f"{where}unit")
    dst = check_unit(model_unit, f"{where}model_unit")
    if src == dst:
        return np.asarray(values, dtype=float)
    q = ureg.Quantity(np.asarray(values, dtype=float), src)
    volume_flow = ureg.parse_units("m3/s").dimensionality
    mass_flow = ureg.parse_units("kg/s").dimensionality
    if q.dimensionality == volume_flow and ureg.Quantity(1.0, dst).dimensionality == mass_flow:
        if density_kg_m3 is None:
            raise UnitError(f"{where}{unit} (a volume flow) -> {model_unit} (a mass flow) needs the "
                            "fluid's density: add density_kg_m3 (e.g. 1.2 for air)")
        q = q * ureg.Quantity(float(density_kg_m3), "kg/m3")
    try:
        return np.asarray(q.to(dst).magnitude, dtype=float)
    except pint.errors.DimensionalityError:
        raise UnitError(f"{where}cannot convert {unit} to {model_unit} (different kinds of quantity)") \
            from None
