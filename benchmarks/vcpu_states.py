"""Is a slow fresh process the process, or the vCPU it ran on? (issue 19, item "the fast case the only case")

Run from the repository root (not collected by pytest)::

    python benchmarks/vcpu_states.py [--processes 16] [--rounds 10] [--sets 4] [--json out.json]

Starts ``--processes`` fresh processes, pinned alternately to CPU 0 and CPU 1 (``taskset``), and
starts every other pair with address-space layout randomisation off (``setarch -R``), so each of
the four cells (randomised or not x CPU 0 or 1) holds the same number of processes. The processes
then take turns, one run each per round, of four workloads timed in CPU time
(``time.thread_time``):

* ``sim``: the compiled 10 s multi sine steer at rtol 1e-6 (``simulate``, as ``fresh_processes.py``);
* ``rhs``: the compiled right-hand side alone in a compiled loop over the run's samples;
* ``py``: a fixed pure-Python loop (no vehsim, no numpy; ``fresh_processes.REFERENCE``, the
  reference every run of ``fresh_processes.py`` is preceded by);
* ``np``: a fixed chain of small numpy matrix products.

Each run is reported relative to the median of its round, so a change of the machine's state
between rounds cancels and what is left is per process (a slow kind of process) or per CPU (a slow
vCPU during that round). The cells tell which: a layout effect would separate the randomised from
the fixed-layout processes; a vCPU effect moves every process pinned to that CPU alike.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from fresh_processes import REFERENCE, _ask, _start  # noqa: E402

WORKLOADS = ("sim", "rhs", "py", "np")

CHILD = r"""
import json, sys, time
sys.path.insert(0, {here!r})
import numpy as np
import breakdown
from vehsim.maneuvers import make_maneuver
from vehsim.tires import make_tire
from vehsim.vehicle import simulate

maneuver, tire = make_maneuver("sine-steer"), make_tire("multi")
result = simulate(maneuver, tire=tire, contributions=False, rtol=1e-6)
rhs, record, layout, n = breakdown.compiled_rhs(maneuver, tire)
ts = np.ascontiguousarray(result.t, float)
ys = np.ascontiguousarray(np.column_stack([result.states[k] for k in layout.names]))
dy = np.empty(n)
loops = breakdown._loops()
loops["rhs"](rhs, ts, ys, record, dy, 1)
A = np.random.default_rng(0).random((60, 60))
{reference}

def npy():
    B = A
    for _ in range(200):
        B = np.tanh(A @ B * 1e-2)
    return B


def timed(f):
    start = time.thread_time()
    f()
    return time.thread_time() - start


print("ready", flush=True)
for line in sys.stdin:
    if line.strip() != "run":
        break
    row = {{"sim": timed(lambda: simulate(maneuver, tire=tire, contributions=False, rtol=1e-6)),
            "rhs": timed(lambda: loops["rhs"](rhs, ts, ys, record, dy, 5)), "py": reference(), "np": timed(npy),
            "cpu": int(open("/proc/self/stat").read().rsplit(")", 1)[1].split()[36])}}
    print(json.dumps(row), flush=True)
"""


def _cell(k: int) -> tuple[bool, int]:
    """(layout randomised, CPU) of process ``k``: pairs alternate the layout, processes the CPU."""
    return (k // 2) % 2 == 1, k % 2


def one_set(processes: int = 16, rounds: int = 10) -> dict:
    """One set: every run of every process, relative to its round's median, and per-cell figures."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    code = CHILD.format(here=str(HERE), reference=REFERENCE)
    procs = []
    try:
        for k in range(processes):
            randomised, cpu = _cell(k)
            prefix = ([] if randomised else ["setarch", "-R"]) + ["taskset", "-c", str(cpu)]
            procs.append(_start(code, env, prefix))
        runs = [[] for _ in procs]
        for _ in range(rounds):
            for k, p in enumerate(procs):
                runs[k].append(_ask(p, "run"))
        for p in procs:
            p.stdin.write("stop\n")
            p.stdin.flush()
            p.wait(timeout=60)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    out = {"processes": processes, "rounds": rounds, "cells": {}, "relative": {}}
    for key in WORKLOADS:
        a = np.array([[r[key] for r in rs] for rs in runs])            # process x round [s]
        rel = a / np.median(a, axis=0)
        out["relative"][key] = np.round(rel, 3).tolist()
        for k in range(processes):
            randomised, cpu = _cell(k)
            cell = out["cells"].setdefault(f"{'randomised' if randomised else 'fixed layout'}, CPU {cpu}", {})
            cell.setdefault(key, []).append(float(np.median(a[k])))
    for cell in out["cells"].values():
        for key in WORKLOADS:
            values = cell[key]
            cell[key] = {"median_ms": [round(1e3 * v, 3) for v in values], "spread": max(values) / min(values)}
    # per round and CPU: the mean relative time of the processes pinned there (a vCPU's state)
    out["cpu_round_relative"] = {
        key: {cpu: np.round(np.mean([out["relative"][key][k] for k in range(processes) if _cell(k)[1] == cpu],
                                    axis=0), 3).tolist() for cpu in (0, 1)} for key in WORKLOADS}
    return out


def report(sets: list) -> str:
    lines = []
    for i, s in enumerate(sets):
        lines.append(f"set {i + 1}: {s['processes']} processes, {s['rounds']} rounds; spread (max / min) of the "
                     "processes' median runs per cell")
        for name, cell in s["cells"].items():
            lines.append(f"  {name:<22}" + "  ".join(f"{key} {cell[key]['spread']:.3f}" for key in WORKLOADS))
        for cpu in (0, 1):
            row = s["cpu_round_relative"]["py"][cpu]
            lines.append(f"  pure Python on CPU {cpu}, per round (mean of its processes / round median): "
                         + " ".join(f"{v:.2f}" for v in row))
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="issue 19: slow fresh processes, process or vCPU")
    parser.add_argument("--processes", type=int, default=16)
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--sets", type=int, default=4)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if not (shutil.which("taskset") and shutil.which("setarch")) or len(os.sched_getaffinity(0)) < 2:
        print("needs taskset, setarch and two CPUs", file=sys.stderr)
        return 2
    sets = [one_set(args.processes, args.rounds) for _ in range(args.sets)]
    text = report(sets)
    print(text)
    if args.json:
        from common import machine, write_json
        write_json(args.json, {"machine": machine(), "sets": sets, "table": text})
    return 0


if __name__ == "__main__":
    sys.exit(main())
