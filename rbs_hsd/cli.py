"""The ``rbs-hsd`` command line.

Each sub-command lives in ``rbs_hsd/commands/<name>.py`` and exposes
``register(subparsers) -> argparse.ArgumentParser`` (which sets ``func`` on its
parser: ``func(args) -> int``). Only the module of the command being run is imported,
so ``rbs-hsd profile step`` does not pay for importing Pinocchio or CasADi.

Errors a user can cause (:class:`rbs_base.errors.RbsHsdError`) print as one line on
stderr and exit with code 2; no partial output file is left behind.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import re
import sys

from rbs_base.errors import RbsHsdError
from rbs_hsd import __version__

# name -> (module, one-line help). Order is the order of ``rbs-hsd --help``.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("rbs_hsd.commands.demo", "run the main job on the embedded defaults"),
    "basewrench": ("rbs_hsd.commands.basewrench", "robot base reaction wrench over a trajectory"),
    "legloads": ("rbs_hsd.commands.legloads", "leg cylinder forces from a trajectory"),
    "profile": ("rbs_hsd.commands.profile", "generate load profiles (robot or synthetic shocks)"),
    "params": ("rbs_hsd.commands.params", "dump or check hydraulic parameters"),
    "frequency": ("rbs_hsd.commands.frequency", "HAC impedance and damping index D(omega)"),
    "simulate": ("rbs_hsd.commands.simulate", "nonlinear actuator + damper time simulation"),
    "platform": ("rbs_hsd.commands.platform", "rigid platform on four coupled legs (simulate, modes)"),
    "leg": ("rbs_hsd.commands.leg", "one leg with its directional valve and supply (move)"),
    "level": ("rbs_hsd.commands.level", "lift the machine off its tracks and level it"),
    "machine": ("rbs_hsd.commands.machine", "the whole machine in one run: level, lock, work"),
    "control": ("rbs_hsd.commands.control", "controllers compared on one cost; the bound"),
    "lqg": ("rbs_hsd.commands.lqg", "LQG design, closed-loop simulation, comparison"),
    "sweep": ("rbs_hsd.commands.sweep", "parameter sweeps and sensitivity"),
    "plot": ("rbs_hsd.commands.plot", "plot any CSV file the project writes"),
}


def _available() -> dict[str, tuple[str, str]]:
    out = {}
    for name, (mod, hlp) in COMMANDS.items():
        if importlib.util.find_spec(mod) is not None:
            out[name] = (mod, hlp)
    return out


class Parser(argparse.ArgumentParser):
    """ArgumentParser that reads every negative number as a value, ``-1e5`` included,
    bounds every float flag (:func:`bounded_float`) and reports a usage error in one line.

    argparse takes a token that starts with ``-`` for an option unless it looks like a
    negative number, and its test misses the exponent form; the sub-command parsers
    inherit this class (``add_subparsers`` uses the parent's class).
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-inf$")
        # every float flag (argument groups too: they share the registry) is read by
        # bounded_float: a number beyond any quantity of this tool is refused on entry
        self.register("type", float, bounded_float)

    def error(self, message: str):
        """A usage error as one line (the README's promise), pointing at ``--help``."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")



def bounded_float(text: str) -> float:
    """A float flag's value: a number with |value| <= ``rbs_base.constants.MAX_MAGNITUDE``
    in its SI unit (NaN passes on to the flag's own check, which names what it needs)."""
    from rbs_base.constants import MAX_MAGNITUDE

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if abs(value) > MAX_MAGNITUDE:
        raise argparse.ArgumentTypeError(f"{text} is beyond |value| <= {MAX_MAGNITUDE:g} (in "
                                         "the flag's SI unit)")
    return value


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; with ``only`` just that sub-command is built (imported)."""
    parser = Parser(
        prog="rbs-hsd",
        description=(
            "Hydraulic lifting-and-leveling legs of a robotic bricklaying system. "
            "SI units in every file (s, m, rad, kg, N, N m, Pa, m^3/s) unless a flag says otherwise."
        ),
    )
    parser.add_argument("--version", action="version", version=f"rbs-hsd {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (mod, hlp) in _available().items():
        if only is None or name == only:
            importlib.import_module(mod).register(sub)
        else:
            sub.add_parser(name, help=hlp, add_help=False)
    return parser


def _check_environment() -> None:
    """Refuse a bad compile-cache size limit before any work (importing CasADi only when
    the variable is set)."""
    if os.environ.get("RBS_HSD_CACHE_MB", "").strip():
        from hydraulics.build_cache import limit_bytes

        limit_bytes()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    cmd = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(cmd if cmd in COMMANDS else None)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0 if not argv else 2
    if getattr(args, "quiet", False):
        logging.getLogger("rbs_hsd.build").setLevel(logging.WARNING)
    from rbs_hsd import interrupt

    interrupt.install()
    try:
        _check_paths(args)
        _check_output_suffix(parser, args)
        _check_environment()
        code = int(args.func(args) or 0)
        interrupt.check()    # a Ctrl-C a library swallowed still ends the command
        return code
    except RbsHsdError as exc:
        if interrupt.interrupted():   # an error raised on the way out of an interrupt
            print("interrupted", file=sys.stderr)
            return 130
        print(f"rbs-hsd {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (``rbs-hsd lqg design | head -1``): stop quietly, as Unix
        # tools do; point stdout at /dev/null so the interpreter's final flush is silent
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except OSError as exc:
        if interrupt.interrupted():
            print("interrupted", file=sys.stderr)
            return 130
        # a file the command could not read or write (permissions, a full disk, ...)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"rbs-hsd {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except BaseException:
        # CasADi reports a Ctrl-C inside its C++ code as a RuntimeError or a SystemError
        if interrupt.interrupted():
            print("interrupted", file=sys.stderr)
            return 130
        raise


#: Flags of input files, checked before any work (a folder, or the output itself).
_INPUT_FLAGS = {"trajectory": "--trajectory", "loads": "--loads", "profile": "--profile",
                "platform": "--platform", "params": "--params", "urdf": "--urdf",
                "check": "--check", "file": "FILE", "operating_point": "--operating-point"}


def _check_paths(args) -> None:
    from rbs_hsd.io import check_paths

    inputs = {flag: getattr(args, name) for name, flag in _INPUT_FLAGS.items()
              if isinstance(getattr(args, name, None), str)
              and not (name == "operating_point" and getattr(args, name) in ("leveled", "paper"))}
    check_paths(output=getattr(args, "output", None), inputs=inputs)


def _check_output_suffix(parser, args) -> None:
    """Refuse an output file whose suffix is not the command's format (``-o x.parquet`` of
    a command that writes CSV): the formats are the output flag's metavar's suffixes."""
    from pathlib import Path

    from rbs_base.errors import InputFileError

    p = parser
    while True:
        sub = next((a for a in p._actions if isinstance(a, argparse._SubParsersAction)), None)
        name = None if sub is None else getattr(args, sub.dest, None)
        if name not in getattr(sub, "choices", {}):
            break
        p = sub.choices[name]
    action = next((a for a in p._actions if a.dest == "output"), None)
    out = getattr(args, "output", None)
    if action is None or out is None or not action.metavar:
        return
    allowed = tuple(dict.fromkeys(s.lower() for s in re.findall(r"\.\w+", action.metavar)))
    suffix = Path(out).suffix.lower()
    if allowed and suffix not in allowed:
        raise InputFileError(f"{action.option_strings[0]} {out}: this command writes "
                             f"{' or '.join(s.lstrip('.').upper() for s in allowed)}; the file "
                             f"name must end in {' or '.join(allowed)} (got "
                             f"{suffix or 'no suffix'!r})")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
