"""The main job end to end, on the embedded defaults.

bricklaying cycle (IRB-4600-like robot, default wall plan) -> base wrench -> leg loads
on the default platform -> for the most loaded leg, the nonlinear actuator simulated
with no damper, with the passive damper at the best fixed command (least J_eval, the
common cost of docs/control.md) and with LQG ->
a summary table and an output folder with CSVs, JSON sidecars and PNG figures.

Settling. docs/model.md §5 measures settling from the first change of the load
until p_A stays within 2 % of its peak excursion of its final value. On the robot
cycle the load never stops changing, so that number (``settling_cycle_s``) is about the
cycle's length for every case and says nothing about damping. The summary therefore
also reports ``settling_shock_s``: the same definition on an isolated step of the
cycle's largest shock force (max |F| of the leg) on the leg's static load, with the
same three settings (no damper, the passive command of least J_eval, the same LQG design),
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
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from controllers.fixed import PASSIVE_GRID as COMPARE_PASSIVE_GRID
from rbs_base.constants import GRAVITY

if TYPE_CHECKING:  # pragma: no cover
    from controllers.lqg_loop import LQGRun
    from hydraulics.model import HSDModel
    from hydraulics.params import HSDParams
    from hydraulics.simulate import SimResult
    from loads.legloads import LegLoads
    from loads.profiles import LoadProfile
    from lqg.design import LQGDesign
    from machine.platform import Platform
    from robot.model import RobotModel
    from robot.trajectory import Trajectory
    from robot.wrench import BaseWrench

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
    platform : PlatformStage
        The coupled platform on the cycle and the e-stop: runs, coupled-vs-isolated
        table, the tool error per case.
    leveling : dict
        The machine run on :data:`DEMO_GROUND` (leveling, lock, the cycle's bricks, with
        :data:`DEMO_DAMPER`): its summary (:func:`controllers.machine.run_machine`).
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
    platform: PlatformStage | None = None
    leveling: dict | None = None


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
    fig.savefig(path, dpi=120)
    files.append(path)


def check_demo_arguments(*, out_dir, n_bricks, t_end, passive_grid, seed) -> None:
    """Refuse bad demo arguments before any work (ParameterError naming the flag).

    Parameters
    ----------
    out_dir : path-like
        Output folder: may exist (as a folder), must not be a file.
    n_bricks : int or None
        Bricks of the default wall, 1..the wall's count.
    t_end : float or None
        Hydraulic horizon, s (> 0, finite).
    passive_grid : sequence of float
        Fixed commands, V, in (0, 10].
    seed : int
        Noise seed (an integer >= 0).

    Raises
    ------
    ParameterError
    """
    from rbs_base.errors import ParameterError
    from robot.bricklaying import WallPlan

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"-o {out}: exists and is not a folder")
    if n_bricks is not None:
        total = WallPlan().n_bricks
        if isinstance(n_bricks, bool) or not isinstance(n_bricks, (int, np.integer)) \
                or not 1 <= n_bricks <= total:
            raise ParameterError(f"--n-bricks {n_bricks!r}: must be an integer 1..{total} "
                                 "(the default wall's bricks)")
    if t_end is not None and not (np.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"--t-end {t_end!r} s: must be > 0 (the hydraulic horizon)")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"--seed {seed!r}: must be an integer >= 0")
    grid = np.asarray(passive_grid, dtype=float)
    if grid.size == 0 or not np.all((grid > 0) & (grid <= 10.0)):
        raise ParameterError("passive grid: every fixed command must be in (0, 10] V")


@dataclass
class CycleStage:
    """The robot side of the demo: cycle, base wrench, leg loads, the leg simulated."""

    robot: RobotModel
    trajectory: Trajectory
    platform: Platform
    wrench: BaseWrench
    legs: LegLoads
    leg: int
    profile: LoadProfile
    loads_table: pd.DataFrame
    endurance: pd.DataFrame


@dataclass
class PassiveStage:
    """The leg without damper and at every fixed command of the grid."""

    params: HSDParams
    model: HSDModel
    sim_none: SimResult
    passive_runs: dict


@dataclass
class LQGStage:
    """The LQG design, the grid's costs and the LQG run.

    ``J_best``, ``J_none``, ``J_lqg`` are J_eval (:mod:`controllers.evaluation`) over the
    cycle; ``J_design`` holds the LQG design's own cost of the three cases.
    """

    design: LQGDesign
    passive_table: pd.DataFrame
    u_best: float
    J_best: float
    J_none: float
    J_lqg: float
    lqg_run: LQGRun
    J_design: dict


def _cycle_stage(out: Path, files: list, *, n_bricks, t_end) -> CycleStage:
    from loads.legloads import leg_loads_from_trajectory
    from machine.platform import default_platform
    from rbs_hsd.files import legloads_sidecar, trajectory_to_csv, write_profile
    from rbs_hsd.io import make_sidecar, write_csv
    from robot.bricklaying import bricklaying_cycle
    from robot.foundation import cycle_endurance
    from robot.model import load_robot
    from robot.wrench import UNITS as WRENCH_UNITS
    from robot.wrench import base_wrench

    robot = load_robot("irb4600")
    traj = bricklaying_cycle(robot, n_bricks=n_bricks)
    platform = default_platform()
    robot_info = robot.describe()
    files.append(trajectory_to_csv(traj, out / "trajectory.csv", robot=robot_info))
    wrench = base_wrench(robot, traj)
    side = make_sidecar(kind="basewrench", units=WRENCH_UNITS,
                        parameters={"gravity_m_s2": GRAVITY, "method": wrench.method},
                        robot=robot_info, frame=wrench.frame)
    files.append(write_csv(out / "basewrench.csv", wrench.to_dataframe(), sidecar=side))
    legs = leg_loads_from_trajectory(robot, traj, platform=platform)
    side = legloads_sidecar(loads=legs, robot=robot, platform=platform,
                            parameters={"method": "fixed", "trajectory": "trajectory.csv"})
    files.append(write_csv(out / "legloads.csv", legs.to_dataframe(), sidecar=side))
    leg = int(legs.most_loaded_leg)
    profile = legs.profile(leg)
    if t_end is not None:
        from rbs_base.errors import ParameterError

        span = float(profile.t[-1] - profile.t[0])
        if t_end > span:   # before the long stages
            raise ParameterError(f"--t-end {t_end!r} s: beyond the cycle's {span:g} s")
        keep = profile.t <= t_end
        if keep.sum() < 2:
            raise ParameterError(f"--t-end {t_end!r} s: shorter than two load samples "
                                 f"({profile.t[1] - profile.t[0]:g} s apart)")
        profile = type(profile)(t=profile.t[keep], W=profile.W, F=profile.F[keep],
                                meta=profile.meta)
    files.append(write_profile(profile, out / f"profile_leg{leg}.csv",
                               parameters={"leg": leg, "source": "legloads.csv"}))
    return CycleStage(robot=robot, trajectory=traj, platform=platform, wrench=wrench,
                      legs=legs, leg=leg, profile=profile,
                      loads_table=leg_and_wrench_table(legs=legs, wrench=wrench),
                      endurance=cycle_endurance(robot, traj).as_table())


def _passive_stage(profile, *, passive_grid, steps, leg) -> PassiveStage:
    from controllers.registry import controller_info
    from hydraulics.model import ModelOptions, build_model
    from hydraulics.params import HSDParams

    params = HSDParams().for_leg(profile.W)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        with steps(f"actuator of leg {leg}: no damper"):
            sim_none = controller_info("none").run(params, profile)
        with steps(f"actuator of leg {leg}: passive damper, {len(passive_grid)} fixed commands"):
            model = build_model(params, ModelOptions())
            passive = controller_info("passive")
            runs = {float(u): passive.run(params, profile, u=float(u), model=model)
                    for u in passive_grid}
    return PassiveStage(params=params, model=model, sim_none=sim_none, passive_runs=runs)


def _tables_stage(out: Path, files: list, *, cycle: CycleStage, passive: PassiveStage,
                  lqg: LQGStage, step_runs: dict, F_step: float):
    """The summary, the simulation CSVs and the comparison table; returns (summary, cases)."""
    from controllers.lqg_loop import EXTRA_UNITS as LQG_EXTRA_UNITS
    from hydraulics.simulate import UNITS as SIM_UNITS
    from rbs_hsd.io import make_sidecar, write_csv
    from studies.lqg_compare import UNITS as COMPARE_UNITS

    leg, profile, params = cycle.leg, cycle.profile, passive.params
    cases = [("none", passive.sim_none, np.nan, lqg.J_none),
             ("passive", passive.passive_runs[lqg.u_best], lqg.u_best, lqg.J_best),
             ("lqg", lqg.lqg_run.sim, np.nan, lqg.J_lqg)]
    from controllers.evaluation import valve_jumps_per_s

    peak_leg = float(np.max(profile.F_L))
    rows = []
    for name, sim, u, J in cases:
        m = sim.metrics
        rows.append({
            "case": name, "u_V": u, "peak_leg_N": peak_leg,
            "peak_pA_MPa": m.peak_pA / 1e6, "delta_p": m.delta_p,
            "settling_shock_s": step_runs[name].metrics.settling_s,
            "settling_cycle_s": m.settling_s,
            "peak_dy_mm": 1e3 * m.peak_dy_m,
            "min_pB_MPa": m.min_pB / 1e6, "energy_J": m.energy_J, "J_eval": J,
            "J_design": lqg.J_design[name],
            "valve_jumps_per_s": valve_jumps_per_s(sim.t, sim.u) if name != "none" else 0.0,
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
            frame = lqg.lqg_run.to_dataframe()
        files.append(write_csv(out / f"sim_{name}.csv", frame, sidecar=side))
    side = make_sidecar(kind="demo_summary", units=_SUMMARY_UNITS, parameters=params.to_dict(),
                        leg=leg,
                        columns=_SUMMARY_MEANING, step_force_N=F_step,
                        step_start_s=STEP_START, step_horizon_s=STEP_HORIZON)
    files.append(write_csv(out / "summary.csv", summary, sidecar=side,
                           allow_empty=("u_V",)))
    compare_table = _compare_table(leg=leg, F_step=F_step, passive=passive, lqg=lqg,
                                   step_runs=step_runs)
    side = make_sidecar(kind="compare", units=COMPARE_UNITS, leg=leg,
                        scenarios={f"cycle_leg{leg}": "the bricklaying cycle's load on "
                                   f"leg {leg}",
                                   f"step_{F_step:.0f}N": "isolated step of the cycle's "
                                   "largest shock force on the leg's static load"},
                        note="J_eval of every row over the scenario; J_design: the LQR cost "
                             "of the demo's LQG design")
    files.append(write_csv(out / "compare.csv", compare_table, sidecar=side,
                           allow_empty=("u_V", "step_time_median_s", "step_time_p99_s",
                                        "accumulator_margin_Pa")))
    return summary, cases


def _figures_stage(out: Path, files: list, *, cycle: CycleStage, passive: PassiveStage,
                   lqg: LQGStage, step_runs: dict, cases: list, F_step: float) -> None:
    from hydraulics.frequency import frequency_response
    from rbs_hsd.plotting import demo_figures
    from rbs_hsd.plotting import figures as figs

    params, leg = passive.params, cycle.leg
    _save_fig(figs.trajectory_figure(cycle.trajectory, title="Bricklaying cycle: joint trajectory"),
              out / "trajectory.png", files)
    _save_fig(figs.basewrench_figure(cycle.wrench.to_dataframe(), title="Base wrench"),
              out / "basewrench.png", files)
    _save_fig(figs.legloads_figure(cycle.legs.to_dataframe(), title="Leg cylinder forces"),
              out / "legloads.png", files)
    _save_fig(demo_figures.cases_pressure_figure([c[:3] for c in cases], leg=leg),
              out / "pA_cases.png", files)
    _save_fig(demo_figures.step_pressure_figure(step_runs, leg=leg, F_step=F_step,
                                                u_best=lqg.u_best, start=STEP_START,
                                                horizon=STEP_HORIZON),
              out / "pA_step.png", files)
    freq = frequency_response(params, u=(1.0, 2.0, 5.0, 10.0), pA=(1e6,))  # Figure 7
    _save_fig(figs.frequency_figure(
        freq.to_frame(), sidecar={"inductance": params.tube.inductance},
        title=("Damping index D(omega), paper Figure 7 (p_A = 1 MPa), "
               f"{params.tube.inductance} inductance, omega_n = {params.omega_n:.0f} rad/s")),
              out / "damping_index.png", files)
    _save_fig(demo_figures.tradeoff_figure(
        lqg.passive_table, {"lqg": (lqg.lqg_run.sim, lqg.J_lqg),
                            "none": (passive.sim_none, lqg.J_none)}),
              out / "tradeoff.png", files)


@dataclass
class PlatformStage:
    """The platform runs of the demo: the cycle and the e-stop, coupled vs isolated."""

    runs: dict
    compare: pd.DataFrame
    table: pd.DataFrame


def _platform_stage(out: Path, files: list, *, cycle: CycleStage, u: float,
                    t_end: float | None, operating_point=None) -> PlatformStage:
    """The coupled platform (feet in contact) on the cycle and the e-stop at ``u`` V, from
    ``operating_point`` (:class:`controllers.operating_point.OperatingPoint`; None: the
    paper's assumed point)."""
    from hydraulics.feet import FootParams
    from hydraulics.params import HSDParams
    from hydraulics.platform_sim import platform_metrics, simulate_platform
    from loads.platform_case import platform_case, robot_scenario_case
    from rbs_hsd.files import platform_run_sidecar, write_platform_run
    from rbs_hsd.io import make_sidecar, write_csv
    from rbs_hsd.plotting.platform_figures import platform_figure
    from studies.platform import COMPARE_UNITS, coupled_vs_isolated

    params, feet = HSDParams(), FootParams()
    cases = {"cycle": (platform_case(robot=cycle.robot, trajectory=cycle.trajectory,
                                     platform=cycle.platform, wrench=cycle.wrench), {},
                       t_end),
             "estop": None}
    es = robot_scenario_case("estop", robot=cycle.robot, platform=cycle.platform)
    cases["estop"] = (es.case, es.info, None)
    runs, frames, rows = {}, [], []
    op = operating_point
    for name, (case, info, horizon) in cases.items():
        start = {} if op is None else op.run_arguments(platform=cycle.platform,
                                                       Q_static=case.Q_static)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run = simulate_platform(platform=cycle.platform, case=case, params=params, u=u,
                                    feet=feet, t_end=None if horizon is None
                                    else case.t[0] + horizon, **start)
            frames.append(coupled_vs_isolated(name=name, platform=cycle.platform, case=case,
                                              params=params, u=u, feet=feet, run=run,
                                              operating_point=op))
        runs[name] = run
        side = platform_run_sidecar(run, params=params, platform=cycle.platform,
                                    robot=cycle.robot, scenario={"scenario": name, **info},
                                    input={"source": f"demo: {name}", "damper": "passive",
                                           "u_V": [u] * 4, "rod_side": "locked",
                                           "operating_point": "paper" if op is None
                                           else op.source})
        files.append(write_platform_run(run, out / f"platform_{name}.csv", sidecar=side))
        _save_fig(platform_figure(run.to_dataframe(), sidecar=side,
                                  title=f"Platform on four legs, {name}, passive {u:g} V: "
                                        "pose, legs, tool error"
                                        + (" (placements marked)" if run.placements else "")),
                  out / f"platform_{name}.png", files)
        m = platform_metrics(run)
        rows.append({"scenario": name, "u_V": u, "tool_err_peak_mm": 1e3 * m["tool_err_peak_m"],
                     "placement_err_max_mm": 1e3 * m["placement_err_max_m"],
                     "delta_p_worst": m["delta_p_worst"], "worst_leg": m["delta_p_worst_leg"],
                     "lift_offs": len(run.lift_offs)})
    comp = pd.concat(frames, ignore_index=True)
    files.append(write_csv(out / "platform_compare.csv", comp,
                           sidecar=make_sidecar(kind="platform_compare", units=COMPARE_UNITS,
                                                u_V=u), allow_empty=("peak_tool_err_m",)))
    return PlatformStage(runs=runs, compare=comp, table=pd.DataFrame(rows))


#: The demo's site: a warped ground (mm: 0, +30, -20, 0 under legs 1..4) on level tracks.
DEMO_GROUND = (0.0, 0.03, -0.02, 0.0)


#: The demo machine's damper (docs/leveling.md §7, option b): each B line charged to
#: 12 MPa at the lift by its preload valve and sealed by its rod lock from the lock on,
#: the damping valves open from the lift's start; the file's 10 MPa precharge is then
#: below every leg's p_A (12.3-13.2 MPa), so each accumulator works.
DEMO_DAMPER = {"rod_preload": 12e6, "rod_preload_mode": "charged", "rod_lock": True}


def _machine_stage(out: Path, files: list, *, cycle, n_bricks) -> dict:
    """The machine on :data:`DEMO_GROUND` in one run: lift off the tracks, level, lock,
    lay the cycle's bricks, with the damper of :data:`DEMO_DAMPER`."""
    from controllers.leveling import LevelingSettings
    from controllers.machine import MACHINE_UNITS, run_machine
    from hydraulics.leveling_plant import Ground
    from hydraulics.params import HSDParams
    from loads.platform_case import robot_scenario_case
    from rbs_hsd.io import content_hash, make_sidecar, write_csv
    from rbs_hsd.plotting.platform_figures import machine_figure

    params = HSDParams()
    sc = robot_scenario_case("cycle", robot=cycle.robot, platform=cycle.platform,
                             n_bricks=n_bricks)
    m = run_machine(platform=cycle.platform, params=params, scenario=sc,
                    ground=Ground(offsets=DEMO_GROUND),
                    settings=LevelingSettings(damper_open="lift"), **DEMO_DAMPER)
    s = m.summary
    side = make_sidecar(kind="machine", units=MACHINE_UNITS, parameters=params.to_dict(),
                        platform=cycle.platform.to_dict(), robot=cycle.robot.describe(),
                        parameters_sha256=content_hash(params.to_dict()),
                        platform_sha256=content_hash(cycle.platform.to_dict()),
                        settings=m.settings, scenario=sc.info, coupling="two-way",
                        input={**DEMO_DAMPER, "precharge": "file", "damper_open": "lift"},
                        Q_static=list(map(float, sc.case.Q_static)),
                        **{k: v for k, v in s.items() if k != "scenario"})
    files.append(write_csv(out / "machine.csv", m.table, sidecar=side,
                           allow_empty=("tool_dx", "tool_dy", "tool_dz", "tool_err")))
    _save_fig(machine_figure(m.table, sidecar=side,
                             title="The machine in one run on a warped ground (0, +30, -20, "
                                   "0 mm): level, lock, lay the bricks (12 MPa charged rod "
                                   "preload, rod locks)"),
              out / "machine.png", files)
    return s


def _largest_shock(profile: LoadProfile) -> float:
    """The load profile's shock force F of largest magnitude, N, with its sign.

    The size of the isolated step; the sign is kept so that an unloading shock stays one.
    """
    return float(profile.F[np.argmax(np.abs(profile.F))])


def _demo_objects(*, cycle: CycleStage, passive: PassiveStage, lqg: LQGStage,
                  step_runs: dict) -> dict:
    """The demo's computed objects by name, for :attr:`DemoResult.objects`.

    The trajectory, base wrench, leg loads and load profile of the cycle, the plant
    parameters, the runs without damper, of the passive grid and of the LQG, the LQG
    design and the isolated-step runs.
    """
    return {"trajectory": cycle.trajectory, "wrench": cycle.wrench, "legs": cycle.legs,
            "profile": cycle.profile, "params": passive.params, "sim_none": passive.sim_none,
            "passive_runs": passive.passive_runs, "design": lqg.design,
            "lqg_run": lqg.lqg_run, "step_runs": step_runs}


def run_demo(
    *, out_dir: str | Path = DEFAULT_OUT, n_bricks: int | None = None, t_end: float | None = None,
    passive_grid=PASSIVE_GRID, seed: int = 0, log: Callable[[str], None] | None = print,
    operating_point=None,
) -> DemoResult:
    """Run the main job and write its files.

    Every argument is checked first (:func:`check_demo_arguments`). The files are
    written into a staging folder inside ``out_dir`` and moved into place together at
    the end (:func:`rbs_hsd.io.replace_files`), so a failed or interrupted run leaves
    the previous run's files as they were.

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
    operating_point : controllers.operating_point.OperatingPoint, optional
        Where the platform stage's runs start (default: the paper's assumed point; the
        machine stage levels the machine itself).

    Returns
    -------
    DemoResult

    Raises
    ------
    ParameterError
        A bad argument (before any work).
    """
    import matplotlib

    matplotlib.use("Agg")
    from rbs_hsd.io import replace_files, staging_folder

    check_demo_arguments(out_dir=out_dir, n_bricks=n_bricks, t_end=t_end,
                         passive_grid=passive_grid, seed=seed)
    out = Path(out_dir)
    files: list[Path] = []
    steps = _Steps(log, total=9)
    with staging_folder(out, prefix=".rbs-hsd-demo-") as stage:
        with steps("bricklaying cycle (IK + timing), base wrench and leg loads"):
            cycle = _cycle_stage(stage, files, n_bricks=n_bricks, t_end=t_end)
        with steps("machine: lift off the tracks on a warped ground, level, lock, lay the "
                   "bricks (one run)"):
            leveling = _machine_stage(stage, files, cycle=cycle, n_bricks=n_bricks)
        passive = _passive_stage(cycle.profile, passive_grid=passive_grid, steps=steps,
                                 leg=cycle.leg)
        with steps("LQG design and closed loop on the nonlinear plant"):
            lqg = _lqg_stage(params=passive.params, profile=cycle.profile, seed=seed,
                             passive=passive)
        F_step = _largest_shock(cycle.profile)
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            with steps(f"isolated step of the largest shock ({F_step:.0f} N): settling"):
                step_runs = _step_stage(params=passive.params, W=cycle.profile.W,
                                        F_step=F_step, u_best=lqg.u_best, design=lqg.design,
                                        model=passive.model, seed=seed)
        with steps("platform on four legs: the cycle and the e-stop, coupled vs isolated"
                   + (" (the paper's operating point)" if operating_point is None else "")):
            plat = _platform_stage(stage, files, cycle=cycle, u=lqg.u_best, t_end=t_end,
                                   operating_point=operating_point)
        with steps("summary table and CSVs"):
            summary, cases = _tables_stage(stage, files, cycle=cycle, passive=passive,
                                           lqg=lqg, step_runs=step_runs, F_step=F_step)
        with steps("figures"):
            _figures_stage(stage, files, cycle=cycle, passive=passive, lqg=lqg,
                           step_runs=step_runs, cases=cases, F_step=F_step)
        files = replace_files(stage, out, files)
    objects = _demo_objects(cycle=cycle, passive=passive, lqg=lqg, step_runs=step_runs)
    return DemoResult(out_dir=out, summary=summary, files=files, leg=cycle.leg,
                      endurance=cycle.endurance, loads_table=cycle.loads_table,
                      passive_table=lqg.passive_table, timings=dict(steps.timings),
                      platform=plat, leveling=leveling,
                      objects=objects)


_SUMMARY_UNITS = {"case": "-", "u_V": "V", "peak_leg_N": "N", "peak_pA_MPa": "MPa",
                  "delta_p": "-", "settling_shock_s": "s", "settling_cycle_s": "s",
                  "peak_dy_mm": "mm", "min_pB_MPa": "MPa", "energy_J": "J",
                  "J_eval": "-", "J_design": "-", "valve_jumps_per_s": "1/s"}
_SUMMARY_MEANING = {
    "peak_leg_N": "largest force on the leg over the cycle (the same load for every case)",
    "delta_p": "(peak p_A - p_set) / p_set over the cycle, p_set = p_A at t = 0 (Eq. 79)",
    "settling_shock_s": "settling of p_A (2 % of its peak excursion, docs/model.md §5) after an "
                        "isolated step of the cycle's largest shock force",
    "settling_cycle_s": "the same definition on the cycle, from its first load change: the "
                        "load never rests, so this is about the cycle's length",
    "peak_dy_mm": "largest |y - y(0)| over the cycle",
    "energy_J": "energy dissipated in valve, tube and viscous friction over the cycle",
    "J_eval": "the common cost of every case (state part of the Bryson-weighted cost over "
              "the cycle, docs/control.md)",
    "J_design": "the LQG design's own cost (Eq. 52, with its input term) of the case: it "
                "charges a fixed valve for not being the design's nominal resistor",
    "valve_jumps_per_s": "samples with a command change > 1 V, per second",
}
"""What each summary column means (also in the summary's sidecar)."""

def _lqg_stage(*, params, profile, seed, passive: PassiveStage) -> LQGStage:
    """LQG design, the passive grid's costs and the LQG run.

    The design's nominal valve command is the fixed command of least J_design under that
    design (a fixed point, :func:`studies.lqg_compare.design_about_best_passive`); every case is
    judged on J_eval over the cycle, and the best fixed command is the one of least J_eval.
    """
    from controllers.evaluation import sim_j_eval
    from controllers.lqg_loop import simulate_lqg
    from lqg.cost import lqr_cost
    from studies.lqg_compare import design_about_best_passive

    chosen = design_about_best_passive(params, passive.passive_runs, W=profile.W)
    design, Js = chosen.design, chosen.J_passive
    horizon = float(profile.t[-1] - profile.t[0])
    table = []
    for u, sim in passive.passive_runs.items():
        m = sim.metrics
        table.append({"u_V": u, "J_eval": sim_j_eval(sim, horizon=horizon), "J_design": Js[u],
                      "delta_p": m.delta_p, "peak_pA": m.peak_pA, "peak_dy_m": m.peak_dy_m,
                      "settling_s": m.settling_s, "min_pB": m.min_pB, "energy_J": m.energy_J})
    passive_table = pd.DataFrame(table)
    best = passive_table.loc[passive_table["J_eval"].idxmin()]
    lqg_run = simulate_lqg(design, profile=profile, seed=seed)
    u_best = float(best["u_V"])
    return LQGStage(design=design, passive_table=passive_table, u_best=u_best,
                    J_best=float(best["J_eval"]),
                    J_none=sim_j_eval(passive.sim_none, horizon=horizon),
                    J_lqg=sim_j_eval(lqg_run.sim, horizon=horizon), lqg_run=lqg_run,
                    J_design={"none": lqr_cost(design, passive.sim_none),
                              "passive": float(Js[u_best]), "lqg": float(lqg_run.J)})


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


def _compare_table(*, leg, F_step, passive: PassiveStage, lqg: LQGStage,
                   step_runs) -> pd.DataFrame:
    """The demo's runs as a ``compare`` table (the columns of ``rbs-hsd control compare``).

    Scenario ``cycle_leg<N>``: no damper, every fixed command of the passive grid, LQG;
    scenario ``step_<F>N``: the three settings on the isolated step. J_eval over each
    scenario, J_design the LQR cost of the demo's design, so ``rbs-hsd plot compare.csv``
    draws the trade-off.
    """
    from controllers.evaluation import evaluate
    from lqg.cost import lqr_cost
    from studies.lqg_compare import COLUMNS as COMPARE_COLUMNS

    def row(scenario, controller, u, sim):
        horizon = float(sim.t[-1] - sim.t[0])
        ev = evaluate(sim, horizon=horizon, J_design=lqr_cost(lqg.design, sim))
        return {"scenario": scenario, "controller": controller, "u_V": u, **ev.to_dict()}

    cycle = f"cycle_leg{leg}"
    rows = [row(cycle, "none", np.nan, passive.sim_none)]
    for u, sim in passive.passive_runs.items():
        rows.append(row(cycle, "passive", float(u), sim))
    rows.append(row(cycle, "lqg", np.nan, lqg.lqg_run.sim))
    step_name = f"step_{F_step:.0f}N"
    for controller, sim in step_runs.items():
        u = lqg.u_best if controller == "passive" else np.nan
        rows.append(row(step_name, controller, u, sim))
    return pd.DataFrame(rows)[list(COMPARE_COLUMNS)]
