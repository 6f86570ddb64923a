"""Which effect is missing: try candidate effects on a base model and name one only when it matters.

Procedure (:func:`diagnose`):

1. Fit the base model to the data (or take given parameters).
2. For each candidate effect, refit the base parameters jointly with the effect's own parameters
   within their bounds (:func:`vehsim.analysis.fit.fit_model`; the first start is the base optimum).
   A candidate that ``replaces`` a base effect is swapped in for it instead of added; the replaced
   effect's parameters leave the fit.
3. Cross-validate base and candidates on the same folds. Folds hold whole sweeps (a sweep is one
   test at one load, speed and snow; a ``sweep`` column overrides), so a held-out fold is a sweep
   the model never saw and a candidate cannot win by fitting noise. With fewer sweeps than folds,
   each sweep is cut into interleaved blocks of consecutive samples instead.
4. A candidate is *significant* when all of these hold:

   * nested-model F-test on the full-data fit, ``F = ((RSS0 - RSS1) / q) / (RSS1 / (n - p1))``
     (n and RSS of the fit samples when a large file is subsampled, :mod:`vehsim.analysis.reduction`),
     divided by the noise's variance inflation along the fitted change (:func:`correlated_f_test`),
     ``p < alpha / m`` (Bonferroni over the m candidates); not applied to a replacing candidate,
     whose model does not nest the base (``f_test_p`` is ``None``);
   * the held-out score test (:func:`held_out_score_t`): the block means of ``e_base delta``,
     ``delta = e_base - e_cand`` the candidate's change of the held-out prediction, have
     ``t = mean / (sd / sqrt(B)) > t_0.95(B - 1)`` over B blocks as long as the candidate's held-out
     residual stays correlated (:func:`vehsim.analysis.noise.correlation_length`; neighbours are
     correlated by the rig oscillation). (A per-fold test has too few units: with five folds,
     folds of lateral sweeps show no gain for a longitudinal effect.)
   * the cross-validated RMSE falls by at least ``min_improvement`` (2 %) and BIC falls.

   A significant candidate *explains* the residual when its CV RMSE is within ``noise_factor``
   (1.5) of the noise floor, and its parameters are plausible (``plausible_bounds``: refused only
   when a value's 95 % interval, standard errors corrected for correlated noise, lies wholly
   outside its range; :func:`vehsim.analysis.verdict.plausibility`). The noise floor is one figure, from the base fit's residual: white
   noise and slow rig oscillation (:func:`vehsim.analysis.residuals.rig_noise_floor`). The missing effect is the best-ranked significant
   candidate when it explains and no decision about it is borderline, or ``None``. Every decision
   carries its margin (:mod:`vehsim.analysis.verdict`): inside it the verdict says *borderline*,
   with the figure and what would settle it. Equal CV errors are ties, broken by a stated rule.
5. Look-alikes: another significant candidate whose CV error the best does not beat beyond the
   fold scatter (and by ``min_improvement``) cannot be told apart by these data. Each candidate's
   *signature* is probed numerically (does its force change with load, with load beyond
   proportionality, with slip, between braking and traction, with speed, with snow, in Fx or Fy?);
   the variables in which two signatures differ and the data do not vary name the measurement
   that would separate them (e.g. "measure at two or more loads").
6. The residual of the base fit (and of the best candidate) is summarised by
   :func:`vehsim.analysis.residuals.residual_structure`.
7. With ``discover=True`` and no candidate that explains, the library of sparse generalisations of
   the base laws is searched under the same loop and judgement, corrected for the number of laws
   tried (:mod:`vehsim.analysis.discovery`); the laws found are ``discovered``, best first.

The candidate loop and the verdict writer are shared with
:func:`vehsim.analysis.vehicle_diagnosis.diagnose_vehicle` (:func:`vehsim.analysis.verdict.candidate_loop`,
:func:`vehsim.analysis.verdict.judge`).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from ..measurements.schema import TireMeasurements
from ..options import check_count
from ..tires.kinematics import wheel_kinematics
from .blas_threads import on_one_blas_thread
from .candidates import (Candidate, Condition, add_candidates, applicable_candidates, get_candidates,
                         model_builder)
from .fit import FitProblem, FitResult, fit_model, solve
from .reduction import DEFAULT_MAX_FIT_SAMPLES, block_length, plan_reduction, reduced_problem, robust_scale
from .residuals import residual_structure, rig_noise_floor
from .noise import correlation_length, projection_inflation
from .verdict import EXPLAIN_FACTOR, candidate_loop, judge, paired_gain_t, plausible_bounds

__all__ = ["diagnose", "Diagnosis", "sweep_folds", "cross_validate", "evaluate_model", "sample_blocks",
           "blocks_of_sweeps", "held_out_blocks", "held_out_score_t", "correlated_f_test", "correlated_stderr",
           "paired_gain_t", "nested_f_test", "f_test_p", "signature", "separating_measurement", "separation_advice",
           "signature_separator"]


def sweep_folds(data: TireMeasurements, n_folds: int = 5, seed: int = 0) -> tuple[np.ndarray, str]:
    """Fold number of each sample, keeping sweeps whole; and how the folds were made.

    Sweeps are shuffled (seeded) and dealt, largest first, to the fold with the fewest samples.
    With fewer sweeps than folds, each sweep is cut into ``4 n_folds`` blocks of consecutive
    samples dealt round-robin (``"blocks within sweeps"``).
    """
    if n_folds < 2:
        raise ValueError(f"cross-validation needs at least 2 folds, got {n_folds}")
    sweeps = data.sweep_ids()
    ids, counts = np.unique(sweeps, return_counts=True)
    fold = np.empty(len(data), dtype=int)
    if ids.size >= n_folds:
        rng = np.random.default_rng(seed)
        order = rng.permutation(ids.size)
        order = order[np.argsort(-counts[order], kind="stable")]
        load = np.zeros(n_folds)
        fold_of = np.empty(ids.size, dtype=int)
        for k in order:                       # one step per sweep, not per sample
            f = int(np.argmin(load))
            fold_of[k] = f
            load[f] += counts[k]
        return fold_of[np.searchsorted(ids, sweeps)], "sweeps"
    for k in ids:
        rows = np.flatnonzero(sweeps == k)
        blocks = np.array_split(rows, 4 * n_folds)
        for j, b in enumerate(blocks):
            fold[b] = j % n_folds
    return fold, "blocks within sweeps"


def cross_validate(data, builder, folds, start: dict, names, *, fixed=None, loss="linear", f_scale=None,
                   reduction=None, progress=None):
    """Held-out residual of every sample, ``builder``'s model refitted on the other folds.

    Each fold's fit starts from ``start`` (the full-data optimum) with one start. With a
    ``reduction`` (:mod:`vehsim.analysis.reduction`) each fold is fitted to the fit samples of the
    other folds and predicts every row of its own; ``progress`` is called after each fold.

    Returns
    -------
    cv_rmse : float
        ``sqrt(mean held-out residual^2)`` [N].
    held_out : ndarray, shape (n,)
        Measured minus predicted force of each sample when its fold was held out [N].
    """
    K = int(folds.max()) + 1
    held_out = np.empty(len(data))
    if reduction is not None and f_scale is None and loss != "linear":
        f_scale = robust_scale(data)
    for k in range(K):
        train, test = folds != k, folds == k
        if reduction is not None:
            train = reduction.rows[folds[reduction.rows] != k]
        train_problem = FitProblem(data.subset(train), builder, fixed)
        test_problem = FitProblem(data.subset(test), builder, fixed)
        own = [n for n in names if n in train_problem.table]
        seen, _ = train_problem.identifiable(own, start)
        values, _, _ = solve(train_problem, seen, start, starts=1, loss=loss, f_scale=f_scale)
        values = {k2: v for k2, v in values.items() if k2 in test_problem.table}
        held_out[test] = test_problem.y - test_problem.predict(values)
        if progress is not None:
            progress()
    return float(np.sqrt(np.mean(held_out**2))), held_out


def evaluate_model(problem: FitProblem, start: dict, new_names, folds, *, starts=3, loss="linear", seed=0,
                   reduction=None, progress=None, cross_validation: bool = True):
    """Fit ``problem`` (a base optimum ``start`` plus new parameters ``new_names``) and cross-validate.

    Starts: ``start`` with the new parameters at their defaults, then at 15 % and 50 % of their
    bounds, then random points (``starts`` in all). With a ``reduction`` the fits use its fit
    samples (:mod:`vehsim.analysis.reduction`); ``progress`` is called after the fit and each fold.

    Returns
    -------
    fit : FitResult
    cv_rmse : float
    held_out : ndarray
    """
    lo, hi = problem.bounds(new_names)
    fit_problem = reduced_problem(problem, reduction)
    f_scale = robust_scale(problem.data) if reduction is not None and loss != "linear" else None
    names, _ = fit_problem.identifiable(list(problem.table), start)
    start = problem.defaults() | {k: v for k, v in start.items() if k in problem.table}
    extra = [start | dict(zip(new_names, lo + f * (hi - lo))) for f in (0.15, 0.5)] if len(new_names) else []
    values, _, _ = solve(fit_problem, names, start, starts=max(starts, 1), loss=loss, seed=seed, extra_starts=extra,
                         f_scale=f_scale)
    fit = fit_model(problem.data, None, parameters=names, starts=1, loss=loss, x0=values, problem=problem,
                    reduction=reduction, f_scale=f_scale, max_samples=None)
    if progress is not None:
        progress()
    if not cross_validation:
        return fit
    cv, held = cross_validate(problem.data, problem.builder, folds, fit.params | fit.fixed, list(fit.params),
                              fixed=problem.fixed, loss=loss, f_scale=f_scale, reduction=reduction, progress=progress)
    return fit, cv, held


def sample_blocks(data: TireMeasurements, length: int = 10) -> np.ndarray:
    """Block id of each sample: runs of about ``length`` consecutive samples within a sweep.

    Residuals of neighbouring samples are correlated (rig oscillation, smooth model error);
    blocks are the units of the paired significance test of the held-out errors.
    """
    return blocks_of_sweeps(data.sweep_ids(), length)


def held_out_blocks(residual, sweeps) -> np.ndarray:
    """Blocks as long as the residual stays correlated (:func:`vehsim.analysis.noise.correlation_length`)."""
    return blocks_of_sweeps(sweeps, correlation_length(residual, sweeps))


def held_out_score_t(base_held, cand_held, sweeps) -> tuple[float, float]:
    """Held-out score test of a candidate against the base: ``(t, t_0.95(B - 1))``.

    With the held-out residuals ``e_b`` (base) and ``e_c`` (candidate), ``delta = e_b - e_c`` is the
    candidate's change of the out-of-sample prediction. The score ``S = sum e_b delta`` has mean
    ``sum delta^2 > 0`` when the candidate predicts what the base misses, and mean 0 when it does
    not: ``delta`` comes from fits to the other folds, independent of the held-out noise (folds hold
    whole sweeps). ``t = S / sqrt(sum_b (sum_{i in b} e_c delta)^2)``: the cluster-robust variance
    of the score over blocks ``b`` as long as the candidate's residual stays correlated
    (:func:`held_out_blocks`), with the candidate's residual as the noise (under no effect it is
    the base's less ``delta``, which only makes the test conservative). This is the held-out form of
    the F-test's score; it grows with the effect (the square root of the held-out non-centrality),
    where a t of block means of ``e_b delta`` or of the squared-error gain ``e_b^2 - e_c^2`` is capped
    by the scatter of the effect itself between blocks (a 78 % CV gain gave t = 2.1), and the
    squared-error gain has half the signal-to-noise ratio besides (docs/diagnosis.md, "Correlated
    rig noise").
    """
    e_b = np.asarray(base_held, float)
    e_c = np.asarray(cand_held, float)
    delta = e_b - e_c
    blocks = held_out_blocks(e_c, sweeps)
    n_blocks = int(blocks.max()) + 1
    score = float(np.sum(e_b * delta))
    noise = np.bincount(blocks, weights=e_c * delta, minlength=n_blocks)
    var = float(noise @ noise)
    crit = float(stats.t.ppf(0.95, max(n_blocks - 1, 1)))
    if var <= 0:
        return (np.inf if score > 0 else 0.0), crit
    return score / np.sqrt(var), crit


def blocks_of_sweeps(sweeps, length: int) -> np.ndarray:
    """:func:`sample_blocks` on sweep ids: runs of about ``length`` consecutive samples per sweep."""
    sweeps = np.asarray(sweeps)
    length = max(int(length), 1)
    # vectorised np.array_split of each sweep's rows (file order) into max(1, round(size / length))
    # nearly equal runs, the first ``size % n_blocks`` one sample longer; numbered sweep by sweep
    ids, inverse, counts = np.unique(sweeps, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    n_blocks = np.maximum(1, np.round(counts / length).astype(int))
    offset = np.concatenate([[0], np.cumsum(n_blocks)[:-1]])
    order = np.argsort(inverse, kind="stable")
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    position = np.empty(len(sweeps), dtype=int)
    position[order] = np.arange(len(sweeps)) - first[inverse[order]]
    q, r = np.divmod(counts, n_blocks)
    q, r, B = q[inverse], r[inverse], n_blocks[inverse]
    long_part = r * (q + 1)
    j = np.where(position < long_part, position // np.maximum(q + 1, 1),
                 r + (position - long_part) // np.maximum(q, 1))
    return offset[inverse] + np.minimum(j, B - 1)


# -- signatures of effects -------------------------------------------------------------------------
_SIGNATURE_TEXT = {
    "load": "its force changes with load",
    "load_shape": "its force is not proportional to load",
    "slip": "its force changes with slip",
    "asymmetric": "it differs between braking and traction",
    "speed": "its force changes with speed",
    "snow": "it depends on the snow type and depth",
    "longitudinal": "it acts on Fx",
    "lateral": "it acts on Fy",
}


def _probe_effect(candidate: Candidate, condition: Condition, values=None):
    effect = candidate.effect(condition)
    bounds = dict(getattr(effect, "fit_bounds", {}) or {})
    probe = {k: lo + 0.7 * (hi - lo) for k, (lo, hi) in bounds.items()}
    probe.update({k.split(".", 1)[1]: v for k, v in (values or {}).items()
                  if k.startswith(candidate.name + ".") and abs(v) > 1e-9})
    if probe:
        replace = getattr(effect, "replace", None)
        effect = replace(**probe) if callable(replace) else dataclasses.replace(effect, **probe)
    return effect, probe


def signature(candidate: Candidate, condition: Condition = Condition(), values=None) -> set[str]:
    """Variables an effect's force depends on, probed numerically (see :data:`_SIGNATURE_TEXT`).

    The effect is evaluated with its fitted ``values`` (or at 70 % of each bound range) at
    reference states around 4 kN, 8.33 m/s, slip ratio -+0.3 and slip angle 8 deg.
    """
    effect, probe = _probe_effect(candidate, condition, values)

    def F(s=-0.3, alpha_deg=0.0, Fz=4000.0, vx=8.33, eff=effect):
        kin = wheel_kinematics(np.atleast_1d(s), np.deg2rad(alpha_deg), Fz, vx)
        fx, fy = eff.forces(kin)
        return np.array([np.ravel(fx)[0], np.ravel(fy)[0]])

    states = {"ref": F(), "lat": F(0.0, 8.0), "lat_small": F(0.0, 2.0), "small": F(-0.04), "trac": F(0.3),
              "lo": F(Fz=2000.0), "hi": F(Fz=6000.0), "lat_lo": F(0.0, 8.0, 2000.0), "lat_hi": F(0.0, 8.0, 6000.0),
              "slow": F(vx=3.0), "fast": F(vx=15.0), "lat_fast": F(0.0, 8.0, vx=15.0)}
    scale = max(max(np.max(np.abs(v)) for v in states.values()), 1e-9)
    tol = 0.02 * scale
    out = set()

    def differs(a, b):
        return bool(np.max(np.abs(a - b)) > tol)
    if any(abs(v[0]) > tol for v in states.values()):
        out.add("longitudinal")
    if any(abs(v[1]) > tol for v in states.values()):
        out.add("lateral")
    if differs(states["lo"], states["hi"]) or differs(states["lat_lo"], states["lat_hi"]):
        out.add("load")
        if differs(3 * states["lo"], states["hi"]) or differs(3 * states["lat_lo"], states["lat_hi"]):
            out.add("load_shape")
    if differs(states["ref"], states["small"]) or differs(states["lat"], states["lat_small"]):
        out.add("slip")
    if differs(states["ref"], -states["trac"]):
        out.add("asymmetric")
    if differs(states["slow"], states["fast"]) or differs(states["lat"], states["lat_fast"]):
        out.add("speed")
    others = [c for c in (Condition(condition.tire, "D0", 0.03), Condition(condition.tire, "D14", 0.01))]
    for other in others:
        try:
            eff2, _ = _probe_effect(candidate, other, values)
        except ValueError:
            continue
        if differs(F(eff=eff2), states["ref"]) or differs(F(0.0, 8.0, eff=eff2), states["lat"]):
            out.add("snow")
            break
    return out


def _data_variety(data: TireMeasurements) -> dict[str, bool]:
    loads = data.load_levels().max() + 1
    s = data["slip_ratio"][data.longitudinal]
    return {
        "load": loads >= 2, "load_shape": loads >= 3,
        "slip": bool(data.longitudinal.any() and np.ptp(np.abs(s)) > 0.15) or bool(
            (~data.longitudinal).any() and np.ptp(np.abs(data["slip_angle_deg"][~data.longitudinal])) > 5),
        "asymmetric": bool(np.any(s < 0) and np.any(s > 0)),
        "speed": data.speed_levels().max() + 1 >= 2,
        "snow": len(data.conditions()) >= 2,
        "longitudinal": bool(data.longitudinal.any()), "lateral": bool((~data.longitudinal).any()),
    }


_MEASUREMENT_TEXT = {
    "load": "measure at two or more loads",
    "load_shape": "measure at three or more loads over a wide range",
    "slip": "sweep the slip from small values into full sliding",
    "asymmetric": "measure both braking and traction",
    "speed": "measure at two or more speeds",
    "snow": "measure on a second snow type or snow depth",
    "longitudinal": "add longitudinal (braking/traction) tests",
    "lateral": "add lateral (slip angle) tests",
}


def separation_advice(sig_a: set, sig_b: set, variety: dict, advice: dict, same_text: str, more_text: str) -> str:
    """What would tell apart two effects with signatures ``sig_a`` and ``sig_b``, given what the data vary.

    Parameters
    ----------
    sig_a, sig_b : set of str
        :func:`signature` of the two effects.
    variety : dict
        Signature variable -> whether the data vary it (rig: :func:`_data_variety`; vehicle runs:
        :func:`vehsim.analysis.vehicle_diagnosis.vehicle_variety`).
    advice : dict
        Signature variable -> the measurement (or run) that would vary it.
    same_text, more_text : str
        The sentence when the signatures agree, and the end of the sentence when the data already
        vary what they differ in.
    """
    differ = sorted(d for d in sig_a ^ sig_b if d not in ("longitudinal", "lateral") or variety[d])
    if not differ:
        return same_text
    missing = [d for d in differ if not variety[d]]
    if missing:
        return "; or ".join(advice[d] for d in missing)
    return ("the data vary in " + ", ".join(d.replace("_", " ") for d in differ) +
            f" but the difference stays within the noise; {more_text}")


def signature_separator(candidates, condition: Condition, blocks, advise, sweeps=None, gain_t=paired_gain_t):
    """``separate(best_row, other_row) -> (block_t, signatures, suggestion)`` for :func:`vehsim.analysis.verdict.judge`.

    The block t of the best row's held-out gain over the other's (``_held``), both signatures
    (:func:`signature` at the fitted values, probed at ``condition``) and ``advise(sig_best, sig_other)``,
    the measurement that would separate them. ``gain_t`` is the block statistic
    (:func:`~vehsim.analysis.verdict.block_gain_z` for vehicle runs, a z against
    :data:`~vehsim.analysis.verdict.BLOCK_Z_CRIT`).
    """
    by_name = {c.name: c for c in candidates}
    cache = {}

    def sig(row):
        if row["effect"] not in cache:
            cache[row["effect"]] = signature(by_name[row["effect"]], condition, row["params"])
        return cache[row["effect"]]

    def separate(best, other):
        if sweeps is None:
            t, crit = gain_t(other["_held"], best["_held"], blocks), None
        else:       # blocks of the best's residual correlation length (held_out_blocks)
            own = held_out_blocks(best["_held"], sweeps)
            t = paired_gain_t(other["_held"], best["_held"], own)
            crit = float(stats.t.ppf(0.95, max(int(own.max()), 1)))
        a, b = sig(best), sig(other)
        out = (float(t), [sorted(a), sorted(b)], advise(a, b))
        return out if crit is None else out + (crit,)
    return separate


def separating_measurement(sig_a: set, sig_b: set, data: TireMeasurements) -> str:
    """What rig measurement would tell apart two effects with signatures ``sig_a`` and ``sig_b``."""
    return separation_advice(
        sig_a, sig_b, _data_variety(data), _MEASUREMENT_TEXT,
        "on the measured channels the two effects depend on load, slip, speed and snow in the same way; "
        "no force measurement on the rig separates them",
        "more samples or repeated sweeps would separate them")


# -- the diagnosis -----------------------------------------------------------------------------------
@dataclass
class Diagnosis:
    """Result of :func:`diagnose`; ``to_dict()`` gives the JSON report (keys in the module docstring)."""

    base: str
    base_fit: FitResult
    base_cv_rmse_N: float
    base_fold_rmse_N: list
    candidates: list
    missing_effect: str | None
    ambiguous_with: list
    separation: list
    structured_residual: dict
    residual_after: dict | None
    noise_floor_N: float
    n_folds: int
    cv_grouping: str
    n_sweeps: int
    verdict: str
    skipped: list = field(default_factory=list)
    nothing_missing: bool = False
    seconds: float = 0.0
    fits: dict = field(default_factory=dict, repr=False)
    reduction: dict | None = None
    tied_with: list = field(default_factory=list)
    borderline: list = field(default_factory=list)
    decisions: list = field(default_factory=list)
    converged: dict = field(default_factory=dict)
    #: laws found by ``discover=True`` (:mod:`vehsim.analysis.discovery`), best first
    discovered: list = field(default_factory=list)
    discovery: object = field(default=None, repr=False)

    def to_dict(self) -> dict:
        return {
            "base": self.base,
            "base_rmse_N": self.base_fit.rmse_N,
            "base_cv_rmse_N": self.base_cv_rmse_N,
            "base_cv_fold_rmse_N": self.base_fold_rmse_N,
            "base_params": self.base_fit.params,
            "base_stderr": self.base_fit.stderr,
            "base_identifiability": self.base_fit.identifiability,
            "n_samples": self.base_fit.n,
            "n_sweeps": self.n_sweeps,
            "folds": self.n_folds,
            "cv_grouping": self.cv_grouping,
            "noise_floor_N": self.noise_floor_N,
            "candidates": self.candidates,
            "skipped": self.skipped,
            "missing_effect": self.missing_effect,
            "nothing_missing": self.nothing_missing,
            "ambiguous_with": self.ambiguous_with,
            "separation": self.separation,
            "structured_residual": self.structured_residual,
            "residual_after": self.residual_after,
            "verdict": self.verdict,
            "tied_with": self.tied_with,
            "borderline": self.borderline,
            "decisions": self.decisions,
            "converged": self.converged,
            "reduction": self.reduction,
            "seconds": self.seconds,
            "discovered": [_public(r) for r in self.discovered],
            "discovery": None if self.discovery is None else {
                **self.discovery.to_dict(), "discovered": [r["effect"] for r in self.discovered],
                "finalists": [_public(r) for r in self.discovery.finalists]},
        }


def _public(row: dict) -> dict:
    """A report row without its private (``_``) entries."""
    return {k: v for k, v in row.items() if not k.startswith("_")}


def nested_f_test(smaller: FitResult, larger: FitResult) -> float:
    """p-value of the nested-model F-test of ``larger`` (more parameters) against ``smaller``.

    ``F = ((RSS0 - RSS1) / q) / (RSS1 / (n - p1))`` with ``q = p1 - p0``; 1.0 when the larger model
    has no more parameters or no smaller RSS. Valid only when ``larger`` contains ``smaller`` (an
    added effect); an effect that *replaces* a base effect is compared by cross-validation and BIC.
    """
    return f_test_p(*_nested_sums(smaller, larger))


def _nested_sums(smaller: FitResult, larger: FitResult) -> tuple:
    """``(RSS0, RSS1, q, n, p1)`` of the nested F-test, on the fit samples (all rows unless a large
    file was subsampled, :mod:`vehsim.analysis.reduction`)."""
    rss0 = smaller.fit_rss if smaller.fit_rss is not None else smaller.rss
    rss1 = larger.fit_rss if larger.fit_rss is not None else larger.rss
    n = larger.fit_n if larger.fit_n is not None else larger.n
    return rss0, rss1, larger.n_params - smaller.n_params, n, larger.n_params


def correlated_stderr(fit: FitResult, sweeps) -> dict:
    """The fit's standard errors corrected for correlated noise: ``SE_k sqrt(d_k^T R d_k / d_k^T d_k)``.

    ``theta_k`` moves with the samples along ``d_k``, row ``k`` of the pseudo-inverse of the fit's
    Jacobian, so ``Var(theta_k) = sigma^2 d_k^T R d_k`` for noise of correlation ``R``; the white-noise
    standard error has ``d_k^T d_k``. The ratio is
    :func:`vehsim.analysis.noise.projection_inflation` (from the fit's residual): a slow rig
    oscillation moves a smooth effect's parameter far more than white noise of the same power. A fit
    on a subsample (``--max-samples``), or without a Jacobian, keeps its standard errors.
    """
    jac = fit.jacobian_u
    names = list(fit.params)
    sweeps = np.asarray(sweeps)
    if jac is None or jac.shape[0] != sweeps.size or jac.shape[1] != len(names):
        return dict(fit.stderr)
    influence = np.linalg.pinv(jac)
    out = {}
    for k, name in enumerate(names):
        se = fit.stderr.get(name)
        out[name] = (None if se is None else
                     float(se) * float(np.sqrt(projection_inflation(fit.residual, influence[k], sweeps))))
    return out


def confirmation_f_test(smaller: FitResult, larger: FitResult, sweeps) -> float:
    """The F-test of discovery's confirmation: :func:`correlated_f_test`, as for the candidates, at
    discovery's ``alpha / M`` (docs/diagnosis.md, "Discovering a law"; the choice measured by
    ``benchmarks/discovery_confirmation.py``). A module-level name, so the benchmark can record the
    iid test beside it."""
    return correlated_f_test(smaller, larger, sweeps)


def correlated_f_test(smaller: FitResult, larger: FitResult, sweeps) -> float:
    """:func:`nested_f_test` with its F divided by the noise's variance inflation along the fitted
    change ``d`` = smaller's minus larger's residual (:func:`vehsim.analysis.noise.projection_inflation`,
    from the larger fit's residual): under a slow rig oscillation the iid F-test gave p ~ 1e-3 on
    files with nothing missing."""
    rss0, rss1, q, n, p1 = _nested_sums(smaller, larger)
    if not (q > 0 and rss1 < rss0 and n > p1):
        return f_test_p(rss0, rss1, q, n, p1)
    inflation = projection_inflation(larger.residual, np.asarray(smaller.residual) - np.asarray(larger.residual),
                                     sweeps)
    return f_test_p(rss0, rss1, q, n, p1, inflation)


def f_test_p(rss0: float, rss1: float, q: int, n: int, p1: int, inflation: float = 1.0) -> float:
    """p-value of ``F = ((RSS0 - RSS1) / q) / (RSS1 / (n - p1))`` for ``q`` added parameters, F
    divided by the noise's variance ``inflation`` along the fitted change (:func:`correlated_f_test`).

    1.0 when nothing was added or the RSS did not fall; with ``q = 0`` (a swap) 0.0 if it fell.
    """
    if q > 0 and rss1 < rss0 and n > p1:
        F = ((rss0 - rss1) / q) / (rss1 / (n - p1))
        if inflation != 1.0:
            F = F / inflation
        return float(stats.f.sf(F, q, n - p1))
    return 1.0 if q > 0 else (0.0 if rss1 < rss0 else 1.0)


def _without_effect(values, effect_name):
    """``values`` ("effect.field" -> value) without the parameters of ``effect_name`` (or as is)."""
    if values is None or effect_name is None:
        return values
    return {k: v for k, v in values.items() if not k.startswith(effect_name + ".")}


def _fold_rmse(held, fold):
    return [float(np.sqrt(np.mean(held[fold == k] ** 2))) for k in range(int(fold.max()) + 1)]


@on_one_blas_thread
def diagnose(data: TireMeasurements, base="double", candidates=None, effects=(), *, base_params=None,
             fit_base: bool = True, folds: int = 5, starts: int = 3, loss: str = "linear", seed: int = 0,
             alpha: float = 0.01, min_improvement: float = 0.02, noise_factor: float = EXPLAIN_FACTOR,
             max_samples: int | None = DEFAULT_MAX_FIT_SAMPLES,
             progress: bool = False, discover: bool = False, effect_dir=None, data_name: str = "FILE") -> Diagnosis:
    """Find the effect missing from ``base`` in ``data``, or report that none is.

    Parameters
    ----------
    data : TireMeasurements
    base : str or TireModel
        Base model, e.g. ``"double"``.
    candidates : sequence of str or Candidate, optional
        Built-in candidates (default all of :data:`~vehsim.analysis.candidates.DEFAULT_CANDIDATES`
        not already in the base).
    effects : sequence
        User effects, ``"FILE.py:NAME"``, ``"module:NAME"``, effect objects or factories.
    base_params : mapping, optional
        ``"effect.field"`` values of the base; with ``fit_base=False`` they are held (and the
        candidates fit only their own parameters), otherwise they are the first start.
    folds : int
        Cross-validation folds (sweeps kept whole).
    starts : int
        Starts of each full-data fit (base optimum first, then candidate-size starts, then random).
    loss : str
        ``least_squares`` loss for every fit (``"soft_l1"``/``"huber"`` against outliers).
    alpha : float
        Family-wise level of the F-tests (Bonferroni over the candidates).
    min_improvement : float
        Smallest relative fall of the CV RMSE that counts as an improvement.
    noise_factor : float
        A significant candidate *explains* the residual, and the base *matches within noise*, when
        the CV RMSE is at most this multiple of the noise floor (default
        :data:`~vehsim.analysis.verdict.EXPLAIN_FACTOR`, 1.5); within 20 % of it the decision is
        borderline (:mod:`vehsim.analysis.verdict`).
    max_samples : int, optional
        Above this many rows every fit uses a stratified subsample of about this many samples;
        errors, noise floor and residual structure are still computed on all rows
        (:mod:`vehsim.analysis.reduction`). ``0`` or ``None``: no reduction.
    progress : bool
        Show a progress bar (tqdm, on stderr): one step per fit and per fold.
    discover : bool
        When no candidate explains the residual, search the library of sparse generalisations of
        the base laws (:mod:`vehsim.analysis.discovery`) under the same rules, corrected for the
        number of laws tried; the laws found are ``Diagnosis.discovered``, best first.
    effect_dir : path, optional
        With ``discover``: write each discovered law as an effect plug-in
        ``effect_dir/discovered_<law>.py`` (``--effect FILE.py:CLASS`` accepts it as it is).
    data_name : str
        The file's name, for the written effect's docstring.

    Returns
    -------
    Diagnosis
    """
    t0 = time.perf_counter()
    from tqdm import tqdm  # lazy: tqdm only for a progress bar
    starts, folds = check_count("starts", starts), check_count("folds", folds, 2)
    reduction = plan_reduction(data, max_samples)
    f_scale = robust_scale(data) if reduction is not None and loss != "linear" else None
    base_builder = model_builder(base)
    base_name = getattr(base_builder, "model_name", "base")
    fixed = dict(base_params or {}) if not fit_base else None
    fold, grouping = sweep_folds(data, folds, seed)
    K = int(fold.max()) + 1
    bar = tqdm(total=1 + K, desc="diagnose", unit="fit", file=sys.stderr, disable=not progress, leave=False)
    base_problem = FitProblem(data, base_builder, fixed)
    base_fit = fit_model(data, base_builder, starts=starts, loss=loss, seed=seed, fixed=fixed,
                         x0=None if fixed else base_params, problem=base_problem, reduction=reduction,
                         f_scale=f_scale, max_samples=None)
    bar.update()
    base_start = base_fit.params | base_fit.fixed
    base_cv, base_held = cross_validate(data, base_builder, fold, base_start, list(base_fit.params),
                                        fixed=fixed, loss=loss, f_scale=f_scale, reduction=reduction,
                                        progress=bar.update)
    sweeps = data.sweep_ids()
    blocks = sample_blocks(data, block_length(len(data), reduction))
    n_blocks = int(blocks.max()) + 1

    cands = get_candidates(candidates, effects)
    cands, skipped = applicable_candidates(cands, base_problem.groups[0][1].effect_names, base_name)
    bar.total += len(cands) * (1 + K)
    bar.refresh()
    t_crit = float(stats.t.ppf(0.95, max(n_blocks - 1, 1)))
    condition = Condition(*data.conditions()[0][0])

    def fit_candidate(cand, n_starts=starts):
        builder = add_candidates(base_builder, [cand])
        problem = FitProblem(data, builder, _without_effect(fixed, cand.replaces))
        own_all = [k for k in problem.table if k.startswith(cand.name + ".")]
        own_seen, _ = reduced_problem(problem, reduction).identifiable(own_all, base_start)
        if own_all and not own_seen:
            bar.update(1 + K)
            lateral_only = "lateral" in signature(cand, condition) and not (~data.longitudinal).any()
            return ("no effect on these data (its force does not change the compared force; "
                    + ("it acts on Fy and there are no lateral tests" if lateral_only
                       else "it acts where the data have no samples") + ")")
        fit = evaluate_model(problem, base_start, own_seen, fold, starts=n_starts, loss=loss, seed=seed + 1,
                             reduction=reduction, progress=bar.update, cross_validation=False)
        return fit, problem

    def cross_validate_candidate(cand, fit, problem):
        return cross_validate(data, problem.builder, fold, fit.params | fit.fixed, list(fit.params),
                              fixed=problem.fixed, loss=loss, f_scale=f_scale, reduction=reduction,
                              progress=bar.update)

    def plausible_of(cand):
        return plausible_bounds(cand.effect(condition))

    rows, fits, more_skipped = candidate_loop(
        cands, fit_candidate, cross_validate_candidate, base_fit=base_fit, base_cv=base_cv, base_held=base_held,
        blocks=blocks, f_test=lambda small, large: correlated_f_test(small, large, sweeps), alpha=alpha, min_improvement=min_improvement, t_crit=t_crit,
        cv_key="cv_rmse_N", rmse_key="rmse_N", fold_rmse=lambda held: _fold_rmse(held, fold),
        plausible_of=plausible_of, held_out_t=lambda b, c: held_out_score_t(b, c, sweeps),
        stderr_of=lambda fit: correlated_stderr(fit, sweeps))
    skipped += more_skipped
    # one noise floor: from the base fit's residual, whatever the candidates (docs/diagnosis.md)
    floor = rig_noise_floor(data, base_fit.residual)
    structure = residual_structure(data, base_fit.residual)
    after_cache = {}

    def structure_after(row):
        if row["effect"] not in after_cache:
            best_fit = fits[row["effect"]]
            after = residual_structure(data, best_fit.residual)
            after["rmse_N"] = best_fit.rmse_N
            after_cache[row["effect"]] = after
        return after_cache[row["effect"]]

    judgement = judge(rows, base_cv=base_cv, floor=floor, cv_key="cv_rmse_N", unit=" N", data_word="the data",
                      t_crit=t_crit, min_improvement=min_improvement, structure=structure,
                      structure_after=structure_after, settle_more="repeat the sweeps",
                      separate=signature_separator(cands, condition, blocks,
                                                   lambda a, b: separating_measurement(a, b, data), sweeps),
                      within_factor=noise_factor)
    best = judgement.best
    after = structure_after(best) if best is not None else None
    found, search = [], None
    if discover and judgement.missing_effect is None:
        from .discovery import discover as search_laws, write_discovered  # lazy: only with --discover

        def confirm(laws, alpha_m, t_crit_m):
            bar.total += len(laws) * (1 + K)
            bar.refresh()
            law_rows, law_fits, _ = candidate_loop(
                laws, lambda c: fit_candidate(c, 1), cross_validate_candidate, base_fit=base_fit, base_cv=base_cv,
                base_held=base_held, blocks=blocks, f_test=lambda small, large: confirmation_f_test(small, large, sweeps),
                alpha=alpha_m,
                min_improvement=min_improvement, t_crit=t_crit_m, cv_key="cv_rmse_N", rmse_key="rmse_N",
                fold_rmse=lambda held: _fold_rmse(held, fold), plausible_of=plausible_of,
                stderr_of=lambda fit: correlated_stderr(fit, sweeps))
            fits.update(law_fits)
            law_judgement = judge(
                law_rows, base_cv=base_cv, floor=floor, cv_key="cv_rmse_N", unit=" N", data_word="the data",
                t_crit=t_crit_m, min_improvement=min_improvement, structure=structure,
                structure_after=structure_after, settle_more="repeat the sweeps",
                separate=signature_separator(laws, condition, blocks,
                                                 lambda a, b: separating_measurement(a, b, data), sweeps),
                within_factor=noise_factor)
            return law_rows, law_fits, law_judgement

        search = search_laws(data, base_builder, base_fit, blocks=blocks, base_cv=base_cv, floor=floor,
                             confirm=confirm, alpha=alpha, noise_factor=noise_factor, reduction=reduction)
        found = search.discovered
        if effect_dir is not None:
            write_discovered(search, effect_dir, data_name, base_cv, floor)
    bar.close()
    converged = {"base": bool(base_fit.success), **{k: bool(f.success) for k, f in fits.items()}}
    return Diagnosis(
        base=base_name, base_fit=base_fit, base_cv_rmse_N=base_cv, base_fold_rmse_N=_fold_rmse(base_held, fold),
        candidates=rows, missing_effect=judgement.missing_effect, ambiguous_with=judgement.ambiguous_with,
        separation=judgement.separation, structured_residual=structure, residual_after=after, noise_floor_N=floor,
        n_folds=K, cv_grouping=grouping, n_sweeps=int(sweeps.max()) + 1, verdict=judgement.verdict, skipped=skipped,
        nothing_missing=judgement.nothing_missing, seconds=time.perf_counter() - t0, fits=fits,
        reduction=reduction.to_dict() if reduction is not None else None, tied_with=judgement.tied_with,
        borderline=judgement.borderline, decisions=judgement.decisions, converged=converged, discovered=found,
        discovery=search)
