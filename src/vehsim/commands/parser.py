"""The CLI's argument parser and exit statuses, shared by the CLI and its command modules."""

from __future__ import annotations

import argparse

from .outputs import InputFiles

__all__ = ["EXIT_USER_ERROR", "EXIT_BUG", "finite_float", "Parser"]

#: Exit statuses.
EXIT_USER_ERROR = 2
EXIT_BUG = 1


def finite_float(text: str) -> float:
    """argparse type of every float option: a finite number (``nan``, ``inf`` are errors)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


class Parser(argparse.ArgumentParser):
    """argparse with the CLI's rules: no prefix matching (``--tir`` is not ``--tire``), every float
    option finite (:func:`finite_float`), and usage errors on one line, naming the command's ``--help``."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def add_argument(self, *args, **kwargs):
        if kwargs.get("type") is float:
            kwargs["type"] = finite_float
        action = super().add_argument(*args, **kwargs)
        if isinstance(action.type, InputFiles):     # a file the command reads: no output may be it
            if self.get_default("input_files") is None:
                self.set_defaults(input_files={})
            label = action.option_strings[0] if action.option_strings else (action.metavar or action.dest)
            self.get_default("input_files")[action.dest] = (label, action.type)
        return action

    def error(self, message):
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message} (see {self.prog} --help)\n")
