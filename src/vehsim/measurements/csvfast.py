"""CSV reading of tire measurements: the exact reader (the ``csv`` module) and a fast one (numpy's C reader).

:func:`read_csv_arrays` gives the same columns as :func:`read_csv_columns`
(header first, ``#`` comment lines skipped, empty lines ignored) but as numpy arrays: ``float``
for a column whose every value is a number, ``str`` otherwise. Reading 10^6 rows takes about 2 s
instead of about 10 s for the ``csv`` module plus a Python float per value, and a fraction of its
memory (no Python string per field).

The fast path covers plain files: no quote characters and no ``#`` after the header. Anything
else (quoted fields, a trailing comment, rows with a different number of fields, a repeated
column) goes to :func:`read_csv_columns`, which reads it exactly as
before and gives its error messages.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .containers import binary_problem
from .helpers import lines_from, not_utf8_problem, text_encoding
from .schema import COLUMNS, MeasurementError

__all__ = ["read_csv_arrays", "read_csv_columns"]


def _split_header(text: str):
    """``(header fields, body)`` after leading comment and blank lines, or ``None`` if none."""
    pos = 0
    while pos < len(text):
        end = text.find("\n", pos)
        end = len(text) if end < 0 else end
        line = text[pos:end]
        if line.strip() and not line.lstrip().startswith("#"):
            header = next(csv.reader([line]))
            return [h.strip() for h in header], text[end + 1:]
        pos = end + 1
    return None


def _same_field_counts(body: str, n_fields: int) -> bool:
    """Every line has ``n_fields`` fields (or is empty): loadtxt with ``usecols`` would not check."""
    raw = np.frombuffer(body.encode("utf-8"), dtype=np.uint8)
    ends = np.flatnonzero(raw == ord("\n"))
    if raw.size and raw[-1] != ord("\n"):
        ends = np.append(ends, raw.size)
    commas = np.flatnonzero(raw == ord(","))
    per_line = np.diff(np.searchsorted(commas, ends), prepend=0)
    length = np.diff(ends, prepend=-1) - 1
    blank = (per_line == 0) & (length <= 1)           # "" or "\r"
    return bool(np.all((per_line == n_fields - 1) | blank))


def _load(body: str, usecols, dtype):
    return np.loadtxt(lines_from(body), delimiter=",", dtype=dtype, usecols=usecols, comments=None, ndmin=2,
                      encoding=None)


def _fast(path: Path):
    try:
        text = path.read_text(encoding=text_encoding(path))
    except UnicodeDecodeError:
        return None                          # read_csv_columns says what is wrong with it
    split = _split_header(text)
    if split is None:
        return None
    header, body = split
    del text
    if len(set(header)) != len(header) or '"' in body or "#" in body or not body.strip():
        return None
    first = next((line for line in body.splitlines() if line.strip()), "").split(",")
    if len(first) != len(header) or not _same_field_counts(body, len(header)):
        return None

    def is_number(v):
        try:
            float(v)
            return True
        except ValueError:
            return False
    numeric = [j for j, v in enumerate(first) if is_number(v)]
    text_cols = [j for j in range(len(header)) if j not in numeric]
    out: dict[int, np.ndarray] = {}
    try:
        if numeric:
            try:
                values = _load(body, numeric, float)
                out.update({j: values[:, i] for i, j in enumerate(numeric)})
            except ValueError:                 # a non-number somewhere: column by column
                for j in numeric:
                    try:
                        out[j] = _load(body, [j], float)[:, 0]
                    except ValueError:
                        text_cols.append(j)
        if text_cols:
            values = _load(body, sorted(text_cols), str)
            out.update({j: values[:, i] for i, j in enumerate(sorted(text_cols))})
    except ValueError:                         # ragged rows and the like: the careful reader says what
        return None
    lengths = {len(v) for v in out.values()}
    if len(lengths) != 1:
        return None
    return {h: out[j] for j, h in enumerate(header)}


def read_csv_arrays(path) -> dict[str, np.ndarray]:
    """Columns of a tire-measurement CSV as arrays (``float`` where every value is a number).

    Same content as :func:`read_csv_columns`, which this falls back to
    for files the fast path does not cover (and for every error message).
    """
    path = Path(path)
    fast = _fast(path)
    if fast is not None:
        return fast
    return read_csv_columns(path)


def read_csv_columns(path, expected=None) -> dict[str, list[str]]:
    """Columns of a CSV file as lists of strings (header row first; ``#`` lines are comments).

    ``expected`` (column names) is what an empty file's message asks for; default the tire-rig header.
    """
    path = Path(path)
    try:
        with open(path, newline="", encoding=text_encoding(path)) as f:
            rows = [r for r in csv.reader(line for line in f if not line.lstrip().startswith("#")) if r]
    except UnicodeDecodeError as exc:
        raise MeasurementError(binary_problem(path, "measurements as CSV text") or not_utf8_problem(path) or
                               f"{path}: not a text (UTF-8) CSV file (byte {exc.start} cannot be decoded); "
                               "give a .csv or .h5 measurement file") from None
    if not rows:
        raise MeasurementError(f"{path}: empty file, expected a header line {','.join(expected or COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    duplicates = sorted({h for h in header if header.count(h) > 1})
    if duplicates:
        raise MeasurementError(f"{path}: repeated column(s) {duplicates}")
    bad = [i + 2 for i, r in enumerate(rows[1:]) if len(r) != len(header)]
    if bad:
        raise MeasurementError(f"{path}: rows {bad[:12]} have a different number of fields than the "
                               f"{len(header)}-column header (line numbers counting the header as 1)")
    return {h: [r[j] for r in rows[1:]] for j, h in enumerate(header)}
