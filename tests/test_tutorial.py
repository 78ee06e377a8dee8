"""docs/tutorial.md runs: every python block, in order, in one namespace; and so does the
README's example."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial.md"
README = ROOT / "README.md"


def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


def test_every_code_block_runs(tmp_path, monkeypatch):
    blocks = _python_blocks(TUTORIAL)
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


def test_the_readme_example_runs_and_prints_what_it_says(tmp_path, monkeypatch, capsys):
    """The README's one python block, about ten lines: both controllers walk the 200 N m
    push, and the printed worst tracking errors are the ones its comment shows (the same
    as docs/scenarios.md's push-200 row)."""
    (block,) = _python_blocks(README)
    assert len(block.strip().splitlines()) <= 12
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(block, f"{README.name} example", "exec"), namespace)
    printed = capsys.readouterr().out.split("\n")
    expected = re.search(r"^# (fuzzy .*)$", block, flags=re.M).group(1).split(" / ")
    assert [line for line in printed if line] == expected
    assert namespace["result"].ok and (tmp_path / "push.npz").exists()
