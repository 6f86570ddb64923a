"""vehsim's benchmark suite (issue 5): one run, one table, one JSON file.

Run from the repository root (not collected by pytest)::

    python benchmarks/run.py [--json benchmarks/results.json] [--sweep-cases 1000] [--serial-cases 100]
                             [--workers 2] [--quick] [--skip-peer] [--skip-sweep]
                             [--issue19] [--issue19-sweep-cases 10000] [--skip-diagnose]

Measures, in one process, on the same machine:

1. tire evaluation, ns per point on 10^6 combined-slip points (``benchmarks/tires.py``);
2. the 10 s sine steer and the braking stop from 50 km/h per tire model: wall time, RHS
   evaluations, real-time factor (simulated / wall time); and the sine steer on both engines,
   with and without the example user effect ``my_effect.py``, with the Magic Formula, and the
   ISO 3888-2 double lane change (issue 9: numba vs numpy, agreement);
3. the same manoeuvres with the peer ``commonroad-vehicle-models`` (multi-body with Pacejka
   tires, single track), same ``solve_ivp`` settings: ratio vehsim / peer;
4. vehsim against the deliberately plain per-wheel implementation of its own model
   (``benchmarks/reference_two_track.py``): ratio and agreement;
5. a sweep of sine-steer variants (``examples/sweeps/sine_steer_1000.toml``) serial and in
   parallel through ``vehsim.sweep``, case by case and batched (all variants as one ODE system,
   ``vehsim.vehicle.batch.simulate_batch``, serial and across the workers); then batched sweeps
   of 1,000 and 10,000 variants (``sine_steer_10000.toml``) through ``run_sweep``, as cases per
   second, with the no-op resume and the results store alone per case;
6. ``diagnose`` on 2,000 samples with six candidates (``benchmarks/diagnosis.py``);
7. the issue-19 targets, each printed with its ratio (``--issue19``: only these): the 10 s multi
   sine steer at rtol 1e-6 against CommonRoad's STD and ST models (``solve_ivp`` LSODA, rtol 1e-6,
   interleaved), the 10,000-case sweep's wall time per case (``--batch 500``, ``--workers``)
   against one serial compiled ``simulate`` of the same cases and against their right-hand-side
   limit (``benchmarks/breakdown.py``), ``diagnose_vehicle`` on six runs against the previous
   main's figure, and the sine steer's spread over five fresh processes
   (``benchmarks/fresh_processes.py``). Everything goes through the public API, so it measures
   whatever integrator ``simulate`` and the sweep use.

Timings are the best of ``--repeats`` runs; ratios are taken within this run, which is what
carries across machines. Targets of issue 5 are printed next to the measured value.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from common import best_of, machine, rhs_evaluations, serial_case, sweep_subset, write_json  # noqa: E402

TIRE_MODELS = ("single", "double", "multi", "asphalt", "magic_formula")


# -- 1. tires ----------------------------------------------------------------------------------
def bench_tires(points: int, repeats: int) -> dict:
    script = HERE / "tires.py"
    if not script.exists():
        return {"skipped": "benchmarks/tires.py not found"}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "tires.json"
        proc = subprocess.run([sys.executable, str(script), "--points", str(points), "--repeats", str(repeats),
                               "--json", str(out)], capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            return {"error": proc.stderr[-2000:]}
        return json.loads(out.read_text())


# -- 2. manoeuvres per tire model --------------------------------------------------------------
def _maneuvers():
    from vehsim.maneuvers import make_maneuver
    return {"sine-steer": make_maneuver("sine-steer"), "brake": make_maneuver("brake"),
            "brake-open-loop": make_maneuver("brake", mode="open_loop")}


def bench_maneuvers(repeats: int, models=TIRE_MODELS) -> dict:
    from vehsim.tires import make_tire
    from vehsim.vehicle import simulate

    out = {}
    for label, maneuver in _maneuvers().items():
        for model in models:
            tire = make_tire(model)
            simulate(maneuver, tire=tire, contributions=False)        # warm-up (tables, imports)
            wall, result = best_of(repeats, lambda: simulate(maneuver, tire=tire, contributions=False))
            simulated = float(result.t[-1]) if len(result.t) else 0.0
            out[f"{label}/{model}"] = {
                "maneuver": label, "tire": model, "method": result.attrs.get("method"), "wall_s": wall,
                "solver_wall_s": result.wall_time_s, "nfev": result.nfev, "simulated_s": simulated,
                "real_time_factor": simulated / wall, "success": result.success,
                "us_per_rhs": 1e6 * result.wall_time_s / max(result.nfev, 1),
                "metrics": {k: v for k, v in result.metrics.items()
                            if k in ("peak_lateral_accel_mps2", "peak_yaw_rate_radps", "stopping_distance_m")},
            }
    return out


# -- 2b. engines: one source for the physics (issue 9) ---------------------------------------------
#: The compiled engine's 10 s multi sine steer before issue 9 (hand-written numba twin, odeint fast
#: path), measured on this machine at the start of the work: the bar the generated engine must meet.
ISSUE9_BASELINE_NUMBA_MS = 4.18


def bench_engines(repeats: int) -> dict:
    """10 s multi sine steer on both engines, with the example user effect (``my_effect.py``,
    ``ViscousShear``) added, with the Magic Formula tire, and the ISO 3888-2 double lane change
    (path-following driver, asphalt, 60 km/h): wall time, numpy / numba ratio, agreement of the yaw
    rate relative to its peak (the engines differ only in the right-hand side; same method and
    tolerances); for the lane change also whether both engines give the same verdict."""
    from importlib.resources import files

    from vehsim.analysis.candidates import Condition, load_user_effect
    from vehsim.maneuvers import make_maneuver
    from vehsim.tires import make_tire
    from vehsim.vehicle import simulate

    viscous = load_user_effect(f"{files('vehsim') / 'data' / 'examples' / 'my_effect.py'}:ViscousShear")
    sine = make_maneuver("sine-steer")
    cases = {"multi": (sine, make_tire("multi")),
             "multi + my_effect.py:ViscousShear": (sine, make_tire("multi").with_effect(viscous.effect(Condition()))),
             "magic_formula": (sine, make_tire("magic_formula")),
             "double-lane-change 60 km/h, asphalt": (make_maneuver("double-lane-change", speed_kmh=60.0),
                                                     make_tire("asphalt"))}
    out = {"baseline_numba_ms_before_issue9": ISSUE9_BASELINE_NUMBA_MS}
    for label, (maneuver, tire) in cases.items():
        row = {}
        runs = {}
        for engine in ("numba", "numpy"):
            simulate(maneuver, tire=tire, engine=engine, contributions=False)          # compile / warm up
            wall, result = best_of(repeats, lambda: simulate(maneuver, tire=tire, engine=engine, contributions=False))
            runs[engine] = result
            row[engine] = {"wall_s": wall, "method": result.attrs["method"], "engine": result.attrs["engine"],
                           "nfev": result.nfev, "success": result.success}
        fast, ref = runs["numba"].states["yaw_rate"], runs["numpy"].states["yaw_rate"]
        row["numpy_over_numba"] = row["numpy"]["wall_s"] / row["numba"]["wall_s"]
        row["max_yaw_rate_deviation_rel"] = float(np.max(np.abs(fast - ref)) / np.max(np.abs(ref)))
        row["rtol"] = runs["numba"].attrs["rtol"]
        if hasattr(maneuver, "verdict"):
            row["verdicts"] = {engine: maneuver.verdict(r.metrics) for engine, r in runs.items()}
        out[label] = row
    return out


# -- 3. the peer -------------------------------------------------------------------------------
def bench_peer(repeats: int) -> dict:
    import peer_commonroad as peer
    from vehsim.tires import make_tire
    from vehsim.vehicle import simulate

    if not peer.available():
        return {"skipped": "commonroad-vehicle-models not installed (pip install -e .[bench])"}
    out = {}
    maneuvers = _maneuvers()
    cases = [("sine-steer", None), ("brake-open-loop", None), ("brake-open-loop", "RK45")]
    for label, method in cases:
        maneuver = maneuvers[label]
        key = label + (f"/{method}" if method else "")
        vehsim_rows = {}
        for model in ("multi", "magic_formula"):
            tire = make_tire(model)
            simulate(maneuver, tire=tire, contributions=False, method=method)
            wall, result = best_of(repeats, lambda: simulate(maneuver, tire=tire, contributions=False, method=method))
            vehsim_rows[model] = {"wall_s": wall, "nfev": result.nfev, "success": result.success}
        for model in peer.PEER_MODELS:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    wall, row = best_of(repeats, lambda: peer.run_peer(model, maneuver, method=method))
                    row["wall_s"] = wall
                except Exception as exc:  # noqa: BLE001 - the peer's failure is a result too
                    row = {"success": False, "message": f"{type(exc).__name__}: {exc}"}
            failed = not row.get("success") or (label.startswith("brake") and not row.get("stopped"))
            row["failed"] = failed
            for vmodel, vrow in vehsim_rows.items():
                row[f"ratio_vehsim_{vmodel}_over_peer"] = None if failed else vrow["wall_s"] / row["wall_s"]
            out[f"{key}/{model}"] = {"peer": row, "vehsim": vehsim_rows, "method": method or maneuver.default_method}
    return out


# -- 4. the plain reference --------------------------------------------------------------------
def bench_plain(repeats: int) -> dict:
    from reference_two_track import simulate_plain
    from vehsim.tires import make_tire
    from vehsim.vehicle import simulate

    out = {}
    maneuvers = _maneuvers()
    tire = make_tire("multi")
    for label, method in (("sine-steer", None), ("sine-steer", "RK45"), ("brake-open-loop", None)):
        maneuver = maneuvers[label]
        wall_plain, (t, y, nfev_plain) = best_of(max(1, repeats // 2), lambda: simulate_plain(maneuver, tire,
                                                                                             method=method))
        wall, result = best_of(repeats, lambda: simulate(maneuver, tire=tire, contributions=False, method=method))
        n = min(len(t), len(result.t))
        deviation = float(np.max(np.abs(result.states["yaw_rate"][:n] - y[2, :n]))) if n else float("nan")
        out[label + (f"/{method}" if method else "")] = {
            "method": method or maneuver.default_method, "plain_wall_s": wall_plain, "plain_nfev": nfev_plain,
            "vehsim_wall_s": wall, "vehsim_nfev": result.nfev, "speedup_plain_over_vehsim": wall_plain / wall,
            "max_yaw_rate_deviation_radps": deviation,
            "max_vx_deviation_mps": float(np.max(np.abs(result.states["vx"][:n] - y[0, :n]))) if n else float("nan"),
        }
    return out


# -- 5. sweeps ---------------------------------------------------------------------------------
def bench_sweep(cases: int, serial_cases: int, workers: int) -> dict:
    from vehsim.sweep import run_sweep

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, n, w in (("serial", serial_cases, 1), ("parallel", cases, workers)):
            spec = sweep_subset(n)
            report = run_sweep(spec, Path(tmp) / f"{label}.h5", workers=w, progress=False)
            out[label] = {"cases": report.total, "workers": report.workers, "wall_s": report.wall_s,
                          "s_per_case": report.wall_s / report.total, "done": report.done, "failed": report.failed,
                          "extrapolated_1000_s": report.wall_s / report.total * 1000}
    out["target_1000_on_2_cores_s"] = 30.0
    out["batched"] = bench_batched(cases, workers, out["serial"]["s_per_case"])
    out["scale"] = bench_sweep_scale(workers, (cases, 10 * cases))
    return out


def bench_sweep_scale(workers: int, sizes=(1000, 10000), batch: int = 500) -> dict:
    """Cases per second of batched sine-steer sweeps of ``sizes`` cases through ``run_sweep``
    (``examples/sweeps/sine_steer_10000.toml``, an evenly spaced subset for the smaller size), the
    same ``--batch`` for both, in this process: the 10,000-case run should keep the 1,000-case rate
    (the results file costs O(1) per case). Also: the no-op resume of the full file (open, verify
    every case's checksum, nothing to run), and the store alone (journal + columnar commits) per
    case.
    """
    from vehsim.sweep import SweepStore, run_sweep
    from vehsim.sweep.cases import CaseResult

    out = {"batch": batch, "workers": workers, "runs": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            spec = sweep_subset(n, "sine_steer_10000.toml")
            path = Path(tmp) / f"scale{n}.h5"
            report = run_sweep(spec, path, workers=workers, progress=False, batch_size=min(batch, n))
            start = time.perf_counter()
            again = run_sweep(spec, path, workers=workers, progress=False, batch_size=min(batch, n))
            resume = time.perf_counter() - start
            out["runs"][str(n)] = {"cases": report.total, "done": report.done, "failed": report.failed,
                                   "workers": report.workers, "wall_s": report.wall_s,
                                   "cases_per_s": report.total / report.wall_s, "noop_resume_s": resume,
                                   "noop_resume_ran": again.ran, "file_MB": path.stat().st_size / 1e6}
        small, large = (out["runs"][str(n)] for n in sizes)
        out["rate_ratio_large_over_small"] = large["cases_per_s"] / small["cases_per_s"]
        out["target_10000_on_2_cores_s"] = 30.0
        # the store alone: the large run's cases, journalled in tasks of `batch`, committed every 2 s
        spec = sweep_subset(sizes[-1], "sine_steer_10000.toml")
        metrics = {f"metric_{i}_m": 1.0 + i for i in range(12)}
        path = Path(tmp) / "store.h5"
        start = time.perf_counter()
        with SweepStore(path) as store:
            store.set_spec(spec)
            cases = spec.cases
            for i in range(0, len(cases), batch):
                store.add_many([(c, CaseResult(c.key, c.index, "done", metrics=metrics, units={}))
                                for c in cases[i:i + batch]])
        wall = time.perf_counter() - start
        out["store_only"] = {"cases": len(cases), "wall_s": wall, "ms_per_case": wall / len(cases) * 1e3}
    return out


def bench_batched(cases: int, workers: int, per_case_serial_s: float | None) -> dict:
    """The sine-steer variants as one ODE system with the product code, serial and on ``workers``.

    Serial: one :func:`vehsim.vehicle.batch.simulate_batch` call over every variant (the spec's
    cases built as the sweep builds them). Parallel: ``run_sweep(..., workers=workers,
    batch_size=cases)``, which splits the group into one batch per worker (``plan_tasks``) and
    includes process start-up and the HDF5 file. The speed-up is against the per-case serial sweep
    (``per_case_serial_s``: s / case measured on a subset, extrapolated to ``cases``). Accuracy:
    metrics of a few variants against their own ``simulate`` runs.
    """
    from vehsim.sweep import run_sweep
    from vehsim.sweep.cases import build_wheel_tires, prepare_case
    from vehsim.vehicle import simulate
    from vehsim.vehicle.batch import simulate_batch

    spec = sweep_subset(cases)
    cache = {}
    parts = [prepare_case(c, cache) for c in spec.cases]
    tire = build_wheel_tires(spec.cases[0].params, parts[0]["tire"])
    maneuvers = [p["maneuver"] for p in parts]
    n = len(maneuvers)
    start = time.perf_counter()
    runs = simulate_batch(maneuvers, tire=tire, vehicle=parts[0]["vehicle"], contributions=False)
    serial = time.perf_counter() - start
    out = {"cases": n, "method": runs[0].attrs["method"], "rtol": runs[0].attrs["rtol"],
           "serial": {"workers": 1, "wall_s": serial, "solver_wall_s": runs[0].wall_time_s * n,
                      "nfev": runs[0].nfev, "success": all(r.success for r in runs)}}
    deviation = {}
    for i in np.unique(np.linspace(0, n - 1, 5).round().astype(int)):
        single = simulate(maneuvers[i], tire=tire, vehicle=parts[0]["vehicle"], contributions=False)
        for name, value in single.metrics.items():
            d = abs(runs[i].metrics[name] - value) / max(abs(value), 1e-12)
            deviation[name] = max(deviation.get(name, 0.0), d)
    out["max_rel_metric_deviation_vs_simulate"] = deviation
    # per-case serial with the numpy right-hand side (the one simulate_batch batches), on a subset
    subset = np.unique(np.linspace(0, n - 1, min(n, 20)).round().astype(int))
    try:
        start = time.perf_counter()
        for i in subset:
            simulate(maneuvers[i], tire=tire, vehicle=parts[0]["vehicle"], contributions=False, engine="numpy")
        numpy_per_case = (time.perf_counter() - start) / subset.size
        out["per_case_numpy_serial_extrapolated_s"] = numpy_per_case * n
        out["speedup_serial_vs_numpy_per_case"] = numpy_per_case * n / serial
    except TypeError:        # simulate without the engine option: the per-case sweep row is numpy
        pass
    with tempfile.TemporaryDirectory() as tmp:
        # one task per worker: the batch plan does not depend on the worker count (docs/sweeps.md)
        report = run_sweep(spec, Path(tmp) / "batched.h5", workers=workers, progress=False,
                           batch_size=-(-n // max(workers, 1)))
    out["parallel"] = {"workers": report.workers, "wall_s": report.wall_s, "done": report.done,
                       "failed": report.failed}
    if per_case_serial_s:
        out["per_case_serial_extrapolated_s"] = per_case_serial_s * n
        out["speedup_serial"] = per_case_serial_s * n / serial
        out["speedup_parallel_vs_per_case_serial"] = per_case_serial_s * n / report.wall_s
    return out


# -- 7. issue 19: the targets of the compiled integration, each with its ratio --------------------
#: ``diagnose_vehicle`` on the six synthetic runs of ``benchmarks/vehicle_fit.py`` (hidden snow
#: braking x 4, seed 3), base single, default candidates, on the previous main (3cb5d83, before issue
#: 19's compiled loop), measured on this 2-core machine (docs/performance.md, "Issue 19"): wall time
#: (the machine then loaded by other jobs, load ~15), CPU time of the process, replays, the effect found.
#: (The issue's own figure, 57 s / 4,003 replays, is of a six-run set it does not name.)
DIAGNOSE_VEHICLE_REFERENCE_S = 824.0          # wall, load ~15: compare the CPU time, not this
DIAGNOSE_VEHICLE_REFERENCE_CPU_S = 153.5
DIAGNOSE_VEHICLE_REFERENCE_REPLAYS = 8334
DIAGNOSE_VEHICLE_REFERENCE_EFFECT = "snow_braking"


def _interleaved(repeats, functions):
    """Best wall and thread-CPU time of each function, called in turn ``repeats`` times (A B A B ...),
    so a change of the machine's load hits all of them alike."""
    best = {name: [np.inf, np.inf, None] for name in functions}
    for _ in range(max(1, repeats)):
        for name, function in functions.items():
            wall, cpu = time.perf_counter(), time.thread_time()
            out = function()
            row = best[name]
            row[0] = min(row[0], time.perf_counter() - wall)
            row[1] = min(row[1], time.thread_time() - cpu)
            row[2] = out
    return best


def issue19_sine_vs_peer(repeats: int) -> dict:
    """The 10 s multi sine steer at rtol 1e-6 against CommonRoad's single-track models with
    ``solve_ivp`` LSODA at rtol 1e-6 (the peer keeps these settings whatever vehsim integrates with)."""
    import peer_commonroad as peer
    from vehsim.maneuvers import make_maneuver
    from vehsim.tires import make_tire
    from vehsim.vehicle import simulate

    maneuver, tire = make_maneuver("sine-steer"), make_tire("multi")
    functions = {"vehsim": lambda: simulate(maneuver, tire=tire, contributions=False, rtol=1e-6)}
    functions["vehsim"]()
    if peer.available():
        for model in ("std", "st"):
            functions[model] = (lambda model=model: peer.run_peer(model, maneuver, method="LSODA", rtol=1e-6))
    best = _interleaved(repeats, functions)
    ours = best.pop("vehsim")
    out = {"vehsim_wall_s": ours[0], "vehsim_cpu_s": ours[1], "vehsim_nfev": ours[2].nfev,
           "engine": ours[2].attrs["engine"], "method": ours[2].attrs["method"], "goal": 20.0}
    if not best:
        out["skipped"] = "commonroad-vehicle-models not installed (pip install -e .[bench])"
    for model, (wall, cpu, row) in best.items():
        out[model] = {"wall_s": wall, "cpu_s": cpu, "nfev": row["nfev"], "success": row["success"],
                      "ratio_wall": wall / ours[0], "ratio_cpu": cpu / ours[1]}
    return out


def issue19_sweep(cases: int, workers: int, batch: int = 500, serial_cases: int = 20) -> dict:
    """The batched sine-steer sweep (``sine_steer_10000.toml``, ``cases`` of it) on ``workers``: wall
    time per case, against one serial compiled ``simulate`` of the same cases at the same tolerance
    (the mean over ``serial_cases`` evenly spaced ones, each the best of 3) and against their
    right-hand-side limit (evaluations x the compiled RHS's cost in a compiled loop, breakdown.py)."""
    import breakdown
    from vehsim.sweep import run_sweep
    from vehsim.vehicle import simulate

    spec = sweep_subset(cases, "sine_steer_10000.toml")
    picked = [spec.cases[i] for i in np.unique(np.linspace(0, len(spec.cases) - 1, serial_cases).round().astype(int))]
    serial, serial_cpu, evaluations, cache = [], [], [], {}
    cost = None
    for case in picked:
        maneuver, kwargs = serial_case(case, cache)
        simulate(maneuver, **kwargs)
        best = _interleaved(3, {"case": lambda: simulate(maneuver, **kwargs)})["case"]
        serial.append(best[0])
        serial_cpu.append(best[1])
        result = best[2]
        if cost is None:
            cost = breakdown.rhs_cost(maneuver, kwargs["tire"], result, counters=False)
        evaluations.append(rhs_evaluations(result, cost["states"]))
    serial_s = float(np.mean(serial))
    limit_s = float(np.mean(evaluations)) * cost["rhs_ns"] * 1e-9
    import resource

    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    parent = time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        report = run_sweep(spec, Path(tmp) / "sweep.h5", workers=workers, progress=False, batch_size=min(batch, cases))
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    # core time of the sweep: this process (planning, storing) and its (finished, reaped) workers
    parent_s = time.process_time() - parent
    workers_s = (after.ru_utime - children.ru_utime) + (after.ru_stime - children.ru_stime)
    core_s = parent_s + workers_s
    per_case = report.wall_s / report.total
    # what the wall time per case would be with the workers' cores to themselves: core time / workers
    per_case_cpu = core_s / report.total / max(report.workers, 1)
    serial_cpu_s = float(np.mean(serial_cpu))
    limit_cpu_s = float(np.mean(evaluations)) * cost["rhs_cpu_ns"] * 1e-9
    return {"cases": report.total, "workers": report.workers, "batch": min(batch, cases), "wall_s": report.wall_s,
            "core_s": core_s, "parent_cpu_s": parent_s, "workers_cpu_s": workers_s,
            # the share of the sweep's wall time x cores that went to work (1: both cores busy throughout)
            "cores_busy": core_s / (report.wall_s * max(report.workers, 1)), "failed": report.failed, "per_case_s": per_case, "per_case_cpu_s": per_case_cpu,
            "serial_simulate_s": serial_s, "serial_simulate_cpu_s": serial_cpu_s,
            "serial_cases": len(picked), "rhs_evaluations_per_case": float(np.mean(evaluations)),
            "rhs_ns": cost["rhs_ns"], "rhs_cpu_ns": cost["rhs_cpu_ns"], "rhs_limit_s": limit_s,
            "rhs_limit_cpu_s": limit_cpu_s, "ratio_to_serial": per_case / serial_s,
            "ratio_to_limit": per_case / limit_s, "ratio_to_serial_cpu": per_case_cpu / serial_cpu_s,
            "ratio_to_limit_cpu": per_case_cpu / limit_cpu_s, "goal_ratio_to_serial": 0.15, "goal_ratio_to_limit": 3.0}


#: What one whole process of :func:`issue19_diagnose_vehicle_pairs` runs: the six runs read from the
#: files given, diagnosed with the ``vehsim`` on its ``PYTHONPATH``, a JSON summary on stdout.
DIAGNOSE_CHILD = r"""
import json, sys, time
from vehsim.analysis.vehicle_diagnosis import diagnose_vehicle
from vehsim.measurements.vehicle_tests import read_vehicle_test
tests = [read_vehicle_test(p) for p in sys.argv[1:]]
start, cpu = time.perf_counter(), time.process_time()
result = diagnose_vehicle(tests, base="single")
print(json.dumps({"wall_s": time.perf_counter() - start, "cpu_s": time.process_time() - cpu,
                  "replays": result.replays, "missing_effect": result.missing_effect}))
"""


def _diagnose_runs(tmp) -> list:
    """The six synthetic runs of ``benchmarks/vehicle_fit.py`` (hidden snow braking x 4, seed 3), as files."""
    from vehicle_fit import RUNS
    from vehsim.analysis.vehicle_synthetic import make_vehicle_tests

    return [str(p) for p in make_vehicle_tests(tmp, "snow_braking", {"scale": 4.0}, runs=RUNS, seed=3)]


def issue19_diagnose_vehicle() -> dict:
    """``diagnose_vehicle`` on the six synthetic runs of ``benchmarks/vehicle_fit.py`` (hidden snow
    braking x 4), base single, default candidates: wall time, replays and verdict against the
    previous main's figure (:data:`DIAGNOSE_VEHICLE_REFERENCE_S`)."""
    from vehsim.analysis.vehicle_diagnosis import diagnose_vehicle
    from vehsim.measurements.vehicle_tests import read_vehicle_test

    with tempfile.TemporaryDirectory() as tmp:
        tests = [read_vehicle_test(p) for p in _diagnose_runs(tmp)]
    start, cpu = time.perf_counter(), time.process_time()
    result = diagnose_vehicle(tests, base="single")
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {"runs": len(tests), "wall_s": wall, "cpu_s": cpu, "replays": result.replays,
            "missing_effect": result.missing_effect, "verdict": result.verdict,
            "reference_s": DIAGNOSE_VEHICLE_REFERENCE_S, "reference_cpu_s": DIAGNOSE_VEHICLE_REFERENCE_CPU_S,
            "reference_replays": DIAGNOSE_VEHICLE_REFERENCE_REPLAYS,
            "reference_missing_effect": DIAGNOSE_VEHICLE_REFERENCE_EFFECT,
            "speedup": DIAGNOSE_VEHICLE_REFERENCE_S / wall, "speedup_cpu": DIAGNOSE_VEHICLE_REFERENCE_CPU_S / cpu,
            "goal": 5.0}


def _diagnose_process(src, files, cache) -> dict:
    """One whole process of :data:`DIAGNOSE_CHILD` with ``src`` first on its path: its wall time
    (start-up included), its CPU time (from the reaped child's rusage) and its summary."""
    import resource

    env = dict(os.environ, PYTHONPATH=str(src), VEHSIM_CACHE_DIR=str(cache))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", DIAGNOSE_CHILD, *files], capture_output=True, text=True, env=env,
                          cwd=tempfile.gettempdir(), check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode:
        raise RuntimeError(f"diagnose-vehicle in {src} failed: {proc.stderr[-2000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out.update(process_wall_s=wall, process_cpu_s=(after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime))
    return out


def issue19_diagnose_vehicle_pairs(reference_src, pairs: int = 2) -> dict:
    """``diagnose_vehicle`` on the six runs in whole fresh processes, this tree's ``src`` against
    ``reference_src`` (the ``src`` of the main before the verdicts issue, e.g. a ``git worktree``
    of it), taking turns A B A B after one untimed run of each (their kernel caches, each its own,
    warm); the same files for both. Ratios pair by pair, as ``farm-bench --vs``."""
    import shutil

    ours = ROOT / "src"
    with tempfile.TemporaryDirectory() as tmp:
        files = _diagnose_runs(tmp)
        caches = {side: Path(tmp) / f"cache-{side}" for side in ("ours", "reference")}
        srcs = {"ours": ours, "reference": Path(reference_src)}
        for side, src in srcs.items():                      # warm: compile or load each side's kernels
            _diagnose_process(src, files, caches[side])
        runs = {"ours": [], "reference": []}
        for _ in range(pairs):
            for side in ("ours", "reference"):
                runs[side].append(_diagnose_process(srcs[side], files, caches[side]))
        for cache in caches.values():
            shutil.rmtree(cache, ignore_errors=True)
    wall = [r["process_wall_s"] / o["process_wall_s"] for o, r in zip(runs["ours"], runs["reference"])]
    cpu = [r["process_cpu_s"] / o["process_cpu_s"] for o, r in zip(runs["ours"], runs["reference"])]
    med = {side: {k: float(np.median([r[k] for r in rows])) for k in ("process_wall_s", "process_cpu_s")}
           for side, rows in runs.items()}
    return {"runs": len(files), "pairs": pairs, "reference_src": str(reference_src), "processes": runs,
            "wall_s": med["ours"]["process_wall_s"], "cpu_s": med["ours"]["process_cpu_s"],
            "reference_s": med["reference"]["process_wall_s"], "reference_cpu_s": med["reference"]["process_cpu_s"],
            "replays": runs["ours"][-1]["replays"], "reference_replays": runs["reference"][-1]["replays"],
            "missing_effect": runs["ours"][-1]["missing_effect"],
            "reference_missing_effect": runs["reference"][-1]["missing_effect"],
            "speedup": float(np.median(wall)), "speedup_cpu": float(np.median(cpu)),
            "speedup_pairs": wall, "speedup_cpu_pairs": cpu, "goal": 5.0}


def bench_issue19(repeats: int, workers: int, sweep_cases: int, skip_diagnose: bool = False,
                  diagnose_reference=None) -> dict:
    """Every issue-19 target in one run, through the public API only (whatever integrator runs)."""
    import fresh_processes

    out = {"sine_vs_peer": issue19_sine_vs_peer(max(repeats, 5))}
    out["sweep"] = issue19_sweep(sweep_cases, workers)
    if skip_diagnose:
        out["diagnose_vehicle"] = {"skipped": "--skip-diagnose"}
    elif diagnose_reference:
        out["diagnose_vehicle"] = issue19_diagnose_vehicle_pairs(diagnose_reference)
    else:
        out["diagnose_vehicle"] = issue19_diagnose_vehicle()
    out["fresh_processes"] = fresh_processes.run(5, 16, 1e-6)
    return out


def issue19_table(r: dict) -> list:
    lines = ["Issue 19 targets (one run; ratios within it)"]
    p = r["sine_vs_peer"]
    lines.append("  (the machine may be shared: each figure also as CPU time, which other jobs move far less)")
    lines.append(f"  10 s multi sine steer, rtol 1e-6: vehsim {1e3 * p['vehsim_wall_s']:.2f} ms wall "
                 f"({1e3 * p['vehsim_cpu_s']:.2f} ms CPU; {p['engine']}, {p['method']}, nfev {p['vehsim_nfev']})")
    for model, label in (("std", "CommonRoad STD (drift single track)"), ("st", "CommonRoad ST (single track)")):
        if model in p:
            q = p[model]
            lines.append(f"    vs {label}, LSODA rtol 1e-6: {1e3 * q['wall_s']:.1f} ms -> {q['ratio_wall']:.1f}x wall, "
                         f"{q['ratio_cpu']:.1f}x CPU (goal >= {p['goal']:g}x){'' if q['success'] else ' PEER FAILED'}")
    if "skipped" in p:
        lines.append(f"    peer: {p['skipped']}")
    s = r["sweep"]
    failed = f" ({s['failed']} FAILED)" if s["failed"] else ""
    lines.append(f"  sweep, {s['cases']:,} sine-steer cases, --batch {s['batch']}, {s['workers']} workers: {s['wall_s']:.1f} s, "
                 f"{1e3 * s['per_case_s']:.3f} ms/case{failed}")
    lines.append(f"    core time {s['core_s']:.1f} s: {1e3 * s['per_case_cpu_s']:.3f} ms/case per worker (the wall time per case "
                 "with the cores to themselves)")
    if "parent_cpu_s" in s:
        lines.append(f"    of it the coordinating process {s['parent_cpu_s']:.1f} s (plan, store), the workers "
                     f"{s['workers_cpu_s']:.1f} s; cores busy {s['cores_busy']:.2f} of the wall time x {s['workers']}")
    lines.append(f"    vs one serial compiled simulate ({1e3 * s['serial_simulate_s']:.2f} ms wall, "
                 f"{1e3 * s['serial_simulate_cpu_s']:.2f} ms CPU; mean of {s['serial_cases']}): {s['ratio_to_serial']:.3f}x wall, "
                 f"{s['ratio_to_serial_cpu']:.3f}x CPU (goal <= {s['goal_ratio_to_serial']:g}x)")
    lines.append(f"    vs the RHS limit ({s['rhs_evaluations_per_case']:.0f} evaluations x {s['rhs_ns']:.0f} ns wall / "
                 f"{s['rhs_cpu_ns']:.0f} ns CPU = {1e3 * s['rhs_limit_s']:.3f} / {1e3 * s['rhs_limit_cpu_s']:.3f} ms): "
                 f"{s['ratio_to_limit']:.2f}x wall, {s['ratio_to_limit_cpu']:.2f}x CPU (goal <= {s['goal_ratio_to_limit']:g}x)")
    d = r["diagnose_vehicle"]
    if "skipped" in d:
        lines.append(f"  diagnose-vehicle: skipped ({d['skipped']})")
    else:
        same = "same effect" if d["missing_effect"] == d["reference_missing_effect"] else "DIFFERENT EFFECT"
        how = (f"whole processes, median of {d['pairs']} pairs taking turns, against {d['reference_src']}"
               if "pairs" in d else "in this process, against the stored figure of the previous main")
        lines.append(f"  diagnose-vehicle, {d['runs']} runs, base single ({how}): {d['wall_s']:.1f} s wall, "
                     f"{d['cpu_s']:.1f} s CPU, {d['replays']} replays, {d['missing_effect']!r}; previous main "
                     f"{d['reference_s']:.1f} s / {d['reference_cpu_s']:.1f} s CPU / {d['reference_replays']} replays, "
                     f"{d['reference_missing_effect']!r} ({same}): {d['speedup']:.2f}x wall, {d['speedup_cpu']:.2f}x CPU "
                     f"(goal >= {d['goal']:g}x)"
                     + (f"; pairs {', '.join(f'{x:.2f}' for x in d['speedup_pairs'])} wall" if "pairs" in d else ""))
    f = r["fresh_processes"]
    turns = " on each CPU in turn" if f.get("alternate_cpus") else ""
    lines.append(f"  five fresh processes (sine steer, {f['repeats']} runs each{turns}): median run "
                 + ", ".join(f"{1e3 * row['median_cpu_s']:.2f}" for row in f["processes"])
                 + f" ms CPU, spread {f['spread_median_cpu']:.3f} (goal <= {f['target_spread']:g}); best run: wall spread "
                 + f"{f['spread_best_wall']:.3f}, CPU {f['spread_best_cpu']:.3f}"
                 + (f", instructions {f['spread_instructions']:.4f}" if f.get("spread_instructions") else "")
                 + (f"; a pure-Python reference in the same processes: {f['spread_median_reference']:.3f}"
                    if f.get("spread_median_reference") else ""))
    return lines + [""]


# -- 6. diagnosis ------------------------------------------------------------------------------
def bench_diagnosis() -> dict:
    script = HERE / "diagnosis.py"
    if not script.exists():
        return {"skipped": "benchmarks/diagnosis.py not found"}
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=ROOT)
    return {"returncode": proc.returncode, "wall_s_including_startup": time.perf_counter() - start,
            "stdout": proc.stdout[-4000:], "stderr": proc.stderr[-2000:] if proc.returncode else ""}


# -- report ------------------------------------------------------------------------------------
def _fmt(value, digits=3):
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def table(results: dict) -> str:
    lines = [f"vehsim benchmarks on {results['machine']['cpu']} ({results['machine']['cores']} cores), "
             f"Python {results['machine']['python']}, numpy {results['machine']['numpy']}, "
             f"scipy {results['machine']['scipy']}", ""]
    tires = results.get("tires", {})
    if "models" in tires:
        lines.append("Tire evaluation (10^6 combined-slip points)   ns/point   ratio to single   target")
        for name, row in tires["models"].items():
            target = "<= 3x single" if name == "multi" else ""
            lines.append(f"  {name:<44}{_fmt(row['forces_ns_per_point']):>9}   "
                         f"{_fmt(row['forces_ratio_to_single']):>15}   {target}")
        lines.append("")
    man = results.get("maneuvers", {})
    if man:
        lines.append("Manoeuvre / tire            method   wall [s]   RHS evals   us/RHS   real-time factor")
        for key, row in man.items():
            lines.append(f"  {key:<26}{row['method']:<8}{_fmt(row['wall_s']):>9}{row['nfev']:>12}"
                         f"{_fmt(row['us_per_rhs']):>9}{_fmt(row['real_time_factor']):>12}"
                         + ("   (target >= 1000)" if key == "sine-steer/multi" else "")
                         + ("" if row["success"] else "   FAILED"))
        lines.append("")
    engines = results.get("engines", {})
    if engines:
        lines.append("Engines (issue 9): 10 s sine steer 50 km/h  method  numba [ms]  numpy [ms]  numpy/numba  "
                     "max |d yaw rate|/peak")
        for label, row in engines.items():
            if not isinstance(row, dict):
                continue
            lines.append(f"  {label:<43}{row['numba']['method']:<8}{1e3 * row['numba']['wall_s']:>10.2f}"
                         f"{1e3 * row['numpy']['wall_s']:>12.1f}{_fmt(row['numpy_over_numba']):>13}"
                         f"{row['max_yaw_rate_deviation_rel']:>12.1e} (rtol {row['rtol']:g})"
                         + ("" if row["numba"]["engine"] == "numba" else "   NOT COMPILED"))
            if "verdicts" in row:
                same = len(set(row["verdicts"].values())) == 1
                lines.append(f"    verdict {'(both engines)' if same else 'DIFFERS'}: "
                             + " / ".join(sorted(set(row["verdicts"].values()))))
        lines.append(f"  (targets: multi numba <= {engines['baseline_numba_ms_before_issue9']} ms, the hand-written "
                     "compiled engine before issue 9 on this machine; my_effect numpy/numba >= 10)")
        lines.append("")
    peer = results.get("peer", {})
    if peer and "skipped" not in peer:
        lines.append("Against commonroad-vehicle-models  method  peer wall [s]  peer RHS  vehsim multi/peer  "
                     "vehsim MF/peer")
        for key, row in peer.items():
            p = row["peer"]
            status = "peer FAILED: " + p.get("message", "")[:60] if p.get("failed") else ""
            lines.append(f"  {key:<33}{row['method']:<7}{_fmt(p.get('wall_s')):>13}{_fmt(p.get('nfev')):>10}"
                         f"{_fmt(p.get('ratio_vehsim_multi_over_peer')):>19}"
                         f"{_fmt(p.get('ratio_vehsim_magic_formula_over_peer')):>16}   {status}")
        lines.append("  (ratio < 1: vehsim faster; target for the multi-body peer: < 1)")
        lines.append("")
    elif peer:
        lines.append(f"Peer: {peer['skipped']}\n")
    plain = results.get("plain", {})
    if plain:
        lines.append("Against the plain reference (multi)  method  plain [s]  vehsim [s]  plain/vehsim  "
                     "max |d yaw rate| [rad/s]")
        for key, row in plain.items():
            lines.append(f"  {key:<35}{row['method']:<7}{_fmt(row['plain_wall_s']):>10}{_fmt(row['vehsim_wall_s']):>12}"
                         f"{_fmt(row['speedup_plain_over_vehsim']):>14}{_fmt(row['max_yaw_rate_deviation_radps']):>14}"
                         + ("   (target >= 20)" if key == "sine-steer" else ""))
        lines.append("")
    sweep = results.get("sweep", {})
    if sweep and "serial" in sweep:
        lines.append("Sweep of sine-steer variants (vehsim.sweep)   cases  workers  wall [s]  s/case  "
                     "-> 1000 cases [s]")
        for label in ("serial", "parallel"):
            row = sweep[label]
            lines.append(f"  {label:<44}{row['cases']:>6}{row['workers']:>9}{_fmt(row['wall_s']):>10}"
                         f"{_fmt(row['s_per_case']):>8}{_fmt(row['s_per_case'] * 1000):>12}")
        batched = sweep.get("batched", {})
        for label in ("serial", "parallel"):
            if label in batched:
                row = batched[label]
                name = f"{batched['cases']:,} variants, batched ({label})"
                lines.append(f"  {name:<44}{batched['cases']:>6}{row['workers']:>9}{_fmt(row['wall_s']):>10}"
                             f"{_fmt(row['wall_s'] / batched['cases']):>8}"
                             f"{_fmt(row['wall_s'] / batched['cases'] * 1000):>12}")
        if "speedup_serial" in batched:
            worst = max(batched["max_rel_metric_deviation_vs_simulate"].values())
            lines.append(f"  batched vs per-case serial (per-case extrapolated from the serial subset): "
                         f"{_fmt(batched['speedup_serial'])}x on 1 core, "
                         f"{_fmt(batched['speedup_parallel_vs_per_case_serial'])}x on {batched['parallel']['workers']}; "
                         f"metrics within {_fmt(worst)} (relative) of simulate")
        if "speedup_serial_vs_numpy_per_case" in batched:
            lines.append(f"  per-case numpy right-hand side, serial (20 cases, extrapolated): "
                         f"{_fmt(batched['per_case_numpy_serial_extrapolated_s'])} s for {batched['cases']:,}; "
                         f"batched is {_fmt(batched['speedup_serial_vs_numpy_per_case'])}x faster on 1 core")
        lines.append("  (target: 1000 cases < 30 s on 2 cores)")
        scale = sweep.get("scale", {})
        if scale:
            lines.append(f"  batched sweeps through run_sweep, --batch {scale['batch']}       cases  workers  wall [s]  "
                         "cases/s  no-op resume [s]  file [MB]")
            for n, row in scale["runs"].items():
                lines.append(f"  {int(n):>10,} sine-steer variants{'':<28}{row['cases']:>6}{row['workers']:>9}"
                             f"{_fmt(row['wall_s']):>10}{_fmt(row['cases_per_s']):>9}{_fmt(row['noop_resume_s']):>18}"
                             f"{_fmt(row['file_MB']):>11}" + ("" if row["failed"] == 0 else f"   {row['failed']} FAILED"))
            lines.append(f"  rate of the large sweep / the small one: {_fmt(scale['rate_ratio_large_over_small'])}; "
                         f"store alone {_fmt(scale['store_only']['ms_per_case'])} ms/case "
                         f"({scale['store_only']['cases']:,} cases); target: 10,000 cases < 30 s on 2 cores")
        lines.append("")
    if "issue19" in results:
        lines += issue19_table(results["issue19"])
    diag = results.get("diagnosis", {})
    if diag:
        if "stdout" in diag:
            lines.append("diagnose, 2,000 samples, six candidates (benchmarks/diagnosis.py):")
            lines += ["  " + line for line in diag["stdout"].strip().splitlines()]
        else:
            lines.append(f"diagnose: {diag.get('skipped')}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="vehsim benchmark suite (issue 5)")
    parser.add_argument("--json", default=str(HERE / "results.json"), help="JSON output (written atomically)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--points", type=int, default=1_000_000, help="tire points")
    parser.add_argument("--sweep-cases", type=int, default=1000, help="cases of the parallel sweep")
    parser.add_argument("--serial-cases", type=int, default=100, help="cases of the serial sweep (extrapolated)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="parallel sweep workers")
    parser.add_argument("--quick", action="store_true", help="small sizes, one repeat (a smoke run)")
    parser.add_argument("--skip-peer", action="store_true")
    parser.add_argument("--skip-sweep", action="store_true")
    parser.add_argument("--issue19", action="store_true", help="only the issue-19 targets (section 7)")
    parser.add_argument("--issue19-sweep-cases", type=int, default=10_000,
                        help="cases of the issue-19 sweep (of sine_steer_10000.toml)")
    parser.add_argument("--skip-diagnose", action="store_true", help="issue 19 without diagnose-vehicle")
    parser.add_argument("--diagnose-reference", default=None, metavar="SRC",
                        help="issue 19's diagnose-vehicle against this src of the previous main (e.g. `git worktree "
                             "add /tmp/ref 3cb5d83` and /tmp/ref/src), whole processes taking turns, instead of the "
                             "stored figure")
    args = parser.parse_args(argv)
    if args.quick:
        args.repeats, args.points, args.sweep_cases, args.serial_cases = 1, 100_000, 20, 10
    results = {"machine": machine(), "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
               "arguments": vars(args)}
    steps = [("tires", lambda: bench_tires(args.points, args.repeats)),
             ("maneuvers", lambda: bench_maneuvers(args.repeats)),
             ("engines", lambda: bench_engines(max(args.repeats, 3))),
             ("peer", (lambda: bench_peer(args.repeats)) if not args.skip_peer else None),
             ("plain", lambda: bench_plain(args.repeats)),
             ("sweep", (lambda: bench_sweep(args.sweep_cases, args.serial_cases, args.workers))
              if not args.skip_sweep else None),
             ("diagnosis", bench_diagnosis),
             ("issue19", lambda: bench_issue19(args.repeats, args.workers,
                                               20 if args.quick else args.issue19_sweep_cases, args.skip_diagnose,
                                               args.diagnose_reference))]
    if args.issue19:
        steps = [step for step in steps if step[0] == "issue19"]
    for name, step in steps:
        if step is None:
            continue
        start = time.perf_counter()
        print(f"[{name}] ...", file=sys.stderr, flush=True)
        results[name] = step()
        print(f"[{name}] {time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)
    text = table(results)
    print(text)
    results["table"] = text
    path = write_json(args.json, results)
    print(f"results written to {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
