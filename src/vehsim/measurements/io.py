"""Read and write tire measurements as CSV or HDF5 (same columns, same validation).

HDF5 layout: a group ``/tire_measurements`` with one 1-D dataset per column (text as UTF-8
strings), each with a ``unit`` attribute, and the group attribute ``format =
"vehsim-tire-measurements/1"``. Files are written under a temporary name in the target folder and
then :func:`os.replace`-d, so a reader never sees half a file.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..io.hdf5 import HDF5_SUFFIXES, missing_group, read_hdf5
from .containers import foreign_container
from .csvfast import read_csv_arrays, read_csv_columns
from .schema import COLUMNS, MeasurementError, TireMeasurements, one_row_per_combined_sample, validate_columns

__all__ = ["read_measurements", "write_measurements", "read_csv_columns", "atomic_path", "HDF5_GROUP"]

#: HDF5 group holding the measurement columns.
HDF5_GROUP = "tire_measurements"
FORMAT = "vehsim-tire-measurements/1"


def _read_hdf5_columns(path) -> tuple[dict, dict]:
    with read_hdf5(path, MeasurementError, "tire measurement file") as f:
        if HDF5_GROUP not in f:
            raise MeasurementError(missing_group(
                path, f, HDF5_GROUP, f"tire measurements as one dataset per column in '/{HDF5_GROUP}' "
                "(docs/diagnosis.md, section 1)",
                "A rig's own file: convert it with `vehsim import FILE --profile NAME|PROFILE.toml --out DATA.h5` "
                "(docs/import.md; it reads HDF5 and MAT files as they are, one dataset per channel, `[profile] "
                "group` naming the group that holds them), which maps channels, units and sign convention."))
        g = f[HDF5_GROUP]
        cols = {}
        for name, ds in g.items():
            values = ds[()]
            if values.dtype.kind in "SO":
                values = np.array([v.decode() if isinstance(v, bytes) else str(v) for v in values], dtype=str)
            cols[name] = values
        order = json.loads(g.attrs.get("column_order", "[]")) or list(cols)
        meta = json.loads(g.attrs.get("meta", "{}"))
    return {k: cols[k] for k in order if k in cols} | {k: v for k, v in cols.items() if k not in order}, meta


def read_measurements(path, *, exclude_invalid: bool = False, check_angle_unit: bool = True,
                      convention: str = "vehsim", check_convention: bool = True,
                      keep_duplicates: bool = False) -> TireMeasurements:
    """Read and validate tire measurements from a CSV or HDF5 file.

    Parameters
    ----------
    path : str or Path
        ``.csv``, or ``.h5``/``.hdf5`` with the layout of this module.
    exclude_invalid, check_angle_unit : bool
        See :func:`vehsim.measurements.schema.validate_columns`.
    convention : {"vehsim", "sae", "iso", "adapted-iso"}
        Sign convention of the file, converted to vehsim's before validation (``docs/conventions.md``).
    check_convention, keep_duplicates : bool
        See :func:`vehsim.measurements.schema.validate_columns`.

    Returns
    -------
    TireMeasurements
        With ``.report`` saying how many rows were used and why any were excluded.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"measurement file {path} does not exist")
    if path.suffix.lower() in HDF5_SUFFIXES:
        raw, meta = _read_hdf5_columns(path)
    else:
        foreign = foreign_container(path)
        if foreign:
            raise MeasurementError(foreign)
        raw, meta = read_csv_arrays(path), {}
    return validate_columns(raw, str(path), exclude_invalid=exclude_invalid,
                            check_angle_unit=check_angle_unit, meta=meta, convention=convention,
                            check_convention=check_convention, keep_duplicates=keep_duplicates)


_SUFFIX_UNITS = {"_N": "N", "_m": "m", "_mps": "m/s", "_deg": "deg", "_rad": "rad", "_s": "s", "_Pa": "Pa",
                 "_kmh": "km/h", "_radps": "rad/s"}


def _unit_from_name(name: str) -> str:
    """Unit of an extra column from its name's suffix (``depth_m`` -> ``m``), else ``""`` (unknown)."""
    for suffix, unit in _SUFFIX_UNITS.items():
        if name.endswith(suffix):
            return unit
    return ""


def _quoted(text: str) -> str:
    """A CSV field as ``csv.writer`` writes it (QUOTE_MINIMAL)."""
    if any(c in text for c in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def _csv_column(values: np.ndarray) -> tuple[str, list]:
    """``(format, cells)`` of one column: floats as ``%.9g`` (a non-finite value as an empty field),
    anything else as its text, quoted as ``csv.writer`` would."""
    if values.dtype.kind == "f":
        values = values.astype(float)
        finite = np.isfinite(values)
        if finite.all():
            return "%.9g", values.tolist()
        return "%s", ["%.9g" % v if ok else "" for v, ok in zip(values.tolist(), finite.tolist())]
    return "%s", [_quoted(str(v)) for v in values.tolist()]


def _write_csv_rows(f, names, columns) -> None:
    """The header and the rows, byte for byte as ``csv.writer`` with ``%.9g`` floats, one ``%``
    per row instead of a Python call per value (5x faster on 10^5 rows)."""
    csv.writer(f).writerow(names)
    if not names:
        return
    formats, cells = zip(*[_csv_column(np.asarray(columns[n])) for n in names])
    row = ",".join(formats)
    f.writelines(row % r + "\r\n" for r in zip(*cells))


def write_measurements(path, data: TireMeasurements, comment: str | None = None) -> Path:
    """Write measurements to ``.csv`` or ``.h5``/``.hdf5`` atomically; returns the path.

    Parameters
    ----------
    path : str or Path
        Target file; the suffix picks the format. Written under a temporary name, then replaced.
    data : TireMeasurements
        E.g. from :func:`read_measurements` or :func:`vehsim.analysis.synthetic.make_synthetic`.
    comment : str, optional
        Lines written as ``#`` lines before the CSV header (readers skip them) or as the HDF5
        group attribute ``comment``.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    columns = one_row_per_combined_sample(data.columns)     # a combined row is written once
    names = list(columns)
    with atomic_path(path) as tmp:
        if path.suffix.lower() in HDF5_SUFFIXES:
            import h5py  # lazy: h5py only for HDF5 files
            with h5py.File(tmp, "w") as f:
                g = f.create_group(HDF5_GROUP)
                g.attrs["format"] = FORMAT
                g.attrs["column_order"] = json.dumps(names)
                g.attrs["meta"] = json.dumps(dict(data.meta), default=str)
                if comment:
                    g.attrs["comment"] = comment
                for name in names:
                    values = np.asarray(columns[name])
                    if values.dtype.kind in "US":
                        ds = g.create_dataset(name, data=values.astype(object), dtype=h5py.string_dtype("utf-8"))
                    else:
                        ds = g.create_dataset(name, data=values.astype(float))
                    ds.attrs["unit"] = COLUMNS[name][0] if name in COLUMNS else _unit_from_name(name)
                    if name in COLUMNS:
                        ds.attrs["description"] = COLUMNS[name][1]
        else:
            with open(tmp, "w", newline="", encoding="utf-8") as f:
                if comment:
                    for line in comment.splitlines():
                        f.write(f"# {line}\n")
                _write_csv_rows(f, names, columns)
    return path
