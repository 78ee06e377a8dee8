"""Gait planning (Sect. 3, eqs 16-28): foot and hip polynomials, the crawl, desired angles.

The crawl swings the legs in the order A, C, B, D (left back, left front, right back,
right front), with a four-feet support phase of ``T_sup`` before each swing. A swing
foot follows a cubic in x (eqs 16, 19, 21) and a quintic in y (eqs 17-20) from its
foothold to its landing point, with ``y_dot(T_s) = -v_td`` instead of 0 (docs/paper-map.md): a
foot still up at ``T_s`` keeps descending at that speed until it touches, one that
touches early lands at once, and the foothold is re-anchored where it landed. The rear
hip follows a cubic in x in each phase (eqs 22-23, 25-28) at constant height ``H_h``
(eq 24); the body is level (th9_d = 0).

Every plan is relative to the actual footholds, and the clock of a support phase
restarts at each touchdown from the robot's hip state right after the impact, so the
closed loop is autonomous: translation by a whole number of cycles is a symmetry
(docs/paper-map.md). The planner reads the true hip state and the true landing point (an
idealisation: sensor noise enters the feedback law, not the planner).

Hip targets: in the nominal periodic gait the body moves at ``v = S_L / T_cycle`` and,
at every touchdown, the mean of the four feet relative to their hips is ``c_td``; so
each phase ends with the hip at ``mean(foothold - hip offset) - c_td`` (+ ``v T_sup``
for a support phase), with velocity ``v``. With the nominal footholds the cubics reduce
to constant speed. The desired angles come from the hip and foot paths by two-link
inverse kinematics of each leg, with analytic rates and accelerations.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import njit
from .._records import as_record
from ..errors import ConfigError
from ..model.ik import leg_motion_k
from ..model.layout import (
    ANGLE_SIGN,
    BODY_LINK,
    FIRST_ANGLE_Q,
    LEGS,
    N_LEGS,
    N_LINKS,
    SHANK_Q,
    THIGH_Q,
)

__all__ = ["GaitPlan", "PHASE_SUPPORT", "PHASE_SWING"]

PHASE_SUPPORT = 0
PHASE_SWING = 1
# plan-state layout (a float array the compiled loop carries)
PS_KIND, PS_LEG, PS_T0, PS_NEXT, PS_HIP, PS_X0, PS_DUR, PS_XL = 0, 1, 2, 3, 4, 9, 10, 11
PS_SIZE = 12


class GaitArrays(NamedTuple):
    S_L: float
    T_s: float
    T_sup: float
    H_h: float
    v: float  # nominal body speed
    v_desc: float  # descent speed after T_s
    c_td: float  # mean foot offset relative to the hips at touchdown
    quintic: np.ndarray  # (6,) y(t) = sum b_k t^k
    order: np.ndarray  # (4,) leg indices in swing order
    hip_offset: np.ndarray  # (4,) x of each leg's hip relative to the rear hip (level body)
    lt: np.ndarray  # (4,) thigh lengths
    ls: np.ndarray  # (4,) shank lengths
    sign: np.ndarray  # (4,) +1, or -1 for leg A's clockwise angles
    knee_front: bool
    placement_pattern: bool  # land by the foot pattern (True) or one S_L past the last foothold
    arm_height: float  # a swing foot must rise above this before a touchdown counts


# ----------------------------------------------------------------------------- kernels
@njit(error_model="numpy")
def hermite_k(x0, v0, x1, v1, T, out):
    """Cubic with p(0)=x0, p'(0)=v0, p(T)=x1, p'(T)=v1 into out = (c0, c1, c2, c3, T)."""
    out[0] = x0
    out[1] = v0
    out[2] = (3.0 * (x1 - x0) / T - 2.0 * v0 - v1) / T
    out[3] = (2.0 * (x0 - x1) / T + v0 + v1) / (T * T)
    out[4] = T


@njit(error_model="numpy")
def cubic_eval_k(c, tau):
    """(p, p', p'') of a :func:`hermite_k` cubic; beyond its end, continued at its end speed."""
    T = c[4]
    if tau > T:
        pT = c[0] + T * (c[1] + T * (c[2] + T * c[3]))
        vT = c[1] + T * (2.0 * c[2] + 3.0 * T * c[3])
        return pT + vT * (tau - T), vT, 0.0
    p = c[0] + tau * (c[1] + tau * (c[2] + tau * c[3]))
    v = c[1] + tau * (2.0 * c[2] + 3.0 * tau * c[3])
    a = 2.0 * c[2] + 6.0 * tau * c[3]
    return p, v, a


@njit(error_model="numpy")
def swing_foot_k(G, x0, x_land, tau):
    """Swing foot (x, y) position, velocity, acceleration at time ``tau`` after lift-off,
    from the foothold ``x0`` to the landing point ``x_land`` (eqs 16-21)."""
    if tau <= G.T_s:
        s = tau / G.T_s
        step = x_land - x0
        x = x0 + step * s * s * (3.0 - 2.0 * s)
        xd = step * 6.0 * s * (1.0 - s) / G.T_s
        xdd = step * (6.0 - 12.0 * s) / (G.T_s * G.T_s)
        b = G.quintic
        y = b[0] + tau * (b[1] + tau * (b[2] + tau * (b[3] + tau * (b[4] + tau * b[5]))))
        yd = b[1] + tau * (2 * b[2] + tau * (3 * b[3] + tau * (4 * b[4] + tau * 5 * b[5])))
        ydd = 2 * b[2] + tau * (6 * b[3] + tau * (12 * b[4] + tau * 20 * b[5]))
        return x, y, xd, yd, xdd, ydd
    return x_land, -G.v_desc * (tau - G.T_s), 0.0, -G.v_desc, 0.0, 0.0


@njit(error_model="numpy")
def mean_offset_k(G, footholds):
    s = 0.0
    for m in range(N_LEGS):
        s += footholds[m, 0] - G.hip_offset[m]
    return 0.25 * s


@njit(error_model="numpy")
def start_support_k(G, ps, t, x_h, v_h, footholds):
    """Begin a support phase at ``t`` (a touchdown, or the start) from the hip state (x_h, v_h)."""
    target = mean_offset_k(G, footholds) - G.c_td + G.v * G.T_sup
    ps[PS_KIND] = PHASE_SUPPORT
    ps[PS_LEG] = -1
    ps[PS_T0] = t
    ps[PS_DUR] = G.T_sup
    hermite_k(x_h, v_h, target, G.v, G.T_sup, ps[PS_HIP : PS_HIP + 5])


@njit(error_model="numpy")
def start_swing_k(G, ps, t, footholds):
    """Lift-off of the next leg in the order at ``t``; the hip plan continues smoothly."""
    x, v, _ = cubic_eval_k(ps[PS_HIP : PS_HIP + 5], t - ps[PS_T0])
    nxt = int(ps[PS_NEXT])
    leg = G.order[nxt]
    ps[PS_NEXT] = (nxt + 1) % N_LEGS
    # target: the mean offset with this foot at its planned landing spot
    target = mean_offset_k(G, footholds) + 0.25 * G.S_L - G.c_td
    ps[PS_KIND] = PHASE_SWING
    ps[PS_LEG] = leg
    ps[PS_T0] = t
    ps[PS_DUR] = G.T_s
    ps[PS_X0] = footholds[leg, 0]
    if G.placement_pattern:
        # where the nominal pattern puts this foot relative to the mean of the footholds:
        # the rearmost of four feet S_L/4 apart (at -3/8 S_L) moves to the front (+5/8 S_L)
        ps[PS_XL] = mean_offset_k(G, footholds) + G.hip_offset[leg] + 0.625 * G.S_L
    else:
        ps[PS_XL] = footholds[leg, 0] + G.S_L
    hermite_k(x, v, target, G.v, G.T_s, ps[PS_HIP : PS_HIP + 5])
    return leg


@njit(error_model="numpy")
def desired_k(G, ps, t, footholds, th, thd, thdd, tmp):
    """Desired angles, rates, accelerations (9,) at time ``t``; False if a leg is out of reach.

    ``tmp`` is a (3, 2) scratch array.
    """
    tau = t - ps[PS_T0]
    xh, vh, ah = cubic_eval_k(ps[PS_HIP : PS_HIP + 5], tau)
    swing = int(ps[PS_LEG]) if ps[PS_KIND] == PHASE_SWING else -1
    ang, rate, acc = tmp[0], tmp[1], tmp[2]
    for m in range(N_LEGS):
        hx = xh + G.hip_offset[m]
        if m == swing:
            fx, fy, fxd, fyd, fxdd, fydd = swing_foot_k(G, ps[PS_X0], ps[PS_XL], tau)
        else:
            fx, fy, fxd, fyd, fxdd, fydd = footholds[m, 0], footholds[m, 1], 0.0, 0.0, 0.0, 0.0
        if not leg_motion_k(
            G.lt[m],
            G.ls[m],
            G.sign[m],
            fx - hx,
            fy - G.H_h,
            fxd - vh,
            fyd,
            fxdd - ah,
            fydd,
            G.knee_front,
            ang,
            rate,
            acc,
        ):
            return False
        i, j = THIGH_Q[m] - FIRST_ANGLE_Q, SHANK_Q[m] - FIRST_ANGLE_Q
        th[i], th[j] = ang[0], ang[1]
        thd[i], thd[j] = rate[0], rate[1]
        thdd[i], thdd[j] = acc[0], acc[1]
    th[BODY_LINK] = 0.0
    thd[BODY_LINK] = 0.0
    thdd[BODY_LINK] = 0.0
    return True


@njit(error_model="numpy")
def hip_reference_k(ps, t):
    """Planned rear-hip x (position, velocity, acceleration) at ``t``."""
    return cubic_eval_k(ps[PS_HIP : PS_HIP + 5], t - ps[PS_T0])


@njit(error_model="numpy")
def nominal_run_k(G, ps, footholds, times, th, thd, thdd, stance, hip):
    """Open-loop plan over ``times`` with every touchdown exactly on time at its planned spot.

    Fills the desired angles (n, 9) and the planned stance (n, 4); returns the number of
    samples filled before a leg went out of reach.
    """
    n = times.shape[0]
    tmp = np.empty((3, 2))
    for k in range(n):
        t = times[k]
        # phase transitions at planned times, at most two per sample
        for _ in range(2):
            tau = t - ps[PS_T0]
            if ps[PS_KIND] == PHASE_SUPPORT and tau >= G.T_sup - 1e-12:
                start_swing_k(G, ps, ps[PS_T0] + G.T_sup, footholds)
            elif ps[PS_KIND] == PHASE_SWING and tau >= G.T_s - 1e-12:
                leg = int(ps[PS_LEG])
                t_td = ps[PS_T0] + G.T_s
                footholds[leg, 0] = ps[PS_XL]
                x, v, _ = cubic_eval_k(ps[PS_HIP : PS_HIP + 5], G.T_s)
                start_support_k(G, ps, t_td, x, v, footholds)
        if not desired_k(G, ps, t, footholds, th[k], thd[k], thdd[k], tmp):
            return k
        swing = int(ps[PS_LEG]) if ps[PS_KIND] == PHASE_SWING else -1
        for m in range(N_LEGS):
            stance[k, m] = m != swing
        hip[k] = hip_reference_k(ps, t)[0]
    return n


# ----------------------------------------------------------------------------- Python side
class GaitPlan:
    """A gait for a given robot: polynomials, the initial pose and the nominal reference.

    Parameters
    ----------
    robot : Robot
    gait : Gait

    Raises
    ------
    ConfigError
        When the nominal plan takes a foot out of reach (with a 2% margin) or a swing
        foot below the ground before its touchdown.
    """

    def __init__(self, robot, gait):
        self.robot = robot
        self.gait = gait
        g = gait
        L = robot.links.length
        v = g.speed
        a = g.stance_center + 0.5 * (g.step_length - v * g.swing_time)
        self.touchdown_offset = a  # foot relative to its hip just after landing
        c_td = a - 3.0 * g.step_length / 8.0
        Ts, Tm = g.swing_time, g.apex_time
        rows = []
        for t, der in ((0.0, 0), (0.0, 1), (Ts, 0), (Ts, 1), (Tm, 0), (Tm, 1)):
            rows.append([_dpow(t, k, der) for k in range(6)])
        rhs = [0.0, 0.0, 0.0, -g.touchdown_speed, g.apex_height, 0.0]
        quintic = np.linalg.solve(np.array(rows), np.array(rhs))
        order = np.array([LEGS.index(c) for c in g.order], dtype=np.int64)
        self.arrays = as_record(
            GaitArrays(
                S_L=g.step_length,
                T_s=Ts,
                T_sup=g.support_time,
                H_h=g.hip_height,
                v=v,
                v_desc=g.touchdown_speed if g.touchdown_speed > 0 else g.late_descent_speed,
                c_td=c_td,
                quintic=quintic,
                order=order,
                hip_offset=np.array([0.0, 0.0, L[BODY_LINK], L[BODY_LINK]]),
                lt=np.array([L[i - 2] for i in THIGH_Q]),
                ls=np.array([L[i - 2] for i in SHANK_Q]),
                sign=np.array([ANGLE_SIGN[i - 2] for i in THIGH_Q]),
                knee_front=g.knee == "front",
                placement_pattern=g.foot_placement == "pattern",
                arm_height=min(1e-3, 0.1 * g.apex_height),
            ),
            readonly=True,
        )
        self._check()

    # --- the paper's polynomials, for inspection and tests
    def swing_foot(self, x0: float, tau, x_land: float | None = None):
        """Swing foot (x, y, xd, yd, xdd, ydd) at times ``tau`` after lift-off from ``x0``
        to ``x_land`` (default ``x0 + S_L``, the nominal step)."""
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        x_land = float(x0) + self.gait.step_length if x_land is None else float(x_land)
        return np.array([swing_foot_k(self.arrays, float(x0), x_land, float(t)) for t in tau]).T

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The start: standing at rest, feet where the nominal gait has them at D's touchdown,
        CoM at ``start_com_x``.

        Returns
        -------
        q0 : (11,)
        footholds : (4, 2)
        """
        from ..model import center_of_mass, foot_positions, standing_pose

        G = self.arrays
        rel = np.zeros(N_LEGS)
        for k, m in enumerate(G.order):  # last in the order has just landed
            rel[m] = self.touchdown_offset - (3 - k) * 0.25 * G.S_L
        q = standing_pose(self.robot, G.H_h, foot_offsets=rel, knee=self.gait.knee)
        q[0] += self.gait.start_com_x - center_of_mass(self.robot, q)[0]
        feet = foot_positions(self.robot, q)
        feet[:, 1] = 0.0
        return q, feet

    def initial_plan_state(self, q0, footholds) -> np.ndarray:
        """The plan state at t = 0: a support phase from rest before the first swing."""
        ps = np.zeros(PS_SIZE)
        start_support_k(self.arrays, ps, 0.0, float(q0[0]), 0.0, np.asarray(footholds, dtype=float))
        return ps

    def nominal(self, duration: float, dt: float = 1e-3):
        """The open-loop reference with every touchdown on time at its planned spot.

        Returns
        -------
        dict with ``t`` (n,), ``theta`` / ``theta_dot`` / ``theta_ddot`` (n, 9),
        ``stance`` (n, 4) and ``hip_x`` (n,).
        """
        q0, fh = self.initial_state()
        ps = self.initial_plan_state(q0, fh)
        t = np.arange(int(round(duration / dt)) + 1) * dt
        th, thd, thdd = (np.zeros((t.size, N_LINKS)) for _ in range(3))
        stance = np.zeros((t.size, N_LEGS), dtype=np.bool_)
        hip = np.zeros(t.size)
        n = nominal_run_k(self.arrays, ps, fh.copy(), t, th, thd, thdd, stance, hip)
        if n < t.size:
            raise ConfigError(
                f"gait: the nominal plan takes a foot out of reach at t = {t[n]:.3f} s"
            )
        return {
            "t": t,
            "theta": th,
            "theta_dot": thd,
            "theta_ddot": thdd,
            "stance": stance,
            "hip_x": hip,
        }

    def _check(self) -> None:
        g = self.gait
        tau = np.linspace(0.0, g.swing_time, 401)[1:-1]
        y = self.swing_foot(0.0, tau)[1]
        if np.any(y <= 0.0):
            raise ConfigError(
                f"gait: the swing foot path dips below the ground at t = {tau[np.argmax(y <= 0)]:.3f} s "
                "(apex_time, apex_height and touchdown_speed are inconsistent)"
            )
        G = self.arrays
        reach = (G.lt + G.ls).min()
        rel = self.touchdown_offset
        lift = rel - g.step_length + G.v * g.swing_time
        worst = np.hypot(max(abs(rel), abs(lift)), g.hip_height)
        if worst > 0.98 * reach:
            raise ConfigError(
                f"gait: hip_height {g.hip_height:g} m with step_length {g.step_length:g} m needs a "
                f"hip-foot distance of {worst:.4g} m, beyond 98% of the leg length {reach:g} m"
            )
        self.nominal(self.gait.cycle_time * 1.25, 2e-3)


def _dpow(t: float, k: int, der: int) -> float:
    """d^der/dt^der of t^k."""
    if der == 0:
        return t**k
    return k * t ** (k - 1) if k >= 1 else 0.0
