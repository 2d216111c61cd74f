"""Hydraulics of one leg: the servo-hydraulic actuator with its shock damper.

Modules: :mod:`hydraulics.params` (parameter dataclasses, TOML files),
:mod:`hydraulics.frequency` (impedances and the damping index D(omega), paper Sec. 3).
Import the submodules directly; this package imports nothing heavy on its own.
"""
