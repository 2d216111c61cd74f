"""``rbs-hsd control``: every controller on the same plant, load, noise and cost."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from rbs_hsd.commands.params import (
    add_coupling_argument,
    add_params_argument,
    coupling_from_args,
    params_from_args,
    seed_value,
)

DESCRIPTION = """\
Compare valve controllers honestly: the same plant, loads, sensor noise and one cost,
J_eval (the state part of the Bryson-weighted cost: y 0.88 mm, v 60 mm/s, p_A 3 % of
p_set, q_c 38 L/min, over 2 s for the pulses and the scenario's length otherwise), with
the physical metrics beside it and the offline optimum (the bound) as the reference.

  rbs-hsd control compare [--controllers none,passive,lqg,optimal] [--forces N ...]
                          [--scenarios NAME ...] [--seed K] [--workers N] -o C.csv
  rbs-hsd control simulate --controller NAME (--profile X.csv | --loads L.csv --leg N) -o R.csv
  rbs-hsd control robustness [--scenarios force_1000 robot] [--controllers preview,mpc,mpc-preview]
                             [--seed K] [--workers N] -o R.csv
"""

ROBUSTNESS_DESCRIPTION = """\
The plan- and model-based controllers with one error each while the plant stays nominal:
the plan executed 20 ms early / late, the load's dynamic part 10 % above the plan (a
heavier brick), the controller's model with m, b or V_A0 -30 % / +30 %, p_B0 -0.3 / +0.3
MPa. One row per (scenario, case, controller): scenario, case, controller, J_eval [-],
J_best_fixed [-, the best fixed command on the same plant and load], u_best_fixed_V [V],
ratio [-, J_eval / J_best_fixed: below 1 the controller still beats every fixed valve],
delta_p [-], peak_dy_m [m], valve_jumps_per_s [1/s].
"""

COMPARE_DESCRIPTION = """\
One row per (scenario, controller, fixed command): scenario, controller, u_V [V, fixed
commands only], J_eval [-], J_design [-, the LQG design's own cost of the run, with its
input term; empty without the LQG], delta_p [-], peak_pA [Pa gauge], peak_dy_m [m],
settling_s [s], rms_y [m], min_pB [Pa gauge], energy_J [J, dissipated], valve_jumps_per_s
[1/s, samples with a command change > 1 V], step_time_median_s, step_time_p99_s [s, one
controller step on one core; empty without an online step]. Scenarios: force_250 ..
force_5000 (0.2 s pulses), irregular (10 shocks, 5 s), robot (2 s window of the cycle's
most loaded leg). Controllers: none, passive (every fixed command of the grid), lqg,
preview (the LQG with the plan's feed-forward), mpc, mpc-preview (nonlinear MPC without
and with the plan; for the pulses and the irregular train the "plan" stands for a shock
the robot program announces), optimal (the bound: the J_eval-optimal schedule for the
known load, started from the best fixed command and every other controller's u(t)).
With --platform: the platform on four legs with feet and the spool lag, scenarios cycle
(a 5 s window from 0.5 s before its largest load change), estop, impact; controllers
passive (one command for all valves), mpc and mpc-preview (decentralised: one MPC per
leg), central-mpc and central-mpc-preview (one MPC for the four valves on the platform's
model), optimal (the four-valve bound); columns scenario, controller, u_V, J_eval [-, the
legs' terms summed], delta_p and peak_pA [the worst leg's], tool_err_peak_m [m],
peak_dy_m [m, worst leg], valve_jumps_per_s, step_time_median_s, step_time_p99_s [s,
the controller's step], delta_p_leg1..4 [-], accumulator_margin_Pa [Pa, the least leg's];
every run from the operating point (--operating-point: by default the machine leveled on
the default ground, 'paper' the paper's assumed point, or a leveled machine's file). The
one-leg scenarios are at the paper's point.
Printed: per scenario, the best
fixed command (an oracle), the best single setting for all scenarios, each controller
and the fraction of the gap single setting -> bound it closes (also in the sidecar).
The bound is started from the best fixed command and every other controller's u(t); a
start whose optimised schedule does not re-simulate is left out, and a run below the
bound (a local optimum) is named: both on stderr and in the sidecar's notes.
"""

SIMULATE_DESCRIPTION = """\
One controller over a load history (--profile X.csv: t [s], W [N], F [N]; or --loads
L.csv --leg N), on the plant it asks for (the LQG: with the spool lag). Output CSV (SI):
t, y, v, pA, pB, qc, pacc, pL, F (as rbs-hsd simulate), u [V, the command sent], yhat
[m], pAhat [Pa gauge] (the LQG's estimates; empty for the others). Controllers: none,
passive (--u V), lqg and preview (designed about --u0 V; preview adds the planned
load's feed-forward over 0.2 s), mpc and mpc-preview (the nonlinear MPC, started at the
best fixed command of the 0.5 V grid; mpc-preview sees the profile as the plan),
optimal (the bound over the profile, started from that best fixed command). The
sidecar holds J_eval (over the profile), the metrics and the settings. With --platform
--scenario S: the platform columns of rbs-hsd platform simulate (t, z, roll, pitch,
y1..y4, pA1..4, pB1..4, qc1..4, pacc1..4, u1..4 [V], foot1..4, tool_dx/dy/dz, tool_err;
SI) and J_eval, the tool error and each leg's delta_p in the sidecar.
"""


def _add_operating_point(p) -> None:
    from rbs_hsd.commands.platform import add_operating_point_argument

    add_operating_point_argument(p, what="with --platform: start every run from",
                                 default=None)


def _register_compare(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("compare", help="controllers on one cost and the physical metrics -> CSV",
                       description=COMPARE_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", default=None, metavar="A,B,...",
                   help="comma-separated controllers (default none,passive,lqg,optimal; with "
                        "--platform all of passive,mpc,mpc-preview,central-mpc,"
                        "central-mpc-preview,optimal)")
    p.add_argument("--forces", type=float, nargs="+", default=None, metavar="N",
                   help="pulse amplitudes, N (default 250 500 1000 2000 3000 5000)")
    p.add_argument("--scenarios", nargs="+", default=None, metavar="NAME",
                   help="keep only these scenarios (force_<N>, irregular, robot)")
    p.add_argument("--grid-step", type=float, default=0.5, metavar="V",
                   help="step of the fixed-command grid up to 10 V, V (default 0.5)")
    p.add_argument("--seed", type=seed_value, default=0, metavar="K",
                   help="seed of the irregular train and the sensor noise (default 0)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes (default min(2, cores))")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--platform", action="store_true",
                   help="the platform on four legs with feet (scenarios cycle, estop, impact; "
                        "controllers passive, mpc, mpc-preview, central-mpc, "
                        "central-mpc-preview, optimal)")
    add_coupling_argument(p, platform_flag=True)
    _add_operating_point(p)
    p.add_argument("-o", "--output", required=True, metavar="C.csv", help="output CSV file")
    p.set_defaults(func=run_compare)
    return p


def _register_simulate(sub) -> argparse.ArgumentParser:
    from rbs_hsd.commands.lqg import DEFAULT_U0

    p = sub.add_parser("simulate", help="one controller over a load history -> CSV",
                       description=SIMULATE_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controller", required=True, metavar="NAME",
                   help="none, passive, lqg, preview, mpc, mpc-preview or optimal; with --platform "
                        "also central-mpc, central-mpc-preview")
    p.add_argument("--platform", action="store_true",
                   help="the platform on four legs (with --scenario; controllers passive, "
                        "mpc, mpc-preview, central-mpc, central-mpc-preview, optimal)")
    p.add_argument("--scenario", default=None, choices=("cycle", "estop", "impact"),
                   help="platform scenario (with --platform)")
    add_coupling_argument(p, platform_flag=True)
    _add_operating_point(p)
    src = p.add_mutually_exclusive_group(required=False)
    src.add_argument("--loads", metavar="L.csv", help="leg-loads CSV (t, W1..W4, F1..F4; s, N)")
    src.add_argument("--profile", metavar="X.csv", help="load-profile CSV (t, W, F; s, N)")
    p.add_argument("--leg", type=int, default=None, metavar="N", help="leg 1..4 (with --loads)")
    p.add_argument("--u", type=float, default=None, metavar="V",
                   help="fixed command of passive, V (0..10)")
    p.add_argument("--u0", type=float, default=DEFAULT_U0, metavar="V",
                   help=f"nominal command of the LQG design, V (default {DEFAULT_U0:g})")
    p.add_argument("--seed", type=seed_value, default=0, metavar="K", help="sensor-noise seed")
    add_params_argument(p)
    p.add_argument("-o", "--output", required=True, metavar="R.csv", help="output CSV file")
    p.set_defaults(func=run_simulate)
    return p


def _register_robustness(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("robustness", help="plan and model errors of the predictive controllers "
                       "-> CSV", description=ROBUSTNESS_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenarios", nargs="+", default=["force_1000", "robot"], metavar="NAME",
                   help="scenarios (default force_1000 robot)")
    p.add_argument("--controllers", default="preview,mpc,mpc-preview", metavar="A,B,...",
                   help="any of lqg, preview, mpc, mpc-preview (default preview,mpc,mpc-preview)")
    p.add_argument("--seed", type=seed_value, default=0, metavar="K", help="sensor-noise seed")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes (default min(2, cores))")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("-o", "--output", required=True, metavar="R.csv", help="output CSV file")
    p.set_defaults(func=run_robustness)
    return p


SUBCOMMANDS = {"compare": _register_compare, "simulate": _register_simulate,
               "robustness": _register_robustness}


def register(subparsers) -> argparse.ArgumentParser:
    from rbs_hsd.commands.groups import register_group

    return register_group(subparsers, "control", help="controllers compared on one cost; the bound",
                          description=DESCRIPTION, subcommands=SUBCOMMANDS)


#: Most fixed commands of a grid: each is a whole run per scenario (0.01 V steps).
MAX_GRID_COMMANDS = 1000


def passive_grid(step: float) -> tuple[float, ...]:
    """Fixed commands step, 2 step, ... up to 10 V (``--grid-step``)."""
    from rbs_base.errors import ParameterError

    if not (np.isfinite(step) and 0 < step <= 10):
        raise ParameterError(f"--grid-step {step!r} V must be in (0, 10]")
    n = int(np.floor(10.0 / step + 1e-9))
    if n > MAX_GRID_COMMANDS:
        raise ParameterError(f"--grid-step {step:g} V makes {n} fixed commands, each a whole "
                             f"run per scenario; at most {MAX_GRID_COMMANDS} (a step of at "
                             f"least {10.0 / MAX_GRID_COMMANDS:g} V)")
    return tuple(np.round(np.arange(step, 10.0 + 1e-9, step), 10))


def _checked_params(args):
    """The parameters of ``control simulate``, with --u and --seed checked against them."""
    from rbs_base.errors import ParameterError

    params = params_from_args(args)
    if args.controller == "passive":
        if args.u is None:
            raise ParameterError("--controller passive needs --u V (the fixed command)")
        params.check_u(args.u)
    elif args.u is not None:
        raise ParameterError(f"--u applies to --controller passive, not {args.controller}")
    return params


def best_fixed(j_of_u, *, step: float = 0.5) -> tuple[float, float]:
    """(u V, J_eval) of the least J_eval over the fixed-command grid; ``j_of_u(u)`` -> J_eval."""
    Js = {u: float(j_of_u(u)) for u in passive_grid(step)}
    u = min(Js, key=Js.get)
    return u, Js[u]


def write_table(path, df, *, sidecar) -> None:
    """Write a comparison table; NaN (not applicable) as empty cells."""
    from rbs_hsd.io import write_csv

    out = df.copy()
    for c in out.columns:
        if out[c].dtype.kind == "f" and out[c].isna().any():
            out[c] = [("" if not np.isfinite(v) else repr(float(v))) for v in out[c]]
    write_csv(path, out, sidecar=sidecar)


def _print_summary(gap) -> None:
    print(f"\nJ_eval per scenario (best single setting for all scenarios: "
          f"{gap['u_single_V'].iloc[0]:g} V); gap closed = (J_ref - J) / (J_ref - J_bound) "
          "from the single setting and from the best fixed command")
    print(f"{'scenario':12s} {'controller':26s} {'J_eval':>10s} {'/best fixed':>12s} "
          f"{'gap single':>11s} {'gap fixed':>10s} {'delta_p %':>10s} {'peak dy mm':>11s} "
          f"{'jumps/s':>8s}")

    def fmt(v):
        return "" if not np.isfinite(v) else f"{v:+.2f}"

    for r in gap.itertuples():
        label = r.controller + (f" {r.u_best_fixed_V:g} V" if r.controller ==
                                "passive (best fixed)" else "")
        print(f"{r.scenario:12s} {label:26s} {r.J_eval:10.4g} {r.ratio_to_best_fixed:12.3f} "
              f"{fmt(r.gap_closed):>11s} {fmt(r.gap_closed_fixed):>10s} "
              f"{r.delta_p * 100:10.3f} {r.peak_dy_m * 1e3:11.4f} {r.valve_jumps_per_s:8.3g}")
    worse = gap[~gap["controller"].isin(["passive (best fixed)", "passive (single setting)",
                                         "optimal", "none"])
                & (gap["ratio_to_best_fixed"] > 1.0)]
    if not worse.empty:
        print("\nwhere the best fixed valve wins on J_eval: " + ", ".join(
            f"{r.controller} on {r.scenario} ({(r.ratio_to_best_fixed - 1) * 100:.0f} % worse)"
            for r in worse.itertuples()))


def run_compare(args: argparse.Namespace) -> int:
    from rbs_base.errors import ParameterError
    from rbs_hsd.io import make_sidecar
    from rbs_hsd.operating_point import PAPER_POINT
    from studies.lqg_compare import FORCES, UNITS, check_controllers, compare, gap_summary

    args.coupling = coupling_from_args(args)
    if args.operating_point not in (None, "paper") and not args.platform:
        from rbs_base.errors import ParameterError

        raise ParameterError("--operating-point applies with --platform (the one-leg "
                             "commands reproduce the paper at its operating point)")
    if args.platform:
        return _run_compare_platform(args)

    given = "none,passive,lqg,optimal" if args.controllers is None else args.controllers
    names = check_controllers([c.strip() for c in given.split(",") if c.strip()])
    grid = passive_grid(args.grid_step)
    forces = tuple(args.forces) if args.forces is not None else FORCES
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers {args.workers!r} must be >= 1")
    need = names if "passive" in names else ("passive", *names)
    df = compare(forces=forces, passive_grid=grid, seed=args.seed,
                 progress=not args.no_progress, workers=args.workers, controllers=need,
                 scenario_names=args.scenarios)
    gap = gap_summary(df)
    if "passive" not in names:
        df = df[df["controller"] != "passive"]
    side = make_sidecar(operating_point=PAPER_POINT, kind="compare", units=UNITS,
                        parameters={"controllers": list(names), "forces_N": list(forces),
                                    "scenarios": args.scenarios, "passive_grid_V": list(grid),
                                    "seed": args.seed},
                        gap_summary=gap.to_dict(orient="records"))
    write_table(args.output, df, sidecar=side)
    _print_summary(gap)
    print(f"\n{len(df)} rows ({df['scenario'].nunique()} scenarios) -> {args.output}")
    return 0


def _check_leg_simulate(args: argparse.Namespace) -> None:
    """Check the input and controller of a one-leg ``control simulate`` before any work.

    Raises
    ------
    ParameterError
        ``--scenario`` without ``--platform``, neither ``--profile`` nor ``--loads``, or a
        controller that does not drive one leg.
    """
    from controllers.registry import controller_names
    from rbs_base.errors import ParameterError

    if args.scenario is not None:
        raise ParameterError("--scenario applies with --platform")
    if not (args.loads or args.profile):
        raise ParameterError("give --profile X.csv or --loads L.csv --leg N (or --platform "
                             "--scenario S)")
    known = controller_names(plant="leg")
    if args.controller in controller_names(plant="platform") and args.controller not in known:
        raise ParameterError(f"--controller {args.controller!r} drives the platform only: give "
                             "--platform --scenario S")
    if args.controller not in known:
        raise ParameterError(f"--controller {args.controller!r}: one of {', '.join(known)}")


def _best_fixed_leg(params, prof, *, span: float) -> tuple[float, float]:
    """The fixed valve command (V) of least J_eval over ``span`` s, and that J_eval.

    The start and reference of the controllers that are judged against the best fixed
    valve (optimal, mpc, mpc-preview); :func:`best_fixed` on the passive run.
    """
    from controllers.evaluation import sim_j_eval
    from controllers.registry import controller_info

    fixed = controller_info("passive")
    return best_fixed(lambda u: sim_j_eval(fixed.run(params, prof, u=u), horizon=span))


def _lqg_leg_run(args: argparse.Namespace, params, prof):
    """The LQG (or, with ``--controller preview``, the LQG with the plan) on the profile.

    The design is about ``--u0`` V with the semi-active valve.

    Returns
    -------
    tuple
        The run's DataFrame (with the estimates yhat [m] and pAhat [Pa gauge]), its
        :class:`hydraulics.simulate.SimResult` and the :class:`lqg.design.LQGDesign`.
    """
    from controllers.lqg_loop import simulate_lqg
    from controllers.registry import PREVIEW_SAMPLES
    from lqg.design import design_lqg
    from lqg.semiactive import SEMIACTIVE

    design = design_lqg(params, W=prof.W, u0=args.u0,
                        semiactive=SEMIACTIVE)
    run = simulate_lqg(design, profile=prof, seed=args.seed,
                       preview=PREVIEW_SAMPLES if args.controller == "preview" else 0)
    return run.to_dataframe(), run.sim, design


def _optimal_leg_run(params, prof, *, span: float, u_best: float):
    """The offline optimum (the bound) over ``span`` s, started from the best fixed command.

    Returns
    -------
    tuple
        The :class:`hydraulics.simulate.SimResult` and the optimiser's summary for the
        sidecar (J_optimizer, starts, wall_s in s, iterations, stored_starts: the starts
        read from the cache).
    """
    from controllers.optimal import optimal_schedule

    opt = optimal_schedule(params, prof, horizon=span,
                           starts={f"passive {u_best:g} V": u_best})
    return opt.sim, {"J_optimizer": opt.J_optimizer, "starts": opt.starts,
                     "wall_s": opt.wall_s, "iterations": opt.iterations,
                     "stored_starts": list(opt.stored_starts)}


def _registry_leg_run(args: argparse.Namespace, params, prof, *, u_best: float | None):
    """A controller of the registry on the profile: none, passive (``--u`` V) or an MPC.

    The MPCs (mpc, mpc-preview) start at ``u_best`` V, the best fixed command, with
    ``--seed``.
    """
    from controllers.registry import controller_info

    kw = {"u": args.u} if args.controller == "passive" else {}
    if u_best is not None:
        kw = {"u_best": u_best, "seed": args.seed}
    return controller_info(args.controller).run(params, prof, **kw)


def _leg_frame(sim, controller: str):
    """The run's DataFrame with the command u (V; 0 without a damper) and empty estimates.

    The columns yhat [m] and pAhat [Pa gauge] are NaN: only the LQG makes estimates.
    """
    df = sim.to_dataframe()
    df["u"] = sim.u if controller != "none" else 0.0
    df["yhat"] = np.nan
    df["pAhat"] = np.nan
    return df


def run_simulate(args: argparse.Namespace) -> int:
    """``rbs-hsd control simulate``: one controller over a load history, written as CSV."""
    import warnings

    from controllers.evaluation import evaluate
    from controllers.lqg_loop import EXTRA_UNITS
    from hydraulics.simulate import UNITS
    from rbs_hsd.commands.simulate import _read_profile
    from rbs_hsd.io import make_sidecar
    from rbs_hsd.operating_point import PAPER_POINT

    args.coupling = coupling_from_args(args)
    if args.operating_point not in (None, "paper") and not args.platform:
        from rbs_base.errors import ParameterError

        raise ParameterError("--operating-point applies with --platform (the one-leg "
                             "commands reproduce the paper at its operating point)")
    if args.platform:
        return _run_simulate_platform(args)
    _check_leg_simulate(args)
    params = _checked_params(args)
    prof = _read_profile(args)
    span = float(prof.t[-1] - prof.t[0])
    extra = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        u_best = None
        if args.controller in ("optimal", "mpc", "mpc-preview"):
            u_best, extra["J_best_fixed"] = _best_fixed_leg(params, prof, span=span)
            extra["u_best_fixed_V"] = u_best
        if args.controller in ("lqg", "preview"):
            df, sim, design = _lqg_leg_run(args, params, prof)
            extra["design"] = design.summary()
        else:
            if args.controller == "optimal":
                sim, extra["optimal"] = _optimal_leg_run(params, prof, span=span, u_best=u_best)
            else:
                sim = _registry_leg_run(args, params, prof, u_best=u_best)
            df = _leg_frame(sim, args.controller)
    ev = evaluate(sim, horizon=span, step_times=sim.extra.get("step_time_s"))
    side = make_sidecar(operating_point=PAPER_POINT, kind="controller_run",
                        units={**UNITS, **EXTRA_UNITS},
                        parameters=params.to_dict(), controller=args.controller,
                        metrics=ev.to_dict(), solver=sim.solver, solver_wall_s=sim.solver_wall_s,
                        input={"file": args.loads or args.profile, "leg": args.leg,
                               "W": prof.W, "u_V": args.u, "seed": args.seed}, **extra)
    write_table(args.output, df, sidecar=side)
    print(f"{args.controller}: J_eval = {ev.J_eval:.5g}, delta_p = {ev.delta_p * 100:.3f} %, "
          f"peak dy = {ev.peak_dy_m * 1e3:.4f} mm, valve jumps {ev.valve_jumps_per_s:.3g}/s "
          f"-> {args.output}")
    return 0


def run_robustness(args: argparse.Namespace) -> int:
    from rbs_base.errors import ParameterError
    from rbs_hsd.io import make_sidecar
    from rbs_hsd.operating_point import PAPER_POINT
    from studies.robustness import CASES, UNITS, robustness_table

    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers {args.workers!r} must be >= 1")
    names = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    df = robustness_table(scenario_names=tuple(args.scenarios), controllers=names,
                          seed=args.seed, workers=args.workers, progress=not args.no_progress)
    side = make_sidecar(operating_point=PAPER_POINT, kind="robustness", units=UNITS,
                        parameters={"scenarios": list(args.scenarios), "controllers": list(names),
                                    "seed": args.seed,
                                    "cases": [c.name for c in CASES]})
    write_table(args.output, df, sidecar=side)
    print(f"{'scenario':11s} {'case':28s} " + " ".join(f"{n:>12s}" for n in names)
          + "   (J_eval / best fixed on the same plant and load)")
    for (sc, case), g in df.groupby(["scenario", "case"], sort=False):
        vals = {r.controller: r.ratio for r in g.itertuples()}
        print(f"{sc:11s} {case:28s} " + " ".join(f"{vals[n]:12.3f}" for n in names))
    print(f"\n{len(df)} rows -> {args.output}")
    return 0


def _platform_context():
    from machine.platform import load_platform
    from robot.model import load_robot

    return load_platform(), load_robot("irb4600")


def _operating_point(args, params, platform):
    """The OperatingPoint of ``--operating-point`` with --platform (None: the paper's
    point; default the machine leveled on the default ground)."""
    from rbs_hsd.commands.platform import leveled_state, resolve_operating_point

    path, _ = resolve_operating_point(args, platform=platform, params=params)
    if path is None:
        return None
    op, _ = leveled_state(path, rod_side="locked", params=params, platform=platform)
    return op


def _run_compare_platform(args: argparse.Namespace) -> int:
    from controllers.platform_control import (
        PLATFORM_COLUMN_UNITS,
        PLATFORM_SCENARIOS,
        platform_compare,
    )
    from controllers.registry import controller_names
    from rbs_base.errors import ParameterError
    from rbs_hsd.io import make_sidecar

    known = controller_names(plant="platform")
    names = known if args.controllers is None else tuple(
        c.strip() for c in args.controllers.split(",") if c.strip())
    bad = [n for n in names if n not in known]
    if bad or not names:
        raise ParameterError(f"--controllers {args.controllers!r} with --platform: each one of "
                             f"{', '.join(known)}")
    scen = tuple(args.scenarios) if args.scenarios else PLATFORM_SCENARIOS
    bad = [n for n in scen if n not in PLATFORM_SCENARIOS]
    if bad:
        raise ParameterError(f"--scenarios {bad[0]!r} with --platform: one of "
                             f"{', '.join(PLATFORM_SCENARIOS)}")
    if args.forces is not None:
        raise ParameterError("--forces applies to the one-leg pulses, not --platform")
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers {args.workers!r} must be >= 1")
    grid = passive_grid(args.grid_step)
    need = names if "passive" in names else ("passive", *names)
    platform, robot = _platform_context()
    from hydraulics.params import HSDParams

    op = _operating_point(args, HSDParams(), platform)
    df = platform_compare(platform=platform, robot=robot, scenario_names=scen, controllers=need,
                          passive_grid=grid, seed=args.seed, workers=args.workers,
                          progress=not args.no_progress, coupling=args.coupling,
                          operating_point=op)
    summary, notes = platform_summary(df), list(df.attrs.get("notes", []))
    if "passive" not in names:
        df = df[df["controller"] != "passive"]
    side = make_sidecar(kind="compare_platform", units=PLATFORM_COLUMN_UNITS,
                        parameters={"controllers": list(names), "scenarios": list(scen),
                                    "passive_grid_V": list(grid), "seed": args.seed},
                        operating_point="paper" if op is None else op.source,
                        summary=summary, notes=notes)
    write_table(args.output, df, sidecar=side)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    print("\nplatform: J_eval / best fixed; gap = (J_best_fixed - J) / (J_best_fixed - J_bound)")
    print(f"{'scenario':9s} {'controller':22s} {'J_eval':>9s} {'/best':>7s} {'gap':>6s} "
          f"{'tool mm':>8s} {'dp worst %':>11s} {'jumps/s':>8s}")
    for r in summary:
        gap = "" if not np.isfinite(r["gap_closed_fixed"]) else f"{r['gap_closed_fixed']:+.2f}"
        print(f"{r['scenario']:9s} {r['controller']:22s} {r['J_eval']:9.4g} "
              f"{r['ratio_to_best_fixed']:7.3f} {gap:>6s} {r['tool_err_peak_m'] * 1e3:8.4f} "
              f"{r['delta_p'] * 100:11.3f} {r['valve_jumps_per_s']:8.3g}")
    print(f"\n{len(df)} rows ({df['scenario'].nunique()} scenarios) -> {args.output}")
    return 0


def platform_summary(df) -> list[dict]:
    """Per scenario: the best fixed command, each controller, the bound; ratios and gaps."""
    out = []
    for sc, g in df.groupby("scenario", sort=False):
        pas = g[g["controller"] == "passive"]
        ib = pas["J_eval"].idxmin()
        J_best = float(pas.loc[ib, "J_eval"])
        bound = g[g["controller"] == "optimal"]
        J_bound = float(bound["J_eval"].iloc[0]) if not bound.empty else float("nan")
        entries = [(f"passive (best {pas.loc[ib, 'u_V']:g} V)", pas.loc[ib])]
        entries += [(r["controller"], r) for _, r in g.iterrows() if r["controller"] != "passive"]
        for name, r in entries:
            J = float(r["J_eval"])
            out.append({"scenario": sc, "controller": name, "J_eval": J,
                        "ratio_to_best_fixed": J / J_best,
                        "gap_closed_fixed": (J_best - J) / (J_best - J_bound)
                        if J_best > J_bound else float("nan"),
                        "tool_err_peak_m": float(r["tool_err_peak_m"]),
                        "delta_p": float(r["delta_p"]),
                        "valve_jumps_per_s": float(r["valve_jumps_per_s"])})
    return out


def _run_simulate_platform(args: argparse.Namespace) -> int:
    import warnings

    from controllers.platform_control import (
        evaluate_platform,
        platform_j_eval,
        platform_run,
        platform_scenarios,
        run_fixed,
    )
    from controllers.registry import controller_names
    from hydraulics.feet import FootParams
    from rbs_base.errors import ParameterError
    from rbs_hsd.files import platform_run_sidecar, write_platform_run

    if args.scenario is None:
        raise ParameterError("--platform needs --scenario cycle|estop|impact")
    if args.loads or args.profile or args.leg is not None:
        raise ParameterError("--platform runs a --scenario, not --profile/--loads/--leg")
    known = controller_names(plant="platform")
    if args.controller not in known:
        raise ParameterError(f"--controller {args.controller!r} with --platform: one of "
                             f"{', '.join(known)}")
    params = _checked_params(args)
    platform, robot = _platform_context()
    feet = FootParams()
    op = _operating_point(args, params, platform)
    (sc,) = platform_scenarios((args.scenario,), platform=platform, robot=robot,
                               operating_point=op)
    span = float(sc.case.t[-1] - sc.case.t[0])
    extra = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        u_best = args.u
        if args.controller != "passive":
            u_best, extra["J_best_fixed"] = best_fixed(lambda u: platform_j_eval(
                run_fixed(sc, u, platform=platform, params=params, feet=feet,
                          coupling=args.coupling), horizon=span))
            extra["u_best_fixed_V"] = u_best
        run, st = platform_run(args.controller, sc, platform=platform, params=params, feet=feet,
                               seed=args.seed, u_best=u_best, coupling=args.coupling)
    ev = evaluate_platform(run, horizon=span, step_times=st)
    side = platform_run_sidecar(run, params=params, platform=platform, robot=robot,
                                scenario=sc.info,
                                input={"source": f"scenario {args.scenario}",
                                       "controller": args.controller, "u_V": args.u,
                                       "seed": args.seed, "coupling": args.coupling,
                                       "operating_point": "paper" if op is None
                                       else op.source})
    side["control"] = {"controller": args.controller, **ev, **extra}
    write_platform_run(run, args.output, sidecar=side)
    print(f"platform {args.scenario}, {args.controller}: J_eval = {ev['J_eval']:.5g}"
          + (f" ({ev['J_eval'] / extra['J_best_fixed']:.3f} x the best fixed "
             f"{extra['u_best_fixed_V']:g} V)" if extra else "")
          + f", tool error peak {ev['tool_err_peak_m'] * 1e3:.4f} mm, worst delta_p "
          f"{ev['delta_p'] * 100:.3f} %, valve jumps {ev['valve_jumps_per_s']:.3g}/s "
          f"-> {args.output}")
    return 0
