"""``rbs-hsd basewrench``: the robot base reaction wrench over a joint trajectory."""

from __future__ import annotations

import argparse

DESCRIPTION = """\
Robot base reaction wrench over a joint trajectory (Pinocchio RNEA, g = 9.81 m/s^2).

Input (--trajectory T.csv): t in s (strictly increasing), q1..qn in rad, optional
dq1..dqn in rad/s and ddq1..ddqn in rad/s^2 (computed with a not-a-knot cubic spline
when absent), optional payload_kg in kg (mass held at the tool frame, per sample).

Output (-o W.csv): columns t, fx, fy, fz (N), mx, my, mz (N m): the wrench the platform
exerts ON the robot base to hold it still, in the URDF root link's frame at its origin
(IRB-4600: x forward, y left, z up). At rest fz = +(robot mass + payload) * g.
A JSON sidecar W.csv.json records units, robot, gravity, payload and method.

The payload is none unless the file has payload_kg or --payload-kg is given; payloads
have the default brick's shape (250 x 120 x 65 mm box, COM at the tool frame) scaled to
their mass. The trajectory is checked against the robot's joint position, speed and
acceleration limits. Bad input: one-line error, exit code 2, no output file.
"""


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "basewrench", help="robot base reaction wrench over a trajectory",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--trajectory", required=True, metavar="T.csv",
                   help="joint trajectory CSV (t [s], q1..qn [rad], optional dq*, ddq*, "
                        "payload_kg [kg])")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--urdf", metavar="PATH", default=None, help="robot URDF file")
    src.add_argument("--robot", metavar="NAME", default="irb4600",
                     help="'irb4600' (embedded, default) or an example-robot-data name "
                          "such as ur10, panda")
    p.add_argument("--tool-frame", default=None,
                   help="frame where the payload is held (default: 'tool' for the "
                        "IRB-4600, else the last frame of the chain)")
    p.add_argument("--payload-kg", type=float, default=None, metavar="M",
                   help="payload mass in kg held during the whole trajectory (replaces a "
                        "payload_kg column); IRB-4600: at most 25 kg (40 kg rated minus "
                        "the 15 kg gripper)")
    p.add_argument("--method", choices=("fixed", "freeflyer"), default="freeflyer",
                   help="'freeflyer': root held still, RNEA's first 6 outputs (default, "
                        "batched in C++); 'fixed': force through joint 1 + base weight")
    p.add_argument("--gravity", type=float, default=9.81, metavar="G",
                   help="gravitational acceleration in m/s^2 along -z (default 9.81)")
    p.add_argument("--no-limit-check", action="store_true",
                   help="do not check joint position/speed/acceleration limits")
    p.add_argument("--threads", type=int, default=1,
                   help="threads for the free-flyer RNEA (default 1)")
    p.add_argument("-o", "--output", required=True, metavar="W.csv",
                   help="output CSV (t [s], fx, fy, fz [N], mx, my, mz [N m])")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from rbs_hsd.errors import ParameterError
    from rbs_hsd.io import make_sidecar, write_csv
    from robot.model import load_robot
    from robot.payload import Payload
    from robot.trajectory import check_limits, trajectory_from_csv
    from robot.wrench import UNITS, base_wrench

    if args.payload_kg is not None and not (np.isfinite(args.payload_kg)
                                            and args.payload_kg >= 0):
        raise ParameterError(f"--payload-kg must be >= 0 kg, got {args.payload_kg}")
    if args.threads < 1:
        raise ParameterError(f"--threads must be >= 1, got {args.threads}")
    robot = load_robot(args.urdf if args.urdf else args.robot, tool_frame=args.tool_frame)
    traj = trajectory_from_csv(args.trajectory, n_joints=robot.n_joints,
                               joint_names=robot.joint_names)
    if not args.no_limit_check:
        check_limits(traj, robot.limits)
    shape = Payload.brick()
    if args.payload_kg is not None:
        traj = type(traj)(t=traj.t, q=traj.q, dq=traj.dq, ddq=traj.ddq,
                          payload_kg=np.full(traj.n_samples, args.payload_kg),
                          joint_names=traj.joint_names, meta=traj.meta)
    pk = traj.payload_kg
    # The brick shape is used only for the per-sample masses; no column, no payload.
    w = base_wrench(robot, traj, payload=shape if pk is not None else None,
                    method=args.method, gravity=args.gravity, n_threads=args.threads)
    payload_info = None if pk is None else {
        "source": "--payload-kg" if args.payload_kg is not None else "payload_kg column",
        "masses_kg": np.unique(pk).tolist(), "shape": shape.describe(),
    }
    side = make_sidecar(
        kind="basewrench", units=UNITS,
        parameters={"gravity_m_s2": args.gravity, "method": args.method,
                    "payload": payload_info, "limit_check": not args.no_limit_check},
        robot=robot.describe(), frame=w.frame, trajectory=str(args.trajectory),
        trajectory_meta=traj.meta,
    )
    write_csv(args.output, w.to_dataframe(), sidecar=side)
    print(f"wrote {args.output} ({traj.n_samples} samples, method {args.method})")
    return 0
