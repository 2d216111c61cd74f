"""Joint trajectories: the :class:`Trajectory` container shared by every generator
(Fourier excitation, bricklaying cycles, CSV files) and consumer (base wrench, leg loads).

Arrays are shaped (time, joint). SI units: t in s, q in rad, dq in rad/s, ddq in rad/s^2,
payload_kg in kg (mass held at the tool frame at each sample; None means no payload).

Also here: the trajectory table (:func:`trajectory_from_dataframe`,
:meth:`Trajectory.to_dataframe`; the files are read and written by
:mod:`rbs_hsd.files`) and the limit check (:func:`check_limits`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from rbs_base.errors import InputFileError, LimitError, ModelError


@dataclass(frozen=True)
class Trajectory:
    """A sampled joint-space trajectory.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time, s, strictly increasing.
    q, dq, ddq : ndarray, shape (N, n)
        Joint positions (rad), velocities (rad/s) and accelerations (rad/s^2).
    payload_kg : ndarray, shape (N,), optional
        Payload mass held at the tool frame, kg; None for no payload.
    joint_names : tuple of str
        Names of the n joints, in column order.
    meta : dict
        How the trajectory was made (generator and its parameters), for sidecars.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    payload_kg: np.ndarray | None = None
    joint_names: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.t.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return int(self.q.shape[1])

    def to_dataframe(self) -> pd.DataFrame:
        """Table in the trajectory file format: t, q1..qn, dq1..dqn, ddq1..ddqn and, when
        there is a payload, payload_kg (s, rad, rad/s, rad/s^2, kg)."""
        n = self.n_joints
        cols = {"t": np.asarray(self.t, dtype=float)}
        for prefix, arr in (("q", self.q), ("dq", self.dq), ("ddq", self.ddq)):
            arr = np.asarray(arr, dtype=float)
            for j in range(n):
                cols[f"{prefix}{j + 1}"] = arr[:, j]
        if self.payload_kg is not None:
            cols["payload_kg"] = np.asarray(self.payload_kg, dtype=float)
        return pd.DataFrame(cols)


#: How missing derivatives are computed when a trajectory file has no dq / ddq columns.
DERIVATIVE_METHOD = (
    "scipy.interpolate.CubicSpline with not-a-knot end conditions through the samples; "
    "dq = S'(t), ddq = S''(t) of the spline through q (or ddq = derivative of the spline "
    "through dq when only dq is given)"
)


def trajectory_units(n_joints: int, *, payload: bool) -> dict[str, str]:
    """Column -> unit of the trajectory file format.

    Parameters
    ----------
    n_joints : int
        Number of joints n (columns q1..qn, dq1..dqn, ddq1..ddqn).
    payload : bool
        Whether the file has a ``payload_kg`` column.

    Returns
    -------
    dict of str to str
        ``t`` s, ``q*`` rad, ``dq*`` rad/s, ``ddq*`` rad/s^2 [, ``payload_kg`` kg].
    """
    units = {"t": "s"}
    for prefix, unit in (("q", "rad"), ("dq", "rad/s"), ("ddq", "rad/s^2")):
        units.update({f"{prefix}{j + 1}": unit for j in range(n_joints)})
    if payload:
        units["payload_kg"] = "kg"
    return units


JOINT_COLUMN = re.compile(r"^(q|dq|ddq)(\d+)$")


def trajectory_from_dataframe(
    df: pd.DataFrame, *, source: str = "<table>", n_joints: int | None = None,
    joint_names: tuple[str, ...] = (),
) -> Trajectory:
    """Build a :class:`Trajectory` from a table in the trajectory file format.

    Parameters
    ----------
    df : DataFrame
        Columns t (s), q1..qn (rad), optional dq1..dqn (rad/s), ddq1..ddqn (rad/s^2),
        optional payload_kg (kg). Already checked for NaN and increasing time.
    source : str
        Names the file in error messages.
    n_joints : int, optional
        Expected joint count; a different count is an error.
    joint_names : tuple of str, optional

    Raises
    ------
    InputFileError
        Missing, partial or unknown columns, wrong joint count, negative payload, too few
        samples for the spline.
    """
    cols = list(df.columns)
    groups: dict[str, list[int]] = {"q": [], "dq": [], "ddq": []}
    unknown = []
    for c in cols:
        m = JOINT_COLUMN.match(str(c))
        if m:
            groups[m.group(1)].append(int(m.group(2)))
        elif c not in ("t", "payload_kg"):
            unknown.append(c)
    if "t" not in cols:
        raise InputFileError(f"{source}: missing column t (time, s)")
    if not groups["q"]:
        raise InputFileError(f"{source}: missing joint position columns q1..qn (rad)")
    if unknown:
        raise InputFileError(
            f"{source}: unknown column(s) {', '.join(map(str, unknown))} (allowed: t, "
            "q1..qn, dq1..dqn, ddq1..ddqn, payload_kg)"
        )
    n = max(groups["q"])
    if sorted(groups["q"]) != list(range(1, n + 1)):
        missing = sorted(set(range(1, n + 1)) - set(groups["q"]))
        extra = sorted(i for i in set(groups["q"]) if i < 1)
        parts = ([f"missing column(s) {', '.join(f'q{i}' for i in missing)}"] if missing else []) \
            + ([f"column(s) {', '.join(f'q{i}' for i in extra)} not allowed"] if extra else [])
        raise InputFileError(f"{source}: joint columns are numbered from 1 (q1..q{n}): "
                             + "; ".join(parts))
    if n_joints is not None and n != n_joints:
        raise InputFileError(
            f"{source}: wrong joint count: the file has {n} joint columns (q1..q{n}), the "
            f"robot has {n_joints}"
        )
    for prefix in ("dq", "ddq"):
        got = sorted(groups[prefix])
        if got and got != list(range(1, n + 1)):
            missing = sorted(set(range(1, n + 1)) - set(got))
            extra = sorted(set(got) - set(range(1, n + 1)))
            raise InputFileError(
                f"{source}: {prefix} columns must be all of {prefix}1..{prefix}{n} or none"
                + (f"; missing {', '.join(f'{prefix}{i}' for i in missing)}" if missing else "")
                + (f"; extra {', '.join(f'{prefix}{i}' for i in extra)}" if extra else "")
            )
    t = df["t"].to_numpy(dtype=float)
    if t.size > 1 and (np.diff(t) <= 0).any():
        i = int(np.argmax(np.diff(t) <= 0))
        raise InputFileError(
            f"{source}: time column 't' is not strictly increasing (row {i + 2}: "
            f"{float(t[i + 1])!r} after {float(t[i])!r})"
        )

    def block(prefix: str) -> np.ndarray | None:
        if not groups[prefix]:
            return None
        return df[[f"{prefix}{j}" for j in range(1, n + 1)]].to_numpy(dtype=float)

    q, dq, ddq = block("q"), block("dq"), block("ddq")
    for name, arr in (("q", q), ("dq", dq), ("ddq", ddq)):
        if arr is not None and not np.isfinite(arr).all():
            raise InputFileError(f"{source}: NaN or infinite value in the {name} columns")
    meta = {"source": source}
    if dq is None or ddq is None:
        if t.size < 4:
            raise InputFileError(
                f"{source}: {t.size} samples; at least 4 are needed to compute missing "
                "derivatives with a cubic spline"
            )
        # imported here: SciPy's interpolate is half a second of every command's start
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(t, q, bc_type="not-a-knot", axis=0)
        if dq is None:
            dq = spline(t, 1)
            ddq = spline(t, 2) if ddq is None else ddq
        else:
            ddq = CubicSpline(t, dq, bc_type="not-a-knot", axis=0)(t, 1)
        meta["derivatives"] = DERIVATIVE_METHOD
    payload = None
    if "payload_kg" in cols:
        payload = df["payload_kg"].to_numpy(dtype=float)
        if not np.isfinite(payload).all() or (payload < 0).any():
            i = int(np.argmax(~np.isfinite(payload) | (payload < 0)))
            raise InputFileError(
                f"{source}: payload_kg must be finite and >= 0 kg (row {i + 1}: {payload[i]!r})"
            )
    return Trajectory(t=t, q=q, dq=dq, ddq=ddq, payload_kg=payload,
                      joint_names=tuple(joint_names), meta=meta)


@dataclass(frozen=True)
class LimitUsage:
    """Peak usage of each limit by a trajectory (1.0 = at the limit).

    Attributes
    ----------
    position, speed, acceleration : ndarray, shape (n,)
        max over time of the position (distance from mid-range / half range), |dq| /
        speed limit and |ddq| / acceleration limit, per joint.
    """

    position: np.ndarray
    speed: np.ndarray
    acceleration: np.ndarray


def check_limits(trajectory: Trajectory, limits, *, rtol: float = 1e-9,
                 sample_offset: int = 0) -> LimitUsage:
    """Check a trajectory against joint position, speed and acceleration limits.

    Parameters
    ----------
    trajectory : Trajectory
    limits : robot.limits.JointLimits or RobotModel
        A RobotModel's ``limits`` are used.
    rtol : float
        Relative tolerance (rounding of limits written in files).
    sample_offset : int
        Added to the sample number in the error message (for a piece of a longer
        trajectory, e.g. from :func:`iter_trajectory_csv`).

    Returns
    -------
    LimitUsage

    Raises
    ------
    LimitError
        At the earliest violation: names the joint, the time, the limit and the value.
    ModelError
        If the joint counts differ.
    """
    limits = getattr(limits, "limits", limits)
    n = trajectory.n_joints
    if limits.n_joints != n:
        raise ModelError(f"trajectory has {n} joints, the limits are for {limits.n_joints}")
    t = np.asarray(trajectory.t, dtype=float)
    q = np.asarray(trajectory.q, dtype=float)
    dq = np.asarray(trajectory.dq, dtype=float)
    ddq = np.asarray(trajectory.ddq, dtype=float)
    span = np.where(np.isfinite(limits.upper - limits.lower), limits.upper - limits.lower, 0)
    tol = rtol * np.maximum(span, 1.0)
    checks = (
        ("position", "lower position limit", q < limits.lower - tol, q, limits.lower, "rad"),
        ("position", "upper position limit", q > limits.upper + tol, q, limits.upper, "rad"),
        ("speed", "speed limit", np.abs(dq) > limits.velocity * (1 + rtol), dq,
         limits.velocity, "rad/s"),
        ("acceleration", "acceleration limit", np.abs(ddq) > limits.acceleration * (1 + rtol),
         ddq, limits.acceleration, "rad/s^2"),
    )
    first = None
    for _kind, label, bad, values, lim, unit in checks:
        rows = np.flatnonzero(bad.any(axis=1))
        if rows.size and (first is None or rows[0] < first[0]):
            i = int(rows[0])
            j = int(np.argmax(bad[i]))
            first = (i, j, label, values[i, j], lim[j], unit)
    if first is not None:
        i, j, label, value, lim, unit = first
        pm = "+-" if label in ("speed limit", "acceleration limit") else ""
        raise LimitError(
            f"joint {limits.joint_label(j)} breaks its {label} {pm}{lim:g} {unit} at "
            f"t = {t[i]:.6g} s (data row {i + sample_offset + 1}): value {value:.6g} {unit}"
        )
    mid = 0.5 * (limits.lower + limits.upper)
    half = np.where(span > 0, 0.5 * span, np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        return LimitUsage(
            position=np.abs(q - mid).max(axis=0) / half,
            speed=np.abs(dq).max(axis=0) / limits.velocity,
            acceleration=np.abs(ddq).max(axis=0) / limits.acceleration,
        )
