"""Rig files with the cells exporters leave: an empty cell, a line that ends with the delimiter,
a cell of text. The files are the TTC text of tests/ttc_rig.py (and a CSV made from it with the
csv module), edited line by line here; no vehsim writer is used."""

from __future__ import annotations

import re


import numpy as np
import pytest

from test_import_containers import SETS, _same_import
from ttc_rig import SI, schedule, write_ttc
from vehsim.measurements import MeasurementError
from vehsim.measurements.importers import import_rig_file, read_csv_channels

FZ = 10            # the FZ column of ttc_rig's channel order
RL = 5             # the RL column (an optional response channel)


@pytest.fixture(scope="module")
def ttc(tmp_path_factory):
    rows, _ = schedule(combined_steps_deg=(3.0,), seed=5)
    path = write_ttc(tmp_path_factory.mktemp("ttc") / "run.dat", rows, SI)
    return path.read_text().splitlines(), import_rig_file(path, "ttc", SETS)


def _edited(tmp_path, lines, name, edit):
    lines = list(lines)
    edit(lines)
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def _set_cell(lines, row, column, value):          # row: data row, 1 = the line after the unit line
    fields = lines[2 + row].split("\t")
    fields[column] = value
    lines[2 + row] = "\t".join(fields)


@pytest.mark.parametrize("column", [FZ, RL])
def test_an_empty_cell_is_a_missing_value_as_nan_is(ttc, tmp_path, column):
    lines, _ = ttc
    empty = import_rig_file(_edited(tmp_path, lines, "empty.dat", lambda ls: _set_cell(ls, 301, column, "")), "ttc",
                            SETS)
    nan = import_rig_file(_edited(tmp_path, lines, "nan.dat", lambda ls: _set_cell(ls, 301, column, "NaN")), "ttc",
                          SETS)
    _same_import(empty, nan)
    assert list(empty.conversions[1:]) == list(nan.conversions[1:])
    if column == FZ:            # a missing load: the row is dropped and named, as for NaN
        assert "dropped 1 rows with a missing speed, load or slip (rows 301)" in empty.conversions


@pytest.mark.parametrize("header_too", [False, True])
def test_lines_ending_with_the_delimiter_read_as_the_plain_file(ttc, tmp_path, header_too):
    lines, plain = ttc

    def edit(ls):
        for k in range(1 if header_too else 3, len(ls)):
            ls[k] += "\t"

    result = import_rig_file(_edited(tmp_path, lines, "trailing.dat", edit), "ttc", SETS)
    _same_import(result, plain)
    assert "every data line ends with the delimiter: its empty last field ignored" in result.conversions
    # the CSV layout: the same rows through the csv module, each row ending with a comma
    names = lines[1].split("\t")
    body = [ln.split("\t") for ln in lines[3:]]
    for trailing, name in (("", "plain.csv"), (",", "trailing.csv")):
        with open(tmp_path / name, "w", newline="") as f:
            f.write(",".join(names) + trailing + "\n")
            for row in body:
                f.write(",".join(row) + trailing + "\n")
    a, b = read_csv_channels(tmp_path / "plain.csv"), read_csv_channels(tmp_path / "trailing.csv")
    assert list(a.values) == list(b.values) == names
    for n in names:
        np.testing.assert_array_equal(a.values[n], b.values[n], err_msg=n)
    assert b.notes == ("every row ends with the delimiter: its empty last field ignored",)


def test_a_text_cell_is_named_with_its_row(ttc, tmp_path):
    lines, _ = ttc
    path = _edited(tmp_path, lines, "text.dat", lambda ls: _set_cell(ls, 301, FZ, "n/a"))
    with pytest.raises(MeasurementError, match=r"channel FZ \(Fz_N\) holds text, not numbers: 'n/a' on data row 301"):
        import_rig_file(path, "ttc", SETS)
    ragged = _edited(tmp_path, lines, "ragged.dat", lambda ls: ls.__setitem__(53, ls[53] + "\t"))
    with pytest.raises(MeasurementError, match=r"lines \[54\] have a different number of fields"):
        import_rig_file(ragged, "ttc", SETS)          # one line's extra field is not a trailing delimiter


def _with_units_row(source, target, units, brackets=False):
    """``source`` (a CSV) with a second header line of units, as loggers export it."""
    lines = source.read_text().splitlines()
    names = lines[0].split(",")
    row = [f"[{units[n]}]" if brackets else units[n] for n in names]
    target.write_text("\n".join([lines[0], ",".join(row), *lines[1:]]) + "\n")
    return target


@pytest.mark.parametrize("brackets", [False, True])
def test_a_second_header_line_of_units_is_read_as_the_units(ttc, tmp_path, brackets):
    # a rig CSV (the TTC rows through the csv module) with its units on line 2 imports with the
    # shipped ttc profile turned to the csv layout (no units of its own) as the TTC text does
    lines, plain = ttc
    names, units = lines[1].split("\t"), lines[2].split("\t")
    with open(tmp_path / "rig.csv", "w", newline="") as f:
        f.write(",".join(names) + "\n")
        for line in lines[3:]:
            f.write(",".join(line.split("\t")) + "\n")
    path = _with_units_row(tmp_path / "rig.csv", tmp_path / "rig_units.csv", dict(zip(names, units)), brackets)
    from vehsim.measurements.profiles import load_profile

    profile = tmp_path / "ttc_csv.toml"
    profile.write_text(open(load_profile("ttc").source).read().replace('layout = "ttc"', 'layout = "csv"'))
    result = import_rig_file(path, str(profile), SETS)
    _same_import(result, plain)
    assert "row 2 holds the channels' units (a second header line): read as their units" in result.conversions
    quoted = tmp_path / "quoted.csv"               # a quoted cell: the csv module's path, not numpy's
    first = lines[3].split("\t")[0]
    quoted.write_text(path.read_text().replace(f"\n{first},", f'\n"{first}",', 1))
    _same_import(import_rig_file(quoted, str(profile), SETS), plain)


def test_a_vehicle_log_with_a_units_line_imports_as_without_it(tmp_path):
    from test_import_containers import _vehicle_log
    from vehsim.measurements.vehicle_import import import_vehicle_log, load_vehicle_map
    from vehsim.measurements.vehicle_tests import read_vehicle_test

    _vehicle_log(tmp_path, "mat")                  # writes brake.csv, the logger's channels at 100 Hz
    plain = tmp_path / "brake.csv"
    names = plain.read_text().splitlines()[0].split(",")
    units = {"Time": "s", "VehSpd": "km/h", "SteerWhlAngle": "deg", "IMU_AccX": "m/s^2", "IMU_AccY": "m/s^2",
             "IMU_YawRate": "deg/s", **{n: "rpm" for n in names if n.startswith("WhlSpd")},
             **{n: "bar" for n in names if n.startswith("BrkPrs")}}
    vmap = load_vehicle_map("example_logger")
    a, done = import_vehicle_log(_with_units_row(plain, tmp_path / "u.csv", units), vmap, tmp_path / "a.csv")
    b, _ = import_vehicle_log(plain, vmap, tmp_path / "b.csv")
    assert "VehSpd: km/h (the log says km/h) -> m/s (* 0.277778): speed_mps" in done
    ta, tb = read_vehicle_test(a).data, read_vehicle_test(b).data
    assert list(ta) == list(tb)
    for column in ta:
        np.testing.assert_array_equal(ta[column], tb[column], err_msg=column)
    wrong = _with_units_row(plain, tmp_path / "w.csv", {**units, "VehSpd": "m/s"})
    with pytest.raises(MeasurementError, match=r"the map says VehSpd is in km/h, the log says m/s"):
        import_vehicle_log(wrong, vmap, tmp_path / "c.csv")


@pytest.mark.parametrize("delimiter, shown", [(";", '";"'), ("\t", '"\\t"')])
def test_a_log_with_another_delimiter_names_the_delimiter_to_set(tmp_path, delimiter, shown):
    # a European (;) or tab-separated export read with the map's default comma: the message says
    # which delimiter to set (it said 'no time column' or 'rows have a different number of fields')
    from test_import_containers import _vehicle_log
    from vehsim.measurements.vehicle_import import import_vehicle_log, load_vehicle_map
    from vehsim.measurements.vehicle_tests import read_vehicle_test

    _vehicle_log(tmp_path, "mat")
    plain = tmp_path / "brake.csv"
    other = tmp_path / "other.csv"
    other.write_text(plain.read_text().replace(",", delimiter))
    vmap = load_vehicle_map("example_logger")
    want = re.escape(f"looks {shown}-separated, not ','-separated: set delimiter = {shown}")
    with pytest.raises(MeasurementError, match=want):
        import_vehicle_log(other, vmap, tmp_path / "o.csv")
    fixed = tmp_path / "map.toml"                # the fix the message gives
    fixed.write_text(open(vmap.source).read().replace("[map]", f"[map]\ndelimiter = {shown}", 1))
    a, _ = import_vehicle_log(other, load_vehicle_map(fixed), tmp_path / "a.csv")
    b, _ = import_vehicle_log(plain, vmap, tmp_path / "b.csv")
    ta, tb = read_vehicle_test(a).data, read_vehicle_test(b).data
    for column in tb:
        np.testing.assert_array_equal(ta[column], tb[column], err_msg=column)
