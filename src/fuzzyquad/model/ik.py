"""Two-link inverse kinematics of one leg, with analytic rates and accelerations.

Knee-bend convention: by default every knee lies *in front of* (at larger x than) the
line from its hip to its foot (``knee="front"``), as in a walking prototype that kept the
hip-foot distance below 0.95 of the leg length; ``knee="back"`` gives the mirror pose.

A leg's angles are the paper's absolute angles ``(thigh, shank)``: ``(th2, th1)`` for A,
``(th3, th4)`` for B, ``(th6, th5)`` for C, ``(th7, th8)`` for D.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..errors import InputError, ReachError
from .kinematics import leg_index
from .layout import ANGLE_SIGN, FIRST_ANGLE_Q, LEG_LINKS, LEGS

__all__ = ["leg_ik", "leg_fk", "leg_angle_indices"]


@njit(error_model="numpy")
def _leg_geometry_k(lt, ls, rx, ry, knee_front):
    """``(reachable, thigh, shank, st, ct, ss, cs)``: a leg's angles (in the unsigned
    convention, ccw from straight down) and their sines and cosines, for the foot at
    ``(rx, ry)`` from the hip.

    The sines and cosines come from the geometry (the thigh's direction is the hip-foot
    direction turned by the knee's angle ``gamma``, whose cosine is the law of cosines';
    the shank's is the knee-foot direction), not from trigonometric functions of the
    angles: what the rates and accelerations need costs square roots, not six more sines
    and cosines a leg.
    """
    dist2 = rx * rx + ry * ry
    dist = math.sqrt(dist2)
    if not (abs(lt - ls) < dist < lt + ls):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    beta = math.atan2(rx, -ry)  # direction of hip->foot, from straight down, ccw positive
    cg = min(1.0, max(-1.0, (lt * lt + dist2 - ls * ls) / (2.0 * lt * dist)))
    sg = math.sqrt((1.0 - cg) * (1.0 + cg))
    gamma = math.acos(cg)
    if not knee_front:  # the mirror pose: the thigh turned the other way
        sg = -sg
        gamma = -gamma
    thigh = beta + gamma
    # the thigh's direction (sin, -cos) is the unit hip->foot vector turned by +-gamma
    ux = rx / dist
    uy = ry / dist
    st = ux * cg - uy * sg
    ct = -(ux * sg + uy * cg)
    kx = rx - lt * st  # knee -> foot
    ky = ry + lt * ct
    shank = math.atan2(kx, -ky)
    return True, thigh, shank, st, ct, kx / ls, -ky / ls


@njit(error_model="numpy")
def _leg_rates_k(lt, ls, sign, st, ct, ss, cs, rdx, rdy, rddx, rddy):
    """``(thd0, thd1, thdd0, thdd1)`` from the relative foot velocity and acceleration,
    the leg's unsigned angles given by their sines and cosines (Cramer's rule on the
    2 x 2 leg Jacobian)."""
    # the leg Jacobian d(foot - hip)/d(thigh, shank), as scalars
    j00 = sign * lt * ct
    j10 = sign * lt * st
    j01 = sign * ls * cs
    j11 = sign * ls * ss
    det = j00 * j11 - j01 * j10
    thd0 = (rdx * j11 - rdy * j01) / det
    thd1 = (j00 * rdy - j10 * rdx) / det
    # Jldot thd: the columns rotate, d/dt (cos a, sin a) = a_dot (-sin a, cos a)
    ad = sign * thd0
    bd = sign * thd1
    cx = -sign * (lt * st * ad * thd0 + ls * ss * bd * thd1)
    cy = sign * (lt * ct * ad * thd0 + ls * cs * bd * thd1)
    ex = rddx - cx
    ey = rddy - cy
    return thd0, thd1, (ex * j11 - ey * j01) / det, (j00 * ey - j10 * ex) / det


@njit(error_model="numpy")
def leg_ik_k(lt, ls, sign, rx, ry, knee_front, out):
    """Angles (thigh, shank) from the foot position relative to the hip.

    ``sign`` is +1 for legs B, C, D and -1 for leg A (clockwise angles). Returns
    False when the target is out of reach (``out`` untouched).
    """
    ok, thigh, shank, _, _, _, _ = _leg_geometry_k(lt, ls, rx, ry, knee_front)
    if not ok:
        return False
    out[0] = sign * thigh
    out[1] = sign * shank
    return True


@njit(error_model="numpy")
def leg_rates_k(lt, ls, sign, th, rd, rdd, thd, thdd):
    """Joint rates and accelerations from the relative foot velocity and acceleration.

    Solves ``Jl thd = rd`` and ``Jl thdd = rdd - Jldot thd`` by Cramer's rule; the leg is
    assumed non-singular (the caller checked reach).
    """
    a = sign * th[0]
    b = sign * th[1]
    thd[0], thd[1], thdd[0], thdd[1] = _leg_rates_k(
        lt,
        ls,
        sign,
        math.sin(a),
        math.cos(a),
        math.sin(b),
        math.cos(b),
        rd[0],
        rd[1],
        rdd[0],
        rdd[1],
    )


@njit(error_model="numpy")
def leg_motion_k(lt, ls, sign, rx, ry, rdx, rdy, rddx, rddy, knee_front, ang, rate, acc):
    """:func:`leg_ik_k` and :func:`leg_rates_k` in one: angles, rates and accelerations
    from the foot's position, velocity and acceleration relative to the hip, the rates'
    sines and cosines from the geometry (the gait planner's call, at every sample, for
    every leg). False when out of reach (nothing written)."""
    ok, thigh, shank, st, ct, ss, cs = _leg_geometry_k(lt, ls, rx, ry, knee_front)
    if not ok:
        return False
    ang[0] = sign * thigh
    ang[1] = sign * shank
    rate[0], rate[1], acc[0], acc[1] = _leg_rates_k(
        lt, ls, sign, st, ct, ss, cs, rdx, rdy, rddx, rddy
    )
    return True


def leg_angle_indices(leg: str) -> tuple[int, int]:
    """Indices into ``q`` of the (thigh, shank) angles of a leg."""
    thigh, shank, _ = LEG_LINKS[LEGS[leg_index(leg)]]
    return FIRST_ANGLE_Q + thigh, FIRST_ANGLE_Q + shank


def _leg_numbers(robot, leg: str):
    thigh, shank, _ = LEG_LINKS[LEGS[leg_index(leg)]]
    length = robot.links.length
    return length[thigh], length[shank], float(ANGLE_SIGN[thigh])


def _point(p, name):
    arr = np.asarray(p, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected a finite (x, y) pair, got {p!r}")
    return arr


def leg_ik(
    robot,
    leg: str,
    hip,
    foot,
    *,
    knee: str = "front",
    hip_velocity=None,
    foot_velocity=None,
    hip_acceleration=None,
    foot_acceleration=None,
):
    """Inverse kinematics of one leg.

    Parameters
    ----------
    robot : Robot
    leg : {"A", "B", "C", "D"}
    hip, foot : (2,) positions of the leg's hip and foot in the world.
    knee : {"front", "back"}
        Which side of the hip-foot line the knee takes.
    hip_velocity, foot_velocity, hip_acceleration, foot_acceleration : (2,), optional
        Give both velocities for the joint rates, and also both accelerations for the
        joint accelerations (exact, by differentiating the constraint, not by
        finite differences).

    Returns
    -------
    angles : ndarray (2,)
        (thigh, shank) in the paper's absolute convention.
    rates, accelerations : ndarray (2,), when requested.

    Raises
    ------
    ReachError
        When the hip-foot distance is not strictly between ``|l_thigh - l_shank|`` and
        ``l_thigh + l_shank`` (fully stretched or folded legs have no unique,
        differentiable solution).
    """
    if knee not in ("front", "back"):
        raise InputError(f"knee: expected 'front' or 'back', got {knee!r}")
    lt, ls, sign = _leg_numbers(robot, leg)
    r = _point(foot, "foot") - _point(hip, "hip")
    out = np.empty(2)
    if not leg_ik_k(lt, ls, sign, r[0], r[1], knee == "front", out):
        dist, low, high = float(np.hypot(*r)), abs(lt - ls), lt + ls
        digits = next(k for k in range(6, 18) if f"{low:.{k}g}" != f"{high:.{k}g}" or k == 17)
        raise ReachError(  # as many digits as tell the two ends apart (a thigh far longer than the shank)
            f"leg {leg.upper()}: foot at distance {dist:.{digits}g} m from the hip is out of reach; "
            f"the leg reaches strictly between {low:.{digits}g} m and {high:.{digits}g} m"
        )
    if hip_velocity is None and foot_velocity is None:
        return out
    if hip_velocity is None or foot_velocity is None:
        raise InputError("leg_ik: give both hip_velocity and foot_velocity, or neither")
    rd = _point(foot_velocity, "foot_velocity") - _point(hip_velocity, "hip_velocity")
    want_acc = hip_acceleration is not None or foot_acceleration is not None
    if want_acc and (hip_acceleration is None or foot_acceleration is None):
        raise InputError("leg_ik: give both hip_acceleration and foot_acceleration, or neither")
    rdd = (
        _point(foot_acceleration, "foot_acceleration")
        - _point(hip_acceleration, "hip_acceleration")
        if want_acc
        else np.zeros(2)
    )
    thd = np.empty(2)
    thdd = np.empty(2)
    leg_rates_k(lt, ls, sign, out, rd, rdd, thd, thdd)
    return (out, thd, thdd) if want_acc else (out, thd)


def leg_fk(robot, leg: str, hip, angles) -> tuple[np.ndarray, np.ndarray]:
    """Knee and foot positions of one leg from its hip position and (thigh, shank) angles."""
    lt, ls, sign = _leg_numbers(robot, leg)
    hip = _point(hip, "hip")
    a, b = (sign * float(x) for x in _point(angles, "angles"))
    knee = hip + lt * np.array([math.sin(a), -math.cos(a)])
    foot = knee + ls * np.array([math.sin(b), -math.cos(b)])
    return knee, foot
