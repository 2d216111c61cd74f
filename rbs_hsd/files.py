"""The project's domain files: trajectory CSVs and load-profile CSVs with their sidecars.

The domain objects give and take tables (:meth:`robot.trajectory.Trajectory.to_dataframe`,
:func:`robot.trajectory.trajectory_from_dataframe`, :meth:`loads.profiles.LoadProfile.
to_dataframe`, :meth:`loads.profiles.LoadProfile.from_dataframe`); this module reads and
writes the files, with the checks and one-line errors of :mod:`rbs_hsd.io` (every error
names the file) and atomic writes.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from hydraulics.params import HSDParams
from hydraulics.params_mapping import dumps_params, params_from_mapping
from loads.profiles import UNITS as PROFILE_UNITS
from loads.profiles import LoadProfile
from rbs_base.errors import InputFileError, ParameterError
from rbs_hsd.io import (
    atomic_text_file,
    check_unique_columns,
    content_hash,
    make_sidecar,
    read_csv_checked,
    write_csv,
    write_csv_chunks,
)
from robot.trajectory import (
    JOINT_COLUMN,
    Trajectory,
    trajectory_from_dataframe,
    trajectory_units,
)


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
    check_unique_columns(path)
    try:
        header = list(pd.read_csv(path, nrows=0).columns)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: not a readable CSV ({exc})") from exc
    kinds = {m.group(1) for m in map(JOINT_COLUMN.match, map(str, header)) if m}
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
                f"{float(t[i + 1])!r} after {float(t[i])!r})")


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


def write_profile(profile: LoadProfile, path: str | os.PathLike, *,
                  parameters: dict | None = None, **extra) -> Path:
    """Write a profile's columns t,W,F in round-trip precision with a JSON sidecar.

    Parameters
    ----------
    profile : LoadProfile
        t (s), W (N), F (N).
    path : path-like
        CSV file; the sidecar goes to ``<path>.json``.
    parameters : dict, optional
        Recorded in the sidecar; default ``profile.meta``.
    **extra
        Further sidecar entries (robot, platform, ...).

    Returns
    -------
    pathlib.Path
        The CSV path.
    """
    side = make_sidecar(kind="profile", units=PROFILE_UNITS,
                        parameters=profile.meta if parameters is None else parameters, **extra)
    return write_csv(path, profile.to_dataframe(), sidecar=side)


def read_profile(path: str | os.PathLike) -> LoadProfile:
    """Read a t,W,F CSV (W the same on every row).

    Raises
    ------
    InputFileError
        Naming the file: missing columns, NaN, non-increasing time, or a W that varies.
    """
    df = read_csv_checked(path, required=["t", "W", "F"])
    try:
        return LoadProfile.from_dataframe(df, source=str(path))
    except ParameterError as exc:
        raise InputFileError(str(exc)) from exc


def legloads_sidecar(*, loads, robot, platform, parameters: dict,
                     most_loaded_leg: int | None = None) -> dict:
    """Sidecar of a leg-loads CSV.

    Parameters
    ----------
    loads : loads.legloads.LegLoads
        Computed leg loads (or one piece of them); ``meta["g"]`` (m/s^2) and
        ``meta["static_wrench"]`` (N, N m) are recorded.
    robot : robot.model.RobotModel
        The robot (its ``describe()`` is recorded).
    platform : machine.platform.Platform
        The platform (every field, SI, via ``to_dict()``).
    parameters : dict
        Command parameters to record.
    most_loaded_leg : int, optional
        Leg 1..n to record instead of ``loads.most_loaded_leg`` (for loads written
        in pieces, where one piece does not know the whole file's peak).

    Returns
    -------
    dict
        Sidecar of kind ``"legloads"`` with the units of ``loads.legloads.leg_units``.
    """
    from loads.legloads import leg_units

    n = loads.n_legs
    legs = ("1 left front, 2 right front, 3 left rear, 4 right rear" if n == 4 and
            platform.pivots is None else f"1..{n} as the platform file's [[leg]] items")
    return make_sidecar(
        kind="legloads", units=leg_units(n), parameters=parameters, robot=robot.describe(),
        platform=platform.to_dict(), gravity_m_s2=loads.meta["g"],
        static_wrench=loads.meta["static_wrench"],
        static_wrench_units="fx, fy, fz N; mx, my, mz N m (platform on robot, root frame)",
        most_loaded_leg=loads.most_loaded_leg if most_loaded_leg is None else most_loaded_leg,
        assumption="legs carry only vertical components along their axes; horizontal "
                   "forces and yaw moment go to the anchoring",
        legs=f"{legs}; compression positive",
    )


def dump_params(params: HSDParams | None, path: str | os.PathLike) -> Path:
    """Write ``params`` to a TOML file, every value with its SI unit and source.

    The file is written to a temporary sibling and renamed, so a reader never sees
    a half-written file; missing parent directories are created.

    Parameters
    ----------
    params : HSDParams or None
        Parameters to write (SI, pressures gauge); None writes the defaults.
    path : str or os.PathLike
        Destination TOML file.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    with atomic_text_file(path) as fh:
        fh.write(dumps_params(params))
    return path


def load_params(path: str | os.PathLike) -> HSDParams:
    """Read a parameter TOML file (layout of :func:`hydraulics.params_mapping.dumps_params`); validated.

    Raises
    ------
    InputFileError
        Missing file, invalid TOML, unknown section/key (naming the file and key).
    ParameterError
        Non-physical values (naming the file and field).
    """
    path = Path(path)
    if not path.exists():
        raise InputFileError(f"{path}: parameter file not found")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: not valid TOML ({exc})") from exc
    return params_from_mapping(data, source=str(path))


__all__ = [
    "DEFAULT_CHUNK_ROWS",
    "dump_params",
    "iter_trajectory_csv",
    "legloads_sidecar",
    "load_params",
    "read_profile",
    "trajectory_from_csv",
    "trajectory_to_csv",
    "write_profile",
]


def leveling_sidecar(run, *, params, platform, robot, Q_static, coupling: str) -> dict:
    """The sidecar of a leveling (``rbs-hsd level``, the demo): the parameters, the
    platform and the robot with the hashes a run that starts from this leveled state checks
    (``parameters_sha256``, ``platform_sha256``), the settings, the static load and the
    summary."""
    from controllers.leveling import LEVELING_UNITS

    return make_sidecar(kind="leveling", units=LEVELING_UNITS, parameters=params.to_dict(),
                        platform=platform.to_dict(), robot=robot.describe(),
                        parameters_sha256=content_hash(params.to_dict()),
                        platform_sha256=content_hash(platform.to_dict()),
                        settings=run.settings, Q_static=list(map(float, Q_static)),
                        coupling=coupling, **run.summary)


def platform_run_sidecar(run, *, params, platform, robot, input: dict, scenario=None) -> dict:
    """The sidecar of a platform run (``rbs-hsd platform simulate``, the demo).

    Every parameter, the platform and robot, the mass properties (the moving body and the
    supported mass), the static leg forces, the solver, the tool error at each placement,
    the neglected coupling, lift-offs, the feet and the metrics.
    """
    from hydraulics.platform_sim import platform_metrics, platform_units

    return make_sidecar(
        kind="platform", units=platform_units(run.n_legs), parameters=params.to_dict(),
        platform=platform.to_dict(), robot=robot.describe(),
        input={**input, "precharge_per_leg_Pa": [leg.params.accumulator.p0
                                                  for leg in run.plant.legs]},
        scenario=scenario or {}, feet=None if run.feet is None else run.feet.to_dict(),
        lift_offs=run.lift_offs,
        mass_properties={"platform": run.mass.to_dict(),
                         "supported_mass_kg": run.mass.mass + robot.total_mass,
                         "coupling": run.coupling.get("mode", "one-way"),
                         "note": "the moving body is the platform's own masses; the robot "
                                 "acts through its base wrench (one-way coupling)"
                         if run.coupling.get("mode", "one-way") == "one-way" else
                                 "the moving body is the platform's own masses and the robot "
                                 "at its pose (two-way coupling: coupling.mass_matrix_t0, "
                                 "robot_mass_min/max); the robot's fixed-base reaction acts "
                                 "on it"},
        **run.static.to_dict(), solver=run.solver, solver_wall_s=run.solver_wall_s,
        placements=run.placements, coupling=run.coupling, warnings=run.warnings,
        metrics=platform_metrics(run))


def write_platform_run(run, path, *, sidecar) -> Path:
    """Write a platform run's table; the accumulator columns are empty without dampers."""
    empty = tuple(f"pacc{i}" for i in range(1, run.n_legs + 1)) if run.damper == "none" \
        else ()
    return write_csv(path, run.to_dataframe(), sidecar=sidecar, allow_empty=empty)
