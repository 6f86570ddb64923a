"""Benchmark: the vehicle block test's level and power when neighbouring blocks of a run are correlated.

The per-block log ratios are drawn here (not from vehsim's replays): ``R`` runs of ``n`` blocks, in
each run a Gaussian AR(1) series with lag-1 correlation ``rho`` between neighbouring blocks, every
block times its own scale ``exp(1.5 N(0, 1))`` (scales over about two decades, blocks of very
different information, as the calibration's: an effect that shows only while the wheels slide).

- **Null**: the rate at which :func:`vehsim.analysis.verdict.block_ratio_z` passes (z > 1.645)
  and passes clearly (z > 1.97, beyond the margin band), with the blocks' runs given (today's rule:
  the within-run correlation estimated and both halves deflated) and without (every block
  independent, the rule before), with Monte-Carlo standard errors.
- **Power on uneven gains**: the effect acts in the second half of each run's blocks (the
  manoeuvre phase) of a random 70 % of the runs, with a log-normal gain ``g exp(N(0, 1))`` per
  block, over the same noise.

    /work/venv/bin/python benchmarks/block_test_correlation.py [--draws N] [--out FILE.json]

Resumable: each finished configuration is a line of ``--progress`` (JSON lines), skipped on a rerun.
Deterministic draws (one seed per configuration).
"""

from __future__ import annotations

import argparse
import json
import time
import zlib
from pathlib import Path

import numpy as np

from common import machine  # benchmarks/common.py (the script's folder is on sys.path)
from vehsim.analysis.verdict import BLOCK_Z_CRIT, MARGIN, block_correlation, block_ratio_z

CLEAR = BLOCK_Z_CRIT * (1 + MARGIN)
SHAPES = [(5, 3), (4, 6), (6, 5), (2, 10), (1, 12), (1, 30)]   # (runs, blocks per run)
RHOS = [0.0, 0.3, 0.5, 0.8]
POWER_SHAPES = [(5, 3), (4, 6), (6, 5)]
POWER_RHOS = [0.0, 0.5]
GAINS = [0.5, 1.0, 2.0]


def ar1(rng, n, rho):
    e = rng.standard_normal(n)
    for k in range(1, n):
        e[k] = rho * e[k - 1] + np.sqrt(1 - rho**2) * e[k]
    return e


def draw(rng, n_runs, n_blocks, rho):
    x = np.concatenate([np.exp(1.5 * rng.standard_normal(n_blocks)) * ar1(rng, n_blocks, rho) for _ in range(n_runs)])
    return x, np.repeat(np.arange(n_runs), n_blocks)


def rates(z):
    z = np.asarray(z)
    p, c = float(np.mean(z > BLOCK_Z_CRIT)), float(np.mean(z > CLEAR))
    return {"pass": p, "pass_se": float(np.sqrt(p * (1 - p) / z.size)), "clear": c,
            "clear_se": float(np.sqrt(c * (1 - c) / z.size))}


def run_config(kind, shape, rho, gain, draws):
    rng = np.random.default_rng(zlib.crc32(json.dumps([kind, shape, rho, gain]).encode()))
    new, old, rho_hat = [], [], []
    for _ in range(draws):
        x, runs = draw(rng, *shape, rho)
        if kind == "power":
            n = shape[1]
            active = np.tile(np.arange(n) >= n // 2, shape[0]) & np.repeat(rng.random(shape[0]) < 0.7, n)
            x = x + active * gain * np.exp(rng.standard_normal(x.size))
        new.append(block_ratio_z(x, runs))
        old.append(block_ratio_z(x))
        rho_hat.append(block_correlation(x, runs))
    return {"kind": kind, "runs": shape[0], "blocks_per_run": shape[1], "rho": rho, "gain": gain, "draws": draws,
            "with_runs": rates(new), "independent": rates(old), "rho_hat_median": float(np.median(rho_hat)),
            "same_z": float(np.mean(np.array(new) == np.array(old)))}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=2000)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs" / "figures"
                                         / "block_test_correlation.json"))
    ap.add_argument("--progress", default="/tmp/block_test_correlation.jsonl")
    args = ap.parse_args()
    configs = [("null", s, r, 0.0) for s in SHAPES for r in RHOS] + \
              [("power", s, r, g) for s in POWER_SHAPES for r in POWER_RHOS for g in GAINS]
    progress = Path(args.progress)
    done = {}
    if progress.exists():
        for line in progress.read_text().splitlines():
            row = json.loads(line)
            done[(row["kind"], (row["runs"], row["blocks_per_run"]), row["rho"], row["gain"], row["draws"])] = row
    rows = []
    t0 = time.perf_counter()
    for kind, shape, rho, gain in configs:
        key = (kind, shape, rho, gain, args.draws)
        row = done.get(key) or run_config(kind, shape, rho, gain, args.draws)
        if key not in done:
            with progress.open("a") as f:
                f.write(json.dumps(row) + "\n")
        rows.append(row)
        w, o = row["with_runs"], row["independent"]
        print(f"{kind:5s} {shape[0]} runs x {shape[1]:2d} blocks rho {rho:.1f} gain {gain:.1f}: "
              f"with runs {100 * w['pass']:5.1f} +- {100 * w['pass_se']:.1f} % (clear {100 * w['clear']:5.1f}), "
              f"independent {100 * o['pass']:5.1f} +- {100 * o['pass_se']:.1f} % (clear {100 * o['clear']:5.1f}); "
              f"rho_hat median {row['rho_hat_median']:.2f}, same z {100 * row['same_z']:.0f} %", flush=True)
    out = {"machine": machine(), "draws": args.draws, "seconds": time.perf_counter() - t0, "rows": rows}
    tmp = Path(args.out).with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=1))
    tmp.replace(args.out)


if __name__ == "__main__":
    main()
