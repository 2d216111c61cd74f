"""Parameter sweeps and sensitivity studies.

- :class:`ParameterSpace` (grid, seeded random, explicit points) and :func:`run_id`;
- :func:`run_sweep`: one row per point, serial / local processes / Dask distributed,
  resumable, CSV or Parquet with a JSON sidecar;
- :func:`sensitivity` / :func:`tornado_png`: how much each assumed parameter moves the
  metrics over its plausible range;
- :mod:`rbs_hsd.sweep.runs`: the run functions (``RUNS`` registry) that map a point to
  metrics (passive damper shock, static stiffness, and the hook for LQG).
"""

from rbs_hsd.sweep.engine import SweepFiles, describe_run, run_sweep, write_table
from rbs_hsd.sweep.executors import EXECUTORS, physical_cores, usable_cores
from rbs_hsd.sweep.sensitivity import (
    SensitivityResult,
    sensitivity,
    sensitivity_for_run,
    tornado_png,
)
from rbs_hsd.sweep.space import Choice, ParameterSpace, Uniform, run_id

__all__ = [
    "EXECUTORS", "Choice", "ParameterSpace", "SensitivityResult", "SweepFiles", "Uniform",
    "describe_run", "physical_cores", "run_id", "run_sweep", "sensitivity",
    "sensitivity_for_run", "tornado_png", "usable_cores", "write_table",
]
