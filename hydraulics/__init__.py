"""Hydraulics of one leg: the servo-hydraulic actuator with its hydraulic shock damper.

Submodules (import them directly; this package imports nothing heavy on its own):
:mod:`hydraulics.params` (parameter dataclasses, derived quantities, TOML files),
:mod:`hydraulics.frequency` (impedances and the damping index D(omega), paper Sec. 3),
and the time-domain model and simulation modules.
"""
