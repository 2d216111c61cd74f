"""Fixed valve settings as sampled controllers: ``none`` (damper sealed) and ``passive``.

Both read nothing and hold their command: a closed loop with them is the open-loop
simulation of :func:`hydraulics.simulate.simulate` (the test suite checks that to
1e-9 on a pulse). ``none`` runs the leg with chamber A sealed from the damper
(``ModelOptions(damper="none")``, the valve closed without leakage); ``passive``
holds one command per valve.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from controllers.base import CasadiController, ControllerStep
from rbs_base.errors import ParameterError

#: The fixed commands every comparison runs (0.5..10 V in 0.5 V steps), V: the best of
#: them is the passive reference a controller is judged against.
PASSIVE_GRID = tuple(np.round(np.arange(0.5, 10.0 + 1e-9, 0.5), 10))


class FixedCommand(CasadiController):
    """Hold a fixed valve command u (V) on every valve: the passive damper.

    Parameters
    ----------
    u : float
        Command, V (checked against the plant's valve range when the run starts).
    Tp : float
        Sample time, s (default 1 ms: the output grid of a passive run).
    """

    name = "passive"
    measurements = ()
    preview = 0

    def __init__(self, u: float, *, Tp: float = 1e-3) -> None:
        if not (isinstance(u, (int, float, np.floating)) and math.isfinite(float(u))):
            raise ParameterError(f"passive: command u = {u!r} V must be a finite number")
        if not (math.isfinite(Tp) and Tp > 0):
            raise ParameterError(f"passive: sample time Tp = {Tp!r} s must be > 0")
        self.u = float(u)
        self.Tp = float(Tp)
        self.plant_options = {}

    def structure_key(self):
        return ("fixed",)

    def casadi_step(self, plant, x0) -> ControllerStep:
        if hasattr(plant, "params"):
            plant.params.check_u(self.u)
        ym = ca.SX.sym("y", 0)
        n = ca.SX.sym("n", 0)
        z = ca.SX.sym("z", 1)
        pv = ca.SX.sym("pv", 1)
        P = ca.SX.sym("P", 1)
        u = ca.repmat(P, plant.nu, 1)
        fun = ca.Function("fixed_command", [ym, n, z, pv, P], [u, z, ca.SX(0, 1)],
                          ["y", "n", "z", "pv", "P"], ["u", "z_next", "log"])
        return ControllerStep(function=fun, parameters=np.array([self.u]), z0=np.zeros(1))


class NoDamper(FixedCommand):
    """The leg without its damper: chamber A sealed (the ``none`` case of the studies)."""

    name = "none"

    def __init__(self, *, Tp: float = 1e-3) -> None:
        super().__init__(0.0, Tp=Tp)
        self.plant_options = {"damper": "none"}


__all__ = ["FixedCommand", "NoDamper"]
