"""The analyses timed end to end: stability tools, sweeps, ``reproduce``, the start-up."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

from .._cores import usable_cores
from ..errors import InputError
from .memory import checked, fuzzyquad_command, run_measured
from .timing import interleaved, median, spread

if TYPE_CHECKING:
    from .suite import SuiteSizes

__all__ = [
    "bench_stability_tools",
    "sweep_spec",
    "time_sweep",
    "bench_sweeps",
    "bench_reproduce",
    "bench_startup",
    "SWEEP_KEYS",
]

#: The keys of :func:`bench_sweeps` that are rates or their ratios (null when not measured).
SWEEP_KEYS = (
    "sweep_cases_per_s",
    "sweep_cases_per_s_1",
    "sweep_cases_per_s_2",
    "sweep_cases_per_s_dask",
    "sweep_speedup_2_over_1",
    "sweep_dask_over_local",
)
#: Stride maps per round of ``stride_map_s`` (one is too short to time alone).
STRIDES_PER_ROUND = 20


def bench_stability_tools(preset: str, repeats: int) -> dict:
    """Stride map, full Poincare analysis, margin search: medians of interleaved runs.

    Returns
    -------
    dict
        ``stride_map_s``: one evaluation (one compiled gait cycle, the mean of
        :data:`STRIDES_PER_ROUND` per round); ``poincare_s``:
        :func:`~fuzzyquad.stability.analyze` from the initial guess (fixed point, both
        Jacobians, the step sweep), the stride maps of each Jacobian side by side on the
        usable cores (threads), and ``poincare_one_thread_s`` the same on one thread;
        ``margin_s``: :func:`~fuzzyquad.stability.margins` of fuzzy-backstepping at the
        paper's point (the push at t = 3 s in the scenarios' direction, noise seed 0, no
        levels checked below the brackets: one bisection each, the workload this
        benchmark has always timed; the margins over phases and seeds repeat it per
        point); ``poincare_threads``, ``poincare_evaluations``,
        ``margin_evaluations`` (stride maps by search) and ``stability_spread_s``.
    """
    from ..stability import StrideMap, analyze, margins
    from ..stability.margins import PAPER_POINT

    stride_map = StrideMap(preset, "fuzzy")
    one_thread = StrideMap(preset, "fuzzy", workers=1)
    x0 = stride_map.initial_guess()
    analyze(stride_map, x0, sweep=(1.0,), second_jacobian=False)  # warm-up
    info: dict = {"poincare_threads": stride_map.workers}

    def stride():
        t0 = time.perf_counter()
        for _ in range(STRIDES_PER_ROUND):
            stride_map(x0)
        return (time.perf_counter() - t0) / STRIDES_PER_ROUND

    def poincare():
        info["poincare_evaluations"] = analyze(stride_map, x0).evaluations

    def poincare_one_thread():
        analyze(one_thread, x0)

    def margin():
        found = margins(preset, "fuzzy", **PAPER_POINT, checks=0)
        info["margin_evaluations"] = {
            kind: getattr(found, kind).evaluations for kind in ("mass", "push", "noise")
        }

    times = interleaved(
        {
            "stride_map_s": stride,
            "poincare_s": poincare,
            "poincare_one_thread_s": poincare_one_thread,
            "margin_s": margin,
        },
        repeats,
        self_timed=("stride_map_s",),
    )
    return {
        **{name: median(seconds) for name, seconds in times.items()},
        **info,
        "stability_spread_s": {name: spread(seconds) for name, seconds in times.items()},
    }


def sweep_spec(cases: int, duration: float, name: str):
    """The benchmark's sweep: ``cases`` walks of ``duration`` s, fuzzy-backstepping on
    ``paper``, the body mass +0 to +30% from the margins' perturbation time; runs too
    short to meet it (warm-ups, tests) vary the measurement noise instead."""
    from ..stability.margins import PERTURBATION_TIME
    from ..sweep import spec_from_dict

    perturbation = (
        {"kind": "mass", "values": {"linspace": [0.0, 0.3, int(cases)]}}
        if duration > PERTURBATION_TIME
        else {"kind": "noise", "values": {"linspace": [0.0, 0.003, int(cases)]}}
    )
    return spec_from_dict(
        {
            "name": name,
            "config": "paper",
            "controllers": ["fuzzy"],
            "duration": float(duration),
            "seeds": 1,
            "measures": ["status", "max_tracking_error_rad", "peak_voltage_V"],
            "perturbation": perturbation,
        },
        source="fuzzyquad bench",
    )


def time_sweep(spec, workers=None, scheduler=None) -> float:
    """Wall seconds of ``run_sweep`` of ``spec`` into a fresh temporary folder (nothing reused)."""
    from ..sweep import run_sweep

    folder = tempfile.mkdtemp(prefix="fuzzyquad-bench-sweep-")
    try:
        t0 = time.perf_counter()
        counts = run_sweep(spec, folder, workers=workers, progress=False, scheduler=scheduler)
        wall = time.perf_counter() - t0
        if counts["ran"] != len(spec.cases()):
            raise RuntimeError(f"bench: the sweep ran {counts['ran']} of {len(spec.cases())} cases")
        return wall
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def bench_sweeps(sizes: SuiteSizes, notes: dict) -> dict:
    """Cases per second of sweeps of ``sizes.sweep_cases`` walks, interleaved rounds.

    On 1 and 2 local processes (``run_sweep(workers=...)``: 1 runs in this process, 2
    starts a process pool, its start included), on the usable local cores when they are
    not 2, and on a two-worker Dask ``LocalCluster`` on loopback, started and warmed up
    (two cases) before the timing. A key that cannot be measured (no pyarrow, no dask)
    is None, with the reason in ``notes``.

    Returns
    -------
    dict
        :data:`SWEEP_KEYS` (``sweep_speedup_2_over_1`` and ``sweep_dask_over_local`` the
        ratios of the rates), ``sweep_cases``, ``sweep_case_duration_s``,
        ``sweep_spread_s`` (seconds of each kind of sweep).
    """
    from ..sweep.run import require_pyarrow

    spec = sweep_spec(sizes.sweep_cases, sizes.sweep_duration, "bench")
    n = len(spec.cases())
    try:
        require_pyarrow()
    except InputError as exc:  # the sweeps cannot write their table: not measured, said why
        notes.update({key: str(exc) for key in SWEEP_KEYS})
        return {
            "sweep_cases": n,
            "sweep_case_duration_s": sizes.sweep_duration,
            **dict.fromkeys(SWEEP_KEYS),
            "sweep_spread_s": {},
        }
    functions = {
        "1": lambda: time_sweep(spec, workers=1),
        "2": lambda: time_sweep(spec, workers=2),
    }
    cores = usable_cores()
    if cores != 2:
        functions["all"] = lambda: time_sweep(spec, workers=cores)
    cluster = None
    try:
        try:
            from dask.distributed import LocalCluster
        except ImportError:
            notes["sweep_cases_per_s_dask"] = (
                'dask is not installed (pip install "fuzzyquad[sweep]")'
            )
        else:
            cluster = LocalCluster(
                n_workers=2,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            )
            address = cluster.scheduler_address
            time_sweep(sweep_spec(2, sizes.sweep_duration, "bench-warm-up"), scheduler=address)
            functions["dask"] = lambda: time_sweep(spec, scheduler=address)
        time_sweep(sweep_spec(1, 0.05, "bench-warm-up"), workers=1)
        times = interleaved(functions, sizes.sweep_repeats, self_timed=tuple(functions))
    finally:
        if cluster is not None:
            cluster.close()
    rate = {name: n / median(seconds) for name, seconds in times.items()}
    out = {
        "sweep_cases": n,
        "sweep_case_duration_s": sizes.sweep_duration,
        "sweep_cases_per_s_1": rate["1"],
        "sweep_cases_per_s_2": rate["2"],
        "sweep_cases_per_s": rate.get("all", rate["2"]),
        "sweep_speedup_2_over_1": rate["2"] / rate["1"],
        "sweep_cases_per_s_dask": rate.get("dask"),
        "sweep_dask_over_local": rate["dask"] / rate["2"] if "dask" in rate else None,
        "sweep_spread_s": {name: spread(seconds) for name, seconds in times.items()},
    }
    if cores == 2:
        notes["sweep_cases_per_s"] = (
            "the usable cores = 2 on this machine: the same runs as sweep_cases_per_s_2"
        )
    return out


def bench_reproduce(quick: bool = False) -> dict:
    """``fuzzyquad reproduce`` end to end in a fresh process, into an empty temporary
    folder (nothing cached).

    Returns
    -------
    dict
        ``reproduce_s`` (wall time), ``reproduce_peak_mb`` (the largest process's peak
        resident set), ``reproduce_tree_peak_mb`` (the sampled peak of the whole process
        tree; the margin searches run in child processes), ``reproduce_quick``,
        ``reproduce_failed_runs``, ``reproduce_figures``.
    """
    folder = tempfile.mkdtemp(prefix="fuzzyquad-bench-reproduce-")
    try:
        command = [*fuzzyquad_command(), "reproduce", "--out", str(Path(folder) / "report")]
        command += ["--json", *(["--quick"] if quick else [])]
        res = checked(run_measured(command, sample_tree=True), "reproduce")
        summary = json.loads(res["stdout"])
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return {
        "reproduce_s": res["wall_s"],
        "reproduce_peak_mb": res["peak_mb"],
        "reproduce_tree_peak_mb": res["tree_peak_mb"],
        "reproduce_quick": quick,
        "reproduce_failed_runs": len(summary["failed_runs"]),
        "reproduce_figures": summary["figures"],
    }


def bench_startup(repeats: int, command=None) -> dict:
    """Start-up of ``fuzzyquad simulate nominal`` in fresh processes.

    The user's own cache (:func:`fuzzyquad._jit.kernel_cache_dir`) is neither read nor
    written, and the temporary folders are removed.

    Parameters
    ----------
    repeats : int
        Processes timed with the cache filled.
    command : list of str, optional
        Replaces the command (for tests).

    Returns
    -------
    dict
        ``cold_start_s``: with ``NUMBA_CACHE_DIR`` pointing at a new empty folder, so
        every kernel is compiled (as after a fresh install; the command line splits that
        over two processes, :mod:`fuzzyquad.sim.compilation`);
        ``cold_start_one_process_s``: the same with ``FUZZYQUAD_COMPILE_PROCESSES=1``, in
        another empty folder, measured first; ``warm_start_s``: median of ``repeats``
        later processes with the folder filled (``warm_start_spread_s``);
        ``startup_cache_files``: the index files numba wrote (a check that it honoured
        the variable); ``startup_command``.
    """
    from .._jit import CACHE_VARIABLE
    from ..sim.compilation import PROCESSES_VARIABLE

    cmd = command or [*fuzzyquad_command(), "simulate", "nominal", "--json"]
    folders = [tempfile.mkdtemp(prefix="fuzzyquad-bench-numba-cache-") for _ in range(2)]
    try:
        env = {**os.environ, "NUMBA_CACHE_DIR": folders[0], PROCESSES_VARIABLE: "1"}
        env.pop("NUMBA_DISABLE_JIT", None)
        env.pop(CACHE_VARIABLE, None)  # it would take precedence over NUMBA_CACHE_DIR
        one = checked(run_measured(cmd, env=env), "the cold start in one process")
        env = {**env, "NUMBA_CACHE_DIR": folders[1]}
        env.pop(PROCESSES_VARIABLE)
        cold = checked(run_measured(cmd, env=env), "the cold start")
        files = sum(1 for _ in Path(folders[1]).rglob("*.nbi"))
        warm = [
            checked(run_measured(cmd, env=env), "the warm start")["wall_s"] for _ in range(repeats)
        ]
    finally:
        for folder in folders:
            shutil.rmtree(folder, ignore_errors=True)
    return {
        "cold_start_s": cold["wall_s"],
        "cold_start_one_process_s": one["wall_s"],
        "warm_start_s": median(warm),
        "warm_start_spread_s": spread(warm),
        "startup_cache_files": files,
        "startup_command": " ".join(Path(cmd[0]).name if i == 0 else c for i, c in enumerate(cmd)),
    }
