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
from .loop import points_batch_k
from .scenario import MassChange

__all__ = ["sample_index", "plant_segments", "derived_quantities", "DERIVED"]

#: The derived arrays of a result, in this order.
DERIVED = ("currents", "torques", "feet", "com", "zmp", "support")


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


def derived_quantities(segments, q, qd, voltages, forces, stance) -> dict:
    """The :data:`DERIVED` arrays for the recorded rows, each row with its own plant."""
    m = q.shape[0]
    currents = np.zeros((m, 8))
    torques = np.zeros((m, 8))
    feet = np.zeros((m, 4, 2))
    com = np.zeros((m, 2))
    for (a, b), robot in segments:
        b = min(b, m)
        if a >= b:
            continue
        torques[a:b], currents[a:b] = motor_outputs(robot, qd[a:b], voltages[a:b])
        points_batch_k(robot.arrays, np.ascontiguousarray(q[a:b]), feet[a:b], com[a:b])
    fn = np.where(stance, forces[:, :, 1], 0.0)
    total = fn.sum(axis=1)
    zmp = np.where(total > 0, (fn * feet[:, :, 0]).sum(axis=1) / np.where(total > 0, total, 1.0), np.nan)
    fx = np.where(stance, feet[:, :, 0], np.nan)
    with warnings.catch_warnings():  # rows without a finite stance foot stay NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        support = np.column_stack([np.nanmin(fx, axis=1), np.nanmax(fx, axis=1)])
    return {"currents": currents, "torques": torques, "feet": feet, "com": com, "zmp": zmp, "support": support}
