"""Bricklaying cycles: a wall plan, the tool poses of a pick-mortar-place cycle, inverse
kinematics to each pose and joint-space timing (ABB's foundation endurance check of a
cycle is :mod:`robot.foundation`).

Frames: everything is in the robot base frame, which for the upright IRB-4600 on the
platform is the platform frame: x forward, y left, z up, origin at the base link's origin
(the robot's foot). The tool frame (TCP) holds the brick at its centroid (the gripper
clamps the brick's long sides), with tool z pointing down and tool x along the brick's
length, so a point payload at the tool frame is the brick's centre of mass.

One brick's cycle, from the feeder approach pose (which is also where it ends, so cycles
repeat):

    feeder approach -> pick (dwell; grasp) -> lift (= feeder approach) -> mortar station
    (dwell: mortar applied to the brick's bed face) -> wall approach (above the brick's
    place) -> place (dwell; release) -> retreat (= wall approach) -> feeder approach

The moves are joint-space point-to-point moves (:mod:`robot.timing`), so the short
vertical approach/retreat moves are straight in joint space, not exactly vertical in
Cartesian space (a few mm of sideways sweep over 0.15 m; acceptable for a load study,
not for a real placement).

The payload (the brick) is attached at the middle of the pick dwell and released at the
middle of the place dwell, both at rest: ``payload_kg`` steps by the brick mass there.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np
import pinocchio as pin

from rbs_base.errors import ParameterError
from robot.ik import robot_parts, solve_ik
from robot.limits import JointLimits, default_acceleration
from robot.timing import DEFAULT_RATE_HZ, PROFILES, plan_schedule
from robot.trajectory import Trajectory, check_limits

#: [ASSUMPTION] Default speed fraction of the bricklaying cycle (time scaling of the
#: full-speed motion, see robot.timing). At 1.0 the default wall breaks ABB's endurance
#: torque about z (quintic 1.31x, trapezoid 1.62x the 1610 N m, from axis 1 accelerating
#: the stretched arm at 10 rad/s^2). The inertial wrench scales with f^2, so 0.6 gives
#: 0.47x (quintic) and 0.59x (trapezoid) of the limits, leaving margin for the uncertain
#: link-mass split (docs/robot.md): with link_2..link_4 masses and
#: inertias +30 % (link_1 compensating, 435 kg kept) the worst use is 0.58 (quintic) and
#: 0.70 (trapezoid). About 6.7 s per brick (about 540 bricks per hour) with the quintic.
DEFAULT_SPEED_FRACTION = 0.6

#: Rated handling capacity of the IRB 4600-40 [ABB], kg; gripper (15 kg, urdf) + brick stay under it.
RATED_PAYLOAD_KG = 40.0
#: Gripper mass in the embedded URDF (an assumption stated there), kg.
GRIPPER_MASS_KG = 15.0


@dataclass(frozen=True)
class WallPlan:
    """A small straight wall and the stations of the bricklaying cell.

    All positions are of the tool frame (the brick's centroid) in the robot base frame
    (x forward, y left, z up), m; yaws are about the base z axis, rad, from base x to the
    brick's length axis. Defaults: a 4 x 3 brick wall 1.5 m in front of the robot.

    Attributes
    ----------
    brick_length, brick_width, brick_height : float
        Brick size, m. Default 0.250 x 0.120 x 0.065 m: the common solid clay brick
        (Russian GOST 530 single / German NF format).
    brick_mass : float
        Brick mass, kg. [ASSUMPTION] 3.5 kg: 1.95 L of solid clay at about 1800 kg/m^3.
        At most 40 kg rated payload - 15 kg gripper = 25 kg.
    bricks_per_course : int
        Bricks in each course (layer).
    courses : int
        Number of courses.
    mortar_joint : float
        Thickness of head and bed joints, m. Default 0.010 m (usual 10 mm joint).
    running_bond : bool
        Shift every second course by half a brick pitch (stretcher bond; no half bricks at
        the ends, the shifted courses overhang by half a brick).
    wall_origin : tuple of float
        Start of the wall: the point on the wall's centre line at the outer end of the
        first brick, at the underside of the first course (top of the foundation), m.
        Default (1.5, -0.55, 0.0): the wall runs from y = -0.55 m to about +0.6 m, 1.5 m
        in front of the robot, its first course level with the robot's foot.
    wall_yaw : float
        Direction the wall runs in, rad. Default pi/2 (along +y, across the robot's front).
    feeder_position : tuple of float
        Brick centroid at the feeder's pick position, m. [ASSUMPTION] (0.3, 1.2, 0.4): a
        brick conveyor on the platform at the robot's left.
    feeder_yaw : float
        Yaw of a brick lying on the feeder, rad. Default 0 (along the platform, x).
    mortar_position : tuple of float
        Brick centroid while mortar is applied to its bed face, m. [ASSUMPTION]
        (1.0, 0.9, 0.45), between the feeder and the wall.
    mortar_yaw : float
        Brick yaw at the mortar station, rad. Default pi/2 (already aligned with the wall).
    approach_height : float
        Height of the approach/lift/retreat poses above the pick and place poses, m.
        [ASSUMPTION] 0.15 m.
    dwell_pick, dwell_mortar, dwell_place : float
        Dwell times at pick (gripper closes), mortar station (mortar applied) and place
        (brick pressed and released), s. [ASSUMPTION] 0.3, 0.5, 0.3 s.
    """

    brick_length: float = 0.250
    brick_width: float = 0.120
    brick_height: float = 0.065
    brick_mass: float = 3.5
    bricks_per_course: int = 4
    courses: int = 3
    mortar_joint: float = 0.010
    running_bond: bool = True
    wall_origin: tuple[float, float, float] = (1.5, -0.55, 0.0)
    wall_yaw: float = math.pi / 2
    feeder_position: tuple[float, float, float] = (0.3, 1.2, 0.4)
    feeder_yaw: float = 0.0
    mortar_position: tuple[float, float, float] = (1.0, 0.9, 0.45)
    mortar_yaw: float = math.pi / 2
    approach_height: float = 0.15
    dwell_pick: float = 0.3
    dwell_mortar: float = 0.5
    dwell_place: float = 0.3

    def __post_init__(self) -> None:
        for name in ("brick_length", "brick_width", "brick_height", "brick_mass",
                     "approach_height"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0.0):
                raise ParameterError(f"WallPlan.{name} must be finite and > 0, got {v}")
        for name in ("mortar_joint", "dwell_pick", "dwell_mortar", "dwell_place"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.0):
                raise ParameterError(f"WallPlan.{name} must be finite and >= 0, got {v}")
        for name in ("bricks_per_course", "courses"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ParameterError(f"WallPlan.{name} must be an integer >= 1, got {v!r}")
        for name in ("wall_origin", "feeder_position", "mortar_position"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ParameterError(f"WallPlan.{name} must be 3 finite coordinates (m), got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        for name in ("wall_yaw", "feeder_yaw", "mortar_yaw"):
            if not np.isfinite(getattr(self, name)):
                raise ParameterError(f"WallPlan.{name} must be finite (rad)")
        limit = RATED_PAYLOAD_KG - GRIPPER_MASS_KG
        if self.brick_mass > limit:
            raise ParameterError(
                f"WallPlan.brick_mass = {self.brick_mass} kg: with the {GRIPPER_MASS_KG} kg gripper "
                f"it exceeds the rated {RATED_PAYLOAD_KG} kg payload (brick <= {limit} kg)"
            )

    @property
    def n_bricks(self) -> int:
        """Bricks in the wall."""
        return self.bricks_per_course * self.courses

    def brick_positions(self) -> np.ndarray:
        """Centroids of the bricks in laying order (course by course), base frame, m.

        Returns
        -------
        ndarray, shape (n_bricks, 3)
        """
        pitch = self.brick_length + self.mortar_joint
        rise = self.brick_height + self.mortar_joint
        along = np.array([math.cos(self.wall_yaw), math.sin(self.wall_yaw), 0.0])
        out = []
        for c in range(self.courses):
            shift = 0.5 * pitch if (self.running_bond and c % 2 == 1) else 0.0
            for i in range(self.bricks_per_course):
                s = shift + i * pitch + 0.5 * self.brick_length
                z = c * rise + 0.5 * self.brick_height
                out.append(np.asarray(self.wall_origin) + s * along + np.array([0.0, 0.0, z]))
        return np.array(out)


def tool_down_rotation(yaw: float) -> np.ndarray:
    """Rotation of a tool frame pointing down (tool z = -base z) with tool x at ``yaw``.

    Parameters
    ----------
    yaw : float
        Angle of tool x from base x about base z, rad.

    Returns
    -------
    ndarray, shape (3, 3)
        Columns x = (cos, sin, 0), y = (sin, -cos, 0), z = (0, 0, -1).
    """
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


@dataclass(frozen=True)
class CycleStep:
    """One waypoint of the cycle (tool pose and what happens there).

    Attributes
    ----------
    label : str
        e.g. "pick[3]".
    pose : pinocchio.SE3
        Tool pose in the base frame.
    dwell : float
        Hold time after arriving, s.
    event : str
        "grasp", "release" or "" (at the middle of the dwell).
    brick : int
        Index of the brick being handled (-1 before the first).
    """

    label: str
    pose: pin.SE3
    dwell: float
    event: str = ""
    brick: int = -1


def cycle_steps(plan: WallPlan, *, n_bricks: int | None = None) -> list[CycleStep]:
    """Tool poses of the cycle for the first ``n_bricks`` bricks (default: the whole wall).

    Parameters
    ----------
    plan : WallPlan
        The wall and cell.
    n_bricks : int, optional
        Number of bricks to lay, 1 <= n_bricks <= plan.n_bricks.

    Returns
    -------
    list of CycleStep
        Starting and ending at the feeder approach pose.
    """
    total = plan.n_bricks
    n = total if n_bricks is None else n_bricks
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not (1 <= n <= total):
        raise ParameterError(f"n_bricks must be an integer in [1, {total}] (bricks in the plan), got {n_bricks!r}")
    up = np.array([0.0, 0.0, plan.approach_height])
    feeder = np.asarray(plan.feeder_position)
    r_feed = tool_down_rotation(plan.feeder_yaw)
    r_mortar = tool_down_rotation(plan.mortar_yaw)
    r_wall = tool_down_rotation(plan.wall_yaw)
    approach = pin.SE3(r_feed, feeder + up)
    steps = [CycleStep(label="feeder_approach", pose=approach, dwell=0.0)]
    for b, p in enumerate(plan.brick_positions()[:n]):
        steps += [
            CycleStep(f"pick[{b}]", pin.SE3(r_feed, feeder), plan.dwell_pick, "grasp", b),
            CycleStep(f"lift[{b}]", approach, 0.0, "", b),
            CycleStep(f"mortar[{b}]", pin.SE3(r_mortar, np.asarray(plan.mortar_position)),
                      plan.dwell_mortar, "", b),
            CycleStep(f"wall_approach[{b}]", pin.SE3(r_wall, p + up), 0.0, "", b),
            CycleStep(f"place[{b}]", pin.SE3(r_wall, p), plan.dwell_place, "release", b),
            CycleStep(f"retreat[{b}]", pin.SE3(r_wall, p + up), 0.0, "", b),
            CycleStep(f"feeder_approach[{b}]", approach, 0.0, "", b),
        ]
    return steps


def elbow_up_seed(position) -> np.ndarray:
    """IK seed for an IRB-4600-like arm: elbow up, wrist bent so the tool points down.

    Parameters
    ----------
    position : array_like, shape (3,)
        Target tool position, m (sets axis 1 towards it).

    Returns
    -------
    ndarray, shape (6,)
        rad: (atan2(y, x), 0.3, 0.3, 0, 1.0, 0); the lower arm leans forward, the elbow
        sits above the shoulder-wrist line.
    """
    p = np.asarray(position, dtype=float)
    return np.array([math.atan2(p[1], p[0]), 0.3, 0.3, 0.0, 1.0, 0.0])


def _limits_of(robot, parts, accel_limits):
    limits = getattr(robot, "limits", None)
    if limits is not None:
        vel = np.asarray(limits.velocity, dtype=float)
        acc = np.asarray(limits.acceleration, dtype=float)
        source = getattr(limits, "source", "robot.limits")
    else:
        vel = np.asarray(parts.model.velocityLimit, dtype=float)
        acc = default_acceleration(vel)
        source = "pinocchio model velocityLimit; acceleration = velocity / 0.3 s (assumption)"
    if accel_limits is not None:
        acc = np.broadcast_to(np.asarray(accel_limits, dtype=float), vel.shape).copy()
        if not np.all(np.isfinite(acc)) or np.any(acc <= 0.0):
            raise ParameterError(f"accel_limits must be finite and > 0 rad/s^2, got {acc.tolist()}")
        source += "; acceleration given by the caller"
    if not np.all(np.isfinite(vel)):
        raise ParameterError("the robot has joints without a speed limit; the cycle timing needs one")
    return vel, acc, source


def bricklaying_cycle(
    robot,
    *,
    plan: WallPlan | None = None,
    profile: str = "quintic",
    speed_fraction: float = DEFAULT_SPEED_FRACTION,
    accel_limits=None,
    rate_hz: float = DEFAULT_RATE_HZ,
    n_bricks: int | None = None,
    q_start=None,
) -> Trajectory:
    """Joint trajectory that lays the bricks of a wall plan.

    Parameters
    ----------
    robot : RobotModel or pinocchio.Model
        The robot; its tool frame is the brick's centroid (see module notes). Speed and
        acceleration limits come from ``robot.limits`` (a bare model: URDF speeds and
        ``robot.limits.default_acceleration``).
    plan : WallPlan, optional
        Wall and cell; default ``WallPlan()``.
    profile : {"quintic", "minimum_jerk", "trapezoidal"}
        Velocity profile of every move.
    speed_fraction : float
        Time scaling in (0, 1]: speed limits x f, acceleration limits x f^2. The default
        (:data:`DEFAULT_SPEED_FRACTION`) keeps the default cycle inside ABB's endurance
        envelope with either profile.
    accel_limits : array_like, shape (n,) or scalar, optional
        Joint acceleration limits at 100 % speed, rad/s^2, replacing the robot's.
    rate_hz : float
        Sampling rate, Hz (default 1000).
    n_bricks : int, optional
        Lay only the first n bricks (default all).
    q_start : array_like, shape (n,), optional
        Seed for the IK of the first pose, rad; default :func:`elbow_up_seed`.

    Returns
    -------
    Trajectory
        t (s), q (rad), dq (rad/s), ddq (rad/s^2) analytic; payload_kg (kg: the brick mass
        between grasp and release, else 0); meta with the plan, profile, limits, the
        waypoints (label, arrival time, q) and the grasp/release events.

    Raises
    ------
    IKError
        A pose of the plan is out of reach (the message names the pose).
    LimitError
        The sampled trajectory breaks a joint limit (cannot happen by construction; kept
        as a guard), naming joint, time and limit.
    ParameterError
        Bad plan, profile, fraction, rate or brick count.
    """
    plan = _checked_plan(plan, profile)
    parts = robot_parts(robot)
    vel, acc, limits_source = _limits_of(robot, parts, accel_limits)
    steps = cycle_steps(plan, n_bricks=n_bricks)
    q_first = _first_seed(parts, steps[0].pose, q_start)
    waypoints = _waypoint_configurations(robot, steps, q_first)
    schedule = plan_schedule(
        waypoints=np.array(waypoints), v_max=vel, a_max=acc, profile=profile,
        speed_fraction=speed_fraction, dwell_s=[st.dwell for st in steps],
        labels=[st.label for st in steps], rate_hz=rate_hz,
    )
    motion = schedule.sample(rate_hz=rate_hz)
    events, payload = _payload_events(steps, schedule.arrival_times, motion.t.size,
                                      rate_hz=rate_hz, brick_mass=plan.brick_mass)
    meta = _cycle_meta(robot, parts, plan, steps, waypoints, schedule, events,
                       profile=profile, speed_fraction=speed_fraction, rate_hz=rate_hz,
                       vel=vel, acc=acc, limits_source=limits_source)
    traj = Trajectory(t=motion.t, q=motion.q, dq=motion.dq, ddq=motion.ddq, payload_kg=payload,
                      joint_names=tuple(parts.model.names[1:]), meta=meta)
    return _with_limit_usage(traj, parts, vel, acc, limits_source)


def _checked_plan(plan: WallPlan | None, profile: str) -> WallPlan:
    """The wall plan (default ``WallPlan()``), checked along with the profile name."""
    plan = WallPlan() if plan is None else plan
    if not isinstance(plan, WallPlan):
        raise ParameterError(f"plan must be a WallPlan, got {type(plan).__name__}")
    if profile not in PROFILES:
        raise ParameterError(f"unknown time profile {profile!r}; expected one of {PROFILES}")
    return plan


def _first_seed(parts, pose: pin.SE3, q_start) -> np.ndarray:
    """IK seed of the first pose, rad: ``q_start`` or :func:`elbow_up_seed`, clipped to the limits.

    Parameters
    ----------
    parts : robot.ik.RobotParts
        The resolved robot (joint count and position limits).
    pose : pinocchio.SE3
        First tool pose of the cycle (sets axis 1 of the default seed).
    q_start : array_like, shape (nq,), optional
        The caller's seed, rad.

    Returns
    -------
    ndarray, shape (nq,)
    """
    model = parts.model
    q = elbow_up_seed(pose.translation) if q_start is None else np.asarray(q_start, float)
    if q.shape != (model.nq,):
        raise ParameterError(f"q_start must have {model.nq} joint positions, got {q.shape}")
    return np.clip(q, parts.lower, parts.upper)


def _waypoint_configurations(robot, steps: list[CycleStep], q_first: np.ndarray) -> list:
    """Joint positions of every step, rad, each IK seeded with the previous solution.

    Identical poses (feeder approach, pick, mortar station) are solved once and reuse
    that solution (poses compared rounded to 1e-12), so every brick's cycle starts from
    the same configuration and no joint winds up across cycles.

    Parameters
    ----------
    robot : RobotModel or pinocchio.Model
        The robot.
    steps : list of CycleStep
        The cycle's waypoints.
    q_first : ndarray, shape (nq,)
        Seed of the first solve, rad.

    Returns
    -------
    list of ndarray, shape (nq,)
    """
    cache: dict[tuple, np.ndarray] = {}
    waypoints = []
    q_prev = q_first
    for st in steps:
        key = tuple(np.round(st.pose.homogeneous, 12).ravel())
        if key not in cache:
            cache[key] = solve_ik(robot, target=st.pose, q_init=q_prev).q
        q_prev = cache[key]
        waypoints.append(q_prev)
    return waypoints


def _payload_events(steps: list[CycleStep], arrivals, n_samples: int, *, rate_hz: float,
                    brick_mass: float) -> tuple[list[dict], np.ndarray]:
    """Grasp and release events and the payload mass they step, per sample.

    Each event sits on the sample at (or just before) the middle of its step's dwell, so
    the arm is at rest on either side; the payload is the brick mass from a grasp to the
    next release, else 0.

    Parameters
    ----------
    steps : list of CycleStep
        The cycle's waypoints (their ``event`` and ``dwell``, s).
    arrivals : sequence of float
        Arrival time at each step, s (on samples).
    n_samples : int
        Number of samples of the trajectory.
    rate_hz : float
        Sampling rate, Hz.
    brick_mass : float
        Brick mass, kg.

    Returns
    -------
    events : list of dict
        ``t_s`` (s), ``sample``, ``kind``, ``brick``, ``label`` of each event.
    payload : ndarray, shape (n_samples,)
        Payload mass at the tool frame, kg.
    """
    events = []
    payload = np.zeros(n_samples)
    rate = float(rate_hz)
    for k, st in enumerate(steps):
        if not st.event:
            continue
        i_ev = int(round(arrivals[k] * rate)) + int(math.floor(0.5 * st.dwell * rate + 1e-9))
        events.append({"t_s": i_ev / rate, "sample": i_ev, "kind": st.event,
                       "brick": st.brick, "label": st.label})
        payload[i_ev:] = brick_mass if st.event == "grasp" else 0.0
    return events, payload


def _cycle_meta(robot, parts, plan: WallPlan, steps: list[CycleStep], waypoints, schedule,
                events: list[dict], *, profile: str, speed_fraction: float, rate_hz: float,
                vel: np.ndarray, acc: np.ndarray, limits_source: str) -> dict:
    """Metadata of a bricklaying trajectory (for its sidecar), without the limit usage.

    Parameters
    ----------
    robot : RobotModel or pinocchio.Model
        The robot (its name).
    parts : robot.ik.RobotParts
        The resolved robot (model and tool frame).
    plan : WallPlan
        The wall and cell.
    steps : list of CycleStep
        The cycle's waypoints.
    waypoints : list of ndarray
        Joint positions of each step, rad.
    schedule : robot.timing.JointSchedule
        The timed cycle (arrival times, s, and duration, s).
    events : list of dict
        Grasp and release events (two per brick).
    profile, speed_fraction, rate_hz
        As given to :func:`bricklaying_cycle` (rate in Hz).
    vel, acc : ndarray, shape (nq,)
        Speed (rad/s) and acceleration (rad/s^2) limits at 100 % speed.
    limits_source : str
        Where the limits came from.

    Returns
    -------
    dict
    """
    arrivals = schedule.arrival_times
    return {
        "generator": "bricklaying_cycle",
        "robot": getattr(robot, "name", parts.model.name),
        "tool_frame": parts.frame_name,
        "plan": asdict(plan),
        "n_bricks": len(events) // 2,
        "profile": profile,
        "speed_fraction": float(speed_fraction),
        "rate_hz": float(rate_hz),
        "velocity_limits_rad_s": vel.tolist(),
        "acceleration_limits_rad_s2": acc.tolist(),
        "limits_source": limits_source,
        "timing": "synchronised point-to-point joint moves (robot.timing); durations "
                  "rounded up to whole samples; speed limits x f, acceleration limits x f^2",
        "cycle_time_s": float(schedule.duration),
        "waypoints": [{"label": st.label, "t_arrive_s": float(arrivals[k]),
                       "dwell_s": float(st.dwell), "q_rad": np.asarray(waypoints[k]).tolist()}
                      for k, st in enumerate(steps)],
        "events": events,
    }


def _with_limit_usage(traj: Trajectory, parts, vel: np.ndarray, acc: np.ndarray,
                      limits_source: str) -> Trajectory:
    """Check ``traj`` against the joint limits and record their peak usage in its meta.

    Parameters
    ----------
    traj : Trajectory
        The sampled cycle.
    parts : robot.ik.RobotParts
        The resolved robot (position limits, rad).
    vel, acc : ndarray, shape (nq,)
        Speed (rad/s) and acceleration (rad/s^2) limits at 100 % speed.
    limits_source : str
        Where the limits came from.

    Returns
    -------
    Trajectory
        ``traj`` with ``meta["limit_usage"]``: position, speed, acceleration per joint
        (1.0 = at the limit).

    Raises
    ------
    LimitError
        A joint limit is broken.
    """
    limits = JointLimits(lower=parts.lower, upper=parts.upper, velocity=vel, acceleration=acc,
                         joint_names=traj.joint_names, source=limits_source)
    usage = check_limits(traj, limits)
    usage_meta = {"position": usage.position.tolist(), "speed": usage.speed.tolist(),
                  "acceleration": usage.acceleration.tolist()}
    return replace(traj, meta={**traj.meta, "limit_usage": usage_meta})
