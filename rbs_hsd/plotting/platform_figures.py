"""Figures of the platform files: a platform run (pose, legs, tool error) and its modes."""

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
        Five axes: heave (mm) and roll, pitch (mrad); each leg's p_A change (MPa); each
        foot force change (kN); the tool displacement components and its norm (mm),
        with the error at each brick placement.
    """
    f = _as_frame(data, "platform")
    fig, axes = _figure(4, figsize=figsize, default=(9.0, 10.0))
    t = _col(f, "t")
    ax = axes[0, 0]
    _trace(ax, t, _col(f, "z") * MM_PER_M, label="heave z [mm]")
    _trace(ax, t, _col(f, "roll") * MRAD_PER_RAD, label="roll [mrad]")
    _trace(ax, t, _col(f, "pitch") * MRAD_PER_RAD, label="pitch [mrad]")
    ax.set_ylabel("pose: z [mm], roll, pitch [mrad]")
    ax.legend(fontsize=7, loc="upper right")
    for row, (key, scale, label) in enumerate(
            (("pA", MPA_PER_PA, "p_A - p_A(0) [MPa]"), ("foot", KN_PER_N, "foot force change [kN]")),
            start=1):
        ax = axes[row, 0]
        for i in range(1, 5):
            v = _col(f, f"{key}{i}")
            _trace(ax, t, (v - v[0]) * scale, lw=0.8, label=f"leg {i} ({_LEG_NAMES[i]})")
        ax.set_ylabel(label)
        ax.legend(fontsize=7, loc="upper right", ncols=2)
    ax = axes[3, 0]
    for c in ("tool_dx", "tool_dy", "tool_dz"):
        _trace(ax, t, _col(f, c) * MM_PER_M, lw=0.8, label=c.replace("tool_", ""))
    _trace(ax, t, _col(f, "tool_err") * MM_PER_M, "k", lw=1.0, label="|error|")
    place = sidecar.get("placements") if isinstance(sidecar, Mapping) else None
    if place:
        ax.plot([p["t_s"] for p in place], [p["tool_err_m"] * MM_PER_M for p in place], "rv",
                ms=5, label="at placements")
    ax.set_ylabel("tool displacement [mm]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=7, loc="upper right", ncols=3)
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
        Left: each mode's frequency (Hz, log) with its damping ratio; right: its shape
        components (largest scaled to 1).
    """
    f = _as_frame(data, "platform_modes")
    fig, axes = _figure(1, 2, figsize=figsize, default=(10.0, 3.8), sharex=False)
    names = list(f["mode"])
    y = np.arange(len(names))
    ax = axes[0, 0]
    ax.barh(y, _col(f, "frequency_hz"), color="C0")
    for k, (fr, z) in enumerate(zip(_col(f, "frequency_hz"), _col(f, "zeta"), strict=True)):
        ax.text(fr, k, f"  {fr:.2f} Hz, zeta {z:.3f}", va="center", fontsize=7)
    ax.set_xscale("log")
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


__all__ = ["platform_compare_figure", "platform_figure", "platform_modes_figure"]
