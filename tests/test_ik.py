"""Two-link inverse kinematics: round trip with forward kinematics, reach, exact rates."""

from __future__ import annotations

import numpy as np
import pytest

import fuzzyquad as fq

M = fq.model


def random_targets(robot, leg, rng, n=50):
    lt, ls = 0.5, 0.7  # thigh and shank of every leg in Table 5
    for _ in range(n):
        hip = rng.uniform(-1, 1, size=2) + [0, 1.0]
        dist = rng.uniform(abs(lt - ls) + 1e-3, lt + ls - 1e-3)
        ang = rng.uniform(-np.pi, np.pi)
        yield hip, hip + dist * np.array([np.sin(ang), -np.cos(ang)])


@pytest.mark.parametrize("leg", "ABCD")
@pytest.mark.parametrize("knee", ["front", "back"])
def test_round_trip(robot, rng, leg, knee):
    for hip, foot in random_targets(robot, leg, rng):
        angles = M.leg_ik(robot, leg, hip, foot, knee=knee)
        knee_pos, foot_fk = M.leg_fk(robot, leg, hip, angles)
        np.testing.assert_allclose(
            foot_fk, foot, rtol=0, atol=3e-15
        )  # measured 3.3e-16 (|foot| ~ 2); bound 9x
        # knee side: cross product of (foot - hip) and (knee - hip); the targets stay 1 mm
        # inside the reach, so the knee is never on the line (measured min |side| 0.072)
        r, k = foot - hip, knee_pos - hip
        side = r[0] * k[1] - r[1] * k[0]
        assert (side > 0) == (knee == "front")


def test_ik_agrees_with_whole_robot_kinematics(robot):
    q = M.standing_pose(
        robot, 1.07, rear_hip_x=0.3, pitch=0.05, foot_offsets=(0.1, -0.15, 0.12, -0.05)
    )
    feet = M.foot_positions(robot, q)
    np.testing.assert_allclose(feet[:, 1], 0.0, atol=1e-15)  # measured 1.1e-16; bound 9x
    l9 = robot.links.length[8]
    np.testing.assert_allclose(
        feet[:, 0],
        [0.4, 0.15, 0.3 + l9 * np.cos(0.05) + 0.12, 0.3 + l9 * np.cos(0.05) - 0.05],
        rtol=0,
        atol=1e-15,
    )  # measured 2.8e-17; bound at the float64 floor
    knees = M.joint_positions(robot, q)["knee"]
    hips = [
        q[:2],
        q[:2],
        M.joint_positions(robot, q)["front_hip"],
        M.joint_positions(robot, q)["front_hip"],
    ]
    for m in range(4):  # knees in front of the hip-foot line (the default)
        r, k = feet[m] - hips[m], knees[m] - hips[m]
        assert r[0] * k[1] - r[1] * k[0] > 0


@pytest.mark.parametrize("dist", [1.2, 1.3, 0.2, 0.1, 0.0])
def test_out_of_reach_raises(robot, dist):
    with pytest.raises(fq.ReachError, match=r"leg B: foot at distance .* out of reach"):
        M.leg_ik(robot, "B", (0.0, 1.0), (0.0, 1.0 - dist))


def test_bad_arguments(robot):
    with pytest.raises(fq.InputError, match="leg"):
        M.leg_ik(robot, "E", (0, 1), (0, 0.1))
    with pytest.raises(fq.InputError, match="foot"):
        M.leg_ik(robot, "A", (0, 1), (np.nan, 0.1))
    with pytest.raises(fq.InputError, match="knee"):
        M.leg_ik(robot, "A", (0, 1), (0, 0.1), knee="up")


@pytest.mark.parametrize("leg", "ABCD")
def test_rates_and_accelerations_are_exact(robot, leg):
    # a smooth relative path; references by central differences of the angles
    def path(t):
        hip = np.array([0.3 * t, 1.05 + 0.02 * np.sin(3 * t)])
        foot = np.array([0.2 * np.sin(2 * t), 0.05 * (1 - np.cos(2 * t))])
        return hip, foot

    t, eps = 0.4, 1e-4
    (h0, f0), (hm, fm), (hp, fp) = path(t), path(t - eps), path(t + eps)

    def vel(a, b):
        return (b - a) / (2 * eps)

    def acc(a, m, b):
        return (b - 2 * m + a) / eps**2

    th, thd, thdd = M.leg_ik(
        robot,
        leg,
        h0,
        f0,
        hip_velocity=vel(hm, hp),
        foot_velocity=vel(fm, fp),
        hip_acceleration=acc(hm, h0, hp),
        foot_acceleration=acc(fm, f0, fp),
    )
    thm, thp = M.leg_ik(robot, leg, hm, fm), M.leg_ik(robot, leg, hp, fp)
    # differences with eps = 1e-4: measured 7.5e-10 (rates) and 1.7e-8 (accelerations, round-off
    # ~1e-16 / eps^2); bounds 7x, 9x
    np.testing.assert_allclose(thd, (thp - thm) / (2 * eps), rtol=0, atol=5e-9)
    np.testing.assert_allclose(thdd, (thp - 2 * th + thm) / eps**2, rtol=0, atol=1.5e-7)


def _angles_by_trigonometry(lt, ls, rx, ry, front):
    """The two-link solution as the package computed it before its sines and cosines came
    from the geometry: beta +- acos of the law of cosines, the knee by sin/cos of the thigh."""
    import math

    dist2 = rx * rx + ry * ry
    dist = math.sqrt(dist2)
    beta = math.atan2(rx, -ry)
    gamma = math.acos(min(1.0, max(-1.0, (lt * lt + dist2 - ls * ls) / (2.0 * lt * dist))))
    thigh = beta + gamma if front else beta - gamma
    return thigh, math.atan2(rx - lt * math.sin(thigh), -(ry + lt * math.cos(thigh)))


def test_planner_kernel_matches_angles_then_rates(rng):
    """leg_motion_k (the gait planner's: the rates' sines and cosines from the geometry)
    against leg_ik_k then leg_rates_k (sines and cosines of the angles), 4000 random
    targets of both signs and knee sides, foot velocities ~N(0, 1) m/s and accelerations
    ~N(0, 10) m/s^2: the same angles bit for bit (one geometry serves both), and against
    the trigonometric solution written out here the same thigh angle and the shank's within
    3e-15 rad (measured 8.9e-16 over 20 000 targets); the geometry's sines and cosines
    within 2e-15 of those of the angles (measured 7.5e-16); rates and accelerations within 2e-14 and 5e-13 of
    max(1, |value|) (measured over 20 000 targets: 7.2e-15 and 1.7e-13, the largest at
    targets 1 mm inside the reach, where the leg Jacobian is nearly singular)."""
    from fuzzyquad.model.ik import _leg_geometry_k, leg_ik_k, leg_motion_k, leg_rates_k

    lt, ls = 0.5, 0.7
    ang, rate, acc = np.empty(2), np.empty(2), np.empty(2)
    ang2, rate2, acc2 = np.empty(2), np.empty(2), np.empty(2)
    for _ in range(4000):
        sign, front = float(rng.choice([-1.0, 1.0])), bool(rng.integers(2))
        d, a = rng.uniform(abs(lt - ls) + 1e-3, lt + ls - 1e-3), rng.uniform(-np.pi, np.pi)
        rx, ry = d * np.sin(a), -d * np.cos(a)
        rd, rdd = rng.normal(size=2), 10.0 * rng.normal(size=2)
        assert leg_motion_k(
            lt, ls, sign, rx, ry, rd[0], rd[1], rdd[0], rdd[1], front, ang, rate, acc
        )
        assert leg_ik_k(lt, ls, sign, rx, ry, front, ang2)
        leg_rates_k(lt, ls, sign, ang2, rd, rdd, rate2, acc2)
        assert np.array_equal(ang, ang2)
        thigh, shank = _angles_by_trigonometry(lt, ls, rx, ry, front)
        assert sign * ang[0] == thigh and abs(sign * ang[1] - shank) <= 3e-15
        _, th, sh, st, ct, ss, cs = _leg_geometry_k(lt, ls, rx, ry, front)
        assert (
            max(
                abs(st - np.sin(th)),
                abs(ct - np.cos(th)),
                abs(ss - np.sin(sh)),
                abs(cs - np.cos(sh)),
            )
            <= 2e-15
        )
        assert np.max(np.abs(rate - rate2)) <= 2e-14 * max(1.0, np.max(np.abs(rate2)))
        assert np.max(np.abs(acc - acc2)) <= 5e-13 * max(1.0, np.max(np.abs(acc2)))
    # out of reach: False, nothing written
    ang[:] = 7.0
    assert not leg_motion_k(lt, ls, 1.0, 0.0, -1.3, 0.0, 0.0, 0.0, 0.0, True, ang, rate, acc)
    assert np.all(ang == 7.0)
