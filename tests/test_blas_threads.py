"""single_blas_thread: every BLAS threadpoolctl finds runs one thread inside the block, the counts come back after."""

import numpy as np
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
