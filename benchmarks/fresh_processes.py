"""The compiled 10 s sine steer in several fresh processes: is its time a property of the process? (issue 19)

Run from the repository root (not collected by pytest)::

    python benchmarks/fresh_processes.py [--processes 5] [--repeats 8] [--rtol 1e-6] [--json out.json]

Starts ``--processes`` fresh Python processes one after the other; each loads vehsim, runs the 10 s
multi sine steer once (compile or load from the kernel cache) and then ``--repeats`` times, and
reports its best wall time, its best CPU time (``time.thread_time``: not counting the time other
jobs had the core) and, where the kernel allows hardware counters (``perf_counters.py``), the
user-space instructions and cycles of its fastest run. The first process of the set gets an empty
kernel cache (it compiles); the others load from it. Each process has its own hash seed and its own
address-space layout, as any fresh process does.

The spread is max / min over the processes. Done-when of issue 19: the sine steer's time within
20 % across five fresh processes. The instructions tell whether the processes ran the same code
(a different path, e.g. a cached kernel that differs from a fresh one, changes them), the cycles per
instruction whether the same code ran slower (layout, caches, another job on the core), and
cycles / CPU time the clock frequency.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

#: What one fresh process runs: the sine steer once (compile or load), then one timed run per line
#: "run" read from stdin, each printed as one JSON line; "best" prints the summary and ends it.
CHILD = r"""
import json, sys, time
sys.path.insert(0, {here!r})
from perf_counters import Counters
from vehsim.maneuvers import make_maneuver
from vehsim.tires import make_tire
from vehsim.vehicle import simulate

maneuver, tire = make_maneuver("sine-steer"), make_tire("multi")
start = time.perf_counter()
result = simulate(maneuver, tire=tire, contributions=False, rtol={rtol})
first = time.perf_counter() - start
counting = Counters.available()
runs = []


def once():
    global result
    counters = Counters() if counting else None
    wall, cpu = time.perf_counter(), time.thread_time()
    if counters is None:
        result = simulate(maneuver, tire=tire, contributions=False, rtol={rtol})
    else:
        with counters:
            result = simulate(maneuver, tire=tire, contributions=False, rtol={rtol})
    row = {{"wall_s": time.perf_counter() - wall, "cpu_s": time.thread_time() - cpu}}
    if counters is not None:
        row.update(counters.values)
        counters.close()
    runs.append(row)
    return row


print(json.dumps({{"ready": True}}), flush=True)
for line in sys.stdin:
    if line.strip() != "run":
        break
    print(json.dumps(once()), flush=True)
best = min(runs, key=lambda r: r["cpu_s"])
print(json.dumps({{"first_call_s": first, "best_wall_s": min(r["wall_s"] for r in runs), "best_cpu_s": best["cpu_s"],
                  "instructions": best.get("instructions"), "cycles": best.get("cycles"),
                  "task_clock_ns": best.get("task_clock_ns"), "nfev": result.nfev,
                  "engine": result.attrs["engine"], "runs_cpu_s": [r["cpu_s"] for r in runs]}}), flush=True)
"""


def _start(code, env):
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    line = proc.stdout.readline()
    if not line:
        raise RuntimeError(f"a fresh process failed: {proc.stderr.read()[-2000:]}")
    return proc


def _ask(proc, command):
    proc.stdin.write(command + "\n")
    proc.stdin.flush()
    line = proc.stdout.readline()
    if not line:
        raise RuntimeError(f"a fresh process failed: {proc.stderr.read()[-2000:]}")
    return json.loads(line)


def run(processes: int = 5, repeats: int = 8, rtol: float = 1e-6, fresh_cache_first: bool = True,
        progress=None, interleaved: bool = True) -> dict:
    """Run the sine steer in ``processes`` fresh processes; figures per process and their spreads.

    ``interleaved`` (default): the processes are started one after the other (the first compiles),
    then take turns, one timed run each per round for ``repeats`` rounds, so that a change of the
    machine's state (another job's memory traffic, the clock) during the measurement falls on every
    process alike. Otherwise each process runs its ``repeats`` runs before the next one starts (as
    before round 4: then the processes are also compared across time)."""
    code = CHILD.format(here=str(HERE), rtol=rtol)
    rows = []
    with tempfile.TemporaryDirectory() as fresh:
        def env_of(k):
            env = dict(os.environ)
            env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
            if fresh_cache_first and k == 0:
                env["VEHSIM_CACHE_DIR"] = fresh          # empty: this process compiles
            return env

        def summary(k, proc):
            row = _ask(proc, "best")
            proc.wait(timeout=60)
            row["kernel"] = "compiled fresh" if (fresh_cache_first and k == 0) else "from the cache"
            if progress:
                progress(k, row)
            return row

        if interleaved:
            procs = [_start(code, env_of(k)) for k in range(processes)]
            try:
                for _ in range(repeats):
                    for proc in procs:
                        _ask(proc, "run")
                rows = [summary(k, proc) for k, proc in enumerate(procs)]
            finally:
                for proc in procs:
                    if proc.poll() is None:
                        proc.kill()
        else:
            for k in range(processes):
                proc = _start(code, env_of(k))
                try:
                    for _ in range(repeats):
                        _ask(proc, "run")
                    rows.append(summary(k, proc))
                finally:
                    if proc.poll() is None:
                        proc.kill()

    def spread(key):
        values = [r[key] for r in rows if r.get(key)]
        return max(values) / min(values) if values else None

    for row in rows:
        row["median_cpu_s"] = float(np.median(row["runs_cpu_s"]))
    out = {"processes": rows, "repeats": repeats, "rtol": rtol, "interleaved": interleaved,
           "spread_median_cpu": spread("median_cpu_s"),
           "spread_best_wall": spread("best_wall_s"),
           "spread_best_cpu": spread("best_cpu_s"), "spread_instructions": spread("instructions"),
           "spread_cycles": spread("cycles"), "target_spread": 1.2}
    ghz = [r["cycles"] / r["task_clock_ns"] for r in rows if r.get("cycles") and r.get("task_clock_ns")]
    if ghz:
        out["clock_GHz"] = [round(g, 3) for g in ghz]
    return out


def report(out: dict) -> str:
    lines = [f"10 s multi sine steer (rtol {out['rtol']:g}), {len(out['processes'])} fresh processes, best of "
             f"{out['repeats']} each" + (" (taking turns):" if out.get("interleaved") else " (one after the other):"),
             "  process  kernel          best wall [ms]  best CPU [ms]  instructions [M]  cycles [M]  IPC"]
    for k, r in enumerate(out["processes"]):
        ins = r.get("instructions")
        cyc = r.get("cycles")
        lines.append(f"  {k:>7}  {r['kernel']:<14}  {1e3 * r['best_wall_s']:>14.2f}  {1e3 * r['best_cpu_s']:>13.2f}"
                     + (f"  {ins / 1e6:>16.2f}  {cyc / 1e6:>10.2f}  {ins / cyc:.2f}" if ins and cyc else ""))
    lines.append(f"  spread (max/min): wall {out['spread_best_wall']:.3f}, CPU {out['spread_best_cpu']:.3f}"
                 + (f" (median CPU {out['spread_median_cpu']:.3f})" if out.get("spread_median_cpu") else "")
                 + (f", instructions {out['spread_instructions']:.4f}, cycles {out['spread_cycles']:.3f}"
                    if out.get("spread_instructions") else "")
                 + f" (target <= {out['target_spread']})")
    if out.get("clock_GHz"):
        lines.append(f"  clock (cycles / CPU time): {', '.join(f'{g:.2f}' for g in out['clock_GHz'])} GHz")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="issue 19: the compiled sine steer in fresh processes")
    parser.add_argument("--processes", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=8)
    parser.add_argument("--rtol", type=float, default=1e-6)
    parser.add_argument("--json", default=None)
    parser.add_argument("--sequential", action="store_true",
                        help="each process's runs before the next process starts (not taking turns)")
    args = parser.parse_args(argv)
    out = run(args.processes, args.repeats, args.rtol, interleaved=not args.sequential,
              progress=lambda k, r: print(f"  process {k}: {1e3 * r['best_wall_s']:.2f} ms", file=sys.stderr))
    text = report(out)
    print(text)
    if args.json:
        from common import write_json
        write_json(args.json, {**out, "table": text})
    return 0


if __name__ == "__main__":
    sys.exit(main())
