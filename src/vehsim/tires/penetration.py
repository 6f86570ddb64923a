"""Tire sinkage into a snow layer and the snow braking force, thesis Sec. 5.3.

Geometry (Fig. 5.5-5.6): a flat contact patch of length L and width b sits at a depth ``h0``
below the undisturbed snow surface; ahead of it the tire's leading edge, a circular arc of radius
R tangent to the patch, rises to the surface over ``l = sqrt(2 R h0 - h0^2)``. At a distance
``xi`` ahead of the patch the arc compresses the snow by ``h(xi) = sqrt(R^2 - xi^2) - R cos(phi)``
with ``cos(phi) = 1 - h0 / R`` (Eq. 5.12). The tread blocks (area share ``1 - r_vc``) compress
the snow by ``h``; the voids, of height H, only by ``h - H`` once ``h > H`` (Eq. 5.9).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..kernels import clip, law, minimum, to_index
from ..snow import SnowMaterial
from .params import TireGeometry

__all__ = [
    "STRESS_ANGLE_RAD",
    "support_force",
    "solve_penetration_depth",
    "snow_braking_force",
    "PenetrationTable",
    "penetration_table",
]

#: The thesis resolves the leading-edge and step stresses at a fixed 45 deg (Eq. 5.10-5.16).
STRESS_ANGLE_RAD = np.pi / 4

# Gauss-Legendre nodes on [0, 1] for the leading-edge integrals; sigma_c is C1 (PCHIP), so 24
# nodes integrate it to ~1e-6 relative.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


def _leading_edge_integral(snow: SnowMaterial, compression_m, R):
    """``int_0^l sigma_c(h(xi)) dxi`` over the arc where the compression ``h(xi) > 0`` [Pa m]."""
    h0 = np.asarray(compression_m, float)[..., None]
    h0c = np.clip(h0, 0.0, R)
    length = np.sqrt(np.clip(2 * R * h0c - h0c**2, 0.0, None))      # where h(xi) falls to 0
    xi = length * _GL_X
    h = np.clip(np.sqrt(R**2 - xi**2) - (R - h0c), 0.0, None)       # Eq. (5.12)
    h = np.minimum(h, h0c)                                          # round-off guard
    return np.sum(snow.penetration_resistance(h) * _GL_W, axis=-1) * length[..., 0]


def support_force(h0_m, snow: SnowMaterial, geometry: TireGeometry):
    """Vertical reaction of the snow to a penetration depth ``h0``, Eq. (5.8)-(5.11) [N].

    ``R_cp + R_le`` with

    * blocks: ``L b (1 - r_vc) sigma_c(h0) + b (1 - r_vc) cos45 int sigma_c(h(xi)) dxi`` (Eq. 5.8,
      5.10: ``b l (1 - r_vc) sigma(z_b)`` with ``sigma(z_b)`` the mean over the arc length l);
    * voids, once ``h0 > H``: ``L b r_vc sigma_c(h0 - H) + b r_vc cos45 int sigma_c(h(xi) - H)
      dxi`` (Eq. 5.9, 5.11). The printed Eq. (5.9) adds the stress difference ``sigma_c(h0) -
      sigma_c(H)`` to forces; here the voids carry the snow compressed by ``h0 - H`` over their
      area, which is what the term stands for and is dimensionally consistent.

    Parameters
    ----------
    h0_m : array_like
        Penetration depth [m], 0 <= h0 <= the curve's range.
    snow : SnowMaterial
    geometry : TireGeometry

    Returns
    -------
    ndarray
        Support force [N], increasing in ``h0``.
    """
    g = geometry
    h0 = np.asarray(h0_m, float)
    H, L, b, rvc, R = g.void_depth_m, g.contact_length_m, g.contact_width_m, g.void_ratio, g.unloaded_radius_m
    c45 = np.cos(STRESS_ANGLE_RAD)
    blocks = L * b * snow.penetration_resistance(h0) + b * c45 * _leading_edge_integral(snow, h0, R)
    hv = np.clip(h0 - H, 0.0, None)
    voids = L * b * snow.penetration_resistance(hv) + b * c45 * _leading_edge_integral(snow, hv, R)
    return (1 - rvc) * blocks + rvc * voids


def solve_penetration_depth(Fz_N: float, snow: SnowMaterial, geometry: TireGeometry, depth_m: float) -> float:
    """Penetration depth ``h0`` from the force equilibrium ``F_z = R_le + R_cp``, Eq. (5.8)/(5.9).

    Solved with Brent's method. When even full compression of the layer cannot carry the load
    (soft or shallow snow), the tire bottoms out on the ground beneath and ``h0 = depth_m``.

    Parameters
    ----------
    Fz_N : float
        Wheel load [N], >= 0.
    snow : SnowMaterial
    geometry : TireGeometry
    depth_m : float
        Snow layer depth [m], 0 <= depth <= the snow's tabulated range.

    Returns
    -------
    float
        h0 [m], in [0, depth_m].
    """
    _check_depth(depth_m, snow)
    if not (np.isfinite(Fz_N) and Fz_N >= 0):
        raise ValueError(f"Fz must be a finite load >= 0 N, got {Fz_N!r}")
    if Fz_N == 0 or depth_m == 0:
        return 0.0
    if support_force(depth_m, snow, geometry) <= Fz_N:
        return float(depth_m)
    from scipy.optimize import brentq  # lazy: scipy.optimize (0.4 s to import) only when a depth is solved

    return float(brentq(lambda h: support_force(h, snow, geometry) - Fz_N, 0.0, depth_m,
                        xtol=1e-12, rtol=1e-12))


def snow_braking_force(h0_m, snow: SnowMaterial, geometry: TireGeometry):
    """Force of the compacted snow step ahead of the tire, Eq. (5.13)-(5.16) [N], >= 0.

    ``F_b = h0 b (1 - r_vc) sigma_xb + (h0 - H) b r_vc sigma_xv`` with the mean horizontal stresses
    over the step faces ``sigma_xb = cos45 / h0 int_0^h0 sigma_c dh`` and ``sigma_xv`` likewise over
    ``h0 - H``; the voids' term only when ``h0 > H``. (The appendix MATLAB uses ``sigma_c(h0)``
    itself instead of the mean over the face.)
    """
    g = geometry
    h0 = np.asarray(h0_m, float)
    c45 = np.cos(STRESS_ANGLE_RAD)
    blocks = snow.penetration_resistance_integral(h0)
    voids = snow.penetration_resistance_integral(np.clip(h0 - g.void_depth_m, 0.0, None))
    return g.contact_width_m * c45 * ((1 - g.void_ratio) * blocks + g.void_ratio * voids)


def _check_depth(depth_m, snow):
    if not (np.isfinite(depth_m) and depth_m >= 0):
        raise ValueError(f"snow depth must be a finite number >= 0 m, got {depth_m!r}")
    if depth_m > snow.max_tabulated_depth_m + 1e-12:
        raise ValueError(
            f"snow depth {depth_m * 1e3:.1f} mm exceeds the {snow.name} plate-loading data "
            f"(up to {snow.max_tabulated_depth_m * 1e3:.0f} mm, thesis Fig. 2.2)")


@law
def uniform_lookup(values, load_step_N, Fz):
    """Linear interpolation of ``values`` tabulated at loads ``0, step, 2 step, ...``, clamped at both
    ends; a law (:mod:`vehsim.kernels`), so the compiled kernels read the tables the same way."""
    last = values.shape[0] - 1
    u = clip(Fz / load_step_N, 0.0, last)
    i = minimum(to_index(u), last - 1)
    return values[i] + (values[i + 1] - values[i]) * (u - i)


@dataclass(frozen=True, eq=False)
class PenetrationTable:
    """``h0`` and ``F_b`` against load on a uniform load grid, so a force call is an O(1) lookup.

    The support force is monotone in ``h0``, so it is tabulated on a fine ``h0`` grid, inverted
    by interpolation, and resampled onto ``load_N = 0, step, 2 step, ...`` up to the load that
    bottoms the tire out; beyond it ``h0 = depth``. Interpolating by index instead of a binary
    search (``np.interp``) keeps large evaluations cheap. :func:`solve_penetration_depth` is the
    exact reference (the tests compare the two).
    """

    load_N: np.ndarray
    h0_m: np.ndarray
    braking_force_N: np.ndarray
    depth_m: float

    @property
    def load_step_N(self) -> float:
        return float(self.load_N[1] - self.load_N[0])

    def lookup(self, values, Fz):
        """Linear interpolation of ``values`` (tabulated on ``load_N``) at loads ``Fz``; constant
        beyond the last node (the tire has bottomed out). :func:`uniform_lookup` on arrays."""
        return uniform_lookup(values, self.load_step_N, np.asarray(Fz, float))

    def penetration_depth(self, Fz):
        """h0 [m] at load ``Fz`` [N]; ``depth_m`` once the tire bottoms out."""
        return self.lookup(self.h0_m, Fz)

    def braking_force(self, Fz):
        """Snow braking force magnitude [N] at load ``Fz``."""
        return self.lookup(self.braking_force_N, Fz)


@lru_cache(maxsize=256)
def penetration_table(snow: SnowMaterial, geometry: TireGeometry, depth_m: float,
                      points: int = 801, load_points: int = 4097) -> PenetrationTable:
    """Build (and cache) the :class:`PenetrationTable` of one snow, tire geometry and depth."""
    _check_depth(depth_m, snow)
    if depth_m == 0:
        zero = np.zeros(2)
        return PenetrationTable(np.array([0.0, 1.0]), zero, zero, 0.0)
    # fine h0 grid, denser near 0 where hard snow operates (support grows like h0^1.5 there)
    h = depth_m * np.linspace(0.0, 1.0, points) ** 2
    support = support_force(h, snow, geometry)
    load = np.linspace(0.0, support[-1], load_points)
    h0 = np.interp(load, support, h)
    return PenetrationTable(load, h0, snow_braking_force(h0, snow, geometry), float(depth_m))
