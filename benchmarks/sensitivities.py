"""Benchmark: sensitivity copies against independent replays for the vehicle fits' Jacobians (issue 19).

A Jacobian column of a vehicle fit was the forward difference of two independent fixed-grid ROS2
replays (:mod:`vehsim.analysis.replay_grid`); now it is the difference of a sensitivity copy,
integrated with the base replay's step matrices (:func:`vehsim.vehicle.ode_compiled.ros2_grid_frozen`),
and the base (:meth:`vehsim.analysis.vehicle_fit.VehicleFitProblem.copy_predictions`). On the shipped
25 mm runs, the columns of ``benchmarks/vehicle_verdicts.py`` (``snow_braking.scale``, rubber-snow
mu and C_x, snow-snow C_y, at the defaults with scale 4), both ways in one process:

1. right-hand-side evaluations per input sample, counted on the numpy engine (every column of
   every call of the system's right-hand side) for a replay, a replay that keeps its matrices and a
   copy, on the first 0.3 s of the sine steer;
2. CPU seconds per Jacobian (4 columns, base replay included; best of ``--repeats``), numba;
3. the noise: ``|dJ| / |J|`` per column with every input times (1 + 1e-9 e) (numba, all runs) and
   between the engines (numpy against numba, the sine steer), at the fits' step
   :data:`~vehsim.analysis.vehicle_fit.DIFF_STEP` and at 1e-3;
4. the copies' columns against the independent replays' (relative, per column), and both against
   the same columns on a 16x finer grid (the copies' error is O(h): the held matrix misses the
   stiff modes' change with the parameter).

    nice -n 10 python benchmarks/sensitivities.py [--json FILE] [--repeats 3] [--skip-numpy]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import machine, write_json
from vehicle_verdicts import NAMES, perturbed

from vehsim.analysis.candidates import (
    Condition,
    add_candidates,
    get_candidates,
    model_builder,
)
from vehsim.analysis.vehicle_fit import DIFF_STEP, VehicleFitProblem
from vehsim.measurements.vehicle import VehicleMeasurements
from vehsim.measurements.vehicle_tests import read_vehicle_test

DATA = HERE.parent / "src" / "vehsim" / "data" / "measurements"
BUILDER = add_candidates(model_builder("double"), get_candidates(["snow_braking"], ()))


def _short(test, seconds):
    n = int(np.sum(test.time <= seconds))
    cols = {k: np.asarray(v)[:n] for k, v in test.data.columns.items()}
    torque = None if test.torque is None else test.torque[:, :n]
    return dataclasses.replace(test, data=VehicleMeasurements(cols, test.data.source), torque=torque)


def jacobian(tests, engine, mode, h):
    """``(J, cpu seconds)``: the 4 columns at the defaults (scale 4), base replay included."""
    prob = VehicleFitProblem(tests, BUILDER, engine=engine, sensitivities=mode)
    lo, hi = prob.bounds(NAMES)
    v0 = prob.defaults() | {"snow_braking.scale": 4.0}
    points = [v0 | {k: v0[k] + h * (hi[j] - lo[j])} for j, k in enumerate(NAMES)]
    start = time.process_time()
    if mode == "copies":
        base, preds = prob.copy_predictions(v0, points)
    else:
        base = prob.predict(v0)
        prob.prefetch(points)
        preds = [prob.predict(p) for p in points]
    cpu = time.process_time() - start
    return np.column_stack([(p - base) / h for p in preds]), cpu


def _rel(A, B):
    return [float(f"{x:.2g}") for x in np.linalg.norm(A - B, axis=0) / np.linalg.norm(B, axis=0)]


def evaluations(sine):
    """RHS evaluations per sample on the numpy engine (columns of every right-hand-side call)."""
    from vehsim.analysis import replay_grid as rg
    from vehsim.vehicle.two_track import TwoTrackSystem
    test = _short(sine, 0.3)
    tire = BUILDER(Condition(*test.condition))
    copy = tire.with_parameters({NAMES[0]: 4.0})
    count = [0]
    original = TwoTrackSystem.evaluate

    def counted(self, t, y, **kw):
        count[0] += 1 if np.ndim(y) == 1 else np.shape(y)[1]
        return original(self, t, y, **kw)

    TwoTrackSystem.evaluate = counted
    try:
        out = {}
        count[0] = 0
        rg.replay_on_grid(test, tire, engine="numpy")
        samples = len(test) - 1
        out["replay"] = count[0] / samples
        count[0] = 0
        _, frozen = rg.replay_on_grid_kept(test, tire, engine="numpy")
        out["replay_keeping_matrices"] = count[0] / samples
        count[0] = 0
        rg.replay_copies_on_grid(test, [copy], frozen, engine="numpy")
        out["copy"] = count[0] / samples
    finally:
        TwoTrackSystem.evaluate = original
    # the body signals at the samples add one evaluation per sample to each (finish_result)
    out["note"] = "per input sample, 2 steps per sample, 12 states; includes one evaluation per sample for signals"
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", default=None)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-numpy", action="store_true")
    args = parser.parse_args()
    tests = [read_vehicle_test(p) for p in sorted(DATA.glob("vt_*_25mm.csv"))]
    sine = next(t for t in tests if t.kind == "steering")
    result = {"machine": machine(), "columns": NAMES, "runs": [t.name for t in tests]}
    if not args.skip_numpy:
        result["rhs_per_sample_numpy"] = evaluations(sine)
        print("evaluations", result["rhs_per_sample_numpy"], flush=True)
    jacobian(tests, "numba", "copies", 1e-3)             # compile / load both loops
    jacobian(tests, "numba", "replays", 1e-3)
    cpu = {m: min(jacobian(tests, "numba", m, DIFF_STEP)[1] for _ in range(args.repeats)) for m in ("replays", "copies")}
    result["cpu_s_per_jacobian_numba"] = {**cpu, "ratio": cpu["replays"] / cpu["copies"]}
    print("cpu", result["cpu_s_per_jacobian_numba"], flush=True)
    noise = {}
    for h in (DIFF_STEP, 1e-3):
        J = {m: jacobian(tests, "numba", m, h)[0] for m in ("replays", "copies")}
        Jp = {m: jacobian([perturbed(t, 7 + i) for i, t in enumerate(tests)], "numba", m, h)[0]
              for m in ("replays", "copies")}
        row = {f"{m}_perturbed_inputs_dJ_over_J": _rel(Jp[m], J[m]) for m in J}
        row["copies_vs_replays_dJ_over_J"] = _rel(J["copies"], J["replays"])
        if not args.skip_numpy:
            for m in ("replays", "copies"):
                Jn = jacobian([sine], "numpy", m, h)[0]
                Js = jacobian([sine], "numba", m, h)[0]
                row[f"{m}_numpy_vs_numba_dJ_over_J"] = _rel(Jn, Js)
        noise[f"h={h:g}"] = row
        print("noise", h, json.dumps(row), flush=True)
    result["noise"] = noise
    result["against_fine_grid"] = fine_grid(sine)
    print("fine", json.dumps(result["against_fine_grid"]), flush=True)
    if args.json:
        write_json(args.json, result)
    print(json.dumps(result, indent=1))


def fine_grid(sine, seconds=1.6, h=1e-6):
    """Columns (sine steer, first ``seconds``) of both kinds at 2 and 4 steps per sample against
    independent replays at 32 (the reference): relative error per column."""
    from vehsim.analysis import replay_grid as rg
    from vehsim.measurements.replay import simulated_signals
    test = _short(sine, seconds)
    tire = BUILDER(Condition(*test.condition)).with_parameters({"snow_braking.scale": 4.0})
    pars = tire.fit_parameters()

    def signals(res):
        s = simulated_signals(test, res)
        return np.concatenate([s[c] / test.noise[c] for c in test.compared])

    cols = {}
    for substeps in (2, 4, 32):
        base, frozen = rg.replay_on_grid_kept(test, tire, engine="numba", substeps=substeps)
        b = signals(base)
        old, new = [], []
        for k in NAMES:
            v, (lo, hi) = pars[k]
            tp = tire.with_parameters({k: v + h * (hi - lo)})
            old.append((signals(rg.replay_on_grid(test, tp, engine="numba", substeps=substeps)) - b) / h)
            new.append((signals(rg.replay_copies_on_grid(test, [tp], frozen, engine="numba")[0]) - b) / h)
        cols[substeps] = (np.column_stack(old), np.column_stack(new))
    ref = cols[32][0]
    return {f"substeps_{s}": {"replays_vs_fine": _rel(o, ref), "copies_vs_fine": _rel(n, ref)}
            for s, (o, n) in cols.items() if s != 32}


if __name__ == "__main__":
    main()
