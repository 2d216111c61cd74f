"""One closed-loop driver for any plant and any sampled controller: :func:`run_closed_loop`.

What runs each sample k (t_k = t_0 + k T_p):

1. measure: the controller's measured states ``y = x(t_k)[measurements]`` (SI) and its
   sensor noise ``n_k`` (drawn beforehand from the controller's ``noise(n, seed)``);
2. the controller turns (y_m, its state, the planned load over its preview) into the
   plant input u_k (one command per valve);
3. u_k is held over [t_k, t_k+1] (ZOH) and the plant is stepped with the load linear
   between samples and the L-stable SDIRK3 of :mod:`hydraulics.integrator`, as
   :func:`hydraulics.simulate.simulate` does; a sample whose Newton iteration did not
   converge is redone at once with :data:`RETRY_SUBSTEPS` x the substeps and
   :data:`RETRY_NEWTON` more iterations (:func:`retry_step`, a CasADi switch inside the
   compiled horizon), so no sample forces a re-run of the whole horizon.

A :class:`~controllers.base.CasadiController` runs inside one CasADi function whose
horizon is chained from cached ``mapaccum`` pieces (:mod:`hydraulics.horizon`),
compiled to C; a :class:`~controllers.base.PythonController` is called from Python
between compiled plant steps. Both give the same :class:`LoopRun`.
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from controllers.base import CasadiController, PythonController, SampledController
from hydraulics.build_cache import compiled, worth_compiling
from hydraulics.horizon import CHUNK, map_rows, piece_function, run_horizon
from hydraulics.integrator import interval_function
from hydraulics.model import ModelOptions, build_model, precharge_check
from hydraulics.simulate import (
    AUTO_COMPILE_STEPS,
    NEWTON_TOL,
    SimResult,
    check_cavitation,
    compute_metrics,
    profile_arrays,
    time_grid,
)
from rbs_base.errors import ParameterError, SolverError

#: Substep factor of the in-loop retry of a non-converged plant step (:func:`retry_step`;
#: with the default 1 substep the retry runs 16 substeps of T_p / 16).
RETRY_SUBSTEPS = 16
#: Extra Newton iterations per stage of that retry. The retried samples are those where
#: the valve resistance jumps within a substep (an ideal valve, tau = 0, or a lag much
#: shorter than T_p): the simplified Newton keeps the Jacobian of the substep's start,
#: whose orifice slope dp/dq ~ 2|q|/G(u)^2 at the old flow is far from that at the new
#: quasi-static flow of a closing valve, so it converges only linearly
#: (``docs/design-notes/lqg.md`` has the measurements behind 16 and 12).
RETRY_NEWTON = 12


@dataclass(frozen=True)
class LoopRun:
    """One closed-loop run (SI unless a name says otherwise).

    Attributes
    ----------
    sim : hydraulics.simulate.SimResult
        The plant run (states, outputs, the plant input in ``sim.u``, metrics).
    u : ndarray (N, nu)
        Plant input at every sample (``plant.input_names``), held to the next sample.
    log : dict of str to ndarray (N,)
        The controller's logged values (``ControllerStep.log_names``).
    log_units : dict
        Their units.
    controller : str
        The controller's name.
    seed : int
        Seed of the sensor noise.
    settings : dict
        Loop settings (T_p, substeps, newton, compiled, noise, path).
    step_time_s : ndarray or None
        Wall time of each controller call, s (the Python path only).
    """

    sim: SimResult
    u: np.ndarray
    log: dict
    log_units: dict
    controller: str
    seed: int
    settings: dict
    step_time_s: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Scenario:
    """What a closed-loop run is given, on any plant (arrays shaped (time, channel)).

    Attributes
    ----------
    t : ndarray (N,)
        The controller's sample grid, s.
    loads : ndarray (N, nF)
        The plant's load channels at each sample (``plant.load_names``), linear between.
    x0 : ndarray (nx,)
        The plant's state at t[0], SI.
    plan : ndarray (N, nF), optional
        The load the controller's preview sees (default ``loads``: the plan executed
        exactly).
    monitor : callable, optional
        ``monitor(t, x)`` on the finished run, raising the physical error it finds (the
        platform's tipping check).
    """

    t: np.ndarray
    loads: np.ndarray
    x0: np.ndarray
    plan: np.ndarray | None = None
    monitor: object = None


@dataclass(frozen=True, eq=False)
class LoopTrace:
    """The closed loop on a scenario, before any plant-specific result is made of it.

    Attributes
    ----------
    x : ndarray (N, nx)
        States, SI.
    u : ndarray (N, nu)
        Plant input at every sample, held to the next.
    corr : ndarray (N - 1,)
        Largest last Newton correction per sample (scaled units).
    retried : ndarray (N - 1,) of bool
        Samples the in-loop retry took.
    wall : float
        Wall time of the plant (Python path) or of the whole loop (CasADi path), s.
    step_time_s : ndarray (N,) or None
        Each controller call's wall time, s (Python path).
    log, log_units : dict
        The controller's logged values and units (CasADi path).
    path : str
        ``"casadi"`` or ``"python"``.
    compiled : bool
        Whether the loop (or the plant step) ran compiled.
    """

    x: np.ndarray
    u: np.ndarray
    corr: np.ndarray
    retried: np.ndarray
    wall: float
    step_time_s: np.ndarray | None
    log: dict
    log_units: dict
    path: str
    compiled: bool


def plant_for(controller: SampledController, params=None, options: ModelOptions | None = None):
    """The one-leg plant a controller runs on: ``options`` with its ``plant_options``.

    Parameters
    ----------
    controller : SampledController
    params : HSDParams, optional
    options : ModelOptions, optional

    Returns
    -------
    hydraulics.model.HSDModel
    """
    options = ModelOptions() if options is None else options
    return build_model(params, replace(options, **dict(controller.plant_options)))


def controller_step_times(controller: CasadiController, sim, *, max_steps: int = 20000
                          ) -> np.ndarray:
    """Wall time of each step of a CasADi controller, replayed on a run, s (one core).

    The controller's step function, compiled to C as the driver runs it, is called once
    per sample of ``sim`` (at most ``max_steps``) on that run's measured states (no
    noise) and its own state, through CasADi's numeric buffers; each call is timed
    with ``time.perf_counter_ns``. It is the controller's compute time alone (the plant
    step is not included), what a real-time target would have to run every T_p.

    Parameters
    ----------
    controller : CasadiController
    sim : hydraulics.simulate.SimResult
        A run on the controller's plant (its params and options).
    max_steps : int
        Most samples timed.

    Returns
    -------
    ndarray (n,)
        s per step.
    """
    plant = build_model(sim.params, sim.options)
    step = controller.casadi_step(plant, sim.x[0])
    fun = compiled(step.function)
    midx = [plant.index(m) for m in controller.measurements]
    n = min(int(max_steps), sim.x.shape[0])
    npv = max(int(getattr(controller, "preview", 0)), 1) * plant.nF
    y = np.zeros(len(midx))
    noise = np.zeros(fun.size1_in(1))
    z = np.ascontiguousarray(step.z0, dtype=float).copy()
    pv = np.zeros(npv)
    P = np.ascontiguousarray(step.parameters, dtype=float)
    u = np.zeros(fun.size1_out(0))
    z_next = np.zeros_like(z)
    log = np.zeros(max(fun.size1_out(2), 1))
    buf, trigger = fun.buffer()
    for i, a in enumerate((y, noise, z, pv, P)):
        buf.set_arg(i, memoryview(a))
    for i, r in enumerate((u, z_next, log)):
        buf.set_res(i, memoryview(r))
    out = np.empty(n)
    clock = time.perf_counter_ns
    for k in range(n):
        y[:] = sim.x[k, midx]
        t0 = clock()
        trigger()
        out[k] = clock() - t0
        z[:] = z_next
    return out * 1e-9


def retry_step(plant, *, dt: float, substeps: int, newton: int,
               retry: bool = True) -> ca.Function:
    """One plant sample with an in-loop retry on a non-converged Newton iteration.

    ``(x, u, F0, F1) -> (x_next, corr, retried)``. The plant step runs with ``substeps``
    SDIRK3 steps and ``newton`` iterations; when its largest last Newton correction is
    not below :data:`hydraulics.simulate.NEWTON_TOL` (or NaN) the same interval is
    evaluated again from the same start with :data:`RETRY_SUBSTEPS` x the substeps and
    :data:`RETRY_NEWTON` more Newton iterations, and that result is used (``retried`` = 1).
    The choice is a ``casadi.Function.conditional`` (a switch), so the fine step is
    computed only on the few samples that need it. ``corr`` is the correction of the
    step whose result is used; the caller refuses the run if it is still above the
    tolerance.

    Parameters
    ----------
    plant : hydraulics.plant.Plant
        Any plant.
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
        ``"plant_step"``: x, x_next SI; u the plant inputs (``plant.input_names``);
        F0, F1 the loads at both ends of the interval, N (linear in between); corr in
        scaled units; retried 0 or 1.
    """
    coarse = interval_function(plant, dt=dt, substeps=substeps, newton=newton)
    x, u = ca.MX.sym("x", plant.nx), ca.MX.sym("u", plant.nu)
    F0, F1 = ca.MX.sym("F0", plant.nF), ca.MX.sym("F1", plant.nF)
    xc, cc = coarse(x, u, F0, F1)
    names = ["x", "u", "F0", "F1"]
    if not retry:
        return ca.Function("plant_step", [x, u, F0, F1], [xc, cc, ca.MX(0.0)],
                           names, ["x_next", "corr", "retried"])
    # The fine step is ONE substep looped by a mapaccum (not unrolled), so its many
    # substeps and iterations cost little generated code and compile time.
    ns = RETRY_SUBSTEPS * int(substeps)
    one = interval_function(plant, dt=dt / ns, substeps=1, newton=newton + RETRY_NEWTON)
    fine = one.mapaccum("fine_substeps", ns, 1)
    # Both branches of the switch share one signature: (x, u, F0, F1, xc, cc).
    sizes = {"x": plant.nx, "u": plant.nu, "F0": plant.nF, "F1": plant.nF, "xc": plant.nx,
             "cc": 1}
    sx = [ca.MX.sym(n, sizes[n]) for n in ("x", "u", "F0", "F1", "xc", "cc")]
    keep = ca.Function("keep_coarse", sx, [sx[4], sx[5], ca.MX(0.0)])
    frac = np.arange(ns + 1) / ns
    ramp = ca.DM(frac).T
    # the loads, linear over the sample (an outer product for several load channels)
    Fs = sx[2] + ((sx[3] - sx[2]) * ramp if plant.nF == 1 else (sx[3] - sx[2]) @ ramp)
    X, C = fine(sx[0], sx[1], Fs[:, :ns], Fs[:, 1:])
    redo = ca.Function("redo_fine", sx, [X[:, -1], ca.mmax(C), ca.MX(1.0)])
    switch = ca.Function.conditional("retry", [keep], redo)
    # index 0 (kept) only when the coarse step converged; NaN fails "<=" and retries
    idx = ca.if_else(cc <= NEWTON_TOL, 0.0, 1.0)
    xn, cn, rt = switch(idx, x, u, F0, F1, xc, cc)
    return ca.Function("plant_step", [x, u, F0, F1], [xn, cn, rt], names,
                       ["x_next", "corr", "retried"])


def _preview_size(controller, plant) -> int:
    return max(1, int(controller.preview) * plant.nF)


def loop_function(plant, step, *, measurements, n_preview: int, dt: float, substeps: int,
                  newton: int, retry: bool = True) -> ca.Function:
    """One sample of the whole loop, CasADi.

    ``(x, z, n, pv, F0, F1, P) -> (x_next, z_next, log)`` with
    ``log = [u (nu); controller log; retried; corr]``; the controller is given the
    measured states x[measurements] and the sample's noise n.

    Parameters
    ----------
    plant : hydraulics.plant.Plant
    step : casadi.Function
        The controller's ``(y, n, z, preview, P) -> (u, z_next, log)``.
    measurements : sequence of int
        Plant state indices the controller reads.
    n_preview : int
        Rows of the preview input.
    dt, substeps, newton, retry
        As in :func:`retry_step`.
    """
    pstep = retry_step(plant, dt=dt, substeps=substeps, newton=newton, retry=retry)
    nz = step.size1_in(2)
    x = ca.MX.sym("x", plant.nx)
    z = ca.MX.sym("z", nz)
    n = ca.MX.sym("n", step.size1_in(1))
    pv = ca.MX.sym("pv", n_preview)
    F0, F1 = ca.MX.sym("F0", plant.nF), ca.MX.sym("F1", plant.nF)
    P = ca.MX.sym("P", step.size1_in(4))
    y = ca.vertcat(*[x[i] for i in measurements]) if measurements else ca.MX(0, 1)
    u, z_next, log = step(y, n, z, pv, P)
    x_next, corr, retried = pstep(x, u, F0, F1)
    return ca.Function("loop", [x, z, n, pv, F0, F1, P],
                       [x_next, z_next, ca.vertcat(u, log, retried, corr)],
                       ["x", "z", "n", "pv", "F0", "F1", "P"], ["x_next", "z_next", "log"])


#: Runs of at least this many samples compile the output and power maps too (as simulate).
_COMPILE_MAPS_FROM = 4 * CHUNK

# Compiled loop functions per plant and loop structure (the numbers are inputs).
_LOOPS: dict = {}
_PIECES: dict = {}


def _auto(compile_, n_steps: int) -> bool | str:
    """``compile="auto"``: True for a long run (decided without building anything),
    else still "auto" (decided on the function: :func:`_tiered`)."""
    if compile_ == "auto":
        return True if n_steps >= AUTO_COMPILE_STEPS else "auto"
    return bool(compile_)


def _tiered(get, put, build, compile_) -> tuple[ca.Function, bool]:
    """A driver function, compiled or not, from a cache of both forms (``get(c)``,
    ``put(c, f)``, c True for compiled) or ``build()``; and whether it is compiled.

    ``compile_`` True or False asks for that form; "auto" takes the compiled one when there
    is one, compiles the virtual machine's form once it has run before in this process,
    and otherwise compiles a new function only when it is worth it
    (:func:`hydraulics.build_cache.worth_compiling`: compiled already, or run before with
    this cache).
    """
    want = True if compile_ == "auto" else bool(compile_)
    f = get(want)
    if f is not None:
        return f, want
    vm = get(False) if compile_ == "auto" else None
    if vm is not None:
        f, done = compiled(vm), True
    else:
        f = build()
        done = compile_ is True or (compile_ == "auto" and worth_compiling(f))
        f = compiled(f) if done else f
    put(done, f)
    return f, done


def _loop(plant, controller, step, *, key_extra, compile_, **kw) -> tuple[ca.Function, bool]:
    """The loop function and whether it is compiled (``compile_`` True, False or "auto")."""
    skey = controller.structure_key()

    def get(c):
        hit = None if skey is None else _LOOPS.get((id(plant), skey, key_extra, c))
        return hit[1] if hit is not None and hit[0]() is plant else None

    def put(c, f):
        if skey is not None:
            _LOOPS[(id(plant), skey, key_extra, c)] = (weakref.ref(plant), f)

    return _tiered(get, put, lambda: loop_function(plant, step, **kw), compile_)


def _piece(fun: ca.Function, n: int) -> ca.Function:
    """Cached mapaccum piece of the loop function (the numbers P given once)."""
    key = (id(fun), int(n))
    hit = _PIECES.get(key)
    # the entry holds fun itself, so its id cannot be reused by another function
    if hit is not None and hit[0] is fun:
        return hit[1]
    h = piece_function(fun, n, n_carry=2, constants=(6,), name="loop_horizon")
    _PIECES[key] = (fun, h)
    return h


def _preview_windows(F_L: np.ndarray, npv: int, size: int) -> np.ndarray:
    """Planned load over the next ``npv`` samples at every sample, (N, size)."""
    N = F_L.shape[0]
    if npv == 0:
        return np.zeros((N, size))
    idx = np.minimum(np.arange(N)[:, None] + 1 + np.arange(npv)[None, :], N - 1)
    return F_L[idx].reshape(N, -1)


def _check_steps(t, corr, finite, *, sub, nw, fallback) -> None:
    bad = np.nonzero(~finite | ~(corr <= NEWTON_TOL))[0]
    if bad.size:
        k = bad[0]
        why = "NaN/inf state" if not finite[k] else (
            f"Newton correction {corr[k]:.3g} > {NEWTON_TOL:g} (scaled units)")
        tried = (f"{sub} substeps, {nw} Newton iterations" + (
            f", then {RETRY_SUBSTEPS * sub} substeps, {nw + RETRY_NEWTON} iterations"
            if fallback else ""))
        raise SolverError(f"closed-loop plant step failed in {t[k]:.6g}..{t[k + 1]:.6g} s "
                          f"with {tried}: {why}")


def _plant_outputs(plant, x, u, F_L, *, compile: bool = False) -> np.ndarray:
    """Plant outputs per sample. Without a spool state the command steps at t_k, and
    R(u_k) q(t_k) is the drop of the first microseconds only (the line flow relaxes at
    -(R_h + R)/L_h, up to -7e8 1/s); the sample's drop is that of the command that
    brought the state to t_k (the left limit), as a spool position gives it with a lag."""
    spool = any(n.split(".")[-1] == "u_eff" for n in plant.state_names)
    commands = all(n.split(".")[-1] == "u" for n in plant.input_names)
    if commands and not spool and u.shape[0] > 1:
        u = np.concatenate([u[:1], u[:-1]])
    return map_rows(plant.outputs, [x, u, F_L], cache=plant.cache,
                    key=("outputs_map", CHUNK, bool(compile)),
                    compile=compiled if compile else None)


def _check_seed_and_controller(seed, controller) -> None:
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
        raise ParameterError(f"seed = {seed!r} must be an integer")
    if not isinstance(controller, (CasadiController, PythonController)):
        raise ParameterError(f"controller must be a CasadiController or PythonController, "
                             f"got {type(controller).__name__}")


def _measurement(controller, plant):
    """The measured state indices, or the matrix C (n_m, nx) of a controller that measures
    linear combinations of states (``measurement_matrix(plant)``: a platform leg's stroke)."""
    if hasattr(controller, "measurement_matrix"):
        if isinstance(controller, CasadiController):
            raise ParameterError(f"{controller.name}: a CasADi controller measures states by "
                                 "name (measurements), not by a matrix")
        return np.asarray(controller.measurement_matrix(plant), dtype=float)
    return [plant.index(n) for n in controller.measurements]


def drive(controller: SampledController, *, plant, scenario: Scenario, seed: int = 0,
          noise: bool = True, substeps: int = 1, newton: int = 3, compile: bool | str = "auto",
          fallback: bool = True) -> LoopTrace:
    """The closed loop on any plant: measurement (+ noise), controller, zero-order hold,
    plant step with the in-loop retry of a non-converged sample, the scenario's monitor
    and the cavitation guard.

    :func:`run_closed_loop` is it on a one-leg load profile; the platform's runs
    (:mod:`controllers.platform_control`) call it on the platform's scenario.

    Parameters
    ----------
    controller : CasadiController or PythonController
    plant : hydraulics.plant.Plant
    scenario : Scenario
    seed, noise, substeps, newton, compile, fallback
        As :func:`run_closed_loop`.

    Returns
    -------
    LoopTrace

    Raises
    ------
    ParameterError
        A bad seed, controller, scenario shape or noise.
    SolverError
        A plant step not converged after the retry, or cavitation (CavitationError);
        what the scenario's monitor raises.
    """
    _check_seed_and_controller(seed, controller)
    t = np.asarray(scenario.t, dtype=float)
    FL2 = np.asarray(scenario.loads, dtype=float).reshape(t.size, -1)
    x0 = np.asarray(scenario.x0, dtype=float).ravel()
    if FL2.shape != (t.size, plant.nF) or x0.shape != (plant.nx,):
        raise ParameterError(f"scenario: loads {FL2.shape} and x0 {x0.shape} must be "
                             f"{(t.size, plant.nF)} and {(plant.nx,)}")
    midx = _measurement(controller, plant)
    nm = midx.shape[0] if isinstance(midx, np.ndarray) else len(midx)
    nse = np.asarray(controller.noise(t.size, int(seed)), dtype=float).reshape(t.size, -1)
    if nse.shape != (t.size, nm):
        raise ParameterError(f"{controller.name}: noise has shape {nse.shape}, expected "
                             f"{(t.size, nm)}")
    if not noise:
        nse = np.zeros_like(nse)
    npv = int(controller.preview)
    nsize = _preview_size(controller, plant)
    plan = FL2 if scenario.plan is None else np.asarray(scenario.plan, dtype=float)
    pv = _preview_windows(plan.reshape(t.size, -1), npv, nsize)
    sub, nw = int(substeps), int(newton)
    compile = _auto(compile, t.size - 1)
    if isinstance(controller, CasadiController):
        step = controller.casadi_step(plant, x0)
        fun, compile = _loop(plant, controller, step.function,
                    key_extra=(controller.Tp, sub, nw, bool(fallback), tuple(midx), nsize),
                    compile_=compile, measurements=midx, n_preview=nsize, dt=controller.Tp,
                    substeps=sub, newton=nw, retry=bool(fallback))
        P = np.ascontiguousarray(step.parameters, dtype=float)
        nlog = fun.size1_out(2)
        wall0 = time.perf_counter()
        X, Z, LOG = run_horizon(
            n=t.size - 1, carry0=[x0, np.asarray(step.z0, dtype=float)],
            sequences=[nse[:-1], pv[:-1], FL2[:-1], FL2[1:]], constants=[P],
            piece=lambda n: _piece(fun, n), n_out=(plant.nx, step.function.size1_in(2), nlog))
        # the last sample: the controller once more, for the logged command and values
        u_last, _, log_last = step.function(X[-1, midx], nse[-1], Z[-1], pv[-1], P)
        wall = time.perf_counter() - wall0
        corr, retried = LOG[:, -1], LOG[:, -2] > 0.5
        x = np.vstack([x0, X])
        _check_steps(t, corr, np.isfinite(X).all(axis=1), sub=sub, nw=nw, fallback=fallback)
        last = np.concatenate([np.asarray(u_last, dtype=float).ravel(),
                               np.asarray(log_last, dtype=float).ravel()])
        logs = np.vstack([LOG[:, :-2], last])
        u = logs[:, :plant.nu]
        log = {n: logs[:, plant.nu + i] for i, n in enumerate(step.log_names)}
        log_units, step_times, path = dict(step.log_units), None, "casadi"
    else:
        x, u, corr, retried, wall, step_times, compile = _python_loop(
            controller, plant, t, x0, nse, pv, FL2, midx, sub=sub, nw=nw,
            fallback=bool(fallback), compile_=compile)
        log, log_units, path = {}, {}, "python"
    if scenario.monitor is not None:
        scenario.monitor(t, x)
    check_cavitation(plant, t, x)
    return LoopTrace(x=x, u=u, corr=corr, retried=retried, wall=wall, step_time_s=step_times,
                     log=log, log_units=log_units, path=path, compiled=bool(compile))


def run_closed_loop(controller: SampledController, *, plant, profile, seed: int = 0,
                    t_end: float | None = None, noise: bool = True, substeps: int = 1,
                    newton: int = 3, compile: bool | str = "auto", fallback: bool = True,
                    x0=None, u0=None, plan=None) -> LoopRun:
    """Run a sampled controller on a plant over a load profile.

    Parameters
    ----------
    controller : CasadiController or PythonController
        The controller (module docstring of :mod:`controllers.base`).
    plant : hydraulics.plant.Plant
        The plant (:func:`plant_for` builds the one-leg plant a controller asks for).
    profile : LoadProfile or (t, F_L)
        Load along the cylinder axis (t s, W N, F N; or t and F_L = W + F), linear
        between samples.
    seed : int
        Seed of the sensor noise.
    t_end : float, optional
        End time, s (default the profile's last sample).
    noise : bool
        Sensor noise on (default) or off.
    substeps, newton : int
        SDIRK3 steps per sample and Newton iterations per stage of the plant.
    compile : bool or "auto"
        Compile the loop (CasADi path) or the plant step (Python path) to C; "auto"
        (default): for a run of at least :data:`hydraulics.simulate.AUTO_COMPILE_STEPS`
        samples or a function run before (the first short run in CasADi's virtual
        machine: the same numbers, slower).
    fallback : bool
        In-loop retry of non-converged samples (:func:`retry_step`).
    x0 : array_like, optional
        Initial plant state (SI); default the rest state of the first sample's load
        with the spool (if any) at ``u0``.
    u0 : float, optional
        Command the rest state's spool sits at, V (default 0).
    plan : LoadProfile or (t, F_L), optional
        The load the controller's preview is given (default ``profile``: the plan is
        executed exactly; a different plan is a timing or payload error).

    Returns
    -------
    LoopRun

    Raises
    ------
    ParameterError
        Bad profile, time settings, seed or x0.
    SolverError
        Plant step not converged after the retry, or cavitation (CavitationError).
    """
    _check_seed_and_controller(seed, controller)
    tp, FLp, Fp = profile_arrays(profile)
    t = time_grid(tp, dt=controller.Tp, t_end=t_end)
    F_L = np.interp(t, tp, FLp)
    F = np.interp(t, tp, Fp)
    if x0 is None:
        x0 = plant.rest_state(W=float(F_L[0]), u=0.0 if u0 is None else float(u0))
    x0 = np.asarray(x0, dtype=float).ravel()
    if x0.shape != (plant.nx,):
        raise ParameterError(f"x0 must have {plant.nx} entries {plant.state_names}")
    if hasattr(plant, "params"):
        precharge_check(plant, p_work=float(x0[plant.index("pA")]))
    F_plan = None
    if plan is not None:
        tq, FLq, _ = profile_arrays(plan)
        F_plan = np.interp(t, tq, FLq).reshape(t.size, -1)
    FL2 = F_L.reshape(t.size, plant.nF)
    tr = drive(controller, plant=plant, scenario=Scenario(t=t, loads=FL2, x0=x0, plan=F_plan),
               seed=seed, noise=noise, substeps=substeps, newton=newton, compile=compile,
               fallback=fallback)
    x, u, corr, retried, wall = tr.x, tr.u, tr.corr, tr.retried, tr.wall
    log, log_units, step_times, path, compile = (tr.log, tr.log_units, tr.step_time_s,
                                                 tr.path, tr.compiled)
    sub, nw = int(substeps), int(newton)
    # long runs also compile the maps of the outputs and of the dissipated power
    big = t.size > _COMPILE_MAPS_FROM
    outs = _plant_outputs(plant, x, u, FL2, compile=bool(compile) and big)
    sim = SimResult(
        t=t, x=x, outputs=outs, u=u[:, 0] if plant.nu == 1 else u, F_L=F_L, F=F,
        state_names=tuple(plant.state_names), output_names=tuple(plant.output_names),
        metrics=compute_metrics(plant, t, x, outs, F_L, compile=bool(compile) and big),
        solver_wall_s=wall,
        solver=dict(method="sdirk3 (Alexander, order 3, L-stable) + sampled controller "
                           f"({path})", dt=controller.Tp, substeps=sub, newton=nw,
                    newton_tol=NEWTON_TOL, compiled=bool(compile),
                    fallback_used=bool(retried.any()), retried_samples=int(retried.sum()),
                    max_newton_correction=float(corr.max()) if corr.size else 0.0),
        options=getattr(plant, "options", None), params=getattr(plant, "params", None))
    settings = dict(Tp=controller.Tp, substeps=sub, newton=nw, compiled=bool(compile),
                    noise=bool(noise), path=path, controller=controller.name)
    return LoopRun(sim=sim, u=u, log=log, log_units=log_units, controller=controller.name,
                   seed=int(seed), settings=settings, step_time_s=step_times)


def _python_loop(controller, plant, t, x0, nse, pv, FL2, midx, *, sub, nw, fallback, compile_):
    """The Python-callback path: the controller in Python, the plant step compiled.

    ``midx``: the measured state indices, or a matrix C (n_m, nx) of a linear
    measurement y = C x (a platform leg's stroke is a combination of states).
    """
    base = ("python_loop_step", float(controller.Tp), sub, nw, fallback)
    pstep, done = _tiered(
        lambda c: plant.cache.get(base + (c,)),
        lambda c, f: plant.cache.__setitem__(base + (c,), f),
        lambda: retry_step(plant, dt=controller.Tp, substeps=sub, newton=nw, retry=fallback),
        compile_)
    N = t.size
    npv = int(controller.preview)
    x = np.empty((N, plant.nx))
    x[0] = x0
    u = np.empty((N, plant.nu))
    corr = np.zeros(N - 1)
    retried = np.zeros(N - 1, dtype=bool)
    step_times = np.empty(N)
    controller.reset(plant, x0)
    # one numeric buffer for the whole run: the arrays are bound once, refilled per sample
    xi, ui = np.empty(plant.nx), np.empty(plant.nu)
    F0, F1 = np.empty(plant.nF), np.empty(plant.nF)
    xn, cn, rn = np.empty(plant.nx), np.empty(1), np.empty(1)
    buf, trigger = pstep.buffer()
    for i, a in enumerate((xi, ui, F0, F1)):
        buf.set_arg(i, memoryview(a))
    for i, r in enumerate((xn, cn, rn)):
        buf.set_res(i, memoryview(r))
    wall = 0.0
    C = midx if isinstance(midx, np.ndarray) and midx.ndim == 2 else None
    for k in range(N):
        ym = controller.sensor(x[k, midx] if C is None else C @ x[k], nse[k])
        window = pv[k, :npv * plant.nF].reshape(npv, plant.nF)
        t0 = time.perf_counter()
        uk = controller.step(k, float(t[k]), ym, window)
        step_times[k] = time.perf_counter() - t0
        u[k] = np.broadcast_to(np.asarray(uk, dtype=float), (plant.nu,))
        if k == N - 1:
            break
        t0 = time.perf_counter()
        xi[:], ui[:], F0[:], F1[:] = x[k], u[k], FL2[k], FL2[k + 1]
        trigger()
        wall += time.perf_counter() - t0
        x[k + 1], corr[k], retried[k] = xn, cn[0], rn[0] > 0.5
        if not (np.isfinite(xn).all() and cn[0] <= NEWTON_TOL):
            _check_steps(t, corr[:k + 1], np.isfinite(x[1:k + 2]).all(axis=1), sub=sub, nw=nw,
                         fallback=fallback)
    return x, u, corr, retried, wall, step_times, done


__all__ = [
    "RETRY_NEWTON",
    "RETRY_SUBSTEPS",
    "LoopRun",
    "LoopTrace",
    "Scenario",
    "drive",
    "loop_function",
    "plant_for",
    "retry_step",
    "run_closed_loop",
]
