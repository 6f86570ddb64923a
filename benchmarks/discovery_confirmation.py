"""Benchmark: discovery's confirmation F-test, iid (``nested_f_test``) or correlated (alpha / M).

    nice -n 10 /work/venv/bin/python benchmarks/discovery_confirmation.py [--out DIR] [--osc-seeds N]

The candidates' confirmation divides F by the noise's variance inflation along the fitted change
(``correlated_f_test``); discovery's confirmation used the iid F-test until this benchmark decided
it (now ``diagnosis.confirmation_f_test``, the correlated one). Each case here runs
``diagnose(..., candidates=[], discover=True)`` once, deciding with the iid test (default) or the
correlated one (``--correlated``), and records for every F-tested finalist both p-values on the
same fits next to the F-test limit ``alpha / M``. (Laws that replace a base brush get no F-test:
they are judged by CV and BIC; only the added force laws are F-tested.) The fits, folds and every other decision are the same either way, so a
case's verdict can differ between the two only where a finalist's two p-values fall on opposite
sides of the limit; such cases are listed (``flips``) and re-run with the other F-test.

Cases: the hidden laws and controls of ``tests/test_discovery.py`` (tests/discovery_rig.py, white
noise 30 N, 15 points per sweep, 3 folds), the CLI test's file, and controls with a slow rig
oscillation made here (white 30 N plus an oscillation of amplitude ``--amplitude``, 30 N by default,
and a period of 1-2 sweeps, random phase per sweep, in both channels) where the iid test is expected
to pass too often.
Every case writes ``DIR/<case>.json`` when done and is skipped when that file exists (resumable);
progress lines go to ``DIR/progress.txt``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from discovery_rig import write_rig_file  # noqa: E402

from vehsim.analysis import diagnosis as D  # noqa: E402
from vehsim.measurements.io import read_measurements  # noqa: E402
from vehsim.measurements.schema import validate_columns  # noqa: E402

POINTS, FOLDS = 15, 3
LAWS = ("mu_sliding_speed", "mu_load", "C_depth", "force_at_sliding", "mu_exp_speed", "C_load_power")
CONTROL_DESIGNS = {"plain": {}, "noisy": {"noise_N": 60.0}, "one_speed": {"speeds": (8.33,)},
                   "one_depth": {"depths": (0.025,)}, "longitudinal_only": {"tests": ("longitudinal",)}}


def cases(osc_seeds: int, amplitude: float = 30.0):
    out = [(f"law_{law}", dict(law=law, seed=3), 0.0) for law in LAWS]
    out.append(("law_mu_load_cli", dict(law="mu_load", seed=8), 0.0))
    out += [(f"control_{name}", dict(law=None, seed=40 + len(str(design)), **design), 0.0)
            for name, design in CONTROL_DESIGNS.items()]
    tag = "" if amplitude == 30.0 else f"{amplitude:g}N_"
    out += [(f"control_osc_{tag}{k}", dict(law=None, seed=200 + k), amplitude) for k in range(osc_seeds)]
    out += [(f"law_osc_{tag}{law}_{k}", dict(law=law, seed=300 + k), amplitude)
            for law in ("mu_load", "force_at_sliding") for k in range(max(osc_seeds // 4, 1))]
    return out


def with_oscillation(data, amplitude, seed):
    """The file's rows with a slow oscillation added to both forces, per sweep (our own noise)."""
    rng = np.random.default_rng(seed + 10_000)
    cols = {k: np.asarray(data[k]) for k in data.columns}
    sweeps = np.asarray(data.sweep_ids())
    for j in np.unique(sweeps):
        at = np.flatnonzero(sweeps == j)
        i = np.arange(at.size)
        for name in ("Fx_N", "Fy_N"):
            period = rng.uniform(1.0, 2.0) * at.size
            cols[name] = cols[name].copy()
            cols[name][at] += amplitude * np.sin(2 * np.pi * i / period + rng.uniform(0, 2 * np.pi))
    return validate_columns(cols, "oscillating rig")


def run_case(name, spec, osc, folder, correlated):
    folder.mkdir(parents=True, exist_ok=True)
    law, seed = spec.pop("law"), spec.pop("seed")
    data = read_measurements(write_rig_file(folder / "rig.csv", law, seed=seed, points=POINTS, **spec))
    if osc:
        data = with_oscillation(data, osc, seed)
    sweeps = np.asarray(data.sweep_ids())
    record = []

    def both(smaller, larger):
        p_iid = D.f_test_p(*D._nested_sums(smaller, larger))
        p_corr = D.correlated_f_test(smaller, larger, sweeps)
        record.append({"p_iid": p_iid, "p_correlated": p_corr})
        return p_corr if correlated else p_iid

    saved = D.confirmation_f_test
    D.confirmation_f_test = lambda smaller, larger, _sweeps: both(smaller, larger)  # what confirm calls
    try:
        t0 = time.process_time()
        result = D.diagnose(data, "double", candidates=[], starts=2, folds=FOLDS, discover=True)
        cpu = time.process_time() - t0
    finally:
        D.confirmation_f_test = saved
    d = result.discovery
    limit = 0.01 / d.laws_tried if d.laws_tried else None
    finalists = [{"effect": r["effect"], "replaces": r["replaces"], "significance": r["significance"],
                  "f_test_p": r["f_test_p"], "cv_block_t": r["cv_block_t"], "cv_block_t_limit": r["cv_block_t_limit"],
                  "cv_improvement": r["cv_improvement"], "plausibility": r["plausibility"]} for r in d.finalists]
    flips = [x for x in record if limit is not None and (x["p_iid"] < limit) != (x["p_correlated"] < limit)]
    return {"case": name, "law": law, "seed": seed, "oscillation_N": osc, "correlated": correlated,
            "discovered": [r["effect"] for r in result.discovered], "laws_tried": d.laws_tried,
            "f_limit": limit, "f_tests": record, "flips": flips, "finalists": finalists,
            "verdict": d.verdict, "cpu_s": cpu}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/results/discovery_confirmation")
    ap.add_argument("--osc-seeds", type=int, default=8)
    ap.add_argument("--amplitude", type=float, default=30.0, help="oscillation amplitude [N] (white noise 30 N)")
    ap.add_argument("--correlated", action="store_true", help="decide with the correlated F-test")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tag = "corr" if args.correlated else "iid"
    for name, spec, osc in cases(args.osc_seeds, args.amplitude):
        path = out / f"{name}_{tag}.json"
        if path.exists():
            continue
        res = run_case(name, dict(spec), osc, out / "files" / name, args.correlated)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(res, indent=1, default=float))
        tmp.replace(path)
        with open(out / "progress.txt", "a") as f:
            f.write(f"{name} [{tag}]: discovered {res['discovered']}; {len(res['f_tests'])} F-tests, "
                    f"{len(res['flips'])} flips; {res['cpu_s']:.0f} s CPU\n")
        print(name, res["discovered"], len(res["flips"]), flush=True)
    rows = [json.loads(p.read_text()) for p in sorted(out.glob(f"*_{tag}.json")) if not p.name.startswith("summary")]
    summary = {"cases": len(rows),
               "controls_with_discovery": [r["case"] for r in rows if r["law"] is None and r["discovered"]],
               "laws_without_discovery": [r["case"] for r in rows if r["law"] is not None and not r["discovered"]],
               "cases_with_flips": [r["case"] for r in rows if r["flips"]],
               "f_tests": sum(len(r["f_tests"]) for r in rows),
               "iid_pass": sum(x["p_iid"] < r["f_limit"] for r in rows for x in r["f_tests"]),
               "correlated_pass": sum(x["p_correlated"] < r["f_limit"] for r in rows for x in r["f_tests"])}
    (out / f"summary_{tag}.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
