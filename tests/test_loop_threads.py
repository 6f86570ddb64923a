"""The thread cap of the compiled batch loops (vehsim.vehicle.threads, issue 19): applied in the thread
that runs a batch loop, set in sweep workers to their share of the cores, a worker's own setting kept."""

import os

import pytest

numba = pytest.importorskip("numba")

from vehsim.sweep.pool import WorkerPool  # noqa: E402
from vehsim.vehicle import ode_compiled, threads  # noqa: E402

ALL = numba.config.NUMBA_NUM_THREADS
needs_two = pytest.mark.skipif(ALL < 2, reason="numba has one thread here: a cap of 1 would change nothing")


@pytest.fixture
def restore_threads():
    yield
    numba.set_num_threads(ALL)


@needs_two
def test_batch_loops_run_with_the_cap_and_single_runs_untouched(monkeypatch, restore_threads):
    # the loops stand in for the compiled ones: each reports numba's thread count where it runs
    monkeypatch.setattr(ode_compiled, "compiled_loop", lambda name: lambda *args: numba.get_num_threads())
    monkeypatch.setattr(ode_compiled, "_FunctionAddress", lambda function, function_type: function)
    monkeypatch.setenv(threads.THREADS_ENV, "1")
    loops = ode_compiled.CompiledLoops(None, None)
    for name in ("bdf_batch", "rodas_batch", "ros2_grid_batch"):
        numba.set_num_threads(ALL)
        assert loops[name]() == 1, name
    numba.set_num_threads(ALL)
    assert loops["bdf_solve"]() == ALL
    monkeypatch.delenv(threads.THREADS_ENV)
    assert ode_compiled.CompiledLoops(None, None)["bdf_batch"]() == ALL      # no cap: numba's own


def test_a_bad_cap_is_refused_with_what_to_give(monkeypatch):
    monkeypatch.setenv(threads.THREADS_ENV, "0")
    with pytest.raises(ValueError, match="VEHSIM_LOOP_THREADS='0': give the number of threads"):
        threads.apply_loop_threads()


def test_a_dask_task_sets_the_share_unless_the_worker_has_its_own(monkeypatch):
    monkeypatch.delenv(threads.THREADS_ENV, raising=False)
    assert threads.with_loop_threads(3, os.getenv, threads.THREADS_ENV) == "3"
    monkeypatch.setenv(threads.THREADS_ENV, "2")
    assert threads.with_loop_threads(5, os.getenv, threads.THREADS_ENV) == "2"


def test_local_sweep_workers_get_their_share_of_the_cores(monkeypatch):
    monkeypatch.delenv(threads.THREADS_ENV, raising=False)       # the spawned workers inherit the environment
    pool = WorkerPool(2)
    try:
        seen = [pool.submit(os.getenv, threads.THREADS_ENV).result(timeout=120) for _ in range(2)]
    finally:
        pool.shutdown()
    assert seen == [str(max(1, (os.cpu_count() or 1) // 2))] * 2


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork is POSIX")
def test_a_forked_child_gets_its_own_replay_pool():
    """The fit's persistent replay pool is the process's: a child forked after it was used must not
    wait on the parent's threads (they do not exist there)."""
    from vehsim.analysis import vehicle_fit

    assert list(vehicle_fit._replay_pool().map(abs, [-1, -2])) == [1, 2]
    parent_pool = vehicle_fit._replay_pool()
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:                                   # the child: answer through the pipe, then leave at once
        try:
            ok = vehicle_fit._replay_pool() is not parent_pool and list(
                vehicle_fit._replay_pool().map(abs, [-3, -4])) == [3, 4]
            os.write(write, b"1" if ok else b"0")
        finally:
            os._exit(0)
    os.close(write)
    import select
    ready, _, _ = select.select([read], [], [], 60.0)
    answer = os.read(read, 1) if ready else b"timeout"
    os.waitpid(pid, 0)
    assert answer == b"1"
