r"""Many cars in one ODE system: :func:`simulate_batch`.

A sweep runs the same manoeuvre hundreds of times with different numbers (amplitude, frequency,
speed, brake force, target slip). Integrating them one by one pays the Python overhead of
``solve_ivp`` and of the right-hand side per car; :func:`simulate_batch` stacks the cars into one
state vector instead and evaluates :class:`~vehsim.vehicle.two_track.TwoTrackSystem` once per
solver call for all of them (its right-hand side accepts states of shape ``(n_states, n_batch)``).

How the manoeuvres enter
------------------------
The cars share the manoeuvre *class* and every structural choice (mode, controller states,
events, ``None`` vs a number); their numeric fields may differ. :class:`BatchManeuver` builds one
instance of the manoeuvre's own class whose differing fields are arrays over the cars (``(n,)``
for a number, ``(m, n)`` for a tuple of ``m`` numbers such as a per-wheel target slip), so the
class's own vectorised ``steer``/``torques``/controller formulas run unchanged on the batch.
Before integrating, the batched right-hand side is compared with each car's own at a few times
(to 1e-9); a manoeuvre whose formula does not broadcast over its parameters is rejected with an
error naming it, never integrated wrongly.

State layout and Jacobian
-------------------------
Car-major: car ``i``'s states are ``y[i * n_states:(i + 1) * n_states]``. Cars do not interact, so
the Jacobian is block diagonal: ``jac_sparsity`` for BDF and Radau (finite differences then need
``n_states`` grouped evaluations, one vectorised call), and a band of half-width
``n_states - 1`` (``lband = uband``) for LSODA.

Stops (terminal events) per car
-------------------------------
Every car has its own copy of each manoeuvre event, evaluated for all cars in one vectorised call
per solver step. When a car's terminal event fires (braking to standstill), the integration stops
at that event, exactly as :func:`~vehsim.vehicle.simulate` ends that car's run: its samples up to
the event and the event state itself are its result. The car then *leaves the system* (masking by
removal): its state is frozen at the event state for the rest of the batch, with zero derivative,
and the remaining cars continue from the event time in a fresh ``solve_ivp`` call. The frozen
car's result is therefore unaffected by the others after its stop. The restart resets the step
size and order of the other cars' integration (order-1 steps taken up to the tolerance), which
adds an error of O(rtol) to each car still running, per restart. Measured (open-loop stops from
30-70 km/h, rtol 1e-4): a per-case run's stopping distance is within 1e-6 of an rtol = 1e-8
reference, a batch's within 4e-4 for 5 cars and 1.6e-3 for 20 cars with BDF (3e-4 with LSODA).
Tighten ``rtol`` for large braking batches; ``vehsim sweep`` does not batch stopping manoeuvres
by default (:data:`vehsim.sweep.cases.BATCH_STOPPING_MANEUVERS`). Cars with a shorter
``duration_s`` leave the same way at their end time. The batch ends when every car has stopped or
reached its end.

Accuracy
--------
The solver controls the RMS of the scaled error over *all* states of the active cars (scipy's
error norm), so a step is accepted when the cars' errors are small *on average*. For cars of one
manoeuvre with similar dynamics (what a sweep batches) the per-car error is of the same order as
in a single run, and the step size is set by the most demanding car, which makes the others more
accurate, not less. Results agree with per-car :func:`~vehsim.vehicle.simulate` runs within a
small multiple of ``rtol`` (``tests/test_vehicle_batch.py`` checks the metrics; see
``docs/performance.md`` for the measured deviation). Tighten ``rtol`` for heterogeneous batches.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from scipy.sparse import csr_matrix, identity, kron

from .integrate import LOOP_METHODS, RightHandSide, integrate, loop_result
from .params import VehicleParams
from .road import resolve_road
from .simulate import SimulationResult, _resolve_tire, finish_result, run_attrs, solver_settings
from .two_track import State, TwoTrackSystem

__all__ = ["simulate_batch", "BatchManeuver", "BatchError"]

#: Method of a batch whose manoeuvre defaults to ``odeint`` (which cannot stop cars one by one).
BATCH_DEFAULT_METHOD = "BDF"
#: Tolerances of such a batch (BDF over the stacked cars, with the manoeuvres' step bound).
#: Measured on 40 random sine steers (20-120 km/h, 0.5-8 deg, 0.3-2.5 Hz, multi tire) against
#: converged single runs (rtol 1e-9): worst metric error 0.60 % at rtol 1e-3, 0.19 % at 1e-4,
#: 0.016 % at 1e-5, for 1.0 : 1.23 : 1.83 of the time; 1e-4 keeps every metric within the 1 %
#: of docs/vehicle.md "Accuracy of the defaults" at the lowest cost.
BATCH_DEFAULT_RTOL = 1e-4
BATCH_DEFAULT_ATOL = 1e-7
#: Relative agreement required between the batched and the per-car right-hand side at setup.
_CHECK_RTOL = 1e-9
#: Cars checked against their own right-hand side at setup (evenly spread over the batch).
_CHECK_CARS = 64


class BatchError(ValueError):
    """The manoeuvres, vehicles or tires given to :func:`simulate_batch` cannot share one ODE system."""


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _equal(a, b) -> bool:
    if a is b:
        return True
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and bool(np.array_equal(a, b))
    try:
        return bool(a == b)
    except (ValueError, TypeError):     # containers of arrays
        return False


class BatchManeuver:
    """Stacked parameters of prepared manoeuvres of one class, as one instance of that class.

    Parameters
    ----------
    prepared : sequence of Maneuver
        Manoeuvres of one class, each already ``prepare``-d for the (common) vehicle and road.

    Raises
    ------
    BatchError
        If the classes differ, or a field differs in something other than its numbers (a mode,
        ``None`` vs a value, a flag).

    Notes
    -----
    :meth:`instance` ``(k)`` is an object of the manoeuvre's own class (built without
    ``__init__``, so without re-validation) whose differing fields are arrays with ``k`` columns
    per car, car-major (``np.repeat``): the layout of a vectorised right-hand-side call with ``k``
    state vectors per car, as the finite-difference Jacobian makes.
    """

    def __init__(self, prepared):
        prepared = list(prepared)
        if not prepared:
            raise BatchError("simulate_batch needs at least one manoeuvre")
        cls = type(prepared[0])
        others = sorted({type(p).__name__ for p in prepared if type(p) is not cls})
        if others:
            raise BatchError(f"simulate_batch integrates manoeuvres of one class; got {cls.__name__} and "
                             f"{', '.join(others)}: run each class as its own batch")
        if not dataclasses.is_dataclass(cls):
            raise BatchError(f"simulate_batch needs dataclass manoeuvres (as vehsim.maneuvers.Maneuver); "
                             f"{cls.__name__} is not one")
        self.cls = cls
        self.size = len(prepared)
        derived = tuple(prepared[0].derived_fields())
        common, varying = {}, {}
        for f in dataclasses.fields(cls):
            if f.name in derived:
                continue
            values = [getattr(p, f.name) for p in prepared]
            first = values[0]
            if all(_equal(v, first) for v in values[1:]):
                common[f.name] = first
            elif all(_is_number(v) for v in values):
                varying[f.name] = np.array(values, float)                       # (n,)
            elif all(isinstance(v, tuple) and len(v) == len(first) and all(_is_number(x) for x in v)
                     for v in values):
                varying[f.name] = np.array(values, float).T                     # (m, n)
            else:
                other = next(v for v in values if not _equal(v, first))
                label = f.name if not f.name.startswith("_") else f"{f.name} (set by prepare)"
                raise BatchError(f"simulate_batch: the {cls.__name__} manoeuvres differ in {label} ({first!r} vs "
                                 f"{other!r}), which is not a number the cars can carry side by side; run the "
                                 f"different {f.name} values as separate batches")
        self.common, self.varying, self.derived = common, varying, derived
        self._cache = {}

    def instance(self, k: int = 1):
        """The stacked manoeuvre for ``k`` state columns per car (cached)."""
        if k not in self._cache:
            obj = object.__new__(self.cls)
            for name, value in self.common.items():
                object.__setattr__(obj, name, value)
            for name, value in self.varying.items():
                object.__setattr__(obj, name, np.repeat(value, k, axis=-1) if k > 1 else value)
            for name, value in obj.derived_fields().items():
                object.__setattr__(obj, name, value)
            self._cache[k] = obj
        return self._cache[k]


class _BatchRhs(RightHandSide):
    """Flat car-major state -> flat derivative through the batched :class:`TwoTrackSystem`: the
    :class:`~vehsim.vehicle.integrate.RightHandSide` of a batch (``y`` of shape (N,) or, from a
    vectorised finite-difference Jacobian, (N, k)). :meth:`cars` names the cars of a recorded problem.
    """

    def __init__(self, vehicle, road, batch: BatchManeuver, cars, n_states):
        super().__init__()
        self.vehicle, self.road, self.batch = vehicle, road, batch
        self.cars, self.n_cars, self.n_states = cars, len(cars), n_states
        self._systems = {}

    def system(self, k):
        if k not in self._systems:
            self._systems[k] = TwoTrackSystem(self.vehicle, self.road, self.batch.instance(k))
        return self._systems[k]

    def stacked(self, y):
        """(n_states, n_cars * k) state matrix and k of a flat state."""
        n, ns = self.n_cars, self.n_states
        if y.ndim == 1:
            return np.ascontiguousarray(y.reshape(n, ns).T), 1
        k = y.shape[1]
        return np.ascontiguousarray(y.reshape(n, ns, k).transpose(1, 0, 2).reshape(ns, n * k)), k

    def evaluate(self, t, y):
        Y, k = self.stacked(y)
        dY = self.system(k).evaluate(t, Y)
        n, ns = self.n_cars, self.n_states
        if y.ndim == 1:
            return dY.T.ravel(), None
        return dY.reshape(ns, n, k).transpose(1, 0, 2).reshape(n * ns, k), None

    def problem_cars(self):
        """The cars (indices into the batch's manoeuvres) whose derivative was not finite, or None."""
        if self.problem is None or self.problem[3] is None:
            return None
        return sorted({int(self.cars[row // self.n_states]) for row in self.problem[3]})


class _EventValues:
    """Every car's value of every manoeuvre event at one (t, y), computed once per solver step."""

    def __init__(self, rhs: _BatchRhs, events):
        self.rhs, self.events = rhs, events
        self._key = None
        self._values = None

    def __call__(self, t, y):
        if self._key is None or self._key[0] is not y or self._key[1] != t:
            Y, _ = self.rhs.stacked(y)
            state = State(Y, self.rhs.system(1).layout)
            self._values = np.stack([np.broadcast_to(np.asarray(e.function(t, state), float), (self.rhs.n_cars,))
                                     for e in self.events])
            self._key = (y, t)
        return self._values


class _CarEvent:
    """``solve_ivp`` event: event ``e`` of car ``j`` (picks it out of :class:`_EventValues`)."""

    def __init__(self, values: _EventValues, e: int, j: int, event):
        self.values, self.e, self.j = values, e, j
        self.terminal, self.direction = event.terminal, event.direction

    def __call__(self, t, y):
        return float(self.values(t, y)[self.e, self.j])


def _block_sparsity(n_cars, n_states):
    """Block-diagonal sparsity of the car-major batch Jacobian (each car couples only its own states)."""
    return csr_matrix(kron(identity(n_cars, format="csr"), np.ones((n_states, n_states)), format="csr"))


def _check_vehicle(vehicle, n):
    if vehicle is None:
        return VehicleParams()
    if isinstance(vehicle, VehicleParams):
        return vehicle
    if isinstance(vehicle, (list, tuple)):
        if len(vehicle) != n:
            raise BatchError(f"simulate_batch: {len(vehicle)} vehicles for {n} manoeuvres; give one VehicleParams "
                             "(or one per manoeuvre, all equal)")
        if not all(isinstance(v, VehicleParams) for v in vehicle):
            raise TypeError("simulate_batch: every vehicle must be a VehicleParams")
        different = [i for i, v in enumerate(vehicle) if v != vehicle[0]]
        if different:
            names = sorted(k for k, a in vehicle[0].to_dict().items() if vehicle[different[0]].to_dict()[k] != a)
            raise BatchError(f"simulate_batch integrates one vehicle; vehicle {different[0]} differs from vehicle 0 in "
                             f"{', '.join(names)}: group the manoeuvres by vehicle and call simulate_batch per group "
                             "(vehsim sweep does this)")
        return vehicle[0]
    raise TypeError(f"vehicle must be a VehicleParams, got {type(vehicle).__name__}")


def _check_batch_rhs(rhs: _BatchRhs, systems, Y0, times):
    """Compare the batched right-hand side with each car's own (raises BatchError on a mismatch)."""
    n = Y0.shape[1]
    picks = np.unique(np.linspace(0, n - 1, min(n, _CHECK_CARS)).round().astype(int))
    system = rhs.system(1)
    for t in times:
        try:
            dY = system.evaluate(t, Y0)
        except Exception as exc:  # noqa: BLE001 - reported with the manoeuvre's name
            raise BatchError(f"simulate_batch: {rhs.batch.cls.__name__} cannot be evaluated with its parameters as "
                             f"arrays over the cars ({type(exc).__name__}: {exc}); its steer/torques are not "
                             "vectorised over the differing fields - run these cases one by one with simulate") from None
        for j in picks:
            own = systems[j].evaluate(t, Y0[:, j])
            scale = np.maximum(np.abs(own), 1.0)
            if not (np.shape(dY[:, j]) == np.shape(own) and np.all(np.abs(dY[:, j] - own) <= _CHECK_RTOL * scale)):
                varying = ", ".join(rhs.batch.varying) or "nothing"
                raise BatchError(f"simulate_batch: the batched {rhs.batch.cls.__name__} (fields varied: {varying}) "
                                 f"gives car {j} a different right-hand side at t = {t:.3g} s than its own run; the "
                                 "manoeuvre's formulas do not broadcast over these fields - run them one by one "
                                 "with simulate")


def _stacked_heads(engine, batch: BatchManeuver, system0, head0):
    """Every car's leading buffer values (vehicle, steer, torque and event records, :func:`compiled._input_values`)
    as one (n_cars, size) array, from the stacked manoeuvre (:meth:`BatchManeuver.instance`: its
    differing fields arrays over the cars) in one vectorised pass instead of one packing per car; or
    None when a record field does not come out as a number or a column per car (then the cars are
    packed one by one). :func:`_compiled_cars` checks rows against the cars' own packing."""
    stacked = batch.instance(1)
    inputs = engine._maneuver_kernels(stacked)
    own = engine._maneuver_kernels(system0.maneuver)
    if isinstance(inputs, str) or isinstance(own, str):
        return None
    n = batch.size
    pairs = [(system0.record(1), system0.record(1)), (inputs[1], own[1]), (inputs[3], own[3])]
    events, events0 = tuple(stacked.events()), tuple(system0.maneuver.events())
    if len(events) != len(events0):
        return None
    for event, event0 in zip(events, events0):      # then each compiled event's record, as _pack lays them
        if not engine._compiled_event(event0):
            break
        pairs.append((event.function.record(), event0.function.record()))
    columns = []
    for record, ref in pairs:
        if type(record) is not type(ref):
            return None
        for value, first in zip(record, ref):
            value, first = np.asarray(value, np.float64), np.asarray(first, np.float64)
            if value.shape == first.shape:                      # the same for every car
                if not np.array_equal(value, first, equal_nan=True):
                    return None
                columns.append(np.broadcast_to(first.ravel(), (n, first.size)))
            elif first.ndim == 0 and value.shape == (n,):       # a number per car
                columns.append(value[:, None])
            elif first.ndim == 1 and value.shape == (first.size, n):    # a tuple per car
                columns.append(value.T)
            else:
                return None
    heads = np.concatenate(columns, axis=1) if columns else np.zeros((n, 0))
    return heads if heads.shape[1] == head0.size else None


def _compiled_cars(systems, prefix="bdf", batch: BatchManeuver | None = None):
    """``(<prefix>_batch, P)`` when every car's system compiles to one generated module (the cars differ
    only in numbers: one source, one buffer per car, ``P`` of shape (n_cars, size)), else None.

    With ``batch`` (the cars' stacked manoeuvre) the cars' leading values come from one vectorised
    pass (:func:`_stacked_heads`); every :data:`_CHECK_CARS`-th car and the last are then packed on
    their own and must give the same buffer, bit for bit, or the cars are packed one by one."""
    from . import compiled as engine  # lazy: numba only when the compiled batch runs

    if not engine.ctire.numba_available():
        return None
    reason, first = engine._pack(systems[0])
    if reason:
        return None
    source, bindings, (buffer,) = first
    if "EVENTS_UNSUPPORTED" in source:
        return None
    # the cars share road and tires: their buffers differ in the leading vehicle/steer/torque records
    # only (compiled._input_values); every _CHECK_CARS-th car and the last are packed in full to check
    kernels, head = engine._input_values(systems[0])
    tail = buffer[head.size:]
    last = len(systems) - 1

    def same_inputs(own):         # the car's input kernels are the first car's (its values may differ)
        return own is not None and all(a is b for a, b in zip(own[0][:2], kernels[:2])) and own[0][2] == kernels[2]

    def same_module(i, car):
        reason, packed = engine._pack(systems[i])
        return not (reason or packed[0] != source or packed[1].keys() != bindings.keys() or
                    any(packed[1][k] is not v for k, v in bindings.items()) or not np.array_equal(packed[2][0], car))

    P = None
    heads = None if batch is None else _stacked_heads(engine, batch, systems[0], head)
    if heads is not None:
        P = np.empty((len(systems), buffer.size))
        P[:, :head.size] = heads
        P[:, head.size:] = tail
        checked = sorted({*range(0, len(systems), _CHECK_CARS), last})
        for i in checked:
            own = engine._input_values(systems[i])
            if not same_inputs(own) or not np.array_equal(own[1], P[i, :head.size]) or not same_module(i, P[i]):
                P = None
                break
    if P is None:
        buffers = [buffer]
        for i, system in enumerate(systems[1:], 1):
            own = engine._input_values(system)
            if not same_inputs(own) or own[1].size != head.size:
                return None
            car = np.concatenate((own[1], tail))
            if (i % _CHECK_CARS == 0 or i == last) and not same_module(i, car):
                return None
            buffers.append(car)
        P = np.stack(buffers)
    try:
        loops = engine._compile(source, bindings)[1]
    except engine.CompileError:
        return None
    return loops[f"{prefix}_batch"], np.ascontiguousarray(P), loops["samples_at"]


class _CarSamples:
    """``derivatives_at`` of one car of a compiled batch (its parameter row in the shared module), as
    :meth:`vehsim.vehicle.compiled.CompiledRhs.derivatives_at`: the body signals of
    :func:`~vehsim.vehicle.simulate.finish_result` from the compiled right-hand side."""

    def __init__(self, samples, P):
        self.samples, self.P = samples, P

    def derivatives_at(self, t, Y):
        from .compiled import derivatives_at  # lazy: numba only when the compiled batch runs
        return derivatives_at(self.samples, self.P, t, Y)


def batch_loop_inputs(prepared, systems, events, dt_out):
    """``(t_end, grid, Y0, max_step, directions)``: the inputs of a compiled batch loop
    (:func:`vehsim.vehicle.ode_compiled.bdf_batch`) for the cars' prepared manoeuvres and systems:
    each car's end time, the shared output grid, the start states (cars x states), each car's step
    bound (its end time where the manoeuvre has none) and the events' directions."""
    t_end = np.array([float(p.duration_s) for p in prepared])
    grid = np.arange(0.0, t_end.max() + 0.5 * dt_out, dt_out)
    Y0 = np.ascontiguousarray(np.stack([s.initial_state(p.initial_speed_mps) for s, p in zip(systems, prepared)]))
    max_step = np.array([float(getattr(p, "max_step_s", np.inf)) for p in prepared])
    max_step = np.ascontiguousarray(np.where(np.isfinite(max_step), max_step, t_end))
    directions = np.array([float(e.direction) for e in events], np.float64)
    return t_end, grid, Y0, max_step, directions


def _run_compiled_batch(loop, P, prepared, systems, events, rtol, atol, dt_out):
    """Every car with its own step control in one compiled call across the cores
    (:func:`vehsim.vehicle.ode_compiled.bdf_batch`): per car ``(t, Y, event times, success,
    message, nfev)``, exactly what :func:`~vehsim.vehicle.simulate` gives that car alone."""
    n = len(prepared)
    t_end, grid, Y0, max_step, directions = batch_loop_inputs(prepared, systems, events, dt_out)
    ns = Y0.shape[1]
    Yout = np.zeros((n, ns, grid.size))
    Y_event = np.zeros((n, ns))
    info = np.zeros((n, 8))
    with np.errstate(all="ignore"):
        loop(0.0, t_end, Y0, P, grid, float(rtol), float(atol), max_step, directions, Yout, Y_event, info)
    out = []
    # the grid increases: a car's samples are a prefix of it (views; loop_result copies its own part)
    ends = np.searchsorted(grid, t_end, side="right")
    for i in range(n):
        sol = loop_result(info[i], grid[:ends[i]], Yout[i][:, :ends[i]], Y_event[i], len(events))
        t, Y = sol.t, sol.y
        times = {}
        for e, te, ye in zip(events, sol.t_events, sol.y_events):
            times[e.name] = np.asarray(te, float)
            if e.terminal and len(te) and (len(t) == 0 or te[-1] > t[-1]):
                t = np.append(t, te[-1])
                Y = np.column_stack((Y, ye[-1]))
        message = f"{sol.message} (one of {n} cars integrated in one compiled call by simulate_batch)"
        out.append((t, Y, times, bool(sol.success), message, int(info[i, 2])))
    return out


def _simulate_compiled_batch(maneuvers, tire, vehicle, road, method, rtol, atol, dt_out, contributions):
    """:func:`simulate_batch` on the compiled loop, or None when the cars do not share one module."""
    resolved = resolve_road(road, tire)
    prepared = [m.prepare(vehicle, resolved) for m in maneuvers]
    batch = BatchManeuver(prepared)         # the same contract (and errors) as the numpy batch
    first = TwoTrackSystem(vehicle, resolved, prepared[0])
    systems = [first] + [first.with_maneuver(p) for p in prepared[1:]]
    found = _compiled_cars(systems, LOOP_METHODS[method], batch)
    if found is None:
        return None
    loop, P, samples = found
    events = tuple(prepared[0].events())
    start = time.perf_counter()
    runs = _run_compiled_batch(loop, P, prepared, systems, events, rtol, atol, dt_out)
    wall = time.perf_counter() - start
    results = []
    for i, (t, Y, times, success, message, nfev) in enumerate(runs):
        attrs = run_attrs(prepared[i], vehicle, tire, road, method, rtol, atol)
        attrs["engine"] = "numba"
        results.append(finish_result(systems[i], prepared[i], t, Y, times, success, message, attrs, contributions,
                                     nfev=nfev, wall_time_s=wall / len(prepared),
                                     rhs=None if samples is None else _CarSamples(samples, P[i]), lazy_signals=True))
    return results


def simulate_batch(maneuvers, tire=None, vehicle: VehicleParams | None = None, road=None, method: str | None = None,
                   rtol: float | None = None, atol: float | None = None, *, output_step_s: float | None = None,
                   contributions: bool = True, engine: str = "auto") -> list[SimulationResult]:
    """Run many variants of one manoeuvre as one ODE system; one result per manoeuvre.

    Each result is what :func:`~vehsim.vehicle.simulate` returns for that manoeuvre alone (same
    samples, signals, events, attributes and metrics, the latter from the manoeuvre's own
    ``metrics`` on the car's own trajectory), computed from one ``solve_ivp`` over the stacked
    state (one per segment between cars' stops, module docstring). On the compiled loop a car's
    body signals and per-wheel arrays are evaluated when first read, and a metric's peak of a body
    signal near the peak only (:class:`~vehsim.vehicle.simulate.LazyBodySignals`: the same values).

    Parameters
    ----------
    maneuvers : sequence of Maneuver
        Manoeuvres of one class that differ only in numeric parameters (speed, amplitude,
        frequency, brake force, target slip, duration ...).
    tire, road : optional
        As for :func:`~vehsim.vehicle.simulate`; the same for every car.
    vehicle : VehicleParams or sequence of VehicleParams, optional
        One vehicle for every car (a sequence is accepted if all its entries are equal).
    method, rtol, atol : optional
        ``solve_ivp`` settings; default the manoeuvre class's, as in ``simulate``, except that a
        class defaulting to ``"odeint"`` (no events, single runs) is batched with
        :data:`BATCH_DEFAULT_METHOD` (BDF) at :data:`BATCH_DEFAULT_RTOL` /
        :data:`BATCH_DEFAULT_ATOL`. BDF and Radau get the block-diagonal ``jac_sparsity``, LSODA
        the equivalent band; the step is bounded by the manoeuvres' ``max_step_s``.
    output_step_s : float, optional
        Output sample spacing [s] (default ``maneuver.output_step_s``).
    contributions : bool
        Also evaluate each tire effect's force contribution.

    Returns
    -------
    list of SimulationResult
        In the order of ``maneuvers``. ``nfev`` counts the batched right-hand-side evaluations
        (each covering every car then active) while the car was integrated; ``wall_time_s`` is the
        car's share (batch wall time / number of cars). If the solver fails, every car still
        running gets ``success=False``, its samples up to the failure and a message naming the
        cars whose derivative was not finite (rerun them with ``simulate``).

    Raises
    ------
    BatchError
        The manoeuvres are of different classes or differ in a non-numeric field, or the vehicles
        differ (group by vehicle, as ``vehsim sweep`` does).

    Examples
    --------
    >>> from vehsim.maneuvers import make_maneuver
    >>> runs = simulate_batch([make_maneuver("sine-steer", amplitude_deg=a, duration_s=2.0) for a in (1, 2)],
    ...                       tire="double")
    >>> [r.success for r in runs], runs[1].metrics["peak_yaw_rate_radps"] > runs[0].metrics["peak_yaw_rate_radps"]
    ([True, True], True)
    """
    maneuvers = list(maneuvers)
    if not maneuvers:
        raise BatchError("simulate_batch needs at least one manoeuvre")
    for m in maneuvers:
        if not hasattr(m, "steer") or not hasattr(m, "initial_speed_mps"):
            raise TypeError(f"maneuvers must be vehsim manoeuvres (see vehsim.maneuvers.MANEUVERS), got {m!r}")
    n = len(maneuvers)
    vehicle = _check_vehicle(vehicle, n)
    first = maneuvers[0]
    tire = _resolve_tire(tire)
    if method == "odeint":
        raise BatchError("simulate_batch integrates with solve_ivp (per-car stops are events): method='odeint' is "
                         "not available here; use 'BDF', 'Radau' or 'LSODA'")
    if engine not in ("auto", "numpy", "numba"):
        raise ValueError(f"engine must be one of auto, numpy, numba, got {engine!r}")
    given_rtol, given_atol = rtol, atol
    method, rtol, atol, dt_out = solver_settings(first, method, rtol, atol, output_step_s)
    if method in LOOP_METHODS and engine != "numpy":
        compiled = _simulate_compiled_batch(maneuvers, tire, vehicle, road, method, rtol, atol, dt_out, contributions)
        if compiled is not None:
            return compiled
        if engine == "numba":
            raise BatchError("simulate_batch(engine='numba'): these cars do not compile to one module (different "
                             "structure, an event without a compiled form, or different step bounds); use "
                             "engine='auto'")
    if method in LOOP_METHODS:      # the numpy batch: one stacked system under scipy's BDF
        method = BATCH_DEFAULT_METHOD
        rtol = BATCH_DEFAULT_RTOL if given_rtol is None else given_rtol
        atol = BATCH_DEFAULT_ATOL if given_atol is None else given_atol
    if method == "odeint":      # the manoeuvre's default for single runs: the batch keeps BDF
        method = BATCH_DEFAULT_METHOD
        # and its own tolerances (measured: BATCH_DEFAULT_RTOL's comment), unless the user set them
        rtol = BATCH_DEFAULT_RTOL if given_rtol is None else given_rtol
        atol = BATCH_DEFAULT_ATOL if given_atol is None else given_atol

    # the step bound of the manoeuvres (an input the solver must not step over, Maneuver.max_step_s)
    max_step = float(min(getattr(m, "max_step_s", np.inf) for m in maneuvers))
    resolved = resolve_road(road, tire)
    prepared = [m.prepare(vehicle, resolved) for m in maneuvers]
    batch = BatchManeuver(prepared)         # raises BatchError for unbatchable mixes
    systems = [TwoTrackSystem(vehicle, resolved, p) for p in prepared]
    layout = systems[0].layout
    ns = layout.size
    events = tuple(prepared[0].events())
    signature = [(e.name, bool(e.terminal), float(e.direction)) for e in events]
    for i, p in enumerate(prepared[1:], 1):
        if [(e.name, bool(e.terminal), float(e.direction)) for e in p.events()] != signature:
            raise BatchError(f"simulate_batch: manoeuvre {i} has different events than manoeuvre 0 "
                             f"({[e.name for e in p.events()]} vs {[e.name for e in events]}); run them separately")
    Y = np.stack([s.initial_state(p.initial_speed_mps) for s, p in zip(systems, prepared)], axis=1)
    t_end = np.array([float(p.duration_s) for p in prepared])
    grid = np.arange(0.0, t_end.max() + 0.5 * dt_out, dt_out)
    check = _BatchRhs(vehicle, resolved, batch, np.arange(n), ns)
    _check_batch_rhs(check, systems, Y, sorted({0.0, *(t_end.min() * np.array([0.27, 0.55, 0.81]))}))

    samples_t = [[] for _ in range(n)]
    samples_Y = [[] for _ in range(n)]
    event_times = [{e.name: [] for e in events} for _ in range(n)]
    nfev = np.zeros(n, int)
    status = [None] * n                      # None while running, then (success, message)
    active = np.arange(n)
    t0 = 0.0
    start = time.perf_counter()
    while active.size:
        t1 = float(t_end[active].min())
        if t1 <= t0:                                   # a stop exactly at another car's end time
            for car in active[t_end[active] <= t0]:
                status[car] = (True, f"The solver successfully reached the end of the integration interval. "
                                     f"(one of {n} cars integrated together by simulate_batch)")
            active = active[t_end[active] > t0]
            continue
        sub = BatchManeuver([prepared[i] for i in active]) if active.size < n else batch
        rhs = _BatchRhs(vehicle, resolved, sub, active, ns)
        values = _EventValues(rhs, sub.instance(1).events())
        car_events = [_CarEvent(values, e, j, event) for e, event in enumerate(events) for j in range(active.size)]
        in_segment = (grid > t0) | ((grid == t0) & (t0 == 0.0))
        t_eval = grid[in_segment & (grid <= t1)]
        on_grid = np.ones(t_eval.size, bool)
        if t_eval.size == 0 or t_eval[-1] < t1:        # the state at t1 is needed to continue
            t_eval = np.append(t_eval, t1)
            on_grid = np.append(on_grid, False)
        sol = integrate(rhs, (t0, t1), Y[:, active].T.ravel(), method, t_eval, events=car_events or None, rtol=rtol,
                        atol=atol, max_step=max_step, jac_sparsity=_block_sparsity(active.size, ns),
                        band=(ns - 1, ns - 1))
        nfev[active] += rhs.nfev
        if len(sol.t) == 0:                  # stopped before the segment's first output sample
            sol.t = np.zeros(0)
            sol.y = np.zeros((active.size * ns, 0))
        Ys = sol.y.reshape(active.size, ns, -1)
        keep = on_grid[:sol.t.size]
        for j, car in enumerate(active):
            samples_t[car].append(sol.t[keep])
            samples_Y[car].append(Ys[j][:, keep])
        stopped = []
        for k, (ev, te_all) in enumerate(zip(car_events, sol.t_events or ())):
            car = active[ev.j]
            recorded = event_times[car][events[ev.e].name]
            te_all = np.array([te for te in te_all if te not in recorded], float)   # not again at a restart
            if te_all.size:
                recorded.extend(te_all.tolist())
                if ev.terminal:
                    stopped.append((ev.j, float(te_all[-1]), np.asarray(sol.y_events[k][-1], float)))
        if sol.status == -1 or rhs.problem is not None:
            where = rhs.problem or (float(sol.t[-1]) if sol.t.size else t0, None, sol.message, None)
            bad = rhs.problem_cars()
            cars = "" if bad is None else f"; cars {bad} gave the non-finite derivative"
            message = (f"simulate_batch: solver {method} failed at t = {where[0]:.4g} s ({where[2]}; {sol.message}) "
                       f"while integrating {active.size} cars{cars}. Hint: rerun these manoeuvres one by one with "
                       "vehsim.vehicle.simulate (its message names the state), or try method='LSODA' / 'Radau'. "
                       "The samples up to the failure are kept.")
            for car in active:
                status[car] = (False, message)
            break
        if sol.status == 1 and stopped:
            j, te, y_event = min(stopped, key=lambda s: s[1])
            car = active[j]
            y_car = y_event.reshape(active.size, ns)
            before = np.concatenate(samples_t[car])
            if before.size == 0 or te > before[-1]:        # append the exact stop state, as simulate does
                samples_t[car].append(np.array([te]))
                samples_Y[car].append(y_car[j][:, None])
            status[car] = (True, f"{sol.message} (one of {n} cars integrated together by simulate_batch)")
            Y[:, active] = y_car.T
            t0 = te
            active = np.delete(active, j)
        else:
            finished = t_end[active] <= t1
            Y[:, active] = sol.y[:, -1].reshape(active.size, ns).T
            for car in active[finished]:
                status[car] = (True, f"{sol.message} (one of {n} cars integrated together by simulate_batch)")
            t0 = t1
            active = active[~finished]
    wall = time.perf_counter() - start

    results = []
    for i in range(n):
        t = np.concatenate(samples_t[i]) if samples_t[i] else np.zeros(0)
        Yi = np.concatenate(samples_Y[i], axis=1) if samples_Y[i] else np.zeros((ns, 0))
        success, message = status[i]
        times = {name: np.asarray(v, float) for name, v in event_times[i].items()}
        attrs = run_attrs(prepared[i], vehicle, tire, road, method, rtol, atol)
        attrs["engine"] = "numpy"            # TwoTrackSystem's right-hand side, batched
        results.append(finish_result(systems[i], prepared[i], t, Yi, times, success, message, attrs, contributions,
                                     nfev=int(nfev[i]), wall_time_s=wall / n))
    return results

