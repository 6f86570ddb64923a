"""The plug-in boundary: what fails in a user's effect is reported as the user's, in one line.

A user effect is code vehsim calls: its module (imported from ``FILE.py``), its ``forces`` (or
``kernel``), its ``fit_bounds`` and ``plausible_bounds``, ``name`` and ``replaces``. Each call
through this module names the file, the class and the method and says what was wrong, e.g.
``my_effect.py:Claw.forces returned 3 values; it must return (Fx, Fy) arrays of the input's
length``, as a :class:`PluginError` (a ``ValueError``: the CLI prints it as one line and exits
with status 2). A ``SystemExit`` raised by a plug-in is an error of the plug-in, not an exit.

vehsim's own effects (classes defined in a ``vehsim.`` module, other than
:class:`~vehsim.tires.base.FunctionEffect` around a user's function) are not wrapped: their
``forces`` runs directly, so the check costs nothing on the built-in hot path.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
from collections.abc import Mapping

import numpy as np

__all__ = ["PluginError", "is_plugin", "plugin_label", "call_plugin", "checked_forces", "check_bounds"]


class PluginError(ValueError, TypeError):
    """A user effect (plug-in) failed or broke the effect contract; the message names file, class and method."""


def _user_code(effect):
    """The user's object behind ``effect``: a FunctionEffect's function, else the effect's class."""
    function = getattr(effect, "function", None)
    if function is not None and type(effect).__name__ == "FunctionEffect" and callable(function):
        return function
    return type(effect)


def is_plugin(effect) -> bool:
    """Whether ``effect`` runs code that is not vehsim's own."""
    module = getattr(_user_code(effect), "__module__", "") or ""
    return module.split(".")[0] != "vehsim"


def plugin_label(effect, method: str | None = None) -> str:
    """``"my_effect.py:Claw.forces"``: the file, the class (or function) and the method of a plug-in."""
    code = _user_code(effect)
    try:
        path = inspect.getsourcefile(code)
    except TypeError:
        path = None
    where = os.path.basename(path) if path else (getattr(code, "__module__", None) or "?")
    name = getattr(code, "__qualname__", type(code).__name__)
    return f"{where}:{name}" + (f".{method}" if method else "")


def _describe(exc: BaseException) -> str:
    text = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def call_plugin(effect, method: str | None, function, *args, **kwargs):
    """``function(*args, **kwargs)``, a call into ``effect``'s code: any exception (``SystemExit``
    included) becomes a :class:`PluginError` naming ``effect``'s ``method``."""
    try:
        return function(*args, **kwargs)
    except PluginError:
        raise
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - whatever the plug-in raises is its failure
        raise PluginError(f"{plugin_label(effect, method)} raised {_describe(exc)}") from exc


def _forces_method(effect) -> str:
    """The method that holds the user's force law: ``kernel`` for a KernelEffect/FunctionEffect, else ``forces``."""
    return getattr(type(effect), "law_method", "forces")   # "" for a FunctionEffect: the label is the function


def checked_forces(effect, kin):
    """``effect.forces(kin)`` for a plug-in, checked: two real arrays broadcastable to the input's
    shape, finite. Returns ``(Fx, Fy)`` as float arrays of ``kin.shape``."""
    method = _forces_method(effect)
    label = plugin_label(effect, method or None)
    out = call_plugin(effect, method or None, effect.forces, kin)
    what = "its kernel" if method == "kernel" else "it"
    rule = f"{what} must return (Fx, Fy) arrays of the input's length ({kin.shape[0] if kin.shape else 1})"
    if not isinstance(out, (tuple, list)):
        raise PluginError(f"{label} returned {type(out).__name__}, not a pair; {rule}")
    if len(out) != 2:
        raise PluginError(f"{label} returned {len(out)} values; {rule}")
    forces = []
    for axis, value in zip(("Fx", "Fy"), out):
        try:
            array = np.asarray(value)
        except Exception:  # noqa: BLE001
            array = np.asarray(None)
        if array.dtype.kind not in "biuf":
            raise PluginError(f"{label} returned {axis} of type {type(value).__name__} ({array.dtype}); {rule}")
        try:
            array = np.broadcast_to(array.astype(float), kin.shape)
        except ValueError:
            raise PluginError(f"{label} returned {axis} of shape {array.shape} for inputs of shape {kin.shape}; "
                              f"{rule}") from None
        bad = ~np.isfinite(array)
        if bad.any():
            j = int(np.flatnonzero(bad.ravel())[0])
            at = ", ".join(f"{n}={float(np.broadcast_to(getattr(kin, n), kin.shape).ravel()[j]):.6g}"
                           for n in ("slip_ratio", "slip_angle", "Fz", "vx"))
            raise PluginError(f"{label} returned a non-finite {axis} ({array.ravel()[j]}) at {at}; forces must be "
                              "finite numbers [N]")
        forces.append(array)
    return forces[0], forces[1]


def check_bounds(effect, attribute: str, required_known=True) -> dict:
    """``effect.<attribute>`` (``fit_bounds`` or ``plausible_bounds``) as ``{parameter: (low, high)}``,
    checked: a mapping, every key a parameter the effect has, every value two finite numbers
    ``low < high``. Raises :class:`PluginError` naming the effect's file and class."""
    table = call_plugin(effect, attribute, getattr, effect, attribute, {})
    if isinstance(table, dict) and all(type(v) is tuple and len(v) == 2 and type(v[0]) is float and
                                       type(v[1]) is float and v[0] < v[1] for v in table.values()) \
            and all(_has_parameter(effect, k) for k in table if isinstance(k, str)) \
            and all(isinstance(k, str) for k in table):
        return dict(table)             # the common case, checked without building a label
    label = plugin_label(effect, attribute)
    if table is None:
        return {}
    if not isinstance(table, Mapping):
        raise PluginError(f"{label} is a {type(table).__name__}; it must be a dict {{parameter: (low, high)}}, "
                          f"e.g. {{'mu_v': (0.0, 0.5)}}")
    out = {}
    for name, bounds in table.items():
        if not isinstance(name, str) or (required_known and not _has_parameter(effect, name)):
            raise PluginError(f"{label} names {name!r}, which is not a parameter of the effect; its parameters "
                              f"are {', '.join(_parameters(effect)) or 'none'}")
        try:
            low, high = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise PluginError(f"{label}[{name!r}] = {bounds!r}; give two numbers (low, high)") from None
        if not (np.isfinite(low) and np.isfinite(high) and low < high):
            raise PluginError(f"{label}[{name!r}] = {bounds!r} is empty or not finite; give low < high")
        out[name] = (low, high)
    return out


def _parameters(effect) -> list[str]:
    params = getattr(effect, "params", None)
    if isinstance(params, Mapping):
        return list(params)
    if dataclasses.is_dataclass(effect):
        return [f.name for f in dataclasses.fields(effect)
                if isinstance(getattr(effect, f.name, None), (int, float, np.integer, np.floating))
                and not isinstance(getattr(effect, f.name), bool)]
    return [k for k, v in vars(effect).items() if not k.startswith("_") and isinstance(v, (int, float))]


def _has_parameter(effect, name: str) -> bool:
    try:
        value = getattr(effect, name)
    except Exception:  # noqa: BLE001 - a property of the plug-in that fails: not a parameter
        return False
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
