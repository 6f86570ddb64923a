"""single_blas_thread: every BLAS threadpoolctl finds runs one thread inside the block, the counts come back after."""

import numpy as np
import pytest
import scipy.linalg  # noqa: F401 - scipy's own BLAS is loaded too
from threadpoolctl import threadpool_info, threadpool_limits

from vehsim.analysis.blas_threads import single_blas_thread


def blas_threads():
    return {info["filepath"]: info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"}


def test_one_thread_inside_and_the_counts_restored():
    assert blas_threads(), "no BLAS library found: the test would check nothing"
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        with single_blas_thread():
            assert set(blas_threads().values()) == {1}
            np.linalg.svd(np.ones((50, 5)))
        assert blas_threads() == before


def test_decorated_function_runs_on_one_thread_and_the_counts_come_back():
    from vehsim.analysis.blas_threads import on_one_blas_thread

    seen = []

    @on_one_blas_thread
    def work(x, *, scale=1.0):
        """doc kept"""
        seen.append(set(blas_threads().values()))
        return scale * float(np.linalg.norm(x))

    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        assert work(np.ones(4), scale=2.0) == 4.0
        assert blas_threads() == before
    assert seen == [{1}] and work.__doc__ == "doc kept"


def test_the_vehicle_fit_iterates_on_one_blas_thread():
    """The vehicle fits' replays run on worker threads while the fit's n x p algebra runs in the
    caller: a second OpenBLAS thread spinning after each product took a core from the replays
    (issue 19, blas_threads.on_one_blas_thread). Every residual evaluation of the Levenberg-Marquardt
    loop, the sensitivities' included, sees one BLAS thread."""
    from vehsim.analysis.vehicle_fit import levenberg_marquardt

    target = np.array([0.3, 0.7])
    seen = []

    def fun(u):
        seen.append(set(blas_threads().values()))
        return np.concatenate([u - target, 0.1 * (u - target) ** 2])

    def jac(u, r):
        seen.append(set(blas_threads().values()))
        return np.vstack([np.eye(2), np.diag(0.2 * (u - target))])

    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        res = levenberg_marquardt(fun, jac, np.array([0.5, 0.5]))
        assert blas_threads() == before
    assert res.success and np.allclose(res.x, target, atol=1e-6)
    assert len(seen) > 2 and all(s == {1} for s in seen)


class _Stop(Exception):
    pass


def test_every_fit_and_diagnosis_entry_point_runs_on_one_blas_thread(monkeypatch):
    """The verdicts' algebra (fits, F-tests, SVDs, the n-long dot products of the statistics) runs in
    the same order whatever the machine's core count: OpenBLAS splits a threaded product by thread,
    so 1 and 2 threads differ in the last bits (measured on the six runs of
    benchmarks/vehicle_fit.py: the same verdict, rmse and p-values apart at 1e-15 relative). Each
    entry point is stopped at its first argument check, inside the block."""
    import vehsim.analysis.diagnosis as diagnosis
    import vehsim.analysis.fit as fit
    import vehsim.analysis.ladder as ladder
    import vehsim.analysis.vehicle_diagnosis as vehicle_diagnosis
    import vehsim.analysis.vehicle_fit as vehicle_fit

    entries = [(diagnosis, "diagnose"), (ladder, "ladder"), (fit, "fit_model"),
               (vehicle_diagnosis, "diagnose_vehicle"), (vehicle_fit, "fit_vehicle")]
    seen = {}
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        for module, name in entries:
            def spy(*args, name=name, **kwargs):
                seen[name] = set(blas_threads().values())
                raise _Stop
            for check in ("check_count", "check_data"):
                if hasattr(module, check):
                    monkeypatch.setattr(module, check, spy)
            with pytest.raises(_Stop):
                getattr(module, name)(object())
            assert blas_threads() == before, name
    assert seen == {name: {1} for _, name in entries}
