r"""One run's fixed-grid replays for many parameter sets, set up once (issue 19).

A vehicle fit replays every run hundreds of times with one tire *structure* (the same effects,
kernels and parameter-record layout) and different numbers: the sensitivity columns, the
Levenberg-Marquardt trials, every fold's refit. :func:`~vehsim.analysis.replay_grid.replay_on_grid`
builds the system, generates and looks up the compiled module and assembles a full
:class:`~vehsim.vehicle.SimulationResult` (attributes, metrics) on each call. A
:class:`GridReplayPlan` does the setup once per run and tire structure; per parameter set it only
lays the tire's parameter records into a copy of the packed buffer and calls the compiled ROS2 loop
(one call across the cores for many sets, ``ros2_grid_batch``), then the compiled derivatives at the
samples for the body signals. What a fit reads of a replay (:class:`PlannedReplay`: the states and
signals of its compared columns, on the measured time base by :meth:`GridReplayPlan.compared`) is
made without a full result, and each tire and effect is laid out once per fit
(:class:`TireLayouts`): that Python around the compiled loops cost as much as the loops (issue 19).

Same numbers as ``replay_on_grid``
----------------------------------
The buffer is the one :func:`vehsim.vehicle.compiled._pack` lays out: the vehicle, steer and torque
records of the run (the same for every parameter set), then each effect's record in the order the
generated tire function reads them (the wheels' distinct tires, their effects in order). A
parameter set is replayed by the plan only when its tire has the structure the module was
generated for, effect by effect (:func:`_layout`: name, kernel, record class, every field's shape,
motion resistance; these fix the generated source and its offsets); otherwise it goes through
``replay_on_grid``. When the plan is built, the buffer it lays out for the run's own tire is
compared with ``_pack``'s, bit for bit. So each replay's states equal ``replay_on_grid``'s bit for
bit (same loop, same buffer, same grid), and so do the compared signals, which both take from the
compiled derivatives (:func:`~vehsim.vehicle.simulate.finish_result` with the compiled right-hand
side).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["GridReplayPlan", "grid_replay_plan", "TireLayouts", "PlannedReplay", "kept_by_identity"]


def _distinct_tires(road) -> tuple:
    """``(tires, pattern)``: the road's tires in the order the generated tire function lays out their
    records (:func:`vehsim.tires.compiled.tire_source`: per surface, each distinct tire object once)
    and, per surface, which of them each wheel runs on."""
    out, pattern = [], []
    for wheel_tires in road.surfaces:
        distinct, wheel_of = [], []
        for tire in wheel_tires:
            k = next((k for k, known in enumerate(distinct) if known is tire), None)
            if k is None:
                distinct.append(tire)
                k = len(distinct) - 1
            wheel_of.append(k)
        out += distinct
        pattern.append(tuple(wheel_of))
    return out, tuple(pattern)


def _effect_layout(effect):
    """``(structure, values)`` of one effect: ``(name, kernel, record class, field shapes, motion
    resistance)``, which fix its lines of the generated tire function and their offsets, and its
    record's values flattened as the buffer holds them; None if it has no kernel record of its own."""
    from ..kernels import as_record  # lazy: the compiled layout only for a replay
    from ..tires.base import is_motion_resistance  # lazy: the compiled layout only for a replay

    kernel, record_of = getattr(effect, "kernel", None), getattr(effect, "record", None)
    if not (callable(kernel) and callable(record_of)) or not getattr(effect, "kernel_compiles", True):
        return None
    try:
        record = record_of()
        # as _pack reads it (as_record: floats and float64 arrays); a record() already of those is kept
        if not all(type(v) is float or (type(v) is np.ndarray and v.dtype == np.float64 and v.flags.c_contiguous)
                   for v in record):
            record = as_record(record)
    except (TypeError, ValueError):
        return None
    shapes, values = [], []
    for value in record:
        flat = np.ravel(np.asarray(value, np.float64))
        shapes.append(flat.size if isinstance(value, np.ndarray) else None)
        values.append(flat)
    structure = (getattr(effect, "name", None), kernel, type(record), tuple(shapes), is_motion_resistance(effect))
    return structure, (np.concatenate(values) if values else np.zeros(0))


def _layout(road, effect_layout=_effect_layout):
    """``(structure, values)`` of the road's tires: the wheels' tire pattern and each effect's
    :func:`_effect_layout` (``effect_layout``: e.g. :meth:`TireLayouts.effect`, which lays out each
    effect once), in buffer order; None if an effect has no kernel record."""
    tires, pattern = _distinct_tires(road)
    structure, values = [pattern], []
    for tire in tires:
        for effect in tire.effects:
            found = effect_layout(effect)
            if found is None:
                return None
            structure.append(found[0])
            values.append(found[1])
    return tuple(structure), (np.concatenate(values) if values else np.zeros(0))


def kept_by_identity(cache: dict, key, owner, make, limit: int):
    """``make()``, kept in ``cache`` under ``key`` with ``owner`` (the object it was made from): a
    key whose owner is another object (an ``id`` reused after the first was freed) is made again,
    and the cache starts again once it holds ``limit`` entries. Holding ``owner`` keeps it alive,
    so its ``id`` is not reused while the entry stands."""
    entry = cache.get(key)
    if entry is None or entry[0] is not owner:
        if len(cache) >= limit:
            cache.clear()
        entry = cache[key] = (owner, make())
    return entry[1]


class TireLayouts:
    """Laid-out tires and effects by identity: each object's :func:`_layout` / :func:`_effect_layout`
    computed once while it is held here (the object kept alive with it, so an id is not reused).
    One fit's plans share one: its runs replay the same tire objects (a point's tire built once,
    :meth:`~vehsim.analysis.vehicle_fit.VehicleFitProblem.model`), and a copy's tire differs from
    its base's in one effect, the only one laid out again. Safe to share between threads (a race
    lays an object out twice, to the same numbers)."""

    #: Entries kept per kind before the cache starts again (a fit's live tires are far fewer).
    LIMIT = 4096

    def __init__(self):
        self._tires, self._effects = {}, {}

    def effect(self, effect):
        """:func:`_effect_layout` of ``effect``, computed once."""
        return kept_by_identity(self._effects, id(effect), effect, lambda: _effect_layout(effect), self.LIMIT)

    def tire(self, tire):
        """:func:`_layout` of the road of ``tire`` alone (``resolve_road(None, tire)``), computed once."""
        def make():
            from ..vehicle.road import resolve_road  # lazy: the vehicle engines load only when a replay runs
            return _layout(resolve_road(None, tire), self.effect)
        return kept_by_identity(self._tires, id(tire), tire, make, self.LIMIT)


class GridReplayPlan:
    """The fixed-grid replays of one run with one tire structure (module docstring).

    Build it with :func:`grid_replay_plan` (None when the run's tire does not compile or its road
    blends surfaces: then replay with ``replay_on_grid``).
    """

    def __init__(self, test, system, prepared, rhs, substeps, structure, head):
        from .replay_grid import jacobian_every  # lazy: the grid rules live with the grid integrator
        self.test, self.system, self.prepared, self.rhs = test, system, prepared, rhs
        self.substeps = int(substeps)
        self.every = jacobian_every(self.substeps)
        self.structure, self.head = structure, head
        self.step = float(prepared.step_s)
        self.n_out = len(prepared.steer_rad)
        self.y0 = np.ascontiguousarray(system.initial_state(prepared.initial_speed_mps), np.float64)
        self.index = {name: k for k, name in enumerate(system.layout.names)}
        self._measured = None        # the measured time base against the grid (compared)

    def buffer(self, tire, layouts: TireLayouts | None = None):
        """The packed parameter buffer of the run with ``tire``, or None if ``tire`` has another
        structure than the plan's module. ``layouts``: the fit's :class:`TireLayouts` (each tire and
        effect laid out once; default a fresh one)."""
        found = (TireLayouts() if layouts is None else layouts).tire(tire)
        if found is None or (found[0] is not self.structure and found[0] != self.structure):
            return None
        return np.concatenate((self.head, found[1]))

    def replay(self, buffers) -> list:
        """Replay the run with each parameter buffer (one compiled call across the cores for two or
        more, ``ros2_grid_batch``, else ``ros2_grid``, as ``replay_on_grid`` / ``replay_many_on_grid``);
        one :class:`PlannedReplay` per buffer."""
        from .replay_grid import GAMMA, JAC_STEP, ros2_compiled  # lazy: the grid rules live with the grid integrator

        loops, n, ns = self.rhs.loops, len(buffers), self.y0.size
        if n == 1:
            P = np.ascontiguousarray(buffers[0], np.float64)[None, :]
            Y, good, _ = ros2_compiled(loops, self.y0, P[0], self.step, self.n_out, self.substeps)
            Y, good = Y[None], [good]
        else:
            P = np.ascontiguousarray(np.stack(buffers), np.float64)
            Y = np.zeros((n, ns, self.n_out))
            good = np.zeros(n, np.int64)
            loops["ros2_grid_batch"](np.ascontiguousarray(np.tile(self.y0, (n, 1))), P, self.step, self.n_out,
                                     self.substeps, self.every, GAMMA, JAC_STEP, Y, good)
        return self._results(Y, good, P, "ros2-grid")

    def replay_kept(self, buffer):
        """:meth:`replay` of one buffer, keeping the replay's matrices for its sensitivity copies:
        ``(result, frozen)`` (:class:`~vehsim.analysis.replay_grid.FrozenSteps`, None if it failed);
        the result is :meth:`replay`'s, bit for bit."""
        from .replay_grid import ros2_compiled  # lazy: the grid rules live with the grid integrator
        P = np.ascontiguousarray(buffer, np.float64)[None, :]
        Y, good, frozen = ros2_compiled(self.rhs.loops, self.y0, P[0], self.step, self.n_out, self.substeps, store=True)
        return self._results(Y[None], [good], P, "ros2-grid")[0], frozen

    def copies(self, frozen, buffers, serial: bool = False) -> list:
        """The sensitivity copies of the run with each buffer, on the matrices ``frozen`` of a base
        replay (:meth:`replay_kept`; ``ros2_grid_frozen_batch``, one call across the cores, or with
        ``serial`` one ``ros2_grid_frozen`` after the other in the calling thread, which releases the
        GIL: the same numbers): results as :meth:`replay`'s, ``attrs["method"] = "ros2-grid-copy"``:
        sensitivities, not replays of those buffers
        (:func:`~vehsim.analysis.replay_grid.replay_copies_on_grid`)."""
        from .replay_grid import ros2_compiled_copies  # lazy: the grid rules live with the grid integrator
        P = np.ascontiguousarray(np.stack(buffers), np.float64)
        Y, good = ros2_compiled_copies(self.rhs.loops, frozen, P, serial=serial)
        return self._results(Y, good, P, "ros2-grid-copy")

    def compared(self, result):
        """The simulated compared signals of the plan's run on its
        measured time base divided by their sensor noise, concatenated in ``test.compared`` order, from
        a :class:`PlannedReplay` that reached the end of the grid; None for a shorter one (then
        :func:`~vehsim.measurements.replay.simulated_signals` pads it). Equal to
        ``simulated_signals(test, result)[c] / test.noise[c]`` bit for bit: the same ``np.interp``
        arithmetic (:func:`_interpolation`, precomputed once per plan, ``slope * (x - x_j) + y_j``
        with ``slope = (y_{j+1} - y_j) / (x_{j+1} - x_j)``; exact at a grid time and at the ends),
        for all signals at once."""
        from ..measurements.replay import simulated_signal  # lazy: the measurement tables only for a fit
        if len(result.t) != self.n_out:
            return None
        if self._measured is None:
            test = self.test
            grid = np.arange(self.n_out) * self.step
            self._measured = (_interpolation(np.asarray(test.time, np.float64), grid),
                              np.asarray(test.time) <= grid[-1] + 1e-9,
                              np.array([float(test.noise[c]) for c in test.compared])[:, None])
        (exact, inner, j, width, offset), within, noise = self._measured
        series = np.stack([np.asarray(simulated_signal(result, c), np.float64) for c in self.test.compared])
        out = series[:, exact]
        left = series[:, j]
        out[:, inner] = ((series[:, j + 1] - left) / width * offset + left)[:, inner]
        if not np.all(within):
            out[:, ~within] = 0.0
        if np.isnan(out).any():          # np.interp's own handling of a NaN slope: let it say
            return None
        return (out / noise).ravel()

    def _results(self, Y, good, P, method):
        from .replay_grid import grid_outcome  # lazy: the grid rules live with the grid integrator
        return [PlannedReplay(self, np.arange(int(g)) * self.step, Y[k][:, :int(g)], P[k],
                              *grid_outcome(int(g), self.n_out, self.step), method) for k, g in enumerate(good)]


def _interpolation(x, xp):
    """What ``np.interp(x, xp, fp)`` reads of ``fp``, for any ``fp``: ``(exact, inner, j, width,
    offset)``: ``fp[exact]`` where ``x`` is below ``xp[0]`` (``fp[0]``), at or above ``xp[-1]``, or
    on a grid time; elsewhere (``inner``) ``(fp[j + 1] - fp[j]) / width * offset + fp[j]`` with
    ``width = xp[j + 1] - xp[j]`` and ``offset = x - xp[j]`` (numpy's arithmetic, in its order)."""
    n = xp.size
    j = np.searchsorted(xp, x, side="right") - 1
    exact = np.clip(j, 0, n - 1)
    inner = (j >= 0) & (j < n - 1)
    j = np.where(inner, j, 0)
    inner &= xp[j] != x
    return exact, inner, j, xp[j + 1] - xp[j], x - xp[j]


class PlannedReplay:
    """One replay (or copy) of a :class:`GridReplayPlan` as a fit reads it, without a full
    :class:`~vehsim.vehicle.SimulationResult`: ``t``, ``states`` (name -> samples), ``signals``
    (:class:`~vehsim.vehicle.simulate.LazyBodySignals`: the body signals from the compiled
    derivatives at the samples when first read), ``success``, ``message`` and ``attrs`` (``engine``,
    ``method``). The values are :func:`~vehsim.vehicle.simulate.finish_result`'s, bit for bit: the
    same rows of the loop's states (each copied when first read, as ``finish_result`` copies
    them), the same derivatives; only what is not read (wheel quantities, metrics, run attributes)
    is not made."""

    __slots__ = ("t", "states", "signals", "success", "message", "attrs")

    def __init__(self, plan, t, Y, P, success, message, method):
        from ..vehicle.batch import _CarSamples  # lazy: the vehicle engines load only when a replay runs
        from ..vehicle.simulate import LazyBodySignals  # lazy: the vehicle engines load only when a replay runs
        self.t, self.success, self.message = t, success, message
        self.attrs = {"engine": "numba", "method": method}
        self.states = _StateRows(plan.index, Y)
        self.signals = (LazyBodySignals(plan.system, t, Y, self.states, _CarSamples(plan.rhs.loops["samples_at"], P))
                        if len(t) else {})


class _StateRows(Mapping):
    """``name -> samples`` of a replay's states ``Y`` (n_states, samples): each row copied when first
    read (as :func:`~vehsim.vehicle.simulate.finish_result`'s states, contiguous)."""

    def __init__(self, index, Y):
        self._index, self._Y, self._rows = index, Y, {}

    def __getitem__(self, name):
        row = self._rows.get(name)
        if row is None:
            row = self._rows[name] = self._Y[self._index[name]].copy()
        return row

    def __iter__(self):
        return iter(self._index)

    def __len__(self):
        return len(self._index)


def grid_replay_plan(test, tire, engine: str = "auto", substeps: int | None = None):
    """The :class:`GridReplayPlan` of ``test`` with the structure of ``tire``, or None where only the full
    path replays it (numpy engine, a tire without compiled kernels, a road that blends surfaces, or a
    buffer layout other than the plan's)."""
    from .replay_grid import _system, grid_substeps  # lazy: the grid integrator (and numba) only for a replay
    system, prepared, rhs, _, name = _system(test, tire, engine)
    road = system.road
    if name != "numba" or road.road is not None or len(road.surfaces) != 1:
        return None
    found = _layout(road)
    if found is None:
        return None
    structure, values = found
    buffer = np.asarray(rhs.arrays[0], np.float64)
    head_size = buffer.size - values.size
    if head_size < 0 or not np.array_equal(buffer[head_size:], values):
        return None
    substeps = grid_substeps(test) if substeps is None else int(substeps)
    return GridReplayPlan(test, system, prepared, rhs, substeps, structure, buffer[:head_size].copy())
