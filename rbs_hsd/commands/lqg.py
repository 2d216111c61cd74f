"""``rbs-hsd lqg``: LQG design of the semi-active shock damper (closed-loop runs follow).

Sub-commands are registered from :data:`SUBCOMMANDS`; ``design`` is here now,
``simulate`` and ``compare`` are added by the closed-loop step with their own
``_register_<name>(sub)`` functions.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from hydraulics.params import add_params_argument, params_from_args

DESCRIPTION = """\
LQG control of the damping valve (paper Sec. 5), designed on the valve pressure drop
(semi-active, clipped-optimal) about a nominal valve command.

  rbs-hsd lqg design [--Tp S] [--bryson KEY=VAL ...] [--paper-weights] [--params P.toml]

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
  y_mm (1), v_mm_s (10), pA_MPa (1), pB_MPa (inf), qc_L_min (2), pa_MPa (inf), dp_MPa (1)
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
    p.add_argument("--u0", type=float, default=5.0, metavar="V",
                   help="nominal valve command, V, in (0, 10] (default 5)")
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


#: name -> registration function; the closed-loop step adds "simulate" and "compare".
SUBCOMMANDS = {"design": _register_design}


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("lqg", help="LQG design, closed-loop simulation, comparison",
                              description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="lqg_command", metavar="SUBCOMMAND")
    for reg in SUBCOMMANDS.values():
        reg(sub)
    p.set_defaults(func=lambda args: _no_subcommand(p))
    return p


def _no_subcommand(p: argparse.ArgumentParser) -> int:
    p.print_help(sys.stderr)
    return 2


def _design_from_args(args: argparse.Namespace):
    from lqg.design import design_lqg
    from lqg.kalman import SensorNoise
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
