"""The in-loop QP against the quadprog library (Goldfarb-Idnani in C) and its KKT conditions."""

import numpy as np
import quadprog  # a test dependency: missing it is a failure, not a skip
from scipy.optimize import nnls

from fuzzyquad.control.qp import QP_INFEASIBLE, QP_OK, min_norm_qp



def test_matches_quadprog_and_satisfies_kkt(rng):
    for trial in range(300):
        n = int(rng.integers(1, 6))
        m = int(rng.integers(1, 13))
        C = rng.normal(size=(m, n))
        w_feasible = rng.normal(size=n) * 2
        d = C @ w_feasible - rng.uniform(0, 1, size=m)  # w_feasible satisfies C w >= d
        w, status = min_norm_qp(C, d)
        assert status == QP_OK
        assert np.all(C @ w - d >= -1e-9)
        ref = quadprog.solve_qp(np.eye(n), np.zeros(n), C.T.copy(), d, 0)[0]
        np.testing.assert_allclose(w, ref, atol=1e-8)
        # optimality certificate: w = C_A^T mu with mu >= 0 on the active constraints
        act = np.abs(C @ w - d) < 1e-8
        if act.any():
            mu, resid = nnls(C[act].T, w)
            assert resid < 1e-8
        else:
            assert np.allclose(w, 0.0)


def test_unconstrained_optimum_and_infeasible():
    w, status = min_norm_qp(np.array([[1.0, 0.0]]), np.array([-1.0]))
    assert status == QP_OK and np.all(w == 0.0)
    # x >= 1 and x <= -1
    _, status = min_norm_qp(np.array([[1.0], [-1.0]]), np.array([1.0, 1.0]))
    assert status == QP_INFEASIBLE
