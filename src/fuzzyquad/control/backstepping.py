"""Backstepping and fuzzy-backstepping controllers (Sect. 4, eqs 29-42).

Per angle::

    z1 = th - th_d,  alpha = -k1 z1 + th_d_dot,  z2 = th_dot - alpha
    a* = alpha_dot - k2 z2            (+ optionally -z1, the cross term of eq 41)

with ``alpha_dot = -k1 (th_dot - th_d_dot) + th_d_ddot`` (the gains are held over a
sample). Eq (40) is inverse dynamics through the motor model; with feet on the ground
and eight motors the accelerations must also keep the stance feet still, so the
voltages are found by constraint-consistent inverse dynamics on the controller's
(nominal) model:

1. ``qdd = qdd_p + N u`` spans the accelerations that keep the stance feet at rest:
   the free coordinates are the rear hip, the body angle and the swing leg's two
   angles; each stance leg follows from its 2 x 2 leg Jacobian.
2. ``u`` fits the nine angles' accelerations to ``a*`` in least squares.
3. ``N^T (Mt qdd + h + D qd) = N^T B v`` fixes ``v`` up to its null space ``Z`` (5
   dimensions in support, 3 in a swing), which holds the internal forces.
4. The internal forces are chosen by a QP: minimal ``|v|`` subject to
   ``F_n >= F_min`` and ``|F_t| <= margin mu F_n`` at each stance foot (or the
   minimum-norm voltages, as the paper would have it).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import njit
from .._linalg import chol_solve, cholesky, householder_qr
from .._records import as_record
from ..model.dynamics import (
    N_BASE_COLUMNS,
    bias_k,
    constraint_basis_k,
    dyn_work,
    leg_force_k,
    mass_matrix_k,
)
from ..model.kinematics import directions_k, point_jacobian_k, point_k
from ..model.layout import FIRST_ANGLE_Q, FOOT, N_LEGS, N_LINKS, N_MOTORS, N_Q, SHANK_Q, THIGH_Q
from .fuzzy import FuzzyBank, fuzzy_gains_k
from .qp import QP_OK, min_norm_qp_k

__all__ = [
    "Backstepping",
    "FuzzyBackstepping",
    "Controller",
    "CTRL_OK",
    "CTRL_QP_FAILED",
    "CTRL_SINGULAR",
    "CTRL_LIMITED",
    "CTRL_RELAXED",
    "control_k",
    "reconstruct_base_k",
    "ctrl_work",
]

CTRL_OK = 0
#: Even the relaxed problem (:func:`limited_voltages_k`) had no solution: the minimum-norm
#: voltages, clipped to the rating, are used.
CTRL_QP_FAILED = 1
#: A leg Jacobian or the voltage map lost rank; voltages set to zero.
CTRL_SINGULAR = 2
#: No voltages within the rating realize a* exactly: the tracking was relaxed (a least-squares
#: compromise) while the voltage limits, the minimum normal force and the friction cone hold.
CTRL_LIMITED = 3
#: No internal forces realize a* with the ground only pushing, within its cone (the motion
#: asks a foot to pull or slip): the tracking was relaxed, the feet kept on the ground.
CTRL_RELAXED = 4


#: Most QP constraints: 3 per stance foot (4 feet) and 2 per motor (the voltage box).
N_CONS = 3 * N_LEGS + 2 * N_MOTORS
# The QP's sizes are passed as np.int64 values. numba types a literal integer
# argument (``row = 0``, ``8``) as its own type and compiles the callee for it as well as
# for int64: four copies of the QP in the first compilation instead of one.


class ControlArrays(NamedTuple):
    fuzzy: bool
    k1: np.ndarray  # (9,) fixed gains (unused when fuzzy)
    k2: np.ndarray
    cross_term: bool
    qp: bool
    f_min: float
    mu: float  # friction coefficient the QP respects (margin included)
    v_limit: float  # |v_i| <= v_limit in the QP (inf: no limit)
    relax_weight: float  # weight of |v|^2 against the tracking in the relaxed QP


class CtrlWork(NamedTuple):
    """Scratch arrays of :func:`control_k`, allocated once per run."""

    z1: np.ndarray
    z1d: np.ndarray
    astar: np.ndarray
    d: np.ndarray
    dp: np.ndarray
    qdd: np.ndarray
    H: np.ndarray
    g: np.ndarray
    L: np.ndarray
    tau: np.ndarray
    Pt: np.ndarray
    rhs: np.ndarray
    Qf: np.ndarray
    Rf: np.ndarray
    Ps: np.ndarray  # (8, 3) the base rows of P over the stance legs' motors, transposed
    Qs: np.ndarray  # (8, 8) their QR's Q
    rb: np.ndarray  # (3,) the base rows' right-hand side less the swing motors' share
    stm: np.ndarray  # (8,) int: the stance legs' motors, ascending
    y: np.ndarray
    R: np.ndarray
    w: np.ndarray
    Cq: np.ndarray
    dq: np.ndarray
    hW: np.ndarray  # Householder scratch
    hv: np.ndarray
    hu: np.ndarray
    qa: np.ndarray  # QP scratch
    qu: np.ndarray
    qG: np.ndarray
    qL: np.ndarray
    qr: np.ndarray
    qz: np.ndarray
    p2: np.ndarray  # leg odometry scratch
    Jf: np.ndarray
    MtN: np.ndarray  # relaxed QP scratch (voltage limits)
    Mr: np.ndarray
    Lr: np.ndarray
    X: np.ndarray
    Sq: np.ndarray
    Lam: np.ndarray
    Hv: np.ndarray
    Lv: np.ndarray
    fv: np.ndarray
    Cv: np.ndarray
    dv: np.ndarray
    v0: np.ndarray
    relax: np.ndarray  # (1,): |E qdd - a*| of the last relaxed sample (rad/s^2)


def ctrl_work() -> np.record:
    """A fresh :class:`CtrlWork`."""
    n = N_Q
    e = np.empty
    return as_record(
        CtrlWork(
            z1=e(N_LINKS),
            z1d=e(N_LINKS),
            astar=e(N_LINKS),
            d=e((N_LINKS, 2)),
            dp=e((N_LINKS, 2)),
            qdd=e(n),
            H=e((n, n)),
            g=e((n, 1)),
            L=e((n, n)),
            tau=e(n),
            Pt=e((N_MOTORS, n)),
            rhs=e(n),
            Qf=e((N_MOTORS, N_MOTORS)),
            Rf=e((n, n)),
            Ps=e((N_MOTORS, N_BASE_COLUMNS)),
            Qs=e((N_MOTORS, N_MOTORS)),
            rb=e(3),
            stm=np.zeros(N_MOTORS, dtype=np.int64),
            y=e(n),
            R=e((8, 9)),
            w=e(8),
            Cq=e((N_CONS, N_MOTORS)),
            dq=e(N_CONS),
            hW=e((8, n)),
            hv=e(8),
            hu=e(8),
            qa=np.zeros(8, dtype=np.int64),
            qu=e(N_CONS),
            qG=e((8, 8)),
            qL=e((8, 8)),
            qr=e((8, 1)),
            qz=e(N_MOTORS),
            p2=e(2),
            Jf=e((2, n)),
            MtN=e((n, 8)),
            Mr=e((8, 8)),
            Lr=e((8, 8)),
            X=e((8, 8)),
            Sq=e((n, N_MOTORS)),
            Lam=e((8, 8)),
            Hv=e((N_MOTORS, N_MOTORS)),
            Lv=e((N_MOTORS, N_MOTORS)),
            fv=e((N_MOTORS, 1)),
            Cv=e((N_CONS, N_MOTORS)),
            dv=e(N_CONS),
            v0=e(N_MOTORS),
            relax=np.zeros(1),
        ),
        readonly=False,
    )


@njit(error_model="numpy")
def desired_acceleration_k(ctrl, fuzzy, q, qd, th_d, thd_d, thdd_d, k1, k2, ctrl_ws):
    """Gains (fuzzy, eq 42, or fixed) and the backstepping acceleration ``a*`` (eqs 29-40).

    Fills ``k1``, ``k2`` and ``ctrl_ws.astar`` (9,).
    """
    z1, z1d, astar = ctrl_ws.z1[:], ctrl_ws.z1d[:], ctrl_ws.astar[:]
    for i in range(N_LINKS):
        z1[i] = q[FIRST_ANGLE_Q + i] - th_d[i]
        z1d[i] = qd[FIRST_ANGLE_Q + i] - thd_d[i]
    if ctrl.fuzzy:
        fuzzy_gains_k(fuzzy, z1, z1d, k1, k2)
    else:
        for i in range(N_LINKS):
            k1[i] = ctrl.k1[i]
            k2[i] = ctrl.k2[i]
    for i in range(N_LINKS):
        z2 = z1d[i] + k1[i] * z1[i]
        astar[i] = thdd_d[i] - k1[i] * z1d[i] - k2[i] * z2
        if ctrl.cross_term:
            astar[i] -= z1[i]


@njit(error_model="numpy")
def fit_accelerations_k(nominal, stance, q, qd, known_directions, ctrl_ws, model_ws):
    """Accelerations ``qdd = qdd_p + N u`` that keep the stance feet still and fit ``a*``.

    ``u`` is the least-squares fit of the nine angles' accelerations to ``a*``; fills
    ``ctrl_ws.qdd``, and ``M``, ``h``, ``N``, ``qdd_p``, ``J`` of the nominal model in
    ``model_ws`` (a :class:`~fuzzyquad.model.dynamics.DynWork`: the plant's dynamics can
    take them from there when both models are one). Returns ``nf``, the number of free
    coordinates, or -1 when the fit is singular (a straight stance leg, or too few feet
    down for eight motors). With ``known_directions``, ``ctrl_ws.d``, ``dp`` hold the link
    directions of ``q`` already (they depend on its nine angles only).
    """
    d, dp, M, h = ctrl_ws.d[:], ctrl_ws.dp[:], model_ws.M[:], model_ws.h[:]
    N, qdd_p, J, qdd = model_ws.N[:], model_ws.qdd_p[:], model_ws.J[:], ctrl_ws.qdd[:]
    astar = ctrl_ws.astar[:]
    if not known_directions:
        directions_k(nominal, q, d, dp)
    model_ws.factored = 0  # M, N, J are about to change: no factorization of theirs is left
    mass_matrix_k(nominal, dp, M)
    bias_k(nominal, d, dp, qd, h)
    nf = constraint_basis_k(nominal, stance, d, dp, qd, N, qdd_p, J)
    if nf < 0 or nf > 8:
        return -1
    # least squares fit of the angles' accelerations: (E^T E) u = E^T (a* - E qdd_p)
    H, g, L = ctrl_ws.H[:], ctrl_ws.g[:], ctrl_ws.L[:]
    for a in range(nf):
        for b in range(a, nf):
            s = 0.0
            for i in range(N_LINKS):
                s += N[FIRST_ANGLE_Q + i, a] * N[FIRST_ANGLE_Q + i, b]
            H[a, b] = s
            H[b, a] = s
        s = 0.0
        for i in range(N_LINKS):
            s += N[FIRST_ANGLE_Q + i, a] * (astar[i] - qdd_p[FIRST_ANGLE_Q + i])
        g[a, 0] = s
    if not cholesky(H, nf, L, 1e-12):
        return -1
    chol_solve(L, nf, g, np.int64(1))
    for k in range(N_Q):
        s = qdd_p[k]
        for c in range(nf):
            s += N[k, c] * g[c, 0]
        qdd[k] = s
    return nf


@njit(error_model="numpy")
def minimum_norm_voltages_k(nominal, nf, qd, v, ctrl_ws, model_ws):
    """The minimum-norm voltages that realize ``ctrl_ws.qdd``: ``N^T B v = N^T tau``.

    ``tau = Mt qdd + h + D qd`` is the generalized force the motors and the ground must
    supply. Leaves in the columns ``nf..7`` of ``ctrl_ws.Qf`` an orthonormal basis of the
    null space of the voltage map ``P = N^T B`` (the internal forces). Returns False when
    the voltage map is singular.

    A swing leg's two columns of ``N`` are unit vectors on its angles, which only its own
    two motors move: its rows of ``P`` hold those two motors alone, whose voltages follow
    from that 2 x 2 block. What is left is the three base rows over the stance legs'
    motors, with the swing motors' share moved to the right-hand side: the minimum-norm
    solution of that, by the QR of a (2 n_stance) x 3 block instead of 8 x nf, is the
    minimum-norm solution of the whole, and the null space lies on the stance motors.
    With four feet down this is the QR of all of ``P^T``.
    """
    M, h, N, qdd = model_ws.M[:], model_ws.h[:], model_ws.N[:], ctrl_ws.qdd[:]
    tau = ctrl_ws.tau[:]
    for i in range(N_Q):
        s = h[i]
        for j in range(N_Q):
            s += (M[i, j] + nominal.armature[i, j]) * qdd[j]
        tau[i] = s
    for mo in range(N_MOTORS):  # + S^T diag(damping) S qd, through the two entries of each row of S
        c0, c1 = nominal.S_col[mo, 0], nominal.S_col[mo, 1]
        s0, s1 = nominal.S_val[mo, 0], nominal.S_val[mo, 1]
        t = nominal.damp_m[mo] * (s0 * qd[c0] + s1 * qd[c1])
        tau[c0] += s0 * t
        tau[c1] += s1 * t
    # P = N^T B (nf x 8), stored transposed; rhs = N^T tau
    Pt, rhs = ctrl_ws.Pt[:], ctrl_ws.rhs[:]
    for c in range(nf):
        s = 0.0
        for i in range(N_Q):
            s += N[i, c] * tau[i]
        rhs[c] = s
        for mo in range(N_MOTORS):  # B = S^T diag(gain): two entries a column
            Pt[mo, c] = nominal.gain[mo] * (
                nominal.S_val[mo, 0] * N[nominal.S_col[mo, 0], c]
                + nominal.S_val[mo, 1] * N[nominal.S_col[mo, 1], c]
            )
    # the stance legs' motors: those with no entry in a swing leg's rows
    Ps, Qs, rb, stm = ctrl_ws.Ps[:], ctrl_ws.Qs[:], ctrl_ws.rb[:], ctrl_ws.stm[:]
    ns = np.int64(0)  # not a literal: one specialization of the callee
    for mo in range(N_MOTORS):
        swing = False
        for c in range(N_BASE_COLUMNS, nf):
            swing = swing or Pt[mo, c] != 0.0
        if not swing:
            stm[ns] = mo
            ns += 1
    if ns != N_MOTORS - (nf - N_BASE_COLUMNS):  # not two motors a swing leg: no such robot here
        return False
    for i in range(N_BASE_COLUMNS):
        rb[i] = rhs[i]
    # each swing leg's voltages from its 2 x 2 block (its two motors, in ascending order)
    for c in range(N_BASE_COLUMNS, nf, 2):
        a = -1
        b = -1
        for mo in range(N_MOTORS):
            if Pt[mo, c] != 0.0 or Pt[mo, c + 1] != 0.0:
                if a < 0:
                    a = mo
                else:
                    b = mo
        if b < 0:
            return False
        det = Pt[a, c] * Pt[b, c + 1] - Pt[b, c] * Pt[a, c + 1]
        scale = max(max(abs(Pt[a, c]), abs(Pt[b, c + 1])), max(abs(Pt[b, c]), abs(Pt[a, c + 1])))
        if not abs(det) > 1e-9 * scale * scale:  # as the QR's relative pivots below (NaN: singular)
            return False
        v[a] = (rhs[c] * Pt[b, c + 1] - Pt[b, c] * rhs[c + 1]) / det
        v[b] = (Pt[a, c] * rhs[c + 1] - rhs[c] * Pt[a, c + 1]) / det
        for i in range(N_BASE_COLUMNS):
            rb[i] -= Pt[a, i] * v[a] + Pt[b, i] * v[b]
    # the base rows over the stance motors: Ps = Q R, the minimum-norm solution Q1 R^-T rb,
    # the null space Q2
    for j in range(ns):
        for i in range(N_BASE_COLUMNS):
            Ps[j, i] = Pt[stm[j], i]
    Rf, y = ctrl_ws.Rf[:], ctrl_ws.y[:]
    householder_qr(Ps, ns, N_BASE_COLUMNS, Qs, Rf, ctrl_ws.hW, ctrl_ws.hv, ctrl_ws.hu)
    rmax = 0.0
    for c in range(N_BASE_COLUMNS):
        if abs(Rf[c, c]) > rmax:
            rmax = abs(Rf[c, c])
    if not rmax > 0.0:  # a voltage map of zeros (or NaN) realizes nothing
        return False
    for c in range(N_BASE_COLUMNS):  # forward substitution with R^T
        if not abs(Rf[c, c]) > 1e-9 * rmax:  # written so that a NaN pivot counts as singular
            return False
        s = rb[c]
        for r in range(c):
            s -= Rf[r, c] * y[r]
        y[c] = s / Rf[c, c]
    Qf = ctrl_ws.Qf[:]
    for mo in range(N_MOTORS):
        for z in range(nf, N_MOTORS):
            Qf[mo, z] = 0.0
    for j in range(ns):
        mo = stm[j]
        s = 0.0
        for c in range(N_BASE_COLUMNS):
            s += Qs[j, c] * y[c]
        v[mo] = s
        for z in range(N_MOTORS - nf):
            Qf[mo, nf + z] = Qs[j, N_BASE_COLUMNS + z]
    return True


@njit(error_model="numpy")
def _lower_solve(L, n, b, x):
    """x = L^-1 b for the lower-triangular n x n block of L."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]


@njit(error_model="numpy")
def limited_voltages_k(nominal, ctrl, stance, nf, nc, v, lam, ctrl_ws, model_ws):
    """Voltages within the rating when none realizes a* exactly: a least-squares compromise.

    On entry ``v`` holds the minimum-norm voltages ``v_p`` that realize the fitted
    accelerations and ``ctrl_ws.R[:, 0]`` the contact forces they give. For voltages
    ``v = v_p + d`` the nominal model's constrained accelerations and contact forces are
    affine in ``d``: ``qdd = qdd_fit + S_q d``, ``lam = lam_p + Lam d``. The QP

        min 1/2 |E S_q d + (E qdd_fit - a*)|^2 + eps/2 |v_p + d|^2
        s.t. |v_p + d| <= V_t,  F_n >= F_min,  |F_t| <= mu F_n

    trades the tracking of the nine angles (in least squares) for the limits, never the
    ground's ability only to push; ``eps`` (``relax_weight`` times the mean curvature)
    picks the smallest voltages among equally good fits. The voltage box is a constraint
    only where the motors are limited (``V_t`` finite); on every robot it is the
    fallback when no internal forces keep the feet on the ground with exact tracking.
    Returns ``CTRL_LIMITED`` with the size of the relaxation, ``|E qdd - a*|`` (rad/s^2),
    in ``ctrl_ws.relax[0]``, or ``CTRL_QP_FAILED`` when even the relaxed problem has no
    solution (the minimum-norm voltages, clipped to the rating, are used).
    """
    M, N, J = model_ws.M[:], model_ws.N[:], model_ws.J[:]
    qdd, Pt, astar = ctrl_ws.qdd[:], ctrl_ws.Pt[:], ctrl_ws.astar[:]
    MtN, Mr, Lr, X, Sq, Lam = (
        ctrl_ws.MtN[:],
        ctrl_ws.Mr[:],
        ctrl_ws.Lr[:],
        ctrl_ws.X[:],
        ctrl_ws.Sq[:],
        ctrl_ws.Lam[:],
    )
    Hv, Lv, fv, Cv = ctrl_ws.Hv[:], ctrl_ws.Lv[:], ctrl_ws.fv[:], ctrl_ws.Cv[:]
    dv, v0, R = ctrl_ws.dv[:], ctrl_ws.v0[:], ctrl_ws.R[:]
    for mo in range(N_MOTORS):
        v0[mo] = v[mo]
    # accelerations per volt: S_q = N (N^T Mt N)^-1 N^T B
    for i in range(N_Q):
        for c in range(nf):
            s = 0.0
            for k in range(N_Q):
                if N[k, c] != 0.0:
                    s += (M[i, k] + nominal.armature[i, k]) * N[k, c]
            MtN[i, c] = s
    for a in range(nf):
        for c in range(nf):
            s = 0.0
            for k in range(N_Q):
                s += N[k, a] * MtN[k, c]
            Mr[a, c] = s
    if not cholesky(Mr, nf, Lr, 1e-12):
        return _clipped_k(ctrl, v)
    for a in range(nf):
        for mo in range(N_MOTORS):
            X[a, mo] = Pt[mo, a]
    chol_solve(Lr, nf, X, np.int64(N_MOTORS))
    for i in range(N_Q):
        for mo in range(N_MOTORS):
            s = 0.0
            for a in range(nf):
                s += N[i, a] * X[a, mo]
            Sq[i, mo] = s
    # contact forces per volt: J^T Lam = Mt S_q - B (in the range of J^T: N^T Mt S_q = N^T B),
    # foot by foot from its leg's two rows (leg_force_k)
    r = np.int64(0)  # not a literal: one specialization of the callee
    for m in range(N_LEGS):
        if not stance[m]:
            continue
        it, js = THIGH_Q[m], SHANK_Q[m]
        for mo in range(N_MOTORS):
            t_it = 0.0
            t_js = 0.0
            for c in range(nf):
                t_it += MtN[it, c] * X[c, mo]
                t_js += MtN[js, c] * X[c, mo]
            for e in range(2):  # - B: B = S^T diag(gain), two entries a column
                k = nominal.S_col[mo, e]
                if k == it:
                    t_it -= nominal.S_val[mo, e] * nominal.gain[mo]
                elif k == js:
                    t_js -= nominal.S_val[mo, e] * nominal.gain[mo]
            Lam[r, mo], Lam[r + 1, mo] = leg_force_k(J, r, it, js, t_it, t_js)
        r += 2
    # the objective 1/2 d^T H d + f^T d
    trace = 0.0
    for a in range(N_MOTORS):
        for b in range(a, N_MOTORS):
            s = 0.0
            for i in range(N_LINKS):
                s += Sq[FIRST_ANGLE_Q + i, a] * Sq[FIRST_ANGLE_Q + i, b]
            Hv[a, b] = s
            Hv[b, a] = s
        trace += Hv[a, a]
    eps = ctrl.relax_weight * trace / N_MOTORS
    for a in range(N_MOTORS):
        Hv[a, a] += eps
        s = eps * v0[a]
        for i in range(N_LINKS):
            s += Sq[FIRST_ANGLE_Q + i, a] * (qdd[FIRST_ANGLE_Q + i] - astar[i])
        fv[a, 0] = -s
    if not cholesky(Hv, np.int64(N_MOTORS), Lv, 1e-14):
        return _clipped_k(ctrl, v)
    chol_solve(Lv, np.int64(N_MOTORS), fv, np.int64(1))  # fv := d*, the unconstrained minimizer
    # constraints C d >= b as (C L^-T) y >= b - C d*, with d = d* + L^-T y
    row = np.int64(0)  # not a literal (the note below N_CONS)
    for f in range(nc // 2):
        ix, iy = 2 * f, 2 * f + 1
        for kind in range(3):
            sgn = 0.0 if kind == 0 else (-1.0 if kind == 1 else 1.0)
            cn = 1.0 if kind == 0 else ctrl.mu
            b = (ctrl.f_min if kind == 0 else 0.0) - (cn * R[iy, 0] + sgn * R[ix, 0])
            for mo in range(N_MOTORS):
                ctrl_ws.qz[mo] = cn * Lam[iy, mo] + sgn * Lam[ix, mo]
            _store_row_k(Lv, ctrl_ws.qz[:], fv, b, Cv, dv, row, ctrl_ws.y)
            row += 1
    for mo in range(N_MOTORS if ctrl.v_limit < np.inf else 0):
        for sgn in (1.0, -1.0):
            for k in range(N_MOTORS):
                ctrl_ws.qz[k] = sgn if k == mo else 0.0
            _store_row_k(
                Lv, ctrl_ws.qz[:], fv, -ctrl.v_limit - sgn * v0[mo], Cv, dv, row, ctrl_ws.y
            )
            row += 1
    y = ctrl_ws.w[:]
    if _qp_k(Cv, dv, row, np.int64(N_MOTORS), y, ctrl_ws) != QP_OK:
        return _clipped_k(ctrl, v)
    # d = d* + L^-T y (back substitution)
    d = ctrl_ws.y[:]
    for i in range(N_MOTORS - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, N_MOTORS):
            s -= Lv[k, i] * d[k]
        d[i] = s / Lv[i, i]
    for mo in range(N_MOTORS):
        d[mo] += fv[mo, 0]
        v[mo] = v0[mo] + d[mo]
    size = 0.0  # |E qdd - a*| at the relaxed voltages
    for i in range(N_LINKS):
        e = qdd[FIRST_ANGLE_Q + i] - astar[i]
        for mo in range(N_MOTORS):
            e += Sq[FIRST_ANGLE_Q + i, mo] * d[mo]
        size += e * e
    ctrl_ws.relax[0] = np.sqrt(size)
    f = 0
    for m in range(N_LEGS):
        if stance[m]:
            for c in range(2):
                s = R[2 * f + c, 0]
                for mo in range(N_MOTORS):
                    s += Lam[2 * f + c, mo] * d[mo]
                lam[m, c] = s
            f += 1
    return CTRL_LIMITED


@njit(error_model="numpy", inline="always")
def _qp_k(C, d, m, n, w, ctrl_ws):
    """:func:`~.qp.min_norm_qp_k` on the first ``m`` rows of ``C w >= d``, with its scratch
    from ``ctrl_ws``."""
    return min_norm_qp_k(
        C,
        d,
        m,
        n,
        w,
        1e-9,
        ctrl_ws.qa[:],
        ctrl_ws.qu[:],
        ctrl_ws.qG[:],
        ctrl_ws.qL[:],
        ctrl_ws.qr[:],
        ctrl_ws.qz[:],
    )


@njit(error_model="numpy")
def _store_row_k(Lv, c, dstar, b, Cv, dv, row, scratch):
    """Row ``row`` of the transformed constraints: ``(L^-1 c)^T y >= b - c . d*``."""
    _lower_solve(Lv, N_MOTORS, c, scratch)
    s = b
    for k in range(N_MOTORS):
        Cv[row, k] = scratch[k]
        s -= c[k] * dstar[k, 0]
    dv[row] = s


@njit(error_model="numpy")
def _clipped_k(ctrl, v):
    for mo in range(N_MOTORS):
        v[mo] = min(max(v[mo], -ctrl.v_limit), ctrl.v_limit)
    return CTRL_QP_FAILED


@njit(error_model="numpy")
def internal_forces_k(nominal, ctrl, stance, nf, v, lam, ctrl_ws, model_ws):
    """Choose the internal forces: add the null-space voltages of the QP to ``v``.

    The contact forces are affine in the null-space coordinates ``w`` (columns ``nf..``
    of ``Qf``): ``J^T lam = tau - B v_p - B Z w``, solved foot by foot from each stance
    leg's two rows (:func:`~fuzzyquad.model.dynamics.leg_force_k`; exact, as both parts lie
    in the range of ``J^T``: ``N^T (tau - B v_p) = 0`` and ``N^T B Z = 0``). The QP
    (minimal ``|w|``, i.e. minimal ``|v|``, subject to ``F_n >= F_min`` and
    ``|F_t| <= mu F_n`` at each stance foot) picks ``w``; with ``internal_forces =
    "min_norm"``, ``w = 0``. Where the QP has no solution, the relaxed QP of
    :func:`limited_voltages_k` trades tracking for the ground's constraints. Fills the
    planned forces ``lam`` (4, 2); returns ``CTRL_OK``, ``CTRL_LIMITED`` (relaxed: the
    ground's constraints alone are solvable, the rating is not), ``CTRL_RELAXED`` (relaxed:
    the ground's constraints admit no exact tracking) or ``CTRL_QP_FAILED`` (the relaxed
    problem has no solution either).
    """
    for m in range(N_LEGS):
        lam[m, 0] = 0.0
        lam[m, 1] = 0.0
    nc = 2 * (N_LEGS - (nf - N_BASE_COLUMNS) // 2)
    if nc == 0:
        return CTRL_OK
    J, tau, Qf = model_ws.J[:], ctrl_ws.tau[:], ctrl_ws.Qf[:]
    nz = N_MOTORS - nf
    R = ctrl_ws.R[:]
    # tau - B v_p and B Z, once (ctrl_ws.H is free again by now)
    Bz = ctrl_ws.H[:]
    for k in range(N_Q):
        for z in range(nz):
            Bz[k, z] = 0.0
    for mo in range(N_MOTORS):  # B = S^T diag(gain): two entries a column
        for e in range(2):
            k = nominal.S_col[mo, e]
            bg = nominal.S_val[mo, e] * nominal.gain[mo]
            tau[k] -= bg * v[mo]
            for z in range(nz):
                Bz[k, z] += bg * Qf[mo, nf + z]
    r = np.int64(0)  # J^T R = [tau - B v_p, -B Z], foot by foot
    for m in range(N_LEGS):
        if not stance[m]:
            continue
        it, js = THIGH_Q[m], SHANK_Q[m]
        R[r, 0], R[r + 1, 0] = leg_force_k(J, r, it, js, tau[it], tau[js])
        for z in range(nz):
            R[r, 1 + z], R[r + 1, 1 + z] = leg_force_k(J, r, it, js, -Bz[it, z], -Bz[js, z])
        r += 2
    w = ctrl_ws.w[:]
    for z in range(nz):
        w[z] = 0.0
    status = CTRL_OK
    if ctrl.qp and nz > 0:
        Cq, dq = ctrl_ws.Cq[:], ctrl_ws.dq[:]
        row = np.int64(0)  # not a literal (the note below N_CONS)
        for f in range(nc // 2):
            ix, iy = 2 * f, 2 * f + 1
            # F_n >= F_min
            for z in range(nz):
                Cq[row, z] = R[iy, 1 + z]
            dq[row] = ctrl.f_min - R[iy, 0]
            row += 1
            # mu F_n - F_t >= 0 and mu F_n + F_t >= 0
            for sgn in (-1.0, 1.0):
                for z in range(nz):
                    Cq[row, z] = ctrl.mu * R[iy, 1 + z] + sgn * R[ix, 1 + z]
                dq[row] = -(ctrl.mu * R[iy, 0] + sgn * R[ix, 0])
                row += 1
        limited = ctrl.v_limit < np.inf
        if limited:  # |v_p + Z w| <= V_t, motor by motor
            for mo in range(N_MOTORS):
                for sgn in (1.0, -1.0):
                    for z in range(nz):
                        Cq[row, z] = sgn * Qf[mo, nf + z]
                    dq[row] = -ctrl.v_limit - sgn * v[mo]
                    row += 1
        contact_rows = 3 * (nc // 2)
        if _qp_k(Cq, dq, row, nz, w, ctrl_ws) != QP_OK:
            # the relaxed problem gives the voltages, the feet kept on the ground; the status
            # names the cause: the rating (the contact rows alone are solvable) or the ground
            ground = (not limited) or _qp_k(Cq, dq, contact_rows, nz, w, ctrl_ws) != QP_OK
            status = limited_voltages_k(nominal, ctrl, stance, nf, nc, v, lam, ctrl_ws, model_ws)
            return CTRL_RELAXED if (ground and status == CTRL_LIMITED) else status
    for z in range(nz):
        for mo in range(N_MOTORS):
            v[mo] += w[z] * Qf[mo, nf + z]
    f = 0
    for m in range(N_LEGS):
        if stance[m]:
            for c in range(2):
                s = R[2 * f + c, 0]
                for z in range(nz):
                    s += R[2 * f + c, 1 + z] * w[z]
                lam[m, c] = s
            f += 1
    return status


@njit(error_model="numpy")
def control_k(
    nominal,
    ctrl,
    fuzzy,
    q,
    qd,
    stance,
    th_d,
    thd_d,
    thdd_d,
    v,
    k1,
    k2,
    lam,
    known_directions,
    ctrl_ws,
    model_ws,
):
    """Voltages (8,) from the measured state; fills the gains and the planned contact forces.

    The four steps of the module docstring: ``a*``, the acceleration fit, the
    minimum-norm voltages, the internal forces. ``nominal`` is the controller's model;
    ``known_directions`` and ``model_ws`` (where the nominal model's ``M``, ``h``, ``N``,
    ``qdd_p``, ``J`` at ``q`` are left) as in :func:`fit_accelerations_k`. Returns a
    ``CTRL_*`` status.
    """
    desired_acceleration_k(ctrl, fuzzy, q, qd, th_d, thd_d, thdd_d, k1, k2, ctrl_ws)
    nf = fit_accelerations_k(nominal, stance, q, qd, known_directions, ctrl_ws, model_ws)
    if nf < 0:
        return CTRL_SINGULAR
    if not minimum_norm_voltages_k(nominal, nf, qd, v, ctrl_ws, model_ws):
        return CTRL_SINGULAR
    status = internal_forces_k(nominal, ctrl, stance, nf, v, lam, ctrl_ws, model_ws)
    if (
        ctrl.v_limit < np.inf
    ):  # the QP holds the box to its tolerance (1e-9 V): commanded exactly within
        for mo in range(N_MOTORS):
            v[mo] = min(max(v[mo], -ctrl.v_limit), ctrl.v_limit)
    return status


@njit(error_model="numpy")
def reconstruct_base_k(nominal, th, thd, stance, footholds, q, qd, known_directions, ctrl_ws):
    """Leg odometry: the rear hip from measured angles through the first stance foot.

    Fills ``q``, ``qd`` (11,) from the angles (9,) and their rates; returns False when
    no foot is on the ground. ``ctrl_ws`` is a :class:`CtrlWork` (scratch); when True,
    ``ctrl_ws.d``, ``dp`` hold the link directions of ``q`` (with ``known_directions``
    they hold them already, from the caller).
    """
    for i in range(N_LINKS):
        q[FIRST_ANGLE_Q + i] = th[i]
        qd[FIRST_ANGLE_Q + i] = thd[i]
    f = -1
    for m in range(N_LEGS):
        if stance[m]:
            f = m
            break
    if f < 0:
        return False
    q[0] = 0.0
    q[1] = 0.0
    d, dp, p, Jf = ctrl_ws.d[:], ctrl_ws.dp[:], ctrl_ws.p2[:], ctrl_ws.Jf[:]
    if not known_directions:
        directions_k(nominal, q, d, dp)
    point_k(nominal, FOOT[f], q, d, p)
    q[0] = footholds[f, 0] - p[0]
    q[1] = footholds[f, 1] - p[1]
    point_jacobian_k(nominal, FOOT[f], dp, Jf, np.int64(0))
    for c in range(2):
        s = 0.0
        for j in range(N_LINKS):
            s += Jf[c, FIRST_ANGLE_Q + j] * thd[j]
        qd[c] = -s
    return True


class Controller:
    """Common part of the two controllers: the nominal model and the realization settings.

    Parameters
    ----------
    robot : Robot
        The controller's (nominal) model.
    config : Config, optional
        Gait, fuzzy and control settings; default: those of the ``paper`` preset with
        this robot.
    """

    uses_fuzzy = False
    name = "controller"

    def __init__(self, robot, config=None, **control_overrides):
        from ..config import Config, load_config

        if config is None:
            base = load_config("paper")
            config = Config(
                robot=robot,
                gait=base.gait,
                fuzzy=base.fuzzy,
                control=base.control,
                simulation=base.simulation,
            )
        if control_overrides:
            config = config.with_overrides(
                {f"control.{k}": v for k, v in control_overrides.items()}
            )
        self.robot = robot
        self.config = config
        self.params = config.control
        self.fuzzy = FuzzyBank(config.fuzzy)
        k1_0, k2_0 = self.fuzzy.gains_at_zero()
        c = self.params
        self.k1 = np.array(c.k1) if c.k1 is not None else k1_0
        self.k2 = np.array(c.k2) if c.k2 is not None else k2_0
        self.arrays = as_record(
            ControlArrays(
                fuzzy=self.uses_fuzzy,
                k1=self.k1,
                k2=self.k2,
                cross_term=c.cross_term,
                qp=c.internal_forces == "qp",
                f_min=c.min_normal_force,
                mu=c.friction_margin * robot.contact.friction,
                v_limit=float(robot.motors.V_t) if c.voltage_aware else np.inf,
                relax_weight=c.relax_weight,
            ),
            readonly=True,
        )

    def __call__(self, q, qd, stance, theta_d, theta_d_dot, theta_d_ddot):
        """One control step from Python: ``(voltages, k1, k2, planned_forces, status)``."""
        from ..model.kinematics import as_state
        from ..model.layout import stance_mask

        v, k1, k2, lam = (
            np.empty(N_MOTORS),
            np.empty(N_LINKS),
            np.empty(N_LINKS),
            np.empty((N_LEGS, 2)),
        )
        args = [np.array(x, dtype=float) for x in (theta_d, theta_d_dot, theta_d_ddot)]
        status = control_k(
            self.robot.arrays,
            self.arrays,
            self.fuzzy.arrays,
            as_state(q, "q"),
            as_state(qd, "qd"),
            stance_mask(stance),
            *args,
            v,
            k1,
            k2,
            lam,
            False,
            ctrl_work(),
            dyn_work(),
        )
        return v, k1, k2, lam, status

    def __repr__(self) -> str:
        return f"{type(self).__name__}(robot={self.robot.name!r})"


class FuzzyBackstepping(Controller):
    """Backstepping whose gains k1, k2 are scheduled by the 18 fuzzy systems (eq 42).

    ``ctrl.fuzzy`` is the :class:`~fuzzyquad.control.fuzzy.FuzzyBank`.
    """

    uses_fuzzy = True
    name = "fuzzy"


class Backstepping(Controller):
    """Fixed-gain backstepping, the paper's "backstepping alone" baseline.

    Gains ``ctrl.k1``, ``ctrl.k2`` (9,): ``control.k1``/``k2`` of the config, by default
    what the fuzzy bank gives at zero error.
    """

    uses_fuzzy = False
    name = "backstepping"
