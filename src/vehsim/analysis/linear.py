r"""Linear vehicle analysis with python-control: single-track model, linearised two-track model.

Single-track ("bicycle") model about straight running at speed ``v`` (Mitschke/Wallentowitz,
Dynamik der Kraftfahrzeuge, Ch. 16; Pacejka, Tire and Vehicle Dynamics, Sec. 1.3), with the
vehsim tire sign (``Fy = -C alpha``, kinematics.py), axle cornering stiffnesses ``C_f, C_r``
(two tires each) and wheel loads from the CG position::

    m (dvy/dt + v r) = F_f + F_r,         F_f = C_f (delta - (vy + a r) / v)
    I_z dr/dt = a F_f - b F_r,            F_r = C_r (-(vy - b r) / v)
    a_y = (F_f + F_r) / m

Steady state: ``r / delta = v / (L + K_us v^2) = v / (L (1 + K v^2))`` with the understeer
gradient ``K_us = (m / L) (b / C_f - a / C_r)`` [rad / (m/s^2)] and ``K = K_us / L`` [s^2/m^2];
characteristic speed ``sqrt(L / K_us)`` (understeer), critical speed ``sqrt(-L / K_us)``
(oversteer). A load-proportional cornering stiffness (the brush models: ``C ~ F_z``) makes the
car neutral (``K_us = 0``) whatever the CG position.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..maneuvers.base import Maneuver
from ..tires import make_tire
from ..tires.characteristics import cornering_stiffness
from ..vehicle.params import VehicleParams
from ..vehicle.road import resolve_road
from ..vehicle.two_track import TwoTrackSystem

__all__ = ["cornering_stiffness", "single_track", "linearize_two_track", "LinearAnalysis", "analyze",
           "understeer_gradient", "steady_state_yaw_gain"]


def understeer_gradient(vehicle: VehicleParams, Cf_axle: float, Cr_axle: float) -> float:
    """``K_us = (m / L) (b / C_f - a / C_r)`` [rad / (m/s^2)]."""
    L = vehicle.wheelbase_m
    return vehicle.mass_kg / L * (vehicle.cg_to_rear_axle_m / Cf_axle - vehicle.cg_to_front_axle_m / Cr_axle)


def steady_state_yaw_gain(vehicle: VehicleParams, Cf_axle: float, Cr_axle: float, speed_mps):
    """``r / delta = v / (L (1 + K v^2))`` [1/s], ``K = K_us / L``."""
    L = vehicle.wheelbase_m
    K = understeer_gradient(vehicle, Cf_axle, Cr_axle) / L
    v = np.asarray(speed_mps, float)
    return v / (L * (1.0 + K * v * v))


def single_track(vehicle: VehicleParams, Cf_axle: float, Cr_axle: float, speed_mps: float):
    """Linear single-track model as a :class:`control.StateSpace`.

    States ``vy`` [m/s], ``yaw_rate`` [rad/s]; input ``steer`` [rad] (road wheel); outputs
    ``yaw_rate`` [rad/s] and ``ay`` [m/s^2].
    """
    import control as ct  # lazy: python-control (and matplotlib) only for this analysis

    if not speed_mps > 0:
        raise ValueError(f"speed_mps must be > 0 for the linear model, got {speed_mps!r}")
    if not (Cf_axle > 0 and Cr_axle > 0):
        raise ValueError(f"cornering stiffnesses must be > 0, got Cf={Cf_axle!r}, Cr={Cr_axle!r}")
    m, Iz = vehicle.mass_kg, vehicle.yaw_inertia_kgm2
    a, b, v = vehicle.cg_to_front_axle_m, vehicle.cg_to_rear_axle_m, float(speed_mps)
    # F_f = Cf (delta - (vy + a r)/v); F_r = -Cr (vy - b r)/v
    Ff = np.array([-Cf_axle / v, -Cf_axle * a / v, Cf_axle])      # d F_f / d(vy, r, delta)
    Fr = np.array([-Cr_axle / v, Cr_axle * b / v, 0.0])
    ay = (Ff + Fr) / m
    A = np.array([[ay[0], ay[1] - v], [(a * Ff[0] - b * Fr[0]) / Iz, (a * Ff[1] - b * Fr[1]) / Iz]])
    B = np.array([[ay[2]], [(a * Ff[2] - b * Fr[2]) / Iz]])
    C = np.array([[0.0, 1.0], [ay[0], ay[1]]])
    D = np.array([[0.0], [ay[2]]])
    return ct.ss(A, B, C, D, states=("vy", "yaw_rate"), inputs=("steer",), outputs=("yaw_rate", "ay"),
                 name="single_track")


@dataclass(frozen=True)
class _HoldSteer(Maneuver):
    """Constant road-wheel angle (a helper for the Jacobian)."""

    steer_rad: float = 0.0
    name: ClassVar[str] = "hold-steer"

    def steer(self, t, state):
        return self.steer_rad


def linearize_two_track(vehicle: VehicleParams | None = None, tire=None, speed_mps: float = 50 / 3.6,
                        step: float = 1e-6):
    """Numerical Jacobian of the two-track model about straight, free-rolling running.

    States ``vx, vy, yaw_rate, omega_FL ... omega_RR`` (position and heading do not feed back);
    input ``steer`` [rad]; outputs ``yaw_rate`` and ``ay``. Central differences with relative
    step ``step``. With resistances (snow braking) straight running slowly decelerates; the
    linearisation is taken at the given speed regardless.
    """
    import control as ct  # lazy: python-control (and matplotlib) only for this analysis

    vehicle = VehicleParams() if vehicle is None else vehicle
    tire = make_tire("multi") if tire is None else tire
    if not speed_mps > 0:
        raise ValueError(f"speed_mps must be > 0 for a linearisation, got {speed_mps!r}")
    road = resolve_road(None, tire)
    keep = [0, 1, 2, 6, 7, 8, 9]
    names = ("vx", "vy", "yaw_rate", "omega_FL", "omega_FR", "omega_RL", "omega_RR")

    def f(x, delta):
        m = _HoldSteer(initial_speed_mps=speed_mps, steer_rad=delta).prepare(vehicle, road)
        system = TwoTrackSystem(vehicle, road, m)
        y = system.initial_state(speed_mps)
        y[keep] = x
        dy, out = system.evaluate(0.0, y, full=True)
        return dy[keep], np.array([y[2], float(out["ay"])])

    x0 = np.array([speed_mps, 0.0, 0.0] + [speed_mps / vehicle.wheel_radius_m] * 4)
    n = len(x0)
    A, C = np.zeros((n, n)), np.zeros((2, n))
    for j in range(n):
        h = step * max(1.0, abs(x0[j]))
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        (fp, gp), (fm, gm) = f(xp, 0.0), f(xm, 0.0)
        A[:, j] = (fp - fm) / (2 * h)
        C[:, j] = (gp - gm) / (2 * h)
    h = 1e-6
    (fp, gp), (fm, gm) = f(x0, h), f(x0, -h)
    B = ((fp - fm) / (2 * h))[:, None]
    D = ((gp - gm) / (2 * h))[:, None]
    return ct.ss(A, B, C, D, states=names, inputs=("steer",), outputs=("yaw_rate", "ay"), name="two_track")


@dataclass(frozen=True)
class LinearAnalysis:
    """Linear handling quantities at one speed.

    ``system`` (single-track StateSpace), ``yaw_rate_tf`` and ``lateral_accel_tf`` (from road-wheel
    steer), ``eigenvalues``, ``cornering_stiffness_front_N_per_rad`` / ``_rear_`` (axle),
    ``understeer_gradient_rad_per_mps2``, ``understeer_gradient_deg_per_g``,
    ``characteristic_speed_mps`` (inf unless understeering), ``critical_speed_mps`` (inf unless
    oversteering), ``steady_state_yaw_gain_per_s``.
    """

    speed_mps: float
    system: object
    yaw_rate_tf: object
    lateral_accel_tf: object
    eigenvalues: np.ndarray
    cornering_stiffness_front_N_per_rad: float
    cornering_stiffness_rear_N_per_rad: float
    understeer_gradient_rad_per_mps2: float
    characteristic_speed_mps: float
    critical_speed_mps: float
    steady_state_yaw_gain_per_s: float

    @property
    def understeer_gradient_deg_per_g(self) -> float:
        return float(np.rad2deg(self.understeer_gradient_rad_per_mps2) * 9.81)

    def summary(self) -> dict:
        return {
            "speed_mps": self.speed_mps,
            "cornering_stiffness_front_N_per_rad": self.cornering_stiffness_front_N_per_rad,
            "cornering_stiffness_rear_N_per_rad": self.cornering_stiffness_rear_N_per_rad,
            "understeer_gradient_rad_per_mps2": self.understeer_gradient_rad_per_mps2,
            "understeer_gradient_deg_per_g": self.understeer_gradient_deg_per_g,
            "characteristic_speed_mps": self.characteristic_speed_mps,
            "critical_speed_mps": self.critical_speed_mps,
            "steady_state_yaw_gain_per_s": self.steady_state_yaw_gain_per_s,
            "eigenvalues": [complex(e) for e in self.eigenvalues],
        }


def analyze(vehicle: VehicleParams | None = None, tire=None, speed_mps: float = 50 / 3.6,
            cornering_stiffness_front_N_per_rad: float | None = None,
            cornering_stiffness_rear_N_per_rad: float | None = None) -> LinearAnalysis:
    """Single-track linear analysis; axle stiffnesses from ``tire`` at the static loads unless given.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Default :class:`~vehsim.vehicle.VehicleParams`.
    tire : TireModel, optional
        Tire model whose cornering stiffness (:func:`cornering_stiffness`) at each axle's static
        wheel load gives the axle stiffness; default the ``multi`` model on D7.
    speed_mps : float
        Forward speed [m/s] (default 50 km/h).
    cornering_stiffness_front_N_per_rad, cornering_stiffness_rear_N_per_rad : float, optional
        Axle cornering stiffnesses [N/rad], instead of those of ``tire``.

    Returns
    -------
    LinearAnalysis
        The single-track state space, yaw-rate and lateral-acceleration transfer functions,
        eigenvalues, understeer gradient, characteristic or critical speed, steady-state yaw gain.
    """
    import control as ct  # lazy: python-control (and matplotlib) only for this analysis

    vehicle = VehicleParams() if vehicle is None else vehicle
    if cornering_stiffness_front_N_per_rad is None or cornering_stiffness_rear_N_per_rad is None:
        tire = make_tire("multi") if tire is None else tire
        Fz = vehicle.static_wheel_loads_N
        Cf = 2 * cornering_stiffness(tire, Fz[0], speed_mps)
        Cr = 2 * cornering_stiffness(tire, Fz[2], speed_mps)
    else:
        Cf, Cr = float(cornering_stiffness_front_N_per_rad), float(cornering_stiffness_rear_N_per_rad)
    sys = single_track(vehicle, Cf, Cr, speed_mps)
    tf = ct.ss2tf(sys)
    Kus = understeer_gradient(vehicle, Cf, Cr)
    L = vehicle.wheelbase_m
    tol = 1e-12
    return LinearAnalysis(
        speed_mps=float(speed_mps), system=sys, yaw_rate_tf=tf[0, 0], lateral_accel_tf=tf[1, 0],
        eigenvalues=np.linalg.eigvals(sys.A), cornering_stiffness_front_N_per_rad=Cf,
        cornering_stiffness_rear_N_per_rad=Cr, understeer_gradient_rad_per_mps2=float(Kus),
        characteristic_speed_mps=float(np.sqrt(L / Kus)) if Kus > tol else float("inf"),
        critical_speed_mps=float(np.sqrt(-L / Kus)) if Kus < -tol else float("inf"),
        steady_state_yaw_gain_per_s=float(steady_state_yaw_gain(vehicle, Cf, Cr, speed_mps)))
