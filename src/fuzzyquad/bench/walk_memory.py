"""The nominal walk in a fresh process, for its peak memory: ``python -m fuzzyquad.bench.walk_memory``.

Usage: ``python -m fuzzyquad.bench.walk_memory DURATION plain|traced``. Runs a short
warm-up walk (loading the kernels), then the walk of ``DURATION`` simulated seconds,
with ``traced`` under ``tracemalloc``; prints one line of JSON: the status, the wall time
and the peak that ``tracemalloc`` saw (0 when ``plain``). The process's own peak
resident set is measured from outside (:func:`fuzzyquad.bench.memory.run_measured`).
"""

from __future__ import annotations

import json
import sys
import time
import tracemalloc

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    import fuzzyquad as fq

    duration, mode = argv if argv is not None else sys.argv[1:]
    config = fq.load_config("paper")
    fq.simulate(config, "fuzzy", 0.05)  # the kernels loaded before anything is measured
    traced = mode == "traced"
    if traced:
        tracemalloc.start()
    try:
        t0 = time.perf_counter()
        result = fq.simulate(config, "fuzzy", float(duration))
        wall = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1] if traced else 0
    finally:
        if traced:
            # run in a process of its own it ends here anyway; run in another program's
            # process, tracing left on would slow everything after it (and its forks) ~5x
            tracemalloc.stop()
    print(
        json.dumps({"status": result.status, "wall_s": wall, "tracemalloc_peak_mb": peak / 2**20})
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
