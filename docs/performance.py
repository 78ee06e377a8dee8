"""Regenerate docs/performance.md, its figure and docs/performance.json (python docs/performance.py).

Runs the benchmark suite (``fuzzyquad bench``, :func:`fuzzyquad.bench.run_suite`) and three
scaling measurements (the cost of a walk against its duration and against the number of
integration steps per control sample, the cost of a sweep against its number of cases), then
writes the page from what it measured. Every number on the page comes from this run;
nothing is compared with a committed value (timings differ from run to run), so no test
checks that the page is current.

``--render-only`` rewrites the page and the figure from docs/performance.json without
measuring again (after editing the text of this script).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
DURATIONS = (1.0, 2.0, 5.0, 10.0, 20.0, 40.0)
SUBSTEPS = (1, 2, 4, 8)
CASES = (5, 10, 20, 50, 100)


def _say(msg):
    print(f"[performance {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def scaling(repeats: int = 3, sweep_repeats: int = 2) -> dict:
    """Wall seconds (medians of interleaved runs) of the nominal walk against its duration
    and against ``simulation.substeps`` (a 20 s walk), and of a sweep of 20 s walks on two
    local processes against its number of cases."""
    import fuzzyquad as fq
    from fuzzyquad.bench import sweep_spec, time_sweep

    cfg = fq.load_config("paper")
    configs = {s: fq.load_config("paper", overrides={"simulation.substeps": s}) for s in SUBSTEPS}
    for c in configs.values():
        fq.simulate(c, "fuzzy", 0.05)  # warm-up
    _say(f"walk duration {DURATIONS} s and substeps {SUBSTEPS}, {repeats} interleaved rounds")
    walls = {("duration", d): [] for d in DURATIONS} | {("substeps", s): [] for s in SUBSTEPS}
    status = {}
    for _ in range(repeats):
        for kind, x in walls:
            c, d = (cfg, x) if kind == "duration" else (configs[x], 20.0)
            t0 = time.perf_counter()
            r = fq.simulate(c, "fuzzy", d)
            walls[kind, x].append(time.perf_counter() - t0)
            status[kind, x] = r.status
    _say(f"sweeps of {CASES} cases on 2 local processes, {sweep_repeats} interleaved rounds")
    specs = {n: sweep_spec(n, 20.0, f"scaling-{n}") for n in CASES}
    time_sweep(sweep_spec(1, 0.05, "warm-up"), workers=1)
    sweeps = {n: [] for n in CASES}
    for _ in range(sweep_repeats):
        for n in CASES:
            sweeps[n].append(time_sweep(specs[n], workers=2))
    med = statistics.median
    return {
        "repeats": repeats,
        "sweep_repeats": sweep_repeats,
        "duration": [
            {"x": d, "wall_s": med(walls["duration", d]), "status": status["duration", d]}
            for d in DURATIONS
        ],
        "substeps": [
            {"x": s, "wall_s": med(walls["substeps", s]), "status": status["substeps", s]}
            for s in SUBSTEPS
        ],
        "cases": [{"x": n, "wall_s": med(sweeps[n])} for n in CASES],
    }


def _slope(rows, start=0):
    """Least-squares slope of log(wall) against log(x) over ``rows[start:]``."""
    x = np.log([r["x"] for r in rows[start:]])
    y = np.log([r["wall_s"] for r in rows[start:]])
    return float(np.polyfit(x, y, 1)[0])


def figure(sc: dict, path: Path) -> None:
    from fuzzyquad.report.figures import _plt

    plt = _plt()
    from matplotlib.ticker import NullFormatter

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    panels = (
        ("duration", "simulated duration of the walk (s)", "nominal walk, fuzzy, 1 substep"),
        ("substeps", "integration steps per 1 ms sample", "20 s nominal walk"),
        ("cases", "sweep cases (20 s walks)", "sweep on 2 local processes"),
    )
    for ax, (key, xlabel, title) in zip(axes, panels):
        rows = sc[key]
        x = np.array([r["x"] for r in rows], dtype=float)
        y = np.array([r["wall_s"] for r in rows])
        ax.loglog(x, y, "o-", label="measured (median)")
        ax.loglog(x, y[-1] * x / x[-1], "--", color="grey", label="slope 1 (proportional)")
        ax.set_xticks(x)
        ax.set_xticklabels([f"{v:g}" for v in x])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(xlabel)
        ax.set_ylabel("wall time (s)")
        ax.set_title(
            f"{title}\nlog-log slope {_slope(rows, 1 if key != 'substeps' else 0):.2f}", fontsize=10
        )
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _f(v, digits=3):
    if v is None:
        return "not measured"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    return f"{v:.{digits}g}"


def profile(r: dict, b: dict | None) -> list[str]:
    """The section on where a control sample's microseconds go (from the suite's breakdown)."""
    if b is None:
        return [
            "## Where the microseconds of a control sample go",
            "",
            f"Not measured: {r['notes'].get('loop_us_per_sample', 'the loop time is missing')}.",
            "",
        ]
    L = []
    us = b["us_per_sample"]
    L += [
        "## Where the microseconds of a control sample go",
        "",
        "From the kernels above, for the nominal 20 s walk (1 kHz control, "
        f"{r['substeps']} Runge-Kutta-Nystrom step per sample, {r['touchdowns']} touchdowns in "
        f"{r['samples']} samples, {r.get('touchdown_steps', 'uncounted')} steps to locate the touchdowns); "
        "the rest is the measured loop time minus the parts.",
        "",
        "| part | µs per sample | share of the loop |",
        "| --- | --- | --- |",
    ]
    names = {
        "controller_step": "controller step (fuzzy bank, backstepping, inverse dynamics, QP)",
        "step_dynamics": f"the step's stages: {3 * r['substeps']} constrained dynamics evaluations and "
        f"{r['substeps']} with the angles' part known",
        "touchdowns": "touchdowns: locating each inside its step (Illinois method) and the impact map",
        "rest": "the rest: planner and inverse kinematics, base reconstruction, projection onto the "
        "contacts, verdicts, recording",
    }
    for k, val in us.items():
        L.append(f"| {names[k]} | {val:.2f} | {b['fraction'][k]:.0%} |")
    if us["rest"] < 0:
        # the kernels and the walks are timed in different rounds: a slow phase of the
        # machine during one of them shows here, and the split is then not a split
        L += [
            "| **the parts add up to more than the loop**: the kernels were timed in a slower phase "
            "of the machine than the walks (their rounds are not the same ones); rerun for a split | | |"
        ]
    L += [
        f"| **compiled loop** | **{r['loop_us_per_sample']:.2f}** | 100% |",
        f"| after the loop, in Python: the result's derived arrays (not part of the loop) | "
        f"{b['python_side_us_per_sample']:.2f} | |",
        "",
        f"A real-time factor of 250 leaves {1e6 * r['sample_time_s'] / 250:.0f} µs for each "
        f"{r['sample_time_s'] * 1e3:g} ms sample, the compiled loop and the Python side together; they take "
        f"{r['loop_us_per_sample']:.2f} + {b['python_side_us_per_sample']:.2f} µs here. "
        f"The fuzzy bank is {b['fuzzy_share_of_controller_step']:.0%} of the controller step. The split is an "
        "estimate: the kernels are timed here over states spread over the walk, while the loop calls them on "
        "consecutive states (the caches and the QP's active sets may differ), two of the four stages "
        "turn the first stage's link directions instead of computing them (about a fifth of an "
        "evaluation), and the first stage of each sample takes the mass matrix, bias "
        "forces and constraint basis the controller computed (the nominal walk: one model, no noise; about a "
        "third of an evaluation), so the stages' line overstates them; the rest, a difference, takes up any "
        "such discrepancy.",
        "",
    ]
    return L


def render(data: dict) -> str:
    r, sc = data["suite"], data["scaling"]
    m = r["machine"]
    v = m["versions"]
    la = r["load_average"]
    b = r["breakdown"]
    ws, ms = (
        r["walk_spread_s"],
        r.get("mujoco_walk_spread_s") or {"n": 0, "min": 0, "max": 0, "median": 1},
    )
    L = [
        "# Performance",
        "",
        "Regenerate this page, its figure and the raw figures (`docs/performance.json`) with one command:",
        "",
        "```bash",
        "python docs/performance.py",
        "```",
        "",
        f"(about {data['wall_s'] / 60:.0f} minutes here: the full benchmark suite, `fuzzyquad bench --json`, "
        "then the scaling measurements). Every figure of this machine below was measured by that run. "
        "`fuzzyquad bench` alone prints the same suite as a table (`--json` for scripts, `--quick` skips the "
        "stability tools, the sweeps and `reproduce`); a part of it runs alone, printing JSON, with "
        "`python -m fuzzyquad.bench walk|kernels|stability`.",
        "",
        f"Measured {r['date']} on {m['cpu']}, {m['cores']} cores ({m['usable_cores']} usable), "
        f"{m['platform']}; Python {v['python']}, numpy {v['numpy']}, numba {v['numba']} (llvmlite "
        f"{v['llvmlite']}), MuJoCo {v['mujoco']}, Dask {v['dask']}, fuzzyquad {v['fuzzyquad']}.",
        "",
        (
            "**The machine was shared**: other work ran on its two cores when the measurement started (load "
            "average "
            if la["start"][0] > 1.2
            else "The load average shows no other work during the measurement (load average "
        )
        + f"{la['start'][0]:.1f} at the start of the suite, {la['end'][0]:.1f} at its end, raised by its own "
        f"sweeps on two processes; {m['cores']:.1f} would mean every core busy). The machine is a virtual one: its "
        f"speed varies from minute to minute with what else its host runs. Every timing is a median of repeated "
        f"runs after a warm-up, the runs of different benchmarks interleaved so that a burst of load hits all "
        f"of them alike, except three single runs: the cold starts (a cache is empty only once), `reproduce` "
        f"end to end and the walk's peak memory in a fresh process. The spreads (min, max) are "
        f"in `docs/performance.json`. Single runs varied: the {ws['n']} native walks took {ws['min']:.3f} to "
        f"{ws['max']:.3f} s ({(ws['max'] - ws['min']) / ws['median']:.0%} of their median), the MuJoCo ones "
        f"{ms['min']:.2f} to {ms['max']:.2f} s ({(ms['max'] - ms['min']) / ms['median']:.0%}).",
        "",
    ]
    if la["start"][0] >= m["cores"] or la["end"][0] >= m["cores"]:
        L += [
            f"With a load average above the {m['cores']} cores, a second worker process cannot have a core "
            "of its own for the whole sweep: the two-worker figures (and the ratio of two workers over one) "
            "understate what an idle machine gives. Rerun on an idle machine for the targets that compare "
            "worker counts.",
            "",
        ]
    # ---------------------------------------------------------------- targets
    L += ["## Targets", "", "| figure | measured | target | met |", "| --- | --- | --- | --- |"]
    for t in r["targets"]:
        met = {True: "yes", False: "**no**", None: "not measured"}[t["met"]]
        L.append(f"| {t['what']} (`{t['key']}`) | {_f(t['value'])} | {t['target']} | {met} |")
    L.append("")
    # ---------------------------------------------------------------- figures
    rows = [
        (
            "constrained forward dynamics, reduced coordinates (what the step's stages call)",
            "dynamics_us",
            "µs",
        ),
        (
            "  the same at the angles of the evaluation before (the step's third stage)",
            "dynamics_known_position_us",
            "µs",
        ),
        ("constrained forward dynamics, full KKT system", "dynamics_kkt_us", "µs"),
        ("plastic impact map, four feet", "impact_us", "µs"),
        (
            "controller step: fuzzy bank, backstepping, inverse dynamics, internal-force QP",
            "controller_step_us",
            "µs",
        ),
        ("fuzzy bank (18 systems)", "fuzzy_us", "µs"),
        ("compiled loop, per 1 ms control sample (20 s walk)", "loop_us_per_sample", "µs"),
        ("nominal 20 s walk, fuzzy-backstepping: wall time", "walk_wall_s", "s"),
        ("  real-time factor", "walk_rtf", ""),
        ("  peak resident memory of a fresh process running it", "walk_peak_mb", "MiB"),
        (
            "  peak memory allocated during the walk (tracemalloc)",
            "walk_tracemalloc_peak_mb",
            "MiB",
        ),
        (
            "the same walk, MuJoCo as the plant (controller every 1 ms): wall time",
            "mujoco_walk_wall_s",
            "s",
        ),
        ("  real-time factor", "mujoco_walk_rtf", ""),
        ("  native over MuJoCo (same run)", "speedup_vs_mujoco", ""),
        (
            "`mj_step` alone, 1 ms, from the walk's states, ctrl and state written from Python",
            "mujoco_step_us",
            "µs",
        ),
        (
            "  the floor of a MuJoCo-plant loop: 1 ms / (`mj_step` + controller step)",
            "mujoco_floor_rtf",
            "",
        ),
        (
            "  native walk over that floor (median of the rounds' ratios)",
            "speedup_vs_mujoco_floor",
            "",
        ),
        ("  the native walk's real-time factor in those rounds", "floor_walk_rtf", ""),
        ("one stride-map evaluation (a gait cycle)", "stride_map_s", "s"),
        (
            f"full Poincare analysis, stride maps on {r.get('poincare_threads')} threads",
            "poincare_s",
            "s",
        ),
        ("  the same on one thread", "poincare_one_thread_s", "s"),
        (
            "margin search (mass, push, noise of fuzzy-backstepping, side by side on threads)",
            "margin_s",
            "s",
        ),
        (
            f"sweep of {r.get('sweep_cases')} 20 s walks, the usable local cores",
            "sweep_cases_per_s",
            "cases/s",
        ),
        ("  on 1 local process", "sweep_cases_per_s_1", "cases/s"),
        ("  on 2 local processes", "sweep_cases_per_s_2", "cases/s"),
        ("  on a 2-worker Dask LocalCluster (loopback)", "sweep_cases_per_s_dask", "cases/s"),
        ("  2 processes over 1", "sweep_speedup_2_over_1", ""),
        ("  Dask over 2 local processes", "sweep_dask_over_local", ""),
        ("`fuzzyquad reproduce` end to end (empty folder)", "reproduce_s", "s"),
        ("  peak resident memory, largest process", "reproduce_peak_mb", "MiB"),
        (
            "  peak resident memory, whole process tree (sampled every 0.2 s)",
            "reproduce_tree_peak_mb",
            "MiB",
        ),
        ("cold start: first `fuzzyquad simulate nominal`, empty numba cache", "cold_start_s", "s"),
        (
            "  the same compiled in one process (`FUZZYQUAD_COMPILE_PROCESSES=1`)",
            "cold_start_one_process_s",
            "s",
        ),
        ("warm start: a later one, cache filled", "warm_start_s", "s"),
    ]
    L += ["## Figures", "", "| what | key | value | unit |", "| --- | --- | --- | --- |"]
    for what, key, unit in rows:
        L.append(f"| {what} | `{key}` | {_f(r.get(key))} | {unit} |")
    L += [
        "",
        "How each is measured:",
        "",
        f"- Kernels: called from compiled code over {r['settings']['calls']} states of the nominal walk "
        f"(evenly spread over its 20 s; {r['four_feet_fraction']:.0%} with four feet down, the rest with "
        f"three), median of {r['settings']['repeats']} interleaved runs. The controller step is "
        "`control_k` as the loop calls it; the dynamics are `reduced_dynamics_k` with the contact forces "
        "(each stage of the step) and `forward_dynamics_k` (the KKT system, the public `model.forward_dynamics`).",
        f"- Walks: `fuzzyquad.simulate` (the whole call: the compiled loop and the result's derived arrays), "
        f"{r['settings']['repeats']} rounds, each a native and a MuJoCo walk, after a warm-up; the speed-up "
        "is the ratio of the two medians. Peak memory: a fresh `python -c` process that runs the walk; "
        "`walk_peak_mb` is its `ru_maxrss` (the interpreter, numpy, numba and the loaded kernels "
        "included), as reported to a small launcher process that starts it (Linux counts in a child's "
        "`ru_maxrss` the resident set of its parent before the `exec`, and the benchmark's own process is "
        "large), `walk_tracemalloc_peak_mb` the peak that `tracemalloc` sees during the walk itself "
        "(Python and numpy allocations: the recorded and derived arrays), in a second such process.",
        '- MuJoCo: the `engine="mujoco"` walk (`fuzzyquad.sim.mujoco_engine`) calls `mj_step`, '
        "`mj_contactForce` for each contact and two compiled kernels (the controller's sample; the contact "
        "forces, touchdowns, slips and verdicts) from a Python loop at every sample, with the verdicts' "
        "bookkeeping that a bare loop would not have; `mujoco_step_us` times `mj_step` alone on the same MJCF "
        "and options from the walk's own "
        "states (the voltages written to `ctrl`, the state written back), and `mujoco_floor_rtf` adds the "
        "controller step (`control_k` over the same states) to it: no loop of this controller on MuJoCo can "
        "be faster than that floor, so `speedup_vs_mujoco_floor` is the strict comparison. Both are timed in "
        "rounds with a native walk between them, and the ratio is the median of the rounds' ratios, so that "
        "a slow phase of the machine hits both sides alike (per round in `docs/performance.json`). The "
        "native walks of those rounds (`floor_walk_rtf`) are not the ones of `walk_rtf`, timed in other "
        "rounds: divide `floor_walk_rtf` by `mujoco_floor_rtf`, not `walk_rtf`.",
        f"- Stability: median of {r['settings']['stability_repeats']} interleaved rounds; a stride map is the "
        "mean of 20 evaluations; the analysis starts from the initial guess (Newton, both Jacobians, the "
        "step sweep); the margin search is `fuzzyquad.stability.margins` (what `fuzzyquad margin` runs), "
        "its three bisections side by side on threads, the mass check's stride maps on the usable cores.",
        f"- Sweeps: `run_sweep` of {r.get('sweep_cases')} cases (20 s walks, body mass +0 to +30%) into a "
        f"fresh folder, median of {r['settings']['sweep_repeats']} interleaved rounds. One worker runs in the "
        "benchmark's process; two start a process pool (its start and the workers' loading of the cached "
        "kernels included); Dask runs on a `LocalCluster` of two single-threaded worker processes on "
        "127.0.0.1, started and warmed up before the timing (a cluster is long-lived).",
        "- `reproduce`: `fuzzyquad reproduce --out EMPTY --json` in a fresh process (no cache to reuse). "
        "`reproduce_peak_mb` is the `ru_maxrss` of the largest single process of its tree (through the "
        "same launcher); the margins run in child processes, so the tree as a whole holds more: "
        "`reproduce_tree_peak_mb` is the memory of the whole tree with shared pages counted once (the sum "
        "of the processes' proportional set sizes), sampled from `/proc` every 0.2 s.",
        "- Start-up: `fuzzyquad simulate nominal --json` (a 20 s walk) in a fresh process with "
        "`NUMBA_CACHE_DIR` pointing at a new empty folder (numba honours it for `cache=True` functions: "
        f"the cold run wrote {r.get('startup_cache_files')} index files there), so "
        "every kernel is compiled as after a fresh install. The command line compiles in two processes "
        "(`fuzzyquad.sim.compilation`: a forked helper compiles the controller and the derived quantities "
        "while the main process compiles the plant's side, and the loop then links both from the cache); "
        "`cold_start_one_process_s` is the same command with `FUZZYQUAD_COMPILE_PROCESSES=1`, in its own "
        "empty folder, measured just before. The warm start is the median of "
        f"{r['settings']['startup_repeats']} later processes with that folder filled. The user's own cache is "
        "never read or written; the folder is removed afterwards. Both include the interpreter's start, the "
        "imports and the walk.",
        "",
    ]
    # ---------------------------------------------------------------- profile
    L += profile(r, b)
    # ---------------------------------------------------------------- scaling
    L += [
        "## How the cost grows",
        "",
        "![wall time against duration, substeps and sweep cases](figures/performance_scaling.png)",
        "",
        f"Medians of {sc['repeats']} interleaved rounds (the sweeps: {sc['sweep_repeats']}); the slope is "
        "the least-squares slope of the log-log points (from the second point on for the duration and the "
        "cases, where a fixed cost no longer dominates).",
        "",
    ]
    tables = (
        ("duration", "simulated duration (s)", "s/s simulated"),
        ("substeps", "integration steps per sample", "s per substep"),
        ("cases", "sweep cases", "s per case"),
    )
    for key, label, per in tables:
        rows_ = sc[key]
        L += [
            f"| {label} | wall time (s) | {per} |" + (" status |" if key != "cases" else ""),
            "| --- | --- | --- |" + (" --- |" if key != "cases" else ""),
        ]
        for row in rows_:
            L.append(
                f"| {row['x']:g} | {row['wall_s']:.3g} | {row['wall_s'] / row['x']:.3g} |"
                + (f" {row['status']} |" if key != "cases" else "")
            )
        L.append("")
    d, s, c = sc["duration"], sc["substeps"], sc["cases"]
    L += [
        f"- Duration: slope {_slope(d, 1):.2f}. The cost of a walk is proportional to its length, after a "
        f"fixed part per call (the set-up of the run) that shows at 1 s: {d[0]['wall_s']:.3g} s for "
        f"1 s against {d[-1]['wall_s'] / d[-1]['x']:.3g} s per simulated second at {d[-1]['x']:g} s.",
        f"- Substeps: slope {_slope(s):.2f}. Each substep adds four dynamics evaluations and a projection; the "
        f"controller, the planner and the recording stay once per sample, so the cost grows less than in "
        f"proportion: {s[-1]['x']} substeps cost {s[-1]['wall_s'] / s[0]['wall_s']:.1f} times one.",
        f"- Sweep cases: slope {_slope(c, 1):.2f}. A sweep's cost is its cases' walks shared over the "
        f"workers, plus a fixed part (starting the pool, each worker loading the kernels, writing the table): "
        f"{c[0]['wall_s']:.2f} s for {c[0]['x']} cases, {c[-1]['wall_s'] / c[-1]['x']:.3f} s per case at "
        f"{c[-1]['x']}.",
    ]
    if r.get("sweep_cases_per_s_2") and c[-1]["x"] == r.get("sweep_cases"):
        L.append(
            f"- The {c[-1]['x']}-case sweep on two processes took {c[-1]['wall_s']:.1f} s here and "
            f"{r['sweep_cases'] / r['sweep_cases_per_s_2']:.1f} s in the suite above, minutes earlier: "
            "the same work, on a shared machine."
        )
    L.append("")
    return "\n".join(L) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--render-only",
        action="store_true",
        help="rewrite the page and the figure from docs/performance.json",
    )
    args = parser.parse_args(argv)
    raw = HERE / "performance.json"
    if args.render_only:
        data = json.loads(raw.read_text())
    else:
        from fuzzyquad.bench import run_suite

        t0 = time.perf_counter()
        _say("the benchmark suite (fuzzyquad bench)")
        suite = run_suite(progress=True)
        _say("scaling")
        data = {"suite": suite, "scaling": scaling()}
        data["wall_s"] = time.perf_counter() - t0
        raw.write_text(json.dumps(data, indent=1) + "\n")
    figure(data["scaling"], HERE / "figures" / "performance_scaling.png")
    (HERE / "performance.md").write_text(render(data))
    _say("wrote docs/performance.md, docs/figures/performance_scaling.png, docs/performance.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
