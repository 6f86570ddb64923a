"""The tire interface: a tire model is a sum of effects, evaluated on numpy arrays.

An *effect* is any object with

* ``name`` (str): a unique label, e.g. ``"rubber_snow"``;
* ``forces(kin) -> (Fx, Fy)``: its force contribution [N] for the wheel states in ``kin``, a
  :class:`~vehsim.tires.kinematics.ContactKinematics` (checked inputs and slips, one shape);
* optionally ``fit_bounds`` (mapping parameter name -> (low, high)): the parameters that fitting
  may vary, with their physical bounds, readable as attributes; the effect then either is a
  dataclass (copied with :func:`dataclasses.replace`) or has a ``replace(**values)`` method;
* optionally ``motion_resistance = True``: the force is a resistance acting through the wheel
  centre (like snow compaction), which the vehicle keeps out of the wheel-spin balance;
* optionally ``plausible_bounds`` (mapping parameter name -> (low, high)): the range a real tire
  on snow has (narrower than ``fit_bounds``); a diagnosis does not name an effect that explains
  the data only outside it (docs/tires.md, "Plausible ranges");
* optionally a ``kernel(kin, p)``: the force law written with operations that mean the same on
  arrays and numbers (:mod:`vehsim.kernels`), ``p`` the effect's parameter record. A
  :class:`KernelEffect` subclass (a dataclass) gets ``forces`` and the record from its fields;
  the vehicle's compiled engine calls the same kernel per wheel (:mod:`vehsim.tires.compiled`).
  Without a kernel the effect runs on numpy only;
* optionally ``with_tire_effects(effects_by_name) -> effect``: a copy consistent with the other
  effects of the tire it is part of, applied whenever a :class:`TireModel` is built (digging takes
  the rubber contact's friction and stiffness, so that fitting one fits both);
* optionally ``replaces = "rubber_snow"`` (any effect's name): the effect is a different law for
  that effect (a speed-dependent rubber friction, a load-dependent mu, a temperature law), not a
  force on top of it. :meth:`TireModel.with_effect` then swaps it in place of the named effect,
  and fitting and diagnosis refit the new law's parameters with the rest of the model.

No base class is needed, but one saves writing: a :class:`FunctionEffect` around one function
(its keyword defaults are the parameters) or a :class:`KernelEffect` dataclass (its numeric fields
are the parameters) works wherever a built-in does, also compiled. :class:`TireModel` checks the inputs once, at its public
methods, and sums the effects, thesis Eq. (6.1)-(6.3).
"""

from __future__ import annotations

import dataclasses
import inspect
import warnings
from dataclasses import dataclass, field
from typing import Mapping, Protocol, runtime_checkable

import numpy as np

from ..kernels import KernelLaw, law, record_type
from .kinematics import ContactKinematics, wheel_kinematics
from .plugin import PluginError, check_bounds, checked_forces, is_plugin, plugin_label

__all__ = ["Effect", "TireModel", "KernelEffect", "FunctionEffect", "is_motion_resistance", "replaced_effect"]


@runtime_checkable
class Effect(Protocol):
    """Structural type of a tire effect (see module docstring)."""

    name: str

    def forces(self, kin: ContactKinematics) -> tuple[np.ndarray, np.ndarray]: ...


def is_motion_resistance(effect) -> bool:
    """Whether a tire effect is a motion resistance (its ``motion_resistance`` attribute).

    Such a force acts on the vehicle through the wheel centre (like rolling resistance: the
    resultant of the snow's pressure on the leading edge passes close to the axle) and does not
    enter the wheel-spin balance. Thesis Sec. 6.5 enters the snow braking force "into the
    simulation" as such a resistance. Without this a free-rolling wheel would cancel it with a
    little traction slip and a coasting car would not feel it. A user effect opts in by setting
    ``motion_resistance = True``.
    """
    return bool(getattr(effect, "motion_resistance", False))


def replaced_effect(effect) -> str | None:
    """Name of the effect that ``effect`` replaces (its ``replaces`` attribute), or ``None``.

    An effect that replaces another is a different law for the same physics, e.g. a rubber-snow
    brush whose friction falls with sliding speed instead of the constant-mu brush of Eq. (5.1).
    """
    replaces = getattr(effect, "replaces", None)
    if replaces is None:
        return None
    if not isinstance(replaces, str) or not replaces:
        raise PluginError(f"{plugin_label(effect, 'replaces')} = {replaces!r}; it must be the name of the effect it "
                          "replaces (a str such as 'rubber_snow'), or leave it out")
    return replaces


def _check_effect(effect) -> None:
    """The effect contract, checked once per tire: a non-empty str ``name``, a callable ``forces``,
    ``fit_bounds``/``plausible_bounds`` naming parameters the effect has, a valid ``replaces``."""
    name = getattr(effect, "name", None)
    if not isinstance(name, str) or not callable(getattr(effect, "forces", None)):
        raise PluginError(
            f"{plugin_label(effect)} is not a tire effect: it needs a str attribute 'name' and a method "
            "'forces(kin) -> (Fx, Fy)' (or derive it from vehsim.tires.KernelEffect, docs/tires.md)")
    if not name.strip() or name != name.strip() or "." in name:
        raise PluginError(f"{plugin_label(effect, 'name')} = {name!r}; give the effect a non-empty name without "
                          "dots or surrounding spaces, e.g. name = 'claw'")
    bounds = check_bounds(effect, "fit_bounds")
    if bounds and not (dataclasses.is_dataclass(effect) or callable(getattr(effect, "replace", None))):
        raise PluginError(f"{plugin_label(effect, 'fit_bounds')}: the effect declares fit_bounds but is neither a "
                          "dataclass nor has a replace(**values) method, so vehsim cannot set fitted values")
    check_bounds(effect, "plausible_bounds")
    replaced_effect(effect)


def _same_contract(effect, checked) -> bool:
    """Whether ``effect`` passes :func:`_check_effect` because ``checked`` (already checked) did: the
    same class, name, ``fit_bounds``, ``plausible_bounds`` and ``replaces`` (the same objects, or equal
    plain dicts of number pairs, as a property builds them) and a ``forces``; a copy with other
    numbers, :meth:`TireModel.with_parameters`."""
    if effect is checked:
        return True
    if type(effect) is not type(checked) or getattr(effect, "name", None) != getattr(checked, "name", None):
        return False
    for attribute in ("fit_bounds", "plausible_bounds", "replaces"):
        a, b = getattr(effect, attribute, None), getattr(checked, attribute, None)
        if a is b:
            continue
        try:
            same = type(a) is dict and type(b) is dict and a.keys() == b.keys() and \
                all(type(a[k]) is tuple and type(b[k]) is tuple and a[k] == b[k] for k in b)
        except (TypeError, ValueError):
            same = False
        if not same:
            return False
    return callable(getattr(effect, "forces", None))


def _tied(effects: tuple) -> tuple:
    """``effects`` with each that has a ``with_tire_effects(effects_by_name)`` hook made consistent
    with the others (digging takes the rubber contact's friction and stiffness), in one pass."""
    if not any(callable(getattr(e, "with_tire_effects", None)) for e in effects):
        return effects
    named = {getattr(e, "name", None): e for e in effects}
    for e in effects:          # a law that replaces an effect answers for it (rubber_snow_load for rubber_snow)
        replaces = getattr(e, "replaces", None)
        if isinstance(replaces, str) and replaces not in named:
            named[replaces] = e
    return tuple(e.with_tire_effects(named) if callable(getattr(e, "with_tire_effects", None)) else e
                 for e in effects)


@dataclass(frozen=True)
class TireModel:
    """A tire as the sum of its effects.

    Parameters
    ----------
    effects : tuple of Effect
        Contributions that add up, e.g. rubber-snow brush + snow-snow brush + snow braking.
    name : str
        Label of the composition, e.g. ``"multi"``.

    Examples
    --------
    >>> from vehsim.tires import make_tire
    >>> tire = make_tire("double", tire_set="nordic", snow="D7")
    >>> Fx, Fy = tire.forces(slip_ratio=-0.05, slip_angle=0.0, Fz=4000.0, vx=8.33)
    >>> bool(Fx < 0)    # braking slip gives a rearward force
    True
    """

    effects: tuple
    name: str = "custom"
    _resistance: tuple = field(init=False, repr=False, compare=False, default=())
    _plugin: tuple = field(init=False, repr=False, compare=False, default=())

    def __post_init__(self):
        self._set_effects(self.effects)

    def _set_effects(self, effects, checked: tuple | None = None) -> None:
        """Tie, check and index ``effects``; an effect with the contract of the effect at its place in
        ``checked`` (a checked tire's, :func:`_same_contract`) is not checked again."""
        object.__setattr__(self, "effects", _tied(tuple(effects)))
        object.__setattr__(self, "_resistance", tuple(is_motion_resistance(e) for e in self.effects))
        if not self.effects:
            raise ValueError("TireModel needs at least one effect")
        names = [getattr(e, "name", None) for e in self.effects]
        if checked is None or len(checked) != len(self.effects) or \
                not all(_same_contract(e, old) for e, old in zip(self.effects, checked)):
            for effect in self.effects:
                _check_effect(effect)
        object.__setattr__(self, "_plugin", tuple(is_plugin(e) for e in self.effects))
        duplicates = {n for n in names if names.count(n) > 1}
        if duplicates:
            raise ValueError(f"effect names must be unique, repeated: {sorted(duplicates)}")

    # -- evaluation ------------------------------------------------------------------------------
    def forces(self, slip_ratio, slip_angle, Fz, vx):
        """Total tire forces, Eq. (6.1)-(6.3), SAE/ISO wheel axes, on arrays of any shape.

        Parameters
        ----------
        slip_ratio : array_like
            Practical slip [-], Eq. (4.3): < 0 braking, > 0 driving, in [-1, 1].
        slip_angle : array_like
            Slip angle [rad], Eq. (4.4).
        Fz : array_like
            Vertical load [N], >= 0.
        vx : array_like
            Forward speed of the wheel centre [m/s], >= 0.

        Returns
        -------
        Fx, Fy : ndarray
            Longitudinal and lateral force on the tire [N], broadcast shape of the inputs.
        """
        return self.forces_from_kinematics(wheel_kinematics(slip_ratio, slip_angle, Fz, vx))

    def forces_from_kinematics(self, kin: ContactKinematics):
        """:meth:`forces` for already checked inputs (the vehicle's hot path)."""
        Fx, Fy, _ = self.forces_and_resistance(kin)
        return Fx, Fy

    def forces_and_resistance(self, kin: ContactKinematics):
        """``(Fx, Fy, Fx_resistance)``: the forces and the part of Fx that is motion resistance
        (:func:`is_motion_resistance`; 0.0 when the tire has none), each effect evaluated once."""
        Fx = np.zeros(kin.shape)
        Fy = np.zeros(kin.shape)
        Fr = 0.0
        for effect, resistance, plugin in zip(self.effects, self._resistance, self._plugin):
            fx, fy = checked_forces(effect, kin) if plugin else effect.forces(kin)
            Fx = Fx + fx
            Fy = Fy + fy
            if resistance:
                Fr = Fr + fx
        return Fx, Fy, Fr

    def components(self, slip_ratio, slip_angle, Fz, vx) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Each effect's contribution ``{name: (Fx, Fy)}``; they sum to :meth:`forces`."""
        return self.components_from_kinematics(wheel_kinematics(slip_ratio, slip_angle, Fz, vx))

    def components_from_kinematics(self, kin: ContactKinematics) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """:meth:`components` for already checked inputs."""
        out = {}
        for effect, plugin in zip(self.effects, self._plugin):
            fx, fy = checked_forces(effect, kin) if plugin else effect.forces(kin)
            out[effect.name] = (np.broadcast_to(fx, kin.shape).astype(float),
                                np.broadcast_to(fy, kin.shape).astype(float))
        return out

    # -- composition and parameters --------------------------------------------------------------
    @property
    def effect_names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.effects)

    def effect(self, name: str):
        """The effect called ``name``."""
        for e in self.effects:
            if e.name == name:
                return e
        raise KeyError(f"tire {self.name!r} has no effect {name!r}; it has {list(self.effect_names)}")

    def for_side(self, side: str) -> "TireModel":
        """This tire as mounted on the ``"left"`` or ``"right"`` side of the car.

        Effects that describe a handed tire (a Magic Formula with a TYRESIDE, see
        :meth:`vehsim.tires.magic_formula.MagicFormula.for_side`) are swapped for their mirror image
        on the other side; every other effect is symmetric. Returns ``self`` when nothing changes.
        """
        effects = tuple(e.for_side(side) if callable(getattr(e, "for_side", None)) else e for e in self.effects)
        if all(a is b for a, b in zip(effects, self.effects)):
            return self
        return dataclasses.replace(self, effects=effects)

    def with_effect(self, effect, name: str | None = None) -> "TireModel":
        """A copy with ``effect`` added, or swapped in for the effect it ``replaces``.

        Parameters
        ----------
        effect : Effect
            The effect to add. If it declares ``replaces = "NAME"`` (:func:`replaced_effect`), it
            takes the place of the effect ``NAME`` and the copy is labelled ``base[NAME->new]``;
            otherwise it is added and the copy is labelled ``base+new``.
        name : str, optional
            Label of the copy instead of the default.

        Raises
        ------
        ValueError
            If ``effect`` replaces an effect the tire does not have, or has the name of one of the
            tire's effects without declaring ``replaces`` (two laws for one effect cannot both act).
        """
        _check_effect(effect)
        replaces = replaced_effect(effect)
        names = self.effect_names
        if replaces is not None:
            if replaces not in names:
                raise ValueError(f"effect {effect.name!r} replaces {replaces!r}, which tire {self.name!r} does not "
                                 f"have; it has {', '.join(names)}")
            clash = [n for n in names if n == effect.name and n != replaces]
            if clash:
                raise ValueError(f"effect {effect.name!r} replaces {replaces!r} but tire {self.name!r} already has "
                                 f"another effect named {effect.name!r}; rename your effect")
            effects = tuple(effect if e.name == replaces else e for e in self.effects)
            return TireModel(effects, name or f"{self.name}[{replaces}->{effect.name}]")
        if effect.name in names:
            raise ValueError(
                f"tire {self.name!r} already has an effect named {effect.name!r}; to use your law instead of the "
                f"built-in one, give your effect its own name and declare replaces = {effect.name!r} "
                f"(docs/diagnosis.md, 'Effects that replace a built-in')")
        return TireModel(self.effects + (effect,), name or f"{self.name}+{effect.name}")

    def without_effect(self, name: str) -> "TireModel":
        """A copy without the effect called ``name``."""
        self.effect(name)
        return TireModel(tuple(e for e in self.effects if e.name != name), f"{self.name}-{name}")

    def fit_parameters(self) -> dict[str, tuple[float, tuple[float, float]]]:
        """Every fittable parameter as ``{"effect.field": (value, (low, high))}``."""
        out = {}
        for e in self.effects:
            for pname, bounds in dict(getattr(e, "fit_bounds", {}) or {}).items():
                out[f"{e.name}.{pname}"] = (float(getattr(e, pname)), tuple(map(float, bounds)))
        return out

    def with_parameters(self, values: Mapping[str, float]) -> "TireModel":
        """A copy with parameters set, keys ``"effect.field"`` as in :meth:`fit_parameters`.

        A fit calls this on every prediction, so the copy is not checked again where nothing the
        check reads changed: an effect whose class, name, ``fit_bounds``, ``plausible_bounds`` and
        ``replaces`` are those of the (checked) effect it replaces passes :func:`_check_effect` as
        that one did, whatever its numbers (:meth:`_with_checked_effects`)."""
        per_effect: dict[str, dict[str, float]] = {}
        for key, value in values.items():
            ename, _, pname = key.partition(".")
            per_effect.setdefault(ename, {})[pname] = float(value)
        new = []
        for e in self.effects:
            changes = per_effect.pop(e.name, None)
            if changes:
                allowed = getattr(e, "fit_bounds", {}) or {}
                unknown = [k for k in changes if k not in allowed]
                if unknown:
                    raise KeyError(f"effect {e.name!r} has no fittable parameter(s) {sorted(unknown)};"
                                   f" it has {sorted(allowed)}")
                replace = getattr(e, "replace", None)
                e = replace(**changes) if callable(replace) else dataclasses.replace(e, **changes)
            new.append(e)
        if per_effect:
            raise KeyError(f"tire {self.name!r} has no effect(s) {sorted(per_effect)}")
        return self._with_checked_effects(tuple(new))

    def _with_checked_effects(self, effects: tuple) -> "TireModel":
        """``TireModel(effects, self.name)``, not checking the effects again when each has the contract
        of the effect at the same place in this (checked) tire (:meth:`_set_effects`)."""
        new = object.__new__(TireModel)
        object.__setattr__(new, "name", self.name)
        new._set_effects(effects, checked=self.effects)
        return new


class KernelEffect(KernelLaw):
    """Base of a tire effect that *is* its kernel: ``forces(kin) = kernel(kin, self.record())``.

    A subclass is a frozen dataclass with numeric fields (its parameters, the record of
    :class:`~vehsim.kernels.KernelLaw`), a ``name`` field, optionally ``fit_bounds`` and
    ``plausible_bounds``, and one function ``kernel(kin, p)`` (a plain function in the class body
    is made a static law). Quantities computed from non-numeric fields come from ``derived()``.
    A subclass that overrides ``forces`` without a kernel of its own runs on numpy only.

    Examples
    --------
    >>> import numpy as np
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Drag(KernelEffect):
    ...     coefficient: float = 0.01
    ...     name: str = "drag"
    ...     fit_bounds = {"coefficient": (0.0, 0.1)}
    ...     def kernel(kin, p):
    ...         return -p.coefficient * kin.Fz * np.tanh(kin.vx), 0.0 * kin.Fz
    >>> from vehsim.tires import make_tire
    >>> Fx, Fy = make_tire("single").with_effect(Drag()).forces(0.0, 0.0, 4000.0, 10.0)
    >>> round(float(Fx), 6)
    -40.0
    """

    #: False for a subclass whose ``forces`` is its own (not its kernel's): numpy only.
    kernel_compiles = True
    #: The method holding the user's force law, named in plug-in errors (:mod:`vehsim.tires.plugin`).
    law_method = "kernel"

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        own = vars(cls)
        if "kernel" in own:
            cls.kernel_compiles = True
        elif "forces" in own:
            cls.kernel_compiles = False
        cls.law_method = "kernel" if cls.kernel_compiles else "forces"

    #: The force law ``kernel(kin, p) -> (Fx, Fy)``; every subclass defines its own.
    kernel = None

    def forces(self, kin):
        """Forces [N] for checked wheel states: the kernel on arrays."""
        return self.kernel(kin, self.record())


_ARITY_WRAPPERS: dict = {}


def _function_kernel(function, names: tuple):
    """``kernel(kin, p) = function(kin, name=p.name, ...)``: a law the compiled engine can call."""
    law(function)
    key = (function, names)
    if key not in _ARITY_WRAPPERS:
        arguments = "".join(f", {n}=p.{n}" for n in names)
        scope = {"F": function, "__name__": getattr(function, "__module__", None) or __name__}
        exec(f"def function_kernel(kin, p):\n    return F(kin{arguments})\n", scope)  # noqa: S102
        kernel = scope["function_kernel"]
        kernel.__qualname__ = f"function_kernel[{getattr(function, '__qualname__', function)}]"
        _ARITY_WRAPPERS[key] = law(kernel)
    return _ARITY_WRAPPERS[key]


class FunctionEffect:
    """A tire effect from one function, lmfit-style: its keyword defaults are its parameters.

    Parameters
    ----------
    function : callable
        ``function(kin, a=1.0, b=2.0) -> (Fx, Fy)``: the force law, vectorised over ``kin``'s
        arrays; every parameter after ``kin`` is a parameter of the effect, its default its value.
        Written with the operations of :mod:`vehsim.kernels` it also runs compiled.
    name : str, optional
        Effect label; default the function's name.
    params : mapping, optional
        Values overriding the defaults (needed for parameters without one).
    bounds : mapping, optional
        ``{param: (low, high)}`` for the parameters fitting may vary (``fit_bounds``).
    replaces : str, optional
        Name of the effect this function is a different law for (see :func:`replaced_effect`).
    plausible_bounds : mapping, optional
        ``{param: (low, high)}``: the range a real tire on snow has (docs/tires.md).
    motion_resistance : bool
        Whether the force acts through the wheel centre (:func:`is_motion_resistance`).

    Examples
    --------
    >>> import numpy as np
    >>> def rolling_drag(kin, coefficient=0.01):
    ...     return -coefficient * kin.Fz, 0.0 * kin.Fz
    >>> drag = FunctionEffect(rolling_drag, bounds={"coefficient": (0.0, 0.1)})
    >>> drag.name, drag.params, drag.replace(coefficient=0.02).coefficient
    ('rolling_drag', {'coefficient': 0.01}, 0.02)
    """

    #: The user's force law is the function itself: plug-in errors name it, not a method.
    law_method = ""

    def __init__(self, function, name=None, params=None, bounds=None, replaces=None, *,
                 plausible_bounds=None, motion_resistance=False):
        if isinstance(function, str) and callable(name):
            warnings.warn("FunctionEffect(name, function, params, bounds) is deprecated: write "
                          "FunctionEffect(function, name=..., bounds=...) with the parameters as the function's "
                          "keyword defaults", DeprecationWarning, stacklevel=2)
            function, name = name, function
        if not callable(function):
            raise TypeError(f"FunctionEffect needs a function kernel(kin, param=default, ...), got {function!r}")
        parameters = list(inspect.signature(function).parameters.values())
        if not parameters or parameters[0].kind not in (parameters[0].POSITIONAL_ONLY,
                                                         parameters[0].POSITIONAL_OR_KEYWORD):
            raise TypeError(f"FunctionEffect: {getattr(function, '__qualname__', function)} must take the wheel "
                            "state kin as its first argument")
        given = dict(params or {})
        values = {}
        for p in parameters[1:]:
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                raise TypeError(f"FunctionEffect: {function.__qualname__} takes *{p.name}; name each parameter")
            if p.name in given:
                values[p.name] = given.pop(p.name)
            elif p.default is not p.empty:
                values[p.name] = p.default
            else:
                raise TypeError(f"FunctionEffect: parameter {p.name!r} of {function.__qualname__} has no default; "
                                f"give it one (def {function.__name__}(kin, {p.name}=...))")
        if given:
            raise TypeError(f"FunctionEffect: {function.__qualname__} has no parameter(s) {sorted(given)}")
        self.function = function
        self.name = function.__name__ if name is None else name
        self.params = values
        self.bounds = dict(bounds or {})
        self.replaces = replaces
        self.plausible_bounds = dict(plausible_bounds or {})
        self.motion_resistance = bool(motion_resistance)
        for label, table in (("bounds", self.bounds), ("plausible_bounds", self.plausible_bounds)):
            unknown = set(table) - set(values)
            if unknown:
                raise ValueError(f"FunctionEffect {self.name!r}: {label} for unknown params {sorted(unknown)}; "
                                 f"it has {sorted(values)}")
        self._record = None

    def __repr__(self):
        return f"FunctionEffect({getattr(self.function, '__qualname__', self.function)}, name={self.name!r}, " \
               f"params={self.params!r})"

    def __eq__(self, other):
        return (type(other) is FunctionEffect and other.function is self.function and other.name == self.name
                and other.params == self.params and other.bounds == self.bounds and other.replaces == self.replaces)

    def __hash__(self):
        return hash((self.function, self.name))

    def forces(self, kin):
        fx, fy = self.function(kin, **self.params)
        return np.broadcast_to(np.asarray(fx, float), kin.shape), np.broadcast_to(np.asarray(fy, float), kin.shape)

    @property
    def kernel(self):
        """The function as a kernel of the parameter record (compiled per wheel by the vehicle)."""
        return _function_kernel(self.function, tuple(self.params))

    def record(self):
        """The parameters as a named record (:func:`vehsim.kernels.record_type`)."""
        if self._record is None:
            f = self.function
            owner = f"{getattr(f, '__module__', '?')}.{getattr(f, '__qualname__', '?')}"
            values = {k: float(v) for k, v in self.params.items()}
            self._record = record_type(owner, tuple(values))(**values)
        return self._record

    @property
    def fit_bounds(self):
        return dict(self.bounds)

    def __getattr__(self, item):
        # parameters read as attributes, e.g. effect.coefficient (used by TireModel.fit_parameters)
        params = self.__dict__.get("params", {})
        if item in params:
            return params[item]
        raise AttributeError(item)

    def __call__(self, **values):
        """A copy with some parameter values changed (``ViscousShear(mu_v=0.08)``), as :meth:`replace`."""
        return self.replace(**values)

    def replace(self, **values):
        """A copy with some parameter values changed."""
        unknown = set(values) - set(self.params)
        if unknown:
            raise KeyError(f"FunctionEffect {self.name!r} has no parameters {sorted(unknown)}")
        return FunctionEffect(self.function, self.name, {**self.params, **values}, self.bounds, self.replaces,
                              plausible_bounds=self.plausible_bounds, motion_resistance=self.motion_resistance)
