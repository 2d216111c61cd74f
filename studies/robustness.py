"""Robustness of the model- and plan-based controllers: a wrong plan, a wrong model.

Each case changes one thing while the plant stays the nominal one:

* the plan's timing: the robot executes its program 20 ms early (the load arrives 20 ms
  before the plan says) or late;
* the payload: the load's dynamic part is 10 % above the plan (a heavier brick: its
  weight and inertia scale the base wrench's change; for a pulse, the pulse is 10 %
  higher than announced);
* the controller's model: moved mass m and friction b +-30 %, dead volume V_A0 +-30 %,
  static rod-side pressure p_B0 +-0.3 MPa (the LQG-based controllers are designed on
  that model, the MPC predicts and filters with it; the plant keeps the nominal values).

Every row is judged against the best fixed command on the *same* plant and load (the
load changes only in the payload case), so ``ratio`` < 1 means the controller still
beats every fixed valve with the error. The LQG-based controllers are designed about that
best fixed command (the comparison study designs the LQG about its least-J_design fixed
command instead: the nominal rows of the two tables differ for them); the MPCs start at it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

from rbs_base.errors import ParameterError

#: Columns of :func:`robustness_table`.
COLUMNS = ("scenario", "case", "controller", "J_eval", "J_best_fixed", "u_best_fixed_V",
           "ratio", "delta_p", "peak_dy_m", "valve_jumps_per_s")
UNITS = {"scenario": "-", "case": "-", "controller": "-", "J_eval": "-", "J_best_fixed": "-",
         "u_best_fixed_V": "V", "ratio": "-", "delta_p": "-", "peak_dy_m": "m",
         "valve_jumps_per_s": "1/s"}
#: Controllers the study runs by default.
CONTROLLERS = ("preview", "mpc", "mpc-preview")


@dataclass(frozen=True)
class RobustnessCase:
    """One error.

    Attributes
    ----------
    name : str
    plan_lead_s : float
        The load arrives this much before the plan says, s (negative: after).
    load_scale : float
        Actual dynamic load / planned.
    model : dict
        The controller's model: dotted parameter -> ("scale", factor) or ("add", offset SI).
    """

    name: str
    plan_lead_s: float = 0.0
    load_scale: float = 1.0
    model: dict = field(default_factory=dict)

    def model_params(self, params):
        """The controller's (wrong) parameters."""
        if not self.model:
            return params
        changes = {}
        for key, (how, v) in self.model.items():
            base = params.p_B0 if key == "p_B0" else getattr(
                getattr(params, key.split(".")[0]), key.split(".")[1])
            changes[key] = base * v if how == "scale" else base + v
        return params.replace(**changes)


CASES = (
    RobustnessCase("nominal"),
    RobustnessCase("plan executed 20 ms early", plan_lead_s=0.02),
    RobustnessCase("plan executed 20 ms late", plan_lead_s=-0.02),
    RobustnessCase("load 10 % above plan", load_scale=1.1),
    RobustnessCase("model m -30 %", model={"load.m": ("scale", 0.7)}),
    RobustnessCase("model m +30 %", model={"load.m": ("scale", 1.3)}),
    RobustnessCase("model b -30 %", model={"actuator.b": ("scale", 0.7)}),
    RobustnessCase("model b +30 %", model={"actuator.b": ("scale", 1.3)}),
    RobustnessCase("model V_A0 -30 %", model={"actuator.V_A0": ("scale", 0.7)}),
    RobustnessCase("model V_A0 +30 %", model={"actuator.V_A0": ("scale", 1.3)}),
    RobustnessCase("model p_B0 -0.3 MPa", model={"p_B0": ("add", -0.3e6)}),
    RobustnessCase("model p_B0 +0.3 MPa", model={"p_B0": ("add", 0.3e6)}),
)


def _actual_and_plan(profile, case: RobustnessCase):
    from loads.profiles import LoadProfile

    actual = profile if case.load_scale == 1.0 else LoadProfile(
        t=profile.t, W=profile.W, F=profile.F * case.load_scale, meta=profile.meta)
    plan = None
    if case.plan_lead_s or case.load_scale != 1.0:
        # the plan says the load comes plan_lead_s later than it does
        plan = (profile.t + case.plan_lead_s, profile.W + profile.F)
    return actual, plan


def run_case(scenario, case: RobustnessCase, *, controllers=CONTROLLERS, seed: int = 0,
             passive_grid=None, u_design: float | None = None) -> list[dict]:
    """The rows of one scenario and one case (columns :data:`COLUMNS`, SI)."""
    import warnings

    from controllers.evaluation import eval_horizon, evaluate
    from controllers.fixed import PASSIVE_GRID
    from controllers.loop import run_closed_loop
    from controllers.lqg_loop import LQGController
    from controllers.registry import PREVIEW_SAMPLES, controller_info
    from hydraulics.model import ModelOptions, build_model
    from lqg.design import design_lqg
    from lqg.semiactive import SEMIACTIVE

    grid = PASSIVE_GRID if passive_grid is None else passive_grid
    actual, plan = _actual_and_plan(scenario.profile, case)
    span = float(actual.t[-1] - actual.t[0])
    hz = min(eval_horizon(scenario.name, span), span)
    p = scenario.params
    pm = case.model_params(p)
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        passive = controller_info("passive")
        model = build_model(p, ModelOptions())
        J = {float(u): evaluate(passive.run(p, actual, u=float(u), model=model), horizon=hz).J_eval
             for u in grid}
        u_best = min(J, key=J.get)
        for name in controllers:
            if name in ("lqg", "preview"):
                d = design_lqg(pm, W=actual.W, u0=u_design if u_design is not None else u_best,
                               semiactive=SEMIACTIVE)
                ctrl = LQGController(d, preview=PREVIEW_SAMPLES if name == "preview" else 0)
                plant = build_model(p, ModelOptions(valve_lag=True))
                sim = run_closed_loop(ctrl, plant=plant, profile=actual, plan=plan, seed=seed,
                                      u0=d.semiactive.u_nom).sim
            else:
                sim = controller_info(name).run(p, actual, u_best=u_best, seed=seed, plan=plan,
                                                model_params=None if pm is p else pm)
            ev = evaluate(sim, horizon=hz)
            rows.append({"scenario": scenario.name, "case": case.name, "controller": name,
                         "J_eval": ev.J_eval, "J_best_fixed": J[u_best],
                         "u_best_fixed_V": u_best, "ratio": ev.J_eval / J[u_best],
                         "delta_p": ev.delta_p, "peak_dy_m": ev.peak_dy_m,
                         "valve_jumps_per_s": ev.valve_jumps_per_s})
    return rows


def _run(args):
    sc, case, controllers, seed, u_design = args
    return run_case(sc, case, controllers=controllers, seed=seed, u_design=u_design)


def robustness_table(*, scenario_names=("force_1000", "robot"), cases=CASES,
                     controllers=CONTROLLERS, seed: int = 0, workers: int | None = None,
                     progress: bool = True) -> pd.DataFrame:
    """Every case on every scenario (module docstring).

    Parameters
    ----------
    scenario_names : sequence of str
        Scenarios of :func:`studies.lqg_compare.scenarios`.
    cases : sequence of RobustnessCase
    controllers : sequence of str
        Any of ``lqg``, ``preview``, ``mpc``, ``mpc-preview``.
    seed : int
        Sensor-noise seed (the same for every row).
    workers : int, optional
        Processes (default min(2, cores)).
    progress : bool
        tqdm bar.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`.
    """
    from controllers.jobs import map_jobs
    from studies.lqg_compare import scenarios

    ok = ("lqg", "preview", "mpc", "mpc-preview")
    bad = [c for c in controllers if c not in ok]
    if bad or not controllers:
        raise ParameterError(f"robustness controllers {list(controllers)}: each one of "
                             f"{', '.join(ok)}")
    scs = {s.name: s for s in scenarios()}
    unknown = [n for n in scenario_names if n not in scs]
    if unknown or not scenario_names:
        raise ParameterError(f"unknown scenario {unknown[0] if unknown else None!r}; known: "
                             f"{', '.join(scs)}")
    jobs = [(scs[n], c, tuple(controllers), int(seed), None) for n in scenario_names
            for c in cases]
    out = map_jobs(_run, jobs, workers=workers, desc="robustness", unit="case",
                   progress=progress)
    rows = [r for res in out for r in res]
    return pd.DataFrame(rows, columns=list(COLUMNS))


__all__ = ["CASES", "COLUMNS", "CONTROLLERS", "UNITS", "RobustnessCase", "robustness_table",
           "run_case"]
