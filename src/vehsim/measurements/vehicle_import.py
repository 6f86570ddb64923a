"""Vehicle logs as loggers write them: ASAM MDF4 (``.mf4``), MATLAB ``.mat`` (4 to 7.3), HDF5 or CSV,
arbitrary names, units, rates.

:func:`import_vehicle_log` maps a log's channels onto vehsim's vehicle-test columns with a **map**
(a TOML file, e.g. ``vehsim/data/maps/example_logger.toml``, or ``"vehsim"`` for logs that
already use vehsim's names and units), converts units (every conversion listed), resamples every
channel onto one time base and writes a vehicle test that :func:`read_vehicle_test` then
validates (signs, units, time base), so an import never yields a file vehsim would refuse.

Resampling onto the output step ``h`` (``[map] rate_hz``, default the slowest mapped channel):
a channel sampled faster than ``1/h`` is averaged over each interval ``[t - h/2, t + h/2]``
(the exact mean of its linear interpolant, from its cumulative trapezoid integral: an
anti-aliasing box filter), a channel at the output rate or slower is linearly interpolated. The
time base spans the overlap of all mapped channels.

A CSV or container log's time column is seconds (a container may give its own unit), ISO 8601
time stamps or times of day (seconds from the first, a day added past midnight), and must not
go backwards (refused, with the row). A channel without a value on some rows (empty cells, as a
multi-rate export writes on its fastest channel's rows, or NaN) keeps the rows it has one on; a
text channel is skipped; each is listed with the conversions.

MDF4 needs the optional ``asammdf`` package (``pip install vehsim[mdf]``). A MAT or HDF5 log is
recognised by its content and read as :mod:`vehsim.measurements.containers` reads rig files: one
variable or dataset per channel (at the top level or in ``[map] group``), one time channel for all.
"""

from __future__ import annotations

import os
import re
import tomllib
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path

import numpy as np

from .containers import binary_problem, container_kind, read_container_channels
from .decimals import check_separators
from .importers import read_csv_channels
from .helpers import first_text_cell, not_utf8_problem, parse_numeric, row_ranges
from .profiles import unit_conversion
from .schema import MeasurementError, _suggest
from .vehicle import OPTIONAL_VEHICLE_COLUMNS, TORQUE_COLUMNS, VEHICLE_COLUMNS
from .vehicle_tests import (BRAKE_PRESSURE_COLUMNS, CONDITION_KEYS, WHEEL_SPEED_COLUMNS, parse_conditions,
                            read_vehicle_test, write_vehicle_test)

__all__ = ["VehicleMap", "LogChannels", "load_vehicle_map", "read_log_channels", "resample", "import_vehicle_log",
           "VEHICLE_LOG_COLUMNS", "shipped_maps"]

#: Every column a map can fill -> its vehsim unit.
VEHICLE_LOG_COLUMNS = {**VEHICLE_COLUMNS, **OPTIONAL_VEHICLE_COLUMNS, **TORQUE_COLUMNS, **BRAKE_PRESSURE_COLUMNS,
                       **WHEEL_SPEED_COLUMNS}
#: Quantity of each column (for the unit table) and the factor from the quantity's target unit to
#: the column's unit (brake pressures are kept in bar, the pressure quantity converts to Pa).
_QUANTITY = {"s": ("time", 1.0), "m/s": ("speed", 1.0), "deg": ("angle", 1.0), "m/s^2": ("acceleration", 1.0),
             "rad/s": ("angular_speed", 1.0), "N m": ("moment", 1.0), "bar": ("pressure", 1e-5)}
_MDF_SUFFIXES = (".mf4", ".mdf", ".mf3", ".dat")
_MAP_KEYS = ("description", "rate_hz", "convention", "group", "delimiter", "decimal")


def _is_mdf(path: Path) -> bool:
    """An ASAM MDF log: ``.mf4``, ``.mdf``, ``.mf3``, or a ``.dat`` that opens with MDF's
    identification (``MDF`` and spaces; ``UnFinMF`` while a logger has not finalised it). ``.dat`` is
    also the suffix of text exports, so for it the content decides."""
    suffix = path.suffix.lower()
    if suffix != ".dat":
        return suffix in _MDF_SUFFIXES
    try:
        with open(path, "rb") as f:
            return f.read(8).startswith((b"MDF ", b"UnFinMF"))
    except OSError:
        return True


def _log_kind(path: Path) -> str:
    """How a log is read: ``"MAT"`` or ``"HDF5"`` (by content, whatever the suffix), ``"MDF4"``
    (:func:`_is_mdf`) or ``"CSV"``."""
    container = {"mat": "MAT", "hdf5": "HDF5"}.get(container_kind(path))
    return container or ("MDF4" if _is_mdf(path) else "CSV")


@dataclass(frozen=True)
class VehicleMap:
    """A validated channel map: column -> (channel names, unit, optional)."""

    name: str
    channels: dict
    set: dict = field(default_factory=dict)
    rate_hz: float | None = None
    convention: str = "vehsim"
    source: str = "<memory>"
    #: MAT/HDF5 logs: the struct or group holding the channels ("": the top level)
    group: str = ""
    #: CSV logs: the field delimiter and the decimal separator ("," for numbers written 1,5)
    delimiter: str = ","
    decimal: str = "."


def shipped_maps() -> dict[str, Path]:
    """Shipped map name -> path (``vehsim/data/maps/*.toml``)."""
    folder = files("vehsim") / "data" / "maps"
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".toml")}


def load_vehicle_map(name_or_path) -> VehicleMap:
    """``"vehsim"`` (vehsim's own column names and units), a shipped map name, or a TOML path."""
    text = str(name_or_path)
    if text == "vehsim":
        return VehicleMap("vehsim", {c: ((c,), unit, c not in VEHICLE_COLUMNS or c == "time_s")
                                     for c, unit in VEHICLE_LOG_COLUMNS.items()})
    shipped = shipped_maps()
    path = shipped.get(text, Path(text))
    if not path.exists():
        raise MeasurementError(f"no map {text!r}{_suggest(text, [*shipped, 'vehsim'])}: give the path of a MAP.toml, "
                               f"'vehsim' or a shipped map ({', '.join(sorted(shipped))})")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise MeasurementError(f"{path}: not valid TOML: {exc}") from None
    for key in doc:
        if key not in ("map", "channels", "set"):
            raise MeasurementError(f"{path}: unknown section [{key}]{_suggest(key, ['map', 'channels', 'set'])}")
    head = doc.get("map", {})
    for key in head:
        if key not in _MAP_KEYS:
            raise MeasurementError(f"{path}: unknown key {key!r} in [map]{_suggest(key, list(_MAP_KEYS))}")
    delimiter, decimal = str(head.get("delimiter", ",")), str(head.get("decimal", "."))
    check_separators(decimal, delimiter, f"{path}: [map]")
    channels = {}
    for column, spec in doc.get("channels", {}).items():
        if column not in VEHICLE_LOG_COLUMNS:
            raise MeasurementError(f"{path}: [channels] {column} is not a vehicle-test column"
                                   f"{_suggest(column, list(VEHICLE_LOG_COLUMNS))}; columns: "
                                   f"{', '.join(VEHICLE_LOG_COLUMNS)}")
        spec = {"channel": spec} if isinstance(spec, str) else dict(spec)
        names = spec.get("channel")
        if names is None:
            raise MeasurementError(f"{path}: [channels] {column} needs channel = \"NAME\"")
        names = (names,) if isinstance(names, str) else tuple(names)
        unit = spec.get("unit", VEHICLE_LOG_COLUMNS[column])
        unit_conversion(unit, _QUANTITY[VEHICLE_LOG_COLUMNS[column]][0], f"{path}: [channels] {column}: ")
        channels[column] = (names, unit, bool(spec.get("optional", False)))
    missing = [c for c in VEHICLE_COLUMNS if c not in channels and c != "time_s"]
    if missing:
        raise MeasurementError(f"{path}: [channels] must map {', '.join(missing)}")
    for key in doc.get("set", {}):
        if key not in CONDITION_KEYS:
            raise MeasurementError(f"{path}: unknown [set] {key}{_suggest(key, list(CONDITION_KEYS))}")
    return VehicleMap(path.stem, channels, dict(doc.get("set", {})), head.get("rate_hz"),
                      head.get("convention", "vehsim"), str(path), str(head.get("group", "")), delimiter, decimal)


def read_log_channels(path, time_channel: str | None = None, group: str = "", delimiter: str = ",",
                      decimal: str = ".") -> LogChannels:
    """Channel name -> ``(time_s, values, unit)`` of an MDF4 (asammdf), MAT, HDF5 or CSV log
    (:class:`LogChannels`: a dict, and the ``notes`` of how it was read).

    A CSV log has one header line of channel names and a time column (``time_channel``, in s);
    its units come from the map. MDF4 channels carry their own time stamps and units. A MAT or
    HDF5 log (``group``: the struct or group holding its channels) has a time channel as a CSV
    log, and units where the file gives them (``units`` attributes, a TTC-style ``channel`` struct).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"vehicle log {path} does not exist")
    kind = _log_kind(path)
    if kind in ("MAT", "HDF5"):
        return _timed(read_container_channels(path, group), path, time_channel)
    binary = binary_problem(path, "vehicle logs as CSV, MDF4") if kind == "CSV" else None
    if binary:                               # an .xlsx, a TDMS file, ...: not a CSV log
        raise MeasurementError(binary)
    if kind == "MDF4":
        try:
            from asammdf import MDF  # lazy: asammdf (optional) only for MDF4 logs
        except ImportError:
            raise MeasurementError(f"{path}: reading MDF4 needs asammdf: pip install 'vehsim[mdf]'") from None
        out = LogChannels()
        with MDF(str(path)) as mdf:
            for name in mdf.channels_db:
                if name in ("t", "time", "Time") or name.startswith("$"):
                    continue
                sig = mdf.get(name)
                if sig.samples.dtype.kind not in "fiub":
                    continue
                if name in out:
                    raise MeasurementError(f"{path}: channel {name!r} is in more than one group; give each channel "
                                           f"one name")
                out[name] = (np.asarray(sig.timestamps, float), np.asarray(sig.samples, float), str(sig.unit or ""))
        return out
    try:
        channels = read_csv_channels(path, delimiter, decimal)
    except UnicodeDecodeError:               # a Latin-1 file, say: which byte, which line, how to convert
        raise MeasurementError(not_utf8_problem(path) or f"{path}: not UTF-8 text") from None
    return _timed(channels, path, time_channel)


class LogChannels(dict):
    """:func:`read_log_channels`' channels (name -> ``(time_s, values, unit)``) and ``notes``: what
    was read in a way the file does not say by itself (timestamps converted, channels with empty
    cells kept on their own rows, text channels skipped), for the import's list of conversions."""

    def __init__(self, channels=(), notes=()):
        super().__init__(channels)
        self.notes = tuple(notes)


def _timestamps(cells, path, name):
    """Seconds from the first sample of a time column of text: ISO 8601 date-times
    (``2026-12-22T10:00:00.125``, a space for the ``T``, a UTC offset ``Z`` or ``+01:00``: each
    stamp taken to UTC, so a change of offset, as at a daylight-saving change, is no jump) or times of day
    (``10:00:00.125``, a day added where one passes midnight); ``(seconds, note)``. A MeasurementError
    names the first cell that is neither."""
    text = np.char.strip(np.asarray(cells, dtype=str))
    if text.size == 0:
        raise MeasurementError(f"{path}: the time column {name!r} is empty")
    _, bad = parse_numeric(text)
    if not bad.all():                          # seconds, but for some cells: name the first of them
        k = int(np.flatnonzero(bad)[0])
        raise MeasurementError(f"{path}: the time column {name!r} holds {str(text[k])!r} on data row {k + 1}, "
                               f"among numbers of seconds; every row needs its time as a number (or every row "
                               f"an ISO 8601 time stamp)")
    clock = bool(np.char.count(text[:1], "-")[0] == 0 and np.char.count(text[:1], ":")[0] >= 1)
    parsed = np.char.replace(text, " ", "T")
    zones = None
    if not clock and _ZONE.search(str(parsed[0])):   # a UTC offset (Z, +01:00): each stamp to UTC
        found = [_ZONE.search(v) for v in parsed.tolist()]
        if all(found):
            zones = np.array([_zone_seconds(m.group(0)) for m in found])
            parsed = np.array([v[:m.start()] for v, m in zip(parsed.tolist(), found)])
    if clock:
        parsed = np.char.add("1970-01-01T", parsed)
    try:
        stamps = parsed.astype("datetime64[ns]")
        good = ~np.isnat(stamps)
    except ValueError:                         # find the cell, one by one (only to name it)
        good = np.array([_is_timestamp(v) for v in parsed.tolist()])
    if not good.all():
        k = int(np.flatnonzero(~good)[0])
        raise MeasurementError(f"{path}: the time column {name!r} holds {str(text[k])!r} on data row {k + 1}, neither "
                               f"a number of seconds nor an ISO 8601 time stamp (2026-12-22T10:00:00.125, or "
                               f"10:00:00.125 for a time of day); map time_s to a column of numbers, or fix the cell")
    seconds = (stamps - stamps[0]).astype(np.int64) / 1e9
    if clock:                                  # a time of day: past midnight it starts again from 0
        wraps = np.cumsum(np.r_[0.0, np.diff(seconds) < -43200.0]) * 86400.0
        seconds = seconds + wraps
    form = "times of day" if clock else "ISO 8601 time stamps"
    if zones is not None:                      # local time minus its offset: UTC, across a change of offset
        seconds = seconds - (zones - zones[0])
        form += " (to UTC by their offsets)" if np.any(zones != zones[0]) else ""
    return seconds, f"{name}: {form} ({text[0]} .. {text[-1]}) -> seconds from the first"


#: A time stamp's UTC offset at its end: ``Z``, ``+01:00``, ``-0500``.
_ZONE = re.compile(r"(?:Z|[+-]\d\d:?\d\d)$")


def _zone_seconds(zone: str) -> float:
    if zone == "Z":
        return 0.0
    sign = -1.0 if zone[0] == "-" else 1.0
    digits = zone[1:].replace(":", "")
    return sign * (3600.0 * int(digits[:2]) + 60.0 * int(digits[2:]))


def _is_timestamp(value) -> bool:
    try:
        return not np.isnat(np.datetime64(value, "ns"))
    except ValueError:
        return False


def _timed(rig, path, time_channel):
    """The channels of a CSV or container log against its time channel (:class:`LogChannels`).

    The time column is seconds (or the container's own unit), or text time stamps
    (:func:`_timestamps`); it must not go backwards (a logger's clock reset: the message names
    the rows). A channel without a value on some rows (an empty cell, as a multi-rate log written
    on the fastest channel's rows leaves them, or NaN) keeps the rows it has one on; a channel of
    text is skipped; both are noted."""
    names = list(rig.values)
    time_channel = time_channel or next((n for n in names if n.lower() in ("time", "time_s", "t")), None)
    if time_channel not in rig.values:
        raise MeasurementError(f"{path}: no time column {time_channel!r}{_suggest(str(time_channel), names)}; map "
                               f"time_s = {{channel = \"NAME\", unit = \"s\"}}")
    notes = list(rig.notes)
    raw = np.asarray(rig.values[time_channel])
    if raw.dtype.kind in "fiu":
        t = raw.astype(float)
    else:
        t, note = _timestamps(raw, path, time_channel)
        notes.append(note)
    if rig.units.get(time_channel) and raw.dtype.kind in "fiu":   # a container's own unit for its time (ms, say)
        _, factor, offset = unit_conversion(rig.units[time_channel], "time", f"{path}: time channel {time_channel}: ")
        t = t * factor + offset
    finite = np.isfinite(t)
    if not finite.all():
        raise MeasurementError(f"{path}: the time column {time_channel!r} is not a number on data row(s) "
                               f"{row_ranges(np.flatnonzero(~finite) + 1)}; a log needs a time on every row")
    back = np.flatnonzero(np.diff(t) < 0.0)
    if back.size:
        k = int(back[0])
        raise MeasurementError(f"{path}: the time column {time_channel!r} goes backwards at data row {k + 2} "
                               f"({t[k]:.6g} -> {t[k + 1]:.6g} s) and {back.size - 1} more time(s); a log's time must "
                               f"not decrease (a logger's clock reset or two recordings joined: split the log there)")
    out = {}
    for name, values in rig.values.items():
        if name == time_channel:
            continue
        values = np.asarray(values)
        if values.dtype.kind not in "fiu":   # (the CSV reader gives an empty cell as NaN already)
            text = first_text_cell(values)
            if text:
                notes.append(f"{name}: text, not a number ({text[1]!r}, ...): skipped")
                continue
        numbers = parse_numeric(values)[0]
        missing = ~np.isfinite(numbers)      # an empty cell, or a logger's NaN for a sample it does not have
        if not missing.any():
            out[name] = (t, numbers, rig.units.get(name) or "")
            continue
        kept = ~missing
        if kept.sum() < 2:
            notes.append(f"{name}: {int(kept.sum())} value(s) in {values.size} rows: skipped")
            continue
        notes.append(f"{name}: no value on {int(missing.sum())} row(s) (empty or not finite; data rows "
                     f"{row_ranges(np.flatnonzero(missing) + 1)}): its samples are the {int(kept.sum())} rows that "
                     f"have one")
        out[name] = (t[kept], numbers[kept], rig.units.get(name) or "")
    return LogChannels(out, notes)


def resample(t_in, x_in, t_out, step) -> tuple[np.ndarray, str]:
    """``x_in(t_in)`` on ``t_out``: interval mean if sampled faster than ``step``, else linear (module docstring)."""
    t_in, x_in = np.asarray(t_in, float), np.asarray(x_in, float)
    dt = float(np.median(np.diff(t_in)))
    if dt < 0.75 * step:
        integral = np.concatenate([[0.0], np.cumsum(0.5 * (x_in[1:] + x_in[:-1]) * np.diff(t_in))])
        lo = np.clip(t_out - step / 2, t_in[0], t_in[-1])
        hi = np.clip(t_out + step / 2, t_in[0], t_in[-1])
        return ((np.interp(hi, t_in, integral) - np.interp(lo, t_in, integral)) / (hi - lo),
                f"mean over each {step:g} s interval (sampled every {dt:g} s: anti-aliasing)")
    return np.interp(t_out, t_in, x_in), f"linear interpolation (sampled every {dt:g} s)"


def import_vehicle_log(path, vmap: VehicleMap, out, settings: dict | None = None) -> tuple[Path, list[str]]:
    """Map, convert and resample a vehicle log, write ``out`` (CSV/HDF5 vehicle test) and
    validate it with :func:`read_vehicle_test`; returns ``(out, conversions)``."""
    path, out = Path(path), Path(out)
    time_spec = vmap.channels.get("time_s")
    kind = _log_kind(path)                   # MDF4 channels carry their own time stamps
    log = read_log_channels(path, time_spec[0][0] if time_spec and kind != "MDF4" else None, vmap.group,
                            vmap.delimiter, vmap.decimal)
    done = [f"read {path} ({kind}, {len(log)} channels) with map {vmap.name}", *log.notes]
    picked = {}
    for column, (names, unit, optional) in vmap.channels.items():
        if column == "time_s":
            continue
        name = next((n for n in names if n in log), None)
        if name is None:
            if optional:
                continue
            raise MeasurementError(f"{path}: channel {' or '.join(map(repr, names))} for {column} is not in the log"
                                   f"{_suggest(names[0], list(log))}; channels: {', '.join(sorted(log))}")
        t, x, file_unit = log[name]
        quantity, to_column = _QUANTITY[VEHICLE_LOG_COLUMNS[column]]
        if file_unit:
            fu = unit_conversion(file_unit, quantity, f"{path}: channel {name}: ")
            if fu[1:] != unit_conversion(unit, quantity)[1:]:
                raise MeasurementError(f"{path}: the map says {name} is in {unit}, the log says {file_unit}; fix the "
                                       f"map's [channels] {column} unit")
        _, factor, offset = unit_conversion(unit, quantity)
        values = (x * factor + offset) * to_column
        scale = factor * to_column
        text = "" if scale == 1 and not offset else f" (* {scale:.6g})"
        done.append(f"{name}: {unit}{' (the log says ' + file_unit + ')' if file_unit else ''} -> "
                    f"{VEHICLE_LOG_COLUMNS[column]}{text}: {column}")
        picked[column] = (name, t, values)
    if not picked:
        raise MeasurementError(f"{path}: no mapped channel found")
    rates = {c: 1.0 / float(np.median(np.diff(t))) for c, (_, t, _) in picked.items()}
    rate = float(vmap.rate_hz or min(rates.values()))
    step = 1.0 / rate
    start = max(t[0] for _, t, _ in picked.values())
    stop = min(t[-1] for _, t, _ in picked.values())
    if stop <= start:
        raise MeasurementError(f"{path}: the mapped channels do not overlap in time")
    t_out = start + step * np.arange(int(np.floor((stop - start) / step + 1e-9)) + 1)
    done.append(f"resampled onto one time base: {rate:g} Hz, t = {start:.10g} .. {t_out[-1]:.10g} s "
                f"({len(t_out)} samples)")
    columns = {"time_s": t_out - t_out[0]}
    for column, (name, t, values) in picked.items():
        columns[column], how = resample(t, values, t_out, step)
        done.append(f"  {column} ({name}, {rates[column]:g} Hz): {how}")
    conditions = {**vmap.set}
    for k, v in (settings or {}).items():
        conditions.update(parse_conditions(f"{k}={v}", "--set"))
    tmp = out.with_name(f".{out.stem}.importing{out.suffix}")
    try:
        write_vehicle_test(tmp, columns, conditions, comment="\n".join(f"imported: {d}" for d in done))
        try:
            test = read_vehicle_test(tmp, convention=vmap.convention)   # signs, units and time base as for any test
        except MeasurementError as exc:      # name the log, not the temporary file (deleted below)
            raise MeasurementError(str(exc).replace(str(tmp), f"{path} (as imported with map {vmap.name})")) from None
        os.replace(tmp, out)
        done.append(f"conditions: {' '.join(f'{k}={v}' for k, v in conditions.items())}")
        done.append(f"checked as a vehicle test (time base, torque signs, wheel speeds; read_vehicle_test): "
                    f"{test.kind} run, {len(test.data['time_s'])} samples")
    finally:
        if tmp.exists():
            tmp.unlink()
    return out, done
