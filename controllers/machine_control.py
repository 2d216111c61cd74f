"""The machine's work under a damper controller: the leveling's phase machine at its own
rate and a causal platform controller (the registry's MPCs) at its 1 ms, as one controller
of the driver's protocol, on the leveling plant.

How the two share the machine:

- *sensors*: one set, the leveling's (four stroke and four p_A transducers, the
  inclinometer). The damper controller reads the same noisy transducers: p_A as read, and
  each leg's stroke as the change since the work's start on top of the stroke its model
  has at rest (the reference is the true stroke at the work's start: what the machine
  reads averaged over the seconds it stands locked before the robot moves);
- *rates*: the phase machine (its inclinometer filter, its amplifier ramps, its checks
  between bricks) runs every ``leveling.Tp / damper.Tp`` samples, its commands held in
  between; the damper controller runs every sample;
- *valves*: the directional valves, the pump's unloading, the preload valves and rod
  locks are the phase machine's; the damping valves are the damper controller's in the
  phase ``cycle``, scaled by the phase machine's own opening (0 while it re-levels with
  the damping valves shut, its ramp after it), so that a re-level works as with a fixed
  command;
- *model*: the damper controller is built and reset on its own model (the platform on its
  four legs and feet at the machine's operating point, spool lag on: what ``control
  simulate --platform --operating-point`` runs on) with that model's planned loads; the
  leveling plant it drives has tracks, directional valves and the supply besides.
"""

from __future__ import annotations

import numpy as np

from controllers.base import PythonController
from rbs_base.errors import ParameterError


class MachineController(PythonController):
    """The phase machine and a damper controller in one (module docstring).

    Parameters
    ----------
    leveling : controllers.leveling.LevelingController
        The phase machine, already run to the verified lock (not reset here: the work
        continues its state).
    damper : PythonController
        A platform controller with ``measurement_matrix(plant)`` (the platform's eight
        sensors) and ``Tp`` dividing ``leveling.Tp``.
    model_plant : hydraulics.plant.Plant
        The damper controller's model.
    model_x0 : ndarray (model_plant.nx,)
        Its rest state at the operating point.
    model_loads : ndarray (N, model_plant.nF)
        Its planned loads on the work's grid (the preview's source).
    strokes0 : ndarray (4,)
        The legs' strokes at the work's start, m.
    """

    def __init__(self, *, leveling, damper, model_plant, model_x0, model_loads,
                 strokes0) -> None:
        ratio = float(leveling.Tp) / float(damper.Tp)
        n = int(round(ratio))
        if n < 1 or abs(ratio - n) > 1e-9:
            raise ParameterError(f"{damper.name}: its sample time {damper.Tp:g} s must divide "
                                 f"the leveling's {leveling.Tp:g} s")
        self.lev, self.dam, self.n_lev = leveling, damper, n
        self.Tp = float(damper.Tp)
        self.name = f"{leveling.name} + {damper.name}"
        self.measurements = leveling.measurements
        self.sensor_noise = leveling.sensor_noise
        self.model_plant = model_plant
        self.model_x0 = np.asarray(model_x0, dtype=float)
        C = np.asarray(damper.measurement_matrix(model_plant), dtype=float)
        self.y_rest = (C @ self.model_x0)[:4]
        self.strokes0 = np.asarray(strokes0, dtype=float)
        from controllers.loop import preview_windows

        self.npv = int(damper.preview)
        nF = model_plant.nF
        self.windows = preview_windows(np.asarray(model_loads, dtype=float), self.npv,
                                       max(1, self.npv * nF))
        self.phases: list = []

    @property
    def failures(self) -> int:
        """The damper controller's failed solves (its QPs)."""
        return int(getattr(self.dam, "failures", 0))

    @property
    def events(self) -> dict:
        return self.lev.events

    def measurement_function(self, plant):
        """The phase machine's (its strokes, p_A and tilt from the plant's state)."""
        return self.lev.measurement_function(plant)

    def noise(self, n: int, seed: int) -> np.ndarray:
        return self.lev.noise(n, seed)

    def reset(self, plant, x0) -> None:
        """The damper controller on its model; the phase machine goes on where it was."""
        names = plant.input_names
        self.i_damp = [names.index(f"leg{i}.u") for i in range(1, 5)]
        self.dam.reset(self.model_plant, self.model_x0)
        self._k = 0
        self.u_lev = None

    def sensor(self, y, n):
        """The transducers as read (y + n), the inclinometer through the phase machine's
        filter at its samples (held between)."""
        m = np.asarray(y, dtype=float) + np.asarray(n, dtype=float)
        if self._k % self.n_lev == 0:
            self.m_lev = self.lev.sensor(y, n)
        m[8:10] = self.m_lev[8:10]
        return m

    def damper_measurement(self, y_m) -> np.ndarray:
        """The damper controller's eight readings from the machine's: its model's strokes
        (the change since the work's start on the model's rest) and p_A."""
        dy = -(np.asarray(y_m[:4], dtype=float) - self.strokes0)   # stroke out = y in
        return np.concatenate([self.y_rest + dy, y_m[4:8]])

    def step(self, k, t, y_m, preview):
        if self._k % self.n_lev == 0:
            self.u_lev = np.asarray(self.lev.step(k, t, self.m_lev, preview), dtype=float)
        window = self.windows[min(k, self.windows.shape[0] - 1)]
        u_d = np.asarray(self.dam.step(k, t, self.damper_measurement(y_m),
                                       window.reshape(max(1, self.npv), -1)), dtype=float)
        u = self.u_lev.copy()
        if self.lev.phase == "cycle":
            # the phase machine's opening: 1 when open, 0 in a re-level, its ramp after
            s = self.lev.s
            frac = 1.0 if s.damper_u <= 0 else float(u[self.i_damp[0]]) / s.damper_u
            u[self.i_damp] = np.clip(frac, 0.0, 1.0) * np.broadcast_to(u_d, (4,))
        self.phases.append(self.lev.phase)
        self._k += 1
        return u

    def done(self) -> bool:
        return self.lev.done()


__all__ = ["MachineController"]
