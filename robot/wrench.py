"""Base reaction wrench of a robot over a joint trajectory (Pinocchio RNEA).

The result is the 6-D wrench (force, moment) that the platform exerts ON the robot's
base to hold it still, expressed in the frame of the URDF root link at its origin (for
the upright IRB-4600: the platform frame, x forward, y left, z up). At rest
``fz = +(robot mass + payload) * g``. Gravity acts along -z of the root frame.

Two independent methods, which must agree (tests check them to 1e-9 against each other
and against the per-sample ``pin.rnea`` reference):

``"fixed"`` (default)
    Fixed-base model: the wrench through joint 1 (through every joint hanging on
    "universe") plus the base link's own gravity-compensating wrench (the base does not
    move). The wrench through joint 1 is the fixed-base Newton-Euler recursion evaluated
    for all samples at once in NumPy on the Pinocchio model's placements, axes and
    inertias (:func:`robot.batch_rnea.root_wrench`); it is what ``pin.rnea`` leaves in
    ``data.f[1]``, moved to the root frame. The faster method (0.7-1.0 x a bare Python
    loop of ``pin.rnea`` calls, ``benchmarks/bench_loads.py``).
``"freeflyer"``
    RNEA on the model with a ``JointModelFreeFlyer`` root held still (root q = identity,
    v = a = 0): the first six entries of tau are the generalised force of the root joint,
    i.e. the wrench the environment must apply to the root body, in the root frame
    (Pinocchio orders them linear, angular). Evaluated in C++ over all samples by
    ``pinocchio.rneaInParallel``.
``"fixed-loop"``
    The fixed-base method read from Pinocchio itself: ``pin.rnea`` per sample, then
    ``data.f[j]`` of each joint on "universe" moved to the root frame. Slow; kept as the
    reference the batch path is checked against.

Per-sample payloads (``trajectory.payload_kg``): samples are grouped by distinct payload
mass; each group runs on one model with that payload attached (shape and COM of the
``payload`` argument, or of the default brick, scaled to the mass; mass 0 = nothing).
Work is done in chunks of ``chunk`` samples so memory stays bounded for long
trajectories (:func:`iter_base_wrench`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pinocchio as pin

from rbs_base.constants import GRAVITY
from rbs_base.errors import ModelError, ParameterError
from robot.batch_rnea import joint_axis, root_wrench
from robot.model import RobotModel
from robot.payload import Payload, attach_payload
from robot.trajectory import Trajectory

COLUMNS = ("fx", "fy", "fz", "mx", "my", "mz")
UNITS = {"t": "s", "fx": "N", "fy": "N", "fz": "N", "mx": "N m", "my": "N m", "mz": "N m"}
METHODS = ("fixed", "freeflyer", "fixed-loop")
#: Samples per chunk: 1e5 samples of a 6-joint robot need ~20 MB of work arrays.
DEFAULT_CHUNK = 100_000


@dataclass(frozen=True, eq=False)
class BaseWrench:
    """Base reaction wrench over time.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time, s.
    wrench : ndarray, shape (N, 6)
        Columns fx, fy, fz (N) and mx, my, mz (N m): the wrench the platform exerts on
        the robot base, in the root-link frame at its origin.
    frame : str
        Description of the frame.
    method : str
        ``"fixed"`` or ``"freeflyer"``.
    gravity : float
        m/s^2, along -z of the root frame.
    """

    t: np.ndarray
    wrench: np.ndarray
    frame: str
    method: str
    gravity: float

    @property
    def force(self) -> np.ndarray:
        """(N, 3) force, N."""
        return self.wrench[:, :3]

    @property
    def moment(self) -> np.ndarray:
        """(N, 3) moment about the root-link origin, N m."""
        return self.wrench[:, 3:]

    def to_dataframe(self) -> pd.DataFrame:
        """Table with columns t, fx, fy, fz, mx, my, mz (s, N, N m)."""
        df = pd.DataFrame(self.wrench, columns=list(COLUMNS))
        df.insert(0, "t", self.t)
        return df


def _joint_motion_act(jmodel, q: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Move forces f (N,6) [linear, angular] from a 1-DoF joint's child frame to its
    parent-side frame, for joint positions q (N,), without per-sample Python work."""
    u, revolute = joint_axis(jmodel)
    if revolute:
        # Rodrigues on vectors: R v = c v + s (u x v) + (1 - c)(u . v) u, on the (2N, 3)
        # stack of force and moment rows so every product is one 2-D BLAS call.
        v = f.reshape(-1, 3)
        k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
        c, s = np.repeat(np.cos(q), 2)[:, None], np.repeat(np.sin(q), 2)[:, None]
        out = c * v + s * (v @ k.T) + ((1.0 - c) * (v @ u)[:, None]) * u
        return out.reshape(-1, 6)
    # prismatic: pure translation p = q u; the moment gains p x force
    out = f.copy()
    out[:, 3:] += np.cross(q[:, None] * u, f[:, :3])
    return out


def _fixed(model: pin.Model, base: pin.Inertia, q, v, a) -> np.ndarray:
    # The base itself is held against gravity: I_base * (-g) (it has no velocity).
    return root_wrench(model, q, v, a) + (base * (-model.gravity)).vector


def _fixed_loop(model: pin.Model, base: pin.Inertia, q, v, a) -> np.ndarray:
    data = model.createData()
    roots = [j for j in range(1, model.njoints) if model.parents[j] == 0]
    n = q.shape[0]
    through = [np.empty((n, 6)) for _ in roots]
    # Views on data.f[j]: rnea writes them in place, so the loop copies 6 numbers per
    # root joint and does no other Python work per sample.
    views = [data.f[j].vector for j in roots]
    rnea = pin.rnea
    if len(roots) == 1:
        out0, view0 = through[0], views[0]
        for i, (qi, vi, ai) in enumerate(zip(q, v, a, strict=True)):
            rnea(model, data, qi, vi, ai)
            out0[i] = view0
    else:
        for i, (qi, vi, ai) in enumerate(zip(q, v, a, strict=True)):
            rnea(model, data, qi, vi, ai)
            for out, view in zip(through, views, strict=True):
                out[i] = view
    total = np.zeros((n, 6))
    for j, f in zip(roots, through, strict=True):
        f_parent = _joint_motion_act(model.joints[j], q[:, model.idx_qs[j]], f)
        # then the joint's fixed placement in the root frame (dual action on forces)
        total += f_parent @ model.jointPlacements[j].toDualActionMatrix().T
    # The base itself is held against gravity: I_base * (-g) (it has no velocity).
    total += (base * (-model.gravity)).vector
    return total


def _freeflyer(model: pin.Model, q, v, a, n_threads: int) -> np.ndarray:
    n = q.shape[0]
    nq, nv = model.nq, model.nv
    big_q = np.zeros((nq, n), order="F")
    big_q[6] = 1.0  # identity quaternion (x, y, z, w)
    big_q[7:] = q.T
    big_v = np.zeros((nv, n), order="F")
    big_v[6:] = v.T
    big_a = np.zeros((nv, n), order="F")
    big_a[6:] = a.T
    tau = np.zeros((nv, n), order="F")
    pool = pin.ModelPool(model, max(1, n_threads))
    pin.rneaInParallel(max(1, n_threads), pool, big_q, big_v, big_a, tau)
    return np.ascontiguousarray(tau[:6].T)


def _with_gravity(model: pin.Model, gravity: float) -> pin.Model:
    g = np.array([0.0, 0.0, -gravity, 0.0, 0.0, 0.0])
    if np.array_equal(model.gravity.vector, g):
        return model
    m = pin.Model(model)
    m.gravity = pin.Motion(g)
    return m


def _check(robot: RobotModel, trajectory: Trajectory, method: str, gravity: float,
           chunk: int) -> None:
    if method not in METHODS:
        raise ParameterError(f"base wrench: method must be one of {METHODS}, got {method!r}")
    if not np.isfinite(gravity) or gravity < 0:
        raise ParameterError(f"base wrench: gravity must be finite and >= 0 m/s^2, got {gravity}")
    if chunk < 1:
        raise ParameterError(f"base wrench: chunk must be >= 1 sample, got {chunk}")
    if trajectory.n_joints != robot.n_joints:
        raise ModelError(
            f"trajectory has {trajectory.n_joints} joints but robot '{robot.name}' has "
            f"{robot.n_joints}"
        )
    if trajectory.payload_kg is not None and (np.asarray(trajectory.payload_kg) < 0).any():
        raise ParameterError("trajectory payload_kg has negative values")


def iter_base_wrench(
    robot: RobotModel, trajectory: Trajectory, *, payload: Payload | None = None,
    method: str = "fixed", gravity: float = GRAVITY, chunk: int = DEFAULT_CHUNK,
    n_threads: int = 1,
) -> Iterator[BaseWrench]:
    """Base wrench chunk by chunk (same arguments as :func:`base_wrench`).

    Parameters
    ----------
    robot : RobotModel
        From :func:`robot.model.load_robot`.
    trajectory : Trajectory
        q (rad), dq (rad/s), ddq (rad/s^2), shaped (N, n); optional payload_kg (N,), kg.
    payload : Payload, optional
        Held payload, or the shape used for the per-sample masses (see
        :func:`base_wrench`).
    method : {"fixed", "freeflyer", "fixed-loop"}
        Base-wrench method (module docstring).
    gravity : float
        Gravitational acceleration along -z of the root frame, m/s^2 (>= 0).
    chunk : int
        Samples per yielded piece (>= 1).
    n_threads : int
        Threads for the free-flyer method.

    Yields
    ------
    BaseWrench
        For samples ``[k * chunk, (k + 1) * chunk)``, in order.
    """
    _check(robot, trajectory, method, gravity, chunk)
    shape = payload if payload is not None else Payload.brick()
    models: dict[float, RobotModel] = {}

    def model_for(mass: float | None) -> RobotModel:
        # mass None: no per-sample payload; the ``payload`` argument (if any) is held.
        if mass not in models:
            if mass is None:
                r = robot if payload is None else attach_payload(robot, payload)
            elif mass == 0:
                r = robot
            else:
                r = attach_payload(robot, shape.with_mass(mass))
            models[mass] = r
        return models[mass]

    frame = f"root link '{robot.base_link}' of robot '{robot.name}', at its origin"
    pk = None if trajectory.payload_kg is None else np.asarray(trajectory.payload_kg, float)
    for start in range(0, trajectory.n_samples, chunk):
        sl = slice(start, min(start + chunk, trajectory.n_samples))
        q, v, a = (np.ascontiguousarray(x[sl], dtype=float)
                   for x in (trajectory.q, trajectory.dq, trajectory.ddq))
        out = np.empty((q.shape[0], 6))
        if pk is None:
            groups = [(None, slice(None))]
        else:
            masses, inverse = np.unique(pk[sl], return_inverse=True)
            groups = [(float(m), np.flatnonzero(inverse == k)) for k, m in enumerate(masses)]
        for mass, idx in groups:
            r = model_for(mass)
            if method in ("fixed", "fixed-loop"):
                fixed = _fixed if method == "fixed" else _fixed_loop
                out[idx] = fixed(_with_gravity(r.model, gravity), r.base_inertia,
                                  q[idx], v[idx], a[idx])
            else:
                out[idx] = _freeflyer(_with_gravity(r.freeflyer_model, gravity),
                                      q[idx], v[idx], a[idx], n_threads)
        yield BaseWrench(t=np.asarray(trajectory.t[sl], dtype=float), wrench=out,
                         frame=frame, method=method, gravity=float(gravity))


def base_wrench(
    robot: RobotModel, trajectory: Trajectory, *, payload: Payload | None = None,
    method: str = "fixed", gravity: float = GRAVITY, chunk: int = DEFAULT_CHUNK,
    n_threads: int = 1,
) -> BaseWrench:
    """Wrench the platform exerts on the robot base over a trajectory.

    Parameters
    ----------
    robot : RobotModel
        From :func:`robot.model.load_robot` (may already hold a payload when the
        trajectory has no ``payload_kg``).
    trajectory : Trajectory
        q (rad), dq (rad/s), ddq (rad/s^2), shaped (N, n); optional payload_kg (N,).
    payload : Payload, optional
        Without ``trajectory.payload_kg``: held during the whole trajectory. With it: the
        shape and COM used for every non-zero payload mass (default: the brick of
        :func:`robot.payload.Payload.brick`, scaled to the mass).
    method : {"fixed", "freeflyer", "fixed-loop"}
        See the module docstring ("fixed-loop" is the slow per-sample reference).
    gravity : float
        m/s^2 along -z of the root frame (Pinocchio's default 9.81).
    chunk : int
        Samples processed at a time (memory bound).
    n_threads : int
        Threads for the free-flyer method (``pinocchio.rneaInParallel``).

    Returns
    -------
    BaseWrench
    """
    parts = list(iter_base_wrench(robot, trajectory, payload=payload, method=method,
                                  gravity=gravity, chunk=chunk, n_threads=n_threads))
    first = parts[0]
    return BaseWrench(
        t=np.concatenate([p.t for p in parts]),
        wrench=np.concatenate([p.wrench for p in parts]),
        frame=first.frame, method=method, gravity=float(gravity),
    )
