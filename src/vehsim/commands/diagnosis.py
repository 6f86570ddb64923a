"""``vehsim fit | residuals | diagnose | ladder``: compare a tire model with rig measurements.

See ``docs/diagnosis.md`` for the data format and a walkthrough.
"""

from __future__ import annotations

import argparse
import json
import sys
from importlib.resources import files
from pathlib import Path

import numpy as np

from ..analysis.identifiability import plot_cost_contour
from ..analysis.reduction import DEFAULT_MAX_FIT_SAMPLES
from ..errors import UserError
from ..io.atomic import atomic_path
from ..options import Count, name_list
from .outputs import EFFECT_LIST, EFFECT_SPEC, INPUT_FILE, PARAMS_SOURCE
from .progress import show_progress

__all__ = ["register"]


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (set, tuple)):
        return list(obj)
    return str(obj)


def _print_json(payload):
    print(json.dumps(payload, indent=2, default=_json_default, allow_nan=False))


def _user_error(message):
    return UserError(message)


def _load(args):
    from ..measurements import MeasurementError, read_measurements  # lazy: `vehsim --help` imports every command module
    try:
        data = read_measurements(args.data, exclude_invalid=args.exclude_invalid,
                                 check_angle_unit=not args.no_angle_check, convention=args.convention,
                                 check_convention=not args.no_convention_check,
                                 keep_duplicates=args.keep_duplicates)
    except MeasurementError as exc:
        raise _user_error(str(exc)) from None
    for condition in args.where or []:
        column, sep, value = condition.partition("=")
        if not sep:
            raise _user_error(f"--where needs COLUMN=VALUE, got {condition!r}")
        try:
            data = data.select(**{column.strip(): value.strip()})
        except MeasurementError as exc:
            raise _user_error(f"--where {condition}: {exc}") from None
    tires = sorted(set(data["tire"].tolist()))
    if len(tires) > 1:
        raise _user_error(f"the data hold {len(tires)} tire types {tires}; parameters are fitted per tire: "
                          f"select one with --where tire={tires[0]}")
    return data


def _params(text):
    """``--params``: a JSON object ``{"effect.field": number}``, a JSON file, or a ``fit --json`` output."""
    if not text:
        return None
    path = Path(text)
    try:
        values = json.loads(path.read_text() if path.is_file() else text)
    except json.JSONDecodeError as exc:
        raise _user_error(f"--params must be a JSON object or a JSON file, e.g. "
                          f"'{{\"rubber_snow.mu_kinetic\": 0.3}}': {exc}") from None
    if isinstance(values, dict) and "params" in values:      # a `vehsim fit --json` output
        values = {k: (v["value"] if isinstance(v, dict) else v) for k, v in values["params"].items()}
    if not isinstance(values, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                               for v in values.values()):
        raise _user_error("--params must be a JSON object of numbers {\"effect.field\": value}")
    return {str(k): float(v) for k, v in values.items()}


def _common(p, model_flag="--model", default="double"):
    p.add_argument("data", metavar="DATA", type=INPUT_FILE, help="measurements, .csv or .h5 (format: docs/diagnosis.md)")
    p.add_argument(model_flag, default=default, dest="model",
                   help=f"tire model: single, double, multi, asphalt (default {default})")
    p.add_argument("--params", type=PARAMS_SOURCE, help="base parameter values, JSON object or file ('effect.field': value)")
    p.add_argument("--effect", action="append", default=[], metavar="FILE.py:NAME", type=EFFECT_SPEC,
                   help="a user effect (FILE.py:NAME or module:NAME); repeatable")
    p.add_argument("--where", action="append", metavar="COLUMN=VALUE",
                   help="use only rows with COLUMN == VALUE (e.g. tire=nordic); repeatable")
    p.add_argument("--exclude-invalid", action="store_true",
                   help="exclude rows with invalid values (listed in the report) instead of stopping")
    p.add_argument("--no-angle-check", action="store_true",
                   help="accept lateral tests whose slip angles all lie within +-0.6 deg")
    _convention_options(p)
    p.add_argument("--keep-duplicates", action="store_true",
                   help="keep exact duplicate rows (by default they are dropped and reported: they shrink the "
                        "standard errors by sqrt(2))")
    p.add_argument("--loss", default="linear", choices=("linear", "soft_l1", "huber", "cauchy", "arctan"),
                   help="least-squares loss; soft_l1/huber are robust to outliers (default linear)")
    p.add_argument("--starts", type=Count(1), default=3, help="starting points per fit (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of random starts and folds")
    p.add_argument("--json", action="store_true", help="print a JSON report")


def _convention_options(p):
    from ..measurements.conventions import CONVENTION_NAMES  # lazy: `vehsim --help` imports every command module
    p.add_argument("--convention", default="vehsim", choices=CONVENTION_NAMES,
                   help="sign convention of the file, converted to vehsim's (docs/conventions.md; default vehsim, "
                        "the documented format)")
    p.add_argument("--no-convention-check", action="store_true",
                   help="do not stop on data that look mirrored or in other units (genuinely odd data only)")


def _large_file_options(p):
    """``--max-samples`` and ``--quiet`` (fit, residuals, diagnose, ladder; docs/diagnosis.md section 9)."""
    p.add_argument("--max-samples", type=int, default=DEFAULT_MAX_FIT_SAMPLES, metavar="N",
                   help="above N rows, fit on a stratified subsample of about N samples (every sweep, spread "
                        "along slip) and compute errors on all rows; 0 = fit on all rows "
                        f"(default {DEFAULT_MAX_FIT_SAMPLES})")
    p.add_argument("--quiet", action="store_true", help="no progress bar (it is shown on stderr when stderr "
                                                        "is a terminal)")


def _check_max_samples(args):
    if args.max_samples < 0:
        raise _user_error(f"--max-samples must be >= 0 (0 = fit on all rows), got {args.max_samples}")
    return args.max_samples


def _show_progress(args) -> bool:
    """The progress bar rule of every command (:func:`vehsim.commands.progress.show_progress`)."""
    return show_progress(args)


def _run_fit(args):
    from tqdm import tqdm  # lazy: tqdm only for a progress bar

    from ..analysis.fit import fit_model  # lazy: `vehsim --help` imports every command module
    from ..analysis.residuals import plot_fit  # lazy: `vehsim --help` imports every command module
    max_samples = _check_max_samples(args)
    data = _load(args)
    with tqdm(total=max(args.starts, 1), desc="fit", unit="start", file=sys.stderr, leave=False,
              disable=not _show_progress(args)) as bar:
        fit = fit_model(data, args.model, effects=args.effect, starts=args.starts, loss=args.loss, seed=args.seed,
                        x0=_params(args.params), max_samples=max_samples, progress=bar.update)
    if args.plot:
        plot_fit(data, fit.predicted, args.plot, title=f"{fit.model} fitted to {Path(args.data).name} "
                 f"(RMSE {fit.rmse_N:.0f} N)", label=f"{fit.model} fit")
    if args.json:
        _print_json({"data": data.report.to_dict(), **fit.to_dict(), "plot": args.plot})
        return 0
    print(data.report)
    print(f"model {fit.model}: RMSE {fit.rmse_N:.1f} N over {fit.n} samples ({fit.loss} loss, {fit.starts} starts)")
    _print_reduction(fit.reduction)
    for k, v in fit.params.items():
        se = fit.stderr.get(k)
        note = " (at bound)" if k in fit.at_bound else ""
        print(f"  {k:<40} {v:12.5g} +- {se:.2g}{note}" if se is not None else
              f"  {k:<40} {v:12.5g}    (not determined by the data){note}")
    for k in fit.unidentified:
        print(f"  {k:<40} {fit.fixed[k]:12.5g}    held: no effect on these data")
    for k, v in fit.held_no_bounds.items():
        print(f"  {k:<40} {v:12.5g}    held: its effect declares no fit_bounds")
    _print_identifiability(fit.identifiability)
    if args.plot_identifiability:
        try:
            plot_cost_contour(fit, args.plot_identifiability)
        except ValueError as exc:
            raise _user_error(f"--plot-identifiability: {exc}") from None
    for figure in (args.plot, args.plot_identifiability):
        if figure:
            print(f"figure: {figure}")
    return 0


def _print_identifiability(report, heading="identifiability:", indent=""):
    """The plain-word lines of a fit's identifiability report (vehsim.analysis.identifiability)."""
    if not report:
        return
    print(f"{indent}{heading}")
    for line in report["text"]:
        print(f"{indent}  {line}")


def _print_reduction(reduction):
    if reduction:
        print(f"reduction: {reduction['method']}, fitted on {reduction['fit_samples']} of {reduction['rows']} rows "
              "(every sweep, spread along slip; --max-samples 0 fits all); errors on all rows")


def _run_residuals(args):
    # lazy: `vehsim --help` imports every command module
    from ..analysis.candidates import add_candidates, model_builder
    # lazy: `vehsim --help` imports every command module
    from ..analysis.fit import FitProblem, _as_candidates, check_parameter_values, fit_model
    # lazy: `vehsim --help` imports every command module
    from ..analysis.residuals import plot_fit, plot_residuals, residual_regions, residual_structure
    max_samples = _check_max_samples(args)
    data = _load(args)
    params = _params(args.params)
    if args.no_fit:
        builder = model_builder(args.model)
        if args.effect:
            builder = add_candidates(builder, _as_candidates(args.effect))
        problem = FitProblem(data, builder)
        check_parameter_values(problem.table, params or {}, "--params")
        predicted = problem.predict(params or {})
        models, name = problem.models(params), problem.model_name
    else:
        fit = fit_model(data, args.model, effects=args.effect, starts=args.starts, loss=args.loss, seed=args.seed,
                        x0=params, max_samples=max_samples)
        predicted, models, name = fit.predicted, fit.models(), fit.model
    residual = data.measured_force - predicted
    regions = residual_regions(data, residual, models)
    structure = residual_structure(data, residual)
    figures = []
    if args.plot:
        stem = Path(args.plot)
        suffix = stem.suffix or ".png"
        base = stem.with_suffix("")
        figures = [plot_fit(data, predicted, f"{base}_overlay{suffix}", title=f"{name} vs {Path(args.data).name}",
                            label=name),
                   plot_residuals(data, residual, f"{base}_residuals{suffix}",
                                  title=f"residuals of {name} on {Path(args.data).name}")]
    if args.json:
        _print_json({"data": data.report.to_dict(), "model": name, "fitted": not args.no_fit,
                     "rmse_N": float(np.sqrt(np.mean(residual**2))), "regions": regions,
                     "structured_residual": structure, "figures": [str(f) for f in figures]})
        return 0
    print(data.report)
    print(f"residuals of {name} ({'fitted' if not args.no_fit else 'as given'}): measured - model [N]")
    print(f"  {'variable':<14} {'level':<28} {'n':>6} {'bias':>9} {'RMSE':>9}")
    for r in regions:
        bias = f"{r['bias_N']:>9.1f}" if r["bias_N"] is not None else f"{'-':>9}"
        print(f"  {r['variable']:<14} {r['level']:<28} {r['n']:>6d} {bias} {r['rmse_N']:>9.1f}")
    print(("structured: " if structure["structured"] else "") + structure["summary"])
    for f in figures:
        print(f"figure: {f}")
    return 0


def _run_diagnose(args):
    from ..analysis.diagnosis import diagnose  # lazy: `vehsim --help` imports every command module
    from ..analysis.residuals import plot_residual_change  # lazy: `vehsim --help` imports every command module
    max_samples = _check_max_samples(args)
    data = _load(args)
    params = _params(args.params)
    if args.fixed_base and not params:
        raise _user_error("--fixed-base needs --params with the base parameter values")
    result = diagnose(data, args.model, candidates=name_list("--candidates", args.candidates), effects=args.effect, base_params=params,
                      fit_base=not args.fixed_base, folds=args.folds, starts=args.starts, loss=args.loss,
                      seed=args.seed, max_samples=max_samples, progress=_show_progress(args),
                      discover=args.discover, effect_dir=args.effect_dir if args.discover else None,
                      data_name=Path(args.data).name)
    if args.plot:
        # where the model fails: the residual before and after the best candidate (or the discovered law),
        # with the noise band
        top = result.candidates[0]["effect"] if result.candidates and result.candidates[0]["significance"] != "no" \
            else None
        if result.discovered:
            top = result.discovered[0]["effect"]
        best = result.fits.get(top) if top else None
        plot_residual_change(
            data, result.base_fit.residual, None if best is None else best.residual, result.noise_floor_N, args.plot,
            title=f"{Path(args.data).name}: measured - model (noise floor {result.noise_floor_N:.0f} N)",
            before_label=f"{result.base} (RMSE {result.base_fit.rmse_N:.0f} N)",
            after_label=None if best is None else f"{best.model} (RMSE {best.rmse_N:.0f} N)")
    if args.json:
        _print_json({"data": data.report.to_dict(), **result.to_dict(), "plot": args.plot})
        return 0
    print(data.report)
    print(f"base {result.base}: RMSE {result.base_fit.rmse_N:.1f} N, CV RMSE {result.base_cv_rmse_N:.1f} N "
          f"({result.n_folds} folds by {result.cv_grouping}, {result.n_sweeps} sweeps); noise floor "
          f"{result.noise_floor_N:.1f} N")
    _print_reduction(result.reduction)
    _print_identifiability(result.base_fit.identifiability, heading="base identifiability:", indent="  ")
    print(f"  {'candidate':<30} {'RMSE':>8} {'CV RMSE':>8} {'gain':>7} {'F-test p':>9} {'t':>6}  verdict")
    for c in result.candidates:
        verdict = ("explains" if c["explains"] else "n.s." if c["significance"] == "no" else
                   "implausible" if c["plausibility"] == "no" else
                   "borderline" if "borderline" in (c["significance"], c["explanation"], c["plausibility"]) else
                   "partial")
        label = f"{c['replaces']}->{c['effect']}" if c.get("replaces") else c["effect"]
        p_text = f"{c['f_test_p']:>9.2g}" if c["f_test_p"] is not None else f"{'not nested':>9}"
        print(f"  {label:<30} {c['rmse_N']:>8.1f} {c['cv_rmse_N']:>8.1f} {100 * c['cv_improvement']:>6.1f}% "
              f"{p_text} {c['cv_block_t']:>6.1f}  {verdict}")
    for s in result.skipped:
        print(f"  {s['effect']:<30} skipped: {s['reason']}")
    print(result.verdict)
    for b in result.borderline:
        print(f"  borderline{' (' + b['effect'] + ')' if b['effect'] else ''}: {b['text']}; to settle: {b['settle']}")
    print(f"missing_effect: {result.missing_effect}")
    if args.discover:
        _print_discovery(result)
    return 0


def _print_discovery(result):
    """The ``--discover`` part of the diagnose report: the screen, the finalists and the laws written."""
    d = result.discovery
    if d is None:
        print(f"discover: not run, a candidate explains the residual ({result.missing_effect})")
        return
    passed = sum(1 for s in d.screened if s["passes_screen"])
    print(f"discover: {d.laws_tried} laws tried, {passed} pass the screen; not varied by the data: "
          f"{', '.join(d.not_varied) or 'none'} ({d.seconds['total']:.1f} s)")
    for c in d.finalists:
        verdict = ("explains" if c["explains"] else "n.s." if c["significance"] == "no" else
                   "implausible" if c["plausibility"] == "no" else
                   "borderline" if "borderline" in (c["significance"], c["explanation"], c["plausibility"]) else
                   "partial")
        print(f"  {c['effect']:<44} CV {c['cv_rmse_N']:>8.1f} N  t {c['cv_block_t']:>6.1f}  {verdict}")
    print(d.verdict)
    for row in result.discovered:
        print(f"  law: {row['law']}")
        if row["effect_file"]:
            print(f"    written: {row['effect_file']}; use it: --effect {row['effect_file']}:{row['effect_class']}")


def _run_ladder(args):
    from ..analysis.ladder import ladder, plot_ladder  # lazy: `vehsim --help` imports every command module
    max_samples = _check_max_samples(args)
    data = _load(args)
    result = ladder(data, args.model, add=name_list("--add", args.add, "snow_snow,FILE.py:NAME"), effects=args.effect, folds=args.folds, starts=args.starts,
                    loss=args.loss, seed=args.seed, max_samples=max_samples, progress=_show_progress(args))
    if args.plot:
        plot_ladder(result, args.plot, title=f"error ladder on {Path(args.data).name}")
    if args.json:
        _print_json({"data": data.report.to_dict(), **result.to_dict(), "plot": args.plot})
        return 0
    print(data.report)
    _print_reduction(result.reduction)
    print(result.table())
    if args.plot:
        print(f"figure: {args.plot}")
    return 0


def _run_compare_measured(args):
    # lazy: `vehsim --help` imports every command module
    from ..analysis.candidates import Condition, load_user_effect, unknown_replacement
    from ..measurements import MeasurementError  # lazy: `vehsim --help` imports every command module
    # lazy: `vehsim --help` imports every command module
    from ..measurements.vehicle import compare_vehicle, plot_vehicle_comparison, read_vehicle_measurements
    from ..tires import make_tire  # lazy: `vehsim --help` imports every command module
    try:
        data = read_vehicle_measurements(args.data, exclude_invalid=args.exclude_invalid, convention=args.convention,
                                         check_convention=not args.no_convention_check)
    except MeasurementError as exc:
        raise _user_error(str(exc)) from None
    tires = {name: make_tire(name) for name in name_list("--models", args.models, "single,double")}
    for spec in args.effect:
        candidate = load_user_effect(spec)
        effect = candidate.effect(Condition())
        if candidate.replaces is not None and not any(candidate.replaces in t.effect_names for t in tires.values()):
            raise _user_error(unknown_replacement(candidate, sorted({n for t in tires.values() for n in t.effect_names}),
                                                  args.models))
        for name in list(tires):
            if candidate.replaces is not None and candidate.replaces not in tires[name].effect_names:
                continue            # e.g. a law replacing snow_snow has no place in the single model
            tire = tires[name].with_effect(effect)
            tires[tire.name] = tire
    result = compare_vehicle(data, tires)
    if args.plot:
        plot_vehicle_comparison(data, result, args.plot, title=f"{Path(args.data).name}: measured vs simulated")
    if args.json:
        _print_json({"source": str(args.data), "excluded": data.excluded, "conversions": list(data.conversions),
                     **result.to_dict(), "plot": args.plot})
        return 0
    print(f"{args.data}: {len(data)} samples; compared {', '.join(result.compared)} (RMSE per signal); "
          f"scored {', '.join(result.scored) or 'none'}"
          + (" (the others are sensor noise only)" if len(result.scored) < len(result.compared) else ""))
    for conversion in data.conversions:
        print(f"  converted: {conversion}")
    width = max(len(n) for n in result.ranking) + 2
    for name in result.ranking:
        m = result.models[name]
        if not m["success"]:
            print(f"  {name:<{width}} simulation failed: {m['message']}")
            continue
        errors = ", ".join(f"{k} {v:.3g}" for k, v in m["rmse"].items())
        score = f"{m['score']:.3f}" if m["score"] is not None else "n/a"
        print(f"  {name:<{width}} score {score}   {errors}")
    return 0


def register(subparsers) -> None:
    """Add ``fit``, ``residuals``, ``diagnose``, ``ladder``, ``compare-measured`` and ``example-data``."""
    p = subparsers.add_parser("fit", help="fit a tire model's parameters to measurements",
                              description="Bounded least squares (several starts, robust loss available); "
                                          "each parameter with a standard error, the RMSE, a figure.")
    _common(p)
    _large_file_options(p)
    p.add_argument("--plot", metavar="FILE", help="write a data-vs-fit figure (png, pdf, svg)")
    p.add_argument("--plot-identifiability", metavar="FILE",
                   help="write the cost (delta chi-square) over the most correlated parameter pair")
    p.set_defaults(func=_run_fit, outputs={"plot": "figure", "plot_identifiability": "figure"})

    p = subparsers.add_parser("residuals", help="where a model fails: residuals by region and their structure",
                              description="Residuals (measured - model) by regime, direction, load, speed, snow "
                                          "and extra columns, and the variables along which they are structured.")
    _common(p, default="single")
    _large_file_options(p)
    p.add_argument("--no-fit", action="store_true", help="use the model as given (with --params), do not fit")
    p.add_argument("--plot", metavar="FILE",
                   help="figure stem: writes FILE_overlay.png (data and model) and FILE_residuals.png")
    p.set_defaults(func=_run_residuals, outputs={"plot": "figure-stem"})

    p = subparsers.add_parser("diagnose", help="find the effect missing from a model",
                              description="Try candidate effects on the base model (joint refit), rank them by "
                                          "sweep cross-validation and BIC, name one only when significant.")
    _common(p, model_flag="--base")
    _large_file_options(p)
    p.add_argument("--candidates", help="comma-separated built-ins (default: snow_snow, snow_braking, "
                                        "bulldozing, digging, offset, rolling_resistance)")
    p.add_argument("--fixed-base", action="store_true", help="hold the --params base values, fit only the effects")
    p.add_argument("--folds", type=Count(2), default=5, help="cross-validation folds (default 5)")
    p.add_argument("--plot", metavar="FILE", help="figure of the residual (measured - model) against slip per load, "
                                                  "base and best candidate, with the noise band")
    p.add_argument("--discover", action="store_true",
                   help="when no candidate explains the residual, search sparse generalisations of the base laws "
                        "(docs/diagnosis.md, 'Discovering a law') and write each law found as an effect plug-in")
    p.add_argument("--effect-dir", default=".", metavar="DIR",
                   help="with --discover: folder for the written effect files discovered_<law>.py (default .)")
    p.set_defaults(func=_run_diagnose, outputs={"plot": "figure", "effect_dir": "dir"})

    p = subparsers.add_parser("ladder", help="add effects one at a time and show the error after each",
                              description="Add effects in the given order (--add) or greedily, refit, "
                                          "cross-validate, and show the error after each step.")
    _common(p, model_flag="--base", default="single")
    _large_file_options(p)
    p.add_argument("--add", type=EFFECT_LIST, help="comma-separated effects in order (built-ins or FILE.py:NAME); default greedy")
    p.add_argument("--folds", type=Count(2), default=5, help="cross-validation folds (default 5)")
    p.add_argument("--plot", metavar="FILE", help="write the ladder figure")
    p.set_defaults(func=_run_ladder, outputs={"plot": "figure"})

    p = subparsers.add_parser("compare-measured", help="a measured manoeuvre vs simulations of each tire model",
                              description="Replay the measured steer (time_s, speed_mps, steer_deg, ay_mps2, "
                                          "yaw_rate_radps) with each tire model and compare every measured signal.")
    p.add_argument("data", metavar="DATA", type=INPUT_FILE, help="vehicle time series, .csv or .h5 (docs/diagnosis.md)")
    p.add_argument("--models", default="single,double,multi", help="comma-separated tire models")
    p.add_argument("--effect", action="append", default=[], metavar="FILE.py:NAME", type=EFFECT_SPEC,
                   help="also simulate each model with this user effect added; repeatable")
    p.add_argument("--exclude-invalid", action="store_true", help="exclude invalid rows instead of stopping")
    _convention_options(p)
    p.add_argument("--plot", metavar="FILE", help="write the time-series figure")
    p.add_argument("--json", action="store_true", help="print a JSON report")
    p.set_defaults(func=_run_compare_measured, outputs={"plot": "figure"})

    p = subparsers.add_parser("example-data", help="copy the shipped synthetic measurements and example effect",
                              description="Copy the synthetic example measurements (with their truths) and "
                                          "my_effect.py, the user-effect example of docs/diagnosis.md, to a folder.")
    p.add_argument("--out", default="vehsim-examples", metavar="DIR", help="destination (default %(default)s)")
    p.add_argument("--force", action="store_true", help="overwrite files that differ from the shipped copies")
    p.set_defaults(func=_run_example_data, outputs={"out": "dir"})


#: Shipped example files (package data) copied by ``vehsim example-data``.
EXAMPLE_FILES = ("measurements/snow_braking_D7.csv", "measurements/viscous_shear_D7.csv",
                 "measurements/speed_friction_D7.csv", "measurements/multi_D7.csv", "measurements/README.md",
                 "measurements/vehicle_sine_steer_D7.csv", "measurements/vehicle_braking_D7.csv",
                 "measurements/vt_brake_25mm.csv", "measurements/vt_brake_10mm.csv",
                 "measurements/vt_coast_25mm.csv", "measurements/vt_sine_25mm.csv",
                 "examples/my_effect.py", "examples/speed_friction.py")


def _run_example_data(args):


    out = Path(args.out)
    data = files("vehsim") / "data"
    for name in EXAMPLE_FILES:
        target = out / Path(name).name
        shipped = (data / name).read_bytes()
        if target.exists() and target.read_bytes() != shipped and not args.force:
            print(f"kept {target}: it differs from the shipped copy (your edits?); --force overwrites it")
            continue
        with atomic_path(target) as tmp:
            tmp.write_bytes(shipped)
        print(f"wrote {target}")
    print(f"next: vehsim diagnose {out / 'viscous_shear_D7.csv'} --base double "
          f"--effect {out / 'my_effect.py'}:ViscousShear")
    print(f"      vehsim diagnose-vehicle {out}/vt_*.csv --base double   (vehicle tests, docs/vehicle-diagnosis.md)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    parser = argparse.ArgumentParser(prog="vehsim")
    register(parser.add_subparsers())
    a = parser.parse_args()
    sys.exit(a.func(a))
