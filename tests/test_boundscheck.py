"""Short runs through every branch of the compiled loop, for the bounds-checked selection.

The marker ``boundscheck`` selects these (and a few tests elsewhere: the impact, the
crafted result files, a MuJoCo start); CI runs the selection a second time with
``NUMBA_BOUNDSCHECK=1``, where every array access in a kernel is checked and an index past
an array's end raises IndexError instead of reading another object's memory. The runs
are short (under 1.5 s of walking each, a few seconds together once compiled) but reach
the lift-off, the swing, the touchdown and its impact, the fuzzy and fixed gains, the
internal-force QP with and without the voltage limits, the noise, a mass change and a
push, and the failure verdicts; the checks are the physics that holds in any of them.
"""

from __future__ import annotations

import numpy as np
import pytest

import fuzzyquad as fq

pytestmark = pytest.mark.boundscheck

CFG = fq.load_config("paper")


def _finite(result) -> None:
    for name in (
        "q",
        "qd",
        "voltages",
        "k1",
        "k2",
        "forces",
        "accelerations",
        "currents",
        "torques",
        "feet",
    ):
        assert np.isfinite(getattr(result, name)).all(), name


def _stance_feet_on_the_ground(result) -> None:
    """A stance foot is at floor level, never pulled on: its normal force is positive, or
    zero at a sample that starts while a landed foot bounces (released by the swing's
    voltages at its touchdown, it lands again within 0.35 ms; tests/test_contacts.py)."""
    feet_y = result.feet[:, :, 1][result.stance]
    assert np.abs(feet_y).max() < 1e-6  # a bounce rises by ~1e-7 m (measured)
    normal = result.forces[:, :, 1][result.stance]
    assert (normal >= 0).all() and (normal > 0).mean() > 0.99


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_a_short_walk_lifts_swings_and_lands_a_foot(controller):
    """1 s of walking: the first foot (A, the order starts with it) lifts off after the
    first support phase and lands one swing later, an impact; the run stays ok."""
    r = fq.simulate(CFG, controller, 1.0)
    assert r.ok
    _finite(r)
    _stance_feet_on_the_ground(r)
    (lift,) = r.events_of("liftoff")
    (land,) = r.events_of("touchdown")
    assert lift["leg"] == land["leg"] == CFG.gait.order[0]
    # planned: lift at T_sup, land after T_s (v_td = 0.05 m/s lands within a few ms of it)
    assert lift["time"] == pytest.approx(CFG.gait.support_time, abs=2e-3)
    assert land["time"] - lift["time"] == pytest.approx(CFG.gait.swing_time, abs=0.02)
    assert r.stance.sum(axis=1).min() == 3  # three feet carry the robot during the swing


@pytest.mark.parametrize(
    "overrides",
    [
        {"control.voltage_aware": True, "motor.saturate": True},  # the QP with the motors' limits
        {
            "control.internal_forces": "min_norm",
            "gait.touchdown_speed": 0.0,
        },  # no QP; a grazing landing
        {"simulation.substeps": 3, "control.cross_term": True},
    ],
    ids=["voltage-aware", "min-norm", "substeps"],
)
def test_controller_variants_walk(overrides):
    r = fq.simulate(CFG.with_overrides(overrides), "fuzzy", 1.0)
    _finite(r)
    assert r.events_of("touchdown")
    if (
        overrides.get("control.internal_forces") != "min_norm"
    ):  # min_norm pulls on the ground (test_simulation)
        assert r.ok
        _stance_feet_on_the_ground(r)


def test_perturbed_walk_and_its_files(tmp_path):
    """A mass change, a push and sensor noise in 1.2 s; the saved result (whole and
    decimated) loads back with the derived arrays rebuilt bit for bit."""
    r = fq.simulate(
        CFG,
        "fuzzy",
        1.2,
        (fq.MassChange(0.3, 1.2), fq.TorquePulse(0.5, 0.1, 20.0), fq.SensorNoise(0.01)),
        seed=3,
    )
    assert r.ok
    _finite(r)
    r.save(tmp_path / "r")
    back = fq.load_result(tmp_path / "r")
    for name in ("currents", "torques", "feet", "zmp", "zmp_multibody", "support"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name), err_msg=name)
    light = r.every(7)
    light.save(tmp_path / "light")
    np.testing.assert_array_equal(fq.load_result(tmp_path / "light").feet, light.feet)


@pytest.mark.parametrize(
    "overrides, plant, push, status",
    [
        ({}, {"contact.friction": 0.05}, (), "slipped"),
        ({}, {}, (fq.TorquePulse(0.4, 0.3, 1000.0),), "foot_lifted"),
        (
            {"control.k1": 1e5, "control.k2": 1e4, "simulation.tracking_bound": 100.0},
            {},
            (),
            "diverged",
        ),
        ({"simulation.tracking_bound": 1e-7}, {}, (), "tracking_lost"),
    ],
    ids=["slipped", "foot_lifted", "diverged", "tracking_lost"],
)
def test_failure_verdicts(overrides, plant, push, status):
    """Each failure ends the run with its status and a failure event, the record kept up to it."""
    controller = "backstepping" if "control.k1" in overrides else "fuzzy"
    r = fq.simulate(
        CFG.with_overrides(overrides), controller, 1.5, push, plant=CFG.robot.with_overrides(plant)
    )
    assert r.status == status
    assert r.events[-1]["kind"] == "failure" and r.events[-1]["value"] == status
    assert 1 <= r.t.size < 1501
