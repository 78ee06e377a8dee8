"""The generated docs follow the model: docs/scenarios.md equals a fresh generation."""

from __future__ import annotations

import importlib.util
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_scenarios_page_is_up_to_date():
    """Every number and sentence of docs/scenarios.md comes from docs/scenarios.py; if the
    model changes, regenerate it (python docs/scenarios.py)."""
    spec = importlib.util.spec_from_file_location("scenarios_page", DOCS / "scenarios.py")
    page = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(page)
    assert page.render() == (DOCS / "scenarios.md").read_text()


def test_stability_page_is_up_to_date():
    """docs/stability.md (the analyses and both controllers' margins, about 35 s) equals a
    fresh generation; regenerate with python docs/stability.py."""
    spec = importlib.util.spec_from_file_location("stability_page", DOCS / "stability.py")
    page = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(page)
    assert page.render(with_figures=False) == (DOCS / "stability.md").read_text()


def test_the_committed_sweep_tables_follow_the_model():
    """docs/stability.md's sweep section is rendered from the studies' tables in docs/data
    (hours of runs, not rerun here); a few of their rows, rerun now, give the same status
    and margins: the mass x push boundary of the rated fuzzy walk at +200%, a noise case
    where the seeds split, and the default membership setting's push margin."""
    from fuzzyquad.sweep import run_case

    page = _stability_page()

    def rerun(name, row, measures):
        params = {k.removeprefix("param:"): v for k, v in row.items() if k.startswith("param:")}
        pert = {k.removeprefix("perturbation:"): v for k, v in row.items() if k.startswith("perturbation:")}
        case = {"case_id": "check", "config": row["config"], "controller": row["controller"],
                "baseline": row["baseline"], "perturbation": pert, "seed": int(row.get("seed") or 0),
                "duration": 20.0, "parameters": params, "measures": measures}
        return run_case(case)

    rows = page._read_sweep("mass-push")
    for mass, push in ((2.0, 220.0), (2.0, 240.0), (2.5, 0.0)):
        row = next(r for r in rows if r["config"] == "rated" and r["controller"] == "fuzzy"
                   and r["perturbation:mass"] == mass and r["perturbation:push"] == push)
        assert rerun("mass-push", row, ["status"])["status"] == row["status"]
    rows = page._read_sweep("noise-monte-carlo")
    split = [r for r in rows if r["controller"] == "fuzzy" and r["perturbation:noise"] == 0.0115]
    for row in (next(r for r in split if r["status"] == "ok"), next(r for r in split if r["status"] != "ok")):
        assert rerun("noise-monte-carlo", row, ["status"])["status"] == row["status"]
    rows = page._read_sweep("membership-ranges")
    row = next(r for r in rows if not r["baseline"] and (r["param:fuzzy.e_max"], r["param:fuzzy.edot_max"],
                                                          r["param:fuzzy.y_small"], r["param:fuzzy.y_big"])
               == (0.1, 1.0, 0.5, 1.0))
    again = rerun("membership-ranges", {k: v for k, v in row.items() if k in (
        "config", "controller", "baseline") or k.startswith("param:")}, ["status", "push_margin"])
    assert again["push_margin"] == row["push_margin"] and again["push_margin_fails"] == row["push_margin_fails"]


def _stability_page():
    spec = importlib.util.spec_from_file_location("stability_page", DOCS / "stability.py")
    page = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(page)
    return page
