"""The ``fuzzyquad`` command line.

Subcommands:

* ``walk``: the nominal 20 s walk (or a named scenario) with both controllers; writes
  results, a summary and the paper's Figs 6, 7, 8a, 8b to a folder.
* ``simulate``: one named scenario with one controller; prints its summary (status and key
  measures) and writes nothing unless ``--out`` is given.
* ``bench``: the benchmark suite on this machine (:func:`fuzzyquad.bench.run_suite`).
* ``demo``: load a preset and print the robot's key numbers (mass, mass-matrix
  condition number, standing-pose foot positions); ``--json`` for scripts.
* ``export``: write the robot as MJCF or URDF.
* ``poincare``: the gait's stride map, its fixed point, Jacobians and eigenvalues.
* ``margin``: the mass, push and noise margins of a controller, over gait phases and seeds.
* ``reproduce``, ``animate``, ``view``: the paper's study as a report; a saved result as a
  GIF or an HTML viewer.
* ``sweep``: a sweep spec's cases on local cores or a Dask cluster, resumable (exit 1
  when a case raised or was lost; cases that fail physically are results);
  ``sweep-plot``: its heat maps and survival curves.

The commands that build a robot or run it (``walk``, ``simulate``, ``bench``, ``demo``,
``export``, ``poincare``, ``margin``) take ``--config PRESET_OR_TOML`` (``--preset`` is an
alias). Every option's value is checked before anything is compiled, run or written; a
bad one is one line on stderr, ``fuzzyquad: error: --OPTION: ...``, naming the option (or
the file and its field). ``--debug`` (before the command: ``fuzzyquad --debug walk``)
prints the traceback of any error as well. :func:`synopsis` renders every command and
option, and the exit codes, as Markdown (``docs/cli.md``; regenerate it with
``python docs/cli.py``).

Exit codes (:data:`EXIT_CODES`):

* ``0``: success; ``reproduce`` also when some of its scenario runs end with a failure
  status: they are results of the study (the paper's failing cases among them), listed in
  its report.
* ``1``: a run ended with a failure status (its results are still written), an analysis
  could not be carried out (a stride map whose run failed, a fixed point not found), or a
  sweep case raised or was lost (cases that fail physically are results).
* ``2``: bad input: a malformed preset or TOML file, an unknown scenario, an unreadable
  file, an option's value outside its range, an output folder that is a file, a missing
  optional package; argparse's usage errors too. Reported before anything is compiled,
  run or written, as one line on stderr.
* ``70``: internal error: an unexpected exception, which is a bug in fuzzyquad (EX_SOFTWARE
  of sysexits.h); one line on stderr naming it, ``--debug`` for the traceback.
* ``130``: stopped by Ctrl-C (a sweep keeps what it finished; the same command resumes).
* ``143``: stopped by SIGTERM, handled as Ctrl-C is (temporary files removed, a sweep's
  finished cases kept).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys

import numpy as np

from .errors import (
    AnalysisError,
    FuzzyquadError,
    InputError,
    SimulationFailed,
    SingularContactError,
)

__all__ = [
    "main",
    "EXIT_OK",
    "EXIT_RUN_FAILED",
    "EXIT_BAD_INPUT",
    "EXIT_INTERRUPTED",
    "EXIT_TERMINATED",
    "EXIT_INTERNAL",
    "EXIT_CODES",
    "build_parser",
    "synopsis",
]

EXIT_OK = 0
EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report a command stopped by Ctrl-C
EXIT_TERMINATED = (
    143  # 128 + SIGTERM, as shells report a command stopped by kill or a job scheduler
)
EXIT_INTERNAL = 70  # EX_SOFTWARE of sysexits.h: an unexpected exception, a bug

#: Every exit code and what it means (the module docstring and docs/cli.md list them).
EXIT_CODES = {
    EXIT_OK: "success; `reproduce` also when some of its scenario runs end with a failure "
    "status: they are results of the study (the paper's failing cases among them), listed in "
    "its report",
    EXIT_RUN_FAILED: "a run ended with a failure status (its results are still written), an "
    "analysis could not be carried out (a stride map whose run failed, a fixed point not "
    "found), or a sweep case raised or was lost (cases that fail physically are results)",
    EXIT_BAD_INPUT: "bad input: a malformed preset or TOML file, an unknown scenario, an "
    "unreadable file, an option's value outside its range, an output folder that is a file, "
    "a missing optional package; argparse's usage errors too. Reported before anything is "
    "compiled, run or written, as one line on stderr",
    EXIT_INTERNAL: "internal error: an unexpected exception, which is a bug in fuzzyquad "
    "(EX_SOFTWARE of sysexits.h); one line on stderr naming it, `--debug` for the traceback",
    EXIT_INTERRUPTED: "stopped by Ctrl-C (a sweep keeps what it finished; the same command "
    "resumes)",
    EXIT_TERMINATED: "stopped by SIGTERM, handled as Ctrl-C is (temporary files removed, a "
    "sweep's finished cases kept)",
}


class Interrupted(Exception):
    """A command stopped by Ctrl-C after saving what it had; the message says how to go on."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is when it arrives.

    A ``KeyboardInterrupt`` so that every path that handles Ctrl-C handles it too: finally
    blocks run, the atomic writers remove their temporary files, a sweep keeps the rows
    it has and stops its workers. :func:`main` tells the two apart by the signal it saw.
    """


def _handle_sigterm(seen: list):
    """Install the SIGTERM handler of :func:`main`; returns the previous handler, or None
    when none was installed (not the main thread, where Python cannot set handlers).

    The handler raises :class:`Terminated` once: a second SIGTERM during the clean-up is
    ignored so that the clean-up itself is not cut short (SIGKILL still ends the process).
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        if not seen:
            seen.append(signum)
            raise Terminated

    previous = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, handler)
    # a handler installed from C reads as None and cannot be reinstated: the default instead
    return signal.SIG_DFL if previous is None else previous


def _robot(args):
    from .config import load_robot

    return load_robot(args.config)


def cmd_simulate(args) -> dict:
    from pathlib import Path

    from .config import load_config
    from .sim import simulate
    from .sim.scenario import scenario as lookup

    cfg = load_config(args.config)  # checked in _check_inputs, before anything runs
    sc = lookup(args.scenario)
    controller = args.controller or sc.controller
    r = simulate(
        cfg,
        controller,
        args.duration,
        sc.perturbations,
        args.seed,
        scenario=args.scenario,
        engine=args.engine,
    )
    s = r.summary()
    res = {
        "scenario": args.scenario,
        "config": args.config,
        "engine": args.engine,
        "controller": r.controller,
        "duration_s": args.duration,
        "seed": args.seed,
        "status": s["status"],
        "ended_s": s["duration_s"],
        "summary": s,
        "written": [],
        "failed": [] if r.ok else [r.controller],
    }
    if args.out:
        from ._files import write_atomic

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        stem = out / f"{args.scenario}_{r.controller}"
        r.save(stem)
        res["written"] += [str(stem.with_suffix(".npz")), str(stem.with_suffix(".json"))]
        if args.figures:
            from .report.figures import save_walk_figures

            res["written"] += [
                str(f) for f in save_walk_figures([r], out, prefix=f"{args.scenario}_")
            ]
        summary = out / f"{args.scenario}_{r.controller}_summary.json"
        res["written"].append(str(summary))
        write_atomic(summary, json.dumps(res, indent=2))
    return res


def _print_simulate(res: dict) -> None:
    s = res["summary"]
    rms = max(s["rms_tracking_error_rad"].values())
    print(
        f"{res['scenario']} with {res['controller']} ({res['engine']} engine, config {res['config']}): "
        f"status {res['status']} after {res['ended_s']:.3f} of {res['duration_s']:g} s"
    )
    print(
        f"  CoM x {s['com_x_start_m']:.3f} -> {s['com_x_end_m']:.3f} m, {s['touchdowns']} touchdowns, "
        f"worst RMS tracking error {rms:.2e} rad, max {s['max_tracking_error_rad']:.2e} rad"
    )
    print(
        f"  min normal force {s['min_normal_force_N']:.1f} N, peak voltage "
        f"{max(s['peak_voltage_V'].values()):.1f} V, peak current {max(s['peak_current_A'].values()):.1f} A"
    )
    if res["written"]:
        print("  wrote " + ", ".join(res["written"]))


def cmd_bench(args) -> dict:
    from .bench import run_suite

    return run_suite(quick=args.quick, preset=args.config, progress=not args.json)


def _print_bench(res: dict) -> None:
    from .bench import format_suite

    print(format_suite(res))


def cmd_demo(args) -> dict:
    from . import model

    robot = _robot(args)
    q = model.standing_pose(robot, args.height)
    M = model.mass_matrix(robot, q)
    Mt = model.mass_matrix(robot, q, armature=True)
    v, forces = model.holding_voltages(robot, q)
    return {
        "preset": robot.name,
        "config": args.config,
        "source": robot.source,
        "total_mass_kg": robot.total_mass,
        "standing_pose": {
            "rear_hip_height_m": args.height,
            "q": q.tolist(),
            "foot_positions_m": {
                leg: p.tolist() for leg, p in zip("ABCD", model.foot_positions(robot, q))
            },
            "center_of_mass_m": model.center_of_mass(robot, q).tolist(),
        },
        "mass_matrix_condition_number": float(np.linalg.cond(M)),
        "mass_matrix_with_rotors_condition_number": float(np.linalg.cond(Mt)),
        "holding_voltages_V": dict(zip(model.MOTOR_NAMES, v.tolist())),
        "holding_normal_forces_N": dict(zip("ABCD", forces[:, 1].tolist())),
    }


def _print_demo(res: dict) -> None:
    sp = res["standing_pose"]
    print(f"robot preset      : {res['preset']}  ({res['source']})")
    print(f"total mass        : {res['total_mass_kg']:.3f} kg")
    print(
        f"cond(M)           : {res['mass_matrix_condition_number']:.4g} (links), "
        f"{res['mass_matrix_with_rotors_condition_number']:.4g} (with rotors)"
    )
    print(f"standing pose     : rear hip at height {sp['rear_hip_height_m']} m, knees forward")
    for leg, (x, y) in sp["foot_positions_m"].items():
        print(f"  foot {leg}          : x = {x:+.6f} m, y = {y:+.2e} m")
    cx, cy = sp["center_of_mass_m"]
    print(f"  centre of mass  : x = {cx:+.6f} m, y = {cy:+.6f} m")
    print(
        "holding voltages  : "
        + ", ".join(f"{k} {v:+.2f} V" for k, v in res["holding_voltages_V"].items())
    )
    print(
        "normal forces     : "
        + ", ".join(f"{k} {v:.2f} N" for k, v in res["holding_normal_forces_N"].items())
    )


def cmd_export(args) -> dict:
    from .model import standing_pose
    from .model.export import write_model

    robot = _robot(args)
    path = write_model(robot, args.output, fmt=args.format, pose=standing_pose(robot))
    return {"written": str(path)}


def cmd_walk(args) -> dict:
    from pathlib import Path

    from ._files import write_atomic
    from .config import load_config
    from .report.figures import save_walk_figures
    from .sim import simulate
    from .sim.scenario import scenario as lookup

    cfg = load_config(args.config)  # checked in _check_inputs, before anything runs
    sc = lookup(args.scenario)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for name in args.controllers:
        r = simulate(
            cfg,
            name,
            args.duration,
            sc.perturbations,
            args.seed,
            scenario=args.scenario,
            progress=not args.json and not args.quiet,
            engine=args.engine,
        )
        stem = out / f"{args.scenario}_{name}"
        r.save(stem)
        if args.csv:
            r.to_csv(stem.with_suffix(".csv"))
        results.append(r)
    figures = save_walk_figures(results, out, prefix=f"{args.scenario}_")
    summary = {
        "scenario": args.scenario,
        "config": args.config,
        "engine": args.engine,
        "duration_s": args.duration,
        "seed": args.seed,
        "output": str(out),
        "figures": [str(f) for f in figures],
        "runs": {r.controller: r.summary() for r in results},
        "failed": [r.controller for r in results if not r.ok],
    }
    write_atomic(out / f"{args.scenario}_summary.json", json.dumps(summary, indent=2))
    return summary


def _print_walk(res: dict) -> None:
    print(
        f"scenario {res['scenario']} ({res['duration_s']} s, config {res['config']}), results in {res['output']}/"
    )
    for name, s in res["runs"].items():
        rms = max(s["rms_tracking_error_rad"].values())
        print(
            f"  {name:13s}: status {s['status']}, simulated {s['duration_s']:.3f} s, CoM x "
            f"{s['com_x_start_m']:.3f} -> {s['com_x_end_m']:.3f} m, {s['touchdowns']} touchdowns "
            f"({s['touchdown_order']}...), worst RMS tracking error {rms:.2e} rad, "
            f"min normal force {s['min_normal_force_N']:.1f} N"
        )
        print(
            "    peak voltage (V): "
            + ", ".join(f"{k} {v:.0f}" for k, v in s["peak_voltage_V"].items())
        )
        print(
            "    peak current (A): "
            + ", ".join(f"{k} {v:.1f}" for k, v in s["peak_current_A"].items())
        )
    print("  figures: " + ", ".join(f.split("/")[-1] for f in res["figures"]))
    if res["failed"]:
        print(f"  FAILED: {', '.join(res['failed'])} (see the events in the results)")


def cmd_poincare(args) -> dict:
    from .config import load_config
    from .sim import MassChange
    from .stability import StrideMap, analyze

    cfg = load_config(args.config)
    plant = MassChange(0.0, 1.0 + args.mass).apply(cfg.robot) if args.mass else None
    bar = _bar(args, "stride map evaluations")
    P = StrideMap(cfg, args.controller, plant=plant)
    x0 = P.initial_guess()
    an = analyze(P, x0, step=args.step, callback=None if bar is None else (lambda n: bar.update(1)))
    if bar is not None:
        bar.close()
    P(an.fixed_point)
    out = {
        "controller": args.controller,
        "config": args.config,
        "body_mass_increase": args.mass,
        "coordinates": list(P.coordinates),
        **an.to_dict(),
        "cycle_time_s": P.last_cycle_time,
    }
    return out


def _print_poincare(res: dict) -> None:
    print(
        f"stride map of {res['controller']} on {res['config']} (body mass +{res['body_mass_increase']:.0%}): "
        f"dimension {res['dimension']}, cycle {res['cycle_time_s']:.4f} s"
    )
    print(
        f"  fixed point (residual {res['fixed_point_residual']:.2e}): "
        + ", ".join(f"{n} {v:+.6f}" for n, v in zip(res["coordinates"], res["fixed_point"]))
    )
    print("  eigenvalues: " + ", ".join(f"{re:+.4f}{im:+.4f}j" for re, im in res["eigenvalues"]))
    print(
        f"  spectral radius {res['spectral_radius']:.6f} ({'stable' if res['stable'] else 'NOT stable'}); "
        f"Jacobians (central differences vs regression) differ by {res['jacobian_max_rel_diff']:.1e}"
    )
    print("  step sweep: " + ", ".join(f"{h:.0e}: {r:.6f}" for h, r in res["fd_step_sweep"]))


#: Each margin run's length without ``--duration`` (s).
MARGIN_DURATION = 20.0
#: Push onsets per gait cycle and noise seeds without ``--phases`` / ``--seeds``
#: (:func:`fuzzyquad.stability.margin`'s defaults).
DEFAULT_PHASES = 16
DEFAULT_SEEDS = 20


def _margin_duration(args) -> float:
    return MARGIN_DURATION if args.duration is None else args.duration


def _margin_json(m) -> dict:
    """One :class:`~fuzzyquad.stability.Margin` as the CLI prints it: the margin, its
    points (each with its ``phase`` and ``sign``, or its ``seed``), the worst point and
    the run settings."""
    where = {"mass": (), "push": ("phase", "onset", "sign"), "noise": ("seed",)}[m.quantity]

    def point(p) -> dict:
        return {
            **{k: getattr(p, k) for k in where},
            "survived": p.survived,
            "failed": p.failed,
            "reason": p.reason,
            "monotone": p.monotone,
            "threshold": p.threshold,
        }

    out = {
        "quantity": m.quantity,
        "kind": m.kind,
        "margin": m.margin,
        "survived": m.margin,  # the name of the margin in a bracket (survived, failed)
        "unit": m.unit,
        "failed": m.failed,
        "reason": m.reason,
        "bound_reached": m.bound_reached,
        "points": [point(p) for p in m.points],
        "worst": None if m.worst is None else point(m.worst),
        "worst_phase": None if m.worst is None else m.worst.phase,
        "monotone": m.monotone,
        "tolerance": m.tolerance,
        "bound": m.bound,
        "evaluations": m.evaluations,
        **m.settings,
    }
    if m.quantity == "noise":
        out.update(
            fraction=m.fraction,
            survivors=m.survivors,
            interval=None if m.interval is None else list(m.interval),
            confidence=m.confidence,
        )
    return out


def _margin_options(args) -> dict:
    """The :func:`~fuzzyquad.stability.margin` options the command line sets."""
    return {
        "kind": args.kind,
        "phases": None if args.phases == 0 else args.phases,
        "signs": tuple(args.signs),
        "seeds": None if args.seeds == 0 else args.seeds,
        "fraction": args.fraction,
        "checks": args.checks,
        "duration": _margin_duration(args),
        "workers": args.workers,
        "verbose": not args.json or args.verbose,
    }


def cmd_margin(args) -> dict:
    from .config import load_config
    from .stability import margin, margins

    cfg = load_config(args.config)
    settings = {"config": args.config, "controller": args.controller}
    if args.quantity is None:
        found = margins(cfg, args.controller, **_margin_options(args))
        return {
            **settings,
            **{q: _margin_json(getattr(found, q)) for q in ("mass", "push", "noise")},
        }
    return {
        **settings,
        **_margin_json(margin(cfg, args.controller, args.quantity, **_margin_options(args))),
    }


def _print_one_margin(res: dict, indent: str = "") -> None:
    kind = "" if res["kind"] is None else f" ({res['kind']})"
    fails = "" if res["failed"] is None else f" (fails {res['failed']:.6g}: {res['reason']})"
    print(f"{indent}{res['quantity']}{kind} margin: {res['margin']} {res['unit']}{fails}")
    for p in res["points"] if len(res["points"]) > 1 else ():
        if "seed" in p:
            where = f"seed {p['seed']}"
        elif p["phase"] is None:
            where = f"t = {p['onset']:g} s, sign {p['sign']:+.0f}"
        else:
            where = f"phase {p['phase']:.4f}, sign {p['sign']:+.0f}"
        fails = "none to the bound" if p["failed"] is None else f"{p['failed']:.6g} ({p['reason']})"
        print(f"{indent}  {where}: threshold {p['threshold']:.6g}, fails {fails}")
    if res["quantity"] == "noise" and res["interval"] is not None:
        low, high = res["interval"]
        print(
            f"{indent}  {res['survivors']} of {len(res['points'])} seeds reach it (at least "
            f"{res['fraction']:g} asked; {res['confidence']:.0%} Wilson interval {low:.3f}-{high:.3f})"
        )
    if res["worst_phase"] is not None:
        print(f"{indent}  worst phase {res['worst_phase']:.4f}")
    print(f"{indent}  monotone: {res['monotone']}")


def _print_margin(res: dict) -> None:
    print(f"margins of {res['controller']} on {res['config']}:")
    if "quantity" in res:
        _print_one_margin(res, "  ")
        return
    for quantity in ("mass", "push", "noise"):
        _print_one_margin(res[quantity], "  ")


def cmd_reproduce(args) -> dict:
    from .report.reproduce import reproduce

    res = reproduce(
        args.out, quick=args.quick, force=args.force, quiet=args.json, workers=args.workers
    )
    failed = [k for k, s in res["scenarios"].items() if s["status"] != "ok"]
    return {
        "out": args.out,
        "index": f"{args.out}/index.html",
        "wall_s": res["wall_s"],
        "cache": res["cache"],
        "figures": len(res["figures"]),
        "scenarios": len(res["scenarios"]),
        "failed_runs": failed,
    }


def _print_reproduce(res: dict) -> None:
    print(
        f"report in {res['index']} ({res['figures']} figures, {res['scenarios']} scenario runs, "
        f"{res['cache']['reused']} reused and {res['cache']['computed']} computed, {res['wall_s']:.0f} s)"
    )
    if res["failed_runs"]:
        print(
            f"  runs that ended with a failure status (results, not errors): {len(res['failed_runs'])}"
        )


def cmd_animate(args) -> dict:
    from .report.animation import animate
    from .sim.result import load_result

    r = load_result(args.result)
    files = animate(
        r,
        args.output or str(args.result).removesuffix(".npz").removesuffix(".json") + ".gif",
        fps=args.fps,
    )
    return {"written": [str(f) for f in files]}


def cmd_view(args) -> dict:
    from .report.viewer import write_viewer
    from .sim.result import load_result

    r = load_result(args.result)
    path = write_viewer(
        r, args.output or str(args.result).removesuffix(".npz").removesuffix(".json") + ".html"
    )
    return {"written": [str(path)]}


def cmd_sweep(args) -> dict:
    from .sweep import load_spec, run_sweep, sweep_status

    if args.status:
        return sweep_status(args.status)
    spec = load_spec(args.spec)  # checked in _check_inputs, before any case runs
    out = _sweep_folder(args, spec)
    try:
        counts = run_sweep(
            spec, out, workers=args.workers, progress=not args.json, scheduler=args.scheduler
        )
    except KeyboardInterrupt:
        try:
            left = sweep_status(out)
        except InputError:  # stopped before the folder was laid out
            left = {"done": 0, "cases": len(spec.cases())}
        raise Interrupted(
            f"sweep interrupted with {left['done']} of {left['cases']} cases done (in {out}); "
            "the same command resumes it"
        ) from None
    status = sweep_status(out)
    # a case that fails physically is a result; one that raised or was lost is not
    broken = [f"{n} {s}" for s, n in status["by_status"].items() if s in ("error", "lost")]
    return {"out": out, **counts, **status, **({"failed": broken} if broken else {})}


def cmd_sweep_plot(args) -> dict:
    from .report.sweep_plots import plot_sweep

    files = plot_sweep(
        args.dir, args.out, x=args.x, y=args.y, measure=args.measure, curves=args.curves
    )
    return {"written": [str(f) for f in files]}


_COMPILE_NOTICE = (
    "fuzzyquad: compiling the simulation kernels (once after install, about a minute; "
    "later runs load them from numba's cache)"
)
_notice = None


def announce_compilation() -> None:
    """Say on stderr when numba starts compiling.

    The first run after install spends most of a minute in numba's compiler before any
    output; the notice keeps that from looking like a hang. It is printed on the first
    compile event of a process (none fires when every kernel comes from the cache). A
    worker process forked before that (sweeps, ``reproduce``) says it once when it
    compiles; one forked after it does not.
    """
    global _notice
    if _notice is not None:
        return
    from numba.core import event

    class _Notice(event.Listener):
        said = False

        def say(self):
            if not self.said:
                self.said = True
                from tqdm.auto import tqdm

                tqdm.write(_COMPILE_NOTICE, file=sys.stderr)  # above a progress bar, not into it

        def on_start(self, ev):
            self.say()

        def on_end(self, ev):
            pass

    _notice = _Notice()
    event.register("numba:compile", _notice)


#: The commands that run the native compiled loop.
_LOOP_COMMANDS = frozenset(
    {"walk", "simulate", "bench", "poincare", "margin", "reproduce", "sweep"}
)


#: The output folders the commands write into, checked before anything runs.
_FOLDER_OPTIONS = (
    ("walk", "--output"),
    ("simulate", "--out"),
    ("reproduce", "--out"),
    ("sweep-plot", "--out"),
)


def _sweep_folder(args, spec) -> str:
    """Where ``sweep`` writes: ``--out``, or ``sweep-NAME`` in the working directory (the
    spec's name is one plain path component, :data:`fuzzyquad.sweep.spec.NAME_PATTERN`)."""
    return args.out or f"sweep-{spec.name}"


def _check_folder(option: str, folder) -> None:
    """An :class:`~fuzzyquad.errors.InputError` when ``folder`` exists and is not a folder, or
    a part of its path is a file, so that the command fails before it runs, not at its end."""
    from pathlib import Path

    path = Path(folder)
    for part in (path, *path.parents):
        if part.exists():
            if not part.is_dir():
                raise InputError(
                    f"{option}: {str(part)!r} is a file, not a folder (given {str(folder)!r})"
                )
            return


@contextlib.contextmanager
def _options(*options: str):
    """The library's checks name their parameters (``duration: ...``); on the command line
    the message names the option (``--duration: ...``)."""
    try:
        yield
    except InputError as exc:
        message = str(exc)
        for option in options:
            bare = option.lstrip("-")
            if message.startswith(bare + ":"):
                raise InputError(option + message[len(bare) :]) from None
        raise


#: Local processes per usable core beyond which ``--workers`` is refused: more only queue
#: on the same cores (and a typo such as 1000 would start a thousand processes).
MAX_WORKERS_PER_CORE = 4


def _check_workers(workers) -> None:
    from ._cores import usable_cores

    if workers is None:
        return
    if workers < 1:
        raise InputError(f"--workers: expected a positive integer, got {workers}")
    cap = MAX_WORKERS_PER_CORE * usable_cores()
    if workers > cap:
        raise InputError(
            f"--workers: at most {MAX_WORKERS_PER_CORE} per usable core ({cap} here), got {workers}"
        )


def _check_output_file(option: str, given: str, written) -> None:
    """An output file (``written``, the path the command writes for ``given``) that is not a
    folder and whose folder can be made."""
    from pathlib import Path

    if Path(given).is_dir() or Path(written).is_dir():
        raise InputError(f"{option}: {given!r} is a folder; give the file to write")
    _check_folder(option, Path(written).parent)


def _check_inputs(args) -> None:
    """Every command's input (preset or TOML, scenario, duration and seed, option
    combinations, worker counts, sweep spec, output files and folders, the optional
    packages it needs), checked before anything is compiled, run or written, so that bad
    input fails at once, as one line naming the option."""
    from .config import load_config

    cfg = load_config(args.config) if getattr(args, "config", None) is not None else None
    sc = None
    if getattr(args, "scenario", None) is not None:
        from .sim.scenario import scenario

        with _options("--scenario" if args.command == "walk" else "scenario"):
            sc = scenario(args.scenario)
    if args.command in ("walk", "simulate"):
        from .sim.driver import check_duration_and_seed, check_perturbations_act

        assert cfg is not None and sc is not None  # both commands have --config and a scenario
        with _options("--duration", "--seed"):
            duration = check_duration_and_seed(args.duration, args.seed, cfg.control.sample_time)
        check_perturbations_act(sc.perturbations, duration, f"--duration: scenario {args.scenario}")
        if args.engine == "mujoco":
            from .sim.mujoco_engine import require_mujoco

            require_mujoco()
    if args.command == "walk":
        for name in args.controllers:
            if name not in ("fuzzy", "backstepping"):
                raise InputError(f"--controllers: expected fuzzy and/or backstepping, got {name!r}")
            if args.controllers.count(name) > 1:  # the second run would overwrite the first
                raise InputError(f"--controllers: {name} given twice")
    if args.command == "simulate" and args.figures and not args.out:
        raise InputError("--figures: needs --out DIR (where to write them)")
    for command, option in _FOLDER_OPTIONS:
        if args.command == command and getattr(args, option.lstrip("-")) is not None:
            _check_folder(option, getattr(args, option.lstrip("-")))
    if args.command == "margin":
        from .stability.margins import check_margin_duration

        with _options("--duration"):
            check_margin_duration(_margin_duration(args))
    if args.command in ("reproduce", "sweep", "margin"):
        _check_workers(args.workers)
    if args.command == "sweep" and args.status is not None and args.spec:
        raise InputError(
            f"--status: summarizes a sweep folder; give {args.spec!r} to run or --status DIR, "
            "not both"
        )
    if args.command == "sweep" and args.status is None:
        if not args.spec:
            raise InputError("sweep: give a SPEC.toml to run, or --status DIR")
        from .sweep import load_spec
        from .sweep.run import check_resumable, require_pyarrow

        folder = _sweep_folder(args, load_spec(args.spec))
        _check_folder("--out", folder)
        check_resumable(folder)
        require_pyarrow()
        if args.scheduler is not None:
            from .sweep.run import check_scheduler

            check_scheduler(args.scheduler)
    if args.command == "sweep-plot":
        from .report.sweep_plots import check_plot_arguments

        with _options("--x", "--y", "--measure"):
            check_plot_arguments(
                args.dir, x=args.x, y=args.y, measure=args.measure, curves=args.curves
            )
    if args.command == "demo" and not (np.isfinite(args.height) and args.height > 0):
        # a hip at or below the ground still "stands" (the legs fold up to it), a NaN fails deep in the kinematics
        raise InputError(
            f"--height: expected the rear hip's height above the ground, a positive number of m, "
            f"got {args.height}"
        )
    if args.command == "export":
        from pathlib import Path

        if Path(args.output).is_dir():
            raise InputError(
                f"output: {args.output!r} is a folder; give a file name ending in .xml (MJCF) or "
                ".urdf (URDF)"
            )
        if args.format is None and Path(args.output).suffix.lower() not in (".xml", ".urdf"):
            raise InputError(
                f"output: {args.output!r}: expected a name ending in .xml (MJCF) or .urdf (URDF), "
                "or --format"
            )
        _check_folder("output", Path(args.output).parent)
    if args.command == "animate":
        from .report.animation import check_fps

        check_fps(args.fps, "--fps")
    if args.command in ("animate", "view") and args.output is not None:
        from pathlib import Path

        # before the frames are rendered: a folder on the way that is a file fails now, not at the end
        written = (
            Path(args.output).with_suffix(".gif") if args.command == "animate" else args.output
        )
        _check_output_file("--output", args.output, written)
    if args.command == "margin":
        if args.quantity not in (None, "noise") and args.seeds != DEFAULT_SEEDS:
            raise InputError(
                "--seeds: needs --quantity noise or no --quantity (the noise's realizations)"
            )
        if args.quantity not in (None, "push") and (
            args.phases != DEFAULT_PHASES or args.kind != "torque" or args.signs != [1.0, -1.0]
        ):
            raise InputError(
                "--phases, --kind, --signs: need --quantity push or no --quantity (a push's)"
            )
        if not 0 <= args.seeds <= 10_000:
            raise InputError(f"--seeds: expected an integer 0..10000, got {args.seeds}")
        if not 0 <= args.phases <= 256:
            raise InputError(f"--phases: expected an integer 0..256, got {args.phases}")
        if not 0 <= args.checks <= 1000:
            raise InputError(f"--checks: expected an integer 0..1000, got {args.checks}")
        if not (math.isfinite(args.fraction) and 0.0 < args.fraction <= 1.0):
            raise InputError(f"--fraction: expected a share in (0, 1], got {args.fraction}")
        if (
            not args.signs
            or any(sg not in (1.0, -1.0) for sg in args.signs)
            or len(set(args.signs)) != len(args.signs)
        ):
            raise InputError(f"--signs: expected +1 and/or -1, each once, got {args.signs}")
    if args.command == "poincare":
        if not (np.isfinite(args.step) and args.step > 0):
            raise InputError(f"--step: expected a positive finite step, got {args.step}")
        if not (np.isfinite(args.mass) and args.mass > -1.0):
            raise InputError(
                f"--mass: expected a fraction above -1 (the body's mass times 1 + MASS), got {args.mass}"
            )


def _compile_first(quiet: bool) -> None:
    """The loop's kernels into numba's cache (a no-op when it holds them).

    Compiling ahead only saves time: when it fails for another reason than bad input, the
    command still runs (and compiles as it goes), and stderr says so.
    """
    from .sim.compilation import precompile

    try:
        precompile(on_compile=None if quiet or _notice is None else _notice.say)
    except FuzzyquadError:
        raise
    except KeyboardInterrupt:
        raise Interrupted("interrupted while compiling the kernels; nothing was run") from None
    except Exception as exc:
        print(
            f"fuzzyquad: compiling ahead failed ({type(exc).__name__}: {exc}); going on without it",
            file=sys.stderr,
        )


def _runs_loop(args) -> bool:
    """Whether a command runs the native loop (not ``sweep --status``, not the MuJoCo plant)."""
    return (
        args.command in _LOOP_COMMANDS
        and getattr(args, "engine", "native") == "native"
        and getattr(args, "status", None) is None
    )


def _bar(args, unit):
    if args.json or getattr(args, "quiet", False):
        return None
    from tqdm.auto import tqdm

    return tqdm(unit=" " + unit, file=sys.stderr, leave=False)


class _Formatter(argparse.HelpFormatter):
    """``--help`` with each option's default, where it has one (not for flags)."""

    def _get_help_string(self, action):
        shown = _default_text(action)
        return f"{action.help} (default: {shown})" if shown else action.help


def _default_text(action) -> str:
    """An option's default as the synopsis and ``--help`` show it ("" for none or a flag)."""
    d = action.default
    if d is None or d is False or d is argparse.SUPPRESS or action.nargs == 0:
        return ""
    if isinstance(d, list):
        return ",".join(map(str, d))
    if isinstance(d, float):
        return f"{d:g}"
    return str(d)


def _config_option(parser) -> None:
    parser.add_argument(
        "--config",
        "--preset",
        dest="config",
        default="paper",
        metavar="PRESET_OR_TOML",
        help="a preset name or a TOML file (--preset is an alias)",
    )


def _engine_option(parser) -> None:
    parser.add_argument(
        "--engine",
        choices=("native", "mujoco"),
        default="native",
        help="the plant: the native engine or MuJoCo on the exported model (the mujoco extra)",
    )


def _seed_option(parser) -> None:
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="N",
        help="the sensor noise's random seed, a non-negative integer",
    )


def _json_option(parser, what: str) -> None:
    parser.add_argument("--json", action="store_true", help=f"print {what} as JSON")


_DURATION_HELP = "simulated time, above 0 and at most 3600 s"
_WORKERS_HELP = (
    f"local processes, at least 1 and at most {MAX_WORKERS_PER_CORE} per usable core "
    "(default: the usable cores)"
)


def build_parser() -> argparse.ArgumentParser:
    from ._version import __version__

    parser = argparse.ArgumentParser(
        prog="fuzzyquad", description=__doc__.split("\n\n")[0], formatter_class=_Formatter
    )
    parser.add_argument("--version", action="version", version=f"fuzzyquad {__version__}")
    parser.add_argument(
        "--debug",
        action="store_true",
        help="on an error, also print its traceback (give it before the command)",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name, help):
        return sub.add_parser(name, help=help, description=help, formatter_class=_Formatter)

    walk = command("walk", "walk with both controllers and write results and figures")
    walk.add_argument(
        "--scenario", default="nominal", metavar="NAME", help="a named scenario (docs/scenarios.md)"
    )
    walk.add_argument(
        "--duration", type=float, default=20.0, metavar="SECONDS", help=_DURATION_HELP
    )
    _config_option(walk)
    walk.add_argument(
        "--controllers",
        type=lambda s: s.split(","),
        default=["fuzzy", "backstepping"],
        metavar="LIST",
        help="comma-separated, each at most once: fuzzy, backstepping",
    )
    _seed_option(walk)
    walk.add_argument("--output", default="fuzzyquad-output", metavar="DIR", help="output folder")
    _engine_option(walk)
    walk.add_argument("--csv", action="store_true", help="also write each run's time series as CSV")
    walk.add_argument("--quiet", action="store_true", help="no progress bar, no compile notice")
    _json_option(walk, "the summary")
    walk.set_defaults(func=cmd_walk, show=_print_walk)
    simulate = command(
        "simulate",
        "run one named scenario and print its summary (figures only with --out and --figures)",
    )
    simulate.add_argument(
        "scenario", metavar="SCENARIO", help="a named scenario, e.g. nominal, mass-40, push-200"
    )
    simulate.add_argument(
        "--controller",
        choices=("fuzzy", "backstepping"),
        default=None,
        help="the controller (default: the scenario's own, fuzzy; backstepping for baseline-*)",
    )
    simulate.add_argument(
        "--duration", type=float, default=20.0, metavar="SECONDS", help=_DURATION_HELP
    )
    _config_option(simulate)
    _seed_option(simulate)
    _engine_option(simulate)
    simulate.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="also write the result (NAME.npz, NAME.json) and the summary to DIR",
    )
    simulate.add_argument(
        "--figures", action="store_true", help="with --out: also write the walk's figures"
    )
    _json_option(simulate, "the summary")
    simulate.set_defaults(func=cmd_simulate, show=_print_simulate)
    bench = command(
        "bench", "the benchmark suite on this machine: speed, memory, start-up, targets"
    )
    bench.add_argument(
        "--quick",
        action="store_true",
        help="skip the stability tools, the sweeps and reproduce (reported as null)",
    )
    _config_option(bench)
    _json_option(bench, "the figures")
    bench.set_defaults(func=cmd_bench, show=_print_bench)
    demo = command("demo", "print the robot's key numbers for a preset")
    _config_option(demo)
    demo.add_argument(
        "--height",
        type=float,
        default=1.05,
        metavar="METRES",
        help="rear hip height of the standing pose, above 0 m",
    )
    _json_option(demo, "the numbers")
    demo.set_defaults(func=cmd_demo, show=_print_demo)
    export = command("export", "write the robot as MJCF (.xml) or URDF (.urdf)")
    export.add_argument(
        "output",
        metavar="FILE",
        help="the file to write; the format follows its suffix (.xml or .urdf) unless --format",
    )
    _config_option(export)
    export.add_argument(
        "--format", choices=("mjcf", "urdf"), default=None, help="the format, whatever the suffix"
    )
    _json_option(export, "the file written")
    export.set_defaults(func=cmd_export, show=lambda r: print(f"wrote {r['written']}"))
    poincare = command("poincare", "the gait's stride map: fixed point, Jacobians, eigenvalues")
    poincare.add_argument(
        "--controller", choices=("fuzzy", "backstepping"), default="fuzzy", help="the controller"
    )
    _config_option(poincare)
    poincare.add_argument(
        "--mass",
        type=float,
        default=0.0,
        metavar="FRACTION",
        help="body mass increase of the plant, a fraction above -1 (a persistent change)",
    )
    poincare.add_argument(
        "--step",
        type=float,
        default=1e-6,
        metavar="H",
        help="finite-difference step of the Jacobians, positive",
    )
    poincare.add_argument("--quiet", action="store_true", help="no progress bar, no compile notice")
    _json_option(poincare, "the analysis")
    poincare.set_defaults(func=cmd_poincare, show=_print_poincare)
    margin = command(
        "margin", "mass, push and noise margins of a controller, over gait phases and seeds"
    )
    margin.add_argument(
        "--controller", choices=("fuzzy", "backstepping"), default="fuzzy", help="the controller"
    )
    _config_option(margin)
    margin.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="SECONDS",
        help="the length of the mass and noise runs and of the pushes at t = 3 s (--phases 0), "
        "above 3.15 s and at most 3600 s (default 20); the pushes at --phases N onsets run "
        "6 s past each onset",
    )
    margin.add_argument(
        "--verbose", action="store_true", help="print each trial to stderr, also with --json"
    )
    margin.add_argument(
        "--quantity",
        choices=("mass", "push", "noise"),
        default=None,
        help="one margin only (default: all three)",
    )
    margin.add_argument(
        "--phases",
        type=int,
        default=DEFAULT_PHASES,
        metavar="N",
        help=f"pushes at N onsets spread over the third gait cycle, runs to 6 s after each "
        f"(0..256, default {DEFAULT_PHASES}; 0: the paper's onset alone, t = 3 s)",
    )
    margin.add_argument(
        "--kind",
        choices=("torque", "force"),
        default="torque",
        help="the push: a pitch torque on the body (N m, default) or a horizontal force at the "
        "rear hip (N)",
    )
    margin.add_argument(
        "--signs",
        type=float,
        nargs="+",
        default=[1.0, -1.0],
        metavar="S",
        help="the pushes' directions, +1 (the scenarios') and/or -1 (default: both)",
    )
    margin.add_argument(
        "--seeds",
        type=int,
        default=DEFAULT_SEEDS,
        metavar="N",
        help=f"the noise: bisect each of seeds 0..N-1 and take the largest level that --fraction "
        f"of them survive, with its Wilson interval (0..10000, default {DEFAULT_SEEDS}; 0: seed 0 "
        f"alone)",
    )
    margin.add_argument(
        "--fraction",
        type=float,
        default=0.9,
        metavar="F",
        help="the share of the seeds the noise margin holds for, in (0, 1] (default 0.9)",
    )
    margin.add_argument(
        "--checks",
        type=int,
        default=4,
        metavar="N",
        help="levels run below each bisection bracket, since bisection assumes that surviving "
        "is monotone in the level (0..1000, default 4; 0: bisection alone)",
    )
    margin.add_argument("--workers", type=int, default=None, metavar="N", help=_WORKERS_HELP)
    _json_option(margin, "the margins")
    margin.set_defaults(func=cmd_margin, show=_print_margin)
    sweep = command("sweep", "run a sweep spec (TOML) on local cores, resumable; or --status DIR")
    sweep.add_argument("spec", nargs="?", metavar="SPEC.toml", help="the sweep spec (TOML)")
    sweep.add_argument(
        "--out", default=None, metavar="DIR", help="output folder (default: sweep-NAME)"
    )
    sweep.add_argument("--workers", type=int, default=None, metavar="N", help=_WORKERS_HELP)
    sweep.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="run the cases on a Dask distributed cluster (the sweep extra)",
    )
    sweep.add_argument(
        "--status", default=None, metavar="DIR", help="summarize a sweep folder and exit"
    )
    _json_option(sweep, "the counts")
    sweep.set_defaults(func=cmd_sweep, show=lambda r: print(json.dumps(r, indent=1)))
    splot = command(
        "sweep-plot", "heat maps and survival curves (Wilson intervals) of a sweep folder"
    )
    splot.add_argument("dir", metavar="DIR", help="the sweep folder")
    splot.add_argument(
        "--out", default=None, metavar="DIR", help="output folder (default: DIR/plots)"
    )
    splot.add_argument(
        "--x", default=None, metavar="AXIS", help="axis along x (default: the first swept axis)"
    )
    splot.add_argument(
        "--y", default=None, metavar="AXIS", help="axis along y (default: the next swept axis)"
    )
    splot.add_argument(
        "--measure",
        default=None,
        metavar="MEASURE",
        help="only this measure, or 'survival' (default: survival and every measure)",
    )
    splot.add_argument(
        "--curves", action="store_true", help="survival curves over --x even with several axes"
    )
    _json_option(splot, "the files written")
    splot.set_defaults(
        func=cmd_sweep_plot, show=lambda r: print("wrote " + ", ".join(r["written"]))
    )
    rep = command("reproduce", "the paper's study in one run: a report with every figure")
    rep.add_argument("--out", default="fuzzyquad-report", metavar="DIR", help="output folder")
    rep.add_argument(
        "--quick", action="store_true", help="short runs, no margins, no MuJoCo (a smoke test)"
    )
    rep.add_argument("--force", action="store_true", help="recompute everything (ignore the cache)")
    rep.add_argument("--workers", type=int, default=None, metavar="N", help=_WORKERS_HELP)
    _json_option(rep, "a summary")
    rep.set_defaults(func=cmd_reproduce, show=_print_reproduce)
    anim = command("animate", "a saved result as a GIF (and MP4 with ffmpeg), paper Figs 10, 17")
    anim.add_argument(
        "result", metavar="RESULT", help="a saved result (NAME, NAME.npz or NAME.json)"
    )
    anim.add_argument(
        "--output",
        default=None,
        metavar="FILE",
        help="the .gif to write (default: beside the result; the suffix becomes .gif)",
    )
    anim.add_argument(
        "--fps",
        type=float,
        default=10.0,
        metavar="FPS",
        help="frames per simulated second, above 0 and at most 100",
    )
    _json_option(anim, "the files written")
    anim.set_defaults(func=cmd_animate, show=lambda r: print("wrote " + ", ".join(r["written"])))
    view = command("view", "a saved result as a self-contained HTML viewer")
    view.add_argument(
        "result", metavar="RESULT", help="a saved result (NAME, NAME.npz or NAME.json)"
    )
    view.add_argument(
        "--output",
        default=None,
        metavar="FILE",
        help="the .html to write (default: beside the result)",
    )
    _json_option(view, "the file written")
    view.set_defaults(func=cmd_view, show=lambda r: print("wrote " + ", ".join(r["written"])))
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (see the module docstring).

    SIGTERM stops a command as Ctrl-C does (:class:`Terminated`), with exit code 143;
    the previous SIGTERM handler is back when ``main`` returns.
    """
    import signal

    args = build_parser().parse_args(argv)  # a usage error: SystemExit(2), argparse's message
    seen: list = []
    previous = _handle_sigterm(seen)
    try:
        return _run(args, seen)
    except KeyboardInterrupt:  # while the outcome was printed, after the command's own handlers
        print(
            f"fuzzyquad: {args.command} {'terminated (SIGTERM)' if seen else 'interrupted'}",
            file=sys.stderr,
        )
        return EXIT_TERMINATED if seen else EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(args, seen: list) -> int:
    """:func:`main` after the arguments are parsed; ``seen`` is not empty once SIGTERM came."""
    quiet = getattr(args, "quiet", False)
    try:
        if not quiet:
            announce_compilation()
        _check_inputs(args)
        if _runs_loop(args):  # the first run after install: the loop compiled in two processes
            _compile_first(quiet)
        result = args.func(args)
        if args.json:
            print(json.dumps(result, indent=2))
        else:
            args.show(result)
    except Interrupted as exc:  # a command's own message (what it kept, how to go on)
        print(f"fuzzyquad: {exc}{' (SIGTERM)' if seen else ''}", file=sys.stderr)
        return EXIT_TERMINATED if seen else EXIT_INTERRUPTED
    except Terminated:
        print(f"fuzzyquad: {args.command} terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:  # any other command stopped by Ctrl-C
        print(f"fuzzyquad: {args.command} interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (AnalysisError, SimulationFailed, SingularContactError) as exc:  # the input was fine
        _traceback(args)
        print(f"fuzzyquad: failed: {exc}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except FuzzyquadError as exc:
        _traceback(args)
        print(f"fuzzyquad: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        _traceback(args)
        print(f"fuzzyquad: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # not one of the package's errors: a bug
        _traceback(args)
        kind = type(exc)
        name = (
            kind.__qualname__
            if kind.__module__ == "builtins"
            else f"{kind.__module__}.{kind.__qualname__}"
        )
        text = str(exc).strip().splitlines()
        hint = "" if args.debug else "; rerun with --debug for the traceback"
        print(
            f"fuzzyquad: internal error in {args.command}: {name}"
            f"{': ' + text[0] if text else ''} (a bug in fuzzyquad{hint})",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    # a list of the runs that failed (walk, simulate, reproduce, sweep); a margin's
    # "failed" is the smallest level that failed, a finding
    if isinstance(result.get("failed"), list) and result["failed"]:
        print(f"fuzzyquad: run failed: {', '.join(result['failed'])}", file=sys.stderr)
        return EXIT_RUN_FAILED
    return EXIT_OK


def _traceback(args) -> None:
    """With ``--debug``: the traceback of the exception being handled, on stderr."""
    if args.debug:
        import traceback

        traceback.print_exc(file=sys.stderr)


# ---------------------------------------------------------------- the synopsis (docs/cli.md)
_SYNOPSIS_HEAD = """# Command line

<!-- Generated from the parser by fuzzyquad.cli.synopsis(); do not edit by hand:
regenerate with `python docs/cli.py` (tests/test_cli.py compares the two). -->

Every command and option of `fuzzyquad` (also `python -m fuzzyquad`); `fuzzyquad COMMAND
--help` prints the same. Every value is checked before anything is compiled, run or
written: a bad one ends the command with exit code 2 and one line on stderr,
`fuzzyquad: error: --OPTION: ...`, naming the option (or the file and its field).
"""


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _value(action) -> str:
    if action.nargs == 0:
        return ""
    if action.choices is not None:
        return " \\| ".join(f"`{c}`" for c in action.choices)
    return f"`{action.metavar or action.dest.upper()}`"


def _usage_item(action) -> str:
    if not action.option_strings:
        name = action.metavar or action.dest
        return f"[{name}]" if action.nargs == "?" else name
    name = action.option_strings[0]
    if action.nargs != 0:
        value = (
            "{" + ",".join(action.choices) + "}"
            if action.choices is not None
            else action.metavar or action.dest.upper()
        )
        name += f" {value}"
    return name if action.required else f"[{name}]"


def _usage(prog: str, actions) -> str:
    items = [_usage_item(a) for a in actions if a.option_strings]
    items += [_usage_item(a) for a in actions if not a.option_strings]
    lines, line = [], prog
    for item in items:
        if len(line) + 1 + len(item) > 88:
            lines.append(line)
            line = " " * 4 + item
        else:
            line += " " + item
    return "\n".join([*lines, line])


def _options_table(actions) -> list[str]:
    rows = ["| option | value | default | meaning |", "| --- | --- | --- | --- |"]
    for a in actions:
        names = ", ".join(f"`{o}`" for o in a.option_strings) or f"`{a.metavar or a.dest}`"
        default = _default_text(a)
        rows.append(
            f"| {names} | {_value(a) if a.option_strings else ''} | "
            f"{f'`{default}`' if default else ''} | {_cell(a.help or '')} |"
        )
    return rows


def synopsis() -> str:
    """Every command with every option (its value, choices, default and help) and the exit
    codes, as Markdown: the page ``docs/cli.md`` (``python docs/cli.py`` writes it)."""
    parser = build_parser()

    def shown(p):
        return [
            a
            for a in p._actions
            if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))
        ]

    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {c.dest: c.help or "" for c in subparsers._choices_actions}
    out = [_SYNOPSIS_HEAD, "```", _usage("fuzzyquad", shown(parser)) + " COMMAND ...", "```", ""]
    out += _options_table(shown(parser)) + [""]
    out += ["| command | |", "| --- | --- |"]
    out += [f"| [`{n}`](#{n}) | {_cell(helps[n])} |" for n in subparsers.choices] + [""]
    for name, p in subparsers.choices.items():
        out += [f"## {name}", "", _cell(helps[name][0].upper() + helps[name][1:]) + ".", ""]
        out += ["```", _usage(f"fuzzyquad {name}", shown(p)), "```", ""]
        out += _options_table(shown(p)) + [""]
    out += ["## Exit codes", "", "| code | meaning |", "| ---: | --- |"]
    out += [f"| {code} | {_cell(meaning)} |" for code, meaning in sorted(EXIT_CODES.items())]
    return "\n".join(out) + "\n"
