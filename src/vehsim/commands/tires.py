"""Tire sub-commands: ``slip-curve``, ``contributions``, ``snow`` and ``curves``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..snow import SNOW_TYPES, get_snow
from ..tires.curves import DIRECTIONS, peak_contributions, slip_curve
from ..tires.models import MODELS, SNOW_MODELS, make_tire
from ..tires.params import DEFAULT_GEOMETRY, TIRE_TYPES
from ..options import Count
from ..plots import contributions_figure, slip_curves_figure
from ..tires.effects import Bulldozing
from ..tires.penetration import snow_braking_force, solve_penetration_depth
from .outputs import INPUT_FILE


def _add_tire_options(p, model_default="multi"):
    p.add_argument("--model", default=model_default, choices=list(MODELS), help="tire model (default %(default)s)")
    p.add_argument("--tire", default="nordic", choices=TIRE_TYPES, help="parameter set of Tables 5.1/5.2")
    _add_snow_options(p)
    p.add_argument("--speed", type=float, default=8.33, metavar="MPS",
                   help="wheel speed [m/s] (default 8.33 = 30 km/h, the BV12 test)")
    p.add_argument("--tir", default=None, metavar="FILE", type=INPUT_FILE, help=".tir file for --model magic_formula")


def _add_snow_options(p):
    p.add_argument("--snow", default="D7", choices=SNOW_TYPES, help="snow type (default D7, hard packed)")
    p.add_argument("--depth", type=float, default=0.025, metavar="M", help="snow depth [m] (default 0.025)")
    p.add_argument("--load", type=float, default=4000.0, metavar="N", help="wheel load Fz [N] (default 4000)")


def tire_from_args(args):
    """The tire of ``--model``, ``--tire``, ``--snow``, ``--depth`` and, for Magic Formula, ``--tir``."""
    tir = getattr(args, "tir", None)
    if tir is not None and args.model != "magic_formula":
        raise ValueError(f"--tir {tir} is a Magic Formula file: use it with --model magic_formula")
    options = {"tir_file": tir} if args.model == "magic_formula" else {}
    return make_tire(args.model, tire_set=args.tire, snow=args.snow, depth_m=args.depth, **options)



def _title(args, what):
    return (f"{what}: {args.tire} tire on {args.snow} snow, depth {args.depth * 1e3:.0f} mm, "
            f"Fz {args.load / 1e3:.1f} kN, {args.speed * 3.6:.0f} km/h")


def register(sub):
    p = sub.add_parser("slip-curve", help="force vs slip of one tire model, with each effect's contribution")
    _add_tire_options(p)
    p.add_argument("--direction", default="longitudinal", choices=DIRECTIONS)
    p.add_argument("--points", type=Count(3), default=201, help="samples along the curve (default 201)")
    p.add_argument("--max-slip-angle-deg", type=float, default=20.0, help="lateral range +- (default 20 deg)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="write the figure (PNG, PDF, SVG)")
    p.set_defaults(func=run_slip_curve, outputs={"plot": "figure"})

    p = sub.add_parser("contributions", help="peak force contribution of each effect (thesis Fig. 6.7-6.12)")
    _add_tire_options(p)
    p.add_argument("--json", action="store_true")
    p.add_argument("--plot", metavar="FILE", help="write the bar chart")
    p.set_defaults(func=run_contributions, outputs={"plot": "figure"})

    p = sub.add_parser("snow", help="snow properties, penetration depth and snow braking force")
    _add_snow_options(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run_snow)

    p = sub.add_parser("curves", help="slip curves of every tire model (figure + table)")
    p.add_argument("--tire", default="nordic", choices=TIRE_TYPES)
    _add_snow_options(p)
    p.add_argument("--speed", type=float, default=8.33, metavar="MPS")
    p.add_argument("--out", default="vehsim-out", metavar="DIR", help="output folder (default %(default)s)")
    p.set_defaults(func=run_curves, outputs={"out": "dir"})


def run_slip_curve(args):
    _check_positive(args)
    tire = tire_from_args(args)
    curve = slip_curve(tire, args.direction, args.load, args.speed, points=args.points,
                       max_slip_angle_rad=np.deg2rad(args.max_slip_angle_deg))
    if args.plot:
        slip_curves_figure([curve], _title(args, f"{args.model} {args.direction} slip curve"), path=args.plot)
    if args.json:
        print(json.dumps(curve.to_json()))
        return 0
    _print_curve_table([curve], every=max(1, args.points // 20))
    if args.plot:
        print(f"figure: {args.plot}")
    return 0


def _check_positive(args):
    if not args.load > 0:
        raise ValueError(f"--load must be > 0 N, got {args.load}")
    if not args.speed > 0:
        raise ValueError(f"--speed must be > 0 m/s, got {args.speed}")
    angle = getattr(args, "max_slip_angle_deg", None)
    if angle is not None and not 0 < angle < 90:
        raise ValueError(f"--max-slip-angle-deg must be in (0, 90) deg, got {angle:g} (the slip angle of "
                         "Eq. 4.4, arctan(vy/vx), stays below 90 deg)")


def _print_curve_table(curves, every=10):
    first = curves[0]
    slip_label = "slip" if first.direction == "longitudinal" else "alpha_deg"
    names = [c.model for c in curves]
    comp_names = list(first.components) if len(curves) == 1 and len(first.components) > 1 else []
    print(f"{slip_label:>10} " + " ".join(f"{n + '_' + first.force_key:>16}" for n in names)
          + "".join(f" {c:>14}" for c in comp_names))
    for i in range(0, len(first.slip), every):
        x = first.slip[i] if first.direction == "longitudinal" else np.rad2deg(first.slip[i])
        row = f"{x:10.3f} " + " ".join(f"{c.force_N[i]:16.1f}" for c in curves)
        row += "".join(f" {first.components[c][i]:14.1f}" for c in comp_names)
        print(row)


def run_contributions(args):
    _check_positive(args)
    tire = tire_from_args(args)
    contrib = peak_contributions(tire, args.load, args.speed)
    if args.plot:
        contributions_figure(contrib, _title(args, f"{args.model}: force at peak"), path=args.plot)
    if args.json:
        print(json.dumps({"model": args.model, "Fz_N": args.load, "cases": contrib}))
        return 0
    effects = list(contrib["braking"]["components"])
    print(f"{'case':<10} {'slip':>8} {'total_N':>9} " + " ".join(f"{e:>13}" for e in effects))
    for case, c in contrib.items():
        slip = c["slip"] if case != "steering" else np.rad2deg(c["slip"])
        print(f"{case:<10} {slip:8.3f} {c['total_N']:9.1f} " + " ".join(f"{c['components'][e]:13.1f}" for e in effects))
    print("(slip: slip ratio for braking/traction, slip angle in deg for steering)")
    return 0


def run_snow(args):

    if not args.load >= 0:
        raise ValueError(f"--load must be >= 0 N, got {args.load}")
    snow = get_snow(args.snow)
    h0 = solve_penetration_depth(args.load, snow, DEFAULT_GEOMETRY, args.depth)
    out = {
        "snow": snow.name,
        "depth_m": args.depth,
        "Fz_N": args.load,
        "c_Pa": snow.cohesion_Pa,
        "c_kgf_per_m2": snow.cohesion_Pa / 9.81,
        "phi_deg": float(np.rad2deg(snow.friction_angle_rad)),
        "density_kg_m3": snow.density_kg_m3,
        "penetration_depth_m": h0,
        "bottomed_out": bool(h0 >= args.depth and args.depth > 0),
        "snow_braking_force_N": float(snow_braking_force(h0, snow, DEFAULT_GEOMETRY)),
        "bulldozing_per_rad_N": float(Bulldozing(snow=snow, depth_m=args.depth).per_slip(args.load)),
    }
    if args.json:
        print(json.dumps(out))
    else:
        for key, value in out.items():
            print(f"{key:>24}: {value:.6g}" if isinstance(value, float) else f"{key:>24}: {value}")
    return 0


def run_curves(args):
    """Slip curves of every built-in tire model (the thesis's Fig. 6.2-6.6 overlays)."""

    args.load = float(args.load)
    _check_positive(args)
    out = Path(args.out)
    models = list(SNOW_MODELS) + ["asphalt", "magic_formula"]
    tires = [make_tire(m, tire_set=args.tire, snow=args.snow, depth_m=args.depth) for m in models]
    written = []
    for direction in DIRECTIONS:
        curves = [slip_curve(t, direction, args.load, args.speed) for t in tires]
        args.model = "all"
        path = out / f"slip_curves_{direction}.png"
        slip_curves_figure(curves, _title(args, f"{direction} slip curves"), path=path)
        written.append(path)
        print(f"\n{direction} force [N] ({args.tire}, {args.snow}, {args.depth * 1e3:.0f} mm, {args.load:.0f} N)")
        _print_curve_table(curves, every=10)
    for p in written:
        print(f"figure: {p}")
    return 0
