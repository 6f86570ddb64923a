"""HDF5 files vehsim cannot open say why and what to do (vehsim.io.hdf5).

HDF5 answers "Unable to synchronously open file (...)" for a damaged or non-HDF5 file, for a file
another program holds HDF5's lock on (a logger still writing it), and for a file this process has
open with other locking settings. Every reader of other tools' files names the file and the case.
The files are made here with h5py and raw bytes, not with vehsim's writers.
"""

import subprocess
import sys

import h5py
import pytest

from vehsim.cli import main
from vehsim.io import load_results
from vehsim.io.hdf5 import lock_problem, open_problem
from vehsim.measurements import MeasurementError, read_measurements
from vehsim.measurements.vehicle import read_vehicle_measurements
from vehsim.measurements.vehicle_tests import read_vehicle_test

READERS = [(read_measurements, MeasurementError), (read_vehicle_measurements, MeasurementError),
           (read_vehicle_test, MeasurementError), (load_results, ValueError)]


def _hdf5(path):
    with h5py.File(path, "w") as f:
        f["x"] = [1.0, 2.0]
    return path


@pytest.mark.parametrize(("reader", "error"), READERS)
def test_a_damaged_file_is_named_and_called_damaged_or_not_hdf5(tmp_path, reader, error):
    path = tmp_path / "cut.h5"
    path.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(range(256)) * 4)      # the signature, then nonsense
    with pytest.raises(error) as info:
        reader(path)
    text = str(info.value)
    assert str(path) in text and "cannot be read as HDF5" in text and "export it again" in text


@pytest.mark.parametrize(("reader", "error"), READERS)
def test_a_file_open_with_other_locking_in_this_process_says_so(tmp_path, reader, error):
    path = _hdf5(tmp_path / "held.h5")
    with h5py.File(path, "r", locking=False):
        with pytest.raises(error) as info:
            reader(path)
    text = str(info.value)
    assert str(path) in text and "open elsewhere in this process" in text and "close that handle" in text
    assert "damaged" not in text


def test_a_file_another_program_is_writing_says_so(tmp_path):
    path = _hdf5(tmp_path / "logging.h5")
    writer = subprocess.Popen([sys.executable, "-c", f"import h5py, sys, time\nf = h5py.File({str(path)!r}, 'a')\n"
                               "print('open', flush=True)\nsys.stdin.read()"], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert writer.stdout.readline().strip() == "open"
        for reader, error in READERS:
            with pytest.raises(error) as info:
                reader(path)
            text = str(info.value)
            assert str(path) in text and "another program has this" in text and "open for writing" in text
    finally:
        writer.stdin.close()
        writer.wait(timeout=30)
    with pytest.raises(MeasurementError, match="no group"):       # closed: it opens, and is read as what it is
        read_measurements(path)


def test_the_cli_prints_the_reason_in_one_line(tmp_path, capsys):
    path = tmp_path / "cut.h5"
    path.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 64)
    assert main(["diagnose", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vehsim: error: ") and str(path) in err and "cannot be read as HDF5" in err
    assert err.count("\n") == 1


def test_lock_problem_reads_hdf5s_messages():
    assert lock_problem(OSError("Unable to synchronously open file (file locking flag values don't match)")) == "flags"
    assert lock_problem(BlockingIOError(11, "Unable to synchronously open file (unable to lock file, errno = 11)")) == "held"
    assert lock_problem(OSError("Unable to synchronously open file (bad superblock version number)")) is None
    assert lock_problem(ValueError("unable to lock file")) is None
    assert "cannot be read as HDF5" in open_problem("f.h5", OSError("truncated file"))


def _daq_file(path):
    """An HDF5 file laid out as a data logger might: channels in nested groups, a unit attribute,
    written with h5py alone (not with vehsim's writers)."""
    import numpy as np

    with h5py.File(path, "w") as f:
        run = f.create_group("daq").create_group("run_001")
        for name in ("Fx_N", "Fy_N", "SA_deg", "SL", "FZ_N", "V_kph", "time"):
            run.create_dataset(name, data=np.linspace(0.0, 1.0, 50)).attrs["unit"] = "raw"
        f.attrs["logger"] = "not vehsim"
    return path


def test_a_file_laid_out_by_another_tool_says_what_it_holds_and_how_to_convert_it(tmp_path):
    path = _daq_file(tmp_path / "daq.h5")
    for reader, command in ((read_measurements, "vehsim import "), (read_vehicle_measurements, "vehsim import-vehicle ")):
        with pytest.raises(MeasurementError) as info:
            reader(path)
        text = str(info.value)
        assert str(path) in text and "not a vehsim file" in text
        assert "7 dataset(s)" in text and "/daq/run_001/Fx_N (50,)" in text and ", ..." in text   # 6 shown of 7
        assert command in text and "docs/import.md" in text


def test_an_empty_hdf5_file_says_it_holds_nothing(tmp_path):
    path = tmp_path / "empty.h5"
    with h5py.File(path, "w") as f:
        f.create_group("other")
    with pytest.raises(MeasurementError, match=r"holds no dataset \(top level: \['other'\]\)"):
        read_measurements(path)
