"""Plots of every file the project writes.

From a notebook::

    from rbs_hsd.plotting import read_plot_input, figure_for, simulation_figure
    data = read_plot_input("R.csv")          # kind from the sidecar, else the columns
    fig = figure_for(data.kind, data.frame, sidecar=data.sidecar)
    fig = simulation_figure(result.to_frame())  # or straight from a DataFrame

From the shell: ``rbs-hsd plot FILE.csv [-o FILE.png] [--kind KIND]``
(:func:`plot_file`).
"""

from rbs_hsd.plotting.figures import (
    FIGURES,
    basewrench_figure,
    compare_figure,
    demo_summary_figure,
    figure_for,
    frequency_figure,
    legloads_figure,
    lqg_run_figure,
    profile_figure,
    sensitivity_figure,
    simulation_figure,
    sweep_figure,
    trajectory_figure,
)
from rbs_hsd.plotting.files import (
    DEFAULT_DPI,
    PlotInput,
    PlotResult,
    default_output,
    plot_file,
    read_plot_input,
)
from rbs_hsd.plotting.kinds import KINDS, Detection, KindSpec, detect_kind, kind_from_columns
from rbs_hsd.plotting.sweep_figures import sweep_axes_names

__all__ = [
    "DEFAULT_DPI",
    "FIGURES",
    "KINDS",
    "Detection",
    "KindSpec",
    "PlotInput",
    "PlotResult",
    "basewrench_figure",
    "compare_figure",
    "default_output",
    "demo_summary_figure",
    "detect_kind",
    "figure_for",
    "frequency_figure",
    "kind_from_columns",
    "legloads_figure",
    "lqg_run_figure",
    "plot_file",
    "profile_figure",
    "read_plot_input",
    "sensitivity_figure",
    "simulation_figure",
    "sweep_axes_names",
    "sweep_figure",
    "trajectory_figure",
]
