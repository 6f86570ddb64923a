"""Snow materials: Table 2.1 and the rebuilt plate-loading curves of Fig. 2.2."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vehsim import _thesis_data as thesis
from vehsim.snow import G, KGF_PER_CM2_IN_PA, SNOW_TYPES, SnowMaterial, get_snow, penetration_resistance_points


@pytest.mark.parametrize("name", SNOW_TYPES)
def test_table_2_1_cohesion_and_friction_angle_reproduced(name):
    _, _, c_printed_kgf_m2, phi_printed_deg = thesis.VANE_CONE_FIT_KPA[name]
    snow = get_snow(name)
    assert abs(snow.cohesion_Pa / G - c_printed_kgf_m2) < 0.01
    assert abs(np.rad2deg(snow.friction_angle_rad) - phi_printed_deg) < 0.005


@pytest.mark.parametrize("name", SNOW_TYPES)
def test_curve_passes_through_every_block_point_except_the_30mm_typo(name):
    snow = get_snow(name)
    for depth_mm, row in thesis.SIGMA_H_BLOCK_KGF_CM2.items():
        value = float(snow.penetration_resistance(depth_mm * 1e-3))
        expected = row[name] * KGF_PER_CM2_IN_PA
        if depth_mm == 30:
            # the source's 30 mm row equals its 20 mm row: a monotone curve must lie above it
            assert value > expected
        else:
            assert_allclose(value, expected, rtol=1e-12)


@pytest.mark.parametrize("name", SNOW_TYPES)
def test_curve_passes_through_the_appendix_void_readings_it_keeps(name):
    """``sigma_h_void`` is sigma_c at a compression of depth - H (H = 8.5 mm): D7's 11.5 and 16.5 mm
    readings are the only ones between its 10 and 20 mm block points (docs/tires.md, "Snow braking
    written twice"). A reading the monotonicity rule drops must be listed as excluded."""
    snow = get_snow(name)
    _, _, excluded = penetration_resistance_points(name)
    for depth_mm, row in thesis.SIGMA_H_VOID_KGF_CM2.items():
        h = (depth_mm - thesis.GEOMETRY["void_depth_mm"]) * 1e-3
        expected = row[name] * KGF_PER_CM2_IN_PA
        if any(abs(x - h) < 1e-12 and abs(y - expected) < 1e-6 * expected for x, y in excluded):
            continue
        assert_allclose(float(snow.penetration_resistance(h)), expected, rtol=1e-12)
    if name == "D7":
        assert_allclose(float(snow.penetration_resistance(0.0115)) / KGF_PER_CM2_IN_PA, 1.01075, rtol=1e-12)


@pytest.mark.parametrize("name", SNOW_TYPES)
def test_curve_is_monotone_and_starts_at_zero(name):
    snow = get_snow(name)
    h = np.linspace(0, snow.max_tabulated_depth_m, 2001)
    sigma = snow.penetration_resistance(h)
    assert sigma[0] == 0
    assert np.all(np.diff(sigma) > 0)
    integral = snow.penetration_resistance_integral(h)
    assert_allclose(integral[-1], np.trapezoid(sigma, h), rtol=1e-5)


def test_inconsistent_hand_read_points_are_excluded_not_silently_used():
    h, sigma, excluded = penetration_resistance_points("D14")
    assert np.all(np.diff(h) > 0) and np.all(np.diff(sigma) > 0)
    excluded_h_mm = {round(x * 1e3, 2) for x, _ in excluded}
    assert 4.5 in excluded_h_mm  # sigma_c(4.5 mm) = 0.1585 lies below sigma_c(1.8 mm) = 0.15 ... 0.41


def test_unknown_snow_type_names_the_choices():
    with pytest.raises(ValueError, match="D7"):
        get_snow("D5")


def test_depth_beyond_the_curve_is_an_error_not_an_extrapolation():
    with pytest.raises(ValueError, match="40 mm"):
        get_snow("D7").penetration_resistance(0.05)


def test_nan_penetration_depth_is_an_error():
    with pytest.raises(ValueError, match="NaN"):
        get_snow("D7").penetration_resistance(np.nan)


def test_friction_angle_in_degrees_is_rejected():
    with pytest.raises(ValueError, match="radians"):
        SnowMaterial("x", 1e3, 19.2, 400.0, (0.0, 0.01), (0.0, 1e4))
