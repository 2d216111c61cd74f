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
(:func:`qp_function`: the horizon's SDIRK3 steps with their sensitivities, condensed); the
QP (N variables, box only) is solved by ``qrqp``, the active-set QP solver of the
``casadi`` wheel (:data:`SOLVERS`; why not osqp or hpipm: ``docs/control.md`` §6). A
whole sample (filter, QP, solution, time update) is one CasADi function
(:func:`rti_function`, :class:`RealTimeIteration`), which any plant with nu valves uses:
the platform's :class:`controllers.central_mpc.CentralMPC` too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from controllers.base import PythonController
from controllers.evaluation import EvalWeights
from hydraulics.build_cache import compiled
from hydraulics.integrator import step_sensitivity
from hydraulics.model import ModelOptions, build_model
from rbs_base.errors import ParameterError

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
#: The QP's function is compiled to C whole for models of fewer states; for larger ones
#: only each step's sensitivity function is (the platform's whole QP was 9.8 MB of C that
#: gcc -O2 did not compile in 300 s; its steps in CasADi's virtual machine cost about 1 ms
#: each, 43 per sample; docs/control.md §9).
COMPILE_WHOLE_MAX_STATES = 20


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
    compile : bool
        Compile the prediction to C (:func:`hydraulics.build_cache.compiled`) or keep it in
        CasADi's virtual machine (the platform's: gcc takes about 12 s once, the VM
        about 10 x the compiled time per sample; docs/control.md §9).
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
    compile: bool = True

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


def interval_sensitivity(model, h: float, *, newton: int, load_map=None,
                         compile_step: bool = False) -> ca.Function:
    """One prediction interval of h (steps of at most :data:`H_MAX`) with its Jacobians.

    ``(x, u, F0, F1) -> (x1, A, B, G)``: A = dx1/dx, B = dx1/du (nx, nu), G = dx1/dd
    (nx, nd) for a load offset ``load_map`` d on both ends, the command held and the load
    linear over the interval; each step's sensitivities from
    :func:`hydraulics.integrator.step_sensitivity`, chained over the steps (that step
    compiled to C with ``compile_step``).
    """
    ns = max(1, math.ceil(h / H_MAX - 1e-9))
    # one step function, the step an input, for every interval of the grid
    sub = step_sensitivity(model, newton=newton, load_map=load_map)
    if compile_step:
        L = np.eye(model.nF) if load_map is None else np.asarray(load_map, dtype=float)
        key = ("compiled_step_sensitivity", int(newton), L.tobytes(), L.shape)
        sub = model.cache.get(key) or model.cache.setdefault(key, compiled(sub))
    nd = sub.size2_out(3)
    x, u = ca.MX.sym("x", model.nx), ca.MX.sym("u", model.nu)
    F0, F1 = ca.MX.sym("F0", model.nF), ca.MX.sym("F1", model.nF)
    A = ca.MX.eye(model.nx)
    B = ca.MX.zeros(model.nx, model.nu)
    G = ca.MX.zeros(model.nx, nd)
    xi = x
    for k in range(ns):
        Fa = F0 + (F1 - F0) * (k / ns)
        Fb = F0 + (F1 - F0) * ((k + 1) / ns)
        xi, Ak, Bk, Gk = sub(xi, u, Fa, Fb, h / ns)
        A, B, G = Ak @ A, Ak @ B + Bk, Ak @ G + Gk
    return ca.Function(f"mpc_interval_{ns}", [x, u, F0, F1], [xi, A, B, G],
                       ["x", "u", "F0", "F1"], ["x1", "A", "B", "G"])


def leg_cost_rows(model) -> np.ndarray:
    """The rows (4, nx) that pick a one-leg model's (y, v, p_A, q_c) from its state."""
    idx = [model.index(s) for s in ("y", "v", "pA", "qc")]
    C = np.zeros((4, model.nx))
    C[range(4), idx] = 1.0
    return C


def qp_function(model, *, grid_s, weights: EvalWeights, newton: int = 2, cost_rows=None,
                load_map=None, compile_: bool = True) -> ca.Function:
    """The Gauss-Newton QP of one real-time iteration, compiled (cached on the model).

    ``(x0, U, Fn, xref, u_prev, scale, rho) -> (H, g, J, x1, A0, B0, G0)``: the estimated
    state x0 (SI), the command guess U (V, nu per interval, interval after interval), the
    load at the N + 1 grid nodes Fn (nF, N + 1; N for the one-leg model), the reference
    state (the run's first), the last applied commands (nu, V), the J_eval scales of the
    cost's rows and the move weight (1/V^2). The residuals r are the scaled deviations
    ``cost_rows (x - xref) / scale`` at the grid's nodes (weight sqrt(h_j / T_p): the node
    stands for its interval's samples) and the moves; H = J_r^T J_r, g = J_r^T r, J = r^T r
    at U; the sensitivities dx_j/dU are chained from each interval's Jacobians
    (condensing). x1, A0, B0, G0: the first interval's end state and Jacobians at U's
    first commands (G0 per ``load_map``'s column), which the filter's time update reuses.

    ``cost_rows`` (nr, nx) default :func:`leg_cost_rows`; ``load_map`` (nF, nd) default
    the identity. ``compile_``: the whole function compiled to C for a model of fewer than
    :data:`COMPILE_WHOLE_MAX_STATES` states, else each step's function (the condensing in
    CasADi's virtual machine); False keeps everything in the virtual machine.
    """
    C = leg_cost_rows(model) if cost_rows is None else np.asarray(cost_rows, dtype=float)
    L = np.eye(model.nF) if load_map is None else np.asarray(load_map, dtype=float)
    key = ("mpc_qp", H_MAX, tuple(float(h) for h in grid_s), int(newton), float(weights.Tp),
           C.tobytes(), C.shape, L.tobytes(), L.shape, bool(compile_))
    fun = model.cache.get(key)
    if fun is not None:
        return fun
    N = len(grid_s)
    nx, nu = model.nx, model.nu
    nr = C.shape[0]
    whole = model.nx < COMPILE_WHOLE_MAX_STATES
    x0 = ca.MX.sym("x0", nx)
    U = ca.MX.sym("U", N * nu)
    Fn = ca.MX.sym("Fn", model.nF, N + 1)
    xref = ca.MX.sym("xref", nx)
    u_prev = ca.MX.sym("u_prev", nu)
    sc = ca.MX.sym("scale", nr)
    rho = ca.MX.sym("rho")
    Cs = ca.DM(C)
    funs = {}
    x = x0
    S = ca.MX.zeros(nx, N * nu)  # dx_j / dU
    res, rows, first = [], [], None
    for j, h in enumerate(grid_s):
        f = funs.get(h) or funs.setdefault(h, interval_sensitivity(
            model, h, newton=newton, load_map=L, compile_step=compile_ and not whole))
        uj = U[j * nu:(j + 1) * nu]
        x, A, B, G = f(x, uj, Fn[:, j], Fn[:, j + 1])
        if j == 0:
            first = (x, A, B, G)
        Ej = np.zeros((nu, N * nu))
        Ej[:, j * nu:(j + 1) * nu] = np.eye(nu)
        S = A @ S + B @ ca.DM(Ej)
        w = math.sqrt(h / weights.Tp)
        res.append(w * (Cs @ (x - xref)) / sc)
        rows.append(w * ca.diag(1.0 / sc) @ (Cs @ S))
    D = np.eye(N * nu) - np.eye(N * nu, k=-nu)  # moves: u_j - u_(j-1), per valve
    du = ca.vertcat(U[:nu] - u_prev, U[nu:] - U[:-nu])
    r = ca.vertcat(*res, ca.sqrt(rho) * du)
    Jr = ca.vertcat(*rows, ca.sqrt(rho) * ca.DM(D))
    fun = ca.Function("mpc_qp", [x0, U, Fn, xref, u_prev, sc, rho],
                      [ca.densify(e) for e in (Jr.T @ Jr, Jr.T @ r, ca.sumsqr(r), *first)],
                      ["x0", "U", "Fn", "xref", "u_prev", "scale", "rho"],
                      ["H", "g", "J", "x1", "A0", "B0", "G0"])
    if compile_ and whole:
        fun = compiled(fun)
    model.cache[key] = fun
    return fun


def ekf_correct(model, *, meas=None, d_scale=(1000.0,)):
    """The extended Kalman filter's measurement update, compiled (cached on the model).

    The filter's state is the model's and the load errors d (nd): the load is the plan plus
    ``load_map`` d, d a random walk. Inside, the augmented state is scaled
    (``model.state_scale``, d by ``d_scale``) so that P is well conditioned; the function
    takes and gives SI states.
    The time update is the prediction's first interval (:func:`qp_function`).

    Parameters
    ----------
    model : Plant
    meas : ndarray (ny, nx), optional
        The linear measurement y = meas x; default a one-leg model's (y m, p_A Pa).
    d_scale : sequence of float
        Scale of each load error in P (N, or N m), default one force in kN.

    Returns
    -------
    correct : casadi.Function
        ``(x, d, P, ym, Rdiag) -> (x_post, d_post, P_post)`` (Joseph form) with the
        measurements y_m and their variances (SI squared).
    scale : ndarray
        The scale of the augmented state (P is in these units).
    """
    n = model.nx
    if meas is None:
        meas = np.zeros((2, n))
        meas[0, model.index("y")] = meas[1, model.index("pA")] = 1.0
    Cm = np.asarray(meas, dtype=float)
    ds = np.asarray(d_scale, dtype=float)
    key = ("mpc_ekf_correct", Cm.tobytes(), Cm.shape, ds.tobytes())
    hit = model.cache.get(key)
    if hit is not None:
        return hit
    nd, ny = ds.size, Cm.shape[0]
    s = np.concatenate([np.asarray(model.state_scale, dtype=float), ds])
    S = ca.DM(s)
    # scalar expressions for a small filter; dense matrix operations for a large one,
    # whose scalar expansion is megabytes of C (the platform's 37 states: 2.3 MB, 12 s of
    # gcc at -O1, against 40 kB and 0.4 s; the same numbers to 3e-15)
    sym = ca.SX if n + nd < COMPILE_WHOLE_MAX_STATES else ca.MX
    x = sym.sym("x", n)
    d = sym.sym("d", nd)
    P = sym.sym("P", n + nd, n + nd)
    z = ca.vertcat(x, d) / S
    ym = sym.sym("ym", ny)
    Rd = sym.sym("Rdiag", ny)
    # measurements in units of their noise: the innovation covariance is H P H' + I (a
    # stroke's 1e-10 m^2 beside a pressure's 4e8 Pa^2 would make it singular to rounding)
    rs = ca.sqrt(Rd)
    Hs = ca.diag(1.0 / rs) @ ca.DM(np.hstack([Cm, np.zeros((ny, nd))])) @ ca.diag(S)
    K = P @ Hs.T @ ca.inv(Hs @ P @ Hs.T + sym.eye(ny))
    zp = (z + K @ (ym / rs - Hs @ z)) * S
    IKH = sym.eye(n + nd) - K @ Hs
    Pp = IKH @ P @ IKH.T + K @ K.T
    correct = compiled(ca.Function("mpc_ekf_correct", [x, d, P, ym, Rd],
                                   [ca.densify(e) for e in (zp[:n], zp[n:], 0.5 * (Pp + Pp.T))],
                                   ["x", "d", "P", "ym", "Rdiag"], ["x_post", "d_post", "P_post"]))
    model.cache[key] = (correct, s)
    return correct, s


def _flat(a: np.ndarray) -> np.ndarray:
    """Column-major flat view of a (Fortran-ordered or 1-D) array: a buffer CasADi fills."""
    flat = a.reshape(-1, order="F")
    if a.size and not np.shares_memory(flat, a):
        raise ValueError("buffer arrays must be Fortran-ordered")
    return flat


def _bound(fun: ca.Function, args: dict, res: dict):
    """``fun``'s numeric buffer bound to the arrays ``args``, ``res`` (by name): its trigger.

    A call through the buffer converts nothing (a tenth of a dictionary call's time).
    The caller keeps the buffer as long as it calls the trigger.
    """
    buf, trigger = fun.buffer()
    for i, name in enumerate(fun.name_in()):
        buf.set_arg(i, memoryview(_flat(args[name])))
    for i, name in enumerate(fun.name_out()):
        buf.set_res(i, memoryview(_flat(res[name])))
    return buf, trigger


#: Relative tolerance of the QP's optimality check (:func:`rti_function`'s ``ok``).
KKT_TOL = 1e-6


def _qp_solver(solver: str, n: int) -> ca.Function:
    opts = {"print_time": False, "error_on_fail": False, "print_iter": False,
            "print_header": False, "print_info": False}
    return ca.conic("mpc_qp_solve", solver, {"h": ca.Sparsity.dense(n, n),
                                             "a": ca.Sparsity(0, n)}, opts)


def rti_function(model, *, settings, grid_s, cost_rows, load_map, meas, d_scale,
                 u_max: float) -> tuple[ca.Function, np.ndarray]:
    """One sample of the MPC as one CasADi function (cached on the model): the filter's
    measurement update, the real-time iteration(s), the QP's solution, the filter's time
    update and the warm start's shift.

    ``(x_prior, d_prior, P, ym, Rdiag, U, plan, xref, u_prev, scale, rho, q_white, q_d)
    -> (u, U_next, x_prior_next, d_prior_next, P_next, x_hat, d_hat, J, ok)``: the prior
    estimate (SI, d per ``load_map``'s columns) and its scaled covariance, the measurements
    and their variances, the guess U (nu per interval), the planned load at the grid's nodes
    (nF, N + 1), the cost's reference state and scales, the last commands, the move weight,
    the load errors' white and random-walk variances (q_d scaled). ``ok`` is 0 where a QP
    failed its optimality check (:data:`KKT_TOL`); that iteration then keeps its guess.
    The compiled QP (:func:`qp_function`) and filter (:func:`ekf_correct`) are called from
    it with ``qrqp`` (:data:`SOLVERS`), in CasADi's virtual machine: a call through numeric
    buffers converts nothing (qrqp called alone through a buffer returned wrong solutions in
    the installed CasADi; inside a function it is exact, docs/control.md §6).

    Returns the function and the augmented state's scale (P's units).
    """
    s = settings
    C = np.asarray(cost_rows, dtype=float)
    L = np.asarray(load_map, dtype=float)
    key = ("mpc_rti", tuple(grid_s), s.newton, s.iterations, s.solver, float(s.levenberg), s.compile,
           float(u_max), C.tobytes(), L.tobytes(), L.shape,
           None if meas is None else np.asarray(meas, float).tobytes(),
           np.asarray(d_scale, float).tobytes(), float(s.weights.Tp))
    hit = model.cache.get(key)
    if hit is not None:
        return hit
    qp = qp_function(model, grid_s=grid_s, weights=s.weights, newton=s.newton,
                     cost_rows=C, load_map=L, compile_=s.compile)
    correct, esc = ekf_correct(model, meas=meas, d_scale=d_scale)
    n, nu, nd, N = model.nx, model.nu, L.shape[1], len(grid_s)
    nz = N * nu
    sym = ca.MX.sym
    x_prior, d_prior, P = sym("x_prior", n), sym("d_prior", nd), sym("P", n + nd, n + nd)
    ym, Rd = sym("ym", correct.size1_in(3)), sym("Rdiag", correct.size1_in(4))
    U0, plan = sym("U", nz), sym("plan", model.nF, N + 1)
    xref, u_prev = sym("xref", n), sym("u_prev", nu)
    sc, rho = sym("scale", C.shape[0]), sym("rho")
    q_white, q_d = sym("q_white", nd), sym("q_d", nd)
    x_hat, d_hat, Pp = correct(x_prior, d_prior, P, ym, Rd)
    Fn = plan + ca.repmat(ca.DM(L) @ d_hat, 1, N + 1)
    solver = _qp_solver(s.solver, nz)
    U, ok = U0, ca.DM(1.0)
    for _ in range(s.iterations):
        U_lin = U
        H, g, J, x1, A0, B0, G0 = qp(x_hat, U_lin, Fn, xref, u_prev, sc, rho)
        Hl = H + s.levenberg * ca.DM.eye(nz)
        lb, ub = -U_lin, u_max - U_lin
        dU = solver(h=Hl, g=g, lbx=lb, ubx=ub)["x"]
        # the box QP's optimality conditions: the projected gradient is zero
        r = Hl @ dU + g
        tol = 1e-9 * (ub - lb)
        at_lb, at_ub = dU <= lb + tol, dU >= ub - tol
        viol = ca.if_else(at_lb, ca.fmin(r, 0), ca.if_else(at_ub, ca.fmax(r, 0), r))
        size = ca.fmax(1.0, ca.fmax(ca.norm_inf(g), ca.norm_inf(Hl @ dU)))
        ok_it = ca.norm_inf(viol) <= KKT_TOL * size
        dU = ca.if_else(ok_it, dU, ca.DM.zeros(nz), True)
        ok = ok * ok_it
        U = ca.fmin(ca.fmax(U_lin + dU, 0.0), u_max)
    u = U[:nu]
    # the filter's time update: the first interval's prediction, linear in the change of
    # its commands (the last iteration's own linearisation), in the scaled augmented state
    x_next = x1 + B0 @ (u - U_lin[:nu])
    Aa = ca.blockcat([[A0, G0], [ca.DM.zeros(nd, n), ca.DM.eye(nd)]])
    As = ca.diag(1.0 / ca.DM(esc)) @ Aa @ ca.diag(ca.DM(esc))
    Gs = ca.diag(1.0 / ca.DM(esc[:n])) @ G0
    Pn = As @ Pp @ As.T + ca.diagcat(Gs @ ca.diag(q_white) @ Gs.T, ca.diag(q_d))
    # warm start: the old solution at the new intervals' starts (one sample later)
    starts = np.concatenate([[0.0], np.cumsum(grid_s)[:-1]])
    shift = np.minimum(np.searchsorted(starts, starts + float(grid_s[0]) + 1e-12,
                                       side="right") - 1, N - 1)
    Um = ca.reshape(U, nu, N)
    U_next = ca.vec(ca.horzcat(*[Um[:, int(j)] for j in shift]))
    fun = ca.Function("mpc_rti", [x_prior, d_prior, P, ym, Rd, U0, plan, xref, u_prev, sc, rho,
                                  q_white, q_d],
                      [u, U_next, x_next, d_hat, 0.5 * (Pn + Pn.T), x_hat, d_hat, J, ok],
                      ["x_prior", "d_prior", "P", "ym", "Rdiag", "U", "plan", "xref", "u_prev",
                       "scale", "rho", "q_white", "q_d"],
                      ["u", "U_next", "x_prior_next", "d_prior_next", "P_next", "x_hat", "d_hat",
                       "J", "ok"])
    model.cache[key] = (fun, esc)
    return fun, esc


class RealTimeIteration:
    """The filter and the real-time iteration of :class:`MPCController` on any plant.

    Holds :func:`rti_function` of a model with nu valves and nd load errors, its numeric
    buffers, the estimate (``x_prior``, ``d_prior``, ``P``) and the warm start ``U``.
    :meth:`step` takes the measurements and the planned load at the grid's nodes and
    returns the commands (nu,). The one-leg and the platform controllers differ only in
    their model, cost rows, measurements and plan.

    Parameters
    ----------
    model : Plant
    settings : MPCSettings
    grid_s : tuple of float
        Prediction intervals, s.
    cost_rows : ndarray (nr, nx)
        The cost's rows (:func:`qp_function`).
    load_map : ndarray (nF, nd)
        Where the load errors enter the loads.
    meas : ndarray (ny, nx) or None
        The linear measurements (None: a one-leg model's y, p_A).
    R : ndarray (ny,)
        Measurement variances, SI^2.
    d_scale, d_step_std, d_white_std : ndarray (nd,)
        Scale of the load errors in P, their random walk's and white noise's standard
        deviations per sample (N or N m).
    u_max : float
        V.
    """

    def __init__(self, model, *, settings, grid_s, cost_rows, load_map, meas, R, d_scale,
                 d_step_std, d_white_std, u_max: float) -> None:
        self.model, self.settings, self.u_max = model, settings, float(u_max)
        self.nu, self.N = model.nu, len(grid_s)
        self.L = np.asarray(load_map, dtype=float)
        self.nd = self.L.shape[1]
        self.fun, self.ekf_scale = rti_function(
            model, settings=settings, grid_s=tuple(grid_s), cost_rows=cost_rows,
            load_map=self.L, meas=meas, d_scale=d_scale, u_max=u_max)
        self.R = np.asarray(R, dtype=float)
        self.meas = meas
        n = model.nx
        self._q_white = np.asarray(d_white_std, dtype=float) ** 2
        self._q_d = np.asarray(d_step_std, dtype=float) ** 2 / self.ekf_scale[n:] ** 2
        self.failures = 0

    def reset(self, *, x0, P0, scale, u_start, u_prev) -> None:
        """A run from the model state x0 (SI) with the scaled covariance P0 and the cost
        scales ``scale`` (nr,); U = u_start (V, nu) on every interval."""
        m, N, nu, nd = self.model, self.N, self.nu, self.nd
        n = m.nx
        self.x_ref = np.asarray(x0, dtype=float).copy()
        self.x_prior, self.d_prior = self.x_ref.copy(), np.zeros(nd)
        self.P = np.asarray(P0, dtype=float).copy()
        self.U = np.tile(np.broadcast_to(np.asarray(u_start, dtype=float), (nu,)), N)
        self.u_prev = np.broadcast_to(np.asarray(u_prev, dtype=float), (nu,)).copy()
        self.failures = 0
        f = self.fun
        self._a = a = {name: np.zeros(f.size_in(i), order="F") if f.size2_in(i) > 1
                       else np.zeros(f.size1_in(i)) for i, name in enumerate(f.name_in())}
        self._r = r = {name: np.zeros(f.size_out(i), order="F") if f.size2_out(i) > 1
                       else np.zeros(f.size1_out(i)) for i, name in enumerate(f.name_out())}
        a["Rdiag"][:], a["xref"], a["scale"][:] = self.R, self.x_ref, scale
        a["rho"][0] = self.settings.rho
        a["q_white"][:], a["q_d"][:] = self._q_white, self._q_d
        # the buffer must live as long as its trigger
        self._buffer, self._call = _bound(f, a, r)
        self._correct = ekf_correct(m, meas=self.meas, d_scale=self.ekf_scale[n:])[0]

    def estimate(self, y_m):
        """The measurement update alone: (x_hat, d_hat) from the prior and y_m."""
        out = self._correct(self.x_prior, self.d_prior, self.P, y_m, self.R)
        return np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()

    def step(self, y_m, plan) -> tuple[np.ndarray, np.ndarray, float]:
        """One sample (:func:`rti_function`): (u (nu,), d_hat (nd,), the predicted cost J).

        ``plan``: the planned load at the grid's nodes, (nF, N + 1), N or N m.
        """
        a, r = self._a, self._r
        a["x_prior"][:], a["d_prior"][:], a["P"][:] = self.x_prior, self.d_prior, self.P
        a["ym"][:], a["U"][:], a["plan"][:], a["u_prev"][:] = y_m, self.U, plan, self.u_prev
        self._call()
        if r["ok"][0] < 0.5:
            self.failures += 1
        self.x_prior, self.d_prior = r["x_prior_next"].copy(), r["d_prior_next"].copy()
        self.P, self.U = r["P_next"].copy(), r["U_next"].copy()
        self.u_prev = r["u"].copy()
        return self.u_prev, r["d_hat"].copy(), float(r["J"][0])


class MPCController(PythonController):
    """The nonlinear MPC (module docstring) as a driver controller.

    Parameters
    ----------
    params : hydraulics.params.HSDParams
        The leg the controller's model is built from (the plant may differ: the
        robustness study gives it a wrong one).
    settings : MPCSettings, optional
    noise : hydraulics.sensors.SensorNoise, optional
        The sensors' noise (default the datasheet values, 3 sigma).
    u_start : float
        Command of the first guess and before the first sample, V (the best fixed).
    name : str, optional
        Default ``"mpc-preview"`` or ``"mpc"`` after ``settings.preview``.
    """

    measurements = ("y", "pA")

    def __init__(self, params, *, settings: MPCSettings | None = None, noise=None,
                 u_start: float = 5.0, Tp: float = 1e-3, name: str | None = None) -> None:
        from hydraulics.sensors import SensorNoise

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
        R = np.array([self.sensor_noise.position_std, self.sensor_noise.pressure_std]) ** 2
        self.rti = rti = RealTimeIteration(
            m, settings=s, grid_s=self.grid_s, cost_rows=leg_cost_rows(m), load_map=np.ones((1, 1)),
            meas=None, R=R, d_scale=[1000.0], d_step_std=[s.force_step_std],
            d_white_std=[s.force_white_std], u_max=self.u_max)
        x0 = np.asarray(x0, dtype=float)[:m.nx].copy()
        # the initial state is known to the sensors' accuracy; the spool is the
        # controller's own (0.01 V); the force error starts at the step std
        sd = dict(zip(("y", "v", "pA", "pB", "qc", "pa"), s.initial_std, strict=True))
        sd["u_eff"] = 0.01
        std = np.array([sd[n] for n in m.state_names] + [s.force_step_std])
        rti.reset(x0=x0, P0=np.diag((std / rti.ekf_scale) ** 2),
                  scale=s.weights.scales(float(x0[m.index("pA")])), u_start=self.u_start,
                  u_prev=float(x0[m.index("u_eff")]))
        self.W0 = self.F_now = None
        self.log = {"d_hat": [], "J_pred": []}

    @property
    def failures(self) -> int:
        """QPs that failed in the run (the shifted guess kept)."""
        return self.rti.failures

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
        m, W0, rti = self.model, self.W0, self.rti
        ip, iu = m.index("pA"), m.index("u_eff")
        u_eff = float(rti.x_prior[iu])
        xa = m.rest_state(W=W0, u=u_eff)
        xb = m.rest_state(W=W0 + 1000.0, u=u_eff)
        slope = (xb[ip] - xa[ip]) / 1000.0
        mismatch = float(y_m[1]) - xa[ip]
        if abs(mismatch) <= 3.0 * self.sensor_noise.pressure_std:
            return  # the model agrees with the transducer to its noise: keep its rest state
        W1 = W0 + mismatch / slope
        rti.x_prior = m.rest_state(W=W1, u=u_eff)
        rti.d_prior = np.array([W1 - W0])

    def _plan(self, preview):
        """Planned load at the grid's nodes t_k, t_k + h_1, ... (1, N + 1), N."""
        if self.settings.preview:
            return np.concatenate([[self.F_now], preview[self._nodes - 1, 0]])[None, :]
        return np.full((1, len(self.grid_s) + 1), self.W0)

    def step(self, k, t, y_m, preview):
        pv = np.asarray(preview, dtype=float)
        if self.F_now is None:  # the first sample: the load then is the static one
            self.F_now = self.W0 = float(pv[0, 0])
        plan = self._plan(pv)
        if k == 0:
            self._start_at_rest(y_m)
        rti = self.rti
        if k == 0:  # the level to hold: the rest state as first estimated
            rti.x_ref[:] = rti.estimate(y_m)[0]
        u, d_hat, J = rti.step(y_m, plan)
        self.F_now = float(plan[0, 1]) if self.settings.preview else self.W0
        self.log["d_hat"].append(float(d_hat[0]))
        self.log["J_pred"].append(J)
        return float(u[0])


__all__ = ["GRID_MS", "SOLVERS", "MPCController", "MPCSettings", "RealTimeIteration",
           "ekf_correct", "interval_sensitivity", "leg_cost_rows", "qp_function", "rti_function"]
