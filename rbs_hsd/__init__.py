"""rbs-hsd: robot base loads, hydraulic shock damper and LQG valve control for the
lifting-and-leveling legs of a mobile robotic bricklaying system.

The physics packages are top level (``robot``, ``loads``, ``hydraulics``, ``lqg``);
this package holds what they share: errors, file I/O with JSON sidecars, and the CLI.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("rbs-hsd")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
