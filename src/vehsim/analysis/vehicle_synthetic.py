"""Synthetic vehicle tests with a hidden tire effect and a known truth (for tests, docs, examples).

:func:`make_vehicle_tests` replays braking (mild, hard, locked wheels), drive-off, coast-down, sine-
and step-steer inputs
(:class:`~vehsim.measurements.replay.ReplayInputs`) on the default car with a truth tire (the base
model plus a hidden effect, or the base alone for a control set), samples speed, ax, ay, yaw
rate and the four wheel speeds at 100 Hz, adds white sensor noise of the documented levels
(:data:`SENSOR_NOISE`) and writes each run as a vehicle test file with its ``# vehsim:``
condition line and its truth in the comments.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..measurements.replay import ReplayInputs
from ..measurements.vehicle_tests import write_vehicle_test
from ..vehicle import simulate
from .candidates import BUILTIN_CANDIDATES, Condition, model_builder

__all__ = ["make_vehicle_tests", "SENSOR_NOISE", "DEFAULT_RUNS", "HETEROGENEOUS_RUNS", "RUN_KINDS"]

#: Standard deviation of the white noise added to each signal (column units).
SENSOR_NOISE = {"speed_mps": 0.02, "steer_deg": 0.02, "ax_mps2": 0.05, "ay_mps2": 0.05, "yaw_rate_radps": 0.003,
                **{f"wheel_speed_{w}_radps": 0.05 for w in ("FL", "FR", "RL", "RR")}}

#: name -> (kind, snow depth [m], duration [s]); speeds 50 km/h.
DEFAULT_RUNS = {
    "brake_25mm": ("braking", 0.025, 3.0),
    "brake_10mm": ("braking", 0.010, 3.0),
    "coast_25mm": ("coast-down", 0.025, 3.0),
    "sine_25mm": ("sine-steer", 0.025, 3.0),
}


#: name -> (kind, snow depth [m], duration [s], initial speed [m/s]) of a set in which every run is
#: a different manoeuvre (issue 14): hard and mild braking with wheel torques, a stop with locked
#: wheels, a drive-off, two sine steers and a step steer, all on 25 mm of D7.
HETEROGENEOUS_RUNS = {
    "brake_mild": ("braking", 0.025, 3.0, 50 / 3.6),
    "brake_hard": ("hard-braking", 0.025, 2.5, 50 / 3.6),
    "brake_locked": ("locked-braking", 0.025, 2.5, 50 / 3.6),
    "drive_off": ("drive-off", 0.025, 3.0, 4.0),
    "sine_1hz": ("sine-steer", 0.025, 3.0, 50 / 3.6),
    "sine_2hz": ("sine-steer-2hz", 0.025, 2.5, 40 / 3.6),
    "step_steer": ("step-steer", 0.025, 2.5, 50 / 3.6),
}

#: Run kinds of :func:`make_vehicle_tests`.
RUN_KINDS = ("braking", "hard-braking", "locked-braking", "drive-off", "coast-down", "sine-steer", "sine-steer-2hz",
             "step-steer")


def _inputs(kind, duration_s, step_s):
    t = np.round(np.arange(0.0, duration_s + 0.5 * step_s, step_s), 10)
    steer = np.zeros_like(t)
    torque = None
    ramp = np.clip((t - 0.5) / 0.3, 0.0, 1.0)
    if kind == "braking":     # 260 / 170 N m per front / rear wheel (about 0.2 g), ramped in over 0.3 s at 0.5 s
        torque = np.array([-260.0 * ramp, -260.0 * ramp, -170.0 * ramp, -170.0 * ramp])
    elif kind == "hard-braking":   # 420 / 280 N m: near the friction limit of the snow, wheels slipping hard
        torque = np.array([-420.0 * ramp, -420.0 * ramp, -280.0 * ramp, -280.0 * ramp])
    elif kind == "locked-braking":  # 1500 / 1000 N m in 0.15 s: the wheels lock (brake >> friction torque)
        fast = np.clip((t - 0.5) / 0.15, 0.0, 1.0)
        torque = np.array([-1500.0 * fast, -1500.0 * fast, -1000.0 * fast, -1000.0 * fast])
    elif kind == "drive-off":     # front-wheel drive, 300 N m per front wheel
        torque = np.array([300.0 * ramp, 300.0 * ramp, 0.0 * ramp, 0.0 * ramp])
    elif kind == "sine-steer":   # 3 deg road-wheel angle, 1 Hz, from 0.5 s, coasting
        steer = np.where(t >= 0.5, 3.0 * np.sin(2 * np.pi * (t - 0.5)), 0.0)
    elif kind == "sine-steer-2hz":   # 2 deg, 2 Hz
        steer = np.where(t >= 0.5, 2.0 * np.sin(4 * np.pi * (t - 0.5)), 0.0)
    elif kind == "step-steer":   # 2 deg, ramped in over 0.1 s at 0.5 s
        steer = 2.0 * np.clip((t - 0.5) / 0.1, 0.0, 1.0)
    elif kind != "coast-down":
        raise ValueError(f"unknown run kind {kind!r}; one of {', '.join(RUN_KINDS)}")
    return t, steer, torque


def make_vehicle_tests(out_dir, hidden="snow_braking", hidden_params=None, *, base="double", tire_set="nordic",
                       snow="D7", runs=None, speed_mps=50 / 3.6, step_s=0.01, seed=0, prefix="", rtol=None,
                       atol=None) -> list[Path]:
    """Write synthetic vehicle tests; returns their paths.

    Parameters
    ----------
    out_dir : path
        Folder for the files (created).
    hidden : str or None
        Built-in candidate effect hidden in the truth (``None``: a control set, the base alone).
    hidden_params : mapping, optional
        The hidden effect's parameters (field -> value), e.g. ``{"scale": 4.0}``.
    base : str
        Base model of the truth.
    runs : mapping, optional
        ``name -> (kind, snow depth [m], duration [s])`` or ``(..., initial speed [m/s])``, default
        :data:`DEFAULT_RUNS` (:data:`HETEROGENEOUS_RUNS`: every run a different manoeuvre); kinds
        :data:`RUN_KINDS`.
    seed : int
        Noise seed.
    rtol, atol : float, optional
        Integration tolerances of the truth (default the replay's, rtol 1e-5). The shipped set is
        written at rtol 1e-8 (``scripts/make_example_data.py``), where the integrator's own error
        is far below the sensor noise and the same on every engine and integrator.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    paths = []
    for name, spec in (runs or DEFAULT_RUNS).items():
        kind, depth, duration = spec[:3]
        speed = float(spec[3]) if len(spec) > 3 else speed_mps
        cond = Condition(tire_set, snow, depth)
        truth = model_builder(base)(cond)
        if hidden is not None:
            effect = BUILTIN_CANDIDATES[hidden].effect(cond)
            truth = truth.with_effect(effect).with_parameters(
                {f"{hidden}.{k}": v for k, v in (hidden_params or {}).items()})
        t, steer, torque = _inputs(kind, duration, step_s)
        maneuver = ReplayInputs.from_series(t, steer, torque, initial_speed_mps=speed, step_s=step_s)
        result = simulate(maneuver, tire=truth, rtol=rtol, atol=atol, contributions=False)
        if not result.success:
            raise RuntimeError(f"synthetic run {name} failed: {result.message}")
        clean = {"speed_mps": result.signals["speed"], "steer_deg": np.rad2deg(result.wheels["steer"][:, 0]),
                 "ax_mps2": result.signals["ax"], "ay_mps2": result.signals["ay"],
                 "yaw_rate_radps": result.states["yaw_rate"],
                 **{f"wheel_speed_{w}_radps": result.states[f"omega_{w}"] for w in ("FL", "FR", "RL", "RR")}}
        columns = {"time_s": result.t}
        for k, v in clean.items():
            columns[k] = np.interp(t, result.t, v)[: result.t.size] + SENSOR_NOISE[k] * rng.standard_normal(result.t.size)
        if torque is not None:
            for w, series in zip(("FL", "FR", "RL", "RR"), torque):
                columns[f"torque_{w}_Nm"] = np.interp(result.t, t, series)
        truth_text = {"base": base, "hidden_effect": hidden, "hidden_params": dict(hidden_params or {}),
                      "run": kind, "snow_depth_m": depth, "speed_mps": speed, "sensor_noise": SENSOR_NOISE,
                      "seed": seed}
        comment = ("SYNTHETIC vehicle test generated by vehsim.analysis.vehicle_synthetic, not a measurement.\n"
                   f"truth: {json.dumps(truth_text)}")
        path = write_vehicle_test(out_dir / f"{prefix}{name}.csv", columns,
                                  {"tire": tire_set, "snow": snow, "snow_depth_m": depth}, comment=comment)
        paths.append(path)
    return paths
