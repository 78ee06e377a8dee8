"""Hybrid simulation of the walking robot: one entry point, :func:`simulate`.

The plant (true parameters) runs under a controller (nominal parameters) sampled at
``control.sample_time`` with a zero-order hold. Between samples the constrained
dynamics of the stance feet are integrated by RK4 (``simulation.substeps`` steps per
sample), each step followed by a projection onto the contact constraints (positions by
Gauss-Newton, velocities by the plastic projection). Touchdowns are located inside the
step by bisection on the swing foot's height, followed by the plastic impact (eq 9)
with every foot down; lift-offs happen at the sample where the support phase ends.

The loop is compiled; the Python driver splits a run into segments at the times where a
perturbation changes the plant or the external torque, so any number of perturbations
costs nothing inside the loop.
"""

from __future__ import annotations

import functools
import math
import warnings
from typing import NamedTuple

import numba as nb
import numpy as np

from ._linalg import chol_solve, cholesky, gram
from ._records import as_record
from .control import CTRL_QP_FAILED, CTRL_SINGULAR, control_k, ctrl_work, reconstruct_base_k
from .gait import (
    PHASE_SUPPORT,
    PHASE_SWING,
    PS_KIND,
    PS_LEG,
    PS_T0,
    desired_k,
    start_support_k,
    start_swing_k,
)
from .model.dynamics import STATUS_OK, STATUS_RANK_DEFICIENT, dyn_work, forward_dynamics_k, impact_k, reduced_dynamics_k
from .model.kinematics import directions_k, point_jacobian_k, point_k, point_velocity_k
from .model.layout import FOOT, FRONT_HIP, KNEE, N_Q

__all__ = ["simulate", "STATUS_NAMES", "EVENT_NAMES"]

# run status codes
ST_OK, ST_FELL, ST_SLIPPED, ST_DIVERGED, ST_TRACKING, ST_UNREACHABLE, ST_LIFTED = 0, 1, 2, 3, 4, 5, 6
STATUS_NAMES = ("ok", "fell", "slipped", "diverged", "tracking_lost", "unreachable", "foot_lifted")
# event kinds
(EV_LIFTOFF, EV_TOUCHDOWN, EV_PULL, EV_FRICTION, EV_PULL_IMPULSE, EV_QP, EV_SINGULAR, EV_FAILURE,
 EV_IMPULSE_FRICTION) = range(9)
EVENT_NAMES = ("liftoff", "touchdown", "pulling_force", "friction_exceeded", "pulling_impulse",
               "qp_infeasible", "contacts_singular", "failure", "impulse_friction_exceeded")
# Events "pulling_force", "friction_exceeded" and "qp_infeasible" stand for a run of
# consecutive samples: their time is the run's start, their value the most negative
# normal force, the largest |F_t|/F_n, or the number of samples.


class SimArrays(NamedTuple):
    dt: float
    nsub: int
    tracking_bound: float
    fall_height: float
    slip_time: float
    max_rate: float
    mu: float             # the plant's friction coefficient (checks)
    arm_height: float
    T_m: float


class Buffers(NamedTuple):
    """Outputs of the compiled loop, one row per control sample."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    theta_d: np.ndarray
    theta_d_dot: np.ndarray
    v: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    forces: np.ndarray
    stance: np.ndarray


class Events(NamedTuple):
    """The event buffer and the loop's counters (a record: it is passed at every sample)."""

    t: np.ndarray
    kind: np.ndarray
    leg: np.ndarray
    val: np.ndarray
    counters: np.ndarray  # [n_events, n_recorded_rows]


class RunState(NamedTuple):
    """Everything the loop carries from one segment to the next (with the stance mask)."""

    q: np.ndarray
    qd: np.ndarray
    footholds: np.ndarray
    ps: np.ndarray
    misc: np.ndarray      # [armed, slip timers (4), pull runs (4), friction runs (4), pull timers (4), QP run]


class SimWork(NamedTuple):
    """Scratch arrays of the loop's helpers, allocated once per run (a record)."""

    d: np.ndarray
    dp: np.ndarray
    p: np.ndarray
    J: np.ndarray
    phi: np.ndarray
    JJ: np.ndarray
    L: np.ndarray
    qn: np.ndarray
    qdn: np.ndarray
    tmp_qd: np.ndarray
    tmp_imp: np.ndarray
    tmp_f: np.ndarray
    K: np.ndarray


def sim_work():
    """A fresh :class:`SimWork` record."""
    e = np.empty
    return as_record(SimWork(d=e((9, 2)), dp=e((9, 2)), p=e(2), J=e((8, N_Q)), phi=e((8, 1)), JJ=e((8, 8)),
                             L=e((8, 8)), qn=e(N_Q), qdn=e(N_Q), tmp_qd=e(N_Q), tmp_imp=e((4, 2)),
                             tmp_f=e((4, 2)), K=e((9, N_Q))), readonly=False)


# ----------------------------------------------------------------------------- kernels
@nb.njit(cache=True, error_model="numpy")
def _event(E, t, kind, leg, val):
    n = E.counters[0]
    if n < E.t.shape[0]:
        E.t[n] = t
        E.kind[n] = kind
        E.leg[n] = leg
        E.val[n] = val
    E.counters[0] = n + 1


@nb.njit(cache=True, error_model="numpy")
def _project_k(P, q, qd, mask, footholds, SW):
    """Put the stance feet back on their footholds (positions) and at rest (velocities).

    Positions: Gauss-Newton steps ``dq = -J^T (J J^T)^-1 phi`` until the residual is below
    1e-14 m (usually none is needed: RK4 keeps the feet within ~1e-15 m over a sample).
    Velocities: when a stance foot moves faster than 1e-12 m/s, the plastic projection
    (the impact map onto the same feet), which takes out the constraint-violating part in
    the inertia metric. ``SW`` is a :class:`SimWork`.
    """
    nc = 0
    for m in range(4):
        if mask[m]:
            nc += 2
    if nc == 0:
        return STATUS_OK
    d, dp, J, phi, JJ, L, p = SW.d, SW.dp, SW.J, SW.phi, SW.JJ, SW.L, SW.p
    for _ in range(3):
        directions_k(P.dirs, q, d, dp)
        r = 0
        worst = 0.0
        for m in range(4):
            if mask[m]:
                point_k(P.C, FOOT[m], q, d, p)
                phi[r, 0] = p[0] - footholds[m, 0]
                phi[r + 1, 0] = p[1] - footholds[m, 1]
                worst = max(worst, abs(phi[r, 0]), abs(phi[r + 1, 0]))
                r += 2
        if worst < 1e-14:
            break
        r = 0
        for m in range(4):
            if mask[m]:
                point_jacobian_k(P.C, FOOT[m], dp, J, r)
                r += 2
        gram(J, nc, N_Q, JJ)
        if not cholesky(JJ, nc, L, 1e-12):
            return STATUS_RANK_DEFICIENT  # a straight stance leg: reported as an event
        chol_solve(L, nc, phi, 1)
        for k in range(N_Q):
            s = 0.0
            for a in range(nc):
                s += J[a, k] * phi[a, 0]
            q[k] -= s
    # velocities: project only when the stance feet move by more than 1e-12 m/s
    directions_k(P.dirs, q, d, dp)
    vmax = 0.0
    for m in range(4):
        if mask[m]:
            point_velocity_k(P.C, FOOT[m], dp, qd, p)
            vmax = max(vmax, abs(p[0]), abs(p[1]))
    if vmax < 1e-12:
        return STATUS_OK
    status = impact_k(P, q, qd, mask, SW.tmp_qd, SW.tmp_imp)
    qd[:] = SW.tmp_qd
    return status


@nb.njit(cache=True, error_model="numpy")
def _rk4_k(P, q, qd, v, mask, qext, fh, h, qn, qdn, forces0, W, K):
    """One classical RK4 step of the constrained dynamics; ``forces0`` gets the contact
    forces at the start of the step. ``W`` is a DynWork, ``K`` a (9, 11) scratch array."""
    n = N_Q
    a1, a2, a3, a4 = K[0], K[1], K[2], K[3]
    q2, qd2, q3, qd3, q4 = K[4], K[5], K[6], K[7], K[8]
    qd4 = qn  # qn is written last; use it as scratch for the fourth stage's velocity
    forces = forces0  # untouched by the calls that do not want forces
    st = reduced_dynamics_k(P, q, qd, v, mask, qext, a1, forces0, True, W)
    for i in range(n):
        q2[i] = q[i] + 0.5 * h * qd[i]
        qd2[i] = qd[i] + 0.5 * h * a1[i]
    st = max(st, reduced_dynamics_k(P, q2, qd2, v, mask, qext, a2, forces, False, W))
    for i in range(n):
        q3[i] = q[i] + 0.5 * h * qd2[i]
        qd3[i] = qd[i] + 0.5 * h * a2[i]
    st = max(st, reduced_dynamics_k(P, q3, qd3, v, mask, qext, a3, forces, False, W))
    for i in range(n):
        q4[i] = q[i] + h * qd3[i]
        qd4[i] = qd[i] + h * a3[i]
    st = max(st, reduced_dynamics_k(P, q4, qd4, v, mask, qext, a4, forces, False, W))
    for i in range(n):
        qn[i] = q[i] + h / 6.0 * (qd[i] + 2.0 * qd2[i] + 2.0 * qd3[i] + qd4[i])
        qdn[i] = qd[i] + h / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
    return st


@nb.njit(cache=True, error_model="numpy")
def _foot_y(P, q, leg, SW):
    directions_k(P.dirs, q, SW.d, SW.dp)
    point_k(P.C, FOOT[leg], q, SW.d, SW.p)
    return SW.p[0], SW.p[1]


@nb.njit(cache=True, error_model="numpy")
def _touchdown(P, G, S, R, mask, E, t, leg, SW):
    """Plastic impact of ``leg`` at time ``t``; re-anchor its foothold; start the support phase."""
    q, qd, fh, ps = R.q, R.qd, R.footholds, R.ps
    x, _ = _foot_y(P, q, leg, SW)
    fh[leg, 0] = x
    fh[leg, 1] = 0.0
    mask[leg] = True
    qdp = np.empty(N_Q)
    imp = np.empty((4, 2))
    st = impact_k(P, q, qd, mask, qdp, imp)
    qd[:] = qdp
    _event(E, t, EV_TOUCHDOWN, leg, imp[leg, 1])
    if st != STATUS_OK:
        _event(E, t, EV_SINGULAR, leg, float(st))
    for m in range(4):
        if not mask[m]:
            continue
        if imp[m, 1] < 0.0:
            _event(E, t, EV_PULL_IMPULSE, m, imp[m, 1])
        elif abs(imp[m, 0]) > S.mu * imp[m, 1]:
            _event(E, t, EV_IMPULSE_FRICTION, m, abs(imp[m, 0]) / imp[m, 1] if imp[m, 1] > 0.0 else np.inf)
    start_support_k(G, ps, t, q[0], qd[0], fh)
    R.misc[0] = 0.0  # disarm


@nb.njit(cache=True, error_model="numpy")
def _integrate_sample(P, G, S, R, mask, E, v, qext, t0, forces0, W, SW):
    """Advance the plant over one control sample, with touchdowns located inside it.

    ``forces0`` gets the contact forces at the start of the sample; ``W`` (DynWork) and
    ``SW`` (SimWork) are scratch.
    """
    h = S.dt / S.nsub
    qn, qdn, tmp_f, K = SW.qn, SW.qdn, SW.tmp_f, SW.K
    worst = STATUS_OK
    for s in range(S.nsub):
        t_sub = t0 + s * h
        remaining = h
        for _attempt in range(3):  # at most a touchdown per substep in practice
            st = _rk4_k(P, R.q, R.qd, v, mask, qext, R.footholds, remaining, qn, qdn, tmp_f, W, K)
            if s == 0 and _attempt == 0:
                forces0[:, :] = tmp_f
            worst = max(worst, st)
            leg = int(R.ps[PS_LEG]) if R.ps[PS_KIND] == PHASE_SWING else -1
            hit = False
            if leg >= 0:
                _, y = _foot_y(P, qn, leg, SW)
                if R.misc[0] == 0.0 and (y > G.arm_height or t_sub + remaining - R.ps[PS_T0] > S.T_m):
                    R.misc[0] = 1.0
                hit = y <= 0.0 and (R.misc[0] == 1.0 or y < -1e-4)
            if not hit:
                R.q[:] = qn
                R.qd[:] = qdn
                break
            # bisection on the step fraction for the touchdown
            lo, hi = 0.0, 1.0
            for _ in range(48):
                mid = 0.5 * (lo + hi)
                _rk4_k(P, R.q, R.qd, v, mask, qext, R.footholds, mid * remaining, qn, qdn, tmp_f, W, K)
                _, y = _foot_y(P, qn, leg, SW)
                if y > 0.0:
                    lo = mid
                else:
                    hi = mid
                if (hi - lo) * remaining < 1e-13:
                    break
            _rk4_k(P, R.q, R.qd, v, mask, qext, R.footholds, hi * remaining, qn, qdn, tmp_f, W, K)
            R.q[:] = qn
            R.qd[:] = qdn
            t_td = t_sub + hi * remaining
            _touchdown(P, G, S, R, mask, E, t_td, leg, SW)
            t_sub = t_td
            remaining = (1.0 - hi) * remaining
            if remaining <= 1e-15:
                break
        st = _project_k(P, R.q, R.qd, mask, R.footholds, SW)
        worst = max(worst, st)
    return worst


@nb.njit(cache=True, error_model="numpy")
def run_segment_k(P, A, G, C, F, S, qext, noise, k0, k1_end, R, mask, B, E, W, CW, SW):
    """Samples ``k0 .. k1_end - 1`` of a run; returns a status code (``ST_*``).

    ``B`` holds the time series, ``E`` the events and counters, ``W`` is a
    :class:`~fuzzyquad.model.dynamics.DynWork` for the plant's dynamics, ``CW`` a
    :class:`~fuzzyquad.control.CtrlWork` for the controller.
    """
    # the buffers' arrays, taken out of their tuple once (not at every sample)
    Bt, Bq, Bqd, Bth, Bthd, Bv, Bk1, Bk2, Bf, Bst = (B.t, B.q, B.qd, B.theta_d, B.theta_d_dot, B.v, B.k1,
                                                     B.k2, B.forces, B.stance)
    th_d = np.empty(9)
    thd_d = np.empty(9)
    thdd_d = np.empty(9)
    leg_tmp = np.empty((5, 2))
    thm = np.empty(9)
    thdm = np.empty(9)
    qm = np.empty(N_Q)
    qdm = np.empty(N_Q)
    v = np.empty(8)
    kk1 = np.empty(9)
    kk2 = np.empty(9)
    lam = np.empty((4, 2))
    forces = np.empty((4, 2))
    acc = np.empty(N_Q)
    d = np.empty((9, 2))
    dp = np.empty((9, 2))
    p = np.empty(2)
    for k in range(k0, k1_end):
        t = k * S.dt
        # planned lift-off at the end of a support phase
        if R.ps[PS_KIND] == PHASE_SUPPORT and t - R.ps[PS_T0] >= G.T_sup - 1e-9:
            leg = start_swing_k(G, R.ps, t, R.footholds)
            mask[leg] = False
            R.misc[0] = 0.0
            _event(E, t, EV_LIFTOFF, leg, 0.0)
        # a state that left the envelope ends the run before anything uses it
        finite = True
        for i in range(N_Q):
            if not math.isfinite(R.q[i]) or not math.isfinite(R.qd[i]) or abs(R.qd[i]) > S.max_rate:
                finite = False
        ok = finite and desired_k(G, R.ps, t, R.footholds, th_d, thd_d, thdd_d, leg_tmp)
        if ok:
            for i in range(9):
                thm[i] = R.q[2 + i] + noise[k, i]
                thdm[i] = R.qd[2 + i] + noise[k, 9 + i]
            reconstruct_base_k(A, thm, thdm, mask, R.footholds, qm, qdm, CW)
            cst = control_k(A, C, F, qm, qdm, mask, th_d, thd_d, thdd_d, v, kk1, kk2, lam, CW)
            # a run of samples whose QP had no solution is one event, its value the run's length
            if cst == CTRL_QP_FAILED:
                if R.misc[17] == 0.0:
                    _event(E, t, EV_QP, -1, 1.0)
                    R.misc[17] = float(E.counters[0])
                else:
                    e = int(R.misc[17]) - 1
                    if e < E.val.shape[0]:
                        E.val[e] += 1.0
            else:
                R.misc[17] = 0.0
            if cst == CTRL_SINGULAR:
                v[:] = 0.0
                _event(E, t, EV_SINGULAR, -1, 0.0)
        else:
            # no plan (out of reach) or no valid state: nothing made-up goes into the record
            th_d[:] = np.nan
            thd_d[:] = np.nan
            kk1[:] = np.nan
            kk2[:] = np.nan
            v[:] = 0.0
        # record the sample (its contact forces come from the first stage of the step below)
        row = E.counters[1]
        Bt[row] = t
        Bq[row] = R.q
        Bqd[row] = R.qd
        Bth[row] = th_d
        Bthd[row] = thd_d
        Bv[row] = v
        Bk1[row] = kk1
        Bk2[row] = kk2
        Bst[row] = mask
        Bf[row] = 0.0
        E.counters[1] = row + 1
        if not finite:
            _event(E, t, EV_FAILURE, -1, ST_DIVERGED)
            return ST_DIVERGED
        if not ok:
            _event(E, t, EV_FAILURE, -1, ST_UNREACHABLE)
            return ST_UNREACHABLE
        # checks of the recorded state
        directions_k(P.dirs, R.q, d, dp)
        point_k(P.C, FRONT_HIP, R.q, d, p)
        low = min(R.q[1], p[1])
        for m in range(4):
            point_k(P.C, KNEE[m], R.q, d, p)
            low = min(low, p[1] + S.fall_height)  # a knee on the ground counts as a fall
        if low < S.fall_height:
            forward_dynamics_k(P, R.q, R.qd, v, mask, qext, R.footholds, 0.0, 0.0, acc, Bf[row])
            _event(E, t, EV_FAILURE, -1, ST_FELL)
            return ST_FELL
        err = 0.0
        for i in range(9):
            err = max(err, abs(R.q[2 + i] - th_d[i]))
        if err > S.tracking_bound:
            forward_dynamics_k(P, R.q, R.qd, v, mask, qext, R.footholds, 0.0, 0.0, acc, Bf[row])
            _event(E, t, EV_FAILURE, -1, ST_TRACKING)
            return ST_TRACKING
        stance_now = mask.copy()
        fst = _integrate_sample(P, G, S, R, mask, E, v, qext, t, forces, W, SW)
        Bf[row] = forces
        if fst != STATUS_OK:
            _event(E, t, EV_SINGULAR, -1, float(fst))
        for m in range(4):
            fn = forces[m, 1]
            ft = abs(forces[m, 0])
            if stance_now[m] and fn < 0.0:
                R.misc[13 + m] += S.dt
                if R.misc[13 + m] >= S.slip_time - 1e-12:
                    _event(E, t, EV_FAILURE, m, ST_LIFTED)
                    return ST_LIFTED
                if R.misc[5 + m] == 0.0:
                    _event(E, t, EV_PULL, m, fn)
                    R.misc[5 + m] = float(E.counters[0])  # 1 + index of the event
                else:
                    e = int(R.misc[5 + m]) - 1
                    if e < E.val.shape[0]:
                        E.val[e] = min(E.val[e], fn)
            else:
                R.misc[5 + m] = 0.0
                R.misc[13 + m] = 0.0
            if stance_now[m] and fn > 0.0 and ft > S.mu * fn:
                ratio = ft / fn
                if R.misc[9 + m] == 0.0:
                    _event(E, t, EV_FRICTION, m, ratio)
                    R.misc[9 + m] = float(E.counters[0])
                else:
                    e = int(R.misc[9 + m]) - 1
                    if e < E.val.shape[0]:
                        E.val[e] = max(E.val[e], ratio)
                R.misc[1 + m] += S.dt
                if R.misc[1 + m] >= S.slip_time - 1e-12:
                    _event(E, t, EV_FAILURE, m, ST_SLIPPED)
                    return ST_SLIPPED
            else:
                R.misc[9 + m] = 0.0
                R.misc[1 + m] = 0.0
    return ST_OK


@nb.njit(cache=True, error_model="numpy")
def _points_batch_k(A, Q, feet, com):
    """Feet (n, 4, 2) and whole-robot CoM (n, 2) for the configurations ``Q`` (n, 11)."""
    d = np.empty((9, 2))
    dp = np.empty((9, 2))
    for k in range(Q.shape[0]):
        directions_k(A.dirs, Q[k], d, dp)
        for m in range(4):
            point_k(A.C, FOOT[m], Q[k], d, feet[k, m])
        x = 0.0
        y = 0.0
        for j in range(9):
            x += A.w[j] * d[j, 0]
            y += A.w[j] * d[j, 1]
        com[k, 0] = Q[k, 0] + x / A.mtot
        com[k, 1] = Q[k, 1] + y / A.mtot


# ----------------------------------------------------------------------------- Python driver
@functools.lru_cache(maxsize=16)
def _gait_plan(robot, gait):
    """The checked gait plan of a robot (robots hash by identity, gaits by value)."""
    from .gait import GaitPlan

    return GaitPlan(robot, gait)


def _config(config):
    from .config import Config, load_config

    if isinstance(config, Config):
        return config
    return load_config(config)


def _controller(controller, config):
    from .control import Backstepping, Controller, FuzzyBackstepping

    if isinstance(controller, Controller):
        return controller
    if controller in ("fuzzy", "fuzzy-backstepping"):
        return FuzzyBackstepping(config.robot, config)
    if controller in ("backstepping", "fixed"):
        return Backstepping(config.robot, config)
    from .errors import InputError

    raise InputError(f"controller: expected 'fuzzy', 'backstepping' or a Controller, got {controller!r}")


def _describe(p) -> dict:
    import dataclasses

    return {"type": type(p).__name__, **dataclasses.asdict(p)}


def simulate(config="paper", controller="fuzzy", duration: float = 20.0, perturbations=(), seed: int = 0, *,
             plant=None, scenario: str = "custom", progress: bool = False, raise_on_failure: bool = False,
             max_events: int = 100000):
    """Run the hybrid closed loop and return a :class:`~fuzzyquad.result.SimulationResult`.

    Parameters
    ----------
    config : Config, preset name or TOML path
        Robot (the controller's nominal model), gait, fuzzy bank, control, simulation.
    controller : "fuzzy", "backstepping" or a :class:`~fuzzyquad.control.Controller`
    duration : float
        Simulated time, s.
    perturbations : sequence of MassChange, TorquePulse, SensorNoise
        Applied to the plant or the measurements; times are rounded to the sample grid.
    seed : int
        Seeds the measurement noise; the same seed gives bit-identical results.
    plant : Robot, optional
        The true robot; default the nominal one (``config.robot``).
    scenario : str
        A name stored with the result.
    progress : bool
        Show a tqdm progress bar.
    raise_on_failure : bool
        Raise :class:`~fuzzyquad.errors.SimulationFailed` (carrying the result) instead of
        returning a result whose status is a failure.

    Returns
    -------
    SimulationResult
        Status ``"ok"`` or the failure (``fell``, ``slipped``, ``foot_lifted``,
        ``diverged``, ``tracking_lost``, ``unreachable``); everything up to the failure
        is kept.
    """
    from .errors import InputError, SimulationFailed
    from .result import SimulationResult
    from .scenario import MassChange, SensorNoise, TorquePulse

    from .params import Robot

    cfg = _config(config)
    ctrl = _controller(controller, cfg)
    nominal = ctrl.robot
    if plant is not None and not isinstance(plant, Robot):
        raise InputError(f"plant: expected a Robot (e.g. fq.load_robot(...)) or None, got {plant!r}")
    plant0 = nominal if plant is None else plant
    if isinstance(max_events, bool) or not isinstance(max_events, (int, np.integer)) or max_events < 1:
        raise InputError(f"max_events: expected a positive integer, got {max_events!r}")
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise InputError(f"duration: expected a number of seconds, got {duration!r}") from None
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration: must be a positive number of seconds, got {duration!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
    perturbations = tuple(perturbations)
    for p in perturbations:
        if not isinstance(p, (MassChange, TorquePulse, SensorNoise)):
            raise InputError(f"perturbations: expected MassChange, TorquePulse or SensorNoise, got {p!r}")
    dt = cfg.control.sample_time
    n = int(round(duration / dt))
    plan = _gait_plan(nominal, cfg.gait)
    S = SimArrays(dt=dt, nsub=cfg.simulation.substeps, tracking_bound=cfg.simulation.tracking_bound,
                  fall_height=cfg.simulation.fall_height, slip_time=cfg.simulation.slip_time,
                  max_rate=cfg.simulation.max_rate, mu=plant0.contact.friction,
                  arm_height=plan.arrays.arm_height, T_m=cfg.gait.apex_time)

    # noise, drawn up front from the seed
    noise = np.zeros((n + 1, 18))
    # independent noises add in quadrature
    level = math.sqrt(sum(p.level**2 for p in perturbations if isinstance(p, SensorNoise)))
    sigma = (0.0, 0.0)
    if level > 0:
        cyc = plan.nominal(cfg.gait.cycle_time * 2, dt)
        tail = cyc["t"] >= cfg.gait.cycle_time  # one cycle after the start-up
        # RMS of the motion about its mean, over the nine angles (fuzzyquad.scenario)
        sigma = (level * float(np.sqrt(np.mean(np.var(cyc["theta"][tail], axis=0)))),
                 level * float(np.sqrt(np.mean(np.var(cyc["theta_dot"][tail], axis=0)))))
        z = np.random.default_rng(seed).standard_normal((n + 1, 18))
        noise[:, :9] = sigma[0] * z[:, :9]
        noise[:, 9:] = sigma[1] * z[:, 9:]

    # segment boundaries (sample indices) where the plant or the external torque changes
    def k_of(time):
        return min(max(int(round(time / dt)), 0), n + 1)

    cuts = {0, n + 1}
    for p in perturbations:
        if isinstance(p, MassChange):
            cuts.add(k_of(p.time))
        elif isinstance(p, TorquePulse):
            cuts.update((k_of(p.start), k_of(p.start + p.duration)))
    if progress:  # the bar moves every half second of simulated time (each call costs ~1 ms)
        cuts.update(range(0, n + 1, max(1, int(round(0.5 / dt)))))
    cuts = sorted(c for c in cuts if 0 <= c <= n + 1)

    # initial state
    q0, fh = plan.initial_state()
    R = as_record(RunState(q=q0.copy(), qd=np.zeros(N_Q), footholds=fh.copy(),
                           ps=plan.initial_plan_state(q0, fh), misc=np.zeros(18)), readonly=False)
    mask = np.ones(4, dtype=np.bool_)  # the stance; separate, as numba records hold no bool arrays
    swork = sim_work()
    _project_k(plant0.arrays, R.q, R.qd, mask, R.footholds, swork)
    rows = n + 1
    B = Buffers(t=np.zeros(rows), q=np.zeros((rows, N_Q)), qd=np.zeros((rows, N_Q)),
                theta_d=np.zeros((rows, 9)), theta_d_dot=np.zeros((rows, 9)), v=np.zeros((rows, 8)),
                k1=np.zeros((rows, 9)), k2=np.zeros((rows, 9)), forces=np.zeros((rows, 4, 2)),
                stance=np.zeros((rows, 4), dtype=np.bool_))
    E = as_record(Events(t=np.zeros(max_events), kind=np.zeros(max_events, dtype=np.int64),
                         leg=np.zeros(max_events, dtype=np.int64), val=np.zeros(max_events),
                         counters=np.zeros(2, dtype=np.int64)), readonly=False)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=round(duration, 6), unit="s", desc=f"{ctrl.name} {scenario}", leave=False)
    status = ST_OK
    plants = {}
    work = dyn_work()
    cwork = ctrl_work()
    for a, b in zip(cuts[:-1], cuts[1:]):
        t_a = a * dt
        changes = tuple(p for p in perturbations if isinstance(p, MassChange) and k_of(p.time) <= a)
        if changes not in plants:
            robot = plant0
            for p in changes:
                robot = p.apply(robot)
            plants[changes] = robot
        qext = np.zeros(N_Q)
        for p in perturbations:
            if isinstance(p, TorquePulse) and k_of(p.start) <= a < k_of(p.start + p.duration):
                qext[10] += p.torque
        status = run_segment_k(plants[changes].arrays, nominal.arrays, plan.arrays, ctrl.arrays,
                               ctrl.fuzzy.arrays, S, qext, noise, a, b, R, mask, B, E, work, cwork, swork)
        if bar is not None:
            bar.update(round(min(b, n) * dt - t_a, 6))
        if status != ST_OK:
            break
    if bar is not None:
        bar.close()

    m = int(E.counters[1])
    ne = min(int(E.counters[0]), max_events)
    legs = "ABCD"
    events = tuple(
        {"time": float(E.t[i]), "kind": EVENT_NAMES[E.kind[i]],
         "leg": legs[E.leg[i]] if E.leg[i] >= 0 else None,
         "value": (STATUS_NAMES[int(E.val[i])] if E.kind[i] == EV_FAILURE else float(E.val[i]))}
        for i in range(ne))
    q, qd, v = B.q[:m], B.qd[:m], B.v[:m]
    # motor currents and torques at each sample, on the plant in force then
    A = plant0.arrays
    mo = plant0.motors
    rdot = qd @ A.S.T
    v_applied = np.clip(v, -mo.V_t, mo.V_t) if mo.saturate else v
    currents = (v_applied - np.asarray(mo.K_E) * np.asarray(mo.gear_ratio) * rdot) / np.asarray(mo.R_a)
    torques = np.asarray(mo.gain) * v_applied - np.asarray(mo.damping) * rdot
    feet = np.zeros((m, 4, 2))
    com = np.zeros((m, 2))
    _points_batch_k(plant0.arrays, np.ascontiguousarray(q), feet, com)
    forces = B.forces[:m]
    stance = B.stance[:m]
    fn = np.where(stance, forces[:, :, 1], 0.0)
    total = fn.sum(axis=1)
    zmp = np.where(total > 0, (fn * feet[:, :, 0]).sum(axis=1) / np.where(total > 0, total, 1.0), np.nan)
    fx = np.where(stance, feet[:, :, 0], np.nan)
    with warnings.catch_warnings():  # rows without a finite stance foot stay NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        support = np.column_stack([np.nanmin(fx, axis=1), np.nanmax(fx, axis=1)])
    result = SimulationResult(
        t=B.t[:m], q=q, qd=qd, theta_desired=B.theta_d[:m], theta_desired_dot=B.theta_d_dot[:m],
        voltages=v, currents=currents, torques=torques, k1=B.k1[:m], k2=B.k2[:m], forces=forces,
        stance=stance, zmp=zmp, support=support, feet=feet, events=events, status=STATUS_NAMES[status],
        controller=ctrl.name, scenario=scenario, seed=int(seed), params=cfg.to_dict(),
        perturbations=tuple(_describe(p) for p in perturbations),
        meta={"com": com, "noise_sigma": {"theta_rad": sigma[0], "theta_dot_rad_s": sigma[1]},
              "events_dropped": int(E.counters[0]) - ne, "plant": plant0.to_dict(),
              "sample_time": dt, "requested_duration": duration})
    if raise_on_failure and not result.ok:
        raise SimulationFailed(f"simulation ended with status {result.status!r} at t = {result.t[-1]:.4f} s",
                               result)
    return result


def run_scenario(name: str, controller: str = "fuzzy", duration: float = 20.0, seed: int = 0, *,
                 config="paper", **kwargs):
    """Run one of the paper's named scenarios (:data:`fuzzyquad.scenario.SCENARIOS`)."""
    from .scenario import scenario as lookup

    return simulate(config, controller, duration, lookup(name), seed, scenario=name, **kwargs)
