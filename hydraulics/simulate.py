"""Time simulation of the nonlinear actuator + damper model over a load profile.

:func:`simulate` starts from the rest state of the first sample's load
(:func:`hydraulics.model.equilibrium`), integrates with the implicit SDIRK scheme of
:mod:`hydraulics.integrator` (cached CasADi ``mapaccum`` pieces over the horizon,
compiled to C when possible), checks every stage value for cavitation and returns a
:class:`SimResult` in SI units. :func:`simulate_scipy`
integrates the same equations with ``scipy.integrate.solve_ivp`` (reference for tests
and the benchmark).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from hydraulics.build_cache import compiled, ran_in_vm, worth_compiling
from hydraulics.horizon import CHUNK, map_rows, piece_function, pieces, run_horizon
from hydraulics.integrator import interval_function, step_function
from hydraulics.model import HSDModel, ModelOptions, build_model, equilibrium, precharge_check
from hydraulics.params import HSDParams
from hydraulics.plant import Plant
from hydraulics.run import PlantRun
from rbs_base.errors import ParameterError, SolverError

COLUMNS = ("t", "y", "v", "pA", "pB", "qc", "pacc", "pL", "F")
UNITS = {"t": "s", "y": "m", "v": "m/s", "pA": "Pa gauge", "pB": "Pa gauge",
         "qc": "m^3/s", "pacc": "Pa gauge", "pL": "Pa", "F": "N"}
NEWTON_TOL = 1e-3
"""Largest accepted last Newton correction, scaled units (1 kPa, 1 um, ...)."""


@dataclass(frozen=True)
class SimMetrics:
    """Figures of merit of one run (docs/model.md §5).

    Attributes
    ----------
    p_set : float
        Static p_A before the shock (first sample), Pa gauge.
    peak_pA : float
        Largest p_A, Pa gauge.
    delta_p : float
        (peak_pA - p_set) / p_set, - (Eq. 79 on p_A).
    settling_s : float
        Time from the shock onset (first change of the load) after which p_A stays
        within 2 % of its peak excursion of its final value, s; 0 without a shock.
    min_pA, min_pB : float
        Smallest chamber pressures, Pa gauge.
    energy_J : float
        Energy dissipated in valve, tube and viscous friction, J.
    peak_dy_m : float
        Peak position deviation max |y - y(t_0)|, m (the leveling error at the leg).
    rms_y : float
        RMS of y - y(t_0) over the run, m.
    """

    p_set: float
    peak_pA: float
    delta_p: float
    settling_s: float
    min_pA: float
    min_pB: float
    energy_J: float
    peak_dy_m: float
    rms_y: float

    def to_dict(self) -> dict[str, float]:
        """The metrics as a plain dict (SI)."""
        return {k: float(getattr(self, k)) for k in self.__dataclass_fields__}

    def reported(self) -> dict[str, float]:
        """The :data:`REPORTED_METRICS` as a plain dict (SI), in that order."""
        return {k: float(getattr(self, k)) for k in REPORTED_METRICS}


#: The physical metrics a comparison reports of each run, in its columns' order (those of
#: :class:`SimMetrics` without p_set and min_pA); the judged records
#: (:class:`lqg.cost.RunMetrics`, :class:`controllers.evaluation.EvalRow`) carry the run's
#: SimMetrics and read these through.
REPORTED_METRICS = ("delta_p", "peak_pA", "peak_dy_m", "settling_s", "rms_y", "min_pB",
                    "energy_J")


def reported_attribute(record, name: str) -> float:
    """``record.metrics.<name>`` for a name in :data:`REPORTED_METRICS` (the judged
    records' attribute access), else AttributeError."""
    if name in REPORTED_METRICS and "metrics" in record.__dict__:
        return getattr(record.__dict__["metrics"], name)
    raise AttributeError(f"{type(record).__name__!r} object has no attribute {name!r}")


@dataclass(frozen=True)
class SimResult(PlantRun):
    """Result of :func:`simulate`, SI units.

    Attributes
    ----------
    t : ndarray (N,)
        Time, s.
    x : ndarray (N, nx)
        States (``state_names``).
    outputs : ndarray (N, 6)
        pA, pB, pL (Pa), qv (m^3/s), dp_valve (Pa), P_valve (W).
    u : ndarray (N,)
        Valve command held from each sample to the next, V.
    F_L : ndarray (N,)
        Total load W + F, N.
    F : ndarray (N,)
        Shock force F(t), N.
    state_names, output_names : tuple of str
    metrics : SimMetrics
    solver_wall_s : float
        Wall time of the integration alone, s.
    solver : dict
        Integrator settings.
    options : ModelOptions
    params : HSDParams
    """

    t: np.ndarray
    x: np.ndarray
    outputs: np.ndarray
    u: np.ndarray
    F_L: np.ndarray
    F: np.ndarray
    state_names: tuple
    output_names: tuple
    metrics: SimMetrics
    solver_wall_s: float
    solver: dict
    options: ModelOptions
    params: HSDParams
    extra: dict = field(default_factory=dict, compare=False)

    def state(self, name: str) -> np.ndarray:
        """Time series of the state ``name`` (SI)."""
        return self.x[:, self.state_names.index(name)]

    def load_history(self) -> np.ndarray:
        """The load along the cylinder axis W + F at every sample, (N, 1), N."""
        return np.asarray(self.F_L, dtype=float).reshape(self.n_samples, -1)

    def output(self, name: str) -> np.ndarray:
        """Time series of the output ``name`` (SI)."""
        return self.outputs[:, self.output_names.index(name)]

    def to_dataframe(self) -> pd.DataFrame:
        """Columns t,y,v,pA,pB,qc,pacc,pL,F (s, m, m/s, Pa, Pa, m^3/s, Pa, Pa, N).

        Without damper the accumulator is cut off: qc = 0 and pacc is its rest
        pressure (the first sample's p_A).
        """
        passive = "qc" in self.state_names
        pacc = self.state("pa") if passive else np.full(self.t.shape, self.state("pA")[0])
        qc = self.state("qc") if passive else np.zeros(self.t.shape)
        return pd.DataFrame({
            "t": self.t, "y": self.state("y"), "v": self.state("v"), "pA": self.state("pA"),
            "pB": self.state("pB"), "qc": qc, "pacc": pacc, "pL": self.output("pL"), "F": self.F,
        })


def _as_model(model_or_params, options) -> HSDModel:
    if isinstance(model_or_params, HSDModel):
        if options is not None and options != model_or_params.options:
            raise ParameterError("pass options only together with params, not with a built model")
        return model_or_params
    if model_or_params is None or isinstance(model_or_params, HSDParams):
        return build_model(model_or_params, options)
    raise ParameterError(
        f"simulate needs an HSDModel or HSDParams, got {type(model_or_params).__name__}")


def profile_arrays(profile) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, F_L, F) from a LoadProfile-like object or a (t, F_L) pair."""
    if hasattr(profile, "t") and hasattr(profile, "F") and hasattr(profile, "W"):
        t = np.asarray(profile.t, dtype=float)
        F = np.asarray(profile.F, dtype=float) * np.ones_like(t)
        W = np.asarray(profile.W, dtype=float) * np.ones_like(t)
        F_L = W + F
    elif isinstance(profile, (tuple, list)) and len(profile) == 2:
        t = np.asarray(profile[0], dtype=float)
        F_L = np.asarray(profile[1], dtype=float)
        if F_L.shape != t.shape:
            raise ParameterError(f"profile t {t.shape} and F_L {F_L.shape} must have equal shapes")
        F = F_L - F_L[0]
    else:
        raise ParameterError("profile must be a LoadProfile (t, W, F) or a (t, F_L) pair of arrays")
    if t.ndim != 1 or t.size < 2:
        raise ParameterError("profile needs at least two samples (1-D t)")
    if not (np.isfinite(t).all() and np.isfinite(F_L).all()):
        raise ParameterError("profile t and loads must be finite (no NaN/inf)")
    if (np.diff(t) <= 0).any():
        i = int(np.argmax(np.diff(t) <= 0))
        raise ParameterError(f"profile time must be strictly increasing (sample {i + 1}: "
                             f"{float(t[i + 1])!r} s after {float(t[i])!r} s)")
    return t, F_L, F


def _command(u, t: np.ndarray, model: HSDModel) -> np.ndarray:
    if callable(u):
        uu = np.array([float(u(tk)) for tk in t])
    else:
        uu = np.asarray(u, dtype=float)
        if uu.ndim == 0:
            uu = np.full(t.shape, float(uu))
        elif uu.shape != t.shape:
            raise ParameterError(f"command u has shape {uu.shape}, expected {t.shape} (one per output sample)")
    return model.params.check_u(uu) * 1.0


def time_grid(t_profile: np.ndarray, *, dt: float, t_end: float | None) -> np.ndarray:
    """Output samples t0, t0 + dt, ... up to ``t_end`` (default the profile's end), s.

    Parameters
    ----------
    t_profile : ndarray (M,)
        Sample times of the load profile, s; its first entry is t0.
    dt : float
        Output step, s (> 0).
    t_end : float or None
        Last output time, s, at most the profile's last sample; None: the profile's
        end. The grid stops at the last whole step not after ``t_end``.

    Returns
    -------
    ndarray (n + 1,)
        t0 + dt * arange(n + 1), s.

    Raises
    ------
    ParameterError
        dt not > 0, t_end not after t0 or beyond the profile, or shorter than one step.
    """
    t0, t_last = float(t_profile[0]), float(t_profile[-1])
    t_end = t_last if t_end is None else float(t_end)
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"output step dt = {dt!r} s must be > 0")
    if not (t_end > t0):
        raise ParameterError(f"t_end = {t_end!r} s must be after the profile start {t0!r} s")
    if t_end > t_last + 1e-12:
        raise ParameterError(f"t_end = {t_end!r} s is beyond the profile's last sample {t_last!r} s")
    n = int(np.floor((t_end - t0) / dt + 1e-9))
    if n < 1:
        raise ParameterError(f"t_end - t0 = {t_end - t0!r} s is shorter than one step dt = {dt!r} s")
    return step_times(t0=t0, dt=dt, n=n)


def step_times(*, t0: float, dt: float, n: int) -> np.ndarray:
    """t0 + k dt for k = 0..n, s, rounded to the decimals of t0 and dt where those are
    decimal numbers (12 places at most): 0.009 rather than the 0.009000000000000001 of
    9 * 0.001, so that the written times join with a user's clean input times."""
    t = t0 + dt * np.arange(n + 1)
    places = [next((d for d in range(13) if abs(round(v, d) - v) <= 1e-15 * max(abs(v), 1e-300)),
                   None) for v in (float(t0), float(dt))]
    if None in places:
        return t
    return np.round(t, max(places))


def settling_time(t: np.ndarray, pA: np.ndarray, F_L: np.ndarray, *, band: float = 0.02) -> float:
    """Settling time of p_A (docs/model.md §5), s.

    Time from the first change of the load to the last sample at which
    |pA - pA_final| exceeds ``band`` times the peak excursion max|pA - pA_final|;
    0 when the load never changes or p_A never moves. The onset is the sample before
    the first change of F_L.

    Parameters
    ----------
    t : ndarray (N,)
        Sample times, s.
    pA : ndarray (N,)
        Piston-side pressure, Pa (gauge or absolute: only differences count).
    F_L : ndarray (N,)
        Total load, N; only its first change (relative 1e-9) is used.
    band : float
        Settling band as a fraction of the peak excursion, - (default 0.02).

    Returns
    -------
    float
        Settling time, s (>= 0).
    """
    changed = np.nonzero(np.abs(F_L - F_L[0]) > 1e-9 * max(1.0, abs(F_L[0])))[0]
    if changed.size == 0:
        return 0.0
    t_on = t[max(changed[0] - 1, 0)]
    dev = np.abs(pA - pA[-1])
    peak = dev.max()
    if peak == 0.0:
        return 0.0
    outside = np.nonzero(dev > band * peak)[0]
    return float(max(t[outside[-1]] - t_on, 0.0)) if outside.size else 0.0


def compute_metrics(model: HSDModel, t, x, outputs, F_L, *, compile: bool = False) -> SimMetrics:
    """:class:`SimMetrics` of a run (SI arrays shaped (time, channel)).

    p_set is the first sample's p_A, delta_p = (max p_A - p_set) / p_set (Eq. 79),
    settling by :func:`settling_time` with a 2 % band, energy from
    :func:`hydraulics.energy.dissipated_energy`, the deflection dy = y - y(t_0) as its
    peak max |dy| and its RMS.

    Parameters
    ----------
    model : Plant
        The one-leg plant that produced the run (states y, pA, pB by name).
    t : ndarray (N,)
        Sample times, s.
    x : ndarray (N, nx)
        States, SI (``model.state_names``).
    outputs : ndarray (N, 6)
        Model outputs (``model.output_names``), SI.
    F_L : ndarray (N,)
        Total load along the cylinder axis, N.
    compile : bool
        Evaluate the dissipated power through a compiled map (long runs).

    Returns
    -------
    SimMetrics
    """
    from hydraulics.energy import dissipated_energy

    pA = x[:, model.index("pA")]
    p_set = float(pA[0])
    peak = float(pA.max())
    diss = dissipated_energy(model, t=t, x=x, outputs=outputs, compile=compile)
    y = x[:, model.index("y")]
    dy = y - y[0]
    return SimMetrics(
        p_set=p_set, peak_pA=peak, delta_p=(peak - p_set) / p_set,
        settling_s=settling_time(t, pA, F_L), min_pA=float(pA.min()),
        min_pB=float(x[:, model.index("pB")].min()), energy_J=float(diss["total"][-1]),
        peak_dy_m=float(np.max(np.abs(dy))), rms_y=float(np.sqrt(np.mean(dy * dy))),
    )


class PhysicsError(SolverError):
    """The run left the model's physical domain: finer steps cannot help, no fallback."""


class CavitationError(PhysicsError):
    """A chamber pressure fell below the oil's vapour pressure: the model is not valid."""


def _first_cavitation(model: HSDModel, p: np.ndarray) -> tuple[int, int] | None:
    """(index, chamber) of the first row of ``p`` (N, chambers, Pa gauge) below vapour."""
    oil = model.legs[0].params.oil
    bad = (p + oil.p_atm) < oil.p_vapour_abs
    rows = np.nonzero(bad.any(axis=1))[0]
    if rows.size == 0:
        return None
    k = int(rows[0])
    return k, int(np.argmax(bad[k]))


def _cavitation_error(model: HSDModel, chamber: int, p_gauge: float, when: str) -> CavitationError:
    oil = model.legs[0].params.oil
    return CavitationError(
        f"cavitation in chamber {model.chamber_names[chamber]} at t = {when}: absolute pressure "
        f"{p_gauge + oil.p_atm:.6g} Pa below the vapour pressure {oil.p_vapour_abs:.6g} Pa "
        "(the model is not valid there; reduce the shock or raise p_B0)")


def check_cavitation(model: HSDModel, t: np.ndarray, x: np.ndarray, *,
                     pmin: np.ndarray | None = None) -> None:
    """Raise CavitationError (a SolverError) when p_A or p_B falls below vapour pressure.

    Parameters
    ----------
    model : Plant
        Any plant; its ``pressure_index`` names the chamber pressures.
    t : ndarray (N,)
        Sample times, s.
    x : ndarray (N, nx)
        States (SI); the columns ``model.pressure_index`` are p_A, p_B (Pa gauge).
    pmin : ndarray (N - 1, n_chambers), optional
        Smallest chamber pressures inside each interval (Pa gauge; the integrator's stage values,
        ``interval_function(..., track_min=True)``); the earlier of a sample and an
        interval below the vapour pressure is reported.
    """
    cols = list(model.pressure_index)
    hit = _first_cavitation(model, x[:, cols])
    hit_i = None if pmin is None else _first_cavitation(model, np.asarray(pmin, dtype=float))
    if hit_i is not None and (hit is None or hit_i[0] < hit[0]):
        k, c = hit_i
        raise _cavitation_error(model, c, float(pmin[k, c]),
                                f"{t[k]:.6g}..{t[k + 1]:.6g} s (inside an output interval)")
    if hit is not None:
        k, c = hit
        raise _cavitation_error(model, c, float(x[k, cols[c]]), f"{t[k]:.6g} s")


def simulate(model_or_params: HSDModel | HSDParams | None = None, *, profile,
             u: float | np.ndarray | Callable[[float], float] = 5.0,
             t_end: float | None = None, dt: float = 1e-3, method: str = "sdirk3",
             substeps: int = 2, newton: int = 2, compile: bool | str = "auto",
             fallback: bool = True, options: ModelOptions | None = None,
             x0: np.ndarray | None = None,
             progress: Callable[[int, int], None] | None = None) -> SimResult:
    """Simulate the actuator + damper over a load profile.

    Parameters
    ----------
    model_or_params : HSDModel or HSDParams, optional
        A built model, or parameters (then ``options`` selects the model; default
        ``ModelOptions()``).
    profile : LoadProfile or (t, F_L)
        Load along the cylinder axis: a ``loads.profiles.LoadProfile`` (t s, W N,
        F N) or a pair of arrays (t in s, F_L = W + F in N). Linear between samples.
    u : float, array (N,) or callable
        Valve command, V, in 0..u_max: a constant, one value per output sample, or
        u(t); held constant over each output interval. Ignored without damper.
    t_end : float, optional
        End time, s (default the profile's last sample).
    dt : float
        Output step, s (default 1 ms).
    method : {"sdirk3", "bdf", "radau"}
        ``"sdirk3"``: the fixed-step implicit CasADi integrator; ``"bdf"``/``"radau"``:
        ``scipy.integrate.solve_ivp`` on the same equations (rtol = atol = 1e-8 in
        scaled states; slow, for reference).
    substeps : int
        SDIRK steps per output interval.
    newton : int
        Simplified-Newton iterations per SDIRK stage.
    compile : bool or "auto"
        Compile the interval function to C (cached; the CasADi VM where no compiler is
        there); "auto" (default): for a run of at least :data:`AUTO_COMPILE_STEPS` steps
        or a function whose short runs, this one included, spend its compile's time in
        the VM (:func:`hydraulics.build_cache.worth_compiling`; the VM gives the same
        numbers).
    fallback : bool
        When the Newton iteration fails to converge, rerun with 4 x the substeps and one
        more iteration, then, if that fails too, with 16 x and then 64 x the substeps and
        two more iterations, before raising SolverError (``solver["fallback_used"]`` says so;
        ``solver["substeps"]`` and ``solver["newton"]`` are those of the run returned).
    options : ModelOptions, optional
        Only with ``HSDParams``.
    x0 : ndarray, optional
        Initial state (SI); default the rest state of the first sample's load.
    progress : callable, optional
        ``progress(done, total)`` after each horizon piece (output intervals done of
        the run's total; sdirk3 only), e.g. to drive a progress bar.

    Returns
    -------
    SimResult

    Raises
    ------
    ParameterError, LimitError
        Bad profile, time settings or command outside 0..u_max.
    SolverError
        Newton iteration not converged or NaN (with the time reached and why; after
        the fallback, both attempts are named).
    CavitationError
        (a SolverError) p_A or p_B below the vapour pressure at a sample or at any
        stage value inside an interval (chamber and time named); no fallback.

    Warns
    -----
    AccumulatorInactiveWarning
        Precharge above the static p_A: the accumulator takes no oil.
    """
    model = _as_model(model_or_params, options)
    tp, FLp, Fp = profile_arrays(profile)
    t = time_grid(tp, dt=dt, t_end=t_end)
    F_L = np.interp(t, tp, FLp)
    F = np.interp(t, tp, Fp)
    passive = model.options.damper == "passive"
    uu = _command(u, t, model) if passive else np.zeros(t.shape)
    if x0 is None:
        x0 = equilibrium(model, W=float(F_L[0]), u=float(uu[0]))
    else:
        x0 = np.asarray(x0, dtype=float).ravel()
        if x0.shape != (model.nx,):
            raise ParameterError(f"x0 must have {model.nx} entries {model.state_names}")
    precharge_check(model, p_work=float(x0[2]))
    if method == "sdirk3":
        x, wall, solver = integrate(model, t=t, x0=x0, u=uu, loads=F_L, substeps=substeps,
                                    newton=newton, compile=compile, fallback=fallback,
                                    progress=progress)
    elif method in ("bdf", "radau"):
        # solve_ivp's names are "BDF" and "Radau" (method.upper() gave "RADAU": fixed)
        x, wall, solver = _scipy_run(model, t, x0, uu, F_L,
                                     method={"bdf": "BDF", "radau": "Radau"}[method])
        check_cavitation(model, t, x)
    else:
        raise ParameterError(f"method = {method!r} is not one of 'sdirk3', 'bdf', 'radau'")
    big = bool(solver.get("compiled", compile)) and t.size > _COMPILE_PIECES_FROM
    outs = _outputs(model, x, uu, F_L, compile=big)
    metrics = compute_metrics(model, t, x, outs, F_L, compile=big)
    return SimResult(t=t, x=x, outputs=outs, u=uu, F_L=F_L, F=F, state_names=model.state_names,
                     output_names=model.output_names, metrics=metrics, solver_wall_s=wall,
                     solver=solver, options=model.options, params=model.params)


#: ``compile="auto"``: compile the integrator to C when the run has at least this many
#: steps, or when :func:`hydraulics.build_cache.worth_compiling` says so (compiled already,
#: or its runs with this cache, this one included, spend as long in CasADi's virtual
#: machine as its compile would take): a short run goes through the VM, the same numbers
#: to the last bit. Measured (empty cache): the one-leg
#: interval compiles in 0.55 s and saves ~8 us per step (2000 steps: 10 ms compiled,
#: 26 ms in the VM); the footed platform's compiles in 2-4 s at -O1 and saves ~0.2 ms per
#: step. A single run pays for its compile from some 70 000 and 20 000 steps.
AUTO_COMPILE_STEPS = 50_000


def integrate(plant: Plant, *, t: np.ndarray, x0: np.ndarray, u: np.ndarray, loads: np.ndarray,
              substeps: int = 2, newton: int = 2, compile: bool | str = "auto",
              fallback: bool = True,
              progress: Callable[[int, int], None] | None = None,
              monitor: Callable[[np.ndarray, np.ndarray], None] | None = None) -> tuple:
    """Integrate any plant over the output grid t with the SDIRK3 horizon and its fallback.

    Parameters
    ----------
    plant : Plant
    t : ndarray (N,)
        Uniform output grid, s.
    x0 : ndarray (nx,)
        Initial state, SI.
    u : ndarray (N,) or (N, nu)
        Inputs per sample (held over each interval), V.
    loads : ndarray (N,) or (N, nF)
        Loads per sample (linear in between), the plant's load units.
    substeps, newton, compile, fallback, progress
        As :func:`simulate`.
    monitor : callable, optional
        ``monitor(t_rows, x_rows)`` on each piece's converged samples (times in s, states
        SI) before any failure is reported, so that it can raise the physical cause
        first (a platform tipping over).

    Returns
    -------
    tuple
        ``(x (N, nx), solver_wall_s, solver dict)``.

    Raises
    ------
    SolverError, CavitationError
        As :func:`simulate`.
    """
    tiered = None   # the interval whose time in the VM counts towards compiling it
    if compile == "auto":
        compile = t.size - 1 >= AUTO_COMPILE_STEPS
        if not compile:
            tiered = interval_function(plant, dt=float(t[1] - t[0]), substeps=int(substeps),
                                       newton=int(newton), track_min=True)
            compile = worth_compiling(tiered, steps=t.size - 1)
    compile = bool(compile)
    # (refinement of the output grid, Newton iterations); refining the grid r-fold
    # with the same substeps is r x the substeps per output interval (same loads,
    # same command, same steps) without compiling an r x larger function
    attempts = [(1, int(newton))]
    if fallback:
        # the second rescue level is for the turbulent orifice at a nearly closed
        # valve (u ~ 0.1 V) under a multi-kN shock: it needs ~16x the default
        # substeps where the load steps (measured: 4 kN at 0.1 V, 8 kN at 0.03-0.2 V);
        # the third for the footed platform with sealed legs (inactive accumulators)
        # under a controller's valve schedule on the e-stop: 16x failed there (Newton
        # correction 0.0087 at 0.826 s), 64x goes through
        attempts += [(4, int(newton) + 1), (16, int(newton) + 2), (64, int(newton) + 2)]
    failures = []
    for i, (refine, nw) in enumerate(attempts):
        try:
            x, wall, solver, pmin = _sdirk_refined(plant, t, x0, u, loads, refine=refine,
                                                   substeps=int(substeps), newton=nw,
                                                   compile=compile, progress=progress,
                                                   monitor=monitor)
            solver["fallback_used"] = i > 0
            if tiered is not None and not compile and i == 0:
                ran_in_vm(tiered, wall, steps=t.size - 1)
            break
        except PhysicsError:
            raise  # physics, not numerics: finer steps do not help
        except SolverError as exc:
            if i == len(attempts) - 1:
                if not failures:
                    raise
                raise SolverError(f"{exc} (earlier attempts: {'; '.join(failures)})") from exc
            failures.append(str(exc))
    check_cavitation(plant, t, x, pmin=pmin)
    return x, wall, solver


def _outputs(model: HSDModel, x: np.ndarray, uu: np.ndarray, F_L: np.ndarray, *,
             compile: bool = False) -> np.ndarray:
    """model.outputs at every sample, (N, n_out), through a cached map of CHUNK samples."""
    return map_rows(model.outputs, [x, uu, F_L], cache=model.cache,
                    key=("outputs_map", CHUNK, bool(compile)),
                    compile=compiled if compile else None)


_COMPILE_PIECES_FROM = 4 * CHUNK
"""Runs of at least this many intervals also compile the full piece and the outputs map
(~0.5 s once per model and step, cached on disk; saves ~20 % of a long run)."""


def _cached(model: HSDModel, key, build):
    fun = model.cache.get(key)
    if fun is None:
        fun = model.cache[key] = build()
    return fun


def _sdirk_refined(model: HSDModel, t, x0, uu, F_L, *, refine: int, substeps: int,
                   newton: int, compile: bool, progress=None, monitor=None):
    """:func:`_sdirk_run` on the output grid refined ``refine``-fold, decimated back.

    The load is linear and the command constant within each output interval, so the
    refined run takes exactly the steps of ``refine * substeps`` substeps per interval.
    Failure messages name times on the refined grid.
    """
    if refine == 1:
        return _sdirk_run(model, t, x0, uu, F_L, substeps=substeps, newton=newton,
                          compile=compile, progress=progress, monitor=monitor)
    N = t.size - 1
    dt = float(t[1] - t[0])
    tf = t[0] + (dt / refine) * np.arange(N * refine + 1)
    uu, F_L = np.asarray(uu, dtype=float), np.asarray(F_L, dtype=float)
    uf = np.concatenate([np.repeat(uu[:-1], refine, axis=0), uu[-1:]])
    Ff = np.interp(tf, t, F_L) if F_L.ndim == 1 else np.column_stack(
        [np.interp(tf, t, F_L[:, j]) for j in range(F_L.shape[1])])
    xf, wall, solver, pminf = _sdirk_run(
        model, tf, x0, uf, Ff, substeps=substeps, newton=newton, compile=compile,
        shared_step=True,
        progress=None if progress is None else (lambda d, n: progress(d // refine, n // refine)),
        monitor=monitor, describe=f"{refine * substeps} substeps per output interval ({refine}-fold refined "
                 f"grid) and {newton} Newton iterations")
    solver.update(dt=dt, substeps=refine * substeps, grid_refinement=refine)
    return xf[::refine], wall, solver, pminf.reshape(N, refine, -1).min(axis=1)


def _sdirk_run(model: HSDModel, t, x0, uu, F_L, *, substeps: int, newton: int,
               compile: bool, shared_step: bool = False, describe: str | None = None,
               progress=None, monitor=None) -> tuple:
    """The SDIRK horizon in ``mapaccum`` pieces; SolverError on NaN or unconverged Newton.

    The interval function (compiled to C when asked) tracks the smallest chamber
    pressures inside each interval, so that the cavitation guard sees every stage
    value, not only the output samples. The horizon runs as cached ``mapaccum``
    functions of power-of-two lengths (building one over the whole horizon costs
    about as much as integrating it), called through CasADi's numeric buffers into
    preallocated arrays, and stops at the first piece that fails. ``shared_step`` (the
    rescue levels of :func:`integrate`): the interval and the pieces take the step as an
    input, so that every refinement with the same Newton count is one compile of each
    (the same numbers to rounding).
    """
    dt = float(t[1] - t[0])
    # with a shared step, the functions are those of any step (the key without dt)
    fkey = ("tracked", None if shared_step else dt, int(substeps), int(newton), bool(compile))

    def interval():
        return interval_function(model, dt=None if shared_step else dt, substeps=substeps,
                                 newton=newton, track_min=True)

    fun = _cached(model, fkey, lambda: compiled(interval()) if compile else interval())
    N = t.size - 1
    # the step, an input of every step's function taken once per piece
    step_input = dict(constants=(4,)) if shared_step else {}

    # compiling the long piece (and the outputs map) pays off from a few chunks on; a
    # rescue level, which few runs take, compiles its piece from a long run's length, the
    # length from which a run compiles its interval
    big = compile and N >= (AUTO_COMPILE_STEPS if shared_step else _COMPILE_PIECES_FROM)

    def piece(n):
        if n == CHUNK and big:
            # the full-length piece compiled as a whole: a C loop, ~20 % faster than
            # the CasADi VM stepping through the compiled interval function
            return compiled(piece_function(interval(), n, n_carry=1, name="hsd_horizon",
                                           **step_input))
        return piece_function(fun, n, n_carry=1, name="hsd_horizon", **step_input)

    nch = len(model.pressure_index)
    u_in = np.asarray(uu[:-1], dtype=float)
    F0, F1 = np.asarray(F_L[:-1], dtype=float), np.asarray(F_L[1:], dtype=float)
    wall = [0.0]
    t_piece = [time.perf_counter()]

    def after(i0, n, res):
        wall[0] += time.perf_counter() - t_piece[0]
        Xn, corr, pmin = res
        finite = np.isfinite(Xn[i0:i0 + n]).all(axis=1)
        bad = np.nonzero(~finite | ~(corr[i0:i0 + n, 0] <= NEWTON_TOL))[0]
        if monitor is not None:
            ok = int(bad[0]) if bad.size else n
            monitor(t[i0 + 1:i0 + 1 + ok], Xn[i0:i0 + ok])
        # a cavitating chamber usually makes the Newton iteration fail right after:
        # report the cause (cavitation) when it comes first
        # (only intervals before a failed one: a diverging iteration gives garbage)
        cav = _first_cavitation(model, pmin[i0:i0 + (int(bad[0]) if bad.size else n)])
        if cav is not None:
            k = i0 + cav[0]
            raise _cavitation_error(model, cav[1], float(pmin[k, cav[1]]),
                                    f"{t[k]:.6g}..{t[k + 1]:.6g} s")
        if bad.size:
            k = i0 + int(bad[0])
            why = "NaN/inf state" if not finite[bad[0]] else (
                f"Newton correction {corr[k, 0]:.3g} > {NEWTON_TOL:g} (scaled units) not converged")
            raise SolverError(
                f"integration failed in the interval {t[k]:.6g}..{t[k + 1]:.6g} s "
                f"(reached t = {t[k]:.6g} s of {t[-1]:.6g} s) with "
                f"{describe or f'{substeps} substeps and {newton} Newton iterations'}: {why}")
        if progress is not None:
            progress(i0 + n, N)
        t_piece[0] = time.perf_counter()

    def cached_piece(n):
        return _cached(model, fkey + ("mapaccum", n, n == CHUNK and big), lambda: piece(n))

    for n in set(pieces(N)):
        cached_piece(n)  # built before the clock starts
    t_piece[0] = time.perf_counter()
    Xn, corr, pmin = run_horizon(
        n=N, carry0=[x0], sequences=[u_in, F0, F1], piece=cached_piece,
        constants=[np.array([dt])] if shared_step else [],
        n_out=(model.nx, 1, nch), after_piece=after)
    X = np.vstack([np.asarray(x0, dtype=float)[None, :], Xn])
    corr = corr[:, 0]
    wall = wall[0]
    solver = dict(method="sdirk3 (Alexander, order 3, L-stable)", dt=dt, substeps=substeps,
                  newton=newton, newton_tol=NEWTON_TOL, compiled=compile,
                  max_newton_correction=float(corr.max()) if corr.size else 0.0,
                  min_pA_internal=float(pmin[:, 0].min()), min_pB_internal=float(pmin[:, 1].min()))
    return X, wall, solver, pmin


def _scipy_run(model: HSDModel, t, x0, uu, F_L, *, method: str, rtol: float = 1e-8,
               atol: float = 1e-8) -> tuple[np.ndarray, float, dict]:
    """solve_ivp on the scaled equations; the command is held per output interval."""
    from scipy.integrate import solve_ivp

    s = model.state_scale
    f, jx = model.f, model.jac_x
    S, Sinv = np.diag(s), np.diag(1.0 / s)
    dt = t[1] - t[0]

    def u_at(tt):
        k = min(int((tt - t[0]) / dt + 1e-9), t.size - 2)
        return uu[k]

    def rhs(tt, z):
        return np.asarray(f(z * s, u_at(tt), np.interp(tt, t, F_L)), dtype=float).ravel() / s

    def jac(tt, z):
        return Sinv @ np.asarray(jx(z * s, u_at(tt), np.interp(tt, t, F_L)), dtype=float) @ S

    t_wall = time.perf_counter()
    r = solve_ivp(rhs, (t[0], t[-1]), x0 / s, method=method, t_eval=t, rtol=rtol, atol=atol,
                  jac=jac, max_step=dt)
    wall = time.perf_counter() - t_wall
    if not r.success:
        reached = r.t[-1] if r.t.size else t[0]
        raise SolverError(f"solve_ivp {method} failed at t = {reached:.6g} s: {r.message}")
    return (r.y * s[:, None]).T, wall, dict(method=f"solve_ivp {method}", rtol=rtol, atol=atol,
                                            scaled=True, max_step=dt, nfev=int(r.nfev))


def simulate_scipy(model: HSDModel, *, profile, u=5.0, t_end=None, dt=1e-3,
                   method: str = "BDF", rtol: float = 1e-8, atol: float = 1e-8) -> dict[str, Any]:
    """Reference solution of the same equations with ``solve_ivp``.

    Parameters
    ----------
    model : HSDModel
    profile, u, t_end, dt
        As in :func:`simulate`.
    method : {"BDF", "Radau"}
    rtol, atol : float
        Tolerances on the scaled states (mm, MPa, ...).

    Returns
    -------
    dict
        ``t`` (N,) s, ``x`` (N, nx) SI, ``wall_s`` s, ``solver`` settings.
    """
    tp, FLp, _ = profile_arrays(profile)
    t = time_grid(tp, dt=dt, t_end=t_end)
    F_L = np.interp(t, tp, FLp)
    uu = _command(u, t, model) if model.options.damper == "passive" else np.zeros(t.shape)
    x0 = equilibrium(model, W=float(F_L[0]), u=float(uu[0]))
    x, wall, solver = _scipy_run(model, t, x0, uu, F_L, method=method, rtol=rtol, atol=atol)
    return {"t": t, "x": x, "wall_s": wall, "solver": solver}


__all__ = [
    "COLUMNS",
    "REPORTED_METRICS",
    "UNITS",
    "CavitationError",
    "SimMetrics",
    "SimResult",
    "check_cavitation",
    "compute_metrics",
    "reported_attribute",
    "settling_time",
    "simulate",
    "simulate_scipy",
    "step_function",
    "step_times",
    "time_grid",
]
