r"""Several copies of one car in one numpy right-hand-side call: their tires stacked.

The sensitivity copies of a replay (:func:`vehsim.analysis.replay_grid.replay_copies_on_grid`)
are systems of one vehicle, one road and one manoeuvre whose tires differ only in parameter
numbers. The numpy right-hand side (:meth:`~vehsim.vehicle.two_track.TwoTrackSystem.evaluate`)
takes states of shape ``(n, m)`` with wheel arrays ``(4, m)``; :func:`stacked_system` builds one
system whose tire effects read a record with each differing number an array over the ``m``
copies, shape ``(m,)``, which broadcasts against the ``(4, m)`` wheel arrays. Column ``c`` of its
derivatives is then computed by the same elementwise operations, on the same numbers, as copy
``c``'s own right-hand side on its state ``(n,)``: the laws are not rewritten, only their
parameters are arrays (as :class:`vehsim.vehicle.batch.BatchManeuver` does with manoeuvre numbers).

What is stacked: effects that are the same object in every copy are used as they are; a
:class:`~vehsim.tires.base.KernelEffect` whose ``forces`` is its kernel (``kernel(kin,
record())``) and whose records differ only in number fields is evaluated with the stacked record.
Anything else (a user effect with its own ``forces``, records that differ in an array field, other
vehicles, roads or manoeuvres) is refused with its reason, and so is a stack whose right-hand side
does not reproduce every copy's own exactly at the probe states of :func:`stack_matches` (a law that
branches on a parameter in Python, or that does not broadcast): the caller then evaluates the
copies one by one.
"""

from __future__ import annotations

import copy

import numpy as np

from ..tires.base import KernelEffect, TireModel

__all__ = ["StackedEffect", "stacked_system", "stack_matches"]


class StackedEffect:
    """One effect of ``m`` copies: its kernel on a record whose differing numbers are arrays ``(m,)``
    (a tire effect: ``name``, ``forces(kin)``; the copies' wheel arrays are ``(..., m)``)."""

    __slots__ = ("name", "kernel", "record")

    def __init__(self, name, kernel, record):
        self.name, self.kernel, self.record = name, kernel, record

    def forces(self, kin):
        """The kernel on the stacked record, as :meth:`vehsim.tires.base.KernelEffect.forces`."""
        return self.kernel(kin, self.record)


def _stacked_record(records):
    """One record of the copies' ``records`` (one NamedTuple type): a field equal in every copy as it
    is, a number field that differs as the array of the copies' values; None if an array field
    differs (it would not broadcast over the copies)."""
    first = records[0]
    if any(type(r) is not type(first) for r in records):
        return None
    values = []
    for i, v0 in enumerate(first):
        column = [r[i] for r in records]
        if isinstance(v0, np.ndarray) or any(isinstance(v, np.ndarray) for v in column):
            if not all(isinstance(v, np.ndarray) and v.shape == v0.shape and np.array_equal(v, v0) for v in column):
                return None
            values.append(v0)
        elif all(v == v0 for v in column):
            values.append(v0)
        else:
            values.append(np.array(column, dtype=float))
    return type(first)(*values)


def _stacked_effect(effects):
    """``effects`` (one per copy, same place in each tire) as one effect, or ``(None, reason)``."""
    first = effects[0]
    if all(e is first for e in effects):
        return first, ""
    kind = type(first)
    if not (isinstance(first, KernelEffect) and kind.forces is KernelEffect.forces and kind.kernel_compiles):
        return None, f"effect {getattr(first, 'name', kind.__name__)!r} has its own forces (not a kernel)"
    if any(type(e) is not kind or e.name != first.name for e in effects):
        return None, f"the copies' effects at {first.name!r} differ in type or name"
    record = _stacked_record([e.record() for e in effects])
    if record is None:
        return None, f"effect {first.name!r}: the copies' records differ in more than numbers"
    return StackedEffect(first.name, first.kernel, record), ""


def _stacked_tire(tires):
    """The copies' ``tires`` (one TireModel each, same effects by name) as one, or ``(None, reason)``."""
    first = tires[0]
    if all(t is first for t in tires):
        return first, ""
    if not all(isinstance(t, TireModel) for t in tires):
        return None, "a copy's tire is not a TireModel"
    if any(t.effect_names != first.effect_names or t._resistance != first._resistance or t._plugin != first._plugin
           for t in tires):
        return None, "the copies' tires have different effects"
    effects = []
    for j in range(len(first.effects)):
        column = [t.effects[j] for t in tires]
        if first._plugin[j] and any(e is not column[0] for e in column):
            return None, f"the copies differ in the user effect {column[0].name!r}"
        effect, reason = _stacked_effect(column)
        if effect is None:
            return None, reason
        effects.append(effect)
    stacked = object.__new__(TireModel)
    object.__setattr__(stacked, "effects", tuple(effects))
    object.__setattr__(stacked, "name", first.name)
    object.__setattr__(stacked, "_resistance", first._resistance)
    object.__setattr__(stacked, "_plugin", first._plugin)
    return stacked, ""


def stacked_system(systems):
    """``(system, "")``: one :class:`~vehsim.vehicle.two_track.TwoTrackSystem` whose ``evaluate(t, Y)``,
    ``Y`` of shape ``(n, m)``, gives in column ``c`` what ``systems[c].evaluate(t, Y[:, c])`` gives
    (module docstring); or ``(None, reason)`` when the copies cannot be stacked. Check the result
    with :func:`stack_matches` before using it."""
    first = systems[0]
    for s in systems[1:]:
        if s.vehicle != first.vehicle:
            return None, "the copies' vehicles differ"
        if s.maneuver is not first.maneuver and s.maneuver != first.maneuver:
            return None, "the copies' manoeuvres differ"
        if s.road.road != first.road.road or s.layout != first.layout:
            return None, "the copies' roads or state layouts differ"
        if len(s._groups) != len(first._groups) or any(
                len(g) != len(g0) or any(not _same_wheels(a[1], b[1]) for a, b in zip(g, g0))
                for g, g0 in zip(s._groups, first._groups)):
            return None, "the copies' tires sit on different wheels"
    groups = []
    for k, surface in enumerate(first._groups):
        stacked = []
        for j, (_, wheels) in enumerate(surface):
            tire, reason = _stacked_tire([s._groups[k][j][0] for s in systems])
            if tire is None:
                return None, reason
            stacked.append((tire, wheels))
        groups.append(tuple(stacked))
    system = copy.copy(first)
    object.__setattr__(system, "_groups", tuple(groups))
    return system, ""


def _same_wheels(a, b) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))


def stack_matches(stacked, systems, t, Y) -> bool:
    """Whether ``stacked.evaluate(t, Y)`` equals every ``systems[c].evaluate(t, Y[:, c])`` exactly (a
    law that branches on a parameter or does not broadcast raises or differs: False)."""
    try:
        with np.errstate(all="ignore"):
            F = stacked.evaluate(t, Y)
            own = [s.evaluate(t, Y[:, c]) for c, s in enumerate(systems)]
    except (ValueError, TypeError, IndexError):
        return False
    return F.shape == Y.shape and all(np.array_equal(F[:, c], f) for c, f in enumerate(own))
