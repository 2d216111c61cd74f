"""Nonlinear model of the servo-hydraulic actuator with its shock damper (paper Eq. 47).

States (passive damper), gauge pressures, SI:

======  =====================================================================
``y``   shock displacement, m, positive when the load pushes the piston in
``v``   dy/dt, m/s
``pA``  piston-side (chamber A) pressure, Pa gauge
``pB``  rod-side (chamber B) pressure, Pa gauge
``qc``  tube flow from chamber A towards the accumulator, m^3/s
``pa``  accumulator gas pressure, Pa gauge
======  =====================================================================

``damper="none"`` closes chamber A (4 states y, v, pA, pB). ``valve_lag=True`` (with
``valve.tau > 0``) appends the spool state ``u_eff`` (V), du_eff/dt = (u - u_eff)/tau.

Equations (MODEL-NOTES 3 signs; V_A = V_A0 + A_A (y_s - y), V_B = V_B0 + A_B (h - y_s + y))::

    m dv/dt   = F_L - b v - A_A pA + A_B pB
    L_h dqc/dt = pA - pa - R_h qc - dp_v(qc, u)

* ``volumes="constant"`` (Eq. 47 as printed, C_A = V_A(0)/K, C_B = V_B(0)/K)::

      C_A dpA/dt = A_A v - qc,  C_B dpB/dt = -A_B v,  dpa/dt = qc / C_acc(pa)

* ``volumes="varying"`` (Eqs. 37-40 with the position-dependent volumes) is written
  as the mass balance of an oil with constant bulk modulus, rho = rho_ref exp(p/K)
  (which is what C = V/K means)::

      (V_A(y)/K) dpA/dt = A_A v - qc,   (V_B(y)/K) dpB/dt = -A_B v,
      dpa/dt = exp((pA - pa)/K) qc / (C_acc(pa) + V_oil(pa)/K)

  so that the oil mass in A + tube + accumulator and in B is conserved exactly; the
  accumulator equation differs from Eq. 47's qc/C_a by the density ratio of the
  oil that crosses the valve and the compressibility of the oil in the accumulator
  (both below 2e-4 relative at the default operating point).

Accumulator, ``"constant"``: C_acc = C_a = V0/(kappa p0) (Eq. 6), oil volume C_a pa.
``"polytropic"``: oil volume V_oil = V0 (1 - (p0_abs / p_eff)^(1/kappa)) +
(V_oil_seat/K) pa, with p_eff = p0_abs + smoothmax(pa - p0, 0) over ``seat_band``
(Pa): below the precharge the diaphragm sits on its seat and only the oil left under
it is compressible (C = V_oil_seat/K); the hyperbolic smooth-max joins the two regimes
over a band of ``seat_band`` so that Newton iterations see a smooth function.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from hydraulics.params import HSDParams
from hydraulics.valve import VALVE_LAWS, ValveLaw, valve_law_from_params
from rbs_hsd.errors import ModelError, ParameterError

DAMPERS = ("passive", "none")
ACCUMULATORS = ("polytropic", "constant")
VOLUMES = ("varying", "constant")

OUTPUT_NAMES = ("pA", "pB", "pL", "qv", "dp_valve", "P_valve")
OUTPUT_UNITS = {
    "pA": "Pa gauge", "pB": "Pa gauge", "pL": "Pa", "qv": "m^3/s", "dp_valve": "Pa",
    "P_valve": "W",
}
STATE_UNITS = {
    "y": "m", "v": "m/s", "pA": "Pa gauge", "pB": "Pa gauge", "qc": "m^3/s",
    "pa": "Pa gauge", "u_eff": "V",
}
# Engineering units the integrator works in (mm, 10 mm/s, MPa, 6 L/min, MPa, V).
_SCALE = {"y": 1e-3, "v": 1e-2, "pA": 1e6, "pB": 1e6, "qc": 1e-4, "pa": 1e6, "u_eff": 1.0}


class AccumulatorInactiveWarning(UserWarning):
    """The accumulator precharge is above the working pressure: the damper does nothing."""


@dataclass(frozen=True)
class ModelOptions:
    """Modelling choices; the defaults are the most physical.

    Attributes
    ----------
    damper : {"passive", "none"}
        With the shock damper (6 states) or chamber A closed (4 states).
    valve : {"orifice", "linear"}
        Regularised orifice law (Eq. 21) or the linear resistance R(u) (Eqs. 24-25).
    accumulator : {"polytropic", "constant"}
        Polytropic gas with precharge and seat, or the constant C_a of Eq. (6).
    volumes : {"varying", "constant"}
        Chamber volumes with the piston position (Eqs. 37-40) or frozen at y_s.
    valve_lag : bool
        Add the first-order spool lag (``valve.tau``) as a state ``u_eff``; ignored when
        tau = 0 or without damper.
    seat_band : float
        Width of the smooth joint at the precharge pressure, Pa (assumption: 0.05 MPa,
        0.5 % of the 10 MPa precharge).
    u_leak : float
        Leakage-equivalent command of the closed valve, V (assumption: 1e-3 V).
    """

    damper: str = "passive"
    valve: str = "orifice"
    accumulator: str = "polytropic"
    volumes: str = "varying"
    valve_lag: bool = False
    seat_band: float = 5e4
    u_leak: float = 1e-3

    def __post_init__(self) -> None:
        for name, allowed in (("damper", DAMPERS), ("valve", VALVE_LAWS),
                              ("accumulator", ACCUMULATORS), ("volumes", VOLUMES)):
            if getattr(self, name) not in allowed:
                raise ParameterError(
                    f"model option {name} = {getattr(self, name)!r} is not one of {allowed}"
                )
        if not (self.seat_band > 0 and np.isfinite(self.seat_band)):
            raise ParameterError(f"model option seat_band = {self.seat_band!r} Pa must be > 0")
        if not (self.u_leak > 0 and np.isfinite(self.u_leak)):
            raise ParameterError(f"model option u_leak = {self.u_leak!r} V must be > 0")


@dataclass(frozen=True, eq=False)
class HSDModel:
    """The built model: CasADi functions of one (params, options) pair.

    Attributes
    ----------
    params : HSDParams
    options : ModelOptions
    nx : int
        Number of states.
    state_names : tuple of str
        ``("y", "v", "pA", "pB", "qc", "pa")`` with the damper, ``("y", "v", "pA", "pB")``
        without, plus ``"u_eff"`` with the valve lag.
    state_scale : ndarray
        Engineering scale of each state in SI (1e-3 m, 1e-2 m/s, 1e6 Pa, 1e-4 m^3/s, ...),
        used by the integrators: they iterate on x / state_scale.
    output_names : tuple of str
        ``("pA", "pB", "pL", "qv", "dp_valve", "P_valve")``.
    f : casadi.Function
        ``(x, u, F_L) -> xdot``; u the valve command (V), F_L = W + F the total load
        along the cylinder axis (N).
    f_dp : casadi.Function
        ``(x, dp_v, F_L) -> xdot``: the valve replaced by an ideal pressure drop dp_v
        (Pa, in the direction of qc), the virtual input of the semi-active LQG. The
        spool state (if any) has zero derivative there.
    outputs : casadi.Function
        ``(x, u, F_L) -> [pA, pB, pL, qv, dp_valve, P_valve]`` (Pa, Pa, Pa, m^3/s, Pa, W);
        pL = pA - (A_B/A_A) pB, P_valve = dp_valve qv >= 0 the power dissipated in the valve.
    jac_x, jac_u, jac_F : casadi.Function
        Jacobians of ``f`` with respect to x, u, F_L (same inputs as ``f``).
    dp_jac_x, jac_dp, dp_jac_F : casadi.Function
        Jacobians of ``f_dp`` with respect to x, dp_v, F_L.
    valve_flow, valve_dp : casadi.Function
        ``(dp, u) -> q`` and ``(q, u) -> dp``: the valve law of ``options.valve`` and
        its inverse (regularised, never NaN; u = 0 leaves only the stated leakage).
    oil_volume_acc : casadi.Function
        ``(pa) -> V_oil`` (m^3), the accumulator oil-side volume law, and
        ``acc_capacitance`` ``(pa) -> dV_oil/dpa`` (m^3/Pa).
    """

    params: HSDParams
    options: ModelOptions
    nx: int
    state_names: tuple
    state_scale: np.ndarray
    output_names: tuple
    f: ca.Function
    f_dp: ca.Function
    outputs: ca.Function
    jac_x: ca.Function
    jac_u: ca.Function
    jac_F: ca.Function
    dp_jac_x: ca.Function
    jac_dp: ca.Function
    dp_jac_F: ca.Function
    valve_flow: ca.Function
    valve_dp: ca.Function
    oil_volume_acc: ca.Function
    acc_capacitance: ca.Function
    valve_law: ValveLaw
    has_lag: bool
    cache: dict = field(default_factory=dict, repr=False)

    def index(self, name: str) -> int:
        """Index of the state ``name`` in x."""
        try:
            return self.state_names.index(name)
        except ValueError:
            raise ModelError(f"model has no state {name!r}; states are {self.state_names}") from None

    def rhs(self, x, u: float, F_L: float) -> np.ndarray:
        """Evaluate the state derivative ``f(x, u, F_L)`` numerically.

        Parameters
        ----------
        x : array_like (nx,)
            State in SI, ordered as :attr:`state_names` (m, m/s, Pa gauge, Pa gauge,
            m^3/s, Pa gauge [, V]).
        u : float
            Valve command, V.
        F_L : float
            Total load along the cylinder axis, N (static W plus shock force).

        Returns
        -------
        ndarray (nx,)
            dx/dt in SI per second (m/s, m/s^2, Pa/s, Pa/s, m^3/s^2, Pa/s [, V/s]).
        """
        return np.asarray(self.f(x, u, F_L), dtype=float).ravel()

    def linearize(self, x0, *, u0: float = 5.0, F0: float | None = None) -> dict[str, np.ndarray]:
        """Jacobians of the right-hand side at (x0, u0, F0), SI.

        Parameters
        ----------
        x0 : array_like (nx,)
            Operating state in SI, ordered as :attr:`state_names`.
        u0 : float
            Valve command at the operating point, V.
        F0 : float, optional
            Total axial load at the operating point, N (default ``params.load.W``).

        Returns
        -------
        dict
            ``A`` (nx, nx), ``B_u`` (nx, 1) for the command (V), ``B_dp`` (nx, 1) for the
            valve pressure drop input (Pa), ``E`` (nx, 1) for the load F_L (N), with the
            valve drop at (x0, u0) used for the dp-model's A.
        """
        F0 = self.params.load.W if F0 is None else float(F0)
        A = np.asarray(self.jac_x(x0, u0, F0), dtype=float)
        Bu = np.asarray(self.jac_u(x0, u0, F0), dtype=float)
        E = np.asarray(self.jac_F(x0, u0, F0), dtype=float)
        dp0 = float(self.outputs(x0, u0, F0)[4]) if self.options.damper == "passive" else 0.0
        Bdp = np.asarray(self.jac_dp(x0, dp0, F0), dtype=float)
        return {"A": A, "B_u": Bu, "B_dp": Bdp, "E": E}


def _smoothmax0(x, w: float):
    """Smooth max(x, 0) with a hyperbolic joint of width w (same unit as x)."""
    return 0.5 * (x + ca.sqrt(x * x + w * w))


def _build(params: HSDParams, options: ModelOptions) -> HSDModel:
    p = params
    act, oil, acc = p.actuator, p.oil, p.accumulator
    K, m, b = oil.K, p.load.m, act.b
    A_A, A_B = p.A_A, p.A_B
    passive = options.damper == "passive"
    has_lag = bool(passive and options.valve_lag and p.valve.tau > 0)
    names = ["y", "v", "pA", "pB"] + (["qc", "pa"] if passive else []) + (["u_eff"] if has_lag else [])
    nx = len(names)

    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u")
    dpv_in = ca.SX.sym("dp_v")
    F_L = ca.SX.sym("F_L")
    y, v, pA, pB = x[0], x[1], x[2], x[3]

    if options.volumes == "varying":
        V_A = act.V_A0 + A_A * (act.y_s - y)
        V_B = act.V_B0 + A_B * (act.h - act.y_s + y)
    else:
        V_A = float(p.V_A(0.0))
        V_B = float(p.V_B(0.0))

    law = valve_law_from_params(p, options.valve, u_leak=options.u_leak)

    # Accumulator oil-side volume law (m^3) of the gas pressure (Pa gauge).
    pa_sym = ca.SX.sym("pa")
    if options.accumulator == "constant":
        V_oil_expr = p.C_a * pa_sym
    else:
        p0_abs = acc.p0 + oil.p_atm
        p_eff = p0_abs + _smoothmax0(pa_sym - acc.p0, options.seat_band)
        # (p0/p_eff)^(1/kappa) as exp(log(.)/kappa): its derivative reuses the same
        # exp node, so volume and capacitance cost one exp and one log, not two pows
        gas_ratio = ca.exp(ca.log(p0_abs / p_eff) / acc.kappa)
        V_oil_expr = acc.V0 * (1.0 - gas_ratio) + acc.V_oil_seat / K * pa_sym
    C_acc_expr = ca.jacobian(V_oil_expr, pa_sym)
    oil_volume_acc = ca.Function("oil_volume_acc", [pa_sym], [V_oil_expr], ["pa"], ["V_oil"])
    acc_capacitance = ca.Function("acc_capacitance", [pa_sym], [C_acc_expr], ["pa"], ["C_acc"])
    # both laws from one evaluation (shared subexpressions) for the right-hand side
    acc_law = ca.Function("acc_law", [pa_sym], [V_oil_expr, C_acc_expr])

    def rhs(dp_valve_of_q, lag_rate):
        vdot = (F_L - b * v - A_A * pA + A_B * pB) / m
        if passive:
            qc, pa = x[4], x[5]
            dp_v = dp_valve_of_q(qc)
            Vo, C_acc = acc_law(pa)
            if options.volumes == "varying":
                pAdot = K * (A_A * v - qc) / V_A
                pBdot = -K * A_B * v / V_B
                padot = ca.exp((pA - pa) / K) * qc / (C_acc + Vo / K)
            else:
                pAdot = K * (A_A * v - qc) / V_A
                pBdot = -K * A_B * v / V_B
                padot = qc / C_acc
            qcdot = (pA - pa - p.R_h * qc - dp_v) / p.L_h
            parts = [v, vdot, pAdot, pBdot, qcdot, padot]
        else:
            parts = [v, vdot, K * A_A * v / V_A, -K * A_B * v / V_B]
        if has_lag:
            parts.append(lag_rate)
        return ca.vertcat(*parts)

    u_valve = x[nx - 1] if has_lag else u
    lag_rate = (u - x[nx - 1]) / p.valve.tau if has_lag else None
    xdot = rhs(lambda q: law.dp(q, u_valve), lag_rate)
    xdot_dp = rhs(lambda q: dpv_in, 0.0 if has_lag else None)

    f = ca.Function("f", [x, u, F_L], [xdot], ["x", "u", "F_L"], ["xdot"])
    f_dp = ca.Function("f_dp", [x, dpv_in, F_L], [xdot_dp], ["x", "dp_v", "F_L"], ["xdot"])

    if passive:
        qv = x[4]
        dpv = law.dp(qv, u_valve)
    else:
        qv = ca.SX(0.0)
        dpv = ca.SX(0.0)
    pL = pA - (A_B / A_A) * pB
    outs = ca.vertcat(pA, pB, pL, qv, dpv, dpv * qv)
    outputs = ca.Function("outputs", [x, u, F_L], [outs], ["x", "u", "F_L"], ["y"])

    def jac(expr, wrt, name, ins, in_names):
        return ca.Function(name, ins, [ca.jacobian(expr, wrt)], in_names, [name])

    q_s, dp_s, u_s = ca.SX.sym("q"), ca.SX.sym("dp"), ca.SX.sym("u")
    scale = np.array([_SCALE[n] for n in names])
    return HSDModel(
        params=p, options=options, nx=nx, state_names=tuple(names), state_scale=scale,
        output_names=OUTPUT_NAMES, f=f, f_dp=f_dp, outputs=outputs,
        jac_x=jac(xdot, x, "jac_x", [x, u, F_L], ["x", "u", "F_L"]),
        jac_u=jac(xdot, u, "jac_u", [x, u, F_L], ["x", "u", "F_L"]),
        jac_F=jac(xdot, F_L, "jac_F", [x, u, F_L], ["x", "u", "F_L"]),
        dp_jac_x=jac(xdot_dp, x, "dp_jac_x", [x, dpv_in, F_L], ["x", "dp_v", "F_L"]),
        jac_dp=jac(xdot_dp, dpv_in, "jac_dp", [x, dpv_in, F_L], ["x", "dp_v", "F_L"]),
        dp_jac_F=jac(xdot_dp, F_L, "dp_jac_F", [x, dpv_in, F_L], ["x", "dp_v", "F_L"]),
        valve_flow=ca.Function("valve_flow", [dp_s, u_s], [law.flow(dp_s, u_s)], ["dp", "u"], ["q"]),
        valve_dp=ca.Function("valve_dp", [q_s, u_s], [law.dp(q_s, u_s)], ["q", "u"], ["dp"]),
        oil_volume_acc=oil_volume_acc, acc_capacitance=acc_capacitance,
        valve_law=law, has_lag=has_lag,
    )


_CACHE: dict[Any, HSDModel] = {}


def build_model(params: HSDParams | None = None, options: ModelOptions | None = None) -> HSDModel:
    """Build (or fetch from the cache) the CasADi model of ``params`` and ``options``.

    Parameters
    ----------
    params : HSDParams, optional
        Default: ``HSDParams()``.
    options : ModelOptions, optional
        Default: ``ModelOptions()`` (passive damper, orifice valve, polytropic gas,
        varying volumes, no valve lag).

    Returns
    -------
    HSDModel
    """
    params = HSDParams() if params is None else params
    options = ModelOptions() if options is None else options
    if not isinstance(params, HSDParams):
        raise ParameterError(f"params must be an HSDParams, got {type(params).__name__}")
    if not isinstance(options, ModelOptions):
        raise ParameterError(f"options must be a ModelOptions, got {type(options).__name__}")
    try:
        key = (params, options)
        hash(key)
    except TypeError:
        return _build(params, options)
    model = _CACHE.get(key)
    if model is None:
        model = _CACHE[key] = _build(params, options)
    return model


def precharge_check(model: HSDModel, *, p_work: float) -> str | None:
    """Warn (AccumulatorInactiveWarning) when the precharge is above ``p_work``.

    Only meaningful for the passive damper with the polytropic accumulator (the
    constant-C_a model has no precharge): for other options nothing is checked.

    Parameters
    ----------
    model : HSDModel
        Built model; its ``params.accumulator.p0`` (Pa gauge) is the precharge.
    p_work : float
        Working (lowest operating) pressure at the damper, Pa gauge.

    Returns
    -------
    str or None
        The warning message when p0 > p_work, else None.

    Warns
    -----
    AccumulatorInactiveWarning
        When p0 > p_work (the accumulator takes no oil, the damper does nothing).
    """
    o = model.options
    if o.damper != "passive" or o.accumulator != "polytropic":
        return None
    msg = model.params.precharge_warning(p_work)
    if msg:
        warnings.warn(msg, AccumulatorInactiveWarning, stacklevel=3)
    return msg


def equilibrium(model: HSDModel, *, W: float | None = None, u: float = 5.0) -> np.ndarray:
    """Rest state for the static load ``W`` at the stroke position y_s.

    Parameters
    ----------
    model : HSDModel
    W : float, optional
        Static load along the cylinder axis, N (default ``params.load.W``).
    u : float
        Valve command, V (only sets the spool state ``u_eff`` when there is one).

    Returns
    -------
    ndarray (nx,)
        y = 0, v = 0, pB = p_B0, pA = (W + A_B p_B0)/A_A, qc = 0, pa = pA [, u_eff = u].

    Raises
    ------
    ModelError
        If f(x0, u, W) is not zero (to 1e-9 of the state scales per second).
    """
    p = model.params
    W = p.load.W if W is None else float(W)
    if not np.isfinite(W):
        raise ParameterError(f"static load W = {W!r} N must be finite")
    p.check_u(u)
    pA = (W + p.A_B * p.p_B0) / p.A_A
    x0 = [0.0, 0.0, pA, p.p_B0]
    if model.options.damper == "passive":
        x0 += [0.0, pA]
    if model.has_lag:
        x0.append(float(u))
    x0 = np.array(x0)
    res = model.rhs(x0, u, W) / model.state_scale
    if not np.all(np.abs(res) < 1e-9):
        raise ModelError(f"equilibrium check failed: f(x0) / scale = {res} (W = {W} N)")
    return x0


__all__ = [
    "ModelOptions", "HSDModel", "build_model", "equilibrium", "precharge_check",
    "AccumulatorInactiveWarning", "OUTPUT_NAMES", "OUTPUT_UNITS", "STATE_UNITS",
    "DAMPERS", "ACCUMULATORS", "VOLUMES",
]
