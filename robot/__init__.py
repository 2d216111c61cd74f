"""Robot side of rbs-hsd: URDF models, payloads, joint trajectories and the base wrench.

Public API (SI units throughout):

- :func:`robot.model.load_robot`, :class:`robot.model.RobotModel`
- :class:`robot.limits.JointLimits`
- :class:`robot.trajectory.Trajectory`
"""

from robot.limits import JointLimits
from robot.model import RobotModel, load_robot
from robot.trajectory import Trajectory

__all__ = ["JointLimits", "RobotModel", "Trajectory", "load_robot"]
