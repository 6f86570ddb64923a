"""Snow effects beyond the brush contacts: snow braking, bulldozing and digging (Sec. 5.3-5.5).

Each effect is a frozen :class:`~vehsim.tires.base.KernelEffect` dataclass: its numeric fields and
the quantities its ``derived()`` computes from the snow and the geometry are the record its kernel
reads. The load-dependent sinkage is tabulated once per (snow, geometry, depth) by
:func:`~vehsim.tires.penetration.penetration_table`, so a call costs a few interpolations, not a
root find per wheel.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ..kernels import law, maximum, minimum
from ..snow import SnowMaterial, get_snow
from .base import KernelEffect
from .hegedus import blade_resistance_per_slip, sidewall_bulldozing_per_slip
from .params import DEFAULT_GEOMETRY, RUBBER_SNOW, TireGeometry
from .penetration import _check_depth, penetration_table, uniform_lookup

__all__ = ["SnowBraking", "Bulldozing", "Digging", "speed_fade_law", "snow_braking_kernel", "bulldozing_kernel",
           "digging_kernel"]


@law
def speed_fade_law(vx, fade_speed_mps):
    """Smooth 0 -> 1 factor ``tanh(v_x / v_fade)`` for resistances that need motion.

    A resistance such as the snow step must vanish at standstill (else it would push a parked car
    backwards); a hard switch would make the vehicle's right-hand side jump.
    """
    return np.tanh(vx / fade_speed_mps)


def snow_braking_kernel(kin, p):
    """``Fx = -scale F_b(h0(F_z)) tanh(v_x / v_creep)``, ``Fy = 0``, Sec. 5.3 (``p.braking_force_N``:
    ``F_b`` on the uniform load grid of step ``p.load_step_N``, :meth:`SnowBraking.derived`)."""
    Fb = p.scale * uniform_lookup(p.braking_force_N, p.load_step_N, kin.Fz)
    Fx = -Fb * speed_fade_law(kin.vx, p.creep_speed_mps)
    return Fx, 0.0 * kin.Fz   # +0.0 (Fz >= 0)


def bulldozing_kernel(kin, p):
    """``Fy = -scale K(h0(F_z)) alpha``, ``Fx = 0``, Eq. (5.18)-(5.24) (``p.per_slip_N``: ``F_br /
    alpha_y`` [N/rad] on the uniform load grid, :meth:`Bulldozing.derived`)."""
    Fy = -p.scale * uniform_lookup(p.per_slip_N, p.load_step_N, kin.Fz) * kin.slip_angle
    return 0.0 * kin.Fz, Fy


def digging_kernel(kin, p):
    """Phase 2 ploughing (Eq. 5.25) and phase 3 excavation (Eq. 5.26-5.28) of :class:`Digging`.

    The ploughing region ``2 a(F_z) psi`` has the contact length ``a(F_z) = a sqrt(F_z / F_z,ref)``,
    so the force vanishes with the load (a lifted wheel has no claws in the snow).
    """
    x, y = kin.sigma_x / p.limit_slip_x, kin.sigma_y / p.limit_slip_y
    psi = minimum(np.sqrt(x * x + y * y), 1.0)     # |sigma / sigma_limit| (a square root: brush_law's note)
    plough = p.ploughing_full_sliding_N * psi * np.sqrt(kin.Fz / p.reference_load_N)   # 2 a(Fz) psi, Eq. (5.25)
    a = p.half_length_m
    le = p.excavation_length_m
    cpx = p.stiffness_x_per_load * kin.Fz / (2 * a * a)
    delta_max = p.mu * a / p.stiffness_x_per_load   # mu F_z / (2 a c_px), Eq. (5.28)
    delta = minimum(maximum(kin.slip_ratio, 0.0) * le, delta_max)
    Fx = -kin.cos_beta * plough + cpx * le * delta   # l_e = 0 switches phase 3 off
    return Fx, -kin.sin_beta * plough


def _check_positive(owner, name, value, allow_zero=False):
    ok = np.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise ValueError(f"{owner}.{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")


@dataclass(frozen=True)
class _SnowLayerEffect(KernelEffect):
    """Common fields of the effects that depend on the tire's sinkage into the snow layer."""

    snow: SnowMaterial | str = "D7"
    depth_m: float = 0.025
    geometry: TireGeometry = DEFAULT_GEOMETRY
    scale: float = 1.0
    _table: object = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self):
        object.__setattr__(self, "snow", get_snow(self.snow))
        _check_depth(self.depth_m, self.snow)
        _check_positive(type(self).__name__, "scale", self.scale, allow_zero=True)
        object.__setattr__(self, "_table", penetration_table(self.snow, self.geometry, float(self.depth_m)))

    @property
    def table(self):
        """The cached :class:`~vehsim.tires.penetration.PenetrationTable` of this layer."""
        return self._table


@dataclass(frozen=True)
class SnowBraking(_SnowLayerEffect):
    """Snow braking force: the tire compacts a step of snow ahead of it, Sec. 5.3.

    Magnitude ``F_b(h0(F_z))`` from Eq. (5.8)-(5.17); it always opposes travel (thesis Eq. (6.1):
    added to braking, Eq. (6.2): subtracted from traction), i.e. ``Fx = -F_b`` for forward motion,
    faded in below ``creep_speed_mps``. Purely longitudinal, as in Eq. (6.3).

    Parameters
    ----------
    snow : SnowMaterial or str
        Snow type, e.g. ``"D7"``.
    depth_m : float
        Depth of the snow layer [m].
    geometry : TireGeometry
    scale : float
        Multiplier on the physical force (1 = thesis model); fitted by the diagnosis.
    creep_speed_mps : float
        Speed below which the force fades out smoothly [m/s].
    """

    name: str = "snow_braking"
    creep_speed_mps: float = 0.1

    fit_bounds: ClassVar[dict] = {"scale": (0.0, 50.0)}
    #: The thesis's compaction model within a factor 5 (docs/tires.md, "Plausible ranges").
    plausible_bounds: ClassVar[dict] = {"scale": (0.2, 5.0)}
    #: Acts on the car through the axle like rolling resistance, not on the wheel spin (Sec. 6.5).
    motion_resistance: ClassVar[bool] = True

    def __post_init__(self):
        super().__post_init__()
        _check_positive("SnowBraking", "creep_speed_mps", self.creep_speed_mps)

    kernel = staticmethod(snow_braking_kernel)

    def derived(self) -> dict:
        """``F_b(h0)`` on the penetration table's uniform load grid and its step."""
        return {"load_step_N": self.table.load_step_N, "braking_force_N": self.table.braking_force_N}


@dataclass(frozen=True)
class Bulldozing(_SnowLayerEffect):
    """Sidewall bulldozing in lateral slip, Hegedus's method, Sec. 5.4, Eq. (5.18)-(5.24).

    ``F_br = K(h0(F_z)) alpha_y``, linear in the lateral slip ``alpha_y`` (the thesis assumes no
    saturation of the snow build-up) and opposing it; ``alpha_y`` is the slip angle in radians
    (nomenclature, Eq. 4.4), which equals the appendix's ``tan(alpha)`` to 1.5 % up to 12 deg and
    stays bounded at large angles. Lateral only.

    Parameters
    ----------
    approach_angle_rad : float
        Blade angle of approach ``a'`` (camber), Eq. (5.18); 0 gives Eq. (5.19).
    """

    name: str = "bulldozing"
    approach_angle_rad: float = 0.0
    _per_slip_N: np.ndarray = field(init=False, repr=False, compare=False, default=None)

    fit_bounds: ClassVar[dict] = {"scale": (0.0, 500.0)}
    #: Hegedus's sidewall model within a factor 5 (docs/tires.md, "Plausible ranges").
    plausible_bounds: ClassVar[dict] = {"scale": (0.2, 5.0)}

    def __post_init__(self):
        super().__post_init__()
        # F_br / alpha_y on the penetration table's load grid (exact at its nodes)
        object.__setattr__(self, "_per_slip_N", sidewall_bulldozing_per_slip(
            self.table.h0_m, self.snow, self.geometry.unloaded_radius_m, self.approach_angle_rad))

    def per_slip(self, Fz):
        """``F_br / alpha_y`` [N/rad] at load ``Fz``."""
        return self.table.lookup(self._per_slip_N, Fz)

    kernel = staticmethod(bulldozing_kernel)

    def derived(self) -> dict:
        """``F_br / alpha_y`` on the penetration table's uniform load grid and its step."""
        return {"load_step_N": self.table.load_step_N, "per_slip_N": self._per_slip_N}


@dataclass(frozen=True)
class Digging(KernelEffect):
    """Digging of sipe and block edges ("claws") into the snow, Sec. 5.5.

    * Phase 2, ploughing (Eq. 5.25): each claw edge in the sliding region ploughs through the snow
      at a depth ``claw_depth_m`` like a Hegedus blade at angle ``claw_angle_rad``. With
      ``edge_density_per_m`` claw edges per metre of contact length across the blocks' width
      ``b (1 - r_vc)``, and the sliding region ``2 a psi`` long (Eq. 4.23-4.24),
      ``F_D2 = n_e b (1 - r_vc) R_b 2 a(F_z) psi``, along the sliding direction (opposing the slip
      velocity). Eq. (5.25) as printed integrates ``R_b b`` over length, one length too many; the
      edge density is the missing per-length quantity. The claws dig only where there is contact,
      and the contact length depends on the load: the geometry's ``2 a`` (appendix, 160 mm) holds
      at ``reference_load_N``, and ``a(F_z) = a sqrt(F_z / F_z,ref)``, the length for which the
      load-proportional slip stiffness of Table 5.1, ``C F_z = 2 a^2 c_p``, comes from a bristle
      stiffness ``c_p`` of the tread itself (the brush model's classic reading; also the chord
      of a tire deflected in proportion to the load). Width ``b`` and claw depth stay as in the
      thesis. So ``F_D2`` vanishes for a lifted wheel and grows like ``sqrt(F_z)``.
    * Phase 3, excavation, traction only (Eq. 5.26-5.28): a bristle crossing the exit zone of
      length ``l_e`` accumulates the deflection ``delta = int (Omega R - V_x) dt = s l_e`` (Eq. 5.26
      with the driving slip s of Eq. 4.3, crossing time ``l_e / (Omega R)``), limited to
      ``delta_max = mu F_z / k`` with the lumped patch stiffness ``k = 2 a c_px`` (Eq. 5.28);
      springing back it pushes with ``F_D3 = c_px l_e delta`` (Eq. 5.27), ``c_px = C_x F_z / (2 a^2)``.

    Parameters
    ----------
    snow : SnowMaterial or str
    geometry : TireGeometry
    claw_depth_m : float
        Claw penetration (phase 1), 1.5 mm in the thesis.
    claw_angle_rad : float
        Claw "camber" ``a'``, 5 deg in the appendix.
    edge_density_per_m : float
        Claw edges per metre of contact length (40: one edge per 25 mm block pitch).
    limit_slip_x, limit_slip_y : float
        Theoretical slips at full sliding of the rubber contact (3 mu / C, Table 5.1).
    stiffness_x_per_load, mu : float
        Rubber C_x and mu_k for phase 3.
    rubber : str or None
        Name of the tire's effect whose contact these four values describe (``"rubber_snow"``): a
        :class:`~vehsim.tires.base.TireModel` holding both sets them from that effect whenever it
        is built (:meth:`with_tire_effects`), so a tire whose rubber friction or stiffness is
        fitted digs with the fitted values. ``None`` keeps the values given here.
    excavation_length_m : float
        Exit zone length ``l_e`` (appendix: 0.03 m); 0 switches phase 3 off.
    reference_load_N : float
        Load at which ``geometry.contact_length_m`` holds (phase 2), 4 kN: the load of the
        thesis's 205/60 R16 comparisons.
    """

    snow: SnowMaterial | str = "D7"
    geometry: TireGeometry = DEFAULT_GEOMETRY
    claw_depth_m: float = 0.0015
    claw_angle_rad: float = np.deg2rad(5.0)
    edge_density_per_m: float = 40.0
    limit_slip_x: float = RUBBER_SNOW["nordic"].limit_slip_x
    limit_slip_y: float = RUBBER_SNOW["nordic"].limit_slip_y
    stiffness_x_per_load: float = RUBBER_SNOW["nordic"].stiffness_x_per_load
    mu: float = RUBBER_SNOW["nordic"].mu_kinetic
    excavation_length_m: float = 0.03
    reference_load_N: float = 4000.0
    name: str = "digging"
    rubber: str | None = "rubber_snow"

    fit_bounds: ClassVar[dict] = {"edge_density_per_m": (0.0, 2000.0), "excavation_length_m": (0.0, 0.08)}
    #: An edge every 12.5-50 mm (the thesis: 25 mm, 40 per m); an exit zone of 1-6 cm of the
    #: 16 cm patch (appendix: 3 cm). docs/tires.md, "Plausible ranges".
    plausible_bounds: ClassVar[dict] = {"edge_density_per_m": (20.0, 80.0), "excavation_length_m": (0.01, 0.06)}

    def __post_init__(self):
        object.__setattr__(self, "snow", get_snow(self.snow))
        for name in ("claw_depth_m", "edge_density_per_m", "excavation_length_m"):
            _check_positive("Digging", name, getattr(self, name), allow_zero=True)
        for name in ("limit_slip_x", "limit_slip_y", "stiffness_x_per_load", "mu", "reference_load_N"):
            _check_positive("Digging", name, getattr(self, name))
        if self.excavation_length_m > self.geometry.contact_length_m:
            raise ValueError("Digging.excavation_length_m cannot exceed the contact length")

    def derived(self) -> dict:
        """Phase 2 force at full sliding (from the snow and the claw geometry) and the half contact length."""
        g = self.geometry
        full_sliding = (self.edge_density_per_m * g.contact_width_m * (1 - g.void_ratio)
                        * blade_resistance_per_slip(self.claw_depth_m, self.snow, self.claw_angle_rad)
                        * g.contact_length_m)
        return {"ploughing_full_sliding_N": float(full_sliding), "half_length_m": g.half_length_m}

    @property
    def ploughing_force_full_sliding_N(self) -> float:
        """Phase 2 force once the whole patch slides, at ``reference_load_N`` [N]."""
        return self.record().ploughing_full_sliding_N

    kernel = staticmethod(digging_kernel)

    def with_tire_effects(self, effects) -> "Digging":
        """This effect with the rubber contact's limit slips, ``C_x`` and ``mu_k`` taken from the tire's
        effect named :attr:`rubber` (``effects``: name -> effect), if it has one with a brush's
        ``limit_slips()``, ``stiffness_x_per_load`` and ``mu_kinetic``; else unchanged."""
        source = effects.get(self.rubber) if self.rubber else None
        if source is None or not callable(getattr(source, "limit_slips", None)):
            return self
        try:
            limit_x, limit_y = source.limit_slips()
            values = {"limit_slip_x": float(limit_x), "limit_slip_y": float(limit_y),
                      "stiffness_x_per_load": float(source.stiffness_x_per_load), "mu": float(source.mu_kinetic)}
        except (AttributeError, TypeError, ValueError):
            return self
        if all(getattr(self, k) == v for k, v in values.items()):
            return self
        return dataclasses.replace(self, **values)

