"""Gait planning: the polynomials' boundary conditions (18)-(28), stance constraints, derivatives."""

from __future__ import annotations

import itertools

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
    x, y, xd, yd, _xdd, _ydd = plan.swing_foot(x0, [0.0, g.apex_time, g.swing_time])
    # measured errors: 3.2e-16 (y, ydot at the ends), 1.8e-15 (touchdown speed), 0 (xdot),
    # 2.7e-16 (apex), 5.6e-17 (x); bounds 6x-9x, or 1e-15, the float64 floor for O(1) values
    # (18) y(0) = y(T_s) = 0; (19) ydot(0) = 0, ydot(T_s) = -v_td (documented deviation), xdot = 0 at both ends
    np.testing.assert_allclose([y[0], y[2], yd[0]], 0.0, atol=2e-15)
    assert yd[2] == pytest.approx(-g.touchdown_speed, abs=1e-14)
    np.testing.assert_allclose([xd[0], xd[2]], 0.0, atol=1e-15)
    # (20) apex H_m at T_m with zero vertical speed
    assert y[1] == pytest.approx(g.apex_height, abs=2e-15) and yd[1] == pytest.approx(
        0.0, abs=2e-15
    )
    # (21) x from -S_L/2 to +S_L/2 about the swing's midpoint
    assert x[2] - x[0] == pytest.approx(g.step_length, abs=1e-15) and x[0] == pytest.approx(
        x0, abs=1e-15
    )


def test_swing_foot_derivatives_are_analytic(plan):
    tau = np.linspace(0.01, 0.59, 30)
    eps = 1e-6
    p = plan.swing_foot(0.0, tau)
    pp, pm = plan.swing_foot(0.0, tau + eps), plan.swing_foot(0.0, tau - eps)
    # central differences at eps = 1e-6 (round-off dominated): measured 5.2e-11 and 7.0e-10; bounds 10x, 7x
    np.testing.assert_allclose(p[2:4], (pp[0:2] - pm[0:2]) / (2 * eps), rtol=0, atol=5e-10)
    np.testing.assert_allclose(p[4:6], (pp[2:4] - pm[2:4]) / (2 * eps), rtol=0, atol=5e-9)


def test_hermite_cubic_boundary_conditions():
    c = np.empty(5)
    hermite_k(0.2, -0.1, 0.7, 0.3, 0.85, c)
    # measured 0, 2.8e-16, 2.8e-16; bound 2e-15 (7x)
    assert cubic_eval_k(c, 0.0)[:2] == pytest.approx((0.2, -0.1), abs=2e-15)
    assert cubic_eval_k(c, 0.85)[:2] == pytest.approx((0.7, 0.3), abs=2e-15)
    # beyond its end the plan continues at its end speed (late touchdown)
    assert cubic_eval_k(c, 1.0)[:2] == pytest.approx((0.7 + 0.3 * 0.15, 0.3), abs=2e-15)


def test_hip_path_continuity_and_repeatability(plan, cfg):
    """(25)-(28): the hip's position and velocity are continuous from phase to phase, and in
    the periodic gait it advances S_L per cycle at the nominal speed."""
    nom = plan.nominal(3 * cfg.gait.cycle_time, 1e-4)
    x = nom["hip_x"]
    v = np.gradient(x, nom["t"])
    # no jumps: a sample advances at most twice the nominal v dt (measured 1.33 v dt), and the
    # velocity changes by < 1e-3 m/s a sample (measured 1.4e-4; bound 7x)
    assert np.abs(np.diff(x)).max() < 1e-4 * plan.arrays.v * 2
    assert np.abs(np.diff(v)).max() < 1e-3
    T = cfg.gait.cycle_time
    k1, k2 = (np.searchsorted(nom["t"], T * m) for m in (1, 2))
    assert x[k2] - x[k1] == pytest.approx(
        cfg.gait.step_length, abs=2e-15
    )  # measured 1.7e-16; bound 10x


def test_desired_angles_satisfy_stance_constraints(plan, cfg):
    robot = cfg.robot
    _q0, fh = plan.initial_state()
    nom = plan.nominal(cfg.gait.cycle_time * 1.5, 1e-3)
    footholds = fh.copy()
    worst = 0.0
    for k in range(0, nom["t"].size, 7):
        q = np.concatenate([[nom["hip_x"][k], cfg.gait.hip_height], nom["theta"][k]])
        feet = fq.model.foot_positions(robot, q)
        st = nom["stance"][k]
        assert np.all(np.abs(feet[st, 1]) < 2e-15)  # measured 2.8e-16; bound 7x
        if k == 0:
            np.testing.assert_allclose(
                feet[:, 0], footholds[:, 0], rtol=0, atol=1e-15
            )  # measured 5.6e-17
        # stance feet do not move while down: compare with the previous planned sample
        if k:
            q_prev = np.concatenate(
                [[nom["hip_x"][k - 7], cfg.gait.hip_height], nom["theta"][k - 7]]
            )
            both = st & nom["stance"][k - 7]
            worst = max(
                worst,
                np.abs(feet[both] - fq.model.foot_positions(robot, q_prev)[both]).max(initial=0),
            )
    assert worst < 4e-15  # measured 4.4e-16; bound 9x


def test_desired_rates_and_accelerations_are_exact(plan, cfg):
    nom = plan.nominal(2.0, 1e-5)
    th, thd, thdd = nom["theta"], nom["theta_dot"], nom["theta_ddot"]
    dt = 1e-5
    inner = slice(1, -1)
    fd_rate = (th[2:] - th[:-2]) / (2 * dt)
    fd_acc = (thd[2:] - thd[:-2]) / (2 * dt)
    smooth = np.all(nom["stance"][2:] == nom["stance"][:-2], axis=1)  # skip the phase switches
    # central differences at dt = 1e-5: measured 3.0e-9 (rates) and 1.6e-8 (accelerations); bounds 7x, 6x
    np.testing.assert_allclose(thd[inner][smooth], fd_rate[smooth], rtol=0, atol=2e-8)
    np.testing.assert_allclose(thdd[inner][smooth], fd_acc[smooth], rtol=0, atol=1e-7)


def test_initial_state(plan, cfg):
    """Standing with the CoM at x = 0.4 m (Fig 8a), the body level at the hip height, the
    feet on the ground and, relative to their hips, S_L / 4 apart in the crawl's order
    (the last to land the most forward). Checked through the forward kinematics, not
    through the quantities initial_state sets directly (its hip shift is computed from
    center_of_mass, its footholds are foot_positions with y = 0)."""
    robot = cfg.robot
    q0, _fh = plan.initial_state()
    m = np.array(robot.links.mass)
    com = m @ fq.model.link_com_positions(robot, q0) / m.sum()  # eq (1) from the link CoMs
    assert com[0] == pytest.approx(0.4, abs=1e-15)  # measured 1.1e-16; bound at the float64 floor
    front_hip = fq.model.joint_positions(robot, q0)["front_hip"]
    assert front_hip[1] == pytest.approx(cfg.gait.hip_height, abs=1e-15)  # measured 0
    feet = fq.model.foot_positions(robot, q0)
    np.testing.assert_allclose(feet[:, 1], 0.0, atol=1e-15)  # measured 1.1e-16
    hips_x = np.array([q0[0], q0[0], front_hip[0], front_hip[0]])
    order = ["ABCD".index(leg) for leg in cfg.gait.order]
    spacing = np.diff((feet[:, 0] - hips_x)[order])
    np.testing.assert_allclose(
        spacing, cfg.gait.step_length / 4, rtol=0, atol=1e-15
    )  # measured 6.9e-17


def test_gait_order_is_the_papers(plan, cfg):
    nom = plan.nominal(cfg.gait.cycle_time, 1e-3)
    swinging = ["ABCD"[int(np.flatnonzero(~s)[0])] for s in nom["stance"] if (~s).any()]
    order = [swinging[0]] + [b for a, b in itertools.pairwise(swinging) if a != b]
    assert "".join(order) == "ACBD"


@pytest.mark.parametrize(
    "change, match",
    [
        ({"gait.hip_height": 1.19}, "beyond 98% of the leg length"),
        ({"gait.apex_time": 0.7}, "apex_time: must be inside the swing"),
        ({"gait.apex_time": 0.05, "gait.touchdown_speed": 3.0}, "dips below the ground"),
        ({"gait.order": "AABD"}, "gait.order"),
        ({"gait.knee": "up"}, "gait.knee"),
        ({"gait.swing_time": -1.0}, "gait.swing_time: must be > 0"),
    ],
)
def test_bad_gaits_are_rejected(cfg, change, match):
    with pytest.raises(fq.ConfigError, match=match):
        c = cfg.with_overrides(change)
        GaitPlan(c.robot, c.gait)
