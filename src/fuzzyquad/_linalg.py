"""Small dense linear algebra for the compiled kernels (n <= 11).

LAPACK through ``np.linalg`` costs about a microsecond per call in allocation and
dispatch, more than the arithmetic of an 11 x 11 Cholesky factorization; these
hand-written loops keep a full constrained-dynamics evaluation within a few
microseconds. They are exercised against numpy in the tests.
"""

from __future__ import annotations

import numpy as np

from ._jit import njit

__all__ = ["cholesky", "chol_solve", "symmetric_eigen", "pinv_solve_sym", "householder_qr", "gram"]


@njit(error_model="numpy")
def cholesky(A, n, L, rtol):
    """Lower Cholesky factor of the leading n x n block of ``A`` into ``L``.

    Returns False when a pivot falls below ``rtol`` times the largest diagonal entry
    (the matrix is singular or not positive definite to that tolerance).
    """
    dmax = 0.0
    for i in range(n):
        if A[i, i] > dmax:
            dmax = A[i, i]
    tol = rtol * dmax
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not (s > tol):
            return False
        ljj = np.sqrt(s)
        L[j, j] = ljj
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / ljj
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(error_model="numpy")
def gram(J, nr, ncol, G):
    """``G[:nr, :nr] = J[:nr, :ncol] J[:nr, :ncol]^T`` (symmetric, computed once per pair)."""
    for a in range(nr):
        for b in range(a, nr):
            s = 0.0
            for k in range(ncol):
                s += J[a, k] * J[b, k]
            G[a, b] = s
            G[b, a] = s


@njit(error_model="numpy")
def chol_solve(L, n, B, ncol):
    """Solve ``(L L^T) X = B`` in place for the first ``ncol`` columns of ``B`` (n x ncol)."""
    for c in range(ncol):
        for i in range(n):
            s = B[i, c]
            for k in range(i):
                s -= L[i, k] * B[k, c]
            B[i, c] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for k in range(i + 1, n):
                s -= L[k, i] * B[k, c]
            B[i, c] = s / L[i, i]


@njit(error_model="numpy")
def symmetric_eigen(A, n, vals, vecs, work):
    """Eigenvalues ``vals`` (n,) and orthonormal eigenvectors (the columns of ``vecs``,
    n x n) of the symmetric leading n x n block of ``A``, by cyclic Jacobi rotations.

    ``work`` (>= n x n) is scratch. Sweeps stop when the off-diagonal part is below
    1e-15 of the norm of ``A`` (within round-off of LAPACK's ``eigh``, which numba would
    compile with its error handling into every kernel that can reach this path, several
    seconds of the first compilation). The eigenvalues are not sorted.
    """
    D = work
    total = 0.0
    for i in range(n):
        for j in range(n):
            D[i, j] = A[i, j]
            vecs[i, j] = 1.0 if i == j else 0.0
            total += A[i, j] * A[i, j]
    for _sweep in range(60):
        off = 0.0
        for i in range(n):
            for j in range(i + 1, n):
                off += D[i, j] * D[i, j]
        if not off > 1e-30 * total:  # also a zero matrix (and a NaN: no sweep helps)
            break
        for p in range(n - 1):
            for r in range(p + 1, n):
                apr = D[p, r]
                if apr == 0.0:
                    continue
                # the rotation that zeroes D[p, r] (Golub and Van Loan, Algorithm 8.4.2)
                theta = (D[r, r] - D[p, p]) / (2.0 * apr)
                t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    dkp = D[k, p]
                    dkr = D[k, r]
                    D[k, p] = c * dkp - s * dkr
                    D[k, r] = s * dkp + c * dkr
                for k in range(n):
                    dpk = D[p, k]
                    drk = D[r, k]
                    D[p, k] = c * dpk - s * drk
                    D[r, k] = s * dpk + c * drk
                for k in range(n):
                    vkp = vecs[k, p]
                    vkr = vecs[k, r]
                    vecs[k, p] = c * vkp - s * vkr
                    vecs[k, r] = s * vkp + c * vkr
    for i in range(n):
        vals[i] = D[i, i]


@njit(error_model="numpy")
def pinv_solve_sym(A, n, b, rtol):
    """Minimum-norm least-squares solution of ``A x = b`` for symmetric PSD ``A`` (n x n).

    Eigenvalues below ``rtol`` times the largest are treated as zero. Returns
    ``(x, rank)``. Used only on the rare rank-deficient path.
    """
    vals = np.empty(n)
    vecs = np.empty((n, n))
    symmetric_eigen(A, n, vals, vecs, np.empty((n, n)))
    vmax = 0.0
    for k in range(n):
        vmax = max(vmax, vals[k])
    cut = rtol * vmax
    x = np.zeros(n)
    rank = 0
    for k in range(n):
        if vals[k] > cut:
            rank += 1
            coef = 0.0
            for i in range(n):
                coef += vecs[i, k] * b[i]
            coef /= vals[k]
            for i in range(n):
                x[i] += coef * vecs[i, k]
    return x, rank


@njit(error_model="numpy")
def householder_qr(A, m, n, Q, R, W, v, u):
    """Full QR of the m x n block of ``A`` (m >= n) by Householder reflections.

    ``Q`` (m x m) orthogonal and ``R`` (n x n) upper triangular with ``A = Q[:, :n] R``;
    ``Q[:, n:]`` spans the orthogonal complement of the columns of ``A``. ``W`` (>= m x n),
    ``v`` and ``u`` (>= m) are scratch.

    ``Q`` is accumulated transposed and transposed back at the end: each reflector's
    product ``Q v`` is then an inner loop over independent entries that vectorizes, where
    one dot product after another was a chain of dependent additions. Each entry sums the
    same products in the same order, so ``Q`` is the same bit for bit. (``W``, with at most
    five columns, keeps its column-by-column update: row by row was slower.)
    """
    for i in range(m):
        for j in range(n):
            W[i, j] = A[i, j]
    for i in range(m):
        for j in range(m):
            Q[i, j] = 1.0 if i == j else 0.0
    for k in range(n):
        norm = 0.0
        for i in range(k, m):
            norm += W[i, k] * W[i, k]
        norm = np.sqrt(norm)
        if norm == 0.0:
            continue
        alpha = -norm if W[k, k] >= 0.0 else norm
        vnorm2 = 0.0
        for i in range(k, m):
            v[i] = W[i, k]
        v[k] -= alpha
        for i in range(k, m):
            vnorm2 += v[i] * v[i]
        if vnorm2 == 0.0:
            continue
        for j in range(k, n):  # W <- (I - 2 v v^T / |v|^2) W
            s = 0.0
            for i in range(k, m):
                s += v[i] * W[i, j]
            s *= 2.0 / vnorm2
            for i in range(k, m):
                W[i, j] -= s * v[i]
        # Q <- Q (I - 2 v v^T / |v|^2), on Q^T (held in Q): u = Q v, then Q^T -= v u^T
        for i in range(m):
            u[i] = 0.0
        for j in range(k, m):
            vj = v[j]
            for i in range(m):
                u[i] += Q[j, i] * vj
        for i in range(m):
            u[i] *= 2.0 / vnorm2
        for j in range(k, m):
            vj = v[j]
            for i in range(m):
                Q[j, i] -= u[i] * vj
    for i in range(m):  # back from Q^T
        for j in range(i + 1, m):
            Q[i, j], Q[j, i] = Q[j, i], Q[i, j]
    for i in range(n):
        for j in range(n):
            R[i, j] = W[i, j] if j >= i else 0.0
