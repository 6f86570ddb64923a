"""ISO 4138 steady-state circular driving, constant-radius method with slowly rising speed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ..kernels import law, maximum, where
from .base import Event, Maneuver, SpeedHold, check_positive, steering_metrics
from .controllers import pure_pursuit_steer, speed_hold_torque

__all__ = ["SteadyStateCircle", "CircleSteerParams", "circle_steer_law", "RisingSpeedParams", "rising_speed_law",
           "LeftCircleParams", "left_circle_law"]

law(pure_pursuit_steer)   # written once in controllers.py
law(speed_hold_torque)


class CircleSteerParams(NamedTuple):
    """Parameters of :func:`circle_steer_law`."""

    radius_m: float
    preview_time_s: float
    min_preview_m: float
    wheelbase_m: float


def circle_steer_law(t, state, p: CircleSteerParams):
    """Steer kernel of :class:`SteadyStateCircle` (it reads the state): pure pursuit of the point
    ``max(preview_time vx, min_preview)`` ahead on the circle of centre ``(0, R)``."""
    R = p.radius_m
    preview = maximum(p.preview_time_s * np.abs(state.vx), p.min_preview_m)
    angle = np.arctan2(state.X, R - state.Y) + preview / R        # polar angle of the target point
    return pure_pursuit_steer(state, R * np.sin(angle), R - R * np.cos(angle), p.wheelbase_m)


class RisingSpeedParams(NamedTuple):
    """Parameters of :func:`rising_speed_law`."""

    hold: float                  # 1.0 holds the rising speed, 0.0 coasts
    initial_speed_mps: float
    acceleration_mps2: float
    gain_per_s: float
    mass_kg: float
    radius_m: float


def rising_speed_law(t, wheel, state, p: RisingSpeedParams):
    """Torque kernel of :class:`SteadyStateCircle`: the speed hold towards ``v0 + a t`` with the
    feed-forward ``a``, no brake."""
    target = p.initial_speed_mps + p.acceleration_mps2 * t
    drive = speed_hold_torque(state, target, p.gain_per_s, p.mass_kg, p.radius_m, p.acceleration_mps2)
    return where(p.hold > 0, drive, 0.0 * drive), 0.0


class LeftCircleParams(NamedTuple):
    """Parameters of :func:`left_circle_law`."""

    radius_m: float
    limit_m: float


def left_circle_law(t, state, p: LeftCircleParams):
    """Event law: ``limit - |distance from the centre - R|`` [m], falling through zero as the car
    leaves the circle by ``limit``."""
    return p.limit_m - abs(np.hypot(state.X, state.Y - p.radius_m) - p.radius_m)


class _LeftCircle:
    """The event function of :func:`left_circle_law` (``kernel`` and ``record()``, as
    :class:`~vehsim.maneuvers.base.Standstill`)."""

    kernel = staticmethod(left_circle_law)

    def __init__(self, radius_m, limit_m):
        self.radius_m, self.limit_m = radius_m, limit_m

    def record(self) -> LeftCircleParams:
        return LeftCircleParams(self.radius_m, self.limit_m)

    def __call__(self, t, state):
        return left_circle_law(t, state, self.record())


@dataclass(frozen=True)
class SteadyStateCircle(SpeedHold, Maneuver):
    """Drive a left-hand circle of ``radius_m`` while the speed rises slowly (ISO 4138:2021, 6.2).

    The car starts tangent to the circle (centre at ``(0, radius)``); a pure-pursuit driver keeps
    it on the circle and the speed follows ``v0 + acceleration * t`` through drive torque. The run
    ends at ``duration_s`` or when the car leaves the circle by ``max_path_error_m`` (limit
    reached).

    Metrics add ``understeer_gradient_rad_per_mps2`` (slope of road-wheel angle vs lateral
    acceleration, ``delta = L / R + K ay`` with the radius driven ``R = v / r``, fitted up to half
    the highest lateral acceleration),
    ``understeer_gradient_deg_per_g`` and ``max_steady_lateral_accel_mps2`` (while the path
    error stays below 0.5 m).
    """

    initial_speed_mps: float = 4.0
    duration_s: float = 40.0
    radius_m: float = 40.0
    acceleration_mps2: float = 0.25
    preview_time_s: float = 0.5
    min_preview_m: float = 4.0
    max_path_error_m: float = 2.0
    hold_speed: bool = True
    speed_gain_per_s: float = 1.0

    name: ClassVar[str] = "steady-state-circle"
    #: Every metric :meth:`metrics` can report (sweeps check ``[summary] metrics`` against it at load).
    metric_names: ClassVar[tuple[str, ...]] = Maneuver.metric_names + ("max_steady_lateral_accel_mps2",
        "understeer_gradient_rad_per_mps2", "understeer_gradient_deg_per_g")
    default_method: ClassVar[str] = "BDF"
    #: Measured (issue 19, the compiled BDF loop, linear tire of tests/test_maneuvers_inputs.py):
    #: the understeer gradient is 1.193 of the linear formula at rtol 1e-3, 1.0004 at 1e-4 and
    #: 0.9858 converged (1e-7); rtol 1e-3 was scipy's BDF's setting (1.066 there).
    default_rtol: ClassVar[float] = 1e-4
    output_step_s: ClassVar[float] = 0.05

    def __post_init__(self):
        super().__post_init__()
        for name in ("radius_m", "preview_time_s", "min_preview_m", "max_path_error_m", "speed_gain_per_s"):
            check_positive("SteadyStateCircle", name, getattr(self, name))
        check_positive("SteadyStateCircle", "acceleration_mps2", self.acceleration_mps2, allow_zero=True)

    #: The steer reads the state (``steer_kernel(t, state, p)``, compiled as such).
    state_steer_kernel: ClassVar = staticmethod(circle_steer_law)
    torque_kernel: ClassVar = staticmethod(rising_speed_law)

    def steer_params(self) -> CircleSteerParams:
        return CircleSteerParams(self.radius_m, self.preview_time_s, self.min_preview_m, self._vehicle.wheelbase_m)

    def steer(self, t, state):
        return circle_steer_law(t, state, self.steer_params())

    def torque_params(self) -> RisingSpeedParams:
        v = self._vehicle
        return RisingSpeedParams(1.0 if self.hold_speed else 0.0, self.initial_speed_mps, self.acceleration_mps2,
                                 self.speed_gain_per_s, v.mass_kg, v.wheel_radius_m)

    def torques(self, t, state, wheels):
        return rising_speed_law(t, None, state, self.torque_params())

    def events(self):
        return (Event("left_circle", _LeftCircle(self.radius_m, self.max_path_error_m), terminal=True, direction=-1.0),)

    def metrics(self, result):
        out = steering_metrics(result)
        ay = result.signals["ay"]
        delta = result.wheels["steer"][:, 0]
        error = np.abs(np.hypot(result.states["X"], result.states["Y"] - self.radius_m) - self.radius_m)
        settled = result.t >= 3.0
        on_path = settled & (error < 0.5)
        if on_path.sum() < 10:
            return out
        ay_max = float(np.max(ay[on_path]))
        out["max_steady_lateral_accel_mps2"] = ay_max
        fit = on_path & (ay <= 0.5 * ay_max)
        if fit.sum() >= 10:
            # delta = L / R + K ay with the path radius actually driven, R = v / r (ISO 4138 Sec. 8)
            ackermann = self._vehicle.wheelbase_m * result.states["yaw_rate"] / np.maximum(result.states["vx"], 1e-6)
            K = float(np.polyfit(ay[fit], (delta - ackermann)[fit], 1)[0])
            out["understeer_gradient_rad_per_mps2"] = K
            out["understeer_gradient_deg_per_g"] = float(np.rad2deg(K) * 9.81)
        return out
