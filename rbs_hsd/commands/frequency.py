"""``rbs-hsd frequency``: HAC impedance and damping index D(omega), paper Sec. 3."""

from __future__ import annotations

import argparse

from hydraulics.params import INDUCTANCE_CHOICES
from rbs_base.errors import LimitError
from rbs_hsd.commands.params import add_params_argument, params_from_args

DESCRIPTION = """\
The paper's linear frequency analysis of the shock damper (Eqs. 11-34): HAC impedance
Z_a(j omega), the HSD pressure ratio Z_p = p_A/p_c = 1 + Z_v/Z_a and the damping index
D = 20 log10 |Z_p| (dB), on the grid (omega/omega_n) x (u) x (p_A).

Defaults reproduce the paper's analysis: C_a = V0/(kappa p0) (Eq. 6; --capacitance
polytropic evaluates it at the gas pressure p_A instead), the valve as a pure resistance
(Eq. 29; --valve-T for the PT1 of Eq. 28) R = R(u, dp0 = p_A) as Figure 8 is printed, the physical line
inertance rho l/(pi r^2) (the printed Eq. 3 with --inductance printed).

Output CSV columns (SI): omega_rad_s [rad/s], ratio [-] (omega/omega_n), u_V [V],
pA_Pa [Pa gauge], Za_abs [Pa s/m^3], Za_arg_rad [rad], Zp_abs [-], D_dB [dB]. A row at
ratio = 1 exactly is always included for every (u, p_A). The JSON sidecar records every
parameter and, under "derived", omega_n, zeta, alpha, beta, L_h, R_h, C_a and R (valve
resistance at the first --u and --pA).

Note: D grows without bound as the valve closes; a higher D is not better damping
in the time domain (docs/model.md §2).
"""


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "frequency", help="HAC impedance and damping index D(omega)", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--u", type=float, nargs="+", default=[1.0, 2.0, 5.0, 10.0], metavar="V",
                   help="valve command(s), V, in (0, u_max = 10] (default: 1 2 5 10, Fig. 7)")
    p.add_argument("--pA", type=float, nargs="+", default=[1e6], metavar="PA",
                   help="upstream pressure(s) p_A, Pa gauge (default: 1e6 = 1 MPa, Fig. 7)")
    p.add_argument("--inductance", choices=INDUCTANCE_CHOICES, default=None,
                   help="line inductance: physical rho l/(pi r^2) in Pa s^2/m^3, or the "
                        "paper's printed Eq. (3) rho a/(pi r^2) (default: the parameter "
                        "file's tube.inductance, 'physical' by default)")
    p.add_argument("--linearisation", choices=("pA", "nominal"), default="pA",
                   help="operating pressure drop of the valve resistance: 'pA' = R(u, dp0 = p_A) "
                        "as Fig. 8 is printed (default), 'nominal' = Eq. (25) at dp_n")
    p.add_argument("--capacitance", choices=("eq6", "polytropic"), default="eq6",
                   help="accumulator capacitance: 'eq6' = V0/(kappa p0) in m^3/Pa, the paper "
                        "(default); 'polytropic' = at the gas pressure p_A (below the precharge "
                        "p0 the accumulator is seated and practically cut off)")
    p.add_argument("--valve-T", type=float, default=0.0, metavar="S",
                   help="valve PT1 time constant T = R C, s (Eqs. 27-28); 0 = pure "
                        "resistance, Eq. (29) (default)")
    p.add_argument("--ratio-min", type=float, default=0.1, help="lowest omega/omega_n, - (default 0.1)")
    p.add_argument("--ratio-max", type=float, default=10.0, help="highest omega/omega_n, - (default 10)")
    p.add_argument("--points", type=int, default=401,
                   help="log-spaced frequency points (default 401; ratio = 1 is added if missing)")
    add_params_argument(p)
    p.add_argument("-o", "--output", required=True, metavar="D.csv", help="output CSV file")
    p.set_defaults(func=run)
    return p


#: Memory per row of the frequency table while it is computed and written, bytes.
BYTES_PER_ROW = 500


#: The largest operating pressure the frequency analysis takes, Pa gauge (4x the relief).
MAX_PA = 1e8


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from hydraulics.frequency import FREQUENCY_UNITS, frequency_response, ratio_grid
    from rbs_base.errors import ParameterError
    from rbs_hsd.io import make_sidecar, write_csv
    from rbs_hsd.resources import check_memory

    params = params_from_args(args)
    if args.inductance is not None:
        params = params.replace(**{"tube.inductance": args.inductance})
    u = np.asarray(args.u, dtype=float)
    if np.any(u <= 0):
        raise LimitError(
            f"--u {u[u <= 0][0]:g} V: u must be in (0, {params.valve.u_max:g}] V; u = 0 closes "
            "the valve and makes |Z_p| infinite"
        )
    if args.points < 2:
        raise ParameterError(f"--points {args.points}: at least 2 frequency points")
    bad = [p for p in args.pA if not 0 < p <= MAX_PA]
    if bad:
        raise ParameterError(f"--pA {bad[0]:g} Pa: the operating pressure must be in "
                             f"(0, {MAX_PA:g}] Pa gauge (the supply's relief is 25 MPa)")
    rows = (args.points + 1) * len(u) * len(args.pA)
    # per row: the complex impedances and the float columns (~10 x 16 B), the table
    # (8 x 8 B) and its CSV text (~150 B); measured: 450 B per row at 800k rows
    check_memory(rows * BYTES_PER_ROW, what=f"--points {args.points} with {len(u)} commands "
                 f"and {len(args.pA)} pressures ({rows} rows)")
    ratio = ratio_grid(args.ratio_min, args.ratio_max, args.points)
    res = frequency_response(
        params, u=u, pA=args.pA, ratio=ratio, T=args.valve_T, linearisation=args.linearisation,
        capacitance=args.capacitance,
    )
    derived = params.derived()
    derived["R"] = float(res.R[0, 0])
    if args.capacitance == "polytropic":
        derived["C_a_at_pA"] = float(params.C_a_polytropic(args.pA[0]))
    sidecar = make_sidecar(
        kind="frequency",
        units=FREQUENCY_UNITS,
        parameters=params.to_dict(),
        derived=derived,
        derived_units={**_derived_units(), "R": "Pa s/m^3", "C_a_at_pA": "m^3/Pa"},
        options={
            "inductance": params.tube.inductance,
            "accumulator_capacitance": (
                "Eq. 6: V0/(kappa p0)" if args.capacitance == "eq6"
                else "polytropic at the gas pressure p_A"
            ),
            "valve": "resistance (Eq. 29)" if args.valve_T == 0 else "PT1 (Eq. 28)",
            "valve_T_s": args.valve_T,
            "linearisation": args.linearisation,
            "u_V": u.tolist(),
            "pA_Pa": list(args.pA),
            "ratio_min": args.ratio_min,
            "ratio_max": args.ratio_max,
            "points": args.points,
        },
        note="D = 20 log10|p_A/p_c| grows without bound as the valve closes; higher D is "
             "not better damping in the time domain (docs/model.md §2).",
    )
    path = write_csv(args.output, res.to_frame(), sidecar=sidecar)
    print(
        f"wrote {path}: omega_n = {params.omega_n:.6g} rad/s ({params.tube.inductance} L_h), "
        f"zeta = {params.zeta:.3g}, R(u={u[0]:g} V, pA={args.pA[0]:g} Pa) = {derived['R']:.4g} Pa s/m^3"
    )
    return 0


def _derived_units() -> dict[str, str]:
    from hydraulics.params import DERIVED_UNITS

    return dict(DERIVED_UNITS)
