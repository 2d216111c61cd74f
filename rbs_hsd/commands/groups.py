"""A command made of sub-commands (``rbs-hsd lqg design``, ``rbs-hsd platform modes`` ...)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Mapping


def register_group(subparsers, name: str, *, help: str, description: str,
                   subcommands: Mapping[str, Callable]) -> argparse.ArgumentParser:
    """Add command ``name`` whose sub-commands are registered by ``subcommands``' functions.

    Without a sub-command the group prints its help to stderr and exits with 2.
    """
    p = subparsers.add_parser(name, help=help, description=description,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest=f"{name}_command", metavar="SUBCOMMAND")
    for reg in subcommands.values():
        reg(sub)
    p.set_defaults(func=lambda args: _no_subcommand(p))
    return p


def _no_subcommand(p: argparse.ArgumentParser) -> int:
    p.print_help(sys.stderr)
    return 2
