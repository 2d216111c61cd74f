"""Figures that compare settings and controllers: the comparison table and the demo summary."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from controllers.registry import controller_names, style_of
from rbs_hsd.plotting.common import (
    _FORCE_SCENARIO,
    MM_PER_M,
    PERCENT,
    _as_frame,
    _decorate,
    _figure,
)

# --------------------------------------------------------------------------- compare

def _feedback_controllers(frame: pd.DataFrame) -> list[str]:
    """The non-fixed controllers of a comparison frame: registry order, then the rest."""
    present = [c for c in dict.fromkeys(frame["controller"]) if c != "passive"]
    known = [c for c in controller_names() if c in present]
    return known + [c for c in present if c not in known]


def _passive_best(passive: pd.DataFrame) -> pd.DataFrame:
    """Per scenario, the passive row with the least J_eval (the 'best fixed command')."""
    scored = passive[np.isfinite(passive["J_eval"].to_numpy(float))]
    idx = scored.groupby("scenario", sort=False)["J_eval"].idxmin()
    return scored.loc[idx]


def envelope_excess(passive: pd.DataFrame, dy: float, dp: float) -> float:
    """How far a point (peak |dy| m, delta_p) lies above the passive envelope, relative.

    The envelope is the lower boundary of the passive points in the (peak |dy|,
    delta_p) plane (the least delta_p reached at or below each deflection), linear in
    between; the result is dp / envelope(dy) - 1 (0 on it, < 0 below it: a setting no
    fixed command reaches), NaN outside the passive deflection range.
    """
    x = passive["peak_dy_m"].abs().to_numpy(float)
    y = passive["delta_p"].to_numpy(float)
    order = np.argsort(x)
    x, y = x[order], np.minimum.accumulate(y[order])
    if not (x[0] <= abs(dy) <= x[-1]):
        return float("nan")
    return float(dp / np.interp(abs(dy), x, y) - 1.0)


_DP_LABEL = "delta_p = (p_A,peak − p_set)/p_set [%]"
"""Y-axis label of the delta_p panels (delta_p is stored as a fraction, drawn in %)."""


def _compare_frame(data: Any) -> pd.DataFrame:
    """A copy of the comparison table with text keys, ``force_N`` (N) and numeric ``u_V``.

    ``force_N`` is the pulse force of a ``force_<N>`` scenario and NaN for the others;
    ``u_V`` (V) is NaN where it is empty (no damper, feedback controllers).
    """
    frame = _as_frame(data, "compare").copy()
    frame["scenario"] = frame["scenario"].astype(str)
    frame["controller"] = frame["controller"].astype(str)
    frame["force_N"] = frame["scenario"].map(
        lambda s: float(m.group(1)) if (m := _FORCE_SCENARIO.match(s)) else np.nan)
    frame["u_V"] = pd.to_numeric(frame["u_V"], errors="coerce")  # empty for none / lqg
    return frame


def _passive_force_lines(fig: Figure, ax: Any, passive: pd.DataFrame) -> None:
    """Delta_p (%) against force (N), one thin line per fixed command, and the best one.

    The lines are coloured by the command u (V, with a colour bar); the bold line joins,
    per scenario, the passive row of least J_eval (:func:`_passive_best`).
    """
    import matplotlib as mpl

    u_values = np.sort(passive["u_V"].unique())
    norm = mpl.colors.Normalize(vmin=u_values.min(), vmax=max(u_values.max(),
                                                              u_values.min() + 1e-9))
    cmap = mpl.colormaps["viridis"]
    for u in u_values:
        g = passive[passive["u_V"] == u].sort_values("force_N")
        ax.plot(g["force_N"], g["delta_p"] * PERCENT, color=cmap(norm(u)), lw=0.7,
                alpha=0.8, marker=".", ms=4)   # a point per force: one force is a dot
    fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax,
                 label="passive u [V]")
    best = _passive_best(passive).sort_values("force_N")
    ax.plot(best["force_N"], best["delta_p"] * PERCENT, "o-", color="tab:blue", lw=2.0,
            label="passive, least J_eval")


def _force_panel(fig: Figure, ax: Any, shocks: pd.DataFrame) -> None:
    """The Figure 22 analogue: delta_p (%) against shock force (N, log) per controller.

    The fixed commands (:func:`_passive_force_lines`), then one line per other
    controller in its registry style.
    """
    passive = shocks[shocks["controller"] == "passive"]
    if len(passive):
        _passive_force_lines(fig, ax, passive)
    for i, ctrl in enumerate(_feedback_controllers(shocks)):
        g = shocks[shocks["controller"] == ctrl].sort_values("force_N")
        label, style = style_of(ctrl, i)
        ax.plot(g["force_N"], g["delta_p"] * PERCENT, lw=1.6, label=label, **style)
    ax.set_xscale("log")
    ax.set_xlabel("shock force (rectangular pulse) [N]")
    ax.set_ylabel(_DP_LABEL)
    ax.set_title("pressure rise against shock force (Figure 22 analogue)", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, which="both", alpha=0.3)


def _scenario_bars(ax: Any, others: pd.DataFrame, *, with_pulses: bool) -> None:
    """Grouped bars of delta_p (%) for the scenarios that are not pulses.

    Per scenario one bar for the passive setting of least J_eval and one per other
    controller; ``with_pulses`` (a force panel above) only changes the title.
    """
    names = list(dict.fromkeys(others["scenario"]))
    ctrls = _feedback_controllers(others)
    cases = [("passive", "passive, least J_eval")] + [(c, style_of(c, i)[0])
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
    ax.set_ylabel(_DP_LABEL)
    ax.set_title("delta_p per load scenario" if not with_pulses else
                 "other load scenarios (not pulses)", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, axis="y", alpha=0.3)


def _passive_curve(ax: Any, pas: pd.DataFrame, scenario: str, color: str) -> None:
    """One scenario's passive points, delta_p (%) against peak |dy| (mm), and envelope.

    The points are joined in the order of u (the first and last labelled with their
    command, V); the envelope (dashed) is the least delta_p reached at or below each
    deflection (:func:`envelope_excess`).
    """
    ax.plot(pas["peak_dy_m"].abs() * MM_PER_M, pas["delta_p"] * PERCENT, "o-", ms=3,
            color=color, lw=1.0, label=scenario)
    first, last = pas.iloc[0], pas.iloc[-1]
    for row in (first, last):
        ax.annotate(f"{float(row['u_V']):g} V",
                    (abs(row["peak_dy_m"]) * MM_PER_M, row["delta_p"] * PERCENT),
                    fontsize=6, color=color, xytext=(3, 3), textcoords="offset points")
    env = pas.assign(a=pas["peak_dy_m"].abs()).sort_values("a")
    ax.plot(env["a"] * MM_PER_M, np.minimum.accumulate(env["delta_p"].to_numpy(float))
            * PERCENT, "--", color=color, lw=0.7, alpha=0.6)


def _controller_points(ax: Any, g: pd.DataFrame, pas: pd.DataFrame, scenario: str,
                       color: str) -> None:
    """One scenario's other controllers as markers, labelled with their envelope excess.

    The label is :func:`envelope_excess` in % (only where the scenario has passive
    points and the excess is finite); without passive points the markers go in the
    legend instead.
    """
    for j, ctrl in enumerate(_feedback_controllers(g)):
        r = g[g["controller"] == ctrl]
        style = style_of(ctrl, j)[1]
        ax.plot(r["peak_dy_m"].abs() * MM_PER_M, r["delta_p"] * PERCENT, ls="none",
                marker=style["marker"], ms=style["ms"], color=color,
                label=None if len(pas) else f"{scenario} ({ctrl})")
        if len(pas) and len(r):
            ex = envelope_excess(pas, float(r["peak_dy_m"].iloc[0]),
                                 float(r["delta_p"].iloc[0]))
            if np.isfinite(ex):
                ax.annotate(f"{ex * 100:+.0f} %", (abs(float(r["peak_dy_m"].iloc[0])) *
                            MM_PER_M, float(r["delta_p"].iloc[0]) * PERCENT), fontsize=6,
                            color=color, xytext=(4, -8), textcoords="offset points")


def _tradeoff_axes(ax: Any, frame: pd.DataFrame) -> None:
    """Scales, labels, title and legend of the trade-off panel.

    Both axes are logarithmic when every point is positive and both span more than a
    factor of 20; the title names each controller's marker.
    """
    import textwrap

    x = frame["peak_dy_m"].abs().to_numpy(float)
    y = frame["delta_p"].to_numpy(float)
    if (x > 0).all() and (y > 0).all() and x.max() / x.min() > 20 and y.max() / y.min() > 20:
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel("peak position deviation |Δy|max [mm]")
    ax.set_ylabel(_DP_LABEL)
    marks = ", ".join(f"{style_of(c, j)[1]['marker']} {style_of(c, j)[0]}"
                      for j, c in enumerate(_feedback_controllers(frame)))
    ax.set_title("\n".join(textwrap.wrap(
        "trade-off: passive curves (dashed: envelope), " + marks +
        "; labels: delta_p above the envelope at the same deflection", 140)), fontsize=8)
    ax.legend(fontsize=7, loc="best", ncol=2)
    ax.grid(True, which="both", alpha=0.3)


def _tradeoff_panel(ax: Any, frame: pd.DataFrame) -> None:
    """Delta_p (%) against peak position deviation (mm), per scenario in its own colour.

    Each scenario's passive curve (:func:`_passive_curve`) and other controllers
    (:func:`_controller_points`), then the axes (:func:`_tradeoff_axes`).
    """
    colors = [f"C{i}" for i in range(10)]
    scen_names = list(dict.fromkeys(frame["scenario"]))
    for i, s in enumerate(scen_names):
        c = colors[i % len(colors)]
        g = frame[frame["scenario"] == s]
        pas = g[g["controller"] == "passive"].sort_values("u_V")
        if len(pas):
            _passive_curve(ax, pas, s, c)
        _controller_points(ax, g, pas, s, c)
    _tradeoff_axes(ax, frame)


def _j_eval_points(ax: Any, frame: pd.DataFrame) -> None:
    """Per scenario, every controller's J_eval over the best fixed command's (1 = as good
    as the best fixed valve; below 1 better), the bound (``optimal``) among them."""
    names = list(dict.fromkeys(frame["scenario"]))
    best = _passive_best(frame[frame["controller"] == "passive"]).set_index("scenario")["J_eval"]
    ctrls = [c for c in dict.fromkeys(frame["controller"]) if c != "passive"]
    width = 0.6 / max(len(ctrls), 1)
    for k, ctrl in enumerate(ctrls):
        rows = frame[frame["controller"] == ctrl].set_index("scenario")["J_eval"]
        vals = [float(rows[s] / best[s]) if s in rows.index and s in best.index else np.nan
                for s in names]
        label, style = style_of(ctrl, k)
        ax.plot(np.arange(len(names)) + (k - (len(ctrls) - 1) / 2) * width, vals, ls="none",
                marker=style.get("marker") or "o", ms=7, color=style["color"], label=label)
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="the best fixed command")
    ax.set_yscale("log")
    ax.set_xlim(-0.5, len(names) - 0.5)
    ax.set_xticks(np.arange(len(names)), names, rotation=20 if len(names) > 4 else 0,
                  ha="right" if len(names) > 4 else "center", fontsize=8)
    ax.set_ylabel("J_eval / best fixed [-]")
    ax.set_title("J_eval, the judged cost, over the best fixed command's (log; below the "
                 "dashed line better)", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.grid(True, axis="y", which="both", alpha=0.3)


def compare_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                   figsize: tuple[float, float] | None = None) -> Figure:
    """Controller comparison: delta_p against shock force, and the trade-off curve.

    Parameters
    ----------
    data : DataFrame
        One row per (scenario, controller, fixed command): ``scenario`` (``force_<N>``,
        ``irregular``, ``robot``), ``controller`` (``none``, ``passive``, ``lqg``),
        ``u_V`` (V, passive only), ``J_eval`` (1), ``delta_p`` (1, Eq. 79 on p_A),
        ``peak_pA`` (Pa), ``peak_dy_m`` (m), ``settling_s`` (s), ``rms_y`` (m),
        ``min_pB`` (Pa), ``energy_J`` (J).
    sidecar, title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        First (when there are passive rows) each controller's J_eval over the best fixed
        command's per scenario (log). Then (when there are ``force_<N>`` scenarios), the Figure 22 analogue:
        delta_p (%) against shock force (N, log), one thin line per fixed command
        (coloured by u, with a colour bar), a bold line for the passive setting of
        least J_eval, and lines for the other controllers. Next (when there are other
        scenarios) grouped bars of delta_p for them. Last, the trade-off: delta_p (%)
        against peak position deviation (mm), the passive curve of each scenario (one
        point per fixed command; its envelope dashed), every other controller's point
        in the scenario's colour, labelled with its distance above the envelope
        (:func:`envelope_excess`, % of the envelope's delta_p at the same deflection).
    """
    frame = _compare_frame(data)
    shocks = frame[frame["force_N"].notna()]
    others = frame[frame["force_N"].isna()]
    has_passive = bool((frame["controller"] == "passive").any())
    panels = int(len(shocks) > 0) + int(len(others) > 0) + 1 + int(has_passive)
    fig, axes = _figure(panels, figsize=figsize, default=(9.0, 3.6 * panels), sharex=False)
    axes = list(axes[:, 0])
    if has_passive:
        _j_eval_points(axes.pop(0), frame)
    if len(shocks):
        _force_panel(fig, axes.pop(0), shocks)
    if len(others):
        _scenario_bars(axes.pop(0), others, with_pulses=bool(len(shocks)))
    _tradeoff_panel(axes.pop(0), frame)
    _decorate(fig, title=title, sidecar=sidecar)
    return fig




def demo_summary_figure(data: Any, *, sidecar: Mapping | None = None,
                        title: str | None = None,
                        figsize: tuple[float, float] | None = None) -> Figure:
    """The demo's summary: one bar panel per figure of merit, one bar per case.

    Parameters
    ----------
    data : DataFrame
        ``rbs-hsd demo``'s ``summary.csv``: ``case`` (none, passive, lqg), ``u_V`` (V),
        ``peak_pA_MPa`` (MPa), ``delta_p`` (1), ``settling_shock_s`` and
        ``settling_cycle_s`` (s, when present), ``peak_dy_mm`` (mm),
        ``min_pB_MPa`` (MPa), ``energy_J`` (J), ``J_eval`` (1), ``valve_jumps_per_s`` (1/s).
    sidecar, title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        Bars of delta_p (%), settling after the isolated step (s), peak leg deflection (mm),
        minimum p_B (MPa), dissipated energy (J), J_eval and the valve jumps, each bar
        labelled.
    """
    frame = _as_frame(data, "demo_summary")
    panels = [("delta_p", "delta_p on p_A [%]", PERCENT),
              ("settling_shock_s", "settling after the step [s]", 1.0),
              ("peak_dy_mm", "peak leg deflection [mm]", 1.0),
              ("min_pB_MPa", "min p_B [MPa]", 1.0),
              ("energy_J", "dissipated energy [J]", 1.0),
              ("J_eval", "J_eval (common cost) [-]", 1.0),
              ("valve_jumps_per_s", "valve jumps > 1 V [1/s]", 1.0)]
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
        # linear axes only: a bar's length is its value (a log axis makes ratios look
        # like differences); the value is written on each bar
        ax.grid(True, axis="y", alpha=0.3)
    for ax in flat[len(panels):]:
        ax.set_visible(False)
    _decorate(fig, title=title, sidecar=sidecar)
    return fig
