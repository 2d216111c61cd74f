"""Inverse kinematics of a tool frame: damped least squares on Pinocchio frame Jacobians.

The pose error is the twist ``log6(oMf^-1 oMd)`` (local frame), driven to zero by
Levenberg-Marquardt / damped-least-squares steps (Wampler 1986; Nakamura & Hanafusa
1986) ``dq = -J^T (J J^T + lambda^2 I)^-1 e`` with ``J = -Jlog6(oMd^-1 oMf) J_frame``, as
in Pinocchio's own IK example. After each step the joints are clamped to their position
limits. A solve that stalls (at a limit or near a singularity) is restarted from seeds
scattered ever wider around ``q_init``; of the converged solutions the one nearest
``q_init`` (largest joint excursion) is returned, so chained solves stay on the branch of
the first one (for the IRB-4600 seeded elbow-up: the elbow-up branch) and the wrist does
not flip between waypoints.

SI units: m, rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from rbs_base.errors import ModelError, ParameterError, RbsHsdError

#: Tool frame used when ``robot`` is a bare pinocchio.Model and no frame is named.
DEFAULT_TOOL_FRAME = "tool"


class IKError(RbsHsdError, ValueError):
    """The target pose cannot be reached within the joint limits (the message names the
    target and the smallest residual found)."""


@dataclass(frozen=True)
class IKResult:
    """Solution of one inverse-kinematics problem.

    Attributes
    ----------
    q : ndarray, shape (nq,)
        Joint positions, rad, within the position limits.
    converged : bool
        True when both errors are below their tolerances.
    iterations : int
        Damped-least-squares iterations used, summed over restarts.
    position_error : float
        |p_target - p(q)|, m.
    orientation_error : float
        Angle of R(q)^T R_target, rad.
    restarts : int
        Number of restarts needed (0: converged from q_init).
    """

    q: np.ndarray
    converged: bool
    iterations: int
    position_error: float
    orientation_error: float
    restarts: int = 0


@dataclass(frozen=True)
class RobotParts:
    """What the kinematic functions need from a robot, whatever object it came as.

    Attributes
    ----------
    model : pinocchio.Model
        Fixed-base model.
    frame_name : str
        Tool frame name.
    frame_id : int
        Its Pinocchio frame index.
    lower, upper : ndarray, shape (nq,)
        Joint position limits, rad.
    """

    model: pin.Model
    frame_name: str
    frame_id: int
    lower: np.ndarray
    upper: np.ndarray


def robot_parts(robot, *, tool_frame: str | None = None) -> RobotParts:
    """Resolve a robot (``robot.model.RobotModel`` or a bare ``pinocchio.Model``).

    Parameters
    ----------
    robot : RobotModel or pinocchio.Model
        A RobotModel (attributes ``model``, ``tool_frame``, optional ``limits``) or a model.
    tool_frame : str, optional
        Frame to solve for; default the robot's tool frame, or "tool" for a bare model.

    Returns
    -------
    RobotParts
    """
    model = robot if isinstance(robot, pin.Model) else getattr(robot, "model", None)
    if not isinstance(model, pin.Model):
        raise ModelError(
            f"robot must be a RobotModel or a pinocchio.Model, got {type(robot).__name__}"
        )
    name = tool_frame or getattr(robot, "tool_frame", None) or DEFAULT_TOOL_FRAME
    if not model.existFrame(name):
        raise ModelError(f"robot model {model.name!r} has no frame named {name!r}")
    limits = getattr(robot, "limits", None)
    if limits is not None:
        lower = np.asarray(limits.lower, dtype=float)
        upper = np.asarray(limits.upper, dtype=float)
    else:
        lower = np.asarray(model.lowerPositionLimit, dtype=float)
        upper = np.asarray(model.upperPositionLimit, dtype=float)
    if model.nq != model.nv:
        raise ModelError(
            f"robot model {model.name!r} has nq={model.nq} != nv={model.nv}; only revolute and "
            "prismatic joints are supported by this IK"
        )
    return RobotParts(model=model, frame_name=name, frame_id=model.getFrameId(name),
                      lower=lower.copy(), upper=upper.copy())


def as_se3(target=None, *, position=None, rotation=None) -> pin.SE3:
    """Build a target pose from a pin.SE3 or a position and a rotation matrix.

    Parameters
    ----------
    target : pinocchio.SE3, optional
        The pose; give either this or ``position`` (and optionally ``rotation``).
    position : array_like, shape (3,), optional
        Position in the base frame, m.
    rotation : array_like, shape (3, 3), optional
        Rotation matrix (columns: frame axes in the base frame); default identity.

    Returns
    -------
    pinocchio.SE3
    """
    if target is not None:
        if position is not None or rotation is not None:
            raise ParameterError("give the target either as a pin.SE3 or as position + rotation, not both")
        if not isinstance(target, pin.SE3):
            raise ParameterError(f"target must be a pinocchio.SE3, got {type(target).__name__}")
        position, rotation = target.translation, target.rotation
    if position is None:
        raise ParameterError("no IK target given (target=pin.SE3 or position=...)")
    p = np.asarray(position, dtype=float).ravel()
    r = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ParameterError(f"target position must be 3 finite numbers (m), got {p.tolist()}")
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise ParameterError(f"target rotation must be a finite 3x3 matrix, got shape {r.shape}")
    if np.abs(r.T @ r - np.eye(3)).max() > 1e-6 or np.linalg.det(r) < 0.0:
        raise ParameterError("target rotation is not a proper rotation matrix (R^T R != I or det < 0)")
    return pin.SE3(r, p)


def _errors(oMf: pin.SE3, target: pin.SE3) -> tuple[float, float]:
    pos = float(np.linalg.norm(target.translation - oMf.translation))
    rot = float(np.linalg.norm(pin.log3(oMf.rotation.T @ target.rotation)))
    return pos, rot


def _describe(target: pin.SE3) -> str:
    rpy = pin.rpy.matrixToRpy(target.rotation)
    return (f"position {np.round(target.translation, 4).tolist()} m, "
            f"rpy {np.round(rpy, 4).tolist()} rad")


@dataclass(frozen=True)
class _IKTuning:
    """Numeric tuning of :func:`solve_ik`, checked once and shared by every start.

    Attributes
    ----------
    position_tol : float
        Convergence tolerance on the position error, m.
    orientation_tol : float
        Convergence tolerance on the orientation error, rad.
    damping : float
        Damping lambda of the least-squares step (m or rad, as the twist).
    max_iter : int
        Iterations per start.
    max_step : float
        Largest joint step per iteration, rad.
    n_restarts : int
        Restarts from scattered seeds after a failed first start.
    seed : int
        Seed of the restart generator.
    """

    position_tol: float = 1e-9
    orientation_tol: float = 1e-9
    damping: float = 1e-3
    max_iter: int = 200
    max_step: float = 0.5
    n_restarts: int = 20
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("position_tol", "orientation_tol", "damping", "max_step"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val > 0.0):
                raise ParameterError(f"{name} must be finite and > 0, got {val}")
        for name, least in (("max_iter", 1), ("n_restarts", 0)):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < least:
                raise ParameterError(f"{name} must be an integer >= {least}, got {val!r}")


def _checked_q_init(parts: RobotParts, q_init) -> np.ndarray:
    """``q_init`` as a flat float array, rad, after checking its size and limits.

    A start outside the position limits is refused (1e-9 rad slack) rather than clamped,
    so the caller learns that its preferred branch is not reachable as given.

    Parameters
    ----------
    parts : RobotParts
        The resolved robot (joint count and limits).
    q_init : array_like, shape (nq,)
        Initial joint positions, rad.

    Returns
    -------
    ndarray, shape (nq,)
    """
    model = parts.model
    q0 = np.asarray(q_init, dtype=float).ravel()
    if q0.shape != (model.nq,) or not np.all(np.isfinite(q0)):
        raise ParameterError(f"q_init must be {model.nq} finite joint positions (rad), got {q0.tolist()}")
    outside = np.flatnonzero((q0 < parts.lower - 1e-9) | (q0 > parts.upper + 1e-9))
    if outside.size:
        j = int(outside[0])
        raise ParameterError(
            f"q_init[{j}] = {q0[j]:.6g} rad is outside the limits "
            f"[{parts.lower[j]:.6g}, {parts.upper[j]:.6g}] rad of joint {model.names[j + 1]!r}"
        )
    return q0


def _dls(parts: RobotParts, data: pin.Data, target: pin.SE3, q0: np.ndarray, tuning: _IKTuning):
    """One damped-least-squares solve from ``q0``, joints clamped to their limits.

    Returns
    -------
    q : ndarray, shape (nq,)
        The converged joint positions, rad, else the best iterate (smallest sum of the
        position error, m, and orientation error, rad).
    converged : bool
        Both errors within their tolerances.
    iterations : int
        Iterations used.
    position_error, orientation_error : float
        Errors of the returned q, m and rad.
    """
    model, fid = parts.model, parts.frame_id
    damping, max_iter, max_step = tuning.damping, int(tuning.max_iter), tuning.max_step
    pos_tol, rot_tol = tuning.position_tol, tuning.orientation_tol
    q = q0.copy()
    best = None
    for it in range(1, max_iter + 1):
        pin.framesForwardKinematics(model, data, q)
        oMf = data.oMf[fid]
        pos, rot = _errors(oMf, target)
        if best is None or pos + rot < best[1] + best[2]:
            best = (q.copy(), pos, rot)
        if pos <= pos_tol and rot <= rot_tol:
            return q, True, it, pos, rot
        iMd = oMf.actInv(target)
        err = pin.log6(iMd).vector
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
        jac = -pin.Jlog6(iMd.inverse()) @ jac
        step = -jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(6), err)
        norm = np.linalg.norm(step)
        if norm > max_step:
            step *= max_step / norm
        q_new = np.clip(pin.integrate(model, q, step), parts.lower, parts.upper)
        if np.linalg.norm(q_new - q) < 1e-14:
            break  # stalled: pushing against a limit or at a singularity
        q = q_new
    q, pos, rot = best
    return q, False, it, pos, rot


def solve_ik(
    robot,
    *,
    target=None,
    position=None,
    rotation=None,
    q_init,
    tool_frame: str | None = None,
    position_tol: float = 1e-9,
    orientation_tol: float = 1e-9,
    damping: float = 1e-3,
    max_iter: int = 200,
    max_step: float = 0.5,
    n_restarts: int = 20,
    seed: int = 0,
    raise_on_failure: bool = True,
) -> IKResult:
    """Joint positions that put the tool frame at a target pose.

    Parameters
    ----------
    robot : RobotModel or pinocchio.Model
        The robot (see :func:`robot_parts`).
    target : pinocchio.SE3, optional
        Target pose of the tool frame in the base frame (or use ``position``/``rotation``).
    position : array_like, shape (3,), optional
        Target position, m.
    rotation : array_like, shape (3, 3), optional
        Target rotation matrix.
    q_init : array_like, shape (nq,)
        Start of the iteration and the preferred solution (the nearest one wins), rad;
        must be within the joint limits.
    tool_frame : str, optional
        Frame to place; default the robot's tool frame.
    position_tol : float
        Convergence tolerance on the position error, m.
    orientation_tol : float
        Convergence tolerance on the orientation error, rad.
    damping : float
        Damping lambda of the least-squares step (in units of the twist: m or rad).
    max_iter : int
        Iterations per start.
    max_step : float
        Largest joint step per iteration, rad (keeps early steps on the seed's branch).
    n_restarts : int
        Restarts from seeds around ``q_init`` (normal spread growing to a quarter of each
        joint's range) after a failed first start.
    seed : int
        Seed of the restart generator (results are reproducible).
    raise_on_failure : bool
        Raise :class:`IKError` when no start converges (default); else return the best
        non-converged result.

    Returns
    -------
    IKResult

    Raises
    ------
    IKError
        The target is out of reach within the joint limits; the message names the target
        and the smallest residual.
    """
    parts = robot_parts(robot, tool_frame=tool_frame)
    tgt = as_se3(target, position=position, rotation=rotation)
    q0 = _checked_q_init(parts, q_init)
    tuning = _IKTuning(position_tol=position_tol, orientation_tol=orientation_tol,
                       damping=damping, max_iter=max_iter, max_step=max_step,
                       n_restarts=n_restarts, seed=seed)
    result = _solve_with_restarts(parts, tgt, q0, tuning)
    if raise_on_failure and not result.converged:
        raise IKError(_unreached_message(parts, tgt, result, tuning))
    return result


def _solve_with_restarts(parts: RobotParts, target: pin.SE3, q0: np.ndarray,
                         tuning: _IKTuning) -> IKResult:
    """Solve from ``q0``, then if that stalls from seeds scattered ever wider around it.

    The restart spread grows linearly to a quarter of each joint's range (capped at
    2 pi rad); the search stops after three converged restarts, and of those the one
    with the smallest largest joint excursion from ``q0`` wins, which keeps chained
    solves on the branch of the first one.

    Parameters
    ----------
    parts : RobotParts
        The resolved robot.
    target : pinocchio.SE3
        Target pose of the tool frame in the base frame.
    q0 : ndarray, shape (nq,)
        Checked initial joint positions, rad.
    tuning : _IKTuning
        Tolerances, step control, restart count and seed.

    Returns
    -------
    IKResult
        Converged, or the smallest residual found (``restarts`` = ``n_restarts``).
    """
    data = parts.model.createData()
    q, ok, iters, pos, rot = _dls(parts, data, target, q0, tuning)
    if ok:
        return IKResult(q=q, converged=True, iterations=iters, position_error=pos,
                        orientation_error=rot, restarts=0)
    n_restarts = int(tuning.n_restarts)
    rng = np.random.default_rng(tuning.seed)
    span = np.minimum(parts.upper - parts.lower, 2.0 * np.pi)
    best = (q, pos, rot)
    solutions = []
    total = iters
    for k in range(1, n_restarts + 1):
        spread = 0.25 * span * k / max(n_restarts, 1)
        start = np.clip(q0 + rng.normal(scale=spread), parts.lower, parts.upper)
        q, ok, iters, pos, rot = _dls(parts, data, target, start, tuning)
        total += iters
        if ok:
            solutions.append((q, pos, rot, k))
            if len(solutions) >= 3:
                break
        elif pos + rot < best[1] + best[2]:
            best = (q, pos, rot)
    if solutions:
        q, pos, rot, k = min(solutions, key=lambda s: float(np.max(np.abs(s[0] - q0))))
        return IKResult(q=q, converged=True, iterations=total, position_error=pos,
                        orientation_error=rot, restarts=k)
    q, pos, rot = best
    return IKResult(q=q, converged=False, iterations=total, position_error=pos,
                    orientation_error=rot, restarts=n_restarts)


def _unreached_message(parts: RobotParts, target: pin.SE3, result: IKResult,
                       tuning: _IKTuning) -> str:
    """Text of the :class:`IKError` for a target no start reached.

    Parameters
    ----------
    parts : RobotParts
        The resolved robot (frame and model names).
    target : pinocchio.SE3
        The target pose.
    result : IKResult
        The best non-converged result (its residuals, m and rad, are quoted).
    tuning : _IKTuning
        Restart count and tolerances, quoted.

    Returns
    -------
    str
    """
    return (
        f"IK for frame {parts.frame_name!r} of {parts.model.name!r} did not reach the target "
        f"({_describe(target)}) within the joint limits after {int(tuning.n_restarts)} restarts: "
        f"smallest residual {result.position_error:.3g} m, {result.orientation_error:.3g} rad "
        f"(tolerances {tuning.position_tol:.1g} m, {tuning.orientation_tol:.1g} rad)"
    )


def tool_pose(robot, q, *, tool_frame: str | None = None) -> pin.SE3:
    """Forward kinematics: the tool frame's pose in the base frame at ``q``.

    Parameters
    ----------
    robot : RobotModel or pinocchio.Model
        The robot (see :func:`robot_parts`).
    q : array_like (n,)
        Joint positions, rad.
    tool_frame : str, optional
        Frame name (default the robot's tool frame).

    Returns
    -------
    pinocchio.SE3
        Pose of the tool frame in the base (world) frame; translation in m.

    Raises
    ------
    ModelError
        The model has no frame ``tool_frame``.
    """
    parts = robot_parts(robot, tool_frame=tool_frame)
    data = parts.model.createData()
    pin.framesForwardKinematics(parts.model, data, np.asarray(q, dtype=float))
    return pin.SE3(data.oMf[parts.frame_id])
