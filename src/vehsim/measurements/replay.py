"""Replay measured inputs on the two-track model, compiled: the one replay of vehsim.

:class:`ReplayInputs` is a manoeuvre whose steer and net wheel torques are the measured series,
resampled to a uniform time step and interpolated linearly by one law (:func:`sampled_input`)
that runs on numpy arrays and compiles under numba (:mod:`vehsim.kernels`), so a replay runs on
the compiled engine whenever the tire's effects have kernels (``engine="auto"``), and on numpy
otherwise. Each run starts from its measured initial speed (a line fitted to the first 0.25 s,
:func:`~vehsim.measurements.vehicle.initial_speed`), driving straight with the wheels free
rolling; no driver model acts. With ``stop_at_standstill`` a run that brakes ends at standstill
(a terminal event; ``compare-measured`` replays this way, :func:`vehsim.measurements.vehicle.measured_replay`);
vehicle tests (:mod:`vehsim.measurements.vehicle_tests`) replay their whole time base.

:data:`COMPARED_SIGNALS` is the one table of the signals a replay is compared on (measured column
-> simulated quantity); :func:`simulated_signals` evaluates it on the measured time base and
:func:`replay_residuals` divides by each signal's sensor noise, so that a perfect model has a
normalised RMS residual of about 1 whatever the signal's unit. After a terminal standstill the
simulated car stands: its speed, accelerations, yaw rate and wheel speeds are 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, NamedTuple

import numpy as np

from ..kernels import clip, law, minimum, to_index
from ..maneuvers.base import Event, Maneuver, Standstill
from ..vehicle.params import WHEELS

__all__ = ["ReplayInputs", "SampledInput", "sampled_input", "replay", "simulated_signals", "replay_residuals",
           "COMPARED_SIGNALS", "simulated_signal", "compared_columns"]

#: The signals a replay is compared on, in this order: measured column -> (result attribute, key,
#: factor to the column's unit). A measurement compares those of its columns that are here.
COMPARED_SIGNALS = {
    "speed_mps": ("signals", "speed", 1.0),
    "ax_mps2": ("signals", "ax", 1.0),
    "ay_mps2": ("signals", "ay", 1.0),
    "yaw_rate_radps": ("states", "yaw_rate", 1.0),
    **{f"wheel_speed_{w}_radps": ("states", f"omega_{w}", 1.0) for w in WHEELS},
    "sideslip_deg": ("signals", "sideslip", 180.0 / np.pi),
}


def compared_columns(columns) -> list[str]:
    """The columns of a measurement that a replay is compared on (:data:`COMPARED_SIGNALS` order)."""
    return [c for c in COMPARED_SIGNALS if c in columns]


def simulated_signal(result, column) -> np.ndarray:
    """The simulated series of a compared ``column`` from a :class:`~vehsim.vehicle.SimulationResult`,
    in the column's unit, on the result's own time base."""
    where, key, factor = COMPARED_SIGNALS[column]
    series = getattr(result, where)[key]
    return series if factor == 1.0 else series * factor
#: Replay tolerance: rtol 1e-5 (finite-difference sensitivities need the integration error well
#: below the effect of a parameter step of 1e-3 of its bounds).
REPLAY_RTOL = 1e-5


class SampledInput(NamedTuple):
    """Uniformly sampled channels: channel ``c``'s sample ``k`` (at ``t = k * step_s``) is
    ``values[c * stride + k]``, ``k < n``. ``stride`` is ``n`` rounded up to a power of two, so
    runs of similar length share one compiled right-hand side (the record's array size is part of
    the generated code)."""

    step_s: float
    n: float
    stride: float
    values: np.ndarray


@law
def sampled_input(t, channel, p):
    """Linear interpolation of channel ``channel`` of ``p.values`` (channels of ``p.n`` samples)
    at time ``t`` [s], held at the ends."""
    u = clip(t / p.step_s, 0.0, p.n - 1.0)
    k = to_index(minimum(u, p.n - 2.0))
    f = u - k
    base = to_index(channel * p.stride + 0.0 * u)
    return p.values[base + k] * (1.0 - f) + p.values[base + k + 1] * f


def replay_steer_law(t, p: SampledInput):
    """Steer kernel of :class:`ReplayInputs`: the measured road-wheel angle [rad]."""
    return sampled_input(t, 0, p)


def replay_torque_law(t, wheel, state, p: SampledInput):
    """Torque kernel of :class:`ReplayInputs`: ``(drive, brake)`` [N m] from the measured net torque."""
    torque = sampled_input(t, wheel, p)
    return clip(torque, 0.0, 1e12), clip(-torque, 0.0, 1e12)


@dataclass(frozen=True)
class ReplayInputs(Maneuver):
    """Measured road-wheel angle and net wheel torques, uniformly resampled (see module docstring).

    Parameters
    ----------
    step_s : float
        Sample step of the inputs [s].
    steer_rad : tuple of float
        Road-wheel angle from t = 0 [rad].
    torque_Nm : tuple of float
        Net torques of FL, FR, RL, RR concatenated (each as long as ``steer_rad``) [N m],
        drive > 0, brake < 0; empty: the car coasts.
    """

    step_s: float = 0.01
    steer_rad: tuple = (0.0, 0.0)
    torque_Nm: tuple = ()
    stop_at_standstill: bool = False
    stop_speed_mps: float = 0.3

    name: ClassVar[str] = "replay"
    default_rtol: ClassVar[float] = REPLAY_RTOL

    @property
    def default_method(self) -> str:
        """``"odeint"`` (LSODA's loop in Fortran, vehicle/integrate.py) without events; ``"LSODA"``
        through ``solve_ivp``, which locates the standstill, with one."""
        return "LSODA" if self.events() else "odeint"

    def __post_init__(self):
        super().__post_init__()
        n = len(self.steer_rad)
        if n < 2 or not self.step_s > 0:
            raise ValueError("ReplayInputs needs step_s > 0 and at least 2 steer samples")
        if self.torque_Nm and len(self.torque_Nm) != 4 * n:
            raise ValueError("ReplayInputs.torque_Nm needs 4 series (FL, FR, RL, RR) as long as steer_rad")
        if not self.stop_speed_mps > 0:
            raise ValueError(f"ReplayInputs.stop_speed_mps must be > 0, got {self.stop_speed_mps!r}")

    def events(self):
        """A terminal standstill when ``stop_at_standstill`` and some wheel is braked."""
        if not self.stop_at_standstill or not self.torque_Nm or min(self.torque_Nm) >= 0:
            return ()
        return (Event("standstill", Standstill(self.stop_speed_mps), terminal=True, direction=-1.0),)

    @classmethod
    def from_series(cls, time_s, steer_deg, torques=None, initial_speed_mps=10.0, step_s=None,
                    stop_at_standstill=False):
        """Resample measured inputs (``torques`` shape (4, n) or None) to a uniform step (default the
        median sample step)."""
        t = np.asarray(time_s, float) - float(time_s[0])
        step = float(np.median(np.diff(t))) if step_s is None else float(step_s)
        grid = np.arange(0.0, t[-1] + 0.5 * step, step)
        grid = grid[grid <= t[-1] + 1e-9]
        steer = np.deg2rad(np.interp(grid, t, steer_deg))
        flat = ()
        if torques is not None:
            flat = tuple(np.concatenate([np.interp(grid, t, w) for w in np.asarray(torques, float)]).tolist())
        return cls(initial_speed_mps=float(initial_speed_mps), duration_s=float(t[-1]), step_s=step,
                   steer_rad=tuple(steer.tolist()), torque_Nm=flat, stop_at_standstill=bool(stop_at_standstill))

    def _record(self, values, channels) -> SampledInput:
        n = len(self.steer_rad)
        stride = max(256, 1 << (n - 1).bit_length())
        padded = np.zeros((channels, stride))
        padded[:, :n] = np.reshape(np.asarray(values, float), (channels, n))
        return SampledInput(float(self.step_s), float(n), float(stride), padded.ravel())

    steer_kernel: ClassVar = staticmethod(replay_steer_law)
    torque_kernel: ClassVar = staticmethod(replay_torque_law)

    @cached_property
    def _steer_record(self):
        return self._record(self.steer_rad, 1)

    @cached_property
    def _torque_record(self):
        return self._record(self.torque_Nm if self.torque_Nm else np.zeros(4 * len(self.steer_rad)), 4)

    def steer_params(self):
        return self._steer_record

    def torque_params(self):
        return self._torque_record

    def steer(self, t, state):
        return replay_steer_law(t, self.steer_params())

    def torques(self, t, state, wheels):
        """The four wheels' ``(drive, brake)``: one call of :func:`replay_torque_law` with the wheel
        index an array (the same elementwise operations as a call per wheel, so the same numbers)."""
        if np.ndim(t) == 0:
            drive, brake = replay_torque_law(t, _WHEEL_CHANNELS, state, self.torque_params())
            shape = (4,) + (1,) * (np.ndim(wheels.vx) - 1)
            return np.reshape(drive, shape), np.reshape(brake, shape)
        return replay_torque_law(np.reshape(t, -1), _WHEEL_CHANNELS[:, None], state, self.torque_params())


#: The torque record's channels of FL, FR, RL, RR (:meth:`ReplayInputs.torques`).
_WHEEL_CHANNELS = np.arange(4.0)


class TabulatedInputs:
    """A prepared :class:`ReplayInputs` whose steer and torques are computed once, at the times a
    fixed-grid replay will ask for (numpy engine, :mod:`vehsim.analysis.replay_grid`).

    The inputs of a replay depend on time only, and a grid replay asks for them at times it knows
    in advance: :func:`replay_steer_law` and :func:`replay_torque_law` run once on the array of
    those ``times`` (elementwise, the numbers a call at each time gives), and :meth:`steer` and
    :meth:`torques` look a time up (a Python float, or an array of them); any other time, or any
    other attribute, is the manoeuvre's own. A right-hand side with these inputs is the
    manoeuvre's; the grid replay checks that at a few times before using it.
    """

    def __init__(self, maneuver: "ReplayInputs", times):
        times = np.asarray(times, float).ravel()
        self.maneuver = maneuver
        self._index = {t: i for i, t in enumerate(times.tolist())}
        self._steer = np.asarray(replay_steer_law(times, maneuver.steer_params()), float)
        self._drive, self._brake = replay_torque_law(times, _WHEEL_CHANNELS[:, None], None, maneuver.torque_params())

    def __getattr__(self, name):
        maneuver = self.__dict__.get("maneuver")
        if maneuver is None:
            raise AttributeError(name)
        return getattr(maneuver, name)

    def _where(self, t):
        """The table's index of ``t`` (a list of them for an array), or None if a time is not in it."""
        if isinstance(t, float):
            return self._index.get(t)
        if isinstance(t, np.ndarray) and t.ndim == 1:
            found = [self._index.get(x) for x in t.tolist()]
            return None if None in found else found
        return None

    def steer(self, t, state):
        i = self._where(t)
        return self.maneuver.steer(t, state) if i is None else self._steer[i]

    def torques(self, t, state, wheels):
        i = self._where(t)
        if i is None:
            return self.maneuver.torques(t, state, wheels)
        if isinstance(i, list):
            return self._drive[:, i], self._brake[:, i]
        shape = (4,) + (1,) * (np.ndim(wheels.vx) - 1)
        return np.reshape(self._drive[:, i], shape), np.reshape(self._brake[:, i], shape)



def replay(test, tire, *, engine: str = "auto", rtol: float | None = None):
    """Simulate one vehicle test with ``tire`` on every wheel; a
    :class:`~vehsim.vehicle.SimulationResult` (``attrs["engine"]`` says which engine ran)."""
    from ..vehicle import simulate  # lazy: reading measurements does not load the simulator
    return simulate(test.maneuver, tire=tire, vehicle=test.vehicle, rtol=rtol, contributions=False, engine=engine)


def simulated_signals(test, result) -> dict:
    """Simulated compared signals of ``test`` on its measured time base (column -> array).

    Past the simulation's end (a terminal standstill or a failed run) the signals are 0.
    """
    t = test.time
    end = result.t[-1] if len(result.t) else -1.0
    out = {}
    for column in test.compared:
        series = np.interp(t, result.t, simulated_signal(result, column)) if len(result.t) else np.zeros_like(t)
        out[column] = np.where(t <= end + 1e-9, series, 0.0)
    return out


def replay_residuals(test, result) -> np.ndarray:
    """``(simulated - measured) / sensor noise`` of every compared signal, concatenated in
    ``test.compared`` order (length ``len(test.compared) * len(test)``)."""
    sim = simulated_signals(test, result)
    return np.concatenate([(sim[c] - test.data[c]) / test.noise[c] for c in test.compared])
