"""Figures of the platform files: a platform run (pose, legs, tool error), its modes, leveling."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from rbs_hsd.plotting.common import (
    _LEG_NAMES,
    KN_PER_N,
    MM_PER_M,
    MPA_PER_PA,
    _as_frame,
    _col,
    _decorate,
    _figure,
    _leg_label,
    _leg_numbers,
    _trace,
)

#: rad -> mrad.
MRAD_PER_RAD = 1e3


def platform_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                    figsize: tuple[float, float] | None = None) -> Figure:
    """A platform run against time.

    Parameters
    ----------
    data : DataFrame or result with ``to_dataframe()``
        The ``rbs-hsd platform simulate`` columns (SI: z m, roll and pitch rad, pA1..pA4
        Pa gauge, foot1..foot4 N, tool_dx..tool_err m).
    sidecar, title, figsize
        As in the other figures; the placements of the sidecar are marked.

    Returns
    -------
    Figure
        Four axes, five when the valve commands change over the run: heave (mm) and roll,
        pitch (mrad); each leg's p_A change (MPa); each foot force change (kN); the tool
        displacement components and its norm (mm), with the error at each brick
        placement; each leg's valve command u (V). Legends sit beside the axes, off the
        traces; fixed commands are named in the title line of the pose axis.
    """
    f = _as_frame(data, "platform")
    legs_u = [i for i in _leg_numbers(f, "u")]
    u = {i: _col(f, f"u{i}") for i in legs_u}
    moving = any(np.ptp(v[np.isfinite(v)]) > 0 for v in u.values() if np.isfinite(v).any())
    fig, axes = _figure(5 if moving else 4, figsize=figsize,
                        default=(10.5, 12.0 if moving else 10.0))
    t = _col(f, "t")
    outside = {"fontsize": 7, "loc": "upper left", "bbox_to_anchor": (1.01, 1.0),
               "borderaxespad": 0.0}
    ax = axes[0, 0]
    _trace(ax, t, _col(f, "z") * MM_PER_M, label="heave z [mm]")
    _trace(ax, t, _col(f, "roll") * MRAD_PER_RAD, label="roll [mrad]")
    _trace(ax, t, _col(f, "pitch") * MRAD_PER_RAD, label="pitch [mrad]")
    ax.set_ylabel("pose: z [mm], roll, pitch [mrad]")
    ax.legend(**outside)
    if not moving and u:
        fixed = sorted({float(v[0]) for v in u.values() if np.isfinite(v[0])})
        if fixed:
            ax.set_title("valve commands fixed at " + ", ".join(f"{x:g}" for x in fixed) + " V",
                         fontsize=8, loc="left")
    for row, (key, scale, label) in enumerate(
            (("pA", MPA_PER_PA, "p_A - p_A(0) [MPa]"), ("foot", KN_PER_N, "foot force change [kN]")),
            start=1):
        ax = axes[row, 0]
        legs = _leg_numbers(f, key)
        for i in legs:
            v = _col(f, f"{key}{i}")
            _trace(ax, t, (v - v[0]) * scale, lw=0.8, label=_leg_label(i, len(legs)))
        ax.set_ylabel(label)
        ax.legend(**outside)
    ax = axes[3, 0]
    for c in ("tool_dx", "tool_dy", "tool_dz"):
        _trace(ax, t, _col(f, c) * MM_PER_M, lw=0.8, label=c.replace("tool_", ""))
    _trace(ax, t, _col(f, "tool_err") * MM_PER_M, "k", lw=1.0, label="|error|")
    place = sidecar.get("placements") if isinstance(sidecar, Mapping) else None
    if place:
        ax.plot([p["t_s"] for p in place], [p["tool_err_m"] * MM_PER_M for p in place], "rv",
                ms=5, label="at placements")
    ax.set_ylabel("tool displacement [mm]")
    ax.legend(**outside)
    if moving:
        ax = axes[4, 0]
        for i in legs_u:
            _trace(ax, t, u[i], lw=0.8, drawstyle="steps-post", label=_leg_label(i, len(legs_u)))
        ax.set_ylabel("valve command u [V]")
        ax.set_ylim(-0.5, 10.5)
        ax.legend(**outside)
    axes[-1, 0].set_xlabel("t [s]")
    for a in axes[:, 0]:
        a.grid(True, alpha=0.3)
    _decorate(fig, title=title or "platform on four legs", sidecar=sidecar)
    return fig


def platform_modes_figure(data: Any, *, sidecar: Mapping | None = None,
                          title: str | None = None,
                          figsize: tuple[float, float] | None = None) -> Figure:
    """The platform's lightly damped modes: frequency, damping and mode shape.

    Parameters
    ----------
    data : DataFrame
        ``rbs-hsd platform modes`` columns (mode, omega_rad_s, frequency_hz, zeta,
        heave m, roll rad, pitch rad).

    Returns
    -------
    Figure
        Left: each mode's frequency (Hz, linear: the body's modes near 10-30 Hz against
        the lines' near 290 Hz, each bar labelled) with its damping ratio; right: its
        shape components (largest scaled to 1).
    """
    f = _as_frame(data, "platform_modes")
    fig, axes = _figure(1, 2, figsize=figsize, default=(10.0, 3.8), sharex=False)
    names = list(f["mode"])
    y = np.arange(len(names))
    ax = axes[0, 0]
    ax.barh(y, _col(f, "frequency_hz"), color="C0")
    for k, (fr, z) in enumerate(zip(_col(f, "frequency_hz"), _col(f, "zeta"), strict=True)):
        ax.text(fr, k, f"  {fr:.2f} Hz, zeta {z:.3f}", va="center", fontsize=7)
    ax.set_xlim(0, 1.45 * float(np.nanmax(_col(f, "frequency_hz"))))
    ax.set_yticks(y, names)
    ax.invert_yaxis()
    ax.set_xlabel("frequency [Hz]")
    ax = axes[0, 1]
    w = 0.25
    for j, c in enumerate(("heave", "roll", "pitch")):
        ax.barh(y + (j - 1) * w, _col(f, c), height=w, label=f"{c} [{'m' if c == 'heave' else 'rad'}]")
    ax.set_yticks(y, names)
    ax.invert_yaxis()
    ax.axvline(0, color="0.5", lw=0.8)
    ax.set_xlabel("mode shape (largest component = 1)")
    ax.legend(fontsize=7)
    for a in axes[0]:
        a.grid(True, axis="x", alpha=0.3)
    _decorate(fig, title=title or "platform modes (damping ratio < 0.5)", sidecar=sidecar)
    return fig


def platform_compare_figure(data: Any, *, sidecar: Mapping | None = None,
                            title: str | None = None,
                            figsize: tuple[float, float] | None = None) -> Figure:
    """Coupled platform against isolated legs: delta_p and peak deflection per leg.

    Parameters
    ----------
    data : DataFrame
        ``rbs-hsd platform compare`` columns (scenario, leg, model, delta_p -, peak_dy_m m ...).

    Returns
    -------
    Figure
        Two panels, delta_p (%) and peak deflection (mm): grouped bars per (scenario,
        leg), coupled and isolated side by side.
    """
    f = _as_frame(data, "platform_compare")
    fig, axes = _figure(2, figsize=figsize, default=(10.0, 6.0), sharex=True)
    keys = list(dict.fromkeys(zip(f["scenario"], f["leg"], strict=True)))
    x = np.arange(len(keys))
    for ax, (col, scale, label) in zip(axes[:, 0], (("delta_p", 100.0, "delta_p [%]"),
                                                  ("peak_dy_m", MM_PER_M, "peak |dy| [mm]")),
                                       strict=True):
        for j, (model, color) in enumerate((("coupled", "C0"), ("isolated", "C1"))):
            g = f[f["model"] == model].set_index(["scenario", "leg"])
            vals = [float(g.loc[k, col]) * scale if k in g.index else np.nan for k in keys]
            ax.bar(x + (j - 0.5) * 0.38, vals, 0.38, color=color, label=model)
        ax.set_ylabel(label)
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=7)
    axes[1, 0].set_xticks(x, [f"{s}\nleg {leg}" for s, leg in keys], fontsize=7)
    _decorate(fig, title=title or "coupled platform against isolated legs", sidecar=sidecar)
    return fig


#: rad -> arcmin.
ARCMIN_PER_RAD = 180.0 * 60.0 / np.pi
_PHASE_COLOURS = {"feet_down": "#dde8f5", "lift": "#e4f2dc", "level": "#fbf0d0",
                  "equalise": "#f6dede", "locked": "#eeeeee", "cycle": "#ffffff",
                  "relevel": "#f3d9f3"}


def leveling_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                    figsize: tuple[float, float] | None = None) -> Figure:
    """A leveling run (``rbs-hsd level``) against time, its phases shaded.

    Parameters
    ----------
    data : DataFrame
        The ``rbs-hsd level`` columns (SI: height m, roll and pitch rad, ys1..ys4 m,
        foot1..foot4 and track N, udir1..udir4 V, phase).
    sidecar, title, figsize
        As in the other figures; the sidecar's tolerance is drawn on the tilt.

    Returns
    -------
    Figure
        Five axes: the tilt sqrt(roll^2 + pitch^2) (arcmin, log: the degrees on the tracks
        and the tenths of an arcmin at the lock alike) with the tolerance; roll and pitch
        (arcmin, symlog, linear within 0.1 arcmin); the height (m); the legs' axial forces
        and the tracks' total (kN); the directional commands (V). Every phase shaded and
        named above its span (upright when the span is short).
    """
    return _phase_figure(_as_frame(data, "leveling"), machine=False, sidecar=sidecar,
                         title=title or "leveling", figsize=figsize)


def machine_figure(data, *, sidecar=None, title=None, figsize=None):
    """A machine run (``rbs-hsd machine run``): the leveling's five panels
    (:func:`leveling_figure`), then each leg's p_A with its precharge (MPa, dashed), the
    damping valves' commands (V; the controller's, if one drove them) and the tool error
    by the platform's motion from the work's start (mm), the placements marked."""
    return _phase_figure(_as_frame(data, "machine"), machine=True, sidecar=sidecar,
                         title=title or "machine run", figsize=figsize)


def _phase_figure(f, *, machine: bool, sidecar, title, figsize):
    """The leveling's panels, and with ``machine`` the pressures and the tool error."""
    fig, axes = _figure(8 if machine else 5, figsize=figsize,
                        default=(9.0, 17.5 if machine else 12.0))
    t = _col(f, "t")
    roll, pitch = _col(f, "roll"), _col(f, "pitch")
    outside = {"fontsize": 7, "loc": "upper left", "bbox_to_anchor": (1.01, 1.0),
               "borderaxespad": 0.0}
    ax = axes[0, 0]
    tilt = np.hypot(roll, pitch) * ARCMIN_PER_RAD
    _trace(ax, t, np.maximum(tilt, 1e-3), "k", lw=1.1, label="tilt")
    tol = (sidecar or {}).get("settings", {}).get("tol_arcmin") if isinstance(sidecar, Mapping) else None
    if tol:
        ax.axhline(tol, color="r", lw=0.8, ls="--", label=f"tolerance {tol:g} arcmin")
    ax.set_yscale("log")
    ax.set_ylim(max(0.5 * float(np.min(tilt[len(tilt) // 2:])), 1e-3), 2.0 * float(tilt.max()))
    ax.set_ylabel("tilt [arcmin]\n(log)")
    ax.text(0.99, 0.04, f"at the end {tilt[-1]:.2f} arcmin", transform=ax.transAxes,
            ha="right", va="bottom", fontsize=7)
    ax.legend(**outside)
    ax = axes[1, 0]
    _trace(ax, t, roll * ARCMIN_PER_RAD, lw=0.8, label="roll")
    _trace(ax, t, pitch * ARCMIN_PER_RAD, lw=0.8, label="pitch")
    ax.set_yscale("symlog", linthresh=0.1)
    ax.set_ylabel("roll, pitch [arcmin]\n(symlog, linear < 0.1)")
    ax.legend(**outside)
    ax = axes[2, 0]
    _trace(ax, t, _col(f, "height"), lw=1.0)
    ax.set_ylabel("height [m]")
    ax = axes[3, 0]
    for i in range(1, 5):
        _trace(ax, t, _col(f, f"foot{i}") * KN_PER_N, lw=0.9, label=f"leg {i} ({_LEG_NAMES[i]})")
    _trace(ax, t, _col(f, "track") * KN_PER_N, "k--", lw=0.9, label="tracks")
    ax.set_ylabel("force [kN]")
    ax.legend(**outside)
    ax = axes[4, 0]
    for i in range(1, 5):
        _trace(ax, t, _col(f, f"udir{i}"), lw=0.8, label=f"leg {i}")
    ax.set_ylabel("directional\ncommand [V]")
    ax.legend(**outside)
    if machine:
        side = sidecar if isinstance(sidecar, Mapping) else {}
        ax = axes[5, 0]
        pre = side.get("precharge_Pa") or [None] * 4
        for i in range(1, 5):
            (line,) = _trace(ax, t, _col(f, f"pA{i}") / 1e6, lw=0.9, label=f"p_A leg {i}")
            if pre[i - 1] is not None:
                ax.axhline(pre[i - 1] / 1e6, color=line.get_color(), lw=0.7, ls="--")
        ax.plot([], [], "k--", lw=0.7, label="precharges (dashed)")
        ax.set_ylabel("p_A [MPa]")
        ax.legend(**outside)
        ax = axes[6, 0]
        for i in range(1, 5):
            _trace(ax, t, _col(f, f"u{i}"), lw=0.7, label=f"leg {i}")
        who = side.get("controller")
        ax.set_ylabel(f"damping valve\ncommand [V]\n({who or 'fixed'} in the work)")
        ax.legend(**outside)
        ax = axes[7, 0]
        err = _col(f, "tool_err") * 1e3
        _trace(ax, t, err, "k", lw=0.9, label="tool error")
        for p in side.get("placements", []):
            ax.plot([p["t_s"]], [p["tool_err_m"] * 1e3], "rv", ms=5)
        ax.plot([], [], "rv", ms=5, label="placements")
        ax.set_ylabel("tool error [mm]")
        ax.legend(**outside)
    axes[-1, 0].set_xlabel("t [s]")
    # the phases, shaded on every panel and named on the first
    ph = f["phase"].astype(str).to_numpy()
    cut = np.flatnonzero(ph[1:] != ph[:-1]) + 1
    starts, ends = np.r_[0, cut], np.r_[cut, ph.size - 1]
    span = max(float(t[-1] - t[0]), 1e-12)
    for a, b in zip(starts, ends, strict=True):
        colour = _PHASE_COLOURS.get(ph[a], "#ffffff")
        for ax in axes[:, 0]:
            ax.axvspan(t[a], t[b], color=colour, zorder=0, lw=0)
        short = (t[b] - t[a]) / span < 0.08
        axes[0, 0].text(0.5 * (t[a] + t[b]), 1.02, ph[a].replace("_", " "), fontsize=6,
                        ha="center", va="bottom", rotation=90 if short else 0,
                        transform=axes[0, 0].get_xaxis_transform())
    for a in axes[:, 0]:
        a.grid(True, alpha=0.3)
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


__all__ = ["leveling_figure", "machine_figure", "platform_compare_figure", "platform_figure",
           "platform_modes_figure"]
