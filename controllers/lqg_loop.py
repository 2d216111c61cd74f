"""The sampled LQG controller on the nonlinear CasADi plant: :class:`LQGController`
and :func:`simulate_lqg`.

The LQG is a :class:`controllers.base.CasadiController`, run by the closed-loop driver
:func:`controllers.loop.run_closed_loop` inside one compiled CasADi horizon. What runs
each sample k (t_k = t_0 + k T_p):

1. measure ``y_m = H x(t_k) + n_k`` (position and pressure transducers; the noise
   ``n_k`` is drawn beforehand with ``numpy.random.default_rng(seed)`` at the design's
   :class:`hydraulics.sensors.SensorNoise` standard deviations and fed as an input sequence);
2. estimate: filter form x(k|k) = x(k|k-1) + K_F (y_m - H x(k|k-1)) (the design's
   default; the predictor form uses x(k|k-1));
3. LQR on the virtual input: w = -K x_hat + K_m y_m (MPa of valve drop above the
   nominal valve);
4. request dp = R_nom q_hat + w and realise it with the clipped-optimal mapping of
   :class:`lqg.semiactive.ClippedOptimal` (a CasADi transcription of
   :meth:`~lqg.semiactive.ClippedOptimal.command`, checked against it in the tests):
   u in [0, u_max] V, wrong-sign requests get the fall-back command, flows inside the
   dead band the nominal command;
5. hold u over [t_k, t_k+1] (ZOH) and step the **nonlinear** plant with the valve spool
   lag (``ModelOptions(valve_lag=True)``, tau from the parameters) and the shock force
   linear between samples, as :func:`hydraulics.simulate.simulate` does, with the
   L-stable SDIRK3 of :mod:`hydraulics.integrator`, with the driver's in-loop retry of
   a non-converged sample (:func:`controllers.loop.retry_step`); with an ideal valve (tau = 0: no spool state, the command steps at
   t_k) the valve drop logged at t_k is that of the command held up to t_k (the left
   limit; the step's own drop lasts microseconds);
6. time update of the estimate with the drop the valve is expected to realise: the
   controller propagates its own copy of the spool lag (the first-order lag is exact
   for a held command) and evaluates the valve law at the estimated flow and the
   sample-mean spool position, w_real = (dp_valve(q_hat, u_mean) - R_nom q_hat) / 1 MPa,
   so the filter is not told that a clipped request was realised. The resistance the
   estimator believes is capped at :data:`ESTIMATOR_R_MAX` x R_nom: the excess drop
   enters the time update explicitly, and for a valve much stiffer than the nominal
   (R > R_h + 2 R_nom, e.g. the closed valve) that explicit feedback on the
   quasi-static line flow makes the estimator diverge (found on the nonlinear loop:
   estimates of 1e300 after 0.3 s with u_min = 0).

``actuator="ideal"`` replaces steps 4-5's valve by the design's own actuator (the
nominal linear valve R_nom q_c plus an ideal pressure-drop source w, no lag, no
clipping) on the otherwise nonlinear plant; it exists to check the loop against the
linear design (for a small shock the two must agree) and is not a device.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import pandas as pd

from controllers.base import CasadiController, ControllerStep
from controllers.loop import run_closed_loop
from hydraulics.model import build_model, equilibrium, precharge_check
from hydraulics.plant import assemble_plant
from hydraulics.simulate import SimResult, profile_arrays
from hydraulics.valve import ValveLaw
from rbs_base.errors import DesignError, ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from lqg.cost import RunMetrics

#: Largest valve resistance the estimator's time update believes, in units of R_nom.
ESTIMATOR_R_MAX = 1.5
#: Extra columns of :meth:`LQGRun.to_dataframe` and their units.
EXTRA_UNITS = {"u": "V", "yhat": "m", "pAhat": "Pa gauge"}


@dataclass(frozen=True)
class LQGRun:
    """One closed-loop run on the nonlinear plant (SI unless a name says otherwise).

    Attributes
    ----------
    sim : hydraulics.simulate.SimResult
        The plant run (states incl. the spool position ``u_eff`` in V, outputs, the
        valve command in ``sim.u``, metrics from the same functions as passive runs).
    x_hat : ndarray, shape (N, nx_design)
        Estimate the law used at each sample, mapped to the physical states of the
        design model (SI; ``design.lin.state_names``; the eliminated pB, pa follow from
        the invariants).
    estimation_error : ndarray, shape (N, nz)
        x_hat - x in design coordinates (mm, mm/s, MPa, L/min).
    u : ndarray, shape (N,)
        Valve command, V (NaN with ``actuator="ideal"``).
    dp_request : ndarray, shape (N,)
        Requested valve drop R_nom q_hat + w, Pa.
    w : ndarray, shape (N,)
        LQR output (virtual input), MPa.
    w_realised : ndarray, shape (N,)
        Virtual input the estimator was told was realised, MPa.
    J : float
        LQR cost of the run, :func:`lqg.cost.lqr_cost`.
    metrics : lqg.cost.RunMetrics
        delta_p, peak_pA, peak_dy_m, settling_s, rms_y, min_pB, energy_J, J.
    seed : int
        Seed of the measurement noise.
    settings : dict
        Loop settings (T_p, actuator, substeps, newton, compiled, noise).
    """

    sim: SimResult
    x_hat: np.ndarray
    estimation_error: np.ndarray
    u: np.ndarray
    dp_request: np.ndarray
    w: np.ndarray
    w_realised: np.ndarray
    J: float
    metrics: RunMetrics
    seed: int
    settings: dict

    def to_dataframe(self) -> pd.DataFrame:
        """Simulate columns t,y,v,pA,pB,qc,pacc,pL,F plus u (V), yhat (m), pAhat (Pa)."""
        df = self.sim.to_dataframe()
        names = tuple(self.sim.extra.get("design_state_names", ()))
        df["u"] = self.u
        df["yhat"] = self.x_hat[:, names.index("y")]
        df["pAhat"] = self.x_hat[:, names.index("pA")]
        return df


# -- the clipped-optimal mapping in CasADi ----------------------------------------------

#: Numeric fields of the mapping that the loop function takes as parameters.
_SA_FIELDS = ("Kv", "dp_n", "dp_laminar", "u_leak", "u_min", "u_max", "u_nom", "u_fb",
              "q_deadband", "lag_a", "lag_m", "rest_flow", "rest_release", "rate_limit")


def mapping_numbers(sa) -> dict:
    """The numbers of a :class:`lqg.semiactive.ClippedOptimal` the CasADi mapping uses.

    ``Kv`` is the valve gain K_q K_z; ``u_fb`` is the wrong-sign command (u_max for ``fallback="open"``, else u_nom);
    ``lag_a = exp(-T_p / tau)`` and ``lag_m = tau / T_p (1 - lag_a)`` are the spool
    lag's one-sample decay and its sample-mean weight (0 and 0 for an ideal valve).
    """
    a = math.exp(-sa.Tp / sa.tau) if sa.tau > 0 else 0.0
    return dict(Kv=sa.K, dp_n=sa.dp_n, dp_laminar=sa.dp_laminar, u_leak=sa.u_leak,
                u_min=sa.u_min, u_max=sa.u_max, u_nom=sa.u_nom,
                u_fb=sa.u_max if sa.fallback == "open" else sa.u_nom,
                q_deadband=sa.q_deadband, lag_a=a,
                lag_m=sa.tau / sa.Tp * (1.0 - a) if sa.tau > 0 else 0.0,
                rest_flow=sa.rest_flow, rest_release=sa.rest_release, rate_limit=sa.rate_limit)


def casadi_command(v, dp_request, q_c, u_eff, *, law: str, compensate: bool):
    """CasADi transcription of :meth:`lqg.semiactive.ClippedOptimal.command` (``.u``).

    Parameters
    ----------
    v : dict
        :func:`mapping_numbers` (floats or CasADi symbols).
    dp_request, q_c, u_eff : casadi.SX
        Requested drop (Pa), estimated flow (m^3/s), expected spool position (V).
    law : {"orifice", "linear"}
    compensate : bool
        Pre-distort for the spool lag (``compensate_lag`` with tau > 0).

    Returns
    -------
    casadi.SX
        Command, V, in [0, u_max].
    """
    q = ca.fabs(q_c)
    u_raw = _valve_law(v, law).command_for(dp_request, q_c)
    u = ca.fmin(ca.fmax(u_raw, v["u_min"]), v["u_max"])
    u = ca.if_else(dp_request * q_c <= 0, v["u_fb"], u)
    u = ca.if_else(q < v["q_deadband"], v["u_nom"], u)
    if compensate:
        u = (u - v["lag_a"] * u_eff) / (1.0 - v["lag_a"])
    return ca.fmin(ca.fmax(u, 0.0), v["u_max"])


def casadi_valve_dp(v, q, u, *, law: str):
    """Valve drop of the mapping's valve law, CasADi (as ClippedOptimal.dp_of).

    Parameters
    ----------
    v : dict
        :func:`mapping_numbers` (uses ``Kv``, ``u_leak``, ``dp_n``, ``dp_laminar``).
    q : casadi.SX or float
        Flow, m^3/s.
    u : casadi.SX or float
        Spool position, V.
    law : {"orifice", "linear"}
        Valve law; anything but "linear" is the orifice law.

    Returns
    -------
    casadi.SX
        Pressure drop, Pa, with the sign of ``q``.
    """
    return _valve_law(v, law).dp(q, u)


def _valve_law(v, law: str) -> ValveLaw:
    """The :class:`hydraulics.valve.ValveLaw` with the mapping's (symbolic) numbers."""
    return ValveLaw(law="linear" if law == "linear" else "orifice", K=v["Kv"], dp_n=v["dp_n"],
                    dp_laminar=v["dp_laminar"], u_leak=v["u_leak"])


# -- plants ---------------------------------------------------------------------------

def plant_model(design, actuator: str = "valve"):
    """The nonlinear plant of the loop.

    ``"valve"``: the design's model with the spool lag state (``valve_lag=True``);
    ``"ideal"``: the design's load and leg with the valve replaced by R_nom q_c + w
    (input w in Pa; :func:`hydraulics.plant.assemble_plant` with ``drop_source``).

    Parameters
    ----------
    design : lqg.design.LQGDesign
        Supplies the model (parameters, options) and R_nom (Pa s/m^3).
    actuator : {"valve", "ideal"}
        Which plant.

    Returns
    -------
    hydraulics.model.HSDModel or hydraulics.plant.Plant
        The valve plant (states SI plus ``u_eff`` in V, input u in V), or the ideal
        plant (the design model's states, input w in Pa), cached in
        ``design.model.cache`` per R_nom.

    Raises
    ------
    ParameterError
        Unknown ``actuator``.
    """
    base = design.model
    if actuator == "valve":
        return build_model(base.params, replace(base.options, valve_lag=True))
    if actuator != "ideal":
        raise ParameterError(f"actuator = {actuator!r} must be 'valve' or 'ideal'")
    key = ("ideal_plant", float(design.R_nom))
    if key not in base.cache:
        base.cache[key] = assemble_plant(base.load, base.legs, drop_source=float(design.R_nom))
    return base.cache[key]


# -- the controller, with the design's numbers as a parameter vector ----------------------

def _layout(design, n_preview: int = 0) -> list[tuple[str, tuple[int, int]]]:
    nz = design.n_est
    extra = [("G", (nz, 1)), ("Kd", (1, n_preview)), ("dref", (2, 1))] if n_preview else []
    return [("A", (nz, nz)), ("B", (nz, 1)), ("H", (2, nz)), ("K", (1, nz)),
            ("Km", (1, 2)), ("gain", (nz, 2)), ("Tq", (1, nz)), ("ref", (5, 1)),
            *[(f, (1, 1)) for f in _SA_FIELDS], *extra]


def check_preview(design, n_preview) -> int:
    """The preview length (samples, >= 0), checked against the design: DesignError."""
    if isinstance(n_preview, bool) or not isinstance(n_preview, (int, np.integer)) or \
            n_preview < 0:
        raise DesignError(f"preview = {n_preview!r} samples must be an integer >= 0")
    if n_preview and design.disturbance is not None:
        raise DesignError("LQ preview needs the plain design (no disturbance observer)")
    return int(n_preview)


def controller_parameters(design, n_preview: int = 0) -> np.ndarray:
    """The design's numbers in the order the loop function expects, shape (n_p,).

    A, B, H, K, K_m, the estimator gain of the form used, the q_c row of T, the
    reference (y0 in mm, pA0 in MPa, qc0 in m^3/s, R_nom in Pa s/m^3, s_u in Pa per
    MPa), then :func:`mapping_numbers`; with a preview of ``n_preview`` samples also G,
    the preview gains (:func:`lqg.preview.preview_gains`) and (static load N, kN in N);
    matrices column-major.
    """
    n_preview = check_preview(design, n_preview)
    d = design
    iy, ip, iq = (d.model.index(n) for n in ("y", "pA", "qc"))
    ou = d.red.output_units
    ref = np.array([d.x0[iy] / ou[0], d.x0[ip] / ou[1], d.x0[iq], d.R_nom,
                    d.red.input_unit])
    em = d.estimator_matrices()
    Tq = np.zeros((1, d.n_est))
    Tq[0, :d.A.shape[0]] = d.T[iq, :]
    vals = {"A": em["A"], "B": em["B"], "H": em["H"], "K": em["K"], "Km": d.K_m,
            "gain": em["gain"], "Tq": Tq, "ref": ref,
            **mapping_numbers(d.semiactive)}
    if n_preview:
        from lqg.preview import preview_gains

        vals["G"] = d.G
        vals["Kd"] = preview_gains(A=d.A, B=d.B, G=d.G, P=d.lqr.P, R=d.R, n=n_preview).Kd
        vals["dref"] = np.array([d.op.W, d.red.disturbance_unit])
    # column-major, as CasADi reshapes
    return np.concatenate([np.asarray(vals[k], dtype=float).reshape(shape).ravel(order="F")
                           for k, shape in _layout(d, n_preview)])


def _unpack(P, layout):
    out, k = {}, 0
    for name, (r, c) in layout:
        out[name] = ca.reshape(P[k:k + r * c], r, c)
        k += r * c
    return out


def controller_function(design, *, actuator: str = "valve", n_preview: int = 0) -> ca.Function:
    """One sample of estimator + law + mapping, CasADi, in the driver's signature.

    ``(y, n, z, pv, P) -> (act, z_next, log)``: the measured states y = (y in m, p_A in
    Pa gauge), the sensor noise n (mm, MPa: :func:`measurement_noise`), the controller
    state z = (prior estimate xp in design
    units, the controller's spool estimate ue in V, the rest-band flag, the last command
    in V), the (unused) preview pv, the
    design's numbers P (:func:`controller_parameters`); ``act`` is what the plant
    receives (the command in V, or w in Pa for the ideal actuator) and
    ``log = [xhat (design units); u (V); dp_req (Pa); w; w_real (MPa)]``. Only the
    structure (sizes, estimator form, valve law, lag compensation) is built in, so one
    compiled function serves every design of a plant.

    Parameters
    ----------
    design : lqg.design.LQGDesign
        Supplies the structure and the output units (1 mm, 1 MPa).
    actuator : {"valve", "ideal"}
        The clipped-optimal valve mapping, or the ideal actuator (``u`` is NaN,
        ``w_real`` = w, ``ue`` passes through).
    n_preview : int
        Samples of load preview (0: the plain LQG).

    Returns
    -------
    casadi.Function
        ``"lqg_controller"``.

    Raises
    ------
    ParameterError
        Unknown ``actuator``.
    """
    if actuator not in ("valve", "ideal"):
        raise ParameterError(f"actuator = {actuator!r} must be 'valve' or 'ideal'")
    d = design
    nz = d.n_est
    npv = check_preview(d, n_preview)
    layout = _layout(d, npv)
    n_p = sum(r * c for _, (r, c) in layout)
    ym_si = ca.SX.sym("y", 2)
    n = ca.SX.sym("n", 2)
    z = ca.SX.sym("z", nz + 3)
    pv = ca.SX.sym("pv", max(1, npv))
    P = ca.SX.sym("P", n_p)
    xp, ue, rest, u_prev = z[:nz], z[nz], z[nz + 1], z[nz + 2]
    v = _unpack(P, layout)
    ou = d.red.output_units
    y0, pA0, q0, R_nom, s_u = (v["ref"][i] for i in range(5))
    ym = ca.vertcat(ym_si[0] / ou[0] - y0, ym_si[1] / ou[1] - pA0) + n
    innov = ym - v["H"] @ xp
    xhat = xp + v["gain"] @ innov if d.form == "filter" else xp
    w = -v["K"] @ xhat + v["Km"] @ ym  # MPa (design input unit)
    if npv:
        dv = (pv - v["dref"][0]) / v["dref"][1]  # planned load above the static, kN
        w = w - v["Kd"] @ dv
    q_hat = q0 + v["Tq"] @ xhat
    dp_req = R_nom * q_hat + s_u * w
    sa = d.semiactive
    if actuator == "ideal":
        u, act, ue_next, w_real = ca.SX(np.nan), s_u * w, ue, w
        rest_next, u_next = rest, u_prev
    else:
        u = casadi_command(v, dp_req, q_hat, ue, law=sa.law,
                           compensate=bool(sa.compensate_lag and sa.tau > 0))
        # rest band with hysteresis, then the rate limit (both off when their number is 0)
        q_abs = ca.fabs(q_hat)
        band = v["rest_flow"]
        rest_next = ca.if_else(q_abs < band, 1.0,
                               ca.if_else(q_abs > v["rest_release"] * band, 0.0, rest))
        u = ca.if_else(ca.logic_and(band > 0, rest_next > 0.5), v["u_nom"], u)
        rl = v["rate_limit"]
        u = ca.if_else(rl > 0, u_prev + ca.fmin(ca.fmax(u - u_prev, -rl), rl), u)
        u_next = u
        if sa.tau > 0:
            u_mean = u + (ue - u) * v["lag_m"]
            ue_next = u + (ue - u) * v["lag_a"]
        else:
            u_mean = ue_next = u
        # The time update treats the valve's excess resistance explicitly, at the
        # sample rate, on the quasi-static line flow: q(k+1) ~ -dR q(k) / (R_h + R_nom),
        # unstable for dR > R_h + R_nom. The estimator's valve model saturates at
        # ESTIMATOR_R_MAX x R_nom (a nearly closed valve is believed to be that).
        dp_v = casadi_valve_dp(v, q_hat, u_mean, law=sa.law)
        R_cap = ESTIMATOR_R_MAX * R_nom
        dp_v = ca.fmin(ca.fmax(dp_v, -R_cap * ca.fabs(q_hat)), R_cap * ca.fabs(q_hat))
        w_real = (dp_v - R_nom * q_hat) / s_u
        act = u
    if d.form == "filter":
        xp_next = v["A"] @ xhat + v["B"] @ w_real
    else:
        xp_next = v["A"] @ xp + v["B"] @ w_real + v["gain"] @ innov
    if npv:  # the planned load is a known input of the time update
        xp_next = xp_next + v["G"] @ dv[0]
    return ca.Function("lqg_controller", [ym_si, n, z, pv, P],
                       [act, ca.vertcat(xp_next, ue_next, rest_next, u_next),
                        ca.vertcat(xhat, u, dp_req, w, w_real)],
                       ["y", "n", "z", "pv", "P"], ["u", "z_next", "log"])


class LQGController(CasadiController):
    """The sampled LQG with its semi-active mapping, as a driver controller.

    Measures y and p_A (the position and pressure transducers, noise from the design's
    :class:`hydraulics.sensors.SensorNoise`); with ``preview`` > 0 samples it is the LQ preview
    controller ``preview`` (:mod:`lqg.preview`: the planned load's optimal
    feed-forward, and the plan as a known input of the filter). On the ``"valve"``
    actuator it needs the plant with the spool lag (``plant_options = {"valve_lag": True}``).

    Parameters
    ----------
    design : lqg.design.LQGDesign
    actuator : {"valve", "ideal"}
        See :func:`plant_model`.
    preview : int
        Samples of the planned load the law uses (0: the plain LQG).
    """

    name = "lqg"
    measurements = ("y", "pA")
    preview = 0

    def __init__(self, design, *, actuator: str = "valve", preview: int = 0) -> None:
        check_design(design)
        if actuator not in ("valve", "ideal"):
            raise ParameterError(f"actuator = {actuator!r} must be 'valve' or 'ideal'")
        self.preview = check_preview(design, preview)
        self.name = "preview" if self.preview else "lqg"
        self.design = design
        self.actuator = actuator
        self.Tp = float(design.Tp)
        self.plant_options = {"valve_lag": True}

    def noise(self, n: int, seed: int) -> np.ndarray:
        """:func:`measurement_noise`, in the design's units (mm, MPa)."""
        return measurement_noise(self.design, n=n, seed=seed)

    def sensor(self, y, n) -> np.ndarray:
        """Measurements in SI: y + n with the noise converted from mm, MPa."""
        return np.asarray(y, dtype=float) + np.asarray(n, dtype=float) * \
            self.design.red.output_units

    def structure_key(self):
        d, sa = self.design, self.design.semiactive
        return ("lqg", id(d.model), d.Tp, d.n_est, d.form, self.actuator, sa.law,
                bool(sa.compensate_lag and sa.tau > 0), sa.tau > 0, self.preview)

    def casadi_step(self, plant, x0) -> ControllerStep:
        d = self.design
        nd = d.model.nx
        xp0 = d.estimator_state(np.asarray(x0, dtype=float)[:nd])
        u0 = d.semiactive.u_nom
        ue0 = float(x0[-1]) if self.actuator == "valve" and plant.nx > nd else u0
        key = ("lqg_controller", self.structure_key())
        fun = d.model.cache.get(key)
        if fun is None:
            fun = d.model.cache[key] = controller_function(d, actuator=self.actuator,
                                                           n_preview=self.preview)
        names = tuple(f"xhat{i}" for i in range(d.n_est)) + ("u", "dp_req", "w", "w_real")
        units = {"u": "V", "dp_req": "Pa", "w": "MPa", "w_real": "MPa"}
        return ControllerStep(function=fun, parameters=controller_parameters(d, self.preview),
                              z0=np.concatenate([xp0, [ue0, 1.0, ue0]]), log_names=names,
                              log_units=units)


def measurement_noise(design, *, n: int, seed: int = 0) -> np.ndarray:
    """Seeded sensor noise, shape (n, 2), in design units (mm, MPa).

    ``numpy.random.default_rng(seed).standard_normal((n, 2))`` scaled by the position
    and pressure standard deviations of ``design.noise`` (accuracy / sigmas).

    Parameters
    ----------
    design : lqg.design.LQGDesign
        Supplies ``noise`` (SI) and the output units.
    n : int
        Number of samples.
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    ndarray, shape (n, 2)
        Position noise (mm) and pressure noise (MPa).
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed = {seed!r} must be an integer >= 0")
    rng = np.random.default_rng(seed)
    sig = np.array([design.noise.position_std, design.noise.pressure_std]) / \
        design.red.output_units
    return rng.standard_normal((n, 2)) * sig


def simulate_lqg(design, *, profile, seed: int = 0, t_end: float | None = None,
                 noise: bool = True, actuator: str = "valve", substeps: int = 1,
                 newton: int = 3, compile: bool | str = "auto", fallback: bool = True,
                 x0=None, preview: int = 0, plan=None) -> LQGRun:
    """Run the sampled LQG controller on the nonlinear plant over a load profile.

    Parameters
    ----------
    design : lqg.design.LQGDesign
        The controller (T_p, gains, estimator form, semi-active mapping).
    profile : LoadProfile or (t, F_L)
        Load along the cylinder axis (t s, W N, F N; or t and F_L = W + F), linear
        between samples; the shock force F is the unmeasured disturbance.
    seed : int
        Seed of the measurement noise (:func:`measurement_noise`).
    t_end : float, optional
        End time, s (default the profile's last sample).
    noise : bool
        Measurement noise on both sensors (default True).
    actuator : {"valve", "ideal"}
        The valve with its lag and 0..u_max limits (default), or the design's ideal
        actuator (module docstring; for verification).
    substeps, newton : int
        SDIRK3 steps per sample and Newton iterations per stage of the plant. Default
        1 and 3, with the in-loop retry for the few samples where that does not
        converge (7 of 10000 on the benchmark's pulse train at u_nom = 0.5 V, 52 of 2000
        on a 3 kN train at 5 V). Measured against 16 substeps and 6 iterations on a 3 kN
        pulse train: J within 6e-5, delta_p within 1.3e-4 (relative), p_A within 4 kPa;
        2 substeps change that to 1.3e-4, 4e-5 and 4 kPa at ~15 % more cost.
    compile : bool or "auto"
        Compile the loop function to C (cached; the CasADi VM without a compiler); "auto"
        as :func:`controllers.loop.run_closed_loop`.
    fallback : bool
        In-loop retry (:func:`retry_step`): a sample whose plant step did not converge
        is evaluated again, inside the compiled horizon, with :data:`RETRY_SUBSTEPS` x
        the substeps and :data:`RETRY_NEWTON` more Newton iterations; only if that also fails is
        :class:`SolverError` raised. ``sim.solver["retried_samples"]`` counts them.
    x0 : array_like, optional
        Initial plant state (SI, plant order incl. ``u_eff``); default the rest state
        of the first sample's load at the nominal command. The estimator starts at the
        design coordinates of this state (known initial rest state).
    preview : int
        Samples of the planned load the law uses (:mod:`lqg.preview`; 0: the LQG).
    plan : LoadProfile or (t, F_L), optional
        The load the preview sees (default ``profile``: the plan is executed exactly).

    Returns
    -------
    LQGRun

    Raises
    ------
    ParameterError
        Bad profile or time settings, unknown actuator, x0 of the wrong size.
    SolverError
        Plant integration failed or cavitation.
    """
    from lqg.cost import lqr_cost, run_metrics

    ctrl = LQGController(design, actuator=actuator, preview=preview)
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
        raise ParameterError(f"seed = {seed!r} must be an integer")
    plant = plant_model(design, actuator)
    _, FLp, _ = profile_arrays(profile)
    u0 = design.semiactive.u_nom
    if x0 is None:
        base = design.model if actuator == "ideal" else plant
        x0 = equilibrium(base, W=float(FLp[0]), u=u0)
    x0 = np.asarray(x0, dtype=float).ravel()
    if x0.shape != (plant.nx,):
        raise ParameterError(f"x0 must have {plant.nx} entries {plant.state_names}")
    if actuator == "ideal":  # the driver checks a plant with parameters itself
        precharge_check(design.model, p_work=float(x0[design.model.index("pA")]))
    run = run_closed_loop(ctrl, plant=plant, profile=profile, seed=int(seed), t_end=t_end,
                          noise=noise, substeps=substeps, newton=newton, compile=compile,
                          fallback=fallback, x0=x0, plan=plan)
    nz = design.n_est
    zhat = np.column_stack([run.log[f"xhat{i}"] for i in range(nz)])
    u, dp_req, w, w_real = (run.log[k] for k in ("u", "dp_req", "w", "w_real"))
    solver = dict(run.sim.solver, actuator=actuator,
                  method="sdirk3 (Alexander, order 3, L-stable) + LQG, one CasADi mapaccum")
    sim = replace(run.sim, u=u, solver=solver,
                  options=design.model.options if actuator == "ideal" else plant.options,
                  params=design.model.params,
                  extra={"design_state_names": design.lin.state_names})
    nd = design.model.nx
    nzp = design.A.shape[0]  # plain design states (a force estimate is not a plant state)
    x_hat = design.physical_state(zhat[:, :nzp])
    err = zhat[:, :nzp] - design.design_state(sim.x[:, :nd])
    J = lqr_cost(design, sim)
    met = run_metrics(sim, J=J)
    settings = dict(Tp=design.Tp, actuator=actuator, substeps=int(substeps), newton=int(newton),
                    compiled=run.settings["compiled"], noise=bool(noise), form=design.form,
                    fallback=design.semiactive.fallback, u_nom=design.semiactive.u_nom)
    return LQGRun(sim=sim, x_hat=x_hat, estimation_error=err, u=u, dp_request=dp_req, w=w,
                  w_realised=w_real, J=J, metrics=met, seed=int(seed), settings=settings)


def check_design(design) -> None:
    """Raise DesignError unless ``design`` looks like an :class:`lqg.design.LQGDesign`."""
    for name in ("A", "B", "H", "K", "kalman", "semiactive", "model", "Tp"):
        if not hasattr(design, name):
            raise DesignError(f"simulate_lqg needs an LQGDesign (missing {name!r})")
