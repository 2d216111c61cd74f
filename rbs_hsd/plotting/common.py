"""What every figure of :mod:`rbs_hsd.plotting` shares: display units, the figure class,
decoration with the file's provenance, envelope thinning of long series.

The figures are built without ``pyplot`` (:class:`NotebookFigure`), so they need no GUI
backend, leave no global state behind and display in Jupyter as the value of a cell.
Units are converted for display only (mm, MPa, L/min, kN, deg).
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from rbs_base.errors import InputFileError
from rbs_hsd.plotting.kinds import KINDS, missing_columns

# Display conversions (SI value * factor = displayed value).
MM_PER_M = 1e3
MPA_PER_PA = 1e-6
KN_PER_N = 1e-3
LPM_PER_M3S = 6e4  # m^3/s -> L/min: 1000 L/m^3 * 60 s/min
DEG_PER_RAD = 180.0 / math.pi
PERCENT = 100.0

#: Metric columns of the sweep runs (and a few likely extras); in a sweep table they
#: are the outputs, everything else that varies is an input.
KNOWN_METRICS = (
    "J", "J_eval", "J_design", "valve_jumps_per_s", "delta_p", "peak_pA", "peak_dy_m", "settling_s", "rms_y", "min_pB", "min_pA",
    "energy_J", "leveling_error_m", "peak_leg_force_N",
)
#: Sweep columns that are neither inputs nor metrics.
BOOKKEEPING = ("point", "run", "run_id", "index", "row", "id", "seed", "status", "error", "wall_s",
               "solver_wall_s")

_LEG_NAMES = {1: "left front", 2: "right front", 3: "left rear", 4: "right rear"}


def _leg_numbers(frame: pd.DataFrame, prefix: str) -> list[int]:
    """1..n for the columns prefix1..prefixn of a table (a platform on n legs)."""
    n = 0
    while f"{prefix}{n + 1}" in frame.columns:
        n += 1
    return list(range(1, n + 1))


def _leg_label(i: int, n: int) -> str:
    """'leg i (left front)' on the machine's four legs, 'leg i' on other platforms."""
    return f"leg {i} ({_LEG_NAMES[i]})" if n == 4 else f"leg {i}"
_FORCE_SCENARIO = re.compile(r"^force_(\d+(?:\.\d+)?)$")
_UNIT_SUFFIX = re.compile(r"_(N|V|Pa|m|s|J|kg|W|Hz)$")


def _as_frame(data: Any, kind: str) -> pd.DataFrame:
    """Accept a DataFrame, a :class:`robot.trajectory.Trajectory`, or a result object
    with ``to_frame()`` / ``to_dataframe()``; check the columns of ``kind``."""
    if isinstance(data, pd.DataFrame):
        frame = data
    elif hasattr(data, "q") and hasattr(data, "t") and hasattr(data, "dq"):
        frame = _trajectory_to_frame(data)
    elif hasattr(data, "to_frame"):
        frame = data.to_frame()
    elif hasattr(data, "to_dataframe"):
        frame = data.to_dataframe()
    else:
        raise TypeError(f"{kind} figure: expected a pandas DataFrame, got {type(data).__name__}")
    if KINDS[kind].required:
        miss = missing_columns(kind, frame.columns)
        if miss:
            raise InputFileError(
                f"{kind} figure needs column(s) {', '.join(miss)} ({KINDS[kind].summary}); "
                f"got {', '.join(map(str, frame.columns))}"
            )
    if len(frame) == 0:
        raise InputFileError(f"{kind} figure: the table has no rows")
    return frame


def _trajectory_to_frame(traj: Any) -> pd.DataFrame:
    q, dq, ddq = (np.asarray(a, dtype=float) for a in (traj.q, traj.dq, traj.ddq))
    cols: dict[str, np.ndarray] = {"t": np.asarray(traj.t, dtype=float)}
    for name, arr in (("q", q), ("dq", dq), ("ddq", ddq)):
        for j in range(arr.shape[1]):
            cols[f"{name}{j + 1}"] = arr[:, j]
    if getattr(traj, "payload_kg", None) is not None:
        cols["payload_kg"] = np.asarray(traj.payload_kg, dtype=float)
    return pd.DataFrame(cols)


class NotebookFigure(Figure):
    """A :class:`~matplotlib.figure.Figure` that Jupyter shows as a PNG even when
    ``pyplot`` (which installs IPython's figure display hook) was never imported."""

    def _repr_png_(self) -> bytes:
        buf = io.BytesIO()
        self.savefig(buf, format="png")
        return buf.getvalue()


def _figure(nrows: int, ncols: int = 1, *, figsize: tuple[float, float] | None,
            default: tuple[float, float], sharex: bool | str = True,
            sharey: bool | str = False) -> tuple[Figure, np.ndarray]:
    fig = NotebookFigure(figsize=figsize or default, layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, sharey=sharey, squeeze=False)
    return fig, axes


def _decorate(fig: Figure, *, title: str | None, sidecar: Mapping | None) -> None:
    if title:
        # wrapped to the figure's width (about 7.5 characters per inch at the title's
        # size), so that a long title is never cut at the edges
        import textwrap

        width = max(30, int(7.5 * fig.get_figwidth()))
        fig.suptitle("\n".join(textwrap.wrap(title, width)))
    if isinstance(sidecar, Mapping):
        # Provenance in the corner, so a PNG found later says what made it.
        bits = [str(sidecar.get("package", "rbs-hsd")), str(sidecar.get("version", ""))]
        commit = sidecar.get("git_commit")
        if commit:
            bits.append(f"commit {str(commit)[:12]}")
        if sidecar.get("created_utc"):
            bits.append(str(sidecar["created_utc"]))
        # A strip at the bottom is kept free of axes so the footer never covers a label.
        strip = (9.0 / 72.0) / fig.get_figheight()
        fig.get_layout_engine().set(rect=(0.0, strip, 1.0, 1.0 - strip))
        fig.text(0.995, 0.002, " ".join(b for b in bits if b), ha="right", va="bottom",
                 fontsize=6, color="0.5")


def _find_key(obj: Any, key: str) -> Any:
    """First value stored under ``key`` anywhere in a nested sidecar, or None."""
    if isinstance(obj, Mapping):
        if key in obj:
            return obj[key]
        for v in obj.values():
            found = _find_key(v, key)
            if found is not None:
                return found
    return None


def _col(frame: pd.DataFrame, name: str) -> np.ndarray:
    return frame[name].to_numpy(dtype=float)


#: Most points drawn per time-series line. About four per pixel column of a 9 inch
#: figure at 120 dpi: more cannot be seen, and a one-hour cycle at 1 kHz (3.6 million
#: samples) would otherwise take minutes to render.
MAX_LINE_POINTS = 8000


def envelope_indices(values: np.ndarray, *, max_points: int = MAX_LINE_POINTS) -> np.ndarray:
    """Indices of the samples to draw so that a long line keeps its envelope.

    The samples are cut into ``max_points // 2`` equal buckets and each bucket keeps
    its minimum and its maximum (and the first and last samples are kept), so peaks
    survive, unlike plain striding.

    Parameters
    ----------
    values : ndarray, shape (N,)
        The line's values.
    max_points : int
        Upper bound on the returned length, plus the two end points.

    Returns
    -------
    ndarray of int
        Increasing indices into ``values``; all of them when N <= ``max_points``.
    """
    n = len(values)
    if n <= max_points:
        return np.arange(n)
    size = -(-n // (max_points // 2))  # samples per bucket, rounded up
    padded = np.concatenate([values, np.full(-n % size, values[-1])]).reshape(-1, size)
    base = np.arange(padded.shape[0]) * size
    idx = np.concatenate([[0, n - 1], base + padded.argmin(axis=1), base + padded.argmax(axis=1)])
    return np.unique(np.minimum(idx, n - 1))


def _trace(ax, t: np.ndarray, values: np.ndarray, *fmt, **kwargs):
    """``ax.plot`` of one time series, thinned to its envelope when it is long."""
    keep = envelope_indices(np.asarray(values))
    return ax.plot(np.asarray(t)[keep], np.asarray(values)[keep], *fmt, **kwargs)
