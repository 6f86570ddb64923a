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

The JSON records the command that made it (``command``) and, when every result was made by the
code running, the probe of that code's physics and rules (``physics``,
``benchmarks/calibration_probe.py``): ``tests/test_calibration_current.py`` fails when the code's
physics no longer matches it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from calibration import rig  # noqa: E402  (benchmarks/ on sys.path)
from calibration import summary as S  # noqa: E402

STRENGTHS = (0.25, 0.5, 1.0, 2.0)
#: vehsim's family level; the oracle uses it over vehsim's own candidate count (Bonferroni m).
FAMILY_ALPHA = 0.01


def fingerprint() -> str:
    """Hash of vehsim's and this benchmark's sources (:func:`calibration.summary.fingerprint`)."""
    return S.fingerprint(__file__)


def cases(seeds: int, controls: int, ensembles=("A", "B"), effects=rig.EFFECTS, strengths=STRENGTHS):
    out = []
    for ens in ensembles:
        for base in ("double", "single"):
            out += [rig.Case(ens, None, 0.0, seed, base) for seed in range(controls)]
        for eff in effects:
            for k in strengths:
                out += [rig.Case(ens, eff, k, seed) for seed in range(seeds)]
    return out


_classify = S.classify


def _detected_set(d: dict) -> list:
    """What a verdict that names an effect puts forward: the named effect and every look-alike the
    verdict says the data cannot tell from it (tied, ambiguous or borderline-separable), each with
    the measurement that would separate them. Empty when nothing is named (a borderline, partly or
    nothing-missing verdict detects nothing)."""
    if not d["missing_effect"]:
        return []
    out = [d["missing_effect"]] + list(d.get("tied_with", [])) + list(d.get("ambiguous_with", []))
    out += [e["effects"][1] for e in d.get("separation", []) if e.get("outcome") == "borderline"]
    return list(dict.fromkeys(out))


def _detected(r: dict, eff: str) -> bool:
    """``eff`` among the effects the verdict puts forward (:func:`_detected_set`)."""
    v = r["vehsim"]
    found = v.get("detected_set")
    if found is None:           # results of older code: named or ambiguous
        found = [v["missing_effect"]] + list(v.get("ambiguous_with") or []) if v["missing_effect"] else []
    return eff in found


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
                   "tied_with": diag.get("tied_with", []), "detected_set": _detected_set(diag),
                   "candidates": [{k: c.get(k) for k in ("effect", "cv_rmse_N", "f_test_p", "cv_block_t", "cv_block_t_limit",
                                                         "cv_improvement", "explained_fraction", "significant",
                                                         "explains", "params", "stderr", "plausibility",
                                                         "cv_over_floor")} for c in diag["candidates"]]},
        "oracle": {"alpha": alpha, "crit": crit, "tests": ora, "noncentrality": lam,
                   "analytic_power": oracle.analytic_power(lam, crit) if case.effect else None,
                   "named": (ora[case.effect]["reject"] if case.effect
                             else any(v["reject"] for v in ora.values()))},
        "seconds": {"make_read": t1 - t0, "diagnose": t2 - t1, "oracle": t3 - t2},
    }


def _describe(r) -> str:
    return (f"vehsim {r['vehsim']['class']}, oracle {'named' if r['oracle']['named'] else 'none'} (size "
            f"{r['effect_size']:.2f} noise floors; diagnose {r['seconds']['diagnose']:.1f} s)")


def run_all(todo, work: Path, stamp: str, workers: int):
    return S.run_cases(todo, run_case, work, stamp, workers, _describe)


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
        controls = [r for r in rs if r["effect"] is None]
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
                    "vehsim_detected": float(np.mean([_detected(r, eff) for r in sel])),
                    "detected_set_size": float(np.mean([len(r["vehsim"].get("detected_set") or []) for r in sel
                                                        if r["vehsim"]["missing_effect"]] or [0.0])),
                    "vehsim_wrong_effect": float(np.mean(
                        [bool(r["vehsim"]["missing_effect"]) and r["vehsim"]["missing_effect"] != eff for r in sel])),
                    "misses": _miss_reasons(sel, eff),
                    "oracle_power": float(np.mean([r["oracle"]["named"] for r in sel])),
                    "oracle_analytic_power": float(np.mean([r["oracle"]["analytic_power"] for r in sel])),
                })
        # the target is judged on detection (the truth among the effects the verdict names as the
        # missing one or as its look-alikes it cannot tell apart, with the separating measurement):
        # the oracle tests the one true effect in the true family and never has to tell look-alikes
        # apart; "named alone" is reported beside it
        misses = [p for p in power if p["oracle_analytic_power"] >= 0.99 and p["vehsim_detected"] < 0.9]
        alone = [p for p in power if p["oracle_analytic_power"] >= 0.99 and p["vehsim_power"] < 0.9]
        s = S.ensemble_summary(rs, [f"control-{b}" for b in ("double", "single")] + list(rig.EFFECTS), COLUMNS)
        out[ens] = {
            "truth_pressure": rig.ENSEMBLES[ens], **s,
            "oracle_false_positive_rate": len(oracle_fp) / max(len(controls), 1),
            "power": power,
            "targets": {
                "false_positive_rate_le_5pct": s["false_positive_rate"] <= 0.05,
                "power_ge_90pct_where_oracle_ge_99pct": (not misses) if ens == "A" else None,
                "misses": [f"{p['effect']} at {100 * p['strength']:.0f} %: vehsim detects {100 * p['vehsim_detected']:.0f} %, "
                           f"oracle {100 * p['oracle_analytic_power']:.0f} %" for p in misses],
                "named_alone_below_90pct": [
                    f"{p['effect']} at {100 * p['strength']:.0f} %: named alone {100 * p['vehsim_power']:.0f} %, detected "
                    f"{100 * p['vehsim_detected']:.0f} %, oracle {100 * p['oracle_analytic_power']:.0f} %" for p in alone],
                "borderline_le_10pct": s["borderline_rate"] <= 0.10,
            },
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
        s = summary[e]
        S.plot_confusion(ax, s["confusion"], COLUMNS,
                         f"ensemble {e} (truth pressure {s['truth_pressure']}): false positives "
                         f"{s['false_positives']}/{s['controls']}, borderline {s['borderline']}/{s['cases']}")
    markers = {"A": "o", "B": "s"}
    for i, eff in enumerate(rig.EFFECTS):
        ax = fig.add_subplot(gs[1, i])
        for e in ens:
            pts = [p for p in summary[e]["power"] if p["effect"] == eff]
            if not pts:
                continue
            x = [p["size_noise_floors"] for p in pts]
            ax.plot(x, [p["vehsim_detected"] for p in pts], markers[e] + "-", color="C0", label=f"vehsim detects, {e}")
            ax.plot(x, [p["vehsim_power"] for p in pts], markers[e] + ":", color="C2", mfc="none",
                    label=f"vehsim names alone, {e}")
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
            ax.set_ylabel("power")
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
    ap.add_argument("--more", default="", metavar="E:EFFECT:STRENGTH,...",
                    help="cells that get --more-seeds files in all (run after the rest), e.g. A:digging:2")
    ap.add_argument("--more-seeds", type=int, default=0, help="files in each --more cell")
    ap.add_argument("--summary-only", action="store_true",
                    help="only summarise and plot the results in --work (whatever code made them)")
    a = ap.parse_args(argv)
    if a.quick:
        todo = [rig.Case("A", None, 0.0, 0, "double"), rig.Case("A", "snow_braking", 2.0, 0)]
    else:
        todo = cases(a.seeds, a.controls)
        for ens, eff, k in S.more_cells(a.more):
            todo += [rig.Case(ens, eff, k, seed) for seed in range(a.seeds, a.more_seeds)]
    work = Path(a.work)
    stamp = fingerprint()
    if a.summary_only:
        found = S.load_results(work, None)
        results = [found[c.key] for c in todo if c.key in found]
        stamp = sorted({r["fingerprint"] for r in results})
        print(f"summarising {len(results)} of {len(todo)} cases (fingerprints {', '.join(stamp)})")
    else:
        results = run_all(todo, work, stamp, a.workers)
    summary = summarize(results)
    from calibration_probe import calibration_record
    from common import write_json
    write_json(a.json, calibration_record(__file__, argv, a.figure, stamp, fingerprint(), results, summary,
                                          strengths=STRENGTHS), indent=None)
    plot(summary, a.figure)
    for e, s in summary.items():
        print(f"ensemble {e}: false positives {s['false_positives']}/{s['controls']} "
              f"(oracle {100 * s['oracle_false_positive_rate']:.0f} %), borderline {s['borderline']}/{s['cases']}")
        for p in s["power"]:
            print(f"  {p['effect']:13s} {100 * p['strength']:4.0f} %  size {p['size_noise_floors']:6.2f}  vehsim "
                  f"{100 * p['vehsim_power']:4.0f} % alone, {100 * p['vehsim_detected']:4.0f} % detected  (wrong {100 * p['vehsim_wrong_effect']:3.0f} %)  oracle "
                  f"{100 * p['oracle_power']:4.0f} % (analytic {100 * p['oracle_analytic_power']:4.0f} %)")
        print("  targets:", s["targets"])
    print(f"wrote {a.json} and {a.figure}")


if __name__ == "__main__":
    main()
