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
from hydraulics.build_cache import compiled, ran_in_vm, worth_compiling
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
    triggers : tuple of LoadTrigger
        Loads that start at an event of the controller (the robot's cycle, started by
        the leveling controller's verified lock); Python controllers only.
    """

    t: np.ndarray
    loads: np.ndarray
    x0: np.ndarray
    plan: np.ndarray | None = None
    monitor: object = None
    triggers: tuple = ()


@dataclass(frozen=True, eq=False)
class LoadTrigger:
    """A load profile on some of the plant's load channels, started by a controller event.

    From the sample at which the controller's ``events`` holds ``event`` (its time t_e,
    s), the channels take ``values`` at t - t_e (linear between the profile's samples,
    held after its end) in place of the scenario's loads.

    Attributes
    ----------
    event : str
        Key in the controller's ``events`` dict.
    channels : tuple of int
        The plant's load channels replaced (``plant.load_names``).
    t : ndarray (n,)
        Profile time from the event, s.
    values : ndarray (n, len(channels))
        Loads in the channels' units.
    """

    event: str
    channels: tuple
    t: np.ndarray
    values: np.ndarray

    def apply(self, F: np.ndarray, t_since: float) -> None:
        """Write the loads at ``t_since`` s after the event into F (in place)."""
        tc = min(t_since, float(self.t[-1]))
        for j, c in enumerate(self.channels):
            F[c] = np.interp(tc, self.t, self.values[:, j])


@dataclass(frozen=True, eq=False)
class LoopTrace:
    """The closed loop on a scenario, before any plant-specific result is made of it.

    Attributes
    ----------
    t : ndarray (N,)
        Sample times, s (the scenario's grid, up to the controller's end).
    x : ndarray (N, nx)
        States, SI.
    u : ndarray (N, nu)
        Plant input at every sample, held to the next.
    loads : ndarray (N, nF)
        The loads applied (the scenario's, with its triggers).
    corr : ndarray (N - 1,)
        Largest last Newton correction per sample (scaled units).
    retried : ndarray (N - 1,) of bool
        Samples the in-loop retry took (a finer level of the step strategy).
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

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    loads: np.ndarray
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


@dataclass(frozen=True)
class StepStrategy:
    """How the driver steps the plant over one sample, and what it does where Newton fails.

    Level 0 takes ``pieces`` calls of an SDIRK3 interval of T_p / pieces (``substeps``
    steps each, ``newton`` iterations per stage); where its largest last Newton
    correction is not below :data:`hydraulics.simulate.NEWTON_TOL` (or NaN), level i
    (``refine[i]``) redoes the sample from the same start as pieces x refine[i] x
    substeps single steps with ``newton + i extra_newton`` iterations. The default is
    the one-leg loop's: one level of 16 x the substeps with 12 more iterations
    (:data:`RETRY_SUBSTEPS`, :data:`RETRY_NEWTON`).

    Attributes
    ----------
    substeps : int
        SDIRK3 steps per piece of level 0.
    newton : int
        Newton iterations per stage at level 0.
    pieces : int
        Interval calls per sample at level 0.
    full_newton : bool
        Re-factor the Jacobian at every iterate (:func:`hydraulics.integrator.interval_function`).
    refine : tuple of int
        Refinement factor of each level, the first 1; ``(1,)``: no retry.
    extra_newton : int
        Newton iterations added per level.
    """

    substeps: int = 1
    newton: int = 3
    pieces: int = 1
    full_newton: bool = False
    refine: tuple = (1, RETRY_SUBSTEPS)
    extra_newton: int = RETRY_NEWTON

    def __post_init__(self) -> None:
        ints = (self.substeps, self.newton, self.pieces, *self.refine)
        if (not all(isinstance(v, (int, np.integer)) and v >= 1 for v in ints)
                or self.refine[0] != 1 or not isinstance(self.extra_newton, (int, np.integer))
                or self.extra_newton < 0):
            raise ParameterError(f"step strategy {self!r}: substeps, newton, pieces and the "
                                 "refinement factors must be integers >= 1, the first factor "
                                 "1, extra_newton >= 0")

    @property
    def retry(self) -> bool:
        """Whether a non-converged sample is redone (more than one level)."""
        return len(self.refine) > 1

    def describe(self) -> str:
        """One line: the levels' pieces x substeps and iterations."""
        first = f"{self.substeps} substeps" if self.pieces == 1 else (
            f"{self.pieces} x {self.substeps} substeps")
        lv = [f"{first}, {self.newton} Newton iterations"]
        lv += [f"{self.pieces * r * self.substeps} substeps, "
               f"{self.newton + i * self.extra_newton} iterations"
               for i, r in enumerate(self.refine) if i]
        return ", then ".join(lv)


def _level_function(plant, *, dt: float, strategy: StepStrategy, level: int) -> ca.Function:
    """Level ``level`` of the strategy: ``(x, u, F0, F1) -> (x_next, corr)`` over dt."""
    s = strategy
    if level == 0:
        n, sub, nw = s.pieces, s.substeps, s.newton
    else:
        # single steps looped by a mapaccum (not unrolled): many steps and iterations cost
        # little generated code and compile time
        n, sub = s.pieces * s.refine[level] * s.substeps, 1
        nw = s.newton + level * s.extra_newton
    one = interval_function(plant, dt=dt / n, substeps=sub, newton=nw,
                            **({"full_newton": True} if s.full_newton else {}))
    if n == 1:
        return one
    x, u = ca.MX.sym("x", plant.nx), ca.MX.sym("u", plant.nu)
    F0, F1 = ca.MX.sym("F0", plant.nF), ca.MX.sym("F1", plant.nF)
    ramp = ca.DM(np.arange(n + 1) / n).T
    # the loads, linear over the sample (an outer product for several load channels)
    Fs = F0 + ((F1 - F0) * ramp if plant.nF == 1 else (F1 - F0) @ ramp)
    X, C = one.mapaccum(f"level{level}_pieces", n, 1)(x, u, Fs[:, :n], Fs[:, 1:])
    return ca.Function(f"level{level}", [x, u, F0, F1], [X[:, -1], ca.mmax(C)])


def _escalate(plant, levels, level: int, sizes) -> ca.Function:
    """``(x, u, F0, F1, xp, cp) -> (x_next, corr, level used)``: keep the previous level's
    (xp, cp) where it converged, else compute this level (and the finer ones after it)."""
    sx = [ca.MX.sym(n, sizes[n]) for n in ("x", "u", "F0", "F1", "xc", "cc")]
    keep = ca.Function(f"keep_{level - 1}", sx, [sx[4], sx[5], ca.MX(float(level - 1))])
    xi, ci = levels[level](*sx[:4])
    if level == len(levels) - 1:
        outs = [xi, ci, ca.MX(float(level))]
    else:
        outs = list(_escalate(plant, levels, level + 1, sizes)(*sx[:4], xi, ci))
    redo = ca.Function(f"level_{level}", sx, outs)
    switch = ca.Function.conditional(f"retry_{level}", [keep], redo)
    # index 0 (kept) only when the previous level converged; NaN fails "<=" and refines
    idx = ca.if_else(sx[5] <= NEWTON_TOL, 0.0, 1.0)
    return ca.Function(f"escalate_{level}", sx, switch(idx, *sx))


def plant_step(plant, *, dt: float, strategy: StepStrategy) -> ca.Function:
    """One plant sample under a :class:`StepStrategy`, the driver's plant step.

    ``(x, u, F0, F1) -> (x_next, corr, retried)``: the finer levels are a chain of
    ``casadi.Function.conditional`` switches, so a fine level is computed only on the
    samples that need it. ``corr`` is the correction of the level whose result is used
    (the caller refuses the run if it is still above the tolerance); ``retried`` is that
    level's index (0: the first attempt).

    Parameters
    ----------
    plant : hydraulics.plant.Plant
        Any plant.
    dt : float
        Sample interval, s.
    strategy : StepStrategy

    Returns
    -------
    casadi.Function
        ``"plant_step"``: x, x_next SI; u the plant inputs (``plant.input_names``);
        F0, F1 the loads at both ends of the interval (linear in between); corr in
        scaled units.
    """
    levels = [_level_function(plant, dt=dt, strategy=strategy, level=i)
              for i in range(len(strategy.refine))]
    x, u = ca.MX.sym("x", plant.nx), ca.MX.sym("u", plant.nu)
    F0, F1 = ca.MX.sym("F0", plant.nF), ca.MX.sym("F1", plant.nF)
    xc, cc = levels[0](x, u, F0, F1)
    names = ["x", "u", "F0", "F1"]
    if len(levels) == 1:
        return ca.Function("plant_step", [x, u, F0, F1], [xc, cc, ca.MX(0.0)],
                           names, ["x_next", "corr", "retried"])
    sizes = {"x": plant.nx, "u": plant.nu, "F0": plant.nF, "F1": plant.nF, "xc": plant.nx,
             "cc": 1}
    xn, cn, rt = _escalate(plant, levels, 1, sizes)(x, u, F0, F1, xc, cc)
    return ca.Function("plant_step", [x, u, F0, F1], [xn, cn, rt], names,
                       ["x_next", "corr", "retried"])


def retry_step(plant, *, dt: float, substeps: int, newton: int,
               retry: bool = True) -> ca.Function:
    """One plant sample with the one-leg loop's in-loop retry: :func:`plant_step` with
    ``StepStrategy(substeps, newton)`` (``retry`` False: without the finer level).

    A sample whose Newton iteration did not converge is evaluated again from the same
    start with :data:`RETRY_SUBSTEPS` x the substeps and :data:`RETRY_NEWTON` more
    iterations (``retried`` = 1).
    """
    return plant_step(plant, dt=dt, strategy=StepStrategy(
        substeps=int(substeps), newton=int(newton),
        refine=(1, RETRY_SUBSTEPS) if retry else (1,)))


def _preview_size(controller, plant) -> int:
    return max(1, int(controller.preview) * plant.nF)


def loop_function(plant, step, *, measurements, n_preview: int, dt: float,
                  strategy: StepStrategy) -> ca.Function:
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
    dt : float
        Sample interval, s.
    strategy : StepStrategy
        The plant step (:func:`plant_step`).
    """
    pstep = plant_step(plant, dt=dt, strategy=strategy)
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


def _tiered(get, put, build, compile_, steps: int = 0) -> tuple[ca.Function, bool]:
    """A driver function, compiled or not, from a cache of both forms (``get(c)``,
    ``put(c, f)``, c True for compiled) or ``build()``; and whether it is compiled.

    ``compile_`` True or False asks for that form; "auto" takes the compiled one when there
    is one, and otherwise compiles (the virtual machine's form of this process, or a new
    one) only when it is worth it for a run of ``steps`` samples
    (:func:`hydraulics.build_cache.worth_compiling`: compiled already, or its runs, this
    one included, spend its compile's time in the VM; the caller reports a VM run's time
    with :func:`hydraulics.build_cache.ran_in_vm`).
    """
    want = True if compile_ == "auto" else bool(compile_)
    f = get(want)
    if f is not None:
        return f, want
    vm = get(False) if compile_ == "auto" else None
    if vm is not None:
        if not worth_compiling(vm, steps=steps):
            return vm, False
        f, done = compiled(vm), True
    else:
        f = build()
        done = compile_ is True or (compile_ == "auto" and worth_compiling(f, steps=steps))
        f = compiled(f) if done else f
    put(done, f)
    return f, done


def _loop(plant, controller, step, *, key_extra, compile_, steps: int = 0,
          **kw) -> tuple[ca.Function, bool]:
    """The loop function and whether it is compiled (``compile_`` True, False or "auto")."""
    skey = controller.structure_key()

    def get(c):
        hit = None if skey is None else _LOOPS.get((id(plant), skey, key_extra, c))
        return hit[1] if hit is not None and hit[0]() is plant else None

    def put(c, f):
        if skey is not None:
            _LOOPS[(id(plant), skey, key_extra, c)] = (weakref.ref(plant), f)

    return _tiered(get, put, lambda: loop_function(plant, step, **kw), compile_, steps)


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


def preview_windows(F_L: np.ndarray, npv: int, size: int) -> np.ndarray:
    """The planned load over the next ``npv`` samples at every sample, (N, size): row k
    holds F_L[k + 1 .. k + npv] (the last sample repeated past the end), flattened, from
    the plan ``F_L`` (N, nF) in the plant's load units; zeros when ``npv`` is 0."""
    N = F_L.shape[0]
    if npv == 0:
        return np.zeros((N, size))
    idx = np.minimum(np.arange(N)[:, None] + 1 + np.arange(npv)[None, :], N - 1)
    return F_L[idx].reshape(N, -1)


def _check_steps(t, corr, finite, *, strategy: StepStrategy) -> None:
    bad = np.nonzero(~finite | ~(corr <= NEWTON_TOL))[0]
    if bad.size:
        k = bad[0]
        why = "NaN/inf state" if not finite[k] else (
            f"Newton correction {corr[k]:.3g} > {NEWTON_TOL:g} (scaled units)")
        raise SolverError(f"closed-loop plant step failed in {t[k]:.6g}..{t[k + 1]:.6g} s "
                          f"with {strategy.describe()}: {why}")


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
    """The measured state indices (a CasADi controller, or a Python one measuring states by
    name), the matrix C (n_m, nx) of a controller measuring linear combinations of states
    (``measurement_matrix(plant)``: a platform leg's stroke), or the callable ``x -> y`` of
    one with a nonlinear measurement (``measurement_function(plant)``: the leveling's
    strokes from the legs' kinematics)."""
    special = [m for m in ("measurement_matrix", "measurement_function")
               if hasattr(controller, m)]
    if special and isinstance(controller, CasadiController):
        raise ParameterError(f"{controller.name}: a CasADi controller measures states by "
                             f"name (measurements), not by {special[0]}")
    if "measurement_function" in special:
        return controller.measurement_function(plant)
    if "measurement_matrix" in special:
        return np.asarray(controller.measurement_matrix(plant), dtype=float)
    return [plant.index(n) for n in controller.measurements]


def _reader(midx):
    """``x -> y`` of a measurement (:func:`_measurement`) on one state vector."""
    if callable(midx):
        return midx
    if isinstance(midx, np.ndarray) and midx.ndim == 2:
        return lambda x: midx @ x
    return lambda x: x[midx]


def _scenario_arrays(controller, plant, scenario: Scenario, seed: int, noise: bool):
    """(t, loads, x0, noise, preview windows) of a scenario, checked against the plant."""
    t = np.asarray(scenario.t, dtype=float)
    FL2 = np.asarray(scenario.loads, dtype=float).reshape(t.size, -1)
    x0 = np.asarray(scenario.x0, dtype=float).ravel()
    if FL2.shape != (t.size, plant.nF) or x0.shape != (plant.nx,):
        raise ParameterError(f"scenario: loads {FL2.shape} and x0 {x0.shape} must be "
                             f"{(t.size, plant.nF)} and {(plant.nx,)}")
    if scenario.triggers and isinstance(controller, CasadiController):
        raise ParameterError(f"{controller.name}: loads started by controller events need a "
                             "Python controller")
    midx = _measurement(controller, plant)
    nm = len(controller.measurements) if callable(midx) else (
        midx.shape[0] if isinstance(midx, np.ndarray) else len(midx))
    nse = np.asarray(controller.noise(t.size, int(seed)), dtype=float).reshape(t.size, -1)
    if nse.shape != (t.size, nm):
        raise ParameterError(f"{controller.name}: noise has shape {nse.shape}, expected "
                             f"{(t.size, nm)}")
    if not noise:
        nse = np.zeros_like(nse)
    plan = FL2 if scenario.plan is None else np.asarray(scenario.plan, dtype=float)
    pv = preview_windows(plan.reshape(t.size, -1), int(controller.preview),
                         _preview_size(controller, plant))
    return t, FL2, x0, midx, nse, pv


def drive(controller: SampledController, *, plant, scenario: Scenario, seed: int = 0,
          noise: bool = True, strategy: StepStrategy | None = None,
          compile: bool | str = "auto") -> LoopTrace:
    """The closed loop on any plant: measurement (+ noise), controller, zero-order hold,
    plant step under the step strategy, the scenario's triggers and monitor, the
    cavitation guard.

    Every closed loop of the project runs here: :func:`run_closed_loop` on a one-leg load
    profile, the platform's controllers (:mod:`controllers.platform_control`), the
    leveling (:func:`controllers.leveling.level_machine`) and the leg move
    (:func:`controllers.leg_move.move_leg`). A Python controller whose ``done()`` turns
    True ends the run after that sample's step (the scenario's grid is then the longest
    the run may take).

    Parameters
    ----------
    controller : CasadiController or PythonController
    plant : hydraulics.plant.Plant
    scenario : Scenario
    seed : int
        Seed of the sensor noise.
    noise : bool
        Sensor noise on (default) or off.
    strategy : StepStrategy, optional
        The plant step and its refinement where Newton fails (default ``StepStrategy()``).
    compile : bool or "auto"
        As :func:`run_closed_loop`.

    Returns
    -------
    LoopTrace

    Raises
    ------
    ParameterError
        A bad seed, controller, scenario shape or noise.
    SolverError
        A plant step not converged at the finest level, or cavitation (CavitationError);
        what the scenario's monitor or the controller raises.
    """
    _check_seed_and_controller(seed, controller)
    strategy = StepStrategy() if strategy is None else strategy
    t, FL2, x0, midx, nse, pv = _scenario_arrays(controller, plant, scenario, seed, noise)
    compile = _auto(compile, t.size - 1)
    if isinstance(controller, CasadiController):
        tr = _casadi_loop(controller, plant, t, x0, nse, pv, FL2, midx, strategy=strategy,
                          compile_=compile)
    else:
        tr = _python_loop(controller, plant, t, x0, nse, pv, FL2, _reader(midx),
                          triggers=scenario.triggers, strategy=strategy, compile_=compile)
    if scenario.monitor is not None:
        scenario.monitor(tr.t, tr.x)
    check_cavitation(plant, tr.t, tr.x)
    return tr


def _casadi_loop(controller, plant, t, x0, nse, pv, FL2, midx, *, strategy, compile_
                 ) -> LoopTrace:
    """The CasADi path: controller and plant step in one compiled horizon."""
    nsize = pv.shape[1]
    step = controller.casadi_step(plant, x0)
    fun, compiled_ = _loop(plant, controller, step.function,
                           key_extra=(controller.Tp, strategy, tuple(midx), nsize),
                           compile_=compile_, steps=t.size - 1, measurements=midx,
                           n_preview=nsize, dt=controller.Tp, strategy=strategy)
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
    if compile_ == "auto" and not compiled_:
        ran_in_vm(fun, wall, steps=t.size - 1)
    corr, retried = LOG[:, -1], LOG[:, -2] > 0.5
    x = np.vstack([x0, X])
    _check_steps(t, corr, np.isfinite(X).all(axis=1), strategy=strategy)
    last = np.concatenate([np.asarray(u_last, dtype=float).ravel(),
                           np.asarray(log_last, dtype=float).ravel()])
    logs = np.vstack([LOG[:, :-2], last])
    u = logs[:, :plant.nu]
    log = {n: logs[:, plant.nu + i] for i, n in enumerate(step.log_names)}
    return LoopTrace(t=t, x=x, u=u, loads=FL2, corr=corr, retried=retried, wall=wall,
                     step_time_s=None, log=log, log_units=dict(step.log_units),
                     path="casadi", compiled=bool(compiled_))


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
        samples or a function whose short runs, this one included, spend its compile's
        time in CasADi's virtual machine (:func:`hydraulics.build_cache.worth_compiling`;
        the VM gives the same numbers, slower).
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
    strategy = StepStrategy(substeps=int(substeps), newton=int(newton),
                            refine=(1, RETRY_SUBSTEPS) if fallback else (1,))
    tr = drive(controller, plant=plant, scenario=Scenario(t=t, loads=FL2, x0=x0, plan=F_plan),
               seed=seed, noise=noise, strategy=strategy, compile=compile)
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


def _refine(plant, dt: float, strategy: StepStrategy, x, u, F0, F1):
    """The strategy's finer levels in turn on a sample level 0 did not converge on:
    (x_next, corr, level used). Each level's function is built when first needed (a run
    that never refines builds none) and kept in the plant's cache."""
    xk, ck, level = None, np.inf, 0
    for level in range(1, len(strategy.refine)):
        key = ("loop_level", float(dt), strategy, level)
        f = plant.cache.get(key)
        if f is None:
            f = plant.cache[key] = _level_function(plant, dt=dt, strategy=strategy,
                                                   level=level)
        xr, cr = f(x, u, F0, F1)
        xk, ck = np.asarray(xr, dtype=float).ravel(), float(cr)
        if ck <= NEWTON_TOL:
            break
    return xk, ck, level


def _python_loop(controller, plant, t, x0, nse, pv, FL2, measure, *, triggers, strategy,
                 compile_) -> LoopTrace:
    """The Python-callback path: the controller in Python, the plant step compiled (or in
    CasADi's virtual machine), the triggered loads, the controller's end."""
    base = ("python_loop_level0", float(controller.Tp), strategy)
    pstep, done = _tiered(
        lambda c: plant.cache.get(base + (c,)),
        lambda c, f: plant.cache.__setitem__(base + (c,), f),
        lambda: _level_function(plant, dt=controller.Tp, strategy=strategy, level=0),
        compile_, t.size - 1)
    N = t.size
    npv = int(controller.preview)
    x = np.empty((N, plant.nx))
    x[0] = x0
    u = np.empty((N, plant.nu))
    loads = FL2.copy() if triggers else FL2
    corr = np.zeros(N - 1)
    retried = np.zeros(N - 1, dtype=bool)
    step_times = np.empty(N)
    controller.reset(plant, x0)
    events = getattr(controller, "events", {})
    # one numeric buffer for the whole run: the arrays are bound once, refilled per sample
    xi, ui = np.empty(plant.nx), np.empty(plant.nu)
    F0, F1 = np.empty(plant.nF), np.empty(plant.nF)
    xn, cn = np.empty(plant.nx), np.empty(1)
    buf, trigger = pstep.buffer()
    for i, a in enumerate((xi, ui, F0, F1)):
        buf.set_arg(i, memoryview(a))
    for i, r in enumerate((xn, cn)):
        buf.set_res(i, memoryview(r))
    wall = 0.0
    end = N
    for k in range(N):
        ym = controller.sensor(measure(x[k]), nse[k])
        window = pv[k, :npv * plant.nF].reshape(npv, plant.nF)
        t0 = time.perf_counter()
        uk = controller.step(k, float(t[k]), ym, window)
        step_times[k] = time.perf_counter() - t0
        u[k] = np.broadcast_to(np.asarray(uk, dtype=float), (plant.nu,))
        if k == end - 1:
            break
        xi[:], ui[:], F0[:], F1[:] = x[k], u[k], loads[k], loads[k + 1]
        for trg in triggers:
            if trg.event in events:
                trg.apply(F0, float(t[k]) - events[trg.event])
                trg.apply(F1, float(t[k]) + controller.Tp - events[trg.event])
                loads[k], loads[k + 1] = F0, F1
        t0 = time.perf_counter()
        trigger()
        x[k + 1], corr[k] = xn, cn[0]
        if not cn[0] <= NEWTON_TOL and strategy.retry:
            x[k + 1], corr[k], level = _refine(plant, controller.Tp, strategy, xi, ui, F0, F1)
            retried[k] = level > 0
        wall += time.perf_counter() - t0
        if not (np.isfinite(x[k + 1]).all() and corr[k] <= NEWTON_TOL):
            _check_steps(t, corr[:k + 1], np.isfinite(x[1:k + 2]).all(axis=1),
                         strategy=strategy)
        if controller.done():
            end = k + 2
    if compile_ == "auto" and not done:
        ran_in_vm(pstep, wall, steps=end - 1)
    return LoopTrace(t=t[:end], x=x[:end], u=u[:end], loads=loads[:end], corr=corr[:end - 1],
                     retried=retried[:end - 1], wall=wall, step_time_s=step_times[:end],
                     log={}, log_units={}, path="python", compiled=bool(done))


__all__ = [
    "RETRY_NEWTON",
    "RETRY_SUBSTEPS",
    "LoadTrigger",
    "LoopRun",
    "LoopTrace",
    "Scenario",
    "StepStrategy",
    "drive",
    "loop_function",
    "plant_for",
    "plant_step",
    "preview_windows",
    "retry_step",
    "run_closed_loop",
]
