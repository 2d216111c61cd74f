"""The machine on uneven ground: its tracks and its four feet, each on its own ground.

:class:`GroundedPlatform` is a mechanical load for :func:`hydraulics.plant.assemble_plant`:
the rigid platform (:class:`hydraulics.platform.RigidPlatform`, small rotations, z up)
with each leg's rod and foot an unsprung mass (:class:`hydraulics.feet.FootedPlatform`),
and the tracked undercarriage standing on its two track footprints. Here q = (z, roll,
pitch) is absolute: z the height of the pivot-plane centre above the track plane (the
ground under the tracks, through the world origin), roll and pitch from the horizontal.

* The track plane may be sloped: its height at (x, y) is roll_g y - pitch_g x.
* Track contacts: :class:`TrackParams` points on each track, each a unilateral contact
  (the feet's law): penetration d_k = (roll_g - roll) y_k - (pitch_g - pitch) x_k
  + bottom - z, force k_t h(d_k) + c_t s(d_k) d_k'.
* Feet: w_i is foot i's axial displacement (up) from its reference position, the
  machine at q_ref = (bottom, 0, 0) and the leg at the run's reference stroke; the leg's
  compression is y_i = J_i (q - q_ref) + w_i. The foot's penetration of its ground at
  w_i = 0, d0_i (m, negative = a gap), is a load channel, so one compiled plant serves
  every ground; d_i = d0_i - w_i cos(alpha_i) as the feet's.

The load channels are Q (N, N m, N m), d0_1..d0_4 (m) and the ground's roll and pitch
(rad). ``docs/leveling.md`` gives the geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hydraulics.feet import FootedPlatform
from hydraulics.laws import contact_force, contact_ramp
from hydraulics.platform import Q_NAMES, ROBOT_MASS_NAMES
from rbs_base.errors import ParameterError


@dataclass(frozen=True)
class TrackParams:
    """The undercarriage's contact with the ground, and the legs' reach (assumptions).

    Attributes
    ----------
    gauge : float
        Distance between the two tracks' centre lines, m (1.1: the 1.4 m wide carrier
        of the platform file with 0.3 m tracks).
    contact_x : tuple of float
        x of the contact points along each track, m (four over the 2.6 m carrier's
        2.4 m ground length).
    bottom : float
        Depth of the track's ground contact below the pivot plane, m (0.75: the carrier's
        box, centre 0.45 m below, 0.6 m high).
    stiffness : float
        Vertical stiffness of one contact point, N/m (8.75e5: 7e6 N/m for all eight, a
        5 mm sinkage of the 3.6 t machine on rubber pads; assumption).
    damping : float
        Damping of one contact point in contact, N s/m (1.2e4: damping ratio ~0.3 of the
        machine's heave on its tracks; assumption).
    width : float
        Smoothing width of the contact law, m (1e-4).
    foot_clearance : float
        Height of a foot's sole above the track plane with its leg at stroke 0 and the
        machine on level ground (tracks unloaded), m (0.15; assumption).
    """

    gauge: float = 1.1
    contact_x: tuple = (-1.2, -0.4, 0.4, 1.2)
    bottom: float = 0.75
    stiffness: float = 8.75e5
    damping: float = 1.2e4
    width: float = 1e-4
    foot_clearance: float = 0.15

    def __post_init__(self) -> None:
        for name, unit in (("gauge", "m"), ("bottom", "m"), ("stiffness", "N/m"),
                           ("width", "m"), ("foot_clearance", "m")):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(f"track {name} = {v!r} {unit} must be > 0")
        if not (math.isfinite(self.damping) and self.damping >= 0):
            raise ParameterError(f"track damping = {self.damping!r} N s/m must be >= 0")
        if len(self.contact_x) < 4:
            raise ParameterError("each track needs at least four contact points")
        if self.foot_clearance >= self.bottom:
            raise ParameterError(f"foot clearance {self.foot_clearance} m must be below the "
                                 f"track bottom's depth {self.bottom} m")

    @property
    def points(self) -> np.ndarray:
        """(x, y) of every contact point, m, (2 n, 2): the left track's, then the right's."""
        x = np.asarray(self.contact_x, dtype=float)
        half = self.gauge / 2
        return np.vstack([np.column_stack([x, np.full(x.size, half)]),
                          np.column_stack([x, np.full(x.size, -half)])])

    def to_dict(self) -> dict:
        """SI entries for sidecars."""
        return {"track_gauge_m": self.gauge, "track_contact_x_m": list(self.contact_x),
                "track_bottom_m": self.bottom, "track_stiffness_N_m": self.stiffness,
                "track_damping_N_s_m": self.damping, "track_width_m": self.width,
                "foot_clearance_m": self.foot_clearance}


@dataclass(frozen=True, eq=False)
class GroundedPlatform(FootedPlatform):
    """The platform on its feet and its tracks over uneven ground (module docstring).

    Attributes
    ----------
    tracks : TrackParams
    """

    tracks: TrackParams = TrackParams()

    @property
    def load_names(self) -> tuple:
        """Q (N, N m, N m), each foot's initial penetration d0_i (m), the ground's slope
        (rad); with the robot riding, its generalised-mass entries last."""
        return (*Q_NAMES, *(f"d0_{i + 1}" for i in range(self.n_legs)),
                "ground_roll", "ground_pitch",
                *(ROBOT_MASS_NAMES if self.body.robot_inertia else ()))

    def _contact(self, x, F):
        _, w, wd = self._split(x)
        eps = self.feet.width
        out = []
        for i in range(self.n_legs):
            ca_i = math.cos(self.inclination[i])
            d = F[3 + i] - w[i] * ca_i
            out.append((d, -wd[i] * ca_i, contact_ramp(d, eps)))
        return out

    def _track_contacts(self, x, F):
        """(penetration, rate, ramp, x_k, y_k) of every track point (CasADi)."""
        n = self.n_legs
        g_roll, g_pitch = F[3 + n], F[4 + n]
        tr = self.tracks
        out = []
        for xk, yk in tr.points:
            d = (g_roll - x[1]) * yk - (g_pitch - x[2]) * xk + tr.bottom - x[0]
            dd = -x[4] * yk + x[5] * xk - x[3]
            out.append((d, dd, contact_ramp(d, tr.width), xk, yk))
        return out

    def track_force(self, x, F):
        """Each track point's vertical force, N (CasADi)."""
        tr = self.tracks
        return [contact_force(d, dd, k=tr.stiffness, c=tr.damping, eps=tr.width, ramp=s)
                for d, dd, s, _, _ in self._track_contacts(x, F)]

    def dynamics(self, x, leg_forces, F):
        """The feet's dynamics with the tracks' forces added to the body's Q."""
        N = self.track_force(x, F)
        pts = self.tracks.points
        Q = [F[0] + sum(N), F[1] + sum(Nk * pts[k, 1] for k, Nk in enumerate(N)),
             F[2] - sum(Nk * pts[k, 0] for k, Nk in enumerate(N))]
        F2 = ca.vertcat(*Q, F[3:])
        return super().dynamics(x, leg_forces, F2)

    def dissipated_power(self, x, F):
        """Feet's and tracks' contact damping, W (CasADi)."""
        tr = self.tracks
        return super().dissipated_power(x, F) + sum(
            tr.damping * s * dd * dd for _, dd, s, _, _ in self._track_contacts(x, F))

    def penetration(self, x: np.ndarray, loads: np.ndarray) -> np.ndarray:
        """Each foot's penetration per sample, m (N, n): <= 0 off the ground."""
        x = np.asarray(x, dtype=float)
        F = np.asarray(loads, dtype=float).reshape(x.shape[0], -1)
        n = self.n_legs
        return F[:, 3:3 + n] - x[:, 6:6 + n] * np.cos(self.inclination)[None, :]

    def track_penetration(self, x: np.ndarray, loads: np.ndarray) -> np.ndarray:
        """Each track point's penetration per sample, m (N, 2 n_x)."""
        x = np.asarray(x, dtype=float)
        F = np.asarray(loads, dtype=float).reshape(x.shape[0], -1)
        n = self.n_legs
        pts = self.tracks.points
        return ((F[:, 3 + n:4 + n] - x[:, 1:2]) * pts[None, :, 1]
                - (F[:, 4 + n:5 + n] - x[:, 2:3]) * pts[None, :, 0]
                + self.tracks.bottom - x[:, 0:1])

    def stored_energy(self, x: np.ndarray, loads: np.ndarray) -> dict:
        """Not provided: the leveling runs check oil and statics, not energy."""
        raise NotImplementedError("stored energy of the grounded platform is not provided")

    @property
    def q_ref(self) -> np.ndarray:
        """The reference pose (bottom, 0, 0): level, tracks touching, unloaded."""
        return np.array([self.tracks.bottom, 0.0, 0.0])

    def leg_kinematics(self, x):
        """Each leg's compression y_i = J_i (q - q_ref) + w_i and its rate."""
        _, w, wd = self._split(x)
        off = self.J @ self.q_ref
        return [(y - off[i] + w[i], v + wd[i])
                for i, (y, v) in enumerate(self.body.leg_kinematics(x[:6]))]

    def rest_state(self) -> list[float]:
        """The reference pose at rest (the leveling runs solve the tracks' static pose)."""
        return [*self.q_ref.tolist(), 0.0, 0.0, 0.0] + [0.0] * (2 * self.n_legs)


__all__ = ["GroundedPlatform", "TrackParams"]
