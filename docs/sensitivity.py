"""Which results turn on the verdict's own parameters: docs/sensitivity.md.

The paper's scenarios (both controllers, 20 s, seed 0) and the three margins of both
controllers rerun with each parameter of the verdict and of the contact model at a lower
and a higher value, one at a time, on the `paper` preset:

* native: the violation window (2 ms of 20 ms, 10 ms of 100 ms; default 5 of 50), the
  controller's F_min (1, 10 N; default 5), its friction margin (0.8, 1.0; default 0.9),
  the friction coefficient mu of robot and controller (0.6, 1.0; default 0.8);
* MuJoCo (scenarios only: its margins would take hours): solref's time constant, impratio
  and the foot radius at half and twice their defaults.

    python docs/sensitivity.py            # recompute docs/data/sensitivity.csv (12 min on 2 cores, measured), render
    python docs/sensitivity.py --render   # the page from the committed table
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import fuzzyquad as fq
from fuzzyquad.sim.mujoco_engine import MujocoOptions
from fuzzyquad.stability.margins import PAPER_POINT

HERE = Path(__file__).parent
TABLE = HERE / "data" / "sensitivity.csv"
PAGE = HERE / "sensitivity.md"
CONTROLLERS = ("fuzzy", "backstepping")
#: Distinct runs of the scenarios (baseline-noise-8 is noise-8's run).
SCENARIOS = tuple(name for name in fq.SCENARIOS if name != "baseline-noise-8")
DURATION = 20.0

#: (name, what, overrides of the preset): the native variants, the default first.
NATIVE = (
    ("default", "the defaults", {}),
    (
        "window 2/20 ms",
        "violation window 2 ms of 20 ms",
        {"simulation.violation_time": 0.002, "simulation.violation_window": 0.02},
    ),
    (
        "window 10/100 ms",
        "violation window 10 ms of 100 ms",
        {"simulation.violation_time": 0.01, "simulation.violation_window": 0.1},
    ),
    ("F_min 1 N", "the QP's least normal force 1 N", {"control.min_normal_force": 1.0}),
    ("F_min 10 N", "the QP's least normal force 10 N", {"control.min_normal_force": 10.0}),
    ("margin 0.8", "the QP's friction margin 0.8", {"control.friction_margin": 0.8}),
    ("margin 1.0", "the QP's friction margin 1.0", {"control.friction_margin": 1.0}),
    ("mu 0.6", "friction coefficient 0.6 (robot and controller)", {"contact.friction": 0.6}),
    ("mu 1.0", "friction coefficient 1.0 (robot and controller)", {"contact.friction": 1.0}),
)
_BASE = MujocoOptions()
#: (name, what, MujocoOptions): the MuJoCo variants, the default first.
MUJOCO = (
    ("default", "the defaults", _BASE),
    (
        "solref x0.5",
        f"solref time constant {_BASE.solref[0] / 2:g} s",
        dataclasses.replace(_BASE, solref=(_BASE.solref[0] / 2, _BASE.solref[1])),
    ),
    (
        "solref x2",
        f"solref time constant {_BASE.solref[0] * 2:g} s",
        dataclasses.replace(_BASE, solref=(_BASE.solref[0] * 2, _BASE.solref[1])),
    ),
    (
        "impratio x0.5",
        f"impratio {_BASE.impratio / 2:g}",
        dataclasses.replace(_BASE, impratio=_BASE.impratio / 2),
    ),
    (
        "impratio x2",
        f"impratio {_BASE.impratio * 2:g}",
        dataclasses.replace(_BASE, impratio=_BASE.impratio * 2),
    ),
    (
        "foot x0.5",
        f"foot radius {_BASE.foot_radius / 2 * 1e3:g} mm",
        dataclasses.replace(_BASE, foot_radius=_BASE.foot_radius / 2),
    ),
    (
        "foot x2",
        f"foot radius {_BASE.foot_radius * 2 * 1e3:g} mm",
        dataclasses.replace(_BASE, foot_radius=_BASE.foot_radius * 2),
    ),
)
COLUMNS = ("engine", "variant", "controller", "result", "status", "value", "reason")


def _task(task):
    """One row of the table: a scenario run or a margin."""
    engine, name, controller, result = task
    kind, what = result.split(":", 1)
    cfg = fq.load_config("paper", {n: o for n, _, o in NATIVE}[name] if engine == "native" else {})
    if kind == "scenario":
        sc = fq.sim.scenario.scenario(what)
        options = {n: o for n, _, o in MUJOCO}[name] if engine == "mujoco" else None
        r = fq.simulate(
            cfg,
            controller,
            DURATION,
            sc.perturbations,
            0,
            engine=engine,
            mujoco_options=options,
        )
        return (
            engine,
            name,
            controller,
            result,
            r.status,
            float(r.t[-1]),
            f"{r.status} at t = {r.t[-1]:.3f} s",
        )
    # one bisection at the paper's point, as the table was made (no levels checked below)
    m = fq.stability.margin(cfg, controller, what, **PAPER_POINT, checks=0)
    return (engine, name, controller, result, "", m.survived, m.reason)


def _tasks():
    tasks = []
    for name, _, _ in NATIVE:
        for ctrl in CONTROLLERS:
            tasks += [("native", name, ctrl, f"margin:{q}") for q in ("mass", "push", "noise")]
            tasks += [("native", name, ctrl, f"scenario:{s}") for s in SCENARIOS]
    for name, _, _ in MUJOCO:
        for ctrl in CONTROLLERS:
            tasks += [("mujoco", name, ctrl, f"scenario:{s}") for s in SCENARIOS]
    return tasks


def compute(workers: int) -> None:
    """Every run of the page into docs/data/sensitivity.csv."""
    tasks = _tasks()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        rows = list(pool.map(_task, tasks, chunksize=1))
    TABLE.parent.mkdir(exist_ok=True)
    with TABLE.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for row in rows:
            w.writerow(row)


def read() -> list[dict]:
    with TABLE.open() as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r["value"] = float(r["value"])
    return rows


def _fmt_margin(quantity, value):
    return {"mass": f"+{value:.0%}", "push": f"{value:.0f} N m", "noise": f"{value:.2%}"}[quantity]


def render() -> str:
    rows = read()
    by = {(r["engine"], r["variant"], r["controller"], r["result"]): r for r in rows}
    lines = [
        "# Sensitivity of the verdicts",
        "",
        "Which of the study's results turn on the verdict's own parameters and on the contact "
        "model's? The paper's scenarios (both controllers, 20 s, seed 0; the distinct runs: "
        f"{len(SCENARIOS)} scenarios x 2 controllers) and the three margins of both controllers "
        "(`fq.stability.margin`, bisection as in [stability](stability.md)) rerun on `paper` with "
        "one parameter at a lower and a higher value at a time. Generated by `python "
        "docs/sensitivity.py` (12 minutes on 2 cores; the table is "
        "`docs/data/sensitivity.csv`, and a test reruns some rows); nothing is tuned.",
        "",
        "## Native engine",
        "",
        "| variant | scenarios ok | statuses that change | "
        + " | ".join(f"{q} ({c})" for c in CONTROLLERS for q in ("mass", "push", "noise"))
        + " |",
        "| --- | ---: | --- | " + " | ".join(["---:"] * 6) + " |",
    ]
    default = {
        (r["controller"], r["result"]): r
        for r in rows
        if r["engine"] == "native" and r["variant"] == "default"
    }
    changed_margins, changed_statuses = {}, {}
    for name, what, _ in NATIVE:
        sel = {
            (c, res): by[("native", name, c, res)]
            for c in CONTROLLERS
            for res in (
                [f"scenario:{s}" for s in SCENARIOS]
                + [f"margin:{q}" for q in ("mass", "push", "noise")]
            )
        }
        ok = sum(
            1 for (c, res), r in sel.items() if res.startswith("scenario:") and r["status"] == "ok"
        )
        changes = [
            f"{res.split(':')[1]} ({c}): {default[c, res]['status']} -> {r['status']}"
            for (c, res), r in sel.items()
            if res.startswith("scenario:") and r["status"] != default[c, res]["status"]
        ]
        changed_statuses[name] = changes
        cells = []
        for c in CONTROLLERS:
            for q in ("mass", "push", "noise"):
                r, d = sel[c, f"margin:{q}"], default[c, f"margin:{q}"]
                text = _fmt_margin(q, r["value"])
                if name != "default" and r["value"] != d["value"]:
                    text = f"**{text}**"
                    changed_margins.setdefault(name, []).append(
                        (q, c, d["value"], r["value"], r["reason"])
                    )
                cells.append(text)
        lines.append(
            f"| {what} | {ok} of {2 * len(SCENARIOS)} | {'; '.join(changes) or 'none'} | "
            + " | ".join(cells)
            + " |"
        )
    lines += [
        "",
        "Bold: a margin that differs from the default's (a bisection step is 0.98% of mass, "
        "3.9 N m of push and 0.39% of noise).",
        "",
        "## MuJoCo",
        "",
        "| variant | scenarios ok | statuses that change |",
        "| --- | ---: | --- |",
    ]
    mj_default = {
        (r["controller"], r["result"]): r
        for r in rows
        if r["engine"] == "mujoco" and r["variant"] == "default"
    }
    mj_changes = {}
    for name, what, _ in MUJOCO:
        sel = [r for r in rows if r["engine"] == "mujoco" and r["variant"] == name]
        ok = sum(1 for r in sel if r["status"] == "ok")
        changes = [
            f"{r['result'].split(':')[1]} ({r['controller']}): "
            f"{mj_default[r['controller'], r['result']]['status']} -> {r['status']}"
            for r in sel
            if r["status"] != mj_default[r["controller"], r["result"]]["status"]
        ]
        mj_changes[name] = changes
        lines.append(f"| {what} | {ok} of {len(sel)} | {'; '.join(changes) or 'none'} |")
    lines += ["", "## What turns on what", ""]
    for name, what, _ in NATIVE[1:]:
        parts = []
        if changed_statuses[name]:
            n = len(changed_statuses[name])
            parts.append(
                f"{n} scenario status{'es' if n > 1 else ''} change{'s' if n == 1 else ''}"
            )
        for q, c, d, v, reason in changed_margins.get(name, []):
            parts.append(
                f"the {q} margin of {c} moves from {_fmt_margin(q, d)} to {_fmt_margin(q, v)} "
                f"(its first failure: {reason})"
            )
        lines.append(f"- {what}: " + ("; ".join(parts) if parts else "no result changes") + ".")
    for name, what, _ in MUJOCO[1:]:
        n = len(mj_changes[name])
        lines.append(
            f"- MuJoCo, {what}: "
            + (
                f"{n} scenario status{'es' if n > 1 else ''} change{'s' if n == 1 else ''}."
                if n
                else "no scenario status changes."
            )
        )
    stable = [
        f"{q} ({c})"
        for c in CONTROLLERS
        for q in ("mass", "push", "noise")
        if not any(
            (q, c) == (mq, mc) for changes in changed_margins.values() for mq, mc, *_ in changes
        )
    ]
    lines.append(
        "- Margins that no variant moves: " + (", ".join(stable) if stable else "none") + "."
    )
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--render", action="store_true", help="render the page from the committed table")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = p.parse_args()
    if not args.render:
        compute(args.workers)
    PAGE.write_text(render())


if __name__ == "__main__":
    main()
