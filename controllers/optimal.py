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

Each start's optimised schedule is kept in the compile cache
(:func:`hydraulics.build_cache.store_arrays`), named by a hash of everything it depends
on: the plant's step (its generated C), the start, the state, the loads, the scales, the
settings, this module's source and SciPy's version. The same optimisation asked again
(another comparison on the same load, a rerun) is read back instead of solved; the
re-simulation and the J_eval reported are computed every time.

Why not collocation with ipopt: measured on the 1 kN pulse (2 s), Radau collocation
with ipopt took 15-46 s per 1 s pulse; this transcription takes 4-8 s per start
(``docs/control.md``) and reaches the same value.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from controllers.evaluation import EvalWeights, sim_j_eval
from hydraulics.build_cache import compiled
from hydraulics.integrator import interval_function
from hydraulics.model import ModelOptions, build_model, equilibrium
from rbs_base.errors import ParameterError, SolverError

#: This module's source: part of the name of every stored schedule (module docstring).
_SOURCE = Path(__file__).read_text()
#: Longest window of one optimisation, s.
WINDOW = 5.0
#: Overlap of consecutive windows, s.
OVERLAP = 0.5
#: L-BFGS-B iteration limit per start.
MAX_ITER = 400


@dataclass(frozen=True)
class OptimalResult:
    """The bound on one scenario, on any plant.

    Attributes
    ----------
    u : ndarray (N,) or (N, nu)
        Command per output sample, V (one column per valve on a plant with several; the
        last sample repeats the one before).
    J_optimizer : float
        J_eval the optimiser found (its own trajectory; NaN for a horizon of several
        windows).
    J_eval : float
        J_eval of the schedule re-simulated (the reported value).
    run : object
        That re-simulation: a :class:`hydraulics.simulate.SimResult` on one leg, a
        :class:`hydraulics.platform_sim.PlatformRun` on the platform.
    starts : dict
        Start name -> J_eval of its optimised schedule re-simulated (NaN: it did not
        re-simulate).
    best_start : str
    wall_s : float
        Optimisation wall time, s (compilation excluded; a stored start's: reading it).
    iterations : int
        L-BFGS-B iterations of the kept start.
    failed_starts : dict
        Start name -> why its optimised schedule did not re-simulate (the solver's
        message); such a start is left out and the bound kept from the others.
    stored_starts : tuple of str
        The starts whose optimised schedule was read from the cache (module docstring).
    """

    u: np.ndarray
    J_optimizer: float
    J_eval: float
    run: object
    starts: dict = field(default_factory=dict)
    best_start: str = ""
    wall_s: float = 0.0
    iterations: int = 0
    failed_starts: dict = field(default_factory=dict)
    stored_starts: tuple = ()

    @property
    def sim(self):
        """The re-simulation (the one-leg name of :attr:`run`)."""
        return self.run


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


def _leg_state(plant, i: int, name: str) -> int:
    """Index of leg i's state ``name`` (``pA``, ``qc``) in the plant's state vector."""
    sl = plant.leg_slices[i]
    local = [n.split(".")[-1] for n in plant.state_names[sl]]
    return sl.start + local.index(name)


def judged_signals(plant) -> ca.Function:
    """``x -> s``: the J_eval signals of every leg, leg-major (each leg's stroke and rate
    from the leg kinematics, its p_A and its line flow q_c; SI). On the one-leg plant the
    stroke and rate are the states y and v."""
    key = ("judged_signals",)
    fun = plant.cache.get(key)
    if fun is None:
        x = ca.SX.sym("x", plant.nx)
        yv = plant.leg_motion(x)
        nl = len(plant.leg_slices)
        rows = []
        for i in range(nl):
            rows += [yv[i], yv[nl + i], x[_leg_state(plant, i, "pA")],
                     x[_leg_state(plant, i, "qc")]]
        fun = plant.cache[key] = ca.Function("judged", [x], [ca.vertcat(*rows)], ["x"], ["s"])
    return fun


def _cost_function(plant, *, n: int, dt: float):
    """(U (nu n), x0, L (nF, n+1), scale (4 n_legs,)) -> (J, dJ/dU) over n steps (cached).

    J is the legs' J_eval: the judged signals' deviations from x0's over the scales
    (:func:`judged_signals`; y, v, p_A, q_c per leg, leg-major); compiled whole on a
    small plant (:data:`WHOLE_WINDOW_MAX_STATES`).
    """
    key = ("optimal_cost", int(n), float(dt))
    fun = plant.cache.get(key)
    if fun is not None:
        return fun
    acc, whole = _window(plant, n=n, dt=dt)
    judged = judged_signals(plant)
    nu = plant.nu
    U = ca.MX.sym("u", nu * n)
    x0 = ca.MX.sym("x0", plant.nx)
    L = ca.MX.sym("L", plant.nF, n + 1)
    sc = ca.MX.sym("scale", judged.size1_out(0))
    X, _ = acc(x0, ca.reshape(U, nu, n), L[:, :-1], L[:, 1:])
    D = judged.map(int(n))(X) - ca.repmat(judged(x0), 1, n)
    J = ca.sumsqr(D / ca.repmat(sc, 1, n))  # the k = 0 sample has no deviation
    fun = ca.Function("optimal_cost", [U, x0, L, sc], [J, ca.gradient(J, U)],
                      ["u", "x0", "L", "scale"], ["J", "dJdu"])
    fun = compiled(fun) if whole else fun
    plant.cache[key] = fun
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


def _stored_path(plant, *, dt: float, x0, loads, u_start, scale, u_max: float):
    """Where one start's optimised schedule is kept (module docstring)."""
    import hashlib

    import scipy

    from hydraulics.build_cache import cache_dir, digest

    h = hashlib.sha1()
    step = interval_function(plant, dt=dt, substeps=2, newton=2)
    settings = (digest(step), tuple(plant.state_names), float(dt), float(u_max), WINDOW,
                OVERLAP, MAX_ITER, scipy.__version__, np.__version__)
    h.update(repr(settings).encode())
    h.update(_SOURCE.encode())
    for a in (x0, loads, u_start, scale):
        a = np.ascontiguousarray(a, dtype=float)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return cache_dir() / f"bound_{h.hexdigest()[:20]}.npz"


def _optimised(plant, *, x0, loads, u_start, scale, u_max: float, dt: float):
    """:func:`_optimise_windows` from one start, read from the cache when it was solved
    before: (u, iterations, whether it was read)."""
    from hydraulics.build_cache import load_arrays, store_arrays

    path = _stored_path(plant, dt=dt, x0=x0, loads=loads, u_start=u_start, scale=scale,
                        u_max=u_max)
    hit = load_arrays(path)
    if hit is not None and hit["u"].shape == np.shape(u_start):
        return hit["u"], int(hit["iterations"]), True
    u_opt, nit = _optimise_windows(
        plant, cost=lambda n: _cost_function(plant, n=n, dt=dt), x0=x0, loads=loads,
        u_start=u_start, scale=scale, u_max=u_max, dt=dt)
    store_arrays(path, u=u_opt, iterations=np.array(nit))
    return u_opt, nit, False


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


def _with_spool(plant, x, u) -> np.ndarray:
    """x with each leg's spool (``u_eff``, where the plant has one) at the command u (V)."""
    x = np.asarray(x, dtype=float).copy()
    for i, ui in enumerate(np.broadcast_to(np.asarray(u, dtype=float), (plant.nu,))):
        local = [n.split(".")[-1] for n in plant.state_names[plant.leg_slices[i]]]
        if "u_eff" in local:
            x[_leg_state(plant, i, "u_eff")] = ui
    return x


def _start_schedule(start, *, n: int, nu: int) -> np.ndarray:
    """A start as an (n, nu) schedule, V: a command for every valve and sample, or a
    schedule cut to n samples (a shorter one held at its last command)."""
    a = np.asarray(start, dtype=float)
    if a.ndim == 0:
        return np.full((n, nu), float(a))
    a = a.reshape(a.shape[0], -1)[:n]
    if a.shape[0] < n:
        a = np.vstack([a, np.repeat(a[-1:], n - a.shape[0], axis=0)])
    return np.broadcast_to(a, (n, nu)).copy()


def optimal_bound(plant, *, t, loads, x_start, starts: dict, scale, resim,
                  j_eval) -> OptimalResult:
    """The J_eval-optimal valve schedule on any plant for a known load: the one bound.

    Single shooting on the simulator's step, L-BFGS-B on the box [0, u_max] per valve
    and sample, windows of at most :data:`WINDOW` s overlapping by :data:`OVERLAP` s
    (module docstring), from every start; each start's schedule is re-simulated and the
    one with the least J_eval kept; a start whose schedule fails to re-simulate (the
    integrator's rescue levels exhausted, cavitation) is left out and named in
    ``failed_starts``. :func:`optimal_schedule` (one leg) and
    :func:`optimal_platform_schedule` are this on their plants.

    Parameters
    ----------
    plant : hydraulics.plant.Plant
        Any plant with legs (its J_eval signals: :func:`judged_signals`).
    t : ndarray (N,)
        The sample grid, s (uniform).
    loads : ndarray (N,) or (N, nF)
        The known load at each sample (``plant.load_names``), linear between.
    x_start : ndarray (nx,)
        The state at t[0] (each start's spool is put at its first command).
    starts : dict
        Name -> a command (V, every valve) or a schedule (N,) or (N, nu), V.
    scale : ndarray (4 n_legs,)
        The J_eval scales of the judged signals (:class:`EvalWeights`).
    resim : callable
        ``resim(u (N, nu), x0) -> run``: the schedule re-simulated from x0.
    j_eval : callable
        ``j_eval(run) -> float``: the J_eval reported.

    Returns
    -------
    OptimalResult
        ``u`` (N,) on a one-valve plant, else (N, nu).

    Raises
    ------
    ParameterError
        No start.
    SolverError
        No start's schedule re-simulates to a finite J_eval.
    """
    if not starts:
        raise ParameterError("the bound needs at least one starting schedule")
    dt = float(t[1] - t[0])
    n_total, nu = t.size - 1, plant.nu
    L = np.asarray(loads, dtype=float).reshape(t.size, -1)
    u_max = float(plant.legs[0].params.valve.u_max)
    win = int(round(WINDOW / dt))
    t0 = time.perf_counter()
    results, stored = {}, []
    for name, s0 in starts.items():
        u0 = _start_schedule(s0, n=t.size, nu=nu)
        u_opt, nit, was_stored = _optimised(
            plant, x0=_with_spool(plant, x_start, u0[0]), loads=L, u_start=u0[:n_total],
            scale=np.asarray(scale, dtype=float), u_max=u_max, dt=dt)
        if was_stored:
            stored.append(name)
        J = float("nan")
        if n_total <= win:
            full = _cost_function(plant, n=n_total, dt=dt)
            J = float(full(u_opt.ravel(), _with_spool(plant, x_start, u_opt[0]), L.T,
                           scale)[0])
        results[name] = (np.vstack([u_opt, u_opt[-1:]]), J, nit)
    wall = time.perf_counter() - t0
    runs, Js, failed = {}, {}, {}
    for name, r in results.items():
        try:
            runs[name] = resim(r[0], _with_spool(plant, x_start, r[0][0]))
            Js[name] = float(j_eval(runs[name]))
        except SolverError as exc:
            failed[name], Js[name] = str(exc), float("nan")
    kept = {name: J for name, J in Js.items() if np.isfinite(J)}
    if not kept:
        why = "; ".join(f"{n}: {m}" for n, m in failed.items()) or "non-finite J_eval"
        raise SolverError(f"no start's optimal schedule re-simulates ({why})")
    best = min(kept, key=kept.get)
    u_best, J_opt, nit = results[best]
    return OptimalResult(u=u_best[:, 0] if nu == 1 else u_best,
                         J_optimizer=J_opt if np.isfinite(J_opt) else Js[best],
                         J_eval=Js[best], run=runs[best], starts=Js, best_start=best,
                         wall_s=wall, iterations=nit, failed_starts=failed,
                         stored_starts=tuple(stored))


def optimal_schedule(params, profile, *, horizon: float, starts: dict,
                     weights: EvalWeights | None = None, dt: float = 1e-3) -> OptimalResult:
    """The J_eval-optimal valve schedule of one leg for a known load: :func:`optimal_bound`
    on the one-leg plant with its spool lag.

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
        ``run`` (also ``sim``): the re-simulation, a SimResult.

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
    x_start = equilibrium(model, W=float(F_L[0]), u=0.0)
    return optimal_bound(
        model, t=t, loads=F_L, x_start=x_start, starts=starts,
        scale=w.scales(float(x_start[model.index("pA")])),
        resim=lambda u, x0: simulate(model, profile=(t, F_L), u=u[:, 0], x0=x0),
        j_eval=lambda s: sim_j_eval(s, horizon=horizon, weights=w))


def optimal_platform_schedule(setup, *, case, t, starts: dict,
                              weights: EvalWeights | None = None) -> OptimalResult:
    """The J_eval-optimal four-valve schedule on the platform for the known load:
    :func:`optimal_bound` on the platform plant of ``setup``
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

    Returns
    -------
    OptimalResult
        ``u`` (N, 4); ``run``: the re-simulation, a PlatformRun.
    """
    from controllers.platform_control import platform_j_eval
    from hydraulics.platform_sim import platform_result
    from hydraulics.simulate import integrate

    w = EvalWeights() if weights is None else weights
    plant, L = setup.plant, np.asarray(setup.loads, dtype=float)
    dt = float(t[1] - t[0])
    pA0 = [setup.x0[_leg_state(plant, i, "pA")] for i in range(plant.nu)]
    span = float(t[-1] - t[0])

    def resim(u, x0):
        x, w_s, solver = integrate(plant, t=t, x0=x0, u=u, loads=L, compile=True,
                                   monitor=setup.monitor)
        return platform_result(setup, case=case, t=t, x=x, u=u, damper="passive", wall=w_s,
                               solver=solver, dt=dt)

    return optimal_bound(
        plant, t=t, loads=L, x_start=setup.x0, starts=starts,
        scale=np.concatenate([w.scales(float(p)) for p in pA0]), resim=resim,
        j_eval=lambda r: platform_j_eval(r, horizon=span, weights=w))


__all__ = ["MAX_ITER", "OVERLAP", "WINDOW", "OptimalResult", "judged_signals", "optimal_bound",
           "optimal_platform_schedule", "optimal_schedule"]
