"""The command line: the demo's numbers and JSON, export, errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from fuzzyquad.cli import main


def test_demo_json(capsys):
    assert main(["demo", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["total_mass_kg"] == pytest.approx(54.0)
    feet = np.array(list(res["standing_pose"]["foot_positions_m"].values()))
    np.testing.assert_allclose(feet[:, 1], 0.0, atol=1e-12)  # all feet on the ground
    np.testing.assert_allclose(feet[:, 0], [0, 0, 1, 1], atol=1e-12)  # under the hips
    assert 1.0 < res["mass_matrix_condition_number"] < 1e6
    assert sum(res["holding_normal_forces_N"].values()) == pytest.approx(54.0 * 9.81, rel=1e-9)


def test_demo_text_and_module_entry_point():
    out = subprocess.run([sys.executable, "-m", "fuzzyquad", "demo"], capture_output=True, text=True, check=True)
    assert "total mass        : 54.000 kg" in out.stdout and "cond(M)" in out.stdout


def test_export_and_errors(tmp_path, capsys):
    assert main(["export", str(tmp_path / "r.xml")]) == 0
    assert (tmp_path / "r.xml").read_text().startswith("<mujoco")
    assert main(["demo", "--preset", "nope"]) == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err
