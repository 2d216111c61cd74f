"""Valve control on the platform: fixed settings, decentralised MPC per leg, the bound.

The plant is the rigid platform on four legs with feet (:mod:`hydraulics.platform`,
:mod:`hydraulics.feet`), each leg's damper with its spool lag; the loads are the robot
scenarios ``cycle`` (a window of :data:`CYCLE_WINDOW` s around its largest load change:
the 80 s cycle is too long for the bound), ``estop`` and ``impact``.

* ``passive``: one command for all four valves (the grid), the best fixed is the least
  J_eval;
* ``mpc`` / ``mpc-preview`` (decentralised): one :class:`controllers.mpc.MPCController`
  per leg on the one-leg model (the mean leg's moved mass), measuring its leg's stroke
  and p_A; its planned load is the leg's quasi-static share of the planned generalised
  force (:func:`leg_split`); the legs do not talk to each other;
* ``central-mpc`` / ``central-mpc-preview``: one MPC for the four valves on the
  platform's model with the platform's eight sensors and every leg's invariants removed
  from its filter (:class:`controllers.central_mpc.CentralMPC`);
* ``optimal``: the J_eval-optimal four-valve schedule for the known load
  (:func:`controllers.optimal.optimal_platform_schedule`).

J_eval on the platform is the sum of the legs' terms (each leg's stroke y_i, its rate,
its p_A against its own p_set, its damper flow) over the scenario's length; the table
also has the tool error and each leg's delta_p.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from controllers.base import PythonController
from controllers.evaluation import EvalWeights, j_eval, valve_jumps_per_s
from rbs_base.errors import ParameterError

#: The platform scenarios of the comparison.
PLATFORM_SCENARIOS = ("cycle", "estop", "impact")
#: Length of the cycle's window, s (it starts 0.5 s before the largest |Q - Q_static|).
CYCLE_WINDOW = 5.0
#: The decentralised MPC's leg model carries the mean static leg load rounded to this, N.
MODEL_LOAD_STEP = 100.0
#: Columns of :func:`platform_compare` and their units.
PLATFORM_COLUMNS = ("scenario", "controller", "u_V", "J_eval", "delta_p", "peak_pA",
                    "tool_err_peak_m", "peak_dy_m", "valve_jumps_per_s", "step_time_median_s",
                    "step_time_p99_s", "delta_p_leg1", "delta_p_leg2", "delta_p_leg3",
                    "delta_p_leg4", "accumulator_margin_Pa")
PLATFORM_COLUMN_UNITS = {"scenario": "-", "controller": "-", "u_V": "V", "J_eval": "-",
                         "delta_p": "- (worst leg)", "peak_pA": "Pa gauge (worst leg)",
                         "tool_err_peak_m": "m", "peak_dy_m": "m (worst leg)",
                         "valve_jumps_per_s": "1/s (all valves)", "step_time_median_s": "s",
                         "step_time_p99_s": "s", **{f"delta_p_leg{i}": "-" for i in range(1, 5)},
                         "accumulator_margin_Pa": "Pa (the least leg's: least p_A minus its "
                                                  "precharge; <= 0: no oil taken)"}


@dataclass(frozen=True)
class PlatformScenario:
    """A platform load case of the comparison: ``name``, ``case`` (PlatformCase), ``info``,
    and ``start``: the operating point its runs start from
    (:class:`controllers.operating_point.OperatingPoint`; None: the paper's assumed one)."""

    name: str
    case: object
    info: dict
    start: object = None

    def start_arguments(self, platform) -> dict:
        """The run's static loads, twist and leg changes of ``start`` ({} at the paper's
        point)."""
        if self.start is None:
            return {}
        return self.start.run_arguments(platform=platform, Q_static=self.case.Q_static)


def platform_scenarios(names=PLATFORM_SCENARIOS, *, platform, robot,
                       window: float = CYCLE_WINDOW,
                       operating_point=None) -> list[PlatformScenario]:
    """The named scenarios (``cycle`` windowed, module docstring), each starting from
    ``operating_point`` (an :class:`controllers.operating_point.OperatingPoint`; None: the
    paper's assumed point)."""
    from loads.platform_case import robot_scenario_case
    from machine.case import case_window

    if platform.n_legs != 4:
        raise ParameterError(f"the platform's controllers drive the machine's four legs; this "
                             f"platform has {platform.n_legs}")
    bad = [n for n in names if n not in PLATFORM_SCENARIOS]
    if bad or not names:
        raise ParameterError(f"unknown platform scenario {bad[0] if bad else None!r}; known: "
                             f"{', '.join(PLATFORM_SCENARIOS)}")
    out = []
    for n in names:
        sc = robot_scenario_case(n, robot=robot, platform=platform)
        case, info = sc.case, dict(sc.info)
        if n == "cycle":
            dev = np.abs(case.Q - case.Q_static).max(axis=1)
            t_peak = float(case.t[int(np.argmax(dev))])
            t0 = min(max(t_peak - 0.5, float(case.t[0])), float(case.t[-1]) - window)
            case = case_window(case, t0=t0, t1=t0 + window)
            info["window_s"] = [t0, t0 + window]
        if operating_point is not None:
            _, _, note = operating_point.start_for(platform=platform, Q_static=case.Q_static)
            info["operating_point"] = {**operating_point.source,
                                       **({"note": note} if note else {})}
        out.append(PlatformScenario(n, case, info, operating_point))
    return out


def leg_split(platform, Q_static) -> tuple[np.ndarray, np.ndarray]:
    """Static axial leg forces F0 (4,) at Q_static and the split S (4, 3): F = F0 + S dQ.

    The least-squares split of :func:`hydraulics.platform.static_leg_forces` (zero twist)
    is linear in Q; S by unit changes of each component.
    """
    from hydraulics.platform import static_leg_forces

    Q0 = np.asarray(Q_static, dtype=float)
    F0 = static_leg_forces(platform=platform, Q0=Q0).forces
    S = np.column_stack([static_leg_forces(platform=platform, Q0=Q0 + 1e3 * e).forces - F0
                         for e in np.eye(3)]) / 1e3
    return np.asarray(F0, dtype=float), S


def leg_motion_matrix(plant) -> np.ndarray:
    """M (2 n_legs, nx): the legs' strokes and rates, [y; v] = M x (``plant.leg_motion`` is
    linear in the platform's small motion)."""
    import casadi as ca

    x = ca.SX.sym("x", plant.nx)
    return np.asarray(ca.Function("jm", [x], [ca.jacobian(plant.leg_motion(x), x)])(
        np.zeros(plant.nx)))


class PlatformSensors(PythonController):
    """The platform's eight sensors: each leg's stroke transducer and p_A transducer."""

    measurements = tuple(f"leg{i}.y" for i in range(1, 5)) + tuple(
        f"leg{i}.pA" for i in range(1, 5))

    def measurement_matrix(self, plant) -> np.ndarray:
        """C (8, nx): the legs' strokes (from the leg kinematics, linear) and their p_A."""
        C = np.zeros((8, plant.nx))
        C[:4] = leg_motion_matrix(plant)[:4]
        for i in range(4):
            C[4 + i, plant.index(f"leg{i + 1}.pA")] = 1.0
        return C

    def noise(self, n: int, seed: int) -> np.ndarray:
        """Sensor noise (n, 8), SI: four position transducers (m), four pressure (Pa)."""
        sig = np.array([self.sensor_noise.position_std] * 4 + [self.sensor_noise.pressure_std] * 4)
        return np.random.default_rng(seed).standard_normal((int(n), 8)) * sig


class DecentralisedMPC(PlatformSensors):
    """One one-leg MPC per leg (module docstring): four valve commands per sample.

    Parameters
    ----------
    params : HSDParams
        One leg's hydraulics (each leg's model carries its own static load, ``for_leg``);
        from an operating point the mean leg there
        (:meth:`controllers.operating_point.OperatingPoint.model_params`).
    platform : Platform
    Q_static : array_like (3,)
        The scenario's static generalised force.
    preview : bool
        The planned load over the horizon (``mpc-preview``) or none (``mpc``).
    u_start : float or array_like (4,)
        Each leg's first command, V.
    settings : MPCSettings, optional
    """

    def __init__(self, *, params, platform, Q_static, preview: bool, u_start=1.5,
                 settings=None) -> None:
        from controllers.mpc import MPCController, MPCSettings

        st = replace(settings or MPCSettings(), preview=bool(preview))
        self.name = "mpc-preview" if preview else "mpc"
        self.Q_static = np.asarray(Q_static, dtype=float)
        self.F0, self.S = leg_split(platform, self.Q_static)
        us = np.broadcast_to(np.asarray(u_start, dtype=float), (4,))
        # one model for the four legs (one compiled prediction): the mean leg's moved
        # mass, its load rounded to MODEL_LOAD_STEP; each leg's own static load enters
        # through its plan and its rest-state start (the legs' loads differ by +-13 %
        # from the mean, inside the +-30 % mass error of the robustness study)
        W_model = float(np.round(self.F0.mean() / MODEL_LOAD_STEP) * MODEL_LOAD_STEP)
        leg_params = params.for_leg(W_model)
        self.legs = [MPCController(leg_params, settings=st, u_start=float(u),
                                   name=f"{self.name} leg {i + 1}")
                     for i, u in enumerate(us)]
        self.Tp = self.legs[0].Tp
        self.preview = self.legs[0].preview
        self.plant_options = {"valve_lag": True}
        self.sensor_noise = self.legs[0].sensor_noise
        self.u_start = us.copy()

    @property
    def failures(self) -> int:
        """QPs that failed in the run, all legs."""
        return int(sum(leg.failures for leg in self.legs))

    def reset(self, plant, x0) -> None:
        x0 = np.asarray(x0, dtype=float)
        for i, leg in enumerate(self.legs):
            u_eff = float(x0[plant.index(f"leg{i + 1}.u_eff")])
            leg.reset(leg.model, leg.model.rest_state(W=float(self.F0[i]), u=u_eff))

    def step(self, k, t, y_m, preview):
        Qw = np.asarray(preview, dtype=float)[:, :3]
        F = self.F0[None, :] + (Qw - self.Q_static[None, :]) @ self.S.T  # (npv, 4)
        return np.array([leg.step(k, t, np.array([y_m[i], y_m[4 + i]]), F[:, i:i + 1])
                         for i, leg in enumerate(self.legs)])


def scenario_setup(sc: PlatformScenario, *, platform, params, feet, u0,
                   coupling: str | None = None):
    """(t, PlatformSetup) of a scenario on the 1 ms grid with the spool lag (``coupling``:
    the robot's, :func:`hydraulics.platform_sim.simulate_platform`)."""
    from hydraulics.model import ModelOptions
    from hydraulics.platform_sim import platform_setup
    from hydraulics.simulate import time_grid

    t = time_grid(sc.case.t, dt=1e-3, t_end=None)
    setup = platform_setup(platform=platform, case=sc.case, params=params,
                           options=ModelOptions(valve_lag=True), t=t,
                           u0=np.broadcast_to(np.asarray(u0, float), (4,)), feet=feet,
                           coupling=coupling, **sc.start_arguments(platform))
    return t, setup


def run_platform_controller(ctrl, sc: PlatformScenario, *, platform, params, feet,
                            seed: int = 0, substeps: int = 2, coupling: str | None = None):
    """A Python controller's closed loop on the platform (the one driver,
    :func:`controllers.loop.drive`): (PlatformRun, step times s)."""
    from controllers.loop import Scenario, StepStrategy, drive
    from hydraulics.platform_sim import platform_result

    t, setup = scenario_setup(sc, platform=platform, params=params, feet=feet, u0=ctrl.u_start,
                              coupling=coupling)
    tr = drive(ctrl, plant=setup.plant, seed=int(seed),
               strategy=StepStrategy(substeps=int(substeps), newton=3),
               scenario=Scenario(t=t, loads=setup.loads, x0=setup.x0, monitor=setup.monitor))
    solver = dict(method=f"sdirk3 + {ctrl.name} (python)", dt=ctrl.Tp,
                  substeps=int(substeps), retried_samples=int(np.sum(tr.retried)),
                  qp_failures=int(ctrl.failures))
    run = platform_result(setup, case=sc.case, t=t, x=tr.x, u=tr.u, damper="passive",
                          wall=tr.wall, solver=solver, dt=ctrl.Tp)
    return run, tr.step_time_s


def platform_arrays(run) -> dict:
    """Each leg's (y, v, pA, qc), (N, 4) arrays, SI, of a platform run."""
    yv = np.asarray(run.plant.leg_motion.map(run.t.size)(run.x.T)).T
    cols = {"y": yv[:, :4], "v": yv[:, 4:8]}
    for k in ("pA", "qc"):
        cols[k] = np.column_stack([run.state(f"leg{i}.{k}") for i in range(1, 5)])
    return cols


def platform_j_eval(run, *, horizon: float, weights: EvalWeights | None = None) -> float:
    """J_eval of a platform run: the legs' terms summed, each p_A against its own p_set."""
    a = platform_arrays(run)
    return j_eval(t=run.t, y=a["y"], v=a["v"], pA=a["pA"], qc=a["qc"], p_set=a["pA"][0],
                  horizon=horizon, weights=weights)


def evaluate_platform(run, *, horizon: float, step_times=None) -> dict:
    """The comparison row's metrics of a platform run (:data:`PLATFORM_COLUMNS`, SI)."""
    a = platform_arrays(run)
    pA = a["pA"]
    dp = (pA.max(axis=0) - pA[0]) / pA[0]
    st = None if step_times is None else np.asarray(step_times, dtype=float)
    err = run.tool_err
    return {"J_eval": platform_j_eval(run, horizon=horizon), "delta_p": float(dp.max()),
            "peak_pA": float(pA.max()),
            "tool_err_peak_m": float(err.max()) if err is not None else float("nan"),
            "peak_dy_m": float(np.abs(a["y"] - a["y"][0]).max()),
            "valve_jumps_per_s": valve_jumps_per_s(run.t, run.u),
            "step_time_median_s": float(np.median(st)) if st is not None else float("nan"),
            "step_time_p99_s": float(np.percentile(st, 99)) if st is not None else float("nan"),
            **{f"delta_p_leg{i + 1}": float(dp[i]) for i in range(4)},
            "accumulator_margin_Pa": float(min(pA[:, i].min() - leg.params.accumulator.p0
                                               for i, leg in enumerate(run.plant.legs)))}


def run_fixed(sc: PlatformScenario, u: float, *, platform, params, feet,
              coupling: str | None = None):
    """The platform with all four valves at the fixed command u (V), spool lag on."""
    from hydraulics.platform_sim import simulate_platform

    return simulate_platform(platform=platform, case=sc.case, params=params, u=float(u),
                             valve_lag=True, feet=feet, coupling=coupling,
                             **sc.start_arguments(platform))


def platform_run(name: str, sc: PlatformScenario, *, platform, params, feet, seed: int = 0,
                 u_best: float = 1.5, starts=None, coupling: str | None = None):
    """One registered platform controller (:mod:`controllers.registry`) on one scenario:
    (PlatformRun, step times or None)."""
    from controllers.registry import controller_info, controller_names

    known = controller_names(plant="platform")
    if name not in known:
        raise ParameterError(f"unknown platform controller {name!r}; known: {', '.join(known)}")
    return controller_info(name).run_platform(sc, platform=platform, params=params, feet=feet,
                                              seed=seed, u_best=u_best, starts=starts,
                                              coupling=coupling)


def bound_notes(scenario: str, rows: list[dict], failed_starts: dict) -> list[str]:
    """What a comparison must say about its bound (the last of ``rows``): each start it
    left out (``failed_starts``: name -> why) and each row with a lower J_eval than the
    bound's (the bound is then a local optimum, not a bound)."""
    notes = [f"{scenario}: the bound left out the start {name!r}: its optimised schedule "
             f"did not re-simulate ({why})" for name, why in failed_starts.items()]
    J_bound = rows[-1]["J_eval"]
    for r in rows[:-1]:
        if r["J_eval"] < J_bound:
            who = r["controller"] + ("" if np.isnan(r["u_V"]) else f" {r['u_V']:g} V")
            notes.append(f"{scenario}: {who} has a lower J_eval ({r['J_eval']:.6g}) than the "
                         f"bound ({J_bound:.6g}): the bound is a local optimum here, not a "
                         "bound")
    return notes


def _scenario_rows(args) -> tuple[list[dict], list[str]]:
    """One scenario's rows, and what it must say about its bound (:func:`bound_notes`)."""
    import warnings

    sc, controllers, grid, seed, platform, params, feet, coupling = args
    on = {"platform": platform, "params": params, "feet": feet, "coupling": coupling}
    span = float(sc.case.t[-1] - sc.case.t[0])
    rows, runs, notes = [], {}, []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fixed = {float(u): run_fixed(sc, u, **on) for u in grid}
        J = {u: platform_j_eval(r, horizon=span) for u, r in fixed.items()}
        u_best = min(J, key=J.get)
        for name in controllers:
            if name == "passive":
                rows += [{"scenario": sc.name, "controller": "passive", "u_V": u,
                          **evaluate_platform(r, horizon=span)} for u, r in fixed.items()]
                continue
            if name == "optimal":
                continue
            run, st = platform_run(name, sc, **on, seed=seed, u_best=u_best)
            runs[name] = run
            rows.append({"scenario": sc.name, "controller": name, "u_V": np.nan,
                         **evaluate_platform(run, horizon=span, step_times=st)})
        if "optimal" in controllers:
            starts = {f"passive {u_best:g} V": u_best}
            starts.update({n: r.u for n, r in runs.items()})
            run, _ = platform_run("optimal", sc, **on, u_best=u_best, starts=starts)
            rows.append({"scenario": sc.name, "controller": "optimal", "u_V": np.nan,
                         **evaluate_platform(run, horizon=span)})
            notes += bound_notes(sc.name, rows, run.solver["bound"]["failed_starts"])
    return rows, notes


def platform_compare(*, platform, robot, params=None, scenario_names=PLATFORM_SCENARIOS,
                     controllers=None, passive_grid=None, seed: int = 0,
                     feet=None, workers: int | None = None, progress: bool = True,
                     coupling: str | None = None, operating_point=None) -> pd.DataFrame:
    """Every controller on every platform scenario (module docstring).

    Parameters
    ----------
    platform : Platform
    robot : robot.model.RobotModel
    params : HSDParams, optional
        One leg's hydraulics (default ``HSDParams()``).
    scenario_names : sequence of str
        Of :data:`PLATFORM_SCENARIOS`.
    controllers : sequence of str
        Registered platform controllers (default: every one,
        ``controller_names(plant="platform")``; ``passive`` rows: every grid command).
    passive_grid : sequence of float, optional
        Fixed commands, V (default 0.5 .. 10 V in 0.5 V).
    seed : int
        Sensor-noise seed.
    feet : FootParams, optional
        Default ``FootParams()`` (the feet on the ground).
    workers : int, optional
        Processes (default min(2, cores)).
    coupling : {"one-way", "two-way"}, optional
        The robot's coupling to the platform (default two-way,
        :func:`hydraulics.platform_sim.run_coupling`).
    operating_point : controllers.operating_point.OperatingPoint, optional
        Where every run starts (default the paper's assumed point).

    Returns
    -------
    pandas.DataFrame
        :data:`PLATFORM_COLUMNS` (units :data:`PLATFORM_COLUMN_UNITS`); ``attrs["notes"]``:
        one line per start the bound left out (its schedule did not re-simulate) and per
        run with a lower J_eval than the bound's.
    """
    from controllers.fixed import PASSIVE_GRID
    from controllers.jobs import map_jobs
    from controllers.registry import controller_names
    from hydraulics.feet import FootParams
    from hydraulics.params import HSDParams

    known = controller_names(plant="platform")
    controllers = known if controllers is None else tuple(controllers)
    bad = [c for c in controllers if c not in known]
    if bad or not controllers:
        raise ParameterError(f"unknown platform controller {bad[0] if bad else None!r}; "
                             f"known: {', '.join(known)}")
    scs = platform_scenarios(tuple(scenario_names), platform=platform, robot=robot,
                             operating_point=operating_point)
    params = HSDParams() if params is None else params
    feet = FootParams() if feet is None else feet
    grid = tuple(PASSIVE_GRID if passive_grid is None else passive_grid)
    jobs = [(sc, tuple(controllers), grid, int(seed), platform, params, feet, coupling)
            for sc in scs]
    out = map_jobs(_scenario_rows, jobs, workers=workers, desc="platform compare",
                   unit="scenario", progress=progress)
    df = pd.DataFrame([r for rows, _ in out for r in rows], columns=list(PLATFORM_COLUMNS))
    df.attrs["notes"] = [n for _, notes in out for n in notes]
    return df


__all__ = [
    "CYCLE_WINDOW",
    "PLATFORM_COLUMNS",
    "PLATFORM_COLUMN_UNITS",
    "PLATFORM_SCENARIOS",
    "DecentralisedMPC",
    "PlatformScenario",
    "bound_notes",
    "evaluate_platform",
    "leg_motion_matrix",
    "leg_split",
    "platform_arrays",
    "platform_compare",
    "platform_j_eval",
    "platform_run",
    "platform_scenarios",
    "run_fixed",
    "run_platform_controller",
    "scenario_setup",
]
