"""Vehicle-level measurements: a manoeuvre's time series, compared with simulations of tire models.

Format (CSV, or HDF5 group ``/vehicle_measurements`` with one dataset per column), one row per
sample, header names exactly:

=================  ========  ==========================================================
column             unit      meaning
=================  ========  ==========================================================
``time_s``         s         time, strictly increasing
``speed_mps``      m/s       speed of the centre of gravity
``steer_deg``      deg       front road-wheel angle (steering-wheel angle / ratio)
``ay_mps2``        m/s^2     lateral acceleration, body axes (ISO 8855, left positive)
``yaw_rate_radps`` rad/s     yaw rate (counter-clockwise from above positive)
=================  ========  ==========================================================

Optional columns compared when present: ``ax_mps2`` [m/s^2], ``sideslip_deg`` [deg]. Other
columns are kept. The measured steer (and, when all four are measured, the wheel torques
``torque_<wheel>_Nm``) is replayed by :func:`measured_replay`, vehsim's one replay
(:class:`~vehsim.measurements.replay.ReplayInputs`, compiled; without torques the car coasts from
the measured initial speed, as in the thesis's sine-steer runs; a braking run ends at standstill);
every compared signal (:data:`~vehsim.measurements.replay.COMPARED_SIGNALS`) is then compared with
the simulation of each tire model on the measured time base.

The axes are ISO 8855 (y left, yaw counter-clockwise positive, steer positive to the left);
``convention="sae"`` converts an SAE J670 file (y right, z down), and mirrored signals or wrong
units are caught from ``ay ~ v r`` (:func:`vehsim.measurements.conventions.check_vehicle_convention`).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io.hdf5 import HDF5_SUFFIXES, missing_group, read_hdf5
from ..plots import save_figure
from ..tires import make_tire
from ..vehicle import simulate
from ..vehicle.params import WHEELS
from .column_names import match_columns
from .containers import foreign_container
from .conventions import check_vehicle_convention, vehicle_to_vehsim
from .io import atomic_path, read_csv_columns
from .replay import ReplayInputs, compared_columns, simulated_signal
from .schema import MeasurementError, _parse_numeric, _rows_text, _suggest

__all__ = ["VEHICLE_COLUMNS", "OPTIONAL_VEHICLE_COLUMNS", "VehicleMeasurements", "read_vehicle_measurements",
           "write_vehicle_measurements", "measured_replay", "compare_vehicle", "VehicleComparison",
           "plot_vehicle_comparison"]

#: Columns every vehicle-measurement file must have -> unit.
VEHICLE_COLUMNS = {"time_s": "s", "speed_mps": "m/s", "steer_deg": "deg", "ay_mps2": "m/s^2",
                   "yaw_rate_radps": "rad/s"}
#: Columns compared when present -> unit.
OPTIONAL_VEHICLE_COLUMNS = {"ax_mps2": "m/s^2", "sideslip_deg": "deg"}
#: Measured inputs replayed when present: net wheel torque per wheel (drive > 0, brake < 0) [N m].
TORQUE_COLUMNS = {f"torque_{w}_Nm": "N m" for w in WHEELS}
#: Brake-line pressure per wheel [bar], converted to brake torque with the file's gain.
BRAKE_PRESSURE_COLUMNS = {f"brake_pressure_{w}_bar": "bar" for w in WHEELS}
#: Optional measured wheel spin speeds [rad/s], compared with the replay.
WHEEL_SPEED_COLUMNS = {f"wheel_speed_{w}_radps": "rad/s" for w in WHEELS}
HDF5_GROUP = "vehicle_measurements"

@dataclass(frozen=True, eq=False)
class VehicleMeasurements:
    """Validated manoeuvre time series (see module docstring); ``columns`` name -> ndarray."""

    columns: dict
    source: str = "<memory>"
    excluded: dict = field(default_factory=dict)
    conversions: tuple = ()

    def __getitem__(self, name):
        return self.columns[name]

    def __len__(self):
        return len(self.columns["time_s"])

    def __contains__(self, name):
        return name in self.columns

    def __iter__(self):
        """The column names (as a pandas DataFrame: ``len`` counts rows, iteration and ``in`` columns)."""
        return iter(self.columns)

    @property
    def compared(self) -> list[str]:
        """The columns a replay is compared on (:data:`~vehsim.measurements.replay.COMPARED_SIGNALS`)."""
        return compared_columns(self.columns)


def validate_vehicle_columns(raw: dict, source: str = "<memory>", *, exclude_invalid: bool = False,
                             convention: str = "vehsim", check_convention: bool = True):
    """Check manoeuvre time series against the format; raise :class:`MeasurementError` naming fixes.

    Parameters
    ----------
    raw : mapping
        Column name -> values.
    source : str
        Name used in messages.
    exclude_invalid : bool
        Exclude rows with non-numeric values (listed in ``.excluded``) instead of raising.
    convention : {"vehsim", "sae", "iso", "adapted-iso"}
        Axes of the file: ``sae`` (y right, z down) flips ``ay_mps2``, ``yaw_rate_radps``,
        ``steer_deg`` and ``sideslip_deg``; the others equal vehsim's ISO 8855 vehicle axes.
    check_convention : bool
        Check signs and units with ``ay ~ v r`` and ``d(speed)/dt ~ ax``
        (:func:`vehsim.measurements.conventions.check_vehicle_convention`).
    """
    raw = match_columns(raw, [*VEHICLE_COLUMNS, *OPTIONAL_VEHICLE_COLUMNS, *TORQUE_COLUMNS, *BRAKE_PRESSURE_COLUMNS,
                              *WHEEL_SPEED_COLUMNS], source)      # torque_fl_nm is torque_FL_Nm
    missing = [c for c in VEHICLE_COLUMNS if c not in raw]
    if missing:
        others = [h for h in raw if h not in VEHICLE_COLUMNS]
        parts = [f"{m!r}{_suggest(m, others)}" for m in missing]
        raise MeasurementError(f"{source}: missing column(s) {', '.join(parts)}; vehicle measurements need "
                               f"{','.join(VEHICLE_COLUMNS)} (optional {','.join(OPTIONAL_VEHICLE_COLUMNS)})")
    raw, conversions = vehicle_to_vehsim(raw, convention)
    cols, bad_rows = {}, {}
    for name, values in raw.items():
        numeric, bad = _parse_numeric(values)
        if name in VEHICLE_COLUMNS or name in OPTIONAL_VEHICLE_COLUMNS:
            bad = bad | ~np.isfinite(numeric)
            if bad.any():
                bad_rows[f"{name} is not a finite number"] = bad
        cols[name] = numeric if not (_parse_numeric(values)[1].any()) else np.asarray(values).astype(str)
    n = len(cols["time_s"])
    if bad_rows and not exclude_invalid:
        lines = [f"{k}: rows {_rows_text(np.flatnonzero(v) + 1)}" for k, v in bad_rows.items()]
        raise MeasurementError(f"{source}: invalid rows:\n  " + "\n  ".join(lines) +
                               "\nFix them, or exclude them with --exclude-invalid (Python: exclude_invalid=True; listed in "
                               ".excluded)")
    ok = ~np.any(list(bad_rows.values()), axis=0) if bad_rows else np.ones(n, dtype=bool)
    cols = {k: v[ok] for k, v in cols.items()}
    t = cols["time_s"]
    errors = []
    if t.size < 3:
        errors.append("fewer than 3 valid samples")
    elif np.any(np.diff(t) <= 0):
        rows = np.flatnonzero(np.diff(t) <= 0) + 2
        errors.append(f"time_s must increase strictly; it does not at rows {_rows_text(rows)}")
    if t.size and not cols["speed_mps"][0] > 0:
        errors.append(f"speed_mps must be > 0 at the start (got {cols['speed_mps'][0]:.3g}); the replay "
                      "starts from the measured speed")
    steer = np.abs(cols["steer_deg"])
    if t.size and 0 < steer.max() < 0.2 and np.max(np.abs(cols["yaw_rate_radps"])) > 0.05:
        errors.append(f"steer_deg stays within +-{steer.max():.3g} while the car yaws at up to "
                      f"{np.max(np.abs(cols['yaw_rate_radps'])):.2g} rad/s: that looks like radians; convert to degrees")
    if t.size and steer.max() >= 45:
        errors.append(f"steer_deg reaches {steer.max():.3g}: give the road-wheel angle (steering-wheel angle "
                      "divided by the steering ratio), |steer| < 45 deg")
    if errors:
        raise MeasurementError(f"{source}:\n  " + "\n  ".join(errors))
    if check_convention:
        check_vehicle_convention(cols, convention, source)
    excluded = {k: tuple(int(i) for i in np.flatnonzero(v) + 1) for k, v in bad_rows.items()}
    return VehicleMeasurements(cols, source, excluded, conversions)


def read_vehicle_measurements(path, *, exclude_invalid: bool = False, convention: str = "vehsim",
                              check_convention: bool = True) -> VehicleMeasurements:
    """Read and validate a manoeuvre time series from CSV or HDF5.

    Parameters
    ----------
    path : str or Path
        A ``.csv`` file (``#`` lines are comments) or ``.h5``/``.hdf5`` file in the vehicle format
        (:data:`VEHICLE_COLUMNS`, optional :data:`OPTIONAL_VEHICLE_COLUMNS`).
    exclude_invalid, convention, check_convention
        As :func:`validate_vehicle_columns`: skip non-numeric rows instead of raising, the file's
        axes (``"vehsim"``, ``"sae"``, ``"iso"``, ``"adapted-iso"``), check signs and units.

    Returns
    -------
    VehicleMeasurements
        Columns in vehsim's ISO 8855 vehicle axes; :func:`compare_vehicle` simulates them.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"vehicle measurement file {path} does not exist")
    if path.suffix.lower() in HDF5_SUFFIXES:
        with read_hdf5(path, MeasurementError, "vehicle measurement file") as f:
            if HDF5_GROUP not in f:
                raise MeasurementError(missing_group(
                    path, f, HDF5_GROUP, f"a manoeuvre's time series as one dataset per column in "
                    f"'/{HDF5_GROUP}' (docs/diagnosis.md, section 8)",
                    "A logger's own file: convert it with `vehsim import-vehicle FILE --map MAP.toml --out "
                    "RUN.h5` (docs/import.md; it reads HDF5 and MAT logs as they are, `[map] group` naming the "
                    "group that holds the channels), which maps channels, units and axes."))
            raw = {k: ds[()] for k, ds in f[HDF5_GROUP].items()}
    else:
        foreign = foreign_container(path)
        if foreign:
            raise MeasurementError(foreign)
        raw = read_csv_columns(path, expected=list(VEHICLE_COLUMNS))
    return validate_vehicle_columns(raw, str(path), exclude_invalid=exclude_invalid, convention=convention,
                                    check_convention=check_convention)


def write_vehicle_measurements(path, data: VehicleMeasurements, comment: str | None = None) -> Path:
    """Write a manoeuvre time series (CSV or HDF5, with ``unit`` attributes) atomically.

    ``comment`` lines are written as ``#`` lines before the CSV header (readers skip them) or as
    the HDF5 group attribute ``comment``.
    """
    path = Path(path)
    units = VEHICLE_COLUMNS | OPTIONAL_VEHICLE_COLUMNS | TORQUE_COLUMNS
    with atomic_path(path) as tmp:
        if path.suffix.lower() in HDF5_SUFFIXES:
            import h5py  # lazy: h5py only for HDF5 files
            with h5py.File(tmp, "w") as f:
                g = f.create_group(HDF5_GROUP)
                if comment:
                    g.attrs["comment"] = comment
                for k, v in data.columns.items():
                    ds = g.create_dataset(k, data=np.asarray(v, float))
                    ds.attrs["unit"] = units.get(k, "")
        else:
            with open(tmp, "w", newline="") as f:
                for line in (comment or "").splitlines():
                    f.write(f"# {line}\n")
                w = csv.writer(f)
                w.writerow(list(data.columns))
                w.writerows(zip(*[[format(float(x), ".9g") for x in v] for v in data.columns.values()]))
    return path


def initial_speed(data: VehicleMeasurements, window_s: float = 0.25) -> float:
    """Speed at the first sample [m/s]: a straight line fitted to the first ``window_s`` of speed.

    The replay starts from this speed; the first sample alone carries the full sensor noise, and a
    speed error at the start stays with the whole replay (the line's intercept has about 0.4 of
    the noise at 25 samples).
    """
    t = data["time_s"] - data["time_s"][0]
    first = np.flatnonzero(t <= window_s)
    if first.size < 3:
        return float(data["speed_mps"][0])
    slope, intercept = np.polyfit(t[first], data["speed_mps"][first], 1)
    return float(intercept) if intercept > 0 else float(data["speed_mps"][0])


def measured_replay(data: VehicleMeasurements) -> ReplayInputs:
    """The replay of a measured run: its steer (the mean where it is only sensor noise,
    :func:`replayed_steer_deg`) and, when all four are measured, its wheel torques, from the
    measured initial speed (:func:`initial_speed`); a run that brakes ends at standstill."""
    torques = None
    if all(c in data.columns for c in TORQUE_COLUMNS):
        torques = np.array([data[c] for c in TORQUE_COLUMNS], float)
    return ReplayInputs.from_series(data["time_s"], replayed_steer_deg(data["steer_deg"]), torques,
                                    initial_speed_mps=initial_speed(data), stop_at_standstill=True)


@dataclass
class VehicleComparison:
    """Per tire model: RMSE and peak error of every compared signal, and a normalised score."""

    models: dict
    compared: list
    results: dict = field(repr=False, default_factory=dict)
    #: signals that enter the score (more than sensor noise, :func:`informative_signals`)
    scored: list = field(default_factory=list)
    #: sensor noise of each compared signal, estimated from the data (column units)
    noise: dict = field(default_factory=dict)

    @property
    def ranking(self) -> list[str]:
        return sorted(self.models, key=lambda m: (self.models[m]["score"] is None, self.models[m]["score"] or 0.0))

    def to_dict(self) -> dict:
        return {"compared": self.compared, "scored": self.scored, "sensor_noise": self.noise,
                "ranking": self.ranking, "models": self.models}


def compare_vehicle(data: VehicleMeasurements, tires=("single", "double", "multi"), *, vehicle=None, road=None,
                    **simulate_options) -> VehicleComparison:
    """Simulate the measured manoeuvre with each tire model and compare every measured signal.

    Parameters
    ----------
    data : VehicleMeasurements
    tires : sequence of str or mapping name -> TireModel
        Tire models (names for :func:`vehsim.tires.make_tire`, or ready models, e.g. with a user effect).
    vehicle, road : optional
        Passed to :func:`vehsim.vehicle.simulate`.

    Returns
    -------
    VehicleComparison
        ``models[name]`` holds ``rmse`` and ``peak_error`` per signal (column units), ``score``
        (mean over the informative signals of RMSE / standard deviation of the measured signal:
        0 perfect, about 1.4 for a model that gets nothing right) and ``success``. Signals that are
        sensor noise only (:func:`informative_signals`) are compared but not scored.
    """
    if not isinstance(tires, dict):
        tires = {name: make_tire(name) for name in tires}
    maneuver = measured_replay(data)
    t = data["time_s"] - data["time_s"][0]
    scored, noise = informative_signals(data)
    models, results = {}, {}
    for name, tire in tires.items():
        result = simulate(maneuver, tire=tire, vehicle=vehicle, road=road, **simulate_options)
        results[name] = result
        if not result.success:
            models[name] = {"success": False, "message": result.message, "score": None}
            continue
        rmse, peak, scores = {}, {}, []
        for column in data.compared:
            simulated = np.interp(t, result.t, simulated_signal(result, column))
            error = simulated - data[column]
            rmse[column] = float(np.sqrt(np.mean(error**2)))
            peak[column] = float(np.max(np.abs(error)))
            if column in scored:
                scores.append(rmse[column] / float(np.std(data[column])))
        models[name] = {"success": True, "rmse": rmse, "peak_error": peak,
                        "score": float(np.mean(scores)) if scores else None}
    return VehicleComparison(models, data.compared, results, scored, noise)


def sensor_noise(values) -> float:
    """White-noise level of a sampled signal from second differences, ``sqrt(mean(d2^2) / 6)``.

    ``d2 = x[i+1] - 2 x[i] + x[i-1]`` removes the signal's level and slope, so at 100 Hz what is
    left of a manoeuvre (a 1 Hz sine of 3 m/s^2 contributes ``(2 pi)^2 * 3 * 0.01^2 = 0.012``) is
    the noise of three samples, whose variance is ``6 sigma^2``.
    """
    x = np.asarray(values, float)
    if x.size < 3:
        return 0.0
    d2 = x[2:] - 2.0 * x[1:-1] + x[:-2]
    return float(np.sqrt(np.mean(d2**2) / 6.0))


def replayed_steer_deg(steer_deg, ratio: float = 3.0) -> np.ndarray:
    """The steer input a replay uses: the measured one, or its mean where it is only sensor noise.

    A straight run's steer channel is noise (``std <= ratio * sensor noise``, second-difference
    estimate). Replayed as measured, that noise jiggles the slip angles: on the shipped braking runs
    it cost the replay speed and made a fit "identify" the lateral slip stiffnesses from noise
    (snow-snow C_y 0.11 +- 0.0004 against a truth of 0.97). No steering was applied, so none is
    replayed.
    """
    steer = np.asarray(steer_deg, float)
    if steer.size > 2 and np.std(steer) <= ratio * sensor_noise(steer):
        return np.full(steer.shape, float(np.mean(steer)))
    return steer


def informative_signals(data: VehicleMeasurements, ratio: float = 3.0) -> tuple[list[str], dict]:
    """Compared signals that carry more than noise (``std > ratio * sensor noise``), and the noise.

    In a straight braking run the lateral acceleration, yaw rate and side slip are sensor noise:
    every model matches them equally badly (RMSE / std ~ 1.4), so scoring them would only dilute
    the signals that tell the tire models apart.
    """
    noise = {c: sensor_noise(data[c]) for c in data.compared}
    scored = [c for c in data.compared if np.std(data[c]) > ratio * noise[c]]
    return scored, noise


def plot_vehicle_comparison(data: VehicleMeasurements, comparison: VehicleComparison, path, title=None):
    """Measured and simulated signals against time, one panel per signal; written atomically."""
    import matplotlib  # lazy: matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting
    cols = comparison.compared
    fig, axes = plt.subplots(len(cols), 1, figsize=(8, 2.4 * len(cols)), sharex=True, squeeze=False)
    t = data["time_s"] - data["time_s"][0]
    units = VEHICLE_COLUMNS | OPTIONAL_VEHICLE_COLUMNS
    for ax, column in zip(axes[:, 0], cols):
        ax.plot(t, data[column], "k.", ms=2, label="measured")
        for name, result in comparison.results.items():
            if result.success:
                ax.plot(result.t, simulated_signal(result, column), lw=1.4,
                        label=f"{name} (RMSE {comparison.models[name]['rmse'][column]:.3g})")
        ax.set_ylabel(f"{column.rsplit('_', 1)[0]} [{units[column]}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title or "measured manoeuvre vs simulated tire models")
    fig.tight_layout()
    save_figure(fig, path, dpi=110, close=True)
    return path
