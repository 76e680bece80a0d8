"""Where the drops of a sweep run: in this process, a local process pool, or a Dask cluster.

Every backend is a :class:`concurrent.futures.Executor`, so the sweep submits
and collects tasks the same way on each; ``share`` turns a large argument (a
settled bed) into what tasks should receive: the object itself for a pool,
a handle to one copy per worker for Dask.

Dask is optional (``pip install 'bed2d[dask]'``). With it, a task whose worker
dies is re-run on another worker by the scheduler (up to dask's
``distributed.scheduler.allowed-failures`` times, 3 by default).
"""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, Callable, Iterator

PARENT_POLL_S = 1.0
"""How often [s] a pool worker checks that the process that started it is still there."""
CONNECT_TIMEOUT = "10s"
"""How long to wait for a Dask scheduler before giving up with a one-line error."""


class BackendError(RuntimeError):
    """The place to run tasks is unusable: no scheduler there, dask not installed, a worker process died."""


class InlineExecutor(Executor):
    """Runs each task at once in this process (one worker: no pickling, easy to debug)."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # delivered through the future, as a pool would
            future.set_exception(exc)
        return future


@dataclass
class Backend:
    """An executor, how to share a large argument with its tasks, and its name for the progress line."""

    executor: Executor
    share: Callable[[Any], Any]
    name: str


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextmanager
def open_backend(workers: int | None = None, scheduler: str | None = None) -> Iterator[Backend]:
    """An executor for ``workers`` local processes, or for the Dask scheduler at ``scheduler``."""
    if scheduler:
        with _dask_backend(scheduler) as backend:
            yield backend
        return
    workers = workers or default_workers()
    if workers == 1:
        yield Backend(InlineExecutor(), lambda obj: obj, "in process")
        return
    # spawn, not fork: pymunk's C state must not be inherited half-initialised
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_exit_with_parent,
                             initargs=(os.getpid(),)) as pool:
        yield Backend(pool, lambda obj: obj, f"{workers} processes")


def _exit_with_parent(parent: int) -> None:
    """Make this pool worker exit once its parent is gone (killed by a signal it could not handle): an
    orphaned worker would finish its drop for nobody and then wait for tasks that never come."""
    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)
    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


@contextmanager
def _dask_backend(address: str) -> Iterator[Backend]:
    try:
        from distributed import Client
    except ImportError:
        raise BackendError("--scheduler needs dask.distributed: pip install 'bed2d[dask]'") from None
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise BackendError(f"--scheduler {address}: cannot connect ({exc})") from None
    with client:
        workers = max(1, sum(client.nthreads().values()))
        # pure=False: every submission is its own task (our run keys deduplicate already)
        executor = client.get_executor(pure=False)
        yield Backend(executor, lambda obj: client.scatter(obj, broadcast=True, hash=False),
                      f"dask at {address} ({workers} worker threads)")
