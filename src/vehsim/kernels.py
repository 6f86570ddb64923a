r"""One source for each law: functions that run on numpy arrays and compile unchanged under numba.

A *law* is a plain function of numbers or arrays (a force law, a slip law, a manoeuvre input)
written only with operations that mean the same on a numpy array and on a numba scalar:
arithmetic, comparisons, ``np.sin``/``np.tanh``/``np.hypot``/... (numpy ufuncs, which numba
compiles for scalars), attribute access on a parameter record, and the four shims below. The
numpy path calls a law uncompiled on arrays; the compiled vehicle right-hand side
(:mod:`vehsim.vehicle.compiled`) calls the same function per wheel on scalars.

The shims exist because ``np.where``, ``np.minimum`` and ``np.maximum`` allocate on scalars
inside numba, and an array index needs an integer: each is ``np.where``/``np.minimum``/
``np.maximum``/``astype(intp)`` here, and its numba overload is the scalar branch
(:func:`register_with_numba`, called by the compiler, so importing vehsim never imports numba).
The scalar branches give numpy's result bit for bit, NaN, infinities and the sign of zero
included (``tests/test_kernels.py`` compiles each shim and compares); :func:`to_index` is defined
for finite values >= 0 only, as ``astype(intp)`` is. :data:`SHIMS` lists them.

A law that calls another law (or a shim) is marked with :func:`law`; the compiler registers
every marked function with ``numba.extending.register_jitable`` before compiling, so it stays
an ordinary Python function for numpy. A user's kernel follows the same rule (docs/tires.md,
"Write your own effect").

Parameters travel by name: a law receives a *record* (a ``typing.NamedTuple`` instance, which
numba compiles as a struct), never a vector of slots. :class:`KernelLaw` is the one base that
derives that record from a dataclass's own numeric fields, so a parameter is written once: as a
field. A tire effect (:class:`vehsim.tires.base.KernelEffect`), a manoeuvre input or a road weight
is a dataclass whose behaviour is ``kernel(inputs, self.record())``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import types
import typing

import numpy as np

__all__ = ["law", "where", "minimum", "maximum", "clip", "to_index", "SHIMS", "register_with_numba", "KernelLaw",
           "record_of", "record_type", "as_record"]

_LAWS: list = []
_REGISTERED: set = set()


def law(function):
    """Mark ``function`` as a law that compiled code may call (returned unchanged)."""
    if function not in _LAWS:
        _LAWS.append(function)
    return function


def where(condition, a, b):
    """``np.where(condition, a, b)``; compiled: ``a if condition else b``."""
    return np.where(condition, a, b)


def minimum(a, b):
    """``np.minimum(a, b)``; compiled: the scalar minimum."""
    return np.minimum(a, b)


def maximum(a, b):
    """``np.maximum(a, b)``; compiled: the scalar maximum."""
    return np.maximum(a, b)


@law
def clip(x, low, high):
    """``minimum(maximum(x, low), high)``."""
    return minimum(maximum(x, low), high)


def to_index(u):
    """Truncate non-negative values to array indices: ``u.astype(intp)``; compiled ``int(u)``."""
    return np.asarray(u).astype(np.intp)


#: Every shim: a numpy function here, a scalar branch when compiled.
SHIMS = (where, minimum, maximum, clip, to_index)


def register_with_numba() -> None:
    """Give the shims their scalar numba overloads and make every :func:`law` jitable (idempotent)."""
    from numba.extending import overload, register_jitable  # lazy: numba only when compiling

    if "shims" not in _REGISTERED:
        @overload(where)
        def _where(condition, a, b):
            return lambda condition, a, b: a if condition else b

        # numpy's scalar rule, NaN and the sign of zero included: a NaN in either operand gives NaN,
        # and of two equal operands (0.0 and -0.0) the second is returned
        @overload(minimum)
        def _minimum(a, b):
            return lambda a, b: a if (a < b or a != a) else b

        @overload(maximum)
        def _maximum(a, b):
            return lambda a, b: a if (a > b or a != a) else b

        @overload(to_index)
        def _to_index(u):
            return lambda u: int(u)

        _REGISTERED.add("shims")
    for function in _LAWS:
        if id(function) not in _REGISTERED:
            register_jitable(function)
            _REGISTERED.add(id(function))


# -- parameter records --------------------------------------------------------------------------------
class records:
    """Namespace of the generated record types (so that pickle and numba's cache find them by name)."""


def record_type(owner: str, names: tuple) -> type:
    """The ``typing.NamedTuple`` class with fields ``names`` for records of class ``owner``
    (``module.qualname``), built once per process and named the same in every process."""
    digest = hashlib.sha1(f"{owner}:{','.join(names)}".encode()).hexdigest()[:12]
    short = owner.rpartition(".")[2].replace("<", "_").replace(">", "_")
    key = f"{short}Record_{digest}"
    cls = getattr(records, key, None)
    if cls is None:
        cls = typing.NamedTuple(key, [(n, float) for n in names])
        cls.__module__ = __name__
        cls.__qualname__ = f"records.{key}"
        cls.__doc__ = f"Parameter record of {owner} (generated from its fields)."
        setattr(records, key, cls)
    return cls


def _record_value(value):
    """``value`` as a record field (float or C-contiguous float64 array), or None if not numeric."""
    if isinstance(value, (bool, int, float, np.bool_, np.integer, np.floating)):
        return float(value)
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return np.ascontiguousarray(value, dtype=np.float64)
    return None


def as_record(record):
    """``record`` (a NamedTuple) with every number as float and every array as a float64 array, so
    that the compiled code sees one type per field."""
    if not (isinstance(record, tuple) and hasattr(record, "_fields")):
        raise TypeError(f"kernel parameters must be a typing.NamedTuple, got {type(record).__name__}")
    if all(type(v) is float or (type(v) is np.ndarray and v.dtype == np.float64 and v.ndim >= 1
                                and v.flags.c_contiguous) for v in record):
        return record              # converted already (a record is immutable: the same one serves)
    values = []
    for name, value in zip(record._fields, record):
        converted = _record_value(value)
        if converted is None:
            converted = _record_value(np.asarray(value))
        if converted is None:
            raise TypeError(f"record field {name!r} is {type(value).__name__}, not a number or a float array")
        values.append(converted)
    return type(record)(*values)


def record_of(obj, extra=None):
    """The parameter record of a dataclass instance: its numeric init fields (numbers and numeric
    arrays, in field order, names not starting with ``_``) and then ``extra`` (a mapping: the
    quantities derived from its other fields), as a NamedTuple of :func:`record_type`."""
    values = {}
    for f in dataclasses.fields(obj):
        if f.init and not f.name.startswith("_"):
            value = _record_value(getattr(obj, f.name))
            if value is not None:
                values[f.name] = value
    for name, value in dict(extra or {}).items():
        converted = _record_value(value)
        if converted is None:
            raise TypeError(f"{type(obj).__name__}.derived()[{name!r}] is {type(value).__name__}, "
                            "not a number or a float array")
        values[name] = converted
    cls = type(obj)
    return record_type(f"{cls.__module__}.{cls.__qualname__}", tuple(values))(**values)


class KernelLaw:
    """Base of a dataclass whose behaviour is a kernel of its own fields (the kernel is the definition).

    A subclass is a (frozen) dataclass. Its numeric fields (numbers and float arrays) *are* its
    parameter record, :meth:`record`, built once and cached; the subclass's public methods are one
    line each, ``self.<kernel>(inputs, self.record())``, as scipy's ``OdeSolver.step`` calls
    ``_step_impl``. Quantities computed from non-numeric fields (a penetration table from a snow
    and a geometry) come from the one hook :meth:`derived`. Every class attribute whose name ends
    in ``kernel`` is a law (:func:`law`), made a ``staticmethod`` if given as a plain function.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Spring(KernelLaw):
    ...     stiffness: float = 2.0
    ...     label: str = "spring"
    ...     def kernel(x, p):
    ...         return -p.stiffness * x
    ...     def force(self, x):
    ...         return self.kernel(x, self.record())
    >>> Spring().record()._fields, Spring(3.0).force(1.5)
    (('stiffness',), -4.5)
    """

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for name, value in list(vars(cls).items()):
            if name.endswith("kernel") and not name.startswith("_"):
                if isinstance(value, types.FunctionType):
                    setattr(cls, name, staticmethod(law(value)))
                elif isinstance(value, staticmethod) and isinstance(value.__func__, types.FunctionType):
                    law(value.__func__)

    def derived(self) -> dict:
        """Record fields computed from the non-numeric fields (``{name: number or float array}``).

        The one place for quantities a kernel needs that are not fields themselves; none by default.
        """
        return {}

    def record(self):
        """The kernel's parameters by name: numeric fields, then :meth:`derived` (cached when frozen)."""
        cache = getattr(self, "__dict__", None)
        cached = cache.get("_kernel_record") if cache is not None else None
        if cached is not None:
            return cached
        record = record_of(self, self.derived())
        params = getattr(type(self), "__dataclass_params__", None)
        if cache is not None and params is not None and params.frozen:
            cache["_kernel_record"] = record     # frozen: the fields cannot change under the cache
        return record

    def __getstate__(self):
        # the cached record is rebuilt on demand (its generated type may not exist where unpickled)
        state = dict(getattr(self, "__dict__", {}))
        state.pop("_kernel_record", None)
        return state
