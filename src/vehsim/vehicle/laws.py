r"""The two-track model's per-wheel and body laws, written once (:mod:`vehsim.kernels`).

:class:`~vehsim.vehicle.two_track.TwoTrackSystem` calls them on arrays of the four wheels (and of
a batch of cars); the compiled right-hand side (:mod:`vehsim.vehicle.compiled`) calls the same
functions per wheel on numbers. The equations are stated in :mod:`vehsim.vehicle.two_track`.
"""

from __future__ import annotations

import numpy as np

from ..kernels import clip, law, maximum
from ..tires.rolling_resistance import FADE_SPEED_MPS, rolling_resistance_law

__all__ = ["AIR_DENSITY_KG_M3", "FD_STEP", "wheel_steer_law", "wheel_velocity_law", "wheel_position_law", "slip_law",
           "relaxation_rate_law", "slip_lag_law", "wheel_load_law", "load_filter_law", "tire_speed_law",
           "surface_blend_law", "contact_shear_law", "wheel_spin_law", "road_force_law", "to_body_law",
           "yaw_moment_law", "drag_law", "body_law", "sideslip_law", "fd_step_law", "fd_quotient_law"]

#: Air density for the drag term [kg/m^3].
AIR_DENSITY_KG_M3 = 1.25
#: Relative step of the forward-difference Jacobian, ``sqrt(eps)`` (:func:`fd_step_law`).
FD_STEP = 1.4901161193847656e-08


@law
def wheel_steer_law(front, steer):
    """Road-wheel angle of a wheel [rad]: the manoeuvre's steer on a front wheel (``front = 1``), 0 on a rear."""
    return front * steer


@law
def wheel_velocity_law(vx, vy, yaw_rate, x, y, steer):
    """Wheel-centre velocity in wheel axes ``(v_xw, v_yw)`` and ``(cos delta, sin delta)``.

    The centre at ``(x, y)`` from the CG moves with ``(vx - r y, vy + r x)`` in body axes, rotated by
    the steer angle ``delta`` into wheel axes.
    """
    cos_d = np.cos(steer)
    sin_d = np.sin(steer)
    vxb = vx - yaw_rate * y
    vyb = vy + yaw_rate * x
    return cos_d * vxb + sin_d * vyb, cos_d * vyb - sin_d * vxb, cos_d, sin_d


@law
def wheel_position_law(X, Y, heading, x, y):
    """Global position ``(Xw, Yw)`` of the contact point of the wheel at ``(x, y)`` from the CG [m]."""
    cos_h = np.cos(heading)
    sin_h = np.sin(heading)
    return X + x * cos_h - y * sin_h, Y + x * sin_h + y * cos_h


@law
def slip_law(vxw, vyw, omega, radius_m, v_reg):
    """Practical slips with the low-speed regularisation, Eq. (4.3)-(4.4) (module two_track).

    ``slip_ratio = (R w - v_xw) / sqrt(max(v_xw, R w)^2 + v_reg^2)`` clipped to [-1, 1],
    ``slip_angle = arctan(v_yw / sqrt(v_xw^2 + v_reg^2))``.
    """
    Rw = radius_m * omega
    slip_ratio = clip((Rw - vxw) / np.sqrt(maximum(vxw, Rw) ** 2 + v_reg * v_reg), -1.0, 1.0)
    slip_angle = np.arctan(vyw / np.sqrt(vxw * vxw + v_reg * v_reg))
    return slip_ratio, slip_angle


@law
def relaxation_rate_law(vxw, v_reg, relaxation_length_m):
    """Rate ``(|v_xw| + v_reg) / sigma`` [1/s] of the first-order slip lag."""
    return (np.abs(vxw) + v_reg) / relaxation_length_m


@law
def slip_lag_law(vxw, v_reg, relaxation_length_m, slip_ratio, slip_angle, lag_ratio, lag_angle):
    """First-order slip lag ``d lag / dt = rate (slip - lag)`` (:func:`relaxation_rate_law`) for
    ``(slip ratio, slip angle)``; the tire then sees the lagged slips."""
    rate = relaxation_rate_law(vxw, v_reg, relaxation_length_m)
    return rate * (slip_ratio - lag_ratio), rate * (slip_angle - lag_angle)


@law
def load_filter_law(ax, ay, ax_filtered, ay_filtered, time_constant_s):
    """First-order filter of the CG accelerations the load transfer reads, ``d a_f / dt = (a - a_f) / tau``."""
    return (ax - ax_filtered) / time_constant_s, (ay - ay_filtered) / time_constant_s


@law
def tire_speed_law(vxw):
    """The forward speed the tire model sees, ``max(v_xw, 0)`` [m/s] (its laws are written for v >= 0)."""
    return maximum(vxw, 0.0)


@law
def surface_blend_law(weight, force_0, force_1):
    """Force under a wheel on a road blending two surfaces: ``(1 - w) F_0 + w F_1``, ``w`` the road's
    share of surface 1 at the contact point (its ``weight_kernel``)."""
    return (1.0 - weight) * force_0 + weight * force_1


@law
def contact_shear_law(Fx, Fx_resistance):
    """The part of the tire's Fx that turns the wheel: the contact shear. Motion resistances (snow
    compaction, :func:`vehsim.tires.is_motion_resistance`) act through the axle like rolling resistance."""
    return Fx - Fx_resistance


@law
def wheel_load_law(Fz_static, dFz_dax, dFz_day, ax_filtered, ay_filtered):
    """Wheel load with quasi-static load transfer from the filtered accelerations, >= 0 [N]."""
    return maximum(Fz_static + dFz_dax * ax_filtered + dFz_day * ay_filtered, 0.0)


@law
def wheel_spin_law(drive, brake, omega, omega_reg, radius_m, Fx_shear, inertia_kgm2):
    r"""``(domega/dt, applied brake torque)``: ``I_w dw/dt = T_drive - T_applied - R Fx``.

    The brake is a Coulomb friction that can hold the wheel::

        T_free    = T_drive - R Fx                          (torque turning the wheel without the brake)
        T_applied = s T_b + (1 - |s|) clip(T_free, -T_b, T_b),    s = tanh(omega / omega_reg)

    A rolling wheel (``|omega| >> omega_reg``) gets the full brake against its rotation. A wheel at
    standstill is *held* (``domega/dt = 0`` at ``omega = 0``, and ``omega = 0`` attracts) while the
    brake torque exceeds the friction torque ``|T_free|``, and is released (spins up by
    ``|T_free| - T_b``) once it falls below: a locked-wheel stop keeps the wheel at 0 rad/s, as a
    real one does, where ``T_b tanh(omega / omega_reg)`` alone let it creep at ``omega_reg
    atanh(|T_free| / T_b)`` (0.05 rad/s for 1500 N m against 390 N m of friction torque). Continuous
    in all inputs; away from ``omega = 0`` it is the smooth ``tanh`` law.
    """
    s = np.tanh(omega / omega_reg)
    free = drive - radius_m * Fx_shear
    brake_applied = s * brake + (1.0 - np.abs(s)) * clip(free, -brake, brake)
    return (free - brake_applied) / inertia_kgm2, brake_applied


@law
def road_force_law(Fx, Fz, vxw, rolling_resistance_coefficient):
    """Longitudinal force on the car at the wheel: the tire's plus the vehicle's rolling resistance."""
    return Fx + rolling_resistance_law(Fz, vxw, rolling_resistance_coefficient, FADE_SPEED_MPS)


@law
def to_body_law(Fx, Fy, cos_d, sin_d):
    """Wheel-axes forces rotated into body axes ``(Fxb, Fyb)``."""
    return cos_d * Fx - sin_d * Fy, sin_d * Fx + cos_d * Fy


@law
def yaw_moment_law(x, y, Fxb, Fyb):
    """Yaw moment about the CG of a body-axes force at ``(x, y)`` from it, ``x F_yb - y F_xb`` [N m]."""
    return x * Fyb - y * Fxb


@law
def drag_law(vx, half_rho_CdA):
    """Aerodynamic drag ``rho/2 C_d A v |v|`` [N] (``half_rho_CdA = rho C_d A / 2``)."""
    return half_rho_CdA * vx * np.abs(vx)


@law
def body_law(Fx_wheels, Fy_wheels, Mz, vx, vy, yaw_rate, heading, mass_kg, yaw_inertia_kgm2, half_rho_CdA):
    """Body derivatives ``(dvx, dvy, dr, dX, dY, dpsi)`` and the CG accelerations ``(ax, ay)``.

    ``Fx_wheels, Fy_wheels, Mz``: the sums over the wheels of the body-axes forces and their yaw
    moments; the drag (:func:`drag_law`) is subtracted here.
    """
    ax = (Fx_wheels - drag_law(vx, half_rho_CdA)) / mass_kg
    ay = Fy_wheels / mass_kg
    cos_h = np.cos(heading)
    sin_h = np.sin(heading)
    return (ax + vy * yaw_rate, ay - vx * yaw_rate, Mz / yaw_inertia_kgm2, vx * cos_h - vy * sin_h,
            vx * sin_h + vy * cos_h, yaw_rate, ax, ay)


@law
def sideslip_law(vx, vy):
    """Side slip angle of the CG, ``arctan2(v_y, max(|v_x|, 1e-9))`` [rad] (0 at standstill)."""
    return np.arctan2(vy, maximum(np.abs(vx), 1e-9))


@law
def fd_step_law(y):
    """``(y + h, h)`` of a forward difference in ``y``: ``h = sqrt(eps) max(|y|, 1e-3)``, then the
    step actually representable (``(y + h) - y``), for both engines' Jacobians."""
    perturbed = y + FD_STEP * maximum(np.abs(y), 1e-3)
    return perturbed, perturbed - y


@law
def fd_quotient_law(f_perturbed, f0, h):
    """Forward-difference quotient ``(f(y + h) - f(y)) / h``."""
    return (f_perturbed - f0) / h
