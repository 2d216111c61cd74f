"""Comparison study (paper Figure 22 analogue): no damper vs every fixed command vs LQG.

Scenarios (one LQG design each, all runs of a scenario judged by that design's J):

* ``force_<N>``: rectangular pulses of N newton for 0.2 s (start 0.1 s) on the default
  leg (W = 7.5 kN), horizon ``t_end`` (default 1 s: the slowest passive mode,
  -18 1/s, has decayed to 2 % by then);
* ``irregular``: :func:`loads.profiles.irregular` with ``seed`` (10 shocks of
  -1..+1 kN, 5 s);
* ``robot``: the default bricklaying cycle's most loaded leg (loads/), a window of
  ``ROBOT_WINDOW`` s starting 0.5 s before its largest |F| (the whole 80 s cycle is
  kept out of the default study for speed). The window's load at its start becomes the
  static load W (the run starts at rest there), and the moved mass is W / g
  (:meth:`hydraulics.params.HSDParams.for_leg`).

LQG design per scenario: clipped-optimal control about the best passive command
(docs/model.md §6: "best" = least J). J depends on the design's nominal valve (its input
is the drop above R_nom q_c), so the nominal is found as a fixed point: design at
u0 = 5 V, u0 <- the grid command of least J, redesign, until u0 repeats (at most
``MAX_NOMINAL_ITER`` designs). The mapping falls back to the nominal command on
wrong-sign requests and has no flow dead band (with the nominal fall-back the dead
band only kept requests from being realised at small flows; measured on force_5000:
J/J_best 1.011 with the 0.05 L/min dead band, 0.999 without).

Where LQG sits on the trade-off curve (delta_p against peak |dy|, :func:`tradeoff`), with the
force-balance bound r = (A_A dp_A,peak + k_B dy_peak) / dF >= 1 and the measured r of every
setting: ``docs/design-notes/lqg.md``.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from hydraulics.params import HSDParams
from loads.profiles import LoadProfile
from loads.scenarios import FORCES, ROBOT_WINDOW, load_cases, robot_window
from rbs_hsd.errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from lqg.design import LQGDesign

COLUMNS = ("scenario", "controller", "u_V", "J", "delta_p", "peak_pA", "peak_dy_m",
           "settling_s", "rms_y", "min_pB", "energy_J")
UNITS = {"scenario": "-", "controller": "-", "u_V": "V", "J": "-", "delta_p": "-",
         "peak_pA": "Pa gauge", "peak_dy_m": "m", "settling_s": "s", "rms_y": "m",
         "min_pB": "Pa gauge", "energy_J": "J"}
PASSIVE_GRID = tuple(np.round(np.arange(0.5, 10.0 + 1e-9, 0.5), 10))
MAX_NOMINAL_ITER = 4
#: Semi-active mapping of the study's LQG (see module docstring).
SEMIACTIVE = {"fallback": "nominal", "q_deadband": 0.0}


@dataclass(frozen=True)
class Scenario:
    """One load case.

    Attributes
    ----------
    name : str
        ``force_<N>``, ``irregular`` or ``robot``.
    profile : loads.profiles.LoadProfile
        Load along the cylinder axis.
    params : hydraulics.params.HSDParams
        The leg that carries it (static load and moved mass: ``for_leg``).
    """

    name: str
    profile: LoadProfile
    params: HSDParams


def robot_scenario(*, window: float = ROBOT_WINDOW, params=None, brick_mass: float | None = None,
                   motion: str = "quintic") -> Scenario:
    """The robot load case (:func:`loads.scenarios.robot_window`) on the leg that carries it.

    Parameters
    ----------
    window : float
        Length of the window, s.
    params : HSDParams, optional
        Base parameters; they carry the window's starting leg load
        (:meth:`hydraulics.params.HSDParams.for_leg`).
    brick_mass : float, optional
        Payload (brick) mass, kg.
    motion : {"quintic", "minimum_jerk", "trapezoidal"}
        Velocity profile of the robot's moves.
    """
    from hydraulics.params import HSDParams

    prof = robot_window(window=window, brick_mass=brick_mass, motion=motion)
    base = params if params is not None else HSDParams()
    return Scenario("robot", prof, base.for_leg(prof.W))


def scenarios(*, forces=FORCES, include_irregular: bool = True, include_robot: bool = True,
              seed: int = 0, t_end: float | None = None, params=None) -> list[Scenario]:
    """The study's load cases (:func:`loads.scenarios.load_cases`) with their parameters.

    Parameters
    ----------
    forces : sequence of float
        Pulse amplitudes, N (each finite and > 0).
    include_irregular, include_robot : bool
        Add the irregular train / the robot window.
    seed : int
        Seed of the irregular shock train.
    t_end : float, optional
        Overrides every horizon, s.
    params : hydraulics.params.HSDParams, optional
        Base parameters (default ``HSDParams()``); the pulses and the irregular train
        load them with their own ``load.W``, the robot window with its starting leg load.

    Returns
    -------
    list of Scenario

    Raises
    ------
    ParameterError
        A force not finite or <= 0, or a profile setting :mod:`loads.profiles` refuses.
    """
    from hydraulics.params import HSDParams

    base = params if params is not None else HSDParams()
    out = []
    for case in load_cases(W=base.load.W, forces=forces, include_irregular=include_irregular,
                           include_robot=include_robot, seed=seed, t_end=t_end):
        p = base.for_leg(case.profile.W) if case.name == "robot" else base
        out.append(Scenario(case.name, case.profile, p))
    return out


@dataclass(frozen=True)
class BestPassiveDesign:
    """Result of :func:`design_about_best_passive`.

    Attributes
    ----------
    design : lqg.design.LQGDesign
        The LQG design about the least-J fixed command (``design.semiactive.u_nom``, V).
    J_passive : dict of float to float
        Fixed command (V) -> J (-) of its passive run under ``design``.
    """

    design: LQGDesign
    J_passive: dict


def design_about_best_passive(params, passive_runs: dict, *, W: float | None = None,
                              semiactive: dict | None = None, weights=None,
                              **design_kw) -> BestPassiveDesign:
    """LQG design whose nominal command is the least-J fixed command (fixed point).

    Parameters
    ----------
    params : HSDParams
    passive_runs : dict
        Fixed command (V) -> SimResult.
    W : float, optional
        Static load of the design, N.
    semiactive : dict, optional
        Mapping overrides (default :data:`SEMIACTIVE`).
    weights : lqg.weights.Weights, optional
        LQR weights (default: :func:`lqg.design.design_lqg`'s, Bryson's rule with the
        requirement-derived :class:`lqg.weights.BrysonLimits`).
    **design_kw
        Further keyword arguments of :func:`lqg.design.design_lqg` (noise, ...).

    Returns
    -------
    BestPassiveDesign
        ``design`` and ``J_passive`` ({u (V): J (-)} of the passive runs under it).
    """
    from lqg.cost import lqr_cost
    from lqg.design import design_lqg

    sa = dict(SEMIACTIVE if semiactive is None else semiactive)
    u0, seen = 5.0, []
    for _ in range(MAX_NOMINAL_ITER):
        d = design_lqg(params, W=W, u0=u0, semiactive=sa, weights=weights, **design_kw)
        Js = {u: lqr_cost(d, s) for u, s in passive_runs.items()}
        u_best = min(Js, key=Js.get)
        seen.append(u0)
        if u_best == u0 or u_best in seen:
            if u_best != u0:
                d = design_lqg(params, W=W, u0=u_best, semiactive=sa, weights=weights,
                               **design_kw)
                Js = {u: lqr_cost(d, s) for u, s in passive_runs.items()}
            return BestPassiveDesign(design=d, J_passive=Js)
        u0 = u_best
    return BestPassiveDesign(design=d, J_passive=Js)


def run_scenario(sc: Scenario, *, passive_grid=PASSIVE_GRID, seed: int = 0) -> list[dict]:
    """All rows of one scenario: none, passive (one per command), lqg.

    Every run is judged by the J of the scenario's LQG design, which is designed about
    the least-J passive command (:func:`design_about_best_passive`).

    Parameters
    ----------
    sc : Scenario
        The load case.
    passive_grid : sequence of float
        Fixed valve commands of the passive runs, V (not checked here; see
        :func:`compare`).
    seed : int
        Seed of the LQG run's measurement noise.

    Returns
    -------
    list of dict
        One dict per row with the keys :data:`COLUMNS` (units :data:`UNITS`):
        the no-damper run, one passive run per command, then the LQG run.

    Raises
    ------
    DesignError, SolverError
        From the design or a simulation (warnings are silenced).
    """
    import warnings

    from controllers.registry import controller_info
    from hydraulics.model import ModelOptions, build_model
    from lqg.cost import lqr_cost, run_metrics

    passive, none, lqg = (controller_info(n) for n in ("passive", "none", "lqg"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(sc.params, ModelOptions())
        runs = {float(u): passive.run(sc.params, sc.profile, u=float(u), model=model)
                for u in passive_grid}
        none_run = none.run(sc.params, sc.profile)
        best = design_about_best_passive(sc.params, runs, W=sc.profile.W)
        design, Js = best.design, best.J_passive
        lqg_run = lqg.run(sc.params, sc.profile, design=design, seed=seed)
    rows = [{"scenario": sc.name, "controller": none.name, "u_V": np.nan,
             **run_metrics(none_run, J=lqr_cost(design, none_run)).to_dict()}]
    rows += [{"scenario": sc.name, "controller": passive.name, "u_V": u,
              **run_metrics(s, J=Js[u]).to_dict()} for u, s in runs.items()]
    rows.append({"scenario": sc.name, "controller": lqg.name, "u_V": np.nan,
                 **run_metrics(lqg_run, J=lqr_cost(design, lqg_run)).to_dict()})
    return [{k: r[k] for k in COLUMNS} for r in rows]


def _run_one(args):
    sc, grid, seed = args
    return run_scenario(sc, passive_grid=grid, seed=seed)


def compare(*, forces=FORCES, passive_grid=PASSIVE_GRID, include_irregular: bool = True,
            include_robot: bool = True, seed: int = 0, t_end: float | None = None,
            progress: bool = True, workers: int | None = None, params=None) -> pd.DataFrame:
    """Run the comparison study.

    Parameters
    ----------
    forces : sequence of float
        Pulse amplitudes, N (each > 0).
    passive_grid : sequence of float
        Fixed valve commands, V, in (0, 10].
    include_irregular, include_robot : bool
        Add the seeded irregular train / the robot leg window.
    seed : int
        Seed of the irregular train and of the LQG measurement noise.
    t_end : float, optional
        Horizon of every scenario, s (default: module docstring).
    progress : bool
        tqdm progress bar over scenarios.
    workers : int, optional
        Processes (default min(2, cores)); 1 runs in this process.
    params : HSDParams, optional
        Base parameters.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS` (SI), one row per (scenario, controller, fixed command).

    Raises
    ------
    ParameterError
        Empty or out-of-range grid, bad force.
    """
    from tqdm import tqdm

    grid = tuple(float(u) for u in passive_grid)
    if not grid:
        raise ParameterError("passive_grid is empty: give at least one fixed command in (0, 10] V")
    bad = [u for u in grid if not (np.isfinite(u) and 0.0 < u <= 10.0)]
    if bad:
        raise ParameterError(f"passive_grid commands {bad} V are outside (0, 10] V")
    scs = scenarios(forces=forces, include_irregular=include_irregular,
                    include_robot=include_robot, seed=seed, t_end=t_end, params=params)
    if not scs:
        raise ParameterError("no scenario selected (no forces, no irregular, no robot)")
    n = min(len(scs), workers if workers is not None else min(2, os.cpu_count() or 1))
    jobs = [(sc, grid, seed) for sc in scs]
    bar = tqdm(total=len(jobs), desc="compare", unit="scenario", disable=not progress)
    results: dict[str, list] = {}
    try:
        if n <= 1:
            for job in jobs:
                results[job[0].name] = _run_one(job)
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("fork")) as ex:
                futs = {ex.submit(_run_one, j): j[0].name for j in jobs}
                from concurrent.futures import as_completed

                for f in as_completed(futs):
                    results[futs[f]] = f.result()
                    bar.update()
    finally:
        bar.close()
    rows = [r for sc in scs for r in results[sc.name]]
    return pd.DataFrame(rows, columns=list(COLUMNS))


def tradeoff(table: pd.DataFrame, *, params=None) -> pd.DataFrame:
    """Distance of every pulse run from the quasi-static line (module docstring).

    Parameters
    ----------
    table : pandas.DataFrame
        A :func:`compare` table (columns :data:`COLUMNS`); only the ``force_<N>`` rows
        are used (the pulse amplitude dF = N is read from the name).
    params : hydraulics.params.HSDParams, optional
        The leg of the pulses (default ``HSDParams()``, that of :func:`scenarios`):
        A_A (m^2) and k_B = A_B^2 / C_B(0) (N/m).

    Returns
    -------
    pandas.DataFrame
        scenario, controller, u_V (V), dF_N (N), pressure_share = A_A dp_A,peak / dF
        (-), rod_share = k_B dy_peak / dF (-) and line_ratio = their sum (-, >= 1 for
        a pulse that reaches its plateau); dp_A,peak = peak_pA - p_set with
        p_set = peak_pA / (1 + delta_p).

    Raises
    ------
    ParameterError
        A column of :data:`COLUMNS` is missing, or no ``force_<N>`` row.
    """
    from hydraulics.params import HSDParams

    missing = [c for c in COLUMNS if c not in table.columns]
    if missing:
        raise ParameterError(f"tradeoff needs a compare table; columns {missing} missing")
    rows = table[table["scenario"].astype(str).str.match(r"^force_[0-9.eE+-]+$")]
    if rows.empty:
        raise ParameterError("tradeoff: the table has no force_<N> (pulse) scenario")
    p = HSDParams() if params is None else params
    A_A = float(p.A_A)
    k_B = float(p.A_B) ** 2 / float(p.C_B(0.0))
    dF = rows["scenario"].str.slice(len("force_")).astype(float).abs()
    dp = rows["delta_p"] * rows["peak_pA"] / (1.0 + rows["delta_p"])
    out = pd.DataFrame({"scenario": rows["scenario"], "controller": rows["controller"],
                        "u_V": rows["u_V"], "dF_N": dF,
                        "pressure_share": A_A * dp / dF,
                        "rod_share": k_B * rows["peak_dy_m"] / dF})
    out["line_ratio"] = out["pressure_share"] + out["rod_share"]
    return out.reset_index(drop=True)
