"""How many threads the compiled batch loops use (``prange`` in :mod:`vehsim.vehicle.ode_compiled`).

numba runs a ``parallel=True`` loop on all the cores it found at import (``NUMBA_NUM_THREADS``). A
sweep with several workers on one machine (local processes or Dask workers) would then run
``workers x cores`` threads on ``cores`` cores. The cap is the environment variable
:data:`THREADS_ENV` (``VEHSIM_LOOP_THREADS``, an integer >= 1): every batch loop call sets numba's
thread count of the calling thread to it (``numba.set_num_threads`` is per thread) before it runs.
``vehsim sweep`` sets it in its workers to their share of the cores (:func:`share_of_cores`) unless
it is already set, e.g. ``VEHSIM_LOOP_THREADS=2 dask worker ...`` for a Dask worker with its own
cores.
"""

from __future__ import annotations

import os

__all__ = ["THREADS_ENV", "loop_threads", "share_of_cores", "limit_loop_threads", "apply_loop_threads",
           "with_loop_threads", "wait_policy", "WAIT_POLICY"]

#: The environment variable holding the cap.
THREADS_ENV = "VEHSIM_LOOP_THREADS"


def loop_threads() -> int | None:
    """The cap from :data:`THREADS_ENV`, or None when it is not set.

    Raises
    ------
    ValueError
        The variable is set to something other than an integer >= 1.
    """
    text = os.environ.get(THREADS_ENV, "").strip()
    if not text:
        return None
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise ValueError(f"{THREADS_ENV}={text!r}: give the number of threads of a batch loop, an integer >= 1 "
                         "(or unset it to use every core)")
    return value


def share_of_cores(workers: int) -> int:
    """The threads of one of ``workers`` workers on this machine: ``max(1, cores // workers)``."""
    return max(1, (os.cpu_count() or 1) // max(1, int(workers)))


def limit_loop_threads(threads: int) -> None:
    """Set :data:`THREADS_ENV` to ``threads`` in this process unless it is set already (a worker's
    own setting wins)."""
    os.environ.setdefault(THREADS_ENV, str(int(threads)))


#: How numba's OpenMP threads wait for the next batch loop unless ``OMP_WAIT_POLICY`` is set: asleep.
#: libgomp's default spins a while after each parallel loop, which a fit's thousands of short
#: batch calls (its sensitivity copies, a few ms each) paid in CPU time: measured on the
#: 6-run diagnosis of ``benchmarks/vehicle_fit.py``, 44 s of CPU spinning against 34 s asleep, the same
#: wall time within the load's noise (docs/performance.md).
WAIT_POLICY = "PASSIVE"


def wait_policy() -> None:
    """Set ``OMP_WAIT_POLICY`` to :data:`WAIT_POLICY` unless it is set: called before a batch loop is
    compiled or loaded (libgomp reads it once, when numba starts its threads for the first one)."""
    os.environ.setdefault("OMP_WAIT_POLICY", WAIT_POLICY)


def apply_loop_threads() -> int | None:
    """Set numba's thread count of the calling thread to the cap (at most numba's own number of
    threads) and return it; None (nothing changed) when no cap is set."""
    cap = loop_threads()
    if cap is None:
        return None
    import numba  # lazy: only where a compiled batch loop runs

    cap = min(cap, numba.config.NUMBA_NUM_THREADS)
    numba.set_num_threads(cap)
    return cap


def with_loop_threads(threads, function, *args):
    """``function(*args)`` after :func:`limit_loop_threads` (``threads``): a sweep task on a Dask worker."""
    limit_loop_threads(threads)
    return function(*args)
