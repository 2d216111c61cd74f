"""Platform loads: platform description, four-leg force split, leg loads over a
trajectory, and synthetic shock profiles for one actuator.

Modules: :mod:`loads.platform` (TOML platform description), :mod:`loads.split`
(least-squares split and the paper's Eqs. 41-43), :mod:`loads.legloads` (robot base
wrench -> leg cylinder forces), :mod:`loads.profiles` (``LoadProfile`` and the
synthetic step, pulse, rise-and-fall, pulse-train and irregular shocks).
Importing this package does not import Pinocchio.
"""

from loads.legloads import (
    LegLoads,
    iter_leg_loads,
    leg_loads,
    leg_loads_from_trajectory,
    platform_loads,
)
from loads.platform import MassItem, Platform, default_platform, load_platform
from loads.profiles import LoadProfile, irregular, pulse, pulse_train, risefall, step
from loads.split import LegSplit, paper_moment, paper_split, split_loads, split_matrix

__all__ = [
    "LegLoads", "iter_leg_loads", "leg_loads", "leg_loads_from_trajectory", "platform_loads",
    "MassItem", "Platform", "default_platform", "load_platform",
    "LoadProfile", "irregular", "pulse", "pulse_train", "risefall", "step",
    "LegSplit", "paper_moment", "paper_split", "split_loads", "split_matrix",
]
