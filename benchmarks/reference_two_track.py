"""A deliberately plain implementation of vehsim's two-track model: the in-house reference.

Same physics as :mod:`vehsim.vehicle.two_track` (read it for the equations): planar body with
``vx, vy, yaw_rate, X, Y, heading``, four wheel spin speeds, static wheel loads, front-wheel
steer, the low-speed regularised slips

    slip_ratio = (R omega - v_xw) / sqrt(max(v_xw, R omega)^2 + v_reg^2)       Eq. (4.3)
    slip_angle = arctan(v_yw / sqrt(v_xw^2 + v_reg^2))                         Eq. (4.4)

the brake law that holds a wheel at standstill (``T_applied = s T_b + (1 - |s|) clip(T_free, -T_b,
T_b)``, ``s = tanh(omega / omega_reg)``, ``T_free = -R (Fx - Fx_resist)``), and the wheel spin driven
by the contact shear only (``I_w domega/dt = T_free - T_applied``, where
``Fx_resist`` is the part of Fx from the motion-resistance effects such as snow braking, which
act through the axle). It is written the way one would
first write it: a Python loop over the four wheels, scalar ``math`` for the kinematics, and the
tire's public, input-checking ``TireModel.components`` called once per wheel. No vectorisation, no
caching, no shortcuts, so that

* the benchmark can report how much faster vehsim's vectorised right-hand side is, and
* a test can check that vehsim's model and this independent transcription agree within the
  solver tolerance (``tests/test_sweep_reference_two_track.py``).

Only what the benchmark manoeuvres need is covered: the sine steer (coasting) and open-loop
straight braking with a brake force and front bias, no load transfer, no relaxation, no drag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from vehsim.tires import is_motion_resistance

__all__ = ["PlainTwoTrack", "simulate_plain", "sine_steer_angle"]


def sine_steer_angle(t, amplitude_deg, frequency_hz, start_s, cycles=None):
    """Road-wheel angle of the sine steer [rad]: A sin(2 pi f (t - t0)) for t0 <= t <= t0 + cycles / f."""
    tau = t - start_s
    end = math.inf if cycles is None else cycles / frequency_hz
    if tau < 0 or tau > end:
        return 0.0
    return math.radians(amplitude_deg) * math.sin(2.0 * math.pi * frequency_hz * tau)


@dataclass
class PlainTwoTrack:
    """Right-hand side of the two-track model, one wheel at a time.

    Parameters
    ----------
    vehicle : vehsim.vehicle.VehicleParams
    tire : vehsim.tires.TireModel
        The same tire on all four wheels.
    steer : callable
        ``steer(t) -> road-wheel angle of the front wheels [rad]``.
    brake_torque_Nm : sequence of 4 floats
        Brake torque magnitude per wheel (FL, FR, RL, RR) [N m], applied from ``brake_start_s``.
    brake_start_s : float
    """

    vehicle: object
    tire: object
    steer: object
    brake_torque_Nm: tuple = (0.0, 0.0, 0.0, 0.0)
    brake_start_s: float = 0.0
    nfev: int = 0

    def __call__(self, t, y):
        self.nfev += 1
        v = self.vehicle
        vx, vy, r, X, Y, heading = y[0], y[1], y[2], y[3], y[4], y[5]
        R = v.wheel_radius_m
        v_reg = v.low_speed_regularisation_mps
        a, b = v.cg_to_front_axle_m, v.cg_to_rear_axle_m
        L = a + b
        weight = v.mass_kg * 9.81
        positions = [(a, 0.5 * v.track_front_m), (a, -0.5 * v.track_front_m),
                     (-b, 0.5 * v.track_rear_m), (-b, -0.5 * v.track_rear_m)]
        loads = [0.5 * weight * b / L] * 2 + [0.5 * weight * a / L] * 2
        delta_front = self.steer(t)
        braking = t >= self.brake_start_s

        sum_Fx = sum_Fy = sum_Mz = 0.0
        domega = [0.0] * 4
        for i in range(4):
            x_i, y_i = positions[i]
            delta = delta_front if i < 2 else 0.0
            c, s = math.cos(delta), math.sin(delta)
            # wheel-centre velocity in body axes, then in wheel axes
            vxb = vx - r * y_i
            vyb = vy + r * x_i
            vxw = c * vxb + s * vyb
            vyw = c * vyb - s * vxb
            omega = y[6 + i]
            Rw = R * omega
            slip_ratio = (Rw - vxw) / math.sqrt(max(vxw, Rw) ** 2 + v_reg ** 2)
            slip_ratio = min(max(slip_ratio, -1.0), 1.0)
            slip_angle = math.atan(vyw / math.sqrt(vxw ** 2 + v_reg ** 2))
            parts = self.tire.components(slip_ratio, slip_angle, loads[i], max(vxw, 0.0))
            Fx = Fy = Fx_resist = 0.0
            for name, (fx, fy) in parts.items():
                Fx += float(fx)
                Fy += float(fy)
                if is_motion_resistance(self.tire.effect(name)):  # snow compaction: on the axle, not the spin
                    Fx_resist += float(fx)
            # Coulomb brake that can hold the wheel: full brake while rolling, the friction torque
            # (clipped to the brake torque) at standstill, blended by tanh(omega / omega_reg)
            free = -R * (Fx - Fx_resist)
            brake_max = self.brake_torque_Nm[i] if braking else 0.0
            spin = math.tanh(omega / v.brake_smoothing_radps)
            brake = spin * brake_max + (1.0 - abs(spin)) * min(max(free, -brake_max), brake_max)
            domega[i] = (free - brake) / v.wheel_inertia_kgm2
            # back to body axes
            Fxb = c * Fx - s * Fy
            Fyb = s * Fx + c * Fy
            sum_Fx += Fxb
            sum_Fy += Fyb
            sum_Mz += x_i * Fyb - y_i * Fxb
        ax = sum_Fx / v.mass_kg
        ay = sum_Fy / v.mass_kg
        return np.array([
            ax + vy * r,
            ay - vx * r,
            sum_Mz / v.yaw_inertia_kgm2,
            vx * math.cos(heading) - vy * math.sin(heading),
            vx * math.sin(heading) + vy * math.cos(heading),
            r,
            *domega,
        ])


def simulate_plain(maneuver, tire, vehicle=None, *, method=None, rtol=None, atol=None, output_step_s=0.01):
    """Integrate the plain model for a vehsim ``sine-steer`` or open-loop ``brake`` manoeuvre.

    Only the manoeuvre's parameters are read (amplitude, frequency, speeds, brake force and
    bias, ...); its inputs are recomputed here in plain Python. Method and tolerances default to
    the manoeuvre's own (``default_method``, ``default_rtol``, ``default_atol``), i.e. the same
    ``solve_ivp`` settings as :func:`vehsim.vehicle.simulate`.

    Returns
    -------
    t : ndarray
    y : ndarray, shape (10, n)
        States vx, vy, yaw_rate, X, Y, heading, omega_FL ... omega_RR.
    nfev : int
    """
    from vehsim.vehicle import VehicleParams

    vehicle = vehicle or VehicleParams()
    R = vehicle.wheel_radius_m
    m = maneuver
    events = None
    if m.name == "sine-steer":
        model = PlainTwoTrack(vehicle, tire,
                              lambda t: sine_steer_angle(t, m.amplitude_deg, m.frequency_hz, m.start_s, m.cycles))
    elif m.name == "brake" and m.mode == "open_loop":
        b = m.brake_bias_front
        torque = tuple(R * m.brake_force_N * share for share in (b / 2, b / 2, (1 - b) / 2, (1 - b) / 2))
        model = PlainTwoTrack(vehicle, tire, lambda t: 0.0, torque, m.brake_start_s)
        if m.stop_at_standstill:
            def standstill(t, y):
                return y[0] - m.stop_speed_mps
            standstill.terminal = True
            standstill.direction = -1.0
            events = [standstill]
    else:
        raise ValueError(f"the plain reference covers 'sine-steer' and open-loop 'brake', not {m!r}")
    method = method or m.default_method
    if method == "odeint":      # vehsim's name for ODEPACK's LSODA run by odeint: the same solver here
        method = "LSODA"
    rtol = m.default_rtol if rtol is None else rtol
    atol = m.default_atol if atol is None else atol
    speed = m.initial_speed_mps
    y0 = np.zeros(10)
    y0[0] = speed
    y0[6:] = speed / R
    t_eval = np.arange(0.0, m.duration_s + 0.5 * output_step_s, output_step_s)
    t_eval = t_eval[t_eval <= m.duration_s]
    sol = solve_ivp(model, (0.0, m.duration_s), y0, method=method, rtol=rtol, atol=atol, t_eval=t_eval,
                    events=events)
    if not sol.success:
        raise RuntimeError(f"plain reference failed: {sol.message}")
    t, y = sol.t, sol.y
    if events and len(sol.t_events[0]):
        t = np.append(t, sol.t_events[0][-1])
        y = np.column_stack((y, sol.y_events[0][-1]))
    return t, y, model.nfev
