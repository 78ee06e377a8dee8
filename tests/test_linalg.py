"""The hand-written small dense solvers against numpy's LAPACK."""

import numpy as np
import pytest

from fuzzyquad._linalg import chol_solve, cholesky, pinv_solve_sym


@pytest.mark.parametrize("n", [1, 2, 6, 8, 11])
def test_cholesky_and_solve_match_numpy(rng, n):
    A = rng.normal(size=(n, n))
    A = A @ A.T + n * np.eye(n)
    L = np.zeros((n, n))
    assert cholesky(A, n, L, 1e-14)
    np.testing.assert_allclose(L, np.linalg.cholesky(A), rtol=0, atol=1e-12)
    B = rng.normal(size=(n, 3))
    X = B.copy()
    chol_solve(L, n, X, 3)
    np.testing.assert_allclose(X, np.linalg.solve(A, B), rtol=0, atol=1e-12)


def test_cholesky_detects_singular(rng):
    u = rng.normal(size=(5, 3))
    A = u @ u.T  # rank 3
    assert not cholesky(A, 5, np.zeros((5, 5)), 1e-9)


def test_pinv_gives_minimum_norm_solution(rng):
    u = rng.normal(size=(6, 4))
    A = u @ u.T
    b = A @ rng.normal(size=6)  # consistent right-hand side
    x, rank = pinv_solve_sym(A, 6, b, 1e-9)
    assert rank == 4
    np.testing.assert_allclose(x, np.linalg.pinv(A) @ b, atol=1e-10)


@pytest.mark.parametrize("m, n", [(8, 3), (8, 5), (6, 6), (11, 1)])
def test_householder_qr(rng, m, n):
    from fuzzyquad._linalg import householder_qr

    A = rng.normal(size=(m, n))
    Q, R = np.empty((m, m)), np.empty((n, n))
    householder_qr(A, m, n, Q, R, np.empty((m, n)), np.empty(m))
    np.testing.assert_allclose(Q.T @ Q, np.eye(m), atol=1e-13)
    np.testing.assert_allclose(Q[:, :n] @ R, A, atol=1e-13)
    np.testing.assert_allclose(np.tril(R, -1), 0.0)
    np.testing.assert_allclose(A.T @ Q[:, n:], 0.0, atol=1e-13)
