"""Topology of the planar quadruped and its packing into arrays for the compiled kernels.

Coordinates (docs/design.md): ``q = (x_h, y_h, th1, ..., th9)``, ``(x_h, y_h)`` the rear hip,
``th_i`` the paper's absolute link angles. Every point of interest ``p`` (a foot, a knee,
the front hip, a link's centre of mass) is affine in the unit directions of the links::

    p(q) = (x_h, y_h) + sum_j C[p, j] * d_j(th_j)

with ``d_j`` the direction of link ``j`` pointing away from the body, in the paper's sign
conventions:

* leg A (links 2 = thigh, 1 = shank): ``d(th) = (-sin th, -cos th)``, because the paper
  writes this leg from the foot up: knee = foot + l1 (sin th1, cos th1);
* legs B, C, D (thigh 3, 6, 7; shank 4, 5, 8): ``d(th) = (sin th, -cos th)``;
* body (link 9): ``d(th) = (cos th, sin th)``, rear hip to front hip.

Since ``d_j'' = -d_j`` for every link, the mass matrix and the velocity-product terms
reduce to the constant matrix ``W[i, j] = sum_k m_k C[k, i] C[k, j]`` and the vector
``w[j] = sum_k m_k C[k, j]`` (see :mod:`fuzzyquad.model.dynamics`).

The eight motors act on relative joint angles ``r = S q``, counter-clockwise child minus
parent, zero in the standing pose (all angles zero: four straight vertical legs, level
body). The physical counter-clockwise angle of a link is ``-th`` on leg A, ``th`` on the
others (measured from straight down) and ``th9`` for the body.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._records import as_record
from ..params import N_LINKS, N_MOTORS

__all__ = [
    "LEGS",
    "N_LEGS",
    "N_LINKS",
    "N_MOTORS",
    "N_Q",
    "FIRST_ANGLE_Q",
    "BODY_LINK",
    "BODY_Q",
    "N_POINTS",
    "FOOT",
    "KNEE",
    "FRONT_HIP",
    "REAR_HIP",
    "COM",
    "MOTOR_NAMES",
    "ModelArrays",
    "same_model",
    "pack",
    "selection_matrix",
    "stance_mask",
    "stance_string",
]

LEGS = "ABCD"
#: Legs, each with a thigh and a shank link and a hip and a knee motor.
N_LEGS = len(LEGS)
#: Index in ``q`` of the first link angle: ``q = (x_h, y_h, th1, ..., th9)``, so link ``j``
#: (0-based) has its angle at ``q[FIRST_ANGLE_Q + j]`` and ``q[FIRST_ANGLE_Q:]`` are the
#: nine angles (the controller's ``theta``).
FIRST_ANGLE_Q = 2
#: Coordinates of ``q``: the rear hip's position, then the angle of every link.
N_Q = FIRST_ANGLE_Q + N_LINKS
#: The body's link index (link 9 of the paper, 0-based), after the eight leg links.
BODY_LINK = N_LINKS - 1
#: Index in ``q`` of the body's angle (``th9``, the pitch).
BODY_Q = FIRST_ANGLE_Q + BODY_LINK
#: (thigh link index, shank link index, hip at front?) per leg, 0-based link indices.
LEG_LINKS = {"A": (1, 0, False), "B": (2, 3, False), "C": (5, 4, True), "D": (6, 7, True)}
#: q indices of each leg's thigh and shank angles, legs A, B, C, D.
THIGH_Q = tuple(FIRST_ANGLE_Q + LEG_LINKS[leg][0] for leg in LEGS)
SHANK_Q = tuple(FIRST_ANGLE_Q + LEG_LINKS[leg][1] for leg in LEGS)


#: For each link, the links it is coupled with in ``W`` (itself included), ascending,
#: padded with -1: the links of its leg, and the body for a front leg; the body with
#: itself and the front legs' links. ``W[i, j]`` is exactly zero for every other pair
#: (no link's centre of mass depends on both), so sums over these links equal the sums
#: over all nine bit for bit.
def _link_coupling() -> tuple[np.ndarray, np.ndarray]:
    body = BODY_LINK
    partners = {j: {j} for j in range(N_LINKS)}
    for thigh, shank, front in LEG_LINKS.values():
        for link in (thigh, shank):
            partners[link].update((thigh, shank))
            if front:
                partners[link].add(body)
                partners[body].add(link)
    count = np.array([len(partners[j]) for j in range(N_LINKS)], dtype=np.int64)
    table = np.full((N_LINKS, int(count.max())), -1, dtype=np.int64)
    for j in range(N_LINKS):
        table[j, : count[j]] = sorted(partners[j])
    return table, count


LINK_COUPLING, LINK_COUPLING_COUNT = _link_coupling()
LINK_COUPLING.setflags(write=False)
LINK_COUPLING_COUNT.setflags(write=False)
#: Direction coefficients (a, b, c, e) of d(th) = (a cos th + b sin th, c cos th + e sin th).
_DIR_A = (0.0, -1.0, -1.0, 0.0)
_DIR_LEG = (0.0, 1.0, -1.0, 0.0)
_DIR_BODY = (1.0, 0.0, 0.0, 1.0)
#: +1 where the paper's angle is counter-clockwise, -1 where it is clockwise (leg A).
ANGLE_SIGN = np.array([-1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])

# Point indices in ModelArrays.C
FOOT = (0, 1, 2, 3)
KNEE = (4, 5, 6, 7)
FRONT_HIP = 8
REAR_HIP = 9
COM = tuple(range(10, 10 + N_LINKS))  # CoM of link 1..9
N_POINTS = 10 + N_LINKS

MOTOR_NAMES = ("hip_A", "knee_A", "hip_B", "knee_B", "hip_C", "knee_C", "hip_D", "knee_D")


class ModelArrays(NamedTuple):
    """Numbers the compiled kernels need, derived once from a :class:`~fuzzyquad.params.Robot`."""

    g: float
    mtot: float
    mass: np.ndarray  # (9,)
    inertia: np.ndarray  # (9,)
    length: np.ndarray  # (9,)
    dirs: np.ndarray  # (9, 4) direction coefficients
    C: np.ndarray  # (N_POINTS, 9) point coefficients
    W: np.ndarray  # (9, 9) sum_k m_k C_ki C_kj over the link CoMs
    w: np.ndarray  # (9,)   sum_k m_k C_kj
    S: np.ndarray  # (8, 11) relative joint angles r = S q
    armature: np.ndarray  # (11, 11) S^T diag(N^2 J_m) S
    gain: np.ndarray  # (8,) N K_T / R_a, joint torque per volt
    gain_q: np.ndarray  # (11, 8) S^T diag(gain): generalized force per volt
    v_max: float  # V_t
    saturate: bool
    S_col: np.ndarray  # (8, 2) the two q indices each motor acts on (S has two entries a row)
    S_val: np.ndarray  # (8, 2) their coefficients
    damp_m: np.ndarray  # (8,) N^2 (B_m + K_T K_E / R_a) per motor
    back_emf: np.ndarray  # (8,) K_E N: volts per rad/s of the joint
    resistance: np.ndarray  # (8,) R_a


def selection_matrix() -> np.ndarray:
    """The constant map ``S`` (8 x 11) from q to the motors' relative joint angles.

    Rows in :data:`MOTOR_NAMES` order. ``r = S q`` is the counter-clockwise angle of the
    child link relative to its parent, zero when standing straight.
    """
    S = np.zeros((N_MOTORS, N_Q))
    for m, leg in enumerate(LEGS):
        thigh, shank, _ = LEG_LINKS[leg]
        # hip: thigh relative to body; knee: shank relative to thigh
        S[2 * m, FIRST_ANGLE_Q + thigh] = ANGLE_SIGN[thigh]
        S[2 * m, BODY_Q] = -1.0
        S[2 * m + 1, FIRST_ANGLE_Q + shank] = ANGLE_SIGN[shank]
        S[2 * m + 1, FIRST_ANGLE_Q + thigh] = -ANGLE_SIGN[thigh]
    return S


def _point_coefficients(length: np.ndarray, com: np.ndarray) -> np.ndarray:
    C = np.zeros((N_POINTS, N_LINKS))
    C[FRONT_HIP, BODY_LINK] = length[BODY_LINK]
    C[COM[BODY_LINK], BODY_LINK] = com[BODY_LINK] * length[BODY_LINK]
    for m, leg in enumerate(LEGS):
        thigh, shank, front = LEG_LINKS[leg]
        hip = C[FRONT_HIP] if front else C[REAR_HIP]
        C[KNEE[m]] = hip
        C[KNEE[m], thigh] = length[thigh]
        C[FOOT[m]] = C[KNEE[m]]
        C[FOOT[m], shank] = length[shank]
        C[COM[thigh]] = hip
        C[COM[thigh], thigh] = com[thigh] * length[thigh]
        C[COM[shank]] = C[KNEE[m]]
        C[COM[shank], shank] = com[shank] * length[shank]
    return C


def pack(robot) -> np.record:
    """Derive the :class:`ModelArrays` of a robot (cached as ``robot.arrays``)."""
    links, motors = robot.links, robot.motors
    mass = np.array(links.mass)
    length = np.array(links.length)
    C = _point_coefficients(length, np.array(links.com))
    Ccom = C[list(COM)]
    W = Ccom.T @ (mass[:, None] * Ccom)
    w = mass @ Ccom
    dirs = np.array([_DIR_A, _DIR_A] + [_DIR_LEG] * 6 + [_DIR_BODY])
    S = selection_matrix()
    armature = S.T @ np.diag(motors.armature) @ S
    gain = np.array(motors.gain)
    S_col = np.array([np.flatnonzero(row) for row in S], dtype=np.int64)
    S_val = np.array([row[np.flatnonzero(row)] for row in S])
    arrays = ModelArrays(
        g=float(robot.gravity),
        mtot=float(mass.sum()),
        mass=mass,
        inertia=np.array(links.inertia),
        length=length,
        dirs=dirs,
        C=C,
        W=W,
        w=w,
        S=S,
        armature=armature,
        gain=gain,
        gain_q=S.T * gain[None, :],
        v_max=float(motors.V_t),
        saturate=bool(motors.saturate),
        S_col=S_col,
        S_val=S_val,
        damp_m=np.array(motors.damping),
        back_emf=np.array(motors.K_E) * np.array(motors.gear_ratio),
        resistance=np.array(motors.R_a),
    )
    return as_record(arrays, readonly=True)


def same_model(a, b) -> bool:
    """Whether two :class:`ModelArrays` records hold the same numbers, field by field (bit
    for bit): then every kernel gives the same results on either."""
    return a is b or (
        a.dtype == b.dtype and all(np.array_equal(a[name], b[name]) for name in a.dtype.names)
    )


def stance_mask(stance) -> np.ndarray:
    """Parse a stance given as leg letters (``"ABCD"``, ``"BCD"``, ``""``) or 4 booleans."""
    from ..errors import InputError

    if isinstance(stance, str):
        s = stance.upper()
        bad = sorted(set(s) - set(LEGS))
        if bad:
            raise InputError(f"stance: unknown leg {bad[0]!r} in {stance!r}; legs are A, B, C, D")
        if len(set(s)) != len(s):
            raise InputError(f"stance: leg repeated in {stance!r}")
        return np.array([leg in s for leg in LEGS])
    mask = np.asarray(stance)
    if mask.shape != (N_LEGS,) or mask.dtype != bool:
        raise InputError(
            f"stance: expected leg letters such as 'ABCD' or 4 booleans, got {stance!r}"
        )
    return mask.copy()


def stance_string(mask) -> str:
    """Leg letters of a boolean stance mask."""
    return "".join(leg for leg, on in zip(LEGS, mask) if on)
