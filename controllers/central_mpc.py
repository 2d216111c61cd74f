"""One MPC for the platform's four valves: ``central-mpc`` and ``central-mpc-preview``.

The decentralised controllers (:class:`controllers.platform_control.DecentralisedMPC`)
give each leg its own one-leg model and its quasi-static share of the plan; the legs do
not see one another. This controller predicts with the platform's own model (the rigid
platform, the feet, the four legs with their dampers and spool lags: the plant's
equations) and chooses the four commands together, so that a leg's load includes what the
heave, roll and pitch modes pass between the legs.

- *measurements*: the platform's eight sensors, each leg's stroke (a combination of the
  platform's states through the leg kinematics) and its p_A;
- *filter*: the extended Kalman filter of :mod:`controllers.mpc` on the platform model, the
  load the plan plus three generalised-force errors d = (dQ_z N, dQ_roll N m, dQ_pitch N m),
  each a random walk. Every leg's two closed-chamber oil invariants are removed from the
  filter: its covariance is projected onto the states that keep them (they are set by the
  rest state and conserved by the model, so no measurement may move them);
- *cost*: J_eval on the platform (each leg's stroke, rate, p_A against its own static
  p_A, damper flow, summed over the legs) at the grid's nodes, plus the move weight per
  valve;
- *real-time iteration*: :class:`controllers.mpc.RealTimeIteration`, the same grid, solver
  and settings as the one-leg MPC; 56 commands per QP.

The model is the plant's (the nominal case: the comparison's decentralised MPCs model
each leg with the mean leg's mass, within the robustness study's +-30 %).
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np

from controllers.platform_control import PlatformSensors, leg_motion_matrix
from rbs_base.errors import ParameterError

#: The filter's load errors: scale in P, random walk and white noise per sample
#: (N, N m, N m): the one-leg filter's 300 N and 100 N per leg, for four legs about 1 m
#: from the centre (the sum of four independent legs' errors: twice one leg's).
D_SCALE = (1000.0, 1000.0, 1000.0)
D_STEP_STD = (600.0, 600.0, 600.0)
D_WHITE_STD = (200.0, 200.0, 200.0)
#: Initial standard deviations of the platform's own states: pose (m, rad), rates
#: (m/s, rad/s), foot deflections (m) and rates (m/s); the legs' from MPCSettings.
POSE_STD = (1e-5, 1e-5, 1e-5)
RATE_STD = (1e-3, 1e-3, 1e-3)
FOOT_STD = (1e-7, 1e-4)


def platform_cost_rows(plant) -> np.ndarray:
    """The cost's rows (16, nx): leg i's stroke, rate, p_A and damper flow, leg after leg.

    The strokes and rates are the leg kinematics' rows (``plant.leg_motion`` is linear in
    the platform's small motion).
    """
    n_leg = len(plant.legs)
    Jm = leg_motion_matrix(plant)
    rows = []
    for i in range(n_leg):
        pa, qc = np.zeros(plant.nx), np.zeros(plant.nx)
        pa[plant.index(f"leg{i + 1}.pA")] = 1.0
        qc[plant.index(f"leg{i + 1}.qc")] = 1.0
        rows += [Jm[i], Jm[n_leg + i], pa, qc]
    return np.array(rows)


def invariant_projection(plant, x0, scale) -> np.ndarray:
    """Projector (n, n) onto the scaled states that keep the plant's invariants at x0.

    ``scale`` (n,) the filter's state scale (x = scale z). The invariants' gradients in z
    are scale * dc/dx; the projector removes their span.
    """
    x = ca.SX.sym("x", plant.nx)
    Jc = np.asarray(ca.Function("jc", [x], [ca.jacobian(plant.invariants(x), x)])(x0))
    Cz = Jc * np.asarray(scale, dtype=float)[None, :]
    Q, _ = np.linalg.qr(Cz.T)
    return np.eye(plant.nx) - Q @ Q.T


class CentralMPC(PlatformSensors):
    """The platform's MPC (module docstring): four valve commands per sample.

    Parameters
    ----------
    preview : bool
        The planned generalised force over the horizon (``central-mpc-preview``) or the
        static one held (``central-mpc``).
    u_start : float or array_like (4,)
        The first guess and the commands before the first sample, V.
    settings : MPCSettings, optional
        The one-leg MPC's (grid, solver, move weight, iterations; ``preview`` is set here).
    noise : hydraulics.sensors.SensorNoise, optional
    """

    def __init__(self, *, preview: bool, u_start=1.5, settings=None, noise=None,
                 Tp: float = 1e-3) -> None:
        from controllers.mpc import MPCSettings
        from hydraulics.sensors import SensorNoise

        self.settings = replace(settings or MPCSettings(), preview=bool(preview))
        s = self.settings
        if abs(float(s.grid_ms[0]) * 1e-3 - Tp) > 1e-12:
            raise ParameterError(f"MPC grid_ms[0] = {s.grid_ms[0]} ms must equal T_p = "
                                 f"{Tp * 1e3:g} ms (the first interval is the one applied)")
        self.u_start = np.broadcast_to(np.asarray(u_start, dtype=float), (4,)).copy()
        self.name = "central-mpc-preview" if preview else "central-mpc"
        self.sensor_noise = SensorNoise() if noise is None else noise
        self.Tp = float(Tp)
        self.grid_s = tuple(float(h) * 1e-3 for h in s.grid_ms)
        self.preview = int(round(sum(self.grid_s) / self.Tp)) if s.preview else 1
        self._nodes = np.rint(np.cumsum(self.grid_s) / self.Tp).astype(int)
        self.plant_options = {"valve_lag": True}
        self.rti = None

    @property
    def failures(self) -> int:
        """QPs that failed in the run (the shifted guess kept)."""
        return 0 if self.rti is None else self.rti.failures

    def reset(self, plant, x0) -> None:
        from controllers.mpc import RealTimeIteration

        s = self.settings
        x0 = np.asarray(x0, dtype=float)
        u_max = float(plant.legs[0].params.valve.u_max)
        if np.any((self.u_start < 0) | (self.u_start > u_max)):
            raise ParameterError(f"MPC u_start = {self.u_start} V must be in 0..{u_max:g} V")
        nF = plant.nF
        L = np.zeros((nF, 3))
        L[:3, :3] = np.eye(3)  # the errors act on (Q_z, Q_roll, Q_pitch); the feet's
        # ground channels are known
        std_R = np.array([self.sensor_noise.position_std] * 4
                         + [self.sensor_noise.pressure_std] * 4)
        self.rti = rti = RealTimeIteration(
            plant, settings=s, grid_s=self.grid_s, cost_rows=platform_cost_rows(plant),
            load_map=L, meas=self.measurement_matrix(plant), R=std_R ** 2, d_scale=D_SCALE,
            d_step_std=D_STEP_STD, d_white_std=D_WHITE_STD, u_max=u_max)
        leg_sd = dict(zip(("pA", "pB", "qc", "pa"), s.initial_std[2:], strict=True))
        leg_sd["u_eff"] = 0.01
        sd = {"z": POSE_STD[0], "roll": POSE_STD[1], "pitch": POSE_STD[2], "vz": RATE_STD[0],
              "wroll": RATE_STD[1], "wpitch": RATE_STD[2], "w": FOOT_STD[0], "wd": FOOT_STD[1]}
        sd.update(leg_sd)
        std = np.array([sd[name.split(".")[-1]] for name in plant.state_names])
        n = plant.nx
        Pi = invariant_projection(plant, x0, rti.ekf_scale[:n])
        P0 = np.zeros((n + 3, n + 3))
        P0[:n, :n] = Pi @ np.diag((std / rti.ekf_scale[:n]) ** 2) @ Pi.T
        P0[n:, n:] = np.diag((np.asarray(D_STEP_STD) / rti.ekf_scale[n:]) ** 2)
        scale = np.concatenate([s.weights.scales(float(x0[plant.index(f"leg{i}.pA")]))
                                for i in range(1, 5)])
        u_eff = [float(x0[plant.index(f"leg{i}.u_eff")]) for i in range(1, 5)]
        rti.reset(x0=x0, P0=P0, scale=scale, u_start=self.u_start, u_prev=u_eff)
        self.F_now = self.F_static = None
        self.log = {"d_hat": [], "J_pred": []}

    def _plan(self, pv) -> np.ndarray:
        """The planned loads at the grid's nodes, (nF, N + 1)."""
        if self.settings.preview:
            return np.vstack([self.F_now, pv[self._nodes - 1]]).T
        return np.repeat(self.F_static[:, None], len(self.grid_s) + 1, axis=1)

    def step(self, k, t, y_m, preview):
        pv = np.asarray(preview, dtype=float)
        if self.F_now is None:  # the first sample: the loads then are the static ones
            self.F_now, self.F_static = pv[0].copy(), pv[0].copy()
        plan = self._plan(pv)
        u, d_hat, J = self.rti.step(np.asarray(y_m, dtype=float), plan)
        if self.settings.preview:
            self.F_now = plan[:, 1].copy()
        self.log["d_hat"].append(d_hat)
        self.log["J_pred"].append(J)
        return u


__all__ = ["CentralMPC", "invariant_projection", "platform_cost_rows"]
