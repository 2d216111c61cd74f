"""``rbs-hsd demo``: the main job on the embedded defaults (see :mod:`rbs_hsd.demo`)."""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

from rbs_hsd.commands.params import seed_value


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
    p.add_argument("--seed", type=seed_value, default=0,
                   help="seed of the LQG measurement noise (default 0)")
    p.add_argument("--operating-point", default="paper", metavar="paper|leveled|L.csv",
                   help="where the platform stage starts: the paper's assumed point (default: "
                        "the paper's platform study), the machine leveled on the default "
                        "ground, or a leveled machine's file ('rbs-hsd level' or 'rbs-hsd "
                        "machine run'); the machine stage levels the machine itself")
    p.add_argument("-q", "--quiet", action="store_true", help="no step log")
    p.set_defaults(func=run)
    return p


def _operating_point(args):
    """The OperatingPoint of the demo's ``--operating-point`` (None: the paper's)."""
    if args.operating_point == "paper":
        return None
    from hydraulics.params import HSDParams
    from machine.platform import default_platform
    from rbs_hsd.commands.platform import leveled_state, resolve_operating_point

    params, platform = HSDParams(), default_platform()
    path, _ = resolve_operating_point(args, platform=platform, params=params)
    op, _ = leveled_state(path, rod_side="locked", params=params, platform=platform)
    return op


def run(args) -> int:
    from rbs_hsd.demo import PASSIVE_GRID, check_demo_arguments, run_demo

    check_demo_arguments(out_dir=args.out, n_bricks=args.n_bricks, t_end=args.t_end,
                         passive_grid=PASSIVE_GRID, seed=args.seed)   # before the leveling
    op = _operating_point(args)
    res = run_demo(out_dir=args.out, n_bricks=args.n_bricks, t_end=args.t_end, seed=args.seed,
                   log=None if args.quiet else print, operating_point=op)
    with pd.option_context("display.width", 160, "display.max_columns", 20,
                           "display.float_format", lambda v: f"{v:.4g}"):
        lv = res.leveling
        if lv is not None:
            margins = ", ".join(f"{v / 1e6:+.2f}" for v in lv["accumulator_margin_Pa"])
            pe = lv["worst_placement_err_m"]
            print(f"\nThe machine in one run on a warped ground (0, +30, -20, 0 mm; damper: "
                  f"each rod side charged to 12 MPa and locked): leveled "
                  f"{lv['leveling_time_s']:.2f} s after the first foot contact, tilt "
                  f"{lv['final_tilt_arcmin']:.2f} arcmin, height {lv['final_height_m']:.4f} m, "
                  f"twist {lv['twist_N'] / 1e3:+.3f} kN, least foot force "
                  f"{lv['min_foot_force_N'] / 1e3:.2f} kN off the tracks; then the bricks: "
                  f"worst delta_p {max(lv['worst_delta_p_pct']):.2f} %, worst placement error "
                  + ("-" if pe is None else f"{pe * 1e3:.3f} mm")
                  + f", re-level events {lv['relevel_events']}; each leg's accumulator margin "
                  f"(least p_A in the work minus its precharge) {margins} MPa")
        print(f"\nMost loaded leg: {res.leg}  (1 left front, 2 right front, 3 left rear, 4 right rear)")
        print("\nCycle loads: leg forces along the cylinder axes (N, compression +), "
              "base reaction fz (N) and moments (N m; peak = largest magnitude):")
        print(res.loads_table.to_string(index=False))
        print("\nABB foundation endurance check of the cycle:")
        print(res.endurance.to_string(index=False))
        print("\nSummary (pressures gauge; delta_p on p_A, Eq. 79; J_eval = the common cost of "
              "every case, docs/control.md):")
        table = printed_summary(res.summary)
        print(table.to_string(index=False, na_rep="-"))
        print(best_lines(table))
        u_lqg = np.asarray(res.objects["lqg_run"].u, dtype=float)
        print(verdict(res.summary, lqg_u=(float(u_lqg.min()), float(u_lqg.max()))))
        if res.platform is not None:
            t = res.platform.table
            where = ("at the paper's assumed operating point (p_B0 = 9.5 MPa" if op is None
                     else f"from the operating point {args.operating_point} (the leveled lock")
            print(f"\nThe platform on four coupled legs {where}; feet in contact), passive at "
                  "the same command:")
            print(t.assign(delta_p_worst=100 * t["delta_p_worst"]).rename(columns={
                "tool_err_peak_mm": "peak tool error [mm]",
                "placement_err_max_mm": "worst at a placement [mm]",
                "delta_p_worst": "worst delta_p [%]", "worst_leg": "leg",
                "lift_offs": "lift-offs", "u_V": "u [V]"}).to_string(index=False, na_rep="-"))
            place = res.platform.runs["cycle"].placements
            if place:
                print("tool error at each brick placement on the cycle [mm]: "
                      + ", ".join(f"{1e3 * p['tool_err_m']:.3f}" for p in place))
            c = res.platform.compare
            g = c.pivot_table(index=["scenario", "leg"], columns="model", values="delta_p")
            g = (100 * g).round(4).assign(change_pct=lambda d: 100 * (d["coupled"] / d["isolated"] - 1))
            print("\ndelta_p [%] of each leg: coupled platform against the isolated one-leg model "
                  "(platform_compare.csv):")
            print(g.round(2).to_string())
    print(SUMMARY_NOTES)
    total = sum(res.timings.values())
    sidecars = sum(1 for f in res.files if f.suffix == ".csv")
    print(f"\n{len(res.files)} files (CSVs and PNGs) and {sidecars} JSON sidecars written to "
          f"{res.out_dir}/ in {total:.1f} s")
    return 0


#: Printed columns: summary.csv column -> (header with unit, factor, lower is better).
PRINTED = {
    "case": ("case", None, None),
    "u_V": ("u [V]", 1.0, None),
    "peak_leg_N": ("peak leg force [kN]", 1e-3, None),
    "peak_pA_MPa": ("peak p_A [MPa]", 1.0, True),
    "delta_p": ("delta_p [%]", 100.0, True),
    "settling_shock_s": ("settling after step [s]", 1.0, True),
    "peak_dy_mm": ("peak deflection [mm]", 1.0, True),
    "min_pB_MPa": ("min p_B [MPa]", 1.0, False),
    "energy_J": ("dissipated [J]", 1.0, None),
    "J_eval": ("J_eval [-]", 1.0, True),
    "valve_jumps_per_s": ("valve jumps [1/s]", 1.0, True),
}


def printed_summary(summary: pd.DataFrame) -> pd.DataFrame:
    """The summary in display units with the unit in each header; settling_cycle_s left
    out (it is about the cycle's length by definition; it stays in summary.csv)."""
    out = {}
    for col, (head, factor, _) in PRINTED.items():
        if col in summary.columns:
            out[head] = summary[col] if factor is None else summary[col] * factor
    return pd.DataFrame(out)


#: Two cases tie on a metric when their values agree to this relative difference (the
#: printed four digits and better).
TIE_RTOL = 1e-4


def best_lines(table: pd.DataFrame) -> str:
    """One line naming the best case on each judged metric (its direction stated); cases
    within :data:`TIE_RTOL` of the best are a tie, named as one."""
    parts = []
    for head, _, lower in PRINTED.values():
        if lower is None or head not in table.columns:
            continue
        vals = pd.to_numeric(table[head], errors="coerce")
        if vals.notna().sum() < 2:
            continue
        best = vals.min() if lower else vals.max()
        tied = table.loc[np.isclose(vals, best, rtol=TIE_RTOL, atol=1e-12), "case"].tolist()
        name = head.split(" [")[0]
        if len(tied) == vals.notna().sum():
            parts.append(f"{name}: a tie of all ({best:.4g})")
        elif len(tied) > 1:
            parts.append(f"{name}: a tie of {', '.join(tied)}")
        else:
            parts.append(f"{name}: {tied[0]}")
    return ("Best (lower is better; min p_B: higher, the cavitation margin): "
            + "; ".join(parts)) if parts else ""


def verdict(summary: pd.DataFrame, *, lqg_u: tuple | None = None) -> str:
    """Plainly, who wins on J_eval between the best fixed valve and the LQG, and by how much;
    ``lqg_u`` the LQG's least and largest command (V): one value is said as such."""
    s = summary.set_index("case")
    if not {"passive", "lqg"} <= set(s.index):
        return ""
    Jp, Jl = float(s.loc["passive", "J_eval"]), float(s.loc["lqg", "J_eval"])
    u = float(s.loc["passive", "u_V"])
    dp, dl = float(s.loc["passive", "delta_p"]), float(s.loc["lqg", "delta_p"])
    who = "the best fixed valve" if Jp <= Jl else "the LQG"
    line = (f"On J_eval {who} wins: the LQG's J_eval is {Jl / Jp:.3g} x that of the fixed "
            f"valve at {u:g} V; delta_p {dl * 100:.3g} % (LQG) against {dp * 100:.3g} % "
            f"(fixed). A valve that can only add resistance has little to gain over a "
            f"well-chosen fixed setting on this leg (rbs-hsd control compare: the bound).")
    if lqg_u is not None and lqg_u[1] - lqg_u[0] <= 1e-9:
        line += (f" The LQG held its command at {lqg_u[0]:g} V in every sample (it saturates "
                 "at the end of its command range on the robot's loads): it is the fixed valve "
                 f"at {lqg_u[0]:g} V (compare.csv's passive {lqg_u[0]:g} V row).")
    return line


SUMMARY_NOTES = """\
  peak leg force        largest force on the leg over the cycle (the input, the same for
                        each case)
  delta_p, peak p_A     over the whole cycle, p_set = p_A at t = 0 (a fraction in summary.csv)
  settling after step   p_A settling (2 % of its peak excursion, docs/model.md §5) after an
                        isolated step of the cycle's largest shock force on the leg
  peak deflection       largest |y - y(0)| over the cycle (the leg's part of the level's error)
  dissipated            energy dissipated in valve, tube and friction over the cycle
  J_eval                the same cost for every case: the state part of the Bryson-weighted
                        cost (y, v, p_A, q_c) over the cycle; summary.csv also holds
                        J_design, the LQG design's own cost, which charges a fixed valve
                        for not being the design's linear nominal resistor
  valve jumps           samples with a command change > 1 V, per second (valve wear)
  (summary.csv also holds settling_cycle_s: the same settling definition on the cycle,
  which never rests, so it is about the cycle's length for every case)"""
