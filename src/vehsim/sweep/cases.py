"""What one sweep case runs, and what it records.

Two kinds:

* ``tire``: the force-slip characteristics of one tire model at one operating point (thesis
  Sec. 6.1-6.2): peak braking, traction and lateral force, the slips where they occur, the
  locked-wheel force, the slip and cornering stiffness at zero slip, and each effect's share of
  the peak forces (thesis Fig. 6.10-6.12). Needs only :mod:`vehsim.tires`.
* ``maneuver``: one vehicle simulation, ``vehsim.vehicle.simulate(make_maneuver(...), ...)``,
  recording the manoeuvre's metrics and, optionally, some time series. Maneuver cases that differ
  only in the numbers of their ``maneuver.*`` parameters (:func:`batch_key`) can run together as
  one ODE system, :func:`vehsim.vehicle.batch.simulate_batch` (:func:`run_cases`, ``--batch N``),
  each case still stored with the metrics of its own trajectory.

:func:`run_case` never raises for a failing case: it returns a :class:`CaseResult` with
``status = "failed"`` and the error, so one bad case does not stop a sweep. It is a plain
module-level function of a picklable :class:`~vehsim.sweep.spec.Case`, so it runs unchanged in a
local process pool or on a Dask worker.
"""

from __future__ import annotations

import functools
import json
import os
import socket
import time
import traceback
from dataclasses import dataclass, field

import numpy as np

from ..tires import TireGeometry, make_tire, wheel_kinematics
from ..tires.characteristics import cornering_stiffness, longitudinal_slip_stiffness, peak_force
from .case import Case, SpecError

__all__ = ["CaseResult", "run_case", "run_cases", "run_maneuver_batch", "batch_key", "prepare_case",
           "tire_characteristics", "metric_unit", "tire_metric_names", "maneuver_metric_names", "TIRE_METRIC_NAMES"]

#: Operating point of a ``tire`` case unless the spec sets ``operating.*``: the thesis's 4 kN
#: wheel load at the 30 km/h of the VTI BV12 measurements.
TIRE_DEFAULTS = {
    "operating.Fz_N": 4000.0,
    "operating.vx_mps": 8.33,
    "operating.slip_angle_deg": 0.0,
    "operating.slip_ratio": 0.0,
    "operating.max_slip_angle_deg": 20.0,
    "operating.points": 401,
}

# Metric-name suffix -> unit, longest first (used for metrics the vehicle module reports).
_SUFFIX_UNITS = (
    ("_N_per_rad", "N/rad"), ("_radps2", "rad/s^2"), ("_radps", "rad/s"), ("_mps2", "m/s^2"), ("_mps", "m/s"),
    ("_kmh", "km/h"), ("_deg", "deg"), ("_rad", "rad"), ("_kN", "kN"), ("_N", "N"), ("_Nm", "N m"),
    ("_m", "m"), ("_s", "s"), ("_g", "g"), ("_J", "J"), ("_W", "W"), ("_kg", "kg"), ("_Hz", "Hz"),
    ("_slip", "1"), ("_ratio", "1"), ("_count", "1"), ("_percent", "%"), ("_pct", "%"),
)


@functools.lru_cache(maxsize=4096)
def metric_unit(name: str) -> str:
    """Unit of a metric from its name's suffix (vehsim names carry their unit, e.g. ``_mps2``).

    Returns ``"1"`` for names ending in ``_slip``/``_ratio`` (dimensionless) and ``"unspecified"``
    when the name has no known unit suffix.
    """
    for suffix, unit in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return "unspecified"


@dataclass
class CaseResult:
    """Outcome of one case.

    Parameters
    ----------
    key, index : str, int
        Identity of the case (:attr:`Case.key`) and its position in the spec.
    status : {"done", "failed"}
    metrics : dict of str -> float
        Scalar results; ``units`` gives each one's unit.
    series : dict of str -> ndarray
        Time series (``t`` first); ``series_units`` gives units.
    error, traceback : str
        Why a failed case failed ("" when done).
    elapsed_s : float
        Wall time of the case on its worker [s].
    worker : str
        ``host:pid`` that ran it.
    """

    key: str
    index: int
    status: str
    metrics: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)
    series_units: dict = field(default_factory=dict)
    error: str = ""
    traceback: str = ""
    elapsed_s: float = 0.0
    worker: str = ""


# -- building the pieces -----------------------------------------------------------------------
def _subset(params, prefixes):
    return {k: v for k, v in params.items() if k.startswith(prefixes)}


def build_tire(params):
    """The :class:`~vehsim.tires.TireModel` of a case's ``tire.*``, ``snow.*``, ``geometry.*`` and
    ``effect.*`` parameters (defaults of :func:`vehsim.tires.make_tire` otherwise)."""
    geometry = TireGeometry(**{k.partition(".")[2]: v for k, v in params.items() if k.startswith("geometry.")})
    kwargs = {"tire_set": params.get("tire.type", "nordic"), "snow": params.get("snow.type", "D7"),
              "depth_m": params.get("snow.depth_m", 0.025), "geometry": geometry}
    if "tire.tir_file" in params:
        kwargs["tir_file"] = params["tire.tir_file"]
    tire = make_tire(params.get("tire.model", "multi"), **kwargs)
    effects = {k.partition(".")[2]: v for k, v in params.items() if k.startswith("effect.")}
    return tire.with_parameters(effects) if effects else tire


def build_vehicle(params):
    """``VehicleParams`` with the case's ``vehicle.*`` fields set."""
    from ..vehicle import VehicleParams  # lazy: tire sweeps do not load the vehicle simulator
    return VehicleParams(**{k.partition(".")[2]: v for k, v in params.items() if k.startswith("vehicle.")})


def build_maneuver(params):
    """The case's manoeuvre, ``make_maneuver(maneuver.name, **maneuver.*)``."""
    from ..maneuvers import make_maneuver  # lazy: tire sweeps do not load the vehicle simulator
    kwargs = {k.partition(".")[2]: v for k, v in params.items() if k.startswith("maneuver.") and k != "maneuver.name"}
    return make_maneuver(params["maneuver.name"], **kwargs)


def _operating(params):
    op = {**TIRE_DEFAULTS, **_subset(params, ("operating.",))}
    if not op["operating.Fz_N"] > 0:
        raise ValueError(f"operating.Fz_N must be > 0 N, got {op['operating.Fz_N']!r}")
    if not op["operating.vx_mps"] >= 0:
        raise ValueError(f"operating.vx_mps must be >= 0 m/s, got {op['operating.vx_mps']!r}")
    if not 0 < op["operating.max_slip_angle_deg"] < 90:
        raise ValueError(f"operating.max_slip_angle_deg must be in (0, 90) deg, got {op['operating.max_slip_angle_deg']!r}")
    if not abs(op["operating.slip_angle_deg"]) < 90:
        raise ValueError(f"operating.slip_angle_deg must be in (-90, 90) deg, got {op['operating.slip_angle_deg']!r}")
    if not -1 <= op["operating.slip_ratio"] <= 1:
        raise ValueError(f"operating.slip_ratio must be in [-1, 1], got {op['operating.slip_ratio']!r}")
    if not op["operating.points"] >= 11:
        raise ValueError(f"operating.points must be >= 11, got {op['operating.points']!r}")
    return op


def prepare_case(case: Case, cache: dict | None = None):
    """Build (and check) everything a case needs, without running it.

    Parameters
    ----------
    case : Case
    cache : dict, optional
        Reused across calls so that each distinct tire / vehicle / manoeuvre is built once.

    Returns
    -------
    dict
        ``tire`` and ``operating`` (tire kind) or ``tire``, ``vehicle``, ``maneuver`` (maneuver kind).
    """
    cache = {} if cache is None else cache

    def cached(label, prefixes, builder):
        sub = _subset(case.params, prefixes)
        key = label + json.dumps(sub, sort_keys=True)
        if key not in cache:
            cache[key] = builder(sub)
        return cache[key]

    tire = cached("tire", ("tire.", "snow.", "geometry.", "effect."), build_tire)
    if case.kind == "tire":
        return {"tire": tire, "operating": _operating(case.params)}
    if case.kind != "maneuver":
        raise SpecError(f"unknown case kind {case.kind!r}")
    try:
        import vehsim.vehicle  # lazy: tire sweeps do not load the vehicle simulator; noqa: F401
        import vehsim.maneuvers  # lazy: tire sweeps do not load the vehicle simulator; noqa: F401
    except ImportError as exc:  # pragma: no cover - ships with vehsim
        raise SpecError(f"maneuver sweeps need vehsim.vehicle and vehsim.maneuvers: {exc}") from None
    vehicle = cached("vehicle", ("vehicle.",), build_vehicle)
    label = _maneuver_json(case.params)
    known = ("maneuver" + label) in cache
    maneuver = cached("maneuver", ("maneuver.",), build_maneuver)
    if not known and label not in _STOPS_SEEN:
        _note_stops(label, maneuver)
    return {"tire": tire, "vehicle": vehicle, "maneuver": maneuver}


# -- tire cases --------------------------------------------------------------------------------
#: The metrics :func:`tire_characteristics` reports for every tire, before the per-effect shares.
TIRE_METRIC_NAMES = ("peak_braking_force_N", "peak_braking_slip", "peak_traction_force_N", "peak_traction_slip",
                     "locked_wheel_force_N", "peak_lateral_force_N", "peak_lateral_slip_angle_deg",
                     "longitudinal_slip_stiffness_N", "cornering_stiffness_N_per_rad")


def tire_metric_names(tire) -> tuple[str, ...]:
    """Every metric a ``tire`` case of ``tire`` records (:func:`tire_characteristics`), known before it runs."""
    return TIRE_METRIC_NAMES + tuple(f"{where}_contribution_{name}_N" for where in ("braking", "lateral")
                                     for name in tire.effect_names)


def maneuver_metric_names(name: str) -> tuple[str, ...] | None:
    """Every metric a ``maneuver`` case of manoeuvre ``name`` records, or None if the manoeuvre does
    not declare its ``metric_names`` (a user's own: its metrics are known after its first case)."""
    from ..maneuvers import MANEUVERS  # lazy: tire sweeps do not load the vehicle simulator
    names = getattr(MANEUVERS.get(name), "metric_names", None)
    return None if names is None else tuple(names) + ("rhs_evaluations_count",)


def tire_characteristics(tire, Fz_N=4000.0, vx_mps=8.33, slip_angle_deg=0.0, slip_ratio=0.0,
                         max_slip_angle_deg=20.0, points=401):
    """Peak forces, slips at the peaks and slip stiffnesses of a tire at one operating point.

    Longitudinal curves sweep the practical slip (Eq. 4.3) over [-1, 0] (braking) and [0, 1]
    (traction) at ``slip_angle_deg``; the lateral curve sweeps the slip angle (Eq. 4.4) over
    [0, ``max_slip_angle_deg``] at ``slip_ratio``. Each peak is found on the grid and refined by
    bounded Brent minimisation between the neighbouring samples
    (:func:`vehsim.tires.characteristics.peak_force`). Stiffnesses are central differences at zero
    slip (:mod:`vehsim.tires.characteristics`).

    Parameters
    ----------
    tire : TireModel
    Fz_N, vx_mps : float
        Load [N] and wheel-centre speed [m/s].
    slip_angle_deg, slip_ratio : float
        The other slip held fixed on the longitudinal and lateral curves.
    max_slip_angle_deg : float
        End of the lateral sweep [deg].
    points : int
        Samples per curve.

    Returns
    -------
    metrics : dict of str -> float
        ``peak_braking_force_N`` (>= 0, magnitude of Fx), ``peak_braking_slip`` (< 0),
        ``peak_traction_force_N``, ``peak_traction_slip``, ``locked_wheel_force_N`` (-Fx at
        s = -1), ``peak_lateral_force_N`` (-Fy, the force opposing the slip),
        ``peak_lateral_slip_angle_deg``, ``longitudinal_slip_stiffness_N`` (dFx/ds),
        ``cornering_stiffness_N_per_rad`` (-dFy/dalpha), and per effect
        ``braking_contribution_<effect>_N`` and ``lateral_contribution_<effect>_N`` at the peaks.
    units : dict of str -> str
    """
    alpha0 = np.deg2rad(slip_angle_deg)
    alpha_max = np.deg2rad(max_slip_angle_deg)

    def fx(s):
        return tire.forces_from_kinematics(wheel_kinematics(s, alpha0, Fz_N, vx_mps))[0]

    def fy(a):
        return tire.forces_from_kinematics(wheel_kinematics(slip_ratio, a, Fz_N, vx_mps))[1]

    s_brake, F_brake = peak_force(lambda s: -fx(s), 0.0, -1.0, points)
    s_drive, F_drive = peak_force(fx, 0.0, 1.0, points)
    a_peak, F_lat = peak_force(lambda a: -fy(a), 0.0, alpha_max, points)
    Cx = longitudinal_slip_stiffness(tire, Fz_N, vx_mps, slip_angle=alpha0)
    Cy = cornering_stiffness(tire, Fz_N, vx_mps, slip_ratio=slip_ratio)
    metrics = {
        "peak_braking_force_N": F_brake,
        "peak_braking_slip": s_brake,
        "peak_traction_force_N": F_drive,
        "peak_traction_slip": s_drive,
        "locked_wheel_force_N": float(-fx(np.array([-1.0]))[0]),
        "peak_lateral_force_N": F_lat,
        "peak_lateral_slip_angle_deg": float(np.rad2deg(a_peak)),
        "longitudinal_slip_stiffness_N": Cx,
        "cornering_stiffness_N_per_rad": Cy,
    }
    for name, (Fx_e, _) in tire.components(s_brake, alpha0, Fz_N, vx_mps).items():
        metrics[f"braking_contribution_{name}_N"] = float(-Fx_e)
    for name, (_, Fy_e) in tire.components(slip_ratio, a_peak, Fz_N, vx_mps).items():
        metrics[f"lateral_contribution_{name}_N"] = float(-Fy_e)
    units = {k: metric_unit(k) for k in metrics}
    units["peak_braking_slip"] = units["peak_traction_slip"] = "1"
    return metrics, units


def _run_tire_case(case: Case):
    parts = prepare_case(case)
    op = parts["operating"]
    metrics, units = tire_characteristics(parts["tire"], **{k.partition(".")[2]: v for k, v in op.items()})
    return metrics, units, {}, {}


# -- maneuver cases ----------------------------------------------------------------------------
def build_wheel_tires(params, tire):
    """Tire per wheel for ``road.type``: ``uniform`` gives ``tire`` on all four; ``thesis_braking``
    (Sec. 6.5) keeps it on the front axle, which compresses the fresh snow, and drops the
    ``snow_braking`` effect at the rear, whose wheels run in the compacted ruts."""
    from ..vehicle.road import thesis_braking_tires  # lazy: tire sweeps do not load the vehicle simulator

    road = params.get("road.type", "uniform")
    if road == "uniform":
        return tire
    return thesis_braking_tires(tire)


def _series_source(result, name):
    """(values, unit) of a recorded signal: a state, a body signal or a per-wheel quantity (n, 4)."""
    # lazy: tire sweeps do not load the vehicle simulator
    from ..vehicle import SIGNAL_UNITS, STATE_UNITS, WHEEL_QUANTITIES

    if name in result.states:
        return result.states[name], STATE_UNITS.get(name, "unspecified")
    if name in result.signals:
        return result.signals[name], SIGNAL_UNITS.get(name, "unspecified")
    if name in result.wheels:
        return result.wheels[name], WHEEL_QUANTITIES.get(name, "unspecified")
    raise KeyError(f"[output] series {name!r} is not in the result; choose from states "
                   f"{', '.join(result.states)}; signals {', '.join(result.signals)}; per wheel "
                   f"{', '.join(result.wheels)}")


def _run_maneuver_case(case: Case):
    from ..vehicle import simulate  # lazy: tire sweeps do not load the vehicle simulator

    parts = prepare_case(case)
    result = simulate(parts["maneuver"], tire=build_wheel_tires(case.params, parts["tire"]),
                      vehicle=parts["vehicle"], road=None, method=case.params.get("solver.method"),
                      rtol=case.params.get("solver.rtol"), atol=case.params.get("solver.atol"),
                      contributions=False)
    return _maneuver_outputs(case, result)


def _maneuver_outputs(case: Case, result):
    """(metrics, units, series, series_units) of a case from its ``SimulationResult``; raises if it failed."""
    if not result.success:
        raise RuntimeError(result.message)
    metrics = {k: float(v) for k, v in result.metrics.items()}
    bad = sorted(k for k, v in metrics.items() if not np.isfinite(v))
    if bad:
        raise FloatingPointError(f"metric(s) {', '.join(bad)} are not finite: {result.message}")
    metrics["rhs_evaluations_count"] = float(result.nfev)
    units = {k: metric_unit(k) for k in metrics}
    if "stopped" in units:
        units["stopped"] = "1"
    series, series_units = {}, {}
    if case.series:
        series["t"] = np.asarray(result.t, float)
        series_units["t"] = "s"
        for name in case.series:
            values, unit = _series_source(result, name)
            series[name] = np.asarray(values, float)
            series_units[name] = unit
    return metrics, units, series, series_units


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


#: Batch manoeuvres that end at a terminal event (braking to standstill)? Each car's stop restarts
#: the batch's solver (vehsim.vehicle.batch), which adds an O(rtol) error to the cars still
#: running and, measured on 20 braking stops (docs/sweeps.md), costs more than the per-case runs;
#: so by default such cases run one by one inside their task.
BATCH_STOPPING_MANEUVERS = False


#: ``{maneuver parameters (JSON): whether the manoeuvre ends at a terminal event}`` of the manoeuvres
#: this process has built (:func:`prepare_case` notes each, so planning a loaded spec, whose
#: manoeuvres ``load_spec`` built to check them, does not build them again).
_STOPS_SEEN: dict = {}
_STOPS_SEEN_MAX = 200_000


def _maneuver_json(params) -> str:
    return json.dumps(_subset(params, ("maneuver.",)), sort_keys=True)


def _note_stops(label: str, maneuver) -> None:
    if len(_STOPS_SEEN) >= _STOPS_SEEN_MAX:
        _STOPS_SEEN.clear()
    _STOPS_SEEN[label] = any(e.terminal for e in maneuver.events())


def _stops(case: Case) -> bool:
    label = _maneuver_json(case.params)
    known = _STOPS_SEEN.get(label)
    if known is not None:
        return known
    try:
        maneuver = build_maneuver(case.params)
    except Exception:  # noqa: BLE001 - a bad case runs alone and records its error
        return True
    _note_stops(label, maneuver)
    return _STOPS_SEEN[label]


def batch_key(case: Case) -> str | None:
    """Cases with equal keys can share one :func:`~vehsim.vehicle.batch.simulate_batch`: maneuver
    cases that differ only in the numbers of their ``maneuver.*`` parameters (same manoeuvre,
    vehicle, tire, snow, road, solver, recorded series and set of manoeuvre parameters).
    ``None`` for a case that is never batched (``tire`` kind; a manoeuvre with a terminal event
    unless :data:`BATCH_STOPPING_MANEUVERS`)."""
    if case.kind != "maneuver":
        return None
    # once per case and setting: the runner plans with it and the worker groups with it again, and
    # _stops builds the manoeuvre (kept in the case's __dict__, so it travels with a pickled case)
    memo = case.__dict__.get("_batch_key")
    if memo is not None and memo[0] is BATCH_STOPPING_MANEUVERS:
        return memo[1]
    key = _batch_key(case)
    case.__dict__["_batch_key"] = (BATCH_STOPPING_MANEUVERS, key)
    return key


def _batch_key(case: Case) -> str | None:
    if not BATCH_STOPPING_MANEUVERS and _stops(case):
        return None
    numeric = {k for k, v in case.params.items()
               if k.startswith("maneuver.") and k != "maneuver.name" and _is_number(v)}
    fixed = {k: v for k, v in case.params.items() if k not in numeric}
    return json.dumps({"fixed": fixed, "numeric": sorted(numeric), "series": list(case.series)},
                      sort_keys=True, default=str)


def run_maneuver_batch(cases) -> list[CaseResult]:
    """Maneuver cases of one :func:`batch_key`, integrated together by ``simulate_batch``.

    Falls back to :func:`run_case` per case for a case that cannot be built, for every case if
    the batch cannot be set up or its solver fails, and for each case whose batched result failed
    (so one bad case records its own error and does not sink the others). The metrics of a
    batched case are those of its own trajectory, as in an unbatched run; ``elapsed_s`` is its
    share of the batch's wall time and ``rhs_evaluations_count`` counts batched evaluations.
    """
    from ..vehicle.batch import simulate_batch  # lazy: tire sweeps do not load the vehicle simulator

    cases = list(cases)
    start = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    cache, parts, batched, results = {}, {}, [], {}
    for case in cases:
        try:
            parts[case.key] = prepare_case(case, cache)
            batched.append(case)
        except Exception:  # noqa: BLE001 - run alone, which records the error
            results[case.key] = run_case(case)
    if len(batched) == 1:
        results[batched[0].key] = run_case(batched[0])
    elif batched:
        first = batched[0].params
        try:
            runs = simulate_batch([parts[c.key]["maneuver"] for c in batched],
                                  tire=build_wheel_tires(first, parts[batched[0].key]["tire"]),
                                  vehicle=parts[batched[0].key]["vehicle"], road=None,
                                  method=first.get("solver.method"), rtol=first.get("solver.rtol"),
                                  atol=first.get("solver.atol"), contributions=False)
        except Exception:  # noqa: BLE001 - e.g. a BatchError: the cases run one by one
            runs = [None] * len(batched)
        share = (time.perf_counter() - start) / len(batched)
        for case, run in zip(batched, runs):
            try:
                if run is None:
                    raise RuntimeError("batch not run")
                metrics, units, series, series_units = _maneuver_outputs(case, run)
            except Exception:  # noqa: BLE001 - per-case fallback
                results[case.key] = run_case(case)
                continue
            results[case.key] = CaseResult(case.key, case.index, "done", metrics=metrics, units=units, series=series,
                                           series_units=series_units, elapsed_s=share, worker=worker)
    return [results[c.key] for c in cases]


_RUNNERS = {"tire": _run_tire_case, "maneuver": _run_maneuver_case}


def run_case(case: Case) -> CaseResult:
    """Run one case; a failure is returned as ``status="failed"`` with its error, never raised.

    A metric that comes out NaN or infinite fails the case (vehsim never returns NaN silently).
    """
    start = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        metrics, units, series, series_units = _RUNNERS[case.kind](case)
        bad = sorted(k for k, v in metrics.items() if not np.isfinite(v))
        if bad:
            raise FloatingPointError(f"metric(s) {', '.join(bad)} are not finite")
    except Exception as exc:  # noqa: BLE001 - recorded per case, the sweep goes on
        return CaseResult(case.key, case.index, "failed", error=f"{type(exc).__name__}: {exc}",
                          traceback=traceback.format_exc(), elapsed_s=time.perf_counter() - start,
                          worker=worker)
    return CaseResult(case.key, case.index, "done", metrics=metrics, units=units, series=series,
                      series_units=series_units, elapsed_s=time.perf_counter() - start, worker=worker)


def run_cases(cases) -> list[CaseResult]:
    """Run one task's cases (one task per batch keeps per-task overhead small), in order.

    Maneuver cases that share a :func:`batch_key` are integrated together as one ODE system
    (:func:`run_maneuver_batch`); the others run one by one with :func:`run_case`.
    """
    cases = list(cases)
    groups = {}
    for case in cases:
        key = batch_key(case)
        groups.setdefault(key if key is not None else ("single", case.key), []).append(case)
    results = {}
    for key, group in groups.items():
        if isinstance(key, str) and len(group) > 1:
            for case, result in zip(group, run_maneuver_batch(group)):
                results[case.key] = result
        else:
            for case in group:
                results[case.key] = run_case(case)
    return [results[c.key] for c in cases]
