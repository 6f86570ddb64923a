"""CSV and HDF5 input/output of tire measurements: same content, atomic writes."""

import h5py
import numpy as np
import pytest

from vehsim.analysis.synthetic import make_synthetic
from vehsim.measurements import MeasurementError, read_measurements, write_measurements
from vehsim.measurements.schema import TireMeasurements


@pytest.fixture(scope="module")
def data():
    d = make_synthetic("single", tests=("longitudinal", "lateral"), n_per_sweep=12, seed=3)
    cols = dict(d.columns)
    cols["rig_temperature_C"] = np.linspace(-5, -3, len(d))
    cols["operator"] = np.array(["ab", "cd"] * (len(d) // 2))
    return TireMeasurements(cols, d.report, d.meta)


@pytest.mark.parametrize("suffix", [".csv", ".h5"])
def test_round_trip_keeps_every_column(tmp_path, data, suffix):
    path = write_measurements(tmp_path / f"m{suffix}", data, comment="synthetic test data")
    back = read_measurements(path)
    assert list(back.columns) == list(data.columns)
    for name, values in data.columns.items():
        if values.dtype.kind in "US":
            assert list(back[name]) == list(values)
        else:
            np.testing.assert_allclose(back[name], values, rtol=1e-8)
    assert back.report.n_used == len(data)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]     # no temporary file left


def test_hdf5_datasets_carry_units(tmp_path, data):
    path = write_measurements(tmp_path / "m.h5", data)
    with h5py.File(path) as f:
        g = f["tire_measurements"]
        assert g["Fz_N"].attrs["unit"] == "N"
        assert g["vx_mps"].attrs["unit"] == "m/s"
        assert g["slip_angle_deg"].attrs["unit"] == "deg"
        assert g["snow_depth_m"].attrs["unit"] == "m"


def test_failed_write_leaves_the_old_file(tmp_path, data):
    path = write_measurements(tmp_path / "m.csv", data)
    before = path.read_text()
    with pytest.raises(Exception):
        write_measurements(path, TireMeasurements({"Fz_N": np.ones(2), "x": object()}, data.report))
    assert path.read_text() == before
    assert len(list(tmp_path.iterdir())) == 1


def test_csv_with_ragged_row_names_the_line(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("test,tire,snow,snow_depth_m,vx_mps,Fz_N,slip_ratio,slip_angle_deg,Fx_N,Fy_N\n"
                 "longitudinal,nordic,D7,0.025,8,4000,-0.1,0,-900,0\n"
                 "longitudinal,nordic,D7,0.025,8,4000,-0.1\n")
    with pytest.raises(MeasurementError, match=r"rows \[3\]"):
        read_measurements(p)


def test_csv_rows_are_what_the_csv_module_writes(tmp_path, data):
    """The CSV writer formats a row at a time (issue-19 round 10, 5x faster on 10^5 rows): its bytes
    must be those of ``csv.writer`` with every finite float as ``%.9g``, a non-finite one as an
    empty field, and text quoted where it holds a comma, a quote or a line break."""
    import csv
    import io

    cols = dict(data.columns)
    n = len(data)
    odd = np.linspace(-1e-300, 3e300, n)
    odd[1], odd[2], odd[3] = -0.0, np.inf, np.nan
    cols["odd_value"] = odd
    cols["note"] = np.array(['a,b', 'say "x"', "two\nlines", "", "plain"] * (n // 5) + ["x"] * (n % 5))
    path = write_measurements(tmp_path / "m.csv", TireMeasurements(cols, data.report, data.meta))
    expected = io.StringIO()
    writer = csv.writer(expected)
    names = list(read_measurements(path).columns)      # the writer's column order
    writer.writerow(names)
    for i in range(n):
        writer.writerow([format(float(cols[c][i]), ".9g") if np.asarray(cols[c]).dtype.kind == "f"
                         and np.isfinite(cols[c][i]) else "" if np.asarray(cols[c]).dtype.kind == "f"
                         else str(cols[c][i]) for c in names])
    assert path.read_bytes() == expected.getvalue().encode()
