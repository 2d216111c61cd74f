"""``rbs-hsd basewrench``: the robot base reaction wrench over a joint trajectory."""

from __future__ import annotations

import argparse

from rbs_base.constants import GRAVITY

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
acceleration limits. Long files are read, computed and written --chunk samples at a
time (a one-hour 1 kHz file stays well under 1 GB of memory). Bad input (also late in
the file): one-line error, exit code 2, no output file.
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
    p.add_argument("--method", choices=("fixed", "freeflyer"), default="fixed",
                   help="'fixed' (default, the faster): force through joint 1 + base "
                        "weight, fixed-base Newton-Euler over all samples at once; "
                        "'freeflyer': root held still, RNEA's first 6 outputs (Pinocchio, "
                        "batched in C++). They agree to 1e-9")
    p.add_argument("--gravity", type=float, default=GRAVITY, metavar="G",
                   help=f"gravitational acceleration in m/s^2 along -z (default {GRAVITY:g})")
    p.add_argument("--no-limit-check", action="store_true",
                   help="do not check joint position/speed/acceleration limits")
    p.add_argument("--threads", type=int, default=1,
                   help="threads for the free-flyer RNEA (default 1)")
    p.add_argument("--chunk", type=int, default=100_000, metavar="N",
                   help="samples read, computed and written at a time (default 100000; "
                        "bounds the memory: a one-hour 1 kHz file needs well under 1 GB). "
                        "A file without dq/ddq columns is read whole (global spline)")
    p.add_argument("-o", "--output", required=True, metavar="W.csv",
                   help="output CSV (t [s], fx, fy, fz [N], mx, my, mz [N m])")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from rbs_base.errors import LimitError, ParameterError
    from rbs_hsd.files import iter_trajectory_csv
    from rbs_hsd.io import make_sidecar, write_csv_chunks
    from robot.model import load_robot
    from robot.payload import Payload
    from robot.trajectory import check_limits
    from robot.wrench import UNITS, iter_base_wrench

    if args.payload_kg is not None and not (np.isfinite(args.payload_kg)
                                            and args.payload_kg >= 0):
        raise ParameterError(f"--payload-kg must be >= 0 kg, got {args.payload_kg}")
    if args.threads < 1:
        raise ParameterError(f"--threads must be >= 1, got {args.threads}")
    if not 0 <= args.gravity <= 100.0:
        raise ParameterError(f"--gravity {args.gravity!r} m/s^2: must be in 0..100 m/s^2 "
                             "(9.81 on Earth)")
    if args.chunk < 1:
        raise ParameterError(f"--chunk must be >= 1 sample, got {args.chunk}")
    robot = load_robot(args.urdf if args.urdf else args.robot, tool_frame=args.tool_frame)
    shape = Payload.brick()
    seen = {"n": 0, "masses": set(), "payload": False, "meta": {}, "frame": None}

    def frames():
        # One chunk of the file at a time: read, check, compute, write (bounded memory).
        for traj in iter_trajectory_csv(args.trajectory, n_joints=robot.n_joints,
                                        joint_names=robot.joint_names, chunk=args.chunk):
            if not args.no_limit_check:
                try:
                    check_limits(traj, robot.limits, sample_offset=seen["n"])
                except LimitError as exc:
                    raise LimitError(f"{args.trajectory}: {exc} (--no-limit-check skips the "
                                     "check)") from None
            if args.payload_kg is not None:
                traj = dataclasses.replace(
                    traj, payload_kg=np.full(traj.n_samples, args.payload_kg))
            pk = traj.payload_kg
            if seen["n"] == 0:
                seen["meta"] = {k: v for k, v in traj.meta.items() if k != "first_row"}
                seen["payload"] = pk is not None
            if pk is not None:
                seen["masses"].update(np.unique(pk).tolist())
            # The brick shape is used only for the per-sample masses; no column, no payload.
            for w in iter_base_wrench(robot, traj, payload=shape if pk is not None else None,
                                      method=args.method, gravity=args.gravity,
                                      chunk=max(1, traj.n_samples), n_threads=args.threads):
                seen["frame"] = w.frame
                yield w.to_dataframe()
            seen["n"] += traj.n_samples

    def sidecar() -> dict:
        payload_info = None if not seen["payload"] else {
            "source": "--payload-kg" if args.payload_kg is not None else "payload_kg column",
            "masses_kg": sorted(seen["masses"]), "shape": shape.describe(),
        }
        return make_sidecar(
            kind="basewrench", units=UNITS,
            parameters={"gravity_m_s2": args.gravity, "method": args.method,
                        "payload": payload_info, "limit_check": not args.no_limit_check,
                        "chunk_samples": args.chunk},
            robot=robot.describe(), frame=seen["frame"], trajectory=str(args.trajectory),
            trajectory_meta=seen["meta"], n_samples=seen["n"],
        )

    write_csv_chunks(args.output, frames(), sidecar=sidecar)
    print(f"wrote {args.output} ({seen['n']} samples, method {args.method})")
    return 0
