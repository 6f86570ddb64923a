"""One case of a sweep and the error of an invalid spec: a leaf module.

:mod:`vehsim.sweep.spec` makes the cases from a spec file and :mod:`vehsim.sweep.cases` runs them;
both import :class:`Case` and :class:`SpecError` from here, so neither imports the other at load.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Mapping

__all__ = ["Case", "SpecError"]


class SpecError(ValueError):
    """A sweep specification is invalid; the message names the place and the fix."""


def _canonical(value):
    if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
        return float(value)
    return value


@dataclass(frozen=True)
class Case:
    """One case of a sweep.

    Parameters
    ----------
    index : int
        Position in the spec's case order (0-based).
    kind : str
        ``"tire"`` or ``"maneuver"``.
    params : mapping
        Dotted parameter name -> value, only those the spec sets (defaults apply at run time).
    series : tuple of str
        Time series to record (``maneuver`` kind).
    """

    index: int
    kind: str
    params: Mapping[str, Any]
    series: tuple[str, ...] = ()

    @cached_property
    def key(self) -> str:
        """Stable identity: SHA-1 of the kind and the sorted parameters (not of the index), so a
        resumed or reordered sweep recognises the cases it has already run. Computed once per case
        (a sweep reads it about a dozen times per case; ``params`` is not changed after the case is made)."""
        text = json.dumps({"kind": self.kind, "params": {k: _canonical(v) for k, v in sorted(self.params.items())}},
                          sort_keys=True, separators=(",", ":"))
        return hashlib.sha1(text.encode()).hexdigest()[:20]

    def params_json(self) -> str:
        return json.dumps(dict(sorted(self.params.items())), sort_keys=True)
