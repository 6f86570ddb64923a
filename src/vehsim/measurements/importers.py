"""Readers for rig-file layouts vehsim did not write, and their conversion to the vehsim format.

Layouts (``[profile] layout`` of :mod:`vehsim.measurements.profiles`):

* ``ttc``: delimited text (tab by default), line 1 a title, line 2 the channel names, line 3 the
  units, then data (Tire Test Consortium / Calspan TIRF style).
* ``tydex``: TYDEX 1.3 ``.tdx``: ``**MEASURCHANNELS`` lines ``NAME description UNIT FACTOR``
  (physical value = stored value * FACTOR), ``**MEASURDATA`` rows of numbers, ``**CONSTANTS``
  lines ``NAME description UNIT VALUE`` (usable as channels that hold one value), ``**END``.
* ``csv``: a header line of channel names, then data; units from the profile only.
* ``mat`` and ``hdf5``: MATLAB ``.mat`` files (4 to 7.3) and HDF5 files, one variable or dataset
  per channel (:mod:`vehsim.measurements.containers`). A MAT or HDF5 file is recognised by its
  content whatever the layout, so the ``ttc`` profile reads the TTC's ``.mat`` files too.

:func:`import_rig_file` maps the profile's channels onto vehsim's columns (and its
``[conditions]`` and ``[responses]`` onto extra columns), converts units, signs and the slip
definition, drops standstill rows, splits the rows into sweeps by what sweeps
(:mod:`vehsim.measurements.segmentation`: each sweep's test, ``longitudinal``, ``lateral`` or
``combined``, from its inputs; every other row excluded with its reason) and validates the result
with :func:`vehsim.measurements.validate_columns`; every step is listed in
:attr:`ImportResult.conversions`. A channel named twice in a file is refused.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .channels import RigChannels
from .containers import binary_problem, container_kind, read_container_channels
from .conventions import get_convention, kappa_to_practical_slip
from .decimals import decimal_point
from .helpers import first_text_cell, lines_from, not_utf8_problem, row_ranges, text_encoding
from .profiles import (COLUMN_QUANTITY, Profile, SETTABLE, TARGET_UNIT, UNITS, condition_quantity, load_profile,
                       unit_conversion)
from .schema import (REQUIRED_COLUMNS, TEST_TYPES, MeasurementError, TireMeasurements, _parse_numeric, _suggest,
                     validate_columns)
from .segmentation import segment_sweeps

__all__ = ["RigChannels", "read_ttc", "read_tydex", "read_csv_channels", "read_rig_file", "ImportResult",
           "import_rig_file"]


def _numeric_or_text(values, decimal: str = ".", name: str = "", where: str = ""):
    """A column of cells as numbers (an empty cell is a missing value, NaN, which the validation
    then names with its row: fix it or ``--exclude-invalid``), or as text if a cell is text."""
    values = decimal_point(values, decimal, name, where)
    numeric, bad = _parse_numeric(np.asarray(values, dtype=str))
    if not bad.any():                        # the common case: numbers only, one pass
        return numeric
    text = np.char.strip(np.asarray(values, dtype=str))
    return numeric if not (bad & (np.char.str_len(text) > 0)).any() else text


def _without_trailing_delimiter(names, rows, what):
    """``(names, rows, notes)`` with the empty last field dropped where every line ends with the
    delimiter (as some exporters write: ``1.5\t2.0\t``): the header's trailing empty name, and each
    data row's empty field past the header's channels."""
    notes = []
    if len(names) > 1 and names[-1] == "":
        names = names[:-1]
    n = len(names)
    if rows and all(len(r) == n + 1 and not r[-1].strip() for r in rows):
        rows = [r[:n] for r in rows]
        notes.append(f"every {what} ends with the delimiter: its empty last field ignored")
    return names, rows, notes


def read_ttc(path, delimiter: str | None = None, decimal: str = ".") -> RigChannels:
    """Read a TTC-style text file: title line, channel-name line, unit line, data (tab-separated;
    ``decimal`` "," for numbers written ``1,5``). A body of numbers only is parsed by numpy's C
    reader (a 10^6-row run in seconds); anything else line by line, which names what is wrong."""
    path = Path(path)
    text = path.read_text(encoding=text_encoding(path))
    head, start = _first_lines(text, 3)
    if len(head) < 3 or not _NOT_SPACE.search(text, start):
        found = sum(1 for line in text.splitlines() if line.strip())
        raise MeasurementError(f"{path}: a TTC file has a title line, a channel-name line, a unit line and data; "
                               f"found {found} non-empty line(s)")
    sep = delimiter or "\t"

    def split(line):
        return [f.strip() for f in (line.split(sep) if sep != " " else line.split())]

    names, units = split(head[1]), split(head[2])
    if len(names) > 1 and names[-1] == "" and len(units) == len(names) and units[-1] == "":
        names, units = names[:-1], units[:-1]     # the channel and unit lines end with the delimiter
    if units and all(_is_number(u) for u in units if u) and any(units):
        raise MeasurementError(f"{path}: line 3 holds numbers, not the units of the channels of line 2: a TTC file "
                               "has a title line, a channel-name line and a unit line (s, kph, N, ...) before the "
                               "data; add the unit line, or read the file with a profile of layout \"csv\" that "
                               "gives each channel's unit (docs/import.md)")
    _refuse_duplicates(names, path, "line 2")
    if len(units) != len(names):
        raise MeasurementError(f"{path}: line 3 has {len(units)} units for the {len(names)} channels of line 2 "
                               f"(is the file {'tab' if sep == chr(9) else repr(sep)}-separated?)")
    numbers = _numbers_only(text, start, sep, len(names)) if decimal == "." else None
    notes = [f"title: {head[0].strip()}"]
    if numbers is not None:
        values = {n: numbers[:, j] for j, n in enumerate(names)}
    else:
        rows = [split(line) for line in text[start:].splitlines() if line.strip()]
        names, rows, trailing = _without_trailing_delimiter(names, rows, "data line")
        notes += trailing
        bad = [i + 4 for i, r in enumerate(rows) if len(r) != len(names)]
        if bad:
            raise MeasurementError(f"{path}: lines {bad[:12]} have a different number of fields than the "
                                   f"{len(names)} channels of line 2")
        values = {n: _numeric_or_text([r[j] for r in rows], decimal, n, str(path)) for j, n in enumerate(names)}
    return RigChannels(values, dict(zip(names, units)), str(path), tuple(notes))


def _first_lines(text: str, count: int, start: int = 0) -> tuple[list[str], int]:
    """The first ``count`` non-empty lines of ``text`` from index ``start`` (line ends stripped) and
    where the text after them starts (an index: a large file's body is not copied)."""
    lines, pos = [], start
    while len(lines) < count and pos < len(text):
        end = text.find("\n", pos)
        end = len(text) if end < 0 else end
        line = text[pos:end].rstrip("\r")
        if line.strip():
            lines.append(line)
        pos = end + 1
    return lines, min(pos, len(text))


_NOT_SPACE = re.compile(r"\S")


def _numbers_only(text: str, start: int, sep: str, n_fields: int):
    """The lines of ``text`` from index ``start`` as an ``(rows, n_fields)`` float array if every
    field is a number (numpy's C reader, the same correctly rounded values as ``float``), else
    None: the line-by-line reader decides. The lines are handed over one at a time
    (:func:`~vehsim.measurements.helpers.lines_from`)."""
    try:
        values = np.loadtxt(lines_from(text, start), delimiter=None if sep == " " else sep, dtype=float,
                            comments=None, ndmin=2)
    except ValueError:
        return None
    return values if values.shape[1] == n_fields and values.shape[0] > 0 else None


_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eEdD][-+]?\d+)?$")


def _is_number(token: str) -> bool:
    return bool(_NUMBER.match(token))


def _number(token: str) -> float:
    return float(token.replace("D", "e").replace("d", "e"))


def _refuse_duplicates(names, path, where) -> None:
    """A channel named twice is refused: which of the two is meant cannot be guessed."""
    seen = {}
    for i, name in enumerate(names):
        if name in seen:
            raise MeasurementError(f"{path}: channel {name!r} appears twice in {where} (columns {seen[name] + 1} and "
                                   f"{i + 1}); keep one or rename the other, so that it is clear which is used")
        seen[name] = i


def read_tydex(path) -> RigChannels:
    """Read a TYDEX 1.3 ``.tdx`` file; each channel's conversion factor is applied.

    A ``**MEASURCHANNELS`` line is ``NAME description UNIT FACTOR [MEAS_OFFSET PHYS_OFFSET]``;
    non-zero offsets are refused (their meaning differs between writers). ``**CONSTANTS``
    lines ``NAME description UNIT VALUE`` become channels holding one value per row.
    """
    path = Path(path)
    section = None
    channels: list[tuple[str, str, float]] = []
    constants: dict[str, tuple[str, float]] = {}
    rows: list[list[str]] = []
    seen = set()
    for number, line in enumerate(path.read_text(encoding=text_encoding(path), errors="replace").splitlines(), start=1):
        content = line.strip()
        if content.startswith("**"):
            section = content[2:].split()[0].upper() if len(content) > 2 else ""
            seen.add(section)
            if section == "END":
                break
            continue
        if not content or content.startswith("!"):
            continue
        tokens = content.split()
        if section == "MEASURCHANNELS":
            trailing = 0
            while trailing < len(tokens) - 1 and _is_number(tokens[-1 - trailing]):
                trailing += 1
            if trailing == 0 or len(tokens) - trailing < 2:
                raise MeasurementError(f"{path}: line {number}: a **MEASURCHANNELS line needs NAME, description, "
                                       f"UNIT and conversion FACTOR, got {content!r}")
            numbers = [_number(t) for t in tokens[len(tokens) - trailing:]]
            if any(v != 0 for v in numbers[1:]):
                raise MeasurementError(f"{path}: line {number}: channel {tokens[0]} has offsets {numbers[1:]}; only "
                                       f"a conversion factor is supported, apply the offsets first")
            if numbers[0] == 0:
                raise MeasurementError(f"{path}: line {number}: channel {tokens[0]} has conversion factor 0, which "
                                       "would make every value 0; give the factor the values are stored with "
                                       "(physical value = stored value * factor; 1 for values in the unit)")
            channels.append((tokens[0], tokens[len(tokens) - trailing - 1], numbers[0]))
        elif section == "CONSTANTS" and len(tokens) >= 3 and _is_number(tokens[-1]):
            constants[tokens[0]] = (tokens[-2], _number(tokens[-1]))
        elif section == "MEASURDATA":
            if len(tokens) != len(channels):
                raise MeasurementError(f"{path}: line {number} has {len(tokens)} values for the {len(channels)} "
                                       f"channels of **MEASURCHANNELS")
            rows.append(tokens)
    for required in ("MEASURCHANNELS", "MEASURDATA"):
        if required not in seen:
            raise MeasurementError(f"{path}: no **{required} section: not a TYDEX file (sections found: "
                                   f"{', '.join('**' + s for s in sorted(seen)) or 'none'})")
    if not rows:
        raise MeasurementError(f"{path}: **MEASURDATA holds no rows")
    _refuse_duplicates([name for name, _, _ in channels], path, "**MEASURCHANNELS")
    values, units, notes = {}, {}, []
    for j, (name, unit, factor) in enumerate(channels):
        raw = np.array([_number(r[j]) if _is_number(r[j]) else np.nan for r in rows])
        values[name] = raw * factor
        units[name] = unit
        if factor != 1:
            notes.append(f"{name}: TYDEX conversion factor {factor:g} applied ({name} = stored value * {factor:g})")
    for name, (unit, value) in constants.items():
        if name not in values:
            values[name] = np.full(len(rows), value)
            units[name] = unit
    return RigChannels(values, units, str(path), tuple(notes))


def read_csv_channels(path, delimiter: str | None = None, decimal: str = ".") -> RigChannels:
    """Read a delimited file with one header line of channel names (units from the profile;
    ``decimal`` "," for numbers written ``1,5``, with a delimiter other than the comma)."""
    path = Path(path)
    with open(path, newline="", encoding=text_encoding(path)) as f:      # line ends as written, for the csv module
        text = f.read()
    fast = _csv_numbers_only(text, path, delimiter or ",") if decimal == "." else None
    if fast is not None:
        return fast
    lines = io.StringIO(text, newline="")
    rows = [r for r in csv.reader((ln for ln in lines if not ln.lstrip().startswith("#")),
                                  delimiter=delimiter or ",") if r]
    if len(rows) < 2:
        raise MeasurementError(f"{path}: expected a header line of channel names and data rows")
    names, body, notes = _without_trailing_delimiter([h.strip() for h in rows[0]], rows[1:], "row")
    _refuse_another_delimiter(names, delimiter or ",", path)
    _refuse_duplicates(names, path, "the header")
    units, unit_note = _unit_row(names, body[0], body[1:2])
    first_row = 2
    if unit_note:
        body, first_row = body[1:], 3
        notes.append(unit_note)
    bad = [i + first_row for i, r in enumerate(body) if len(r) != len(names)]
    if bad:
        raise MeasurementError(f"{path}: rows {bad[:12]} have a different number of fields than the header")
    values = {n: _numeric_or_text([r[j] for r in body], decimal, n, str(path)) for j, n in enumerate(names)}
    return RigChannels(values, units, str(path), tuple(notes))


def _refuse_another_delimiter(names, delimiter: str, path) -> None:
    """A header of one field that another delimiter splits (``Time;VehSpd;...`` read with ``,``)
    names the delimiter to set, instead of the missing channel or the ragged rows it leads to."""
    if len(names) != 1:
        return
    for other, shown in ((";", '";"'), ("\t", '"\\t"'), ("|", '"|"')):
        if other != delimiter and len(names[0].split(other)) >= 2:
            raise MeasurementError(f"{path}: the header line is one field ({names[0][:60]!r}); the file looks "
                                   f"{shown}-separated, not {delimiter!r}-separated: set delimiter = {shown} in the "
                                   f"[map] (a vehicle log) or the [profile] (a rig file), and decimal = \",\" if its "
                                   f"numbers are written 1,5")


def _unit_row(names, row, following) -> tuple[dict, str]:
    """``(units, note)`` of a CSV whose first row below the header ``row`` names units, not values
    (none of its cells a number, one at least not empty, and the row after it holding a number: the
    second header line loggers export, ``s,km/h,deg``); else no units and no note."""
    cells = [c.strip() for c in row]
    if (any(cells) and not any(_is_number(c.replace(",", ".")) for c in cells if c)
            and bool(following) and any(_is_number(c.strip().replace(",", ".")) for c in following[0])):
        return ({n: _unit_text(u) for n, u in zip(names, cells)},
                "row 2 holds the channels' units (a second header line): read as their units")
    return {n: None for n in names}, ""


def _unit_text(cell: str):
    """A units-row cell as a unit (``[km/h]`` and ``(km/h)`` as ``km/h``; empty: None)."""
    text = cell.strip()
    if len(text) > 2 and text[0] + text[-1] in ("[]", "()"):
        text = text[1:-1].strip()
    return text or None


def _csv_numbers_only(text: str, path: Path, delimiter: str):
    """:func:`read_csv_channels` of a plain file's ``text`` (no quotes, no comment lines) whose data
    are numbers only, by numpy's C reader; None for anything else (the csv module reads it and names
    what is wrong)."""
    if '"' in text or "#" in text:
        return None
    head, start = _first_lines(text, 1)
    if not head:
        return None
    names = [h.strip() for h in next(csv.reader(head, delimiter=delimiter))]
    if len(set(names)) != len(names):
        return None
    second, after_second = _first_lines(text, 1, start)      # a units line below the header?
    third, _ = _first_lines(text, 1, after_second)
    row = next(csv.reader(second, delimiter=delimiter)) if second else []
    following = [next(csv.reader(third, delimiter=delimiter))] if third else []
    units, unit_note = _unit_row(names, row, following) if len(row) == len(names) else ({n: None for n in names}, "")
    if unit_note:
        start = after_second
    numbers = _numbers_only(text, start, delimiter, len(names))
    if numbers is None:
        return None
    return RigChannels({n: numbers[:, j] for j, n in enumerate(names)}, units, str(path),
                       (unit_note,) if unit_note else ())


def read_rig_file(path, profile: Profile) -> RigChannels:
    """Read ``path`` with the reader of ``profile.layout``."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"rig file {path} does not exist")
    kind = container_kind(path)
    if kind is not None:                     # MAT or HDF5: the container is read, whatever the text layout
        return read_container_channels(path, profile.group, kind)
    binary = binary_problem(path, "rig files as text (TTC, TYDEX, CSV)")
    if binary:                               # an .xlsx, a TDMS file, ...: not a text layout either
        raise MeasurementError(binary)
    if profile.layout in ("mat", "hdf5"):
        raise MeasurementError(f"{path}: the profile's layout is {profile.layout!r}, but the file is neither a MAT "
                               f"file nor an HDF5 file (no MATLAB header, no HDF5 signature); give the .mat or .h5 "
                               f"file, or a profile of the file's text layout (ttc, tydex, csv)")
    try:
        if profile.layout == "ttc":
            return read_ttc(path, profile.delimiter, profile.decimal)
        if profile.layout == "tydex":
            return read_tydex(path)
        return read_csv_channels(path, profile.delimiter, profile.decimal)
    except UnicodeDecodeError:               # a Latin-1 file, say: which byte, which line, how to convert
        raise MeasurementError(not_utf8_problem(path) or f"{path}: not UTF-8 text") from None


@dataclass(frozen=True)
class ImportResult:
    """Imported measurements (vehsim format, validated) and every conversion made, in order."""

    data: TireMeasurements
    conversions: tuple[str, ...]
    #: the sweeps found (:class:`vehsim.measurements.segmentation.Sweep`, indices into ``kept_rows``)
    sweeps: tuple = ()
    #: the stretches excluded (:class:`vehsim.measurements.segmentation.Excluded`), same indices
    excluded: tuple = ()
    #: file data row (0-based) of each row that passed the standstill and completeness checks
    kept_rows: np.ndarray | None = None


def _fmt_factor(factor: float) -> str:
    for name, value in (("/3.6", 1 / 3.6), ("* 180/pi", 180 / np.pi), ("/100", 0.01), ("* 1000", 1e3),
                        ("/1000", 1e-3)):
        if np.isclose(factor, value, rtol=1e-12):
            return name
    return f"* {factor:.10g}"


#: Axis sign of a condition column under a convention (moments about z flip with z).
_CONDITION_SIGN = {"Mz_Nm": "fz_sign"}


def _convert_channel(rig, spec, quantity, column, source, layout=None):
    """Values of ``spec``'s channel in the vehsim unit (and sign) of ``column``; appends the line."""
    channel = next((c for c in spec.channels if c in rig.values), None)
    if channel is None:
        return None, None
    file_unit = rig.units.get(channel)
    note = ""
    if spec.unit is not None and spec.override:
        unit = spec.unit
        if file_unit is not None and file_unit != spec.unit:
            note = f" (profile unit, override = true; the file says {file_unit!r})"
    elif spec.unit is not None:
        unit = spec.unit
        if file_unit is not None:
            try:
                _, file_factor, file_offset = unit_conversion(file_unit, quantity)
            except MeasurementError:
                raise MeasurementError(
                    f"{source}: the file gives {channel} the unit {file_unit!r}, not a known {quantity} unit "
                    f"(known: {', '.join(UNITS[quantity])}); if the profile's {spec.unit!r} is right, write "
                    f"override = true in its [channels] {column} entry") from None
            if (file_factor, file_offset) != unit_conversion(unit, quantity)[1:]:
                raise MeasurementError(f"{source}: the profile says {channel} is in {unit}, the file says {file_unit}; "
                                       f"fix the profile's {column} unit, or write override = true there to use "
                                       f"the profile's")
    else:
        unit = file_unit
        if unit is None:
            none = all(u is None for u in rig.units.values())
            raise MeasurementError(f"{source}: the file gives no unit for {channel}; set it in the profile: "
                                   f"{column} = {{channel = \"{channel}\", unit = \"...\"}}"
                                   + ("; the file gives no units at all, so give every mapped channel's unit there"
                                      if none and len(rig.units) > 1 else ""))
    try:
        unit, factor, offset = unit_conversion(unit, quantity, f"{source}: channel {channel} ({column}): ")
    except MeasurementError as exc:
        if layout != "tydex" or spec.unit is not None:
            raise
        raise MeasurementError(f"{exc}. In TYDEX the unit is the word before the conversion factor on the "
                               f"channel's **MEASURCHANNELS line: if it is blank there, the description's last "
                               f"word is read instead; write the unit (e.g. km/h), or give it in a profile: "
                               f"[channels] {column} = {{channel = \"{channel}\", unit = \"...\"}}") from None
    values = np.asarray(rig.values[channel])
    if values.dtype.kind not in "fiu":
        text = first_text_cell(values)
        where = f": {text[1]!r} on data row {text[0] + 1}" if text else ""
        raise MeasurementError(f"{source}: channel {channel} ({column}) holds text, not numbers{where}")
    values = values.astype(float) * factor + offset
    expr = channel if factor == 1 else f"{channel} {_fmt_factor(factor)}"
    if offset:
        expr = f"{expr} {offset:+.6g}"
    shown = unit if unit != "" else "(empty)"
    parts = [f"{shown} -> {TARGET_UNIT[quantity]} ({_fmt_factor(factor)}{f' {offset:+.6g}' if offset else ''})"
             if factor != 1 or offset else shown + note]
    if note and (factor != 1 or offset):
        parts[0] += note
    return channel, (values, expr, parts)


def import_rig_file(path, profile: Profile, settings: dict | None = None) -> ImportResult:
    """Convert a rig file to vehsim's format with ``profile``; ``settings`` are ``--set`` values.

    Rows are split into sweeps by what sweeps (:mod:`vehsim.measurements.segmentation`): each
    sweep's test (``longitudinal``, ``lateral``, ``combined``) comes from its inputs; rows outside
    every sweep are excluded and listed with their reason. ``settings["test"]`` is a check, not a
    relabelling: a sweep whose inputs say otherwise is an error.

    Parameters
    ----------
    path : str or Path
        The rig file.
    profile : Profile or str
        From :func:`vehsim.measurements.profiles.load_profile`, or what it takes: a shipped
        profile's name (``"ttc"``) or a ``PROFILE.toml`` path.
    settings : mapping, optional
        Fixed columns ``tire``, ``snow``, ``snow_depth_m`` and optionally ``test``; they override
        the profile's ``[set]``.

    Returns
    -------
    ImportResult
        The validated :class:`TireMeasurements` (with a ``sweep`` column, the profile's condition
        columns and the file's other channels as extra columns), the list of conversions, and the
        sweeps and excluded stretches found.
    """
    if isinstance(profile, (str, Path)):
        profile = load_profile(profile)       # an unknown name: "no profile 'ttx' (did you mean 'ttc'?)"
    elif not isinstance(profile, Profile):
        raise TypeError(f"profile must be a Profile, a shipped profile name or a PROFILE.toml path, "
                        f"got {type(profile).__name__}")
    settings = {**profile.set, **{k: str(v) for k, v in (settings or {}).items()}}
    for key in settings:
        if key not in SETTABLE:
            raise MeasurementError(f"unknown --set {key}{_suggest(key, SETTABLE)}; settable: {', '.join(SETTABLE)}")
    if "test" in settings and settings["test"] not in TEST_TYPES:
        raise MeasurementError(f"--set test={settings['test']}{_suggest(settings['test'], TEST_TYPES)}: "
                               f"choose one of {', '.join(TEST_TYPES)}")
    rig = read_rig_file(path, profile)
    source = rig.source
    conv = get_convention(profile.convention)
    encoding = "utf-8-sig" if rig.layout else text_encoding(path)     # no layout of its own: a text file
    as_text = "" if encoding == "utf-8-sig" else f" ({encoding.upper()} text)"
    done: list[str] = [f"read {source} as {rig.layout or profile.layout}{as_text} with profile {profile.name} "
                       f"({conv.title})"]
    done += list(rig.notes)
    n = len(next(iter(rig.values.values())))
    cols: dict[str, np.ndarray] = {}
    used = set()
    sign = {"Fz_N": conv.fz_sign, "Fy_N": conv.fy_sign, "slip_angle_deg": conv.alpha_sign, "Fx_N": conv.fx_sign}
    for column, spec in profile.channels.items():
        quantity = COLUMN_QUANTITY[column]
        channel, got = _convert_channel(rig, spec, quantity, column, source, profile.layout)
        if channel is None:
            if spec.optional:
                continue
            others = [c for c in rig.values if c not in used]
            near = _suggest(spec.channels[0], others)
            raise MeasurementError(f"{source}: channel {' or '.join(map(repr, spec.channels))} for {column} is not in "
                                   f"the file{near}; channels found: {', '.join(rig.values)}. Fix the profile's "
                                   f"[channels] {column}")
        used.add(channel)
        values, expr, parts = got
        s = sign.get(column, 1.0)
        if s < 0:
            values = -values
            expr = f"-{expr}" if " " not in expr else f"-({expr})"
            why = {"Fz_N": "z down", "Fy_N": "y axis reversed",
                   "slip_angle_deg": "y axis reversed" if conv.fy_sign < 0 else "alpha sign reversed"}.get(column, "")
            parts.append(f"{conv.title.split(' (')[0]} ({why}) -> vehsim")
        if column == "slip_ratio" and conv.kappa_slip:
            values = kappa_to_practical_slip(values)
            parts.append("SAE/ISO slip ratio kappa -> Eq. (4.3) slip (braking: kappa, traction: kappa/(1+kappa))")
            expr = f"s({expr})"
        cols[column] = values
        done.append(f"{channel}: {', '.join(parts)}: {column} = {expr}")
    conditions: dict[str, np.ndarray] = {}
    responses: dict[str, np.ndarray] = {}
    for section, specs, target in (("condition", profile.conditions, conditions),
                                   ("response", profile.responses, responses)):
        for column, spec in specs.items():
            channel, got = _convert_channel(rig, spec, condition_quantity(column), column, source, profile.layout)
            if channel is None:
                if spec.optional:
                    continue
                raise MeasurementError(f"{source}: channel {spec.channels[0]!r} for the {section} {column} is not in "
                                       f"the file{_suggest(spec.channels[0], list(rig.values))}")
            used.add(channel)
            values, expr, parts = got
            if getattr(conv, _CONDITION_SIGN.get(column, ""), 1.0) < 0:
                values, expr = -values, f"-{expr}" if " " not in expr else f"-({expr})"
                parts.append(f"{conv.title.split(' (')[0]} (z down) -> vehsim")
            name = column if section == "condition" else f"response_{column}"
            target[name] = values
            done.append(f"{channel}: {', '.join(parts)}: {name} = {expr} ({section})")
    keep = np.ones(n, dtype=bool)
    finite = np.all([np.isfinite(cols[c]) for c in ("vx_mps", "Fz_N", "slip_ratio", "slip_angle_deg")], axis=0)
    if (~finite).any():
        done.append(f"dropped {int((~finite).sum())} rows with a missing speed, load or slip "
                    f"(rows {row_ranges(np.flatnonzero(~finite) + 1)})")
        keep &= finite
    with np.errstate(invalid="ignore"):
        standstill = keep & (np.abs(cols["vx_mps"]) < profile.min_speed_mps)
    if standstill.any():
        done.append(f"dropped {int(standstill.sum())} rows with |V| < {profile.min_speed_mps:g} m/s (standstill): "
                    f"rows {row_ranges(np.flatnonzero(standstill) + 1)}")
        keep &= ~standstill
    if not keep.any():
        raise MeasurementError(f"{source}: no rows left after dropping standstill and incomplete rows")
    kept_rows = np.flatnonzero(keep)            # file data row - 1 of each kept row
    breaks = list(np.flatnonzero(np.diff(kept_rows) > 1) + 1)      # dropped rows split sweeps
    if profile.sweep_channel:
        if profile.sweep_channel not in rig.values:
            raise MeasurementError(f"{source}: sweep channel {profile.sweep_channel!r} is not in the file"
                                   f"{_suggest(profile.sweep_channel, list(rig.values))}")
        key = np.asarray(rig.values[profile.sweep_channel]).astype(str)[keep]
        breaks += list(np.flatnonzero(key[1:] != key[:-1]) + 1)
        used.add(profile.sweep_channel)
    cols = {k: v[keep] for k, v in cols.items()}
    conditions = {k: v[keep] for k, v in conditions.items()}
    responses = {k: v[keep] for k, v in responses.items()}
    sweeps, excluded = segment_sweeps(
        {**cols, **conditions}, profile.hold, slip_angle_range_deg=profile.slip_angle_range_deg,
        slip_ratio_range=profile.slip_ratio_range, min_rows=profile.min_sweep_rows,
        combined_slip_angle_deg=profile.combined_slip_angle_deg, combined_slip_ratio=profile.combined_slip_ratio,
        breaks=breaks)
    held = [c for c in profile.hold if c in cols or c in conditions]
    done.append(f"sweeps: one slip ramps (slip ratio range >= {profile.slip_ratio_range:g} or slip angle range >= "
                f"{profile.slip_angle_range_deg:g} deg, >= {profile.min_sweep_rows} rows) while "
                + ", ".join(f"{c} holds within +-{profile.hold[c]:g}" for c in held)
                + f"; held slip angle >= {profile.combined_slip_angle_deg:g} deg or slip ratio >= "
                  f"{profile.combined_slip_ratio:g}: combined")
    counts = {k: sum(s.kind == k for s in sweeps) for k in TEST_TYPES}
    done.append("recognised " + ", ".join(f"{counts[k]} {k}" for k in TEST_TYPES) + " sweep(s)")
    for k, sw in enumerate(sweeps):
        rows = kept_rows[sw.start:sw.stop] + 1
        held_text = ", ".join(f"{c} = {v:.4g}" for c, v in sw.held.items())
        done.append(f"  sweep {k}: rows {rows[0]}-{rows[-1]} ({sw.n} rows): {sw.kind}, {sw.swept} ramps "
                    f"{np.min(cols[sw.swept][sw.start:sw.stop]):.4g} .. {np.max(cols[sw.swept][sw.start:sw.stop]):.4g}"
                    f" at {held_text}")
    n_excluded = sum(e.stop - e.start for e in excluded)
    if excluded:
        done.append(f"excluded {n_excluded} row(s) outside every sweep:")
        for e in excluded:
            done.append(f"  rows {row_ranges(kept_rows[e.start:e.stop] + 1)}: {e.reason}")
    if not sweeps:
        raise MeasurementError(f"{source}: no sweep found: no stretch of >= {profile.min_sweep_rows} rows in which one "
                               f"slip ramps while load, speed and the other slip hold (see the excluded rows above; "
                               f"tolerances are the profile's [sweeps] hold)\n" + "\n".join(done[-len(excluded):]))
    if "test" in settings:
        wrong = [(k, s) for k, s in enumerate(sweeps) if s.kind != settings["test"]]
        if wrong:
            shown = "; ".join(f"rows {kept_rows[s.start] + 1}-{kept_rows[s.stop - 1] + 1}: the {_what(s.swept)} "
                              f"sweeps ({_held_text(s)}), a {s.kind} sweep" for _, s in wrong[:6])
            raise MeasurementError(f"{source}: --set test={settings['test']} contradicts the file's inputs in "
                                   f"{len(wrong)} of {len(sweeps)} sweep(s): {shown}; drop --set test (each sweep's "
                                   f"test is recognised from what sweeps)")
        done.append(f"--set test={settings['test']}: every sweep is one")
    index = np.concatenate([np.arange(s.start, s.stop) for s in sweeps])
    sweep_id = np.concatenate([np.full(s.n, k) for k, s in enumerate(sweeps)])
    test = np.concatenate([np.full(s.n, s.kind) for s in sweeps])
    cols = {k: v[index] for k, v in cols.items()}
    conditions = {k: v[index] for k, v in conditions.items()}
    responses = {k: v[index] for k, v in responses.items()}
    for name in [c for c in conditions if c in profile.hold]:     # held conditions: one nominal value per sweep
        step = 10.0 ** np.floor(np.log10(profile.hold[name] / 10))
        nominal = np.array([np.round(s.held[name] / step) * step for s in sweeps]) + 0.0
        conditions = {**{k: v for k, v in conditions.items() if k != name}, name: nominal[sweep_id],
                      f"{name}_measured": conditions[name]}
        done.append(f"{name}: each sweep's held value rounded to {step:g} (usable in --where {name}=...), the "
                    f"samples as {name}_measured")
    extra = {name: np.asarray(v)[keep][index] for name, v in rig.values.items()
             if name not in used and name not in REQUIRED_COLUMNS and name != "sweep"}
    for key in ("tire", "snow", "snow_depth_m"):
        if key not in settings and key not in cols:
            example = {"tire": "nordic", "snow": "D7", "snow_depth_m": "0.025"}[key]
            raise MeasurementError(f"{source}: the file does not say the {key.replace('_m', '')}; pass --set "
                                   f"{key}={example} (profile {profile.name} has no [set] {key})")
    m = len(index)
    fixed = {k: np.full(m, settings[k]) for k in ("tire", "snow", "snow_depth_m") if k not in cols}
    if "snow_depth_m" in fixed:      # one value for every row: name it, not the rows it fills
        try:
            depth = float(settings["snow_depth_m"])
        except ValueError:
            depth = float("nan")
        if not (np.isfinite(depth) and depth >= 0):
            raise MeasurementError(f"--set snow_depth_m={settings['snow_depth_m']}: the snow depth must be a number "
                                   "of metres >= 0, e.g. --set snow_depth_m=0.025 for 25 mm")
    done.append("set " + ", ".join(f"{k} = {settings[k]}" for k in fixed))
    merged = {"test": test.astype(str), **fixed, **cols}
    raw = {c: merged[c] for c in REQUIRED_COLUMNS}
    raw["sweep"] = sweep_id.astype(float)
    raw.update({k: v for k, v in cols.items() if k not in raw})
    raw.update(conditions)
    raw.update(responses)
    raw.update(extra)
    if conditions:
        done.append(f"kept {len(conditions)} condition column(s): {', '.join(conditions)}")
    if responses:
        done.append(f"kept {len(responses)} response column(s) (measured outputs, not residual variables): "
                    f"{', '.join(responses)}")
    if extra:
        done.append(f"kept {len(extra)} other channel(s) as extra columns: {', '.join(extra)}")
    del rig, merged, cols, conditions, responses, extra      # raw holds what is kept: a large run is not held twice
    try:
        data = validate_columns(raw, source)
    except MeasurementError as exc:    # `vehsim import` converts every row; it has no --exclude-invalid
        text = str(exc).replace("Fix them, or exclude them with exclude_invalid=True (CLI: --exclude-invalid); "
                                "the report then lists every excluded row",
                                "Fix those rows in the rig file (or the --set value that fills them); vehsim import "
                                "converts every row, it excludes none")
        raise MeasurementError(text) from None
    done.append(f"{m} of {n} rows imported")
    return ImportResult(data, tuple(done), tuple(sweeps), tuple(excluded), kept_rows)


def _what(column: str) -> str:
    return "slip ratio" if column == "slip_ratio" else "slip angle"


def _held_text(s) -> str:
    other = "slip_angle_deg" if s.swept == "slip_ratio" else "slip_ratio"
    return f"at {other} = {s.held[other]:.3g}"
