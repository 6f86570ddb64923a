"""One BLAS thread for the small dense algebra of the least-squares steps.

The trust-region steps of :func:`scipy.optimize.least_squares` work on an n x p Jacobian with
p <= ~12 parameters: matrix-vector products, norms and an SVD far too small to gain from threads.
With OpenBLAS's default of one thread per core, each of these calls wakes every thread; on a
machine whose cores are busy with other jobs that costs milliseconds per call and made a fit of
10^6 rows (20,000 fit samples) 1.7x slower (24 s instead of 14 s, benchmarks/diagnosis.py).

:func:`single_blas_thread` sets every BLAS library loaded in the process (OpenBLAS, MKL, BLIS,
Accelerate, on Linux, macOS and Windows) to one thread for the duration of a ``with`` block and
restores the previous counts afterwards, with ``threadpoolctl``. The libraries are looked up
once, on first use (by then numpy and scipy have loaded theirs): a fresh lookup costs about 3 ms,
a limit on the cached one about 20 us, and a diagnosis runs hundreds of fits.
"""

from __future__ import annotations

import functools

from threadpoolctl import ThreadpoolController

__all__ = ["single_blas_thread", "on_one_blas_thread"]

_controller: ThreadpoolController | None = None


def single_blas_thread():
    """Context manager: run the block with one thread in every loaded BLAS, then restore the counts.

    Returns
    -------
    contextmanager
        ``with single_blas_thread(): ...``; threadpoolctl's limiter, which restores on exit.
    """
    global _controller
    if _controller is None:
        _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")


def on_one_blas_thread(function):
    """Decorator: ``function`` runs inside :func:`single_blas_thread`.

    For the vehicle fits and diagnoses: their algebra is n x p with p small, and their replays run on
    worker threads. Measured (issue 19, six runs, base single, 2 vCPU): with OpenBLAS's default
    second thread, that thread spun 14.0 s of CPU in a 16.8 s ``diagnose_vehicle``, taking a core from
    the replay threads (their compiled loops ran 6.1 s on CPU in 8.1 s of wall time); with one
    BLAS thread the diagnosis took 11.4 s, with the same replays and the same verdict.
    """
    @functools.wraps(function)
    def run(*args, **kwargs):
        with single_blas_thread():
            return function(*args, **kwargs)
    return run
