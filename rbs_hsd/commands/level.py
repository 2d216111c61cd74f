"""``rbs-hsd level``: lift the machine off its tracks on uneven ground and level it."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

from rbs_hsd.commands.params import seed_value

DESCRIPTION = """\
Lift the machine off its tracks and level it on its four legs (docs/leveling.md): feet
down to ground contact, lift to the target height, level to the tilt tolerance, equalise
the legs' loads (the twist f1 - f2 - f3 + f4 to zero, 5 % of the weight), lock, open the
damping valves. The controller levels in platform coordinates (height, roll, pitch) with
a load-equalising loop on the twist from the legs' pressures, using a two-axis
inclinometer, the legs' position transducers and one pressure transducer per leg. The
robot rests in the bricklaying cycle's first pose; with --then-cycle the cycle runs after
the lock, the tilt is checked between bricks and the machine re-leveled when it is out of
tolerance (relevel_events).

Ground: --ground H1 H2 H3 H4 (m, the ground under each foot above the track plane,
positive = higher; legs 1 left front, 2 right front, 3 left rear, 4 right rear),
--track-slope ROLL_DEG PITCH_DEG (the track plane's slope, deg).

Output CSV (SI): t [s]; height [m, the pivot-plane centre above the track plane]; roll,
pitch [rad, true, not the sensor's]; ys1..ys4 [m, stroke from fully retracted];
pA1..pA4, pB1..pB4 [Pa gauge]; foot1..foot4 [N, axial leg force, compression positive];
track [N, the tracks' total contact force]; udir1..udir4 [V]; phase. The sidecar:
leveling_time_s (first foot contact to locked), final_tilt_arcmin, final_height_m,
final_leg_forces_N, twist_N, min_foot_force_N and max_tilt_deg (from track lift-off on),
relevel_events (with --then-cycle), the damping valves' opening jump, every parameter.
"""


def add_ground_arguments(p: argparse.ArgumentParser) -> None:
    """--ground, --track-slope, --height, --tol-arcmin, --platform, --params: the site and
    the leveling's targets (read by :func:`leveling_inputs`)."""
    from rbs_hsd.commands.params import add_params_argument

    p.add_argument("--ground", type=float, nargs=4, default=[0.0, 0.0, 0.0, 0.0],
                   metavar=("H1", "H2", "H3", "H4"),
                   help="ground under each foot above the track plane, m (default 0 0 0 0)")
    p.add_argument("--track-slope", type=float, nargs=2, default=[0.0, 0.0],
                   metavar=("ROLL_DEG", "PITCH_DEG"), help="slope of the track plane, deg")
    p.add_argument("--height", type=float, default=None, metavar="M",
                   help="target height of the pivot-plane centre above the track plane, m "
                        "(default the tracks' depth + 0.10 m = 0.85 m)")
    p.add_argument("--tol-arcmin", type=float, default=1.0, metavar="A",
                   help="tilt tolerance, arcmin, 0.3 (the inclinometer's resolution) .. 60 (default 1)")
    p.add_argument("--platform", metavar="P.toml", default=None,
                   help="platform TOML (default: the shipped machine/data/platform.toml)")
    add_params_argument(p)


def register(subparsers) -> argparse.ArgumentParser:
    from rbs_hsd.commands.params import add_coupling_argument

    p = subparsers.add_parser("level", help="lift the machine off its tracks and level it",
                              description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    add_ground_arguments(p)
    p.add_argument("--then-cycle", action="store_true",
                   help="run the bricklaying cycle after the lock, re-leveling between bricks")
    p.add_argument("--seed", type=seed_value, default=0, help="sensor noise seed (default 0)")
    add_coupling_argument(p)
    p.add_argument("-o", "--output", required=True, metavar="L.csv", help="output CSV file")
    p.set_defaults(func=run)
    return p


@dataclass(frozen=True)
class LevelingInputs:
    """What a leveling needs from the command line, checked (:func:`leveling_inputs`)."""

    params: object
    platform: object
    settings: object
    ground: object
    tracks: object
    inclinometer: object

    def check(self, Q0) -> None:
        """Refuse a leveling that cannot work, naming the flag (Q0 None: before the
        robot's static load is known)."""
        from controllers.leveling import check_leveling
        from rbs_base.errors import LimitError

        try:
            check_leveling(platform=self.platform, params=self.params, ground=self.ground,
                           settings=self.settings, tracks=self.tracks, Q0=Q0,
                           inclinometer=self.inclinometer)
        except LimitError as exc:
            msg = str(exc)
            flag = ("--tol-arcmin" if msg.startswith("tilt tolerance") else
                    "--ground" if msg.startswith("ground offset") else
                    "--height" if msg.startswith("target height") else
                    "--params (supply.p_relief) or --platform (its masses)"
                    if msg.startswith("the supply") else None)
            raise LimitError(f"{flag}: {msg}" if flag else msg) from None


def leveling_inputs(args: argparse.Namespace, **settings) -> LevelingInputs:
    """The parameters, platform, settings (``settings``: more LevelingSettings fields),
    ground, tracks and inclinometer of :func:`add_ground_arguments`' flags, checked before
    the robot is loaded."""
    from controllers.leveling import Inclinometer, LevelingSettings
    from hydraulics.ground import TrackParams
    from hydraulics.leveling_plant import Ground
    from rbs_base.errors import LimitError, ParameterError
    from rbs_hsd.commands.legloads import platform_from_args
    from rbs_hsd.commands.params import params_from_args

    for flag, values in (("--ground", args.ground), ("--track-slope", args.track_slope)):
        if not all(math.isfinite(v) for v in values):
            raise ParameterError(f"{flag} {values}: must be finite numbers")
    params = params_from_args(args)
    platform = platform_from_args(args)
    try:
        ground = Ground(offsets=tuple(args.ground), roll=math.radians(args.track_slope[0]),
                        pitch=math.radians(args.track_slope[1]))
    except LimitError as exc:
        raise LimitError(f"--track-slope: {exc}") from None
    inputs = LevelingInputs(
        params=params, platform=platform, ground=ground, tracks=TrackParams(),
        settings=LevelingSettings(height=args.height, tol_arcmin=args.tol_arcmin, **settings),
        inclinometer=Inclinometer())
    inputs.check(None)              # the ground, the height, the tolerance: before the robot
    return inputs


def run(args: argparse.Namespace) -> int:
    from controllers.leveling import level_machine
    from loads.platform_case import robot_scenario_case
    from rbs_hsd.files import leveling_sidecar
    from rbs_hsd.io import write_csv
    from robot.model import load_robot

    li = leveling_inputs(args)
    params, platform = li.params, li.platform
    robot = load_robot("irb4600")
    sc = robot_scenario_case("cycle", robot=robot, platform=platform)
    Q0 = sc.case.Q_static
    li.check(Q0)
    run_ = level_machine(platform=platform, params=params, ground=li.ground,
                         settings=li.settings, tracks=li.tracks, Q0=Q0,
                         inclinometer=li.inclinometer,
                         cycle=sc.case if args.then_cycle else None, seed=args.seed,
                         robot_mass=sc.case.M_robot[0] if args.coupling == "two-way" else None)
    s = run_.summary
    side = leveling_sidecar(run_, params=params, platform=platform, robot=robot, Q_static=Q0,
                            coupling=args.coupling)
    write_csv(args.output, run_.table, sidecar=side)
    lt = "not locked" if s["leveling_time_s"] is None else f"{s['leveling_time_s']:.2f} s"
    mt = "-" if s["max_tilt_deg"] is None else f"{s['max_tilt_deg']:.3f} deg"
    mf = "-" if s["min_foot_force_N"] is None else f"{s['min_foot_force_N'] / 1e3:.2f} kN"
    rl = "" if s["relevel_events"] is None else f", re-level events {s['relevel_events']}"
    print(f"leveled in {lt}: tilt {s['final_tilt_arcmin']:.3f} arcmin, height "
          f"{s['final_height_m']:.4f} m (target {s['target_height_m']:.4f}), twist "
          f"{s['twist_N'] / 1e3:+.3f} kN, least foot force {mf}, largest tilt off the tracks "
          f"{mt}{rl} -> {args.output}")
    return 0
