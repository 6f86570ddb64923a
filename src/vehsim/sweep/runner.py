"""Run a sweep: locally on all cores, or on a Dask distributed cluster, resuming where it stopped.

Both back ends go through the same :class:`concurrent.futures.Executor` loop: a local pool of
worker processes (:class:`~vehsim.sweep.pool.WorkerPool`, ``spawn`` start method, safe with the threads of h5py
and tqdm) or the executor of a :class:`distributed.Client` (:meth:`distributed.Client.get_executor`),
so a spec runs unchanged on either. Submission is windowed (a few tasks per worker in flight), so
a sweep of 10^5 cases needs no more memory than one of 10. Results are handed to
:class:`~vehsim.sweep.store.SweepStore` as they arrive, in completion order; the order does not
matter because each case is stored under its own key.

Faults:

* a worker process that dies (native crash, OOM kill) costs the case it was running: the case is
  recorded as failed with the reason, the worker is replaced and the others go on (a batch of
  cases whose worker died is rerun one case per task first, so only the culprit fails; Dask
  retries a lost task itself and reports ``KilledWorker``);
* worker processes die with the sweep (``PR_SET_PDEATHSIG`` on Linux, a parent watch elsewhere)
  and ignore Ctrl-C, which the sweep handles once: SIGINT or SIGTERM stops the submission,
  commits every finished case and raises :class:`SweepInterrupted`;
* losing the Dask scheduler stops the sweep with :class:`SweepAborted` (one line), and the cases
  in flight are not recorded (they rerun on the next run).
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import contextlib
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

from ..options import check_count
from .cases import CaseResult, batch_key, run_case, run_cases
from ..vehicle.threads import share_of_cores, with_loop_threads
from .pool import PoolBroken, WorkerDied, WorkerPool
from .spec import SweepSpec
from .store import StoreError, SweepStore

__all__ = ["run_sweep", "SweepReport", "plan_tasks", "SweepInterrupted",
           "SweepAborted", "DASK_WORKER_TIMEOUT_S", "DASK_CONNECT_TIMEOUT_S"]

#: How long a sweep waits for a Dask scheduler without workers to get one [s].
DASK_WORKER_TIMEOUT_S = 60.0
#: How long a sweep tries to reach the Dask scheduler [s].
DASK_CONNECT_TIMEOUT_S = 20.0


class SweepInterrupted(Exception):
    """SIGINT / SIGTERM stopped the sweep after committing every finished case."""

    def __init__(self, signum: int, kept: int, total: int, path: str):
        self.signum, self.kept, self.total, self.path = signum, kept, total, path
        super().__init__(f"interrupted: {kept} of {total} cases kept; run the same command to resume")


class SweepAborted(StoreError):
    """The sweep cannot go on (e.g. the Dask scheduler was lost); finished cases are committed."""


@dataclass
class SweepReport:
    """What a :func:`run_sweep` call did.

    Parameters
    ----------
    path : str
        Results file.
    total : int
        Cases in the spec.
    skipped : int
        Cases already done in the file, not rerun.
    ran : int
        Cases run by this call (including reruns of earlier failures).
    done, failed : int
        Cases of the spec done / failed in the file after this call.
    not_run : int
        Cases of the spec that the file lacks after this call (neither done nor failed); a re-run
        of the command runs them.
    wall_s : float
        Wall time of this call [s].
    workers : int
        Parallel workers used.
    failures : list of (int, str)
        ``(case index, error)`` of the spec's failed cases.
    warnings : list of str
        What the store found and repaired (damaged cases rerun, a damaged journal record).
    """

    path: str
    total: int
    skipped: int
    ran: int
    done: int
    failed: int
    not_run: int
    wall_s: float
    workers: int
    backend: str
    failures: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """Every case of the spec is done."""
        return self.done == self.total

    def describe(self) -> str:
        """One paragraph for the command line."""
        text = (f"{self.total} cases: {self.done} done, {self.failed} failed"
                + (f", {self.not_run} not run" if self.not_run else "")
                + f" ({self.ran} run now, {self.skipped} already done) in {self.wall_s:.1f} s on "
                f"{self.workers} {self.backend} worker(s); results in {self.path}")
        for index, error in self.failures[:10]:
            text += f"\n  case {index + 1} failed: {error}"
        if len(self.failures) > 10:
            text += f"\n  ... and {len(self.failures) - 10} more failures (see the results file)"
        if self.failed or self.not_run:
            text += "\n  re-run the same command to retry the failed / unrun cases"
        return text


class _InProcessExecutor(cf.Executor):
    """Serial execution in this process (``workers=1``): no pickling, easy debugging."""

    def submit(self, fn, *args, **kwargs):
        future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:  # noqa: BLE001 - handed to the caller through the future
            future.set_exception(exc)
        return future


# -- Dask --------------------------------------------------------------------------------------
def _dask_executor(scheduler):
    try:
        from distributed import Client  # lazy: dask only with a scheduler
    except ImportError:  # pragma: no cover
        raise ValueError("--scheduler needs Dask distributed: pip install 'dask[distributed]'") from None
    if isinstance(scheduler, Client):
        client, own = scheduler, False
    else:
        try:
            client, own = Client(scheduler, timeout=DASK_CONNECT_TIMEOUT_S), True
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepAborted(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}; check the address "
                               "(e.g. tcp://host:8786) and that the scheduler is running") from None
    nthreads = sum(client.nthreads().values())
    if nthreads == 0:
        try:
            client.wait_for_workers(1, timeout=DASK_WORKER_TIMEOUT_S)
        except Exception:  # noqa: BLE001 - distributed raises its own TimeoutError subclasses
            address = getattr(client.scheduler, "address", scheduler)
            if own:
                with contextlib.suppress(Exception):
                    client.close(timeout=5)
            raise SweepAborted(f"the Dask scheduler at {address} has no workers (waited {DASK_WORKER_TIMEOUT_S:g} s); "
                               f"start some with `dask worker {address} --nthreads 1`") from None
        nthreads = sum(client.nthreads().values())
    return client, own, client.get_executor(pure=False), max(nthreads, 1)


def _client_alive(client) -> bool:
    return getattr(client, "status", "running") == "running"


# -- planning ----------------------------------------------------------------------------------
def plan_tasks(cases, batch_size: int, todo=None) -> list[list]:
    """Split the spec's cases into tasks of at most ``batch_size`` cases, keeping those with work.

    With ``batch_size = 1`` every case is its own task, in spec order. Otherwise maneuver cases
    that can share one ODE system (equal :func:`~vehsim.sweep.cases.batch_key`) are grouped and
    each group is cut into consecutive tasks of ``ceil(len / ceil(len / batch_size))`` cars; the
    other cases (tire kind) are cut in spec order, ``batch_size`` per task. The plan depends on
    the spec and ``batch_size`` only, not on the worker count or on what is already done, so a
    batched case's result (which depends on the other cars of its ODE system through the shared
    step-size control) is the same in an interrupted and resumed run as in one go.

    Parameters
    ----------
    cases : list of Case
        Every case of the spec.
    batch_size : int
    todo : set of str, optional
        Keys of the cases still to run; a task is kept when one of its cases is in it (the whole
        task is run again, only those cases are stored). Default: all.
    """
    cases = list(cases)
    if batch_size == 1:
        tasks = [[c] for c in cases]
    else:
        groups, others = {}, []
        for case in cases:
            key = batch_key(case)
            if key is None:
                others.append(case)
            else:
                groups.setdefault(key, []).append(case)
        tasks = [others[i:i + batch_size] for i in range(0, len(others), batch_size)]
        for group in groups.values():
            size = -(-len(group) // -(-len(group) // batch_size))
            tasks += [group[i:i + size] for i in range(0, len(group), size)]
    if todo is None:
        return tasks
    return [t for t in tasks if any(c.key in todo for c in t)]


# -- signals -----------------------------------------------------------------------------------
class _Signals:
    """SIGINT and SIGTERM raise KeyboardInterrupt once, outside :meth:`deferred` blocks."""

    def __init__(self):
        self.signum = None
        self._defer = 0
        self._old = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)

    def _handle(self, signum, frame):
        first = self.signum is None
        self.signum = signum
        if first and not self._defer:
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def deferred(self):
        self._defer += 1
        try:
            yield
        finally:
            self._defer -= 1
        if self.signum is not None and not self._defer:
            raise KeyboardInterrupt


def run_sweep(spec: SweepSpec, out, *, scheduler=None, workers: int | None = None,
              flush_interval_s: float = 2.0, progress: bool = True, batch_size: int = 1,
              append: bool = False) -> SweepReport:
    """Run every case of ``spec`` not yet done in ``out`` and store the results as they finish.

    Parameters
    ----------
    spec : SweepSpec
        From :func:`vehsim.sweep.load_spec`.
    out : str or Path
        Results HDF5 file; created, or resumed if it exists (done cases are skipped, failed ones
        rerun).
    scheduler : str or distributed.Client, optional
        Address of a Dask scheduler (``tcp://host:8786``) or a client; default local processes.
    workers : int, optional
        Local worker processes (default: all cores, ``os.cpu_count()``); 1 runs in this process.
        Not used with ``scheduler`` (the cluster's workers run the cases).
    flush_interval_s : float
        Minimum time between commits into the results file [s] (see
        :class:`~vehsim.sweep.store.SweepStore`).
    progress : bool
        Show a tqdm progress bar with ETA on stderr.
    batch_size : int
        Cases per task (raise it for very short cases to cut the per-task overhead). Maneuver
        cases that differ only in numeric ``maneuver.*`` parameters are grouped, and each task's
        group is integrated as one ODE system of up to ``batch_size`` cars
        (:func:`vehsim.vehicle.batch.simulate_batch`); see :func:`plan_tasks`.
    append : bool
        Allow ``out`` to hold the results of a sweep with another name (the cases are added).

    Returns
    -------
    SweepReport

    Raises
    ------
    SweepInterrupted
        SIGINT or SIGTERM (in the main thread); every finished case is committed first.
    SweepAborted, StoreError
        The Dask scheduler was lost, the file cannot be written, another sweep holds it, ...;
        the message is one line saying what to do.
    """
    if scheduler is not None and workers is not None:
        raise ValueError("--workers sets local processes; with --scheduler the Dask cluster's workers run the "
                         "cases (scale the cluster instead), so give only one of them")
    workers = None if workers is None else check_count("workers", workers)
    batch_size = check_count("batch_size", batch_size)
    start = time.perf_counter()
    cases = spec.cases
    keys = [c.key for c in cases]
    store = SweepStore(out, flush_interval_s=flush_interval_s, append=append)
    client = own_client = None
    executor = None
    with _Signals() as signals:
        if scheduler is not None:       # connect first: an unreachable scheduler leaves no file behind
            client, own_client, executor, n_workers = _dask_executor(scheduler)
            backend = "dask"
        try:
            store.set_spec(spec)          # checked against the file before open() changes anything
            store.open()
        except BaseException:
            store.discard_if_unused()
            if own_client:
                with contextlib.suppress(Exception):
                    client.close(timeout=5)
            raise
        try:
            before = store.status()
            todo = {k for k in keys if before.get(k) != "done"}
            skipped = len(cases) - len(todo)
            if scheduler is None:
                if (workers or os.cpu_count() or 1) == 1 or len(todo) <= 1:
                    executor, n_workers, backend = _InProcessExecutor(), 1, "in-process"
                else:
                    tasks_guess = len(todo) if batch_size == 1 else math.ceil(len(todo) / batch_size)
                    n_workers = max(1, min(workers or os.cpu_count() or 1, len(todo), max(tasks_guess, 1)))
                    try:
                        executor = WorkerPool(n_workers) if n_workers > 1 else _InProcessExecutor()
                    except PoolBroken as exc:
                        raise SweepAborted(str(exc)) from None
                    backend = "local-process" if n_workers > 1 else "in-process"
            ran = _run_tasks(spec, cases, todo, batch_size, executor, n_workers, backend, store, signals,
                             progress, skipped, client)
        except KeyboardInterrupt:
            _stop(executor, client, own_client)
            executor = None
            try:
                store.commit()
                after = store.status()
                store.close()
            finally:
                store._release()
            raise SweepInterrupted(signals.signum or signal.SIGINT, sum(after.get(k) == "done" for k in keys),
                                   len(keys), str(out)) from None
        except BaseException:
            _stop(executor, client, own_client)
            executor = None
            try:
                store.commit()
            except StoreError:
                pass
            else:
                store.discard_if_unused()    # stopped before the first case: leave no file behind
            store.close()
            raise
        _stop(executor, client, own_client)
        try:
            with signals.deferred():
                store.commit()
                after = store.status()
                failed_cases = store.failures()
                store.close()
        except KeyboardInterrupt:        # arrived during the last commit, which completed
            raise SweepInterrupted(signals.signum or signal.SIGINT, sum(after.get(k) == "done" for k in keys),
                                   len(keys), str(out)) from None
        finally:
            store._release()
    spec_status = [after.get(k) for k in keys]
    done = sum(s == "done" for s in spec_status)
    failed = sum(s == "failed" for s in spec_status)
    failures = [(c.index, failed_cases[c.key][1]) for c in cases if c.key in failed_cases]
    return SweepReport(path=str(out), total=len(cases), skipped=skipped, ran=ran, done=done, failed=failed,
                       not_run=len(cases) - done - failed, wall_s=time.perf_counter() - start, workers=n_workers,
                       backend=backend, failures=sorted(failures), warnings=list(store.warnings))


def _stop(executor, client, own_client) -> None:
    if executor is not None:
        if isinstance(executor, WorkerPool):
            executor.shutdown()
        elif client is not None:
            with contextlib.suppress(Exception):
                executor.shutdown(wait=False)
        else:
            executor.shutdown(wait=True)
    if own_client:
        with contextlib.suppress(Exception):
            client.close(timeout=5)


def _failed(case, error: str) -> CaseResult:
    return CaseResult(case.key, case.index, "failed", error=error)


def _run_tasks(spec, cases, todo, batch_size, executor, n_workers, backend, store, signals, progress, skipped,
               client) -> int:
    """The submission loop; returns the number of cases run and stored."""
    queue = collections.deque(plan_tasks(cases, batch_size, todo))
    # in-process tasks run inside submit(): one at a time, so that Ctrl-C loses nothing finished
    window = 1 if isinstance(executor, _InProcessExecutor) else 4 * n_workers
    bar = None
    if progress:
        try:
            from tqdm.auto import tqdm  # lazy: tqdm only for a progress bar
        except ImportError:  # tqdm is a vehsim dependency; without it, no bar
            tqdm = None
        if tqdm is not None:
            bar = tqdm(total=len(cases), initial=skipped, unit="case", desc=spec.name, file=sys.stderr,
                       dynamic_ncols=True, smoothing=0.05)
    ran = failed_now = 0
    pending: dict[cf.Future, list] = {}
    try:
        # a Dask worker's compiled batch loops: its share of the cores, assuming the workers share
        # this machine's (a worker's own VEHSIM_LOOP_THREADS wins; local workers: WorkerPool)
        threads = share_of_cores(n_workers)

        def fill():
            while queue and len(pending) < window:
                batch = queue.popleft()
                fn, arg = (run_cases, batch) if len(batch) > 1 else (run_case, batch[0])
                fut = executor.submit(with_loop_threads, threads, fn, arg) if backend == "dask" else \
                    executor.submit(fn, arg)
                pending[fut] = batch

        fill()
        while pending:
            finished, _ = cf.wait(pending, timeout=1.0, return_when=cf.FIRST_COMPLETED)
            stored = []
            for fut in finished:
                batch = pending.pop(fut)
                try:
                    results = fut.result()
                    results = results if isinstance(results, list) else [results]
                except PoolBroken as exc:
                    raise SweepAborted(str(exc)) from None
                except (WorkerDied, cf.CancelledError) as exc:
                    if isinstance(exc, cf.CancelledError) and backend == "dask" and not _client_alive(client):
                        raise SweepAborted(_lost_scheduler(client, exc)) from None
                    if len(batch) > 1:       # find the culprit: one case per task
                        queue.extendleft([c] for c in reversed(batch))
                        continue
                    results = [_failed(batch[0], f"WorkerDied: {exc}; rerunning it will likely fail the same way")]
                except Exception as exc:  # noqa: BLE001 - a Dask worker lost / the scheduler gone
                    if backend == "dask" and type(exc).__name__ == "KilledWorker":
                        if len(batch) > 1:
                            queue.extendleft([c] for c in reversed(batch))
                            continue
                        results = [_failed(batch[0], f"WorkerDied: the Dask workers running it died ({exc})")]
                    elif backend == "dask":
                        raise SweepAborted(_lost_scheduler(client, exc)) from None
                    else:
                        results = [_failed(c, f"{type(exc).__name__} in the worker: {exc}") for c in batch]
                stored += [(c, r) for c, r in zip(batch, results) if c.key in todo]
            if stored:
                with signals.deferred():
                    store.add_many(stored)
                ran += len(stored)
                failed_now += sum(r.status == "failed" for _, r in stored)
                if bar is not None:
                    bar.update(len(stored))
                    if failed_now:
                        bar.set_postfix(failed=failed_now, refresh=False)
            if backend == "dask" and not finished and not _client_alive(client):
                raise SweepAborted(_lost_scheduler(client, None))
            fill()
    finally:
        if bar is not None:
            bar.close()
        for fut in pending:
            fut.cancel()
    return ran


def _lost_scheduler(client, exc) -> str:
    address = getattr(getattr(client, "scheduler", None), "address", None) or "the scheduler"
    why = f" ({type(exc).__name__}: {exc})" if exc is not None and str(exc) else \
        (f" ({type(exc).__name__})" if exc is not None else "")
    return (f"lost the Dask scheduler at {address}{why}; the finished cases are committed and the ones in "
            "flight are not recorded; restart the scheduler and its workers, then run the same command to resume")
