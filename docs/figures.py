"""Regenerate the docs' Figs 1 and 4 (python docs/figures.py): docs/figures/fig1-robot.png,
the robot with its coordinates and angle conventions, and docs/figures/fig4-block-diagram.png,
the controller as the loop runs it, both for the ``paper`` preset.

``tests/test_schematics.py`` checks that the committed figures draw what a fresh generation
draws (by the drawing data each PNG carries, not by its bytes).
"""

from __future__ import annotations

from pathlib import Path

from fuzzyquad.report.schematics import save_schematics

HERE = Path(__file__).parent


def generate(folder=HERE / "figures") -> list[Path]:
    """Write fig1-robot.png and fig4-block-diagram.png into ``folder``; returns the paths."""
    return save_schematics(folder, "paper")


if __name__ == "__main__":
    for path in generate():
        print(
            f"wrote {path.relative_to(HERE.parent) if path.is_relative_to(HERE.parent) else path}"
        )
