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


def _resolve(package: list[str], node) -> list[list[str]]:
    """The modules an import statement names, as dotted parts, relative imports resolved
    against ``package`` (the parts of the package the importing file belongs to)."""
    if isinstance(node, ast.Import):
        return [a.name.split(".") for a in node.names]
    if node.level > len(package):
        raise AssertionError(f"line {node.lineno}: an import beyond the top package")
    base = package[: len(package) - node.level + 1] if node.level else []
    if node.module:  # `from .x import name`: the module x (a submodule name shares its top part)
        return [base + node.module.split(".")]
    return [base + [a.name] for a in node.names]  # `from . import model`: the module model


def _imports(source: str, rel: tuple[str, ...]):
    """``(line, top-level part, inside a function)`` for every fuzzyquad import of a file
    (``rel``: its path under the package, without the suffix), wherever it sits: module
    level, class bodies, ``if`` and ``try`` blocks, function bodies at any depth."""
    package = ["fuzzyquad", *rel[:-1]]  # a package's __init__ belongs to the package itself

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                for target in _resolve(package, child):
                    if target[0] == "fuzzyquad" and len(target) > 1:
                        yield child.lineno, target[1], in_function
            inner = in_function or isinstance(
                child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)
            )
            yield from visit(child, inner)

    yield from visit(ast.parse(source), False)


def _scan(files):
    """Layer violations and the edges seen, over ``(rel, source)`` pairs."""
    violations, seen = [], set()
    for rel, source in files:
        owner = rel[0]
        assert owner in LAYERS, f"{owner}: a new module or package needs its place in LAYERS"
        for line, target, in_function in _imports(source, rel):
            assert target in LAYERS, f"{'/'.join(rel)}.py:{line} imports fuzzyquad.{target}"
            seen.add((owner, target))
            if target == owner or LAYERS[target] <= LAYERS[owner]:
                continue
            if (owner, target) in ALLOWED_UPWARD and in_function:
                continue
            where = "" if in_function else " at module level"
            violations.append(f"{'/'.join(rel)}.py:{line} imports {target}{where}")
    return violations, seen


def _package_files():
    for path in sorted(SRC.rglob("*.py")):
        yield path.relative_to(SRC).with_suffix("").parts, path.read_text()


def test_layers_import_only_downwards():
    """Every import of every module (function bodies included, relative ones resolved)
    against the layers of docs/design.md; those of ALLOWED_UPWARD only inside a function."""
    violations, seen = _scan(_package_files())
    assert violations == []
    # the scan sees real edges: known downward imports, module-level and lazy ones, and the
    # two allowed upward ones (each inside a function)
    assert {
        ("sim", "control"),
        ("control", "model"),
        ("config", "params"),
        ("cli", "sim"),
        ("cli", "report"),
        *ALLOWED_UPWARD,
    } <= seen


def test_the_layer_scan_finds_upward_imports_wherever_they_sit():
    """The scan on made-up modules: an upward import at module level, inside a function,
    in a method, in a try block, as ``from .. import`` and as ``import fuzzyquad.x`` is each
    found; an allowed one is found when it leaves its function; downward ones pass."""
    files = [
        (("model", "kinematics"), "from .. import params\nfrom ..errors import InputError\n"),
        (("model", "bad1"), "from ..sim import simulate\n"),
        (("model", "bad2"), "def f():\n    from .. import control\n"),
        (("control", "bad3"), "class A:\n    def m(self):\n        import fuzzyquad.sweep.run\n"),
        (("config",), "try:\n    from .report.figures import x\nexcept ImportError:\n    pass\n"),
        (("sim", "result"), "def plot():\n    from ..report import figures\n"),
        (("sim", "bad4"), "from ..report import figures\n"),
        (("sim", "__init__"), "from . import result\nfrom .result import load_result\n"),
    ]
    violations, seen = _scan(files)
    assert violations == [
        "model/bad1.py:1 imports sim at module level",
        "model/bad2.py:2 imports control",
        "control/bad3.py:3 imports sweep",
        "config.py:2 imports report at module level",
        "sim/bad4.py:1 imports report at module level",
    ]
    assert ("sim", "sim") in seen and ("model", "params") in seen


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
        "ForcePulse",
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
        "contact_inconsistent",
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
