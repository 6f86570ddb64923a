"""Calibration of the rig diagnosis (issue 14, item 6): how often ``vehsim.diagnose`` names the right
effect, how often it names one that is not there, and how close it comes to the statistical limit.

Ensembles of rig CSV files are made by code written for this benchmark (``benchmarks/calibration``,
independent of vehsim's kernels; it does not import vehsim): the thesis's brush contacts integrated
numerically along the patch, its snow braking, bulldozing and digging, each hidden effect at 25, 50,
100 and 200 % of its reference size, and controls with nothing hidden. Ensemble A's truth base is
the thesis's model (vehsim's base can represent it); ensemble B's contacts have a flatter pressure
distribution (it cannot). Each file is read with ``vehsim.read_measurements`` and diagnosed with
``vehsim.diagnose`` at its defaults; beside it the oracle (``calibration/oracle.py``) tests the
true effect within the true model family with the noise known.

    python benchmarks/diagnosis_calibration.py [--quick] [--workers 2] [--seeds 5] [--controls 12]
        [--work DIR] [--json docs/figures/diagnosis_calibration.json]
        [--figure docs/figures/diagnosis_calibration.png]

Resumable: every case's result is a JSON file in ``--work`` (default ``/tmp/vehsim-calibration``),
stamped with a fingerprint of vehsim's and the benchmark's sources; a rerun skips the cases whose
result has the current fingerprint. Not collected by pytest (``tests/test_calibration.py`` runs
``--quick``'s pieces).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from calibration import rig  # noqa: E402  (benchmarks/ on sys.path)

STRENGTHS = (0.25, 0.5, 1.0, 2.0)
#: vehsim's family level; the oracle uses it over vehsim's own candidate count (Bonferroni m).
FAMILY_ALPHA = 0.01


def fingerprint() -> str:
    """Hash of vehsim's and this benchmark's sources: results of other code are recomputed."""
    import vehsim
    h = hashlib.sha256()
    roots = [Path(vehsim.__file__).resolve().parent, HERE / "calibration"]
    files = sorted(p for r in roots for p in r.rglob("*.py")) + [Path(__file__).resolve()]
    for p in files:
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def cases(seeds: int, controls: int, ensembles=("A", "B"), effects=rig.EFFECTS, strengths=STRENGTHS):
    out = []
    for ens in ensembles:
        for base in ("double", "single"):
            out += [rig.Case(ens, None, 0.0, seed, base) for seed in range(controls)]
        for eff in effects:
            for k in strengths:
                out += [rig.Case(ens, eff, k, seed) for seed in range(seeds)]
    return out


def _classify(d: dict) -> str:
    """Verdict class: the named effect, ``borderline``, ``partly`` (significant, explains too little)
    or ``none``."""
    if d["missing_effect"]:
        return d["missing_effect"]
    if str(d.get("verdict", "")).lower().startswith("borderline"):   # the answer itself is borderline, not
        return "borderline"                                           # only a side decision (a look-alike)
    if any(c.get("significant") for c in d["candidates"]):
        return "partly"
    return "none"


def run_case(case: rig.Case, work: str, stamp: str) -> dict:
    """Make, write, read and diagnose one rig file; run the oracle beside it."""
    from threadpoolctl import threadpool_limits

    from calibration import oracle
    from vehsim import diagnose, read_measurements

    with threadpool_limits(1):
        t0 = time.perf_counter()
        rows, info = rig.make_case(case)
        files = Path(work) / "files"
        files.mkdir(parents=True, exist_ok=True)
        path = rig.write_rig_csv(files / f"{case.key}.csv", rows,
                                 [f"calibration case {case.key}: truth {info['base']} contacts, pressure "
                                  f"{rig.ENSEMBLES[case.ensemble]}, hidden {case.effect} x {case.strength}",
                                  f"noise floor (RMS of the added noise) {info['noise_floor_N']:.3f} N"])
        data = read_measurements(path)
        t1 = time.perf_counter()
        diag = diagnose(data, base=info["base"]).to_dict()
        t2 = time.perf_counter()
        # vehsim's Bonferroni m: the candidates its loop tried (rows, and those with no effect on the data)
        m = len(diag["candidates"]) + sum(str(s.get("reason", "")).startswith("no effect on these data")
                                          for s in diag["skipped"])
        alpha = FAMILY_ALPHA / max(m, 1)
        y = np.where(rows["test"] == "longitudinal", rows["Fx_N"], rows["Fy_N"])
        tested = [case.effect] if case.effect else [e for e in rig.EFFECTS
                                                    if info["base"] == "single" or e != "snow_snow"]
        ora, crit = oracle.oracle_test(info["truth"], rows, y, info["sweep_noise"], tested, alpha,
                                       rig.amplitude(case.effect, case.strength) if case.effect else None)
        lam = (oracle.noncentrality(info["truth"], rows, info["clean"], info["sweep_noise"]) if case.effect
               else 0.0)
        t3 = time.perf_counter()
    eff_rms = float(np.sqrt(np.mean(info["effect"] ** 2)))
    cls = _classify(diag)
    return {
        "key": case.key, "fingerprint": stamp, "ensemble": case.ensemble, "effect": case.effect,
        "strength": case.strength, "seed": case.seed, "base": info["base"],
        "noise_floor_true_N": info["noise_floor_N"], "effect_rms_N": eff_rms,
        "effect_size": eff_rms / info["noise_floor_N"],
        "vehsim": {"class": cls, "missing_effect": diag["missing_effect"], "ambiguous_with": diag["ambiguous_with"],
                   "nothing_missing": diag["nothing_missing"], "borderline": bool(diag.get("borderline")),
                   "verdict": diag["verdict"], "noise_floor_N": diag["noise_floor_N"],
                   "base_rmse_N": diag["base_rmse_N"], "base_cv_rmse_N": diag["base_cv_rmse_N"],
                   "candidates": [{k: c.get(k) for k in ("effect", "cv_rmse_N", "f_test_p", "cv_block_t", "cv_block_t_limit",
                                                         "cv_improvement", "explained_fraction", "significant",
                                                         "explains", "params")} for c in diag["candidates"]]},
        "oracle": {"alpha": alpha, "crit": crit, "tests": ora, "noncentrality": lam,
                   "analytic_power": oracle.analytic_power(lam, crit) if case.effect else None,
                   "named": (ora[case.effect]["reject"] if case.effect
                             else any(v["reject"] for v in ora.values()))},
        "seconds": {"make_read": t1 - t0, "diagnose": t2 - t1, "oracle": t3 - t2},
    }


def _store(work: Path, result: dict):
    from vehsim.io.atomic import write_text_atomic
    write_text_atomic(work / "results" / f"{result['key']}.json", json.dumps(result, default=float))


def _load(work: Path, stamp: str) -> dict:
    out = {}
    for p in (work / "results").glob("*.json"):
        try:
            r = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if r.get("fingerprint") == stamp:
            out[r["key"]] = r
    return out


def run_all(todo, work: Path, stamp: str, workers: int):
    done = _load(work, stamp)
    pending = [c for c in todo if c.key not in done]
    print(f"{len(todo)} cases, {len(todo) - len(pending)} done before (fingerprint {stamp}), "
          f"{len(pending)} to run on {workers} worker(s)", flush=True)
    t0 = time.perf_counter()
    if pending:
        import multiprocessing as mp
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(run_case, c, str(work), stamp): c for c in pending}
            for j, fut in enumerate(as_completed(futures), 1):
                r = fut.result()
                _store(work, r)
                done[r["key"]] = r
                el = time.perf_counter() - t0
                print(f"[{j}/{len(pending)}] {r['key']}: vehsim {r['vehsim']['class']}, oracle "
                      f"{'named' if r['oracle']['named'] else 'none'} (size {r['effect_size']:.2f} noise floors; "
                      f"diagnose {r['seconds']['diagnose']:.1f} s); elapsed {el / 60:.1f} min, "
                      f"ETA {el / j * (len(pending) - j) / 60:.1f} min", flush=True)
    return [done[c.key] for c in todo]


# -- summary ---------------------------------------------------------------------------------------
COLUMNS = ("none", "partly", "borderline", "snow_snow", "snow_braking", "bulldozing", "digging", "offset",
           "rolling_resistance")


def _miss_reasons(sel, eff) -> dict:
    """Why vehsim did not name ``eff`` where it was hidden: counts per reason.

    ``partly``: its candidate was significant but removed < 50 % of the CV error above vehsim's
    noise floor; ``partly_but_explains_with_true_floor``: of those, how many would explain with the
    true noise RMS of the file (vehsim's floor, from sample-to-sample differences, misses the slow
    rig oscillation); ``f_test``, ``block_t`` (t at or below its limit), ``cv_gain`` (< 2 %): failed tests of a
    candidate that was not significant; ``other_named``: another effect was named.
    """
    out = {"partly": 0, "partly_but_explains_with_true_floor": 0, "f_test": 0, "block_t": 0, "cv_gain": 0,
           "other_named": 0}
    for r in sel:
        v = r["vehsim"]
        if v["missing_effect"] == eff:
            continue
        if v["missing_effect"]:
            out["other_named"] += 1
            continue
        c = next((c for c in v["candidates"] if c["effect"] == eff), None)
        if c is None:
            continue
        if c["significant"]:
            out["partly"] += 1
            floor = r["noise_floor_true_N"]
            base = v["base_cv_rmse_N"]
            if base > floor and 1 - (c["cv_rmse_N"] ** 2 - floor**2) / (base**2 - floor**2) >= 0.5:
                out["partly_but_explains_with_true_floor"] += 1
            continue
        alpha = r["oracle"]["alpha"]
        out["f_test"] += int(not (c["f_test_p"] is not None and c["f_test_p"] < alpha))
        out["block_t"] += int(not c["cv_block_t"] > (c.get("cv_block_t_limit") or 1.69))
        out["cv_gain"] += int(not c["cv_improvement"] >= 0.02)
    return out


def summarize(results) -> dict:
    out = {}
    for ens in sorted({r["ensemble"] for r in results}):
        rs = [r for r in results if r["ensemble"] == ens]
        rows_names = [f"control-{b}" for b in ("double", "single")] + list(rig.EFFECTS)
        confusion = {}
        for name in rows_names:
            sel = [r for r in rs if (r["effect"] or f"control-{r['base']}") == name]
            counts = {c: 0 for c in COLUMNS}
            for r in sel:
                c = r["vehsim"]["class"]
                counts[c if c in counts else "partly"] = counts.get(c, 0) + 1
            confusion[name] = counts
        controls = [r for r in rs if r["effect"] is None]
        fp = [r for r in controls if r["vehsim"]["missing_effect"]]
        oracle_fp = [r for r in controls if r["oracle"]["named"]]
        power = []
        for eff in rig.EFFECTS:
            for k in STRENGTHS:
                sel = [r for r in rs if r["effect"] == eff and r["strength"] == k]
                if not sel:
                    continue
                power.append({
                    "effect": eff, "strength": k, "n": len(sel),
                    "size_noise_floors": float(np.mean([r["effect_size"] for r in sel])),
                    "vehsim_power": float(np.mean([r["vehsim"]["missing_effect"] == eff for r in sel])),
                    "vehsim_named_or_lookalike": float(np.mean(
                        [r["vehsim"]["missing_effect"] == eff or eff in (r["vehsim"]["ambiguous_with"] or [])
                         for r in sel])),
                    "vehsim_wrong_effect": float(np.mean(
                        [bool(r["vehsim"]["missing_effect"]) and r["vehsim"]["missing_effect"] != eff for r in sel])),
                    "misses": _miss_reasons(sel, eff),
                    "oracle_power": float(np.mean([r["oracle"]["named"] for r in sel])),
                    "oracle_analytic_power": float(np.mean([r["oracle"]["analytic_power"] for r in sel])),
                })
        borderline = sum(r["vehsim"]["verdict"].lower().startswith("borderline") for r in rs)
        misses = [p for p in power if p["oracle_analytic_power"] >= 0.99 and p["vehsim_power"] < 0.9]
        out[ens] = {
            "truth_pressure": rig.ENSEMBLES[ens], "cases": len(rs), "confusion": confusion,
            "controls": len(controls), "false_positives": len(fp),
            "false_positive_rate": len(fp) / max(len(controls), 1),
            "false_positive_verdicts": [f"{r['key']}: {r['vehsim']['missing_effect']}" for r in fp],
            "oracle_false_positive_rate": len(oracle_fp) / max(len(controls), 1),
            "power": power, "borderline": borderline, "borderline_rate": borderline / max(len(rs), 1),
            "targets": {
                "false_positive_rate_le_5pct": len(fp) / max(len(controls), 1) <= 0.05,
                "power_ge_90pct_where_oracle_ge_99pct": (not misses) if ens == "A" else None,
                "misses": [f"{p['effect']} at {100 * p['strength']:.0f} %: vehsim {100 * p['vehsim_power']:.0f} %, "
                           f"oracle {100 * p['oracle_analytic_power']:.0f} %" for p in misses],
                "borderline_le_10pct": borderline / max(len(rs), 1) <= 0.10,
            },
            "diagnose_seconds_median": float(np.median([r["seconds"]["diagnose"] for r in rs])),
        }
    return out


def plot(summary: dict, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ens = sorted(summary)
    fig = plt.figure(figsize=(13, 8.5))
    gs = fig.add_gridspec(2, 4, height_ratios=[1.1, 1.0], hspace=0.55, wspace=0.35)
    for j, e in enumerate(ens[:2]):
        ax = fig.add_subplot(gs[0, 2 * j:2 * j + 2])
        conf = summary[e]["confusion"]
        rows = [r for r in conf if sum(conf[r].values())]
        M = np.array([[conf[r][c] for c in COLUMNS] for r in rows], float)
        frac = M / np.maximum(M.sum(axis=1, keepdims=True), 1)
        ax.imshow(frac, cmap="Blues", vmin=0, vmax=1, aspect="auto")
        for a in range(M.shape[0]):
            for b in range(M.shape[1]):
                if M[a, b]:
                    ax.text(b, a, f"{int(M[a, b])}", ha="center", va="center",
                            color="white" if frac[a, b] > 0.6 else "black", fontsize=8)
        ax.set_xticks(range(len(COLUMNS)), [c.replace("_", "\n") for c in COLUMNS], fontsize=7)
        ax.set_yticks(range(len(rows)), rows, fontsize=8)
        ax.set_xlabel("vehsim verdict")
        s = summary[e]
        ax.set_title(f"ensemble {e} (truth pressure {s['truth_pressure']}): false positives "
                     f"{s['false_positives']}/{s['controls']}, borderline {s['borderline']}/{s['cases']}", fontsize=9)
    markers = {"A": "o", "B": "s"}
    for i, eff in enumerate(rig.EFFECTS):
        ax = fig.add_subplot(gs[1, i])
        for e in ens:
            pts = [p for p in summary[e]["power"] if p["effect"] == eff]
            if not pts:
                continue
            x = [p["size_noise_floors"] for p in pts]
            ax.plot(x, [p["vehsim_power"] for p in pts], markers[e] + "-", color="C0", label=f"vehsim, {e}")
            ax.plot(x, [p["oracle_analytic_power"] for p in pts], markers[e] + "--", color="C3", mfc="none",
                    label=f"oracle, {e}")
        ax.set_xscale("log")
        from matplotlib.ticker import NullFormatter, ScalarFormatter
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        sizes = [p["size_noise_floors"] for e in ens for p in summary[e]["power"] if p["effect"] == eff]
        if sizes:             # decade ticks over the sizes drawn (bulldozing 0.01-0.05, snow-snow 7-20)
            lo, hi = min(sizes) / 1.5, max(sizes) * 1.5
            ax.set_xlim(lo, hi)
            ax.set_xticks([v for v in (0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30) if lo <= v <= hi])
        ax.set_ylim(-0.03, 1.03)
        ax.set_title(eff, fontsize=9)
        ax.set_xlabel("effect RMS / noise floor")
        if i == 0:
            ax.set_ylabel("power (right effect named)")
        if ax.lines and i == 0:
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle("vehsim.diagnose on independent rig ensembles: confusion matrix and power vs the oracle", fontsize=11)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="1 control + the strongest snow braking, ensemble A")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=4, help="files per effect and strength")
    ap.add_argument("--controls", type=int, default=10, help="control files per base and ensemble")
    ap.add_argument("--work", default="/tmp/vehsim-calibration")
    ap.add_argument("--json", default=str(HERE.parent / "docs" / "figures" / "diagnosis_calibration.json"))
    ap.add_argument("--figure", default=str(HERE.parent / "docs" / "figures" / "diagnosis_calibration.png"))
    ap.add_argument("--summary-only", action="store_true",
                    help="only summarise and plot the results in --work (whatever code made them)")
    a = ap.parse_args(argv)
    if a.quick:
        todo = [rig.Case("A", None, 0.0, 0, "double"), rig.Case("A", "snow_braking", 2.0, 0)]
    else:
        todo = cases(a.seeds, a.controls)
    work = Path(a.work)
    (work / "results").mkdir(parents=True, exist_ok=True)
    stamp = fingerprint()
    if a.summary_only:
        found = {}
        for p in (work / "results").glob("*.json"):
            r = json.loads(p.read_text())
            found[r["key"]] = r
        results = [found[c.key] for c in todo if c.key in found]
        stamp = sorted({r["fingerprint"] for r in results})
        print(f"summarising {len(results)} of {len(todo)} cases (fingerprints {', '.join(stamp)})")
    else:
        results = run_all(todo, work, stamp, a.workers)
    summary = summarize(results)
    from common import machine, write_json
    write_json(a.json, {"machine": machine(), "fingerprint": stamp, "strengths": STRENGTHS,
                        "summary": summary, "cases": results}, indent=None)
    plot(summary, a.figure)
    for e, s in summary.items():
        print(f"ensemble {e}: false positives {s['false_positives']}/{s['controls']} "
              f"(oracle {100 * s['oracle_false_positive_rate']:.0f} %), borderline {s['borderline']}/{s['cases']}")
        for p in s["power"]:
            print(f"  {p['effect']:13s} {100 * p['strength']:4.0f} %  size {p['size_noise_floors']:6.2f}  vehsim "
                  f"{100 * p['vehsim_power']:4.0f} %  (wrong {100 * p['vehsim_wrong_effect']:3.0f} %)  oracle "
                  f"{100 * p['oracle_power']:4.0f} % (analytic {100 * p['oracle_analytic_power']:4.0f} %)")
        print("  targets:", s["targets"])
    print(f"wrote {a.json} and {a.figure}")


if __name__ == "__main__":
    main()
