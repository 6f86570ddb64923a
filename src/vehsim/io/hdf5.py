"""Opening an HDF5 file someone else wrote: what HDF5's refusal means, said as what to do.

HDF5 says "Unable to synchronously open file (...)" for three different situations: the file is
damaged or cut short (or is not HDF5 at all), another program holds HDF5's lock on it (a logger
still writing it), or this process already has it open with other file-locking settings (an
``h5py.File(path)`` in a notebook beside vehsim's ``locking=False``). :func:`open_problem` tells
them apart and says what to do; :func:`read_hdf5` opens for reading and raises it as the caller's
error type.
"""

from __future__ import annotations

import contextlib
import errno
import re
from pathlib import Path

__all__ = ["lock_problem", "open_problem", "read_hdf5", "is_hdf5", "missing_group", "HDF5_SIGNATURE", "HDF5_SUFFIXES"]

#: The 8 bytes an HDF5 file starts with (at offset 0, 512, 1024, ... when a user block precedes it).
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
#: The names vehsim reads as HDF5.
HDF5_SUFFIXES = (".h5", ".hdf5", ".hdf")


def is_hdf5(path) -> bool:
    """Whether ``path`` carries HDF5's signature where HDF5 looks for it."""
    with open(path, "rb") as f:
        for offset in (0, 512, 1024, 2048, 4096):
            f.seek(offset)
            if f.read(8) == HDF5_SIGNATURE:
                return True
    return False


def _detail(exc) -> str:
    """HDF5's own reason, without its generic "Unable to synchronously open file (...)" wrapping."""
    text = str(exc)
    inner = re.search(r"open file \((.*)\)\s*$", text)
    return inner.group(1) if inner else text


def lock_problem(exc) -> str | None:
    """``"held"`` if ``exc`` (from opening an HDF5 file) says another program holds the file's
    HDF5 lock, ``"flags"`` if this process has it open with other file-locking settings, else None."""
    if not isinstance(exc, OSError):
        return None
    text = str(exc).lower()
    if "file locking flag" in text:
        return "flags"
    if "unable to lock file" in text or getattr(exc, "errno", None) in (errno.EAGAIN, errno.EWOULDBLOCK):
        return "held"
    return None


def open_problem(path, exc, what: str = "HDF5 file") -> str:
    """The message for ``exc``, raised opening ``path`` (a ``what``) for reading: which of the
    three situations it is and what to do."""
    kind = lock_problem(exc)
    if kind == "held":
        return (f"{path}: another program has this {what} open for writing (HDF5 file lock: {_detail(exc)}); wait "
                "until it has closed the file (a logger still recording?), or read a copy of it")
    if kind == "flags":
        return (f"{path}: this {what} is open elsewhere in this process with other HDF5 file-locking settings "
                f"({_detail(exc)}); close that handle (an h5py.File(...) of it, e.g. in a notebook), then retry")
    suffix = Path(path).suffix
    with contextlib.suppress(OSError):
        if not is_hdf5(path):
            return (f"{path}: not an HDF5 file (no HDF5 signature), though its name ends in {suffix}; give an HDF5 "
                    "file, or, if it holds CSV text, rename it to .csv")
    return (f"{path}: cannot be read as HDF5 ({_detail(exc)}): the file is damaged or cut short (copied while it "
            "was still being written?); check it, or export it again")


@contextlib.contextmanager
def read_hdf5(path, error=ValueError, what: str = "HDF5 file"):
    """``h5py.File(path, "r")`` as a context manager; a failure to open raises ``error`` with
    :func:`open_problem`'s message (errors inside the block pass through unchanged)."""
    import h5py  # lazy: h5py only for HDF5 files

    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise error(open_problem(path, exc, what)) from None
    with f:
        yield f


def _datasets(f, limit: int):
    """``(paths of up to limit datasets with their shapes, how many there are)`` of an open file."""
    import h5py  # lazy: h5py only for HDF5 files

    found = []

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            found.append(f"/{name} {tuple(obj.shape)}")

    f.visititems(visit)
    return found[:limit], len(found)


def missing_group(path, f, group: str, layout: str, convert: str, limit: int = 6) -> str:
    """The message for an HDF5 file ``f`` (open) without vehsim's group ``group``: what it holds
    (up to ``limit`` of its datasets, found anywhere in it, and how many there are; its top-level
    names when it holds none), vehsim's ``layout``, and ``convert``, how to bring a file laid out by
    another tool into it."""
    shown, total = _datasets(f, limit)
    holds = (f"it holds {total} dataset(s): {', '.join(shown)}{', ...' if total > len(shown) else ''}"
             if total else f"it holds no dataset (top level: {list(f) or 'empty'})")
    return (f"{path}: no group '/{group}', so this is not a vehsim file ({holds}). vehsim reads {layout}. "
            f"{convert}")
