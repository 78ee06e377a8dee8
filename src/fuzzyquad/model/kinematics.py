"""Forward kinematics: points, foot Jacobians, their ``Jdot qdot`` terms, centre of mass.

The compiled kernels (suffix ``_k``) take the robot's :class:`~.layout.ModelArrays` and
can be called from other jitted code; the plain functions validate their inputs and are
the public API. See :mod:`fuzzyquad.model.layout` for the coordinates.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..errors import InputError
from .layout import (
    COM,
    FIRST_ANGLE_Q,
    FOOT,
    FRONT_HIP,
    KNEE,
    LEGS,
    N_LEGS,
    N_LINKS,
    N_POINTS,
    N_Q,
    REAR_HIP,
)

__all__ = [
    "points",
    "foot_positions",
    "foot_velocities",
    "foot_jacobians",
    "foot_bias",
    "center_of_mass",
    "joint_positions",
    "link_com_positions",
]


# ----------------------------------------------------------------------------- kernels
@njit(error_model="numpy")
def directions_k(A, q, d, dp):
    """Link directions ``d_j(th_j)`` and their derivatives ``d_j'`` into (9, 2) arrays
    (``A``: the ModelArrays, whose ``dirs`` hold each link's direction coefficients)."""
    for j in range(N_LINKS):
        c = np.cos(q[FIRST_ANGLE_Q + j])
        s = np.sin(q[FIRST_ANGLE_Q + j])
        a, b, cc, e = A.dirs[j, 0], A.dirs[j, 1], A.dirs[j, 2], A.dirs[j, 3]
        d[j, 0] = a * c + b * s
        d[j, 1] = cc * c + e * s
        dp[j, 0] = -a * s + b * c
        dp[j, 1] = -cc * s + e * c


#: Largest angle increment :func:`rotated_directions_k` takes by its series; there the
#: series' truncation (the x^11 and x^12 terms) is below 1e-18, far under a rounding.
ROTATION_LIMIT = 0.1


@njit(error_model="numpy")
def rotated_directions_k(d0, dp0, delta, d, dp):
    """Link directions at angles ``th + delta`` from those at ``th`` (``d0``, ``dp0``).

    ``d_j`` is linear in ``(cos th_j, sin th_j)`` and ``d_j'`` is ``d_j`` turned by 90
    degrees, so ``d = cos(delta) d0 + sin(delta) dp0`` and ``dp = cos(delta) dp0 -
    sin(delta) d0``, with the cosine and sine of the small increments by their Taylor
    series: a few products per link instead of a cosine and a sine of the angle (the
    same directions to a rounding or two). Returns False, writing nothing, when an
    increment exceeds :data:`ROTATION_LIMIT` (or is not finite): compute them directly.
    """
    for j in range(N_LINKS):
        if not abs(delta[j]) <= ROTATION_LIMIT:
            return False
    for j in range(N_LINKS):
        x = delta[j]
        x2 = x * x
        sin_x = x * (
            1.0
            - x2
            * (1.0 / 6.0)
            * (1.0 - x2 * (1.0 / 20.0) * (1.0 - x2 * (1.0 / 42.0) * (1.0 - x2 * (1.0 / 72.0))))
        )
        cos_x = 1.0 - x2 * 0.5 * (
            1.0
            - x2
            * (1.0 / 12.0)
            * (1.0 - x2 * (1.0 / 30.0) * (1.0 - x2 * (1.0 / 56.0) * (1.0 - x2 * (1.0 / 90.0))))
        )
        for e in range(2):
            d[j, e] = cos_x * d0[j, e] + sin_x * dp0[j, e]
            dp[j, e] = cos_x * dp0[j, e] - sin_x * d0[j, e]
    return True


@njit(error_model="numpy")
def point_k(A, p, q, d, out):
    """Position of point ``p`` (a row of ``A.C``) into ``out`` (2,)."""
    x = q[0]
    y = q[1]
    for j in range(N_LINKS):
        x += A.C[p, j] * d[j, 0]
        y += A.C[p, j] * d[j, 1]
    out[0] = x
    out[1] = y


@njit(error_model="numpy")
def point_jacobian_k(A, p, dp, J, row):
    """Rows ``row, row+1`` of ``J`` (.., 11) := Jacobian of point ``p``."""
    J[row, 0] = 1.0
    J[row, 1] = 0.0
    J[row + 1, 0] = 0.0
    J[row + 1, 1] = 1.0
    for j in range(N_LINKS):
        J[row, FIRST_ANGLE_Q + j] = A.C[p, j] * dp[j, 0]
        J[row + 1, FIRST_ANGLE_Q + j] = A.C[p, j] * dp[j, 1]


@njit(error_model="numpy")
def point_bias_k(A, p, d, qd, out, row):
    """``Jdot qdot`` of point ``p`` into ``out[row:row+2]``: ``-sum_j C_pj d_j thdot_j^2``."""
    bx = 0.0
    by = 0.0
    for j in range(N_LINKS):
        w2 = qd[FIRST_ANGLE_Q + j] * qd[FIRST_ANGLE_Q + j]
        bx -= A.C[p, j] * d[j, 0] * w2
        by -= A.C[p, j] * d[j, 1] * w2
    out[row] = bx
    out[row + 1] = by


@njit(error_model="numpy")
def point_velocity_k(A, p, dp, qd, out):
    """Velocity of point ``p`` into ``out`` (2,)."""
    vx = qd[0]
    vy = qd[1]
    for j in range(N_LINKS):
        vx += A.C[p, j] * dp[j, 0] * qd[FIRST_ANGLE_Q + j]
        vy += A.C[p, j] * dp[j, 1] * qd[FIRST_ANGLE_Q + j]
    out[0] = vx
    out[1] = vy


@njit(error_model="numpy")
def center_of_mass_k(A, d, out):
    """Offset of the whole-robot CoM (eq 1) from the rear hip, ``sum_j w_j d_j / m``, into ``out``."""
    x = 0.0
    y = 0.0
    for j in range(N_LINKS):
        x += A.w[j] * d[j, 0]
        y += A.w[j] * d[j, 1]
    out[0] = x / A.mtot
    out[1] = y / A.mtot


# ----------------------------------------------------------------------------- API helpers
def as_state(x, name: str = "q") -> np.ndarray:
    """Validate a generalized coordinate or velocity vector: shape (11,), finite."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected {N_Q} numbers, got {x!r}") from None
    if arr.shape != (N_Q,):
        raise InputError(f"{name}: expected shape ({N_Q},) (x_h, y_h, th1..th9), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise InputError(f"{name}[{bad}]: must be finite, got {arr[bad]!r}")
    # a writeable copy: a read-only row (of a SimResult, say) would make numba compile
    # each kernel a second time, for read-only arrays
    return np.array(arr, order="C")


def _dirs(robot, q):
    A = robot.arrays
    d = np.empty((N_LINKS, 2))
    dp = np.empty((N_LINKS, 2))
    directions_k(A, q, d, dp)
    return A, d, dp


def points(robot, q) -> dict[str, np.ndarray]:
    """All named points at configuration ``q``.

    Returns
    -------
    dict
        ``"foot"`` (4, 2), ``"knee"`` (4, 2) in leg order A, B, C, D; ``"rear_hip"``,
        ``"front_hip"`` (2,); ``"com"`` (9, 2), the link CoMs of links 1..9.
    """
    q = as_state(q, "q")
    A, d, _ = _dirs(robot, q)
    P = np.empty((N_POINTS, 2))
    for p in range(N_POINTS):
        point_k(A, p, q, d, P[p])
    return {
        "foot": P[list(FOOT)],
        "knee": P[list(KNEE)],
        "rear_hip": P[REAR_HIP],
        "front_hip": P[FRONT_HIP],
        "com": P[list(COM)],
    }


def foot_positions(robot, q) -> np.ndarray:
    """Foot positions (4, 2), legs A, B, C, D."""
    return points(robot, q)["foot"]


def joint_positions(robot, q) -> dict[str, np.ndarray]:
    """Hips and knees: ``{"rear_hip", "front_hip"}`` (2,) and ``"knee"`` (4, 2)."""
    p = points(robot, q)
    return {k: p[k] for k in ("rear_hip", "front_hip", "knee")}


def link_com_positions(robot, q) -> np.ndarray:
    """Centres of mass of links 1..9, (9, 2) (the paper's Appendix)."""
    return points(robot, q)["com"]


def foot_jacobians(robot, q) -> np.ndarray:
    """Foot Jacobians ``d p_f / d q``, (4, 2, 11)."""
    q = as_state(q, "q")
    A, _, dp = _dirs(robot, q)
    J = np.empty((2 * N_LEGS, N_Q))
    for m in range(N_LEGS):
        point_jacobian_k(A, FOOT[m], dp, J, 2 * m)
    return J.reshape(N_LEGS, 2, N_Q)


def foot_bias(robot, q, qd) -> np.ndarray:
    """The velocity-product term ``Jdot qdot`` of each foot, (4, 2)."""
    q = as_state(q, "q")
    qd = as_state(qd, "qd")
    A, d, _ = _dirs(robot, q)
    out = np.empty(2 * N_LEGS)
    for m in range(N_LEGS):
        point_bias_k(A, FOOT[m], d, qd, out, 2 * m)
    return out.reshape(N_LEGS, 2)


def foot_velocities(robot, q, qd) -> np.ndarray:
    """Foot velocities (4, 2)."""
    return foot_jacobians(robot, q) @ as_state(qd, "qd")


def center_of_mass(robot, q) -> np.ndarray:
    """Whole-robot centre of mass (2,), eq (1)."""
    q = as_state(q, "q")
    A, d, _ = _dirs(robot, q)
    out = np.empty(2)
    center_of_mass_k(A, d, out)
    return out + q[:2]


def leg_index(leg: str) -> int:
    """0..3 for 'A'..'D'."""
    if not isinstance(leg, str) or leg.upper() not in LEGS or len(leg) != 1:
        raise InputError(f"leg: expected one of A, B, C, D, got {leg!r}")
    return LEGS.index(leg.upper())
