"""Benchmark: the block test with the runs' correlation, re-applied to the recorded vehicle calibration.

``docs/figures/vehicle_calibration_held.json`` (benchmarks/vehicle_calibration.py, held base) keeps for
every case and candidate the per-block held-out MSEs of base and candidate, and for every look-alike
separation both candidates'. The block z of each is recomputed here two ways, as independent blocks
(the rule the calibration ran with; checked to reproduce the recorded z exactly) and with the blocks'
runs (``verdict.block_ratio_z(x, runs)``), and every decision whose class (clear pass, borderline,
clear fail; margin rule) changes is listed with the case's verdict class. A verdict depends on the
block z only through that class, so a case none of whose rows changes class keeps its verdict
exactly. The calibration's sets have 5 runs of 3 blocks (1.5 s runs).

    /work/venv/bin/python benchmarks/block_rule_recorded.py [--json FILE]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from vehsim.analysis.verdict import BLOCK_Z_CRIT, block_correlation, block_ratio_z, decide

TINY = np.finfo(float).tiny
DEFAULT = Path(__file__).resolve().parents[1] / "docs" / "figures" / "vehicle_calibration_held.json"


def decision(z):
    """The block z's decision class, as the diagnosis makes it (``verdict.decide``, margin rule)."""
    return decide("block z", z, BLOCK_Z_CRIT, "").outcome


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=str(DEFAULT))
    args = ap.parse_args()
    cases = json.loads(Path(args.json).read_text())["cases"]
    rows, rho_hat = 0, []
    changed = {"significance": [], "separation": []}
    for c in cases:
        v = c["vehsim"]
        runs = np.repeat(np.arange(len(v["block_sizes"]) // 3), 3)
        base = np.maximum(np.array(v["base_block_mse"]), TINY)
        mse = {}
        for cand in v["candidates"]:
            if not cand.get("block_mse"):
                continue
            mse[cand["effect"]] = np.maximum(np.array(cand["block_mse"]), TINY)
            x = np.log(base / mse[cand["effect"]])
            old = block_ratio_z(x)
            if abs(old - cand["cv_block_t"]) > 1e-9 * max(1.0, abs(old)):
                raise SystemExit(f"{c['key']} {cand['effect']}: recomputed z {old} is not the recorded "
                                 f"{cand['cv_block_t']}")
            new = block_ratio_z(x, runs)
            rows += 1
            rho_hat.append(block_correlation(x, runs))
            if decision(old) != decision(new):
                changed["significance"].append((c["key"], cand["effect"], old, new, c["vehsim"]["class"]))
        for s in v.get("separation", []):
            a, b = s["effects"]
            x = np.log(mse[b] / mse[a])
            old, new = block_ratio_z(x), block_ratio_z(x, runs)
            if decision(old) != decision(new):
                changed["separation"].append((c["key"], f"{a} vs {b}", old, new, s["outcome"]))
    rho_hat = np.array(rho_hat)
    print(f"{len(cases)} cases, {rows} candidate rows; rho read from the blocks: median {np.median(rho_hat):.2f}, "
          f"> 0 in {100 * np.mean(rho_hat > 0):.0f} % of rows")
    for what, entries in changed.items():
        print(f"{what}: {len(entries)} decisions change class"
              + (" (separations keep the independent rule; listed: what the correction would do)"
                 if what == "separation" else ""))
        for key, name, old, new, outcome in entries:
            print(f"  {key:32s} {name:38s} z {old:5.2f} -> {new:5.2f} ({decision(old)} -> {decision(new)}; "
                  f"{'case' if what == 'significance' else 'separation'} {outcome})")


if __name__ == "__main__":
    main()
