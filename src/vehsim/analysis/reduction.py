"""Large measurement files: fit on a stratified subsample, judge the fit on every row.

A day of a tire rig at 100 Hz is more than 10^6 rows. Every least-squares step evaluates the model
on all fitted samples (and once more per parameter for the finite-difference Jacobian), and the
diagnosis refits 7 models x (1 + 5 folds), so the optimisation itself is what does not scale. The
reduction used by :func:`~vehsim.analysis.fit.fit_model`, :func:`~vehsim.analysis.diagnosis.diagnose`
and :func:`~vehsim.analysis.ladder.ladder` above ``max_samples`` rows (default
:data:`DEFAULT_MAX_FIT_SAMPLES`; ``0`` or ``None`` = all rows):

* **fit and cross-validation folds' fits** on a stratified subsample (:func:`plan_reduction`):
  every sweep keeps its share of the rows (at least ``min_per_sweep``), taken at evenly spaced
  ranks of the sweep's slip (slip ratio in longitudinal tests, slip angle in lateral ones), so the
  subsample covers each sweep's slip range with the data's own density;
* **on all rows**, with the fitted parameters (one vectorised prediction, < 1 s for 10^6 rows):
  the RMSE, the held-out residuals of the cross-validation (each fold's model predicts every row of
  its held-out sweeps), the noise floor (successive differences need neighbouring samples) and the
  residual structure;
* **on the fit samples**, consistently with the fit: standard errors, the F-test and AIC/BIC
  (``n`` = fit samples, RSS of the fitted parameters on them). 10^6 neighbouring samples are not
  10^6 independent ones; the thinned subsample is closer to independent, so the tests do not call a
  tiny effect significant because of the file's length. For the same reason the block t-test of
  the held-out gains uses blocks of :func:`block_length` samples: as many blocks as the fit
  samples would give with the usual 10 samples per block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .noise import noise_floor

__all__ = ["DEFAULT_MAX_FIT_SAMPLES", "Reduction", "plan_reduction", "reduced_problem", "block_length",
           "robust_scale", "check_max_samples"]

#: Rows above which fits use a stratified subsample of this many samples (see module docstring):
#: 20,000 samples fit in about a second; the diagnosis of 10^6 rows agrees with the full-data one
#: (docs/performance.md, "Large measurement files").
DEFAULT_MAX_FIT_SAMPLES = 20_000
METHOD = "stratified subsample"


@dataclass(frozen=True)
class Reduction:
    """Which rows the fits use: ``rows`` (sorted indices into the data) out of ``n_rows``."""

    rows: np.ndarray
    n_rows: int
    method: str = METHOD

    @property
    def fit_samples(self) -> int:
        return int(self.rows.size)

    def to_dict(self) -> dict:
        return {"method": self.method, "fit_samples": self.fit_samples, "rows": int(self.n_rows),
                "fitted_on": "fit samples (every sweep, spread along its slip)",
                "evaluated_on": "all rows (RMSE, CV residuals, noise floor, residual structure)"}

    def __str__(self) -> str:
        return (f"reduction: {self.method}, fitted on {self.fit_samples} of {self.n_rows} rows (every sweep, "
                f"spread along slip); RMSE, CV RMSE, noise floor and residual structure on all rows")


def check_max_samples(max_samples) -> int:
    """``max_samples`` as an int >= 0 (0 = no reduction), or a ValueError saying what to pass."""
    if max_samples is None:
        return 0
    if isinstance(max_samples, bool) or not float(max_samples).is_integer() or max_samples < 0:
        raise ValueError(f"max_samples must be a whole number >= 0 (0 = fit on all rows), got {max_samples!r}")
    return int(max_samples)


def plan_reduction(data, max_samples=DEFAULT_MAX_FIT_SAMPLES, *, min_per_sweep: int = 20) -> Reduction | None:
    """Stratified subsample of at most about ``max_samples`` rows, or ``None`` if the data are smaller.

    Each sweep ``g`` of ``n_g`` rows keeps ``k_g = clip(round(n_g max_samples / n), min_per_sweep, n_g)``
    samples at the ranks ``floor((j + 1/2) n_g / k_g)`` of its slip values, ``j = 0 ... k_g - 1``.
    With many short sweeps the total can exceed ``max_samples`` (every sweep is kept).
    """
    max_samples = check_max_samples(max_samples)
    n = len(data)
    if max_samples == 0 or n <= max_samples:
        return None
    sweeps = data.sweep_ids()
    slip = np.where(data.longitudinal, data["slip_ratio"], data["slip_angle_deg"])
    order = np.lexsort((slip, sweeps))                    # by sweep, then by slip
    _, counts = np.unique(sweeps, return_counts=True)
    k = np.clip(np.round(counts * (max_samples / n)).astype(int), np.minimum(min_per_sweep, counts), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    group = np.repeat(np.arange(counts.size), k)
    j = np.arange(group.size) - np.repeat(np.cumsum(k) - k, k)
    rank = np.floor((j + 0.5) * counts[group] / k[group]).astype(int)
    rows = np.sort(order[first[group] + rank])
    return Reduction(rows, n)


def reduced_problem(problem, reduction: Reduction | None):
    """The :class:`~vehsim.analysis.fit.FitProblem` of the fit samples (``problem`` itself if not reduced)."""
    if reduction is None:
        return problem
    return type(problem)(problem.data.subset(reduction.rows), problem.builder, problem.fixed)


def block_length(n_rows: int, reduction: Reduction | None, length: int = 10) -> int:
    """Samples per block of the paired t-test: ``length``, scaled up by the thinning of the fit."""
    if reduction is None:
        return length
    return max(length, int(round(length * n_rows / max(reduction.fit_samples, 1))))


def robust_scale(data) -> float:
    """``f_scale`` of the robust losses from all rows: twice the noise floor of the measured force."""
    return max(2.0 * noise_floor(data.measured_force, data.sweep_ids()), 1e-3)
