"""Plots of every file the project writes.

From a notebook::

    from rbs_hsd.plotting import read_plot_input, figure_for, simulation_figure
    data = read_plot_input("R.csv")          # kind from the sidecar, else the columns
    fig = figure_for(data.kind, data.frame, sidecar=data.sidecar)
    fig = simulation_figure(result.to_frame())  # or straight from a DataFrame

From the shell: ``rbs-hsd plot FILE.csv [-o FILE.png] [--kind KIND]``
(:func:`plot_file`).
"""

from importlib import import_module

# The names below load on first use (PEP 562), so that ``rbs_hsd.plotting.kinds`` (the
# CLI's help text) does not import matplotlib: a command that draws nothing starts 0.7 s
# sooner.
_HOMES = {
    "figures": ("FIGURES", "basewrench_figure", "compare_figure", "demo_summary_figure",
                "figure_for", "frequency_figure", "legloads_figure", "lqg_run_figure",
                "profile_figure", "sensitivity_figure", "simulation_figure", "sweep_figure",
                "trajectory_figure"),
    "files": ("DEFAULT_DPI", "PlotInput", "PlotResult", "default_output", "plot_file",
              "read_plot_input"),
    "kinds": ("KINDS", "Detection", "KindSpec", "detect_kind", "kind_from_columns"),
    "sweep_figures": ("sweep_axes_names",),
}
_HOME_OF = {name: module for module, names in _HOMES.items() for name in names}


def __getattr__(name: str):
    module = _HOME_OF.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_HOME_OF))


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
