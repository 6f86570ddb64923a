"""ISO 3888-2 double lane change (obstacle avoidance) with a preview driver that has hands.

The driver (:mod:`.controllers`, "Path-following driver"): pure pursuit of a point on its line
through the course (:meth:`DoubleLaneChange.reference_y`) ``max(preview_time v, min_preview)``
ahead (Coulter 1992), through a first-order
neuromuscular lag (~0.1 s, MacAdam 1981) with the steering lock and a human's steering-rate limit,
both given at the hand wheel and divided by the vehicle's ``steering_ratio``: defaults 540 deg
(1.5 turns, 34 deg road-wheel angle at the default ratio 16) and 800 deg/s (50 deg/s at the road
wheel; ISO 3888-2 drivers reach 500-1000 deg/s). Without these limits the former driver asked
for 76-87 deg of road-wheel angle.

The run lasts until the car has had time to drive the whole course (entry run, the 61 m of
sections 1-5, one car length and ``exit_run_m``) at its entry speed, with a 30 % margin for
the speed it loses coasting; ``duration_s`` overrides it. The result says whether the car
completed the course and where it first touched a cone line (:meth:`DoubleLaneChange.verdict`).

The driver is written once as laws (:func:`driver_steer_kernel`, :func:`driver_command_law`,
:func:`reference_y_law`): the numpy path and the metrics call them, and the compiled engine runs
them as the manoeuvre's steer controller (docs/vehicle.md, "Engines").
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from types import SimpleNamespace
from typing import ClassVar, NamedTuple

import numpy as np

from ..kernels import clip, law, maximum
from .base import Maneuver, SpeedHold, check_positive, kmh, steering_metrics
from .controllers import pure_pursuit_steer, steering_rate

__all__ = ["DoubleLaneChange", "iso3888_2_lanes", "COURSE_LENGTH_M", "CourseLine", "DriverParams",
           "reference_y_law", "driver_command_law", "driver_steer_kernel"]

law(pure_pursuit_steer)   # written once in controllers.py
law(steering_rate)

#: Length of the marked course, entry of section 1 to the exit of section 5 [m].
COURSE_LENGTH_M = 61.0
#: ISO 3888-2 numbers the sections 1-5; the coned lanes are sections 1, 3 and 5.
_LANE_SECTIONS = (1, 3, 5)


def iso3888_2_lanes(vehicle_width_m: float):
    """Lane sections of ISO 3888-2:2011 Table 1 as ``(x_start, x_end, y_right, y_left)`` [m].

    Section 1: 12 m long, 1.1 W + 0.25 wide; gap 13.5 m; section 3: 11 m, W + 1, its right
    boundary 1 m left of section 1's left boundary; gap 12.5 m; section 5: 12 m, 1.3 W + 0.25
    (at least 3 m), right boundary in line with section 1's. ``x`` from the course entry.
    """
    W = vehicle_width_m
    w1, w3, w5 = 1.1 * W + 0.25, W + 1.0, max(1.3 * W + 0.25, 3.0)
    r1 = -w1 / 2
    r3 = w1 / 2 + 1.0
    return ((0.0, 12.0, r1, r1 + w1), (25.5, 36.5, r3, r3 + w3), (49.0, COURSE_LENGTH_M, r1, r1 + w5))


@law
def smooth_ramp_law(x):
    """C1 cosine ramp 0 -> 1 on [0, 1]."""
    return 0.5 - 0.5 * np.cos(np.pi * clip(x, 0.0, 1.0))


class CourseLine(NamedTuple):
    """The driver's line through the course (:meth:`DoubleLaneChange.reference_y`) [m]."""

    entry_distance_m: float
    y1: float                    # centre of section 1
    y3: float                    # near side of section 3 + W/2 + margin
    y5: float                    # near side of section 5 - W/2 - margin
    turn_start_m: float          # course position where the first ramp starts
    lane3_start_m: float
    lane3_end_m: float
    lane5_start_m: float


#: Parameters of :func:`driver_steer_kernel`: the :class:`CourseLine` fields, the preview
#: ``max(preview_time_s v, min_preview_m)``, the wheelbase [m] of the pure pursuit, and the driver's
#: hands: lag [s], road-wheel lock [rad] and rate limit [rad/s].
DriverParams = NamedTuple("DriverParams", [(name, float) for name in CourseLine._fields + (
    "preview_time_s", "min_preview_m", "wheelbase_m", "lag_s", "max_angle_rad", "max_rate_radps")])


@law
def reference_y_law(X, p):
    """The driver's line [m] at global ``X``: section 1's centre, C1 ramps to the near sides of
    sections 3 and 5 (``p``: a :class:`CourseLine` or :class:`DriverParams`)."""
    x = X - p.entry_distance_m
    up = smooth_ramp_law((x - p.turn_start_m) / (p.lane3_start_m - p.turn_start_m))
    down = smooth_ramp_law((x - p.lane3_end_m) / (p.lane5_start_m - p.lane3_end_m))
    return p.y1 + (p.y3 - p.y1) * up + (p.y5 - p.y3) * down


@law
def driver_command_law(state, p):
    """Pure-pursuit road-wheel angle [rad] towards the previewed point of the line (Coulter 1992)."""
    preview = maximum(p.preview_time_s * np.abs(state.vx), p.min_preview_m)
    Xp = state.X + preview * np.cos(state.heading)
    return pure_pursuit_steer(state, Xp, reference_y_law(Xp, p), p.wheelbase_m)


def driver_steer_kernel(t, state, steer, p):
    """Steer-controller kernel of :class:`DoubleLaneChange`: ``(road-wheel angle, its rate)``.

    The angle is the controller state ``driver_steer``; its rate follows the pure-pursuit command
    through the driver's lag with the lock and rate limits (:func:`~.controllers.steering_rate`).
    """
    return steer, steering_rate(driver_command_law(state, p), steer, p.lag_s, p.max_angle_rad, p.max_rate_radps)


@dataclass(frozen=True)
class DoubleLaneChange(SpeedHold, Maneuver):
    """Drive through the ISO 3888-2 course; a preview driver with a steering lock and rate limit.

    Parameters
    ----------
    initial_speed_mps : float
        Entry speed [m/s] (ISO: 80 km/h on asphalt; 50 km/h here for snow).
    duration_s : float or None
        End time [s]; None (default): long enough for the course at the entry speed (module
        docstring), set by :meth:`prepare`.
    entry_distance_m : float
        Straight run before the course [m].
    exit_run_m : float
        Distance driven past the course's exit before the run may end [m].
    vehicle_width_m, vehicle_length_m : float
        Width W of the car (lane widths) and its length (body corners) [m].
    preview_time_s, min_preview_m : float
        Driver look-ahead ``max(preview_time * v, min_preview)`` [m].
    lane_margin_m, turn_in_lead_m : float
        The driver's line (:meth:`reference_y`): margin to the near cone line of sections 3 and 5,
        and how far before the end of section 1 the turn starts [m].
    steer_lag_s : float
        Driver's neuromuscular lag [s].
    max_hand_wheel_deg, max_hand_wheel_rate_degps : float
        Steering lock [deg] and the driver's steering-rate limit [deg/s] at the hand wheel; the
        road wheel gets them divided by the vehicle's ``steering_ratio``.
    hold_speed : bool
        Hold the entry speed (ISO releases the throttle at the entry: False).

    Metrics add ``max_path_error_m``, ``max_cone_violation_m`` (how far the body's corners leave
    the lanes; 0 = clean run), ``course_completed`` (the whole car passed the exit gate),
    ``distance_reached_m`` (furthest course position of the car's centre), the first cone-line
    touch ``first_cone_x_m`` (course position of the corner), ``first_cone_section`` (1, 3 or 5)
    and ``first_cone_side`` (+1 left, -1 right; all NaN on a clean run), ``max_steer_rad`` and
    ``max_steer_rate_radps`` (road wheel) and ``passed`` (1.0: completed without touching a cone).
    """

    initial_speed_mps: float = kmh(50.0)
    duration_s: float | None = None
    entry_distance_m: float = 10.0
    exit_run_m: float = 10.0
    vehicle_width_m: float = 1.8
    vehicle_length_m: float = 4.6
    preview_time_s: float = 0.6
    min_preview_m: float = 5.0
    lane_margin_m: float = 0.3
    turn_in_lead_m: float = 1.0
    steer_lag_s: float = 0.1
    max_hand_wheel_deg: float = 540.0
    max_hand_wheel_rate_degps: float = 800.0
    hold_speed: bool = False
    speed_gain_per_s: float = 2.0

    name: ClassVar[str] = "double-lane-change"
    #: Every metric :meth:`metrics` can report (sweeps check ``[summary] metrics`` against it at load).
    metric_names: ClassVar[tuple[str, ...]] = Maneuver.metric_names + ("max_path_error_m", "max_cone_violation_m", "course_completed", "distance_reached_m",
        "first_cone_x_m", "first_cone_section", "first_cone_side", "max_steer_rad", "max_steer_rate_radps", "passed")
    default_method: ClassVar[str] = "BDF"
    default_rtol: ClassVar[float] = 1e-3
    controller_states: ClassVar[tuple] = ("driver_steer",)

    def __post_init__(self):
        if self.duration_s is None:
            check_positive("DoubleLaneChange", "initial_speed_mps", self.initial_speed_mps)
        else:
            super().__post_init__()
        for name in ("vehicle_width_m", "vehicle_length_m", "preview_time_s", "min_preview_m", "steer_lag_s",
                     "max_hand_wheel_deg", "max_hand_wheel_rate_degps"):
            check_positive("DoubleLaneChange", name, getattr(self, name))
        if not 0 <= self.turn_in_lead_m < 12.0:
            raise ValueError(f"DoubleLaneChange.turn_in_lead_m must be in [0, 12) m (section 1 is 12 m long), "
                             f"got {self.turn_in_lead_m!r}")
        for name in ("entry_distance_m", "exit_run_m", "lane_margin_m"):
            check_positive("DoubleLaneChange", name, getattr(self, name), allow_zero=True)

    # -- course ------------------------------------------------------------------------------------
    @property
    def course_duration_s(self) -> float:
        """Time to drive entry run, course, one car length and the exit run at the entry speed, +30 % [s]."""
        distance = self.entry_distance_m + COURSE_LENGTH_M + self.vehicle_length_m + self.exit_run_m
        return 1.3 * distance / self.initial_speed_mps

    def prepare(self, vehicle, road) -> "DoubleLaneChange":
        prepared = super().prepare(vehicle, road)
        if self.duration_s is None:
            prepared = replace(prepared, duration_s=self.course_duration_s)
        return prepared

    def steering_limits(self, vehicle=None) -> tuple[float, float]:
        """Road-wheel ``(lock [rad], rate limit [rad/s])`` for ``vehicle`` (default: the prepared one)."""
        vehicle = vehicle if vehicle is not None else self._vehicle
        ratio = vehicle.steering_ratio
        return np.deg2rad(self.max_hand_wheel_deg) / ratio, np.deg2rad(self.max_hand_wheel_rate_degps) / ratio

    def course_line(self) -> CourseLine:
        """The driver's line: the centre of section 1, then the near side of sections 3 and 5
        (their boundary on the side the car comes from, plus ``W / 2 + lane_margin_m``), joined by
        C1 cosine ramps; the first starts ``turn_in_lead_m`` before section 1 ends, using the lane's
        slack to lower the lateral acceleration."""
        lanes = iso3888_2_lanes(self.vehicle_width_m)
        half = 0.5 * self.vehicle_width_m + self.lane_margin_m
        return CourseLine(self.entry_distance_m, 0.5 * (lanes[0][2] + lanes[0][3]), lanes[1][2] + half,
                          lanes[2][3] - half, lanes[0][1] - self.turn_in_lead_m, lanes[1][0], lanes[1][1],
                          lanes[2][0])

    def reference_y(self, X):
        """The driver's line [m] at global X (:meth:`course_line`, :func:`reference_y_law`)."""
        return reference_y_law(np.asarray(X, float), self.course_line())

    # -- the driver --------------------------------------------------------------------------------
    #: The driver as a kernel (compiled engine): ``steer_controller_kernel(t, state, steer, p) ->
    #: (steer, d steer / dt)`` next to :meth:`steer` and :meth:`controller_derivatives`.
    steer_controller_kernel: ClassVar = staticmethod(driver_steer_kernel)

    def steer_controller_params(self) -> DriverParams:
        """The driver's parameters (:class:`DriverParams`) for the prepared vehicle (built once)."""
        record = self.__dict__.get("_driver")
        if record is None:
            lock, rate = self.steering_limits()
            record = DriverParams(*self.course_line(), self.preview_time_s, self.min_preview_m,
                                  self._vehicle.wheelbase_m, self.steer_lag_s, lock, rate)
            self.__dict__["_driver"] = record            # frozen dataclass: cache outside the fields
        return record

    def _command(self, state):
        """Pure-pursuit road-wheel angle [rad] towards the previewed point of the line."""
        return driver_command_law(state, self.steer_controller_params())

    def steer(self, t, state):
        """The driver's road-wheel angle: the controller state ``driver_steer`` [rad]."""
        return state.controller[0]

    def controller_derivatives(self, t, state, wheels):
        _, d_steer = driver_steer_kernel(t, state, state.controller[0], self.steer_controller_params())
        return np.reshape(d_steer, (1,) + np.shape(d_steer))

    # -- result ------------------------------------------------------------------------------------
    def metrics(self, result):
        out = steering_metrics(result)
        if len(result.t) == 0:
            return out
        X, Y, psi = result.states["X"], result.states["Y"], result.states["heading"]
        steer = result.states["driver_steer"]
        out["max_path_error_m"] = float(np.max(np.abs(Y - self.reference_y(X))))
        half_l, half_w = 0.5 * self.vehicle_length_m, 0.5 * self.vehicle_width_m
        lanes = iso3888_2_lanes(self.vehicle_width_m)
        violation = 0.0
        first = (np.inf, np.nan, np.nan, np.nan)          # (time, x, section, side)
        for dx in (-half_l, half_l):
            for dy in (-half_w, half_w):
                cx = X + dx * np.cos(psi) - dy * np.sin(psi) - self.entry_distance_m
                cy = Y + dx * np.sin(psi) + dy * np.cos(psi)
                for section, (x0, x1, yr, yl) in zip(_LANE_SECTIONS, lanes):
                    inside = (cx >= x0) & (cx <= x1)
                    if not inside.any():
                        continue
                    outside = np.maximum(yr - cy, cy - yl)
                    violation = max(violation, float(np.max(outside[inside])))
                    hits = np.flatnonzero(inside & (outside > 0.0))
                    if len(hits) and result.t[hits[0]] < first[0]:
                        k = hits[0]
                        first = (result.t[k], float(cx[k]), float(section), 1.0 if cy[k] > yl else -1.0)
        reached = float(np.max(X) - self.entry_distance_m)
        completed = reached >= COURSE_LENGTH_M + half_l
        out["max_cone_violation_m"] = max(violation, 0.0)
        out["course_completed"] = float(completed)
        out["distance_reached_m"] = reached
        out["first_cone_x_m"], out["first_cone_section"], out["first_cone_side"] = first[1:]
        out["max_steer_rad"] = float(np.max(np.abs(steer)))
        # the rate the driver applied: the ODE's own derivative at the samples
        sampled = SimpleNamespace(**{k: result.states[k] for k in ("X", "Y", "heading", "vx")})
        applied = driver_steer_kernel(result.t, sampled, steer, self.steer_controller_params())[1]
        out["max_steer_rate_radps"] = float(np.max(np.abs(applied)))
        out["passed"] = float(completed and violation <= 0.0)
        return out

    @staticmethod
    def verdict(metrics) -> str:
        """One line for people: passed, or where the car touched a cone line / stopped short."""
        if not metrics:
            return "no result (the run produced no samples)"
        parts = []
        if metrics["course_completed"] != 1.0:
            parts.append(f"did not complete the course: the car got {metrics['distance_reached_m']:.1f} m of "
                         f"{COURSE_LENGTH_M:.0f} m before the run ended")
        if np.isfinite(metrics["first_cone_x_m"]):
            side = "left" if metrics["first_cone_side"] > 0 else "right"
            parts.append(f"first touched the {side} cone line of section {metrics['first_cone_section']:.0f} at "
                         f"x = {metrics['first_cone_x_m']:.1f} m (worst {metrics['max_cone_violation_m']:.2f} m outside)")
        if not parts:
            return "passed: completed the course without touching a cone line"
        return "failed: " + "; ".join(parts)
