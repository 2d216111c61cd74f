"""Forward kinematics over a trajectory: the tool point and the robot's centre of mass.

Per-sample Pinocchio calls (``framesForwardKinematics``, ``centerOfMass``) in the root
frame at its origin (for the upright robot on the platform: platform axes). Used to
turn the platform's small motion into the error at the tool and to size the inertial
coupling that the fixed-base (one-way) load model leaves out.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rbs_base.errors import ParameterError
from robot.model import RobotModel


def _joint_array(robot: RobotModel, q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != robot.n_joints or not np.isfinite(q).all():
        raise ParameterError(f"q must be a finite (N, {robot.n_joints}) array of rad, "
                             f"got shape {q.shape}")
    return q


def tool_positions(robot: RobotModel, q) -> np.ndarray:
    """Position of the tool frame's origin in the root frame, m, (N, 3), for q (N, n) rad."""
    q = _joint_array(robot, q)
    model, data = robot.model, robot.create_data()
    fid = robot.tool_frame_id
    out = np.empty((q.shape[0], 3))
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, q[k])
        out[k] = data.oMf[fid].translation
    return out


def robot_com(robot: RobotModel, q) -> np.ndarray:
    """Centre of mass of the whole robot (base link included), root frame, m, (N, 3)."""
    q = _joint_array(robot, q)
    model, data = robot.model, robot.create_data()
    m_move = robot.moving_mass
    base = robot.base_inertia
    m_base = float(base.mass)
    c_base = np.asarray(base.lever, dtype=float)
    out = np.empty((q.shape[0], 3))
    for k in range(q.shape[0]):
        out[k] = pin.centerOfMass(model, data, q[k], False)
    return (m_move * out + m_base * c_base) / (m_move + m_base)


__all__ = ["robot_com", "tool_positions"]
