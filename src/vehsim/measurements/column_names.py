"""Column names are matched case-insensitively: one rule for every measurement reader.

A file's ``torque_fl_nm`` or ``FX_N`` is the documented ``torque_FL_Nm`` or ``Fx_N``: a column whose
name equals a known column's when both are lower-cased (after stripping blanks) is renamed to the
known spelling. Two columns that become one name (``Fx_N`` and ``fx_n``) are refused, naming both,
since which one is meant cannot be guessed. Other columns are kept as given (extra columns).
"""

from __future__ import annotations

from typing import Iterable, Mapping

from .helpers import MeasurementError

__all__ = ["match_columns"]


def match_columns(raw: Mapping, known: Iterable[str], source: str = "<memory>") -> dict:
    """``raw`` with every name matching a ``known`` column case-insensitively renamed to it.

    Raises
    ------
    MeasurementError
        Two columns of ``raw`` that are one column under the rule (module docstring).
    """
    spelling = {}
    for name in known:
        spelling.setdefault(name.lower(), name)
    out, origin = {}, {}
    for name, values in raw.items():
        given = str(name).strip()
        target = spelling.get(given.lower(), given)
        key = target.lower()
        if key in origin:
            raise MeasurementError(f"{source}: columns {origin[key]!r} and {given!r} are the same column "
                                   f"{target!r} (column names are matched ignoring case); keep one of them")
        origin[key] = given
        out[target] = values
    return out
