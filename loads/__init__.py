"""Platform loads: leg loads over a trajectory and synthetic shock profiles for one
actuator.

Modules: :mod:`loads.legloads` (robot base wrench -> leg cylinder forces),
:mod:`loads.profiles` (``LoadProfile`` and the synthetic step, pulse, rise-and-fall,
pulse-train and irregular shocks), :mod:`loads.scenarios` (named load cases),
:mod:`loads.platform_case` (the platform's load case from a trajectory). The platform's
geometry, masses and split are :mod:`machine`. Importing this package does not import
Pinocchio.
"""

from loads.legloads import (
    LegLoads,
    iter_leg_loads,
    leg_loads,
    leg_loads_from_trajectory,
    platform_loads,
)
from loads.profiles import LoadProfile, irregular, pulse, pulse_train, risefall, step

__all__ = [
    "LegLoads",
    "LoadProfile",
    "irregular",
    "iter_leg_loads",
    "leg_loads",
    "leg_loads_from_trajectory",
    "platform_loads",
    "pulse",
    "pulse_train",
    "risefall",
    "step",
]
