"""What every manoeuvre is: inputs over time (or a controller), stop conditions, metrics.

A manoeuvre is a frozen dataclass (cheap, hashable, picklable) with

* ``steer(t, state)``: front road-wheel angle [rad] (scalar or batch, vectorised over ``t``);
* ``torques(t, state, wheels) -> (drive, brake)``: wheel torques [N m], arrays of shape (4, ...)
  or scalars; ``brake`` >= 0 is the magnitude (it opposes the wheel's rotation);
* ``controller_states`` / ``controller_derivatives(t, state, wheels)``: the manoeuvre's own ODE
  states (e.g. a slip controller's integrators), integrated with the vehicle;
* ``events()``: ``solve_ivp`` events ``event(t, state) -> float`` (standstill is terminal);
* ``prepare(vehicle, road)``: a copy resolved for one car (targets, controller gains);
* ``metrics(result)``: ``{name: float}``;
* ``to_attrs()`` / :func:`maneuver_from_attrs`: plain attributes that rebuild it.

``state`` is a :class:`~vehsim.vehicle.two_track.State` (``vx, vy, yaw_rate, X, Y, heading,
omega, controller``), ``wheels`` a :class:`~vehsim.vehicle.two_track.WheelMotion`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ..kernels import law, where
from .controllers import speed_hold_torque

__all__ = ["Maneuver", "Event", "Standstill", "kmh", "steering_metrics", "check_positive", "SpeedHold",
           "NoParams", "SpeedHoldParams", "no_steer_law", "no_torque_law", "speed_hold_law",
           "StandstillParams", "standstill_law"]

law(speed_hold_torque)   # m (a_ff + k (v* - v)) R / 4, written once in controllers.py


class NoParams(NamedTuple):
    """The parameter record of an input law that has none."""

    none: float = 0.0


def no_steer_law(t, p):
    """Steer kernel of a manoeuvre that does not steer: 0 rad."""
    return 0.0 * t


def no_torque_law(t, wheel, state, p):
    """Torque kernel of a coasting manoeuvre: ``(drive, brake) = (0, 0)`` [N m]."""
    return 0.0, 0.0


class SpeedHoldParams(NamedTuple):
    """Parameters of :func:`speed_hold_law`."""

    hold: float                  # 1.0 holds the speed, 0.0 coasts
    target_speed_mps: float
    gain_per_s: float
    mass_kg: float
    radius_m: float


def speed_hold_law(t, wheel, state, p: SpeedHoldParams):
    """Torque kernel of :class:`SpeedHold`: the four-wheel share of ``m k (v* - v_x)``, no brake."""
    drive = speed_hold_torque(state, p.target_speed_mps, p.gain_per_s, p.mass_kg, p.radius_m, 0.0)
    return where(p.hold > 0, drive, 0.0 * drive), 0.0


def kmh(speed_kmh: float) -> float:
    """km/h -> m/s."""
    return speed_kmh / 3.6


def check_positive(owner, name, value, allow_zero=False):
    """Raise a ValueError naming ``owner.name`` unless ``value`` is a finite number > 0 (>= 0)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{owner}.{name} must be a number, got {value!r}")
    ok = np.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise ValueError(f"{owner}.{name} must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")


class Event:
    """A ``solve_ivp`` event on the named state: ``function(t, state) -> float``.

    Picklable (a class, not a closure) with the ``terminal`` and ``direction`` attributes
    ``solve_ivp`` reads.
    """

    def __init__(self, name, function, terminal=True, direction=0.0):
        self.name, self.function, self.terminal, self.direction = name, function, terminal, direction

    def __repr__(self):
        return f"Event({self.name!r}, terminal={self.terminal}, direction={self.direction})"


#: Longest run a manoeuvre accepts, in output samples (6,000 s at the usual 0.01 s): a result costs
#: about BYTES_PER_SAMPLE per sample (states, wheel quantities, effect contributions; measured: a
#: 1e5 s sine steer took 16.6 GB), so this bounds one result near 1 GB on a 24 GB machine.
MAX_OUTPUT_SAMPLES = 600_000
BYTES_PER_SAMPLE = 1700


class StandstillParams(NamedTuple):
    """Parameters of :func:`standstill_law`."""

    stop_speed_mps: float


def standstill_law(t, state, p: StandstillParams):
    """Event law of :class:`Standstill`: ``vx - stop_speed_mps`` [m/s], falling through zero as the car stops."""
    return state.vx - p.stop_speed_mps


class Standstill:
    """Event function ``vx - stop_speed_mps``: the car's forward speed falls to a threshold (picklable).

    An event function with a compiled form has a ``kernel(t, state, p)`` (a law) and its parameters
    ``record()``: the numpy path calls the kernel on arrays, the compiled loop's ``events`` on scalars.
    """

    kernel = staticmethod(standstill_law)

    def __init__(self, stop_speed_mps):
        self.stop_speed_mps = stop_speed_mps

    def record(self) -> StandstillParams:
        return StandstillParams(self.stop_speed_mps)

    def __call__(self, t, state):
        return standstill_law(t, state, self.record())


@dataclass(frozen=True)
class Maneuver:
    """Base of the built-in manoeuvres (see module docstring).

    Parameters
    ----------
    initial_speed_mps : float
        Speed at t = 0 [m/s], > 0.
    duration_s : float
        End time [s] (braking ends earlier, at standstill).
    """

    initial_speed_mps: float = kmh(50.0)
    duration_s: float = 10.0
    #: The vehicle this copy was prepared for (set by :meth:`prepare`; not a user parameter).
    _vehicle: object = dataclasses.field(default=None, repr=False, compare=False)

    name: ClassVar[str] = "maneuver"
    #: Every metric :meth:`metrics` can report (sweeps check ``[summary] metrics`` against it at load).
    metric_names: ClassVar[tuple[str, ...]] = ("peak_lateral_accel_mps2", "peak_yaw_rate_radps", "peak_sideslip_rad",
                                               "final_speed_mps", "final_lateral_position_m")
    kind: ClassVar[str] = "steering"
    #: Solver chosen from ``benchmarks/vehicle_solvers.py`` (see docs/vehicle.md).
    default_method: ClassVar[str] = "BDF"
    default_rtol: ClassVar[float] = 1e-4
    default_atol: ClassVar[float] = 1e-6
    #: Output sample spacing [s].
    output_step_s: ClassVar[float] = 0.01
    controller_states: ClassVar[tuple] = ()

    def __post_init__(self):
        owner = type(self).__name__
        if isinstance(self.initial_speed_mps, (int, float)) and self.initial_speed_mps == 0:
            raise ValueError(f"{owner}.initial_speed_mps must be > 0 m/s: a {self.kind} manoeuvre starts from "
                             "driving; got 0")
        check_positive(owner, "initial_speed_mps", self.initial_speed_mps)
        check_positive(owner, "duration_s", self.duration_s)
        samples = self.duration_s / self.output_step_s
        if samples > MAX_OUTPUT_SAMPLES:
            raise ValueError(
                f"{owner}.duration_s = {self.duration_s:g} s gives {samples:.3g} output samples at "
                f"{self.output_step_s:g} s (about {samples * BYTES_PER_SAMPLE / 1e9:.0f} GB); the limit is "
                f"{MAX_OUTPUT_SAMPLES:.0e} samples ({MAX_OUTPUT_SAMPLES * self.output_step_s:g} s): shorten the run")

    # -- inputs ------------------------------------------------------------------------------------
    def prepare(self, vehicle, road) -> "Maneuver":
        """A copy that knows ``vehicle`` (subclasses also resolve targets and controller gains)."""
        return dataclasses.replace(self, _vehicle=vehicle)

    #: Input laws ``steer_kernel(t, p)`` and ``torque_kernel(t, wheel, state, p) -> (drive, brake)``
    #: with their named parameters :meth:`steer_params`/:meth:`torque_params` (:mod:`vehsim.kernels`):
    #: the compiled engine runs them when the class's ``steer``/``torques`` are the ones defined next
    #: to them (so numpy and numba run one formula); a class that overrides ``steer`` or ``torques``
    #: without its own kernel stays on numpy. Controllers: ``controller_kernel`` (one state per
    #: wheel, next to ``controlled_torques``, the slip controller) or ``steer_controller_kernel(t,
    #: state, steer, p) -> (steer, d steer / dt)`` (one state, the steer angle, next to ``steer``
    #: and ``controller_derivatives``, the double-lane-change driver).
    steer_kernel: ClassVar = staticmethod(no_steer_law)
    torque_kernel: ClassVar = staticmethod(no_torque_law)

    def steer_params(self):
        return NoParams()

    def torque_params(self):
        return NoParams()

    def steer(self, t, state):
        return 0.0

    def torques(self, t, state, wheels):
        return 0.0, 0.0

    def initial_controller_state(self, vehicle) -> np.ndarray:
        return np.zeros(len(self.controller_states))

    def controller_derivatives(self, t, state, wheels):  # pragma: no cover - only with controller_states
        raise NotImplementedError

    def controlled_torques(self, t, state, wheels):
        """``(drive, brake, d(controller states)/dt)`` in one call (the model uses this when the
        manoeuvre has controller states, so a controller computes its law once per evaluation)."""
        drive, brake = self.torques(t, state, wheels)
        return drive, brake, self.controller_derivatives(t, state, wheels)

    def events(self) -> tuple:
        return ()

    def derived_fields(self) -> dict:
        """``{field: value}`` of the private fields :meth:`prepare` derives from other fields (cached
        arrays), rebuilt from this instance's fields. A batch of cars
        (:class:`vehsim.vehicle.batch.BatchManeuver`) stacks the other fields and asks the stacked
        instance for these."""
        return {}

    @property
    def max_step_s(self) -> float:
        """Largest solver step [s] (inf: none). A manoeuvre whose input starts after straight running
        (where the solver's steps grow to seconds) bounds it by the input's time scale, so that the
        solver cannot step over the input unseen (issue 10: a 0.6 s steer pulse was missed)."""
        return np.inf

    # -- outputs -----------------------------------------------------------------------------------
    def metrics(self, result) -> dict:
        return steering_metrics(result)

    def to_attrs(self) -> dict:
        """``{"name": ..., field: value}`` with only JSON-able values."""
        out = {"name": self.name}
        for f in dataclasses.fields(self):
            if f.name.startswith("_"):
                continue
            value = getattr(self, f.name)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out

    def replace(self, **changes) -> "Maneuver":
        return dataclasses.replace(self, **changes)


def steering_metrics(result) -> dict:
    """Peak lateral acceleration, yaw rate and side slip; final speed and lateral position."""
    s = result.signals
    if len(result.t) == 0:
        return {}
    vx = result.states["vx"]
    peak = getattr(s, "peak_abs", None)       # a batch car's lazy signals: evaluated near the peak only
    return {
        "peak_lateral_accel_mps2": peak("ay") if peak is not None else float(np.max(np.abs(s["ay"]))),
        "peak_yaw_rate_radps": float(np.max(np.abs(result.states["yaw_rate"]))),
        "peak_sideslip_rad": float(np.max(np.abs(s["sideslip"]))),    # vehicle.laws.sideslip_law
        "final_speed_mps": float(vx[-1]),
        "final_lateral_position_m": float(result.states["Y"][-1]),
    }


class SpeedHold:
    """Mixin: optional speed hold by drive torque (four wheels, equal share), for the manoeuvres
    that ISO runs at constant speed. ``hold_speed=False`` lets the car coast."""

    def _drive_torque(self, t, state, target_speed_mps=None, feedforward_accel=0.0):
        v = self._vehicle
        target = self.initial_speed_mps if target_speed_mps is None else target_speed_mps
        return speed_hold_torque(state, target, self.speed_gain_per_s, v.mass_kg, v.wheel_radius_m, feedforward_accel)

    torque_kernel: ClassVar = staticmethod(speed_hold_law)

    def torque_params(self) -> SpeedHoldParams:
        v = self._vehicle
        return SpeedHoldParams(1.0 if self.hold_speed else 0.0, self.initial_speed_mps, self.speed_gain_per_s,
                               v.mass_kg, v.wheel_radius_m)

    def torques(self, t, state, wheels):
        if not self.hold_speed:
            return 0.0, 0.0
        return self._drive_torque(t, state), 0.0
