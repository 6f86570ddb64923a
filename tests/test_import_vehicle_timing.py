"""Vehicle logs with the time and the gaps loggers write: ISO 8601 time stamps, times of day
across midnight, channels without a value on some rows (empty cells of a multi-rate export, NaN),
text channels, and a clock that goes backwards. The logs are written here with the csv module
from the shipped braking run (tests/test_import_vehicle.py's logger channels), not by vehsim."""

from __future__ import annotations

import csv
import datetime as dt

import numpy as np
import pytest

from test_import_vehicle import MAP, _logger_channels, _run
from vehsim.cli import main
from vehsim.measurements import MeasurementError
from vehsim.measurements.vehicle_import import import_vehicle_log, load_vehicle_map, read_log_channels
from vehsim.measurements.vehicle_tests import read_vehicle_test

COLUMNS = ("speed_mps", "steer_deg", "ax_mps2", "ay_mps2", "yaw_rate_radps", "wheel_speed_FL_radps")


@pytest.fixture(scope="module")
def channels():
    run = _run()
    t = np.arange(0, run["time_s"][-1] + 1e-9, 0.01)
    return t, {n: v for n, (v, _) in _logger_channels(run, t).items()}


def _write(path, times, channels, edit=None, extra=None):
    rows = [[time, *values] for time, *values in zip(times, *channels.values())]
    header = ["Time", *channels]
    if extra:
        header.append(extra[0])
        for row, cell in zip(rows, extra[1]):
            row.append(cell)
    if edit:
        edit(rows)
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def _import(path, tmp_path):
    out, done = import_vehicle_log(path, load_vehicle_map(MAP), tmp_path / f"{path.stem}_test.csv")
    return read_vehicle_test(out), done


@pytest.fixture(scope="module")
def twin(channels, tmp_path_factory):
    folder = tmp_path_factory.mktemp("twin")
    t, ch = channels
    return _import(_write(folder / "seconds.csv", t, ch), folder)[0]


def _local(stamp, switch):
    """A UTC stamp as a European clock shows it around the October change: +02:00, then +01:00."""
    zone = dt.timezone(dt.timedelta(hours=2 if stamp < switch else 1))
    return stamp.replace(tzinfo=dt.timezone.utc).astimezone(zone).isoformat(timespec="milliseconds")


@pytest.mark.filterwarnings("error")      # numpy's "no explicit representation of timezones" included
@pytest.mark.parametrize("form", ["T", "space", "Z", "offset", "dst", "clock", "midnight"])
def test_time_stamps_read_as_seconds_from_the_first(channels, twin, tmp_path, form):
    t, ch = channels
    start = dt.datetime(2026, 12, 22, 23, 59, 58, 500000) if form == "midnight" else dt.datetime(2026, 12, 22, 10)
    if form == "dst":                       # the local clock goes back an hour 1.5 s into the run
        start = dt.datetime(2026, 10, 25, 0, 59, 58, 500000)
    stamps = [start + dt.timedelta(milliseconds=round(1000 * x)) for x in t]
    switch = dt.datetime(2026, 10, 25, 1)
    text = {"T": [s.isoformat(timespec="milliseconds") for s in stamps],
            "space": [s.isoformat(sep=" ", timespec="milliseconds") for s in stamps],
            "Z": [s.isoformat(timespec="milliseconds") + "Z" for s in stamps],
            "offset": [s.isoformat(timespec="milliseconds") + "+01:00" for s in stamps],
            "dst": [_local(s, switch) for s in stamps],
            "clock": [s.time().isoformat(timespec="milliseconds") for s in stamps],
            "midnight": [s.time().isoformat(timespec="milliseconds") for s in stamps]}[form]
    if form == "dst":
        assert text[0].endswith("+02:00") and text[-1].endswith("+01:00") and text[-1] < text[0]
    test, done = _import(_write(tmp_path / f"{form}.csv", text, ch), tmp_path)
    assert any(line.startswith("Time: ") and "-> seconds from the first" in line for line in done)
    # the stamps are whole milliseconds, the twin's seconds k * 0.01 in binary: the time bases agree to
    # ~1e-13 s, and the values to the 9 significant digits a vehicle-test CSV keeps (docs/import.md)
    np.testing.assert_allclose(test.data["time_s"], twin.data["time_s"], rtol=0, atol=1e-9)
    for column in COLUMNS:
        scale = np.max(np.abs(twin.data[column]))
        np.testing.assert_allclose(test.data[column], twin.data[column], rtol=1e-8, atol=1e-9 * scale, err_msg=column)


@pytest.mark.parametrize("missing", ["", "nan", "NaN"])
def test_a_channel_without_a_value_on_some_rows_keeps_its_own_rows(channels, twin, tmp_path, missing):
    # IMU_AccX is empty (or NaN) on rows 100-109 and on every third row from 200: its samples are
    # the other rows, linearly interpolated between them onto the time base, every value noted
    t, ch = channels
    gaps = np.r_[100:110, 200:len(t):3]

    def edit(rows):
        for k in gaps:
            rows[k][1 + list(ch).index("IMU_AccX")] = missing

    test, done = _import(_write(tmp_path / "gaps.csv", t, ch, edit), tmp_path)
    note = next(line for line in done if line.startswith("IMU_AccX: no value on"))
    assert f"no value on {gaps.size} row(s)" in note and "data rows 101-110, 201, 204" in note
    kept = np.setdiff1d(np.arange(t.size), gaps)
    want = np.interp(t, t[kept], ch["IMU_AccX"][kept])
    np.testing.assert_allclose(test.data["ax_mps2"], want, rtol=1e-8, atol=1e-9 * np.max(np.abs(want)))  # CSV digits
    np.testing.assert_array_equal(test.data["ax_mps2"][kept], twin.data["ax_mps2"][kept])
    for column in ("speed_mps", "ay_mps2", "wheel_speed_FL_radps"):
        np.testing.assert_array_equal(test.data[column], twin.data[column], err_msg=column)


def test_a_text_channel_is_named_and_skipped(channels, twin, tmp_path):
    t, ch = channels
    gear = np.where(t < 1.0, "N", "2")
    path = _write(tmp_path / "gear.csv", t, ch, extra=("Gear", gear))
    log = read_log_channels(path)
    assert "Gear" not in log and any(n.startswith("Gear: text, not a number ('N'") for n in log.notes)
    test, _ = _import(path, tmp_path)
    np.testing.assert_array_equal(test.data["speed_mps"], twin.data["speed_mps"])


def test_a_clock_that_goes_backwards_is_refused_with_its_row(channels, tmp_path, capsys):
    t, ch = channels
    back = t.copy()
    back[150:] -= 0.5                         # a clock reset: two recordings joined
    path = _write(tmp_path / "joined.csv", back, ch)
    with pytest.raises(MeasurementError, match=r"joined.csv: the time column 'Time' goes backwards at data row 151 "
                                                r"\(1.49 -> 1 s\)"):
        import_vehicle_log(path, load_vehicle_map(MAP), tmp_path / "out.csv")
    assert main(["import-vehicle", str(path), "--map", MAP, "--out", str(tmp_path / "cli.csv")]) == 2
    assert "goes backwards at data row 151" in capsys.readouterr().err and not (tmp_path / "cli.csv").exists()
    bad = [f"{x:.2f}" for x in t]
    bad[40] = "12:00:00"                     # a time stamp among seconds: neither form throughout
    stamps = [f"2026-12-22T10:00:{x:06.3f}" for x in t]
    stamps[7] = "2026-12-22T10:00:0.07"      # a malformed stamp
    with pytest.raises(MeasurementError, match=r"holds '2026-12-22T10:00:0.07' on data row 8, neither a number"):
        import_vehicle_log(_write(tmp_path / "stamps.csv", stamps, ch), load_vehicle_map(MAP), tmp_path / "o.csv")
    with pytest.raises(MeasurementError, match=r"holds '12:00:00' on data row 41, among numbers of seconds"):
        import_vehicle_log(_write(tmp_path / "mixed.csv", bad, ch), load_vehicle_map(MAP), tmp_path / "o.csv")


def test_a_log_that_fails_the_vehicle_test_checks_is_named_not_the_temporary_file(channels, tmp_path):
    # wheel speeds three times the car's: the import's own check (read_vehicle_test on the written
    # test) refuses it, and the message names the log the user gave, not the deleted temporary file
    t, ch = channels
    fast = {n: (v * 3.0 if n.startswith("WhlSpd") else v) for n, v in ch.items()}
    path = _write(tmp_path / "wheels.csv", t, fast)
    with pytest.raises(MeasurementError) as info:
        import_vehicle_log(path, load_vehicle_map(MAP), tmp_path / "out.csv")
    message = str(info.value)
    assert message.startswith(f"{path} (as imported with map {MAP})") and ".importing" not in message
    assert not (tmp_path / "out.csv").exists() and not list(tmp_path.glob(".*importing*"))
