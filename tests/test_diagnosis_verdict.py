"""Verdicts stable by construction: decisions with margins, ties as ties, one noise floor, plausible parameters.

The rig files here are made by code written for the test (its own brush, Eq. 4.22-4.29 with the
theoretical slips of Eq. 4.7), not by vehsim's kernels or writers.
"""

import numpy as np
import pytest

from vehsim.analysis.diagnosis import diagnose
from vehsim.analysis.verdict import (EXPLAIN_FACTOR, MARGIN, TIE_RTOL, combine, decide, plausibility,
                                     rank_with_ties)
from vehsim.measurements.schema import validate_columns


# -- a rig file from the test's own brush ------------------------------------------------------------
def own_brush(s, alpha, Fz, mu, cx=9.3, cy=8.2):
    """Parabolic-pressure brush, one contact, slip stiffness ``c Fz``, ``mu_s = mu_k = mu``."""
    braking = s < 0
    sx = np.where(braking, -s / (1 + s), -s)
    sy = np.where(braking, np.tan(alpha) / (1 + s), np.tan(alpha) * (1 - s))
    Cx, Cy = cx * Fz, cy * Fz
    psi = np.minimum(np.hypot(Cx * sx, Cy * sy) / (3 * mu * Fz), 1.0)
    beta = np.arctan2(sy, sx)
    sliding = mu * Fz * psi**2 * (3 - 2 * psi)
    return (-np.cos(beta) * sliding - Cx * sx * (1 - psi) ** 2,
            -np.sin(beta) * sliding - Cy * sy * (1 - psi) ** 2)


def rig_file(mu_of_load, *, loads=(2000.0, 4000.0, 6000.0), n=60, noise=0.003, seed=0):
    """Longitudinal and lateral sweeps of the own brush, white noise ``noise`` x Fz."""
    rng = np.random.default_rng(seed)
    u = np.linspace(-1, 1, n)
    cols = {k: [] for k in ("test", "tire", "snow", "snow_depth_m", "vx_mps", "Fz_N", "slip_ratio",
                            "slip_angle_deg", "Fx_N", "Fy_N", "sweep")}
    sweep = 0
    for test in ("longitudinal", "lateral"):
        for load in loads:
            Fz = np.full(n, load)
            s = 0.8 * np.sign(u) * u**2 if test == "longitudinal" else np.zeros(n)
            a_deg = np.zeros(n) if test == "longitudinal" else 20.0 * u
            Fx, Fy = own_brush(s, np.deg2rad(a_deg), Fz, mu_of_load(Fz))
            Fx, Fy = Fx + noise * load * rng.standard_normal(n), Fy + noise * load * rng.standard_normal(n)
            for k, v in (("test", [test] * n), ("tire", ["nordic"] * n), ("snow", ["D7"] * n),
                         ("snow_depth_m", np.full(n, 0.025)), ("vx_mps", np.full(n, 8.33)), ("Fz_N", Fz),
                         ("slip_ratio", s), ("slip_angle_deg", a_deg), ("Fx_N", Fx), ("Fy_N", Fy),
                         ("sweep", np.full(n, sweep))):
                cols[k].append(np.asarray(v))
            sweep += 1
    return validate_columns({k: np.concatenate(v) for k, v in cols.items()}, "test rig")


def falling_mu(Fz):
    """Rubber friction falling with load, ``mu = 0.40 (Fz / 4 kN)^-0.35`` (0.51 at 2 kN, 0.35 at 6 kN)."""
    return 0.40 * (Fz / 4000.0) ** -0.35
