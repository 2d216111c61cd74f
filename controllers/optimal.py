"""The bound: the valve schedule that minimises J_eval for a known load history.

For a known load F(t), find u(t) in [0, u_max] (one value per T_p = 1 ms sample, held
over it; the spool follows with its lag) that minimises J_eval
(:mod:`controllers.evaluation`) on the nonlinear one-leg plant. No causal controller on
the same plant and load can do better, so it bounds every comparison.

Transcription: single shooting on the ordinary simulator's own step (the L-stable SDIRK3
interval of :mod:`hydraulics.integrator`, 2 substeps and 2 Newton iterations per 1 ms, a
smooth explicit map of (x, u)), so the optimiser's trajectory *is* a simulation: J and
its gradient by CasADi's reverse mode through the horizon's ``mapaccum`` of the step,
compiled to C (cached): on a small plant the whole window, once per window length; on a
large one the step with its adjoint, once, the window around it in CasADi's VM
(:data:`WHOLE_WINDOW_MAX_STATES`); the box-constrained problem is solved by
SciPy's L-BFGS-B. The problem is not convex: it is started from the best fixed command
and from every other controller's u(t), and the best result is kept. Horizons longer
than :data:`WINDOW` s are cut into windows (each overlapping the next by
:data:`OVERLAP` s, which is re-optimised with the next window) solved in turn from the
state the previous one reached. The chosen schedule is re-simulated with
:func:`hydraulics.simulate.simulate` and that J_eval is the one reported.

Why not collocation with ipopt: measured on the 1 kN pulse (2 s), Radau collocation
with ipopt took 15-46 s per 1 s pulse; this transcription takes 4-8 s per start
(``docs/control.md``) and reaches the same value.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from controllers.evaluation import EvalWeights, sim_j_eval
from hydraulics.build_cache import compiled
from hydraulics.integrator import interval_function
from hydraulics.model import ModelOptions, build_model, equilibrium
from rbs_base.errors import ParameterError, SolverError

#: Longest window of one optimisation, s.
WINDOW = 5.0
#: Overlap of consecutive windows, s.
OVERLAP = 0.5
#: L-BFGS-B iteration limit per start.
MAX_ITER = 400


@dataclass(frozen=True)
class OptimalResult:
    """The bound on one scenario.

    Attributes
    ----------
    u : ndarray (N,)
        Command per output sample, V (the last repeats the one before).
    J_optimizer : float
        J_eval the optimiser found (its own trajectory).
    J_eval : float
        J_eval of the schedule re-simulated with :func:`hydraulics.simulate.simulate`.
    sim : hydraulics.simulate.SimResult
        That re-simulation.
    starts : dict
        Start name -> J_eval the optimiser reached from it.
    best_start : str
    wall_s : float
        Optimisation wall time, s (compilation excluded).
    iterations : int
        L-BFGS-B iterations of the kept start.
    """

    u: np.ndarray
    J_optimizer: float
    J_eval: float
    sim: object
    starts: dict = field(default_factory=dict)
    best_start: str = ""
    wall_s: float = 0.0
    iterations: int = 0


#: Plants of at most this many states compile each window's cost and gradient whole
#: (one compile per window length, 2-3 s for the one-leg plant); larger plants compile
#: only the step with its adjoint, once, and build every window around it (the
#: platform's whole window took 16-18 s of gcc per length). Measured with
#: ``benchmarks/bench_compile.py``: around the compiled step a window's evaluation takes
#: 1.06-1.07x the whole window's on the footed platform and 1.14-1.18x on the one leg
#: (the step's adjoint recomputes its forward pass), docs/performance.md §3.
WHOLE_WINDOW_MAX_STATES = 12


def _step_with_adjoint(plant, *, dt: float) -> ca.Function:
    """The simulator's 1 ms step (2 substeps, 2 Newton iterations) compiled with its
    reverse derivative, once per plant and ``dt`` (cached in memory and on disk)."""
    key = ("optimal_step", float(dt))
    fun = plant.cache.get(key)
    if fun is None:
        f = interval_function(plant, dt=dt, substeps=2, newton=2)
        ins = [ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
        step = ca.Function("optimal_step", ins, f(*ins), f.name_in(), f.name_out())
        fun = plant.cache[key] = compiled(step, reverse=True)
    return fun


def _window(plant, *, n: int, dt: float):
    """(the step's ``mapaccum`` over n steps, whether to compile the cost built on it):
    :data:`WHOLE_WINDOW_MAX_STATES`."""
    if plant.nx <= WHOLE_WINDOW_MAX_STATES:
        f = interval_function(plant, dt=dt, substeps=2, newton=2)
        return f.mapaccum("opt_acc", int(n)), True
    return _step_with_adjoint(plant, dt=dt).mapaccum("opt_acc", int(n)), False


def _cost_function(model, *, n: int, dt: float, weights: EvalWeights):
    """Compiled (u (n,), x0, F (n+1,), scale (4,)) -> (J, dJ/du) over n steps (cached)."""
    key = ("optimal_cost", int(n), float(dt))
    fun = model.cache.get(key)
    if fun is not None:
        return fun
    acc, whole = _window(model, n=n, dt=dt)
    U = ca.MX.sym("u", n)
    x0 = ca.MX.sym("x0", model.nx)
    F = ca.MX.sym("F", n + 1)
    sc = ca.MX.sym("scale", 4)
    X, _ = acc(x0, U.T, F[:-1].T, F[1:].T)
    idx = [model.index(s) for s in ("y", "v", "pA", "qc")]
    D = X[idx, :] - ca.repmat(x0[idx], 1, n)
    J = ca.sumsqr(D / ca.repmat(sc, 1, n))  # the k = 0 sample has no deviation
    fun = ca.Function("optimal_cost", [U, x0, F, sc], [J, ca.gradient(J, U)],
                      ["u", "x0", "F", "scale"], ["J", "dJdu"])
    fun = compiled(fun) if whole else fun
    model.cache[key] = fun
    return fun


def _optimise_windows(plant, *, cost, x0, loads, u_start, scale, u_max: float, dt: float):
    """The schedule from one start: L-BFGS-B on each window of at most :data:`WINDOW` s
    (each overlapping the next by :data:`OVERLAP` s, re-optimised with it), from the
    state the kept part of the previous window reached. For any plant: ``loads`` (N,)
    for one load channel or (N, nF); ``u_start`` (n,) or (n, nu); ``cost(n)`` the
    window's cost-and-gradient function. Returns (u like ``u_start``, iterations)."""
    win, ovl = int(round(WINDOW / dt)), int(round(OVERLAP / dt))
    step = interval_function(plant, dt=dt, substeps=2, newton=2)
    u_opt = np.array(u_start, dtype=float)
    n_total, nu = u_opt.shape[0], (1 if u_opt.ndim == 1 else u_opt.shape[1])
    L = np.asarray(loads, dtype=float)
    x = np.asarray(x0, dtype=float).copy()
    k, nit = 0, 0
    while k < n_total:
        n = min(win, n_total - k)
        F = L[k:k + n + 1] if L.ndim == 1 else L[k:k + n + 1].T
        u_w, _, it = _solve_window(cost(n), x0=x, F=F, scale=scale,
                                   u_start=u_opt[k:k + n].ravel(), u_max=u_max)
        nit += it
        u_opt[k:k + n] = u_w if u_opt.ndim == 1 else u_w.reshape(n, nu)
        keep = n if k + n >= n_total else n - ovl
        # the state after the kept part starts the next window
        for j in range(keep):
            x = np.asarray(step(x, u_opt[k + j], L[k + j], L[k + j + 1])[0]).ravel()
        k += keep
    return u_opt, nit


def _solve_window(fun, *, x0, F, scale, u_start, u_max: float):
    from scipy.optimize import minimize

    def fg(u):
        J, g = fun(u, x0, F, scale)
        J = float(J)
        if not np.isfinite(J):
            return 1e30, np.zeros_like(u)
        return J, np.asarray(g, dtype=float).ravel()

    res = minimize(fg, np.clip(u_start, 0.0, u_max), jac=True, method="L-BFGS-B",
                   bounds=[(0.0, u_max)] * len(u_start),
                   options={"maxiter": MAX_ITER, "maxcor": 20})
    return np.asarray(res.x, dtype=float), float(res.fun), int(res.nit)


def optimal_schedule(params, profile, *, horizon: float, starts: dict,
                     weights: EvalWeights | None = None, dt: float = 1e-3) -> OptimalResult:
    """The J_eval-optimal valve schedule for a known load (module docstring).

    Parameters
    ----------
    params : HSDParams
        The leg.
    profile : LoadProfile
        The known load (t s, W N, F N), over at least ``horizon``.
    horizon : float
        s (the J_eval horizon).
    starts : dict
        Name -> starting schedule: a command (V) or an array per sample (V), e.g. the
        best fixed command and each controller's u(t).
    weights : EvalWeights, optional
    dt : float
        Sample time, s (1 ms).

    Returns
    -------
    OptimalResult

    Raises
    ------
    ParameterError
        No start, or a horizon the profile does not cover.
    SolverError
        The re-simulation failed.
    """
    from hydraulics.simulate import simulate

    if not starts:
        raise ParameterError("the bound needs at least one starting schedule")
    w = EvalWeights() if weights is None else weights
    model = build_model(params, ModelOptions(valve_lag=True))
    n_total = int(round(horizon / dt))
    t = profile.t[0] + dt * np.arange(n_total + 1)
    if t[-1] > profile.t[-1] + 1e-9:
        raise ParameterError(f"the profile ends before the horizon {horizon:g} s")
    F_L = profile.W + np.interp(t, profile.t, profile.F)
    u_max = float(params.valve.u_max)
    x_start = equilibrium(model, W=float(F_L[0]), u=0.0)
    scale = w.scales(float(x_start[model.index("pA")]))
    t0 = time.perf_counter()
    results = {}
    for name, s in starts.items():
        arr = np.broadcast_to(np.asarray(s, dtype=float), (t.size,)) if np.ndim(s) == 0 \
            else np.asarray(s, dtype=float)
        x0 = x_start.copy()
        x0[model.index("u_eff")] = arr[0]
        u_opt, nit = _optimise_windows(
            model, cost=lambda n: _cost_function(model, n=n, dt=dt, weights=w), x0=x0,
            loads=F_L, u_start=arr[:n_total], scale=scale, u_max=u_max, dt=dt)
        full = _cost_function(model, n=n_total, dt=dt, weights=w) \
            if n_total <= int(round(WINDOW / dt)) else None
        if full is not None:
            x00 = x_start.copy()
            x00[model.index("u_eff")] = u_opt[0]
            J = float(full(u_opt, x00, F_L, scale)[0])
        else:
            J = float("nan")
        results[name] = (u_opt, J, nit)
    wall = time.perf_counter() - t0

    def resim(u):
        uu = np.append(u, u[-1])
        x0 = x_start.copy()
        x0[model.index("u_eff")] = uu[0]
        return simulate(model, profile=(t, F_L), u=uu, x0=x0)

    sims = {name: resim(r[0]) for name, r in results.items()}
    Js = {name: sim_j_eval(s, horizon=horizon, weights=w) for name, s in sims.items()}
    best = min(Js, key=Js.get)
    u_best, J_opt, nit = results[best]
    sim = sims[best]
    if not np.isfinite(Js[best]):
        raise SolverError("the optimal schedule's re-simulation gave a non-finite J_eval")
    return OptimalResult(u=np.append(u_best, u_best[-1]), J_optimizer=J_opt if np.isfinite(J_opt)
                         else Js[best], J_eval=Js[best], sim=sim, starts=Js, best_start=best,
                         wall_s=wall, iterations=nit)


def _platform_cost_function(plant, *, n: int, dt: float):
    """Compiled (U (4 n), x0, L (nF, n+1), scale (16,)) -> (J, dJ/dU) of a platform (cached).

    J is the legs' J_eval over n steps: each leg's stroke and its rate (leg kinematics),
    p_A and q_c, deviations from x0 over the scales (y, v, p_A, q_c per leg, leg-major).
    """
    key = ("optimal_platform_cost", int(n), float(dt))
    fun = plant.cache.get(key)
    if fun is not None:
        return fun
    acc, whole = _window(plant, n=n, dt=dt)
    nu = plant.nu
    U = ca.MX.sym("u", nu * n)
    x0 = ca.MX.sym("x0", plant.nx)
    L = ca.MX.sym("L", plant.nF, n + 1)
    sc = ca.MX.sym("scale", 4 * nu)
    X, _ = acc(x0, ca.reshape(U, nu, n), L[:, :-1], L[:, 1:])
    yv = plant.leg_motion.map(int(n))(X)
    yv0 = plant.leg_motion(x0)
    rows, refs = [], []
    for i in range(nu):
        pa, qc = plant.index(f"leg{i + 1}.pA"), plant.index(f"leg{i + 1}.qc")
        rows += [yv[i, :], yv[nu + i, :], X[pa, :], X[qc, :]]
        refs += [yv0[i], yv0[nu + i], x0[pa], x0[qc]]
    D = ca.vertcat(*rows) - ca.repmat(ca.vertcat(*refs), 1, n)
    J = ca.sumsqr(D / ca.repmat(sc, 1, n))
    fun = ca.Function("optimal_platform_cost", [U, x0, L, sc], [J, ca.gradient(J, U)],
                      ["u", "x0", "L", "scale"], ["J", "dJdu"])
    fun = compiled(fun) if whole else fun
    plant.cache[key] = fun
    return fun


@dataclass(frozen=True)
class PlatformOptimalResult:
    """The bound on a platform scenario: ``u`` (N, 4) V, the re-simulated ``run``
    (PlatformRun), ``J_eval`` of it, ``starts`` (start -> J_eval reached), ``best_start``,
    ``wall_s``."""

    u: np.ndarray
    run: object
    J_eval: float
    starts: dict = field(default_factory=dict)
    best_start: str = ""
    wall_s: float = 0.0


def optimal_platform_schedule(setup, *, case, t, starts: dict,
                              weights: EvalWeights | None = None) -> PlatformOptimalResult:
    """The J_eval-optimal four-valve schedule on the platform for the known load.

    As :func:`optimal_schedule` (single shooting on the simulator's step, L-BFGS-B on the
    box, windows of at most :data:`WINDOW` s with :data:`OVERLAP` s overlap, every start
    kept and the best re-simulated), on the platform plant of ``setup``
    (:func:`hydraulics.platform_sim.platform_setup`) with the legs' J_eval.

    Parameters
    ----------
    setup : hydraulics.platform_sim.PlatformSetup
    case : PlatformCase
    t : ndarray (N,)
        The 1 ms grid, s.
    starts : dict
        Name -> a command (V, all valves) or an (N, 4) schedule.
    weights : EvalWeights, optional
    """
    from controllers.platform_control import platform_j_eval
    from hydraulics.platform_sim import platform_result
    from hydraulics.simulate import integrate

    if not starts:
        raise ParameterError("the bound needs at least one starting schedule")
    w = EvalWeights() if weights is None else weights
    plant, L = setup.plant, np.asarray(setup.loads, dtype=float)
    dt = float(t[1] - t[0])
    n_total = t.size - 1
    nu = plant.nu
    u_max = float(plant.legs[0].params.valve.u_max)
    pA0 = np.array([setup.x0[plant.index(f"leg{i + 1}.pA")] for i in range(nu)])
    scale = np.concatenate([w.scales(float(p)) for p in pA0])
    t0 = time.perf_counter()
    results = {}
    for name, s0 in starts.items():
        a = np.asarray(s0, dtype=float)
        u0 = np.broadcast_to(a, (t.size, nu)).copy() if a.ndim < 2 else a.copy()
        u_opt = u0.copy()
        u_opt[:n_total], _ = _optimise_windows(
            plant, cost=lambda n: _platform_cost_function(plant, n=n, dt=dt), x0=setup.x0,
            loads=L, u_start=u0[:n_total], scale=scale, u_max=u_max, dt=dt)
        u_opt[-1] = u_opt[-2]
        results[name] = u_opt
    wall = time.perf_counter() - t0

    def resim(u):
        x0 = setup.x0.copy()
        for i in range(nu):
            x0[plant.index(f"leg{i + 1}.u_eff")] = u[0, i]
        x, w_s, solver = integrate(plant, t=t, x0=x0, u=u, loads=L, compile=True,
                                   monitor=setup.monitor)
        return platform_result(setup, case=case, t=t, x=x, u=u, damper="passive", wall=w_s,
                               solver=solver, dt=dt)

    span = float(t[-1] - t[0])
    runs = {name: resim(u) for name, u in results.items()}
    Js = {name: platform_j_eval(r, horizon=span, weights=w) for name, r in runs.items()}
    best = min(Js, key=Js.get)
    if not np.isfinite(Js[best]):
        raise SolverError("the optimal platform schedule's re-simulation gave a non-finite J_eval")
    return PlatformOptimalResult(u=results[best], run=runs[best], J_eval=Js[best], starts=Js,
                                 best_start=best, wall_s=wall)


__all__ = ["MAX_ITER", "OVERLAP", "WINDOW", "OptimalResult", "PlatformOptimalResult",
           "optimal_platform_schedule", "optimal_schedule"]
