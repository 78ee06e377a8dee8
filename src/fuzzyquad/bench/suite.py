"""The benchmark suite: every figure and target on the machine it runs on (``fuzzyquad bench``).

:func:`run_suite` measures the compiled kernels (microseconds per call, over states of
the nominal walk), the nominal 20 s walk on the native engine and with MuJoCo as the
plant (interleaved), its peak memory in a fresh process, the stability tools, sweeps on
one and two local processes and on a two-worker Dask cluster, ``fuzzyquad reproduce``
end to end, and the start-up of a fresh ``fuzzyquad simulate nominal`` with an empty and
with a filled numba cache. Every timing is a median over repeated runs after a warm-up,
the repeats of different benchmarks interleaved so that a burst of load on a shared
machine hits all of them alike, except three that are single runs because each takes
minutes or cannot be warmed up: the cold starts (an empty cache is cold only once),
``reproduce`` end to end, and the peak memory of a walk in a fresh process. A
benchmarked walk must end ``ok`` (a run that fails early would be timed as a shorter
one): otherwise the suite raises :class:`~fuzzyquad.errors.SimulationFailed`.
"""

from __future__ import annotations

import dataclasses
import datetime
import importlib.util
import math
import os
import platform
import sys
import time
from pathlib import Path

from .._cores import usable_cores
from ..errors import InputError
from .kernels import bench_kernels, bench_mujoco_floor
from .tools import SWEEP_KEYS, bench_reproduce, bench_stability_tools, bench_startup, bench_sweeps
from .walks import bench_walk_memory, bench_walks

__all__ = [
    "SuiteSizes",
    "TARGETS",
    "REQUIRED_KEYS",
    "run_suite",
    "format_suite",
    "breakdown",
    "unit",
    "machine_info",
]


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
    memory : bool
        Measure the walk's peak memory in fresh processes (False: ``walk_peak_mb`` and
        ``walk_tracemalloc_peak_mb`` are null; for tests, which check that part alone).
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
    memory: bool = True

    def __post_init__(self):
        for name in (
            "repeats",
            "calls",
            "stability_repeats",
            "sweep_cases",
            "sweep_repeats",
            "startup_repeats",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"bench sizes: {name}: expected a positive integer, got {value!r}")
        for name in ("walk_duration", "mujoco_duration", "sweep_duration"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(
                    f"bench sizes: {name}: expected a positive number of seconds, got {value!r}"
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
    "sensing_us",
    "loop_us_per_sample",
    "stride_map_s",
    "poincare_s",
    "poincare_one_thread_s",
    "margin_s",
    *SWEEP_KEYS,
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

#: Units of the keys whose suffix does not say it (see :func:`unit`).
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
_STARTUP_KEYS = ("cold_start_s", "cold_start_one_process_s", "warm_start_s")
_MUJOCO_MISSING = 'MuJoCo is not installed (pip install "fuzzyquad[mujoco]")'


def unit(key: str) -> str:
    """The unit of a suite key: ``x`` for ratios, else from its suffix (``_us``, ``_mb``,
    ``_s``), ``""`` for a count."""
    if key in _UNITS:
        return _UNITS[key]
    for suffix, name in (("_us_per_sample", "us"), ("_us", "us"), ("_mb", "MiB"), ("_s", "s")):
        if key.endswith(suffix):
            return name
    return ""


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict:
    """The CPU, its cores (and those usable here), the platform and the releases."""
    from importlib.metadata import PackageNotFoundError, version

    from .._version import __version__

    versions: dict[str, str | None] = {
        "fuzzyquad": __version__,
        "python": sys.version.split()[0],
    }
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


def _targets(res: dict) -> list[dict]:
    out = []
    for key, comparison, threshold, what in TARGETS:
        value = res.get(key)
        met = (
            None
            if value is None
            else (value >= threshold if comparison == ">=" else value < threshold)
        )
        out.append(
            {
                "key": key,
                "value": value,
                "target": f"{comparison} {threshold:g}",
                "met": met,
                "what": what,
            }
        )
    return out


#: Steps that located a touchdown in figures measured before the loop counted them (the
#: bisection's about 34 then), plus the step to the touchdown and the rest of the substep.
_UNCOUNTED_STEPS_PER_TOUCHDOWN = 36
#: Dynamics evaluations of a step with the angles' part computed: the Runge-Kutta-Nystrom
#: method's first, second and fourth stages (the third shares the second's positions).
_FULL_STAGES = 3


def breakdown(res: dict) -> dict | None:
    """Where a control sample's microseconds go, from the component microbenchmarks.

    Per sample: one controller step; per substep three dynamics evaluations and one
    with the angles' part known (the Runge-Kutta-Nystrom stages); per touchdown (spread
    over the samples) the steps that locate it (``touchdown_steps`` of the walk, counted
    by the loop), the step to the touchdown and the rest of the substep, and one impact
    map; the rest (gait planner and inverse kinematics, base reconstruction, projection
    onto the contacts, verdicts, recording) is the measured loop time minus these, so
    the parts sum to ``loop_us_per_sample``.

    Returns
    -------
    dict or None
        ``us_per_sample`` (microseconds of each part), ``fraction`` (of the loop's),
        ``python_side_us_per_sample`` (outside the compiled loop) and
        ``fuzzy_share_of_controller_step``; None when a figure it needs was not measured.
    """
    need = (
        "loop_us_per_sample",
        "controller_step_us",
        "dynamics_us",
        "dynamics_known_position_us",
        "impact_us",
    )
    if any(res.get(key) is None for key in need):
        return None
    per_step = _FULL_STAGES * res["dynamics_us"] + res["dynamics_known_position_us"]
    located = res.get("touchdown_steps")
    steps_per_touchdown = (
        located / max(res["touchdowns"], 1) + 2 if located else _UNCOUNTED_STEPS_PER_TOUCHDOWN
    )
    per_touchdown = steps_per_touchdown * per_step + res["impact_us"]
    parts = {
        "controller_step": res["controller_step_us"],
        "step_dynamics": res["substeps"] * per_step,
        "touchdowns": res["touchdowns"] * per_touchdown / res["samples"],
    }
    total = res["loop_us_per_sample"]
    parts["rest"] = total - sum(parts.values())
    return {
        "us_per_sample": parts,
        "fraction": {name: value / total for name, value in parts.items()},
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
        control sample by part, :func:`breakdown`), ``notes`` (why a key is null),
        ``settings``.
    """
    from ..config import load_config
    from ..sim.driver import resolve_controller

    if sizes is None:
        sizes = SuiteSizes(repeats=3) if quick else SuiteSizes()
    if not isinstance(sizes, SuiteSizes):
        raise InputError(f"sizes: expected a SuiteSizes, got {sizes!r}")

    def say(message):
        if progress:
            print(f"[bench {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)

    t_start = time.perf_counter()
    res: dict = dict.fromkeys(REQUIRED_KEYS)
    notes: dict = {}
    res.update(
        {
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "command": "fuzzyquad bench"
            + (" --quick" if quick else "")
            + (f" --config {preset}" if preset != "paper" else ""),
            "quick": quick,
            "machine": machine_info(),
            "load_average": {"start": list(os.getloadavg())},
            "settings": dataclasses.asdict(sizes) | {"preset": preset},
        }
    )
    cfg = load_config(preset)
    mujoco = importlib.util.find_spec("mujoco") is not None
    if not mujoco:
        for key in ("mujoco_walk_rtf", "mujoco_walk_wall_s", "speedup_vs_mujoco"):
            notes[key] = _MUJOCO_MISSING
    say(
        f"walks: {sizes.repeats} rounds of the native"
        f"{' and the MuJoCo' if mujoco else ''} walk, interleaved"
    )
    walks = bench_walks(cfg, sizes, mujoco)
    result = walks.pop("result")
    res.update(walks)
    say("kernels: dynamics, impact, controller step, fuzzy bank")
    controller = resolve_controller("fuzzy", cfg)
    res.update(bench_kernels(result, cfg.robot, controller, sizes.calls, sizes.repeats))
    if mujoco:
        say(
            "MuJoCo: mj_step and the controller step from the walk's states, between native "
            "walks (the floor of a MuJoCo-plant loop)"
        )
        res.update(bench_mujoco_floor(cfg, result, sizes.walk_duration, sizes.calls, sizes.repeats))
    else:
        for key in ("mujoco_step_us", "mujoco_floor_rtf", "speedup_vs_mujoco_floor"):
            notes[key] = _MUJOCO_MISSING
    res["breakdown"] = breakdown(res)
    if res["loop_us_per_sample"] is None:
        notes["loop_us_per_sample"] = (
            "the compiled loop is not called as sim.driver.run_segment_k: the loop's "
            "share (and the breakdown) not measured"
        )
    if sizes.memory:
        say("peak memory of the walk in a fresh process")
        res.update(bench_walk_memory(sizes.walk_duration))
    else:
        for key in ("walk_peak_mb", "walk_tracemalloc_peak_mb"):
            notes[key] = "memory not measured (SuiteSizes(memory=False))"
    if quick:
        for key in REQUIRED_KEYS:
            if key.startswith(("stride", "poincare", "margin", "sweep", "reproduce")):
                notes[key] = "skipped with --quick"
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
        for key in _STARTUP_KEYS:
            notes[key] = "start-up not measured (SuiteSizes(startup=False))"
    res["targets"] = _targets(res)
    res["notes"] = notes
    res["load_average"]["end"] = list(os.getloadavg())
    res["suite_wall_s"] = time.perf_counter() - t_start
    return res


def _format_value(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.0f}"
    return str(value)


#: The table's sections: a title and its keys.
_SECTIONS = (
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
    ("sweeps", SWEEP_KEYS),
    ("reproduce", ("reproduce_s", "reproduce_peak_mb", "reproduce_tree_peak_mb")),
    ("start-up (fuzzyquad simulate nominal, fresh process)", _STARTUP_KEYS),
)


def format_suite(res: dict) -> str:
    """A readable table of a :func:`run_suite` result."""
    machine = res["machine"]
    versions = machine["versions"]
    lines = [
        f"fuzzyquad bench{' --quick' if res['quick'] else ''}: {res['date']}",
        f"machine: {machine['cpu']}, {machine['cores']} cores "
        f"({machine['usable_cores']} usable), {machine['platform']}",
        "versions: " + ", ".join(f"{name} {v}" for name, v in versions.items() if v),
        "load average (1, 5, 15 min): start "
        + ", ".join(f"{x:.2f}" for x in res["load_average"]["start"])
        + "; end "
        + ", ".join(f"{x:.2f}" for x in res["load_average"]["end"]),
        "",
    ]
    notes = res.get("notes", {})
    for title, keys in _SECTIONS:
        lines.append(title)
        for key in keys:
            note = f"  ({notes[key]})" if key in notes else ""
            lines.append(f"  {key:28s} {_format_value(res.get(key)):>12s} {unit(key):8s}{note}")
    parts = res.get("breakdown")
    if parts:
        lines += ["", "where a control sample's microseconds go (from the kernels above)"]
        for name, us in parts["us_per_sample"].items():
            lines.append(f"  {name:28s} {us:12.3g} us   {parts['fraction'][name]:6.1%}")
        python_side = parts["python_side_us_per_sample"]
        lines.append(f"  {'python side (per sample)':28s} {python_side:12.3g} us")
    lines += ["", "targets"]
    for target in res["targets"]:
        met = {True: "met", False: "NOT met", None: "not measured"}[target["met"]]
        lines.append(
            f"  {target['key']:28s} {_format_value(target['value']):>12s} "
            f"{target['target']:>10s}   {met}"
        )
    lines.append(f"\n(the suite took {res['suite_wall_s']:.0f} s)")
    return "\n".join(lines)
