"""Straight-line braking to standstill, thesis Sec. 6.5 (Fig. 6.15): open loop or slip controlled."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ..kernels import law, maximum, minimum, where
from ..vehicle.params import WHEELS
from .base import Event, Maneuver, Standstill, check_positive, kmh
from .controllers import peak_slip, slip_controller_gains, smooth_step

__all__ = ["StraightBraking", "braking_metrics", "MODES", "OpenLoopBrakeParams", "brake_onset_law",
           "open_loop_brake_law", "SlipControlParams", "slip_control_law", "slip_control_kernel"]


@law
def brake_onset_law(t, brake_start_s):
    """1 from the brake onset on, else 0."""
    return where(t >= brake_start_s, 1.0, 0.0)


class OpenLoopBrakeParams(NamedTuple):
    """Parameters of :func:`open_loop_brake_law`."""

    torque_Nm: np.ndarray        # per wheel FL, FR, RL, RR
    brake_start_s: float


def open_loop_brake_law(t, wheel, state, p: OpenLoopBrakeParams):
    """Torque kernel of the open-loop mode: ``(0, T_wheel)`` from ``brake_start_s`` on [N m]."""
    return 0.0, p.torque_Nm[wheel] * brake_onset_law(t, p.brake_start_s)


law(smooth_step)   # (1 + tanh x) / 2, written once in controllers.py


class SlipControlParams(NamedTuple):
    """Parameters of :func:`slip_control_law` and :func:`slip_control_kernel` (per wheel: arrays (4,))."""

    target_slip: np.ndarray
    feedforward_Nm: np.ndarray
    kp: float
    ki: float
    handover_speed_mps: float
    max_brake_torque_Nm: float
    wheel_inertia_kgm2: float
    wheel_radius_m: float
    brake_start_s: float


@law
def slip_control_law(slip_ratio, vx_wheel, integral, vx_body, target, feedforward, p):
    """The gain-scheduled PI slip controller with anti-windup and hand-over (docs/vehicle.md).

    Returns ``(brake torque, d integral / dt)`` before the brake onset is applied, for one wheel or
    arrays of wheels: ``T = on sat(T_ff + (I_w v / R)(k_p e + k_i int e)) + (1 - on) T_max``,
    ``d int e / dt = on (e + (sat - unsat) / (scale k_p))``.
    """
    v_sched = maximum(vx_wheel, p.handover_speed_mps)
    scale = p.wheel_inertia_kgm2 * v_sched / p.wheel_radius_m
    error = slip_ratio - target
    unsat = feedforward + scale * (p.kp * error + p.ki * integral)
    sat = minimum(maximum(unsat, 0.0), p.max_brake_torque_Nm)
    on = smooth_step((vx_body - p.handover_speed_mps) / (0.25 * p.handover_speed_mps))
    torque = on * sat + (1.0 - on) * p.max_brake_torque_Nm
    return torque, on * (error + (sat - unsat) / scale / p.kp)


def slip_control_kernel(t, wheel, state, slip_ratio, vx_wheel, integral, p: SlipControlParams):
    """Controller kernel of the slip-control mode: ``(drive, brake, d integral / dt)`` of one wheel."""
    torque, d_integral = slip_control_law(slip_ratio, vx_wheel, integral, state.vx, p.target_slip[wheel],
                                          p.feedforward_Nm[wheel], p)
    active = brake_onset_law(t, p.brake_start_s)
    return 0.0, torque * active, active * d_integral

#: Brake modes: a fixed brake force split by the bias (thesis 3000 N, 0.5), or a slip controller.
MODES = ("open_loop", "slip_control")


@dataclass(frozen=True)
class StraightBraking(Maneuver):
    """Brake from ``initial_speed_mps`` to standstill, steering straight.

    Parameters
    ----------
    initial_speed_mps : float
        Speed at brake onset [m/s] (50 km/h).
    duration_s : float
        Give-up time [s]; the run normally ends at standstill (terminal event).
    mode : {"slip_control", "open_loop"}
        ``open_loop``: brake torque ``R * brake_force_N * share`` per wheel, the share being
        ``bias/2`` front and ``(1 - bias)/2`` rear (thesis: 3000 N, bias 0.5). ``slip_control``:
        each wheel's torque from the PI slip controller of :mod:`.controllers`, limited to
        ``max_brake_torque_Nm``.
    brake_force_N : float
        Total brake force of the open-loop mode, at the tire radius [N].
    brake_bias_front : float
        Front share of the open-loop brake force, in [0, 1].
    target_slip : float or None
        Braking slip the controller holds, in (-1, 0) (Eq. 4.3 sign: braking is negative; the
        thesis held -0.5). None: :func:`~.controllers.peak_slip` of each wheel's tire (95 % of the
        peak force, ABS-like).
    max_brake_torque_Nm : float
        Brake torque limit per wheel [N m] (slip control; also the hold torque below the handover).
    brake_start_s : float
        Brake onset [s].
    handover_speed_mps : float
        Below this speed the controller blends into full braking to stop the car [m/s].
    stop_speed_mps : float
        Standstill threshold of the terminal event [m/s].
    stop_at_standstill : bool
        False keeps integrating to ``duration_s`` (to check that the car stays at rest).
    bandwidth_radps, damping : float
        Slip-loop closed-loop omega_n [rad/s] and zeta.
    """

    initial_speed_mps: float = kmh(50.0)
    duration_s: float = 30.0
    mode: str = "slip_control"
    brake_force_N: float = 3000.0
    brake_bias_front: float = 0.5
    target_slip: float | None = None
    max_brake_torque_Nm: float = 2500.0
    brake_start_s: float = 0.0
    handover_speed_mps: float = 1.5
    stop_speed_mps: float = 0.01
    stop_at_standstill: bool = True
    bandwidth_radps: float = 40.0
    damping: float = 0.9
    _target: tuple | None = dataclasses.field(default=None, repr=False)
    _feedforward_Nm: tuple | None = dataclasses.field(default=None, repr=False)
    _gains: tuple | None = dataclasses.field(default=None, repr=False)
    _arrays: dict | None = dataclasses.field(default=None, repr=False, compare=False)

    name: ClassVar[str] = "brake"
    #: Every metric :meth:`metrics` can report (sweeps check ``[summary] metrics`` against it at load).
    metric_names: ClassVar[tuple[str, ...]] = ("stopped", "stopping_time_s", "stopping_distance_m", "mean_deceleration_mps2",
                                               "mfdd_mps2", "peak_deceleration_mps2")
    kind: ClassVar[str] = "braking"
    default_method: ClassVar[str] = "LSODA"
    default_rtol: ClassVar[float] = 1e-5   # issue 10: every metric within 1 % of a converged run (benchmarks/accuracy.py)
    default_atol: ClassVar[float] = 1e-7

    def __post_init__(self):
        super().__post_init__()
        if self.mode not in MODES:
            raise ValueError(f"StraightBraking.mode must be one of {MODES}, got {self.mode!r}")
        check_positive("StraightBraking", "brake_force_N", self.brake_force_N, allow_zero=True)
        if not 0 <= self.brake_bias_front <= 1:
            raise ValueError(f"StraightBraking.brake_bias_front must be in [0, 1], got {self.brake_bias_front!r}")
        if self.target_slip is not None and not -1 < self.target_slip < 0:
            raise ValueError(f"StraightBraking.target_slip must be in (-1, 0) (braking slip is negative, Eq. 4.3; "
                             f"the thesis used -0.5), got {self.target_slip!r}")
        for name in ("max_brake_torque_Nm", "handover_speed_mps", "stop_speed_mps", "bandwidth_radps", "damping"):
            check_positive("StraightBraking", name, getattr(self, name))
        check_positive("StraightBraking", "brake_start_s", self.brake_start_s, allow_zero=True)

    @property
    def controller_states(self):
        return tuple(f"slip_integral_{w}" for w in WHEELS) if self.mode == "slip_control" else ()

    def prepare(self, vehicle, road):
        R = vehicle.wheel_radius_m
        changes = {"_vehicle": vehicle}
        if self.mode == "slip_control":
            tires = road.surfaces[0]
            loads = vehicle.static_wheel_loads_N
            v0 = self.initial_speed_mps
            target = [self.target_slip if self.target_slip is not None else peak_slip(tire, Fz, v0)
                      for tire, Fz in zip(tires, loads)]
            ff = [max(0.0, float(-R * tire.forces(s, 0.0, Fz, v0)[0])) for tire, s, Fz in zip(tires, target, loads)]
            ff = [min(f, self.max_brake_torque_Nm) for f in ff]
            changes.update(_target=tuple(target), _feedforward_Nm=tuple(ff),
                           _gains=slip_controller_gains(self.bandwidth_radps, self.damping))
        prepared = dataclasses.replace(self, **changes)
        return dataclasses.replace(prepared, **prepared.derived_fields())

    def derived_fields(self) -> dict:
        """``_arrays``: the per-wheel target slip and feed-forward torque shaped for (4,) and
        (4, n_batch) wheel arrays (a stacked batch: ``_target`` of shape (4, n_cars)), built once."""
        if self._target is None:
            return {"_arrays": None}
        target = np.asarray(self._target, float)
        ff = np.asarray(self._feedforward_Nm, float)
        return {"_arrays": {1: (target.reshape((4,) + target.shape[1:]), ff.reshape((4,) + ff.shape[1:])),
                            2: (target.reshape(4, -1), ff.reshape(4, -1))}}

    # -- inputs ------------------------------------------------------------------------------------
    def _active(self, t):
        return brake_onset_law(t, self.brake_start_s)

    torque_kernel: ClassVar = staticmethod(open_loop_brake_law)

    def torque_params(self) -> OpenLoopBrakeParams | None:
        """The open-loop kernel's parameters; None in ``slip_control`` mode, whose torques come from
        the controller kernel (:func:`slip_control_kernel`) instead."""
        if self.mode != "open_loop":
            return None
        return OpenLoopBrakeParams(np.asarray(self._open_loop_torque(), float), self.brake_start_s)

    def _open_loop_torque(self):
        """Brake torque per wheel [N m], shape (4,); (4, n_batch) when the brake force or bias are
        arrays over a batch of cars (:func:`vehsim.vehicle.batch.simulate_batch`)."""
        b = self.brake_bias_front
        share = np.array([b / 2, b / 2, (1 - b) / 2, (1 - b) / 2])
        force = self._vehicle.wheel_radius_m * np.asarray(self.brake_force_N, float)
        if share.ndim == 1 and force.ndim == 0:
            return force * share
        return np.reshape(share, (4, -1)) * force

    def _control(self, state, wheels):
        """(brake torque before the onset, d integral / dt before the onset), per wheel:
        :func:`slip_control_law` on the wheels' arrays."""
        target, ff = self._arrays[np.ndim(wheels.vx)]
        return slip_control_law(wheels.slip_ratio, wheels.vx, state.controller, state.vx, target, ff,
                                self.controller_params(numbers_only=False))

    #: The controller as a kernel (compiled engine): ``controller_kernel(t, wheel, state, slip_ratio,
    #: vx_wheel, integral, p) -> (drive, brake, d integral / dt)`` next to :meth:`controlled_torques`.
    controller_kernel: ClassVar = staticmethod(slip_control_kernel)

    def controller_params(self, numbers_only=True) -> SlipControlParams | None:
        """The slip controller's parameters; None in open-loop mode or for a batch (numbers_only)."""
        if self.mode != "slip_control" or self._gains is None:
            return None
        v = self._vehicle
        kp, ki = self._gains
        target, ff = (self._target, self._feedforward_Nm)
        if numbers_only:
            if np.ndim(self.brake_start_s) != 0 or np.shape(target) != (4,):
                return None
            target, ff = np.asarray(target, float), np.asarray(ff, float)
        return SlipControlParams(target, ff, kp, ki, self.handover_speed_mps, self.max_brake_torque_Nm,
                                 v.wheel_inertia_kgm2, v.wheel_radius_m, self.brake_start_s)

    def torques(self, t, state, wheels):
        active = self._active(t)
        if self.mode == "open_loop":
            torque = self._open_loop_torque()
            if torque.ndim == 1:
                torque = np.reshape(torque, (4,) + (1,) * (np.ndim(wheels.vx) - 1))
            return 0.0, torque * active
        torque, _ = self._control(state, wheels)
        return 0.0, torque * active

    def controlled_torques(self, t, state, wheels):
        torque, d_integral = self._control(state, wheels)
        active = self._active(t)
        return 0.0, torque * active, active * d_integral

    def controller_derivatives(self, t, state, wheels):
        return self._active(t) * self._control(state, wheels)[1]

    def events(self):
        if not self.stop_at_standstill:
            return ()
        return (Event("standstill", Standstill(self.stop_speed_mps), terminal=True, direction=-1.0),)

    def metrics(self, result):
        return braking_metrics(result, self.initial_speed_mps, self.brake_start_s, self.stop_speed_mps)


def braking_metrics(result, initial_speed_mps, brake_start_s=0.0, stop_speed_mps=None) -> dict:
    """Stopping distance and time from brake onset, mean and fully developed deceleration.

    ``mean_deceleration_mps2 = v0 / stopping_time``; ``mfdd_mps2`` is ECE R13-H's mean fully
    developed deceleration ``(v_b^2 - v_e^2) / (2 (s_e - s_b))`` between ``v_b = 0.8 v0`` and
    ``v_e = 0.1 v0``. The stop is the standstill event, or, when the run goes on past it
    (``stop_at_standstill=False``), the first crossing of ``stop_speed_mps`` in the trajectory.
    Without a standstill (duration too short) the stopping values are NaN and ``stopped`` is 0;
    :func:`~vehsim.vehicle.simulate` says so in the result's message.
    """
    t = result.t
    if len(t) < 2:
        return {}
    X, Y, vx = result.states["X"], result.states["Y"], result.states["vx"]
    path = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(X), np.diff(Y)))))
    start = np.searchsorted(t, brake_start_s)
    start = min(start, len(t) - 1)
    stopped = "standstill" in result.events and len(result.events["standstill"]) > 0
    if stopped:
        t_stop, s_stop = float(result.events["standstill"][0]), float(path[-1])
    elif stop_speed_mps is not None:
        below = np.flatnonzero((np.arange(len(t)) > start) & (vx <= stop_speed_mps))
        if below.size:      # the run went on past the stop: where the speed crossed the threshold
            i = int(below[0])
            w = (vx[i - 1] - stop_speed_mps) / max(vx[i - 1] - vx[i], 1e-12)
            t_stop = float(t[i - 1] + w * (t[i] - t[i - 1]))
            s_stop = float(path[i - 1] + w * (path[i] - path[i - 1]))
            stopped = True
    out = {"stopped": float(stopped)}
    if stopped:
        distance = s_stop - float(path[start])
        out["stopping_time_s"] = t_stop - float(t[start])
        out["stopping_distance_m"] = distance
        out["mean_deceleration_mps2"] = float(vx[start]) / out["stopping_time_s"]
    else:
        out["stopping_time_s"] = out["stopping_distance_m"] = out["mean_deceleration_mps2"] = float("nan")
    v0 = float(vx[start])
    vb, ve = 0.8 * v0, 0.1 * v0
    after = np.arange(len(t)) >= start
    ib = np.argmax(after & (vx <= vb))
    ie = np.argmax(after & (vx <= ve))
    if ie > ib > 0 and path[ie] > path[ib]:
        out["mfdd_mps2"] = float((vx[ib] ** 2 - vx[ie] ** 2) / (2 * (path[ie] - path[ib])))
    out["peak_deceleration_mps2"] = float(np.max(-result.signals["ax"][start:]))
    return out
