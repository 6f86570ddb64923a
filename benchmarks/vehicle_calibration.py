"""Calibration of the vehicle diagnosis (issue 14, item 6): how often ``diagnose_vehicle`` names the
right effect on run sets from an independent car, how often it names one that is not there.

Every case is a set of five runs, each a different manoeuvre (sine steer, step steer, braking on
10 mm of snow, a locked-wheel stop, a drive-off, the others on 25 mm), made by ``benchmarks/calibration/vehicle.py`` (an independent
two-track and brush; it does not import vehsim) with one effect at 50, 100 and 200 % of its
reference size (``vehicle.REFERENCE``; snow-snow also at 25 %, :data:`EXTRA_STRENGTHS`) or none (controls). Ensemble A's truth contacts have the
thesis's parabolic pressure (vehsim's base can represent them), ensemble B's a flatter one (it
cannot). Each set is read with ``read_vehicle_test`` and diagnosed with ``diagnose_vehicle`` at
its defaults on the numba engine, except ``transfer=False`` (leave-one-run-out is reported, never
decides, and costs a refit per run) and ``starts=1`` (one start per candidate, as
``benchmarks/vehicle_verdicts.py``: the shared machine gives a niced run a few % of a core). Beside it the oracle with the base known: the
likelihood-ratio test of the true effect at its true size against none, whose power is
``P(chi2_1(lambda) > chi2_1,1-alpha)`` with the noncentrality ``lambda`` of the effect in noise
units (an upper bound for any method that must also fit the base).

    nice -n 10 python benchmarks/vehicle_calibration.py [--workers 2] [--seeds 2] [--controls 4]
        [--work DIR] [--json docs/figures/vehicle_calibration.json]
        [--figure docs/figures/vehicle_calibration.png] [--summary-only] [--hold-base]
        [--more A:snow_snow:0.25,A:snow_snow:0.5 --more-seeds 10]

``--more`` gives the cells it names ``--more-seeds`` run sets in all, run after the rest (seeds
``--seeds`` to ``--more-seeds - 1``), as in ``benchmarks/diagnosis_calibration.py``.

``--hold-base`` holds vehsim's base at Table 5.1/5.2 (ensemble A's truth values; in ensemble B
the truth's flatter contacts then cannot be absorbed by a refit of the base) and fits only each
candidate's own parameters, as the suite's test of the independent set does: ~5x cheaper. Its
defaults are ``WORK-held`` and ``*_held.json/png``; a ``--work``, ``--json`` or ``--figure`` given
is used as given.

The JSON records the command that made it (``command``) and, when every result was made by the
code running, the probe of that code's physics and rules (``physics``,
``benchmarks/calibration_probe.py``): ``tests/test_calibration_current.py`` fails when the code's
physics no longer matches it.

Resumable: every case's result is a JSON file in ``--work`` (default ``/tmp/vehsim-vehicle-calibration``),
stamped with a fingerprint of vehsim's and the generator's sources; a rerun skips the cases whose
result has the current fingerprint. Progress: ``--work``/progress.txt. Not collected by pytest
(``tests/test_vehicle_diagnosis_independent.py`` diagnoses one such set).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from calibration import summary as S  # noqa: E402  (benchmarks/ on sys.path)
from calibration import vehicle as V  # noqa: E402

STRENGTHS = (0.5, 1.0, 2.0)
#: Further strengths in ensemble A (the effect whose block test was in question: snow-snow, whose
#: gain sits in the wheels' sliding phases; docs/vehicle-diagnosis.md, "The block test").
EXTRA_STRENGTHS = {"snow_snow": (0.25,)}
#: effect -> base of vehsim and of the truth (snow_snow is tested on single: double contains it).
EFFECT_BASE = {"snow_braking": "double", "rolling_resistance": "double", "snow_snow": "single"}
#: vehsim's vehicle candidates per base (Bonferroni m): snow_braking, bulldozing, digging,
#: rolling_resistance; single also snow_snow.
N_CANDIDATES = {"double": 4, "single": 5}
FAMILY_ALPHA = 0.01
ENSEMBLES = {"A": "parabolic", "B": "flat"}
#: Run duration [s]: long enough for the verdicts to hold with margin (docs/vehicle-diagnosis.md,
#: "Independent car"), short to keep a diagnosis near a minute.
DURATION_S = 1.5


@dataclass(frozen=True)
class Case:
    ensemble: str
    effect: str | None
    strength: float
    seed: int
    base: str = "double"

    @property
    def key(self):
        eff = f"{self.effect}-{int(round(100 * self.strength))}" if self.effect else f"control-{self.base}"
        return f"{self.ensemble}-{eff}-s{self.seed}"

    @property
    def truth(self):
        return V.Truth(base=EFFECT_BASE.get(self.effect, self.base), pressure=ENSEMBLES[self.ensemble],
                       effect=self.effect, strength=self.strength)


def runs_for(seed: int, duration_s: float = DURATION_S):
    """The five manoeuvres; start speeds vary by seed (45-55 km/h, drive-off 4.5-5.5 m/s). The
    braking run is on 10 mm of snow, the others on 25 mm: a second depth tells snow braking (it
    grows with the depth) from rolling resistance (it does not), docs/vehicle-diagnosis.md section 4."""
    rng = np.random.default_rng(1000 + seed)
    u = rng.uniform(-0.1, 0.1, 5)
    v = 50 / 3.6
    return [V.Run("sine-steer", v * (1 + u[0]), duration_s, name="sine"),
            V.Run("step-steer", v * (1 + u[1]), duration_s, name="step"),
            V.Run("braking", v * (1 + u[2]), duration_s, depth_m=0.010, name="brake_10mm"),
            V.Run("locked-braking", v * (1 + u[3]), duration_s, name="locked"),
            V.Run("drive-off", 5.0 * (1 + u[4]), duration_s, name="drive")]


def cases(seeds: int, controls: int, controls_b: int, seeds_b: int):
    """All cases, ordered so that a partial run is a balanced ensemble: round ``j`` holds seed
    ``j`` of every row (controls first, then each effect at 100, 50 and 200 %)."""
    rounds = {}
    for ens, n_ctrl, n_eff, strengths in (("A", controls, seeds, (1.0, 0.5, 2.0)),
                                          ("B", controls_b, seeds_b, (1.0,))):
        for s in range(n_ctrl):
            rounds.setdefault(s, []).extend(Case(ens, None, 0.0, s, base) for base in ("double", "single"))
        for s in range(n_eff):
            rounds.setdefault(s, []).extend(Case(ens, eff, k, s, EFFECT_BASE[eff]) for k in strengths
                                            for eff in EFFECT_BASE)
            if ens == "A":
                rounds[s].extend(Case(ens, eff, k, s, EFFECT_BASE[eff]) for eff, ks in EXTRA_STRENGTHS.items()
                                 for k in ks)
    return [c for j in sorted(rounds) for c in rounds[j]]


def fingerprint() -> str:
    """Hash of vehsim's and the generator's sources (:func:`calibration.summary.fingerprint`)."""
    return S.fingerprint(__file__)


classify = S.classify


def oracle_power(noncentrality: float, alpha: float) -> float:
    """Power of the 1-dof likelihood-ratio test with the base known: ``P(chi2_1(lambda) > crit)``."""
    from scipy.stats import chi2, ncx2
    crit = chi2.ppf(1 - alpha, 1)
    return float(ncx2.sf(crit, 1, noncentrality)) if noncentrality > 0 else float(alpha)


def held_base(base: str) -> dict:
    """vehsim's base parameters at Table 5.1/5.2 (the truth's values in ensemble A)."""
    from vehsim.analysis.candidates import Condition, model_builder
    return {k: v for k, (v, _) in model_builder(base)(Condition("nordic", "D7", 0.025)).fit_parameters().items()}


def block_mse(held, blocks) -> list:
    """Per-block held-out mean squared error (the inputs of every block statistic, recorded so that
    another rule can be evaluated offline on the recorded cases)."""
    n = np.maximum(np.bincount(blocks), 1)
    return [float(x) for x in np.bincount(blocks, weights=np.asarray(held) ** 2) / n]


def signed_rank_z(d) -> float:
    """Normal score of Wilcoxon's signed-rank statistic of ``d`` (zeros dropped, mid-ranks for ties):
    recorded beside the block t for the rule question of docs/vehicle-diagnosis.md (a gain that sits
    in a few blocks caps the t, not the rank test). Positive when the candidate gains."""
    from scipy.stats import rankdata
    d = np.asarray(d, float)
    d = d[d != 0]
    n = d.size
    if n == 0:
        return 0.0
    r = rankdata(np.abs(d))
    return float((r[d > 0].sum() - n * (n + 1) / 4) / np.sqrt(n * (n + 1) * (2 * n + 1) / 24))


def _cv_of(mse, sizes) -> float:
    """The CV RMSE of per-block MSEs (blocks weighted by their sample counts)."""
    return float(np.sqrt(np.dot(mse, sizes) / np.sum(sizes)))


def _close(a, b) -> bool:
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b), 1e-300)


def run_case(case: Case, work: str, stamp: str, hold_base: bool = False) -> dict:
    """Make, write, read and diagnose one run set (``hold_base``: the base held at Table 5.1/5.2,
    only each candidate's own parameters fitted)."""
    from threadpoolctl import threadpool_limits

    from vehsim.analysis import vehicle_diagnosis as VD
    from vehsim.analysis import verdict as VV
    from vehsim.analysis.vehicle_diagnosis import diagnose_vehicle
    from vehsim.measurements.vehicle_tests import read_vehicle_test

    blocks_seen = []                               # (z, per-block MSEs a and b, block sizes) of every block test
    block_gain_z = VD.block_gain_z

    def recorded(a, b, blocks):
        z = block_gain_z(a, b, blocks)
        blocks_seen.append((z, block_mse(a, blocks), block_mse(b, blocks),
                            [int(k) for k in np.bincount(blocks)]))
        return z
    VD.block_gain_z = recorded                     # the module global the diagnosis looks up
    with threadpool_limits(1):
        t0 = time.perf_counter()
        folder = Path(work) / "files" / case.key
        paths, info = V.make_run_set(folder, runs_for(case.seed), case.truth, seed=case.seed)
        tests = [read_vehicle_test(p) for p in paths]
        t1 = time.perf_counter()
        held = dict(base_params=held_base(case.base), fit_base=False) if hold_base else {}
        try:
            d = diagnose_vehicle(tests, case.base, engine="numba", transfer=False, starts=1, **held).to_dict()
        finally:
            VD.block_gain_z = block_gain_z
        t2 = time.perf_counter()
    base_mse = blocks_seen[0][1] if blocks_seen else None
    for c in d["candidates"]:        # the significance test's blocks: the recorded call with the row's z
        match = [m for m in blocks_seen if _close(_cv_of(m[1], m[3]), d["base_cv_rmse"])
                 and _close(_cv_of(m[2], m[3]), c["cv_rmse"])]
        if match:
            _, mse_a, mse_b, _ = match[0]
            base_mse = mse_a
            x = np.log(np.maximum(mse_a, np.finfo(float).tiny) / np.maximum(mse_b, np.finfo(float).tiny))
            c["block_mse"], c["block_log_ratios"] = mse_b, [float(v) for v in x]
            c["block_log_ratio_t"] = float(np.clip(VV.t_stat(x), -1e9, 1e9))
            c["block_sign_flip_p"] = VV.sign_flip_p(x)
            c["block_signed_rank_z"] = signed_rank_z(x)
        else:
            c["block_mse"] = c["block_log_ratios"] = None
    separations = [{"effects": e["effects"], "block_z": e["block_t"], "outcome": e["outcome"]}
                   for e in d.get("separation", [])]
    alpha = FAMILY_ALPHA / N_CANDIDATES[case.base]
    return {
        "key": case.key, "fingerprint": stamp, "hold_base": hold_base, "ensemble": case.ensemble, "effect": case.effect,
        "strength": case.strength, "seed": case.seed, "base": case.base,
        "reference": V.REFERENCE.get(case.effect), "effect_size": info["rms_noise_units"],
        "noncentrality": info["noncentrality"], "locked_share": info["locked_share"],
        "oracle_power": oracle_power(info["noncentrality"], alpha) if case.effect else alpha,
        "vehsim": {"class": classify(d), "missing_effect": d["missing_effect"], "ambiguous_with": d["ambiguous_with"],
                   "nothing_missing": d["nothing_missing"], "borderline": bool(d.get("borderline")),
                   "verdict": d["verdict"], "noise_floor": d["noise_floor"], "base_rmse": d["base_rmse"],
                   "base_cv_rmse": d["base_cv_rmse"], "base_block_mse": base_mse,
                   "block_sizes": blocks_seen[0][3] if blocks_seen else None, "separation": separations,
                   "borderline_decisions": [{k: b.get(k) for k in ("effect", "name", "statistic", "threshold")}
                                            for b in d.get("borderline", [])],
                   "candidates": [{k: c.get(k) for k in ("effect", "rmse", "cv_rmse", "f_test_p", "cv_block_t",
                                                         "cv_improvement", "explained_fraction", "significant",
                                                         "explains", "params", "not_significant_because",
                                                         "block_mse", "block_log_ratios", "block_log_ratio_t",
                                                         "block_sign_flip_p", "block_signed_rank_z")}
                                  for c in d["candidates"]]},
        "seconds": {"make_read": t1 - t0, "diagnose": t2 - t1},
    }


def _describe(r) -> str:
    return (f"vehsim {r['vehsim']['class']} (size {r['effect_size']:.2f} noise units, oracle "
            f"{100 * r['oracle_power']:.0f} %; diagnose {r['seconds']['diagnose']:.0f} s)")


def run_all(todo, work: Path, stamp: str, workers: int, hold_base: bool = False):
    return S.run_cases(todo, run_case, work, stamp, workers, _describe, (hold_base,))


COLUMNS = ("none", "partly", "borderline", "snow_snow", "snow_braking", "bulldozing", "digging", "rolling_resistance")


def _true_row(r) -> dict:
    return next((c for c in r["vehsim"]["candidates"] if c["effect"] == r["effect"]), {})


def summarize(results) -> dict:
    out = {}
    for ens in sorted({r["ensemble"] for r in results}):
        rs = [r for r in results if r["ensemble"] == ens]
        power = []
        for eff in EFFECT_BASE:
            for k in sorted({r["strength"] for r in rs if r["effect"] == eff}):
                sel = [r for r in rs if r["effect"] == eff and r["strength"] == k]
                named = float(np.mean([r["vehsim"]["missing_effect"] == eff for r in sel]))
                power.append({
                    "effect": eff, "strength": k, "n": len(sel),
                    "size_noise_units": float(np.mean([r["effect_size"] for r in sel])),
                    "noncentrality": float(np.mean([r["noncentrality"] for r in sel])),
                    "vehsim_power": named, "vehsim_power_se": S.binomial_se(named, len(sel)),
                    "vehsim_named_or_ambiguous": float(np.mean(
                        [r["vehsim"]["missing_effect"] == eff or eff in (r["vehsim"]["ambiguous_with"] or [])
                         for r in sel])),
                    "vehsim_wrong_effect": float(np.mean(
                        [bool(r["vehsim"]["missing_effect"]) and r["vehsim"]["missing_effect"] != eff for r in sel])),
                    "oracle_power": float(np.mean([r["oracle_power"] for r in sel])),
                    "classes": [r["vehsim"]["class"] for r in sel],
                    # the true effect's block z (the rule), and the log-ratio t and signed-rank z of its blocks
                    "block_z": [_true_row(r).get("cv_block_t") for r in sel],
                    "block_log_ratio_t": [_true_row(r).get("block_log_ratio_t") for r in sel],
                    "block_signed_rank_z": [_true_row(r).get("block_signed_rank_z") for r in sel],
                })
        s = S.ensemble_summary(rs, [f"control-{b}" for b in ("double", "single")] + list(EFFECT_BASE), COLUMNS)
        out[ens] = {
            "truth_pressure": ENSEMBLES[ens], **s, "power": power,
            "targets": {"false_positive_rate_le_5pct": s["false_positive_rate"] <= 0.05,
                        "borderline_le_10pct": s["borderline_rate"] <= 0.10,
                        "power_ge_90pct_where_oracle_ge_99pct": (
                            all(p["vehsim_power"] >= 0.9 for p in power if p["oracle_power"] >= 0.99)
                            if ens == "A" else None)},
        }
    return out


def plot(summary: dict, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ens = sorted(summary)
    fig, axes = plt.subplots(1, len(ens) + 1, figsize=(5.2 * (len(ens) + 1), 4.2),
                             gridspec_kw={"width_ratios": [1.3] * len(ens) + [1]})
    for ax, e in zip(axes, ens):
        s = summary[e]
        S.plot_confusion(ax, s["confusion"], COLUMNS,
                         f"ensemble {e} (truth pressure {s['truth_pressure']}):\nfalse positives "
                         f"{s['false_positives']}/{s['controls']}, borderline {s['borderline']}/{s['cases']}")
    ax = axes[-1]
    for i, eff in enumerate(EFFECT_BASE):
        for e, mk in (("A", "o"), ("B", "s")):
            pts = [p for p in summary.get(e, {}).get("power", []) if p["effect"] == eff]
            if not pts:
                continue
            x = [p["size_noise_units"] for p in pts]
            ax.plot(x, [p["vehsim_power"] for p in pts], mk + "-", color=f"C{i}", label=f"{eff} ({e})")
            ax.plot(x, [p["oracle_power"] for p in pts], mk + ":", color=f"C{i}", mfc="none")
    ax.set_xscale("log")
    from matplotlib.ticker import NullFormatter, ScalarFormatter
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xticks([1, 2, 5, 10, 20, 50])
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel("effect RMS per sample / sensor noise")
    ax.set_ylabel("power (right effect named)")
    ax.set_title("vehsim (solid) and oracle, base known (dotted)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.suptitle("diagnose_vehicle on run sets from an independent two-track", fontsize=11)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=3, help="run sets per effect and strength, ensemble A")
    ap.add_argument("--controls", type=int, default=6, help="control sets per base, ensemble A")
    ap.add_argument("--seeds-b", type=int, default=1, help="run sets per effect at 100 %%, ensemble B")
    ap.add_argument("--controls-b", type=int, default=2, help="control sets per base, ensemble B")
    ap.add_argument("--work", default=None, help="results folder (default /tmp/vehsim-vehicle-calibration)")
    ap.add_argument("--json", default=None, help="result file (default docs/figures/vehicle_calibration.json)")
    ap.add_argument("--figure", default=None, help="figure (default docs/figures/vehicle_calibration.png)")
    ap.add_argument("--more", default="", metavar="E:EFFECT:STRENGTH,...",
                    help="cells that get --more-seeds run sets in all (run after the rest), e.g. A:snow_snow:0.25")
    ap.add_argument("--more-seeds", type=int, default=0, help="run sets in each --more cell")
    ap.add_argument("--summary-only", action="store_true", help="only summarise the results in --work")
    ap.add_argument("--hold-base", action="store_true",
                    help="hold the base at Table 5.1/5.2 (fit only the candidates' own parameters; ~5x cheaper); "
                         "the defaults of --work, --json and --figure become WORK-held, *_held.json/png "
                         "(a path given is used as given)")
    a = ap.parse_args(argv)
    held = "_held" if a.hold_base else ""
    a.work = a.work or "/tmp/vehsim-vehicle-calibration" + held.replace("_", "-")
    a.json = a.json or str(HERE.parent / "docs" / "figures" / f"vehicle_calibration{held}.json")
    a.figure = a.figure or str(HERE.parent / "docs" / "figures" / f"vehicle_calibration{held}.png")
    todo = cases(a.seeds, a.controls, a.controls_b, a.seeds_b)
    for ens, eff, k in S.more_cells(a.more):
        todo += [Case(ens, eff, k, seed, EFFECT_BASE[eff]) for seed in range(a.seeds, a.more_seeds)]
    work = Path(a.work)
    stamp = fingerprint()
    if a.summary_only:
        found = S.load_results(work, None)
        results = [found[c.key] for c in todo if c.key in found]
        stamp = sorted({r["fingerprint"] for r in results})
        print(f"summarising {len(results)} of {len(todo)} cases (fingerprints {', '.join(stamp)})")
    else:
        results = run_all(todo, work, stamp, a.workers, a.hold_base)
    summary = summarize(results)
    from calibration_probe import calibration_record
    from common import write_json
    write_json(a.json, calibration_record(__file__, argv, a.figure, stamp, fingerprint(), results, summary,
                                          hold_base=a.hold_base, strengths=STRENGTHS, reference=V.REFERENCE,
                                          duration_s=DURATION_S), indent=None)
    plot(summary, a.figure)
    for e, s in summary.items():
        print(f"ensemble {e}: false positives {s['false_positives']}/{s['controls']} (95 % upper bound "
              f"{100 * s['false_positive_rate_upper95']:.0f} %), borderline {s['borderline']}/{s['cases']}")
        for p in s["power"]:
            print(f"  {p['effect']:19s} {100 * p['strength']:4.0f} %  size {p['size_noise_units']:6.2f}  vehsim "
                  f"{100 * p['vehsim_power']:4.0f} % (wrong {100 * p['vehsim_wrong_effect']:3.0f} %)  oracle "
                  f"{100 * p['oracle_power']:4.0f} %  {p['classes']}")
        print("  targets:", s["targets"])
    print(f"wrote {a.json} and {a.figure}")


if __name__ == "__main__":
    main()
