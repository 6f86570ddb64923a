"""Helpers shared by the benchmark scripts: timing, machine description, atomic JSON output."""

from __future__ import annotations

import json
import os
import platform
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from vehsim.io.atomic import write_text_atomic


def best_of(repeats, function):
    """(best wall time [s], last result) of ``repeats`` calls of ``function()``."""
    best, out = np.inf, None
    for _ in range(max(1, int(repeats))):
        start = time.perf_counter()
        out = function()
        best = min(best, time.perf_counter() - start)
    return best, out


def machine() -> dict:
    """CPU, cores and library versions of this run."""
    import scipy

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__}


def repo_relative(path) -> str:
    """``path`` relative to the repository root when it lies inside it, else as given."""
    text = str(path)
    if Path(text).is_absolute():
        try:
            return str(Path(text).resolve().relative_to(Path(__file__).resolve().parents[1]))
        except ValueError:
            return text
    return text


def command_line(script, argv=None) -> str:
    """The command that runs ``script`` with ``argv`` (default ``sys.argv[1:]``) from the repository
    root, ``python benchmarks/NAME.py ARGS``: what a result records so that it can be re-made. Paths
    inside the repository (``--json /abs/.../docs/figures/x.json`` or ``--json=...``) are written
    relative to its root (:func:`repo_relative`); others (a ``--work`` in /tmp) as given."""
    args = []
    for a in (sys.argv[1:] if argv is None else list(argv)):
        if a.startswith("--") and "=" in a:
            key, value = a.split("=", 1)
            args.append(f"{key}={repo_relative(value)}")
        else:
            args.append(repo_relative(a))
    return shlex.join(["python", repo_relative(Path(script).resolve())] + args)


def utc_now() -> str:
    """The time now, ISO 8601 in UTC to the second (``2026-12-22T09:15:02Z``)."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def evaluations(method: str, nfev, njev, states: int) -> int:
    """Every right-hand-side evaluation of one integration by ``method``, the Jacobians'
    finite-difference columns included. The engines' own loops (``bdf``, ``rodas4``) count those
    columns in ``nfev`` already; ``odeint`` and the ``solve_ivp`` methods count the solver's own
    calls, and each Jacobian (``njev``) costs ``states + 1`` more (``f(y)`` and one per state)."""
    from vehsim.vehicle.integrate import LOOP_METHODS

    if method in LOOP_METHODS:
        return int(nfev)
    return int(nfev) + int(njev or 0) * (states + 1)


def rhs_evaluations(result, states: int) -> int:
    """:func:`evaluations` of one ``simulate`` run (its ``attrs["method"]``, ``nfev``, ``njev``)."""
    return evaluations(result.attrs.get("method"), result.nfev, getattr(result, "njev", 0), states)


def serial_case(case, cache: dict):
    """``(maneuver, simulate keyword arguments)`` of sweep case ``case`` run alone, built as the
    sweep builds it (``prepare_case``, ``build_wheel_tires``; ``cache`` reused across cases): the
    "one serial compiled simulate of the same case" of issue 19's sweep target."""
    from vehsim.sweep.cases import build_wheel_tires, prepare_case

    parts = prepare_case(case, cache)
    return parts["maneuver"], {"tire": build_wheel_tires(case.params, parts["tire"]), "vehicle": parts["vehicle"],
                               "contributions": False}


def write_json(path, data, indent=2) -> Path:
    """Write ``data`` as JSON to ``path`` atomically (floats for numpy scalars)."""
    return write_text_atomic(path, json.dumps(data, indent=indent, default=float) + "\n")


def sweep_subset(cases: int, name: str = "sine_steer_1000.toml"):
    """The shipped sweep ``examples/sweeps/<name>``, or an evenly spaced subset of ``cases`` of its
    cases (representative of the whole product) as an explicit list."""
    from vehsim.sweep import load_spec
    from vehsim.sweep.spec import SweepSpec

    spec = load_spec(Path(__file__).resolve().parents[1] / "examples" / "sweeps" / name)
    all_cases = spec.cases
    if cases >= len(all_cases):
        return spec
    picked = [all_cases[i] for i in np.linspace(0, len(all_cases) - 1, cases).round().astype(int)]
    explicit = tuple({k: v for k, v in c.params.items() if k not in spec.base} for c in picked)
    return SweepSpec(name=f"{spec.name}-{cases}", kind=spec.kind, base=spec.base, grid={}, explicit=explicit,
                     source=spec.source)
