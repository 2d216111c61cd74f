"""Platform loads: platform description, four-leg force split, leg loads over a
trajectory, and synthetic shock profiles for one actuator.

Modules: :mod:`machine.platform` (TOML platform description), :mod:`machine.split`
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
from loads.profiles import LoadProfile, irregular, pulse, pulse_train, risefall, step
from machine.platform import MassItem, Platform, default_platform, load_platform
from machine.split import LegSplit, paper_moment, paper_split, split_loads, split_matrix

__all__ = [
    "LegLoads",
    "LegSplit",
    "LoadProfile",
    "MassItem",
    "Platform",
    "default_platform",
    "irregular",
    "iter_leg_loads",
    "leg_loads",
    "leg_loads_from_trajectory",
    "load_platform",
    "paper_moment",
    "paper_split",
    "platform_loads",
    "pulse",
    "pulse_train",
    "risefall",
    "split_loads",
    "split_matrix",
    "step",
]
