"""Reader for TNO / MSC ADAMS tire property files (``.tir``), the format of Magic Formula data.

A ``.tir`` file is plain text in sections (MF-Tyre/MF-Swift 6.1 user manual; MSC Adams/Tire
"Tire property file"):

.. code-block:: text

    [MDI_HEADER]
    FILE_TYPE                = 'tir'
    ! : COMMENT :             a comment line
    $---------------------------------------------------------------- units
    [UNITS]
    LENGTH                   = 'meter'
    FORCE                    = 'newton'
    [VERTICAL]
    FNOMIN                   = 4000            $ Nominal wheel load
    [SHAPE]
    {radial width}
     1.0    0.0

* ``[NAME]`` opens a section; ``KEY = value`` sets a parameter of the current section.
* ``$`` and ``!`` start a comment, at the start of a line or after a value (outside quotes).
* Values are numbers (``1.5``, ``-2e-3``, Fortran ``1.0D+03``), quoted strings (``'meter'``,
  ``"Left"``) or bare words (``PAC2002``), returned as ``str``.
* A key with nothing after ``=`` (``PRESMIN =``, ``$`` comment allowed), as MF-Tool and other
  fitting tools export the entries they leave unset, is *not set*: :meth:`TirFile.has` is False
  and it gets its default; :attr:`TirFile.empty` lists it with its line, so that a required key
  left empty is reported as such. (In [UNITS] an empty unit is an error: it would silently mean SI.)
* A line ``{col1 col2 ...}`` starts a numeric table in the current section (e.g. ``[SHAPE]``);
  the rows of numbers that follow belong to it.

The ``[UNITS]`` section (LENGTH, FORCE, ANGLE, MASS, TIME; SI when absent) applies to every
parameter of the file, as the MF-Tyre manual specifies. :func:`read_tir` converts the
parameters whose dimension it knows (:data:`KEY_DIMENSIONS`: loads, lengths, speeds, pressures,
stiffnesses, inertias and the angle-valued Magic Formula coefficients) to SI, so that a file
written in mm and kN reads the same as one in m and N. Every other key is returned as written;
the Magic Formula shape, friction and slip-stiffness-per-load coefficients are dimensionless.

Malformed content raises :class:`TirFormatError`, which names the file, the line number and,
where there is one, the key.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from ..units import UNITS, spellings

__all__ = ["TirFormatError", "TirFile", "read_tir", "parse_tir", "UNIT_FACTORS", "KEY_DIMENSIONS"]


class TirFormatError(ValueError):
    """Malformed or incomplete ``.tir`` content; the message names file, line and key."""


_BASE = ("LENGTH", "FORCE", "ANGLE", "MASS", "TIME")

#: SI value of one file unit, per [UNITS] entry (names as MSC Adams and MF-Tool write them,
#: case-insensitive): the lower-case spellings of :mod:`vehsim.units`.
UNIT_FACTORS: Mapping[str, Mapping[str, float]] = MappingProxyType({
    dim: MappingProxyType({spelling.lower(): UNITS[dim.lower()][unit]
                           for spelling, unit in spellings(dim.lower()).items()})
    for dim in _BASE
})


def _dim(L=0, F=0, A=0, M=0, T=0):
    return MappingProxyType({"LENGTH": L, "FORCE": F, "ANGLE": A, "MASS": M, "TIME": T})


_LENGTH, _FORCE, _ANGLE = _dim(L=1), _dim(F=1), _dim(A=1)
_SPEED, _PRESSURE, _STIFFNESS = _dim(L=1, T=-1), _dim(F=1, L=-2), _dim(F=1, L=-1)
_PER_ANGLE, _PER_ANGLE2 = _dim(A=-1), _dim(A=-2)

#: Dimension (exponents of LENGTH, FORCE, ANGLE, MASS, TIME) of the keys :func:`read_tir`
#: converts to SI. The angle-valued Magic Formula coefficients follow from the equations they
#: enter (MF 5.2 / 6.1, Pacejka 2012 Eq. 4.E19-4.E67): shifts of the slip angle (PHY1-2, RHX1,
#: RBY3) are angles, factors on the slip angle or camber (PKY1: K_y = PKY1 F_z0, RBX1, RBY2,
#: RVY4, camber terms) are per angle.
KEY_DIMENSIONS: Mapping[str, Mapping[str, int]] = MappingProxyType({
    # [MODEL]
    "LONGVL": _SPEED, "VXLOW": _SPEED,
    # [DIMENSION]
    "UNLOADED_RADIUS": _LENGTH, "WIDTH": _LENGTH, "RIM_RADIUS": _LENGTH, "RIM_WIDTH": _LENGTH,
    # [OPERATING_CONDITIONS] and pressure range
    "INFLPRES": _PRESSURE, "NOMPRES": _PRESSURE, "PRESMIN": _PRESSURE, "PRESMAX": _PRESSURE,
    # [INERTIA]
    "MASS": _dim(M=1), "BELT_MASS": _dim(M=1),
    "IXX": _dim(M=1, L=2), "IYY": _dim(M=1, L=2), "BELT_IXX": _dim(M=1, L=2), "BELT_IYY": _dim(M=1, L=2),
    "GRAVITY": _dim(L=1, T=-2),
    # [VERTICAL]
    "FNOMIN": _FORCE, "VERTICAL_STIFFNESS": _STIFFNESS, "VERTICAL_DAMPING": _dim(F=1, T=1, L=-1),
    "BOTTOM_OFFST": _LENGTH, "BOTTOM_STIFF": _STIFFNESS,
    # [STRUCTURAL]
    "LONGITUDINAL_STIFFNESS": _STIFFNESS, "LATERAL_STIFFNESS": _STIFFNESS,
    "YAW_STIFFNESS": _dim(F=1, L=1, A=-1),
    # ranges
    "FZMIN": _FORCE, "FZMAX": _FORCE, "ALPMIN": _ANGLE, "ALPMAX": _ANGLE,
    "CAMMIN": _ANGLE, "CAMMAX": _ANGLE,
    # Magic Formula coefficients with an angle dimension
    "PHY1": _ANGLE, "PHY2": _ANGLE, "RHX1": _ANGLE, "RBY3": _ANGLE,
    "PKY1": _PER_ANGLE, "RBX1": _PER_ANGLE, "RBY2": _PER_ANGLE, "RVY4": _PER_ANGLE,
    "PDX3": _PER_ANGLE2, "PDY3": _PER_ANGLE2, "PEY4": _PER_ANGLE, "PEY5": _PER_ANGLE2,
    "PKY3": _PER_ANGLE, "PKY5": _PER_ANGLE2, "PKY6": _PER_ANGLE, "PKY7": _PER_ANGLE,
    "PVY3": _PER_ANGLE, "PVY4": _PER_ANGLE, "RBX3": _dim(A=-3), "RBY4": _dim(A=-2), "RVY3": _PER_ANGLE,
})

_SECTION_RE = re.compile(r"^\[\s*([A-Za-z][A-Za-z0-9_ ]*?)\s*\]$")
_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_WORD_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-/]*$")
_NUMBER_RE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eEdD][+-]?\d+)?$")


@dataclass(frozen=True, eq=False)
class TirFile:
    """Parsed ``.tir`` content, numbers in SI (see :func:`read_tir`).

    Parameters
    ----------
    path : str
        File the content came from (used in error messages).
    sections : mapping
        ``{SECTION: {KEY: value}}``, names upper-case; ``value`` is a float (SI where the key is
        in :data:`KEY_DIMENSIONS`) or a str.
    tables : mapping
        ``{SECTION: (column_names, ndarray of shape (rows, columns))}`` for brace tables.
    units : mapping
        ``{LENGTH|FORCE|ANGLE|MASS|TIME: unit name}`` as written in [UNITS] (SI names if absent).
    lines : mapping
        ``{(SECTION, KEY): line number}`` (1-based) of each parameter.
    empty : mapping
        ``{(SECTION, KEY): line number}`` of the keys written without a value (not set).
    """

    path: str
    sections: Mapping[str, Mapping[str, float | str]]
    tables: Mapping[str, tuple[tuple[str, ...], np.ndarray]] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)
    lines: Mapping[tuple[str, str], int] = field(default_factory=dict)
    empty: Mapping[tuple[str, str], int] = field(default_factory=dict)

    def _where(self, key: str):
        key = key.upper()
        found = [s for s, params in self.sections.items() if key in params and s != "UNITS"]
        if len(found) > 1:
            places = ", ".join(f"[{s}] line {self.lines[(s, key)]}" for s in found)
            raise TirFormatError(f"{self.path}: key {key} is set in several sections ({places}); "
                                 "name the section: tir.get(key, section=...)")
        return found[0] if found else None

    def has(self, key: str, section: str | None = None) -> bool:
        """Whether ``key`` is set (in ``section``, or in any section but [UNITS])."""
        if section is not None:
            return key.upper() in self.sections.get(section.upper(), {})
        return self._where(key) is not None

    def line_of(self, key: str, section: str | None = None) -> int | None:
        """Line number of ``key`` in the file, or None if it is not set."""
        section = section.upper() if section is not None else self._where(key)
        return self.lines.get((section, key.upper())) if section else None

    def get(self, key: str, default=None, section: str | None = None):
        """Value of ``key`` (SI), or ``default`` if it is not set."""
        key = key.upper()
        section = section.upper() if section is not None else self._where(key)
        if section is None:
            return default
        return self.sections.get(section, {}).get(key, default)

    def number(self, key: str, default: float | None = None, section: str | None = None) -> float:
        """Numeric value of ``key``; ``default`` if absent, or an error naming the key if no default.

        Raises
        ------
        TirFormatError
            If the key is missing and has no default, or holds a string.
        """
        value = self.get(key, None, section)
        if value is None:
            if default is None:
                where = f"section [{section.upper()}]" if section else "any section"
                blank = [(s, line) for (s, k), line in self.empty.items()
                         if k == key.upper() and (section is None or s == section.upper())]
                if blank:
                    raise TirFormatError(f"{self.path}, line {blank[0][1]}: required key {key.upper()} in "
                                         f"[{blank[0][0]}] has no value; write its number after the '='")
                raise TirFormatError(f"{self.path}: required key {key.upper()} is missing from {where}")
            return float(default)
        if isinstance(value, str):
            raise TirFormatError(f"{self.path}, line {self.line_of(key, section)}: {key.upper()} must be a "
                                 f"number, got the string {value!r}")
        return value


def _strip_comment(text: str) -> tuple[str, str | None]:
    """Remove a ``$`` or ``!`` comment outside quotes; returns (text, open quote char or None)."""
    quote = None
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch in "$!":
            return text[:i], None
    return text, quote


def _parse_value(raw: str):
    if raw[0] in "'\"":
        if len(raw) < 2 or raw[-1] != raw[0]:
            return None
        return raw[1:-1].strip()
    if _NUMBER_RE.match(raw):
        return float(raw.replace("d", "e").replace("D", "e"))
    if raw.lower() in ("inf", "-inf", "+inf", "nan"):
        return None
    if _WORD_RE.match(raw):
        return raw
    return None


def parse_tir(text: str, path: str = "<string>") -> TirFile:
    """Parse ``.tir`` text (see the module docstring) and convert it to SI.

    Parameters
    ----------
    text : str
        File content.
    path : str
        Name used in error messages.

    Returns
    -------
    TirFile

    Raises
    ------
    TirFormatError
        On a line that is neither a section header, ``KEY = value``, a comment, nor a table row;
        a parameter before the first section; a repeated key in one section; an unknown unit in
        [UNITS] or an empty one; a numeric value that is not finite. A key without a value
        elsewhere is not an error: it is listed in :attr:`TirFile.empty` and counts as not set.
    """
    sections: dict[str, dict[str, float | str]] = {}
    lines: dict[tuple[str, str], int] = {}
    empty: dict[tuple[str, str], int] = {}
    tables: dict[str, tuple[tuple[str, ...], list]] = {}
    section = None
    table_section = None          # section whose brace table is being read

    def fail(lineno, message):
        raise TirFormatError(f"{path}, line {lineno}: {message}")

    for lineno, line in enumerate(text.splitlines(), start=1):
        content, open_quote = _strip_comment(line)
        if open_quote:
            fail(lineno, f"unterminated {open_quote} quote in {line.strip()!r}")
        content = content.strip()
        if not content:
            continue
        if content.startswith("["):
            match = _SECTION_RE.match(content)
            if not match:
                fail(lineno, f"malformed section header {content!r}; expected [SECTION_NAME]")
            section = match.group(1).upper().replace(" ", "_")
            if section in sections:
                fail(lineno, f"section [{section}] appears twice")
            sections[section] = {}
            table_section = None
            continue
        if content.startswith("{"):
            if section is None:
                fail(lineno, "table header before the first [SECTION]")
            if not content.endswith("}"):
                fail(lineno, f"malformed table header {content!r}; expected {{name name ...}}")
            if section in tables:
                fail(lineno, f"section [{section}] has a second table header")
            columns = tuple(content[1:-1].split())
            tables[section] = (columns, [])
            table_section = section
            continue
        if "=" not in content:
            if table_section is not None:
                row = content.replace(",", " ").split()
                try:
                    values = [float(v.replace("d", "e").replace("D", "e")) for v in row]
                except ValueError:
                    fail(lineno, f"table row {content!r} in [{section}] must hold numbers only")
                columns = tables[table_section][0]
                if columns and len(values) != len(columns):
                    fail(lineno, f"table row in [{section}] has {len(values)} values, the header "
                                 f"{{{' '.join(columns)}}} names {len(columns)}")
                if not all(math.isfinite(v) for v in values):
                    fail(lineno, f"table row {content!r} in [{section}] holds a non-finite number")
                tables[table_section][1].append(values)
                continue
            fail(lineno, f"expected 'KEY = value', a [SECTION] header or a comment ($ or !), got {content!r}")
        key, _, raw = content.partition("=")
        key, raw = key.strip().upper(), raw.strip()
        if not _KEY_RE.match(key):
            fail(lineno, f"malformed key {key!r}; keys are names like PCX1 or UNLOADED_RADIUS")
        if section is None:
            fail(lineno, f"key {key} appears before the first [SECTION] header")
        if key in sections[section] or (section, key) in empty:
            first = lines.get((section, key), empty.get((section, key)))
            fail(lineno, f"key {key} is set twice in [{section}] (first on line {first})")
        if not raw:
            if section == "UNITS":
                example = _SI_UNITS.get(key, "meter")
                fail(lineno, f"[UNITS] {key} has no value; write the unit, e.g. {key} = '{example}', "
                             "or delete the line for SI")
            empty[(section, key)] = lineno     # exported but unset: not set (module docstring)
            table_section = None
            continue
        value = _parse_value(raw)
        if value is None:
            fail(lineno, f"key {key}: cannot read the value {raw!r}; expected a finite number, a quoted "
                         "string or a single word")
        if isinstance(value, float) and not math.isfinite(value):
            fail(lineno, f"key {key}: value {raw!r} is not a finite number")
        sections[section][key] = value
        lines[(section, key)] = lineno
        table_section = None       # a parameter ends a table

    units = _read_units(sections.get("UNITS", {}), lines, path)
    factors = {dim: UNIT_FACTORS[dim][units[dim].lower()] for dim in _BASE}
    for name, params in sections.items():
        if name == "UNITS":
            continue
        for key, value in params.items():
            dims = KEY_DIMENSIONS.get(key)
            if dims is None or isinstance(value, str):
                continue
            scale = 1.0
            for dim, exponent in dims.items():
                scale *= factors[dim] ** exponent
            params[key] = value * scale

    frozen_tables = {}
    for name, (columns, rows) in tables.items():
        width = len(columns) if columns else (len(rows[0]) if rows else 0)
        if rows and any(len(r) != width for r in rows):
            raise TirFormatError(f"{path}: table in [{name}] has rows of different lengths")
        frozen_tables[name] = (columns, np.array(rows, dtype=float).reshape(len(rows), width))
    return TirFile(
        path=path,
        sections=MappingProxyType({k: MappingProxyType(v) for k, v in sections.items()}),
        tables=MappingProxyType(frozen_tables),
        units=MappingProxyType(units),
        lines=MappingProxyType(lines),
        empty=MappingProxyType(empty),
    )


_SI_UNITS = {"LENGTH": "meter", "FORCE": "newton", "ANGLE": "radian", "MASS": "kg", "TIME": "second"}


def _read_units(params, lines, path):
    units = dict(_SI_UNITS)
    for key, value in params.items():
        where = f"{path}, line {lines[('UNITS', key)]}"
        if key not in UNIT_FACTORS:
            raise TirFormatError(f"{where}: unknown [UNITS] entry {key}; expected one of {', '.join(_BASE)}")
        if not isinstance(value, str) or value.lower() not in UNIT_FACTORS[key]:
            known = ", ".join(sorted(UNIT_FACTORS[key]))
            raise TirFormatError(f"{where}: unknown {key} unit {value!r}; vehsim reads {known}")
        units[key] = value
    return units


def read_tir(path: str | os.PathLike) -> TirFile:
    """Read a ``.tir`` tire property file and convert its parameters to SI.

    Parameters
    ----------
    path : str or path-like
        The file, e.g. ``vehsim/data/example_205_60R16_snow.tir``.

    Returns
    -------
    TirFile
        Sections, tables and units; see :func:`parse_tir`.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    TirFormatError
        On malformed content, naming the file and the line.

    Examples
    --------
    >>> from importlib.resources import files
    >>> tir = read_tir(files("vehsim") / "data" / "example_205_60R16_snow.tir")
    >>> tir.number("FNOMIN")
    4000.0
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as handle:
            data = handle.read()
    except FileNotFoundError:
        raise FileNotFoundError(f"tire property file not found: {path}") from None
    if b"\0" in data:
        raise TirFormatError(f"{path}: not a text file (it contains NUL bytes)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")   # older files carry e.g. a latin-1 degree sign in comments
    return parse_tir(text, path)
