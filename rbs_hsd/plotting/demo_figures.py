"""The demo's own figures: p_A of the compared settings on the cycle and after an isolated
step of its largest shock, and the passive trade-off with the LQG and no-damper points.

Inputs are :class:`hydraulics.simulate.SimResult` objects (SI); the figures show MPa, mm
and percent, and are built without ``pyplot`` (:class:`~rbs_hsd.plotting.common.
NotebookFigure`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from controllers.registry import style_of
from rbs_hsd.plotting.common import MM_PER_M, MPA_PER_PA, PERCENT, NotebookFigure

#: Line styles of the cases, drawn in this order: the controlled ones last and dashed, so
#: that one lying on another (the LQG held at the passive command) still shows.
_CASE_STYLES = {"none": ("-", 1.2), "passive": ("-", 1.6), "lqg": ("--", 1.0)}


def cases_pressure_figure(cases: Sequence, *, leg: int) -> NotebookFigure:
    """p_A over the cycle for each case ``(name, SimResult, u_V or NaN)``, and below each
    damped case's p_A minus the passive run's (a case on top of another is told apart
    there: its difference is zero)."""
    fig = NotebookFigure(figsize=(9, 6), layout="constrained")
    ax, dax = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    ref = next((sim for name, sim, _ in cases if name == "passive"), None)
    for i, (name, sim, u) in enumerate(cases):
        label = name if not np.isfinite(u) else f"{name} ({u:g} V)"
        ls, lw = _CASE_STYLES.get(name, ("-.", 1.0))
        color = style_of(name, i)[1]["color"]
        ax.plot(sim.t, sim.state("pA") * MPA_PER_PA, ls, label=label, lw=lw, color=color,
                zorder=2 + i)
        if ref is not None and name not in ("passive", "none"):
            diff = (sim.state("pA") - ref.state("pA")) * 1e-3
            worst = float(np.max(np.abs(diff)))
            dax.plot(sim.t, diff, ls, lw=lw, color=color,
                     label=f"{label} - passive (largest {worst:.3g} kPa)"
                     + (": the same run" if worst < 1e-3 else ""))
    ax.set_ylabel("p_A [MPa, gauge]")
    ax.set_title(f"Actuator pressure of leg {leg}: "
                 + ", ".join(style_of(n, i)[0] for i, (n, _, _) in enumerate(cases)))
    ax.legend(fontsize=8)
    dax.axhline(0.0, color="0.5", lw=0.8)
    dax.set_ylabel("difference [kPa]")
    dax.set_xlabel("t [s]")
    if dax.lines[1:]:
        dax.legend(fontsize=8)
    for a in (ax, dax):
        a.grid(alpha=0.3)
    return fig


def step_pressure_figure(step_runs: Mapping, *, leg: int, F_step: float, u_best: float,
                         start: float, horizon: float) -> NotebookFigure:
    """p_A and y - y(0) after an isolated step of ``F_step`` N, one line per setting."""
    fig = NotebookFigure(figsize=(9, 6), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    styles = {"none": "-", "passive": "--"}
    for i, (name, sim) in enumerate(step_runs.items()):
        label = f"{name} ({u_best:g} V)" if name == "passive" else name
        label += f": settles in {sim.metrics.settling_s:.2f} s"
        color = style_of(name, i)[1]["color"]
        ls = styles.get(name, "-")
        axes[0].plot(sim.t, sim.state("pA") * MPA_PER_PA, ls, lw=0.9, label=label, color=color)
        axes[1].plot(sim.t, MM_PER_M * (sim.state("y") - sim.state("y")[0]), ls, lw=0.9,
                     label=name, color=color)
    slowest = max(sim.metrics.settling_s for sim in step_runs.values())
    axes[1].set_xlim(0.0, min(horizon, start + 1.3 * slowest + 0.3))
    axes[0].set_ylabel("p_A [MPa, gauge]")
    axes[1].set_ylabel("y - y(0) [mm]")
    axes[1].set_xlabel("t [s]")
    axes[0].set_title(f"Leg {leg}: isolated step of the cycle's largest shock, {F_step:.0f} N "
                      "(settling: p_A within 2 % of its peak excursion)", fontsize=10)
    axes[0].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    return fig


def tradeoff_figure(passive_table: pd.DataFrame, points: Mapping) -> NotebookFigure:
    """delta_p against peak deflection: the passive curve and labelled points.

    Parameters
    ----------
    passive_table : DataFrame
        One row per fixed command: ``u_V`` (V), ``J_eval``, ``delta_p`` (1), ``peak_dy_m`` (m).
    points : mapping
        Controller name -> (SimResult, J_eval) drawn as single points in its registry style.
    """
    fig = NotebookFigure(figsize=(7.5, 5), layout="constrained")
    ax = fig.subplots()
    ax.plot(MM_PER_M * passive_table["peak_dy_m"], PERCENT * passive_table["delta_p"], "o-",
            ms=3, label="passive, one point per fixed command")
    for _, r in passive_table.iloc[[0, -1]].iterrows():
        ax.annotate(f"{r['u_V']:g} V", (MM_PER_M * r["peak_dy_m"], PERCENT * r["delta_p"]),
                    fontsize=8, xytext=(4, 2), textcoords="offset points")
    best = passive_table.loc[passive_table["J_eval"].idxmin()]
    ax.plot(MM_PER_M * best["peak_dy_m"], PERCENT * best["delta_p"], "o", ms=9, mfc="none",
            mec="k", label=f"passive, least J_eval ({best['u_V']:g} V, J_eval = {best['J_eval']:.4g})")
    far = {}
    for i, (name, (sim, J)) in enumerate(points.items()):
        label, style = style_of(name, i)
        x, y = MM_PER_M * sim.metrics.peak_dy_m, PERCENT * sim.metrics.delta_p
        if name == "none":       # far off the passive curve: in the inset, named here
            far[name] = (x, y, style, label)
            ax.plot([], [], ls="none", marker=style["marker"], color=style["color"],
                    label=f"{label} (J_eval = {J:.4g}; {x:.3g} mm, {y:.3g} %: inset)")
            continue
        # hollow and larger than the passive dots: a point on top of one stays visible
        ax.plot(x, y, ls="none", marker=style["marker"], ms=style["ms"] + 4, mfc="none",
                mew=1.5, color=style["color"], label=f"{label} (J_eval = {J:.4g})", zorder=5)
    if far:
        ins = ax.inset_axes((0.62, 0.56, 0.35, 0.36))   # the empty corner above the curve
        ins.plot(MM_PER_M * passive_table["peak_dy_m"], PERCENT * passive_table["delta_p"],
                 "o-", ms=2, lw=0.8)
        for x, y, style, _ in far.values():
            ins.plot(x, y, ls="none", marker=style["marker"], color=style["color"])
        ins.set_title("with no damper", fontsize=7)
        ins.tick_params(labelsize=6)
        ins.grid(alpha=0.3)
    ax.set_xlabel("peak position deviation |y - y(0)|max over the cycle [mm]")
    ax.set_ylabel("delta_p = (p_A,peak - p_set)/p_set [%]")
    ax.set_title("Bricklaying cycle: passive trade-off, LQG and no damper\n"
                 "(J_eval = the common cost of every case, docs/control.md; lower is better)",
                 fontsize=10)
    ax.legend(fontsize=8, loc="lower left")   # the curve falls from upper left to lower right
    ax.grid(alpha=0.3)
    return fig


__all__ = ["cases_pressure_figure", "step_pressure_figure", "tradeoff_figure"]
