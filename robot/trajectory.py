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
    groups = _joint_column_groups(cols, source)
    n = _joint_count(groups["q"], source, n_joints)
    for prefix in ("dq", "ddq"):
        _check_derivative_columns(prefix, groups[prefix], n, source)
    t = _time_column(df, source)
    q, dq, ddq = _joint_blocks(df, groups, n, source)
    meta = {"source": source}
    if dq is None or ddq is None:
        dq, ddq = _spline_derivatives(t, q, dq, ddq, source)
        meta["derivatives"] = DERIVATIVE_METHOD
    payload = _payload_column(df, source) if "payload_kg" in cols else None
    return Trajectory(t=t, q=q, dq=dq, ddq=ddq, payload_kg=payload,
                      joint_names=tuple(joint_names), meta=meta)


def _joint_column_groups(cols: list, source: str) -> dict[str, list[int]]:
    """Joint numbers of the q, dq and ddq columns, after checking for t, q and strays.

    Parameters
    ----------
    cols : list
        Column names of the table, in order.
    source : str
        Names the file in error messages.

    Returns
    -------
    dict of str to list of int
        ``{"q": [...], "dq": [...], "ddq": [...]}``, joint numbers in column order.
    """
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
    return groups


def _joint_count(numbers: list[int], source: str, n_joints: int | None) -> int:
    """Joint count n of the table: the q columns must be exactly q1..qn.

    Parameters
    ----------
    numbers : list of int
        Joint numbers of the q columns (not empty).
    source : str
        Names the file in error messages.
    n_joints : int, optional
        Expected joint count (the robot's); a different n is an error.

    Returns
    -------
    int
    """
    n = max(numbers)
    if sorted(numbers) != list(range(1, n + 1)):
        missing = sorted(set(range(1, n + 1)) - set(numbers))
        extra = sorted(i for i in set(numbers) if i < 1)
        parts = ([f"missing column(s) {', '.join(f'q{i}' for i in missing)}"] if missing else []) \
            + ([f"column(s) {', '.join(f'q{i}' for i in extra)} not allowed"] if extra else [])
        raise InputFileError(f"{source}: joint columns are numbered from 1 (q1..q{n}): "
                             + "; ".join(parts))
    if n_joints is not None and n != n_joints:
        raise InputFileError(
            f"{source}: wrong joint count: the file has {n} joint columns (q1..q{n}), the "
            f"robot has {n_joints}"
        )
    return n


def _check_derivative_columns(prefix: str, numbers: list[int], n: int, source: str) -> None:
    """Check that a derivative block (dq or ddq) is complete, 1..n, or absent.

    Parameters
    ----------
    prefix : {"dq", "ddq"}
        Column prefix.
    numbers : list of int
        Joint numbers of the columns with that prefix.
    n : int
        Joint count.
    source : str
        Names the file in error messages.
    """
    got = sorted(numbers)
    if got and got != list(range(1, n + 1)):
        missing = sorted(set(range(1, n + 1)) - set(got))
        extra = sorted(set(got) - set(range(1, n + 1)))
        raise InputFileError(
            f"{source}: {prefix} columns must be all of {prefix}1..{prefix}{n} or none"
            + (f"; missing {', '.join(f'{prefix}{i}' for i in missing)}" if missing else "")
            + (f"; extra {', '.join(f'{prefix}{i}' for i in extra)}" if extra else "")
        )


def _time_column(df: pd.DataFrame, source: str) -> np.ndarray:
    """The time column t, s, checked to be strictly increasing.

    Parameters
    ----------
    df : DataFrame
        The table (has a column t).
    source : str
        Names the file in error messages (which quote the 1-based file row, header = 1).

    Returns
    -------
    ndarray, shape (N,)
    """
    t = df["t"].to_numpy(dtype=float)
    if t.size > 1 and (np.diff(t) <= 0).any():
        i = int(np.argmax(np.diff(t) <= 0))
        raise InputFileError(
            f"{source}: time column 't' is not strictly increasing (row {i + 2}: "
            f"{float(t[i + 1])!r} after {float(t[i])!r})"
        )
    return t


def _joint_blocks(df: pd.DataFrame, groups: dict[str, list[int]], n: int,
                  source: str) -> tuple[np.ndarray | None, ...]:
    """The q, dq and ddq columns as (N, n) arrays, checked finite; None for an absent block.

    Parameters
    ----------
    df : DataFrame
        The table.
    groups : dict of str to list of int
        Joint numbers per prefix (from :func:`_joint_column_groups`; empty: absent).
    n : int
        Joint count.
    source : str
        Names the file in error messages.

    Returns
    -------
    q, dq, ddq : ndarray, shape (N, n), or None
        rad, rad/s, rad/s^2.
    """
    blocks = {prefix: df[[f"{prefix}{j}" for j in range(1, n + 1)]].to_numpy(dtype=float)
              if groups[prefix] else None for prefix in ("q", "dq", "ddq")}
    for name, arr in blocks.items():
        if arr is not None and not np.isfinite(arr).all():
            raise InputFileError(f"{source}: NaN or infinite value in the {name} columns")
    return blocks["q"], blocks["dq"], blocks["ddq"]


def _spline_derivatives(t: np.ndarray, q: np.ndarray, dq: np.ndarray | None,
                        ddq: np.ndarray | None, source: str) -> tuple[np.ndarray, np.ndarray]:
    """Fill in the missing dq and/or ddq by not-a-knot cubic splines (see DERIVATIVE_METHOD).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Time, s, N >= 4.
    q : ndarray, shape (N, n)
        Joint positions, rad.
    dq, ddq : ndarray, shape (N, n), or None
        Given velocities (rad/s) and accelerations (rad/s^2); None where missing.
    source : str
        Names the file in error messages.

    Returns
    -------
    dq, ddq : ndarray, shape (N, n)
        rad/s, rad/s^2; a given block is returned unchanged.
    """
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
    return dq, ddq


def _payload_column(df: pd.DataFrame, source: str) -> np.ndarray:
    """The payload_kg column, kg, checked finite and >= 0.

    Parameters
    ----------
    df : DataFrame
        The table (has a column payload_kg).
    source : str
        Names the file in error messages (which quote the 1-based data row).

    Returns
    -------
    ndarray, shape (N,)
    """
    payload = df["payload_kg"].to_numpy(dtype=float)
    if not np.isfinite(payload).all() or (payload < 0).any():
        i = int(np.argmax(~np.isfinite(payload) | (payload < 0)))
        raise InputFileError(
            f"{source}: payload_kg must be finite and >= 0 kg (row {i + 1}: {payload[i]!r})"
        )
    return payload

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
