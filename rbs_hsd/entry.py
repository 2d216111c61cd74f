"""The console script ``rbs-hsd``: a Ctrl-C while the command line is still importing
(the first second or so: NumPy, CasADi, Pinocchio) ends as one after it does, with
"interrupted" and exit 130 instead of a traceback."""

from __future__ import annotations

import sys


def main() -> int:
    """Run :func:`rbs_hsd.cli.main` on ``sys.argv``; exit code."""
    try:
        from rbs_hsd.cli import main as cli_main

        return cli_main()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
