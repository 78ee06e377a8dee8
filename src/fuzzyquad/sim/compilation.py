"""The first compilation of the closed loop, split over two processes.

numba compiles a kernel the first time it is called and keeps its machine code in an
on-disk cache (:func:`fuzzyquad._jit.kernel_cache_dir`, a folder named by the kernels'
sources); later processes load it in about a second. The first compilation itself runs on one core:
35-55 s on the 2-core machine of docs/performance.md, because every level of the call
chain optimizes and emits again everything it links in.

:func:`precompile` fills the cache with the work split in two. A forked helper process
compiles the controller (``control_k`` with everything below it, and leg odometry) and
the derived quantities, while this process compiles the gait, the projection with the
impact map, the touchdown, the integration step and the sample's integration; this process then
runs two samples of the loop, which compiles ``run_segment_k`` and loads every callee
the two processes compiled from the cache. The kernels are called from Python on scratch
data of the paper preset (its start, or a standing pose in the helper): that gives them
the types every run uses, since a record's type is its fields and their shapes, which no
preset changes.

The command line calls it before the commands that run the loop. It does nothing when
the loop's kernels are already in the cache, and compiles in this process alone where
forking is not safe (not Linux, a daemonic process, other Python threads running) or the
numba internal it relies on has moved. The results are the same either way.
"""

from __future__ import annotations

import itertools
import os
import sys
import threading
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .._cores import _worker_start, usable_cores
from ..errors import InputError

__all__ = ["precompile", "loop_is_cached", "PROCESSES_VARIABLE"]

#: Environment variable with the default number of compiling processes (1 or 2).
PROCESSES_VARIABLE = "FUZZYQUAD_COMPILE_PROCESSES"
#: Where a helper's numba function ids start (see :func:`_separate_function_ids`).
_HELPER_ID_BASE = 10**12
#: The helper's share takes about as long as this process's (20 s here); past this many
#: times this process's own time, or past the minimum, the helper is stopped and this
#: process compiles what it has not cached.
_HELPER_PATIENCE = 3.0
_HELPER_MIN_WAIT_S = 120.0


def loop_is_cached() -> bool:
    """Whether numba's cache holds an index for the loop's top kernel (``run_segment_k``).

    A guess from the index file of this Python version and this source line: an index
    written by another numba version or for another CPU does not serve, and the loop is
    then compiled on first use as usual.
    """
    from .loop import run_segment_k

    try:
        folder = Path(run_segment_k.stats.cache_path)
        code = run_segment_k.py_func.__code__
        name = (
            f"{Path(code.co_filename).stem}.{run_segment_k.py_func.__qualname__}-{code.co_firstlineno}"
            f".py{sys.version_info[0]}{sys.version_info[1]}{getattr(sys, 'abiflags', '')}.nbi"
        )
        return (folder / name).is_file()
    except (AttributeError, OSError, TypeError):
        return False


class _Start:
    """Scratch data of the paper preset, with every record a run passes to the kernels.

    ``with_gait=False`` (the helper) skips the gait plan, whose kernels the main process
    compiles, and starts from a standing pose instead of the plan's initial state.
    """

    def __init__(self, with_gait: bool = True):
        from ..control.backstepping import ctrl_work
        from ..model.dynamics import dyn_work
        from ..model.layout import FIRST_ANGLE_Q, N_LEGS, N_Q
        from ..model.poses import standing_pose
        from .driver import _gait_plan, resolve_config, resolve_controller, start_records
        from .loop import sim_work

        cfg = resolve_config("paper")
        self.ctrl = resolve_controller("fuzzy", cfg)
        self.robot = self.ctrl.robot
        self.dt = cfg.control.sample_time
        self.external = np.zeros(N_Q)
        if with_gait:
            self.plan = _gait_plan(self.robot, cfg.gait)
            (
                self.limits,
                self.state,
                self.stance,
                self.events,
                self.dyn_ws,
                self.ctrl_ws,
                self.sim_ws,
            ) = start_records(cfg, self.robot, self.plan)
            q0 = self.state.q
        else:
            self.stance = np.ones(N_LEGS, dtype=np.bool_)
            self.dyn_ws, self.ctrl_ws, self.sim_ws = dyn_work(), ctrl_work(), sim_work()
            q0 = standing_pose(self.robot)
        w = self.sim_ws
        w.q_meas[:], w.qd_meas[:] = q0, 0.0
        w.theta_d[:], w.theta_d_dot[:], w.theta_d_ddot[:] = q0[FIRST_ANGLE_Q:], 0.0, 0.0
        w.voltages[:], w.planned_forces[:] = 0.0, 0.0


def _projection(s: _Start) -> None:
    from .loop import project_k

    project_k(s.robot.arrays, s.state, s.stance, s.sim_ws)


def _step(s: _Start) -> None:
    from .loop import rkn4_step_k

    rkn4_step_k(
        s.robot.arrays,
        s.state.q,
        s.state.qd,
        s.sim_ws.voltages,
        s.stance,
        s.external,
        s.dt,
        s.dyn_ws,
        s.sim_ws,
    )


def _controller(s: _Start) -> None:
    from ..control.backstepping import control_k, reconstruct_base_k
    from ..model.layout import FIRST_ANGLE_Q, N_LEGS

    w = s.sim_ws
    w.theta_meas[:], w.theta_dot_meas[:] = w.q_meas[FIRST_ANGLE_Q:], 0.0
    reconstruct_base_k(
        s.robot.arrays,
        w.theta_meas,
        w.theta_dot_meas,
        s.stance,
        np.zeros((N_LEGS, 2)),
        w.q_meas,
        w.qd_meas,
        False,
        s.ctrl_ws,
    )
    control_k(
        s.robot.arrays,
        s.ctrl.arrays,
        s.ctrl.fuzzy.arrays,
        w.q_meas,
        w.qd_meas,
        s.stance,
        w.theta_d,
        w.theta_d_dot,
        w.theta_d_ddot,
        w.voltages,
        w.k1,
        w.k2,
        w.planned_forces,
        False,
        s.ctrl_ws,
        s.dyn_ws,
    )


def _touchdown(s: _Start) -> None:
    from .loop import touchdown_k

    touchdown_k(
        s.robot.arrays, s.plan.arrays, s.limits, s.state, s.stance, s.events, 0.0, 0, s.sim_ws
    )


def _derived(s: _Start) -> None:
    from ..model.layout import N_LEGS, N_MOTORS
    from .derived import derived_quantities

    rows = 2
    q = np.repeat(s.sim_ws.q_meas[None, :], rows, axis=0)
    derived_quantities(
        [((0, rows), s.robot)],
        q,
        np.zeros_like(q),
        np.zeros((rows, N_MOTORS)),
        np.zeros((rows, N_LEGS, 2)),
        np.ones((rows, N_LEGS), dtype=np.bool_),
        np.zeros_like(q),
        np.zeros(rows),
    )


def _sample(s: _Start) -> None:
    from .loop import integrate_sample_k

    integrate_sample_k(
        s.robot.arrays,
        s.plan.arrays,
        s.limits,
        s.state,
        s.stance,
        s.events,
        s.sim_ws.voltages,
        s.external,
        0.0,
        s.dyn_ws,
        s.sim_ws,
    )


def _loop() -> None:
    from .driver import simulate

    simulate("paper", "fuzzy", duration=0.002)


def _function_ids():
    """numba's counter of function ids, or None where it is not (numba 0.68 keeps it there)."""
    try:
        from numba.core.bytecode import FunctionIdentity
    except ImportError:
        return None
    return (
        FunctionIdentity
        if isinstance(getattr(FunctionIdentity, "_unique_ids", None), itertools.count)
        else None
    )


def _separate_function_ids() -> bool:
    """Start this process's numba function ids far from the parent's; False if not possible.

    numba names a compiled function by its qualified name, a process-wide counter and its
    argument types. A forked helper inherits the counter, so without this the two
    processes could give one name to two different functions (two instances of one
    numba-internal closure with the same argument types), and the loop, which links code
    from both, would take one for the other (numba issue 10486).
    """
    identity = _function_ids()
    if identity is None:
        return False
    identity._unique_ids = itertools.count(_HELPER_ID_BASE)
    return True


def _helper() -> None:
    """The helper process: the controller's kernels and the derived quantities.

    Ctrl-C is the parent's to handle (it stops the helper); a failure is one line on
    stderr, and the parent then compiles what is missing.
    """
    _worker_start()  # Ctrl-C ignored; a killed parent cannot stop it: it ends itself
    try:
        if not _separate_function_ids():
            os._exit(3)
        s = _Start(with_gait=False)
        _controller(s)
        _derived(s)
    except BaseException as exc:
        print(
            f"fuzzyquad: the compiling helper stopped ({type(exc).__name__}: {exc}); "
            "compiling in the main process",
            file=sys.stderr,
            flush=True,
        )
        os._exit(1)


def _can_fork() -> bool:
    """Whether this process can fork the helper safely.

    Linux only (fork is the default start method there; elsewhere a forked process may
    not be able to use the system's libraries); not in a daemonic process (multiprocessing
    forbids it children); no other Python thread (it could hold a lock the child would
    wait for); and numba's function-id counter where this module moves it.
    """
    import multiprocessing

    return (
        sys.platform.startswith("linux")
        and not multiprocessing.current_process().daemon
        and threading.active_count() == 1
        and _function_ids() is not None
    )


def _processes_from_environment() -> int:
    value = os.environ.get(PROCESSES_VARIABLE, "").strip()
    if not value:
        return 2 if usable_cores() >= 2 else 1
    if value not in ("1", "2"):
        raise InputError(f"{PROCESSES_VARIABLE}: expected 1 or 2, got {value!r}")
    return int(value)


def _with_helper(out: dict) -> None:
    """The main process's share with the helper forked beside it; stops the helper on the way out."""
    import multiprocessing

    t0 = time.perf_counter()
    helper = multiprocessing.get_context("fork").Process(
        target=_helper, name="fuzzyquad-compile", daemon=True
    )
    with warnings.catch_warnings():
        # Python 3.12+ warns about forking with threads alive, which OpenBLAS starts at import; its
        # threads are idle, it re-creates them after a fork, and the helper only compiles
        warnings.simplefilter("ignore", DeprecationWarning)
        helper.start()
    try:
        s = _Start()
        for step in (_projection, _touchdown, _step, _sample):
            step(s)
        helper.join(timeout=max(_HELPER_MIN_WAIT_S, _HELPER_PATIENCE * (time.perf_counter() - t0)))
    finally:
        if helper.is_alive():
            helper.terminate()
            helper.join()
    out.update(processes=2, helper_exit=helper.exitcode)


def precompile(processes: int | None = None, *, force: bool = False, on_compile=None) -> dict:
    """Compile the closed loop's kernels into numba's cache, in two processes where possible.

    Parameters
    ----------
    processes : int, optional
        1 compiles in this process alone; 2 forks a helper for the controller. Default:
        the environment variable ``FUZZYQUAD_COMPILE_PROCESSES`` if set, else 2 where
        this process may use two cores or more.
    force : bool
        Compile (or load) even when :func:`loop_is_cached` says the cache holds the loop.
    on_compile : callable, optional
        Called without arguments before compiling starts (not when the cache holds the
        loop); the command line prints its notice with it, before the helper is forked.

    Returns
    -------
    dict
        ``compiled`` (False: the cache held the loop, or numba's JIT is disabled, and
        nothing was done), ``processes`` (how many processes compiled: 0 when nothing
        was done, 1, or 2 when a helper was forked), ``seconds`` (wall time) and, with a
        helper, ``helper_exit``: its exit code (0: it cached its share; otherwise, or
        ``None`` when it had to be stopped, this process compiled what it had not).

    Raises
    ------
    InputError
        ``processes`` (or the environment variable) is not 1 or 2.
    """
    import numba

    t0 = time.perf_counter()
    if processes is None:
        processes = _processes_from_environment()
    if isinstance(processes, bool) or processes not in (1, 2):
        raise InputError(f"processes: expected 1 or 2, got {processes!r}")
    # numba.config sets its options at run time, out of sight of a type checker
    if numba.config.DISABLE_JIT or (not force and loop_is_cached()):  # type: ignore[attr-defined]
        return {"compiled": False, "processes": 0, "seconds": time.perf_counter() - t0}
    if on_compile is not None:
        on_compile()
    out: dict[str, Any] = {"compiled": True, "processes": 1}
    if processes == 2 and _can_fork():
        _with_helper(out)
    _loop()  # the loop itself, and in one process everything
    out["seconds"] = time.perf_counter() - t0
    return out
