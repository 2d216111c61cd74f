"""One leg with its directional valve and the supply, carrying a mass: the plant ``leg move`` runs.

:class:`hydraulics.mechanics.MovingMass` on one :class:`hydraulics.leg.LegSubsystem`
built with ``ModelOptions(directional=True)`` and the :class:`hydraulics.circuit.
SupplyNode`, assembled by :func:`hydraulics.plant.assemble_plant` like every plant. The
mass's y is the compression from the stroke the run starts at (``actuator.y_s``), so the
stroke is y_s - y and the chamber volumes follow it over the whole stroke.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hydraulics.circuit import SupplyNode
from hydraulics.leg import LegSubsystem
from hydraulics.mechanics import MovingMass
from hydraulics.plant import Plant, assemble_plant
from hydraulics.rest import solve_rest


def build_circuit_plant(params, options, *, mass: float) -> Plant:
    """The one-leg circuit plant (states y, v, the leg's, pS; inputs u, udir; load F_L).

    Parameters
    ----------
    params : HSDParams
        ``actuator.y_s`` is the stroke at y = 0, m.
    options : ModelOptions
        Any options; ``directional`` is set.
    mass : float
        Moved mass, kg.

    Returns
    -------
    Plant
    """
    options = dataclasses.replace(options, directional=True)
    leg = LegSubsystem(params, options)
    return assemble_plant(MovingMass(m=float(mass)), [leg],
                          supply=SupplyNode(params, volumes=options.volumes))


def circuit_rest_state(plant: Plant, *, W: float) -> np.ndarray:
    """The circuit plant at rest under the axial load W (N), valves centred, damper shut.

    y = v = 0, no tube flow, the gas at p_A, the spool centred; p_A, p_B, p_S solve the
    force balance, the rod side's flow balance (a closed centre's leakage P -> B
    against B -> T holds p_B near (p_S + p_T) / 2; a B -> T centre near p_T) and the
    supply's (the pump's flow over the relief valve less the leakage). Chamber A is
    not balanced: the piston seal's leakage drains it (what a locked leg drifts by).
    """
    leg = plant.legs[0]
    x = np.asarray(plant.rest_state(W=W, u=0.0).tolist()
                   + [SupplyNode(leg.params).rest_pressure()], dtype=float)
    iA, iB, iS = plant.index("pA"), plant.index("pB"), plant.index("pS")
    ipa = plant.index("pa") if "pa" in plant.state_names else None

    cols = [iA, iB, iS]

    def fill(z):
        xx = x.copy()
        xx[cols] = z * 1e6
        if ipa is not None:
            xx[ipa] = xx[iA]
        return xx

    T = np.zeros((plant.nx, 3))
    T[cols, [0, 1, 2]] = 1e6
    if ipa is not None:
        T[ipa] = T[iA]
    return solve_rest(plant=plant, fill=fill, T=T, rows=[1, iB, iS], row_scale=[1e2, 1e6, 1e6],
                      u=np.zeros(plant.nu), loads=[W], z0=x[cols] / 1e6, tol=1e-12,
                      what=f"the leg circuit's rest state under {W:g} N")


__all__ = ["build_circuit_plant", "circuit_rest_state"]
