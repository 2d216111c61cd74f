"""The whole work cycle in one run, on one plant: feet down, lift, level, lock, open the
damping valves, the robot's work (the bricklaying cycle, an emergency stop or the press
impact), the tilt checked between bricks and re-leveled when out of tolerance.

The leveling plant (:mod:`hydraulics.leveling_plant`: the body on its tracks and four
footed legs, each leg's directional valve, damping valve, accumulator and rod side, the
shared supply) carries the machine through every phase, so the pressures, strokes and gas
states are continuous: the work starts from the state the leveling left, nothing is
re-initialised. The phases and their logic are :class:`controllers.leveling.LevelingController`'s;
this module chooses the precharge, adds the work's load case and reports the work phase
(tool error, placements, delta_p, accumulator margins) beside the leveling's figures.

The damper options (docs/circuit.md): ``precharge="file"`` (the parameters' own, set at
``accumulator.T_charge``), a pressure (Pa, every leg), or ``"auto"``: the machine is
leveled once with the parameters' precharge, and each leg's precharge is set to
:data:`hydraulics.platform_sim.PRECHARGE_FRACTION` of the p_A it then has at the verified
lock (at the gas temperature); the run proper levels again with those precharges.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from controllers.leveling import ARCMIN, LevelingSettings, level_machine
from controllers.loop import StepStrategy
from controllers.registry import causal_platform_controllers
from hydraulics.model import ModelOptions
from hydraulics.params import HSDParams
from hydraulics.platform_sim import leg_params, tool_displacement
from hydraulics.run import PlantRun
from rbs_base.errors import ParameterError, SolverError

#: How a B-line preload valve works (:func:`run_machine`).
PRELOAD_MODES = ("regulated", "charged")

#: How long the preload valves charge the rod sides from each lock in the ``charged``
#: mode, s (assumption: chamber B's ~0.3 L takes ~0.1 s through one land of the 35 L/min
#: valve at a few MPa; 2 s leaves the pressure settled).
PRELOAD_CHARGE_S = 2.0

#: The columns of a machine run, in order (SI; :data:`MACHINE_UNITS`).
MACHINE_COLUMNS = ("t", "phase", "height", "roll", "pitch",
                   *(f"ys{i}" for i in range(1, 5)), *(f"pA{i}" for i in range(1, 5)),
                   *(f"pB{i}" for i in range(1, 5)), *(f"pacc{i}" for i in range(1, 5)),
                   *(f"u{i}" for i in range(1, 5)), *(f"udir{i}" for i in range(1, 5)),
                   *(f"foot{i}" for i in range(1, 5)), "track",
                   "tool_dx", "tool_dy", "tool_dz", "tool_err")

#: Units of :data:`MACHINE_COLUMNS`.
MACHINE_UNITS = {
    "t": "s", "phase": "name", "height": "m (pivot-plane centre above the track plane)",
    "roll": "rad (true)", "pitch": "rad (true)",
    **{f"ys{i}": "m (stroke from fully retracted)" for i in range(1, 5)},
    **{f"pA{i}": "Pa gauge" for i in range(1, 5)},
    **{f"pB{i}": "Pa gauge" for i in range(1, 5)},
    **{f"pacc{i}": "Pa gauge (accumulator oil side)" for i in range(1, 5)},
    **{f"u{i}": "V (damping valve command)" for i in range(1, 5)},
    **{f"udir{i}": "V (directional command)" for i in range(1, 5)},
    **{f"foot{i}": "N (axial leg force, compression positive)" for i in range(1, 5)},
    "track": "N (total track contact force)",
    **{f"tool_d{c}": f"m (tool displacement {c}, platform frame, from the pose at the work's "
       "start; empty before it)" for c in "xyz"},
    "tool_err": "m (|tool displacement|; empty before the work)",
}


@dataclass(frozen=True)
class MachineRun(PlantRun):
    """A whole work cycle.

    Attributes
    ----------
    table : pandas.DataFrame
        :data:`MACHINE_COLUMNS`.
    summary : dict
        The leveling's figures (:func:`controllers.leveling.level_machine`) and the work
        phase's: ``t_work_start_s``, ``placements`` (brick, t_s, tool_err_m),
        ``worst_delta_p_pct`` (:func:`work_delta_p`) and ``accumulator_margin_Pa`` per
        leg over the work,
        ``peak_tool_err_m``, ``operating_point`` (the state the work starts from).
    leveling : LevelingRun
        The run itself (its table, plant, states).
    precharge_Pa : list of float
        Each leg's precharge at the gas temperature, Pa gauge.
    pre_leveling : dict or None
        With ``precharge="auto"``: the first leveling's lock (its p_A per leg).
    """

    table: pd.DataFrame
    summary: dict
    leveling: object
    precharge_Pa: list
    pre_leveling: dict | None = None
    settings: dict = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        return self.leveling.t

    @property
    def x(self) -> np.ndarray:
        return self.leveling.x

    @property
    def plant(self):
        return self.leveling.plant


def machine_leg_params(params: HSDParams, *, precharge="file",
                       gas_temperature: float | None = None, lock: dict | None = None) -> tuple:
    """Each leg's parameters for a precharge choice at a gas temperature (K).

    ``"file"``: the parameters' precharge; a number: that precharge (Pa gauge, set at
    ``accumulator.T_charge``); ``"auto"``: from ``lock`` (``foot_N``, ``pB_Pa`` per leg:
    a leveled lock), :data:`hydraulics.platform_sim.PRECHARGE_FRACTION` of each leg's p_A
    there (:func:`hydraulics.platform_sim.leg_params`, one home for the rule).
    """
    if precharge == "auto":
        if lock is None:
            raise ParameterError("precharge 'auto' needs the leveled lock's leg forces and "
                                 "rod-side pressures")
        return tuple(leg_params(params.replace(p_B0=pB), static_forces=[F], precharge="auto",
                                gas_temperature=gas_temperature)[0]
                     for F, pB in zip(lock["foot_N"], lock["pB_Pa"], strict=True))
    if isinstance(precharge, str) and precharge != "file":
        raise ParameterError(f"precharge {precharge!r}: 'file', 'auto' or a pressure (Pa)")
    return leg_params(params, static_forces=[0.0] * 4,
                      precharge=None if precharge == "file" else precharge,
                      gas_temperature=gas_temperature)


def lock_state(run, k: int) -> dict:
    """The machine's state at sample k of a leveling run (SI lists): each leg's p_A, p_B,
    stroke, accumulator oil pressure and gas volume, axial force; the pose and twist."""
    from controllers.leveling import TWIST_PATTERN

    tab, plant, x = run.table, run.plant, run.x[k]
    legs = plant.legs
    pacc, gas = [], []
    for leg, sl in zip(legs, plant.leg_slices, strict=True):
        names = leg.state_names
        if "pa" not in names:
            pacc.append(float("nan"))
            gas.append(float("nan"))
            continue
        pa = float(x[sl][names.index("pa")])
        pacc.append(pa)
        V_oil = float(leg.oil_volume_acc(pa))
        gas.append(float(leg.params.accumulator.V0 - V_oil))
    row = tab.iloc[k]
    foot = [float(row[f"foot{i}"]) for i in range(1, 5)]
    return {"t_s": float(row["t"]), "height_m": float(row["height"]),
            "roll_rad": float(row["roll"]), "pitch_rad": float(row["pitch"]),
            "pA_Pa": [float(row[f"pA{i}"]) for i in range(1, 5)],
            "pB_Pa": [float(row[f"pB{i}"]) for i in range(1, 5)],
            "strokes_m": [float(row[f"ys{i}"]) for i in range(1, 5)],
            "pacc_Pa": pacc, "gas_volume_m3": gas, "foot_N": foot,
            "twist_N": float(TWIST_PATTERN @ np.asarray(foot))}


def run_machine(*, platform, params: HSDParams, scenario, ground=None,
                settings: LevelingSettings | None = None, precharge="file",
                rod_preload: float | None = None, rod_preload_mode: str = "regulated",
                rod_lock: bool = False, gas_temperature: float | None = None,
                two_way: bool = True, seed: int = 0, controller: str | None = None
                ) -> MachineRun:
    """Level the machine on its ground and run the robot's work on it, in one run.

    Parameters
    ----------
    platform : Platform
    params : HSDParams
    scenario : loads.platform_case.RobotScenario
        The robot's work (its case's Q over time, placements, tool path, inertia); the
        machine is leveled with the robot at rest in the case's first pose.
    ground : hydraulics.leveling_plant.Ground, optional
        Default level ground.
    settings : LevelingSettings, optional
        The leveling's; ``damper_u`` is the damping valves' command in the work, V.
    precharge : "file", "auto" or float
        :func:`machine_leg_params` (Pa gauge for a number).
    rod_preload : float, optional
        Pa gauge, at most the supply's relief: each leg's B-line pressure-reducing and
        relieving valve holds its rod side there, switched in at the lock (from the lift's
        start with ``settings.damper_open="lift"``; the leg option
        ``rod_side="preload"``; its source is assumed to keep the set pressure with the
        pump unloaded). None: the rod sides are locked by the closed centres.
    rod_preload_mode : {"regulated", "charged"}
        ``regulated``: the valves hold the rod sides while the machine stands locked;
        ``charged``: they charge them for :data:`PRELOAD_CHARGE_S` from each lock, then
        switch out (the rod side then sealed by the closed centre, or by the rod lock).
    rod_lock : bool
        Each leg's B port behind a pilot-operated check valve too, closed while the
        machine stands locked (``ModelOptions.rod_lock``): no B-land leakage then.
    gas_temperature : float, optional
        K (-30..80 degC); None: the charging temperature.
    two_way : bool
        The robot rides the platform (its generalised mass in the body).
    seed : int
        Sensor noise (the work under a controller: seed + 1 from the verified lock on).
    controller : str, optional
        A causal platform controller of the registry (``mpc``, ``mpc-preview``,
        ``central-mpc``, ``central-mpc-preview``:
        :func:`controllers.registry.causal_platform_controllers`) driving the
        damping valves in the work (:mod:`controllers.machine_control`), starting from
        ``settings.damper_u``; the work then runs at the controller's sample time (1 ms),
        the leveling before it at its own (10 ms). None: the fixed command
        ``settings.damper_u``.

    Returns
    -------
    MachineRun

    Raises
    ------
    ParameterError
        A bad precharge, temperature or controller; a scenario without a robot
        trajectory.
    SolverError
        The leveling did not lock.
    """
    case = scenario.case
    if controller is not None and controller not in causal_platform_controllers():
        raise ParameterError(f"controller {controller!r} cannot drive the machine's work: one "
                             f"of {', '.join(causal_platform_controllers())} (a fixed "
                             "command: the damper's u; the bound is offline: control compare "
                             "--platform)")
    if two_way and case.M_robot is None:
        raise ParameterError("the robot rides the platform: the scenario needs its inertia "
                             "(a case built from a robot trajectory)")
    settings = LevelingSettings() if settings is None else settings
    robot_mass = case.M_robot[0] if two_way else None
    if rod_preload_mode not in PRELOAD_MODES:
        raise ParameterError(f"rod preload mode {rod_preload_mode!r}: one of "
                             f"{', '.join(PRELOAD_MODES)}")
    rod_side = "locked"
    if rod_preload is not None:
        relief = params.supply.p_relief
        if not (np.isfinite(rod_preload) and 0 < rod_preload <= relief):
            raise ParameterError(f"rod preload {rod_preload!r} Pa must be in (0, {relief:g}] "
                                 "Pa gauge (the supply's relief, supply.p_relief)")
        params = params.replace(p_B0=float(rod_preload))
        rod_side = "preload"
        if rod_preload_mode == "charged":
            settings = dataclasses.replace(settings, preload_charge_s=PRELOAD_CHARGE_S)
    options = ModelOptions(rod_side=rod_side, rod_lock=bool(rod_lock))
    common = dict(platform=platform, params=params, options=options, ground=ground,
                  settings=settings, Q0=case.Q_static, seed=seed, robot_mass=robot_mass)
    pre = None
    lock = None
    if precharge == "auto":
        first = level_machine(**common, leg_params=machine_leg_params(
            params, precharge="file", gas_temperature=gas_temperature))
        k = _sample(first, first.summary["t_verified_s"])
        lock = lock_state(first, k)
        pre = {"t_verified_s": first.summary["t_verified_s"], "pA_Pa": lock["pA_Pa"],
               "pB_Pa": lock["pB_Pa"], "foot_N": lock["foot_N"]}
    each = machine_leg_params(params, precharge=precharge, gas_temperature=gas_temperature,
                              lock=lock)
    if controller is None:
        run = level_machine(**common, cycle=case, leg_params=each)
    else:
        run = _level_and_work(common, case=case, each=each, controller=controller,
                              two_way=two_way, params=params)
    out = _machine_result(run, case=case, scenario=scenario, each=each, pre=pre,
                          settings=settings, ground=ground)
    out.summary.update(rod_preload_Pa=None if rod_preload is None else float(rod_preload),
                       rod_preload_mode=None if rod_preload is None else rod_preload_mode,
                       rod_lock=bool(rod_lock), controller=controller)
    return out


#: The work's plant step under a damper controller (its 1 ms samples): one SDIRK3 step
#: with full Newton, then 4, 16 and 64 steps where it fails (the 64 because an MPC's
#: command switching 0-10 V from one sample to the next, no spool lag on this plant, failed
#: at 16 on the e-stop: measured, docs/leveling.md §7).
WORK_STEP = StepStrategy(substeps=1, newton=3, pieces=1, full_newton=True,
                         refine=(1, 4, 16, 64), extra_newton=3)


def _level_and_work(common: dict, *, case, each, controller: str, two_way: bool, params):
    """The leveling to its verified lock at its own rate, then the work from that state
    (nothing re-initialised) under the phase machine and the damper controller together
    (:class:`controllers.machine_control.MachineController`): one LevelingRun."""
    from controllers.leveling import LEVELING_STEP, leveling_result, leveling_setup
    from controllers.loop import LoopTrace, Scenario, drive
    from controllers.machine_control import MachineController
    from controllers.operating_point import operating_point_from_lock
    from controllers.registry import controller_info
    from hydraulics.platform_sim import AccumulatorInactiveWarning, platform_setup

    seed = int(common["seed"])
    setup = leveling_setup(**{k: v for k, v in common.items() if k != "seed"}, cycle=case,
                           leg_params=each)
    lev, plant = setup.controller, setup.plant
    cycle_s, lev.cycle_s = lev.cycle_s, None          # the first leg: to the verified lock
    sc1 = setup.scenario
    tr1 = drive(lev, plant=plant, seed=seed, compile=False, strategy=LEVELING_STEP,
                scenario=Scenario(t=sc1.t, loads=sc1.loads, x0=sc1.x0))
    if lev.t_verified is None:
        raise SolverError("the leveling did not lock (no verified lock time)")
    # the last sample is the work's first: its state starts the work, its command is redone
    keep = tr1.t.size - 1
    lock = lock_state(leveling_result(plant=plant, trace=tr1, ctrl=lev, cycle=False,
                                      ground=setup.ground, tracks=setup.tracks), keep)
    lev.phases.pop()
    lev.cycle_s = cycle_s
    op = operating_point_from_lock(static_loads=lock["foot_N"], strokes=lock["strokes_m"],
                                   pB=lock["pB_Pa"], Q_static=case.Q_static,
                                   precharge=[q.accumulator.p0 for q in each],
                                   T_charge=float(each[0].accumulator.T_charge))
    u0 = float(lev.s.damper_u)
    damper = controller_info(controller).make_platform(
        params=op.model_params(params), platform=common["platform"],
        Q_static=case.Q_static, u_start=u0)
    dt = float(damper.Tp)
    n2 = int(np.ceil((cycle_s + 2.0) / dt))
    t_work = np.arange(n2 + 1) * dt
    with warnings.catch_warnings():
        # the model's inactive accumulators are the machine's: the run's margins say so
        warnings.simplefilter("ignore", AccumulatorInactiveWarning)
        model = platform_setup(platform=common["platform"], case=case, params=params,
                               options=ModelOptions(valve_lag=True), t=t_work,
                               u0=np.full(4, u0), feet=plant.load.feet,
                               coupling="two-way" if two_way else "one-way",
                               **op.run_arguments(platform=common["platform"],
                                                  Q_static=case.Q_static))
    ctrl = MachineController(leveling=lev, damper=damper, model_plant=model.plant,
                             model_x0=model.x0, model_loads=model.loads,
                             strokes0=lock["strokes_m"])
    t2 = float(tr1.t[keep]) + t_work
    tr2 = drive(ctrl, plant=plant, seed=seed + 1, compile=False, strategy=WORK_STEP,
                scenario=Scenario(t=t2, loads=np.tile(setup.static_loads, (t2.size, 1)),
                                  x0=tr1.x[keep], triggers=sc1.triggers))
    tr = LoopTrace(t=np.r_[tr1.t[:keep], tr2.t], x=np.vstack([tr1.x[:keep], tr2.x]),
                   u=np.vstack([tr1.u[:keep], tr2.u]),
                   loads=np.vstack([tr1.loads[:keep], tr2.loads]),
                   corr=np.r_[tr1.corr[:keep], tr2.corr],
                   retried=np.r_[tr1.retried[:keep], tr2.retried], wall=tr1.wall + tr2.wall,
                   step_time_s=np.r_[tr1.step_time_s[:keep], tr2.step_time_s], log={},
                   log_units={}, path="python", compiled=tr2.compiled)
    run = leveling_result(plant=plant, trace=tr, ctrl=lev, cycle=True, ground=setup.ground,
                          tracks=setup.tracks, phases=list(lev.phases[:keep]) + ctrl.phases)
    run.summary.update(controller=controller, controller_Tp_s=dt,
                       controller_failures=ctrl.failures,
                       controller_step_time_s={
                           "median": float(np.median(tr2.step_time_s)),
                           "max": float(np.max(tr2.step_time_s))})
    return run


def work_delta_p(pA: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Each leg's worst delta_p in the work, %: over each span the robot works without a
    re-level between (phase ``cycle``), (max p_A - p_A at the span's start) / p_A at its
    start, the largest over the spans. A re-level's own pressure changes (the pump loaded
    again) are not shocks and are left out.

    Parameters
    ----------
    pA : ndarray (N, n_legs)
        Pa gauge, from the work's start.
    phase : ndarray (N,)
        Phase names.
    """
    work = np.asarray(phase) == "cycle"
    edges = np.flatnonzero(np.diff(np.r_[0, work.astype(int), 0]))
    worst = np.zeros(pA.shape[1])
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        seg = pA[a:b]
        worst = np.maximum(worst, (seg.max(axis=0) - seg[0]) / seg[0] * 100)
    return worst


def _sample(run, t: float | None) -> int:
    """The sample index of time t (s) in a leveling run."""
    if t is None:
        from rbs_base.errors import SolverError

        raise SolverError("the leveling did not lock (no verified lock time)")
    return int(np.argmin(np.abs(run.table["t"].to_numpy(float) - float(t))))


def _machine_result(run, *, case, scenario, each, pre, settings, ground) -> MachineRun:
    """The machine table and the work phase's figures of a leveling run with its work."""
    s = dict(run.summary)
    tab = run.table
    X, U, plant = run.x, run.u, run.plant
    t = tab["t"].to_numpy(float)
    n = t.size
    t0 = s["t_cycle_start_s"]
    if t0 is None:
        from rbs_base.errors import SolverError

        raise SolverError("the work did not start (the leveling did not lock)")
    k0 = _sample(run, t0)
    pacc = np.full((n, 4), np.nan)
    for i, (leg, sl) in enumerate(zip(plant.legs, plant.leg_slices, strict=True)):
        if "pa" in leg.state_names:
            pacc[:, i] = X[:, sl][:, leg.state_names.index("pa")]
    d = np.full((n, 3), np.nan)
    if case.tool is not None:
        tw = t[k0:] - t[k0]
        tool = np.column_stack([np.interp(tw, case.t - case.t[0], case.tool[:, j])
                                for j in range(3)])
        q = np.column_stack([tab["height"], tab["roll"], tab["pitch"]]).astype(float)[k0:]
        d[k0:] = tool_displacement(q=q - q[0], tool=tool)
    err = np.linalg.norm(d, axis=1)
    cols = {"t": t, "phase": tab["phase"], "height": tab["height"], "roll": tab["roll"],
            "pitch": tab["pitch"]}
    for key in ("ys", "pA", "pB"):
        cols.update({f"{key}{i}": tab[f"{key}{i}"] for i in range(1, 5)})
    cols.update({f"pacc{i + 1}": pacc[:, i] for i in range(4)})
    cols.update({f"u{i}": U[:, plant.input_names.index(f"leg{i}.u")] for i in range(1, 5)})
    cols.update({f"udir{i}": tab[f"udir{i}"] for i in range(1, 5)})
    cols.update({f"foot{i}": tab[f"foot{i}"] for i in range(1, 5)})
    cols.update(track=tab["track"], tool_dx=d[:, 0], tool_dy=d[:, 1], tool_dz=d[:, 2],
                tool_err=err)
    table = pd.DataFrame(cols)[list(MACHINE_COLUMNS)]
    placements = []
    for p in case.placements:
        tk = t0 + float(p["t_s"]) - float(case.t[0])
        if tk <= t[-1]:
            k = _sample(run, tk)
            placements.append({"brick": p["brick"], "t_s": float(t[k]),
                               "tool_err_m": float(err[k])})
    pA = np.column_stack([tab[f"pA{i}"] for i in range(1, 5)]).astype(float)[k0:]
    p0 = [float(q.accumulator.p0) for q in each]
    dp = work_delta_p(pA, tab["phase"].to_numpy()[k0:]).tolist()
    margin = (pA.min(axis=0) - np.asarray(p0)).tolist()
    place = [p["tool_err_m"] for p in placements]
    s.update(t_work_start_s=float(t[k0]), scenario=scenario.name, placements=placements,
             worst_placement_err_m=max(place) if place else None,
             rms_placement_err_m=float(np.sqrt(np.mean(np.square(place)))) if place else None,
             peak_tool_err_m=float(np.nanmax(err[k0:])) if case.tool is not None else None,
             worst_delta_p_pct=dp, accumulator_margin_Pa=margin,
             max_tilt_work_arcmin=float(np.hypot(tab["roll"], tab["pitch"]).to_numpy(float)[k0:]
                                        .max() / ARCMIN),
             precharge_Pa=p0, damper_u_V=float(settings.damper_u),
             operating_point={**lock_state(run, k0), "ground": None if ground is None
                              else ground.to_dict(),
                              "robot_pose_rad": np.asarray(scenario.trajectory.q[0],
                                                           dtype=float).tolist()})
    return MachineRun(table=table, summary=s, leveling=run, precharge_Pa=p0,
                      pre_leveling=pre, settings=run.settings)


__all__ = ["MACHINE_COLUMNS", "MACHINE_UNITS", "PRELOAD_CHARGE_S", "PRELOAD_MODES",
           "WORK_STEP", "MachineRun", "lock_state", "machine_leg_params", "run_machine",
           "work_delta_p"]
