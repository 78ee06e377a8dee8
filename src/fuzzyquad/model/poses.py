"""Standing poses and the motor voltages that hold them (closed-form statics)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .dynamics import bias_forces
from .ik import leg_angle_indices, leg_ik
from .kinematics import as_state, foot_jacobians
from .layout import BODY_LINK, BODY_Q, LEGS, N_LEGS, N_Q, stance_mask

__all__ = ["standing_pose", "holding_voltages"]


def standing_pose(
    robot,
    height: float = 1.05,
    *,
    rear_hip_x: float = 0.0,
    pitch: float = 0.0,
    foot_offsets=(0.0, 0.0, 0.0, 0.0),
    knee: str = "front",
) -> np.ndarray:
    """A configuration with all four feet on the ground (y = 0).

    Parameters
    ----------
    height : float
        Height of the rear hip above the ground, m.
    rear_hip_x : float
        x of the rear hip, m.
    pitch : float
        Body angle th9, rad (counter-clockwise, front up).
    foot_offsets : 4 floats
        x of each foot (A, B, C, D) relative to its own hip, m.
    knee : {"front", "back"}

    Returns
    -------
    q : ndarray (11,)

    Raises
    ------
    ReachError
        If a foot cannot reach the ground at that height.
    """
    offsets = np.asarray(foot_offsets, dtype=float)
    if offsets.shape != (N_LEGS,) or not np.all(np.isfinite(offsets)):
        raise InputError(f"foot_offsets: expected 4 finite numbers, got {foot_offsets!r}")
    q = np.zeros(N_Q)
    q[0], q[1], q[BODY_Q] = float(rear_hip_x), float(height), float(pitch)
    l9 = robot.links.length[BODY_LINK]
    rear = q[:2].copy()
    front = rear + l9 * np.array([np.cos(pitch), np.sin(pitch)])
    for m, leg in enumerate(LEGS):
        hip = front if leg in "CD" else rear
        angles = leg_ik(robot, leg, hip, (hip[0] + offsets[m], 0.0), knee=knee)
        q[list(leg_angle_indices(leg))] = angles
    return q


def holding_voltages(robot, q, stance="ABCD") -> tuple[np.ndarray, np.ndarray]:
    """Minimum-norm voltages that hold the robot at rest in ``q`` on the feet in ``stance``.

    Solves the statics ``S^T (N K_T / R_a) v + J_c^T lambda = G(q)`` (qd = 0, so the
    damping vanishes) for the smallest ``|v|`` that admits some contact forces.

    Returns
    -------
    voltages : ndarray (8,)
    forces : ndarray (4, 2)
        The contact forces that go with them (minimum norm among those that balance).
    """
    q = as_state(q, "q")
    mask = stance_mask(stance)
    A = robot.arrays
    G = bias_forces(robot, q, np.zeros(N_Q))
    J = foot_jacobians(robot, q)[mask].reshape(-1, N_Q)
    # project out what the contacts can carry, then the motors take the rest
    if J.size:
        U, s, _ = np.linalg.svd(J.T, full_matrices=True)
        rank = int(np.sum(s > 1e-10 * s.max()))
        P = np.eye(N_Q) - U[:, :rank] @ U[:, :rank].T
    else:
        P = np.eye(N_Q)
    v = np.linalg.lstsq(P @ A.gain_q, P @ G, rcond=None)[0]
    forces = np.zeros((N_LEGS, 2))
    if J.size:
        lam = np.linalg.lstsq(J.T, G - A.gain_q @ v, rcond=None)[0]
        forces[mask] = lam.reshape(-1, 2)
    return v, forces
