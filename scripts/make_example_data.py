"""Generate the synthetic example measurements shipped in ``src/vehsim/data/measurements/``.

Every file is synthetic, made from a known truth:

* rig files (:data:`RIG_FILES`): forces of a truth model plus one hidden effect, with 1 % of Fz
  white noise, a 0.5 % force vibration and a 2 % load oscillation
  (:func:`vehsim.analysis.synthetic.make_synthetic`);
* vehicle-level runs (:data:`VEHICLE_RUNS`, ``vehsim compare-measured``): the two-track model
  with the multi tire, replaying the documented inputs (:class:`vehsim.measurements.replay.ReplayInputs`),
  plus white sensor noise;
* vehicle tests (``vt_*.csv``, ``vehsim diagnose-vehicle``):
  :func:`vehsim.analysis.vehicle_synthetic.make_vehicle_tests` with :data:`VEHICLE_TEST_SET`.

The truth is written into each file's ``#`` header and into ``README.md`` next to them.

Deterministic: every noise draw is seeded, and the vehicle truths are integrated at
rtol :data:`TRUTH_RTOL`, where the integration error (measured: the compiled BDF loop, LSODA and the
numpy engine differ by at most 4.2e-5 sensor-noise units) is far below the noise, so the files do not
depend on the integrator or the engine the way they did at the replay tolerance 1e-5 (0.03-0.04
noise units between LSODA and BDF). Bit identity across machines is not promised (libm, SIMD and
compiler differences reach the last digits); ``--check`` compares to :data:`CHECK_TOLERANCE`
noise units.

Atomic: the whole set is written into a staging folder next to the output folder, and the files
are moved onto their names only when all of them were written.

Usage (re-run after changing the tire models or the snow)::

    python scripts/make_example_data.py                 # rewrite the shipped files
    python scripts/make_example_data.py --out DIR       # write them elsewhere
    python scripts/make_example_data.py --check         # compare a fresh write with the shipped files
    python scripts/make_example_data.py --check --only vt_brake_25mm.csv
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from vehsim.analysis.synthetic import make_synthetic
from vehsim.analysis.vehicle_synthetic import DEFAULT_RUNS, SENSOR_NOISE, make_vehicle_tests
from vehsim.io.atomic import write_text_atomic
from vehsim.measurements import write_measurements
from vehsim.measurements.replay import ReplayInputs
from vehsim.measurements.vehicle import TORQUE_COLUMNS, VehicleMeasurements, write_vehicle_measurements

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "src" / "vehsim" / "data" / "measurements"
USER_EFFECT = str(ROOT / "src" / "vehsim" / "data" / "examples" / "my_effect.py") + ":ViscousShear"
REPLACING_EFFECT = str(ROOT / "src" / "vehsim" / "data" / "examples" / "speed_friction.py") + ":SpeedFriction"

#: Integration tolerances of every vehicle truth (the replays that diagnose them use 1e-5).
TRUTH_RTOL = 1e-8
TRUTH_ATOL = 1e-10
#: ``--check``: largest allowed difference between a fresh write and a shipped file, in noise
#: units of its column (rig forces: the file's noise RMS; vehicle signals: their sensor noise).
#: Measured between engines and integrators: at most 4.2e-5 (vehicle: numba BDF against numpy
#: 2.5e-5, against LSODA 4.2e-5), 0 (rig).
CHECK_TOLERANCE = 1e-3

RIG_FILES = {
    "snow_braking_D7.csv": dict(
        truth="double", hidden="snow_braking", hidden_params={"scale": 4.0},
        tests=("longitudinal", "lateral"), loads_N=(2000.0, 4000.0, 6000.0), n_per_sweep=60, seed=11,
        what="double model + snow braking 4x the thesis's (Sec. 5.3) on 25 mm of D7; the missing effect "
             "diagnose should name"),
    "viscous_shear_D7.csv": dict(
        truth="double", hidden=USER_EFFECT, hidden_params={"mu_v": 0.08, "v_ref_mps": 2.0},
        tests=("longitudinal", "lateral"), loads_N=(2000.0, 4000.0, 6000.0), speeds_mps=(3.0, 8.33, 15.0),
        n_per_sweep=40, seed=12,
        what="double model + viscous snow shear (my_effect.py, mu_v = 0.08, v_ref = 2 m/s) at three "
             "speeds; no built-in effect explains it"),
    "speed_friction_D7.csv": dict(
        truth="double", hidden=REPLACING_EFFECT, hidden_params={"mu_0": 0.36, "v_ref_mps": 8.0},
        tests=("longitudinal", "lateral"), loads_N=(2000.0, 4000.0, 6000.0), speeds_mps=(3.0, 8.33, 15.0),
        n_per_sweep=40, seed=14,
        what="double model with its rubber-snow brush REPLACED by one whose sliding friction falls with sliding "
             "speed (speed_friction.py, mu_0 = 0.36, v_ref = 8 m/s) at three speeds"),
    "multi_D7.csv": dict(
        truth="multi", hidden=None, tests=("longitudinal", "lateral"), loads_N=(2000.0, 4000.0, 6000.0),
        n_per_sweep=60, seed=13,
        what="the thesis's multi model (Ch. 6, Tables 5.1/5.2) on 25 mm of D7, nothing hidden; for the "
             "single -> double -> multi ladder"),
}

#: Vehicle-level runs: the truth tire, the sensor noise (std) of each signal, the noise seed.
VEHICLE_TRUTH = dict(tire="multi", tire_set="nordic", snow="D7", depth_m=0.025)
VEHICLE_NOISE = {"speed_mps": 0.02, "steer_deg": 0.02, "ay_mps2": 0.05, "yaw_rate_radps": 0.003,
                 "ax_mps2": 0.05, "sideslip_deg": 0.05}
VEHICLE_SEED = 21

#: file -> (run, description); every run starts at 50 km/h. Noise is drawn in this order from one
#: generator seeded :data:`VEHICLE_SEED`.
VEHICLE_RUNS = {
    "vehicle_sine_steer_D7.csv": ("sine-steer", "sine steer 4 deg, 1 Hz, at 50 km/h, coasting"),
    "vehicle_braking_D7.csv": ("braking", "straight braking from 50 km/h, brake torques 420/280 N m per front/rear "
                                          "wheel ramped in over 0.3 s at t = 0.5 s (torque_*_Nm columns, brake < 0)"),
}

#: Synthetic vehicle test set for `vehsim diagnose-vehicle` (docs/vehicle-diagnosis.md): the double
#: model's tire plus snow braking 4x the thesis's (Sec. 5.3), two braking runs (25 and 10 mm of
#: D7), a coast-down and a sine steer, all from 50 km/h.
VEHICLE_TEST_SET = dict(hidden="snow_braking", hidden_params={"scale": 4.0}, base="double", seed=31, prefix="vt_")
VEHICLE_TEST_FILES = [f"{VEHICLE_TEST_SET['prefix']}{name}.csv" for name in DEFAULT_RUNS]

ALL_FILES = [*RIG_FILES, *VEHICLE_RUNS, *VEHICLE_TEST_FILES]


def _run_inputs(run):
    """Inputs of a vehicle-level run: ``(maneuver, torques (4, n) or None)``.

    * ``"sine-steer"``: 4 deg road-wheel angle, 1 Hz from t = 0.5 s, 10 s, coasting (the
      ``sine-steer`` manoeuvre's steer law, :class:`vehsim.maneuvers.SineSteer`).
    * ``"braking"``: straight, brake torques 420/280 N m per front/rear wheel ramped in over
      0.3 s at 0.5 s, 6 s or until standstill.
    """
    from vehsim.maneuvers import make_maneuver
    if run == "sine-steer":
        return make_maneuver("sine-steer", speed_kmh=50.0, amplitude_deg=4.0), None
    t = np.round(np.arange(0.0, 6.0 + 1e-9, 0.01), 10)
    ramp = np.clip((t - 0.5) / 0.3, 0.0, 1.0)
    torques = np.array([-420.0 * ramp, -420.0 * ramp, -280.0 * ramp, -280.0 * ramp])
    return ReplayInputs.from_series(t, np.zeros_like(t), torques, initial_speed_mps=50 / 3.6, step_s=0.01,
                                    stop_at_standstill=True), (t, torques)


def write_rig_file(out_dir: Path, name: str) -> str:
    """Write one rig file; returns its README row."""
    spec = dict(RIG_FILES[name])
    what = spec.pop("what")
    data = make_synthetic(**spec)
    meta = dict(data.meta)
    if meta["hidden_effect"] == "viscous_shear":
        meta["hidden_source"] = "my_effect.py:ViscousShear"
    if meta["hidden_effect"] == "speed_friction":
        meta["hidden_source"] = "speed_friction.py:SpeedFriction (replaces rubber_snow)"
    comment = (f"SYNTHETIC data generated by scripts/make_example_data.py, not a measurement.\n"
               f"truth: {what}\n"
               f"meta: {json.dumps(meta, default=str)}")
    write_measurements(out_dir / name, data, comment=comment)
    return f"| `{name}` | {len(data)} | {what} | {meta['noise_rms_N']:.1f} |"


def write_vehicle_runs(out_dir: Path, names) -> list[str]:
    """Simulate the vehicle-level runs with the truth tire and write them with sensor noise; README rows.

    The noise of run k is drawn after that of runs 0..k-1, so writing a later run alone draws the
    earlier runs' noise first (and discards it).
    """
    from vehsim.tires import make_tire
    from vehsim.vehicle import simulate
    truth = VEHICLE_TRUTH
    tire = make_tire(truth["tire"], tire_set=truth["tire_set"], snow=truth["snow"], depth_m=truth["depth_m"])
    rng = np.random.default_rng(VEHICLE_SEED)
    rows = []
    order = list(VEHICLE_RUNS)
    last = max(order.index(n) for n in names if n in VEHICLE_RUNS)
    for name, (run, what) in list(VEHICLE_RUNS.items())[: last + 1]:
        maneuver, inputs = _run_inputs(run)
        result = simulate(maneuver, tire=tire, rtol=TRUTH_RTOL, atol=TRUTH_ATOL)
        if not result.success:
            raise RuntimeError(f"vehicle example {name} failed: {result.message}")
        t = result.t
        clean = {"speed_mps": result.signals["speed"], "steer_deg": np.rad2deg(result.wheels["steer"][:, 0]),
                 "ay_mps2": result.signals["ay"], "yaw_rate_radps": result.states["yaw_rate"],
                 "ax_mps2": result.signals["ax"], "sideslip_deg": np.rad2deg(result.signals["sideslip"])}
        columns = {"time_s": t, **{k: v + VEHICLE_NOISE[k] * rng.standard_normal(t.size) for k, v in clean.items()}}
        if name not in names:
            continue
        if inputs is not None:
            for column, series in zip(TORQUE_COLUMNS, inputs[1]):
                columns[column] = np.interp(t, inputs[0], series)
        comment = (f"SYNTHETIC data generated by scripts/make_example_data.py, not a measurement.\n"
                   f"truth: tire {truth['tire']} ({truth['tire_set']}, {truth['snow']}, {truth['depth_m']} m), default "
                   f"VehicleParams; run: {what}\n"
                   f"sensor noise std: {json.dumps(VEHICLE_NOISE)}")
        write_vehicle_measurements(out_dir / name, VehicleMeasurements(columns, name), comment=comment)
        rows.append(f"| `{name}` | {t.size} | {what} |")
    return rows


def write_vehicle_test_set(out_dir: Path, names) -> list[str]:
    """Write the ``vt_*.csv`` vehicle tests (the first ``k`` runs, up to the last one asked for); README rows."""
    last = max(VEHICLE_TEST_FILES.index(n) for n in names if n in VEHICLE_TEST_FILES)
    runs = dict(list(DEFAULT_RUNS.items())[: last + 1])
    paths = make_vehicle_tests(out_dir, runs=runs, rtol=TRUTH_RTOL, atol=TRUTH_ATOL, **VEHICLE_TEST_SET)
    rows = []
    for path, (kind, depth, _) in zip(paths, runs.values()):
        if path.name not in names:
            path.unlink()
            continue
        rows.append(f"| `{path.name}` | {kind} | {depth} |")
    return rows


def _rtol_text() -> str:
    return f"{TRUTH_RTOL:.0e}".replace("e-0", "e-")


def readme(rig_rows, vehicle_rows, test_rows) -> str:
    """The README.md of the shipped folder."""
    truth = VEHICLE_TRUTH
    lines = ["# Example measurements (synthetic)", "",
             "These files are **synthetic**, made by `scripts/make_example_data.py` with",
             "`vehsim.analysis.synthetic.make_synthetic`: forces of a known truth model, nordic tire, 8.33 m/s",
             "unless stated, on 25 mm of D7 snow, with 1 % of Fz white noise, a 0.5 % of Fz force vibration and",
             "a 2 % load oscillation. Each file's `#` header repeats its truth.", "",
             "| file | rows | truth | noise RMS [N] |", "|---|---|---|---|", *rig_rows]
    lines += ["", "Vehicle-level runs (`vehsim compare-measured`), simulated with the two-track model, default",
              f"`VehicleParams`, tire `{truth['tire']}` ({truth['tire_set']}, {truth['snow']}, "
              f"{truth['depth_m'] * 1e3:.0f} mm), integrated at rtol {_rtol_text()}, 100 Hz, white sensor noise (std) "
              + ", ".join(f"{k} {v}" for k, v in VEHICLE_NOISE.items()) + ":", "",
              "| file | samples | run |", "|---|---|---|", *vehicle_rows]
    lines += ["", "Vehicle tests (`vehsim diagnose-vehicle`, docs/vehicle-diagnosis.md), made by",
              "`vehsim.analysis.vehicle_synthetic.make_vehicle_tests`: tire `double` (nordic, D7) plus a hidden",
              f"`{VEHICLE_TEST_SET['hidden']}` effect with {VEHICLE_TEST_SET['hidden_params']}, default `VehicleParams`, "
              f"from 50 km/h, integrated at rtol {_rtol_text()}, 100 Hz, white sensor noise (std) "
              + ", ".join(f"{k} {v}" for k, v in SENSOR_NOISE.items()) + "; conditions in each file's "
              "`# vehsim:` line, the truth in its `# truth:` line:", "",
              "| file | run | snow depth [m] |", "|---|---|---|", *test_rows]
    return "\n".join(lines) + "\n"


def write_examples(out_dir, names=None) -> list[Path]:
    """Write the shipped example files ``names`` (default all, and then README.md) into ``out_dir``.

    Deterministic (seeded noise, truths at rtol :data:`TRUTH_RTOL`). Each file is written
    atomically; for the whole set atomically use :func:`replace_examples`.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(ALL_FILES if names is None else names)
    unknown = [n for n in names if n not in ALL_FILES]
    if unknown:
        raise ValueError(f"unknown example file(s) {', '.join(unknown)}; the shipped ones are {', '.join(ALL_FILES)}")
    rig_rows = [write_rig_file(out_dir, n) for n in RIG_FILES if n in names]
    vehicle_rows = write_vehicle_runs(out_dir, names) if any(n in VEHICLE_RUNS for n in names) else []
    test_rows = write_vehicle_test_set(out_dir, names) if any(n in VEHICLE_TEST_FILES for n in names) else []
    paths = [out_dir / n for n in names]
    if set(names) == set(ALL_FILES):
        write_text_atomic(out_dir / "README.md", readme(rig_rows, vehicle_rows, test_rows))
        paths.append(out_dir / "README.md")
    return paths


def replace_examples(out_dir=OUT) -> list[Path]:
    """Write every shipped file into a staging folder next to ``out_dir``, then move them in.

    If any file fails, nothing in ``out_dir`` changes.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".examples-", dir=out_dir.parent))
    try:
        written = write_examples(staging)
        for path in written:
            os.replace(path, out_dir / path.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [out_dir / p.name for p in written]


def _read_table(path: Path):
    """``(comment lines, header, numeric column names, their values (rows, columns), the other
    columns' text per row)`` of a shipped CSV."""
    lines = path.read_text().splitlines()
    comments = [line for line in lines if line.startswith("#")]
    body = [line for line in lines if not line.startswith("#")]
    header = body[0].split(",")
    rows = [line.split(",") for line in body[1:]]
    numeric = [i for i, v in enumerate(rows[0]) if _is_number(v)]
    values = np.array([[float(row[i]) for i in numeric] for row in rows])
    text = [[row[i] for i in range(len(header)) if i not in numeric] for row in rows]
    return comments, header, [header[i] for i in numeric], values, text


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def noise_units(name: str, column: str, comments) -> float | None:
    """The noise scale of ``column`` of shipped file ``name``: the rig file's noise RMS for forces and
    loads, the sensor noise for vehicle signals, the 10 ms sample step for a vehicle file's time
    (whose last sample is a terminal standstill's event time), None for exact inputs (slips,
    speeds and loads of a rig sweep's set points, torques)."""
    if name in RIG_FILES:
        if column in ("Fx_N", "Fy_N", "Fz_N"):
            meta = json.loads(next(c for c in comments if c.startswith("# meta:"))[len("# meta:"):])
            return float(meta["noise_rms_N"])
        return None
    if column == "time_s":      # a terminal standstill's time is the event's: compared in sample steps
        return 0.01
    noise = VEHICLE_NOISE if name in VEHICLE_RUNS else SENSOR_NOISE
    return noise.get(column)


def difference(written: Path, shipped: Path) -> float:
    """Largest difference between two writes of one shipped file, in noise units of each column.

    Exact inputs (time, slips, torques, conditions) must agree to 1e-12 relative, and the comment
    lines, header and text columns exactly; otherwise the difference is ``inf``.
    """
    a, b = _read_table(written), _read_table(shipped)
    if a[0] != b[0] or a[1] != b[1] or a[2] != b[2] or a[4] != b[4] or a[3].shape != b[3].shape:
        return float("inf")
    worst = 0.0
    for j, column in enumerate(a[2]):
        scale = noise_units(written.name, column, a[0])
        diff = np.abs(a[3][:, j] - b[3][:, j])
        if scale is None:
            if np.any(diff > 1e-12 * np.maximum(1.0, np.abs(b[3][:, j]))):
                return float("inf")
        else:
            worst = max(worst, float(diff.max()) / scale)
    return worst


def check(names=None, shipped_dir=OUT) -> dict[str, float]:
    """Write ``names`` (default all) afresh into a temporary folder; ``{file: difference in noise units}``."""
    names = list(ALL_FILES if names is None else names)
    with tempfile.TemporaryDirectory(prefix="vehsim-examples-") as tmp:
        write_examples(tmp, names)
        return {n: difference(Path(tmp) / n, Path(shipped_dir) / n) for n in names}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=OUT, help="output folder (default the shipped one)")
    parser.add_argument("--check", action="store_true",
                        help=f"compare a fresh write with the files in --out (tolerance {CHECK_TOLERANCE:g} noise units)")
    parser.add_argument("--only", nargs="+", metavar="FILE", help="with --check: only these files")
    args = parser.parse_args(argv)
    if args.check:
        result = check(args.only, args.out)
        for name, diff in result.items():
            print(f"{name}: {diff:.3g} noise units{'' if diff <= CHECK_TOLERANCE else '  DIFFERS'}")
        return 0 if all(d <= CHECK_TOLERANCE for d in result.values()) else 1
    if args.only:
        parser.error("--only works with --check; the shipped set is always written whole")
    for path in replace_examples(args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
