"""Candidate effects for the diagnosis: the built-ins, a sensor offset, rolling resistance, user effects.

A *candidate* builds an effect for one measurement condition (tire type, snow type, snow depth),
because the snow effects depend on the snow the sweep was run on. Built-ins:

========================  ======================================================  ==============
name                      effect                                                  fitted
========================  ======================================================  ==============
``snow_snow``             snow-snow brush of the packed voids, Eq. (5.3)-(5.7)     mu, C_x, C_y
``snow_braking``          compaction step ahead of the tire, Sec. 5.3              scale
``bulldozing``            sidewall bulldozing, Sec. 5.4, Eq. (5.18)-(5.24)         scale
``digging``               claw ploughing and excavation, Sec. 5.5                  n_e, l_e
``offset``                constant sensor offset of the measured forces            Fx0, Fy0
``rolling_resistance``    ``Fx = -f_r F_z``, opposing travel                       f_r
``rubber_snow_load``      rubber-snow brush with load-dependent mu and C           mu, C, p_mu1, p_c1
                          (MF ``dfz``, :mod:`vehsim.tires.load_sensitivity`);
                          replaces ``rubber_snow``
``snow_snow_load``        the same for the snow-snow brush; replaces ``snow_snow``  mu, C, p_mu1, p_c1
========================  ======================================================  ==============

``offset`` is a property of the measurement, not of the tire: never simulate a vehicle with it.
``rolling_resistance`` is the generic, snow-independent look-alike of snow braking (both are
load-dependent forces against travel); telling them apart needs more than one snow type or depth.

A user effect is given as ``FILE.py:NAME`` or ``package.module:NAME``; ``NAME`` is either an
effect object (``name``, ``forces(kin)``, ``fit_bounds``; e.g. a
:class:`~vehsim.tires.base.FunctionEffect`) or a class/function that returns one and may take the
keywords ``tire``, ``snow``, ``depth_m`` of the condition. A user effect that declares
``replaces = "NAME"`` is a different law for the base effect ``NAME``: the candidate is the base
with that effect swapped (:func:`composed_name` labels it ``double[rubber_snow->speed_friction]``).
A user effect named like a base effect without ``replaces`` is an error
(:func:`check_candidate_fits_base`).
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.util
import inspect
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, ClassVar

import numpy as np

from ..measurements.condition import Condition
from ..options import name_list
from ..snow import get_snow
from ..tires.base import TireModel, _check_effect, replaced_effect
from ..tires.plugin import PluginError
from ..tires.effects import Bulldozing, Digging, SnowBraking
from ..tires.rolling_resistance import RollingResistance
from ..tires.load_sensitivity import load_sensitive
from ..tires.models import make_tire, multi_effects, rubber_snow, snow_snow
from ..tires.params import DEFAULT_GEOMETRY

__all__ = [
    "Condition", "Candidate", "SensorOffset", "RollingResistance", "BUILTIN_CANDIDATES",
    "DEFAULT_CANDIDATES", "get_candidates", "load_user_effect", "model_builder", "add_candidates",
    "composed_name", "check_candidate_fits_base", "applicable_candidates", "unknown_replacement",
]


@dataclass(frozen=True)
class SensorOffset:
    """Constant offsets of the measured forces (load-cell zero error), ``(Fx0, Fy0)`` [N].

    Not a tire effect: a diagnosis candidate for the measurement chain.
    """

    offset_x_N: float = 0.0
    offset_y_N: float = 0.0
    name: str = "offset"

    fit_bounds: ClassVar[dict] = {"offset_x_N": (-3000.0, 3000.0), "offset_y_N": (-3000.0, 3000.0)}

    def forces(self, kin):
        return np.full(kin.shape, float(self.offset_x_N)), np.full(kin.shape, float(self.offset_y_N))


@dataclass(frozen=True)
class Candidate:
    """An effect to try, built per measurement condition.

    Parameters
    ----------
    name : str
        Effect name (the ``name`` of the effects it builds).
    build : callable
        ``build(condition) -> effect``.
    description : str
        One line for reports.
    source : str
        ``"built-in"`` or where a user effect came from.
    """

    name: str
    build: Callable[[Condition], object]
    description: str = ""
    source: str = "built-in"
    replaces: str | None = None

    def effect(self, condition: Condition):
        effect = self.build(condition)
        _check_effect(effect)
        if effect.name != self.name:
            raise ValueError(f"candidate {self.name!r} built an effect named {effect.name!r}")
        if replaced_effect(effect) != self.replaces:
            raise ValueError(f"candidate {self.name!r} built an effect that replaces {replaced_effect(effect)!r}, "
                             f"not {self.replaces!r}")
        return effect

    @property
    def label(self) -> str:
        """``name``, or ``replaced->name`` for an effect that replaces a base effect."""
        return f"{self.replaces}->{self.name}" if self.replaces else self.name


def _geometry():
    return DEFAULT_GEOMETRY


def _snow_braking(c):
    return SnowBraking(snow=c.snow, depth_m=c.depth_m)


def _bulldozing(c):
    return Bulldozing(snow=c.snow, depth_m=c.depth_m)


def _digging(c):
    return [e for e in multi_effects(c.tire, get_snow(c.snow), c.depth_m, _geometry()) if isinstance(e, Digging)][0]


#: name -> built-in candidate effect of the diagnosis (``--candidates``)
BUILTIN_CANDIDATES: dict[str, Candidate] = {
    "snow_snow": Candidate("snow_snow", lambda c: snow_snow(c.tire),
                           "snow-snow brush of the snow packed in the tread voids, Eq. (5.3)-(5.7)"),
    "snow_braking": Candidate("snow_braking", _snow_braking,
                              "snow braking: compaction step ahead of the tire, Sec. 5.3"),
    "bulldozing": Candidate("bulldozing", _bulldozing, "sidewall bulldozing in lateral slip, Sec. 5.4"),
    "digging": Candidate("digging", _digging, "claw ploughing (sliding) and excavation (traction), Sec. 5.5"),
    "offset": Candidate("offset", lambda c: SensorOffset(), "constant sensor offset of the measured forces"),
    "rolling_resistance": Candidate("rolling_resistance", lambda c: RollingResistance(),
                                    "rolling resistance proportional to load, independent of snow"),
    "rubber_snow_load": Candidate("rubber_snow_load", lambda c: load_sensitive(rubber_snow(c.tire)),
                                  "rubber-snow friction and stiffness as functions of load, mu0 (1 + p dfz)",
                                  replaces="rubber_snow"),
    "snow_snow_load": Candidate("snow_snow_load", lambda c: load_sensitive(snow_snow(c.tire)),
                                "snow-snow friction and stiffness as functions of load, mu0 (1 + p dfz)",
                                replaces="snow_snow"),
}

#: Candidates tried when none are named.
DEFAULT_CANDIDATES = tuple(BUILTIN_CANDIDATES)


def _import_object(spec: str):
    target, sep, attr = spec.rpartition(":")
    if not sep or not target or not attr:
        raise ValueError(f"user effect {spec!r} must be FILE.py:NAME or package.module:NAME")
    if not target.endswith(".py") and "/" not in target and not Path(target).exists() \
            and Path(target.replace(".", "/") + ".py").is_file():
        target = target.replace(".", "/") + ".py"        # `my_effect:Name` from the file's folder
    if target.endswith(".py") or "/" in target or Path(target).exists():
        path = Path(target)
        if not path.exists():
            raise FileNotFoundError(f"user effect file {path} does not exist (from {spec!r})")
        if path.is_dir() or path.suffix != ".py":
            raise ValueError(f"user effect {spec!r}: {path} is not a Python file; give FILE.py:NAME")
        # the same name in every process (numba's cache of a compiled user kernel refers to it)
        module_name = f"vehsim_user_effect_{hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:16]}"
        module_spec = importlib.util.spec_from_file_location(module_name, path)
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[module_name] = module  # dataclasses need the module registered
        keep_bytecode = sys.dont_write_bytecode
        sys.dont_write_bytecode = True     # the user's folder gets no __pycache__ from vehsim
        try:
            module_spec.loader.exec_module(module)
        except (Exception, SystemExit) as exc:  # the user's file: its error is the message; an exit is an error
            sys.modules.pop(module_name, None)
            where = f" (line {exc.lineno})" if isinstance(exc, SyntaxError) and exc.lineno else ""
            detail = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
            raise PluginError(f"user effect file {path} failed to load{where}: {type(exc).__name__}"
                              f"{': ' + detail if detail else ''}"
                              + (" (a plug-in must not call sys.exit)" if isinstance(exc, SystemExit) else "")) from exc
        finally:
            sys.dont_write_bytecode = keep_bytecode
    else:
        try:
            module = importlib.import_module(target)
        except SystemExit as exc:
            raise PluginError(f"user effect module {target!r} raised SystemExit({exc.code!r}) while imported "
                              "(a plug-in must not call sys.exit)") from exc
        except ImportError as exc:
            raise ValueError(f"user effect {spec!r}: cannot import {target!r} ({exc}); give FILE.py:NAME or an "
                             "importable package.module:NAME") from exc
    try:
        return getattr(module, attr)
    except AttributeError:
        names = [n for n in dir(module) if not n.startswith("_")]
        raise ValueError(f"{target} has no {attr!r}; it defines {names}") from None


def _is_effect(obj) -> bool:
    return (not inspect.isclass(obj) and isinstance(getattr(obj, "name", None), str)
            and callable(getattr(obj, "forces", None)))


def _factory(obj):
    """``obj`` (effect class or function) called with the condition keywords it accepts."""
    try:
        parameters = inspect.signature(obj).parameters
    except (TypeError, ValueError):
        parameters = {}
    takes_all = any(p.kind == p.VAR_KEYWORD for p in parameters.values())

    def build(condition: Condition):
        kwargs = {k: v for k, v in condition._asdict().items() if takes_all or k in parameters}
        try:
            return obj(**kwargs)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - the user's constructor failed
            detail = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
            raise PluginError(f"{_code_label(obj)} could not be called to build an effect ({type(exc).__name__}"
                              f"{': ' + detail if detail else ''}); give an effect object, a class or a factory "
                              "taking the keywords tire, snow, depth_m") from exc
    return build


def _code_label(obj) -> str:
    """``file.py:Name`` of a user's class or function."""
    try:
        path = inspect.getsourcefile(obj)
    except TypeError:
        path = None
    return f"{Path(path).name if path else getattr(obj, '__module__', '?')}:{getattr(obj, '__qualname__', obj)}"


def load_user_effect(spec) -> Candidate:
    """Candidate from ``FILE.py:NAME``, ``package.module:NAME``, an effect object or a factory.

    Raises
    ------
    ValueError, TypeError
        If the object is not an effect (needs ``name``, ``forces(kin)``; ``fit_bounds`` for
        diagnosis), naming what is missing.
    """
    obj = _import_object(spec) if isinstance(spec, str) else spec
    source = spec if isinstance(spec, str) else "python object"
    if _is_effect(obj):
        _check_effect(obj)
        effect = obj
        build = lambda condition, effect=effect: effect  # noqa: E731
    elif callable(obj):
        build = _factory(obj)
        effect = build(Condition())
        if not _is_effect(effect):
            raise PluginError(f"{_code_label(obj)} returned {type(effect).__name__}, which is not an effect: it needs a "
                              "str 'name' and 'forces(kin) -> (Fx, Fy)' (derive it from vehsim.tires.KernelEffect)")
        _check_effect(effect)
    else:
        raise PluginError(f"user effect {source!r} is a {type(obj).__name__}: give an effect object, class or "
                          "factory function")
    described = getattr(obj, "function", None) if type(obj).__name__ == "FunctionEffect" else None
    doc = (inspect.getdoc(described or (obj if not _is_effect(obj) else type(obj))) or "").split("\n")[0]
    return Candidate(effect.name, build, doc or f"user effect from {source}", source, replaced_effect(effect))


def get_candidates(names=None, user_effects=()) -> list[Candidate]:
    """Built-in candidates by name (default :data:`DEFAULT_CANDIDATES`) plus user effects."""
    if isinstance(names, str):
        names = name_list("candidates", names)
    names = DEFAULT_CANDIDATES if names is None else tuple(names)
    out = []
    for n in names:
        if isinstance(n, Candidate):
            out.append(n)
        elif n in BUILTIN_CANDIDATES:
            out.append(BUILTIN_CANDIDATES[n])
        else:
            close = difflib.get_close_matches(n, list(BUILTIN_CANDIDATES), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"unknown candidate effect {n!r}{hint}; built-ins: {', '.join(BUILTIN_CANDIDATES)}; "
                             "pass your own with --effect FILE.py:NAME")
    out += [u if isinstance(u, Candidate) else load_user_effect(u) for u in user_effects]
    seen = set()
    for c in out:
        if c.name in seen:
            raise ValueError(f"candidate {c.name!r} given twice")
        seen.add(c.name)
    return out


def model_builder(base) -> Callable[[Condition], TireModel]:
    """``condition -> TireModel`` for a model name (built per tire/snow/depth), a TireModel or a builder."""
    if isinstance(base, str):
        make_tire(base)  # fail early on an unknown name

        def build(c: Condition, base=base):
            return make_tire(base, tire_set=c.tire, snow=c.snow, depth_m=c.depth_m)
        build.model_name = base
        return build
    if isinstance(base, TireModel):
        build = lambda c, base=base: base  # noqa: E731
        build.model_name = base.name
        return build
    if callable(base):
        return base
    raise TypeError(f"base model must be a model name, a TireModel or a builder, got {base!r}")


def add_candidates(builder, candidates) -> Callable[[Condition], TireModel]:
    """Builder of ``builder``'s model plus the effects of ``candidates``."""
    candidates = list(candidates)

    def build(c: Condition):
        model = builder(c)
        for cand in candidates:
            model = model.with_effect(cand.effect(c))
        return model
    build.model_name = composed_name(getattr(builder, "model_name", "model"), candidates)
    return build


def composed_name(base_name: str, candidates) -> str:
    """Label of a base model with candidates added or swapped in: ``double+snow_braking``,
    ``double[rubber_snow->speed_friction]`` (as :meth:`~vehsim.tires.TireModel.with_effect`)."""
    name = base_name
    for c in candidates:
        name = f"{name}[{c.replaces}->{c.name}]" if c.replaces else f"{name}+{c.name}"
    return name


def applicable_candidates(candidates, base_effects, base_name: str):
    """``(kept, skipped)``: the candidates that can be tried on the base, and the others with the reason
    (:func:`check_candidate_fits_base`; ``skipped`` rows are ``{"effect", "reason"}``)."""
    reasons = {c.name: check_candidate_fits_base(c, base_effects, base_name) for c in candidates}
    return ([c for c in candidates if not reasons[c.name]],
            [{"effect": c.name, "reason": reasons[c.name]} for c in candidates if reasons[c.name]])


def check_candidate_fits_base(candidate: Candidate, base_effects, base_name: str) -> str | None:
    """Why ``candidate`` cannot be tried on a base with ``base_effects``, or ``None`` if it can.

    A built-in already in the base is skipped (the reason is returned); a user effect that has the
    name of a base effect without declaring ``replaces`` is an error, because two laws for one
    effect cannot both act and the user meant to swap one for the other.

    Raises
    ------
    ValueError
        For a user effect named like a base effect that does not declare ``replaces``, or that
        replaces an effect the base does not have (:func:`unknown_replacement`).
    """
    base_effects = tuple(base_effects)
    if candidate.replaces is not None:
        if candidate.replaces not in base_effects:
            if candidate.source != "built-in":
                raise PluginError(unknown_replacement(candidate, base_effects, base_name))
            return (f"it replaces {candidate.replaces!r}, which the base model {base_name!r} does not have "
                    f"(it has {', '.join(base_effects)})")
        return None
    if candidate.name in base_effects:
        if candidate.source == "built-in":
            return f"already in the base model {base_name!r}"
        raise ValueError(
            f"user effect {candidate.name!r} ({candidate.source}) has the name of an effect of the base model "
            f"{base_name!r}; to test your law instead of the built-in one, give it its own name and declare "
            f"replaces = {candidate.name!r} (docs/diagnosis.md, 'Effects that replace a built-in')")
    return None


def unknown_replacement(candidate: Candidate, base_effects, base_name: str) -> str:
    """The one message for a user effect whose ``replaces`` names an effect the base does not have
    (refused by fit, diagnose and compare-measured alike)."""
    base_effects = tuple(base_effects)
    close = difflib.get_close_matches(candidate.replaces, base_effects, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return (f"user effect {candidate.name!r} ({candidate.source}) replaces {candidate.replaces!r}, which the base "
            f"model {base_name!r} does not have{hint}; it has {', '.join(base_effects)}")
