"""The zero-moment point by two routes (Sect. 5 and 6: Figs 13, 15, 18b, 19).

* The **centre of pressure** of the ground forces: ``x_cop = sum_f F_n,f x_f / sum_f F_n,f``
  over the stance feet (point feet on the ground y = 0).
* The **multibody formula** from the links' motion: with link CoM positions ``(x_i, y_i)``,
  accelerations ``(xdd_i, ydd_i)``, angular accelerations ``alpha_i`` (counter-clockwise),
  masses ``m_i``, inertias ``I_i``, gravity ``g`` and a pure external torque ``tau`` on the
  body, the moment balance about the point ``(p, 0)`` where the ground's moment vanishes::

      p = (sum_i m_i x_i (ydd_i + g) - sum_i m_i y_i xdd_i + sum_i I_i alpha_i - tau)
          / sum_i m_i (ydd_i + g)

  The rotors' reflected inertia acts between a link and its parent (an internal torque
  pair), so it does not enter.

Both describe the same point when the accelerations are the ones the ground forces
produce (a test checks it to 1e-8 over whole runs); the first needs the forces, the
second only the motion.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from .kinematics import as_state, directions_k, point_k
from .layout import ANGLE_SIGN, COM, FIRST_ANGLE_Q, N_LINKS

__all__ = ["zmp_multibody", "zmp_multibody_k", "zmp_multibody_batch_k", "center_of_pressure"]


@njit(error_model="numpy")
def zmp_multibody_k(model, q, qd, qdd, external_torque, d, dp, p):
    """Multibody ZMP x of one state, with its link directions ``d``, ``dp`` already
    computed (``p`` (2,) scratch). NaN where ``sum m (ydd + g)`` is not positive."""
    num = -external_torque
    den = 0.0
    for i in range(N_LINKS):
        point_k(model, COM[i], q, d, p)
        ax = qdd[0]
        ay = qdd[1]
        for j in range(N_LINKS):
            c = model.C[COM[i], j]
            if c != 0.0:
                w2 = qd[FIRST_ANGLE_Q + j] * qd[FIRST_ANGLE_Q + j]
                ax += c * (dp[j, 0] * qdd[FIRST_ANGLE_Q + j] - d[j, 0] * w2)
                ay += c * (dp[j, 1] * qdd[FIRST_ANGLE_Q + j] - d[j, 1] * w2)
        m = model.mass[i]
        num += (
            m * p[0] * (ay + model.g)
            - m * p[1] * ax
            + model.inertia[i] * ANGLE_SIGN[i] * qdd[FIRST_ANGLE_Q + i]
        )
        den += m * (ay + model.g)
    return num / den if den > 0.0 else np.nan


@njit(error_model="numpy")
def zmp_multibody_batch_k(model, configurations, rates, accelerations, external_torque, out):
    """Multibody ZMP x (n,) for states (n, 11) and accelerations (n, 11); ``external_torque``
    (n,) on the body."""
    d = np.empty((N_LINKS, 2))
    dp = np.empty((N_LINKS, 2))
    p = np.empty(2)
    for k in range(configurations.shape[0]):
        directions_k(model, configurations[k], d, dp)
        out[k] = zmp_multibody_k(
            model, configurations[k], rates[k], accelerations[k], external_torque[k], d, dp, p
        )


def zmp_multibody(robot, q, qd, qdd, external_torque: float = 0.0) -> float:
    """The multibody ZMP x (m) of one state and its accelerations (see the module docstring)."""
    q, qd, qdd = as_state(q, "q"), as_state(qd, "qd"), as_state(qdd, "qdd")
    out = np.empty(1)
    zmp_multibody_batch_k(
        robot.arrays, q[None], qd[None], qdd[None], np.array([float(external_torque)]), out
    )
    return float(out[0])


def center_of_pressure(feet, forces, stance) -> np.ndarray:
    """Centre of pressure x (n,) of the ground forces: feet (n, 4, 2), forces (n, 4, 2),
    stance (n, 4) bool; NaN where the normal forces sum to zero or less."""
    feet, forces, stance = np.asarray(feet), np.asarray(forces), np.asarray(stance, dtype=bool)
    fn = np.where(stance, forces[..., 1], 0.0)
    total = fn.sum(axis=-1)
    safe = np.where(total > 0, total, 1.0)
    return np.where(total > 0, (fn * feet[..., 0]).sum(axis=-1) / safe, np.nan)
