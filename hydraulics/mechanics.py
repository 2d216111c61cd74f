"""Mechanical loads that legs carry: the bodies of a plant.

A mechanical load owns the rigid-body states, gives each leg it carries the piston's
axial displacement and velocity (its leg kinematics), and takes back the legs' axial
forces together with the external load. Today there is one: :class:`MovingMass`, the
single mass of the one-leg model; a rigid platform on several legs is the next one
and plugs into :func:`hydraulics.plant.assemble_plant` the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from rbs_base.errors import ParameterError

#: Engineering scale of the mass states (mm, 10 mm/s) the integrators iterate in.
MASS_SCALE = {"y": 1e-3, "v": 1e-2}


@dataclass(frozen=True)
class MovingMass:
    """A point mass moving along one cylinder axis, carried by one leg.

    ``m dv/dt = F_L - F_leg``, ``dy/dt = v``: y (m) is the leg's shock displacement,
    positive when the load pushes the piston in; F_L (N) the total external load along
    the axis (static W plus shock force), F_leg the leg's axial force.

    Attributes
    ----------
    m : float
        Moved mass, kg (> 0).
    """

    m: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.m) and self.m > 0):
            raise ParameterError(f"moving mass m = {self.m!r} kg must be > 0")

    state_names = ("y", "v")
    load_names = ("F_L",)
    n_legs = 1

    @property
    def state_scale(self) -> np.ndarray:
        """Scale of (y, v) in SI: 1e-3 m, 1e-2 m/s."""
        return np.array([MASS_SCALE[n] for n in self.state_names])

    def leg_kinematics(self, x):
        """Axial (displacement, velocity) of each leg, from the body state x = (y, v)."""
        return [(x[0], x[1])]

    def dynamics(self, x, leg_forces, F):
        """dx/dt of the body for the legs' axial forces and the external load F (N).

        ``leg_forces`` holds each leg's force terms (:attr:`hydraulics.leg.LegEquations.
        force_terms`); they are subtracted from F_L one by one.
        """
        acc = F[0]
        for term in leg_forces[0]:
            acc = acc - term
        return ca.vertcat(x[1], acc / self.m)

    def input_power(self, x, F):
        """Power of the external load into the body, F_L v, W."""
        return F[0] * x[1]

    def kinetic_energy(self, x: np.ndarray) -> np.ndarray:
        """1/2 m v^2 per sample, J, for states (N, 2)."""
        return 0.5 * self.m * x[:, 1] ** 2

    def rest_state(self) -> list[float]:
        """(y, v) = (0, 0): the rest position defines y = 0."""
        return [0.0, 0.0]


__all__ = ["MASS_SCALE", "MovingMass"]
