"""Kinematics against the paper's Appendix, finite differences and eq (1)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_state

import fuzzyquad as fq

M = fq.model


def paper_appendix_coms(robot, th):
    """Link CoMs 1-4 and 9 as printed in the paper's Appendix (foot A at the origin)."""
    l = robot.links.length
    d = [x / 2 for x in l]
    s = np.sin(th)
    c = np.cos(th)
    return {
        1: (d[0] * s[0], d[0] * c[0]),
        2: (l[0] * s[0] + d[1] * s[1], l[0] * c[0] + d[1] * c[1]),
        3: (
            l[0] * s[0] + l[1] * s[1] + (l[2] - d[2]) * s[2],
            l[0] * c[0] + l[1] * c[1] - (l[2] - d[2]) * c[2],
        ),
        4: (
            l[0] * s[0] + l[1] * s[1] + l[2] * s[2] + (l[3] - d[3]) * s[3],
            l[0] * c[0] + l[1] * c[1] - l[2] * c[2] - (l[3] - d[3]) * c[3],
        ),
        # the Appendix's x_C9 = l1 s1 + l2 s2 + l9 c9 puts the body CoM at the front hip;
        # with d9 = l9 / 2 it is the midpoint (a typo there, see docs/paper-map.md)
        9: (
            l[0] * s[0] + l[1] * s[1] + d[8] * np.cos(th[8]),
            l[0] * c[0] + l[1] * c[1] + d[8] * np.sin(th[8]),
        ),
    }


def pin_foot_a_at_origin(robot, th):
    """q with the given angles and foot A at (0, 0): the paper's 9-DoF coordinates."""
    q = np.concatenate([[0.0, 0.0], th])
    foot = M.foot_positions(robot, q)[0]
    q[:2] -= foot
    return q


def test_link_coms_match_paper_appendix(robot, rng):
    for _ in range(10):
        th = rng.uniform(-0.8, 0.8, size=9)
        q = pin_foot_a_at_origin(robot, th)
        coms = M.link_com_positions(robot, q)
        for link, ref in paper_appendix_coms(robot, th).items():
            np.testing.assert_allclose(
                coms[link - 1], ref, rtol=0, atol=1e-15
            )  # measured 1.1e-16; bound 9x


def test_constraint_6_rows_with_typos_fixed(robot, rng):
    """Eq (6) (support phase, foot A pinned) once its typos are fixed, in our coordinates."""
    l = robot.links.length
    th = rng.uniform(-0.8, 0.8, size=9)
    q = pin_foot_a_at_origin(robot, th)
    s, c = np.sin(th), np.cos(th)
    feet = M.foot_positions(robot, q)
    hip_y = l[0] * c[0] + l[1] * c[1]
    hip_x = l[0] * s[0] + l[1] * s[1]
    # measured <= 1.1e-16 on all six rows (O(1) values); bound 1e-15, the float64 floor
    # rows 1, 2, 6: heights of feet C, D, B
    np.testing.assert_allclose(
        feet[2, 1], hip_y + l[8] * s[8] - l[5] * c[5] - l[4] * c[4], rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(
        feet[3, 1], hip_y + l[8] * s[8] - l[6] * c[6] - l[7] * c[7], rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(feet[1, 1], hip_y - l[2] * c[2] - l[3] * c[3], rtol=0, atol=1e-15)
    # rows 3, 4, 5: horizontal positions of feet C, D, B (L_13, L_14, L_12)
    np.testing.assert_allclose(
        feet[2, 0], hip_x + l[8] * c[8] + l[5] * s[5] + l[4] * s[4], rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(
        feet[3, 0], hip_x + l[8] * c[8] + l[6] * s[6] + l[7] * s[7], rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(feet[1, 0], hip_x + l[2] * s[2] + l[3] * s[3], rtol=0, atol=1e-15)


def test_zero_angles_stand_straight(robot):
    q = np.zeros(11)
    q[1] = 1.2
    feet = M.foot_positions(robot, q)
    np.testing.assert_allclose(
        feet, [[0, 0], [0, 0], [1, 0], [1, 0]], rtol=0, atol=1e-15
    )  # measured 0
    np.testing.assert_allclose(M.selection_matrix() @ q, 0.0)


def test_jacobians_match_central_differences(robot, rng):
    q, _qd = random_state(robot, rng)
    J = M.foot_jacobians(robot, q)
    eps = 1e-6
    for k in range(11):
        dq = np.zeros(11)
        dq[k] = eps
        fd = (M.foot_positions(robot, q + dq) - M.foot_positions(robot, q - dq)) / (2 * eps)
        # central differences, O(eps^2) + round-off: measured 8.8e-11; bound 6x
        np.testing.assert_allclose(J[:, :, k], fd, rtol=0, atol=5e-10)


def test_jdot_qdot_matches_time_derivative_of_jacobian(robot, rng):
    q, qd = random_state(robot, rng)
    eps = 1e-6
    Jdot = (M.foot_jacobians(robot, q + eps * qd) - M.foot_jacobians(robot, q - eps * qd)) / (
        2 * eps
    )
    np.testing.assert_allclose(
        M.foot_bias(robot, q, qd), Jdot @ qd, rtol=0, atol=5e-10
    )  # measured 5.5e-11; bound 9x


def test_center_of_mass_is_eq_1(robot, rng):
    q, _ = random_state(robot, rng)
    coms = M.link_com_positions(robot, q)
    m = np.array(robot.links.mass)
    # two code paths (link points vs the precomputed weights of center_of_mass_k): measured 1.1e-16; bound 9x
    np.testing.assert_allclose(M.center_of_mass(robot, q), m @ coms / m.sum(), rtol=0, atol=1e-15)


def test_bad_state_is_rejected(robot):
    with pytest.raises(fq.InputError, match=r"q: expected shape \(11,\)"):
        M.foot_positions(robot, np.zeros(9))
    q = np.zeros(11)
    q[4] = np.nan
    with pytest.raises(fq.InputError, match=r"q\[4\]: must be finite"):
        M.foot_jacobians(robot, q)


def test_rotated_directions_equal_the_direct_ones(robot, rng):
    """The later stages' directions, turned from the first stage's by the angle
    increments (a series for cos and sin of |delta| <= 0.1), against cos and sin of the
    angles themselves: measured 2.2e-16 over 200 random poses and increments up to the
    limit (bound 2e-15, a few roundings); an increment beyond the limit, or a NaN, is
    refused with nothing written."""
    from fuzzyquad.model.kinematics import ROTATION_LIMIT, directions_k, rotated_directions_k

    A = robot.arrays
    d0, dp0, d, dp, d_ref, dp_ref = (np.empty((9, 2)) for _ in range(6))
    worst = 0.0
    for _ in range(200):
        q, _ = random_state(robot, rng)
        delta = rng.uniform(-ROTATION_LIMIT, ROTATION_LIMIT, size=9)
        directions_k(A, q, d0, dp0)
        q_turned = q.copy()
        q_turned[2:] += delta
        directions_k(A, q_turned, d_ref, dp_ref)
        assert rotated_directions_k(d0, dp0, q_turned[2:] - q[2:], d, dp)
        worst = max(worst, np.abs(d - d_ref).max(), np.abs(dp - dp_ref).max())
    assert worst < 2e-15
    for bad in (1.01 * ROTATION_LIMIT, np.nan):
        delta = np.zeros(9)
        delta[4] = bad
        d[:] = 7.0
        assert not rotated_directions_k(d0, dp0, delta, d, dp)
        assert np.all(d == 7.0)
