"""Readers for rig-file layouts vehsim did not write, and their conversion to the vehsim format.

Layouts (``[profile] layout`` of :mod:`vehsim.measurements.profiles`):

* ``ttc``: delimited text (tab by default), line 1 a title, line 2 the channel names, line 3 the
  units, then data (Tire Test Consortium / Calspan TIRF style).
* ``tydex``: TYDEX 1.3 ``.tdx``: ``**MEASURCHANNELS`` lines ``NAME description UNIT FACTOR``
  (physical value = stored value * FACTOR), ``**MEASURDATA`` rows of numbers, ``**CONSTANTS``
  lines ``NAME description UNIT VALUE`` (usable as channels that hold one value), ``**END``.
* ``csv``: a header line of channel names, then data; units from the profile only.

:func:`import_rig_file` maps the profile's channels onto vehsim's columns, converts units, signs
and the slip definition, drops standstill rows, recognises each sweep's test and validates the
result with :func:`vehsim.measurements.validate_columns`; every step is listed in
:attr:`ImportResult.conversions`.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .conventions import get_convention, kappa_to_practical_slip
from .profiles import COLUMN_QUANTITY, SETTABLE, TARGET_UNIT, Profile, unit_factor
from .schema import (REQUIRED_COLUMNS, MeasurementError, TireMeasurements, _level_ids, _parse_numeric,
                     _suggest, validate_columns)

__all__ = ["RigChannels", "read_ttc", "read_tydex", "read_csv_channels", "read_rig_file", "ImportResult",
           "import_rig_file"]


@dataclass(frozen=True)
class RigChannels:
    """Channels read from a rig file: name -> values (float, or str for text) and name -> unit
    (``None`` where the file does not say)."""

    values: dict
    units: dict
    source: str
    notes: tuple[str, ...] = ()


def _numeric_or_text(values):
    numeric, bad = _parse_numeric(np.asarray(values, dtype=str))
    return numeric if not bad.any() else np.char.strip(np.asarray(values, dtype=str))


def read_ttc(path, delimiter: str | None = None) -> RigChannels:
    """Read a TTC-style text file: title line, channel-name line, unit line, data (tab-separated)."""
    path = Path(path)
    lines = [line.rstrip("\r\n") for line in path.read_text(encoding="utf-8-sig").splitlines()]
    lines = [line for line in lines if line.strip()]
    if len(lines) < 4:
        raise MeasurementError(f"{path}: a TTC file has a title line, a channel-name line, a unit line and data; "
                               f"found {len(lines)} non-empty line(s)")
    sep = delimiter or "\t"

    def split(line):
        return [f.strip() for f in (line.split(sep) if sep != " " else line.split())]

    names, units = split(lines[1]), split(lines[2])
    if units and all(_is_number(u) for u in units if u) and any(units):
        raise MeasurementError(f"{path}: line 3 holds numbers, not the units of the channels of line 2: a TTC file "
                               "has a title line, a channel-name line and a unit line (s, kph, N, ...) before the "
                               "data; add the unit line, or read the file with a profile of layout \"csv\" that "
                               "gives each channel's unit (docs/import.md)")
    _refuse_duplicates(names, path, "line 2")
    if len(units) != len(names):
        raise MeasurementError(f"{path}: line 3 has {len(units)} units for the {len(names)} channels of line 2 "
                               f"(is the file {'tab' if sep == chr(9) else repr(sep)}-separated?)")
    rows = [split(line) for line in lines[3:]]
    bad = [i + 4 for i, r in enumerate(rows) if len(r) != len(names)]
    if bad:
        raise MeasurementError(f"{path}: lines {bad[:12]} have a different number of fields than the "
                               f"{len(names)} channels of line 2")
    values = {n: _numeric_or_text([r[j] for r in rows]) for j, n in enumerate(names)}
    return RigChannels(values, dict(zip(names, units)), str(path), (f"title: {lines[0].strip()}",))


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
    for number, line in enumerate(path.read_text(encoding="utf-8-sig", errors="replace").splitlines(), start=1):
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


def read_csv_channels(path, delimiter: str | None = None) -> RigChannels:
    """Read a delimited file with one header line of channel names (units from the profile)."""
    path = Path(path)
    with open(path, newline="", encoding="utf-8-sig") as f:
        rows = [r for r in csv.reader((ln for ln in f if not ln.lstrip().startswith("#")),
                                      delimiter=delimiter or ",") if r]
    if len(rows) < 2:
        raise MeasurementError(f"{path}: expected a header line of channel names and data rows")
    names = [h.strip() for h in rows[0]]
    _refuse_duplicates(names, path, "the header")
    bad = [i + 2 for i, r in enumerate(rows[1:]) if len(r) != len(names)]
    if bad:
        raise MeasurementError(f"{path}: rows {bad[:12]} have a different number of fields than the header")
    values = {n: _numeric_or_text([r[j] for r in rows[1:]]) for j, n in enumerate(names)}
    return RigChannels(values, {n: None for n in names}, str(path))


def read_rig_file(path, profile: Profile) -> RigChannels:
    """Read ``path`` with the reader of ``profile.layout``."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"rig file {path} does not exist")
    if profile.layout == "ttc":
        return read_ttc(path, profile.delimiter)
    if profile.layout == "tydex":
        return read_tydex(path)
    return read_csv_channels(path, profile.delimiter)


@dataclass(frozen=True)
class ImportResult:
    """Imported measurements (vehsim format, validated) and every conversion made, in order."""

    data: TireMeasurements
    conversions: tuple[str, ...]


def _fmt_factor(factor: float) -> str:
    for name, value in (("/3.6", 1 / 3.6), ("* 180/pi", 180 / np.pi), ("/100", 0.01), ("* 1000", 1e3),
                        ("/1000", 1e-3)):
        if np.isclose(factor, value, rtol=1e-12):
            return name
    return f"* {factor:.10g}"


def _sweeps(Fz, vx, sweep_channel):
    """Sweep id per row: the sweep channel, else runs of consecutive rows at one load and speed level."""
    if sweep_channel is not None:
        key = np.asarray(sweep_channel).astype(str)
    else:
        key = np.char.add(_level_ids(np.abs(Fz)).astype(str),
                          np.char.add("|", _level_ids(np.abs(vx), abs_gap=0.05).astype(str)))
    change = np.concatenate([[True], key[1:] != key[:-1]])
    return np.cumsum(change) - 1


def import_rig_file(path, profile: Profile, settings: dict | None = None) -> ImportResult:
    """Convert a rig file to vehsim's format with ``profile``; ``settings`` are ``--set`` values.

    Parameters
    ----------
    path : str or Path
        The rig file.
    profile : Profile or str
        From :func:`vehsim.measurements.profiles.load_profile`, or what it takes: a shipped
        profile's name (``"ttc"``) or a ``PROFILE.toml`` path.
    settings : mapping, optional
        Fixed columns ``tire``, ``snow``, ``snow_depth_m`` and optionally ``test`` (overriding the
        per-sweep recognition); they override the profile's ``[set]``.

    Returns
    -------
    ImportResult
        The validated :class:`TireMeasurements` (with a ``sweep`` column and the file's other
        channels as extra columns) and the list of conversions.
    """
    if isinstance(profile, (str, Path)):
        from .profiles import load_profile
        profile = load_profile(profile)       # an unknown name: "no profile 'ttx' (did you mean 'ttc'?)"
    elif not isinstance(profile, Profile):
        raise TypeError(f"profile must be a Profile, a shipped profile name or a PROFILE.toml path, "
                        f"got {type(profile).__name__}")
    settings = {**profile.set, **{k: str(v) for k, v in (settings or {}).items()}}
    for key in settings:
        if key not in SETTABLE:
            raise MeasurementError(f"unknown --set {key}{_suggest(key, SETTABLE)}; settable: {', '.join(SETTABLE)}")
    rig = read_rig_file(path, profile)
    source = rig.source
    conv = get_convention(profile.convention)
    done: list[str] = [f"read {source} as {profile.layout} with profile {profile.name} ({conv.title})"]
    done += list(rig.notes)
    n = len(next(iter(rig.values.values())))
    cols: dict[str, np.ndarray] = {}
    used = set()
    sign = {"Fz_N": conv.fz_sign, "Fy_N": conv.fy_sign, "slip_angle_deg": conv.alpha_sign, "Fx_N": conv.fx_sign}
    for column, spec in profile.channels.items():
        channel = next((c for c in spec.channels if c in rig.values), None)
        if channel is None:
            if spec.optional:
                continue
            others = [c for c in rig.values if c not in used]
            near = _suggest(spec.channels[0], others)
            raise MeasurementError(f"{source}: channel {' or '.join(map(repr, spec.channels))} for {column} is not in "
                                   f"the file{near}; channels found: {', '.join(rig.values)}. Fix the profile's "
                                   f"[channels] {column}")
        used.add(channel)
        quantity = COLUMN_QUANTITY[column]
        file_unit = rig.units.get(channel)
        unit = spec.unit if spec.unit is not None else file_unit
        if unit is None:
            raise MeasurementError(f"{source}: the file gives no unit for {channel}; set it in the profile: "
                                   f"[channels] {column} = {{channel = \"{channel}\", unit = \"...\"}}")
        try:
            unit, factor = unit_factor(unit, quantity, f"{source}: channel {channel} ({column}): ")
        except MeasurementError as exc:
            if profile.layout != "tydex" or spec.unit is not None:
                raise
            raise MeasurementError(f"{exc}. In TYDEX the unit is the word before the conversion factor on the "
                                   f"channel's **MEASURCHANNELS line: if it is blank there, the description's last "
                                   f"word is read instead; write the unit (e.g. km/h), or give it in a profile: "
                                   f"[channels] {column} = {{channel = \"{channel}\", unit = \"...\"}}") from None
        if spec.unit is not None and file_unit not in (None, ""):
            file_name, file_factor = unit_factor(file_unit, quantity, f"{source}: channel {channel}: ")
            if file_factor != factor:
                raise MeasurementError(f"{source}: the profile says {channel} is in {unit}, the file says "
                                       f"{file_unit}; fix the profile's [channels] {column} unit")
        values = np.asarray(rig.values[channel])
        if values.dtype.kind not in "fiu":
            raise MeasurementError(f"{source}: channel {channel} ({column}) holds text, not numbers")
        values = values.astype(float) * factor
        expr = channel if factor == 1 else f"{channel} {_fmt_factor(factor)}"
        parts = [f"{unit} -> {TARGET_UNIT[quantity]} ({_fmt_factor(factor)})"] if factor != 1 else [unit]
        s = sign.get(column, 1.0)
        if s < 0:
            values = -values
            expr = f"-{expr}" if factor == 1 else f"-({expr})"
            why = {"Fz_N": "z down", "Fy_N": "y axis reversed",
                   "slip_angle_deg": "y axis reversed" if conv.fy_sign < 0 else "alpha sign reversed"}.get(column, "")
            parts.append(f"{conv.title.split(' (')[0]} ({why}) -> vehsim")
        if column == "slip_ratio" and conv.kappa_slip:
            values = kappa_to_practical_slip(values)
            parts.append("SAE/ISO slip ratio kappa -> Eq. (4.3) slip (braking: kappa, traction: kappa/(1+kappa))")
            expr = f"s({expr})"
        cols[column] = values
        done.append(f"{channel}: {', '.join(parts)}: {column} = {expr}")

    keep = np.ones(n, dtype=bool)
    finite = np.all([np.isfinite(cols[c]) for c in ("vx_mps", "Fz_N", "slip_ratio", "slip_angle_deg")], axis=0)
    if (~finite).any():
        done.append(f"dropped {int((~finite).sum())} rows with a missing speed, load or slip "
                    f"(rows {', '.join(str(i + 1) for i in np.flatnonzero(~finite)[:12])}"
                    f"{' ...' if (~finite).sum() > 12 else ''})")
        keep &= finite
    with np.errstate(invalid="ignore"):
        standstill = keep & (np.abs(cols["vx_mps"]) < profile.min_speed_mps)
    if standstill.any():
        done.append(f"dropped {int(standstill.sum())} rows with |V| < {profile.min_speed_mps:g} m/s (standstill)")
        keep &= ~standstill
    if not keep.any():
        raise MeasurementError(f"{source}: no rows left after dropping standstill and incomplete rows")
    sweep_values = None
    if profile.sweep_channel:
        if profile.sweep_channel not in rig.values:
            raise MeasurementError(f"{source}: sweep channel {profile.sweep_channel!r} is not in the file"
                                   f"{_suggest(profile.sweep_channel, list(rig.values))}")
        sweep_values = np.asarray(rig.values[profile.sweep_channel])[keep]
    cols = {k: v[keep] for k, v in cols.items()}
    extra = {name: np.asarray(v)[keep] for name, v in rig.values.items()
             if name not in used and name not in REQUIRED_COLUMNS and name != "sweep"}
    sweeps = _sweeps(cols["Fz_N"], cols["vx_mps"], sweep_values)

    test = np.full(len(sweeps), "", dtype=object)
    if "test" in settings:
        test[:] = settings["test"]
        done.append(f"test = {settings['test']} for every row (--set test)")
    else:
        dropped_sweeps, counts = [], {"lateral": 0, "longitudinal": 0}
        rows_index = np.flatnonzero(keep) + 1
        for k in np.unique(sweeps):
            rows = sweeps == k
            angle_range = np.ptp(cols["slip_angle_deg"][rows])
            slip_range = np.ptp(cols["slip_ratio"][rows])
            lateral = angle_range >= profile.slip_angle_range_deg
            longitudinal = slip_range >= profile.slip_ratio_range
            if lateral != longitudinal:
                kind = "lateral" if lateral else "longitudinal"
                test[rows] = kind
                counts[kind] += 1
            else:
                what = "both slip angle and slip ratio (combined slip)" if lateral else "neither slip angle nor slip"
                first, last = rows_index[rows][0], rows_index[rows][-1]
                dropped_sweeps.append(f"rows {first}-{last} ({int(rows.sum())} rows): varies {what}")
        done.append(f"recognised {counts['lateral']} lateral and {counts['longitudinal']} longitudinal sweep(s): "
                    f"slip angle range >= {profile.slip_angle_range_deg:g} deg -> lateral, slip ratio range >= "
                    f"{profile.slip_ratio_range:g} -> longitudinal")
        if dropped_sweeps:
            done.append(f"dropped {len(dropped_sweeps)} sweep(s) that are neither test (pass --set test=... to keep "
                        f"them): " + "; ".join(dropped_sweeps))
        ok = test != ""
        cols = {k: v[ok] for k, v in cols.items()}
        extra = {k: v[ok] for k, v in extra.items()}
        sweeps, test = sweeps[ok], test[ok]
        if not ok.any():
            raise MeasurementError(f"{source}: no sweep is a longitudinal or lateral test; pass --set test=longitudinal "
                                   f"or --set test=lateral")
    for key in ("tire", "snow", "snow_depth_m"):
        if key not in settings and key not in cols:
            example = {"tire": "nordic", "snow": "D7", "snow_depth_m": "0.025"}[key]
            raise MeasurementError(f"{source}: the file does not say the {key.replace('_m', '')}; pass --set "
                                   f"{key}={example} (profile {profile.name} has no [set] {key})")
    m = len(sweeps)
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
    raw["sweep"] = sweeps.astype(float)
    raw.update({k: v for k, v in cols.items() if k not in raw})
    raw.update(extra)
    if extra:
        done.append(f"kept {len(extra)} other channel(s) as extra columns: {', '.join(extra)}")
    try:
        data = validate_columns(raw, source)
    except MeasurementError as exc:    # `vehsim import` converts every row; it has no --exclude-invalid
        text = str(exc).replace("Fix them, or exclude them with exclude_invalid=True (CLI: --exclude-invalid); "
                                "the report then lists every excluded row",
                                "Fix those rows in the rig file (or the --set value that fills them); vehsim import "
                                "converts every row, it excludes none")
        raise MeasurementError(text) from None
    done.append(f"{len(data)} of {n} rows imported")
    return ImportResult(data, tuple(done))
