"""Fourier excitation trajectories, paper Eq. (46).

    q_i(t) = q0_i + sum_k a_ik sin(k omega t + phi_ik),   k = 1..K

with the analytic derivatives

    dq_i  =  sum_k a_ik (k omega)   cos(k omega t + phi_ik)
    ddq_i = -sum_k a_ik (k omega)^2 sin(k omega t + phi_ik).

All joints are excited at once, as in the paper (Sec. 4.1). The motion is periodic with
period 2 pi / omega; it does not start at rest (an excitation trajectory, not a task).
"""

from __future__ import annotations

import numpy as np

from rbs_base.errors import ParameterError
from robot.limits import JointLimits
from robot.model import RobotModel
from robot.trajectory import Trajectory, check_limits

#: [ASSUMPTION] Default period of the generated excitation, s (fundamental 0.1 Hz), and
#: sampling interval, s (1 kHz, the rate of the load profiles).
DEFAULT_PERIOD = 10.0
DEFAULT_DT = 1e-3


#: Samples evaluated together in :func:`fourier_trajectory` (bounds its temporaries).
_BLOCK = 65_536


def fourier_trajectory(
    *, q0, a, phi, omega: float, t, joint_names: tuple[str, ...] = (), meta: dict | None = None,
) -> Trajectory:
    """Evaluate Eq. (46) and its analytic derivatives.

    Parameters
    ----------
    q0 : array_like, shape (n,)
        Offsets, rad.
    a : array_like, shape (n, K)
        Amplitudes a_k^i of harmonic k = 1..K, rad.
    phi : array_like, shape (n, K)
        Phase shifts, rad.
    omega : float
        Fundamental angular frequency, rad/s (> 0).
    t : array_like, shape (N,)
        Sample times, s, strictly increasing.
    joint_names : tuple of str, optional
    meta : dict, optional
        Merged into the trajectory's meta (which records the coefficients).

    Returns
    -------
    Trajectory
        q (rad), dq (rad/s), ddq (rad/s^2), no payload.
    """
    q0 = np.atleast_1d(np.asarray(q0, dtype=float))
    a = np.atleast_2d(np.asarray(a, dtype=float))
    phi = np.atleast_2d(np.asarray(phi, dtype=float))
    t = np.asarray(t, dtype=float).reshape(-1)
    n = q0.size
    if a.shape != phi.shape or a.shape[0] != n:
        raise ParameterError(
            f"fourier_trajectory: a {a.shape} and phi {phi.shape} must both be (n_joints, "
            f"n_harmonics) with n_joints = {n} (length of q0)"
        )
    if not (np.isfinite(omega) and omega > 0):
        raise ParameterError(f"fourier_trajectory: omega must be > 0 rad/s, got {omega}")
    if t.size == 0 or (t.size > 1 and (np.diff(t) <= 0).any()):
        raise ParameterError("fourier_trajectory: t must be non-empty and strictly increasing")
    if not (np.isfinite(q0).all() and np.isfinite(a).all() and np.isfinite(phi).all()):
        raise ParameterError("fourier_trajectory: non-finite coefficient")
    q = np.broadcast_to(q0, (t.size, n)).copy()
    dq = np.zeros((t.size, n))
    ddq = np.zeros((t.size, n))
    # one harmonic and one block of samples at a time: the temporaries stay small
    # however long the trajectory (a one-hour 1 kHz run is 3.6 M samples)
    for lo in range(0, t.size, _BLOCK):
        sl = slice(lo, lo + _BLOCK)
        for k in range(a.shape[1]):
            w = (k + 1) * omega
            arg = np.outer(t[sl], np.full(n, w)) + phi[:, k]
            s, c = np.sin(arg), np.cos(arg)
            q[sl] += a[:, k] * s
            dq[sl] += a[:, k] * w * c
            ddq[sl] -= a[:, k] * w * w * s
    info = {"generator": "fourier (paper Eq. 46)", "q0_rad": q0.tolist(), "a_rad": a.tolist(),
            "phi_rad": phi.tolist(), "omega_rad_s": float(omega)}
    info.update(meta or {})
    return Trajectory(t=t, q=q, dq=dq, ddq=ddq, payload_kg=None,
                      joint_names=tuple(joint_names), meta=info)


def _peaks(*, q0, a, phi, omega, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    tr = fourier_trajectory(q0=q0, a=a, phi=phi, omega=omega, t=t)
    return (np.abs(tr.q - q0).max(axis=0), np.abs(tr.dq).max(axis=0),
            np.abs(tr.ddq).max(axis=0))


def fourier_for_limits(
    robot: RobotModel | JointLimits, *, fraction: float = 0.5, harmonics: int = 3,
    period: float = DEFAULT_PERIOD, duration: float | None = None, dt: float = DEFAULT_DT,
    seed: int = 0,
) -> Trajectory:
    """A random Eq. (46) excitation scaled to a fraction of the joint limits.

    Each joint oscillates about the middle of its range. Amplitudes (uniform in [0, 1))
    and phases (uniform in [0, 2 pi)) are drawn from ``numpy.random.default_rng(seed)``;
    each joint's amplitudes are then scaled by one factor so that the largest of its
    three usages - position excursion / half range, |speed| / speed limit,
    |acceleration| / acceleration limit, measured over one period (finely sampled) and
    over the output samples - equals ``fraction``. Infinite ranges count as +-pi.

    Parameters
    ----------
    robot : RobotModel or JointLimits
        Where the limits come from.
    fraction : float
        In (0, 1]: the share of the binding limit that the motion uses.
    harmonics : int
        Number of harmonics K >= 1.
    period : float
        Fundamental period 2 pi / omega, s.
    duration : float, optional
        Length of the trajectory, s (default one period).
    dt : float
        Sampling interval, s.
    seed : int
        Random seed of the coefficients.

    Returns
    -------
    Trajectory
        Checked against the limits; meta records the coefficients, seed and fraction.
    """
    limits = robot.limits if isinstance(robot, RobotModel) else robot
    names = robot.joint_names if isinstance(robot, RobotModel) else limits.joint_names
    if not 0 < fraction <= 1:
        raise ParameterError(f"fraction = {fraction!r} of the joint ranges must be in (0, 1]")
    if int(harmonics) < 1:
        raise ParameterError(f"harmonics = {harmonics!r} must be an integer >= 1")
    if not (period > 0 and dt > 0 and dt < period):
        raise ParameterError(
            f"period = {period!r} s and sample step dt = {dt!r} s must satisfy period > dt > 0"
        )
    duration = period if duration is None else float(duration)
    if duration <= 0:
        raise ParameterError(f"duration = {duration!r} s must be > 0")
    harmonics = int(harmonics)
    lower = np.where(np.isfinite(limits.lower), limits.lower, -np.pi)
    upper = np.where(np.isfinite(limits.upper), limits.upper, np.pi)
    q0 = 0.5 * (lower + upper)
    half = 0.5 * (upper - lower)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed = {seed!r} must be an integer >= 0")
    rng = np.random.default_rng(seed)
    n = limits.n_joints
    a = rng.uniform(0.0, 1.0, (n, harmonics))
    phi = rng.uniform(0.0, 2 * np.pi, (n, harmonics))
    omega = 2 * np.pi / period
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    fine = np.linspace(0.0, period, 400 * harmonics, endpoint=False)
    # the motion is periodic: the sample phases within one period carry every peak
    # (a long run then costs no whole-length evaluation here)
    grid = np.union1d(fine, np.mod(t, period))
    pq, pv, pa = _peaks(q0=q0, a=a, phi=phi, omega=omega, t=grid)
    with np.errstate(divide="ignore", invalid="ignore"):
        usage = np.maximum.reduce([pq / half, pv / limits.velocity, pa / limits.acceleration])
    scale = np.where(usage > 0, fraction / usage, 0.0)
    a = a * scale[:, None]
    traj = fourier_trajectory(
        q0=q0, a=a, phi=phi, omega=omega, t=t, joint_names=names,
        meta={"fraction": fraction, "harmonics": harmonics, "period_s": period,
              "seed": seed, "dt_s": dt},
    )
    check_limits(traj, limits)
    return traj
