"""Nonlinear MPC of the damping valve on the CasADi leg model: ``mpc`` and ``mpc-preview``.

Each sample T_p the controller

1. estimates the leg's state with an extended Kalman filter on the same nonlinear model
   (:func:`ekf_correct`; the load as planned plus a random-walk force d, so a plan that
   is wrong by a constant, a heavier brick, is estimated; without preview the plan is
   the static load at the start and d carries every shock);
2. takes one real-time iteration (Diehl, Bock, Schloeder 2005): the Gauss-Newton QP of
   the prediction from that estimate over a non-uniform grid (:data:`GRID_MS`), with the
   valve command per interval as the only input, the box 0..u_max as the only constraint
   (the semi-active constraint is the model itself: the valve only adds resistance),
   linearised about the previous solution shifted by one sample;
3. applies the first command, and keeps the solution to warm-start the next sample.

The cost is J_eval's (:mod:`controllers.evaluation`): the scaled squared deviations of
(y, v, p_A, q_c) from the run's first state, each grid node weighted by its interval
over T_p (so the sum stands for J_eval's 1 ms sum), plus a move term ``rho`` per V^2 of
command change (regularises the QP where the flow is zero and u has no effect; it is
not part of J_eval). ``mpc`` assumes the load it estimates constant over the horizon;
``mpc-preview`` takes the planned load at the grid's nodes.

The QP's Hessian and gradient come from one compiled CasADi function
(:func:`qp_function`: the horizon's SDIRK3 steps with their Jacobians, condensed); the
QP (N variables, box only) is solved by ``qrqp``, the active-set QP solver of the
``casadi`` wheel (:data:`SOLVERS`; why not osqp or hpipm: ``docs/control.md`` §6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from controllers.base import PythonController
from controllers.evaluation import EvalWeights
from hydraulics.integrator import compiled, interval_function
from hydraulics.model import ModelOptions, build_model
from rbs_hsd.errors import ParameterError

#: Default prediction grid, ms: fine where the command acts now, coarse further out
#: (0.2 s in 14 intervals; the first is T_p; 0.1 s: J_eval 2 % higher on the 1 kN pulse,
#: 0.3-0.4 s: no better, docs/control.md).
GRID_MS = (1, 1.5, 2.5, 2.5, 2.5, 5, 5, 10, 10, 20, 20, 20, 50, 50)
#: Longest SDIRK3 step of the prediction, s. The prediction's Newton iteration is the
#: full one (:func:`hydraulics.integrator.interval_function` ``full_newton``): the
#: simplified iteration diverged at 1-5 ms steps where a valve shuts on fast flow (3-5 kN
#: pulses); the full one stays within 2 % of y_max of 0.025 ms steps over 0.1 s
#: (docs/control.md).
H_MAX = 5e-3
#: QP solvers offered, by ``conic`` plugin name: ``qrqp`` (in the ``casadi`` wheel, no
#: licence). osqp failed in CasADi's interface on this dense QP and hpipm crashed on it
#: without its OCP structure (docs/control.md §6), so they are not offered.
SOLVERS = ("qrqp",)


@dataclass(frozen=True)
class MPCSettings:
    """Settings of the MPC (SI unless the name says otherwise).

    Attributes
    ----------
    grid_ms : tuple of float
        Prediction intervals, ms; the first must be T_p.
    preview : bool
        Use the planned load over the grid (``mpc-preview``) or hold the estimated load
        constant (``mpc``).
    solver : str
        QP solver (:data:`SOLVERS`).
    rho : float
        Weight of a command change, 1/V^2 (J_eval units).
    levenberg : float
        Added to the Gauss-Newton Hessian's diagonal, 1/V^2.
    iterations : int
        Gauss-Newton iterations per sample (1: the real-time iteration).
    newton : int
        Newton iterations per SDIRK stage in the prediction.
    force_step_std : float
        EKF: standard deviation of the force's change per sample, N.
    force_white_std : float
        EKF: white force noise per sample, N.
    initial_std : tuple of float
        EKF: initial standard deviation of (y m, v m/s, p_A, p_B Pa, q_c m^3/s, p_a Pa).
    weights : EvalWeights
        The J_eval scales.
    """

    grid_ms: tuple = GRID_MS
    preview: bool = True
    solver: str = "qrqp"
    rho: float = 0.03
    levenberg: float = 1e-6
    iterations: int = 1
    newton: int = 2
    force_step_std: float = 300.0
    force_white_std: float = 100.0
    initial_std: tuple = (1e-5, 1e-3, 2e4, 2e4, 1e-6, 2e4)
    weights: EvalWeights = field(default_factory=EvalWeights)

    def __post_init__(self) -> None:
        g = tuple(float(v) for v in self.grid_ms)
        if not g or any(not (math.isfinite(v) and v > 0) for v in g):
            raise ParameterError(f"MPC grid_ms = {self.grid_ms!r} must be intervals > 0 ms")
        if self.solver not in SOLVERS:
            raise ParameterError(f"MPC solver {self.solver!r} is not one of {SOLVERS}")
        for name in ("rho", "levenberg", "force_white_std"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(f"MPC {name} = {v!r} must be finite and >= 0")
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, int) or \
                self.iterations < 1:
            raise ParameterError(f"MPC iterations = {self.iterations!r} must be an integer >= 1")
        if not (math.isfinite(self.force_step_std) and self.force_step_std > 0):
            raise ParameterError(f"MPC force_step_std = {self.force_step_std!r} N must be > 0")

    @property
    def horizon_s(self) -> float:
        """Length of the prediction, s."""
        return float(sum(self.grid_ms)) * 1e-3


def _substep_jacobian(model, h: float, newton: int) -> ca.Function:
    """One SDIRK3 step of h and its Jacobians: ``(x, u, F0, F1) -> (x1, A, B, G)``.

    A = dx1/dx, B = dx1/du (per V), G = dx1/dF for a load offset on both ends (per N).
    """
    key = ("mpc_substep_jac", float(h), int(newton))
    fun = model.cache.get(key)
    if fun is None:
        f = interval_function(model, dt=float(h), substeps=1, newton=int(newton),
                              full_newton=True)
        x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u")
        F0, F1, dF = ca.SX.sym("F0"), ca.SX.sym("F1"), ca.SX.sym("dF")
        x1 = f(x, u, F0 + dF, F1 + dF)[0]
        jac = ca.jacobian(x1, ca.vertcat(x, u, dF))
        x1, jac = (ca.substitute(e, dF, 0) for e in (x1, jac))
        n = model.nx
        fun = ca.Function("mpc_substep", [x, u, F0, F1],
                          [x1, jac[:, :n], jac[:, n], jac[:, n + 1]],
                          ["x", "u", "F0", "F1"], ["x1", "A", "B", "G"])
        model.cache[key] = fun
    return fun


def interval_sensitivity(model, h: float, *, newton: int) -> ca.Function:
    """One prediction interval of h (steps of at most :data:`H_MAX`) with its Jacobians.

    ``(x, u, F0, F1) -> (x1, A, B, G)`` as :func:`_substep_jacobian`, the command held and
    the load linear over the interval; the Jacobians chained over the substeps.
    """
    ns = max(1, math.ceil(h / H_MAX - 1e-9))
    sub = _substep_jacobian(model, h / ns, newton)
    x, u = ca.MX.sym("x", model.nx), ca.MX.sym("u")
    F0, F1 = ca.MX.sym("F0"), ca.MX.sym("F1")
    A = ca.MX.eye(model.nx)
    B = ca.MX.zeros(model.nx, 1)
    G = ca.MX.zeros(model.nx, 1)
    xi = x
    for k in range(ns):
        Fa = F0 + (F1 - F0) * (k / ns)
        Fb = F0 + (F1 - F0) * ((k + 1) / ns)
        xi, Ak, Bk, Gk = sub(xi, u, Fa, Fb)
        A, B, G = Ak @ A, Ak @ B + Bk, Ak @ G + Gk
    return ca.Function(f"mpc_interval_{ns}", [x, u, F0, F1], [xi, A, B, G],
                       ["x", "u", "F0", "F1"], ["x1", "A", "B", "G"])


def qp_function(model, *, grid_s, weights: EvalWeights, newton: int = 2) -> ca.Function:
    """The Gauss-Newton QP of one real-time iteration, compiled (cached on the model).

    ``(x0, U, Fn, xref, u_prev, scale, rho) -> (H, g, J, x1, A0, B0, G0)``: the estimated
    state x0 (SI), the command guess per interval U (V), the load at the N + 1 grid nodes
    Fn (N), the reference state (the run's first), the last applied command (V), the
    J_eval scales of (y, v, p_A, q_c) and the move weight (1/V^2). The residuals r are the
    scaled deviations at the grid's nodes (weight sqrt(h_j / T_p): the node stands for its
    interval's samples) and the moves; H = J_r^T J_r (N x N), g = J_r^T r, J = r^T r at
    U; the sensitivities dx_j/dU are chained from each interval's Jacobians (condensing).
    x1, A0, B0, G0: the first interval's end state and Jacobians at U[0], which the
    filter's time update reuses.
    """
    key = ("mpc_qp_nodes", H_MAX, tuple(float(h) for h in grid_s), int(newton),
           float(weights.Tp))
    fun = model.cache.get(key)
    if fun is not None:
        return fun
    N = len(grid_s)
    nx = model.nx
    x0 = ca.MX.sym("x0", nx)
    U = ca.MX.sym("U", N)
    Fn = ca.MX.sym("Fn", N + 1)
    xref = ca.MX.sym("xref", nx)
    u_prev = ca.MX.sym("u_prev")
    sc = ca.MX.sym("scale", 4)
    rho = ca.MX.sym("rho")
    idx = [model.index(s) for s in ("y", "v", "pA", "qc")]
    sel = np.zeros((4, nx))
    sel[range(4), idx] = 1.0
    funs = {}
    x = x0
    S = ca.MX.zeros(nx, N)  # dx_j / dU
    res, rows, first = [], [], None
    for j, h in enumerate(grid_s):
        f = funs.get(h) or funs.setdefault(h, interval_sensitivity(model, h, newton=newton))
        x, A, B, G = f(x, U[j], Fn[j], Fn[j + 1])
        if j == 0:
            first = (x, A, B, G)
        ej = ca.DM.zeros(1, N)
        ej[j] = 1.0
        S = A @ S + B @ ej
        w = math.sqrt(h / weights.Tp)
        res.append(w * (sel @ (x - xref)) / sc)
        rows.append(w * ca.diag(1.0 / sc) @ (sel @ S))
    D = np.zeros((N, N))
    D[0, 0] = 1.0
    for i in range(1, N):
        D[i, i], D[i, i - 1] = 1.0, -1.0
    du = ca.vertcat(U[0] - u_prev, U[1:] - U[:-1])
    r = ca.vertcat(*res, ca.sqrt(rho) * du)
    Jr = ca.vertcat(*rows, ca.sqrt(rho) * ca.DM(D))
    fun = compiled(ca.Function("mpc_qp", [x0, U, Fn, xref, u_prev, sc, rho],
                               [ca.densify(e) for e in (Jr.T @ Jr, Jr.T @ r, ca.sumsqr(r),
                                                        *first)],
                               ["x0", "U", "Fn", "xref", "u_prev", "scale", "rho"],
                               ["H", "g", "J", "x1", "A0", "B0", "G0"]))
    model.cache[key] = fun
    return fun


def ekf_correct(model):
    """The extended Kalman filter's measurement update, compiled (cached on the model).

    The filter's state is the leg's and the force error d (N): the load is the plan plus
    d, d a random walk. Inside, the augmented state is scaled (``model.state_scale``,
    d in kN) so that P is well conditioned; the function takes and gives SI states.
    The time update is the prediction's first interval (:func:`qp_function`).

    Returns
    -------
    correct : casadi.Function
        ``(x, d, P, ym, Rdiag) -> (x_post, d_post, P_post)`` (Joseph form) with
        y_m = (y m, p_A Pa) and the measurement variances (m^2, Pa^2).
    scale : ndarray
        The scale of the augmented state (P is in these units).
    """
    key = ("mpc_ekf_correct_dense",)
    hit = model.cache.get(key)
    if hit is not None:
        return hit
    n = model.nx
    s = np.append(np.asarray(model.state_scale, dtype=float), 1000.0)  # d in kN
    S = ca.DM(s)
    x = ca.SX.sym("x", n)
    d = ca.SX.sym("d")
    P = ca.SX.sym("P", n + 1, n + 1)
    z = ca.vertcat(x, d) / S
    ym = ca.SX.sym("ym", 2)
    Rd = ca.SX.sym("Rdiag", 2)
    Hm = np.zeros((2, n + 1))
    Hm[0, model.index("y")] = Hm[1, model.index("pA")] = 1.0
    Hs = ca.DM(Hm) @ ca.diag(S)
    K = P @ Hs.T @ ca.inv(Hs @ P @ Hs.T + ca.diag(Rd))
    zp = (z + K @ (ym - Hs @ z)) * S
    IKH = ca.SX.eye(n + 1) - K @ Hs
    Pp = IKH @ P @ IKH.T + K @ ca.diag(Rd) @ K.T
    correct = compiled(ca.Function("mpc_ekf_correct", [x, d, P, ym, Rd],
                                   [ca.densify(e) for e in (zp[:n], zp[n], 0.5 * (Pp + Pp.T))],
                                   ["x", "d", "P", "ym", "Rdiag"], ["x_post", "d_post", "P_post"]))
    model.cache[key] = (correct, s)
    return correct, s


def _qp_solver(solver: str, N: int):
    opts = {"print_time": False, "error_on_fail": False, "print_iter": False,
            "print_header": False, "print_info": False}
    return ca.conic("mpc_qp_solve", solver, {"h": ca.Sparsity.dense(N, N),
                                             "a": ca.Sparsity(0, N)}, opts)


def _flat(a: np.ndarray) -> np.ndarray:
    """Column-major flat view of a (Fortran-ordered or 1-D) array: a buffer CasADi fills."""
    flat = a.reshape(-1, order="F")
    if not np.shares_memory(flat, a):
        raise ValueError("buffer arrays must be Fortran-ordered")
    return flat


class MPCController(PythonController):
    """The nonlinear MPC (module docstring) as a driver controller.

    Parameters
    ----------
    params : hydraulics.params.HSDParams
        The leg the controller's model is built from (the plant may differ: the
        robustness study gives it a wrong one).
    settings : MPCSettings, optional
    noise : lqg.kalman.SensorNoise, optional
        The sensors' noise (default the datasheet values, 3 sigma).
    u_start : float
        Command of the first guess and before the first sample, V (the best fixed).
    name : str, optional
        Default ``"mpc-preview"`` or ``"mpc"`` after ``settings.preview``.
    """

    measurements = ("y", "pA")

    def __init__(self, params, *, settings: MPCSettings | None = None, noise=None,
                 u_start: float = 5.0, Tp: float = 1e-3, name: str | None = None) -> None:
        from lqg.kalman import SensorNoise

        self.settings = MPCSettings() if settings is None else settings
        s = self.settings
        if not (math.isfinite(Tp) and Tp > 0):
            raise ParameterError(f"MPC sample time Tp = {Tp!r} s must be > 0")
        if abs(float(s.grid_ms[0]) * 1e-3 - Tp) > 1e-12:
            raise ParameterError(f"MPC grid_ms[0] = {s.grid_ms[0]} ms must equal T_p = "
                                 f"{Tp * 1e3:g} ms (the first interval is the one applied)")
        u_max = float(params.valve.u_max)
        if not (math.isfinite(u_start) and 0.0 <= u_start <= u_max):
            raise ParameterError(f"MPC u_start = {u_start!r} V must be in 0..{u_max:g} V")
        self.params = params
        self.sensor_noise = SensorNoise() if noise is None else noise
        self.Tp = float(Tp)
        self.u_start = float(u_start)
        self.name = name or ("mpc-preview" if s.preview else "mpc")
        self.grid_s = tuple(float(h) * 1e-3 for h in s.grid_ms)
        # the preview the driver gives: the planned load at t_k+1 .. t_k + horizon
        self.preview = int(round(sum(self.grid_s) / self.Tp)) if s.preview else 1
        self.plant_options = {"valve_lag": True}
        self.model = build_model(params, ModelOptions(valve_lag=True))
        self.u_max = u_max
        self._nodes = np.rint(np.cumsum(self.grid_s) / self.Tp).astype(int)

    # -- sensors ------------------------------------------------------------------------
    def noise(self, n: int, seed: int) -> np.ndarray:
        """Seeded sensor noise (n, 2), SI: position (m), pressure (Pa), as the LQG draws it."""
        sig = np.array([self.sensor_noise.position_std, self.sensor_noise.pressure_std])
        return np.random.default_rng(seed).standard_normal((int(n), 2)) * sig

    # -- the loop -----------------------------------------------------------------------
    def reset(self, plant, x0) -> None:
        s = self.settings
        m = self.model
        self.qp = qp_function(m, grid_s=self.grid_s, weights=s.weights, newton=s.newton)
        self.correct, scale = ekf_correct(m)
        self._ekf_scale = scale
        self.solver = _qp_solver(s.solver, len(self.grid_s))
        x0 = np.asarray(x0, dtype=float)[:m.nx].copy()
        self.x_ref = x0.copy()
        self.x_prior, self.d_prior = x0.copy(), 0.0
        # the initial state is known to the sensors' accuracy; the spool is the
        # controller's own (0.01 V); the force error starts at the step std
        sd = dict(zip(("y", "v", "pA", "pB", "qc", "pa"), s.initial_std, strict=True))
        sd["u_eff"] = 0.01
        std = np.array([sd[n] for n in m.state_names] + [s.force_step_std])
        self.P = np.diag((std / scale) ** 2)
        self.scale = s.weights.scales(float(x0[m.index("pA")]))
        self.U = np.full(len(self.grid_s), self.u_start)
        self.u_prev = float(x0[m.index("u_eff")])
        self.W0 = self.F_now = None
        self.R = np.array([self.sensor_noise.position_std, self.sensor_noise.pressure_std]) ** 2
        self.q = np.array([s.force_step_std ** 2, s.force_white_std ** 2])
        starts = np.concatenate([[0.0], np.cumsum(self.grid_s)[:-1]])
        # warm start: the old solution at the new intervals' starts (one sample later)
        self._shift = np.minimum(np.searchsorted(starts, starts + self.Tp + 1e-12,
                                                 side="right") - 1, len(starts) - 1)
        self.log = {"d_hat": [], "J_pred": []}
        self.failures = 0
        n = m.nx
        self._Aa = np.eye(n + 1)
        self._sratio = scale[None, :] / scale[:, None]
        self._qd = self.q[0] / scale[n] ** 2

    def _start_at_rest(self, y_m) -> None:
        """The first prior: the model's rest state that has the measured p_A.

        The leg is at rest at the start; its model's rest state at the planned static load
        W0 has p_A(W0). If the measured p_A differs (a wrong model, or the pressure
        transducer's noise), the model's rest state at the load W' that gives the measured
        p_A (p_A is affine in W at rest) is the consistent start, and d = W' - W0 the
        force error the filter begins with; the unmeasured p_B and gas pressure are then
        the model's own, not a mix that would make the model flow at rest. A mismatch
        within 3 sigma of the transducer's noise is noise: the model's rest state is kept
        (one noisy sample would otherwise start d some 50 N off, a fifth of a 250 N pulse).
        """
        m, W0 = self.model, self.W0
        ip, iu = m.index("pA"), m.index("u_eff")
        u_eff = float(self.x_prior[iu])
        xa = m.rest_state(W=W0, u=u_eff)
        xb = m.rest_state(W=W0 + 1000.0, u=u_eff)
        slope = (xb[ip] - xa[ip]) / 1000.0
        mismatch = float(y_m[1]) - xa[ip]
        if abs(mismatch) <= 3.0 * self.sensor_noise.pressure_std:
            return  # the model agrees with the transducer to its noise: keep its rest state
        W1 = W0 + mismatch / slope
        self.x_prior = m.rest_state(W=W1, u=u_eff)
        self.d_prior = W1 - W0

    def _plan(self, preview):
        """Planned load at the grid's nodes t_k, t_k + h_1, ... (N + 1 values), N."""
        if self.settings.preview:
            return np.concatenate([[self.F_now], preview[self._nodes - 1, 0]])
        return np.full(len(self.grid_s) + 1, self.W0)

    def _bind(self):
        """Numeric buffers of the two compiled functions (no conversion per call)."""
        m, N = self.model, len(self.grid_s)
        n = m.nx
        self._qa = dict(x0=np.empty(n), U=np.empty(N), Fn=np.empty(N + 1), xref=self.x_ref,
                        u_prev=np.empty(1), scale=self.scale, rho=np.array([self.settings.rho]))
        self._qr = dict(H=np.empty((N, N), order="F"), g=np.empty(N), J=np.empty(1), x1=np.empty(n),
                        A0=np.empty((n, n), order="F"), B0=np.empty(n), G0=np.empty(n))
        self._ca = dict(x=np.empty(n), d=np.empty(1), P=np.empty((n + 1, n + 1), order="F"),
                        ym=np.empty(2), Rdiag=self.R)
        self._cr = dict(x_post=np.empty(n), d_post=np.empty(1),
                        P_post=np.empty((n + 1, n + 1), order="F"))
        calls = []
        for fun, args, res in ((self.qp, self._qa, self._qr), (self.correct, self._ca, self._cr)):
            buf, trigger = fun.buffer()
            for i, name in enumerate(fun.name_in()):
                buf.set_arg(i, memoryview(_flat(args[name])))
            for i, name in enumerate(fun.name_out()):
                buf.set_res(i, memoryview(_flat(res[name])))
            calls.append((buf, trigger))
        self._calls = calls

    def step(self, k, t, y_m, preview):
        pv = np.asarray(preview, dtype=float)
        if self.F_now is None:  # the first sample: the load then is the static one
            self.F_now = self.W0 = float(pv[0, 0])
            self._bind()
        plan = self._plan(pv)
        if k == 0:
            self._start_at_rest(y_m)
        ca_, cr = self._ca, self._cr
        ca_["x"][:], ca_["d"][0], ca_["ym"][:] = self.x_prior, self.d_prior, y_m
        ca_["P"][:] = self.P
        self._calls[1][1]()
        x_hat, d_hat, P = cr["x_post"].copy(), float(cr["d_post"][0]), cr["P_post"].copy()
        if k == 0:
            self.x_ref[:] = x_hat  # the level to hold: the rest state as first estimated
        # real-time iteration(s) from the shifted guess
        qa, qr = self._qa, self._qr
        qa["x0"][:], qa["Fn"][:] = x_hat, plan + d_hat
        qa["u_prev"][0] = self.u_prev
        U = self.U
        for _ in range(self.settings.iterations):
            U_lin = U
            qa["U"][:] = U_lin
            self._calls[0][1]()
            H = qr["H"] + self.settings.levenberg * np.eye(len(U))
            sol = self.solver(h=H, g=qr["g"], lbx=-U_lin, ubx=self.u_max - U_lin)
            dU = np.asarray(sol["x"], dtype=float).ravel()
            ok = bool(self.solver.stats().get("success", True)) and np.isfinite(dU).all()
            if not ok:  # keep the guess; counted
                dU = np.zeros_like(dU)
                self.failures += 1
            U = np.clip(U_lin + dU, 0.0, self.u_max)
        u = float(U[0])
        # the filter's time update: the first interval's prediction, linear in the
        # change of its command (the last iteration's own linearisation)
        x_next = qr["x1"] + qr["B0"] * (u - U_lin[0])
        n = len(x_next)
        Aa = self._Aa
        Aa[:n, :n] = qr["A0"]
        Aa[:n, n] = qr["G0"]
        As = Aa * self._sratio
        Gs = qr["G0"] / self._ekf_scale[:n]
        Pn = As @ P @ As.T
        Pn[:n, :n] += self.q[1] * np.outer(Gs, Gs)
        Pn[n, n] += self._qd
        self.x_prior = x_next
        self.d_prior, self.P = d_hat, 0.5 * (Pn + Pn.T)
        self.F_now = float(plan[1]) if self.settings.preview else self.W0
        self.U = U[self._shift]
        self.u_prev = u
        J = float(qr["J"][0])
        self.log["d_hat"].append(d_hat)
        self.log["J_pred"].append(float(J))
        return u


__all__ = ["GRID_MS", "SOLVERS", "MPCController", "MPCSettings", "ekf_correct", "qp_function"]
