"""``vehsim fit-vehicle | diagnose-vehicle``: fit tire effects and find the missing one from vehicle tests.

See ``docs/vehicle-diagnosis.md`` for the file format and a walkthrough.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import UserError
from ..io.atomic import atomic_path
from ..options import Count, name_list
from .diagnosis import _convention_options, _json_default, _params as parse_params
from .outputs import EFFECT_SPEC, INPUT_FILE, PARAMS_SOURCE
from .progress import show_progress

__all__ = ["register"]


def _user_error(message):
    return UserError(message)


def _sets(args) -> dict:
    from ..measurements.vehicle_tests import parse_conditions  # lazy: `vehsim --help` imports every command module
    return parse_conditions(" ".join(args.set or []), "--set")


def _load_tests(args):
    """The runs, read and validated; their errors are reported by ``vehsim.cli.main``'s one handler."""
    from ..measurements.vehicle_tests import read_vehicle_test  # lazy: `vehsim --help` imports every command module
    overrides = _sets(args)
    if args.vehicle:
        if not Path(args.vehicle).is_file():
            raise _user_error(f"--vehicle {args.vehicle}: no such file; give the car's TOML or JSON file")
        overrides["vehicle"] = str(Path(args.vehicle).resolve())
    tests = []
    for path in args.runs:
        if not Path(path).is_file():
            raise _user_error(f"run {path} does not exist or is not a file; give vehicle test files (.csv, .h5)")
        tests.append(read_vehicle_test(path, overrides, exclude_invalid=args.exclude_invalid,
                                       convention=args.convention, check_convention=not args.no_convention_check))
    names = [t.name for t in tests]
    if len(set(names)) < len(names):
        raise _user_error(f"a run is given twice ({', '.join(sorted({n for n in names if names.count(n) > 1}))})")
    return tests


def _params(args):
    """``--params``, read as by the rig commands (:mod:`vehsim.commands.diagnosis`)."""
    return parse_params(args.params)


def _write_or_print(payload, out):
    text = json.dumps(payload, indent=2, default=_json_default, allow_nan=False)
    if out:
        with atomic_path(Path(out)) as tmp:
            Path(tmp).write_text(text + "\n")
    return text


def _clean(obj):
    """NaN/inf -> None, recursively (the report is strict JSON)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def _run_fit_vehicle(args):
    from ..analysis.vehicle_fit import fit_vehicle  # lazy: `vehsim --help` imports every command module
    tests = _load_tests(args)
    parameters = name_list("--parameters", args.parameters, "snow_braking.scale")
    result = fit_vehicle(tests, args.base, args.effect, candidates=_candidates(args) or (),
                         parameters=parameters, x0=_params(args), starts=args.starts)
    payload = _clean({"runs": [t.name for t in tests], **result.to_dict()})
    text = _write_or_print(payload, args.out)
    if args.json:
        print(text)
        return 0
    print(f"{result.model}: {len(tests)} runs, {result.n} samples; RMS residual {result.rmse:.3g} x sensor noise "
          f"({result.replays} replays, {result.seconds:.1f} s, engine {', '.join(result.engines)})")
    for k, v in result.params.items():
        se = result.stderr.get(k)
        print(f"  {k} = {v:.4g}" + (f" +- {se:.2g}" if se is not None else " (not determined)"))
    for k, why in result.held.items():
        print(f"  held {k}: {why}")
    for line in (result.identifiability or {}).get("text", []):
        print(f"  identifiability: {line}")
    return 0


def _candidates(args):
    return name_list("--candidates", args.candidates)


def _run_diagnose_vehicle(args):
    from ..analysis.vehicle_diagnosis import diagnose_vehicle  # lazy: `vehsim --help` imports every command module
    tests = _load_tests(args)
    result = diagnose_vehicle(tests, args.base, _candidates(args), args.effect, base_params=_params(args),
                              folds=args.folds, starts=args.starts, progress=show_progress(args))
    payload = _clean(result.to_dict())
    text = _write_or_print(payload, args.out)
    if args.json:
        print(text)
        return 0
    transfer = result.base_transfer_cv_rmse
    print(f"base {result.base}: RMS {result.base_fit.rmse:.3g}, CV {result.base_cv_rmse:.3g} x sensor noise "
          f"({result.n_runs} runs, {result.n_folds} folds of time blocks within the runs, {result.replays} replays, "
          f"{result.seconds:.0f} s)" + (f"; transfer to an unseen run (leave one run out) {transfer:.3g}"
                                         if transfer is not None else ""))
    for r in result.candidates:
        mark = ("*" if r["explains"] else " " if r["significance"] == "no" else
                "?" if "borderline" in (r["significance"], r["explanation"], r["plausibility"]) else "~")
        params = ", ".join(f"{k} = {v:.3g}" for k, v in r["params"].items())
        other = f"  transfer {r['transfer_cv_rmse']:.3g}" if r.get("transfer_cv_rmse") is not None else ""
        print(f" {mark} {r['effect']:<22} RMS {r['rmse']:.3g}  CV {r['cv_rmse']:.3g}{other}  {params}")
    for s in result.skipped:
        print(f"   skipped {s['effect']}: {s['reason']}")
    print(result.verdict)
    for b in result.borderline:
        print(f"  borderline{' (' + b['effect'] + ')' if b['effect'] else ''}: {b['text']}; to settle: {b['settle']}")
    return 0


def _common(p):
    p.add_argument("runs", nargs="+", metavar="RUN", type=INPUT_FILE, help="vehicle test files, .csv or .h5 (docs/vehicle-diagnosis.md)")
    p.add_argument("--base", default="double", help="base tire model: single, double, multi (default double)")
    p.add_argument("--vehicle", metavar="CAR.toml", type=INPUT_FILE, help="vehicle parameters, TOML or JSON (wins over the runs' "
                                                         "vehicle= header)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="a condition for every run: tire=, snow=, snow_depth_m=, brake_gain_*_Nm_per_bar=, "
                        "noise_<column>= (wins over the header line); repeatable")
    p.add_argument("--effect", action="append", default=[], metavar="FILE.py:NAME", type=EFFECT_SPEC,
                   help="a user effect (FILE.py:NAME or module:NAME); repeatable")
    p.add_argument("--candidates", help="comma-separated built-in effects")
    p.add_argument("--params", type=PARAMS_SOURCE, help="start values, JSON object or file ('effect.field': value)")
    p.add_argument("--starts", type=Count(1), default=2, help="starts per fit (default 2)")
    p.add_argument("--exclude-invalid", action="store_true", help="exclude rows with invalid values instead of stopping")
    _convention_options(p)
    p.add_argument("--out", metavar="FILE.json", help="also write the JSON report to this file")
    p.add_argument("--json", action="store_true", help="print a JSON report")


def register(subparsers):
    """Add ``fit-vehicle`` and ``diagnose-vehicle``."""
    p = subparsers.add_parser("fit-vehicle", help="fit tire effect parameters to vehicle tests by replaying them",
                              description="Replay every run (measured steer and wheel torques) and minimise the "
                                          "noise-weighted error of speed, ax, ay, yaw rate and wheel speeds over all "
                                          "runs at once; standard errors and an identifiability report.")
    _common(p)
    p.add_argument("--parameters", help="comma-separated parameters to fit (default: the effects' own and the base "
                                        "parameters the runs identify)")
    p.set_defaults(func=_run_fit_vehicle, outputs={"out": "json"})

    p = subparsers.add_parser("diagnose-vehicle", help="find the tire effect missing from a model, from vehicle tests",
                              description="Try candidate effects on the base model, cross-validate on time blocks "
                                          "held out within every run, name one only when significant.")
    _common(p)
    p.add_argument("--folds", type=Count(2), default=None,
                   help="cross-validation folds of time blocks within every run (default 5)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_run_diagnose_vehicle, outputs={"out": "json"})
