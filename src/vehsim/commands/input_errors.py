"""Name the input file behind a reader's error that does not name one.

Python's UTF-8 decoder ("'utf-8' codec can't decode byte 0xb0 in position 72") and h5py ("Unable to
synchronously open file (file signature not found)") report what failed but not which file. The
CLI knows every file the command reads (its :class:`~vehsim.commands.outputs.InputFiles`
arguments), so :func:`explain_input_error` looks at them and says which one is at fault and how to
fix it; ``None`` when no input explains the error (it is then reported as it is).
"""

from __future__ import annotations

from pathlib import Path

from ..io.hdf5 import HDF5_SIGNATURE, HDF5_SUFFIXES, is_hdf5, open_problem
from ..measurements.containers import binary_problem
from ..measurements.helpers import not_utf8_problem
from .outputs import input_paths

__all__ = ["explain_input_error", "HDF5_SIGNATURE"]


def explain_input_error(exc: BaseException, args) -> str | None:
    """One line naming the input file behind ``exc`` (a decode or HDF5 error), or None."""
    paths = [Path(p) for _, p in input_paths(args)]
    paths = [p for p in dict.fromkeys(paths) if p.is_file()]
    if isinstance(exc, UnicodeDecodeError):
        for path in paths:
            if path.suffix.lower() in HDF5_SUFFIXES:
                continue
            binary = binary_problem(path, "measurements as text (CSV, TTC, TYDEX)")
            if binary:                    # an .xlsx, a TDMS file, ...: re-encoding would not help
                return binary
            problem = not_utf8_problem(path)
            if problem:
                return problem
    if isinstance(exc, OSError) and "signature" in str(exc).lower():
        for path in paths:
            if path.suffix.lower() in HDF5_SUFFIXES and not is_hdf5(path):
                return open_problem(path, exc)          # "not an HDF5 file (no HDF5 signature) ..."
    return None
