"""The ``vehsim`` command line: one sub-command per job, each registered by a module in
:mod:`vehsim.commands` (``register(subparsers)`` adds its parsers, each with ``func=run`` and, for
the files it writes, ``outputs={dest: kind}``; every file it reads has an ``InputFiles`` type, see
:mod:`vehsim.commands.outputs`).

Failure is a property of the CLI, handled here once: a user's mistake (:class:`UserError`, a bad
value, a missing file) is one line on stderr, ``vehsim: error: ...``, exit status 2; output paths
are checked before the work (writable, the right suffix, none of them an input file); Ctrl-C and SIGTERM end the run with one line and status 130/143; a
closed pipe (``vehsim slip-curve | head``) ends it quietly. ``--debug`` (or ``VEHSIM_DEBUG=1``)
shows the traceback instead, for bug reports. Anything else is a bug: one line naming it, exit 1.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

from ._version import __version__
from .commands.input_errors import explain_input_error
from .commands.outputs import check_outputs
from .commands.parser import EXIT_BUG, EXIT_USER_ERROR, Parser, finite_float  # noqa: F401 - re-exported
from .errors import UserError  # noqa: F401 - re-exported: commands raise it, main() reports it

#: Modules of :mod:`vehsim.commands` that contribute sub-commands, in help order.
COMMAND_MODULES = ("tires", "vehicle", "diagnosis", "vehicle_diagnosis", "importing", "vehicle_import", "sweep")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="vehsim",
        description="Vehicle dynamics on winter roads: snow tire models, manoeuvres, diagnosis.")
    parser.add_argument("--version", action="version", version=f"vehsim {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an error (also VEHSIM_DEBUG=1), for bug reports")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"vehsim.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"vehsim.commands.{name}":
                continue  # feature not installed in this build
            raise
        module.register(sub)
    return parser


def _message(exc: BaseException) -> str:
    """One line for an exception: its message, with the file name for an OSError."""
    if isinstance(exc, KeyError) and exc.args:
        text = str(exc.args[0])
    elif isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}"
    else:
        text = str(exc) or type(exc).__name__
    return "; ".join(line.strip() for line in text.splitlines() if line.strip())


#: Exceptions that mean the user's input is wrong (bad value, bad file), not that vehsim is broken.
USER_EXCEPTIONS = (UserError, ValueError, KeyError, FileNotFoundError, IsADirectoryError, NotADirectoryError,
                   PermissionError, FileExistsError)


def _terminate(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = args.debug or os.environ.get("VEHSIM_DEBUG", "") not in ("", "0")
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    previous = signal.signal(signal.SIGTERM, _terminate) if hasattr(signal, "SIGTERM") else None
    try:
        check_outputs(args)
        return int(args.func(args) or 0)
    except BrokenPipeError:
        # the reader went away (`vehsim slip-curve | head`): stop quietly, as Unix tools do
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except OSError:
            pass
        return 0
    except KeyboardInterrupt as exc:
        if debug:
            raise
        terminated = bool(exc.args) and str(exc.args[0]).startswith("signal")
        print(f"vehsim: {'terminated' if terminated else 'interrupted'}; files already written are complete "
              "(every output is written atomically)", file=sys.stderr)
        return 143 if terminated else 130
    except (*USER_EXCEPTIONS, OSError) as exc:
        if debug:
            raise
        print(f"vehsim: error: {explain_input_error(exc, args) or _message(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except Exception as exc:  # a bug: say so in one line, the traceback with --debug
        if debug:
            raise
        print(f"vehsim: internal error: {type(exc).__name__}: {_message(exc)} (run with --debug for the "
              "traceback and please report it)", file=sys.stderr)
        return EXIT_BUG
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
