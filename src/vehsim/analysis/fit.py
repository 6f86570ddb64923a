"""Fit a tire model's parameters to rig measurements: bounded least squares, several starts.

The compared quantity is ``Fx_N`` in longitudinal tests and ``Fy_N`` in lateral tests
(:attr:`~vehsim.measurements.TireMeasurements.measured_force`). One parameter set is shared by all
samples; the model is built per condition (tire, snow, depth), because the snow effects depend on
the snow, and evaluated once per condition on all its samples (vectorised).

Parameters are the model's ``fit_parameters()`` (``"effect.field"``, with physical bounds). The
optimiser (:func:`scipy.optimize.least_squares`, ``method="trf"``) works on the parameters mapped
to [0, 1] within their bounds, so that a friction coefficient and a bulldozing scale of 200 are
equally well conditioned. Parameters the data cannot see (no change of any prediction when moved
across half their range, e.g. ``stiffness_y_per_load`` without lateral tests) are held at their
values and reported as not identified. Standard errors come from the Jacobian at the optimum,
``cov = (J^T J)^-1 s^2`` with ``s^2 = RSS / (n - p)`` (Gauss-Newton; approximate for robust
losses and for the correlated noise of a rig).
"""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from ..measurements.schema import TireMeasurements
from ..options import check_count, check_data
from ..tires.kinematics import wheel_kinematics
from .blas_threads import on_one_blas_thread, single_blas_thread
from .candidates import Candidate, Condition, add_candidates, get_candidates, model_builder
from .identifiability import LabelOrder, gauss_newton, identifiability_report
from .noise import noise_floor
from .reduction import DEFAULT_MAX_FIT_SAMPLES, plan_reduction, reduced_problem, robust_scale

__all__ = ["FitProblem", "FitResult", "fit_model", "noise_floor", "check_parameter_values",
           "held_without_bounds", "LOSSES"]

#: Above this many samples the trust-region subproblem is solved with "lsmr" instead of an exact
#: SVD of the n x p Jacobian: with a multi-threaded BLAS on busy cores that SVD costs 10-50x the
#: model evaluation (measured with benchmarks/diagnosis.py); below it "exact" needs fewer steps.
EXACT_TR_MAX_SAMPLES = 1000
#: Convergence of every fit: the best start is polished until an iteration lowers the cost by less
#: than this fraction (``ftol``; ``xtol`` and ``gtol`` are set far tighter so that the cost decides).
#: :data:`MAX_NFEV_PER_PARAM` is a safety net only; a fit stopped by it is reported as not converged.
COST_RTOL = 1e-10
MAX_NFEV_PER_PARAM = 1000
#: ``least_squares`` losses a fit accepts (``loss=``); all but ``linear`` are robust to outliers
LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")


def check_parameter_values(table, values, source: str = "parameter values") -> None:
    """Raise if ``values`` names a parameter the model lacks or lies outside its bounds.

    Parameters
    ----------
    table : mapping
        ``"effect.field" -> (value, (low, high))`` (a :class:`FitProblem`'s ``table``, or
        :meth:`vehsim.tires.TireModel.fit_parameters`).
    values : mapping
        ``"effect.field" -> value`` given by the user (e.g. ``--params``).
    source : str
        Where the values came from, for the message.

    Raises
    ------
    KeyError
        Naming an unknown parameter with the nearest parameter name and the list of known ones.
    ValueError
        Naming a value outside its physical bounds and the bounds.
    """
    for key, value in values.items():
        if key not in table:
            close = difflib.get_close_matches(key, list(table), n=1, cutoff=0.5)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise KeyError(f"{source}: unknown parameter {key!r}{hint}; the model's parameters are "
                           f"{', '.join(sorted(table))}")
        low, high = table[key][1]
        if not (np.isfinite(value) and low - 1e-9 * (high - low) <= value <= high + 1e-9 * (high - low)):
            raise ValueError(f"{source}: {key} = {value!r} is outside its bounds [{low:g}, {high:g}]")


def held_without_bounds(model) -> dict[str, float]:
    """Numeric parameters of ``model``'s effects that declare no ``fit_bounds`` at all.

    Such an effect (typically a user's own) is evaluated as given and never fitted; its
    parameters are reported as held so that nothing is held silently. Keys ``"effect.field"``.
    """
    out = {}
    for effect in model.effects:
        if getattr(effect, "fit_bounds", None):
            continue
        if isinstance(getattr(effect, "params", None), dict):        # FunctionEffect
            fields = dict(effect.params)
        elif dataclasses.is_dataclass(effect):
            fields = {f.name: getattr(effect, f.name) for f in dataclasses.fields(effect)}
        else:
            fields = {k: v for k, v in vars(effect).items() if not k.startswith("_")} if hasattr(effect, "__dict__") else {}
        for k, v in fields.items():
            if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
                out[f"{effect.name}.{k}"] = float(v)
    return out


class FitProblem:
    """Predicted compared force of a model over a data set, as a function of named parameters.

    Parameters
    ----------
    data : TireMeasurements
    builder : callable
        ``condition -> TireModel`` (see :func:`vehsim.analysis.candidates.model_builder`).
    fixed : mapping, optional
        Parameter values applied before fitting and held.
    """

    def __init__(self, data: TireMeasurements, builder, fixed=None):
        self.data = data
        self.y = data.measured_force
        self.groups = []
        #: parameters of effects that declare no fit_bounds, held as given ("effect.field" -> value)
        self.held_no_bounds: dict[str, float] = {}
        table: dict[str, tuple[float, tuple[float, float]]] = {}
        fixed = dict(fixed or {})
        for (tire, snow, depth), rows in data.conditions():
            model = builder(Condition(tire, snow, float(depth)))
            own = {k: v for k, v in fixed.items() if k in model.fit_parameters()}
            if own:
                model = model.with_parameters(own)
            kin = wheel_kinematics(data["slip_ratio"][rows], data.slip_angle[rows], data["Fz_N"][rows],
                                   data["vx_mps"][rows])
            params = model.fit_parameters()
            self.groups.append((rows, model, kin, data.longitudinal[rows], set(params)))
            for k, v in params.items():
                table.setdefault(k, v)
            for k, v in held_without_bounds(model).items():
                self.held_no_bounds.setdefault(k, v)
        check_parameter_values(table, fixed, "held values (--params with --fixed-base, fixed)")
        self.fixed = fixed
        self.builder = builder
        self.table = {k: v for k, v in table.items() if k not in fixed}
        self.model_name = getattr(builder, "model_name", "model")

    @property
    def n(self) -> int:
        return len(self.y)

    def defaults(self) -> dict[str, float]:
        return {k: v for k, (v, _) in self.table.items()}

    def bounds(self, names) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([self.table[k][1][0] for k in names])
        hi = np.array([self.table[k][1][1] for k in names])
        return lo, hi

    def predict(self, values=None) -> np.ndarray:
        """Compared force [N] of every sample for parameter ``values`` (others at their defaults)."""
        values = values or {}
        pred = np.empty(self.n)
        for rows, model, kin, lon, keys in self.groups:
            own = {k: v for k, v in values.items() if k in keys}
            m = model.with_parameters(own) if own else model
            fx, fy = m.forces_from_kinematics(kin)
            pred[rows] = np.where(lon, fx, fy)
        if not np.all(np.isfinite(pred)):
            bad = np.flatnonzero(~np.isfinite(pred))
            raise ValueError(f"model {self.model_name!r} predicts a non-finite force for {bad.size} sample(s), "
                             f"e.g. row {bad[0]} (parameters {values}); check the effects' force laws")
        return pred

    def models(self, values=None) -> dict[Condition, object]:
        """The fitted TireModel of each condition."""
        values = values or {}
        out = {}
        for (cond, _), (rows, model, kin, lon, keys) in zip(self.data.conditions(), self.groups):
            own = {k: v for k, v in values.items() if k in keys}
            out[Condition(*cond)] = model.with_parameters(own) if own else model
        return out

    def identifiable(self, names, values=None) -> tuple[list[str], list[str]]:
        """Split ``names`` into parameters that move some prediction and those that move none."""
        values = dict(self.defaults() | (values or {}))
        scale = 1e-7 * (1.0 + np.max(np.abs(self.y)))
        seen, unseen = [], []
        for k in names:
            lo, hi = self.table[k][1]
            a = self.predict(values | {k: lo + 0.3 * (hi - lo)})
            b = self.predict(values | {k: lo + 0.7 * (hi - lo)})
            moved = np.max(np.abs(a - b)) > scale or self._moves_near(k, values, scale)
            (seen if moved else unseen).append(k)
        return seen, unseen

    def _moves_near(self, k, values, scale) -> bool:
        """Whether ``k`` moves a prediction near its start value (+-10 % of its range): combined-slip
        data at held slip angles of several degrees slide fully at large slip stiffnesses, so 30 % and
        70 % of a wide range can both hide a stiffness that the adhesion region near the start shows."""
        lo, hi = self.table[k][1]
        v = float(np.clip(values[k], lo, hi))
        step = 0.1 * (hi - lo)
        a = self.predict(values | {k: max(v - step, lo)})
        b = self.predict(values | {k: min(v + step, hi)})
        return bool(np.max(np.abs(a - b)) > scale)


@dataclass
class FitResult:
    """Outcome of :func:`fit_model`; ``to_dict()`` gives the JSON report.

    ``residual`` is measured minus predicted [N]; ``stderr[name]`` is ``None`` where the data
    cannot determine the parameter (a flat direction of J^T J). ``predicted``, ``residual``,
    ``rmse_N``, ``rss`` and ``n`` cover every row; ``fit_n`` and ``fit_rss`` the samples the
    parameters were fitted to (the same unless ``reduction``, see :mod:`vehsim.analysis.reduction`):
    AIC, BIC, the F-tests and the standard errors use those. ``identifiability`` is the report
    of :func:`vehsim.analysis.identifiability.identifiability_report` (``None`` when switched
    off), ``jacobian_u`` the Jacobian of the best start in unit-cube coordinates.
    """

    model: str
    params: dict
    stderr: dict
    bounds: dict
    fixed: dict
    unidentified: list
    at_bound: list
    predicted: np.ndarray
    residual: np.ndarray
    rmse_N: float
    rss: float
    n: int
    n_params: int
    loss: str
    starts: int
    success: bool             # converged: the cost criterion (COST_RTOL) stopped it, not the evaluation limit
    message: str
    nfev: int
    problem: FitProblem = field(repr=False, default=None)
    #: parameters held because their effect declares no fit_bounds ("effect.field" -> value)
    held_no_bounds: dict = field(default_factory=dict)
    identifiability: dict | None = None
    jacobian_u: np.ndarray | None = field(repr=False, default=None)
    fit_n: int | None = None
    fit_rss: float | None = None
    reduction: dict | None = None

    @property
    def aic(self) -> float:
        """Akaike information criterion for Gaussian errors, ``n ln(RSS/n) + 2k`` (fit samples)."""
        n, rss = self.fit_n or self.n, self.rss if self.fit_rss is None else self.fit_rss
        return float(n * np.log(rss / n) + 2 * self.n_params)

    @property
    def bic(self) -> float:
        """Bayesian information criterion, ``n ln(RSS/n) + k ln n`` (fit samples)."""
        n, rss = self.fit_n or self.n, self.rss if self.fit_rss is None else self.fit_rss
        return float(n * np.log(rss / n) + self.n_params * np.log(n))

    def models(self):
        """Fitted TireModel per condition ``{Condition: TireModel}``."""
        return self.problem.models(self.params)

    def to_dict(self) -> dict:
        return {
            "model": self.model, "n_samples": self.n, "rmse_N": self.rmse_N, "loss": self.loss,
            "params": {k: {"value": v, "stderr": self.stderr.get(k), "bounds": list(self.bounds[k]),
                           "at_bound": k in self.at_bound} for k, v in self.params.items()},
            "fixed": self.fixed, "unidentified": self.unidentified, "held_no_fit_bounds": self.held_no_bounds,
            "aic": self.aic, "bic": self.bic, "n_params": self.n_params,
            "success": self.success, "message": self.message, "nfev": self.nfev, "starts": self.starts,
            "identifiability": self.identifiability,
            "reduction": self.reduction,
        }


def _stderr(jac_u, span, residual, names):
    n, p = jac_u.shape
    if p == 0 or n <= p:
        return {k: None for k in names}
    cov, _, flat = gauss_newton(jac_u, span, residual)     # flat: directions the data cannot see
    out = {}
    for i, k in enumerate(names):
        if flat.size and np.max(np.abs(flat[:, i])) > 1e-3:
            out[k] = None
        else:
            out[k] = float(np.sqrt(max(cov[i, i], 0.0)))
    return out


def solve(problem: FitProblem, names, x0: dict | None = None, *, starts: int = 3, loss: str = "linear",
          f_scale: float | None = None, seed: int = 0, extra_starts=(), after_start=None, progress=None):
    """Minimise the (robust) sum of squares over ``names``; best of several starts.

    ``after_start(res, refit)``, if given, sees each start's result (unit-cube coordinates) and
    returns the one to keep; ``refit(u0)`` reruns the same least squares from ``u0``
    (:class:`vehsim.analysis.identifiability.LabelOrder` relabels swapped effects with it).

    Returns ``(values, scipy_result, n_starts)``; ``values`` holds every parameter of the problem.
    ``progress``, if given, is called after each start.
    """
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")
    values = problem.defaults() | (x0 or {})
    names = list(names)
    if not names:
        return values, None, 0
    lo, hi = problem.bounds(names)
    span = hi - lo
    y = problem.y
    if f_scale is None:
        f_scale = max(2.0 * noise_floor(y, problem.data.sweep_ids()), 1e-3) if loss != "linear" else 1.0

    def fun(u):
        return problem.predict(values | dict(zip(names, lo + u * span))) - y

    def to_u(vals):
        return np.clip((np.array([vals[k] for k in names]) - lo) / span, 0.0, 1.0)

    # one parameter: "exact" (an n x 1 SVD is trivial; scipy's lsmr branch of trf fails in its 2-D subspace step)
    tr_solver = "exact" if len(y) <= EXACT_TR_MAX_SAMPLES or len(names) == 1 else "lsmr"
    rng = np.random.default_rng(seed)
    inits = [to_u(values)] + [to_u(values | e) for e in extra_starts]
    inits += [rng.uniform(0.02, 0.98, len(names)) for _ in range(max(starts - len(inits), 0))]
    inits = inits[:max(starts, 1)]

    def refit(u0, tight=False):
        # starts stop at scipy's default tolerances; the chosen optimum is then polished to COST_RTOL
        tol = dict(ftol=COST_RTOL, xtol=1e-14, gtol=1e-14) if tight else {}
        with single_blas_thread():            # n x p algebra, p small: threads only cost (blas_threads.py)
            return least_squares(fun, u0, bounds=(0.0, 1.0), method="trf", loss=loss, f_scale=f_scale,
                                 tr_solver=tr_solver, x_scale=1.0, max_nfev=MAX_NFEV_PER_PARAM * (len(names) + 1),
                                 **tol)

    best = None
    for u0 in inits:
        res = refit(u0)
        if after_start is not None:
            res = after_start(res, refit)
        if best is None or res.cost < best.cost:
            best = res
        if progress is not None:
            progress()
    polished = refit(best.x, tight=True)
    if polished.cost <= best.cost:
        best = polished
    values = values | dict(zip(names, (lo + best.x * span).tolist()))
    return values, best, len(inits)


def _as_candidates(effects):
    """Candidates from built-in names, ``FILE.py:NAME`` specs, effects or Candidate objects."""
    builtin, user = [], []
    for e in effects:
        (builtin if isinstance(e, Candidate) or (isinstance(e, str) and ":" not in e) else user).append(e)
    return get_candidates(builtin, user)


@on_one_blas_thread
def fit_model(data: TireMeasurements, model="double", *, effects=(), parameters=None, fixed=None,
              starts: int = 3, loss: str = "linear", f_scale: float | None = None, seed: int = 0,
              x0: dict | None = None, problem: FitProblem | None = None,
              identifiability: bool = True, max_samples: int | None = DEFAULT_MAX_FIT_SAMPLES, reduction=None,
              progress=None) -> FitResult:
    """Fit a tire model's parameters to measurements.

    Parameters
    ----------
    data : TireMeasurements
        Validated measurements (one tire type is usual; parameters are shared by all rows).
    model : str, TireModel or builder
        ``"single"``, ``"double"``, ``"multi"``, ... (built per snow/depth), or a ready model.
    effects : sequence
        Extra effects: built-in candidate names (``"snow_braking"``, ``"offset"``, ...), user effect
        specs ``"FILE.py:NAME"`` or :class:`~vehsim.analysis.candidates.Candidate` objects.
    parameters : sequence of str, optional
        Parameters to fit (``"effect.field"``); default every identifiable one.
    fixed : mapping, optional
        Parameter values to hold.
    starts : int
        Number of starting points: the model's own values, then random points within the bounds.
    loss : {"linear", "soft_l1", "huber", "cauchy", "arctan"}
        ``least_squares`` loss; robust losses use ``f_scale`` (default twice the noise floor).
    seed : int
        Seed of the random starts.
    identifiability : bool
        Keep every start in the labelling the model's ordering rules declare (e.g. the rubber
        brush saturating before the snow-snow brush) and attach the report of
        :func:`vehsim.analysis.identifiability.identifiability_report` (correlated pairs, flat
        parameters, equal-cost optima, relabelled starts) as ``FitResult.identifiability``.
    max_samples : int, optional
        Above this many rows the parameters are fitted to a stratified subsample of about this
        many samples and the RMSE is computed on all rows (:mod:`vehsim.analysis.reduction`);
        ``0`` or ``None``: fit on all rows.
    reduction : Reduction, optional
        A ready subsample plan (overrides ``max_samples``), so that nested fits share their rows.
    progress : callable, optional
        Called after each start (a progress bar's ``update``).

    Returns
    -------
    FitResult

    Examples
    --------
    >>> from vehsim.analysis.synthetic import make_synthetic
    >>> data = make_synthetic("single", seed=1, n_per_sweep=60)
    >>> fit = fit_model(data, "single", starts=1)
    >>> round(fit.params["rubber_snow.mu_kinetic"], 2)
    0.31
    """
    check_data("data", data, TireMeasurements)
    starts = check_count("starts", starts)
    if problem is None:
        builder = model_builder(model)
        if effects:
            builder = add_candidates(builder, _as_candidates(effects))
        problem = FitProblem(data, builder, fixed)
    if x0:
        check_parameter_values(problem.table, x0, "starting values (--params, x0)")
    names = list(parameters) if parameters is not None else list(problem.table)
    unknown = set(names) - set(problem.table)
    if unknown:
        raise KeyError(f"unknown parameter(s) {sorted(unknown)}; the model has {sorted(problem.table)}")
    if reduction is None:
        reduction = plan_reduction(problem.data, max_samples)
    fit_problem = reduced_problem(problem, reduction)
    if reduction is not None and f_scale is None and loss != "linear":
        f_scale = robust_scale(problem.data)
    names, unseen = fit_problem.identifiable(names, x0)
    order = (LabelOrder(fit_problem, names, fit_problem.defaults() | (x0 or {})) if identifiability and names
             else None)
    values, res, n_starts = solve(fit_problem, names, x0, starts=starts, loss=loss, f_scale=f_scale, seed=seed,
                                  after_start=order, progress=progress)
    predicted = problem.predict(values)
    residual = problem.y - predicted
    rss = float(residual @ residual)
    fit_residual = residual if reduction is None else residual[reduction.rows]
    lo, hi = problem.bounds(names)
    span = hi - lo
    if res is not None:
        stderr = _stderr(res.jac, span, fit_residual, names)
        x = np.array([values[k] for k in names])
        at_bound = [k for k, xi, l, h in zip(names, x, lo, hi) if min(xi - l, h - xi) <= 1e-6 * (h - l)]
    else:
        stderr, at_bound = {}, []
    all_bounds = {k: problem.table[k][1] for k in problem.table}
    report = (identifiability_report(fit_problem, names, values, res, fit_residual, stderr, order)
              if identifiability else None)
    return FitResult(
        model=problem.model_name, params={k: float(values[k]) for k in names}, stderr=stderr,
        bounds=all_bounds, fixed={**problem.fixed, **{k: values[k] for k in unseen}},
        unidentified=unseen, at_bound=at_bound, predicted=predicted, residual=residual,
        rmse_N=float(np.sqrt(rss / len(residual))), rss=rss, n=len(residual), n_params=len(names),
        loss=loss, starts=n_starts, success=bool(res.status > 0) if res is not None else True,
        message=res.message if res is not None else "nothing to fit", nfev=int(res.nfev) if res is not None else 0,
        problem=problem, held_no_bounds=dict(problem.held_no_bounds), identifiability=report,
        jacobian_u=res.jac if res is not None else None, fit_n=len(fit_residual),
        fit_rss=float(fit_residual @ fit_residual), reduction=reduction.to_dict() if reduction is not None else None)
