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
    # measured 8.9e-16 (|L| up to 5.6) and 2.2e-16 (|X| up to 2.4); bounds 9x (LAPACK may differ)
    np.testing.assert_allclose(L, np.linalg.cholesky(A), rtol=0, atol=8e-15)
    B = rng.normal(size=(n, 3))
    X = B.copy()
    chol_solve(L, n, X, 3)
    np.testing.assert_allclose(X, np.linalg.solve(A, B), rtol=0, atol=2e-15)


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
    np.testing.assert_allclose(
        x, np.linalg.pinv(A) @ b, rtol=0, atol=3e-14
    )  # measured 3.1e-15; bound 10x


@pytest.mark.parametrize("m, n", [(8, 3), (8, 5), (6, 6), (11, 1)])
def test_householder_qr(rng, m, n):
    from fuzzyquad._linalg import householder_qr

    A = rng.normal(size=(m, n))
    Q, R = np.empty((m, m)), np.empty((n, n))
    householder_qr(A, m, n, Q, R, np.empty((m, n)), np.empty(m), np.empty(m))
    # measured 6.7e-16, 2.2e-15 (|A| up to 2.9) and 1.2e-15; bounds 9x
    np.testing.assert_allclose(Q.T @ Q, np.eye(m), rtol=0, atol=6e-15)
    np.testing.assert_allclose(Q[:, :n] @ R, A, rtol=0, atol=2e-14)
    np.testing.assert_allclose(A.T @ Q[:, n:], 0.0, atol=1e-14)
    # R against LAPACK's (the factorization is unique up to the signs of R's rows); R's lower
    # triangle is written as zeros by householder_qr, so checking it would check nothing
    R_np = np.linalg.qr(A, mode="r")
    signs = np.sign(np.diag(R)) * np.sign(np.diag(R_np))
    np.testing.assert_allclose(
        signs[:, None] * R, R_np, rtol=0, atol=1.5e-14
    )  # measured 1.8e-15; bound 8x
