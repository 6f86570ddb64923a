"""MAT files as MATLAB and the TTC write them, made without vehsim.

Versions 4 and 5 come from scipy's own writer (``scipy.io.savemat``); a big-endian version 4 file,
which scipy does not write (it writes the machine's byte order), is laid out here from the
format's definition (MathWorks, "MAT-File Format", Level 4: per variable five int32, the type
``1000 * machine + 10 * precision + kind`` with machine 1 IEEE big-endian, rows, columns,
imaginary flag, name length; the NUL-terminated name; the values column by column). Version 7.3 is HDF5 laid out
here with h5py the way MATLAB lays it out (MathWorks, "MAT-File Versions"; the layout as h5dump
shows a MATLAB 7.3 file): a 512-byte user block holding MATLAB's text header, every variable a
dataset with its ``MATLAB_class`` attribute, numeric arrays transposed (a MATLAB ``N x 1`` column
is an HDF5 ``1 x N`` dataset), ``char`` arrays as UTF-16 code units, a ``cell`` array a dataset of
object references into the ``#refs#`` group, a ``struct`` a group.
"""

import h5py
import numpy as np
import scipy.io

TIRE_ID = "Hoosier 43075 16x7.5-10 R25B, 7 inch rim"


def write_mat(path, channels: dict, units: dict, version: str = "5", struct: str = ""):
    """A TTC-style MAT file: one ``N x 1`` double per channel, a ``channel`` struct of ``name`` and
    ``units`` cell arrays, the text variables ``tireid`` and ``testid``. ``version``: "4", "5" or
    "7.3". ``struct``: put the channels into a struct of this name instead of the top level."""
    names = list(channels)
    if version == "7.3":
        return _write_mat73(path, channels, units, struct)
    columns = {n: np.asarray(channels[n], float).reshape(-1, 1) for n in names}
    if version == "4":          # version 4 holds matrices only: no struct, no text, no cells
        scipy.io.savemat(path, columns, format="4")
        return path
    cell = lambda items: np.array([[x for x in items]], dtype=object)  # noqa: E731 - a 1 x N cell
    variables = {"channel": {"name": cell(names), "units": cell([units[n] for n in names])},
                 "tireid": TIRE_ID, "testid": "Cornering, Drive/Brake"}
    if struct:
        variables[struct] = columns
    else:
        variables.update(columns)
    scipy.io.savemat(path, variables, format="5")
    return path


def write_mat4_big_endian(path, channels: dict):
    """A MAT version 4 file as MATLAB writes it on a big-endian machine: one ``N x 1`` double per channel."""
    with open(path, "wb") as f:
        for name, values in channels.items():
            column = np.asarray(values, float).reshape(-1)
            f.write(np.array([1000, column.size, 1, 0, len(name) + 1], ">i4").tobytes())
            f.write(name.encode("ascii") + b"\0")
            f.write(column.astype(">f8").tobytes())
    return path


def _char(group, name, text):
    d = group.create_dataset(name, data=np.array([ord(c) for c in text], np.uint16).reshape(-1, 1))
    d.attrs["MATLAB_class"] = np.bytes_("char")
    d.attrs["MATLAB_int_decode"] = np.int32(2)
    return d


def _write_mat73(path, channels, units, struct):
    names = list(channels)
    with h5py.File(path, "w", userblock_size=512) as f:
        refs = f.create_group("#refs#")
        home = f
        if struct:
            home = f.create_group(struct)
            home.attrs["MATLAB_class"] = np.bytes_("struct")
        for name in names:
            d = home.create_dataset(name, data=np.asarray(channels[name], float).reshape(1, -1))
            d.attrs["MATLAB_class"] = np.bytes_("double")
        channel = f.create_group("channel")
        channel.attrs["MATLAB_class"] = np.bytes_("struct")
        for field, items in (("name", names), ("units", [units[n] for n in names])):
            targets = [_char(refs, f"{field}_{i}", text).ref for i, text in enumerate(items)]
            d = channel.create_dataset(field, data=np.array(targets, dtype=h5py.ref_dtype).reshape(-1, 1))
            d.attrs["MATLAB_class"] = np.bytes_("cell")
        _char(f, "tireid", TIRE_ID)
        _char(f, "testid", "Cornering, Drive/Brake")
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Dec 21 23:00:00 2026 HDF5 schema 1.00 ."
    with open(path, "r+b") as fh:       # the user block: text, subsystem offset, version 0x0200, "IM"
        fh.write(header.ljust(116, b" ") + bytes(8) + b"\x00\x02" + b"IM")
    return path
