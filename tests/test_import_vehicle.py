"""`vehsim import-vehicle`: an MDF4 log written with asammdf (channels at 100 Hz and 1 kHz, km/h,
deg/s, bar, rpm) and its CSV twin import to the same vehicle test and the same fitted parameters.

The logs are made here from the shipped synthetic braking run (read with the csv module) by
interpolation and unit conversion; nothing of vehsim writes them.
"""

import csv
from pathlib import Path

import numpy as np
import pytest

from vehsim.cli import main
from vehsim.measurements import MeasurementError
from vehsim.measurements.vehicle_import import import_vehicle_log, load_vehicle_map, resample
from vehsim.measurements.vehicle_tests import read_vehicle_test

DATA = Path(__file__).resolve().parents[1] / "src" / "vehsim" / "data" / "measurements"
GAIN = {"FL": 20.0, "FR": 20.0, "RL": 10.0, "RR": 10.0}
MAP = "example_logger"


def _run(name="vt_brake_25mm.csv"):
    with open(DATA / name) as f:
        rows = [r for r in csv.reader(line for line in f if not line.startswith("#"))]
    return {h: np.array([float(r[j]) for r in rows[1:]]) for j, h in enumerate(rows[0])}


def _logger_channels(run, t):
    """The logger's channels at times ``t``: names and units of the example map."""
    at = lambda c: np.interp(t, run["time_s"], run[c])
    out = {"VehSpd": (at("speed_mps") * 3.6, "km/h"), "SteerWhlAngle": (at("steer_deg"), "deg"),
           "IMU_AccX": (at("ax_mps2"), "m/s^2"), "IMU_AccY": (at("ay_mps2"), "m/s^2"),
           "IMU_YawRate": (np.rad2deg(at("yaw_rate_radps")), "deg/s")}
    for w in GAIN:
        out[f"WhlSpd_{w}"] = (at(f"wheel_speed_{w}_radps") * 60 / (2 * np.pi), "rpm")
        out[f"BrkPrs_{w}"] = (np.maximum(-at(f"torque_{w}_Nm"), 0.0) / GAIN[w], "bar")
    return out


FAST = ("IMU_AccX", "IMU_AccY", "IMU_YawRate")      # logged at 1 kHz, the rest at 100 Hz


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    asammdf = pytest.importorskip("asammdf")
    folder = tmp_path_factory.mktemp("logs")
    run = _run()
    end = run["time_s"][-1]
    slow_t, fast_t = np.arange(0, end + 1e-9, 0.01), np.arange(0, end + 1e-9, 0.001)
    slow, fast = _logger_channels(run, slow_t), _logger_channels(run, fast_t)
    mdf = asammdf.MDF(version="4.10")
    mdf.append([asammdf.Signal(v, slow_t, name=n, unit=u) for n, (v, u) in slow.items() if n not in FAST],
               comment="ESP 100 Hz")
    mdf.append([asammdf.Signal(v, fast_t, name=n, unit=u) for n, (v, u) in fast.items() if n in FAST],
               comment="IMU 1 kHz")
    mdf.save(folder / "brake.mf4", overwrite=True)
    mdf.close()
    with open(folder / "brake.csv", "w", newline="") as f:      # the logger's CSV export, 100 Hz
        w = csv.writer(f)
        w.writerow(["Time", *slow])
        w.writerows(zip(slow_t, *[v for v, _ in slow.values()]))
    return folder


def test_mdf4_and_its_csv_twin_import_to_the_same_test(logs, tmp_path, capsys):
    for name in ("brake.mf4", "brake.csv"):
        assert main(["import-vehicle", str(logs / name), "--map", MAP, "--out", str(tmp_path / f"{name}.csv")]) == 0
    printed = capsys.readouterr().out
    assert "VehSpd: km/h (the log says km/h) -> m/s (* 0.277778): speed_mps" in printed
    assert "IMU_YawRate: deg/s (the log says deg/s) -> rad/s (* 0.0174533): yaw_rate_radps" in printed
    assert "yaw_rate_radps (IMU_YawRate, 1000 Hz): mean over each 0.01 s interval" in printed
    assert "speed_mps (VehSpd, 100 Hz): linear interpolation" in printed
    mdf, twin = (read_vehicle_test(tmp_path / f"{n}.csv") for n in ("brake.mf4", "brake.csv"))
    assert len(mdf.data["time_s"]) == len(twin.data["time_s"])
    for column in ("speed_mps", "wheel_speed_FL_radps"):         # 100 Hz in both: the same samples
        np.testing.assert_allclose(mdf.data[column], twin.data[column], rtol=1e-9)
    for column in ("yaw_rate_radps", "ay_mps2", "ax_mps2"):     # 1 kHz box-averaged vs 100 Hz point samples
        a, b = mdf.data[column], twin.data[column]
        # the box mean of the linear interpolant of white noise s differs from the point sample by
        # 0.125 (2 x_i - x_i-1 - x_i+1): rms 0.31 s; a signal's own shape changes far less
        assert np.sqrt(np.mean((a - b) ** 2)) < 0.4 * twin.noise[column], column
    np.testing.assert_allclose(mdf.torque, twin.torque, rtol=1e-9, atol=1e-6)
    # the brake pressures came back as the shipped run's torques (gain 20 / 10 N m/bar)
    shipped = read_vehicle_test(DATA / "vt_brake_25mm.csv")
    n = min(len(shipped.data["time_s"]), len(mdf.data["time_s"]))
    np.testing.assert_allclose(mdf.torque[:n], shipped.torque[:n], atol=1e-6 * np.max(np.abs(shipped.torque)))


def test_mdf4_gives_the_parameters_of_its_csv_twin(logs, tmp_path):
    from vehsim.analysis.vehicle_fit import fit_vehicle
    params = {}
    for name in ("brake.mf4", "brake.csv"):
        out, _ = import_vehicle_log(logs / name, load_vehicle_map(MAP), tmp_path / f"{name}.csv")
        fit = fit_vehicle([read_vehicle_test(out)], "double", candidates=["snow_braking"],
                          parameters=["snow_braking.scale"], identifiability=False, starts=1)
        params[name] = fit.params["snow_braking.scale"]
    assert params["brake.mf4"] == pytest.approx(params["brake.csv"], rel=0.01)
    assert params["brake.csv"] == pytest.approx(4.0, rel=0.1)        # the shipped run's hidden scale


def test_interval_mean_removes_what_point_sampling_aliases():
    t_fast = np.arange(0, 2, 0.001)
    x = np.sin(2 * np.pi * t_fast) + np.cos(2 * np.pi * 200.0 * t_fast)   # 200 Hz ripple on a 1 Hz signal
    t_out = np.arange(0.01, 1.99, 0.01)
    y, how = resample(t_fast, x, t_out, 0.01)
    assert "mean over each 0.01 s interval" in how
    # a 0.01 s box spans two ripple periods: it removes the ripple, which point sampling at 100 Hz
    # aliases to a constant offset of 1
    assert np.max(np.abs(y - np.sin(2 * np.pi * t_out))) < 2e-3
    assert np.min(np.interp(t_out, t_fast, x) - np.sin(2 * np.pi * t_out)) > 0.99


def test_map_errors_name_the_fix(tmp_path, logs):
    bad = tmp_path / "bad.toml"
    bad.write_text('[channels]\nspeed_mps = {channel = "VehSpd", unit = "km/h"}\nsteer = {channel = "S"}\n')
    with pytest.raises(MeasurementError, match="did you mean 'steer_deg'"):
        load_vehicle_map(bad)
    wrong = tmp_path / "wrong.toml"
    text = (Path(load_vehicle_map(MAP).source).read_text()
            .replace('unit = "deg/s"', 'unit = "rad/s"'))
    wrong.write_text(text)
    with pytest.raises(MeasurementError, match="the map says IMU_YawRate is in rad/s, the log says deg/s"):
        import_vehicle_log(logs / "brake.mf4", load_vehicle_map(wrong), tmp_path / "x.csv")
    assert not (tmp_path / "x.csv").exists()


def test_a_dat_log_is_told_by_its_content(logs, tmp_path):
    """``.dat`` is MDF 3's suffix and a text export's: a CSV export named .dat imports as CSV, an
    MDF file named .dat as MDF, each as its twin of the plain suffix."""
    import shutil

    shutil.copy(logs / "brake.csv", tmp_path / "export.dat")
    shutil.copy(logs / "brake.mf4", tmp_path / "logger.dat")
    for twin, dat, kind in (("brake.csv", "export.dat", "CSV"), ("brake.mf4", "logger.dat", "MDF4")):
        a, done = import_vehicle_log(tmp_path / dat, load_vehicle_map(MAP), tmp_path / f"{dat}.csv")
        assert done[0].startswith(f"read {tmp_path / dat} ({kind},")
        b, _ = import_vehicle_log(logs / twin, load_vehicle_map(MAP), tmp_path / f"{twin}.csv")
        ta, tb = read_vehicle_test(a), read_vehicle_test(b)
        np.testing.assert_array_equal(ta.data["speed_mps"], tb.data["speed_mps"])
