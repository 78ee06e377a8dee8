"""Quantities derived from a run's record, each sample with the plant in force at it.

Motor currents and torques, the feet, the whole-robot CoM, the centre of pressure (ZMP)
and the support interval follow from the recorded state, voltages and forces and from
the plant; they are not stored in a result file but recomputed when it is loaded, by the
same code as at the end of a run (so a loaded result equals the one saved, bit for bit).
"""

from __future__ import annotations

import warnings

import numpy as np

from ..model.dynamics import motor_outputs
from ..model.zmp import center_of_pressure, zmp_multibody_batch_k
from .loop import points_batch_k
from .scenario import MassChange, TorquePulse

__all__ = ["sample_index", "plant_segments", "external_torques", "derived_quantities", "DERIVED"]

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
    for a, b in zip(cuts[:-1], cuts[1:]):
        robot = plant
        for p in changes:
            if sample_index(p.time, dt, n) <= a:
                robot = p.apply(robot)
        out.append(((a, b), robot))
    return out


def external_torques(perturbations, dt: float, n: int, rows: int) -> np.ndarray:
    """The torque on the body (N m) acting over each recorded sample (rows,)."""
    tau = np.zeros(rows)
    for p in perturbations:
        if isinstance(p, TorquePulse):
            a, b = sample_index(p.start, dt, n), sample_index(p.start + p.duration, dt, n)
            tau[a:b] += p.torque
    return tau


def derived_quantities(segments, q, qd, voltages, forces, stance, accelerations, torque) -> dict:
    """The :data:`DERIVED` arrays for the recorded rows, each row with its own plant.

    ``accelerations`` (rows, 11) and ``torque`` (rows,) are those at the start of each
    sample, where the recorded forces are.
    """
    m = q.shape[0]
    currents = np.zeros((m, 8))
    torques = np.zeros((m, 8))
    feet = np.zeros((m, 4, 2))
    com = np.zeros((m, 2))
    zmp_mb = np.zeros(m)
    for (a, b), robot in segments:
        b = min(b, m)
        if a >= b:
            continue
        torques[a:b], currents[a:b] = motor_outputs(robot, qd[a:b], voltages[a:b])
        points_batch_k(robot.arrays, np.ascontiguousarray(q[a:b]), feet[a:b], com[a:b])
        zmp_multibody_batch_k(robot.arrays, np.ascontiguousarray(q[a:b]), np.ascontiguousarray(qd[a:b]),
                              np.ascontiguousarray(accelerations[a:b]), np.ascontiguousarray(torque[a:b]),
                              zmp_mb[a:b])
    zmp = center_of_pressure(feet, forces, stance)
    fx = np.where(stance, feet[:, :, 0], np.nan)
    with warnings.catch_warnings():  # rows without a finite stance foot stay NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        support = np.column_stack([np.nanmin(fx, axis=1), np.nanmax(fx, axis=1)])
    return {"currents": currents, "torques": torques, "feet": feet, "com": com, "zmp": zmp,
            "zmp_multibody": zmp_mb, "support": support}
