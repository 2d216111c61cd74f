"""One matplotlib figure per file kind, usable from notebooks and by ``rbs-hsd plot``.

Every function takes the table as a pandas DataFrame in the file's SI columns (see
:mod:`rbs_hsd.plotting.kinds`) and returns a :class:`matplotlib.figure.Figure`; they
live by subject (:mod:`~rbs_hsd.plotting.robot_figures`,
:mod:`~rbs_hsd.plotting.hydraulics_figures`, :mod:`~rbs_hsd.plotting.comparison_figures`,
:mod:`~rbs_hsd.plotting.sweep_figures`, the demo's :mod:`~rbs_hsd.plotting.demo_figures`)
and this module maps each file kind to its figure (:data:`FIGURES`, :func:`figure_for`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from matplotlib.figure import Figure

from rbs_base.errors import InputFileError
from rbs_hsd.plotting.comparison_figures import compare_figure, demo_summary_figure
from rbs_hsd.plotting.hydraulics_figures import (
    frequency_figure,
    leg_move_figure,
    lqg_run_figure,
    simulation_figure,
)
from rbs_hsd.plotting.platform_figures import (
    leveling_figure,
    machine_figure,
    platform_compare_figure,
    platform_figure,
    platform_modes_figure,
)
from rbs_hsd.plotting.robot_figures import (
    basewrench_figure,
    legloads_figure,
    profile_figure,
    trajectory_figure,
)
from rbs_hsd.plotting.sweep_figures import sensitivity_figure, sweep_figure

FIGURES: dict[str, Callable[..., Figure]] = {
    "trajectory": trajectory_figure,
    "basewrench": basewrench_figure,
    "legloads": legloads_figure,
    "profile": profile_figure,
    "frequency": frequency_figure,
    "simulation": simulation_figure,
    "lqg_run": lqg_run_figure,
    "controller_run": lqg_run_figure,
    "leg_move": leg_move_figure,
    "compare": compare_figure,
    "demo_summary": demo_summary_figure,
    "sensitivity": sensitivity_figure,
    "platform": platform_figure,
    "platform_modes": platform_modes_figure,
    "platform_compare": platform_compare_figure,
    "leveling": leveling_figure,
    "machine": machine_figure,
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


__all__ = [
    "FIGURES",
    "basewrench_figure",
    "compare_figure",
    "demo_summary_figure",
    "figure_for",
    "frequency_figure",
    "legloads_figure",
    "lqg_run_figure",
    "profile_figure",
    "sensitivity_figure",
    "simulation_figure",
    "sweep_figure",
    "trajectory_figure",
]
