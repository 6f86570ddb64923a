"""Benchmark: are vehicle verdicts stable and right? (issue 14). Not collected by pytest.

1. Sensitivity noise on the shipped 25 mm runs (``vt_*_25mm.csv``): the forward-difference
   Jacobian (step 1e-3 in the unit cube, parameters ``snow_braking.scale``, rubber-snow mu and
   C_x, snow-snow C_y, at the defaults with scale 4) computed by each replay method, and again
   with every input value multiplied by (1 + 1e-9 e), e standard normal, and on the other engine
   (numpy, on the sine steer). Reported: the relative change of each column, ``|dJ| / |J|``
   (a method that does not amplify rounding changes by ~1e-9), and seconds per replay.
   Methods: LSODA (odeint) at rtol 1e-5 (the replay's default until issue 14), LSODA at 1e-9
   (tolerance tied to the step), and the fixed-grid ROS2 replay (:mod:`vehsim.analysis.replay_grid`).
2. Verdicts of ``diagnose_vehicle`` on the shipped set (4 runs, base double, default candidates)
   and on a heterogeneous set (7 runs, every one a different manoeuvre: mild, hard and
   locked-wheel braking, a drive-off, sine steers at 1 and 2 Hz, a step steer; truth base single
   plus the snow-snow brush; base single, default candidates), on the numba engine as read and
   with perturbed inputs (with ``--blas-threads 1,2`` each with 1 and with 2 BLAS threads), and with
   ``--numpy`` also on the numpy engine (~30x slower; hours for
   these sets on a shared machine). The heterogeneous set is made by
   :func:`vehsim.analysis.vehicle_synthetic.make_vehicle_tests`, i.e. with vehsim's own
   two-track and brush (not an independent generator: see the issue-14 report).

    /work/venv/bin/python benchmarks/vehicle_verdicts.py [--skip-noise] [--numpy | --engines numba,numpy]
        [--sets shipped,heterogeneous] [--progress FILE.jsonl] [--blas-threads 1,2]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from common import machine  # benchmarks/common.py (the script's folder is on sys.path)
from vehsim.analysis.candidates import add_candidates, get_candidates, model_builder
from vehsim.analysis.vehicle_diagnosis import diagnose_vehicle
from vehsim.analysis.vehicle_fit import VehicleFitProblem
from vehsim.analysis.vehicle_synthetic import HETEROGENEOUS_RUNS, make_vehicle_tests
from vehsim.measurements.vehicle import VehicleMeasurements
from vehsim.measurements.vehicle_tests import read_vehicle_test

DATA = Path(__file__).resolve().parents[1] / "src" / "vehsim" / "data" / "measurements"
NAMES = ["snow_braking.scale", "rubber_snow.mu_kinetic", "rubber_snow.stiffness_x_per_load",
         "snow_snow.stiffness_y_per_load"]


def perturbed(test, seed):
    """``test`` with every input and measured value times (1 + 1e-9 e) (time kept)."""
    rng = np.random.default_rng(seed)
    cols = {k: (np.asarray(v, float) * (1 + 1e-9 * rng.standard_normal(len(v))) if k != "time_s" else v)
            for k, v in test.data.columns.items()}
    torque = None if test.torque is None else test.torque * (1 + 1e-9 * rng.standard_normal(test.torque.shape))
    return dataclasses.replace(test, data=VehicleMeasurements(cols, test.data.source), torque=torque)


def jacobian(tests, engine, integrator, rtol, h=1e-3):
    builder = add_candidates(model_builder("double"), get_candidates(["snow_braking"], ()))
    prob = VehicleFitProblem(tests, builder, engine=engine, integrator=integrator, rtol=rtol)
    lo, hi = prob.bounds(NAMES)
    v0 = prob.defaults() | {"snow_braking.scale": 4.0}
    prob.predict(v0)                       # compile
    prob._cache.clear()
    prob.replays, start = 0, time.perf_counter()
    base = prob.predict(v0)
    J = np.empty((prob.n, len(NAMES)))
    for j, k in enumerate(NAMES):
        J[:, j] = (prob.predict(v0 | {k: v0[k] + h * (hi[j] - lo[j])}) - base) / h
    return J, base, (time.perf_counter() - start) / prob.replays


def sensitivity_noise():
    tests = [read_vehicle_test(p) for p in sorted(DATA.glob("vt_*_25mm.csv"))]
    sine = [t for t in tests if t.kind == "steering"]
    out = {}
    for label, integrator, rtol in (("lsoda_rtol_1e-5", "lsoda", 1e-5), ("lsoda_rtol_1e-9", "lsoda", 1e-9),
                                    ("ros2_grid", "grid", None)):
        J, base, s_numba = jacobian(tests, "numba", integrator, rtol)
        Jp, basep, _ = jacobian([perturbed(t, 7 + i) for i, t in enumerate(tests)], "numba", integrator, rtol)
        Jn, basen, s_numpy = jacobian(sine, "numpy", integrator, rtol)
        Js, bases, _ = jacobian(sine, "numba", integrator, rtol)
        out[label] = {
            "perturbed_inputs_dJ_over_J": [float(f"{x:.2g}") for x in np.linalg.norm(Jp - J, axis=0)
                                           / np.linalg.norm(J, axis=0)],
            "numpy_vs_numba_dJ_over_J": [float(f"{x:.2g}") for x in np.linalg.norm(Jn - Js, axis=0)
                                         / np.linalg.norm(Js, axis=0)],
            "numpy_vs_numba_replay_max_noise_units": float(f"{np.max(np.abs(basen - bases)):.2g}"),
            "s_per_replay_numba": round(s_numba, 4), "s_per_replay_numpy": round(s_numpy, 3),
        }
        print(label, json.dumps(out[label]), flush=True)
    return {"columns": NAMES, "methods": out}


def summary(report, seconds):
    return {"missing_effect": report["missing_effect"], "ambiguous_with": report["ambiguous_with"],
            "nothing_missing": report["nothing_missing"], "verdict": report["verdict"],
            "base_cv": report["base_cv_rmse"], "base_transfer_cv": report["base_transfer_cv_rmse"],
            "noise_floor": report["noise_floor"], "convergence": report["convergence"],
            "candidates": {c["effect"]: {"rmse": c["rmse"], "cv": c["cv_rmse"], "transfer_cv": c["transfer_cv_rmse"],
                                         "block_t": c["cv_block_t"], "significant": c["significant"],
                                         "explains": c["explains"], "params": c["params"]}
                           for c in report["candidates"]},
            "replays": report["replays"], "seconds": round(seconds, 1)}


def blas_limit(threads):
    """A context limiting every loaded BLAS to ``threads`` threads (None: the process's own count).
    Since round 7 of issue 19, ``diagnose_vehicle`` runs on one BLAS thread as a whole
    (:func:`vehsim.analysis.blas_threads.on_one_blas_thread`), so this count no longer reaches the
    diagnosis: the rows with 2 threads in docs/vehicle-diagnosis.md were measured before that (and
    gave the same verdicts)."""
    import contextlib
    if threads is None:
        return contextlib.nullcontext()
    from threadpoolctl import ThreadpoolController
    return ThreadpoolController().limit(limits=int(threads), user_api="blas")


def verdicts(name, tests, base, engines, progress=None, label_filter=("as_read", "perturbed"), blas=(None,)):
    """Diagnose ``tests`` per engine as read and perturbed, with each BLAS thread count of ``blas``
    (key ``engine/label`` for the process's own count, ``engine/label/blasN`` for N threads); with
    ``progress`` (a JSON-lines file) each finished diagnosis is appended and skipped on a rerun (the
    run is resumable)."""
    done = {}
    if progress is not None and Path(progress).exists():
        for line in Path(progress).read_text().splitlines():
            entry = json.loads(line)
            done[entry["set"], entry["key"]] = entry["summary"]
    out = {}
    for engine in engines:
        for label, threads in [(lb, th) for lb in label_filter for th in blas]:
            key = f"{engine}/{label}" + ("" if threads is None else f"/blas{threads}")
            if (name, key) in done:
                out[key] = done[name, key]
                continue
            runs = tests if label == "as_read" else [perturbed(t, 101 + i) for i, t in enumerate(tests)]
            start = time.perf_counter()
            with blas_limit(threads):
                report = diagnose_vehicle(runs, base, starts=1, engine=engine).to_dict()
            out[key] = summary(report, time.perf_counter() - start)
            print(name, key, json.dumps(out[key]), flush=True)
            if progress is not None:
                with open(progress, "a") as f:
                    f.write(json.dumps({"set": name, "key": key, "summary": out[key]}) + "\n")
    keys = list(out)
    same = all((out[k]["missing_effect"], out[k]["ambiguous_with"], out[k]["nothing_missing"])
               == (out[keys[0]]["missing_effect"], out[keys[0]]["ambiguous_with"], out[keys[0]]["nothing_missing"])
               for k in keys)
    return {"runs": [t.name for t in tests], "base": base, "results": out, "identical_verdicts": same}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--skip-noise", action="store_true")
    parser.add_argument("--numpy", action="store_true", help="also diagnose on the numpy engine (slow)")
    parser.add_argument("--sets", default="shipped,heterogeneous")
    parser.add_argument("--engines", default=None, help="comma-separated engines (overrides --numpy)")
    parser.add_argument("--progress", default=None, help="JSON-lines file: finished diagnoses, skipped on a rerun")
    parser.add_argument("--blas-threads", default="", help="comma-separated BLAS thread counts, e.g. 1,2 "
                        "(default: the process's own)")
    parser.add_argument("--labels", default="as_read,perturbed", help="comma-separated inputs to diagnose: "
                        "as_read, perturbed (default both)")
    args = parser.parse_args()
    blas = tuple(int(x) for x in args.blas_threads.split(",") if x) or (None,)
    labels = tuple(x for x in args.labels.split(",") if x)
    if not labels or set(labels) - {"as_read", "perturbed"}:
        parser.error(f"--labels takes as_read and/or perturbed, not {args.labels!r}")
    engines = args.engines.split(",") if args.engines else ["numba"] + (["numpy"] if args.numpy else [])
    result = {"machine": machine()}
    if not args.skip_noise:
        result["sensitivity_noise"] = sensitivity_noise()
    sets = args.sets.split(",")
    if "shipped" in sets:
        shipped = [read_vehicle_test(p) for p in sorted(DATA.glob("vt_*.csv"))]
        result["shipped"] = verdicts("shipped", shipped, "double", engines, args.progress, labels, blas)
    if "heterogeneous" in sets:
        with tempfile.TemporaryDirectory() as tmp:
            paths = make_vehicle_tests(tmp, "snow_snow", None, base="single", runs=HETEROGENEOUS_RUNS, seed=14,
                                       prefix="h_")
            tests = [read_vehicle_test(p) for p in paths]
        result["heterogeneous"] = verdicts("heterogeneous", tests, "single", engines, args.progress, labels,
                                           blas)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
