"""Text files with decimal commas, as rigs and loggers in Europe export them (``1,5`` with fields
separated by ``;`` or tabs): `[profile] decimal = ","` and `[map] decimal = ","`.

The files are written here with plain string formatting from tests/ttc_rig.py and the shipped
braking run; each import must equal the import of the same samples written with decimal points.
"""

import csv

import numpy as np
import pytest

from test_import_vehicle import MAP, _logger_channels, _run
from ttc_rig import CHANNELS, SI, schedule, ttc_channels, write_ttc
from vehsim.measurements import MeasurementError
from vehsim.measurements.importers import import_rig_file
from vehsim.measurements.profiles import load_profile
from vehsim.measurements.vehicle_import import import_vehicle_log, load_vehicle_map
from vehsim.measurements.vehicle_tests import read_vehicle_test

SETS = {"tire": "nordic", "snow": "D7", "snow_depth_m": "0.025"}
COLUMNS = ("vx_mps", "Fz_N", "Fx_N", "Fy_N", "slip_ratio", "slip_angle_deg", "pressure_Pa", "tread_temp_centre_degC")


def comma(x) -> str:
    return f"{x:.17g}".replace(".", ",")


@pytest.fixture(scope="module")
def rig():
    return schedule(seed=7)


@pytest.fixture(scope="module")
def points(rig, tmp_path_factory):
    rows, _ = rig
    return import_rig_file(write_ttc(tmp_path_factory.mktemp("p") / "p.dat", rows, SI, digits=17), "ttc", SETS)


def _profile(tmp_path, **head):
    text = open(load_profile("ttc").source).read()
    extra = "".join(f'\n{k} = "{v}"' for k, v in head.items())
    path = tmp_path / "profile.toml"
    path.write_text(text.replace('layout = "ttc"', f'layout = "ttc"{extra}', 1))
    return path


def _same(a, b):
    assert [(s.kind, s.start, s.stop) for s in a.sweeps] == [(s.kind, s.start, s.stop) for s in b.sweeps]
    for column in COLUMNS:
        np.testing.assert_array_equal(np.asarray(a.data[column]), np.asarray(b.data[column]), err_msg=column)


def test_a_ttc_file_with_decimal_commas(rig, points, tmp_path):
    rows, _ = rig
    values = ttc_channels(rows, SI)
    lines = ["Run 7, decimal commas", "\t".join(CHANNELS), "\t".join(SI[c] for c in CHANNELS)]
    lines += ["\t".join(comma(v) for v in row) for row in zip(*[values[c] for c in CHANNELS])]
    path = tmp_path / "comma.dat"
    path.write_text("\n".join(lines) + "\n")
    _same(import_rig_file(path, str(_profile(tmp_path, decimal=",")), SETS), points)
    with pytest.raises(MeasurementError):      # read with points, the commas are not numbers
        import_rig_file(path, "ttc", SETS)


def test_a_semicolon_csv_export_with_decimal_commas_and_a_text_column(rig, points, tmp_path):
    """An Excel export in a European locale: ';' between fields, ',' in numbers, a text column
    whose commas stay as written."""
    rows, _ = rig
    values = ttc_channels(rows, SI)
    path = tmp_path / "export.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f, delimiter=";")
        w.writerow([*CHANNELS, "operator"])
        for i, row in enumerate(zip(*[values[c] for c in CHANNELS])):
            w.writerow([*(comma(v) for v in row), "Virtanen, J." if i % 2 else "Lind, A."])
    text = open(load_profile("ttc").source).read()
    text = text.replace('layout = "ttc"', 'layout = "csv"\ndelimiter = ";"\ndecimal = ","', 1)
    for key, channel in (("time_s", "ET"), ("vx_mps", "V"), ("slip_angle_deg", "SA"), ("Fx_N", "FX"),
                         ("Fy_N", "FY"), ("Fz_N", "FZ")):
        text = text.replace(f'{key} = {{channel = "{channel}"', f'{key} = {{channel = "{channel}", unit = "{SI[channel]}"')
    for name, channel in (("camber_deg", "IA"), ("pressure_Pa", "P"), ("road_temp_degC", "RST"),
                          ("tread_temp_inner_degC", "TSTI"), ("tread_temp_centre_degC", "TSTC"),
                          ("tread_temp_outer_degC", "TSTO"), ("ambient_temp_degC", "AMBTMP"),
                          ("wheel_speed_radps", "N"), ("loaded_radius_m", "RL"), ("effective_radius_m", "RE"),
                          ("Mx_Nm", "MX"), ("Mz_Nm", "MZ"), ("NFX", "NFX"), ("NFY", "NFY"), ("SR", "SR")):
        text = text.replace(f'{name} = {{channel = "{channel}"}}', f'{name} = {{channel = "{channel}", unit = "{SI[channel]}"}}')
    profile = tmp_path / "export.toml"               # a CSV has no unit line: the profile gives them
    profile.write_text(text)
    result = import_rig_file(path, str(profile), SETS)
    _same(result, points)
    assert set(result.data["operator"]) == {"Virtanen, J.", "Lind, A."}


def test_separator_mistakes_are_named(rig, tmp_path):
    text = open(load_profile("ttc").source).read().replace('layout = "ttc"', 'layout = "csv"\ndecimal = ","', 1)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(MeasurementError, match=r"decimal = ',' is also the field delimiter.*delimiter = \";\""):
        load_profile(bad)
    bad.write_text(text.replace('decimal = ","', 'decimal = ";"'))
    with pytest.raises(MeasurementError, match=r"decimal = ';': give"):
        load_profile(bad)
    bad.write_text(open(load_profile("tydex").source).read().replace("[profile]", '[profile]\ndecimal = ","', 1))
    with pytest.raises(MeasurementError, match=r"fixes its own number format"):
        load_profile(bad)
    rows, _ = rig
    values = ttc_channels(rows, SI)
    lines = ["thousands", "\t".join(CHANNELS), "\t".join(SI[c] for c in CHANNELS)]
    lines += ["\t".join(f"{v:,.3f}".replace(",", "_").replace(".", ",").replace("_", ".") for v in row)
              for row in zip(*[values[c] for c in CHANNELS])]      # 1.234,567: a thousands point
    path = tmp_path / "thousands.dat"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MeasurementError, match=r"channel \w+ holds '[-\d.]+,\d+' \(row \d+\).*thousands"):
        import_rig_file(path, str(_profile(tmp_path, decimal=",")), SETS)


def test_a_vehicle_log_with_decimal_commas_imports_as_its_twin(tmp_path):
    run = _run()
    t = np.arange(0, run["time_s"][-1] + 1e-9, 0.01)
    channels = _logger_channels(run, t)
    for name, delimiter, fmt in (("points.csv", ",", repr), ("commas.csv", ";", comma)):
        with open(tmp_path / name, "w", newline="") as f:
            w = csv.writer(f, delimiter=delimiter)
            w.writerow(["Time", *channels])
            w.writerows([fmt(float(x)) for x in row] for row in zip(t, *[v for v, _ in channels.values()]))
    text = open(load_vehicle_map(MAP).source).read().replace("[map]", '[map]\ndelimiter = ";"\ndecimal = ","', 1)
    (tmp_path / "map.toml").write_text(text)
    a, _ = import_vehicle_log(tmp_path / "commas.csv", load_vehicle_map(tmp_path / "map.toml"), tmp_path / "a.csv")
    b, _ = import_vehicle_log(tmp_path / "points.csv", load_vehicle_map(MAP), tmp_path / "b.csv")
    ta, tb = read_vehicle_test(a), read_vehicle_test(b)
    for column in ("time_s", "speed_mps", "yaw_rate_radps", "wheel_speed_FL_radps"):
        np.testing.assert_array_equal(ta.data[column], tb.data[column], err_msg=column)
    np.testing.assert_array_equal(ta.torque, tb.torque)
