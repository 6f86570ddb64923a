"""Would cars stepped in lock-step make a sweep's car cheaper than a serial run? (issue 19)

Run from the repository root (not collected by pytest)::

    python benchmarks/lockstep_rhs.py [--cars 100,500,2000,5000] [--json out.json]

The sweep target (a case at <= 0.15x one serial compiled ``simulate``) needs each car of a batch
to cost a fraction of what it costs alone (docs/performance.md, "the bound"). The right-hand side
is most of it and is bound by its transcendental functions (per wheel: the steer's cos and sin,
two square roots, arctan, tan, three or four hypot, two or three tanh). A lock-step batch would
evaluate one right-hand side for all cars at one time, as SIMD lanes. Two ways to get those lanes
on this stack, measured here in one process on the cars of ``sine_steer_10000.toml``, each car at
its own state (its own compiled run, sampled at ten times):

1. **numpy's SIMD ufuncs** (AVX2 / AVX-512 loops for sin, cos, tanh, arctan ... in numpy 2):
   the numpy engine's right-hand side (``TwoTrackSystem.evaluate``) on the stacked states of
   ``N`` cars, ns per car and evaluation;
2. **compiled lanes**: numba vectorises a loop over cars only where LLVM has a vector form of
   each call; without Intel's SVML (``numba.config.USING_SVML``) the transcendental calls stay
   scalar, so a lane loop evaluates the same scalar code per car. The script reports whether SVML
   is there.

Against the compiled scalar right-hand side (``breakdown.rhs_cost``: ns per evaluation in a
compiled loop over one case's samples). A ratio above 1 means the lanes cost more per car than
the scalar code does.

A third way, outside vehsim's stack, is measured on a stand-in kernel by ``benchmarks/lanes_jax.py``
(XLA's vectorised transcendentals through JAX; they pay).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from breakdown import rhs_cost  # noqa: E402
from common import machine, serial_case, sweep_subset, write_json  # noqa: E402


def numpy_lanes(n_cars: int, times: int = 10, repeats: int = 5, seed: int = 19) -> dict:
    """ns per car and evaluation of the numpy right-hand side on ``n_cars`` stacked cars, each at
    its own state at ``times`` common times of its own compiled run."""
    from vehsim.vehicle.batch import BatchManeuver, simulate_batch
    from vehsim.vehicle.road import resolve_road
    from vehsim.vehicle.two_track import TwoTrackSystem

    cases = list(sweep_subset(10_000, "sine_steer_10000.toml").cases)
    picked = [cases[i] for i in np.random.default_rng(seed).choice(len(cases), n_cars, replace=False)]
    cache = {}
    built = [serial_case(c, cache) for c in picked]                # as the sweep builds each case
    maneuvers = [maneuver for maneuver, _ in built]
    tire, vehicle = built[0][1]["tire"], built[0][1]["vehicle"]
    runs = simulate_batch(maneuvers, tire=tire, vehicle=vehicle, contributions=False)
    road = resolve_road(None, tire)
    stacked = BatchManeuver([m.prepare(vehicle, road) for m in maneuvers]).instance(1)
    system = TwoTrackSystem(vehicle, road, stacked)
    names = system.layout.names
    length = min(len(r.t) for r in runs)
    samples = np.linspace(1, length - 1, times).astype(int)
    states = [np.stack([np.stack([r.states[name][k] for name in names]) for r in runs], axis=1) for k in samples]
    t_of = [float(runs[0].t[k]) for k in samples]
    system.evaluate(t_of[0], states[0])                                      # warm up
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for t, Y in zip(t_of, states):
            dY = system.evaluate(t, Y)
        best = min(best, (time.perf_counter() - start) / len(states))
    if not np.isfinite(dY).all():
        raise RuntimeError("the stacked right-hand side is not finite")
    return {"cars": n_cars, "us_per_call": 1e6 * best, "ns_per_car_evaluation": 1e9 * best / n_cars}


def compiled_scalar(repeats: int = 5) -> dict:
    """``breakdown.rhs_cost`` of the middle case of the sweep."""
    from breakdown import sweep_case_params
    from vehsim.maneuvers import make_maneuver
    from vehsim.tires import make_tire
    from vehsim.vehicle import simulate

    maneuver, tire = make_maneuver("sine-steer", **sweep_case_params()), make_tire("multi")
    result = simulate(maneuver, tire=tire, contributions=False)
    return rhs_cost(maneuver, tire, result, repeats=repeats, counters=False)


def main(argv=None) -> int:
    import numba

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cars", default="100,500,2000,5000")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    scalar = compiled_scalar()
    print(f"compiled scalar right-hand side: {scalar['rhs_ns']:.0f} ns per evaluation", flush=True)
    rows = []
    for n in (int(x) for x in args.cars.split(",")):
        row = numpy_lanes(n)
        row["over_compiled_scalar"] = row["ns_per_car_evaluation"] / scalar["rhs_ns"]
        rows.append(row)
        print(f"numpy lanes, {n} cars: {row['ns_per_car_evaluation']:.0f} ns per car and evaluation "
              f"({row['us_per_call']:.0f} us per call): {row['over_compiled_scalar']:.2f}x the compiled scalar",
              flush=True)
    svml = bool(getattr(numba.config, "USING_SVML", False))
    print(f"numba SVML (vector transcendentals in compiled lanes): {'yes' if svml else 'no'}")
    if args.json:
        write_json(args.json, {"machine": machine(), "compiled_scalar": scalar, "numpy_lanes": rows,
                               "numba_svml": svml, "numba": numba.__version__, "numpy": np.__version__})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
