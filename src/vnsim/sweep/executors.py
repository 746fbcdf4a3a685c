"""Where tasks run: the worker's function :func:`run_task` and the executors (local pool, serial, Dask).

An executor has ``submit(fn, task)``, ``wait(pending, timeout)`` (the futures done), ``outcome(fut)``
(``(result, None)`` or ``(None, exception)``; a dead worker is :class:`WorkerDied`), ``restart()`` and
``close()``; the driver (:mod:`vnsim.sweep.driver`) needs nothing else.
"""

from __future__ import annotations

import os
import signal
import socket
import time

from vnsim.sweep.spec import Task, TaskResult

EXECUTORS = ("local", "dask")
#: ``serial`` (library only): tasks run one by one in this process, for debugging and tests.
ALL_EXECUTORS = (*EXECUTORS, "serial")
#: Retries of a task whose worker died (dask ``retries=``; the local pool is rebuilt this often).
RETRIES = 2


def run_task(task: Task) -> TaskResult:
    """Simulate one task: the paths ``task.start..task.stop-1`` of one trigger of one point."""
    from vnsim.api import choose_engine
    from vnsim.config import parse_config
    from vnsim.engine import run_in_chunks

    t0 = time.perf_counter()
    scn = parse_config(task.data, "<sweep point>").build()
    trig = next(t for t in scn.triggers if t.name == task.trigger)
    mod, used = choose_engine(scn, task.engine)
    if used == "fast" and task.threads:
        import numba

        numba.set_num_threads(max(1, min(task.threads, numba.config.NUMBA_NUM_THREADS)))
    stats = run_in_chunks(mod.run_chunk, scn, trig, paths=task.paths, chunk=len(task.paths))
    return TaskResult(task.key, stats, time.perf_counter() - t0, f"{socket.gethostname()}:{os.getpid()}")


def _worker_init(driver: int | None = None):
    # the driver decides when to stop; a Ctrl-C in the terminal reaches every process of the group
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if driver is not None:  # a worker never outlives its driver, kill -9 included (vnsim.procs)
        from vnsim.procs import follow

        follow(driver)


class LocalExecutor:
    """A process pool (spawned workers: no state forked from the driver, numba threads included)."""

    name = "local"

    def __init__(self, workers: int):
        self.workers = workers
        self._pool = None
        self._start()

    def _start(self):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        self._pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"),
                                         initializer=_worker_init, initargs=(os.getpid(),))

    def submit(self, fn, task):
        return self._pool.submit(fn, task)

    def wait(self, pending, timeout):
        from concurrent.futures import FIRST_COMPLETED, wait

        done, _ = wait(pending, timeout=timeout, return_when=FIRST_COMPLETED)
        return done

    @staticmethod
    def outcome(fut):
        """``(result, None)`` or ``(None, exception)``; a dead worker is ``(None, WorkerDied)``."""
        from concurrent.futures.process import BrokenProcessPool

        exc = fut.exception()
        if isinstance(exc, BrokenProcessPool):
            return None, WorkerDied(str(exc) or "a worker process died")
        return (fut.result(), None) if exc is None else (None, exc)

    def restart(self):
        self.close()
        self._start()

    def close(self):
        if self._pool is None:
            return
        procs = list(getattr(self._pool, "_processes", {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # a stop must not wait for running tasks: their fragments are not needed
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)
        self._pool = None


class SerialExecutor:
    """Every task in this process, one per :meth:`wait` (so the driver still sees signals between tasks)."""

    name = "serial"

    def __init__(self):
        self._queue: list = []

    def submit(self, fn, task):
        from concurrent.futures import Future

        fut = Future()
        self._queue.append((fut, fn, task))
        return fut

    def wait(self, pending, timeout):
        while self._queue:
            fut, fn, task = self._queue.pop(0)
            if fut not in pending:
                continue
            try:
                fut.set_result(fn(task))
            except Exception as exc:
                fut.set_exception(exc)
            return {fut}
        return set()

    outcome = staticmethod(LocalExecutor.outcome)

    def restart(self):
        pass

    def close(self):
        self._queue = []


#: How long connecting to a dask scheduler may take (seconds; dask's default is 30).
SCHEDULER_TIMEOUT_S = 3.0


class SchedulerUnreachable(ValueError):
    """``--scheduler`` names no dask scheduler that answers (bad input: one line, exit 2)."""


def _probe(address: str) -> None:
    """Connect to a TCP or TLS scheduler ``address`` once (``OSError``, ``ValueError`` if it cannot be)."""
    from distributed.comm.addressing import parse_address, parse_host_port

    scheme, loc = parse_address(address)
    if scheme in ("tcp", "tls"):
        host, port = parse_host_port(loc)
        socket.create_connection((host, port), timeout=SCHEDULER_TIMEOUT_S).close()


class DaskExecutor:
    """``dask.distributed``: a LocalCluster of ``workers`` processes, or an existing scheduler."""

    name = "dask"

    def __init__(self, workers: int, scheduler: str | None):
        import logging

        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:
            raise ImportError(f"the dask executor needs the extra: pip install 'vnsim[dist]' ({exc})") from None
        self._cluster = None
        if scheduler:
            try:  # bounded: a wrong address must not take dask's default 30 s (and a traceback)
                _probe(scheduler)  # before Client: a half-made Client prints a traceback when collected
                self.client = Client(scheduler, set_as_default=False, timeout=SCHEDULER_TIMEOUT_S)
            except (OSError, ValueError, TypeError) as exc:  # TimeoutError is an OSError
                why = (str(exc).splitlines() or [type(exc).__name__])[0][:200]
                raise SchedulerUnreachable(f"--scheduler {scheduler!r}: no dask scheduler answered within "
                                           f"{SCHEDULER_TIMEOUT_S:g} s ({why}); give the address it prints, "
                                           "e.g. tcp://host:8786") from None
        else:
            self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                         dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self._cluster, set_as_default=False)
            # the cluster's workers never outlive this driver (kill -9 included; vnsim.procs)
            register = getattr(self.client, "register_plugin", None) or self.client.register_worker_plugin
            from vnsim.experiments._dask_plugin import FollowDriver

            register(FollowDriver(os.getpid()), name="vnsim-follow-driver")
        self.workers = workers

    def submit(self, fn, task):
        return self.client.submit(fn, task, key=f"vnsim-task-{task.key}", pure=False, retries=RETRIES)

    def wait(self, pending, timeout):
        # poll: dask's wait() needs a default client, and the driver must look at signals often
        t_end = time.monotonic() + timeout
        while True:
            done = {f for f in pending if f.done()}
            if done or time.monotonic() >= t_end:
                return done
            time.sleep(0.02)

    @staticmethod
    def outcome(fut):
        if fut.status == "finished":
            return fut.result(), None
        try:
            return None, fut.exception()
        except Exception as exc:  # cancelled, or the scheduler lost it
            return None, exc

    def restart(self):
        pass

    def close(self):
        try:
            self.client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()


class WorkerDied(RuntimeError):
    """The process running a task died (killed, out of memory)."""
