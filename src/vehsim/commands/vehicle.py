"""Vehicle sub-commands: one per manoeuvre (``sine-steer``, ``brake``, ``step-steer`` ...) and
``compare`` (every manoeuvre with every tire model)."""

from __future__ import annotations

import dataclasses
import json
import math
import sys

import numpy as np

from ..errors import UserError
from ..snow import SNOW_TYPES
from ..tires import MODELS, TIRE_TYPES
from ..options import name_list
from ..plots import save_figure
from .outputs import EFFECT_SPEC, INPUT_FILE
from .progress import show_progress
from .tires import tire_from_args

#: sub-command -> (manoeuvre name, help)
_MANEUVER_COMMANDS = {
    "sine-steer": ("sine-steer", "sine-wave steer at 50 km/h (thesis Sec. 6.4)"),
    "brake": ("brake", "straight-line braking to standstill (thesis Sec. 6.5)"),
    "step-steer": ("step-steer", "ISO 7401 step steer"),
    "swept-sine": ("swept-sine", "ISO 7401 swept-sine (frequency response) steer"),
    "sine-with-dwell": ("sine-with-dwell", "FMVSS 126 / ECE R13-H sine with dwell"),
    "double-lane-change": ("double-lane-change", "ISO 3888-2 double lane change with a path-following driver"),
    "steady-state-circle": ("steady-state-circle", "ISO 4138 steady-state circular driving (constant radius)"),
}


def _parse_value(text):
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _common_options(p):
    p.add_argument("--model", default="multi", choices=list(MODELS),
                   help="tire model (default %(default)s)")
    p.add_argument("--tire", default="nordic", choices=TIRE_TYPES, help="tire parameter set (Tables 5.1/5.2)")
    p.add_argument("--snow", default="D7", choices=SNOW_TYPES, help="snow type (default D7)")
    p.add_argument("--depth", type=float, default=0.025, metavar="M", help="snow depth [m] (default 0.025)")
    p.add_argument("--tir", metavar="FILE", type=INPUT_FILE, help=".tir file for --model magic_formula (default: the shipped one)")
    p.add_argument("--speed-kmh", type=float, default=None, help="initial speed [km/h] (manoeuvre default if omitted)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="end time [s]")
    p.add_argument("--vehicle", metavar="FILE", type=INPUT_FILE, help="vehicle parameters, TOML or JSON (fields of VehicleParams)")
    p.add_argument("--load-transfer", action="store_true", help="switch on quasi-static load transfer")
    p.add_argument("--method", default=None, choices=["RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA"],
                   help="solve_ivp method (default: per manoeuvre, see docs/vehicle.md)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="any manoeuvre parameter, e.g. --set amplitude_deg=2 (repeatable)")
    _effect_option(p)
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument("--h5", metavar="FILE", help="save the full result to HDF5 (re-runnable from its attributes)")
    p.add_argument("--plot", metavar="FILE", help="write a figure of the main time histories")


def _effect_option(p):
    p.add_argument("--effect", action="append", default=[], metavar="FILE.py:NAME", type=EFFECT_SPEC,
                   help="a user effect on every wheel (FILE.py:NAME or module:NAME, as diagnose --effect); one that "
                        "declares replaces= takes the place of that effect; repeatable")


def register(sub):
    for command, (name, text) in _MANEUVER_COMMANDS.items():
        p = sub.add_parser(command, help=text, description=text)
        _common_options(p)
        if name == "sine-steer":
            p.add_argument("--amplitude-deg", type=float, default=None, help="road-wheel amplitude [deg] (default 4)")
            p.add_argument("--frequency-hz", type=float, default=None, help="frequency [Hz] (default 1)")
        if name == "brake":
            p.add_argument("--mode", choices=["slip_control", "open_loop"], default=None,
                           help="slip controller (default) or fixed brake force")
            p.add_argument("--brake-force", type=float, default=None, metavar="N",
                           help="open-loop total brake force [N] (thesis 3000)")
            p.add_argument("--bias", type=float, default=None, help="front brake share (thesis 0.5)")
            p.add_argument("--target-slip", type=float, default=None,
                           help="braking slip the controller holds, e.g. -0.5 (thesis) or 0.5 (taken as braking); "
                                "default: near the tire's peak")
            p.add_argument("--thesis-road", action="store_true",
                           help="front wheels compress the snow, rear wheels run in the ruts (thesis Sec. 6.5)")
        p.set_defaults(func=run_maneuver, maneuver=name, outputs={"h5": "hdf5", "plot": "figure"})

    p = sub.add_parser("compare", help="every manoeuvre with every tire model: metrics table, HDF5, figures",
                       description="Run each manoeuvre with each tire model (thesis Sec. 6.4-6.5) and write "
                                   "results.h5, metrics.csv and overlay figures into --out.")
    p.add_argument("--maneuvers", default="sine-steer,brake", help="comma-separated (default %(default)s)")
    p.add_argument("--models", default="single,double,multi,asphalt", help="comma-separated (default %(default)s)")
    p.add_argument("--snow", default="D7", help="comma-separated snow types (default %(default)s)")
    p.add_argument("--depth", type=float, default=0.025, metavar="M", help="snow depth [m] (default 0.025)")
    p.add_argument("--tire", default="nordic", choices=TIRE_TYPES)
    p.add_argument("--vehicle", metavar="FILE", type=INPUT_FILE, help="vehicle parameters, TOML or JSON")
    p.add_argument("--out", default="vehsim-compare", metavar="DIR", help="output folder (default %(default)s)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _effect_option(p)
    p.add_argument("--json", action="store_true", help="print the metrics rows as JSON instead of the table")
    p.set_defaults(func=run_compare, outputs={"out": "dir"})

    p = sub.add_parser("linear", help="linear handling analysis (python-control): understeer, yaw gain, modes",
                       description="Single-track model linearised about straight running: cornering stiffness per "
                                   "axle from the tire at the static loads, understeer gradient, characteristic "
                                   "or critical speed, steady-state yaw gain, eigenvalues, transfer functions.")
    p.add_argument("--model", default="multi", choices=list(MODELS), help="tire model (default %(default)s)")
    p.add_argument("--tire", default="nordic", choices=TIRE_TYPES)
    p.add_argument("--snow", default="D7", choices=SNOW_TYPES)
    p.add_argument("--depth", type=float, default=0.025, metavar="M", help="snow depth [m] (default 0.025)")
    p.add_argument("--tir", metavar="FILE", type=INPUT_FILE, help=".tir file for --model magic_formula (default: the shipped one)")
    p.add_argument("--speed-kmh", type=float, default=50.0, help="speed [km/h] (default 50)")
    p.add_argument("--vehicle", metavar="FILE", type=INPUT_FILE, help="vehicle parameters, TOML or JSON")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run_linear)


def run_linear(args):
    """``vehsim linear``: :func:`vehsim.analysis.linear.analyze` at one speed."""
    from ..analysis.linear import analyze  # lazy: `vehsim --help` imports every command module

    if not args.speed_kmh > 0:
        raise UserError(f"--speed-kmh must be > 0 km/h (linearised about straight running), got {args.speed_kmh:g}")
    tire = tire_from_args(args)
    result = analyze(_vehicle(args), tire, args.speed_kmh / 3.6)
    summary = result.summary()
    summary["eigenvalues"] = [[e.real, e.imag] for e in summary["eigenvalues"]]
    summary.update(model=args.model, snow=args.snow, yaw_rate_tf=str(result.yaw_rate_tf).strip(),
                   lateral_accel_tf=str(result.lateral_accel_tf).strip())
    if args.json:   # JSON has no infinity: a speed that does not exist (neutral car) is null
        print(json.dumps({k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                          for k, v in summary.items()}, indent=2))
        return 0
    for key in ("cornering_stiffness_front_N_per_rad", "cornering_stiffness_rear_N_per_rad",
                "understeer_gradient_deg_per_g", "characteristic_speed_mps", "critical_speed_mps",
                "steady_state_yaw_gain_per_s"):
        print(f"{key:>38}: {summary[key]:.6g}")
    print(f"{'eigenvalues [1/s]':>38}: " + ", ".join(f"{re:.4g}{im:+.4g}j" for re, im in summary["eigenvalues"]))
    print(f"yaw rate / road-wheel steer:\n{summary['yaw_rate_tf']}")
    return 0


def _vehicle(args):
    from ..vehicle import VehicleParams, load_vehicle  # lazy: `vehsim --help` imports every command module
    v = load_vehicle(args.vehicle) if getattr(args, "vehicle", None) else VehicleParams()
    if getattr(args, "load_transfer", False):
        v = dataclasses.replace(v, load_transfer=True)
    return v


def _maneuver_kwargs(args):
    kwargs = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UserError(f"--set expects NAME=VALUE, got {item!r}")
        kwargs[key.strip()] = _parse_value(value.strip())
    if args.speed_kmh is not None:
        if not args.speed_kmh > 0:
            raise UserError(f"--speed-kmh must be > 0 km/h, got {args.speed_kmh:g}")
        kwargs["initial_speed_mps"] = args.speed_kmh / 3.6
    if args.duration is not None:
        kwargs["duration_s"] = args.duration
    for opt, field in (("amplitude_deg", "amplitude_deg"), ("frequency_hz", "frequency_hz"), ("mode", "mode"),
                       ("brake_force", "brake_force_N"), ("bias", "brake_bias_front")):
        value = getattr(args, opt, None)
        if value is not None:
            kwargs[field] = value
    target = getattr(args, "target_slip", None)
    if target is not None:
        kwargs["target_slip"] = -abs(target)
    return kwargs


def _jsonable(metrics):
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in metrics.items()}


def run_maneuver(args):
    from ..maneuvers import make_maneuver  # lazy: `vehsim --help` imports every command module
    from ..vehicle import simulate, thesis_braking_road  # lazy: `vehsim --help` imports every command module
    from ..compare import with_user_effects  # lazy: `vehsim --help` imports every command module

    maneuver = make_maneuver(args.maneuver, **_maneuver_kwargs(args))
    tire = with_user_effects(tire_from_args(args), args.effect, args.tire, args.snow, args.depth)
    road = thesis_braking_road(args.snow, args.depth) if getattr(args, "thesis_road", False) else None
    result = simulate(maneuver, tire=tire, vehicle=_vehicle(args), road=road, method=args.method)
    if args.h5:
        from ..io.results import save_results  # lazy: `vehsim --help` imports every command module
        save_results(args.h5, {f"{args.maneuver}/{args.model}": result})
    if args.plot:
        _plot_single(result, args)
    if args.json:
        print(json.dumps({"maneuver": args.maneuver, "model": args.model, "tire": tire.name, "snow": args.snow,
                          "engine": result.attrs.get("engine"), "success": result.success,
                          "message": result.message, **_jsonable(result.metrics)}, indent=2))
    else:
        print(f"{args.maneuver} with the {tire.name} tire on {args.snow} ({args.depth * 1e3:.0f} mm): "
              f"{'ok' if result.success else 'FAILED'}; {result.nfev} RHS evaluations, {result.wall_time_s:.2f} s "
              f"({result.attrs.get('engine', '?')} engine)")
        for k, v in result.metrics.items():
            print(f"  {k:36s} {v:.4g}")
        verdict = getattr(maneuver, "verdict", None)     # e.g. the double lane change: where it failed
        if callable(verdict):
            print(f"  {verdict(result.metrics)}")
        if not result.success:
            print(result.message, file=sys.stderr)
    return 0 if result.success else 1


def _plot_single(result, args):
    import matplotlib  # lazy: matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting

    if args.maneuver == "brake":
        panels = (("speed [km/h]", result.states["vx"] * 3.6), ("slip ratio [-]", result.wheels["slip_ratio"]),
                  ("brake torque [N m]", result.wheels["brake_torque"]))
    else:
        panels = (("steer [deg]", np.rad2deg(result.wheels["steer"][:, 0])),
                  ("lateral acceleration [m/s$^2$]", result.signals["ay"]),
                  ("yaw rate [deg/s]", np.rad2deg(result.states["yaw_rate"])))
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 7), sharex=True)
    for ax, (label, data) in zip(axes, panels):
        lines = ax.plot(result.t, data)
        if np.ndim(data) == 2:
            ax.legend(lines, ["FL", "FR", "RL", "RR"], fontsize=8, ncol=4)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{args.maneuver}: {args.model} tire on {args.snow}, {args.depth * 1e3:.0f} mm", fontsize=11)
    fig.tight_layout()
    save_figure(fig, args.plot, dpi=120, close=True)


def run_compare(args):
    # lazy: `vehsim --help` imports every command module
    from ..compare import format_table, run_comparison, write_outputs

    snow = name_list("--snow", args.snow, "D3,D7")
    unknown = [s for s in snow if s not in SNOW_TYPES]
    if unknown:
        raise UserError(f"unknown snow type(s) {unknown}; choose from {', '.join(SNOW_TYPES)}")
    comparison = run_comparison(name_list("--maneuvers", args.maneuvers, "sine-steer,brake"),
                                name_list("--models", args.models, "single,double"), snow, depth_m=args.depth,
                                tire_set=args.tire, vehicle=_vehicle(args), progress=show_progress(args),
                                effects=args.effect)
    paths = write_outputs(comparison, args.out, plots=not args.no_plots)
    if args.json:
        print(json.dumps([_jsonable(r) for r in comparison.rows()], indent=2))
    else:
        print(format_table(comparison), end="")
        if args.effect:
            print(f"every tire with the user effect(s) {', '.join(args.effect)}")
        print(f"wrote {', '.join(str(p) for p in paths.values())}")
    failed = [k for k, r in comparison.results.items() if not r.success]
    for k in failed:
        print(f"{'/'.join(k)}: {comparison.results[k].message}", file=sys.stderr)
    return 1 if failed else 0
