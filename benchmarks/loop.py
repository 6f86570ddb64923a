"""The engines' own integration loop (issue 19): candidates, batch and replays, in one process.

Run from the repository root (not collected by pytest)::

    nice -n 10 python benchmarks/loop.py [--json benchmarks/loop_results.json] [--cases 200] [--repeats 5]

Measures (wall and CPU seconds; the ratios are what counts on a shared machine):

1. candidates on the 10 s multi sine steer (50 km/h) and the slip-controlled stop from 50 km/h,
   right-hand side compiled: evaluations, steps and solver time of the compiled BDF and RODAS4
   loops, of scipy's LSODA through odeint (the loop before issue 19) and of scipy's RK45
   (Dormand-Prince 5(4); evaluations only, it is stability bound), each at rtol 1e-4 and 1e-6, and
   the largest yaw-rate / speed error against a converged run (LSODA rtol 1e-10);
2. the batch: ``simulate_batch`` of ``--cases`` sine steers of the 10,000-case sweep's grid on the
   compiled loop with 1 and 2 threads against serial ``simulate`` of the same cases (per case);
3. replays: the fixed-grid ROS2 replay of the shipped 25 mm runs, the loop before issue 19
   (central differences, the RHS as an argument) against the generated one, one by one and five
   parameter copies in one call (``replay_many_on_grid``), and the sensitivity noise: the
   forward-difference Jacobian (step 1e-3 in the unit cube, the columns of
   ``benchmarks/vehicle_verdicts.py``) with every input times (1 + 1e-9 e), ``|dJ| / |J|``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import evaluations, write_json  # noqa: E402


def timed(fn, repeats):
    """(best wall, its CPU time, result) of ``repeats`` calls."""
    best = (np.inf, np.inf, None)
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        w, c = time.perf_counter() - w, time.process_time() - c
        if w < best[0]:
            best = (w, c, out)
    return best


def candidates(repeats):
    from scipy.integrate import solve_ivp
    from vehsim.maneuvers import make_maneuver
    from vehsim.tires import make_tire
    from vehsim.vehicle.compiled import compile_system
    from vehsim.vehicle.integrate import integrate
    from vehsim.vehicle.params import VehicleParams
    from vehsim.vehicle.road import resolve_road
    from vehsim.vehicle.two_track import TwoTrackSystem

    out = {}
    for label, maneuver, state in (("sine-steer 10 s", make_maneuver("sine-steer"), "yaw_rate"),
                                   ("brake slip-control 50 km/h", make_maneuver("brake"), "vx")):
        vehicle = VehicleParams()
        road = resolve_road(None, make_tire("multi"))
        prepared = maneuver.prepare(vehicle, road)
        system = TwoTrackSystem(vehicle, road, prepared)
        rhs = compile_system(system)
        y0 = system.initial_state(prepared.initial_speed_mps)
        t_end = float(prepared.duration_s)
        t_eval = np.arange(0.0, t_end + 0.005, 0.01)
        t_eval = t_eval[t_eval <= t_end]
        max_step = float(getattr(prepared, "max_step_s", np.inf))
        k = system.layout.index(state)
        stop = [e for e in prepared.events()]

        class Event:                   # the standstill on the flat state (scipy's events)
            terminal, direction = True, -1.0

            def __call__(self, t, y):
                return y[0] - stop[0].function.stop_speed_mps
        events = [Event()] if stop else None
        ref = integrate(rhs, (0.0, t_end), y0, "LSODA", t_eval, events=events, rtol=1e-10, atol=1e-12,
                        max_step=max_step)
        rows = {}
        for rtol in (1e-4, 1e-6):
            for method in ("bdf", "rodas4", "odeint", "RK45"):
                if method == "odeint" and events:
                    method = "LSODA"
                if method == "RK45" and events:
                    rows[f"RK45/{rtol:g}"] = {"nfev": None, "note": "not run: stability bound near standstill "
                                              "(730,000 evaluations measured for the stop, issue 19)"}
                    continue
                integrate(rhs, (0.0, t_end), y0, method, t_eval, events=events, rtol=rtol, atol=1e-7, max_step=max_step)
                rhs.nfev = rhs.njev = 0
                wall, cpu, sol = timed(lambda: integrate(rhs, (0.0, t_end), y0, method, t_eval, events=events, rtol=rtol,
                                                         atol=1e-7, max_step=max_step), 1 if method == "RK45" else repeats)
                n = min(sol.y.shape[1], ref.y.shape[1])
                error = float(np.max(np.abs(sol.y[k, :n] - ref.y[k, :n])) / np.max(np.abs(ref.y[k])))
                nfev = evaluations(method, sol.nfev, getattr(sol, "njev", 0), len(y0))
                rows[f"{method}/{rtol:g}"] = {"nfev_with_jacobian_columns": nfev, "steps": getattr(sol, "steps", None),
                                              "wall_ms": round(1e3 * wall, 3), "cpu_ms": round(1e3 * cpu, 3),
                                              "max_rel_error": float(f"{error:.3g}")}
                print(label, method, rtol, rows[f"{method}/{rtol:g}"], flush=True)
        out[label] = rows
    return out


def batch(cases, repeats):
    import numba
    from vehsim.maneuvers import make_maneuver
    from vehsim.vehicle import simulate
    from vehsim.vehicle.batch import simulate_batch

    rng = np.random.default_rng(19)
    maneuvers = [make_maneuver("sine-steer", amplitude_deg=float(a), frequency_hz=float(f), speed_kmh=float(v))
                 for a, f, v in zip(rng.choice(np.linspace(1.0, 5.5, 20), cases),
                                    rng.choice(np.linspace(0.2, 1.1, 20), cases),
                                    rng.choice(np.linspace(30.0, 75.0, 25), cases))]
    simulate_batch(maneuvers[:4], tire="multi", contributions=False)       # compile / load
    out = {"cases": cases}
    wall, cpu, singles = timed(lambda: [simulate(m, tire="multi", contributions=False) for m in maneuvers], 1)
    out["serial_simulate_ms_per_case"] = {"wall": 1e3 * wall / cases, "cpu": 1e3 * cpu / cases}
    for threads in (1, 2):
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        wall, cpu, runs = timed(lambda: simulate_batch(maneuvers, tire="multi", contributions=False), repeats)
        out[f"batch_{threads}_threads_ms_per_case"] = {"wall": 1e3 * wall / cases, "cpu": 1e3 * cpu / cases,
                                                       "engine": runs[0].attrs["engine"]}
    out["max_abs_yaw_rate_difference_batch_vs_serial"] = float(max(
        np.max(np.abs(a.states["yaw_rate"] - b.states["yaw_rate"])) for a, b in zip(runs, singles)))
    out["ratio_batch_2_threads_over_serial_wall"] = (out["batch_2_threads_ms_per_case"]["wall"]
                                                     / out["serial_simulate_ms_per_case"]["wall"])
    print("batch", json.dumps(out), flush=True)
    return out


def replay_bench(repeats):
    from vehicle_verdicts import NAMES, perturbed
    from vehsim.analysis import replay_grid as rg
    from vehsim.analysis.candidates import Condition, add_candidates, get_candidates, model_builder
    from vehsim.analysis.vehicle_fit import VehicleFitProblem
    from vehsim.measurements.vehicle_tests import read_vehicle_test

    data = HERE.parent / "src" / "vehsim" / "data" / "measurements"
    tests = [read_vehicle_test(p) for p in sorted(data.glob("vt_*_25mm.csv"))]
    builder = add_candidates(model_builder("double"), get_candidates(["snow_braking"], ()))
    out = {}
    for test in tests:
        tire = builder(Condition(*test.condition))
        system, prepared, f, _, _ = rg._system(test, tire, "numba")
        y0 = system.initial_state(prepared.initial_speed_mps)
        args = (float(prepared.step_s), len(prepared.steer_rad), rg.grid_substeps(test), rg.GAMMA, rg.JAC_STEP)  # the old loop
        old = rg._ros2_compiled()
        old(f._rhs, f.arrays[0], y0, *args)
        w_old, c_old, _ = timed(lambda: old(f._rhs, f.arrays[0], y0, *args), repeats)
        rg.replay_on_grid(test, tire, engine="numba")
        w_new, c_new, _ = timed(lambda: rg.replay_on_grid(test, tire, engine="numba"), repeats)
        copies = [tire] + [tire.with_parameters({k: v[0] * (1 + 1e-3)})
                           for k, v in list(tire.fit_parameters().items())[:4]]
        rg.replay_many_on_grid(test, copies, engine="numba")
        w_many, c_many, many = timed(lambda: rg.replay_many_on_grid(test, copies, engine="numba"), repeats)
        singles = [rg.replay_on_grid(test, c, engine="numba") for c in copies]
        out[test.name] = {"loop_before_ms": 1e3 * w_old, "loop_before_cpu_ms": 1e3 * c_old, "replay_now_ms": 1e3 * w_new,
                          "replay_now_cpu_ms": 1e3 * c_new, "many_per_copy_ms": 1e3 * w_many / len(copies),
                          "many_per_copy_cpu_ms": 1e3 * c_many / len(copies),
                          "many_equals_single": all(np.array_equal(a.states["vx"], b.states["vx"])
                                                    for a, b in zip(many, singles))}
        print("replay", test.name, out[test.name], flush=True)

    def jacobian(runs, h=1e-3):
        prob = VehicleFitProblem(runs, builder, engine="numba")
        lo, hi = prob.bounds(NAMES)
        v0 = prob.defaults() | {"snow_braking.scale": 4.0}
        base = prob.predict(v0)
        points = [v0 | {k: v0[k] + h * (hi[j] - lo[j])} for j, k in enumerate(NAMES)]
        prob.prefetch(points)
        return np.column_stack([(prob.predict(p) - base) / h for p in points])
    J = jacobian(tests)
    Jp = jacobian([perturbed(t, 7 + i) for i, t in enumerate(tests)])
    out["noise_perturbed_inputs_dJ_over_J"] = [float(f"{x:.2g}") for x in
                                               np.linalg.norm(Jp - J, axis=0) / np.linalg.norm(J, axis=0)]
    out["noise_columns"] = NAMES
    print("noise", out["noise_perturbed_inputs_dJ_over_J"], flush=True)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", default=None)
    parser.add_argument("--cases", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--only", default="candidates,batch,replays")
    args = parser.parse_args()
    from common import machine
    result = {"machine": machine()}
    parts = args.only.split(",")
    if "candidates" in parts:
        result["candidates"] = candidates(args.repeats)
    if "batch" in parts:
        result["batch"] = batch(args.cases, args.repeats)
    if "replays" in parts:
        result["replays"] = replay_bench(args.repeats)
    if args.json:
        write_json(args.json, result)


if __name__ == "__main__":
    main()
