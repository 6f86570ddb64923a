"""Which tire effect is missing, found from vehicle tests: :func:`diagnose_vehicle`.

The procedure and its rules are those of the rig diagnosis (:mod:`vehsim.analysis.diagnosis`),
with replays of the runs (:mod:`vehsim.analysis.vehicle_fit`) in place of force predictions and
runs in place of sweeps:

1. Fit the base model to all runs; its fitted parameters are those the runs identify
   (:func:`~vehsim.analysis.vehicle_fit.screen_parameters`, screened once on the base, so every
   candidate refits the same base parameters plus its own).
2. For each candidate effect (built-in or ``FILE.py:NAME``; one with ``replaces`` is swapped in),
   refit jointly from the base optimum (and from its own parameters at 15 % of their bounds).
3. Cross-validate base and candidates on the same folds of time blocks within every run
   (:func:`time_block_folds`): each fold is refitted on the other blocks of all runs from the
   full-data optimum (Levenberg-Marquardt to ``REFIT_TOL``, first Jacobian the full fit's) and the
   held-out blocks are replayed. Leave-one-run-out (:func:`run_folds`) is reported beside it as
   the transfer to an unseen manoeuvre and does not decide.
4. A candidate is *significant* when the nested F-test on the full fit gives ``p < alpha / m``
   (not for a replacing candidate), the per-block log ratio of the held-out mean squared errors,
   ``log(MSE_base / MSE_cand)`` over blocks of ``block_s`` (0.5 s) of a run (scale-free, because a
   replay error grows along a run), passes the block test
   :func:`~vehsim.analysis.verdict.block_gain_z` (the t-test and the exact sign-flip test of the
   log ratios, Bonferroni-combined, as a normal score ``z > 1.645``: an effect that shows only in
   some manoeuvre phases caps the t, not the sign-flip test), the CV RMSE falls by ``min_improvement``
   (2 %) and BIC falls; it *explains* the residual when its CV error is within ``noise_factor``
   (:data:`VEHICLE_NOISE_FACTOR`, 1.5) of the noise floor (about 1: the residuals are in units of
   sensor noise). The loop and the verdict (margins, ties, borderline decisions) are the rig
   diagnosis's, :mod:`vehsim.analysis.verdict`; vehicle runs have no residual-structure analysis.
5. Look-alikes: a significant candidate the best does not beat beyond the block scatter is
   ambiguous; the signatures (:func:`vehsim.analysis.diagnosis.signature`) say in what the two
   differ, and the variety of the runs (loads, snow conditions, speeds, slips, braking/traction,
   steering) says which further run would separate them (e.g. snow braking and rolling
   resistance: a second snow depth or a second load).

The report (:meth:`VehicleDiagnosis.to_dict`) has the shape of ``vehsim diagnose``'s: ``base``,
``base_rmse``, ``base_cv_rmse``, ``candidates`` (``effect``, ``rmse``, ``cv_rmse``, ``params``,
``stderr``, the tests), ``missing_effect``, ``ambiguous_with``, ``separation``, ``verdict``.
Errors are normalised RMS residuals (1 = sensor noise).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from ..measurements.replay import replay
from ..options import check_count
from .blas_threads import on_one_blas_thread
from .candidates import Condition, add_candidates, applicable_candidates, get_candidates, model_builder
from .diagnosis import _without_effect, correlated_stderr, f_test_p, separation_advice, signature_separator
from .fit import check_parameter_values
from .noise import noise_floor
from .verdict import BLOCK_Z_CRIT, EXPLAIN_FACTOR, block_gain_z, candidate_loop, judge, plausible_bounds
from .vehicle_fit import (FIT_TOL, REFIT_TOL, VehicleFitProblem, refit_chord, result_from, screen_parameters,
                          solve_vehicle)

__all__ = ["diagnose_vehicle", "VEHICLE_DEFAULT_CANDIDATES", "VehicleDiagnosis", "time_block_folds", "run_folds",
           "run_blocks", "vehicle_variety", "separating_run", "correlated_vehicle_stderr"]

#: CV / noise floor within which a candidate explains the runs: the rig's
#: (:data:`vehsim.analysis.verdict.EXPLAIN_FACTOR`, 1.5), one stated factor now that the folds lie
#: within runs (the true tire's CV / floor: 1.06 on the shipped set, 1.02 on the heterogeneous
#: set, docs/vehicle-diagnosis.md; while whole runs were held out it was 1.65 and the factor 2).
VEHICLE_NOISE_FACTOR = EXPLAIN_FACTOR

_RUN_TEXT = {
    "load": "repeat a run at a second load (ballast the car: two loads)",
    "load_shape": "repeat the runs at three or more loads over a wide range",
    "slip": "brake or accelerate hard enough for the tires to slide (slip beyond 0.15)",
    "asymmetric": "add an accelerating (traction) run next to the braking runs",
    "speed": "repeat a coast-down or braking run from a second speed",
    "snow": "repeat a run on a second snow depth or snow type",
    "longitudinal": "add a braking or coast-down run",
    "lateral": "add a steering run (sine steer or steady circle)",
}


def time_block_folds(problem: VehicleFitProblem, folds: int = 5) -> np.ndarray:
    """Fold of every residual sample: each run's samples cut into ``2 folds`` blocks of consecutive
    time, block ``j`` of run ``i`` in fold ``(j + i) % folds`` (all compared signals of a sample
    together), as the rig diagnosis cuts sweeps (``sweep_folds``, "blocks within sweeps").

    Every fold holds two stretches of every run, so every run's manoeuvre is in every training
    set: a held-out block asks whether the model replays a part of the run it was not fitted to,
    not whether it transfers to a manoeuvre nothing else showed (that is :func:`run_folds`).
    """
    if folds < 2:
        raise ValueError(f"cross-validation needs at least 2 folds, got {folds}")
    out = []
    for i, test in enumerate(problem.tests):
        fold = np.empty(len(test), dtype=int)
        for j, block in enumerate(np.array_split(np.arange(len(test)), 2 * folds)):
            fold[block] = (j + i) % folds
        out.append(np.tile(fold, len(test.compared)))
    return np.concatenate(out)


def run_folds(n_runs: int, folds: int | None = None) -> np.ndarray:
    """Fold of each run for the leave-one-run-out *transfer* check: one run per fold when ``n_runs <=
    folds`` (default 6), else dealt round-robin."""
    k = min(n_runs, folds or 6)
    if k < 2:
        raise ValueError(f"cross-validation by whole runs needs at least 2 runs, got {n_runs}")
    return np.arange(n_runs) % k


def run_blocks(problem: VehicleFitProblem, block_s: float = 0.5) -> np.ndarray:
    """Block id of every residual sample: run and ``block_s`` window of its time (all signals of
    that window together), the units of the paired held-out test. A tail shorter than half a
    block joins the block before it (a 3.0 s run sampled at 0.01 s has six blocks, not six and
    one of a single sample)."""
    out, offset = [], 0
    for test in problem.tests:
        t = test.time - test.time[0]
        window = np.floor(t / block_s).astype(int)
        last = max(int(np.floor(t[-1] / block_s + 0.5)) - 1, 0)
        window = np.minimum(window, last)
        out.append(np.tile(window, len(test.compared)) + offset)
        offset += int(window.max()) + 1
    return np.concatenate(out)


def _signal_ids(problem):
    """Series id of every residual sample (one per run and signal), for the noise floor."""
    out, k = [], 0
    for test in problem.tests:
        for _ in test.compared:
            out.append(np.full(len(test), k))
            k += 1
    return np.concatenate(out)


def correlated_vehicle_stderr(fit, jac, series) -> dict:
    """A vehicle fit's standard errors corrected for correlated residuals, as the rig's
    (:func:`vehsim.analysis.diagnosis.correlated_stderr`): ``SE_k sqrt(d_k^T R d_k / d_k^T d_k)``
    with ``d_k`` row ``k`` of the pseudo-inverse of the fit's Jacobian ``jac`` (unit-cube columns in
    the order of ``fit.params``) and ``R`` the residual's autocorrelation within each of ``series``
    (one time series per run and compared signal, :func:`_signal_ids`). A replay's residual is
    correlated along a run (sensor noise is white, but a misfit of the base or of an integrated
    state is smooth), and a smooth effect's parameter moves with it far more than with white noise
    of the same power; the white-noise SE would call such a parameter implausible too readily.
    Without a Jacobian (``jac`` None, or of the wrong shape) the fit's own SEs are kept.
    """
    return correlated_stderr(SimpleNamespace(jacobian_u=jac, params=fit.params, stderr=fit.stderr,
                                             residual=fit.residual), series)


def vehicle_variety(problem: VehicleFitProblem, values) -> dict[str, bool]:
    """Which variables the runs vary (as the rig diagnosis's data variety), from the runs and the
    base model's replay at ``values``."""
    loads, slips, angles, speeds = set(), [], [], []
    drive = brake = steer = straight = False
    for test in problem.tests:
        v = test.vehicle
        loads.add(round(v.mass_kg * v.cg_to_rear_axle_m / (v.cg_to_front_axle_m + v.cg_to_rear_axle_m), 0))
        result = replay(test, problem.model(test.condition, values), engine=problem.engine)
        slips.append(float(np.max(np.abs(result.wheels["slip_ratio"]))))
        angles.append(float(np.max(np.abs(result.wheels["slip_angle"]))))
        speeds.extend([float(np.min(test.data["speed_mps"])), float(np.max(test.data["speed_mps"]))])
        total = np.zeros(len(test)) if test.torque is None else test.torque.sum(axis=0)
        drive |= bool(total.max() > 100)
        brake |= bool(total.min() < -100)
        steer |= test.kind == "steering"
        straight |= test.kind != "steering"
    conditions = {tuple(t.condition[1:]) for t in problem.tests}
    return {"load": len(loads) >= 2, "load_shape": len(loads) >= 3, "slip": max(slips) > 0.15,
            "asymmetric": drive and brake, "speed": (max(speeds) - min(speeds)) > 0.4 * max(speeds),
            "snow": len(conditions) >= 2, "longitudinal": straight, "lateral": steer and max(angles) > np.deg2rad(0.5)}


def separating_run(sig_a: set, sig_b: set, variety: dict) -> str:
    """Which further run would tell apart two effects with signatures ``sig_a`` and ``sig_b``."""
    return separation_advice(
        sig_a, sig_b, variety, _RUN_TEXT,
        "the two effects depend on load, slip, speed and snow in the same way; no vehicle run separates them",
        "longer or repeated runs would separate them").replace("the data vary in", "the runs vary in", 1)


@dataclass
class VehicleDiagnosis:
    """Result of :func:`diagnose_vehicle`; ``to_dict()`` gives the JSON report."""

    base: str
    base_fit: object
    base_cv_rmse: float
    base_fold_rmse: list
    candidates: list
    missing_effect: str | None
    ambiguous_with: list
    separation: list
    noise_floor: float
    n_runs: int
    n_folds: int
    verdict: str
    runs: list
    skipped: list = field(default_factory=list)
    base_transfer_cv_rmse: float | None = None
    base_transfer_rmse_by_run: dict | None = None
    convergence: dict = field(default_factory=dict)
    nothing_missing: bool = False
    seconds: float = 0.0
    replays: int = 0
    fits: dict = field(default_factory=dict, repr=False)
    tied_with: list = field(default_factory=list)
    borderline: list = field(default_factory=list)
    decisions: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "base": self.base, "base_rmse": self.base_fit.rmse, "base_cv_rmse": self.base_cv_rmse,
            "base_cv_fold_rmse": self.base_fold_rmse, "base_params": self.base_fit.params,
            "base_stderr": self.base_fit.stderr, "base_held": self.base_fit.held,
            "base_rmse_by_signal": self.base_fit.rmse_by_signal, "base_rmse_by_run": self.base_fit.rmse_by_run,
            "n_samples": self.base_fit.n, "n_runs": self.n_runs, "folds": self.n_folds,
            "cv_grouping": "time blocks within runs", "base_transfer_cv_rmse": self.base_transfer_cv_rmse,
            "base_transfer_rmse_by_run": self.base_transfer_rmse_by_run,
            "transfer_grouping": "leave one run out (transfer to an unseen manoeuvre; reported, does not decide)",
            "convergence": self.convergence,
            "runs": self.runs, "noise_floor": self.noise_floor, "error_unit": "sensor noise (normalised RMS)",
            "candidates": self.candidates, "skipped": self.skipped, "missing_effect": self.missing_effect,
            "nothing_missing": self.nothing_missing, "ambiguous_with": self.ambiguous_with,
            "separation": self.separation, "verdict": self.verdict, "tied_with": self.tied_with,
            "borderline": self.borderline, "decisions": self.decisions, "replays": self.replays,
            "seconds": self.seconds,
        }


def _cross_validate(problem, row_fold, names, start, res, progress):
    """Held-out normalised residual of every sample, the model refitted without its fold.

    ``row_fold`` is the fold of every residual sample (:func:`time_block_folds`, or a run's fold
    spread over its samples for the transfer check). Each fold is refitted to convergence on the
    other samples (:func:`~vehsim.analysis.vehicle_fit.refit_chord` with the full fit's Jacobian
    ``res.jac``, from the full-data optimum ``start``) and every run with held-out samples is
    replayed with the refitted parameters.
    """
    held = np.empty(problem.n)
    sensitivity = -res.jac if res is not None else None
    for k in range(int(row_fold.max()) + 1):
        test_rows = row_fold == k
        values = (refit_chord(problem, names, start, sensitivity, rows=~test_rows) if res is not None else start)
        for i in sorted({int(i) for i in np.unique(problem.run_of[test_rows])}):
            rows = problem.run_of == i
            pred = problem.predict_run(i, values)
            take = test_rows[rows]
            held[np.flatnonzero(rows)[take]] = problem.y[rows][take] - pred[take]
        progress()
    return float(np.sqrt(np.mean(held**2))), held


def _fold_rmse(held, row_fold):
    return [float(np.sqrt(np.mean(held[row_fold == k] ** 2))) for k in range(int(row_fold.max()) + 1)]


def _transfer(problem, run_fold, names, start, res):
    """Leave-one-run-out CV RMSE ("transfer to an unseen manoeuvre") and its per-run RMSE, or None."""
    if run_fold is None:
        return None, None
    row_fold = run_fold[problem.run_of]
    cv, held = _cross_validate(problem, row_fold, names, start, res, lambda: None)
    return cv, {problem.tests[i].name: float(np.sqrt(np.mean(held[problem.run_of == i] ** 2)))
                for i in range(len(problem.tests))}


#: The built-in candidates :func:`diagnose_vehicle` tries when none are named: those of
#: :data:`~vehsim.analysis.candidates.DEFAULT_CANDIDATES` but ``offset`` (a rig load-cell error, with
#: no meaning on a car) and the load-sensitivity candidates ``rubber_snow_load`` and
#: ``snow_snow_load`` (issue 18; named, they are tried like the others). The calibrations of
#: docs/vehicle-diagnosis.md measure the verdicts with this set.
VEHICLE_DEFAULT_CANDIDATES = ("snow_snow", "snow_braking", "bulldozing", "digging", "rolling_resistance")


@on_one_blas_thread
def diagnose_vehicle(tests, base="double", candidates=None, effects=(), *, base_params=None, fit_base: bool = True,
                     folds: int | None = None, starts: int = 2, alpha: float = 0.01, min_improvement: float = 0.02,
                     noise_factor: float = VEHICLE_NOISE_FACTOR, block_s: float = 0.5,
                     max_nfev: int = 60, transfer: bool = True, engine: str = "auto",
                     progress: bool = False) -> VehicleDiagnosis:
    """Find the tire effect missing from ``base`` in vehicle tests, or report that none is.

    Parameters
    ----------
    tests : sequence of VehicleTest
        One or more runs (the folds are time blocks within every run; the transfer check needs 2).
    base : str or TireModel
        Base tire model, e.g. ``"double"``.
    candidates : sequence of str, optional
        Built-in candidates (default :data:`VEHICLE_DEFAULT_CANDIDATES`, but those already in the
        base).
    effects : sequence
        User effects ``"FILE.py:NAME"`` or objects.
    base_params : mapping, optional
        Base values: held with ``fit_base=False``, else the first start.
    folds : int, optional
        Cross-validation folds of time blocks within every run (default 5; :func:`time_block_folds`).
        The transfer check holds out one run per fold (up to 6, :func:`run_folds`).
    starts : int
        Starts of each candidate's full fit (base optimum, then its own parameters at 15 %, 50 %).
    alpha, min_improvement, noise_factor
        As :func:`vehsim.analysis.diagnosis.diagnose` (decisions and margins of
        :mod:`vehsim.analysis.verdict`, shared with the rig diagnosis).
    block_s : float
        Length of the blocks of the paired held-out test [s].
    max_nfev : int
        Safeguard on the evaluations of a full fit (fits stop on their cost tolerance,
        :data:`~vehsim.analysis.vehicle_fit.FIT_TOL`; fold refits on
        :data:`~vehsim.analysis.vehicle_fit.REFIT_TOL`).
    transfer : bool
        Also report leave-one-run-out CV ("transfer to an unseen manoeuvre"; needs 2 runs). It
        does not decide.
    engine : str
        Replay engine (``"auto"``: compiled where the tire allows).
    progress : bool
        Progress bar on stderr.
    """
    t0 = time.perf_counter()
    from tqdm import tqdm  # lazy: tqdm only for a progress bar

    starts = check_count("starts", starts)
    folds = None if folds is None else check_count("folds", folds, 2)
    tests = list(tests)
    base_builder = model_builder(base)
    base_name = getattr(base_builder, "model_name", "base")
    fixed = dict(base_params or {}) if not fit_base else None
    if candidates is None:
        candidates = list(VEHICLE_DEFAULT_CANDIDATES)
    cands = get_candidates(candidates, effects)          # unknown names fail before any replay
    run_fold = run_folds(len(tests)) if transfer and len(tests) >= 2 else None
    K = int(folds or 5)
    bar = tqdm(total=1 + K, desc="diagnose-vehicle", unit="fit", file=sys.stderr, disable=not progress, leave=False)
    base_problem = VehicleFitProblem(tests, base_builder, fixed, engine)
    if base_params and fit_base:    # as the rig commands: unknown or out-of-bounds values are refused
        check_parameter_values(base_problem.table, dict(base_params), "base parameter values (--params)")
    start = base_problem.defaults() | dict(base_params or {})
    base_names, held = screen_parameters(base_problem, list(base_problem.table), start)
    values, res = solve_vehicle(base_problem, base_names, start, max_nfev=max_nfev)
    base_fit = result_from(base_problem, base_names, values, res, held, t0, identifiability=False)
    bar.update()
    base_start = values
    fold = time_block_folds(base_problem, K)
    base_cv, base_held = _cross_validate(base_problem, fold, base_names, base_start, res, bar.update)
    base_transfer, base_transfer_runs = _transfer(base_problem, run_fold, base_names, base_start, res)
    blocks = run_blocks(base_problem, block_s)
    series = _signal_ids(base_problem)

    present = base_problem.base_models[next(iter(base_problem.base_models))].effect_names
    cands, skipped = applicable_candidates(cands, present, base_name)
    bar.total += len(cands) * (1 + K)
    bar.refresh()
    t_crit = BLOCK_Z_CRIT
    replays = [base_problem.replays]
    condition = Condition(*tests[0].condition)
    problems = [base_problem]
    transfers = {}
    corrected = {}                     # id(fit) -> SEs corrected for correlated residuals (plausibility)

    def fit_candidate(cand):
        problem = VehicleFitProblem(tests, add_candidates(base_builder, [cand]), _without_effect(fixed, cand.replaces),
                                    engine)
        problems.append(problem)
        own_all = [k for k in problem.table if k.startswith(cand.name + ".")]
        own, _ = problem.identifiable(own_all, base_start)
        if own_all and not own:
            bar.update(1 + K)
            replays.append(problem.replays)
            return ("no effect on these runs (moving its parameters does not change any replayed signal beyond the "
                    "noise)")
        names = [k for k in base_names if k in problem.table] + own
        cstart = problem.defaults() | {k: v for k, v in base_start.items() if k in problem.table}
        lo, hi = problem.bounds(own)
        extra = [cstart | dict(zip(own, lo + f * (hi - lo))) for f in (0.15, 0.5)][:max(starts - 1, 0)]
        cvalues, cres = solve_vehicle(problem, names, cstart, extra_starts=extra, max_nfev=max_nfev)
        fit = result_from(problem, names, cvalues, cres, {}, time.perf_counter(), identifiability=False)
        corrected[id(fit)] = correlated_vehicle_stderr(fit, None if cres is None else cres.jac, series)
        bar.update()
        return fit, (problem, names, cvalues, cres)

    def cross_validate_candidate(cand, fit, context):
        problem, names, cvalues, cres = context
        cv, held_c = _cross_validate(problem, fold, names, cvalues, cres, bar.update)
        transfer_cv, transfer_runs = _transfer(problem, run_fold, names, cvalues, cres)
        transfers[cand.name] = {"transfer_cv_rmse": transfer_cv, "transfer_rmse_by_run": transfer_runs,
                                "fit_converged": bool(cres is None or cres.success)}
        return cv, held_c

    def f_test(smaller, larger):
        return f_test_p(smaller.rss, larger.rss, larger.n_params - smaller.n_params, larger.n, larger.n_params)

    rows, fits, more_skipped = candidate_loop(
        cands, fit_candidate, cross_validate_candidate, base_fit=base_fit, base_cv=base_cv, base_held=base_held,
        blocks=blocks, f_test=f_test, alpha=alpha, min_improvement=min_improvement, t_crit=t_crit,
        cv_key="cv_rmse", rmse_key="rmse", fold_rmse=lambda held: _fold_rmse(held, fold),
        plausible_of=lambda cand: plausible_bounds(cand.effect(condition)), gain_t=block_gain_z,
        block_label="block z", stderr_of=lambda fit: corrected.get(id(fit), fit.stderr))
    skipped += more_skipped
    for r in rows:
        r.update(transfers.get(r["effect"], {}))
    bar.close()
    # one noise floor, from the base fit's residual (docs/diagnosis.md)
    floor = noise_floor(base_fit.residual, series)
    variety = {}

    def advise(a, b):
        if not variety:
            variety.update(vehicle_variety(base_problem, base_start))
        return separating_run(a, b, variety)

    judgement = judge(rows, base_cv=base_cv, floor=floor, cv_key="cv_rmse", unit=" x sensor noise",
                      data_word="the runs", t_crit=t_crit, min_improvement=min_improvement, structure=None,
                      structure_after=lambda row: None, settle_more="repeat the runs",
                      separate=signature_separator(cands, condition, blocks, advise, gain_t=block_gain_z),
                      within_factor=noise_factor, fits_text="replays the runs", block_label="block z")
    runs = [{"name": t.name, "kind": t.kind, "samples": len(t), "condition": list(t.condition),
             "transfer_fold": None if run_fold is None else int(run_fold[i]), "compared": t.compared,
             "sensor_noise": t.noise} for i, t in enumerate(tests)]
    logs = [entry for p in problems for entry in getattr(p, "refit_log", [])]
    convergence = {"fit_tol": FIT_TOL, "refit_tol": REFIT_TOL, "refits": len(logs),
                   "refits_converged": sum(1 for _, ok in logs if ok),
                   "refit_iterations_max": max((it for it, _ in logs), default=0),
                   "fits_converged": bool(res is None or res.success) and all(r.get("fit_converged", True) for r in rows)}
    return VehicleDiagnosis(
        base=base_name, base_fit=base_fit, base_cv_rmse=base_cv,
        base_fold_rmse=_fold_rmse(base_held, fold), candidates=rows, base_transfer_cv_rmse=base_transfer,
        base_transfer_rmse_by_run=base_transfer_runs, convergence=convergence,
        missing_effect=judgement.missing_effect, ambiguous_with=judgement.ambiguous_with,
        separation=judgement.separation, noise_floor=floor, n_runs=len(tests), n_folds=K, verdict=judgement.verdict,
        runs=runs, skipped=skipped, nothing_missing=judgement.nothing_missing, seconds=time.perf_counter() - t0,
        replays=sum(p.replays for p in problems), fits=fits, tied_with=judgement.tied_with,
        borderline=judgement.borderline, decisions=judgement.decisions)
