"""Where the compiled integration loop's time goes, function by function (issue 19, round 8).

Run from the repository root (not collected by pytest; needs Linux ``perf`` and binutils' ``nm``)::

    python benchmarks/loop_profile.py [--cases 200] [--repeats 20] [--json out.json]

``benchmarks/breakdown.py`` splits a case's integration into "the right-hand side's own cost"
(evaluations x ns per evaluation, measured in a loop of its own) and "everything else inside the
integrator". This script measures the split inside the loop itself: it samples the batch loop of a
sweep (``bdf_batch`` on ``--cases`` evenly spaced cases of ``examples/sweeps/sine_steer_10000.toml``,
one thread, as in a sweep worker) with ``perf record -e cpu-clock`` and names each sample's function.

perf cannot name code that numba generated at run time, so the sampled process writes perf's map of
JIT code, ``/tmp/perf-<pid>.map``: for every compiled function of every numba library in the
process, its address and size (from the library's object code, read with ``nm -S``). For that object
code to exist the run compiles afresh, in temporary kernel and numba caches (~20 s). Samples taken
outside the loop (start-up, compiling) are dropped by time: the process records the loop's
``CLOCK_MONOTONIC`` window and perf records with that clock.

Printed: each function's share of the loop's samples, grouped as the right-hand side (the generated
module, the laws and tire kernels it calls, libm) and the integrator (:mod:`vehsim.vehicle.ode_compiled`).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))


# -- the sampled process -------------------------------------------------------------------------
def _symbols(library):
    """``[(offset, size, name)]`` of the functions in a numba library's object code ([] if it has none)."""
    try:
        obj = library._get_compiled_object()
    except Exception:  # noqa: BLE001 - e.g. a library loaded without its object
        return []
    with tempfile.NamedTemporaryFile(suffix=".o", delete=False) as fh:
        fh.write(obj)
    try:
        out = subprocess.run(["nm", "-S", "--defined-only", fh.name], capture_output=True, text=True).stdout
    finally:
        os.unlink(fh.name)
    rows = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tTwW":
            rows.append((int(parts[0], 16), int(parts[1], 16), parts[3]))
    return rows


def write_perf_map() -> int:
    """Write ``/tmp/perf-<pid>.map`` for every compiled function of every numba dispatcher; rows written."""
    import gc

    from numba.core.dispatcher import Dispatcher

    rows = set()
    for dispatcher in [o for o in gc.get_objects() if isinstance(o, Dispatcher)]:
        for cres in list(dispatcher.overloads.values()):
            library, main = cres.library, cres.fndesc.llvm_func_name
            symbols = _symbols(library)
            base = next((library.get_pointer_to_function(main) - off for off, _, name in symbols if name == main), None)
            if base:
                rows.update((base + off, size, name) for off, size, name in symbols)
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as fh:
        for address, size, name in sorted(rows):
            fh.write(f"{address:x} {size:x} {name}\n")
    return len(rows)


def child(cases: int, repeats: int, window_path: str) -> None:
    import numpy as np

    from common import sweep_subset
    import vehsim.vehicle.batch as batch
    from vehsim.sweep.cases import run_maneuver_batch
    from vehsim.vehicle.threads import limit_loop_threads

    limit_loop_threads(1)
    captured = {}
    run_compiled = batch._run_compiled_batch

    def capture(loop, P, prepared, systems, events, rtol, atol, dt_out):
        captured.update(loop=loop, P=P, prepared=prepared, systems=systems, rtol=rtol, atol=atol, dt_out=dt_out,
                        events=events)
        return run_compiled(loop, P, prepared, systems, events, rtol, atol, dt_out)

    batch._run_compiled_batch = capture
    run_maneuver_batch(list(sweep_subset(cases, "sine_steer_10000.toml").cases))
    c = captured
    n = len(c["prepared"])
    t_end, grid, Y0, max_step, directions = batch.batch_loop_inputs(c["prepared"], c["systems"], c["events"],
                                                                     c["dt_out"])
    mapped = write_perf_map()
    nfev = 0.0
    start, cpu = time.clock_gettime(time.CLOCK_MONOTONIC), time.thread_time()
    for _ in range(repeats):
        Yout, Y_event, info = np.zeros((n, Y0.shape[1], grid.size)), np.zeros((n, Y0.shape[1])), np.zeros((n, 8))
        c["loop"](0.0, t_end, Y0, c["P"], grid, float(c["rtol"]), float(c["atol"]), max_step, directions, Yout,
                  Y_event, info)
        nfev += info[:, 2].sum()
    end, cpu = time.clock_gettime(time.CLOCK_MONOTONIC), time.thread_time() - cpu
    Path(window_path).write_text(json.dumps({"start": start, "end": end, "cpu_s": cpu, "cases": n, "repeats": repeats,
                                             "nfev": nfev, "mapped": mapped}))


# -- the parent: perf, then the shares --------------------------------------------------------------
def demangle(symbol: str) -> str:
    """``module.function`` of a numba symbol (``_ZN6vehsim7vehicle12ode_compiled9_lu_solveB3v70...``)."""
    prefix = ""
    for tag in ("cfunc.", "__gufunc__."):
        if symbol.startswith(tag):
            prefix, symbol = tag, symbol[len(tag):]
    if not symbol.startswith("_ZN"):
        return prefix + symbol
    parts, i = [], 3
    while i < len(symbol) and symbol[i].isdigit():
        j = i
        while symbol[j].isdigit():
            j += 1
        length = int(symbol[i:j])
        parts.append(symbol[j:j + length])
        i = j + length
    return prefix + ".".join(parts)


def group(name: str) -> str:
    if "ode_compiled" in name:
        return "integrator"
    if name.startswith(("vehsim_rhs", "cfunc.vehsim_rhs", "cpython.vehsim_rhs")) or ".tires." in name or \
            ".vehicle.laws" in name or name.startswith("vehsim.tires") or name.startswith("vehsim.vehicle.laws"):
        return "right-hand side"
    if name.startswith(("hypot", "__sin", "__cos", "__tan", "__atan", "__exp", "__log", "__ieee754", "pow", "exp",
                        "tanh", "__tanh", "__expm1", "sincos")):
        return "right-hand side (libm)"
    if name.startswith("NRT_"):
        return "numba runtime"
    return "other"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--json", default=None)
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        child(args.cases, args.repeats, args.child)
        return 0
    if not (shutil.which("perf") and shutil.which("nm")):
        print("needs Linux perf and binutils' nm")
        return 2
    from common import machine, write_json

    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, VEHSIM_CACHE_DIR=f"{tmp}/kernels", NUMBA_CACHE_DIR=f"{tmp}/numba",
                   PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
        window, data = f"{tmp}/window.json", f"{tmp}/perf.data"
        done = subprocess.run(["perf", "record", "-q", "-e", "cpu-clock", "-F", "2000", "-k", "CLOCK_MONOTONIC", "-o",
                               data, "--", sys.executable, __file__, "--cases", str(args.cases), "--repeats",
                               str(args.repeats), "--child", window], env=env)
        if done.returncode != 0 or not Path(window).exists():
            print(f"perf record failed (exit {done.returncode}): perf may not be allowed to sample here "
                  "(/proc/sys/kernel/perf_event_paranoid), or the sampled run failed (its error is above)")
            return 2
        w = json.loads(Path(window).read_text())
        script = subprocess.run(["perf", "script", "-i", data, "-F", "time,ip,sym"], capture_output=True, text=True,
                                env=env).stdout
    counts = Counter()
    for line in script.splitlines():
        match = re.match(r"\s*(\d+\.\d+):\s+([0-9a-f]+)\s*(\S*)", line)
        if match and w["start"] <= float(match.group(1)) <= w["end"]:
            name = match.group(3)
            counts[demangle(name) if name and not name.startswith("[unknown") else f"unnamed 0x{match.group(2)[:-3]}"] += 1
    total = sum(counts.values())
    groups = Counter()
    for name, count in counts.items():
        groups[group(name)] += count
    per_eval_ns = w["cpu_s"] / w["nfev"] * 1e9
    out = {"machine": machine(), "cases": w["cases"], "repeats": w["repeats"], "samples": total,
           "loop_cpu_ms_per_case": w["cpu_s"] / (w["cases"] * w["repeats"]) * 1e3,
           "evaluations_per_case": w["nfev"] / (w["cases"] * w["repeats"]), "loop_ns_per_evaluation": per_eval_ns,
           "groups": {k: v / total for k, v in groups.most_common()},
           "functions": {k: v / total for k, v in counts.most_common(25)}}
    print(f"bdf_batch on {w['cases']} sweep cases x {w['repeats']}, one thread, {out['machine']['cpu']}: "
          f"{out['loop_cpu_ms_per_case']:.2f} ms CPU per case, {out['evaluations_per_case']:.0f} evaluations, "
          f"{per_eval_ns:.0f} ns of loop per evaluation; {total} samples in the loop ({w['mapped']} functions mapped)")
    for name, share in out["groups"].items():
        print(f"  {100 * share:5.1f} %  {name}")
    print("  functions:")
    for name, share in out["functions"].items():
        print(f"    {100 * share:5.1f} %  {name}  [{group(name)}]")
    if args.json:
        write_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
