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

MDF4 needs the optional ``asammdf`` package (``pip install vehsim[mdf]``). A MAT or HDF5 log is
recognised by its content and read as :mod:`vehsim.measurements.containers` reads rig files: one
variable or dataset per channel (at the top level or in ``[map] group``), one time channel for all.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path

import numpy as np

from .containers import binary_problem, container_kind, read_container_channels
from .decimals import check_separators
from .importers import read_csv_channels
from .profiles import unit_conversion
from .schema import MeasurementError, _suggest
from .vehicle import OPTIONAL_VEHICLE_COLUMNS, TORQUE_COLUMNS, VEHICLE_COLUMNS
from .vehicle_tests import (BRAKE_PRESSURE_COLUMNS, CONDITION_KEYS, WHEEL_SPEED_COLUMNS, parse_conditions,
                            read_vehicle_test, write_vehicle_test)

__all__ = ["VehicleMap", "load_vehicle_map", "read_log_channels", "resample", "import_vehicle_log",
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
                      decimal: str = ".") -> dict[str, tuple[np.ndarray, np.ndarray, str]]:
    """Channel name -> ``(time_s, values, unit)`` of an MDF4 (asammdf), MAT, HDF5 or CSV log.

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
        out = {}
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
    return _timed(read_csv_channels(path, delimiter, decimal), path, time_channel)


def _timed(rig, path, time_channel):
    """The numeric channels of a CSV or container log against its time channel."""
    names = list(rig.values)
    time_channel = time_channel or next((n for n in names if n.lower() in ("time", "time_s", "t")), None)
    if time_channel not in rig.values:
        raise MeasurementError(f"{path}: no time column {time_channel!r}{_suggest(str(time_channel), names)}; map "
                               f"time_s = {{channel = \"NAME\", unit = \"s\"}}")
    t = np.asarray(rig.values[time_channel], float)
    if rig.units.get(time_channel):          # a container's own unit for its time channel (ms, say)
        _, factor, offset = unit_conversion(rig.units[time_channel], "time", f"{path}: time channel {time_channel}: ")
        t = t * factor + offset
    return {n: (t, np.asarray(v, float), rig.units.get(n) or "") for n, v in rig.values.items()
            if n != time_channel and np.asarray(v).dtype.kind in "fiu"}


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
    done = [f"read {path} ({kind}, {len(log)} channels) with map {vmap.name}"]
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
    done.append(f"resampled onto one time base: {rate:g} Hz, t = {start:g} .. {t_out[-1]:g} s ({len(t_out)} samples)")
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
        test = read_vehicle_test(tmp, convention=vmap.convention)   # signs, units and time base as for any test
        os.replace(tmp, out)
        done.append(f"conditions: {' '.join(f'{k}={v}' for k, v in conditions.items())}")
        done.append(f"checked as a vehicle test (time base, torque signs, wheel speeds; read_vehicle_test): "
                    f"{test.kind} run, {len(test.data['time_s'])} samples")
    finally:
        if tmp.exists():
            tmp.unlink()
    return out, done
