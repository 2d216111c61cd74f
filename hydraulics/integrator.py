"""Implicit fixed-step integrator for the stiff hydraulic model, as CasADi functions.

Scheme: Alexander's 3-stage, order-3, L-stable, stiffly accurate SDIRK. Every stage
solves Y_i = x + h sum_j a_ij K_j with a simplified Newton method whose matrix
I - h gamma J (J the CasADi Jacobian at the start of the substep) is the same for
all three stages, so one factorisation per substep serves all Newton corrections.
The factorisation is an LU without pivoting written out symbolically, so CasADi
drops the structural zeros of J (a third fewer operations than the dense symbolic
inverse, ``linsolve="inv"``, which gives the same result to rounding). No pivoting
is safe here: in the scaled states I - h gamma J is diagonally similar to a matrix
with positive definite symmetric part (the model is dissipative: energy storage
times skew-symmetric coupling minus resistances), so every leading minor is > 0.
L-stability matters here: the tube-flow eigenvalue -(R_h + R)/L_h reaches
-7e4 s^-1 at 1 V (and -7e8 s^-1 at the leakage of a closed valve); an A-stable
but not L-stable scheme (trapezoidal, implicit midpoint) would let it ring.

Everything runs in scaled states x / state_scale (mm, 10 mm/s, MPa, 6 L/min ...),
so that one convergence test fits all states. The load is linear between output
samples; the valve command is constant over one output interval.

One output interval is a single CasADi function; the horizon is its ``mapaccum``.
For speed the interval function can be compiled to C with the system compiler
(:func:`hydraulics.build_cache.compiled`, cached on disk); if compilation fails the
CasADi VM is used. The interval functions of plants of :data:`STORE_MIN_STATES` states
or more are kept in the same cache (CasADi's own serialisation, under a hash of the
plant's right-hand side, the settings and this module's source), so that a new process
loads them instead of building them again.
"""

from __future__ import annotations

import time
from pathlib import Path

import casadi as ca
import numpy as np

from hydraulics import build_cache
from hydraulics.build_cache import compiled
from hydraulics.plant import Plant
from rbs_base.errors import ParameterError

_GAMMA = 0.4358665215084590
_B1 = -(6 * _GAMMA**2 - 16 * _GAMMA + 1) / 4
_B2 = (6 * _GAMMA**2 - 20 * _GAMMA + 5) / 4
SDIRK_A = ((_GAMMA, 0.0, 0.0), ((1 - _GAMMA) / 2, _GAMMA, 0.0), (_B1, _B2, _GAMMA))
SDIRK_C = (_GAMMA, (1 + _GAMMA) / 2, 1.0)


def _check_steps(dt: float, substeps: int, newton: int) -> None:
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"time step dt = {dt!r} s must be > 0")
    if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
        raise ParameterError(f"substeps = {substeps!r} must be an integer >= 1")
    if not (isinstance(newton, (int, np.integer)) and newton >= 1):
        raise ParameterError(f"newton = {newton!r} iterations must be an integer >= 1")


LINSOLVES = ("lu", "inv")


def _lu_solver(M: ca.SX, order=None):
    """Solve M z = b for SX b (a vector or a matrix of columns) by a symbolic LU of M
    without pivoting (module docstring).

    ``order`` eliminates the unknowns in that order (a symmetric permutation, which
    keeps the positive definite symmetric part): a plant's ``elimination_order``.
    """
    if order is not None:
        order = list(order)
        inner = _lu_solver(M[order, order])

        def solve_permuted(b):
            zp = inner(b[order, :])
            z = [None] * len(order)
            for k, i in enumerate(order):
                z[i] = zp[k, :]
            return ca.vertcat(*z)

        return solve_permuted
    n = M.shape[0]
    # elimination over the structural nonzeros only (with their fill-in): the operations a
    # dense loop would make on zeros simplify away in CasADi (0 * y = 0, x - 0 = x), so
    # the expressions are the same; the Python calls on zeros cost 90 % of a large
    # plant's build (the 35-state leveling plant: 10.5 s, most of it on zeros)
    rows, cols = M.sparsity().get_triplet()
    U = {(i, j): M.nz[k] for k, (i, j) in enumerate(zip(rows, cols, strict=True))}
    right = [sorted(j for (r, j) in U if r == i and j > i) for i in range(n)]
    below = [{r for (r, j) in U if j == i and r > i} for i in range(n)]
    L = {}
    for k in range(n):
        piv = U.get((k, k), ca.SX(0.0))
        for i in sorted(below[k]):
            lik = U[(i, k)] / piv
            L[(i, k)] = lik
            for j in right[k]:
                if (i, j) in U:
                    U[(i, j)] = U[(i, j)] - lik * U[(k, j)]
                else:  # fill-in
                    U[(i, j)] = -(lik * U[(k, j)])
                    if j > i:
                        right[i].append(j)
                    else:
                        below[j].add(i)
        right[k + 1:] = [sorted(r) for r in right[k + 1:]]
    lower = [[k for k in range(i) if (i, k) in L] for i in range(n)]

    def solve(b):
        y = [b[i, :] for i in range(n)]
        for i in range(n):
            for k in lower[i]:
                y[i] = y[i] - L[(i, k)] * y[k]
        z = [None] * n
        for i in reversed(range(n)):
            acc = y[i]
            for j in right[i]:
                acc = acc - U[(i, j)] * z[j]
            z[i] = acc / U.get((i, i), ca.SX(0.0))
        return ca.vertcat(*z)

    return solve


def interval_function(model: Plant, *, dt: float | None, substeps: int = 2,
                      newton: int = 3, linsolve: str = "lu",
                      track_min: bool = False, full_newton: bool = False) -> ca.Function:
    """One output interval of length ``dt`` as a CasADi function.

    Parameters
    ----------
    model : Plant
        Any plant (:mod:`hydraulics.plant`); the one-leg :class:`~hydraulics.model.HSDModel`.
    dt : float or None
        Output interval, s. None: the interval is a last input ``dt`` (s, > 0), so that
        one function (one compile) serves every interval length; the same numbers as the
        function of a fixed ``dt`` to rounding (CasADi folds a few operations on a
        constant step: the last bit of 2 in 4800 steps in a test).
    substeps : int
        SDIRK steps per interval (step h = dt / substeps).
    newton : int
        Simplified-Newton iterations per stage.
    linsolve : {"lu", "inv"}
        Newton linear solve: symbolic LU without pivoting (default) or the dense
        symbolic inverse (the original implementation; same result to rounding).
    track_min : bool
        Add a third output ``pmin`` (one per ``model.pressure_index``, the chamber
        pressures p_A, p_B of each leg): the smallest pressures (Pa gauge) over
        every stage value and substep end of the interval, for the cavitation guard
        between output samples.
    full_newton : bool
        Re-evaluate and factor the Jacobian at every Newton iterate (full Newton) instead
        of once per substep: about twice the operations, but it converges where the
        simplified iteration diverges (a valve shut on fast flow within a step of
        several ms, the MPC's prediction; ``docs/control.md``).

    Returns
    -------
    casadi.Function
        ``(x0, u, F0, F1) -> (x1, corr)``: states (SI) at the start and end of the
        interval, the inputs u (``model.input_names``, V, constant over the interval),
        the loads at both ends (``model.load_names``, N, linear in
        between); ``corr`` is the largest last Newton correction of the interval in
        scaled units (a convergence measure: small when the iteration converged).
        With ``track_min``: ``(x1, corr, pmin)``; with ``dt`` None the inputs are
        ``(x0, u, F0, F1, dt)``.
    """
    _check_steps(1.0 if dt is None else dt, substeps, newton)
    if linsolve not in LINSOLVES:
        raise ParameterError(f"linsolve = {linsolve!r} is not one of {LINSOLVES}")
    key = ("interval", None if dt is None else float(dt), int(substeps), int(newton))
    if linsolve != "lu" or track_min:
        key = key + (linsolve, bool(track_min))
    if full_newton:
        key = key + ("full_newton",)
    return _cached(model, key, lambda: _build_interval(
        model, dt=dt, substeps=substeps, newton=newton, linsolve=linsolve,
        track_min=track_min, full_newton=full_newton))


def _cached(model: Plant, key, build) -> ca.Function:
    """The function of ``key``: from the plant's cache, else from the disk store (large
    plants, :data:`STORE_MIN_STATES`), else ``build()`` (and kept in both)."""
    if key in model.cache:
        return model.cache[key]
    stored = _stored_path(model, key)
    if stored is None:
        fun = model.cache[key] = _timed_build(model, key, build)
        return fun
    fun = build_cache.load(stored)
    if fun is None:
        with build_cache.building(stored):
            fun = build_cache.load(stored)    # built by another process meanwhile
            if fun is None:
                fun = _timed_build(model, key, build)
                build_cache.store(fun, stored)
    model.cache[key] = fun
    return fun


def _timed_build(model: Plant, key, build) -> ca.Function:
    """``build()``, announced when it is expected to take long and its time learnt, for
    the symbolic builds of this module; other keys (a compiled or mapped function of them)
    build what announces itself."""
    if key[0] not in ("interval", "step_sensitivity"):
        return build()
    units = build_units(model, key)
    what = f"building {key[0].replace('_', ' ')} functions of a {model.nx}-state plant"
    build_cache.announce("sx", units, what)
    t0 = time.perf_counter()
    fun = build()
    build_cache.learn("sx", units, time.perf_counter() - t0, what)
    return fun


def build_units(model: Plant, key) -> float:
    """The size of building the function of ``key`` (an :func:`interval_function` or
    :func:`step_sensitivity` key), in the units of ``build_cache.DEFAULT_RATES["sx"]``.

    A unit is one symbolic LU factorisation of a 22-state plant; a Newton iteration on a
    factorisation already made counts 0.17, and the size grows as (nx / 22)^2.8. Fitted to
    the builds of the 22-, 30- and 35-state plants (0.4-4 s) within about 40 %.
    """
    if key[0] == "step_sensitivity":
        newton = int(key[2])
        units = 3 * newton * 1.17 + 6      # the full-Newton step, then two per stage
    else:
        substeps, newton = int(key[2]), int(key[3])
        per_step = 3 * newton * 1.17 if "full_newton" in key else 1 + 0.17 * 3 * newton
        units = substeps * per_step
    return units * (model.nx / 22.0) ** 2.8


#: Plants of at least this many states keep their built interval and sensitivity functions
#: on disk (the platform's take 0.4-4 s to build, 0.2 s to load); smaller ones build in
#: well under 0.1 s.
STORE_MIN_STATES = 20


def _stored_path(model: Plant, key) -> Path | None:
    """Where the interval function of ``key`` is kept, or None (too small a plant)."""
    if model.nx < STORE_MIN_STATES:
        return None
    try:
        text = "|".join([model.f.serialize(), repr(key), repr(model.elimination_order),
                         np.asarray(model.state_scale).tobytes().hex(), ca.__version__,
                         Path(__file__).read_text()])
    except (OSError, RuntimeError):
        return None
    return build_cache.stored_path(text, prefix="interval")


def _sdirk_step(model: Plant, z, u, load_at, *, h: float, newton: int, solve, full_newton: bool):
    """One SDIRK3 step of h in scaled states z: ``(z1, [(Y_i, F_i)], corr)``.

    ``load_at(c)`` is the load at the step's fraction c; ``solve`` the Newton solve with the
    matrix at the step's start; with ``full_newton`` the matrix is re-evaluated and factored
    at every later iterate. The stages' values and loads are returned for the sensitivities
    (:func:`step_sensitivity`); corr is the largest last Newton correction (scaled).
    """
    s = ca.DM(model.state_scale)
    I = ca.SX.eye(model.nx)

    def fs(zi, F):
        return model.f(zi * s, u, F) / s

    Ks, stages = [], []
    Y = z
    corr = ca.SX(0.0)
    for i in range(3):
        Fi = load_at(SDIRK_C[i])
        base = z
        for j in range(i):
            base = base + h * SDIRK_A[i][j] * Ks[j]
        for it in range(newton):
            G = Y - base - h * _GAMMA * fs(Y, Fi)
            if full_newton and (i > 0 or it > 0):
                Jy = ca.diag(1.0 / s) @ model.jac_x(Y * s, u, Fi) @ ca.diag(s)
                dY = _lu_solver(I - h * _GAMMA * Jy, model.elimination_order)(G)
            else:
                dY = solve(G)
            Y = Y - dY
        corr = ca.fmax(corr, ca.norm_inf(dY))
        stages.append((Y, Fi))
        # Stage slope from the stage equation, not a new f call: stabler when stiff.
        Ks.append((Y - base) / (h * _GAMMA))
    return Y, stages, corr


def _build_interval(model: Plant, *, dt, substeps, newton, linsolve, track_min,
                    full_newton) -> ca.Function:
    """The SX interval function of :func:`interval_function` (its docstring)."""
    nx = model.nx
    s = ca.DM(model.state_scale)
    x0 = ca.SX.sym("x0", nx)
    u = ca.SX.sym("u", model.nu)
    F0 = ca.SX.sym("F0", model.nF)
    F1 = ca.SX.sym("F1", model.nF)
    step = [] if dt is not None else [ca.SX.sym("dt")]
    h = (dt if dt is not None else step[0]) / substeps
    I = ca.SX.eye(nx)
    xi = x0 / s
    corr = ca.SX(0.0)
    # every chamber pressure of the plant, for the cavitation guard
    pidx = list(model.pressure_index)
    pmin = [x0[i] for i in pidx]
    for k in range(substeps):
        Fa = F0 + (F1 - F0) * (k / substeps)
        J = model.jac_x(xi * s, u, Fa)
        Js = ca.diag(1.0 / s) @ J @ ca.diag(s)
        if linsolve == "inv":
            Minv = ca.inv(I - h * _GAMMA * Js)

            def solve(G, Minv=Minv):
                return Minv @ G
        else:
            solve = _lu_solver(I - h * _GAMMA * Js, model.elimination_order)

        def load_at(c, k=k):
            return F0 + (F1 - F0) * ((k + c) / substeps)

        xi, stages, c_k = _sdirk_step(model, xi, u, load_at, h=h, newton=newton, solve=solve,
                                      full_newton=full_newton)
        corr = ca.fmax(corr, c_k)
        if track_min:
            for Y, _F in stages:
                pmin = [ca.fmin(pm, Y[i] * s[i]) for pm, i in zip(pmin, pidx, strict=True)]
    # common subexpressions merged with several legs (9 % fewer operations on the
    # platform; the same operations, so the same results); one leg as before
    opts = {"cse": True} if len(model.legs) > 1 else {}
    names = ["x0", "u", "F0", "F1"] + (["dt"] if step else [])
    if track_min:
        return ca.Function("hsd_interval_tracked", [x0, u, F0, F1, *step],
                           [xi * s, corr, ca.vertcat(*pmin)],
                           names, ["x1", "corr", "pmin"], opts)
    return ca.Function("hsd_interval", [x0, u, F0, F1, *step], [xi * s, corr],
                       names, ["x1", "corr"], opts)


def step_sensitivity(model: Plant, *, h: float | None = None, newton: int = 2,
                     load_map: np.ndarray | None = None) -> ca.Function:
    """One full-Newton SDIRK3 step with its first-order sensitivities (cached).

    ``(x, u, F0, F1) -> (x1, A, B, G)`` for a step of ``h`` s, or with ``h=None``
    ``(x, u, F0, F1, h) -> (x1, A, B, G)``, the step (s) an input: one function (one build,
    one compile) for every step of a prediction grid. x1 as :func:`interval_function` with
    ``full_newton`` (one substep), A = dx1/dx, B = dx1/du (``model.input_names``) and
    G = dx1/dd for a load offset F + load_map d on both ends (load_map (nF, nd), default
    the identity). The sensitivities are the implicit function theorem's at the stages'
    final values: for each stage (I - h gamma J_i) dY_i = dbase_i + h gamma (f_u du +
    f_F dF), with J_i, f_u, f_F evaluated at Y_i. That is the sensitivity of the exact
    step; differentiating the Newton iterates instead would carry the Jacobian's own
    derivatives (second derivatives of f) into the expression: on the leg 24 565
    operations per step against 3 231, for the same first-order result where the
    iteration has converged.
    """
    L = np.eye(model.nF) if load_map is None else np.asarray(load_map, dtype=float)
    if L.ndim != 2 or L.shape[0] != model.nF:
        raise ParameterError(f"load_map has shape {L.shape}; it must be ({model.nF}, nd)")
    _check_steps(1.0 if h is None else h, 1, newton)
    key = ("step_sensitivity", "h", int(newton), L.tobytes(), L.shape)
    var = _cached(model, key, lambda: _build_step_sensitivity(model, newton=newton, L=L))
    if h is None:
        return var
    x, u = ca.MX.sym("x", model.nx), ca.MX.sym("u", model.nu)
    F0, F1 = ca.MX.sym("F0", model.nF), ca.MX.sym("F1", model.nF)
    return ca.Function("hsd_step_sensitivity_fixed", [x, u, F0, F1], var(x, u, F0, F1, float(h)),
                       ["x", "u", "F0", "F1"], ["x1", "A", "B", "G"])


def _build_step_sensitivity(model: Plant, *, newton: int, L: np.ndarray) -> ca.Function:
    """The SX function of :func:`step_sensitivity` with the step an input (its docstring)."""
    nx, nu, nd = model.nx, model.nu, L.shape[1]
    s = ca.DM(model.state_scale)
    Sinv = ca.diag(1.0 / s)
    I = ca.SX.eye(nx)
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    F0, F1 = ca.SX.sym("F0", model.nF), ca.SX.sym("F1", model.nF)
    h = ca.SX.sym("h")
    z = x / s
    J0 = Sinv @ model.jac_x(x, u, F0) @ ca.diag(s)
    solve0 = _lu_solver(I - h * _GAMMA * J0, model.elimination_order)
    z1, stages, _ = _sdirk_step(model, z, u, lambda c: F0 + (F1 - F0) * c, h=h,
                                newton=newton, solve=solve0, full_newton=True)
    # columns: d/dz0 (nx), d/du (nu), d/dd (nd), in scaled states
    E0 = ca.horzcat(ca.SX.eye(nx), ca.SX.zeros(nx, nu + nd))
    dK = []
    dY = None
    for i, (Y, Fi) in enumerate(stages):
        Ji = Sinv @ model.jac_x(Y * s, u, Fi) @ ca.diag(s)
        fp = ca.horzcat(ca.SX.zeros(nx, nx), Sinv @ model.jac_u(Y * s, u, Fi),
                        Sinv @ model.jac_F(Y * s, u, Fi) @ ca.DM(L))
        dbase = E0
        for j in range(i):
            dbase = dbase + h * SDIRK_A[i][j] * dK[j]
        dY = _lu_solver(I - h * _GAMMA * Ji, model.elimination_order)(dbase + h * _GAMMA * fp)
        dK.append((dY - dbase) / (h * _GAMMA))
    S = ca.diag(s)
    A = S @ dY[:, :nx] @ Sinv
    B = S @ dY[:, nx:nx + nu]
    G = S @ dY[:, nx + nu:]
    opts = {"cse": True}
    return ca.Function("hsd_step_sensitivity", [x, u, F0, F1, h],
                       [z1 * s, ca.densify(A), ca.densify(B), ca.densify(G)],
                       ["x", "u", "F0", "F1", "h"], ["x1", "A", "B", "G"], opts)


def step_function(model: Plant, dt: float, substeps: int = 2, *, newton: int = 2,
                  compile: bool = False) -> ca.Function:
    """One sample step for closed loops: ``(x, u, F_L) -> x_next``.

    Parameters
    ----------
    model : Plant
    dt : float
        Sample time, s.
    substeps : int
        SDIRK steps per sample.
    newton : int
        Simplified-Newton iterations per stage.
    compile : bool
        Compile to C (cached) when a compiler is available.

    Returns
    -------
    casadi.Function
        ``(x, u, F_L) -> x_next``, SI; u (V) and F_L (N) held over the sample.
    """
    f = interval_function(model, dt=dt, substeps=substeps, newton=newton)
    x, u, F = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu), ca.SX.sym("F_L", model.nF)
    step = ca.Function("hsd_step", [x, u, F], [f(x, u, F, F)[0]], ["x", "u", "F_L"], ["x_next"])
    return compiled(step) if compile else step
