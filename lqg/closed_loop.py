"""The sampled LQG loop on the nonlinear CasADi plant: :func:`simulate_lqg`.

What runs each sample k (t_k = t_0 + k T_p), all inside ONE CasADi function whose
horizon is a ``mapaccum`` (compiled to C with :func:`hydraulics.integrator.compiled`):

1. measure ``y_m = H x(t_k) + n_k`` (position and pressure transducers; the noise
   ``n_k`` is drawn beforehand with ``numpy.random.default_rng(seed)`` at the design's
   :class:`lqg.kalman.SensorNoise` standard deviations and fed as an input sequence);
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
   L-stable SDIRK3 of :mod:`hydraulics.integrator`; a sample whose Newton iteration
   did not converge is redone at once with 16 x the substeps and 12 more Newton
   iterations (:func:`retry_step`, a CasADi switch inside the compiled horizon), so no sample forces a re-run of the
   whole horizon; with an ideal valve (tau = 0: no spool state, the command steps at
   t_k) the valve drop logged at t_k is that of the command held up to t_k (the left
   limit; the step's own drop lasts microseconds, see :func:`_outputs`);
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
import time
import weakref
from dataclasses import dataclass, replace
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pandas as pd

from hydraulics.integrator import compiled, interval_function
from hydraulics.model import build_model, equilibrium, precharge_check
from hydraulics.simulate import (
    NEWTON_TOL,
    SimResult,
    _call,
    _profile_arrays,
    check_cavitation,
    compute_metrics,
    time_grid,
)
from rbs_hsd.errors import DesignError, ParameterError, SolverError

#: Largest valve resistance the estimator's time update believes, in units of R_nom.
ESTIMATOR_R_MAX = 1.5
#: Substep factor of the in-loop retry of a non-converged plant step (:func:`retry_step`;
#: with the default 1 substep the retry runs 16 substeps of T_p / 16).
RETRY_SUBSTEPS = 16
#: Extra Newton iterations per stage of that retry. The retried samples are those where
#: the valve resistance jumps within a substep (an ideal valve, tau = 0, or a lag much
#: shorter than T_p): the simplified Newton keeps the Jacobian of the substep's start,
#: whose orifice slope dp/dq ~ 2|q|/G(u)^2 at the old flow is far from that at the new
#: quasi-static flow of a closing valve, so it converges only linearly. Measured on a
#: 1 kN pulse (seed 0): tau = 0 with 8 substeps and 4 or 9 iterations leaves corrections
#: of 1.1e-3 to 2.3e-3 > NEWTON_TOL, and 64 substeps do not help (the jump stays inside
#: the first one); tau = 0.1 ms fails with 8 substeps and 15 iterations (the spool
#: closes within one substep); 16 substeps with 15 iterations converge at tau = 0, 0.1,
#: 0.3, 1 and 5 ms, with J within 2e-5 of 32 substeps.
RETRY_NEWTON = 12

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
    metrics: object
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
              "q_deadband", "lag_a", "lag_m")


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
                lag_m=sa.tau / sa.Tp * (1.0 - a) if sa.tau > 0 else 0.0)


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
    dp = ca.fabs(dp_request)
    q = ca.fabs(q_c)
    # dp = 0 asks for an infinitely open valve: clipped to u_max (the inf of the NumPy
    # version); the guard keeps 1/dp^2 finite so that no NaN leaks through if_else.
    dps = ca.fmax(dp, 1e-3)
    if law == "linear":
        G2 = (2.0 * ca.sqrt(v["dp_n"]) * q / dps) ** 2
    else:
        dl = v["dp_laminar"]
        G2 = q * q * (dl + ca.sqrt(dl * dl + 4.0 * dps * dps)) / (2.0 * dps * dps)
    u_raw = ca.if_else(dp > 0, ca.sqrt(ca.fmax(G2 / v["Kv"] ** 2 - v["u_leak"] ** 2, 0.0)),
                       2.0 * v["u_max"])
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
    G = v["Kv"] * ca.sqrt(u * u + v["u_leak"] ** 2)
    if law == "linear":
        return 2.0 * ca.sqrt(v["dp_n"]) / G * q
    return q * ca.sqrt(q * q + G * G * v["dp_laminar"]) / (G * G)


# -- plants ---------------------------------------------------------------------------

def plant_model(design, actuator: str = "valve"):
    """The nonlinear plant of the loop.

    ``"valve"``: the design's model with the spool lag state (``valve_lag=True``);
    ``"ideal"``: the design's model with the valve replaced by R_nom q_c + w (input w in
    Pa), an object with the attributes :func:`hydraulics.integrator.interval_function`
    uses (f, jac_x, nx, state_scale, cache).

    Parameters
    ----------
    design : lqg.design.LQGDesign
        Supplies the model (parameters, options) and R_nom (Pa s/m^3).
    actuator : {"valve", "ideal"}
        Which plant.

    Returns
    -------
    hydraulics.model.HSDModel or types.SimpleNamespace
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
        x, w, F = ca.SX.sym("x", base.nx), ca.SX.sym("w"), ca.SX.sym("F_L")
        xdot = base.f_dp(x, design.R_nom * x[base.index("qc")] + w, F)
        base.cache[key] = SimpleNamespace(
            f=ca.Function("f_ideal", [x, w, F], [xdot]),
            jac_x=ca.Function("jac_ideal", [x, w, F], [ca.jacobian(xdot, x)]),
            nx=base.nx, state_scale=base.state_scale, state_names=base.state_names,
            cache={}, index=base.index)
    return base.cache[key]


# -- the controller, with the design's numbers as a parameter vector ----------------------

def _layout(design) -> list[tuple[str, tuple[int, int]]]:
    nz = design.n_est
    return [("A", (nz, nz)), ("B", (nz, 1)), ("H", (2, nz)), ("K", (1, nz)),
            ("Km", (1, 2)), ("gain", (nz, 2)), ("Tq", (1, nz)), ("ref", (5, 1)),
            *[(f, (1, 1)) for f in _SA_FIELDS]]


def controller_parameters(design) -> np.ndarray:
    """The design's numbers in the order the loop function expects, shape (n_p,).

    A, B, H, K, K_m, the estimator gain of the form used, the q_c row of T, the
    reference (y0 in mm, pA0 in MPa, qc0 in m^3/s, R_nom in Pa s/m^3, s_u in Pa per
    MPa), then :func:`mapping_numbers`; matrices column-major.
    """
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
    # column-major, as CasADi reshapes
    return np.concatenate([np.asarray(vals[k], dtype=float).reshape(shape).ravel(order="F")
                           for k, shape in _layout(d)])


def _unpack(P, layout):
    out, k = {}, 0
    for name, (r, c) in layout:
        out[name] = ca.reshape(P[k:k + r * c], r, c)
        k += r * c
    return out


def controller_function(design, *, actuator: str = "valve") -> ca.Function:
    """One sample of estimator + law + mapping, CasADi.

    ``(x, xp, ue, n, P) -> (xhat, u, dp_req, w, w_real, xp_next, ue_next, act)``: plant
    state x (SI), prior estimate xp (design units), the controller's spool estimate ue
    (V), measurement noise n (mm, MPa), the design's numbers P
    (:func:`controller_parameters`); ``act`` is what the plant receives (the command
    in V, or w in Pa for the ideal actuator). Only the structure (sizes, estimator
    form, valve law, lag compensation) is built in, so one compiled function serves
    every design of a plant.

    Parameters
    ----------
    design : lqg.design.LQGDesign
        Supplies the structure and the output units (1 mm, 1 MPa).
    actuator : {"valve", "ideal"}
        The clipped-optimal valve mapping, or the ideal actuator (``u`` is NaN,
        ``w_real`` = w, ``ue`` passes through).

    Returns
    -------
    casadi.Function
        ``"lqg_controller"``: outputs xhat (estimate the law uses, design units), u (V),
        dp_req (Pa), w and w_real (MPa), xp_next (design units), ue_next (V), act.

    Raises
    ------
    ParameterError
        Unknown ``actuator``.
    """
    d = design
    nz = d.n_est
    nxp = plant_model(d, actuator).nx
    m = d.model
    iy, ip = m.index("y"), m.index("pA")
    layout = _layout(d)
    n_p = sum(r * c for _, (r, c) in layout)
    x = ca.SX.sym("x", nxp)
    xp = ca.SX.sym("xp", nz)
    ue = ca.SX.sym("ue")
    n = ca.SX.sym("n", 2)
    P = ca.SX.sym("P", n_p)
    v = _unpack(P, layout)
    ou = d.red.output_units
    y0, pA0, q0, R_nom, s_u = (v["ref"][i] for i in range(5))
    ym = ca.vertcat(x[iy] / ou[0] - y0, x[ip] / ou[1] - pA0) + n
    innov = ym - v["H"] @ xp
    xhat = xp + v["gain"] @ innov if d.form == "filter" else xp
    w = -v["K"] @ xhat + v["Km"] @ ym  # MPa (design input unit)
    q_hat = q0 + v["Tq"] @ xhat
    dp_req = R_nom * q_hat + s_u * w
    sa = d.semiactive
    if actuator == "ideal":
        u, act, ue_next, w_real = ca.SX(np.nan), s_u * w, ue, w
    else:
        u = casadi_command(v, dp_req, q_hat, ue, law=sa.law,
                           compensate=bool(sa.compensate_lag and sa.tau > 0))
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
    return ca.Function("lqg_controller", [x, xp, ue, n, P],
                       [xhat, u, dp_req, w, w_real, xp_next, ue_next, act],
                       ["x", "xp", "ue", "n", "P"],
                       ["xhat", "u", "dp_req", "w", "w_real", "xp_next", "ue_next", "act"])


def retry_step(plant, *, dt: float, substeps: int, newton: int,
               retry: bool = True) -> ca.Function:
    """One plant sample with an in-loop retry on a non-converged Newton iteration.

    ``(x, u, F0, F1) -> (x_next, corr, retried)``. The plant step runs with ``substeps``
    SDIRK3 steps and ``newton`` iterations; when its largest last Newton correction is
    not below :data:`hydraulics.simulate.NEWTON_TOL` (or NaN) the same interval is
    evaluated again from the same start with :data:`RETRY_SUBSTEPS` x the substeps and
    :data:`RETRY_NEWTON` more Newton iterations, and that result is used (``retried`` = 1). The choice is a
    ``casadi.Function.conditional`` (a switch), so the fine step is computed only on the
    few samples that need it: a non-converged sample costs one extra fine step, not a
    re-run of the whole horizon. ``corr`` is the correction of the step whose result is
    used; the caller refuses the run if it is still above the tolerance.

    Parameters
    ----------
    plant : hydraulics.model.HSDModel or object
        A plant :func:`hydraulics.integrator.interval_function` accepts (e.g. from
        :func:`plant_model`).
    dt : float
        Sample interval, s.
    substeps : int
        SDIRK3 steps per sample of the first attempt.
    newton : int
        Newton iterations per stage of the first attempt.
    retry : bool
        Build the retry switch; False: the first attempt only, ``retried`` always 0.

    Returns
    -------
    casadi.Function
        ``"lqg_plant_step"``: x, x_next SI; u the plant input (V, or Pa for the ideal
        plant); F0, F1 the load at both ends of the interval, N (linear in between);
        corr in scaled units; retried 0 or 1.
    """
    coarse = interval_function(plant, dt=dt, substeps=substeps, newton=newton)
    x, u = ca.MX.sym("x", plant.nx), ca.MX.sym("u")
    F0, F1 = ca.MX.sym("F0"), ca.MX.sym("F1")
    xc, cc = coarse(x, u, F0, F1)
    if not retry:
        return ca.Function("lqg_plant_step", [x, u, F0, F1], [xc, cc, ca.MX(0.0)],
                           ["x", "u", "F0", "F1"], ["x_next", "corr", "retried"])
    # The fine step is ONE substep looped by a mapaccum (not unrolled), so its many
    # substeps and iterations cost little generated code and compile time.
    ns = RETRY_SUBSTEPS * int(substeps)
    one = interval_function(plant, dt=dt / ns, substeps=1, newton=newton + RETRY_NEWTON)
    fine = one.mapaccum("lqg_fine_substeps", ns, 1)
    # Both branches of the switch share one signature: (x, u, F0, F1, xc, cc).
    sx = [ca.MX.sym(n, plant.nx if n in ("x", "xc") else 1)
          for n in ("x", "u", "F0", "F1", "xc", "cc")]
    keep = ca.Function("keep_coarse", sx, [sx[4], sx[5], ca.MX(0.0)])
    frac = np.arange(ns + 1) / ns
    Fs = sx[2] + (sx[3] - sx[2]) * ca.DM(frac).T  # the load, linear over the sample
    X, C = fine(sx[0], sx[1], Fs[:, :ns], Fs[:, 1:])
    redo = ca.Function("redo_fine", sx, [X[:, -1], ca.mmax(C), ca.MX(1.0)])
    switch = ca.Function.conditional("lqg_retry", [keep], redo)
    # index 0 (kept) only when the coarse step converged; NaN fails "<=" and retries
    idx = ca.if_else(cc <= NEWTON_TOL, 0.0, 1.0)
    xn, cn, rt = switch(idx, x, u, F0, F1, xc, cc)
    return ca.Function("lqg_plant_step", [x, u, F0, F1], [xn, cn, rt],
                       ["x", "u", "F0", "F1"], ["x_next", "corr", "retried"])


def loop_function(design, *, actuator: str = "valve", substeps: int = 1,
                  newton: int = 3, retry: bool = True) -> ca.Function:
    """One sample of the whole loop, CasADi.

    ``(x, xp, ue, n, F0, F1, P) -> (x_next, xp_next, ue_next, log)`` with
    ``log = [xhat (nz); u; dp_req; w; w_real; retried; corr]`` (corr: the plant step's
    largest last Newton correction, scaled units; retried: 1 where the in-loop retry of
    :func:`retry_step` was used).

    Parameters
    ----------
    design : lqg.design.LQGDesign
        The controller.
    actuator : {"valve", "ideal"}
        Plant and actuator, see :func:`plant_model`.
    substeps : int
        SDIRK3 steps per sample of the plant.
    newton : int
        Newton iterations per stage.
    retry : bool
        In-loop retry of non-converged samples (:func:`retry_step`).

    Returns
    -------
    casadi.Function
        ``"lqg_loop"``; inputs x (plant state, SI), xp (prior estimate, design units),
        ue (V), n (measurement noise, mm and MPa), F0, F1 (load, N), P
        (:func:`controller_parameters`); ``log`` has ``design.n_est + 6`` rows, in the
        units of :func:`controller_function`.

    Raises
    ------
    ParameterError
        Unknown ``actuator``.
    """
    plant = plant_model(design, actuator)
    step = retry_step(plant, dt=design.Tp, substeps=substeps, newton=newton, retry=retry)
    ctrl = controller_function(design, actuator=actuator)
    nz = design.n_est
    x = ca.MX.sym("x", plant.nx)
    xp = ca.MX.sym("xp", nz)
    ue = ca.MX.sym("ue")
    n = ca.MX.sym("n", 2)
    F0, F1 = ca.MX.sym("F0"), ca.MX.sym("F1")
    P = ca.MX.sym("P", ctrl.size1_in(4))
    xhat, u, dp_req, w, w_real, xp_next, ue_next, act = ctrl(x, xp, ue, n, P)
    x_next, corr, retried = step(x, act, F0, F1)
    log = ca.vertcat(xhat, u, dp_req, w, w_real, retried, corr)
    return ca.Function("lqg_loop", [x, xp, ue, n, F0, F1, P], [x_next, xp_next, ue_next, log],
                       ["x", "xp", "ue", "n", "F0", "F1", "P"],
                       ["x_next", "xp_next", "ue_next", "log"])


def _structure_key(design, actuator, substeps, newton, compile_, retry):
    sa = design.semiactive
    return (id(design.model), design.Tp, design.n_est, design.form, actuator, sa.law,
            bool(sa.compensate_lag and sa.tau > 0), sa.tau > 0, int(substeps), int(newton),
            bool(compile_), bool(retry))


# Compiled loop functions per plant model and loop structure (the numbers are inputs).
_LOOPS: dict = {}


def _loop(design, actuator, substeps, newton, compile_, retry=True):
    key = _structure_key(design, actuator, substeps, newton, compile_, retry)
    hit = _LOOPS.get(key)
    if hit is not None and hit[0]() is design.model:
        return hit[1], hit[2]
    f = loop_function(design, actuator=actuator, substeps=substeps, newton=newton,
                      retry=retry)
    c = controller_function(design, actuator=actuator)
    if compile_:
        f = compiled(f)
    _LOOPS[key] = (weakref.ref(design.model), f, c)
    return f, c


#: Longest horizon piece (samples); longer runs chain pieces (see :func:`_run_horizon`).
PIECE = 1024
_PIECES: dict = {}


def _piece(fun, n: int) -> ca.Function:
    """``fun.mapaccum`` over n samples, cached per loop function.

    Building a mapaccum costs ~60 us per sample (0.6 s for a 10 s run, more than the
    run itself), so horizons are chained from cached pieces of PIECE, PIECE/2, ..., 1
    samples instead of building one of the run's length each call.
    """
    key = (id(fun), int(n))
    hit = _PIECES.get(key)
    # the entry holds fun itself, so its id cannot be reused by another function
    if hit is not None and hit[0] is fun:
        return hit[1]
    acc = fun.mapaccum(f"lqg_acc_{n}", int(n), 3)
    # the design's numbers P are the same for every sample: one column, broadcast here
    # (a numeric buffer call would need them repeated n times)
    args = [ca.MX.sym(fun.name_in(i), fun.size1_in(i), 1 if i < 3 or i == 6 else int(n))
            for i in range(fun.n_in())]
    h = ca.Function(f"lqg_horizon_{n}", args, acc(*args),
                    [fun.name_in(i) for i in range(fun.n_in())],
                    [fun.name_out(i) for i in range(fun.n_out())])
    _PIECES[key] = (fun, h)
    return h


def _run_horizon(fun, x0, xp0, ue0, noise, F0, F1, P):
    """Run the loop over all N samples from cached pieces, through numeric buffers.

    ``noise`` has shape (N, 2), ``F0``, ``F1`` (N,) (load at both ends of each sample);
    returns X (N, nx), XP (N, nz), UE (N,), LOG (N, n_log): the values after each sample.
    """
    N = int(F0.size)
    sizes = [PIECE] * (N // PIECE)
    rest, b = N % PIECE, PIECE
    while rest:
        b //= 2
        if rest >= b:
            sizes.append(b)
            rest -= b
    c = np.ascontiguousarray
    noise, F0, F1, P = c(noise, dtype=float), c(F0, dtype=float), c(F1, dtype=float), \
        c(P, dtype=float)
    X = np.empty((N, fun.size1_out(0)))
    XP = np.empty((N, fun.size1_out(1)))
    UE = np.empty(N)
    LOG = np.empty((N, fun.size1_out(3)))
    x, xp, ue = c(x0, dtype=float), c(xp0, dtype=float), np.array([float(ue0)])
    k = 0
    for n in sizes:
        sl = slice(k, k + n)
        _call(_piece(fun, n), [x, xp, ue, noise[sl], F0[sl], F1[sl], P],
              [X[sl], XP[sl], UE[sl], LOG[sl]])
        x, xp, ue = X[k + n - 1].copy(), XP[k + n - 1].copy(), UE[k + n - 1:k + n].copy()
        k += n
    return X, XP, UE, LOG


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
    rng = np.random.default_rng(seed)
    sig = np.array([design.noise.position_std, design.noise.pressure_std]) / \
        design.red.output_units
    return rng.standard_normal((n, 2)) * sig


def simulate_lqg(design, *, profile, seed: int = 0, t_end: float | None = None,
                 noise: bool = True, actuator: str = "valve", substeps: int = 1,
                 newton: int = 3, compile: bool = True, fallback: bool = True,
                 x0=None) -> LQGRun:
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
    compile : bool
        Compile the loop function to C (cached); falls back to the CasADi VM.
    fallback : bool
        In-loop retry (:func:`retry_step`): a sample whose plant step did not converge
        is evaluated again, inside the compiled horizon, with :data:`RETRY_SUBSTEPS` x
        the substeps and :data:`RETRY_NEWTON` more Newton iterations; only if that also fails is
        :class:`SolverError` raised. ``sim.solver["retried_samples"]`` counts them.
    x0 : array_like, optional
        Initial plant state (SI, plant order incl. ``u_eff``); default the rest state
        of the first sample's load at the nominal command. The estimator starts at the
        design coordinates of this state (known initial rest state).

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

    check_design(design)
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
        raise ParameterError(f"seed = {seed!r} must be an integer")
    plant = plant_model(design, actuator)
    tp, FLp, Fp = _profile_arrays(profile)
    t = time_grid(tp, dt=design.Tp, t_end=t_end)
    F_L = np.interp(t, tp, FLp)
    F = np.interp(t, tp, Fp)
    u0 = design.semiactive.u_nom
    if x0 is None:
        base = design.model if actuator == "ideal" else plant
        x0 = equilibrium(base, W=float(F_L[0]), u=u0)
    x0 = np.asarray(x0, dtype=float).ravel()
    if x0.shape != (plant.nx,):
        raise ParameterError(f"x0 must have {plant.nx} entries {plant.state_names}")
    precharge_check(design.model, p_work=float(x0[design.model.index("pA")]))
    nd = design.model.nx
    xp0 = design.estimator_state(x0[:nd])
    ue0 = float(x0[-1]) if actuator == "valve" and plant.nx > nd else u0
    nse = measurement_noise(design, n=t.size, seed=int(seed)) if noise else np.zeros((t.size, 2))

    P = controller_parameters(design)
    sub, nw = int(substeps), int(newton)
    fun, ctrl = _loop(design, actuator, sub, nw, bool(compile), bool(fallback))
    wall0 = time.perf_counter()
    X, XP, UE, LOG = _run_horizon(fun, x0, xp0, ue0, nse[:-1], F_L[:-1], F_L[1:], P)
    # the last sample: the controller once more, for the logged command and estimate
    last = ctrl(X[-1], XP[-1], float(UE[-1]), nse[-1], P)
    wall = time.perf_counter() - wall0
    corr, retried = LOG[:, -1], LOG[:, -2] > 0.5
    finite = np.isfinite(X).all(axis=1)
    bad = np.nonzero(~finite | ~(corr <= NEWTON_TOL))[0]
    if bad.size:
        k = bad[0]
        why = "NaN/inf state" if not finite[k] else (
            f"Newton correction {corr[k]:.3g} > {NEWTON_TOL:g} (scaled units)")
        tried = (f"{sub} substeps, {nw} Newton iterations" + (
            f", then {RETRY_SUBSTEPS * sub} substeps, {nw + RETRY_NEWTON} iterations" if fallback else ""))
        raise SolverError(f"closed-loop plant step failed in {t[k]:.6g}..{t[k + 1]:.6g} s "
                          f"with {tried}: {why}")
    nz = design.n_est
    x = np.vstack([x0, X])
    lastlog = np.concatenate([np.asarray(v, dtype=float).ravel() for v in last[:5]])
    logs = np.vstack([LOG[:, :-2], lastlog])
    zhat, u, dp_req, w, w_real = (logs[:, :nz], logs[:, nz], logs[:, nz + 1],
                                  logs[:, nz + 2], logs[:, nz + 3])
    check_cavitation(design.model, t, x)
    outs = _outputs(design, plant, actuator, x, u, w, F_L)
    sim = SimResult(t=t, x=x, outputs=outs, u=u, F_L=F_L, F=F,
                    state_names=tuple(plant.state_names), output_names=design.model.output_names,
                    metrics=compute_metrics(design.model, t, x, outs, F_L), solver_wall_s=wall,
                    solver=dict(method="sdirk3 (Alexander, order 3, L-stable) + LQG, one "
                                       "CasADi mapaccum", dt=design.Tp, substeps=sub, newton=nw,
                                newton_tol=NEWTON_TOL, compiled=bool(compile),
                                fallback_used=bool(retried.any()),
                                retried_samples=int(retried.sum()), actuator=actuator,
                                max_newton_correction=float(corr.max()) if corr.size else 0.0),
                    options=design.model.options if actuator == "ideal" else plant.options,
                    params=design.model.params,
                    extra={"design_state_names": design.lin.state_names})
    nzp = design.A.shape[0]  # plain design states (a force estimate is not a plant state)
    x_hat = design.physical_state(zhat[:, :nzp])
    err = zhat[:, :nzp] - design.design_state(x[:, :nd])
    J = lqr_cost(design, sim)
    met = run_metrics(sim, J=J)
    settings = dict(Tp=design.Tp, actuator=actuator, substeps=sub, newton=nw,
                    compiled=bool(compile), noise=bool(noise), form=design.form,
                    fallback=design.semiactive.fallback, u_nom=design.semiactive.u_nom)
    return LQGRun(sim=sim, x_hat=x_hat, estimation_error=err, u=u, dp_request=dp_req, w=w,
                  w_realised=w_real, J=J, metrics=met, seed=int(seed), settings=settings)


_OUTPUT_MAPS: dict = {}


def _mapped_outputs(model, x, u, F_L) -> np.ndarray:
    """``model.outputs`` at every sample, shape (N, n_out), via a cached map and buffers."""
    n = x.shape[0]
    fn = model.outputs
    key = (id(fn), n)
    hit = _OUTPUT_MAPS.get(key)
    if hit is None or hit[0] is not fn:
        hit = _OUTPUT_MAPS[key] = (fn, fn.map(n))
    out = np.empty((n, fn.size1_out(0)))
    c = np.ascontiguousarray
    _call(hit[1], [c(x, dtype=float), c(u, dtype=float), c(F_L, dtype=float)], [out])
    return out


def _outputs(design, plant, actuator, x, u, w, F_L) -> np.ndarray:
    """Model outputs per sample; the ideal actuator's drop is R_nom q_c + w."""
    m = design.model
    if actuator == "valve":
        if plant.nx == m.nx and u.size > 1:
            # Ideal valve (tau = 0, no spool state): the command changes at t_k, and
            # R(u_k) q(t_k) is the drop of the first microseconds only (the line flow
            # relaxes at -(R_h + R)/L_h, up to -7e8 1/s); the sample's drop is that of
            # the command which brought the state to t_k (left limit), as the spool
            # position gives it with a lag.
            u = np.concatenate([u[:1], u[:-1]])
        return _mapped_outputs(plant, x, u, F_L)
    outs = _mapped_outputs(m, x, np.full(x.shape[0], design.semiactive.u_nom), F_L)
    qc = x[:, m.index("qc")]
    dp = design.R_nom * qc + design.red.input_unit * w
    outs[:, m.output_names.index("dp_valve")] = dp
    outs[:, m.output_names.index("P_valve")] = dp * qc
    return outs


def check_design(design) -> None:
    """Raise DesignError unless ``design`` looks like an :class:`lqg.design.LQGDesign`."""
    for name in ("A", "B", "H", "K", "kalman", "semiactive", "model", "Tp"):
        if not hasattr(design, name):
            raise DesignError(f"simulate_lqg needs an LQGDesign (missing {name!r})")
