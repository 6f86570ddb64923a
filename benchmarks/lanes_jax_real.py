"""vehsim's own right-hand side in JAX lanes, against the compiled scalar one (issue 19, round 8).

Run from the repository root (not collected by pytest; needs ``pip install 'jax[cpu]'``, which is not a
vehsim dependency)::

    python benchmarks/lanes_jax_real.py [--lanes 1000,5000,20000] [--no-tables] [--json out.json]

``benchmarks/lanes_jax.py`` measured XLA's vector lanes on a *stand-in* kernel (0.11-0.35x the numba
scalar code per lane) and round 7 suggested a JAX lock-step batch on that figure. This script asks the
question of the real thing: the generated right-hand side of the middle case of
``examples/sweeps/sine_steer_10000.toml`` (multi tire, sine steer), written by
:mod:`vehsim.vehicle.compiled` from the laws, traced by JAX instead of compiled by numba.

Nothing is written a third time. The generated source is executed with ``np`` bound to
``jax.numpy``, and every law it reaches is *rebound*: a copy of the function whose globals see
``jax.numpy`` and the :mod:`vehsim.kernels` shims' jnp forms (:func:`rebind`). Three mechanical edits
make the scalar source traceable: the in-place ``dy`` is a list, the parameter buffer ``P`` is split
into the per-car head ``H`` (vehicle, steer, torque records: batched) and the shared tail ``T``
(tire records and penetration tables: one copy for every lane), and the finite check returns the
list. Each lane is one car's evaluation at its own time and state (``jax.vmap``), jit-compiled in
float64.

Printed: the largest difference against the numba right-hand side on the case's trajectory
(relative to each derivative's largest magnitude); at each lane count, for the lanes along the
first axis (a car's states contiguous) and along the last (a state's lanes contiguous), ns per lane
(wall and the process's CPU: XLA runs on more than one thread) and the ratio to numba's ns per
evaluation in a compiled loop, in one process, and the number of fusions (loops over the lanes)
in XLA's program. ``--no-tables`` replaces the
penetration-table lookups (gathers) by their first entry, to see whether the gathers are what costs.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
import types
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import machine, write_json  # noqa: E402


def _names(code) -> set:
    """Global names a code object (and the code objects nested in it) reads."""
    out = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            out |= _names(const)
    return out


class Rebinder:
    """Copies of vehsim's laws whose globals see ``jax.numpy`` for ``np`` and jnp shims."""

    def __init__(self, jnp, no_tables: bool = False):
        from vehsim import kernels

        self.jnp = jnp
        self.shims = {id(kernels.where): jnp.where, id(kernels.minimum): jnp.minimum,
                      id(kernels.maximum): jnp.maximum,
                      id(kernels.to_index): lambda u: jnp.asarray(u).astype(jnp.int64)}
        self.no_tables = no_tables
        self.memo = {}

    def __call__(self, function):
        if id(function) in self.shims:
            return self.shims[id(function)]
        if isinstance(function, staticmethod):
            function = function.__func__
        if not isinstance(function, types.FunctionType):
            return function
        if self.no_tables and function.__name__ == "uniform_lookup":
            return lambda values, step, Fz: values[0] + 0.0 * Fz
        if id(function) in self.memo:
            return self.memo[id(function)]
        scope = dict(function.__globals__)
        clone = types.FunctionType(function.__code__, scope, function.__name__, function.__defaults__,
                                   function.__closure__)
        self.memo[id(function)] = clone
        for name in _names(function.__code__):
            value = scope.get(name)
            if value is np:
                scope[name] = self.jnp
            elif id(value) in self.shims or (isinstance(value, types.FunctionType) and
                                             (getattr(value, "__module__", "") or "").startswith("vehsim")):
                scope[name] = self(value)
        return clone


def jax_rhs(system, jnp, no_tables=False):
    """``(f, H, T, n)``: ``f(t, y, H, T) -> dy`` traceable by JAX, from ``system``'s generated source."""
    from vehsim.tires import kinematics
    from vehsim.vehicle import compiled as engine
    from vehsim.vehicle import laws

    reason, packed = engine._pack(system)
    if reason:
        raise RuntimeError(f"the case does not compile: {reason}")
    source, bindings, (buffer,) = packed
    head = engine._input_values(system)[1].size
    src = source.split("def rhs_samples")[0]
    src, count = re.subn(r"    finite = True\n    for k in range\(dy.shape\[0\]\):\n        if not np.isfinite\(dy\[k\]\):\n"
                         r"            finite = False\n    return finite", "    return dy", src)
    if count != 1:
        raise RuntimeError("the generated right-hand side's finite check changed: update lanes_jax_real.py")

    def slice_(m):
        a, b = int(m.group(1)), int(m.group(2))
        return f"H[{a}:{b}]" if b <= head else f"T[{a - head}:{b - head}]"

    def index(m):
        a = int(m.group(1))
        return f"H[{a}]" if a < head else f"T[{a - head}]"

    src = re.sub(r"P\[(\d+)\]", index, re.sub(r"P\[(\d+):(\d+)\]", slice_, src))
    src = src.replace("def rhs(t, y, P, dy):", "def rhs(t, y, H, T, dy):").replace(", P)", ", H, T)")
    src = src.replace("vx, P):", "vx, H, T):")
    src = re.sub(r"from [\w.]+ import \(.*?\)\n", "", src, flags=re.S)
    src = "\n".join(line for line in src.splitlines() if not line.startswith(("import ", "from ")))
    rebind = Rebinder(jnp, no_tables)
    scope = {"np": jnp, "point_kinematics": rebind(kinematics.point_kinematics)}
    scope.update({name: rebind(getattr(laws, name)) for name in laws.__all__ if callable(getattr(laws, name))})
    scope.update({k: rebind(v) for k, v in bindings.items()})          # rebind passes anything else through
    exec(compile(src, "<vehsim rhs traced by jax>", "exec"), scope)
    n = system.layout.size

    class Slots(list):
        shape = (n,)

    def f(t, y, H, T):
        dy = Slots([0.0] * n)
        scope["rhs"](t, y, H, T, dy)
        return jnp.stack([jnp.asarray(v, jnp.float64) for v in dy])

    return f, jnp.asarray(buffer[:head]), jnp.asarray(buffer[head:]), n


def run(lane_counts, no_tables=False, repeats=10) -> dict:
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    from breakdown import _loops, compiled_rhs, sweep_case_params
    from vehsim.maneuvers import make_maneuver
    from vehsim.tires import make_tire
    from vehsim.vehicle import VehicleParams, simulate
    from vehsim.vehicle.road import resolve_road
    from vehsim.vehicle.two_track import TwoTrackSystem

    maneuver, tire, vehicle = make_maneuver("sine-steer", **sweep_case_params()), make_tire("multi"), VehicleParams()
    road = resolve_road(None, tire)
    system = TwoTrackSystem(vehicle, road, maneuver.prepare(vehicle, road))
    f, H, T, n = jax_rhs(system, jnp, no_tables)
    result = simulate(maneuver, tire=tire, vehicle=vehicle)
    ts = np.ascontiguousarray(result.t, float)
    ys = np.ascontiguousarray(np.column_stack([result.states[k] for k in system.layout.names]))
    rhs, record, _, _ = compiled_rhs(maneuver, tire, vehicle)
    dy, loops = np.empty(n), _loops()
    one = jax.jit(f)
    diff, scale = np.zeros(n), np.zeros(n)
    for k in range(0, ts.size, 10):
        rhs(ts[k], ys[k], record, dy)
        diff = np.maximum(diff, np.abs(np.asarray(one(ts[k], ys[k], H, T)) - dy))
        scale = np.maximum(scale, np.abs(dy))
    loops["rhs"](rhs, ts, ys, record, dy, 1)
    # lanes along the first axis (each car's states contiguous) and along the last (each state's lanes
    # contiguous, the layout XLA's vector loops read without strides)
    layouts = {"cars first": jax.jit(jax.vmap(f, in_axes=(0, 0, 0, None))),
               "lanes last": jax.jit(jax.vmap(f, in_axes=(0, 1, 1, None), out_axes=1))}
    rows = []
    rng = np.random.default_rng(0)
    for lanes in lane_counts:
        pick = np.arange(lanes) % ts.size
        tl = jnp.asarray(ts[pick])
        y_cars = ys[pick] * (1.0 + 1e-3 * rng.standard_normal((lanes, n)))
        H_cars = np.broadcast_to(np.asarray(H), (lanes, H.size)).copy()
        arguments = {"cars first": (tl, jnp.asarray(y_cars), jnp.asarray(H_cars), T),
                     "lanes last": (tl, jnp.asarray(np.ascontiguousarray(y_cars.T)),
                                    jnp.asarray(np.ascontiguousarray(H_cars.T)), T)}
        row = {"lanes": lanes}
        best_nb = np.inf
        for layout, fn in layouts.items():
            args_ = arguments[layout]
            start = time.perf_counter()
            fn(*args_).block_until_ready()
            first = time.perf_counter() - start
            best_jax = best_jax_cpu = np.inf
            for _ in range(repeats):                    # interleaved: the machine's speed drifts
                start = time.thread_time()
                loops["rhs"](rhs, ts, ys, record, dy, 5)
                best_nb = min(best_nb, (time.thread_time() - start) / (5 * ts.size))
                start, cpu = time.perf_counter(), time.process_time()     # XLA may use more than one thread
                fn(*args_).block_until_ready()
                best_jax = min(best_jax, (time.perf_counter() - start) / lanes)
                best_jax_cpu = min(best_jax_cpu, (time.process_time() - cpu) / lanes)
            text = fn.lower(*args_).compile().as_text()
            row[layout] = {"ns_per_lane": best_jax * 1e9, "cpu_ns_per_lane": best_jax_cpu * 1e9,
                           "first_call_s": first, "xla_fusions": text.count("fusion(")}
        row["numba_ns"] = best_nb * 1e9
        for layout in layouts:
            row[layout]["ratio"] = row[layout]["ns_per_lane"] / row["numba_ns"]
            row[layout]["ratio_cpu"] = row[layout]["cpu_ns_per_lane"] / row["numba_ns"]
        rows.append(row)
    return {"machine": machine(), "jax": jax.__version__, "no_tables": no_tables, "states": n,
            "largest_difference_over_scale": float(np.max(diff / np.where(scale > 0, scale, 1.0))), "rows": rows}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lanes", default="1000,5000,20000")
    parser.add_argument("--no-tables", action="store_true", help="replace the penetration-table gathers")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    try:
        import jax  # noqa: F401
    except ImportError:
        print("needs jax: pip install 'jax[cpu]' (not a vehsim dependency)")
        return 2
    out = run([int(x) for x in args.lanes.split(",")], args.no_tables)
    print(f"vehsim's sweep-case right-hand side traced by JAX {out['jax']} ({out['states']} states), "
          f"{out['machine']['cpu']}; largest difference from numba / the derivative's scale: "
          f"{out['largest_difference_over_scale']:.1e}" + (" (table lookups replaced)" if out["no_tables"] else ""))
    for row in out["rows"]:
        parts = [f"{layout} {row[layout]['ns_per_lane']:.0f} ns per lane = {row[layout]['ratio']:.2f}x wall, "
                 f"{row[layout]['ratio_cpu']:.2f}x CPU ({row[layout]['xla_fusions']} XLA fusions)"
                 for layout in ("cars first", "lanes last")]
        print(f"  {row['lanes']:>6} lanes, numba {row['numba_ns']:.0f} ns per evaluation: " + "; ".join(parts))
    if args.json:
        write_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
