"""Rig files and vehicle logs in MATLAB and HDF5 containers, as the TTC and loggers write them.

The files come from tests/mat_files.py (scipy's MAT writer, and h5py laid out as MATLAB 7.3 lays
out its files) and h5py directly, filled from tests/ttc_rig.py and the shipped braking run; no
vehsim writer is used. Each import must equal the import of the same samples as a text file,
which the TTC and CSV readers (tested on their own) read.
"""

import csv

import h5py
import numpy as np
import pytest

from mat_files import TIRE_ID, write_mat, write_mat4_big_endian
from test_import_vehicle import DATA, MAP, _logger_channels, _run
from ttc_rig import CHANNELS, SI, US, schedule, ttc_channels, write_ttc
from vehsim.cli import main
from vehsim.measurements import MeasurementError, read_measurements
from vehsim.measurements.containers import container_kind, read_container_channels
from vehsim.measurements.importers import import_rig_file
from vehsim.measurements.profiles import load_profile
from vehsim.measurements.vehicle_import import import_vehicle_log, load_vehicle_map
from vehsim.measurements.vehicle_tests import read_vehicle_test

SETS = {"tire": "nordic", "snow": "D7", "snow_depth_m": "0.025"}
COLUMNS = ("vx_mps", "Fz_N", "Fx_N", "Fy_N", "slip_ratio", "slip_angle_deg", "pressure_Pa", "camber_deg",
           "tread_temp_centre_degC", "response_Mz_Nm", "response_loaded_radius_m")


@pytest.fixture(scope="module")
def rig():
    return schedule(combined_steps_deg=(3.0,), seed=5)


@pytest.fixture(scope="module")
def text_imports(rig, tmp_path_factory):
    """The same samples as TTC text at 17 digits (exact round trip), SI and US units."""
    rows, _ = rig
    folder = tmp_path_factory.mktemp("text")
    return {name: import_rig_file(write_ttc(folder / f"{name}.dat", rows, units, digits=17), "ttc", SETS)
            for name, units in (("si", SI), ("us", US))}


def _same_import(a, b):
    assert [(s.kind, s.start, s.stop) for s in a.sweeps] == [(s.kind, s.start, s.stop) for s in b.sweeps]
    assert len(a.data) == len(b.data)
    for column in COLUMNS:
        np.testing.assert_array_equal(np.asarray(a.data[column]), np.asarray(b.data[column]), err_msg=column)


@pytest.mark.parametrize("version", ["5", "7.3"])
@pytest.mark.parametrize("units", ["si", "us"])
def test_a_ttc_mat_file_imports_as_its_text_twin(rig, text_imports, tmp_path, version, units):
    rows, truth = rig
    table = {"si": SI, "us": US}[units]
    path = write_mat(tmp_path / "B1965run18.mat", ttc_channels(rows, table), table, version)
    assert container_kind(path) == ("hdf5" if version == "7.3" else "mat")
    result = import_rig_file(path, "ttc", SETS)
    _same_import(result, text_imports[units])
    assert [s.kind for s in result.sweeps] == [kind for kind, *_ in truth]
    read = result.conversions[0]
    assert read.startswith(f"read {path} as {'a MAT file (version 7.3, HDF5)' if version == '7.3' else 'a MAT file'} "
                           "with profile ttc")
    assert f"tireid = {TIRE_ID!r} (text, not a channel)" in result.conversions
    assert f"channel: the names and units of {len(CHANNELS)} channels (the units read from it)" in result.conversions
    if units == "us":
        assert any(line.startswith("FX: lb -> N") for line in result.conversions)


@pytest.mark.parametrize("byte_order", ["little", "big"])
def test_a_version_4_file_has_no_units_so_the_profile_must_give_them(rig, text_imports, tmp_path, byte_order):
    # big-endian: as MATLAB writes on a big-endian machine (older rig computers), laid out by the test
    rows, _ = rig
    if byte_order == "big":
        path = write_mat4_big_endian(tmp_path / "v4.mat", ttc_channels(rows, SI))
    else:
        path = write_mat(tmp_path / "v4.mat", ttc_channels(rows, SI), SI, "4")
    assert container_kind(path) == "mat"
    with pytest.raises(MeasurementError, match=r"gives no unit for ET; set it in the profile.*no units at all"):
        import_rig_file(path, "ttc", SETS)
    shipped = load_profile("ttc").source
    text = open(shipped).read()
    for name, unit in (("V", "kph"), ("SA", "deg"), ("FX", "N"), ("FY", "N"), ("FZ", "N"), ("ET", "s"),
                       ("IA", "deg"), ("P", "kPa"), ("RST", "degC"), ("TSTI", "degC"), ("TSTC", "degC"),
                       ("TSTO", "degC"), ("AMBTMP", "degC"), ("N", "rpm"), ("RL", "cm"), ("RE", "cm"), ("MX", "N-m"),
                       ("MZ", "N-m"), ("NFX", "none"), ("NFY", "none"), ("SR", "none")):
        text = text.replace(f'{{channel = "{name}"', f'{{channel = "{name}", unit = "{unit}"', 1)
    profile = tmp_path / "ttc_v4.toml"
    profile.write_text(text)
    _same_import(import_rig_file(path, str(profile), SETS), text_imports["si"])


@pytest.mark.parametrize("version", ["5", "7.3"])
def test_channels_inside_a_struct_are_read_when_the_profile_names_it(rig, text_imports, tmp_path, version):
    rows, _ = rig
    path = write_mat(tmp_path / "nested.mat", ttc_channels(rows, SI), SI, version, struct="data")
    with pytest.raises(MeasurementError, match=r'no channel.*\[profile\] group = "NAME"'):
        import_rig_file(path, "ttc", SETS)
    text = open(load_profile("ttc").source).read().replace('layout = "ttc"', 'layout = "mat"\ngroup = "data"')
    profile = tmp_path / "nested.toml"
    profile.write_text(text)
    _same_import(import_rig_file(path, str(profile), SETS), text_imports["si"])
    profile.write_text(text.replace('group = "data"', 'group = "dat"'))
    with pytest.raises(MeasurementError, match=r"no (struct|group) 'dat'.*did you mean 'data'"):
        import_rig_file(path, str(profile), SETS)
    out = tmp_path / "nested.csv"                     # the shipped profile, the group on the command line
    sets = [a for k, v in SETS.items() for a in ("--set", f"{k}={v}")]
    assert main(["import", str(path), "--profile", "ttc", "--group", "data", "--out", str(out), *sets]) == 0
    assert len(read_measurements(out)) == len(text_imports["si"].data)


def test_an_hdf5_file_with_unit_attributes_imports_as_its_text_twin(rig, text_imports, tmp_path):
    """A rig program's own HDF5 layout: channels as 1-D datasets in a nested group, the unit in an
    attribute (some as bytes, some as str, one under 'unit'), a scalar and a text dataset beside them."""
    rows, _ = rig
    values = ttc_channels(rows, SI)
    path = tmp_path / "run18.h5"
    with h5py.File(path, "w") as f:
        g = f.create_group("rig/channels")
        for k, (name, v) in enumerate(values.items()):
            d = g.create_dataset(name, data=v)
            if k % 3 == 0:
                d.attrs["units"] = np.bytes_(SI[name])
            elif k % 3 == 1:
                d.attrs["units"] = SI[name]
            else:
                d.attrs["unit"] = SI[name]
        g.create_dataset("sample_rate_hz", data=50.0)
        g.create_dataset("operator", data="night shift")
        f.create_dataset("rig/notes", data="warm-up at 40 km/h")
    text = open(load_profile("ttc").source).read().replace('layout = "ttc"', 'layout = "hdf5"\ngroup = "rig/channels"')
    profile = tmp_path / "rig_h5.toml"
    profile.write_text(text)
    result = import_rig_file(path, str(profile), SETS)
    _same_import(result, text_imports["si"])
    assert "sample_rate_hz: one value (50), held on every row" in result.conversions
    assert "operator = 'night shift' (text, not a channel)" in result.conversions


def test_container_mistakes_are_named(rig, tmp_path):
    rows, _ = rig
    text_file = write_ttc(tmp_path / "run.dat", rows, SI)
    profile = tmp_path / "mat.toml"
    profile.write_text(open(load_profile("ttc").source).read().replace('layout = "ttc"', 'layout = "mat"'))
    with pytest.raises(MeasurementError, match=r"layout is 'mat', but the file is neither a MAT file nor an HDF5"):
        import_rig_file(text_file, str(profile), SETS)
    good = write_mat(tmp_path / "good.mat", ttc_channels(rows, SI), SI, "5")
    torn = tmp_path / "torn.mat"
    torn.write_bytes(good.read_bytes()[:400])
    with pytest.raises(MeasurementError, match=r"torn.mat: not a readable MAT file"):
        import_rig_file(torn, "ttc", SETS)
    torn73 = tmp_path / "torn73.mat"
    torn73.write_bytes(write_mat(tmp_path / "g73.mat", ttc_channels(rows, SI), SI, "7.3").read_bytes()[:2000])
    with pytest.raises(MeasurementError, match=r"torn73.mat"):
        import_rig_file(torn73, "ttc", SETS)
    import scipy.io
    odd = tmp_path / "odd.mat"
    names = list(CHANNELS)
    scipy.io.savemat(odd, {**{n: np.asarray(v).reshape(-1, 1) for n, v in ttc_channels(rows, SI).items()},
                           "channel": {"name": np.array([names], dtype=object),
                                       "units": np.array([[SI[n] for n in names[:-1]]], dtype=object)}})
    with pytest.raises(MeasurementError, match=rf"names {len(names)} channels but gives {len(names) - 1} units"):
        import_rig_file(odd, "ttc", SETS)
    array = tmp_path / "struct_array.mat"          # channel(i).name, channel(i).units: a 1 x N struct array
    scipy.io.savemat(array, {**{n: np.asarray(v).reshape(-1, 1) for n, v in ttc_channels(rows, SI).items()},
                             "channel": np.array([(n, SI[n]) for n in names],
                                                 dtype=[("name", object), ("units", object)]).reshape(1, -1)})
    assert read_container_channels(array).units["V"] == "kph"
    assert "channel: the names and units of 22 channels (the units read from it)" in \
        import_rig_file(array, "ttc", SETS).conversions
    for bad in (torn, torn73):          # through the command line: one line, no traceback, nothing written
        out = tmp_path / f"{bad.stem}.csv"
        assert main(["import", str(bad), "--profile", "ttc", "--out", str(out),
                     *[a for k, v in SETS.items() for a in ("--set", f"{k}={v}")]]) != 0
        assert not out.exists()


def test_what_is_not_a_channel_is_listed_not_guessed(tmp_path):
    path = tmp_path / "mixed.h5"
    n = 200
    with h5py.File(path, "w") as f:
        f["V"] = np.linspace(10, 11, n)
        f["FX"] = np.linspace(-100, 100, n).reshape(n, 1)      # a column: one channel
        f["matrix"] = np.ones((n, 3))
        f["short"] = np.arange(7.0)
        f["complex"] = np.ones(n) * (1 + 2j)
    rig = read_container_channels(path)
    assert sorted(rig.values) == ["FX", "V"]
    assert rig.values["FX"].shape == (n,)
    notes = " | ".join(rig.notes)
    assert "matrix: a 200 x 3 matrix" in notes and "short: 7 samples, not the 200" in notes
    assert "complex: complex numbers" in notes


def _vehicle_log(tmp_path, kind):
    """The example logger's channels at 100 Hz as a MAT v5 file (time in s, units from a channel
    struct) or an HDF5 file (time in ms, units in attributes), and the CSV twin."""
    run = _run()
    t = np.arange(0, run["time_s"][-1] + 1e-9, 0.01)
    channels = _logger_channels(run, t)
    with open(tmp_path / "brake.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["Time", *channels])
        w.writerows(zip(t, *[v for v, _ in channels.values()]))
    if kind == "mat":
        values = {"Time": t, **{n: v for n, (v, _) in channels.items()}}
        units = {"Time": "s", **{n: u for n, (_, u) in channels.items()}}
        return write_mat(tmp_path / "brake.mat", values, units, "5")
    path = tmp_path / "brake.h5"
    with h5py.File(path, "w") as f:
        g = f.create_group("log")
        g["Time"] = t * 1000.0
        g["Time"].attrs["units"] = "ms"
        for name, (v, u) in channels.items():
            g[name] = v
            g[name].attrs["units"] = u
    return path


@pytest.mark.parametrize("kind", ["mat", "hdf5"])
def test_a_vehicle_log_in_a_container_imports_as_its_csv_twin(tmp_path, kind):
    log = _vehicle_log(tmp_path, kind)
    vmap = load_vehicle_map(MAP)
    if kind == "hdf5":
        text = open(vmap.source).read().replace("[map]", '[map]\ngroup = "log"', 1)
        (tmp_path / "map.toml").write_text(text)
        vmap = load_vehicle_map(tmp_path / "map.toml")
    out, done = import_vehicle_log(log, vmap, tmp_path / f"from_{kind}.csv")
    assert done[0].startswith(f"read {log} ({'MAT' if kind == 'mat' else 'HDF5'},")
    assert "VehSpd: km/h (the log says km/h) -> m/s (* 0.277778): speed_mps" in done
    twin, _ = import_vehicle_log(tmp_path / "brake.csv", load_vehicle_map(MAP), tmp_path / "from_csv.csv")
    a, b = read_vehicle_test(out), read_vehicle_test(twin)
    for column in ("time_s", "speed_mps", "steer_deg", "yaw_rate_radps", "wheel_speed_FL_radps"):
        np.testing.assert_allclose(a.data[column], b.data[column], rtol=1e-12, atol=1e-12, err_msg=column)
    np.testing.assert_allclose(a.torque, b.torque, rtol=1e-12, atol=1e-9)
    shipped = read_vehicle_test(DATA / "vt_brake_25mm.csv")     # the pressures came back as the run's torques
    n = min(len(shipped.data["time_s"]), len(a.data["time_s"]))
    np.testing.assert_allclose(a.torque[:n], shipped.torque[:n], atol=1e-6 * np.max(np.abs(shipped.torque)))


def test_a_container_given_to_a_command_that_reads_vehsim_files_points_at_import(rig, tmp_path, capsys):
    """`vehsim fit run.mat` used to say the file is not UTF-8 and to iconv it; it now names the
    container and the import command that reads it as it is."""
    rows, _ = rig
    for version in ("5", "7.3"):
        path = write_mat(tmp_path / f"run{version.replace('.', '')}.mat", ttc_channels(rows, SI), SI, version)
        assert main(["fit", str(path), "--model", "single"]) == 2
        err = capsys.readouterr().err
        assert "a MAT file (MATLAB), not one of vehsim's measurement files" in err
        assert f"vehsim import {path} --profile" in err and "iconv" not in err
        assert main(["diagnose-vehicle", str(path)]) == 2
        assert f"vehsim import-vehicle {path} --map" in capsys.readouterr().err


def _binary_files(folder):
    """Binary files as other programs write them, made here: an .xlsx (a real ZIP archive, by the
    zipfile module), the first bytes of an NI TDMS file and of an ASAM MDF file (their signatures,
    as the formats define them), and bytes with NULs and no signature (a raw logger dump)."""
    import zipfile

    xlsx = folder / "run.xlsx"
    with zipfile.ZipFile(xlsx, "w") as z:
        z.writestr("[Content_Types].xml", "<Types/>")
        z.writestr("xl/worksheets/sheet1.xml", "<worksheet><sheetData/></worksheet>")
    tdms = folder / "run.tdms"
    tdms.write_bytes(b"TDSm" + (14).to_bytes(4, "little") + (4713).to_bytes(4, "little") + bytes(200))
    mdf = folder / "run.dat"
    mdf.write_bytes(b"MDF     4.10    amdf6.0 " + bytes(40) + b"\xff\xfe" * 50)
    dump = folder / "dump.txt"
    dump.write_bytes(b"ET\tV\tSA\n" + bytes(range(256)) * 4)
    return {"ZIP archive": xlsx, "TDMS": tdms, "ASAM MDF": mdf, "a binary file": dump}


def test_a_binary_file_is_named_not_sent_to_iconv(tmp_path, capsys):
    """A rig or logger export in a binary format vehsim does not read (an Excel workbook, NI TDMS,
    MDF for the rig import) used to stop the text reader at its first byte that is not UTF-8, with
    advice to re-encode it; it is now named, with what vehsim reads instead."""
    for kind, path in _binary_files(tmp_path).items():
        with pytest.raises(MeasurementError, match=rf"{path.name}: .*{kind}.*not text; vehsim reads rig files"):
            import_rig_file(path, "ttc", SETS)
        out = tmp_path / f"{path.stem}.csv"
        assert main(["import", str(path), "--profile", "ttc", "--out", str(out),
                     *[a for k, v in SETS.items() for a in ("--set", f"{k}={v}")]]) == 2
        err = capsys.readouterr().err
        assert kind in err and "iconv" not in err and "Traceback" not in err and not out.exists()
        if kind != "ASAM MDF":      # MDF is a vehicle log format vehsim reads (asammdf)
            with pytest.raises(MeasurementError, match=r"not text; vehsim reads vehicle logs as CSV, MDF4"):
                import_vehicle_log(path, load_vehicle_map("example_logger"), tmp_path / "log.csv")
    latin1 = tmp_path / "latin1.dat"         # a text file in another encoding: re-encoding is the fix
    latin1.write_bytes("title\nET\tSA\ns\t\xb0\n0\t1\n".encode("latin-1"))
    assert main(["import", str(latin1), "--profile", "ttc", "--out", str(tmp_path / "l.csv"),
                 *[a for k, v in SETS.items() for a in ("--set", f"{k}={v}")]]) == 2
    assert "iconv" in capsys.readouterr().err
