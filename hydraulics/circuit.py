"""A leg's circuit: the directional valve's lands, the load-holding valve, the supply.

The flow laws of ``docs/circuit.md``, written once for CasADi symbols and NumPy arrays:

* a land (and the open check valve) is an orifice q = K a dp / (dp^2 + dp_l^2)^(1/4):
  turbulent K a sqrt(|dp|) sign(dp) above the laminar band dp_l, linear below;
* the path P -> A (extend) is the land in series with the pilot-operated check valve,
  one orifice of conductance K_eq = K_v a K_c / sqrt((K_v a)^2 + K_c^2) that opens only
  above the check's cracking pressure; A -> T (retract) the same path with the check
  opened by its pilot on the B line (a_c = clip((phi p_B - p_A - dp_crack) / dp_open,
  0, 1), K_c a_c); the A side is leak-free when the spool is centred;
* the B lands: B -> T (extend; and in the centre with ``rod_side = "tank"``, closing
  over the first tenth of the retract stroke), P -> B (retract), and a laminar leakage
  P -> B and B -> T at any spool position; the make-up (anti-cavitation) check valve
  T -> B above its cracking pressure;
* the relief valve passes q_pump (p_S - p_relief) / dp_override above its cracking
  pressure (smoothed over :data:`RELIEF_BAND`).

Flows are volumes at zero gauge pressure per second (m^3/s; the mass over the oil's
reference density), so that the oil they carry from one node to another is conserved
exactly with the barotropic oil of :mod:`hydraulics.leg`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hydraulics.laws import _ops, contact_force, orifice

#: Smoothing band of the relief valve's cracking point, Pa.
RELIEF_BAND = 2e4
#: Fraction of the retract stroke over which a "tank" centre's B -> T land closes.
CENTRE_OVERLAP = 0.1
#: Directional-valve centres: B closed (leakage only) or B -> T open.
CENTRES = ("locked", "tank")


#: Added to K1^2 + K2^2 in :func:`series`, (m^3/(s Pa^0.5))^2: keeps two shut orifices
#: at 0 instead of 0/0 (10^-28 of a land's K_v^2).
SERIES_GUARD = 1e-40


def series(K1, K2):
    """Conductance of two orifices K1, K2 in series, K1 K2 / sqrt(K1^2 + K2^2)."""
    ops = _ops(K1, K2)
    return K1 * K2 / ops.sqrt(K1 * K1 + K2 * K2 + SERIES_GUARD)


@dataclass(frozen=True)
class LegFlows:
    """The flows of one leg's circuit at one state, m^3/s (reference volumes).

    Attributes
    ----------
    q_PA : flow into chamber A through the check valve (negative: A -> T, retracting)
    q_BT : flow out of chamber B through the valve (negative: P -> B, retracting)
    q_P : flow the leg draws from the supply (P -> A, P -> B, leakage)
    q_T : flow the leg returns to the tank (A -> T, B -> T, leakage)
    """

    q_PA: object
    q_BT: object
    q_P: object
    q_T: object


class DirectionalLaw:
    """The directional valve with the check valve on A, for a parameter set and centre.

    Parameters
    ----------
    params : HSDParams
        Uses ``directional``, ``check`` and ``supply.p_tank``.
    centre : {"locked", "tank"}
        The rod side in the centre: closed (leakage only) or open to the tank.
    """

    def __init__(self, params, *, centre: str = "locked") -> None:
        if centre not in CENTRES:
            raise ValueError(f"centre {centre!r} is not one of {CENTRES}")
        self.dv, self.cv = params.directional, params.check
        self.p_tank = params.supply.p_tank
        self.centre = centre

    def openings(self, spool):
        """(a+, a-, a_BT): extend and retract land openings and the B -> T opening, -."""
        ops = _ops(spool)
        x = spool / self.dv.u_max
        a_plus, a_minus = ops.fmax(x, 0.0), ops.fmax(-x, 0.0)
        if self.centre == "tank":
            centre = ops.fmax(1.0 - a_minus / CENTRE_OVERLAP, 0.0)
            return a_plus, a_minus, ops.fmax(a_plus, centre)
        return a_plus, a_minus, a_plus

    def pilot_opening(self, *, pA, pB):
        """Opening of the check valve by its pilot, 0..1, at p_A and p_B (Pa gauge)."""
        ops = _ops(pA, pB)
        cv = self.cv
        excess = cv.pilot_ratio * (pB - self.p_tank) - (pA - self.p_tank) - cv.dp_crack
        return ops.fmin(ops.fmax(excess / cv.dp_open, 0.0), 1.0)

    def flows(self, spool, *, pA, pB, pS, hold=0.0) -> LegFlows:
        """The leg's flows at spool position ``spool`` (V) and pressures (Pa gauge).

        ``hold`` (0..1): a lock valve on the B port closed (the rod side's pilot-operated
        check valve): B's land, leakage and make-up flows scaled by 1 - hold.
        """
        ops = _ops(spool, pA, pB, pS)
        dv, cv, pT = self.dv, self.cv, self.p_tank
        dl = dv.dp_laminar
        a_plus, a_minus, a_bt = self.openings(spool)
        # P -> A through the land and the check valve, which opens above its cracking
        # pressure; A -> T through both, the check opened by its pilot on the B line
        p_to_a = orifice(series(dv.K_v * a_plus, cv.K), 1.0,
                         ops.fmax(pS - pA - cv.dp_crack, 0.0), dl)
        a_c = self.pilot_opening(pA=pA, pB=pB)
        a_to_t = orifice(series(dv.K_v * a_minus, cv.K * a_c), 1.0, pA - pT, dl)
        b_to_t = orifice(dv.K_v, a_bt, pB - pT, dl) + dv.G_leak * (pB - pT)
        p_to_b = orifice(dv.K_v, a_minus, pS - pB, dl) + dv.G_leak * (pS - pB)
        # the make-up check valve refills B from the tank below its cracking pressure
        makeup = orifice(cv.K_makeup, 1.0, ops.fmax(pT - pB - cv.makeup_crack, 0.0), dl)
        b_open = 1.0 - hold
        b_to_t, p_to_b, makeup = b_open * b_to_t, b_open * p_to_b, b_open * makeup
        return LegFlows(q_PA=p_to_a - a_to_t, q_BT=b_to_t - p_to_b - makeup,
                        q_P=p_to_a + p_to_b, q_T=a_to_t + b_to_t - makeup)


@dataclass(frozen=True)
class LandGains:
    """Small-signal coefficients of one land at an operating point (SI).

    Attributes
    ----------
    q0 : float
        Flow at the operating point, m^3/s.
    K_q : float
        Flow gain dq/du, m^3/(s V).
    K_c : float
        Flow-pressure coefficient dq/d(dp), m^3/(s Pa).
    K_p : float
        Pressure gain K_q / K_c, Pa/V: the drop change that holds the flow when the
        command changes.
    """

    q0: float
    K_q: float
    K_c: float
    K_p: float


def land_gains(params, *, u0: float, dp0: float) -> LandGains:
    """Linearise one land of the directional valve at command u0 (V) and drop dp0 (Pa).

    Differentiates the land law of :func:`orifice` (CasADi), not a hand formula, so that
    a test can hold it against K_q = K_v sqrt(dp0) / u_max, K_c = K_v a / (2 sqrt(dp0)).
    """
    dv = params.directional
    u, dp = ca.SX.sym("u"), ca.SX.sym("dp")
    q = orifice(dv.K_v, u / dv.u_max, dp, dv.dp_laminar)
    f = ca.Function("land", [u, dp], [q, ca.jacobian(q, u), ca.jacobian(q, dp)])
    q0, kq, kc = (float(v) for v in f(u0, dp0))
    return LandGains(q0=q0, K_q=kq, K_c=kc, K_p=kq / kc if kc != 0 else float("inf"))


class SupplyNode:
    """The supply's pressure node: the pump, the relief valve and the legs' draws.

    State ``pS`` (Pa gauge): V_line / K dpS/dt = exp(-pS/K) (q_pump - q_relief - sum q_P)
    with varying volumes (reference volumes in, the node's oil mass conserved), the
    linear form with constant volumes. Input ``unload`` (0..1): the pump unloaded.
    """

    state_names = ("pS",)
    state_scale = np.array([1e6])
    output_names = ("pS", "q_relief")
    input_names = ("unload",)

    def __init__(self, params, *, volumes: str = "varying") -> None:
        self.supply = params.supply
        self.K = params.oil.K
        self.volumes = volumes

    def relief_flow(self, pS, unload=0.0):
        """Flow over the relief valve, m^3/s, at the supply pressure pS (Pa gauge).

        ``unload`` (0..1) lowers the cracking pressure from p_relief to p_unload (the
        pump unloaded).
        """
        ops = _ops(pS, unload)
        s = self.supply
        d = pS - (s.p_relief - unload * (s.p_relief - s.p_unload))
        return s.q_pump / s.dp_override * 0.5 * (d + ops.sqrt(d * d + RELIEF_BAND**2))

    def rest_pressure(self) -> float:
        """pS with every valve centred and no draw: the whole pump flow over the relief."""
        s = self.supply
        # 0.5 (d + sqrt(d^2 + w^2)) = dp_override, solved for d
        return s.p_relief + s.dp_override - RELIEF_BAND**2 / (4.0 * s.dp_override)

    def derivative(self, pS, q_drawn, unload=0.0):
        """dpS/dt, Pa/s, for the legs' total draw q_drawn (m^3/s) and the unloading (0..1)."""
        net = self.supply.q_pump - self.relief_flow(pS, unload) - q_drawn
        if self.volumes == "varying":
            net = ca.exp(-pS / self.K) * net
        return self.K * net / self.supply.V_line

    def oil(self, pS):
        """Oil in the line as a reference volume, m^3 (its change is the net inflow)."""
        V = self.supply.V_line
        if self.volumes == "varying":
            exp = ca.exp if isinstance(pS, (ca.SX, ca.MX)) else np.exp
            return exp(pS / self.K) * V
        return V / self.K * pS


def amplifier_ramp(previous: float, command: float, *, u_max: float, ramp: float,
                   dt: float) -> float:
    """The valve amplifier's ramp: the command moves at most u_max dt / ramp per step, V."""
    if ramp <= 0:
        return float(command)
    step = u_max * dt / ramp
    return float(np.clip(command, previous - step, previous + step))


def end_stop_force(pen, pen_rate, *, k: float, c: float, eps: float = 1e-6):
    """Force of a unilateral end stop at penetration pen (m) and its rate (m/s), N: the
    contact law of :mod:`hydraulics.laws` smoothed over eps, never pulling."""
    return contact_force(pen, pen_rate, k=k, c=c, eps=eps, never_pull=True)


__all__ = ["CENTRES", "CENTRE_OVERLAP", "RELIEF_BAND", "DirectionalLaw", "LandGains", "LegFlows",
           "SupplyNode", "amplifier_ramp", "end_stop_force", "land_gains", "series"]
