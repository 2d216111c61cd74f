"""The platform's load case: what a platform run takes from the robot (the generalised
force on the platform over time, the tool point, the robot's centre of mass and mass, the
brick placements), and its window.

Q = (Q_z, Q_roll, Q_pitch) acts on the small-motion coordinates (heave, roll, pitch) of
the leg-pivot-plane centre: Q_z the vertical force (N, up positive), Q_roll and Q_pitch
the moments about the x and y axes through that centre (N m). It is built from a robot
trajectory by :func:`loads.platform_case.platform_case`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rbs_base.errors import ParameterError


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
    M_robot : ndarray (N, 3, 3) or None
        The robot's generalised mass on (z, roll, pitch) about the pivot-plane centre at
        each sample (its composite inertia at its pose, the payload held included), kg,
        kg m, kg m^2; None: the case carries no robot inertia (one-way coupling only).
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
    M_robot: np.ndarray | None = None


def case_window(case: PlatformCase, *, t0: float, t1: float) -> PlatformCase:
    """The part t0..t1 (s) of a case, its time from 0, the load at t0 as its static load.

    The platform starts at rest under the window's first load (as the one-leg robot
    window does); the placements inside the window are kept.
    """
    t = np.asarray(case.t, dtype=float)
    if not (t[0] <= t0 < t1 <= t[-1] + 1e-12):
        raise ParameterError(f"window {t0:g}..{t1:g} s is not inside the case's "
                             f"{t[0]:g}..{t[-1]:g} s")
    keep = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)

    def cut(a):
        return None if a is None else np.asarray(a)[keep]

    Q = np.asarray(case.Q)[keep]
    places = tuple(dict(p, t_s=p["t_s"] - t0) for p in case.placements
                   if t0 <= p["t_s"] <= t1)
    return PlatformCase(t=t[keep] - t0, Q=Q, Q_static=Q[0].copy(), Q_robot=cut(case.Q_robot),
                        tool=cut(case.tool), robot_com=cut(case.robot_com),
                        robot_mass=case.robot_mass, placements=places,
                        meta=dict(case.meta, window_s=[float(t0), float(t1)]),
                        M_robot=cut(case.M_robot))


__all__ = ["PlatformCase", "case_window", "generalized_force"]
