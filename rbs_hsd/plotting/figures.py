"""One matplotlib figure per file kind, usable from notebooks and by ``rbs-hsd plot``.

Every function takes the table as a pandas DataFrame in the file's SI columns (see
:mod:`rbs_hsd.plotting.kinds`) and returns a :class:`matplotlib.figure.Figure`. The
figures are built without ``pyplot``, so they need no GUI backend, leave no global
state behind, and display in Jupyter as the value of a cell. Units are converted for
display only (mm, MPa, L/min, kN, deg); each axis label names its unit.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from controllers.registry import controller_names, style_of
from rbs_hsd.errors import InputFileError
from rbs_hsd.plotting.kinds import COLUMN_UNITS, KINDS, joint_count, missing_columns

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
    "J", "delta_p", "peak_pA", "peak_dy_m", "settling_s", "rms_y", "min_pB", "min_pA",
    "energy_J", "leveling_error_m", "peak_leg_force_N",
)
#: Sweep columns that are neither inputs nor metrics.
BOOKKEEPING = ("point", "run", "run_id", "index", "row", "id", "seed", "status", "error", "wall_s",
               "solver_wall_s")

_LEG_NAMES = {1: "left front", 2: "right front", 3: "left rear", 4: "right rear"}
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
        fig.suptitle(title)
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


# --------------------------------------------------------------------------- trajectory

def trajectory_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                      figsize: tuple[float, float] | None = None) -> Figure:
    """Joint positions, velocities and accelerations against time.

    Parameters
    ----------
    data : DataFrame or Trajectory
        Columns ``t`` (s), ``q1..qn`` (rad), optional ``dq1..dqn`` (rad/s),
        ``ddq1..ddqn`` (rad/s^2), ``payload_kg`` (kg); or a
        :class:`robot.trajectory.Trajectory`.
    sidecar : mapping, optional
        The file's sidecar (provenance footer).
    title : str, optional
        Figure title.
    figsize : (float, float), optional
        Size in inches.

    Returns
    -------
    Figure
        Three axes (q in deg, dq in deg/s, ddq in deg/s^2), one line per joint, plus a
        twin axis on the first with the payload (kg) when the table has ``payload_kg``.
        Derivatives missing from the table are drawn from a not-a-knot cubic spline
        of q (the method the trajectory reader states), and the axis title says so.
    """
    frame = _as_frame(data, "trajectory")
    n = joint_count(frame.columns)
    t = _col(frame, "t")
    q = frame[[f"q{j}" for j in range(1, n + 1)]].to_numpy(dtype=float)
    series = {"q": (q, "")}
    spline = None
    for order, name in ((1, "dq"), (2, "ddq")):
        if f"{name}1" in frame.columns:
            series[name] = (frame[[f"{name}{j}" for j in range(1, n + 1)]].to_numpy(float), "")
            continue
        if len(t) < 2:
            raise InputFileError("trajectory figure: derivatives of q need at least 2 samples")
        if spline is None:
            from scipy.interpolate import CubicSpline

            spline = CubicSpline(t, q, axis=0, bc_type="not-a-knot")
        series[name] = (spline(t, order), " (cubic spline of q; not in file)")

    fig, axes = _figure(3, figsize=figsize, default=(9.0, 8.0))
    labels = {"q": "q [deg]", "dq": "dq/dt [deg/s]", "ddq": "d²q/dt² [deg/s²]"}
    for ax, name in zip(axes[:, 0], ("q", "dq", "ddq"), strict=True):
        values, note = series[name]
        for j in range(n):
            _trace(ax, t, values[:, j] * DEG_PER_RAD, label=f"joint {j + 1}", lw=1.0)
        ax.set_ylabel(labels[name])
        if note:
            ax.set_title(note.strip(" ()"), fontsize=8, loc="right")
        ax.grid(True, alpha=0.3)
    handles, names = axes[0, 0].get_legend_handles_labels()
    if "payload_kg" in frame.columns:
        twin = axes[0, 0].twinx()
        _trace(twin, t, _col(frame, "payload_kg"), color="0.3", ls=":", lw=1.2,
                  drawstyle="steps-post", label="payload (right axis)")
        twin.set_ylabel("payload [kg]")
        more, more_names = twin.get_legend_handles_labels()
        handles, names = handles + more, names + more_names
    # one legend above the first axes, so it never covers the curves
    axes[0, 0].legend(handles, names, loc="lower left", bbox_to_anchor=(0.0, 1.0),
                      ncol=min(len(names), 7), fontsize=7, frameon=False)
    axes[-1, 0].set_xlabel("t [s]")
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


# --------------------------------------------------------------------------- base wrench

def basewrench_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                      figsize: tuple[float, float] | None = None) -> Figure:
    """Base reaction wrench against time: forces and moments.

    Parameters
    ----------
    data : DataFrame
        Columns ``t`` (s), ``fx, fy, fz`` (N), ``mx, my, mz`` (N m): the wrench the
        platform exerts on the robot base, in the root link's frame at its origin.
    sidecar, title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        Two axes: forces (N, three lines) and moments (N m, three lines).
    """
    frame = _as_frame(data, "basewrench")
    t = _col(frame, "t")
    fig, axes = _figure(2, figsize=figsize, default=(9.0, 6.0))
    for ax, names, unit in ((axes[0, 0], ("fx", "fy", "fz"), "N"),
                            (axes[1, 0], ("mx", "my", "mz"), "N m")):
        for c in names:
            _trace(ax, t, _col(frame, c), label=c, lw=1.0)
        ax.set_ylabel(f"{'force' if unit == 'N' else 'moment'} [{unit}]")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_title("base reaction wrench (platform on robot, root-link frame)",
                         fontsize=9)
    axes[-1, 0].set_xlabel("t [s]")
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


# --------------------------------------------------------------------------- leg loads

def legloads_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                    figsize: tuple[float, float] | None = None) -> Figure:
    """The four leg cylinder forces against time, laid out as the legs stand.

    Parameters
    ----------
    data : DataFrame
        Columns ``t`` (s), ``W1..W4`` (static), ``F1..F4`` (dynamic) and
        ``leg1..leg4`` = W_i + F_i, all in N along each cylinder axis, compression
        positive; legs 1 left front, 2 right front, 3 left rear, 4 right rear.
    sidecar, title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        A 2 x 2 grid (front row legs 1, 2; rear row legs 3, 4), each with the leg
        force (kN, solid) and its static part W_i (kN, dashed).
    """
    frame = _as_frame(data, "legloads")
    t = _col(frame, "t")
    fig, axes = _figure(2, 2, figsize=figsize, default=(10.0, 6.5), sharex=True, sharey=True)
    for i in range(1, 5):
        ax = axes[(i - 1) // 2, (i - 1) % 2]
        _trace(ax, t, _col(frame, f"leg{i}") * KN_PER_N, lw=1.0, label=f"leg {i} = W{i} + F{i}")
        _trace(ax, t, _col(frame, f"W{i}") * KN_PER_N, "--", color="0.4", lw=1.0,
                label=f"W{i} (static)")
        ax.set_title(f"leg {i} ({_LEG_NAMES[i]})", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    for ax in axes[:, 0]:
        ax.set_ylabel("cylinder force [kN]\n(compression +)")
    for ax in axes[-1, :]:
        ax.set_xlabel("t [s]")
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


# --------------------------------------------------------------------------- profile

def profile_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                   figsize: tuple[float, float] | None = None) -> Figure:
    """A one-actuator load profile: shock force F and total load F_L = W + F (Eq. 47).

    Parameters
    ----------
    data : DataFrame
        Columns ``t`` (s), ``W`` (static load, N) and ``F`` (shock force, N), both
        along the cylinder axis.
    sidecar, title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        Two axes: F (kN, one line); W + F (kN, solid) with W (kN, dashed).
    """
    frame = _as_frame(data, "profile")
    t, w, f = _col(frame, "t"), _col(frame, "W"), _col(frame, "F")
    fig, axes = _figure(2, figsize=figsize, default=(9.0, 5.5))
    _trace(axes[0, 0], t, f * KN_PER_N, lw=1.0, label="F (shock)")
    axes[0, 0].set_ylabel("F [kN]")
    _trace(axes[1, 0], t, (w + f) * KN_PER_N, lw=1.0, label="F_L = W + F")
    _trace(axes[1, 0], t, w * KN_PER_N, "--", color="0.4", lw=1.0, label="W (static)")
    axes[1, 0].set_ylabel("load [kN]")
    for ax in axes[:, 0]:
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


# --------------------------------------------------------------------------- frequency

def frequency_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                     figsize: tuple[float, float] | None = None) -> Figure:
    """Damping index D(omega) and the HAC impedance Z_a against omega/omega_n.

    Parameters
    ----------
    data : DataFrame
        Columns ``omega_rad_s`` (rad/s), ``ratio`` (omega/omega_n, 1), ``u_V`` (V),
        ``pA_Pa`` (Pa), ``Za_abs`` (Pa s/m^3), ``Za_arg_rad`` (rad), ``Zp_abs`` (1),
        ``D_dB`` (dB); one row per (frequency, u, p_A).
    sidecar : mapping, optional
        The sidecar; its ``inductance`` entry (physical or printed Eq. 3), when present,
        is named in the title because the two readings differ by tens of dB off
        resonance (docs/model.md §2).
    title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        Three axes with a log ratio axis: D (dB), one line per (u, p_A) in file
        order; |Z_a| (Pa s/m^3, log) and arg Z_a (deg), one line per distinct Z_a curve
        (Z_a does not depend on the valve, so equal curves are drawn once).
    """
    frame = _as_frame(data, "frequency")
    fig, axes = _figure(3, figsize=figsize, default=(9.0, 8.5))
    ax_d, ax_za, ax_ph = axes[:, 0]
    drawn_za: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for (u, pa), grp in frame.groupby(["u_V", "pA_Pa"], sort=False):
        grp = grp.sort_values("ratio")
        r = _col(grp, "ratio")
        ax_d.semilogx(r, _col(grp, "D_dB"), lw=1.2,
                      label=f"u = {u:g} V, p_A = {pa * MPA_PER_PA:g} MPa")
        za, arg = _col(grp, "Za_abs"), _col(grp, "Za_arg_rad")
        if any(len(r0) == len(r) and np.allclose(r0, r) and np.allclose(z0, za, rtol=1e-9)
               and np.allclose(a0, arg, atol=1e-12) for r0, z0, a0 in drawn_za):
            continue
        drawn_za.append((r, za, arg))
        lab = f"p_A = {pa * MPA_PER_PA:g} MPa, u = {u:g} V"
        ax_za.loglog(r, za, lw=1.2, label=lab)
        ax_ph.semilogx(r, arg * DEG_PER_RAD, lw=1.2, label=lab)
    ax_d.set_ylabel("D = 20 log10|Z_p| [dB]")
    ax_d.legend(fontsize=7, loc="best")
    ax_d.set_title("D = |p_A/p_c| grows as the valve closes; judge damping in the time "
                   "domain (delta_p, settling)", fontsize=8)
    ax_za.set_ylabel("|Z_a| [Pa s/m³]")
    ax_ph.set_ylabel("arg Z_a [deg]")
    if len(drawn_za) > 1:
        ax_za.legend(fontsize=7, loc="best")
    ax_ph.set_xlabel("ω/ω_n [1]")
    for ax in axes[:, 0]:
        ax.grid(True, which="both", alpha=0.3)
        ax.axvline(1.0, color="0.6", lw=0.8, ls=":")
    inductance = _find_key(sidecar, "inductance")
    head = title or ""
    if inductance is not None:
        head = f"{head}  (inductance: {inductance})".strip()
    _decorate(fig, title=head or None, sidecar=sidecar)
    return fig


# --------------------------------------------------------------------------- simulation

def _draw_time_domain(axes: Sequence, frame: pd.DataFrame, *, estimates: bool) -> None:
    t = _col(frame, "t")
    y = _col(frame, "y")
    y0 = y[0]
    ax_y, ax_v, ax_pa, ax_pb, ax_q, ax_f = axes[:6]
    _trace(ax_y, t, (y - y0) * MM_PER_M, lw=1.0, label="y")
    if estimates:
        _trace(ax_y, t, (_col(frame, "yhat") - y0) * MM_PER_M, "--", lw=1.0, label="ŷ (estimate)")
        ax_y.legend(loc="best", fontsize=7)
    ax_y.set_ylabel(f"y − y(0) [mm]\ny(0) = {y0 * MM_PER_M:.4g} mm")
    _trace(ax_v, t, _col(frame, "v") * MM_PER_M, lw=1.0)
    ax_v.set_ylabel("dy/dt [mm/s]")
    # The damper side (p_A, gas) and the rod side (p_B, p_L) get their own axes: p_A
    # moves by a few % of ~10 MPa (delta_p), invisible on a scale that also holds p_L.
    _trace(ax_pa, t, _col(frame, "pA") * MPA_PER_PA, lw=1.0, label="p_A")
    if estimates:
        _trace(ax_pa, t, _col(frame, "pAhat") * MPA_PER_PA, "--", lw=1.0,
               label="p̂_A (estimate)")
    _trace(ax_pa, t, _col(frame, "pacc") * MPA_PER_PA, "-.", lw=0.9, label="p_acc (gas)")
    ax_pa.set_ylabel("p_A, p_acc [MPa]")
    ax_pa.legend(loc="best", fontsize=7)
    _trace(ax_pb, t, _col(frame, "pB") * MPA_PER_PA, lw=1.0, label="p_B")
    _trace(ax_pb, t, _col(frame, "pL") * MPA_PER_PA, ":", lw=1.0,
           label="p_L = p_A − (A_B/A_A) p_B")
    ax_pb.set_ylabel("p_B, p_L [MPa]")
    ax_pb.legend(loc="best", fontsize=7)
    _trace(ax_q, t, _col(frame, "qc") * LPM_PER_M3S, lw=1.0)
    ax_q.set_ylabel("q_c (damper) [L/min]")
    _trace(ax_f, t, _col(frame, "F") * KN_PER_N, lw=1.0)
    ax_f.set_ylabel("F [kN]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")


def simulation_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                      figsize: tuple[float, float] | None = None) -> Figure:
    """A nonlinear actuator + damper run against time.

    Parameters
    ----------
    data : DataFrame or result with ``to_frame()``
        Columns ``t`` (s), ``y`` (shock displacement, m, positive pushing the piston
        in), ``v`` (m/s), ``pA, pB, pacc, pL`` (Pa gauge), ``qc`` (damper flow, m^3/s),
        ``F`` (shock force, N).
    sidecar, title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        Six axes: y − y(0) (mm), dy/dt (mm/s), p_A and p_acc (MPa), p_B and p_L
        (MPa), q_c (L/min), F (kN). Pressures are gauge.
    """
    frame = _as_frame(data, "simulation")
    fig, axes = _figure(6, figsize=figsize, default=(9.0, 11.5))
    _draw_time_domain(axes[:, 0], frame, estimates=False)
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


def lqg_run_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                   figsize: tuple[float, float] | None = None) -> Figure:
    """A closed-loop LQG run: the simulation panels, estimates and the valve command.

    Parameters
    ----------
    data : DataFrame or result with ``to_frame()``
        The :func:`simulation_figure` columns plus ``u`` (valve command, V),
        ``yhat`` (estimated y, m) and ``pAhat`` (estimated p_A, Pa gauge).
    sidecar, title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        Seven axes: those of :func:`simulation_figure` with ŷ and p̂_A dashed over
        the true y and p_A, and the valve command u (V, 0-10 V range shaded).
    """
    frame = _as_frame(data, "lqg_run")
    fig, axes = _figure(7, figsize=figsize, default=(9.0, 13.0))
    _draw_time_domain(axes[:6, 0], frame, estimates=True)
    ax_u = axes[6, 0]
    t = _col(frame, "t")
    _trace(ax_u, t, _col(frame, "u"), lw=1.0, drawstyle="steps-post")
    ax_u.axhspan(0.0, 10.0, color="0.9", zorder=0)
    ax_u.set_ylabel("valve command u [V]")
    ax_u.grid(True, alpha=0.3)
    axes[5, 0].set_xlabel("")
    ax_u.set_xlabel("t [s]")
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


# --------------------------------------------------------------------------- compare

def _feedback_controllers(frame: pd.DataFrame) -> list[str]:
    """The non-fixed controllers of a comparison frame: registry order, then the rest."""
    present = [c for c in dict.fromkeys(frame["controller"]) if c != "passive"]
    known = [c for c in controller_names() if c in present]
    return known + [c for c in present if c not in known]


def _passive_best(passive: pd.DataFrame) -> pd.DataFrame:
    """Per scenario, the passive row with the least J (the 'best fixed command')."""
    scored = passive[np.isfinite(passive["J"].to_numpy(float))]
    idx = scored.groupby("scenario", sort=False)["J"].idxmin()
    return scored.loc[idx]


def compare_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                   figsize: tuple[float, float] | None = None) -> Figure:
    """Controller comparison: delta_p against shock force, and the trade-off curve.

    Parameters
    ----------
    data : DataFrame
        One row per (scenario, controller, fixed command): ``scenario`` (``force_<N>``,
        ``irregular``, ``robot``), ``controller`` (``none``, ``passive``, ``lqg``),
        ``u_V`` (V, passive only), ``J`` (1), ``delta_p`` (1, Eq. 79 on p_A),
        ``peak_pA`` (Pa), ``peak_dy_m`` (m), ``settling_s`` (s), ``rms_y`` (m),
        ``min_pB`` (Pa), ``energy_J`` (J).
    sidecar, title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        First axes (when there are ``force_<N>`` scenarios), the Figure 22 analogue:
        delta_p (%) against shock force (N, log), one thin line per fixed command
        (coloured by u, with a colour bar), a bold line for the passive setting of
        least J, and lines for ``none`` and ``lqg``. Next (when there are other
        scenarios) grouped bars of delta_p for them. Last, the passive trade-off:
        delta_p (%) against peak position deviation (mm), one curve per scenario
        (one point per fixed command), the LQG point as a star and no damper as a
        cross, in the scenario's colour.
    """
    frame = _as_frame(data, "compare").copy()
    frame["scenario"] = frame["scenario"].astype(str)
    frame["controller"] = frame["controller"].astype(str)
    force = frame["scenario"].map(
        lambda s: float(m.group(1)) if (m := _FORCE_SCENARIO.match(s)) else np.nan)
    frame["force_N"] = force
    frame["u_V"] = pd.to_numeric(frame["u_V"], errors="coerce")  # empty for none / lqg
    shocks = frame[force.notna()]
    others = frame[force.isna()]
    panels = int(len(shocks) > 0) + int(len(others) > 0) + 1
    fig, axes = _figure(panels, figsize=figsize, default=(9.0, 3.6 * panels), sharex=False)
    axes = list(axes[:, 0])
    dp = "delta_p = (p_A,peak − p_set)/p_set [%]"

    if len(shocks):
        ax = axes.pop(0)
        passive = shocks[shocks["controller"] == "passive"]
        if len(passive):
            import matplotlib as mpl

            u_values = np.sort(passive["u_V"].unique())
            norm = mpl.colors.Normalize(vmin=u_values.min(), vmax=max(u_values.max(),
                                                                      u_values.min() + 1e-9))
            cmap = mpl.colormaps["viridis"]
            for u in u_values:
                g = passive[passive["u_V"] == u].sort_values("force_N")
                ax.plot(g["force_N"], g["delta_p"] * PERCENT, color=cmap(norm(u)), lw=0.7,
                        alpha=0.8)
            fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax,
                         label="passive u [V]")
            best = _passive_best(passive).sort_values("force_N")
            ax.plot(best["force_N"], best["delta_p"] * PERCENT, "o-", color="tab:blue", lw=2.0,
                    label="passive, least J")
        for i, ctrl in enumerate(_feedback_controllers(shocks)):
            g = shocks[shocks["controller"] == ctrl].sort_values("force_N")
            label, style = style_of(ctrl, i)
            ax.plot(g["force_N"], g["delta_p"] * PERCENT, lw=1.6, label=label, **style)
        ax.set_xscale("log")
        ax.set_xlabel("shock force (rectangular pulse) [N]")
        ax.set_ylabel(dp)
        ax.set_title("pressure rise against shock force (Figure 22 analogue)", fontsize=9)
        ax.legend(fontsize=7, loc="best")
        ax.grid(True, which="both", alpha=0.3)

    if len(others):
        ax = axes.pop(0)
        names = list(dict.fromkeys(others["scenario"]))
        ctrls = _feedback_controllers(others)
        cases = [("passive", "passive, least J")] + [(c, style_of(c, i)[0])
                                                     for i, c in enumerate(ctrls)]
        best = _passive_best(others[others["controller"] == "passive"])
        width = 0.8 / len(cases)
        for k, (ctrl, label) in enumerate(cases):
            rows = best if ctrl == "passive" else others[others["controller"] == ctrl]
            vals = [rows.loc[rows["scenario"] == s, "delta_p"] for s in names]
            vals = [float(v.iloc[0]) * PERCENT if len(v) else np.nan for v in vals]
            color = style_of(ctrl, k)[1]["color"]
            ax.bar(np.arange(len(names)) + (k - (len(cases) - 1) / 2) * width, vals, width,
                   label=label, color=color)
        ax.set_xticks(np.arange(len(names)), names)
        ax.set_ylabel(dp)
        ax.set_title("other load scenarios", fontsize=9)
        ax.legend(fontsize=7, loc="best")
        ax.grid(True, axis="y", alpha=0.3)

    ax = axes.pop(0)
    colors = [f"C{i}" for i in range(10)]
    scen_names = list(dict.fromkeys(frame["scenario"]))
    for i, s in enumerate(scen_names):
        c = colors[i % len(colors)]
        g = frame[frame["scenario"] == s]
        pas = g[g["controller"] == "passive"].sort_values("u_V")
        if len(pas):
            ax.plot(pas["peak_dy_m"].abs() * MM_PER_M, pas["delta_p"] * PERCENT, ".-", color=c,
                    lw=1.0, label=s)
            first, last = pas.iloc[0], pas.iloc[-1]
            for row in (first, last):
                ax.annotate(f"{float(row['u_V']):g} V",
                            (abs(row["peak_dy_m"]) * MM_PER_M, row["delta_p"] * PERCENT),
                            fontsize=6, color=c, xytext=(3, 3), textcoords="offset points")
        for j, ctrl in enumerate(_feedback_controllers(g)):
            r = g[g["controller"] == ctrl]
            style = style_of(ctrl, j)[1]
            ax.plot(r["peak_dy_m"].abs() * MM_PER_M, r["delta_p"] * PERCENT, ls="none",
                    marker=style["marker"], ms=style["ms"], color=c,
                    label=None if len(pas) else f"{s} ({ctrl})")
    x = frame["peak_dy_m"].abs().to_numpy(float)
    y = frame["delta_p"].to_numpy(float)
    if (x > 0).all() and (y > 0).all() and x.max() / x.min() > 20 and y.max() / y.min() > 20:
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel("peak position deviation |Δy|max [mm]")
    ax.set_ylabel(dp)
    ax.set_title("passive trade-off (one point per fixed command; ★ LQG, × no damper)",
                 fontsize=9)
    ax.legend(fontsize=7, loc="best", ncol=2)
    ax.grid(True, which="both", alpha=0.3)
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


# --------------------------------------------------------------------------- sweep

def _names_from_sidecar(sidecar: Mapping | None, key: str) -> list[str] | None:
    if not isinstance(sidecar, Mapping):
        return None
    for holder in (sidecar, sidecar.get("parameters")):
        if isinstance(holder, Mapping) and holder.get(key):
            v = holder[key]
            return [str(k) for k in (v.keys() if isinstance(v, Mapping) else v)]
    return None


def sweep_axes_names(frame: pd.DataFrame, *, sidecar: Mapping | None = None,
                     inputs: Sequence[str] | None = None,
                     metrics: Sequence[str] | None = None) -> tuple[list[str], list[str]]:
    """The varied inputs and the metric columns of a sweep table.

    Taken, in order of preference, from the arguments, from the sidecar's ``inputs`` /
    ``metrics`` entries (top level or under ``parameters``; lists of names or mappings
    keyed by name), else metrics = the :data:`KNOWN_METRICS` present and inputs =
    every other column that takes more than one value, bookkeeping columns
    (:data:`BOOKKEEPING`) excluded.

    Parameters
    ----------
    frame : pandas.DataFrame
        The sweep table, one row per run (SI columns).
    sidecar : Mapping, optional
        The table's sidecar.
    inputs : sequence of str, optional
        Names of the varied input columns; overrides the sidecar.
    metrics : sequence of str, optional
        Names of the metric columns; overrides the sidecar.

    Returns
    -------
    (list of str, list of str)
        Input column names and metric column names.

    Raises
    ------
    InputFileError
        When a named column is not in the table, or no input or no metric is found.
    """
    cols = [str(c) for c in frame.columns]
    metrics = list(metrics) if metrics is not None else _names_from_sidecar(sidecar, "metrics")
    if metrics is None:
        metrics = [c for c in KNOWN_METRICS if c in cols]
    inputs = list(inputs) if inputs is not None else _names_from_sidecar(sidecar, "inputs")
    if inputs is None:
        inputs = [c for c in cols if c not in metrics and c not in BOOKKEEPING
                  and frame[c].nunique(dropna=True) > 1]
    for role, names in (("input", inputs), ("metric", metrics)):
        absent = [c for c in names if c not in cols]
        if absent:
            raise InputFileError(f"sweep: {role} column(s) {', '.join(absent)} are not in the "
                                 f"table (columns: {', '.join(cols)})")
    if not inputs or not metrics:
        raise InputFileError(
            f"sweep: cannot tell varied inputs ({inputs or 'none found'}) from metrics "
            f"({metrics or 'none found'}); list them in the sidecar as 'inputs' and "
            f"'metrics' (columns: {', '.join(cols)})")
    return inputs, metrics


def _display(name: str, units: Mapping[str, str]) -> tuple[float, str]:
    """Display factor and axis label of a column from its SI unit."""
    unit = units.get(name, COLUMN_UNITS.get(name))
    if unit is None:
        # Column names like shock_force_N or u_V carry their SI unit as a suffix.
        m = _UNIT_SUFFIX.search(name)
        unit = m.group(1) if m else ""
    if name == "delta_p":
        return PERCENT, "delta_p [%]"
    table = {"Pa": (MPA_PER_PA, "MPa"), "m": (MM_PER_M, "mm"), "m^3/s": (LPM_PER_M3S, "L/min"),
             "m3/s": (LPM_PER_M3S, "L/min"), "rad": (DEG_PER_RAD, "deg")}
    factor, shown = table.get(unit, (1.0, unit))
    return factor, f"{name} [{shown}]" if shown and shown != "1" else name


def sweep_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                 figsize: tuple[float, float] | None = None,
                 inputs: Sequence[str] | None = None,
                 metrics: Sequence[str] | None = None) -> Figure:
    """Scatter of every metric against every varied input of a parameter sweep.

    Parameters
    ----------
    data : DataFrame
        One row per run: inputs and metrics, SI units (units from the sidecar's
        ``units`` entry when given). Non-numeric inputs (e.g. a motion profile name)
        are drawn as categories.
    sidecar, title, figsize
        As in :func:`trajectory_figure`.
    inputs, metrics : sequence of str, optional
        Columns to use; see :func:`sweep_axes_names` for the defaults.

    Returns
    -------
    Figure
        A grid of len(metrics) rows x len(inputs) columns, one scatter each; rows
        share the metric axis.
    """
    frame = _as_frame(data, "sweep")
    ins, mets = sweep_axes_names(frame, sidecar=sidecar, inputs=inputs, metrics=metrics)
    units = sidecar.get("units", {}) if isinstance(sidecar, Mapping) else {}
    units = units if isinstance(units, Mapping) else {}
    ni, nm = len(ins), len(mets)
    fig, axes = _figure(nm, ni, figsize=figsize,
                        default=(min(2.8 * ni + 1.0, 20.0), min(2.2 * nm + 1.0, 20.0)),
                        sharex="col", sharey="row")
    for j, cin in enumerate(ins):
        col = frame[cin]
        if pd.api.types.is_numeric_dtype(col):
            fx, xlabel = _display(cin, units)
            xs = col.to_numpy(float) * fx
            ticks = None
        else:
            cats = list(dict.fromkeys(col.astype(str)))
            xs = col.astype(str).map({c: k for k, c in enumerate(cats)}).to_numpy(float)
            xlabel, ticks = cin, cats
        for i, met in enumerate(mets):
            ax = axes[i, j]
            fy, ylabel = _display(met, units)
            ax.scatter(xs, pd.to_numeric(frame[met], errors="coerce").to_numpy(float) * fy,
                       s=10, alpha=0.7)
            ax.grid(True, alpha=0.3)
            if j == 0:
                ax.set_ylabel(ylabel, fontsize=8)
            if i == nm - 1:
                ax.set_xlabel(xlabel, fontsize=8)
                if ticks is not None:
                    ax.set_xticks(np.arange(len(ticks)), ticks, rotation=30, fontsize=7)
    _decorate(fig, title=title or f"sweep: {len(frame)} runs", sidecar=sidecar)
    return fig


#: kind -> figure function.
def demo_summary_figure(data: Any, *, sidecar: Mapping | None = None,
                        title: str | None = None,
                        figsize: tuple[float, float] | None = None) -> Figure:
    """The demo's summary: one bar panel per figure of merit, one bar per case.

    Parameters
    ----------
    data : DataFrame
        ``rbs-hsd demo``'s ``summary.csv``: ``case`` (none, passive, lqg), ``u_V`` (V),
        ``peak_pA_MPa`` (MPa), ``delta_p`` (1), ``settling_shock_s`` and
        ``settling_cycle_s`` (s, when present), ``leveling_error_mm`` (mm),
        ``min_pB_MPa`` (MPa), ``energy_J`` (J), ``J`` (1, LQR cost).
    sidecar, title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        Bars of delta_p (%), settling after the isolated step (s), leveling error (mm),
        minimum p_B (MPa), dissipated energy (J) and J (log scale), each bar labelled.
    """
    frame = _as_frame(data, "demo_summary")
    panels = [("delta_p", "delta_p on p_A [%]", PERCENT),
              ("settling_shock_s", "settling after the step [s]", 1.0),
              ("leveling_error_mm", "leveling error [mm]", 1.0),
              ("min_pB_MPa", "min p_B [MPa]", 1.0),
              ("energy_J", "dissipated energy [J]", 1.0),
              ("J", "J (LQR cost) [-]", 1.0)]
    panels = [p for p in panels if p[0] in frame.columns]
    ncols = 3
    nrows = math.ceil(len(panels) / ncols)
    fig, axes = _figure(nrows, ncols, figsize=figsize, default=(10.0, 3.0 * nrows + 0.6),
                        sharex=False)
    cases = [str(c) for c in frame["case"]]
    u = pd.to_numeric(frame.get("u_V", pd.Series([np.nan] * len(frame))), errors="coerce")
    labels = [f"{c}\n({v:g} V)" if np.isfinite(v) else c for c, v in zip(cases, u, strict=True)]
    colors = [style_of(c, i)[1]["color"] for i, c in enumerate(cases)]
    flat = list(axes.ravel())
    for ax, (col, label, scale) in zip(flat, panels, strict=False):
        vals = pd.to_numeric(frame[col], errors="coerce").to_numpy(float) * scale
        bars = ax.bar(range(len(cases)), vals, color=colors)
        ax.bar_label(bars, labels=[f"{v:.3g}" for v in vals], fontsize=7)
        ax.set_xticks(range(len(cases)), labels, fontsize=8)
        ax.set_title(label, fontsize=9)
        if col == "J" and np.all(vals > 0):
            ax.set_yscale("log")
        ax.grid(True, axis="y", alpha=0.3)
    for ax in flat[len(panels):]:
        ax.set_visible(False)
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


def sensitivity_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                       figsize: tuple[float, float] | None = None) -> Figure:
    """Tornado chart of a sensitivity table (``rbs-hsd sweep --sensitivity``).

    Parameters
    ----------
    data : DataFrame
        The table of :func:`rbs_hsd.sweep.sensitivity.sensitivity`: parameter, unit,
        low, high (parameter unit), metric, metric_unit, baseline (metric unit),
        change_low, change_high (1, relative to the baseline), swing (1).
    sidecar, title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        :func:`rbs_hsd.sweep.sensitivity.tornado_figure` of the table.
    """
    from rbs_hsd.sweep.sensitivity import tornado_figure

    frame = _as_frame(data, "sensitivity")
    fig = tornado_figure(frame, title=None, figsize=figsize)
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


FIGURES: dict[str, Callable[..., Figure]] = {
    "trajectory": trajectory_figure,
    "basewrench": basewrench_figure,
    "legloads": legloads_figure,
    "profile": profile_figure,
    "frequency": frequency_figure,
    "simulation": simulation_figure,
    "lqg_run": lqg_run_figure,
    "compare": compare_figure,
    "demo_summary": demo_summary_figure,
    "sensitivity": sensitivity_figure,
    "sweep": sweep_figure,
}


def figure_for(kind: str, data: Any, *, sidecar: Mapping | None = None,
               title: str | None = None) -> Figure:
    """Draw ``data`` as a file of ``kind`` (one of :data:`FIGURES`).

    Parameters
    ----------
    kind : str
        File kind, a key of :data:`FIGURES` (``"trajectory"``, ``"simulation"``, ...).
    data : DataFrame or result object
        The table in the kind's SI columns (:mod:`rbs_hsd.plotting.kinds`), or an
        object the kind's figure function accepts (a Trajectory, or anything with
        ``to_frame()`` / ``to_dataframe()``).
    sidecar : Mapping, optional
        The file's sidecar (provenance footer, units, sweep axes).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Axes in display units (mm, MPa, L/min, kN, deg), each label naming its unit.

    Raises
    ------
    InputFileError
        For an unknown kind (the message lists the known ones), or a table that lacks
        the kind's columns or has no rows.
    TypeError
        ``data`` is neither a DataFrame nor a convertible object.
    """
    if kind not in FIGURES:
        raise InputFileError(f"unknown kind {kind!r}; known kinds: {', '.join(FIGURES)}")
    return FIGURES[kind](data, sidecar=sidecar, title=title)
