"""Characteristic values of a tire's force curves: peak forces and slip stiffnesses, written once.

Used by the sweep's tire cases (``vehsim.sweep.cases.tire_characteristics``), the thesis
peak-contribution figures (:func:`vehsim.tires.curves.peak_contributions`) and the linear vehicle
analysis (:mod:`vehsim.analysis.linear`).
"""

from __future__ import annotations

import numpy as np

from .kinematics import wheel_kinematics

__all__ = ["STIFFNESS_STEP", "peak_force", "cornering_stiffness", "longitudinal_slip_stiffness"]

#: Step of the central differences at zero slip (slip ratio [-] or slip angle [rad]). The brush force
#: has an ``|sigma|^2`` term (Eq. 4.24), so the difference is O(h) accurate: at 1e-8 the truncation
#: error is ~2e-7 of the stiffness (``2 psi`` with ``psi = C h / (3 mu)``), rounding ~1e-10.
STIFFNESS_STEP = 1e-8


def peak_force(force_of, start, end, points=401):
    """``(slip, force)`` at the maximum of a scalar force curve between ``start`` (zero slip) and ``end``.

    Grid search over ``points`` samples, then bounded Brent between the neighbouring samples. On a
    plateau (a fully sliding brush gives ``mu Fz`` over a range of slip) the slip reported is the
    one nearest ``start`` that reaches the maximum, i.e. the onset of full sliding.

    Parameters
    ----------
    force_of : callable
        ``force_of(slips) -> forces`` on arrays.
    start, end : float
        Slip interval; ``end`` may be below ``start``.
    points : int
        Grid samples.
    """
    x = np.linspace(start, end, points)
    f = force_of(x)
    top = float(np.max(f))
    # full sliding is approached as 1 - (1 - psi)^3 (Eq. 4.24 + 4.28), so a relative tolerance
    # of 1e-12 places the onset to ~1e-4 in psi
    tol = 1e-12 * max(abs(top), 1.0)
    i = int(np.argmax(f >= top - tol))
    a, b = sorted((x[max(i - 1, 0)], x[min(i + 1, points - 1)]))
    from scipy.optimize import minimize_scalar  # lazy: scipy.optimize only when a peak is searched

    res = minimize_scalar(lambda v: -float(force_of(np.array([v]))[0]), bounds=(a, b), method="bounded",
                          options={"xatol": 1e-7 * abs(end - start)})
    if -res.fun > f[i] + tol:
        return float(res.x), float(-res.fun)
    if i == 0:
        return float(x[0]), float(f[0])
    lo, hi = x[i - 1], x[i]          # f(lo) < top - tol <= f(hi): bisect the onset
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if force_of(np.array([mid]))[0] >= top - tol:
            hi = mid
        else:
            lo = mid
    return float(hi), float(force_of(np.array([hi]))[0])


def cornering_stiffness(tire, Fz_N: float, vx_mps: float, slip_ratio: float = 0.0,
                        step_rad: float = STIFFNESS_STEP) -> float:
    """``-dFy/d alpha`` at zero slip angle [N/rad] (central difference; > 0 for a real tire)."""
    Fy = tire.forces_from_kinematics(wheel_kinematics(slip_ratio, np.array([-step_rad, step_rad]), Fz_N, vx_mps))[1]
    return float(-(Fy[1] - Fy[0]) / (2 * step_rad))


def longitudinal_slip_stiffness(tire, Fz_N: float, vx_mps: float, slip_angle: float = 0.0,
                                step: float = STIFFNESS_STEP) -> float:
    """``dFx/ds`` at zero slip ratio [N] (central difference; the braking and driving branches of
    Eq. 4.3 meet with equal slope)."""
    Fx = tire.forces_from_kinematics(wheel_kinematics(np.array([-step, step]), slip_angle, Fz_N, vx_mps))[0]
    return float((Fx[1] - Fx[0]) / (2 * step))
