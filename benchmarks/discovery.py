"""Benchmark: the ``diagnose --discover`` search, how it was chosen and how long it takes.

    /work/venv/bin/python benchmarks/discovery.py methods [--out DIR]
    /work/venv/bin/python benchmarks/discovery.py sizes --sizes 2000,1000000 [--out DIR]

``methods`` compares three ways to search the law library on the rig files of tests/discovery_rig.py
(each hidden law, 504 rows): (a) the chosen screen (score test of each law's Jacobian column against
the base residual, base Jacobian in) followed by the candidates' confirmation; (b) enumerate-and-fit:
every one-coefficient law fitted jointly with the base (``evaluate_model``, one start), ranked by
RSS; (c) PySINDy's STLSQ (sequentially thresholded least squares, ``pysindy.optimizers.STLSQ``; not
a vehsim dependency, installed by hand for this benchmark) on the same linearised library,
standardised columns, for three thresholds. Printed: time, the law ranked first, the rank of the
true law, the terms STLSQ keeps.

``sizes`` times ``diagnose(..., candidates=[], discover=True)`` on files of the given row counts
(the 3 loads x 2 speeds x 2 depths x 2 tests design, hidden mu(load)); rows above
``DEFAULT_MAX_FIT_SAMPLES`` are fitted on the stratified subsample (:mod:`vehsim.analysis.reduction`).

Every case writes ``DIR/<case>.json`` when done and is skipped when that file exists (resumable);
progress lines go to ``DIR/progress.txt``. Run it under ``nice -n 10``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from discovery_rig import write_rig_file

from vehsim.analysis.candidates import (
    add_candidates,
    model_builder,
)
from vehsim.analysis.diagnosis import diagnose, evaluate_model, sweep_folds
from vehsim.analysis.discovery import (
    _context,
    features,
    law_candidate,
    law_library,
    screen,
)
from vehsim.analysis.fit import FitProblem, fit_model
from vehsim.measurements.io import read_measurements

TRUE_LAW = {"mu_sliding_speed": "rubber_snow_mu_sliding_speed", "mu_load": "rubber_snow_mu_load",
            "C_depth": "rubber_snow_C_snow_depth", "force_at_sliding": "force_step_rubber_snow",
            "mu_exp_speed": "rubber_snow_mu_sliding_speed", "C_load_power": "rubber_snow_C_load"}


def _log(out: Path, text: str):
    print(text, flush=True)
    with open(out / "progress.txt", "a") as f:
        f.write(text + "\n")


def _stlsq(r, J, F, names, threshold):
    from pysindy.optimizers import STLSQ  # lazy: only this benchmark uses pysindy
    X = np.column_stack([J, F])
    scale = np.maximum(np.linalg.norm(X, axis=0), 1e-300)
    Xs = X / scale
    y = r / max(np.linalg.norm(r), 1e-300)
    opt = STLSQ(threshold=threshold, alpha=1e-6, normalize_columns=False)
    opt.fit(Xs, y.reshape(-1, 1))
    coef = np.ravel(opt.coef_)
    kept = [names[j] for j in range(F.shape[1]) if abs(coef[J.shape[1] + j]) > 0]
    return kept


def methods(out: Path):
    base = model_builder("double")
    for law, true_name in TRUE_LAW.items():
        target = out / f"methods_{law}.json"
        if target.exists():
            continue
        path = write_rig_file(out / f"{law}.csv", law, seed=1)
        data = read_measurements(path)
        t0 = time.perf_counter()
        result = diagnose(data, "double", candidates=[], starts=2, discover=True)
        t_all = time.perf_counter() - t0
        d = result.discovery
        base_fit = result.base_fit
        ctx = _context(data, base, base_fit)
        laws = law_library(ctx)
        t0 = time.perf_counter()
        ranked = screen(data, base, base_fit, laws, ctx)
        t_screen = time.perf_counter() - t0
        screen_rank = [r["name"] for r in ranked].index(true_name) + 1 if true_name in [r["name"] for r in ranked] else None
        # (b) enumerate and fit every law jointly with the base
        fold, _ = sweep_folds(data, 5, 0)
        start = base_fit.params | base_fit.fixed
        t0 = time.perf_counter()
        rss = {}
        for one in laws:
            cand, _ = law_candidate(one, ctx)
            problem = FitProblem(data, add_candidates(base, [cand]), None)
            own = [k for k in problem.table if k.startswith(one.name + ".")]
            fit = evaluate_model(problem, start, own, fold, starts=1, cross_validation=False)
            rss[one.name] = fit.rss
        t_enum = time.perf_counter() - t0
        order = sorted(rss, key=rss.get)
        # (c) STLSQ on the linearised library
        t0 = time.perf_counter()
        r, J, F, _ = features(data, base, base_fit, laws, ctx)
        names = [x.name for x in laws]
        stlsq = {str(th): _stlsq(r, J, F, names, th) for th in (0.02, 0.05, 0.1)}
        t_stlsq = time.perf_counter() - t0
        best = result.discovered[0] if result.discovered else None
        row = {"law": law, "rows": len(data), "diagnose_discover_s": t_all,
               "discovery_s": d.seconds["total"], "screen_s": t_screen, "enumerate_fit_s": t_enum,
               "stlsq_s": t_stlsq, "screen_first": ranked[0]["name"], "screen_rank_of_truth": screen_rank,
               "enumerate_first": order[0], "enumerate_rank_of_truth": order.index(true_name) + 1,
               "stlsq_kept": stlsq, "discovered": best["effect"] if best else None,
               "law_text": best["law"] if best else None, "cv_rmse_N": best["cv_rmse_N"] if best else None,
               "base_cv_rmse_N": result.base_cv_rmse_N, "noise_floor_N": result.noise_floor_N,
               "finalists": len(d.finalists), "laws_tried": d.laws_tried}
        target.write_text(json.dumps(row, indent=1))
        _log(out, json.dumps(row))


def sizes(out: Path, sizes_text: str):
    for n in [int(s) for s in sizes_text.split(",")]:
        target = out / f"size_{n}.json"
        if target.exists():
            continue
        points = max(int(round(n / 24)), 5)      # 24 sweeps
        path = write_rig_file(out / f"size_{n}.csv", "mu_load", seed=2, points=points)
        data = read_measurements(path)
        _log(out, f"{len(data)} rows read")
        t0, c0 = time.perf_counter(), time.process_time()
        fit_model(data, "double", starts=2)
        t_fit, c_fit = time.perf_counter() - t0, time.process_time() - c0
        t0, c0 = time.perf_counter(), time.process_time()
        result = diagnose(data, "double", candidates=[], starts=2, discover=True)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        best = result.discovered[0] if result.discovered else None
        row = {"rows": len(data), "diagnose_discover_s": wall, "diagnose_discover_cpu_s": cpu,
               "discovery_s": result.discovery.seconds, "base_fit_s": t_fit, "base_fit_cpu_s": c_fit,
               "ratio_to_base_fit": wall / t_fit, "load_average": os.getloadavg()[0], "law": best["law"] if best else None,
               "cv_rmse_N": best["cv_rmse_N"] if best else None, "noise_floor_N": result.noise_floor_N,
               "reduction": result.reduction}
        target.write_text(json.dumps(row, indent=1))
        Path(path).unlink()
        _log(out, json.dumps(row))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("what", choices=("methods", "sizes"))
    p.add_argument("--sizes", default="2000,1000000")
    p.add_argument("--out", default="/tmp/vehsim-discovery-bench")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.what == "methods":
        methods(out)
    else:
        sizes(out, args.sizes)


if __name__ == "__main__":
    main()
