"""``vehsim sweep SPEC.toml --out results.h5``: run a parameter sweep (see ``docs/sweeps.md``)."""

from __future__ import annotations

import argparse
import itertools
import logging
import os
import sys
from pathlib import Path

from ..errors import UserError
from ..options import Count
from ..sweep.spec import DEFAULT_MAX_CASES
from .outputs import INPUT_FILE
from .progress import show_progress

__all__ = ["register", "run"]


def _nonnegative_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return value


def _check_summary_dir(path: Path, error) -> None:
    """Refuse an unusable --summary folder before any case runs."""
    if path.exists() and not path.is_dir():
        raise error(f"--summary {str(path)!r} is a file; give a folder for summary.txt, summary.csv and the figures")
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK | os.X_OK):
        raise error(f"--summary {str(path)!r}: cannot write in {str(parent)!r} (permission denied); choose another "
                    "folder")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="run a parameter sweep from a TOML spec (local cores or Dask), resumable",
        description="Run every case of a sweep spec and stream the results into one HDF5 file. Re-running "
                    "the same command resumes: finished cases are skipped, failed ones rerun.")
    p.add_argument("spec", metavar="SPEC.toml", type=INPUT_FILE, help="sweep specification (see docs/sweeps.md)")
    p.add_argument("--out", required=True, metavar="RESULTS.h5", help="results file (created or resumed)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler address, e.g. tcp://head:8786 (default: local processes)")
    p.add_argument("--workers", type=Count(1), metavar="N",
                   help="local worker processes (default: all cores; 1 runs in this process)")
    p.add_argument("--summary", metavar="DIR", help="write the summary table (CSV) and figures into DIR")
    p.add_argument("--flush-every", type=_nonnegative_float, default=2.0, metavar="SECONDS",
                   help="commit finished cases into the results file at most this often (default 2)")
    p.add_argument("--batch", type=Count(1), default=1, metavar="N",
                   help="cases per task (default 1); maneuver cases differing only in numeric maneuver.* "
                        "parameters run as one ODE system of up to N cars")
    p.add_argument("--append", action="store_true",
                   help="allow --out to hold the results of a sweep with another name (its cases are added)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--check", action="store_true", help="only validate the spec and list the cases")
    p.add_argument("--max-cases", type=Count(1), default=DEFAULT_MAX_CASES, metavar="N",
                   help="refuse a spec of more cases, counted before any is built (default %(default)s)")
    p.set_defaults(func=run, outputs={"out": "hdf5", "summary": "dir"})


def run(args) -> int:
    from ..sweep import load_spec, run_sweep  # lazy: `vehsim --help` imports every command module
    from ..sweep.store import StoreLockedError  # lazy: `vehsim --help` imports every command module

    spec = load_spec(args.spec, max_cases=args.max_cases)
    if args.check:
        n = spec.n_cases
        print(f"{args.spec}: {n} {spec.kind} cases, swept: {', '.join(spec.varied) or 'nothing'}")
        for case in itertools.islice(spec.iter_cases(), 20):
            print(f"  {case.index + 1:5d}  {case.params_json()}")
        if n > 20:
            print(f"  ... {n - 20} more")
        return 0
    from ..sweep.runner import SweepInterrupted  # lazy: `vehsim --help` imports every command module
    from ..sweep.store import StoreError  # lazy: `vehsim --help` imports every command module

    if args.summary:
        _check_summary_dir(Path(args.summary), UserError)
    if args.scheduler and not os.environ.get("VEHSIM_DEBUG"):
        # a lost scheduler is reported in one line below; distributed would also log the
        # tracebacks of its reconnection attempts (VEHSIM_DEBUG=1 shows them)
        try:
            import distributed  # lazy: dask only with a scheduler; noqa: F401 - creates (and configures) its loggers
        except ImportError:
            pass
        for name in ["distributed", *logging.root.manager.loggerDict]:
            if name.startswith("distributed"):
                logging.getLogger(name).setLevel(logging.CRITICAL)
    try:
        report = run_sweep(spec, args.out, scheduler=args.scheduler, workers=args.workers,
                           flush_interval_s=args.flush_every, progress=show_progress(args),
                           batch_size=args.batch, append=args.append)
    except SweepInterrupted as exc:
        print(exc, file=sys.stderr)
        return 128 + int(exc.signum)
    except KeyboardInterrupt:
        print("interrupted; run the same command to resume", file=sys.stderr)
        return 130
    except (StoreError, StoreLockedError) as exc:
        raise UserError(str(exc)) from None
    for warning in report.warnings:
        print(f"vehsim: warning: {warning}", file=sys.stderr)
    print(report.describe())
    if args.summary:
        from ..sweep.summary import write_summary  # lazy: `vehsim --help` imports every command module
        try:
            written = write_summary(args.out, args.summary, spec=spec)
        except OSError as exc:
            raise UserError(f"cannot write the summary into {args.summary!r}: {exc.strerror or exc}; the results "
                            f"are in {args.out}: run `vehsim sweep {args.spec} --out {args.out} --summary OTHER_DIR`"
                            ) from None
        table = next((p for p in written if p.suffix == ".txt"), None)
        if table is not None:
            print(table.read_text(encoding="utf-8"))
        print("summary written: " + ", ".join(str(p) for p in written), file=sys.stderr)
    return 0 if report.complete else 1
