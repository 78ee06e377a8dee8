"""The controllers: interface, constraint-consistent inverse dynamics, internal forces."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require_module

import fuzzyquad as fq
from fuzzyquad.config import TABLE4_K1, TABLE4_K2
from fuzzyquad.control.backstepping import CTRL_OK, control_k, ctrl_work
from fuzzyquad.control.gait import GaitPlan
from fuzzyquad.model.dynamics import constraint_basis_k, dyn_work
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
    # default fixed gains: the bank at zero error, where only rule ZO/ZO fires (k1 B, k2 S),
    # in closed form y_big k1_max, y_small k2_max (docs/paper-map.md); measured 0
    base = fq.Backstepping(robot)
    np.testing.assert_allclose(base.k1, ctrl.fuzzy.y_big * np.array(TABLE4_K1), rtol=1e-15)
    np.testing.assert_allclose(base.k2, ctrl.fuzzy.y_small * np.array(TABLE4_K2), rtol=1e-15)
    custom = fq.Backstepping(robot, k1=50.0, k2=[10.0] * 9)
    assert np.all(custom.k1 == 50.0) and np.all(custom.k2 == 10.0)


def consistent_state(cfg, nom, k, stance, rng):
    """The planned pose at sample k with velocities that keep the stance feet still, off
    the plan by tracking errors of the size seen in a walk; also the constraint basis."""
    robot = cfg.robot
    assert "".join(l for l, s in zip("ABCD", nom["stance"][k]) if s) == stance
    mask = M.stance_mask(stance)
    qm = np.concatenate([[nom["hip_x"][k], cfg.gait.hip_height], nom["theta"][k]])
    d, dp = np.empty((9, 2)), np.empty((9, 2))
    directions_k(robot.arrays, qm, d, dp)
    N, qdd_p, Jb = np.empty((11, 11)), np.empty(11), np.empty((8, 11))
    nf = constraint_basis_k(robot.arrays, mask, d, dp, np.zeros(11), N, qdd_p, Jb)
    hip_v = (nom["hip_x"][k + 1] - nom["hip_x"][k - 1]) / 2e-3
    qd_plan = np.concatenate([[hip_v, 0.0], nom["theta_dot"][k]])
    u = np.linalg.lstsq(N[:, :nf], qd_plan, rcond=None)[0]
    qdm = N[:, :nf] @ (u + 5e-4 * rng.normal(size=nf))
    return qm, qdm, mask, d, dp


@pytest.mark.parametrize("k, stance", [(100, "ABCD"), (400, "BCD"), (1300, "ABD")])
def test_voltages_realize_the_desired_motion(setup, rng, k, stance):
    """On the nominal model the plant's accelerations under the controller's voltages keep
    the stance feet still, fit a* in least squares, and its contact forces are the
    controller's planned ones, which satisfy the QP's constraints."""
    cfg, _plan, nom = setup
    robot = cfg.robot
    qm, qdm, mask, d, dp = consistent_state(cfg, nom, k, stance, rng)
    ctrl = fq.FuzzyBackstepping(robot, cfg)
    v, k1, k2, lam, status = ctrl(
        qm, qdm, stance, nom["theta"][k], nom["theta_dot"][k], nom["theta_ddot"][k]
    )
    assert status == CTRL_OK
    # the gains are the bank's at the tracking errors the controller sees (eq 42), bit for bit
    e, edot = qm[2:] - nom["theta"][k], qdm[2:] - nom["theta_dot"][k]
    bank_k1, bank_k2 = ctrl.fuzzy.gains(e, edot)
    np.testing.assert_array_equal(k1, bank_k1)
    np.testing.assert_array_equal(k2, bank_k2)
    assert np.any(k2 != ctrl.fuzzy.gains_at_zero()[1])  # scheduled: not the gains at zero error
    qdd, F = M.forward_dynamics(robot, qm, qdm, v, stance)
    J = M.foot_jacobians(robot, qm)[mask].reshape(-1, 11)
    # measured 2.7e-14; bound 7x
    np.testing.assert_allclose(J @ qdd + M.foot_bias(robot, qm, qdm)[mask].ravel(), 0.0, atol=2e-13)
    # measured 2.7e-16, 4.8e-16, 4.2e-16 |lam| at the three samples (|lam| up to 340 N; the
    # least-squares solve over all feet before the foot-by-foot one: up to 3.5e-15); bound 4x
    np.testing.assert_allclose(F, lam, rtol=0, atol=2e-15 * np.abs(lam).max())
    # the QP's constraints (requirements; the slack 1e-11 N covers the plant-vs-plan force
    # mismatch above, at most 1.2e-12 N; measured margins >= 27 N and 3.4 N: not active here)
    mu = cfg.control.friction_margin * robot.contact.friction
    assert np.all(F[mask, 1] >= cfg.control.min_normal_force - 1e-11)
    assert np.all(np.abs(F[mask, 0]) <= mu * F[mask, 1] + 1e-11)
    # a* as the controller defines it, and the fit: the residual is orthogonal to the feasible set
    z1 = qm[2:] - nom["theta"][k]
    z1d = qdm[2:] - nom["theta_dot"][k]
    astar = nom["theta_ddot"][k] - k1 * z1d - k2 * (z1d + k1 * z1)
    N, qdd_p, Jb = np.empty((11, 11)), np.empty(11), np.empty((8, 11))
    nf = constraint_basis_k(robot.arrays, mask, d, dp, qdm, N, qdd_p, Jb)
    E = N[2:, :nf]
    # measured 1.7e-13 |a*| (|a*| from 0.83 to 5.5); bound 6x
    np.testing.assert_allclose(E.T @ (qdd[2:] - astar), 0.0, atol=1e-12 * np.abs(astar).max())


@pytest.mark.parametrize("k, stance", [(100, "ABCD"), (400, "BCD"), (1300, "ABD"), (2100, "ACD")])
def test_minimum_norm_voltages_are_the_pseudoinverse_solution(setup, rng, k, stance):
    """The voltages of internal_forces = "min_norm" (the swing leg's two motors from its
    2 x 2 block, the stance motors by the QR of the base rows) against LAPACK's
    pseudoinverse of the whole voltage map P = N^T B: the same minimum-norm solution of
    P v = P v (measured up to 1.5e-15 of |v|), and the null-space basis the internal
    forces use is orthonormal (measured 3.3e-16), spans the null space of P (8 - nf
    directions; |P Z| measured 3.1e-16 of |P|) and lies on the stance legs' motors only."""
    cfg, _plan, nom = setup
    robot = cfg.robot
    qm, qdm, mask, _, _ = consistent_state(cfg, nom, k, stance, rng)
    ctrl = fq.FuzzyBackstepping(robot, cfg, internal_forces="min_norm")
    ws, W = ctrl_work(), dyn_work()
    v, k1, k2, lam = np.empty(8), np.empty(9), np.empty(9), np.empty((4, 2))
    status = control_k(
        robot.arrays,
        ctrl.arrays,
        ctrl.fuzzy.arrays,
        qm,
        qdm,
        mask,
        nom["theta"][k],
        nom["theta_dot"][k],
        nom["theta_ddot"][k],
        v,
        k1,
        k2,
        lam,
        False,
        ws,
        W,
    )
    assert status == CTRL_OK
    nf = 3 + 2 * int(np.count_nonzero(~mask))
    P = W.N[:, :nf].T @ robot.arrays.gain_q
    assert np.linalg.matrix_rank(P) == nf
    np.testing.assert_allclose(v, np.linalg.pinv(P) @ (P @ v), rtol=0, atol=5e-15 * np.abs(v).max())
    Z = ws.Qf[:, nf:]
    np.testing.assert_allclose(Z.T @ Z, np.eye(8 - nf), rtol=0, atol=1e-15)
    np.testing.assert_allclose(P @ Z, 0.0, rtol=0, atol=1e-15 * np.abs(P).max())
    swing_motors = np.flatnonzero(np.any(P[3:] != 0.0, axis=0))
    assert swing_motors.size == nf - 3
    assert np.all(Z[swing_motors] == 0.0)


def test_min_norm_option_gives_smaller_voltages(setup, rng):
    """Where the QP's constraints bind, it buys the minimum normal force with internal
    forces (larger voltages) without changing the motion; "min_norm" does not.

    At k = 1300 (stance ABD) the minimum-norm voltages leave 32.5 N on the lightest foot, so
    a minimum normal force of 60 N makes the QP act. (The earlier version of this test used
    qd = 0 at k = 400, where the QP is infeasible and falls back to the minimum-norm
    voltages: it compared min_norm with itself.)"""
    cfg, _plan, nom = setup
    robot = cfg.robot
    k, stance = 1300, "ABD"
    c = cfg.with_overrides({"control.min_normal_force": 60.0})
    qm, qdm, mask, _, _ = consistent_state(c, nom, k, stance, rng)
    args = (qm, qdm, stance, nom["theta"][k], nom["theta_dot"][k], nom["theta_ddot"][k])
    v_qp, _, _, lam_qp, st_qp = fq.FuzzyBackstepping(robot, c)(*args)
    v_mn, _, _, lam_mn, st_mn = fq.FuzzyBackstepping(robot, c, internal_forces="min_norm")(*args)
    assert st_qp == CTRL_OK and st_mn == CTRL_OK
    assert lam_mn[mask, 1].min() < 40.0  # measured 32.5 N: min_norm violates F_min, the QP must act
    assert lam_qp[mask, 1].min() >= 60.0 - 2e-12  # measured 60 - 2.5e-13 N (active); slack 8x
    # the minimum-norm voltages are the smaller (measured 102.41 V vs 103.09 V)
    assert np.linalg.norm(v_mn) < np.linalg.norm(v_qp) - 0.1
    # internal forces do not change the motion: measured 2.8e-14; bound 10x
    qdd_qp, F_qp = M.forward_dynamics(robot, qm, qdm, v_qp, stance)
    qdd_mn, _ = M.forward_dynamics(robot, qm, qdm, v_mn, stance)
    np.testing.assert_allclose(qdd_qp, qdd_mn, rtol=0, atol=3e-13)
    # and the plant's forces are the QP's: measured 1.0e-15 |lam|; bound 8x
    np.testing.assert_allclose(F_qp, lam_qp, rtol=0, atol=8e-15 * np.abs(lam_qp).max())


# ---------------------------------------------------------------- voltage limits
def _affine_in_voltages(robot, q, qd, stance):
    """qdd(v) and the ground forces lam(v) of the model, affine in v, as (value at 0,
    derivative): built from forward_dynamics (an independent path from the controller's)."""
    qdd0, lam0 = M.forward_dynamics(robot, q, qd, np.zeros(8), stance)
    dq, dl = np.zeros((11, 8)), np.zeros((4, 2, 8))
    for i in range(8):
        e = np.zeros(8)
        e[i] = 1.0
        qdd, lam = M.forward_dynamics(robot, q, qd, e, stance)
        dq[:, i], dl[:, :, i] = qdd - qdd0, lam - lam0
    return qdd0, dq, lam0, dl


@pytest.mark.parametrize("k, stance", [(100, "ABCD"), (400, "BCD"), (1300, "ABD")])
def test_voltage_aware_controller_solves_the_relaxed_qp(setup, rng, k, stance):
    """With the rating at 25 V (so that the limit binds: the unlimited voltages reach
    38-77 V at these samples), the controller's voltages are those of the relaxed QP
    solved independently with quadprog from forward_dynamics' affine maps: within the
    box, F_n >= F_min, inside the cone, and the closest fit of a* (the QP's optimality:
    same voltages to 1e-9 V, measured 1.2e-11 to 1.4e-10)."""
    quadprog = require_module("quadprog")
    cfg, _, nom = setup
    robot = cfg.robot.with_overrides({"motor.V_t": 25.0})
    aware = cfg.with_overrides({"control.voltage_aware": True, "motor.V_t": 25.0})
    ctrl = fq.Backstepping(aware.robot, aware)
    q, qd, mask, _, _ = consistent_state(cfg, nom, k, stance, rng)
    th_d, thd_d, thdd_d = nom["theta"][k], nom["theta_dot"][k], nom["theta_ddot"][k]
    v, _, _, lam, status = ctrl(q, qd, stance, th_d, thd_d, thdd_d)
    from fuzzyquad.control.backstepping import CTRL_LIMITED

    assert status == CTRL_LIMITED
    assert np.all(np.abs(v) <= 25.0)
    # the reference: min 1/2 |E qdd(v) - a*|^2 + eps/2 |v|^2 subject to the same constraints
    z1, z1d = q[2:] - th_d, qd[2:] - thd_d
    astar = thdd_d - ctrl.k1 * z1d - ctrl.k2 * (z1d + ctrl.k1 * z1)
    qdd0, dq, lam0, dl = _affine_in_voltages(robot, q, qd, stance)
    G = dq[2:]
    r0 = qdd0[2:] - astar
    eps = cfg.control.relax_weight * np.trace(G.T @ G) / 8
    H = G.T @ G + eps * np.eye(8)
    f = G.T @ r0
    rows, rhs = [], []
    mu = cfg.control.friction_margin * robot.contact.friction
    for m in np.flatnonzero(mask):
        rows += [dl[m, 1], mu * dl[m, 1] - dl[m, 0], mu * dl[m, 1] + dl[m, 0]]
        rhs += [
            cfg.control.min_normal_force - lam0[m, 1],
            -(mu * lam0[m, 1] - lam0[m, 0]),
            -(mu * lam0[m, 1] + lam0[m, 0]),
        ]
    rows += list(np.eye(8)) + list(-np.eye(8))
    rhs += [-25.0] * 16
    ref = quadprog.solve_qp(H, -f, np.array(rows).T, np.array(rhs), 0)[0]
    np.testing.assert_allclose(v, ref, atol=1e-9)
    fn = lam0[mask, 1] + dl[mask, 1] @ v
    assert np.all(fn >= cfg.control.min_normal_force - 1e-9)
    # the planned forces (the relaxed QP's forces per volt, foot by foot) are the plant's at
    # these voltages: measured 1.5e-13, 1.1e-12, 6.7e-16 of |lam| at the three samples (the
    # least-squares solve over all feet that it replaced: 5.6e-14, 2.6e-13, 1.1e-15); bound 3e-12
    _, F = M.forward_dynamics(robot, q, qd, v, stance)
    np.testing.assert_allclose(lam, F, rtol=0, atol=3e-12 * np.abs(F).max())


@pytest.mark.parametrize("k, stance", [(100, "ABCD"), (400, "BCD"), (1300, "ABD")])
def test_an_infeasible_qp_relaxes_the_tracking_and_keeps_the_feet_down(setup, rng, k, stance):
    """On the unlimited robot, a plan 0.01 rad off every angle (alternating signs) asks for
    accelerations no internal forces realize with the ground only pushing: the controller
    relaxes the tracking (``CTRL_RELAXED``) with the feet kept on the ground instead of
    the minimum-norm voltages, which asked the ground for up to -3.6 kN in a noisy walk.
    Its voltages are the relaxed QP's, solved independently with quadprog with no voltage
    box (to 1e-9 V), F_n >= F_min and inside the cone, and the relaxation size it reports
    is that solution's |E qdd - a*| (to 1e-9 of it)."""
    quadprog = require_module("quadprog")
    from fuzzyquad.control.backstepping import CTRL_RELAXED

    cfg, _, nom = setup
    robot = cfg.robot
    ctrl = fq.Backstepping(robot, cfg)
    q, qd, mask, _, _ = consistent_state(cfg, nom, k, stance, rng)
    th_d = nom["theta"][k] + 0.01 * np.array([1, -1, 1, -1, 1, -1, 1, -1, 1])
    thd_d, thdd_d = nom["theta_dot"][k].copy(), nom["theta_ddot"][k].copy()
    v, k1, k2, lam = np.empty(8), np.empty(9), np.empty(9), np.empty((4, 2))
    ws = ctrl_work()
    status = control_k(
        robot.arrays, ctrl.arrays, ctrl.fuzzy.arrays, q, qd, mask, th_d, thd_d, thdd_d,
        v, k1, k2, lam, False, ws, dyn_work(),
    )  # fmt: skip
    assert status == CTRL_RELAXED
    z1, z1d = q[2:] - th_d, qd[2:] - thd_d
    astar = thdd_d - ctrl.k1 * z1d - ctrl.k2 * (z1d + ctrl.k1 * z1)
    qdd0, dq, lam0, dl = _affine_in_voltages(robot, q, qd, stance)
    G, r0 = dq[2:], qdd0[2:] - astar
    eps = cfg.control.relax_weight * np.trace(G.T @ G) / 8
    rows, rhs = [], []
    mu = cfg.control.friction_margin * robot.contact.friction
    for m in np.flatnonzero(mask):
        rows += [dl[m, 1], mu * dl[m, 1] - dl[m, 0], mu * dl[m, 1] + dl[m, 0]]
        rhs += [
            cfg.control.min_normal_force - lam0[m, 1],
            -(mu * lam0[m, 1] - lam0[m, 0]),
            -(mu * lam0[m, 1] + lam0[m, 0]),
        ]
    H = G.T @ G + eps * np.eye(8)
    ref = quadprog.solve_qp(H, -(G.T @ r0), np.array(rows).T, np.array(rhs), 0)[0]
    np.testing.assert_allclose(v, ref, atol=1e-9)
    _, F = M.forward_dynamics(robot, q, qd, v, stance)
    assert np.all(F[mask, 1] >= cfg.control.min_normal_force - 1e-9)
    assert np.all(np.abs(F[mask, 0]) <= mu * F[mask, 1] + 1e-9)
    np.testing.assert_allclose(lam, F, rtol=0, atol=3e-12 * np.abs(F).max())
    size = np.linalg.norm(G @ ref + r0)
    assert size > 50.0  # rad/s^2: a real relaxation (measured 101-131)
    assert ws.relax[0] == pytest.approx(size, rel=1e-9)


def test_voltage_limit_far_away_changes_nothing(setup, rng):
    """A limit that never binds (10 kV) leaves the voltages bit-identical."""
    cfg, _, nom = setup
    q, qd, _, _, _ = consistent_state(cfg, nom, 400, "BCD", rng)
    args = (q, qd, "BCD", nom["theta"][400], nom["theta_dot"][400], nom["theta_ddot"][400])
    free = fq.Backstepping(cfg.robot, cfg)(*args)
    far = cfg.with_overrides({"control.voltage_aware": True, "motor.V_t": 1e4})
    limited = fq.Backstepping(far.robot, far)(*args)
    np.testing.assert_array_equal(free[0], limited[0])
    assert free[4] == limited[4] == CTRL_OK
