"""Declarative sweep specifications: a TOML file -> a validated list of cases.

A spec names the *kind* of case (``tire``: force-slip characteristics of one tire model;
``maneuver``: one vehicle simulation), the fixed parameters (``[base]``), a grid whose Cartesian
product is swept (``[grid]``) and/or an explicit list of cases (``[[cases]]``). Parameters are
dotted names such as ``snow.type``, ``geometry.void_ratio``, ``vehicle.mass_kg`` or
``maneuver.speed_kmh`` (see :func:`parameter_names` and ``docs/sweeps.md``)::

    [sweep]
    name = "void-ratio"
    kind = "tire"

    [base]
    "tire.model" = "multi"
    "operating.Fz_N" = 4000.0

    [grid]
    "snow.type" = ["D0", "D3", "D7"]
    "geometry.void_ratio" = {start = 0.1, stop = 0.4, num = 4}

Cases are the grid's product for every ``[[cases]]`` entry (one empty entry if there is no list),
each merged onto ``[base]``. Their number is a product (:func:`count_cases`), known before any case
is built and refused above ``max_cases``. Every key and value is checked when the spec is loaded,
with the nearest valid name suggested for a misspelt one; :func:`check_cases` then builds each
distinct tire, vehicle and manoeuvre once (a product over only the keys each depends on, not
over the whole grid) so that bad values fail before any case runs.
"""

from __future__ import annotations

import dataclasses
import difflib
import inspect
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..snow import SNOW_TYPES
from ..tires import MODELS, TIRE_TYPES, TireGeometry
from .case import Case, SpecError
from .cases import build_maneuver, build_tire, maneuver_metric_names, prepare_case, tire_metric_names

__all__ = [
    "KINDS",
    "Case",
    "SweepSpec",
    "SpecError",
    "load_spec",
    "parse_spec",
    "parameter_names",
    "check_cases",
    "count_cases",
    "DEFAULT_MAX_CASES",
]

#: Most cases a sweep may have unless told otherwise (``vehsim sweep --max-cases``): the count is
#: an arithmetic product known before any case is built, so a 10^10-case grid is refused at once.
DEFAULT_MAX_CASES = 10**6

#: Kinds of case a sweep can run (see :mod:`vehsim.sweep.cases`).
KINDS = ("tire", "maneuver")

_SECTIONS = {"sweep", "base", "grid", "cases", "output", "summary"}
_SWEEP_KEYS = {"name", "kind", "description"}
_OUTPUT_KEYS = {"series"}
_SUMMARY_KEYS = {"x", "group", "metrics"}
_RANGE_KEYS = {"start", "stop", "num", "spacing"}


@dataclass(frozen=True)
class Parameter:
    """One sweepable parameter.

    Parameters
    ----------
    key : str
        Dotted name, e.g. ``"snow.depth_m"``.
    kind : type
        ``float``, ``int``, ``str`` or ``bool`` (ints are accepted for floats).
    kinds : tuple of str
        Case kinds it applies to.
    doc : str
        One line for error messages and the docs.
    choices : tuple or None
        Allowed values of a ``str`` parameter.
    """

    key: str
    kind: type
    kinds: tuple[str, ...]
    doc: str
    choices: tuple | None = None


def _static_parameters() -> dict[str, Parameter]:
    both = KINDS
    params = [
        Parameter("tire.model", str, both, "tire model (make_tire name)", tuple(MODELS)),
        Parameter("tire.type", str, both, "parameter set of Tables 5.1/5.2", tuple(TIRE_TYPES)),
        Parameter("tire.tir_file", str, both, "Magic Formula .tir file (tire.model = magic_formula)"),
        Parameter("snow.type", str, both, "snow type of Table 2.1", tuple(SNOW_TYPES)),
        Parameter("snow.depth_m", float, both, "snow layer depth [m]"),
        Parameter("operating.Fz_N", float, ("tire",), "vertical load [N]"),
        Parameter("operating.vx_mps", float, ("tire",), "wheel-centre speed [m/s]"),
        Parameter("operating.slip_angle_deg", float, ("tire",), "slip angle of the longitudinal sweeps [deg]"),
        Parameter("operating.slip_ratio", float, ("tire",), "slip ratio of the lateral sweep [-]"),
        Parameter("operating.max_slip_angle_deg", float, ("tire",), "end of the lateral sweep [deg]"),
        Parameter("operating.points", int, ("tire",), "samples per force-slip curve"),
        Parameter("maneuver.name", str, ("maneuver",), "manoeuvre (vehsim.maneuvers.MANEUVERS name)"),
        Parameter("road.type", str, ("maneuver",), "road: uniform snow, or thesis_braking (the front axle "
                  "compacts the snow, the rear wheels run in the ruts without snow braking, Sec. 6.5)",
                  ("uniform", "thesis_braking")),
        Parameter("solver.method", str, ("maneuver",), "solve_ivp method, e.g. RK45, LSODA, Radau",
                  ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")),
        Parameter("solver.rtol", float, ("maneuver",), "solve_ivp relative tolerance"),
        Parameter("solver.atol", float, ("maneuver",), "solve_ivp absolute tolerance"),
    ]
    for f in dataclasses.fields(TireGeometry):
        params.append(Parameter(f"geometry.{f.name}", float, both, f"TireGeometry.{f.name}"))
    return {p.key: p for p in params}


STATIC_PARAMETERS = _static_parameters()


def _annotation_kind(annotation, default) -> type | None:
    """float/int/str/bool from a dataclass annotation or default value; None if unknown."""
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", str(annotation))
    for name, kind in (("bool", bool), ("float", float), ("int", int), ("str", str)):
        if text == name or text.startswith(name + " |") or text.startswith(name + "|"):
            return kind
    if isinstance(default, bool):
        return bool
    if isinstance(default, (int, float, str)) and not isinstance(default, bool):
        return float if isinstance(default, (int, float)) else str
    return None


def _vehicle_parameters() -> dict[str, Parameter]:
    try:
        from ..vehicle import VehicleParams  # lazy: tire sweeps do not load the vehicle simulator
    except ImportError:  # pragma: no cover - the vehicle module ships with vehsim
        return {}
    out = {}
    for f in dataclasses.fields(VehicleParams):
        if not f.init:
            continue
        default = f.default if f.default is not dataclasses.MISSING else None
        kind = _annotation_kind(f.type, default)
        if kind is None:
            continue  # nested or array-valued fields are not sweepable scalars
        out[f"vehicle.{f.name}"] = Parameter(f"vehicle.{f.name}", kind, ("maneuver",), f"VehicleParams.{f.name}")
    return out


def _maneuver_parameters(name: str) -> dict[str, Parameter] | None:
    """Parameters of one manoeuvre from its dataclass fields or signature; None if unknowable."""
    try:
        from ..maneuvers import MANEUVERS  # lazy: tire sweeps do not load the vehicle simulator
    except ImportError:  # pragma: no cover
        return None
    builder = MANEUVERS.get(name)
    if builder is None:
        return None
    out = {}
    if dataclasses.is_dataclass(builder):
        items = [(f.name, f.type, f.default if f.default is not dataclasses.MISSING else None)
                 for f in dataclasses.fields(builder) if f.init]
    else:
        try:
            signature = inspect.signature(builder)
        except (TypeError, ValueError):
            return None
        if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in signature.parameters.values()):
            return None
        items = [(p.name, p.annotation, None if p.default is inspect.Parameter.empty else p.default)
                 for p in signature.parameters.values()
                 if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)]
    if any(p == "initial_speed_mps" for p, _, _ in items):
        items.append(("speed_kmh", "float", None))   # make_maneuver converts it
    for pname, annotation, default in items:
        if pname == "name" or pname.startswith("_"):
            continue
        kind = _annotation_kind(annotation, default)
        out[f"maneuver.{pname}"] = Parameter(f"maneuver.{pname}", kind or object, ("maneuver",),
                                             f"{name} parameter {pname}")
    return out


def _maneuver_names() -> tuple[str, ...]:
    try:
        from ..maneuvers import MANEUVERS  # lazy: tire sweeps do not load the vehicle simulator
    except ImportError:  # pragma: no cover
        return ()
    return tuple(MANEUVERS)


def parameter_names(kind: str) -> list[str]:
    """Every parameter name a sweep of ``kind`` accepts (manoeuvre parameters as ``maneuver.*``)."""
    names = [k for k, p in STATIC_PARAMETERS.items() if kind in p.kinds]
    if kind == "maneuver":
        names += list(_vehicle_parameters())
    return sorted(names) + ["effect.<effect>.<parameter>"] + (["maneuver.<parameter>"] if kind == "maneuver" else [])


def _suggest(word: str, candidates) -> str:
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.5)
    return f"; did you mean {close[0]!r}?" if close else ""


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep.

    Parameters
    ----------
    name, kind, description : str
    base : mapping
        Fixed parameters.
    grid : mapping
        Parameter -> tuple of values (Cartesian product, in file order, last key fastest).
    explicit : tuple of mapping
        The ``[[cases]]`` entries.
    series : tuple of str
        Time series recorded per ``maneuver`` case.
    summary : mapping
        ``x``, ``group``, ``metrics`` for :mod:`vehsim.sweep.summary`.
    source : str
        TOML text the spec came from (stored in the results file).
    """

    name: str
    kind: str
    base: Mapping[str, Any]
    grid: Mapping[str, tuple]
    explicit: tuple = ()
    series: tuple[str, ...] = ()
    summary: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    source: str = ""

    @property
    def n_cases(self) -> int:
        """Number of cases, the product of the grid's lengths and the ``[[cases]]`` entries (none built)."""
        return count_cases({k: len(v) for k, v in self.grid.items()}, len(self.explicit))

    def iter_cases(self):
        """The cases one at a time, in order (:attr:`cases` without holding them all)."""
        keys = list(self.grid)
        index = 0
        for entry in (self.explicit or ({},)):
            for values in itertools.product(*(self.grid[k] for k in keys)):
                yield Case(index, self.kind, {**self.base, **entry, **dict(zip(keys, values))}, self.series)
                index += 1

    def case_at(self, index: int) -> Case:
        """Case number ``index`` (0-based), built alone: the grid index in mixed radix, last key fastest."""
        if not 0 <= index < self.n_cases:
            raise IndexError(f"case index {index} outside 0..{self.n_cases - 1}")
        keys = list(self.grid)
        per_entry = count_cases({k: len(v) for k, v in self.grid.items()}, 0)
        entry, rest = divmod(index, per_entry)
        values = {}
        for k in reversed(keys):
            rest, position = divmod(rest, len(self.grid[k]))
            values[k] = self.grid[k][position]
        params = {**self.base, **(self.explicit[entry] if self.explicit else {}), **{k: values[k] for k in keys}}
        return Case(index, self.kind, params, self.series)

    @property
    def cases(self) -> list[Case]:
        """All cases, in order: for each explicit entry, the grid product (last key fastest)."""
        return list(self.iter_cases())

    @property
    def varied(self) -> list[str]:
        """Parameters that take more than one value across the cases, in spec order (no case built)."""
        names = list(self.grid) + [k for e in self.explicit for k in e]
        entries = [{**self.base, **e} for e in (self.explicit or ({},))]
        seen = []
        for k in names:
            if k in seen:
                continue
            if k in self.grid:
                many = len(self.grid[k]) > 1
            else:
                many = len({json.dumps(e.get(k)) for e in entries}) > 1
            if many:
                seen.append(k)
        return seen

    def distinct_cases(self, prefixes: tuple[str, ...]):
        """The first case of each distinct combination of the parameters starting with ``prefixes``.

        A product over the grid keys with those prefixes only (for each ``[[cases]]`` entry), so a
        sweep of 10^5 speeds over one tire yields one case for ``("tire.", "snow.", ...)``.
        """
        keys = list(self.grid)
        lengths = [len(self.grid[k]) for k in keys]
        strides = [math.prod(lengths[i + 1:]) for i in range(len(keys))]
        per_entry = math.prod(lengths)
        relevant = [i for i, k in enumerate(keys) if k.startswith(prefixes)]
        seen = set()
        for e, entry in enumerate(self.explicit or ({},)):
            fixed = {k: v for k, v in {**self.base, **entry}.items() if k.startswith(prefixes)}
            for positions in itertools.product(*(range(lengths[i]) for i in relevant)):
                sub = {**fixed, **{keys[i]: self.grid[keys[i]][p] for i, p in zip(relevant, positions)}}
                key = json.dumps(sub, sort_keys=True, default=str)
                if key in seen:
                    continue
                seen.add(key)
                yield self.case_at(e * per_entry + sum(strides[i] * p for i, p in zip(relevant, positions)))


def count_cases(grid_lengths: Mapping[str, int], n_explicit: int) -> int:
    """Cases of a sweep: the product of the grid's value counts, times the ``[[cases]]`` entries (or 1)."""
    return math.prod(grid_lengths.values()) * max(n_explicit, 1)


def _grid_length(value) -> int | None:
    """Values a raw ``[grid]`` entry holds, without expanding it (a list's length, a range's ``num``)."""
    if isinstance(value, list):
        return len(value)
    if isinstance(value, dict) and isinstance(value.get("num"), int) and not isinstance(value.get("num"), bool):
        return value["num"]
    return None


# -- parsing -----------------------------------------------------------------------------------
def _flatten(table: Mapping, where: str, prefix: str = "", allow_ranges: bool = False) -> dict[str, Any]:
    """Nested TOML tables -> dotted keys; ``{start, stop, num}`` tables kept as ranges."""
    out = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and not (allow_ranges and set(v) and set(v) <= _RANGE_KEYS):
            if not v:
                raise SpecError(f"{where}: {key!r} is an empty table")
            out.update(_flatten(v, where, key + ".", allow_ranges))
        else:
            if key in out:
                raise SpecError(f"{where}: {key!r} is given twice")
            out[key] = v
    return out


def _expand_range(value: Mapping, where: str) -> list[float]:
    missing = {"start", "stop", "num"} - set(value)
    if missing:
        raise SpecError(f"{where}: a range needs start, stop and num; missing {sorted(missing)}")
    start, stop, num = value["start"], value["stop"], value["num"]
    for name, v in (("start", start), ("stop", stop)):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise SpecError(f"{where}: range {name} must be a number, got {v!r}")
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        raise SpecError(f"{where}: range num must be an integer >= 1, got {num!r}")
    spacing = value.get("spacing", "linear")
    if spacing == "linear":
        values = np.linspace(start, stop, num)
    elif spacing == "log":
        if not (start > 0 and stop > 0):
            raise SpecError(f"{where}: a log range needs start and stop > 0, got {start!r}, {stop!r}")
        values = np.geomspace(start, stop, num)
    else:
        raise SpecError(f"{where}: range spacing must be 'linear' or 'log', got {spacing!r}")
    return [float(np.round(v, 12)) for v in values]


class _Registry:
    """Resolves and type-checks parameter names for one kind of sweep."""

    def __init__(self, kind: str):
        self.kind = kind
        self.static = STATIC_PARAMETERS
        self._vehicle = None
        self._maneuvers: dict[str, dict | None] = {}

    @property
    def vehicle(self):
        if self._vehicle is None:
            self._vehicle = _vehicle_parameters()
        return self._vehicle

    def known(self) -> list[str]:
        names = [k for k, p in self.static.items() if self.kind in p.kinds]
        if self.kind == "maneuver":
            names += list(self.vehicle)
        return names

    def lookup(self, key: str, where: str, maneuver_names=()) -> Parameter:
        if key.startswith("effect."):
            parts = key.split(".")
            if len(parts) != 3 or not all(parts):
                raise SpecError(f"{where}: {key!r} must read effect.<effect>.<parameter>, e.g. "
                                "'effect.snow_braking.scale'")
            return Parameter(key, float, KINDS, "tire effect parameter (TireModel.with_parameters)")
        p = self.static.get(key) or (self.vehicle.get(key) if self.kind == "maneuver" else None)
        if p is None and key.startswith("maneuver.") and self.kind == "maneuver":
            known_any = False
            for mname in maneuver_names:
                params = self._maneuver(mname)
                if params is None:
                    known_any = True  # accepts **kwargs: checked when the manoeuvre is built
                elif key in params:
                    return params[key]
            if known_any or not maneuver_names:
                return Parameter(key, object, ("maneuver",), "manoeuvre parameter")
            names = sorted({k for m in maneuver_names for k in (self._maneuver(m) or {})})
            raise SpecError(f"{where}: manoeuvre(s) {', '.join(maneuver_names)} have no parameter "
                            f"{key.partition('.')[2]!r}{_suggest(key, names)} (they take: "
                            f"{', '.join(n.partition('.')[2] for n in names) or 'none'})")
        if p is None:
            other = [k for k, q in self.static.items() if self.kind not in q.kinds and k == key]
            if other:
                raise SpecError(f"{where}: {key!r} applies to kind {self.static[key].kinds[0]!r} sweeps, "
                                f"not {self.kind!r}")
            if key.startswith("vehicle.") and self.kind == "tire":
                raise SpecError(f"{where}: {key!r} applies to kind 'maneuver' sweeps, not 'tire'")
            raise SpecError(f"{where}: unknown parameter {key!r}{_suggest(key, self.known())}; "
                            f"valid names: {', '.join(sorted(self.known()))}, effect.<effect>.<parameter>"
                            + (", maneuver.<parameter>" if self.kind == "maneuver" else ""))
        if self.kind not in p.kinds:
            raise SpecError(f"{where}: {key!r} applies to kind {p.kinds[0]!r} sweeps, not {self.kind!r}")
        return p

    def _maneuver(self, name):
        if name not in self._maneuvers:
            self._maneuvers[name] = _maneuver_parameters(name)
        return self._maneuvers[name]


def _check_value(p: Parameter, value, where: str):
    """Type (and choice) check of one value; returns it normalised (int -> float for floats)."""
    if p.kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SpecError(f"{where}: {p.key} ({p.doc}) must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise SpecError(f"{where}: {p.key} must be finite, got {value!r}")
        return value
    if p.kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SpecError(f"{where}: {p.key} ({p.doc}) must be an integer, got {value!r}")
        return value
    if p.kind is bool:
        if not isinstance(value, bool):
            raise SpecError(f"{where}: {p.key} ({p.doc}) must be true or false, got {value!r}")
        return value
    if p.kind is str:
        if not isinstance(value, str):
            raise SpecError(f"{where}: {p.key} ({p.doc}) must be a string, got {value!r}")
        if p.choices is not None and value not in p.choices:
            raise SpecError(f"{where}: {p.key} = {value!r} is not one of {', '.join(p.choices)}"
                            f"{_suggest(value, p.choices)}")
        return value
    if isinstance(value, (dict, list)):
        raise SpecError(f"{where}: {p.key} must be a single value (number, string or boolean), got {value!r}")
    return value


def parse_spec(text: str, source_name: str = "<spec>", check: bool = True,
               max_cases: int | None = DEFAULT_MAX_CASES) -> SweepSpec:
    """Parse and validate the TOML text of a sweep.

    Parameters
    ----------
    text : str
        TOML document (see module docstring).
    source_name : str
        Name used in error messages, e.g. the file name.
    check : bool
        Also build every distinct tire, vehicle and manoeuvre (:func:`check_cases`).
    max_cases : int or None
        Refuse a sweep of more cases (counted before any is built); ``None``: no limit.

    Returns
    -------
    SweepSpec

    Raises
    ------
    SpecError
        Naming the section and key at fault, with a suggestion for misspelt names.
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{source_name}: not valid TOML: {exc}") from None
    unknown = set(doc) - _SECTIONS
    for key in sorted(unknown):
        raise SpecError(f"{source_name}: unknown section [{key}]{_suggest(key, _SECTIONS)}; "
                        f"sections are {', '.join(sorted(_SECTIONS))}")
    sweep = doc.get("sweep", {})
    if not isinstance(sweep, dict):
        raise SpecError(f"{source_name}: [sweep] must be a table")
    for key in sweep:
        if key not in _SWEEP_KEYS:
            raise SpecError(f"{source_name}: [sweep] has unknown key {key!r}{_suggest(key, _SWEEP_KEYS)}; "
                            f"it takes {', '.join(sorted(_SWEEP_KEYS))}")
    kind = sweep.get("kind")
    if kind not in KINDS:
        raise SpecError(f"{source_name}: [sweep] kind must be one of {', '.join(map(repr, KINDS))}, got {kind!r}"
                        + (_suggest(kind, KINDS) if isinstance(kind, str) else ""))
    name = sweep.get("name", Path(source_name).stem)
    if not isinstance(name, str) or not name:
        raise SpecError(f"{source_name}: [sweep] name must be a non-empty string, got {name!r}")
    description = sweep.get("description", "")
    registry = _Registry(kind)

    for section in ("base", "grid", "output", "summary"):
        if section in doc and not isinstance(doc[section], dict):
            raise SpecError(f"{source_name}: [{section}] must be a table")
    base_raw = _flatten(doc.get("base", {}), f"{source_name} [base]")
    grid_raw = _flatten(doc.get("grid", {}), f"{source_name} [grid]", allow_ranges=True)
    explicit_raw = doc.get("cases", [])
    if not isinstance(explicit_raw, list) or not all(isinstance(e, dict) for e in explicit_raw):
        raise SpecError(f"{source_name}: cases must be an array of tables, written [[cases]]")
    explicit_raw = [_flatten(e, f"{source_name} [[cases]] #{i + 1}") for i, e in enumerate(explicit_raw)]
    if not grid_raw and not explicit_raw:
        raise SpecError(f"{source_name}: the sweep has no cases; add a [grid] of value lists or [[cases]] entries")
    lengths = {k: n for k, n in ((k, _grid_length(v)) for k, v in grid_raw.items()) if n is not None and n >= 1}
    if max_cases is not None:       # before any range is expanded or case built (bad entries fail below)
        n_cases = count_cases(lengths, len(explicit_raw))
        if n_cases > max_cases:
            factors = [f"{n} {k}" for k, n in lengths.items()] + ([f"{len(explicit_raw)} [[cases]]"]
                                                                   if explicit_raw else [])
            raise SpecError(f"{source_name}: the sweep has {n_cases:,} cases ({' x '.join(factors)}), more than "
                            f"the limit of {max_cases:,}; shorten the grid, or raise the limit with --max-cases "
                            f"(parse_spec/load_spec max_cases=)")

    # manoeuvre names in play (needed to resolve maneuver.* keys)
    maneuver_names = []
    if kind == "maneuver":
        p_name = STATIC_PARAMETERS["maneuver.name"]
        known = _maneuver_names()
        p_name = dataclasses.replace(p_name, choices=known or None)
        candidates = []
        if "maneuver.name" in base_raw:
            candidates.append((f"{source_name} [base]", base_raw["maneuver.name"]))
        if "maneuver.name" in grid_raw:
            raw = grid_raw["maneuver.name"]
            candidates += [(f"{source_name} [grid]", v) for v in (raw if isinstance(raw, list) else [raw])]
        candidates += [(f"{source_name} [[cases]] #{i + 1}", e["maneuver.name"])
                       for i, e in enumerate(explicit_raw) if "maneuver.name" in e]
        for where, v in candidates:
            maneuver_names.append(_check_value(p_name, v, where))
        if not maneuver_names:
            raise SpecError(f"{source_name}: a maneuver sweep needs 'maneuver.name' in [base], [grid] or every "
                            f"[[cases]] entry" + (f" (one of {', '.join(known)})" if known else ""))
        if "maneuver.name" not in base_raw and "maneuver.name" not in grid_raw:
            for i, e in enumerate(explicit_raw):
                if "maneuver.name" not in e:
                    raise SpecError(f"{source_name} [[cases]] #{i + 1}: needs 'maneuver.name' (no default in [base])")
        maneuver_names = list(dict.fromkeys(maneuver_names))

    def checked(key, value, where):
        p = registry.lookup(key, where, maneuver_names)
        if key == "maneuver.name":
            p = dataclasses.replace(p, choices=_maneuver_names() or None)
        return _check_value(p, value, where)

    base = {k: checked(k, v, f"{source_name} [base]") for k, v in base_raw.items()}
    grid = {}
    for k, v in grid_raw.items():
        where = f"{source_name} [grid] {k!r}"
        if isinstance(v, dict):
            v = _expand_range(v, where)
        if not isinstance(v, list):
            raise SpecError(f"{where}: grid values must be a list (or {{start, stop, num}}); "
                            f"put a fixed value in [base] instead, got {v!r}")
        if not v:
            raise SpecError(f"{where}: the grid list is empty; give at least one value")
        values = [checked(k, x, where) for x in v]
        counts = {}
        for x in values:
            counts[json.dumps(x)] = counts.get(json.dumps(x), 0) + 1
        repeated = sorted(text for text, n in counts.items() if n > 1)
        if repeated:
            raise SpecError(f"{where}: repeated value(s) {', '.join(repeated)} would run the same case twice")
        if k in base:
            raise SpecError(f"{where}: {k!r} is both in [base] and [grid]; keep one")
        grid[k] = tuple(values)
    explicit = []
    for i, e in enumerate(explicit_raw):
        where = f"{source_name} [[cases]] #{i + 1}"
        entry = {k: checked(k, v, where) for k, v in e.items()}
        both = sorted(set(entry) & set(grid))
        if both:
            raise SpecError(f"{where}: {', '.join(both)} also swept in [grid]; a case cannot set a grid parameter")
        explicit.append(entry)

    output = doc.get("output", {})
    for key in output:
        if key not in _OUTPUT_KEYS:
            raise SpecError(f"{source_name}: [output] has unknown key {key!r}{_suggest(key, _OUTPUT_KEYS)}")
    series = output.get("series", [])
    if not isinstance(series, list) or not all(isinstance(s, str) for s in series):
        raise SpecError(f"{source_name}: [output] series must be a list of state names, got {series!r}")
    if series and kind != "maneuver":
        raise SpecError(f"{source_name}: [output] series applies to kind 'maneuver' sweeps only")
    known_series = _series_names()
    if series and known_series:     # a manoeuvre's own controller states (e.g. slip_integral_FL)
        draft = SweepSpec(name=name, kind=kind, base=base, grid=grid, explicit=tuple(explicit))
        for case in draft.distinct_cases(("maneuver.name",)):
            try:
                states = build_maneuver(dict(case.params)).controller_states
            except Exception:  # noqa: BLE001 - a manoeuvre that cannot be built is reported by check_cases
                continue
            known_series += [state for state in states if state not in known_series]
    for signal_name in series:
        if known_series and signal_name not in known_series:
            raise SpecError(f"{source_name}: [output] series {signal_name!r} is not a recorded signal"
                            f"{_suggest(signal_name, known_series)}; choose from {', '.join(known_series)}")
    if len(set(series)) != len(series):
        raise SpecError(f"{source_name}: [output] series lists a name twice: {series!r}")
    summary = doc.get("summary", {})
    for key in summary:
        if key not in _SUMMARY_KEYS:
            raise SpecError(f"{source_name}: [summary] has unknown key {key!r}{_suggest(key, _SUMMARY_KEYS)}")
    for key in ("x", "group"):
        if key in summary and not isinstance(summary[key], str):
            raise SpecError(f"{source_name}: [summary] {key} must be a parameter name, got {summary[key]!r}")
    if "metrics" in summary and not (isinstance(summary["metrics"], list)
                                     and all(isinstance(m, str) for m in summary["metrics"])):
        raise SpecError(f"{source_name}: [summary] metrics must be a list of metric names")

    spec = SweepSpec(name=name, kind=kind, base=base, grid=grid, explicit=tuple(explicit),
                     series=tuple(series), summary=dict(summary), description=description, source=text)
    # grid values are distinct and [[cases]] entries set no grid key, so two cases are equal only
    # when two entries merged onto [base] are: compare those, not the whole product
    per_entry = count_cases({k: len(v) for k, v in grid.items()}, 0)
    keys = {}
    for i in range(len(explicit)):
        case = spec.case_at(i * per_entry)
        identity = Case(0, kind, {**base, **explicit[i]}).key
        if identity in keys:
            raise SpecError(f"{source_name}: cases {keys[identity] + 1} and {case.index + 1} have the same "
                            f"parameters {case.params_json()}; remove the duplicate")
        keys[identity] = case.index
    varied_names = set(grid) | {k for e in explicit for k in e}
    for key in ("x", "group"):
        if key in summary and summary[key] not in varied_names:
            raise SpecError(f"{source_name}: [summary] {key} = {summary[key]!r} is not a swept parameter"
                            f"{_suggest(summary[key], varied_names)}; swept: {', '.join(sorted(varied_names))}")
    if check:
        check_cases(spec, source_name)
        _check_summary_metrics(spec, source_name, maneuver_names)
    return spec


def _check_summary_metrics(spec: SweepSpec, source_name: str, maneuver_names) -> None:
    """``[summary] metrics`` against what the cases record: every tire's metrics (built once per
    distinct tire), every built-in manoeuvre's declared ``metric_names``; a manoeuvre that declares
    none (a user's own) leaves its metrics to be found in its results."""
    wanted = spec.summary.get("metrics") or []
    if not wanted:
        return
    known: list[str] = []
    if spec.kind == "tire":
        for case in spec.distinct_cases(("tire.", "snow.", "geometry.", "effect.")):
            known += tire_metric_names(build_tire(case.params))
    else:
        for name in maneuver_names:
            names = maneuver_metric_names(name)
            if names is None:
                return
            known += names
    known = list(dict.fromkeys(known))
    for metric in wanted:
        if metric not in known:
            raise SpecError(f"{source_name}: [summary] metrics {metric!r} is not a metric of these cases"
                            f"{_suggest(metric, known)}; they record {', '.join(known)}")


def _series_names() -> list[str]:
    """Names ``[output] series`` accepts: the vehicle's states, derived signals and per-wheel quantities."""
    try:
        # lazy: tire sweeps do not load the vehicle simulator
        from ..vehicle import SIGNAL_UNITS, STATE_UNITS, WHEEL_QUANTITIES
    except ImportError:  # pragma: no cover - ships with vehsim
        return []
    return list(dict.fromkeys([*STATE_UNITS, *SIGNAL_UNITS, *WHEEL_QUANTITIES]))


def load_spec(path, check: bool = True, max_cases: int | None = DEFAULT_MAX_CASES) -> SweepSpec:
    """Read and validate a sweep spec file (see :func:`parse_spec`); UTF-8, with or without a BOM."""
    path = Path(path)
    if path.is_dir():
        raise SpecError(f"sweep spec {str(path)!r} is a folder; give the spec's TOML file, e.g. "
                        f"{str(path / 'sweep.toml')!r}")
    if not path.is_file():
        raise FileNotFoundError(f"sweep spec {str(path)!r} not found")
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")      # a BOM (Windows editors) is not TOML's; drop it
    except UnicodeDecodeError as exc:
        raise SpecError(f"{path}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); save the spec "
                        "as UTF-8 (TOML files are UTF-8)") from None
    return parse_spec(text, path.name, check=check, max_cases=max_cases)


def check_cases(spec: SweepSpec, source_name: str = "<spec>") -> None:
    """Build every distinct tire, vehicle and manoeuvre of the sweep once, without running.

    Raises
    ------
    SpecError
        Naming the first case whose parameters the models reject, and why.
    """

    seen: dict[str, str | None] = {}
    groups = [("tire.", "snow.", "geometry.", "effect.")]
    groups += [("operating.",)] if spec.kind == "tire" else [("vehicle.",), ("maneuver.",)]
    firsts = {case.index: case for prefixes in groups for case in spec.distinct_cases(prefixes)}
    for case in (firsts[i] for i in sorted(firsts)):
        try:
            prepare_case(case, seen)
        except SpecError:
            raise
        except (ValueError, TypeError, KeyError) as exc:
            message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            raise SpecError(f"{source_name}: case {case.index + 1} ({case.params_json()}): {message}") from None
