"""Quantities derived from a run's record, each sample with the plant in force at it.

Motor currents and torques, the feet, the whole-robot CoM, the centre of pressure (ZMP)
and the support interval follow from the recorded state, voltages and forces and from
the plant; they are not stored in a result file but recomputed when it is loaded, by the
same code as at the end of a run (so a loaded result equals the one saved, bit for bit).
"""

from __future__ import annotations

import itertools

import numpy as np

from .._jit import njit
from ..model.dynamics import motor_outputs
from ..model.kinematics import directions_k, point_k
from ..model.layout import BODY_Q, FOOT, N_LEGS, N_LINKS, N_MOTORS, N_Q
from ..model.zmp import zmp_multibody_k
from .scenario import ForcePulse, MassChange, TorquePulse

__all__ = [
    "sample_index",
    "plant_segments",
    "external_vector",
    "external_moments",
    "derived_quantities",
    "DERIVED",
]

#: The derived arrays of a result, in this order.
DERIVED = ("currents", "torques", "feet", "com", "zmp", "zmp_multibody", "support")


def sample_index(time: float, dt: float, n: int) -> int:
    """The control sample at which a perturbation starting at ``time`` acts (rounded)."""
    return min(max(int(round(time / dt)), 0), n + 1)


def plant_segments(plant, perturbations, dt: float, n: int):
    """``[((first_row, end_row), robot), ...]``: the plant in force over each range of samples."""
    changes = [p for p in perturbations if isinstance(p, MassChange)]
    cuts = sorted({0, n + 1} | {sample_index(p.time, dt, n) for p in changes})
    out = []
    for a, b in itertools.pairwise(cuts):
        robot = plant
        for p in changes:
            if sample_index(p.time, dt, n) <= a:
                robot = p.apply(robot)
        out.append(((a, b), robot))
    return out


def external_vector(pulses) -> np.ndarray:
    """The generalized force (N_Q,) of the pulses given, all acting: a torque on the body
    is the generalized force of its angle, a horizontal force at the rear hip that of
    ``x_h`` (the hip is the origin of ``q``, so ``J^T F`` is the force itself)."""
    external = np.zeros(N_Q)
    for p in pulses:
        if isinstance(p, TorquePulse):
            external[BODY_Q] += p.torque
        elif isinstance(p, ForcePulse):
            external[0] += p.force
    return external


def external_moments(perturbations, hip_height, dt: float, n: int) -> np.ndarray:
    """The moment (N m, counter-clockwise) of the external loads about any point of the
    ground line, over each recorded sample (rows,), ``hip_height`` (rows,) the rear
    hip's height: a torque on the body counts as itself, a horizontal force ``F`` at the
    hip as ``-y_h F`` (it has no vertical part, so the moment is the same about every
    point of the ground, which the multibody ZMP needs)."""
    hip_height = np.asarray(hip_height, dtype=float)
    moment = np.zeros(hip_height.shape[0])
    for p in perturbations:
        if isinstance(p, (TorquePulse, ForcePulse)):
            a, b = sample_index(p.start, dt, n), sample_index(p.start + p.duration, dt, n)
            if isinstance(p, TorquePulse):
                moment[a:b] += p.torque
            else:
                moment[a:b] -= hip_height[a:b] * p.force
    return moment


@njit(error_model="numpy")
def _geometry_batch_k(model, q, qd, qdd, torque, forces, stance, feet, com, zmp, zmp_mb, support):
    """Feet, CoM, both ZMPs and the support interval of rows of one plant, the link
    directions computed once per row."""
    d = np.empty((N_LINKS, 2))
    dp = np.empty((N_LINKS, 2))
    p = np.empty(2)
    for k in range(q.shape[0]):
        directions_k(model, q[k], d, dp)
        x = 0.0
        y = 0.0
        for j in range(N_LINKS):
            x += model.w[j] * d[j, 0]
            y += model.w[j] * d[j, 1]
        com[k, 0] = q[k, 0] + x / model.mtot
        com[k, 1] = q[k, 1] + y / model.mtot
        total = 0.0
        moment = 0.0
        lo = np.inf
        hi = -np.inf
        for m in range(N_LEGS):
            point_k(model, FOOT[m], q[k], d, feet[k, m])
            if stance[k, m]:
                total += forces[k, m, 1]
                moment += forces[k, m, 1] * feet[k, m, 0]
                lo = min(lo, feet[k, m, 0])
                hi = max(hi, feet[k, m, 0])
        zmp[k] = moment / total if total > 0.0 else np.nan
        support[k, 0] = lo if lo <= hi else np.nan
        support[k, 1] = hi if lo <= hi else np.nan
        zmp_mb[k] = zmp_multibody_k(model, q[k], qd[k], qdd[k], torque[k], d, dp, p)


def derived_quantities(segments, q, qd, voltages, forces, stance, accelerations, torque) -> dict:
    """The :data:`DERIVED` arrays for the recorded rows, each row with its own plant.

    ``accelerations`` (rows, 11) are those at the start of each sample, where the
    recorded forces are, and ``torque`` (rows,) the external loads' moment about the
    ground line (:func:`external_moments`) over each sample.
    """
    m = q.shape[0]
    out = {
        "currents": np.zeros((m, N_MOTORS)),
        "torques": np.zeros((m, N_MOTORS)),
        "feet": np.zeros((m, N_LEGS, 2)),
        "com": np.zeros((m, 2)),
        "zmp": np.zeros(m),
        "zmp_multibody": np.zeros(m),
        "support": np.zeros((m, 2)),
    }
    arrays = [np.ascontiguousarray(x) for x in (q, qd, accelerations, torque, forces, stance)]
    for (a, b), robot in segments:
        b = min(b, m)
        if a >= b:
            continue
        out["torques"][a:b], out["currents"][a:b] = motor_outputs(robot, qd[a:b], voltages[a:b])
        _geometry_batch_k(
            robot.arrays,
            *(x[a:b] for x in arrays),
            out["feet"][a:b],
            out["com"][a:b],
            out["zmp"][a:b],
            out["zmp_multibody"][a:b],
            out["support"][a:b],
        )
    return out
