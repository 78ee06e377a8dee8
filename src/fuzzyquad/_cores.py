"""The cores this process may run on, and the processes a command starts on them."""

from __future__ import annotations

import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor

from .errors import InputError

__all__ = ["usable_cores", "check_workers", "worker_pool", "WorkerPool", "PARENT_POLL_S"]

#: How often a worker process checks that the process that started it is still there.
PARENT_POLL_S = 0.2


def usable_cores() -> int:
    """The cores the scheduler lets this process use (its CPU affinity where the platform
    has one, else all of the machine's)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        return os.cpu_count() or 1


def check_workers(workers, cap: int | None = None) -> int:
    """The number of local workers (processes or threads): ``workers``, or for ``None``
    the usable cores (at most ``cap``, the number of jobs there are); an
    :class:`~fuzzyquad.errors.InputError` unless it is a positive integer."""
    if workers is None:
        workers = usable_cores() if cap is None else min(cap, usable_cores())
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers: expected a positive integer, got {workers!r}")
    return workers


def _worker_start() -> None:
    """Pool initializer: Ctrl-C is the driver's to handle, and the worker ends with it.

    SIGINT is ignored: Ctrl-C reaches the whole process group, and a worker interrupted
    while it hands back a result can leave the result queue's lock taken, so that the
    driver and the other workers wait for each other forever; the driver stops its workers
    itself (:meth:`WorkerPool.stop`). A driver killed with SIGKILL (or one that crashed)
    cannot, and a worker waiting for its next case would wait forever, holding its memory:
    a thread ends the worker when its parent pid changes (it is re-parented when its
    parent dies; its case, if any, is unrecorded and runs again on the next resume). The
    parent is the driver where workers are forked or spawned, and the fork server where
    they come from one, which exits when the driver does. A thread rather than Linux's
    parent-death signal: that signal follows the thread that started the worker, which in
    a pool is not always the driver's main thread.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # the driver stops its workers with SIGTERM (WorkerPool.stop, the pool itself when
    # broken): that must end a worker, not raise the command line's SIGTERM handler that
    # a forked worker inherits, which would print a traceback
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="fuzzyquad-parent-watch", daemon=True).start()


class WorkerPool(ProcessPoolExecutor):
    """Local worker processes that end with their driver (:func:`_worker_start`); on Ctrl-C
    or any error in the block, ``with`` stops them at once instead of waiting for the
    running jobs."""

    def __init__(self, max_workers: int):
        super().__init__(max_workers=max_workers, initializer=_worker_start)

    def stop(self) -> None:
        """Drop the queued jobs and end the workers now (their running jobs are lost)."""
        processes = list(
            (self._processes or {}).values()
        )  # the pool's own table (Python 3.11-3.14)
        self.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=5.0)

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.stop()
            return False
        return super().__exit__(exc_type, exc, tb)


def worker_pool(max_workers: int) -> WorkerPool:
    """A :class:`WorkerPool` of ``max_workers`` processes."""
    return WorkerPool(max_workers)
