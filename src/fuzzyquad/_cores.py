"""The cores this process may run on, and the processes a command starts on them."""

from __future__ import annotations

import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor

from .errors import InputError

__all__ = ["usable_cores", "check_workers", "worker_pool", "stop_workers", "PARENT_POLL_S"]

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


def _exit_with_parent() -> None:
    """Pool initializer: end this worker when the process that started it is gone.

    A driver killed with SIGKILL (or one that crashed) cannot stop its workers, and a
    worker waiting for its next case would wait forever, holding its memory. A worker is
    re-parented when its parent dies, so a thread that sees its parent pid change ends the
    process at once (its case, if any, is unrecorded and runs again on the next resume).
    The parent is the driver where workers are forked or spawned, and the fork server
    where they come from one, which exits when the driver does. A thread rather than
    Linux's parent-death signal: that signal follows the thread that started the worker,
    which in a pool is not always the driver's main thread.
    """
    # the pool stops its workers with SIGTERM, and so does stop_workers: that must end a
    # worker, not raise the command line's SIGTERM handler that a forked worker inherits
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="fuzzyquad-parent-watch", daemon=True).start()


def worker_pool(max_workers: int) -> ProcessPoolExecutor:
    """A pool of local worker processes that end with this process, also when it is
    killed (:func:`_exit_with_parent`)."""
    return ProcessPoolExecutor(max_workers=max_workers, initializer=_exit_with_parent)


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """Drop a pool's queued jobs and end its worker processes now, for a driver that stops.

    Ctrl-C reaches the workers too (they share the terminal's process group), but SIGTERM
    is sent to the driver alone: without this its workers would finish the jobs under way,
    and the driver's exit would wait for them. What the workers were computing is lost,
    which is what stopping means: a sweep records a case only when its row comes back.
    """
    processes = list((getattr(pool, "_processes", None) or {}).values())  # no public accessor
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.terminate()
