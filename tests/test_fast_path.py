"""The fast path of the loop against reference formulations and the run before it.

The speed-ups of the compiled loop (docs/dev/profile-notes.md: leg-wise products with
the constraint basis and the contact Jacobians, one specialization of the RK4 stage,
element-wise copies, Jacobi eigenvalues on the rank-deficient path, the later RK4 stages'
link directions turned from the first's) change the order of a few floating-point operations and nothing else; these
tests hold them to that.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import random_state

import fuzzyquad as fq
from fuzzyquad._linalg import symmetric_eigen
from fuzzyquad.control.backstepping import CTRL_SINGULAR, control_k, ctrl_work
from fuzzyquad.model import dynamics as M
from fuzzyquad.model.layout import N_Q, SHANK_Q, THIGH_Q, same_model
from fuzzyquad.sim import simulate

REFERENCE = Path(__file__).parent / "data" / "nominal_before_speedup.npz"
#: The bilateral ground: the golden file, the finer integration and the counts below were
#: measured on it (on the unilateral default each touchdown also bounces, see
#: tests/test_contacts.py; the shared model's equality is checked on both).
STRICT = {"simulation.strict_contacts": True}


@pytest.fixture(scope="module")
def walks():
    cfg = fq.load_config("paper", STRICT)
    return {name: simulate(cfg, name, 20.0) for name in ("fuzzy", "backstepping")}


def test_nominal_walks_match_the_run_before_the_speedup(walks):
    """Both nominal walks against tests/data/nominal_before_speedup.npz, the suite's golden
    file of the nominal walk, recorded (every 10th sample) with commit 1b8afe7, the loop
    before the speed-ups, which integrated with the classical RK4: the angles to 5e-11 rad, the rates to 5e-10 rad/s, the
    touchdowns to 1e-10 s (the issue asks 1e-9 rad). Measured 1.2e-11 rad, 1.2e-10 rad/s and 2.2e-11 s since the
    loop integrates with the Runge-Kutta-Nystrom step, each integrator's truncation
    error (both within 4e-11 rad of a 16-step reference, the next test); 1.3e-14 rad,
    3.6e-13 rad/s and 5.9e-14 s before it, when the speed-ups changed only the order of
    floating-point operations."""
    ref = np.load(REFERENCE)
    assert str(ref["commit"]).startswith("1b8afe7")
    for name, r in walks.items():
        assert r.status == "ok"
        np.testing.assert_allclose(
            r.q[::10], ref[f"{name}_q"], rtol=0, atol=5e-11, err_msg=f"{name} q"
        )
        np.testing.assert_allclose(
            r.qd[::10], ref[f"{name}_qd"], rtol=0, atol=5e-10, err_msg=f"{name} qd"
        )
        touchdowns = [e["time"] for e in r.events_of("touchdown")]
        np.testing.assert_allclose(touchdowns, ref[f"{name}_touchdowns"], rtol=0, atol=1e-10)


def test_nominal_walks_match_a_finer_integration(walks):
    """The fast path (one Runge-Kutta-Nystrom step per 1 ms sample) against a reference
    path, the same walks with 16 steps per sample, over the whole 20 s: angles to 1e-10
    rad (the issue asks 1e-9; measured 3.8e-11 for both controllers, 2.6e-11 with the
    classical RK4 before), rates to 2e-9 rad/s (measured 6.2e-10), the 23 touchdowns to
    3e-10 s (measured 9.6e-11)."""
    for name, r in walks.items():
        ref = simulate(fq.load_config("paper", {"simulation.substeps": 16, **STRICT}), name, 20.0)
        assert r.status == ref.status == "ok"
        np.testing.assert_allclose(r.q, ref.q, rtol=0, atol=1e-10, err_msg=f"{name} q")
        np.testing.assert_allclose(r.qd, ref.qd, rtol=0, atol=2e-9, err_msg=f"{name} qd")
        touchdowns = [[e["time"] for e in x.events_of("touchdown")] for x in (r, ref)]
        assert len(touchdowns[0]) == 23
        np.testing.assert_allclose(*touchdowns, rtol=0, atol=3e-10)


def test_reduced_dynamics_equal_kkt_along_the_walk(robot, walks):
    """At every 20th recorded state of the fuzzy walk, with its stance and voltages, the
    loop's reduced dynamics against the plain KKT system (the reference formulation):
    accelerations to 1.5e-13 of their scale (measured 1.01e-13 at the worst of the 1001
    states, 8.4e-14 at the next; 8.4e-14 at worst on the walk before the touchdowns moved
    by 1e-13 s with the Illinois root finder: round-off of two formulations, which depends
    on the state), forces to 3e-13 of theirs (measured 1.3e-15; test_dynamics.py bounds
    both at 1e-13 and 3e-13 on random states)."""
    r = walks["fuzzy"]
    ws = M.dyn_work()
    qext = np.zeros(N_Q)
    qdd, forces = np.empty(N_Q), np.empty((4, 2))
    for k in range(0, r.t.size, 20):
        q, qd, v = (x[k].copy() for x in (r.q, r.qd, r.voltages))
        stance = r.stance[k].copy()
        qdd_ref, forces_ref = M.forward_dynamics(robot, q, qd, v, stance)
        status = M.reduced_dynamics_k(
            robot.arrays, q, qd, v, stance, qext, qdd, forces, True, M.KNOWN_NOTHING, ws
        )
        assert status == M.STATUS_OK
        np.testing.assert_allclose(
            qdd, qdd_ref, rtol=0, atol=1.5e-13 * max(1.0, np.abs(qdd_ref).max())
        )
        np.testing.assert_allclose(
            forces, forces_ref, rtol=0, atol=3e-13 * max(1.0, np.abs(forces_ref).max())
        )
        # the directions of q are now in ws: the loop's first stage reuses them, bit for bit
        qdd_known, forces_known = np.empty(N_Q), np.empty((4, 2))
        M.reduced_dynamics_k(
            robot.arrays,
            q,
            qd,
            v,
            stance,
            qext,
            qdd_known,
            forces_known,
            True,
            M.KNOWN_DIRECTIONS,
            ws,
        )
        assert np.array_equal(qdd_known, qdd) and np.array_equal(forces_known, forces)


def test_the_step_is_fourth_order():
    """The loop's integrator over the first 0.8 s of the nominal walk (a lift-off, no
    touchdown), 1, 2 and 4 steps per sample against 32: halving the step divides the
    error by 2^4 = 16 for a fourth-order method (measured 16.1 and 15.8 for the angles
    and the rates alike; a third-order one would give 8), bounds 13-19."""

    def run(steps):
        return simulate(
            fq.load_config("paper", {"simulation.substeps": steps, **STRICT}), "fuzzy", 0.8
        )

    ref = run(32)
    err = {
        n: [np.abs(getattr(run(n), f) - getattr(ref, f)).max() for f in ("q", "qd")]
        for n in (1, 2, 4)
    }
    for coarse, fine in ((1, 2), (2, 4)):
        for i in range(2):
            assert 13.0 < err[coarse][i] / err[fine][i] < 19.0, err


def test_known_position_reuses_the_angles_part(robot, walks):
    """At every 20th recorded state of the fuzzy walk: an evaluation at other rates and
    voltages with ``KNOWN_POSITION`` after one at the same angles (what the step's third
    stage does after its second) gives the accelerations and forces of a full evaluation
    bit for bit, and leaves the factorization marked; it is handed angles 0.01 rad off,
    which it must not read (a full evaluation there differs): what it returns comes from
    the angles' part it kept; on a DynWork with no factorization
    (a fresh one, or after the KKT fallback) it computes everything but the directions."""
    r = walks["fuzzy"]
    qext = np.zeros(N_Q)
    ws = M.dyn_work()
    rng = np.random.default_rng(5)
    out = [np.empty(N_Q), np.empty((4, 2)), np.empty(N_Q), np.empty((4, 2))]
    for k in range(0, r.t.size, 20):
        q, qd, v = (x[k].copy() for x in (r.q, r.qd, r.voltages))
        stance = r.stance[k].copy()
        qd2 = qd + rng.normal(0.0, 0.05, N_Q)
        v2 = v + rng.normal(0.0, 1.0, 8)
        M.reduced_dynamics_k(
            robot.arrays, q, qd, v, stance, qext, out[0], out[1], True, M.KNOWN_NOTHING, ws
        )
        assert ws.factored == 1
        q_off = q.copy()
        q_off[2:] += 0.01
        M.reduced_dynamics_k(
            robot.arrays, q_off, qd2, v2, stance, qext, out[0], out[1], True, M.KNOWN_POSITION, ws
        )
        M.reduced_dynamics_k(
            robot.arrays,
            q,
            qd2,
            v2,
            stance,
            qext,
            out[2],
            out[3],
            True,
            M.KNOWN_NOTHING,
            M.dyn_work(),
        )
        assert np.array_equal(out[0], out[2]) and np.array_equal(out[1], out[3])
        off = np.empty(N_Q)
        M.reduced_dynamics_k(
            robot.arrays,
            q_off,
            qd2,
            v2,
            stance,
            qext,
            off,
            np.empty((4, 2)),
            True,
            M.KNOWN_NOTHING,
            M.dyn_work(),
        )
        assert np.abs(off - out[2]).max() > 1e-6
    fresh = M.dyn_work()
    assert fresh.factored == 0
    M.directions_k(robot.arrays, q, fresh.d, fresh.dp)
    M.reduced_dynamics_k(
        robot.arrays, q, qd2, v2, stance, qext, out[0], out[1], True, M.KNOWN_POSITION, fresh
    )
    assert fresh.factored == 1
    assert np.array_equal(out[0], out[2]) and np.array_equal(out[1], out[3])


def test_the_controllers_model_serves_the_first_stage(robot, walks):
    """At every 20th recorded state of the fuzzy walk: the controller's step, given the
    state with its base position and velocity off by millimetres (as leg odometry's
    estimate may be), leaves M, h, N, qdd_p and J of its model in a DynWork, and the
    reduced dynamics at the true state that take them from there (``KNOWN_MODEL``, what
    the loop's first stage does when plant and controller share one model) give the
    accelerations and forces of a full evaluation bit for bit: none of them depends on
    the base."""
    r = walks["fuzzy"]
    ctrl = fq.sim.driver.resolve_controller("fuzzy", fq.load_config("paper"))
    ws, W = ctrl_work(), M.dyn_work()
    v, k1, k2, lam = np.empty(8), np.empty(9), np.empty(9), np.empty((4, 2))
    qext = np.zeros(N_Q)
    checked = 0
    for k in range(0, r.t.size - 1, 20):
        q, qd, th, thd = (x[k].copy() for x in (r.q, r.qd, r.theta_desired, r.theta_desired_dot))
        stance = r.stance[k].copy()
        # the controller's base as leg odometry would give it: off the state's
        q_est, qd_est = q.copy(), qd.copy()
        q_est[:2] += (1e-3, -2e-3)
        qd_est[:2] += (3e-3, 1e-3)
        status = control_k(
            robot.arrays,
            ctrl.arrays,
            ctrl.fuzzy.arrays,
            q_est,
            qd_est,
            stance,
            th,
            thd,
            np.zeros(9),
            v,
            k1,
            k2,
            lam,
            False,
            ws,
            W,
        )
        assert status != CTRL_SINGULAR
        v_walk = r.voltages[k].copy()
        qdd_full, forces_full = np.empty(N_Q), np.empty((4, 2))
        qdd_shared, forces_shared = np.empty(N_Q), np.empty((4, 2))
        M.reduced_dynamics_k(
            robot.arrays,
            q,
            qd,
            v_walk,
            stance,
            qext,
            qdd_shared,
            forces_shared,
            True,
            M.KNOWN_MODEL,
            W,
        )
        M.reduced_dynamics_k(
            robot.arrays,
            q,
            qd,
            v_walk,
            stance,
            qext,
            qdd_full,
            forces_full,
            True,
            M.KNOWN_NOTHING,
            M.dyn_work(),
        )
        assert np.array_equal(qdd_shared, qdd_full) and np.array_equal(forces_shared, forces_full)
        checked += 1
    assert checked == 1000


def _counting(monkeypatch, field="shared_stages"):
    """Wrap the driver's loop call: a list that gets each run's count in ``SimWork.field``
    (``shared_stages``: first stages that took the controller's model; ``touchdown_steps``:
    steps taken to locate touchdowns)."""
    counts = []
    real = fq.sim.driver.run_segment_k

    def run(*args):
        status = real(*args)
        counts.append(int(getattr(args[-1], field)))
        return status

    monkeypatch.setattr(fq.sim.driver, "run_segment_k", run)
    return counts


def _same_run(a, b) -> bool:
    """Every array of two results and their events, bit for bit."""
    from fuzzyquad.sim.result import _ARRAYS

    return (
        all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in _ARRAYS)
        and a.events == b.events
    )


def test_walks_with_and_without_the_shared_model_are_one(walks, monkeypatch):
    """Plant and controller on one model, no noise: the first stage of each sample
    reuses the controller's M, h, N, qdd_p and J (counted: every sample but the first of
    each compiled call after the first, which computes them afresh: 20 000 less one per
    CHUNK_STEPS samples). Both nominal walks with that reuse switched off (counted: none)
    are the same bit for bit, every array of the result and its events."""
    counts = _counting(monkeypatch)
    for name, r in walks.items():
        counts.clear()
        shared = simulate(fq.load_config("paper", STRICT), name, 20.0)
        assert len(counts) == 6  # samples 0-20000 in calls of 4000
        assert _same_run(shared, r) and counts[-1] == 20000 - (len(counts) - 1)
    unilateral = {name: simulate("paper", name, 20.0) for name in walks}
    monkeypatch.setattr(fq.sim.driver, "same_model", lambda a, b: False)
    for name, r in walks.items():
        off = simulate(fq.load_config("paper", STRICT), name, 20.0)
        assert counts[-1] == 0
        assert _same_run(off, r), name
        # the unilateral default: a sample that starts with the landed foot still in the
        # air (its bounce) does not share (the plant's contacts are not the controller's)
        assert unilateral[name].events_of("foot_relanded")
        assert _same_run(simulate("paper", name, 20.0), unilateral[name]), name


def test_touchdowns_are_located_in_few_steps(walks, monkeypatch):
    """A touchdown inside a step is located by the Illinois method on the step fraction,
    then by bisection after 20 iterates, until the bracket is under 1e-13 s. The bounds
    follow from the method, not from one machine's count:

    - Illinois converges with order 3^(1/3) = 1.44 per iterate. The foot height is smooth
      over the 1 ms step (its curvature term a dt / 2v is about 0.1 of its slope), so the
      first secant leaves about one digit to gain and the digits multiply by 1.44 per
      iterate: about 7 iterates reach 1e-10 of the step. The median touchdown takes at most
      8 (measured 6 for both controllers).
    - Near the end the heights are v 1e-13 s, 5e-15 m at 0.05 m/s: a few units of the foot
      height's round-off, so on some touchdowns the last iterates' sides are decided by
      round-off, false position stalls and the 20 iterates run out; bisection then halves a
      bracket already at that floor (at most 1e-10 s: 10 halvings). Every touchdown takes at
      most 30 (measured 27 = 20 + 7 on one of the fuzzy walk's 23 and on three of the
      backstepping walk's; in all 169 and 211 steps, against 207 and 166 on another machine
      of this kind: which touchdowns meet the floor is round-off).

    Bisection alone took about 36 per touchdown. The progress bar runs the loop in 0.5 s
    segments (touchdowns are 0.85 s apart, so a segment holds at most one), which gives each
    touchdown's count; the walks are those of the fixture, bit for bit."""
    counts = _counting(monkeypatch, "touchdown_steps")
    for name, r in walks.items():
        counts.clear()
        again = simulate(fq.load_config("paper", STRICT), name, 20.0, progress=True)
        assert _same_run(again, r)
        assert len(r.events_of("touchdown")) == 23
        steps = np.diff([0, *counts])
        per_touchdown = steps[steps > 0]
        assert len(per_touchdown) == 23, (name, steps)
        assert np.median(per_touchdown) <= 8, (name, sorted(per_touchdown))
        assert per_touchdown.max() <= 30, (name, sorted(per_touchdown))


def test_noisy_rates_keep_the_plant_on_its_own_model(monkeypatch):
    """Exact angles but noisy rates (``sensing.noise_reading = "rates"``: the measured
    rates then change h and qdd_p): the first RK4 stage must not take the controller's
    model (counted: never), and the run is the one with the reuse switched off, bit for
    bit, 2 s at level 0.05 (the noise moves the walk by 3e-4 rad)."""
    counts = _counting(monkeypatch)
    cfg = fq.load_config("paper", STRICT)  # every clean sample shares (no bounce)
    clean = simulate(cfg, "fuzzy", 2.0)
    assert counts[-1] == 2000
    cfg = fq.load_config("paper", {**STRICT, "sensing.noise_reading": "rates"})
    noisy = (fq.SensorNoise(0.05),)
    allowed = simulate(cfg, "fuzzy", 2.0, noisy)
    assert counts[-1] == 0
    np.testing.assert_array_equal(allowed.measured[:, :9], allowed.theta)  # exact angles
    monkeypatch.setattr(fq.sim.driver, "same_model", lambda a, b: False)
    off = simulate(cfg, "fuzzy", 2.0, noisy)
    assert allowed.status == off.status == "ok"
    assert np.abs(allowed.q - clean.q).max() > 1e-6  # the noise acted
    assert _same_run(allowed, off)


def test_same_model(robot):
    """Equal ModelArrays field by field: a robot and its equal copy are; a heavier body is not."""
    heavy = fq.MassChange(0.0, 1.1).apply(robot)
    again = fq.MassChange(0.0, 1.0).apply(robot)
    assert same_model(robot.arrays, robot.arrays) and same_model(robot.arrays, again.arrays)
    assert again.arrays is not robot.arrays
    assert not same_model(robot.arrays, heavy.arrays)


@pytest.mark.parametrize("stance", ["ABCD", "BCD", "ACD", "ABD", "ABC", "AC", "BD", "D"])
def test_leg_forces_equal_the_least_squares_solution(robot, rng, stance):
    """The foot forces from each stance leg's two rows of ``J^T lambda = b`` (leg_force_k,
    what the plant's forces and the controller's internal forces use) against LAPACK's
    least-squares solution, for ``b = J^T lambda`` in the range of ``J^T``: to 3e-14 of
    the forces' scale (measured up to 8.1e-15 over 160 such draws). Two rows suffice because
    a stance leg's angles have zero columns in every other foot's Jacobian (checked)."""
    mask = fq.model.stance_mask(stance)
    J_all = fq.model.foot_jacobians(robot, random_state(robot, rng)[0])
    for m in range(4):
        for other in range(4):
            if other != m:
                assert np.all(J_all[other][:, [THIGH_Q[m], SHANK_Q[m]]] == 0.0)
    J = np.ascontiguousarray(J_all[mask].reshape(-1, N_Q))
    lam = rng.normal(scale=100.0, size=J.shape[0])
    b = J.T @ lam
    ref = np.linalg.lstsq(J.T, b, rcond=None)[0]
    legwise, r = [], 0
    for m in np.flatnonzero(mask):
        legwise += M.leg_force_k(J, r, THIGH_Q[m], SHANK_Q[m], b[THIGH_Q[m]], b[SHANK_Q[m]])
        r += 2
    scale = np.abs(lam).max()
    np.testing.assert_allclose(legwise, lam, rtol=0, atol=3e-14 * scale)
    np.testing.assert_allclose(legwise, ref, rtol=0, atol=3e-14 * scale)


@pytest.mark.parametrize("n", [1, 3, 6, 8])
def test_symmetric_eigen_matches_lapack(rng, n):
    """Jacobi eigenvalues against LAPACK's (measured 2.2e-15 of the largest entry; bound
    4.5x), and orthonormal eigenvectors (measured 2.0e-15; bound 5x) that diagonalize the
    matrix (measured 6.5e-16)."""
    u = rng.normal(size=(n, max(1, n - 2)))
    A = u @ u.T + np.diag(rng.uniform(0, 1e-3, size=n))
    vals, vecs = np.empty(n), np.empty((n, n))
    symmetric_eigen(A, n, vals, vecs, np.empty((n, n)))
    scale = np.abs(A).max()
    np.testing.assert_allclose(np.sort(vals), np.linalg.eigvalsh(A), rtol=0, atol=1e-14 * scale)
    np.testing.assert_allclose(vecs.T @ vecs, np.eye(n), rtol=0, atol=1e-14)
    np.testing.assert_allclose(vecs.T @ A @ vecs, np.diag(vals), rtol=0, atol=1e-14 * scale)
