"""``rbs-hsd simulate``: nonlinear actuator + shock damper time simulation (paper Eq. 47)."""

from __future__ import annotations

import argparse

DESCRIPTION = """\
Simulate one leg's servo-hydraulic actuator with its shock damper over a load history.

Input: --loads L.csv (leg-loads file, columns t [s], W1..W4, F1..F4, leg1..leg4 [N];
--leg N picks W_N and F_N) or --profile X.csv (columns t [s], W [N, constant], F [N]).
The load along the cylinder axis is F_L = W + F (compression positive), linear between
samples. The run starts at the rest state of the first row's load (stroke y_s, pressures
from the force balance with the rod-side pressure p_B0).

Output CSV (SI): t [s], y [m, positive when the load pushes the piston in], v [m/s],
pA, pB [Pa gauge], qc [m^3/s, tube flow towards the accumulator], pacc [Pa gauge,
accumulator gas pressure], pL = pA - (A_B/A_A) pB [Pa], F [N, shock force]. The JSON
sidecar records every parameter, the model options, the solver settings, solver_wall_s
(integration wall time, s), the metrics (peak p_A, delta_p, settling time, minimum
pressures, dissipated energy) and any warning (a precharge above the working pressure:
the accumulator is inactive). Defaults are the most physical model choices. A run that
cavitates or whose solver fails writes no file and exits with status 2.
"""


def register(subparsers) -> argparse.ArgumentParser:
    from rbs_hsd.commands.params import add_gas_temperature_argument, add_params_argument

    p = subparsers.add_parser(
        "simulate", help="nonlinear actuator + damper time simulation", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--loads", metavar="L.csv", help="leg-loads CSV (t, W1..W4, F1..F4, leg1..leg4; s, N)")
    src.add_argument("--profile", metavar="X.csv", help="load-profile CSV (t, W, F; s, N)")
    p.add_argument("--leg", type=int, default=None, metavar="N", help="leg 1..4, or 1..n of a leg-load file of n legs "
                   "(required with --loads)")
    p.add_argument("--damper", choices=("passive", "none"), default="passive",
                   help="with the shock damper (default) or chamber A closed")
    p.add_argument("--u", type=float, default=5.0, metavar="V",
                   help="valve command, V, 0..10 (default 5; ignored with --damper none)")
    p.add_argument("--valve", choices=("orifice", "linear"), default="orifice",
                   help="valve law: regularised orifice Eq. 21 (default) or linear R(u) Eq. 25")
    p.add_argument("--accumulator", choices=("polytropic", "constant"), default="polytropic",
                   help="polytropic gas with precharge (default) or constant C_a, Eq. 6")
    p.add_argument("--volumes", choices=("varying", "constant"), default="varying",
                   help="chamber volumes varying with position (default) or fixed at y_s")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="end time, s (default: the last row)")
    p.add_argument("--dt", type=float, default=1e-3, metavar="S", help="output step, s (default 1e-3)")
    p.add_argument("--substeps", type=int, default=2, help="implicit steps per output step (default 2)")
    add_params_argument(p)
    add_gas_temperature_argument(p)
    p.add_argument("-o", "--output", required=True, metavar="R.csv", help="output CSV file")
    p.set_defaults(func=run)
    return p


def _read_profile(args):
    from loads.profiles import LoadProfile
    from rbs_base.errors import InputFileError, ParameterError
    from rbs_hsd.files import read_profile
    from rbs_hsd.io import read_csv_checked

    if args.profile is not None:
        if args.leg is not None:
            raise InputFileError("--leg applies to --loads only, not to --profile")
        return read_profile(args.profile)
    if args.leg is None:
        raise InputFileError("--loads needs --leg N (the leg to simulate: 1, 2, 3 or 4 on "
                             "the machine's four legs)")
    if args.leg < 1:
        raise InputFileError(f"--leg {args.leg}: must be 1, 2, 3 or 4 with --loads (or up "
                             "to the number of legs of the leg-load file)")
    n = args.leg
    legs = _legs_in(args.loads)
    if legs and n > legs:   # an unreadable file or one without legs: the reader says why
        raise InputFileError(f"--leg {n}: {args.loads} has legs 1..{legs}")
    df = read_csv_checked(args.loads, required=["t", f"W{n}", f"F{n}"])
    try:   # the profile's checks (W constant and not in tension, two samples at least)
        prof = LoadProfile.from_dataframe(df[["t", f"W{n}", f"F{n}"]].set_axis(
            ["t", "W", "F"], axis=1), source=f"{args.loads} (leg {n}: W{n}, F{n})")
    except ParameterError as exc:
        raise InputFileError(str(exc)) from None
    return LoadProfile(t=prof.t, W=prof.W, F=prof.F, meta={"source": str(args.loads), "leg": n})


def _legs_in(path) -> int:
    """How many legs a leg-load CSV has (its W1, W2, ... columns); 0 if none or unreadable."""
    import pandas as pd

    try:
        cols = set(pd.read_csv(path, nrows=0).columns)
    except (OSError, ValueError):
        return 0
    n = 0
    while f"W{n + 1}" in cols:
        n += 1
    return n


#: Runs of at least this many output steps say their expected time (and show a progress
#: bar on a terminal).
LONG_RUN_STEPS = 1_000_000
#: Wall time of one implicit substep, s (measured, benchmarks/bench_hydraulics.py: about
#: 540x real time at 1 ms with 2 substeps, i.e. ~0.9 us per substep; rounded up).
SECONDS_PER_SUBSTEP = 1.2e-6
#: Wall time of writing one output row of the CSV (9 columns), s (measured: 1e6 rows of
#: 9 floats take 12 s with pandas' shortest round-trip formatting).
SECONDS_PER_ROW = 1.4e-5
#: Memory per output step of a run (states, outputs, the table and its CSV text), bytes.
BYTES_PER_STEP = 600
#: Most implicit substeps per output step: each is unrolled into the integrator's
#: compiled interval function (its build time grows with them: 2000 took minutes).
MAX_SUBSTEPS = 64
#: A run expected to take longer than this, s, says so first.
ANNOUNCE_S = 60.0


def run(args: argparse.Namespace) -> int:
    import math
    import sys
    import warnings

    import numpy as np

    from hydraulics.model import AccumulatorInactiveWarning, ModelOptions, build_model
    from hydraulics.simulate import UNITS, simulate
    from rbs_base.errors import ParameterError
    from rbs_hsd.commands.params import gas_temperature_from_args, params_from_args
    from rbs_hsd.io import make_sidecar, write_csv
    from rbs_hsd.operating_point import PAPER_POINT
    from rbs_hsd.resources import check_memory

    if not (math.isfinite(args.dt) and args.dt > 0):
        raise ParameterError(f"--dt {args.dt!r} s: the output step must be > 0")
    if args.t_end is not None and not (math.isfinite(args.t_end) and args.t_end > 0):
        raise ParameterError(f"--t-end {args.t_end!r} s: must be > 0")
    if not 1 <= args.substeps <= MAX_SUBSTEPS:
        raise ParameterError(f"--substeps {args.substeps}: 1..{MAX_SUBSTEPS} implicit steps per "
                             "output step (each is unrolled into the compiled integrator; for "
                             "finer steps give a smaller --dt)")
    params = params_from_args(args)
    T_gas = gas_temperature_from_args(args, params)
    if T_gas is not None:
        params = params.at_gas_temperature(T_gas)
    prof = _read_profile(args)
    source = args.profile if args.profile is not None else args.loads
    step = float(np.min(np.diff(prof.t))) if prof.t.size > 1 else float("inf")
    if args.dt > step * (1.0 + 1e-6):
        # the load is linear between output samples: a coarser grid steps over the
        # profile's detail (a 0.2 s pulse falls between two samples 1 s apart)
        raise ParameterError(f"--dt {args.dt:g} s is longer than the sample step {step:g} s "
                             f"of {source}; use --dt <= {step:g} s")
    opts = ModelOptions(damper=args.damper, valve=args.valve, accumulator=args.accumulator,
                        volumes=args.volumes)
    if args.damper == "passive":
        params.check_u(args.u)
    model = build_model(params, opts)
    t_end = float(prof.t[-1]) if args.t_end is None else float(args.t_end)
    steps = int((t_end - float(prof.t[0])) / args.dt)
    check_memory(steps * BYTES_PER_STEP, what=f"--dt {args.dt:g} s over {t_end:g} s "
                 f"({float(steps):.3g} output steps)")
    bar = None
    integrate = steps * args.substeps * SECONDS_PER_SUBSTEP
    write = steps * SECONDS_PER_ROW
    if steps >= LONG_RUN_STEPS or integrate + write > ANNOUNCE_S:
        print(f"simulating {steps} output steps of {args.dt:g} s: about "
              f"{integrate + write:.0f} s on a 2-core machine (integration ~{integrate:.0f} s, "
              f"writing the CSV ~{write:.0f} s)", file=sys.stderr)
        if sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=steps, unit="step", desc="simulate", leave=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccumulatorInactiveWarning)
        try:
            res = simulate(model, profile=prof, u=args.u, t_end=args.t_end, dt=args.dt,
                           substeps=args.substeps,
                           progress=None if bar is None else lambda d, n: bar.update(d - bar.n))
        finally:
            if bar is not None:
                bar.close()
    notes = [str(w.message) for w in caught if issubclass(w.category, AccumulatorInactiveWarning)]
    for note in notes:
        print(f"warning: {note}", file=sys.stderr)
    met = res.metrics
    side = make_sidecar(
        operating_point=PAPER_POINT, kind="simulation", units=UNITS,
        parameters=params.to_dict(),
        options=opts, solver=res.solver, solver_wall_s=res.solver_wall_s,
        metrics=met.to_dict(), derived=params.derived(),
        input={"file": args.loads or args.profile, "leg": args.leg, "W": prof.W,
               "u_V": args.u if args.damper == "passive" else None,
               "gas_temperature_C": args.gas_temperature},
        accumulator_margin_Pa=met.min_pA - params.accumulator.p0
        if args.damper == "passive" else None,
        warnings=notes,
    )
    write_csv(args.output, res.to_dataframe(), sidecar=side)
    print(f"peak pA = {met.peak_pA / 1e6:.4f} MPa, delta_p = {met.delta_p * 100:.3f} %, "
          f"min pA = {met.min_pA / 1e6:.4f} MPa"
          + (f" (accumulator margin {(met.min_pA - params.accumulator.p0) / 1e6:+.4f} MPa)"
             if args.damper == "passive" else "")
          + f", min pB = {met.min_pB / 1e6:.4f} MPa, "
          f"settling = {met.settling_s:.3f} s, dissipated = {met.energy_J:.4g} J "
          f"(solver {res.solver_wall_s * 1e3:.1f} ms) -> {args.output}")
    return 0
