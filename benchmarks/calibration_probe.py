"""The physics a stored calibration was made with, as numbers: :func:`probe` and :func:`compare`.

A calibration (``benchmarks/diagnosis_calibration.py``, ``benchmarks/vehicle_calibration.py``)
measures vehsim's verdicts on files made by independent physics; its result stays true only while
the physics and the rules the verdicts use stay the same. Its ``fingerprint`` (a hash of every
source file) changes on every edit and so cannot say whether the result is stale. The probe can:
both drivers write ``probe()`` into their JSON (key ``physics``), and
``tests/test_calibration_current.py`` recomputes it and fails, naming what moved, when the code's
physics no longer matches the physics the calibration was made with.

Unlike the generators of ``benchmarks/calibration/`` (which must not import vehsim; this module
sits beside them, not in that folder, for that reason), the probe reads vehsim. Everything is an
explicit evaluation at fixed inputs, no adaptive integration and no iterative solver (their step
control turns last-bit differences between machines into larger ones), so two machines give the
same numbers to rounding (~1e-15 of each entry's scale) and :func:`compare` reports only changes
above :data:`TOLERANCE` (1e-9 of the entry's scale).

What is probed
--------------
``tire_forces``
    ``Fx, Fy`` [N] (vehsim's tires have no aligning moment) at the :data:`TIRE_POINTS` (slip ratio
    -1 locked, -0.3, -0.05, 0, 0.05, 0.3, slip angles 0, +-2 .. 20 deg, loads 2/4/6 kN, speeds
    2/8.33/15 m/s), nordic tire on D7 (the only snow of both calibrations), 25 mm (the rig, and
    four of the five vehicle runs): the base models ``single``, ``double`` and ``multi``; each of
    ``multi``'s effects on its own (``multi.rubber_snow``, ``multi.snow_snow``,
    ``multi.snow_braking``, ``multi.bulldozing``, ``multi.digging``); and every built-in diagnosis
    candidate (``candidate.NAME`` for each of ``DEFAULT_CANDIDATES``: snow_snow, snow_braking,
    bulldozing, digging, offset, rolling_resistance, rubber_snow_load, snow_snow_load) as the
    diagnoses build it, with its own parameters moved to the middle of their plausible ranges
    (of the fit bounds, 30 % in, where none is declared), so that how a fitted parameter enters
    the force is probed too. At 10 mm (the vehicle's braking run): ``multi``,
    ``multi.snow_braking``, ``multi.bulldozing``, ``candidate.snow_braking`` and
    ``candidate.bulldozing`` (the effects that depend on the depth).
``vehicle_rhs``
    ``dy/dt`` of the two-track right-hand side (:meth:`vehsim.vehicle.TwoTrackSystem.evaluate`,
    the numpy engine, vehsim's default car as ``read_vehicle_test`` builds it, the inputs a replay
    of measured steer and torques gives) at the five :data:`VEHICLE_STATES` (free rolling, braking,
    cornering, a locked wheel set, a drive-off) for ``single``, ``double``, ``multi`` at 25 mm and
    ``multi`` at 10 mm: one entry per tire model and state derivative.
``constants``
    The rules' numbers, collected by name (:data:`CONSTANTS`, :data:`DEFAULTS_OF`):

    * ``vehsim.analysis.verdict``: MARGIN, TIE_RTOL, EXPLAIN_FACTOR, BIC_MARGIN,
      SIGN_FLIP_EXACT_MAX, BLOCK_TIE_RTOL, BLOCK_Z_CRIT, BLOCK_Z_FLOOR, PLAUSIBLE_Z,
      PLAUSIBLE_EDGE_BAND;
    * ``vehsim.analysis.noise``: MAX_LAGS; ``vehsim.analysis.fit``: EXACT_TR_MAX_SAMPLES, COST_RTOL,
      MAX_NFEV_PER_PARAM; ``vehsim.analysis.reduction``: DEFAULT_MAX_FIT_SAMPLES;
      ``vehsim.analysis.identifiability``: CORRELATION_LIMIT, CHI2_95, FLAT_SHARE;
    * ``vehsim.analysis.vehicle_fit``: DIFF_STEP, FIT_TOL, REFIT_TOL;
      ``vehsim.analysis.vehicle_diagnosis``: VEHICLE_NOISE_FACTOR, VEHICLE_DEFAULT_CANDIDATES;
    * ``vehsim.analysis.candidates``: DEFAULT_CANDIDATES;
      ``vehsim.measurements.vehicle_tests``: MIN_NOISE; ``vehsim.measurements.replay``: REPLAY_RTOL;
    * the keyword defaults (numbers, strings, booleans, None; not the report's wording nor
      ``progress``, :data:`_NOT_RULES`) of
      ``vehsim.analysis.diagnosis``: diagnose, sweep_folds, evaluate_model, sample_blocks,
      f_test_p; ``vehsim.analysis.vehicle_diagnosis``: diagnose_vehicle, time_block_folds,
      run_blocks; ``vehsim.analysis.verdict``: decide, judge; ``vehsim.analysis.residuals``:
      residual_structure; ``vehsim.analysis.noise``: oscillation_share,
      mirrored_oscillation_share; ``vehsim.analysis.reduction``: plan_reduction, block_length;
      ``vehsim.analysis.vehicle_fit``: screen_parameters, levenberg_marquardt, refit_chord,
      solve_vehicle; ``vehsim.analysis.fit``: fit_model, solve;
    * every candidate's ``fit_bounds`` and ``plausible_bounds``, and the fit parameters (value and
      bounds) of the bases ``single`` and ``double``, on the 25 mm condition.

``generator``
    The oracle's side (``benchmarks/calibration/``, which does not import vehsim): a calibration is
    stale just as well when the files it diagnoses would come out differently. The rig generator's
    forces (:class:`calibration.rig.Truth`: each base and each hidden effect at strength 1, both
    ensembles' pressure distributions) at the :data:`TIRE_POINTS`; the vehicle generator's tire
    (:class:`calibration.vehicle.Tire`: the bases, and each effect at strength 1, at 25 and 10 mm)
    at the :data:`GENERATOR_WHEELS` wheel states, and its two-track's derivatives
    (``calibration.vehicle._evaluate``) at the :data:`VEHICLE_STATES` for each run kind; and the
    generators' constants (effect scales, reference sizes, exponents, sweeps, loads, noise levels,
    the car).

Not probed: numbers written inside a function body and the compiled (numba) engine's right-hand
side (tested against the numpy one elsewhere).

Size and cost: ~3,000 numbers, ~50 KB of JSON, about 2 s (mostly the penetration tables of vehsim
and of the generators).
"""

from __future__ import annotations

import importlib
import inspect
import json
import math

import numpy as np

__all__ = ["PROBE_VERSION", "TOLERANCE", "SCALE_FLOOR", "TIRE_POINTS", "VEHICLE_STATES", "CONSTANTS", "DEFAULTS_OF",
           "GENERATOR_WHEELS", "probe", "compare", "probe_of_results", "tire_forces", "vehicle_rhs", "constants",
           "generator", "calibration_record"]

#: Changes whenever the probe's definition changes (its inputs or entries): a stored probe of
#: another version cannot be compared entry by entry, and its calibration has to be re-run.
PROBE_VERSION = 2           # 2: the generators' side (``generator``)
#: Largest change of an entry, relative to its scale, that is not reported: far above the rounding
#: between machines (~1e-15) and far below any physics change that could move a verdict.
TOLERANCE = 1e-9
#: Smallest scale of an entry (in its own unit, N or the derivative's): an entry that is zero
#: everywhere (a force component an effect does not have) is compared against this.
SCALE_FLOOR = 1e-3

TIRE_SET, SNOW = "nordic", "D7"
#: Snow depths of the calibrations [m]: the rig and four of the five vehicle runs, the braking run.
DEPTHS = (0.025, 0.010)
#: ``(slip ratio, slip angle [deg], Fz [N], vx [m/s])`` of the tire forces: pure slip from locked to
#: traction, pure slip angle small and large, combined slip, and the loads and speeds of both rigs.
TIRE_POINTS = (
    (-1.0, 0.0, 4000.0, 8.33), (-0.3, 0.0, 4000.0, 8.33), (-0.05, 0.0, 4000.0, 8.33), (0.0, 0.0, 4000.0, 8.33),
    (0.05, 0.0, 4000.0, 8.33), (0.3, 0.0, 4000.0, 8.33), (0.0, 2.0, 4000.0, 8.33), (0.0, 20.0, 4000.0, 8.33),
    (-0.1, 5.0, 4000.0, 8.33), (-0.05, 3.0, 2000.0, 2.0), (-0.05, 3.0, 6000.0, 15.0), (0.1, -8.0, 6000.0, 8.33),
)
#: Vehicle states of the right-hand side: name, time [s], ``vx, vy`` [m/s], yaw rate [rad/s], wheel
#: spin as a fraction of free rolling ``vx / R`` (FL, FR, RL, RR), road-wheel angle [deg], net wheel
#: torques [N m] (FL, FR, RL, RR; brake < 0).
VEHICLE_STATES = (
    ("free rolling", 0.3, 13.9, 0.0, 0.0, (1.0, 1.0, 1.0, 1.0), 0.0, (0.0, 0.0, 0.0, 0.0)),
    ("braking", 0.3, 13.9, 0.0, 0.0, (0.92, 0.92, 0.95, 0.95), 0.0, (-260.0, -260.0, -170.0, -170.0)),
    ("cornering", 0.3, 13.0, 0.3, 0.2, (1.01, 0.99, 1.01, 0.99), 2.5, (0.0, 0.0, 0.0, 0.0)),
    ("locked", 0.3, 10.0, 0.05, 0.02, (0.0, 0.0, 0.0, 0.0), 0.0, (-1500.0, -1500.0, -1000.0, -1000.0)),
    ("drive-off", 0.3, 5.0, 0.0, 0.0, (1.12, 1.12, 1.0, 1.0), 0.0, (300.0, 300.0, 0.0, 0.0)),
)
#: Module constants the verdicts use, by module.
CONSTANTS = {
    "vehsim.analysis.verdict": ("MARGIN", "TIE_RTOL", "EXPLAIN_FACTOR", "BIC_MARGIN", "SIGN_FLIP_EXACT_MAX",
                                "BLOCK_TIE_RTOL", "BLOCK_Z_CRIT", "BLOCK_Z_FLOOR", "PLAUSIBLE_Z", "PLAUSIBLE_EDGE_BAND"),
    "vehsim.analysis.noise": ("MAX_LAGS",),
    "vehsim.analysis.fit": ("EXACT_TR_MAX_SAMPLES", "COST_RTOL", "MAX_NFEV_PER_PARAM"),
    "vehsim.analysis.reduction": ("DEFAULT_MAX_FIT_SAMPLES",),
    "vehsim.analysis.identifiability": ("CORRELATION_LIMIT", "CHI2_95", "FLAT_SHARE"),
    "vehsim.analysis.vehicle_fit": ("DIFF_STEP", "FIT_TOL", "REFIT_TOL"),
    "vehsim.analysis.vehicle_diagnosis": ("VEHICLE_NOISE_FACTOR", "VEHICLE_DEFAULT_CANDIDATES"),
    "vehsim.analysis.candidates": ("DEFAULT_CANDIDATES",),
    "vehsim.measurements.vehicle_tests": ("MIN_NOISE",),
    "vehsim.measurements.replay": ("REPLAY_RTOL",),
}
#: Functions whose keyword defaults the verdicts use (the calibrations call the diagnoses at their
#: defaults), by module.
DEFAULTS_OF = {
    "vehsim.analysis.diagnosis": ("diagnose", "sweep_folds", "evaluate_model", "sample_blocks", "f_test_p"),
    "vehsim.analysis.vehicle_diagnosis": ("diagnose_vehicle", "time_block_folds", "run_blocks"),
    "vehsim.analysis.verdict": ("decide", "judge"),
    "vehsim.analysis.residuals": ("residual_structure",),
    "vehsim.analysis.noise": ("oscillation_share", "mirrored_oscillation_share"),
    "vehsim.analysis.reduction": ("plan_reduction", "block_length"),
    "vehsim.analysis.vehicle_fit": ("screen_parameters", "levenberg_marquardt", "refit_chord", "solve_vehicle"),
    "vehsim.analysis.fit": ("fit_model", "solve"),
}
#: Keyword defaults that decide nothing: the progress bar, the report's names and wording.
_NOT_RULES = ("progress", "data_name", "effect_dir", "base_label", "fits_text", "block_label")


def _condition(depth_m):
    from vehsim.analysis.candidates import Condition
    return Condition(TIRE_SET, SNOW, depth_m)


def _label(name: str, depth_m: float) -> str:
    return f"{name} ({TIRE_SET}, {SNOW}, {1e3 * depth_m:g} mm)"


def _moved(model):
    """``model`` with its fitted parameters in the middle of their plausible ranges (30 % into their fit
    bounds where an effect declares none)."""
    effect = model.effects[0]
    plausible = dict(getattr(effect, "plausible_bounds", None) or {})
    values = {}
    for key, (_, (lo, hi)) in model.fit_parameters().items():
        field = key.split(".", 1)[1]
        values[key] = 0.5 * sum(plausible[field]) if field in plausible else lo + 0.3 * (hi - lo)
    return model.with_parameters(values)


def _tire_models():
    """``{label: TireModel or (TireModel, component name)}`` of the probed tires."""
    from vehsim.analysis.candidates import BUILTIN_CANDIDATES, DEFAULT_CANDIDATES
    from vehsim.tires import TireModel, make_tire

    out = {}
    for depth in DEPTHS:
        deep = depth == DEPTHS[0]
        multi = make_tire("multi", tire_set=TIRE_SET, snow=SNOW, depth_m=depth)
        for base in ("single", "double") if deep else ():
            out[_label(base, depth)] = make_tire(base, tire_set=TIRE_SET, snow=SNOW, depth_m=depth)
        out[_label("multi", depth)] = multi
        for name in multi.effect_names if deep else ("snow_braking", "bulldozing"):
            out[_label(f"multi.{name}", depth)] = (multi, name)
        for name in DEFAULT_CANDIDATES if deep else ("snow_braking", "bulldozing"):
            effect = BUILTIN_CANDIDATES[name].effect(_condition(depth))
            out[_label(f"candidate.{name}", depth)] = _moved(TireModel((effect,), name))
    return out


def tire_forces() -> dict:
    """``{label: {"Fx": [...], "Fy": [...]}}`` [N] at :data:`TIRE_POINTS` (module docstring)."""
    s, alpha_deg, Fz, vx = (np.array(c, float) for c in zip(*TIRE_POINTS))
    alpha = np.deg2rad(alpha_deg)
    out = {}
    for label, model in _tire_models().items():
        if isinstance(model, tuple):
            fx, fy = model[0].components(s, alpha, Fz, vx)[model[1]]
        else:
            fx, fy = model.forces(s, alpha, Fz, vx)
        out[label] = _listed(fx, fy, s.shape)
    return out


def _listed(fx, fy, shape) -> dict:
    """``{"Fx": [...], "Fy": [...]}`` of forces broadcast to ``shape`` (an effect may give a scalar)."""
    return {"Fx": [float(v) for v in np.broadcast_to(fx, shape)],
            "Fy": [float(v) for v in np.broadcast_to(fy, shape)]}


def _system(tire, speed, steer_deg, torques):
    """The two-track of a replayed run with constant inputs (the default car, one tire on every wheel)."""
    from vehsim.measurements.replay import ReplayInputs
    from vehsim.vehicle import TwoTrackSystem, VehicleParams
    from vehsim.vehicle.road import resolve_road

    n = 101
    inputs = ReplayInputs(initial_speed_mps=speed, duration_s=1.0, step_s=0.01,
                          steer_rad=(math.radians(steer_deg),) * n,
                          torque_Nm=tuple(float(T) for T in torques for _ in range(n)))
    vehicle = VehicleParams()
    road = resolve_road(None, tire)
    return TwoTrackSystem(vehicle, road, inputs.prepare(vehicle, road)), vehicle


def vehicle_rhs() -> dict:
    """``{label: {"d NAME/dt": [value per state of VEHICLE_STATES]}}`` (module docstring)."""
    from vehsim.tires import make_tire

    out = {}
    models = [(_label(m, DEPTHS[0]), make_tire(m, tire_set=TIRE_SET, snow=SNOW, depth_m=DEPTHS[0]))
              for m in ("single", "double", "multi")]
    models.append((_label("multi", DEPTHS[1]), make_tire("multi", tire_set=TIRE_SET, snow=SNOW, depth_m=DEPTHS[1])))
    for label, tire in models:
        rows = []
        for _, t, vx, vy, r, spin, steer, torques in VEHICLE_STATES:
            system, vehicle = _system(tire, vx, steer, torques)
            layout = system.layout
            y = np.zeros(layout.size)
            y[layout.index("vx")], y[layout.index("vy")], y[layout.index("yaw_rate")] = vx, vy, r
            y[layout.omega_slice] = np.asarray(spin) * vx / vehicle.wheel_radius_m
            rows.append(np.asarray(system.evaluate(t, y), float))
        out[label] = {f"d {name}/dt": [float(row[j]) for row in rows] for j, name in enumerate(layout.names)}
    return out


def _jsonable(value):
    """Plain JSON of a constant: numbers, strings, None, lists (tuples), dicts with string keys."""
    if isinstance(value, (bool, str)) or value is None:
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (tuple, list, np.ndarray)):
        return [_jsonable(v) for v in value]
    raise TypeError(f"constant of type {type(value).__name__} is not probed: {value!r}")


def constants() -> dict:
    """``{name: value}`` of the rules' constants (module docstring); names are ``module.NAME``,
    ``module.function(keyword)``, ``candidate.NAME fit_bounds``/``plausible_bounds`` and
    ``BASE fit_parameters``."""
    from vehsim.analysis.candidates import BUILTIN_CANDIDATES, DEFAULT_CANDIDATES, model_builder

    out = {}
    for module, names in CONSTANTS.items():
        mod = importlib.import_module(module)
        for name in names:
            out[f"{module}.{name}"] = _jsonable(getattr(mod, name))
    for module, functions in DEFAULTS_OF.items():
        mod = importlib.import_module(module)
        for function in functions:
            for key, p in inspect.signature(getattr(mod, function)).parameters.items():
                if p.default is inspect.Parameter.empty or key in _NOT_RULES:
                    continue
                if p.default is None or isinstance(p.default, (bool, int, float, str)):
                    out[f"{module}.{function}({key})"] = _jsonable(p.default)
    condition = _condition(DEPTHS[0])
    for name in DEFAULT_CANDIDATES:
        effect = BUILTIN_CANDIDATES[name].effect(condition)
        out[f"candidate.{name} fit_bounds"] = _jsonable(dict(getattr(effect, "fit_bounds", None) or {}))
        out[f"candidate.{name} plausible_bounds"] = _jsonable(dict(getattr(effect, "plausible_bounds", None) or {}))
    for base in ("single", "double"):
        params = model_builder(base)(condition).fit_parameters()
        out[f"{base} fit_parameters"] = {k: [float(v), float(lo), float(hi)] for k, (v, (lo, hi)) in params.items()}
    return out


#: Wheel states of the vehicle generator's tire: ``(v_xw, v_yw, R omega)`` [m/s] and ``Fz`` [N] -
#: free rolling, braking, locked, drive, cornering, combined, slow.
GENERATOR_WHEELS = ((13.9, 0.0, 13.9, 4000.0), (13.9, 0.0, 12.8, 4000.0), (10.0, 0.2, 0.0, 5000.0),
                    (5.0, 0.0, 5.6, 4000.0), (13.0, 0.5, 13.0, 4500.0), (12.0, -0.6, 11.0, 3000.0),
                    (1.0, 0.05, 0.9, 4000.0))


def generator() -> dict:
    """``{"rig_forces", "vehicle_tire", "vehicle_rhs", "constants"}`` of the calibrations' generators
    (module docstring; ``benchmarks/`` must be on ``sys.path``, as for the drivers)."""
    from calibration import rig as R, vehicle as V

    s, alpha_deg, Fz, vx = (np.array(c, float) for c in zip(*TIRE_POINTS))
    alpha = np.deg2rad(alpha_deg)

    rig = {}
    for ensemble, pressure in R.ENSEMBLES.items():
        for base in ("single", "double"):
            truth = R.Truth(pressure, base, None, 0.0)
            rig[f"{ensemble} base {base}"] = _listed(*truth.base_forces(s, alpha, Fz), s.shape)
        truth = R.Truth(pressure, "double", None, 0.0)
        for effect in R.EFFECTS:
            rig[f"{ensemble} effect {effect}"] = _listed(*truth.effect_forces(s, alpha, Fz, vx, effect), s.shape)
    vxw, vyw, vc, Fzw = (np.array(c, float) for c in zip(*GENERATOR_WHEELS))
    truths = [(f"{pressure} {base}", V.Truth(base=base, pressure=pressure))
              for pressure in ("parabolic", "flat") for base in ("single", "double")]
    for effect in V.EFFECTS:
        base = "single" if effect == "snow_snow" else "double"
        for depth in DEPTHS:
            truths.append((f"parabolic {base} + {effect} x1, {1e3 * depth:g} mm",
                           V.Truth(base=base, effect=effect, strength=1.0, depth_m=depth)))
    tire, rhs = {}, {}
    for label, truth in truths:
        fx, fr, fy = V.Tire(truth)(vxw, vyw, vc, Fzw)
        tire[label] = {"Fx_shear": [float(v) for v in fx], "Fx_resistance": [float(v) for v in fr],
                       "Fy": [float(v) for v in fy]}
    car = V.Car()
    for label, truth in [lt for lt in truths if lt[0] in ("parabolic single", "parabolic double")]:
        model = V.Tire(truth)
        for kind in V.MANOEUVRES:
            rows = []
            for _, t, vx0, vy0, r, spin, _, _ in VEHICLE_STATES:
                y = np.zeros(9 if car.load_transfer else 7)
                y[:3] = vx0, vy0, r
                y[3:7] = np.asarray(spin) * vx0 / car.radius_m
                rows.append(V._evaluate(y, 0.5 + t, V.Run(kind), car, model, np.zeros(4, bool))[0])
            rhs[f"{label}, {kind}"] = {f"d y{j}/dt": [float(row[j]) for row in rows] for j in range(len(rows[0]))}
    sweeps = [[test, load, [float(v) for v in sr], [float(v) for v in sa]] for test, load, sr, sa in R.sweeps()]
    consts = {"rig.SNOW_BRAKING_SCALE": R.SNOW_BRAKING_SCALE, "rig.BULLDOZING_SCALE": R.BULLDOZING_SCALE,
              "rig.DIGGING_EDGES_PER_M": R.DIGGING_EDGES_PER_M, "rig.REFERENCE": R.REFERENCE,
              "rig.EXPONENT": R.EXPONENT, "rig.EFFECT_BASE": R.EFFECT_BASE, "rig.LOADS": R.LOADS,
              "rig.SPEED": R.SPEED, "rig.WHITE": R.WHITE, "rig.SLOW": R.SLOW,
              "rig.LOAD_OSCILLATION": R.LOAD_OSCILLATION, "rig.sweeps": sweeps,
              "vehicle.REFERENCE": V.REFERENCE, "vehicle.SENSOR_NOISE": V.SENSOR_NOISE,
              "vehicle.Car": vars(car), "vehicle.MANOEUVRES": sorted(V.MANOEUVRES)}
    return {"rig_forces": rig, "vehicle_tire": tire, "vehicle_rhs": rhs,
            "constants": {k: _jsonable(v) for k, v in consts.items()}}


def probe() -> dict:
    """The probe: JSON-able ``{"version", "tire_points", "vehicle_states", "tire_forces", "vehicle_rhs",
    "constants"}`` (module docstring). Deterministic: no adaptive step, no iteration."""
    return {
        "version": PROBE_VERSION,
        "tire_points": [list(p) for p in TIRE_POINTS],
        "vehicle_states": [{"name": n, "t_s": t, "vx_mps": vx, "vy_mps": vy, "yaw_rate_radps": r,
                            "spin_over_free_rolling": list(spin), "steer_deg": steer, "torque_Nm": list(torque)}
                           for n, t, vx, vy, r, spin, steer, torque in VEHICLE_STATES],
        "tire_forces": tire_forces(),
        "vehicle_rhs": vehicle_rhs(),
        "constants": constants(),
        "generator": generator(),
    }


# -- comparison ----------------------------------------------------------------------------------
def _same(a, b, tol) -> bool:
    """Constants equal: numbers within ``tol`` relative, the rest exactly (lists and dicts item by item)."""
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None or isinstance(a, str) or isinstance(b, str):
        return type(a) is type(b) and a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return abs(a - b) <= tol * max(abs(a), abs(b)) or a == b
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y, tol) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k], tol) for k in a)
    return False


def _short(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 120 else text[:117] + "..."


def _compare_arrays(section, where, stored, current, tol, floor):
    """Differences of one section of ``{label: {name: [values]}}``; ``where(i)`` describes point ``i``."""
    out = []
    for label in sorted(set(stored) | set(current)):
        if label not in current:
            out.append(f"{section} '{label}': entry missing from the current probe")
            continue
        if label not in stored:
            out.append(f"{section} '{label}': new entry, not in the stored probe")
            continue
        for name in sorted(set(stored[label]) | set(current[label])):
            if name not in current[label]:
                out.append(f"{section} '{label}' {name}: entry missing from the current probe")
                continue
            if name not in stored[label]:
                out.append(f"{section} '{label}' {name}: new entry, not in the stored probe")
                continue
            a = np.asarray(stored[label][name], float)
            b = np.asarray(current[label][name], float)
            if a.shape != b.shape:
                out.append(f"{section} '{label}' {name}: {a.size} values stored, {b.size} now")
                continue
            finite = np.isfinite(a) & np.isfinite(b)
            scale = max(float(np.max(np.abs(a[np.isfinite(a)]), initial=0.0)),
                        float(np.max(np.abs(b[np.isfinite(b)]), initial=0.0)), floor)
            moved = np.zeros(a.shape)
            moved[finite] = np.abs(b[finite] - a[finite]) / scale
            same = (np.isnan(a) & np.isnan(b)) | (a == b)          # nan and inf where both have them
            moved[~finite & ~same] = np.inf
            if moved.size and moved.max() > tol:
                i = int(np.argmax(moved))
                out.append(f"{section} '{label}' {name} moved by {moved[i]:.1e} of its scale {scale:.4g} "
                           f"(most at {where(i)}: {a[i]:.10g} -> {b[i]:.10g})")
    return out


def compare(stored: dict, current: dict, tol: float = TOLERANCE, floor: float = SCALE_FLOOR) -> list[str]:
    """Differences between a stored probe and the current one, one sentence each (empty: the same physics).

    Parameters
    ----------
    stored, current : dict
        Probes (:func:`probe`; ``stored`` as read back from a calibration's JSON).
    tol : float
        Largest change not reported: of an array entry relative to its scale (the largest ``|value|``
        of the entry, stored or current, at least ``floor``), of a constant relative to its value.
    floor : float
        Smallest scale of an array entry (its unit: N, or the derivative's).

    Returns
    -------
    list of str
        E.g. ``"tire_forces 'multi.snow_braking (nordic, D7, 25 mm)' Fx moved by 4.7e-02 of its
        scale ..."``, ``"constant vehsim.analysis.verdict.MARGIN: 0.2 -> 0.25"``,
        ``"constant X: entry missing from the current probe"``.
    """
    if stored.get("version") != current.get("version"):
        return [f"the probe's definition changed (version {stored.get('version')} -> {current.get('version')}): "
                "the stored probe cannot be compared entry by entry"]
    out = []
    for key in ("tire_points", "vehicle_states"):
        if not _same(stored.get(key), current.get(key), 0.0):
            out.append(f"the probe's inputs {key} changed: {_short(stored.get(key))} -> {_short(current.get(key))}")
    if out:
        return out
    points = stored["tire_points"]

    def at_point(i):
        s, a, Fz, vx = points[i]
        return f"slip ratio {s:g}, slip angle {a:g} deg, Fz {Fz:g} N, vx {vx:g} m/s"

    out += _compare_arrays("tire_forces", at_point, stored.get("tire_forces", {}), current.get("tire_forces", {}),
                           tol, floor)
    out += _compare_arrays("vehicle_rhs", lambda i: f"state '{stored['vehicle_states'][i]['name']}'",
                           stored.get("vehicle_rhs", {}), current.get("vehicle_rhs", {}), tol, floor)
    gen_a, gen_b = stored.get("generator", {}), current.get("generator", {})
    out += _compare_arrays("generator rig_forces", at_point, gen_a.get("rig_forces", {}), gen_b.get("rig_forces", {}),
                           tol, floor)
    out += _compare_arrays("generator vehicle_tire", lambda i: f"wheel state {GENERATOR_WHEELS[i]}",
                           gen_a.get("vehicle_tire", {}), gen_b.get("vehicle_tire", {}), tol, floor)
    out += _compare_arrays("generator vehicle_rhs", lambda i: f"state '{stored['vehicle_states'][i]['name']}'",
                           gen_a.get("vehicle_rhs", {}), gen_b.get("vehicle_rhs", {}), tol, floor)
    a = {**stored.get("constants", {}), **{f"generator {k}": v for k, v in gen_a.get("constants", {}).items()}}
    b = {**current.get("constants", {}), **{f"generator {k}": v for k, v in gen_b.get("constants", {}).items()}}
    for name in sorted(set(a) | set(b)):
        if name not in b:
            out.append(f"constant {name}: entry missing from the current probe")
        elif name not in a:
            out.append(f"constant {name}: new entry, not in the stored probe (now {_short(b[name])})")
        elif not _same(a[name], b[name], tol):
            out.append(f"constant {name}: {_short(a[name])} -> {_short(b[name])}")
    return out


def probe_of_results(results, stamp: str):
    """:func:`probe` for a calibration whose ``results`` were all made by the code of fingerprint
    ``stamp`` (the code running now), else None: a summary of results of other code (``--summary-only``
    over an older ``--work``) cannot say which physics they were made with."""
    if not results or any(r.get("fingerprint") != stamp for r in results):
        return None
    return probe()


def calibration_record(driver, argv, figure, stamp, running_stamp, results, summary, **fields) -> dict:
    """The JSON a calibration driver writes: ``machine``, ``date``, ``command`` (``driver`` run with
    ``argv``), ``figure``, ``fingerprint`` (``stamp``), then ``fields``, ``summary``, ``cases``
    (``results``) and, when every result was made by the running code (``running_stamp``), its
    ``physics`` (:func:`probe_of_results`; else a line says why there is none)."""
    from common import command_line, machine, repo_relative, utc_now

    record = {"machine": machine(), "date": utc_now(), "command": command_line(driver, argv),
              "figure": repo_relative(figure), "fingerprint": stamp, **fields, "summary": summary, "cases": results}
    physics = probe_of_results(results, running_stamp)
    if physics is not None:     # tests/test_calibration_current.py checks it against the code's physics
        record["physics"] = physics
    else:
        print("no physics probe written: the results were not all made by the code running now")
    return record
