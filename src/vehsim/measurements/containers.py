"""Channels from binary containers as rig and logger software writes them: MATLAB ``.mat`` files
(versions 4 to 7, and 7.3, which is HDF5) and plain HDF5 files.

A container is recognised by its content, not by its name or the profile's text layout: the
profile still says which channel is which, in which unit and sign convention. So the shipped
``ttc`` profile reads the Tire Test Consortium's ``.mat`` files (one variable per channel, ``ET``,
``V``, ``SA``, ``SL``, ``FX``, ..., and a ``channel`` struct whose ``name`` and ``units`` cell
arrays give each channel's unit) as it reads its text files.

What is a channel
-----------------
Every numeric variable (MAT) or dataset (HDF5) at the file's top level, or inside ``group`` (a MAT
struct or an HDF5 group; a path with ``/`` or ``.``), that is one row or one column of samples.
The most common length above one is the channel length. A variable of one value becomes a
channel holding that value on every row (as TYDEX constants). Everything else (text such as the
TTC's ``tireid``, matrices, other lengths, complex numbers) is skipped and named in the notes.

Units
-----
In order: a ``channel`` struct of ``name`` and ``units`` lists (the TTC's files); the dataset's
``units`` or ``unit`` attribute (HDF5); otherwise none, and the profile must give them.

MATLAB 7.3 conventions decoded here (read with h5py): numeric arrays are stored transposed (a
MATLAB ``N x 1`` column is an HDF5 ``1 x N`` dataset), ``char`` arrays are UTF-16 code units, a
``cell`` array is a dataset of object references into ``#refs#``, a ``struct`` is a group, and
each carries its MATLAB type in the ``MATLAB_class`` attribute.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from ..io.hdf5 import read_hdf5
from .channels import RigChannels
from .helpers import encoding_of
from .schema import MeasurementError, _suggest

__all__ = ["container_kind", "read_container_channels", "foreign_container", "binary_kind", "binary_problem"]

#: The text that opens a MAT file of version 5 to 7.2 (a 116-byte descriptive header).
_MAT5_HEADER = b"MATLAB 5.0 MAT-file"
#: HDF5's signature, at offset 0 or (in a file with a user block, as MATLAB 7.3 writes) 512, 1024, ...
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_UNIT_ATTRIBUTES = ("units", "unit", "Units", "Unit", "UNITS", "UNIT")


def container_kind(path) -> str | None:
    """``"mat"`` (MATLAB 4 to 7.2, read with scipy), ``"hdf5"`` (HDF5, MATLAB 7.3 included) or None
    (a text file or something else), from the file's first bytes."""
    try:
        with open(path, "rb") as f:
            head = f.read(128)
            if head.startswith(_HDF5_SIGNATURE):
                return "hdf5"
            if head.startswith(_MAT5_HEADER):
                return "mat"
            offset = 512
            while True:                       # HDF5 after a user block of 512 * 2^k bytes
                f.seek(offset)
                if f.read(8) == _HDF5_SIGNATURE:
                    return "hdf5"
                offset *= 2
                if offset > f.seek(0, 2):
                    break
            if _looks_like_mat4(head):
                return "mat"
    except OSError:
        return None
    return None


def foreign_container(path) -> str | None:
    """The message for a MAT or HDF5 file given where vehsim reads its own CSV (a reader that goes by
    the suffix, e.g. ``vehsim fit run.mat``), or None for any other file."""
    kind = container_kind(path)
    if kind is None:
        return None
    what = "a MAT file (MATLAB)" if kind == "mat" or str(path).lower().endswith(".mat") else "an HDF5 file"
    return (f"{path}: {what}, not one of vehsim's measurement files (CSV, or HDF5 with vehsim's group); convert it "
            f"as it is with `vehsim import {path} --profile ttc|PROFILE.toml --out DATA.csv` (a rig file) or "
            f"`vehsim import-vehicle {path} --map MAP.toml --out RUN.csv` (a vehicle log), docs/import.md section 5b")


def _looks_like_mat4(head: bytes) -> bool:
    """A MAT version 4 header: five int32 (type 0-52 with the machine format in the thousands digit,
    0 little-endian or 1 big-endian, the byte order of the ints too; rows, columns, imaginary flag
    0/1, name length) and the name's NUL-terminated bytes. A big-endian file is what MATLAB writes
    on a big-endian machine (SPARC, PowerPC, HP-UX), as older rig computers were; scipy reads both."""
    if len(head) < 21:
        return False
    for order, machine in (("<i4", 0), (">i4", 1)):
        mopt, rows, cols, imag, namelen = (int(v) for v in np.frombuffer(head[:20], order))
        if not (mopt // 1000 == machine and 0 <= mopt % 1000 <= 52 and rows >= 0 and cols >= 0 and imag in (0, 1)
                and 1 < namelen <= 64 and 20 + namelen <= len(head)):
            continue
        name = head[20:20 + namelen]
        if name.endswith(b"\x00") and name[:-1].replace(b"_", b"").isalnum():
            return True
    return False


#: Signatures of binary formats vehsim does not read, with what to call them.
_BINARY_SIGNATURES = (
    (b"PK\x03\x04", "a ZIP archive (an Excel .xlsx workbook is one)"),
    (b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1", "an OLE2 compound file (an Excel .xls workbook is one)"),
    (b"TDSm", "a National Instruments TDMS file"),
    (b"MDF ", "an ASAM MDF measurement file"),
    (b"UnFinMF", "an unfinalised ASAM MDF measurement file"),
    (b"PAR1", "a Parquet file"),
    (b"\x1f\x8b", "a gzip-compressed file"),
    (b"%PDF", "a PDF document"),
)


def binary_kind(path) -> str | None:
    """What a binary file that vehsim does not read is (its signature: a ZIP archive such as an
    ``.xlsx`` workbook, an NI TDMS or ASAM MDF file, Parquet, gzip, PDF; or ``"a binary file"`` for
    NUL bytes in its first 8 KiB), or None for a text file (UTF-16 included,
    :func:`~vehsim.measurements.helpers.text_encoding`), a MAT or HDF5 container, or an unreadable
    path. A text reader given such a file would stop at its first byte that is not UTF-8, and
    advice about text encodings would not help."""
    try:
        with open(path, "rb") as f:
            head = f.read(8192)
    except OSError:
        return None
    if container_kind(path) is not None or encoding_of(head) != "utf-8-sig":
        return None                          # a container, or UTF-16 text (its NULs are not binary)
    for signature, name in _BINARY_SIGNATURES:
        if head.startswith(signature):
            return name
    return "a binary file" if b"\x00" in head else None


def binary_problem(path, reads: str) -> str | None:
    """The message for a binary file given where vehsim reads ``reads`` (e.g. "rig files as text
    (TTC, TYDEX, CSV)"), or None if ``path`` is not one (:func:`binary_kind`)."""
    kind = binary_kind(path)
    if kind is None:
        return None
    return (f"{path}: {kind}, not text; vehsim reads {reads}, MAT files (MATLAB 4 to 7.3) and HDF5: export the "
            f"channels from the program that wrote it as one of these (CSV or MAT are the common exports), "
            f"docs/import.md section 5b")


# -- MAT 4 to 7.2 --------------------------------------------------------------------------------
def _mat_variables(path) -> dict:
    from scipy.io import loadmat  # lazy: scipy.io only for MAT files

    try:
        raw = loadmat(str(path), simplify_cells=True)
    except NotImplementedError:  # pragma: no cover - a 7.3 file is found by its HDF5 signature first
        raise MeasurementError(f"{path}: a MATLAB 7.3 file that is not valid HDF5") from None
    except Exception as exc:  # noqa: BLE001 - scipy's many errors of a damaged file
        raise MeasurementError(f"{path}: not a readable MAT file ({type(exc).__name__}: {exc}); save it again "
                               "from MATLAB, or export the channels as text (TTC or CSV layout)") from None
    return {k: v for k, v in raw.items() if not k.startswith("__")}


# -- HDF5 and MATLAB 7.3 -------------------------------------------------------------------------
def _text(value) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "SUO" and value.size == 1:
            return _text(value.reshape(-1)[0])
        if value.dtype.kind in "ui":       # MATLAB char: UTF-16 code units
            return "".join(map(chr, value.T.reshape(-1)))
    return str(value)


def _h5_value(f, node):
    """A dataset or group as Python: arrays (MATLAB's transposition undone), text, lists, dicts."""
    import h5py  # lazy: h5py is imported by the HDF5 readers only

    matlab = node.attrs.get("MATLAB_class")
    matlab = _text(matlab) if matlab is not None else None
    if isinstance(node, h5py.Group):
        return {name: _h5_value(f, child) for name, child in node.items() if not name.startswith("#")}
    if node.attrs.get("MATLAB_empty"):
        return np.zeros(0)
    data = node[()]
    if matlab == "char":
        return _text(np.asarray(data))
    if matlab == "cell" or (isinstance(data, np.ndarray) and h5py.check_ref_dtype(data.dtype) is not None):
        return [_h5_value(f, f[ref]) for ref in np.asarray(data).T.reshape(-1)]
    if matlab is not None and isinstance(data, np.ndarray):
        data = data.T                       # MATLAB writes column-major
    if isinstance(data, (bytes, str)) or (isinstance(data, np.ndarray) and data.dtype.kind in "SUO"):
        return _text(data) if np.size(data) == 1 else [_text(v) for v in np.asarray(data).reshape(-1)]
    return data


def _h5_variables(path, group: str):
    """``(variables, attribute units, the top level's channel struct or None)`` of ``group`` of an HDF5 file."""
    with read_hdf5(path, MeasurementError, "rig file") as f:
        channel = _h5_value(f, f["channel"]) if "channel" in f else None
        node = f
        if group:
            for part in _parts(group):
                if part not in node or not hasattr(node[part], "items"):
                    names = [n for n, v in node.items() if hasattr(v, "items") and not n.startswith("#")]
                    raise MeasurementError(f"{path}: no group {group!r} (at {part!r}){_suggest(part, names)}; "
                                           f"the groups here: {', '.join(names) or 'none'} ([profile] group)")
                node = node[part]
        variables, units = {}, {}
        for name, child in node.items():
            if name.startswith("#"):
                continue
            variables[name] = _h5_summary(f, child)
            for key in _UNIT_ATTRIBUTES:
                if key in child.attrs:
                    units[name] = _text(child.attrs[key]).strip()
                    break
        if "channel" in variables and node is f:
            variables["channel"] = channel          # decoded: the note names it as the units' source
    return variables, units, channel


def _h5_summary(f, node):
    """:func:`_h5_value` of a node that may be a channel; a group (a struct, another block of data)
    or a matrix is not read, only named (an empty dict; a zero-memory array of the matrix's shape)."""
    if hasattr(node, "items"):
        return {}
    if len(node.shape) > 1 and sorted(node.shape)[-2] > 1 and node.dtype.kind in "fiub":
        return np.broadcast_to(np.zeros((), node.dtype), node.shape)
    return _h5_value(f, node)


def _parts(group: str) -> list[str]:
    return [p for p in group.replace(".", "/").split("/") if p]


def _descend(variables: dict, group: str, path) -> dict:
    """The struct at ``group`` of MAT variables."""
    node = variables
    for part in _parts(group):
        if not isinstance(node, dict) or not isinstance(node.get(part), dict):
            names = [n for n, v in node.items() if isinstance(v, dict)] if isinstance(node, dict) else []
            raise MeasurementError(f"{path}: no struct {group!r} (at {part!r}){_suggest(part, names)}; the structs "
                                   f"here: {', '.join(names) or 'none'} ([profile] group)")
        node = node[part]
    return node


def _channel_struct_units(variables: dict, path) -> dict:
    """Name -> unit from a TTC-style ``channel`` struct, if there is one: a struct of ``name`` and
    ``units`` lists, or a struct array whose elements each hold a ``name`` and a ``units``."""
    struct = variables.get("channel")
    if isinstance(struct, list) and struct and all(isinstance(e, dict) and {"name", "units"} <= set(e)
                                                   for e in struct):
        struct = {"name": [e["name"] for e in struct], "units": [e["units"] for e in struct]}  # channel(i).name
    if not isinstance(struct, dict) or "name" not in struct or "units" not in struct:
        return {}
    names, units = struct["name"], struct["units"]
    names = [names] if isinstance(names, str) else [_text(n) for n in names]
    units = [units] if isinstance(units, str) else [_text(u) for u in units]
    if len(names) != len(units):
        raise MeasurementError(f"{path}: the channel struct names {len(names)} channels but gives {len(units)} "
                               "units; fix the file, or give every unit in the profile (override = true)")
    return {n.strip(): u.strip() for n, u in zip(names, units)}


def read_container_channels(path, group: str = "", kind: str | None = None):
    """The channels of a MAT or HDF5 file as :class:`~vehsim.measurements.importers.RigChannels`
    (module docstring: what counts as a channel, where units come from).

    Parameters
    ----------
    path : path-like
    group : str
        The MAT struct or HDF5 group that holds the channels (``[profile] group``); "" for the top level.
    kind : {"mat", "hdf5"}, optional
        :func:`container_kind` of the file, if already known.

    Raises
    ------
    MeasurementError
        Not a MAT or HDF5 file, damaged, no such group, or no channel in it.
    """
    path = Path(path)
    kind = kind or container_kind(path)
    if kind == "mat":
        variables = _mat_variables(path)
        units = _channel_struct_units(variables, path)
        if group:
            variables = _descend(variables, group, path)
        what = "a MAT file" + (f", struct {group}" if group else "")
    elif kind == "hdf5":
        variables, attribute_units, channel = _h5_variables(path, group)
        units = {**attribute_units, **_channel_struct_units({"channel": channel}, path)}
        with open(path, "rb") as f:
            matlab73 = f.read(20).startswith(b"MATLAB 7.3 MAT-file")
        what = ("a MAT file (version 7.3, HDF5)" if matlab73 else "an HDF5 file") + (f", group {group}" if group else "")
    else:
        raise MeasurementError(f"{path}: neither a MAT file nor an HDF5 file (no MATLAB header, no HDF5 signature)")
    arrays, notes = {}, []
    for name, value in variables.items():
        if name == "channel" and _channel_struct_units({"channel": value}, path):
            notes.append(f"channel: the names and units of {len(units)} channels (the units read from it)")
            continue
        if isinstance(value, str):
            notes.append(f"{name} = {value[:80]!r} (text, not a channel)")
            continue
        if isinstance(value, dict):
            notes.append(f"{name}: a struct or group, not a channel (skipped; [profile] group = \"{name}\" reads "
                         "the channels inside a struct or group)")
            continue
        if isinstance(value, list):
            notes.append(f"{name}: a cell array, not a channel (skipped)")
            continue
        data = np.asarray(value)
        if data.dtype.kind == "c":
            notes.append(f"{name}: complex numbers, not a channel (skipped)")
        elif data.dtype.kind not in "fiub":
            notes.append(f"{name}: {data.dtype} values, not a channel (skipped)")
        elif data.ndim > 1 and sorted(data.shape)[-2] > 1:
            notes.append(f"{name}: a {' x '.join(map(str, data.shape))} matrix, not one row or column (skipped)")
        else:
            arrays[name] = data.astype(float).reshape(-1)
    lengths = Counter(a.size for a in arrays.values() if a.size > 1)
    if not lengths:
        where = f" in {group!r}" if group else ""
        raise MeasurementError(f"{path}: no channel{where}: no numeric variable with more than one sample"
                               + (f" ({'; '.join(notes[:6])})" if notes else "")
                               + ("" if group else "; if the channels sit in a struct or group, name it: "
                                  "[profile] group = \"NAME\""))
    n = lengths.most_common(1)[0][0]
    values = {}
    for name, data in arrays.items():
        if data.size == n:
            values[name] = data
        elif data.size == 1:
            values[name] = np.full(n, data[0])
            notes.append(f"{name}: one value ({data[0]:g}), held on every row")
        else:
            notes.append(f"{name}: {data.size} samples, not the {n} of the channels (skipped)")
    found = {name: units.get(name) for name in values}
    return RigChannels(values, found, str(path), tuple(notes), layout=what)
