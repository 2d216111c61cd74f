"""``rbs-hsd leg``: one leg with its directional valve and supply (``leg move``)."""

from __future__ import annotations

import argparse

DESCRIPTION = """\
One leg with its 4/3 proportional directional valve, the pilot-operated check valve on
chamber A, the end stops and the supply (a fixed pump with a relief valve); docs/circuit.md.
"""

MOVE_DESCRIPTION = """\
Move one leg from rest: at a fixed directional command (--command V, -10..10, > 0
extends) or to a stroke (--target-stroke M, a proportional stroke loop that locks the
leg within 0.5 mm; with the damping valve closed while moving, the default, the valve
then opens and the leg moves by the damper's jump, printed and in the sidecar:
about 1.8 mm at 7.5 kN, so the stroke ends that far from the target). The load is the axial compression on the piston (N); the moved mass
is load / g plus the piston, rod and foot (actuator.m_rod). The command passes the valve
amplifier's ramp (directional.ramp).

Output CSV (SI): t [s], ys [m, stroke from fully retracted], vs [m/s, d ys/dt, positive
extending; not the compression-positive v of 'simulate'], pA, pB, pS [Pa gauge; pS the
supply], udir [V, the directional command after the ramp], q_PA [m^3/s, into chamber A;
negative A -> T], q_BT [m^3/s, out of chamber B; negative P -> B]. The JSON sidecar
records every parameter, the settings, the metrics (final stroke, speeds, peak
pressures, time with the pump saturated) and, with --target-stroke and the damping
valve closed while moving, the stroke jump when it is opened after the lock
(damper_jump_m).
"""


def register(subparsers) -> argparse.ArgumentParser:
    from rbs_hsd.commands.groups import register_group

    return register_group(subparsers, "leg", help="one leg with its directional valve and supply",
                          description=DESCRIPTION, subcommands={"move": _register_move})


def _register_move(sub) -> argparse.ArgumentParser:
    from rbs_hsd.commands.params import add_params_argument

    p = sub.add_parser("move", help="extend, retract or hold one leg", description=MOVE_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--command", type=float, metavar="V", dest="udir",
                      help="directional command held over the run, V, -10..10 (> 0 extends)")
    what.add_argument("--target-stroke", type=float, metavar="M",
                      help="stroke to reach and lock, m from fully retracted")
    p.add_argument("--start-stroke", type=float, default=0.0, metavar="M",
                   help="stroke at t = 0, m from fully retracted (default 0)")
    p.add_argument("--load", type=float, default=None, metavar="N",
                   help="axial compression load on the piston, N (default the parameters' load.W)")
    p.add_argument("--t-end", type=float, default=10.0, metavar="S", help="duration, s (default 10)")
    p.add_argument("--dt", type=float, default=1e-3, metavar="S", help="output step, s (default 1e-3)")
    p.add_argument("--rod-side", choices=("locked", "tank"), default="locked",
                   help="the valve's centre: rod side closed (default) or B -> T open")
    p.add_argument("--damper-while-moving", choices=("closed", "open"), default="closed",
                   help="damping valve while the leg moves (default closed; opened 0.2 s after "
                        "the lock with --target-stroke, the jump reported)")
    p.add_argument("--u", type=float, default=5.0, metavar="V",
                   help="damping-valve command when open, V, 0..10 (default 5)")
    p.add_argument("--pump-flow", type=float, default=None, metavar="M3S",
                   help="pump flow, m^3/s (default supply.q_pump, 20 L/min = 3.33e-4)")
    p.add_argument("--relief", type=float, default=None, metavar="PA",
                   help="relief valve pressure, Pa gauge (default supply.p_relief, 25e6)")
    add_params_argument(p)
    p.add_argument("-o", "--output", required=True, metavar="R.csv", help="output CSV file")
    p.set_defaults(func=run_move)
    return p


def _params(args):
    from rbs_base.errors import LimitError
    from rbs_hsd.commands.params import params_from_args

    params = params_from_args(args)
    changes = {}
    for flag, value, key, unit in (("--pump-flow", args.pump_flow, "supply.q_pump", "m^3/s"),
                                   ("--relief", args.relief, "supply.p_relief", "Pa")):
        if value is None:
            continue
        if not value > 0 or value != value or value == float("inf"):
            raise LimitError(f"{flag} {value!r} {unit}: must be a finite number > 0")
        changes[key] = value
    return params.replace(**changes) if changes else params


#: Peak memory of a leg move per output step, bytes: states, inputs, outputs and the
#: table (about 32 doubles), with the copies the driver and the output map make.
MOVE_BYTES_PER_STEP = 800


def run_move(args: argparse.Namespace) -> int:
    import sys

    from controllers.leg_move import MOVE_UNITS, check_move, move_leg, target_notice
    from hydraulics.model import ModelOptions
    from rbs_base.errors import LimitError, ParameterError
    from rbs_hsd.io import make_sidecar, write_csv
    from rbs_hsd.resources import check_memory

    params = _params(args)
    load = params.load.W if args.load is None else args.load
    try:
        check_move(params=params, command=args.udir, target_stroke=args.target_stroke,
                   start_stroke=args.start_stroke, load=load, t_end=args.t_end, dt=args.dt)
    except (LimitError, ParameterError) as exc:
        flag = {"directional command": "--command", "start stroke": "--start-stroke",
                "target stroke": "--target-stroke", "load": "--load", "t_end": "--t-end",
                "relief pressure": "--relief (supply.p_relief)",
                "dt": "--dt"}
        msg = str(exc)
        for key, name in flag.items():
            if msg.startswith(key):
                raise type(exc)(f"{name}: {msg}") from None
        raise
    try:
        params.check_u(args.u)
    except LimitError as exc:
        raise LimitError(f"--u: {exc}") from None
    steps = int(round(args.t_end / args.dt))
    check_memory(steps * MOVE_BYTES_PER_STEP, what=f"--dt {args.dt:g} s over --t-end "
                 f"{args.t_end:g} s ({float(steps):.3g} steps)")
    opts = ModelOptions(rod_side=args.rod_side)
    res = move_leg(params=params, options=opts, command=args.udir,
                   target_stroke=args.target_stroke, start_stroke=args.start_stroke, load=load,
                   t_end=args.t_end, dt=args.dt, damper=args.damper_while_moving, u_open=args.u,
                   compile=False)
    side = make_sidecar(kind="leg_move", units=MOVE_UNITS, parameters=params.to_dict(),
                        options=opts, settings=res.settings, metrics=res.metrics,
                        t_lock_s=res.t_lock_s, damper_open_s=res.damper_open_s,
                        damper_jump_m=res.damper_jump_m)
    write_csv(args.output, res.table, sidecar=side)
    notice = target_notice(res)
    if notice:
        print(f"warning: {notice}", file=sys.stderr)
    m = res.metrics
    lock = "" if res.t_lock_s is None else f", locked at {res.t_lock_s:.3f} s"
    jump = "" if res.damper_jump_m is None else \
        f", damper opened: stroke moved {res.damper_jump_m * 1e3:+.3f} mm"
    print(f"final stroke {m['final_stroke_m']:.4f} m{lock}{jump}; speed "
          f"{m['min_speed_m_s']:.4f}..{m['max_speed_m_s']:.4f} m/s, peak pS "
          f"{m['peak_pS_Pa'] / 1e6:.3f} MPa, pump saturated {m['pump_saturated_s']:.2f} s "
          f"-> {args.output}")
    return 0
