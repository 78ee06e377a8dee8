"""Benchmarks that print JSON: medians of repeated runs, never timed tests.

Usage::

    fuzzyquad bench [--json] [--quick]          # the suite (run_suite): every figure and target
    python -m fuzzyquad.bench suite [--quick]   # the same, as JSON
    python -m fuzzyquad.bench model [--repeats 7] [--calls 20000]
    python -m fuzzyquad.bench walk [--repeats 5] [--duration 20] [--controller fuzzy]

The suite (:func:`run_suite`) measures on the machine it runs on: the compiled kernels
(microseconds per call, over states of the nominal walk), the nominal 20 s walk on the
native engine and with MuJoCo as the plant (interleaved), its peak memory in a fresh
process, the stability tools, sweeps on one and two local processes and on a two-worker
Dask cluster, ``fuzzyquad reproduce`` end to end, and the start-up of a fresh
``fuzzyquad simulate nominal`` with an empty and with a filled numba cache. Every timing
is a median over repeated runs after a warm-up, the repeats of different benchmarks
interleaved so that a burst of load on a shared machine hits all of them alike, except
three that are single runs because each takes minutes or cannot be warmed up: the cold
starts (an empty cache is cold only once), ``reproduce`` end to end, and the peak
memory of a walk in a fresh process. A benchmarked walk must end ``ok`` (a run that
fails early would be timed as a shorter one): otherwise the suite raises
:class:`~fuzzyquad.errors.SimulationFailed`.

``model`` times the compiled constrained forward dynamics (M, h, J, Jdot qdot, motor
forces and the KKT solve) and the impact map, called from jitted code over a set of
states (the cost inside a compiled simulation loop), and the same through the Python
API (validation and dispatch included).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np

from ._cores import usable_cores
from ._jit import njit
from .errors import InputError

__all__ = [
    "bench_model",
    "bench_walk",
    "bench_stability",
    "bench_plants",
    "run_suite",
    "format_suite",
    "SuiteSizes",
    "TARGETS",
    "REQUIRED_KEYS",
    "main",
]


@njit(error_model="numpy")
def _loop_fd(A, Q, QD, V, mask, qext, fh, qdd, forces):
    acc = 0.0
    for k in range(Q.shape[0]):
        forward_dynamics_k(A, Q[k], QD[k], V[k], mask, qext, fh, 20.0, 100.0, qdd, forces)
        acc += qdd[0]
    return acc


@njit(error_model="numpy")
def _loop_impact(A, Q, QD, mask, qdp, imp):
    acc = 0.0
    for k in range(Q.shape[0]):
        impact_k(A, Q[k], QD[k], mask, qdp, imp)
        acc += qdp[0]
    return acc


from .model.dynamics import forward_dynamics_k, impact_k  # noqa: E402  (used by the kernels above)


def _states(robot, n, seed=0):
    from .model import standing_pose

    rng = np.random.default_rng(seed)
    q0 = standing_pose(robot, 1.05, foot_offsets=(0.1, -0.1, 0.1, -0.1))
    Q = q0 + 0.05 * rng.uniform(-1, 1, size=(n, 11))
    QD = rng.normal(size=(n, 11))
    V = rng.uniform(-40, 40, size=(n, 8))
    return Q, QD, V


def _median_us(fn, calls, repeats):
    fn()  # compile / warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(times), min(times), max(times)


def bench_model(preset: str = "paper", calls: int = 20000, repeats: int = 7) -> dict:
    """Microseconds per evaluation, median (and min, max) over ``repeats`` runs of ``calls`` calls."""
    from . import model
    from .config import load_robot

    robot = load_robot(preset)
    A = robot.arrays
    Q, QD, V = _states(robot, calls)
    qext = np.zeros(11)
    fh = model.foot_positions(robot, Q[0])
    qdd, forces, qdp, imp = np.empty(11), np.empty((4, 2)), np.empty(11), np.empty((4, 2))
    out = {
        "benchmark": "model",
        "preset": preset,
        "calls_per_run": calls,
        "repeats": repeats,
        "unit": "microseconds per evaluation",
        "results": {},
    }
    res = out["results"]
    for stance in ("ABCD", "BCD", ""):
        mask = model.stance_mask(stance)
        med, lo, hi = _median_us(
            lambda mask=mask: _loop_fd(A, Q, QD, V, mask, qext, fh, qdd, forces), calls, repeats
        )
        res[f"forward_dynamics_jit[{stance or 'none'}]"] = {"median": med, "min": lo, "max": hi}
    for stance in ("ABCD", "ABD"):
        mask = model.stance_mask(stance)
        med, lo, hi = _median_us(
            lambda mask=mask: _loop_impact(A, Q, QD, mask, qdp, imp), calls, repeats
        )
        res[f"impact_jit[{stance}]"] = {"median": med, "min": lo, "max": hi}
    n_py = min(calls, max(calls // 10, 100))  # at most the states there are

    def py_fd():
        for k in range(n_py):
            model.forward_dynamics(robot, Q[k], QD[k], V[k], "ABCD")

    med, lo, hi = _median_us(py_fd, n_py, repeats)
    res["forward_dynamics_python_api[ABCD]"] = {"median": med, "min": lo, "max": hi}
    out["machine"] = {
        "python": sys.version.split()[0],
        "numba": nb.__version__,
        "numpy": np.__version__,
        "platform": platform.platform(),
        "processor": platform.machine(),
    }
    return out


def bench_walk(
    preset: str = "paper", duration: float = 20.0, repeats: int = 5, controller: str = "fuzzy"
) -> dict:
    """Wall time and real-time factor of the nominal walk, median over ``repeats`` runs.

    The first call (numba compilation or cache loading) is timed separately and not
    counted. One core: the loop is single-threaded.
    """
    from .config import load_config
    from .sim import simulate

    cfg = load_config(preset)
    t0 = time.perf_counter()
    simulate(cfg, controller, 0.05)
    first = time.perf_counter() - t0
    walls = []
    status = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = simulate(cfg, controller, duration)
        walls.append(time.perf_counter() - t0)
        status = r.status
    med = statistics.median(walls)
    return {
        "benchmark": "walk",
        "preset": preset,
        "controller": controller,
        "simulated_s": duration,
        "repeats": repeats,
        "status": status,
        "wall_s": {"median": med, "min": min(walls), "max": max(walls)},
        "real_time_factor": {
            "median": duration / med,
            "min": duration / max(walls),
            "max": duration / min(walls),
        },
        "microseconds_per_control_sample": med / (duration / cfg.control.sample_time) * 1e6,
        "first_call_s": first,
        "machine": {
            "python": sys.version.split()[0],
            "numba": nb.__version__,
            "numpy": np.__version__,
            "platform": platform.platform(),
            "processor": platform.machine(),
        },
    }


def _machine() -> dict:
    import os

    return {
        "python": sys.version.split()[0],
        "numba": nb.__version__,
        "numpy": np.__version__,
        "platform": platform.platform(),
        "processor": platform.machine(),
        "cores": os.cpu_count(),
    }


def bench_stability(preset: str = "paper", repeats: int = 3, controller: str = "fuzzy") -> dict:
    """Wall times of the stability tools, medians over ``repeats`` runs after a warm-up.

    ``stride_map_s``: one evaluation of the stride map (one compiled gait cycle);
    ``poincare_s``: a full analysis (fixed point from the initial guess, the central and
    regression Jacobians, the step sweep over five steps); ``margins_s``: the three margin
    searches of one controller (bisection to the default tolerances, side by side on
    threads, the mass check's stride maps on the usable cores).
    """
    from .stability import StrideMap, analyze, margins

    P = StrideMap(preset, controller)
    x0 = P.initial_guess()
    analyze(P, x0, sweep=(1.0,), second_jacobian=False)  # warm-up: compile or load the kernels
    stride, poincare, margin, evaluations = [], [], [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(20):
            P(x0)
        stride.append((time.perf_counter() - t0) / 20)
        t0 = time.perf_counter()
        an = analyze(P, x0)
        poincare.append(time.perf_counter() - t0)
        evaluations = an.evaluations
    for _ in range(repeats):
        t0 = time.perf_counter()
        m = margins(preset, controller)
        margin.append(time.perf_counter() - t0)
    return {
        "benchmark": "stability",
        "preset": preset,
        "controller": controller,
        "repeats": repeats,
        "stride_map_s": statistics.median(stride),
        "poincare_s": statistics.median(poincare),
        "poincare_evaluations": evaluations,
        "margins_s": statistics.median(margin),
        "margin_evaluations": {k: getattr(m, k).evaluations for k in ("mass", "push", "noise")},
        "spectral_radius": an.spectral_radius,
        "machine": _machine(),
    }


def bench_plants(repeats: int = 3, controller: str = "fuzzy") -> dict:
    """Real-time factors of the nominal 20 s walk on three plants, interleaved in one run:
    the native engine on `paper` (the reference), the native engine on `rated` (voltage
    limits in the QP and the plant), and MuJoCo as the plant on `paper`."""
    from .sim import simulate

    cases = {
        "native_paper": ("paper", "native"),
        "native_rated": ("rated", "native"),
        "mujoco_paper": ("paper", "mujoco"),
    }
    for preset, engine in cases.values():
        simulate(preset, controller, 0.05, engine=engine)  # warm-up
    walls = {k: [] for k in cases}
    status = {}
    for _ in range(repeats):
        for name, (preset, engine) in cases.items():
            t0 = time.perf_counter()
            r = simulate(preset, controller, 20.0, engine=engine)
            walls[name].append(time.perf_counter() - t0)
            status[name] = r.status
    out = {"benchmark": "plants", "controller": controller, "simulated_s": 20.0, "repeats": repeats}
    for name in cases:
        med = statistics.median(walls[name])
        out[name] = {"wall_s": med, "real_time_factor": 20.0 / med, "status": status[name]}
    out["native_over_mujoco"] = (
        out["native_paper"]["real_time_factor"] / out["mujoco_paper"]["real_time_factor"]
    )
    out["machine"] = _machine()
    return out


# =============================================================================== the suite
# The wrappers below call the kernels over arrays of states, as the compiled loop does.
# They are cached on disk like every kernel; numba's cache does not notice a change in a
# callee of another module, so after editing a kernel delete the package's *.nbi and *.nbc
# files (docs/performance.md), or these would time the kernels as they were.
@njit(error_model="numpy")
def _states_reduced(A, Q, QD, V, S, qext, qdd, forces, W):
    acc = 0.0
    for k in range(Q.shape[0]):
        reduced_dynamics_k(A, Q[k], QD[k], V[k], S[k], qext, qdd, forces, True, KNOWN_NOTHING, W)
        acc += qdd[0]
    return acc


@njit(error_model="numpy")
def _states_reduced_then_rates(A, Q, QD, V, S, qext, qdd, forces, W, repeats):
    """Each state: a full evaluation, then ``repeats`` at the same angles with
    ``KNOWN_POSITION`` (the step's third stage after its second)."""
    acc = 0.0
    for k in range(Q.shape[0]):
        reduced_dynamics_k(A, Q[k], QD[k], V[k], S[k], qext, qdd, forces, True, KNOWN_NOTHING, W)
        for _ in range(repeats):
            reduced_dynamics_k(
                A, Q[k], QD[k], V[k], S[k], qext, qdd, forces, True, KNOWN_POSITION, W
            )
            acc += qdd[0]
    return acc


#: ``KNOWN_POSITION`` evaluations after each full one in the benchmark: the difference
#: it is measured by is then this many evaluations long, well above the timing noise.
_KNOWN_POSITION_REPEATS = 8


@njit(error_model="numpy")
def _states_kkt(A, Q, QD, V, S, qext, FH, qdd, forces):
    acc = 0.0
    for k in range(Q.shape[0]):
        forward_dynamics_k(A, Q[k], QD[k], V[k], S[k], qext, FH[k], 20.0, 100.0, qdd, forces)
        acc += qdd[0]
    return acc


@njit(error_model="numpy")
def _states_control(nominal, ctrl, fuzzy, Q, QD, S, TH, THD, THDD, v, k1, k2, lam, ws, model_ws):
    acc = 0.0
    for k in range(Q.shape[0]):
        control_k(
            nominal,
            ctrl,
            fuzzy,
            Q[k],
            QD[k],
            S[k],
            TH[k],
            THD[k],
            THDD[k],
            v,
            k1,
            k2,
            lam,
            False,
            ws,
            model_ws,
        )
        acc += v[0]
    return acc


@njit(error_model="numpy")
def _states_fuzzy(F, E, ED, k1, k2):
    acc = 0.0
    for k in range(E.shape[0]):
        fuzzy_gains_k(F, E[k], ED[k], k1, k2)
        acc += k1[0]
    return acc


from .control.backstepping import control_k, ctrl_work  # noqa: E402  (used by the kernels above)
from .control.fuzzy import fuzzy_gains_k  # noqa: E402
from .model.dynamics import KNOWN_NOTHING, KNOWN_POSITION, dyn_work, reduced_dynamics_k  # noqa: E402


@dataclasses.dataclass(frozen=True)
class SuiteSizes:
    """How much :func:`run_suite` measures (the defaults are the documented suite).

    Attributes
    ----------
    repeats : int
        Timed runs of each walk and microbenchmark (medians), after a warm-up.
    walk_duration, mujoco_duration : float
        Simulated seconds of the native and the MuJoCo walk.
    calls : int
        States of the nominal walk per microbenchmark run (one call each).
    stability_repeats : int
        Timed runs of the stride map, the Poincare analysis and the margin search.
    sweep_cases : int
        Cases of each sweep (20 s walks under a mass change of 0 to 30%).
    sweep_repeats : int
        Timed sweeps of each kind (1 and 2 local workers, Dask), interleaved.
    sweep_duration : float
        Simulated seconds of each sweep case.
    startup_repeats : int
        Fresh processes timed with a filled cache (each cold start is timed once).
    startup : bool
        Time the start-up (False: ``cold_start_s``, ``cold_start_one_process_s`` and
        ``warm_start_s`` are null).
    reproduce_quick : bool
        Time ``fuzzyquad reproduce --quick`` instead of the full study (for tests only).
    """

    repeats: int = 5
    walk_duration: float = 20.0
    mujoco_duration: float = 20.0
    calls: int = 4000
    stability_repeats: int = 3
    sweep_cases: int = 100
    sweep_repeats: int = 3
    sweep_duration: float = 20.0
    startup_repeats: int = 3
    startup: bool = True
    reproduce_quick: bool = False

    def __post_init__(self):
        for name in (
            "repeats",
            "calls",
            "stability_repeats",
            "sweep_cases",
            "sweep_repeats",
            "startup_repeats",
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"bench sizes: {name}: expected a positive integer, got {v!r}")
        for name in ("walk_duration", "mujoco_duration", "sweep_duration"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(
                    f"bench sizes: {name}: expected a positive number of seconds, got {v!r}"
                )


#: The targets: (key, comparison, threshold, what it means).
TARGETS = (
    ("walk_rtf", ">=", 250.0, "real-time factor of the nominal 20 s walk"),
    ("speedup_vs_mujoco", ">=", 2.5, "native walk over the MuJoCo-plant walk, same run"),
    (
        "speedup_vs_mujoco_floor",
        ">=",
        2.5,
        "native walk over mj_step + the controller step alone (a floor)",
    ),
    ("cold_start_s", "<", 20.0, "first `fuzzyquad simulate nominal`, empty numba cache"),
    ("warm_start_s", "<", 2.0, "a later `fuzzyquad simulate nominal`, filled cache"),
    ("poincare_s", "<", 2.0, "a full Poincare analysis"),
    ("reproduce_s", "<", 120.0, "`fuzzyquad reproduce` end to end"),
    ("reproduce_peak_mb", "<", 1024.0, "peak memory of reproduce (largest process, MiB)"),
    ("sweep_speedup_2_over_1", ">=", 1.8, "sweep: 2 local workers over 1"),
    ("sweep_dask_over_local", ">=", 0.9, "sweep: Dask (2 workers) over 2 local processes"),
)

#: Keys every suite result has (a number, or null with a note in ``notes``).
REQUIRED_KEYS = (
    "walk_rtf",
    "walk_wall_s",
    "walk_peak_mb",
    "walk_tracemalloc_peak_mb",
    "mujoco_walk_rtf",
    "mujoco_walk_wall_s",
    "speedup_vs_mujoco",
    "dynamics_us",
    "dynamics_known_position_us",
    "dynamics_kkt_us",
    "impact_us",
    "controller_step_us",
    "fuzzy_us",
    "loop_us_per_sample",
    "stride_map_s",
    "poincare_s",
    "poincare_one_thread_s",
    "margin_s",
    "sweep_cases_per_s",
    "sweep_cases_per_s_1",
    "sweep_cases_per_s_2",
    "sweep_cases_per_s_dask",
    "sweep_speedup_2_over_1",
    "sweep_dask_over_local",
    "reproduce_s",
    "reproduce_peak_mb",
    "reproduce_tree_peak_mb",
    "cold_start_s",
    "cold_start_one_process_s",
    "warm_start_s",
    "mujoco_step_us",
    "mujoco_floor_rtf",
    "speedup_vs_mujoco_floor",
)

_UNITS = {
    "walk_rtf": "x",
    "mujoco_walk_rtf": "x",
    "speedup_vs_mujoco": "x",
    "mujoco_floor_rtf": "x",
    "speedup_vs_mujoco_floor": "x",
    "sweep_speedup_2_over_1": "x",
    "sweep_dask_over_local": "x",
    "sweep_cases_per_s": "cases/s",
    "sweep_cases_per_s_1": "cases/s",
    "sweep_cases_per_s_2": "cases/s",
    "sweep_cases_per_s_dask": "cases/s",
}


def _unit(key):
    if key in _UNITS:
        return _UNITS[key]
    for suffix, unit in (("_us_per_sample", "us"), ("_us", "us"), ("_mb", "MiB"), ("_s", "s")):
        if key.endswith(suffix):
            return unit
    return ""


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _suite_machine() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    from ._version import __version__

    versions = {"fuzzyquad": __version__, "python": sys.version.split()[0]}
    for name in ("numpy", "numba", "llvmlite", "scipy", "mujoco", "dask", "distributed"):
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "usable_cores": usable_cores(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "versions": versions,
    }


def _median(xs):
    return float(statistics.median(xs))


def _spread(xs):
    return {"median": _median(xs), "min": float(min(xs)), "max": float(max(xs)), "n": len(xs)}


def _interleaved(fns: dict, repeats: int, self_timed=()) -> dict:
    """Call each of ``fns`` (name -> callable) once per round, ``repeats`` rounds; the
    seconds of each call, by name. The callables named in ``self_timed`` return their own
    seconds (to leave their set-up out); the others are timed around the call."""
    out = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            r = fn()
            out[name].append(float(r) if name in self_timed else time.perf_counter() - t0)
    return out


# ----------------------------------------------------------------- processes and memory
def _proportional_set_bytes(pid: int, page: int) -> int:
    """The proportional set size of ``pid`` (its resident pages, each shared page divided
    among the processes that share it: forked workers share their parent's), from
    ``/proc/PID/smaps_rollup``; the resident set where that file is missing."""
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                return int(line.split()[1]) * 1024
    except (OSError, IndexError, ValueError):
        pass
    return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * page


def _rss_tree_bytes(root: int) -> int:
    """Memory of ``root`` and all its descendants, shared pages counted once (the sum of
    their proportional set sizes; Linux /proc; 0 elsewhere)."""
    children: dict[int, list[int]] = {}
    try:
        entries = os.listdir("/proc")
    except OSError:
        return 0
    for e in entries:
        if not e.isdigit():
            continue
        try:
            stat = Path(f"/proc/{e}/stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        children.setdefault(ppid, []).append(int(e))
    total, todo = 0, [root]
    page = os.sysconf("SC_PAGE_SIZE")
    while todo:
        pid = todo.pop()
        todo.extend(children.get(pid, ()))
        try:
            total += _proportional_set_bytes(pid, page)
        except (OSError, IndexError, ValueError):
            pass
    return total


def _maxrss_mib(maxrss) -> float:
    """An ``ru_maxrss`` in MiB: it is in kibibytes on Linux, in bytes on macOS."""
    return maxrss / (2**20 if sys.platform == "darwin" else 2**10)


#: Runs the command given after its first argument and writes the command's
#: ``RUSAGE_CHILDREN`` peak resident set to the file named first. Linux counts in a child's
#: ``ru_maxrss`` the resident set it had before its ``exec``, which is its parent's: a
#: command started by the benchmark's own (large) process would report that instead of
#: its own; started by this small launcher, its figure is its own (the launcher's few
#: MiB being the floor).
_LAUNCHER = """
import resource, subprocess, sys
code = subprocess.call(sys.argv[2:])
with open(sys.argv[1], "w") as fh:
    fh.write(str(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss))
sys.exit(code if code >= 0 else 128 - code)
"""


def run_measured(cmd, *, env=None, cwd=None, sample_tree: bool = False) -> dict:
    """Run ``cmd`` in a fresh process; its wall time, exit code, output and peak memory.

    ``peak_mb`` is the peak resident set of the largest single process of its tree (the
    command, or one of its own children: ``ru_maxrss`` as ``wait4`` reports it), in MiB,
    taken by a small launcher process that starts the command (:data:`_LAUNCHER`: a
    child of this process would report this one's resident set). With ``sample_tree``,
    ``tree_peak_mb`` is the largest memory of
    the whole tree, shared pages counted once (the sum of the proportional set sizes),
    sampled every 0.2 s from ``/proc`` (Linux; None elsewhere): it can miss a short peak.
    """
    import subprocess
    import tempfile
    import threading

    with (
        tempfile.TemporaryFile() as out,
        tempfile.TemporaryFile() as err,
        tempfile.NamedTemporaryFile("r", suffix=".maxrss") as maxrss,
    ):
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [sys.executable, "-c", _LAUNCHER, maxrss.name, *cmd],
            env=env,
            cwd=cwd,
            stdout=out,
            stderr=err,
            stdin=subprocess.DEVNULL,
        )
        peak = [0]
        stop = threading.Event()

        def sample():
            while not stop.is_set():
                peak[0] = max(peak[0], _rss_tree_bytes(proc.pid))
                stop.wait(0.2)

        sampler = None
        if sample_tree and sys.platform.startswith("linux"):
            sampler = threading.Thread(target=sample, daemon=True)
            sampler.start()
        _, status, ru = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        stop.set()
        if sampler is not None:
            sampler.join()
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        try:
            peak_mb = _maxrss_mib(int(Path(maxrss.name).read_text()))
        except ValueError:  # the launcher itself failed: its own figure is all there is
            peak_mb = _maxrss_mib(ru.ru_maxrss)
        return {
            "wall_s": wall,
            "returncode": proc.returncode,
            "stdout": out.read().decode(errors="replace"),
            "stderr": err.read().decode(errors="replace"),
            "peak_mb": peak_mb,
            "tree_peak_mb": peak[0] / 2**20 if sampler is not None else None,
        }


def _fuzzyquad_command() -> list[str]:
    """``fuzzyquad`` as installed beside this interpreter, else ``python -m fuzzyquad``."""
    exe = Path(sys.executable).parent / ("fuzzyquad.exe" if os.name == "nt" else "fuzzyquad")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "fuzzyquad"]


def _checked(res: dict, what: str) -> dict:
    if res["returncode"] != 0:
        tail = "\n".join(res["stderr"].strip().splitlines()[-15:])
        raise RuntimeError(f"bench: {what} exited with code {res['returncode']}:\n{tail}")
    return res


# ----------------------------------------------------------------------------- the parts
def _walk_states(result, calls):
    """``calls`` samples of a walk, evenly spread: the states the kernels see in a run."""
    n = result.t.size
    idx = np.linspace(0, n - 1, min(calls, n)).round().astype(int)
    if idx.size < calls:  # a short walk: cycle through its samples
        idx = np.resize(idx, calls)
    dt = result.meta["sample_time"]
    thdd = (
        np.gradient(result.theta_desired_dot, dt, axis=0)
        if n > 1
        else np.zeros_like(result.theta_desired_dot)
    )
    c = np.ascontiguousarray
    return {
        "q": c(result.q[idx]),
        "qd": c(result.qd[idx]),
        "v": c(result.voltages[idx]),
        "stance": c(result.stance[idx]),
        "th_d": c(result.theta_desired[idx]),
        "thd_d": c(result.theta_desired_dot[idx]),
        "thdd_d": c(thdd[idx]),
        "e": c(result.q[idx, 2:] - result.theta_desired[idx]),
        "edot": c(result.qd[idx, 2:] - result.theta_desired_dot[idx]),
    }


def bench_kernels(result, robot, controller, calls: int, repeats: int) -> dict:
    """Microseconds per call of the loop's kernels over ``calls`` states of ``result``.

    ``dynamics_us``: the constrained forward dynamics the stages of the loop's step call
    (reduced coordinates, contact forces computed), with each state's own stance;
    ``dynamics_known_position_us``: the same after an evaluation at the same angles
    (``KNOWN_POSITION``, the step's third stage: the angles' part reused), timed as a
    full evaluation and 8 of these at each state (``dynamics_pair_us`` in the spreads),
    less ``dynamics_us``, over 8;
    ``dynamics_kkt_us``: the same by the full KKT system (``forward_dynamics_k``);
    ``impact_us``: the plastic impact map onto four feet; ``controller_step_us``: the
    whole control step (fuzzy bank, backstepping, inverse dynamics, internal-force QP);
    ``fuzzy_us``: the 18 fuzzy systems. Medians over ``repeats`` interleaved runs.
    """
    from . import model

    S = _walk_states(result, calls)
    A = robot.arrays
    FH = np.ascontiguousarray(np.stack([model.foot_positions(robot, q) for q in S["q"]]))
    qext = np.zeros(11)
    qdd, forces, qdp, imp = np.empty(11), np.empty((4, 2)), np.empty(11), np.empty((4, 2))
    v, k1, k2, lam = np.empty(8), np.empty(9), np.empty(9), np.empty((4, 2))
    W, ws = dyn_work(), ctrl_work()
    all_feet = np.ones(4, dtype=np.bool_)
    fns = {
        "dynamics_us": lambda: _states_reduced(
            A, S["q"], S["qd"], S["v"], S["stance"], qext, qdd, forces, W
        ),
        "dynamics_pair_us": lambda: _states_reduced_then_rates(
            A, S["q"], S["qd"], S["v"], S["stance"], qext, qdd, forces, W, _KNOWN_POSITION_REPEATS
        ),
        "dynamics_kkt_us": lambda: _states_kkt(
            A, S["q"], S["qd"], S["v"], S["stance"], qext, FH, qdd, forces
        ),
        "impact_us": lambda: _loop_impact(A, S["q"], S["qd"], all_feet, qdp, imp),
        "controller_step_us": lambda: _states_control(
            controller.robot.arrays,
            controller.arrays,
            controller.fuzzy.arrays,
            S["q"],
            S["qd"],
            S["stance"],
            S["th_d"],
            S["thd_d"],
            S["thdd_d"],
            v,
            k1,
            k2,
            lam,
            ws,
            W,
        ),
        "fuzzy_us": lambda: _states_fuzzy(controller.fuzzy.arrays, S["e"], S["edot"], k1, k2),
    }
    for fn in fns.values():
        fn()  # compile the wrapper, load the kernels
    times = _interleaved(fns, repeats)
    out = {k: _median(t) / calls * 1e6 for k, t in times.items()}
    out["kernel_spread_us"] = {
        k: {kk: vv / calls * 1e6 if kk != "n" else vv for kk, vv in _spread(t).items()}
        for k, t in times.items()
    }
    out["dynamics_known_position_us"] = (
        out.pop("dynamics_pair_us") - out["dynamics_us"]
    ) / _KNOWN_POSITION_REPEATS
    out["four_feet_fraction"] = float(np.mean(S["stance"].all(axis=1)))
    return out


def _mujoco_steps(result, robot, calls: int):
    """A callable that runs ``mj_step`` on the exported MJCF (the ``engine="mujoco"``
    options: 1 ms steps, elliptic cones) from ``calls`` states of the walk, each with its
    voltages written to ``ctrl`` and the state written back as a loop would read it, from
    Python as a user would call it."""
    import mujoco

    from .model.export import export_coordinates, to_mjcf
    from .sim.mujoco_engine import MujocoOptions

    opt = MujocoOptions()
    model = mujoco.MjModel.from_xml_string(
        to_mjcf(
            robot,
            foot_radius=opt.foot_radius,
            timestep=opt.timestep,
            integrator=opt.integrator,
            cone=opt.cone,
            impratio=opt.impratio,
            solref=opt.solref,
        )
    )
    data = mujoco.MjData(model)
    S = _walk_states(result, calls)
    T = export_coordinates()
    lift = np.zeros(11)
    lift[1] = opt.foot_radius
    qpos = np.ascontiguousarray(S["q"] @ T.T + lift)
    qvel = np.ascontiguousarray(S["qd"] @ T.T)
    volts = S["v"]

    def steps():
        for k in range(calls):
            data.qpos[:] = qpos[k]
            data.qvel[:] = qvel[k]
            data.ctrl[:] = volts[k]
            mujoco.mj_step(model, data)

    steps()
    return steps


def bench_mujoco_floor(cfg, result, duration: float, calls: int, repeats: int) -> dict:
    """The floor of any MuJoCo-as-plant loop of this controller, and the native walk over it.

    Each round times the native walk of ``duration`` s (``simulate``, as ``walk_rtf``),
    ``mj_step`` from ``calls`` states of the walk (:func:`_mujoco_steps`) and the controller
    step from the same states, one after the other, so that a slow phase of the machine
    hits all three.
    ``mujoco_step_us`` and ``floor_controller_us`` are the medians per call;
    ``mujoco_floor_rtf`` is ``1 ms / (mj_step + controller step)``, what a 1 kHz loop of
    this controller on MuJoCo could reach without any of the verdict bookkeeping of the
    ``engine="mujoco"`` path; ``speedup_vs_mujoco_floor`` is the median over the rounds
    of the native walk's real-time factor over that round's floor.
    """
    from .sim import simulate
    from .sim.driver import resolve_controller

    controller = resolve_controller("fuzzy", cfg)
    steps = _mujoco_steps(result, cfg.robot, calls)
    S = _walk_states(result, calls)
    v, k1, k2, lam, ws, W = (
        np.empty(8),
        np.empty(9),
        np.empty(9),
        np.empty((4, 2)),
        ctrl_work(),
        dyn_work(),
    )

    def control():
        _states_control(
            controller.robot.arrays,
            controller.arrays,
            controller.fuzzy.arrays,
            S["q"],
            S["qd"],
            S["stance"],
            S["th_d"],
            S["thd_d"],
            S["thdd_d"],
            v,
            k1,
            k2,
            lam,
            ws,
            W,
        )

    def walk():
        _require_ok(simulate(cfg, "fuzzy", duration))

    control()
    times = _interleaved({"walk": walk, "mj_step": steps, "control": control}, repeats)
    per_round = [
        (duration / w) / (1e3 / ((m + c) / calls * 1e6))
        for w, m, c in zip(times["walk"], times["mj_step"], times["control"])
    ]
    step_us = _median(times["mj_step"]) / calls * 1e6
    control_us = _median(times["control"]) / calls * 1e6
    return {
        "mujoco_step_us": step_us,
        "floor_controller_us": control_us,
        "mujoco_floor_rtf": 1e3 / (step_us + control_us),
        "speedup_vs_mujoco_floor": _median(per_round),
        "speedup_vs_mujoco_floor_per_round": per_round,
        "floor_walk_rtf": duration / _median(times["walk"]),
    }


def _require_ok(result) -> None:
    """A benchmarked walk that ended early would be timed as a shorter one: a failure."""
    if not result.ok:
        from .errors import SimulationFailed

        raise SimulationFailed(
            f"bench: the {result.meta.get('engine', 'native')} walk with {result.controller} "
            f"ended as {result.status} at t = {result.t[-1]:.3f} s",
            result,
        )


def bench_walks(cfg, sizes: SuiteSizes, mujoco: bool) -> dict:
    """The nominal walk with fuzzy-backstepping: the native engine and (``mujoco``) the
    MuJoCo plant, interleaved; the native one also split into the compiled loop and the
    Python side (the result's derived arrays)."""
    from .sim import driver, simulate

    loop_s = []
    touchdown_steps = [0]
    real = getattr(driver, "run_segment_k", None)  # the compiled loop, timed around each call

    def timed_segment(*args):
        t0 = time.perf_counter()
        try:
            return real(*args)
        finally:
            loop_s[-1] += time.perf_counter() - t0
            touchdown_steps[0] = int(
                args[-1].touchdown_steps
            )  # the walk's count so far (one SimWork)

    last = {}

    def native():
        loop_s.append(0.0)
        if real is not None:
            driver.run_segment_k = timed_segment
        try:
            t0 = time.perf_counter()
            last["native"] = simulate(cfg, "fuzzy", sizes.walk_duration)
            return time.perf_counter() - t0
        finally:
            if real is not None:
                driver.run_segment_k = real

    def on_mujoco():
        t0 = time.perf_counter()
        last["mujoco"] = simulate(cfg, "fuzzy", sizes.mujoco_duration, engine="mujoco")
        return time.perf_counter() - t0

    fns = {"native": native}
    simulate(cfg, "fuzzy", 0.05)  # warm-up: load (or compile) the kernels
    if mujoco:
        simulate(cfg, "fuzzy", 0.05, engine="mujoco")
        fns["mujoco"] = on_mujoco
    times = _interleaved(fns, sizes.repeats, self_timed=("native", "mujoco"))
    for result in last.values():
        _require_ok(result)
    r = last["native"]
    n_samples = r.t.size - 1
    wall = _median(times["native"])
    out = {
        "walk_wall_s": wall,
        "walk_rtf": sizes.walk_duration / wall,
        "walk_status": r.status,
        "walk_spread_s": _spread(times["native"]),
        "loop_s": None,
        "loop_us_per_sample": None,
        "python_side_s": None,
        "touchdowns": r.summary()["touchdowns"],
        "samples": n_samples,
        "touchdown_steps": touchdown_steps[0] if real is not None else None,
        "sample_time_s": cfg.control.sample_time,
        "substeps": cfg.simulation.substeps,
        "result": r,
    }
    if real is not None and all(x > 0 for x in loop_s):
        out.update(
            {
                "loop_s": _median(loop_s),
                "loop_us_per_sample": _median(loop_s) / n_samples * 1e6,
                "python_side_s": _median([w - lp for w, lp in zip(times["native"], loop_s)]),
            }
        )
    if mujoco:
        mw = _median(times["mujoco"])
        rtf_each = [
            sizes.walk_duration / a / (sizes.mujoco_duration / b)
            for a, b in zip(times["native"], times["mujoco"])
        ]
        out.update(
            {
                "mujoco_walk_wall_s": mw,
                "mujoco_walk_rtf": sizes.mujoco_duration / mw,
                "mujoco_walk_status": last["mujoco"].status,
                "mujoco_walk_spread_s": _spread(times["mujoco"]),
                "speedup_vs_mujoco": (sizes.walk_duration / wall) / (sizes.mujoco_duration / mw),
                "speedup_vs_mujoco_per_round": rtf_each,
            }
        )
    return out


_WALK_MEMORY = """
import json, sys, time, tracemalloc
import fuzzyquad as fq
cfg = fq.load_config("paper")
fq.simulate(cfg, "fuzzy", 0.05)
traced = sys.argv[2] == "traced"
if traced:
    tracemalloc.start()
t0 = time.perf_counter()
r = fq.simulate(cfg, "fuzzy", float(sys.argv[1]))
wall = time.perf_counter() - t0
peak = tracemalloc.get_traced_memory()[1] if traced else 0
print(json.dumps({"status": r.status, "wall_s": wall, "tracemalloc_peak_mb": peak / 2**20}))
"""


def bench_walk_memory(duration: float) -> dict:
    """Peak memory of the nominal walk in a fresh process.

    ``walk_peak_mb``: the process's peak resident set (``ru_maxrss``; the interpreter,
    numpy, numba and the loaded kernels included); ``walk_tracemalloc_peak_mb``: the peak
    of the memory Python and numpy allocate during the walk itself (``tracemalloc``,
    started after a warm-up call, in a second process: its traces would add to the first's
    resident set). Single runs.
    """

    def walk(mode):
        res = _checked(
            run_measured([sys.executable, "-c", _WALK_MEMORY, repr(float(duration)), mode]),
            "the walk",
        )
        inner = json.loads(res["stdout"].strip().splitlines()[-1])
        if inner["status"] != "ok":
            raise RuntimeError(f"bench: the walk in a fresh process ended as {inner['status']}")
        return res["peak_mb"], inner["tracemalloc_peak_mb"]

    return {"walk_peak_mb": walk("plain")[0], "walk_tracemalloc_peak_mb": walk("traced")[1]}


def bench_stability_tools(preset: str, repeats: int) -> dict:
    """Stride map, full Poincare analysis, margin search: medians of interleaved runs.

    ``stride_map_s``: one evaluation (one compiled gait cycle, median of 20 per round);
    ``poincare_s``: :func:`~fuzzyquad.stability.analyze` from the initial guess (fixed
    point, both Jacobians, the step sweep), the stride maps of each Jacobian side by side
    on the usable cores (threads), and ``poincare_one_thread_s`` the same on one thread;
    ``margin_s``: :func:`~fuzzyquad.stability.margins`
    of fuzzy-backstepping, what ``fuzzyquad margin`` runs: the mass, push and noise
    bisections side by side on threads, the mass check's stride maps on the usable cores.
    """
    from .stability import StrideMap, analyze, margins

    P = StrideMap(preset, "fuzzy")
    P1 = StrideMap(preset, "fuzzy", workers=1)
    x0 = P.initial_guess()
    analyze(P, x0, sweep=(1.0,), second_jacobian=False)  # warm-up
    info = {"poincare_threads": P.workers}

    def stride():
        t0 = time.perf_counter()
        for _ in range(20):
            P(x0)
        return (time.perf_counter() - t0) / 20

    def poincare():
        info["poincare_evaluations"] = analyze(P, x0).evaluations

    def poincare_one_thread():
        analyze(P1, x0)

    def margin():
        m = margins(preset, "fuzzy")
        info["margin_evaluations"] = {
            k: getattr(m, k).evaluations for k in ("mass", "push", "noise")
        }

    times = _interleaved(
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
        **{k: _median(t) for k, t in times.items()},
        **info,
        "stability_spread_s": {k: _spread(t) for k, t in times.items()},
    }


def _sweep_spec(cases: int, duration: float, name: str):
    from .stability.margins import PERTURBATION_TIME
    from .sweep import spec_from_dict

    # body mass +0 to +30% from t = 3 s; runs too short to meet it (warm-ups, tests) vary the noise instead
    pert = (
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
            "perturbation": pert,
        },
        source="fuzzyquad bench",
    )


def time_sweep(spec, workers=None, scheduler=None) -> float:
    """Wall seconds of ``run_sweep`` of ``spec`` into a fresh temporary folder (nothing reused)."""
    import shutil
    import tempfile

    from .sweep import run_sweep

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
    """Cases per second of sweeps of ``sizes.sweep_cases`` walks: on the usable local cores, on 1
    and 2 local processes (``run_sweep(workers=...)``: 1 runs in this process, 2 starts a
    process pool, its start included), and on a two-worker Dask ``LocalCluster`` on
    loopback, started and warmed up (two cases) before the timing. Interleaved rounds."""
    from .sweep.run import require_pyarrow

    spec = _sweep_spec(sizes.sweep_cases, sizes.sweep_duration, "bench")
    n = len(spec.cases())
    try:
        require_pyarrow()
    except InputError as exc:  # the sweeps cannot write their table: not measured, said why
        keys = (
            "sweep_cases_per_s",
            "sweep_cases_per_s_1",
            "sweep_cases_per_s_2",
            "sweep_cases_per_s_dask",
            "sweep_speedup_2_over_1",
            "sweep_dask_over_local",
        )
        notes.update({k: str(exc) for k in keys})
        return {
            "sweep_cases": n,
            "sweep_case_duration_s": sizes.sweep_duration,
            **dict.fromkeys(keys),
            "sweep_spread_s": {},
        }
    fns = {"1": lambda: time_sweep(spec, workers=1), "2": lambda: time_sweep(spec, workers=2)}
    cores = usable_cores()
    if cores != 2:
        fns["all"] = lambda: time_sweep(spec, workers=cores)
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
            time_sweep(
                _sweep_spec(2, sizes.sweep_duration, "bench-warm-up"),
                scheduler=cluster.scheduler_address,
            )
            fns["dask"] = lambda: time_sweep(spec, scheduler=cluster.scheduler_address)
        time_sweep(_sweep_spec(1, 0.05, "bench-warm-up"), workers=1)
        times = _interleaved(fns, sizes.sweep_repeats, self_timed=tuple(fns))
    finally:
        if cluster is not None:
            cluster.close()
    rate = {k: n / _median(t) for k, t in times.items()}
    out = {
        "sweep_cases": n,
        "sweep_case_duration_s": sizes.sweep_duration,
        "sweep_cases_per_s_1": rate["1"],
        "sweep_cases_per_s_2": rate["2"],
        "sweep_cases_per_s": rate.get("all", rate["2"]),
        "sweep_speedup_2_over_1": rate["2"] / rate["1"],
        "sweep_cases_per_s_dask": rate.get("dask"),
        "sweep_dask_over_local": rate["dask"] / rate["2"] if "dask" in rate else None,
        "sweep_spread_s": {k: _spread(t) for k, t in times.items()},
    }
    if cores == 2:
        notes["sweep_cases_per_s"] = (
            "the usable cores = 2 on this machine: the same runs as sweep_cases_per_s_2"
        )
    return out


def bench_reproduce(quick: bool = False) -> dict:
    """``fuzzyquad reproduce`` end to end in a fresh process, into an empty temporary
    folder (nothing cached): wall time, the largest process's peak resident set
    (``reproduce_peak_mb``) and the sampled peak of the whole process tree
    (``reproduce_tree_peak_mb``; the margin searches run in child processes)."""
    import shutil
    import tempfile

    folder = tempfile.mkdtemp(prefix="fuzzyquad-bench-reproduce-")
    try:
        cmd = [*_fuzzyquad_command(), "reproduce", "--out", str(Path(folder) / "report"), "--json"]
        res = _checked(
            run_measured(cmd + (["--quick"] if quick else []), sample_tree=True), "reproduce"
        )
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

    ``cold_start_s``: with ``NUMBA_CACHE_DIR`` pointing at a new empty folder, so every
    kernel is compiled (as after a fresh install; the command line splits that over two
    processes, :mod:`fuzzyquad.sim.compilation`); ``cold_start_one_process_s``: the same
    with ``FUZZYQUAD_COMPILE_PROCESSES=1``, in another empty folder, measured first;
    ``warm_start_s``: median of ``repeats`` later processes with the folder filled. The
    user's own cache (:func:`fuzzyquad._jit.kernel_cache_dir`) is neither read nor
    written, and the temporary folders are removed. ``startup_cache_files`` counts the
    index files numba wrote (a check that it honoured the variable). ``command`` replaces
    the command (for tests).
    """
    import shutil
    import tempfile

    from ._jit import CACHE_VARIABLE
    from .sim.compilation import PROCESSES_VARIABLE

    cmd = command or [*_fuzzyquad_command(), "simulate", "nominal", "--json"]
    folders = [tempfile.mkdtemp(prefix="fuzzyquad-bench-numba-cache-") for _ in range(2)]
    try:
        env = {**os.environ, "NUMBA_CACHE_DIR": folders[0], PROCESSES_VARIABLE: "1"}
        env.pop("NUMBA_DISABLE_JIT", None)
        env.pop(CACHE_VARIABLE, None)  # it would take precedence over NUMBA_CACHE_DIR
        one = _checked(run_measured(cmd, env=env), "the cold start in one process")
        env = {**env, "NUMBA_CACHE_DIR": folders[1]}
        env.pop(PROCESSES_VARIABLE)
        cold = _checked(run_measured(cmd, env=env), "the cold start")
        files = sum(1 for _ in Path(folders[1]).rglob("*.nbi"))
        warm = [
            _checked(run_measured(cmd, env=env), "the warm start")["wall_s"] for _ in range(repeats)
        ]
    finally:
        for folder in folders:
            shutil.rmtree(folder, ignore_errors=True)
    return {
        "cold_start_s": cold["wall_s"],
        "cold_start_one_process_s": one["wall_s"],
        "warm_start_s": _median(warm),
        "warm_start_spread_s": _spread(warm),
        "startup_cache_files": files,
        "startup_command": " ".join(Path(cmd[0]).name if i == 0 else c for i, c in enumerate(cmd)),
    }


# ---------------------------------------------------------------------------- the suite
def _targets(res: dict) -> list[dict]:
    out = []
    for key, op, threshold, what in TARGETS:
        v = res.get(key)
        met = None if v is None else (v >= threshold if op == ">=" else v < threshold)
        out.append(
            {"key": key, "value": v, "target": f"{op} {threshold:g}", "met": met, "what": what}
        )
    return out


def _breakdown(res: dict) -> dict | None:
    """Where a control sample's microseconds go, from the component microbenchmarks.

    Per sample: one controller step; per substep three dynamics evaluations and one
    with the angles' part known (the Runge-Kutta-Nystrom stages); per touchdown (spread
    over the samples) the steps that locate it (``touchdown_steps`` of the walk, counted by
    the loop; figures measured before the count take the bisection's 34 of then), the step
    to the touchdown and the rest of the substep, and one impact map; the rest (gait planner and inverse
    kinematics, base reconstruction, projection onto the contacts, verdicts, recording) is
    the measured loop time minus these.
    """
    need = (
        "loop_us_per_sample",
        "controller_step_us",
        "dynamics_us",
        "dynamics_known_position_us",
        "impact_us",
    )
    if any(res.get(k) is None for k in need):
        return None
    substeps = res["substeps"]
    per_step = 3 * res["dynamics_us"] + res["dynamics_known_position_us"]
    located = res.get("touchdown_steps")
    per_td = (36 if not located else located / max(res["touchdowns"], 1) + 2) * per_step + res[
        "impact_us"
    ]
    parts = {
        "controller_step": res["controller_step_us"],
        "step_dynamics": substeps * per_step,
        "touchdowns": res["touchdowns"] * per_td / res["samples"],
    }
    parts["rest"] = res["loop_us_per_sample"] - sum(parts.values())
    total = res["loop_us_per_sample"]
    return {
        "us_per_sample": parts,
        "fraction": {k: v / total for k, v in parts.items()},
        "python_side_us_per_sample": res["python_side_s"] / res["samples"] * 1e6,
        "fuzzy_share_of_controller_step": res["fuzzy_us"] / res["controller_step_us"],
    }


def run_suite(
    quick: bool = False,
    *,
    sizes: SuiteSizes | None = None,
    preset: str = "paper",
    progress: bool = False,
) -> dict:
    """Measure every figure of the benchmark suite on this machine.

    Parameters
    ----------
    quick : bool
        Skip the stability tools, the sweeps and ``reproduce``: their keys are null, with
        a note in ``notes``.
    sizes : SuiteSizes, optional
        Repeats and sizes (default: the documented suite; 3 repeats with ``quick``).
    preset : str
        A preset name or a TOML file: the configuration of the walks, the kernels and the
        stability tools (the sweeps, ``reproduce`` and the start-up run their own,
        ``paper``).
    progress : bool
        Name each part on stderr as it starts.

    Returns
    -------
    dict
        Flat keys (:data:`REQUIRED_KEYS`, each a number or None) plus details: ``machine``
        (CPU, cores, versions), ``date``, ``command``, ``load_average`` before and after,
        ``targets`` (:data:`TARGETS`, each with ``met``), ``breakdown`` (microseconds per
        control sample by part), ``notes`` (why a key is null), ``settings``.
    """
    import datetime
    import importlib.util

    from .config import load_config
    from .sim.driver import resolve_controller

    if sizes is None:
        sizes = SuiteSizes(repeats=3) if quick else SuiteSizes()
    if not isinstance(sizes, SuiteSizes):
        raise InputError(f"sizes: expected a SuiteSizes, got {sizes!r}")

    def say(msg):
        if progress:
            print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)

    t_start = time.perf_counter()
    res: dict = {k: None for k in REQUIRED_KEYS}
    notes: dict = {}
    res.update(
        {
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "command": "fuzzyquad bench"
            + (" --quick" if quick else "")
            + (f" --config {preset}" if preset != "paper" else ""),
            "quick": quick,
            "machine": _suite_machine(),
            "load_average": {"start": list(os.getloadavg())},
            "settings": dataclasses.asdict(sizes) | {"preset": preset},
        }
    )
    cfg = load_config(preset)
    mujoco = importlib.util.find_spec("mujoco") is not None
    if not mujoco:
        for k in ("mujoco_walk_rtf", "mujoco_walk_wall_s", "speedup_vs_mujoco"):
            notes[k] = 'MuJoCo is not installed (pip install "fuzzyquad[mujoco]")'
    say(
        f"walks: {sizes.repeats} rounds of the native{' and the MuJoCo' if mujoco else ''} walk, interleaved"
    )
    walks = bench_walks(cfg, sizes, mujoco)
    result = walks.pop("result")
    res.update(walks)
    say("kernels: dynamics, impact, controller step, fuzzy bank")
    res.update(
        bench_kernels(
            result, cfg.robot, resolve_controller("fuzzy", cfg), sizes.calls, sizes.repeats
        )
    )
    if mujoco:
        say(
            "MuJoCo: mj_step and the controller step from the walk's states, between native walks (the floor "
            "of a MuJoCo-plant loop)"
        )
        res.update(bench_mujoco_floor(cfg, result, sizes.walk_duration, sizes.calls, sizes.repeats))
    else:
        for k in ("mujoco_step_us", "mujoco_floor_rtf", "speedup_vs_mujoco_floor"):
            notes[k] = 'MuJoCo is not installed (pip install "fuzzyquad[mujoco]")'
            res[k] = None
    res["breakdown"] = _breakdown(res)
    if res["loop_us_per_sample"] is None:
        notes["loop_us_per_sample"] = (
            "the compiled loop is not called as sim.driver.run_segment_k: the loop's "
            "share (and the breakdown) not measured"
        )
    say("peak memory of the walk in a fresh process")
    res.update(bench_walk_memory(sizes.walk_duration))
    if quick:
        for k in (
            "stride_map_s",
            "poincare_s",
            "poincare_one_thread_s",
            "margin_s",
            "sweep_cases_per_s",
            "sweep_cases_per_s_1",
            "sweep_cases_per_s_2",
            "sweep_cases_per_s_dask",
            "sweep_speedup_2_over_1",
            "sweep_dask_over_local",
            "reproduce_s",
            "reproduce_peak_mb",
            "reproduce_tree_peak_mb",
        ):
            notes[k] = "skipped with --quick"
    else:
        say("stability: stride map, Poincare analysis, margin search")
        res.update(bench_stability_tools(preset, sizes.stability_repeats))
        say(f"sweeps: {sizes.sweep_cases} cases on 1 and 2 local workers and on Dask")
        res.update(bench_sweeps(sizes, notes))
        say("reproduce end to end (a fresh process, an empty folder)")
        res.update(bench_reproduce(quick=sizes.reproduce_quick))
        if res["reproduce_tree_peak_mb"] is None:
            notes["reproduce_tree_peak_mb"] = "the process tree is sampled from /proc (Linux only)"
    if sizes.startup:
        say("start-up: a fresh process with an empty numba cache, then with it filled")
        res.update(bench_startup(sizes.startup_repeats))
    else:
        for key in ("cold_start_s", "cold_start_one_process_s", "warm_start_s"):
            notes[key] = "start-up not measured (SuiteSizes(startup=False))"
    res["targets"] = _targets(res)
    res["notes"] = notes
    res["load_average"]["end"] = list(os.getloadavg())
    res["suite_wall_s"] = time.perf_counter() - t_start
    return res


def _fmt(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.0f}"
    return str(v)


def format_suite(res: dict) -> str:
    """A readable table of a :func:`run_suite` result."""
    m = res["machine"]
    v = m["versions"]
    L = [
        f"fuzzyquad bench{' --quick' if res['quick'] else ''}: {res['date']}",
        f"machine: {m['cpu']}, {m['cores']} cores ({m['usable_cores']} usable), {m['platform']}",
        "versions: " + ", ".join(f"{k} {val}" for k, val in v.items() if val),
        "load average (1, 5, 15 min): start "
        + ", ".join(f"{x:.2f}" for x in res["load_average"]["start"])
        + "; end "
        + ", ".join(f"{x:.2f}" for x in res["load_average"]["end"]),
        "",
    ]
    sections = (
        (
            "kernels (per call, over states of the nominal walk)",
            (
                "dynamics_us",
                "dynamics_known_position_us",
                "dynamics_kkt_us",
                "impact_us",
                "controller_step_us",
                "fuzzy_us",
                "loop_us_per_sample",
            ),
        ),
        (
            "the nominal walk (fuzzy-backstepping)",
            (
                "walk_wall_s",
                "walk_rtf",
                "walk_peak_mb",
                "walk_tracemalloc_peak_mb",
                "mujoco_walk_wall_s",
                "mujoco_walk_rtf",
                "speedup_vs_mujoco",
                "mujoco_step_us",
                "mujoco_floor_rtf",
                "speedup_vs_mujoco_floor",
            ),
        ),
        ("stability", ("stride_map_s", "poincare_s", "poincare_one_thread_s", "margin_s")),
        (
            "sweeps",
            (
                "sweep_cases_per_s",
                "sweep_cases_per_s_1",
                "sweep_cases_per_s_2",
                "sweep_cases_per_s_dask",
                "sweep_speedup_2_over_1",
                "sweep_dask_over_local",
            ),
        ),
        ("reproduce", ("reproduce_s", "reproduce_peak_mb", "reproduce_tree_peak_mb")),
        (
            "start-up (fuzzyquad simulate nominal, fresh process)",
            ("cold_start_s", "cold_start_one_process_s", "warm_start_s"),
        ),
    )
    notes = res.get("notes", {})
    for title, keys in sections:
        L.append(title)
        for k in keys:
            note = f"  ({notes[k]})" if k in notes else ""
            L.append(f"  {k:28s} {_fmt(res.get(k)):>12s} {_unit(k):8s}{note}")
    b = res.get("breakdown")
    if b:
        L += ["", "where a control sample's microseconds go (from the kernels above)"]
        for k, us in b["us_per_sample"].items():
            L.append(f"  {k:28s} {us:12.3g} us   {b['fraction'][k]:6.1%}")
        L.append(f"  {'python side (per sample)':28s} {b['python_side_us_per_sample']:12.3g} us")
    L += ["", "targets"]
    for t in res["targets"]:
        met = {True: "met", False: "NOT met", None: "not measured"}[t["met"]]
        L.append(f"  {t['key']:28s} {_fmt(t['value']):>12s} {t['target']:>10s}   {met}")
    L.append(f"\n(the suite took {res['suite_wall_s']:.0f} s)")
    return "\n".join(L)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m fuzzyquad.bench", description="benchmarks (JSON)"
    )
    parser.add_argument(
        "which", choices=["suite", "model", "walk", "stability", "plants"], help="what to time"
    )
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--calls", type=int, default=20000, help="model: calls per run")
    parser.add_argument(
        "--repeats", type=int, default=None, help="runs (default: 7 for model, 5 for walk)"
    )
    parser.add_argument("--duration", type=float, default=20.0, help="walk: simulated seconds")
    parser.add_argument("--controller", default="fuzzy", choices=["fuzzy", "backstepping"])
    parser.add_argument(
        "--quick", action="store_true", help="suite: skip stability, sweeps, reproduce"
    )
    args = parser.parse_args(argv)
    if args.which == "suite":
        print(json.dumps(run_suite(quick=args.quick, progress=True), indent=2))
        return 0
    repeats = args.repeats or {"model": 7, "walk": 5, "stability": 3, "plants": 3}[args.which]
    if args.calls < 1 or repeats < 1 or not args.duration > 0:
        parser.error("--calls, --repeats and --duration must be positive")
    if args.which == "model":
        out = bench_model(args.preset, args.calls, repeats)
    elif args.which == "walk":
        out = bench_walk(args.preset, args.duration, repeats, args.controller)
    elif args.which == "stability":
        out = bench_stability(args.preset, repeats, args.controller)
    else:
        out = bench_plants(repeats, args.controller)
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
