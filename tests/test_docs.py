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
