"""ISO 7401 step steer: a fast ramp to a constant road-wheel angle at constant speed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ..kernels import clip
from .base import Maneuver, SpeedHold, check_positive, kmh, steering_metrics

__all__ = ["StepSteer", "RampSteerParams", "ramp_steer_law", "OVERSHOOT_RESOLUTION"]

#: Yaw-rate overshoot (share of the steady yaw rate) below which the response has no peak to time:
#: an overdamped step response creeps along a plateau (measured: 1e-6 above the steady value) whose
#: highest point rounding decides, so its "peak time" moved by 0.1-0.3 s between solver tolerances.
#: Then ``yaw_rate_peak_time_s`` is when the yaw rate comes within this share of its maximum.
OVERSHOOT_RESOLUTION = 0.005


class RampSteerParams(NamedTuple):
    """Parameters of :func:`ramp_steer_law`."""

    steer_rad: float
    start_s: float
    ramp_s: float


def ramp_steer_law(t, p: RampSteerParams):
    """``delta(t) = delta_1 clip((t - t0) / T_ramp, 0, 1)`` [rad]."""
    return p.steer_rad * clip((t - p.start_s) / p.ramp_s, 0.0, 1.0)


@dataclass(frozen=True)
class StepSteer(SpeedHold, Maneuver):
    """Step steer (ISO 7401:2011, Sec. 6.2): ramp to ``steer_deg`` in ``ramp_s``, hold.

    Parameters
    ----------
    initial_speed_mps : float
        Test speed [m/s] (ISO: 80 km/h).
    steer_deg : float
        Final road-wheel angle [deg].
    start_s, ramp_s : float
        Start of the ramp and its duration [s] (ISO: ramp 0.1-0.2 s).
    hold_speed : bool
        Hold the speed with drive torque (P gain ``speed_gain_per_s``), as ISO 7401 asks.

    Metrics, besides the steering peaks: ``steady_yaw_rate_radps`` (mean of the last second),
    ``yaw_rate_gain_per_s`` (steady yaw rate / steer), ``yaw_rate_response_time_s`` (from 50 % steer
    to 90 % of the steady yaw rate), ``yaw_rate_peak_time_s`` (from 50 % steer to the peak) and
    ``yaw_rate_overshoot`` (peak / steady - 1). Crossing and peak times are interpolated between the
    output samples (the peak as the vertex of a parabola); a response that overshoots by less than
    :data:`OVERSHOOT_RESOLUTION` has no peak to time, and its peak time is when the yaw rate comes
    within that share of the steady value of its maximum.
    """

    initial_speed_mps: float = kmh(80.0)
    duration_s: float = 6.0
    steer_deg: float = 1.0
    start_s: float = 0.5
    ramp_s: float = 0.15
    hold_speed: bool = True
    speed_gain_per_s: float = 2.0

    name: ClassVar[str] = "step-steer"
    #: Every metric :meth:`metrics` can report (sweeps check ``[summary] metrics`` against it at load).
    metric_names: ClassVar[tuple[str, ...]] = Maneuver.metric_names + ("steady_yaw_rate_radps", "yaw_rate_gain_per_s",
        "yaw_rate_response_time_s", "yaw_rate_peak_time_s", "yaw_rate_overshoot")
    default_method: ClassVar[str] = "odeint"   # no events: the Fortran loop (vehicle/integrate.py)
    default_rtol: ClassVar[float] = 1e-4   # issue 10: every metric within 1 % of converged (benchmarks/accuracy.py, docs/vehicle.md)
    default_atol: ClassVar[float] = 1e-7

    def __post_init__(self):
        super().__post_init__()
        if not (np.isfinite(self.steer_deg) and abs(self.steer_deg) < 45):
            raise ValueError(f"StepSteer.steer_deg must be a road-wheel angle in degrees, |value| < 45, got {self.steer_deg!r}")
        check_positive("StepSteer", "start_s", self.start_s, allow_zero=True)
        check_positive("StepSteer", "ramp_s", self.ramp_s)
        check_positive("StepSteer", "speed_gain_per_s", self.speed_gain_per_s, allow_zero=True)
        if self.duration_s <= self.start_s + self.ramp_s + 1.0:
            raise ValueError("StepSteer.duration_s must leave at least 1 s after the ramp to measure the steady state")

    steer_kernel: ClassVar = staticmethod(ramp_steer_law)

    @property
    def max_step_s(self) -> float:
        """Half the ramp: the ramp cannot be stepped over after ``start_s`` of straight running."""
        return 0.5 * self.ramp_s

    def steer_params(self) -> RampSteerParams:
        return RampSteerParams(np.deg2rad(self.steer_deg), self.start_s, self.ramp_s)

    def steer(self, t, state):
        return ramp_steer_law(t, self.steer_params())

    def metrics(self, result):
        out = steering_metrics(result)
        t, r = result.t, result.states["yaw_rate"]
        delta = np.deg2rad(self.steer_deg)
        late = t >= t[-1] - 1.0
        r_ss = float(np.mean(r[late]))
        t50 = self.start_s + 0.5 * self.ramp_s
        out["steady_yaw_rate_radps"] = r_ss
        out["yaw_rate_gain_per_s"] = r_ss / delta if delta else 0.0
        if r_ss != 0:
            rel = r / r_ss
            after = t >= t50
            out["yaw_rate_response_time_s"] = _crossing_time(t, rel, after, 0.9) - t50
            t_peak, rel_peak = _peak(t, rel, after)
            if rel_peak - 1.0 < OVERSHOOT_RESOLUTION:     # no peak: when it comes within the resolution
                t_peak = _crossing_time(t, rel, after, rel_peak - OVERSHOOT_RESOLUTION)
            out["yaw_rate_peak_time_s"] = t_peak - t50
            out["yaw_rate_overshoot"] = rel_peak - 1.0
        return out


def _crossing_time(t, x, mask, level) -> float:
    """First time [s] in ``mask`` at which ``x`` reaches ``level``, linear between the output samples
    (not the sample after it: a 10 ms grid would quantise a 0.1-0.3 s response time by 3-10 %)."""
    i = int(np.argmax(mask & (x >= level)))
    if i == 0 or not mask[i - 1] or x[i - 1] >= level:
        return float(t[i])
    w = (level - x[i - 1]) / (x[i] - x[i - 1])
    return float(t[i - 1] + w * (t[i] - t[i - 1]))


def _peak(t, x, mask) -> tuple:
    """``(time, value)`` of the maximum of ``x`` in ``mask``: the vertex of the parabola through the
    largest sample and its neighbours (the sample itself at the ends), so the peak time does not
    jump by a whole output step between runs that differ by a rounding."""
    i = int(np.argmax(np.where(mask, x, -np.inf)))
    if i == 0 or i == len(x) - 1 or not mask[i - 1]:
        return float(t[i]), float(x[i])
    a, b, c = x[i - 1], x[i], x[i + 1]
    curvature = a - 2 * b + c
    if curvature >= 0:
        return float(t[i]), float(b)
    u = 0.5 * (a - c) / curvature           # in [-0.5, 0.5] samples from i
    h = 0.5 * (t[i + 1] - t[i - 1])
    return float(t[i] + u * h), float(b - 0.25 * (a - c) * u)
