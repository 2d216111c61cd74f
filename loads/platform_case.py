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

from dataclasses import dataclass

import numpy as np

from loads.legloads import platform_loads, rest_trajectory
from machine.case import PlatformCase, generalized_force
from machine.platform import Platform
from rbs_base.constants import GRAVITY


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
    M_robot = robot_generalized_mass(robot, trajectory, platform=platform)
    events = (trajectory.meta or {}).get("events", [])
    placements = tuple({"brick": int(e["brick"]), "t_s": float(e["t_s"]),
                        "sample": int(e["sample"])} for e in events if e.get("kind") == "release")
    return PlatformCase(
        t=np.asarray(trajectory.t, dtype=float), Q=Q, Q_static=Q_static, Q_robot=Q - Q_own,
        tool=tool_positions(robot, trajectory.q) + base,
        robot_com=robot_com(robot, trajectory.q) + base, robot_mass=robot.total_mass,
        placements=placements, M_robot=M_robot,
        meta={"robot": robot.describe(), "wrench_method": wrench.method,
              "n_samples": int(trajectory.n_samples)})


def robot_generalized_mass(robot, trajectory, *, platform: Platform) -> np.ndarray:
    """The robot's generalised mass on the platform's (z, roll, pitch) about the
    pivot-plane centre at each sample of a trajectory, (N, 3, 3), kg, kg m, kg m^2.

    Its composite inertia at the pose (:func:`robot.inertia.robot_inertia`: base link,
    arm and the payload held), moved from the robot base to the centre (the base's
    position in the platform file; the root frame has the platform's axes): the rows and
    columns (vz, w_x, w_y) of its spatial inertia there, as the platform's own masses
    (:func:`machine.platform.mass_properties`).
    """
    from robot.inertia import robot_inertia

    ri = robot_inertia(robot, trajectory.q, payload_kg=trajectory.payload_kg)
    c = ri.com + np.asarray(platform.base_position, dtype=float)
    m = ri.mass
    I_o = ri.inertia + m[:, None, None] * (np.einsum("ki,ki->k", c, c)[:, None, None]
                                           * np.eye(3) - np.einsum("ki,kj->kij", c, c))
    h = m[:, None] * c
    M = np.empty((m.size, 3, 3))
    M[:, 0, 0] = m
    M[:, 0, 1] = M[:, 1, 0] = h[:, 1]
    M[:, 0, 2] = M[:, 2, 0] = -h[:, 0]
    M[:, 1:, 1:] = I_o[:, :2, :2]
    return M





#: The platform's named load cases from the robot.
SCENARIOS = ("cycle", "estop", "estop-legs", "impact", "fullspeed")


@dataclass(frozen=True, eq=False)
class RobotScenario:
    """A named robot load case: the motion, its base wrench, the platform case, notes.

    Attributes
    ----------
    name : str
        One of :data:`SCENARIOS`.
    trajectory : robot.trajectory.Trajectory
    wrench : robot.wrench.BaseWrench
        Platform-on-robot base wrench (the impact's includes the tool force).
    case : PlatformCase
    info : dict
        What the case is and its assumptions (stop time, impact force, envelope use).
    """

    name: str
    trajectory: object
    wrench: object
    case: PlatformCase
    info: dict


def robot_scenario_case(name: str, *, robot, platform: Platform, impact=None,
                        n_bricks: int | None = None) -> RobotScenario:
    """A named robot load case on the platform.

    ``cycle``: the default bricklaying cycle; ``estop``: an emergency stop from full
    speed braked to ABB's emergency-stop envelope (:func:`robot.cases.emergency_stop`);
    ``estop-legs``: the same stop braked until only the loads the legs carry (vertical
    force, tilting torque) reach that envelope, the others beyond it (``info`` says by
    how much);
    ``impact``: the brick pressed into the mortar (:func:`robot.cases.press_impact`);
    ``fullspeed``: the cycle at speed fraction 1.0, beyond ABB's endurance envelope
    (flagged in ``info``). ``impact``: the :class:`robot.cases.ImpactParams` of the
    impact case (default its defaults). ``n_bricks``: the first K bricks of the cycle's
    wall plan (cycle and fullspeed only; default all).

    Raises
    ------
    ParameterError
        Unknown name.
    """
    from rbs_base.errors import ParameterError
    from robot.bricklaying import bricklaying_cycle
    from robot.cases import emergency_stop, press_impact
    from robot.foundation import cycle_endurance
    from robot.wrench import BaseWrench

    if name not in SCENARIOS:
        raise ParameterError(f"unknown scenario {name!r}; one of {', '.join(SCENARIOS)}")
    if n_bricks is not None and name not in ("cycle", "fullspeed"):
        raise ParameterError(f"n_bricks applies to the cycle (and fullspeed), not {name!r}")
    info: dict = {"scenario": name}
    wrench = None
    if name in ("cycle", "fullspeed"):
        kw = {"speed_fraction": 1.0} if name == "fullspeed" else {}
        if n_bricks is not None:
            kw["n_bricks"] = n_bricks
            info["n_bricks"] = int(n_bricks)
        traj = bricklaying_cycle(robot, **kw)
        if name == "fullspeed":
            use = cycle_endurance(robot, traj).utilisation
            info.update(endurance_utilisation=use, beyond_endurance=max(use.values()) > 1.0,
                        note="the cycle at speed fraction 1.0: beyond ABB's endurance envelope "
                             "(for the foundation's fatigue life), kept as a load case")
    elif name in ("estop", "estop-legs"):
        from robot.cases import ENVELOPE_COMPONENTS, LEG_COMPONENTS

        bound = LEG_COMPONENTS if name == "estop-legs" else ENVELOPE_COMPONENTS
        e = emergency_stop(robot, components=bound)
        traj = e.trajectory
        info.update(stop_time_s=e.stop_time, t_stop_s=e.t_stop,
                    deceleration_rad_s2=e.deceleration.tolist(),
                    estop_utilisation=e.utilisation,
                    endurance_utilisation=e.endurance_utilisation,
                    bound_components=list(bound),
                    beyond_estop_envelope={k: v for k, v in e.utilisation.items() if v > 1.0})
    else:
        im = press_impact(robot, params=impact)
        traj = im.trajectory
        wrench = BaseWrench(t=traj.t, wrench=im.wrench, method="freeflyer with fext",
                            frame=f"root link '{robot.base_link}' at its origin",
                            gravity=GRAVITY)
        info.update(impact=dict(im.params.__dict__), pose=traj.meta["pose"],
                    note="force of the mortar on the brick at the tool frame, +z of the base")
    case = platform_case(robot=robot, trajectory=traj, platform=platform, wrench=wrench)
    if wrench is None:
        from robot.wrench import base_wrench

        wrench = base_wrench(robot, traj)
    return RobotScenario(name=name, trajectory=traj, wrench=wrench, case=case, info=info)



__all__ = ["SCENARIOS", "RobotScenario", "platform_case", "robot_generalized_mass",
           "robot_scenario_case"]
