"""Tire-on-snow forces for the calibration ensembles, written for the benchmark from the thesis.

Nothing here imports vehsim: the calibration truth must not share vehsim's kernels, so that a
mistake in them cannot hide in the test data. Every number is transcribed from the thesis
(Baliga & Hiregoudar 2018) below, in SI units.

* Kinematics, Eq. (4.3)-(4.7): practical slip ratio ``s`` and slip angle to the theoretical slips
  ``sigma = v_s / v_c`` of the brush model.
* Brush contact, Eq. (4.8)-(4.29), integrated **numerically** along the contact patch for any
  pressure distribution ``q_z(x)``: a bristle entering at the leading edge ``x = a`` adheres
  (deflection ``-sigma (a - x)``, Eq. 4.14-4.15, force ``c_p delta``, Eq. 4.16-4.17) until its
  force reaches ``mu q_z(x)`` (Eq. 4.20-4.21) and slides from there on with ``mu_k q_z`` against
  the sliding velocity. With the parabolic ``q_z`` of Eq. (4.22) this is the closed form (4.28)-(4.29);
  another distribution (a flatter patch, as real tires have) is the base discrepancy of ensemble B.
* Snow-snow contact with void fill, Eq. (5.3)-(5.7): the snow bristles form ``d = H`` behind the
  leading edge (the void-fill time ``H / V_x`` times ``V_x``), so their contact is ``2a - d`` long.
* Snow braking, Eq. (5.8)-(5.17): sinkage ``h0`` from the vertical equilibrium of blocks and voids
  on the patch and the leading-edge arc, and the horizontal force of the compacted step.
* Bulldozing, Hegedus, Eq. (5.18)-(5.24), integrated numerically over the sidewall arc.
* Digging, Eq. (5.25)-(5.28): claw ploughing over the sliding region and the traction-only
  excavation spring-back.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

G = 9.81
KGF_CM2 = 98066.5                                   # Pa per kgf/cm^2

# -- thesis numbers ----------------------------------------------------------------------------
#: Table 5.1 / 5.2, nordic tire: mu_k, C_x, C_y (lumped stiffness 2 a^2 c_p / F_z).
RUBBER_NORDIC = (0.3105, 9.2756, 8.2018)
SNOW_NORDIC = (0.2103, 1.4637, 0.9697)
#: Appendix geometry, 205/60 R16.
HALF_LENGTH = 0.080          # a [m] (contact length 160 mm)
WIDTH = 0.175                # b [m]
RADIUS = 0.3215              # R [m]
VOID_DEPTH = 0.0085          # H [m]
VOID_RATIO = 3.0 / 16.0      # r_vc
CLAW_DEPTH = 0.0015          # [m], Sec. 5.5.1
CLAW_ANGLE = np.deg2rad(5.0)
EXCAVATION_LENGTH = 0.03     # l_e [m]
#: Table 2.1, D7: cohesion [Pa], tan(phi); appendix density [kg/m^3].
D7_COHESION, D7_TAN_PHI, D7_DENSITY = 17.3e3, 0.348, 398.0
#: D7 plate loading, Fig. 2.2 as the appendix MATLAB reads it off [mm, kgf/cm^2], all three sets:
#: ``sigma_h_block`` at the snow depth (5, 10, 20, 25, 40 mm), ``sigma_h_void`` at depth - H (11.5, 16.5,
#: 31.5 mm) and the (``h0``, ``sigma_h_penetration_block``) pairs (0.8-9.3 mm). Two readings are dropped
#: because they contradict the rest: sigma_h_void at 1.5 mm (0.2106, above sigma_c(5 mm) = 0.1695) and
#: the second reading at 8.6 mm (0.48, where another case reads 0.525). The 11.5 and 16.5 mm points
#: matter: between 10 and 20 mm D7's curve rises fourfold, and a tire on 25 mm of D7 works there.
_D7_PLATE_MM_KGF = (
    (0.8, 0.006), (1.3, 0.012), (1.8, 0.015), (2.5, 0.03), (2.8, 0.033), (3.1, 0.0615), (3.6, 0.08),
    (4.1, 0.108), (4.8, 0.165), (5.0, 0.1695), (7.3, 0.37), (8.4, 0.51), (8.6, 0.525), (9.3, 0.595),
    (10.0, 0.7455), (11.5, 1.01075), (16.5, 2.2375), (20.0, 3.083), (25.0, 4.19215), (31.5, 5.846),
    (40.0, 8.0935))
#: The same as penetration [m] -> sigma_c [Pa].
D7_PLATE_H = np.array([h for h, _ in _D7_PLATE_MM_KGF]) * 1e-3
D7_PLATE_SIGMA = np.array([s for _, s in _D7_PLATE_MM_KGF]) * KGF_CM2


# -- kinematics ----------------------------------------------------------------------------------
def theoretical_slips(slip_ratio, slip_angle_rad):
    """``(sigma_x, sigma_y)`` of Eq. (4.7) from Eq. (4.3)-(4.4): ``v_c = v_x (1 + s)`` when braking
    (s < 0), ``v_x / (1 - s)`` when driving; ``sigma = (v_x - v_c, v_y) / v_c``."""
    s = np.asarray(slip_ratio, float)
    vc_over_vx = np.where(s < 0, 1.0 + s, 1.0 / np.maximum(1.0 - s, 1e-12))
    vc_over_vx = np.maximum(vc_over_vx, 1e-9)                   # a locked wheel: v_c -> 0
    return 1.0 / vc_over_vx - 1.0, np.tan(slip_angle_rad) / vc_over_vx


# -- pressure distributions ------------------------------------------------------------------------
def pressure_shape(u, kind: str):
    """Shape of ``q_z`` over the normalised position ``u = x / a`` in [-1, 1] (unnormalised).

    ``"parabolic"``: Eq. (4.22). ``"flat"``: ``1 - u^4`` blended half and half with the parabola,
    a flatter patch with steeper edges, closer to measured tire pressure distributions.
    """
    if kind == "parabolic":
        return 1.0 - u**2
    if kind == "flat":
        return 0.5 * (1.0 - u**2) + 0.5 * (1.0 - u**4)
    raise ValueError(f"unknown pressure distribution {kind!r} (parabolic, flat)")


@dataclass(frozen=True)
class Brush:
    """One brush contact: friction, lumped stiffness, where it lies in the patch, its pressure.

    The contact spans ``[x_trail, x_lead]``; the bristle stiffness per unit length is
    ``c_p = C F_z / (2 a^2)`` with the *full* half-length ``a`` (the thesis's lumped C), so a
    shorter contact has the lumped stiffness ``C (a_c / a)^2``.
    """

    mu: float
    Cx: float
    Cy: float
    lead: float = HALF_LENGTH
    trail: float = -HALF_LENGTH
    pressure: str = "parabolic"
    nodes: int = 400

    def scaled(self, k: float) -> "Brush":
        """The same contact with ``k`` times its force (mu and stiffness both times k; psi unchanged)."""
        return replace(self, mu=self.mu * k, Cx=self.Cx * k, Cy=self.Cy * k)

    def forces(self, sigma_x, sigma_y, Fz, with_sliding_fraction=False):
        """``(Fx, Fy)`` [N] by midpoint integration along the contact; optionally the sliding share."""
        sx, sy, Fz = (np.asarray(v, float)[..., None] for v in np.broadcast_arrays(sigma_x, sigma_y, Fz))
        half = 0.5 * (self.lead - self.trail)
        centre = 0.5 * (self.lead + self.trail)
        u = 1.0 - (np.arange(self.nodes) + 0.5) / self.nodes * 2.0       # midpoints, leading edge first
        x = centre + half * u
        dx = 2.0 * half / self.nodes
        shape = pressure_shape(u, self.pressure)
        q = Fz * shape / (shape.sum() * dx)                             # integrates to F_z
        cp = Fz / (2.0 * HALF_LENGTH**2)                               # c_p / C
        lag = self.lead - x                                            # a - x of Eq. (4.14)
        need = np.hypot(self.Cx * sx, self.Cy * sy) * cp * lag         # |c_p delta|, Eq. (4.21)
        # adhesion until the first node where the bristle force exceeds friction; then sliding
        broke = np.cumsum(need > self.mu * q, axis=-1) > 0
        adh = ~broke
        norm = np.maximum(np.hypot(sx, sy), 1e-300)
        cb, sb = sx / norm, sy / norm                                  # Eq. (4.6)
        slide = self.mu * np.sum(q * broke, axis=-1) * dx
        adh_int = np.sum(cp * lag * adh, axis=-1) * dx
        Fx = -cb[..., 0] * slide - self.Cx * sx[..., 0] * adh_int
        Fy = -sb[..., 0] * slide - self.Cy * sy[..., 0] * adh_int
        if with_sliding_fraction:
            return Fx, Fy, broke.mean(axis=-1)
        return Fx, Fy


def rubber_brush(pressure="parabolic", mu=RUBBER_NORDIC[0], Cx=RUBBER_NORDIC[1], Cy=RUBBER_NORDIC[2]) -> Brush:
    """Rubber-snow contact over the whole patch, Eq. (5.1)-(5.2)."""
    return Brush(mu, Cx, Cy, pressure=pressure)


def snow_brush(pressure="parabolic", mu=SNOW_NORDIC[0], Cx=SNOW_NORDIC[1], Cy=SNOW_NORDIC[2]) -> Brush:
    """Snow-snow contact of the filled voids, Eq. (5.3)-(5.7): it starts ``d = V_x t_void = H``
    behind the leading edge (t_void = H / V_x, the void's snow mass over the inflow)."""
    return Brush(mu, Cx, Cy, lead=HALF_LENGTH - VOID_DEPTH, pressure=pressure)


# -- snow layer: sinkage, snow braking, bulldozing, digging -------------------------------------------
def plate_sigma(h):
    """Plate-loading pressure sigma_c(h) of D7 [Pa]: log-log interpolation of Fig. 2.2's points (a
    power law between neighbours), the power law of the first two continued down to 0 (no
    compression, no pressure)."""
    h = np.asarray(h, float)
    lh, ls = np.log(D7_PLATE_H), np.log(D7_PLATE_SIGMA)
    n0 = (ls[1] - ls[0]) / (lh[1] - lh[0])
    out = np.where(h < D7_PLATE_H[0], D7_PLATE_SIGMA[0] * (np.clip(h, 0, None) / D7_PLATE_H[0]) ** n0,
                   np.exp(np.interp(np.log(np.clip(h, 1e-12, None)), lh, ls)))
    return np.where(h > 0, out, 0.0)


def _integral(f, upper, n=200):
    """``int_0^upper f(z) dz`` by the midpoint rule (vectorised over ``upper``)."""
    upper = np.asarray(upper, float)[..., None]
    z = (np.arange(n) + 0.5) / n * upper
    return np.sum(f(z), axis=-1) * upper[..., 0] / n


def support(h0):
    """Vertical reaction to a sinkage h0, Eq. (5.8)-(5.12) [N]: patch ``L b sigma_c`` plus the
    leading-edge arc ``b cos45 int sigma_c(h(xi)) dxi``, blocks (1 - r_vc) and voids (r_vc, compressed
    by h - H)."""
    h0 = np.atleast_1d(np.asarray(h0, float))
    L, b, R, H, r = 2 * HALF_LENGTH, WIDTH, RADIUS, VOID_DEPTH, VOID_RATIO
    c45 = np.cos(np.pi / 4)

    def part(depth_offset):
        hh = np.clip(h0 - depth_offset, 0.0, None)
        arc = np.sqrt(np.clip(2 * R * h0 - h0**2, 0, None))
        xi_n = (np.arange(200) + 0.5) / 200
        xi = arc[:, None] * xi_n
        h = np.sqrt(R**2 - xi**2) - (R - h0[:, None]) - depth_offset          # Eq. (5.12)
        edge = np.sum(plate_sigma(h), axis=-1) * arc / 200
        return L * b * plate_sigma(hh) + b * c45 * edge
    return (1 - r) * part(0.0) + r * part(H)


def sinkage(Fz, depth=0.025):
    """h0 [m] with ``support(h0) = F_z`` (bisection), at most the layer depth."""
    Fz = np.atleast_1d(np.asarray(Fz, float))
    lo, hi = np.zeros_like(Fz), np.full_like(Fz, depth)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        high = support(mid) > Fz
        hi, lo = np.where(high, mid, hi), np.where(high, lo, mid)
    return 0.5 * (lo + hi)


def snow_braking_magnitude(Fz, depth=0.025):
    """Step force F_b [N], Eq. (5.13)-(5.16): ``b cos45 [(1 - r_vc) int_0^h0 sigma_c + r_vc int_0^(h0-H) sigma_c]``."""
    h0 = sinkage(Fz, depth)
    c45 = np.cos(np.pi / 4)
    return WIDTH * c45 * ((1 - VOID_RATIO) * _integral(plate_sigma, h0)
                          + VOID_RATIO * _integral(plate_sigma, np.clip(h0 - VOID_DEPTH, 0, None)))


def hegedus_per_slip(h, approach=0.0):
    """Blade resistance per width and unit lateral slip, Eq. (5.18) (Eq. 5.19 at ``approach = 0``),
    with the unit weight ``rho g`` for the printed rho [N/m]."""
    phi = np.arctan(D7_TAN_PHI)
    Xc = np.pi / 4 - phi / 2                                          # Eq. (5.23)
    ta, cot = np.tan(approach), 1.0 / np.tan(Xc)
    k = (cot + np.tan(Xc + phi)) / (1 - ta * np.tan(Xc + phi))
    lever = cot - ta
    return k * (h * D7_COHESION + 0.5 * D7_DENSITY * G * h**2 * (lever + lever**2 / (ta + 1 / D7_TAN_PHI)))


def bulldozing_per_slip(Fz, depth=0.025):
    """Sidewall force per radian of slip angle, Eq. (5.20)-(5.24), integrated over theta [N/rad]."""
    h0 = sinkage(Fz, depth)
    phi = np.arctan(D7_TAN_PHI)
    Xc = np.pi / 4 - phi / 2
    build = h0 / np.tan(Xc) * D7_TAN_PHI                              # Eq. (5.22), a' = 0
    theta_f = np.arccos(1 - (h0 + build) / RADIUS)                     # Eq. (5.20); theta_r = -theta_f
    t = (np.arange(400) + 0.5) / 400 * 2 - 1
    theta = theta_f[:, None] * t
    arm = RADIUS * (1 - np.cos(theta))
    return hegedus_per_slip(h0) * np.sum(arm, axis=-1) * (2 * theta_f / 400)


@dataclass(frozen=True)
class SnowLayer:
    """The snow effects of one layer (D7, ``depth`` m), tabulated against load for speed."""

    depth: float = 0.025

    def __post_init__(self):
        loads = np.linspace(0.0, 9000.0, 181)
        object.__setattr__(self, "_loads", loads)
        object.__setattr__(self, "_Fb", snow_braking_magnitude(loads, self.depth))
        object.__setattr__(self, "_K", bulldozing_per_slip(loads, self.depth))

    def snow_braking(self, Fz, vx):
        """``Fx = -F_b(F_z) tanh(v_x / 0.1)``: the step opposes travel (Eq. 6.1-6.2); Fy = 0."""
        return -np.interp(Fz, self._loads, self._Fb) * np.tanh(np.asarray(vx) / 0.1), np.zeros_like(Fz)

    def bulldozing(self, Fz, slip_angle_rad):
        """``Fy = -K(h0(F_z)) alpha``, linear in the slip angle (no build-up saturation, Sec. 5.4.1)."""
        return np.zeros_like(Fz), -np.interp(Fz, self._loads, self._K) * slip_angle_rad


def digging(sigma_x, sigma_y, slip_ratio, Fz, rubber: Brush, edge_density=120.0, excavation_length=EXCAVATION_LENGTH,
            reference_load=4000.0):
    """Digging, Eq. (5.25)-(5.28).

    Phase 2: ``n_e b (1 - r_vc) R_b(claw) * l_slide`` with the sliding length of the rubber contact
    (from the numerical brush), the contact length growing as ``sqrt(F_z / F_ref)``; against the
    sliding velocity. Phase 3 (traction only): ``c_px l_e min(s l_e, mu F_z / k)``, ``k = 2 a c_px``.
    """
    _, _, frac = rubber.forces(sigma_x, sigma_y, Fz, with_sliding_fraction=True)
    length = 2 * HALF_LENGTH * np.sqrt(np.asarray(Fz) / reference_load)
    plough = edge_density * WIDTH * (1 - VOID_RATIO) * hegedus_per_slip(CLAW_DEPTH, CLAW_ANGLE) * length * frac
    norm = np.maximum(np.hypot(sigma_x, sigma_y), 1e-300)
    cpx = rubber.Cx * np.asarray(Fz) / (2 * HALF_LENGTH**2)
    delta = np.minimum(np.maximum(slip_ratio, 0.0) * excavation_length, rubber.mu * HALF_LENGTH / rubber.Cx)
    Fx = -sigma_x / norm * plough + cpx * excavation_length * delta
    return Fx, -sigma_y / norm * plough
