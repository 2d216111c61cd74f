"""``rbs-hsd machine run``: the whole work cycle of the machine in one run."""

from __future__ import annotations

import argparse
import sys

from rbs_hsd.commands.params import seed_value

DESCRIPTION = """\
The machine as one system, in one run on one plant (docs/leveling.md §7): feet down, lift
off the tracks, level, equalise, lock (the valves centred, the pump unloaded), open the
damping valves over 0.5 s, verify the lock, then the robot's work: the bricklaying cycle
(the tilt checked at each brick and the machine re-leveled when out of tolerance), an
emergency stop or the press impact. Pressures, strokes and gas states run on from the
leveling into the work: nothing is re-initialised. The robot rides the platform
throughout (--coupling two-way), resting in the work's first pose while the machine is
leveled.

The damper's options (docs/circuit.md §8): --precharge file (the parameter file's, set at
20 degC), PA, or auto (the machine is leveled once with the file's precharge and each
leg's precharge set to 0.9 of its p_A at that lock, at the gas temperature; then the run);
--rod-preload PA (a pressure-reducing and relieving valve on each B line, switched in
with the damping valves, from the lift's start with --damper-open lift, else at the lock:
--rod-preload-mode regulated keeps it in, charged switches it out 2 s after the lock);
--rod-lock (a pilot-operated check valve on each B port too, closed while the machine
stands locked: without it the B lands' leakage lets an active accumulator push its leg
out). --damper-open: the damping valves open at the lift's start (the pump charges the
accumulators as the legs rise) or after the lock (default: lift with a working damper,
lock otherwise). --u sets the damping valves' command in the work; --controller NAME
hands them to a platform controller of the registry in the work instead (its model: the
platform at this run's own lock; docs/leveling.md §7). A damper that works
on the leveled machine, measured (docs/leveling.md §7): --rod-preload 12e6
--rod-preload-mode charged --rod-lock (the demo's), or --precharge auto --rod-lock.

Output CSV (SI): t [s]; phase; height [m]; roll, pitch [rad]; ys1..ys4 [m, stroke];
pA1..pA4, pB1..pB4, pacc1..pacc4 [Pa gauge]; u1..u4 [V, damping valves]; udir1..udir4 [V,
directional]; foot1..foot4 [N, axial leg force]; track [N]; tool_dx, tool_dy, tool_dz,
tool_err [m, the tool's displacement by the platform's motion from its pose at the work's
start; empty before it]. The sidecar: leveling_time_s, final_tilt_arcmin, relevel_events,
placements (brick, time, tool error), worst_delta_p_pct and accumulator_margin_Pa per leg
over the work, the operating point the work starts from (each leg's p_A, p_B, stroke,
accumulator pressure and gas volume, foot force; the pose, the twist, the ground, the
robot's pose), every parameter with the hashes a platform run from this file checks.
"""

SCENARIOS = ("cycle", "estop", "estop-legs", "impact")


def register(subparsers) -> argparse.ArgumentParser:
    from rbs_hsd.commands.groups import register_group

    return register_group(subparsers, "machine", help="the whole machine in one run",
                          description="The machine as one system (docs/leveling.md §7).",
                          subcommands={"run": _register_run})


def _register_run(sub) -> argparse.ArgumentParser:
    from controllers.registry import causal_platform_controllers
    from rbs_hsd.commands.level import add_ground_arguments
    from rbs_hsd.commands.params import add_coupling_argument, add_gas_temperature_argument

    p = sub.add_parser("run", help="level the machine and run the robot's work on it -> CSV",
                       description=DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    add_ground_arguments(p)
    p.add_argument("--scenario", choices=SCENARIOS, default="cycle",
                   help="the robot's work after the lock (default cycle)")
    p.add_argument("--n-bricks", type=int, default=None, metavar="K",
                   help="with the cycle: its first K bricks (default the whole wall, 12)")
    p.add_argument("--precharge", default="file", metavar="file|PA|auto",
                   help="accumulator precharge: the parameter file's (default), Pa gauge "
                        "(set at 20 degC), or auto (0.9 of each leg's leveled p_A)")
    p.add_argument("--rod-preload", type=float, default=None, metavar="PA",
                   help="B-line preload valves set at PA (Pa gauge, up to the supply's relief)")
    p.add_argument("--rod-preload-mode", choices=("regulated", "charged"), default="regulated",
                   help="with --rod-preload: the valves stay in while locked (default), or "
                        "charge chamber B for 2 s and switch out")
    p.add_argument("--rod-lock", action="store_true",
                   help="a pilot-operated check valve on each B port, closed while locked")
    p.add_argument("--damper-open", choices=("auto", "lift", "lock"), default="auto",
                   help="open the damping valves at the lift's start, the pump charging the "
                        "accumulators as the legs rise, or 0.2 s after the lock (as 'rbs-hsd "
                        "level'); auto (default): lift with --precharge auto or --rod-preload "
                        "(a working damper would take oil from the locked legs), else lock")
    p.add_argument("--u", type=float, default=5.0, metavar="V",
                   help="damping valve command in the work, V (default 5); with --controller "
                        "the command the valves open to at the lock and it starts from")
    p.add_argument("--controller", choices=causal_platform_controllers(), default=None,
                   metavar="NAME",
                   help="a platform controller driving the damping valves in the work, at "
                        "its 1 ms (the leveling at its 10 ms; the re-levels its own): "
                        f"{', '.join(causal_platform_controllers())} (default: the fixed "
                        "--u)")
    add_gas_temperature_argument(p)
    p.add_argument("--seed", type=seed_value, default=0, help="sensor noise seed (default 0)")
    add_coupling_argument(p)
    p.add_argument("-o", "--output", required=True, metavar="M.csv", help="output CSV file")
    p.set_defaults(func=run)
    return p


def _precharge(args, params):
    """'file', 'auto' or a pressure, Pa (:func:`rbs_hsd.commands.platform.precharge_from_args`,
    the parameter file's as 'file')."""
    from rbs_hsd.commands.platform import precharge_from_args

    v = precharge_from_args(args, params)
    return "file" if v is None else v


def run(args: argparse.Namespace) -> int:
    from controllers.machine import MACHINE_UNITS, run_machine
    from loads.platform_case import robot_scenario_case
    from rbs_base.errors import ParameterError
    from rbs_hsd.commands.level import leveling_inputs
    from rbs_hsd.commands.params import gas_temperature_from_args
    from rbs_hsd.io import content_hash, make_sidecar, write_csv
    from robot.model import load_robot

    opening = args.damper_open
    if opening == "auto":
        opening = "lift" if args.precharge == "auto" or args.rod_preload is not None else "lock"
    li = leveling_inputs(args, damper_u=args.u, damper_open=opening)
    params, platform = li.params, li.platform
    params.check_u(args.u)
    precharge = _precharge(args, params)
    T = gas_temperature_from_args(args, params)
    relief = params.supply.p_relief
    if args.rod_preload is not None and not 0 < args.rod_preload <= relief:
        raise ParameterError(f"--rod-preload {args.rod_preload:g} Pa: must be in "
                             f"(0, {relief:g}] Pa gauge (the supply's relief, supply.p_relief)")
    if args.n_bricks is not None and args.scenario != "cycle":
        raise ParameterError("--n-bricks applies to --scenario cycle")
    robot = load_robot("irb4600")
    try:
        sc = robot_scenario_case(args.scenario, robot=robot, platform=platform,
                                 n_bricks=args.n_bricks)
    except ParameterError as exc:
        raise ParameterError(f"--n-bricks {args.n_bricks}: {exc}") from None
    li.check(sc.case.Q_static)
    m = run_machine(platform=platform, params=params, scenario=sc, ground=li.ground,
                    settings=li.settings, precharge=precharge, rod_preload=args.rod_preload,
                    rod_preload_mode=args.rod_preload_mode, rod_lock=args.rod_lock,
                    gas_temperature=T, two_way=args.coupling == "two-way", seed=args.seed,
                    controller=args.controller)
    s = m.summary
    inactive = [i + 1 for i, v in enumerate(s["accumulator_margin_Pa"]) if v <= 0]
    warnings = []
    if inactive:
        warnings.append(f"accumulators of legs {', '.join(map(str, inactive))} inactive in the "
                        f"work (margin {min(s['accumulator_margin_Pa']) / 1e6:.2f} MPa at "
                        "worst: p_A falls to or below the precharge; the damper takes no oil)")
    side = make_sidecar(kind="machine", units=MACHINE_UNITS, parameters=params.to_dict(),
                        platform=platform.to_dict(), robot=robot.describe(),
                        parameters_sha256=content_hash(params.to_dict()),
                        platform_sha256=content_hash(platform.to_dict()),
                        settings=m.settings, scenario=sc.info, coupling=args.coupling,
                        input={"precharge": args.precharge, "rod_preload_Pa": args.rod_preload,
                               "rod_preload_mode": args.rod_preload_mode,
                               "rod_lock": args.rod_lock, "u_V": args.u,
                               "damper_open": opening, "controller": args.controller,
                               "gas_temperature_C": args.gas_temperature},
                        pre_leveling=m.pre_leveling, warnings=warnings,
                        Q_static=list(map(float, sc.case.Q_static)),
                        **{k: v for k, v in s.items() if k != "scenario"})
    write_csv(args.output, m.table, sidecar=side,
              allow_empty=("tool_dx", "tool_dy", "tool_dz", "tool_err"))
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    lt = "-" if s["leveling_time_s"] is None else f"{s['leveling_time_s']:.2f} s"
    pe = s["worst_placement_err_m"]
    place = "" if pe is None else f", worst placement error {pe * 1e3:.3f} mm"
    margins = " ".join(f"{v / 1e6:+.2f}" for v in s["accumulator_margin_Pa"])
    damper = (f"{args.controller} ({s['controller_failures']} failed solves)"
              if args.controller else f"{args.u:g} V")
    print(f"machine: leveled in {lt} (tilt {s['final_tilt_arcmin']:.2f} arcmin, re-locks "
          f"{s['relocks']}); {s['scenario']}, damping valves {damper}: worst delta_p {max(s['worst_delta_p_pct']):.2f} %, "
          f"peak tool error {s['peak_tool_err_m'] * 1e3:.3f} mm{place}, largest tilt "
          f"{s['max_tilt_work_arcmin']:.2f} arcmin, re-level events {s['relevel_events']}; "
          f"accumulator margins {margins} MPa -> {args.output}")
    return 0
