"""The brush and digging laws' norm |sigma / sigma_limit| as a square root (not np.hypot): the same
forces as a hypot-based reading of Eq. (4.24)-(4.29) written here, at ordinary and extreme slips."""

import math

import numpy as np
import pytest

from vehsim.tires.brush import brush_law

MU_S, MU_K, CX, CY, FZ = 0.45, 0.38, 12.0, 9.0, 4000.0


def _reference(sx, sy):
    """Eq. (4.24)-(4.29) with math.hypot for the norm, one point at a time, in the law's order of
    operations (so that where the two norms agree, the forces agree to the bit)."""
    norm = math.hypot(sx, sy)
    cos_b, sin_b = (sx / norm, sy / norm) if norm > 0 else (0.0, 0.0)
    psi = min(math.hypot(CX * sx, CY * sy) / (3.0 * MU_S), 1.0)
    sliding = MU_K * FZ * psi ** 2 * (3.0 - 2.0 * psi)
    adhesion = FZ * (1.0 - psi) ** 2
    return -cos_b * sliding - CX * sx * adhesion, -sin_b * sliding - CY * sy * adhesion


def _law(sx, sy):
    sx, sy = np.asarray(sx, float), np.asarray(sy, float)
    norm = np.hypot(sx, sy)
    safe = np.where(norm > 0, norm, 1.0)
    cos_b, sin_b = np.where(norm > 0, sx / safe, 0.0), np.where(norm > 0, sy / safe, 0.0)
    return brush_law(sx, sy, FZ, cos_b, sin_b, MU_S, MU_K, CX, CY)


def test_ordinary_combined_slips_match_the_hypot_reading_to_rounding():
    rng = np.random.default_rng(7)
    sx, sy = rng.uniform(-0.2, 0.2, 2000), rng.uniform(-0.2, 0.2, 2000)
    Fx, Fy = _law(sx, sy)
    ref = np.array([_reference(a, b) for a, b in zip(sx, sy)])
    scale = MU_K * FZ
    assert np.max(np.abs(Fx - ref[:, 0])) <= 1e-12 * scale
    assert np.max(np.abs(Fy - ref[:, 1])) <= 1e-12 * scale


@pytest.mark.parametrize("size", [1e-300, 1e-200, 1e-160, 1e-20, 1e20, 1e160, 1e200])
def test_extreme_slips_stay_finite_and_match(size):
    """Underflow (tiny slips) and overflow (a slip near 90 deg of a locked wheel and beyond) of the
    square: psi stays in [0, 1] and the forces within 1e-150 N of the hypot reading."""
    for sx, sy in ((size, 0.0), (0.0, -size), (size, 0.5 * size), (-0.3 * size, size)):
        # above 1e150 the square overflows to inf (psi = 1); nothing else may overflow or be invalid
        with np.errstate(over="ignore" if size > 1e150 else "raise", invalid="raise"):
            Fx, Fy = _law(sx, sy)
        ref = _reference(sx, sy)
        assert np.isfinite(Fx) and np.isfinite(Fy)
        assert abs(float(Fx) - ref[0]) <= max(1e-150, 1e-12 * abs(ref[0]))
        assert abs(float(Fy) - ref[1]) <= max(1e-150, 1e-12 * abs(ref[1]))


def test_pure_slip_is_bit_identical_to_hypot():
    """sqrt(x * x) is |x| exactly (no over/underflow): pure slips give hypot's forces to the bit."""
    s = np.linspace(-0.5, 0.5, 1001)
    Fx, _ = _law(s, np.zeros_like(s))
    ref = np.array([_reference(a, 0.0)[0] for a in s])
    assert np.array_equal(Fx, ref)
