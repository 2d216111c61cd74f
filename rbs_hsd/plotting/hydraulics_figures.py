"""Figures of the hydraulic files: damping index D(omega), simulations, LQG runs, leg moves."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from rbs_hsd.plotting.common import (
    DEG_PER_RAD,
    KN_PER_N,
    LPM_PER_M3S,
    MM_PER_M,
    MPA_PER_PA,
    _as_frame,
    _col,
    _decorate,
    _figure,
    _find_key,
    _trace,
)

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
    # Z_a, the accumulator branch, is the same at every valve command: one curve per p_A
    # (the curves equal to one drawn are skipped), named so
    same_at_every_u = len(drawn_za) == frame["pA_Pa"].nunique()
    for ax in (ax_za, ax_ph):
        if same_at_every_u:
            for line in ax.get_lines():
                line.set_label(line.get_label().split(", u =")[0])
        ax.legend(fontsize=7, loc="best", title_fontsize=7,
                  title="the same at every u" if same_at_every_u else None)
    ax_ph.set_xlabel("ω/ω_n [1]")
    for ax in axes[:, 0]:
        ax.grid(True, which="both", alpha=0.3)
        ax.axvline(1.0, color="0.6", lw=0.8, ls=":")
    inductance = _find_key(sidecar, "inductance")
    head = title or ""
    if inductance is not None and "inductance" not in head:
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
    """A closed-loop run (LQG or any controller): the simulation panels, the estimates
    (when the controller has them) and the valve command.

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
    # a controller without an estimator (fixed, the plan-only ones) leaves them empty
    has_estimates = bool(np.isfinite(_col(frame, "yhat")).any())
    _draw_time_domain(axes[:6, 0], frame, estimates=has_estimates)
    ax_u = axes[6, 0]
    t = _col(frame, "t")
    _trace(ax_u, t, _col(frame, "u"), lw=1.0, drawstyle="steps-post", label="command u")
    for lim in (0.0, 10.0):
        ax_u.axhline(lim, color="0.5", lw=0.8, ls="--")
    ax_u.set_ylim(-0.5, 10.5)
    ax_u.text(1.0, 1.0, "dashed: the valve's range 0..10 V", transform=ax_u.transAxes,
              ha="right", va="bottom", fontsize=7, color="0.4")
    ax_u.set_ylabel("valve command u [V]")
    ax_u.grid(True, alpha=0.3)
    axes[5, 0].set_xlabel("")
    ax_u.set_xlabel("t [s]")
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


# --------------------------------------------------------------------------- leg move

def leg_move_figure(data: Any, *, sidecar: Mapping | None = None, title: str | None = None,
                    figsize: tuple[float, float] | None = None) -> Figure:
    """A leg moved by its directional valve (``rbs-hsd leg move``) against time.

    Parameters
    ----------
    data : DataFrame
        Columns ``t`` (s), ``ys`` (stroke, m), ``vs`` (m/s, extending positive),
        ``pA, pB, pS`` (Pa gauge), ``udir`` (V), ``q_PA, q_BT`` (m^3/s).
    sidecar : mapping, optional
        Its ``t_lock_s`` and ``damper_open_s`` (when present) are marked.
    title, figsize
        As in :func:`trajectory_figure`.

    Returns
    -------
    Figure
        Five axes: stroke (m), speed (mm/s), pressures p_A, p_B, p_S (MPa), the
        directional command (V), the flows into A and out of B (L/min).
    """
    frame = _as_frame(data, "leg_move")
    fig, axes = _figure(5, figsize=figsize, default=(9.0, 10.0))
    ax_s, ax_v, ax_p, ax_u, ax_q = axes[:, 0]
    t = _col(frame, "t")
    _trace(ax_s, t, _col(frame, "ys"), lw=1.0)
    ax_s.set_ylabel("stroke y_s [m]")
    _trace(ax_v, t, _col(frame, "vs") * MM_PER_M, lw=1.0)
    ax_v.set_ylabel("speed [mm/s]\n(+ extending)")
    for name, style, label in (("pA", "-", "p_A"), ("pB", "--", "p_B"), ("pS", ":", "p_S (supply)")):
        _trace(ax_p, t, _col(frame, name) * MPA_PER_PA, style, lw=1.0, label=label)
    ax_p.set_ylabel("pressure [MPa]")
    ax_p.legend(loc="best", fontsize=7)
    _trace(ax_u, t, _col(frame, "udir"), lw=1.0, drawstyle="steps-post")
    ax_u.set_ylim(-10.5, 10.5)
    ax_u.set_ylabel("directional\ncommand [V]")
    _trace(ax_q, t, _col(frame, "q_PA") * LPM_PER_M3S, lw=1.0, label="q_PA (into A)")
    _trace(ax_q, t, _col(frame, "q_BT") * LPM_PER_M3S, "--", lw=1.0, label="q_BT (out of B)")
    ax_q.set_ylabel("flow [L/min]")
    ax_q.legend(loc="best", fontsize=7)
    marks = {k: (sidecar or {}).get(k) for k in ("t_lock_s", "damper_open_s")}
    for ax in axes[:, 0]:
        ax.grid(True, alpha=0.3)
        for key, style in (("t_lock_s", "--"), ("damper_open_s", ":")):
            if marks[key] is not None:
                ax.axvline(marks[key], color="0.4", lw=0.8, ls=style)
    if any(v is not None for v in marks.values()):
        ax_s.text(1.0, 1.0, "dashed: locked; dotted: damping valve opened",
                  transform=ax_s.transAxes, ha="right", va="bottom", fontsize=7, color="0.4")
    ax_q.set_xlabel("t [s]")
    _decorate(fig, title=title, sidecar=sidecar)
    return fig
