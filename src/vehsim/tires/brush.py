"""Brush tire model with parabolic pressure and combined slip, thesis Sec. 4.3.1.

The same closed form serves the rubber-snow contact (Eq. 5.1-5.2), the snow-snow contact of the
snow packed in the tread voids (Eq. 5.3-5.4, shortened contact) and the high-mu asphalt reference.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from ..kernels import law, minimum
from .base import KernelEffect
from .kinematics import slip_direction_law

__all__ = ["BrushParams", "brush_forces", "brush_law", "brush_kernel", "BrushEffect", "PLAUSIBLE_BRUSH"]

#: Ranges a real tire has, per contact (the brush effect's name), docs/tires.md "Plausible ranges":
#: rubber-snow around Table 5.1 (mu_k 0.31, C_x 9.3-12.6, C_y 8.1-8.2), snow-snow around Table 5.2
#: (mu_k 0.19-0.21, C 0.97-1.46), asphalt around the dry-road values of passenger tires.
PLAUSIBLE_BRUSH = {
    "rubber_snow": {"mu_kinetic": (0.1, 0.6), "stiffness_x_per_load": (3.0, 30.0), "stiffness_y_per_load": (3.0, 25.0)},
    "snow_snow": {"mu_kinetic": (0.05, 0.5), "stiffness_x_per_load": (0.3, 6.0), "stiffness_y_per_load": (0.2, 5.0)},
    "asphalt": {"mu_kinetic": (0.6, 1.4), "stiffness_x_per_load": (10.0, 40.0), "stiffness_y_per_load": (8.0, 30.0)},
}


@dataclass(frozen=True)
class BrushParams:
    """Brush parameters of one contact pair, as in Tables 5.1 and 5.2.

    The thesis tabulates *lumped* stiffness coefficients ``C = 2 a^2 c_p / F_z`` (slip stiffness
    per unit load): the appendix MATLAB uses ``F_ax = F_z C_x sigma_x (1 - psi)^2`` and a limit slip
    ``3 mu / C``, which is Eq. (4.25) with ``2 a^2 c_px = C_x F_z``. The bristle stiffness per
    unit length is therefore ``c_px = C_x F_z / (2 a^2)`` and grows with load.

    Parameters
    ----------
    mu_kinetic : float
        Sliding friction coefficient mu_k [-], Eq. (4.28).
    stiffness_x_per_load : float
        C_x = 2 a^2 c_px / F_z [1/unit slip], Table 5.1/5.2.
    stiffness_y_per_load : float
        C_y = 2 a^2 c_py / F_z [1/unit slip].
    mu_static : float or None
        Static (adhesion limit) coefficient of Eq. (4.20); ``None`` means equal to ``mu_kinetic``
        (the thesis's isotropic, single-coefficient form).

    Examples
    --------
    >>> from vehsim.tires.params import RUBBER_SNOW
    >>> round(RUBBER_SNOW["nordic"].limit_slip_x, 4)   # 3 * 0.3105 / 9.2756
    0.1004
    """

    mu_kinetic: float
    stiffness_x_per_load: float
    stiffness_y_per_load: float
    mu_static: float | None = None

    def __post_init__(self):
        if self.mu_static is None:
            object.__setattr__(self, "mu_static", self.mu_kinetic)
        for name in ("mu_kinetic", "stiffness_x_per_load", "stiffness_y_per_load", "mu_static"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating)) and np.isfinite(value) and value > 0):
                raise ValueError(f"BrushParams.{name} must be a finite number > 0, got {value!r}")

    @property
    def limit_slip_x(self) -> float:
        """Theoretical slip at which the whole patch slides, Eq. (4.25): 3 mu_s / C_x."""
        return 3.0 * self.mu_static / self.stiffness_x_per_load

    @property
    def limit_slip_y(self) -> float:
        """Eq. (4.26): 3 mu_s / C_y."""
        return 3.0 * self.mu_static / self.stiffness_y_per_load


def brush_forces(sigma_x, sigma_y, Fz, p: BrushParams, contact_length_ratio: float = 1.0, *, _direction=None):
    """Combined-slip brush forces with parabolic pressure, Eq. (4.22)-(4.29).

    Parameters
    ----------
    sigma_x, sigma_y : array_like
        Theoretical slips [-], Eq. (4.7); ``sigma_x > 0`` when braking.
    Fz : array_like
        Vertical load [N], >= 0.
    p : BrushParams
        Contact pair, e.g. rubber-snow of Table 5.1.
    contact_length_ratio : float
        ``a_s / a``: length of this contact relative to the full patch. The bristles of a shorter
        contact (the snow bristles, Eq. 5.3-5.4, which only form once the void has filled) have the
        same stiffness per unit length, so the slip stiffness scales with ``(a_s / a)^2``.

    Returns
    -------
    Fx, Fy : ndarray
        Forces [N], broadcast shape of the inputs; they oppose the slip velocity.
    """
    if _direction is None:
        sigma_x, sigma_y, Fz = np.broadcast_arrays(np.asarray(sigma_x, float), np.asarray(sigma_y, float),
                                                   np.asarray(Fz, float))
        cos_beta, sin_beta = slip_direction_law(sigma_x, sigma_y)      # Eq. (4.6)
    else:  # already known (ContactKinematics)
        cos_beta, sin_beta = _direction
    shrink = contact_length_ratio ** 2
    return brush_law(sigma_x, sigma_y, Fz, cos_beta, sin_beta, p.mu_static, p.mu_kinetic,
                     p.stiffness_x_per_load * shrink, p.stiffness_y_per_load * shrink)


@law
def brush_law(sigma_x, sigma_y, Fz, cos_beta, sin_beta, mu_static, mu_kinetic, Cx, Cy):
    """The combined-slip brush law, Eq. (4.24)-(4.29), with every coefficient an array or a number.

    :func:`brush_forces` calls it with the constants of one contact pair; a user's law that makes a
    coefficient depend on the state (a friction that falls with sliding speed, a load-dependent
    mu) calls it with an array of coefficients, one per wheel state, so that the brush physics is
    written once.

    Parameters
    ----------
    sigma_x, sigma_y : array_like
        Theoretical slips [-], Eq. (4.7).
    Fz : array_like
        Vertical load [N], >= 0.
    cos_beta, sin_beta : array_like
        Direction of the sliding velocity, Eq. (4.6).
    mu_static : array_like
        Adhesion-limit coefficient of Eq. (4.20) [-], > 0.
    mu_kinetic : array_like
        Sliding coefficient of Eq. (4.24) [-].
    Cx, Cy : array_like
        Lumped slip stiffness per unit load ``2 a^2 c_p / F_z`` of the contact [-].

    Returns
    -------
    Fx, Fy : ndarray
        Forces [N]; they oppose the slip velocity.
    """
    # psi = |sigma / sigma_limit|, Eq. (4.25)-(4.27); sigma_limit = 3 mu_s / C. The norm as a square
    # root, not np.hypot: glibc's hypot cost ~2.5x sqrt and was 12-15 % of a sweep's integration; its
    # guard against overflow and underflow is not needed here (|C sigma| above 1e154 still gives
    # psi = 1; below 1e-154 the square underflows, which moves a force by less than 1e-150 N)
    x, y = Cx * sigma_x, Cy * sigma_y
    psi = minimum(np.sqrt(x * x + y * y) / (3.0 * mu_static), 1.0)
    sliding = mu_kinetic * Fz * psi**2 * (3.0 - 2.0 * psi)       # Eq. (4.24)
    adhesion = Fz * (1.0 - psi) ** 2                             # 2 a^2 c_p = C F_z
    Fx = -cos_beta * sliding - Cx * sigma_x * adhesion           # Eq. (4.28)
    Fy = -sin_beta * sliding - Cy * sigma_y * adhesion           # Eq. (4.29)
    return Fx, Fy


def brush_kernel(kin, p):
    """Kernel of :class:`BrushEffect`: :func:`brush_law` on a wheel state ``kin`` (arrays or one point),
    ``p`` its record: ``mu_static``, ``mu_kinetic`` and the slip stiffnesses ``Cx``, ``Cy`` of the
    contact, ``C (a_s / a)^2`` (:meth:`BrushEffect.derived`)."""
    return brush_law(kin.sigma_x, kin.sigma_y, kin.Fz, kin.cos_beta, kin.sin_beta, p.mu_static, p.mu_kinetic,
                     p.Cx, p.Cy)


@dataclass(frozen=True)
class BrushEffect(KernelEffect):
    """A brush contact as a tire effect (rubber-snow, snow-snow or asphalt).

    Parameters
    ----------
    name : str
        Effect label, e.g. ``"rubber_snow"``.
    params : BrushParams
        Friction and lumped stiffness of the contact pair.
    contact_length_ratio : float
        ``a_s / a`` in (0, 1]; 1 for the rubber contact. For the snow-snow contact use
        :func:`vehsim.tires.params.snow_contact_length_ratio` (Eq. 5.5-5.7).
    saturates_before : str or None
        Name of another brush effect of the same tire whose contact reaches full sliding at a
        larger slip than this one (the rubber contact saturates before the snow-snow contact,
        Sec. 5.2 and Fig. 5.4). Two brushes added together are otherwise interchangeable: the
        fit uses this rule to tell which is which (:mod:`vehsim.analysis.identifiability`).

    Notes
    -----
    Fittable parameters: ``mu_kinetic``, ``stiffness_x_per_load``, ``stiffness_y_per_load`` (read
    and replaced through the nested :class:`BrushParams`).
    """

    name: str
    params: BrushParams
    contact_length_ratio: float = 1.0
    saturates_before: str | None = None

    #: What :meth:`order_key` measures, for reports.
    order_key_label: ClassVar[str] = "limit slip"

    fit_bounds: ClassVar[dict] = {
        "mu_kinetic": (0.01, 1.5),
        "stiffness_x_per_load": (0.1, 60.0),
        "stiffness_y_per_load": (0.1, 60.0),
    }

    @property
    def plausible_bounds(self) -> dict:
        """The range a real tire has for each fitted parameter, by the contact this brush models
        (its name, :data:`PLAUSIBLE_BRUSH`); none for a contact vehsim has no reference for."""
        return dict(PLAUSIBLE_BRUSH.get(self.name, {}))

    def __post_init__(self):
        if not isinstance(self.params, BrushParams):
            raise TypeError(f"BrushEffect.params must be BrushParams, got {type(self.params).__name__}")
        if not 0 < self.contact_length_ratio <= 1:
            raise ValueError(f"BrushEffect.contact_length_ratio must be in (0, 1], got {self.contact_length_ratio!r}")

    # fitted quantities live in the nested BrushParams; expose them flat for TireModel
    @property
    def mu_kinetic(self):
        return self.params.mu_kinetic

    @property
    def stiffness_x_per_load(self):
        return self.params.stiffness_x_per_load

    @property
    def stiffness_y_per_load(self):
        return self.params.stiffness_y_per_load

    def replace(self, **values):
        """A copy with brush parameters changed; ``mu_static`` follows ``mu_kinetic`` if it did."""
        p = self.params
        if "mu_kinetic" in values and p.mu_static == p.mu_kinetic:
            values = {"mu_static": values["mu_kinetic"], **values}
        return replace(self, params=replace(p, **values))

    def limit_slips(self) -> tuple[float, float]:
        """Theoretical slips of full sliding of this contact, Eq. (4.25)-(4.26), ``3 mu_s / (C (a_s/a)^2)``."""
        shrink = self.contact_length_ratio ** 2
        return (self.params.limit_slip_x / shrink, self.params.limit_slip_y / shrink)

    def order_key(self, fitted=("mu_kinetic", "stiffness_x_per_load", "stiffness_y_per_load")) -> float:
        """Slip at which this contact saturates, compared by :attr:`saturates_before`.

        The longitudinal limit slip, Eq. (4.25), when ``stiffness_x_per_load`` is among the
        ``fitted`` fields (the data contain longitudinal tests), else the lateral one, Eq. (4.26).
        """
        x, y = self.limit_slips()
        return x if "stiffness_x_per_load" in fitted or "stiffness_y_per_load" not in fitted else y

    def exchanged(self, other: "BrushEffect") -> tuple["BrushEffect", "BrushEffect"]:
        """``(self', other')`` with their force laws swapped, names and contact lengths kept.

        A brush's force depends on ``mu_k``, ``mu_s`` and the slip stiffness ``C (a_s/a)^2`` only
        (Eq. 4.28-4.29), so ``self'`` takes ``other``'s friction and ``other``'s stiffness times
        ``(r_other / r_self)^2`` (``r`` the contact length ratio), and likewise the other way: the
        tire's total force is unchanged.
        """
        if not isinstance(other, BrushEffect):
            raise TypeError(f"a brush can only exchange its force law with another brush, got {other!r}")

        def law(source, target):
            k = (source.contact_length_ratio / target.contact_length_ratio) ** 2
            p = source.params
            return replace(target, params=BrushParams(p.mu_kinetic, p.stiffness_x_per_load * k,
                                                      p.stiffness_y_per_load * k, p.mu_static))
        return law(other, self), law(self, other)

    #: The force law, run on arrays here and compiled per wheel by the vehicle (vehsim.kernels).
    kernel = staticmethod(brush_kernel)

    def derived(self) -> dict:
        """The record's friction and contact stiffness, from the nested :class:`BrushParams`
        (as :func:`brush_forces` derives them)."""
        shrink = self.contact_length_ratio ** 2
        p = self.params
        return {"mu_static": p.mu_static, "mu_kinetic": p.mu_kinetic, "Cx": p.stiffness_x_per_load * shrink,
                "Cy": p.stiffness_y_per_load * shrink}
