"""The decisions of a diagnosis, each with its margin, and the verdict text: one loop and one writer.

Rig (:func:`vehsim.analysis.diagnosis.diagnose`) and vehicle
(:func:`vehsim.analysis.vehicle_diagnosis.diagnose_vehicle`) diagnoses run the same candidate loop
(:func:`candidate_loop`, which takes the fit and the cross-validation of a candidate as functions,
so each side keeps its own fold plan) and the same judgement (:func:`judge`).

Margin rule (docs/diagnosis.md, "Decisions and their margins"): every decision compares a
statistic with a threshold. It is *clear* when the statistic lies outside the band
``[threshold / (1 + MARGIN), threshold * (1 + MARGIN)]`` (``MARGIN`` = 20 %), and *borderline*
inside it. The statistics, all positive: the block t of the held-out gain, the relative fall of the
CV error, ``-log10 p`` of the F-test, the CV error over the noise floor, the residual structure's
share and ``-log10 p``; for "explains" and "within noise" the excess of the CV error over the noise
floor, ``CV / floor - 1``, against ``EXPLAIN_FACTOR - 1`` (borderline for CV / floor in 1.42-1.6).
Exceptions: the BIC difference (threshold 0) is borderline within 2
(Kass & Raftery 1995: "not worth more than a bare mention"); a parameter's plausibility is judged
by the distance of its value outside the range in standard errors against 1.96 (the 95 % interval
wholly outside; :func:`plausibility`), with the margin rule.
A borderline decision is reported with its figure and the measurement that would settle it, never
decided silently. Candidates whose CV errors differ by less than ``TIE_RTOL`` are *tied*: they are
ordered by the stated tie rule (fewer fitted parameters, then the order of the candidate list)
and reported as a tie.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["MARGIN", "TIE_RTOL", "EXPLAIN_FACTOR", "BIC_MARGIN", "PLAUSIBLE_Z", "Decision", "decide", "combine",
           "significance", "reasons", "plausibility", "plausible_bounds", "candidate_loop",
           "rank_with_ties", "judge", "fmt", "paired_gain_t", "log_ratio_t", "block_log_ratios", "sign_flip_p",
           "block_gain_z", "block_ratio_z", "block_correlation", "block_inflation", "BLOCK_Z_CRIT", "BLOCK_Z_FLOOR",
           "SIGN_FLIP_EXACT_MAX", "BLOCK_TIE_RTOL", "t_stat", "Judgement"]

#: Relative half-width of the borderline band around every threshold (a statistic within 20 %).
MARGIN = 0.2
#: Candidates whose CV errors differ by less than this fraction are tied (the same prediction).
TIE_RTOL = 1e-3
#: A candidate *explains* the residual (and a base is *within noise*) when its CV error is at most
#: this multiple of the noise floor.
EXPLAIN_FACTOR = 1.5
#: |delta BIC| below this is borderline.
BIC_MARGIN = 2.0

def paired_gain_t(held_out_a, held_out_b, blocks) -> float:
    """t statistic of the gain ``e_a^2 - e_b^2`` of model b over model a, blocks as units.

    Positive when b predicts the held-out data better; a cluster-robust paired t-test: the gain
    is averaged per block and ``t = mean / (sd / sqrt(n_blocks))`` over blocks.
    """
    d = np.asarray(held_out_a) ** 2 - np.asarray(held_out_b) ** 2
    per_block = np.bincount(blocks, weights=d) / np.maximum(np.bincount(blocks), 1)
    return t_stat(per_block)


def block_log_ratios(held_out_a, held_out_b, blocks) -> np.ndarray:
    """Per-block log ratio ``log(MSE_a / MSE_b)`` of the held-out errors (positive where b predicts better)."""
    n = np.maximum(np.bincount(blocks), 1)
    tiny = np.finfo(float).tiny
    mse_a = np.maximum(np.bincount(blocks, weights=np.asarray(held_out_a) ** 2) / n, tiny)
    mse_b = np.maximum(np.bincount(blocks, weights=np.asarray(held_out_b) ** 2) / n, tiny)
    return np.log(mse_a / mse_b)


def log_ratio_t(held_out_a, held_out_b, blocks) -> float:
    """t statistic of the per-block log ratio ``log(MSE_a / MSE_b)`` of the held-out errors, blocks as units.

    Positive when b predicts the held-out data better. Scale-free: every block counts by its
    *relative* gain, so a replay error that grows along a run (an integrated speed error grows
    with time) does not let the last blocks' scatter swamp a gain seen in every block, as it does
    in :func:`paired_gain_t`. One half of the vehicle diagnosis's block test, :func:`block_gain_z`.
    """
    return t_stat(block_log_ratios(held_out_a, held_out_b, blocks))


#: Up to this many blocks the sign-flip p-value is exact (all 2^B sign vectors, counted half against half).
SIGN_FLIP_EXACT_MAX = 40
#: Block values within this fraction of ``sum |x|`` of a reference count as equal to it (ties): the
#: sign-flip test's sums against the observed one (:func:`sign_flip_p`), a block against the median
#: (:func:`block_correlation`). Blocks where the two models agree to rounding take no side.
BLOCK_TIE_RTOL = 1e-9
#: One-sided 5 % point of the standard normal: the limit of :func:`block_gain_z`.
BLOCK_Z_CRIT = 1.6448536269514722
#: :func:`block_gain_z` is reported no lower than minus this (p = 1: no block gains; a finite figure).
BLOCK_Z_FLOOR = 5.0


def sign_flip_p(d) -> float:
    """One-sided p-value of the sign-flip (randomisation) test of ``sum(d) > 0``.

    Under the null each block's value is as likely ``+|d_b|`` as ``-|d_b|``, independently, whatever
    its size: ``p = #{s in {-1, 1}^B : sum(s |d|) >= sum(d)} / 2^B`` (Fisher 1935, section 21;
    Pesarin 2001). It conditions on the magnitudes, so blocks of very different gains (an effect
    that shows only while the wheels slide) do not widen its null distribution as they widen a t's;
    its resolution is ``2^-B`` (``B`` = 6 blocks that all gain: p = 1/64). Exact for
    ``B <= SIGN_FLIP_EXACT_MAX`` (the 2^(B/2) partial sums of each half sorted and counted against
    the other's), beyond it the normal limit ``sum(d) / sqrt(sum(d^2))``. Sums within 1e-9 of
    ``sum |d|`` of the observed one count as ties (in the p), so blocks where the two models agree
    to rounding carry no evidence.
    """
    d = np.asarray(d, float).ravel()
    if d.size == 0:
        return 1.0
    observed = float(d.sum())
    mag = np.abs(d)
    tol = BLOCK_TIE_RTOL * float(mag.sum())
    if d.size > SIGN_FLIP_EXACT_MAX:
        scale = float(np.sqrt(np.sum(d**2)))
        return float(stats.norm.sf(observed / scale)) if scale > 0 else 1.0
    half = d.size // 2
    left, right = _signed_sums(mag[:half]), np.sort(_signed_sums(mag[half:]))
    # pairs with left + right >= observed - tol
    count = right.size - np.searchsorted(right, observed - tol - left, side="left")
    return float(count.sum()) / 2.0**d.size


def _signed_sums(mag) -> np.ndarray:
    """All ``2^n`` sums ``sum(s * mag)``, ``s`` in ``{-1, 1}^n``."""
    sums = np.zeros(1)
    for m in mag:
        sums = np.concatenate([sums + m, sums - m])
    return sums


def block_correlation(x, runs) -> float:
    """Lag-1 correlation of block values within runs, from their signs about the median, in ``[0, 0.95]``.

    ``a`` is the share of neighbouring blocks of one run (``runs[b] == runs[b + 1]``) on the same
    side of the median of ``x`` (a block at the median counts half); for a Gaussian AR(1) series
    ``P(same side) = 1/2 + arcsin(rho) / pi`` (Sheppard 1899), so ``rho = sin(pi (a - 1/2))``. Signs
    make it scale-free: blocks whose log ratios differ by decades (an effect that shows only while
    the wheels slide, a run of tiny gains) count alike, where a product-moment estimate follows the
    few largest. A block within 1e-9 of ``sum |x|`` of the median is at the median (as the ties of
    :func:`sign_flip_p`), so blocks where the two models agree to rounding do not take a side by
    rounding. Clipped at 0 (no correction for a negative correlation, which only lowers the
    variance of a sum) and 0.95; 0 without neighbours.
    """
    x = np.asarray(x, float)
    runs = np.asarray(runs)
    same = runs[1:] == runs[:-1]
    if x.size < 2 or not same.any():
        return 0.0
    c = x - np.median(x)
    side = np.where(np.abs(c) > BLOCK_TIE_RTOL * float(np.sum(np.abs(x))), np.sign(c), 0.0)
    a = 0.5 * (1.0 + float(np.mean((side[1:] * side[:-1])[same])))
    return float(np.clip(np.sin(np.pi * (a - 0.5)), 0.0, 0.95))


def block_inflation(rho: float, runs) -> float:
    """Variance of a sum of blocks over its value for independent blocks, AR(1) with ``rho`` within runs.

    ``f = sum_runs (n + 2 sum_{k=1}^{n-1} (n - k) rho^k) / B`` for runs of ``n`` blocks, ``B`` in all
    (blocks of equal scale); ``B / f`` is the effective number of blocks. 1 at ``rho = 0``.
    """
    _, sizes = np.unique(np.asarray(runs), return_counts=True)
    if rho <= 0.0:
        return 1.0
    total = 0.0
    for n in sizes:
        k = np.arange(1, n)
        total += n + 2.0 * float(np.sum((n - k) * rho**k))
    return total / float(np.sum(sizes))


def block_gain_z(held_out_a, held_out_b, blocks, runs=None) -> float:
    """The vehicle diagnosis's block test of the held-out gain of model b over model a, as a normal score.

    Two tests of the per-block log ratios ``x_b = log(MSE_a,b / MSE_b,b)`` (:func:`block_log_ratios`),
    combined by Bonferroni: ``p = min(1, 2 min(p_t, p_flip))``, ``z = Phi^-1(1 - p)``, against
    :data:`BLOCK_Z_CRIT` (1.645, a 5 % test) with the margin rule. ``p_t`` is the t-test's
    (:func:`log_ratio_t`, ``t_(B-1)``): it has power from few blocks of even gains, but its scatter
    includes the gain's own unevenness, so an effect that shows in a few manoeuvre phases caps it
    near 2 whatever its size. ``p_flip`` is the exact sign-flip test's (:func:`sign_flip_p`): it
    holds whatever the blocks' sizes and its power grows with the number of blocks that gain, not
    with their evenness, but it cannot fall below ``2^-B``. Each covers the other's blind spot; the
    factor 2 keeps the combined test's level at 5 % (docs/vehicle-diagnosis.md, "The block test").

    Both assume independent blocks. With ``runs`` (the run of every block, blocks of a run in time
    order) neighbouring blocks of a run may be correlated: ``rho`` is estimated from the blocks
    (:func:`block_correlation`) and both halves are deflated by the AR(1) variance inflation ``f``
    (:func:`block_inflation`): ``t / sqrt(f)`` on ``B / f - 1`` degrees of freedom, and the sign-flip
    test's normal score ``Phi^-1(1 - p_flip) / sqrt(f)``. When the estimate is 0 (neighbours on the
    same side of the median no more often than chance) ``f = 1`` and the test is the independent
    one exactly; ``runs=None`` takes every block as independent. The vehicle diagnosis calls it
    without ``runs``: the correction also reads a real gain that sits in neighbouring blocks (a
    manoeuvre phase) as correlation and costs the heterogeneous benchmark set its verdict
    (docs/vehicle-diagnosis.md, "A correction, measured and not enabled"). Reported no lower than
    ``-BLOCK_Z_FLOOR`` (-5: p = 1, the candidate gains in no block); fewer than 2 blocks give 0.
    """
    return block_ratio_z(block_log_ratios(held_out_a, held_out_b, blocks), runs)


def block_ratio_z(x, runs=None) -> float:
    """:func:`block_gain_z` of given per-block log ratios ``x`` (``runs``: the run of every block)."""
    x = np.asarray(x, float).ravel()
    if x.size < 2:
        return 0.0
    f = 1.0 if runs is None else block_inflation(block_correlation(x, runs), runs)
    t = t_stat(x)
    p_flip = sign_flip_p(x)
    if f > 1.0:
        t = t / np.sqrt(f)
        df = max(x.size / f - 1.0, 1.0)
        p_flip = float(stats.norm.sf(stats.norm.isf(p_flip) / np.sqrt(f)))
    else:
        df = x.size - 1
    p_t = float(stats.t.sf(t, df)) if np.isfinite(t) else (0.0 if t > 0 else 1.0)
    p = min(1.0, 2.0 * min(p_t, p_flip))
    return float(np.clip(stats.norm.isf(max(p, 1e-300)), -BLOCK_Z_FLOOR, np.inf))


def t_stat(d) -> float:
    """One-sample t statistic of ``d`` (0 for fewer than 2 values, +-inf for zero scatter)."""
    d = np.asarray(d, float)
    if d.size < 2:
        return 0.0
    sd = float(np.std(d, ddof=1))
    mean = float(np.mean(d))
    if sd == 0:
        return np.inf if mean > 0 else (-np.inf if mean < 0 else 0.0)
    return mean / (sd / np.sqrt(d.size))


def fmt(x: float) -> str:
    """A figure for the verdict text: no decimals from 10 on, else 3 significant digits."""
    return f"{x:.0f}" if abs(x) >= 10 else f"{x:.3g}"


@dataclass(frozen=True)
class Decision:
    """One decision: ``outcome`` is ``"yes"``, ``"no"`` or ``"borderline"``."""

    name: str
    outcome: str
    statistic: float
    threshold: float
    text: str

    def to_dict(self) -> dict:
        return {"name": self.name, "outcome": self.outcome, "statistic": _finite(self.statistic),
                "threshold": _finite(self.threshold), "text": self.text}


def _finite(x):
    x = float(x)
    return float(np.clip(x, -1e300, 1e300)) if not np.isnan(x) else None


def decide(name: str, statistic: float, threshold: float, text: str, *, higher_passes: bool = True,
           margin: float = MARGIN) -> Decision:
    """``yes`` when the statistic passes the (positive) threshold beyond the band, ``no`` when it fails
    beyond it, ``borderline`` within ``[threshold / (1 + margin), threshold (1 + margin)]``."""
    s, c = float(statistic), float(threshold)
    if c / (1 + margin) < s < c * (1 + margin):
        outcome = "borderline"
    else:
        outcome = "yes" if (s > c) == higher_passes else "no"
    return Decision(name, outcome, s, c, text)


def combine(decisions) -> str:
    """All must pass: ``no`` if any clearly fails, else ``borderline`` if any is, else ``yes``."""
    outcomes = [d.outcome for d in decisions]
    return "no" if "no" in outcomes else ("borderline" if "borderline" in outcomes else "yes")


def significance(p_value, p_limit, t, t_crit, gain, min_improvement, delta_bic, block_label="block t") -> list[Decision]:
    """The four significance decisions of a candidate (module docstring of ``diagnosis``).

    ``p_value`` is ``None`` for a candidate that is not nested in the base (no F-test); ``block_label``
    names the block statistic in the text (``"block z"`` for the vehicle's :func:`block_gain_z`).
    """
    out = []
    if p_value is not None:
        lp = -np.log10(max(float(p_value), 1e-300))
        out.append(decide("f_test", lp, -np.log10(p_limit), f"F-test p = {p_value:.2g} (limit {p_limit:.2g})"))
    out.append(decide("block_t", max(float(t), 0.0), t_crit, f"{block_label} = {t:.2f} (limit {t_crit:.2f})"))
    out.append(decide("cv_gain", max(float(gain), 0.0), min_improvement,
                      f"CV error falls by {100 * gain:.1f} % (limit {100 * min_improvement:.0f} %)"))
    bic_outcome = "borderline" if abs(delta_bic) < BIC_MARGIN else ("yes" if delta_bic < 0 else "no")
    out.append(Decision("bic", bic_outcome, float(delta_bic), 0.0, f"BIC changes by {delta_bic:+.1f}"))
    return out


def reasons(decisions) -> list[str]:
    """The texts of the decisions that did not pass, each borderline one marked so."""
    return [("borderline: " if d.outcome == "borderline" else "") + d.text for d in decisions if d.outcome != "yes"]


def plausible_bounds(effect) -> dict[str, tuple[float, float]]:
    """``field -> (low, high)``: the ranges the effect declares (``plausible_bounds``, docs/tires.md,
    "Plausible ranges"); an effect that declares none is not checked."""
    return dict(getattr(effect, "plausible_bounds", None) or {})


_UNIT_SUFFIXES = (("_per_m", " per m"), ("_mps", " m/s"), ("_N", " N"), ("_m", " m"), ("_rad", " rad"))


def _quantity(field: str) -> tuple[str, str]:
    """``"edge_density_per_m"`` -> ``("edge density", " per m")``."""
    for suffix, unit in _UNIT_SUFFIXES:
        if field.endswith(suffix):
            return field[: -len(suffix)].replace("_", " "), unit
    return field.replace("_", " "), ""


#: Two-sided level of the confidence interval that judges plausibility: an effect is unphysical when
#: the fit's 95 % interval ``v +- 1.96 SE`` lies wholly outside the plausible range.
PLAUSIBLE_Z = 1.959963984540054
#: Without a standard error a value outside the range is borderline within this fraction of the edge.
PLAUSIBLE_EDGE_BAND = 0.05


def plausibility(effect_name: str, params: dict, stderr: dict, bounds: dict) -> list[Decision]:
    """One decision per declared plausible range: do the data put the fitted value outside it?

    "Unphysical" must be shown by the data, not by a point estimate: the statistic is the distance of
    the fitted value ``v`` beyond the range's nearer edge in standard errors, ``z = (lo - v) / SE`` or
    ``(v - hi) / SE`` (negative inside the range), and the value is implausible when its two-sided
    95 % confidence interval lies wholly outside the range, ``z > PLAUSIBLE_Z`` (1.96), with the margin
    rule of every decision (:func:`decide`): borderline for ``1.96 / 1.2 < z < 1.96 x 1.2``
    (1.63-2.35), plausible below (an interval that straddles the edge, or a value inside). A value
    inside the range is plausible however uncertain. Without a usable standard error (none, not
    finite, or 0) the point estimate decides: outside beyond :data:`PLAUSIBLE_EDGE_BAND` of the edge's
    value implausible, within it borderline. The burden of proof lies on "unphysical": a true effect
    at the edge of its range is refused in at most 2.5 % of files, an effect far outside (digging's
    272 edges per m where 20-80 are plausible) always.
    """
    out = []
    for field, (lo, hi) in bounds.items():
        key = f"{effect_name}.{field}"
        if key not in params:
            continue
        v = float(params[key])
        se = stderr.get(key)
        se = float(se) if se is not None else np.nan
        beyond = max(lo - v, v - hi)             # > 0 outside, < 0 inside
        edge = lo if v - lo < hi - v else hi
        label, unit = _quantity(field)
        usable = bool(np.isfinite(se) and se > 0)
        text = (f"{label} {v:.3g} +- {se:.2g}{unit} (plausible {lo:g}-{hi:g})" if usable
                else f"{label} {v:.3g}{unit} (plausible {lo:g}-{hi:g})")
        name = f"plausible:{field}"
        if beyond <= 0:        # inside: plausible (the statistic z is negative, or the value without an SE)
            out.append(Decision(name, "yes", beyond / se if usable else v, PLAUSIBLE_Z if usable else edge, text))
        elif usable:
            # the statistic is z, the distance outside in standard errors, against 1.96
            out.append(decide(name, beyond / se, PLAUSIBLE_Z, text, higher_passes=False))
        else:
            outcome = "borderline" if beyond < PLAUSIBLE_EDGE_BAND * abs(edge) else "no"
            out.append(Decision(name, outcome, v, edge, text))
    return out


def candidate_loop(candidates, fit_candidate, cross_validate, *, base_fit, base_cv, base_held, blocks, f_test,
                   alpha, min_improvement, t_crit, cv_key, rmse_key, fold_rmse, plausible_of,
                   gain_t=paired_gain_t, held_out_t=None, stderr_of=None, block_label="block t"):
    """Fit, cross-validate and test every candidate against the base.

    Parameters
    ----------
    candidates : list of Candidate
    fit_candidate : callable
        ``fit_candidate(candidate) -> (fit, context)`` or a ``str`` (the reason it is skipped).
        ``fit`` has ``params``, ``stderr``, ``n_params``, ``aic``, ``bic`` and the ``rmse_key`` attribute.
    cross_validate : callable
        ``cross_validate(candidate, fit, context) -> (cv, held_out)`` on the caller's fold plan.
    base_fit, base_cv, base_held
        The base's fit, CV error and held-out residuals on the same folds.
    blocks : ndarray
        Block id of every held-out residual (the units of the paired t-test).
    f_test : callable
        ``f_test(base_fit, fit) -> p`` of the nested F-test (called for added, not replacing, effects).
    alpha, min_improvement, t_crit : float
    cv_key, rmse_key : str
        Row keys of the CV error and the in-sample error (``"cv_rmse_N"``/``"rmse_N"`` on a rig).
    fold_rmse : callable
        ``fold_rmse(held) -> list`` per fold.
    plausible_of : callable
        ``plausible_of(candidate) -> {field: (low, high)}``.
    gain_t : callable
        ``gain_t(held_base, held_candidate, blocks) -> t`` of the held-out gain over ``blocks``
        against ``t_crit`` when ``held_out_t`` is not given (:func:`log_ratio_t` for vehicle runs).
    held_out_t : callable, optional
        ``held_out_t(base_held, held) -> (t, t_crit)``: the held-out test of a candidate with its own
        critical value (the rig diagnosis's held-out score test, blocks from the residual's
        correlation length); it replaces ``gain_t`` and ``t_crit``.
    stderr_of : callable, optional
        ``stderr_of(fit) -> {name: SE}``, the standard errors that judge plausibility (the rig's, corrected
        for correlated noise: :func:`vehsim.analysis.diagnosis.correlated_stderr`); default ``fit.stderr``.
    block_label : str
        The block statistic's name in the texts (``"block z"`` for :func:`block_gain_z`).

    Returns
    -------
    rows : list of dict
    fits : dict
        Candidate name -> fit.
    skipped : list of dict
    """
    rows, fits, skipped = [], {}, []
    m = max(len(candidates), 1)
    for order, cand in enumerate(candidates):
        outcome = fit_candidate(cand)
        if isinstance(outcome, str):
            skipped.append({"effect": cand.name, "reason": outcome})
            continue
        fit, context = outcome
        cv, held = cross_validate(cand, fit, context)
        fits[cand.name] = fit
        p_value = f_test(base_fit, fit) if cand.replaces is None else None
        if held_out_t is None:
            t, crit = gain_t(base_held, held, blocks), t_crit
        else:
            t, crit = held_out_t(base_held, held)
        gain = 1.0 - cv / base_cv if base_cv > 0 else 0.0
        tests = significance(p_value, alpha / m, t, crit, gain, min_improvement, fit.bic - base_fit.bic, block_label)
        sig = combine(tests)
        own = lambda d: {k: v for k, v in d.items() if k.startswith(cand.name + ".")}  # noqa: E731
        se = stderr_of(fit) if stderr_of is not None else fit.stderr
        plaus = plausibility(cand.name, fit.params, se, plausible_of(cand))
        rows.append({
            "effect": cand.name, "replaces": cand.replaces, "model": getattr(fit, "model", cand.name),
            "source": cand.source, "description": cand.description,
            rmse_key: float(getattr(fit, rmse_key)), cv_key: float(cv),
            "params": own(fit.params), "stderr": own(fit.stderr), "plausibility_stderr": own(se),
            "base_params": {k: v for k, v in fit.params.items() if not k.startswith(cand.name + ".")},
            "n_params": fit.n_params, "aic": fit.aic, "bic": fit.bic, "delta_bic": fit.bic - base_fit.bic,
            "f_test_p": p_value, "cv_block_t": float(np.clip(t, -1e9, 1e9)), "cv_block_t_limit": float(crit),
            "cv_fold_" + rmse_key: fold_rmse(held),
            "cv_improvement": gain, "significance": sig, "significant": sig == "yes",
            "not_significant_because": reasons(tests), "plausibility": combine(plaus) if plaus else "yes",
            "plausible_ranges": [d.to_dict() for d in plaus], "_held": held, "_order": order,
            "_decisions": tests + plaus,
        })
    return rows, fits, skipped


def rank_with_ties(rows, cv_key: str) -> list[list[dict]]:
    """Sort rows by CV error; rows within :data:`TIE_RTOL` of a group's first are one tie group,
    ordered by the tie rule (fewer fitted parameters, then the candidate list's order)."""
    rows.sort(key=lambda r: r[cv_key])
    groups: list[list[dict]] = []
    for r in rows:
        if groups and r[cv_key] <= groups[-1][0][cv_key] * (1 + TIE_RTOL):
            groups[-1].append(r)
        else:
            groups.append([r])
    for g in groups:
        g.sort(key=lambda r: (r["n_params"], r["_order"]))
    rows[:] = [r for g in groups for r in g]
    return groups


@dataclass
class Judgement:
    """What :func:`judge` decided; fields go into the diagnosis reports."""

    missing_effect: str | None
    best: dict | None
    tied_with: list
    ambiguous_with: list
    separation: list
    nothing_missing: bool
    borderline: list
    verdict: str
    decisions: list


def judge(rows, *, base_cv, floor, cv_key, unit, data_word, t_crit, min_improvement, structure, structure_after,
          separate, settle_more, within_factor=EXPLAIN_FACTOR, base_label="the base model",
          fits_text="matches the data", block_label="block t") -> Judgement:
    """Rank the candidate rows (ties explicit) and make the verdict's decisions with their margins.

    Parameters
    ----------
    rows : list of dict
        From :func:`candidate_loop` (``_held`` still attached; removed here).
    base_cv, floor : float
        The base's CV error and the noise floor (one figure, docs/diagnosis.md).
    cv_key, unit, data_word : str
        ``"cv_rmse_N"``, ``" N"``, ``"the data"`` on a rig; ``"cv_rmse"``, ``" x sensor noise"``,
        ``"the runs"`` for vehicle tests.
    t_crit, min_improvement : float
        The separation rule of look-alikes (as significance).
    structure : dict or None
        The base residual's structure (:func:`vehsim.analysis.residuals.residual_structure`), with
        ``structured_outcome``; ``None`` where none is computed.
    structure_after : callable
        ``structure_after(row) -> dict or None``, the structure left by a candidate.
    separate : callable
        ``separate(best_row, other_row) -> (block_t, signatures, suggestion)``, or with a fourth
        item, the critical value of that block t (otherwise ``t_crit``).
    settle_more : str
        The measurement that settles a borderline statistic ("repeat the sweeps", "repeat the runs").
    block_label : str
        The block statistic's name in the texts (``"block z"`` for :func:`block_gain_z`).
    """
    groups = rank_with_ties(rows, cv_key)
    decisions: list[dict] = []
    borderline: list[dict] = []

    def note(effect, d: Decision, settle: str):
        entry = {"effect": effect, **d.to_dict()}
        decisions.append(entry)
        if d.outcome == "borderline":
            borderline.append({**entry, "settle": settle})

    def ratio_text(cv):
        return f"CV {fmt(cv)}{unit} vs floor {fmt(floor)}{unit}"

    for r in rows:
        ratio = r[cv_key] / floor if floor > 0 else np.inf
        # the statistic is the excess over the floor, CV / floor - 1, against within_factor - 1
        r["_explains"] = decide("explains", ratio - 1.0, within_factor - 1.0,
                                f"{ratio_text(r[cv_key])} (limit {within_factor:g} x floor)", higher_passes=False)
        r["cv_over_floor"] = float(ratio)
        r["explanation"] = r["_explains"].outcome if r["significance"] != "no" else "no"
        r["explains"] = bool(r["significance"] == "yes" and r["explanation"] == "yes" and r["plausibility"] == "yes")
        excess = base_cv**2 - floor**2
        r["explained_fraction"] = float(1.0 - (r[cv_key] ** 2 - floor**2) / excess) if excess > 0 else 0.0

    significant = [r for r in rows if r["significance"] != "no"]
    # an explanation outside the plausible ranges is refused: the best plausible candidate that explains
    # leads, and an implausible one is neither named nor a look-alike of it (it is listed as refused); when
    # no plausible candidate explains, the best significant one leads as before ("no effect named: ...")
    plausible_rows = [r for r in significant if r["plausibility"] != "no" and r["explanation"] != "no"]
    top = plausible_rows[0] if plausible_rows else (significant[0] if significant else None)
    refused = [r for r in significant if plausible_rows and r is not top and r["plausibility"] == "no"]
    refused_ids = {id(r) for r in refused}
    for r in significant:         # the decisions that shape the verdict, borderline ones reported
        shown = r["_decisions"] + [r["_explains"]] if r is top else (
            r["_decisions"] if r["significance"] == "borderline" else [])
        for d in shown:
            if r is not top and d.name.startswith("plausible:"):
                continue
            note(r["effect"], d, f"check it against the tire ({d.text})" if d.name.startswith("plausible:") else
                 (f"{settle_more} to measure the noise floor directly, or add the effect that explains the rest"
                  if d.name == "explains" else settle_more))
    tied = []
    if top is not None:
        group = next(g for g in groups if top in g)
        tied = [r["effect"] for r in group if r is not top and r["significance"] != "no" and id(r) not in refused_ids]
    ambiguous, separation = [], []
    if top is not None:
        for r in [r for r in significant if r is not top and id(r) not in refused_ids]:
            t, sigs, suggestion, *own_crit = separate(top, r)
            crit = float(own_crit[0]) if own_crit else t_crit
            rel = r[cv_key] / top[cv_key] - 1.0
            parts = [decide("separable_t", max(t, 0.0), crit, f"{block_label} = {t:.2f} (limit {crit:.2f})"),
                     decide("separable_gain", max(rel, 0.0), min_improvement,
                            f"CV error {100 * rel:.1f} % higher (limit {100 * min_improvement:.0f} %)")]
            if r["effect"] in tied:
                parts = [Decision("tie", "no", 0.0, TIE_RTOL, f"tied: CV {fmt(r[cv_key])}{unit} each")]
            outcome = combine(parts)
            entry = {"effects": [top["effect"], r["effect"]], "separable": outcome == "yes", "outcome": outcome,
                     cv_key: [top[cv_key], r[cv_key]], "block_t": float(np.clip(t, -1e9, 1e9)),
                     "signatures": sigs, "tied": r["effect"] in tied}
            if outcome != "yes":
                entry["suggestion"] = suggestion
            if outcome == "no":
                ambiguous.append(r["effect"])
            for d in parts:
                if d.outcome == "borderline":
                    note(f"{top['effect']} vs {r['effect']}", d, suggestion)
            separation.append(entry)
    for r in rows:
        for k in ("_held", "_order", "_decisions", "_explains"):
            r.pop(k, None)

    within = decide("within_noise", (base_cv / floor if floor > 0 else np.inf) - 1.0, within_factor - 1.0,
                    f"base {ratio_text(base_cv)} (limit {within_factor:g} x floor)", higher_passes=False)
    s_out = structure.get("structured_outcome", "yes" if structure["structured"] else "no") if structure else "no"
    missing, nothing_missing, lead = None, False, ""
    if top is not None:
        what = (f"{top['effect']} in place of {top['replaces']} ({top['model']})" if top["replaces"]
                else top["effect"])
        test = f"F-test p = {top['f_test_p']:.2g}, " if top["f_test_p"] is not None else "not nested, no F-test; "
        figures = (f"CV RMSE {fmt(base_cv)}{unit} -> {fmt(top[cv_key])}{unit}, {test}{block_label} = "
                   f"{top['cv_block_t']:.1f}; noise floor {fmt(floor)}{unit}")
        implausible = [d["text"] for d in top["plausible_ranges"] if d["outcome"] == "no"]
        unsure_p = [d["text"] for d in top["plausible_ranges"] if d["outcome"] == "borderline"]
        if implausible:
            how = "explains" if top["explanation"] == "yes" else "partly explains"
            lead = (f"no effect named: {top['effect']} {how} only with " + ", ".join(implausible)
                    + f" ({figures})")
        elif top["explanation"] == "no":
            lead = (f"partly explains, a residual remains ({ratio_text(top[cv_key])}): {what} improves the error "
                    f"significantly ({figures}) but does not bring it to the noise floor; no effect named")
        elif top["significance"] == "borderline" or top["explanation"] == "borderline" or unsure_p:
            why = [b["text"] for b in borderline if b["effect"] == top["effect"]]
            lead = (f"borderline: {what} may be the missing effect ({figures}); inside the margin: "
                    + "; ".join(why) + f"; {settle_more} to settle it")
        else:
            missing = top["effect"]
            lead = f"missing effect: {what} ({figures})"
            if tied:
                lead += (f"; tied with {', '.join(tied)} (the same CV error, {fmt(top[cv_key])}{unit}): named by the "
                         "tie rule, fewest parameters, then the candidate order")
        rest = [e for e in ambiguous if e not in tied]
        if rest or tied:
            lead += (f"; {data_word} cannot tell it from " + ", ".join(tied + rest) + ": "
                     + "; ".join(dict.fromkeys(e["suggestion"] for e in separation if e["outcome"] == "no")))
        loose = [e for e in separation if e["outcome"] == "borderline"]
        if loose:
            lead += "; borderline look-alike " + ", ".join(
                f"{e['effects'][1]} ({block_label} = {e['block_t']:.2f})" for e in loose) + ": " + "; ".join(
                dict.fromkeys(e["suggestion"] for e in loose))
        if refused:
            lead += "; refused as unphysical: " + ", ".join(
                f"{r['effect']} (" + ", ".join(d["text"] for d in r["plausible_ranges"] if d["outcome"] == "no")
                + f", CV {fmt(r[cv_key])}{unit})" for r in refused)
        after = structure_after(top)
        if missing and after and after.get("structured"):
            lead += f"; a structured residual remains: {after['summary']}"
    else:
        if structure is not None and s_out == "borderline":
            for v in structure.get("borderline", []):
                borderline.append({"effect": None, "name": "structured", "outcome": "borderline",
                                   "statistic": v["share"], "threshold": v["min_share"], "text": v["text"],
                                   "settle": f"{settle_more} (more samples along {v['variable']})"})
        note(None, within, f"{settle_more} to measure the noise floor directly")
        if s_out == "yes":
            lead = ("no candidate explains the residual (none improves the out-of-sample error significantly); "
                    f"the residual is structured: {structure['summary']}")
        elif within.outcome == "yes" and s_out == "no":
            nothing_missing = True
            lead = (f"nothing missing: {base_label} {fits_text} within noise (CV RMSE {fmt(base_cv)}{unit}, "
                    f"noise floor {fmt(floor)}{unit}) and no candidate improves it significantly")
        elif within.outcome == "borderline" or s_out == "borderline":
            lead = ("borderline: nothing missing unless the small excess is real; inside the margin: "
                    + "; ".join(b["text"] for b in borderline if b["effect"] is None)
                    + f"; {settle_more} to settle it")
        else:
            lead = (f"no candidate explains the residual, yet the error (CV RMSE {fmt(base_cv)}{unit}) is well "
                    f"above the noise floor ({fmt(floor)}{unit}) although no structure stands out; try your own "
                    "effect (--effect FILE.py:NAME) or check the measurement")
    return Judgement(missing_effect=missing, best=top, tied_with=tied, ambiguous_with=ambiguous,
                     separation=separation, nothing_missing=nothing_missing, borderline=borderline,
                     verdict=lead, decisions=decisions)
