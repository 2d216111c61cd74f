"""Robot load cases beyond the cycle: an emergency stop from full speed, the brick pressed
into the mortar.

* :func:`emergency_stop`: the bricklaying cycle at full speed (speed fraction 1) up to the
  instant of its fastest joint motion, then every joint braked at a constant deceleration
  to rest in a common stop time T (q_dot_j(t) = q_dot_j0 (1 - t / T)), then at rest. T is
  chosen by bisection so that the foundation loads of the whole run reach, but do not
  exceed, ABB's emergency-stop envelope (:data:`ESTOP_LIMITS`): the stop as hard as the
  robot's foundation is specified for.
* :func:`press_impact`: the robot at rest in the first place pose of the cycle, holding
  the brick, pressing it into the mortar: a force of stated magnitude and duration
  (:class:`ImpactParams`) from the mortar on the brick at the tool frame, passed to the
  base through the robot's dynamics (Pinocchio RNEA with the external force at the tool
  frame's joint, ``fext``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from rbs_base.constants import GRAVITY
from rbs_base.errors import ParameterError
from robot.foundation import EnduranceLimits, at_rest, endurance_check
from robot.trajectory import Trajectory

#: ABB's maximum foundation loads at an emergency stop, IRB 4600 floor mounted
#: (docs/robot.md, S6): |Fxy| 7790 N, Fz 4350 +- 6360 N, |Txy| 14090 N m, |Tz| 2960 N m.
ESTOP_LIMITS = EnduranceLimits(
    force_xy=7790.0, force_z=6360.0, torque_xy=14090.0, torque_z=2960.0,
    source="ABB Product manual IRB 4600 3HAC033453-001 Rev H p.59, max load (emergency stop)")


@dataclass(frozen=True)
class EmergencyStop:
    """An emergency stop and its foundation loads.

    Attributes
    ----------
    trajectory : Trajectory
        Approach at full speed, braking, rest (t s, q rad, dq rad/s, ddq rad/s^2, payload kg).
    t_stop : float
        Time the braking starts, s.
    stop_time : float
        T, s: every joint reaches rest T after t_stop.
    deceleration : ndarray (n,)
        |q_dot_j0| / T, rad/s^2.
    utilisation : dict
        Peak / e-stop limit per quantity (the largest is 1 within the bisection tolerance).
    endurance_utilisation : dict
        The same against the endurance envelope (in operation).
    """

    trajectory: Trajectory
    t_stop: float
    stop_time: float
    deceleration: np.ndarray
    utilisation: dict
    endurance_utilisation: dict


def _braked(cycle: Trajectory, k: int, T: float, *, lead: float, rest: float) -> Trajectory:
    rate = 1.0 / float(cycle.t[1] - cycle.t[0])
    k0 = max(0, k - int(round(lead * rate)))
    q0, v0 = cycle.q[k], cycle.dq[k]
    nb = max(int(np.ceil(T * rate - 1e-9)), 1)
    tau = np.arange(1, nb + 1) / rate
    braking = tau < T * (1 - 1e-12)
    tau = np.minimum(tau, T)
    qb = q0 + np.outer(tau - tau**2 / (2 * T), v0)
    vb = np.outer(1 - tau / T, v0)
    # the deceleration at the samples inside the stop; at rest from T on
    ab = np.outer(braking.astype(float), -v0 / T)
    nr = int(round(rest * rate))
    q_end = q0 + v0 * T / 2
    q = np.vstack([cycle.q[k0:k + 1], qb, np.tile(q_end, (nr, 1))])
    dq = np.vstack([cycle.dq[k0:k + 1], vb, np.zeros((nr, q0.size))])
    ddq = np.vstack([cycle.ddq[k0:k + 1], ab, np.zeros((nr, q0.size))])
    n = q.shape[0]
    pay = None if cycle.payload_kg is None else np.full(n, float(cycle.payload_kg[k]))
    return Trajectory(t=np.arange(n) / rate, q=q, dq=dq, ddq=ddq, payload_kg=pay,
                      joint_names=cycle.joint_names, meta={})


def _utilisation(robot, traj, limits) -> dict:
    from robot.wrench import base_wrench

    w = base_wrench(robot, traj)
    ws = base_wrench(robot, at_rest(traj))
    return endurance_check(w, ws, t=traj.t, limits=limits).utilisation


#: The envelope's components: forces in the base plane and along z, the bending (tilting)
#: torque and the yaw torque (ABB's table).
ENVELOPE_COMPONENTS = ("force_xy", "force_z", "torque_xy", "torque_z")
#: The components the legs carry: the vertical force and the tilting torque (the
#: horizontal force and the yaw torque go to the platform's anchoring).
LEG_COMPONENTS = ("force_z", "torque_xy")


def emergency_stop(robot, *, cycle: Trajectory | None = None, lead: float = 0.5,
                   rest: float = 1.0, limits: EnduranceLimits = ESTOP_LIMITS,
                   tol: float = 0.005,
                   components: tuple = ENVELOPE_COMPONENTS) -> EmergencyStop:
    """An emergency stop from full speed during a bricklaying move (module docstring).

    Parameters
    ----------
    robot : RobotModel
    cycle : Trajectory, optional
        The full-speed cycle (default ``bricklaying_cycle(robot, speed_fraction=1)``,
        first brick).
    lead : float
        Seconds of the cycle kept before the stop, s.
    rest : float
        Seconds at rest after it, s.
    limits : EnduranceLimits
        The envelope the stop reaches (default ABB's e-stop loads).
    tol : float
        Relative tolerance on reaching the envelope.
    components : tuple of str
        The envelope's components the stop must keep within (of
        :data:`ENVELOPE_COMPONENTS`; default all of them: the stop as hard as the
        foundation is specified for). :data:`LEG_COMPONENTS` gives the hardest stop for
        the legs, whose other components may exceed the envelope (``utilisation`` says
        by how much).

    Returns
    -------
    EmergencyStop

    Raises
    ------
    ParameterError
        The approach alone exceeds the envelope, or no stop time reaches it.
    """
    from robot.bricklaying import bricklaying_cycle

    if not (lead >= 0 and rest > 0 and 0 < tol < 0.1):
        raise ParameterError(f"lead = {lead!r} s, rest = {rest!r} s, tol = {tol!r}: need "
                             "lead >= 0, rest > 0, 0 < tol < 0.1")
    unknown = [c for c in components if c not in ENVELOPE_COMPONENTS] or not components
    if unknown:
        raise ParameterError(f"components {components!r}: some of {', '.join(ENVELOPE_COMPONENTS)}")

    def use(u: dict) -> float:
        return max(u[c] for c in components)

    cycle = bricklaying_cycle(robot, speed_fraction=1.0, n_bricks=1) if cycle is None else cycle
    vmax = np.asarray(robot.limits.velocity, dtype=float)
    k = int(np.argmax(np.max(np.abs(cycle.dq) / vmax, axis=1)))
    # stop times, s: the hardest resolved by the 1 kHz samples (5 of them) and a gentle one
    lo, hi = 5e-3, 2.0
    u_hi = use(_utilisation(robot, _braked(cycle, k, hi, lead=lead, rest=rest), limits))
    if u_hi >= 1.0:
        raise ParameterError(f"the full-speed approach alone uses {u_hi:.3f} of the envelope")
    u_lo = use(_utilisation(robot, _braked(cycle, k, lo, lead=lead, rest=rest), limits))
    if u_lo < 1.0:
        raise ParameterError(f"even a {lo * 1e3:g} ms stop uses only {u_lo:.3f} of the envelope")
    for _ in range(60):
        mid = np.sqrt(lo * hi)
        u = use(_utilisation(robot, _braked(cycle, k, mid, lead=lead, rest=rest), limits))
        if u > 1.0:
            lo = mid
        else:
            hi = mid
            if u > 1.0 - tol:
                break
    T = hi
    traj = _braked(cycle, k, T, lead=lead, rest=rest)
    t_stop = float(traj.t[min(k, int(round(lead / (cycle.t[1] - cycle.t[0]))))])
    traj = replace(traj, meta={"generator": "emergency_stop", "stop_time_s": T,
                               "t_stop_s": t_stop, "from_cycle_sample": k,
                               "limits": limits.source, "bound_components": list(components)})
    return EmergencyStop(trajectory=traj, t_stop=t_stop, stop_time=float(T),
                         deceleration=np.abs(cycle.dq[k]) / T,
                         utilisation=_utilisation(robot, traj, limits),
                         endurance_utilisation=_utilisation(robot, traj, EnduranceLimits()))


@dataclass(frozen=True)
class ImpactParams:
    """The brick pressed into the mortar (assumptions).

    Attributes
    ----------
    force : float
        Peak force of the mortar on the brick, N, along +z of the base (up) (300 N,
        assumption: about 10 kPa on a 0.25 m x 0.12 m bed face, enough to bed a brick in
        fresh mortar).
    duration : float
        Length of the press, s (0.2 s), with raised-cosine ramps of ``ramp`` s.
    ramp : float
        Rise and fall time, s (0.05).
    start : float
        Start of the press, s (0.2).
    t_end : float
        Length of the case, s (1.5).
    """

    force: float = 300.0
    duration: float = 0.2
    ramp: float = 0.05
    start: float = 0.2
    t_end: float = 1.5

    def __post_init__(self) -> None:
        for name in ("force", "duration", "ramp", "start", "t_end"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise ParameterError(f"impact {name} = {v!r} must be finite and >= 0")
        if not self.duration > 0:
            raise ParameterError(f"impact duration = {self.duration!r} s must be > 0")
        if 2 * self.ramp > self.duration:
            raise ParameterError(f"impact ramps 2 x {self.ramp:g} s exceed its duration "
                                 f"{self.duration:g} s")
        if self.start + self.duration > self.t_end:
            raise ParameterError(f"the press ({self.start:g} + {self.duration:g} s) ends after "
                                 f"t_end = {self.t_end:g} s")

    def profile(self, t: np.ndarray) -> np.ndarray:
        """Force magnitude at times t (s), N."""
        t = np.asarray(t, dtype=float) - self.start
        up = np.clip(t / self.ramp, 0, 1) if self.ramp > 0 else (t >= 0).astype(float)
        down = np.clip((self.duration - t) / self.ramp, 0, 1) if self.ramp > 0 else \
            (t < self.duration).astype(float)
        s = np.minimum(up, down)
        return self.force * (0.5 - 0.5 * np.cos(np.pi * s)) * ((t >= 0) & (t <= self.duration))


@dataclass(frozen=True)
class PressImpact:
    """The press case: the trajectory (at rest), the tool force and the base wrench.

    Attributes
    ----------
    trajectory : Trajectory
    tool_force : ndarray (N, 3)
        Force of the mortar on the brick at the tool frame origin, base frame, N.
    wrench : ndarray (N, 6)
        Platform-on-robot base wrench (fx, fy, fz N; mx, my, mz N m), RNEA with the
        external force.
    params : ImpactParams
    """

    trajectory: Trajectory
    tool_force: np.ndarray
    wrench: np.ndarray
    params: ImpactParams


def tool_force_wrench(robot, q, f_tool, *, gravity: float = GRAVITY) -> np.ndarray:
    """Base wrench of a robot at rest with an external force at its tool frame, (N, 6).

    Free-flyer RNEA held still with ``fext`` on the tool frame's parent joint; the first
    six entries of tau are the wrench the platform applies to the root (root frame).
    """
    model = robot.freeflyer_model.copy()
    model.gravity = pin.Motion(np.array([0, 0, -gravity, 0, 0, 0]))
    data = model.createData()
    fid = model.getFrameId(robot.tool_frame)
    joint = model.frames[fid].parentJoint
    q = np.atleast_2d(np.asarray(q, dtype=float))
    f_tool = np.atleast_2d(np.asarray(f_tool, dtype=float))
    out = np.empty((q.shape[0], 6))
    v0 = np.zeros(model.nv)
    for k in range(q.shape[0]):
        qf = np.concatenate([[0, 0, 0, 0, 0, 0, 1.0], q[k]])
        pin.framesForwardKinematics(model, data, qf)
        p = data.oMf[fid].translation
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[joint] = data.oMi[joint].actInv(pin.Force(f_tool[k], np.cross(p, f_tool[k])))
        out[k] = pin.rnea(model, data, qf, v0, v0, fext)[:6]
    return out


def press_impact(robot, *, params: ImpactParams | None = None, rate_hz: float = 1000.0,
                 cycle: Trajectory | None = None) -> PressImpact:
    """The brick pressed into the mortar at the cycle's first place pose (module docstring).

    Parameters
    ----------
    robot : RobotModel
    params : ImpactParams, optional
    rate_hz : float
        Sampling rate, Hz.
    cycle : Trajectory, optional
        The cycle whose first ``place`` waypoint gives the pose (default the default cycle,
        first brick).

    Returns
    -------
    PressImpact
    """
    from robot.bricklaying import bricklaying_cycle
    from robot.payload import Payload, attach_payload

    params = ImpactParams() if params is None else params
    cycle = bricklaying_cycle(robot, n_bricks=1) if cycle is None else cycle
    wp = next(w for w in cycle.meta["waypoints"] if w["label"].startswith("place"))
    q = np.asarray(wp["q_rad"], dtype=float)
    brick = float(cycle.meta["plan"]["brick_mass"])
    t = np.arange(int(round(params.t_end * rate_hz)) + 1) / rate_hz
    n = t.size
    traj = Trajectory(t=t, q=np.tile(q, (n, 1)), dq=np.zeros((n, q.size)),
                      ddq=np.zeros((n, q.size)), payload_kg=np.full(n, brick),
                      joint_names=cycle.joint_names,
                      meta={"generator": "press_impact", "pose": wp["label"],
                            "impact": params.__dict__})
    f = np.zeros((n, 3))
    f[:, 2] = params.profile(t)
    held = attach_payload(robot, Payload.brick().with_mass(brick))
    return PressImpact(trajectory=traj, tool_force=f,
                       wrench=tool_force_wrench(held, traj.q, f), params=params)


__all__ = ["ESTOP_LIMITS", "EmergencyStop", "ImpactParams", "PressImpact", "emergency_stop",
           "press_impact", "tool_force_wrench"]
