"""Output paths of every command, checked before the work starts; no output may be an input.

A command declares its outputs once, next to its function: ``p.set_defaults(func=run,
outputs={"plot": "figure", "h5": "hdf5", "out": "dir"})`` (argument ``dest`` -> kind), and tags
every argument that names a file it reads with an :class:`InputFiles` type (``type=INPUT_FILE``,
``type=EFFECT_SPEC``, ...; :class:`vehsim.cli.Parser` records them as ``args.input_files``). The CLI
calls :func:`check_outputs` after parsing and before the command runs, so a path that cannot be
written, or that is one of the command's inputs, stops the run in its first second, with one line.

Kinds, and the suffixes each writes (a suffix outside the list is refused; none is accepted):

* ``"file"``: any file vehsim writes atomically (parents are created): it must not be a directory,
  and the nearest existing folder on its path must be a writable directory;
* ``"hdf5"``: a ``"file"`` written as HDF5 (``.h5``, ``.hdf5``, ``.hdf``);
* ``"table"``: a ``"file"`` written as CSV or HDF5 by its suffix (``.csv``, ``.h5``, ...);
* ``"json"``: a ``"file"`` of JSON text (``.json``);
* ``"figure"``: a ``"file"`` whose suffix matplotlib can write (png, pdf, svg, ...; none means png);
* ``"figure-stem"``: two figures ``STEM_overlay.png`` and ``STEM_residuals.png`` (``vehsim residuals``);
* ``"dir"``: a folder vehsim creates or writes into: it must not be a file, and it (or the nearest
  existing folder above it) must be a writable directory.

The one rule of inputs: a file written (:func:`written_paths`) must not be any file the command
reads, compared by device and inode (so a symlink or a hard link to an input is caught) and by
resolved path (for a file that does not exist yet); nor may two outputs be one file.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import UserError

__all__ = ["OUTPUT_KINDS", "InputFiles", "INPUT_FILE", "EFFECT_SPEC", "EFFECT_LIST", "PARAMS_SOURCE",
           "PROFILE_SOURCE", "check_outputs", "check_output_path", "figure_suffixes", "written_paths",
           "same_file"]

OUTPUT_KINDS = ("file", "hdf5", "table", "json", "figure", "figure-stem", "dir")

#: Suffixes each data kind writes (figure suffixes come from matplotlib, :func:`figure_suffixes`).
KIND_SUFFIXES = {"hdf5": ("h5", "hdf5", "hdf"), "table": ("csv", "h5", "hdf5", "hdf"), "json": ("json",)}

#: What each kind writes, for the messages.
KIND_WRITES = {"hdf5": "HDF5", "table": "CSV or HDF5 by its suffix", "json": "JSON text"}


class InputFiles:
    """argparse ``type`` of an argument that names files the command reads.

    The value is kept as given (a string); :meth:`paths` says which parts of it are file paths, so
    that :func:`check_outputs` can refuse an output that is one of them.

    Parameters
    ----------
    name : str
        Shown by argparse in a usage error.
    paths : callable, optional
        ``text -> list of path strings`` (default: the text itself).
    """

    def __init__(self, name: str, paths=None):
        self.__name__ = name
        self._paths = paths

    def __call__(self, text: str) -> str:
        return text

    def paths(self, text) -> list[str]:
        if text is None:
            return []
        return [p for p in (self._paths(str(text)) if self._paths else [str(text)]) if p]

    def __repr__(self):
        return f"InputFiles({self.__name__!r})"


def _effect_path(text: str) -> list[str]:
    """``FILE.py:NAME`` -> ``[FILE.py]``; ``module:NAME`` (no file) names no path."""
    path, sep, _ = text.rpartition(":")
    return [path] if sep and path else []


def _effect_list_paths(text: str) -> list[str]:
    return [p for item in text.split(",") for p in _effect_path(item.strip())]


def _existing_file(text: str) -> list[str]:
    """A value that is a file name when such a file exists (``--params`` JSON text or file, ``--profile``)."""
    return [text] if text.strip() and Path(text).is_file() else []


#: A file read as a whole (data, runs, vehicle, spec, .tir).
INPUT_FILE = InputFiles("file")
#: ``--effect FILE.py:NAME`` (or ``module:NAME``).
EFFECT_SPEC = InputFiles("effect", _effect_path)
#: ``--add a,FILE.py:NAME,...``.
EFFECT_LIST = InputFiles("effect list", _effect_list_paths)
#: ``--params`` (a JSON object or a JSON file).
PARAMS_SOURCE = InputFiles("params", _existing_file)
#: ``--profile`` (a shipped name or a TOML file).
PROFILE_SOURCE = InputFiles("profile", _existing_file)


def figure_suffixes() -> tuple[str, ...]:
    """The figure formats this matplotlib writes (``savefig``'s), png first; imported only when asked."""
    from matplotlib.backend_bases import FigureCanvasBase  # lazy: matplotlib only when plotting
    return ("png",) + tuple(sorted(set(FigureCanvasBase.get_supported_filetypes()) - {"png"}))


def _user_error(message):
    return UserError(message)


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def written_paths(value, kind: str) -> list[Path]:
    """The files an output of ``kind`` named ``value`` writes (a folder's are not known in advance: [])."""
    path = Path(str(value))
    if kind == "dir":
        return []
    if kind == "figure-stem":
        suffix = path.suffix or ".png"
        base = path.with_suffix("")
        return [Path(f"{base}_overlay{suffix}"), Path(f"{base}_residuals{suffix}")]
    return [path]


def same_file(a, b) -> bool:
    """Whether paths ``a`` and ``b`` are one file: same device and inode when both exist (symlinks
    followed, hard links caught), else the same resolved path."""
    a, b = Path(a), Path(b)
    try:
        sa, sb = os.stat(a), os.stat(b)
    except OSError:
        pass
    else:
        return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)
    try:
        return a.resolve() == b.resolve()
    except (OSError, RuntimeError):     # a symlink loop
        return False


def check_output_path(flag: str, value, kind: str) -> None:
    """Raise :class:`vehsim.cli.UserError` if ``value`` cannot be written as an output of ``kind``.

    Parameters
    ----------
    flag : str
        The option, for the message (``"--plot"``).
    value : str or Path
        The path given.
    kind : one of :data:`OUTPUT_KINDS`
    """
    if kind not in OUTPUT_KINDS:
        raise ValueError(f"unknown output kind {kind!r}; one of {OUTPUT_KINDS}")
    text = str(value)
    if not text.strip():
        raise _user_error(f"{flag} needs a path, got an empty string")
    path = Path(text)
    if kind != "dir":
        example = {"figure": ".png", "figure-stem": ".png", "json": ".json", "table": ".csv"}.get(kind, ".h5")
        if path.is_dir() or text.endswith(("/", os.sep)):
            raise _user_error(f"{flag} {text} is a directory; give a file name, e.g. {path / 'result'}{example}")
        for written in written_paths(path, kind):
            if written.exists() and not os.access(written, os.W_OK):
                raise _user_error(f"{flag} {written} exists and is not writable; choose another file or change "
                                  "its permissions")
        suffix = path.suffix.lstrip(".").lower()
        if suffix and kind in ("figure", "figure-stem"):
            known = figure_suffixes()
            if suffix not in known:
                raise _user_error(f"{flag} {text}: figures are written as {', '.join(known)}; "
                                  f"'.{suffix}' is not a figure format")
        elif suffix and kind in KIND_SUFFIXES and suffix not in KIND_SUFFIXES[kind]:
            raise _user_error(f"{flag} {text}: this file is written as {KIND_WRITES[kind]}, so its name must end in "
                              f"{' or '.join('.' + s for s in KIND_SUFFIXES[kind])}, not '.{suffix}'; e.g. "
                              f"{path.with_suffix('.' + KIND_SUFFIXES[kind][0])}")
        folder = _nearest_existing(path.parent)
    else:
        if path.exists() and not path.is_dir():
            raise _user_error(f"{flag} {text} is a file; give a folder (it is created if missing)")
        folder = _nearest_existing(path)
    if not folder.is_dir():
        raise _user_error(f"{flag} {text}: {folder} is a file, so the folder cannot be created there")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise _user_error(f"{flag} {text}: the folder {folder} is not writable; choose another location")


def _flag(dest: str, flags: dict) -> str:
    return flags.get(dest) or "--" + dest.replace("_", "-")


def input_paths(args) -> list[tuple[str, str]]:
    """``(argument, path)`` of every file the parsed command reads (its :class:`InputFiles` arguments)."""
    out = []
    for dest, (label, kind) in (getattr(args, "input_files", None) or {}).items():
        value = getattr(args, dest, None)
        for item in (value if isinstance(value, (list, tuple)) else [value]):
            out += [(label, p) for p in kind.paths(item)]
    return out


def check_outputs(args) -> None:
    """Check every output the parsed command declared (``args.outputs``: dest -> kind): writable,
    the right suffix, not one of the command's input files (:func:`same_file`), not another output."""
    declared = [("--" + dest.replace("_", "-"), getattr(args, dest, None), kind)
                for dest, kind in (getattr(args, "outputs", None) or {}).items()]
    declared = [(flag, value, kind) for flag, value, kind in declared if value is not None]
    written = [(flag, p) for flag, value, kind in declared if str(value).strip() for p in written_paths(value, kind)]
    inputs = input_paths(args)
    for i, (flag, path) in enumerate(written):
        for label, source in inputs:
            if same_file(path, source):
                via = "" if str(path) == str(source) else f" (the same file as {source})"
                raise _user_error(f"{flag} {path} would overwrite the input {label} {source}{via}; "
                                  "write the output to another file")
        for other_flag, other in written[:i]:
            if same_file(path, other):
                raise _user_error(f"{flag} {path} and {other_flag} {other} are the same file; give each output "
                                  "its own name")
    for flag, value, kind in declared:      # after the clash with an input, the worse mistake
        check_output_path(flag, value, kind)
