"""Robot side of rbs-hsd: URDF models, payloads, joint trajectories and the base wrench.

Public API (SI units throughout):

- :func:`robot.model.load_robot`, :class:`robot.model.RobotModel`
- :class:`robot.limits.JointLimits`
- :class:`robot.payload.Payload`, :func:`robot.payload.attach_payload`,
  :func:`robot.payload.detach_payload`
- :class:`robot.trajectory.Trajectory`, :func:`robot.trajectory.trajectory_from_dataframe`,
  :func:`robot.trajectory.check_limits` (the trajectory files: :mod:`rbs_hsd.files`)
- :func:`robot.fourier.fourier_trajectory`, :func:`robot.fourier.fourier_for_limits`
- :func:`robot.wrench.base_wrench`, :func:`robot.wrench.iter_base_wrench`,
  :class:`robot.wrench.BaseWrench`

Nothing is imported here: the names load on first attribute access (``robot.load_robot``),
so ``import robot.trajectory`` does not pay for Pinocchio and the sub-modules cannot
import each other in a cycle through this file.
"""

from importlib import import_module

_LAZY = {
    "JointLimits": "robot.limits", "RobotModel": "robot.model", "load_robot": "robot.model",
    "Trajectory": "robot.trajectory", "check_limits": "robot.trajectory",
    "trajectory_from_dataframe": "robot.trajectory",
    "Payload": "robot.payload", "attach_payload": "robot.payload",
    "detach_payload": "robot.payload",
    "fourier_trajectory": "robot.fourier", "fourier_for_limits": "robot.fourier",
    "BaseWrench": "robot.wrench", "base_wrench": "robot.wrench",
    "iter_base_wrench": "robot.wrench",
}


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'robot' has no attribute {name!r}")


__all__ = list(_LAZY)
