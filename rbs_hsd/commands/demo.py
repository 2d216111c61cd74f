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
            "summary table (forces N, pressures MPa gauge, delta_p on p_A (Eq. 79), settling s "
            "after an isolated step of the cycle's largest shock and over the cycle, leveling "
            "error mm, energy J, LQR cost J) and writes CSVs (SI units; summary.csv in the "
            "units of the table, named in its sidecar) with JSON sidecars and PNG figures to "
            "the output folder."
        ),
    )
    p.add_argument("-o", "--out", default="rbs-hsd-out",
                   help="output folder (default ./rbs-hsd-out); only the demo's files are overwritten")
    p.add_argument("--n-bricks", type=int, default=None,
                   help="bricks of the default wall to lay (default: all 12)")
    p.add_argument("--t-end", type=float, default=None,
                   help="hydraulic simulation horizon, s (default: the whole cycle)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the LQG measurement noise (default 0)")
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
        print(res.summary.to_string(index=False, na_rep="-"))
    print(SUMMARY_NOTES)
    total = sum(res.timings.values())
    sidecars = sum(1 for f in res.files if f.suffix == ".csv")
    print(f"\n{len(res.files)} files (CSVs and PNGs) and {sidecars} JSON sidecars written to "
          f"{res.out_dir}/ in {total:.1f} s")
    return 0


SUMMARY_NOTES = """\
  peak_leg_N         largest force on the leg over the cycle (the input, the same for each case)
  delta_p, peak_pA   over the whole cycle, p_set = p_A at t = 0
  settling_shock_s   p_A settling (2 % of its peak excursion, docs/model.md §5) after an isolated
                     step of the cycle's largest shock force on the leg: the damping figure
  settling_cycle_s   the same definition on the cycle, from its first load change; the load
                     never rests, so it is about the cycle's length for every case
  leveling_error_mm  largest |y - y(0)| over the cycle
  energy_J           dissipated in valve, tube and friction over the cycle"""
