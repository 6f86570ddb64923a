"""Fit tire parameters through the vehicle: minimise the replay error of all runs at once.

Each vehicle test (:mod:`vehsim.measurements.vehicle_tests`) is replayed with the tire model of
its condition (:mod:`vehsim.measurements.replay`, compiled engine where the tire allows); the
residual of a run is ``(measured - simulated) / sensor noise`` of speed, ax, ay, yaw rate and the
wheel speeds on the measured time base, so the cost is a chi-square: a model that is right to
the noise has a normalised RMS residual of about 1.

The optimiser is :func:`scipy.optimize.least_squares` (``trf``) on the parameters mapped to
[0, 1] within their bounds, as for rig fits (:mod:`vehsim.analysis.fit`). Sensitivities are
forward differences, one replay of every run per parameter, on the compiled engine: one replay
of a 3-6 s run costs 20-40 ms there against 2-3 s on numpy, and
:func:`~vehsim.vehicle.simulate_batch` (one ODE system of perturbed cars) carries one tire for
all cars, so it cannot hold the perturbed tire parameters, and it integrates on numpy
(measured in ``benchmarks/vehicle_fit.py``).

Which parameters: the effect's own and those of the base that the runs can identify.
:func:`screen_parameters` takes the sensitivity of the residual to each parameter across 20 %
of its bounds; a parameter whose move changes the chi-square by less than ``min_chi2`` is not
seen by the runs, and one whose sensitivity is (nearly) a combination of those already kept
(less than 5 % of its sensitivity vector is independent of theirs; e.g. the rubber-snow and snow-snow stiffnesses of the
double model, which only their sum moves in the linear range of a vehicle test) is held. Held
parameters are reported with the reason. Standard errors are Gauss-Newton,
``cov = (J^T J)^-1 s^2`` with ``s^2 = RSS / (n - p)``; neighbouring samples of a run are
correlated, so they are optimistic, as for a rig. The identifiability report is the rig fits'
(:func:`vehsim.analysis.identifiability.identifiability_report`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from ..measurements.replay import replay, simulated_signals
from ..options import check_count
from .candidates import Condition, add_candidates, get_candidates, model_builder
from .fit import _stderr, check_parameter_values, held_without_bounds
from .identifiability import identifiability_report

__all__ = ["VehicleFitProblem", "VehicleFitResult", "fit_vehicle", "screen_parameters", "solve_vehicle",
           "refit_chord"]

#: Relative step of the forward-difference sensitivities in unit-cube coordinates.
DIFF_STEP = 1e-3
#: Relative fall of the cost at which a fit stops: 1e-4 of a chi-square of n samples is about
#: n / 10^4 chi-square units, well below what the significance tests resolve.
FTOL = 1e-4


class VehicleFitProblem:
    """Normalised replay signals of vehicle tests as a function of named tire parameters.

    Parameters
    ----------
    tests : sequence of VehicleTest
    builder : callable
        ``condition -> TireModel`` (:func:`vehsim.analysis.candidates.model_builder`).
    fixed : mapping, optional
        Parameter values applied and held.
    engine : str
        ``"auto"``, ``"numba"`` or ``"numpy"`` (:func:`vehsim.vehicle.simulate`).
    """

    def __init__(self, tests, builder, fixed=None, engine: str = "auto"):
        self.tests = list(tests)
        if not self.tests:
            raise ValueError("a vehicle fit needs at least one run")
        self.builder = builder
        self.engine = engine
        fixed = dict(fixed or {})
        self.base_models, table, self.held_no_bounds = {}, {}, {}
        for test in self.tests:
            cond = Condition(*test.condition)
            if cond not in self.base_models:
                model = builder(cond)
                self.base_models[cond] = model
                for k, v in model.fit_parameters().items():
                    table.setdefault(k, v)
                self.held_no_bounds.update(held_without_bounds(model))
        check_parameter_values(table, fixed, "held values (--params)")
        for cond, model in self.base_models.items():
            own = {k: v for k, v in fixed.items() if k in model.fit_parameters()}
            if own:
                self.base_models[cond] = model.with_parameters(own)
        self.fixed = fixed
        self.table = {k: v for k, v in table.items() if k not in fixed}
        self.model_name = getattr(builder, "model_name", "model")
        self.y = np.concatenate([self._measured(t) for t in self.tests])
        self.run_of = np.concatenate([np.full(len(t.compared) * len(t), i) for i, t in enumerate(self.tests)])
        self.replays = 0
        self.replay_seconds = 0.0
        self.engines = set()
        self._cache = {}

    @staticmethod
    def _measured(test):
        return np.concatenate([test.data[c] / test.noise[c] for c in test.compared])

    @property
    def n(self) -> int:
        return len(self.y)

    def defaults(self) -> dict:
        return {k: v for k, (v, _) in self.table.items()}

    def bounds(self, names):
        lo = np.array([self.table[k][1][0] for k in names])
        hi = np.array([self.table[k][1][1] for k in names])
        return lo, hi

    def model(self, condition, values=None):
        model = self.base_models[Condition(*condition)]
        own = {k: v for k, v in (values or {}).items() if k in model.fit_parameters()}
        return model.with_parameters(own) if own else model

    def predict_run(self, i: int, values=None) -> np.ndarray:
        """Simulated compared signals of run ``i`` divided by their noise, concatenated."""
        test = self.tests[i]
        key = (i, tuple(sorted((k, float(v)) for k, v in (values or {}).items())))
        if key in self._cache:
            return self._cache[key]
        start = time.perf_counter()
        result = replay(test, self.model(test.condition, values), engine=self.engine)
        self.replay_seconds += time.perf_counter() - start
        self.replays += 1
        self.engines.add(result.attrs.get("engine"))
        if not result.success:
            raise ValueError(f"replay of {test.name} failed with parameters {values}: {result.message}")
        sim = simulated_signals(test, result)
        out = np.concatenate([sim[c] / test.noise[c] for c in test.compared])
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[key] = out
        return out

    def predict(self, values=None) -> np.ndarray:
        return np.concatenate([self.predict_run(i, values) for i in range(len(self.tests))])

    def subset(self, runs) -> "VehicleFitProblem":
        """The same problem on the runs ``runs`` (indices)."""
        sub = VehicleFitProblem([self.tests[i] for i in runs], self.builder, self.fixed, self.engine)
        return sub

    def identifiable(self, names, values=None, min_chi2: float = 1.0):
        """Split ``names`` into parameters that move the replays (chi-square change > ``min_chi2``
        between 30 % and 70 % of the bounds) and those that do not."""
        values = self.defaults() | dict(values or {})
        seen, unseen = [], []
        for k in names:
            lo, hi = self.table[k][1]
            a = self.predict(values | {k: lo + 0.3 * (hi - lo)})
            b = self.predict(values | {k: lo + 0.7 * (hi - lo)})
            (seen if float(np.sum((a - b) ** 2)) > min_chi2 else unseen).append(k)
        return seen, unseen


def screen_parameters(problem: VehicleFitProblem, names, values, *, keep=(), min_chi2: float = 4.0,
                      collinear: float = 0.05):
    """Parameters of ``names`` the runs can identify, and ``{held: reason}`` (module docstring).

    ``keep`` are kept whenever the runs see them at all (a candidate's own parameters).
    """
    values = problem.defaults() | dict(values)
    names = list(names)
    if not names:
        return [], {}
    base = problem.predict(values)
    lo, hi = problem.bounds(names)
    J = np.empty((problem.n, len(names)))
    for j, k in enumerate(names):
        u = (values[k] - lo[j]) / (hi[j] - lo[j])
        step = 0.2 if u <= 0.8 else -0.2
        J[:, j] = (problem.predict(values | {k: values[k] + step * (hi[j] - lo[j])}) - base) / step
    held = {}
    strength = np.sum(J**2, axis=0) * 0.2**2
    candidates = [j for j in range(len(names)) if strength[j] > min_chi2]
    for j in range(len(names)):
        if j not in candidates:
            held[names[j]] = (f"the runs do not see it (moving it by 20 % of its bounds changes the chi-square by "
                              f"{strength[j]:.2g} < {min_chi2:g})")
    order = sorted(candidates, key=lambda j: (names[j] not in keep, -strength[j]))
    kept = []
    for j in order:
        column = J[:, j]
        if kept:
            Q, _ = np.linalg.qr(J[:, kept])
            column = column - Q @ (Q.T @ column)
        share = float(np.linalg.norm(column) / max(np.linalg.norm(J[:, j]), 1e-300))
        if share < collinear and names[j] not in keep:
            held[names[j]] = (f"its effect on the replays is {100 * (1 - share):.1f} % a combination of the other "
                              "fitted parameters' (collinear sensitivities): the runs fix only the combination")
            continue
        kept.append(j)
    return [names[j] for j in sorted(kept)], held


def solve_vehicle(problem: VehicleFitProblem, names, start: dict, *, extra_starts=(), max_nfev: int = 30):
    """Least squares over ``names`` from ``start`` and ``extra_starts``; ``(values, result)`` of the best."""
    values0 = problem.defaults() | dict(start)
    if not names:
        return values0, None
    lo, hi = problem.bounds(names)
    span = hi - lo

    def values_of(u):
        return values0 | dict(zip(names, lo + np.clip(u, 0.0, 1.0) * span))

    def fun(u):
        return problem.y - problem.predict(values_of(u))

    best = None
    for s in [values0, *extra_starts]:
        # strictly inside the bounds: from a start on a bound (an effect's default 0) trf may not leave it
        u0 = np.clip((np.array([s.get(k, values0[k]) for k in names]) - lo) / span, 1e-3, 1.0 - 1e-3)
        res = least_squares(fun, u0, bounds=(0.0, 1.0), method="trf", diff_step=DIFF_STEP, x_scale=1.0,
                            max_nfev=max_nfev, ftol=FTOL, xtol=1e-4, gtol=1e-8)
        if best is None or res.cost < best.cost:
            best = res
    return values_of(best.x), best


def refit_chord(problem: VehicleFitProblem, names, values: dict, sensitivity, runs, *, iterations: int = 3,
                min_chi2: float = 1.0) -> dict:
    """Refit ``names`` on the runs ``runs`` from ``values`` with a fixed Jacobian (chord method).

    ``sensitivity`` is ``d prediction / d u`` (unit-cube coordinates, all samples of ``problem``)
    at ``values``, e.g. ``-res.jac`` of the full fit. Each iteration replays the runs once and
    solves the linearised least squares on their rows (halving the step while the cost rises);
    parameters those runs do not see (``|column|^2 < min_chi2``) stay at ``values``. Used to
    refit the cross-validation folds: the full fit's Jacobian stands in for the fold's, which
    saves ``len(names)`` replays of every run per iteration.
    """
    if not names:
        return dict(values)
    rows = np.isin(problem.run_of, list(runs))
    lo, hi = problem.bounds(names)
    span = hi - lo
    A = np.asarray(sensitivity)[rows]
    seen = np.flatnonzero(np.sum(A**2, axis=0) > min_chi2)
    if seen.size == 0:
        return dict(values)
    u = (np.array([values[k] for k in names]) - lo) / span

    def at(u):
        return dict(values) | dict(zip(names, lo + u * span))

    def residual(v):
        return np.concatenate([problem.y[problem.run_of == i] - problem.predict_run(i, v) for i in runs])

    r = residual(at(u))
    cost = float(r @ r)
    for _ in range(iterations):
        delta = np.zeros_like(u)
        delta[seen] = np.linalg.lstsq(A[:, seen], r, rcond=1e-8)[0]
        for _ in range(4):
            trial = np.clip(u + delta, 0.0, 1.0)
            r_trial = residual(at(trial))
            c_trial = float(r_trial @ r_trial)
            if c_trial < cost:
                break
            delta = 0.5 * delta
        else:
            break
        u, r, cost = trial, r_trial, c_trial
    return at(u)


@dataclass
class VehicleFitResult:
    """Outcome of :func:`fit_vehicle`; ``to_dict()`` gives the JSON report.

    ``rmse`` is the normalised RMS residual (in units of sensor noise; ~1 for a model right to
    the noise), ``rmse_by_signal`` the RMS error per compared signal in its own unit and
    ``rmse_by_run`` the normalised RMS of each run.
    """

    model: str
    params: dict
    stderr: dict
    bounds: dict
    fixed: dict
    held: dict
    residual: np.ndarray
    rmse: float
    rss: float
    n: int
    n_params: int
    rmse_by_run: dict
    rmse_by_signal: dict
    replays: int
    seconds: float
    engines: list
    success: bool
    message: str
    identifiability: dict | None = None
    problem: VehicleFitProblem = field(repr=False, default=None)

    @property
    def bic(self) -> float:
        return float(self.n * np.log(self.rss / self.n) + self.n_params * np.log(self.n))

    @property
    def aic(self) -> float:
        return float(self.n * np.log(self.rss / self.n) + 2 * self.n_params)

    def to_dict(self) -> dict:
        return {"model": self.model, "n_samples": self.n, "rmse": self.rmse, "rmse_by_run": self.rmse_by_run,
                "rmse_by_signal": self.rmse_by_signal,
                "params": {k: {"value": v, "stderr": self.stderr.get(k), "bounds": list(self.bounds[k])}
                           for k, v in self.params.items()},
                "fixed": self.fixed, "held": self.held, "aic": self.aic, "bic": self.bic, "n_params": self.n_params,
                "replays": self.replays, "seconds": self.seconds, "engines": self.engines, "success": self.success,
                "message": self.message, "identifiability": self.identifiability}


def result_from(problem: VehicleFitProblem, names, values, res, held, t0, *, identifiability=True) -> VehicleFitResult:
    """:class:`VehicleFitResult` of ``problem`` at ``values`` (``res`` the least-squares result or None)."""
    pred = problem.predict(values)
    residual = problem.y - pred
    rss = float(residual @ residual)
    lo, hi = problem.bounds(names)
    stderr = _stderr(res.jac, hi - lo, residual, names) if res is not None else {}
    by_run, by_signal = {}, {}
    start = 0
    for test in problem.tests:
        m = len(test)
        r = residual[start:start + m * len(test.compared)]
        by_run[test.name] = float(np.sqrt(np.mean(r**2)))
        for j, c in enumerate(test.compared):
            by_signal.setdefault(c, []).append(r[j * m:(j + 1) * m] * test.noise[c])
        start += m * len(test.compared)
    by_signal = {c: float(np.sqrt(np.mean(np.concatenate(v) ** 2))) for c, v in by_signal.items()}
    report = None
    if identifiability and res is not None:
        report = identifiability_report(problem, list(names), values, res, residual, stderr)
    params = {k: float(values[k]) for k in names}
    return VehicleFitResult(
        model=problem.model_name, params=params, stderr=stderr,
        bounds={k: problem.table[k][1] for k in names}, fixed=dict(problem.fixed), held=held,
        residual=residual, rmse=float(np.sqrt(rss / problem.n)), rss=rss, n=problem.n, n_params=len(names),
        rmse_by_run=by_run, rmse_by_signal=by_signal, replays=problem.replays, seconds=time.perf_counter() - t0,
        engines=sorted(e for e in problem.engines if e), success=bool(res is None or res.success),
        message="" if res is None else str(res.message), identifiability=report, problem=problem)


def fit_vehicle(tests, base="double", effects=(), *, candidates=(), parameters=None, fixed=None, x0=None,
                starts: int = 1, identifiability: bool = True, engine: str = "auto",
                max_nfev: int = 30) -> VehicleFitResult:
    """Fit tire parameters to vehicle tests by replaying them (module docstring).

    Parameters
    ----------
    tests : sequence of VehicleTest
    base : str or TireModel or builder
        Base tire model, e.g. ``"double"``.
    effects : sequence
        User effects ``"FILE.py:NAME"`` (or objects) added to (or, with ``replaces``, swapped into)
        the base; their parameters are always fitted when the runs see them.
    candidates : sequence of str
        Built-in effects to add (e.g. ``["snow_braking"]``).
    parameters : sequence of str, optional
        Parameters to fit; default: the effects' own plus the base parameters the runs identify
        (:func:`screen_parameters`).
    fixed : mapping, optional
        Values applied and held.
    x0 : mapping, optional
        First start.
    starts : int
        Starts: ``x0``/defaults, then the effect parameters at 15 % and 50 % of their bounds.
    identifiability : bool
        Compute the identifiability report.
    """
    t0 = time.perf_counter()
    starts = check_count("starts", starts)
    cands = get_candidates(list(candidates), effects)
    builder = add_candidates(model_builder(base), cands) if cands else model_builder(base)
    problem = VehicleFitProblem(tests, builder, fixed, engine)
    if x0:      # as the rig fits (fit_model): an unknown or out-of-bounds start value is refused
        check_parameter_values(problem.table, {k: v for k, v in x0.items() if k not in (fixed or {})},
                               "starting values (--params, x0)")
    own = [k for k in problem.table if any(k.startswith(c.name + ".") for c in cands)]
    start = problem.defaults() | dict(x0 or {})
    if parameters is None:
        names, held = screen_parameters(problem, list(problem.table), start, keep=own)
    else:
        unknown = [k for k in parameters if k not in problem.table]
        if unknown:
            check_parameter_values(problem.table, {k: 0.0 for k in unknown}, "--parameters")
        names, held = list(parameters), {k: "not asked for (--parameters)" for k in problem.table
                                         if k not in parameters}
    lo, hi = problem.bounds(names)
    extra = []
    new = [k for k in names if k in own]
    if starts > 1 and new:
        for f in (0.15, 0.5)[:starts - 1]:
            extra.append(start | {k: lo[names.index(k)] + f * (hi[names.index(k)] - lo[names.index(k)]) for k in new})
    values, res = solve_vehicle(problem, names, start, extra_starts=extra, max_nfev=max_nfev)
    return result_from(problem, names, values, res, held, t0, identifiability=identifiability)
