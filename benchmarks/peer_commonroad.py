"""The peer: CommonRoad vehicle models (PyPI ``commonroad-vehicle-models``, module ``vehiclemodels``).

Runs the benchmark manoeuvres with its multi-body model (``vehicle_dynamics_mb``: 29 states,
suspension, four wheel spins, Pacejka tires of ``parameters_tire``) and its single-track model
(``vehicle_dynamics_st``: 7 states, linear-in-slip axle forces with load transfer), on its
vehicle 2 (BMW 320i, ``parameters_vehicle2``), integrated with exactly the ``solve_ivp``
settings vehsim's manoeuvre uses (method, rtol, atol, output grid).

Inputs in the peer's convention: ``u = [steering-angle velocity, longitudinal acceleration]``.
The sine steer ``delta = A sin(2 pi f (t - t0))`` becomes ``u1 = A 2 pi f cos(2 pi f (t - t0))``
from ``t0`` (``delta`` is a state starting at 0); the open-loop brake force ``F_b`` becomes
``u2 = -F_b / m`` (the multi-body model turns it into a brake torque ``m R_w u2`` split by
``T_sb``, which is set to vehsim's front bias). The peer switches to a kinematic model below
0.1 m/s, so the stop event is at 0.1 m/s.

Install for the benchmark only: ``pip install -e .[bench]`` (``commonroad-vehicle-models``).
"""

from __future__ import annotations

import math
import time
import types

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["available", "run_peer", "PEER_MODELS", "ALL_PEER_MODELS"]

PEER_MODELS = ("mb", "st")
#: Every model run_peer accepts: also the single-track drift model (issue 19's yardstick).
ALL_PEER_MODELS = ("mb", "st", "std")
PEER_STOP_SPEED_MPS = 0.1


def available() -> bool:
    try:
        import vehiclemodels  # noqa: F401
    except ImportError:
        return False
    return True


def _plain(config):
    """OmegaConf DictConfig -> nested SimpleNamespace (attribute access ~100x cheaper)."""
    from omegaconf import DictConfig, OmegaConf
    if isinstance(config, DictConfig):
        config = OmegaConf.to_container(config, resolve=True)

    def convert(value):
        if isinstance(value, dict):
            return types.SimpleNamespace(**{k: convert(v) for k, v in value.items()})
        return value
    return convert(config)


def run_peer(model: str, maneuver, *, plain_parameters: bool = True, method=None, rtol=None, atol=None,
             output_step_s: float = 0.01) -> dict:
    """Integrate the peer's ``model`` ("mb" or "st") through a vehsim ``sine-steer`` or open-loop ``brake``.

    Parameters
    ----------
    model : {"mb", "st", "std"}
        ``std``: the single-track drift model (``vehicle_dynamics_std``: 9 states, Pacejka tires on
        two wheel spins), the yardstick of issue 19.
    maneuver : vehsim manoeuvre
        Its parameters (speed, amplitude, frequency, start, duration, brake force and bias) and
        its default solver settings are used.
    plain_parameters : bool
        Convert the peer's OmegaConf parameters to plain attributes first (True, the fair
        comparison) or use them as shipped.

    Returns
    -------
    dict
        ``wall_s``, ``nfev``, ``simulated_s``, ``success``, and ``peak_yaw_rate_radps`` or
        ``stopping_distance_m``.
    """
    from vehiclemodels.init_mb import init_mb
    from vehiclemodels.init_st import init_st
    from vehiclemodels.init_std import init_std
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb
    from vehiclemodels.vehicle_dynamics_st import vehicle_dynamics_st
    from vehiclemodels.vehicle_dynamics_std import vehicle_dynamics_std

    p = parameters_vehicle2()
    m = maneuver
    braking = m.name == "brake"
    if braking:
        if m.mode != "open_loop":
            raise ValueError("the peer comparison uses the open-loop brake (the peer has no slip controller)")
        p.T_sb = float(m.brake_bias_front)
    elif m.name != "sine-steer":
        raise ValueError(f"no peer version of manoeuvre {m.name!r}")
    if plain_parameters:
        p = _plain(p)
    v0 = float(m.initial_speed_mps)
    if model == "mb":
        x0 = np.array(init_mb([0.0, 0.0, 0.0, v0, 0.0, 0.0, 0.0], p), float)
        dynamics = vehicle_dynamics_mb
        yaw_index, speed_index = 5, 3
    elif model == "st":
        x0 = np.array(init_st([0.0, 0.0, 0.0, v0, 0.0, 0.0, 0.0]), float)
        dynamics = vehicle_dynamics_st
        yaw_index, speed_index = 5, 3
    elif model == "std":
        x0 = np.array(init_std([0.0, 0.0, 0.0, v0, 0.0, 0.0, 0.0], p), float)
        dynamics = vehicle_dynamics_std
        yaw_index, speed_index = 5, 3
    else:
        raise ValueError(f"model must be one of {ALL_PEER_MODELS}, got {model!r}")

    if braking:
        accel = -float(m.brake_force_N) / float(p.m)

        def inputs(t):
            return [0.0, accel if t >= m.brake_start_s else 0.0]
    else:
        A = math.radians(m.amplitude_deg)
        w = 2 * math.pi * m.frequency_hz
        end = math.inf if m.cycles is None else m.cycles / m.frequency_hz

        def inputs(t):
            tau = t - m.start_s
            return [A * w * math.cos(w * tau) if 0 <= tau <= end else 0.0, 0.0]

    count = [0]

    def rhs(t, x):
        count[0] += 1
        return dynamics(x, inputs(t), p)

    events = None
    if braking:
        def stop(t, x):
            return x[speed_index] - PEER_STOP_SPEED_MPS
        stop.terminal, stop.direction = True, -1.0
        events = [stop]
    t_eval = np.arange(0.0, m.duration_s + 0.5 * output_step_s, output_step_s)
    t_eval = t_eval[t_eval <= m.duration_s]
    start = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, m.duration_s), x0, method=method or m.default_method,
                    rtol=m.default_rtol if rtol is None else rtol, atol=m.default_atol if atol is None else atol,
                    t_eval=t_eval, events=events)
    wall = time.perf_counter() - start
    out = {"model": model, "wall_s": wall, "nfev": count[0], "success": bool(sol.success),
           "simulated_s": float(sol.t[-1]) if len(sol.t) else 0.0, "message": sol.message}
    if braking:
        X, Y = sol.y[0], sol.y[1]          # both models: global position first
        out["stopping_distance_m"] = float(np.sum(np.hypot(np.diff(X), np.diff(Y)))) if len(X) > 1 else float("nan")
        out["stopped"] = bool(events and len(sol.t_events[0]))
    else:
        out["peak_yaw_rate_radps"] = float(np.max(np.abs(sol.y[yaw_index])))
    return out
