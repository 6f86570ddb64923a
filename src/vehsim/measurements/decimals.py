"""Numbers written with a decimal comma (``1,5``), as European rig and logger exports write them:
``[profile] decimal`` and ``[map] decimal`` (docs/import.md)."""

from __future__ import annotations

import numpy as np

from .helpers import parse_numeric
from .schema import MeasurementError

__all__ = ["DECIMAL_SEPARATORS", "check_separators", "decimal_point"]


#: The decimal separators a text file may use (``[profile] decimal``, ``[map] decimal``).
DECIMAL_SEPARATORS = (".", ",")


def check_separators(decimal: str, delimiter: str, where: str) -> None:
    """A decimal separator that is one of ``DECIMAL_SEPARATORS`` and not the field delimiter."""
    if decimal not in DECIMAL_SEPARATORS:
        raise MeasurementError(f"{where}: decimal = {decimal!r}: give \".\" (1.5) or \",\" (1,5)")
    if decimal == delimiter:
        raise MeasurementError(f"{where}: decimal = {decimal!r} is also the field delimiter; a file with decimal "
                               "commas separates its fields otherwise: delimiter = \";\" (or \"\\t\" for tabs)")


def decimal_point(values, decimal: str, name: str, where: str):
    """Text fields of a column with ``decimal`` as decimal separator, as the same numbers written
    with a point; unchanged where ``decimal`` is ".". A column that is not numbers once the comma is
    read as a point (text: a name, a date) is returned unchanged; a number that also holds a point
    (``1.234,5``: a thousands separator, or a file that mixes both) is refused, naming it."""
    if decimal == ".":
        return values
    text = np.char.strip(np.asarray(values, dtype=str))
    filled = np.char.str_len(text) > 0
    pointed = np.char.replace(text, decimal, ".")
    if parse_numeric(pointed)[1][filled].any():
        unpointed = np.char.replace(np.char.replace(text, ".", ""), decimal, ".")
        if parse_numeric(unpointed)[1][filled].any():
            return values                          # text, not numbers: kept as written
    mixed = np.flatnonzero(np.char.find(text, ".") >= 0)     # numbers once their points go: thousands
    if mixed.size:
        raise MeasurementError(f"{where}: channel {name} holds {str(text[mixed[0]])!r} (row {mixed[0] + 1}) with decimal "
                               f"= {decimal!r}: a point inside a number is not read as a thousands separator; "
                               "remove the thousands separators (or the decimal setting, if the file uses points)")
    return pointed
