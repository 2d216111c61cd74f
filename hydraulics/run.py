"""What every run of a plant gives, whatever the plant and whoever drove it.

:class:`PlantRun` is the base of the project's run records: the one-leg
:class:`hydraulics.simulate.SimResult`, the platform's
:class:`hydraulics.platform_sim.PlatformRun`, the leveling's
:class:`controllers.leveling.LevelingRun` and the leg move's
:class:`controllers.leg_move.LegMoveResult`. Each keeps the fields its own study needs
(the metrics, the placements, the phases); through the base every one of them answers the
same questions, in SI and with arrays shaped (time, channel): the sample times, the
states, the plant inputs, the loads, and any state by its plant name.
"""

from __future__ import annotations

import numpy as np


class PlantRun:
    """The shared part of a run record (module docstring).

    A subclass provides ``t`` (N,) s and ``x`` (N, nx) SI, and either ``state_names`` or
    a ``plant``; it may override :meth:`inputs` and :meth:`load_history` where its
    own fields name them differently.
    """

    @property
    def names(self) -> tuple:
        """The plant's state names (the columns of ``x``)."""
        own = self.__dict__.get("state_names")
        return tuple(own) if own is not None else tuple(self.plant.state_names)

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(np.asarray(self.t).size)

    def state(self, name: str) -> np.ndarray:
        """One state's time series by its plant name (``"pA"``, ``"leg2.pA"``, ``"pitch"``), SI."""
        try:
            i = self.names.index(name)
        except ValueError:
            raise KeyError(f"no state {name!r}: the run's states are {self.names}") from None
        return np.asarray(self.x)[:, i]

    def inputs(self) -> np.ndarray:
        """The plant inputs at every sample, (N, nu), in the plant's input units (V)."""
        return np.asarray(self.u, dtype=float).reshape(self.n_samples, -1)

    def load_history(self) -> np.ndarray:
        """The plant's load channels at every sample, (N, nF) (N, N m)."""
        return np.asarray(self.loads, dtype=float).reshape(self.n_samples, -1)


__all__ = ["PlantRun"]
