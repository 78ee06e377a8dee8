"""The generated docs follow the model: docs/scenarios.md and docs/stability.md against a
fresh generation, sentence for sentence and number by number within what differs
between machines and compiler releases (:func:`page_differences`)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest
from conftest import background_page

import fuzzyquad as fq

DOCS = Path(__file__).resolve().parents[1] / "docs"

#: A number as the pages print it: a sign, digits, decimals, an exponent; not the digits
#: of a name such as k1, th3 or fig02.
_NUMBER = re.compile(r"(?<![A-Za-z_.\d])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
#: Printed in scientific notation below this, a number is at the level of round-off or of
#: the finite differences' noise (residuals, the eigenvalues of the body modes, the two
#: Jacobians' difference, as the page says of them): it differs between CPUs and releases
#: in every digit, and only its smallness is the page's claim.
ROUND_OFF_LEVEL = 1e-5


def _last_place(token: str) -> float:
    """One unit in the last printed digit of ``token`` (of its mantissa, times its exponent)."""
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def page_differences(new: str, old: str) -> list[str]:
    """Where a regenerated page differs from the committed one beyond round-off.

    The text between numbers must be equal. Numbers are compared by value: within one unit
    in their last printed digit (a value on a rounding boundary prints either way, so one
    unit is all a printed digit can tell; a sign of a value below the printed precision,
    -0.0000 against +0.0000, is no difference);
    numbers printed in scientific notation below :data:`ROUND_OFF_LEVEL` must both stay
    there; integers must be equal. Returns the differences, empty when the pages agree.
    """
    texts = [_NUMBER.split(page) for page in (new, old)]
    numbers = [_NUMBER.findall(page) for page in (new, old)]
    if texts[0] != texts[1] or len(numbers[0]) != len(numbers[1]):
        for line_new, line_old in zip(new.splitlines() + [""] * 9999, old.splitlines()):
            if _NUMBER.split(line_new) != _NUMBER.split(line_old):
                return [f"text differs:\n  new: {line_new}\n  old: {line_old}"]
        return ["text differs (lines added or removed)"]
    out = []
    for a, b in zip(*numbers):
        x, y = float(a), float(b)
        if "e" in (a + b).lower() and abs(x) < ROUND_OFF_LEVEL and abs(y) < ROUND_OFF_LEVEL:
            continue
        if not any(c in a + b for c in ".eE"):
            ok = x == y
        else:
            ok = abs(x - y) <= max(_last_place(a), _last_place(b)) * (1 + 1e-9)
        if not ok:
            out.append(f"{a} (new) against {b} (committed)")
    return out


def _page(name: str):
    spec = importlib.util.spec_from_file_location(f"{name}_page", DOCS / f"{name}.py")
    page = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(page)
    return page


def test_scenarios_page_is_up_to_date():
    """Every number and sentence of docs/scenarios.md comes from docs/scenarios.py; if the
    model changes, regenerate it (python docs/scenarios.py). Rendered in the background
    after the stability page (conftest.background_page), on the core the suite leaves idle."""
    new = background_page("scenarios") or _page("scenarios").render()
    differences = page_differences(new, (DOCS / "scenarios.md").read_text())
    assert not differences, "docs/scenarios.md is stale (python docs/scenarios.py):\n" + "\n".join(
        differences[:10]
    )


def test_stability_page_is_up_to_date():
    """docs/stability.md (the analyses and both controllers' margins, about 35 s) against
    a fresh generation; regenerate with python docs/stability.py. The generation runs in a
    process of its own from the start of the suite, on the core the suite leaves idle
    (conftest.background_page)."""
    new = background_page("stability") or _page("stability").render(with_figures=False)
    differences = page_differences(new, (DOCS / "stability.md").read_text())
    assert not differences, "docs/stability.md is stale (python docs/stability.py):\n" + "\n".join(
        differences[:10]
    )


@pytest.mark.parametrize(
    ("new", "old"),
    [
        (
            "eigenvalues -0.1901+0.5576j, -0.0000",
            "eigenvalues -0.1901+0.5576j, +0.0000",
        ),  # sign below the precision
        ("radius 0.170284", "radius 0.170285"),  # a value on a rounding boundary
        ("the other six 8.3e-10, 1.4e-10", "the other six 2.1e-09, 6.0e-11"),  # round-off level
        ("k1 up to 300 1/s, Fig 14", "k1 up to 300 1/s, Fig 14"),
    ],
)
def test_page_comparison_tolerates_round_off(new, old):
    assert page_differences(new, old) == []


@pytest.mark.parametrize(
    ("new", "old"),
    [
        ("radius 0.170284", "radius 0.170286"),  # two units: the model moved
        ("survived 4.57, failed 4.58", "survived 4.55, failed 4.58"),
        ("fails 0.42: reproduced", "fails 0.42: not reproduced"),  # a verdict
        ("23 touchdowns", "24 touchdowns"),  # a count
        ("differ by 2.9e-05", "differ by 2.9e-06"),  # above the round-off level: compared
        ("the other six 8.3e-10", "the other six 8.3e-04"),
        ("fuzzy | ok |", "fuzzy | foot_lifted |"),
        ("+0.1533+0.0740j", "+0.1533-0.0740j"),  # a conjugate's sign
    ],
)
def test_page_comparison_finds_a_change(new, old):
    assert page_differences(new, old) != []


def test_sensing_page_is_up_to_date_and_its_runs_follow_the_model():
    """docs/sensing.md is the rendering of docs/data/sensing-runs.json and of the sampled
    loop (python docs/sensing.py --render); the runs themselves (two minutes: python
    docs/sensing.py) are spot-checked here: the `rated` walk with its sensors, and the
    8% walks with the Kalman filter on both engines, rerun now, give the recorded status,
    end and errors (printed to three digits)."""
    page = _page("sensing")
    differences = page_differences(
        page.render(with_figures=False), (DOCS / "sensing.md").read_text()
    )
    assert not differences, "docs/sensing.md is stale (python docs/sensing.py):\n" + "\n".join(
        differences[:10]
    )
    recorded = page.read_runs()
    configs = page.run_configs()
    for key in ("preset/fuzzy", "native/kalman/fuzzy", "mujoco/kalman/backstepping"):
        fresh = page._simulate(*configs[key])
        old = recorded[tuple(key.split("/"))]
        assert fresh["status"] == old["status"], key
        for name in ("ended", "rms", "max", "angle", "rate", "limited"):
            assert fresh[name] == pytest.approx(old[name], rel=2e-3, abs=1e-9), (key, name)


def test_the_committed_phase_margins_follow_the_model():
    """docs/stability.md's push margins over the gait cycle come from
    docs/data/push-margin-by-phase.csv (about 4 minutes to recompute: python
    docs/stability.py --phase-margins); every preset, controller, kind, sign and onset is
    there, and the worst torque point of each robot and controller and the worst force
    point on `paper`, rerun now, survive their threshold and fail at their smallest
    failing level for the recorded reason; where the point is a pocket (a level checked
    below the bracket failed), the bracket's lower end survives too."""
    page = _page("stability")
    rows = page.read_phase_margins()
    assert (
        len(rows) == 2 * 2 * 2 * 2 * page.PHASES
    )  # presets x controllers x kinds x signs x onsets
    pulses = {"torque": fq.TorquePulse, "force": fq.ForcePulse}
    cases = [
        (c, k, ctrl)
        for c in ("paper", "rated")
        for ctrl in ("fuzzy", "backstepping")
        for k in ("torque",)
    ]
    cases.append(("paper", "force", "fuzzy"))
    for config, kind, ctrl in cases:
        sel = [
            r
            for r in rows
            if r["config"] == config and r["controller"] == ctrl and r["kind"] == kind
        ]
        worst = min(sel, key=lambda r: r["threshold"])
        end = worst["onset"] + 6.0

        def run(level, worst=worst, end=end, config=config, ctrl=ctrl, kind=kind):
            pulse = [pulses[kind](worst["onset"], 0.15, worst["sign"] * level)] if level else []
            return fq.simulate(config, ctrl, end, pulse)

        assert run(worst["threshold"]).ok
        failed = run(worst["failed"])
        assert f"{failed.status} at t = {failed.t[-1]:.3f} s" == worst["reason"]
        if not worst["monotone"]:
            assert run(worst["survived"]).ok


def test_the_committed_seed_margins_follow_the_model():
    """docs/stability.md's noise margins over seeds come from
    docs/data/noise-margin-by-seed.csv (about 6 minutes: python docs/stability.py
    --seed-margins); every preset, controller and seed is there, and the seed that sets
    each margin, rerun now, survives its bracket's lower end and fails at its upper end
    for the recorded reason."""
    import math

    page = _page("stability")
    rows = page.read_seed_margins()
    assert len(rows) == 2 * 2 * page.SEEDS
    for config in ("paper", "rated"):
        for ctrl in ("fuzzy", "backstepping"):
            sel = [r for r in rows if r["config"] == config and r["controller"] == ctrl]
            assert sorted(r["seed"] for r in sel) == list(range(page.SEEDS))
    # one rerun per robot (the fuzzy gains): the seed at the margin
    for config in ("paper", "rated"):
        sel = [r for r in rows if r["config"] == config and r["controller"] == "fuzzy"]
        ranked = sorted(sel, key=lambda r: r["threshold"], reverse=True)
        at = ranked[max(math.ceil(page.FRACTION * len(sel) - 1e-9), 1) - 1]
        if not at["monotone"] or at["failed"] is None:
            continue
        ok = fq.simulate(config, "fuzzy", 20.0, [fq.SensorNoise(at["survived"])], at["seed"])
        assert ok.ok, (config, at)
        failed = fq.simulate(config, "fuzzy", 20.0, [fq.SensorNoise(at["failed"])], at["seed"])
        assert f"{failed.status} at t = {failed.t[-1]:.3f} s" == at["reason"]


def test_the_sensitivity_page_follows_its_table_and_the_model():
    """docs/sensitivity.md is rendered from docs/data/sensitivity.csv (12 minutes
    of runs: python docs/sensitivity.py); the page is the table's, every variant and
    result is in the table, and a row of each kind, rerun now, gives the recorded result:
    a scenario on each engine under a changed parameter and a margin whose variant moves
    it (the noise margin with the window 2/20 ms, a cheap one)."""
    page = _page("sensitivity")
    rows = page.read()
    assert (DOCS / "sensitivity.md").read_text() == page.render()
    assert len(rows) == len(page._tasks())
    assert {
        tuple(r[c] for c in ("engine", "variant", "controller", "result")) for r in rows
    } == set(page._tasks())
    by = {tuple(r[c] for c in ("engine", "variant", "controller", "result")): r for r in rows}
    for key in (
        ("native", "mu 0.6", "fuzzy", "scenario:push-210"),
        ("mujoco", "impratio x0.5", "backstepping", "scenario:noise-8"),
        ("native", "window 2/20 ms", "fuzzy", "margin:noise"),
    ):
        _, _, _, _, status, value, reason = page._task(key)
        assert (status, value, reason) == (by[key]["status"], by[key]["value"], by[key]["reason"])


def test_the_committed_sweep_tables_follow_the_model():
    """docs/stability.md's sweep section is rendered from the studies' tables in docs/data
    (about 20 minutes of runs, not rerun here); a few of their rows, rerun now under the
    default rules they were computed with, give the same status and margins: the rated
    fuzzy walk's last surviving push and first failing one at +200% body mass, a noise
    level where the seeds split (one surviving seed, one failing), and the default
    membership setting's push margin."""
    from fuzzyquad.sweep import run_case

    page = _page("stability")

    def rerun(name, row, measures):
        params = {k.removeprefix("param:"): v for k, v in row.items() if k.startswith("param:")}
        pert = {
            k.removeprefix("perturbation:"): v
            for k, v in row.items()
            if k.startswith("perturbation:")
        }
        case = {
            "case_id": "check",
            "config": row["config"],
            "controller": row["controller"],
            "baseline": row["baseline"],
            "perturbation": pert,
            "seed": int(row.get("seed") or 0),
            "duration": 20.0,
            "parameters": params,
            "measures": measures,
        }
        return run_case(case)

    rows = page._read_sweep("mass-push")
    line = sorted(
        (r["perturbation:push"], r)
        for r in rows
        if r["config"] == "rated" and r["controller"] == "fuzzy" and r["perturbation:mass"] == 2.0
    )
    ok = [p for p, r in line if r["status"] == "ok"]
    last_ok = max(ok) if ok else line[0][0]
    after = [p for p, _ in line if p > last_ok]
    for push in [last_ok, *after[:1]]:
        row = next(r for p, r in line if p == push)
        assert rerun("mass-push", row, ["status"])["status"] == row["status"], push
    rows = page._read_sweep("noise-monte-carlo")
    fuzzy = [r for r in rows if r["controller"] == "fuzzy"]
    split = next(
        lv
        for lv in sorted({r["perturbation:noise"] for r in fuzzy})
        if len({r["status"] == "ok" for r in fuzzy if r["perturbation:noise"] == lv}) == 2
    )
    at = [r for r in fuzzy if r["perturbation:noise"] == split]
    for row in (
        next(r for r in at if r["status"] == "ok"),
        next(r for r in at if r["status"] != "ok"),
    ):
        assert rerun("noise-monte-carlo", row, ["status"])["status"] == row["status"]
    rows = page._read_sweep("membership-ranges")
    row = next(
        r
        for r in rows
        if not r["baseline"]
        and (
            r["param:fuzzy.e_max"],
            r["param:fuzzy.edot_max"],
            r["param:fuzzy.y_small"],
            r["param:fuzzy.y_big"],
        )
        == (0.1, 1.0, 0.5, 1.0)
    )
    again = rerun(
        "membership-ranges",
        {
            k: v
            for k, v in row.items()
            if k in ("config", "controller", "baseline") or k.startswith("param:")
        },
        ["status", "push_margin"],
    )
    assert (
        again["push_margin"] == row["push_margin"]
        and again["push_margin_fails"] == row["push_margin_fails"]
    )
