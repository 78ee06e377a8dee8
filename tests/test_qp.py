"""The in-loop QP against the quadprog library (Goldfarb-Idnani in C) and its KKT conditions."""

import numpy as np
import quadprog  # a test dependency: missing it is a failure, not a skip
from scipy.optimize import nnls

from fuzzyquad.control.qp import QP_INFEASIBLE, QP_OK, min_norm_qp


def test_matches_quadprog_and_satisfies_kkt(rng):
    for _trial in range(300):
        n = int(rng.integers(1, 6))
        m = int(rng.integers(1, 13))
        C = rng.normal(size=(m, n))
        w_feasible = rng.normal(size=n) * 2
        d = C @ w_feasible - rng.uniform(0, 1, size=m)  # w_feasible satisfies C w >= d
        w, status = min_norm_qp(C, d)
        assert status == QP_OK
        assert np.all(C @ w - d >= -1e-9)
        ref = quadprog.solve_qp(np.eye(n), np.zeros(n), C.T.copy(), d, 0)[0]
        np.testing.assert_allclose(w, ref, atol=4e-14)  # measured 4.0e-15
        # optimality certificate: w = C_A^T mu with mu >= 0 on the active constraints
        act = np.abs(C @ w - d) < 1e-8
        if act.any():
            _mu, resid = nnls(C[act].T, w)
            assert resid < 1e-8
        else:
            assert np.allclose(w, 0.0)


def test_unconstrained_optimum_and_infeasible():
    w, status = min_norm_qp(np.array([[1.0, 0.0]]), np.array([-1.0]))
    assert status == QP_OK and np.all(w == 0.0)
    # x >= 1 and x <= -1
    _, status = min_norm_qp(np.array([[1.0], [-1.0]]), np.array([1.0, 1.0]))
    assert status == QP_INFEASIBLE


def test_degenerate_problems_are_solved_not_called_infeasible(rng):
    """Degenerate but feasible problems: duplicate and scaled rows, more constraints active
    at the optimum than variables (a vertex where several facets meet), nearly parallel
    normals. Every one is feasible by construction; the solver must say so and return a
    feasible point that quadprog confirms where quadprog itself copes (it reports about
    1% of these as inconsistent, which they are not)."""
    # the textbook case: three constraints active at the optimum (1, 1) in 2-D
    w, status = min_norm_qp(
        np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]), np.array([1.0, 1.0, 2.0])
    )
    assert status == QP_OK
    np.testing.assert_allclose(w, [1.0, 1.0], atol=1e-12)
    compared = 0
    for trial in range(600):
        n = int(rng.integers(1, 6))
        m = int(rng.integers(n + 1, 13))
        kind = trial % 3
        if kind == 0:  # duplicate and scaled rows
            C = rng.normal(size=(m, n))
            k = int(rng.integers(1, m))
            C[k:] = C[rng.integers(0, k, size=m - k)] * rng.choice([1.0, 2.0, 0.5], size=(m - k, 1))
            x0 = rng.normal(size=n) * 2
            d = C @ x0 - rng.uniform(0, 1, size=m) * (trial % 2)
        elif kind == 1:  # every constraint through the optimum xs
            xs = rng.normal(size=n)
            C = xs + 0.5 * np.linalg.norm(xs) * rng.normal(size=(m, n))
            d = C @ xs
        else:  # nearly parallel neighbours
            C = rng.normal(size=(m, n))
            for i in range(1, m):
                if rng.uniform() < 0.5:
                    C[i] = C[i - 1] + 10 ** rng.uniform(-16, -6) * rng.normal(size=n)
            d = C @ (3 * rng.normal(size=n)) - rng.uniform(0, 1e-9, size=m)
        w, status = min_norm_qp(C, d)
        assert status == QP_OK, (trial, status)
        assert np.all(C @ w - d >= -1e-8 * max(1.0, np.abs(d).max()))
        try:
            ref = quadprog.solve_qp(np.eye(n), np.zeros(n), C.T.copy(), d, 0)[0]
        except ValueError:
            continue
        compared += 1
        if kind == 2:
            # nearly parallel rows make the optimum ill-conditioned (quadprog's answer moves by
            # up to 1e-6 here): ours must be at least as close to the origin
            assert np.linalg.norm(w) <= np.linalg.norm(ref) + 1e-9
        else:
            np.testing.assert_allclose(
                w, ref, atol=1e-12
            )  # measured 1.6e-13 (duplicate rows), 6.4e-15
    assert compared > 500


def test_box_constraints_and_infeasible_problems_against_quadprog(rng):
    """The controller's QP with the voltage box: contact-like rows plus |v0 + Z w| <= V.
    Feasible problems agree with quadprog (atol 1e-11; measured 4.0e-13); infeasible ones (a box too tight
    for the contact rows) are reported as such, where quadprog says 'constraints are
    inconsistent' (both outcomes occur among these 400)."""
    feasible = infeasible = 0
    for trial in range(400):
        n = int(rng.integers(3, 6))
        contact = rng.normal(size=(3 * int(rng.integers(3, 5)), n))
        d_contact = contact @ rng.normal(size=n) - rng.uniform(0, 1, size=contact.shape[0])
        Z = np.linalg.qr(rng.normal(size=(8, n)))[0]
        v0 = rng.normal(size=8) * 30.0
        V = rng.uniform(10.0, 60.0)
        C = np.vstack([contact, Z, -Z])
        d = np.concatenate([d_contact, -V - v0, -V + v0])
        w, status = min_norm_qp(C, d)
        try:
            ref = quadprog.solve_qp(np.eye(n), np.zeros(n), C.T.copy(), d, 0)[0]
        except ValueError:
            assert status == QP_INFEASIBLE, trial
            infeasible += 1
            continue
        assert status == QP_OK, trial
        np.testing.assert_allclose(w, ref, atol=1e-11)
        assert np.all(np.abs(v0 + Z @ w) <= V + 1e-8)
        feasible += 1
    assert feasible > 50 and infeasible > 50
