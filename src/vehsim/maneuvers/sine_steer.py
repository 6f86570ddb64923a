"""Sine-wave steer at constant initial speed, thesis Sec. 6.4 (Fig. 6.13-6.14)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ..kernels import where
from .base import Maneuver, check_positive, kmh

__all__ = ["SineSteer", "SineSteerParams", "sine_steer_law"]


class SineSteerParams(NamedTuple):
    """Parameters of :func:`sine_steer_law`."""

    amplitude_rad: float
    angular_frequency_radps: float
    start_s: float
    active_s: float          # inf: until the end


def sine_steer_law(t, p: SineSteerParams):
    """``delta(t) = A sin(omega (t - t0))`` for ``0 <= t - t0 <= active_s``, else 0 [rad]."""
    tau = t - p.start_s
    active = (tau >= 0) & (tau <= p.active_s)
    return where(active, p.amplitude_rad * np.sin(p.angular_frequency_radps * tau), 0.0 * tau)


@dataclass(frozen=True)
class SineSteer(Maneuver):
    """Road-wheel angle ``delta(t) = A sin(2 pi f (t - t0))`` from ``t0`` on, the car coasting.

    The thesis ran it at 50 km/h with the double, multi and asphalt models (Sec. 6.4) without
    giving amplitude or frequency; the defaults (4 deg at the road wheels, ~64 deg at the steering
    wheel, 1 Hz) drive the snow tires near their limit but not the asphalt one, which is what
    Fig. 6.13-6.14 compare.

    Parameters
    ----------
    initial_speed_mps : float
        Entry speed [m/s] (50 km/h).
    duration_s : float
        End time [s].
    amplitude_deg : float
        A, road-wheel angle [deg]; negative steers right first.
    frequency_hz : float
        f [Hz].
    start_s : float
        t0 [s]: straight running before.
    cycles : float or None
        Number of periods, then straight ahead; None: until the end.
    """

    initial_speed_mps: float = kmh(50.0)
    duration_s: float = 10.0
    amplitude_deg: float = 4.0
    frequency_hz: float = 1.0
    start_s: float = 0.5
    cycles: float | None = None

    name: ClassVar[str] = "sine-steer"
    #: Every metric :meth:`metrics` can report (sweeps check ``[summary] metrics`` against it at load).
    metric_names: ClassVar[tuple[str, ...]] = Maneuver.metric_names
    default_method: ClassVar[str] = "odeint"   # no events: the Fortran loop (vehicle/integrate.py)
    default_rtol: ClassVar[float] = 1e-4   # issue 10: every metric within 1 % of converged (benchmarks/accuracy.py, docs/vehicle.md)
    default_atol: ClassVar[float] = 1e-7

    def __post_init__(self):
        super().__post_init__()
        if not np.isfinite(self.amplitude_deg):
            raise ValueError(f"SineSteer.amplitude_deg must be finite, got {self.amplitude_deg!r}")
        if abs(self.amplitude_deg) >= 45:
            raise ValueError(f"SineSteer.amplitude_deg is a road-wheel angle in degrees, |A| < 45; got "
                             f"{self.amplitude_deg!r} (steering-wheel angles divide by the steering ratio)")
        check_positive("SineSteer", "frequency_hz", self.frequency_hz)
        check_positive("SineSteer", "start_s", self.start_s, allow_zero=True)
        if self.cycles is not None:
            check_positive("SineSteer", "cycles", self.cycles)

    steer_kernel: ClassVar = staticmethod(sine_steer_law)

    @property
    def max_step_s(self) -> float:
        """A tenth of the period: the sine cannot be stepped over after ``start_s`` of straight running."""
        return 0.1 / self.frequency_hz

    def steer_params(self) -> SineSteerParams:
        end = np.inf if self.cycles is None else self.cycles / self.frequency_hz
        return SineSteerParams(np.deg2rad(self.amplitude_deg), 2 * np.pi * self.frequency_hz, self.start_s, end)

    def steer(self, t, state):
        return sine_steer_law(t, self.steer_params())
