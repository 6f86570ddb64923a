"""Compile a job's model structures ahead, on two processes: a first run's cost, halved.

A model structure (tire effects, manoeuvre, road, vehicle options) compiles its right-hand side
once (~1-2 s) into the kernel cache, and a fresh install compiles the integration loops once too
(~6 s for BDF). :func:`compile_ahead` is given the cases a job will run (``vehsim compare``'s
eight): the structures not in the cache are split between this process and one helper process
(``python -c``, fed the cases pickled on its stdin: no ``if __name__ == "__main__"`` needed in
the caller's script), the helper also compiles the default loops, and this process waits for it.
The job then loads what the helper compiled from the cache: the same compiled code, the same
results (the cache is the only thing the two share).

Nothing to compile (a warm cache, one new structure, one core, no numba) costs one packing of
each case and no process. A helper that cannot start or fails changes nothing but the time: the
job compiles what is missing itself, as it always did.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import time

from ..tires import compiled as ctire
from . import compiled as engine, ode_compiled
from .road import resolve_road
from .two_track import TwoTrackSystem

__all__ = ["compile_ahead"]

#: The loops every default ``simulate`` runs (``method="bdf"``, the body signals).
DEFAULT_LOOPS = ("bdf_solve", "samples_at")
#: The helper's program: unpickle the cases from stdin and compile them.
_HELPER = "from vehsim.vehicle.compile_ahead import _helper_main; _helper_main()"


def _system(case):
    """The :class:`~vehsim.vehicle.two_track.TwoTrackSystem` ``simulate`` builds for ``case``,
    ``(maneuver, tire, vehicle, road)``."""
    maneuver, tire, vehicle, road = case
    resolved = resolve_road(road, tire)
    return TwoTrackSystem(vehicle, resolved, maneuver.prepare(vehicle, resolved))


def compile_ahead(cases, *, helper: bool = True) -> dict:
    """Compile the structures of ``cases`` that the kernel cache lacks, a share of them in a helper
    process (with :data:`DEFAULT_LOOPS`), the rest here.

    Parameters
    ----------
    cases : iterable of (maneuver, tire, vehicle, road)
        As :func:`~vehsim.vehicle.simulate` takes them (``tire`` a tire model, ``vehicle`` a
        :class:`~vehsim.vehicle.VehicleParams`, ``road`` None or a road).
    helper : bool
        False: compile everything here (what ``simulate`` would do, only earlier).

    Returns
    -------
    dict
        ``structures`` (distinct compiled ones among the cases), ``missing`` (not in the cache),
        ``helper`` (how many the helper was given; 0 if none ran) and ``seconds``.
    """
    start = time.perf_counter()
    report = {"structures": 0, "missing": 0, "helper": 0, "seconds": 0.0}
    if not ctire.numba_available():
        return report
    missing, seen = [], set()
    for case in cases:
        system = _system(case)
        key, cached = engine.structure_key(system)
        if key is None or key in seen:
            continue
        seen.add(key)
        if not cached:
            missing.append((case, system))
    report.update(structures=len(seen), missing=len(missing))
    share = _helper_share(len(missing)) if helper and (os.cpu_count() or 1) >= 2 else 0
    process = _start_helper([case for case, _ in missing[len(missing) - share:]]) if share else None
    report["helper"] = share if process is not None else 0
    try:
        for _, system in missing[:len(missing) - report["helper"]]:
            engine.compile_system(system)      # a case that does not compile: simulate says why
    finally:
        if process is not None:
            process.communicate()
    report["seconds"] = time.perf_counter() - start
    return report


def _helper_share(missing: int) -> int:
    """How many of ``missing`` structures the helper compiles. Both processes compile the laws
    and kernels the structures share (~2 s: they are compiled into each caller, not cached on
    disk), and the helper also starts Python (~1 s) and compiles the loops if the cache lacks them
    (~3-6 s), so it takes fewer: 3/8 with the loops cached, 1/4 without. Measured on `vehsim
    compare`'s eight structures, 2 cores, wall time against no helper: a fresh install 0.90x
    with half to the helper, 0.81x with a third; the loops cached 0.83x with a half, 0.90x with
    a third; this rule 0.83x and 0.79x (docs/performance.md, round 11)."""
    return missing * 3 // 8 if _loops_cached() else missing // 4


def _loops_cached() -> bool:
    """Whether numba's cache holds an index for each of :data:`DEFAULT_LOOPS` (a guess good for
    sharing work: a stale index still compiles)."""
    try:
        from numba.core.caching import FunctionCache  # lazy: numba only when compiling

        return all(os.path.exists(FunctionCache(getattr(ode_compiled, name))._cache_file._index_path)
                   for name in DEFAULT_LOOPS)
    except Exception:  # noqa: BLE001 - numba's cache layout is not an API: guess "not cached"
        return False


def _start_helper(cases):
    """The helper process compiling ``cases``, or None if they cannot be sent (a case holding
    something that does not pickle, e.g. an effect defined in a notebook cell) or it cannot start."""
    try:
        payload = pickle.dumps(cases)
    except Exception:  # noqa: BLE001 - whatever pickle refuses: no helper, the job compiles it
        return None
    try:
        process = subprocess.Popen([sys.executable, "-c", _HELPER], stdin=subprocess.PIPE,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        return None
    try:
        process.stdin.write(payload)
        process.stdin.close()
    except OSError:
        process.kill()
        process.wait()
        return None
    return process


def _helper_main():
    """The helper: compile the cases on stdin and the default loops, into the shared caches."""
    cases = pickle.loads(sys.stdin.buffer.read())
    for name in DEFAULT_LOOPS:
        ode_compiled.compiled_loop(name)
    for case in cases:
        try:
            engine.compile_system(_system(case))
        except Exception:  # noqa: BLE001 - the job compiles it again and reports the error itself
            pass
