"""``rbs-hsd legloads``: forces of the leg cylinders over a joint trajectory."""

from __future__ import annotations

import argparse
from pathlib import Path

DESCRIPTION = """\
Leg cylinder forces from a joint trajectory: robot base wrench (Pinocchio RNEA,
g = 9.81 m/s^2) -> moved to the centre of the leg-pivot plane (robot base offset and
height from the platform file) -> plus the platform's own weight -> least-squares split
over the legs (the machine's four: equal stiffness reproduces the paper's Eqs. 41-43; a
platform file's [[leg]] items: any n >= 3) -> along each cylinder axis (divided by cos of
its inclination).

Assumption: the legs carry only vertical components, along their axes; horizontal forces
and the yaw moment go to the anchoring (their moments about the leg plane are included).

Trajectory CSV: t [s], q1..qn [rad], optional dq1..dqn [rad/s], ddq1..ddqn [rad/s^2],
optional payload_kg [kg]. Output CSV columns: t [s], W1..W4 [N] (static: platform and
robot at rest in the initial pose with the initial payload), F1..F4 [N] (the rest),
leg1..leg4 = W + F [N] (W1..Wn, F1..Fn, leg1..legn on a platform of n legs); along each
cylinder axis, compression positive; legs 1 left front, 2 right front, 3 left rear,
4 right rear (on n legs: the file's [[leg]] items in order). A JSON sidecar records units,
robot, platform (every field) and every parameter. Long files are read, computed and
written --chunk samples at a time; bad input anywhere: one-line error, exit 2, no output.
"""


def add_robot_arguments(p: argparse.ArgumentParser) -> None:
    """--urdf / --robot (mutually exclusive), --platform, --payload-kg."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--urdf", metavar="PATH", help="robot URDF file (default: the embedded IRB-4600)")
    g.add_argument("--robot", metavar="NAME", default=None,
                   help="'irb4600' (default) or an example-robot-data robot name (e.g. ur10)")
    p.add_argument("--platform", metavar="P.toml", default=None,
                   help="platform TOML (leg spacings m, inclinations deg, robot base position m, "
                        "masses kg; default: the shipped machine/data/platform.toml)")
    p.add_argument("--payload-kg", type=float, default=None, metavar="M",
                   help="payload held at the tool frame during the whole trajectory, kg "
                        "(default brick shape scaled to M; replaces a payload_kg column). "
                        "Default: none, or the trajectory's payload_kg column")


def robot_from_args(args: argparse.Namespace):
    """The RobotModel named by --urdf / --robot."""
    from robot.model import load_robot

    return load_robot(args.urdf if args.urdf else (args.robot or "irb4600"))


def platform_from_args(args: argparse.Namespace):
    """The Platform of --platform (or the default)."""
    from machine.platform import load_platform

    return load_platform(args.platform)


def with_payload(trajectory, payload_kg: float | None):
    """The trajectory with a constant payload_kg column when --payload-kg is given.

    Parameters
    ----------
    trajectory : robot.trajectory.Trajectory
        Joint trajectory (any payload it carries is replaced).
    payload_kg : float or None
        Payload held at the tool frame for every sample, kg (>= 0); None returns
        ``trajectory`` unchanged.

    Returns
    -------
    robot.trajectory.Trajectory
        A copy with ``payload_kg`` filled with the value, or ``trajectory`` itself.

    Raises
    ------
    ParameterError
        ``payload_kg`` not finite or negative.
    """
    import dataclasses
    import math

    import numpy as np

    from rbs_base.errors import ParameterError

    if payload_kg is None:
        return trajectory
    if not (math.isfinite(payload_kg) and payload_kg >= 0):
        raise ParameterError(f"--payload-kg {payload_kg:g}: must be >= 0 kg")
    return dataclasses.replace(trajectory,
                               payload_kg=np.full(trajectory.n_samples, float(payload_kg)))


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "legloads", help="leg cylinder forces from a trajectory", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--trajectory", required=True, metavar="T.csv",
                   help="joint trajectory CSV (t s, q rad, dq rad/s, ddq rad/s^2, payload_kg kg)")
    add_robot_arguments(p)
    p.add_argument("--method", choices=("fixed", "freeflyer"), default="fixed",
                   help="base-wrench method: fixed-base force through joint 1 + base "
                        "weight (default, the faster) or free-flyer root held still "
                        "(Pinocchio RNEA batched in C++); they agree to 1e-9")
    p.add_argument("--chunk", type=int, default=100_000, metavar="N",
                   help="samples read, computed and written at a time (default 100000; "
                        "bounds the memory for long files; a file without dq/ddq columns "
                        "is read whole for its global spline)")
    p.add_argument("--allow-tension", action="store_true",
                   help="warn instead of refusing a platform whose static loads put a leg in "
                        "tension (a foot can only push)")
    p.add_argument("-o", "--output", required=True, metavar="L.csv", help="output CSV file")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    import sys
    import warnings

    import numpy as np

    from loads.legloads import TensionWarning, iter_leg_loads
    from rbs_base.errors import LimitError, ParameterError
    from rbs_hsd.files import iter_trajectory_csv, legloads_sidecar
    from rbs_hsd.io import write_csv_chunks
    from robot.trajectory import check_limits

    if args.chunk < 1:
        raise ParameterError(f"--chunk must be >= 1 sample, got {args.chunk}")
    robot = robot_from_args(args)
    platform = platform_from_args(args)
    seen = {"n": 0, "peak": np.full(platform.n_legs, -np.inf), "first": None}

    def pieces():
        for traj in iter_trajectory_csv(args.trajectory, n_joints=robot.n_joints,
                                        joint_names=robot.joint_names, chunk=args.chunk):
            try:
                check_limits(traj, robot.limits, sample_offset=seen["n"])
            except LimitError as exc:
                raise LimitError(f"{args.trajectory}: {exc}") from None
            seen["n"] += traj.n_samples
            yield with_payload(traj, args.payload_kg)

    def frames():
        # One chunk of the file at a time: read, check, compute, write (bounded memory).
        for part in iter_leg_loads(robot, pieces(), platform=platform, method=args.method,
                                   allow_tension=args.allow_tension):
            seen["first"] = part if seen["first"] is None else seen["first"]
            seen["peak"] = np.maximum(seen["peak"], part.leg.max(axis=0))
            yield part.to_dataframe()

    params = {"trajectory": str(Path(args.trajectory)), "payload_kg": args.payload_kg,
              "method": args.method, "platform_file": args.platform,
              "robot_source": robot.source, "chunk_samples": args.chunk}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TensionWarning)
        path = write_csv_chunks(
            args.output, frames(),
            sidecar=lambda: legloads_sidecar(
                loads=seen["first"], robot=robot, platform=platform, parameters=params,
                most_loaded_leg=int(np.argmax(seen["peak"])) + 1))
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    leg = int(np.argmax(seen["peak"])) + 1
    print(f"wrote {path}: {seen['n']} samples; W = "
          + ", ".join(f"{w:.1f}" for w in seen["first"].W)
          + f" N; peak leg force {seen['peak'].max():.1f} N on leg {leg}")
    return 0
