"""Physical constants shared by every package (the base layer, with :mod:`rbs_base.errors`).

GRAVITY is the standard value rounded as Pinocchio's default model gravity, so that a
robot's weight from the RNEA and a leg's moved mass W / g use the same number.
"""

from __future__ import annotations

GRAVITY = 9.81
"""Gravitational acceleration, m/s^2 (Pinocchio's default ``model.gravity``)."""

__all__ = ["GRAVITY"]
