"""Name the input file behind a reader's error that does not name one.

Python's UTF-8 decoder ("'utf-8' codec can't decode byte 0xb0 in position 72") and h5py ("Unable to
synchronously open file (file signature not found)") report what failed but not which file. The
CLI knows every file the command reads (its :class:`~vehsim.commands.outputs.InputFiles`
arguments), so :func:`explain_input_error` looks at them and says which one is at fault and how to
fix it; ``None`` when no input explains the error (it is then reported as it is).
"""

from __future__ import annotations

import codecs
from pathlib import Path

from ..io.hdf5 import HDF5_SIGNATURE, HDF5_SUFFIXES, is_hdf5, open_problem
from ..measurements.containers import binary_problem
from .outputs import input_paths

__all__ = ["explain_input_error", "HDF5_SIGNATURE"]


def _first_non_utf8(path: Path):
    """(offset, byte, line number) of the first byte of ``path`` that is not UTF-8, or None."""
    decoder = codecs.getincrementaldecoder("utf-8")()
    offset, lines = 0, 1
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            try:
                decoder.decode(chunk)
            except UnicodeDecodeError as exc:
                bad = exc.start - len(decoder.getstate()[0])   # bytes held back from the previous chunk
                start = max(bad, 0)
                return offset + start, chunk[start], lines + chunk[:start].count(b"\n")
            offset += len(chunk)
            lines += chunk.count(b"\n")
    return None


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
            found = _first_non_utf8(path)
            if found:
                offset, byte, line = found
                hint = " (0xb0 is the degree sign in Latin-1)" if byte == 0xB0 else ""
                return (f"{path}: not UTF-8 text: byte 0x{byte:02x} on line {line} (offset {offset}){hint}; vehsim "
                        f"reads text files as UTF-8 and has no encoding option: save the file as UTF-8, e.g. "
                        f"iconv -f latin1 -t utf-8 {path} > {path.with_name(path.stem + '_utf8' + path.suffix)}")
    if isinstance(exc, OSError) and "signature" in str(exc).lower():
        for path in paths:
            if path.suffix.lower() in HDF5_SUFFIXES and not is_hdf5(path):
                return open_problem(path, exc)          # "not an HDF5 file (no HDF5 signature) ..."
    return None
