"""Text files in the encodings Windows tools write them: UTF-16 with a byte-order mark (Excel's
"Unicode Text" export, PowerShell 5's Out-File), UTF-16 without one (little- and big-endian),
Windows line ends. Each file is the UTF-8 twin (written by test code: tests/ttc_rig.py, the csv
module) re-encoded by Python's own codecs; each must read exactly as its twin does."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from test_import_containers import COLUMNS, SETS, _same_import
from test_import_vehicle import MAP, _logger_channels, _run
from ttc_rig import SI, schedule, write_ttc
from vehsim.cli import main
from vehsim.measurements import read_measurements
from vehsim.measurements.containers import binary_kind
from vehsim.measurements.helpers import text_encoding
from vehsim.measurements.importers import import_rig_file
from vehsim.measurements.vehicle_import import import_vehicle_log, load_vehicle_map
from vehsim.measurements.vehicle_tests import read_vehicle_test

#: (name, Python codec that writes it, line end, the encoding text_encoding must find)
ENCODINGS = [("utf16_bom", "utf-16", "\n", "utf-16"), ("utf16_bom_crlf", "utf-16", "\r\n", "utf-16"),
             ("utf16le", "utf-16-le", "\n", "utf-16-le"), ("utf16be", "utf-16-be", "\r\n", "utf-16-be")]


def _recode(twin, path, codec, line_end):
    text = twin.read_text(encoding="utf-8").replace("\r\n", "\n").replace("\n", line_end)
    path.write_bytes(text.encode(codec))
    return path


@pytest.fixture(scope="module")
def ttc_twin(tmp_path_factory):
    rows, _ = schedule(combined_steps_deg=(3.0,), seed=5)
    folder = tmp_path_factory.mktemp("utf8")
    path = write_ttc(folder / "run.dat", rows, SI, digits=17)
    return path, import_rig_file(path, "ttc", SETS)


@pytest.mark.parametrize("name, codec, line_end, found", ENCODINGS)
def test_a_utf16_ttc_file_imports_as_its_utf8_twin(ttc_twin, tmp_path, name, codec, line_end, found):
    twin, twin_import = ttc_twin
    path = _recode(twin, tmp_path / f"{name}.dat", codec, line_end)
    assert text_encoding(path) == found and binary_kind(path) is None
    result = import_rig_file(path, "ttc", SETS)
    _same_import(result, twin_import)
    assert result.conversions[0].startswith(f"read {path} as ttc ({found.upper()} text) with profile ttc")
    assert list(result.conversions[1:]) == list(twin_import.conversions[1:])


@pytest.mark.parametrize("name, codec, line_end, found", ENCODINGS[:1] + ENCODINGS[3:])
def test_a_utf16_vehicle_log_and_measurement_csv_read_as_their_twins(ttc_twin, tmp_path, name, codec, line_end,
                                                                     found):
    run = _run()
    t = np.arange(0, run["time_s"][-1] + 1e-9, 0.01)
    channels = _logger_channels(run, t)
    log = tmp_path / "log.csv"
    with open(log, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["Time", *channels])
        w.writerows(zip(t, *[v for v, _ in channels.values()]))
    wide = _recode(log, tmp_path / f"log_{name}.csv", codec, line_end)
    a, _ = import_vehicle_log(wide, load_vehicle_map(MAP), tmp_path / "a.csv")
    b, _ = import_vehicle_log(log, load_vehicle_map(MAP), tmp_path / "b.csv")
    va, vb = read_vehicle_test(a), read_vehicle_test(b)
    for column in ("time_s", "speed_mps", "steer_deg", "yaw_rate_radps", "wheel_speed_FL_radps"):
        np.testing.assert_array_equal(va.data[column], vb.data[column], err_msg=column)
    np.testing.assert_array_equal(va.torque, vb.torque)
    # a vehsim measurement CSV re-saved as UTF-16 (the fit and diagnosis readers)
    twin, _ = ttc_twin
    out = tmp_path / "m.csv"
    assert main(["import", str(twin), "--profile", "ttc", "--out", str(out),
                 *[x for k, v in SETS.items() for x in ("--set", f"{k}={v}")]]) == 0
    recoded = _recode(out, tmp_path / f"m_{name}.csv", codec, line_end)
    ra, rb = read_measurements(recoded), read_measurements(out)
    for column in COLUMNS[:6]:
        np.testing.assert_array_equal(np.asarray(ra[column]), np.asarray(rb[column]), err_msg=column)
    recoded_test = _recode(b, tmp_path / f"vt_{name}.csv", codec, line_end)   # a vehicle test: its header too
    vt = read_vehicle_test(recoded_test)
    assert vt.conditions == vb.conditions
    np.testing.assert_array_equal(vt.data["speed_mps"], vb.data["speed_mps"])


def test_a_latin1_file_is_a_measurement_error_naming_its_byte_at_every_reader(ttc_twin, tmp_path):
    """A Latin-1 file (a degree sign in the unit line) gave Python callers a raw UnicodeDecodeError
    without the file's name from the rig importer, the vehicle-log importer and read_measurements
    (only the command line named the byte); each now raises the MeasurementError that says which
    byte on which line, and how to convert the file."""
    from vehsim.measurements import MeasurementError

    twin, _ = ttc_twin
    text = twin.read_text(encoding="utf-8").splitlines()
    text[2] = text[2].replace("deg", "\u00b0", 1)
    latin1 = tmp_path / "latin1.dat"
    latin1.write_bytes("\n".join(text).encode("latin-1") + b"\n")
    want = r"latin1.dat: not UTF-8 text: byte 0xb0 on line 3 .*degree sign in Latin-1.*iconv -f latin1"
    with pytest.raises(MeasurementError, match=want):
        import_rig_file(latin1, "ttc", SETS)
    csv_log = tmp_path / "latin1.csv"
    csv_log.write_bytes("Time,VehSpd\n0,1\n0.01,1\n# caf\u00e9\n".encode("latin-1"))
    with pytest.raises(MeasurementError, match=r"latin1.csv: not UTF-8 text: byte 0xe9 on line 4"):
        import_vehicle_log(csv_log, load_vehicle_map(MAP), tmp_path / "o.csv")
    with pytest.raises(MeasurementError, match=r"latin1.csv: not UTF-8 text: byte 0xe9 on line 4"):
        read_measurements(csv_log)
