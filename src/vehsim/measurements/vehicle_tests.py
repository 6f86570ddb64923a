"""Vehicle test files: a manoeuvre's time series plus what a replay needs (inputs, conditions, car).

A vehicle test is a vehicle measurement file (:mod:`vehsim.measurements.vehicle`, docs/diagnosis.md
section 8) that also carries the run's inputs and conditions:

=============================  ========  ======================================================
column                         unit      meaning
=============================  ========  ======================================================
``torque_FL_Nm`` ... ``_RR_``  N m       net wheel torque, drive > 0, brake < 0
``brake_pressure_FL_bar`` ...  bar       brake line pressure (>= 0) instead of torques; the
                                         torque is ``-gain * pressure`` with the documented
                                         gain ``brake_gain_front_Nm_per_bar`` /
                                         ``brake_gain_rear_Nm_per_bar`` (or
                                         ``brake_gain_Nm_per_bar`` for both; no default:
                                         typical 15-30 N m/bar front, 8-15 rear)
``wheel_speed_FL_radps`` ...   rad/s     wheel spin speeds (optional, compared when present)
=============================  ========  ======================================================

Without torques or pressures the car coasts (coast-down, sine steer with the clutch open).

Conditions (tire set, snow type, snow depth, vehicle file) come from a header line in the CSV
(``# vehsim: tire=nordic snow=D7 snow_depth_m=0.025 vehicle=car.toml``; HDF5: the group
attribute ``vehsim`` with the same text) or from ``--set KEY=VALUE`` (a ``--set`` value wins
over the header). A relative ``vehicle=`` path is relative to the test file. Other header keys:
the brake gains above and ``noise_<column>=<std>`` (a signal's sensor noise, column units;
estimated from the data otherwise, :func:`~vehsim.measurements.vehicle.sensor_noise`).

Validation, as for rig files, with one error per problem saying how to fix it: columns and units
(:func:`~vehsim.measurements.vehicle.validate_vehicle_columns`), a time base without gaps (no
step longer than 5 times the median), torque signs (brake < 0: the speed must fall while the net
torque is negative), torques in N m (not kN m), pressures >= 0 in bar, wheel speeds in rad/s
(``R_e omega ~ speed``; rpm, deg/s and m/s are recognised), known tire set and snow type, a
snow depth >= 0 in metres.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from ..io.hdf5 import HDF5_SUFFIXES, read_hdf5
from ..snow import get_snow
from ..tires.params import TIRE_TYPES
from ..vehicle import VehicleParams, load_vehicle
from .condition import Condition
from .helpers import text_encoding
from .replay import ReplayInputs
from .schema import MeasurementError
from .vehicle import (BRAKE_PRESSURE_COLUMNS, HDF5_GROUP, TORQUE_COLUMNS, VehicleMeasurements, WHEEL_SPEED_COLUMNS,
                      initial_speed, read_vehicle_measurements, replayed_steer_deg, sensor_noise,
                      write_vehicle_measurements)

__all__ = ["VehicleTest", "read_vehicle_test", "parse_conditions", "vehicle_test_columns", "write_vehicle_test",
           "BRAKE_PRESSURE_COLUMNS", "WHEEL_SPEED_COLUMNS", "CONDITION_KEYS", "HEADER_PREFIX", "MIN_NOISE"]

#: Start of the header comment line carrying the run's conditions (``# vehsim: tire=nordic ...``).
HEADER_PREFIX = "vehsim:"
#: Condition keys of the header line / --set, and their types.
CONDITION_KEYS = {"tire": str, "snow": str, "snow_depth_m": float, "vehicle": str, "brake_gain_Nm_per_bar": float,
                  "brake_gain_front_Nm_per_bar": float, "brake_gain_rear_Nm_per_bar": float}
#: Smallest sensor noise used as a weight, per signal (column units): a noise-free synthetic
#: signal must not get an infinite weight.
MIN_NOISE = {"speed_mps": 1e-3, "ax_mps2": 5e-3, "ay_mps2": 5e-3, "yaw_rate_radps": 2e-4,
             **{c: 5e-3 for c in WHEEL_SPEED_COLUMNS}, "sideslip_deg": 1e-2}


def parse_conditions(text: str, source: str = "header") -> dict:
    """``KEY=VALUE`` words (the part after ``# vehsim:``, or ``--set`` values) -> typed dict."""
    out = {}
    for word in text.split():
        key, sep, value = word.partition("=")
        key = key.strip()
        if not sep or not value.strip():
            raise MeasurementError(f"{source}: {word!r} is not KEY=VALUE (e.g. snow_depth_m=0.025)")
        out.update(_typed(key, value.strip(), source))
    return out


def _typed(key, value, source):
    if key.startswith("noise_"):
        kind = float
    elif key in CONDITION_KEYS:
        kind = CONDITION_KEYS[key]
    else:
        close = difflib.get_close_matches(key, list(CONDITION_KEYS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise MeasurementError(f"{source}: unknown condition {key!r}{hint}; known: {', '.join(CONDITION_KEYS)}, "
                               "noise_<column>")
    if kind is float:
        try:
            number = float(value)
        except ValueError:
            raise MeasurementError(f"{source}: {key}={value!r} is not a number") from None
        if not np.isfinite(number) or number < 0:
            raise MeasurementError(f"{source}: {key}={value} must be a finite number >= 0")
        return {key: number}
    return {key: value}


def _header_conditions(path: Path) -> dict:
    if path.suffix.lower() in HDF5_SUFFIXES:
        with read_hdf5(path, MeasurementError, "vehicle test file") as f:
            text = f[HDF5_GROUP].attrs.get("vehsim", "") if HDF5_GROUP in f else ""
        text = text.decode() if isinstance(text, bytes) else str(text)
        return parse_conditions(text, f"{path}: attribute 'vehsim'")
    out = {}
    try:
        with open(path, encoding=text_encoding(path)) as f:
            for line in f:
                stripped = line.strip()
                if not stripped.startswith("#"):
                    break
                body = stripped.lstrip("#").strip()
                if body.startswith(HEADER_PREFIX):
                    out.update(parse_conditions(body[len(HEADER_PREFIX):], f"{path}: header line"))
    except UnicodeDecodeError:
        return {}           # read_vehicle_measurements says what is wrong with the file
    return out


def vehicle_test_columns(data: VehicleMeasurements, conditions: dict, source: str) -> np.ndarray | None:
    """Net wheel torques (4, n) [N m] from ``torque_*_Nm`` or ``brake_pressure_*_bar`` (or None: coasting),
    checked (module docstring)."""
    cols = data.columns
    has_torque = [c for c in TORQUE_COLUMNS if c in cols]
    has_pressure = [c for c in BRAKE_PRESSURE_COLUMNS if c in cols]
    if has_torque and has_pressure:
        raise MeasurementError(f"{source}: both torque_*_Nm and brake_pressure_*_bar columns; give one of them "
                               "(the net wheel torque already includes the brake)")
    for present, names, what in ((has_torque, TORQUE_COLUMNS, "torque"), (has_pressure, BRAKE_PRESSURE_COLUMNS,
                                                                            "brake pressure")):
        if present and len(present) < 4:
            missing = [c for c in names if c not in cols]
            raise MeasurementError(f"{source}: {what} columns {', '.join(missing)} are missing; give all four "
                                   "wheels (0 for a wheel without torque)")
    for c in has_torque + has_pressure:
        if not np.issubdtype(np.asarray(cols[c]).dtype, np.number) or not np.all(np.isfinite(cols[c])):
            raise MeasurementError(f"{source}: {c} has non-numeric or non-finite values; fix them or drop the rows")
    if has_pressure:
        p = np.array([cols[c] for c in BRAKE_PRESSURE_COLUMNS], float)
        if p.min() < -0.5:
            raise MeasurementError(f"{source}: brake pressure down to {p.min():.3g} bar; pressures are >= 0 (gauge "
                                   "pressure in bar)")
        if p.max() > 300:
            raise MeasurementError(f"{source}: brake pressure up to {p.max():.4g}: that looks like kPa or psi; give "
                                   "bar (1 bar = 100 kPa = 14.5 psi)")
        both = conditions.get("brake_gain_Nm_per_bar")
        front = conditions.get("brake_gain_front_Nm_per_bar", both)
        rear = conditions.get("brake_gain_rear_Nm_per_bar", both)
        if front is None or rear is None:
            raise MeasurementError(f"{source}: brake_pressure_*_bar needs the brake gain: add "
                                   "brake_gain_front_Nm_per_bar=.. brake_gain_rear_Nm_per_bar=.. (N m per bar; "
                                   "typical 15-30 front, 8-15 rear) to the '# vehsim:' line or --set")
        gain = np.array([front, front, rear, rear])[:, None]
        torque = -gain * np.maximum(p, 0.0)
    elif has_torque:
        torque = np.array([cols[c] for c in TORQUE_COLUMNS], float)
        peak = float(np.max(np.abs(torque)))
        ax = np.gradient(np.asarray(cols["speed_mps"], float), np.asarray(cols["time_s"], float))
        if 0 < peak < 5.0 and np.max(np.abs(ax)) > 1.0:
            raise MeasurementError(f"{source}: wheel torques reach only {peak:.3g} while the car accelerates at up to "
                                   f"{np.max(np.abs(ax)):.2g} m/s^2: that looks like kN m; give N m")
        if peak > 20000.0:
            raise MeasurementError(f"{source}: a wheel torque of {peak:.4g} N m is more than a car's wheel carries; "
                                   "give the net wheel torque in N m")
    else:
        return None
    _check_torque_sign(data, torque, source)
    return torque


def _check_torque_sign(data, torque, source):
    """The speed must fall while the net torque brakes: least-squares slope of the speed change over
    windows against the mean total torque must not be clearly negative."""
    t = np.asarray(data["time_s"], float)
    v = np.asarray(data["speed_mps"], float)
    total = torque.sum(axis=0)
    if np.ptp(total) < 50.0 or t.size < 20:
        return
    edges = np.linspace(0, t.size - 1, 11).astype(int)
    dv = np.array([(v[b] - v[a]) / (t[b] - t[a]) for a, b in zip(edges[:-1], edges[1:])])
    tq = np.array([total[a:b + 1].mean() for a, b in zip(edges[:-1], edges[1:])])
    if np.std(tq) == 0 or np.std(dv) == 0:
        return
    corr = float(np.corrcoef(tq, dv)[0, 1])
    if corr < -0.5:
        raise MeasurementError(f"{source}: the car speeds up where the wheel torques are most negative (correlation "
                               f"{corr:.2f}); the torque sign is flipped: drive > 0, brake < 0")


def _check_time_base(data, source):
    t = np.asarray(data["time_s"], float)
    dt = np.diff(t)
    step = float(np.median(dt))
    gaps = np.flatnonzero(dt > 5.0 * step)
    if gaps.size:
        k = gaps[0]
        raise MeasurementError(f"{source}: time gap of {dt[k]:.3g} s after t = {t[k]:.4g} s (row {k + 2}; the median "
                               f"step is {step:.3g} s); a replay needs continuous inputs: split the run there")


#: A wheel is free rolling where its net torque is below this [N m] (or 5 % of its peak): there
#: ``R_e omega ~ speed`` whatever the tire, so the unit check of the wheel speeds looks only there.
FREE_ROLLING_TORQUE_NM = 30.0


def free_rolling(data, torque, wheel: int) -> np.ndarray:
    """Samples where wheel ``wheel`` rolls freely: the car moves (> 2 m/s) and the wheel's net torque
    is below :data:`FREE_ROLLING_TORQUE_NM` or 5 % of its peak (every moving sample of a coasting run)."""
    moving = np.asarray(data["speed_mps"], float) > 2.0
    if torque is None:
        return moving
    tq = np.abs(torque[wheel])
    return moving & (tq <= max(FREE_ROLLING_TORQUE_NM, 0.05 * float(tq.max())))


def _check_wheel_speeds(data, radius_m, source, torque=None):
    """Wheel speeds in rad/s: the median of ``R_e omega / speed`` over the wheel's free-rolling
    samples (:func:`free_rolling`) must be near 1. A locked or spinning wheel (braking, drive-off)
    is far from 1 and is not a unit error, so those samples are not looked at; a run without free
    rolling samples is checked on the 90th percentile of the ratio over the moving ones (the
    fastest turning, nearest to free rolling under braking)."""
    present = [c for c in WHEEL_SPEED_COLUMNS if c in data.columns]
    if not present:
        return
    if len(present) < 4:
        missing = [c for c in WHEEL_SPEED_COLUMNS if c not in data.columns]
        raise MeasurementError(f"{source}: wheel speed columns {', '.join(missing)} are missing; give all four or none")
    v = np.asarray(data["speed_mps"], float)
    moving = v > 2.0
    if not moving.any():
        return
    for i, c in enumerate(present):
        w = np.asarray(data[c], float)
        if not np.all(np.isfinite(w)):
            raise MeasurementError(f"{source}: {c} has non-finite values")
        free = free_rolling(data, torque, i)
        if free.sum() >= 5:
            ratio, where = float(np.median(radius_m * w[free] / v[free])), "free-rolling"
        else:
            ratio, where = float(np.percentile(radius_m * w[moving] / v[moving], 90)), "moving (90th percentile)"
        if 0.7 <= ratio <= 1.3:
            continue
        hints = {60 / (2 * np.pi): "rpm (rad/s = rpm * 2 pi / 60)", 180 / np.pi: "deg/s (convert to rad/s)",
                 1.0 / radius_m: "m/s (divide by the rolling radius)"}
        hint = next((h for k, h in hints.items() if 0.8 * k <= ratio <= 1.25 * k), None)
        if ratio < 0:
            hint = "a mirrored sign (forward rolling is > 0)"
        raise MeasurementError(f"{source}: {c} times the rolling radius is {ratio:.3g} x the speed on its {where} "
                               "samples (should be ~1)"
                               + (f": that looks like {hint}" if hint else "; give rad/s of the wheel spin"))


#: A braking run is replayed until the measured speed first falls below this [m/s]: the replay has
#: no stop event (so it runs on LSODA's Fortran loop and its residual is smooth in the parameters).
STOP_SPEED_MPS = 1.0


def _until_standstill(data, torque):
    """The rows before the measured speed first falls below :data:`STOP_SPEED_MPS` (all rows if it
    never does, or the run does not brake)."""
    if torque is None or torque.sum(axis=0).min() >= 0:
        return data, torque
    v = np.asarray(data["speed_mps"], float)
    below = np.flatnonzero(v < STOP_SPEED_MPS)
    if below.size == 0 or below[0] < 10:
        return data, torque
    end = int(below[0])
    cols = {k: np.asarray(c)[:end] for k, c in data.columns.items()}
    return VehicleMeasurements(cols, data.source, data.excluded, data.conversions), torque[:, :end]


@dataclass(frozen=True, eq=False)
class VehicleTest:
    """One validated vehicle test: time series, inputs, conditions, the car, sensor noise.

    Attributes
    ----------
    data : VehicleMeasurements
    torque : ndarray (4, n) or None
        Net wheel torques [N m] (None: coasting).
    condition : vehsim.measurements.condition.Condition
        Tire set, snow type, snow depth [m].
    vehicle : VehicleParams
    noise : dict
        Sensor noise (std) of each compared signal, column units.
    name : str
    """

    data: VehicleMeasurements
    torque: np.ndarray | None
    condition: tuple
    vehicle: object
    noise: dict
    name: str
    conditions: dict = field(default_factory=dict)

    def __len__(self):
        return len(self.data)

    @property
    def time(self) -> np.ndarray:
        return self.data["time_s"] - self.data["time_s"][0]

    @property
    def compared(self) -> list[str]:
        """The columns the replay is compared on (:data:`~vehsim.measurements.replay.COMPARED_SIGNALS`)."""
        return self.data.compared

    @property
    def kind(self) -> str:
        """``"braking"``, ``"driving"``, ``"steering"`` or ``"coast-down"`` (for reports)."""
        if np.std(self.data["steer_deg"]) > 0.3:
            return "steering"
        if self.torque is not None and self.torque.sum(axis=0).min() < -100:
            return "braking"
        if self.torque is not None and self.torque.sum(axis=0).max() > 100:
            return "driving"
        return "coast-down"

    @cached_property
    def maneuver(self):
        return ReplayInputs.from_series(self.data["time_s"], replayed_steer_deg(self.data["steer_deg"]), self.torque,
                                        initial_speed_mps=initial_speed(self.data))


def read_vehicle_test(path, overrides=None, *, noise=None, exclude_invalid: bool = False, convention: str = "vehsim",
                      check_convention: bool = True) -> VehicleTest:
    """Read, validate and complete one vehicle test (module docstring).

    Parameters
    ----------
    path : str or Path
        CSV or HDF5 vehicle test.
    overrides : mapping or str, optional
        Conditions that win over the header (``--set``), e.g. ``{"snow_depth_m": 0.01}``.
    noise : mapping, optional
        Sensor noise per compared column (column units); wins over ``noise_*`` header keys and the
        estimate from the data.

    Raises
    ------
    MeasurementError
        Naming the problem and its fix.
    """
    path = Path(path)
    data = read_vehicle_measurements(path, exclude_invalid=exclude_invalid, convention=convention,
                                     check_convention=check_convention)
    source = str(path)
    conditions = _header_conditions(path)
    if isinstance(overrides, str):
        overrides = parse_conditions(overrides, "--set")
    conditions.update(overrides or {})
    missing = [k for k in ("tire", "snow", "snow_depth_m") if k not in conditions]
    if missing:
        raise MeasurementError(f"{source}: no {', '.join(missing)} given; add a header line '# vehsim: tire=nordic "
                               "snow=D7 snow_depth_m=0.025' to the file or pass --set KEY=VALUE")
    if conditions["tire"] not in TIRE_TYPES:
        raise MeasurementError(f"{source}: unknown tire={conditions['tire']!r}; known tire sets: "
                               f"{', '.join(TIRE_TYPES)}")
    try:
        get_snow(conditions["snow"])
    except (KeyError, ValueError) as exc:
        raise MeasurementError(f"{source}: snow={conditions['snow']!r}: {str(exc).strip(chr(39))}") from None
    if conditions["snow_depth_m"] > 0.5:
        raise MeasurementError(f"{source}: snow_depth_m={conditions['snow_depth_m']:g} is more than 0.5 m: give the "
                               "depth in metres (25 mm = 0.025)")
    vehicle = VehicleParams()
    if conditions.get("vehicle"):
        vpath = Path(conditions["vehicle"])
        if not vpath.is_absolute() and not vpath.exists():
            vpath = path.parent / vpath
        try:
            vehicle = load_vehicle(vpath)
        except (FileNotFoundError, ValueError) as exc:
            raise MeasurementError(f"{source}: {exc}") from None
    _check_time_base(data, source)
    torque = vehicle_test_columns(data, conditions, source)
    data, torque = _until_standstill(data, torque)
    _check_wheel_speeds(data, vehicle.wheel_radius_m, source, torque)
    estimated = {}
    for c in data.compared:
        given = (noise or {}).get(c, conditions.get(f"noise_{c}"))
        estimated[c] = max(float(given) if given is not None else sensor_noise(data[c]), MIN_NOISE[c])
    condition = Condition(conditions["tire"], conditions["snow"], float(conditions["snow_depth_m"]))
    return VehicleTest(data, torque, condition, vehicle, estimated, path.name, conditions)


def write_vehicle_test(path, columns: dict, conditions: dict, comment: str | None = None):
    """Write a vehicle test CSV/HDF5 with its ``# vehsim:`` condition line (and ``comment`` lines)."""
    line = HEADER_PREFIX + " " + " ".join(f"{k}={v}" for k, v in conditions.items())
    if re.search(r"\s", "".join(str(v) for v in conditions.values())):
        raise ValueError("condition values must not contain spaces")
    path = Path(path)
    if path.suffix.lower() in HDF5_SUFFIXES:
        import h5py  # lazy: h5py only for HDF5 files
        write_vehicle_measurements(path, VehicleMeasurements(columns, path.name), comment=comment)
        with h5py.File(path, "a") as f:
            f[HDF5_GROUP].attrs["vehsim"] = line[len(HEADER_PREFIX):].strip()
        return path
    return write_vehicle_measurements(path, VehicleMeasurements(columns, path.name),
                                      comment=line + ("\n" + comment if comment else ""))
