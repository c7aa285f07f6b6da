"""One way to run many independent jobs: a :class:`concurrent.futures.Executor`, local or on a Dask cluster.

``open_executor(workers, scheduler)`` gives a local :class:`~concurrent.futures.ProcessPoolExecutor` by default
and, with ``scheduler="tcp://HOST:8786"``, the executor of a Dask ``distributed.Client`` connected to that
scheduler (``client.get_executor()``): the engine a user already runs on a workstation farm or in the cloud, no
networking of ours. ``ordered_results`` then drives either the same way: it keeps at most ``window`` jobs in
flight and yields the results in submission order, so that what is written from them does not depend on which
worker finished first. Results that finished ahead of a slow one wait in a buffer of at most ``ahead`` (small
strings, a few kB each), so a 100,000-job study never holds more than ``window + ahead`` results, and one slow
job (a plan of tens of seconds) does not leave the other workers idle until it is done.

This is the I/O shell around the pure study and planner; nothing here knows what a job computes.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from typing import Any

from companion.errors import ConfigError

__all__ = ["open_executor", "ordered_results", "worker_count"]

#: Solver threads per worker: the pool is the parallelism; BLAS threads on top would oversubscribe the cores.
_THREAD_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _init_worker() -> None:
    """Local workers leave Ctrl-C to the parent, which stops the pool and keeps what was written; a SIGTERM
    (the parent ending the pool, or ``kill``/systemd signalling the whole group) ends a worker quietly, not with
    the parent's handler's KeyboardInterrupt traceback (a forked worker inherits that handler)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    for name in _THREAD_ENV:
        os.environ.setdefault(name, "1")


def worker_count(workers: int | None) -> int:
    if workers is None:
        return max(1, os.cpu_count() or 1)
    if workers < 1:
        raise ConfigError("--workers", f"must be >= 1, got {workers}")
    return workers


@contextmanager
def open_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[tuple[Executor, int]]:
    """Yield ``(executor, parallelism)``: a local process pool, or a Dask cluster's executor with ``scheduler``.

    Raises
    ------
    ConfigError
        ``--scheduler`` without the ``distributed`` package (the ``study`` extra), or a scheduler that cannot be
        reached within 10 s.
    """
    if scheduler is None:
        for name in _THREAD_ENV:  # children inherit the environment before they import numpy
            os.environ.setdefault(name, "1")
        n = worker_count(workers)
        pool = ProcessPoolExecutor(max_workers=n, initializer=_init_worker)
        try:
            yield pool, n
        except BaseException:  # Ctrl-C or a failure: drop the jobs in flight now rather than wait for them
            pool.shutdown(wait=False, cancel_futures=True)
            for child in multiprocessing.active_children():
                child.terminate()
            raise
        pool.shutdown(wait=True)
        return
    if workers is not None:
        raise ConfigError("--workers", "not with --scheduler (the Dask cluster has its own workers)")
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError(
            "--scheduler", "needs the 'distributed' package: pip install 'companion-guidance[study]'"
        ) from None
    try:
        client = Client(scheduler, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError("--scheduler", f"cannot connect to {scheduler}: {exc}") from None
    try:
        n = max(1, sum(client.nthreads().values()))
        yield client.get_executor(pure=False), n
    finally:
        client.close()


def ordered_results(
    executor: Executor,
    fn: Callable[..., Any],
    jobs: Iterable[tuple[Any, ...]],
    *,
    window: int,
    ahead: int | None = None,
    on_done: Callable[[], None] | None = None,
) -> Iterator[Any]:
    """Submit ``fn(*job)`` for each job with at most ``window`` in flight; yield the results in job order.

    At most ``ahead`` (default ``16 * window``) finished results wait for an earlier, slower job; only then does
    submission pause. ``on_done`` is called as each job finishes (for progress), whatever its order. An
    exception of a job is raised when its turn to be yielded comes; the jobs still in flight are then cancelled.
    """
    ahead = 16 * window if ahead is None else ahead
    it = iter(jobs)
    pending: dict[int, Future[Any]] = {}
    done: dict[int, Future[Any]] = {}
    submitted = 0
    next_out = 0
    exhausted = False
    try:
        while True:
            while not exhausted and len(pending) < window and len(done) < ahead:
                try:
                    job = next(it)
                except StopIteration:
                    exhausted = True
                    break
                pending[submitted] = executor.submit(fn, *job)
                submitted += 1
            if next_out in done:
                yield done.pop(next_out).result()
                next_out += 1
                continue
            if not pending:
                return
            finished, _ = wait(list(pending.values()), return_when=FIRST_COMPLETED)
            for k in [k for k, f in pending.items() if f in finished]:
                done[k] = pending.pop(k)
                if on_done is not None:
                    on_done()
    finally:
        for f in pending.values():
            f.cancel()
