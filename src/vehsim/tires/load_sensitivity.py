"""Load sensitivity of a brush contact: friction and slip stiffness as functions of the wheel load.

The thesis's brushes (Eq. 5.1-5.4, Tables 5.1/5.2) are proportional to load: one ``mu_k`` and one
stiffness per unit load ``C`` at every ``F_z``. Real tires are not: friction falls as the contact
pressure rises, and the slip stiffness per unit load changes with load. The Magic Formula writes
both in its normalised load increment (Pacejka, *Tire and Vehicle Dynamics*, Eq. 4.E1-4.E10):

    dfz = (F_z - F_z0) / F_z0
    mu(F_z) = mu_0 (1 + p_mu1 dfz + p_mu2 dfz^2)          (PDX2 / PDX1, PDY2 / PDY1)
    C(F_z)  = C_0  (1 + p_c1 dfz + p_c2 dfz^2)            (the PKX2, PKX3 and PKY2 load terms)

:class:`LoadSensitiveBrush` is that law for one brush: the brush force itself is vehsim's one
:func:`~vehsim.tires.brush.brush_law` (Eq. 4.24-4.29), called with the load-dependent
coefficients. ``F_z0`` is 4 kN, the load of the thesis's 205/60 R16 comparisons and the VTI BV12
tests Tables 5.1/5.2 were fitted to. With ``dfz = 0`` (or every ``p = 0``) it is the brush of
Tables 5.1/5.2 exactly. It ``replaces`` the brush it generalises (``rubber_snow`` or
``snow_snow``), so a diagnosis tries it as a different law for that contact, refitted jointly.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

from ..kernels import law, maximum
from .brush import PLAUSIBLE_BRUSH, BrushEffect, brush_law

__all__ = ["NOMINAL_LOAD_N", "LOAD_FACTOR_FLOOR", "PLAUSIBLE_LOAD_SENSITIVITY", "load_increment_law",
           "load_factor_law", "load_sensitive_brush_kernel", "LoadSensitiveBrush", "load_sensitive"]

#: F_z0 [N]: the load of the thesis's tire comparisons and of the BV12 tests behind Tables 5.1/5.2.
NOMINAL_LOAD_N = 4000.0

#: Smallest factor a coefficient is multiplied by (a friction or stiffness never reaches zero or
#: changes sign, whatever the load and the fitted slope).
LOAD_FACTOR_FLOOR = 0.05

#: Plausible slopes per unit ``dfz`` (docs/tires.md "Plausible ranges"): passenger-car MF data have
#: PDX2/PDX1 = -0.015 ... -0.05 on dry roads (e.g. PDX1 1.185, PDX2 -0.0172; PDX1 1.035, PDX2 -0.0487),
#: and friction on snow and ice is more load sensitive (contact pressure), so -0.3 ... +0.05; the
#: stiffness per unit load changes by d ln(K/F_z)/d dfz = PKX2/PKX1 + PKX3 ~ +0.2 longitudinally and
#: ~ -0.4 laterally (PKY2 = 2: Kya ~ sin(2 atan(F_z / (2 F_z0)))), so -0.6 ... +0.4.
PLAUSIBLE_LOAD_SENSITIVITY = {"mu_load": (-0.3, 0.05), "stiffness_load": (-0.6, 0.4)}


@law
def load_increment_law(Fz, nominal_load_N):
    """The Magic Formula's normalised load increment ``dfz = (F_z - F_z0) / F_z0`` [-]."""
    return (Fz - nominal_load_N) / nominal_load_N


@law
def load_factor_law(dfz, linear, quadratic):
    """``max(1 + linear dfz + quadratic dfz^2, LOAD_FACTOR_FLOOR)``: exactly 1 at ``dfz = 0``."""
    return maximum(1.0 + linear * dfz + quadratic * dfz * dfz, 0.05)


def load_sensitive_brush_kernel(kin, p):
    """:func:`~vehsim.tires.brush.brush_law` with ``mu`` and ``C`` scaled by their load factors
    (:func:`load_factor_law` of :func:`load_increment_law`); ``p`` the record of a
    :class:`LoadSensitiveBrush` (the brush's ``mu_static``, ``mu_kinetic``, ``Cx``, ``Cy`` and the slopes)."""
    dfz = load_increment_law(kin.Fz, p.nominal_load_N)
    friction = load_factor_law(dfz, p.mu_load, p.mu_load_2)
    stiffness = load_factor_law(dfz, p.stiffness_load, p.stiffness_load_2)
    return brush_law(kin.sigma_x, kin.sigma_y, kin.Fz, kin.cos_beta, kin.sin_beta, p.mu_static * friction,
                     p.mu_kinetic * friction, p.Cx * stiffness, p.Cy * stiffness)


_LOAD_FIELDS = ("mu_load", "stiffness_load", "mu_load_2", "stiffness_load_2", "nominal_load_N")


@dataclass(frozen=True)
class LoadSensitiveBrush(BrushEffect):
    """A brush contact whose friction and slip stiffness depend on the load (Magic Formula ``dfz`` form).

    Parameters
    ----------
    name, params, contact_length_ratio :
        As :class:`~vehsim.tires.brush.BrushEffect`: ``params`` are the friction and stiffness at
        ``nominal_load_N``.
    replaces : str
        The brush effect this law takes the place of (``"rubber_snow"`` or ``"snow_snow"``).
    mu_load, mu_load_2 : float
        ``p_mu1``, ``p_mu2``: friction ``mu_0 (1 + p_mu1 dfz + p_mu2 dfz^2)``; ``p_mu1 < 0`` when friction
        falls with load (MF ``PDX2 / PDX1``).
    stiffness_load, stiffness_load_2 : float
        ``p_c1``, ``p_c2``: stiffness per unit load ``C_0 (1 + p_c1 dfz + p_c2 dfz^2)`` (both directions).
    nominal_load_N : float
        ``F_z0`` [N], > 0 (default :data:`NOMINAL_LOAD_N`).

    Notes
    -----
    Fitted: the brush's ``mu_kinetic``, ``stiffness_x_per_load``, ``stiffness_y_per_load`` and the
    linear slopes ``mu_load``, ``stiffness_load``; the quadratic terms are held unless a subclass
    adds them to ``fit_bounds``. A factor is floored at :data:`LOAD_FACTOR_FLOOR`. The load brush
    declares no ``saturates_before``: its force law cannot be exchanged with a constant brush's.
    """

    replaces: str = "rubber_snow"
    mu_load: float = 0.0
    stiffness_load: float = 0.0
    mu_load_2: float = 0.0
    stiffness_load_2: float = 0.0
    nominal_load_N: float = NOMINAL_LOAD_N

    fit_bounds: ClassVar[dict] = {**BrushEffect.fit_bounds, "mu_load": (-0.8, 0.8), "stiffness_load": (-0.9, 0.9)}

    def __post_init__(self):
        super().__post_init__()
        if not isinstance(self.replaces, str) or not self.replaces:
            raise ValueError(f"LoadSensitiveBrush.replaces must be the name of a brush effect, got {self.replaces!r}")
        if not (self.nominal_load_N > 0 and self.nominal_load_N < float("inf")):
            raise ValueError(f"LoadSensitiveBrush.nominal_load_N must be a finite load > 0 N, "
                             f"got {self.nominal_load_N!r}")
        for name in _LOAD_FIELDS[:4]:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and abs(value) < float("inf")):
                raise ValueError(f"LoadSensitiveBrush.{name} must be a finite number, got {value!r}")

    @property
    def plausible_bounds(self) -> dict:
        """The replaced contact's brush ranges (:data:`~vehsim.tires.brush.PLAUSIBLE_BRUSH`) and the
        slopes' (:data:`PLAUSIBLE_LOAD_SENSITIVITY`)."""
        return {**PLAUSIBLE_BRUSH.get(self.replaces, {}), **PLAUSIBLE_LOAD_SENSITIVITY}

    def replace(self, **values):
        """A copy with brush parameters and load slopes changed (``mu_static`` follows ``mu_kinetic``)."""
        load = {k: values.pop(k) for k in list(values) if k in _LOAD_FIELDS}
        out = super().replace(**values) if values else self
        return dataclasses.replace(out, **load) if load else out

    kernel = staticmethod(load_sensitive_brush_kernel)


def load_sensitive(brush: BrushEffect, **slopes) -> LoadSensitiveBrush:
    """The load-sensitive law for ``brush`` (named ``<brush>_load``, replacing it), with the slopes
    given (default 0: the brush itself at every load)."""
    if not isinstance(brush, BrushEffect):
        raise TypeError(f"load_sensitive() needs a BrushEffect, got {type(brush).__name__}")
    return LoadSensitiveBrush(f"{brush.name}_load", brush.params, brush.contact_length_ratio, None,
                              replaces=brush.name, **slopes)
