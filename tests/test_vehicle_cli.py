"""The vehicle sub-commands: one manoeuvre with --json / --h5 / --plot, and compare."""

import csv
import json

import h5py

from vehsim.cli import main


def test_sine_steer_json_h5_plot(tmp_path, capsys):
    h5, png = tmp_path / "s.h5", tmp_path / "s.png"
    assert main(["sine-steer", "--model", "double", "--duration", "2", "--json", "--h5", str(h5), "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["peak_lateral_accel_mps2"] > 0 and out["peak_yaw_rate_radps"] > 0
    assert h5.is_file() and png.stat().st_size > 1000


def test_brake_json_thesis_case(capsys):
    assert main(["brake", "--target-slip", "0.5", "--thesis-road", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["stopping_distance_m"] > 5 and out["stopping_time_s"] > 0.5


def test_bad_cli_input_names_the_parameter(capsys):
    assert main(["sine-steer", "--speed-kmh", "0"]) == 2
    assert "speed" in capsys.readouterr().err
    assert main(["sine-steer", "--set", "amplitude=2"]) == 2
    assert "amplitude_deg" in capsys.readouterr().err
    assert main(["compare", "--models", "single,bogus", "--no-plots", "--no-progress"]) == 2
    assert "bogus" in capsys.readouterr().err


def test_compare_writes_h5_csv_and_figures(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--maneuvers", "sine-steer,brake", "--models", "double,asphalt", "--snow", "D7",
                 "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "stopping_distance_m" in text and "peak_yaw_rate_radps" in text
    # which engine ran, and with which method, per row
    blocks = dict(block.split(":\n", 1) for block in text.strip().split("\n\n") if ":\n" in block)
    assert blocks["sine-steer"].count("numba/bdf") == 2 and "numpy" not in blocks["sine-steer"]   # issue 19's loop
    assert blocks["brake"].count("numba/bdf") == 2 and "numpy" not in blocks["brake"]
    with h5py.File(out / "results.h5") as f:
        assert set(f["runs"]) == {"sine-steer", "brake"}
        assert set(f["runs/brake"]) == {"D7", "-"}
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert len(rows) == 4
    assert {(r["maneuver"], r["engine"], r["method"]) for r in rows} == {("sine-steer", "numba", "bdf"),
                                                                       ("brake", "numba", "bdf")}
    brake = {r["model"]: float(r["stopping_distance_m"]) for r in rows if r["maneuver"] == "brake"}
    assert brake["double"] > brake["asphalt"]
    for name in ("sine-steer.png", "brake.png", "brake-stopping-distance.png"):
        assert (out / name).stat().st_size > 1000


def test_linear_command_gives_the_single_track_yaw_gain(capsys):
    """Brush tires proportional to load make the car neutral: yaw gain v / L, no characteristic speed."""
    import json

    from vehsim.cli import main
    from vehsim.vehicle import VehicleParams

    assert main(["linear", "--model", "double", "--speed-kmh", "60", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    v = 60 / 3.6
    assert abs(out["steady_state_yaw_gain_per_s"] - v / VehicleParams().wheelbase_m) < 1e-9 * v
    assert out["characteristic_speed_mps"] is None and out["critical_speed_mps"] is None
    assert all(re < 0 for re, _ in out["eigenvalues"])
    assert main(["linear", "--speed-kmh", "0"]) == 2
