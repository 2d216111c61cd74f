"""``rbs-hsd platform``: the rigid platform on its coupled legs (simulate, modes)."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from rbs_hsd.commands.params import (
    add_coupling_argument,
    add_gas_temperature_argument,
    add_params_argument,
    gas_temperature_from_args,
    params_from_args,
)

DESCRIPTION = """\
The robot platform as a rigid body (heave z, roll, pitch of the leg-pivot-plane
centre; small rotations) on servo-hydraulic legs with their shock dampers, loaded
by the platform's own weight and minus the robot's base wrench (fixed-base RNEA). The
platform file's rectangular [legs] section gives the machine's four legs; [[leg]] items
(pivot_m = [x, y], inclination_deg, lean_azimuth_deg) give any number n >= 3, and --u
then takes one command or n (--twist and --static-loads need four legs).

  rbs-hsd platform simulate (--trajectory T.csv | --scenario cycle|estop|estop-legs|impact|fullspeed)
                            [--u V | --u V1 V2 V3 V4] [--twist N | --static-loads N1 N2 N3 N4]
                            [--rod-side locked|tank] [--precharge PA|auto] [--rigid-feet] -o P.csv
  rbs-hsd platform modes [--u V] -o M.csv
  rbs-hsd platform compare [--scenarios ...] -o C.csv   (coupled against isolated legs)
"""

SIMULATE_DESCRIPTION = """\
Simulate the platform on its legs over a robot trajectory (--trajectory T.csv: t [s],
q1..q6 [rad], optional dq, ddq, payload_kg) or a named load case (--scenario cycle:
the default bricklaying cycle; estop: an emergency stop from full speed braked to ABB's
e-stop envelope; impact: the brick pressed into the mortar, --impact-force N,
--impact-duration S; fullspeed: the cycle at speed fraction 1, beyond ABB's endurance
envelope). The run starts at rest, level, at its operating point (--operating-point): by
default the machine leveled on the default ground ('leveled': its legs' loads, strokes and
rod-side pressures at the verified lock, computed once per parameter set and cached), a
file of 'rbs-hsd level' or 'rbs-hsd machine run', or 'paper', the paper's assumed point:
every leg at p_B0 (9.5 MPa) with its static axial force from the least-squares split (zero
twist), or with --twist N (f1 - f2 - f3 + f4, N) or --static-loads N1 N2 N3 N4 (axial,
compression positive, N; must carry the weight to 0.1 %), which imply it. The feet stand on the ground through unilateral contacts with an unsprung mass
each (--contact-stiffness N/m, --unsprung-mass KG; --rigid-feet fixes them): a foot
that lifts off is reported, two at once is a tipping error. Leg circuits: --rod-side
locked (p_B0) or tank; --precharge PA or auto (0.9 of each leg's static p_A).

Output CSV (SI): t [s]; z [m, heave, up positive, from the static pose]; roll, pitch
[rad, roll raises the left side, pitch lowers the front]; y1..y4 [m, leg compression];
pA1..pA4, pB1..pB4 [Pa gauge]; qc1..qc4 [m^3/s]; pacc1..pacc4 [Pa gauge]; u1..u4 [V];
foot1..foot4 [N, axial leg force, compression positive]; tool_dx, tool_dy, tool_dz
[m, platform frame: the tool point's displacement by the platform's motion]; tool_err
[m, its norm]. The sidecar holds every parameter, the mass properties, the static leg
forces, solver_wall_s, the tool error at each brick placement, the lift-offs, the
feet and circuit, the coupling (two-way by default: the robot's composite inertia at
each pose in the moving body; the mass matrix at t = 0 and the range of the robot's
entries), and the robot's inertia term beside its fixed-base wrench (in the body
two-way, left out one-way).
"""

#: Named load cases: :data:`loads.platform_case.SCENARIOS` (written out so that building
#: the parser does not import the robot's loads, 0.8 s; a test keeps the two equal).
SCENARIO_NAMES = ("cycle", "estop", "estop-legs", "impact", "fullspeed")

COMPARE_DESCRIPTION = """\
The coupled platform (rigid body on four legs, feet in contact) against today's isolated
one-leg model (each leg alone on its quasi-static share of the load, m = W/g) on the same
robot load cases. One row per (scenario, leg, model): scenario, leg (1..4), model
(coupled | isolated), peak_foot_N [N, the leg's largest axial force], delta_p [-],
peak_dy_m [m, the leg's largest |deflection|], min_pB [Pa gauge], lift_off_s [s, time the
foot is off the ground (coupled) or the split's leg force is in tension (isolated)],
peak_tool_err_m [m, the platform's, the same on each leg row of a coupled run; empty for
isolated runs], accumulator_margin_Pa [Pa, the leg's least p_A minus its precharge at the
gas temperature: at or below 0 its accumulator takes no oil]. Both models start at the
operating point (--operating-point; default the machine leveled on the default ground, each
isolated leg with its leveled load, stroke and rod-side pressure).
"""

MODES_DESCRIPTION = """\
The lightly damped modes (damping ratio < 0.5) of the platform on its legs (rigid
feet), linearised at rest at the operating point (--operating-point; default the machine
leveled on the default ground; static loads of the robot at rest in the default cycle's
first pose; with two-way coupling, the default, the robot's inertia at that pose in
the body).

Output CSV: mode (heave, roll, pitch: the dominant coordinate, by the largest of |heave|,
|roll| d_t/2, |pitch| d_l/2; other modes hydraulic_<k>), omega_rad_s, frequency_hz,
zeta, heave [m], roll [rad], pitch [rad] (mode shape, the largest of the three scaled
to 1).
"""


def _add_common(p: argparse.ArgumentParser, *, feet: bool = True) -> None:
    p.add_argument("--platform", metavar="P.toml", default=None,
                   help="platform TOML (geometry, masses with box_m or inertia_kg_m2; "
                        "default: the shipped machine/data/platform.toml)")
    add_params_argument(p)
    p.add_argument("--damper", choices=("passive", "none"), default="passive",
                   help="shock dampers on the legs (default) or chamber A closed")
    p.add_argument("--u", type=float, nargs="+", default=[5.0], metavar="V",
                   help="damping-valve command, V, 0..10: one for all legs or one per leg "
                        "(default 5)")
    p.add_argument("--rod-side", choices=("locked", "tank"), default="locked",
                   help="rod side locked with p_B0 (default) or to the tank through the "
                        "directional valve's centre land")
    p.add_argument("--rod-preload", type=float, default=None, metavar="PA",
                   help="rod side held at PA (Pa gauge, up to the supply's relief) by a "
                        "pressure-reducing and relieving valve on each B line while the leg "
                        "is locked (docs/platform.md §10); with --operating-point FILE it replaces "
                        "the leveled p_B")
    p.add_argument("--rod-preload-mode", choices=("regulated", "charged"), default="regulated",
                   help="with --rod-preload: the valve keeps regulating p_B (default) or "
                        "charges chamber B to the preload and the leg is then locked")
    p.add_argument("--precharge", default=None, metavar="PA|auto",
                   help="accumulator precharge, Pa gauge, or 'auto' (0.9 of each leg's static "
                        "p_A); default the parameter file's")
    add_gas_temperature_argument(p)
    add_coupling_argument(p)
    if feet:
        p.add_argument("--rigid-feet", action="store_true",
                       help="feet fixed to the ground (no contact, no lift-off)")
        p.add_argument("--contact-stiffness", type=float, default=None, metavar="N/m",
                       help="foot contact stiffness, N/m (default 1e9, docs/platform.md)")
        p.add_argument("--unsprung-mass", type=float, default=None, metavar="KG",
                       help="rod and foot mass per leg, kg (default 30)")
    p.add_argument("-o", "--output", required=True, metavar="FILE.csv", help="output CSV file")


def add_impact_arguments(p: argparse.ArgumentParser) -> None:
    """--impact-force N, --impact-duration S (the impact load case's press)."""
    p.add_argument("--impact-force", type=float, default=None, metavar="N",
                   help="impact case: peak force of the mortar on the brick, N (default 300)")
    p.add_argument("--impact-duration", type=float, default=None, metavar="S",
                   help="impact case: length of the press, s (default 0.2)")


def impact_from_args(args, scenario: str | None):
    """ImpactParams of --impact-force / --impact-duration (only with the impact case)."""
    from rbs_base.errors import ParameterError
    from robot.cases import ImpactParams

    given = {k: v for k, v in (("force", getattr(args, "impact_force", None)),
                               ("duration", getattr(args, "impact_duration", None)))
             if v is not None}
    if given and scenario != "impact":
        raise ParameterError("--impact-force / --impact-duration apply to --scenario impact only")
    try:
        return ImpactParams(**given)
    except ParameterError as exc:
        flag = "--impact-force" if "force" in str(exc) else "--impact-duration"
        raise ParameterError(f"{flag}: {exc}") from None


def feet_from_args(args):
    """FootParams from --contact-stiffness / --unsprung-mass, or None with --rigid-feet."""
    from hydraulics.feet import FootParams

    if getattr(args, "rigid_feet", True):
        return None
    kw = {}
    if args.contact_stiffness is not None:
        kw["stiffness"] = args.contact_stiffness
    if args.unsprung_mass is not None:
        kw["unsprung_mass"] = args.unsprung_mass
    try:
        return FootParams(**kw)
    except Exception as exc:
        from rbs_base.errors import ParameterError

        flag = "--contact-stiffness" if "stiffness" in str(exc) else "--unsprung-mass"
        raise ParameterError(f"{flag}: {exc}") from None


def rod_preload_from_args(args, params):
    """(params, rod_side) of ``--rod-preload``: p_B0 the preload, and the rod side held at
    it by the valve (``regulated``: rod side ``"preload"``) or charged to it and locked
    (``charged``: ``"locked"``); without it the parameters and ``--rod-side``."""
    from rbs_base.errors import ParameterError

    pre = getattr(args, "rod_preload", None)
    if pre is None:
        return params, args.rod_side
    if args.rod_side != "locked":
        raise ParameterError("--rod-preload holds the locked rod side; --rod-side tank "
                             "does not apply with it")
    relief = params.supply.p_relief
    if not 0 < pre <= relief:
        raise ParameterError(f"--rod-preload {pre:g} Pa: must be in (0, {relief:g}] Pa gauge "
                             "(the supply's relief, supply.p_relief)")
    mode = getattr(args, "rod_preload_mode", "regulated")
    return params.replace(p_B0=pre), "preload" if mode == "regulated" else "locked"


def precharge_from_args(args, params):
    """None (the parameter file's: no flag or ``file``), 'auto' or a pressure (Pa),
    checked against the parameters' limits."""
    from rbs_base.errors import ParameterError

    v = args.precharge
    if v is None or v == "file":
        return None
    if v == "auto":
        return v
    try:
        p0 = float(v)
    except ValueError:
        raise ParameterError(f"--precharge {v!r}: 'file', 'auto' or a pressure in Pa") from None
    try:
        params.replace(**{"accumulator.p0": p0})
    except ParameterError as exc:
        raise ParameterError(f"--precharge {v}: {exc}") from None
    return p0


def _register_simulate(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("simulate", help="platform on its legs over a trajectory -> CSV",
                       description=SIMULATE_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--trajectory", metavar="T.csv", help="joint trajectory CSV (s, rad)")
    src.add_argument("--scenario", choices=SCENARIO_NAMES,
                     help="cycle (the default bricklaying cycle), estop (an emergency stop from "
                          "full speed to ABB's e-stop envelope), impact (the brick pressed "
                          "into the mortar), fullspeed (the cycle at speed fraction 1)")
    st = p.add_mutually_exclusive_group()
    st.add_argument("--twist", type=float, default=None, metavar="N",
                    help="static twist f1 - f2 - f3 + f4, N (default 0)")
    st.add_argument("--static-loads", type=float, nargs=4, default=None,
                    metavar=("N1", "N2", "N3", "N4"),
                    help="static axial leg loads, N, compression positive")
    add_operating_point_argument(st, what="start from")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="end time, s (default the trajectory's end)")
    add_impact_arguments(p)
    _add_common(p)
    p.set_defaults(func=run_simulate)
    return p


def _register_modes(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("modes", help="lightly damped modes of the platform on its legs",
                       description=MODES_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_common(p, feet=False)
    p.add_argument("--pose-time", type=float, default=None, metavar="S",
                   help="two-way coupling only: the robot at rest in the default cycle's "
                        "pose at this time, s from its start (default 0: its first pose)")
    add_operating_point_argument(p, what="the modes at")
    p.set_defaults(func=run_modes)
    return p


def _register_compare(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("compare", help="coupled platform against isolated legs -> CSV",
                       description=COMPARE_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenarios", nargs="+", default=list(SCENARIO_NAMES), metavar="NAME",
                   choices=SCENARIO_NAMES, help="load cases (default all: "
                   + ", ".join(SCENARIO_NAMES) + ")")
    _add_common(p)
    add_operating_point_argument(p, what="start each coupled run and isolated leg from")
    p.set_defaults(func=run_compare)
    return p


SUBCOMMANDS = {"simulate": _register_simulate, "modes": _register_modes,
               "compare": _register_compare}


def register(subparsers) -> argparse.ArgumentParser:
    from rbs_hsd.commands.groups import register_group

    return register_group(subparsers, "platform", help="rigid platform on its coupled legs",
                          description=DESCRIPTION, subcommands=SUBCOMMANDS)


def _commands(args, params, n_legs: int) -> list[float]:
    from rbs_base.errors import ParameterError

    u = list(args.u)
    if len(u) not in (1, n_legs):
        many = "four" if n_legs == 4 else n_legs
        raise ParameterError(f"--u takes one command or {many} (one per leg, V), got {len(u)}")
    if args.damper == "passive":
        for v in u:
            params.check_u(v)
    return u * n_legs if len(u) == 1 else u


def _robot_case(args, platform):
    """(robot, trajectory, PlatformCase, source, scenario info) of --trajectory / --scenario."""
    from loads.platform_case import platform_case, robot_scenario_case

    robot, traj, source = _robot_and_trajectory(args)
    if traj is None:
        sc = robot_scenario_case(args.scenario, robot=robot, platform=platform,
                                 impact=impact_from_args(args, args.scenario))
        return robot, sc.trajectory, sc.case, source, sc.info
    return robot, traj, platform_case(robot=robot, trajectory=traj, platform=platform), source, {}


def _robot_and_trajectory(args):
    from robot.model import load_robot

    robot = load_robot("irb4600")
    if getattr(args, "trajectory", None):
        from rbs_base.errors import InputFileError, LimitError
        from rbs_hsd.files import trajectory_from_csv
        from robot.trajectory import check_limits

        traj = trajectory_from_csv(args.trajectory, n_joints=robot.n_joints,
                                   joint_names=robot.joint_names)
        if traj.n_samples < 2:
            raise InputFileError(f"{args.trajectory}: needs at least 2 samples")
        try:
            check_limits(traj, robot.limits)
        except LimitError as exc:
            raise LimitError(f"{args.trajectory}: {exc}") from None
        return robot, traj, str(args.trajectory)
    return robot, None, f"scenario {args.scenario}"


def _check_static(args, platform) -> None:
    from rbs_base.errors import ParameterError

    if args.twist is not None and not np.isfinite(args.twist):
        raise ParameterError(f"--twist {args.twist!r} N must be finite")
    if args.static_loads is not None and not np.isfinite(args.static_loads).all():
        raise ParameterError(f"--static-loads {args.static_loads} N must be finite")
    if args.t_end is not None and not (np.isfinite(args.t_end) and args.t_end > 0):
        raise ParameterError(f"--t-end {args.t_end!r} s must be > 0")
    platform.mass_properties()  # every mass item needs an inertia: fail before the work


def add_operating_point_argument(p, *, what: str, default: str | None = "leveled") -> None:
    """``--operating-point leveled|paper|FILE`` (``--from-leveling FILE``, its older name);
    ``default`` None where the command also runs one leg (resolved with --platform)."""
    p.add_argument("--operating-point", "--from-leveling", dest="operating_point",
                   default=default, metavar="leveled|paper|L.csv",
                   help=f"{what}: the machine leveled by its own process on the default ground "
                        "(leveled, the default: 'rbs-hsd level' with its defaults, computed "
                        "once per parameter set and cached), the paper's assumed point (paper: "
                        "p_B0 and the static split; what --twist, --static-loads, --rod-side "
                        "tank, --pose-time and a platform without four legs imply), or a "
                        "leveled machine's file ('rbs-hsd level' or 'rbs-hsd machine run'): "
                        "its legs' static loads, strokes and rod-side pressures at the "
                        "verified lock")


def resolve_operating_point(args, *, platform, params):
    """(path or None, why): the file ``--operating-point`` names, the cached default
    leveling for ``leveled``, or None for the paper's point (``why`` then says which flag
    implies it, or None)."""
    value = getattr(args, "operating_point", None) or "leveled"
    if value == "paper":
        return None, None
    if value != "leveled":
        return value, None
    implied = [flag for flag, on in (
        ("--twist", getattr(args, "twist", None) is not None),
        ("--static-loads", getattr(args, "static_loads", None) is not None),
        ("--rod-side tank", getattr(args, "rod_side", "locked") == "tank"),
        ("--pose-time", bool(getattr(args, "pose_time", None))),
        (f"a platform with {platform.n_legs} legs", platform.n_legs != 4)) if on]
    if implied:
        return None, implied[0]
    from rbs_hsd.operating_point import default_operating_point_file

    return default_operating_point_file(params=params, platform=platform), None


def leveled_state(path, *, rod_side: str, params, platform):
    """(OperatingPoint, what was read) of a leveling or machine-run file.

    The row at the verified lock (the sidecar's ``t_verified_s``): the axial leg forces,
    each leg's stroke (``actuator.y_s``) and rod-side pressure (``p_B0``). The file must
    have been leveled with these parameters and this platform (the hashes its sidecar
    records, ``parameters_sha256`` and ``platform_sha256``).
    """
    from pathlib import Path

    from controllers.operating_point import operating_point_from_lock
    from rbs_base.errors import InputFileError, ParameterError
    from rbs_hsd.io import content_hash, read_sidecar

    if not Path(path).is_file():
        raise InputFileError(f"--operating-point {path}: no such file (an 'rbs-hsd level' or "
                             "'rbs-hsd machine run' CSV, or 'leveled' or 'paper')")
    side = read_sidecar(path)
    if not side or side.get("kind") not in ("leveling", "machine"):
        raise InputFileError(f"{path}: not an 'rbs-hsd level' or 'rbs-hsd machine run' file "
                             f"(its sidecar's kind is {(side or {}).get('kind')!r}, not "
                             "'leveling' or 'machine')")
    for key, what, flag, obj in (("parameters_sha256", "parameter set", "--params", params),
                                 ("platform_sha256", "platform", "--platform", platform)):
        if key not in side:
            raise InputFileError(f"{path}: its sidecar has no {key} (an older 'rbs-hsd "
                                 "level' file): level again")
        if side[key] != content_hash(obj.to_dict()):
            raise InputFileError(f"{path}: leveled with another {what} than {flag} gives "
                                 f"({key} {side[key]} against {content_hash(obj.to_dict())})")
    if rod_side == "tank":
        raise ParameterError("--operating-point: the leveled legs' rod sides are closed; "
                             "--rod-side tank does not apply")
    import pandas as pd

    from controllers.leveling import locked_state
    from rbs_hsd.io import check_unique_columns

    check_unique_columns(path)
    try:
        table = pd.read_csv(path)
        state = locked_state(table, t_verified=side.get("t_verified_s"))
    except (KeyError, ValueError, OSError) as exc:
        raise InputFileError(f"{path}: not a readable leveling table ({exc})") from None
    except ParameterError as exc:
        raise InputFileError(f"{path}: {exc}") from None
    Q0 = side.get("Q_static")
    if not (isinstance(Q0, list) and len(Q0) == 3):
        raise InputFileError(f"{path}: its sidecar has no Q_static (the static generalised "
                             "force the machine was leveled under, N, N m, N m)")
    record = {"file": str(path), **state.to_dict(), "Q_static": Q0}
    precharge, T = None, None
    if side.get("kind") == "machine":
        # the machine's own accumulators: each leg's precharge at the run's gas temperature
        precharge = side.get("precharge_Pa")
        c = (side.get("input") or {}).get("gas_temperature_C")
        T = params.accumulator.T_charge if c is None else float(c) + 273.15
        if not (isinstance(precharge, list) and len(precharge) == len(state.pB)):
            raise InputFileError(f"{path}: its sidecar has no precharge_Pa per leg (an "
                                 "'rbs-hsd machine run' file records them)")
        record.update(precharge_Pa=precharge, gas_temperature_K=T)
    op = operating_point_from_lock(static_loads=state.static_loads, strokes=state.strokes,
                                   pB=state.pB, Q_static=Q0, source=record,
                                   precharge=precharge, T_charge=T)
    try:
        op.start_for(platform=platform, Q_static=Q0)
    except ParameterError as exc:
        raise InputFileError(f"{path}: its leg loads do not fit this platform ({exc})") from None
    return op, record


def machine_state_from_args(args, params, platform) -> tuple:
    """(params, rod_side, operating point or None, record) of ``--operating-point`` and
    ``--rod-preload``: the rod-side flags checked first, then the leveled legs' state
    (checked against the parameters and platform before the preload changes p_B0), each
    leveled leg's p_B replaced by the preload when one is given. ``record`` is what the
    sidecar says of the operating point: the leveled lock read, or ``"paper"`` (with
    ``implied_by`` the flag that implies it; :func:`operating_point_note` says so)."""
    new_params, rod_side = rod_preload_from_args(args, params)
    op, record = None, "paper"
    path, implied = resolve_operating_point(args, platform=platform, params=params)
    if path is not None:
        op, record = leveled_state(path, rod_side=args.rod_side, params=params,
                                   platform=platform)
        if args.operating_point in (None, "leveled"):
            record = {**record, "default": "leveled on the default ground "
                      "(rbs_hsd.operating_point)"}
    elif implied is not None:
        record = {"operating_point": "paper", "implied_by": implied}
    if op is not None and args.rod_preload is not None:
        op = op.with_rod_pressure(new_params.p_B0)
    return new_params, rod_side, op, record


def operating_point_note(record) -> None:
    """The one line on stderr when a flag implied the paper's point (after the work)."""
    if isinstance(record, dict) and record.get("implied_by"):
        print(f"note: {record['implied_by']}: the run is at the paper's assumed operating "
              "point (--operating-point paper), not the leveled machine's", file=sys.stderr)


def inactive_line(plant, x0) -> str | None:
    """One line naming the legs whose accumulator takes no oil at the rest state x0 (its
    precharge above the leg's p_A), or None."""
    legs, p0, pw = [], [], []
    for i, (leg, sl) in enumerate(zip(plant.legs, plant.leg_slices, strict=True)):
        if leg.passive and leg.params.accumulator.p0 > float(x0[sl][0]):
            legs.append(i + 1)
            p0.append(leg.params.accumulator.p0 / 1e6)
            pw.append(float(x0[sl][0]) / 1e6)
    if not legs:
        return None

    def span(v):
        return f"{min(v):.4g}" if max(v) - min(v) < 5e-4 else f"{min(v):.4g}-{max(v):.4g}"

    return (f"accumulator precharge above the working pressure on legs "
            f"{', '.join(map(str, legs))} (p0 {span(p0)} MPa against p_A {span(pw)} MPa at "
            "rest): those accumulators take no oil and their dampers are inactive (practice: "
            f"p0 ~ 0.9 x the minimum working pressure, {span([0.9 * v for v in pw])} MPa)")


def run_simulate(args: argparse.Namespace) -> int:
    import warnings

    from hydraulics.model import AccumulatorInactiveWarning
    from hydraulics.platform_sim import platform_metrics, simulate_platform
    from rbs_hsd.commands.legloads import platform_from_args
    from rbs_hsd.files import platform_run_sidecar, write_platform_run

    params = params_from_args(args)
    platform = platform_from_args(args)
    _check_static(args, platform)
    u = _commands(args, params, platform.n_legs)
    feet = feet_from_args(args)
    precharge = precharge_from_args(args, params)
    impact_from_args(args, args.scenario)  # checked before any work
    T = gas_temperature_from_args(args, params)
    robot, traj, case, source, info = _robot_case(args, platform)
    if args.t_end is not None and args.t_end > traj.t[-1] - traj.t[0]:
        from rbs_base.errors import ParameterError

        raise ParameterError(f"--t-end {args.t_end:g} s is beyond the trajectory's "
                             f"{traj.t[-1] - traj.t[0]:g} s")
    params, rod_side, op, leveled = machine_state_from_args(args, params, platform)
    twist, static_loads, leg_changes, note = args.twist, args.static_loads, None, None
    if op is not None:
        static_loads, twist, note = op.start_for(platform=platform, Q_static=case.Q_static)
        leg_changes = list(op.leg_changes)
        if note:
            leveled["note"] = note
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AccumulatorInactiveWarning)
        run = simulate_platform(platform=platform, case=case, params=params,
                                damper=args.damper, u=u, twist=twist,
                                static_loads=static_loads, feet=feet,
                                rod_side=rod_side, precharge=precharge,
                                leg_changes=leg_changes, coupling=args.coupling,
                                gas_temperature=T,
                                t_end=None if args.t_end is None else traj.t[0] + args.t_end)
    operating_point_note(leveled)
    if note:
        print(f"note: {note}", file=sys.stderr)
    line = inactive_line(run.plant, run.x[0])
    for note in run.warnings:
        if "accumulator precharge" not in note:
            print(f"warning: {note}", file=sys.stderr)
    if line:
        print(f"warning: {line}", file=sys.stderr)
    side = platform_run_sidecar(
        run, params=params, platform=platform, robot=robot, scenario=info,
        input={"source": source, "damper": args.damper,
               "u_V": u if args.damper == "passive" else None, "twist_N": twist,
               "static_loads_N": static_loads, "rod_side": rod_side, "rod_preload_Pa": args.rod_preload, "rod_preload_mode": args.rod_preload_mode,
               "precharge": args.precharge, "gas_temperature_C": args.gas_temperature,
               "operating_point": leveled})
    write_platform_run(run, args.output, sidecar=side)
    m = platform_metrics(run)
    placed = (f"at placements max {m['placement_err_max_m'] * 1e3:.4f} mm"
              if np.isfinite(m["placement_err_max_m"]) else "no placements in this case")
    print(f"platform: peak |z| {m['peak_abs_z_m'] * 1e3:.4f} mm, |roll| "
          f"{m['peak_abs_roll_rad'] * 1e3:.4f} mrad, |pitch| {m['peak_abs_pitch_rad'] * 1e3:.4f} "
          f"mrad; tool error peak {m['tool_err_peak_m'] * 1e3:.4f} mm, {placed}; worst delta_p "
          f"{m['delta_p_worst'] * 100:.3f} % (leg {m['delta_p_worst_leg']}); {_inertia(run)}"
          f" (solver {run.solver_wall_s:.2f} s) -> {args.output}")
    for lo in run.lift_offs:
        print(f"lift-off: leg {lo['leg']} off the ground {lo['t_start_s']:.4g}..{lo['t_end_s']:.4g} s "
              f"(least leg force {lo['min_leg_force_N']:.4g} N)")
    if info.get("beyond_endurance"):
        print("note: this load case is beyond ABB's endurance envelope (the robot's "
              "foundation fatigue limit)", file=sys.stderr)
    return 0


#: Units of the modes table.
MODE_UNITS = {"mode": "-", "omega_rad_s": "rad/s", "frequency_hz": "Hz", "zeta": "-",
              "heave": "m", "roll": "rad", "pitch": "rad"}


def _inertia(run) -> str:
    """The robot's inertia term of a run, in words (two-way: in the body; one-way: left out)."""
    c = run.coupling
    if "force_ratio" not in c:
        return f"{c['mode']} coupling"
    what = "in the body, two-way" if c["inertia_term"] == "included" else "left out, one-way"
    return (f"robot inertia term ({what}) {c['force_ratio'] * 100:.1f} % of the robot's "
            f"dynamic force, {c['moment_ratio'] * 100:.1f} % of its moment")


def run_modes(args: argparse.Namespace) -> int:
    import math

    import pandas as pd

    from hydraulics.model import ModelOptions
    from hydraulics.platform import build_platform_plant, platform_modes, static_leg_forces
    from hydraulics.platform_sim import each_leg_params
    from loads.legloads import platform_loads, rest_trajectory
    from machine.case import generalized_force
    from rbs_base.errors import ParameterError
    from rbs_hsd.commands.legloads import platform_from_args
    from rbs_hsd.io import make_sidecar, write_csv
    from robot.bricklaying import bricklaying_cycle
    from robot.model import load_robot
    from robot.wrench import base_wrench

    params = params_from_args(args)
    platform = platform_from_args(args)
    platform.mass_properties()
    u = _commands(args, params, platform.n_legs)
    if args.pose_time is not None and args.coupling != "two-way":
        raise ParameterError("--pose-time needs --coupling two-way (the one-way body has no "
                             "robot in it)")
    if args.pose_time is not None and not (math.isfinite(args.pose_time)
                                           and args.pose_time >= 0):
        raise ParameterError(f"--pose-time {args.pose_time!r} s must be finite and >= 0")
    if args.operating_point not in ("leveled", "paper") and args.pose_time:
        raise ParameterError("--operating-point: the machine was leveled with the robot in "
                             "the cycle's first pose; --pose-time does not apply")
    T = gas_temperature_from_args(args, params)
    precharge = precharge_from_args(args, params)
    robot = load_robot("irb4600")
    cycle = bricklaying_cycle(robot, n_bricks=None if args.pose_time else 1)
    pose = 0
    if args.pose_time is not None:
        span = float(cycle.t[-1] - cycle.t[0])
        if args.pose_time > span:
            raise ParameterError(f"--pose-time {args.pose_time:g} s is beyond the cycle's "
                                 f"{span:g} s")
        pose = int(np.argmin(np.abs(cycle.t - cycle.t[0] - args.pose_time)))
    params, rod_side, op, leveled = machine_state_from_args(args, params, platform)
    static_loads = None if op is None else list(op.static_loads)
    leg_changes = None if op is None else list(op.leg_changes)
    at_rest = rest_trajectory(cycle, sample=pose)
    w0 = base_wrench(robot, at_rest).wrench[0]
    Q0 = generalized_force(platform_loads(wrench=w0, platform=platform))
    static = static_leg_forces(platform=platform, Q0=Q0, static_loads=static_loads)
    legs = each_leg_params(params, static_forces=static.forces, rod_side=rod_side,
                           precharge=precharge, gas_temperature=T, leg_changes=leg_changes)
    plant = build_platform_plant(platform=platform, params=legs, coupling=args.coupling,
                                 options=ModelOptions(damper=args.damper, rod_side=rod_side))
    M_r = None
    if args.coupling == "two-way":
        from loads.platform_case import robot_generalized_mass

        M_r = robot_generalized_mass(robot, at_rest, platform=platform)[0]
    x0 = plant.rest_state(W=static.forces, u=u)
    notes = []
    if args.damper == "passive":   # modes at a point where an accumulator takes no oil
        for i, sl in enumerate(plant.leg_slices):
            msg = plant.legs[i].params.precharge_warning(p_work=float(x0[sl][0]))
            if msg:
                notes.append(f"leg {i + 1}: {msg}")
        line = inactive_line(plant, x0)
        if line:
            print(f"warning: {line}", file=sys.stderr)
    modes = platform_modes(plant, x0, u=u, Q0=Q0, robot_mass=M_r,
                           lever=(platform.transverse_spacing / 2, platform.longitudinal_spacing / 2))
    df = pd.DataFrame([{"mode": m.name, "omega_rad_s": m.omega, "frequency_hz": m.frequency_hz,
                        "zeta": m.zeta, "heave": m.shape[0], "roll": m.shape[1],
                        "pitch": m.shape[2]} for m in modes], columns=list(MODE_UNITS))
    side = make_sidecar(kind="platform_modes", units=MODE_UNITS, parameters=params.to_dict(),
                        platform=platform.to_dict(), mass_properties=platform.mass_properties().to_dict(),
                        input={"damper": args.damper, "u_V": u, "rod_side": rod_side, "rod_preload_Pa": args.rod_preload, "rod_preload_mode": args.rod_preload_mode,
                               "precharge": args.precharge, "coupling": args.coupling,
                               "gas_temperature_C": args.gas_temperature,
                               "pose_time_s": float(cycle.t[pose] - cycle.t[0]),
                               "operating_point": leveled},
                        robot_mass_matrix=None if M_r is None else M_r.tolist(),
                        mass_matrix=(platform.mass_properties().generalized
                                     + (0 if M_r is None else M_r)).tolist(),
                        warnings=notes, **static.to_dict())
    write_csv(args.output, df, sidecar=side)
    operating_point_note(leveled)
    for m in modes:
        print(f"{m.name:12s} {m.frequency_hz:8.3f} Hz  zeta {m.zeta:.4f}  shape "
              f"(heave {m.shape[0]:+.3f} m, roll {m.shape[1]:+.3f} rad, pitch {m.shape[2]:+.3f} rad)")
    print(f"-> {args.output}")
    return 0


def run_compare(args: argparse.Namespace) -> int:
    import warnings

    import pandas as pd

    from hydraulics.model import AccumulatorInactiveWarning
    from loads.platform_case import robot_scenario_case
    from rbs_hsd.commands.control import write_table
    from rbs_hsd.commands.legloads import platform_from_args
    from rbs_hsd.io import make_sidecar
    from robot.model import load_robot
    from studies.platform import COMPARE_UNITS, coupled_vs_isolated

    params = params_from_args(args)
    platform = platform_from_args(args)
    platform.mass_properties()
    u = _commands(args, params, platform.n_legs)
    feet = feet_from_args(args)
    precharge = precharge_from_args(args, params)
    T = gas_temperature_from_args(args, params)
    params, rod_side, op, leveled = machine_state_from_args(args, params, platform)
    robot = load_robot("irb4600")
    frames, infos = [], {}
    for name in dict.fromkeys(args.scenarios):
        sc = robot_scenario_case(name, robot=robot, platform=platform)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AccumulatorInactiveWarning)
            frames.append(coupled_vs_isolated(
                name=name, platform=platform, case=sc.case, params=params, u=u,
                damper=args.damper, feet=feet, rod_side=rod_side, precharge=precharge,
                coupling=args.coupling, operating_point=op, gas_temperature=T))
        infos[name] = sc.info
    df = pd.concat(frames, ignore_index=True)
    side = make_sidecar(kind="platform_compare", units=COMPARE_UNITS, parameters=params.to_dict(),
                        platform=platform.to_dict(), scenarios=infos,
                        input={"u_V": u, "damper": args.damper, "rod_side": rod_side, "rod_preload_Pa": args.rod_preload, "rod_preload_mode": args.rod_preload_mode,
                               "precharge": args.precharge, "coupling": args.coupling,
                               "gas_temperature_C": args.gas_temperature,
                               "operating_point": leveled,
                               "feet": None if feet is None else feet.to_dict()})
    write_table(args.output, df, sidecar=side)
    operating_point_note(leveled)
    with pd.option_context("display.width", 160, "display.float_format", lambda v: f"{v:.4g}"):
        print(df.to_string(index=False, na_rep="-"))
    print(f"-> {args.output}")
    return 0
