"""Medians, spreads and interleaved rounds: how every figure of the suite is timed."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterable, Mapping
from typing import cast

__all__ = ["median", "spread", "interleaved"]


def median(values: Iterable[float]) -> float:
    """The median of ``values`` as a float."""
    return float(statistics.median(values))


def spread(values: list[float]) -> dict:
    """Median, minimum, maximum and count of ``values`` (the spread kept beside a median)."""
    return {
        "median": median(values),
        "min": float(min(values)),
        "max": float(max(values)),
        "n": len(values),
    }


def interleaved(
    functions: Mapping[str, Callable[[], object]], repeats: int, self_timed: Iterable[str] = ()
) -> dict[str, list[float]]:
    """Call each of ``functions`` (name -> callable) once per round, ``repeats`` rounds.

    Rounds rather than one benchmark after another, so that a burst of load on a shared
    machine hits every benchmark alike.

    Parameters
    ----------
    functions : mapping of str to callable
        What to time, called in this order within each round.
    repeats : int
        Rounds.
    self_timed : iterable of str
        Names of callables that return their own seconds (to leave their set-up out);
        the others are timed around the call.

    Returns
    -------
    dict
        The seconds of each call, by name, in the order of the rounds.
    """
    self_timed = frozenset(self_timed)
    out: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(repeats):
        for name, function in functions.items():
            t0 = time.perf_counter()
            returned = function()
            elapsed = time.perf_counter() - t0
            out[name].append(float(cast(float, returned)) if name in self_timed else elapsed)
    return out
