"""Leg cylinder forces from the robot base wrench and the platform's own weight.

Chain: the wrench the platform exerts on the robot base (``robot.wrench.base_wrench``,
robot root frame at its origin, parallel to the platform frame) is reversed (the robot
loads the platform with minus it), moved from the base origin p to the leg-pivot-plane
centre (m_c = m + p x f, so the horizontal forces acting at the base height tilt the
platform), the platform's own weight is added at its centre of mass, and the result
(F_z, M_x, M_y) is split over the four legs (:mod:`machine.split`).

Stated assumption: the legs carry only vertical components, along their
axes; the horizontal forces and the yaw moment go to the anchoring.

W_i is the static part: platform + robot at rest in the initial pose with the initial
payload. F_i(t) is the rest (robot dynamics and payload changes). Both are along each
cylinder axis, N, compression positive; leg_i = W_i + F_i.

:func:`iter_leg_loads` does the same for a trajectory given in pieces (long files).

Every step is linear in the wrench, so the whole chain is one (6 -> 4) matrix applied
to the wrench samples: no per-sample Python work.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from loads.profiles import LoadProfile
from machine.platform import Platform, default_platform
from machine.split import split_matrix
from rbs_base.constants import GRAVITY
from rbs_base.errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from collections.abc import Iterable, Iterator

    from robot.model import RobotModel
    from robot.payload import Payload
    from robot.trajectory import Trajectory

G = GRAVITY
"""Gravity, m/s^2 (Pinocchio's default, used by the base wrench too)."""

def leg_columns(n_legs: int = 4) -> list[str]:
    """Columns of a leg-load table: t (s), then W_i, F_i and leg_i (N) of each leg."""
    legs = range(1, n_legs + 1)
    return ["t"] + [f"W{i}" for i in legs] + [f"F{i}" for i in legs] + [f"leg{i}" for i in legs]


def leg_units(n_legs: int = 4) -> dict[str, str]:
    """Units of :func:`leg_columns`."""
    return {c: ("s" if c == "t" else "N") for c in leg_columns(n_legs)}


#: The columns and units on the machine's four legs.
LEG_COLUMNS = leg_columns(4)
UNITS = leg_units(4)

DEFAULT_CHUNK = 100_000
"""Samples per chunk in :func:`leg_loads_from_trajectory` (bounds the working memory:
about 20 MB of work arrays per chunk for a 6-joint robot)."""


@dataclass(frozen=True)
class LegLoads:
    """Forces along the cylinder axes, N, compression positive.

    Legs in columns: on the machine's four, 1 left front, 2 right front, 3 left rear,
    4 right rear; on a platform of n legs, its [[leg]] items in order.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time, s.
    W : ndarray, shape (n_legs,)
        Static weight load of each leg (platform + robot at rest in the initial pose,
        initial payload), N.
    F : ndarray, shape (N, n_legs)
        Shock force of each leg (the rest), N.
    meta : dict
        Platform, robot, gravity and method, for sidecars.
    """

    t: np.ndarray
    W: np.ndarray
    F: np.ndarray
    meta: dict = field(default_factory=dict, compare=False)

    @property
    def n_legs(self) -> int:
        """Number of legs."""
        return int(np.shape(self.W)[0])

    @property
    def leg(self) -> np.ndarray:
        """Total force of each leg, W + F, N, shape (N, n_legs)."""
        return self.W + self.F

    @property
    def most_loaded_leg(self) -> int:
        """Number (1..n_legs) of the leg with the largest peak compression max_t leg_i(t)."""
        return int(np.argmax(self.F.max(axis=0) + self.W)) + 1

    def profile(self, leg: int) -> LoadProfile:
        """Load profile (t, W, F) of one actuator for the hydraulic model.

        Parameters
        ----------
        leg : int
            Leg number 1..n_legs (on four legs: 1 left front, 2 right front, 3 left rear,
            4 right rear).
        """
        n = self.n_legs
        if isinstance(leg, bool) or leg not in range(1, n + 1):
            raise ParameterError(f"leg = {leg!r} must be 1, 2, 3 or 4" if n == 4 else
                                 f"leg = {leg!r} must be one of 1..{n}")
        return LoadProfile(t=self.t, W=float(self.W[leg - 1]), F=self.F[:, leg - 1],
                           meta={"kind": "legloads", "leg": leg, **self.meta})

    def to_dataframe(self) -> pd.DataFrame:
        """Columns t (s), W1..Wn, F1..Fn, leg1..legn (N): :func:`leg_columns`."""
        n = self.t.shape[0]
        legs = range(self.n_legs)
        data = {"t": self.t}
        data.update({f"W{i + 1}": np.full(n, self.W[i]) for i in legs})
        data.update({f"F{i + 1}": self.F[:, i] for i in legs})
        leg = self.leg
        data.update({f"leg{i + 1}": leg[:, i] for i in legs})
        return pd.DataFrame(data)

    def iter_dataframes(self, chunk: int = DEFAULT_CHUNK) -> Iterator[pd.DataFrame]:
        """:meth:`to_dataframe` in consecutive pieces of ``chunk`` rows (for
        ``rbs_hsd.io.write_csv_chunks``: long runs without a whole-table copy)."""
        if isinstance(chunk, bool) or not (isinstance(chunk, (int, np.integer)) and chunk >= 1):
            raise ParameterError(f"chunk = {chunk!r} must be an integer >= 1")
        n = self.t.shape[0]
        for lo in range(0, max(n, 1), int(chunk)):
            sl = slice(lo, min(n, lo + int(chunk)))
            yield LegLoads(t=self.t[sl], W=self.W, F=self.F[sl], meta=self.meta).to_dataframe()


@dataclass(frozen=True)
class LegLoadMap:
    """The affine map from base wrench samples to axial leg forces.

    ``axial = wrench @ gain.T + offset``.

    Attributes
    ----------
    gain : ndarray, shape (n_legs, 6)
        N per (N, N, N, N m, N m, N m) of the platform-on-robot wrench.
    offset : ndarray, shape (n_legs,)
        Axial leg forces from the platform's own weight, N.
    reduce : ndarray, shape (3, 6)
        Wrench -> (F_z, M_x, M_y) at the leg-plane centre, robot part.
    reduce_offset : ndarray, shape (3,)
        (F_z, M_x, M_y) of the platform's own weight, N and N m.
    """

    gain: np.ndarray
    offset: np.ndarray
    reduce: np.ndarray
    reduce_offset: np.ndarray


def leg_load_map(*, platform: Platform, g: float = G) -> LegLoadMap:
    """Build the affine map wrench -> axial leg forces for a platform.

    Parameters
    ----------
    platform : Platform
        Leg geometry, robot base position, own masses.
    g : float
        Gravity, m/s^2.
    """
    if not (np.isfinite(g) and g >= 0):
        raise ParameterError(f"g = {g!r} m/s^2 must be >= 0")
    px, py, pz = platform.base_position
    # Rows: F_z (downward), M_x, M_y of the robot's load on the platform about the centre;
    # columns: fx, fy, fz, mx, my, mz of the platform-on-robot wrench (the robot pushes
    # with minus it, at p): M = -(m + p x f).
    reduce = np.array([
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, pz, -py, -1.0, 0.0, 0.0],
        [-pz, 0.0, px, 0.0, -1.0, 0.0],
    ])
    m, c = platform.mass, platform.com
    # Own weight (0, 0, -m g) at c: moment c x f = (-c_y m g, c_x m g, 0).
    reduce_offset = np.array([m * g, -c[1] * m * g, c[0] * m * g])
    S = split_matrix(leg_xy=platform.leg_xy, inclination=platform.inclination_array,
                     weights=platform.weights_array)
    return LegLoadMap(gain=S @ reduce, offset=S @ reduce_offset, reduce=reduce,
                      reduce_offset=reduce_offset)


def platform_loads(*, wrench, platform: Platform, g: float = G) -> np.ndarray:
    """Total load on the platform at the leg-plane centre: robot + own weight.

    Parameters
    ----------
    wrench : array_like, shape (N, 6) or (6,)
        Platform-on-robot base wrench fx, fy, fz (N), mx, my, mz (N m), robot root
        frame at its origin.
    platform : Platform
    g : float
        Gravity, m/s^2.

    Returns
    -------
    ndarray, shape (N, 3) or (3,)
        F_z (downward, N), M_x, M_y (N m), the input of :func:`machine.split.split_loads`.
    """
    w = _as_wrench(wrench)
    lm = leg_load_map(platform=platform, g=g)
    return w @ lm.reduce.T + lm.reduce_offset


def _as_wrench(wrench) -> np.ndarray:
    w = np.asarray(wrench, dtype=float)
    if w.shape[-1:] != (6,) or w.ndim > 2:
        raise ParameterError(f"wrench must have shape (N, 6) or (6,), got {w.shape}")
    if not np.isfinite(w).all():
        raise ParameterError("wrench contains NaN or infinite values")
    return w



class TensionWarning(UserWarning):
    """A leg carries a tension (negative) static load: it would lift off its foot."""


def check_static_loads(W: np.ndarray, *, platform: Platform, allow_tension: bool = False) -> None:
    """Refuse (or warn about) static leg loads that put a leg in tension.

    A leg's foot can only push: a negative static load W_i (N, compression positive) means
    the weight sits outside the support polygon of the legs for this platform and robot
    pose, and the platform would tip.

    Parameters
    ----------
    W : ndarray (n_legs,)
        Static leg loads, N.
    platform : Platform
        Named in the message (its source file).
    allow_tension : bool
        Warn (:class:`TensionWarning`) instead of raising.

    Raises
    ------
    ParameterError
        A leg in tension (leg, load in kN, the platform's source).
    """
    bad = [i for i in range(len(W)) if not W[i] >= 0.0]  # NaN counts as bad
    if not bad:
        return
    names = platform.leg_names if hasattr(platform, "leg_names") else None
    which = ", ".join(f"leg {i + 1}{f' ({names[i]})' if names and len(W) == 4 else ''} "
                      f"W{i + 1} = {W[i] / 1e3:.3g} kN" for i in bad)
    src = getattr(platform, "source", None) or "the platform"
    msg = (f"{src}: the static loads put {which} in tension (a foot can only push): the "
           "weight lies outside the legs; check the masses' positions and the robot base")
    if allow_tension:
        warnings.warn(msg, TensionWarning, stacklevel=3)
        return
    raise ParameterError(msg)

def leg_loads(*, wrench, platform: Platform | None = None, t=None, static_wrench=None,
              allow_tension: bool = False,
              g: float = G, meta: dict | None = None) -> LegLoads:
    """Leg loads from base wrench samples.

    Parameters
    ----------
    wrench : array_like, shape (N, 6), or BaseWrench
        Platform-on-robot base wrench (fx, fy, fz N; mx, my, mz N m) in the robot root
        frame at its origin; a ``robot.wrench.BaseWrench`` supplies ``t`` as well.
    platform : Platform, optional
        Default :func:`machine.platform.default_platform`.
    t : array_like, shape (N,), optional
        Time, s; required unless ``wrench`` is a BaseWrench.
    static_wrench : array_like, shape (6,), optional
        The base wrench with the robot at rest in its initial pose (initial payload),
        which defines W. Default: the first sample, exact when the motion starts at
        rest (as the project's trajectories do); otherwise pass it.
    g : float
        Gravity for the platform's own weight, m/s^2.
    meta : dict, optional
        Extra entries for :attr:`LegLoads.meta`.

    Returns
    -------
    LegLoads
    """
    if hasattr(wrench, "wrench") and hasattr(wrench, "t"):
        t = wrench.t if t is None else t
        wrench = wrench.wrench
    w = _as_wrench(wrench)
    if w.ndim == 1:
        w = w[None, :]
    if t is None:
        raise ParameterError("t (s) is required with a plain wrench array")
    t = np.asarray(t, dtype=float)
    if t.shape != (w.shape[0],):
        raise ParameterError(f"t has shape {t.shape}, the wrench has {w.shape[0]} samples")
    platform = default_platform() if platform is None else platform
    w0 = w[0] if static_wrench is None else _as_wrench(static_wrench)
    if w0.shape != (6,):
        raise ParameterError(f"static_wrench must have shape (6,), got {w0.shape}")
    lm = leg_load_map(platform=platform, g=g)
    W = lm.gain @ w0 + lm.offset
    check_static_loads(W, platform=platform, allow_tension=allow_tension)
    F = (w - w0) @ lm.gain.T
    info = {"platform": platform.to_dict(), "g": g, "static_wrench": w0.tolist()}
    info.update(meta or {})
    return LegLoads(t=t, W=W, F=F, meta=info)


def rest_trajectory(trajectory: Trajectory, *, sample: int = 0) -> Trajectory:
    """One sample of a trajectory (default its first), at rest (zero speed and
    acceleration), with the payload it holds there."""
    from robot.trajectory import Trajectory

    k = slice(int(sample), int(sample) + 1)
    zero = np.zeros_like(trajectory.q[k])
    pay = None if trajectory.payload_kg is None else trajectory.payload_kg[k]
    what = "the initial pose" if sample == 0 else f"the pose of sample {int(sample)}"
    return Trajectory(t=trajectory.t[k], q=trajectory.q[k], dq=zero, ddq=zero.copy(),
                      payload_kg=pay, joint_names=trajectory.joint_names,
                      meta={"generator": f"rest in {what}"})


def leg_loads_from_trajectory(robot: RobotModel, trajectory: Trajectory, *,
                              platform: Platform | None = None, payload: Payload | None = None,
                              chunk: int = DEFAULT_CHUNK, method: str = "fixed",
                              gravity: float = G, n_threads: int = 1,
                              allow_tension: bool = False) -> LegLoads:
    """Leg loads over a joint trajectory, computed chunk by chunk.

    Parameters
    ----------
    robot : RobotModel
        From ``robot.model.load_robot``.
    trajectory : Trajectory
        Joint trajectory (rad, rad/s, rad/s^2), optional ``payload_kg`` per sample (kg).
    platform : Platform, optional
        Default :func:`machine.platform.default_platform`.
    payload : robot.payload.Payload, optional
        As in ``robot.wrench.base_wrench``: held throughout, or the shape used for the
        trajectory's ``payload_kg`` masses.
    chunk : int
        Samples per base-wrench chunk; the working memory is a few hundred bytes per
        chunk sample besides the result (32 bytes per sample for F).
    method : {"fixed", "freeflyer"}
        Base-wrench method (``robot.wrench``; they agree to 1e-9). Default "fixed", the
        faster one (fixed-base Newton-Euler over all samples at once,
        ``robot.batch_rnea``); "freeflyer" runs Pinocchio's free-flyer RNEA in C++.
    gravity : float
        m/s^2, for the robot and the platform's own weight.
    n_threads : int
        Threads of the free-flyer RNEA.
    allow_tension : bool
        Warn instead of refusing static loads that put a leg in tension
        (:func:`check_static_loads`).

    Returns
    -------
    LegLoads
        W from the robot at rest in the trajectory's initial pose with the initial
        payload (its ``payload_kg[0]``, or ``payload``), F the rest.
    """
    from robot.wrench import base_wrench, iter_base_wrench

    if isinstance(chunk, bool) or not (isinstance(chunk, (int, np.integer)) and chunk >= 1):
        raise ParameterError(f"chunk = {chunk!r} must be an integer >= 1")
    platform = default_platform() if platform is None else platform
    lm = leg_load_map(platform=platform, g=gravity)
    w0 = base_wrench(robot, rest_trajectory(trajectory), payload=payload, method=method,
                     gravity=gravity).wrench[0]
    check_static_loads(lm.gain @ w0 + lm.offset, platform=platform, allow_tension=allow_tension)
    F = np.empty((trajectory.n_samples, lm.gain.shape[0]))
    gain_t = lm.gain.T
    lo = 0
    for part in iter_base_wrench(robot, trajectory, payload=payload, method=method,
                                 gravity=gravity, chunk=int(chunk), n_threads=n_threads):
        hi = lo + part.wrench.shape[0]
        dw = part.wrench
        dw -= w0  # the chunk array is ours alone: reuse its memory
        np.matmul(dw, gain_t, out=F[lo:hi])
        lo = hi
    meta = {"platform": platform.to_dict(), "g": gravity, "method": method,
            "robot": robot.describe(), "static_wrench": w0.tolist(),
            "payload": None if payload is None else payload.describe()}
    return LegLoads(t=np.asarray(trajectory.t, dtype=float), W=lm.gain @ w0 + lm.offset,
                    F=F, meta=meta)


def iter_leg_loads(robot: RobotModel, trajectories: Iterable[Trajectory], *,
                   platform: Platform | None = None, payload: Payload | None = None,
                   method: str = "fixed", gravity: float = G,
                   n_threads: int = 1, allow_tension: bool = False) -> Iterator[LegLoads]:
    """Leg loads of a long trajectory given as consecutive pieces (bounded memory).

    Same results as :func:`leg_loads_from_trajectory` on the joined trajectory: W comes
    from the robot at rest in the first piece's initial pose (with its initial payload)
    and is the same for every piece; F is the rest.

    Parameters
    ----------
    robot : RobotModel
    trajectories : iterable of Trajectory
        Consecutive pieces of one trajectory (e.g. from
        ``robot.trajectory.iter_trajectory_csv``), rad, rad/s, rad/s^2, kg.
    platform, payload, method, gravity, n_threads
        As for :func:`leg_loads_from_trajectory`.

    Yields
    ------
    LegLoads
        One per piece.
    """
    from robot.wrench import base_wrench, iter_base_wrench

    platform = default_platform() if platform is None else platform
    lm = leg_load_map(platform=platform, g=gravity)
    w0 = W = meta = None
    for piece in trajectories:
        if w0 is None:
            w0 = base_wrench(robot, rest_trajectory(piece), payload=payload, method=method,
                             gravity=gravity).wrench[0]
            W = lm.gain @ w0 + lm.offset
            check_static_loads(W, platform=platform, allow_tension=allow_tension)
            meta = {"platform": platform.to_dict(), "g": gravity, "method": method,
                    "robot": robot.describe(), "static_wrench": w0.tolist(),
                    "payload": None if payload is None else payload.describe()}
        for part in iter_base_wrench(robot, piece, payload=payload, method=method,
                                     gravity=gravity, chunk=max(1, piece.n_samples),
                                     n_threads=n_threads):
            dw = part.wrench
            dw -= w0  # the chunk array is ours alone: reuse its memory
            yield LegLoads(t=part.t, W=W, F=dw @ lm.gain.T, meta=meta)
