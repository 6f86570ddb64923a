"""Sine with dwell (FMVSS 126 / UN ECE R13-H Annex 9): the electronic-stability-control test."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ..kernels import where
from .base import Maneuver, check_positive, kmh, steering_metrics

__all__ = ["SineWithDwell", "SineWithDwellParams", "sine_with_dwell_law"]


class SineWithDwellParams(NamedTuple):
    """Parameters of :func:`sine_with_dwell_law`."""

    amplitude_rad: float        # road-wheel amplitude, steering-wheel amplitude / steering ratio
    frequency_hz: float
    dwell_s: float
    start_s: float


def sine_with_dwell_law(t, p: SineWithDwellParams):
    """Road-wheel angle [rad]: ``A sin(2 pi f tau)`` to ``tau = 3/(4 f)``, ``-A`` for the dwell, then
    the last quarter period back to 0; 0 outside."""
    f = p.frequency_hz
    tau = t - p.start_s
    first = 0.75 / f
    sw = where(tau < first, np.sin(2 * np.pi * f * tau),
               where(tau < first + p.dwell_s, -1.0 + 0.0 * tau, np.sin(2 * np.pi * f * (tau - p.dwell_s))))
    return where((tau >= 0) & (tau <= first + p.dwell_s + 0.25 / f), p.amplitude_rad * sw, 0.0 * tau)


@dataclass(frozen=True)
class SineWithDwell(Maneuver):
    """0.7 Hz sine of the steering wheel with a 500 ms dwell at its second peak, car coasting.

    ``delta_sw = A sin(2 pi f tau)`` up to ``tau = 3/(4 f)``, held at ``-A`` for ``dwell_s``,
    then the last quarter period back to 0 ("completion of steer", COS). The road-wheel angle is
    ``delta_sw / steering_ratio`` (the vehicle's unless given).

    Parameters
    ----------
    steering_wheel_amplitude_deg : float
        A [deg]. FMVSS 126 runs 1.5 ... 6.5 times the angle that gives 0.3 g in a slowly
        increasing steer; 90 deg is ~6 times that for the default car.
    frequency_hz, dwell_s, start_s : float

    Metrics (FMVSS 126 S5.2): ``yaw_rate_ratio_1s`` and ``yaw_rate_ratio_1_75s``: yaw rate 1.0 s
    and 1.75 s after COS over the peak yaw rate of the second lobe (limits 0.35 and 0.20);
    ``lateral_displacement_1_07s_m``: lateral displacement of the CG 1.07 s after steer onset
    (>= 1.83 m for cars).
    """

    initial_speed_mps: float = kmh(80.0)
    duration_s: float = 5.0
    steering_wheel_amplitude_deg: float = 90.0
    frequency_hz: float = 0.7
    dwell_s: float = 0.5
    start_s: float = 0.5
    steering_ratio: float | None = None

    name: ClassVar[str] = "sine-with-dwell"
    #: Every metric :meth:`metrics` can report (sweeps check ``[summary] metrics`` against it at load).
    metric_names: ClassVar[tuple[str, ...]] = Maneuver.metric_names + ("yaw_rate_ratio_1s", "yaw_rate_ratio_1_75s",
                                                                      "lateral_displacement_1_07s_m")
    default_method: ClassVar[str] = "odeint"   # no events: the Fortran loop (vehicle/integrate.py)
    default_rtol: ClassVar[float] = 1e-5   # issue 10: every metric within 1 % of a converged run (benchmarks/accuracy.py)
    default_atol: ClassVar[float] = 1e-8

    def __post_init__(self):
        super().__post_init__()
        if not (np.isfinite(self.steering_wheel_amplitude_deg) and abs(self.steering_wheel_amplitude_deg) < 720):
            raise ValueError("SineWithDwell.steering_wheel_amplitude_deg must be a steering-wheel angle in degrees, "
                             f"|value| < 720, got {self.steering_wheel_amplitude_deg!r}")
        check_positive("SineWithDwell", "frequency_hz", self.frequency_hz)
        check_positive("SineWithDwell", "dwell_s", self.dwell_s, allow_zero=True)
        check_positive("SineWithDwell", "start_s", self.start_s, allow_zero=True)
        if self.steering_ratio is not None:
            check_positive("SineWithDwell", "steering_ratio", self.steering_ratio)

    @property
    def completion_of_steer_s(self) -> float:
        return self.start_s + 1.0 / self.frequency_hz + self.dwell_s

    def prepare(self, vehicle, road):
        ratio = self.steering_ratio if self.steering_ratio is not None else vehicle.steering_ratio
        return dataclasses.replace(self, _vehicle=vehicle, steering_ratio=float(ratio))

    steer_kernel: ClassVar = staticmethod(sine_with_dwell_law)

    @property
    def max_step_s(self) -> float:
        """A tenth of the period: the steer cannot be stepped over after ``start_s`` of straight running."""
        return 0.1 / self.frequency_hz

    def steer_params(self) -> SineWithDwellParams:
        return SineWithDwellParams(np.deg2rad(self.steering_wheel_amplitude_deg) / self.steering_ratio,
                                   self.frequency_hz, self.dwell_s, self.start_s)

    def steer(self, t, state):
        return sine_with_dwell_law(t, self.steer_params())

    def metrics(self, result):
        out = steering_metrics(result)
        t, r, Y = result.t, result.states["yaw_rate"], result.states["Y"]
        sign = np.sign(self.steering_wheel_amplitude_deg) or 1.0
        second_lobe = (t >= self.start_s + 0.5 / self.frequency_hz) & (t <= self.completion_of_steer_s + 1.0)
        if not second_lobe.any():
            return out
        peak = float(np.min(sign * r[second_lobe]))          # second lobe turns the other way
        cos = self.completion_of_steer_s
        for label, dt in (("1s", 1.0), ("1_75s", 1.75)):
            if cos + dt <= t[-1] and peak != 0:
                out[f"yaw_rate_ratio_{label}"] = float(np.interp(cos + dt, t, sign * r) / peak)
        if self.start_s + 1.07 <= t[-1]:
            out["lateral_displacement_1_07s_m"] = float(sign * np.interp(self.start_s + 1.07, t, Y))
        return out
