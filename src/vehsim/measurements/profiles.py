"""Import profiles: how a rig file's channels, units and sign convention map onto vehsim's columns.

A profile is a TOML file (read with :mod:`tomllib`); shipped ones live in
``vehsim/data/profiles/*.toml`` (``ttc``, ``tydex``) and a user's own ``PROFILE.toml`` works the
same way::

    [profile]
    layout = "ttc"             # file layout: ttc, tydex, csv, mat or hdf5 (vehsim.measurements.importers)
    decimal = "."              # text layouts: "," for numbers written 1,5 (with delimiter = ";" in csv)
    group = ""                 # MAT/HDF5 only: the struct or group holding the channels
    convention = "sae"         # sign convention of the file (docs/conventions.md)
    min_speed_mps = 0.5        # rows slower than this are dropped (standstill), reported

    [channels]                 # vehsim column = {channel = NAME or [NAME, ...], unit = UNIT}
    vx_mps = {channel = "V", unit = "kph"}       # unit optional where the file states it
    Fz_N = {channel = "FZ"}
    time_s = {channel = "ET", unit = "s", optional = true}

    [sweeps]                   # how a sweep is recognised (docs/import.md)
    channel = ""               # a sweep-number channel, else runs at one load and speed level
    slip_angle_range_deg = 1.0
    slip_ratio_range = 0.02

    [set]                      # fixed columns (tire, snow, snow_depth_m, test); --set overrides
    tire = "nordic"

Every problem is a :class:`MeasurementError` naming the fix: unknown keys with the nearest
known one, unknown units listing the known ones.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path

from .. import units
from ..units import conversion_factor
from .conventions import CONVENTION_NAMES
from .decimals import check_separators
from .schema import MeasurementError, _suggest

__all__ = ["UNITS", "IMPORT_UNITS", "DIMENSIONLESS_SPELLINGS", "COLUMN_QUANTITY", "SETTABLE", "ChannelSpec",
           "Profile", "load_profile", "shipped_profiles", "unit_factor", "unit_conversion", "condition_quantity",
           "DEFAULT_HOLD"]

#: Unit factors per quantity: value in the vehsim column's unit = factor * value in the unit, for
#: every spelling of the one unit table (:mod:`vehsim.units`). The vehsim units are N, m/s, deg (the
#: ``slip_angle_deg`` column), 1 (slip), s and m.
_BASE_TARGET = {"force": "N", "speed": "m/s", "angle": "deg", "slip": "1", "time": "s", "length": "m"}
UNITS: dict[str, dict[str, float]] = {quantity: {spelling: conversion_factor(spelling, target, quantity)
                                                 for spelling in units.spellings(quantity)}
                                      for quantity, target in _BASE_TARGET.items()}

# ---- import-only unit spellings (issue 17), kept apart from UNITS above so that a shared unit table
# ---- (vehsim.units) can absorb them in one merge: rig and logger spellings, and the quantities of the
# ---- condition channels (pressure, temperature, moment, wheel speed, acceleration, dimensionless).
#: Spellings rig software writes for a dimensionless channel (TTC writes ``none``; the empty unit too).
DIMENSIONLESS_SPELLINGS = ("1", "-", "", "none", "unitless", "dimensionless", "SAE", "ratio", "fraction", "n/a",
                           "no unit", "--")
#: Rig and logger unit spellings and the condition quantities, merged into :data:`UNITS` below.
IMPORT_UNITS: dict[str, dict[str, float]] = {
    "force": {"lb": units.POUND_FORCE_N, "lbs": units.POUND_FORCE_N, "daN": 10.0},
    "speed": {"km/hr": 1 / 3.6, "ft/s": units.FOOT_M, "kn": 1852 / 3600},
    "angle": {"degree": 1.0, "degrees": 1.0, "mrad": 0.18 / math.pi},
    "slip": {s: 1.0 for s in DIMENSIONLESS_SPELLINGS},
    "time": {"sec": 1.0, "us": 1e-6, "min": 60.0},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "mbar": 100.0, "psi": 6894.757293168,
                 "psig": 6894.757293168},
    "temperature": {"degC": 1.0, "C": 1.0, "deg C": 1.0, "\u00b0C": 1.0, "K": 1.0, "degF": 5 / 9, "F": 5 / 9,
                    "deg F": 5 / 9, "\u00b0F": 5 / 9},
    "moment": {"Nm": 1.0, "N-m": 1.0, "N m": 1.0, "N*m": 1.0, "kNm": 1e3, "ft-lb": 1.3558179483314,
               "lb-ft": 1.3558179483314, "ft-lbf": 1.3558179483314, "lbf-ft": 1.3558179483314,
               "in-lb": 0.1129848290276, "lb-in": 0.1129848290276},
    "angular_speed": {"rad/s": 1.0, "rpm": 2 * math.pi / 60, "1/min": 2 * math.pi / 60, "deg/s": math.pi / 180,
                      "rps": 2 * math.pi},
    "acceleration": {"m/s^2": 1.0, "m/s2": 1.0, "m/s**2": 1.0, "g": 9.80665},
    "dimensionless": {s: 1.0 for s in DIMENSIONLESS_SPELLINGS} | {"%": 0.01, "percent": 0.01},
}
#: Offset of affine units (temperatures): value in the target unit = factor * value + offset.
UNIT_OFFSETS = {"temperature": {"K": -273.15, "degF": -32 * 5 / 9, "F": -32 * 5 / 9, "deg F": -32 * 5 / 9,
                                "\u00b0F": -32 * 5 / 9}}
IMPORT_TARGET_UNIT = {"pressure": "Pa", "temperature": "degC", "moment": "N m", "angular_speed": "rad/s",
                      "acceleration": "m/s^2", "dimensionless": "1"}
for _quantity, _table in IMPORT_UNITS.items():
    UNITS.setdefault(_quantity, {}).update({k: v for k, v in _table.items() if k not in UNITS.get(_quantity, {})})
# ---- end of the import-only unit spellings

#: The unit each quantity is converted to (vehsim's column units).
TARGET_UNIT = {**_BASE_TARGET, **IMPORT_TARGET_UNIT}
#: Quantity of every column a profile can map.
COLUMN_QUANTITY = {"Fx_N": "force", "Fy_N": "force", "Fz_N": "force", "vx_mps": "speed",
                   "slip_angle_deg": "angle", "slip_ratio": "slip", "time_s": "time", "snow_depth_m": "length"}
#: Quantity of a condition column (``[conditions]``) from the ending of its name; no known ending:
#: dimensionless.
SUFFIX_QUANTITY = {"_deg": "angle", "_Pa": "pressure", "_degC": "temperature", "_m": "length", "_Nm": "moment",
                   "_radps": "angular_speed", "_N": "force", "_mps": "speed", "_s": "time", "_mps2": "acceleration"}


def condition_quantity(name: str) -> str:
    """Quantity of a condition column from its name's ending (``camber_deg`` -> angle)."""
    return next((q for suffix, q in SUFFIX_QUANTITY.items() if name.endswith(suffix)), "dimensionless")


#: Columns of the vehsim format that must be mapped to a channel.
MAPPED_REQUIRED = ("vx_mps", "Fz_N", "slip_ratio", "slip_angle_deg", "Fx_N", "Fy_N")
#: Columns given per file (``--set`` or ``[set]``) rather than per sample.
SETTABLE = ("tire", "snow", "snow_depth_m", "test")
LAYOUTS = ("ttc", "tydex", "csv", "mat", "hdf5")

#: Tolerances within which an input counts as held during a sweep [vehsim units: N, m/s, deg, 1,
#: Pa]: ``[sweeps] hold`` overrides them per column (docs/import.md).
DEFAULT_HOLD = {"Fz_N": 150.0, "vx_mps": 0.5, "camber_deg": 0.3, "pressure_Pa": 5000.0, "slip_angle_deg": 0.3,
                "slip_ratio": 0.005}
_SWEEP_KEYS = ("channel", "slip_angle_range_deg", "slip_ratio_range", "hold", "min_sweep_rows",
               "combined_slip_angle_deg", "combined_slip_ratio")
_SECTIONS = {"profile": ("layout", "convention", "min_speed_mps", "description", "delimiter", "decimal", "group"),
             "channels": tuple(COLUMN_QUANTITY),
             "conditions": (),
             "responses": (),
             "sweeps": _SWEEP_KEYS,
             "set": SETTABLE}
_CHANNEL_KEYS = ("channel", "unit", "optional", "override")


def unit_factor(unit: str, quantity: str, what: str = "") -> tuple[str, float]:
    """The known unit ``unit`` of ``quantity`` (spelling as in :data:`UNITS`) and its factor.

    Matching ignores case and surrounding brackets (``[kN]``); an empty unit counts as ``1``
    for slips. Raises :class:`MeasurementError` listing the known units otherwise.
    """
    name, factor, _ = unit_conversion(unit, quantity, what)
    return name, factor


def unit_conversion(unit: str, quantity: str, what: str = "") -> tuple[str, float, float]:
    """``(name, factor, offset)`` of ``unit``: value in the vehsim unit = factor * value + offset.

    As :func:`unit_factor`; the offset is non-zero only for temperatures in K or degF. Every
    spelling of :data:`DIMENSIONLESS_SPELLINGS` (and the empty unit) is a slip or dimensionless unit.
    """
    table = UNITS[quantity]
    text = str(unit).strip()
    clean = text.strip("[]()").strip()
    if clean == "" and text in ("[-]", "(-)"):
        clean = "-"
    for name, factor in table.items():
        if name == clean or name.lower() == clean.lower():
            return name, factor, UNIT_OFFSETS.get(quantity, {}).get(name, 0.0)
    raise MeasurementError(f"{what}unknown {quantity} unit {unit!r}{_suggest(clean, list(table))}; known "
                           f"{quantity} units: {', '.join(table)}")


@dataclass(frozen=True)
class ChannelSpec:
    """Where one vehsim column comes from: channel name(s) (first found wins) and unit."""

    column: str
    channels: tuple[str, ...]
    unit: str | None = None
    optional: bool = False
    #: the profile's unit wins over the file's unit line (``override = true``)
    override: bool = False


@dataclass(frozen=True)
class Profile:
    """A validated import profile (see module docstring)."""

    name: str
    layout: str
    convention: str
    channels: dict[str, ChannelSpec]
    source: str = "<memory>"
    description: str = ""
    delimiter: str | None = None
    #: text layouts: the decimal separator, "." or "," (a file written ``1,5``)
    decimal: str = "."
    #: the MAT struct or HDF5 group holding the channels ("": the file's top level)
    group: str = ""
    min_speed_mps: float = 0.5
    sweep_channel: str = ""
    slip_angle_range_deg: float = 1.0
    slip_ratio_range: float = 0.02
    set: dict = field(default_factory=dict)
    #: condition columns (camber, pressure, temperatures, ...): name -> ChannelSpec
    conditions: dict = field(default_factory=dict)
    #: measured outputs of the tire besides Fx, Fy (moments, normalised forces, wheel speed, radii):
    #: kept as ``response_<name>`` columns, not used as residual variables
    responses: dict = field(default_factory=dict)
    #: held-input tolerances of the sweep segmentation (column -> tolerance, vehsim units)
    hold: dict = field(default_factory=lambda: dict(DEFAULT_HOLD))
    #: a sweep has at least this many rows
    min_sweep_rows: int = 20
    #: a slip-ratio sweep held at |slip angle| >= this is combined slip [deg]; a slip-angle
    #: sweep held at |slip ratio| >= ``combined_slip_ratio`` too
    combined_slip_angle_deg: float = 0.5
    combined_slip_ratio: float = 0.02


def shipped_profiles() -> dict[str, Path]:
    """Shipped profile name -> path (``vehsim/data/profiles/*.toml``)."""
    folder = files("vehsim") / "data" / "profiles"
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".toml")}


def _check_keys(table: dict, allowed, where: str, source: str):
    for key in table:
        if key not in allowed:
            raise MeasurementError(f"{source}: unknown key {key!r} in {where}{_suggest(key, list(allowed))}; "
                                   f"allowed: {', '.join(allowed)}")


def load_profile(name_or_path) -> Profile:
    """Load a shipped profile by name (``"ttc"``) or a ``PROFILE.toml`` path, and validate it."""
    shipped = shipped_profiles()
    text = str(name_or_path)
    if text in shipped:
        path = shipped[text]
    else:
        path = Path(text)
        if not path.exists():
            raise MeasurementError(f"no profile {text!r}{_suggest(text, list(shipped))}: give a shipped profile "
                                   f"({', '.join(sorted(shipped))}) or the path of a PROFILE.toml")
    source = str(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise MeasurementError(f"{source}: not valid TOML: {exc}") from None
    _check_keys(doc, _SECTIONS, "the profile (sections)", source)
    head = doc.get("profile", {})
    _check_keys(head, _SECTIONS["profile"], "[profile]", source)
    layout = head.get("layout")
    if layout not in LAYOUTS:
        raise MeasurementError(f"{source}: [profile] layout = {layout!r}"
                               f"{_suggest(str(layout), LAYOUTS)}; choose one of {', '.join(LAYOUTS)}")
    decimal = head.get("decimal", ".")
    if layout in ("ttc", "csv"):
        check_separators(decimal, head.get("delimiter") or ("\t" if layout == "ttc" else ","), f"{source}: [profile]")
    elif decimal != ".":
        raise MeasurementError(f"{source}: [profile] decimal = {decimal!r}: layout {layout!r} fixes its own number "
                               "format; decimal applies to the text layouts ttc and csv")
    convention = head.get("convention", "vehsim")
    if convention not in CONVENTION_NAMES:
        raise MeasurementError(f"{source}: [profile] convention = {convention!r}"
                               f"{_suggest(str(convention), CONVENTION_NAMES)}; choose one of "
                               f"{', '.join(CONVENTION_NAMES)}")
    raw_channels = doc.get("channels", {})
    _check_keys(raw_channels, _SECTIONS["channels"], "[channels]", source)
    channels = {column: _channel_spec(column, spec, COLUMN_QUANTITY[column], "channels", source, False)
                for column, spec in raw_channels.items()}
    conditions = {}
    for column, spec in doc.get("conditions", {}).items():
        if column in COLUMN_QUANTITY or column in SETTABLE:
            raise MeasurementError(f"{source}: [conditions] {column} is a vehsim column; map it in [channels]")
        conditions[column] = _channel_spec(column, spec, condition_quantity(column), "conditions", source, True)
    responses = {column: _channel_spec(column, spec, condition_quantity(column), "responses", source, True)
                 for column, spec in doc.get("responses", {}).items()}
    mapped = [n for spec in [*channels.values(), *conditions.values(), *responses.values()] for n in spec.channels]
    missing = [c for c in MAPPED_REQUIRED if c not in channels]
    if missing:
        raise MeasurementError(f"{source}: [channels] must map {', '.join(missing)} to the file's channel names")
    sweeps = doc.get("sweeps", {})
    _check_keys(sweeps, _SECTIONS["sweeps"], "[sweeps]", source)
    hold = dict(DEFAULT_HOLD)
    for column, tol in dict(sweeps.get("hold", {})).items():
        if not isinstance(tol, (int, float)) or not tol > 0:
            raise MeasurementError(f"{source}: [sweeps] hold {column} = {tol!r}: give a tolerance > 0 in the column's "
                                   f"vehsim unit")
        hold[column] = float(tol)
    del mapped
    fixed = doc.get("set", {})
    _check_keys(fixed, SETTABLE, "[set]", source)
    return Profile(name=path.stem, layout=layout, convention=convention, channels=channels, source=source,
                   description=str(head.get("description", "")), delimiter=head.get("delimiter"), decimal=decimal,
                   group=str(head.get("group", "")),
                   min_speed_mps=float(head.get("min_speed_mps", 0.5)),
                   sweep_channel=str(sweeps.get("channel", "")),
                   slip_angle_range_deg=float(sweeps.get("slip_angle_range_deg", 1.0)),
                   slip_ratio_range=float(sweeps.get("slip_ratio_range", 0.02)),
                   set={k: str(v) for k, v in fixed.items()}, conditions=conditions, responses=responses, hold=hold,
                   min_sweep_rows=int(sweeps.get("min_sweep_rows", 20)),
                   combined_slip_angle_deg=float(sweeps.get("combined_slip_angle_deg", 0.5)),
                   combined_slip_ratio=float(sweeps.get("combined_slip_ratio", 0.02)))


def _channel_spec(column, spec, quantity, section, source, optional_default) -> ChannelSpec:
    if isinstance(spec, str):
        spec = {"channel": spec}
    if not isinstance(spec, dict) or "channel" not in spec:
        raise MeasurementError(f"{source}: [{section}] {column} needs {{channel = \"NAME\", unit = \"UNIT\"}}")
    _check_keys(spec, _CHANNEL_KEYS, f"[{section}] {column}", source)
    names = spec["channel"]
    names = (names,) if isinstance(names, str) else tuple(str(n) for n in names)
    unit = spec.get("unit")
    if unit is not None:
        unit_factor(unit, quantity, f"{source}: [{section}] {column}: ")
    if spec.get("override") and unit is None:
        raise MeasurementError(f"{source}: [{section}] {column}: override = true needs the profile's unit")
    return ChannelSpec(column, names, unit, bool(spec.get("optional", optional_default)), bool(spec.get("override")))
