"""Named load cases of one leg: shock pulses, the irregular train, the robot window.

A scenario is a name and a leg-load profile (:class:`loads.profiles.LoadProfile`, t s,
W N, F N along the cylinder axis). The robot window runs the robot -> loads pipeline:
the default bricklaying cycle (with a brick mass and velocity profile) -> base wrench ->
four-leg split -> the most loaded leg, cut to a window around its largest shock; the
leg load at the window's start is the window's static load W (the run starts at rest
there). The hydraulic side (which parameters carry the load) belongs to the caller.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from loads.profiles import LoadProfile
from rbs_base.errors import ParameterError
from robot.timing import PROFILES

#: Velocity profiles of the robot's moves (:data:`robot.timing.PROFILES`).
MOTIONS = PROFILES
#: Pulse amplitudes of the comparison study, N.
FORCES = (250.0, 500.0, 1000.0, 2000.0, 3000.0, 5000.0)
#: Horizon of the pulse scenarios, s: open-valve runs of the orifice-law leg settle in
#: 1.5-1.8 s (its actuator mode at rest is about -2.5 +- 67j 1/s), so 2 s holds the
#: whole response (1 s cut the open-valve runs short).
FORCE_T_END = 2.0
#: Length of the irregular train, s.
IRREGULAR_T_END = 5.0
#: Length of the robot window, s (it starts 0.5 s before the largest |F|).
ROBOT_WINDOW = 2.0
#: Lead of the robot window before the largest shock, s.
ROBOT_LEAD = 0.5


@dataclass(frozen=True)
class LoadCase:
    """One named load case of a leg.

    Attributes
    ----------
    name : str
        ``force_<N>``, ``irregular`` or ``robot``.
    profile : LoadProfile
        Load along the cylinder axis (t s, W N, F N).
    """

    name: str
    profile: LoadProfile


def robot_window(*, window: float = ROBOT_WINDOW, brick_mass: float | None = None,
                 motion: str = "quintic") -> LoadProfile:
    """The bricklaying cycle's most loaded leg, a window around its largest shock.

    Parameters
    ----------
    window : float
        Length of the window, s (starts :data:`ROBOT_LEAD` before the largest |F|).
    brick_mass : float, optional
        Payload (brick) mass, kg (default that of ``robot.bricklaying.WallPlan``, 3.5 kg).
    motion : {"quintic", "minimum_jerk", "trapezoidal"}
        Velocity profile of the robot's moves.

    Returns
    -------
    LoadProfile
        t from 0 (s), W the leg load at the window's start (N), F the change from it
        (N); ``meta`` names the leg, the window's start in the cycle, the brick mass
        and the motion.

    Raises
    ------
    ParameterError
        Unknown motion or a window not > 0.
    """
    from loads.legloads import leg_loads_from_trajectory
    from robot.bricklaying import WallPlan, bricklaying_cycle
    from robot.model import load_robot

    if motion not in MOTIONS:
        raise ParameterError(f"motion {motion!r} is not one of {', '.join(MOTIONS)}")
    if not (np.isfinite(window) and window > 0):
        raise ParameterError(f"robot window = {window!r} s must be > 0")
    robot = load_robot("irb4600")
    plan = WallPlan() if brick_mass is None else WallPlan(brick_mass=float(brick_mass))
    legs = leg_loads_from_trajectory(robot, bricklaying_cycle(robot, plan=plan, profile=motion))
    leg = int(legs.most_loaded_leg)
    p = legs.profile(leg)
    k = int(np.argmax(np.abs(p.F)))
    t0 = max(float(p.t[0]), float(p.t[k]) - ROBOT_LEAD)
    t1 = min(float(p.t[-1]), t0 + window)
    keep = (p.t >= t0 - 1e-12) & (p.t <= t1 + 1e-12)
    t, F = p.t[keep] - p.t[keep][0], p.F[keep]
    return LoadProfile(t=t, W=p.W + float(F[0]), F=F - F[0],
                       meta={"kind": "robot_window", "leg": leg, "t_start_s": float(p.t[keep][0]),
                             "W_cycle": float(p.W), "brick_mass_kg": plan.brick_mass,
                             "motion": motion})


@functools.lru_cache(maxsize=8)
def cached_robot_window(brick_mass: float, motion: str, window: float) -> LoadProfile:
    """:func:`robot_window`, cached per process (the robot pipeline takes seconds)."""
    return robot_window(window=window, brick_mass=brick_mass, motion=motion)


def load_cases(*, W: float, forces=FORCES, include_irregular: bool = True,
               include_robot: bool = True, seed: int = 0,
               t_end: float | None = None) -> list[LoadCase]:
    """The comparison study's load cases, in the order forces, irregular, robot.

    Parameters
    ----------
    W : float
        Static leg load of the pulse and irregular cases, N.
    forces : sequence of float
        Pulse amplitudes, N (each finite and > 0): a 0.2 s pulse from 0.1 s each.
    include_irregular : bool
        Add ``irregular`` (:func:`loads.profiles.irregular`, :data:`IRREGULAR_T_END`).
    include_robot : bool
        Add ``robot`` (:func:`robot_window`, :data:`ROBOT_WINDOW`).
    seed : int
        Seed of the irregular shock train.
    t_end : float, optional
        Overrides every horizon, s (the irregular train at least 0.25 s).

    Returns
    -------
    list of LoadCase

    Raises
    ------
    ParameterError
        A force not finite or <= 0, or a profile setting :mod:`loads.profiles` refuses.
    """
    from loads import profiles

    out = []
    for Fv in forces:
        Fv = float(Fv)
        if not (np.isfinite(Fv) and Fv > 0):
            raise ParameterError(f"shock force {Fv!r} N must be finite and > 0")
        out.append(LoadCase(f"force_{Fv:g}", profiles.pulse(
            amplitude=Fv, duration=0.2, start=0.1, W=W,
            t_end=FORCE_T_END if t_end is None else t_end)))
    if include_irregular:
        out.append(LoadCase("irregular", profiles.irregular(
            seed=seed, W=W, t_end=IRREGULAR_T_END if t_end is None else max(t_end, 0.25))))
    if include_robot:
        out.append(LoadCase("robot", robot_window(
            window=ROBOT_WINDOW if t_end is None else t_end)))
    return out


__all__ = [
    "FORCES",
    "FORCE_T_END",
    "IRREGULAR_T_END",
    "MOTIONS",
    "ROBOT_WINDOW",
    "LoadCase",
    "cached_robot_window",
    "load_cases",
    "robot_window",
]
