"""Cold and warm compile cost of the compiled engine, per model structure and per loop (issue 19).

Run from the repository root (not collected by pytest)::

    nice -n 10 python benchmarks/compile_cost.py [--json benchmarks/compile_cost.json]

Each figure is CPU seconds (``time.process_time``) of one step in a fresh process:

* ``cold``: empty vehsim and numba caches (``VEHSIM_CACHE_DIR``, ``NUMBA_CACHE_DIR`` in a new
  temporary folder): the generated right-hand side and Jacobian of the first structure (multi tire,
  sine steer), the first call of each loop (``bdf_solve``, ``rodas_solve``, ``bdf_batch``,
  ``rodas_batch``, ``ros2_grid``, ``ros2_grid_batch``) on it, then a second structure (single
  tire, braking with the slip controller: its right-hand side and its first ``bdf_solve``);
* ``warm``: the same steps in a second fresh process on the caches the first one left.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def _cpu(function):
    start = time.process_time()
    out = function()
    return time.process_time() - start, out


def _system(tire, maneuver, **kwargs):
    from vehsim.maneuvers import make_maneuver
    from vehsim.tires import make_tire
    from vehsim.vehicle.params import VehicleParams
    from vehsim.vehicle.road import resolve_road
    from vehsim.vehicle.two_track import TwoTrackSystem

    vehicle = VehicleParams()
    road = resolve_road(None, make_tire(tire))
    return TwoTrackSystem(vehicle, road, make_maneuver(maneuver, **kwargs).prepare(vehicle, road))


def _loop_calls(rhs, system):
    """The first call of each loop on a 0.2 s run of ``system`` (name -> thunk)."""
    import numpy as np

    y0 = np.ascontiguousarray(system.initial_state(system.maneuver.initial_speed_mps), np.float64)
    n = y0.size
    P = rhs.arrays[0]
    t_out = np.linspace(0.0, 0.2, 21)
    directions = np.array([float(e.direction) for e in system.maneuver.events()], np.float64)
    loops = rhs.loops

    def single(name):
        return lambda: loops[name](0.0, 0.2, y0, P, t_out, 1e-4, 1e-6, 0.01, directions, np.zeros((n, 21)),
                                   np.zeros(n), np.zeros(8))

    def batch(name):
        return lambda: loops[name](0.0, np.full(2, 0.2), np.stack([y0, y0]), np.stack([P, P]), t_out, 1e-4, 1e-6,
                                   np.full(2, 0.01), directions, np.zeros((2, n, 21)), np.zeros((2, n)),
                                   np.zeros((2, 8)))

    def grid():
        return loops["ros2_grid"](y0, P, 0.01, 21, 2, 2, 1.0 - 1.0 / np.sqrt(2.0), 1e-6, np.zeros((n, 21)), 0,
                                  np.zeros((1, n, n)), np.zeros((1, n), np.int64), np.zeros((1, n)))

    def grid_batch():
        return loops["ros2_grid_batch"](np.stack([y0, y0]), np.stack([P, P]), 0.01, 21, 2, 2, 1.0 - 1.0 / np.sqrt(2.0),
                                        1e-6, np.zeros((2, n, 21)), np.zeros(2, np.int64))

    return {"bdf_solve": single("bdf_solve"), "rodas_solve": single("rodas_solve"), "bdf_batch": batch("bdf_batch"),
            "rodas_batch": batch("rodas_batch"), "ros2_grid": grid, "ros2_grid_batch": grid_batch}


def child() -> dict:
    """The steps of the module docstring in this process (its caches as the environment says)."""
    from vehsim.vehicle.compiled import compile_system

    out = {}
    first = _system("multi", "sine-steer")
    out["rhs+jac (multi, sine steer)"], rhs = _cpu(lambda: compile_system(first))
    print("rhs+jac", out["rhs+jac (multi, sine steer)"], file=sys.stderr, flush=True)
    for name, call in _loop_calls(rhs, first).items():
        out[name], _ = _cpu(call)
        print(name, out[name], file=sys.stderr, flush=True)
    second = _system("single", "brake")
    out["rhs+jac (single tire, slip-controlled brake)"], rhs2 = _cpu(lambda: compile_system(second))
    out["bdf_solve (second structure)"], _ = _cpu(_loop_calls(rhs2, second)["bdf_solve"])
    out["total"] = time.process_time()
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child()))
        return
    from common import machine, write_json

    results = {"machine": machine()}
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, VEHSIM_CACHE_DIR=str(Path(tmp) / "vehsim"), NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        for phase in ("cold", "warm"):
            run = subprocess.run([sys.executable, __file__, "--child"], env=env, capture_output=True, text=True)
            if run.returncode:
                sys.exit(f"{phase} run failed:\n{run.stderr}")
            results[phase] = json.loads(run.stdout.strip().splitlines()[-1])
            print(phase, json.dumps(results[phase], indent=1), flush=True)
    if args.json:
        write_json(args.json, results)


if __name__ == "__main__":
    main()
