r"""Driver and wheel-slip controllers used by the manoeuvres.

Wheel-slip controller (braking): pole placement, checked with python-control
------------------------------------------------------------------------------
Braking slip ``s = (R omega - v) / v`` of one wheel, speed ``v`` slow against the wheel, load
``F_z``, tire force ``Fx(s)`` (``Fx < 0`` braking). From ``I_w domega/dt = -T_b - R Fx``::

    ds/dt = R/(I_w v) (-T_b - R Fx(s)) - (1 + s) dv/dt / v

Linearised about the target ``s*`` with ``k_s = dFx/ds`` (>= 0 up to the peak of the mu-slip
curve, ~0 at and beyond it for the brush model) and the torque scaled by the speed,
``T_b = T_ff + (I_w v / R) u``::

    d(ds)/dt = -a ds - u,        a = R^2 k_s / (I_w v)  [1/s]

a first-order plant ``P(s) = -1 / (s + a)`` whose gain the scaling makes independent of speed
(gain scheduling on ``v``). A PI law ``u = k_p e + k_i z``, ``dz/dt = e``, ``e = s - s*`` gives
the closed-loop polynomial ``lambda^2 + (a + k_p) lambda + k_i``. Placing its poles at the roots
of ``lambda^2 + 2 zeta omega_n lambda + omega_n^2`` gives the gains in closed form,
``k_p = 2 zeta omega_n - a`` and ``k_i = omega_n^2`` (:func:`slip_controller_gains`: what
:func:`control.place` finds on the integrator-augmented plant, to 1e-14, without importing
python-control in every braking run), designed for ``a = 0`` (operating at the peak, the least
damped case that is still stable open loop) with ``omega_n = 40 rad/s`` and ``zeta = 0.9`` (a
6 Hz loop, within ABS hydraulics). :func:`design_slip_controller` adds the loop's analysis with
python-control: the stability margins (:func:`control.stability_margins`) and the closed-loop
poles of the feedback loop built from the plant and the PI law. Any ``a > 0`` (slip below the
peak) only adds damping. The feed-forward ``T_ff = -R Fx(s*)`` at the static load removes most of
the integrator's work; the torque is limited to ``[0, T_max]`` with back-calculation
anti-windup. Below ``handover_speed_mps`` (where the 1/v scaling and the slip lose meaning) the
command blends smoothly into full brake torque, as a real ABS does, so the car stops.

Default target ("ABS-like"): the braking slip at which the tire's |Fx| first reaches 95 % of its
maximum over s in [-1, 0] at the static load (:func:`peak_slip`), just before the top of the
mu-slip curve. The thesis held 0.5 (Sec. 6.5).

Path-following driver
---------------------
Pure pursuit: aim at a point ``l_p = max(preview_time * v, min_preview)`` ahead on the path; with
that point at ``(x_t, y_t)`` in vehicle axes the path curvature is ``2 y_t / (x_t^2 + y_t^2)``
and the steer ``delta = arctan(L kappa)`` (Coulter 1992, CMU-RI-TR-92-01). Speed: a
proportional controller on the drive torque shared by four wheels.

The driver's hands (:func:`steering_rate`): the road-wheel angle is a state that follows the
pure-pursuit command through a first-order lag ``tau`` (the neuromuscular lag of the compensatory
driver models, ~0.1 s: McRuer & Krendel's crossover model, MacAdam 1981 "Application of an optimal
preview control for simulation of closed-loop automobile driving", IEEE SMC-11), with the command
limited to the steering lock and the rate to what a human achieves at the hand wheel (500-1000
deg/s in an emergency manoeuvre). Both limits are smooth (``tanh``), so the right-hand side stays
smooth and the angle and rate never exceed them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["SlipControllerDesign", "design_slip_controller", "slip_controller_gains", "peak_slip", "pure_pursuit_steer",
           "speed_hold_torque", "smooth_step", "steering_rate"]


def smooth_step(x):
    """``(1 + tanh(x)) / 2``: a smooth 0 -> 1 switch."""
    return 0.5 * (1.0 + np.tanh(x))


def peak_slip(tire, Fz_N: float, speed_mps: float, level: float = 0.95) -> float:
    """Braking slip (< 0) where |Fx| first reaches ``level`` times its maximum over [-1, 0].

    Parameters
    ----------
    tire : TireModel
    Fz_N : float
        Wheel load [N].
    speed_mps : float
        Speed for the speed-dependent effects [m/s].
    level : float
        Share of the peak force, in (0, 1].
    """
    if not 0 < level <= 1:
        raise ValueError(f"level must be in (0, 1], got {level!r}")
    s = -np.linspace(1e-3, 1.0, 1000)
    Fx = -tire.forces(s, 0.0, Fz_N, speed_mps)[0]
    # the snow braking force does not depend on slip: measure the slip-dependent part
    Fx = Fx - (-tire.forces(0.0, 0.0, Fz_N, speed_mps)[0])
    return float(s[np.argmax(Fx >= level * Fx.max())])


@dataclass(frozen=True)
class SlipControllerDesign:
    """PI gains of the normalised slip loop and what python-control says about it.

    ``kp`` [1/s], ``ki`` [1/s^2]; ``gain_margin``, ``phase_margin_deg``, ``crossover_radps`` of the
    loop ``C(s) P(s)`` at the design point; ``closed_loop_poles``.
    """

    kp: float
    ki: float
    natural_frequency_radps: float
    damping: float
    gain_margin: float
    phase_margin_deg: float
    crossover_radps: float
    closed_loop_poles: tuple


def slip_controller_gains(natural_frequency_radps: float = 40.0, damping: float = 0.9,
                          plant_pole_radps: float = 0.0) -> tuple[float, float]:
    """PI gains ``(k_p, k_i)`` of the wheel-slip controller (module docstring).

    Matching the closed-loop polynomial ``lambda^2 + (a + k_p) lambda + k_i`` of the integrator-
    augmented plant ``d(ds)/dt = -a ds - u`` to ``lambda^2 + 2 zeta omega_n lambda + omega_n^2``:
    ``k_p = 2 zeta omega_n - a``, ``k_i = omega_n^2`` (any ``zeta > 0``: complex poles below 1,
    a double pole at 1, two real poles above).
    """
    wn, zeta, a = float(natural_frequency_radps), float(damping), float(plant_pole_radps)
    return 2.0 * zeta * wn - a, wn * wn


@lru_cache(maxsize=64)
def design_slip_controller(natural_frequency_radps: float = 40.0, damping: float = 0.9,
                           plant_pole_radps: float = 0.0) -> SlipControllerDesign:
    """Place the poles of the integrator-augmented normalised wheel-slip plant (module docstring).

    Parameters
    ----------
    natural_frequency_radps, damping : float
        Desired closed-loop omega_n [rad/s] and zeta.
    plant_pole_radps : float
        ``a = R^2 k_s / (I_w v)`` of the design point; 0 = at the peak of the mu-slip curve.
    """
    import control as ct  # lazy: python-control (and matplotlib) only for this analysis

    wn, zeta, a = float(natural_frequency_radps), float(damping), float(plant_pole_radps)
    kp, ki = slip_controller_gains(wn, zeta, a)
    plant = ct.tf([-1.0], [1.0, a])                        # ds / u
    pi = ct.tf([kp, ki], [1.0, 0.0])                       # u / e, e = ds
    loop = -pi * plant                                     # negative feedback convention
    gm, pm, _, _, wc = ct.stability_margins(loop)[:5]       # wc: gain-crossover frequency
    closed = ct.feedback(loop, 1)
    return SlipControllerDesign(kp, ki, wn, zeta, float(gm), float(pm), float(wc),
                                tuple(complex(p) for p in ct.poles(closed)))


def pure_pursuit_steer(state, target_X, target_Y, wheelbase_m):
    """Pure-pursuit road-wheel angle [rad] towards the global point (target_X, target_Y).

    A law (:mod:`vehsim.kernels`): ``state`` any object with ``X, Y, heading`` (numbers or arrays).
    """
    dX = target_X - state.X
    dY = target_Y - state.Y
    cos_h, sin_h = np.cos(state.heading), np.sin(state.heading)
    x_t = cos_h * dX + sin_h * dY
    y_t = -sin_h * dX + cos_h * dY
    curvature = 2.0 * y_t / (x_t * x_t + y_t * y_t + 1e-9)
    return np.arctan(wheelbase_m * curvature)


def steering_rate(command_rad, steer_rad, lag_s, max_angle_rad, max_rate_radps):
    """Rate of the driver's road-wheel angle [rad/s] towards a command (module docstring).

    ``d delta / dt = r_max tanh((delta_c' - delta) / (tau r_max))`` with the command limited to the
    lock, ``delta_c' = delta_max tanh(delta_c / delta_max)``: a first-order lag ``tau`` for small
    errors, never faster than ``r_max``; ``delta`` starting inside ``(-delta_max, delta_max)`` stays
    inside. A law (:mod:`vehsim.kernels`): numbers or arrays.

    Parameters
    ----------
    command_rad, steer_rad : array_like
        Commanded and present road-wheel angle [rad].
    lag_s : float
        Lag ``tau`` [s], > 0.
    max_angle_rad, max_rate_radps : float
        Steering lock ``delta_max`` [rad] and rate limit ``r_max`` [rad/s] at the road wheel.
    """
    target = max_angle_rad * np.tanh(command_rad / max_angle_rad)
    return max_rate_radps * np.tanh((target - steer_rad) / (lag_s * max_rate_radps))


def speed_hold_torque(state, target_speed_mps, gain_per_s, mass_kg, radius_m, feedforward_accel=0.0):
    """Drive torque per wheel [N m] (four-wheel share) for ``m (a_ff + k (v* - v))``."""
    force = mass_kg * (feedforward_accel + gain_per_s * (target_speed_mps - state.vx))
    return 0.25 * radius_m * force
