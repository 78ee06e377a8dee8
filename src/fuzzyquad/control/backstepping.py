"""Backstepping and fuzzy-backstepping controllers (Sect. 4, eqs 29-42).

Per angle (DESIGN.md 4)::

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

import numba as nb
import numpy as np

from .._linalg import chol_solve, cholesky, gram, householder_qr
from .._records import as_record
from .fuzzy import FuzzyBank, fuzzy_gains_k
from ..model.dynamics import bias_k, constraint_basis_k, mass_matrix_k
from ..model.kinematics import directions_k, point_jacobian_k, point_k
from ..model.layout import FOOT, N_Q
from .qp import QP_OK, min_norm_qp_k

__all__ = ["Backstepping", "FuzzyBackstepping", "Controller", "CTRL_OK", "CTRL_QP_FAILED",
           "CTRL_SINGULAR"]

CTRL_OK = 0
#: The QP had no solution (the motion needs a pulling or slipping foot); minimum-norm used.
CTRL_QP_FAILED = 1
#: A leg Jacobian or the voltage map lost rank; voltages set to zero.
CTRL_SINGULAR = 2


class ControlArrays(NamedTuple):
    fuzzy: bool
    k1: np.ndarray          # (9,) fixed gains (unused when fuzzy)
    k2: np.ndarray
    cross_term: bool
    qp: bool
    f_min: float
    mu: float               # friction coefficient the QP respects (margin included)


class CtrlWork(NamedTuple):
    """Scratch arrays of :func:`control_k`, allocated once per run."""

    z1: np.ndarray
    z1d: np.ndarray
    astar: np.ndarray
    d: np.ndarray
    dp: np.ndarray
    M: np.ndarray
    h: np.ndarray
    N: np.ndarray
    qdd: np.ndarray
    J: np.ndarray
    H: np.ndarray
    g: np.ndarray
    L: np.ndarray
    tau: np.ndarray
    Pt: np.ndarray
    rhs: np.ndarray
    Qf: np.ndarray
    Rf: np.ndarray
    y: np.ndarray
    JJ: np.ndarray
    LJ: np.ndarray
    R: np.ndarray
    w: np.ndarray
    Cq: np.ndarray
    dq: np.ndarray
    hW: np.ndarray      # Householder scratch
    hv: np.ndarray
    qa: np.ndarray      # QP scratch
    qu: np.ndarray
    qG: np.ndarray
    qL: np.ndarray
    qr: np.ndarray
    qz: np.ndarray
    p2: np.ndarray      # leg odometry scratch
    Jf: np.ndarray


def ctrl_work() -> CtrlWork:
    """A fresh :class:`CtrlWork`."""
    n = N_Q
    e = np.empty
    return as_record(CtrlWork(z1=e(9), z1d=e(9), astar=e(9), d=e((9, 2)), dp=e((9, 2)), M=e((n, n)), h=e(n),
                    N=e((n, n)), qdd=e(n), J=e((8, n)), H=e((n, n)), g=e((n, 1)), L=e((n, n)), tau=e(n),
                    Pt=e((8, n)), rhs=e(n), Qf=e((8, 8)), Rf=e((n, n)), y=e(n), JJ=e((8, 8)), LJ=e((8, 8)),
                    R=e((8, 9)), w=e(8), Cq=e((12, 8)), dq=e(12), hW=e((8, n)), hv=e(8),
                    qa=np.zeros(8, dtype=np.int64), qu=e(12), qG=e((8, 8)), qL=e((8, 8)), qr=e((8, 1)),
                    qz=e(8), p2=e(2), Jf=e((2, n))), readonly=False)


@nb.njit(cache=True, error_model="numpy")
def control_k(A, C, F, q, qd, mask, th_d, thd_d, thdd_d, v, k1, k2, lam, W):
    """Voltages (8,) from the measured state; fills the gains and the planned contact forces.

    ``A`` is the controller's (nominal) model, ``W`` a :class:`CtrlWork`. Returns a
    ``CTRL_*`` status.
    """
    z1, z1d, astar = W.z1, W.z1d, W.astar
    for i in range(9):
        z1[i] = q[2 + i] - th_d[i]
        z1d[i] = qd[2 + i] - thd_d[i]
    if C.fuzzy:
        fuzzy_gains_k(F, z1, z1d, k1, k2)
    else:
        for i in range(9):
            k1[i] = C.k1[i]
            k2[i] = C.k2[i]
    for i in range(9):
        z2 = z1d[i] + k1[i] * z1[i]
        astar[i] = thdd_d[i] - k1[i] * z1d[i] - k2[i] * z2
        if C.cross_term:
            astar[i] -= z1[i]

    d, dp, M, h, N, qdd, J = W.d, W.dp, W.M, W.h, W.N, W.qdd, W.J
    directions_k(A.dirs, q, d, dp)
    mass_matrix_k(A, dp, M)
    bias_k(A, d, dp, qd, h)
    # accelerations that keep the stance feet still: qdd = qdd_p + N u
    nf = constraint_basis_k(A, mask, d, dp, qd, N, qdd, J)
    if nf < 0 or nf > 8:  # a straight stance leg, or too few feet down for eight motors
        return CTRL_SINGULAR
    nc = 2 * (4 - (nf - 3) // 2)

    # least squares fit of the angles' accelerations: (E^T E) u = E^T (a* - E qdd_p)
    H, g, L = W.H, W.g, W.L
    for a in range(nf):
        for b in range(a, nf):
            s = 0.0
            for i in range(9):
                s += N[2 + i, a] * N[2 + i, b]
            H[a, b] = s
            H[b, a] = s
        s = 0.0
        for i in range(9):
            s += N[2 + i, a] * (astar[i] - qdd[2 + i])
        g[a, 0] = s
    if not cholesky(H, nf, L, 1e-12):
        return CTRL_SINGULAR
    chol_solve(L, nf, g, 1)
    for k in range(N_Q):
        s = qdd[k]
        for c in range(nf):
            s += N[k, c] * g[c, 0]
        qdd[k] = s

    # required generalized force of the motors and the ground
    tau = W.tau
    for i in range(N_Q):
        s = h[i]
        for j in range(N_Q):
            s += (M[i, j] + A.armature[i, j]) * qdd[j]
        tau[i] = s
    for mo in range(8):  # + S^T diag(damping) S qd, through the two entries of each row of S
        c0, c1 = A.S_col[mo, 0], A.S_col[mo, 1]
        s0, s1 = A.S_val[mo, 0], A.S_val[mo, 1]
        t = A.damp_m[mo] * (s0 * qd[c0] + s1 * qd[c1])
        tau[c0] += s0 * t
        tau[c1] += s1 * t
    # P = N^T B (nf x 8), stored transposed; rhs = N^T tau
    Pt, rhs = W.Pt, W.rhs
    for c in range(nf):
        s = 0.0
        for i in range(N_Q):
            s += N[i, c] * tau[i]
        rhs[c] = s
        for mo in range(8):  # B = S^T diag(gain): two entries a column
            Pt[mo, c] = A.gain[mo] * (A.S_val[mo, 0] * N[A.S_col[mo, 0], c] + A.S_val[mo, 1] * N[A.S_col[mo, 1], c])
    # P^T = Q R: the minimum-norm solution is Q1 R^-T rhs, the null space of P is Q2
    Qf, Rf, y = W.Qf, W.Rf, W.y
    householder_qr(Pt, 8, nf, Qf, Rf, W.hW, W.hv)
    rmax = 0.0
    for c in range(nf):
        rmax = max(rmax, abs(Rf[c, c]))
    for c in range(nf):  # forward substitution with R^T
        if abs(Rf[c, c]) < 1e-9 * rmax:
            return CTRL_SINGULAR
        s = rhs[c]
        for r in range(c):
            s -= Rf[r, c] * y[r]
        y[c] = s / Rf[c, c]
    for mo in range(8):
        s = 0.0
        for c in range(nf):
            s += Qf[mo, c] * y[c]
        v[mo] = s
    for m in range(4):
        lam[m, 0] = 0.0
        lam[m, 1] = 0.0
    status = CTRL_OK
    if nc == 0:
        return status
    # contact forces as an affine function of the null-space coordinates w (columns
    # nf.. of Qf): lam = (J J^T)^-1 J (tau - B v_p - B Z w)
    nz = 8 - nf
    JJ, LJ, R = W.JJ, W.LJ, W.R
    gram(J, nc, N_Q, JJ)
    if not cholesky(JJ, nc, LJ, 1e-12):
        return CTRL_SINGULAR
    # tau - B v_p and B Z, once (W.tau and W.H are free again by now)
    Bz = W.H
    for k in range(N_Q):
        for z in range(nz):
            Bz[k, z] = 0.0
    for mo in range(8):  # B = S^T diag(gain): two entries a column
        for e in range(2):
            k = A.S_col[mo, e]
            bg = A.S_val[mo, e] * A.gain[mo]
            tau[k] -= bg * v[mo]
            for z in range(nz):
                Bz[k, z] += bg * Qf[mo, nf + z]
    for a in range(nc):
        s0 = 0.0
        for k in range(N_Q):
            s0 += J[a, k] * tau[k]
        R[a, 0] = s0
        for z in range(nz):
            s = 0.0
            for k in range(N_Q):
                s -= J[a, k] * Bz[k, z]
            R[a, 1 + z] = s
    chol_solve(LJ, nc, R, 1 + nz)
    w = W.w
    for z in range(nz):
        w[z] = 0.0
    if C.qp and nz > 0:
        ncons = 3 * (nc // 2)
        Cq, dq = W.Cq, W.dq
        row = 0
        for f in range(nc // 2):
            ix, iy = 2 * f, 2 * f + 1
            # F_n >= F_min
            for z in range(nz):
                Cq[row, z] = R[iy, 1 + z]
            dq[row] = C.f_min - R[iy, 0]
            row += 1
            # mu F_n - F_t >= 0 and mu F_n + F_t >= 0
            for sgn in (-1.0, 1.0):
                for z in range(nz):
                    Cq[row, z] = C.mu * R[iy, 1 + z] + sgn * R[ix, 1 + z]
                dq[row] = -(C.mu * R[iy, 0] + sgn * R[ix, 0])
                row += 1
        if min_norm_qp_k(Cq, dq, ncons, nz, w, 1e-9, W.qa, W.qu, W.qG, W.qL, W.qr, W.qz) != QP_OK:
            for z in range(nz):
                w[z] = 0.0
            status = CTRL_QP_FAILED
    for z in range(nz):
        for mo in range(8):
            v[mo] += w[z] * Qf[mo, nf + z]
    f = 0
    for m in range(4):
        if mask[m]:
            for c in range(2):
                s = R[2 * f + c, 0]
                for z in range(nz):
                    s += R[2 * f + c, 1 + z] * w[z]
                lam[m, c] = s
            f += 1
    return status


@nb.njit(cache=True, error_model="numpy")
def reconstruct_base_k(A, th, thd, mask, footholds, q, qd, W):
    """Leg odometry: the rear hip from measured angles through the first stance foot.

    Fills ``q``, ``qd`` (11,) from the angles (9,) and their rates; returns False when
    no foot is on the ground. ``W`` is a :class:`CtrlWork` (scratch).
    """
    for i in range(9):
        q[2 + i] = th[i]
        qd[2 + i] = thd[i]
    f = -1
    for m in range(4):
        if mask[m]:
            f = m
            break
    if f < 0:
        return False
    q[0] = 0.0
    q[1] = 0.0
    d, dp, p, Jf = W.d, W.dp, W.p2, W.Jf
    directions_k(A.dirs, q, d, dp)
    point_k(A.C, FOOT[f], q, d, p)
    q[0] = footholds[f, 0] - p[0]
    q[1] = footholds[f, 1] - p[1]
    point_jacobian_k(A.C, FOOT[f], dp, Jf, 0)
    for c in range(2):
        s = 0.0
        for j in range(9):
            s += Jf[c, 2 + j] * thd[j]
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
            config = Config(robot=robot, gait=base.gait, fuzzy=base.fuzzy, control=base.control,
                            simulation=base.simulation)
        if control_overrides:
            config = config.with_overrides({f"control.{k}": v for k, v in control_overrides.items()})
        self.robot = robot
        self.config = config
        self.params = config.control
        self.fuzzy = FuzzyBank(config.fuzzy)
        k1_0, k2_0 = self.fuzzy.gains_at_zero()
        c = self.params
        self.k1 = np.array(c.k1) if c.k1 is not None else k1_0
        self.k2 = np.array(c.k2) if c.k2 is not None else k2_0
        self.arrays = as_record(ControlArrays(
            fuzzy=self.uses_fuzzy, k1=self.k1, k2=self.k2, cross_term=c.cross_term,
            qp=c.internal_forces == "qp", f_min=c.min_normal_force,
            mu=c.friction_margin * robot.contact.friction,
        ), readonly=True)

    def __call__(self, q, qd, stance, theta_d, theta_d_dot, theta_d_ddot):
        """One control step from Python: ``(voltages, k1, k2, planned_forces, status)``."""
        from ..model.kinematics import as_state
        from ..model.layout import stance_mask

        v, k1, k2, lam = np.empty(8), np.empty(9), np.empty(9), np.empty((4, 2))
        args = [np.ascontiguousarray(x, dtype=float) for x in (theta_d, theta_d_dot, theta_d_ddot)]
        status = control_k(self.robot.arrays, self.arrays, self.fuzzy.arrays, as_state(q, "q"),
                           as_state(qd, "qd"), stance_mask(stance), *args, v, k1, k2, lam, ctrl_work())
        return v, k1, k2, lam, status

    def __repr__(self) -> str:
        return f"{type(self).__name__}(robot={self.robot.name!r})"


class FuzzyBackstepping(Controller):
    """Backstepping whose gains k1, k2 are scheduled by the 18 fuzzy systems (eq 42).

    ``ctrl.fuzzy`` is the :class:`~fuzzyquad.fuzzy.FuzzyBank`.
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
