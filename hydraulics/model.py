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

Equations (docs/model.md §4 signs; V_A = V_A0 + A_A (y_s - y), V_B = V_B0 + A_B (h - y_s + y))::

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
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from hydraulics.leg import LEG_OUTPUT_UNITS, LEG_OUTPUTS, LegSubsystem
from hydraulics.mechanics import MovingMass
from hydraulics.params import HSDParams
from hydraulics.plant import STATE_UNITS, Plant, assemble_plant, plant_expressions
from hydraulics.valve import VALVE_LAWS, ValveLaw
from rbs_base.errors import ModelError, ParameterError

DAMPERS = ("passive", "none")
ACCUMULATORS = ("polytropic", "constant")
VOLUMES = ("varying", "constant")

OUTPUT_NAMES = LEG_OUTPUTS
OUTPUT_UNITS = LEG_OUTPUT_UNITS


class AccumulatorInactiveWarning(UserWarning):
    """The accumulator precharge is above the working pressure: the damper does nothing."""


#: Circuits of the rod side (chamber B).
ROD_SIDES = ("locked", "tank", "preload")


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
    rod_side : {"locked", "tank", "preload"}
        Chamber B closed (Eq. 47 as printed, static p_B = p_B0), open to the tank
        through the directional valve's centre land (:class:`hydraulics.leg.RodTank`;
        static p_B = the tank pressure, 0 gauge), or held at p_B0 by a pressure-reducing
        and relieving valve on the B line (:meth:`hydraulics.leg.RodTank.preload`: it
        feeds or relieves chamber B towards p_B0 while the leg is locked). With the
        directional valve, the valve's centre: closed, or B -> T open; ``"preload"``
        there is a closed centre with the B-line valve switched in and out by the leg's
        third input ``pre`` (0..1: in while the machine stands locked, out while the
        directional valve moves the leg).
    directional : bool
        The leg with its directional valve, load-holding check valve and end stops,
        fed by a supply (``hydraulics.circuit``; docs/circuit.md); its inputs are
        ``u`` (damping valve) and ``udir`` (directional command, V).
    rod_lock : bool
        With the directional valve: a pilot-operated check valve on the B port too (a
        hydraulic lock on both ports, as on outrigger cylinders), closed by the leg's
        input ``hold`` (0..1) while the machine stands locked: the rod side is then
        sealed, without the B lands' leakage (docs/circuit.md).
    """

    damper: str = "passive"
    valve: str = "orifice"
    accumulator: str = "polytropic"
    volumes: str = "varying"
    valve_lag: bool = False
    seat_band: float = 5e4
    u_leak: float = 1e-3
    rod_side: str = "locked"
    directional: bool = False
    rod_lock: bool = False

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
        if self.rod_side not in ROD_SIDES:
            raise ParameterError(f"model option rod_side = {self.rod_side!r} is not one of "
                                 f"{ROD_SIDES}")


@dataclass(frozen=True, eq=False, kw_only=True)
class HSDModel(Plant):
    """The one-leg plant: a :class:`~hydraulics.mechanics.MovingMass` on one leg.

    Built by :func:`build_model` from :class:`~hydraulics.leg.LegSubsystem` and
    :class:`~hydraulics.mechanics.MovingMass` through :func:`hydraulics.plant.assemble_plant`:
    the attributes of :class:`~hydraulics.plant.Plant` plus the one-leg functions below.

    Attributes
    ----------
    params : HSDParams
    options : ModelOptions
    state_names : tuple of str
        ``("y", "v", "pA", "pB", "qc", "pa")`` with the damper, ``("y", "v", "pA", "pB")``
        without, plus ``"u_eff"`` with the valve lag.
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
    dp_jac_x, jac_dp, dp_jac_F : casadi.Function
        Jacobians of ``f_dp`` with respect to x, dp_v, F_L.
    valve_flow, valve_dp : casadi.Function
        ``(dp, u) -> q`` and ``(q, u) -> dp``: the valve law of ``options.valve`` and
        its inverse (regularised, never NaN; u = 0 leaves only the stated leakage).
    oil_volume_acc : casadi.Function
        ``(pa) -> V_oil`` (m^3), the accumulator oil-side volume law, and
        ``acc_capacitance`` ``(pa) -> dV_oil/dpa`` (m^3/Pa).
    valve_law : ValveLaw
        The valve law (one implementation, CasADi and NumPy).
    has_lag : bool
        The spool lag state ``u_eff`` is present.
    """

    params: HSDParams
    options: ModelOptions
    f_dp: ca.Function
    dp_jac_x: ca.Function
    jac_dp: ca.Function
    dp_jac_F: ca.Function
    valve_flow: ca.Function
    valve_dp: ca.Function
    oil_volume_acc: ca.Function
    acc_capacitance: ca.Function
    valve_law: ValveLaw
    has_lag: bool

    @property
    def leg(self) -> LegSubsystem:
        """The plant's leg subsystem."""
        return self.legs[0]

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
        out = super().linearize(x0, u0=u0, F0=F0)
        dp0 = float(self.outputs(x0, u0, F0)[4]) if self.options.damper == "passive" else 0.0
        out["B_dp"] = np.asarray(self.jac_dp(x0, dp0, F0), dtype=float)
        return out


def _build(params: HSDParams, options: ModelOptions) -> HSDModel:
    leg = LegSubsystem(params, options)
    mass = MovingMass(m=params.load.m)
    base = assemble_plant(mass, [leg])
    x = ca.SX.sym("x", base.nx)
    dpv = ca.SX.sym("dp_v")
    F_L = ca.SX.sym("F_L")
    xdot_dp = plant_expressions(mass, [leg], x, dpv, F_L, drop_source=0.0)[0]
    dp_ins, dp_names = [x, dpv, F_L], ["x", "dp_v", "F_L"]

    def jac(expr, wrt, name):
        return ca.Function(name, dp_ins, [ca.jacobian(expr, wrt)], dp_names, [name])

    law = leg.valve_law
    q_s, dp_s, u_s = ca.SX.sym("q"), ca.SX.sym("dp"), ca.SX.sym("u")
    fields = {k: getattr(base, k) for k in base.__dataclass_fields__}
    return HSDModel(
        **fields, params=params, options=options,
        f_dp=ca.Function("f_dp", dp_ins, [xdot_dp], dp_names, ["xdot"]),
        dp_jac_x=jac(xdot_dp, x, "dp_jac_x"), jac_dp=jac(xdot_dp, dpv, "jac_dp"),
        dp_jac_F=jac(xdot_dp, F_L, "dp_jac_F"),
        valve_flow=ca.Function("valve_flow", [dp_s, u_s], [law.flow(dp_s, u_s)], ["dp", "u"], ["q"]),
        valve_dp=ca.Function("valve_dp", [q_s, u_s], [law.dp(q_s, u_s)], ["q", "u"], ["dp"]),
        oil_volume_acc=leg.oil_volume_acc, acc_capacitance=leg.acc_capacitance,
        valve_law=law, has_lag=leg.has_lag,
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
        y = 0, v = 0, pB = p_B0 (or the tank pressure with the rod side to tank),
        pA = (W + A_B pB)/A_A, qc = 0, pa = pA [, u_eff = u] (:meth:`Plant.rest_state`).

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
    x0 = model.rest_state(W=W, u=u)
    res = model.rhs(x0, u, W) / model.state_scale
    if not np.all(np.abs(res) < 1e-9):
        raise ModelError(f"equilibrium check failed: f(x0) / scale = {res} (W = {W} N)")
    return x0


__all__ = [
    "ACCUMULATORS",
    "DAMPERS",
    "OUTPUT_NAMES",
    "OUTPUT_UNITS",
    "STATE_UNITS",
    "VOLUMES",
    "AccumulatorInactiveWarning",
    "HSDModel",
    "ModelOptions",
    "build_model",
    "equilibrium",
    "precharge_check",
]
