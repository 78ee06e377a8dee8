"""The nominal walk timed whole: native and on MuJoCo, the loop's share, its peak memory."""

from __future__ import annotations

import json
import sys
import time
from typing import TYPE_CHECKING

from .memory import checked, run_measured
from .timing import interleaved, median, spread

if TYPE_CHECKING:
    from .suite import SuiteSizes

__all__ = ["bench_walks", "bench_walk_memory", "require_ok"]


def require_ok(result) -> None:
    """A :class:`~fuzzyquad.errors.SimulationFailed` unless the walk ended ``ok``: a walk
    that ended early would be timed as a shorter one."""
    if not result.ok:
        from ..errors import SimulationFailed

        raise SimulationFailed(
            f"bench: the {result.meta.get('engine', 'native')} walk with {result.controller} "
            f"ended as {result.status} at t = {result.t[-1]:.3f} s",
            result,
        )


class _TimedLoop:
    """``sim.driver.run_segment_k`` wrapped: the seconds spent in the compiled loop during
    each walk, and the walk's count of the steps that located its touchdowns."""

    def __init__(self, driver) -> None:
        self.driver = driver
        self.loop = getattr(driver, "run_segment_k", None)
        self.seconds: list[float] = []
        self.touchdown_steps = 0

    def __call__(self, *args):
        t0 = time.perf_counter()
        try:
            return self.loop(*args)
        finally:
            self.seconds[-1] += time.perf_counter() - t0
            # the walk's count so far: its SimWork is the loop's last argument
            self.touchdown_steps = int(args[-1].touchdown_steps)

    def walk(self, run):
        """``run()`` with the loop timed; returns what it returns."""
        self.seconds.append(0.0)
        if self.loop is None:
            return run()
        self.driver.run_segment_k = self
        try:
            return run()
        finally:
            self.driver.run_segment_k = self.loop


def bench_walks(cfg, sizes: SuiteSizes, mujoco: bool, controller: str = "fuzzy") -> dict:
    """The nominal walk, native and (``mujoco``) with MuJoCo as the plant, interleaved.

    Parameters
    ----------
    cfg : Config
        The configuration of the walks.
    sizes : SuiteSizes
        ``repeats`` rounds after a warm-up; ``walk_duration`` and ``mujoco_duration``
        simulated seconds.
    mujoco : bool
        Also time the MuJoCo-plant walk.
    controller : str
        ``"fuzzy"`` or ``"backstepping"``.

    Returns
    -------
    dict
        ``walk_wall_s`` (median of the rounds), ``walk_rtf`` (simulated over wall
        seconds), ``walk_spread_s``, ``walk_status``; the native walk split into the
        compiled loop (``loop_s``, ``loop_us_per_sample``) and the Python side
        (``python_side_s``: the result's derived arrays; these three None when the loop
        is not called as ``sim.driver.run_segment_k``); the walk's ``touchdowns``,
        ``samples``, ``touchdown_steps`` (integration steps that located them),
        ``sample_time_s`` and ``substeps``; with ``mujoco`` the same figures of the
        MuJoCo walk and ``speedup_vs_mujoco`` (the ratio of the two real-time
        factors); ``result``: the last native walk.
    """
    from ..sim import driver, simulate

    timed = _TimedLoop(driver)
    last = {}

    def native():
        def run():
            t0 = time.perf_counter()
            last["native"] = simulate(cfg, controller, sizes.walk_duration)
            return time.perf_counter() - t0

        return timed.walk(run)

    def on_mujoco():
        t0 = time.perf_counter()
        last["mujoco"] = simulate(cfg, controller, sizes.mujoco_duration, engine="mujoco")
        return time.perf_counter() - t0

    functions = {"native": native}
    simulate(cfg, controller, 0.05)  # warm-up: load (or compile) the kernels
    if mujoco:
        simulate(cfg, controller, 0.05, engine="mujoco")
        functions["mujoco"] = on_mujoco
    times = interleaved(functions, sizes.repeats, self_timed=("native", "mujoco"))
    for result in last.values():
        require_ok(result)
    native_result = last["native"]
    n_samples = native_result.t.size - 1
    wall = median(times["native"])
    out = {
        "walk_wall_s": wall,
        "walk_rtf": sizes.walk_duration / wall,
        "walk_status": native_result.status,
        "walk_spread_s": spread(times["native"]),
        "loop_s": None,
        "loop_us_per_sample": None,
        "python_side_s": None,
        "touchdowns": native_result.summary()["touchdowns"],
        "samples": n_samples,
        "touchdown_steps": timed.touchdown_steps if timed.loop is not None else None,
        "sample_time_s": cfg.control.sample_time,
        "substeps": cfg.simulation.substeps,
        "result": native_result,
    }
    if timed.loop is not None and all(seconds > 0 for seconds in timed.seconds):
        loop_s = median(timed.seconds)
        out.update(
            {
                "loop_s": loop_s,
                "loop_us_per_sample": loop_s / n_samples * 1e6,
                "python_side_s": median(
                    [walk - loop for walk, loop in zip(times["native"], timed.seconds)]
                ),
            }
        )
    if mujoco:
        mujoco_wall = median(times["mujoco"])
        speedup_each = [
            sizes.walk_duration / native_s / (sizes.mujoco_duration / mujoco_s)
            for native_s, mujoco_s in zip(times["native"], times["mujoco"])
        ]
        out.update(
            {
                "mujoco_walk_wall_s": mujoco_wall,
                "mujoco_walk_rtf": sizes.mujoco_duration / mujoco_wall,
                "mujoco_walk_status": last["mujoco"].status,
                "mujoco_walk_spread_s": spread(times["mujoco"]),
                "speedup_vs_mujoco": (sizes.walk_duration / wall)
                / (sizes.mujoco_duration / mujoco_wall),
                "speedup_vs_mujoco_per_round": speedup_each,
            }
        )
    return out


def bench_walk_memory(duration: float) -> dict:
    """Peak memory of the nominal walk in a fresh process (:mod:`fuzzyquad.bench.walk_memory`).

    Returns
    -------
    dict
        ``walk_peak_mb``: the process's peak resident set (``ru_maxrss``; the
        interpreter, numpy, numba and the loaded kernels included);
        ``walk_tracemalloc_peak_mb``: the peak of the memory Python and numpy allocate
        during the walk itself (``tracemalloc``, started after a warm-up call, in a
        second process: its traces would add to the first's resident set). Single runs.
    """

    def walk(mode):
        command = [sys.executable, "-m", "fuzzyquad.bench.walk_memory", repr(float(duration)), mode]
        res = checked(run_measured(command), "the walk")
        inner = json.loads(res["stdout"].strip().splitlines()[-1])
        if inner["status"] != "ok":
            raise RuntimeError(f"bench: the walk in a fresh process ended as {inner['status']}")
        return res["peak_mb"], inner["tracemalloc_peak_mb"]

    return {"walk_peak_mb": walk("plain")[0], "walk_tracemalloc_peak_mb": walk("traced")[1]}
