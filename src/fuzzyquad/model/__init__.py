"""The robot model: kinematics, dynamics, contacts, impacts, inverse kinematics, export.

Coordinates ``q = (x_h, y_h, th1..th9)`` (11,), feet in the order A, B, C, D; see
:mod:`fuzzyquad.model.layout`. Every function takes the :class:`~fuzzyquad.params.Robot`
first.
"""

from .dynamics import (
    STATUS_NOT_SPD,
    STATUS_OK,
    STATUS_RANK_DEFICIENT,
    bias_forces,
    body_torque,
    forward_dynamics,
    impact,
    kinetic_energy,
    mass_matrix,
    motor_currents,
    motor_generalized_force,
    motor_torques,
    potential_energy,
)
from .ik import leg_angle_indices, leg_fk, leg_ik
from .kinematics import (
    center_of_mass,
    foot_bias,
    foot_jacobians,
    foot_positions,
    foot_velocities,
    joint_positions,
    link_com_positions,
    points,
)
from .layout import LEGS, MOTOR_NAMES, N_Q, selection_matrix, stance_mask, stance_string
from .poses import holding_voltages, standing_pose

__all__ = [
    "LEGS",
    "MOTOR_NAMES",
    "N_Q",
    "STATUS_OK",
    "STATUS_RANK_DEFICIENT",
    "STATUS_NOT_SPD",
    "bias_forces",
    "body_torque",
    "center_of_mass",
    "foot_bias",
    "foot_jacobians",
    "foot_positions",
    "foot_velocities",
    "forward_dynamics",
    "impact",
    "joint_positions",
    "kinetic_energy",
    "leg_angle_indices",
    "leg_fk",
    "leg_ik",
    "link_com_positions",
    "mass_matrix",
    "motor_currents",
    "motor_generalized_force",
    "motor_torques",
    "points",
    "potential_energy",
    "selection_matrix",
    "stance_mask",
    "stance_string",
    "standing_pose",
    "holding_voltages",
]
