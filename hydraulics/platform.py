"""The rigid platform on four legs: its mechanics, its static state, its plant and modes.

:class:`RigidPlatform` is a mechanical load for :func:`hydraulics.plant.assemble_plant`:
the small-motion coordinates q = (z, roll, pitch) of the leg-pivot-plane centre
(``docs/platform.md``), each leg's axial compression y = J q, the legs' axial forces
acting back as -J^T F, the external generalised force Q (gravity and the robot's
reaction: vertical force N, moments about x and y N m) as the plant's loads.

Four legs and three rigid-body equations leave the twist f1 - f2 - f3 + f4 free:
:func:`static_leg_forces` sets it (zero by default: today's least-squares split of
:mod:`machine.split`) or checks loads the user gives against the weight.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hydraulics.leg import LegSubsystem
from hydraulics.model import ModelOptions
from hydraulics.params import HSDParams
from hydraulics.plant import Plant, assemble_plant
from machine.platform import Platform
from machine.split import split_matrix
from rbs_base.errors import ParameterError

#: Engineering scale of the platform states (mm, mrad, 10 mm/s, 10 mrad/s).
PLATFORM_SCALE = {"z": 1e-3, "roll": 1e-3, "pitch": 1e-3, "vz": 1e-2, "wroll": 1e-2,
                  "wpitch": 1e-2}
#: The platform body's generalised force channels (N, N m, N m).
Q_NAMES = ("Q_z", "Q_roll", "Q_pitch")
#: The robot's generalised mass on (z, roll, pitch) about the pivot-plane centre, its six
#: independent entries (kg, kg m, kg m, kg m^2, kg m^2, kg m^2): load channels of a body
#: that carries the robot (two-way coupling), last in the plant's load vector.
ROBOT_MASS_NAMES = ("M_zz", "M_zroll", "M_zpitch", "M_rollroll", "M_rollpitch",
                    "M_pitchpitch")
#: The couplings of the robot to the platform.
COUPLINGS = ("one-way", "two-way")
#: The coupling of every platform run and command unless one is asked for: the robot
#: rides the platform (its composite inertia in the moving body, docs/platform.md §3).
#: A case without the robot's inertia (a synthetic generalised force) runs one-way.
DEFAULT_COUPLING = "two-way"


def robot_mass_entries(M) -> np.ndarray:
    """The six :data:`ROBOT_MASS_NAMES` entries of (N, 3, 3) (or (3, 3)) generalised masses."""
    M = np.asarray(M, dtype=float)
    return np.stack([M[..., 0, 0], M[..., 0, 1], M[..., 0, 2], M[..., 1, 1], M[..., 1, 2],
                     M[..., 2, 2]], axis=-1)


def robot_mass_matrix(entries) -> np.ndarray:
    """The (..., 3, 3) generalised masses of (..., 6) :data:`ROBOT_MASS_NAMES` entries."""
    e = np.asarray(entries, dtype=float)
    zz, zr, zp, rr, rp, pp = (e[..., k] for k in range(6))
    return np.stack([np.stack([zz, zr, zp], -1), np.stack([zr, rr, rp], -1),
                     np.stack([zp, rp, pp], -1)], -2)


def _solve3(M, b):
    """x = M^-1 b for a symmetric 3 x 3 M given as nested entries (CasADi), by cofactors."""
    c00 = M[1][1] * M[2][2] - M[1][2] * M[1][2]
    c01 = M[0][2] * M[1][2] - M[0][1] * M[2][2]
    c02 = M[0][1] * M[1][2] - M[0][2] * M[1][1]
    c11 = M[0][0] * M[2][2] - M[0][2] * M[0][2]
    c12 = M[0][1] * M[0][2] - M[0][0] * M[1][2]
    c22 = M[0][0] * M[1][1] - M[0][1] * M[0][1]
    det = M[0][0] * c00 + M[0][1] * c01 + M[0][2] * c02
    inv = [[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]]
    return [sum(inv[r][j] * b[j] for j in range(3)) / det for r in range(3)]


#: Sign pattern of the twist f1 - f2 - f3 + f4 (legs 1 left front .. 4 right rear).
TWIST_PATTERN = np.array([1.0, -1.0, -1.0, 1.0])
#: Least share of a mode's scaled eigenvector in the body's states for it to be named a
#: platform mode (heave, roll, pitch) rather than a hydraulic one.
BODY_SHARE = 0.5
#: Relative tolerance of user static loads against the weight (vertical sum and moments).
STATIC_LOAD_RTOL = 1e-3


def leg_jacobian(*, leg_xy, inclination) -> np.ndarray:
    """J (n, 3): the legs' axial compressions y = J (z, roll, pitch) for small motions.

    A pivot at (x_i, y_i, 0) moves vertically by z + roll y_i - pitch x_i; the leg
    shortens by cos(alpha_i) times that (foot fixed), so J_i = -cos(alpha_i) [1, y_i, -x_i].
    """
    xy = np.asarray(leg_xy, dtype=float).reshape(-1, 2)
    c = np.cos(np.broadcast_to(np.asarray(inclination, dtype=float), (xy.shape[0],)))
    return -c[:, None] * np.column_stack([np.ones(len(xy)), xy[:, 1], -xy[:, 0]])


@dataclass(frozen=True, eq=False)
class RigidPlatform:
    """A rigid platform in heave, roll and pitch on n legs (small rotations).

    ``M qdd = Q - J^T F`` with q = (z m, roll rad, pitch rad), Q the external
    generalised force (N, N m, N m; gravity included), F the legs' axial forces (N,
    compression positive), y = J q each leg's compression (m).

    With the robot riding the platform (``robot_inertia``, two-way coupling) the mass is
    ``mass_matrix + M_r(t)``, the robot's composite inertia at its pose as six load
    channels (:data:`ROBOT_MASS_NAMES`, last in the load vector, linear between samples);
    Q stays the fixed-base reaction, so the robot's weight and inertial reaction to its
    joint motion are counted once and its mass times the base's acceleration enters
    through M_r. The velocity-product terms of the base's rates are left out
    (docs/platform.md §3).

    Attributes
    ----------
    mass_matrix : ndarray (3, 3)
        Generalised mass on (z, roll, pitch) about the pivot-plane centre
        (:class:`machine.platform.MassProperties.generalized`).
    J : ndarray (n, 3)
        Leg Jacobian (:func:`leg_jacobian`).
    robot_inertia : bool
        The robot's generalised mass as load channels (two-way coupling).
    """

    mass_matrix: np.ndarray
    J: np.ndarray
    robot_inertia: bool = False

    state_names = ("z", "roll", "pitch", "vz", "wroll", "wpitch")

    @property
    def load_names(self) -> tuple:
        """Q_z, Q_roll, Q_pitch (N, N m, N m), with the robot's mass entries if it rides."""
        return Q_NAMES + (ROBOT_MASS_NAMES if self.robot_inertia else ())

    def __post_init__(self) -> None:
        M = np.asarray(self.mass_matrix, dtype=float)
        if M.shape != (3, 3) or not np.isfinite(M).all() or not np.allclose(M, M.T):
            raise ParameterError("platform mass matrix must be a finite symmetric 3 x 3 array")
        if np.linalg.eigvalsh(M).min() <= 0:
            raise ParameterError(f"platform mass matrix {M.tolist()} is not positive definite")
        J = np.asarray(self.J, dtype=float)
        if J.ndim != 2 or J.shape[1] != 3 or np.linalg.matrix_rank(J) < 3:
            raise ParameterError("leg Jacobian must be (n, 3) of rank 3 (the legs must "
                                 "hold heave, roll and pitch)")
        object.__setattr__(self, "mass_matrix", M)
        object.__setattr__(self, "J", J)
        object.__setattr__(self, "_Minv", np.linalg.inv(M))

    @property
    def n_legs(self) -> int:
        """Number of legs."""
        return self.J.shape[0]

    @property
    def state_scale(self) -> np.ndarray:
        """Scale of the states in SI (mm, mrad, 10 mm/s, 10 mrad/s)."""
        return np.array([PLATFORM_SCALE[n] for n in self.state_names])

    def leg_kinematics(self, x):
        """Each leg's axial (compression y_i = J_i q, m; its rate, m/s)."""
        return [(sum(self.J[i, j] * x[j] for j in range(3)),
                 sum(self.J[i, j] * x[3 + j] for j in range(3))) for i in range(self.n_legs)]

    def robot_mass(self, F):
        """The robot's generalised mass (3 x 3 nested entries) from the loads' last six
        channels, for the CasADi right-hand side (NumPy: :func:`robot_mass_matrix`)."""
        zz, zr, zp, rr, rp, pp = (F[-6 + k] for k in range(6))
        return [[zz, zr, zp], [zr, rr, rp], [zp, rp, pp]]

    def dynamics(self, x, leg_forces, F):
        """dx/dt for the legs' force terms (each leg's list, summed) and the loads Q."""
        Fl = [sum(terms[1:], terms[0]) for terms in leg_forces]
        Q = [F[j] - sum(self.J[i, j] * Fl[i] for i in range(self.n_legs)) for j in range(3)]
        if self.robot_inertia:
            Mr = self.robot_mass(F)
            M = [[self.mass_matrix[r, j] + Mr[r][j] for j in range(3)] for r in range(3)]
            acc = _solve3(M, Q)
        else:
            acc = [sum(self._Minv[r, j] * Q[j] for j in range(3)) for r in range(3)]
        return ca.vertcat(x[3], x[4], x[5], *acc)

    def input_power(self, x, F):
        """Power of the external generalised force, Q . qdot, W."""
        return F[0] * x[3] + F[1] * x[4] + F[2] * x[5]

    def kinetic_energy(self, x: np.ndarray) -> np.ndarray:
        """1/2 qdot^T M qdot per sample, J, for states (N, 6) (the platform's own mass)."""
        w = np.asarray(x, dtype=float)[:, 3:6]
        return 0.5 * np.einsum("ni,ij,nj->n", w, self.mass_matrix, w)

    def stored_energy(self, x: np.ndarray, loads) -> dict:
        """The robot's share of the kinetic energy, 1/2 qdot^T M_r(t) qdot, J (two-way)."""
        if not self.robot_inertia:
            return {}
        w = np.asarray(x, dtype=float)[:, 3:6]
        Mr = robot_mass_matrix(np.asarray(loads, dtype=float)[:, -6:])
        return {"robot_kinetic": 0.5 * np.einsum("ni,nij,nj->n", w, Mr, w)}

    def extra_work(self, t: np.ndarray, x: np.ndarray, loads) -> float:
        """The robot's work on the platform through its changing inertia, J (two-way):
        the integral of 1/2 qdot^T dM_r/dt qdot, dM_r/dt constant over each sample (the
        channels are linear between samples), by the trapezoidal rule in each.

        With M(t) qdd = Q - J^T F, d/dt (1/2 qdot^T M qdot) = qdot . (Q - J^T F) +
        1/2 qdot^T dM/dt qdot: this is the last term, the work of the robot's joint motion
        on the platform (zero when the robot's pose does not change)."""
        if not self.robot_inertia:
            return 0.0
        t = np.asarray(t, dtype=float)
        w = np.asarray(x, dtype=float)[:, 3:6]
        Mr = robot_mass_matrix(np.asarray(loads, dtype=float)[:, -6:])
        dM = (Mr[1:] - Mr[:-1]) / np.diff(t)[:, None, None]
        p0 = np.einsum("ni,nij,nj->n", w[:-1], dM, w[:-1])
        p1 = np.einsum("ni,nij,nj->n", w[1:], dM, w[1:])
        return float(np.sum(0.25 * (p0 + p1) * np.diff(t)))

    def rest_state(self) -> list[float]:
        """q = 0, qdot = 0: the static pose defines the origin of z, roll and pitch."""
        return [0.0] * 6


@dataclass(frozen=True)
class StaticState:
    """The platform's static leg forces.

    Attributes
    ----------
    forces : ndarray (n_legs,)
        Axial leg forces at rest, N, compression positive.
    twist : float
        f1 - f2 - f3 + f4, N (four legs; 0 on other platforms, which take the
        least-squares split).
    least_squares : ndarray (n_legs,)
        The zero-twist least-squares split (``machine.split``), N.
    source : str
        ``"least-squares"``, ``"twist"`` or ``"given"``.
    correction : float
        With given loads: the largest change made to put them in exact equilibrium
        (their twist kept), N; else 0.
    """

    forces: np.ndarray
    twist: float
    least_squares: np.ndarray
    source: str
    correction: float = 0.0

    def to_dict(self) -> dict:
        """SI lists for sidecars."""
        return {"static_leg_forces_N": self.forces.tolist(), "twist_N": self.twist,
                "least_squares_split_N": self.least_squares.tolist(),
                "static_loads_source": self.source, "static_loads_correction_N": self.correction}


def static_leg_forces(*, platform: Platform, Q0, twist: float | None = None,
                      static_loads=None) -> StaticState:
    """Axial leg forces that hold the platform at rest under the generalised force Q0.

    Parameters
    ----------
    platform : Platform
        Leg geometry and stiffness weights.
    Q0 : array_like (3,)
        Static generalised force (N, N m, N m): gravity and the robot at rest.
    twist : float, optional
        Twist f1 - f2 - f3 + f4 to set, N (default 0: the least-squares split).
    static_loads : array_like (4,), optional
        Axial loads per leg, N, compression positive; must carry Q0 to
        :data:`STATIC_LOAD_RTOL` (vertical force, and moments relative to the weight
        times the half spacings), then are put in exact equilibrium keeping their twist.

    Returns
    -------
    StaticState

    Raises
    ------
    ParameterError
        Both options, non-finite values, loads that do not carry the weight, or a leg
        not in compression (naming the leg).
    """
    if twist is not None and static_loads is not None:
        raise ParameterError("give a twist or static loads, not both")
    n = platform.n_legs
    if n != 4 and (twist is not None or static_loads is not None):
        raise ParameterError(f"a twist or given static loads need four legs (the twist "
                             f"f1 - f2 - f3 + f4); this platform has {n}: its static state "
                             "is the least-squares split")
    Q0 = np.asarray(Q0, dtype=float)
    J = leg_jacobian(leg_xy=platform.leg_xy, inclination=platform.inclination_array)
    S = split_matrix(leg_xy=platform.leg_xy, inclination=platform.inclination_array,
                     weights=platform.weights_array)
    W_ls = S @ (Q0 * np.array([-1.0, 1.0, 1.0]))
    source, correction = "least-squares", 0.0
    if n != 4:   # no twist to set: the least-squares split
        return _compressed(StaticState(forces=W_ls, twist=0.0, least_squares=W_ls,
                                       source=source))
    null = np.linalg.svd(J.T)[2][-1]  # J^T null = 0: the self-equilibrated leg forces
    null = null / (TWIST_PATTERN @ null)  # scaled to unit twist
    if static_loads is not None:
        given = np.asarray(static_loads, dtype=float).ravel()
        if given.shape != (4,) or not np.isfinite(given).all():
            raise ParameterError(f"static loads must be 4 finite axial forces (N), got {given.tolist()}")
        res = J.T @ given - Q0
        weight = abs(Q0[0])
        scale = weight * np.array([1.0, platform.transverse_spacing / 2,
                                   platform.longitudinal_spacing / 2])
        if (np.abs(res) > STATIC_LOAD_RTOL * scale).any():
            vert = -(J.T @ given)[0]
            raise ParameterError(
                f"static loads {given.tolist()} N do not carry the platform: their vertical "
                f"sum {vert:.6g} N against the weight {-Q0[0]:.6g} N, moment residuals "
                f"{res[1]:.4g}, {res[2]:.4g} N m (tolerance {STATIC_LOAD_RTOL:g} relative)")
        twist = float(TWIST_PATTERN @ given)
        source = "given"
    elif twist is not None:
        twist = float(twist)
        if not np.isfinite(twist):
            raise ParameterError(f"twist = {twist!r} N must be finite")
        source = "twist"
    else:
        twist = 0.0
    W = W_ls + (twist - TWIST_PATTERN @ W_ls) * null
    if static_loads is not None:
        correction = float(np.max(np.abs(W - given)))
    return _compressed(StaticState(forces=W, twist=float(TWIST_PATTERN @ W), least_squares=W_ls,
                                   source=source, correction=correction))


def _compressed(st: StaticState) -> StaticState:
    """``st``, refused when a leg is not in compression at rest (naming the leg)."""
    W = st.forces
    bad = np.nonzero(~(W > 0))[0]
    if bad.size:
        i = int(bad[0])
        raise ParameterError(
            f"leg {i + 1} is not in compression at rest ({W[i]:.6g} N axial; static loads "
            f"{np.round(W, 3).tolist()} N): the platform would lift off that leg")
    return st


def platform_body(platform: Platform, *, coupling: str = "one-way") -> RigidPlatform:
    """The rigid platform of a platform file: its own masses, and with ``coupling =
    "two-way"`` the robot's generalised mass as load channels (:class:`RigidPlatform`)."""
    if coupling not in COUPLINGS:
        raise ParameterError(f"coupling {coupling!r} is not one of {', '.join(COUPLINGS)}")
    mp = platform.mass_properties()
    return RigidPlatform(
        mass_matrix=mp.generalized,
        J=leg_jacobian(leg_xy=platform.leg_xy, inclination=platform.inclination_array),
        robot_inertia=coupling == "two-way")


def build_platform_plant(*, platform: Platform, params: HSDParams | None = None,
                         options: ModelOptions | None = None,
                         body: RigidPlatform | None = None, feet=None,
                         coupling: str = "one-way") -> Plant:
    """The platform on four identical legs (each a :class:`~hydraulics.leg.LegSubsystem`).

    Parameters
    ----------
    platform : Platform
        Geometry and masses (every mass item with an inertia).
    params : HSDParams or sequence of HSDParams, optional
        The legs' hydraulics: one set for all, or one per leg (e.g. each leg's own
        precharge); the ``load`` section is not used (the body is the platform).
    options : ModelOptions, optional
        Damper, valve law, accumulator, volumes, spool lag.
    body : RigidPlatform, optional
        Replaces the platform file's body (e.g. a test's).
    feet : hydraulics.feet.FootParams, optional
        Feet on the ground through contacts (:class:`hydraulics.feet.FootedPlatform`);
        None: rigid feet.
    coupling : {"one-way", "two-way"}
        The robot acts through its fixed-base reaction alone, or rides the platform too
        (its generalised mass as load channels, :class:`RigidPlatform`).

    Returns
    -------
    Plant
        States z, roll, pitch, vz, wroll, wpitch (with feet: ``foot<i>.w``,
        ``foot<i>.wd``), then ``leg<i>.*``; inputs ``leg<i>.u`` (V); loads Q_z, Q_roll,
        Q_pitch (N, N m, N m) (with feet: and the static foot forces N0_i, N; two-way:
        last the robot's mass entries :data:`ROBOT_MASS_NAMES`).
    """
    params = HSDParams() if params is None else params
    params = tuple(params) if isinstance(params, (list, tuple)) else params
    options = ModelOptions() if options is None else options
    if body is None:
        # built once per (platform, parameters, options, feet): the plant carries its
        # compiled integrator functions in its cache
        key = (platform, params, options, feet, coupling)
        plant = _PLANTS.get(key)
        if plant is None:
            plant = _PLANTS[key] = build_platform_plant(
                platform=platform, params=params, options=options,
                body=platform_body(platform, coupling=coupling), feet=feet)
        return plant
    per_leg = params if isinstance(params, tuple) else (params,) * body.n_legs
    if len(per_leg) != body.n_legs:
        raise ParameterError(f"{len(per_leg)} parameter sets for {body.n_legs} legs")
    legs = [LegSubsystem(p, options) for p in per_leg]
    load = body
    if feet is not None:
        from hydraulics.feet import FootedPlatform

        load = FootedPlatform(body=body, feet=feet, inclination=platform.inclination_array)
    return assemble_plant(load, legs)


_PLANTS: dict = {}


@dataclass(frozen=True)
class PlatformMode:
    """One lightly damped mode of the linearised platform plant.

    Attributes
    ----------
    name : str
        ``heave``, ``roll``, ``pitch`` (the dominant coordinate) or ``hydraulic_<k>``.
    omega : float
        Undamped natural frequency, rad/s.
    zeta : float
        Damping ratio.
    shape : ndarray (3,)
        (heave m, roll rad, pitch rad) per unit modal amplitude, the largest of the
        three scaled to 1 (real, phase-aligned to the largest).
    """

    name: str
    omega: float
    zeta: float
    shape: np.ndarray

    @property
    def frequency_hz(self) -> float:
        """omega / 2 pi, Hz."""
        return self.omega / (2 * np.pi)


def platform_modes(plant: Plant, x0, *, u, Q0, lever, zeta_max: float = 0.5,
                   robot_mass=None) -> list[PlatformMode]:
    """The lightly damped modes of the platform plant linearised at x0.

    Parameters
    ----------
    plant : Plant
        From :func:`build_platform_plant`.
    x0 : array_like (nx,)
        Operating point (the rest state), SI.
    u : array_like (4,)
        Valve commands, V.
    Q0 : array_like (3,)
        Static generalised force, N, N m, N m.
    lever : tuple of 2 float
        (d_t / 2, d_l / 2), m: roll and pitch times these are the displacements they
        cause at a leg, which decide the dominant coordinate.
    zeta_max : float
        Keep modes with damping ratio below this.
    robot_mass : array_like (3, 3), optional
        The robot's generalised mass at its pose (kg, kg m, kg m^2): needed by a plant
        that carries the robot (two-way coupling), ignored otherwise.

    Returns
    -------
    list of PlatformMode
        Sorted by frequency; ``heave``, ``roll`` and ``pitch`` each name the mode whose
        motion is most in that coordinate (relative to its whole scaled state vector),
        among the modes that move the body (at least :data:`BODY_SHARE` of the scaled
        eigenvector in the body's states); the others are ``hydraulic_<k>``.
    """
    F0 = np.asarray(Q0, dtype=float).ravel()
    if "M_zz" in plant.load_names:
        if robot_mass is None:
            raise ParameterError("the plant carries the robot (two-way coupling): give the "
                                 "robot's generalised mass at its pose (robot_mass)")
        F0 = np.concatenate([F0, robot_mass_entries(robot_mass)])
    A = plant.linearize(x0, u0=u, F0=F0)["A"]
    s = plant.state_scale
    As = (A * s[None, :]) / s[:, None]
    lam, V = np.linalg.eig(As)
    keep = [k for k in range(lam.size) if lam[k].imag > 1e-9
            and -lam[k].real / abs(lam[k]) < zeta_max]
    keep.sort(key=lambda k: abs(lam[k]))
    weights = np.array([1.0, lever[0], lever[1]])
    disp = []
    shapes = []
    for k in keep:
        v = V[:, k] * s  # SI
        q = v[:3]
        j = int(np.argmax(np.abs(q) * weights))
        phase = q[j] / abs(q[j])
        shape = (q / phase).real
        shapes.append(shape / np.max(np.abs(shape)))
        # share of the mode in each coordinate's leg displacement, against the scaled vector
        disp.append(np.abs(V[:3, k]) * (s[:3] * weights / 1e-3) / np.linalg.norm(V[:, k]))
    names = [None] * len(keep)
    disp = np.array(disp).reshape(len(keep), 3)
    nb = len(plant.load.state_names)
    # a platform mode moves the body: most of its scaled eigenvector is in the body's
    # states (measured: 0.76-0.98 for heave, roll and pitch; at most 0.014 for the line modes)
    body = np.array([np.linalg.norm(V[:nb, k]) / np.linalg.norm(V[:, k]) for k in keep])
    for c in np.argsort(-disp.max(axis=0)) if len(keep) else []:
        order = np.argsort(-disp[:, c])
        for m in order:
            if names[m] is None and body[m] >= BODY_SHARE:
                names[m] = ("heave", "roll", "pitch")[c]
                break
    k_h = 0
    modes = []
    for m, k in enumerate(keep):
        if names[m] is None:
            k_h += 1
            names[m] = f"hydraulic_{k_h}"
        lam_k = lam[k]
        modes.append(PlatformMode(name=names[m], omega=float(abs(lam_k)),
                                  zeta=float(-lam_k.real / abs(lam_k)), shape=shapes[m]))
    return modes


__all__ = [
    "BODY_SHARE",
    "COUPLINGS",
    "PLATFORM_SCALE",
    "Q_NAMES",
    "ROBOT_MASS_NAMES",
    "STATIC_LOAD_RTOL",
    "TWIST_PATTERN",
    "PlatformMode",
    "RigidPlatform",
    "StaticState",
    "build_platform_plant",
    "leg_jacobian",
    "platform_body",
    "platform_modes",
    "robot_mass_entries",
    "robot_mass_matrix",
    "static_leg_forces",
]
