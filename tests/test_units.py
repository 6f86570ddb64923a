"""The one unit table: every factor against its definition, every reader reading it."""

import math

import pytest

from vehsim import units
from vehsim.io.tir import UNIT_FACTORS
from vehsim.measurements import profiles

#: SI value of one unit from its definition, NIST SP 811 (2008) Appendix B.8/B.9 (written out here,
#: not computed from vehsim): exact values where the definition is exact, else NIST's 7 digits.
DEFINITIONS = {
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "km": 1e3, "in": 2.54e-2, "ft": 3.048e-1, "mile": 1.609344e3},
    "force": {"N": 1.0, "kN": 1e3, "lbf": 4.4482216152605, "kip": 4.4482216152605e3, "kgf": 9.80665,
              "dyn": 1e-5, "ozf": 2.780139e-1},
    "angle": {"rad": 1.0, "deg": 1.745329e-2},
    "mass": {"kg": 1.0, "g": 1e-3, "t": 1e3, "lb": 4.5359237e-1, "klb": 4.5359237e2, "slug": 1.459390e1,
             "oz": 2.834952e-2},
    "time": {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0},
    "speed": {"m/s": 1.0, "km/h": 2.777778e-1, "mph": 4.4704e-1},
    "slip": {"1": 1.0, "%": 1e-2},
}


def test_every_unit_has_its_definition():
    assert {q: list(t) for q, t in units.UNITS.items()} == {q: list(t) for q, t in DEFINITIONS.items()}


@pytest.mark.parametrize("quantity,unit", [(q, u) for q, table in DEFINITIONS.items() for u in table])
def test_factor_matches_its_definition(quantity, unit):
    # NIST rounds the inexact ones to 7 significant digits
    assert units.UNITS[quantity][unit] == pytest.approx(DEFINITIONS[quantity][unit], rel=5e-7)


def test_exact_definitions_are_exact():
    assert units.UNITS["force"]["lbf"] == 0.45359237 * 9.80665 == 4.4482216152605
    assert units.UNITS["length"]["ft"] == pytest.approx(12 * 0.0254, rel=1e-15)
    assert units.UNITS["length"]["mile"] == pytest.approx(5280 * 0.3048, rel=1e-15)
    assert units.UNITS["angle"]["deg"] == math.pi / 180
    assert units.UNITS["speed"]["mph"] == pytest.approx(1609.344 / 3600, rel=1e-15)
    assert units.UNITS["mass"]["slug"] == pytest.approx(4.4482216152605 / 0.3048, rel=1e-15)   # lbf s^2 / ft


def test_every_spelling_names_one_unit_ignoring_case():
    for quantity, table in units.SPELLINGS.items():
        assert set(table.values()) <= set(units.UNITS[quantity]), quantity
        lower = {}
        for spelling, unit in units.spellings(quantity).items():
            assert lower.setdefault(spelling.lower(), unit) == unit, (quantity, spelling)


def test_find_unit_and_conversion():
    assert units.find_unit("KPH", "speed") == ("kph", "km/h")
    assert units.find_unit("furlong/fortnight", "speed") is None
    assert units.conversion_factor("mph", "km/h", "speed") == pytest.approx(1.609344, rel=1e-15)
    with pytest.raises(KeyError, match="unknown angle unit 'grad'"):
        units.si_value("grad", "angle")


def test_tir_and_profiles_read_the_one_table():
    """Both readers take each factor from vehsim.units, angles in their two directions."""
    assert UNIT_FACTORS["FORCE"]["lbf"] == UNIT_FACTORS["FORCE"]["pound_force"] == units.UNITS["force"]["lbf"]
    assert profiles.UNITS["force"]["lbf"] == units.UNITS["force"]["lbf"]
    assert UNIT_FACTORS["ANGLE"]["degree"] == math.pi / 180                   # .tir: to rad
    assert profiles.unit_factor("rad", "angle")[1] == pytest.approx(180 / math.pi, rel=1e-15)  # rig: to deg
    assert profiles.unit_factor("degrees", "angle") == ("degrees", 1.0)
    for dim, table in UNIT_FACTORS.items():
        assert set(table) == {s.lower() for s in units.spellings(dim.lower())}
