"""rbs-hsd: robot base loads, hydraulic shock damper and LQG valve control for the
lifting-and-leveling legs of a mobile robotic bricklaying system.

The physics packages are top level (``robot``, ``loads``, ``hydraulics``, ``lqg``);
this package holds what they share: errors, file I/O with JSON sidecars, and the CLI.
"""


def __getattr__(name: str):
    # looked up when first asked for: the console script's first import stays light, so
    # that a Ctrl-C right after the start already finds its handler (rbs_hsd.entry)
    if name != "__version__":
        raise AttributeError(f"module 'rbs_hsd' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("rbs-hsd")
    except PackageNotFoundError:  # running from a source tree that is not installed
        value = "0.0.0+unknown"
    globals()["__version__"] = value
    return value


__all__ = ["__version__"]
