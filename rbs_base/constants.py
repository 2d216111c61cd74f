"""Physical constants shared by every package (the base layer, with :mod:`rbs_base.errors`).

GRAVITY is the standard value rounded as Pinocchio's default model gravity, so that a
robot's weight from the RNEA and a leg's moved mass W / g use the same number.
"""

from __future__ import annotations

GRAVITY = 9.81
"""Gravitational acceleration, m/s^2 (Pinocchio's default ``model.gravity``)."""

MAX_MAGNITUDE = 1e15
"""Largest magnitude a number read from a file may have, SI units. Every quantity of the
machine is far inside it (the largest, a contact stiffness, is 1e9 N/m), and it keeps
the squares and products of a few inputs finite (1e300 overflowed inside the checks)."""

__all__ = ["GRAVITY", "MAX_MAGNITUDE"]
