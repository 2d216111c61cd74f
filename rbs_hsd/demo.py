"""The main job end to end, on the embedded defaults.

bricklaying cycle (IRB-4600-like robot, default wall plan) -> base wrench -> leg loads
on the default platform -> for the most loaded leg, the nonlinear actuator simulated
with no damper, with the passive damper at the best fixed command (least J, the LQR
cost of the LQG design evaluated on the run; docs/model.md §5) and with LQG ->
a summary table and an output folder with CSVs, JSON sidecars and PNG figures.

Settling. docs/model.md §5 measures settling from the first change of the load
until p_A stays within 2 % of its peak excursion of its final value. On the robot
cycle the load never stops changing, so that number (``settling_cycle_s``) is about the
cycle's length for every case and says nothing about damping. The summary therefore
also reports ``settling_shock_s``: the same definition on an isolated step of the
cycle's largest shock force (max |F| of the leg) on the leg's static load, with the
same three settings (no damper, the passive command of least J, the same LQG design),
over :data:`STEP_HORIZON`.

:func:`run_demo` is the library entry point (``rbs-hsd demo`` calls it); it returns a
:class:`DemoResult` so a notebook can use the pieces.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from lqg.compare import PASSIVE_GRID as COMPARE_PASSIVE_GRID
from rbs_hsd.constants import GRAVITY

"""Gravity, m/s^2 (Pinocchio's default, as in the base wrench)."""

DEFAULT_OUT = "rbs-hsd-out"
"""Default output folder, under the current directory."""

PASSIVE_GRID = COMPARE_PASSIVE_GRID
"""Fixed valve commands tried for the passive damper, V (the comparison study's grid)."""

STEP_START = 0.1
"""Start of the isolated step shock, s (a rest before it sets p_set)."""
STEP_HORIZON = 10.0
"""Horizon of the isolated step shock, s: the undamped leg rings for ~4 s (light
viscous damping), and the 2 % band needs the final value after the ringing."""


@dataclass
class DemoResult:
    """What the demo computed (SI units) and where it wrote it.

    Attributes
    ----------
    out_dir : Path
        Output folder.
    summary : DataFrame
        One row per case (``none``, ``passive``, ``lqg``), columns as printed.
    files : list of Path
        Every file written (CSVs, sidecars, PNGs).
    leg : int
        Most loaded leg (1 left front, 2 right front, 3 left rear, 4 right rear).
    endurance : DataFrame
        ABB foundation endurance check of the cycle's base wrench.
    loads_table : DataFrame
        Peak and minimum force per leg (N), peak vertical reaction and peak moments of the
        base wrench (N, N m): :func:`leg_and_wrench_table`.
    passive_table : DataFrame
        One row per fixed command of the passive grid (u_V, J, delta_p, peak_dy_m, ...).
    timings : dict
        Wall time of each stage, s.
    objects : dict
        The computed objects (trajectory, wrench, leg loads, simulation results, design).
    """

    out_dir: Path
    summary: pd.DataFrame
    files: list = field(default_factory=list)
    leg: int = 0
    endurance: pd.DataFrame | None = None
    loads_table: pd.DataFrame | None = None
    passive_table: pd.DataFrame | None = None
    timings: dict = field(default_factory=dict)
    objects: dict = field(default_factory=dict)


class _Steps:
    """Step log: prints each stage with its wall time (a progress display for a CLI)."""

    def __init__(self, log: Callable[[str], None] | None, total: int):
        self.log, self.total, self.k, self.timings = log, total, 0, {}

    def __call__(self, name: str):
        self.k += 1
        steps = self

        class _Ctx:
            def __enter__(self_inner):
                self_inner.t0 = time.perf_counter()
                if steps.log:
                    steps.log(f"[{steps.k}/{steps.total}] {name} ...")
                return self_inner

            def __exit__(self_inner, *exc):
                dt = time.perf_counter() - self_inner.t0
                steps.timings[name] = dt
                if steps.log and exc[0] is None:
                    steps.log(f"      done in {dt:.2f} s")
                return False

        return _Ctx()


def leg_hydraulic_params(W: float, *, params=None):
    """Hydraulic parameters for one leg fed by ``loads/``.

    The static load W (N along the cylinder axis) replaces the stand-alone default
    7.5 kN, and the moved mass becomes m = W / g (the share of the platform and robot
    that the leg carries; an assumption, stated in the README). Everything else keeps
    its default, so the rod-side pressure p_B0 sets p_A0 = (W + A_B p_B0) / A_A.

    Parameters
    ----------
    W : float
        Static leg load along the cylinder axis, N (> 0).
    params : HSDParams, optional
        Base parameters (default ``HSDParams()``).
    """
    from hydraulics.params import HSDParams

    base = params if params is not None else HSDParams()
    return base.for_leg(W)


def leg_and_wrench_table(*, legs, wrench) -> pd.DataFrame:
    """Peaks of a cycle's loads, one row per quantity.

    Parameters
    ----------
    legs : loads.legloads.LegLoads
        Leg forces along the cylinder axes, N, compression positive.
    wrench : robot.wrench.BaseWrench
        Wrench of the platform on the robot base, N and N m.

    Returns
    -------
    DataFrame
        Columns ``quantity``, ``peak`` (largest value), ``min`` (smallest value),
        ``unit``: the four legs (``leg1``..``leg4``, N), the vertical reaction ``fz`` (N)
        and the moments ``mx``, ``my``, ``mz`` (N m; ``peak`` is the largest magnitude).
    """
    rows = []
    leg = legs.leg
    for i in range(4):
        rows.append({"quantity": f"leg{i + 1}", "peak": float(leg[:, i].max()),
                     "min": float(leg[:, i].min()), "unit": "N"})
    w = wrench.wrench
    rows.append({"quantity": "fz", "peak": float(w[:, 2].max()), "min": float(w[:, 2].min()),
                 "unit": "N"})
    for j, name in ((3, "mx"), (4, "my"), (5, "mz")):
        rows.append({"quantity": name, "peak": float(np.abs(w[:, j]).max()),
                     "min": float(w[:, j].min()), "unit": "N m"})
    return pd.DataFrame(rows)


def _save_fig(fig, path: Path, files: list) -> None:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=120)
    plt.close(fig)
    files.append(path)


def run_demo(
    *, out_dir: str | Path = DEFAULT_OUT, n_bricks: int | None = None, t_end: float | None = None,
    passive_grid=PASSIVE_GRID, seed: int = 0, log: Callable[[str], None] | None = print,
) -> DemoResult:
    """Run the main job and write its files.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created; only the demo's own files in it are overwritten).
    n_bricks : int, optional
        Bricks of the default wall plan to lay (default: the whole wall, 12 bricks).
    t_end : float, optional
        Hydraulic simulation horizon, s (default: the whole cycle).
    passive_grid : sequence of float
        Fixed valve commands tried for the passive damper, V.
    seed : int
        Seed of the LQG run's measurement noise.
    log : callable or None
        Receives one line per step (default ``print``); None for silence.

    Returns
    -------
    DemoResult
    """
    import matplotlib

    matplotlib.use("Agg")

    from controllers.registry import controller_info
    from hydraulics.frequency import frequency_response
    from hydraulics.model import ModelOptions, build_model
    from hydraulics.simulate import UNITS as SIM_UNITS
    from loads.legloads import leg_loads_from_trajectory
    from loads.platform import default_platform
    from lqg.closed_loop import EXTRA_UNITS as LQG_EXTRA_UNITS
    from lqg.compare import UNITS as COMPARE_UNITS
    from rbs_hsd.files import legloads_sidecar, trajectory_to_csv, write_profile
    from rbs_hsd.io import make_sidecar, write_csv
    from rbs_hsd.plotting import figures as figs
    from robot.bricklaying import bricklaying_cycle
    from robot.foundation import cycle_endurance
    from robot.model import load_robot
    from robot.wrench import UNITS as WRENCH_UNITS
    from robot.wrench import base_wrench

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    steps = _Steps(log, total=8)
    objects: dict = {}

    with steps("bricklaying cycle (IK + timing)"):
        robot = load_robot("irb4600")
        traj = bricklaying_cycle(robot, n_bricks=n_bricks)
        platform = default_platform()
        robot_info = robot.describe()
        files.append(trajectory_to_csv(traj, out / "trajectory.csv", robot=robot_info))
        objects["trajectory"] = traj

    with steps("base wrench and leg loads"):
        wrench = base_wrench(robot, traj)
        side = make_sidecar(kind="basewrench", units=WRENCH_UNITS,
                            parameters={"gravity_m_s2": GRAVITY, "method": wrench.method},
                            robot=robot_info, frame=wrench.frame)
        files.append(write_csv(out / "basewrench.csv", wrench.to_dataframe(), sidecar=side))
        legs = leg_loads_from_trajectory(robot, traj, platform=platform)
        side = legloads_sidecar(loads=legs, robot=robot, platform=platform,
                                parameters={"method": "fixed", "trajectory": "trajectory.csv"})
        files.append(write_csv(out / "legloads.csv", legs.to_dataframe(), sidecar=side))
        loads_table = leg_and_wrench_table(legs=legs, wrench=wrench)
        endurance = cycle_endurance(robot, traj).as_table()
        leg = int(legs.most_loaded_leg)
        profile = legs.profile(leg)
        if t_end is not None:
            keep = profile.t <= t_end
            profile = type(profile)(t=profile.t[keep], W=profile.W, F=profile.F[keep],
                                    meta=profile.meta)
        files.append(write_profile(profile, out / f"profile_leg{leg}.csv",
                                    parameters={"leg": leg, "source": "legloads.csv"}))
        objects.update(wrench=wrench, legs=legs, profile=profile)

    params = leg_hydraulic_params(profile.W)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        with steps(f"actuator of leg {leg}: no damper"):
            sim_none = controller_info("none").run(params, profile)
        with steps(f"actuator of leg {leg}: passive damper, {len(passive_grid)} fixed commands"):
            model = build_model(params, ModelOptions())
            passive = controller_info("passive")
            passive_runs = {float(u): passive.run(params, profile, u=float(u), model=model)
                            for u in passive_grid}
    objects.update(sim_none=sim_none, passive_runs=passive_runs, params=params)

    with steps("LQG design and closed loop on the nonlinear plant"):
        lqg_part = _lqg_stage(params=params, profile=profile, seed=seed,
                              passive_runs=passive_runs, sim_none=sim_none)
    objects.update(lqg_part)
    u_best = float(lqg_part["u_best"])
    design = lqg_part["design"]

    # the signed force of largest magnitude: an unloading shock stays one
    F_step = float(profile.F[np.argmax(np.abs(profile.F))])
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        with steps(f"isolated step of the largest shock ({F_step:.0f} N): settling"):
            step_runs = _step_stage(params=params, W=profile.W, F_step=F_step, u_best=u_best,
                                    design=design, model=model, seed=seed)
    objects["step_runs"] = step_runs

    with steps("summary table and CSVs"):
        passive_table = lqg_part["passive_table"]
        sim_best = passive_runs[u_best]
        lqg_run = lqg_part.get("lqg_run")
        cases = [("none", sim_none, np.nan, lqg_part["J_none"]),
                 ("passive", sim_best, u_best, lqg_part["J_best"])]
        if lqg_run is not None:
            cases.append(("lqg", lqg_run.sim, np.nan, lqg_part["J_lqg"]))
        peak_leg = float(np.max(profile.F_L))
        rows = []
        for name, sim, u, J in cases:
            m = sim.metrics
            rows.append({
                "case": name, "u_V": u, "peak_leg_N": peak_leg,
                "peak_pA_MPa": m.peak_pA / 1e6, "delta_p": m.delta_p,
                "settling_shock_s": step_runs[name].metrics.settling_s,
                "settling_cycle_s": m.settling_s,
                "leveling_error_mm": 1e3 * m.peak_dy_m,
                "min_pB_MPa": m.min_pB / 1e6, "energy_J": m.energy_J, "J": J,
            })
        summary = pd.DataFrame(rows)
        for name, sim, _, _ in cases:
            side = make_sidecar(kind="simulation", units=SIM_UNITS,
                                parameters=params.to_dict(), case=name, leg=leg,
                                solver=sim.solver, solver_wall_s=sim.solver_wall_s,
                                options=sim.options)
            frame = sim.to_dataframe()
            if name == "lqg":
                # the LQG file also holds the valve command and the estimates
                side["kind"] = "lqg_run"
                side["units"] = {**SIM_UNITS, **LQG_EXTRA_UNITS}
                frame = lqg_run.to_dataframe()
            files.append(write_csv(out / f"sim_{name}.csv", frame, sidecar=side))
        side = make_sidecar(kind="demo_summary", units=_SUMMARY_UNITS, leg=leg,
                            columns=_SUMMARY_MEANING, step_force_N=F_step,
                            step_start_s=STEP_START, step_horizon_s=STEP_HORIZON)
        files.append(write_csv(out / "summary.csv", summary, sidecar=side,
                               allow_empty=("u_V", "J")))
        compare_table = _compare_table(leg=leg, F_step=F_step, design=design,
                                       passive_table=passive_table, lqg_part=lqg_part,
                                       step_runs=step_runs)
        side = make_sidecar(kind="compare", units=COMPARE_UNITS, leg=leg,
                            scenarios={f"cycle_leg{leg}": "the bricklaying cycle's load on "
                                       f"leg {leg}",
                                       f"step_{F_step:.0f}N": "isolated step of the cycle's "
                                       "largest shock force on the leg's static load"},
                            note="J of every row: the LQR cost of the demo's LQG design")
        files.append(write_csv(out / "compare.csv", compare_table, sidecar=side,
                               allow_empty=("u_V",)))

    with steps("figures"):
        _save_fig(figs.trajectory_figure(traj, title="Bricklaying cycle: joint trajectory"),
                  out / "trajectory.png", files)
        _save_fig(figs.basewrench_figure(wrench.to_dataframe(), title="Base wrench"),
                  out / "basewrench.png", files)
        _save_fig(figs.legloads_figure(legs.to_dataframe(), title="Leg cylinder forces"),
                  out / "legloads.png", files)
        _save_fig(_pa_overlay(cases, leg), out / "pA_cases.png", files)
        _save_fig(_step_overlay(step_runs, leg=leg, F_step=F_step, u_best=u_best),
                  out / "pA_step.png", files)
        freq = frequency_response(params, u=(1.0, 2.0, 5.0, 10.0), pA=(1e6,))  # Figure 7
        _save_fig(figs.frequency_figure(
            freq.to_frame(), sidecar={"inductance": params.tube.inductance},
            title=("Damping index D(omega), paper Figure 7 (p_A = 1 MPa), "
                   f"{params.tube.inductance} inductance, omega_n = {params.omega_n:.0f} rad/s")),
                  out / "damping_index.png", files)
        if passive_table is not None:
            _save_fig(_tradeoff_figure(passive_table, lqg_part, sim_none=sim_none),
                      out / "tradeoff.png", files)

    timings = dict(steps.timings)
    return DemoResult(out_dir=out, summary=summary, files=files, leg=leg, endurance=endurance,
                      loads_table=loads_table,
                      passive_table=passive_table, timings=timings, objects=objects)


_SUMMARY_UNITS = {"case": "-", "u_V": "V", "peak_leg_N": "N", "peak_pA_MPa": "MPa",
                  "delta_p": "-", "settling_shock_s": "s", "settling_cycle_s": "s",
                  "leveling_error_mm": "mm", "min_pB_MPa": "MPa", "energy_J": "J", "J": "-"}
_SUMMARY_MEANING = {
    "peak_leg_N": "largest force on the leg over the cycle (the same load for every case)",
    "delta_p": "(peak p_A - p_set) / p_set over the cycle, p_set = p_A at t = 0 (Eq. 79)",
    "settling_shock_s": "settling of p_A (2 % of its peak excursion, docs/model.md §5) after an "
                        "isolated step of the cycle's largest shock force",
    "settling_cycle_s": "the same definition on the cycle, from its first load change: the "
                        "load never rests, so this is about the cycle's length",
    "leveling_error_mm": "largest |y - y(0)| over the cycle",
    "energy_J": "energy dissipated in valve, tube and viscous friction over the cycle",
    "J": "LQR cost (Eq. 52) of the demo's LQG design evaluated on the cycle run",
}
"""What each summary column means (also in the summary's sidecar)."""

def _lqg_stage(*, params, profile, seed, passive_runs, sim_none) -> dict:
    """LQG design about the best fixed command, the passive grid's J, and the LQG run.

    The design's nominal valve command is the fixed command of least J under that same
    design (a fixed point, :func:`lqg.compare.design_about_best_passive`), so the LQG and
    the passive settings are judged on one cost.
    """
    from lqg.closed_loop import simulate_lqg
    from lqg.compare import design_about_best_passive
    from lqg.cost import lqr_cost

    chosen = design_about_best_passive(params, passive_runs, W=profile.W)
    design, Js = chosen.design, chosen.J_passive
    table = []
    for u, sim in passive_runs.items():
        m = sim.metrics
        table.append({"u_V": u, "J": Js[u], "delta_p": m.delta_p,
                      "peak_pA": m.peak_pA, "peak_dy_m": m.peak_dy_m,
                      "settling_s": m.settling_s, "min_pB": m.min_pB, "energy_J": m.energy_J})
    passive_table = pd.DataFrame(table)
    best = passive_table.loc[passive_table["J"].idxmin()]
    lqg_run = simulate_lqg(design, profile=profile, seed=seed)
    return {"design": design, "passive_table": passive_table, "u_best": float(best["u_V"]),
            "passive_runs": passive_runs, "sim_none": sim_none,
            "J_best": float(best["J"]), "J_none": lqr_cost(design, sim_none),
            "lqg_sim": lqg_run.sim, "J_lqg": float(lqg_run.J), "lqg_run": lqg_run}


def _step_stage(*, params, W, F_step, u_best, design, model, seed) -> dict:
    """The three settings on an isolated step of ``F_step`` N on the static load ``W`` N.

    Returns ``{"none", "passive", "lqg"}`` -> :class:`hydraulics.simulate.SimResult`
    (the LQG entry is the plant run of the demo's design), over :data:`STEP_HORIZON`.
    Without a shock (F_step = 0, a horizon cut before the first move) each run is a rest.
    """
    from controllers.registry import controller_info
    from loads.profiles import step

    prof = step(amplitude=F_step, start=STEP_START, W=W, t_end=STEP_HORIZON)
    context = {"u": u_best, "model": model, "design": design, "seed": seed}
    return {name: controller_info(name).run(params, prof, **context)
            for name in ("none", "passive", "lqg")}


def _compare_table(*, leg, F_step, design, passive_table, lqg_part, step_runs) -> pd.DataFrame:
    """The demo's runs as a ``compare`` table (the columns of ``rbs-hsd lqg compare``).

    Scenario ``cycle_leg<N>``: no damper, every fixed command of the passive grid, LQG;
    scenario ``step_<F>N``: the three settings on the isolated step. Every J is the LQR
    cost of the demo's design, so ``rbs-hsd plot compare.csv`` draws the trade-off.
    """
    from lqg.compare import COLUMNS as COMPARE_COLUMNS
    from lqg.cost import lqr_cost, run_metrics

    def row(scenario, controller, u, sim, J):
        return {"scenario": scenario, "controller": controller, "u_V": u,
                **run_metrics(sim, J=J).to_dict()}

    cycle = f"cycle_leg{leg}"
    objects = lqg_part
    rows = [row(cycle, "none", np.nan, objects["sim_none"], objects["J_none"])]
    for u, sim in objects["passive_runs"].items():
        rows.append(row(cycle, "passive", float(u), sim,
                        float(passive_table.loc[passive_table["u_V"] == u, "J"].iloc[0])))
    if objects.get("lqg_run") is not None:
        rows.append(row(cycle, "lqg", np.nan, objects["lqg_run"].sim, objects["J_lqg"]))
    step_name = f"step_{F_step:.0f}N"
    for controller, sim in step_runs.items():
        u = float(objects["u_best"]) if controller == "passive" else np.nan
        rows.append(row(step_name, controller, u, sim, lqr_cost(design, sim)))
    return pd.DataFrame(rows)[list(COMPARE_COLUMNS)]


def _step_overlay(step_runs: dict, *, leg: int, F_step: float, u_best: float):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True, layout="constrained")
    styles = {"none": "-", "passive": "--", "lqg": "-"}
    for name, sim in step_runs.items():
        label = f"{name} ({u_best:g} V)" if name == "passive" else name
        label += f": settles in {sim.metrics.settling_s:.2f} s"
        ls = styles.get(name, "-")
        axes[0].plot(sim.t, sim.state("pA") / 1e6, ls, lw=0.9, label=label)
        axes[1].plot(sim.t, 1e3 * (sim.state("y") - sim.state("y")[0]), ls, lw=0.9, label=name)
    slowest = max(sim.metrics.settling_s for sim in step_runs.values())
    axes[1].set_xlim(0.0, min(STEP_HORIZON, STEP_START + 1.3 * slowest + 0.3))
    axes[0].set_ylabel("p_A (MPa, gauge)")
    axes[1].set_ylabel("y - y(0) (mm)")
    axes[1].set_xlabel("t (s)")
    axes[0].set_title(f"Leg {leg}: isolated step of the cycle's largest shock, {F_step:.0f} N "
                      "(settling: p_A within 2 % of its peak excursion)", fontsize=10)
    axes[0].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    return fig


def _pa_overlay(cases, leg: int):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5), layout="constrained")
    for name, sim, u, _ in cases:
        label = name if not np.isfinite(u) else f"{name} ({u:g} V)"
        ax.plot(sim.t, sim.state("pA") / 1e6, label=label, lw=0.9)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("p_A (MPa, gauge)")
    ax.set_title(f"Actuator pressure of leg {leg}: no damper, best passive command, LQG")
    ax.legend()
    ax.grid(alpha=0.3)
    return fig


def _tradeoff_figure(passive_table: pd.DataFrame, lqg_part: dict, *, sim_none=None):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5), layout="constrained")
    ax.plot(1e3 * passive_table["peak_dy_m"], 100 * passive_table["delta_p"], "o-", ms=3,
            label="passive, one point per fixed command")
    for _, r in passive_table.iloc[[0, -1]].iterrows():
        ax.annotate(f"{r['u_V']:g} V", (1e3 * r["peak_dy_m"], 100 * r["delta_p"]), fontsize=8,
                    xytext=(4, 2), textcoords="offset points")
    best = passive_table.loc[passive_table["J"].idxmin()]
    ax.plot(1e3 * best["peak_dy_m"], 100 * best["delta_p"], "o", ms=9, mfc="none", mec="k",
            label=f"passive, least J ({best['u_V']:g} V, J = {best['J']:.4g})")
    sim = lqg_part.get("lqg_sim")
    if sim is not None:
        ax.plot(1e3 * sim.metrics.peak_dy_m, 100 * sim.metrics.delta_p, "r*", ms=12,
                label=f"LQG (J = {lqg_part['J_lqg']:.4g})")
    if sim_none is not None:
        ax.plot(1e3 * sim_none.metrics.peak_dy_m, 100 * sim_none.metrics.delta_p, "kx", ms=8,
                label=f"no damper (J = {lqg_part['J_none']:.4g})")
    ax.set_xlabel("peak position deviation |y - y(0)|max over the cycle (mm)")
    ax.set_ylabel("delta_p = (p_A,peak - p_set)/p_set (%)")
    ax.set_title("Bricklaying cycle: passive trade-off, LQG and no damper\n"
                 "(J = LQR cost of the LQG design, lower is better)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig
