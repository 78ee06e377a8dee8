"""A small strictly convex QP: the closest point to the origin in a polyhedron.

``min 1/2 |w|^2  subject to  C w >= d`` with a handful of variables and constraints,
solved exactly by the dual active-set method of Goldfarb and Idnani (Math. Prog. 27,
1983) specialised to an identity Hessian. It runs inside the compiled control loop at
every sample, where calling out to a general solver is not possible; it is tested
against quadprog (tests/test_qp.py).
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from .._linalg import chol_solve, cholesky

__all__ = ["min_norm_qp", "QP_OK", "QP_INFEASIBLE", "QP_MAXITER", "QP_DEGENERATE"]

QP_OK = 0
#: Proven infeasible: a violated constraint whose normal is a non-positive combination of
#: the active ones (the dual step is unbounded).
QP_INFEASIBLE = 1
QP_MAXITER = 2
#: The active normals became numerically dependent (their Gram matrix lost rank): no
#: verdict on feasibility. The method adds a constraint only when its normal is
#: independent of the active ones, so this takes round-off at the 1e-14 level.
QP_DEGENERATE = 3


@njit(error_model="numpy")
def min_norm_qp_k(C, d, m, n, w, tol, active, u, Gm, Lg, r, z):
    """Solve ``min |w|^2 / 2 s.t. C[:m, :n] w >= d[:m]`` into ``w`` (n,); return a status.

    Scratch: ``active`` (>= n, int), ``u`` (>= m), ``Gm``, ``Lg`` (>= n x n), ``r``
    (>= n x 1), ``z`` (>= n).
    """
    for i in range(n):
        w[i] = 0.0
    for i in range(m):
        u[i] = 0.0
    nact = np.int64(0)  # not a literal: one specialization of the callee (sim/status.py: codes)
    for _outer in range(4 * m + 10):
        p = -1
        smin = -tol
        for i in range(m):
            s = -d[i]
            for k in range(n):
                s += C[i, k] * w[k]
            if s < smin:
                smin = s
                p = i
        if p < 0:
            return QP_OK
        up = 0.0
        for _inner in range(4 * m + 10):
            # r = (N N^T)^-1 N n_p ; z = n_p - N^T r  (projection of n_p off the active normals)
            if nact > 0:
                for a in range(nact):
                    for b in range(nact):
                        s = 0.0
                        for k in range(n):
                            s += C[active[a], k] * C[active[b], k]
                        Gm[a, b] = s
                    s = 0.0
                    for k in range(n):
                        s += C[active[a], k] * C[p, k]
                    r[a, 0] = s
                if not cholesky(Gm, nact, Lg, 1e-14):
                    return QP_DEGENERATE
                chol_solve(Lg, nact, r, np.int64(1))
            for k in range(n):
                s = C[p, k]
                for a in range(nact):
                    s -= C[active[a], k] * r[a, 0]
                z[k] = s
            znp = 0.0
            nn = 0.0
            sp = -d[p]
            for k in range(n):
                znp += z[k] * C[p, k]
                nn += C[p, k] * C[p, k]
                sp += C[p, k] * w[k]
            t1 = np.inf
            drop = -1
            for a in range(nact):
                if r[a, 0] > 1e-12:
                    ratio = u[active[a]] / r[a, 0]
                    if ratio < t1:
                        t1 = ratio
                        drop = a
            # a full step adds p to the active set: only while it has room (n independent
            # normals at most; a numerically dependent p takes the partial step)
            t2 = -sp / znp if (znp > 1e-12 * nn and nact < n) else np.inf
            t = min(t1, t2)
            if t == np.inf:
                return QP_INFEASIBLE
            if t2 < np.inf:
                for k in range(n):
                    w[k] += t * z[k]
            for a in range(nact):
                u[active[a]] -= t * r[a, 0]
            up += t
            if t2 <= t1:
                active[nact] = p
                u[p] = up
                nact += 1
                break
            u[active[drop]] = 0.0
            for a in range(drop, nact - 1):
                active[a] = active[a + 1]
            nact -= 1
    return QP_MAXITER


def min_norm_qp(C, d, tol: float = 1e-10):
    """Python entry point: ``(w, status)`` for ``min |w|^2 / 2 s.t. C w >= d``."""
    C = np.ascontiguousarray(C, dtype=float)
    d = np.ascontiguousarray(d, dtype=float)
    m, n = C.shape
    w = np.empty(n)
    status = min_norm_qp_k(
        C,
        d,
        m,
        n,
        w,
        tol,
        np.empty(n, dtype=np.int64),
        np.empty(m),
        np.empty((n, n)),
        np.empty((n, n)),
        np.empty((n, 1)),
        np.empty(n),
    )
    return w, status
