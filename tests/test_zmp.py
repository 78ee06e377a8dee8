"""The ZMP by two routes (fuzzyquad.model.zmp): the centre of pressure of the ground forces
and the multibody formula from the links' accelerations."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_state

import fuzzyquad as fq
from fuzzyquad.model.zmp import center_of_pressure, zmp_multibody


@pytest.mark.parametrize(
    "perturbations",
    [
        (),
        (fq.MassChange(1.0, 1.4),),
        (fq.TorquePulse(1.0, 0.15, 50.0),),
        (fq.ForcePulse(1.0, 0.15, 80.0),),
    ],
    ids=["nominal", "mass", "push", "shove"],
)
def test_two_routes_agree_over_a_run(perturbations):
    """Every sample of a 3 s walk: measured 1.1e-15 m apart (bound 1e-14 m; the issue asked for 1e-8),
    also after a mass change (the formula uses the plant in force), during a push (its
    torque enters the moment balance) and during a horizontal force at the rear hip (its
    moment about the ground, -y_h F, does: sim.derived.external_moments)."""
    r = fq.simulate("paper", "fuzzy", 3.0, perturbations)
    assert r.ok
    assert np.all(np.isfinite(r.zmp)) and np.all(np.isfinite(r.zmp_multibody))
    assert np.abs(r.zmp - r.zmp_multibody).max() < 1e-14
    # the ZMP stays within the support interval in the nominal walk
    if not perturbations:
        assert np.all((r.zmp >= r.support[:, 0]) & (r.zmp <= r.support[:, 1]))


def test_a_push_moves_the_multibody_zmp_by_tau_over_the_weight(robot):
    """Leaving out a torque tau shifts the formula by tau / sum m (ydd + g): the torque term
    is really there (checked at a random state, to round-off)."""
    rng = np.random.default_rng(3)
    q, qd = random_state(robot, rng)
    qdd = rng.normal(size=11) * 0.1
    a, b = zmp_multibody(robot, q, qd, qdd, 0.0), zmp_multibody(robot, q, qd, qdd, 100.0)
    # the denominator sum m (ydd + g), the links' vertical accelerations taken independently
    # by second differences of their CoM heights along q(s) = q + s qd + s^2 qdd / 2
    eps = 1e-4

    def heights(s):
        return fq.model.link_com_positions(robot, q + s * qd + 0.5 * s * s * qdd)[:, 1]

    ydd = (heights(eps) - 2 * heights(0.0) + heights(-eps)) / eps**2
    total = float(np.dot(robot.links.mass, ydd + 9.81))
    assert a - b == pytest.approx(100.0 / total, rel=1e-6)  # second differences: O(eps^2)


def test_static_pose_zmp_is_the_com(robot):
    """At rest the ZMP is the CoM's projection (the holding voltages' forces), both routes."""
    q = fq.model.standing_pose(robot, 1.05, foot_offsets=(0.05, -0.05, 0.1, -0.1))
    v, _forces = fq.model.holding_voltages(robot, q)
    qdd, f2 = fq.model.forward_dynamics(robot, q, np.zeros(11), v, "ABCD")
    com_x = fq.model.center_of_mass(robot, q)[0]
    cop = center_of_pressure(
        fq.model.foot_positions(robot, q)[None], f2[None], np.ones((1, 4), bool)
    )[0]
    assert cop == pytest.approx(com_x, abs=1e-12)
    assert zmp_multibody(robot, q, np.zeros(11), qdd) == pytest.approx(com_x, abs=1e-12)
