"""The compiled 10 s sine steer in several fresh processes: is its time a property of the process? (issue 19)

Run from the repository root (not collected by pytest)::

    python benchmarks/fresh_processes.py [--processes 5] [--repeats 16] [--rtol 1e-6] [--stay] [--json out.json]

Starts ``--processes`` fresh Python processes one after the other; each loads vehsim and runs the
10 s multi sine steer once (compile or load from the kernel cache). Then the processes take turns,
``--repeats`` timed runs each, each run on each CPU in turn (``--stay``: where the scheduler puts
it), every run preceded by a fixed pure-Python reference workload. Reported per process: the
median and best CPU time (``time.thread_time``: not counting the time other jobs had the core), the
best wall time, the reference's median and, where the kernel allows hardware counters
(``perf_counters.py``), the user-space instructions and cycles of its fastest run. The first process of the set gets an empty
kernel cache (it compiles); the others load from it. Each process has its own hash seed and its own
address-space layout, as any fresh process does.

The spread is max / min over the processes; the judged one is of the median runs (a best run is
one lucky moment of the machine). Done-when of issue 19: the sine steer's time within 20 % across
five fresh processes. The reference's own spread is the machine's (docs/performance.md, "Fresh
processes, round 6": the vCPUs' speed steps with time, whatever runs on them). The instructions tell whether the processes ran the same code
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

#: A fixed pure-Python workload (no vehsim, no numpy), the machine's own speed at the moment it runs:
#: source of ``reference() -> CPU seconds`` for a child process (here and in ``vcpu_states.py``).
REFERENCE = """
def reference():
    cpu = time.thread_time()
    s = 0
    for i in range(100000):
        s += i * i
    return time.thread_time() - cpu
"""

#: What one fresh process runs: the sine steer once (compile or load), then one timed run per line
#: "run" read from stdin, each printed as one JSON line; "best" prints the summary and ends it.
CHILD = r"""
import json, os, sys, time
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
{reference}

def once(cpu_index=None):
    global result
    if cpu_index is not None:
        os.sched_setaffinity(0, {{cpu_index}})
    ref = reference()
    counters = Counters() if counting else None
    wall, cpu = time.perf_counter(), time.thread_time()
    if counters is None:
        result = simulate(maneuver, tire=tire, contributions=False, rtol={rtol})
    else:
        with counters:
            result = simulate(maneuver, tire=tire, contributions=False, rtol={rtol})
    row = {{"wall_s": time.perf_counter() - wall, "cpu_s": time.thread_time() - cpu, "reference_s": ref,
           "cpu_index": cpu_index}}
    if counters is not None:
        row.update(counters.values)
        counters.close()
    runs.append(row)
    return row


print(json.dumps({{"ready": True}}), flush=True)
for line in sys.stdin:
    words = line.split()
    if not words or words[0] != "run":
        break
    print(json.dumps(once(int(words[1]) if len(words) > 1 else None)), flush=True)
best = min(runs, key=lambda r: r["cpu_s"])
print(json.dumps({{"first_call_s": first, "best_wall_s": min(r["wall_s"] for r in runs), "best_cpu_s": best["cpu_s"],
                  "instructions": best.get("instructions"), "cycles": best.get("cycles"),
                  "task_clock_ns": best.get("task_clock_ns"), "nfev": result.nfev,
                  "engine": result.attrs["engine"], "runs_cpu_s": [r["cpu_s"] for r in runs],
                  "runs_reference_s": [r["reference_s"] for r in runs],
                  "runs_cpu_index": [r["cpu_index"] for r in runs]}}), flush=True)
"""


def _start(code, env, prefix=()):
    """A fresh Python process running ``code`` (after the command ``prefix``, e.g. ``taskset -c 0``),
    once it has printed its first line."""
    proc = subprocess.Popen([*prefix, sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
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


def _cpus():
    """The CPUs this process may run on (one list entry each), or [] where affinity is not settable."""
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return []


def run(processes: int = 5, repeats: int = 16, rtol: float = 1e-6, fresh_cache_first: bool = True,
        progress=None, interleaved: bool = True, alternate_cpus: bool = True) -> dict:
    """Run the sine steer in ``processes`` fresh processes; figures per process and their spreads.

    ``interleaved`` (default): the processes are started one after the other (the first compiles),
    then take turns, one timed run each per round for ``repeats`` rounds, so that a change of the
    machine's state (another job's memory traffic, the clock) during the measurement falls on every
    process alike. Otherwise each process runs its ``repeats`` runs before the next one starts (as
    before round 4: then the processes are also compared across time).

    ``alternate_cpus`` (default, with ``interleaved``, where there are two CPUs or more): in round
    ``r`` process ``k`` runs on CPU ``(k + r) mod n``, so every process runs on every CPU equally
    often. Measured (round 6, ``docs/performance.md``): the speed of each of this machine's two vCPUs
    steps by up to 1.6x for periods of 0.1 s to several seconds, the same for every process on that
    vCPU (with address-space randomisation on or off), and a process left to the scheduler stays
    on one vCPU for many rounds: its figures are then that vCPU's period, not the process's.

    Every run is preceded by a fixed pure-Python workload (``reference``, no vehsim), whose spread
    over the processes is the machine's own."""
    code = CHILD.format(here=str(HERE), rtol=rtol, reference=REFERENCE)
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

        cpus = _cpus() if (interleaved and alternate_cpus) else []
        if len(cpus) < 2:
            cpus = []
        if interleaved:
            procs = [_start(code, env_of(k)) for k in range(processes)]
            try:
                for r in range(repeats):
                    for k, proc in enumerate(procs):
                        _ask(proc, f"run {cpus[(k + r) % len(cpus)]}" if cpus else "run")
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
        row["median_reference_s"] = float(np.median(row["runs_reference_s"]))
    out = {"processes": rows, "repeats": repeats, "rtol": rtol, "interleaved": interleaved,
           "alternate_cpus": cpus, "spread_median_cpu": spread("median_cpu_s"),
           "spread_median_reference": spread("median_reference_s"),
           "spread_best_wall": spread("best_wall_s"),
           "spread_best_cpu": spread("best_cpu_s"), "spread_instructions": spread("instructions"),
           "spread_cycles": spread("cycles"), "target_spread": 1.2}
    ghz = [r["cycles"] / r["task_clock_ns"] for r in rows if r.get("cycles") and r.get("task_clock_ns")]
    if ghz:
        out["clock_GHz"] = [round(g, 3) for g in ghz]
    return out


def report(out: dict) -> str:
    turns = " (taking turns" + (", each on CPUs " + "/".join(map(str, out["alternate_cpus"])) + " in turn"
                                if out.get("alternate_cpus") else "") + "):"
    lines = [f"10 s multi sine steer (rtol {out['rtol']:g}), {len(out['processes'])} fresh processes, "
             f"{out['repeats']} runs each" + (turns if out.get("interleaved") else " (one after the other):"),
             ("  process  kernel          best wall [ms]  best CPU [ms]  median CPU [ms]  pure-Python reference, "
              "median [ms]  instructions [M]  cycles [M]  IPC")]
    for k, r in enumerate(out["processes"]):
        ins = r.get("instructions")
        cyc = r.get("cycles")
        lines.append(f"  {k:>7}  {r['kernel']:<14}  {1e3 * r['best_wall_s']:>14.2f}  {1e3 * r['best_cpu_s']:>13.2f}"
                     f"  {1e3 * r['median_cpu_s']:>15.2f}  {1e3 * r['median_reference_s']:>38.2f}"
                     + (f"  {ins / 1e6:>16.2f}  {cyc / 1e6:>10.2f}  {ins / cyc:.2f}" if ins and cyc else ""))
    lines.append(f"  spread (max/min): wall {out['spread_best_wall']:.3f}, CPU {out['spread_best_cpu']:.3f}"
                 + (f" (median CPU {out['spread_median_cpu']:.3f})" if out.get("spread_median_cpu") else "")
                 + (f", instructions {out['spread_instructions']:.4f}, cycles {out['spread_cycles']:.3f}"
                    if out.get("spread_instructions") else "")
                 + f" (target <= {out['target_spread']})")
    if out.get("spread_median_reference"):
        lines.append(f"  the pure-Python reference's own spread (median run): {out['spread_median_reference']:.3f}")
    if out.get("clock_GHz"):
        lines.append(f"  clock (cycles / CPU time): {', '.join(f'{g:.2f}' for g in out['clock_GHz'])} GHz")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="issue 19: the compiled sine steer in fresh processes")
    parser.add_argument("--processes", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=16)
    parser.add_argument("--rtol", type=float, default=1e-6)
    parser.add_argument("--json", default=None)
    parser.add_argument("--sequential", action="store_true",
                        help="each process's runs before the next process starts (not taking turns)")
    parser.add_argument("--stay", action="store_true",
                        help="leave each process on the CPU the scheduler gives it (do not alternate CPUs)")
    args = parser.parse_args(argv)
    out = run(args.processes, args.repeats, args.rtol, interleaved=not args.sequential, alternate_cpus=not args.stay,
              progress=lambda k, r: print(f"  process {k}: {1e3 * r['best_wall_s']:.2f} ms", file=sys.stderr))
    text = report(out)
    print(text)
    if args.json:
        from common import write_json
        write_json(args.json, {**out, "table": text})
    return 0


if __name__ == "__main__":
    sys.exit(main())
