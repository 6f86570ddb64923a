"""One BLAS thread for the small dense algebra of the fits and diagnoses.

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

    On the entry points of the fits and diagnoses (``fit_model``, ``diagnose``, ``ladder``,
    ``fit_vehicle``, ``diagnose_vehicle``), for two reasons:

    * **the same numbers on any machine's core count**: OpenBLAS splits a threaded product or dot
      product by thread, so its sums are taken in another order with 1 and 2 threads, and the fits'
      F-tests, SVDs and residual sums differ in the last bits (measured on the six runs of
      ``benchmarks/vehicle_fit.py``: the same verdict, RMSEs and p-values apart by ~1e-15 relative);
      on one thread the order no longer depends on the core count;
    * **speed**: the algebra is n x p with p small, where threads only cost, and the vehicle fits'
      replays run on worker threads beside it. Measured (issue 19, six runs, base single, 2 vCPU):
      with OpenBLAS's default second thread, that thread spun 14.0 s of CPU in a 16.8 s
      ``diagnose_vehicle``, taking a core from the replay threads (their compiled loops ran 6.1 s on
      CPU in 8.1 s of wall time); with one BLAS thread the diagnosis took 11.4 s, with the same
      replays and the same verdict.
    """
    @functools.wraps(function)
    def run(*args, **kwargs):
        with single_blas_thread():
            return function(*args, **kwargs)
    return run
