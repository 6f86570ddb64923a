"""ISO 7401 frequency response: a swept-sine (chirp) steer at constant speed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ..kernels import clip, where
from .base import Maneuver, SpeedHold, check_positive, kmh, steering_metrics

__all__ = ["SweptSine", "frequency_response", "SweptSineParams", "swept_sine_law"]


class SweptSineParams(NamedTuple):
    """Parameters of :func:`swept_sine_law`."""

    amplitude_rad: float
    f_start_hz: float
    f_end_hz: float
    start_s: float
    sweep_s: float


def swept_sine_law(t, p: SweptSineParams):
    """Linear chirp ``A sin(2 pi (f0 tau + (f1 - f0) tau^2 / (2 T)))`` during the sweep, else 0 [rad]."""
    tau = clip(t - p.start_s, 0.0, p.sweep_s)
    phase = 2 * np.pi * (p.f_start_hz * tau + (p.f_end_hz - p.f_start_hz) * tau ** 2 / (2 * p.sweep_s))
    active = (t >= p.start_s) & (t <= p.start_s + p.sweep_s)
    return where(active, p.amplitude_rad * np.sin(phase), 0.0 * tau)


def frequency_response(t, u, y, frequencies_hz):
    """Gain and phase [rad] of ``y/u`` at ``frequencies_hz`` from cross/auto spectra (Welch, H1)."""
    from scipy.signal import csd, welch  # lazy: scipy.signal only here

    fs = 1.0 / np.median(np.diff(t))
    nperseg = min(len(t), int(round(8 * fs)))
    f, Puy = csd(u, y, fs=fs, nperseg=nperseg)
    _, Puu = welch(u, fs=fs, nperseg=nperseg)
    H = Puy / np.where(Puu > 0, Puu, np.inf)
    Hi = np.interp(frequencies_hz, f, H.real) + 1j * np.interp(frequencies_hz, f, H.imag)
    return np.abs(Hi), np.angle(Hi)


@dataclass(frozen=True)
class SweptSine(SpeedHold, Maneuver):
    """Linear chirp of the road-wheel angle from ``f_start_hz`` to ``f_end_hz`` (ISO 7401, Sec. 6.3).

    ``delta = A sin(2 pi (f0 tau + (f1 - f0) tau^2 / (2 T)))``, ``tau = t - start_s``, ``T =
    sweep_s``. Metrics add ``yaw_rate_gain_<f>hz_per_s`` and ``yaw_rate_phase_<f>hz_deg`` at
    0.2, 0.5 and 1.0 Hz (Welch H1 estimate).
    """

    initial_speed_mps: float = kmh(80.0)
    duration_s: float = 21.0
    amplitude_deg: float = 1.0
    f_start_hz: float = 0.1
    f_end_hz: float = 2.0
    start_s: float = 0.5
    sweep_s: float = 20.0
    hold_speed: bool = True
    speed_gain_per_s: float = 2.0

    name: ClassVar[str] = "swept-sine"
    #: Every metric :meth:`metrics` can report (sweeps check ``[summary] metrics`` against it at load).
    metric_names: ClassVar[tuple[str, ...]] = Maneuver.metric_names + tuple(f"yaw_rate_{what}_{f:g}hz_{unit}" for f in (0.2, 0.5, 1.0)
                                                                  for what, unit in (("gain", "per_s"), ("phase", "deg")))
    default_method: ClassVar[str] = "odeint"   # no events: the Fortran loop (vehicle/integrate.py)
    default_rtol: ClassVar[float] = 1e-5   # issue 10: every metric within 1 % of a converged run (benchmarks/accuracy.py)
    default_atol: ClassVar[float] = 1e-8

    def __post_init__(self):
        super().__post_init__()
        if not (np.isfinite(self.amplitude_deg) and abs(self.amplitude_deg) < 45):
            raise ValueError(f"SweptSine.amplitude_deg must be a road-wheel angle in degrees, |value| < 45, got {self.amplitude_deg!r}")
        for name in ("f_start_hz", "f_end_hz", "sweep_s", "speed_gain_per_s"):
            check_positive("SweptSine", name, getattr(self, name))
        if not self.f_end_hz > self.f_start_hz:
            raise ValueError("SweptSine.f_end_hz must exceed f_start_hz")

    steer_kernel: ClassVar = staticmethod(swept_sine_law)

    @property
    def max_step_s(self) -> float:
        """A tenth of the highest frequency's period (the sweep starts after ``start_s`` straight)."""
        return 0.1 / self.f_end_hz

    def steer_params(self) -> SweptSineParams:
        return SweptSineParams(np.deg2rad(self.amplitude_deg), self.f_start_hz, self.f_end_hz, self.start_s,
                               self.sweep_s)

    def steer(self, t, state):
        return swept_sine_law(t, self.steer_params())

    def metrics(self, result):
        out = steering_metrics(result)
        if len(result.t) < 100:
            return out
        freqs = np.array([0.2, 0.5, 1.0])
        gain, phase = frequency_response(result.t, result.wheels["steer"][:, 0], result.states["yaw_rate"], freqs)
        for f, g, p in zip(freqs, gain, phase):
            out[f"yaw_rate_gain_{f:g}hz_per_s"] = float(g)
            out[f"yaw_rate_phase_{f:g}hz_deg"] = float(np.rad2deg(p))
        return out
