"""Figures of sweeps: metrics over the swept inputs, and the sensitivity (tornado) chart."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from rbs_base.errors import InputFileError
from rbs_hsd.plotting.common import (
    _UNIT_SUFFIX,
    BOOKKEEPING,
    DEG_PER_RAD,
    KNOWN_METRICS,
    LPM_PER_M3S,
    MM_PER_M,
    MPA_PER_PA,
    PERCENT,
    _as_frame,
    _decorate,
    _figure,
)
from rbs_hsd.plotting.kinds import COLUMN_UNITS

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

    def informative(c):
        col = frame[c]
        if pd.api.types.is_bool_dtype(col) or set(col.dropna().unique()) <= {True, False}:
            return False  # a true/false column is a flag, not a metric to scatter
        return col.nunique(dropna=True) > 1

    # constant columns and flags say nothing in a scatter: left out (explicitly named
    # ones too, unless nothing would remain)
    ins = [c for c in ins if frame[c].nunique(dropna=True) > 1] or ins
    mets = [c for c in mets if informative(c)] or mets
    units = sidecar.get("units", {}) if isinstance(sidecar, Mapping) else {}
    units = units if isinstance(units, Mapping) else {}
    ni, nm = len(ins), len(mets)
    fig, axes = _figure(nm, ni, figsize=figsize,
                        # a screen: at most 16 x 10 inches, the panels shrink to fit
                        default=(min(2.8 * ni + 1.0, 16.0), min(2.2 * nm + 1.0, 10.0)),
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
        :func:`tornado_figure` of the table.
    """
    frame = _as_frame(data, "sensitivity")
    fig = tornado_figure(frame, title=None, figsize=figsize)
    _decorate(fig, title=title, sidecar=sidecar)
    return fig


def _fmt(v: float) -> str:
    return f"{v:.3g}"


def tornado_figure(table: pd.DataFrame, *, title: str | None = None,
                   figsize: tuple[float, float] | None = None):
    """Tornado chart of a sensitivity table, one panel per metric.

    Two bars per parameter, side by side: the relative change of the metric (percent of
    its baseline) with the parameter at the low end (blue) and at the high end (orange)
    of its range, each labelled with its value; largest swing on top. A change beyond
    +/-1000 % is drawn clipped there (its label gives the value); a range end whose run
    failed is labelled "failed".

    Parameters
    ----------
    table : pandas.DataFrame
        :attr:`rbs_hsd.sweep.sensitivity.SensitivityResult.table` (or the CSV written from it).
    title : str, optional
        Figure title.
    figsize : (float, float), optional
        Figure size, inches.

    Returns
    -------
    matplotlib.figure.Figure
    """
    metrics = list(dict.fromkeys(table["metric"]))
    n_par = table["parameter"].nunique()
    fig = Figure(figsize=figsize or (4.8 * len(metrics), 0.55 * n_par + 1.8),
                 layout="constrained")
    axes = fig.subplots(1, len(metrics), squeeze=False)[0]
    clip = 10.0  # relative change drawn at most +/-1000 %
    for ax, m in zip(axes, metrics, strict=True):
        t = table[table["metric"] == m].iloc[::-1]  # largest swing at the top
        y = np.arange(len(t))
        h = 0.38
        for off, col, color, label in ((h / 2, "change_low", "tab:blue", "low end"),
                                       (-h / 2, "change_high", "tab:orange", "high end")):
            raw = pd.to_numeric(t[col], errors="coerce").to_numpy(float)
            shown = 100 * np.clip(np.nan_to_num(raw, nan=0.0), -clip, clip)
            ax.barh(y + off, shown, height=h, color=color, label=label)
            for yy, v, s in zip(y + off, raw, shown, strict=True):
                text = "failed" if not np.isfinite(v) else f"{100 * v:+.3g} %"
                ax.annotate(text, (s, yy), xytext=(3 if s >= 0 else -3, 0),
                            textcoords="offset points", va="center",
                            ha="left" if s >= 0 else "right", fontsize=6.5)
        ax.axvline(0, color="k", lw=0.8)
        labels = [f"{r.parameter}: {_fmt(r.low)} .. {_fmt(r.high)} {r.unit}".rstrip()
                  for r in t.itertuples()]
        ax.set_yticks(y, labels, fontsize=8)
        unit = str(t["metric_unit"].iloc[0]) if len(t) else ""
        unit = "" if unit in ("1", "-", "nan") else f" {unit}"
        base = float(t["baseline"].iloc[0]) if len(t) else float("nan")
        ax.set_title(f"{m} (baseline {base:.4g}{unit})", fontsize=9)
        ax.set_xlabel("change from baseline [%]")
        ax.grid(axis="x", alpha=0.3)
        lo, hi = ax.get_xlim()
        pad = 0.25 * (hi - lo)  # room for the value labels
        ax.set_xlim(lo - (pad if lo < 0 else 0.0), hi + pad)
    axes[0].legend(fontsize=8, loc="lower right")
    if title:
        fig.suptitle(title)
    return fig
