"""Feet on the ground: the platform on four legs whose feet are unilateral contacts.

Each leg's rod and foot are an unsprung mass m_f that moves along the leg's axis by w_i
(m, up positive, from its static position); the leg's compression becomes
y_i = J_i q + w_i. The foot stands on the ground through a vertical contact of
stiffness k_c and damping c_c (``docs/platform.md`` §9), unilateral and smoothed over a
penetration width eps:

    N_i = k_c h(delta_i) + c_c s(delta_i) d(delta_i)/dt,   delta_i = delta0_i - w_i cos(alpha_i)

with h(d) = 0 (d <= 0), d^2 / (2 eps) (0 < d < eps), d - eps/2 (d >= eps) (C1, with the
exact potential H) and s(d) = clip(d / eps, 0, 1). Foot: m_f w'' = N_i cos(alpha_i) - F_i
- m_f g cos(alpha_i), F_i the leg's axial force. At rest N_i = F_i / cos(alpha_i) + m_f g
sets the static penetration delta0_i. A foot with delta_i <= 0 is off the ground: its leg
hangs (the unsprung mass keeps it a proper ODE) and it lands again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hydraulics.laws import contact_force, contact_potential, contact_ramp
from hydraulics.platform import PLATFORM_SCALE, Q_NAMES, ROBOT_MASS_NAMES, RigidPlatform
from rbs_base.constants import GRAVITY
from rbs_base.errors import ParameterError

#: Upper ends of the feet's parameters (key, unit, limit, why): beyond them the numbers
#: describe no foot (the run would give zeros or NaN, not an error).
FOOT_LIMITS = (
    ("stiffness", "N/m", 1e12, "100x a rigid pad on concrete, 8.8e9 N/m"),
    ("unsprung_mass", "kg", 1e3, "a rod and foot heavier than a third of the platform"),
    ("width", "m", 1e-2, "the contact's smoothing, a 10 mm band"),
)


@dataclass(frozen=True)
class FootParams:
    """The feet's contact with the ground and their unsprung mass (assumptions).

    Attributes
    ----------
    stiffness : float
        Vertical contact stiffness, N/m (1e9: an order below the 8.8e9 N/m of a rigid
        0.25 m square pad on a concrete half-space, 2 E a / (1 - nu^2) with E = 30 GPa,
        nu = 0.2, a = 0.141 m, for the pad plate's and the foot joint's compliance).
    damping_ratio : float
        Damping ratio of the foot on its contact, - (0.2, assumption); c_c =
        2 zeta sqrt(k_c m_f).
    unsprung_mass : float
        Rod and foot of one leg, kg (30: a 40 mm steel rod of 0.6 m, 6 kg, and a 0.25 m
        square foot with its ball joint, about 24 kg; assumption). It is in addition to
        the platform file's masses.
    width : float
        Penetration width of the smoothed contact law, m (1e-6).
    """

    stiffness: float = 1e9
    damping_ratio: float = 0.2
    unsprung_mass: float = 30.0
    width: float = 1e-6

    def __post_init__(self) -> None:
        for name, unit in (("stiffness", "N/m"), ("unsprung_mass", "kg"), ("width", "m")):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(f"foot {name.replace('_', ' ')} = {v!r} {unit} must be > 0")
        for name, unit, hi, why in FOOT_LIMITS:
            v = getattr(self, name)
            if v > hi:
                raise ParameterError(f"foot {name.replace('_', ' ')} = {v:g} {unit} is above "
                                     f"{hi:g} {unit} ({why})")
        if not (math.isfinite(self.damping_ratio) and self.damping_ratio >= 0):
            raise ParameterError(f"foot damping ratio = {self.damping_ratio!r} must be >= 0")

    @property
    def damping(self) -> float:
        """c_c = 2 zeta sqrt(k_c m_f), N s/m."""
        return 2.0 * self.damping_ratio * math.sqrt(self.stiffness * self.unsprung_mass)

    def to_dict(self) -> dict:
        """SI entries for sidecars."""
        return {"contact_stiffness_N_m": self.stiffness, "contact_damping_ratio": self.damping_ratio,
                "contact_damping_N_s_m": self.damping, "unsprung_mass_kg": self.unsprung_mass,
                "contact_width_m": self.width}


def static_penetration(N0, *, stiffness: float, width: float) -> np.ndarray:
    """delta0 with k_c h(delta0) = N0 (N0 >= 0, N), m (NumPy; the plant uses the same law)."""
    x = np.asarray(N0, dtype=float) / stiffness
    return np.where(x >= width / 2, x + width / 2, np.sqrt(2 * width * np.maximum(x, 0.0)))


#: Scale of the foot states (1 um, 1 mm/s).
FOOT_SCALE = {"w": 1e-6, "wd": 1e-3}


def _static_penetration_sx(N0, *, stiffness: float, width: float):
    x = N0 / stiffness
    return ca.if_else(x >= width / 2, x + width / 2, ca.sqrt(2 * width * ca.fmax(x, 0.0)))


@dataclass(frozen=True, eq=False)
class FootedPlatform:
    """The rigid platform (:class:`hydraulics.platform.RigidPlatform`) on feet in contact.

    The static vertical foot forces N0_i (N) are load channels after the generalised
    force, constant over a run: they set each foot's static penetration, so that one
    compiled plant serves every static state.

    Attributes
    ----------
    body : RigidPlatform
    feet : FootParams
    inclination : ndarray (n,)
        alpha_i, rad.
    g : float
        m/s^2.
    """

    body: RigidPlatform
    feet: FootParams
    inclination: np.ndarray
    g: float = GRAVITY

    def __post_init__(self) -> None:
        n = self.body.n_legs
        a = np.broadcast_to(np.asarray(self.inclination, dtype=float), (n,)).copy()
        object.__setattr__(self, "inclination", a)

    @property
    def n_legs(self) -> int:
        """Number of legs."""
        return self.body.n_legs

    @property
    def J(self) -> np.ndarray:
        """The body's leg Jacobian."""
        return self.body.J

    @property
    def mass_matrix(self) -> np.ndarray:
        """The body's mass matrix."""
        return self.body.mass_matrix

    @property
    def load_names(self) -> tuple:
        """Q_z, Q_roll, Q_pitch (N, N m, N m), then each foot's static force N0_i (N)."""
        return (*Q_NAMES, *(f"N0_{i + 1}" for i in range(self.n_legs)),
                *(ROBOT_MASS_NAMES if self.body.robot_inertia else ()))

    @property
    def state_names(self) -> tuple:
        """The body's states, then each foot's w (m) and wd (m/s)."""
        n = self.n_legs
        return (*self.body.state_names, *(f"foot{i + 1}.w" for i in range(n)),
                *(f"foot{i + 1}.wd" for i in range(n)))

    @property
    def state_scale(self) -> np.ndarray:
        """Scale of the states in SI."""
        n = self.n_legs
        return np.concatenate([[PLATFORM_SCALE[s] for s in self.body.state_names],
                               [FOOT_SCALE["w"]] * n, [FOOT_SCALE["wd"]] * n])

    def static_loads(self, static_leg_forces) -> np.ndarray:
        """N0_i = F_i / cos(alpha_i) + m_f g: the vertical foot forces at rest, N."""
        F = np.asarray(static_leg_forces, dtype=float).reshape(self.n_legs)
        return F / np.cos(self.inclination) + self.feet.unsprung_mass * self.g

    def _split(self, x):
        n = self.n_legs
        return x[:6], x[6:6 + n], x[6 + n:6 + 2 * n]

    def leg_kinematics(self, x):
        """Each leg's compression y_i = J_i q + w_i and its rate."""
        xb, w, wd = self._split(x)
        return [(y + w[i], v + wd[i]) for i, (y, v) in enumerate(self.body.leg_kinematics(xb))]

    def _contact(self, x, F):
        """(penetration, its rate, ramp s) of each foot (CasADi)."""
        _, w, wd = self._split(x)
        k, eps = self.feet.stiffness, self.feet.width
        out = []
        for i in range(self.n_legs):
            ca_i = math.cos(self.inclination[i])
            d0 = _static_penetration_sx(F[3 + i], stiffness=k, width=eps)
            d = d0 - w[i] * ca_i
            out.append((d, -wd[i] * ca_i, contact_ramp(d, eps)))
        return out

    def contact_force(self, x, F):
        """Vertical contact force N_i of each foot, N (CasADi)."""
        k, c, eps = self.feet.stiffness, self.feet.damping, self.feet.width
        return [contact_force(d, dd, k=k, c=c, eps=eps, ramp=s) for d, dd, s in self._contact(x, F)]

    def dynamics(self, x, leg_forces, F):
        """dx/dt: the body under Q and the legs, each foot under its leg, contact, weight."""
        xb, _, wd = self._split(x)
        body = self.body.dynamics(xb, leg_forces, F)
        m = self.feet.unsprung_mass
        N = self.contact_force(x, F)
        acc = []
        for i, terms in enumerate(leg_forces):
            Fi = sum(terms[1:], terms[0])
            ca_i = math.cos(self.inclination[i])
            acc.append((N[i] * ca_i - Fi - m * self.g * ca_i) / m)
        return ca.vertcat(body, *[wd[i] for i in range(self.n_legs)], *acc)

    def input_power(self, x, F):
        """Q . qdot plus gravity's power on the feet, W."""
        xb, _, wd = self._split(x)
        m = self.feet.unsprung_mass
        return self.body.input_power(xb, F) - sum(
            m * self.g * math.cos(self.inclination[i]) * wd[i] for i in range(self.n_legs))

    power_names = ("contact",)

    def dissipated_power(self, x, F):
        """Contact damping power c s(delta) delta_dot^2 of all feet, W (CasADi)."""
        c = self.feet.damping
        return sum(c * s * dd * dd for _, dd, s in self._contact(x, F))

    def kinetic_energy(self, x: np.ndarray) -> np.ndarray:
        """Body and feet, J, per sample."""
        x = np.asarray(x, dtype=float)
        n = self.n_legs
        wd = x[:, 6 + n:6 + 2 * n]
        return self.body.kinetic_energy(x[:, :6]) + 0.5 * self.feet.unsprung_mass * (wd**2).sum(axis=1)

    def penetration(self, x: np.ndarray, loads: np.ndarray) -> np.ndarray:
        """delta_i per sample, m (N, n): <= 0 means the foot is off the ground."""
        x = np.asarray(x, dtype=float)
        F = np.asarray(loads, dtype=float).reshape(x.shape[0], -1)
        n = self.n_legs
        d0 = static_penetration(F[:, 3:3 + n], stiffness=self.feet.stiffness, width=self.feet.width)
        return d0 - x[:, 6:6 + n] * np.cos(self.inclination)[None, :]

    def stored_energy(self, x: np.ndarray, loads: np.ndarray) -> dict:
        """Contact springs' energy k_c H(delta), J, per sample (``contact``), and the body's
        own (the robot's kinetic energy when it rides the platform)."""
        d = self.penetration(x, loads)
        out = self.body.stored_energy(np.asarray(x, dtype=float)[:, :6], loads)
        out["contact"] = self.feet.stiffness * contact_potential(d, self.feet.width).sum(axis=1)
        return out

    def extra_work(self, t, x, loads) -> float:
        """The body's (:meth:`hydraulics.platform.RigidPlatform.extra_work`), J."""
        return self.body.extra_work(t, np.asarray(x, dtype=float)[:, :6], loads)

    def rest_state(self) -> list[float]:
        """q = 0 and every foot at its static penetration, at rest."""
        return [0.0] * (6 + 2 * self.n_legs)


__all__ = ["FOOT_SCALE", "FootParams", "FootedPlatform", "static_penetration"]
