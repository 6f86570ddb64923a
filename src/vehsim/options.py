"""One validation routine per option, shared by the command line and the Python API.

``vehsim fit --starts 0`` and ``fit_model(data, starts=0)`` are refused by the same code with the
same rule, so neither can silently run a default instead: the CLI's argparse types
(:class:`Count`) and commands call the routines call the routines below with the flag's name, the API functions
call them with the argument's name.
"""

from __future__ import annotations

import argparse
import numbers

__all__ = ["check_count", "Count", "name_list", "check_data"]


def check_count(name: str, value, minimum: int = 1) -> int:
    """``value`` as an int, refused unless it is an integer >= ``minimum``.

    Raises
    ------
    TypeError
        Not an integer (``1.5``, ``"3"``, ``True``, ``None``).
    ValueError
        Below ``minimum`` (``starts=0``, ``folds=1``).
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value}")
    return int(value)


class Count:
    """argparse ``type`` of a count option (``--starts``, ``--folds``, ``--points``): :func:`check_count`.

    Parameters
    ----------
    minimum : int
        Smallest accepted value (1 for starts and workers, 2 for folds, 0 for "0 = off").
    """

    def __init__(self, minimum: int = 1):
        self.minimum = minimum
        self.__name__ = f"integer >= {minimum}"

    def __call__(self, text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {self.minimum}, got {text!r}") from None
        try:
            return check_count("the value", value, self.minimum)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {self.minimum}, got {text!r}") from None

    def __repr__(self):
        return f"Count({self.minimum})"


def name_list(name: str, value, example: str = "snow_braking,digging") -> tuple[str, ...] | None:
    """A comma-separated text (or a sequence) of names -> tuple; ``None`` stays ``None`` (the default).

    An empty text (``--candidates ''``) or an empty item (``a,,b``) is refused: it would otherwise
    run with no names or with the default ones, silently.
    """
    if value is None:
        return None
    items = value.split(",") if isinstance(value, str) else list(value)
    if any(isinstance(v, str) and not v.strip() for v in items) or not items:
        what = "has an empty item" if any(str(v).strip() for v in items) else "names nothing"
        raise ValueError(f"{name} {value!r} {what}; give comma-separated names, e.g. {example}, or leave the "
                         "option out for the default")
    return tuple(v.strip() if isinstance(v, str) else v for v in items)


def check_data(name: str, data, kind) -> None:
    """Refuse a ``data`` argument that is not a ``kind`` (e.g. ``fit_model(None)``), naming the reader to use."""
    if not isinstance(data, kind):
        reader = {"TireMeasurements": "vehsim.measurements.read_measurements(path)"}.get(kind.__name__,
                                                                                       kind.__name__)
        raise TypeError(f"{name} must be {kind.__name__} (from {reader}), got {type(data).__name__}")
