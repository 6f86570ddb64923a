"""Vehicle-level measurements: a manoeuvre replayed with each tire model, the right one ranks first."""

from pathlib import Path

import numpy as np
import pytest

from vehsim.maneuvers import make_maneuver
from vehsim.measurements import MeasurementError
from vehsim.measurements.replay import ReplayInputs
from vehsim.measurements.vehicle import (compare_vehicle, measured_replay,
                                         plot_vehicle_comparison, read_vehicle_measurements,
                                         validate_vehicle_columns, write_vehicle_measurements)
from vehsim.tires import make_tire
from vehsim.vehicle import simulate


@pytest.fixture(scope="module")
def measured():
    """A 'measurement' made by simulating a sine steer on the double-brush tire, plus sensor noise."""
    run = simulate(make_maneuver("sine-steer", duration_s=3.0, amplitude_deg=3.0), tire=make_tire("double"))
    rng = np.random.default_rng(0)
    n = run.t.size
    cols = {"time_s": run.t, "speed_mps": run.signals["speed"] + 0.02 * rng.standard_normal(n),
            "steer_deg": np.rad2deg(run.wheels["steer"][:, 0]),
            "ay_mps2": run.signals["ay"] + 0.05 * rng.standard_normal(n),
            "yaw_rate_radps": run.states["yaw_rate"] + 0.005 * rng.standard_normal(n)}
    return validate_vehicle_columns(cols, "sim")


def test_replayed_steer_reproduces_the_source_run(measured):
    result = compare_vehicle(measured, tires=("single", "double", "asphalt"))
    assert result.ranking[0] == "double"
    double = result.models["double"]["rmse"]
    assert double["ay_mps2"] < 0.08 and double["yaw_rate_radps"] < 0.008     # the added noise: 0.05, 0.005
    assert result.models["asphalt"]["rmse"]["ay_mps2"] > 3 * double["ay_mps2"]


def test_the_replay_interpolates_the_measured_steer():
    m = ReplayInputs.from_series((0.0, 1.0, 2.0), (0.0, 2.0, 0.0), initial_speed_mps=10.0, step_s=0.5)
    assert m.steer(0.25, None) == pytest.approx(np.deg2rad(0.5))
    assert m.steer(1.75, None) == pytest.approx(np.deg2rad(0.5))


@pytest.mark.parametrize("suffix", [".csv", ".h5"])
def test_round_trip_and_figure(measured, tmp_path, suffix):
    path = write_vehicle_measurements(tmp_path / f"v{suffix}", measured)
    back = read_vehicle_measurements(path)
    np.testing.assert_allclose(back["ay_mps2"], measured["ay_mps2"], rtol=1e-8)
    if suffix == ".csv":
        comparison = compare_vehicle(back, tires=("double",))
        fig = plot_vehicle_comparison(back, comparison, tmp_path / "v.png")
        assert (tmp_path / "v.png").stat().st_size > 10_000 and fig


def test_validation_errors(measured):
    cols = dict(measured.columns)
    cols["yawrate"] = cols.pop("yaw_rate_radps")
    with pytest.raises(MeasurementError, match="did you mean 'yawrate'"):
        validate_vehicle_columns(cols)
    cols = dict(measured.columns)
    cols["steer_deg"] = np.deg2rad(cols["steer_deg"])
    with pytest.raises(MeasurementError, match="looks like radians"):
        validate_vehicle_columns(cols)
    cols = dict(measured.columns)
    cols["time_s"] = cols["time_s"].copy()
    cols["time_s"][5] = cols["time_s"][4]
    with pytest.raises(MeasurementError, match="increase strictly"):
        validate_vehicle_columns(cols)


def test_cli_compare_measured(measured, tmp_path, capsys):
    import json
    from vehsim.cli import main
    path = write_vehicle_measurements(tmp_path / "v.csv", measured)
    assert main(["compare-measured", str(path), "--models", "single,double", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ranking"][0] == "double"


# -- the shipped vehicle-level examples (issue 8 item 6) ----------------------------------------------
_SHIPPED = Path(__file__).resolve().parents[1] / "src" / "vehsim" / "data" / "measurements"
_EFFECTS = Path(__file__).resolve().parents[1] / "src" / "vehsim" / "data" / "examples"


def _header_noise(path):
    import json as _json
    line = next(x for x in path.read_text().splitlines() if x.startswith("# sensor noise std:"))
    return _json.loads(line.split(":", 1)[1])


@pytest.mark.parametrize("name", ["vehicle_sine_steer_D7.csv", "vehicle_braking_D7.csv"])
def test_replaying_a_shipped_run_with_its_truth_leaves_only_the_sensor_noise(name):
    from vehsim.measurements.vehicle import compare_vehicle, read_vehicle_measurements
    path = _SHIPPED / name
    data = read_vehicle_measurements(path)
    result = compare_vehicle(data, ["multi", "double"])
    assert result.ranking[0] == "multi"                       # the truth tire (file header) wins
    noise = _header_noise(path)
    for column, rmse in result.models["multi"]["rmse"].items():
        # a steer channel that is only noise (the braking run) is replayed as its mean, not as noise
        assert rmse < 1.25 * noise[column], (column, rmse, noise[column])
        assert result.noise[column] == pytest.approx(noise[column], rel=0.15)   # estimated from the data


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_recorded_wheel_torques_are_replayed_and_brake_the_car_to_a_stop(engine):
    data = read_vehicle_measurements(_SHIPPED / "vehicle_braking_D7.csv")
    maneuver = measured_replay(data)
    assert len(maneuver.torque_Nm) == 4 * len(maneuver.steer_rad) and min(maneuver.torque_Nm) < 0
    result = simulate(maneuver, tire=make_tire("multi"), engine=engine, contributions=False)
    assert result.attrs["engine"] == engine
    assert result.success and result.states["vx"][-1] < 0.6      # the file ends near standstill (0.3 m/s)
    # held past the file's end (inputs are held at the ends), the brakes stop the car at the event
    longer = simulate(maneuver.replace(duration_s=maneuver.duration_s + 1.0), tire=make_tire("multi"), engine=engine,
                      contributions=False)
    assert longer.events["standstill"].size == 1 and longer.t[-1] < maneuver.duration_s + 0.5
    assert longer.t[-1] == longer.events["standstill"][0] and abs(longer.states["vx"][-1] - 0.3) < 1e-6
    # the brakes, not coasting, stop the car: the coasting car is still above 40 km/h at the end
    coasting = simulate(maneuver.replace(torque_Nm=(), duration_s=result.t[-1]), tire=make_tire("multi"),
                        engine=engine, contributions=False)
    assert coasting.states["vx"][-1] > 40 / 3.6


def test_compare_measured_takes_a_user_effect_class_from_a_file(capsys):
    import json as _json

    from vehsim.cli import main
    code = main(["compare-measured", str(_SHIPPED / "vehicle_braking_D7.csv"), "--models", "double",
                 "--effect", f"{_EFFECTS / 'my_effect.py'}:ViscousShear",
                 "--effect", f"{_EFFECTS / 'speed_friction.py'}:SpeedFriction", "--json"])
    assert code == 0
    report = _json.loads(capsys.readouterr().out)
    assert {"double", "double+viscous_shear", "double[rubber_snow->speed_friction]"} <= set(report["models"])
    assert report["scored"] == ["speed_mps", "ax_mps2"]    # lateral signals of a straight stop are noise
