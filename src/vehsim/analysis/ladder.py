"""Add effects one at a time and watch the error fall: the thesis's single -> double -> multi story.

:func:`ladder` starts from a base model fitted to the data and adds effects in the given order
(``add=["snow_snow", "snow_braking", ...]``) or greedily, best cross-validated error first. At
every step all parameters are refitted jointly (warm start from the previous step) and the step is
cross-validated on sweep-respecting folds. A step is judged by the shared decisions of
:mod:`vehsim.analysis.verdict` (:func:`~vehsim.analysis.verdict.significance`: F-test, held-out
gain beyond its block scatter, relative CV gain, BIC, each with its margin): ``significance`` is
``"yes"``, ``"no"`` or ``"borderline"`` (a statistic within 20 % of its threshold), and
``significant`` is ``significance == "yes"``. The block statistic is the scale-free
:func:`~vehsim.analysis.verdict.log_ratio_t` (per-block log ratio of the held-out mean squared
errors), not the raw squared-error gain (:func:`~vehsim.analysis.verdict.paired_gain_t`): a ladder step is a
large gain whose squared-error gain is concentrated in the few blocks where the previous step
fails most (high slip, high load), so the raw gain's block scatter put true steps inside the
margin (digging on the tests' multi set: raw t = 1.95 against 1.70, borderline band up to 2.04;
log ratio t = 4.27); docs/diagnosis.md, "The ladder". The greedy ladder takes clear steps and
stops at the first best step that is not clear; a borderline one is shown, marked, and named in
``stopped`` with the figure inside the margin.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from ..measurements.schema import TireMeasurements
from ..options import check_count, name_list
from ..plots import save_figure
from .blas_threads import on_one_blas_thread
from .candidates import add_candidates, applicable_candidates, check_candidate_fits_base, get_candidates, model_builder
from .diagnosis import cross_validate, evaluate_model, nested_f_test, sample_blocks, sweep_folds
from .fit import FitProblem, _as_candidates, fit_model
from .residuals import rig_noise_floor
from .reduction import DEFAULT_MAX_FIT_SAMPLES, block_length, plan_reduction, reduced_problem, robust_scale
from .verdict import combine, log_ratio_t, reasons, significance

__all__ = ["ladder", "Ladder", "plot_ladder"]


@dataclass
class Ladder:
    """Steps of :func:`ladder`: ``steps[0]`` is the base, then one effect added per step."""

    base: str
    steps: list
    order: str
    stopped: str | None
    noise_floor_N: float
    n_folds: int
    seconds: float
    reduction: dict | None = field(default=None)

    def to_dict(self) -> dict:
        return {"base": self.base, "order": self.order, "steps": self.steps, "stopped": self.stopped,
                "noise_floor_N": self.noise_floor_N, "folds": self.n_folds, "reduction": self.reduction,
                "seconds": self.seconds}

    def table(self) -> str:
        """The ladder as a text table."""
        lines = [f"{'step':<32} {'params':>6} {'RMSE [N]':>9} {'CV RMSE [N]':>12} {'BIC':>10}  significant"]
        for s in self.steps:
            sig = "-" if s["significant"] is None else s["significance"]
            label = s["model"] if s["added"] is None else _step_label(s)
            lines.append(f"{label:<32} {s['n_params']:>6d} {s['rmse_N']:>9.1f} {s['cv_rmse_N']:>12.1f} "
                         f"{s['bic']:>10.1f}  {sig}")
        lines.append(f"noise floor {self.noise_floor_N:.1f} N")
        if self.stopped:
            lines.append(f"stopped: {self.stopped}")
        return "\n".join(lines)


def _step_label(step) -> str:
    """``+ snow_braking`` for an added effect, ``~ rubber_snow->speed_friction`` for a replacing one."""
    return f"~ {step['replaces']}->{step['added']}" if step.get("replaces") else f"+ {step['added']}"


def _step(fit, cv, held, name, previous, blocks, alpha, min_improvement, t_crit, replaces=None):
    row = {"model": name, "added": None, "replaces": replaces, "n_params": fit.n_params, "rmse_N": fit.rmse_N,
           "cv_rmse_N": cv, "bic": fit.bic, "aic": fit.aic, "params": fit.params, "stderr": fit.stderr,
           "significant": None}
    if previous is not None:
        prev_fit, prev_cv, prev_held = previous
        # a replacing effect is not nested in the previous step: judged by CV and BIC alone
        p = nested_f_test(prev_fit, fit) if replaces is None else None
        t = log_ratio_t(prev_held, held, blocks)
        gain = 1.0 - cv / prev_cv if prev_cv > 0 else 0.0
        tests = significance(p, alpha, t, t_crit, gain, min_improvement, fit.bic - prev_fit.bic)
        outcome = combine(tests)
        row.update({"f_test_p": p, "cv_block_t": float(np.clip(t, -1e9, 1e9)), "cv_improvement": gain,
                    "significance": outcome, "significant": outcome == "yes",
                    "not_significant_because": reasons(tests)})
    return row


@on_one_blas_thread
def ladder(data: TireMeasurements, base="single", add=None, effects=(), *, folds: int = 5, starts: int = 3,
           loss: str = "linear", seed: int = 0, alpha: float = 0.01, min_improvement: float = 0.02,
           max_samples: int | None = DEFAULT_MAX_FIT_SAMPLES, progress: bool = False) -> Ladder:
    """Error after adding each effect in turn.

    Parameters
    ----------
    data : TireMeasurements
    base : str or TireModel
        Starting model, e.g. ``"single"``.
    add : sequence, optional
        Effects to add in this order: built-in names, ``"FILE.py:NAME"`` specs or Candidates.
        ``None``: greedy, best CV first, over the built-in candidates and ``effects``.
    effects : sequence
        User effects offered to the greedy ladder (ignored when ``add`` is given).
    folds, starts, loss, seed, alpha, min_improvement, max_samples, progress
        As in :func:`vehsim.analysis.diagnosis.diagnose`.

    Returns
    -------
    Ladder
    """
    t0 = time.perf_counter()
    from tqdm import tqdm  # lazy: tqdm only for a progress bar
    starts, folds = check_count("starts", starts), check_count("folds", folds, 2)
    reduction = plan_reduction(data, max_samples)
    f_scale = robust_scale(data) if reduction is not None and loss != "linear" else None
    base_builder = model_builder(base)
    fold, _ = sweep_folds(data, folds, seed)
    K = int(fold.max()) + 1
    blocks = sample_blocks(data, block_length(len(data), reduction))
    t_crit = float(stats.t.ppf(0.95, max(int(blocks.max()), 1)))
    bar = tqdm(total=1 + K, desc="ladder", unit="fit", file=sys.stderr, disable=not progress, leave=False)
    problem = FitProblem(data, base_builder)
    fit = fit_model(data, None, starts=starts, loss=loss, seed=seed, problem=problem, reduction=reduction,
                    f_scale=f_scale, max_samples=None)
    bar.update()
    cv, held = cross_validate(data, base_builder, fold, fit.params | fit.fixed, list(fit.params), loss=loss,
                              f_scale=f_scale, reduction=reduction, progress=bar.update)
    steps = [_step(fit, cv, held, problem.model_name, None, blocks, alpha, min_improvement, t_crit)]
    floors = [rig_noise_floor(data, fit.residual)]      # one floor: the base fit's, as diagnose
    present = problem.groups[0][1].effect_names
    greedy = add is None
    if greedy:
        pool, _ = applicable_candidates(get_candidates(None, effects), present, problem.model_name)
    else:
        specs = list(name_list("add", add, "snow_snow,FILE.py:NAME"))
        pool = [_as_candidates([a])[0] for a in specs if not (isinstance(a, str) and not a)]
        effects_so_far = tuple(present)
        for c in pool:     # in the given order: a later step may replace an effect an earlier one added
            reason = check_candidate_fits_base(c, effects_so_far, problem.model_name)
            if reason:
                raise ValueError(f"cannot add {c.label!r}: {reason}")
            effects_so_far = (tuple(c.name if e == c.replaces else e for e in effects_so_far) if c.replaces
                              else effects_so_far + (c.name,))
    added = []
    current = (fit, cv, held)
    stopped = None
    while pool:
        trials = []
        bar.total += len(pool if greedy else pool[:1]) * (1 + K)
        bar.refresh()
        for cand in (pool if greedy else pool[:1]):
            builder = add_candidates(base_builder, added + [cand])
            p = FitProblem(data, builder)
            own = [k for k in p.table if k.startswith(cand.name + ".")]
            seen, _ = reduced_problem(p, reduction).identifiable(own, current[0].params | current[0].fixed)
            if own and not seen:
                bar.update(1 + K)
                if not greedy:
                    raise ValueError(f"effect {cand.name!r} has no effect on these data (e.g. a lateral effect "
                                     "without lateral tests); leave it out of --add")
                continue
            f, c, h = evaluate_model(p, current[0].params | current[0].fixed, seen, fold, starts=starts,
                                     loss=loss, seed=seed + 1, reduction=reduction, progress=bar.update)
            trials.append((c, cand, f, h, p))
        if not trials:
            stopped = "no remaining effect acts on these data"
            break
        c, cand, f, h, p = min(trials, key=lambda t: t[0])
        row = _step(f, c, h, p.model_name, current, blocks, alpha, min_improvement, t_crit, cand.replaces)
        row["added"] = cand.name
        if greedy and not row["significant"]:
            if row["significance"] == "borderline":
                steps.append(row)
                stopped = (f"borderline step: {cand.name} (CV RMSE {current[1]:.1f} -> {c:.1f} N; inside the margin: "
                           + "; ".join(row["not_significant_because"]) + "); repeat the sweeps to settle it")
            else:
                stopped = (f"no remaining effect makes a significant step (best: {cand.name}, CV RMSE "
                           f"{current[1]:.1f} -> {c:.1f} N)")
            break
        steps.append(row)
        added.append(cand)
        now = p.groups[0][1].effect_names
        pool = [x for x in pool if x.name != cand.name and check_candidate_fits_base(x, now, p.model_name) is None]
        current = (f, c, h)
    bar.close()
    return Ladder(problem.model_name, steps, "greedy" if greedy else "given", stopped, float(floors[0]),
                  int(fold.max()) + 1, time.perf_counter() - t0,
                  reduction=reduction.to_dict() if reduction is not None else None)


def plot_ladder(result: Ladder, path, title: str | None = None):
    """Training and cross-validated RMSE after each step, with the noise floor; written atomically."""
    import matplotlib  # lazy: matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting
    steps = result.steps
    x = np.arange(len(steps))
    labels = [steps[0]["model"]] + [_step_label(s) for s in steps[1:]]
    fig, ax = plt.subplots(figsize=(1.6 * len(steps) + 4, 4.5))
    ax.plot(x, [s["rmse_N"] for s in steps], "o-", label="RMSE (fit to all data)")
    ax.plot(x, [s["cv_rmse_N"] for s in steps], "s--", label=f"CV RMSE ({result.n_folds} sweep folds)")
    ax.axhline(result.noise_floor_N, color="grey", lw=1, ls=":", label=f"noise floor {result.noise_floor_N:.0f} N")
    for xi, s in zip(x[1:], steps[1:]):
        if s["significant"] is False:
            ax.annotate("n.s.", (xi, s["cv_rmse_N"]), textcoords="offset points", xytext=(0, 8), ha="center")
    ax.set_xticks(x, labels, rotation=20, ha="right")
    ax.set_ylabel("force error [N]")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title or f"error ladder from {result.base}")
    fig.tight_layout()
    save_figure(fig, path, dpi=110, close=True)
    return path
