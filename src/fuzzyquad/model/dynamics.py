"""Lagrangian dynamics, geared DC motors, contact constraints and plastic impacts.

Equations of motion (eqs 2-8, 14-15 with the reflected motor model of docs/paper-map.md)::

    (M(q) + S^T N^2 J_m S) qdd + h(q, qd) = S^T (N K_T / R_a) v - S^T N^2 (B_m + K_T K_E / R_a) S qd
                                            + Q_ext + J_c(q)^T lambda
    J_c qdd + Jdot_c qd = -alpha J_c qd - beta (p_c - p_c*)     (contact feet, Baumgarte)

``M`` and ``h = C(q, qd) qd + G(q)`` come from the Lagrangian (3) of the nine links;
with the affine point representation of :mod:`.layout` they are, for the angle block,
``M_ij = W_ij d_i'.d_j' + I_i delta_ij`` and ``h_i = -sum_j W_ij (d_i'.d_j) thdot_j^2 +
g w_i d_i'_y``. The touchdown (eq 9) is the plastic impact
``qd+ = qd- - Mt^-1 J^T (J Mt^-1 J^T)^-1 J qd-`` with every foot that is on the ground
after the impact, ``Mt`` the total inertia including the rotors.

The ``*_k`` kernels are compiled with numba and callable from other jitted code; the
functions without suffix validate their inputs and form the public API.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np

from .._jit import njit
from .._linalg import chol_solve, cholesky, gram, pinv_solve_sym
from .._records import as_record
from ..errors import InputError, SingularContactError, SingularContactWarning
from .kinematics import (
    _dirs,
    as_state,
    center_of_mass_k,
    directions_k,
    point_bias_k,
    point_jacobian_k,
    point_k,
)
from .layout import (
    BODY_Q,
    FIRST_ANGLE_Q,
    FOOT,
    LINK_COUPLING,
    LINK_COUPLING_COUNT,
    N_LEGS,
    N_LINKS,
    N_MOTORS,
    N_Q,
    SHANK_Q,
    THIGH_Q,
    stance_mask,
)

__all__ = [
    "mass_matrix",
    "bias_forces",
    "motor_torques",
    "motor_outputs",
    "motor_generalized_force",
    "body_torque",
    "forward_dynamics",
    "impact",
    "kinetic_energy",
    "potential_energy",
    "STATUS_OK",
    "STATUS_RANK_DEFICIENT",
    "STATUS_NOT_SPD",
    "STATUS_INCONSISTENT",
    "sliding_dynamics_k",
]

STATUS_OK = 0
#: The contact Jacobian lost rank (e.g. straight legs); minimum-norm forces were used.
STATUS_RANK_DEFICIENT = 1
#: The inertia matrix was not positive definite (cannot happen for valid parameters).
STATUS_NOT_SPD = 2
#: A sliding foot's contact has no consistent solution (Painleve's paradox: the normal
#: force that keeps it on the ground would have to be negative for every acceleration,
#: or is not determined); :func:`sliding_dynamics_k` reports it and solves nothing.
STATUS_INCONSISTENT = 3

#: Relative pivot tolerance below which the contact Schur complement counts as singular.
CONTACT_RTOL = 1e-9


# ----------------------------------------------------------------------------- kernels
@njit(error_model="numpy")
def mass_matrix_k(A, dp, M):
    """M(q) of the nine links (11, 11), no rotor armature.

    The angle block ``M_ij = W_ij d_i'.d_j' + I_i delta_ij`` (eq 5) is computed only
    where ``W_ij`` is non-zero (:data:`~.layout.LINK_COUPLING`: a leg's links, the body
    and the front legs).
    """
    for i in range(N_Q):
        for j in range(N_Q):
            M[i, j] = 0.0
    M[0, 0] = A.mtot
    M[1, 1] = A.mtot
    for j in range(N_LINKS):
        M[0, FIRST_ANGLE_Q + j] = A.w[j] * dp[j, 0]
        M[FIRST_ANGLE_Q + j, 0] = M[0, FIRST_ANGLE_Q + j]
        M[1, FIRST_ANGLE_Q + j] = A.w[j] * dp[j, 1]
        M[FIRST_ANGLE_Q + j, 1] = M[1, FIRST_ANGLE_Q + j]
        for e in range(LINK_COUPLING_COUNT[j]):  # the pairs with W[i, j] != 0 (the rest stay 0)
            i = LINK_COUPLING[j, e]
            if i < j:
                m = A.W[i, j] * (dp[i, 0] * dp[j, 0] + dp[i, 1] * dp[j, 1])
                M[FIRST_ANGLE_Q + i, FIRST_ANGLE_Q + j] = m
                M[FIRST_ANGLE_Q + j, FIRST_ANGLE_Q + i] = m
        M[FIRST_ANGLE_Q + j, FIRST_ANGLE_Q + j] = A.W[j, j] + A.inertia[j]


@njit(error_model="numpy")
def bias_k(A, d, dp, qd, h):
    """h(q, qd) = C qd + G (11,), no motor terms (eq 5; the angle rows over the links
    coupled in ``W`` only, as in :func:`mass_matrix_k`)."""
    hx = 0.0
    hy = A.mtot * A.g
    for j in range(N_LINKS):
        w2 = qd[FIRST_ANGLE_Q + j] * qd[FIRST_ANGLE_Q + j]
        hx -= A.w[j] * d[j, 0] * w2
        hy -= A.w[j] * d[j, 1] * w2
    h[0] = hx
    h[1] = hy
    for i in range(N_LINKS):
        s = A.g * A.w[i] * dp[i, 1]
        for e in range(LINK_COUPLING_COUNT[i]):  # ascending, as over all nine: the same sum
            j = LINK_COUPLING[i, e]
            if j != i:
                s -= (
                    A.W[i, j]
                    * (dp[i, 0] * d[j, 0] + dp[i, 1] * d[j, 1])
                    * qd[FIRST_ANGLE_Q + j]
                    * qd[FIRST_ANGLE_Q + j]
                )
        h[FIRST_ANGLE_Q + i] = s


@njit(error_model="numpy")
def applied_force_k(A, qd, v, qext, out):
    """Motor (voltage, viscous and back-EMF damping) plus external generalized force (11,).

    ``S^T (gain v - damp S qd) + qext``, using that each row of ``S`` has two entries.
    """
    for i in range(N_Q):
        out[i] = qext[i]
    for m in range(N_MOTORS):
        vm = v[m]
        if A.saturate:
            vm = min(max(vm, -A.v_max), A.v_max)
        c0, c1 = A.S_col[m, 0], A.S_col[m, 1]
        s0, s1 = A.S_val[m, 0], A.S_val[m, 1]
        tau = A.gain[m] * vm - A.damp_m[m] * (s0 * qd[c0] + s1 * qd[c1])
        out[c0] += s0 * tau
        out[c1] += s1 * tau


@njit(error_model="numpy")
def _total_inertia_k(A, q):
    """Link directions (d, d') and the total inertia ``Mt = M + S^T N^2 J_m S`` at ``q``."""
    d = np.empty((N_LINKS, 2))
    dp = np.empty((N_LINKS, 2))
    directions_k(A, q, d, dp)
    M = np.empty((N_Q, N_Q))
    mass_matrix_k(A, dp, M)
    for i in range(N_Q):
        for j in range(N_Q):
            M[i, j] += A.armature[i, j]
    return d, dp, M


@njit(error_model="numpy")
def _contact_rows(A, mask, dp, d, qd, J, gamma):
    """Stack the Jacobians and ``-Jdot qd`` of the feet in ``mask``; return the row count."""
    r = np.int64(0)  # not a literal: one specialization of the callee (sim/status.py: codes)
    for m in range(N_LEGS):
        if mask[m]:
            point_jacobian_k(A, FOOT[m], dp, J, r)
            point_bias_k(A, FOOT[m], d, qd, gamma, r)
            gamma[r] = -gamma[r]
            gamma[r + 1] = -gamma[r + 1]
            r += 2
    return r


@njit(error_model="numpy")
def _schur_solve(J, X, nc, b, lam):
    """Solve ``(J X) lam = b`` (``J X`` = J Mt^-1 J^T, SPD or PSD); return the status."""
    G = np.empty((nc, nc))
    for i in range(nc):
        for j in range(nc):
            s = 0.0
            for k in range(N_Q):
                s += J[i, k] * X[k, j]
            G[i, j] = s
    for i in range(nc):  # symmetrize round-off
        for j in range(i):
            s = 0.5 * (G[i, j] + G[j, i])
            G[i, j] = s
            G[j, i] = s
    Lg = np.empty((nc, nc))
    if cholesky(G, nc, Lg, CONTACT_RTOL):
        B = np.empty((nc, 1))
        for i in range(nc):
            B[i, 0] = b[i]
        chol_solve(Lg, nc, B, np.int64(1))
        for i in range(nc):
            lam[i] = B[i, 0]
        return STATUS_OK
    x, _rank = pinv_solve_sym(G, nc, b, CONTACT_RTOL)
    for i in range(nc):
        lam[i] = x[i]
    return STATUS_RANK_DEFICIENT


@njit(error_model="numpy")
def _multipliers_k(J, X, nc, b, mask, base, out, per_foot):
    """Solve ``(J X) lam = b``, set ``out = base + X lam`` and scatter ``lam`` to the feet.

    Shared by the forward dynamics (accelerations, forces) and the impact (velocities,
    impulses); ``out`` may be ``base``. Returns the status of the solve.
    """
    lam = np.empty(nc)
    status = _schur_solve(J, X, nc, b, lam)
    for i in range(N_Q):
        s = base[i]
        for r in range(nc):
            s += X[i, r] * lam[r]
        out[i] = s
    r = 0
    for m in range(N_LEGS):
        if mask[m]:
            per_foot[m, 0] = lam[r]
            per_foot[m, 1] = lam[r + 1]
            r += 2
    return status


@njit(error_model="numpy")
def forward_dynamics_k(A, q, qd, v, mask, qext, footholds, alpha, beta, qdd, forces):
    """Constrained forward dynamics (KKT by the Schur complement).

    Parameters
    ----------
    A : ModelArrays
    q, qd : (11,) state; v : (8,) voltages; mask : (4,) bool stance
    qext : (11,) external generalized force
    footholds : (4, 2) ground points of the stance feet (used when ``beta != 0``)
    alpha, beta : Baumgarte gains on the constraint velocity and position (1/s, 1/s^2)
    qdd : (11,) out; forces : (4, 2) out, ground force on each foot (zero off the ground)

    Returns
    -------
    int
        ``STATUS_OK``, ``STATUS_RANK_DEFICIENT`` (minimum-norm forces used) or
        ``STATUS_NOT_SPD``.
    """
    d, dp, M = _total_inertia_k(A, q)
    h = np.empty(N_Q)
    bias_k(A, d, dp, qd, h)
    Q = np.empty(N_Q)
    applied_force_k(A, qd, v, qext, Q)
    J = np.empty((2 * N_LEGS, N_Q))
    gamma = np.empty(2 * N_LEGS)
    nc = _contact_rows(A, mask, dp, d, qd, J, gamma)
    L = np.empty((N_Q, N_Q))
    for m in range(N_LEGS):
        forces[m, 0] = 0.0
        forces[m, 1] = 0.0
    if not cholesky(M, np.int64(N_Q), L, 1e-14):
        for i in range(N_Q):
            qdd[i] = 0.0
        return STATUS_NOT_SPD
    B = np.empty((N_Q, nc + 1))
    for i in range(N_Q):
        B[i, 0] = Q[i] - h[i]
        for r in range(nc):
            B[i, 1 + r] = J[r, i]
    chol_solve(L, np.int64(N_Q), B, nc + 1)
    for i in range(N_Q):
        qdd[i] = B[i, 0]
    if nc == 0:
        return STATUS_OK
    X = np.ascontiguousarray(B[:, 1:])  # C order, as the impact's: one compiled _multipliers_k
    b = np.empty(nc)
    p = np.empty(2)
    r = 0
    for m in range(N_LEGS):
        if mask[m]:
            if beta != 0.0:
                point_k(A, FOOT[m], q, d, p)
            for c in range(2):
                s = gamma[r + c]
                jv = 0.0
                for k in range(N_Q):
                    s -= J[r + c, k] * B[k, 0]
                    jv += J[r + c, k] * qd[k]
                s -= alpha * jv
                if beta != 0.0:
                    s -= beta * (p[c] - footholds[m, c])
                b[r + c] = s
            r += 2
    return _multipliers_k(J, X, nc, b, mask, qdd, qdd, forces)


@njit(error_model="numpy")
def _sliding_rows_k(A, mask, slide, dp, d, qd, C, D, gamma):
    """The constraint rows ``C``, force rows ``D`` and ``gamma = -Cdot qd`` of the feet in
    ``mask``: a sticking foot (``slide[m] == 0``) gives its two rows (``D = C``), a sliding
    one its normal row, whose force acts along ``J_y + slide[m] J_x`` (Coulomb's
    ``F_t = slide[m] F_n``). Sticking feet's rows come first (their block of ``C X`` is the
    symmetric positive definite one of the sticking contacts). Returns ``(rows, sticking
    rows)``."""
    J = np.empty((2, N_Q))
    g = np.empty(2)
    r = np.int64(0)
    n_stick = np.int64(0)
    for sliding in range(2):
        for m in range(N_LEGS):
            if not mask[m] or (slide[m] != 0.0) != (sliding == 1):
                continue
            point_jacobian_k(A, FOOT[m], dp, J, np.int64(0))
            point_bias_k(A, FOOT[m], d, qd, g, np.int64(0))
            if sliding == 0:
                for c in range(2):
                    for k in range(N_Q):
                        C[r + c, k] = J[c, k]
                        D[r + c, k] = J[c, k]
                    gamma[r + c] = -g[c]
                r += 2
            else:
                for k in range(N_Q):
                    C[r, k] = J[1, k]
                    D[r, k] = J[1, k] + slide[m] * J[0, k]
                gamma[r] = -g[1]
                r += 1
        if sliding == 0:
            n_stick = r
    return r, n_stick


@njit(error_model="numpy")
def sliding_dynamics_k(A, q, qd, v, mask, slide, qext, qdd, forces):
    """Forward dynamics with sticking and sliding feet (Coulomb friction).

    The feet in ``mask`` are on the ground; a foot with ``slide[m] = 0`` sticks (both of
    its coordinates held), one with ``slide[m] = mu sigma`` slides: only its height is
    held, and the ground's force on it is ``(F_t, F_n) = (mu sigma F_n, F_n)``, the
    friction force of a foot that slides towards ``-sigma``. Then
    ``Mt qdd = Q - h + D^T lam`` and ``C qdd = gamma``, the force rows ``D`` differing from
    the constraint rows ``C`` on the sliding feet, so that ``C Mt^-1 D^T`` is not
    symmetric. It is solved by Gaussian elimination without pivoting, the sticking rows
    first: their pivots are those of a symmetric positive definite matrix, and a sliding
    row's pivot is the foot's effective inverse mass along the normal with friction
    acting (its Schur complement). A pivot not above ``CONTACT_RTOL`` times the largest
    diagonal entry is Painleve's case: no normal force or a negative one for every
    acceleration; the kernel then returns :data:`STATUS_INCONSISTENT` and leaves
    ``qdd`` at the unconstrained accelerations (the caller reports it, nothing is
    guessed).

    Returns ``STATUS_OK``, ``STATUS_NOT_SPD`` or ``STATUS_INCONSISTENT``; ``forces``
    (4, 2) gets every foot's ground force (zero off the ground).
    """
    d, dp, M = _total_inertia_k(A, q)
    h = np.empty(N_Q)
    bias_k(A, d, dp, qd, h)
    Q = np.empty(N_Q)
    applied_force_k(A, qd, v, qext, Q)
    C = np.empty((2 * N_LEGS, N_Q))
    D = np.empty((2 * N_LEGS, N_Q))
    gamma = np.empty(2 * N_LEGS)
    nc, n_stick = _sliding_rows_k(A, mask, slide, dp, d, qd, C, D, gamma)
    for m in range(N_LEGS):
        forces[m, 0] = 0.0
        forces[m, 1] = 0.0
    L = np.empty((N_Q, N_Q))
    if not cholesky(M, np.int64(N_Q), L, 1e-14):
        for i in range(N_Q):
            qdd[i] = 0.0
        return STATUS_NOT_SPD
    B = np.empty((N_Q, nc + 1))
    for i in range(N_Q):
        B[i, 0] = Q[i] - h[i]
        for r in range(nc):
            B[i, 1 + r] = D[r, i]
    chol_solve(L, np.int64(N_Q), B, nc + 1)
    for i in range(N_Q):
        qdd[i] = B[i, 0]
    if nc == 0:
        return STATUS_OK
    G = np.empty((nc, nc))
    b = np.empty(nc)
    scale = 0.0
    for i in range(nc):
        s = gamma[i]
        for k in range(N_Q):
            s -= C[i, k] * B[k, 0]
        b[i] = s
        for j in range(nc):
            s = 0.0
            for k in range(N_Q):
                s += C[i, k] * B[k, 1 + j]
            G[i, j] = s
        scale = max(scale, abs(G[i, i]))
    # elimination without pivoting (its order is the rows' meaning: sticking, then sliding)
    for p in range(nc):
        if not G[p, p] > CONTACT_RTOL * scale:
            return STATUS_INCONSISTENT
        for i in range(p + 1, nc):
            f = G[i, p] / G[p, p]
            if f != 0.0:
                for j in range(p, nc):
                    G[i, j] -= f * G[p, j]
                b[i] -= f * b[p]
    lam = np.empty(nc)
    for p in range(nc - 1, -1, -1):
        s = b[p]
        for j in range(p + 1, nc):
            s -= G[p, j] * lam[j]
        lam[p] = s / G[p, p]
    for i in range(N_Q):
        s = qdd[i]
        for r in range(nc):
            s += B[i, 1 + r] * lam[r]
        qdd[i] = s
    r = 0
    e = n_stick
    for m in range(N_LEGS):
        if mask[m] and slide[m] == 0.0:
            forces[m, 0] = lam[r]
            forces[m, 1] = lam[r + 1]
            r += 2
    for m in range(N_LEGS):
        if mask[m] and slide[m] != 0.0:
            forces[m, 1] = lam[e]
            forces[m, 0] = slide[m] * lam[e]
            e += 1
    return STATUS_OK


@njit(error_model="numpy")
def project_sliding_k(A, q, qd, mask, slide, footholds):
    """Put the feet in ``mask`` back on the ground: a sticking foot onto its foothold and at
    rest, a sliding one (``slide[m] != 0``) onto the ground's height with no normal
    velocity (its horizontal position and velocity are free). Positions by Gauss-Newton
    steps on those rows until below 1e-14 m; velocities by the plastic projection in the
    inertia metric, ``qd -= Mt^-1 C^T (C Mt^-1 C^T)^-1 C qd``. Returns a status
    (``STATUS_RANK_DEFICIENT`` when the rows lost rank: nothing is moved then)."""
    C = np.empty((2 * N_LEGS, N_Q))
    D = np.empty((2 * N_LEGS, N_Q))
    gamma = np.empty(2 * N_LEGS)
    d = np.empty((N_LINKS, 2))
    dp = np.empty((N_LINKS, 2))
    p = np.empty(2)
    for _ in range(3):
        directions_k(A, q, d, dp)
        nc, _n = _sliding_rows_k(A, mask, slide, dp, d, qd, C, D, gamma)
        phi = np.empty((nc, 1))
        worst = 0.0
        r = 0
        for sliding in range(2):
            for m in range(N_LEGS):
                if not mask[m] or (slide[m] != 0.0) != (sliding == 1):
                    continue
                point_k(A, FOOT[m], q, d, p)
                if sliding == 0:
                    phi[r, 0] = p[0] - footholds[m, 0]
                    phi[r + 1, 0] = p[1] - footholds[m, 1]
                    r += 2
                else:
                    phi[r, 0] = p[1]
                    r += 1
        for i in range(nc):
            worst = max(worst, abs(phi[i, 0]))
        if worst < 1e-14:
            break
        G = np.empty((nc, nc))
        gram(C, nc, N_Q, G)
        Lg = np.empty((nc, nc))
        if not cholesky(G, nc, Lg, 1e-12):
            return STATUS_RANK_DEFICIENT
        chol_solve(Lg, nc, phi, np.int64(1))
        for k in range(N_Q):
            s = 0.0
            for a in range(nc):
                s += C[a, k] * phi[a, 0]
            q[k] -= s
    d, dp, M = _total_inertia_k(A, q)
    nc, _n = _sliding_rows_k(A, mask, slide, dp, d, qd, C, D, gamma)
    if nc == 0:
        return STATUS_OK
    L = np.empty((N_Q, N_Q))
    if not cholesky(M, np.int64(N_Q), L, 1e-14):
        return STATUS_NOT_SPD
    X = np.empty((N_Q, nc))
    for i in range(N_Q):
        for r in range(nc):
            X[i, r] = C[r, i]
    chol_solve(L, np.int64(N_Q), X, nc)
    G = np.empty((nc, nc))
    for i in range(nc):
        for j in range(nc):
            s = 0.0
            for k in range(N_Q):
                s += C[i, k] * X[k, j]
            G[i, j] = s
    Lg = np.empty((nc, nc))
    if not cholesky(G, nc, Lg, CONTACT_RTOL):
        return STATUS_RANK_DEFICIENT
    w = np.empty((nc, 1))
    for i in range(nc):
        s = 0.0
        for k in range(N_Q):
            s += C[i, k] * qd[k]
        w[i, 0] = s
    chol_solve(Lg, nc, w, np.int64(1))
    for k in range(N_Q):
        s = 0.0
        for r in range(nc):
            s += X[k, r] * w[r, 0]
        qd[k] -= s
    return STATUS_OK


@njit(error_model="numpy")
def constraint_basis_k(A, mask, d, dp, qd, N, qdd_p, J):
    """Accelerations that keep the feet in ``mask`` at rest: ``qdd = qdd_p + N u``.

    The free coordinates are ``x_h``, ``y_h``, ``th9`` and the two angles of every leg in
    the air; each stance leg's angles follow from its 2 x 2 leg Jacobian, so
    ``J qdd + Jdot qd = 0`` holds exactly for every ``u``. Fills ``N`` (11 x nf, zero
    elsewhere), ``qdd_p`` (11,) and the stacked foot Jacobians ``J`` (rows 0..2 nstance-1);
    returns ``nf``, or -1 when a stance leg is singular (straight). ``N`` and ``J`` depend
    on the angles only, ``qdd_p`` also on the rates (:func:`stance_accelerations_k`).
    """
    nf = 3
    for m in range(N_LEGS):
        if not mask[m]:
            nf += 2
    for k in range(N_Q):
        qdd_p[k] = 0.0
        for c in range(nf):
            N[k, c] = 0.0
    N[0, 0] = 1.0
    N[1, 1] = 1.0
    N[BODY_Q, 2] = 1.0
    c = 3
    for m in range(N_LEGS):
        if not mask[m]:
            N[THIGH_Q[m], c] = 1.0
            N[SHANK_Q[m], c + 1] = 1.0
            c += 2
    r = np.int64(0)  # not a literal: one specialization of the callee (sim/status.py: codes)
    for m in range(N_LEGS):
        if not mask[m]:
            continue
        point_jacobian_k(A, FOOT[m], dp, J, r)
        point_bias_k(A, FOOT[m], d, qd, qdd_p, np.int64(0))  # qdd_p[0:2] is scratch until the end
        b0 = qdd_p[0]
        b1 = qdd_p[1]
        qdd_p[0] = 0.0
        qdd_p[1] = 0.0
        it = THIGH_Q[m]
        js = SHANK_Q[m]
        a11, a12, a21, a22 = J[r, it], J[r, js], J[r + 1, it], J[r + 1, js]
        det = a11 * a22 - a12 * a21
        if abs(det) < 1e-9:
            return -1
        # the stance foot's velocity from the free coordinates: base, body angle (front legs)
        for c in range(3):
            fc = 0 if c == 0 else (1 if c == 1 else 10)
            r0 = -J[r, fc]
            r1 = -J[r + 1, fc]
            N[it, c] = (r0 * a22 - a12 * r1) / det
            N[js, c] = (a11 * r1 - a21 * r0) / det
        r0 = -b0
        r1 = -b1
        qdd_p[it] = (r0 * a22 - a12 * r1) / det
        qdd_p[js] = (a11 * r1 - a21 * r0) / det
        r += 2
    return nf


@njit(error_model="numpy")
def stance_accelerations_k(A, mask, d, qd, J, qdd_p):
    """``qdd_p`` of :func:`constraint_basis_k` alone, at the rates ``qd``, from the foot
    Jacobians ``J`` it left (they depend on the angles only); zero off the stance legs.
    The same arithmetic as there, written out again: a call per leg, or this kernel
    called from there, made the full evaluation 10-20% slower."""
    for k in range(N_Q):
        qdd_p[k] = 0.0
    r = np.int64(0)
    for m in range(N_LEGS):
        if not mask[m]:
            continue
        point_bias_k(A, FOOT[m], d, qd, qdd_p, np.int64(0))  # qdd_p[0:2] is scratch until the end
        b0 = qdd_p[0]
        b1 = qdd_p[1]
        qdd_p[0] = 0.0
        qdd_p[1] = 0.0
        it = THIGH_Q[m]
        js = SHANK_Q[m]
        a11, a12, a21, a22 = J[r, it], J[r, js], J[r + 1, it], J[r + 1, js]
        det = a11 * a22 - a12 * a21
        r0 = -b0
        r1 = -b1
        qdd_p[it] = (r0 * a22 - a12 * r1) / det
        qdd_p[js] = (a11 * r1 - a21 * r0) / det
        r += 2


@njit(error_model="numpy")
def leg_force_k(J, r, it, js, b_it, b_js):
    """The force ``(F_x, F_y)`` of the stance foot of rows ``r, r + 1`` of the stacked foot
    Jacobians ``J`` that gives the generalized force ``b`` on that leg's two angles
    (``it``, ``js``): the leg's rows of ``J^T lambda = b``. A stance leg's angles appear
    in no other foot's Jacobian, so these two rows hold only its own foot's force; the
    solution is exact when ``b`` lies in the range of ``J^T``. The leg must not be
    straight: callers take ``J`` from :func:`constraint_basis_k`, which refuses a leg
    Jacobian with ``|det| < 1e-9``."""
    a11, a12, a21, a22 = J[r, it], J[r, js], J[r + 1, it], J[r + 1, js]
    det = a11 * a22 - a21 * a12
    return (b_it * a22 - a21 * b_js) / det, (a11 * b_js - a12 * b_it) / det


class DynWork(NamedTuple):
    """Scratch arrays of :func:`reduced_dynamics_k`, allocated once per run (an allocation
    costs about as much as a tenth of the whole evaluation)."""

    d: np.ndarray
    dp: np.ndarray
    N: np.ndarray
    qdd_p: np.ndarray
    J: np.ndarray
    M: np.ndarray
    h: np.ndarray
    Q: np.ndarray
    b: np.ndarray
    MN: np.ndarray
    Mr: np.ndarray
    br: np.ndarray
    L: np.ndarray
    free_q: np.ndarray  # (11,) int: the q index of each free coordinate (column of N)
    stance_q: np.ndarray  # (8,) int: the q indices of the stance legs' angles, leg by leg
    # 1 when the last call of reduced_dynamics_k on this record factored N^T Mt N into L
    # (and left d, dp, N, J, Mt in M, MN, free_q, stance_q of its angles and stance)
    factored: int


def dyn_work() -> np.record:
    """A fresh :class:`DynWork`."""
    n = N_Q
    return as_record(
        DynWork(
            d=np.empty((N_LINKS, 2)),
            dp=np.empty((N_LINKS, 2)),
            N=np.empty((n, n)),
            qdd_p=np.empty(n),
            J=np.empty((2 * N_LEGS, n)),
            M=np.empty((n, n)),
            h=np.empty(n),
            Q=np.empty(n),
            b=np.empty(n),
            MN=np.empty((n, n)),
            Mr=np.empty((n, n)),
            br=np.empty((n, 1)),
            L=np.empty((n, n)),
            free_q=np.zeros(n, dtype=np.int64),
            stance_q=np.zeros(2 * N_LEGS, dtype=np.int64),
            factored=0,
        ),
        readonly=False,
    )


#: Columns of the constraint basis that are dense (the base x, y and the body angle);
#: the others are unit vectors on a swing leg's angles.
N_BASE_COLUMNS = 3

# What :func:`reduced_dynamics_k` may take from its DynWork instead of computing it
# (numpy integers: numba would compile the kernel once more for each literal Python int).
#: Nothing: everything is computed.
KNOWN_NOTHING = np.int64(0)
#: ``W.d``, ``W.dp`` hold the link directions of ``q``.
KNOWN_DIRECTIONS = np.int64(1)
#: Also ``W.M`` (no armature), ``W.h``, ``W.N``, ``W.qdd_p``, ``W.J`` at the angles and
#: rates of ``q``, ``qd`` for the stance (left by the controller on the same model).
KNOWN_MODEL = np.int64(2)
#: The last call on this DynWork was at the same angles and stance (other rates or
#: voltages): what depends on the angles alone (directions, ``N``, ``J``, ``Mt`` and the
#: Cholesky factor of ``N^T Mt N``) is reused; the bias forces, ``qdd_p`` and the
#: right-hand side are computed at ``qd``. Two stages of the Runge-Kutta-Nystrom step
#: share their positions (:func:`fuzzyquad.sim.loop.rkn4_step_k`).
KNOWN_POSITION = np.int64(3)


@njit(error_model="numpy")
def reduced_dynamics_k(A, q, qd, v, mask, qext, qdd, forces, want_forces, known, W):
    """Constrained forward dynamics in the coordinates of :func:`constraint_basis_k`.

    Solves ``(N^T Mt N) u = N^T (Q - h - Mt qdd_p)``: the same accelerations as the KKT
    system of :func:`forward_dynamics_k` (tested to 1e-13 of the scale), at about a
    third of the cost. The products with ``N`` use its leg-wise structure: a column of
    a free coordinate holds a 1 at that coordinate and, for the three base columns only,
    the stance legs' angles (two rows a leg); a stance leg's angles are no free
    coordinate. The contact forces are computed (and ``forces`` written) only when
    ``want_forces``. Falls back to the KKT system (and its rank-deficient path) when a
    stance leg is straight. ``W`` is a :class:`DynWork`; ``known`` says what it already
    holds (:data:`KNOWN_NOTHING`, :data:`KNOWN_DIRECTIONS`, :data:`KNOWN_MODEL`,
    :data:`KNOWN_POSITION`), which is then not computed again; with
    :data:`KNOWN_POSITION` and no factorization left by the call before (it fell back
    to the KKT system), everything but the directions is computed. ``W.M`` is left
    holding ``Mt = M + armature`` (added in place), so a second call with
    :data:`KNOWN_MODEL` on the same ``W`` would add the armature twice.
    """
    if known == KNOWN_POSITION and W.factored == 1:
        return _known_position_k(A, qd, v, mask, qext, qdd, forces, want_forces, W)
    W.factored = 0
    d, dp, N, qdd_p, J, M, h, Q = (
        W.d[:],
        W.dp[:],
        W.N[:],
        W.qdd_p[:],
        W.J[:],
        W.M[:],
        W.h[:],
        W.Q[:],
    )
    free_q, stance_q = W.free_q[:], W.stance_q[:]
    if known == KNOWN_MODEL:
        nf = 3
        for m in range(N_LEGS):
            if not mask[m]:
                nf += 2
    else:
        if known == KNOWN_NOTHING:
            directions_k(A, q, d, dp)
        nf = constraint_basis_k(A, mask, d, dp, qd, N, qdd_p, J)
        if nf < 0:
            return forward_dynamics_k(
                A, q, qd, v, mask, qext, np.zeros((N_LEGS, 2)), 0.0, 0.0, qdd, forces
            )
        mass_matrix_k(A, dp, M)
        bias_k(A, d, dp, qd, h)
    applied_force_k(A, qd, v, qext, Q)
    # the free coordinates in the column order of constraint_basis_k, the stance angles
    free_q[0] = 0
    free_q[1] = 1
    free_q[2] = BODY_Q
    c = N_BASE_COLUMNS
    ns = 0
    for m in range(N_LEGS):
        if mask[m]:
            stance_q[ns] = THIGH_Q[m]
            stance_q[ns + 1] = SHANK_Q[m]
            ns += 2
        else:
            free_q[c] = THIGH_Q[m]
            free_q[c + 1] = SHANK_Q[m]
            c += 2
    # Mt = M + armature (into M); b = Q - h - Mt qdd_p (qdd_p is zero off the stance angles)
    b = W.b[:]
    for i in range(N_Q):
        for k in range(N_Q):
            M[i, k] += A.armature[i, k]
        s = Q[i] - h[i]
        for e in range(ns):
            s -= M[i, stance_q[e]] * qdd_p[stance_q[e]]
        b[i] = s
    # MN = Mt N, column by column
    MN = W.MN[:]
    for c in range(nf):
        fc = free_q[c]
        for i in range(N_Q):
            MN[i, c] = M[i, fc]
        if c < N_BASE_COLUMNS:
            for e in range(ns):
                sq = stance_q[e]
                nkc = N[sq, c]
                for i in range(N_Q):
                    MN[i, c] += M[i, sq] * nkc
    # Mr = N^T Mt N (symmetric), br = N^T b
    Mr = W.Mr[:]
    br = W.br[:]
    for a in range(nf):
        fa = free_q[a]
        for c in range(a, nf):
            s = MN[fa, c]
            if a < N_BASE_COLUMNS:
                for e in range(ns):
                    s += N[stance_q[e], a] * MN[stance_q[e], c]
            Mr[a, c] = s
            Mr[c, a] = s
        s = b[fa]
        if a < N_BASE_COLUMNS:
            for e in range(ns):
                s += N[stance_q[e], a] * b[stance_q[e]]
        br[a, 0] = s
    if not cholesky(Mr, nf, W.L[:], 1e-14):
        return forward_dynamics_k(
            A, q, qd, v, mask, qext, np.zeros((N_LEGS, 2)), 0.0, 0.0, qdd, forces
        )
    W.factored = 1
    return _reduced_solution_k(mask, nf, ns, qdd, forces, want_forces, W)


@njit(error_model="numpy")
def _known_position_k(A, qd, v, mask, qext, qdd, forces, want_forces, W):
    """:func:`reduced_dynamics_k` with :data:`KNOWN_POSITION`: the rates' part (bias
    forces, ``qdd_p``, applied forces, the right-hand side) at ``qd``, the rest from ``W``."""
    d, dp, N, qdd_p, J, M, h, Q = (
        W.d[:],
        W.dp[:],
        W.N[:],
        W.qdd_p[:],
        W.J[:],
        W.M[:],
        W.h[:],
        W.Q[:],
    )
    free_q, stance_q, b, br = W.free_q[:], W.stance_q[:], W.b[:], W.br[:]
    nf = np.int64(3)  # not literals: one specialization of what is called with them
    ns = np.int64(0)
    for m in range(N_LEGS):
        if mask[m]:
            ns += 2
        else:
            nf += 2
    bias_k(A, d, dp, qd, h)
    stance_accelerations_k(A, mask, d, qd, J, qdd_p)
    applied_force_k(A, qd, v, qext, Q)
    for i in range(N_Q):
        s = Q[i] - h[i]
        for e in range(ns):
            s -= M[i, stance_q[e]] * qdd_p[stance_q[e]]
        b[i] = s
    for a in range(nf):
        fa = free_q[a]
        s = b[fa]
        if a < N_BASE_COLUMNS:
            for e in range(ns):
                s += N[stance_q[e], a] * b[stance_q[e]]
        br[a, 0] = s
    return _reduced_solution_k(mask, nf, ns, qdd, forces, want_forces, W)


@njit(error_model="numpy", inline="always")
def _reduced_solution_k(mask, nf, ns, qdd, forces, want_forces, W):
    """The end of :func:`reduced_dynamics_k`: ``u`` from the factor ``W.L`` and
    ``W.br``, the accelerations and (``want_forces``) the contact forces."""
    N, qdd_p, J, M, h, Q = W.N[:], W.qdd_p[:], W.J[:], W.M[:], W.h[:], W.Q[:]
    free_q, stance_q, br = W.free_q[:], W.stance_q[:], W.br[:]
    chol_solve(W.L[:], nf, br, np.int64(1))
    # qdd = qdd_p + N u: the free coordinates are u, the stance angles follow the base
    for c in range(nf):
        qdd[free_q[c]] = br[c, 0]
    for e in range(ns):
        sq = stance_q[e]
        s = qdd_p[sq]
        for c in range(N_BASE_COLUMNS):
            s += N[sq, c] * br[c, 0]
        qdd[sq] = s
    if not want_forces:
        return STATUS_OK
    for m in range(N_LEGS):
        forces[m, 0] = 0.0
        forces[m, 1] = 0.0
    # J^T lambda = Mt qdd + h - Q. A stance leg's two angles appear in no other foot's
    # Jacobian, so their two rows give that foot's force from its 2 x 2 leg Jacobian
    # (exact: the right-hand side lies in the range of J^T by construction of qdd).
    r = np.int64(0)  # not a literal: one specialization of the callee
    for m in range(N_LEGS):
        if not mask[m]:
            continue
        it = THIGH_Q[m]
        js = SHANK_Q[m]
        b_it = h[it] - Q[it]
        b_js = h[js] - Q[js]
        for k in range(N_Q):
            b_it += M[it, k] * qdd[k]
            b_js += M[js, k] * qdd[k]
        forces[m, 0], forces[m, 1] = leg_force_k(J, r, it, js, b_it, b_js)
        r += 2
    return STATUS_OK


@njit(error_model="numpy")
def impact_k(A, q, qd, mask, qd_plus, impulses):
    """Plastic impact (eq 9) onto the feet in ``mask``; returns the status as above."""
    d, dp, M = _total_inertia_k(A, q)
    J = np.empty((2 * N_LEGS, N_Q))
    gamma = np.empty(2 * N_LEGS)
    nc = _contact_rows(A, mask, dp, d, qd, J, gamma)
    for m in range(N_LEGS):
        impulses[m, 0] = 0.0
        impulses[m, 1] = 0.0
    for i in range(N_Q):
        qd_plus[i] = qd[i]
    if nc == 0:
        return STATUS_OK
    L = np.empty((N_Q, N_Q))
    if not cholesky(M, np.int64(N_Q), L, 1e-14):
        return STATUS_NOT_SPD
    X = np.empty((N_Q, nc))
    for i in range(N_Q):
        for r in range(nc):
            X[i, r] = J[r, i]
    chol_solve(L, np.int64(N_Q), X, nc)
    b = np.empty(nc)
    for r in range(nc):
        s = 0.0
        for k in range(N_Q):
            s -= J[r, k] * qd[k]
        b[r] = s
    return _multipliers_k(J, X, nc, b, mask, qd, qd_plus, impulses)


@njit(error_model="numpy")
def energy_k(A, q, qd, with_armature):
    """(kinetic, potential) energy; potential is ``g sum m_k y_k`` (eq 3)."""
    d = np.empty((N_LINKS, 2))
    dp = np.empty((N_LINKS, 2))
    directions_k(A, q, d, dp)
    M = np.empty((N_Q, N_Q))
    mass_matrix_k(A, dp, M)
    ke = 0.0
    for i in range(N_Q):
        for j in range(N_Q):
            m = M[i, j] + (A.armature[i, j] if with_armature else 0.0)
            ke += 0.5 * qd[i] * m * qd[j]
    c = np.empty(2)
    center_of_mass_k(A, d, c)
    pe = A.mtot * A.g * (q[1] + c[1])
    return ke, pe


# ----------------------------------------------------------------------------- API
def mass_matrix(robot, q, *, armature: bool = False) -> np.ndarray:
    """Inertia matrix M(q) (11, 11) of the nine links, eqs (3)-(5).

    Parameters
    ----------
    armature : bool
        Add the rotors' reflected inertia ``S^T N^2 J_m S`` (default False, as in
        the plain link inertia of the public interface).
    """
    q = as_state(q, "q")
    A, _, dp = _dirs(robot, q)
    M = np.empty((N_Q, N_Q))
    mass_matrix_k(A, dp, M)
    return M + A.armature if armature else M


def bias_forces(robot, q, qd) -> np.ndarray:
    """h(q, qd) = C(q, qd) qd + G(q) (11,), eq (5); no motor terms."""
    q = as_state(q, "q")
    qd = as_state(qd, "qd")
    A, d, dp = _dirs(robot, q)
    h = np.empty(N_Q)
    bias_k(A, d, dp, qd, h)
    return h


def _voltages(v) -> np.ndarray:
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"voltages: expected 8 numbers, got {v!r}") from None
    if arr.shape != (N_MOTORS,):
        raise InputError(f"voltages: expected shape (8,) (hip/knee of A, B, C, D), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"voltages[{int(np.flatnonzero(~np.isfinite(arr))[0])}]: must be finite")
    return np.array(arr, order="C")  # writeable, as as_state's


@njit(error_model="numpy")
def motor_outputs_k(A, qd, voltages, torques, currents):
    """Joint torques and armature currents (n, 8) of the motors for rates (n, 11) and
    voltages (n, 8): the motor formulas of :func:`motor_outputs`, written once."""
    for k in range(qd.shape[0]):
        for m in range(N_MOTORS):
            v = voltages[k, m]
            if A.saturate:
                v = min(max(v, -A.v_max), A.v_max)
            rdot = A.S_val[m, 0] * qd[k, A.S_col[m, 0]] + A.S_val[m, 1] * qd[k, A.S_col[m, 1]]
            torques[k, m] = A.gain[m] * v - A.damp_m[m] * rdot
            currents[k, m] = (v - A.back_emf[m] * rdot) / A.resistance[m]


def motor_outputs(robot, qd, voltages) -> tuple[np.ndarray, np.ndarray]:
    """Joint torques and armature currents of the eight motors, for one state or many.

    With ``r_dot = S qd`` and the voltages clipped to ``+-V_t`` when the motors saturate
    (eqs 10-13 with the reflected model of docs/paper-map.md):
    ``tau = N K_T / R_a v - N^2 (B_m + K_T K_E / R_a) r_dot`` (the armature
    ``N^2 J_m r_ddot`` is part of the inertia) and ``i = (v - K_E N r_dot) / R_a``.
    ``qd`` (..., 11) and ``voltages`` (..., 8) are not validated here.
    """
    qd = np.asarray(qd, dtype=float)
    v = np.asarray(voltages, dtype=float)
    rates = np.ascontiguousarray(qd.reshape(-1, N_Q))
    volts = np.ascontiguousarray(v.reshape(-1, N_MOTORS))
    torques = np.empty_like(volts)
    currents = np.empty_like(volts)
    motor_outputs_k(robot.arrays, rates, volts, torques, currents)
    shape = np.broadcast_shapes(qd.shape[:-1], v.shape[:-1]) + (N_MOTORS,)
    return torques.reshape(shape), currents.reshape(shape)


def motor_torques(robot, qd, voltages) -> np.ndarray:
    """Joint torques (8,) of the eight motors, without the armature term (eqs 11-13).

    ``tau = N K_T / R_a v - N^2 (B_m + K_T K_E / R_a) r_dot`` with ``r_dot = S qd``;
    voltages are clipped to ``+-V_t`` when the robot's motors saturate (see
    :func:`motor_outputs`).
    """
    return motor_outputs(robot, as_state(qd, "qd"), _voltages(voltages))[0]


def motor_currents(robot, qd, voltages) -> np.ndarray:
    """Armature currents (8,), eq (11): ``i = (v - K_E N r_dot) / R_a``."""
    return motor_outputs(robot, as_state(qd, "qd"), _voltages(voltages))[1]


def motor_generalized_force(robot, qd, voltages) -> np.ndarray:
    """``S^T tau`` (11,): the motors' generalized force, without the armature term."""
    return robot.arrays.S.T @ motor_torques(robot, qd, voltages)


def body_torque(torque: float) -> np.ndarray:
    """Generalized force (11,) of a pure torque on the body (link 9), counter-clockwise positive."""
    torque = float(torque)
    if not np.isfinite(torque):
        raise InputError(f"torque: must be finite, got {torque!r}")
    out = np.zeros(N_Q)
    out[BODY_Q] = torque
    return out


def _external(external) -> np.ndarray:
    if external is None:
        return np.zeros(N_Q)
    return as_state(external, "external")


def _footholds(footholds) -> np.ndarray:
    arr = np.asarray(footholds, dtype=float)
    if arr.shape != (N_LEGS, 2) or not np.all(np.isfinite(arr)):
        raise InputError(f"footholds: expected a finite (4, 2) array, got shape {arr.shape}")
    return np.array(arr, order="C")  # writeable, as as_state's


def _report(status: int, singular: str, what: str) -> None:
    if status == STATUS_NOT_SPD:
        raise SingularContactError(f"{what}: the inertia matrix is not positive definite")
    if status == STATUS_RANK_DEFICIENT:
        msg = (
            f"{what}: the contact constraints are rank deficient (a straight leg?); "
            "minimum-norm contact forces were used"
        )
        if singular == "raise":
            raise SingularContactError(msg)
        if singular == "warn":
            warnings.warn(msg, SingularContactWarning, stacklevel=3)


def _singular_mode(singular: str) -> str:
    if singular not in ("warn", "raise", "ignore"):
        raise InputError(f"singular: expected 'warn', 'raise' or 'ignore', got {singular!r}")
    return singular


def forward_dynamics(
    robot,
    q,
    qd,
    voltages,
    stance,
    external=None,
    *,
    footholds=None,
    baumgarte=(0.0, 0.0),
    singular: str = "warn",
    return_status: bool = False,
):
    """Constrained forward dynamics: accelerations and contact forces (eqs 7-8, 15).

    Parameters
    ----------
    robot : Robot
    q, qd : array_like (11,)
    voltages : array_like (8,)
        Motor voltages, hip/knee of A, B, C, D.
    stance : str or (4,) bool
        Feet on the ground, e.g. ``"ABCD"`` (support) or ``"BCD"`` (A swings).
    external : array_like (11,), optional
        External generalized force (see :func:`body_torque`).
    footholds : array_like (4, 2), optional
        Ground points of the stance feet, for the Baumgarte position term.
    baumgarte : (alpha, beta)
        Drift control ``J qdd + Jdot qd = -alpha J qd - beta (p - p*)``; ``(0, 0)``
        (default) is the exact index-1 constraint.
    singular : {"warn", "raise", "ignore"}
        What to do when the contact constraints lose rank (straight legs): the
        minimum-norm contact forces are used, with a warning, an error, or silently.
    return_status : bool
        Also return the kernel's status code.

    Returns
    -------
    qdd : ndarray (11,)
    forces : ndarray (4, 2)
        Ground reaction force on each foot, zero rows for feet off the ground.
    status : int, only with ``return_status``
    """
    q = as_state(q, "q")
    qd = as_state(qd, "qd")
    v = _voltages(voltages)
    mask = stance_mask(stance)
    singular = _singular_mode(singular)
    alpha, beta = (float(x) for x in baumgarte)
    if beta != 0.0 and footholds is None:
        raise InputError("footholds: required when the Baumgarte position gain beta is non-zero")
    fh = np.zeros((N_LEGS, 2)) if footholds is None else _footholds(footholds)
    qdd = np.empty(N_Q)
    forces = np.empty((N_LEGS, 2))
    status = forward_dynamics_k(
        robot.arrays, q, qd, v, mask, _external(external), fh, alpha, beta, qdd, forces
    )
    _report(status, singular, "forward_dynamics")
    return (qdd, forces, status) if return_status else (qdd, forces)


def impact(robot, q, qd, stance_after, *, singular: str = "warn", return_status: bool = False):
    """Plastic impact at touchdown (eq 9): velocities after, and the ground impulses.

    Every foot in ``stance_after`` (the landing foot and the feet already down) ends
    with zero velocity. The rotors' inertia takes part in the impact.

    Returns
    -------
    qd_plus : ndarray (11,)
    impulses : ndarray (4, 2)
        Impulse of the ground on each foot (N s), zero rows off the ground.
    status : int, only with ``return_status``
    """
    q = as_state(q, "q")
    qd = as_state(qd, "qd")
    mask = stance_mask(stance_after)
    singular = _singular_mode(singular)
    qd_plus = np.empty(N_Q)
    impulses = np.empty((N_LEGS, 2))
    status = impact_k(robot.arrays, q, qd, mask, qd_plus, impulses)
    _report(status, singular, "impact")
    return (qd_plus, impulses, status) if return_status else (qd_plus, impulses)


def kinetic_energy(robot, q, qd, *, armature: bool = True) -> float:
    """Kinetic energy ``qd^T Mt qd / 2`` of links and (by default) rotors, J."""
    ke, _ = energy_k(robot.arrays, as_state(q, "q"), as_state(qd, "qd"), armature)
    return float(ke)


def potential_energy(robot, q) -> float:
    """Gravitational potential energy ``g sum m_k y_k`` (eq 3), J."""
    q = as_state(q, "q")
    _, pe = energy_k(robot.arrays, q, np.zeros(N_Q), False)
    return float(pe)
