"""``rbs-hsd demo``: the main job on the embedded defaults (see :mod:`rbs_hsd.demo`)."""

from __future__ import annotations

import argparse

import pandas as pd


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "demo",
        help="run the main job on the embedded defaults",
        description=(
            "Bricklaying cycle of the IRB-4600-like robot -> base wrench -> leg loads on the "
            "default platform -> the most loaded leg's actuator simulated with no damper, the "
            "passive damper at its best fixed command (least LQR cost J) and LQG. Prints a "
            "summary table (forces N, pressures MPa gauge, delta_p on p_A (Eq. 79), settling s, "
            "leveling error mm, energy J) and writes CSVs (SI units) with JSON sidecars and "
            "PNG figures to the output folder."
        ),
    )
    p.add_argument("-o", "--out", default="rbs-hsd-out",
                   help="output folder (default ./rbs-hsd-out); only the demo's files are overwritten")
    p.add_argument("--n-bricks", type=int, default=None,
                   help="bricks of the default wall to lay (default: all 12)")
    p.add_argument("--t-end", type=float, default=None,
                   help="hydraulic simulation horizon, s (default: the whole cycle)")
    p.add_argument("--seed", type=int, default=0, help="seed of the LQG measurement noise")
    p.add_argument("-q", "--quiet", action="store_true", help="no step log")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from rbs_hsd.demo import run_demo

    res = run_demo(out_dir=args.out, n_bricks=args.n_bricks, t_end=args.t_end, seed=args.seed,
                   log=None if args.quiet else print)
    with pd.option_context("display.width", 160, "display.max_columns", 20,
                           "display.float_format", lambda v: f"{v:.4g}"):
        print(f"\nMost loaded leg: {res.leg}  (1 left front, 2 right front, 3 left rear, 4 right rear)")
        print("\nCycle loads: leg forces along the cylinder axes (N, compression +), "
              "base reaction fz (N) and moments (N m; peak = largest magnitude):")
        print(res.loads_table.to_string(index=False))
        print("\nABB foundation endurance check of the cycle:")
        print(res.endurance.to_string(index=False))
        print("\nSummary (pressures gauge; delta_p on p_A, Eq. 79; J = LQR cost of the design):")
        print(res.summary.to_string(index=False))
    total = sum(res.timings.values())
    print(f"\n{len(res.files)} files written to {res.out_dir}/ in {total:.1f} s")
    return 0
