"""Figures of the robot and load files: joint trajectory, base wrench, leg loads, profile."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from matplotlib.figure import Figure

from rbs_base.errors import InputFileError
from rbs_hsd.plotting.common import (
    DEG_PER_RAD,
    KN_PER_N,
    _as_frame,
    _col,
    _decorate,
    _figure,
    _leg_label,
    _leg_numbers,
    _trace,
)
from rbs_hsd.plotting.kinds import joint_count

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
        # beside the axes, so the legend never covers a curve (fz runs along the top)
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, borderaxespad=0.0)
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
        A 2 x 2 grid on the machine's four legs (front row legs 1, 2; rear row legs 3, 4;
        a platform of n legs: n panels, two per row), each with the leg force (kN,
        solid) and its static part W_i (kN, dashed).
    """
    frame = _as_frame(data, "legloads")
    t = _col(frame, "t")
    legs = _leg_numbers(frame, "leg")
    rows = (len(legs) + 1) // 2
    fig, axes = _figure(rows, 2, figsize=figsize, default=(10.0, 3.25 * rows), sharex=True,
                        sharey=True)
    for i in legs:
        ax = axes[(i - 1) // 2, (i - 1) % 2]
        _trace(ax, t, _col(frame, f"leg{i}") * KN_PER_N, lw=1.0, label=f"leg {i} = W{i} + F{i}")
        _trace(ax, t, _col(frame, f"W{i}") * KN_PER_N, "--", color="0.4", lw=1.0,
                label=f"W{i} (static)")
        ax.set_title(_leg_label(i, len(legs)), fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    if len(legs) % 2:
        axes[-1, 1].set_visible(False)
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
