"""Figures and tables the study notebooks draw several times.

:func:`band_figure` (the leg-load band of :mod:`loads.link_mass_band`), :func:`runs_figure`
(several hydraulic runs overlaid) and :func:`summary_for_display` (a study's summary
table in display units). Inputs are SI; the figures show kN, mm, mm/s and MPa.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from rbs_base.errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from loads.link_mass_band import LegLoadBand

# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------

_LEG_NAMES = {1: "left front", 2: "right front", 3: "left rear", 4: "right rear"}


def _thin(t: np.ndarray, *series: np.ndarray) -> np.ndarray:
    """Sample indices keeping the envelope of every series (long cycles plot fast)."""
    from rbs_hsd.plotting.common import envelope_indices

    keep = np.unique(np.concatenate([envelope_indices(np.asarray(s)) for s in series]))
    return keep


def band_figure(band: LegLoadBand, *, title: str | None = None,
                figsize: tuple[float, float] = (10.0, 6.5)) -> Figure:
    """The four leg forces of the nominal robot with the link-mass band.

    Parameters
    ----------
    band : LegLoadBand
    title : str, optional
    figsize : (float, float)
        Inches.

    Returns
    -------
    matplotlib.figure.Figure
        2 x 2 grid laid out as the legs stand (front row 1, 2; rear row 3, 4): nominal
        W_i + F_i (kN, line) and the band min..max over the cases (kN, shaded).
    """
    from rbs_hsd.plotting.common import NotebookFigure

    fig = NotebookFigure(figsize=figsize, layout="constrained")
    axes = fig.subplots(2, 2, sharex=True, sharey=True, squeeze=False)
    t = band.t
    for i in range(1, 5):
        ax = axes[(i - 1) // 2, (i - 1) % 2]
        nom, lo, hi = (a[:, i - 1] for a in (band.nominal.leg, band.leg_min, band.leg_max))
        k = _thin(t, nom, lo, hi)
        ax.fill_between(t[k], lo[k] * 1e-3, hi[k] * 1e-3, color="tab:orange", alpha=0.35,
                        lw=0, label=f"band, {', '.join(band.links)} x (1 ± {band.spread:g})")
        ax.plot(t[k], nom[k] * 1e-3, lw=0.9, color="tab:blue", label="nominal masses")
        ax.set_title(f"leg {i} ({_LEG_NAMES[i]})", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="best")
    for ax in axes[:, 0]:
        ax.set_ylabel("cylinder force [kN]\n(compression +)")
    for ax in axes[-1, :]:
        ax.set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    return fig


#: Quantities :func:`runs_figure` can draw: (label, SI -> display factor).
RUN_QUANTITIES = {
    "y": ("y − y(0) [mm]", 1e3),
    "v": ("dy/dt [mm/s]", 1e3),
    "pA": ("p_A [MPa]", 1e-6),
    "pB": ("p_B [MPa]", 1e-6),
    "pL": ("p_L = p_A − (A_B/A_A) p_B [MPa]", 1e-6),
    "F": ("shock force F [kN]", 1e-3),
}


def runs_figure(runs: Mapping[str, object], *, quantities: Sequence[str] = ("y", "v", "pL", "pA"),
                title: str | None = None, figsize: tuple[float, float] | None = None
                ) -> Figure:
    """Several hydraulic runs overlaid, one axis per quantity.

    Parameters
    ----------
    runs : mapping of str to SimResult
        Label -> ``hydraulics.simulate.SimResult`` (or anything with ``to_dataframe()``
        giving the columns t, y, v, pA, pB, pL, F in SI).
    quantities : sequence of str
        Keys of :data:`RUN_QUANTITIES`; y is drawn relative to its first sample.
    title : str, optional
    figsize : (float, float), optional
        Inches (default 9 wide, 2.3 per axis).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from rbs_hsd.plotting.common import NotebookFigure

    bad = [q for q in quantities if q not in RUN_QUANTITIES]
    if bad or not quantities:
        raise ParameterError(f"quantities {bad or '[]'}: choose from {list(RUN_QUANTITIES)}")
    if not runs:
        raise ParameterError("runs is empty")
    fig = NotebookFigure(figsize=figsize or (9.0, 2.3 * len(quantities) + 0.6),
                         layout="constrained")
    axes = fig.subplots(len(quantities), 1, sharex=True, squeeze=False)[:, 0]
    for label, run in runs.items():
        df = run.to_dataframe()
        t = df["t"].to_numpy(float)
        for ax, q in zip(axes, quantities, strict=True):
            v = df[q].to_numpy(float)
            if q == "y":
                v = v - v[0]
            k = _thin(t, v)
            ax.plot(t[k], v[k] * RUN_QUANTITIES[q][1], lw=1.0, label=label)
    for ax, q in zip(axes, quantities, strict=True):
        ax.set_ylabel(RUN_QUANTITIES[q][0], fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    return fig


def summary_for_display(summary: pd.DataFrame) -> pd.DataFrame:
    """A study summary (``studies.paper_figures`` columns, SI) in display units.

    Parameters
    ----------
    summary : DataFrame
        Columns run, p_set, peak_pA, min_pA, min_pB (Pa gauge), delta_p (-), settling_s (s),
        energy_J (J); other columns are kept as they are.

    Returns
    -------
    DataFrame
        The same rows with the pressures in MPa (``*_MPa``), delta_p in percent
        (``delta_p_%``), settling in s and energy in J; indexed by ``run``.
    """
    out = summary.copy()
    for col in ("p_set", "peak_pA", "min_pA", "min_pB"):
        if col in out:
            out[f"{col}_MPa"] = out.pop(col) * 1e-6
    if "delta_p" in out:
        out["delta_p_%"] = out.pop("delta_p") * 100.0
    order = [c for c in ("run", "p_set_MPa", "peak_pA_MPa", "delta_p_%", "settling_s", "min_pA_MPa",
                         "min_pB_MPa", "energy_J") if c in out]
    out = out[order + [c for c in out.columns if c not in order]]
    return out.set_index("run") if "run" in out else out


__all__ = ["RUN_QUANTITIES", "band_figure", "runs_figure", "summary_for_display"]
