"""Parameters: presets as printed in the paper, overrides, and clear errors for bad files."""

from __future__ import annotations

import math
import pickle

import pytest

import fuzzyquad as fq
from fuzzyquad.params import Links, Motors


def test_paper_preset_is_table_5_and_table_1(robot):
    # Table 5 of the paper, as printed
    assert robot.links.mass == (3.0, 7.0, 3.0, 7.0, 3.0, 7.0, 7.0, 7.0, 10.0)
    assert robot.links.length == (0.7, 0.5, 0.5, 0.7, 0.7, 0.5, 0.5, 0.7, 1.0)
    assert robot.total_mass == pytest.approx(54.0, rel=1e-15)  # measured 0 (exact sum)
    # uniform rods: I = m l^2 / 12, CoM at mid length (docs/paper-map.md)
    assert robot.links.inertia[8] == pytest.approx(10.0 * 1.0 / 12.0, rel=1e-15)
    assert robot.links.com == (0.5,) * 9
    m = robot.motors
    # Table 1, with J_m read as 0.51 kg cm^2 (docs/paper-map.md)
    assert m.R_a == (5.3,) * 8 and m.K_E == (0.28,) * 8 and m.K_T == (0.48,) * 8
    assert m.B_m == (64e-4,) * 8 and m.J_m == (0.51e-4,) * 8
    assert m.gear_ratio == (10.0,) * 8 and m.V_t == 48.0 and m.saturate is False
    # the derived motor constants (eqs 10-11 reflected through the gear): measured 0; bounds a few ulp
    assert m.armature[0] == pytest.approx(100 * 0.51e-4, rel=1e-15)
    assert m.damping[0] == pytest.approx(100 * (64e-4 + 0.48 * 0.28 / 5.3), rel=1e-15)
    assert m.gain[0] == pytest.approx(10 * 0.48 / 5.3, rel=1e-15)


def test_paper_literal_keeps_printed_rotor_inertia(literal_robot, robot):
    assert literal_robot.motors.J_m == (0.51,) * 8
    assert literal_robot.motors.armature[3] == pytest.approx(51.0, rel=1e-15)  # measured 0
    assert literal_robot.links == robot.links


def test_presets_listed():
    assert {"paper", "paper-literal"} <= set(fq.preset_names())


def test_user_file_with_base_and_overrides(tmp_path):
    path = tmp_path / "heavy.toml"
    path.write_text(
        'base = "paper"\nname = "heavy"\n[links]\nmass = [3, 7, 3, 7, 3, 7, 7, 7, 14]\n'
    )
    r = fq.load_robot(path)
    assert r.name == "heavy" and r.links.mass[8] == 14.0 and r.motors.J_m[0] == 0.51e-4
    r2 = fq.load_robot("paper", overrides={"motor.J_m": 0.51, "contact": {"friction": 0.5}})
    assert r2.motors.J_m == (0.51,) * 8 and r2.contact.friction == 0.5
    r3 = r2.with_overrides({"motor.K_T": [0.4] * 8})
    assert r3.motors.K_T == (0.4,) * 8 and r3.motors.J_m == (0.51,) * 8


def test_round_trip_and_pickle(robot):
    again = fq.robot_from_dict(robot.to_dict())
    assert again.links == robot.links and again.motors == robot.motors
    clone = pickle.loads(pickle.dumps(robot))
    assert clone.links == robot.links and clone.motors == robot.motors


def test_immutable(robot):
    with pytest.raises(AttributeError):
        robot.gravity = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        robot.arrays.W[0, 0] = 1.0


def test_construction_from_code_is_validated():
    with pytest.raises(fq.ConfigError, match=r"links\.mass\[2\]: must be > 0"):
        Links(mass=[1, 1, -1, 1, 1, 1, 1, 1, 1], length=[1] * 9)
    with pytest.raises(fq.ConfigError, match=r"motor\.R_a"):
        Motors(R_a=0.0, K_E=0.1, K_T=0.1, B_m=0.0, J_m=0.0, gear_ratio=10, V_t=48)


PAPER = """
name = "bad"
gravity = 9.81
[links]
mass   = [3.0, 7.0, 3.0, 7.0, 3.0, 7.0, 7.0, 7.0, 10.0]
length = [0.7, 0.5, 0.5, 0.7, 0.7, 0.5, 0.5, 0.7, 1.0]
[motor]
R_a = 5.3
K_E = 0.28
K_T = 0.48
B_m = 64e-4
J_m = 0.51e-4
gear_ratio = 10.0
V_t = 48.0
[contact]
friction = 0.8
"""

# (description, text replacement (old, new) applied to PAPER, expected field in the message)
MALFORMED = [
    (
        "missing key",
        ("mass   = [3.0, 7.0, 3.0, 7.0, 3.0, 7.0, 7.0, 7.0, 10.0]\n", ""),
        r"links\.mass: missing",
    ),
    ("unknown key", ("R_a = 5.3", "R_a = 5.3\nR_b = 1.0"), r"motor\.R_b: unknown key"),
    ("wrong type", ("length = [", 'length = "long" #'), r"links\.length: expected"),
    ("zero mass", ("7.0, 10.0]", "7.0, 0.0]"), r"links\.mass\[8\]: must be > 0"),
    ("negative length", ("0.7, 1.0]", "0.7, -1.0]"), r"links\.length\[8\]: must be > 0"),
    ("NaN", ("R_a = 5.3", "R_a = nan"), r"motor\.R_a: must be finite"),
    ("infinite", ("K_T = 0.48", "K_T = inf"), r"motor\.K_T: must be finite"),
    (
        "inconsistent gear",
        ("gear_ratio = 10.0", 'gear_ratio = 10.0\nW = "1:12"'),
        r"motor\.W: inconsistent gear ratio",
    ),
    ("gear speeds up", ("gear_ratio = 10.0", "gear_ratio = 0.5"), r"motor\.gear_ratio\[0\]"),
    ("wrong count", ("mass   = [3.0, ", "mass   = ["), r"links\.mass: expected 9 values, got 8"),
    ("unknown table", ("[contact]", "[gait2]\nx = 1\n[contact]"), r"gait2: unknown key"),
    ("bool as number", ("V_t = 48.0", "V_t = true"), r"motor\.V_t: expected a number"),
    ("string flag", ("V_t = 48.0", 'V_t = 48.0\nsaturate = "yes"'), r"motor\.saturate"),
    ("negative friction", ("friction = 0.8", "friction = -0.8"), r"contact\.friction: must be > 0"),
    (
        "com outside link",
        ("[motor]", "com = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1.5]\n[motor]"),
        r"links\.com\[8\]: must be <= 1",
    ),
    (
        "negative inertia",
        ("[motor]", "inertia = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, -0.1]\n[motor]"),
        r"links\.inertia\[8\]",
    ),
    (
        "motor list too short",
        ("J_m = 0.51e-4", "J_m = [0.1, 0.1]"),
        r"motor\.J_m: expected 8 values",
    ),
    (
        "unknown sub-table",
        ("[contact]\nfriction = 0.8", "[motor.extra]\nx = 1"),
        r"motor\.extra: unknown key",
    ),
    ("not TOML", ("gravity = 9.81", "gravity = = 9.81"), r"not valid TOML"),
    ("negative gravity", ("gravity = 9.81", "gravity = -9.81"), r"gravity: must be >= 0"),
]


@pytest.mark.parametrize("what, change, field", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_presets_name_file_and_field(tmp_path, what, change, field):
    old, new = change
    assert old in PAPER, "the test's replacement must apply"
    path = tmp_path / "broken.toml"
    path.write_text(PAPER.replace(old, new, 1))
    with pytest.raises(fq.ConfigError, match=field) as info:
        fq.load_robot(path)
    assert "broken.toml" in str(info.value)
    assert isinstance(info.value, ValueError)


def test_the_unbroken_template_loads(tmp_path):
    path = tmp_path / "ok.toml"
    path.write_text(PAPER)
    assert fq.load_robot(path).total_mass == pytest.approx(54.0, rel=1e-15)  # measured 0


def test_bad_sources(tmp_path):
    with pytest.raises(fq.ConfigError, match="unknown preset 'nope'"):
        fq.load_robot("nope")
    with pytest.raises(fq.ConfigError, match="no such parameter file"):
        fq.load_robot(tmp_path / "missing.toml")
    loop = tmp_path / "loop.toml"
    loop.write_text(f'base = "{loop}"\n')
    with pytest.raises(fq.ConfigError, match="circular"):
        fq.load_robot(loop)
    with pytest.raises(fq.ConfigError, match=r"overrides.*motor\.J_m: must be >= 0"):
        fq.load_robot("paper", overrides={"motor.J_m": -1.0})
    assert math.isfinite(fq.load_robot("paper", overrides={"gravity": 0}).gravity)


def test_overrides_recompute_derived_inertia(robot):
    """The rod inertia m l^2 / 12 follows a changed mass or length, as a TOML file with
    base = "paper" does; an inertia given explicitly is kept."""
    heavy = robot.with_overrides({"links.mass": [3, 7, 3, 7, 3, 7, 7, 7, 20]})
    assert heavy.links.inertia[8] == pytest.approx(20 * 1.0 / 12, rel=1e-15)
    long = fq.load_robot(
        "paper", overrides={"links.length": [0.7, 0.5, 0.5, 1.2, 0.7, 0.5, 0.5, 0.7, 1.0]}
    )
    assert long.links.inertia[3] == pytest.approx(7 * 1.2**2 / 12, rel=1e-15)
    given = robot.with_overrides({"links.inertia": [0.5] * 9}).with_overrides(
        {"links.mass": [1.0] * 9}
    )
    assert given.links.inertia == (0.5,) * 9


def test_substeps_are_bounded():
    """More than 1000 integration steps per control sample cannot improve on one (already
    within 4e-11 rad of sixteen) and would make a run unstoppably long: refused when the
    configuration is built, the edge accepted."""
    assert fq.load_config("paper", {"simulation.substeps": 1000}).simulation.substeps == 1000
    for n in (1001, 100_000_000):
        with pytest.raises(
            fq.ConfigError, match=rf"simulation\.substeps: at most 1000 steps .* got {n}"
        ):
            fq.load_config("paper", {"simulation.substeps": n})
