"""``rbs-hsd profile KIND``: load profiles from a robot motion or synthetic shocks."""

from __future__ import annotations

import argparse
from pathlib import Path

from rbs_base.errors import ParameterError
from rbs_hsd.commands.legloads import (
    add_robot_arguments,
    platform_from_args,
    robot_from_args,
    with_payload,
)
from rbs_hsd.commands.params import seed_value
from rbs_hsd.files import legloads_sidecar

KINDS = ("bricklaying", "fourier", "estop", "impact", "step", "pulse", "risefall", "irregular")
ROBOT_KINDS = ("bricklaying", "fourier", "estop", "impact")
#: Robot kinds that are the platform's named load cases (loads.platform_case).
CASE_KINDS = ("estop", "impact")

DESCRIPTION = """\
Load profiles for the hydraulic model.

Robot kinds (bricklaying, fourier): generate a joint trajectory, compute the leg loads
(as `rbs-hsd legloads`) and write them as X.csv (columns t [s], W1..W4, F1..F4,
leg1..leg4 [N], along each cylinder axis, compression positive) and the trajectory
beside it as X.trajectory.csv (t [s], q* [rad], dq* [rad/s], ddq* [rad/s^2] and, for
bricklaying, payload_kg [kg]).
  bricklaying: the default wall-plan cycle (robot.bricklaying); --profile, --n-bricks,
               --speed-fraction, --rate.
  fourier:     Eq. (46) excitation scaled to --fraction of the joint limits; --harmonics,
               --period [s], --t-end [s] (default one period), --rate, --seed.
  estop:       an emergency stop from full speed during a bricklaying move, every joint
               braked at a constant deceleration chosen so that the foundation loads reach
               ABB's emergency-stop envelope (robot.cases.emergency_stop).
  impact:      the robot at rest in the first place pose pressing the brick into the
               mortar: 300 N up on the tool for 0.2 s (robot.cases.press_impact); the
               base wrench includes the tool force.

Synthetic kinds (one actuator): columns t [s], W [N] (static load), F [N] (shock force);
F_L = W + F (Eq. 47). Sampled at --rate [Hz] up to --t-end [s]; a shock is on for
start <= t < start + duration.
  step:      F = amplitude from --start on.
  pulse:     rectangular pulse, --amplitude, --start, --duration.
  risefall:  rise to +amplitude for --duration, then fall to --fall-amplitude (default
             -amplitude) for --duration (our reading of Fig. 16).
  irregular: --count rectangular pulses with amplitudes uniform in [-A, +A] (A =
             --amplitude), durations uniform in --duration-range, start times uniform;
             seeded (--seed) and reproducible.
Defaults: W = 7500 N, amplitude = 1000 N (paper Figs. 11-13), rate = 1000 Hz.
Options that do not apply to KIND are an error. Every file gets a JSON sidecar.
"""

# option dest -> kinds it applies to (None: all)
_APPLIES = {
    "amplitude": ("step", "pulse", "risefall", "irregular"),
    "start": ("step", "pulse", "risefall"),
    "duration": ("pulse", "risefall"),
    "fall_amplitude": ("risefall",),
    "W": ("step", "pulse", "risefall", "irregular"),
    "count": ("irregular",),
    "duration_range": ("irregular",),
    "seed": ("irregular", "fourier"),
    "t_end": ("step", "pulse", "risefall", "irregular", "fourier"),
    "fraction": ("fourier",),
    "harmonics": ("fourier",),
    "period": ("fourier",),
    "profile": ("bricklaying",),
    "n_bricks": ("bricklaying",),
    "speed_fraction": ("bricklaying",),
    "urdf": ("bricklaying", "fourier"),
    "robot": ("bricklaying", "fourier"),
    "platform": ROBOT_KINDS,
    "payload_kg": ("fourier",),
    "method": ("bricklaying", "fourier"),
    "impact_force": ("impact",),
    "impact_duration": ("impact",),
}


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "profile", help="generate load profiles (robot or synthetic shocks)",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("kind", choices=KINDS, metavar="KIND", help=" | ".join(KINDS))
    s = p.add_argument_group("synthetic shocks")
    s.add_argument("--amplitude", type=float, metavar="N",
                   help="shock force, N (default 1000); irregular: amplitudes in [-A, +A]")
    s.add_argument("--start", type=float, metavar="S", help="time of the shock, s (default 0.1)")
    s.add_argument("--duration", type=float, metavar="S",
                   help="pulse length, s (default 0.2; risefall: each level)")
    s.add_argument("--fall-amplitude", type=float, metavar="N",
                   help="risefall: level after the fall, N (default -amplitude)")
    s.add_argument("--W", type=float, metavar="N", help="static load W, N (default 7500)")
    s.add_argument("--count", type=int, metavar="K", help="irregular: number of shocks (default 10)")
    s.add_argument("--duration-range", type=float, nargs=2, metavar=("LO", "HI"),
                   help="irregular: shock durations, s (default 0.01 0.2)")
    s.add_argument("--seed", type=seed_value,
                   help="random seed (irregular default 20240611; fourier default 0)")
    s.add_argument("--t-end", type=float, metavar="S",
                   help="profile length, s (default 2; irregular 5; fourier one period)")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ",
                   help="sample rate, Hz (default 1000)")
    f = p.add_argument_group("fourier (paper Eq. 46)")
    f.add_argument("--fraction", type=float, metavar="F",
                   help="share of the binding joint limit (range, speed, acceleration), in (0, 1] "
                        "(default 0.5)")
    f.add_argument("--harmonics", type=int, metavar="K", help="number of harmonics (default 3)")
    f.add_argument("--period", type=float, metavar="S", help="fundamental period, s (default 10)")
    b = p.add_argument_group("bricklaying")
    b.add_argument("--profile", choices=("quintic", "trapezoidal"),
                   help="joint velocity profile (default quintic)")
    b.add_argument("--n-bricks", type=int, metavar="K", help="lay only the first K bricks")
    b.add_argument("--speed-fraction", type=float, metavar="F",
                   help="time scaling in (0, 1]: speeds x F, accelerations x F^2 "
                        "(default: robot.bricklaying's, inside ABB's endurance envelope)")
    im = p.add_argument_group("impact")
    im.add_argument("--impact-force", type=float, metavar="N",
                    help="peak force of the mortar on the brick, N (default 300)")
    im.add_argument("--impact-duration", type=float, metavar="S",
                    help="length of the press, s (default 0.2)")
    r = p.add_argument_group("robot and platform (bricklaying, fourier)")
    add_robot_arguments(r)
    r.add_argument("--method", choices=("fixed", "freeflyer"),
                   help="base-wrench method (default fixed, the faster; they agree to 1e-9)")
    p.add_argument("-o", "--output", required=True, metavar="X.csv", help="output CSV file")
    p.set_defaults(func=run)
    return p


def trajectory_path(output: str | Path) -> Path:
    """X.csv -> X.trajectory.csv (beside it)."""
    out = Path(output)
    stem = out.name[:-4] if out.name.lower().endswith(".csv") else out.name
    return out.with_name(stem + ".trajectory.csv")


def _given(args: argparse.Namespace) -> dict:
    return {k: getattr(args, k) for k in _APPLIES if getattr(args, k, None) is not None}


#: Peak memory per sample while a profile is made and written, bytes (measured: a one-hour
#: 1 kHz 'profile fourier' peaks at 1.2 GB, 330 B per sample; a synthetic profile ~80 B).
BYTES_PER_SAMPLE = {"robot": 400, "synthetic": 100}


def _check_size(args: argparse.Namespace, given: dict) -> None:
    """Refuse a --t-end x --rate the machine cannot hold, before any work."""
    import inspect
    import math

    from loads import profiles
    from rbs_hsd.resources import check_memory

    rate = args.rate
    if args.kind == "fourier":
        t_end = given.get("t_end", given.get("period", 10.0))
    elif args.kind in ROBOT_KINDS:
        t_end = None  # the cycle's length follows from the wall plan
    else:
        default = inspect.signature(getattr(profiles, args.kind)).parameters["t_end"].default
        t_end = given.get("t_end", default)
    if t_end is None or not (math.isfinite(rate) and math.isfinite(t_end)) or rate <= 0 \
            or t_end <= 0:
        return  # the generators name the bad value themselves
    kind = "robot" if args.kind in ROBOT_KINDS else "synthetic"
    n = t_end * rate + 1
    check_memory(n * BYTES_PER_SAMPLE[kind],
                 what=f"--t-end {t_end:g} s at --rate {rate:g} Hz ({n:.3g} samples)")


def run(args: argparse.Namespace) -> int:
    given = _given(args)
    for key in given:
        if args.kind not in _APPLIES[key]:
            flag = "--" + key.replace("_", "-")
            raise ParameterError(f"option {flag} does not apply to KIND {args.kind}")
    _check_size(args, given)
    if args.kind in ROBOT_KINDS:
        return _robot_profile(args, given)
    return _synthetic(args, given)


def _synthetic(args: argparse.Namespace, given: dict) -> int:
    from loads import profiles
    from rbs_hsd.files import write_profile

    kw = {k: v for k, v in given.items()}
    kw["rate"] = args.rate
    if args.kind == "irregular":
        if "amplitude" in kw:
            a = abs(kw.pop("amplitude"))
            kw["amplitude_range"] = (-a, a)
        if "duration_range" in kw:
            kw["duration_range"] = tuple(kw["duration_range"])
    prof = getattr(profiles, args.kind)(**kw)
    path = write_profile(prof, args.output, parameters=prof.meta, robot=None, platform=None,
                       source="synthetic shock profile (loads.profiles)")
    print(f"wrote {path}: {args.kind}, {prof.t.size} samples, W = {prof.W:g} N, "
          f"F from {prof.F.min():g} to {prof.F.max():g} N")
    return 0


def _robot_profile(args: argparse.Namespace, given: dict) -> int:
    from loads.legloads import leg_loads_from_trajectory

    robot = robot_from_args(args)
    platform = platform_from_args(args)
    if args.kind in CASE_KINDS:
        return _case_profile(args, robot, platform)
    if args.kind == "fourier":
        from robot.fourier import fourier_for_limits

        kw = {"fraction": given.get("fraction", 0.5), "harmonics": given.get("harmonics", 3),
              "period": given.get("period", 10.0), "seed": given.get("seed", 0),
              "duration": given.get("t_end"), "dt": 1.0 / _rate(args.rate)}
        traj = with_payload(fourier_for_limits(robot, **kw), args.payload_kg)
    else:
        from robot.bricklaying import bricklaying_cycle

        kw = {"profile": given.get("profile", "quintic"), "rate_hz": _rate(args.rate)}
        if "n_bricks" in given:
            kw["n_bricks"] = given["n_bricks"]
        if "speed_fraction" in given:
            kw["speed_fraction"] = given["speed_fraction"]
        traj = bricklaying_cycle(robot, **kw)
    method = given.get("method", "fixed")
    loads = leg_loads_from_trajectory(robot, traj, platform=platform, method=method)
    params = {"kind": args.kind, **kw, "method": method, "payload_kg": args.payload_kg,
              "platform_file": args.platform, "robot_source": robot.source,
              "trajectory_file": trajectory_path(args.output).name,
              "trajectory_meta": traj.meta}
    return _write_robot_profile(args, robot=robot, platform=platform, trajectory=traj,
                                loads=loads, parameters=params)


def _write_robot_profile(args, *, robot, platform, trajectory, loads, parameters) -> int:
    """Write X.csv (leg loads) and X.trajectory.csv; both computed before either is written."""
    from rbs_hsd.files import trajectory_to_csv
    from rbs_hsd.io import write_csv_chunks

    tpath = trajectory_path(args.output)
    side = legloads_sidecar(loads=loads, robot=robot, platform=platform, parameters=parameters)
    trajectory_to_csv(trajectory, tpath, parameters=parameters, robot=robot.describe(),
                      platform=platform.to_dict())
    path = write_csv_chunks(args.output, loads.iter_dataframes(), sidecar=side)
    print(f"wrote {path} and {tpath}: {args.kind}, {trajectory.n_samples} samples, "
          f"{trajectory.t[-1]:.3f} s; peak leg force {loads.leg.max():.1f} N on leg "
          f"{loads.most_loaded_leg}")
    return 0


def _case_profile(args, robot, platform) -> int:
    """``estop`` / ``impact``: the platform's load case as leg loads and its trajectory."""
    from loads.legloads import leg_loads, rest_trajectory
    from loads.platform_case import robot_scenario_case
    from rbs_hsd.commands.platform import impact_from_args
    from robot.wrench import base_wrench

    sc = robot_scenario_case(args.kind, robot=robot, platform=platform,
                             impact=impact_from_args(args, args.kind) if args.kind == "impact"
                             else None)
    w0 = base_wrench(robot, rest_trajectory(sc.trajectory)).wrench[0]
    loads = leg_loads(wrench=sc.wrench, platform=platform, static_wrench=w0,
                      meta={"scenario": sc.info})
    params = {"kind": args.kind, "platform_file": args.platform, "robot_source": robot.source,
              "trajectory_file": trajectory_path(args.output).name, "scenario": sc.info}
    return _write_robot_profile(args, robot=robot, platform=platform, trajectory=sc.trajectory,
                                loads=loads, parameters=params)


def _rate(rate: float) -> float:
    if not rate > 0:
        raise ParameterError(f"--rate {rate:g}: must be > 0 Hz")
    return rate
