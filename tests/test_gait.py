"""Gait planning: the polynomials' boundary conditions (18)-(28), stance constraints, derivatives."""

from __future__ import annotations

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.config import load_config
from fuzzyquad.control.gait import GaitPlan, cubic_eval_k, hermite_k


@pytest.fixture(scope="module")
def cfg():
    return load_config("paper")


@pytest.fixture(scope="module")
def plan(cfg):
    return GaitPlan(cfg.robot, cfg.gait)


def test_swing_foot_boundary_conditions(plan, cfg):
    g = cfg.gait
    x0 = 0.37
    x, y, xd, yd, xdd, ydd = plan.swing_foot(x0, [0.0, g.apex_time, g.swing_time])
    # (18) y(0) = y(T_s) = 0; (19) ydot(0) = 0, ydot(T_s) = -v_td (documented deviation), xdot = 0 at both ends
    np.testing.assert_allclose([y[0], y[2], yd[0]], 0.0, atol=1e-12)
    assert yd[2] == pytest.approx(-g.touchdown_speed, abs=1e-12)
    np.testing.assert_allclose([xd[0], xd[2]], 0.0, atol=1e-12)
    # (20) apex H_m at T_m with zero vertical speed
    assert y[1] == pytest.approx(g.apex_height, abs=1e-12) and yd[1] == pytest.approx(0.0, abs=1e-12)
    # (21) x from -S_L/2 to +S_L/2 about the swing's midpoint
    assert x[2] - x[0] == pytest.approx(g.step_length, abs=1e-12) and x[0] == pytest.approx(x0, abs=1e-15)


def test_swing_foot_derivatives_are_analytic(plan):
    tau = np.linspace(0.01, 0.59, 30)
    eps = 1e-6
    p = plan.swing_foot(0.0, tau)
    pp, pm = plan.swing_foot(0.0, tau + eps), plan.swing_foot(0.0, tau - eps)
    np.testing.assert_allclose(p[2:4], (pp[0:2] - pm[0:2]) / (2 * eps), atol=1e-7)
    np.testing.assert_allclose(p[4:6], (pp[2:4] - pm[2:4]) / (2 * eps), atol=1e-6)


def test_hermite_cubic_boundary_conditions():
    c = np.empty(5)
    hermite_k(0.2, -0.1, 0.7, 0.3, 0.85, c)
    assert cubic_eval_k(c, 0.0)[:2] == pytest.approx((0.2, -0.1), abs=1e-12)
    assert cubic_eval_k(c, 0.85)[:2] == pytest.approx((0.7, 0.3), abs=1e-12)
    # beyond its end the plan continues at its end speed (late touchdown)
    assert cubic_eval_k(c, 1.0)[:2] == pytest.approx((0.7 + 0.3 * 0.15, 0.3), abs=1e-12)


def test_hip_path_continuity_and_repeatability(plan, cfg):
    """(25)-(28): the hip's position and velocity are continuous from phase to phase, and in
    the periodic gait it advances S_L per cycle at the nominal speed."""
    nom = plan.nominal(3 * cfg.gait.cycle_time, 1e-4)
    x = nom["hip_x"]
    v = np.gradient(x, nom["t"])
    assert np.abs(np.diff(x)).max() < 1e-4 * plan.arrays.v * 2  # no jumps
    assert np.abs(np.diff(v)).max() < 1e-3
    T = cfg.gait.cycle_time
    k1, k2 = (np.searchsorted(nom["t"], T * m) for m in (1, 2))
    assert x[k2] - x[k1] == pytest.approx(cfg.gait.step_length, abs=1e-9)


def test_desired_angles_satisfy_stance_constraints(plan, cfg):
    robot = cfg.robot
    q0, fh = plan.initial_state()
    nom = plan.nominal(cfg.gait.cycle_time * 1.5, 1e-3)
    footholds = fh.copy()
    worst = 0.0
    for k in range(0, nom["t"].size, 7):
        q = np.concatenate([[nom["hip_x"][k], cfg.gait.hip_height], nom["theta"][k]])
        feet = fq.model.foot_positions(robot, q)
        st = nom["stance"][k]
        assert np.all(np.abs(feet[st, 1]) < 1e-10)
        if k == 0:
            np.testing.assert_allclose(feet[:, 0], footholds[:, 0], atol=1e-10)
        # stance feet do not move while down: compare with the previous planned sample
        if k:
            q_prev = np.concatenate([[nom["hip_x"][k - 7], cfg.gait.hip_height], nom["theta"][k - 7]])
            both = st & nom["stance"][k - 7]
            worst = max(worst, np.abs(feet[both] - fq.model.foot_positions(robot, q_prev)[both]).max(initial=0))
    assert worst < 1e-10


def test_desired_rates_and_accelerations_are_exact(plan, cfg):
    nom = plan.nominal(2.0, 1e-5)
    th, thd, thdd = nom["theta"], nom["theta_dot"], nom["theta_ddot"]
    dt = 1e-5
    inner = slice(1, -1)
    fd_rate = (th[2:] - th[:-2]) / (2 * dt)
    fd_acc = (thd[2:] - thd[:-2]) / (2 * dt)
    smooth = np.all(nom["stance"][2:] == nom["stance"][:-2], axis=1)  # skip the phase switches
    np.testing.assert_allclose(thd[inner][smooth], fd_rate[smooth], atol=1e-6)
    np.testing.assert_allclose(thdd[inner][smooth], fd_acc[smooth], atol=1e-4)


def test_initial_state(plan, cfg):
    q0, fh = plan.initial_state()
    assert fq.model.center_of_mass(cfg.robot, q0)[0] == pytest.approx(0.4, abs=1e-12)  # Fig 8a
    np.testing.assert_allclose(fq.model.foot_positions(cfg.robot, q0), fh, atol=1e-12)
    assert q0[1] == cfg.gait.hip_height and q0[10] == 0.0


def test_gait_order_is_the_papers(plan, cfg):
    nom = plan.nominal(cfg.gait.cycle_time, 1e-3)
    swinging = ["ABCD"[int(np.flatnonzero(~s)[0])] for s in nom["stance"] if (~s).any()]
    order = [swinging[0]] + [b for a, b in zip(swinging, swinging[1:]) if a != b]
    assert "".join(order) == "ACBD"


@pytest.mark.parametrize("change, match", [
    ({"gait.hip_height": 1.19}, "beyond 98% of the leg length"),
    ({"gait.apex_time": 0.7}, "apex_time: must be inside the swing"),
    ({"gait.apex_time": 0.05, "gait.touchdown_speed": 3.0}, "dips below the ground"),
    ({"gait.order": "AABD"}, "gait.order"),
    ({"gait.knee": "up"}, "gait.knee"),
    ({"gait.swing_time": -1.0}, "gait.swing_time: must be > 0"),
])
def test_bad_gaits_are_rejected(cfg, change, match):
    with pytest.raises(fq.ConfigError, match=match):
        c = cfg.with_overrides(change)
        GaitPlan(c.robot, c.gait)
