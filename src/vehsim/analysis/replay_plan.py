r"""One run's fixed-grid replays for many parameter sets, set up once (issue 19).

A vehicle fit replays every run hundreds of times with one tire *structure* (the same effects,
kernels and parameter-record layout) and different numbers: the sensitivity columns, the
Levenberg-Marquardt trials, every fold's refit. :func:`~vehsim.analysis.replay_grid.replay_on_grid`
builds the system, generates and looks up the compiled module and assembles a full
:class:`~vehsim.vehicle.SimulationResult` (attributes, metrics) on each call. A
:class:`GridReplayPlan` does the setup once per run and tire structure; per parameter set it only
lays the tire's parameter records into a copy of the packed buffer and calls the compiled ROS2 loop
(one call across the cores for many sets, ``ros2_grid_batch``), then the compiled derivatives at the
samples for the body signals.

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

import numpy as np

__all__ = ["GridReplayPlan", "grid_replay_plan"]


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


def _layout(road, known=None):
    """``(structure, values)`` of the road's tires: the wheels' tire pattern and each effect's
    :func:`_effect_layout`, in buffer order; None if an effect has no kernel record. ``known``:
    ``{id(effect): (effect, layout)}`` of effects laid out before (the plan's own tire's)."""
    tires, pattern = _distinct_tires(road)
    structure, values = [pattern], []
    for tire in tires:
        for effect in tire.effects:
            entry = None if known is None else known.get(id(effect))
            found = entry[1] if entry is not None and entry[0] is effect else _effect_layout(effect)
            if found is None:
                return None
            structure.append(found[0])
            values.append(found[1])
    return tuple(structure), (np.concatenate(values) if values else np.zeros(0))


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
        # the run's own tire's effects, laid out once: a parameter set changes a few, the rest are these
        self.known = {id(e): (e, _effect_layout(e)) for t in _distinct_tires(system.road)[0] for e in t.effects}
        self.step = float(prepared.step_s)
        self.n_out = len(prepared.steer_rad)
        self.y0 = np.ascontiguousarray(system.initial_state(prepared.initial_speed_mps), np.float64)

    def buffer(self, tire, known=None):
        """The packed parameter buffer of the run with ``tire``, or None if ``tire`` has another
        structure than the plan's module. ``known``: more laid-out effects (:meth:`layouts`), e.g. of
        the tire whose copies ``tire`` is one of."""
        from ..vehicle.road import resolve_road  # lazy: the vehicle engines load only when a replay runs
        found = _layout(resolve_road(None, tire), self.known if known is None else {**self.known, **known})
        if found is None or found[0] != self.structure:
            return None
        return np.concatenate((self.head, found[1]))

    @staticmethod
    def layouts(tire) -> dict:
        """``{id(effect): (effect, layout)}`` of ``tire``'s effects, for :meth:`buffer`'s ``known``."""
        from ..vehicle.road import resolve_road  # lazy: the vehicle engines load only when a replay runs
        return {id(e): (e, _effect_layout(e)) for t in _distinct_tires(resolve_road(None, tire))[0] for e in t.effects}

    def replay(self, buffers) -> list:
        """Replay the run with each parameter buffer (one compiled call across the cores for two or
        more, ``ros2_grid_batch``, else ``ros2_grid``, as ``replay_on_grid`` / ``replay_many_on_grid``);
        one result per buffer with the states, the body signals (``success``, ``message`` and
        ``attrs["engine"]`` set; no metrics, no run attributes)."""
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

    def copies(self, frozen, buffers) -> list:
        """The sensitivity copies of the run with each buffer, on the matrices ``frozen`` of a base
        replay (:meth:`replay_kept`; ``ros2_grid_frozen_batch``, one call across the cores): results
        as :meth:`replay`'s, ``attrs["method"] = "ros2-grid-copy"``: sensitivities, not replays of
        those buffers (:func:`~vehsim.analysis.replay_grid.replay_copies_on_grid`)."""
        from .replay_grid import ros2_compiled_copies  # lazy: the grid rules live with the grid integrator
        P = np.ascontiguousarray(np.stack(buffers), np.float64)
        Y, good = ros2_compiled_copies(self.rhs.loops, frozen, P)
        return self._results(Y, good, P, "ros2-grid-copy")

    def _results(self, Y, good, P, method):
        from ..vehicle.batch import _CarSamples  # lazy: the vehicle engines load only when a replay runs
        from ..vehicle.simulate import _assemble  # lazy: the vehicle engines load only when a replay runs
        from .replay_grid import grid_outcome  # lazy: the grid rules live with the grid integrator
        samples = self.rhs._jac.samples
        results = []
        for k in range(len(P)):
            g = int(good[k])
            result = _assemble(self.system, self.prepared, np.arange(g) * self.step, Y[k][:, :g], False,
                               _CarSamples(samples, P[k]))
            result.success, result.message = grid_outcome(g, self.n_out, self.step)
            result.attrs = {"engine": "numba", "method": method}
            results.append(result)
        return results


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
