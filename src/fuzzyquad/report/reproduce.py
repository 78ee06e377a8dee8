"""``fuzzyquad reproduce``: the paper's study in one run, into a self-contained report.

Stages (a progress bar each, on stderr): the scenarios of Sect. 6 with both controllers
on `paper` (and `rated`, and the MuJoCo verdicts on `paper`); the Poincare analyses
(nominal, +42% body mass; a push is transient and leaves the map unchanged); the margins
of both controllers on `paper` and `rated`; the figures; ``index.html``, ``results.json``
and ``results.csv``.

**Cache.** Every run and analysis is stored under ``DIR/cache`` by a hash of its full
configuration (parameters, controller, perturbations, seed, duration, engine) and of the
code (the package's source files, the releases of numpy, scipy, numba, llvmlite and
mujoco): a rerun reuses what it finds (it says so in the log) and a changed parameter
reruns only what it touches. A cache file that cannot be read, or whose stored key is not
its name's, is recomputed, never trusted. ``force`` recomputes everything.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import hashlib
import io
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .._code import code_identity
from .._cores import check_workers, worker_pool
from .._files import write_atomic
from .._version import __version__
from ..config import load_config
from ..errors import InputError
from ..sim import SCENARIOS, load_result, simulate
from ..stability import StrideMap, analyze
from ..stability.margins import PAPER_POINT as _PAPER_POINT
from ..stability.margins import PUSH_KINDS, QUANTITIES, margin

__all__ = ["reproduce", "cache_key"]

CONTROLLERS = ("fuzzy", "backstepping")


def cache_key(kind: str, **parts) -> str:
    """A hash of everything that determines a computation: ``parts`` and the code, the hash
    of the package's source files with its libraries' releases
    (:func:`fuzzyquad._code.code_identity`)."""
    blob = json.dumps(
        {"kind": kind, "code": code_identity(), **parts}, sort_keys=True, default=_jsonable
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def _jsonable(x):
    if dataclasses.is_dataclass(x):
        return {"type": type(x).__name__, **dataclasses.asdict(x)}
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


class _Log:
    def __init__(self, quiet):
        self.quiet = quiet
        self.lines = []

    def __call__(self, msg):
        self.lines.append(msg)
        if not self.quiet:
            print(msg, file=sys.stderr, flush=True)


class Cache:
    """Runs (result files) and analyses (JSON) under a folder, keyed by :func:`cache_key`."""

    def __init__(self, folder: Path, force: bool, log):
        self.folder = folder
        self.folder.mkdir(parents=True, exist_ok=True)
        self.force, self.log = force, log
        self.hits = self.misses = 0
        self.fresh: set[str] = set()  # keys computed in this run
        self.used: set[str] = set()  # every key asked for in this run

    def run(self, label, key, compute, keep_every: int = 10):
        """A run's summary (exact) and a copy with every ``keep_every``-th sample (for the
        figures and viewers), from the cache or computed; only the copy is stored."""
        self.used.add(key)
        stem = self.folder / f"run-{key}"
        if not self.force and stem.with_suffix(".json").exists():
            try:
                r = load_result(stem)
                if r.meta.get("cache_key") == key and "full_summary" in r.meta:
                    self.hits += 1
                    self.log(f"reused {label} ({stem.name})")
                    return r.meta["full_summary"], r
                self.log(f"cache {stem.name}: foreign key, recomputing {label}")
            except InputError as exc:
                self.log(f"cache {stem.name}: unreadable ({exc}), recomputing {label}")
        self.misses += 1
        full = compute()
        summary = json.loads(json.dumps(full.summary(), default=_jsonable))
        r = full.every(keep_every)
        r.meta["cache_key"] = key
        r.meta["full_summary"] = summary
        r.save(stem)
        self.log(f"computed {label}")
        return summary, load_result(stem)  # exactly what a rerun gets

    def _json_path(self, label, key) -> Path:
        return self.folder / f"{label.split()[0]}-{key}.json"

    def _stored(self, label, key):
        """The stored value (wrapped in a 1-tuple), or None when it must be computed."""
        path = self._json_path(label, key)
        if self.force or not path.exists():
            return None
        try:
            stored = json.loads(path.read_text())
        except (ValueError, OSError) as exc:
            self.log(f"cache {path.name}: unreadable ({exc}), recomputing {label}")
            return None
        if (
            not isinstance(stored, dict) or "value" not in stored
        ):  # another shape: a file edited or torn
            self.log(f"cache {path.name}: not a cache entry, recomputing {label}")
            return None
        if stored.get("cache_key") != key:
            self.log(f"cache {path.name}: foreign key, recomputing {label}")
            return None
        return (stored["value"],)

    def prefetch(self, jobs, workers: int, quiet: bool) -> None:
        """Compute the analyses ``jobs`` (label, key, function, args: picklable) that the
        cache lacks on ``workers`` processes, longest first as listed, and store them; the
        calls of :meth:`json` that follow find them (and count them as computed)."""
        unique = {j[1]: j for j in reversed(jobs)}  # two jobs with one key (same computation): once
        todo = [
            j
            for j in jobs
            if unique[j[1]] is j and j[1] not in self.fresh and self._stored(j[0], j[1]) is None
        ]
        if not todo:
            return
        bar = _bar(len(todo), "analyses", quiet)
        if workers > 1 and len(todo) > 1:
            from concurrent.futures import as_completed

            with worker_pool(min(workers, len(todo))) as pool:
                futures = {pool.submit(fn, *args): (label, key) for label, key, fn, args in todo}
                for fut in as_completed(futures):
                    self._store(*futures[fut], fut.result())
                    if bar is not None:
                        bar.update(1)
        else:
            for label, key, fn, args in todo:
                self._store(label, key, fn(*args))
                if bar is not None:
                    bar.update(1)
        if bar is not None:
            bar.close()

    def _store(self, label, key, value):
        write_atomic(
            self._json_path(label, key),
            json.dumps({"cache_key": key, "value": value}, default=_jsonable),
        )
        self.fresh.add(key)
        self.log(f"computed {label}")

    def json(self, label, key, compute):
        """An analysis's value (JSON), from the cache or computed."""
        self.used.add(key)
        if key in self.fresh:  # computed by prefetch in this run
            self.misses += 1
            return json.loads(self._json_path(label, key).read_text())["value"]
        stored = self._stored(label, key)
        if stored is not None:
            self.hits += 1
            self.log(f"reused {label} ({self._json_path(label, key).name})")
            return stored[0]
        self.misses += 1
        value = compute()
        self._store(label, key, value)
        return value

    def pages(self, key, out: Path):
        """What the figures, viewers and animations of ``key`` are (the dict
        :meth:`store_pages` stored), when every file is in ``out`` as it was written; else
        None (they must be drawn)."""
        path = self.folder / PAGES_MANIFEST
        if self.force or not path.exists():
            return None
        try:
            stored = json.loads(path.read_text())
            if stored["key"] != key:
                return None
            for name, digest in stored["files"].items():
                if _digest(out / name) != digest:
                    self.log(f"{name}: missing or changed, drawing the figures again")
                    return None
            made = stored["made"]
        except (ValueError, OSError, KeyError, TypeError, AttributeError) as exc:
            self.log(f"cache {path.name}: unreadable ({exc}), drawing the figures again")
            return None
        self.log(f"reused the figures, viewers and animations ({len(stored['files'])} files)")
        return made

    def store_pages(self, key, out: Path, made: dict, files: list[str]) -> None:
        """Record that ``files`` (relative to ``out``) are what ``key``'s inputs draw."""
        write_atomic(
            self.folder / PAGES_MANIFEST,
            json.dumps(
                {"key": key, "made": made, "files": {f: _digest(out / f) for f in files}},
                indent=1,
            ),
        )


#: The record of the drawn files in the cache folder: a rerun whose runs and numbers are
#: the ones the files were drawn from (and whose code is the same) reuses them.
PAGES_MANIFEST = "pages.manifest"


def _digest(path: Path) -> str | None:
    """The SHA-256 of a file's bytes, None when it cannot be read."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def _mujoco_verdict(cfg, ctrl, name, duration) -> dict:
    r = simulate(
        cfg, ctrl, duration, SCENARIOS[name].perturbations, 0, scenario=name, engine="mujoco"
    )
    return {
        "status": r.status,
        "ended_s": float(r.t[-1]),
        "max_tracking_error_rad": float(np.nanmax(np.abs(r.tracking_error))),
    }


def _poincare(cfg, ctrl, m) -> dict:
    from ..sim import MassChange

    plant = MassChange(0.0, 1.0 + m).apply(cfg.robot) if m else None
    P = StrideMap(cfg, ctrl, plant=plant, workers=1)  # the jobs share the cores as processes
    return analyze(P, P.initial_guess()).to_dict()


#: The margins at the paper's point, which its claims are about: the push at t = 3 s in
#: the scenarios' direction, the noise of seed 0 (runs of 20 s).
PAPER_POINT: dict = {**_PAPER_POINT, "seed": 0, "duration": 20.0}


def _margin_search(cfg, ctrl, quantity) -> dict:
    """One margin at the paper's point (:data:`PAPER_POINT`; the jobs share the cores as
    processes, so one thread each)."""
    return margin(cfg, ctrl, quantity, workers=1, **PAPER_POINT).to_dict()


def _phase_margin(cfg, ctrl, kind) -> dict:
    """The push margin of ``kind`` over the gait cycle, both signs (the defaults of
    :func:`fuzzyquad.stability.margin`: 16 onsets)."""
    return margin(cfg, ctrl, "push", kind=kind, workers=1).to_dict()


def _seed_margin(cfg, ctrl) -> dict:
    """The noise margin over 20 seeds (the defaults of :func:`fuzzyquad.stability.margin`)."""
    return margin(cfg, ctrl, "noise", workers=1).to_dict()


def _bar(total, desc, quiet):
    if quiet:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False)


def reproduce(
    out="fuzzyquad-report",
    *,
    quick: bool = False,
    force: bool = False,
    quiet: bool = False,
    mujoco: bool = True,
    workers: int | None = None,
) -> dict:
    """Run the whole study into ``out``; returns the numbers written to ``results.json``.

    ``quick`` shortens every run to 4 s and skips the margins and MuJoCo (a smoke test).
    ``workers``: processes for the analyses (MuJoCo verdicts, Poincare analyses, the twelve
    margin searches), default the usable local cores; 1 computes them in this process.
    """
    from . import html as report_html

    t_start = time.perf_counter()
    workers = check_workers(workers)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    log = _Log(quiet)
    cache = Cache(out / "cache", force, log)
    duration = 4.0 if quick else 20.0
    presets = ("paper",) if quick else ("paper", "rated")
    results: dict[str, Any] = {
        "version": __version__,
        "code": code_identity(),
        "quick": quick,
        "duration_s": duration,
        "scenarios": {},
        "poincare": {},
        "margins": {},
        "phase_margins": {},
        "seed_margins": {},
        "mujoco": {},
    }
    runs = {}
    # (label, cache key, function, arguments): computed together on the local cores
    analyses: list[tuple[str, str, Callable[..., dict], tuple]] = []
    # ---------------------------------------------------------------- scenarios
    jobs: list[tuple[str, ...]] = [
        (p, name, c) for p in presets for name in SCENARIOS for c in CONTROLLERS
    ]
    bar = _bar(len(jobs), "scenarios", quiet)
    for preset, name, ctrl in jobs:
        cfg = load_config(preset)
        sc = SCENARIOS[name]
        key = cache_key(
            "run",
            config=cfg.to_dict(),
            controller=ctrl,
            perturbations=sc.perturbations,
            seed=0,
            duration=duration,
            engine="native",
            scenario=name,
        )
        # the paper's runs feed figures and viewers (every 20th sample: 50 Hz); the rated ones only numbers
        s, r = cache.run(
            f"{preset} {name} {ctrl}",
            key,
            functools.partial(simulate, cfg, ctrl, duration, sc.perturbations, 0, scenario=name),
            keep_every=20 if preset == "paper" else 200,
        )
        runs[preset, name, ctrl] = r
        results["scenarios"][f"{preset}/{name}/{ctrl}"] = {
            "preset": preset,
            "scenario": name,
            "controller": ctrl,
            "status": s["status"],
            "ended_s": s["duration_s"],
            "paper_outcome": sc.paper_outcome if ctrl == sc.controller else None,
            "max_tracking_error_rad": s["max_tracking_error_rad"],
            "min_normal_force_N": s["min_normal_force_N"],
            "zmp_margin_min_m": s["zmp_margin_min_m"],
            "peak_voltage_V": max(s["peak_voltage_V"].values()),
            "com_x_end_m": s["com_x_end_m"],
        }
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    if mujoco and not quick:
        import importlib.util

        if importlib.util.find_spec("mujoco") is None:  # an optional extra
            mujoco = False
            results["mujoco_unavailable"] = (
                'MuJoCo is not installed: pip install "fuzzyquad[mujoco]"'
            )
            log("MuJoCo verdicts skipped: " + results["mujoco_unavailable"])
    if mujoco and not quick:
        from importlib.metadata import version

        from ..sim.mujoco_engine import MujocoOptions

        mujoco_version = version("mujoco")
        cfg = load_config("paper")
        jobs = [(name, c) for name in SCENARIOS for c in CONTROLLERS]
        keys = {
            (name, ctrl): cache_key(
                "mujoco-verdict",
                config=cfg.to_dict(),
                controller=ctrl,
                perturbations=SCENARIOS[name].perturbations,
                seed=0,
                duration=duration,
                options=MujocoOptions(),
                mujoco=mujoco_version,
            )
            for name, ctrl in jobs
        }
        analyses += [
            (
                f"mujoco {name} {ctrl}",
                keys[name, ctrl],
                _mujoco_verdict,
                (cfg, ctrl, name, duration),
            )
            for name, ctrl in jobs
        ]
    # ---------------------------------------------------------------- Poincare
    cases = [(ctrl, m) for ctrl in CONTROLLERS for m in (0.0, 0.42)]
    paper = load_config("paper")
    poincare_keys = {
        (ctrl, m): cache_key("poincare", config=paper.to_dict(), controller=ctrl, mass=m)
        for ctrl, m in cases
    }
    analyses += [
        (f"poincare {ctrl} {m:g}", poincare_keys[ctrl, m], _poincare, (paper, ctrl, m))
        for ctrl, m in cases
    ]
    # ---------------------------------------------------------------- margins
    margin_presets: tuple[str, ...] = ("paper", "rated") if not quick else ()
    searches = [(p, c, q) for p in margin_presets for c in CONTROLLERS for q in QUANTITIES]
    margin_keys = {
        (p, c, q): cache_key(
            "margin-search",
            config=load_config(p).to_dict(),
            controller=c,
            quantity=q,
            **PAPER_POINT,
        )
        for p, c, q in searches
    }
    phase_jobs = [(p, c, k) for p in margin_presets for c in CONTROLLERS for k in PUSH_KINDS]
    phase_keys = {
        (p, c, k): cache_key(
            "phase-margin", config=load_config(p).to_dict(), controller=c, push_kind=k
        )
        for p, c, k in phase_jobs
    }
    seed_jobs = [(p, c) for p in margin_presets for c in CONTROLLERS]
    seed_keys = {
        (p, c): cache_key("seed-margin", config=load_config(p).to_dict(), controller=c)
        for p, c in seed_jobs
    }
    # the longest first (the seeds' 20 s runs, the mass searches with their stride maps),
    # so that the pool packs well
    analyses = (
        [
            (f"noise margin {p} {c} (20 seeds)", seed_keys[p, c], _seed_margin, (load_config(p), c))
            for p, c in seed_jobs
        ]
        + [
            (f"margin {p} {c} {q}", margin_keys[p, c, q], _margin_search, (load_config(p), c, q))
            for p, c, q in sorted(searches, key=lambda j: j[2] != "mass")
        ]
        + [
            (
                f"{k} push margin {p} {c} (16 phases)",
                phase_keys[p, c, k],
                _phase_margin,
                (load_config(p), c, k),
            )
            for p, c, k in phase_jobs
        ]
        + analyses
    )
    cache.prefetch(analyses, workers, quiet)
    if mujoco and not quick:
        for name, ctrl in jobs:
            results["mujoco"][f"paper/{name}/{ctrl}"] = cache.json(
                f"mujoco {name} {ctrl}",
                keys[name, ctrl],
                lambda name=name, ctrl=ctrl: _mujoco_verdict(cfg, ctrl, name, duration),
            )
    for ctrl, m in cases:
        results["poincare"][f"paper/{ctrl}/mass+{m:g}"] = cache.json(
            f"poincare {ctrl} {m:g}",
            poincare_keys[ctrl, m],
            lambda ctrl=ctrl, m=m: _poincare(paper, ctrl, m),
        )
    for preset in margin_presets:
        for ctrl in CONTROLLERS:
            results["margins"][f"{preset}/{ctrl}"] = {
                "controller": ctrl,
                "config": preset,
                **{
                    q: cache.json(
                        f"margin {preset} {ctrl} {q}",
                        margin_keys[preset, ctrl, q],
                        lambda q=q, ctrl=ctrl, preset=preset: _margin_search(
                            load_config(preset), ctrl, q
                        ),
                    )
                    for q in QUANTITIES
                },
            }
            for k in PUSH_KINDS:
                results["phase_margins"][f"{preset}/{ctrl}/{k}"] = cache.json(
                    f"{k} push margin {preset} {ctrl} (16 phases)",
                    phase_keys[preset, ctrl, k],
                    lambda k=k, ctrl=ctrl, preset=preset: _phase_margin(
                        load_config(preset), ctrl, k
                    ),
                )
            results["seed_margins"][f"{preset}/{ctrl}"] = cache.json(
                f"noise margin {preset} {ctrl} (20 seeds)",
                seed_keys[preset, ctrl],
                lambda ctrl=ctrl, preset=preset: _seed_margin(load_config(preset), ctrl),
            )
    # ---------------------------------------------------------------- figures and pages
    failing = _failing_run(cache, duration)
    # the drawn files follow from the numbers, the runs (by their keys) and the code
    pages_key = cache_key("pages", results=results, runs=sorted(cache.used))
    made = cache.pages(pages_key, out)
    if made is None:
        made = {
            "figures": _figures(out, runs, results, quiet),
            "viewers": _viewers(out, runs),
            "animations": _animations(out, runs, failing),
        }
        files = [f["file"] for f in made["figures"].values()]
        files += list(made["viewers"].values())
        files += [f for a in made["animations"].values() for f in a["files"]]
        cache.store_pages(pages_key, out, made, files)
    results.update(made)
    results["cache"] = {"reused": cache.hits, "computed": cache.misses}
    results["wall_s"] = time.perf_counter() - t_start
    write_atomic(out / "results.json", json.dumps(results, indent=1, default=_jsonable))
    write_atomic(out / "results.csv", _csv(results))
    write_atomic(out / "index.html", report_html.render(results, runs))
    write_atomic(out / "log.txt", "\n".join(log.lines) + "\n")
    return results


def _viewers(out: Path, runs) -> dict:
    """One browser viewer per scenario run of the `paper` preset."""
    from .viewer import write_viewer

    folder = out / "viewer"
    folder.mkdir(exist_ok=True)
    made = {}
    for (preset, name, ctrl), r in runs.items():
        if preset != "paper":
            continue
        path = write_viewer(
            r, folder / f"{name}_{ctrl}.html", fps=25.0
        )  # 50 Hz records: every other row
        made[f"{preset}/{name}/{ctrl}"] = str(path.relative_to(out))
    return made


def _failing_run(cache, duration):
    """The run of Fig 17's analogue: the nominal walk pushed by 300 N m, beyond the margin."""
    from ..sim import TorquePulse

    cfg = load_config("paper")
    push = (TorquePulse(min(3.0, duration / 2), 0.15, 300.0),)
    key = cache_key(
        "run",
        config=cfg.to_dict(),
        controller="fuzzy",
        perturbations=push,
        seed=0,
        duration=duration,
        engine="native",
    )
    _, failing = cache.run(
        "paper push-300 fuzzy",
        key,
        lambda: simulate(cfg, "fuzzy", duration, push, 0, scenario="push-300"),
        keep_every=1,
    )
    return failing


def _animations(out: Path, runs, failing) -> dict:
    """Fig 10 (the nominal walk) and an analogue of Fig 17 (``failing``: a run that fails),
    as GIFs (and MP4 with ffmpeg)."""
    from .animation import animate

    made = {}
    for name, r, fps in (
        ("fig10_walk", runs["paper", "nominal", "fuzzy"], 5.0),
        ("fig17_failure", failing, 10.0),
    ):
        files = animate(r, out / f"{name}.gif", fps=fps)
        made[name] = {
            "files": [f.name for f in files],
            "status": r.status,
            "ended_s": float(r.t[-1]),
        }
    return made


def _csv(results) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["kind", "preset", "scenario", "controller", "quantity", "value"])
    for row in results["scenarios"].values():
        for q in (
            "status",
            "ended_s",
            "max_tracking_error_rad",
            "min_normal_force_N",
            "peak_voltage_V",
            "com_x_end_m",
        ):
            w.writerow(["scenario", row["preset"], row["scenario"], row["controller"], q, row[q]])
    for key, p in results["poincare"].items():
        preset, ctrl, mass = key.split("/")
        w.writerow(["poincare", preset, mass, ctrl, "spectral_radius", p["spectral_radius"]])
    for key, m in results["margins"].items():
        preset, ctrl = key.split("/")
        for kind in ("mass", "push", "noise"):
            w.writerow(["margin", preset, kind, ctrl, "survived", m[kind]["survived"]])
            w.writerow(["margin", preset, kind, ctrl, "failed", m[kind]["failed"]])
    for key, m in results["phase_margins"].items():
        preset, ctrl, kind = key.split("/")
        w.writerow(["phase margin", preset, f"push {kind}", ctrl, "margin", m["margin"]])
        w.writerow(["phase margin", preset, f"push {kind}", ctrl, "worst_phase", m["worst_phase"]])
        w.writerow(["phase margin", preset, f"push {kind}", ctrl, "monotone", m["monotone"]])
    for key, m in results["seed_margins"].items():
        preset, ctrl = key.split("/")
        w.writerow(["seed margin", preset, "noise", ctrl, "margin", m["margin"]])
        w.writerow(["seed margin", preset, "noise", ctrl, "survivors", m["survivors"]])
    return buf.getvalue()


def _figures(out: Path, runs, results, quiet) -> dict:
    """Every figure as PNG beside index.html; returns {name: (file, caption)}."""
    from ..control import FuzzyBank, GaitPlan
    from . import figures as F
    from . import paper_figures as PF
    from . import schematics as SC
    from . import stability as S

    plt = F._plt()
    cfg = load_config("paper")
    robot = cfg.robot
    nominal = [runs["paper", "nominal", c] for c in CONTROLLERS]
    made = {}

    def save(name, fig, caption):
        write_atomic(out / f"{name}.png", lambda fh: fig.savefig(fh, format="png", dpi=80))
        plt.close(fig)
        made[name] = {"file": f"{name}.png", "caption": caption}

    def save_schematic(name, fig, caption):
        # with the drawing's data in the PNG, as in the docs (schematics.read_drawing_data)
        SC.save_drawing(fig, out / f"{name}.png", dpi=80)
        plt.close(fig)
        made[name] = {"file": f"{name}.png", "caption": caption}

    bar = _bar(18, "figures", quiet)

    def tick():
        if bar is not None:
            bar.update(1)

    save_schematic(
        "fig01_robot",
        SC.plot_robot_schematic(cfg),
        "Fig 1: the robot drawn from the model at the gait's starting stance (body pitched "
        "so that th9 shows): links 1-9, the motors' joints, feet A-D, the rear hip (x_h, y_h) "
        "and each angle's zero reference, positive sense and value.",
    )
    tick()
    save(
        "fig02_robot_phases",
        PF.plot_robot_phases(robot, nominal[0]),
        "Fig 2: the robot in support, swing and just after an impact (nominal fuzzy walk).",
    )
    tick()
    ax = PF.plot_foot_path(GaitPlan(robot, cfg.gait))
    save("fig03_foot_path", ax.figure, "Fig 3: the planned path of a swing foot (eqs 16-21).")
    tick()
    save_schematic(
        "fig04_block_diagram",
        SC.plot_block_diagram(cfg),
        "Fig 4: the controller as the simulation runs it, one control sample: planner, "
        "fuzzy bank, backstepping law, constraint-consistent inverse dynamics and the "
        "internal-force QP, hold, motors, plant, sensing and leg odometry, each block with "
        "the functions that implement it.",
    )
    tick()
    save(
        "fig05_memberships",
        PF.plot_memberships(FuzzyBank(cfg.fuzzy)),
        "Fig 5 (not printed in the paper): the membership functions in use.",
    )
    tick()
    save(
        "fig06_gains",
        F.plot_gains(nominal),
        "Fig 6: k18 and k28 of both controllers, nominal walk.",
    )
    tick()
    save("fig07_tracking", F.plot_tracking(nominal), "Fig 7: tracking of th3-th6, nominal walk.")
    tick()
    save("fig08a_com", F.plot_com(nominal), "Fig 8a: horizontal position of the CoM.")
    tick()
    save("fig08b_feet", F.plot_feet(nominal[0]), "Fig 8b: the feet along x.")
    tick()
    save(
        "fig09_angular_velocities",
        PF.plot_angular_velocities(nominal[0]),
        "Fig 9: angular velocities.",
    )
    tick()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, angle in zip(axes, (1, 4)):
        S.plot_phase_plane(nominal[0], angle, ax)
    fig.tight_layout()
    save("fig11_phase_planes", fig, "Fig 11: phase planes of th1 and th4, the first cycle dashed.")
    tick()
    for name, key, title in (
        ("fig12_eigenvalues", "paper/fuzzy/mass+0", "nominal gait (paper Fig. 12)"),
        ("fig14_eigenvalues_mass42", "paper/fuzzy/mass+0.42", "+42% body mass (paper Fig. 14)"),
    ):
        eig = np.array([complex(re, im) for re, im in results["poincare"][key]["eigenvalues"]])
        ax = S.plot_eigenvalues(eig, title=f"Stride-map eigenvalues, {title}")
        save(
            name,
            ax.figure,
            f"{title}: eigenvalues of the stride map with the unit circle; the paper's nominal "
            "list as squares.",
        )
        tick()
    ax = S.plot_eigenvalues(
        np.array(
            [complex(re, im) for re, im in results["poincare"]["paper/fuzzy/mass+0"]["eigenvalues"]]
        ),
        title="Stride-map eigenvalues after a 210 N m push (paper Fig. 16)",
    )
    save(
        "fig16_eigenvalues_push210",
        ax.figure,
        "Fig 16: a push is transient: the gait's map and its eigenvalues "
        "are the nominal ones (the walk returns to the same fixed point).",
    )
    tick()
    for name, scen, fig_no in (
        ("fig13_zmp_mass40", "mass-40", 13),
        ("fig15_zmp_push200", "push-200", 15),
    ):
        ax = S.plot_zmp_support(runs["paper", scen, "fuzzy"])
        save(
            name,
            ax.figure,
            f"Fig {fig_no}: ZMP by its two routes with the support interval, {scen}, fuzzy.",
        )
        tick()
    save(
        "fig18_noise",
        PF.plot_noise(runs["paper", "noise-8", "fuzzy"]),
        "Fig 18: th1 tracking and the ZMP under 8% sensor noise, fuzzy.",
    )
    tick()
    save(
        "fig19_baseline",
        PF.plot_baseline(
            [
                runs["paper", n, "backstepping"]
                for n in ("baseline-mass-10", "baseline-push-50", "baseline-noise-8")
            ]
        ),
        "Fig 19: fixed-gain backstepping under +10% mass, 50 N m and 8% noise.",
    )
    tick()
    if results["margins"]:
        m = {tuple(k.split("/")): v for k, v in results["margins"].items()}
        save(
            "margins",
            PF.plot_margins(m),
            "Margins of both controllers on both presets beside the paper's "
            "numbers (bars: survived here; triangles: the paper).",
        )
    if results["phase_margins"]:
        from .stability import plot_push_by_phase

        m = {tuple(k.split("/")): v for k, v in results["phase_margins"].items()}
        save(
            "push_by_phase",
            plot_push_by_phase(m),
            "Push thresholds against the onset's gait phase (16 onsets over the third gait "
            "cycle, each run 6 s past its onset), both controllers, both signs (solid: the "
            "scenarios'), a pitch torque on the body and a horizontal force at the rear hip; "
            "the paper's 200 and 210 N m dashed; ringed points failed below their bracket.",
        )
    if bar is not None:
        bar.close()
    return made
