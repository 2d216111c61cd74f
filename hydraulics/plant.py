"""A plant: a mechanical load and the leg subsystems it stands on, as one right-hand side.

:func:`assemble_plant` joins a mechanical load (:mod:`hydraulics.mechanics`) and its
legs (:class:`hydraulics.leg.LegSubsystem`) into one CasADi right-hand side with named,
scaled states (the body's first, then each leg's), named inputs (one valve command per
leg, V; or one valve pressure drop per leg, Pa, for the ideal drop source of the LQG
design), named loads, outputs (each leg's), the dissipated power terms and the
conserved oil quantities (two per leg with a locked rod side). The integrator
(:mod:`hydraulics.integrator`), :func:`hydraulics.simulate.simulate`, the closed-loop
driver (:mod:`controllers.loop`), the energy balance and the invariant checks take any
:class:`Plant`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hydraulics.circuit import SupplyNode
from hydraulics.leg import LEG_OUTPUT_UNITS, LegSubsystem
from rbs_base.errors import ModelError, ParameterError

#: Units of the states a plant can have.
STATE_UNITS = {"y": "m", "v": "m/s", "pA": "Pa gauge", "pB": "Pa gauge", "qc": "m^3/s",
               "pa": "Pa gauge", "u_eff": "V", "z": "m", "roll": "rad", "pitch": "rad",
               "vz": "m/s", "wroll": "rad/s", "wpitch": "rad/s", "w": "m", "wd": "m/s",
               "spool": "V", "pS": "Pa gauge"}
_CHAMBERS = ("A (piston side)", "B (rod side)")


@dataclass(frozen=True, eq=False, kw_only=True)
class Plant:
    """A built plant: CasADi functions of a mechanical load and its legs.

    Attributes
    ----------
    load : object
        The mechanical load (e.g. :class:`hydraulics.mechanics.MovingMass`).
    legs : tuple of LegSubsystem
    nx : int
        Number of states.
    state_names : tuple of str
        The body's states, then each leg's (prefixed ``leg<i>.`` with several legs).
    state_scale : ndarray (nx,)
        Engineering scale of each state in SI; the integrators iterate on x / scale.
    input_names : tuple of str
        Per leg: ``u`` (valve command, V) or ``dp_v`` (ideal drop source, Pa), and
        ``udir`` (directional command, V) with the directional valve; prefixed with
        several legs.
    load_names : tuple of str
        External loads (``F_L``, N, for the moving mass).
    output_names : tuple of str
        Each leg's ``pA, pB, pL, qv, dp_valve, P_valve`` (prefixed with several legs).
    f : casadi.Function
        ``(x, u, F_L) -> xdot``.
    outputs : casadi.Function
        ``(x, u, F_L) -> y``, :attr:`output_names`.
    jac_x, jac_u, jac_F : casadi.Function
        Jacobians of ``f`` (same inputs).
    power : casadi.Function
        ``(x, u, F_L) -> P``: the input power of the loads, the load's own dissipation
        (contact damping, if any), then each leg's valve, tube and viscous dissipation,
        W (:attr:`power_names`).
    invariants : casadi.Function
        ``(x) -> c``: the conserved oil quantities of each leg, m^3 (:attr:`invariant_names`).
    leg_motion : casadi.Function
        ``(x) -> [y_1..y_n, v_1..v_n]``: each leg's axial displacement (m) and velocity
        (m/s) from the body's state (the load's leg kinematics).
    leg_slices : tuple of slice
        Where each leg's states sit in x.
    pressure_index : tuple of int
        State indices of every chamber pressure (p_A, p_B of each leg), for the
        cavitation guard.
    chamber_names : tuple of str
        A label per entry of :attr:`pressure_index`.
    leg_forces : casadi.Function
        ``(x) -> [F_1..F_n]``: each leg's axial force on the load, N (compression
        positive: A_A p_A - A_B p_B + b v).
    elimination_order : tuple of int or None
        Order of the states in the integrators' Newton elimination: None (as stored)
        for one leg; with several legs each leg's states first and the body's last, so
        that the arrow-shaped Jacobian factors without fill-in.
    cache : dict
        Built integrator functions of this plant.
    """

    load: object
    legs: tuple
    nx: int
    state_names: tuple
    state_scale: np.ndarray
    input_names: tuple
    load_names: tuple
    output_names: tuple
    f: ca.Function
    outputs: ca.Function
    jac_x: ca.Function
    jac_u: ca.Function
    jac_F: ca.Function
    power: ca.Function
    power_names: tuple
    invariants: ca.Function
    invariant_names: tuple
    leg_motion: ca.Function
    leg_slices: tuple
    pressure_index: tuple
    chamber_names: tuple
    leg_forces: ca.Function
    elimination_order: tuple | None = None
    cache: dict = field(default_factory=dict, repr=False)

    @property
    def nu(self) -> int:
        """Number of inputs (one per leg; two with the directional valve, and the supply's)."""
        return len(self.input_names)

    @property
    def nF(self) -> int:
        """Number of external load channels."""
        return len(self.load_names)

    @property
    def state_units(self) -> dict[str, str]:
        """Unit of each state, by name."""
        return {n: STATE_UNITS[n.split(".")[-1]] for n in self.state_names}

    @property
    def output_units(self) -> dict[str, str]:
        """Unit of each output, by name."""
        return {n: LEG_OUTPUT_UNITS[n.split(".")[-1]] for n in self.output_names}

    def index(self, name: str) -> int:
        """Index of the state ``name`` in x."""
        try:
            return self.state_names.index(name)
        except ValueError:
            raise ModelError(f"model has no state {name!r}; states are {self.state_names}") from None

    def rhs(self, x, u, F_L) -> np.ndarray:
        """Evaluate the state derivative ``f(x, u, F_L)`` numerically.

        Parameters
        ----------
        x : array_like (nx,)
            State in SI, ordered as :attr:`state_names`.
        u : float or array_like (nu,)
            Inputs (:attr:`input_names`): valve commands, V.
        F_L : float or array_like (nF,)
            External loads (:attr:`load_names`), N.

        Returns
        -------
        ndarray (nx,)
            dx/dt in SI per second.
        """
        return np.asarray(self.f(x, u, F_L), dtype=float).ravel()

    def linearize(self, x0, *, u0, F0) -> dict[str, np.ndarray]:
        """Jacobians of the right-hand side at (x0, u0, F0), SI.

        Parameters
        ----------
        x0 : array_like (nx,)
            Operating state, SI.
        u0 : float or array_like (nu,)
            Inputs at the operating point (V).
        F0 : float or array_like (nF,)
            Loads at the operating point (N).

        Returns
        -------
        dict
            ``A`` (nx, nx), ``B_u`` (nx, nu), ``E`` (nx, nF).
        """
        return {"A": np.asarray(self.jac_x(x0, u0, F0), dtype=float),
                "B_u": np.asarray(self.jac_u(x0, u0, F0), dtype=float),
                "E": np.asarray(self.jac_F(x0, u0, F0), dtype=float)}

    def rest_state(self, *, W, u) -> np.ndarray:
        """Rest state for the static leg loads W (N, one per leg) and commands u (V)."""
        W = np.broadcast_to(np.asarray(W, dtype=float), (len(self.legs),))
        uu = np.broadcast_to(np.asarray(u, dtype=float), (len(self.legs),))
        x = list(self.load.rest_state())
        for leg, Wi, ui in zip(self.legs, W, uu, strict=True):
            x += leg.rest_state(W=float(Wi), u=float(ui))
        return np.array(x, dtype=float)


def _prefix(names, i: int, n: int) -> list[str]:
    return list(names) if n == 1 else [f"leg{i + 1}.{s}" for s in names]


def plant_expressions(load, legs, x, u, F, *, drop_source: float | None = None,
                      supply: SupplyNode | None = None):
    """xdot, outputs, power and invariants of a load on its legs, as CasADi SX.

    Parameters
    ----------
    load : mechanical load
    legs : sequence of LegSubsystem
    x, u, F : casadi.SX
        State (nx: the body's, each leg's, then the supply's), inputs (each leg's
        ``input_names`` in turn), loads.
    supply : SupplyNode, optional
        The supply the legs' directional valves draw from (its state last in x).
    drop_source : float, optional
        None: the inputs are valve commands (V). A resistance R (Pa s/m^3): each valve
        is replaced by R q + dp_in, the inputs dp_in are pressure drops (Pa; the spool,
        if any, is frozen). R = 0 is the pure drop source of the LQG design model.

    Returns
    -------
    tuple of casadi.SX
        (xdot, outputs, power, invariants).
    """
    nb = len(load.state_names)
    xb = x[:nb]
    kin = load.leg_kinematics(xb)
    if len(kin) != len(legs):
        raise ModelError(f"the load carries {len(kin)} legs, {len(legs)} given")
    k = nb
    j = 0
    pS = x[x.shape[0] - 1] if supply is not None else None
    forces, leg_dot, outs, powers, invs = [], [], [], [], []
    drawn = 0.0
    for leg, (y, v) in zip(legs, kin, strict=True):
        xl = x[k:k + leg.nx]
        k += leg.nx
        ui = u[j]
        ports = (u[j + 1], pS, *(u[j + m] for m in range(2, len(leg.input_names)))) \
            if leg.circuit is not None else None
        j += len(leg.input_names)
        if drop_source is None:
            eq = leg.equations(y, v, xl, ui, ports=ports)
        elif drop_source == 0.0:
            eq = leg.equations(y, v, xl, ui, valve_dp=lambda q, ui=ui: ui, ports=ports)
        else:
            eq = leg.equations(y, v, xl, ui, valve_dp=lambda q, ui=ui: drop_source * q + ui,
                               ports=ports)
        if eq.flows is not None:
            drawn = drawn + eq.flows.q_P
        forces.append(eq.force_terms)
        leg_dot.append(eq.xdot)
        outs.append(eq.outputs)
        powers.append(eq.power)
        invs.append(eq.invariants)
    if supply is not None:
        unload = u[j]
        leg_dot.append(supply.derivative(pS, drawn, unload))
        outs.append(ca.vertcat(pS, supply.relief_flow(pS, unload)))
        invs.append(supply.oil(pS))
    xdot = ca.vertcat(load.dynamics(xb, forces, F), *leg_dot)
    # a load may dissipate too (contact damping): its terms follow the input power
    body_loss = [load.dissipated_power(xb, F)] if getattr(load, "power_names", ()) else []
    power = ca.vertcat(load.input_power(xb, F), *body_loss, *powers)
    return xdot, ca.vertcat(*outs), power, ca.vertcat(*invs)


def _leg_forces(load, legs, x) -> ca.Function:
    kin = load.leg_kinematics(x[:len(load.state_names)])
    k = len(load.state_names)
    out = []
    for leg, (y, v) in zip(legs, kin, strict=True):
        out.append(leg.equations(y, v, x[k:k + leg.nx], 0.0).force)
        k += leg.nx
    return ca.Function("leg_forces", [x], [ca.vertcat(*out)], ["x"], ["F_leg"])


def _leg_motion(load, x, nx) -> ca.Function:
    kin = load.leg_kinematics(x[:len(load.state_names)])
    out = ca.vertcat(*[k[0] for k in kin], *[k[1] for k in kin])
    return ca.Function("leg_motion", [x], [out], ["x"], ["yv"])


def assemble_plant(load, legs, *, drop_source: float | None = None,
                   supply: SupplyNode | None = None) -> Plant:
    """Join a mechanical load and its legs into one :class:`Plant`.

    Parameters
    ----------
    load : mechanical load
        Supplies ``state_names``, ``state_scale``, ``load_names``, ``leg_kinematics``,
        ``dynamics``, ``input_power``, ``rest_state``.
    legs : sequence of LegSubsystem
        One per leg the load carries, in the load's leg order.
    drop_source : float, optional
        None: the inputs are the valve commands (V). A resistance R (Pa s/m^3): each
        valve is replaced by R q + dp_in and the inputs are dp_in (Pa).
    supply : SupplyNode, optional
        The shared supply of legs built with their directional valve
        (``ModelOptions(directional=True)``): its state ``pS`` follows the legs', its
        outputs ``pS, q_relief`` the legs', its oil the legs' invariants; each such
        leg has the inputs ``u, udir``, and the supply's input ``unload`` (0..1) follows
        the legs'.

    Returns
    -------
    Plant
    """
    legs = tuple(legs)
    if not legs or not all(isinstance(g, LegSubsystem) for g in legs):
        raise ParameterError("a plant needs one or more LegSubsystem legs")
    with_circuit = [g.circuit is not None for g in legs]
    if any(with_circuit) != (supply is not None) or (any(with_circuit) and not all(with_circuit)):
        raise ParameterError("legs with a directional valve need a supply, and a supply "
                             "needs every leg with its directional valve")
    n = len(legs)
    names = list(load.state_names)
    scale = [np.asarray(load.state_scale, dtype=float)]
    pidx, chambers, outs, invs = [], [], [], []
    powers = ["input", *getattr(load, "power_names", ())]
    inputs = []
    for i, leg in enumerate(legs):
        pidx += [len(names), len(names) + 1]
        chambers += _prefix(_CHAMBERS, i, n) if n == 1 else \
            [f"leg {i + 1} {c}" for c in _CHAMBERS]
        names += _prefix(leg.state_names, i, n)
        scale.append(leg.state_scale)
        outs += _prefix(leg.output_names, i, n)
        powers += _prefix(leg.power_names, i, n)
        invs += _prefix(leg.invariant_names, i, n)
        inputs += _prefix(("u" if drop_source is None else "dp_v",) + leg.input_names[1:], i, n)
    n_legs_states = len(names)
    if supply is not None:
        names += list(supply.state_names)
        scale.append(supply.state_scale)
        outs += list(supply.output_names)
        invs.append("supply_oil")
        inputs += list(supply.input_names)
    nx = len(names)
    starts = np.cumsum([len(load.state_names)] + [g.nx for g in legs])
    slices = tuple(slice(int(a), int(a) + g.nx) for a, g in zip(starts[:-1], legs, strict=True))
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", len(inputs))
    F = ca.SX.sym("F_L", len(load.load_names))
    xdot, y, P, c = plant_expressions(load, legs, x, u, F, drop_source=drop_source,
                                      supply=supply)
    ins, in_names = [x, u, F], ["x", "u", "F_L"]

    def fun(name, expr, out):
        return ca.Function(name, ins, [expr], in_names, [out])

    return Plant(
        load=load, legs=legs, nx=nx, state_names=tuple(names),
        state_scale=np.concatenate(scale), input_names=tuple(inputs),
        load_names=tuple(load.load_names), output_names=tuple(outs),
        f=fun("f", xdot, "xdot"), outputs=fun("outputs", y, "y"),
        jac_x=fun("jac_x", ca.jacobian(xdot, x), "jac_x"),
        jac_u=fun("jac_u", ca.jacobian(xdot, u), "jac_u"),
        jac_F=fun("jac_F", ca.jacobian(xdot, F), "jac_F"),
        power=fun("power", P, "P"), power_names=tuple(powers),
        invariants=ca.Function("invariants", [x], [c], ["x"], ["c"]),
        invariant_names=tuple(invs), leg_motion=_leg_motion(load, x, len(names)),
        leg_slices=slices, pressure_index=tuple(pidx),
        chamber_names=tuple(chambers), leg_forces=_leg_forces(load, legs, x),
        elimination_order=None if n == 1 else tuple(
            list(range(len(load.state_names), n_legs_states))
            + list(range(len(load.state_names))) + list(range(n_legs_states, nx))))


__all__ = ["STATE_UNITS", "Plant", "assemble_plant", "plant_expressions"]
