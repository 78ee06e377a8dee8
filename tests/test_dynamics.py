"""Dynamics: conservation laws, constrained dynamics, statics, singular contacts, impacts."""

from __future__ import annotations

import warnings

import numba as nb
import numpy as np
import pytest
from conftest import null_space, random_state

import fuzzyquad as fq
from fuzzyquad.model.dynamics import energy_k, forward_dynamics_k

M = fq.model
STANCES = ["ABCD", "BCD", "ACD", "ABD", "ABC", "AB", "CD", "A", ""]


def test_mass_matrix_symmetric_positive_definite(robot, literal_robot, rng):
    for r in (robot, literal_robot):
        for _ in range(50):
            q, _ = random_state(r, rng, spread=1.5)
            for armature in (False, True):
                Mq = M.mass_matrix(r, q, armature=armature)
                np.testing.assert_array_equal(Mq, Mq.T)
                # measured min eigenvalue 0.196 (links), 0.211 (with rotors); bound 10x below
                assert np.linalg.eigvalsh(Mq).min() > 0.02


def test_gravity_is_gradient_of_potential(robot, rng):
    q, _ = random_state(robot, rng)
    G = M.bias_forces(robot, q, np.zeros(11))
    eps = 1e-6
    grad = [
        (M.potential_energy(robot, q + eps * e) - M.potential_energy(robot, q - eps * e))
        / (2 * eps)
        for e in np.eye(11)
    ]
    # measured 2.7e-8 (round-off of the differences, |G| ~ 500); bound 7.5x
    np.testing.assert_allclose(G, grad, rtol=0, atol=2e-7)


def test_bias_is_lagrangian_velocity_terms(robot, rng):
    """h - G = Mdot qd - d/dq (qd^T M qd / 2), from the Lagrangian (4), by differences."""
    q, qd = random_state(robot, rng)
    eps = 1e-6
    Mdot = (M.mass_matrix(robot, q + eps * qd) - M.mass_matrix(robot, q - eps * qd)) / (2 * eps)
    dK = [
        (qd @ M.mass_matrix(robot, q + eps * e) @ qd - qd @ M.mass_matrix(robot, q - eps * e) @ qd)
        / (4 * eps)
        for e in np.eye(11)
    ]
    h = M.bias_forces(robot, q, qd) - M.bias_forces(robot, q, np.zeros(11))
    # measured 6.4e-9 (|h| ~ 34); bound 8x
    np.testing.assert_allclose(h, Mdot @ qd - np.array(dK), rtol=0, atol=5e-8)


@nb.njit(cache=True)
def _rk4_free(A, q, qd, v, qext, dt, steps, every):
    """Free flight (no contacts) by classical RK4; energy (ke + pe) every ``every`` steps."""
    n = q.size
    mask = np.zeros(4, dtype=np.bool_)
    fh = np.zeros((4, 2))
    forces = np.empty((4, 2))
    out = np.empty((steps // every + 1, 2 * n + 1))
    x = np.concatenate((q, qd))
    k = np.empty((4, 2 * n))
    a = np.empty(n)
    row = 0
    for s in range(steps + 1):
        if s % every == 0:
            ke, pe = energy_k(A, x[:n], x[n:], True)
            out[row, : 2 * n] = x
            out[row, 2 * n] = ke + pe
            row += 1
        if s == steps:
            break
        for stage in range(4):
            xs = x.copy()
            if stage > 0:
                c = 0.5 if stage < 3 else 1.0
                xs += c * dt * k[stage - 1]
            forward_dynamics_k(A, xs[:n], xs[n:], v, mask, qext, fh, 0.0, 0.0, a, forces)
            k[stage, :n] = xs[n:]
            k[stage, n:] = a
        x += dt / 6.0 * (k[0] + 2 * k[1] + 2 * k[2] + k[3])
    return out


def test_free_flight_conserves_energy(robot, rng):
    """No damping, no voltage, no contacts: total energy is constant (RK4, dt = 1e-4 s, 2 s)."""
    r = robot.with_overrides({"motor.B_m": 0.0, "motor.K_E": 0.0})
    q, qd = random_state(r, rng, speed=2.0)
    traj = _rk4_free(r.arrays, q, qd, np.zeros(8), np.zeros(11), 1e-4, 20000, 100)
    E = traj[:, -1]
    ke0 = M.kinetic_energy(r, q, qd)
    drift = np.abs(E - E[0]).max() / ke0
    assert ke0 > 10.0  # a real motion
    assert np.ptp(traj[:, 2:11]) > 1.0  # the links swung
    assert drift < 4e-12, drift  # measured 3.8e-13 (RK4, dt = 1e-4 s); bound 10x


def test_damping_dissipates(robot, rng):
    q, qd = random_state(robot, rng, speed=2.0)
    traj = _rk4_free(robot.arrays, q, qd, np.zeros(8), np.zeros(11), 1e-4, 5000, 500)
    assert np.all(np.diff(traj[:, -1]) < 0)


def _momenta(robot, q, qd):
    coms = M.link_com_positions(robot, q)
    eps = 1e-7
    vel = (
        M.link_com_positions(robot, q + eps * qd) - M.link_com_positions(robot, q - eps * qd)
    ) / (2 * eps)
    m = np.array(robot.links.mass)
    p = m @ vel
    sign = np.array([-1, -1, 1, 1, 1, 1, 1, 1, 1.0])  # leg A's angles are clockwise
    omega = sign * qd[2:]
    L = np.sum(m * (coms[:, 0] * vel[:, 1] - coms[:, 1] * vel[:, 0])) + np.sum(
        np.array(robot.links.inertia) * omega
    )
    return p, L


def test_zero_gravity_conserves_momentum(robot, rng):
    """Gravity off: motor torques (voltages, damping, rotors) are internal, so linear and
    angular momentum of the links are conserved."""
    r = robot.with_overrides({"gravity": 0.0})
    q, qd = random_state(r, rng, speed=2.0)
    v = rng.uniform(-20, 20, size=8)
    traj = _rk4_free(r.arrays, q, qd, v, np.zeros(11), 1e-4, 10000, 1000)
    p0, L0 = _momenta(r, q, qd)
    assert np.abs(p0).max() > 1.0 and abs(L0) > 1.0
    for row in traj:
        p, L = _momenta(r, row[:11], row[11:22])
        # measured 1.1e-9 |p0| and 4.4e-9 |L0| (the difference quotients in _momenta); bounds 9x, 7x
        np.testing.assert_allclose(p, p0, rtol=0, atol=1e-8 * np.abs(p0).max())
        assert abs(L - L0) < 3e-8 * abs(L0)
    assert np.ptp(traj[:, 2:11]) > 0.5


def test_free_fall_momentum(robot, rng):
    """Gravity on, no contacts, motors driven: the only external force is the weight, so
    p_x stays, p_y falls by m g t and the angular momentum about the CoM stays (measured
    6.8e-8 N s against |p0| = 99 and m g t up to 530 N s, 3.2e-8 against |L_c| = 27;
    bounds 7x, 9x)."""
    q, qd = random_state(robot, rng, speed=2.0)
    v = rng.uniform(-20, 20, size=8)
    traj = _rk4_free(robot.arrays, q, qd, v, np.zeros(11), 1e-4, 10000, 1000)  # a row each 0.1 s

    def about_com(q, qd):
        p, L = _momenta(robot, q, qd)
        c = M.center_of_mass(robot, q)
        return p, L - (c[0] * p[1] - c[1] * p[0])

    p0, L0 = about_com(q, qd)
    weight = robot.total_mass * robot.gravity
    for i, row in enumerate(traj):
        p, L = about_com(row[:11], row[11:22])
        np.testing.assert_allclose(p, p0 + np.array([0.0, -weight * 0.1 * i]), rtol=0, atol=5e-7)
        assert abs(L - L0) < 3e-7


def _com_acceleration(robot, q, qd, qdd):
    """Second derivative of the CoM along q(t) = q + qd t + qdd t^2 / 2 at t = 0, by central
    second differences with Richardson extrapolation (steps 1e-3 and 5e-4): O(eps^4)
    truncation and round-off ~1e-16 / eps^2, so about 2e-9 m/s^2. (A single second
    difference at 1e-5, used before, has round-off ~1e-5 m/s^2, ~5e-4 N on the robot.)"""

    def c(t):
        return M.center_of_mass(robot, q + qd * t + 0.5 * qdd * t * t)

    def d2(eps):
        return (c(eps) - 2 * c(0.0) + c(-eps)) / eps**2

    eps = 1e-3
    return (4 * d2(eps / 2) - d2(eps)) / 3


@pytest.mark.parametrize("stance", STANCES)
def test_constraint_and_momentum_balance(robot, rng, stance):
    for _ in range(5):
        q, qd = random_state(robot, rng)
        v = rng.uniform(-30, 30, size=8)
        tau = rng.uniform(-50, 50)
        qdd, F = M.forward_dynamics(robot, q, qd, v, stance, M.body_torque(tau))
        mask = M.stance_mask(stance)
        J = M.foot_jacobians(robot, q)
        resid = np.einsum("fij,j->fi", J, qdd) + M.foot_bias(robot, q, qd)
        assert np.abs(resid[mask]).max(initial=0) < 4e-13  # measured 4.1e-14; bound 10x
        # Newton for the whole robot: sum of contact forces + weight = m * CoM acceleration
        # (over all four feet, so it also catches a force on a swinging foot)
        weight = np.array([0.0, -robot.total_mass * robot.gravity])
        ma = robot.total_mass * _com_acceleration(robot, q, qd, qdd)
        # measured 1.1e-7 N (|ma| up to 570 N; the differences' round-off); bound 9x
        np.testing.assert_allclose(F.sum(axis=0) + weight, ma, rtol=0, atol=1e-6)


def test_momentum_balance_exact_with_jacobian_of_com(robot, rng):
    """The same balance to round-off with an exact CoM acceleration (link accelerations by J and Jdot)."""
    from fuzzyquad.model.kinematics import directions_k, point_bias_k, point_jacobian_k
    from fuzzyquad.model.layout import COM

    A = robot.arrays
    for stance in ("ABCD", "BCD", "AC"):
        q, qd = random_state(robot, rng)
        v = rng.uniform(-30, 30, size=8)
        qdd, F = M.forward_dynamics(robot, q, qd, v, stance)
        d, dp = np.empty((9, 2)), np.empty((9, 2))
        directions_k(A, q, d, dp)
        ma = np.zeros(2)
        for k, p in enumerate(COM):
            Jk = np.empty((2, 11))
            b = np.empty(2)
            point_jacobian_k(A, p, dp, Jk, 0)
            point_bias_k(A, p, d, qd, b, 0)
            ma += A.mass[k] * (Jk @ qdd + b)
        # measured 7.1e-14 N (|ma| up to 460 N); bound 7x
        np.testing.assert_allclose(
            F.sum(axis=0) + [0, -robot.total_mass * robot.gravity], ma, rtol=0, atol=5e-13
        )


def test_holding_voltages_hold_a_bent_knee_pose(robot):
    q = M.standing_pose(robot, 1.05, foot_offsets=(0.05, -0.1, 0.08, -0.02))
    v, _F_static = M.holding_voltages(robot, q)
    qdd, F = M.forward_dynamics(robot, q, np.zeros(11), v, "ABCD")
    assert np.abs(qdd).max() < 5e-13  # measured 5.7e-14; bound 9x
    # measured 1.5e-13 N (weight 530 N); bound 7x
    np.testing.assert_allclose(
        F.sum(axis=0), [0.0, robot.total_mass * robot.gravity], rtol=0, atol=1e-12
    )
    assert np.all(F[:, 1] > 0)  # the ground pushes
    assert 0 < np.abs(v).max() < robot.motors.V_t  # within the supply (measured 44.2 V of 48 V)


def test_straight_legs_are_detected_not_nan(robot, rng):
    q = np.zeros(11)
    q[1] = 1.2  # four straight vertical legs: the 8 foot constraints have rank 6
    qd = np.zeros(11)
    v = rng.uniform(-5, 5, size=8)
    with pytest.warns(fq.SingularContactWarning, match="rank deficient"):
        qdd, F = M.forward_dynamics(robot, q, qd, v, "ABCD")
    assert np.all(np.isfinite(qdd)) and np.all(np.isfinite(F))
    J = M.foot_jacobians(robot, q).reshape(8, 11)
    assert (
        np.abs(J @ qdd + M.foot_bias(robot, q, qd).ravel()).max() < 1e-13
    )  # measured 1.4e-14; bound 7x
    # measured 0 (bit-identical); bound a few ulp of 530 N
    np.testing.assert_allclose(F.sum(axis=0)[1], robot.total_mass * robot.gravity, rtol=1e-15)
    with pytest.raises(fq.SingularContactError):
        M.forward_dynamics(robot, q, qd, v, "ABCD", singular="raise")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, _, status = M.forward_dynamics(
            robot, q, qd, v, "ABCD", singular="ignore", return_status=True
        )
    assert status == M.STATUS_RANK_DEFICIENT
    qd_plus, _imp, status = M.impact(
        robot, q, rng.normal(size=11), "ABCD", singular="ignore", return_status=True
    )
    assert status == M.STATUS_RANK_DEFICIENT and np.all(np.isfinite(qd_plus))
    assert np.abs(J @ qd_plus).max() < 3e-14  # measured 3.1e-15; bound 10x


def test_baumgarte_pulls_feet_back(robot):
    q = M.standing_pose(robot, 1.05)
    feet = M.foot_positions(robot, q)
    q_off = q.copy()
    q_off[1] += 1e-3  # lift the robot: feet 1 mm above their footholds
    v, _ = M.holding_voltages(robot, q)
    qdd, _ = M.forward_dynamics(
        robot, q_off, np.zeros(11), v, "ABCD", footholds=feet, baumgarte=(20.0, 100.0)
    )
    acc_feet = M.foot_jacobians(robot, q_off) @ qdd
    np.testing.assert_allclose(
        acc_feet[:, 1], -100.0 * 1e-3, rtol=0, atol=2e-13
    )  # measured 2.2e-14; bound 9x
    with pytest.raises(fq.InputError, match="footholds"):
        M.forward_dynamics(robot, q, np.zeros(11), v, "ABCD", baumgarte=(0, 1))


def touchdown_state(robot, rng, landing="A"):
    """Feet other than `landing` on the ground and at rest; the landing foot moves down."""
    q = M.standing_pose(robot, 1.05, foot_offsets=(0.15, -0.1, 0.1, -0.05))
    q[2:] += 0.05 * rng.uniform(-1, 1, size=9)  # off the exact stance, for generality
    stance = "".join(l for l in "ABCD" if l != landing)
    J = M.foot_jacobians(robot, q)[M.stance_mask(stance)].reshape(-1, 11)
    N = null_space(J)
    qd = N @ rng.normal(size=N.shape[1])
    k = "ABCD".index(landing)
    Jl = M.foot_jacobians(robot, q)[k]
    # make sure the landing foot comes down
    qd = qd - (0.3 + Jl[1] @ qd) * (N @ np.linalg.lstsq(Jl[1:2] @ N, [1.0], rcond=None)[0])
    assert Jl[1] @ qd < 0
    return q, qd, stance


@pytest.mark.boundscheck
@pytest.mark.parametrize("landing", "ABCD")
def test_impact_is_plastic_and_matches_eq_9(robot, literal_robot, rng, landing):
    for r in (robot, literal_robot):
        q, qd, _ = touchdown_state(r, rng, landing)
        qd_plus, imp = M.impact(r, q, qd, "ABCD")
        # every foot on the ground after the impact is at rest
        np.testing.assert_allclose(
            M.foot_velocities(r, q, qd_plus), 0.0, atol=1e-14
        )  # measured 1.6e-15; bound 6x
        Mt = M.mass_matrix(r, q, armature=True)
        # kinetic energy (links and rotors) is lost, by Carnot's theorem for a plastic impact:
        # KE- - KE+ = (qd- - qd+)^T Mt (qd- - qd+) / 2 > 0 (the landing foot moves down)
        loss = M.kinetic_energy(r, q, qd) - M.kinetic_energy(r, q, qd_plus)
        jump = qd - qd_plus
        assert loss > 0
        assert loss == pytest.approx(
            0.5 * jump @ Mt @ jump, rel=1e-13
        )  # measured 1.1e-14; bound 9x
        # eq (9) written out directly with numpy's inverse
        J = M.foot_jacobians(r, q).reshape(8, 11)
        Minv = np.linalg.inv(Mt)
        eq9 = qd + Minv @ J.T @ np.linalg.inv(J @ Minv @ J.T) @ (-J @ qd)
        np.testing.assert_allclose(
            qd_plus, eq9, rtol=0, atol=3e-14
        )  # measured 3.2e-15 (|qd+| ~ 1); bound 9x
        # impulse balance: Mt (qd+ - qd-) = J^T Lambda
        # measured 1.3e-13 (|J^T Lambda| up to 47); bound 8x
        np.testing.assert_allclose(Mt @ (qd_plus - qd), J.T @ imp.ravel(), rtol=0, atol=1e-12)


@pytest.mark.boundscheck
def test_impact_without_contacts_changes_nothing(robot, rng):
    q, qd = random_state(robot, rng)
    qd_plus, imp = M.impact(robot, q, qd, "")
    np.testing.assert_array_equal(qd_plus, qd)
    assert not imp.any()


def test_motor_model(robot, rng):
    """tau = N K_T/R_a v - N^2 (B_m + K_T K_E/R_a) r_dot; i = (v - K_E N r_dot)/R_a (eqs 10-11)."""
    _q, qd = random_state(robot, rng)
    v = rng.uniform(-48, 48, size=8)
    rdot = M.selection_matrix() @ qd
    N, KT, KE, R, B = 10.0, 0.48, 0.28, 5.3, 64e-4
    i = (v - KE * N * rdot) / R
    # measured 0 (bit-identical, |i| up to 9); bound a few ulp
    np.testing.assert_allclose(M.motor_currents(robot, qd, v), i, rtol=1e-15, atol=1e-15)
    # torque at the joint = N * (K_T i - B_m * motor speed)
    # measured 7.1e-15 (|tau| up to 45); bound 7x
    np.testing.assert_allclose(
        M.motor_torques(robot, qd, v), N * (KT * i - B * N * rdot), rtol=0, atol=5e-14
    )
    sat = robot.with_overrides({"motor.saturate": True})
    # measured 0 (bit-identical); bound a few ulp of 43.5 N m
    np.testing.assert_allclose(
        M.motor_torques(sat, np.zeros(11), np.full(8, 100.0)), N * KT / R * 48.0, rtol=1e-15
    )


def test_forward_dynamics_input_errors(robot):
    q = M.standing_pose(robot)
    with pytest.raises(fq.InputError, match="stance: unknown leg 'E'"):
        M.forward_dynamics(robot, q, np.zeros(11), np.zeros(8), "ABE")
    with pytest.raises(fq.InputError, match=r"voltages: expected shape \(8,\)"):
        M.forward_dynamics(robot, q, np.zeros(11), np.zeros(9), "ABCD")
    with pytest.raises(fq.InputError, match=r"voltages\[2\]: must be finite"):
        M.forward_dynamics(robot, q, np.zeros(11), [0, 0, np.nan, 0, 0, 0, 0, 0], "ABCD")
    with pytest.raises(fq.InputError, match="singular"):
        M.forward_dynamics(robot, q, np.zeros(11), np.zeros(8), "ABCD", singular="maybe")


@pytest.mark.parametrize("stance", STANCES)
def test_reduced_dynamics_equal_kkt(robot, literal_robot, rng, stance):
    """The simulator's reduced-coordinate dynamics against the KKT system, to round-off."""
    from fuzzyquad.model.dynamics import KNOWN_NOTHING, dyn_work, reduced_dynamics_k

    mask = M.stance_mask(stance)
    for r in (robot, literal_robot):
        for _ in range(5):
            q, qd = random_state(r, rng)
            v = rng.uniform(-30, 30, size=8)
            ext = M.body_torque(rng.uniform(-100, 100))
            qdd_ref, F_ref = M.forward_dynamics(r, q, qd, v, stance, ext)
            qdd, F = np.empty(11), np.empty((4, 2))
            status = reduced_dynamics_k(
                r.arrays, q, qd, v, mask, ext, qdd, F, True, KNOWN_NOTHING, dyn_work()
            )
            assert status == M.STATUS_OK
            # measured 1.6e-14 and 3.4e-14 of the scale; bounds 6x, 9x
            np.testing.assert_allclose(
                qdd, qdd_ref, rtol=0, atol=1e-13 * max(1.0, np.abs(qdd_ref).max())
            )
            np.testing.assert_allclose(F, F_ref, rtol=0, atol=3e-13 * max(1.0, np.abs(F_ref).max()))


@pytest.mark.boundscheck
@pytest.mark.parametrize("stance", ["A", "AC", "BCD"])
def test_constrained_motion_conserves_energy(robot, rng, stance):
    """Feet held by the contact constraints, motors off (v = 0, B_m = K_E = 0: no damping),
    gravity on: the loop's reduced dynamics integrated by RK4 for 0.3 s keep
    ``T + V`` to 3e-10, 2e-9 and 3e-8 of the kinetic energy at h = 1 ms (measured 8.3e-11,
    5.3e-10, 1.3e-8),
    and the error is RK4's: halving h divides it by 16 (measured 16.0-16.1; bound 14-18),
    so the continuous constrained dynamics conserve energy exactly, as the constraint
    forces of feet at rest do no work."""
    from fuzzyquad.model.dynamics import KNOWN_NOTHING, dyn_work, reduced_dynamics_k

    free = robot.with_overrides({"motor.B_m": 0.0, "motor.K_E": 0.0})
    mask = M.stance_mask(stance)
    ws, qext, v = dyn_work(), np.zeros(11), np.zeros(8)

    def acc(q, qd):
        qdd, forces = np.empty(11), np.empty((4, 2))
        assert (
            reduced_dynamics_k(
                free.arrays, q, qd, v, mask, qext, qdd, forces, True, KNOWN_NOTHING, ws
            )
            == 0
        )
        return qdd

    def energy(q, qd):
        return M.kinetic_energy(free, q, qd) + M.potential_energy(free, q)

    def worst_energy_error(q, qd, h, duration=0.3):
        e0, worst = energy(q, qd), 0.0
        for _ in range(int(round(duration / h))):
            a1 = acc(q, qd)
            q2, qd2 = q + h / 2 * qd, qd + h / 2 * a1
            a2 = acc(q2, qd2)
            q3, qd3 = q + h / 2 * qd2, qd + h / 2 * a2
            a3 = acc(q3, qd3)
            q4, qd4 = q + h * qd3, qd + h * a3
            a4 = acc(q4, qd4)
            q, qd = (
                q + h / 6 * (qd + 2 * qd2 + 2 * qd3 + qd4),
                qd + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4),
            )
            worst = max(worst, abs(energy(q, qd) - e0))
        return worst

    q, qd = random_state(free, rng)
    N = null_space(M.foot_jacobians(free, q)[mask].reshape(-1, 11))
    qd = N @ (N.T @ qd)  # the stance feet at rest
    kinetic = M.kinetic_energy(free, q, qd)
    coarse, fine = worst_energy_error(q, qd, 1e-3), worst_energy_error(q, qd, 5e-4)
    assert coarse < {"A": 3e-10, "AC": 2e-9, "BCD": 3e-8}[stance] * kinetic
    assert 14.0 < coarse / fine < 18.0


def test_an_impact_on_feet_at_rest_changes_nothing(robot, rng):
    """Plastic impact, applied twice: the second finds the feet at rest already and leaves
    the velocities as they are (measured 4.6e-16 of their scale; bound 5e-15) with no impulse
    (measured 2.9e-15 N s; bound 3e-14)."""
    for stance in ("ABCD", "BCD", "AC"):
        q, qd = random_state(robot, rng)
        qd_plus, _ = M.impact(robot, q, qd, stance)
        again, impulses = M.impact(robot, q, qd_plus, stance)
        np.testing.assert_allclose(
            again, qd_plus, rtol=0, atol=5e-15 * max(1.0, np.abs(qd_plus).max())
        )
        assert np.abs(impulses).max() < 3e-14


def test_statics_in_closed_form(robot):
    """Holding a bent-knee pose on feet A and C (B and D in the air), against hand statics
    (no model code but the positions): the vertical forces by the lever rule about the CoM,
    F_Cy = m g (x_com - x_A) / (x_C - x_A), and each airborne leg's motor torques by the
    gravity moments about its joints, knee = m_shank g (x_shank - x_knee), hip = the sum over
    thigh and shank of m g (x_c - x_hip) (measured to 1.7e-13 N of 308 N and 2.3e-14 N m;
    bounds 1e-12 N and 2e-13 N m)."""
    from fuzzyquad.model.layout import LEG_LINKS

    q = M.standing_pose(robot, 1.05, foot_offsets=(0.05, -0.1, 0.08, -0.02))
    v, forces = M.holding_voltages(robot, q, "AC")
    qdd, _ = M.forward_dynamics(robot, q, np.zeros(11), v, "AC")
    assert np.abs(qdd).max() < 5e-13  # it does hold (measured 5.4e-14)
    pts, m, g = M.points(robot, q), robot.arrays.mass, robot.gravity
    weight = robot.total_mass * g
    x_com, x_a, x_c = M.center_of_mass(robot, q)[0], pts["foot"][0, 0], pts["foot"][2, 0]
    f_c = weight * (x_com - x_a) / (x_c - x_a)
    assert forces[2, 1] == pytest.approx(f_c, abs=1e-12) and forces[0, 1] == pytest.approx(
        weight - f_c, abs=1e-12
    )
    assert np.all(forces[[1, 3]] == 0.0)
    torques = M.motor_torques(robot, np.zeros(11), v)
    for leg, hip in (("B", "rear_hip"), ("D", "front_hip")):
        i = "ABCD".index(leg)
        thigh, shank, _ = LEG_LINKS[leg]
        knee = m[shank] * g * (pts["com"][shank, 0] - pts["knee"][i, 0])
        hip_torque = sum(m[j] * g * (pts["com"][j, 0] - pts[hip][0]) for j in (thigh, shank))
        assert torques[2 * i + 1] == pytest.approx(knee, abs=2e-13), leg
        assert torques[2 * i] == pytest.approx(hip_torque, abs=2e-13), leg


def test_read_only_inputs_reuse_the_compiled_kernel(robot):
    """The wrappers hand their kernels writeable copies: a read-only state (a row of a
    SimResult) gives the same result from the same compiled copy, instead of making numba
    compile the kernel again for read-only arrays (8-13 s each, measured)."""
    q, qd = random_state(robot, np.random.default_rng(3))
    v = np.linspace(-5.0, 5.0, 8)
    expected = fq.model.forward_dynamics(robot, q, qd, v, "ABD")
    before = len(forward_dynamics_k.signatures)
    frozen = [x.copy() for x in (q, qd, v)]
    for x in frozen:
        x.flags.writeable = False
    got = fq.model.forward_dynamics(robot, *frozen, np.array([True, True, False, True]))
    assert len(forward_dynamics_k.signatures) == before
    for a, b in zip(got, expected):
        assert np.array_equal(a, b)
