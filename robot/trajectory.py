"""Joint trajectories: the :class:`Trajectory` container shared by every generator
(Fourier excitation, bricklaying cycles, CSV files) and consumer (base wrench, leg loads).

Arrays are shaped (time, joint). SI units: t in s, q in rad, dq in rad/s, ddq in rad/s^2,
payload_kg in kg (mass held at the tool frame at each sample; None means no payload).

Also here: the trajectory CSV format (:func:`trajectory_from_csv`,
:func:`trajectory_to_csv`) and the limit check (:func:`check_limits`).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterator

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline

from rbs_hsd.errors import InputFileError, LimitError, ModelError, ParameterError
from rbs_hsd.io import make_sidecar, read_csv_checked, write_csv_chunks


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


_JOINT_COL = re.compile(r"^(q|dq|ddq)(\d+)$")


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
        m = _JOINT_COL.match(str(c))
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
        raise InputFileError(
            f"{source}: missing column(s) {', '.join(f'q{i}' for i in missing)}"
        )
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
            f"{t[i + 1]!r} after {t[i]!r})"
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


def trajectory_from_csv(
    path: str | os.PathLike, *, n_joints: int | None = None,
    joint_names: tuple[str, ...] = (),
) -> Trajectory:
    """Read a trajectory file.

    Format (CSV, header row): ``t`` in s (strictly increasing), ``q1..qn`` in rad,
    optional ``dq1..dqn`` in rad/s and ``ddq1..ddqn`` in rad/s^2, optional
    ``payload_kg`` in kg (mass held at the tool frame). Missing derivatives are
    computed as :data:`DERIVATIVE_METHOD` says.

    Parameters
    ----------
    path : path-like
    n_joints : int, optional
        Expected number of joints (the robot's); a different count is an error.
    joint_names : tuple of str, optional
        Stored on the trajectory.

    Raises
    ------
    InputFileError
        Naming the file: not found, unreadable, missing columns, NaN, non-increasing
        time, wrong joint count, negative payload.
    """
    df = read_csv_checked(path, required=["t"])
    return trajectory_from_dataframe(df, source=str(path), n_joints=n_joints,
                                     joint_names=joint_names)


#: Rows per chunk of :func:`iter_trajectory_csv` (1e5 rows of a 6-joint file: ~15 MB).
DEFAULT_CHUNK_ROWS = 100_000


def iter_trajectory_csv(
    path: str | os.PathLike, *, n_joints: int | None = None,
    joint_names: tuple[str, ...] = (), chunk: int = DEFAULT_CHUNK_ROWS,
) -> Iterator[Trajectory]:
    """Read a trajectory file chunk by chunk (bounded memory for long files).

    Same format and checks as :func:`trajectory_from_csv`, with row numbers counted over
    the whole file and time checked to increase across chunk boundaries. A file without
    ``dq*`` / ``ddq*`` columns is read whole and yielded as one chunk, because the
    cubic spline that computes the derivatives (:data:`DERIVATIVE_METHOD`) is global.

    Parameters
    ----------
    path : path-like
    n_joints : int, optional
        Expected number of joints.
    joint_names : tuple of str, optional
    chunk : int
        Rows per chunk.

    Yields
    ------
    Trajectory
        Consecutive pieces; ``meta["first_row"]`` is the index of the piece's first
        sample in the file (0-based).

    Raises
    ------
    InputFileError
        As :func:`trajectory_from_csv`; raised when the bad chunk is reached.
    """
    path = Path(path)
    if isinstance(chunk, bool) or not (isinstance(chunk, (int, np.integer)) and chunk >= 1):
        raise ParameterError(f"chunk = {chunk!r} must be an integer >= 1 row")
    if not path.exists():
        raise InputFileError(f"{path}: file not found")
    try:
        header = list(pd.read_csv(path, nrows=0).columns)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: not a readable CSV ({exc})") from exc
    kinds = {m.group(1) for m in map(_JOINT_COL.match, map(str, header)) if m}
    if not {"dq", "ddq"} <= kinds:
        whole = trajectory_from_csv(path, n_joints=n_joints, joint_names=joint_names)
        yield replace(whole, meta={**whole.meta, "first_row": 0})
        return
    first, t_prev = 0, None
    try:
        reader = pd.read_csv(path, chunksize=int(chunk))
        for df in reader:
            if len(df) == 0:  # a header without rows
                continue
            _check_chunk(df, path=path, first=first, t_prev=t_prev)
            tr = trajectory_from_dataframe(df, source=str(path), n_joints=n_joints,
                                           joint_names=joint_names)
            yield replace(tr, meta={**tr.meta, "first_row": first})
            first += len(df)
            t_prev = float(tr.t[-1])
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: not a readable CSV ({exc})") from exc
    if first == 0:
        raise InputFileError(f"{path}: no data rows")


def _check_chunk(df: pd.DataFrame, *, path: Path, first: int, t_prev: float | None) -> None:
    """The checks of :func:`rbs_hsd.io.read_csv_checked` on rows first.. of a file."""
    nonnum = [c for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])]
    if nonnum:
        raise InputFileError(f"{path}: non-numeric values in column(s) {', '.join(nonnum)}")
    na = df.isna().to_numpy()
    if na.any():
        cols = df.columns[na.any(axis=0)].tolist()
        row = first + int(np.argmax(na.any(axis=1)))
        raise InputFileError(f"{path}: NaN or empty value in column(s) {cols} "
                             f"(first at data row {row + 1})")
    values = df.to_numpy(dtype=float)
    if not np.isfinite(values).all():
        raise InputFileError(f"{path}: infinite value")
    if "t" in df.columns:
        t = df["t"].to_numpy(dtype=float)
        if t_prev is not None:
            t = np.concatenate([[t_prev], t])
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            i = int(bad[0])  # index into t; the later sample is data row first + i (+1)
            row = first + i + (0 if t_prev is not None else 1)
            raise InputFileError(
                f"{path}: time column 't' is not strictly increasing (row {row + 1}: "
                f"{t[i + 1]!r} after {t[i]!r})")


def trajectory_to_csv(
    traj: Trajectory, path: str | os.PathLike, *, parameters: dict | None = None,
    chunk: int = DEFAULT_CHUNK_ROWS, **extra
) -> Path:
    """Write a trajectory file (all columns, see :meth:`Trajectory.to_dataframe`) and its
    JSON sidecar (kind "trajectory", units, ``traj.meta`` as parameters unless given,
    plus ``extra`` top-level entries). Atomic: no partial file on failure.

    The rows are formatted ``chunk`` samples at a time (same bytes as one table), so a
    long trajectory needs no whole-file text in memory.

    Parameters
    ----------
    traj : Trajectory
        t (s), q (rad), dq (rad/s), ddq (rad/s^2), optional payload_kg (kg).
    path : str or os.PathLike
        Output CSV; the sidecar goes to ``<path>.json``.
    parameters : dict, optional
        Parameters recorded in the sidecar (default ``traj.meta``).
    chunk : int
        Rows formatted at a time (>= 1).
    **extra
        Further top-level sidecar entries.

    Returns
    -------
    pathlib.Path
        The CSV path.

    Raises
    ------
    ParameterError
        ``chunk`` not an integer >= 1.
    """
    if isinstance(chunk, bool) or not (isinstance(chunk, (int, np.integer)) and chunk >= 1):
        raise ParameterError(f"chunk = {chunk!r} must be an integer >= 1 row")
    side = make_sidecar(
        kind="trajectory",
        units=trajectory_units(traj.n_joints, payload=traj.payload_kg is not None),
        parameters=traj.meta if parameters is None else parameters,
        joint_names=list(traj.joint_names), **extra,
    )
    n = traj.n_samples

    def frames():
        for lo in range(0, max(n, 1), int(chunk)):
            sl = slice(lo, min(n, lo + int(chunk)))
            yield replace(traj, t=traj.t[sl], q=traj.q[sl], dq=traj.dq[sl], ddq=traj.ddq[sl],
                          payload_kg=None if traj.payload_kg is None
                          else traj.payload_kg[sl]).to_dataframe()

    return write_csv_chunks(path, frames(), sidecar=side)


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
            f"t = {t[i]:.6g} s (sample {i + sample_offset}): value {value:.6g} {unit}"
        )
    mid = 0.5 * (limits.lower + limits.upper)
    half = np.where(span > 0, 0.5 * span, np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        return LimitUsage(
            position=np.abs(q - mid).max(axis=0) / half,
            speed=np.abs(dq).max(axis=0) / limits.velocity,
            acceleration=np.abs(ddq).max(axis=0) / limits.acceleration,
        )
