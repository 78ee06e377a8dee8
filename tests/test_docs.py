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
