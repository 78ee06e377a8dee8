"""The fast path of the loop against reference formulations and the run before it.

The speed-ups of docs/profile-notes.md (leg-wise products with the constraint basis and
the contact Jacobians, one specialization of the RK4 stage, element-wise copies, Jacobi
eigenvalues on the rank-deficient path, the later RK4 stages' link directions turned from
the first's) change the order of a few floating-point operations and nothing else; these
tests hold them to that.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fuzzyquad as fq
from conftest import random_state
from fuzzyquad._linalg import gram, symmetric_eigen
from fuzzyquad.model import dynamics as M
from fuzzyquad.model.kinematics import foot_gram_k, stance_legs_k
from fuzzyquad.model.layout import FOOT_COLUMNS, N_Q
from fuzzyquad.sim import simulate

REFERENCE = Path(__file__).parent / "data" / "nominal_before_speedup.npz"


@pytest.fixture(scope="module")
def walks():
    return {name: simulate("paper", name, 20.0) for name in ("fuzzy", "backstepping")}


def test_nominal_walks_match_the_run_before_the_speedup(walks):
    """Both nominal walks against tests/data/nominal_before_speedup.npz, recorded (every
    10th sample) with commit 1b8afe7, the loop before the speed-ups: the angles to 1e-9
    rad (measured 1.3e-14), the rates to 1e-9 rad/s (measured 3.6e-13), the touchdowns
    to 1e-12 s (measured 5.9e-14)."""
    ref = np.load(REFERENCE)
    assert str(ref["commit"]).startswith("1b8afe7")
    for name, r in walks.items():
        assert r.status == "ok"
        np.testing.assert_allclose(r.q[::10], ref[f"{name}_q"], rtol=0, atol=1e-9, err_msg=f"{name} q")
        np.testing.assert_allclose(r.qd[::10], ref[f"{name}_qd"], rtol=0, atol=1e-9, err_msg=f"{name} qd")
        touchdowns = [e["time"] for e in r.events_of("touchdown")]
        np.testing.assert_allclose(touchdowns, ref[f"{name}_touchdowns"], rtol=0, atol=1e-12)


def test_nominal_walks_match_a_finer_integration(walks):
    """The fast path (one RK4 step per 1 ms sample) against a reference path, the same walks
    with 16 RK4 steps per sample, over the whole 20 s: angles to 1e-10 rad (the issue asks
    1e-9; measured 2.6e-11 for both controllers), rates to 2e-9 rad/s (measured 5.0e-10),
    the 23 touchdowns to 3e-10 s (measured 7.5e-11)."""
    for name, r in walks.items():
        ref = simulate(fq.load_config("paper", {"simulation.substeps": 16}), name, 20.0)
        assert r.status == ref.status == "ok"
        np.testing.assert_allclose(r.q, ref.q, rtol=0, atol=1e-10, err_msg=f"{name} q")
        np.testing.assert_allclose(r.qd, ref.qd, rtol=0, atol=2e-9, err_msg=f"{name} qd")
        touchdowns = [[e["time"] for e in x.events_of("touchdown")] for x in (r, ref)]
        assert len(touchdowns[0]) == 23
        np.testing.assert_allclose(*touchdowns, rtol=0, atol=3e-10)


def test_reduced_dynamics_equal_kkt_along_the_walk(robot, walks):
    """At every 20th recorded state of the fuzzy walk, with its stance and voltages, the
    loop's reduced dynamics against the plain KKT system (the reference formulation):
    accelerations to 1e-13 of their scale, forces to 3e-13 of theirs (the bounds of
    test_dynamics.py on random states)."""
    r = walks["fuzzy"]
    ws = M.dyn_work()
    qext = np.zeros(N_Q)
    qdd, forces = np.empty(N_Q), np.empty((4, 2))
    for k in range(0, r.t.size, 20):
        q, qd, v = (np.ascontiguousarray(x[k]) for x in (r.q, r.qd, r.voltages))
        stance = np.ascontiguousarray(r.stance[k])
        qdd_ref, forces_ref = M.forward_dynamics(robot, q, qd, v, stance)
        assert M.reduced_dynamics_k(robot.arrays, q, qd, v, stance, qext, qdd, forces, True, False, ws) == M.STATUS_OK
        np.testing.assert_allclose(qdd, qdd_ref, rtol=0, atol=1e-13 * max(1.0, np.abs(qdd_ref).max()))
        np.testing.assert_allclose(forces, forces_ref, rtol=0, atol=3e-13 * max(1.0, np.abs(forces_ref).max()))
        # the directions of q are now in ws: the loop's first RK4 stage reuses them, bit for bit
        qdd_known, forces_known = np.empty(N_Q), np.empty((4, 2))
        M.reduced_dynamics_k(robot.arrays, q, qd, v, stance, qext, qdd_known, forces_known, True, True, ws)
        assert np.array_equal(qdd_known, qdd) and np.array_equal(forces_known, forces)


@pytest.mark.parametrize("stance", ["ABCD", "BCD", "ACD", "ABD", "ABC", "AC", "BD", "D"])
def test_foot_gram_equals_the_dense_product(robot, rng, stance):
    """The leg-wise J J^T over each foot's five columns is the dense product bit for bit,
    and those five columns hold every non-zero of the foot's Jacobian."""
    mask = fq.model.stance_mask(stance)
    q, _ = random_state(robot, rng)
    J_all = fq.model.foot_jacobians(robot, q)
    for m in range(4):
        off = np.setdiff1d(np.arange(N_Q), FOOT_COLUMNS[m])
        assert np.all(J_all[m][:, off] == 0.0)
    J = np.ascontiguousarray(J_all[mask].reshape(-1, N_Q))
    legs = np.zeros(4, dtype=np.int64)
    nc = 2 * stance_legs_k(mask, legs)
    dense, legwise = np.zeros((8, 8)), np.zeros((8, 8))
    gram(J, nc, N_Q, dense)
    foot_gram_k(J, legs, nc, legwise)
    assert np.array_equal(legwise[:nc, :nc], dense[:nc, :nc])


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
