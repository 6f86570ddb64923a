"""Rig files for the discovery tests, written by a brush of their own (not vehsim's kernels).

Thesis Eq. (4.22)-(4.29) with the slips of Eq. (4.7), the double model of Tables 5.1/5.2 (the
nordic tire, the snow-snow contact shortened by (a_s / a)^2, Eq. 5.7), plus a hidden law. The
design: 3 loads x 2 speeds x 2 snow depths x (braking/traction and lateral) sweeps of 21 points.
"""

import csv

import numpy as np

MU_R, CX_R, CY_R = 0.3105, 9.2756, 8.2018
MU_S, CX_S, CY_S = 0.2103, 1.4637, 0.9697
SHRINK = (1 - 0.0085 / 0.16) ** 2


def brush(sx, sy, Fz, mu, Cx, Cy):
    """Parabolic-pressure brush: psi the sliding fraction, sliding and adhesion parts (Eq. 4.24-4.29)."""
    psi = np.minimum(np.sqrt((Cx * sx) ** 2 + (Cy * sy) ** 2) / (3 * mu), 1.0)
    norm = np.sqrt(sx ** 2 + sy ** 2)
    norm = np.where(norm > 0, norm, 1.0)
    slide = mu * Fz * psi ** 2 * (3 - 2 * psi)
    stick = Fz * (1 - psi) ** 2
    return -sx / norm * slide - Cx * sx * stick, -sy / norm * slide - Cy * sy * stick


def truth(s, alpha, Fz, vx, depth, law=None):
    """Forces of the double brush tire with the hidden ``law`` (a name below, or None)."""
    braking = s < 0
    ratio = np.where(braking, 1 / (1 + s), 1 - s)
    sx, sy = np.where(braking, -s * ratio, -s), np.tan(alpha) * ratio
    vc = np.where(braking, vx * (1 + s), vx / (1 - s))
    v_slide = np.hypot(vx - vc, vx * np.tan(alpha))
    dfz = (Fz - 4000.0) / 4000.0
    mu, Cx, Cy = np.full(s.shape, MU_R), np.full(s.shape, CX_R), np.full(s.shape, CY_R)
    if law == "mu_sliding_speed":
        mu = MU_R * (1 - 0.04 * v_slide)
    elif law == "mu_load":
        mu = MU_R * (1 - 0.25 * dfz)
    elif law == "C_depth":
        Cx, Cy = CX_R * (1 + 0.4 * (depth - 0.025) / 0.025), CY_R * (1 + 0.4 * (depth - 0.025) / 0.025)
    elif law == "mu_exp_speed":                  # not in the library: exponential decay
        mu = MU_R * (0.55 + 0.45 * np.exp(-v_slide / 3.0))
    elif law == "C_load_power":                  # not in the library: a power of the load
        Cx, Cy = CX_R * (Fz / 4000.0) ** -0.3, CY_R * (Fz / 4000.0) ** -0.3
    fx, fy = brush(sx, sy, Fz, mu, Cx, Cy)
    gx, gy = brush(sx, sy, Fz, MU_S, CX_S * SHRINK, CY_S * SHRINK)
    fx, fy = fx + gx, fy + gy
    if law == "force_at_sliding":               # sets in once the rubber contact slides
        psi = np.hypot(CX_R * sx, CY_R * sy) / (3 * MU_R)
        norm = np.maximum(np.hypot(sx, sy), 1e-300)
        F = 0.06 * Fz * 0.5 * (1 + np.tanh((psi - 1) / 0.15))
        fx, fy = fx - sx / norm * F, fy - sy / norm * F
    return fx, fy


def write_rig_file(path, law=None, seed=0, noise_N=30.0, speeds=(4.0, 12.0), depths=(0.015, 0.035),
                   tests=("longitudinal", "lateral"), points=21):
    """Write the rig csv of ``law`` with Gaussian noise of ``noise_N``; returns the path."""
    rng = np.random.default_rng(seed)
    rows, sweep = [], 0
    for depth in depths:
        for vx in speeds:
            for Fz in (2500.0, 4000.0, 5500.0):
                for test in tests:
                    if test == "longitudinal":
                        s, a = np.linspace(-0.8, 0.5, points), np.zeros(points)   # traction to 0.5: v_s <= v_x
                    else:
                        s, a = np.zeros(points), np.deg2rad(np.linspace(-14.0, 14.0, points))
                    Fx, Fy = truth(s, a, np.full(points, Fz), vx, depth, law)
                    Fx = Fx + noise_N * rng.standard_normal(points)
                    Fy = Fy + noise_N * rng.standard_normal(points)
                    rows += [[test, "nordic", "D7", depth, vx, Fz, si, np.rad2deg(ai), fx, fy, sweep]
                             for si, ai, fx, fy in zip(s, a, Fx, Fy)]
                    sweep += 1
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["test", "tire", "snow", "snow_depth_m", "vx_mps", "Fz_N", "slip_ratio", "slip_angle_deg",
                    "Fx_N", "Fy_N", "sweep"])
        w.writerows(rows)
    return path
