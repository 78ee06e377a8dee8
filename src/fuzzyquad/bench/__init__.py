"""Benchmarks that print JSON: medians of repeated runs, never timed tests.

Usage::

    fuzzyquad bench [--json] [--quick]          # the suite (run_suite): every figure and target
    python -m fuzzyquad.bench suite [--quick]   # the same, as JSON
    python -m fuzzyquad.bench walk [--repeats 5] [--duration 20] [--controller fuzzy] [--mujoco]
    python -m fuzzyquad.bench kernels [--repeats 5] [--calls 4000]
    python -m fuzzyquad.bench stability [--repeats 3]

The parts, each also a piece of the suite:

- :mod:`~fuzzyquad.bench.suite`: :func:`run_suite`, its sizes, targets and table;
- :mod:`~fuzzyquad.bench.walks`: the nominal walk, native and on MuJoCo, and its peak
  memory in a fresh process (:mod:`~fuzzyquad.bench.walk_memory`);
- :mod:`~fuzzyquad.bench.kernels`: the loop's compiled kernels one by one, and the floor
  of a MuJoCo-plant loop;
- :mod:`~fuzzyquad.bench.tools`: the stability tools, sweeps, ``reproduce``, the start-up;
- :mod:`~fuzzyquad.bench.memory`: fresh processes and their peak memory;
- :mod:`~fuzzyquad.bench.timing`: medians, spreads, interleaved rounds.
"""

from .kernels import bench_kernels, bench_mujoco_floor
from .memory import run_measured
from .suite import REQUIRED_KEYS, TARGETS, SuiteSizes, breakdown, format_suite, run_suite
from .tools import (
    bench_reproduce,
    bench_stability_tools,
    bench_startup,
    bench_sweeps,
    sweep_spec,
    time_sweep,
)
from .walks import bench_walk_memory, bench_walks

__all__ = [
    "run_suite",
    "format_suite",
    "breakdown",
    "SuiteSizes",
    "TARGETS",
    "REQUIRED_KEYS",
    "bench_walks",
    "bench_walk_memory",
    "bench_kernels",
    "bench_mujoco_floor",
    "bench_stability_tools",
    "bench_sweeps",
    "bench_reproduce",
    "bench_startup",
    "run_measured",
    "sweep_spec",
    "time_sweep",
]
