"""Local worker processes for a sweep: a pool where a dead worker costs only its own task.

:class:`concurrent.futures.ProcessPoolExecutor` breaks for good when one worker dies (a native
crash, the out-of-memory killer): every pending future fails and the crashing task is never
identified. :class:`WorkerPool` gives each worker its own pipe and watches each process, so a
death fails exactly the task that worker was running (:class:`WorkerDied`) and the worker is
replaced. Workers ignore SIGINT (the sweep handles Ctrl-C once) and die with their parent
(``PR_SET_PDEATHSIG`` on Linux, a parent watch elsewhere), also after a ``SIGKILL`` of it. A
worker that cannot even start (e.g. a script without the ``if __name__ == "__main__":`` guard,
which the ``spawn`` start method re-imports) stops the pool with :class:`PoolBroken` instead of
respawning forever.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
import ctypes

from ..vehicle.threads import limit_loop_threads, share_of_cores

__all__ = ["WorkerPool", "WorkerDied", "PoolBroken"]


class WorkerDied(RuntimeError):
    """The worker process running a task ended without returning (crash, kill, out of memory)."""


class PoolBroken(RuntimeError):
    """The worker processes cannot start; the message says why."""


_GUARD_HINT = ("a script that calls run_sweep must put the call under `if __name__ == \"__main__\":` "
               "(each worker process imports the script)")


# -- local worker processes --------------------------------------------------------------------
def _die_with_parent(parent_pid: int) -> None:
    """Make this process end when ``parent_pid`` does (also after a SIGKILL of the parent)."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)   # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover
            pass
    if os.getppid() != parent_pid:      # the parent died before prctl took effect
        os._exit(1)

    def watch():
        while True:
            time.sleep(1.0)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _worker_main(conn, parent_pid: int, loop_threads: int = 1) -> None:
    """Loop of a :class:`WorkerPool` process: receive ``(id, fn, arg)``, send ``(id, ok, value)``;
    the compiled batch loops use ``loop_threads`` threads (:mod:`vehsim.vehicle.threads`)."""
    limit_loop_threads(loop_threads)
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the parent's to handle, once
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _die_with_parent(parent_pid)
    conn.send(None)                                   # started
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        task_id, fn, arg = message
        try:
            reply = (task_id, True, fn(arg))
        except Exception as exc:  # noqa: BLE001 - handed back to the parent
            reply = (task_id, False, exc)
        try:
            conn.send(reply)
        except Exception as exc:  # noqa: BLE001 - e.g. an exception that does not pickle
            conn.send((task_id, False, RuntimeError(f"{type(exc).__name__} sending the result: {exc}")))


def _death_reason(exitcode) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        hint = " (killed: out of memory?)" if -exitcode == signal.SIGKILL else ""
        return f"killed by {name}{hint}"
    return f"exited with status {exitcode}"


class WorkerPool(cf.Executor):
    """``max_workers`` processes that each run one task at a time, surviving the death of one.

    Unlike :class:`concurrent.futures.ProcessPoolExecutor`, whose pool breaks for good when a
    worker dies, a dead worker fails only its own task's future, with :class:`WorkerDied`, and is
    replaced. Workers ignore SIGINT and die with this process. ``submit(fn, arg)`` takes one
    picklable argument.
    """

    def __init__(self, max_workers: int):
        self._ctx = multiprocessing.get_context("spawn")
        self._n = int(max_workers)
        self._queue = collections.deque()
        self._lock = threading.Lock()
        self._workers = []                  # [process, conn, (task_id, future) or None]
        self._next_id = 0
        self._stop = False
        self._wake_r, self._wake_w = os.pipe()
        self._broken = None
        if getattr(multiprocessing.current_process(), "_inheriting", False):
            raise PoolBroken(f"run_sweep was called while a worker process imported the main script; {_GUARD_HINT}")
        self._thread = threading.Thread(target=self._manage, name="vehsim-sweep-pool", daemon=True)
        self._started = threading.Event()
        self._thread.start()
        self._started.wait()
        if self._broken:
            raise PoolBroken(self._broken)

    def _spawn(self):
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker_main, args=(child, os.getpid(), share_of_cores(self._n)),
                                 daemon=True)
        proc.start()
        child.close()
        return [proc, parent, None, False]          # process, pipe, (task id, future), started

    def submit(self, fn, arg):
        future = cf.Future()
        with self._lock:
            if self._broken:
                raise PoolBroken(self._broken)
            if self._stop:
                raise RuntimeError("the pool is shut down")
            self._next_id += 1
            self._queue.append((self._next_id, fn, arg, future))
        os.write(self._wake_w, b"x")
        return future

    def _manage(self):
        try:
            self._loop()
        except BaseException as exc:  # noqa: BLE001 - never leave the futures hanging
            self._fail_all(f"the worker pool stopped: {type(exc).__name__}: {exc}")
        finally:
            self._started.set()

    def _fail_all(self, reason: str) -> None:
        with self._lock:
            self._broken = reason
            queued = list(self._queue)
            self._queue.clear()
        for *_, future in queued:
            if future.set_running_or_notify_cancel():
                future.set_exception(PoolBroken(reason))
        for w in self._workers:
            if w[2] is not None and not w[2][1].done():
                w[2][1].set_exception(PoolBroken(reason))
                w[2] = None

    def _loop(self):
        # workers are started (and replaced) by this thread: PR_SET_PDEATHSIG follows it
        self._workers = [self._spawn() for _ in range(self._n)]
        self._started.set()
        while not self._stop and not self._broken:
            with self._lock:
                for w in self._workers:
                    while w[3] and w[2] is None and self._queue:
                        task_id, fn, arg, future = self._queue.popleft()
                        if not future.set_running_or_notify_cancel():
                            continue
                        try:
                            w[1].send((task_id, fn, arg))
                        except Exception as exc:  # noqa: BLE001 - e.g. unpicklable
                            future.set_exception(exc)
                            continue
                        w[2] = (task_id, future)
            waitables = [self._wake_r] + [w[1] for w in self._workers] + [w[0].sentinel for w in self._workers]
            ready = multiprocessing.connection.wait(waitables, timeout=1.0)
            if self._wake_r in ready:
                os.read(self._wake_r, 4096)
            for w in list(self._workers):
                proc, conn, task, started = w
                if conn in ready:
                    try:
                        message = conn.recv()
                    except (EOFError, OSError):
                        pass                          # died: handled by the sentinel below
                    else:
                        if message is None:
                            w[3] = True
                        elif task is not None and task[0] == message[0]:
                            _, ok, value = message
                            (task[1].set_result if ok else task[1].set_exception)(value)
                            w[2] = None
                        continue
                if proc.sentinel in ready or not proc.is_alive():
                    proc.join(timeout=1.0)
                    conn.close()
                    if not started:           # it could not even start: do not respawn forever
                        self._fail_all(f"a worker process could not start ({_death_reason(proc.exitcode)}); "
                                       f"{_GUARD_HINT}, and vehsim must import in a fresh interpreter")
                        return
                    if task is not None:
                        task[1].set_exception(WorkerDied(f"the worker process running it {_death_reason(proc.exitcode)}"))
                    if not self._stop:
                        self._workers[self._workers.index(w)] = self._spawn()

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = True):
        """Stop the workers (running tasks are abandoned) and fail what was not started."""
        with self._lock:
            self._stop = True
            queued = list(self._queue)
            self._queue.clear()
        for *_, future in queued:
            future.cancel()
        try:
            os.write(self._wake_w, b"x")
        except OSError:  # pragma: no cover
            pass
        self._thread.join(timeout=5.0)
        for proc, conn, task, _ in self._workers:
            if task is not None:
                task[1].cancel() or task[1].done() or task[1].set_exception(WorkerDied("the sweep stopped"))
            if proc.is_alive():
                if task is None:
                    with contextlib.suppress(Exception):
                        conn.send(None)
                else:
                    proc.terminate()
        deadline = time.monotonic() + 3.0
        for proc, conn, *_ in self._workers:
            proc.join(timeout=max(deadline - time.monotonic(), 0.05))
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=1.0)
            with contextlib.suppress(Exception):
                conn.close()
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)
