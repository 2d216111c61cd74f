"""Time simulation of the nonlinear actuator + damper model over a load profile.

:func:`simulate` starts from the rest state of the first sample's load
(:func:`hydraulics.model.equilibrium`), integrates with the implicit SDIRK scheme of
:mod:`hydraulics.integrator` (one CasADi ``mapaccum`` over the horizon, compiled to C
when possible) and returns a :class:`SimResult` in SI units. :func:`simulate_scipy`
integrates the same equations with ``scipy.integrate.solve_ivp`` (reference for tests
and the benchmark).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import pandas as pd

from hydraulics.integrator import compiled, interval_function, step_function
from hydraulics.model import HSDModel, ModelOptions, build_model, equilibrium, precharge_check
from hydraulics.params import HSDParams
from rbs_hsd.errors import ParameterError, SolverError

COLUMNS = ("t", "y", "v", "pA", "pB", "qc", "pacc", "pL", "F")
UNITS = {"t": "s", "y": "m", "v": "m/s", "pA": "Pa gauge", "pB": "Pa gauge",
         "qc": "m^3/s", "pacc": "Pa gauge", "pL": "Pa", "F": "N"}
NEWTON_TOL = 1e-3
"""Largest accepted last Newton correction, scaled units (1 kPa, 1 um, ...)."""


@dataclass(frozen=True)
class SimMetrics:
    """Figures of merit of one run (MODEL-NOTES 4).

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
    """

    p_set: float
    peak_pA: float
    delta_p: float
    settling_s: float
    min_pA: float
    min_pB: float
    energy_J: float

    def to_dict(self) -> dict[str, float]:
        """The metrics as a plain dict (SI)."""
        return {k: float(getattr(self, k)) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class SimResult:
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


def _profile_arrays(profile) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
                             f"{t[i + 1]!r} s after {t[i]!r} s)")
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
    """Output samples t0, t0 + dt, ... up to ``t_end`` (default the profile's end), s."""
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
    return t0 + dt * np.arange(n + 1)


def settling_time(t: np.ndarray, pA: np.ndarray, F_L: np.ndarray, *, band: float = 0.02) -> float:
    """Settling time of p_A (MODEL-NOTES 4), s.

    Time from the first change of the load to the last sample at which
    |pA - pA_final| exceeds ``band`` times the peak excursion max|pA - pA_final|;
    0 when the load never changes or p_A never moves.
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


def compute_metrics(model: HSDModel, t, x, outputs, F_L) -> SimMetrics:
    """:class:`SimMetrics` of a run (SI arrays shaped (time, channel))."""
    from hydraulics.energy import dissipated_energy

    pA = x[:, 2]
    p_set = float(pA[0])
    peak = float(pA.max())
    diss = dissipated_energy(model, t=t, x=x, outputs=outputs)
    return SimMetrics(
        p_set=p_set, peak_pA=peak, delta_p=(peak - p_set) / p_set,
        settling_s=settling_time(t, pA, F_L), min_pA=float(pA.min()),
        min_pB=float(x[:, 3].min()), energy_J=float(diss["total"][-1]),
    )


def check_cavitation(model: HSDModel, t: np.ndarray, x: np.ndarray) -> None:
    """Raise SolverError when p_A or p_B falls below the vapour pressure (absolute)."""
    oil = model.params.oil
    for name, col in (("A (piston side)", 2), ("B (rod side)", 3)):
        p_abs = x[:, col] + oil.p_atm
        bad = np.nonzero(p_abs < oil.p_vapour_abs)[0]
        if bad.size:
            k = bad[0]
            raise SolverError(
                f"cavitation in chamber {name} at t = {t[k]:.6g} s: absolute pressure "
                f"{p_abs[k]:.6g} Pa below the vapour pressure {oil.p_vapour_abs:.6g} Pa "
                "(the model is not valid there; reduce the shock or raise p_B0)"
            )


def simulate(model_or_params: HSDModel | HSDParams | None = None, *, profile,
             u: float | np.ndarray | Callable[[float], float] = 5.0,
             t_end: float | None = None, dt: float = 1e-3, method: str = "sdirk3",
             substeps: int = 2, newton: int = 2, compile: bool = True, fallback: bool = True,
             options: ModelOptions | None = None, x0: np.ndarray | None = None) -> SimResult:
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
    compile : bool
        Compile the interval function to C (cached); falls back to the CasADi VM.
    fallback : bool
        When the Newton iteration fails to converge, rerun once with 4 x the substeps
        and one more iteration before raising SolverError.
    options : ModelOptions, optional
        Only with ``HSDParams``.
    x0 : ndarray, optional
        Initial state (SI); default the rest state of the first sample's load.

    Returns
    -------
    SimResult

    Raises
    ------
    ParameterError, LimitError
        Bad profile, time settings or command outside 0..u_max.
    SolverError
        Newton iteration not converged or NaN (with the time reached), cavitation.

    Warns
    -----
    AccumulatorInactiveWarning
        Precharge above the static p_A: the accumulator takes no oil.
    """
    model = _as_model(model_or_params, options)
    tp, FLp, Fp = _profile_arrays(profile)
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
        attempts = [(int(substeps), int(newton))]
        if fallback:
            attempts.append((4 * int(substeps), int(newton) + 1))
        for i, (sub, nw) in enumerate(attempts):
            try:
                x, wall, solver = _sdirk_run(model, t, x0, uu, F_L, substeps=sub, newton=nw,
                                             compile=compile)
                solver["fallback_used"] = i > 0
                break
            except SolverError:
                if i == len(attempts) - 1:
                    raise
    elif method in ("bdf", "radau"):
        x, wall, solver = _scipy_run(model, t, x0, uu, F_L, method=method.upper())
    else:
        raise ParameterError(f"method = {method!r} is not one of 'sdirk3', 'bdf', 'radau'")
    check_cavitation(model, t, x)
    outs = np.asarray(model.outputs.map(t.size)(x.T, uu.reshape(1, -1), F_L.reshape(1, -1)),
                      dtype=float).T
    metrics = compute_metrics(model, t, x, outs, F_L)
    return SimResult(t=t, x=x, outputs=outs, u=uu, F_L=F_L, F=F, state_names=model.state_names,
                     output_names=model.output_names, metrics=metrics, solver_wall_s=wall,
                     solver=solver, options=model.options, params=model.params)


def _sdirk_run(model: HSDModel, t, x0, uu, F_L, *, substeps: int, newton: int,
               compile: bool) -> tuple[np.ndarray, float, dict]:
    """The SDIRK horizon as one mapaccum; SolverError on NaN or unconverged Newton."""
    dt = float(t[1] - t[0])
    fun = interval_function(model, dt=dt, substeps=substeps, newton=newton)
    if compile:
        ckey = ("compiled", dt, int(substeps), int(newton))
        if ckey not in model.cache:
            model.cache[ckey] = compiled(fun)
        fun = model.cache[ckey]
    N = t.size - 1
    sim = fun.mapaccum("hsd_horizon", N)
    t_wall = time.perf_counter()
    X, C = sim(x0, uu[:-1].reshape(1, -1), F_L[:-1].reshape(1, -1), F_L[1:].reshape(1, -1))
    wall = time.perf_counter() - t_wall
    X = np.asarray(X, dtype=float).T
    corr = np.asarray(C, dtype=float).ravel()
    finite = np.isfinite(X).all(axis=1)
    bad = np.nonzero(~finite | ~(corr <= NEWTON_TOL))[0]
    if bad.size:
        k = bad[0]
        why = "NaN/inf state" if not finite[k] else (
            f"Newton correction {corr[k]:.3g} > {NEWTON_TOL:g} (scaled units) not converged")
        raise SolverError(
            f"integration failed in the interval {t[k]:.6g}..{t[k + 1]:.6g} s "
            f"(reached t = {t[k]:.6g} s of {t[-1]:.6g} s) with {substeps} substeps and "
            f"{newton} Newton iterations: {why}")
    solver = dict(method="sdirk3 (Alexander, order 3, L-stable)", dt=dt, substeps=substeps,
                  newton=newton, newton_tol=NEWTON_TOL, compiled=compile,
                  max_newton_correction=float(corr.max()) if corr.size else 0.0)
    return np.vstack([x0, X]), wall, solver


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
    tp, FLp, _ = _profile_arrays(profile)
    t = time_grid(tp, dt=dt, t_end=t_end)
    F_L = np.interp(t, tp, FLp)
    uu = _command(u, t, model) if model.options.damper == "passive" else np.zeros(t.shape)
    x0 = equilibrium(model, W=float(F_L[0]), u=float(uu[0]))
    x, wall, solver = _scipy_run(model, t, x0, uu, F_L, method=method, rtol=rtol, atol=atol)
    return {"t": t, "x": x, "wall_s": wall, "solver": solver}


__all__ = ["simulate", "simulate_scipy", "SimResult", "SimMetrics", "step_function",
           "settling_time", "compute_metrics", "check_cavitation", "time_grid", "COLUMNS", "UNITS"]
