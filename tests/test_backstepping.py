"""The controllers: interface, constraint-consistent inverse dynamics, internal forces."""

from __future__ import annotations

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.config import TABLE4_K1, TABLE4_K2
from fuzzyquad.control.backstepping import CTRL_OK
from fuzzyquad.control.gait import GaitPlan
from fuzzyquad.model.dynamics import constraint_basis_k
from fuzzyquad.model.kinematics import directions_k

M = fq.model


@pytest.fixture(scope="module")
def setup():
    cfg = fq.load_config("paper")
    plan = GaitPlan(cfg.robot, cfg.gait)
    nom = plan.nominal(3.0, 1e-3)
    return cfg, plan, nom


def test_interface(robot):
    ctrl = fq.FuzzyBackstepping(robot)
    assert ctrl.fuzzy.e_max.shape == (9,) and ctrl.fuzzy.edot_max.shape == (9,)
    assert 0 <= ctrl.fuzzy.y_small < ctrl.fuzzy.y_big <= 1
    np.testing.assert_array_equal(ctrl.fuzzy.k1_max, TABLE4_K1)
    np.testing.assert_array_equal(ctrl.fuzzy.k2_max, TABLE4_K2)
    k1, k2 = ctrl.fuzzy.gains(np.zeros(9), np.zeros(9))
    base = fq.Backstepping(robot)
    np.testing.assert_array_equal(base.k1, k1)  # default fixed gains: the bank at zero error
    np.testing.assert_array_equal(base.k2, k2)
    custom = fq.Backstepping(robot, k1=50.0, k2=[10.0] * 9)
    assert np.all(custom.k1 == 50.0) and np.all(custom.k2 == 10.0)


@pytest.mark.parametrize("k, stance", [(100, "ABCD"), (400, "BCD"), (1300, "ABD")])
def test_voltages_realize_the_desired_motion(setup, rng, k, stance):
    """On the nominal model the plant's accelerations under the controller's voltages keep
    the stance feet still, fit a* in least squares, and its contact forces are the
    controller's planned ones, which satisfy the QP's constraints."""
    cfg, plan, nom = setup
    robot = cfg.robot
    assert "".join(l for l, s in zip("ABCD", nom["stance"][k]) if s) == stance
    mask = M.stance_mask(stance)
    qm = np.concatenate([[nom["hip_x"][k], cfg.gait.hip_height], nom["theta"][k]])
    # a consistent state off the plan: velocities that keep the stance feet still
    d, dp = np.empty((9, 2)), np.empty((9, 2))
    directions_k(robot.arrays.dirs, qm, d, dp)
    N, qdd_p, Jb = np.empty((11, 11)), np.empty(11), np.empty((8, 11))
    nf = constraint_basis_k(robot.arrays, mask, d, dp, np.zeros(11), N, qdd_p, Jb)
    hip_v = (nom["hip_x"][k + 1] - nom["hip_x"][k - 1]) / 2e-3
    qd_plan = np.concatenate([[hip_v, 0.0], nom["theta_dot"][k]])
    u = np.linalg.lstsq(N[:, :nf], qd_plan, rcond=None)[0]
    qdm = N[:, :nf] @ (u + 5e-4 * rng.normal(size=nf))  # tracking errors of the size seen in a walk
    ctrl = fq.FuzzyBackstepping(robot, cfg)
    v, k1, k2, lam, status = ctrl(qm, qdm, stance, nom["theta"][k], nom["theta_dot"][k], nom["theta_ddot"][k])
    assert status == CTRL_OK
    qdd, F = M.forward_dynamics(robot, qm, qdm, v, stance)
    J = M.foot_jacobians(robot, qm)[mask].reshape(-1, 11)
    np.testing.assert_allclose(J @ qdd + M.foot_bias(robot, qm, qdm)[mask].ravel(), 0.0, atol=1e-9)
    np.testing.assert_allclose(F, lam, atol=1e-7 * np.abs(lam).max())
    mu = cfg.control.friction_margin * robot.contact.friction
    assert np.all(F[mask, 1] >= cfg.control.min_normal_force - 1e-7)
    assert np.all(np.abs(F[mask, 0]) <= mu * F[mask, 1] + 1e-7)
    # a* as the controller defines it, and the fit: the residual is orthogonal to the feasible set
    z1 = qm[2:] - nom["theta"][k]
    z1d = qdm[2:] - nom["theta_dot"][k]
    astar = nom["theta_ddot"][k] - k1 * z1d - k2 * (z1d + k1 * z1)
    nf = constraint_basis_k(robot.arrays, mask, d, dp, qdm, N, qdd_p, Jb)
    E = N[2:, :nf]
    np.testing.assert_allclose(E.T @ (qdd[2:] - astar), 0.0, atol=1e-7 * np.abs(astar).max())


def test_min_norm_option_gives_smaller_voltages(setup):
    cfg, plan, nom = setup
    robot = cfg.robot
    k = 400
    q = np.concatenate([[nom["hip_x"][k], cfg.gait.hip_height], nom["theta"][k]])
    stance = "".join(l for l, s in zip("ABCD", nom["stance"][k]) if s)
    args = (q, np.zeros(11), stance, nom["theta"][k], nom["theta_dot"][k], nom["theta_ddot"][k])
    v_qp = fq.FuzzyBackstepping(robot, cfg)(*args)[0]
    v_mn = fq.FuzzyBackstepping(robot, cfg, internal_forces="min_norm")(*args)[0]
    assert np.linalg.norm(v_mn) <= np.linalg.norm(v_qp) + 1e-9
