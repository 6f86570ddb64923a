"""Benchmark: would the rig ladder keep its verdicts with the vehicle's block test? (issue 14). Not collected by pytest.

The ladder judges each step's held-out gain with the log-ratio t (``verdict.log_ratio_t`` against
``t_0.95(B - 1)``); the vehicle diagnosis uses ``verdict.block_gain_z`` against 1.645. One greedy
ladder per rig file of the rig calibration's generator (``benchmarks/calibration/rig.py``,
independent of vehsim's kernels): every step's held-out errors are recorded and both statistics
computed on the same blocks, so the two rules are compared on identical fits. Reported per file:
each judged step with both statistics and their decision classes (clear pass, borderline, clear
fail; margin rule), and whether any class differs (then the ladder's path could differ).

    /work/venv/bin/python benchmarks/ladder_block_rule.py [--controls N] [--seeds N] [--strengths 0.25,0.5,1]
        [--progress FILE.jsonl]

Resumable: one JSON line per file in ``--progress``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from calibration import rig  # noqa: E402
from vehsim import read_measurements  # noqa: E402
from vehsim.analysis import ladder as L  # noqa: E402
from vehsim.analysis.verdict import BLOCK_Z_CRIT, block_gain_z, decide  # noqa: E402


def cls(stat, crit):
    """The decision class of ``stat`` against ``crit`` (``verdict.decide``, the diagnosis's margin rule)."""
    return decide("", stat, crit, "").outcome


def one(case, work):
    rows, info = rig.make_case(case)
    path = rig.write_rig_csv(Path(work) / f"{case.key}.csv", rows, [f"ladder block rule {case.key}"])
    data = read_measurements(path)
    seen = []
    orig = L.log_ratio_t

    def recorded(a, b, blocks):
        t = orig(a, b, blocks)
        n_blocks = int(np.max(blocks)) + 1
        from scipy import stats
        seen.append({"t": float(t), "t_crit": float(stats.t.ppf(0.95, max(n_blocks - 1, 1))),
                     "z": block_gain_z(a, b, blocks), "blocks": n_blocks})
        return t
    L.log_ratio_t = recorded
    try:
        lad = L.ladder(data, base=info["base"])
    finally:
        L.log_ratio_t = orig
    steps = []
    for s in seen:
        s["t_class"], s["z_class"] = cls(max(s["t"], 0), s["t_crit"]), cls(max(s["z"], 0), BLOCK_Z_CRIT)
        steps.append(s)
    added = [st.get("added") for st in lad.steps[1:]] if hasattr(lad, "steps") else None
    return {"key": case.key, "effect": case.effect, "strength": case.strength, "base": info["base"],
            "added": added, "steps": steps, "differs": any(s["t_class"] != s["z_class"] for s in steps)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controls", type=int, default=5, help="control files per base (ensemble A)")
    ap.add_argument("--seeds", type=int, default=1, help="files per effect and strength (ensemble A)")
    ap.add_argument("--strengths", default="1.0", help="comma-separated effect strengths")
    ap.add_argument("--progress", default="/tmp/ladder_block_rule.jsonl")
    a = ap.parse_args()
    todo = [rig.Case("A", None, 0.0, s, b) for s in range(a.controls) for b in ("double", "single")]
    todo += [rig.Case("A", e, float(k), s) for e in rig.EFFECTS for k in a.strengths.split(",")
             for s in range(a.seeds)]
    prog = Path(a.progress)
    done = {json.loads(x)["key"] for x in prog.read_text().splitlines()} if prog.exists() else set()
    with tempfile.TemporaryDirectory() as work:
        for case in todo:
            if case.key in done:
                continue
            r = one(case, work)
            with prog.open("a") as f:
                f.write(json.dumps(r) + "\n")
            print(r["key"], "added", r["added"], "differs" if r["differs"] else "same",
                  [(round(s["t"], 2), round(s["t_crit"], 2), round(s["z"], 2), s["t_class"], s["z_class"])
                   for s in r["steps"]], flush=True)


if __name__ == "__main__":
    main()
