"""Fit tire parameters through the vehicle: minimise the replay error of all runs at once.

Each vehicle test (:mod:`vehsim.measurements.vehicle_tests`) is replayed with the tire model of
its condition (:mod:`vehsim.measurements.replay`, compiled engine where the tire allows); the
residual of a run is ``(measured - simulated) / sensor noise`` of speed, ax, ay, yaw rate and the
wheel speeds on the measured time base, so the cost is a chi-square: a model that is right to
the noise has a normalised RMS residual of about 1.

The optimiser is Levenberg-Marquardt with an active set (:func:`levenberg_marquardt`) on the
parameters mapped to [0, 1] within their bounds, run until the Gauss-Newton step promises less
than :data:`FIT_TOL` of the cost (``least_squares``' ``trf`` crawled along bounds: 151
evaluations for the base fit of the shipped 25 mm runs at ftol 1e-10). The replays are on a fixed
grid (:mod:`vehsim.analysis.replay_grid`), so the residual is smooth in the parameters and the
sensitivities carry no solver noise (docs/vehicle-diagnosis.md section 3 gives the measured
noise): forward differences whose columns are sensitivity copies, each run integrated with the
column's parameters on the step matrices its base replay kept (:meth:`VehicleFitProblem.copy_predictions`;
5 right-hand-side evaluations per input sample against 19 for an independent replay). On the compiled engine one replay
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

import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..measurements.replay import replay, simulated_signals
from ..options import check_count
from .blas_threads import on_one_blas_thread
from .candidates import Condition, add_candidates, get_candidates, model_builder
from .fit import _stderr, check_parameter_values, held_without_bounds
from .identifiability import identifiability_report
from .replay_plan import kept_by_identity

__all__ = ["VehicleFitProblem", "VehicleFitResult", "fit_vehicle", "screen_parameters", "solve_vehicle",
           "refit_chord", "levenberg_marquardt", "FIT_TOL", "REFIT_TOL", "DIFF_STEP"]

#: Step of the forward-difference sensitivities in unit-cube coordinates. The fixed-grid replay
#: (:mod:`vehsim.analysis.replay_grid`) is smooth in the parameters, so the step only trades
#: truncation (~step) against rounding (~1e-13 / step); docs/vehicle-diagnosis.md section 3 gives
#: the measured noise.
DIFF_STEP = 1e-6
#: Relative cost tolerance of a full fit (:func:`levenberg_marquardt`): converged when a step lowers
#: the cost by less than 1e-6 of it. On a chi-square of n ~ 10^4 samples near the noise that is
#: 0.01 chi-square units, far below what the F-test or the CV comparison resolve; a base that
#: misfits by 40x the noise (cost ~10^7) crawls along a curved valley and would take hundreds of
#: replays per 1e-10 (measured on the shipped 25 mm runs).
FIT_TOL = 1e-6
#: The same for a fold refit (:func:`refit_chord`).
REFIT_TOL = 1e-6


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
    integrator : str
        ``"grid"`` (default): the fixed-grid ROS2 replay of :mod:`vehsim.analysis.replay_grid`, a
        smooth function of the parameters; ``"lsoda"``: the adaptive replay of
        :func:`vehsim.measurements.replay.replay` at ``rtol`` (kept to measure the difference,
        docs/vehicle-diagnosis.md section 3).
    rtol : float, optional
        Tolerance of the ``"lsoda"`` replay (default the replay's 1e-5).
    sensitivities : str
        How :func:`solve_vehicle` and :func:`refit_chord` take their Jacobians on the grid:
        ``"copies"`` (default): each column from a sensitivity copy integrated with the base
        replay's step matrices (:meth:`copy_predictions`); ``"replays"``: from an independent
        replay of each column's point (:meth:`prefetch`; the way before issue 19, kept to measure
        the difference, docs/vehicle-diagnosis.md section 3). The ``"lsoda"`` integrator always
        replays.

    Notes
    -----
    The replay cache (:meth:`predict_run`) holds real replays only: a sensitivity copy at a point
    is not the replay at that point (it differs by O(h^2), the change of ROS2's error constant
    with its matrix) and is never stored or returned as a prediction.
    """

    def __init__(self, tests, builder, fixed=None, engine: str = "auto", integrator: str = "grid",
                 rtol: float | None = None, sensitivities: str = "copies"):
        if integrator not in ("grid", "lsoda"):
            raise ValueError(f"integrator must be 'grid' or 'lsoda', got {integrator!r}")
        if sensitivities not in ("copies", "replays"):
            raise ValueError(f"sensitivities must be 'copies' or 'replays', got {sensitivities!r}")
        self.sensitivities = sensitivities if integrator == "grid" else "replays"
        self.integrator = integrator
        self.rtol = rtol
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
        self.copies = 0              # sensitivity copies integrated (copy_predictions), not replays
        self.replay_seconds = 0.0
        self.engines = set()
        self._cache = {}
        self._plans = {}
        self._kept = {}              # run -> (key, prediction, FrozenSteps, tire) of its latest kept replay
        self._tires = {}             # (condition, moved parameters) -> the tire (model(): one object per point)
        self._copy_tires = {}        # (id(tire), moved) -> (tire, its copy's tire): one per point and column
        self._layouts = None         # the plans' TireLayouts (each tire and effect laid out once)
        self._copies_ok = {}         # run -> whether its copies describe its replays (_copies_describe)
        self.copies_refused = []     # runs whose columns come from independent replays
        self._fit_names = {}         # condition -> (its base model, the model's fittable parameter names)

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
        """The condition's tire with ``values`` (those of its parameters that differ from its own:
        an effect none of whose parameters moved stays the same object, so a replay plan reuses
        its laid-out record; the numbers are the same either way)."""
        cond = Condition(*condition)
        model = self.base_models[cond]
        known = self._fit_names.get(cond)
        if known is None or known[0] is not model:
            known = self._fit_names[cond] = (model, {k: v for k, (v, _) in model.fit_parameters().items()})
        own = {k: v for k, v in (values or {}).items() if k in known[1] and float(v) != known[1][k]}
        if not own:
            return model
        return _derived_tire(self._tires, (cond, tuple(sorted((k, float(v)) for k, v in own.items()))), model, own)

    def _copy_tire(self, tire, moved):
        """``tire.with_parameters(moved)``, built once per ``tire`` and ``moved`` (the runs of a
        condition share a point's tire, so its copies' tires too)."""
        return _derived_tire(self._copy_tires, (id(tire), tuple(sorted(moved.items()))), tire, moved)

    def predict_run(self, i: int, values=None) -> np.ndarray:
        """Simulated compared signals of run ``i`` divided by their noise, concatenated."""
        test = self.tests[i]
        key = self._key(i, values)
        if key in self._cache:
            return self._cache[key]
        if self.integrator == "grid":
            return self._keep_replayed(i, values, *self._replayed(i, values))
        start = time.perf_counter()
        result = replay(test, self.model(test.condition, values), engine=self.engine, rtol=self.rtol)
        self.replay_seconds += time.perf_counter() - start
        return self._store(i, key, values, result)

    def _replayed(self, i, values, keep=None):
        """The grid replay of run ``i`` at ``values`` (keeping its step matrices when copies take the
        Jacobians, or as ``keep`` says: no number changes, and the Jacobian of an iteration is taken
        at the point just replayed) and its signals: ``(result, frozen, tire, seconds, signals)``,
        ``signals`` as :meth:`_signals_or_error`; stores nothing (thread-safe)."""
        start = time.perf_counter()
        if keep is None:
            keep = self.sensitivities == "copies" and self._copies_ok.get(i, True)
        tire = self.model(self.tests[i].condition, values)
        result, frozen = self._replay_kept(i, tire, keep)
        return result, frozen, tire, time.perf_counter() - start, self._signals_or_error(i, values, result)

    def _signals_or_error(self, i, values, result):
        """:meth:`_signals` of ``result``, or the ``ValueError`` it raised (returned, so that a
        replay thread hands it to the caller, which raises it where the replay is stored)."""
        try:
            return self._signals(i, values, result)
        except ValueError as error:
            return error

    def _keep_replayed(self, i, values, result, frozen, tire, seconds, out=None):
        """Store a :meth:`_replayed` replay (cache, kept matrices); its prediction."""
        self.replay_seconds += seconds
        key = self._key(i, values)
        out = self._store(i, key, values, result, out)
        if frozen is not None:
            self._kept[i] = (key, out, frozen, tire)
        return out

    def _replay_kept(self, i, tire, keep):
        """The grid replay of run ``i`` with ``tire`` (through its plan where it applies) and, with
        ``keep``, its :class:`~vehsim.analysis.replay_grid.FrozenSteps`: ``(result, frozen)``."""
        test = self.tests[i]
        plan = self._plan_of(i)
        if plan is not None:
            buffer = plan.buffer(tire, self._layouts)
            if buffer is not None:
                if keep:
                    return plan.replay_kept(buffer)
                return plan.replay([buffer])[0], None
        from .replay_grid import replay_on_grid_kept  # lazy: the grid integrator (and numba) only for replays
        return replay_on_grid_kept(test, tire, engine=self.engine, keep=keep)

    @staticmethod
    def _key(i, values):
        """The replay cache's key of run ``i`` with ``values`` (:meth:`predict_run`, :meth:`prefetch`)."""
        return i, tuple(sorted((k, float(v)) for k, v in (values or {}).items()))

    def _store(self, i, key, values, result, out=None):
        """Cache the replay ``result`` of run ``i`` (``out``: its :meth:`_signals`, or the error they
        raised, if already taken); its prediction."""
        self.replays += 1
        if out is None:
            out = self._signals(i, values, result)
        elif isinstance(out, ValueError):
            raise out
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[key] = out
        return out

    def _signals(self, i, values, result):
        """The normalised compared signals of run ``i``'s ``result`` (a failed one refused)."""
        test = self.tests[i]
        self.engines.add(result.attrs.get("engine"))
        if not result.success:
            what = "sensitivity copy" if result.attrs.get("method") == "ros2-grid-copy" else "replay"
            raise ValueError(f"{what} of {test.name} failed with parameters {values}: {result.message}")
        from .replay_plan import PlannedReplay  # lazy: the plans load with the grid replays
        out = self._plans[i].compared(result) if isinstance(result, PlannedReplay) else None
        if out is not None:
            return out
        sim = simulated_signals(test, result)
        return np.concatenate([sim[c] / test.noise[c] for c in test.compared])

    def prefetch(self, values_list, runs=None):
        """Replay every run (or ``runs``) for each parameter set of ``values_list`` (the columns of a
        forward-difference Jacobian) in one compiled call per run across the cores
        (:func:`vehsim.analysis.replay_grid.replay_many_on_grid`, each replay identical to its own
        :meth:`predict_run`); :meth:`predict_run` then finds them cached."""
        if self.integrator != "grid" or len(values_list) < 2:
            return
        from .replay_grid import replay_many_on_grid  # lazy: the grid integrator (and numba) only for a fit that replays
        for i in (range(len(self.tests)) if runs is None else runs):
            todo = {}
            for values in values_list:
                key = self._key(i, values)
                if key not in self._cache:
                    todo.setdefault(key, values)
            if len(todo) < 2:
                continue
            test = self.tests[i]
            start = time.perf_counter()
            tires = [self.model(test.condition, v) for v in todo.values()]
            results = self._planned(i, tires)
            if results is None:
                results = replay_many_on_grid(test, tires, engine=self.engine)
            self.replay_seconds += time.perf_counter() - start
            for (key, values), result in zip(todo.items(), results):
                self._store(i, key, values, result)

    def _planned(self, i, tires):
        """Fixed-grid replays of run ``i`` with ``tires`` through the run's
        :class:`~vehsim.analysis.replay_plan.GridReplayPlan` (set up once per run: the same states and
        signals as ``replay_on_grid``, bit for bit), or None where the plan does not apply (numpy
        engine, a tire of another structure): then the caller replays them in full."""
        planned = self._plan(i, tires)
        return None if planned is None else planned[0].replay(planned[1])

    def _plan(self, i, tires):
        """``(plan, buffers)``: run ``i``'s :class:`~vehsim.analysis.replay_plan.GridReplayPlan` and the
        buffers of ``tires`` if it replays every one, else None (numpy engine, a tire of another
        structure)."""
        plan = self._plan_of(i)
        if plan is None:
            return None
        buffers = [plan.buffer(tire, self._layouts) for tire in tires]
        return None if any(b is None for b in buffers) else (plan, buffers)

    def _plan_of(self, i):
        """Run ``i``'s :class:`~vehsim.analysis.replay_plan.GridReplayPlan` (built once), or None (numpy
        engine, a tire or road the plan does not take)."""
        if self.engine == "numpy":
            return None
        plan = self._plans.get(i)
        if plan is None:
            from .replay_plan import TireLayouts, grid_replay_plan  # lazy: the grid integrator (and numba) only for replays
            if self._layouts is None:
                self._layouts = TireLayouts()
            test = self.tests[i]
            plan = grid_replay_plan(test, self.base_models[Condition(*test.condition)], self.engine) or False
            self._plans[i] = plan
        return plan or None

    def copy_predictions(self, values, points, runs=None):
        """The base prediction at ``values`` and the sensitivity copies at each of ``points`` (all
        samples; the runs ``runs`` only, default all, zeros elsewhere): ``(base, [copy, ...])``, for
        Jacobian columns ``(copy - base) / dp``.

        Each copy is integrated with the step matrices of run ``i``'s replay at ``values``
        (:func:`~vehsim.analysis.replay_grid.replay_copies_on_grid`): kept by the latest replay of
        the run when it was at ``values`` (the point a fit just accepted), else replayed here (a real
        replay, cached as any). ``base`` is that replay. The copies are sensitivities: they are
        returned, never cached, and :meth:`predict_run` at a point of ``points`` replays it. On the
        compiled engine the runs are taken in two Python threads (the copies' loop releases the GIL;
        every number is the same as one after the other, and they are stored in run order).
        """
        base = np.zeros(self.n)
        copies = [np.zeros(self.n) for _ in points]
        runs = list(range(len(self.tests)) if runs is None else runs)
        own = [i for i in runs if self._copies_ok.get(i) is not False]
        for i in own:                                     # built here, not in the threads
            self._plan_of(i)
            condition = self.tests[i].condition
            tire = self.model(condition, values)
            kept = self._kept.get(i)
            if kept is not None and kept[0] == self._key(i, values):
                tire = kept[3]
            names = self._fit_names[Condition(*condition)][1]
            for p in points:
                self._copy_tire(tire, self._moved(names, values, p))
        threaded = len(own) > 1 and self.engine != "numpy" and _replay_threads() > 1
        done = dict(zip(own, (_replay_pool().map if threaded else map)(
            lambda i: self._run_copies(i, values, points), own)))
        for i in runs:
            rows = self.run_of == i
            if i not in done:                               # refused (_copies_describe): independent replays
                self.prefetch([values, *points], [i])
                base[rows] = self.predict_run(i, values)
                for c, v in enumerate(points):
                    copies[c][rows] = self.predict_run(i, v)
                continue
            replayed, outs, seconds = done[i]
            key = self._key(i, values)
            if replayed is not None:
                result, frozen, tire, replay_seconds, out = replayed
                self.replay_seconds += replay_seconds
                self._kept[i] = (key, self._store(i, key, values, result, out), frozen, tire)
            kept = self._kept[i]
            self.replay_seconds += seconds
            base[rows] = kept[1]
            for c, out in enumerate(outs):
                if isinstance(out, ValueError):
                    raise out
                copies[c][rows] = out
                self.copies += 1
            if not self._copies_describe(i, values, points, kept[1], [c[rows] for c in copies]):
                for c, v in enumerate(points):            # this run's columns from independent replays
                    copies[c][rows] = self.predict_run(i, v)
        return base, copies

    @staticmethod
    def _moved(names, values, point) -> dict:
        """The parameters of ``names`` (a condition's) that ``point`` moves from ``values``."""
        return {k: v for k, v in point.items() if k in names and v != values.get(k)}

    def _run_copies(self, i, values, points):
        """Run ``i``'s sensitivity copies at ``points`` on the matrices of its replay at ``values``
        (replayed first when its latest kept replay is elsewhere): ``(replayed, signals, seconds)``,
        ``replayed`` :meth:`_replayed`'s tuple or None, ``signals`` each copy's :meth:`_signals` (or
        the error they raised); stores nothing (thread-safe, :meth:`copy_predictions`)."""
        test = self.tests[i]
        kept = self._kept.get(i)
        replayed = None
        if kept is None or kept[0] != self._key(i, values):
            replayed = self._replayed(i, values, keep=True)
            _, frozen, tire, _, out = replayed
            if isinstance(out, ValueError):
                return replayed, [], 0.0
        else:
            _, _, frozen, tire = kept
        start = time.perf_counter()
        # each copy's tire from the base's, only its moved parameters changed (laid out: that effect only)
        names = self._fit_names[Condition(*test.condition)][1]
        tires = [self._copy_tire(tire, self._moved(names, values, p)) for p in points]
        results = None
        if frozen.engine == "numba":
            plan = self._plan_of(i)
            if plan is not None:
                buffers = [plan.buffer(t, self._layouts) for t in tires]
                if all(b is not None for b in buffers):
                    results = plan.copies(frozen, buffers, serial=True)
        if results is None:
            from .replay_grid import replay_copies_on_grid  # lazy: the grid integrator only for replays
            results = replay_copies_on_grid(test, tires, frozen, engine=self.engine)
        outs = []
        for result, v in zip(results, points):
            outs.append(self._signals_or_error(i, v, result))
            if isinstance(outs[-1], ValueError):
                break
        return replayed, outs, time.perf_counter() - start

    def _copies_describe(self, i, values, points, base, copies) -> bool:
        """Whether run ``i``'s sensitivity copies describe its replays: checked once per run, on the
        column of the largest copy difference, against an independent replay of its point (a real
        replay, cached). They agree to O(h) (~1 % at the default grid) where the replay is smooth;
        a replay whose stiff modes the grid does not resolve (a wheel chattering on its hold)
        depends on the parameters through its matrices, which the copies hold: beyond 10 % apart
        the run's columns come from independent replays from then on (``copies_refused``)."""
        if i in self._copies_ok:
            return self._copies_ok[i]
        diffs = [np.linalg.norm(c - base) for c in copies]
        j = int(np.argmax(diffs))
        real = self.predict_run(i, points[j]) - base
        copy = copies[j] - base
        scale = max(np.linalg.norm(real), float(diffs[j]))
        ok = bool(scale == 0.0 or np.linalg.norm(copy - real) <= 0.1 * scale)
        self._copies_ok[i] = ok
        if not ok:
            self.copies_refused.append(self.tests[i].name)
        return ok

    def predict(self, values=None) -> np.ndarray:
        """Every run's :meth:`predict_run`, concatenated. On the compiled engine the runs not cached
        are replayed in two Python threads (the compiled ``ros2_grid`` releases the GIL; each
        replay is the same as alone, and the results are stored in run order)."""
        return np.concatenate(self.predict_runs(range(len(self.tests)), values))

    def predict_runs(self, runs, values=None) -> list:
        """:meth:`predict_run` of each run of ``runs``; on the compiled engine the runs not cached are
        replayed in two Python threads (as :meth:`predict`)."""
        runs = list(runs)
        todo = [i for i in runs if self._key(i, values) not in self._cache]
        if len(todo) > 1 and self.integrator == "grid" and self.engine != "numpy" and _replay_threads() > 1:
            for i in todo:
                self._plan_of(i)             # built here, not in the threads
                self.model(self.tests[i].condition, values)      # and the point's tire: one for all runs
            for i, replayed in zip(todo, _replay_pool().map(lambda i: self._replayed(i, values), todo)):
                self._keep_replayed(i, values, *replayed)
        return [self.predict_run(i, values) for i in runs]

    def subset(self, runs) -> "VehicleFitProblem":
        """The same problem on the runs ``runs`` (indices)."""
        sub = VehicleFitProblem([self.tests[i] for i in runs], self.builder, self.fixed, self.engine,
                                self.integrator, self.rtol, self.sensitivities)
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


#: Tires kept by :meth:`VehicleFitProblem.model` (and copy tires) before its cache starts again.
_TIRES_KEPT = 1024
#: The threads of :meth:`VehicleFitProblem.predict` (one pool for the process: starting threads per
#: prediction cost more than a short replay).
_POOL = []
os.register_at_fork(after_in_child=_POOL.clear)


def _derived_tire(kept: dict, key, parent, moved: dict):
    """``parent.with_parameters(moved)``, kept in ``kept`` under ``key`` with ``parent``
    (:func:`~vehsim.analysis.replay_plan.kept_by_identity`, at most :data:`_TIRES_KEPT`)."""
    return kept_by_identity(kept, key, parent, lambda: parent.with_parameters(moved), _TIRES_KEPT)


def _replay_pool():
    """The process's thread pool of :func:`_replay_threads` workers, made when first used (a forked
    child makes its own: the parent's threads do not exist there, and its pool would wait for them)."""
    if not _POOL:
        from concurrent.futures import ThreadPoolExecutor  # lazy: only for a fit that replays
        _POOL.append(ThreadPoolExecutor(_replay_threads(), thread_name_prefix="vehsim-replay"))
    return _POOL[0]


def _replay_threads() -> int:
    """Python threads for the runs of one prediction: 2 where there are 2 cores or more, at most the
    batch loops' cap (:func:`vehsim.vehicle.threads.loop_threads`)."""
    from ..vehicle.threads import loop_threads  # lazy: the compiled engine's thread rules
    cap = loop_threads()
    return max(1, min(2, os.cpu_count() or 1, cap if cap is not None else 2))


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
    steps = [0.2 if (values[k] - lo[j]) / (hi[j] - lo[j]) <= 0.8 else -0.2 for j, k in enumerate(names)]
    problem.prefetch([values | {k: values[k] + steps[j] * (hi[j] - lo[j])} for j, k in enumerate(names)])
    for j, k in enumerate(names):
        step = steps[j]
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


def forward_jacobian(fun, u, r, columns=None, prefetch=None, copies=None):
    """``d fun / d u`` by forward differences of :data:`DIFF_STEP` (backwards at the upper bound);
    ``prefetch(points)``, if given, is called first with every column's point (to replay them in one
    call, :meth:`VehicleFitProblem.prefetch`). With ``copies(u, points) -> (f_u, [f_point, ...])``
    (``fun``'s values from sensitivity copies, :meth:`VehicleFitProblem.copy_predictions`) the
    columns are ``(f_point - f_u) / step`` instead, and ``fun`` is not called."""
    columns = range(u.size) if columns is None else columns
    J = np.zeros((r.size, u.size))
    points = []
    for j in columns:
        h = DIFF_STEP if u[j] + DIFF_STEP <= 1.0 else -DIFF_STEP
        up = u.copy()
        up[j] = u[j] + h
        points.append((j, up))
    if copies is not None:
        f_u, values = copies(u, [up for _, up in points])
        for (j, up), f_up in zip(points, values):
            J[:, j] = (f_up - f_u) / (up[j] - u[j])
        return J
    if prefetch is not None:
        prefetch([up for _, up in points])
    for j, up in points:
        J[:, j] = (fun(up) - r) / (up[j] - u[j])
    return J


@on_one_blas_thread
def levenberg_marquardt(fun, jac, u0, *, tol: float = FIT_TOL, max_iterations: int = 60, free=None):
    """Minimise ``|fun(u)|^2`` on the unit cube by Levenberg-Marquardt with an active set, to convergence.

    ``jac(u, r)`` is ``d fun / d u``; only the parameters ``free`` (indices, default all) move.
    Each iteration takes the Jacobian at the current point and stops when the Gauss-Newton step
    (parameters on a bound that the step would push out held there) promises to lower the cost by
    less than ``tol`` of it, or when the last accepted step lowered it by less than that: the
    stated tolerance on the cost (as ``least_squares``' ``ftol``); the Jacobian of the result is
    then the one at the optimum (what the standard errors and the fold refits use). Else
    Marquardt-damped steps (``lambda diag(J^T J)``) are tried until one lowers the cost; when not
    even a step damped by ``lambda = 1e4`` (a short gradient step) does, though the model promised
    more than ``tol`` of the cost, the fit is reported **not** converged ("stalled near its start",
    no parameter moved by 0.1 % of its range, or "after it moved"): on a smooth cost that cannot happen away from the tolerance, so the Jacobian
    does not describe the cost there (issue 14: a locked wheel chattering on too coarse a replay
    grid stalled a fit at its start, reported as converged until then). Returns an
    ``OptimizeResult`` (``x, cost = |r|^2 / 2, fun, jac, nfev, njev, nit, success, status,
    message``) like ``least_squares``'.
    """
    from scipy.optimize import OptimizeResult  # lazy: scipy.optimize only when a fit runs
    u = np.clip(np.asarray(u0, float), 0.0, 1.0)
    r = fun(u)
    cost = float(r @ r)
    u_start = u.copy()
    lam, nfev, njev, fall = 1e-3, 1, 0, np.inf
    movable = list(range(u.size)) if free is None else list(free)
    success, message = False, f"not converged in {max_iterations} iterations"
    for it in range(max_iterations + 1):
        J = jac(u, r)
        njev += 1
        delta = _bounded_step(-J, r, u, movable)
        predicted = float(np.sum((J @ delta) ** 2))
        if predicted <= tol * max(cost, 1e-300) or fall <= tol * max(cost, 1e-300):
            success, message = True, f"converged: a step lowers the cost by < {tol:g} of it"
            break
        if it == max_iterations:
            break
        g = -J.T @ r
        free = [j for j in movable if not ((u[j] <= 0.0 and g[j] < 0) or (u[j] >= 1.0 and g[j] > 0))]
        accepted = False
        for _ in range(10):
            step = np.zeros_like(u)
            if free:
                Jf = J[:, free]
                H = Jf.T @ Jf
                H = H + lam * np.diag(np.maximum(np.diag(H), 1e-12 * max(float(np.max(np.diag(H))), 1e-300)))
                step[free] = np.linalg.solve(H, g[free])
            trial = np.clip(u + step, 0.0, 1.0)
            r_trial = fun(trial)
            nfev += 1
            c_trial = float(r_trial @ r_trial)
            if c_trial < cost:
                accepted = True
                lam = max(lam / 3.0, 1e-9)
                break
            lam *= 4.0
        if not accepted:
            # the model promised more than the tolerance, yet no step, however damped, lowers the cost:
            # the sensitivities do not describe it here (a rough replay, issue 14), which is not a minimum
            # "near its start": no parameter moved by more than 0.1 % of its range (the unit cube)
            where = "near its start" if float(np.max(np.abs(u - u_start))) <= 1e-3 else "after it moved"
            success, message = False, (f"stalled {where}: no damped step lowers the cost, though the Gauss-Newton "
                                       f"model promised {predicted:.3g} of {cost:.6g} (tolerance {tol:g} of it): the "
                                       "sensitivities do not describe the replay error here (a rough replay?)")
            break
        fall = cost - c_trial
        u, r, cost = trial, r_trial, c_trial
    return OptimizeResult(x=u, cost=0.5 * cost, fun=r, jac=J, nfev=nfev, njev=njev, nit=it, success=success,
                          status=1 if success else 0, message=message)


def solve_vehicle(problem: VehicleFitProblem, names, start: dict, *, extra_starts=(), max_nfev: int = 60):
    """Least squares over ``names`` from ``start`` and ``extra_starts``; ``(values, result)`` of the best.

    Run to convergence (:func:`levenberg_marquardt`: the Gauss-Newton step at the optimum lowers
    the cost by less than :data:`FIT_TOL` of it); ``max_nfev`` bounds its iterations (60) as a
    safeguard only, and a fit it stops has ``result.success`` False and says so in its message.
    Sensitivities are forward differences of :data:`DIFF_STEP` in the unit cube (inwards at a
    bound), one sensitivity copy of every run per parameter (:func:`forward_jacobian`,
    :meth:`VehicleFitProblem.copy_predictions`; independent replays with ``sensitivities="replays"``).
    """
    values0 = problem.defaults() | dict(start)
    if not names:
        return values0, None
    lo, hi = problem.bounds(names)
    span = hi - lo

    def values_of(u):
        return values0 | dict(zip(names, lo + np.clip(u, 0.0, 1.0) * span))

    def fun(u):
        return problem.y - problem.predict(values_of(u))

    def copies(u, points):
        base, preds = problem.copy_predictions(values_of(u), [values_of(p) for p in points])
        return problem.y - base, [problem.y - p for p in preds]

    def jac(u, r):
        if problem.sensitivities == "copies":
            return forward_jacobian(fun, u, r, copies=copies)
        return forward_jacobian(fun, u, r, prefetch=lambda points: problem.prefetch([values_of(p) for p in points]))

    best = None
    for s in [values0, *extra_starts]:
        # strictly inside the bounds: a start on a bound (an effect's default 0) has a one-sided gradient
        u0 = np.clip((np.array([s.get(k, values0[k]) for k in names]) - lo) / span, 1e-3, 1.0 - 1e-3)
        res = levenberg_marquardt(fun, jac, u0, max_iterations=max_nfev)
        if best is None or res.cost < best.cost:
            best = res
    return values_of(best.x), best


def _bounded_step(A, r, u, free):
    """Least-squares step ``A delta ~ r`` over the columns ``free``, keeping parameters on a bound of
    the unit cube whose step would leave it (an active set: they are dropped and the step recomputed)."""
    free = list(free)
    delta = np.zeros_like(u)
    for _ in range(len(free) + 1):
        delta[:] = 0.0
        if not free:
            break
        delta[free] = np.linalg.lstsq(A[:, free], r, rcond=1e-10)[0]
        out = [j for j in free if (u[j] <= 0.0 and delta[j] < 0) or (u[j] >= 1.0 and delta[j] > 0)]
        if not out:
            break
        free = [j for j in free if j not in out]
    return delta




def refit_chord(problem: VehicleFitProblem, names, values: dict, sensitivity, runs=None, *, rows=None,
                tol: float = REFIT_TOL, max_iterations: int = 30, min_chi2: float = 1.0) -> dict:
    """Refit ``names`` on some samples from ``values``, to convergence (the cross-validation folds).

    ``sensitivity`` is ``d prediction / d u`` (unit-cube coordinates, all samples of ``problem``)
    at ``values``, e.g. ``-res.jac`` of the full fit. The samples are those of the runs ``runs``
    (indices) or the boolean mask ``rows``; only the runs with samples there are replayed. The
    cost of those samples is minimised by :func:`levenberg_marquardt` from ``values`` until a
    step lowers it by less than ``tol`` of it (:data:`REFIT_TOL`): a stated tolerance on the cost,
    not an iteration count, so that the refit's result does not depend on where a count stopped
    it. Its first Jacobian is ``sensitivity``'s rows (the chord: for folds of time blocks within
    every run, the training rows' Jacobian at the full optimum *is* those rows of it, which saves
    ``len(names)`` replays of every run); later ones are recomputed. Parameters those samples do
    not see (``|column|^2 < min_chi2``) stay at ``values``. ``problem.refit_log`` records
    ``(iterations, converged)`` of each call.
    """
    if not names:
        return dict(values)
    if rows is None:
        rows = np.isin(problem.run_of, list(runs))
    rows = np.asarray(rows, bool)
    used = sorted({int(i) for i in np.unique(problem.run_of[rows])})
    lo, hi = problem.bounds(names)
    span = hi - lo
    A = np.asarray(sensitivity)[rows]
    seen = np.flatnonzero(np.sum(A**2, axis=0) > min_chi2)
    if seen.size == 0:
        return dict(values)
    u = (np.array([values[k] for k in names]) - lo) / span
    y = problem.y[rows]

    def at(u):
        return dict(values) | dict(zip(names, lo + u * span))

    def residual(v):
        pred = np.empty(problem.n)
        for i, out in zip(used, problem.predict_runs(used, v)):
            pred[problem.run_of == i] = out
        return y - pred[rows]

    first = [True]

    def fun(u):
        return residual(at(u))

    def jac(u, r):
        if first[0]:              # the chord: the full fit's Jacobian, exact for these rows at its optimum
            first[0] = False
            return -A
        if problem.sensitivities == "copies":
            return forward_jacobian(fun, u, r, seen, copies=copies)
        return forward_jacobian(fun, u, r, seen, prefetch=lambda points: problem.prefetch([at(p) for p in points], used))

    def copies(u, points):
        base, preds = problem.copy_predictions(at(u), [at(p) for p in points], used)
        return y - base[rows], [y - p[rows] for p in preds]

    res = levenberg_marquardt(fun, jac, u, tol=tol, max_iterations=max_iterations, free=seen)
    u, iterations, converged = res.x, res.nit, bool(res.success)
    if not hasattr(problem, "refit_log"):
        problem.refit_log = []
    problem.refit_log.append((iterations, converged))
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


@on_one_blas_thread
def fit_vehicle(tests, base="double", effects=(), *, candidates=(), parameters=None, fixed=None, x0=None,
                starts: int = 1, identifiability: bool = True, engine: str = "auto",
                max_nfev: int = 60) -> VehicleFitResult:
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
