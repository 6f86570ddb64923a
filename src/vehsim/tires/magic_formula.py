"""Pacejka Magic Formula (MF 5.2 / 6.1) steady-state forces, the industry reference tire.

Pure slip ``Fx0`` (Pacejka 2012, Eq. 4.E9-4.E18) and ``Fy0`` (Eq. 4.E19-4.E30), combined slip
with the cosine weighting functions ``Gxa`` (Eq. 4.E50-4.E57) and ``Gyk`` plus the
kappa-induced side force ``SVyk`` (Eq. 4.E58-4.E67), load dependence through
``dfz = (Fz - Fz0') / Fz0'`` with ``Fz0' = LFZO FNOMIN`` (Eq. 4.E1-4.E2a), and the user scaling
factors ``LFZO, LCX, LMUX, LEX, LKX, LHX, LVX, LCY, LMUY, LEY, LKY, LHY, LVY, LXAL, LYKA, LVYKA``.
The equations were checked against the public MFeval implementation (Julia port
``matheusft/MFeval_julia``, ``src/solver/Fx0.jl``, ``Fy0.jl``, ``combined_slip.jl``).

Scope and conventions
---------------------
* Zero camber: vehsim's wheel kinematics carries no inclination angle, so the camber terms
  (PDX3, PDY3, PEY4, PKY3, PHY3, PVY3-4, RBX3, RBY4, RVY3, ...) vanish and are not read.
  Nominal inflation pressure (PPX*, PPY* vanish), no turn slip, no speed dependence of friction
  (LMUV = 0, so ``lambda*_mu = lambda_mu``, Eq. 4.E7), no low-speed damping of the shifts.
* Version (``FITTYP`` of [MODEL]): MF 6.1 (61; 62 gives the same forces in this scope) and MF 5.2
  (6 or 21, the MF-Tyre 5.2 / MSC PAC2002 equations) differ here in two places. MF 6.1 scales the
  vertical shifts with the *degressive* friction factor ``lambda'_mu = A_mu lambda*_mu /
  (1 + (A_mu - 1) lambda*_mu)``, ``A_mu = 10`` (Pacejka 2012 Eq. 4.E8), in ``S_Vx`` (Eq. 4.E18) and
  ``S_Vy`` (Eq. 4.E29); MF 5.2 uses ``lambda_mu`` itself. The two agree at ``lambda_mu = 1``; at
  ``LMUY = 0.3`` (a snow fit) ``lambda' = 0.81``, 2.7 times the MF 5.2 shift. And the exponent PKY4 of
  the cornering stiffness is fixed at 2 in MF 5.2 (its default here). (MFeval applies
  ``lambda'_mu`` to every version; vehsim follows each version's equation manual.)
* Tire side (``TYRESIDE`` of [MODEL], ``LEFT`` by default as in MF-Tyre): the coefficients describe
  the tire mounted on that side. On the other side the tire is its mirror image,
  ``Fx'(kappa, alpha) = Fx(kappa, -alpha)``, ``Fy'(kappa, alpha) = -Fy(kappa, -alpha)`` (MF-Tyre
  user manual, "tyre side"; the skew-symmetric mirroring of the MATLAB Magic Formula Tyre
  Library's ``eval``). At zero camber that is the same tire with the sign of every coefficient
  that is odd in ``alpha`` reversed (PHY1, PHY2, PVY1, PVY2, PEY3, RHX1, RBY3, RVY1, RVY2):
  :meth:`MagicFormula.mirrored`. The vehicle puts the mirrored tire on the wheels of the other
  side (:func:`vehsim.vehicle.road.resolve_road`), so that the conicity-like shifts of a left and
  a right tire cancel on a car going straight, as on a real car.
* Slips: the TNO/ADAMS ``.tir`` convention (MF-Tyre 6.1 manual, "Axis systems"; MFeval) is ISO
  with ``kappa = -V_sx / V_x`` and ``tan(alpha) = V_sy / |V_x|``. vehsim's ``slip_angle =
  arctan(v_y / v_x)`` (thesis Eq. 4.4) *is* that ``alpha``; the lateral force opposes it through
  the sign of the coefficients (``PKY1 < 0`` in every ISO ``.tir`` file: ``K_ya < 0``). The
  slip angle enters as ``alpha* = tan(alpha)`` (Eq. 4.E3). ``kappa = (R w - v_x) / v_x``, so vehsim's
  braking slip ratio (Eq. 4.3) equals ``kappa`` and a driving one ``s`` gives ``kappa = s / (1 - s)``;
  ``s`` is clipped at ``1 - 1e-9`` (``kappa <= 1e9``, far past saturation) to keep ``kappa``
  finite for a wheel spinning at standstill.
* ``Fz = 0`` gives zero force (the peak factors D vanish; the stiffness factors B are computed
  with a safe denominator, as MFeval's ``epsilon``).

The equations are written once, as laws (:mod:`vehsim.kernels`: :func:`mf_slips_law`,
:func:`mf_forces_law` and the pure-slip, weight, load, friction and stiffness laws it calls), with
the coefficients passed by name in an :meth:`MagicFormula.record`: :class:`MagicFormula` runs them on
numpy arrays, and the compiled vehicle engine calls :func:`magic_formula_kernel` per wheel.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from importlib.resources import as_file, files
from typing import ClassVar, NamedTuple

import numpy as np

from ..io.tir import TirFile, TirFormatError, read_tir
from ..kernels import law, minimum, where
from .base import KernelEffect

__all__ = ["MagicFormula", "MagicFormulaParameterError", "MFForces", "mf_slips", "mf_slips_law",
           "mf_forces_law", "magic_formula_kernel", "EXAMPLE_TIR", "FITTYP_MF52",
           "FITTYP_MF61", "TYRE_SIDES", "degressive_friction_scaling"]

#: File name of the shipped illustrative property file in ``vehsim/data``.
EXAMPLE_TIR = "example_205_60R16_snow.tir"

#: Largest driving slip ratio used in ``kappa = s / (1 - s)``.
MAX_DRIVING_SLIP = 1.0 - 1e-9

#: The loads over which ``__post_init__`` checks that the coefficients describe a physical tire:
#: ``0 < Fz <= 3 Fz0'`` (dfz in [-1, 2]), the range a passenger car's wheels reach with load transfer.
_CHECKED_DFZ = (-1.0, 2.0)

#: FITTYP values of MF 5.2 files (MF-Tyre 5.2: 6, MSC PAC2002 / MF-Tyre 5.2 alternative: 21).
FITTYP_MF52 = (6, 21)
#: FITTYP values of MF 6.x files; 62 (MF 6.2) has the force equations of 6.1 at zero camber and
#: nominal pressure.
FITTYP_MF61 = (61, 62)
#: Accepted TYRESIDE values (upper case); SYMMETRIC: the same tire on both sides, never mirrored.
TYRE_SIDES = ("LEFT", "RIGHT", "SYMMETRIC")
#: Coefficients odd in the slip angle at zero camber: their sign flips for a mirrored tire.
_ODD_IN_ALPHA = ("PHY1", "PHY2", "PVY1", "PVY2", "PEY3", "RHX1", "RBY3", "RVY1", "RVY2")
#: ``A_mu`` of the degressive friction factor, Pacejka 2012 Eq. (4.E8).
A_MU = 10.0


def degressive_friction_scaling(lambda_mu):
    """``lambda'_mu = A_mu lambda_mu / (1 + (A_mu - 1) lambda_mu)``, ``A_mu = 10``, Pacejka 2012 Eq. (4.E8).

    The MF 6.1 factor on the vertical shifts (Eq. 4.E18, 4.E29): a friction scaled down to 0.3 of the
    fitted one keeps 0.81 of its shifts. ``lambda*_mu = lambda_mu`` here (no slip-speed
    dependence, LMUV = 0, Eq. 4.E7).

    Examples
    --------
    >>> round(degressive_friction_scaling(0.3), 4), degressive_friction_scaling(1.0)
    (0.8108, 1.0)
    """
    return A_MU * lambda_mu / (1.0 + (A_MU - 1.0) * lambda_mu)


class MagicFormulaParameterError(ValueError):
    """An invalid Magic Formula coefficient; ``parameter`` names it."""

    def __init__(self, parameter: str, message: str):
        super().__init__(message)
        self.parameter = parameter


class MFForces(NamedTuple):
    """Magic Formula forces and their pure-slip parts and weights (arrays, broadcast shape)."""

    Fx: np.ndarray     #: combined longitudinal force Gxa Fx0 [N], Eq. (4.E50)
    Fy: np.ndarray     #: combined lateral force Gyk Fy0 + SVyk [N], Eq. (4.E58)
    Fx0: np.ndarray    #: pure longitudinal force [N], Eq. (4.E9)
    Fy0: np.ndarray    #: pure lateral force [N], Eq. (4.E19)
    Gxa: np.ndarray    #: weight of Fx0 under side slip [-], Eq. (4.E51)
    Gyk: np.ndarray    #: weight of Fy0 under longitudinal slip [-], Eq. (4.E59)
    SVyk: np.ndarray   #: kappa-induced side force [N], Eq. (4.E66)


@law
def mf_slips_law(slip_ratio, slip_angle):
    """Magic Formula slips ``(kappa, alpha*)`` from vehsim's slip ratio and slip angle (a law).

    ``kappa = (R w - v_x) / v_x``: equal to ``slip_ratio`` when braking (Eq. 4.3, braking branch)
    and ``s / (1 - s)`` when driving (``s`` clipped at :data:`MAX_DRIVING_SLIP`);
    ``alpha* = tan(slip_angle) = v_y / v_x`` (Pacejka Eq. 4.E3, TNO ISO sign, see module docstring).

    Parameters
    ----------
    slip_ratio : array_like
        Practical slip [-], thesis Eq. (4.3), in [-1, 1].
    slip_angle : array_like
        Slip angle [rad], thesis Eq. (4.4).

    Returns
    -------
    kappa, alpha_star : ndarray or float
    """
    s = slip_ratio
    kappa = where(s > 0, s / (1.0 - minimum(s, MAX_DRIVING_SLIP)), s)
    return kappa, np.tan(slip_angle)


def mf_slips(slip_ratio, slip_angle):
    """:func:`mf_slips_law` on arrays (``slip_ratio`` converted to a float array)."""
    return mf_slips_law(np.asarray(slip_ratio, dtype=float), slip_angle)


@law
def mf_angle_law(B, C, E, x):
    """``C atan(Bx - E (Bx - atan Bx))``, the argument of the Magic Formula, Eq. (4.E9)."""
    Bx = B * x
    return C * np.arctan(Bx - E * (Bx - np.arctan(Bx)))


@law
def mf_lin(c0, c1, dfz):
    """``c0 + c1 dfz``; just ``c0`` when ``c1 = 0`` (saves array work on small calls)."""
    if c1 != 0.0:
        return c0 + c1 * dfz
    return c0


@law
def mf_pure_slip_law(x, Fz, C, mu, K, E, S_V):
    """Pure-slip force ``D sin(C atan(B x - E (B x - atan B x))) + S_V``, Eq. (4.E9)/(4.E19).

    ``D = mu Fz`` (Eq. 4.E12/4.E22), ``B = K / (C D)`` (Eq. 4.E16/4.E26, with a safe denominator
    where ``D = 0``: then ``K = 0`` too) and the curvature limited to ``E <= 1``; ``x`` is the
    shifted slip (Eq. 4.E10/4.E20), ``S_V`` the vertical shift [N]. One law for ``Fx0`` and ``Fy0``.
    """
    D = mu * Fz
    CD = C * D
    B = K / where(CD == 0.0, 1.0, CD)
    return D * np.sin(mf_angle_law(B, C, minimum(E, 1.0), x)) + S_V


@law
def mf_weight_law(B, C, E, x, S_H, shifted):
    """Combined-slip weight ``cos(C atan(B x_S - E (B x_S - atan B x_S))) / cos(... S_H ...)``,
    ``x_S = x + S_H``, Eq. (4.E51)-(4.E53) / (4.E59)-(4.E61); ``shifted`` False: ``S_H = 0`` and the
    denominator is 1. ``E <= 1``."""
    E = minimum(E, 1.0)
    G = np.cos(mf_angle_law(B, C, E, x + S_H))
    if shifted:
        G = G / np.cos(mf_angle_law(B, C, E, S_H))
    return G


@law
def mf_load_law(Fz, p):
    """Normalised load change ``dfz = (Fz - Fz0') / Fz0'``, ``Fz0' = LFZO FNOMIN``, Eq. (4.E1)-(4.E2a)."""
    return (Fz - p.Fz0) / p.Fz0


@law
def mf_friction_law(dfz, p):
    """Peak factors ``(mu_x, mu_y) = ((PDX1 + PDX2 dfz) LMUX, (PDY1 + PDY2 dfz) LMUY)``, Eq. (4.E13)/(4.E23)."""
    return mf_lin(p.PDX1, p.PDX2, dfz) * p.LMUX, mf_lin(p.PDY1, p.PDY2, dfz) * p.LMUY


@law
def mf_longitudinal_stiffness_law(Fz, dfz, p):
    """``Kxk = Fz (PKX1 + PKX2 dfz) exp(PKX3 dfz) LKX`` [N per unit kappa], Eq. (4.E15)."""
    Kxk = Fz * (mf_lin(p.PKX1, p.PKX2, dfz) * p.LKX)
    if p.PKX3 != 0.0:
        Kxk = Kxk * np.exp(p.PKX3 * dfz)
    return Kxk


@law
def mf_cornering_stiffness_law(Fz, p):
    """``Kya = PKY1 Fz0' sin(PKY4 atan(Fz / (PKY2 Fz0'))) LKY`` [N/rad], Eq. (4.E25); < 0 (ISO).

    ``sin(2 atan x) = 2 x / (1 + x^2)`` when ``PKY4 = 2`` (MF 5.2).
    """
    x = Fz / (p.PKY2 * p.Fz0)
    if p.PKY4 == 2.0:
        load_shape = 2.0 * x / (1.0 + x * x)
    else:
        load_shape = np.sin(p.PKY4 * np.arctan(x))
    return p.PKY1 * p.Fz0 * p.LKY * load_shape


@law
def mf_forces_law(kappa, a, Fz, p):
    """Combined-slip Magic Formula at zero camber, Eq. (4.E9)-(4.E67), as an :class:`MFForces` (a law).

    Branches only on coefficients of the record ``p`` (:meth:`MagicFormula.record`), to skip terms that are
    exactly zero or one for them (e.g. no shift: the weight's denominator ``cos(0) = 1``); the
    inputs are numbers or arrays of one shape.

    Parameters
    ----------
    kappa : array_like
        Longitudinal slip ``(R w - v_x) / v_x`` [-] (-1 locked wheel).
    a : array_like
        ``alpha* = tan(alpha)`` [-] (ISO; vehsim's ``tan(slip_angle)``).
    Fz : array_like
        Vertical load [N], >= 0.
    p : NamedTuple
        The tire's coefficients (:meth:`MagicFormula.record`: every coefficient by its ``.tir`` name, ``Fz0``, ``LMUX_SV``, ``LMUY_SV``).
    """
    dfz = mf_load_law(Fz, p)                                                       # (4.E2a)
    mux, muy = mf_friction_law(dfz, p)                                             # (4.E13), (4.E23)

    # pure longitudinal slip, Eq. (4.E9)-(4.E18)
    kx = kappa                                                                     # (4.E10)
    if p.PHX1 != 0.0 or p.PHX2 != 0.0:
        kx = kappa + mf_lin(p.PHX1, p.PHX2, dfz) * p.LHX                           # SHx, (4.E17)
    Ex = mf_lin(p.PEX1, p.PEX2, dfz) * p.LEX                                       # (4.E14)
    if p.PEX3 != 0.0:
        Ex = Ex + p.PEX3 * p.LEX * dfz * dfz
    if p.PEX4 != 0.0:
        Ex = Ex * (1.0 - p.PEX4 * np.sign(kx))
    SVx = 0.0 * Fz
    if p.PVX1 != 0.0 or p.PVX2 != 0.0:
        SVx = mf_lin(p.PVX1, p.PVX2, dfz) * p.LVX * p.LMUX_SV * Fz                 # (4.E18)
    Fx0 = mf_pure_slip_law(kx, Fz, p.PCX1 * p.LCX, mux, mf_longitudinal_stiffness_law(Fz, dfz, p), Ex, SVx)

    # pure lateral slip, Eq. (4.E19)-(4.E30), gamma = 0
    ay = a                                                                         # (4.E20)
    if p.PHY1 != 0.0 or p.PHY2 != 0.0:
        ay = a + mf_lin(p.PHY1, p.PHY2, dfz) * p.LHY                               # SHy, (4.E27)
    Ey = mf_lin(p.PEY1, p.PEY2, dfz) * p.LEY                                       # (4.E24)
    if p.PEY3 != 0.0:
        Ey = Ey * (1.0 - p.PEY3 * np.sign(ay))
    SVy = 0.0 * Fz
    if p.PVY1 != 0.0 or p.PVY2 != 0.0:
        SVy = mf_lin(p.PVY1, p.PVY2, dfz) * p.LVY * p.LMUY_SV * Fz                 # (4.E29)
    Fy0 = mf_pure_slip_law(ay, Fz, p.PCY1 * p.LCY, muy, mf_cornering_stiffness_law(Fz, p), Ey, SVy)

    # combined slip, longitudinal: Fx = Gxa Fx0, Eq. (4.E50)-(4.E57)
    Bxa = p.RBX1 * p.LXAL / np.sqrt(1.0 + (p.RBX2 * kappa) ** 2)                   # (4.E54)
    Gxa = mf_weight_law(Bxa, p.RCX1, mf_lin(p.REX1, p.REX2, dfz), a, p.RHX1, p.RHX1 != 0.0)  # (4.E51)-(4.E56)

    # combined slip, lateral: Fy = Gyk Fy0 + SVyk, Eq. (4.E58)-(4.E67)
    Byk = p.RBY1 * p.LYKA / np.sqrt(1.0 + (p.RBY2 * (a - p.RBY3)) ** 2)            # (4.E62)
    Gyk = mf_weight_law(Byk, p.RCY1, mf_lin(p.REY1, p.REY2, dfz), kappa, mf_lin(p.RHY1, p.RHY2, dfz),
                        p.RHY1 != 0.0 or p.RHY2 != 0.0)                            # (4.E59)-(4.E65)
    SVyk = 0.0 * Fz
    if (p.RVY1 != 0.0 or p.RVY2 != 0.0) and p.RVY5 != 0.0 and p.LVYKA != 0.0:
        DVyk = muy * Fz * (p.RVY1 + p.RVY2 * dfz) / np.sqrt(1.0 + (p.RVY4 * a) ** 2)   # (4.E67)
        SVyk = DVyk * np.sin(p.RVY5 * np.arctan(p.RVY6 * kappa)) * p.LVYKA             # (4.E66)
    return MFForces(Gxa * Fx0, Gyk * Fy0 + SVyk, Fx0, Fy0, Gxa, Gyk, SVyk)


def magic_formula_kernel(kin, p):
    """Kernel of :class:`MagicFormula`: :func:`mf_forces_law` on a wheel state ``kin`` (arrays or one
    point), its slips from :func:`mf_slips_law`; returns ``(Fx, Fy)`` [N]."""
    kappa, alpha_star = mf_slips_law(kin.slip_ratio, kin.slip_angle)
    out = mf_forces_law(kappa, alpha_star, kin.Fz, p)
    return out.Fx, out.Fy


_SCALING = ("LFZO", "LCX", "LMUX", "LEX", "LKX", "LHX", "LVX",
            "LCY", "LMUY", "LEY", "LKY", "LHY", "LVY", "LXAL", "LYKA", "LVYKA")

#: .tir section of every coefficient, and whether a file must set it.
_REQUIRED = {
    "VERTICAL": ("FNOMIN",),
    "LONGITUDINAL_COEFFICIENTS": ("PCX1", "PDX1", "PKX1", "RBX1", "RCX1"),
    "LATERAL_COEFFICIENTS": ("PCY1", "PDY1", "PKY1", "PKY2", "RBY1", "RCY1"),
}
_OPTIONAL = {
    "LONGITUDINAL_COEFFICIENTS": ("PDX2", "PEX1", "PEX2", "PEX3", "PEX4", "PKX2", "PKX3", "PHX1", "PHX2",
                                  "PVX1", "PVX2", "RBX2", "REX1", "REX2", "RHX1"),
    "LATERAL_COEFFICIENTS": ("PDY2", "PEY1", "PEY2", "PEY3", "PKY4", "PHY1", "PHY2", "PVY1", "PVY2",
                             "RBY2", "RBY3", "REY1", "REY2", "RHY1", "RHY2",
                             "RVY1", "RVY2", "RVY4", "RVY5", "RVY6"),
    "SCALING_COEFFICIENTS": _SCALING,
}


@dataclass(frozen=True, kw_only=True)
class MagicFormula(KernelEffect):
    """Magic Formula 5.2 / 6.1 tire (zero camber) as a vehsim tire effect.

    Fields carry the ``.tir`` names and meanings (MF-Tyre manual); all are dimensionless except
    ``FNOMIN`` [N] and the angle-valued ones (PHY1-2, RHX1, RBY3 [rad]; PKY1, RBX1, RBY2, RVY4
    [1/rad]). Optional coefficients default to 0, scaling factors to 1, ``PKY4`` to 2 (MF 5.2).

    Parameters
    ----------
    FNOMIN : float
        Nominal load ``Fz0`` [N], > 0.
    PCX1, PDX1, PDX2, PEX1, PEX2, PEX3, PEX4, PKX1, PKX2, PKX3, PHX1, PHX2, PVX1, PVX2 : float
        Pure longitudinal slip, Eq. (4.E9)-(4.E18): shape C, peak mu (and its load dependence),
        curvature E (PEX4: driving/braking asymmetry), slip stiffness per load
        ``Kxk / Fz = (PKX1 + PKX2 dfz) exp(PKX3 dfz)``, horizontal and vertical shifts.
    PCY1, PDY1, PDY2, PEY1, PEY2, PEY3, PKY1, PKY2, PKY4, PHY1, PHY2, PVY1, PVY2 : float
        Pure lateral slip, Eq. (4.E19)-(4.E30):
        ``Kya = PKY1 Fz0' sin(PKY4 atan(Fz / (PKY2 Fz0'))) LKY`` (negative: ISO sign).
    RBX1, RBX2, RCX1, REX1, REX2, RHX1 : float
        ``Gxa``, Eq. (4.E51)-(4.E57).
    RBY1, RBY2, RBY3, RCY1, REY1, REY2, RHY1, RHY2, RVY1, RVY2, RVY4, RVY5, RVY6 : float
        ``Gyk`` and ``SVyk``, Eq. (4.E59)-(4.E67).
    LFZO, LCX, LMUX, LEX, LKX, LHX, LVX, LCY, LMUY, LEY, LKY, LHY, LVY, LXAL, LYKA, LVYKA : float
        Scaling factors (1 = as fitted). LMUX, LMUY, LKX and LKY are fittable.
    FITTYP : int
        Equations: 61 or 62 = MF 6.1 (default), 6 or 21 = MF 5.2 (module docstring).
    TYRESIDE : {"LEFT", "RIGHT", "SYMMETRIC"}
        Side the coefficients describe (module docstring); see :meth:`for_side`.
    name : str
        Effect label.

    Examples
    --------
    >>> mf = MagicFormula.from_tir()            # the shipped illustrative snow tire
    >>> from vehsim.tires import TireModel
    >>> Fx, Fy = TireModel((mf,)).forces(slip_ratio=-0.1, slip_angle=0.05, Fz=4000.0, vx=10.0)
    >>> bool(Fx < 0 and Fy < 0)                 # braking, sliding left: force back and right
    True
    """

    FNOMIN: float
    # pure longitudinal
    PCX1: float
    PDX1: float
    PDX2: float = 0.0
    PEX1: float = 0.0
    PEX2: float = 0.0
    PEX3: float = 0.0
    PEX4: float = 0.0
    PKX1: float
    PKX2: float = 0.0
    PKX3: float = 0.0
    PHX1: float = 0.0
    PHX2: float = 0.0
    PVX1: float = 0.0
    PVX2: float = 0.0
    # pure lateral
    PCY1: float
    PDY1: float
    PDY2: float = 0.0
    PEY1: float = 0.0
    PEY2: float = 0.0
    PEY3: float = 0.0
    PKY1: float
    PKY2: float
    PKY4: float = 2.0
    PHY1: float = 0.0
    PHY2: float = 0.0
    PVY1: float = 0.0
    PVY2: float = 0.0
    # combined longitudinal
    RBX1: float
    RBX2: float = 0.0
    RCX1: float
    REX1: float = 0.0
    REX2: float = 0.0
    RHX1: float = 0.0
    # combined lateral
    RBY1: float
    RBY2: float = 0.0
    RBY3: float = 0.0
    RCY1: float
    REY1: float = 0.0
    REY2: float = 0.0
    RHY1: float = 0.0
    RHY2: float = 0.0
    RVY1: float = 0.0
    RVY2: float = 0.0
    RVY4: float = 0.0
    RVY5: float = 0.0
    RVY6: float = 0.0
    # scaling
    LFZO: float = 1.0
    LCX: float = 1.0
    LMUX: float = 1.0
    LEX: float = 1.0
    LKX: float = 1.0
    LHX: float = 1.0
    LVX: float = 1.0
    LCY: float = 1.0
    LMUY: float = 1.0
    LEY: float = 1.0
    LKY: float = 1.0
    LHY: float = 1.0
    LVY: float = 1.0
    LXAL: float = 1.0
    LYKA: float = 1.0
    LVYKA: float = 1.0
    # version and side ([MODEL])
    FITTYP: int = 61
    TYRESIDE: str = "LEFT"
    name: str = "magic_formula"

    fit_bounds: ClassVar[dict] = {"LMUX": (0.05, 3.0), "LMUY": (0.05, 3.0), "LKX": (0.05, 10.0), "LKY": (0.05, 10.0)}
    #: Scalings of the shipped snow .tir within a factor 2 (docs/tires.md, "Plausible ranges").
    plausible_bounds: ClassVar[dict] = {"LMUX": (0.5, 2.0), "LMUY": (0.5, 2.0), "LKX": (0.5, 2.0), "LKY": (0.5, 2.0)}

    def __post_init__(self):
        side = self.TYRESIDE.upper() if isinstance(self.TYRESIDE, str) else self.TYRESIDE
        if side not in TYRE_SIDES:
            raise MagicFormulaParameterError("TYRESIDE", f"MagicFormula.TYRESIDE must be one of {', '.join(TYRE_SIDES)} "
                                                         f"(any case), got {self.TYRESIDE!r}")
        object.__setattr__(self, "TYRESIDE", side)
        if isinstance(self.FITTYP, bool) or self.FITTYP not in FITTYP_MF52 + FITTYP_MF61:
            raise MagicFormulaParameterError(
                "FITTYP", f"MagicFormula.FITTYP must be {' or '.join(map(str, FITTYP_MF61))} (MF 6.1) or "
                          f"{' or '.join(map(str, FITTYP_MF52))} (MF 5.2), got {self.FITTYP!r}")
        object.__setattr__(self, "FITTYP", int(self.FITTYP))
        for f in dataclasses.fields(self):
            if f.name in ("name", "FITTYP", "TYRESIDE"):
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not np.isfinite(value):
                raise MagicFormulaParameterError(f.name, f"MagicFormula.{f.name} must be a finite number, got {value!r}")
            object.__setattr__(self, f.name, float(value))
        positive = ("FNOMIN", "PCX1", "PDX1", "PKX1", "PCY1", "PDY1", "PKY2", "PKY4", "RCX1", "RCY1",
                    "LFZO", "LCX", "LMUX", "LKX", "LCY", "LMUY", "LKY")
        for pname in positive:
            if not getattr(self, pname) > 0:
                raise MagicFormulaParameterError(pname, f"MagicFormula.{pname} must be > 0, got {getattr(self, pname)!r}")
        for pname in set(_SCALING) - set(positive):
            if getattr(self, pname) < 0:
                raise MagicFormulaParameterError(pname, f"MagicFormula.{pname} (a scaling factor) must be >= 0, "
                                                        f"got {getattr(self, pname)!r}")
        if not self.PKY1 < 0:
            raise MagicFormulaParameterError(
                "PKY1", f"MagicFormula.PKY1 must be < 0 (ISO sign of .tir files: tan(alpha) = V_sy/|V_x| and "
                        f"the side force opposes it, K_ya = PKY1 Fz0 ... < 0), got {self.PKY1!r}; a positive PKY1 "
                        "comes from a file in another sign convention (e.g. SAE or Pacejka's adapted ISO-W)")
        for dfz in _CHECKED_DFZ:
            load = f"Fz = {(1 + dfz) * self.LFZO * self.FNOMIN:.0f} N (dfz = {dfz:g})"
            if not self.PDX1 + self.PDX2 * dfz > 0:
                raise MagicFormulaParameterError(
                    "PDX2", f"MagicFormula: longitudinal friction PDX1 + PDX2 dfz must stay > 0 up to 3 FNOMIN, "
                            f"is {self.PDX1 + self.PDX2 * dfz:.4g} at {load}")
            if not self.PDY1 + self.PDY2 * dfz > 0:
                raise MagicFormulaParameterError(
                    "PDY2", f"MagicFormula: lateral friction PDY1 + PDY2 dfz must stay > 0 up to 3 FNOMIN, "
                            f"is {self.PDY1 + self.PDY2 * dfz:.4g} at {load}")
            if not self.PKX1 + self.PKX2 * dfz > 0:
                raise MagicFormulaParameterError(
                    "PKX2", f"MagicFormula: slip stiffness PKX1 + PKX2 dfz must stay > 0 up to 3 FNOMIN, "
                            f"is {self.PKX1 + self.PKX2 * dfz:.4g} at {load}")
        if not self.PKY4 * np.arctan((1 + _CHECKED_DFZ[1]) / self.PKY2) < np.pi:
            raise MagicFormulaParameterError(
                "PKY4", f"MagicFormula: the cornering stiffness changes sign below 3 FNOMIN "
                        f"(PKY4 atan(3 / PKY2) >= pi with PKY4 = {self.PKY4}, PKY2 = {self.PKY2})")

    # -- derived quantities ------------------------------------------------------------------------
    @property
    def version(self) -> str:
        """``"6.1"`` or ``"5.2"``: the equations :attr:`FITTYP` selects."""
        return "6.1" if self.FITTYP in FITTYP_MF61 else "5.2"

    @property
    def shift_friction_scaling(self) -> tuple[float, float]:
        """Friction scaling ``(x, y)`` of the vertical shifts S_Vx, S_Vy: ``lambda'_mu`` (Eq. 4.E8) in
        MF 6.1, ``lambda_mu`` in MF 5.2."""
        if self.version == "6.1":
            return degressive_friction_scaling(self.LMUX), degressive_friction_scaling(self.LMUY)
        return self.LMUX, self.LMUY

    def mirrored(self) -> "MagicFormula":
        """The same tire mounted on the other side: ``Fx(kappa, -alpha)``, ``-Fy(kappa, -alpha)``.

        At zero camber this reverses the coefficients odd in the slip angle (module docstring) and
        swaps LEFT and RIGHT; a SYMMETRIC tire is returned unchanged.
        """
        if self.TYRESIDE == "SYMMETRIC":
            return self
        flipped = {k: -getattr(self, k) for k in _ODD_IN_ALPHA}
        return dataclasses.replace(self, **flipped, TYRESIDE="RIGHT" if self.TYRESIDE == "LEFT" else "LEFT")

    def for_side(self, side: str) -> "MagicFormula":
        """This tire as mounted on ``side`` (``"left"`` or ``"right"``): itself or :meth:`mirrored`."""
        side = str(side).upper()
        if side not in ("LEFT", "RIGHT"):
            raise ValueError(f"side must be 'left' or 'right', got {side.lower()!r}")
        return self if self.TYRESIDE in (side, "SYMMETRIC") else self.mirrored()

    @property
    def nominal_load_N(self) -> float:
        """``Fz0' = LFZO FNOMIN`` [N], Eq. (4.E1)."""
        return self.LFZO * self.FNOMIN

    def longitudinal_slip_stiffness(self, Fz):
        """``Kxk = Fz (PKX1 + PKX2 dfz) exp(PKX3 dfz) LKX`` [N per unit kappa], Eq. (4.E15)."""
        Fz = np.asarray(Fz, float)
        p = self.record()
        return mf_longitudinal_stiffness_law(Fz, mf_load_law(Fz, p), p)

    def cornering_stiffness(self, Fz):
        """``Kya = PKY1 Fz0' sin(PKY4 atan(Fz / (PKY2 Fz0'))) LKY`` [N/rad], Eq. (4.E25); < 0 (ISO)."""
        return mf_cornering_stiffness_law(np.asarray(Fz, float), self.record())

    def peak_friction(self, Fz):
        """Peak factors ``(mu_x, mu_y) = ((PDX1 + PDX2 dfz) LMUX, (PDY1 + PDY2 dfz) LMUY)``, Eq. (4.E13)/(4.E23)."""
        p = self.record()
        dfz = mf_load_law(np.asarray(Fz, float), p)
        mux, muy = mf_friction_law(dfz, p)
        return mux + 0.0 * dfz, muy + 0.0 * dfz       # the shape of Fz also where mu is load-independent

    # -- evaluation --------------------------------------------------------------------------------
    def evaluate(self, kappa, alpha_star, Fz) -> MFForces:
        """Combined-slip Magic Formula in MF's own slips, Eq. (4.E9)-(4.E67) at zero camber.

        :func:`mf_forces_law` on the broadcast inputs (the law the compiled engine runs per wheel).

        Parameters
        ----------
        kappa : array_like
            Longitudinal slip ``(R w - v_x) / v_x`` [-] (-1 locked wheel).
        alpha_star : array_like
            ``tan(alpha) = v_y / v_x`` [-] (ISO; vehsim's ``tan(slip_angle)``).
        Fz : array_like
            Vertical load [N], >= 0.

        Returns
        -------
        MFForces
            ``Fx, Fy`` and the pure-slip forces and weights they are made of.
        """
        kappa, a, Fz = np.broadcast_arrays(np.asarray(kappa, float), np.asarray(alpha_star, float),
                                           np.asarray(Fz, float))
        return mf_forces_law(kappa, a, Fz, self.record())

    #: The force law, run on arrays here and compiled per wheel by the vehicle (vehsim.kernels).
    kernel = staticmethod(magic_formula_kernel)

    def derived(self) -> dict:
        """``Fz0 = LFZO FNOMIN`` and the friction scaling of the vertical shifts (``lambda'_mu`` in
        MF 6.1, ``lambda_mu`` in MF 5.2, :attr:`shift_friction_scaling`): what the version adds to
        the coefficients. A mirrored tire (:meth:`mirrored`) is another record."""
        shift_x, shift_y = self.shift_friction_scaling
        return {"Fz0": self.nominal_load_N, "LMUX_SV": shift_x, "LMUY_SV": shift_y}

    # -- construction ------------------------------------------------------------------------------
    @classmethod
    def from_tir(cls, tir_file=None, name: str = "magic_formula") -> "MagicFormula":
        """Build from a ``.tir`` property file (MF 5.2 / 6.1 keys, any [UNITS]).

        Parameters
        ----------
        tir_file : str, path-like, TirFile or None
            The property file; None = the shipped illustrative ``example_205_60R16_snow.tir``
            (a winter tire on hard-packed snow, fitted to vehsim's ``double`` model). [MODEL]
            FITTYP selects the equations (61/62: MF 6.1, 6/21: MF 5.2; absent: PROPERTY_FILE_FORMAT
            PAC2002 means MF 5.2, anything else MF 6.1) and TYRESIDE the side (default LEFT).
            Keys written without a value (``PRESMIN =``, as MF tools export unset entries) count
            as not set.
        name : str
            Effect label.

        Returns
        -------
        MagicFormula

        Raises
        ------
        FileNotFoundError
            If the file does not exist.
        vehsim.io.tir.TirFormatError
            On malformed content, a missing required key (FNOMIN in [VERTICAL]; PCX1, PDX1, PKX1,
            RBX1, RCX1 in [LONGITUDINAL_COEFFICIENTS]; PCY1, PDY1, PKY1, PKY2, RBY1, RCY1 in
            [LATERAL_COEFFICIENTS]) or an invalid value, naming the file, key and line.
        """

        if tir_file is None:
            with as_file(files("vehsim").joinpath("data", EXAMPLE_TIR)) as path:
                tir = read_tir(path)
        elif isinstance(tir_file, TirFile):
            tir = tir_file
        else:
            tir = read_tir(os.fspath(tir_file))

        values = {}
        for section, keys in _REQUIRED.items():
            for key in keys:
                if (section, key) in tir.empty:
                    raise TirFormatError(f"{tir.path}, line {tir.empty[(section, key)]}: required key {key} in "
                                         f"[{section}] has no value; write its number after the '='")
                if not tir.has(key, section):
                    elsewhere = [s for s, params in tir.sections.items() if key in params]
                    hint = (f"; it is set in [{elsewhere[0]}] (line {tir.lines[(elsewhere[0], key)]}), move it"
                            if elsewhere else "; the Magic Formula cannot be evaluated without it")
                    raise TirFormatError(f"{tir.path}: required key {key} is missing from [{section}]{hint}")
                values[key] = tir.number(key, section=section)
        for section, keys in _OPTIONAL.items():
            for key in keys:
                if tir.has(key, section):
                    values[key] = tir.number(key, section=section)
        values["FITTYP"] = _fittyp(tir)
        if tir.has("TYRESIDE", "MODEL"):
            side = tir.get("TYRESIDE", section="MODEL")
            if not isinstance(side, str) or side.upper() not in TYRE_SIDES:
                raise TirFormatError(f"{tir.path}, line {tir.line_of('TYRESIDE', 'MODEL')}: TYRESIDE must be "
                                     f"'LEFT', 'RIGHT' or 'SYMMETRIC', got {side!r}")
            values["TYRESIDE"] = side.upper()
        try:
            return cls(**values, name=name)
        except MagicFormulaParameterError as err:
            section = next(s for table in (_REQUIRED, _OPTIONAL) for s, keys in table.items() if err.parameter in keys)
            line = tir.line_of(err.parameter, section)
            where = f", line {line}" if line else f" (default of {err.parameter}, not set in the file)"
            raise TirFormatError(f"{tir.path}{where}: {err}") from None


def _fittyp(tir) -> int:
    """The equations a .tir file asks for: FITTYP of [MODEL]; without it PROPERTY_FILE_FORMAT
    (``PAC2002`` / ``MF_05`` = MF 5.2), else MF 6.1 (Pacejka 2012, vehsim's default)."""

    if tir.has("FITTYP", "MODEL"):
        value = tir.get("FITTYP", section="MODEL")
        if isinstance(value, float) and value.is_integer() and int(value) in FITTYP_MF52 + FITTYP_MF61:
            return int(value)
        raise TirFormatError(
            f"{tir.path}, line {tir.line_of('FITTYP', 'MODEL')}: FITTYP = {value!r} is not a Magic Formula version "
            f"vehsim evaluates; use {' or '.join(map(str, FITTYP_MF61))} (MF 6.1/6.2) or "
            f"{' or '.join(map(str, FITTYP_MF52))} (MF 5.2)")
    fmt = tir.get("PROPERTY_FILE_FORMAT", section="MODEL")
    if isinstance(fmt, str) and fmt.upper() in ("PAC2002", "MF_05", "MF_52", "MF52"):
        return FITTYP_MF52[0]
    return FITTYP_MF61[0]
