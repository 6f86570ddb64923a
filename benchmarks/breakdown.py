"""Where a compiled ``simulate`` case's time goes, against the limit its right-hand side sets (issue 19).

Run from the repository root (not collected by pytest)::

    python benchmarks/breakdown.py [--repeats 7] [--sweep-cases 200] [--json out.json]

For two cases, the 10 s multi sine steer at rtol 1e-6 (the CommonRoad comparison's settings) and one
case of ``examples/sweeps/sine_steer_10000.toml`` at the manoeuvre's default tolerances:

1. **the right-hand side's own cost**: the compiled RHS called from a compiled loop (numba, no
   Python in between) over the case's own output samples, ns per evaluation, and the compiled
   forward-difference Jacobian per call (it evaluates the RHS ``n`` more times); with user-space
   instructions per evaluation where the kernel allows hardware counters
   (``benchmarks/perf_counters.py``), which do not move with the machine's load;
2. **evaluations per case**: every RHS evaluation, the Jacobians' finite-difference columns
   included (``common.rhs_evaluations``: the own loops count them in ``nfev``, odeint adds
   ``n + 1`` per Jacobian ``njev``), as ``simulate`` reports them;
3. **the limit**: evaluations x cost, i.e. the time the case would take if nothing but its
   right-hand side ran;
4. **the case's time broken down** (``SimulationResult.phase_s``): setup (manoeuvre, system,
   output grid), engine selection (packing the parameter record, finding the compiled function),
   integration = RHS limit + everything else inside the integrator (the callbacks: Python between
   the solver and the compiled code, the solver's own work), output signals, metrics, run attributes;
5. **a sweep's store**: the HDF5 results file alone per case (journal + columnar commits), and the
   batched sweep's per-case cost (``run_sweep``, ``--batch``) on ``--sweep-cases`` cases.

Everything is measured in one process; the ratios (case / limit) are what carries across machines.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from common import machine, rhs_evaluations, serial_case, sweep_subset, write_json  # noqa: E402
from perf_counters import Counters  # noqa: E402

PHASES = ("setup", "engine", "integrate", "signals", "metrics", "attrs")


def sweep_case_params() -> dict:
    """The manoeuvre parameters of the middle case of ``sine_steer_10000.toml``."""
    from vehsim.sweep import load_spec

    spec = load_spec(ROOT / "examples" / "sweeps" / "sine_steer_10000.toml")
    case = spec.cases[len(spec.cases) // 2]
    return {k.partition(".")[2]: v for k, v in case.params.items()
            if k.startswith("maneuver.") and k != "maneuver.name"}


def cases() -> dict:
    """``{label: (maneuver, tire, simulate keyword arguments)}`` of the cases broken down."""
    from vehsim.maneuvers import make_maneuver
    from vehsim.tires import make_tire

    tire = make_tire("multi")
    return {"10 s multi sine steer, rtol 1e-6": (make_maneuver("sine-steer"), tire, {"rtol": 1e-6}),
            "sweep case (sine_steer_10000 middle), default tolerances":
                (make_maneuver("sine-steer", **sweep_case_params()), tire, {})}


_LOOPS = {}


def _loops():
    """Compiled loops calling a compiled RHS given as an argument (first-class dispatcher); the
    Jacobian is the engine's own :func:`vehsim.vehicle.ode_compiled._fd_jacobian` of it."""
    if not _LOOPS:
        import numba
        from vehsim.vehicle import ode_compiled

        ode_compiled.compiled_loop("jacobian_at")        # makes the loops' helpers jitable
        fd_jacobian = ode_compiled._fd_jacobian

        @numba.njit
        def rhs_loop(rhs, ts, ys, record, dy, repeats):
            ok = True
            for _ in range(repeats):
                for k in range(ts.shape[0]):
                    ok = rhs(ts[k], ys[k], record, dy) and ok
            return ok

        @numba.njit
        def jac_loop(rhs, ts, ys, record, f0, J, repeats):
            ok = True
            for _ in range(repeats):
                for k in range(ts.shape[0]):
                    ok = rhs(ts[k], ys[k], record, f0) and ok
                    ok = fd_jacobian(rhs, ts[k], ys[k], f0, record, J) and ok
            return ok

        _LOOPS.update(rhs=rhs_loop, jac=jac_loop)
    return _LOOPS


def compiled_rhs(maneuver, tire, vehicle=None):
    """``(compiled rhs, parameter record, state layout, n states)`` of the case, as ``simulate`` builds it."""
    from vehsim.vehicle import VehicleParams
    from vehsim.vehicle.compiled import compile_system
    from vehsim.vehicle.road import resolve_road
    from vehsim.vehicle.two_track import TwoTrackSystem

    vehicle = VehicleParams() if vehicle is None else vehicle
    road = resolve_road(None, tire)
    prepared = maneuver.prepare(vehicle, road)
    system = TwoTrackSystem(vehicle, road, prepared)
    rhs = compile_system(system)
    if isinstance(rhs, str):
        raise RuntimeError(f"the case does not compile: {rhs}")
    return rhs._rhs, rhs.arrays[0], system.layout, rhs.n


def rhs_cost(maneuver, tire, result, repeats: int = 5, counters: bool = True) -> dict:
    """ns (and instructions) per compiled RHS evaluation and per compiled Jacobian, in a compiled loop
    over the case's own output samples ``result``."""
    rhs, record, layout, n = compiled_rhs(maneuver, tire)
    ts = np.ascontiguousarray(result.t, float)
    ys = np.ascontiguousarray(np.column_stack([result.states[name] for name in layout.names]))
    dy, J = np.empty(n), np.empty((n, n))
    loops = _loops()
    loops["rhs"](rhs, ts, ys, record, dy, 1)               # compile the loops for this RHS
    loops["jac"](rhs, ts, ys, record, dy, J, 1)
    inner = max(1, 20_000 // ts.size)
    inner_jac = max(1, inner // n)
    best = {"rhs": np.inf, "jac": np.inf, "rhs_cpu": np.inf, "jac_cpu": np.inf}
    for _ in range(repeats):
        for name, call, count in (("rhs", lambda: loops["rhs"](rhs, ts, ys, record, dy, inner), inner),
                                  ("jac", lambda: loops["jac"](rhs, ts, ys, record, dy, J, inner_jac), inner_jac)):
            start, cpu = time.perf_counter(), time.thread_time()
            call()
            best[name] = min(best[name], (time.perf_counter() - start) / (count * ts.size))
            best[name + "_cpu"] = min(best[name + "_cpu"], (time.thread_time() - cpu) / (count * ts.size))
    best_rhs, best_jac = best["rhs"], best["jac"]
    out = {"states": n, "samples": int(ts.size), "rhs_ns": best_rhs * 1e9, "rhs_cpu_ns": best["rhs_cpu"] * 1e9,
           "jacobian_ns": best_jac * 1e9, "jacobian_cpu_ns": best["jac_cpu"] * 1e9,
           "jacobian_over_rhs": best["jac_cpu"] / best["rhs_cpu"]}
    if counters and Counters.available():
        c = Counters()
        with c:
            loops["rhs"](rhs, ts, ys, record, dy, inner)
        out["rhs_instructions"] = c.values["instructions"] / (inner * ts.size)
        out["rhs_cycles"] = c.values["cycles"] / (inner * ts.size)
        c.close()
    return out


@contextlib.contextmanager
def phases_in_cpu_time():
    """``simulate``'s ``phase_s`` in this thread's CPU time (``PHASE_CLOCK``) inside the block."""
    module = importlib.import_module("vehsim.vehicle.simulate")
    clock, module.PHASE_CLOCK = module.PHASE_CLOCK, time.thread_time
    try:
        yield
    finally:
        module.PHASE_CLOCK = clock


def breakdown(maneuver, tire, kwargs, repeats: int = 7, counters: bool = True) -> dict:
    """One case: best-of-``repeats`` ``simulate`` with its phases, the RHS cost, the limit and the rest."""
    from vehsim.vehicle import simulate

    with phases_in_cpu_time():
        return _breakdown(simulate, maneuver, tire, kwargs, repeats, counters)


def _breakdown(simulate, maneuver, tire, kwargs, repeats, counters):
    simulate(maneuver, tire=tire, contributions=False, **kwargs)          # compile / load, warm up
    runs = []
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.thread_time()
        result = simulate(maneuver, tire=tire, contributions=False, **kwargs)
        runs.append((time.perf_counter() - start, time.thread_time() - cpu, result))
    wall = min(r[0] for r in runs)
    _, cpu, result = min(runs, key=lambda r: r[1])          # the run least disturbed by other jobs
    phases = {name: float(result.phase_s.get(name, np.nan)) for name in PHASES}
    cost = rhs_cost(maneuver, tire, result, counters=counters)
    n = cost["states"]
    njev = int(getattr(result, "njev", 0))
    evaluations = rhs_evaluations(result, n)
    limit_s = evaluations * cost["rhs_ns"] * 1e-9
    limit_cpu_s = evaluations * cost["rhs_cpu_ns"] * 1e-9
    out = {"engine": result.attrs.get("engine"), "method": result.attrs.get("method"), "rtol": result.attrs.get("rtol"),
           "wall_s": wall, "cpu_s": cpu, "nfev": int(result.nfev), "njev": njev,
           "rhs_evaluations": evaluations, **cost, "limit_s": limit_s, "limit_cpu_s": limit_cpu_s,
           "phases_s": phases, "integrate_outside_rhs_s": phases["integrate"] - limit_cpu_s,
           "other_s": cpu - sum(phases.values()),
           "case_over_limit": wall / limit_s, "case_cpu_over_limit_cpu": cpu / limit_cpu_s,
           "integrate_over_limit": phases["integrate"] / limit_cpu_s}
    return out


def store_per_case(cases: int = 2000, batch: int = 500) -> dict:
    """The HDF5 results store alone (journal + columnar commits) per case, for ``cases`` sine-steer cases."""
    from vehsim.sweep import SweepStore
    from vehsim.sweep.cases import CaseResult

    spec = sweep_subset(cases, "sine_steer_10000.toml")
    metrics = {name: 1.0 + i for i, name in enumerate(("peak_lateral_accel_mps2", "peak_yaw_rate_radps",
                                                      "peak_sideslip_rad", "final_speed_mps",
                                                      "final_lateral_position_m", "rhs_evaluations_count"))}
    all_cases = spec.cases
    with tempfile.TemporaryDirectory() as tmp:
        start, cpu = time.perf_counter(), time.thread_time()
        with SweepStore(Path(tmp) / "store.h5") as store:
            store.set_spec(spec)
            for i in range(0, len(all_cases), batch):
                store.add_many([(c, CaseResult(c.key, c.index, "done", metrics=dict(metrics), units={}))
                                for c in all_cases[i:i + batch]])
        wall, cpu = time.perf_counter() - start, time.thread_time() - cpu
    return {"cases": len(all_cases), "wall_s": wall, "ms_per_case": wall / len(all_cases) * 1e3,
            "cpu_ms_per_case": cpu / len(all_cases) * 1e3}


def sweep_per_case(cases: int, workers: int = 1, batch: int = 500) -> dict:
    """A batched sine-steer sweep of ``cases`` cases through ``run_sweep``: wall time per case."""
    from vehsim.sweep import run_sweep

    spec = sweep_subset(cases, "sine_steer_10000.toml")
    with tempfile.TemporaryDirectory() as tmp:
        report = run_sweep(spec, Path(tmp) / "sweep.h5", workers=workers, progress=False,
                           batch_size=min(batch, cases))
    return {"cases": report.total, "workers": report.workers, "batch": min(batch, cases), "wall_s": report.wall_s,
            "ms_per_case": report.wall_s / report.total * 1e3, "failed": report.failed}


def loop_shares(cases: int = 500, serial_cases: int = 50) -> dict:
    """Where a sweep case's core time goes, serial against batched, and what that allows: the
    batch's compiled loop (``bdf_batch``, one thread as in a sweep worker) against the Python per
    car around it, and one serial ``simulate``'s integration against the rest of it, CPU time per
    case on evenly spaced cases of ``sine_steer_10000.toml``.

    With ``w`` workers the wall time per case is at least (loop + Python per car) / ``w``; the
    ratio to serial is therefore at least that over the serial case's CPU time, however the rest
    (start-up, coordinator, store) shrinks."""
    import cProfile
    import pstats

    from vehsim.sweep.cases import run_maneuver_batch
    from vehsim.vehicle import simulate
    from vehsim.vehicle.threads import limit_loop_threads

    limit_loop_threads(1)
    picked = list(sweep_subset(cases, "sine_steer_10000.toml").cases)
    run_maneuver_batch(picked[:20])                                   # compile / load, warm up
    start = time.thread_time()
    run_maneuver_batch(picked)
    batch_s = time.thread_time() - start
    profile = cProfile.Profile(timer=time.thread_time)
    profile.enable()
    run_maneuver_batch(picked)
    profile.disable()
    loop_s = sum(row[2] for key, row in pstats.Stats(profile).stats.items() if key[2] == "bdf_batch")
    serial, integrate, cache = [], [], {}
    with phases_in_cpu_time():
        for case in picked[::max(1, len(picked) // serial_cases)]:
            maneuver, kwargs = serial_case(case, cache)
            simulate(maneuver, **kwargs)
            start = time.thread_time()
            result = simulate(maneuver, **kwargs)
            serial.append(time.thread_time() - start)
            integrate.append(result.phase_s["integrate"])
    n = len(picked)
    batch_case, loop_case = batch_s / n, loop_s / n
    serial_s = float(np.mean(serial))
    return {"cases": n, "serial_cases": len(serial), "batch_cpu_ms_per_case": 1e3 * batch_case,
            "batch_loop_cpu_ms_per_case": 1e3 * loop_case, "batch_python_cpu_ms_per_case": 1e3 * (batch_case - loop_case),
            "serial_cpu_ms_per_case": 1e3 * serial_s, "serial_integrate_cpu_ms_per_case": 1e3 * float(np.mean(integrate)),
            "bound_ratio_two_workers": batch_case / (2 * serial_s),
            "bound_ratio_two_workers_free_loop": (batch_case - loop_case) / (2 * serial_s)}


def report(results: dict) -> str:
    m = results["machine"]
    lines = [f"Breakdown of a compiled simulate case on {m['cpu']} ({m['cores']} cores)", ""]
    for label, row in results["cases"].items():
        lines.append(f"{label}: {row['engine']} engine, {row['method']}, rtol {row['rtol']:g}")
        lines.append(f"  RHS in a compiled loop: {row['rhs_ns']:.0f} ns/evaluation wall, {row['rhs_cpu_ns']:.0f} ns CPU"
                     + (f" ({row['rhs_instructions']:.0f} instructions, {row['rhs_cycles']:.0f} cycles)"
                        if "rhs_instructions" in row else "")
                     + f"; Jacobian {row['jacobian_cpu_ns'] / 1e3:.1f} us CPU ({row['jacobian_over_rhs']:.1f} RHS), "
                       f"{row['states']} states")
        lines.append(f"  evaluations per case: {row['rhs_evaluations']} RHS evaluations, {row['njev']} Jacobians' "
                     f"{row['states']} columns each included (nfev {row['nfev']})")
        lines.append(f"  limit (evaluations x cost): {row['limit_s'] * 1e3:.2f} ms wall, {row['limit_cpu_s'] * 1e3:.2f} ms "
                     f"CPU; the case: best {row['wall_s'] * 1e3:.2f} ms wall ({row['case_over_limit']:.2f}x), "
                     f"{row['cpu_s'] * 1e3:.2f} ms CPU ({row['case_cpu_over_limit_cpu']:.2f}x the limit)")
        ph = row["phases_s"]
        lines.append("  phases of the least disturbed run [ms]: " + ", ".join(f"{k} {1e3 * ph[k]:.2f}" for k in PHASES)
                     + f", rest {1e3 * row['other_s']:.2f}")
        lines.append(f"  integrate = RHS limit {row['limit_cpu_s'] * 1e3:.2f} + outside the RHS (solver, callbacks) "
                     f"{row['integrate_outside_rhs_s'] * 1e3:.2f} ms ({row['integrate_over_limit']:.2f}x the limit)")
        lines.append("")
    if "store" in results:
        s = results["store"]
        lines.append(f"Sweep store alone (HDF5 journal + commits): {s['ms_per_case']:.3f} ms/case wall, "
                     f"{s['cpu_ms_per_case']:.3f} ms CPU ({s['cases']} cases)")
    if "sweep" in results:
        s = results["sweep"]
        limit = next(iter(r for k, r in results["cases"].items() if k.startswith("sweep")), None)
        ratio = f" = {s['ms_per_case'] / (1e3 * limit['limit_cpu_s']):.2f}x the sweep case's RHS limit" if limit else ""
        lines.append(f"Batched sweep ({s['cases']} cases, --batch {s['batch']}, {s['workers']} worker(s)): "
                     f"{s['ms_per_case']:.2f} ms/case wall{ratio}")
    if "shares" in results:
        s = results["shares"]
        lines.append(f"Serial against batched, CPU per case ({s['cases']} cases; serial on {s['serial_cases']}): serial "
                     f"simulate {s['serial_cpu_ms_per_case']:.3f} ms (integration {s['serial_integrate_cpu_ms_per_case']:.3f}); "
                     f"batch {s['batch_cpu_ms_per_case']:.3f} ms = compiled loop {s['batch_loop_cpu_ms_per_case']:.3f} + "
                     f"Python per car {s['batch_python_cpu_ms_per_case']:.3f}")
        lines.append(f"  so 2 workers give at least {s['bound_ratio_two_workers']:.3f}x serial per case "
                     f"({s['bound_ratio_two_workers_free_loop']:.3f}x with a loop that cost nothing)")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="issue 19: the compiled case against its right-hand side's limit")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--sweep-cases", type=int, default=200, help="cases of the batched sweep (0: skip)")
    parser.add_argument("--json", default=None, help="also write the figures as JSON (atomically)")
    parser.add_argument("--shares-only", action="store_true",
                        help="only the serial-against-batched shares of a sweep case's CPU time (loop_shares)")
    args = parser.parse_args(argv)
    results = {"machine": machine(), "cases": {}}
    if not args.shares_only:
        for label, (maneuver, tire, kwargs) in cases().items():
            results["cases"][label] = breakdown(maneuver, tire, kwargs, args.repeats)
        results["store"] = store_per_case()
        if args.sweep_cases:
            results["sweep"] = sweep_per_case(args.sweep_cases)
    results["shares"] = loop_shares()
    text = report(results)
    print(text)
    if args.json:
        write_json(args.json, {**results, "table": text})
    return 0


if __name__ == "__main__":
    sys.exit(main())
