"""``rbs-hsd lqg``: LQG design of the semi-active shock damper, closed-loop runs, study.

Sub-commands are registered from :data:`SUBCOMMANDS`: ``design``, ``simulate`` (the
sampled loop on the nonlinear plant, :func:`controllers.lqg_loop.simulate_lqg`) and
``compare`` (:func:`studies.lqg_compare.compare`).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from rbs_hsd.commands.params import add_params_argument, params_from_args, seed_value

DESCRIPTION = """\
LQG control of the damping valve (paper Sec. 5), designed on the valve pressure drop
(semi-active, clipped-optimal) about a nominal valve command.

  rbs-hsd lqg design [--Tp S] [--bryson KEY=VAL ...] [--paper-weights] [--params P.toml]
  rbs-hsd lqg simulate --loads L.csv --leg N | --profile X.csv [--seed K] -o R.csv
  rbs-hsd lqg compare [--forces N ...] [--grid-step V] [--no-robot] [--no-irregular] -o C.csv

Units: inputs in SI unless the flag says otherwise; the design model works in
engineering units (y mm, v mm/s, pA MPa, qc L/min, valve drop w_v MPa, force kN,
measurements mm and MPa), and gains are printed in those units.
"""

DESIGN_DESCRIPTION = """\
Linearise the nonlinear actuator + damper model at rest (static load W, stroke y_s,
nominal command u0), remove the closed-chamber invariants, discretise (ZOH, T_p),
and design the LQR (Bryson's rule or the paper's Eq. 59 weights) and the two-sensor
Kalman filter (position and pressure transducers of Sec. 6, accuracy read as 3 sigma).
Prints the gains K and K_F, the open-loop modes, the regulator and estimator
eigenvalues (z and 1/s) and the stability margins at the plant input.

Bryson keys (maximum acceptable deviations, engineering units; 'inf' = unweighted):
  y_mm (0.88), v_mm_s (60), pA_MPa (0.31), pB_MPa (inf), qc_L_min (38), pa_MPa (inf),
  dp_MPa (1). The defaults follow from requirements (lqg.weights): 1 mm at the tool
  at 2.5 m reach over the 2.2 m leg spacing; 3 % pressure overshoot of the 10.34 MPa
  set pressure; y_max at the leg's 67 rad/s; the valve's rated 38 L/min and 1 MPa.
Paper weights (--paper-weights): Q = diag(1, 0.1, 0.01, 0.01, 1, 0.01) read in
mm, mm/s, MPa, MPa, L/min, MPa and R = 1 per MPa^2 of valve drop.
"""


def _register_design(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("design", help="design the LQG controller, print gains/eigenvalues/margins",
                       description=DESIGN_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--Tp", type=float, default=1e-3, metavar="S",
                   help="sampling time, s (default 0.001)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--bryson", nargs="+", metavar="KEY=VAL", default=None,
                   help="Bryson maximum deviations in engineering units, e.g. y_mm=0.5 dp_MPa=2")
    g.add_argument("--paper-weights", action="store_true",
                   help="use the paper's Q and R of Eq. (59) (units in the description)")
    p.add_argument("--u0", type=float, default=DEFAULT_U0, metavar="V",
                   help=f"nominal valve command, V, in (0, 10] (default {DEFAULT_U0:g}: {U0_WHY})")
    p.add_argument("--W", type=float, default=None, metavar="N",
                   help="static load along the cylinder axis, N (default: params load.W)")
    p.add_argument("--shock-std", type=float, default=1000.0, metavar="N",
                   help="standard deviation of the unmeasured shock force, N (Kalman Qn; "
                        "default 1000)")
    p.add_argument("--sigmas", type=float, default=3.0,
                   help="how many standard deviations a transducer accuracy is (default 3)")
    p.add_argument("--form", choices=("filter", "predictor"), default="filter",
                   help="estimate the law uses: x(k|k) (filter, default) or x(k|k-1)")
    add_params_argument(p)
    p.add_argument("--json", action="store_true", help="print the design as JSON")
    p.set_defaults(func=run_design)
    return p


SIMULATE_DESCRIPTION = """\
Run the sampled LQG controller (zero-order hold at T_p) on the nonlinear actuator +
damper model with the valve's spool lag and its 0-10 V limits in the loop, seeded
noise on the position and pressure transducers, and the shock force as the
unmeasured disturbance.

Input: --loads L.csv (leg-loads file, t [s], W1..W4, F1..F4 [N]; --leg N picks leg N)
or --profile X.csv (t [s], W [N, constant], F [N]). The controller is designed at the
file's static load W; --u0 is its nominal valve command (V; the valve realises the
requested drop above that nominal where the flow allows, else sends the nominal).

Output CSV (SI): t [s], y [m], v [m/s], pA, pB [Pa gauge], qc [m^3/s], pacc [Pa gauge],
pL [Pa], F [N], u [V, valve command], yhat [m], pAhat [Pa gauge] (the estimates the law
used). The JSON sidecar (kind "lqg_run") records every parameter, the design summary
(gains, eigenvalues, margins), the seed, the loop settings, solver_wall_s and the
metrics (delta_p, settling time, peak and RMS position deviation, min p_B, energy, J)
and any warning (a precharge above the working pressure, also one stderr line).
"""

COMPARE_DESCRIPTION = """\
Comparison study (paper Fig. 22 analogue): for each scenario, no damper, the passive
damper at every fixed command of a grid, and LQG (designed about its least-J_design
fixed command). Scenarios: force_<N> (rectangular 0.2 s pulses of N newton, 2 s),
irregular (seeded shock train), robot (the bricklaying cycle's most loaded leg, a 2 s
window around its largest shock). rbs-hsd control compare runs the same study with
any controllers and the bound.

Output CSV, one row per (scenario, controller, fixed command), SI: scenario,
controller (none | passive | lqg), u_V [V, fixed command; empty otherwise], J_eval [-,
the common cost, docs/control.md], J_design [-, the LQG design's own LQR cost of the
run], delta_p [-, on p_A], peak_pA [Pa gauge], peak_dy_m [m], settling_s [s], rms_y
[m], min_pB [Pa gauge], energy_J [J], valve_jumps_per_s [1/s], step_time_median_s,
step_time_p99_s [s; empty without an online step]; sidecar kind "compare".
"""


def _register_simulate(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("simulate", help="LQG closed loop on the nonlinear plant -> CSV",
                       description=SIMULATE_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--loads", metavar="L.csv",
                     help="leg-loads CSV (t, W1..W4, F1..F4, leg1..leg4; s, N)")
    src.add_argument("--profile", metavar="X.csv", help="load-profile CSV (t, W, F; s, N)")
    p.add_argument("--leg", type=int, default=None, metavar="N",
                   help="leg 1..4 (required with --loads)")
    p.add_argument("--seed", type=seed_value, default=0, metavar="K",
                   help="seed of the measurement noise (default 0)")
    p.add_argument("--no-noise", action="store_true", help="noise-free sensors")
    p.add_argument("--Tp", type=float, default=1e-3, metavar="S",
                   help="sampling time, s (default 0.001)")
    p.add_argument("--u0", type=float, default=DEFAULT_U0, metavar="V",
                   help=f"nominal valve command, V, in (0, 10] (default {DEFAULT_U0:g}: {U0_WHY})")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="end time, s (default: the last row)")
    add_params_argument(p)
    p.add_argument("-o", "--output", required=True, metavar="R.csv", help="output CSV file")
    p.set_defaults(func=run_simulate)
    return p


def _register_compare(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("compare", help="no damper vs fixed commands vs LQG study -> CSV",
                       description=COMPARE_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--forces", type=float, nargs="+", default=None, metavar="N",
                   help="pulse amplitudes, N (default 250 500 1000 2000 3000 5000)")
    p.add_argument("--grid-step", type=float, default=0.5, metavar="V",
                   help="step of the fixed-command grid from it to 10 V, V (default 0.5)")
    p.add_argument("--no-robot", action="store_true", help="leave out the robot scenario")
    p.add_argument("--no-irregular", action="store_true",
                   help="leave out the irregular scenario")
    p.add_argument("--seed", type=seed_value, default=0, metavar="K",
                   help="seed of the irregular train and the LQG noise (default 0)")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="horizon of every scenario, s (default 2 s pulses, 5 s irregular, "
                        "2 s robot window)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes (default min(2, cores))")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("-o", "--output", required=True, metavar="C.csv", help="output CSV file")
    p.set_defaults(func=run_compare)
    return p


#: name -> registration function.
SUBCOMMANDS = {"design": _register_design, "simulate": _register_simulate,
               "compare": _register_compare}


#: Nominal valve command of ``lqg design`` and ``lqg simulate``, V: the fixed command of
#: least J on the default pulse (``rbs-hsd profile pulse``, 1 kN for 0.2 s), found by
#: ``studies.lqg_compare.design_about_best_passive`` over the 0.5..10 V grid. J_design values of
#: designs about different commands are not comparable.
DEFAULT_U0 = 1.0
U0_WHY = "the least-J fixed command on the default 1 kN pulse"


def register(subparsers) -> argparse.ArgumentParser:
    from rbs_hsd.commands.groups import register_group

    return register_group(subparsers, "lqg", help="LQG design, closed-loop simulation, comparison",
                          description=DESCRIPTION, subcommands=SUBCOMMANDS)


def _design_from_args(args: argparse.Namespace):
    from hydraulics.sensors import SensorNoise
    from lqg.design import design_lqg
    from lqg.weights import BrysonLimits, bryson, paper_weights

    params = params_from_args(args)
    state_names = ("y", "v", "pA", "pB", "qc", "pa")
    if args.paper_weights:
        weights = paper_weights(state_names=state_names)
    else:
        lim = BrysonLimits.from_engineering(args.bryson or [])
        weights = bryson(lim, state_names=state_names)
    noise = SensorNoise(sigmas=args.sigmas, shock_force_std=args.shock_std)
    return design_lqg(params, W=args.W, u0=args.u0, Tp=args.Tp, weights=weights, noise=noise,
                      form=args.form)


def _fmt_c(v) -> str:
    v = complex(v)
    return f"{v.real:.5g}" if abs(v.imag) < 1e-12 * max(1.0, abs(v)) else \
        f"{v.real:.5g}{v.imag:+.5g}j"


def run_design(args: argparse.Namespace) -> int:
    """``rbs-hsd lqg design``: design the LQG and print it (text or ``--json``).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed flags of :func:`_register_design`: Tp (s), bryson (engineering units),
        paper_weights, u0 (V), W (N), shock_std (N), sigmas (-), form, params, json.

    Returns
    -------
    int
        0. A precharge above the static p_A is printed as a ``warning:`` line (and
        a ``warning`` entry in the JSON).

    Raises
    ------
    RbsHsdError
        Bad parameters, weights or design settings (from :func:`lqg.design.design_lqg`
        and the parameter file reader); the CLI prints one line and exits 2.
    """
    d = _design_from_args(args)
    s = d.summary()
    warning = d.model.params.precharge_warning(d.op.x0[d.model.index("pA")])
    if warning:
        s["warning"] = warning
    if args.json:
        from rbs_hsd.io import to_jsonable

        print(json.dumps(to_jsonable(s), indent=2))
        return 0
    op = s["operating_point"]
    print(f"LQG design at W = {op['W_N']:.6g} N, y_s = {op['y_s_m']:.4g} m, "
          f"u0 = {op['u0_V']:.3g} V, T_p = {d.Tp:g} s ({d.form} form)")
    print(f"  nominal valve resistance R_nom = {d.R_nom:.4g} Pa s/m^3 (Eq. 25 at u0); "
          f"input w_v = valve drop - R_nom q_c [MPa]")
    print(f"  design states {', '.join(s['design_states'])}; eliminated by invariants: "
          f"{', '.join(s['eliminated_states'])}")
    print(f"  weights: {d.weights.source}")
    print("  open-loop modes [1/s]: " + "; ".join(
        f"{_fmt_c(m.eigenvalue)} ({m.kind}{', decays within a sample' if m.decays_within_sample else ''})"
        for m in d.dm.modes))
    print("  K   [MPa per design unit]: " + " ".join(f"{k:.5g}" for k in d.K.ravel()))
    print("  K_F [per mm, per MPa]:")
    for name, row in zip(s["design_states"], d.kalman.K_F, strict=True):
        print(f"      {name:10s} " + " ".join(f"{k:.5g}" for k in row))
    Tp = d.Tp
    print("  regulator eig(A - B K), 1/s: " + ", ".join(
        _fmt_c(e) for e in np.log(d.lqr.eigenvalues.astype(complex)) / Tp))
    print("  estimator error eig, 1/s:    " + ", ".join(
        _fmt_c(e) for e in np.log(d.loop.eig_estimator.astype(complex)) / Tp))
    print(f"  closed loop: max |z| = {np.abs(d.loop.eigenvalues).max():.6f} (stable < 1)")
    for name, m in s["margins"].items():
        print(f"  margins at plant input ({name}): gain margin {m['gain_margin']:.3g} "
              f"({m['gain_margin_dB']:.3g} dB), phase margin {m['phase_margin_deg']:.3g} deg, "
              f"vector margin min|1+L| = {m['vector_margin']:.3g}")
    if warning:
        print(f"warning: {warning}")
    return 0


def run_simulate(args: argparse.Namespace) -> int:
    """``rbs-hsd lqg simulate``: closed-loop LQG run on the nonlinear plant -> CSV + sidecar.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed flags of :func:`_register_simulate`: loads or profile (CSV, s and N),
        leg (1..4), seed, no_noise, Tp (s), u0 (V), t_end (s), params, output.

    Returns
    -------
    int
        0 after writing ``args.output`` (SI columns, kind ``lqg_run``) and printing
        the metrics (delta_p in %, peak dy in mm, settling in s, min p_B in MPa, J).
        A precharge above the working pressure is one ``warning:`` line on stderr and
        an entry of the sidecar's ``warnings`` list.

    Raises
    ------
    ParameterError
        ``--Tp`` not finite and > 0, or other bad settings.
    InputFileError
        Unreadable input, ``--leg`` missing/out of 1..4 or given with --profile, or a
        non-constant static load W.
    SolverError
        The plant simulation failed (including cavitation); no file is written.
    """
    import warnings

    from controllers.lqg_loop import EXTRA_UNITS, simulate_lqg
    from hydraulics.model import AccumulatorInactiveWarning
    from hydraulics.simulate import UNITS
    from lqg.design import design_lqg
    from lqg.semiactive import SEMIACTIVE
    from rbs_base.errors import ParameterError
    from rbs_hsd.commands.simulate import _read_profile
    from rbs_hsd.io import make_sidecar, write_csv
    from rbs_hsd.operating_point import PAPER_POINT

    params = params_from_args(args)
    prof = _read_profile(args)
    if not (np.isfinite(args.Tp) and args.Tp > 0):
        raise ParameterError(f"--Tp {args.Tp!r} s must be > 0")
    design = design_lqg(params, W=prof.W, u0=args.u0, Tp=args.Tp,
                        semiactive=SEMIACTIVE)
    # a precharge above the working pressure is reported as `rbs-hsd simulate` does:
    # one "warning:" line on stderr and a "warnings" entry in the sidecar
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccumulatorInactiveWarning)
        run = simulate_lqg(design, profile=prof, seed=args.seed, t_end=args.t_end,
                           noise=not args.no_noise)
    notes = list(dict.fromkeys(str(w.message) for w in caught
                               if issubclass(w.category, AccumulatorInactiveWarning)))
    for note in notes:
        print(f"warning: {note}", file=sys.stderr)
    met = run.metrics.to_dict()
    side = make_sidecar(
        operating_point=PAPER_POINT, kind="lqg_run", units={**UNITS, **EXTRA_UNITS},
        parameters=params.to_dict(),
        design=design.summary(), seed=args.seed, settings=run.settings,
        solver=run.sim.solver, solver_wall_s=run.sim.solver_wall_s, metrics=met,
        derived=params.derived(),
        input={"file": args.loads or args.profile, "leg": args.leg, "W": prof.W},
        warnings=notes)
    write_csv(args.output, run.to_dataframe(), sidecar=side)
    print(f"LQG: delta_p = {met['delta_p'] * 100:.3f} %, peak dy = {met['peak_dy_m'] * 1e3:.4f} mm, "
          f"settling = {met['settling_s']:.3f} s, min pB = {met['min_pB'] / 1e6:.4f} MPa, "
          f"J = {met['J']:.5g} (solver {run.sim.solver_wall_s * 1e3:.1f} ms) -> {args.output}")
    return 0


def run_compare(args: argparse.Namespace) -> int:
    """``rbs-hsd lqg compare``: no damper vs fixed commands vs LQG study -> CSV + sidecar.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed flags of :func:`_register_compare`: forces (N), grid_step (V; the
        fixed commands are grid_step, 2 grid_step, ... up to 10 V), no_robot,
        no_irregular, seed, t_end (s), workers, no_progress, output.

    Returns
    -------
    int
        0 after writing ``args.output`` (one row per scenario, controller and fixed
        command, SI; ``u_V`` empty where there is no fixed command).

    Raises
    ------
    ParameterError
        ``--grid-step`` outside (0, 10] V or ``--workers`` < 1.
    """
    from rbs_base.errors import ParameterError
    from rbs_hsd.commands.control import passive_grid, write_table
    from rbs_hsd.io import make_sidecar
    from rbs_hsd.operating_point import PAPER_POINT
    from studies.lqg_compare import FORCES, UNITS, compare

    grid = passive_grid(args.grid_step)
    forces = tuple(args.forces) if args.forces is not None else FORCES
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers {args.workers!r} must be >= 1")
    if args.t_end is not None:
        from rbs_hsd.commands.simulate import BYTES_PER_STEP
        from rbs_hsd.resources import check_memory

        if not (np.isfinite(args.t_end) and args.t_end > 0):
            raise ParameterError(f"--t-end {args.t_end!r} s must be finite and > 0")
        steps = int(args.t_end / 1e-3)
        # each worker holds one scenario's runs at 1 ms
        check_memory(steps * BYTES_PER_STEP * (args.workers or 2),
                     what=f"--t-end {args.t_end:g} s ({float(steps):.3g} steps at 1 ms per run)")
    df = compare(forces=forces, passive_grid=grid, include_irregular=not args.no_irregular,
                 include_robot=not args.no_robot, seed=args.seed, t_end=args.t_end,
                 progress=not args.no_progress, workers=args.workers)
    side = make_sidecar(operating_point=PAPER_POINT, kind="compare", units=UNITS,
                        parameters={"forces_N": list(forces), "passive_grid_V": list(grid),
                                    "irregular": not args.no_irregular,
                                    "robot": not args.no_robot, "seed": args.seed,
                                    "t_end_s": args.t_end})
    # empty where a column does not apply (u_V of none / lqg, step times of fixed settings)
    write_table(args.output, df, sidecar=side)
    print(f"{len(df)} rows ({df['scenario'].nunique()} scenarios) -> {args.output}")
    return 0
