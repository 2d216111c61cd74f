"""Comparison study: no damper, every fixed command, the LQG, other controllers, the bound.

Every run is judged on the same cost, J_eval (:mod:`controllers.evaluation`: the state
part of the Bryson-weighted cost over a fixed horizon per scenario), and on physical
metrics (delta_p, peak and RMS deflection, settling, minimum p_B, dissipated energy,
valve jumps per second, the controller's step time). ``J_design`` is the LQG design's
own cost (Eq. 52 with its input term) of every run, kept for the record: it charges a
fixed orifice valve for not being the design's linear nominal resistor (43-94 % of its
J), which made the LQG look better than the best fixed valve (``docs/control.md``).

Scenarios (:func:`scenarios`):

* ``force_<N>``: rectangular pulses of N newton for 0.2 s (start 0.1 s) on the default
  leg (W = 7.5 kN), horizon 2 s (:data:`loads.scenarios.FORCE_T_END`);
* ``irregular``: :func:`loads.profiles.irregular` with ``seed`` (10 shocks of
  -1..+1 kN, 5 s);
* ``robot``: the default bricklaying cycle's most loaded leg (loads/), a window of
  ``ROBOT_WINDOW`` s starting 0.5 s before its largest |F|; the window's load at its
  start is the static load W and the moved mass W / g
  (:meth:`hydraulics.params.HSDParams.for_leg`).

The LQG of a scenario is designed about its least-J_design fixed command
(:func:`design_about_best_passive`, a fixed point: J_design depends on the nominal).
The bound ``optimal`` (:mod:`controllers.optimal`) starts from the least-J_eval fixed
command and from every other controller's u(t). :func:`gap_summary` adds the two passive
baselines: the best fixed command per scenario (an oracle) and the best single setting
for all scenarios, and reports each controller as the fraction of the gap, best
single setting -> bound, that it closes.

Where every run sits on the trade-off (delta_p against peak |dy|, :func:`tradeoff`):
``docs/design-notes/lqg.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from controllers.fixed import PASSIVE_GRID
from hydraulics.params import HSDParams
from loads.profiles import LoadProfile
from loads.scenarios import FORCES, ROBOT_WINDOW, load_cases, robot_window
from lqg.semiactive import SEMIACTIVE
from rbs_base.errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from lqg.design import LQGDesign

COLUMNS = ("scenario", "controller", "u_V", "J_eval", "J_design", "delta_p", "peak_pA",
           "peak_dy_m", "settling_s", "rms_y", "min_pB", "energy_J", "valve_jumps_per_s",
           "step_time_median_s", "step_time_p99_s", "accumulator_margin_Pa")
UNITS = {"scenario": "-", "controller": "-", "u_V": "V", "J_eval": "-", "J_design": "-",
         "delta_p": "-", "peak_pA": "Pa gauge", "peak_dy_m": "m", "settling_s": "s",
         "rms_y": "m", "min_pB": "Pa gauge", "energy_J": "J", "valve_jumps_per_s": "1/s",
         "step_time_median_s": "s", "step_time_p99_s": "s",
         "accumulator_margin_Pa": "Pa (least p_A minus the precharge; <= 0: no oil taken; "
                                  "empty without the damper)"}
#: Controllers of ``rbs-hsd lqg compare``.
LQG_CONTROLLERS = ("none", "passive", "lqg")
#: Controllers ``compare`` knows besides the registry's causal ones: the bound.
BOUND = "optimal"
MAX_NOMINAL_ITER = 4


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


def run_scenario(sc: Scenario, *, passive_grid=PASSIVE_GRID, seed: int = 0,
                 controllers=LQG_CONTROLLERS) -> list[dict]:
    """All rows of one scenario, judged on J_eval and the physical metrics.

    The fixed commands of ``passive_grid`` always run (the best fixed command is the
    oracle baseline and the bound's first start); their rows are kept when ``passive``
    is among the controllers. The LQG is designed about its least-J_design fixed command
    (:func:`design_about_best_passive`); ``J_design`` is that design's J of each run
    (NaN without the LQG). ``optimal`` (the bound, :mod:`controllers.optimal`) is
    started from the best fixed command and from every other controller's u(t).

    Parameters
    ----------
    sc : Scenario
        The load case.
    passive_grid : sequence of float
        Fixed valve commands, V.
    seed : int
        Seed of the LQG's measurement noise.
    controllers : sequence of str
        Registered controller names and ``optimal``, in row order.

    Returns
    -------
    list of dict
        One dict per row with the keys :data:`COLUMNS` (units :data:`UNITS`).

    Raises
    ------
    DesignError, SolverError
        From the design or a simulation (warnings are silenced).
    """
    import warnings

    from controllers.evaluation import eval_horizon, evaluate
    from controllers.registry import controller_info
    from hydraulics.model import ModelOptions, build_model
    from lqg.cost import lqr_cost

    span = float(sc.profile.t[-1] - sc.profile.t[0])
    # a horizon cut shorter than the scenario's (t_end) is the user's choice: judged on it
    horizon = min(eval_horizon(sc.name, span), span)
    rows, sims = [], {}
    design = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        passive = controller_info("passive")
        model = build_model(sc.params, ModelOptions())
        runs = {float(u): passive.run(sc.params, sc.profile, u=float(u), model=model)
                for u in passive_grid}
        J_runs = {u: evaluate(r, horizon=horizon).J_eval for u, r in runs.items()}
        u_best = min(J_runs, key=J_runs.get)
        Js_design = {}
        if "lqg" in controllers or "preview" in controllers:
            best = design_about_best_passive(sc.params, runs, W=sc.profile.W)
            design, Js_design = best.design, best.J_passive

        def J_design(sim):
            return lqr_cost(design, sim) if design is not None else float("nan")

        def row(name, sim, u=np.nan, J_d=None, step_times=None):
            ev = evaluate(sim, horizon=horizon, step_times=step_times,
                          J_design=J_design(sim) if J_d is None else J_d)
            return {"scenario": sc.name, "controller": name, "u_V": u, **ev.to_dict()}

        for name in controllers:
            if name == "passive":
                rows += [row("passive", r, u=u, J_d=Js_design.get(u, float("nan")))
                         for u, r in runs.items()]
            elif name == "none":
                sims[name] = controller_info("none").run(sc.params, sc.profile)
                rows.append(row(name, sims[name]))
            elif name == "lqg":
                from controllers.loop import controller_step_times
                from controllers.lqg_loop import LQGController

                sims[name] = controller_info("lqg").run(sc.params, sc.profile, design=design,
                                                        seed=seed)
                times = controller_step_times(LQGController(design), sims[name])
                rows.append(row(name, sims[name], step_times=times))
            elif name == BOUND:
                continue
            else:
                info = controller_info(name)
                sims[name] = info.run(sc.params, sc.profile, seed=seed, design=design,
                                      u_best=u_best)
                rows.append(row(name, sims[name],
                                step_times=sims[name].extra.get("step_time_s")))
        if BOUND in controllers:
            from controllers.optimal import optimal_schedule

            starts = {f"passive {u_best:g} V": u_best}
            for name, sim in sims.items():
                if name != "none" and "qc" in sim.state_names:
                    starts[name] = np.asarray(sim.u, dtype=float).reshape(-1)
            opt = optimal_schedule(sc.params, sc.profile, horizon=horizon, starts=starts)
            at = next(i for i, n in enumerate(controllers) if n == BOUND)
            before = sum(len(runs) if n == "passive" else 1 for n in controllers[:at]
                         if n != BOUND)
            rows.insert(before, row(BOUND, opt.sim))
    return [{k: r[k] for k in COLUMNS} for r in rows]


def _run_one(args):
    sc, grid, seed, controllers = args
    return run_scenario(sc, passive_grid=grid, seed=seed, controllers=controllers)


def check_controllers(controllers) -> tuple[str, ...]:
    """The controller names of a comparison, checked against the registry (and ``optimal``)."""
    from controllers.registry import controller_names

    names = tuple(controllers)
    known = tuple(dict.fromkeys((*controller_names(plant="leg"), BOUND)))
    if not names:
        raise ParameterError(f"no controller given; known: {', '.join(known)}")
    bad = [n for n in names if n not in known]
    if bad:
        raise ParameterError(f"unknown controller {bad[0]!r}; known: {', '.join(known)}")
    if len(set(names)) != len(names):
        raise ParameterError(f"controller listed twice in {list(names)}")
    return names


def compare(*, forces=FORCES, passive_grid=PASSIVE_GRID, include_irregular: bool = True,
            include_robot: bool = True, seed: int = 0, t_end: float | None = None,
            progress: bool = True, workers: int | None = None, params=None,
            controllers=LQG_CONTROLLERS, scenario_names=None) -> pd.DataFrame:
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
    controllers : sequence of str
        Registered controllers and ``optimal`` (the bound), in row order.
    scenario_names : sequence of str, optional
        Keep only these scenarios (``force_<N>``, ``irregular``, ``robot``).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS` (SI), one row per (scenario, controller, fixed command).

    Raises
    ------
    ParameterError
        Empty or out-of-range grid, bad force.
    """

    grid = tuple(float(u) for u in passive_grid)
    if not grid:
        raise ParameterError("passive_grid is empty: give at least one fixed command in (0, 10] V")
    bad = [u for u in grid if not (np.isfinite(u) and 0.0 < u <= 10.0)]
    if bad:
        raise ParameterError(f"passive_grid commands {bad} V are outside (0, 10] V")
    controllers = check_controllers(controllers)
    scs = scenarios(forces=forces, include_irregular=include_irregular,
                    include_robot=include_robot, seed=seed, t_end=t_end, params=params)
    if scenario_names is not None:
        wanted = list(scenario_names)
        names = [sc.name for sc in scs]
        bad = [n for n in wanted if n not in names]
        if bad:
            raise ParameterError(f"unknown scenario {bad[0]!r}; known: {', '.join(names)}")
        scs = [sc for sc in scs if sc.name in wanted]
    if not scs:
        raise ParameterError("no scenario selected (no forces, no irregular, no robot)")
    from controllers.jobs import map_jobs

    jobs = [(sc, grid, seed, controllers) for sc in scs]
    results = map_jobs(_run_one, jobs, workers=workers, desc="compare", unit="scenario",
                       progress=progress)
    rows = [r for res in results for r in res]
    return pd.DataFrame(rows, columns=list(COLUMNS))


#: Columns of :func:`gap_summary`.
GAP_COLUMNS = ("scenario", "controller", "J_eval", "J_best_fixed", "u_best_fixed_V",
               "J_single", "u_single_V", "J_bound", "ratio_to_best_fixed", "gap_closed",
               "gap_closed_fixed", "delta_p", "peak_dy_m", "valve_jumps_per_s")


def best_single_setting(table: pd.DataFrame) -> float:
    """The fixed command (V) best for all of a table's scenarios at once.

    What a user who sets a passive damper once gets: the command of the grid with the
    least mean over scenarios of J_eval / (that scenario's least passive J_eval)
    (normalised, so no scenario dominates by its size).
    """
    pas = table[table["controller"] == "passive"]
    if pas.empty:
        raise ParameterError("the table has no passive rows: no fixed setting to choose")
    best = pas.groupby("scenario")["J_eval"].transform("min")
    score = (pas["J_eval"] / best).groupby(pas["u_V"]).mean()
    return float(score.idxmin())


def gap_summary(table: pd.DataFrame) -> pd.DataFrame:
    """Each controller against the two passive baselines and the bound, per scenario.

    Parameters
    ----------
    table : pandas.DataFrame
        A :func:`compare` table with passive rows (and an ``optimal`` row per scenario
        for ``gap_closed``).

    Returns
    -------
    pandas.DataFrame
        :data:`GAP_COLUMNS`: J_eval of the controller, of the best fixed command (and
        that command), of the best single setting for all scenarios (and that setting),
        of the bound (NaN without it); J_eval / J_best_fixed; and gap_closed =
        (J_single - J_eval) / (J_single - J_bound): 0 for the single setting, 1 at the
        bound, negative when worse than the single setting; gap_closed_fixed, the same
        from the best fixed command (the oracle: 0 there); and the entry's delta_p (-),
        peak_dy_m (m), valve_jumps_per_s (1/s).
    """
    u_single = best_single_setting(table)
    rows = []
    for sc, g in table.groupby("scenario", sort=False):
        pas = g[g["controller"] == "passive"]
        ib = pas["J_eval"].idxmin()
        J_best, u_best = float(pas.loc[ib, "J_eval"]), float(pas.loc[ib, "u_V"])
        J_single = float(pas.loc[np.isclose(pas["u_V"], u_single), "J_eval"].iloc[0])
        bound = g[g["controller"] == BOUND]
        J_bound = float(bound["J_eval"].iloc[0]) if not bound.empty else float("nan")
        single = pas.loc[np.isclose(pas["u_V"], u_single)].iloc[0]
        entries = [("passive (best fixed)", pas.loc[ib]), ("passive (single setting)", single)]
        entries += [(r["controller"], r) for _, r in g.iterrows() if r["controller"] != "passive"]
        for name, r in entries:
            J = float(r["J_eval"])
            gap = J_single - J_bound
            rows.append({"scenario": sc, "controller": name, "J_eval": J,
                         "delta_p": float(r["delta_p"]), "peak_dy_m": float(r["peak_dy_m"]),
                         "valve_jumps_per_s": float(r["valve_jumps_per_s"]),
                         "J_best_fixed": J_best, "u_best_fixed_V": u_best,
                         "J_single": J_single, "u_single_V": u_single, "J_bound": J_bound,
                         "ratio_to_best_fixed": J / J_best,
                         "gap_closed": (J_single - J) / gap if gap > 0 else float("nan"),
                         "gap_closed_fixed": (J_best - J) / (J_best - J_bound)
                         if J_best > J_bound else float("nan")})
    return pd.DataFrame(rows, columns=list(GAP_COLUMNS))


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
