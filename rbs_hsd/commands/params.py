"""``rbs-hsd params``: write the default hydraulic parameters, or check a parameter file.

Also the ``--params P.toml`` option the frequency, simulate and lqg commands share
(:func:`add_params_argument`, :func:`params_from_args`).
"""

from __future__ import annotations

import argparse
import sys

from hydraulics.params import DERIVED_UNITS, HSDParams
from hydraulics.params_mapping import dumps_params
from rbs_hsd.files import dump_params, load_params

DESCRIPTION = """\
Hydraulic parameters of one leg (actuator + shock damper), in SI units (m, kg, s, N,
Pa gauge, m^3, m^3/s, V).

  rbs-hsd params --dump -o P.toml   write every default with its unit and source
  rbs-hsd params --check P.toml     validate a file, print the derived quantities

Edit P.toml and pass it with --params P.toml to 'frequency', 'simulate' and 'lqg';
keys left out keep their defaults, unknown keys and non-physical values are errors.
"""


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "params", help="dump or check hydraulic parameters", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--dump", action="store_true",
                   help="write the default parameters as TOML (to -o, or stdout)")
    g.add_argument("--check", metavar="P.toml",
                   help="validate P.toml and print the derived quantities (SI units)")
    p.add_argument("-o", "--output", metavar="P.toml", default=None,
                   help="output file for --dump (default: print to stdout)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    if args.dump:
        if args.output:
            path = dump_params(None, args.output)
            print(f"wrote {path}")
        else:
            sys.stdout.write(dumps_params())
        return 0
    params = load_params(args.check)
    print(f"{args.check}: parameters are valid (L_h: {params.tube.inductance} inductance)")
    for key, value in params.derived().items():
        print(f"  {key:13s} = {value:.6g} {DERIVED_UNITS.get(key, '')}")
    warning = params.precharge_warning()
    if warning:
        print(f"warning: {warning} (time-domain runs)")
    return 0


def seed_value(text: str) -> int:
    """The argparse type of every ``--seed``: a non-negative integer (NumPy's generators
    take no negative seed)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} must be >= 0")
    return value


def add_params_argument(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add ``--params P.toml`` to ``parser`` (read with :func:`params_from_args`)."""
    parser.add_argument(
        "--params", metavar="P.toml", default=None,
        help="hydraulic parameter file (TOML, SI units; write a template with "
             "'rbs-hsd params --dump -o P.toml'); keys left out keep their defaults",
    )
    return parser


def add_coupling_argument(parser: argparse.ArgumentParser, *,
                          platform_flag: bool = False) -> argparse.ArgumentParser:
    """Add ``--coupling one-way|two-way`` (default two-way,
    :data:`hydraulics.platform.DEFAULT_COUPLING`). With ``platform_flag`` the command also
    runs one leg, where the flag does not apply: it defaults to None there (resolved by
    :func:`coupling_from_args`)."""
    from hydraulics.platform import COUPLINGS, DEFAULT_COUPLING

    other = next(c for c in COUPLINGS if c != DEFAULT_COUPLING)
    parser.add_argument(
        "--coupling", choices=COUPLINGS, default=None if platform_flag else DEFAULT_COUPLING,
        help=("with --platform: " if platform_flag else "")
        + f"the robot rides the platform, its composite inertia at each pose in the moving "
          f"body ({DEFAULT_COUPLING}, default), or acts through its fixed-base reaction "
          f"alone ({other}); docs/platform.md §3")
    return parser


def coupling_from_args(args: argparse.Namespace) -> str | None:
    """The coupling of a command with ``--platform`` (the default when not given).

    Raises
    ------
    ParameterError
        ``--coupling`` given without ``--platform``.
    """
    from hydraulics.platform import DEFAULT_COUPLING
    from rbs_base.errors import ParameterError

    if not getattr(args, "platform", False):
        if args.coupling is not None:
            raise ParameterError("--coupling applies with --platform (the robot riding the "
                                 "platform)")
        return None
    return DEFAULT_COUPLING if args.coupling is None else args.coupling


def add_gas_temperature_argument(p: argparse.ArgumentParser) -> None:
    """--gas-temperature C (the accumulators' gas; read by :func:`gas_temperature_from_args`)."""
    p.add_argument("--gas-temperature", type=float, default=None, metavar="C",
                   help="accumulator gas temperature, degC, -30..80: the precharge, set at "
                        "accumulator.T_charge (20 degC), moves with it at constant volume "
                        "(--precharge auto is chosen at this temperature); default the "
                        "charging temperature")


def gas_temperature_from_args(args, params) -> float | None:
    """The gas temperature in K, or None; checked against the model's range."""
    from rbs_base.errors import ParameterError

    c = getattr(args, "gas_temperature", None)
    if c is None:
        return None
    try:
        params.at_gas_temperature(c + 273.15)
    except ParameterError as exc:
        raise ParameterError(f"--gas-temperature {c:g}: {exc}") from None
    return c + 273.15


def params_from_args(args: argparse.Namespace) -> HSDParams:
    """HSDParams from ``args.params`` (a TOML path) or the defaults when not given."""
    path = getattr(args, "params", None)
    return HSDParams() if path is None else load_params(path)
