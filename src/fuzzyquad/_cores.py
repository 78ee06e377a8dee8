"""The cores this process may run on, and how many processes a command starts."""

from __future__ import annotations

import os

from .errors import InputError

__all__ = ["usable_cores", "check_workers"]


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
