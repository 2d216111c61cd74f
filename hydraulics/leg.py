"""The leg subsystem: one servo-hydraulic cylinder with its shock damper, as equations.

A leg is a component between two bodies (as Project Chrono's ``ChHydraulicActuator``):
it takes the piston's axial displacement ``y`` (m, positive when the load pushes the
piston in) and velocity ``v`` (m/s) from the mechanical load that carries it, and the
valve command, and gives back its state derivatives, the axial force it exerts on the
load, its outputs, its dissipated power and its conserved oil quantities. It knows
nothing about what it carries; :mod:`hydraulics.plant` assembles legs with a
mechanical load (:mod:`hydraulics.mechanics`) into one right-hand side.

Leg states (passive damper), gauge pressures, SI:

======  =====================================================================
``pA``  piston-side (chamber A) pressure, Pa gauge
``pB``  rod-side (chamber B) pressure, Pa gauge (locked rod side)
``qc``  tube flow from chamber A towards the accumulator, m^3/s
``pa``  accumulator gas pressure, Pa gauge
``u_eff`` spool position, V (only with the valve lag)
======  =====================================================================

``damper="none"`` seals chamber A (states pA, pB). Equations (V_A = V_A0 +
A_A (y_s - y), V_B = V_B0 + A_B (h - y_s + y) with ``volumes="varying"``)::

    force on the load  F = A_A pA - A_B pB + b v       (b: the cylinder's viscous friction)
    L_h dqc/dt = pA - pa - R_h qc - dp_v(qc, u)
    (V_A/K) dpA/dt = A_A v - qc,   (V_B/K) dpB/dt = -A_B v,
    dpa/dt = exp((pA - pa)/K) qc / (C_acc(pa) + V_oil(pa)/K)

(``volumes="constant"``: C_A, C_B at y = 0 and dpa/dt = qc / C_acc, Eq. 47 as printed).
The accumulator laws and the valve laws are those of :mod:`hydraulics.model` and
:mod:`hydraulics.valve`; ``docs/model.md`` gives the derivation and the conventions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hydraulics.circuit import DirectionalLaw, LegFlows, end_stop_force
from hydraulics.laws import orifice
from hydraulics.valve import ValveLaw, valve_law_from_params

#: Engineering scale of each leg state (MPa, 6 L/min, MPa, V) the integrators iterate in.
LEG_SCALE = {"pA": 1e6, "pB": 1e6, "qc": 1e-4, "pa": 1e6, "u_eff": 1.0, "spool": 1.0}
#: Output names of one leg and their units.
LEG_OUTPUTS = ("pA", "pB", "pL", "qv", "dp_valve", "P_valve")
#: Outputs a leg with its directional valve adds (docs/circuit.md).
CIRCUIT_OUTPUTS = ("q_PA", "q_BT", "q_P", "q_T", "F_stop")
LEG_OUTPUT_UNITS = {"pA": "Pa gauge", "pB": "Pa gauge", "pL": "Pa", "qv": "m^3/s",
                    "dp_valve": "Pa", "P_valve": "W", "q_PA": "m^3/s", "q_BT": "m^3/s",
                    "q_P": "m^3/s", "q_T": "m^3/s", "F_stop": "N", "pS": "Pa gauge",
                    "q_relief": "m^3/s"}
#: Dissipated power terms of one leg, W.
LEG_POWERS = ("valve", "tube", "viscous")
#: Conserved oil quantities of one leg (locked rod side), m^3.
LEG_INVARIANTS = ("side_A", "side_B")


@dataclass(frozen=True)
class RodTank:
    """The rod side's path to the tank through the directional valve's centre land, on a
    plant without the valve's own model: the same land as the circuit's B -> T in the
    centre (:class:`hydraulics.circuit.DirectionalLaw` with ``centre="tank"``), the
    regularised orifice of :func:`hydraulics.laws.orifice` with the valve's K_v at full
    opening and its laminar band, plus the B land's laminar leakage.

    Attributes
    ----------
    K : float
        Flow coefficient, m^3/(s Pa^0.5): ``directional.K_v``, one land of the 35 L/min
        valve (35 L/min at 0.5 MPa). A tenth of it (3.5 L/min at 0.5 MPa) cannot refill
        chamber B from a vented tank under a 1 kN pulse: the rod side cavitates
        (measured).
    dp_laminar : float
        Laminar/turbulent transition, Pa (``directional.dp_laminar``).
    G_leak : float
        The B land's leakage conductance, m^3/(s Pa) (``directional.G_leak``).
    p_tank : float
        Tank pressure, Pa gauge (``supply.p_tank``).
    """

    K: float
    dp_laminar: float
    G_leak: float = 0.0
    p_tank: float = 0.0

    @classmethod
    def of(cls, params) -> RodTank:
        """The centre land of ``params.directional`` to the tank of ``params.supply``."""
        dv = params.directional
        return cls(K=dv.K_v, dp_laminar=dv.dp_laminar, G_leak=dv.G_leak,
                   p_tank=params.supply.p_tank)

    @classmethod
    def preload(cls, params) -> RodTank:
        """A pressure-reducing and relieving valve on the B line set at ``params.p_B0``:
        the same regularised orifice towards a source held at the set pressure, feeding
        chamber B below it and relieving it above (assumption: a valve of the directional
        valve's size, one land of the 35 L/min valve with its laminar band, no leakage;
        the supply behind it keeps the set pressure)."""
        dv = params.directional
        return cls(K=dv.K_v, dp_laminar=dv.dp_laminar, G_leak=0.0, p_tank=params.p_B0)

    def flow(self, dp):
        """Flow from chamber B to the tank, m^3/s, for dp = p_B - p_tank (Pa)."""
        return orifice(self.K, 1.0, dp, self.dp_laminar) + self.G_leak * dp


def _phi(p, K: float):
    """Barotropic compression energy per unit volume K (exp(p/K) - 1) - p, J/m^3."""
    return K * np.expm1(p / K) - p


def _smoothmax0(x, w: float):
    """Smooth max(x, 0) with a hyperbolic joint of width w (same unit as x)."""
    return 0.5 * (x + ca.sqrt(x * x + w * w))


@dataclass(frozen=True)
class LegEquations:
    """What one leg contributes to a plant, as CasADi expressions.

    Attributes
    ----------
    xdot : casadi.SX
        Derivatives of the leg's own states (SI per second).
    force : casadi.SX
        Axial force of the leg on the load, N, positive opposing ``y`` (pushing the
        load back out): the sum of ``force_terms``.
    force_terms : tuple of casadi.SX
        Its parts b v, A_A p_A, -A_B p_B (N), so that a load can subtract them one by
        one (the one-leg balance F_L - b v - A_A p_A + A_B p_B, rounding included).
    outputs : casadi.SX
        :data:`LEG_OUTPUTS` (Pa, Pa, Pa, m^3/s, Pa, W).
    power : casadi.SX
        :data:`LEG_POWERS` dissipated power, W (valve dp_v qc, tube R_h qc^2,
        viscous b v^2).
    invariants : casadi.SX
        :data:`LEG_INVARIANTS`, m^3 (constant over any run with a locked rod side; with
        the directional valve the chambers' oil, which the port flows change).
    flows : LegFlows or None
        The directional valve's flows (with ``ModelOptions(directional=True)``).
    """

    xdot: ca.SX
    force: ca.SX
    force_terms: tuple
    outputs: ca.SX
    power: ca.SX
    invariants: ca.SX
    flows: LegFlows | None = None


class LegSubsystem:
    """One leg's hydraulics for a parameter set and model options.

    Parameters
    ----------
    params : HSDParams
        The leg's parameters (only the hydraulic and actuator sections are used; the
        load section belongs to the mechanical load).
    options : ModelOptions
        Damper, valve law, accumulator law, volumes, valve lag, seat band, leakage.
    """

    def __init__(self, params, options) -> None:
        self.params = params
        self.options = options
        p = params
        self.passive = options.damper == "passive"
        rod_side = getattr(options, "rod_side", "locked")
        # with the directional valve, its lands (and its centre) carry the rod side
        directional = getattr(options, "directional", False)
        # with the directional valve, the B-line preload valve is switched in by an
        # input (1: holding the leg locked; 0: off while the directional valve moves it)
        self.circuit = DirectionalLaw(p, centre="locked" if rod_side == "preload" else
                                      rod_side) if directional else None
        self.preload = RodTank.preload(p) if directional and rod_side == "preload" else None
        self.tank = (RodTank.of(p) if rod_side == "tank" else RodTank.preload(p)
                     if rod_side == "preload" else None) if self.circuit is None else None
        self.power_names = LEG_POWERS + (("tank",) if self.tank else ()) + \
            (("preload",) if self.preload else ())
        self.invariant_names = ("side_A",) if self.tank else LEG_INVARIANTS
        self.has_lag = bool(self.passive and options.valve_lag and p.valve.tau > 0)
        self.has_spool = bool(self.circuit is not None and p.directional.tau > 0)
        names = ["pA", "pB"] + (["qc", "pa"] if self.passive else []) + \
            (["u_eff"] if self.has_lag else []) + (["spool"] if self.has_spool else [])
        self.rod_lock = bool(directional and getattr(options, "rod_lock", False))
        self.input_names: tuple[str, ...] = ("u",) if self.circuit is None else \
            ("u", "udir") + (("pre",) if self.preload else ()) + \
            (("hold",) if self.rod_lock else ())
        self.output_names: tuple[str, ...] = LEG_OUTPUTS + \
            (CIRCUIT_OUTPUTS if self.circuit is not None else ())
        self.state_names: tuple[str, ...] = tuple(names)
        self.state_scale = np.array([LEG_SCALE[n] for n in names])
        self.valve_law: ValveLaw = valve_law_from_params(p, options.valve, u_leak=options.u_leak)
        self._build_accumulator()

    @property
    def nx(self) -> int:
        """Number of leg states."""
        return len(self.state_names)

    def _build_accumulator(self) -> None:
        p, o = self.params, self.options
        K, acc = p.oil.K, p.accumulator
        pa = ca.SX.sym("pa")
        if o.accumulator == "constant":
            V_oil = p.C_a * pa
        else:
            p0_abs = acc.p0 + p.oil.p_atm
            p_eff = p0_abs + _smoothmax0(pa - acc.p0, o.seat_band)
            # (p0/p_eff)^(1/kappa) as exp(log(.)/kappa): its derivative reuses the same
            # exp node, so volume and capacitance cost one exp and one log, not two pows
            gas_ratio = ca.exp(ca.log(p0_abs / p_eff) / acc.kappa)
            V_oil = acc.V0 * (1.0 - gas_ratio) + acc.V_oil_seat / K * pa
        C_acc = ca.jacobian(V_oil, pa)
        self.oil_volume_acc = ca.Function("oil_volume_acc", [pa], [V_oil], ["pa"], ["V_oil"])
        self.acc_capacitance = ca.Function("acc_capacitance", [pa], [C_acc], ["pa"], ["C_acc"])
        # both laws from one evaluation (shared subexpressions) for the right-hand side
        self._acc_law = ca.Function("acc_law", [pa], [V_oil, C_acc])

    def volumes(self, y):
        """Chamber volumes V_A, V_B (m^3) at the displacement y (m); SX or NumPy."""
        p, act = self.params, self.params.actuator
        if self.options.volumes == "varying":
            return (act.V_A0 + p.A_A * (act.y_s - y), act.V_B0 + p.A_B * (act.h - act.y_s + y))
        return float(p.V_A(0.0)), float(p.V_B(0.0))

    def equations(self, y, v, xl, u, *, valve_dp: Callable | None = None,
                  ports=None) -> LegEquations:
        """The leg's equations at displacement y, velocity v, leg state xl, command u.

        Parameters
        ----------
        y, v : casadi.SX
            Piston displacement (m) and velocity (m/s) from the mechanical load.
        xl : casadi.SX
            Leg states, ordered as :attr:`state_names`.
        u : casadi.SX
            Valve command, V (the spool follows it with the lag when there is one).
        valve_dp : callable, optional
            ``q -> dp`` replacing the valve law (an ideal pressure-drop source, for
            the design model's virtual input); the spool state is then frozen.
        ports : tuple, optional
            With the directional valve: (udir, pS), the directional command (V) and
            the supply pressure (Pa gauge), then the inputs after ``udir`` in
            :attr:`input_names` (``pre``: the B-line preload valve switched in, 0..1;
            ``hold``: the rod side's lock valve closed, 0..1); None: command 0 at the
            relief pressure, those valves off (for the force alone).

        Returns
        -------
        LegEquations
        """
        p, o = self.params, self.options
        K, A_A, A_B, b = p.oil.K, p.A_A, p.A_B, p.actuator.b
        pA, pB = xl[0], xl[1]
        V_A, V_B = self.volumes(y)
        force_terms = (b * v, A_A * pA, -(A_B * pB))
        if self.circuit is not None:
            # the end stops at stroke 0 (pushing out) and h (pulling in)
            act = p.actuator
            pos = act.y_s - y
            f_low = end_stop_force(-pos, v, k=act.k_stop, c=act.c_stop)
            f_high = end_stop_force(pos - act.h, -v, k=act.k_stop, c=act.c_stop)
            force_terms = force_terms + (f_low - f_high,)
        force = force_terms[0]
        for term in force_terms[1:]:
            force = force + term
        if self.passive:
            qc, pa = xl[2], xl[3]
            u_valve = xl[4] if self.has_lag else u
            dp_v = self.valve_law.dp(qc, u_valve) if valve_dp is None else valve_dp(qc)
            Vo, C_acc = self._acc_law(pa)
            pAdot = K * (A_A * v - qc) / V_A
            pBdot = -K * A_B * v / V_B
            if o.volumes == "varying":
                padot = ca.exp((pA - pa) / K) * qc / (C_acc + Vo / K)
            else:
                padot = qc / C_acc
            qcdot = (pA - pa - p.R_h * qc - dp_v) / p.L_h
            parts = [pAdot, pBdot, qcdot, padot]
            if self.has_lag:
                parts.append(0.0 if valve_dp is not None else (u - xl[4]) / p.valve.tau)
            qv, P_valve, P_tube = qc, dp_v * qc, p.R_h * qc * qc
        else:
            parts = [K * A_A * v / V_A, -K * A_B * v / V_B]
            qv = dp_v = P_valve = P_tube = ca.SX(0.0)
            Vo = pa = None
        flows = None
        if self.circuit is not None:
            udir, pS = (0.0, p.supply.p_relief) if ports is None else ports[:2]
            spool = xl[self.state_names.index("spool")] if self.has_spool else udir
            extra = dict.fromkeys(self.input_names[2:], 0.0)
            if ports is not None:
                extra.update(zip(self.input_names[2:], ports[2:], strict=True))
            # with a rod lock (the B port's pilot-operated check valve, as on outrigger
            # cylinders) closed, B's land, leakage and make-up flows stop
            flows = self.circuit.flows(spool, pA=pA, pB=pB, pS=pS,
                                       hold=extra.get("hold", 0.0))
            q_int = p.actuator.C_int * (pA - pB)
            into_A, into_B = flows.q_PA - q_int, q_int - flows.q_BT
            q_pre = None
            if self.preload is not None:
                # the B line's pressure-reducing and relieving valve, switched in
                q_pre = extra["pre"] * self.preload.flow(pB - self.preload.p_tank)
                into_B = into_B - q_pre
            if o.volumes == "varying":
                # reference volumes in: the chamber's oil mass changes by exactly them
                into_A, into_B = ca.exp(-pA / K) * into_A, ca.exp(-pB / K) * into_B
            parts[0] = parts[0] + K * into_A / V_A
            parts[1] = parts[1] + K * into_B / V_B
            if self.has_spool:
                parts.append((udir - spool) / p.directional.tau)
        pL = pA - (A_B / A_A) * pB
        power = [P_valve, P_tube, b * v * v]
        if self.tank is not None:
            # chamber B drains to the tank: its oil leaves with the energy K expm1(p_B/K)
            # per volume (varying volumes; p_B with constant ones), dissipated in the land
            q_bt = self.tank.flow(pB - self.tank.p_tank)
            parts[1] = parts[1] - K * q_bt / V_B
            power.append(q_bt * (K * ca.expm1(pB / K) if o.volumes == "varying" else pB))
        if self.preload is not None:
            # the oil's energy leaving chamber B through the preload valve (negative
            # while the valve feeds B): an exchange with the valve's source, not a loss
            power.append(q_pre * (K * ca.expm1(pB / K) if o.volumes == "varying" else pB))
        if o.volumes == "varying":
            side_A = ca.exp(pA / K) * V_A + (ca.exp(pa / K) * Vo if self.passive else 0.0)
            side_B = ca.exp(pB / K) * V_B
        else:
            side_A = V_A / K * pA - A_A * y + (Vo if self.passive else 0.0)
            side_B = V_B / K * pB + A_B * y
        outputs = [pA, pB, pL, qv, dp_v, P_valve]
        if flows is not None:
            outputs += [flows.q_PA, flows.q_BT, flows.q_P, flows.q_T, force_terms[3]]
        return LegEquations(
            xdot=ca.vertcat(*parts), force=force, force_terms=force_terms,
            outputs=ca.vertcat(*outputs),
            power=ca.vertcat(*power),
            invariants=side_A if self.tank is not None else ca.vertcat(side_A, side_B),
            flows=flows)

    # -- stored energy (NumPy, per sample) -----------------------------------------
    def oil_volume(self, pa) -> np.ndarray:
        """Accumulator oil-side volume V_oil(pa), m^3, for gauge pressures pa (1-D)."""
        pa = np.atleast_1d(np.asarray(pa, dtype=float))
        return np.asarray(self.oil_volume_acc.map(pa.size)(pa.reshape(1, -1)),
                          dtype=float).ravel()

    def gas_energy(self, pa, *, p_ref: float, nodes: int = 64) -> np.ndarray:
        """Gas energy int_{p_ref}^{pa} p dV_oil(p) for each entry of ``pa``, J.

        Integrated by parts, [p V_oil] - int V_oil dp, with Gauss-Legendre quadrature
        (``nodes`` points) of the smooth oil-volume law; negative below p_ref.
        """
        pa = np.atleast_1d(np.asarray(pa, dtype=float))
        xg, wg = np.polynomial.legendre.leggauss(nodes)
        half = 0.5 * (pa - p_ref)
        mid = 0.5 * (pa + p_ref)
        pts = mid[:, None] + half[:, None] * xg[None, :]
        Vq = self.oil_volume(pts.ravel()).reshape(pts.shape)
        integral = half * (Vq @ wg)
        return pa * self.oil_volume(pa) - p_ref * self.oil_volume(p_ref)[0] - integral

    def stored_energy(self, y: np.ndarray, xl: np.ndarray, *,
                      pa_ref: float | None = None) -> dict[str, np.ndarray]:
        """The leg's stored energies per sample, J (``hydraulics.energy``'s docstring).

        Parameters
        ----------
        y : ndarray (N,)
            The leg's axial displacement, m.
        xl : ndarray (N, nx)
            The leg's states (:attr:`state_names`), SI.
        pa_ref : float, optional
            Gas pressure of zero gas energy, Pa gauge (default the first sample's).

        Returns
        -------
        dict
            ``oil`` (chambers A + B), ``line`` (1/2 L_h q_c^2), ``gas`` and ``oil_acc``
            (the accumulator's oil, compressible with varying volumes), arrays (N,).
        """
        p = self.params
        K = p.oil.K
        pA, pB = xl[:, 0], xl[:, 1]
        V_A, V_B = self.volumes(y)
        if self.options.volumes == "varying":
            oil = V_A * _phi(pA, K) + V_B * _phi(pB, K)
        else:
            oil = 0.5 * V_A / K * pA**2 + 0.5 * V_B / K * pB**2
        zero = np.zeros_like(pA)
        out = {"oil": oil, "line": zero, "gas": zero, "oil_acc": zero}
        if self.passive:
            qc, pa = xl[:, 2], xl[:, 3]
            out["line"] = 0.5 * p.L_h * qc**2
            out["gas"] = self.gas_energy(pa, p_ref=float(pa[0]) if pa_ref is None else pa_ref)
            if self.options.volumes == "varying":
                out["oil_acc"] = self.oil_volume(pa) * _phi(pa, K)
        return out

    def line_defect_power(self, xl: np.ndarray) -> np.ndarray:
        """Power defect of the volumetric line equation, q_c phi(p_A - p_a), W (N,).

        Zero with constant volumes or without damper (the model's balance is exact).
        """
        if not self.passive or self.options.volumes != "varying":
            return np.zeros(xl.shape[0])
        return xl[:, 2] * _phi(xl[:, 0] - xl[:, 3], self.params.oil.K)

    def rest_state(self, *, W: float, u: float) -> list[float]:
        """Leg states at rest under the axial static load W (N) and command u (V).

        p_B = p_B0 (locked rod side) or the tank pressure, p_A = (W + A_B p_B) / A_A, no
        flow, gas at p_A, spool at u; the directional valve's spool centred.
        """
        p = self.params
        if self.circuit is not None:
            pB = p.p_B0 if self.circuit.centre == "locked" else self.circuit.p_tank
        else:
            pB = p.p_B0 if self.tank is None else self.tank.p_tank
        pA = (W + p.A_B * pB) / p.A_A
        x = [pA, pB]
        if self.passive:
            x += [0.0, pA]
        if self.has_lag:
            x.append(float(u))
        if self.has_spool:
            x.append(0.0)
        return x


__all__ = [
    "CIRCUIT_OUTPUTS",
    "LEG_INVARIANTS",
    "LEG_OUTPUTS",
    "LEG_OUTPUT_UNITS",
    "LEG_POWERS",
    "LEG_SCALE",
    "LegEquations",
    "LegSubsystem",
    "RodTank",
]
