"""The one unit table of every reader (``.tir`` files, imported rig files): each factor once.

:data:`UNITS` gives, per quantity, the SI value of one of each unit, derived from the unit's
definition (NIST SP 811, Appendix B: the inch is 0.0254 m and the avoirdupois pound 0.45359237 kg
exactly, standard gravity 9.80665 m/s^2, so 1 lbf = 4.4482216152605 N). :data:`SPELLINGS` maps the
other ways files write a unit to its name in :data:`UNITS`; matching ignores case. A reader that
meets a new spelling adds it there, e.g. ``SPELLINGS["slip"]["unitless"] = "1"``.

A reader converts to SI with :func:`si_value`, or to another unit of the same quantity (vehsim's
``slip_angle_deg`` column is in degrees) with :func:`conversion_factor`:

>>> si_value("lbf", "force")
4.4482216152605
>>> conversion_factor("kph", "m/s", "speed") * 3.6
1.0
>>> round(conversion_factor("rad", "deg", "angle"), 6)
57.29578
"""

from __future__ import annotations

import math

__all__ = ["UNITS", "SPELLINGS", "SI_UNITS", "find_unit", "spellings", "si_value", "conversion_factor"]

# definitions (NIST SP 811, Appendix B; exact unless noted)
INCH_M = 0.0254                       # international inch (1959)
FOOT_M = 0.3048                       # 12 in
MILE_M = 1609.344                     # 5280 ft
POUND_KG = 0.45359237                 # avoirdupois pound (1959)
STANDARD_GRAVITY_MPS2 = 9.80665       # 3rd CGPM (1901)
POUND_FORCE_N = POUND_KG * STANDARD_GRAVITY_MPS2
HOUR_S = 3600.0

#: Quantity -> {unit: SI value of one unit}, SI unit first (:data:`SI_UNITS`).
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "km": 1e3, "in": INCH_M, "ft": FOOT_M, "mile": MILE_M},
    "force": {"N": 1.0, "kN": 1e3, "lbf": POUND_FORCE_N, "kip": 1e3 * POUND_FORCE_N, "kgf": STANDARD_GRAVITY_MPS2,
              "dyn": 1e-5, "ozf": POUND_FORCE_N / 16},
    "angle": {"rad": 1.0, "deg": math.pi / 180},
    "mass": {"kg": 1.0, "g": 1e-3, "t": 1e3, "lb": POUND_KG, "klb": 1e3 * POUND_KG,
             "slug": POUND_FORCE_N / FOOT_M, "oz": POUND_KG / 16},     # slug: 1 lbf s^2/ft
    "time": {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": HOUR_S},
    "speed": {"m/s": 1.0, "km/h": 1e3 / HOUR_S, "mph": MILE_M / HOUR_S},
    "slip": {"1": 1.0, "%": 1e-2},
}

#: Quantity -> {other spelling: unit in :data:`UNITS`} (names as MSC Adams, MF-Tool, TTC and TYDEX write them).
SPELLINGS: dict[str, dict[str, str]] = {
    "length": {"meter": "m", "meters": "m", "metre": "m", "millimeter": "mm", "millimeters": "mm",
               "millimetre": "mm", "centimeter": "cm", "centimeters": "cm", "centimetre": "cm",
               "kilometer": "km", "kilometre": "km", "inch": "in", "inches": "in", "foot": "ft", "feet": "ft",
               "miles": "mile"},
    "force": {"newton": "N", "newtons": "N", "kilonewton": "kN", "kilonewtons": "kN", "pound_force": "lbf",
              "kpound_force": "kip", "kilogram_force": "kgf", "dyne": "dyn", "ounce_force": "ozf"},
    "angle": {"radian": "rad", "radians": "rad", "degree": "deg", "degrees": "deg"},
    "mass": {"kilogram": "kg", "kilograms": "kg", "gram": "g", "grams": "g", "megagram": "t", "tonne": "t",
             "pound_mass": "lb", "lbm": "lb", "kpound_mass": "klb", "ounce_mass": "oz"},
    "time": {"second": "s", "seconds": "s", "sec": "s", "millisecond": "ms", "milliseconds": "ms",
             "minute": "min", "minutes": "min", "hour": "h", "hours": "h"},
    "speed": {"mps": "m/s", "kph": "km/h", "kmh": "km/h"},
    "slip": {"-": "1", "fraction": "1", "percent": "%"},
}

#: The SI unit of each quantity (the first of its :data:`UNITS`).
SI_UNITS = {quantity: next(iter(table)) for quantity, table in UNITS.items()}


def spellings(quantity: str) -> dict[str, str]:
    """Every accepted spelling of a unit of ``quantity`` -> its unit in :data:`UNITS`, units first."""
    return {**{unit: unit for unit in UNITS[quantity]}, **SPELLINGS.get(quantity, {})}


def find_unit(text: str, quantity: str) -> tuple[str, str] | None:
    """``(spelling as in the tables, unit in UNITS)`` of ``text`` ignoring case, or None if unknown.

    Parameters
    ----------
    text : str
        A unit as a file writes it (``"KPH"``, ``"degrees"``).
    quantity : str
        A key of :data:`UNITS` (``"speed"``, ``"angle"``, ...).

    Returns
    -------
    tuple of str or None
        ``("kph", "km/h")`` for ``"KPH"``; None for a unit the tables do not know.
    """
    for spelling, unit in spellings(quantity).items():
        if spelling == text or spelling.lower() == str(text).lower():
            return spelling, unit
    return None


def si_value(text: str, quantity: str) -> float:
    """SI value of one ``text`` (any spelling of :func:`spellings`); KeyError naming the known units."""
    found = find_unit(text, quantity)
    if found is None:
        raise KeyError(f"unknown {quantity} unit {text!r}; known: {', '.join(spellings(quantity))}")
    return UNITS[quantity][found[1]]


def conversion_factor(text: str, to: str, quantity: str) -> float:
    """Factor that turns a value in unit ``text`` into one in unit ``to`` (both of ``quantity``)."""
    return si_value(text, quantity) / si_value(to, quantity)
