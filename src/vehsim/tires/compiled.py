r"""Which tire effects compile, and the generated code that sums their kernels for one wheel.

Every effect that can run on the compiled engine has

* ``kernel``: a function ``kernel(kin, p) -> (Fx, Fy)`` written as a law (:mod:`vehsim.kernels`),
  which its ``forces`` calls on arrays (``kin`` a
  :class:`~vehsim.tires.kinematics.ContactKinematics`), and which the compiled engine calls per
  wheel (``kin`` a :class:`~vehsim.tires.kinematics.PointKinematics`, same field names);
* ``record()``: its parameters as a ``typing.NamedTuple`` (numbers and float arrays), read by name
  inside the kernel, derived from its fields (:class:`~vehsim.tires.base.KernelEffect`,
  :class:`~vehsim.tires.base.FunctionEffect`).

Nothing here switches on effect types or knows a parameter's position: :func:`effect_kernel`
reads those two attributes, and :func:`tire_source` writes the Python source of a function that
calls each effect's kernel in turn and sums the forces, thesis Eq. (6.1)-(6.3). The vehicle's
compiled right-hand side (:mod:`vehsim.vehicle.compiled`) compiles that source with numba.

An effect without a kernel (a user effect that provides none, or one numba cannot type) makes
the tire numpy-only: :func:`unsupported_effects` names it and why, and
``simulate(engine="numba")`` reports that.

Examples
--------
>>> from vehsim.tires import make_tire
>>> from vehsim.tires.compiled import unsupported_effects
>>> unsupported_effects(make_tire("multi")), unsupported_effects(make_tire("magic_formula"))
([], [])
"""

from __future__ import annotations

import hashlib
import inspect
import os
import warnings
from pathlib import Path

import numpy as np

from ..kernels import as_record, law, register_with_numba
from .base import TireModel, is_motion_resistance
from .kinematics import point_kinematics

__all__ = ["effect_kernel", "tire_kernels", "unsupported_effects", "numba_available", "as_record", "RecordPacker",
           "tire_source"]


def numba_available() -> bool:
    """Whether numba can be imported."""
    try:
        import numba  # lazy: numba only when compiling; noqa: F401
    except ImportError:
        return False
    return True


def defining_class(cls, attribute):
    """(Used by the vehicle's manoeuvre and road checks; tire effects need none.) The class in ``cls``'s MRO whose own namespace defines ``attribute`` (None if none does)."""
    for klass in cls.__mro__:
        if attribute in vars(klass):
            return klass
    return None


def _legacy_record(effect):
    """The one adapter for effects written the old way (``kernel`` + ``kernel_params()``)."""
    cls = type(effect)
    if cls not in _WARNED:
        _WARNED.add(cls)
        warnings.warn(f"{cls.__module__}.{cls.__qualname__}: kernel_params() is deprecated; derive the class from "
                      "vehsim.tires.KernelEffect (its numeric fields are the record) or wrap the law in "
                      "FunctionEffect (docs/tires.md, 'Write your own effect')", DeprecationWarning, stacklevel=3)
    return effect.kernel_params()


_WARNED: set = set()
_PROBED: dict = {}


def _is_vehsim_law(function) -> bool:
    return (getattr(function, "__module__", "") or "").split(".")[0] == "vehsim"


def _probe(kernel, record):
    """None if numba compiles ``kernel`` for one wheel state and ``record``'s types, else numba's reason
    (first line). Run once per kernel and record type, for kernels that are not vehsim's own."""
    key = (kernel, type(record), tuple(np.ndim(v) for v in record))
    if key not in _PROBED:
        stamp = _probe_stamp(kernel, record)
        if stamp is not None and stamp.exists():
            _PROBED[key] = stamp.read_text() or None
            return _PROBED[key]
        import numba  # lazy: numba only when compiling
        law(kernel)
        register_with_numba()

        def probe(s, a, Fz, vx, p):
            fx, fy = kernel(point_kinematics(s, a, Fz, vx), p)
            return float(fx), float(fy)
        try:
            numba.njit(probe)(-0.05, 0.02, 4000.0, 10.0, record)
            _PROBED[key] = None
        except Exception as exc:  # noqa: BLE001 - numba's typing and lowering errors have no common base
            lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
            detail = next((ln for ln in lines if not ln.startswith(("Failed in", "During:"))), type(exc).__name__)
            _PROBED[key] = f"numba cannot compile its kernel ({detail[:200]}); it runs on numpy only"
        if stamp is not None:
            try:
                tmp = stamp.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(_PROBED[key] or "")
                os.replace(tmp, stamp)
            except OSError:
                pass                   # a read-only cache: probe again next time
    return _PROBED[key]


def _probe_stamp(kernel, record):
    """Where the verdict of :func:`_probe` is kept between processes (next to the compiled right-hand
    sides, ``$VEHSIM_CACHE_DIR/kernels``), keyed on the kernel's code and file text, the record's
    fields and numba's version; None if the kernel has no file."""

    function = getattr(kernel, "__globals__", {}).get("F", kernel)     # a FunctionEffect's own function
    try:
        path = inspect.getsourcefile(function)
    except TypeError:
        path = None
    if not path or not os.path.exists(path):
        return None
    import numba  # lazy: numba only when compiling
    digest = hashlib.sha256()
    for part in (numba.__version__, getattr(kernel, "__qualname__", ""), repr(kernel.__code__.co_code),
                 repr(record._fields), repr([np.ndim(v) for v in record])):
        digest.update(part.encode())
    digest.update(open(path, "rb").read())
    root = os.environ.get("VEHSIM_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "vehsim")
    folder = os.path.join(root, "kernels")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        return None
    return Path(folder) / f"probe_{digest.hexdigest()[:20]}.txt"


def effect_kernel(effect):
    """``(kernel, parameter record)`` of an effect, or a string saying why it has none.

    The kernel is the effect's ``kernel`` and the record its ``record()`` (a
    :class:`~vehsim.tires.base.KernelEffect` or :class:`~vehsim.tires.base.FunctionEffect`); an
    effect written the old way (``kernel_params()``) goes through one adapter, with a
    ``DeprecationWarning``. A kernel that is not vehsim's own is compiled once on one wheel state
    first: if numba cannot type it, the string says so (and the engine ``auto`` keeps numpy).
    """
    cls = type(effect)
    if not getattr(effect, "kernel_compiles", True):
        return f"{cls.__name__} overrides forces() without a kernel of its own (numpy only; define kernel(kin, p))"
    kernel = getattr(effect, "kernel", None)
    if not callable(kernel):
        return "no kernel (write the force law as kernel(kin, p), docs/tires.md 'Write your own effect')"
    try:
        if callable(getattr(effect, "record", None)):
            record = as_record(effect.record())
        elif callable(getattr(effect, "kernel_params", None)):
            record = as_record(_legacy_record(effect))
        else:
            return "a kernel but no parameter record (derive the class from vehsim.tires.KernelEffect)"
    except (TypeError, ValueError) as exc:
        return f"parameter record: {exc}"
    if not _is_vehsim_law(kernel):
        if not numba_available():
            return "numba is not installed"
        reason = _probe(kernel, record)
        if reason:
            return reason
    return kernel, record


def tire_kernels(tire) -> list:
    """:func:`effect_kernel` of each effect of ``tire``, in order (a ``(kernel, record)`` or a reason
    string each): found once per tire object and passed to :func:`unsupported_effects` and
    :func:`tire_source`, which would otherwise each build every record again."""
    return [effect_kernel(effect) for effect in tire.effects]


def unsupported_effects(tire, kernels=None) -> list[str]:
    """``"name (Class): reason"`` for each effect of ``tire`` that has no kernel (empty: compilable);
    ``kernels``: its :func:`tire_kernels`, if already found."""
    if not isinstance(tire, TireModel):
        return [f"<{type(tire).__name__}, not a TireModel>"]
    found = tire_kernels(tire) if kernels is None else kernels
    return [f"{getattr(effect, 'name', effect)!s} ({type(effect).__name__}): {reason}"
            for effect, reason in zip(tire.effects, found) if isinstance(reason, str)]


class RecordPacker:
    """Lays named parameter records out in one flat float64 buffer for compiled code.

    The compiled function takes that one buffer (one cheap argument to unbox per call) and the
    generated source rebuilds every record from it by name: ``expression(record)`` returns the
    source text ``Rk(P[0], P[1:4098], ...)`` constructing a record of the same type, and
    ``bindings`` the record classes it names. Offsets are generated, never written by hand.
    """

    def __init__(self):
        self.values = []             # float64 arrays, in buffer order
        self.size = 0
        self.bindings = {}
        self._classes = {}
        self._scalars = []           # the scalars since the last array, not yet in values

    def expression(self, record) -> str:
        record = as_record(record)   # every field a float or a C-contiguous float64 array
        cls = type(record)
        if cls not in self._classes:
            self._classes[cls] = f"R{len(self._classes)}_{cls.__name__}"
            self.bindings[self._classes[cls]] = cls
        parts = []
        for value in record:
            start = self.size
            if isinstance(value, np.ndarray):
                self._flush()
                flat = value.ravel()
                self.values.append(flat)
                self.size += flat.size
                parts.append(f"P[{start}:{self.size}]")
            else:
                self._scalars.append(value)
                self.size += 1
                parts.append(f"P[{start}]")
        return f"{self._classes[cls]}({', '.join(parts)})"

    def _flush(self) -> None:
        if self._scalars:
            self.values.append(np.array(self._scalars, np.float64))
            self._scalars = []

    def buffer(self) -> np.ndarray:
        self._flush()
        return np.concatenate(self.values) if self.values else np.zeros(0)


def tire_source(wheel_tires, packer: RecordPacker, name="tire_point", prefix="K", kernels=None):
    """Python source of ``name(wheel, slip_ratio, slip_angle, Fz, vx, P) -> (Fx, Fy, Fx_resistance)``
    for the tires of the wheels, and the kernels it calls as globals ``{name: function}``.

    Identical tire objects share their code; each effect's parameter record is laid out in the
    buffer ``P`` by ``packer`` and rebuilt by name inside the function; the kernels are bound as
    globals ``<prefix>_<tire>_<effect>``. ``kernels``: ``{id(tire): tire_kernels(tire)}`` already
    found (else found here).
    """
    distinct, wheel_of = [], []
    for tire in wheel_tires:
        for k, known in enumerate(distinct):
            if known is tire:
                break
        else:
            distinct.append(tire)
            k = len(distinct) - 1
        wheel_of.append(k)
    lines = [f"def {name}(wheel, slip_ratio, slip_angle, Fz, vx, P):",
             "    kin = point_kinematics(slip_ratio, slip_angle, Fz, vx)",
             "    Fx = 0.0", "    Fy = 0.0", "    Fr = 0.0"]
    bindings = {}
    for k, tire in enumerate(distinct):
        wheels = [i for i, kk in enumerate(wheel_of) if kk == k]
        condition = " or ".join(f"wheel == {i}" for i in wheels)
        lines.append(f"    if {condition}:")
        found = kernels[id(tire)] if kernels is not None and id(tire) in kernels else tire_kernels(tire)
        for j, (effect, (kernel, record)) in enumerate(zip(tire.effects, found)):
            gname = f"{prefix}_{k}_{j}"
            bindings[gname] = kernel
            lines.append(f"        # {getattr(effect, 'name', '?')}: {getattr(kernel, '__qualname__', '?')}")
            lines.append(f"        fx, fy = {gname}(kin, {packer.expression(record)})")
            lines.append("        Fx += fx")
            lines.append("        Fy += fy")
            if is_motion_resistance(effect):
                lines.append("        Fr += fx")
    lines.append("    return Fx, Fy, Fr")
    return "\n".join(lines) + "\n", bindings
