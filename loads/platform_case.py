"""A platform load case from a robot trajectory: the generalised force on the platform,
the tool point, the robot's centre of mass and the brick placements.

The robot acts on the platform through minus its base wrench (fixed-base RNEA,
:mod:`robot.wrench`) at the robot base; with the platform's own weight that is the
generalised force Q = (Q_z, Q_roll, Q_pitch) on the small-motion coordinates (heave,
roll, pitch) of the leg-pivot-plane centre: Q_z the vertical force (N, up positive),
Q_roll and Q_pitch the moments about the x and y axes through that centre (N m). The
horizontal forces and the yaw moment go to the legs' anchoring; their moments about
the pivot plane are included (as in :func:`loads.legloads.platform_loads`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from loads.legloads import platform_loads, rest_trajectory
from loads.platform import Platform
from rbs_hsd.constants import GRAVITY


def generalized_force(loads) -> np.ndarray:
    """Q = (-F_z, M_x, M_y) from :func:`loads.legloads.platform_loads`' (F_z down, M_x, M_y)."""
    return np.asarray(loads, dtype=float) * np.array([-1.0, 1.0, 1.0])


@dataclass(frozen=True, eq=False)
class PlatformCase:
    """What a platform run needs from the robot.

    Attributes
    ----------
    t : ndarray (N,)
        Time, s.
    Q : ndarray (N, 3)
        Generalised force on (z, roll, pitch): gravity of the platform's own masses plus
        the robot's reaction, N, N m, N m.
    Q_static : ndarray (3,)
        The same with the robot at rest in its initial pose.
    Q_robot : ndarray (N, 3)
        The robot's part of Q alone.
    tool : ndarray (N, 3) or None
        Tool point in the platform frame, m (forward kinematics plus the base position).
    robot_com : ndarray (N, 3) or None
        The robot's centre of mass in the platform frame, m.
    robot_mass : float
        The robot's mass, kg (base included, payload excluded).
    placements : tuple of dict
        ``{"brick", "t_s", "sample"}`` of every brick release.
    meta : dict
        Where it came from.
    """

    t: np.ndarray
    Q: np.ndarray
    Q_static: np.ndarray
    Q_robot: np.ndarray
    tool: np.ndarray | None = None
    robot_com: np.ndarray | None = None
    robot_mass: float = 0.0
    placements: tuple = ()
    meta: dict = field(default_factory=dict)


def platform_case(*, robot, trajectory, platform: Platform, wrench=None,
                  gravity: float = GRAVITY) -> PlatformCase:
    """The platform load case of a robot trajectory.

    Parameters
    ----------
    robot : robot.model.RobotModel
    trajectory : robot.trajectory.Trajectory
        Joint motion (rad, rad/s, rad/s^2) with optional per-sample payload (kg).
    platform : Platform
        Robot base position and the platform's own masses.
    wrench : robot.wrench.BaseWrench, optional
        Its base wrench, if already computed (else computed here, fixed-base RNEA).
    gravity : float
        m/s^2.

    Returns
    -------
    PlatformCase
    """
    from robot.kinematics import robot_com, tool_positions
    from robot.wrench import base_wrench

    if wrench is None:
        wrench = base_wrench(robot, trajectory, gravity=gravity)
    w_rest = base_wrench(robot, rest_trajectory(trajectory), gravity=gravity).wrench[0]
    base = np.asarray(platform.base_position, dtype=float)
    Q = generalized_force(platform_loads(wrench=wrench.wrench, platform=platform, g=gravity))
    Q_own = generalized_force(platform_loads(wrench=np.zeros(6), platform=platform, g=gravity))
    Q_static = generalized_force(platform_loads(wrench=w_rest, platform=platform, g=gravity))
    events = (trajectory.meta or {}).get("events", [])
    placements = tuple({"brick": int(e["brick"]), "t_s": float(e["t_s"]),
                        "sample": int(e["sample"])} for e in events if e.get("kind") == "release")
    return PlatformCase(
        t=np.asarray(trajectory.t, dtype=float), Q=Q, Q_static=Q_static, Q_robot=Q - Q_own,
        tool=tool_positions(robot, trajectory.q) + base,
        robot_com=robot_com(robot, trajectory.q) + base, robot_mass=robot.total_mass,
        placements=placements,
        meta={"robot": robot.describe(), "wrench_method": wrench.method,
              "n_samples": int(trajectory.n_samples)})


__all__ = ["PlatformCase", "generalized_force", "platform_case"]
