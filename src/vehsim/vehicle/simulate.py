"""Run a manoeuvre on the two-track model: :func:`simulate` and its :class:`SimulationResult`."""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..tires import TireModel, make_tire
from ..tires.kinematics import kinematics_unchecked
from .params import WHEELS, VehicleParams
from .road import resolve_road, road_from_attrs, tire_from_spec, tire_spec
from .compiled import loop_events_supported, select_engine
from .integrate import DEFAULT_METHOD, LOOP_METHODS, METHODS, RightHandSide, integrate
from .laws import sideslip_law, surface_blend_law
from .two_track import State, TwoTrackSystem

__all__ = ["simulate", "SimulationResult", "WHEEL_QUANTITIES", "SIGNAL_UNITS", "METHODS"]

#: The clock of :attr:`SimulationResult.phase_s` (wall time; ``benchmarks/breakdown.py`` sets
#: ``time.thread_time`` to time the phases in this thread's CPU time on a machine shared with other jobs).
PHASE_CLOCK = time.perf_counter

#: Per-wheel outputs, shape (n, 4), and their units.
WHEEL_QUANTITIES = {"Fx": "N", "Fy": "N", "Fz": "N", "slip_ratio": "1", "slip_angle": "rad", "steer": "rad",
                    "vx_wheel": "m/s", "vy_wheel": "m/s", "drive_torque": "N m", "brake_torque": "N m",
                    "Fx_resistance": "N"}
#: Whole-vehicle derived signals, shape (n,), and their units.
SIGNAL_UNITS = {"ax": "m/s^2", "ay": "m/s^2", "Mz": "N m", "speed": "m/s", "sideslip": "rad"}


@dataclass
class SimulationResult:
    """Time series, per-wheel arrays (n, 4; wheels FL, FR, RL, RR) and metrics of one run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Output times [s].
    states : dict of str -> ndarray (n,)
        Every ODE state by name (units in :data:`~vehsim.vehicle.two_track.STATE_UNITS`).
    wheels : mapping of str -> ndarray (n, 4)
        :data:`WHEEL_QUANTITIES`: tire forces, loads, slips, steer, torques (a :class:`LazyWheels`
        on the compiled engine: the numpy model's values, evaluated when first read).
    contributions : mapping of str -> (Fx, Fy)
        Each tire effect's share of the forces, arrays (n, 4) [N]; they add up to ``Fx, Fy``
        (zero on wheels whose tire lacks the effect); empty without ``contributions=True``; a
        :class:`LazyContributions` on the compiled engine (evaluated when first read).
    signals : mapping of str -> ndarray (n,)
        Body accelerations ``ax, ay`` (CG, body axes), yaw moment, speed, side slip (a
        :class:`LazyBodySignals` on the compiled engine: the same values, evaluated when first read).
    metrics : dict of str -> float
    success : bool
    message : str
    events : dict of str -> ndarray
        Times of the manoeuvre's events.
    attrs : dict
        Everything needed to re-run (:meth:`to_attrs`, :meth:`rerun`).
    nfev : int
        Right-hand-side evaluations. The engines' own loops (``method="bdf"``, ``"rodas4"``) count
        every one, the Jacobians' finite-difference columns included; ``odeint`` and the
        ``solve_ivp`` methods count the solver's own calls only (a Jacobian's are in ``njev``).
    njev : int
        Jacobian evaluations.
    wall_time_s : float
        Wall time of the integration alone [s].
    phase_s : dict of str -> float
        Wall time of each part of the run [s] (``benchmarks/breakdown.py``): ``setup`` (the
        manoeuvre prepared, the system, initial state and output grid), ``engine`` (the compiled
        right-hand side selected and packed), ``integrate``, ``signals`` (every output signal on the
        samples), ``metrics`` and ``attrs``; diagnostics only, never stored.
    """

    t: np.ndarray
    states: dict
    wheels: dict
    contributions: dict
    signals: dict
    metrics: dict
    success: bool
    message: str
    events: dict = field(default_factory=dict)
    attrs: dict = field(default_factory=dict)
    nfev: int = 0
    wall_time_s: float = 0.0
    njev: int = 0
    phase_s: dict = field(default_factory=dict, repr=False, compare=False)

    # convenience accessors named as the public API promises
    @property
    def Fx(self):
        return self.wheels["Fx"]

    @property
    def Fy(self):
        return self.wheels["Fy"]

    @property
    def Fz(self):
        return self.wheels["Fz"]

    @property
    def slip_ratio(self):
        return self.wheels["slip_ratio"]

    @property
    def slip_angle(self):
        return self.wheels["slip_angle"]

    def to_attrs(self) -> dict:
        """JSON-able parameters of the run (manoeuvre, vehicle, tire, road, solver)."""
        return dict(self.attrs)

    def rerun(self) -> "SimulationResult":
        """Run again from :meth:`to_attrs` (raises if the tire was a custom model)."""
        return simulate_from_attrs(self.attrs)


def solver_settings(maneuver, method, rtol, atol, output_step_s):
    """``(method, rtol, atol, output step)``: the given values or the manoeuvre's defaults, checked."""
    method = method or DEFAULT_METHOD
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    rtol = maneuver.default_rtol if rtol is None else float(rtol)
    atol = maneuver.default_atol if atol is None else float(atol)
    if not (rtol > 0 and atol > 0):
        raise ValueError(f"rtol and atol must be > 0, got rtol={rtol!r}, atol={atol!r}")
    return method, rtol, atol, output_step_s or maneuver.output_step_s


def _resolve_tire(tire):
    if tire is None:
        return make_tire("multi")
    if isinstance(tire, str):
        return make_tire(tire)
    return tire


#: ``id(tire) -> (tire, its attrs)``: :func:`tire_spec` rebuilds candidate tires to find the spec
#: (~0.5 ms), the same for every run of one (frozen) tire object, e.g. every case of a sweep.
_TIRE_ATTRS: dict = {}
_TIRE_ATTRS_ENTRIES = 64


def _tire_attrs(tire):
    if isinstance(tire, TireModel):
        hit = _TIRE_ATTRS.get(id(tire))
        if hit is None or hit[0] is not tire:
            spec = tire_spec(tire)
            attrs = {"spec": spec} if spec else {"custom": tire.name, "effects": list(tire.effect_names)}
            if len(_TIRE_ATTRS) >= _TIRE_ATTRS_ENTRIES:
                _TIRE_ATTRS.clear()
            _TIRE_ATTRS[id(tire)] = hit = (tire, attrs)   # the tire kept: its id is not reused meanwhile
        return {key: (dict(value) if isinstance(value, dict) else list(value) if isinstance(value, list) else value)
                for key, value in hit[1].items()}
    if isinstance(tire, dict):
        return {"per_wheel": {w: _tire_attrs(tire[w]) for w in WHEELS}}
    return {"per_wheel": {w: _tire_attrs(t) for w, t in zip(WHEELS, tire)}}


def _tire_from_attrs(attrs):
    if "spec" in attrs:
        return tire_from_spec(attrs["spec"])
    if "per_wheel" in attrs:
        return {w: _tire_from_attrs(attrs["per_wheel"][w]) for w in WHEELS}
    raise ValueError(f"this run used a custom tire model ({attrs.get('custom')!r}, effects {attrs.get('effects')}); "
                     "it cannot be rebuilt from the file alone: call vehsim.vehicle.simulate with the tire object")


def simulate_from_attrs(attrs: dict) -> "SimulationResult":
    """Re-run a simulation from the attributes of a :class:`SimulationResult` (or its HDF5 group)."""

    attrs = {k: (json.loads(v) if isinstance(v, str) and k in ("maneuver", "vehicle", "tire", "road") else v)
             for k, v in attrs.items()}
    road = None if attrs.get("road") is None else road_from_attrs(attrs["road"])
    from ..maneuvers import maneuver_from_attrs  # lazy: vehsim.maneuvers loads vehsim.vehicle
    return simulate(maneuver_from_attrs(attrs["maneuver"]), tire=_tire_from_attrs(attrs["tire"]),
                    vehicle=VehicleParams.from_dict(attrs["vehicle"]), road=road,
                    method=attrs["method"], rtol=float(attrs["rtol"]), atol=float(attrs["atol"]))


class _EventAdapter:
    """``solve_ivp`` event from a manoeuvre event (which reads the named state)."""

    def __init__(self, event, layout):
        self.event, self.layout = event, layout
        self.terminal = event.terminal
        self.direction = event.direction

    def __call__(self, t, y):
        return float(self.event.function(t, State(y, self.layout)))


def simulate(maneuver, tire=None, vehicle: VehicleParams | None = None, road=None, method: str | None = None,
             rtol: float | None = None, atol: float | None = None, *, output_step_s: float | None = None,
             contributions: bool = True, engine: str = "auto") -> SimulationResult:
    """Run ``maneuver`` on the two-track model with ``solve_ivp``.

    Parameters
    ----------
    maneuver : Maneuver
        E.g. ``make_maneuver("sine-steer", amplitude_deg=2)``.
    tire : TireModel, str, dict or sequence of 4, optional
        The tire on every wheel (default ``make_tire("multi")``, D7, 25 mm), or one per wheel
        (``{"FL": ..., "FR": ..., "RL": ..., "RR": ...}``).
    vehicle : VehicleParams, optional
        Default: the documented mid-size car.
    road : UniformRoad, SnowPatchRoad, SplitMuRoad, optional
        Surfaces per wheel and along the road (:mod:`vehsim.vehicle.road`).
    method, rtol, atol : optional
        Integration settings; default ``"bdf"``, the engines' own loop (issue 19,
        :mod:`vehsim.vehicle.ode_compiled`), and the manoeuvre's tolerances. ``method`` is that,
        ``"rodas4"``, a ``solve_ivp`` method or ``"odeint"`` (LSODA run by :func:`scipy.integrate.odeint`, the
        integration loop in Fortran; no events), see :mod:`vehsim.vehicle.integrate`. Every method
        steps at most ``maneuver.max_step_s`` (the input's time scale; docs/vehicle.md, "Accuracy
        of the defaults").
    output_step_s : float, optional
        Output sample spacing [s] (default ``maneuver.output_step_s``, 10 ms); the solver's own
        steps are adaptive and independent of it.
    contributions : bool
        Also evaluate each tire effect's force contribution (off saves post-processing time).
    engine : {"auto", "numpy", "numba"}
        Right-hand side to integrate, nothing else (method, tolerances and the Jacobian rule are the
        same for both): ``"numba"`` the compiled one of :mod:`vehsim.vehicle.compiled` (the same laws;
        measured 1.7-2.2 us per call from Python against ~115 us for numpy, multi tire; whole runs
        20-40x faster, ``benchmarks/run.py``), an error saying why if the case does not compile; ``"numpy"`` :class:`TwoTrackSystem`; ``"auto"`` numba when it is installed and
        the case compiles, else numpy. ``attrs["engine"]`` records which ran.

    Returns
    -------
    SimulationResult
        ``success=False`` with a message giving the time, the state and a hint if the solver
        failed; the samples up to the failure are kept.
    """
    if not hasattr(maneuver, "steer") or not hasattr(maneuver, "initial_speed_mps"):
        raise TypeError(f"maneuver must be a vehsim manoeuvre (see vehsim.maneuvers.MANEUVERS), got {maneuver!r}")
    vehicle = VehicleParams() if vehicle is None else vehicle
    if not isinstance(vehicle, VehicleParams):
        raise TypeError(f"vehicle must be a VehicleParams, got {type(vehicle).__name__}")
    clock = PHASE_CLOCK
    phase_start = clock()
    tire = _resolve_tire(tire)
    given_method = method
    method, rtol, atol, dt_out = solver_settings(maneuver, method, rtol, atol, output_step_s)

    resolved = resolve_road(road, tire)
    prepared = maneuver.prepare(vehicle, resolved)
    system = TwoTrackSystem(vehicle, resolved, prepared)
    y0 = system.initial_state(prepared.initial_speed_mps)
    t_end = float(prepared.duration_s)
    t_eval = output_times(t_end, dt_out)
    manoeuvre_events = tuple(prepared.events())
    events = [_EventAdapter(e, system.layout) for e in manoeuvre_events]
    engine_start = clock()
    compiled, engine_note = select_engine(engine, system)
    if method in LOOP_METHODS and not loop_events_supported(prepared) and (given_method is None or compiled is not None):
        method = prepared.default_method     # an event without the loop's form (the circle's): the manoeuvre's method
    # the engine picks the right-hand side only: same method, tolerances and Jacobian rule either way
    rhs = RightHandSide(lambda t, y: (system.evaluate(t, y), None)) if compiled is None else compiled
    start = clock()
    wall_start = time.perf_counter()
    sol = integrate(rhs, (0.0, t_end), y0, method=method, t_eval=t_eval, events=events or None, rtol=rtol, atol=atol,
                    max_step=float(getattr(prepared, "max_step_s", np.inf)))
    wall = time.perf_counter() - wall_start
    phases = {"setup": engine_start - phase_start, "engine": start - engine_start, "integrate": clock() - start}

    t, Y = sol.t, sol.y
    event_times = {}
    for e, te, ye in zip(manoeuvre_events, sol.t_events or (), sol.y_events or ()):
        event_times[e.name] = np.asarray(te, float)
        if e.terminal and len(te):           # append the terminal state itself (exact stop point)
            if len(t) == 0 or te[-1] > t[-1]:
                t = np.append(t, te[-1])
                Y = np.column_stack((Y, ye[-1]))
    message = sol.message
    success = bool(sol.success) and rhs.problem is None
    if not success:
        where = rhs.problem or (float(t[-1]) if len(t) else 0.0, Y[:, -1] if Y.size else y0, sol.message)
        state_text = ", ".join(f"{n}={v:.4g}" for n, v in zip(system.layout.names, where[1]))
        message = (f"solver {method} failed at t = {where[0]:.4g} s ({where[2]}; {sol.message}); state: "
                   f"{state_text}. Hint: the wheel spin is stiff - try method='LSODA' or 'Radau', loosen rtol, "
                   "or check the tire model for NaN/inf at this state. The samples up to the failure are kept.")
    attrs_start = clock()
    attrs = run_attrs(prepared, vehicle, tire, road, method, rtol, atol)
    attrs["engine"] = "numpy" if compiled is None else "numba"
    if engine_note:
        attrs["engine_note"] = engine_note
    phases["attrs"] = clock() - attrs_start
    result = finish_result(system, prepared, t, Y, event_times, success, message, attrs, contributions,
                           nfev=int(rhs.nfev), wall_time_s=wall, njev=int(getattr(rhs, "njev", 0)), rhs=compiled,
                           lazy_signals=True)
    result.phase_s = {**phases, **result.phase_s}
    return result


def output_times(t_end: float, dt_out: float) -> np.ndarray:
    """The output grid ``0, dt, 2 dt, ...`` up to ``t_end`` (the same for every engine and batch)."""
    t_eval = np.arange(0.0, t_end + 0.5 * dt_out, dt_out)
    return t_eval[t_eval <= t_end]


def run_attrs(prepared, vehicle, tire, road, method, rtol, atol) -> dict:
    """The :attr:`SimulationResult.attrs` of one run (what :func:`simulate_from_attrs` reads)."""
    return {
        "maneuver": prepared.to_attrs(), "vehicle": vehicle.to_dict(), "tire": _tire_attrs(tire),
        "road": None if road is None else road.to_attrs(), "method": method, "rtol": rtol, "atol": atol,
    }


def finish_result(system, prepared, t, Y, event_times, success, message, attrs, contributions=True, *,
                  nfev=0, wall_time_s=0.0, njev=0, rhs=None, lazy_signals=False) -> SimulationResult:
    """Signals, metrics and messages of one car's trajectory ``(t, Y)``, as :func:`simulate` reports them.

    Shared by :func:`simulate` and :func:`vehsim.vehicle.batch.simulate_batch`, so a car's
    metrics come from the manoeuvre's own ``metrics`` on its own samples either way.

    Parameters
    ----------
    system : TwoTrackSystem
        The car's system (its own prepared manoeuvre).
    prepared : Maneuver
        The prepared manoeuvre.
    t, Y : ndarray, shape (n,) and (n_states, n)
        Output samples, the terminal event's state appended.
    event_times : dict of str -> ndarray
        Times of each manoeuvre event.
    success : bool
    message : str
    attrs : dict
        From :func:`run_attrs`.
    contributions : bool
        Also evaluate each tire effect's share of the forces.
    nfev, wall_time_s, njev : int, float, int
        Solver statistics to record.
    rhs : RightHandSide, optional
        The car's compiled right-hand side: with one (that has ``derivatives_at``) the body signals
        come from its derivatives at the samples in one compiled loop, and the per-wheel quantities
        and the contributions are the numpy model's, evaluated when first read (:class:`LazyWheels`,
        :class:`LazyContributions`); without one everything is the numpy model on the samples, now.
    lazy_signals : bool
        With such an ``rhs``: the body signals too are evaluated only when first read
        (:class:`LazyBodySignals`; the same values), and a metric's peak of one of them is found by
        evaluating the right-hand side near the peak only (:meth:`LazyBodySignals.peak_abs`).
        :func:`simulate` and :func:`vehsim.vehicle.batch.simulate_batch` use it.
    """
    t_end = float(prepared.duration_s)
    start = PHASE_CLOCK()
    result = _assemble(system, prepared, t, Y, contributions, rhs, lazy_signals)
    signals_done = PHASE_CLOCK()
    result.success, result.message, result.events = success, message, event_times
    result.nfev, result.wall_time_s, result.njev = int(nfev), wall_time_s, int(njev)
    result.attrs = attrs
    if success:
        result.metrics = prepared.metrics(result)
        if prepared.kind == "braking" and not result.metrics.get("stopped", 1.0):
            result.message = (f"{message}; the car did not stop within duration_s = {t_end:g} s "
                              "(increase duration_s); stopping metrics are NaN")
    else:
        try:
            result.metrics = prepared.metrics(result)
        except Exception:  # partial results may be too short for some metrics
            result.metrics = {}
    result.phase_s = {"signals": signals_done - start, "metrics": PHASE_CLOCK() - signals_done}
    return result


def _assemble(system: TwoTrackSystem, maneuver, t, Y, with_contributions, rhs=None, lazy=False) -> SimulationResult:
    """Every signal on the output samples. With a compiled right-hand side ``rhs`` (one with
    ``derivatives_at``): the body signals from its derivatives (``lazy``: when first read,
    :class:`LazyBodySignals`), the wheels and the contributions from the numpy model when first read
    (:class:`LazyWheels`, :class:`LazyContributions`, one evaluation for both). Otherwise the numpy
    model on the samples, in one batched call."""
    names = system.layout.names
    states = {n: Y[i].copy() for i, n in enumerate(names)}
    if len(t) == 0:
        empty4 = np.zeros((0, 4))
        return SimulationResult(t, states, {k: empty4 for k in WHEEL_QUANTITIES}, {}, {k: np.zeros(0) for k in SIGNAL_UNITS},
                                {}, False, "")
    if getattr(rhs, "derivatives_at", None) is not None:
        body = LazyBodySignals(system, t, Y, states, rhs) if lazy else _body_signals(system, t, Y, states, rhs)
        if body is not None:
            samples = NumpySamples(system, t, Y)
            contributions = LazyContributions(samples) if with_contributions else {}
            if not lazy:
                body.update(_state_signals(states))
            return SimulationResult(t, states, LazyWheels(samples), contributions, body, {}, True, "")
    _, out = system.evaluate(t, Y, full=True)
    signals = {"ax": np.asarray(out["ax"], float), "ay": np.asarray(out["ay"], float), "Mz": np.asarray(out["Mz"], float),
               **_state_signals(states)}
    contributions = _contributions(system, t, Y, out) if with_contributions else {}
    return SimulationResult(t, states, _wheel_arrays(out), contributions, signals, {}, True, "")


def _state_signals(states) -> dict:
    """``speed`` and ``sideslip`` of the body, from the states alone."""
    return {"speed": np.hypot(states["vx"], states["vy"]), "sideslip": sideslip_law(states["vx"], states["vy"])}


def _wheel_arrays(out) -> dict:
    return {k: np.ascontiguousarray(np.asarray(out[k], float).T) for k in WHEEL_QUANTITIES}


def _body_signals(system, t, Y, states, rhs):
    """``ax, ay, Mz`` from the compiled right-hand side's derivatives at the samples, inverting
    :func:`~vehsim.vehicle.laws.body_law` (``dvx = ax + vy r``, ``dvy = ay - vx r``, ``dr = Mz / I_z``;
    equal to the numpy model's values to rounding, ~1e-16 relative); None if it cannot (no compiled
    loop, or a non-finite derivative: then the numpy model says where)."""
    derivatives_at = getattr(rhs, "derivatives_at", None)
    if derivatives_at is None:
        return None
    dy, finite = derivatives_at(t, Y)
    if not finite:
        return None
    index = system.layout.index
    vx, vy, r = states["vx"], states["vy"], states["yaw_rate"]
    return {"ax": dy[index("vx")] - vy * r, "ay": dy[index("vy")] + vx * r,
            "Mz": dy[index("yaw_rate")] * system.vehicle.yaw_inertia_kgm2}


#: The body signals :class:`LazyBodySignals` evaluates when first read (the others come from the states).
BODY_SIGNALS = ("ax", "ay", "Mz")
#: The states :func:`_body_signals` reads besides the derivatives.
BODY_STATES = ("vx", "vy", "yaw_rate")


class LazyBodySignals(Mapping):
    """:data:`SIGNAL_UNITS` of a compiled run: ``speed`` and ``sideslip`` from the states at once, the
    body signals :data:`BODY_SIGNALS` from the compiled right-hand side's derivatives at every sample
    (:func:`_body_signals`; the numpy model if a derivative is not finite) the first time one is
    read, so that they equal a plain ``simulate``'s. :meth:`peak_abs` gives a metric's peak without
    evaluating every sample. Pickling gives a plain dict."""

    #: Candidates of :meth:`peak_abs`: samples whose estimate is within this share of the largest one.
    PEAK_MARGIN = 0.05

    def __init__(self, system, t, Y, states, rhs):
        self._source = (system, t, Y, states, rhs)
        self._signals = _state_signals(states)
        self._body = None

    def _values(self) -> dict:
        if self._body is None:
            system, t, Y, states, rhs = self._source
            body = _body_signals(system, t, Y, states, rhs)
            if body is None:                      # a derivative not finite: the numpy model says where
                _, out = system.evaluate(t, Y, full=True)
                body = {k: np.asarray(out[k], float) for k in BODY_SIGNALS}
            self._body = body
            self._source = None
        return self._body

    def __getitem__(self, key):
        if key in BODY_SIGNALS:
            return self._values()[key]
        return self._signals[key]

    def __iter__(self):
        return iter(SIGNAL_UNITS)

    def __len__(self):
        return len(SIGNAL_UNITS)

    def __contains__(self, key):
        return key in SIGNAL_UNITS

    def __reduce__(self):
        return dict, (dict(self.items()),)

    def __repr__(self):
        return f"LazyBodySignals({'evaluated' if self._body is not None else 'body signals not evaluated'})"

    def peak_abs(self, name: str) -> float:
        """``max |signal|`` over the samples, equal to ``np.max(np.abs(self[name]))``; while the body
        signals are not evaluated, the right-hand side is evaluated near the peak only.

        Each inner sample's value is estimated from the states' central differences over the
        samples (:func:`~vehsim.vehicle.peak_search.peak_candidates`, compiled). The right-hand
        side is evaluated at the first and last sample and at the candidates: the samples whose
        estimate, plus four times the largest second
        difference of the estimates around it (large where a derivative jumps, e.g. at a steer
        step), is within :attr:`PEAK_MARGIN` of the largest estimate. The peak is the largest exact
        value among them. Every candidate's estimate must be within a quarter of the margin of its
        exact value (else every sample is evaluated, as with more than a quarter of the samples as
        candidates), so the true peak lies outside the candidates only if its own estimate is off
        by more than three quarters of the margin.
        """
        if self._body is not None or name not in BODY_SIGNALS:
            return float(np.max(np.abs(self[name])))
        system, t, Y, states, rhs = self._source
        # lazy: numba only for a compiled run's signals (this class exists only for one)
        from .peak_search import BODY_SIGNAL_CODES, compiled_peak_candidates

        count, inner, near, margin = compiled_peak_candidates()(
            t, states["vx"], states["vy"], states["yaw_rate"], BODY_SIGNAL_CODES[name],
            float(system.vehicle.yaw_inertia_kgm2), self.PEAK_MARGIN)
        if count < 0 or count > t.size // 4:
            return float(np.max(np.abs(self[name])))
        picked = np.concatenate(([0], inner + 1, [t.size - 1]))
        exact = _body_signals(system, t[picked], Y[:, picked], {k: states[k][picked] for k in BODY_STATES}, rhs)
        if exact is None or not np.max(np.abs(exact[name][1:-1] - near)) <= 0.25 * margin:
            return float(np.max(np.abs(self[name])))
        return float(np.max(np.abs(exact[name])))


class NumpySamples:
    """The numpy model on a run's samples (``TwoTrackSystem.evaluate(t, Y, full=True)``), evaluated
    once, when :class:`LazyWheels` or :class:`LazyContributions` is first read."""

    def __init__(self, system, t, Y):
        self.system, self.t, self.Y, self._out = system, t, Y, None

    def outputs(self) -> dict:
        if self._out is None:
            self._out = self.system.evaluate(self.t, self.Y, full=True)[1]
        return self._out


class _ReadOnce(Mapping):
    """A mapping computed from a :class:`NumpySamples` (``_evaluate``) the first time it is read, then
    held (the samples let go); pickling gives a plain dict."""

    def __init__(self, samples: NumpySamples):
        self._samples, self._held = samples, None

    def _evaluate(self, samples: NumpySamples) -> dict:
        raise NotImplementedError

    def _values(self) -> dict:
        if self._held is None:
            self._held = self._evaluate(self._samples)
            self._samples = None
        return self._held

    def __getitem__(self, key):
        return self._values()[key]

    def __iter__(self):
        return iter(self._values())

    def __len__(self):
        return len(self._values())

    def __reduce__(self):
        return dict, (dict(self._values()),)


class LazyWheels(_ReadOnce):
    """:data:`WHEEL_QUANTITIES` of a run (arrays (n, 4)) from the numpy model on the samples
    (:class:`NumpySamples`), evaluated the first time one is read: a sweep that records only metrics
    never pays for them. The keys are known without evaluating; pickling gives a plain dict."""

    def _evaluate(self, samples):
        return _wheel_arrays(samples.outputs())

    def __iter__(self):
        return iter(WHEEL_QUANTITIES)

    def __len__(self):
        return len(WHEEL_QUANTITIES)

    def __contains__(self, key):
        return key in WHEEL_QUANTITIES

    def __repr__(self):
        return f"LazyWheels({'evaluated' if self._held is not None else 'not evaluated'}: {', '.join(self)})"


class LazyContributions(_ReadOnce):
    """Each tire effect's share of the forces, ``{effect: (Fx, Fy)}`` arrays (n, 4) [N]
    (:func:`_contributions` of the numpy model on the samples, :class:`NumpySamples`), evaluated
    the first time the mapping is read at all (its keys are the effects found then); pickling gives
    a plain dict. ``simulate(contributions=True)`` on the compiled engine: a run whose contributions
    are never read never pays for them (~4 ms of a 10 ms default sine steer, measured)."""

    def _evaluate(self, samples):
        return _contributions(samples.system, samples.t, samples.Y, samples.outputs())

    def __repr__(self):
        return f"LazyContributions({', '.join(self._held) if self._held is not None else 'not evaluated'})"


def _contributions(system, t, Y, out):
    """{effect: (Fx, Fy)} per wheel (n, 4), blended over road surfaces like the forces
    (:func:`~vehsim.vehicle.laws.surface_blend_law`; an effect absent from a surface adds 0 there)."""

    shape = out["Fx"].shape
    kin_all = (out["slip_ratio"], out["slip_angle"], out["Fz"], out["vx_tire"])
    per_surface = []
    for wheel_tires in system.road.surfaces:
        parts = {}
        for i, tire in enumerate(wheel_tires):
            kin = kinematics_unchecked(*(np.asarray(np.broadcast_to(a, shape)[i], float) for a in kin_all))
            for name, (fx, fy) in tire.components_from_kinematics(kin).items():
                Fx, Fy = parts.setdefault(name, (np.zeros(shape), np.zeros(shape)))
                Fx[i], Fy[i] = fx, fy
        per_surface.append(parts)
    if len(per_surface) == 1:
        totals = per_surface[0]
    else:
        weight = system.surface_weight(t, Y)
        zero = (np.zeros(shape), np.zeros(shape))
        names = list(dict.fromkeys([*per_surface[0], *per_surface[1]]))
        totals = {name: tuple(surface_blend_law(weight, f0, f1) for f0, f1 in
                              zip(per_surface[0].get(name, zero), per_surface[1].get(name, zero))) for name in names}
    return {name: (np.ascontiguousarray(fx.T), np.ascontiguousarray(fy.T)) for name, (fx, fy) in totals.items()}
