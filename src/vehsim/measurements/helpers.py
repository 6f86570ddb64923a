"""What every measurement reader shares, in a leaf module: the error type and small column helpers.

:class:`MeasurementError` is the one error of bad measurement data (tire rig, vehicle tests,
imported rig files); :func:`suggest` names the nearest valid word, :func:`rows_text` lists row
numbers and :func:`row_ranges` their runs (``3-5, 9``); :func:`level_ids` clusters a nominal load
or speed into levels; :func:`parse_numeric` reads a column of text as numbers and
:func:`first_text_cell` finds what makes it text; :func:`lines_from` hands a text's lines to
numpy's C reader one at a time; :func:`text_encoding` says how a text file is encoded (UTF-8, or
UTF-16 as Excel's "Unicode Text" export and Windows tools write it) and :func:`not_utf8_problem`
what is wrong with one that is neither.
"""

from __future__ import annotations

import codecs
import difflib
from pathlib import Path
from typing import Sequence

import numpy as np

__all__ = ["MeasurementError", "suggest", "rows_text", "row_ranges", "level_ids", "parse_numeric", "first_text_cell",
           "lines_from", "text_encoding", "encoding_of", "not_utf8_problem", "MAX_ROWS_LISTED"]

#: Rows listed in an error message before "... and N more".
MAX_ROWS_LISTED = 12


def text_encoding(path) -> str:
    """The encoding to read the text file ``path`` with: ``"utf-16"`` after a UTF-16 byte-order
    mark (Excel's "Unicode Text" export, Windows PowerShell 5's ``Out-File``), ``"utf-16-le"`` or
    ``"utf-16-be"`` for UTF-16 without one (every other byte of the first 4 KiB a NUL, the others
    not), else ``"utf-8-sig"`` (UTF-8, a byte-order mark skipped). An unreadable path gives
    ``"utf-8-sig"`` (the reader then says what is wrong)."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return "utf-8-sig"
    return encoding_of(head)


def encoding_of(head: bytes) -> str:
    """:func:`text_encoding` of a file's first bytes (4 KiB or more)."""
    head = head[:4096]
    if head.startswith((b"\xff\xfe", b"\xfe\xff")) and not head.startswith(b"\xff\xfe\x00\x00"):
        return "utf-16"
    head = head[:len(head) // 2 * 2]
    if len(head) >= 8 and b"\x00" in head:
        even, odd = head[0::2], head[1::2]
        for zeros, others, name in ((odd, even, "utf-16-le"), (even, odd, "utf-16-be")):
            if zeros.count(0) >= 0.95 * len(zeros) and others.count(0) <= 0.05 * len(others):
                return name
    return "utf-8-sig"


def first_non_utf8(path):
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


def not_utf8_problem(path) -> str | None:
    """The message for a text file that is not UTF-8 (nor UTF-16, :func:`text_encoding`): its first
    such byte and line, and how to convert it; None if the file decodes (or cannot be read)."""
    path = Path(path)
    try:
        if text_encoding(path) != "utf-8-sig":
            return None
        found = first_non_utf8(path)
    except OSError:
        return None
    if not found:
        return None
    offset, byte, line = found
    hint = " (0xb0 is the degree sign in Latin-1)" if byte == 0xB0 else ""
    return (f"{path}: not UTF-8 text: byte 0x{byte:02x} on line {line} (offset {offset}){hint}; vehsim reads text "
            f"files as UTF-8 (or UTF-16) and has no encoding option: save the file as UTF-8, e.g. iconv -f latin1 "
            f"-t utf-8 {path} > {path.with_name(path.stem + '_utf8' + path.suffix)}")


class MeasurementError(ValueError):
    """Measurement data that cannot be used as given; the message says what and how to fix it."""


def suggest(word: str, choices: Sequence[str]) -> str:
    """`` (did you mean 'x'?)`` for the choice nearest to ``word`` (or equal but for case), else ``""``."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.5)
    if not close:
        close = [c for c in choices if c.lower() == str(word).lower()]
    return f" (did you mean {close[0]!r}?)" if close else ""


def rows_text(rows) -> str:
    """Row numbers for a message: the first ``MAX_ROWS_LISTED``, then ``and N more``."""
    rows = list(rows)
    shown = ", ".join(str(r) for r in rows[:MAX_ROWS_LISTED])
    more = f" and {len(rows) - MAX_ROWS_LISTED} more" if len(rows) > MAX_ROWS_LISTED else ""
    return shown + more


def row_ranges(rows) -> str:
    """``[3, 4, 5, 9]`` -> ``"3-5, 9"`` (1-based data rows): the first ``MAX_ROWS_LISTED`` runs, then
    ``and N more``."""
    rows = np.asarray(rows, dtype=int)
    if rows.size == 0:
        return ""
    breaks = np.flatnonzero(np.diff(rows) != 1)
    starts, stops = np.r_[rows[0], rows[breaks + 1]], np.r_[rows[breaks], rows[-1]]
    parts = [f"{a}" if a == b else f"{a}-{b}" for a, b in zip(starts, stops)]
    more = f" and {len(parts) - MAX_ROWS_LISTED} more" if len(parts) > MAX_ROWS_LISTED else ""
    return ", ".join(parts[:MAX_ROWS_LISTED]) + more


def level_ids(values: np.ndarray, rel_gap: float = 0.05, abs_gap: float = 1e-9) -> np.ndarray:
    """Cluster a 1-D variable into levels: sorted values split where the gap exceeds ``rel_gap``
    of the value (a rig holds a nominal load or speed within a few per cent)."""
    order = np.argsort(values, kind="stable")
    v = values[order]
    gaps = np.diff(v) > np.maximum(rel_gap * np.abs(v[1:]), abs_gap)
    ids_sorted = np.concatenate([[0], np.cumsum(gaps)])
    ids = np.empty(len(values), dtype=int)
    ids[order] = ids_sorted
    return ids


def parse_numeric(values) -> tuple[np.ndarray, np.ndarray]:
    """Column as float plus a mask of entries that are not numbers (text, empty)."""
    arr = np.asarray(values)
    if arr.dtype.kind in "fiub":
        return arr.astype(float), np.zeros(arr.shape, dtype=bool)
    if arr.dtype.kind == "U":                # vectorised: empty fields are not numbers, the rest parse
        text = np.char.strip(arr)
        empty = np.char.str_len(text) == 0
        try:
            out = np.where(empty, "nan", text).astype(float)
            return np.where(empty, np.nan, out), empty
        except ValueError:
            pass                             # some text: find it value by value below
    out = np.full(arr.shape, np.nan)
    bad = np.zeros(arr.shape, dtype=bool)
    for i, v in enumerate(arr.tolist()):     # parsing only, once per file
        try:
            out[i] = float(v.decode() if isinstance(v, bytes) else v)
        except (TypeError, ValueError):
            bad[i] = True
    return out, bad


def first_text_cell(values) -> tuple[int, str] | None:
    """``(index, text)`` of the first cell of ``values`` that is neither empty nor a number (what
    makes a column text), or None."""
    cells = np.char.strip(np.asarray(values, dtype=str))
    text = np.flatnonzero(parse_numeric(cells)[1] & (np.char.str_len(cells) > 0))
    return (int(text[0]), str(cells[text[0]])) if text.size else None


def lines_from(text: str, start: int = 0):
    """The lines of ``text`` from index ``start`` on, one at a time, without their line ends
    (``\n`` or ``\r\n``), empty lines left out (``numpy.loadtxt`` skips them, but warns of each
    one it is handed): what ``numpy.loadtxt`` reads a large body from. An ``io.StringIO`` of the
    body instead holds it four bytes per character (544 MB for a 136 MB rig file)."""
    end = len(text)
    while start < end:
        stop = text.find("\n", start)
        stop = end if stop < 0 else stop
        line = text[start:stop].rstrip("\r")
        if line:
            yield line
        start = stop + 1
