"""Snow as a material: shear strength and penetration resistance of snow types D0-D14.

The thesis characterises snow sintered for 0, 1, 3, 7 and 14 days (D0 ... D14) by

* a vane-cone fit ``tau = c + tan(phi) * sigma`` (Table 2.1), giving the cohesion ``c`` and the
  internal friction angle ``phi`` used by the bulldozing and digging models (Sec. 5.4-5.5), and
* a plate-loading curve ``sigma_c(h)``: the pressure needed to compress the snow by a depth ``h``
  (Fig. 2.2), used to find the tire's penetration depth and the snow braking force (Sec. 5.3).

Fig. 2.2 is not in the text. :func:`penetration_resistance_points` rebuilds each curve from the
numbers the authors read off it, which their MATLAB appendix lists (see ``docs/snow.md``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from scipy.interpolate import PchipInterpolator

from . import _thesis_data as thesis

__all__ = [
    "G",
    "KGF_PER_CM2_IN_PA",
    "SnowMaterial",
    "SNOW_TYPES",
    "get_snow",
    "penetration_resistance_points",
]

#: Gravitational acceleration used by the thesis for kgf conversions [m/s^2]. With 9.81 the
#: cohesions of Table 2.1 are reproduced to the printed digits (4.3 kPa -> 438.33 kgf/m^2).
G = 9.81
#: One kgf/cm^2 in Pa, with the thesis's g.
KGF_PER_CM2_IN_PA = G * 1e4
#: Tread void height H of the appendix [mm]: ``sigma_h_void`` is read at a compression of depth - H.
VOID_DEPTH_MM = thesis.GEOMETRY["void_depth_mm"]


def penetration_resistance_points(snow: str) -> tuple[np.ndarray, np.ndarray, list[tuple[float, float]]]:
    """Points of the plate-loading curve sigma_c(h) of one snow type, rebuilt from the appendix.

    Three sets of numbers in the appendix MATLAB were read off Fig. 2.2:

    * ``sigma_h_block``: sigma_c at a penetration equal to the snow depth, for depths of 5, 10, 20,
      25 and 40 mm. The 30 mm row repeats the 20 mm row verbatim (a typo) and is excluded. These
      points are taken as authoritative.
    * ``h0`` with ``sigma_h_penetration_block``: the authors' penetration depth for each load and
      depth with sigma_c read at it; these add points at small penetration, where hard snow works.
    * ``sigma_h_void``: sigma_c at a compression of (depth - H), i.e. at 1.5, 11.5, 16.5 and 31.5 mm.
      They fill the gap between the 10 and 20 mm block points, where D7's curve rises fourfold and
      where a tire on 25 mm of D7 works at 2-6 kN; without them the interpolant alone decides
      sigma_c there (PCHIP read D7's 11.5 mm point 7 % high, a power law its 16.5 mm point 7 % low).
      The 1.5 mm readings exceed sigma_c(5 mm) and fall to the monotonicity rule below.

    The hand-read pairs are not all consistent (D14 has sigma_c(3.1 mm) read both as 0.063 and
    0.275 kgf/cm^2). The curve must be monotone (more compression needs more pressure), so the
    points kept are the largest set that increases strictly in both h and sigma_c and contains
    every ``sigma_h_block`` point and the origin; the rest are returned as excluded.

    Parameters
    ----------
    snow : str
        Snow type, one of ``SNOW_TYPES``.

    Returns
    -------
    h_m : ndarray
        Penetration depths [m], strictly increasing, starting at 0.
    sigma_Pa : ndarray
        Penetration resistance [Pa], strictly increasing, starting at 0.
    excluded : list of (h_m, sigma_Pa)
        Hand-read pairs left out because they break monotonicity.
    """
    _check_snow_name(snow)
    forced = [(0.0, 0.0)] + [
        (depth_mm * 1e-3, row[snow] * KGF_PER_CM2_IN_PA)
        for depth_mm, row in thesis.SIGMA_H_BLOCK_KGF_CM2.items()
        if depth_mm != 30  # verbatim copy of the 20 mm row in the source
    ]
    read = sorted(
        ({(h_cm * 1e-2, s * KGF_PER_CM2_IN_PA) for row in thesis.PENETRATION_H0_CM_SIGMA.values()
          for h_cm, s in [row[snow]] if h_cm > 0}
         | {((depth_mm - VOID_DEPTH_MM) * 1e-3, row[snow] * KGF_PER_CM2_IN_PA)
            for depth_mm, row in thesis.SIGMA_H_VOID_KGF_CM2.items()})
        - set(forced)
    )
    points = sorted([(h, s, True) for h, s in forced] + [(h, s, False) for h, s in read])
    kept = _heaviest_increasing_chain(points)
    h = np.array([points[i][0] for i in kept])
    sigma = np.array([points[i][1] for i in kept])
    excluded = [(p[0], p[1]) for i, p in enumerate(points) if i not in set(kept)]
    return h, sigma, excluded


def _heaviest_increasing_chain(points):
    """Indices of the chain strictly increasing in both coordinates that keeps every forced
    point (weight 1000) and then as many others (weight 1) as possible; O(n^2) dynamic program."""
    n = len(points)
    weight = [1000.0 if p[2] else 1.0 for p in points]
    best = weight[:]
    parent = [-1] * n
    for j in range(n):
        for i in range(j):
            if points[i][0] < points[j][0] and points[i][1] < points[j][1] and best[i] + weight[j] > best[j]:
                best[j] = best[i] + weight[j]
                parent[j] = i
    j = int(np.argmax(best))
    chain = []
    while j >= 0:
        chain.append(j)
        j = parent[j]
    chain.reverse()
    forced_count = sum(p[2] for p in points)
    if sum(points[i][2] for i in chain) != forced_count:  # pragma: no cover - data error
        raise ValueError("sigma_h_block points are not monotone; check the transcription")
    return chain


@dataclass(frozen=True)
class SnowMaterial:
    """Mechanical properties of one snow type (Table 2.1 and Fig. 2.2).

    Parameters
    ----------
    name : str
        Label, e.g. ``"D7"``.
    cohesion_Pa : float
        Cohesion c of the vane-cone fit [Pa].
    friction_angle_rad : float
        Internal friction angle phi [rad]; also taken as the angle of repose (Sec. 5.4).
    density_kg_m3 : float
        Bulk density [kg/m^3].
    penetration_h_m, penetration_sigma_Pa : tuple of float
        Points (h, sigma_c) of the plate-loading curve, strictly increasing, from (0, 0).

    Examples
    --------
    >>> d7 = get_snow("D7")
    >>> round(d7.cohesion_Pa / G, 2)      # Table 2.1 prints 1763.507 kgf/m^2
    1763.51
    """

    name: str
    cohesion_Pa: float
    friction_angle_rad: float
    density_kg_m3: float
    penetration_h_m: tuple[float, ...]
    penetration_sigma_Pa: tuple[float, ...]

    def __post_init__(self):
        if not self.cohesion_Pa >= 0:
            raise ValueError(f"SnowMaterial.cohesion_Pa must be >= 0, got {self.cohesion_Pa!r}")
        if not 0 < self.friction_angle_rad < np.pi / 2:
            raise ValueError(
                f"SnowMaterial.friction_angle_rad must be in (0, pi/2), got {self.friction_angle_rad!r}"
                " (give radians, not degrees)")
        if not self.density_kg_m3 > 0:
            raise ValueError(f"SnowMaterial.density_kg_m3 must be > 0, got {self.density_kg_m3!r}")
        h, s = np.asarray(self.penetration_h_m), np.asarray(self.penetration_sigma_Pa)
        if h.shape != s.shape or h.size < 2 or h[0] != 0 or s[0] != 0:
            raise ValueError("SnowMaterial penetration curve needs >= 2 points starting at (0, 0)")
        if np.any(np.diff(h) <= 0) or np.any(np.diff(s) <= 0):
            raise ValueError("SnowMaterial penetration curve must increase strictly in h and sigma_c")

    @property
    def max_tabulated_depth_m(self) -> float:
        """Deepest penetration the plate-loading curve covers [m]."""
        return self.penetration_h_m[-1]

    @cached_property
    def _curve(self) -> PchipInterpolator:
        # PCHIP: C1 and monotone between monotone data, no overshoot (unlike a cubic spline).
        from scipy.interpolate import PchipInterpolator  # lazy: scipy.interpolate (0.7 s) only when a curve is read

        return PchipInterpolator(self.penetration_h_m, self.penetration_sigma_Pa, extrapolate=False)

    @cached_property
    def _curve_integral(self):
        return self._curve.antiderivative()

    def penetration_resistance(self, h_m):
        """Plate-loading pressure sigma_c(h) needed to compress the snow by ``h`` [Pa], Fig. 2.2.

        ``h <= 0`` gives 0 (no compression); ``h`` beyond the tabulated range raises.
        """
        h = np.asarray(h_m, dtype=float)
        self._check_range(h)
        return np.where(h > 0, self._curve(np.clip(h, 0.0, None)), 0.0)

    def penetration_resistance_integral(self, h_m):
        """Integral of sigma_c from 0 to ``h`` [Pa m]; 0 for ``h <= 0``."""
        h = np.asarray(h_m, dtype=float)
        self._check_range(h)
        return np.where(h > 0, self._curve_integral(np.clip(h, 0.0, None)), 0.0)

    def _check_range(self, h):
        if np.any(np.isnan(h)):
            raise ValueError("penetration depth is NaN")
        if np.any(h > self.max_tabulated_depth_m * (1 + 1e-12)):
            raise ValueError(
                f"penetration depth {np.max(h) * 1e3:.1f} mm is beyond the {self.name} plate-loading "
                f"curve, which the thesis gives up to {self.max_tabulated_depth_m * 1e3:.0f} mm; "
                "use a snow depth within that range or supply your own SnowMaterial curve")

    def shear_strength(self, normal_stress_Pa):
        """Mohr-Coulomb shear strength ``tau = c + tan(phi) sigma`` [Pa], Table 2.1."""
        return self.cohesion_Pa + np.tan(self.friction_angle_rad) * np.asarray(normal_stress_Pa)


def _build_snow(name: str) -> SnowMaterial:
    c_kPa, tan_phi, _, _ = thesis.VANE_CONE_FIT_KPA[name]
    h, sigma, _ = penetration_resistance_points(name)
    return SnowMaterial(
        name=name,
        cohesion_Pa=c_kPa * 1e3,
        friction_angle_rad=float(np.arctan(tan_phi)),
        density_kg_m3=thesis.DENSITY_KG_M3[name],
        penetration_h_m=tuple(h.tolist()),
        penetration_sigma_Pa=tuple(sigma.tolist()),
    )


#: Snow types of the thesis, softest (fresh, D0) to hardest at small penetration (D14).
SNOW_TYPES = ("D0", "D1", "D3", "D7", "D14")


def _check_snow_name(snow):
    if snow not in thesis.VANE_CONE_FIT_KPA:
        raise ValueError(f"unknown snow type {snow!r}; choose one of {', '.join(SNOW_TYPES)}")


_SNOW_CACHE: dict[str, SnowMaterial] = {}


def get_snow(snow: str | SnowMaterial) -> SnowMaterial:
    """Return the built-in :class:`SnowMaterial` named ``snow`` (or ``snow`` itself if a material).

    Parameters
    ----------
    snow : str or SnowMaterial
        One of :data:`SNOW_TYPES` (``"D0"`` ... ``"D14"``, Table 2.1), or a material of your own.

    Returns
    -------
    SnowMaterial
        The snow's mechanical properties (built once per name, then cached).
    """
    if isinstance(snow, SnowMaterial):
        return snow
    _check_snow_name(snow)
    if snow not in _SNOW_CACHE:
        _SNOW_CACHE[snow] = _build_snow(snow)
    return _SNOW_CACHE[snow]
