"""Simulating the platform on its legs over a load case: pose, legs, feet, tool error.

:func:`simulate_platform` builds the coupled plant (:mod:`hydraulics.platform`), puts it
at rest under the case's static generalised force with the chosen static leg forces,
integrates it with the same SDIRK3 horizon as the one-leg model
(:func:`hydraulics.simulate.integrate`) and derives what a user judges it on: the
platform's pose, each leg's pressures and foot force, the displacement of the tool
point caused by the platform's motion, the error at each brick placement, and the size
of the robot's inertia riding the base (in the body with two-way coupling, the default;
left out with one-way).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hydraulics.model import AccumulatorInactiveWarning, ModelOptions
from hydraulics.params import HSDParams
from hydraulics.plant import Plant
from hydraulics.platform import (
    COUPLINGS,
    DEFAULT_COUPLING,
    ROBOT_MASS_NAMES,
    StaticState,
    build_platform_plant,
    robot_mass_entries,
    robot_mass_matrix,
    static_leg_forces,
)
from hydraulics.run import PlantRun
from hydraulics.simulate import PhysicsError, integrate, time_grid
from machine.case import PlatformCase
from machine.platform import MassProperties, Platform
from rbs_base.errors import ParameterError


class TippingError(PhysicsError):
    """Fewer than three feet on the ground (on four legs: two off at once): the platform
    tips about the others."""

#: Columns of a platform run and their units.
def platform_units(n_legs: int = 4) -> dict:
    """Columns of a platform run's table (:meth:`PlatformRun.to_dataframe`) and their units,
    one set of leg columns per leg."""
    legs = range(1, n_legs + 1)
    return {"t": "s", "z": "m", "roll": "rad", "pitch": "rad",
            **{f"y{i}": "m" for i in legs}, **{f"pA{i}": "Pa gauge" for i in legs},
            **{f"pB{i}": "Pa gauge" for i in legs}, **{f"qc{i}": "m^3/s" for i in legs},
            **{f"pacc{i}": "Pa gauge" for i in legs}, **{f"u{i}": "V" for i in legs},
            **{f"foot{i}": "N" for i in legs},
            "tool_dx": "m", "tool_dy": "m", "tool_dz": "m", "tool_err": "m"}


#: The columns and units of a run on the machine's four legs.
PLATFORM_UNITS = platform_units(4)


def tool_displacement(*, q: np.ndarray, tool: np.ndarray) -> np.ndarray:
    """Displacement of the tool point by the platform's small motion, m, (N, 3).

    dz e_z + (roll, pitch, 0) x p for the tool point p (platform frame, m) and
    q = (z m, roll rad, pitch rad) per sample.
    """
    z, phi, theta = q[:, 0], q[:, 1], q[:, 2]
    px, py, pz = tool[:, 0], tool[:, 1], tool[:, 2]
    return np.column_stack([theta * pz, -phi * pz, z + phi * py - theta * px])


@dataclass(frozen=True, eq=False)
class PlatformRun(PlantRun):
    """A platform simulation.

    Attributes
    ----------
    t : ndarray (N,)
        s.
    x : ndarray (N, nx)
        Plant states, SI (``plant.state_names``).
    u : ndarray (N, n_legs)
        Valve commands, V.
    Q : ndarray (N, 3)
        Generalised force applied, N, N m, N m.
    foot : ndarray (N, n_legs)
        Axial leg forces, N, compression positive.
    tool_d : ndarray (N, 3) or None
        Tool displacement, m, platform frame.
    plant : Plant
    static : StaticState
    mass : MassProperties
        The moving platform's (robot excluded: one-way coupling).
    damper : str
    solver_wall_s : float
    solver : dict
    coupling : dict
        ``mode`` (one-way, two-way); the robot's inertia term (:func:`coupling_term`: in
        the body or neglected) if the case carries the robot's inertia; two-way: the
        mass matrix at t = 0 and the range of its robot entries.
    placements : list of dict
        Tool error at each brick placement.
    warnings : list of str
    feet : hydraulics.feet.FootParams or None
        The feet's contact (None: rigid feet).
    lift_offs : list of dict
        Each span a foot was off the ground: ``leg``, ``t_start_s``, ``t_end_s``,
        ``min_leg_force_N`` (the leg's least axial force in it).
    loads : ndarray (N, nF)
        The plant's load channels (Q, and with feet the static foot forces).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    Q: np.ndarray
    foot: np.ndarray
    tool_d: np.ndarray | None
    plant: Plant
    static: StaticState
    mass: MassProperties
    damper: str
    solver_wall_s: float
    solver: dict
    coupling: dict = field(default_factory=dict)
    placements: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    feet: object = None
    lift_offs: list = field(default_factory=list)
    loads: np.ndarray | None = None

    def state(self, name: str) -> np.ndarray:
        """One state column by plant name (e.g. ``"pitch"``, ``"leg2.pA"``), SI."""
        return self.x[:, self.plant.index(name)]

    @property
    def tool_err(self) -> np.ndarray | None:
        """|tool displacement|, m, (N,)."""
        return None if self.tool_d is None else np.linalg.norm(self.tool_d, axis=1)

    @property
    def n_legs(self) -> int:
        """Number of legs."""
        return len(self.plant.legs)

    def to_dataframe(self) -> pd.DataFrame:
        """The run as the columns of :data:`PLATFORM_UNITS` (SI), one set per leg."""
        cols = {"t": self.t, "z": self.state("z"), "roll": self.state("roll"),
                "pitch": self.state("pitch")}
        n = self.n_legs
        yv = np.asarray(self.plant.leg_motion.map(self.t.size)(self.x.T)).T
        for i in range(n):
            cols[f"y{i + 1}"] = yv[:, i]
        passive = self.damper == "passive"
        nan = np.full(self.t.size, np.nan)
        for key, state in (("pA", "pA"), ("pB", "pB"), ("qc", "qc"), ("pacc", "pa")):
            for i in range(n):
                name = f"leg{i + 1}.{state}"
                cols[f"{key}{i + 1}"] = self.state(name) if name in self.plant.state_names \
                    else (np.zeros(self.t.size) if key == "qc" else nan)
        for i in range(n):
            cols[f"u{i + 1}"] = self.u[:, i] if passive else np.zeros(self.t.size)
        for i in range(n):
            cols[f"foot{i + 1}"] = self.foot[:, i]
        d = self.tool_d if self.tool_d is not None else np.full((self.t.size, 3), np.nan)
        cols.update(tool_dx=d[:, 0], tool_dy=d[:, 1], tool_dz=d[:, 2],
                    tool_err=np.linalg.norm(d, axis=1))
        return pd.DataFrame(cols)


def coupling_term(*, t, x, robot_mass_entries: np.ndarray, robot_mass: float,
                  Q_robot: np.ndarray, included: bool) -> dict:
    """The robot's inertia riding the moving base, beside the fixed-base wrench.

    The generalised force -M_r(t) qdd (M_r the robot's composite inertia at its pose, on
    heave, roll and pitch about the pivot-plane centre; qdd the run's platform
    accelerations) is what two-way coupling adds to the one-way model's load: the
    difference between the two models' right-hand sides at this motion. In a two-way run
    it is in the body (``inertia_term = "included"``); in a one-way run it is what that
    model leaves out (``"neglected"``).

    Parameters
    ----------
    t : ndarray (N,)
        s.
    x : ndarray (N, nx)
        Plant states (the first six: z, roll, pitch and their rates).
    robot_mass_entries : ndarray (N, 6)
        :data:`hydraulics.platform.ROBOT_MASS_NAMES` on the grid t (kg, kg m, kg m^2).
    robot_mass : float
        kg.
    Q_robot : ndarray (N, 3)
        The robot's fixed-base generalised force, N, N m, N m.
    included : bool
        The run is two-way.

    Returns
    -------
    dict
        ``inertia_term``; ``robot_mass_kg``; ``peak_force_N`` / ``peak_moment_Nm`` of the
        term (heave force; the larger of the two moments); ``peak_dynamic_wrench_force_N``
        / ``peak_dynamic_wrench_moment_Nm`` of the robot's generalised force minus its
        start value; their ratios ``force_ratio``, ``moment_ratio``.
    """
    qdd = np.gradient(x[:, 3:6], t, axis=0)
    Qn = -np.einsum("nij,nj->ni", robot_mass_matrix(robot_mass_entries), qdd)
    dQ = Q_robot - Q_robot[0]
    peak_f, peak_m = float(np.abs(Qn[:, 0]).max()), float(np.abs(Qn[:, 1:]).max())
    ref_f, ref_m = float(np.abs(dQ[:, 0]).max()), float(np.abs(dQ[:, 1:]).max())
    return {"inertia_term": "included" if included else "neglected",
            "robot_mass_kg": float(robot_mass), "peak_force_N": peak_f,
            "peak_moment_Nm": peak_m, "peak_dynamic_wrench_force_N": ref_f,
            "peak_dynamic_wrench_moment_Nm": ref_m,
            "force_ratio": peak_f / ref_f if ref_f > 0 else float("nan"),
            "moment_ratio": peak_m / ref_m if ref_m > 0 else float("nan")}


def commands_per_leg(u, n: int, n_legs: int = 4) -> np.ndarray:
    """(n, n_legs) valve commands, V, from one command for every valve or one per valve."""
    arr = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
    if arr.size == 1:
        arr = np.repeat(arr, n_legs)
    if arr.shape != (n_legs,) or not np.isfinite(arr).all():
        many = "four" if n_legs == 4 else n_legs
        raise ParameterError(f"valve commands must be one value or {many} (one per leg, V), "
                             f"got {arr.tolist()}")
    return np.tile(arr, (n, 1))


def lift_off_spans(*, t, penetration, leg_force) -> list[dict]:
    """Spans in which a foot is off the ground (penetration <= 0), per leg.

    Parameters
    ----------
    t : ndarray (N,)
        s.
    penetration : ndarray (N, legs)
        m.
    leg_force : ndarray (N, legs)
        Axial leg forces, N.

    Returns
    -------
    list of dict
        ``leg`` (1-based), ``t_start_s``, ``t_end_s`` (the last sample off), ``min_leg_force_N``.
    """
    out = []
    off = penetration <= 0.0
    for i in range(off.shape[1]):
        edges = np.diff(np.concatenate([[0], off[:, i].astype(int), [0]]))
        for a, b in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0], strict=True):
            out.append({"leg": i + 1, "t_start_s": float(t[a]), "t_end_s": float(t[b - 1]),
                        "min_leg_force_N": float(leg_force[a:b, i].min())})
    return sorted(out, key=lambda r: r["t_start_s"])


#: ``precharge="auto"``: each leg's precharge as this fraction of its static p_A (the usual
#: sizing rule for shock duty, p0 <= 0.9 p_min).
PRECHARGE_FRACTION = 0.9


def leg_params(params: HSDParams, *, static_forces, rod_side: str = "locked",
               precharge=None, gas_temperature: float | None = None) -> tuple:
    """Each leg's parameters for a precharge choice and a gas temperature.

    Parameters
    ----------
    params : HSDParams
    static_forces : array_like (4,)
        Static axial leg forces, N.
    rod_side : {"locked", "tank", "preload"}
        Sets the static p_B (p_B0, the tank pressure, or p_B0 held by the B-line valve).
    precharge : None, float or "auto"
        None: the parameters' own; a pressure (Pa gauge) for every leg; ``"auto"``:
        :data:`PRECHARGE_FRACTION` of each leg's static p_A.
    gas_temperature : float, optional
        The gas's temperature, K (:meth:`HSDParams.at_gas_temperature`): the parameters'
        or the given precharge is the one set at ``accumulator.T_charge`` and moves with
        the temperature; ``"auto"`` chooses the precharge at this temperature. None: the
        charging temperature.

    Returns
    -------
    tuple of HSDParams
    """
    n = len(static_forces)
    if isinstance(precharge, str):
        if precharge != "auto":
            raise ParameterError(f"precharge = {precharge!r}: a pressure (Pa) or 'auto'")
        pB = params.supply.p_tank if rod_side == "tank" else params.p_B0
        T = params.accumulator.T_charge if gas_temperature is None else float(gas_temperature)
        if gas_temperature is not None:
            params.at_gas_temperature(T)      # the range check
        return tuple(params.replace(**{"accumulator.p0": PRECHARGE_FRACTION * (F + params.A_B * pB)
                                       / params.A_A, "accumulator.T_charge": T})
                     for F in static_forces)
    if precharge is not None:
        p0 = float(precharge)
        if not (np.isfinite(p0) and p0 > 0):
            raise ParameterError(f"precharge = {precharge!r} Pa must be > 0")
        params = params.replace(**{"accumulator.p0": p0})
    if gas_temperature is not None:
        params = params.at_gas_temperature(gas_temperature)
    return (params,) * n


def each_leg_params(params: HSDParams, *, static_forces, rod_side: str = "locked",
                    precharge=None, gas_temperature: float | None = None,
                    leg_changes=None) -> tuple:
    """Each leg's parameters: its own changes first (a leveled leg's stroke and rod-side
    pressure, ``HSDParams.replace`` keys), then its precharge and gas temperature
    (:func:`leg_params`), so that ``"auto"`` is 0.9 of the p_A that leg has at rest with
    its own p_B."""
    base = ([params.replace(**c) for c in leg_changes] if leg_changes is not None
            else [params] * len(static_forces))
    return tuple(leg_params(b, static_forces=[F], rod_side=rod_side, precharge=precharge,
                            gas_temperature=gas_temperature)[0]
                 for b, F in zip(base, static_forces, strict=True))


def simulate_platform(*, platform: Platform, case: PlatformCase, params: HSDParams | None = None,
                      damper: str = "passive", u=5.0, valve_lag: bool = False,
                      twist: float | None = None, static_loads=None, t_end: float | None = None,
                      dt: float = 1e-3, compile: bool | str = "auto", feet=None,
                      rod_side: str = "locked", precharge=None, leg_changes=None,
                      progress: Callable[[int, int], None] | None = None,
                      coupling: str | None = None,
                      gas_temperature: float | None = None) -> PlatformRun:
    """Simulate the rigid platform on its legs (four, or the file's n) over a load case.

    Parameters
    ----------
    platform : Platform
        Geometry and masses (each mass item with an inertia).
    case : PlatformCase
        Generalised force history, tool point, robot centre of mass, placements.
    params : HSDParams, optional
        One leg's hydraulics, used for every leg (``load`` section unused).
    damper : {"passive", "none"}
        Shock dampers on the legs, or chamber A sealed.
    u : float or sequence of n_legs float
        Damping-valve command per leg, V (0..u_max), held over the run.
    valve_lag : bool
        The spool's first-order lag.
    twist, static_loads
        Static state (:func:`hydraulics.platform.static_leg_forces`): twist N, or the
        four axial loads N (compression positive); four legs only.
    t_end : float, optional
        End time, s (default the case's end).
    dt : float
        Output step, s.
    compile : bool or "auto"
        Compile the integrator to C; ``"auto"``: when the run has at least
        :data:`hydraulics.simulate.AUTO_COMPILE_STEPS` steps or its function's short runs,
        this one included, spend its compile's time in CasADi's VM (the VM gives the same
        numbers).
    feet : hydraulics.feet.FootParams, optional
        Feet on the ground through unilateral contacts with an unsprung mass each
        (lift-off reported in ``lift_offs``); None: rigid feet.
    rod_side : {"locked", "tank", "preload"}
        The legs' rod-side circuit (:class:`hydraulics.model.ModelOptions`).
    precharge : None, float or "auto"
        The accumulators' precharge (:func:`leg_params`).
    leg_changes : sequence of n_legs dict, optional
        Each leg's parameter changes (``HSDParams.replace`` keys), e.g. the stroke
        ``actuator.y_s`` and rod-side pressure ``p_B0`` a leveling left it at.
    progress : callable, optional
        ``progress(done, total)``.
    coupling : {"one-way", "two-way"}, optional
        The robot acts through its fixed-base reaction alone, or also rides the
        platform: its composite inertia at each pose in the body's mass
        (:class:`hydraulics.platform.RigidPlatform`; the case must carry ``M_robot``).
        Default: two-way for a case built from the robot, one-way for one without its
        inertia (:func:`run_coupling`).
    gas_temperature : float, optional
        The accumulators' gas temperature, K (:func:`leg_params`); None: the charging
        temperature, ``accumulator.T_charge``.

    Returns
    -------
    PlatformRun

    Raises
    ------
    ParameterError
        Bad commands, static state or time settings; a leg in tension at rest.
    TippingError
        Two feet off the ground at the same time (the time named).
    CavitationError, SolverError
        As :func:`hydraulics.simulate.simulate` (the chamber named with its leg).
    """
    params = HSDParams() if params is None else params
    options = ModelOptions(damper=damper, valve_lag=valve_lag, rod_side=rod_side)
    t = time_grid(case.t, dt=dt, t_end=t_end)
    uu = commands_per_leg(u, t.size, platform.n_legs)
    u_max = params.valve.u_max
    if damper == "passive" and ((uu < 0) | (uu > u_max)).any():
        raise ParameterError(f"valve commands {uu[0].tolist()} V must be in 0..{u_max:g} V")
    setup = platform_setup(platform=platform, case=case, params=params, options=options, t=t,
                           u0=uu[0], twist=twist, static_loads=static_loads, feet=feet,
                           rod_side=rod_side, precharge=precharge, leg_changes=leg_changes,
                           coupling=coupling, gas_temperature=gas_temperature)
    plant = setup.plant
    x, wall, solver = integrate(plant, t=t, x0=setup.x0, u=uu, loads=setup.loads,
                                compile=compile, progress=progress, monitor=setup.monitor)
    return platform_result(setup, case=case, t=t, x=x, u=uu, damper=damper, wall=wall,
                           solver=solver, dt=dt)


@dataclass(frozen=True, eq=False)
class PlatformSetup:
    """Everything a platform run starts from (:func:`platform_setup`).

    Attributes
    ----------
    plant : Plant
    loads : ndarray (N, nF)
        The plant's load channels on the run's grid (Q, and with feet the static foot
        forces), N, N m.
    x0 : ndarray (nx,)
        The rest state, SI.
    static : StaticState
    mass : MassProperties
    notes : list of str
        Warnings (an accumulator that cannot work at a leg's static pressure).
    monitor : callable or None
        The tipping check for :func:`hydraulics.simulate.integrate` (with feet).
    feet : FootParams or None
    """

    plant: Plant
    loads: np.ndarray
    x0: np.ndarray
    static: object
    mass: object
    notes: list
    monitor: Callable | None
    feet: object = None


def run_coupling(coupling: str | None, case: PlatformCase) -> str:
    """The coupling a run uses: the one asked for, or with None :data:`DEFAULT_COUPLING`
    (two-way) when the case carries the robot's inertia and one-way when it has none (a
    generalised force not built from a robot trajectory).

    Raises
    ------
    ParameterError
        A coupling not in :data:`hydraulics.platform.COUPLINGS`.
    """
    if coupling is None:
        return DEFAULT_COUPLING if case.M_robot is not None else "one-way"
    if coupling not in COUPLINGS:
        raise ParameterError(f"coupling {coupling!r} is not one of {', '.join(COUPLINGS)}")
    return coupling


def robot_mass_loads(case: PlatformCase, t: np.ndarray) -> np.ndarray:
    """The robot's generalised-mass channels (:data:`hydraulics.platform.ROBOT_MASS_NAMES`)
    of a case on the grid t, (N, 6), linear between the case's samples.

    Raises
    ------
    ParameterError
        The case carries no robot inertia (built without a robot).
    """
    if case.M_robot is None:
        raise ParameterError("two-way coupling needs the robot's inertia along the case "
                             "(a case built from a robot trajectory); this one has none: "
                             "use coupling one-way")
    E = robot_mass_entries(case.M_robot)
    return np.column_stack([np.interp(t, case.t, E[:, j]) for j in range(6)])


def platform_setup(*, platform: Platform, case: PlatformCase, params: HSDParams,
                   options: ModelOptions, t: np.ndarray, u0, twist=None, static_loads=None,
                   feet=None, rod_side: str = "locked", precharge=None,
                   leg_changes=None, coupling: str | None = None,
                   gas_temperature: float | None = None) -> PlatformSetup:
    """The plant, its loads on the grid t, the rest state and the tipping monitor of a run.

    Parameters as :func:`simulate_platform`; ``u0`` the commands (V, 4) the rest state's
    spools sit at.
    """
    coupling = run_coupling(coupling, case)
    static = static_leg_forces(platform=platform, Q0=case.Q_static, twist=twist,
                               static_loads=static_loads)
    mass = platform.mass_properties()
    legs_params = each_leg_params(params, static_forces=static.forces, rod_side=rod_side,
                                  precharge=precharge, gas_temperature=gas_temperature,
                                  leg_changes=leg_changes)
    plant = build_platform_plant(platform=platform, params=legs_params, options=options,
                                 feet=feet, coupling=coupling)
    Q = np.column_stack([np.interp(t, case.t, case.Q[:, j]) for j in range(3)])
    loads = Q
    if feet is not None:
        N0 = plant.load.static_loads(static.forces)
        loads = np.column_stack([Q, np.tile(N0, (t.size, 1))])
    if coupling == "two-way":
        loads = np.column_stack([loads, robot_mass_loads(case, t)])
    # the robot at rest in its initial pose defines the static state; a trajectory that
    # starts moving shows as the difference
    x0 = plant.rest_state(W=static.forces, u=u0)
    notes = []
    for i, sl in enumerate(plant.leg_slices):
        # the precharge against each leg's own static p_A (the first leg state)
        msg = plant.legs[i].params.precharge_warning(p_work=float(x0[sl][0])) \
            if options.damper == "passive" else None
        if msg:
            notes.append(f"leg {i + 1}: {msg}")
            warnings.warn(f"leg {i + 1}: {msg}", AccumulatorInactiveWarning, stacklevel=3)
    monitor = None
    if feet is not None:
        N0_row = loads[:1, :3 + platform.n_legs]

        n_legs = platform.n_legs

        def monitor(tk, xk):
            # fewer than three feet on the ground (on four legs: two off together): the
            # physical cause, reported before any solver failure
            pen = plant.load.penetration(xk, np.repeat(N0_row, len(tk), axis=0))
            off = np.nonzero(n_legs - (pen <= 0).sum(axis=1) < 3)[0]
            if off.size:
                k = int(off[0])
                legs = [int(i) + 1 for i in np.nonzero(pen[k] <= 0)[0]]
                rest = n_legs - len(legs)
                raise TippingError(
                    f"legs {legs} are off the ground together at t = {tk[k]:.6g} s: the "
                    f"platform tips about the other {'two' if rest == 2 else rest} (the load "
                    "is too large for the machine's footprint)")

    return PlatformSetup(plant=plant, loads=loads, x0=x0, static=static, mass=mass,
                         notes=notes, monitor=monitor, feet=feet)


def platform_result(setup: PlatformSetup, *, case: PlatformCase, t, x, u, damper: str,
                    wall: float, solver: dict, dt: float) -> PlatformRun:
    """The :class:`PlatformRun` of states x (N, nx) and commands u (N, 4) from a setup."""
    plant, loads = setup.plant, setup.loads
    foot = np.asarray(plant.leg_forces.map(t.size)(x.T)).T
    lift = []
    if setup.feet is not None:
        pen = plant.load.penetration(x, loads)
        lift = lift_off_spans(t=t, penetration=pen, leg_force=foot)
    tool_d = None
    placements = []
    if case.tool is not None:
        tool = np.column_stack([np.interp(t, case.t, case.tool[:, j]) for j in range(3)])
        tool_d = tool_displacement(q=x[:, :3], tool=tool)
        err = np.linalg.norm(tool_d, axis=1)
        for p in case.placements:
            if p["t_s"] <= t[-1]:
                k = int(round((p["t_s"] - t[0]) / dt))
                placements.append({"brick": p["brick"], "t_s": float(t[k]),
                                   "tool_err_m": float(err[k]),
                                   "tool_d_m": tool_d[k].tolist()})
    two_way = "M_zz" in plant.load_names
    coupling = {"mode": "two-way" if two_way else "one-way"}
    if case.M_robot is not None:
        E = loads[:, -6:] if two_way else robot_mass_loads(case, t)
        Qr = np.column_stack([np.interp(t, case.t, case.Q_robot[:, j]) for j in range(3)])
        coupling.update(coupling_term(t=t, x=x, robot_mass_entries=E,
                                      robot_mass=case.robot_mass, Q_robot=Qr,
                                      included=two_way))
    if two_way:
        E = loads[:, -6:]
        M0 = np.asarray(plant.load.mass_matrix) + robot_mass_matrix(E[0])
        coupling.update(robot_mass_entries=list(ROBOT_MASS_NAMES),
                        robot_mass_t0=E[0].tolist(), robot_mass_min=E.min(axis=0).tolist(),
                        robot_mass_max=E.max(axis=0).tolist(),
                        mass_matrix_t0=M0.tolist(), supported_mass_kg=float(M0[0, 0]))
    return PlatformRun(t=t, x=x, u=np.asarray(u, dtype=float), Q=loads[:, :3], foot=foot,
                       tool_d=tool_d, plant=plant, static=setup.static, mass=setup.mass,
                       damper=damper, solver_wall_s=wall, solver=solver, coupling=coupling,
                       placements=placements, warnings=list(setup.notes), feet=setup.feet,
                       lift_offs=lift, loads=loads)


def quasi_static_stiffness(leg, *, pA: float) -> float:
    """A leg's axial stiffness with the valve open and the flow settled, N/m.

    Chamber A and the accumulator share the oil: k = A_A^2 / (C_A + C_acc(p_A)) plus,
    with a locked rod side, k_B = A_B^2 K / V_B (C_A = V_A / K at rest); a sealed leg
    (no damper) is A_A^2 K / V_A + k_B.
    """
    p = leg.params
    K = p.oil.K
    V_A, V_B = leg.volumes(0.0)
    C = V_A / K + (float(leg.acc_capacitance(pA)) if leg.passive else 0.0)
    k = p.A_A**2 / C
    if leg.tank is None:
        k += p.A_B**2 * K / V_B
    return float(k)


def platform_metrics(run) -> dict:
    """Peak pose, tool error (peak and at placements), per-leg delta_p and accumulator
    margin of a run (SI).

    The accumulator margin of a leg is its least p_A over the run minus its precharge at
    the gas temperature, Pa: at or below zero the gas takes no oil at some instant (at
    rest: never), and the damper does nothing then. None without dampers.
    """
    dp, margin = [], []
    for i in range(run.n_legs):
        name = f"leg{i + 1}.pA"
        pA = run.state(name)
        dp.append(float((pA.max() - pA[0]) / pA[0]))
        margin.append(float(pA.min() - run.plant.legs[i].params.accumulator.p0))
    err = run.tool_err
    place = [p["tool_err_m"] for p in run.placements]
    return {"peak_abs_z_m": float(np.abs(run.state("z")).max()),
            "peak_abs_roll_rad": float(np.abs(run.state("roll")).max()),
            "peak_abs_pitch_rad": float(np.abs(run.state("pitch")).max()),
            "tool_err_peak_m": float(err.max()) if err is not None else float("nan"),
            "placement_err_max_m": float(max(place)) if place else float("nan"),
            "delta_p_legs": dp, "delta_p_worst": float(max(dp)),
            "delta_p_worst_leg": int(np.argmax(dp)) + 1,
            "accumulator_margin_Pa": margin if run.damper == "passive" else None,
            "foot_peak_N": np.abs(run.foot).max(axis=0).tolist()}


__all__ = [
    "PLATFORM_UNITS",
    "PRECHARGE_FRACTION",
    "PlatformRun",
    "PlatformSetup",
    "TippingError",
    "commands_per_leg",
    "coupling_term",
    "each_leg_params",
    "leg_params",
    "lift_off_spans",
    "platform_metrics",
    "platform_result",
    "platform_setup",
    "platform_units",
    "quasi_static_stiffness",
    "run_coupling",
    "simulate_platform",
    "tool_displacement",
]
