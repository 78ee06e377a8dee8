"""The public API and the layering of the package.

The names users and other code rely on (the README, docs/guide.md) must stay where they
are; the package's layers import only downwards: parameters -> model -> control ->
simulation -> report and CLI.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np

import fuzzyquad as fq

SRC = Path(fq.__file__).parent

#: Layer of each top-level module or subpackage (lower numbers sit below).
LAYERS = {
    "errors": 0,
    "_validate": 0,
    "_records": 0,
    "_linalg": 0,
    "_version": 0,
    "_cores": 0,
    "_code": 0,
    "_jit": 0,
    "_files": 0,
    "params": 1,
    "config": 2,
    "model": 3,
    "control": 4,
    "sim": 5,
    "stability": 6,
    "sweep": 6.5,
    "report": 7,
    "cli": 8,
    "bench": 8,
    "__main__": 9,
    "__init__": 9,
}
#: Upward imports made on purpose, inside a function, with the reason.
ALLOWED_UPWARD = {
    (
        "params",
        "model",
    ): "Robot.arrays packs the parameters for the kernels on first use (model.layout.pack)",
    ("sim", "report"): "SimulationResult.plot() draws through the report layer when called",
}


def _imports(path: Path):
    """Top-level fuzzyquad modules (or subpackages) imported anywhere in a file."""
    rel = path.relative_to(SRC).with_suffix("").parts
    package = ["fuzzyquad", *rel[:-1]]  # the package the file belongs to
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                targets = (
                    [base + node.module.split(".")]
                    if node.module
                    else [base + [a.name] for a in node.names]
                )
            else:
                targets = [node.module.split(".")] if node.module else []
        elif isinstance(node, ast.Import):
            targets = [a.name.split(".") for a in node.names]
        else:
            continue
        for target in targets:
            if target[0] == "fuzzyquad" and len(target) > 1:
                yield target[1]


def test_layers_import_only_downwards():
    violations = []
    seen = set()
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC).with_suffix("").parts
        owner = rel[0]
        assert owner in LAYERS, f"{owner}: a new module or package needs its place in LAYERS"
        for target in _imports(path):
            seen.add((owner, target))
            if target not in LAYERS or target == owner:
                continue
            if LAYERS[target] > LAYERS[owner] and (owner, target) not in ALLOWED_UPWARD:
                violations.append(f"{'/'.join(rel)}.py imports {target}")
    assert violations == []
    # the scan sees real edges (it would catch a violation): a few known downward imports
    assert {("sim", "control"), ("control", "model"), ("config", "params"), ("cli", "sim")} <= seen


def test_every_allowed_upward_import_sits_inside_a_function():
    """The exceptions above are lazy (inside a function body), never at module level."""
    for owner, target in ALLOWED_UPWARD:
        files = (
            [SRC / f"{owner}.py"]
            if (SRC / f"{owner}.py").exists()
            else list((SRC / owner).rglob("*.py"))
        )
        for path in files:
            tree = ast.parse(path.read_text())
            for node in tree.body:
                if isinstance(node, ast.ImportFrom) and node.module:
                    assert target not in node.module.split("."), (
                        f"{path.name}: module-level import of {target}"
                    )


def test_public_names():
    for name in (
        "load_robot",
        "load_config",
        "simulate",
        "run_scenario",
        "FuzzyBackstepping",
        "Backstepping",
        "Config",
        "SimulationResult",
        "load_result",
        "SCENARIOS",
        "MassChange",
        "TorquePulse",
        "SensorNoise",
        "ConfigError",
        "InputError",
        "ReachError",
        "SimulationFailed",
        "preset_names",
        "precompile",
    ):
        assert hasattr(fq, name), name
    for name in (
        "mass_matrix",
        "bias_forces",
        "foot_positions",
        "foot_jacobians",
        "center_of_mass",
        "forward_dynamics",
        "impact",
        "standing_pose",
        "holding_voltages",
        "motor_currents",
    ):
        assert callable(getattr(fq.model, name)), name
    assert issubclass(fq.ConfigError, ValueError) and issubclass(fq.InputError, ValueError)
    assert set(fq.sim.STATUS_NAMES) == {
        "ok",
        "fell",
        "slipped",
        "diverged",
        "tracking_lost",
        "unreachable",
        "foot_lifted",
        "control_failed",
    }


def test_public_api_in_use():
    """The user guide's first lines (docs/guide.md), end to end: the numbers are the
    model's (54 kg, feet on the ground, the holding voltages' forces carry the weight to
    1e-9)."""
    robot = fq.load_robot("paper")
    assert robot.total_mass == 54.0
    q = fq.model.standing_pose(robot, height=1.05)
    np.testing.assert_allclose(fq.model.foot_positions(robot, q)[:, 1], 0.0, atol=1e-12)
    _v, forces = fq.model.holding_voltages(robot, q)
    assert abs(forces[:, 1].sum() - 54.0 * 9.81) < 1e-9
    ctrl = fq.FuzzyBackstepping(robot)
    k1, _k2 = ctrl.fuzzy.gains(np.zeros(9), np.zeros(9))
    np.testing.assert_allclose(k1, ctrl.fuzzy.y_big * np.array(ctrl.fuzzy.k1_max))
    r = fq.run_scenario("nominal", duration=0.2)
    assert r.status == "ok" and r.controller == "fuzzy" and r.t.size == 201
    assert fq.run_scenario("baseline-noise-8", duration=0.01).controller == "backstepping"
    # configs and robots compare and hash by value, and pickle
    import pickle

    cfg = fq.load_config("paper")
    assert cfg == fq.load_config("paper") and hash(cfg) == hash(fq.load_config("paper"))
    assert pickle.loads(pickle.dumps(cfg)) == cfg
    assert cfg.with_overrides({"gait.step_length": 0.25}) != cfg
