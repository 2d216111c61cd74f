"""The sampled-controller protocol: measurements in, one command per valve out, every T_p.

A controller is an object with

* ``name`` (str), ``Tp`` (s): its sample time;
* ``measurements`` (tuple of plant state names, e.g. ``("y", "pA")``): what its sensors
  read; the driver gives it those states and a sample of its sensor noise;
* ``preview`` (int, >= 0): how many future samples of the planned load it wants
  (the robot's plan is known ahead); 0 for a feedback law;
* ``plant_options`` (dict): the one-leg model options it needs (``{"valve_lag": True}``
  for a controller that models the spool, ``{"damper": "none"}`` for the sealed leg),
  applied by :func:`controllers.loop.plant_for`;
* ``done()``: True once the run may end (a phase machine that has finished; the driver
  stops after that sample's plant step); ``events`` (dict of name to time, s), the
  instants the controller has announced, which may start loads of the scenario
  (:class:`controllers.loop.LoadTrigger`; the leveling's verified lock starts the
  robot's cycle);
* ``noise(n, seed)``: the sensor noise, shape (n, len(measurements)), in the units
  the controller's sensor model adds it in; ``sensor(y, n)`` (NumPy) is that model,
  ``y + n`` by default (SI);

and one of two ways to compute the command:

* :class:`CasadiController`: ``casadi_step(plant, x0)`` returns a :class:`ControllerStep`,
  a CasADi function ``(y, n, z, preview, P) -> (u, z_next, log)`` that applies its
  sensor model to the measured states y and the noise sample n itself; the driver puts
  it inside the compiled horizon with the plant step (as fast as a passive run);
* :class:`PythonController`: ``reset(plant, x0)`` and ``step(k, t, y_m, preview)`` with
  ``y_m = sensor(y, n)``, returning the command (V), called once per sample from Python
  between compiled plant steps (any code; slower, see ``docs/architecture.md`` for the
  measured cost).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class ControllerStep:
    """The CasADi form of one controller sample.

    Attributes
    ----------
    function : casadi.Function
        ``(y, n, z, preview, P) -> (u, z_next, log)``: the measured plant states (SI, in
        the order of the controller's ``measurements``) and this sample's sensor noise
        (as ``noise`` draws it), the controller's state z,
        the planned load over the preview (``preview`` x ``plant.nF``, N; one zero when
        the controller asks for none), the parameter vector P; the plant input u (one
        per valve, in the plant's input unit), the next state and the values to log.
    parameters : ndarray
        P, the numbers of this controller (so one compiled function serves every
        controller of the same structure).
    z0 : ndarray
        Controller state at the first sample.
    log_names : tuple of str
        Names of the rows of ``log``.
    log_units : dict
        Unit of each logged value.
    """

    function: ca.Function
    parameters: np.ndarray
    z0: np.ndarray
    log_names: tuple = ()
    log_units: dict = field(default_factory=dict)


class SampledController:
    """Common attributes of the protocol (module docstring); subclass one of the two."""

    name: str = "controller"
    Tp: float = 1e-3
    measurements: tuple = ()
    preview: int = 0
    plant_options: Mapping = MappingProxyType({})

    def noise(self, n: int, seed: int) -> np.ndarray:
        """Sensor noise samples, (n, len(measurements)); none by default."""
        return np.zeros((int(n), len(self.measurements)))

    def sensor(self, y: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Measurements from the measured states y (SI) and a noise sample n: y + n."""
        return np.asarray(y, dtype=float) + np.asarray(n, dtype=float)

    def done(self) -> bool:
        """Whether the run ends after this sample's plant step (a phase machine that has
        finished; Python controllers only). False by default: the scenario's whole grid."""
        return False

    def structure_key(self):
        """Hashable description of the controller's structure (numbers excluded), or None.

        Two controllers with equal keys share one compiled loop function; None: never
        shared (the default).
        """
        return None


class CasadiController(SampledController):
    """A controller written in CasADi, run inside the compiled horizon."""

    def casadi_step(self, plant, x0: np.ndarray) -> ControllerStep:
        """The controller's sample function for ``plant`` starting at the plant state x0."""
        raise NotImplementedError


class PythonController(SampledController):
    """A controller written in Python, called once per sample by the driver."""

    def reset(self, plant, x0: np.ndarray) -> None:
        """Prepare a run on ``plant`` from the plant state ``x0`` (SI)."""

    def step(self, k: int, t: float, y_m: np.ndarray, preview: np.ndarray):
        """Command(s) to hold over [t, t + Tp], V.

        Parameters
        ----------
        k : int
            Sample index.
        t : float
            Sample time, s.
        y_m : ndarray (len(measurements),)
            Measurements, SI, noise included.
        preview : ndarray (preview, nF)
            Planned load over the next ``preview`` samples, N.

        Returns
        -------
        float or ndarray (nu,)
        """
        raise NotImplementedError


__all__ = ["CasadiController", "ControllerStep", "PythonController", "SampledController"]
