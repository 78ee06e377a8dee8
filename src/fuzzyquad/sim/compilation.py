"""The first compilation of the closed loop, split over two processes.

numba compiles a kernel the first time it is called and keeps its machine code in an
on-disk cache (``__pycache__`` beside the sources, or ``NUMBA_CACHE_DIR``); later
processes load it in about a second. The first compilation itself runs on one core:
35-55 s on the 2-core machine of docs/performance.md, because every level of the call
chain optimizes and emits again everything it links in (docs/profile-notes.md).

:func:`precompile` fills the cache with the work split in two. A forked helper process
compiles the RK4 step and the controller (``rk4_step_k``, then ``control_k``, each with
everything below it) while this process compiles the gait, the projection with the
impact map, the touchdown and the derived quantities; this process then compiles the
sample's integration and the loop itself, whose callees it loads from the cache. The
kernels are called on the paper preset's nominal start, which gives them the types every
run uses: a record's type is its fields and their shapes, which no preset changes.

The command line calls it before the commands that run the loop. It does nothing when
the loop's kernels are already in the cache, and compiles in this process alone where
forking is not safe (not Linux, or other threads running) or numba's internals it relies
on have moved; the cache it leaves is the same either way, and so are the results.
"""

from __future__ import annotations

import itertools
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["precompile", "loop_is_cached", "PROCESSES_VARIABLE"]

#: Environment variable with the default number of compiling processes (1 or 2).
PROCESSES_VARIABLE = "FUZZYQUAD_COMPILE_PROCESSES"

#: Where a helper's numba function ids start (see :func:`_separate_function_ids`).
_HELPER_ID_BASE = 10**12
#: How long the main process waits for a helper's step before it compiles that step itself, s.
_HELPER_TIMEOUT = 900.0


def loop_is_cached() -> bool:
    """Whether numba's cache holds an index for the loop's top kernel (``run_segment_k``).

    A guess from the index file's presence: an index written by another numba version or
    for another CPU does not serve, and the loop is then compiled on first use as usual.
    """
    from .loop import run_segment_k

    try:
        folder = Path(run_segment_k.stats.cache_path)
        stem = Path(run_segment_k.py_func.__code__.co_filename).stem
        return any(folder.glob(f"{stem}.{run_segment_k.py_func.__qualname__}-*.nbi"))
    except (AttributeError, OSError, TypeError):
        return False


class _Start:
    """The nominal start of the paper preset, with every scratch a run passes to the kernels.

    ``plan=False`` (the helper's controller) skips the gait plan, whose kernels this
    process compiles, and starts from a standing pose instead.
    """

    def __init__(self, plan: bool = True):
        from ..control.backstepping import ctrl_work
        from ..model.dynamics import dyn_work
        from ..model.layout import N_Q
        from ..model.poses import standing_pose
        from .driver import _gait_plan, limits_record, resolve_config, resolve_controller
        from .loop import events_buffer, run_state, sim_work

        cfg = resolve_config("paper")
        self.ctrl = resolve_controller("fuzzy", cfg)
        self.robot = self.ctrl.robot
        self.dt = cfg.control.sample_time
        self.stance = np.ones(4, dtype=np.bool_)
        self.external = np.zeros(N_Q)
        self.dyn_ws, self.ctrl_ws, self.sim_ws = dyn_work(), ctrl_work(), sim_work()
        if plan:
            self.plan = _gait_plan(self.robot, cfg.gait)  # compiles the gait's kernels
            self.limits = limits_record(cfg, self.robot, self.plan)
            q0, footholds = self.plan.initial_state()
            self.state = run_state(q0, footholds, self.plan.initial_plan_state(q0, footholds), self.limits.n_window)
            self.events = events_buffer()
        else:
            q0 = standing_pose(self.robot)
        w = self.sim_ws
        w.q_meas[:], w.qd_meas[:] = q0, 0.0
        w.theta_d[:], w.theta_d_dot[:], w.theta_d_ddot[:] = q0[2:], 0.0, 0.0
        w.voltages[:], w.planned_forces[:] = 0.0, 0.0


def _projection(s: _Start) -> None:
    from .loop import project_k

    project_k(s.robot.arrays, s.state, s.stance, s.sim_ws)


def _rk4(s: _Start) -> None:
    from .loop import rk4_step_k

    rk4_step_k(s.robot.arrays, s.state.q, s.state.qd, s.sim_ws.voltages, s.stance, s.external, s.dt, s.dyn_ws,
               s.sim_ws)


def _controller(s: _Start) -> None:
    from ..control.backstepping import control_k, reconstruct_base_k

    w = s.sim_ws
    w.theta_meas[:], w.theta_dot_meas[:] = w.q_meas[2:], 0.0
    reconstruct_base_k(s.robot.arrays, w.theta_meas, w.theta_dot_meas, s.stance, np.zeros((4, 2)), w.q_meas, w.qd_meas,
                       s.ctrl_ws)
    control_k(s.robot.arrays, s.ctrl.arrays, s.ctrl.fuzzy.arrays, w.q_meas, w.qd_meas, s.stance, w.theta_d,
              w.theta_d_dot, w.theta_d_ddot, w.voltages, w.k1, w.k2, w.planned_forces, False, s.ctrl_ws)


def _touchdown(s: _Start) -> None:
    from .loop import touchdown_k

    touchdown_k(s.robot.arrays, s.plan.arrays, s.limits, s.state, s.stance, s.events, 0.0, 0, s.sim_ws)


def _derived(s: _Start) -> None:
    from .derived import derived_quantities

    rows = 2
    q = np.repeat(s.sim_ws.q_meas[None, :], rows, axis=0)
    derived_quantities([((0, rows), s.robot)], q, np.zeros_like(q), np.zeros((rows, 8)), np.zeros((rows, 4, 2)),
                       np.ones((rows, 4), dtype=np.bool_), np.zeros_like(q), np.zeros(rows))


def _sample(s: _Start) -> None:
    from .loop import integrate_sample_k

    integrate_sample_k(s.robot.arrays, s.plan.arrays, s.limits, s.state, s.stance, s.events, s.sim_ws.voltages,
                       s.external, 0.0, s.dyn_ws, s.sim_ws)


def _loop() -> None:
    from .driver import simulate

    simulate("paper", "fuzzy", duration=0.002)


def _separate_function_ids() -> bool:
    """Start this process's numba function ids far from the parent's; False if not possible.

    numba names a compiled function by its qualified name, a process-wide counter and its
    argument types. A forked helper inherits the counter, so without this the two
    processes could give one name to two different functions (two instances of one
    numba-internal closure), and the loop, which links code from both, would take one
    for the other (numba issue 10486).
    """
    try:
        from numba.core.bytecode import FunctionIdentity
    except ImportError:
        return False
    if not isinstance(getattr(FunctionIdentity, "_unique_ids", None), itertools.count):
        return False
    FunctionIdentity._unique_ids = itertools.count(_HELPER_ID_BASE)
    return True


def _helper() -> None:
    """The helper process: the controller's kernels."""
    if not _separate_function_ids():
        os._exit(3)
    s = _Start(plan=False)
    _controller(s)
    _derived(s)


def _can_fork() -> bool:
    from numba.core.bytecode import FunctionIdentity

    return (sys.platform.startswith("linux") and threading.active_count() == 1
            and isinstance(getattr(FunctionIdentity, "_unique_ids", None), itertools.count))


def _processes_from_environment() -> int:
    value = os.environ.get(PROCESSES_VARIABLE, "").strip()
    if not value:
        return 2 if (os.cpu_count() or 1) >= 2 else 1
    if value not in ("1", "2"):
        raise InputError(f"{PROCESSES_VARIABLE}: expected 1 or 2, got {value!r}")
    return int(value)


def precompile(processes: int | None = None, *, force: bool = False, on_compile=None) -> dict:
    """Compile the closed loop's kernels into numba's cache, in two processes where possible.

    Parameters
    ----------
    processes : int, optional
        1 compiles in this process alone; 2 forks a helper for the controller. Default:
        the environment variable ``FUZZYQUAD_COMPILE_PROCESSES`` if set, else 2 where
        there are two cores or more.
    force : bool
        Compile (or load) even when :func:`loop_is_cached` says the cache holds the loop.
    on_compile : callable, optional
        Called without arguments before compiling starts (not when the cache holds the
        loop); the command line prints its notice with it, before the helper is forked.

    Returns
    -------
    dict
        ``compiled`` (False: the cache held the loop and nothing was done), ``processes``
        (the processes that compiled), ``seconds`` (wall time) and, with a helper,
        ``helper_exit`` (its exit code; when it is not 0, this process compiled what the
        helper had not cached).
    """
    t0 = time.perf_counter()
    if processes is None:
        processes = _processes_from_environment()
    if isinstance(processes, bool) or processes not in (1, 2):
        raise InputError(f"processes: expected 1 or 2, got {processes!r}")
    if not force and loop_is_cached():
        return {"compiled": False, "processes": 0, "seconds": time.perf_counter() - t0}
    if on_compile is not None:
        on_compile()
    out = {"compiled": True, "processes": 1}
    if processes == 2 and _can_fork():
        import multiprocessing

        helper = multiprocessing.get_context("fork").Process(target=_helper, name="fuzzyquad-precompile", daemon=True)
        helper.start()
        s = _Start()
        for step in (_projection, _touchdown, _rk4, _sample):
            step(s)
        helper.join(timeout=_HELPER_TIMEOUT)
        out.update(processes=2, helper_exit=helper.exitcode)
    _loop()  # the rest; all of it with one process
    out["seconds"] = time.perf_counter() - t0
    return out
