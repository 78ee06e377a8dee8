"""Benchmarks that print JSON: medians of repeated runs, never timed tests.

Usage::

    python -m fuzzyquad.bench model [--repeats 7] [--calls 20000]
    python -m fuzzyquad.bench walk [--repeats 5] [--duration 20] [--controller fuzzy]

``model`` times the compiled constrained forward dynamics (M, h, J, Jdot qdot, motor
forces and the KKT solve) and the impact map, called from jitted code over a set of
states (the cost inside a compiled simulation loop), and the same through the Python
API (validation and dispatch included).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time

import numba as nb
import numpy as np

__all__ = ["bench_model", "bench_walk", "main"]


@nb.njit(cache=True, error_model="numpy")
def _loop_fd(A, Q, QD, V, mask, qext, fh, qdd, forces):
    acc = 0.0
    for k in range(Q.shape[0]):
        forward_dynamics_k(A, Q[k], QD[k], V[k], mask, qext, fh, 20.0, 100.0, qdd, forces)
        acc += qdd[0]
    return acc


@nb.njit(cache=True, error_model="numpy")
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
    out = {"benchmark": "model", "preset": preset, "calls_per_run": calls, "repeats": repeats,
           "unit": "microseconds per evaluation", "results": {}}
    res = out["results"]
    for stance in ("ABCD", "BCD", ""):
        mask = model.stance_mask(stance)
        med, lo, hi = _median_us(lambda: _loop_fd(A, Q, QD, V, mask, qext, fh, qdd, forces), calls, repeats)
        res[f"forward_dynamics_jit[{stance or 'none'}]"] = {"median": med, "min": lo, "max": hi}
    for stance in ("ABCD", "ABD"):
        mask = model.stance_mask(stance)
        med, lo, hi = _median_us(lambda: _loop_impact(A, Q, QD, mask, qdp, imp), calls, repeats)
        res[f"impact_jit[{stance}]"] = {"median": med, "min": lo, "max": hi}
    n_py = max(calls // 10, 100)

    def py_fd():
        for k in range(n_py):
            model.forward_dynamics(robot, Q[k], QD[k], V[k], "ABCD")

    med, lo, hi = _median_us(py_fd, n_py, repeats)
    res["forward_dynamics_python_api[ABCD]"] = {"median": med, "min": lo, "max": hi}
    out["machine"] = {"python": sys.version.split()[0], "numba": nb.__version__, "numpy": np.__version__,
                      "platform": platform.platform(), "processor": platform.machine()}
    return out


def bench_walk(preset: str = "paper", duration: float = 20.0, repeats: int = 5, controller: str = "fuzzy") -> dict:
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
        "benchmark": "walk", "preset": preset, "controller": controller, "simulated_s": duration,
        "repeats": repeats, "status": status, "wall_s": {"median": med, "min": min(walls), "max": max(walls)},
        "real_time_factor": {"median": duration / med, "min": duration / max(walls), "max": duration / min(walls)},
        "microseconds_per_control_sample": med / (duration / cfg.control.sample_time) * 1e6,
        "first_call_s": first,
        "machine": {"python": sys.version.split()[0], "numba": nb.__version__, "numpy": np.__version__,
                    "platform": platform.platform(), "processor": platform.machine()},
    }


def _machine() -> dict:
    import os

    return {"python": sys.version.split()[0], "numba": nb.__version__, "numpy": np.__version__,
            "platform": platform.platform(), "processor": platform.machine(), "cores": os.cpu_count()}


def bench_stability(preset: str = "paper", repeats: int = 3, controller: str = "fuzzy") -> dict:
    """Wall times of the stability tools, medians over ``repeats`` runs after a warm-up.

    ``stride_map_s``: one evaluation of the stride map (one compiled gait cycle);
    ``poincare_s``: a full analysis (fixed point from the initial guess, the central and
    regression Jacobians, the step sweep over five steps); ``margins_s``: the three margin
    searches of one controller (bisection to the default tolerances, in parallel
    processes on the local cores, process start included).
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
        "benchmark": "stability", "preset": preset, "controller": controller, "repeats": repeats,
        "stride_map_s": statistics.median(stride), "poincare_s": statistics.median(poincare),
        "poincare_evaluations": evaluations, "margins_s": statistics.median(margin),
        "margin_evaluations": {k: getattr(m, k).evaluations for k in ("mass", "push", "noise")},
        "spectral_radius": an.spectral_radius, "machine": _machine(),
    }


def bench_plants(repeats: int = 3, controller: str = "fuzzy") -> dict:
    """Real-time factors of the nominal 20 s walk on three plants, interleaved in one run:
    the native engine on `paper` (the reference), the native engine on `rated` (voltage
    limits in the QP and the plant), and MuJoCo as the plant on `paper`."""
    from .sim import simulate

    cases = {"native_paper": ("paper", "native"), "native_rated": ("rated", "native"),
             "mujoco_paper": ("paper", "mujoco")}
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
    out["native_over_mujoco"] = out["native_paper"]["real_time_factor"] / out["mujoco_paper"]["real_time_factor"]
    out["machine"] = _machine()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fuzzyquad.bench", description="benchmarks (JSON)")
    parser.add_argument("which", choices=["model", "walk", "stability", "plants"], help="what to time")
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--calls", type=int, default=20000, help="model: calls per run")
    parser.add_argument("--repeats", type=int, default=None, help="runs (default: 7 for model, 5 for walk)")
    parser.add_argument("--duration", type=float, default=20.0, help="walk: simulated seconds")
    parser.add_argument("--controller", default="fuzzy", choices=["fuzzy", "backstepping"])
    args = parser.parse_args(argv)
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
