"""Errors that mean the user's input is wrong, in a leaf module that every layer can import.

:class:`UserError` is raised by the command modules and by anything else that checks what a user
typed; the CLI (:mod:`vehsim.cli`) prints it as one line, ``vehsim: error: ...``, exit status 2.
"""

__all__ = ["UserError"]


class UserError(Exception):
    """A problem with the user's input: printed as ``vehsim: error: ...`` with exit status 2."""
