"""Unilateral contacts of the native engine: releases, Coulomb sliding, sticking again.

``model.dynamics.sliding_dynamics_k`` is checked against conservation laws it does not
use (the power balance of the energy, the centre of mass's momentum balance), the
release against the complementarity of force and acceleration, and the loop
(``sim.loop``) on runs in which feet release, slide and stick again.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.linalg import null_space

import fuzzyquad as fq
from fuzzyquad.model.dynamics import (
    KNOWN_NOTHING,
    STATUS_INCONSISTENT,
    STATUS_OK,
    applied_force_k,
    dyn_work,
    kinetic_energy,
    mass_matrix,
    potential_energy,
    reduced_dynamics_k,
    sliding_dynamics_k,
)
from fuzzyquad.model.kinematics import center_of_mass, foot_jacobians, foot_positions
from fuzzyquad.model.layout import N_LEGS, N_MOTORS, N_Q
from fuzzyquad.sim.scenario import SensorNoise, TorquePulse

ROBOT = fq.load_robot("paper")
MU = ROBOT.contact.friction
G = 9.81


def _pose():
    return fq.model.standing_pose(ROBOT, foot_offsets=(0.05, -0.03, 0.04, -0.02))


def _rates(q, mask, slide, rng, sliding_speed=0.3):
    """Rates that keep the sticking feet still and the sliding ones on the ground, the
    sliding feet moving against their friction (``v_t`` of sign ``-slide``)."""
    J = foot_jacobians(ROBOT, q)  # (4, 2, 11)
    rows = []
    for m in range(N_LEGS):
        if mask[m]:
            rows.append(J[m, 1])
            if slide[m] == 0.0:
                rows.append(J[m, 0])
    basis = null_space(np.array(rows))
    for _ in range(100):
        qd = basis @ rng.normal(size=basis.shape[1])
        vt = np.array([J[m, 0] @ qd for m in range(N_LEGS)])
        sliding = [m for m in range(N_LEGS) if slide[m] != 0.0]
        if all(vt[m] * slide[m] < 0 for m in sliding):
            return qd * sliding_speed / max(abs(vt[m]) for m in sliding)
    raise AssertionError("no rates with the sliding feet against their friction")


def _sliding(q, qd, mask, slide, v=None, qext=None):
    qdd, forces = np.zeros(N_Q), np.zeros((N_LEGS, 2))
    status = sliding_dynamics_k(
        ROBOT.arrays,
        q,
        qd,
        np.zeros(N_MOTORS) if v is None else v,
        np.array(mask, dtype=np.bool_),
        np.array(slide, dtype=float),
        np.zeros(N_Q) if qext is None else qext,
        qdd,
        forces,
    )
    return status, qdd, forces


def _energy(q, qd):
    return kinetic_energy(ROBOT, q, qd) + potential_energy(ROBOT, q)


def _energy_rate(q, qd, qdd, eps=1e-4):
    """dE/dt along (qd, qdd): central differences with one Richardson step (O(eps^4))."""

    def central(e):
        hi = _energy(q + e * qd + 0.5 * e * e * qdd, qd + e * qdd)
        lo = _energy(q - e * qd + 0.5 * e * e * qdd, qd - e * qdd)
        return (hi - lo) / (2 * e)

    return (4 * central(eps / 2) - central(eps)) / 3


@pytest.mark.parametrize("sliding_legs", [(0,), (1, 2), (0, 1, 2, 3)])
def test_a_sliding_foot_dissipates_mu_fn_vt(sliding_legs):
    """The power balance: dE/dt = qd . Q (motors, their back EMF and damping) minus
    mu F_n |v_t| summed over the sliding feet; the sticking feet do no work. E (with the
    rotors) and its rate are computed from the energy alone, not from the dynamics' terms.
    Measured: agreement to 2e-11 of the dissipated power (the finite differences'
    round-off); asserted to 1e-9."""
    rng = np.random.default_rng(3)
    q = _pose()
    mask = [True] * N_LEGS
    slide = [(MU if m % 2 else -MU) if m in sliding_legs else 0.0 for m in range(N_LEGS)]
    qd = _rates(q, mask, slide, rng)
    v = rng.normal(scale=3.0, size=N_MOTORS)
    status, qdd, forces = _sliding(q, qd, mask, slide, v=v)
    assert status == STATUS_OK
    J = foot_jacobians(ROBOT, q)
    dissipated = 0.0
    for m in sliding_legs:
        fn, ft = forces[m, 1], forces[m, 0]
        assert fn > 0.0
        assert ft == pytest.approx(slide[m] * fn, rel=1e-15)
        dissipated += MU * fn * abs(J[m, 0] @ qd)
    applied = np.zeros(N_Q)
    applied_force_k(ROBOT.arrays, qd, v, np.zeros(N_Q), applied)
    rate = _energy_rate(q, qd, qdd)
    assert rate - qd @ applied == pytest.approx(-dissipated, rel=1e-9, abs=0.0)


def test_all_feet_sliding_the_centre_of_mass_obeys_coulomb():
    """Closed form of a body sliding on Coulomb friction (a block: a_x = mu sigma (g + a_y)):
    with every foot sliding the same way, only the ground's forces act on the centre of
    mass besides gravity (the motors' torques are internal), so
    m a_Gx = mu sigma sum F_n and m (a_Gy + g) = sum F_n. The CoM's acceleration comes from
    the kinematics (second differences along the motion), not from the dynamics.
    Measured: 3e-9 relative (the differences' round-off); asserted to 1e-7."""
    rng = np.random.default_rng(5)
    q = _pose()
    mask = [True] * N_LEGS
    slide = [-MU] * N_LEGS  # friction backwards: the robot slides forwards
    qd = _rates(q, mask, slide, rng)
    status, qdd, forces = _sliding(q, qd, mask, slide, v=rng.normal(scale=3.0, size=N_MOTORS))
    assert status == STATUS_OK

    def second_difference(e):
        com = [center_of_mass(ROBOT, q + s * e * qd + 0.5 * (s * e) ** 2 * qdd) for s in (-1, 0, 1)]
        return (com[2] - 2 * com[1] + com[0]) / e**2

    a = (4 * second_difference(5e-4) - second_difference(1e-3)) / 3  # Richardson: O(e^4)
    total_fn = forces[:, 1].sum()
    mass = ROBOT.arrays.mtot
    assert mass * (a[1] + G) == pytest.approx(total_fn, rel=1e-7)
    assert a[0] == pytest.approx(-MU * (a[1] + G), rel=1e-7)


def test_with_every_foot_sticking_the_sliding_kernel_is_the_reduced_one():
    """No foot sliding: the sliding feet's kernel (KKT, elimination) and the reduced one
    (constraint basis) give the same accelerations and forces; measured 1e-13 of the
    scale, asserted to 1e-10."""
    rng = np.random.default_rng(7)
    q = _pose()
    basis = null_space(foot_jacobians(ROBOT, q).reshape(2 * N_LEGS, N_Q))
    qd = basis @ rng.normal(scale=0.3, size=basis.shape[1])
    mask = np.ones(N_LEGS, dtype=np.bool_)
    v = rng.normal(scale=3.0, size=N_MOTORS)
    status, qdd, forces = _sliding(q, qd, mask, [0.0] * 4, v=v)
    ref_qdd, ref_forces = np.zeros(N_Q), np.zeros((N_LEGS, 2))
    reduced_dynamics_k(
        ROBOT.arrays,
        q,
        qd,
        v,
        mask,
        np.zeros(N_Q),
        ref_qdd,
        ref_forces,
        True,
        KNOWN_NOTHING,
        dyn_work(),
    )
    assert status == STATUS_OK
    np.testing.assert_allclose(qdd, ref_qdd, rtol=0, atol=1e-10 * np.abs(ref_qdd).max())
    np.testing.assert_allclose(forces, ref_forces, rtol=0, atol=1e-10 * np.abs(ref_forces).max())


def test_a_foot_pulled_up_is_released_exactly_at_its_normal_force():
    """Closed form of a release by a pull P on sliding foot A along its own contact force
    (the generalized force (J_y + slide J_x)^T P): on the ground, F_n(P) = F_n(0) - P
    exactly; released (A free), A's normal acceleration is -s F_n(P), s > 0 the foot's
    normal pivot, so it changes sign at the same P = F_n(0): the foot leaves the ground
    exactly when the ground would have to pull (the complementarity of force and
    acceleration). A sticking foot reaches the cone's edge before F_n = 0 unless F_t = 0,
    so a release in a run comes from a sliding foot (or one without tangential force)."""
    q = _pose()
    qd = np.zeros(N_Q)
    J = foot_jacobians(ROBOT, q)
    slide = [-MU, 0.0, 0.0, 0.0]
    on_ground = [True] * N_LEGS
    free = [False, True, True, True]
    _, _, f0 = _sliding(q, qd, on_ground, slide)
    normal_force = f0[0, 1]
    assert normal_force > 10.0
    for factor, leaves in ((1 - 1e-6, False), (1 + 1e-6, True)):
        pull = factor * normal_force
        qext = (J[0, 1] + slide[0] * J[0, 0]) * pull
        _, _, f_held = _sliding(q, qd, on_ground, slide, qext=qext)
        assert f_held[0, 1] == pytest.approx(normal_force - pull, rel=1e-9, abs=1e-9)
        _, qdd_free, _ = _sliding(q, qd, free, slide, qext=qext)
        # the foot's acceleration at rest is J qdd (no velocity terms at qd = 0)
        assert (J[0, 1] @ qdd_free > 0.0) == leaves


def test_painleve_case_is_reported_not_solved():
    """A foot sliding with friction so large that the normal row's pivot (the foot's inverse
    mass along the normal with friction acting) is not positive: Painleve's paradox,
    reported as STATUS_INCONSISTENT. Found by raising the friction factor of a sliding
    foot of a leg leaning forward until the pivot changes sign."""
    q = _pose()
    qd = np.zeros(N_Q)
    found = False
    for factor in (1.0, 3.0, 10.0, 30.0, 100.0):
        for sign in (-1.0, 1.0):
            status, _, _ = _sliding(q, qd, [True] * 4, [sign * factor, 0, 0, 0])
            found = found or status == STATUS_INCONSISTENT
    assert found


def _config(preset="paper", **simulation):
    """A preset with unilateral contacts (unless ``strict_contacts`` is given) and the
    ideal sensors of the paper's law (these tests are about the contacts: the cases
    below were found with them)."""
    cfg = fq.load_config(preset)
    simulation = {"strict_contacts": False, **simulation}
    return dataclasses.replace(
        cfg,
        simulation=dataclasses.replace(cfg.simulation, **simulation),
        sensing=fq.config.Sensing(),
    )


@pytest.fixture(scope="module")
def pushed():
    """The paper's weakest push onset (docs/stability.md): -20 N m for 0.15 s at 8.075 s.
    Under strict (bilateral) contacts the native engine called it slipped on B; MuJoCo
    walks on. With unilateral contacts foot B slides 3.2 mm and sticks again."""
    return fq.simulate(
        _config(), "fuzzy", duration=9.0, perturbations=[TorquePulse(8.075, 0.15, -20.0)]
    )


def test_the_weakest_push_slides_a_foot_that_sticks_again(pushed):
    assert pushed.status == "ok"
    started = pushed.events_of("sliding_started")
    stopped = pushed.events_of("sliding_stopped")
    assert [e["leg"] for e in started] == ["B"]
    assert [e["leg"] for e in stopped] == ["B"]
    assert 8.075 < started[0]["time"] < stopped[0]["time"] < 8.5
    slip = stopped[0]["value"]
    assert 1e-3 < slip < 5e-3  # measured 3.17 mm: below the 5 mm bound, so not slipped
    # while it slides its recorded force is on the cone's edge and its height zero
    t = pushed.t
    sliding = (t > started[0]["time"] + 1e-3) & (t < stopped[0]["time"])
    fn, ft = pushed.forces[sliding, 1, 1], pushed.forces[sliding, 1, 0]
    assert sliding.sum() > 50
    np.testing.assert_allclose(np.abs(ft), MU * fn, rtol=1e-12)
    feet = pushed.feet[sliding, 1]
    assert np.abs(feet[:, 1]).max() < 1e-12
    # it slid the distance its event says, one way (x of the foot moves monotonically)
    x = pushed.feet[(t > started[0]["time"] - 2e-3) & (t < stopped[0]["time"] + 2e-3), 1, 0]
    assert abs(x[-1] - x[0]) == pytest.approx(slip, rel=1e-3)
    assert np.all(np.diff(x) * np.sign(x[-1] - x[0]) >= -1e-12)


def test_strict_contacts_keep_the_old_verdict_of_the_weakest_push():
    r = fq.simulate(
        _config(strict_contacts=True),
        "fuzzy",
        duration=9.0,
        perturbations=[TorquePulse(8.075, 0.15, -20.0)],
    )
    assert r.status == "slipped"
    assert r.events_of("failure")[0]["leg"] == "B"


@pytest.fixture(scope="module")
def nominal():
    return fq.simulate(_config(), "fuzzy", duration=3.0)


def test_a_landing_foot_bounces_and_lands_again_without_penetrating(nominal):
    """At each touchdown the swing leg's voltages hold until the next sample; the ground
    would have to pull on the landed foot until then (strict contacts: pulling_force
    events), so the foot is released and lands again within the sample (measured 0.1-0.35
    ms). The released foot never goes below the ground, and a foot in contact is never
    pulled on at a sample."""
    assert nominal.status == "ok"
    released = nominal.events_of("foot_released")
    relanded = nominal.events_of("foot_relanded")
    touchdowns = nominal.events_of("touchdown")
    assert len(released) == len(relanded) == len(touchdowns) == 3
    for td, rel, land in zip(touchdowns, released, relanded):
        assert td["leg"] == rel["leg"] == land["leg"]
        assert td["time"] == rel["time"]
        assert 0.0 < land["time"] - rel["time"] < 1e-3
        assert land["value"] > 0.0
    assert nominal.feet[:, :, 1].min() > -1e-12
    in_contact = nominal.stance
    assert np.nanmin(nominal.forces[:, :, 1][in_contact]) >= 0.0  # the last row: NaN


def test_before_the_first_touchdown_the_run_is_the_bilateral_one_bit_for_bit(nominal):
    """Until a foot first releases, unilateral and bilateral runs are the same arithmetic."""
    strict = fq.simulate(_config(strict_contacts=True), "fuzzy", duration=3.0)
    first = nominal.events_of("foot_released")[0]["time"]
    before = nominal.t < first - 1e-3
    assert before.sum() > 800
    np.testing.assert_array_equal(nominal.q[before], strict.q[before])
    # after it the two differ by the bounce alone: measured 1e-6 rad over 3 s
    assert np.abs(nominal.q - strict.q).max() < 1e-5


def test_a_controller_told_of_the_bounce_holds_the_foot_above_the_ground():
    """contact_feedback: told that the landed foot left the ground, the controller drives
    that leg as a swing leg towards its support angles and holds the foot 3-4 um above
    the ground (the computed-torque loop's steady error), so it never lands again and the
    run is foot_lifted 5 ms after the first touchdown (measured: A at 0.854 s). Untold
    (the default) the controller keeps asking the ground for the foot's force and the
    foot lands again within 0.35 ms."""
    r = fq.simulate(_config(contact_feedback=True), "fuzzy", duration=1.0)
    assert r.status == "foot_lifted"
    failure = r.events_of("failure")[0]
    assert failure["leg"] == "A" and failure["time"] == pytest.approx(0.854, abs=1e-9)
    hover = r.feet[(r.t > 0.851) & (r.t < 0.854), 0, 1]
    assert np.all((hover > 5e-7) & (hover < 1e-5))


def test_painleves_case_at_the_cone_resolves_by_lift_off():
    """rated at 8% noise (seed 0), unilateral contacts: foot A reaches its cone at 0.074 s
    (the sample's new voltages put it past mu) and sliding has no consistent normal force
    of its own: checked independently with numpy at that state, the Schur complement of
    the sliding foot's normal row (the three other feet held) is negative with friction
    acting (measured -0.0174) and positive without (0.1255). Sliding at zero speed then
    has two solutions, one with F_n = 0; it is consistent because the foot, released,
    accelerates away from the ground (its height's second difference along the motion:
    measured +0.084 m/s^2, asserted > 0.01), so A is released at the same instant
    (lift-off), and the run goes on to a physical verdict: a planned stance foot off the
    ground too long, foot_lifted at 0.201 s (both controllers)."""
    for ctrl in ("fuzzy", "backstepping"):
        r = fq.simulate(_config("rated"), ctrl, 0.5, perturbations=[SensorNoise(0.08)], seed=0)
        assert r.status == "foot_lifted" and r.t[-1] == pytest.approx(0.201, abs=1e-9)
        assert not r.events_of("contact_inconsistent")
        slide = r.events_of("sliding_started")[0]
        release = r.events_of("foot_released")[0]
        assert slide["leg"] == release["leg"] == "A"
        assert slide["time"] == pytest.approx(0.074, abs=1e-3)
        assert release["time"] == slide["time"]
    k = int(round(slide["time"] / 0.001))
    robot = fq.load_robot("rated")
    q, qd, v = r.q[k], r.qd[k], r.voltages[k]
    mu, sign = robot.contact.friction, slide["value"]
    M = mass_matrix(robot, q, armature=True)
    J = foot_jacobians(robot, q)
    C = np.vstack([J[1], J[2], J[3], J[0, 1][None]])
    D = np.vstack([J[1], J[2], J[3], (J[0, 1] + sign * mu * J[0, 0])[None]])

    def pivot(C, D):
        G = C @ np.linalg.solve(M, D.T)
        return G[-1, -1] - G[-1, :-1] @ np.linalg.solve(G[:-1, :-1], G[:-1, -1])

    assert pivot(C, D) < -0.01
    assert pivot(C, C) > 0.1
    qdd, forces = np.zeros(N_Q), np.zeros((N_LEGS, 2))
    mask = np.array([False, True, True, True])
    status = reduced_dynamics_k(
        robot.arrays, q, qd, v, mask, np.zeros(N_Q), qdd, forces, True, KNOWN_NOTHING, dyn_work()
    )
    assert status == STATUS_OK

    def height(e):
        return [
            foot_positions(robot, q + s * e * qd + 0.5 * (s * e) ** 2 * qdd)[0, 1]
            for s in (-1, 0, 1)
        ]

    h = height(1e-4)
    assert (h[2] - 2 * h[1] + h[0]) / 1e-8 > 0.01


def test_a_sliding_foot_that_meets_painleves_case_jams():
    """rated at 8% noise (seed 1): a sliding foot meets Painleve's case while it moves and
    stops by a plastic tangential impact (foot_jammed): each jammed foot was sliding (a
    sliding_started before it and no sliding_stopped between), its impulse is small
    beside the robot's momentum (below its weight times 1 ms; measured 3.7e-6 N s at the
    first), and the run goes on to a physical verdict. (The impulse's sign is not the
    friction's in general: the impact stops every foot in contact at once, and the
    coupling through the body can dominate a slow foot's share. The jam is the plastic
    impact of every foot in contact, ``impact_k``, whose loss of kinetic energy by
    Carnot's theorem tests/test_dynamics.py checks.)"""
    r = fq.simulate(_config("rated"), "fuzzy", 1.0, perturbations=[SensorNoise(0.08)], seed=1)
    assert not r.events_of("contact_inconsistent")
    assert r.status in ("ok", "foot_lifted", "slipped", "fell")
    jams = r.events_of("foot_jammed")
    assert jams
    robot = fq.load_robot("rated")
    weight = robot.total_mass * robot.gravity
    for jam in jams:
        leg, t = jam["leg"], jam["time"]
        start = max(
            e["time"] for e in r.events_of("sliding_started") if e["leg"] == leg and e["time"] <= t
        )
        assert not [
            e for e in r.events_of("sliding_stopped") if e["leg"] == leg and start < e["time"] < t
        ]
        assert abs(jam["value"]) < weight * 1e-3


def test_a_slide_converges_with_the_integration_step():
    """The weakest push's slide of foot B, integrated with 1, 2, 4 and 8 steps per sample:
    it starts at the same sample (8.101 s, where the new voltages put the stuck foot past
    its cone) and stops, located inside a step, at times that converge at the integrator's
    order (measured against 8 steps: 5.4e-11, 3.9e-12, 3.0e-13 s, ratios 14 and 13 for a
    fourth-order method's 16); its length to 1.5e-12 m with one step."""
    runs = {}
    for steps in (1, 2, 4, 8):
        r = fq.simulate(
            _config(substeps=steps),
            "fuzzy",
            9.0,
            perturbations=[TorquePulse(8.075, 0.15, -20.0)],
        )
        assert r.status == "ok"
        start, stop = r.events_of("sliding_started")[0], r.events_of("sliding_stopped")[0]
        runs[steps] = (start["time"], stop["time"], stop["value"])
    assert {t for t, _, _ in runs.values()} == {8.101}
    error = {n: abs(runs[n][1] - runs[8][1]) for n in (1, 2, 4)}
    assert error[1] < 2e-10
    assert error[2] < error[1] / 8 and error[4] < error[2] / 8
    assert abs(runs[1][2] - runs[8][2]) < 1e-11
