"""ISO 4138 steady-state circular driving, constant-radius method with slowly rising speed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .base import Event, Maneuver, SpeedHold, check_positive, steering_metrics
from .controllers import pure_pursuit_steer

__all__ = ["SteadyStateCircle"]


class _LeftCircle:
    def __init__(self, radius_m, limit_m):
        self.radius_m, self.limit_m = radius_m, limit_m

    def __call__(self, t, state):
        return self.limit_m - abs(np.hypot(state.X, state.Y - self.radius_m) - self.radius_m)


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
    default_rtol: ClassVar[float] = 1e-3
    output_step_s: ClassVar[float] = 0.05

    def __post_init__(self):
        super().__post_init__()
        for name in ("radius_m", "preview_time_s", "min_preview_m", "max_path_error_m", "speed_gain_per_s"):
            check_positive("SteadyStateCircle", name, getattr(self, name))
        check_positive("SteadyStateCircle", "acceleration_mps2", self.acceleration_mps2, allow_zero=True)

    def steer(self, t, state):
        R = self.radius_m
        preview = np.maximum(self.preview_time_s * np.abs(state.vx), self.min_preview_m)
        angle = np.arctan2(state.X, R - state.Y) + preview / R        # polar angle of the target point
        return pure_pursuit_steer(state, R * np.sin(angle), R - R * np.cos(angle), self._vehicle.wheelbase_m)

    def torques(self, t, state, wheels):
        if not self.hold_speed:
            return 0.0, 0.0
        target = self.initial_speed_mps + self.acceleration_mps2 * t
        return self._drive_torque(t, state, target, self.acceleration_mps2), 0.0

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
