"""The conditions a group of measurements shares (tire, snow, depth): a leaf module.

Read by the measurement readers (a vehicle test's header) and by the analysis (one model per
condition), so neither layer imports the other for it.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["Condition"]


class Condition(NamedTuple):
    """What a group of samples shares: tire type, snow type and snow depth [m]."""

    tire: str = "nordic"
    snow: str = "D7"
    depth_m: float = 0.025
