"""docs/tutorial.md runs: every python block, in order, in one namespace."""

from __future__ import annotations

import re
from pathlib import Path

TUTORIAL = Path(__file__).resolve().parents[1] / "docs" / "tutorial.md"


def test_every_code_block_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", TUTORIAL.read_text(), flags=re.S)
    assert len(blocks) >= 7  # robot, parameter, walk, plot, Poincare, margin, perturbation
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for i, block in enumerate(blocks):
        exec(compile(block, f"{TUTORIAL.name} block {i + 1}", "exec"), namespace)
    assert namespace["result"].ok and namespace["an"].spectral_radius < 1
    assert (tmp_path / "tracking.png").stat().st_size > 0 and (
        tmp_path / "nominal_fuzzy.npz"
    ).exists()
    assert namespace["heavy"].total_mass == 58.0
